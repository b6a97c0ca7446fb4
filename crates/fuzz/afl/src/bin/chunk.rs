//! AFL++ entry point of the `chunk` fuzz target (see `fuzz_targets::chunk`).

fn main() {
    afl::fuzz!(|data: &[u8]| fuzz_targets::chunk(data));
}
