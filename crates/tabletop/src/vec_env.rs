//! Tabletop envs as a caller drives them step by step: [`EnvSlot`] is one env with what it keeps
//! beside it (the seed stream of a reset without a seed, camera buffers, the expert it follows);
//! [`VecEnv`] is a row of them stepped in parallel on the caller's rayon pool. Both run exactly
//! the same code per env, so a vector env is bit for bit a row of single envs, whatever the pool.

use crate::expert::{prepare_start, Expert, ExpertError};
use crate::render::{RgbdImage, Triangle};
use crate::scene::Scene;
use crate::{Action, SceneInfo, TabletopEnv, TabletopError, Task, ROBOT_OBS, SCENE_OBS};
use nprandom::NpRandom;
use rayon::prelude::*;
use std::fmt;

/// A seed from the OS's randomness (std's hasher keys), for envs never given one.
fn entropy() -> u64 {
    use std::hash::BuildHasher;
    std::collections::hash_map::RandomState::new().hash_one(std::process::id())
}

/// The stream a reset without a seed draws from after a reset with `seed` (kept apart from the
/// sampling stream of `seed` itself).
fn seed_stream(seed: u64) -> NpRandom {
    NpRandom::from_seed((1u128 << 64) | u128::from(seed))
}

/// Both cameras' images, with the scratch space that renders them, reused from frame to frame.
pub struct CameraImages {
    triangles: Vec<Triangle>,
    /// The static camera's image.
    pub static_image: RgbdImage,
    /// The gripper camera's image.
    pub gripper_image: RgbdImage,
}

impl CameraImages {
    fn new() -> Self {
        // `render_cameras` sizes each image for its camera on the first frame.
        Self {
            triangles: Vec::new(),
            static_image: RgbdImage::new(0, 0),
            gripper_image: RgbdImage::new(0, 0),
        }
    }

    fn render(&mut self, env: &TabletopEnv) {
        env.world().render_cameras(&mut self.triangles, &mut self.static_image, &mut self.gripper_image);
    }

    /// (height, width) of the static and of the gripper camera.
    pub fn shapes(&self) -> ImageShapes {
        ImageShapes {
            static_hw: (self.static_image.height, self.static_image.width),
            gripper_hw: (self.gripper_image.height, self.gripper_image.width),
        }
    }
}

/// (height, width) of the static and the gripper camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageShapes {
    /// The static camera's (height, width).
    pub static_hw: (usize, usize),
    /// The gripper camera's (height, width).
    pub gripper_hw: (usize, usize),
}

/// One env with what it keeps beside it.
pub struct EnvSlot {
    env: TabletopEnv,
    /// Where a reset without a seed draws its seed.
    seeds: NpRandom,
    /// The seed of the last sampled start.
    seed: Option<u64>,
    /// Whether observations include the cameras (rendered after every reset and step).
    cameras: bool,
    images: Option<Box<CameraImages>>,
    /// The expert `expert_action` follows, until a reset or another task.
    expert: Option<Expert>,
}

impl EnvSlot {
    /// A new env (the blocks at CALVIN's evaluation spots), its seed stream seeded from the OS.
    pub fn new(cameras: bool) -> Self {
        Self::in_scene(cameras, Scene::D)
    }

    /// [`EnvSlot::new`] in CALVIN's `scene`.
    pub fn in_scene(cameras: bool, scene: Scene) -> Self {
        let mut slot = Self {
            env: TabletopEnv::in_scene(scene),
            seeds: seed_stream(entropy()),
            seed: None,
            cameras,
            images: None,
            expert: None,
        };
        slot.observed();
        slot
    }

    /// The env.
    pub fn env(&self) -> &TabletopEnv {
        &self.env
    }

    /// Whether observations include the camera images.
    pub fn cameras(&self) -> bool {
        self.cameras
    }

    /// The seed of the last sampled start, or None before one.
    pub fn seed(&self) -> Option<u64> {
        self.seed
    }

    /// The camera images of the current state if observations include them.
    pub fn observed_images(&self) -> Option<&CameraImages> {
        self.images.as_deref().filter(|_| self.cameras)
    }

    /// Render the cameras now (allocating their buffers on first use).
    pub fn render(&mut self) -> &CameraImages {
        let images = self.images.get_or_insert_with(|| Box::new(CameraImages::new()));
        images.render(&self.env);
        images
    }

    /// After the state changed: render if observations include the cameras.
    fn observed(&mut self) {
        if self.cameras {
            self.render();
        }
    }

    /// The seed for a reset: `seed` (which restarts the stream), or the stream's next one.
    fn next_seed(&mut self, seed: Option<u64>) -> u64 {
        match seed {
            Some(s) => {
                self.seeds = seed_stream(s);
                s
            }
            None => self.seeds.integers(0, i64::MAX) as u64,
        }
    }

    /// A sampled start from `seed`, or from the seed stream's next seed.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<(), TabletopError> {
        let seed = self.next_seed(seed);
        self.env.reset(seed)?;
        self.restarted(Some(seed));
        Ok(())
    }

    /// A start from which `task`'s scripted expert can work (see [`prepare_start`]).
    pub fn reset_for_task(&mut self, task: Task, seed: Option<u64>) -> Result<(), TabletopError> {
        let seed = self.next_seed(seed);
        prepare_start(&mut self.env, task, seed)?;
        self.restarted(Some(seed));
        Ok(())
    }

    /// Reset to CALVIN state vectors (see [`TabletopEnv::reset_to_state`]).
    pub fn reset_to_state(&mut self, robot_obs: &[f64], scene_obs: &[f64]) -> Result<(), TabletopError> {
        self.env.reset_to_state(robot_obs, scene_obs)?;
        self.restarted(self.seed);
        Ok(())
    }

    fn restarted(&mut self, seed: Option<u64>) {
        self.seed = seed;
        self.expert = None;
        self.observed();
    }

    /// One control step.
    pub fn step(&mut self, action: &Action) -> Result<(), TabletopError> {
        self.env.step(action)?;
        self.observed();
        Ok(())
    }

    /// The scripted expert's next action for `task`, or None once its plan is done. The first
    /// call for a task (after a reset, after asking for another task, or with `replan`) plans
    /// from the current state; later calls follow that plan from wherever the arm is.
    pub fn expert_action(&mut self, task: Task, replan: bool) -> Result<Option<Action>, ExpertError> {
        let obs = self.env.observation();
        let expert = match &mut self.expert {
            Some(e) if e.task() == task && !replan => e,
            other => other.insert(Expert::new(task, &obs, &self.env.scene_info())?),
        };
        Ok(expert.act(&obs))
    }

    /// Copy the observation into `row`.
    fn write_observation(&self, row: ObservationRow<'_>) {
        let o = self.env.observation();
        row.robot.copy_from_slice(&o.robot_obs);
        row.scene.copy_from_slice(&o.scene_obs);
        if let (Some(dst), Some(im)) = (row.images, &self.images) {
            dst.rgb_static.copy_from_slice(&im.static_image.rgb);
            dst.depth_static.copy_from_slice(&im.static_image.depth);
            dst.rgb_gripper.copy_from_slice(&im.gripper_image.rgb);
            dst.depth_gripper.copy_from_slice(&im.gripper_image.depth);
        }
    }
}

/// Where a batch of observations goes: row-major buffers with a leading env axis, `robot`
/// `(n, ROBOT_OBS)`, `scene` `(n, SCENE_OBS)`, and the cameras' images if observed.
pub struct ObservationBuffers<'a> {
    /// `(n, ROBOT_OBS)`.
    pub robot: &'a mut [f64],
    /// `(n, SCENE_OBS)`.
    pub scene: &'a mut [f64],
    /// The cameras' images, if observations include them.
    pub images: Option<ImageBuffers<'a>>,
}

/// Camera images with a leading env axis: RGB `(n, H, W, 3)`, depth `(n, H, W)`.
pub struct ImageBuffers<'a> {
    /// The static camera's RGB.
    pub rgb_static: &'a mut [u8],
    /// The static camera's depth.
    pub depth_static: &'a mut [f32],
    /// The gripper camera's RGB.
    pub rgb_gripper: &'a mut [u8],
    /// The gripper camera's depth.
    pub depth_gripper: &'a mut [f32],
}

/// One env's part of [`ObservationBuffers`].
struct ObservationRow<'a> {
    robot: &'a mut [f64],
    scene: &'a mut [f64],
    images: Option<ImageBuffers<'a>>,
}

impl<'a> ObservationBuffers<'a> {
    /// One row per env.
    fn rows(self, n: usize) -> Vec<ObservationRow<'a>> {
        let robot = self.robot.chunks_mut(ROBOT_OBS);
        let scene = self.scene.chunks_mut(SCENE_OBS);
        let images: Box<dyn Iterator<Item = Option<ImageBuffers<'a>>>> = match self.images {
            Some(im) => {
                let per = |len: usize| len / n.max(1);
                let (rs, ds, rg, dg) = (
                    per(im.rgb_static.len()),
                    per(im.depth_static.len()),
                    per(im.rgb_gripper.len()),
                    per(im.depth_gripper.len()),
                );
                Box::new(
                    im.rgb_static
                        .chunks_mut(rs)
                        .zip(im.depth_static.chunks_mut(ds))
                        .zip(im.rgb_gripper.chunks_mut(rg))
                        .zip(im.depth_gripper.chunks_mut(dg))
                        .map(|(((rgb_static, depth_static), rgb_gripper), depth_gripper)| {
                            Some(ImageBuffers { rgb_static, depth_static, rgb_gripper, depth_gripper })
                        }),
                )
            }
            None => Box::new(std::iter::repeat_with(|| None)),
        };
        robot
            .zip(scene)
            .zip(images)
            .map(|((robot, scene), images)| ObservationRow { robot, scene, images })
            .collect()
    }
}

/// Env `env` of a [`VecEnv`] failed.
#[derive(Debug)]
pub struct EnvFailure {
    /// The env's index.
    pub env: usize,
    /// What failed.
    pub error: TabletopError,
}

impl fmt::Display for EnvFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "env {}: {}", self.env, self.error)
    }
}

impl std::error::Error for EnvFailure {}

/// `n` tabletops stepped together on the current rayon pool. No auto-reset: an env stays where it
/// is until reset. Every call that changes the envs writes every env's observation.
pub struct VecEnv {
    slots: Vec<EnvSlot>,
    cameras: bool,
}

impl VecEnv {
    /// `num_envs` new envs (see [`EnvSlot::new`]), built in parallel.
    pub fn new(num_envs: usize, cameras: bool) -> Self {
        Self::in_scene(num_envs, cameras, Scene::D)
    }

    /// [`VecEnv::new`] in CALVIN's `scene`.
    pub fn in_scene(num_envs: usize, cameras: bool, scene: Scene) -> Self {
        let slots = (0..num_envs).into_par_iter().map(|_| EnvSlot::in_scene(cameras, scene)).collect();
        Self { slots, cameras }
    }

    /// Number of envs.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether there are no envs.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The envs.
    pub fn slots(&self) -> &[EnvSlot] {
        &self.slots
    }

    /// Whether observations include the camera images.
    pub fn cameras(&self) -> bool {
        self.cameras
    }

    /// The cameras' image shapes if observations include them (and there is an env).
    pub fn image_shapes(&self) -> Option<ImageShapes> {
        self.slots.first().and_then(EnvSlot::observed_images).map(CameraImages::shapes)
    }

    /// Run `work` on every env in parallel, then write every env's observation into `out`. The
    /// first failing env (lowest index) is reported.
    fn run<F>(&mut self, out: ObservationBuffers<'_>, work: F) -> Result<(), EnvFailure>
    where
        F: Fn(usize, &mut EnvSlot) -> Result<(), TabletopError> + Send + Sync,
    {
        let rows = out.rows(self.slots.len());
        let results: Vec<Result<(), TabletopError>> = self
            .slots
            .par_iter_mut()
            .zip(rows)
            .enumerate()
            .map(|(i, (slot, row))| {
                work(i, slot)?;
                slot.write_observation(row);
                Ok(())
            })
            .collect();
        match results.into_iter().enumerate().find_map(|(env, r)| r.err().map(|error| (env, error))) {
            Some((env, error)) => Err(EnvFailure { env, error }),
            None => Ok(()),
        }
    }

    /// Sampled starts: env `i` from `seeds[i]`, or (None) from its stream's next seed.
    pub fn reset(&mut self, seeds: &[Option<u64>], out: ObservationBuffers<'_>) -> Result<(), EnvFailure> {
        assert_eq!(seeds.len(), self.slots.len(), "one seed per env");
        self.run(out, |i, slot| slot.reset(seeds[i]))
    }

    /// Reset env `i` to `robot_obs[i]` and `scene_obs[i]` (row-major, `(n, ROBOT_OBS)` and
    /// `(n, SCENE_OBS)`).
    pub fn reset_to_state(
        &mut self,
        robot_obs: &[f64],
        scene_obs: &[f64],
        out: ObservationBuffers<'_>,
    ) -> Result<(), EnvFailure> {
        self.run(out, |i, slot| {
            slot.reset_to_state(
                &robot_obs[i * ROBOT_OBS..(i + 1) * ROBOT_OBS],
                &scene_obs[i * SCENE_OBS..(i + 1) * SCENE_OBS],
            )
        })
    }

    /// Step env `i` with `actions[i]`.
    pub fn step(&mut self, actions: &[Action], out: ObservationBuffers<'_>) -> Result<(), EnvFailure> {
        assert_eq!(actions.len(), self.slots.len(), "one action per env");
        self.run(out, |i, slot| slot.step(&actions[i]))
    }

    /// Write the current observations.
    pub fn observe(&mut self, out: ObservationBuffers<'_>) {
        self.run(out, |_, _| Ok(())).expect("observing cannot fail");
    }

    /// Every env's oracle snapshot now.
    pub fn scene_infos(&self) -> Vec<SceneInfo> {
        self.slots.iter().map(|s| s.env.scene_info()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Observation buffers for `n` envs without cameras.
    struct States {
        robot: Vec<f64>,
        scene: Vec<f64>,
    }

    impl States {
        fn new(n: usize) -> Self {
            Self { robot: vec![0.0; n * ROBOT_OBS], scene: vec![0.0; n * SCENE_OBS] }
        }

        fn buffers(&mut self) -> ObservationBuffers<'_> {
            ObservationBuffers { robot: &mut self.robot, scene: &mut self.scene, images: None }
        }
    }

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool")
    }

    fn push(i: usize) -> Action {
        Action::Relative([0.5, 0.2 * i as f64 - 0.2, -0.3, 0.0, 0.0, 0.1, 1.0])
    }

    /// Two resets and three steps of `n` envs on a pool of `threads`; every observation in order.
    fn run_vec(n: usize, threads: usize) -> Vec<States> {
        pool(threads).install(|| {
            let mut vec = VecEnv::new(n, false);
            let mut seen = Vec::new();
            let mut states = States::new(n);
            vec.reset(&(0..n as u64).map(|i| Some(7 + i)).collect::<Vec<_>>(), states.buffers()).unwrap();
            seen.push(states);
            for _ in 0..3 {
                let mut states = States::new(n);
                vec.step(&(0..n).map(push).collect::<Vec<_>>(), states.buffers()).unwrap();
                seen.push(states);
            }
            let mut states = States::new(n);
            vec.reset(&vec![None; n], states.buffers()).unwrap();
            seen.push(states);
            seen
        })
    }

    #[test]
    fn a_vector_env_is_a_row_of_single_envs_on_any_pool() {
        let n = 3;
        let one = run_vec(n, 1);
        let many = run_vec(n, 3);
        for (a, b) in one.iter().zip(&many) {
            assert_eq!(a.robot, b.robot);
            assert_eq!(a.scene, b.scene);
        }
        for i in 0..n {
            let mut slot = EnvSlot::new(false);
            let mut single = Vec::new();
            slot.reset(Some(7 + i as u64)).unwrap();
            single.push(slot.env().observation());
            for _ in 0..3 {
                slot.step(&push(i)).unwrap();
                single.push(slot.env().observation());
            }
            slot.reset(None).unwrap();
            single.push(slot.env().observation());
            for (o, states) in single.iter().zip(&one) {
                assert_eq!(o.robot_obs[..], states.robot[i * ROBOT_OBS..(i + 1) * ROBOT_OBS]);
                assert_eq!(o.scene_obs[..], states.scene[i * SCENE_OBS..(i + 1) * SCENE_OBS]);
            }
        }
    }

    #[test]
    fn a_reset_without_seed_continues_the_stream_of_the_last_seed() {
        let (mut a, mut b) = (EnvSlot::new(false), EnvSlot::new(false));
        a.reset(Some(3)).unwrap();
        b.reset(Some(3)).unwrap();
        a.reset(None).unwrap();
        b.reset(None).unwrap();
        assert_eq!(a.seed(), b.seed());
        assert_ne!(a.seed(), Some(3));
        assert_eq!(a.env().observation(), b.env().observation());
    }

    #[test]
    fn the_first_failing_env_is_reported() {
        let mut vec = VecEnv::new(2, false);
        let mut states = States::new(2);
        let nan = Action::Relative([f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let err = vec.step(&[push(0), nan], states.buffers()).unwrap_err();
        assert_eq!(err.env, 1);
        assert!(err.to_string().starts_with("env 1: "), "{err}");
    }

    #[test]
    fn the_expert_is_followed_until_another_task() {
        let mut slot = EnvSlot::new(false);
        slot.reset_for_task(Task::OpenDrawer, Some(0)).unwrap();
        let first = slot.expert_action(Task::OpenDrawer, false).unwrap().expect("a plan");
        let mut again = EnvSlot::new(false);
        again.reset_for_task(Task::OpenDrawer, Some(0)).unwrap();
        assert_eq!(again.expert_action(Task::OpenDrawer, false).unwrap(), Some(first));
        slot.step(&first).unwrap();
        assert!(slot.expert_action(Task::OpenDrawer, false).unwrap().is_some());
    }
}
