//! The bot's subgoals and how each one plans, before an action (choose it, or rearrange the
//! stack) and after one (retire itself, or plan to undo an action someone else chose).

use super::search::{Search, World, CLOSED, STATE_MASK, TYPE_MASK};
use super::{BotError, BotMode};
use crate::babyai::instr::ObjDesc;
use crate::babyai::{scene_of, BabyAiEnv};
use crate::env::Action;
use crate::object::{Color, ObjId, ObjectType, WorldObj};
use std::fmt;

/// Which description a subgoal refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DescRef {
    /// The `k`-th description of the instruction (shared with the verifier, so drops re-locate it).
    Instr(usize),
    /// A key description the bot made while planning, resolved once when made.
    Key(usize),
}

/// Where a `GoNextTo` subgoal leads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// The nearest visible object matching a description.
    Desc(DescRef),
    /// One object (a door the bot committed to).
    Object(ObjId),
    /// A cell.
    Pos((i64, i64)),
    /// A drop position that could not be found (Minigrid fails when it gets to this subgoal).
    Nowhere,
}

impl From<Option<(i64, i64)>> for Target {
    fn from(p: Option<(i64, i64)>) -> Self {
        p.map_or(Target::Nowhere, Target::Pos)
    }
}

/// Why a door is being opened.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OpenReason {
    /// The instruction or exploration asks for it.
    Plain,
    /// The door is locked: drop the key somewhere after opening it.
    Unlock,
    /// The door is locked and the bot already carries its key: keep it.
    KeepKey,
}

/// Why the bot goes next to something.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GoReason {
    /// Face the target.
    Plain,
    /// Face an empty cell next to the target.
    PutNext,
    /// Face a door to open it.
    Open,
    /// Reach an unseen cell (re-decided every step).
    Explore,
}

/// One entry of the bot's plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Subgoal {
    /// Close the open door in front.
    Close,
    /// Open the door in front.
    Open(OpenReason),
    /// Drop the carried object in front.
    Drop,
    /// Pick up the object in front.
    Pickup,
    /// Go to face a target.
    GoNextTo(Target, GoReason),
    /// Look for something: the nearest unseen cell, else the nearest closed door.
    Explore,
    /// Open the box in front to get at what it holds (fixed mode only).
    OpenBox,
}

impl Subgoal {
    /// Exploratory subgoals are dropped at the start of every `replan`.
    pub fn is_exploratory(&self) -> bool {
        matches!(self, Subgoal::Explore | Subgoal::GoNextTo(_, GoReason::Explore))
    }
}

impl fmt::Display for Subgoal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Subgoal::Close => write!(f, "Close"),
            Subgoal::Open(OpenReason::Plain) => write!(f, "Open"),
            Subgoal::Open(r) => write!(f, "Open({r:?})"),
            Subgoal::Drop => write!(f, "Drop"),
            Subgoal::Pickup => write!(f, "Pickup"),
            Subgoal::Explore => write!(f, "Explore"),
            Subgoal::OpenBox => write!(f, "OpenBox"),
            Subgoal::GoNextTo(t, r) => {
                let t = match t {
                    Target::Desc(DescRef::Instr(k)) => format!("instruction object {k}"),
                    Target::Desc(DescRef::Key(_)) => "a key".to_string(),
                    Target::Object(id) => format!("object #{id}"),
                    Target::Pos(p) => format!("{p:?}"),
                    Target::Nowhere => "no position".to_string(),
                };
                match r {
                    GoReason::Plain => write!(f, "GoNextTo({t})"),
                    r => write!(f, "GoNextTo({t}, {r:?})"),
                }
            }
        }
    }
}

/// The agent as the bot sees it this step.
#[derive(Clone, Copy, Debug)]
pub(super) struct Agent {
    pub pos: (i64, i64),
    pub dir: (i64, i64),
    pub right: (i64, i64),
    pub fwd: (i64, i64),
    pub carrying: Option<ObjId>,
}

/// What the bot remembers from the previous `replan`.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Memory {
    pub agent_pos: (i64, i64),
    pub carrying: Option<ObjId>,
    /// Whether the door in front was open (kept from the last time a door was in front).
    pub fwd_door_was_open: Option<bool>,
    pub fwd_kind: Option<ObjectType>,
    /// The action suggested last.
    pub suggested: Option<Action>,
}

/// Everything one `replan` works with.
pub(super) struct Planner<'a> {
    pub world: World<'a>,
    pub agent: Agent,
    pub level: &'a BabyAiEnv,
    pub memory: &'a Memory,
    pub mode: BotMode,
    pub stack: &'a mut Vec<Subgoal>,
    pub keys: &'a mut Vec<ObjDesc>,
    pub search: &'a mut Search,
}

/// An object and where the bot believes it is.
type Located = (ObjId, (i64, i64));

fn add(a: (i64, i64), b: (i64, i64)) -> (i64, i64) {
    (a.0 + b.0, a.1 + b.1)
}

fn sub(a: (i64, i64), b: (i64, i64)) -> (i64, i64) {
    (a.0 - b.0, a.1 - b.1)
}

fn manhattan(a: (i64, i64), b: (i64, i64)) -> i64 {
    (a.0 - b.0).abs() + (a.1 - b.1).abs()
}

fn is_door(o: Option<&WorldObj>) -> bool {
    o.is_some_and(|o| o.kind == ObjectType::Door)
}

impl Planner<'_> {
    fn fwd_cell(&self) -> Option<&WorldObj> {
        self.world.cell(self.agent.fwd)
    }

    fn carried(&self) -> Option<&WorldObj> {
        self.agent.carrying.map(|id| self.world.grid.obj(id))
    }

    fn carries_key_of(&self, color: Color) -> bool {
        self.carried().is_some_and(|c| c.kind == ObjectType::Key && c.color == color)
    }

    fn push(&mut self, s: Subgoal) {
        self.stack.push(s);
    }

    fn pop(&mut self) {
        self.stack.pop();
    }

    fn find_drop_pos(&mut self, except: Option<(i64, i64)>) -> Option<(i64, i64)> {
        self.search.find_drop_pos(&self.world, except)
    }

    /// A new description of the keys of `color`, resolved against the grid now.
    fn key_desc(&mut self, color: Color) -> DescRef {
        let mut d = ObjDesc::new(Some(ObjectType::Key), Some(color), None);
        d.find_matching_objs(&scene_of(&self.level.env, &self.level.config), true);
        self.keys.push(d);
        DescRef::Key(self.keys.len() - 1)
    }

    /// `(object, position)` of description `r`'s `k`-th match, if it has a position.
    fn desc_entry(&self, r: DescRef, k: usize) -> Option<(ObjId, Option<(i64, i64)>)> {
        let d = match r {
            DescRef::Instr(i) => {
                self.level.instrs.desc(i).expect("the bot's descriptions come from the instruction")
            }
            DescRef::Key(i) => &self.keys[i],
        };
        d.obj_set.get(k).map(|&id| (id, d.obj_poss.get(k).copied()))
    }

    /// Minigrid's `_find_obj_pos`: the matching visible object that is cheapest to reach, with
    /// penalties for paths through blockers and for being already on or next to it.
    fn find_obj_pos(&mut self, r: DescRef, adjacent: bool) -> Result<Option<Located>, BotError> {
        if self.desc_entry(r, 0).is_none() {
            return Err(BotError::NoMatchingObject);
        }
        let mut best: Option<(i64, ObjId, (i64, i64))> = None;
        let mut k = 0;
        while let Some((id, pos)) = self.desc_entry(r, k) {
            k += 1;
            if self.world.grid.obj(id).kind == ObjectType::Wall || Some(id) == self.agent.carrying {
                continue;
            }
            // Positions can lag behind or be misaligned with the object set (Minigrid).
            let Some(pos) = pos else { continue };
            if !self.world.seen_at(pos) {
                continue;
            }
            let Some(path) = self.search.path_to(&self.world, true, pos) else {
                return Err(BotError::Assertion("no path to a visible object"));
            };
            let mut dist = path.len as i64;
            if path.used_blockers {
                dist += if self.agent.carrying.is_some() { 7 } else { 4 };
            }
            if dist == 0 {
                dist = if adjacent { 3 } else { 2 };
            }
            if adjacent && dist == 1 {
                dist = 3;
            }
            if best.is_none_or(|(b, ..)| dist < b) {
                best = Some((dist, id, pos));
            }
        }
        Ok(best.map(|(_, id, pos)| (id, pos)))
    }

    /// Closest wall or door along `d` from `p` within the view square (Minigrid's
    /// `_closest_wall_or_door_given_dir`).
    fn closest_wall_or_door(&self, p: (i64, i64), d: (i64, i64)) -> i64 {
        let mut k = 1;
        loop {
            let q = (p.0 + k * d.0, p.1 + k * d.1);
            if !self.level.env.in_view(q.0, q.1) {
                return k - 1;
            }
            if self.world.cell(q).is_some_and(|o| matches!(o.kind, ObjectType::Wall | ObjectType::Door)) {
                return k;
            }
            k += 1;
        }
    }

    /// Plan to undo `action`, taken instead of what the bot suggested.
    fn plan_undo(&mut self, action: Action) -> Result<(), BotError> {
        let a = self.agent;
        let changed_hands = self.memory.carrying != a.carrying;
        match action {
            Action::Forward if self.memory.agent_pos != a.pos => {
                self.push(Subgoal::GoNextTo(Target::Pos(a.pos), GoReason::Plain))
            }
            Action::Left => self.push(Subgoal::GoNextTo(Target::Pos(add(a.pos, a.right)), GoReason::Plain)),
            Action::Right => self.push(Subgoal::GoNextTo(Target::Pos(sub(a.pos, a.right)), GoReason::Plain)),
            Action::Drop if changed_hands => {
                if !self.fwd_cell().is_some_and(|o| o.can_pickup()) {
                    return Err(BotError::Assertion("the dropped object is not in front"));
                }
                self.push(Subgoal::Pickup);
            }
            Action::Pickup if changed_hands => self.push(Subgoal::Drop),
            Action::Toggle => {
                if let Some(door) = self.fwd_cell().filter(|o| o.kind == ObjectType::Door) {
                    let open = door.is_open;
                    let was_open = self
                        .memory
                        .fwd_door_was_open
                        .ok_or(BotError::Assertion("toggled a door the bot never faced"))?;
                    if was_open != open {
                        self.push(if open { Subgoal::Close } else { Subgoal::Open(OpenReason::Plain) });
                    }
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// The top subgoal's reaction to the action taken since the last `replan`.
    pub fn after_action(&mut self, top: Subgoal, action: Option<Action>) -> Result<(), BotError> {
        use Action::{Drop, Forward, Left, Pickup, Right, Toggle};
        match (top, action) {
            (Subgoal::Close, None | Some(Toggle)) => self.pop(),
            (Subgoal::OpenBox, None | Some(Toggle)) => self.pop(),
            (Subgoal::Close | Subgoal::Drop | Subgoal::OpenBox, Some(a @ (Forward | Left | Right))) => {
                self.plan_undo(a)?
            }
            (Subgoal::Open(reason), None | Some(Toggle)) => {
                self.pop();
                if reason == OpenReason::Unlock {
                    // Chosen only now: a position picked in advance might be taken by then.
                    let d = self.find_drop_pos(None);
                    self.push(Subgoal::Drop);
                    self.push(Subgoal::GoNextTo(d.into(), GoReason::Plain));
                }
            }
            (Subgoal::Open(_), Some(a)) => self.plan_undo(a)?,
            (Subgoal::Drop, None | Some(Drop)) => self.pop(),
            (Subgoal::Pickup, None | Some(Pickup)) => self.pop(),
            (Subgoal::Pickup, Some(a @ (Left | Right))) => self.plan_undo(a)?,
            (Subgoal::GoNextTo(..), Some(a @ (Pickup | Drop | Toggle))) => self.plan_undo(a)?,
            _ => {}
        }
        Ok(())
    }

    /// The top subgoal's suggested action, or `None` after it changed the stack.
    pub fn before_action(&mut self, top: Subgoal) -> Result<Option<Action>, BotError> {
        match top {
            Subgoal::Close => {
                let f = self.fwd_cell();
                if !(is_door(f) && f.is_some_and(|d| d.is_open)) {
                    return Err(BotError::Assertion("Close: the cell in front is not an open door"));
                }
                Ok(Some(Action::Toggle))
            }
            Subgoal::Open(reason) => self.open(reason),
            Subgoal::Drop => {
                if self.agent.carrying.is_none() || self.fwd_cell().is_some() {
                    return Err(BotError::Assertion("Drop: nothing carried or the cell in front is taken"));
                }
                Ok(Some(Action::Drop))
            }
            Subgoal::Pickup => {
                if self.agent.carrying.is_some() {
                    return Err(BotError::Assertion("Pickup: already carrying something"));
                }
                Ok(Some(Action::Pickup))
            }
            Subgoal::GoNextTo(target, reason) => self.go_next_to(target, reason),
            Subgoal::Explore => self.explore(),
            Subgoal::OpenBox => {
                if self.fwd_cell().is_none_or(|o| o.kind != ObjectType::Box) {
                    return Err(BotError::Assertion("OpenBox: the cell in front is not a box"));
                }
                Ok(Some(Action::Toggle))
            }
        }
    }

    fn open(&mut self, reason: OpenReason) -> Result<Option<Action>, BotError> {
        let fwd = self.agent.fwd;
        let (locked, open, color) = match self.fwd_cell() {
            None => return Err(BotError::Assertion("Open: the cell in front is empty")),
            Some(d) if d.kind != ObjectType::Door => {
                return Err(BotError::Assertion("Open: the cell in front is not a door"))
            }
            Some(d) => (d.is_locked, d.is_open, d.color),
        };
        if locked && !self.carries_key_of(color) {
            let key = Target::Desc(self.key_desc(color));
            self.pop();
            if self.agent.carrying.is_some() {
                // Put down what we carry, fetch the key, open, and come back for the object.
                let d: Target = self.find_drop_pos(None).into();
                self.push(Subgoal::Pickup);
                self.push(Subgoal::GoNextTo(d, GoReason::Plain));
                self.push(Subgoal::Open(OpenReason::Plain));
                self.push(Subgoal::GoNextTo(Target::Pos(fwd), GoReason::Plain));
                self.push(Subgoal::Pickup);
                self.push(Subgoal::GoNextTo(key, GoReason::Plain));
                self.push(Subgoal::Drop);
                self.push(Subgoal::GoNextTo(d, GoReason::Plain));
            } else {
                self.push(Subgoal::Open(OpenReason::Plain));
                self.push(Subgoal::GoNextTo(Target::Pos(fwd), GoReason::Plain));
                self.push(Subgoal::Pickup);
                self.push(Subgoal::GoNextTo(key, GoReason::Plain));
            }
            return Ok(None);
        }
        if open {
            // Close it first, so that opening it is a real opening toggle.
            self.push(Subgoal::Close);
            return Ok(None);
        }
        if locked && reason == OpenReason::Plain {
            self.pop();
            self.push(Subgoal::Open(OpenReason::Unlock));
            return Ok(None);
        }
        Ok(Some(Action::Toggle))
    }

    fn go_next_to(&mut self, target: Target, reason: GoReason) -> Result<Option<Action>, BotError> {
        let a = self.agent;
        if self.mode == BotMode::Fixed {
            if let Target::Desc(r) = target {
                if self.fixed_skip_or_unbox(r, reason) {
                    return Ok(None);
                }
            }
        }
        let (obj, pos) = match target {
            Target::Desc(r) => match self.find_obj_pos(r, reason == GoReason::PutNext)? {
                Some((id, p)) => (Some(id), p),
                None => {
                    self.push(Subgoal::Explore);
                    return Ok(None);
                }
            },
            Target::Object(id) => {
                let Some((x, y)) = self.world.grid.obj(id).cur_pos else {
                    return Err(BotError::Assertion("GoNextTo: the target object has no position"));
                };
                (Some(id), (x as i64, y as i64))
            }
            Target::Pos(p) => (None, p),
            Target::Nowhere => return Err(BotError::NoDropPosition),
        };

        // Heading for a locked door empty-handed: fetch its key first.
        if reason == GoReason::Open && a.carrying.is_none() {
            if let Some(id) = obj {
                let o = self.world.grid.obj(id);
                if o.kind == ObjectType::Door && o.is_locked {
                    let key = self.key_desc(o.color);
                    self.pop();
                    self.push(Subgoal::GoNextTo(Target::Object(id), GoReason::Open));
                    self.push(Subgoal::Pickup);
                    self.push(Subgoal::GoNextTo(Target::Desc(key), GoReason::Plain));
                    return Ok(None);
                }
            }
        }

        // Standing on (or, for PutNext, next to) the target: step away from it.
        if manhattan(pos, a.pos) == if reason == GoReason::PutNext { 1 } else { 0 } {
            let steppable = |c: Option<&WorldObj>| c.is_none_or(|o| o.kind == ObjectType::Door && o.is_open);
            if steppable(self.fwd_cell()) {
                return Ok(Some(Action::Forward));
            }
            if steppable(self.world.cell(add(a.pos, a.right))) {
                return Ok(Some(Action::Right));
            }
            return Ok(Some(Action::Left));
        }

        if reason == GoReason::PutNext {
            if manhattan(pos, a.fwd) == 1 {
                match self.fwd_cell() {
                    None => {
                        self.pop();
                        return Ok(None);
                    }
                    Some(d) if d.kind == ObjectType::Door && d.is_open => {
                        // No dropping in a doorway: go further so the object lands past it.
                        let beyond = (a.fwd.0 + 2 * a.dir.0, a.fwd.1 + 2 * a.dir.1);
                        self.push(Subgoal::GoNextTo(Target::Pos(beyond), GoReason::Plain));
                        return Ok(None);
                    }
                    Some(_) => {}
                }
            }
        } else if pos == a.fwd {
            self.pop();
            return Ok(None);
        }

        let mut path = self.search.path_to(&self.world, false, pos).filter(|p| p.len > 0);
        if path.is_none() {
            path = self.search.path_to(&self.world, true, pos).filter(|p| p.len > 0);
        }
        let Some(next) = path.and_then(|p| p.first) else {
            self.push(Subgoal::Explore);
            return Ok(None);
        };

        if next == a.fwd {
            let Some(f) = self.fwd_cell() else { return Ok(Some(Action::Forward)) };
            if f.kind == ObjectType::Door {
                if f.is_locked {
                    return Err(BotError::Assertion("GoNextTo: the path leads through a locked door"));
                }
                if !f.is_open {
                    self.push(Subgoal::Open(OpenReason::Plain));
                    return Ok(None);
                }
                return Ok(Some(Action::Forward));
            }
            // A blocking object: move it out of the way.
            if a.carrying.is_some() {
                let d1 = self.find_drop_pos(None);
                let d2: Target = self.find_drop_pos(d1).into();
                let d1: Target = d1.into();
                self.push(Subgoal::Pickup);
                self.push(Subgoal::GoNextTo(d1, GoReason::Plain));
                self.push(Subgoal::Drop);
                self.push(Subgoal::GoNextTo(d2, GoReason::Plain));
                self.push(Subgoal::Pickup);
                self.push(Subgoal::GoNextTo(Target::Pos(a.fwd), GoReason::Plain));
                self.push(Subgoal::Drop);
                self.push(Subgoal::GoNextTo(d1, GoReason::Plain));
            } else {
                let d: Target = self.find_drop_pos(None).into();
                self.push(Subgoal::Drop);
                self.push(Subgoal::GoNextTo(d, GoReason::Plain));
                self.push(Subgoal::Pickup);
            }
            return Ok(None);
        }

        let step = sub(next, a.pos);
        if step == a.right {
            return Ok(Some(Action::Right));
        }
        if step == (-a.right.0, -a.right.1) {
            return Ok(Some(Action::Left));
        }
        // Behind: turn towards the side whose nearest wall or door is farther.
        let right = self.closest_wall_or_door(a.pos, a.right);
        let left = self.closest_wall_or_door(a.pos, (-a.right.0, -a.right.1));
        Ok(Some(if left > right { Action::Left } else { Action::Right }))
    }

    /// Fixed mode, before going to description `r`: if the agent already holds a match and the
    /// plan was to pick one up, both subgoals are done; if a key is wanted but sits in a box, plan
    /// to open the box. Returns whether the stack changed.
    fn fixed_skip_or_unbox(&mut self, r: DescRef, reason: GoReason) -> bool {
        let n = self.stack.len();
        let holds_match = |p: &Self| {
            let mut k = 0;
            while let Some((id, _)) = p.desc_entry(r, k) {
                if Some(id) == p.agent.carrying {
                    return true;
                }
                k += 1;
            }
            false
        };
        if reason == GoReason::Plain && n >= 2 && self.stack[n - 2] == Subgoal::Pickup && holds_match(self) {
            self.stack.truncate(n - 2);
            return true;
        }
        let DescRef::Key(k) = r else { return false };
        if !self.keys[k].obj_set.is_empty() {
            return false;
        }
        // Resolved before a box was opened: look again.
        let color = self.keys[k].color.expect("key descriptions have a colour");
        self.keys[k].find_matching_objs(&scene_of(&self.level.env, &self.level.config), true);
        if !self.keys[k].obj_set.is_empty() {
            return false;
        }
        match self.box_with_key(color) {
            Some(b) => {
                self.push(Subgoal::OpenBox);
                self.push(Subgoal::GoNextTo(Target::Object(b), GoReason::Plain));
                true
            }
            None => false,
        }
    }

    /// A box on the grid holding a key of `color`.
    fn box_with_key(&self, color: Color) -> Option<ObjId> {
        let g = self.world.grid;
        g.cells().iter().flatten().copied().find(|&id| {
            let o = g.obj(id);
            o.kind == ObjectType::Box
                && o.contains.is_some_and(|c| g.obj(c).kind == ObjectType::Key && g.obj(c).color == color)
        })
    }

    /// Fixed mode: whether the bot knows where to get the key of a `color` door (carried, seen on
    /// the floor, or in a box it has seen).
    fn knows_key(&self, color: Color) -> bool {
        if self.carries_key_of(color) {
            return true;
        }
        let g = self.world.grid;
        (0..g.height() as i64).any(|y| {
            (0..g.width() as i64).any(|x| {
                self.world.seen_at((x, y))
                    && self.world.cell((x, y)).is_some_and(|o| {
                        (o.kind == ObjectType::Key && o.color == color)
                            || (o.kind == ObjectType::Box
                                && o.contains.is_some_and(|c| {
                                    g.obj(c).kind == ObjectType::Key && g.obj(c).color == color
                                }))
                    })
            })
        })
    }

    fn explore(&mut self) -> Result<Option<Action>, BotError> {
        let (world, grid) = (self.world, self.world.grid);
        if let Some(p) = self.search.first_accepted(&world, true, |c| !world.seen[c]) {
            self.push(Subgoal::GoNextTo(Target::Pos(p.finish), GoReason::Explore));
            return Ok(None);
        }
        let codes = world.codes.data();
        let door = ObjectType::Door as u32;
        let closed = |c: usize| codes[c] & TYPE_MASK == door && codes[c] & STATE_MASK != 0;
        // Unlocked doors first: a locked one may be the very door being opened (an endless loop).
        let mut door =
            self.search.first_accepted(&world, true, |c| closed(c) && codes[c] & STATE_MASK == CLOSED);
        if door.is_none() {
            door = if self.mode == BotMode::Fixed {
                // Only a locked door whose key can be had: another one would send the bot
                // looking for a key it cannot find, and back to the door, forever.
                let colors: [bool; 6] = std::array::from_fn(|i| self.knows_key(Color::ALL[i]));
                self.search
                    .first_accepted(&world, true, |c| closed(c) && colors[((codes[c] >> 8) & 0xFF) as usize])
            } else {
                self.search.first_accepted(&world, true, closed)
            };
        }
        let Some(door) = door else { return Err(BotError::NothingToExplore) };
        let (x, y) = door.finish;
        let id = grid.get(x as usize, y as usize).expect("the search accepted a door here");
        let d = grid.obj(id);
        let reason =
            if d.is_locked && self.carries_key_of(d.color) { OpenReason::KeepKey } else { OpenReason::Plain };
        self.pop();
        self.push(Subgoal::Open(reason));
        self.push(Subgoal::GoNextTo(Target::Object(id), GoReason::Open));
        Ok(None)
    }
}
