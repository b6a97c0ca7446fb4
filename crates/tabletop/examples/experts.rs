//! Each scripted expert's success rate, as judged by the oracle.
//!
//! `cargo run --release -p tabletop --example experts -- [SEEDS]`: over sampled start states
//! (seeds 0..SEEDS, made ready by `expert::prepare_start`) where its precondition holds.
//!
//! `cargo run --release -p tabletop --example experts -- calvin [CHAINS] [-v] [--resample SEED]`:
//! from CALVIN's evaluation starts (`tests/data/calvin_eval_*.csv`), the first task of each of the
//! first CHAINS (1000) of CALVIN's chains, as CALVIN's evaluation runs it (360 steps); `-v` lists
//! every chain not solved with why; `--resample SEED` lays each chain's start state out anew with
//! `eval_starts::sample_scene_obs` (other table-spot orders and yaws, as play's starts) instead of
//! CALVIN's draws.

use tabletop::eval_starts::{parse_chains, parse_starts, run_first_task, Outcome};
use tabletop::expert::{prepare_start, run_expert, ExpertError};
use tabletop::{TabletopEnv, Task};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("calvin") {
        let chains = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1000);
        let resample = args
            .iter()
            .position(|a| a == "--resample")
            .map(|k| args.get(k + 1).and_then(|s| s.parse().ok()).expect("--resample takes a seed"));
        calvin(chains, args.iter().any(|a| a == "-v"), resample);
    } else {
        sampled(args.first().and_then(|s| s.parse().ok()).unwrap_or(50));
    }
}

fn sampled(seeds: u64) {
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

fn calvin(n: usize, verbose: bool, resample: Option<u64>) {
    let starts = parse_starts(include_str!("../tests/data/calvin_eval_starts.csv")).expect("starts fixture");
    let chains = parse_chains(include_str!("../tests/data/calvin_eval_chains.csv")).expect("chains fixture");
    let mut env = TabletopEnv::new();
    let mut rng = resample.map(|seed| nprandom::NpRandom::from_seed(u128::from(seed)));
    // Per task: chains starting with it, solved, refused, steps of the solved.
    let mut rows = [(0usize, 0usize, 0usize, 0usize); 34];
    for (i, chain) in chains.iter().take(n).enumerate() {
        let task = chain.tasks[0];
        let s = &starts[chain.start];
        let row = &mut rows[Task::ALL.iter().position(|&t| t == task).expect("a task")];
        row.0 += 1;
        let scene = match &mut rng {
            Some(rng) => tabletop::eval_starts::sample_scene_obs(&s.state, rng),
            None => s.scene_obs,
        };
        match run_first_task(&mut env, &s.robot_obs, &scene, task) {
            Outcome::Solved(k) => {
                row.1 += 1;
                row.3 += k;
            }
            Outcome::Failed => {
                if verbose {
                    eprintln!("chain {i} (start {}): {} failed", chain.start, task.name());
                }
            }
            Outcome::Refused(e) => {
                row.2 += 1;
                if verbose {
                    eprintln!("chain {i} (start {}): {e}", chain.start);
                }
            }
        }
    }
    println!("| first task | chains | solved | refused | success | mean steps |");
    println!("|---|---|---|---|---|---|");
    let (mut total, mut solved, mut refused) = (0, 0, 0);
    for (task, &(count, ok, no, steps)) in Task::ALL.iter().zip(&rows) {
        if count == 0 {
            continue;
        }
        total += count;
        solved += ok;
        refused += no;
        let mean = if ok > 0 { format!("{:.0}", steps as f64 / ok as f64) } else { "—".into() };
        let rate = 100.0 * ok as f64 / count as f64;
        println!("| {} | {count} | {ok} | {no} | {rate:.0}% | {mean} |", task.name());
    }
    let rate = 100.0 * solved as f64 / total.max(1) as f64;
    println!("| **total** | {total} | {solved} | {refused} | {rate:.1}% | |");
}
