//! A world given explicitly: Minigrid's grid encoding plus what an encoding cannot say (box
//! contents, door flags beyond the encoded state, the carried object), turned into a [`GridEnv`].
//! Differential tests build every scene this way from the reference's state.

use crate::env::{EnvConfig, EnvError, GridEnv};
use crate::grid::{decode_object, Grid};
use crate::object::{ObjId, ObjectType};
use std::fmt;

/// A `(type, colour, state)` triple as Minigrid encodes one object.
pub type Triple = [u8; 3];

/// Everything [`GridEnv::from_state`] builds a world from.
#[derive(Clone, Debug, Default)]
pub struct WorldState<'a> {
    /// Grid width in cells.
    pub width: usize,
    /// Grid height in cells.
    pub height: usize,
    /// `grid.encode()`'s layout, `[x][y][channel]`, `width * height * 3` bytes.
    pub encoding: &'a [u8],
    /// Agent position `(x, y)`.
    pub agent_pos: (i64, i64),
    /// Agent direction (0 = east, 1 = south, 2 = west, 3 = north).
    pub agent_dir: u8,
    /// The carried object, if any.
    pub carrying: Option<Triple>,
    /// What the carried box holds (only for a carried box).
    pub carrying_contents: Option<Triple>,
    /// What the box at each position holds.
    pub contents: Vec<((i64, i64), Triple)>,
    /// `(is_open, is_locked)` for doors at these positions (a door can be open *and* locked after
    /// Minigrid's `open_all_doors`, which no encoding says).
    pub door_flags: Vec<((i64, i64), (bool, bool))>,
    /// Step limit, view size, transparency.
    pub config: EnvConfig,
    /// The mission string.
    pub mission: String,
}

/// Why a [`WorldState`] does not describe a world: the message names the field and position.
#[derive(Clone, Debug, PartialEq)]
pub struct StateError(String);

impl fmt::Display for StateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for StateError {}

impl From<EnvError> for StateError {
    fn from(e: EnvError) -> Self {
        Self(e.to_string())
    }
}

/// Decode a triple into an arena object, with its optional box contents.
fn add_decoded(
    grid: &mut Grid,
    t: Triple,
    contents: Option<Triple>,
    what: &str,
) -> Result<Option<ObjId>, StateError> {
    let obj = decode_object(t, what).map_err(|e| StateError(e.to_string()))?;
    let Some(mut obj) = obj else { return Ok(None) };
    if let Some(c) = contents {
        if obj.kind != ObjectType::Box {
            return Err(StateError(format!("{what}: contents given for a {}, not a box", obj.kind)));
        }
        obj.contains = add_decoded(grid, c, None, &format!("contents of {what}"))?;
    }
    Ok(Some(grid.add_object(obj)))
}

impl GridEnv {
    /// The world `state` describes.
    pub fn from_state(state: WorldState<'_>) -> Result<GridEnv, StateError> {
        let mut grid = Grid::decode(state.width, state.height, state.encoding)
            .map_err(|e| StateError(format!("encoding: {e}")))?;
        for ((x, y), c) in state.contents {
            if !grid.in_bounds(x, y) {
                return Err(StateError(format!("contents: position ({x}, {y}) is outside the grid")));
            }
            let what = format!("contents at ({x}, {y})");
            let Some(id) = grid.get(x as usize, y as usize) else {
                return Err(StateError(format!("{what}: there is no box at ({x}, {y})")));
            };
            if grid.obj(id).kind != ObjectType::Box {
                return Err(StateError(format!(
                    "{what}: the object there is a {}, not a box",
                    grid.obj(id).kind
                )));
            }
            grid.obj_mut(id).contains = add_decoded(&mut grid, c, None, &what)?;
        }
        for ((x, y), (is_open, is_locked)) in state.door_flags {
            let door = grid
                .in_bounds(x, y)
                .then(|| grid.get(x as usize, y as usize))
                .flatten()
                .filter(|&id| grid.obj(id).kind == ObjectType::Door);
            let Some(id) = door else {
                return Err(StateError(format!("door_flags: there is no door at ({x}, {y})")));
            };
            let d = grid.obj_mut(id);
            d.is_open = is_open;
            d.is_locked = is_locked;
        }
        let carried = match state.carrying {
            Some(t) => add_decoded(&mut grid, t, state.carrying_contents, "carrying")?,
            None if state.carrying_contents.is_some() => {
                return Err(StateError("carrying_contents given without carrying".into()));
            }
            None => None,
        };
        if let Some(id) = carried {
            if !grid.obj(id).can_pickup() {
                return Err(StateError(format!("carrying: a {} cannot be carried", grid.obj(id).kind)));
            }
        }
        Ok(GridEnv::new(grid, state.agent_pos, state.agent_dir, carried, state.config, state.mission)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::{Color, DoorState, WorldObj};

    /// A 5x4 room walled in, with a box at (1, 1) and a locked door at (3, 2).
    fn room() -> Vec<u8> {
        let (w, h) = (5, 4);
        let mut enc = vec![0u8; w * h * 3];
        for x in 0..w {
            for y in 0..h {
                let wall = x == 0 || y == 0 || x == w - 1 || y == h - 1;
                enc[(x * h + y) * 3] = if wall { ObjectType::Wall as u8 } else { ObjectType::Empty as u8 };
            }
        }
        let cell = |x: usize, y: usize| (x * h + y) * 3;
        enc[cell(1, 1)..cell(1, 1) + 3].copy_from_slice(&WorldObj::new(ObjectType::Box, Color::Red).encode());
        enc[cell(3, 2)..cell(3, 2) + 3]
            .copy_from_slice(&WorldObj::door(Color::Blue, DoorState::Locked).encode());
        enc
    }

    fn state(enc: &[u8]) -> WorldState<'_> {
        WorldState {
            width: 5,
            height: 4,
            encoding: enc,
            agent_pos: (2, 2),
            agent_dir: 0,
            ..Default::default()
        }
    }

    #[test]
    fn builds_the_encoded_world_with_what_the_encoding_cannot_say() {
        let enc = room();
        let key = WorldObj::new(ObjectType::Key, Color::Green).encode();
        let ball = WorldObj::new(ObjectType::Ball, Color::Yellow).encode();
        let env = GridEnv::from_state(WorldState {
            contents: vec![((1, 1), key)],
            door_flags: vec![((3, 2), (true, true))],
            carrying: Some(ball),
            ..state(&enc)
        })
        .unwrap();
        assert_eq!(
            env.grid.encode(),
            enc.iter()
                .enumerate()
                .map(|(i, &b)| if i == (3 * 4 + 2) * 3 + 2 { 0 } else { b })
                .collect::<Vec<_>>()
        );
        let b = env.grid.get_obj(1, 1).unwrap();
        assert_eq!(env.grid.obj(b.contains.unwrap()).encode(), key);
        let door = env.grid.get_obj(3, 2).unwrap();
        assert!(door.is_open && door.is_locked);
        assert_eq!(env.grid.obj(env.carrying().unwrap()).encode(), ball);
        assert_eq!((env.agent_pos(), env.agent_dir()), ((2, 2), 0));
    }

    #[test]
    fn errors_name_the_field_and_position() {
        let enc = room();
        let key = WorldObj::new(ObjectType::Key, Color::Green).encode();
        let err = |s: WorldState<'_>| GridEnv::from_state(s).unwrap_err().to_string();
        assert_eq!(
            err(WorldState { contents: vec![((2, 2), key)], ..state(&enc) }),
            "contents at (2, 2): there is no box at (2, 2)"
        );
        assert_eq!(
            err(WorldState { contents: vec![((9, 2), key)], ..state(&enc) }),
            "contents: position (9, 2) is outside the grid"
        );
        assert_eq!(
            err(WorldState { door_flags: vec![((1, 1), (true, false))], ..state(&enc) }),
            "door_flags: there is no door at (1, 1)"
        );
        assert_eq!(
            err(WorldState { carrying_contents: Some(key), ..state(&enc) }),
            "carrying_contents given without carrying"
        );
        let wall = WorldObj::new(ObjectType::Wall, Color::Grey).encode();
        assert_eq!(
            err(WorldState { carrying: Some(wall), ..state(&enc) }),
            "carrying: a wall cannot be carried"
        );
        assert_eq!(
            err(WorldState { carrying: Some(key), carrying_contents: Some(key), ..state(&enc) }),
            "carrying: contents given for a key, not a box"
        );
    }
}
