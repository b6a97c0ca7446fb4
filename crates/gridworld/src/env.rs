//! The Minigrid environment core: agent pose, the seven actions, rewards, termination, the
//! egocentric partial view and both kinds of frame.

use crate::grid::{Grid, GridError};
use crate::object::{code_encoding, ObjId, ObjectType, EMPTY_CODE};
use crate::render::Renderer;
use crate::view::{View, ViewPose, MAX_VIEW_SIZE};
use nprandom::NpRandom;
use std::fmt;

/// Minigrid's action set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Action {
    /// Turn counter-clockwise.
    Left = 0,
    /// Turn clockwise.
    Right = 1,
    /// Move one cell forward if the cell is empty or can be overlapped.
    Forward = 2,
    /// Pick up the object in front, if hands are empty.
    Pickup = 3,
    /// Drop the carried object onto the empty cell in front.
    Drop = 4,
    /// Toggle (open, close, unlock, open a box) the object in front.
    Toggle = 5,
    /// Do nothing (BabyAI's "done").
    Done = 6,
}

impl Action {
    /// All actions in index order.
    pub const ALL: [Action; 7] =
        [Self::Left, Self::Right, Self::Forward, Self::Pickup, Self::Drop, Self::Toggle, Self::Done];

    /// The action with Minigrid's index `i`, if any.
    pub fn from_index(i: i64) -> Option<Self> {
        usize::try_from(i).ok().and_then(|i| Self::ALL.get(i).copied())
    }
}

/// Unit vector for each direction (0 = east, 1 = south, 2 = west, 3 = north; y grows down).
pub const DIR_TO_VEC: [(i64, i64); 4] = [(1, 0), (0, 1), (-1, 0), (0, -1)];

/// Why an environment could not be built or stepped.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EnvError {
    /// The grid itself was invalid.
    Grid(GridError),
    /// An argument had an invalid value.
    InvalidArgument {
        /// Which argument.
        name: &'static str,
        /// What was wrong with it.
        reason: String,
    },
    /// An action index outside 0..=6.
    UnknownAction(i64),
    /// The cell in front of the agent lies outside the grid (the world is not walled in).
    FrontOutOfBounds((i64, i64)),
}

impl fmt::Display for EnvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Grid(e) => e.fmt(f),
            Self::InvalidArgument { name, reason } => write!(f, "invalid {name}: {reason}"),
            Self::UnknownAction(a) => write!(f, "unknown action: {a} (expected 0..=6)"),
            Self::FrontOutOfBounds(p) => {
                write!(f, "the cell in front of the agent, {p:?}, is outside the grid")
            }
        }
    }
}

impl std::error::Error for EnvError {}

impl From<GridError> for EnvError {
    fn from(e: GridError) -> Self {
        Self::Grid(e)
    }
}

/// Settings that Minigrid passes to `MiniGridEnv.__init__`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EnvConfig {
    /// Episode length limit; `truncated` once `step_count >= max_steps`.
    pub max_steps: u32,
    /// Side of the square egocentric view (odd, >= 3).
    pub agent_view_size: usize,
    /// Whether walls and shut doors are transparent.
    pub see_through_walls: bool,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self { max_steps: 100, agent_view_size: 7, see_through_walls: false }
    }
}

/// Result of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// `1 - 0.9 * step_count / max_steps` on reaching a goal, else 0.
    pub reward: f64,
    /// The agent stepped onto a goal or lava.
    pub terminated: bool,
    /// `step_count >= max_steps`.
    pub truncated: bool,
}

/// A Minigrid world with an agent in it (Minigrid's `MiniGridEnv` minus level generation).
#[derive(Clone, Debug)]
pub struct GridEnv {
    /// The world.
    pub grid: Grid,
    agent_pos: (i64, i64),
    agent_dir: u8,
    carrying: Option<ObjId>,
    /// Steps taken since the state was set.
    pub step_count: u32,
    config: EnvConfig,
    /// The mission string reported in observations.
    pub mission: String,
    /// The environment's random stream (`env.np_random`).
    pub rng: NpRandom,
    view: View,
    renderer: Renderer,
}

impl GridEnv {
    /// An environment over `grid` with the agent at `agent_pos` facing `agent_dir`, optionally
    /// carrying an object from the grid's arena. Errors name the offending argument.
    pub fn new(
        grid: Grid,
        agent_pos: (i64, i64),
        agent_dir: u8,
        carrying: Option<ObjId>,
        config: EnvConfig,
        mission: impl Into<String>,
    ) -> Result<Self, EnvError> {
        let v = config.agent_view_size;
        if !(3..=MAX_VIEW_SIZE).contains(&v) || v % 2 == 0 {
            return Err(EnvError::InvalidArgument {
                name: "agent_view_size",
                reason: format!("must be odd and in 3..={MAX_VIEW_SIZE}, got {v}"),
            });
        }
        if config.max_steps == 0 {
            return Err(EnvError::InvalidArgument { name: "max_steps", reason: "must be >= 1".into() });
        }
        let mut env = Self {
            grid,
            agent_pos: (0, 0),
            agent_dir: 0,
            carrying: None,
            step_count: 0,
            config,
            mission: mission.into(),
            rng: NpRandom::from_seed(0),
            view: View::new(v),
            renderer: Renderer::new(),
        };
        env.set_agent(agent_pos, agent_dir)?;
        env.set_carrying(carrying)?;
        Ok(env)
    }

    /// Move the agent; the target cell must be inside the grid and empty or overlappable.
    pub fn set_agent(&mut self, pos: (i64, i64), dir: u8) -> Result<(), EnvError> {
        if dir > 3 {
            return Err(EnvError::InvalidArgument {
                name: "agent_dir",
                reason: format!("must be 0..=3, got {dir}"),
            });
        }
        if !self.grid.in_bounds(pos.0, pos.1) {
            return Err(GridError::OutOfBounds { what: "agent_pos".into(), pos }.into());
        }
        if let Some(o) = self.grid.get_obj(pos.0 as usize, pos.1 as usize) {
            if !o.can_overlap() {
                return Err(EnvError::InvalidArgument {
                    name: "agent_pos",
                    reason: format!("the agent cannot stand on the {} at {pos:?}", o.kind),
                });
            }
        }
        self.agent_pos = pos;
        self.agent_dir = dir;
        Ok(())
    }

    /// Set the carried object (an arena id not placed in the grid), marking it as carried.
    pub fn set_carrying(&mut self, id: Option<ObjId>) -> Result<(), EnvError> {
        if let Some(id) = id {
            if id as usize >= self.grid.num_objects() {
                return Err(EnvError::InvalidArgument {
                    name: "carrying",
                    reason: format!("no object with id {id}"),
                });
            }
            self.grid.set_cur_pos(id, Some((-1, -1)));
        }
        self.carrying = id;
        Ok(())
    }

    /// Replace the world with a freshly generated one (agent not carrying, step count 0), keeping
    /// every buffer; returns the previous grid so its allocation can be reused.
    pub fn install(&mut self, grid: Grid, agent_pos: (i64, i64), agent_dir: u8) -> Result<Grid, EnvError> {
        let old = std::mem::replace(&mut self.grid, grid);
        if let Err(e) = self.set_agent(agent_pos, agent_dir) {
            self.grid = old;
            return Err(e);
        }
        self.carrying = None;
        self.step_count = 0;
        Ok(old)
    }

    /// Put `id` in the agent's hands without touching its positions (Minigrid's `env.carrying = obj`).
    pub fn force_carrying(&mut self, id: Option<ObjId>) {
        self.carrying = id;
    }

    /// Agent position `(x, y)`.
    #[inline]
    pub fn agent_pos(&self) -> (i64, i64) {
        self.agent_pos
    }

    /// Agent direction (0 = east, 1 = south, 2 = west, 3 = north).
    #[inline]
    pub fn agent_dir(&self) -> u8 {
        self.agent_dir
    }

    /// The carried object's id, if any.
    #[inline]
    pub fn carrying(&self) -> Option<ObjId> {
        self.carrying
    }

    /// The environment's settings.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// Change the step limit (takes effect on the next step).
    pub fn set_max_steps(&mut self, max_steps: u32) -> Result<(), EnvError> {
        if max_steps == 0 {
            return Err(EnvError::InvalidArgument { name: "max_steps", reason: "must be >= 1".into() });
        }
        self.config.max_steps = max_steps;
        Ok(())
    }

    /// The direction the agent faces, as a unit vector.
    #[inline]
    pub fn dir_vec(&self) -> (i64, i64) {
        DIR_TO_VEC[self.agent_dir as usize]
    }

    /// The vector pointing to the agent's right.
    #[inline]
    pub fn right_vec(&self) -> (i64, i64) {
        let (dx, dy) = self.dir_vec();
        (-dy, dx)
    }

    /// The cell in front of the agent.
    #[inline]
    pub fn front_pos(&self) -> (i64, i64) {
        let (dx, dy) = self.dir_vec();
        (self.agent_pos.0 + dx, self.agent_pos.1 + dy)
    }

    /// Minigrid's `_reward()` for the current step count.
    #[inline]
    pub fn success_reward(&self) -> f64 {
        1.0 - 0.9 * (self.step_count as f64 / self.config.max_steps as f64)
    }

    /// Apply one action with Minigrid's semantics. Allocates nothing.
    pub fn step(&mut self, action: Action) -> Result<StepOutcome, EnvError> {
        let fwd = self.front_pos();
        if !self.grid.in_bounds(fwd.0, fwd.1) {
            return Err(EnvError::FrontOutOfBounds(fwd));
        }
        self.step_count += 1;
        let (fx, fy) = (fwd.0 as usize, fwd.1 as usize);
        let fwd_cell = self.grid.get(fx, fy);
        let mut out = StepOutcome { reward: 0.0, terminated: false, truncated: false };
        match action {
            Action::Left => self.agent_dir = (self.agent_dir + 3) % 4,
            Action::Right => self.agent_dir = (self.agent_dir + 1) % 4,
            Action::Forward => {
                let obj = fwd_cell.map(|id| self.grid.obj(id));
                if obj.is_none_or(|o| o.can_overlap()) {
                    self.agent_pos = fwd;
                }
                match obj.map(|o| o.kind) {
                    Some(ObjectType::Goal) => {
                        out.terminated = true;
                        out.reward = self.success_reward();
                    }
                    Some(ObjectType::Lava) => out.terminated = true,
                    _ => {}
                }
            }
            Action::Pickup => {
                if let Some(id) = fwd_cell {
                    if self.grid.obj(id).can_pickup() && self.carrying.is_none() {
                        self.carrying = Some(id);
                        self.grid.set_cur_pos(id, Some((-1, -1)));
                        self.grid.set(fx, fy, None);
                    }
                }
            }
            Action::Drop => {
                if let (None, Some(id)) = (fwd_cell, self.carrying) {
                    self.grid.set(fx, fy, Some(id));
                    self.grid.set_cur_pos(id, Some((fwd.0 as i32, fwd.1 as i32)));
                    self.carrying = None;
                }
            }
            Action::Toggle => {
                if let Some(id) = fwd_cell {
                    self.toggle(id, fx, fy);
                }
            }
            Action::Done => {}
        }
        out.truncated = self.step_count >= self.config.max_steps;
        Ok(out)
    }

    /// Minigrid's `toggle` of the object `id` at `(x, y)`.
    fn toggle(&mut self, id: ObjId, x: usize, y: usize) {
        let carried_key_color =
            self.carrying.map(|c| self.grid.obj(c)).filter(|c| c.kind == ObjectType::Key).map(|c| c.color);
        match self.grid.obj(id).kind {
            ObjectType::Door => self.grid.update_placed(x, y, id, |door| {
                if !door.is_locked {
                    door.is_open = !door.is_open;
                } else if carried_key_color == Some(door.color) {
                    // The key is not consumed; an unlocked door never re-locks.
                    door.is_locked = false;
                    door.is_open = true;
                }
            }),
            ObjectType::Box => {
                // The revealed object's positions are left untouched, as in Minigrid.
                let contents = self.grid.obj(id).contains;
                self.grid.set(x, y, contents);
            }
            _ => {}
        }
    }

    /// Side of the egocentric view.
    #[inline]
    pub fn view_size(&self) -> usize {
        self.config.agent_view_size
    }

    /// World position of view cell `(vx, vy)`; the agent sits at `(V/2, V-1)` looking towards vy = 0.
    #[inline]
    fn view_to_world(&self, vx: usize, vy: usize) -> (i64, i64) {
        let v = self.view_size() as i64;
        let (f, r) = (self.dir_vec(), self.right_vec());
        let (ahead, right) = (v - 1 - vy as i64, vx as i64 - v / 2);
        (self.agent_pos.0 + f.0 * ahead + r.0 * right, self.agent_pos.1 + f.1 * ahead + r.1 * right)
    }

    /// Recompute the view (`gen_obs_grid`).
    fn compute_view(&mut self) {
        // Also covers a grid swapped in through the public field.
        self.view_codes();
        let pose =
            ViewPose { corner: self.view_to_world(0, 0), forward: self.dir_vec(), right: self.right_vec() };
        let carried = self.carrying.map_or(EMPTY_CODE, |id| self.grid.obj(id).code());
        let see_through = self.config.see_through_walls;
        self.view.compute(self.grid.codes(), pose, carried, see_through);
    }

    /// The observation image (`obs["image"]`): `V x V x 3`, laid out `[vx][vy][channel]`.
    /// Panics if `out` is not `V * V * 3` long. Allocates nothing.
    pub fn observe_into(&mut self, out: &mut [u8]) {
        let v = self.view_size();
        assert_eq!(out.len(), v * v * 3, "observe_into: wrong buffer length");
        self.compute_view();
        self.view.encode_into(out);
    }

    /// The visibility mask of the current view, `[vx][vy]` (Minigrid's `vis_mask`).
    /// Panics if `out` is not `V * V` long.
    pub fn visibility_into(&mut self, out: &mut [bool]) {
        let v = self.view_size();
        assert_eq!(out.len(), v * v, "visibility_into: wrong buffer length");
        self.compute_view();
        for (k, seen) in out.iter_mut().enumerate() {
            *seen = self.view.seen(k / v, k % v);
        }
    }

    /// Call `f(x, y)` for every world cell the current view shows, skipping view cells outside
    /// the grid (the BabyAI bot's `process_obs`). Allocates nothing.
    pub fn for_each_seen(&mut self, mut f: impl FnMut(i64, i64)) {
        self.compute_view();
        let r = self.right_vec();
        for vy in 0..self.view_size() {
            let (x0, y0) = self.view_to_world(0, vy);
            let mut row = self.view.seen_row(vy);
            while row != 0 {
                let vx = row.trailing_zeros() as i64;
                row &= row - 1;
                let (x, y) = (x0 + r.0 * vx, y0 + r.1 * vx);
                if self.grid.in_bounds(x, y) {
                    f(x, y);
                }
            }
        }
    }

    /// The grid's cell codes with a margin of at least `V - 1` cells, current.
    pub fn view_codes(&mut self) -> &crate::grid::CodeMap {
        if self.grid.code_padding() < self.view_size() - 1 {
            self.grid.set_code_padding(self.view_size() - 1);
        }
        self.grid.codes()
    }

    /// Whether `(x, y)` lies inside the agent's view square, occlusion aside (Minigrid's `in_view`).
    pub fn in_view(&self, x: i64, y: i64) -> bool {
        let v = self.view_size() as i64;
        let (f, r) = (self.dir_vec(), self.right_vec());
        let (lx, ly) = (x - self.agent_pos.0, y - self.agent_pos.1);
        let (ahead, right) = (f.0 * lx + f.1 * ly, r.0 * lx + r.1 * ly);
        (0..v).contains(&ahead) && (-(v / 2)..=v / 2).contains(&right)
    }

    /// `FullyObsWrapper`'s image: the grid encoding with the agent cell set to `(10, 0, dir)`.
    pub fn full_encoding_into(&self, out: &mut [u8]) {
        self.grid.encode_into(out);
        let o = (self.agent_pos.0 as usize * self.grid.height() + self.agent_pos.1 as usize) * 3;
        out[o..o + 3].copy_from_slice(&[ObjectType::Agent as u8, 0, self.agent_dir]);
    }

    /// `(height, width)` in pixels of a full frame at `tile_size`.
    pub fn frame_shape(&self, tile_size: usize) -> (usize, usize) {
        (self.grid.height() * tile_size, self.grid.width() * tile_size)
    }

    /// [`GridEnv::render`] copied into `out`. Panics if `out` is not `H*ts x W*ts x 3` long.
    pub fn render_into(&mut self, tile_size: usize, highlight: bool, out: &mut [u8]) {
        out.copy_from_slice(self.render(tile_size, highlight));
    }

    /// Minigrid's full frame (`get_full_render`): `H*ts x W*ts x 3` RGB, optionally highlighting the
    /// cells the agent sees. The slice lives in the renderer's cache until the next render.
    pub fn render(&mut self, tile_size: usize, highlight: bool) -> &[u8] {
        let (w, h) = (self.grid.width(), self.grid.height());
        if highlight {
            self.compute_view();
        }
        let vi = self.view_size() as i64;
        let (ax, ay) = self.agent_pos;
        let dir = self.agent_dir;
        let (f, r) = (self.dir_vec(), self.right_vec());
        let Self { grid, renderer, view, .. } = self;
        let codes = grid.codes();
        renderer.draw_grid(tile_size, w, h, |i, j| {
            let (lx, ly) = (i as i64 - ax, j as i64 - ay);
            let hl = highlight && {
                // World to view coordinates (the inverse of `view_to_world`).
                let vx = r.0 * lx + r.1 * ly + vi / 2;
                let vy = vi - 1 - (f.0 * lx + f.1 * ly);
                (0..vi).contains(&vx) && (0..vi).contains(&vy) && view.seen(vx as usize, vy as usize)
            };
            let here = lx == 0 && ly == 0;
            (code_encoding(codes.get(i as i64, j as i64)), here.then_some(dir), hl)
        })
    }

    /// [`GridEnv::render_agent_view`] copied into `out`. Panics if `out` has the wrong length.
    pub fn render_agent_view_into(&mut self, tile_size: usize, out: &mut [u8]) {
        out.copy_from_slice(self.render_agent_view(tile_size));
    }

    /// Minigrid's agent-POV frame (`get_pov_render`): the `V x V` view with hidden cells blank, the
    /// agent at the bottom centre facing up, visible cells highlighted. The slice lives in the
    /// renderer's cache until the next render.
    pub fn render_agent_view(&mut self, tile_size: usize) -> &[u8] {
        self.compute_view();
        let v = self.view_size();
        let Self { renderer, view, .. } = self;
        renderer.draw_grid(tile_size, v, v, |i, j| {
            let here = (i, j) == (v / 2, v - 1);
            (code_encoding(view.shown_code(i, j)), here.then_some(3), view.seen(i, j))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::{Color, DoorState, WorldObj};

    fn room(w: usize, h: usize) -> Grid {
        let mut g = Grid::new(w, h).unwrap();
        g.wall_rect(0, 0, w, h);
        g
    }

    #[test]
    fn success_on_the_last_step_terminates_and_truncates() {
        let mut g = room(5, 5);
        g.place(2, 1, WorldObj::new(ObjectType::Goal, Color::Green));
        let cfg = EnvConfig { max_steps: 1, ..Default::default() };
        let mut env = GridEnv::new(g, (1, 1), 0, None, cfg, "").unwrap();
        let o = env.step(Action::Forward).unwrap();
        assert_eq!(o, StepOutcome { reward: 0.09999999999999998, terminated: true, truncated: true });
    }

    #[test]
    fn locked_door_needs_a_key_of_its_colour_and_keeps_it() {
        let mut g = room(5, 5);
        let door = g.place(2, 1, WorldObj::door(Color::Red, DoorState::Locked));
        let key = g.add_object(WorldObj::new(ObjectType::Key, Color::Blue));
        let mut env = GridEnv::new(g, (1, 1), 0, Some(key), EnvConfig::default(), "").unwrap();
        env.step(Action::Toggle).unwrap();
        assert!(env.grid.obj(door).is_locked);
        env.grid.obj_mut(key).color = Color::Red;
        env.step(Action::Toggle).unwrap();
        assert!(env.grid.obj(door).is_open && !env.grid.obj(door).is_locked);
        assert_eq!(env.carrying(), Some(key));
        env.step(Action::Toggle).unwrap();
        assert!(!env.grid.obj(door).is_open && !env.grid.obj(door).is_locked);
    }

    #[test]
    fn box_toggle_reveals_contents_and_cannot_drop_on_open_door() {
        let mut g = room(6, 5);
        let ball = g.add_object(WorldObj::new(ObjectType::Ball, Color::Purple));
        let mut b = WorldObj::new(ObjectType::Box, Color::Yellow);
        b.contains = Some(ball);
        g.place(2, 1, b);
        let mut env = GridEnv::new(g, (1, 1), 0, None, EnvConfig::default(), "").unwrap();
        env.step(Action::Toggle).unwrap();
        assert_eq!(env.grid.get(2, 1), Some(ball));
        assert_eq!(env.grid.obj(ball).cur_pos, None);
        env.step(Action::Pickup).unwrap();
        assert_eq!(env.carrying(), Some(ball));
        env.grid.put(2, 1, WorldObj::door(Color::Red, DoorState::Open));
        env.step(Action::Drop).unwrap();
        assert_eq!(env.carrying(), Some(ball), "cannot drop onto a door");
    }

    /// The closed-form view equals Minigrid's slice + rotate_left (dir + 1 times) construction.
    #[test]
    fn closed_form_view_equals_slice_and_rotate() {
        let mut g = room(9, 7);
        g.place(3, 2, WorldObj::new(ObjectType::Key, Color::Red));
        g.place(6, 4, WorldObj::new(ObjectType::Ball, Color::Green));
        g.place(2, 5, WorldObj::new(ObjectType::Box, Color::Blue));
        for v in [3usize, 5, 7, 9] {
            for dir in 0..4u8 {
                let cfg = EnvConfig { agent_view_size: v, see_through_walls: true, ..Default::default() };
                let mut env = GridEnv::new(g.clone(), (4, 3), dir, None, cfg, "").unwrap();
                let mut obs = vec![0u8; v * v * 3];
                env.observe_into(&mut obs);
                let (ax, ay) = (4i64, 3i64);
                let (vi, hs) = (v as i64, v as i64 / 2);
                let top = match dir {
                    0 => (ax, ay - hs),
                    1 => (ax - hs, ay),
                    2 => (ax - vi + 1, ay - hs),
                    _ => (ax - hs, ay - vi + 1),
                };
                let mut s = g.slice(top.0, top.1, v, v).unwrap();
                for _ in 0..dir + 1 {
                    s = s.rotate_left();
                }
                s.set(v / 2, v - 1, None);
                assert_eq!(obs, s.encode(), "view {v} dir {dir}");
            }
        }
    }

    #[test]
    fn bad_arguments_are_named() {
        let g = room(5, 5);
        let bad_view = EnvConfig { agent_view_size: 4, ..Default::default() };
        let e = GridEnv::new(g.clone(), (1, 1), 0, None, bad_view, "").unwrap_err();
        assert!(e.to_string().contains("agent_view_size"));
        let e = GridEnv::new(g.clone(), (0, 0), 0, None, EnvConfig::default(), "").unwrap_err();
        assert!(e.to_string().contains("agent_pos"), "{e}");
        let e = GridEnv::new(g, (9, 1), 0, None, EnvConfig::default(), "").unwrap_err();
        assert!(e.to_string().contains("agent_pos"), "{e}");
        assert_eq!(Action::from_index(7), None);
        assert_eq!(Action::from_index(-1), None);
    }

    #[test]
    fn unwalled_edge_is_an_error_not_a_panic() {
        let g = Grid::new(4, 4).unwrap();
        let mut env = GridEnv::new(g, (3, 1), 0, None, EnvConfig::default(), "").unwrap();
        assert_eq!(env.step(Action::Forward), Err(EnvError::FrontOutOfBounds((4, 1))));
        assert_eq!(env.step_count, 0);
    }
}
