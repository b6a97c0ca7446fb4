//! Many levels stepped together across cores (rayon), writing into caller-owned buffers, with
//! gymnasium's *same-step* auto-reset: an env whose episode ends is reset within the same `step`,
//! its final observation is written to a separate buffer, and the returned observation is the new
//! episode's first.

use super::bot::{BotError, BotMode};
use super::{BabyAiEnv, LevelOptions, Solution};
use crate::babyai::levels::LevelConfig;
use crate::env::{Action, EnvError};
use rayon::prelude::*;

/// Little-endian 32-bit words of `seed + offset` (seeds up to 128 bits).
fn seed_words(seed: u128, offset: usize) -> Vec<u32> {
    let s = seed.wrapping_add(offset as u128);
    let mut words: Vec<u32> = (0..4).map(|k| (s >> (32 * k)) as u32).collect();
    while words.len() > 1 && words.last() == Some(&0) {
        words.pop();
    }
    words
}

/// Let the bot play one episode per seed, in parallel: each seed's level as the first reset of a
/// fresh env would generate it (LevelGen's remembered locked room is cleared), so the results do
/// not depend on the number of threads.
pub fn solve_seeds(
    config: &LevelConfig,
    options: &LevelOptions,
    mode: BotMode,
    seeds: &[u128],
) -> Result<Vec<Solution>, EnvError> {
    let mut proto = BabyAiEnv::new(config.clone(), options.clone())?;
    proto.set_bot_mode(mode);
    seeds
        .par_iter()
        .map_init(
            || proto.clone(),
            |env, &seed| {
                env.clear_memory();
                env.reset(Some(&seed_words(seed, 0)), None)?;
                env.solve()
            },
        )
        .collect()
}

/// Envs per rayon task: a step is ~0.1-1 µs, so smaller tasks cost more to schedule than to run.
const MIN_ENVS_PER_TASK: usize = 32;

/// The most envs one `VecEnv` holds: a bound that turns a mistyped count into an error instead of
/// an allocation the machine cannot make.
pub const MAX_ENVS: usize = 1 << 16;

/// `num_envs` copies of one level.
#[derive(Clone, Debug)]
pub struct VecEnv {
    envs: Vec<BabyAiEnv>,
    view: usize,
    autoreset: bool,
}

/// Per-env output buffers of one `step`, each of length `num_envs` (images `num_envs * V * V * 3`).
#[derive(Debug)]
pub struct StepBuffers<'a> {
    /// Observation images after the step (the new episode's first where one ended).
    pub obs: &'a mut [u8],
    /// Agent directions, matching `obs`.
    pub directions: &'a mut [i64],
    /// Rewards of the step.
    pub rewards: &'a mut [f64],
    /// Episode ended by success, failure or a goal/lava tile.
    pub terminated: &'a mut [bool],
    /// Episode ended by the step limit.
    pub truncated: &'a mut [bool],
    /// Final observation of episodes that ended (left untouched elsewhere).
    pub final_obs: &'a mut [u8],
}

impl VecEnv {
    /// `num_envs` levels; env `i` is reset with `seed + i` (gymnasium's vector seeding), or from
    /// the default stream if `seed` is `None`.
    pub fn new(
        config: LevelConfig,
        options: LevelOptions,
        num_envs: usize,
        seed: Option<u128>,
    ) -> Result<Self, EnvError> {
        if num_envs == 0 || num_envs > MAX_ENVS {
            return Err(EnvError::InvalidArgument {
                name: "num_envs",
                reason: format!("must be in 1..={MAX_ENVS}, got {num_envs}"),
            });
        }
        let view = options.agent_view_size;
        let proto = BabyAiEnv::new(config, options)?;
        let mut v = Self { envs: vec![proto; num_envs], view, autoreset: true };
        v.reset(seed, None)?;
        Ok(v)
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether there are no envs (never: `new` needs at least one).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The envs, for reading state (missions, poses).
    pub fn envs(&self) -> &[BabyAiEnv] {
        &self.envs
    }

    /// The envs, mutably (e.g. for an expert to act on).
    pub fn envs_mut(&mut self) -> &mut [BabyAiEnv] {
        &mut self.envs
    }

    /// Whether ended episodes reset within `step` (the default). Without it an ended env stays as it
    /// ended and can be stepped further, as a Minigrid env can (evaluation stops each env itself).
    pub fn set_autoreset(&mut self, autoreset: bool) {
        self.autoreset = autoreset;
    }

    /// Whether ended episodes reset within `step`.
    pub fn autoreset(&self) -> bool {
        self.autoreset
    }

    /// Reset env `i` with `seeds[i]`, in parallel (observations into `obs` if given), e.g. for
    /// evaluation seeds that are not consecutive.
    pub fn reset_seeds(&mut self, seeds: &[u128], obs: Option<&mut [u8]>) -> Result<(), EnvError> {
        if seeds.len() != self.envs.len() {
            return Err(EnvError::InvalidArgument {
                name: "seeds",
                reason: format!("has length {}, expected num_envs = {}", seeds.len(), self.envs.len()),
            });
        }
        let n = self.view * self.view * 3;
        let reset_one = |(env, &s): (&mut BabyAiEnv, &u128), out: Option<&mut [u8]>| {
            env.reset(Some(&seed_words(s, 0)), out)
        };
        match obs {
            Some(obs) => {
                assert_eq!(obs.len(), n * self.envs.len(), "reset_seeds: wrong obs buffer length");
                self.envs
                    .par_iter_mut()
                    .zip(seeds.par_iter())
                    .zip(obs.par_chunks_mut(n))
                    .map(|(e, o)| reset_one(e, Some(o)))
                    .collect()
            }
            None => self.envs.par_iter_mut().zip(seeds.par_iter()).map(|e| reset_one(e, None)).collect(),
        }
    }

    /// Minigrid's encoding `(type, colour, state)` of the cell in front of each agent, into `out`
    /// (`num_envs * 3`): what the agent faces, e.g. to score reaching a distractor.
    pub fn front_cells(&self, out: &mut [u8]) {
        assert_eq!(out.len(), 3 * self.envs.len(), "front_cells: buffer length must be 3 x num_envs");
        for (env, slot) in self.envs.iter().zip(out.chunks_mut(3)) {
            let (x, y) = env.env.front_pos();
            let code = if env.env.grid.in_bounds(x, y) {
                env.env.grid.encode_cell(x as usize, y as usize)
            } else {
                [0, 0, 0]
            };
            slot.copy_from_slice(&code);
        }
    }

    /// The grid position `(x, y)` of the cell in front of each agent, into `out` (`num_envs * 2`):
    /// where the agent faces, e.g. to score reaching a region.
    pub fn front_positions(&self, out: &mut [i64]) {
        assert_eq!(out.len(), 2 * self.envs.len(), "front_positions: buffer length must be 2 x num_envs");
        for (env, slot) in self.envs.iter().zip(out.chunks_mut(2)) {
            let (x, y) = env.env.front_pos();
            slot.copy_from_slice(&[x, y]);
        }
    }

    /// Reset every env (env `i` with `seed + i` if a seed is given), in parallel; observations go
    /// to `obs` (`num_envs * V * V * 3`) if given.
    pub fn reset(&mut self, seed: Option<u128>, obs: Option<&mut [u8]>) -> Result<(), EnvError> {
        let n = self.view * self.view * 3;
        let reset_one = |(i, env): (usize, &mut BabyAiEnv), out: Option<&mut [u8]>| {
            let words = seed.map(|s| seed_words(s, i));
            env.reset(words.as_deref(), out)
        };
        match obs {
            Some(obs) => {
                assert_eq!(obs.len(), n * self.envs.len(), "reset: wrong obs buffer length");
                self.envs
                    .par_iter_mut()
                    .enumerate()
                    .zip(obs.par_chunks_mut(n))
                    .map(|(e, o)| reset_one(e, Some(o)))
                    .collect::<Result<(), _>>()
            }
            None => {
                self.envs.par_iter_mut().enumerate().map(|e| reset_one(e, None)).collect::<Result<(), _>>()
            }
        }
    }

    /// Step env `i` with `actions[i]`, all in parallel; ended episodes reset in the same step.
    /// Errors name the first env whose action was invalid; buffers may then be partly written.
    pub fn step(&mut self, actions: &[i64], out: StepBuffers<'_>) -> Result<(), (usize, EnvError)> {
        let k = self.envs.len();
        let n = self.view * self.view * 3;
        assert!(
            actions.len() == k
                && out.obs.len() == n * k
                && out.final_obs.len() == n * k
                && out.directions.len() == k
                && out.rewards.len() == k
                && out.terminated.len() == k
                && out.truncated.len() == k,
            "step: buffer lengths must match num_envs"
        );
        let StepBuffers { obs, directions, rewards, terminated, truncated, final_obs } = out;
        let autoreset = self.autoreset;
        self.envs
            .par_iter_mut()
            .with_min_len(MIN_ENVS_PER_TASK)
            .zip(actions.par_iter())
            .zip(obs.par_chunks_mut(n))
            .zip(final_obs.par_chunks_mut(n))
            .zip(directions.par_iter_mut())
            .zip(rewards.par_iter_mut())
            .zip(terminated.par_iter_mut())
            .zip(truncated.par_iter_mut())
            .enumerate()
            .map(|(i, (((((((env, &a), o), fo), d), r), te), tr))| {
                let act = Action::from_index(a).ok_or((i, EnvError::UnknownAction(a)))?;
                let res = env.step(act).map_err(|e| (i, e))?;
                (*r, *te, *tr) = (res.reward, res.terminated, res.truncated);
                env.env.observe_into(o);
                if (res.terminated || res.truncated) && autoreset {
                    fo.copy_from_slice(o);
                    env.reset(None, Some(o)).map_err(|e| (i, e))?;
                }
                *d = env.env.agent_dir() as i64;
                Ok(())
            })
            .collect()
    }

    /// The bot's action for every env, in parallel (see [`BabyAiEnv::bot_action`]); `-1` where the
    /// bot has failed this episode ([`VecEnv::bot_error`] says why).
    pub fn bot_actions(&mut self, out: &mut [i64]) {
        assert_eq!(out.len(), self.envs.len(), "bot_actions: buffer length must match num_envs");
        self.envs.par_iter_mut().with_min_len(4).zip(out.par_iter_mut()).for_each(|(env, slot)| {
            *slot = env.bot_action().map_or(-1, |a| a as i64);
        });
    }

    /// `(height, width)` in pixels of every env's full frame at `tile_size`, or `None` if the
    /// envs' grids differ in size.
    pub fn frame_shape(&self, tile_size: usize) -> Option<(usize, usize)> {
        let first = self.envs.first()?.env.frame_shape(tile_size);
        self.envs.iter().all(|e| e.env.frame_shape(tile_size) == first).then_some(first)
    }

    /// Every env's full top-down frame (Minigrid's `get_frame`), rendered in parallel into `out`
    /// (`num_envs x H x W x 3`). Panics if the frames differ in shape or `out` has the wrong length
    /// (check [`VecEnv::frame_shape`] first).
    pub fn render_into(&mut self, tile_size: usize, highlight: bool, out: &mut [u8]) {
        let (h, w) = self.frame_shape(tile_size).expect("envs render frames of one shape");
        assert_eq!(
            out.len(),
            self.envs.len() * h * w * 3,
            "render_into: buffer length must be num_envs x H x W x 3"
        );
        self.envs.par_iter_mut().zip(out.par_chunks_mut(h * w * 3)).for_each(|(env, frame)| {
            env.env.render_into(tile_size, highlight, frame);
        });
    }

    /// Use bots in `mode` from the next [`VecEnv::bot_actions`] on.
    pub fn set_bot_mode(&mut self, mode: BotMode) {
        self.envs.iter_mut().for_each(|e| e.set_bot_mode(mode));
    }

    /// Why the bot failed on env `i` this episode, if it did.
    pub fn bot_error(&mut self, i: usize) -> Option<BotError> {
        self.envs[i].bot_action().err()
    }
}
