//! The generator configuration: everything that determines a dataset's bytes (and nothing that
//! does not, such as the number of workers or the output directory). The world's own settings,
//! its task list among them, are one [`World`]; what the stored layout was before that is read by
//! [`v1`].

pub mod v1;

use crate::babyai::BabyAiGen;
use crate::plan::{DatasetPlan, Split};
use crate::presets::{Preset, PresetWorld};
use crate::tabletop::TabletopGen;
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// How a dataset is generated. Serialised into every shard, `config.json` and the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenConfig {
    /// The preset it started from, if any (informational).
    pub preset: Option<String>,
    /// The world the episodes are played in, with its settings and task list.
    pub world: World,
    /// Relative weight of each task.
    pub weights: Vec<f64>,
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
    /// Attempts per episode before generation fails (each from a fresh seed).
    pub max_attempts: u32,
}

/// The world a dataset's episodes are played in, with its own settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum World {
    /// BabyAI levels played by the bot.
    #[serde(rename = "babyai")]
    BabyAi(BabyAiGen),
    /// Play on the tabletop.
    #[serde(rename = "tabletop")]
    Tabletop(TabletopGen),
}

/// One shard to produce: its split, number and episode range.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ShardSpec {
    /// Its split.
    pub split: Split,
    /// Its number within the split.
    pub shard: u32,
    /// Shards in the split.
    pub num_shards: u32,
    /// Episode indices (within the split).
    pub episodes: Range<u64>,
}

impl ShardSpec {
    /// File name, e.g. `train-00003-of-00016.mcap`.
    pub fn file_name(&self) -> String {
        format!("{}-{:05}-of-{:05}.mcap", self.split.name(), self.shard, self.num_shards)
    }
}

impl GenConfig {
    /// The dataset of `preset`, seed 0: for BabyAI the thesis' 700,000 + 40,000 episodes in
    /// 16 + 1 shards; for the tabletop CALVIN scene D's size (see [`Preset`]).
    pub fn from_preset(preset: &Preset) -> Self {
        let levels: Vec<String> = preset.tasks.iter().map(|s| s.to_string()).collect();
        let base = Self {
            preset: Some(preset.name.to_string()),
            weights: vec![1.0; levels.len()],
            world: World::BabyAi(BabyAiGen {
                levels: levels.clone(),
                confound: preset.options().confound.names(),
                paraphrase: false,
                frames_tile_size: None,
            }),
            seed: 0,
            train_episodes: 700_000,
            val_episodes: 40_000,
            train_shards: 16,
            val_shards: 1,
            max_attempts: 100,
        };
        match &preset.world {
            PresetWorld::BabyAi { .. } => base,
            PresetWorld::Tabletop(t) => Self {
                train_episodes: t.train_episodes,
                val_episodes: t.val_episodes,
                train_shards: t.train_shards,
                val_shards: t.val_shards,
                // Some tasks have few valid starts (a block on the sliding door's plank).
                max_attempts: 1000,
                world: World::Tabletop(TabletopGen {
                    tasks: levels,
                    mode: t.mode,
                    steps: t.steps,
                    action_noise: 0.05,
                    max_task_steps: 240,
                    cameras: t.cameras.iter().map(|c| c.to_string()).collect(),
                    scenes: vec!["D".to_string()],
                }),
                ..base
            },
        }
    }

    /// Task names, task id = index: BabyAI level ids or tabletop task names.
    pub fn tasks(&self) -> &[String] {
        match &self.world {
            World::BabyAi(b) => &b.levels,
            World::Tabletop(t) => &t.tasks,
        }
    }

    /// Check every field; the message names the one at fault.
    pub fn validate(&self) -> Result<(), String> {
        match &self.world {
            World::BabyAi(b) => b.validate()?,
            World::Tabletop(t) => t.validate()?,
        }
        let tasks = self.tasks().len();
        if tasks > u16::MAX as usize {
            return Err("levels: more than 65535 tasks".into());
        }
        if self.weights.len() != tasks {
            return Err(format!("weights: {} weights for {tasks} levels", self.weights.len()));
        }
        DatasetPlan::new(self.seed, self.weights.clone()).map_err(|e| format!("weights: {e}"))?;
        for (split, n, shards) in
            [("train", self.train_episodes, self.train_shards), ("val", self.val_episodes, self.val_shards)]
        {
            if n > 0 && shards == 0 {
                return Err(format!("{split}_shards: 0 shards for {n} episodes"));
            }
            if shards as u64 > n.max(1) {
                return Err(format!("{split}_shards: {shards} shards for only {n} episodes"));
            }
        }
        match self.train_episodes.checked_add(self.val_episodes) {
            Some(0) => return Err("episodes: the dataset would be empty".into()),
            Some(n) if n <= crate::shard::MAX_EPISODES => {}
            _ => {
                return Err(format!(
                    "episodes: {} train + {} val episodes is over the {} a dataset can index",
                    self.train_episodes,
                    self.val_episodes,
                    crate::shard::MAX_EPISODES
                ))
            }
        }
        if self.max_attempts == 0 {
            return Err("max_attempts: must be at least 1".into());
        }
        Ok(())
    }

    /// Tile size of the rendered frames on the `/frames` channel (BabyAI datasets that store them).
    pub fn frames_tile_size(&self) -> Option<u32> {
        match &self.world {
            World::BabyAi(b) => b.frames_tile_size,
            World::Tabletop(_) => None,
        }
    }

    /// Topics of the per-record image channels besides `/frames` (the tabletop's cameras).
    pub fn image_topics(&self) -> Vec<String> {
        match &self.world {
            World::BabyAi(_) => Vec::new(),
            World::Tabletop(t) => t.image_topics(),
        }
    }

    /// The per-episode plan: task weights, attempts, and (BabyAI) paraphrases.
    pub fn plan(&self) -> Result<DatasetPlan, String> {
        let mut plan = DatasetPlan::new(self.seed, self.weights.clone())?;
        plan.max_attempts = self.max_attempts;
        plan.paraphrase = matches!(&self.world, World::BabyAi(b) if b.paraphrase);
        Ok(plan)
    }

    /// Every shard of the dataset: training shards, then validation shards. Episodes are split
    /// into contiguous, near-equal ranges.
    pub fn shards(&self) -> Vec<ShardSpec> {
        let mut out = Vec::new();
        for (split, n, shards) in [
            (Split::Train, self.train_episodes, self.train_shards),
            (Split::Val, self.val_episodes, self.val_shards),
        ] {
            if n == 0 {
                continue;
            }
            let s = shards as u64;
            for k in 0..s {
                out.push(ShardSpec {
                    split,
                    shard: k as u32,
                    num_shards: shards,
                    episodes: k * n / s..(k + 1) * n / s,
                });
            }
        }
        out
    }

    /// The configuration as canonical JSON (what shards and the manifest store).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("config serialises")
    }

    /// A stored configuration in either layout: this one, or [`v1`]'s (no `world`).
    pub fn from_stored(value: serde_json::Value) -> Result<Self, serde_json::Error> {
        if value.get("world").is_some() {
            serde_json::from_value(value)
        } else {
            serde_json::from_value::<v1::GenConfigV1>(value).map(Self::from)
        }
    }
}

/// Deserialise a stored configuration in either layout (for fields of stored documents).
pub fn deserialize_stored<'de, D: serde::Deserializer<'de>>(d: D) -> Result<GenConfig, D::Error> {
    GenConfig::from_stored(serde_json::Value::deserialize(d)?).map_err(serde::de::Error::custom)
}
