//! Play data: the scripted experts chained without resets, each choosing a task its precondition
//! allows, with Gaussian noise on the motion (CALVIN's play was human teleoperation; this stands
//! in for it). Everything comes from one seed: the start (`TabletopEnv::reset`, or with
//! probability [`PlayConfig::eval_start`] a layout like CALVIN's evaluation starts, drawn on a
//! stream of its own) and a second numpy-compatible stream for task choice and noise.

use crate::env::{Action, Observation, TabletopEnv, TabletopError};
use crate::eval_starts::sample_eval_start;
use crate::expert::{prepare_start, Expert};
use crate::oracle::{SceneInfo, Task};
use crate::scene::Scene;
use nprandom::NpRandom;

/// How a play episode is generated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlayConfig {
    /// Control steps per episode.
    pub steps: usize,
    /// Standard deviation of the noise added to each motion component of the relative action
    /// (the gripper command is kept).
    pub action_noise: f64,
    /// A task is abandoned after this many steps.
    pub max_task_steps: usize,
    /// Direct play at this task: start from a state prepared for it ([`prepare_start`]), hold
    /// still (noise only) for `lead_in` steps, then attempt it first (language windows of one
    /// task are found this way and annotated as usual; the pause lets a window end late enough,
    /// as CALVIN's labels need).
    pub target: Option<Task>,
    /// Steps of holding still before the target.
    pub lead_in: usize,
    /// Which of CALVIN's scenes to play in.
    pub scene: Scene,
    /// Probability that an episode without a `target` starts, in scene D, from a layout like
    /// CALVIN's evaluation starts instead of the sampled reset
    /// ([`crate::eval_starts::sample_eval_start`]: one of CALVIN's 192 symbolic start states,
    /// uniformly, with its door, drawer and lights, the blocks at CALVIN's fixed table and slider
    /// spots, yaw π/2 ± π/8). Drawn from the episode's seed on a stream of its own, so episodes
    /// that start from the sampled reset are as before. Other scenes ignore it (CALVIN evaluates
    /// in D, and its fixed spots are D's).
    pub eval_start: f64,
}

impl Default for PlayConfig {
    fn default() -> Self {
        Self {
            steps: 1000,
            action_noise: 0.05,
            max_task_steps: 240,
            target: None,
            lead_in: 0,
            scene: Scene::D,
            eval_start: 0.5,
        }
    }
}

/// One stretch of play: the task an expert attempted and whether the oracle saw it done.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaySegment {
    /// The attempted task.
    pub task: Task,
    /// First step of the attempt.
    pub start: usize,
    /// One past its last step.
    pub end: usize,
    /// Whether the oracle reported the task between `start` and `end`.
    pub solved: bool,
}

/// A play episode: `steps + 1` observations around `steps` actions.
#[derive(Clone, Debug, PartialEq)]
pub struct PlayEpisode {
    /// The observations, the start first.
    pub observations: Vec<Observation>,
    /// The relative actions taken (noise included, clipped to [−1, 1]).
    pub actions: Vec<[f64; 7]>,
    /// The oracle's snapshot at every observation (what the language annotator checks).
    pub infos: Vec<SceneInfo>,
    /// The expert attempts, in order.
    pub segments: Vec<PlaySegment>,
}

fn standard_normal(rng: &mut NpRandom) -> f64 {
    // Box–Muller on two uniform draws (numpy's own normal sampler is a ziggurat; matching it
    // is not needed here, only determinism).
    let u1 = 1.0 - rng.uniform(0.0, 1.0);
    let u2 = rng.uniform(0.0, 1.0);
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Generate the play episode of `seed`.
pub fn generate_play(seed: u64, config: &PlayConfig) -> Result<PlayEpisode, TabletopError> {
    generate_play_observed(seed, config, |_, _| {})
}

/// [`generate_play`], calling `observe(t, env)` at every observation `t` (after the reset and
/// after each step) — e.g. to render the cameras without storing the world.
pub fn generate_play_observed(
    seed: u64,
    config: &PlayConfig,
    mut observe: impl FnMut(usize, &TabletopEnv),
) -> Result<PlayEpisode, TabletopError> {
    let mut env = TabletopEnv::in_scene(config.scene);
    let mut obs = match config.target {
        Some(task) => prepare_start(&mut env, task, seed)?,
        None => {
            let obs = env.reset(seed)?;
            let mut starts = NpRandom::from_seed_words(&[seed as u32, (seed >> 32) as u32, 0x6576_616c]);
            if config.scene == Scene::D && starts.uniform(0.0, 1.0) < config.eval_start {
                let (_, scene_obs) = sample_eval_start(&mut starts);
                env.reset_to_state(&obs.robot_obs, &scene_obs)?
            } else {
                obs
            }
        }
    };
    observe(0, &env);
    let mut rng = NpRandom::from_seed_words(&[seed as u32, (seed >> 32) as u32, 0x706c_6179]);
    let mut episode = PlayEpisode {
        observations: vec![obs],
        actions: Vec::new(),
        infos: vec![env.scene_info()],
        segments: Vec::new(),
    };
    let mut candidates = Vec::with_capacity(Task::ALL.len());
    let mut step = |env: &mut TabletopEnv, episode: &mut PlayEpisode, a: [f64; 7]| {
        let obs = env.step(&Action::Relative(a))?;
        episode.actions.push(a);
        episode.observations.push(obs);
        observe(episode.actions.len(), env);
        episode.infos.push(env.scene_info());
        Ok::<_, TabletopError>(obs)
    };
    if config.target.is_some() {
        while episode.actions.len() < config.lead_in.min(config.steps) {
            let mut a = [0.0; 7];
            a[6] = obs.robot_obs[14];
            for v in &mut a[..6] {
                *v = (config.action_noise * standard_normal(&mut rng)).clamp(-1.0, 1.0);
            }
            obs = step(&mut env, &mut episode, a)?;
        }
    }
    let mut target = config.target;
    while episode.actions.len() < config.steps {
        let info = env.scene_info();
        candidates.clear();
        candidates.extend(Task::ALL.iter().filter_map(|&t| Expert::new(t, &obs, &info).ok()));
        if candidates.is_empty() {
            break;
        }
        let start = episode.actions.len();
        let pick = target.take().and_then(|t| candidates.iter().position(|e| e.task() == t));
        let mut expert = candidates.swap_remove(pick.unwrap_or_else(|| rng.rand_index(candidates.len())));
        let mut solved = false;
        while episode.actions.len() < config.steps && episode.actions.len() - start < config.max_task_steps {
            let Some(Action::Relative(mut a)) = expert.act(&obs) else { break };
            for v in &mut a[..6] {
                *v = (*v + config.action_noise * standard_normal(&mut rng)).clamp(-1.0, 1.0);
            }
            obs = step(&mut env, &mut episode, a)?;
            solved |= expert.task().check(&info, episode.infos.last().expect("stepped"));
        }
        let end = episode.actions.len();
        if end == start {
            break; // an expert with nothing to do would loop forever
        }
        episode.segments.push(PlaySegment { task: expert.task(), start, end, solved });
    }
    Ok(episode)
}
