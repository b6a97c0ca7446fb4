//! Each scripted expert's success rate, as judged by the oracle, over sampled start states where
//! its precondition holds: `cargo run --release -p tabletop --example experts -- [SEEDS]`.

use tabletop::expert::{prepare_start, run_expert, ExpertError};
use tabletop::{TabletopEnv, Task};

fn main() {
    let seeds: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(50);
    let mut env = TabletopEnv::new();
    println!("| task | valid starts | solved | success | mean steps |");
    println!("|---|---|---|---|---|");
    for task in Task::ALL {
        let (mut valid, mut solved, mut steps) = (0, 0, 0);
        let mut unsupported = false;
        for seed in 0..seeds {
            if prepare_start(&mut env, task, seed).is_err() {
                continue;
            }
            match run_expert(&mut env, task, 240) {
                Ok(result) => {
                    valid += 1;
                    if let Some(k) = result {
                        solved += 1;
                        steps += k;
                    }
                }
                Err(ExpertError::Unsupported(_)) => {
                    unsupported = true;
                    break;
                }
                Err(ExpertError::Precondition { .. }) => {}
            }
        }
        if unsupported {
            println!("| {} | — | — | no expert yet | — |", task.name());
            continue;
        }
        let rate = solved as f64 / valid.max(1) as f64;
        let mean = if solved > 0 { format!("{:.0}", steps as f64 / solved as f64) } else { "—".into() };
        println!("| {} | {valid} | {solved} | {:.0}% | {mean} |", task.name(), rate * 100.0);
    }
}
