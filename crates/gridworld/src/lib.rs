//! A BabyAI/Minigrid gridworld whose behaviour is identical to Minigrid 3.x: objects and their
//! encodings, the seven actions, the egocentric view with occlusion and the tile rasteriser, drawing
//! from the numpy-compatible generator of the `nprandom` crate.
//!
//! Layout: [`object`] (types, colours, index tables) → [`grid`] (cells over an object arena) →
//! [`env`](mod@env) (agent, stepping, observations, frames) with [`render`] (tiles);
//! [`state`](mod@state) builds an env from an explicit state (an encoding and what it cannot say).

#![warn(missing_docs)]

pub mod babyai;
pub mod env;
pub mod grid;
pub mod object;
pub mod render;
pub mod state;
pub mod view;
pub mod visibility;

pub use env::{Action, EnvConfig, EnvError, GridEnv, StepOutcome, DIR_TO_VEC};
pub use grid::{Grid, GridError};
pub use object::{Color, DoorState, ObjId, ObjectType, WorldObj};
pub use render::{render_tile, Renderer, TileCache};
pub use state::{StateError, WorldState};
