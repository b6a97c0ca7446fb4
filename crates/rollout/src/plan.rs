//! What episode *i* of a split is: its task and the env seeds of its attempts, drawn from a
//! random stream that depends only on (dataset seed, split, i).

use nprandom::NpRandom;

/// A dataset split.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Split {
    /// Training episodes.
    Train,
    /// Validation episodes.
    Val,
}

impl Split {
    /// `"train"` or `"val"`.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
        }
    }
}

/// The dataset-wide choices every episode is derived from.
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetPlan {
    /// The dataset seed.
    pub seed: u64,
    /// Relative weight of each task (index = task id).
    pub weights: Vec<f64>,
    /// Attempts per episode (each from a fresh seed) before generation fails.
    pub max_attempts: u32,
    /// Whether episodes get a paraphrased mission.
    pub paraphrase: bool,
}

impl DatasetPlan {
    /// A plan; errors if there are no tasks or a weight is negative, not finite, or all are zero.
    pub fn new(seed: u64, weights: Vec<f64>) -> Result<Self, String> {
        if weights.is_empty() {
            return Err("the dataset has no tasks".into());
        }
        if let Some((k, w)) = weights.iter().enumerate().find(|(_, w)| !w.is_finite() || **w < 0.0) {
            return Err(format!("task {k} has weight {w}; weights must be finite and >= 0"));
        }
        if weights.iter().all(|&w| w == 0.0) {
            return Err("every task has weight 0".into());
        }
        Ok(Self { seed, weights, max_attempts: 100, paraphrase: false })
    }

    /// The random stream of episode `i` of `split`: numpy's `SeedSequence` over the words of
    /// (seed, split, i), so episodes are independent of each other and of how they are scheduled.
    pub fn episode_rng(&self, split: Split, i: u64) -> NpRandom {
        let s = self.seed;
        let words = [s as u32, (s >> 32) as u32, split as u32, i as u32, (i >> 32) as u32];
        NpRandom::from_seed_words(&words)
    }

    /// The paraphrase stream of episode `i` of `split` (separate, so paraphrasing changes nothing
    /// else).
    pub fn paraphrase_rng(&self, split: Split, i: u64) -> NpRandom {
        let s = self.seed;
        let words = [s as u32, (s >> 32) as u32, split as u32, i as u32, (i >> 32) as u32, 1];
        NpRandom::from_seed_words(&words)
    }

    /// Draw a task by weight.
    pub fn draw_task(&self, rng: &mut NpRandom) -> usize {
        let total: f64 = self.weights.iter().sum();
        let u = rng.uniform(0.0, total);
        let mut acc = 0.0;
        for (k, &w) in self.weights.iter().enumerate() {
            acc += w;
            if u < acc && w > 0.0 {
                return k;
            }
        }
        // Rounding at the top end: the last task with weight.
        self.weights.iter().rposition(|&w| w > 0.0).expect("some weight is positive")
    }

    /// Draw an env seed for one attempt.
    pub fn draw_seed(rng: &mut NpRandom) -> u64 {
        rng.integers(0, i64::MAX) as u64
    }
}
