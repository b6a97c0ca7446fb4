//! Where episodes come from: anything that can play one attempt of a task from a seed, and give
//! the image streams a shard stores beside it. Each world implements it in its module
//! ([`crate::babyai`], [`crate::tabletop`]).

use crate::record::{ImageStream, Record};
use std::fmt;

/// Why a source could not produce an attempt at all (an unsuccessful attempt is not an error).
#[derive(Clone, Debug, PartialEq)]
pub enum SourceError {
    /// A task name the source does not know.
    UnknownTask(String),
    /// The world's env failed (BabyAI: generation kept rejecting under a contradictory
    /// confound; the tabletop: no valid start state).
    Env {
        /// Task name.
        task: String,
        /// Env seed.
        seed: u64,
        /// What went wrong, in the world's words.
        error: String,
    },
    /// No attempt succeeded within the retry budget.
    NoSuccess {
        /// Task name.
        task: String,
        /// Episode index in its split.
        episode: u64,
        /// Attempts made.
        attempts: u32,
    },
}

impl fmt::Display for SourceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnknownTask(t) => write!(f, "unknown task {t:?}"),
            Self::Env { task, seed, error } => write!(f, "{task} seed {seed}: {error}"),
            Self::NoSuccess { task, episode, attempts } => {
                write!(f, "episode {episode} ({task}): no successful attempt in {attempts}")
            }
        }
    }
}

impl std::error::Error for SourceError {}

/// A generator of episodes for a fixed list of tasks.
pub trait EpisodeSource: Clone + Send {
    /// What an episode is stored as.
    type Record: Record;

    /// Task names; a task id is an index into this list.
    fn tasks(&self) -> &[String];

    /// Play one attempt of `task` from env seed `seed`, as if in a fresh env, into `out` (whose
    /// buffers are reused). Sets everything but the identity ([`Record::set_identity`]) and the
    /// paraphrase.
    fn attempt(&mut self, task: usize, seed: u64, out: &mut Self::Record) -> Result<(), SourceError>;

    /// The image streams a shard stores beside `rec`: recorded during the attempt (the tabletop's
    /// cameras) or rendered from its stored states now (BabyAI frames).
    fn image_streams<'a>(&'a mut self, rec: &'a Self::Record) -> &'a [ImageStream];
}
