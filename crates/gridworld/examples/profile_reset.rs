//! Resets a level repeatedly; a target for profilers. `cargo run --release --example profile_reset -- BabyAI-GoTo-v0 20000`

use gridworld::babyai::levels::level_config;
use gridworld::babyai::{BabyAiEnv, LevelOptions};

fn main() {
    let mut args = std::env::args().skip(1);
    let id = args.next().unwrap_or_else(|| "BabyAI-GoTo-v0".into());
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let config = level_config(&id).unwrap_or_else(|| panic!("unknown level {id}"));
    let mut env = BabyAiEnv::new(config, LevelOptions::default()).expect("level");
    env.reset(Some(&[0]), None).expect("reset");
    let t = std::time::Instant::now();
    for _ in 0..n {
        env.reset(None, None).expect("reset");
    }
    let dt = t.elapsed().as_secs_f64();
    println!("{id}: {n} resets in {dt:.3} s: {:.2} us/reset", dt * 1e6 / n as f64);
}
