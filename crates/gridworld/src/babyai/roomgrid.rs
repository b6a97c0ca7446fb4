//! Minigrid's `RoomGrid`: a grid of square rooms sharing walls, and the placement primitives that
//! level generators call, each drawing from the RNG in exactly Minigrid's order.

use super::confound::Confound;
use super::region::Region;
use crate::grid::{CodeMap, Grid};
use crate::object::{Color, ObjId, ObjectType, WorldObj};
use nprandom::NpRandom;
use std::fmt;

/// Why one generation attempt was abandoned; the level loop retries (without reseeding).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum GenError {
    /// Minigrid's `RejectSampling`: the sample was valid but unwanted.
    Reject(&'static str),
    /// Minigrid's `RecursionError`: a rejection loop ran out of tries.
    Recursion(&'static str),
}

impl fmt::Display for GenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Reject(why) => write!(f, "rejected: {why}"),
            Self::Recursion(why) => write!(f, "rejection sampling failed: {why}"),
        }
    }
}

/// Result of a generation step.
pub type GenResult<T> = Result<T, GenError>;

/// What a room's wall slot holds: nothing, a door, or an opening (wall removed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DoorSlot {
    /// A plain wall (Minigrid's `None`).
    Wall,
    /// A door object.
    Door(ObjId),
    /// The wall was removed (Minigrid's `True`).
    Open,
}

impl DoorSlot {
    /// Minigrid's truthiness of `room.doors[k]`: a door or an opening connects the rooms.
    pub fn connects(self) -> bool {
        self != Self::Wall
    }
}

/// One room. Sides are indexed 0 right, 1 down, 2 left, 3 up.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Room {
    /// Top-left corner (on the wall).
    pub top: (i64, i64),
    /// Side length including walls.
    pub size: i64,
    /// What each side holds.
    pub doors: [DoorSlot; 4],
    /// The door position on each side that has a neighbour.
    pub door_pos: [Option<(i64, i64)>; 4],
    /// The neighbouring room `(i, j)` on each side.
    pub neighbors: [Option<(usize, usize)>; 4],
    /// Minigrid's `room.locked`: set by `add_door` to the last added door's lock flag.
    pub locked: bool,
    /// Objects added through `place_in_room`, in order.
    pub objs: Vec<ObjId>,
}

impl Room {
    /// Whether `(x, y)` lies in the room rectangle, walls and doors included.
    pub fn pos_inside(&self, x: i64, y: i64) -> bool {
        x >= self.top.0 && y >= self.top.1 && x < self.top.0 + self.size && y < self.top.1 + self.size
    }
}

/// The world under construction: grid, agent pose, rooms and the RNG (Minigrid's `RoomGrid` env).
#[derive(Debug)]
pub struct Gen<'a> {
    /// The grid being filled.
    pub grid: Grid,
    /// Agent position; `(-1, -1)` while unplaced.
    pub agent_pos: (i64, i64),
    /// Agent direction.
    pub agent_dir: u8,
    /// Room side including walls.
    pub room_size: i64,
    /// Rooms per column.
    pub num_rows: usize,
    /// Rooms per row.
    pub num_cols: usize,
    /// Rooms, row-major: room `(i, j)` (column i, row j) is `rooms[j * num_cols + i]`.
    pub rooms: Vec<Room>,
    /// The env's random stream.
    pub rng: &'a mut NpRandom,
    /// A spurious correlation to impose on drawn colours (empty: Minigrid's behaviour).
    pub confound: &'a Confound,
}

/// Poses `place_agent` tries before giving the attempt up (Minigrid would loop forever).
pub const PLACE_AGENT_MAX_TRIES: u32 = 10_000;

/// Most rooms a layout may have (room sets are 64-bit masks).
pub const MAX_ROOMS: usize = 64;

/// The object kinds `add_object` and `add_distractors` draw from, in Minigrid's list order.
pub const DISTRACTOR_KINDS: [ObjectType; 3] = [ObjectType::Key, ObjectType::Ball, ObjectType::Box];

impl<'a> Gen<'a> {
    /// Minigrid's `RoomGrid._gen_grid`: walls of every room, door positions (random), provisional
    /// agent pose at the centre room's centre. `grid` is reused for its allocation.
    pub fn new(
        mut grid: Grid,
        room_size: i64,
        num_rows: usize,
        num_cols: usize,
        rng: &'a mut NpRandom,
        confound: &'a Confound,
    ) -> Self {
        let rs = room_size;
        let width = (rs - 1) as usize * num_cols + 1;
        let height = (rs - 1) as usize * num_rows + 1;
        grid.clear(width, height).expect("room grids are at least 3x3");
        let mut rooms = Vec::with_capacity(num_rows * num_cols);
        for j in 0..num_rows {
            for i in 0..num_cols {
                let top = (i as i64 * (rs - 1), j as i64 * (rs - 1));
                grid.wall_rect(top.0 as usize, top.1 as usize, rs as usize, rs as usize);
                rooms.push(Room {
                    top,
                    size: rs,
                    doors: [DoorSlot::Wall; 4],
                    door_pos: [None; 4],
                    neighbors: [None; 4],
                    locked: false,
                    objs: Vec::new(),
                });
            }
        }
        let mut g = Self {
            grid,
            agent_pos: (-1, -1),
            agent_dir: 0,
            room_size: rs,
            num_rows,
            num_cols,
            rooms,
            rng,
            confound,
        };
        for j in 0..num_rows {
            for i in 0..num_cols {
                let top = g.room(i, j).top;
                let (xl, yl) = (top.0 + 1, top.1 + 1);
                let (xm, ym) = (top.0 + rs - 1, top.1 + rs - 1);
                if i + 1 < num_cols {
                    let y = g.rng.rand_int(yl, ym);
                    let r = g.room_mut(i, j);
                    r.neighbors[0] = Some((i + 1, j));
                    r.door_pos[0] = Some((xm, y));
                }
                if j + 1 < num_rows {
                    let x = g.rng.rand_int(xl, xm);
                    let r = g.room_mut(i, j);
                    r.neighbors[1] = Some((i, j + 1));
                    r.door_pos[1] = Some((x, ym));
                }
                if i > 0 {
                    let p = g.room(i - 1, j).door_pos[0];
                    let r = g.room_mut(i, j);
                    r.neighbors[2] = Some((i - 1, j));
                    r.door_pos[2] = p;
                }
                if j > 0 {
                    let p = g.room(i, j - 1).door_pos[1];
                    let r = g.room_mut(i, j);
                    r.neighbors[3] = Some((i, j - 1));
                    r.door_pos[3] = p;
                }
            }
        }
        g.agent_pos = ((num_cols / 2) as i64 * (rs - 1) + rs / 2, (num_rows / 2) as i64 * (rs - 1) + rs / 2);
        g.agent_dir = 0;
        g
    }

    /// Room `(i, j)` (column, row).
    pub fn room(&self, i: usize, j: usize) -> &Room {
        &self.rooms[j * self.num_cols + i]
    }

    /// Room `(i, j)`, mutably.
    pub fn room_mut(&mut self, i: usize, j: usize) -> &mut Room {
        &mut self.rooms[j * self.num_cols + i]
    }

    /// The `(i, j)` of the room containing `(x, y)` (a shared wall belongs to the right/lower room).
    pub fn room_index_from_pos(&self, x: i64, y: i64) -> (usize, usize) {
        let i = (x / (self.room_size - 1)) as usize;
        let j = (y / (self.room_size - 1)) as usize;
        (i.min(self.num_cols - 1), j.min(self.num_rows - 1))
    }

    /// The cell in front of the agent.
    pub fn front_pos(&self) -> (i64, i64) {
        let (dx, dy) = crate::env::DIR_TO_VEC[self.agent_dir as usize];
        (self.agent_pos.0 + dx, self.agent_pos.1 + dy)
    }

    /// The object at `(x, y)`, if any.
    pub fn cell(&self, x: i64, y: i64) -> Option<&WorldObj> {
        self.grid.get_obj(x as usize, y as usize)
    }

    /// Minigrid's `place_obj`: rejection-sample a free cell in the rectangle (clipped to the grid),
    /// not the agent's, not rejected by `reject_next_to` if asked. `None` places nothing (used for
    /// the agent). Returns the object id (if any) and position.
    pub fn place_obj(
        &mut self,
        obj: Option<WorldObj>,
        top: (i64, i64),
        size: (i64, i64),
        reject_next_to_agent: bool,
        max_tries: u32,
    ) -> GenResult<(Option<ObjId>, (i64, i64))> {
        self.place_obj_where(obj, top, size, reject_next_to_agent, max_tries, |_| true)
    }

    /// [`Gen::place_obj`] that also rejects cells `allowed` refuses (checked last, so that a
    /// permissive `allowed` draws exactly as Minigrid).
    pub fn place_obj_where(
        &mut self,
        obj: Option<WorldObj>,
        top: (i64, i64),
        size: (i64, i64),
        reject_next_to_agent: bool,
        max_tries: u32,
        allowed: impl Fn((i64, i64)) -> bool,
    ) -> GenResult<(Option<ObjId>, (i64, i64))> {
        let top = (top.0.max(0), top.1.max(0));
        let (w, h) = (self.grid.width() as i64, self.grid.height() as i64);
        let mut tries = 0u32;
        let pos = loop {
            if tries > max_tries {
                return Err(GenError::Recursion("place_obj"));
            }
            tries += 1;
            let x = self.rng.rand_int(top.0, (top.0 + size.0).min(w));
            let y = self.rng.rand_int(top.1, (top.1 + size.1).min(h));
            if self.grid.get(x as usize, y as usize).is_some() || (x, y) == self.agent_pos {
                continue;
            }
            if reject_next_to_agent {
                let d = (x - self.agent_pos.0).abs() + (y - self.agent_pos.1).abs();
                if d < 2 {
                    continue;
                }
            }
            if !allowed((x, y)) {
                continue;
            }
            break (x, y);
        };
        let id = obj.map(|o| self.grid.place(pos.0 as usize, pos.1 as usize, o));
        Ok((id, pos))
    }

    /// Minigrid's `place_in_room`: `place_obj` in the room, away from the agent; adds to `objs`.
    /// A confound of position puts the object where it allows ([`Confound::allowed_at`]),
    /// drawing inside its region where it must lie there.
    pub fn place_in_room(&mut self, i: usize, j: usize, obj: WorldObj) -> GenResult<(ObjId, (i64, i64))> {
        self.place_in_room_where(i, j, obj, None)
    }

    /// [`Gen::place_in_room`], and with `region: Some((r, inside))` inside region `r` of the room
    /// or outside it.
    pub fn place_in_room_where(
        &mut self,
        i: usize,
        j: usize,
        obj: WorldObj,
        region: Option<(Region, bool)>,
    ) -> GenResult<(ObjId, (i64, i64))> {
        let (top, size) = (self.room(i, j).top, self.room_size);
        let confound: &'a Confound = self.confound;
        let (kind, color) = (obj.kind, obj.color);
        // Draw inside the one region the object must lie in, if any; else over the room.
        let inside =
            region.filter(|&(_, inside)| inside).map(|(r, _)| r).or_else(|| confound.home(kind, color));
        let (rect_top, rect_size) = match inside.map(|r| r.cells(top, size)) {
            Some(c) if c.is_empty() => return Err(GenError::Reject("the region has no cell in the room")),
            Some(c) => ((c.x.start, c.y.start), (c.x.end - c.x.start, c.y.end - c.y.start)),
            None => (top, (size, size)),
        };
        let constrained = region.is_some() || !confound.placements.is_empty();
        let allowed = |pos: (i64, i64)| {
            !constrained
                || (region.is_none_or(|(r, inside)| r.cells(top, size).contains(pos) == inside)
                    && confound.allowed_at(kind, color, pos, size))
        };
        let (id, pos) = self.place_obj_where(Some(obj), rect_top, rect_size, true, 1000, allowed)?;
        let id = id.expect("an object was placed");
        self.room_mut(i, j).objs.push(id);
        Ok((id, pos))
    }

    /// Minigrid's `add_object`: kind drawn first (key, ball, box), then colour.
    pub fn add_object(
        &mut self,
        i: usize,
        j: usize,
        kind: Option<ObjectType>,
        color: Option<Color>,
    ) -> GenResult<(ObjId, (i64, i64))> {
        let (kind_drawn, color_drawn) = (kind.is_none(), color.is_none());
        let mut kind = kind.unwrap_or_else(|| self.rng.rand_elem(&DISTRACTOR_KINDS));
        let mut color = color.unwrap_or_else(|| Color::random(self.rng));
        if color_drawn {
            color = self.confound.fix_color(kind, color, &Color::NAMES_SORTED, self.rng)?;
        } else if kind_drawn {
            kind = self.confound.fix_type(color, kind, &DISTRACTOR_KINDS, self.rng)?;
        }
        self.place_in_room(i, j, WorldObj::new(kind, color))
    }

    /// Minigrid's `add_door`: side drawn until it has a neighbour and no door, then colour, then lock
    /// flag; sets `room.locked` to the flag (overwriting). Panics if the side already has a door or
    /// opening, as Minigrid asserts.
    pub fn add_door(
        &mut self,
        i: usize,
        j: usize,
        side: Option<usize>,
        color: Option<Color>,
        locked: Option<bool>,
    ) -> (ObjId, (i64, i64)) {
        let side = side.unwrap_or_else(|| loop {
            let k = self.rng.rand_int(0, 4) as usize;
            let r = self.room(i, j);
            if r.neighbors[k].is_some() && r.doors[k] == DoorSlot::Wall {
                break k;
            }
        });
        let color = color.unwrap_or_else(|| {
            let c = Color::random(self.rng);
            // Cannot fail: at most 4 pairs (one per type), 6 colours to choose from.
            self.confound
                .fix_color(ObjectType::Door, c, &Color::NAMES_SORTED, self.rng)
                .expect("six colours leave one outside the confound's pairs")
        });
        let locked = locked.unwrap_or_else(|| self.rng.rand_bool());
        assert_eq!(self.room(i, j).doors[side], DoorSlot::Wall, "door already exists");
        let pos = self.room(i, j).door_pos[side].expect("a door position on a side with a neighbour");
        let mut door = WorldObj::door(
            color,
            if locked { crate::object::DoorState::Locked } else { crate::object::DoorState::Closed },
        );
        door.cur_pos = Some((pos.0 as i32, pos.1 as i32));
        let id = self.grid.put(pos.0 as usize, pos.1 as usize, door);
        let (ni, nj) = self.room(i, j).neighbors[side].expect("neighbour");
        let room = self.room_mut(i, j);
        room.locked = locked;
        room.doors[side] = DoorSlot::Door(id);
        self.room_mut(ni, nj).doors[(side + 2) % 4] = DoorSlot::Door(id);
        (id, pos)
    }

    /// Minigrid's `remove_wall`: clear the shared wall except its two corners.
    pub fn remove_wall(&mut self, i: usize, j: usize, side: usize) {
        let r = self.room(i, j);
        assert_eq!(r.doors[side], DoorSlot::Wall, "door exists on this wall");
        let (ni, nj) = r.neighbors[side].expect("invalid wall");
        let ((tx, ty), s) = (r.top, r.size);
        for k in 1..s - 1 {
            let (x, y) = match side {
                0 => (tx + s - 1, ty + k),
                1 => (tx + k, ty + s - 1),
                2 => (tx, ty + k),
                _ => (tx + k, ty),
            };
            self.grid.set(x as usize, y as usize, None);
        }
        self.room_mut(i, j).doors[side] = DoorSlot::Open;
        self.room_mut(ni, nj).doors[(side + 2) % 4] = DoorSlot::Open;
    }

    /// Minigrid's `RoomGrid.place_agent`: room column then row drawn if absent; repeat (position in
    /// the room, then a random direction) until the agent does not face an object other than a wall.
    pub fn place_agent(&mut self, i: Option<usize>, j: Option<usize>) -> GenResult<(i64, i64)> {
        let i = i.unwrap_or_else(|| self.rng.rand_int(0, self.num_cols as i64) as usize);
        let j = j.unwrap_or_else(|| self.rng.rand_int(0, self.num_rows as i64) as usize);
        let (top, size) = (self.room(i, j).top, self.room_size);
        for tries in 0.. {
            // Minigrid loops forever when every free cell of the room faces an object (it hangs
            // on e.g. SynthS5R2 seed 1741); we give the attempt up instead, so it is retried.
            if tries >= PLACE_AGENT_MAX_TRIES {
                return Err(GenError::Recursion("place_agent: every free cell faces an object"));
            }
            self.agent_pos = (-1, -1);
            let (_, pos) = self.place_obj(None, top, (size, size), false, 1000)?;
            self.agent_pos = pos;
            self.agent_dir = self.rng.rand_int(0, 4) as u8;
            let (fx, fy) = self.front_pos();
            match self.cell(fx, fy) {
                None => break,
                Some(o) if o.kind == ObjectType::Wall => break,
                Some(_) => {}
            }
        }
        Ok(self.agent_pos)
    }

    /// Minigrid's `connect_all`: add unlocked doors at random until every room is reachable from
    /// the agent's room. Door colours are drawn from `door_colors`.
    pub fn connect_all(&mut self, door_colors: &[Color], max_itrs: u32) -> GenResult<Vec<ObjId>> {
        let start = self.room_index_from_pos(self.agent_pos.0, self.agent_pos.1);
        let n = self.num_rows * self.num_cols;
        let mut added = Vec::new();
        let mut itrs = 0u32;
        loop {
            if itrs > max_itrs {
                return Err(GenError::Recursion("connect_all"));
            }
            itrs += 1;
            if self.reachable_rooms(start) == n {
                break;
            }
            let i = self.rng.rand_int(0, self.num_cols as i64) as usize;
            let j = self.rng.rand_int(0, self.num_rows as i64) as usize;
            let k = self.rng.rand_int(0, 4) as usize;
            let r = self.room(i, j);
            if r.door_pos[k].is_none() || r.doors[k].connects() {
                continue;
            }
            let (ni, nj) = r.neighbors[k].expect("a door position implies a neighbour");
            if r.locked || self.room(ni, nj).locked {
                continue;
            }
            let color = self.rng.rand_elem(door_colors);
            let color = self.confound.fix_color(ObjectType::Door, color, door_colors, self.rng)?;
            added.push(self.add_door(i, j, Some(k), Some(color), Some(false)).0);
        }
        Ok(added)
    }

    /// Number of rooms reachable from `start` through doors (locked ones count) and openings.
    /// Allocation-free (it runs once per `connect_all` iteration): rooms fit a 64-bit mask, and
    /// every room pushes at most four neighbours, once.
    fn reachable_rooms(&self, start: (usize, usize)) -> usize {
        assert!(self.rooms.len() <= MAX_ROOMS, "at most {MAX_ROOMS} rooms");
        let mut seen = 0u64;
        let mut stack = [0usize; 4 * MAX_ROOMS + 1];
        stack[0] = start.1 * self.num_cols + start.0;
        let (mut top, mut count) = (1usize, 0usize);
        while top > 0 {
            top -= 1;
            let k = stack[top];
            if seen >> k & 1 == 1 {
                continue;
            }
            seen |= 1 << k;
            count += 1;
            let r = &self.rooms[k];
            for side in 0..4 {
                if r.doors[side].connects() {
                    let (i, j) = r.neighbors[side].expect("a connected side has a neighbour");
                    stack[top] = j * self.num_cols + i;
                    top += 1;
                }
            }
        }
        count
    }

    /// Minigrid's `add_distractors`: colour drawn first, then kind; unique (type, colour) over all
    /// rooms' objects if `all_unique`; room drawn (column, then row) where not given.
    pub fn add_distractors(
        &mut self,
        i: Option<usize>,
        j: Option<usize>,
        n: usize,
        all_unique: bool,
    ) -> GenResult<Vec<ObjId>> {
        let mut existing: Vec<(ObjectType, Color)> = Vec::new();
        for r in &self.rooms {
            for &id in &r.objs {
                let o = self.grid.obj(id);
                existing.push((o.kind, o.color));
            }
        }
        let mut dists = Vec::with_capacity(n);
        while dists.len() < n {
            let color = self.rng.rand_elem(&Color::NAMES_SORTED);
            let kind = self.rng.rand_elem(&DISTRACTOR_KINDS);
            let color = self.confound.fix_color(kind, color, &Color::NAMES_SORTED, self.rng)?;
            if all_unique && existing.contains(&(kind, color)) {
                // Minigrid redraws until it finds a new pair; a confound can leave none (it
                // removes colours), and then redrawing would never end.
                let left = DISTRACTOR_KINDS.iter().any(|&k| {
                    self.confound.colors_for(k, &Color::NAMES_SORTED).any(|c| !existing.contains(&(k, c)))
                });
                if !left {
                    return Err(GenError::Reject(
                        "add_distractors: the confound leaves no unique object to add",
                    ));
                }
                continue;
            }
            let ri = i.unwrap_or_else(|| self.rng.rand_int(0, self.num_cols as i64) as usize);
            let rj = j.unwrap_or_else(|| self.rng.rand_int(0, self.num_rows as i64) as usize);
            let (id, _) = self.add_object(ri, rj, Some(kind), Some(color))?;
            existing.push((kind, color));
            dists.push(id);
        }
        Ok(dists)
    }

    /// Minigrid's `check_objs_reachable`: flood fill from the agent through empty cells and doors;
    /// every object and door must be reached.
    pub fn objs_reachable(&self) -> bool {
        match self.grid.fresh_codes() {
            Some(codes) if codes.pad() >= 1 => self.objs_reachable_by_codes(codes),
            _ => self.objs_reachable_by_cells(),
        }
    }

    /// [`Gen::objs_reachable`] over the padded cell codes: the margin's walls bound the flood, so
    /// no bounds tests, and no object lookups.
    fn objs_reachable_by_codes(&self, codes: &CodeMap) -> bool {
        let (w, h) = (self.grid.width() as i64, self.grid.height() as i64);
        let (ax, ay) = self.agent_pos;
        let data = codes.data();
        let mut reach = vec![false; data.len()];
        let mut stack: Vec<u32> = Vec::with_capacity((w * h) as usize);
        if (0..w).contains(&ax) && (0..h).contains(&ay) {
            let k = codes.index(ax, ay);
            reach[k] = true;
            stack.push(k as u32);
        }
        let pitch = codes.pitch();
        let (empty, door) = (ObjectType::Empty as u32, ObjectType::Door as u32);
        while let Some(k) = stack.pop() {
            let k = k as usize;
            // Anything but a door stops the flood (it is reached, but nothing beyond it).
            let kind = data[k] & 0xFF;
            if kind != empty && kind != door {
                continue;
            }
            for n in [k + 1, k - 1, k + pitch, k - pitch] {
                if !reach[n] {
                    reach[n] = true;
                    stack.push(n as u32);
                }
            }
        }
        let wall = ObjectType::Wall as u32;
        (0..h).all(|y| {
            let row = codes.index(0, y);
            (row..row + w as usize)
                .all(|k| reach[k] || matches!(data[k] & 0xFF, t if t == empty || t == wall))
        })
    }

    fn objs_reachable_by_cells(&self) -> bool {
        let (w, h) = (self.grid.width(), self.grid.height());
        let cells = self.grid.cells();
        let mut reach = vec![false; w * h];
        let mut stack: Vec<(usize, usize)> = Vec::with_capacity(w * h / 2);
        let (ax, ay) = self.agent_pos;
        if ax >= 0 && ay >= 0 && (ax as usize) < w && (ay as usize) < h {
            stack.push((ax as usize, ay as usize));
        }
        while let Some((x, y)) = stack.pop() {
            let k = y * w + x;
            if reach[k] {
                continue;
            }
            reach[k] = true;
            // Anything but a door stops the flood (it is reached, but nothing beyond it).
            if cells[k].is_some_and(|id| self.grid.obj(id).kind != ObjectType::Door) {
                continue;
            }
            if x + 1 < w && !reach[k + 1] {
                stack.push((x + 1, y));
            }
            if x > 0 && !reach[k - 1] {
                stack.push((x - 1, y));
            }
            if y + 1 < h && !reach[k + w] {
                stack.push((x, y + 1));
            }
            if y > 0 && !reach[k - w] {
                stack.push((x, y - 1));
            }
        }
        cells
            .iter()
            .zip(&reach)
            .all(|(c, &r)| r || c.is_none_or(|id| self.grid.obj(id).kind == ObjectType::Wall))
    }

    /// `check_objs_reachable()` with `raise=True`.
    pub fn check_objs_reachable(&self) -> GenResult<()> {
        if self.objs_reachable() {
            Ok(())
        } else {
            Err(GenError::Reject("unreachable object"))
        }
    }

    /// Minigrid's `open_all_doors`: every door referenced by a room is opened (lock flag kept).
    pub fn open_all_doors(&mut self) {
        let ids: Vec<ObjId> = self
            .rooms
            .iter()
            .flat_map(|r| r.doors.iter())
            .filter_map(|d| if let DoorSlot::Door(id) = d { Some(*id) } else { None })
            .collect();
        for id in ids {
            self.grid.obj_mut(id).is_open = true;
        }
    }
}
