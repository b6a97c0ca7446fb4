//! How often one play attempt yields a language window of each tabletop task (tabletop-lang's
//! retry cost): `cargo run --release -p rollout --example lang_yield -- [attempts] [steps]`.

use rayon::prelude::*;
use rollout::tabletop::{TabletopGen, TabletopMode, TabletopRecord, TabletopSource};
use rollout::EpisodeSource;

fn main() {
    let mut args = std::env::args().skip(1);
    let attempts: u64 = args.next().map_or(40, |a| a.parse().expect("attempts"));
    let steps: u32 = args.next().map_or(160, |a| a.parse().expect("steps"));
    let levels: Vec<String> = tabletop::oracle::TASK_NAMES.iter().map(|s| s.to_string()).collect();
    let config = TabletopGen {
        tasks: levels.clone(),
        mode: TabletopMode::Lang,
        steps,
        action_noise: 0.05,
        max_task_steps: 240,
        cameras: vec![],
        scenes: vec!["D".to_string()],
    };
    let source = TabletopSource::new(&config).expect("valid");
    let rates: Vec<f64> = (0..levels.len())
        .into_par_iter()
        .map(|task| {
            let mut src = source.clone();
            let mut rec = TabletopRecord::default();
            let ok = (0..attempts)
                .filter(|&seed| {
                    src.attempt(task, seed, &mut rec).expect("attempt");
                    rec.episode.success
                })
                .count();
            ok as f64 / attempts as f64
        })
        .collect();
    for (name, r) in levels.iter().zip(&rates) {
        println!("{name:<26} {:5.1}%", 100.0 * r);
    }
}
