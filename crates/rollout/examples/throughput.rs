//! Episodes per second of BabyAISmall-style generation (the 6 thesis tasks, key<->red confound),
//! in memory, on all cores: `cargo run --release -p rollout --example throughput -- 100000`.

use rollout::{generate, DatasetPlan, Split, BABYAI_SMALL};

fn main() {
    let n: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let source = BABYAI_SMALL.source().expect("levels");
    let plan = DatasetPlan::new(0, vec![1.0; BABYAI_SMALL.tasks.len()]).expect("weights");
    let t = std::time::Instant::now();
    let eps = generate(&source, &plan, Split::Train, 0..n).expect("episodes");
    let dt = t.elapsed().as_secs_f64();
    let bytes: usize = eps.iter().map(prost::Message::encoded_len).sum();
    let steps: usize = eps.iter().map(|e| e.len()).sum();
    println!(
        "{n} episodes in {dt:.2} s ({:.0}/s, {} threads), mean length {:.2}, {:.1} MB of protobuf messages (uncompressed)",
        n as f64 / dt,
        rayon::current_num_threads(),
        steps as f64 / n as f64,
        bytes as f64 / 1e6
    );
}
