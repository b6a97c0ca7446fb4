//! The BabyAI world: Minigrid's levels played by the bot ([`BabyAiSource`]), their episode message
//! ([`episode`]), frames rendered from stored states ([`render`]) and mission paraphrases
//! ([`paraphrase`]).

pub mod episode;
pub mod paraphrase;
pub mod render;
pub mod replay;

pub use episode::Episode;
pub use replay::ReplaySource;

use crate::record::ImageStream;
use crate::source::{EpisodeSource, SourceError};
use gridworld::babyai::confound::Confound;
use gridworld::babyai::levels::level_config;
use gridworld::babyai::{BabyAiEnv, LevelOptions};
use render::FrameRenderer;
use serde::{Deserialize, Serialize};

/// BabyAI's settings in a generator configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BabyAiGen {
    /// Level ids; task id = index.
    pub levels: Vec<String>,
    /// Confounded `[type, colour]` pairs (e.g. `["key", "red"]`: keys are red, red objects keys).
    pub confound: Vec<[String; 2]>,
    /// Whether missions get a paraphrase (thesis Table 4.8 substitutions).
    pub paraphrase: bool,
    /// Tile size of rendered frames on the `/frames` channel (none: no frames stored).
    pub frames_tile_size: Option<u32>,
}

impl BabyAiGen {
    /// The confound the pairs declare (confounded mode); the error names the field and the pair.
    pub fn confound(&self) -> Result<Confound, String> {
        Confound::from_names(&self.confound, false).map_err(|e| format!("confound: {e}"))
    }

    /// Check every field; the message names the field at fault.
    pub fn validate(&self) -> Result<(), String> {
        if self.levels.is_empty() {
            return Err("levels: no levels given".into());
        }
        if let Some(l) = self.levels.iter().find(|l| level_config(l).is_none()) {
            return Err(format!("levels: unknown level {l:?} (see `gen-dataset levels`)"));
        }
        self.confound()?;
        if let Some(t) = self.frames_tile_size {
            if !(1..=64).contains(&t) {
                return Err(format!("frames_tile_size: {t} is not in 1..=64"));
            }
        }
        Ok(())
    }

    /// The episode source (validates first).
    pub fn source(&self) -> Result<BabyAiSource, String> {
        self.validate()?;
        let confound = self.confound()?;
        let options = LevelOptions { confound, ..LevelOptions::default() };
        let levels: Vec<&str> = self.levels.iter().map(String::as_str).collect();
        Ok(BabyAiSource::new(&levels, &options)
            .map_err(|e| e.to_string())?
            .with_frames(self.frames_tile_size))
    }
}

/// BabyAI levels played by the bot (faithful mode: Minigrid's demonstrations).
#[derive(Clone, Debug)]
pub struct BabyAiSource {
    names: Vec<String>,
    envs: Vec<BabyAiEnv>,
    /// Renders the `/frames` stream, if the dataset stores frames.
    frames: Option<FrameRenderer>,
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
                error: error.to_string(),
            })?;
            envs.push(env);
        }
        Ok(Self { names: levels.iter().map(|s| s.to_string()).collect(), envs, frames: None })
    }

    /// The same source, also giving each episode's frames rendered at `tile_size` (none: no
    /// frames).
    pub fn with_frames(self, tile_size: Option<u32>) -> Self {
        Self { frames: tile_size.map(|t| FrameRenderer::new(t as usize)), ..self }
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
        let err = |error: gridworld::EnvError| SourceError::Env {
            task: name.clone(),
            seed,
            error: error.to_string(),
        };
        // As a fresh env: LevelGen's remembered locked room must not leak between episodes.
        env.clear_memory();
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

    fn image_streams<'a>(&'a mut self, ep: &'a Episode) -> &'a [ImageStream] {
        match &mut self.frames {
            Some(frames) => std::slice::from_ref(frames.render(ep)),
            None => &[],
        }
    }
}
