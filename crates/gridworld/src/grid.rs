//! The grid: a row-major array of cells over an arena of objects.

use crate::object::{
    code_encoding, CellCode, Color, DoorState, ObjId, ObjectType, WorldObj, EMPTY_CODE, OUTSIDE_WALL_CODE,
};
use std::fmt;

/// Why a grid or state could not be built.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum GridError {
    /// Width or height below Minigrid's minimum of 3.
    TooSmall {
        /// Requested width.
        width: usize,
        /// Requested height.
        height: usize,
    },
    /// A position outside the grid.
    OutOfBounds {
        /// What the position was for.
        what: String,
        /// The position.
        pos: (i64, i64),
    },
    /// An encoding triple that names no object.
    BadEncoding {
        /// Where the triple was found.
        what: String,
        /// The triple.
        triple: [u8; 3],
    },
}

impl fmt::Display for GridError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooSmall { width, height } => {
                write!(f, "grid must be at least 3x3, got width={width} height={height}")
            }
            Self::OutOfBounds { what, pos } => {
                write!(f, "{what}: position {pos:?} is outside the grid")
            }
            Self::BadEncoding { what, triple } => {
                write!(f, "{what}: encoding {triple:?} is not a valid (type, colour, state)")
            }
        }
    }
}

impl std::error::Error for GridError {}

/// Every cell's [`CellCode`] in a row-major array with a margin of `pad` outside-wall cells on each
/// side, so views reaching up to `pad` cells past the edge need no bounds tests.
#[derive(Clone, Debug)]
pub struct CodeMap {
    width: usize,
    height: usize,
    pad: usize,
    pitch: usize,
    data: Vec<CellCode>,
}

impl CodeMap {
    fn new(width: usize, height: usize, pad: usize) -> Self {
        let pitch = width + 2 * pad;
        let mut data = vec![OUTSIDE_WALL_CODE; pitch * (height + 2 * pad)];
        for y in 0..height {
            let row = (y + pad) * pitch + pad;
            data[row..row + width].fill(EMPTY_CODE);
        }
        Self { width, height, pad, pitch, data }
    }

    /// Width of the outside margin.
    #[inline]
    pub fn pad(&self) -> usize {
        self.pad
    }

    /// Distance between vertically adjacent cells in [`CodeMap::data`].
    #[inline]
    pub fn pitch(&self) -> usize {
        self.pitch
    }

    /// The padded array.
    #[inline]
    pub fn data(&self) -> &[CellCode] {
        &self.data
    }

    /// Index of world cell `(x, y)` in [`CodeMap::data`]; valid for `-pad <= x < width + pad` (and
    /// likewise for y).
    #[inline]
    pub fn index(&self, x: i64, y: i64) -> usize {
        ((y + self.pad as i64) * self.pitch as i64 + x + self.pad as i64) as usize
    }

    /// Whether world position `(x, y)` lies inside the grid or its margin.
    #[inline]
    pub fn in_margin(&self, x: i64, y: i64) -> bool {
        let p = self.pad as i64;
        (-p..self.width as i64 + p).contains(&x) && (-p..self.height as i64 + p).contains(&y)
    }

    /// The code at world cell `(x, y)`.
    #[inline]
    pub fn get(&self, x: i64, y: i64) -> CellCode {
        self.data[self.index(x, y)]
    }
}

/// A `width x height` grid. Cell `(x, y)` is stored at `y * width + x`.
///
/// Beside the object ids the grid keeps each cell's [`CellCode`] (encoding + transparency), so the
/// view and the renderer never chase object ids. Placing objects keeps the codes current; a change
/// through [`Grid::obj_mut`] marks them all stale, and they are rebuilt on next use.
#[derive(Clone, Debug)]
pub struct Grid {
    width: usize,
    height: usize,
    cells: Vec<Option<ObjId>>,
    codes: CodeMap,
    codes_stale: bool,
    objects: Vec<WorldObj>,
}

impl Grid {
    /// An empty grid. Errors if either side is below 3, as Minigrid asserts.
    pub fn new(width: usize, height: usize) -> Result<Self, GridError> {
        if width < 3 || height < 3 {
            return Err(GridError::TooSmall { width, height });
        }
        Ok(Self {
            width,
            height,
            cells: vec![None; width * height],
            codes: CodeMap::new(width, height, 0),
            codes_stale: false,
            objects: Vec::new(),
        })
    }

    /// Empty every cell and forget every object, keeping the allocations (used by level resets).
    pub fn clear(&mut self, width: usize, height: usize) -> Result<(), GridError> {
        if width < 3 || height < 3 {
            return Err(GridError::TooSmall { width, height });
        }
        self.width = width;
        self.height = height;
        self.cells.clear();
        self.cells.resize(width * height, None);
        self.codes = CodeMap::new(width, height, self.codes.pad);
        self.codes_stale = false;
        self.objects.clear();
        Ok(())
    }

    /// Width in cells.
    #[inline]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in cells.
    #[inline]
    pub fn height(&self) -> usize {
        self.height
    }

    /// Whether `(x, y)` lies inside the grid.
    #[inline]
    pub fn in_bounds(&self, x: i64, y: i64) -> bool {
        x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height
    }

    /// Add an object to the arena without placing it; returns its id.
    pub fn add_object(&mut self, obj: WorldObj) -> ObjId {
        self.objects.push(obj);
        (self.objects.len() - 1) as ObjId
    }

    /// The object with id `id`.
    #[inline]
    pub fn obj(&self, id: ObjId) -> &WorldObj {
        &self.objects[id as usize]
    }

    /// The object with id `id`, mutably. Marks the cell codes stale (rebuilt on next use).
    #[inline]
    pub fn obj_mut(&mut self, id: ObjId) -> &mut WorldObj {
        self.codes_stale = true;
        &mut self.objects[id as usize]
    }

    /// Set an object's current position; positions do not show in codes, so nothing goes stale.
    #[inline]
    pub fn set_cur_pos(&mut self, id: ObjId, pos: Option<(i32, i32)>) {
        self.objects[id as usize].cur_pos = pos;
    }

    /// Change the object at `(x, y)` (which must hold `id`) and refresh just that cell's code.
    #[inline]
    pub fn update_placed(&mut self, x: usize, y: usize, id: ObjId, f: impl FnOnce(&mut WorldObj)) {
        debug_assert_eq!(self.get(x, y), Some(id));
        f(&mut self.objects[id as usize]);
        let k = self.codes.index(x as i64, y as i64);
        self.codes.data[k] = self.objects[id as usize].code();
    }

    /// Every cell's [`CellCode`]; rebuilt first if an object changed through `obj_mut`.
    #[inline]
    pub fn codes(&mut self) -> &CodeMap {
        if self.codes_stale {
            for y in 0..self.height {
                for x in 0..self.width {
                    let k = self.codes.index(x as i64, y as i64);
                    let cell = self.cells[y * self.width + x];
                    self.codes.data[k] = cell.map_or(EMPTY_CODE, |id| self.objects[id as usize].code());
                }
            }
            self.codes_stale = false;
        }
        &self.codes
    }

    /// The [`CellCode`] of `(x, y)`, from the code map when it is current.
    #[inline]
    pub fn code(&self, x: usize, y: usize) -> CellCode {
        if self.codes_stale {
            self.get(x, y).map_or(EMPTY_CODE, |id| self.obj(id).code())
        } else {
            self.codes.get(x as i64, y as i64)
        }
    }

    /// The code map if it is current (no `obj_mut` since it was last rebuilt).
    #[inline]
    pub fn fresh_codes(&self) -> Option<&CodeMap> {
        (!self.codes_stale).then_some(&self.codes)
    }

    /// Width of the outside-wall margin around the codes.
    pub fn code_padding(&self) -> usize {
        self.codes.pad
    }

    /// Rebuild the codes with a margin of `pad` outside-wall cells (views need `pad >= V - 1`).
    pub fn set_code_padding(&mut self, pad: usize) {
        self.codes = CodeMap::new(self.width, self.height, pad);
        self.codes_stale = true;
        self.codes();
    }

    /// Number of objects in the arena (placed, carried, inside boxes or removed).
    pub fn num_objects(&self) -> usize {
        self.objects.len()
    }

    /// All cells, row-major (`y * width + x`).
    #[inline]
    pub fn cells(&self) -> &[Option<ObjId>] {
        &self.cells
    }

    /// The object id at `(x, y)`. Panics outside the grid, as Minigrid asserts.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Option<ObjId> {
        assert!(x < self.width && y < self.height, "get({x}, {y}) outside grid");
        self.cells[y * self.width + x]
    }

    /// The object at `(x, y)`, if any.
    #[inline]
    pub fn get_obj(&self, x: usize, y: usize) -> Option<&WorldObj> {
        self.get(x, y).map(|id| self.obj(id))
    }

    /// Put `id` (or nothing) at `(x, y)`. Positions of the object are not touched, as in Minigrid.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, id: Option<ObjId>) {
        assert!(x < self.width && y < self.height, "set({x}, {y}) outside grid");
        self.cells[y * self.width + x] = id;
        let k = self.codes.index(x as i64, y as i64);
        self.codes.data[k] = id.map_or(EMPTY_CODE, |id| self.objects[id as usize].code());
    }

    /// Add `obj` to the arena and place it at `(x, y)`, setting `init_pos` and `cur_pos`.
    pub fn place(&mut self, x: usize, y: usize, mut obj: WorldObj) -> ObjId {
        obj.init_pos = Some((x as i32, y as i32));
        obj.cur_pos = Some((x as i32, y as i32));
        let id = self.add_object(obj);
        self.set(x, y, Some(id));
        id
    }

    /// Place a fresh object at `(x, y)` without touching its positions (Minigrid's `grid.set`).
    pub fn put(&mut self, x: usize, y: usize, obj: WorldObj) -> ObjId {
        let id = self.add_object(obj);
        self.set(x, y, Some(id));
        id
    }

    /// A horizontal line of fresh objects of `kind` starting at `(x, y)`, `length` cells long.
    pub fn horz_wall(&mut self, x: usize, y: usize, length: usize, kind: ObjectType, color: Color) {
        self.line(x, y, (1, 0), length, WorldObj::new(kind, color));
    }

    /// `length` fresh copies of `obj` from `(x, y)` stepping by `step` (one code computed, not one
    /// per cell: room walls are most of a level's cells).
    fn line(&mut self, x: usize, y: usize, step: (usize, usize), length: usize, obj: WorldObj) {
        if length == 0 {
            return;
        }
        let (lx, ly) = (x + step.0 * (length - 1), y + step.1 * (length - 1));
        assert!(lx < self.width && ly < self.height, "line to ({lx}, {ly}) leaves the grid");
        let code = obj.code();
        for k in 0..length {
            let (cx, cy) = (x + step.0 * k, y + step.1 * k);
            self.objects.push(obj.clone());
            self.cells[cy * self.width + cx] = Some((self.objects.len() - 1) as ObjId);
            let i = self.codes.index(cx as i64, cy as i64);
            self.codes.data[i] = code;
        }
    }

    /// A vertical line of fresh objects of `kind` starting at `(x, y)`, `length` cells long.
    pub fn vert_wall(&mut self, x: usize, y: usize, length: usize, kind: ObjectType, color: Color) {
        self.line(x, y, (0, 1), length, WorldObj::new(kind, color));
    }

    /// Grey walls around the `w x h` rectangle at `(x, y)`: top, bottom, left, right (Minigrid order).
    pub fn wall_rect(&mut self, x: usize, y: usize, w: usize, h: usize) {
        self.horz_wall(x, y, w, ObjectType::Wall, Color::Grey);
        self.horz_wall(x, y + h - 1, w, ObjectType::Wall, Color::Grey);
        self.vert_wall(x, y, h, ObjectType::Wall, Color::Grey);
        self.vert_wall(x + w - 1, y, h, ObjectType::Wall, Color::Grey);
    }

    /// Encoding of cell `(x, y)`: the object's triple or `(1, 0, 0)` for an empty cell.
    #[inline]
    pub fn encode_cell(&self, x: usize, y: usize) -> [u8; 3] {
        match self.get(x, y) {
            Some(id) => self.obj(id).encode(),
            None => code_encoding(EMPTY_CODE),
        }
    }

    /// Minigrid's `grid.encode()` (all visible) into `out`, laid out `[x][y][channel]`.
    /// Panics if `out` is not `width * height * 3` long.
    pub fn encode_into(&self, out: &mut [u8]) {
        assert_eq!(out.len(), self.width * self.height * 3, "encode_into: wrong buffer length");
        for x in 0..self.width {
            for y in 0..self.height {
                let o = (x * self.height + y) * 3;
                out[o..o + 3].copy_from_slice(&self.encode_cell(x, y));
            }
        }
    }

    /// `grid.encode()` as a new vector.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = vec![0; self.width * self.height * 3];
        self.encode_into(&mut out);
        out
    }

    /// Build a grid from a `[x][y][channel]` encoding (Minigrid's `Grid.decode`, keeping colours of
    /// goals and lava as given). Unseen, empty and agent cells decode to empty.
    pub fn decode(width: usize, height: usize, encoding: &[u8]) -> Result<Self, GridError> {
        let mut g = Self::new(width, height)?;
        if encoding.len() != width * height * 3 {
            return Err(GridError::BadEncoding {
                what: format!("encoding of length {} for a {width}x{height} grid", encoding.len()),
                triple: [0, 0, 0],
            });
        }
        for x in 0..width {
            for y in 0..height {
                let o = (x * height + y) * 3;
                let t = [encoding[o], encoding[o + 1], encoding[o + 2]];
                if let Some(obj) = decode_object(t, &format!("cell ({x}, {y})"))? {
                    g.place(x, y, obj);
                }
            }
        }
        Ok(g)
    }

    /// Minigrid's `grid.slice(top_x, top_y, w, h)`: cells outside this grid become grey walls.
    /// Objects are copied (Minigrid shares them), which is indistinguishable for encoding and rendering.
    pub fn slice(&self, top_x: i64, top_y: i64, w: usize, h: usize) -> Result<Self, GridError> {
        let mut g = Self::new(w, h)?;
        for j in 0..h {
            for i in 0..w {
                let (x, y) = (top_x + i as i64, top_y + j as i64);
                if self.in_bounds(x, y) {
                    if let Some(id) = self.get(x as usize, y as usize) {
                        g.put(i, j, self.obj(id).clone());
                    }
                } else {
                    g.put(i, j, WorldObj::new(ObjectType::Wall, Color::Grey));
                }
            }
        }
        Ok(g)
    }

    /// Minigrid's `rotate_left()` (counter-clockwise): old `(i, j)` goes to new `(j, width - 1 - i)`.
    pub fn rotate_left(&self) -> Self {
        let mut g = Self::new(self.height, self.width).expect("sides already >= 3");
        g.objects = self.objects.clone();
        for i in 0..self.width {
            for j in 0..self.height {
                g.set(j, self.width - 1 - i, self.get(i, j));
            }
        }
        g
    }
}

/// Decode one `(type, colour, state)` triple: `None` for unseen/empty/agent, an error for junk.
pub fn decode_object(t: [u8; 3], what: &str) -> Result<Option<WorldObj>, GridError> {
    let bad = || GridError::BadEncoding { what: what.to_string(), triple: t };
    let kind = ObjectType::from_index(t[0]).ok_or_else(bad)?;
    let color = Color::from_index(t[1]).ok_or_else(bad)?;
    Ok(match kind {
        ObjectType::Unseen | ObjectType::Empty | ObjectType::Agent => None,
        ObjectType::Door => Some(WorldObj::door(color, DoorState::from_index(t[2]).ok_or_else(bad)?)),
        _ if t[2] != 0 => return Err(bad()),
        _ => Some(WorldObj::new(kind, color)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_decode_round_trip() {
        let mut g = Grid::new(5, 4).unwrap();
        g.wall_rect(0, 0, 5, 4);
        g.place(1, 1, WorldObj::new(ObjectType::Key, Color::Red));
        g.place(2, 2, WorldObj::door(Color::Blue, DoorState::Locked));
        let e = g.encode();
        // Layout is [x][y][channel]: cell (x, y) starts at (x * height + y) * 3.
        let at = |x: usize, y: usize| &e[(x * 4 + y) * 3..(x * 4 + y) * 3 + 3];
        assert_eq!(at(1, 1), &[5, 0, 0]);
        assert_eq!(at(2, 2), &[4, 2, 2]);
        let d = Grid::decode(5, 4, &e).unwrap();
        assert_eq!(d.encode(), e);
    }

    #[test]
    fn rotate_left_four_times_is_identity() {
        let mut g = Grid::new(4, 3).unwrap();
        g.place(0, 1, WorldObj::new(ObjectType::Ball, Color::Green));
        let r = g.rotate_left();
        assert_eq!((r.width(), r.height()), (3, 4));
        // Old (0, 1) goes to new (1, 4 - 1 - 0) = (1, 3).
        assert_eq!(r.get_obj(1, 3).unwrap().kind, ObjectType::Ball);
        assert_eq!(r.rotate_left().rotate_left().rotate_left().encode(), g.encode());
    }

    #[test]
    fn bad_encoding_is_named() {
        let err = decode_object([5, 0, 1], "cell (1, 2)").unwrap_err();
        assert!(err.to_string().contains("cell (1, 2)"));
        assert!(Grid::new(2, 5).is_err());
    }
}
