//! The generator configuration: everything that determines a dataset's bytes (and nothing that
//! does not, such as the number of workers or the output directory).

use crate::babyai::BabyAiSource;
use crate::plan::{DatasetPlan, Split};
use crate::presets::Preset;
use crate::tabletop::{TabletopGen, TabletopSource};
use gridworld::babyai::confound::Confound;
use gridworld::babyai::levels::level_config;
use gridworld::babyai::LevelOptions;
use gridworld::{Color, ObjectType};
use serde::{Deserialize, Serialize};
use std::ops::Range;

/// How a dataset is generated. Serialised into every shard and the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenConfig {
    /// The preset it started from, if any (informational).
    pub preset: Option<String>,
    /// Level ids; task id = index.
    pub levels: Vec<String>,
    /// Relative weight of each level.
    pub weights: Vec<f64>,
    /// Confounded `[type, colour]` pairs (e.g. `["key", "red"]`: keys are red, red objects keys).
    pub confound: Vec<[String; 2]>,
    /// Whether missions get a paraphrase (thesis Table 4.8 substitutions).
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
    /// Tile size of rendered frames on the `/frames` channel (none: no frames stored).
    pub frames_tile_size: Option<u32>,
    /// Attempts per episode before generation fails (each from a fresh seed).
    pub max_attempts: u32,
    /// The tabletop's settings; absent for BabyAI datasets (whose `levels` are level ids).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tabletop: Option<TabletopGen>,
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
        let base = Self {
            preset: Some(preset.name.to_string()),
            levels: preset.levels.iter().map(|s| s.to_string()).collect(),
            weights: vec![1.0; preset.levels.len()],
            confound: preset
                .confound
                .iter()
                .map(|(t, c)| [t.name().to_string(), c.name().to_string()])
                .collect(),
            paraphrase: false,
            seed: 0,
            train_episodes: 700_000,
            val_episodes: 40_000,
            train_shards: 16,
            val_shards: 1,
            frames_tile_size: None,
            max_attempts: 100,
            tabletop: None,
        };
        match &preset.tabletop {
            None => base,
            Some(t) => Self {
                train_episodes: t.train_episodes,
                val_episodes: t.val_episodes,
                train_shards: t.train_shards,
                val_shards: t.val_shards,
                // Some tasks have few valid starts (a block on the sliding door's plank).
                max_attempts: 1000,
                tabletop: Some(TabletopGen {
                    mode: t.mode,
                    steps: t.steps,
                    action_noise: 0.05,
                    max_task_steps: 240,
                    cameras: t.cameras.iter().map(|c| c.to_string()).collect(),
                }),
                ..base
            },
        }
    }

    /// Parse the confound pairs.
    pub fn confound_pairs(&self) -> Result<Vec<(ObjectType, Color)>, String> {
        self.confound
            .iter()
            .map(|[t, c]| {
                let ty =
                    ObjectType::from_name(t).ok_or_else(|| format!("confound: unknown object type {t:?}"))?;
                let color = Color::from_name(c).ok_or_else(|| format!("confound: unknown colour {c:?}"))?;
                Ok((ty, color))
            })
            .collect()
    }

    /// Check every field; the message names the one at fault.
    pub fn validate(&self) -> Result<(), String> {
        if self.levels.is_empty() {
            return Err("levels: no levels given".into());
        }
        match &self.tabletop {
            None => {
                if let Some(l) = self.levels.iter().find(|l| level_config(l).is_none()) {
                    return Err(format!("levels: unknown level {l:?} (see `gen-dataset levels`)"));
                }
            }
            Some(t) => {
                t.validate(&self.levels)?;
                let babyai_only = [
                    ("confound", !self.confound.is_empty()),
                    ("paraphrase", self.paraphrase),
                    ("frames_tile_size", self.frames_tile_size.is_some()),
                ];
                if let Some((field, _)) = babyai_only.iter().find(|(_, set)| *set) {
                    return Err(format!("{field}: applies to BabyAI datasets, not the tabletop"));
                }
            }
        }
        if self.levels.len() > u16::MAX as usize {
            return Err("levels: more than 65535 tasks".into());
        }
        if self.weights.len() != self.levels.len() {
            return Err(format!("weights: {} weights for {} levels", self.weights.len(), self.levels.len()));
        }
        DatasetPlan::new(self.seed, self.weights.clone()).map_err(|e| format!("weights: {e}"))?;
        Confound::new(self.confound_pairs()?, false).map_err(|e| format!("confound: {e}"))?;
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
        if self.train_episodes + self.val_episodes == 0 {
            return Err("episodes: the dataset would be empty".into());
        }
        if self.max_attempts == 0 {
            return Err("max_attempts: must be at least 1".into());
        }
        if let Some(t) = self.frames_tile_size {
            if !(1..=64).contains(&t) {
                return Err(format!("frames_tile_size: {t} is not in 1..=64"));
            }
        }
        Ok(())
    }

    /// The BabyAI episode source (validates first).
    pub fn source(&self) -> Result<BabyAiSource, String> {
        self.validate()?;
        if self.tabletop.is_some() {
            return Err("levels: this is a tabletop dataset, not BabyAI".into());
        }
        let confound = Confound::new(self.confound_pairs()?, false)?;
        let options = LevelOptions { confound, ..LevelOptions::default() };
        let levels: Vec<&str> = self.levels.iter().map(String::as_str).collect();
        Ok(BabyAiSource::new(&levels, &options)
            .map_err(|e| e.to_string())?
            .with_frames(self.frames_tile_size))
    }

    /// The tabletop episode source (validates first).
    pub fn tabletop_source(&self) -> Result<TabletopSource, String> {
        self.validate()?;
        let t = self.tabletop.as_ref().ok_or("tabletop: this is a BabyAI dataset")?;
        TabletopSource::new(&self.levels, t).map_err(|e| e.to_string())
    }

    /// Topics of the per-record image channels (the tabletop's cameras; none for BabyAI).
    pub fn image_topics(&self) -> Vec<String> {
        self.tabletop.as_ref().map_or_else(Vec::new, |t| t.image_topics())
    }

    /// The per-episode plan.
    pub fn plan(&self) -> Result<DatasetPlan, String> {
        DatasetPlan::new(self.seed, self.weights.clone())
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
}
