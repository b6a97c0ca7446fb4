//! Episode generation and storage: sources of bot-driven episodes (the BabyAI gridworld now, the
//! tabletop later), their deterministic parallel generation, and MCAP shards to read them from.
//!
//! Layout, in data-flow order: [`source`] (the `EpisodeSource` trait and the BabyAI bot source;
//! [`presets`] names the thesis' datasets) → [`plan`] (which task and seeds episode *i* of a split
//! gets, from the dataset seed alone; [`paraphrase`] its reworded mission) → [`generate`] (rayon
//! across episodes, output in episode order) → [`episode`] (what is recorded, the protobuf
//! message; [`schema`] its descriptor and Foxglove's image) → [`shard`] (MCAP files, one chunk per
//! episode, an episode index) → [`dataset`] (directories of shards: resumable runs in parts,
//! `manifest.json`, reading) with [`config`] (what determines the bytes) and [`render`] (frames
//! from stored states).

pub mod cli;
pub mod config;
pub mod dataset;
pub mod episode;
pub mod generate;
pub mod paraphrase;
pub mod plan;
pub mod presets;
pub mod render;
pub mod schema;
pub mod shard;
pub mod source;

pub use config::{GenConfig, ShardSpec};
pub use dataset::{finalize, run, Dataset, GenError, Manifest, RunOptions, RunReport};
pub use episode::Episode;
pub use generate::{episode, episode_into, generate};
pub use plan::{DatasetPlan, Split};
pub use presets::{Preset, BABYAI_PLAY, BABYAI_SMALL, PRESETS};
pub use shard::{DataError, IndexEntry, Shard, ShardMeta};
pub use source::{BabyAiSource, EpisodeSource, SourceError};
