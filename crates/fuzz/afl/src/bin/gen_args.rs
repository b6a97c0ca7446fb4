//! AFL++ entry point of the `gen_args` fuzz target (see `fuzz_targets::gen_args`).

fn main() {
    afl::fuzz!(|data: &[u8]| fuzz_targets::gen_args(data));
}
