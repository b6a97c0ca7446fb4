//! Episode generation and storage: sources of scripted episodes (BabyAI bot demonstrations, the
//! tabletop's play), their deterministic parallel generation, and MCAP shards to read them from.
//!
//! Layout, in data-flow order: [`source`] (the `EpisodeSource` trait and the BabyAI bot source;
//! [`tabletop`] the tabletop's source and record; [`presets`] names the datasets) → [`plan`] (which task and seeds episode *i* of a split
//! gets, from the dataset seed alone; [`paraphrase`] its reworded mission) → [`generate`] (rayon
//! across episodes, output in episode order) → [`record`] (what a shard stores per episode; [`episode`] the BabyAI
//! message, [`schema`] descriptors and Foxglove's image) → [`shard`] (MCAP files, one chunk per
//! episode, an episode index) → [`dataset`] (directories of shards: resumable runs in parts,
//! `manifest.json`, reading) with [`config`] (what determines the bytes) and [`render`] (frames
//! from stored states).

#![warn(missing_docs)]

pub mod cli;
pub mod config;
pub mod dataset;
pub mod episode;
pub mod generate;
pub mod paraphrase;
pub mod plan;
pub mod presets;
pub mod record;
pub mod render;
pub mod schema;
pub mod shard;
pub mod source;
pub mod tabletop;

pub use config::{GenConfig, ShardSpec};
pub use dataset::{finalize, run, Dataset, GenError, Manifest, RunOptions, RunReport};
pub use episode::Episode;
pub use generate::{episode, episode_into, generate};
pub use plan::{DatasetPlan, Split};
pub use presets::{Preset, BABYAI_PLAY, BABYAI_SMALL, PRESETS, TABLETOP_LANG, TABLETOP_PLAY};
pub use record::{ImageStream, Record};
pub use shard::{DataError, IndexEntry, Shard, ShardMeta};
pub use source::{BabyAiSource, EpisodeSource, SourceError};
pub use tabletop::{TabletopEpisode, TabletopGen, TabletopMode, TabletopRecord, TabletopSource};
