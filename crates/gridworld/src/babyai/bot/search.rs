//! The bot's path planning: Minigrid's breadth-first search over agent positions, with its
//! neighbour order, its "blockers" second pass and its drop-position criteria.
//!
//! Positions are first discovered when pushed; since the first push of a cell is also its first
//! pop, this visits cells in exactly the order of Minigrid's queue (which skips duplicates at pop
//! time) while keeping the queue no longer than the grid.

use crate::grid::{CodeMap, Grid};
use crate::object::{CellCode, ObjectType, WorldObj};

/// Byte 0 of a cell code: the object type.
pub(super) const TYPE_MASK: CellCode = 0xFF;
/// Byte 2 of a cell code: the door state (0 = open).
pub(super) const STATE_MASK: CellCode = 0xFF << 16;
/// Byte 2 of a closed (unlocked) door's code.
pub(super) const CLOSED: CellCode = 1 << 16;

/// No parent: a search's start cell.
const NONE: u32 = u32::MAX;

/// What the planner knows about the world during one `replan`. Cells are indexed like the
/// grid's padded code map, so neighbours of any grid cell need no bounds tests.
#[derive(Clone, Copy, Debug)]
pub(super) struct World<'a> {
    /// The grid.
    pub grid: &'a Grid,
    /// Its cell codes (current).
    pub codes: &'a CodeMap,
    /// Cells the bot has ever seen, indexed like `codes`.
    pub seen: &'a [bool],
    /// Agent position.
    pub pos: (i64, i64),
    /// Facing vector.
    pub dir: (i64, i64),
}

impl World<'_> {
    /// Index of `(x, y)`, which must be inside the grid or its margin.
    #[inline]
    pub fn index(&self, (x, y): (i64, i64)) -> usize {
        self.codes.index(x, y)
    }

    /// Position of index `c`.
    #[inline]
    pub fn xy(&self, c: u32) -> (i64, i64) {
        let (pitch, pad) = (self.codes.pitch(), self.codes.pad() as i64);
        ((c as usize % pitch) as i64 - pad, (c as usize / pitch) as i64 - pad)
    }

    /// Whether the bot has seen `p` (false outside the grid).
    #[inline]
    pub fn seen_at(&self, p: (i64, i64)) -> bool {
        self.codes.in_margin(p.0, p.1) && self.seen[self.index(p)]
    }

    /// The object at `p` (nothing outside the grid).
    #[inline]
    pub fn cell(&self, p: (i64, i64)) -> Option<&WorldObj> {
        if self.grid.in_bounds(p.0, p.1) {
            self.grid.get_obj(p.0 as usize, p.1 as usize)
        } else {
            None
        }
    }
}

/// A path found by [`Search::shortest_path`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Path {
    /// The accepted cell.
    pub finish: (i64, i64),
    /// Steps from the agent to `finish` (0 when the agent's own cell was accepted).
    pub len: usize,
    /// The first cell after the agent's (None when `len` is 0).
    pub first: Option<(i64, i64)>,
    /// Whether the second search, through blocking objects, was needed.
    pub used_blockers: bool,
}

/// One search tree: discovery marks, parents, and the queue, whose prefix up to `head` is the
/// pop order so far.
#[derive(Clone, Debug, Default)]
struct Tree {
    mark: Vec<u32>,
    parent: Vec<u32>,
    /// `(cell, dx, dy)` in discovery order, which is also the pop order: `queue[..tail]`, sized
    /// for every cell (each is discovered at most once), so appending needs no growth check.
    queue: Vec<(u32, i8, i8)>,
    tail: usize,
    head: usize,
}

/// Searches from the agent's current pose, reused across calls so planning allocates nothing
/// once warm.
///
/// Minigrid runs a fresh breadth-first search for every question ("where is the nearest unseen
/// cell", "a path to this object"), stopping at the first accepted cell. The order in which a
/// search pops cells does not depend on the question, so within one `replan` (the world and the
/// agent do not move) each of Minigrid's two searches is run once, lazily, only as far as the
/// questions so far needed, and each question is answered from its pop order: the same first
/// accepted cell, the same path.
#[derive(Clone, Debug, Default)]
pub(super) struct Search {
    /// Bumped by [`Search::begin`]; a tree is current if it was started in this epoch.
    epoch: u32,
    started: [u32; 2],
    /// Stage 0 avoids objects; stage 1 starts from every cell stage 0 reached and goes through them.
    trees: [Tree; 2],
    /// Searches started (at most two per replan).
    pub searches: u64,
    /// Cells popped by the searches of earlier replans.
    pub steps: u64,
}

impl Search {
    /// Size the buffers for `n` (padded) cells.
    pub fn resize(&mut self, n: usize) {
        if self.trees[0].mark.len() != n {
            for t in &mut self.trees {
                *t = Tree {
                    mark: vec![0; n],
                    parent: vec![NONE; n],
                    queue: vec![(0, 0, 0); n],
                    tail: 0,
                    head: 0,
                };
            }
            self.epoch = 0;
            self.started = [0; 2];
        }
    }

    /// Zero the statistics (a new episode).
    pub fn reset_counts(&mut self) {
        (self.searches, self.steps) = (0, 0);
        self.started = [0; 2];
    }

    /// Forget the trees: the world or the agent changed.
    pub fn begin(&mut self) {
        for (t, &started) in self.trees.iter().zip(&self.started) {
            if started == self.epoch {
                self.steps += t.head as u64;
            }
        }
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            for t in &mut self.trees {
                t.mark.fill(0);
            }
            self.started = [0; 2];
            self.epoch = 1;
        }
    }

    /// Start tree `stage` unless current (stage 1 first runs stage 0 to exhaustion).
    fn start(&mut self, w: &World<'_>, stage: usize) {
        if self.started[stage] == self.epoch {
            return;
        }
        if stage == 1 {
            self.start(w, 0);
            while self.pop(w, 0) {}
        }
        self.searches += 1;
        self.started[stage] = self.epoch;
        let epoch = self.epoch;
        let [t0, t1] = &mut self.trees;
        if stage == 0 {
            let c = w.index(w.pos) as u32;
            t0.tail = 0;
            t0.head = 0;
            t0.mark[c as usize] = epoch;
            t0.parent[c as usize] = NONE;
            t0.queue[0] = (c, w.dir.0 as i8, w.dir.1 as i8);
            t0.tail = 1;
        } else {
            t1.tail = 0;
            t1.head = 0;
            for &(c, ..) in &t0.queue[..t0.tail] {
                t1.mark[c as usize] = epoch;
                t1.parent[c as usize] = NONE;
                t1.queue[t1.tail] = (c, 1, 0);
                t1.tail += 1;
            }
        }
    }

    /// Pop and expand the next cell of tree `stage`; false once the tree is exhausted.
    #[inline(always)]
    fn pop(&mut self, w: &World<'_>, stage: usize) -> bool {
        let epoch = self.epoch;
        let t = &mut self.trees[stage];
        if t.head == t.tail {
            return false;
        }
        let (c, dx, dy) = t.queue[t.head];
        t.head += 1;
        if !w.seen[c as usize] {
            return true;
        }
        let code = w.codes.data()[c as usize];
        let passable = match (code & TYPE_MASK) as u8 {
            k if k == ObjectType::Empty as u8 => true,
            k if k == ObjectType::Wall as u8 => false,
            k if k == ObjectType::Door as u8 => code & STATE_MASK == 0,
            _ => stage == 1,
        };
        if !passable {
            return true;
        }
        // Straight on first, then the swapped direction, its opposite, and back. Expanded cells
        // are never on the grid's edge (the bot checks its walls), so the neighbours exist.
        let pitch = w.codes.pitch() as isize;
        let (dx, dy) = (dx as isize, dy as isize);
        for (k, l) in [(dx, dy), (dy, dx), (-dy, -dx), (-dx, -dy)] {
            let nc = (c as isize + k + l * pitch) as usize;
            if t.mark[nc] != epoch {
                t.mark[nc] = epoch;
                t.parent[nc] = c;
                t.queue[t.tail] = (nc as u32, k as i8, l as i8);
                t.tail += 1;
            }
        }
        true
    }

    /// Length and first step of the path ending at `finish`; a stage-1 path continues from its
    /// start cell along the stage-0 parents.
    fn trace(&self, finish: u32, stage: usize) -> (usize, Option<u32>) {
        let (mut nodes, mut prev, mut cur, mut stage) = (0usize, NONE, finish, stage);
        loop {
            nodes += 1;
            let mut p = self.trees[stage].parent[cur as usize];
            if p == NONE && stage == 1 {
                stage = 0;
                p = self.trees[0].parent[cur as usize];
            }
            if p == NONE {
                break;
            }
            prev = cur;
            cur = p;
        }
        (nodes - 1, (prev != NONE).then_some(prev))
    }

    fn path(&self, w: &World<'_>, finish: u32, stage: usize) -> Path {
        let (len, first) = self.trace(finish, stage);
        Path { finish: w.xy(finish), len, first: first.map(|c| w.xy(c)), used_blockers: stage == 1 }
    }

    /// Minigrid's `_shortest_path`: the nearest accepted cell avoiding objects; failing that (and
    /// if `with_blockers`), the nearest reachable through objects from anywhere the first search got.
    pub fn shortest_path(
        &mut self,
        w: &World<'_>,
        with_blockers: bool,
        mut accept: impl FnMut((i64, i64), Option<&WorldObj>) -> bool,
    ) -> Option<Path> {
        self.first_accepted(w, with_blockers, |c| {
            let p = w.xy(c as u32);
            accept(p, w.grid.get_obj(p.0 as usize, p.1 as usize))
        })
    }

    /// [`Search::shortest_path`] with the question asked of cell indices (cheaper for questions
    /// the cell codes or the seen mask answer).
    pub fn first_accepted(
        &mut self,
        w: &World<'_>,
        with_blockers: bool,
        mut accept: impl FnMut(usize) -> bool,
    ) -> Option<Path> {
        for stage in 0..=usize::from(with_blockers) {
            self.start(w, stage);
            let mut i = 0;
            loop {
                if i == self.trees[stage].head && !self.pop(w, stage) {
                    break;
                }
                let c = self.trees[stage].queue[i].0;
                i += 1;
                if accept(c as usize) {
                    return Some(self.path(w, c, stage));
                }
            }
        }
        None
    }

    /// [`Search::shortest_path`] to the cell `target`: a cell is popped eventually once it has
    /// been discovered, with the parent it was discovered from.
    pub fn path_to(&mut self, w: &World<'_>, with_blockers: bool, target: (i64, i64)) -> Option<Path> {
        if !w.grid.in_bounds(target.0, target.1) {
            return None;
        }
        let c = w.index(target);
        for stage in 0..=usize::from(with_blockers) {
            self.start(w, stage);
            while self.trees[stage].mark[c] != self.epoch {
                if !self.pop(w, stage) {
                    break;
                }
            }
            if self.trees[stage].mark[c] == self.epoch {
                return Some(self.path(w, c as u32, stage));
            }
        }
        None
    }

    /// Minigrid's `_find_drop_pos`: the nearest seen empty cell (not the agent's, not `except`)
    /// where an object would not cut the surrounding free cells apart; else any such empty cell;
    /// then the same two through blockers.
    pub fn find_drop_pos(&mut self, w: &World<'_>, except: Option<(i64, i64)>) -> Option<(i64, i64)> {
        let candidate = |p: (i64, i64), cell: Option<&WorldObj>| {
            p != w.pos && Some(p) != except && w.seen_at(p) && cell.is_none()
        };
        let unblocking = |p: (i64, i64), cell: Option<&WorldObj>| {
            if !candidate(p, cell) {
                return false;
            }
            // Ring around the candidate: 1 = seen wall, 0 = seen free (or the agent), 2 = other.
            const RING: [(i64, i64); 8] =
                [(-1, -1), (0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0)];
            let mut class = [0u8; 8];
            for (k, (dx, dy)) in RING.into_iter().enumerate() {
                let nb = (p.0 + dx, p.1 + dy);
                let seen = w.seen_at(nb);
                let c = w.cell(nb);
                class[k] = if seen && c.is_some_and(|o| o.kind == ObjectType::Wall) {
                    1
                } else if seen
                    && (c.is_none_or(|o| o.kind == ObjectType::Door && o.is_open) || nb == w.pos)
                    && Some(nb) != except
                {
                    0
                } else {
                    2
                };
            }
            let changes = (0..8).filter(|&k| (class[(k + 1) % 8] != 0) != (class[k] != 0)).count();
            let isolates_object =
                (0..8).any(|k| class[k] == 2 && class[(k + 7) % 8] != 0 && class[(k + 1) % 8] != 0);
            !isolates_object && changes <= 2
        };
        for with_blockers in [false, true] {
            if let Some(p) = self.shortest_path(w, with_blockers, unblocking) {
                return Some(p.finish);
            }
            if let Some(p) = self.shortest_path(w, with_blockers, candidate) {
                return Some(p.finish);
            }
        }
        None
    }
}
