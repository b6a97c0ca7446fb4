//! Episode generation: sources of bot-driven episodes (the BabyAI gridworld now, the tabletop
//! later) and their deterministic, parallel generation into datasets.
//!
//! Layout: [`episode`] (what one episode records, and its byte encoding) → [`source`] (the
//! `EpisodeSource` trait and the BabyAI implementation; [`presets`] names the thesis' datasets) →
//! [`plan`] (which task and seeds episode
//! *i* of a split gets, from the dataset seed alone) → [`generate`] (rayon across episodes, output
//! in episode order, so the bytes do not depend on the number of workers).

pub mod episode;
pub mod generate;
pub mod plan;
pub mod presets;
pub mod source;

pub use episode::Episode;
pub use generate::generate;
pub use plan::{DatasetPlan, Split};
pub use presets::{Preset, BABYAI_PLAY, BABYAI_SMALL};
pub use source::{BabyAiSource, EpisodeSource, SourceError};
