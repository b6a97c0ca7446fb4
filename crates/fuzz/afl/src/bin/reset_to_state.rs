//! AFL++ entry point of the `reset_to_state` fuzz target (see `fuzz_targets::reset_to_state`).

fn main() {
    afl::fuzz!(|data: &[u8]| fuzz_targets::reset_to_state(data));
}
