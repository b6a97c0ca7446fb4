//! AFL++ entry point of the `level_options` fuzz target (see `fuzz_targets::level_options`).

fn main() {
    afl::fuzz!(|data: &[u8]| fuzz_targets::level_options(data));
}
