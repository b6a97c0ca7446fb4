//! The stored configuration of format version 1, read so that datasets generated before the
//! world became one field still open: BabyAI's settings at the top level, the tabletop's in an
//! optional `tabletop` part, and `levels` holding either world's task names.

use super::{GenConfig, World};
use crate::babyai::BabyAiGen;
use crate::tabletop::TabletopGen;
use serde::Deserialize;

/// A version-1 configuration, as stored.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenConfigV1 {
    /// The preset it started from, if any.
    pub preset: Option<String>,
    /// Task names: BabyAI level ids, or the tabletop's tasks.
    pub levels: Vec<String>,
    /// Relative weight of each task.
    pub weights: Vec<f64>,
    /// Confounded `[type, colour]` pairs (BabyAI).
    pub confound: Vec<[String; 2]>,
    /// Whether missions get a paraphrase (BabyAI).
    pub paraphrase: bool,
    /// Dataset seed.
    pub seed: u64,
    /// Training episodes.
    pub train_episodes: u64,
    /// Validation episodes.
    pub val_episodes: u64,
    /// Training shards.
    pub train_shards: u32,
    /// Validation shards.
    pub val_shards: u32,
    /// Tile size of the `/frames` channel (BabyAI).
    pub frames_tile_size: Option<u32>,
    /// Attempts per episode.
    pub max_attempts: u32,
    /// The tabletop's settings, without their tasks (which were `levels`); absent for BabyAI.
    #[serde(default)]
    pub tabletop: Option<TabletopGen>,
}

impl From<GenConfigV1> for GenConfig {
    fn from(c: GenConfigV1) -> Self {
        let world = match c.tabletop {
            None => World::BabyAi(BabyAiGen {
                levels: c.levels,
                confound: c.confound,
                paraphrase: c.paraphrase,
                frames_tile_size: c.frames_tile_size,
            }),
            Some(t) => World::Tabletop(TabletopGen { tasks: c.levels, ..t }),
        };
        Self {
            preset: c.preset,
            world,
            weights: c.weights,
            seed: c.seed,
            train_episodes: c.train_episodes,
            val_episodes: c.val_episodes,
            train_shards: c.train_shards,
            val_shards: c.val_shards,
            max_attempts: c.max_attempts,
        }
    }
}
