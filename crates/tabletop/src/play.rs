//! Play data: the scripted experts chained without resets, each choosing a task its precondition
//! allows, with Gaussian noise on the motion (CALVIN's play was human teleoperation; this stands
//! in for it). Everything comes from one seed: the start (`TabletopEnv::reset`) and a second
//! numpy-compatible stream for task choice and noise.

use crate::env::{Action, Observation, TabletopEnv, TabletopError};
use crate::expert::Expert;
use crate::oracle::{SceneInfo, Task};
use gridworld::rng::NpRandom;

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
}

impl Default for PlayConfig {
    fn default() -> Self {
        Self { steps: 1000, action_noise: 0.05, max_task_steps: 240 }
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
    let mut env = TabletopEnv::new();
    let mut obs = env.reset(seed)?;
    let mut rng = NpRandom::from_seed_words(&[seed as u32, (seed >> 32) as u32, 0x706c_6179]);
    let mut episode = PlayEpisode {
        observations: vec![obs],
        actions: Vec::new(),
        infos: vec![env.scene_info()],
        segments: Vec::new(),
    };
    let mut candidates = Vec::with_capacity(Task::ALL.len());
    while episode.actions.len() < config.steps {
        let info = env.scene_info();
        candidates.clear();
        candidates.extend(Task::ALL.iter().filter_map(|&t| Expert::new(t, &obs, &info).ok()));
        if candidates.is_empty() {
            break;
        }
        let mut expert = candidates.swap_remove(rng.rand_index(candidates.len()));
        let start = episode.actions.len();
        let mut solved = false;
        while episode.actions.len() < config.steps && episode.actions.len() - start < config.max_task_steps {
            let Some(Action::Relative(mut a)) = expert.act(&obs) else { break };
            for v in &mut a[..6] {
                *v = (*v + config.action_noise * standard_normal(&mut rng)).clamp(-1.0, 1.0);
            }
            obs = env.step(&Action::Relative(a))?;
            episode.actions.push(a);
            episode.observations.push(obs);
            let now = env.scene_info();
            solved |= expert.task().check(&info, &now);
            episode.infos.push(now);
        }
        let end = episode.actions.len();
        if end == start {
            break; // an expert with nothing to do would loop forever
        }
        episode.segments.push(PlaySegment { task: expert.task(), start, end, solved });
    }
    Ok(episode)
}
