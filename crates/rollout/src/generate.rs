//! Episodes of a split generated in parallel: episode *i* depends only on (dataset seed, split,
//! i), and results come back in episode order, so the output is the same for any number of
//! workers.

use crate::episode::Episode;
use crate::plan::{DatasetPlan, Split};
use crate::source::{EpisodeSource, SourceError};
use rayon::prelude::*;
use std::ops::Range;

/// Episode `i` of `split`: its task, then attempts from fresh seeds until one succeeds (at most
/// `max_attempts`).
pub fn episode<S: EpisodeSource>(
    source: &mut S,
    plan: &DatasetPlan,
    split: Split,
    i: u64,
    max_attempts: u32,
) -> Result<Episode, SourceError> {
    let mut rng = plan.episode_rng(split, i);
    let task = plan.draw_task(&mut rng);
    for attempt in 0..max_attempts {
        let seed = DatasetPlan::draw_seed(&mut rng);
        let mut ep = source.attempt(task, seed)?;
        if ep.success {
            ep.retries = attempt;
            return Ok(ep);
        }
    }
    Err(SourceError::NoSuccess { task: source.tasks()[task].clone(), episode: i, attempts: max_attempts })
}

/// Episodes `range` of `split`, in order, on the current rayon pool.
pub fn generate<S: EpisodeSource + Sync>(
    source: &S,
    plan: &DatasetPlan,
    split: Split,
    range: Range<u64>,
    max_attempts: u32,
) -> Result<Vec<Episode>, SourceError> {
    range
        .into_par_iter()
        .map_init(|| source.clone(), |src, i| episode(src, plan, split, i, max_attempts))
        .collect()
}
