//! Episodes given in memory (an import, e.g. from Minari), played back where a dataset's plan
//! asks for them, so the dataset they came from is rebuilt shard for shard.

use super::{BabyAiSource, Episode};
use crate::record::ImageStream;
use crate::source::{EpisodeSource, SourceError};
use std::collections::HashMap;
use std::sync::Arc;

/// A [`BabyAiSource`] whose attempts are looked up instead of played: the episode stored for
/// (task, env seed) succeeds, any other attempt fails (the attempts an episode's `retries`
/// discarded). Frames, where the dataset stores them, are rendered from the stored states as in
/// generation.
#[derive(Clone, Debug)]
pub struct ReplaySource {
    inner: BabyAiSource,
    episodes: Arc<HashMap<(u32, u64), Episode>>,
}

impl ReplaySource {
    /// Play back `episodes` for the tasks of `inner`; refuses an episode whose task or level is
    /// not the dataset's, one that fails validation, or two with the same task and seed.
    pub fn new(inner: BabyAiSource, episodes: Vec<Episode>) -> Result<Self, String> {
        let mut map = HashMap::with_capacity(episodes.len());
        for ep in episodes {
            let at = format!("episode {} {}", ep.split, ep.index);
            let Some(name) = inner.tasks().get(ep.task as usize) else {
                return Err(format!(
                    "{at}: task {} is not one of the dataset's {}",
                    ep.task,
                    inner.tasks().len()
                ));
            };
            if *name != ep.level {
                return Err(format!(
                    "{at}: level {:?}, but the dataset's task {} is {name:?}",
                    ep.level, ep.task
                ));
            }
            ep.validate().map_err(|e| format!("{at}: {e}"))?;
            if !ep.success {
                return Err(format!("{at}: not a successful episode (datasets hold successes only)"));
            }
            if let Some(other) = map.insert((ep.task, ep.seed), ep) {
                return Err(format!(
                    "episode {} {} and another: the same task and seed {}",
                    other.split, other.index, other.seed
                ));
            }
        }
        Ok(Self { inner, episodes: Arc::new(map) })
    }

    /// The number of episodes held.
    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }
}

impl EpisodeSource for ReplaySource {
    type Record = Episode;

    fn tasks(&self) -> &[String] {
        self.inner.tasks()
    }

    fn attempt(&mut self, task: usize, seed: u64, out: &mut Episode) -> Result<(), SourceError> {
        match self.episodes.get(&(task as u32, seed)) {
            Some(ep) => out.clone_from(ep),
            None => {
                out.clear();
                out.success = false;
            }
        }
        Ok(())
    }

    fn image_streams<'a>(&'a mut self, ep: &'a Episode) -> &'a [ImageStream] {
        self.inner.image_streams(ep)
    }
}
