//! AFL++ entry point of the `gen_config` fuzz target (see `fuzz_targets::gen_config`).

fn main() {
    afl::fuzz!(|data: &[u8]| fuzz_targets::gen_config(data));
}
