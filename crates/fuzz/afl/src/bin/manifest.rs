//! AFL++ entry point of the `manifest` fuzz target (see `fuzz_targets::manifest`).

fn main() {
    afl::fuzz!(|data: &[u8]| fuzz_targets::manifest(data));
}
