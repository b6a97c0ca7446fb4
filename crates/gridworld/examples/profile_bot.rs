//! Solves episodes of a level with the bot; a target for profilers.
//! `cargo run --release --example profile_bot -- BabyAI-BossLevel-v0 2000`

use gridworld::babyai::levels::level_config;
use gridworld::babyai::{BabyAiEnv, LevelOptions};

fn main() {
    let mut args = std::env::args().skip(1);
    let id = args.next().unwrap_or_else(|| "BabyAI-BossLevel-v0".into());
    let n: u32 = args.next().and_then(|s| s.parse().ok()).unwrap_or(2_000);
    let config = level_config(&id).unwrap_or_else(|| panic!("unknown level {id}"));
    let mut env = BabyAiEnv::new(config, LevelOptions::default()).expect("level");
    let (mut reset_s, mut solve_s, mut steps, mut wins) = (0.0, 0.0, 0usize, 0u32);
    let (mut searches, mut popped) = (0u64, 0u64);
    for seed in 0..n {
        let t = std::time::Instant::now();
        env.reset(Some(&[seed]), None).expect("reset");
        let t1 = std::time::Instant::now();
        let s = env.solve().expect("walled level");
        solve_s += t1.elapsed().as_secs_f64();
        reset_s += (t1 - t).as_secs_f64();
        steps += s.actions.len();
        wins += s.success() as u32;
        if let Some(b) = env.bot() {
            let (a, c) = b.search_counts();
            searches += a;
            popped += c;
        }
    }
    println!(
        "{:.2} searches per step, {:.0} cells each",
        searches as f64 / steps as f64,
        popped as f64 / searches as f64
    );
    println!(
        "{id}: {n} episodes, {wins} solved, {steps} steps; reset {:.1} us, solve {:.1} us per episode ({:.0} ns per step)",
        reset_s * 1e6 / n as f64,
        solve_s * 1e6 / n as f64,
        solve_s * 1e9 / steps as f64
    );
}
