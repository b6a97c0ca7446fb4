//! A CALVIN-like tabletop: the Franka Panda of CALVIN (kinematics and IK), scene D's desk,
//! mechanisms and blocks on rapier3d, the 34-task oracle, CPU RGB-D cameras, scripted experts,
//! play data and its language annotation, following `shared/specs/calvin-tabletop.md`.
//!
//! Layout: [`euler`] (CALVIN's angle convention) → [`panda`] (FK, Jacobian, IK) and [`scene`]
//! (scene-D constants) → [`oracle`] (task checks on start/end snapshots); [`camera`] (CALVIN's
//! pinhole cameras) → [`render`] (the CPU RGB-D rasteriser); [`robot`] (the Panda's dynamic body)
//! → [`world`] (the physics) → [`env`](mod@env)
//! (actions, resets, observations) → [`expert`] (scripted experts), [`eval_starts`] (CALVIN's
//! evaluation starts) → [`play`] (play episodes) →
//! [`annotate`] (labelled windows, with [`language`]'s instructions); [`vec_env`] (envs with their
//! seed streams, cameras and experts, many stepped in parallel).

#![warn(missing_docs)]

pub mod annotate;
pub mod camera;
pub mod env;
pub mod euler;
pub mod eval_starts;
pub mod expert;
pub mod language;
pub mod oracle;
pub mod panda;
pub mod play;
pub mod render;
pub mod robot;
pub mod scene;
pub mod vec_env;
pub mod world;

pub use env::{Action, Observation, TabletopEnv, TabletopError, ROBOT_OBS, SCENE_OBS};
pub use oracle::{tasks, ObjectInfo, SceneInfo, Task};
pub use panda::{IkConfig, IkSolution, Joints, Panda};
