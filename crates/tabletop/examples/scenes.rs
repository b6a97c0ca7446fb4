//! The scripted experts in each of CALVIN's scenes: per task, the sampled starts (seeds
//! 0..SEEDS, made ready by `expert::prepare_start`) where the expert's precondition holds and
//! how many it solves within 240 steps, as the oracle judges.
//!
//! `cargo run --release -p tabletop --example scenes -- [SEEDS]`

use tabletop::expert::{prepare_start, run_expert};
use tabletop::scene::Scene;
use tabletop::{TabletopEnv, Task};

fn main() {
    let seeds: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    println!("| task | A | B | C | D |");
    println!("|---|---|---|---|---|");
    let mut totals = [(0, 0); 4];
    for task in Task::ALL {
        let mut row = format!("| {} |", task.name());
        for (k, scene) in Scene::ALL.into_iter().enumerate() {
            let mut env = TabletopEnv::in_scene(scene);
            let (mut valid, mut solved) = (0, 0);
            for seed in 0..seeds {
                if prepare_start(&mut env, task, seed).is_err() {
                    continue;
                }
                if let Ok(result) = run_expert(&mut env, task, 240) {
                    valid += 1;
                    solved += usize::from(result.is_some());
                }
            }
            totals[k].0 += solved;
            totals[k].1 += valid;
            row += &format!(" {solved}/{valid} |");
        }
        println!("{row}");
    }
    let total: Vec<String> = totals
        .iter()
        .map(|(s, v)| format!("{s}/{v} ({:.0}%)", 100.0 * *s as f64 / (*v).max(1) as f64))
        .collect();
    println!("| all | {} |", total.join(" | "));
}
