//! AFL++ entry point of the `shard` fuzz target (see `fuzz_targets::shard`).

fn main() {
    afl::fuzz!(|data: &[u8]| fuzz_targets::shard(data));
}
