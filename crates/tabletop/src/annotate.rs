//! CALVIN-style automatic language annotation of play (spec §4.3): 64-frame windows are labelled
//! with the one task the oracle sees done in their last part, and given a random training
//! instruction of that task; a per-task quota keeps the labels balanced.

use crate::language::instructions;
use crate::oracle::{tasks, SceneInfo, Task};
use nprandom::NpRandom;

/// Annotation settings (CALVIN's defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnnotateConfig {
    /// Window length in frames.
    pub window: usize,
    /// The task's start point is drawn in `min_prior..max_prior` frames into the window.
    pub min_prior: usize,
    /// Exclusive upper end of the start point's draw.
    pub max_prior: usize,
    /// The task must not be done already this many frames before the window's end.
    pub last_frames: usize,
    /// Windows are tried every `stride` frames.
    pub stride: usize,
    /// Labels per task are capped at this fraction of all frames / 34 (at least one).
    pub quota_fraction: f64,
}

impl Default for AnnotateConfig {
    fn default() -> Self {
        Self { window: 64, min_prior: 16, max_prior: 32, last_frames: 16, stride: 8, quota_fraction: 0.01 }
    }
}

/// One labelled window of a play episode (frame indices into its observations, `end` inclusive).
#[derive(Clone, Debug, PartialEq)]
pub struct Annotation {
    /// First labelled frame.
    pub start: usize,
    /// Last labelled frame.
    pub end: usize,
    /// The task done in the window.
    pub task: Task,
    /// A training instruction of the task.
    pub instruction: String,
}

/// Label windows of `episodes` (each the oracle snapshots of one play episode), in order, with
/// draws from `seed`. Returns (episode index, annotation) pairs.
pub fn annotate(episodes: &[&[SceneInfo]], config: &AnnotateConfig, seed: u64) -> Vec<(usize, Annotation)> {
    let frames: usize = episodes.iter().map(|e| e.len()).sum();
    let quota = ((config.quota_fraction * frames as f64 / Task::ALL.len() as f64) as usize).max(1);
    let mut used = [0usize; 34];
    let mut rng = NpRandom::from_seed(u128::from(seed));
    let mut out = Vec::new();
    for (e, infos) in episodes.iter().enumerate() {
        let mut i = 0;
        while i + config.window < infos.len() {
            let goal = &infos[i + config.window];
            let p = rng.integers(config.min_prior as i64, config.max_prior as i64) as usize;
            let done = tasks(&infos[i + p], goal);
            let mut it = done.iter();
            if let (Some(t), None) = (it.next(), it.next()) {
                let late = !t.check(&infos[i + p], &infos[i + config.window - config.last_frames]);
                if late && used[t.index()] < quota {
                    used[t.index()] += 1;
                    let whole = t.check(&infos[i], goal)
                        && tasks(&infos[i], &infos[i + config.window / 2]).is_empty();
                    let start = if whole { i } else { i + p };
                    let choices = instructions(t);
                    let instruction = choices[rng.rand_index(choices.len())].clone();
                    out.push((e, Annotation { start, end: i + config.window, task: t, instruction }));
                }
            }
            i += config.stride;
        }
    }
    out
}
