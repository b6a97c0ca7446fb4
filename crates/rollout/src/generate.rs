//! Episodes of a split generated in parallel: episode *i* depends only on (dataset seed, split,
//! i), and results come back in episode order, so the output is the same for any number of
//! workers.

use crate::plan::{DatasetPlan, Split};
use crate::record::Record;
use crate::source::{EpisodeSource, SourceError};
use rayon::prelude::*;
use std::ops::Range;

/// Episode `i` of `split` into `out`: its task, then attempts from fresh seeds until one
/// succeeds (at most `plan.max_attempts`), then its paraphrase if the plan asks for one.
pub fn episode_into<S: EpisodeSource>(
    source: &mut S,
    plan: &DatasetPlan,
    split: Split,
    i: u64,
    out: &mut S::Record,
) -> Result<(), SourceError> {
    let mut rng = plan.episode_rng(split, i);
    let task = plan.draw_task(&mut rng);
    for attempt in 0..plan.max_attempts {
        let seed = DatasetPlan::draw_seed(&mut rng);
        source.attempt(task, seed, out)?;
        if out.success() {
            out.set_identity(i, split.name(), attempt);
            if plan.paraphrase {
                out.paraphrase(&mut plan.paraphrase_rng(split, i));
            }
            return Ok(());
        }
    }
    Err(SourceError::NoSuccess {
        task: source.tasks()[task].clone(),
        episode: i,
        attempts: plan.max_attempts,
    })
}

/// Episode `i` of `split`.
pub fn episode<S: EpisodeSource>(
    source: &mut S,
    plan: &DatasetPlan,
    split: Split,
    i: u64,
) -> Result<S::Record, SourceError> {
    let mut ep = S::Record::default();
    episode_into(source, plan, split, i, &mut ep)?;
    Ok(ep)
}

/// Episodes `range` of `split`, in order, on the current rayon pool.
pub fn generate<S: EpisodeSource + Sync>(
    source: &S,
    plan: &DatasetPlan,
    split: Split,
    range: Range<u64>,
) -> Result<Vec<S::Record>, SourceError> {
    range.into_par_iter().map_init(|| source.clone(), |src, i| episode(src, plan, split, i)).collect()
}
