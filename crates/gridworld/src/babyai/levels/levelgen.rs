//! LevelGen (Minigrid's `minigrid/envs/babyai/core/levelgen.py`): random instructions over random
//! rooms, which the synth levels and BossLevel parameterise, and `validate_instrs`.

use super::{gen_scene, PersistentState};
use crate::babyai::instr::{Instr, Loc, ObjDesc};
use crate::babyai::roomgrid::{DoorSlot, Gen, GenError, GenResult};
use crate::object::{Color, ObjectType};

/// LevelGen's parameters (`minigrid/envs/babyai/core/levelgen.py`).
#[derive(Clone, Debug, PartialEq)]
pub struct LevelGenParams {
    /// Distractors added in random rooms.
    pub num_dists: usize,
    /// Probability of a locked room, as a float compared against one `rand_float(0, 1)` draw.
    pub locked_room_prob: f64,
    /// Whether descriptions may carry locations.
    pub locations: bool,
    /// Whether objects may be blocked (if false, reachability is checked).
    pub unblocking: bool,
    /// Whether instructions may need an implicit unlock.
    pub implicit_unlock: bool,
    /// Action kinds to draw from (goto, pickup, open, putnext).
    pub action_kinds: Vec<ActionKind>,
    /// Instruction kinds to draw from (action, and, seq).
    pub instr_kinds: Vec<InstrKind>,
}

/// An action kind LevelGen can draw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionKind {
    /// GoTo.
    GoTo,
    /// Pickup.
    Pickup,
    /// Open.
    Open,
    /// PutNext.
    PutNext,
}

/// An instruction kind LevelGen can draw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InstrKind {
    /// A single action.
    Action,
    /// And of two actions.
    And,
    /// Before/After of two actions or Ands.
    Seq,
}

/// Minigrid's `LevelGen.gen_mission` with parameters `p`.
pub(super) fn gen_mission(g: &mut Gen<'_>, p: &LevelGenParams, st: &mut PersistentState) -> GenResult<Instr> {
    // The draw happens even with probability 0 (spec §10 item 5).
    if g.rng.rand_float(0.0, 1.0) < p.locked_room_prob {
        add_locked_room(g, st)?;
    }
    g.connect_all(&Color::NAMES_SORTED, 5000)?;
    g.add_distractors(None, None, p.num_dists, false)?;
    loop {
        g.place_agent(None, None)?;
        let room = g.room_index_from_pos(g.agent_pos.0, g.agent_pos.1);
        // Minigrid compares Room objects by identity: a locked room from an earlier attempt or
        // episode is a different object, so only this attempt's can match.
        if !(st.locked_room_fresh && st.locked_room == Some(room)) {
            break;
        }
    }
    if !p.unblocking {
        g.check_objs_reachable()?;
    }
    rand_instr(g, p, st, &p.instr_kinds)
}

fn add_locked_room(g: &mut Gen<'_>, st: &mut PersistentState) -> GenResult<()> {
    let (li, lj, door) = loop {
        let i = g.rng.rand_int(0, g.num_cols as i64) as usize;
        let j = g.rng.rand_int(0, g.num_rows as i64) as usize;
        let k = g.rng.rand_int(0, 4) as usize;
        st.locked_room = Some((i, j));
        st.locked_room_fresh = true;
        if g.room(i, j).neighbors[k].is_none() {
            continue;
        }
        break (i, j, g.add_door(i, j, Some(k), None, Some(true)).0);
    };
    loop {
        let i = g.rng.rand_int(0, g.num_cols as i64) as usize;
        let j = g.rng.rand_int(0, g.num_rows as i64) as usize;
        if (i, j) == (li, lj) {
            continue;
        }
        g.add_object(i, j, Some(ObjectType::Key), Some(g.grid.obj(door).color))?;
        return Ok(());
    }
}

const OBJ_TYPES: [ObjectType; 4] = [ObjectType::Box, ObjectType::Ball, ObjectType::Key, ObjectType::Door];
const OBJ_TYPES_NOT_DOOR: [ObjectType; 3] = [ObjectType::Box, ObjectType::Ball, ObjectType::Key];

fn rand_obj(
    g: &mut Gen<'_>,
    p: &LevelGenParams,
    st: &PersistentState,
    types: &[ObjectType],
) -> GenResult<ObjDesc> {
    let mut colors: Vec<Option<Color>> = vec![None];
    colors.extend(Color::NAMES_SORTED.iter().copied().map(Some));
    let mut tries = 0;
    loop {
        if tries > 100 {
            return Err(GenError::Recursion("failed to find suitable object"));
        }
        tries += 1;
        let color = g.rng.rand_elem(&colors);
        let kind = g.rng.rand_elem(types);
        let loc = if p.locations && g.rng.rand_bool() { Some(g.rng.rand_elem(&Loc::ALL)) } else { None };
        let mut d = ObjDesc::new(Some(kind), color, loc);
        d.find_matching_objs(&gen_scene(g), true);
        if d.obj_set.is_empty() {
            continue;
        }
        if let (false, Some((i, j))) = (p.implicit_unlock, st.locked_room) {
            // A stale locked room from an earlier attempt still filters (same rectangle).
            let room = g.room(i, j);
            if d.obj_poss.iter().all(|&(x, y)| room.pos_inside(x, y)) {
                continue;
            }
        }
        return Ok(d);
    }
}

fn rand_instr(
    g: &mut Gen<'_>,
    p: &LevelGenParams,
    st: &PersistentState,
    kinds: &[InstrKind],
) -> GenResult<Instr> {
    Ok(match g.rng.rand_elem(kinds) {
        InstrKind::Action => match g.rng.rand_elem(&p.action_kinds) {
            ActionKind::GoTo => Instr::goto(rand_obj(g, p, st, &OBJ_TYPES)?),
            ActionKind::Pickup => Instr::pickup(rand_obj(g, p, st, &OBJ_TYPES_NOT_DOOR)?, false),
            ActionKind::Open => Instr::open(rand_obj(g, p, st, &[ObjectType::Door])?, false),
            ActionKind::PutNext => {
                let m = rand_obj(g, p, st, &OBJ_TYPES_NOT_DOOR)?;
                Instr::put_next(m, rand_obj(g, p, st, &OBJ_TYPES)?, false)
            }
        },
        InstrKind::And => {
            let a = rand_instr(g, p, st, &[InstrKind::Action])?;
            Instr::and(a, rand_instr(g, p, st, &[InstrKind::Action])?)
        }
        InstrKind::Seq => {
            let a = rand_instr(g, p, st, &[InstrKind::Action, InstrKind::And])?;
            let b = rand_instr(g, p, st, &[InstrKind::Action, InstrKind::And])?;
            // rand_elem(["before", "after"]).
            if g.rng.rand_index(2) == 0 {
                Instr::before(a, b, false)
            } else {
                Instr::after(a, b, false)
            }
        }
    })
}

/// Minigrid's `validate_instrs`.
pub fn validate_instrs(g: &Gen<'_>, instr: &mut Instr, unblocking: bool) -> GenResult<()> {
    let mut locked_colors = Vec::new();
    if unblocking {
        for i in 0..g.num_cols {
            for j in 0..g.num_rows {
                for slot in g.room(i, j).doors {
                    if let DoorSlot::Door(d) = slot {
                        if g.grid.obj(d).is_locked {
                            locked_colors.push(g.grid.obj(d).color);
                        }
                    }
                }
            }
        }
    }
    validate(g, instr, unblocking, &locked_colors)
}

fn validate(g: &Gen<'_>, instr: &mut Instr, unblocking: bool, locked: &[Color]) -> GenResult<()> {
    if let Instr::PutNext { mov, fixed, .. } = instr {
        let scene = gen_scene(g);
        mov.find_matching_objs(&scene, true);
        fixed.find_matching_objs(&scene, true);
        if mov.obj_set.iter().any(|o| fixed.obj_set.contains(o)) {
            return Err(GenError::Reject("there are objects that match both lhs and rhs of PutNext"));
        }
        if Instr::objs_next(&g.grid, mov, fixed) {
            return Err(GenError::Reject("objs already next to each other"));
        }
    }
    match instr {
        Instr::And(a, b, ..) | Instr::Before(a, b, ..) | Instr::After(a, b, ..) => {
            validate(g, a, unblocking, locked)?;
            validate(g, b, unblocking, locked)
        }
        _ => {
            if unblocking {
                let mut bad = false;
                instr.for_each_desc(&mut |d| {
                    if d.kind == Some(ObjectType::Key) && d.color.is_some_and(|c| locked.contains(&c)) {
                        bad = true;
                    }
                });
                if bad {
                    return Err(GenError::Reject(
                        "cannot do anything with/to a key that can be used to open a door",
                    ));
                }
            }
            Ok(())
        }
    }
}
