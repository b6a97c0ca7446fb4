//! The Baby Language: object descriptions, instructions, their surface strings and the verifier,
//! with Minigrid's semantics (including its stale-position and re-verification quirks).

use crate::babyai::region::Region;
use crate::env::{Action, DIR_TO_VEC};
use crate::grid::Grid;
use crate::object::{Color, ObjId, ObjectType, EMPTY_CODE};

/// A location relative to the agent's pose when the instruction was resolved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Loc {
    /// "on your left"
    Left,
    /// "on your right"
    Right,
    /// "in front of you"
    Front,
    /// "behind you"
    Behind,
}

impl Loc {
    /// Minigrid's `LOC_NAMES` order, which random draws index.
    pub const ALL: [Loc; 4] = [Loc::Left, Loc::Right, Loc::Front, Loc::Behind];

    /// The name used in Minigrid (`"left"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Loc::Left => "left",
            Loc::Right => "right",
            Loc::Front => "front",
            Loc::Behind => "behind",
        }
    }
}

/// What description matching needs to know about the world.
#[derive(Clone, Copy, Debug)]
pub struct Scene<'a> {
    /// The grid.
    pub grid: &'a Grid,
    /// Agent position.
    pub agent_pos: (i64, i64),
    /// Agent direction.
    pub agent_dir: u8,
    /// The agent's room rectangle `(top, size)` (walls included).
    pub agent_room: ((i64, i64), i64),
}

/// A description of a set of objects: optional type, colour and location.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ObjDesc {
    /// Object type, or any type (walls included, as in Minigrid).
    pub kind: Option<ObjectType>,
    /// Colour, or any colour.
    pub color: Option<Color>,
    /// Location relative to the agent's start pose, within its start room.
    pub loc: Option<Loc>,
    /// A region of the agent's start room the object lies in (not Baby Language: the thesis'
    /// position goals, "the object in the bottom right").
    pub region: Option<Region>,
    /// Matched objects, in scan order at resolution time.
    pub obj_set: Vec<ObjId>,
    /// Positions of matched objects, rebuilt in scan order (not aligned with `obj_set` after moves).
    pub obj_poss: Vec<(i64, i64)>,
}

impl ObjDesc {
    /// A description with no matches resolved yet.
    pub fn new(kind: Option<ObjectType>, color: Option<Color>, loc: Option<Loc>) -> Self {
        Self { kind, color, loc, region: None, obj_set: Vec::new(), obj_poss: Vec::new() }
    }

    /// The same description, restricted to objects in `region` of the agent's start room.
    pub fn in_region(mut self, region: Region) -> Self {
        self.region = Some(region);
        self
    }

    /// Minigrid's `find_matching_objs`: scan columns then rows. With `use_location` the set is
    /// rebuilt (locations applied); without, only already matched objects are re-located.
    pub fn find_matching_objs(&mut self, scene: &Scene<'_>, use_location: bool) {
        if use_location {
            self.obj_set.clear();
        }
        self.obj_poss.clear();
        let g = scene.grid;
        let (ax, ay) = scene.agent_pos;
        let d1 = DIR_TO_VEC[scene.agent_dir as usize];
        let d2 = (-d1.1, d1.0);
        let ((rx, ry), rs) = scene.agent_room;
        let region = self.region.map(|r| r.cells((rx, ry), rs));
        // Candidates are filtered on the packed cell code (type byte, colour byte) before
        // anything else: this scan runs up to 100 times per description in LevelGen levels.
        let (mask, want) = match (self.kind, self.color) {
            (Some(k), Some(c)) => (0xFFFF, k as u32 | (c as u32) << 8),
            (Some(k), None) => (0xFF, k as u32),
            (None, Some(c)) => (0xFF00, (c as u32) << 8),
            (None, None) => (0, 0),
        };
        let (w, h) = (g.width(), g.height());
        let cells = g.cells();
        let fresh = g.fresh_codes();
        for x in 0..w {
            // Walk the column in the padded code map when it is current.
            let (data, pitch, mut k) = match fresh {
                Some(m) => (m.data(), m.pitch(), m.index(x as i64, 0)),
                None => (&[][..], 0, 0),
            };
            for y in 0..h {
                let code = if fresh.is_some() { data[k] } else { g.code(x, y) };
                k += pitch;
                if code & mask != want || code == EMPTY_CODE {
                    continue;
                }
                let Some(id) = cells[y * w + x] else { continue };
                if !use_location && !self.obj_set.contains(&id) {
                    continue;
                }
                let (x, y) = (x as i64, y as i64);
                if use_location {
                    if region.as_ref().is_some_and(|cells| !cells.contains((x, y))) {
                        continue;
                    }
                    if let Some(loc) = self.loc {
                        if !(x >= rx && y >= ry && x < rx + rs && y < ry + rs) {
                            continue;
                        }
                        let v = (x - ax, y - ay);
                        let (side, ahead) = (v.0 * d2.0 + v.1 * d2.1, v.0 * d1.0 + v.1 * d1.1);
                        let ok = match loc {
                            Loc::Left => side < 0,
                            Loc::Right => side > 0,
                            Loc::Front => ahead > 0,
                            Loc::Behind => ahead < 0,
                        };
                        if !ok {
                            continue;
                        }
                    }
                    self.obj_set.push(id);
                }
                self.obj_poss.push((x, y));
            }
        }
    }

    /// Minigrid's `surface`: resolves (with locations) and names the description. Errors if nothing
    /// matches (Minigrid asserts).
    pub fn surface(&mut self, scene: &Scene<'_>) -> Result<String, String> {
        self.find_matching_objs(scene, true);
        if self.obj_set.is_empty() {
            return Err(format!("no object matching description {self:?}"));
        }
        let mut s = self.kind.map_or("object".to_string(), |k| k.name().to_string());
        if let Some(c) = self.color {
            s = format!("{} {s}", c.name());
        }
        match self.loc {
            Some(Loc::Front) => s.push_str(" in front of you"),
            Some(Loc::Behind) => s.push_str(" behind you"),
            Some(l) => s = format!("{s} on your {}", l.name()),
            None => {}
        }
        if let Some(r) = self.region {
            s = format!("{s} {}", r.phrase());
        }
        Ok(if self.obj_set.len() > 1 { format!("a {s}") } else { format!("the {s}") })
    }
}

/// The verifier's verdict for one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// The instruction is complete.
    Success,
    /// The instruction can no longer be completed.
    Failure,
    /// Neither yet.
    Continue,
}

/// What the verifier sees after an action.
#[derive(Clone, Copy, Debug)]
pub struct VerifyCtx<'a> {
    /// The grid after the action.
    pub grid: &'a Grid,
    /// The cell in front of the agent after the action.
    pub front: (i64, i64),
    /// The carried object after the action.
    pub carrying: Option<ObjId>,
    /// Minigrid's `BABYAI_DONE_ACTIONS` mode, as an explicit option.
    pub done_actions: bool,
}

/// An instruction tree.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Instr {
    /// "go to D": the agent faces an object of D.
    GoTo {
        /// Target description.
        desc: ObjDesc,
        /// Done-action mode: whether the last non-done verification succeeded.
        last_match: bool,
    },
    /// "open D": toggle a door of D open.
    Open {
        /// Door description.
        desc: ObjDesc,
        /// Fail on toggling any other door.
        strict: bool,
        /// Done-action mode memory.
        last_match: bool,
    },
    /// "pick up D".
    Pickup {
        /// Target description.
        desc: ObjDesc,
        /// Fail on picking up anything else.
        strict: bool,
        /// What was carried before the last verified step.
        pre_carrying: Option<ObjId>,
        /// Done-action mode memory.
        last_match: bool,
    },
    /// "put M next to F".
    PutNext {
        /// The object to move.
        mov: ObjDesc,
        /// The object to put it next to.
        fixed: ObjDesc,
        /// Fail on any pickup while carrying (never succeeds; unused by registered levels).
        strict: bool,
        /// What was carried before the last verified step.
        pre_carrying: Option<ObjId>,
        /// Done-action mode memory.
        last_match: bool,
    },
    /// "A and B", in either order.
    And(Box<Instr>, Box<Instr>, Option<Status>, Option<Status>),
    /// "A, then B".
    Before(Box<Instr>, Box<Instr>, bool, Option<Status>, Option<Status>),
    /// "A after you B" (B first).
    After(Box<Instr>, Box<Instr>, bool, Option<Status>, Option<Status>),
}

impl Instr {
    /// `GoTo(desc)`.
    pub fn goto(desc: ObjDesc) -> Self {
        Self::GoTo { desc, last_match: false }
    }

    /// `Open(desc, strict)`.
    pub fn open(desc: ObjDesc, strict: bool) -> Self {
        Self::Open { desc, strict, last_match: false }
    }

    /// `Pickup(desc, strict)`.
    pub fn pickup(desc: ObjDesc, strict: bool) -> Self {
        Self::Pickup { desc, strict, pre_carrying: None, last_match: false }
    }

    /// `PutNext(mov, fixed, strict)`.
    pub fn put_next(mov: ObjDesc, fixed: ObjDesc, strict: bool) -> Self {
        Self::PutNext { mov, fixed, strict, pre_carrying: None, last_match: false }
    }

    /// `And(a, b)`.
    pub fn and(a: Instr, b: Instr) -> Self {
        Self::And(Box::new(a), Box::new(b), None, None)
    }

    /// `Before(a, b, strict)`.
    pub fn before(a: Instr, b: Instr, strict: bool) -> Self {
        Self::Before(Box::new(a), Box::new(b), strict, None, None)
    }

    /// `After(a, b, strict)`.
    pub fn after(a: Instr, b: Instr, strict: bool) -> Self {
        Self::After(Box::new(a), Box::new(b), strict, None, None)
    }

    /// Whether this is a single action (not And/Before/After).
    pub fn is_action(&self) -> bool {
        !matches!(self, Self::And(..) | Self::Before(..) | Self::After(..))
    }

    /// Navigations needed, for the automatic `max_steps`: PutNext 2, other actions 1, sequences add.
    pub fn num_navs(&self) -> u32 {
        match self {
            Self::PutNext { .. } => 2,
            Self::And(a, b, ..) | Self::Before(a, b, ..) | Self::After(a, b, ..) => {
                a.num_navs() + b.num_navs()
            }
            _ => 1,
        }
    }

    /// Apply `f` to every description, depth first, in Minigrid's order.
    pub fn for_each_desc(&mut self, f: &mut impl FnMut(&mut ObjDesc)) {
        match self {
            Self::GoTo { desc, .. } | Self::Open { desc, .. } | Self::Pickup { desc, .. } => f(desc),
            Self::PutNext { mov, fixed, .. } => {
                f(mov);
                f(fixed);
            }
            Self::And(a, b, ..) | Self::Before(a, b, ..) | Self::After(a, b, ..) => {
                a.for_each_desc(f);
                b.for_each_desc(f);
            }
        }
    }

    /// Number of descriptions, in [`Instr::for_each_desc`] order.
    pub fn num_descs(&self) -> usize {
        match self {
            Self::GoTo { .. } | Self::Open { .. } | Self::Pickup { .. } => 1,
            Self::PutNext { .. } => 2,
            Self::And(a, b, ..) | Self::Before(a, b, ..) | Self::After(a, b, ..) => {
                a.num_descs() + b.num_descs()
            }
        }
    }

    /// The `k`-th description in [`Instr::for_each_desc`] order.
    pub fn desc(&self, k: usize) -> Option<&ObjDesc> {
        match self {
            Self::GoTo { desc, .. } | Self::Open { desc, .. } | Self::Pickup { desc, .. } => {
                (k == 0).then_some(desc)
            }
            Self::PutNext { mov, fixed, .. } => [mov, fixed].get(k).copied(),
            Self::And(a, b, ..) | Self::Before(a, b, ..) | Self::After(a, b, ..) => {
                let n = a.num_descs();
                if k < n {
                    a.desc(k)
                } else {
                    b.desc(k - n)
                }
            }
        }
    }

    /// Minigrid's `surface`.
    pub fn surface(&mut self, scene: &Scene<'_>) -> Result<String, String> {
        Ok(match self {
            Self::GoTo { desc, .. } => format!("go to {}", desc.surface(scene)?),
            Self::Open { desc, .. } => format!("open {}", desc.surface(scene)?),
            Self::Pickup { desc, .. } => format!("pick up {}", desc.surface(scene)?),
            Self::PutNext { mov, fixed, .. } => {
                let m = mov.surface(scene)?;
                format!("put {m} next to {}", fixed.surface(scene)?)
            }
            Self::And(a, b, ..) => {
                let a = a.surface(scene)?;
                format!("{a} and {}", b.surface(scene)?)
            }
            Self::Before(a, b, ..) => {
                let a = a.surface(scene)?;
                format!("{a}, then {}", b.surface(scene)?)
            }
            Self::After(a, b, ..) => {
                let a = a.surface(scene)?;
                format!("{a} after you {}", b.surface(scene)?)
            }
        })
    }

    /// Minigrid's `reset_verifier`: resolve descriptions with locations, clear progress.
    pub fn reset_verifier(&mut self, scene: &Scene<'_>) {
        match self {
            Self::GoTo { desc, last_match } | Self::Open { desc, last_match, .. } => {
                *last_match = false;
                desc.find_matching_objs(scene, true);
            }
            Self::Pickup { desc, pre_carrying, last_match, .. } => {
                *pre_carrying = None;
                *last_match = false;
                desc.find_matching_objs(scene, true);
            }
            Self::PutNext { mov, fixed, pre_carrying, last_match, .. } => {
                *pre_carrying = None;
                *last_match = false;
                mov.find_matching_objs(scene, true);
                fixed.find_matching_objs(scene, true);
            }
            Self::And(a, b, ad, bd) | Self::Before(a, b, _, ad, bd) | Self::After(a, b, _, ad, bd) => {
                a.reset_verifier(scene);
                b.reset_verifier(scene);
                *ad = None;
                *bd = None;
            }
        }
    }

    /// Minigrid's `update_objs_poss` (after every drop): re-locate matched objects.
    pub fn update_objs_poss(&mut self, scene: &Scene<'_>) {
        self.for_each_desc(&mut |d| d.find_matching_objs(scene, false));
    }

    /// PutNext's `objs_next`: whether a move object already stands next to a fixed position.
    pub fn objs_next(grid: &Grid, mov: &ObjDesc, fixed: &ObjDesc) -> bool {
        mov.obj_set.iter().any(|&a| {
            grid.obj(a).cur_pos.is_some_and(|(ax, ay)| {
                fixed.obj_poss.iter().any(|&(bx, by)| (ax as i64 - bx).abs() + (ay as i64 - by).abs() == 1)
            })
        })
    }

    /// One verification after `action` (Minigrid's `verify`). `None` stands for Minigrid returning
    /// nothing (done-action mode, non-done step), which callers treat as "continue".
    pub fn verify(&mut self, action: Action, ctx: &VerifyCtx<'_>) -> Option<Status> {
        if self.is_action() && ctx.done_actions {
            let last = self.last_match_mut().expect("action instruction");
            if action == Action::Done {
                return Some(if *last { Status::Success } else { Status::Failure });
            }
            let res = self.verify_action(action, ctx);
            *self.last_match_mut().expect("action instruction") = res == Status::Success;
            return None;
        }
        match self {
            Self::And(a, b, ad, bd) => {
                if *ad != Some(Status::Success) {
                    *ad = a.verify(action, ctx);
                }
                if *bd != Some(Status::Success) {
                    *bd = b.verify(action, ctx);
                }
                if ctx.done_actions
                    && action == Action::Done
                    && *ad == Some(Status::Failure)
                    && *bd == Some(Status::Failure)
                {
                    return Some(Status::Failure);
                }
                Some(if *ad == Some(Status::Success) && *bd == Some(Status::Success) {
                    Status::Success
                } else {
                    Status::Continue
                })
            }
            Self::Before(a, b, strict, ad, bd) => {
                if *ad == Some(Status::Success) {
                    *bd = b.verify(action, ctx);
                    match *bd {
                        Some(Status::Failure) => return Some(Status::Failure),
                        Some(Status::Success) => return Some(Status::Success),
                        _ => {}
                    }
                } else {
                    *ad = a.verify(action, ctx);
                    match *ad {
                        Some(Status::Failure) => return Some(Status::Failure),
                        // Minigrid re-verifies at once: B sees the same action on the same step.
                        Some(Status::Success) => return self.verify(action, ctx),
                        _ => {}
                    }
                    if *strict && b.verify(action, ctx) == Some(Status::Success) {
                        return Some(Status::Failure);
                    }
                }
                Some(Status::Continue)
            }
            Self::After(a, b, strict, ad, bd) => {
                if *bd == Some(Status::Success) {
                    *ad = a.verify(action, ctx);
                    match *ad {
                        Some(Status::Success) => return Some(Status::Success),
                        Some(Status::Failure) => return Some(Status::Failure),
                        _ => {}
                    }
                } else {
                    *bd = b.verify(action, ctx);
                    match *bd {
                        Some(Status::Failure) => return Some(Status::Failure),
                        Some(Status::Success) => return self.verify(action, ctx),
                        _ => {}
                    }
                    if *strict && a.verify(action, ctx) == Some(Status::Success) {
                        return Some(Status::Failure);
                    }
                }
                Some(Status::Continue)
            }
            _ => Some(self.verify_action(action, ctx)),
        }
    }

    fn last_match_mut(&mut self) -> Option<&mut bool> {
        match self {
            Self::GoTo { last_match, .. }
            | Self::Open { last_match, .. }
            | Self::Pickup { last_match, .. }
            | Self::PutNext { last_match, .. } => Some(last_match),
            _ => None,
        }
    }

    /// The per-action check of a single action instruction.
    fn verify_action(&mut self, action: Action, ctx: &VerifyCtx<'_>) -> Status {
        let g = ctx.grid;
        let front_cell = if g.in_bounds(ctx.front.0, ctx.front.1) {
            g.get(ctx.front.0 as usize, ctx.front.1 as usize)
        } else {
            None
        };
        match self {
            Self::GoTo { desc, .. } => {
                // Any action counts, and positions may be stale between drops (Minigrid).
                if desc.obj_poss.contains(&ctx.front) {
                    Status::Success
                } else {
                    Status::Continue
                }
            }
            Self::Open { desc, strict, .. } => {
                if action != Action::Toggle {
                    return Status::Continue;
                }
                if let Some(f) = front_cell {
                    if desc.obj_set.contains(&f) && g.obj(f).is_open {
                        return Status::Success;
                    }
                    if *strict && g.obj(f).kind == ObjectType::Door {
                        return Status::Failure;
                    }
                }
                Status::Continue
            }
            Self::Pickup { desc, strict, pre_carrying, .. } => {
                let prev = *pre_carrying;
                *pre_carrying = ctx.carrying;
                if action != Action::Pickup {
                    return Status::Continue;
                }
                if prev.is_none() && ctx.carrying.is_some_and(|c| desc.obj_set.contains(&c)) {
                    return Status::Success;
                }
                if *strict && ctx.carrying.is_some() {
                    return Status::Failure;
                }
                Status::Continue
            }
            Self::PutNext { mov, fixed, strict, pre_carrying, .. } => {
                let prev = *pre_carrying;
                *pre_carrying = ctx.carrying;
                if *strict && action == Action::Pickup && ctx.carrying.is_some() {
                    return Status::Failure;
                }
                if action != Action::Drop {
                    return Status::Continue;
                }
                for &a in &mov.obj_set {
                    if prev != Some(a) {
                        continue;
                    }
                    if let Some((ax, ay)) = g.obj(a).cur_pos {
                        if fixed
                            .obj_poss
                            .iter()
                            .any(|&(bx, by)| (ax as i64 - bx).abs() + (ay as i64 - by).abs() == 1)
                        {
                            return Status::Success;
                        }
                    }
                }
                Status::Continue
            }
            _ => unreachable!("verify_action on a sequence"),
        }
    }
}

#[cfg(test)]
mod tests {
    //! Verifier scenarios of the spec (§8 item 5). The lock-step tests in `tests/` compare the
    //! same semantics against Minigrid; these pin the individual rules down.
    use super::*;
    use crate::object::{DoorState, WorldObj};

    struct World {
        grid: Grid,
        agent: (i64, i64),
        dir: u8,
        carrying: Option<ObjId>,
    }

    impl World {
        fn new() -> Self {
            let mut grid = Grid::new(7, 7).unwrap();
            grid.wall_rect(0, 0, 7, 7);
            Self { grid, agent: (1, 3), dir: 0, carrying: None }
        }
        fn scene(&self) -> Scene<'_> {
            Scene { grid: &self.grid, agent_pos: self.agent, agent_dir: self.dir, agent_room: ((0, 0), 7) }
        }
        fn ctx(&self) -> VerifyCtx<'_> {
            let d = DIR_TO_VEC[self.dir as usize];
            VerifyCtx {
                grid: &self.grid,
                front: (self.agent.0 + d.0, self.agent.1 + d.1),
                carrying: self.carrying,
                done_actions: false,
            }
        }
    }

    fn desc(kind: ObjectType, color: Color) -> ObjDesc {
        ObjDesc::new(Some(kind), Some(color), None)
    }

    #[test]
    fn goto_succeeds_on_any_action_while_facing() {
        let mut w = World::new();
        w.grid.place(2, 3, WorldObj::new(ObjectType::Ball, Color::Red));
        let mut i = Instr::goto(desc(ObjectType::Ball, Color::Red));
        i.reset_verifier(&w.scene());
        assert_eq!(i.verify(Action::Done, &w.ctx()), Some(Status::Success));
        w.dir = 1;
        assert_eq!(i.verify(Action::Forward, &w.ctx()), Some(Status::Continue));
    }

    #[test]
    fn open_needs_toggle_and_strict_fails_on_another_door() {
        let mut w = World::new();
        let target = w.grid.place(2, 3, WorldObj::door(Color::Red, DoorState::Closed));
        w.grid.place(1, 4, WorldObj::door(Color::Blue, DoorState::Closed));
        let mut i = Instr::open(desc(ObjectType::Door, Color::Red), true);
        i.reset_verifier(&w.scene());
        // Strict mode fails on toggling *any* door that does not end up open, the target included.
        assert_eq!(i.verify(Action::Toggle, &w.ctx()), Some(Status::Failure), "still closed");
        let mut lax = Instr::open(desc(ObjectType::Door, Color::Red), false);
        lax.reset_verifier(&w.scene());
        assert_eq!(lax.verify(Action::Toggle, &w.ctx()), Some(Status::Continue));
        w.grid.obj_mut(target).is_open = true;
        assert_eq!(i.verify(Action::Forward, &w.ctx()), Some(Status::Continue), "only toggles count");
        assert_eq!(i.verify(Action::Toggle, &w.ctx()), Some(Status::Success));
        w.dir = 1; // facing the blue door
        assert_eq!(i.verify(Action::Toggle, &w.ctx()), Some(Status::Failure));
    }

    #[test]
    fn pickup_strict_fails_when_carrying_something_else() {
        let mut w = World::new();
        let ball = w.grid.place(2, 3, WorldObj::new(ObjectType::Ball, Color::Red));
        let key = w.grid.add_object(WorldObj::new(ObjectType::Key, Color::Blue));
        let mut i = Instr::pickup(desc(ObjectType::Ball, Color::Red), true);
        i.reset_verifier(&w.scene());
        w.carrying = Some(key);
        assert_eq!(i.verify(Action::Pickup, &w.ctx()), Some(Status::Failure));
        let mut i = Instr::pickup(desc(ObjectType::Ball, Color::Red), false);
        i.reset_verifier(&w.scene());
        w.carrying = Some(ball);
        assert_eq!(i.verify(Action::Pickup, &w.ctx()), Some(Status::Success));
    }

    #[test]
    fn putnext_needs_the_carried_object_dropped_next_to_the_fixed_one() {
        let mut w = World::new();
        let ball = w.grid.place(4, 4, WorldObj::new(ObjectType::Ball, Color::Red));
        w.grid.place(3, 1, WorldObj::new(ObjectType::Box, Color::Green));
        let mut i =
            Instr::put_next(desc(ObjectType::Ball, Color::Red), desc(ObjectType::Box, Color::Green), false);
        i.reset_verifier(&w.scene());
        // Picked up (the verifier records it), then dropped at (2, 3): not next to (3, 1).
        w.grid.set(4, 4, None);
        w.grid.set_cur_pos(ball, Some((-1, -1)));
        w.carrying = Some(ball);
        assert_eq!(i.verify(Action::Pickup, &w.ctx()), Some(Status::Continue));
        w.grid.set(2, 3, Some(ball));
        w.grid.set_cur_pos(ball, Some((2, 3)));
        w.carrying = None;
        assert_eq!(i.verify(Action::Drop, &w.ctx()), Some(Status::Continue));
        // Dropped at (3, 2), right below the box.
        w.carrying = Some(ball);
        i.verify(Action::Pickup, &w.ctx());
        w.grid.set(2, 3, None);
        w.grid.set(3, 2, Some(ball));
        w.grid.set_cur_pos(ball, Some((3, 2)));
        w.carrying = None;
        assert_eq!(i.verify(Action::Drop, &w.ctx()), Some(Status::Success));
    }

    #[test]
    fn before_verifies_the_second_instruction_on_the_same_step() {
        let mut w = World::new();
        w.grid.place(2, 3, WorldObj::new(ObjectType::Ball, Color::Red));
        // Both targets are in front: the sequence completes in one step.
        let a = Instr::goto(desc(ObjectType::Ball, Color::Red));
        let b = Instr::goto(ObjDesc::new(Some(ObjectType::Ball), None, None));
        let mut i = Instr::before(a, b, false);
        i.reset_verifier(&w.scene());
        assert_eq!(i.verify(Action::Left, &w.ctx()), Some(Status::Success));
    }

    #[test]
    fn and_latches_successes_and_swallows_child_failures() {
        let mut w = World::new();
        w.grid.place(2, 3, WorldObj::new(ObjectType::Ball, Color::Red));
        w.grid.place(1, 4, WorldObj::door(Color::Blue, DoorState::Closed));
        let a = Instr::goto(desc(ObjectType::Ball, Color::Red));
        let b = Instr::open(desc(ObjectType::Door, Color::Red), true);
        let mut i = Instr::and(a, b);
        i.reset_verifier(&w.scene());
        assert_eq!(i.verify(Action::Done, &w.ctx()), Some(Status::Continue), "A done, B pending");
        w.dir = 1; // facing the blue door: strict Open fails, And does not
        assert_eq!(i.verify(Action::Toggle, &w.ctx()), Some(Status::Continue));
        assert_eq!(i.num_navs(), 2);
    }

    #[test]
    fn surface_strings_match_minigrids_phrasing() {
        let mut w = World::new();
        w.grid.place(2, 3, WorldObj::new(ObjectType::Ball, Color::Red));
        w.grid.place(4, 4, WorldObj::new(ObjectType::Ball, Color::Red));
        w.grid.place(1, 1, WorldObj::new(ObjectType::Key, Color::Blue));
        let mut i = Instr::after(
            Instr::goto(desc(ObjectType::Ball, Color::Red)),
            Instr::pickup(ObjDesc::new(Some(ObjectType::Key), None, Some(Loc::Left)), false),
            false,
        );
        assert_eq!(i.surface(&w.scene()).unwrap(), "go to a red ball after you pick up the key on your left");
        let mut none = Instr::goto(desc(ObjectType::Box, Color::Red));
        assert!(none.surface(&w.scene()).is_err());
    }
}
