//! Episode generation and storage: sources of scripted episodes (BabyAI bot demonstrations, the
//! tabletop's play), their deterministic parallel generation, and MCAP shards to read them from.
//!
//! A generic core, in data-flow order: [`source`] (the `EpisodeSource` trait) and [`presets`]
//! (named datasets) → [`plan`] (which task and seeds episode *i* of a split gets, from the dataset
//! seed alone) → [`generate`](mod@generate) (rayon across episodes, output in episode order) → [`record`] (what
//! a shard stores per episode: a message and image streams; [`schema`] the descriptors and
//! Foxglove's image) → [`shard`] (MCAP files, one chunk per episode, an episode index) →
//! [`dataset`] (directories of shards: resumable runs in parts, `manifest.json`, reading, with
//! [`atomic`] writes), with [`config`] (what determines the bytes) and [`cli`] (the flags).
//!
//! One module per world implements the source and the record: [`babyai`] (the bot's
//! demonstrations, their message, frames rendered from stored states, paraphrases) and
//! [`tabletop`] (play and language windows, their message and cameras, normalisation statistics).

#![warn(missing_docs)]

pub mod atomic;
pub mod babyai;
pub mod cli;
pub mod config;
pub mod dataset;
pub mod generate;
pub mod plan;
pub mod presets;
pub mod record;
pub mod schema;
pub mod shard;
pub mod source;
pub mod tabletop;

pub use babyai::{BabyAiSource, Episode, ReplaySource};
pub use config::{GenConfig, ShardSpec};
pub use dataset::{finalize, import_babyai, run, Dataset, GenError, Manifest, RunOptions, RunReport};
pub use generate::{episode, episode_into, generate};
pub use plan::{DatasetPlan, Split};
pub use presets::{Preset, PresetWorld, BABYAI_PLAY, BABYAI_SMALL, PRESETS, TABLETOP_LANG, TABLETOP_PLAY};
pub use record::{FrameChunks, ImageStream, Record};
pub use shard::{DataError, IndexEntry, Shard, ShardMeta};
pub use source::{EpisodeSource, SourceError};
pub use tabletop::{TabletopEpisode, TabletopGen, TabletopMode, TabletopRecord, TabletopSource};
