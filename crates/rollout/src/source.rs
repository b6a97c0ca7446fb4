//! Where episodes come from: anything that can play one attempt of a task from a seed. The BabyAI
//! levels with their bot implement it here; the tabletop's play in [`crate::tabletop`].

use crate::episode::Episode;
use crate::record::Record;
use gridworld::babyai::levels::level_config;
use gridworld::babyai::{BabyAiEnv, LevelOptions};
use gridworld::EnvError;
use std::fmt;

/// Why a source could not produce an attempt at all (an unsuccessful attempt is not an error).
#[derive(Clone, Debug, PartialEq)]
pub enum SourceError {
    /// A task name the source does not know.
    UnknownTask(String),
    /// The env failed (e.g. generation kept rejecting under a contradictory confound).
    Env {
        /// Task name.
        task: String,
        /// Env seed.
        seed: u64,
        /// What went wrong.
        error: EnvError,
    },
    /// The tabletop failed (e.g. no valid start state).
    Tabletop {
        /// Task name.
        task: String,
        /// Env seed.
        seed: u64,
        /// What went wrong.
        error: tabletop::TabletopError,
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
            Self::Tabletop { task, seed, error } => write!(f, "{task} seed {seed}: {error}"),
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
}

/// BabyAI levels played by the bot (faithful mode: Minigrid's demonstrations).
#[derive(Clone, Debug)]
pub struct BabyAiSource {
    names: Vec<String>,
    envs: Vec<BabyAiEnv>,
}

impl BabyAiSource {
    /// One task per level id, all with `options` (e.g. a confound).
    pub fn new(levels: &[&str], options: &LevelOptions) -> Result<Self, SourceError> {
        let mut envs = Vec::with_capacity(levels.len());
        for &id in levels {
            let config = level_config(id).ok_or_else(|| SourceError::UnknownTask(id.to_string()))?;
            let env = BabyAiEnv::new(config, options.clone()).map_err(|error| SourceError::Env {
                task: id.to_string(),
                seed: 0,
                error,
            })?;
            envs.push(env);
        }
        Ok(Self { names: levels.iter().map(|s| s.to_string()).collect(), envs })
    }
}

/// Append the env's current state to the episode's state columns.
fn push_state(env: &BabyAiEnv, ep: &mut Episode) {
    let e = &env.env;
    let at = ep.grids.len();
    ep.grids.resize(at + ep.grid_bytes(), 0);
    e.grid.encode_into(&mut ep.grids[at..]);
    let (x, y) = e.agent_pos();
    ep.poses.extend_from_slice(&[x as u8, y as u8, e.agent_dir()]);
    ep.carrying.extend_from_slice(&e.carrying().map_or([0; 3], |id| e.grid.obj(id).encode()));
}

impl EpisodeSource for BabyAiSource {
    type Record = Episode;

    fn tasks(&self) -> &[String] {
        &self.names
    }

    fn attempt(&mut self, task: usize, seed: u64, ep: &mut Episode) -> Result<(), SourceError> {
        let name = &self.names[task];
        let env = &mut self.envs[task];
        let err = |error| SourceError::Env { task: name.clone(), seed, error };
        // As a fresh env: LevelGen's remembered locked room must not leak between episodes.
        env.set_memory(None);
        let words = [seed as u32, (seed >> 32) as u32];
        let words = if seed >> 32 == 0 { &words[..1] } else { &words[..] };
        env.reset(Some(words), None).map_err(err)?;
        ep.clear();
        ep.task = task as u32;
        ep.level.clone_from(name);
        ep.seed = seed;
        ep.mission.clone_from(&env.env.mission);
        ep.width = env.env.grid.width() as u32;
        ep.height = env.env.grid.height() as u32;
        ep.max_steps = env.env.config().max_steps;
        ep.success = false;
        push_state(env, ep);
        while let Ok(action) = env.bot_action() {
            let out = env.step(action).map_err(err)?;
            ep.actions.push(action as u8);
            ep.rewards.push(out.reward as f32);
            ep.length += 1;
            push_state(env, ep);
            if out.terminated || out.truncated {
                ep.success = out.terminated && out.reward > 0.0;
                break;
            }
        }
        if ep.success {
            // The reference's extra step: the bot's action once the mission is done.
            if let Ok(action) = env.bot_action() {
                let out = env.step(action).map_err(err)?;
                ep.post_action = Some(action as u32);
                ep.post_reward = Some(out.reward as f32);
            }
        }
        Ok(())
    }
}
