//! The tabletop as an environment: CALVIN's action formats (relative and absolute TCP, relative
//! and absolute joints), resets by sampling (spec §1.5) or from state vectors, observations and
//! the oracle's snapshot after every step.

use crate::euler::{euler_from_quaternion, quaternion_from_euler, wrap_angle};
use crate::oracle::SceneInfo;
use crate::panda::Joints;
use crate::scene::{Block, Scene, SURFACE_Z};
use crate::world::World;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use nprandom::NpRandom;
use std::f64::consts::PI;
use std::fmt;

/// Largest TCP translation per step of a relative action of magnitude 1 (m).
pub const MAX_REL_POS: f64 = 0.02;
/// Largest TCP rotation per step of a relative action of magnitude 1 (rad).
pub const MAX_REL_ORN: f64 = 0.05;
/// How often sampling may redraw the blocks before giving up (CALVIN: 1000).
pub const MAX_SAMPLING_TRIES: usize = 1000;

/// One control command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    /// CALVIN's `rel_actions`: (Δx, Δy, Δz, Δroll, Δpitch, Δyaw, gripper), each in [−1, 1],
    /// scaled by 2 cm / 0.05 rad and added to an internal target pose (not to the measured TCP).
    Relative([f64; 7]),
    /// Absolute TCP position, Euler angles (CALVIN's convention) and gripper. As in CALVIN, it
    /// leaves the relative actions' internal target where it was.
    Absolute([f64; 7]),
    /// Absolute TCP position, orientation as a quaternion (x, y, z, w; normalised here) and
    /// gripper: CALVIN's 8-D `cartesian_abs`.
    AbsoluteQuaternion([f64; 8]),
    /// Joint deltas (7) and gripper; no IK, no clipping to the joint limits. Leaves the relative
    /// target alone, as CALVIN does.
    JointRelative([f64; 8]),
    /// Joint targets (7) and gripper; no IK, no clipping to the joint limits. Leaves the relative
    /// target alone, as CALVIN does.
    JointAbsolute([f64; 8]),
}

/// Why the environment refused an input.
#[derive(Clone, Debug, PartialEq)]
pub enum TabletopError {
    /// A state or action entry is NaN or infinite.
    NotFinite {
        /// Which vector ("robot_obs", "scene_obs", "action").
        field: &'static str,
        /// The entry's index.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A state vector had the wrong length.
    WrongLength {
        /// Which vector.
        field: &'static str,
        /// Its expected length.
        expected: usize,
        /// Its length.
        got: usize,
    },
    /// A quaternion action's orientation has (near) zero norm.
    ZeroQuaternion,
    /// Sampling found no start without touching blocks.
    SamplingFailed {
        /// The seed of the reset.
        seed: u64,
    },
}

impl fmt::Display for TabletopError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFinite { field, index, value } => {
                write!(f, "{field}[{index}] is {value}; it must be finite")
            }
            Self::WrongLength { field, expected, got } => {
                write!(f, "{field} has {got} entries; expected {expected}")
            }
            Self::ZeroQuaternion => write!(f, "action[3..7] is not a rotation: its quaternion has zero norm"),
            Self::SamplingFailed { seed } => {
                write!(f, "seed {seed}: no block placement without contact in {MAX_SAMPLING_TRIES} tries")
            }
        }
    }
}

impl std::error::Error for TabletopError {}

fn check_finite(field: &'static str, values: &[f64]) -> Result<(), TabletopError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(TabletopError::NotFinite { field, index, value: values[index] }),
        None => Ok(()),
    }
}

/// CALVIN's `rel_actions` for an absolute action (`actions`: the next TCP position, Euler angles
/// and the gripper command) taken from proprioception `robot_obs` (calvin_env's
/// `to_relative_action`): the position change clipped to ±2 cm and the wrapped Euler change to
/// ±0.05 rad, each scaled to [−1, 1], then the gripper command.
pub fn to_relative_action(actions: &[f64; 7], robot_obs: &[f64; ROBOT_OBS]) -> [f64; 7] {
    let mut rel = [0.0; 7];
    for i in 0..3 {
        rel[i] = (actions[i] - robot_obs[i]).clamp(-MAX_REL_POS, MAX_REL_POS) / MAX_REL_POS;
        let turn = wrap_angle(actions[3 + i] - robot_obs[3 + i]);
        rel[3 + i] = turn.clamp(-MAX_REL_ORN, MAX_REL_ORN) / MAX_REL_ORN;
    }
    rel[6] = actions[6];
    rel
}

/// Length of CALVIN's `robot_obs`.
pub const ROBOT_OBS: usize = 15;
/// Length of CALVIN's `scene_obs`.
pub const SCENE_OBS: usize = 24;

/// What a step or reset leaves to look at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// CALVIN's 15-D proprioception.
    pub robot_obs: [f64; ROBOT_OBS],
    /// CALVIN's 24-D scene state.
    pub scene_obs: [f64; SCENE_OBS],
}

/// The tabletop environment.
pub struct TabletopEnv {
    world: World,
    target: Isometry3<f64>,
    target_euler: Vector3<f64>,
}

impl Default for TabletopEnv {
    fn default() -> Self {
        Self::new()
    }
}

impl TabletopEnv {
    /// Scene D with the blocks at CALVIN's evaluation spots.
    pub fn new() -> Self {
        Self::in_scene(Scene::D)
    }

    /// `scene` with the blocks at CALVIN's evaluation spots.
    pub fn in_scene(scene: Scene) -> Self {
        let world = World::in_scene(scene, None);
        let target = world.tcp();
        let target_euler = euler_from_quaternion(&target.rotation);
        Self { world, target, target_euler }
    }

    /// Which of CALVIN's scenes this is.
    pub fn scene(&self) -> Scene {
        self.world.layout().scene
    }

    /// The simulated world (for inspection).
    pub fn world(&self) -> &World {
        &self.world
    }

    fn sync_target(&mut self) {
        self.target = self.world.tcp();
        self.target_euler = euler_from_quaternion(&self.target.rotation);
    }

    /// CALVIN's initial-state sampling: mechanisms at 0, lights off, the arm at q0; each block on
    /// a uniformly chosen surface at a uniform spot with a uniform yaw, redrawn until no two
    /// blocks touch. The draws are numpy's (`np.random.default_rng(seed)`).
    pub fn reset(&mut self, seed: u64) -> Result<Observation, TabletopError> {
        let mut rng = NpRandom::from_seed(u128::from(seed));
        let scene = self.scene();
        let surfaces = &scene.layout().surfaces;
        for _ in 0..MAX_SAMPLING_TRIES {
            let spots = Block::ALL.map(|_| {
                let s = surfaces[rng.integers(0, surfaces.len() as i64) as usize];
                let x = rng.uniform(s.x[0], s.x[1]);
                let y = rng.uniform(s.y[0], s.y[1]);
                let yaw = rng.uniform(-PI, PI);
                ([x, y, SURFACE_Z], yaw)
            });
            let world = World::in_scene(scene, Some(spots));
            let info = world.scene_info();
            let touching = Block::ALL.iter().any(|&b| !info.block(b).contacts.bodies().blocks().is_empty());
            if !touching {
                self.world = world;
                self.sync_target();
                return Ok(self.observation());
            }
        }
        Err(TabletopError::SamplingFailed { seed })
    }

    /// Reset to CALVIN state vectors (as its `reset(robot_obs, scene_obs)`): velocities zero, one
    /// physics step, in a fresh physics world, so the result depends on the vectors alone.
    /// Non-finite entries are refused with the vector and index named.
    pub fn reset_to_state(
        &mut self,
        robot_obs: &[f64],
        scene_obs: &[f64],
    ) -> Result<Observation, TabletopError> {
        let r: [f64; 15] = robot_obs.try_into().map_err(|_| TabletopError::WrongLength {
            field: "robot_obs",
            expected: 15,
            got: robot_obs.len(),
        })?;
        let s: [f64; 24] = scene_obs.try_into().map_err(|_| TabletopError::WrongLength {
            field: "scene_obs",
            expected: 24,
            got: scene_obs.len(),
        })?;
        check_finite("robot_obs", &r)?;
        check_finite("scene_obs", &s)?;
        // A fresh world: the solver's warm starts and contact caches of the old one would make
        // the result depend on the env's history, not only on the two vectors.
        self.world = World::in_scene(self.scene(), None);
        self.world.set_state(&r, &s);
        self.sync_target();
        Ok(self.observation())
    }

    /// Apply one action for one control step (1/30 s).
    pub fn step(&mut self, action: &Action) -> Result<Observation, TabletopError> {
        let values: &[f64] = match action {
            Action::Relative(a) | Action::Absolute(a) => a,
            Action::AbsoluteQuaternion(a) | Action::JointRelative(a) | Action::JointAbsolute(a) => a,
        };
        check_finite("action", values)?;
        match *action {
            Action::Relative(a) => {
                let d = Vector3::new(a[0], a[1], a[2]) * MAX_REL_POS;
                self.target.translation.vector += d;
                let e = self.target_euler + Vector3::new(a[3], a[4], a[5]) * MAX_REL_ORN;
                self.target_euler = e.map(wrap_angle);
                self.target.rotation = quaternion_from_euler(&self.target_euler);
                let target = self.target;
                self.world.step_tcp(&target, a[6]);
            }
            Action::Absolute(a) => {
                let target = Isometry3::from_parts(
                    Translation3::new(a[0], a[1], a[2]),
                    quaternion_from_euler(&Vector3::new(a[3], a[4], a[5])),
                );
                self.world.step_tcp(&target, a[6]);
            }
            Action::AbsoluteQuaternion(a) => {
                let q = Quaternion::new(a[6], a[3], a[4], a[5]);
                if q.norm() < 1e-9 {
                    return Err(TabletopError::ZeroQuaternion);
                }
                let target = Isometry3::from_parts(
                    Translation3::new(a[0], a[1], a[2]),
                    UnitQuaternion::from_quaternion(q),
                );
                self.world.step_tcp(&target, a[7]);
            }
            Action::JointRelative(a) => {
                let q = self.world.joints() + Joints::from_column_slice(&a[..7]);
                self.world.set_gripper(a[7]);
                self.world.step_joints_unclipped(&q);
            }
            Action::JointAbsolute(a) => {
                self.world.set_gripper(a[7]);
                self.world.step_joints_unclipped(&Joints::from_column_slice(&a[..7]));
            }
        }
        Ok(self.observation())
    }

    /// Proprioception and scene state now.
    pub fn observation(&self) -> Observation {
        Observation { robot_obs: self.world.robot_obs(), scene_obs: self.world.scene_obs() }
    }

    /// The oracle's snapshot now.
    pub fn scene_info(&self) -> SceneInfo {
        self.world.scene_info()
    }
}
