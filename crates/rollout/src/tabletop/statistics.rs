//! Normalisation statistics of a tabletop dataset's training split, written into its manifest.

use super::{TabletopRecord, ACTION, ROBOT_OBS, SCENE_OBS};
use crate::shard::{ChunkBuffer, DataError, Shard};
use serde::{Deserialize, Serialize};

/// Mean and standard deviation of each entry of a vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    /// Means.
    pub mean: Vec<f64>,
    /// Standard deviations (population).
    pub std: Vec<f64>,
}

/// Smallest and largest value of each entry of a vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// Minima.
    pub min: Vec<f64>,
    /// Maxima.
    pub max: Vec<f64>,
}

/// Normalisation statistics of a tabletop dataset's training split (CALVIN's `statistics.yaml`:
/// observation mean/std, action bounds), written into the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TabletopStatistics {
    /// States counted.
    pub states: u64,
    /// Of `robot_obs` (15).
    pub robot_obs: MeanStd,
    /// Of `scene_obs` (24).
    pub scene_obs: MeanStd,
    /// Of the absolute actions (7).
    pub actions: Bounds,
    /// Of the relative actions (7).
    pub rel_actions: Bounds,
}

/// Running sums for [`MeanStd`].
struct Moments {
    n: u64,
    sum: Vec<f64>,
    sq: Vec<f64>,
}

impl Moments {
    fn new(dim: usize) -> Self {
        Self { n: 0, sum: vec![0.0; dim], sq: vec![0.0; dim] }
    }

    fn add(&mut self, values: &[f64]) {
        let dim = self.sum.len();
        for row in values.chunks_exact(dim) {
            self.n += 1;
            for ((s, q), v) in self.sum.iter_mut().zip(&mut self.sq).zip(row) {
                *s += v;
                *q += v * v;
            }
        }
    }

    fn finish(&self) -> MeanStd {
        let n = self.n.max(1) as f64;
        let mean: Vec<f64> = self.sum.iter().map(|s| s / n).collect();
        let std = self.sq.iter().zip(&mean).map(|(q, m)| (q / n - m * m).max(0.0).sqrt()).collect();
        MeanStd { mean, std }
    }
}

fn bounds(b: &mut Bounds, values: &[f64]) {
    for row in values.chunks_exact(b.min.len()) {
        for ((lo, hi), v) in b.min.iter_mut().zip(&mut b.max).zip(row) {
            *lo = lo.min(*v);
            *hi = hi.max(*v);
        }
    }
}

/// Statistics of the episodes of `shards`, in order (so the sums, and the bytes, are the same
/// for any schedule).
pub fn statistics(shards: &[&Shard]) -> Result<TabletopStatistics, DataError> {
    let (mut robot, mut scene) = (Moments::new(ROBOT_OBS), Moments::new(SCENE_OBS));
    let empty = || Bounds { min: vec![f64::INFINITY; ACTION], max: vec![f64::NEG_INFINITY; ACTION] };
    let (mut actions, mut rel) = (empty(), empty());
    let mut buf = ChunkBuffer::default();
    for shard in shards {
        for k in 0..shard.len() {
            let rec: TabletopRecord = shard.record_with(k, &mut buf)?;
            robot.add(&rec.episode.robot_obs);
            scene.add(&rec.episode.scene_obs);
            bounds(&mut actions, &rec.episode.actions);
            bounds(&mut rel, &rec.episode.rel_actions);
        }
    }
    Ok(TabletopStatistics {
        states: robot.n,
        robot_obs: robot.finish(),
        scene_obs: scene.finish(),
        actions,
        rel_actions: rel,
    })
}
