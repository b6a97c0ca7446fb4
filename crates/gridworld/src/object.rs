//! World objects, colours and Minigrid's index tables.

use nprandom::NpRandom;
use std::fmt;

/// Object type, with Minigrid's `OBJECT_TO_IDX` values as discriminants.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum ObjectType {
    /// A cell the agent cannot see (encoding only, never stored).
    Unseen = 0,
    /// An empty cell (encoding only, never stored).
    Empty = 1,
    /// Wall: blocks movement and sight.
    Wall = 2,
    /// Coloured floor the agent can walk on.
    Floor = 3,
    /// Door: open, closed or locked.
    Door = 4,
    /// Key: can be picked up; unlocks doors of its colour.
    Key = 5,
    /// Ball: can be picked up.
    Ball = 6,
    /// Box: can be picked up; toggling it reveals its contents.
    Box = 7,
    /// Goal square: stepping onto it ends the episode with reward.
    Goal = 8,
    /// Lava: stepping onto it ends the episode without reward.
    Lava = 9,
    /// The agent (encoding only, in fully observable encodings).
    Agent = 10,
}

impl ObjectType {
    /// All types in index order.
    pub const ALL: [ObjectType; 11] = [
        Self::Unseen,
        Self::Empty,
        Self::Wall,
        Self::Floor,
        Self::Door,
        Self::Key,
        Self::Ball,
        Self::Box,
        Self::Goal,
        Self::Lava,
        Self::Agent,
    ];

    /// Minigrid's `OBJECT_TO_IDX` value.
    pub fn index(self) -> u8 {
        self as u8
    }

    /// Type from its `OBJECT_TO_IDX` value.
    pub fn from_index(idx: u8) -> Option<Self> {
        Self::ALL.get(idx as usize).copied()
    }

    /// Minigrid's name for the type (`"key"`, `"door"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Self::Unseen => "unseen",
            Self::Empty => "empty",
            Self::Wall => "wall",
            Self::Floor => "floor",
            Self::Door => "door",
            Self::Key => "key",
            Self::Ball => "ball",
            Self::Box => "box",
            Self::Goal => "goal",
            Self::Lava => "lava",
            Self::Agent => "agent",
        }
    }

    /// Type from its Minigrid name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|t| t.name() == name)
    }
}

impl fmt::Display for ObjectType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Colour, with Minigrid's `COLOR_TO_IDX` values as discriminants.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Color {
    /// Red (255, 0, 0).
    Red = 0,
    /// Green (0, 255, 0).
    Green = 1,
    /// Blue (0, 0, 255).
    Blue = 2,
    /// Purple (112, 39, 195).
    Purple = 3,
    /// Yellow (255, 255, 0).
    Yellow = 4,
    /// Grey (100, 100, 100).
    Grey = 5,
}

impl Color {
    /// All colours in `COLOR_TO_IDX` order.
    pub const ALL: [Color; 6] = [Self::Red, Self::Green, Self::Blue, Self::Purple, Self::Yellow, Self::Grey];

    /// Minigrid's `COLOR_NAMES`: alphabetically sorted, the order every random colour draw indexes.
    pub const NAMES_SORTED: [Color; 6] =
        [Self::Blue, Self::Green, Self::Grey, Self::Purple, Self::Red, Self::Yellow];

    /// Minigrid `_rand_color()`: an element of the *sorted* `COLOR_NAMES`.
    #[inline]
    pub fn random(rng: &mut NpRandom) -> Self {
        rng.rand_elem(&Self::NAMES_SORTED)
    }

    /// Minigrid's `COLOR_TO_IDX` value.
    pub fn index(self) -> u8 {
        self as u8
    }

    /// Colour from its `COLOR_TO_IDX` value.
    pub fn from_index(idx: u8) -> Option<Self> {
        Self::ALL.get(idx as usize).copied()
    }

    /// Minigrid's name for the colour.
    pub fn name(self) -> &'static str {
        match self {
            Self::Red => "red",
            Self::Green => "green",
            Self::Blue => "blue",
            Self::Purple => "purple",
            Self::Yellow => "yellow",
            Self::Grey => "grey",
        }
    }

    /// Colour from its Minigrid name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|c| c.name() == name)
    }

    /// Minigrid's `COLORS` RGB value.
    pub fn rgb(self) -> [u8; 3] {
        match self {
            Self::Red => [255, 0, 0],
            Self::Green => [0, 255, 0],
            Self::Blue => [0, 0, 255],
            Self::Purple => [112, 39, 195],
            Self::Yellow => [255, 255, 0],
            Self::Grey => [100, 100, 100],
        }
    }
}

impl fmt::Display for Color {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Door state, with Minigrid's `STATE_TO_IDX` values as discriminants.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum DoorState {
    /// Open: the agent may pass and see through.
    Open = 0,
    /// Closed but not locked: toggling opens it.
    Closed = 1,
    /// Locked: a key of the door's colour unlocks (and opens) it.
    Locked = 2,
}

impl DoorState {
    /// Door state from its `STATE_TO_IDX` value.
    pub fn from_index(idx: u8) -> Option<Self> {
        match idx {
            0 => Some(Self::Open),
            1 => Some(Self::Closed),
            2 => Some(Self::Locked),
            _ => None,
        }
    }
}

/// Index of an object in its grid's object arena; stable for the life of the grid.
pub type ObjId = u32;

/// One world object. Unlike Minigrid, objects live in an arena owned by the grid and are referred
/// to by [`ObjId`], which gives them identity (needed by the verifier) without reference counting.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WorldObj {
    /// Object type (never `Unseen`, `Empty` or `Agent`).
    pub kind: ObjectType,
    /// Colour (lava is always red).
    pub color: Color,
    /// Door: open flag (Minigrid's `is_open`).
    pub is_open: bool,
    /// Door: locked flag (Minigrid's `is_locked`). Open *and* locked is possible and encodes as open.
    pub is_locked: bool,
    /// Box: the object revealed when the box is toggled.
    pub contains: Option<ObjId>,
    /// Position where the object was first placed, if any.
    pub init_pos: Option<(i32, i32)>,
    /// Current position: `(-1, -1)` while carried, `None` if never placed.
    pub cur_pos: Option<(i32, i32)>,
}

impl WorldObj {
    /// A new object of `kind` and `color` with no position.
    pub fn new(kind: ObjectType, color: Color) -> Self {
        let color = if kind == ObjectType::Lava { Color::Red } else { color };
        Self { kind, color, is_open: false, is_locked: false, contains: None, init_pos: None, cur_pos: None }
    }

    /// A door in the given state.
    pub fn door(color: Color, state: DoorState) -> Self {
        let mut d = Self::new(ObjectType::Door, color);
        d.is_open = state == DoorState::Open;
        d.is_locked = state == DoorState::Locked;
        d
    }

    /// Whether the agent may stand on this object's cell.
    pub fn can_overlap(&self) -> bool {
        match self.kind {
            ObjectType::Floor | ObjectType::Goal | ObjectType::Lava => true,
            ObjectType::Door => self.is_open,
            _ => false,
        }
    }

    /// Whether the agent may pick this object up.
    pub fn can_pickup(&self) -> bool {
        matches!(self.kind, ObjectType::Key | ObjectType::Ball | ObjectType::Box)
    }

    /// Whether the agent sees past this object (walls and shut doors block sight).
    #[inline]
    pub fn see_behind(&self) -> bool {
        // Non-short-circuit form: this sits in the view loop, where branches mispredict.
        (self.kind != ObjectType::Wall) & ((self.kind != ObjectType::Door) | self.is_open)
    }

    /// Door state as Minigrid encodes it (open takes precedence over locked).
    pub fn door_state(&self) -> DoorState {
        if self.is_open {
            DoorState::Open
        } else if self.is_locked {
            DoorState::Locked
        } else {
            DoorState::Closed
        }
    }

    /// Minigrid's `(type, colour, state)` encoding.
    pub fn encode(&self) -> [u8; 3] {
        let state = if self.kind == ObjectType::Door { self.door_state() as u8 } else { 0 };
        let color = if self.kind == ObjectType::Lava { 0 } else { self.color.index() };
        [self.kind.index(), color, state]
    }
}

/// A cell's encoding and transparency packed in a `u32`: bytes 0..3 = `(type, colour, state)`,
/// byte 3 = 1 if the cell lets sight through. The hot paths work on these.
pub type CellCode = u32;

/// Pack an encoding and a transparency flag into a [`CellCode`].
#[inline]
pub const fn pack_code(enc: [u8; 3], transparent: bool) -> CellCode {
    u32::from_le_bytes([enc[0], enc[1], enc[2], transparent as u8])
}

/// The encoding part of a [`CellCode`].
#[inline]
pub const fn code_encoding(code: CellCode) -> [u8; 3] {
    let b = code.to_le_bytes();
    [b[0], b[1], b[2]]
}

/// Whether a [`CellCode`] lets sight through.
#[inline]
pub const fn code_transparent(code: CellCode) -> bool {
    code >> 24 != 0
}

impl WorldObj {
    /// This object's [`CellCode`].
    #[inline]
    pub fn code(&self) -> CellCode {
        pack_code(self.encode(), self.see_behind())
    }
}

/// Code of an empty cell.
pub const EMPTY_CODE: CellCode = pack_code(EMPTY_ENCODING, true);
/// Code of the grey wall standing for every cell outside the world.
pub const OUTSIDE_WALL_CODE: CellCode = pack_code(OUTSIDE_WALL_ENCODING, false);

/// Encoding of an empty visible cell.
pub const EMPTY_ENCODING: [u8; 3] = [ObjectType::Empty as u8, 0, 0];
/// Encoding of a cell outside the agent's sight.
pub const UNSEEN_ENCODING: [u8; 3] = [0, 0, 0];
/// Encoding of the grey wall that stands for every cell outside the world.
pub const OUTSIDE_WALL_ENCODING: [u8; 3] = [ObjectType::Wall as u8, Color::Grey as u8, 0];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_tables_match_minigrid() {
        assert_eq!(ObjectType::from_name("lava").unwrap().index(), 9);
        assert_eq!(ObjectType::from_index(10), Some(ObjectType::Agent));
        assert_eq!(ObjectType::from_index(11), None);
        assert_eq!(Color::from_name("grey").unwrap().index(), 5);
        let sorted: Vec<&str> = Color::NAMES_SORTED.iter().map(|c| c.name()).collect();
        let mut expect = sorted.clone();
        expect.sort();
        assert_eq!(sorted, expect);
    }

    #[test]
    fn open_and_locked_door_encodes_open() {
        let mut d = WorldObj::door(Color::Red, DoorState::Locked);
        d.is_open = true;
        assert_eq!(d.encode(), [4, 0, 0]);
        assert!(d.can_overlap() && d.see_behind());
    }
}
