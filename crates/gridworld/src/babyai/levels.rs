//! Every registered BabyAI level (Minigrid 3.1 ids and parameters) as data, and the mission
//! generators that build them, each in Minigrid's exact RNG order.

use super::confound::Goal;
use super::instr::{Instr, Loc, ObjDesc, Scene};
use super::roomgrid::{DoorSlot, Gen, GenError, GenResult};
use crate::object::{Color, ObjId, ObjectType, WorldObj};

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

/// Which generator a level runs, with its parameters.
#[derive(Clone, Debug, PartialEq)]
#[allow(missing_docs)]
pub enum LevelKind {
    GoToRedBallGrey {
        num_dists: usize,
    },
    GoToRedBall {
        num_dists: usize,
    },
    GoToObj,
    GoToLocal {
        num_dists: usize,
    },
    GoTo {
        num_dists: usize,
        doors_open: bool,
    },
    GoToImpUnlock,
    GoToRedBlueBall {
        num_dists: usize,
    },
    GoToDoor,
    GoToObjDoor,
    Open,
    OpenRedDoor,
    OpenDoor {
        debug: bool,
        select_by: Option<SelectBy>,
    },
    OpenTwoDoors {
        first: Option<Color>,
        second: Option<Color>,
        strict: bool,
    },
    OpenDoorsOrder {
        num_doors: usize,
        debug: bool,
    },
    Pickup,
    UnblockPickup,
    PickupDist {
        debug: bool,
    },
    PickupAbove,
    PutNextLocal {
        num_objs: usize,
    },
    PutNext {
        objs_per_room: usize,
        start_carrying: bool,
    },
    Unlock,
    UnlockLocal {
        distractors: bool,
    },
    KeyInBox,
    UnlockPickup {
        distractors: bool,
    },
    BlockedUnlockPickup,
    UnlockToUnlock,
    ActionObjDoor,
    FindObj,
    KeyCorridor,
    OneRoom,
    MoveTwoAcross {
        objs_per_room: usize,
    },
    LevelGen(LevelGenParams),
    /// babyai's ICLR-19 `PutNext` (3x3 maze), which Minigrid never ported.
    PutNextMaze,
    /// Thesis: "go to the {type}" among `num_dists` distractors (red/green/blue palette).
    CustomGoToObj {
        obj_type: Option<ObjectType>,
        only_one: bool,
        num_dists: Option<usize>,
    },
    /// Thesis: "go to the {colour} object" among `num_dists` distractors.
    CustomGoToColor {
        obj_color: Option<Color>,
        only_one: bool,
        num_dists: Option<usize>,
    },
}

/// Where a level comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Origin {
    /// Registered by Minigrid 3.1 (and checked seed for seed against it).
    Minigrid,
    /// mila-iqia/babyai's ICLR-19 level list, not ported to Minigrid.
    Babyai,
    /// The thesis' own levels (`Custom-*`).
    Thesis,
}

/// How OpenDoor picks its description.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SelectBy {
    /// By the door's colour.
    Color,
    /// By a location.
    Loc,
}

/// A registered level: id, layout and generator.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelConfig {
    /// Minigrid's gymnasium id, e.g. `BabyAI-GoToLocal-v0`.
    pub id: &'static str,
    /// Room side including walls.
    pub room_size: i64,
    /// Rooms per column.
    pub num_rows: usize,
    /// Rooms per row.
    pub num_cols: usize,
    /// A fixed step limit; `None` = `num_navs * room_size^2 * rows * cols`, recomputed each reset.
    pub max_steps: Option<u32>,
    /// The generator.
    pub kind: LevelKind,
    /// Where the level comes from.
    pub origin: Origin,
}

fn levelgen(
    num_dists: usize,
    locked_room_prob: f64,
    locations: bool,
    unblocking: bool,
    implicit_unlock: bool,
    action_kinds: &[ActionKind],
    instr_kinds: &[InstrKind],
) -> LevelKind {
    LevelKind::LevelGen(LevelGenParams {
        num_dists,
        locked_room_prob,
        locations,
        unblocking,
        implicit_unlock,
        action_kinds: action_kinds.to_vec(),
        instr_kinds: instr_kinds.to_vec(),
    })
}

const ALL_ACTIONS: [ActionKind; 4] =
    [ActionKind::GoTo, ActionKind::Pickup, ActionKind::Open, ActionKind::PutNext];
const ALL_INSTRS: [InstrKind; 3] = [InstrKind::Action, InstrKind::And, InstrKind::Seq];

/// Every level id this crate knows, in Minigrid's registration order (then our extensions).
pub fn level_ids() -> Vec<&'static str> {
    all_levels().into_iter().map(|c| c.id).collect()
}

/// The level registered as `id`, if any.
pub fn level_config(id: &str) -> Option<LevelConfig> {
    all_levels().into_iter().find(|c| c.id == id)
}

/// All registered levels.
pub fn all_levels() -> Vec<LevelConfig> {
    use LevelKind as K;
    let mut v = Vec::new();
    let mut add = |id: &'static str, rs: i64, rows: usize, cols: usize, max: Option<u32>, kind: LevelKind| {
        let origin = if id.starts_with("Custom-") {
            Origin::Thesis
        } else if id == "BabyAI-PutNext-v0" {
            Origin::Babyai
        } else {
            Origin::Minigrid
        };
        v.push(LevelConfig {
            id,
            room_size: rs,
            num_rows: rows,
            num_cols: cols,
            max_steps: max,
            kind,
            origin,
        })
    };
    add("BabyAI-GoToRedBallGrey-v0", 8, 1, 1, None, K::GoToRedBallGrey { num_dists: 7 });
    add("BabyAI-GoToRedBall-v0", 8, 1, 1, None, K::GoToRedBall { num_dists: 7 });
    add("BabyAI-GoToRedBallNoDists-v0", 8, 1, 1, None, K::GoToRedBall { num_dists: 0 });
    add("BabyAI-GoToObj-v0", 8, 1, 1, None, K::GoToObj);
    add("BabyAI-GoToObjS4-v0", 4, 1, 1, None, K::GoToObj);
    add("BabyAI-GoToObjS6-v1", 6, 1, 1, None, K::GoToObj);
    add("BabyAI-GoToLocal-v0", 8, 1, 1, None, K::GoToLocal { num_dists: 8 });
    for (id, rs, n) in [
        ("BabyAI-GoToLocalS5N2-v0", 5, 2),
        ("BabyAI-GoToLocalS6N2-v0", 6, 2),
        ("BabyAI-GoToLocalS6N3-v0", 6, 3),
        ("BabyAI-GoToLocalS6N4-v0", 6, 4),
        ("BabyAI-GoToLocalS7N4-v0", 7, 4),
        ("BabyAI-GoToLocalS7N5-v0", 7, 5),
        ("BabyAI-GoToLocalS8N2-v0", 8, 2),
        ("BabyAI-GoToLocalS8N3-v0", 8, 3),
        ("BabyAI-GoToLocalS8N4-v0", 8, 4),
        ("BabyAI-GoToLocalS8N5-v0", 8, 5),
        ("BabyAI-GoToLocalS8N6-v0", 8, 6),
        ("BabyAI-GoToLocalS8N7-v0", 8, 7),
    ] {
        add(id, rs, 1, 1, None, K::GoToLocal { num_dists: n });
    }
    add("BabyAI-GoTo-v0", 8, 3, 3, None, K::GoTo { num_dists: 18, doors_open: false });
    add("BabyAI-GoToOpen-v0", 8, 3, 3, None, K::GoTo { num_dists: 18, doors_open: true });
    add("BabyAI-GoToObjMaze-v0", 8, 3, 3, None, K::GoTo { num_dists: 1, doors_open: false });
    add("BabyAI-GoToObjMazeOpen-v0", 8, 3, 3, None, K::GoTo { num_dists: 1, doors_open: true });
    add("BabyAI-GoToObjMazeS4R2-v0", 4, 2, 2, None, K::GoTo { num_dists: 1, doors_open: false });
    for (id, rs) in [
        ("BabyAI-GoToObjMazeS4-v0", 4),
        ("BabyAI-GoToObjMazeS5-v0", 5),
        ("BabyAI-GoToObjMazeS6-v0", 6),
        ("BabyAI-GoToObjMazeS7-v0", 7),
    ] {
        add(id, rs, 3, 3, None, K::GoTo { num_dists: 1, doors_open: false });
    }
    add("BabyAI-GoToImpUnlock-v0", 8, 3, 3, None, K::GoToImpUnlock);
    let goto_seq = || levelgen(18, 0.0, false, false, true, &[ActionKind::GoTo], &ALL_INSTRS);
    add("BabyAI-GoToSeq-v0", 8, 3, 3, None, goto_seq());
    add(
        "BabyAI-GoToSeqS5R2-v0",
        5,
        2,
        2,
        None,
        levelgen(4, 0.0, false, false, true, &[ActionKind::GoTo], &ALL_INSTRS),
    );
    add("BabyAI-GoToRedBlueBall-v0", 8, 1, 1, None, K::GoToRedBlueBall { num_dists: 7 });
    add("BabyAI-GoToDoor-v0", 7, 3, 3, None, K::GoToDoor);
    add("BabyAI-GoToObjDoor-v0", 8, 3, 3, None, K::GoToObjDoor);
    add("BabyAI-Open-v0", 8, 3, 3, None, K::Open);
    add("BabyAI-OpenRedDoor-v0", 5, 1, 2, None, K::OpenRedDoor);
    add("BabyAI-OpenDoor-v0", 8, 3, 3, None, K::OpenDoor { debug: false, select_by: None });
    add("BabyAI-OpenDoorDebug-v0", 8, 3, 3, None, K::OpenDoor { debug: true, select_by: None });
    add(
        "BabyAI-OpenDoorColor-v0",
        8,
        3,
        3,
        None,
        K::OpenDoor { debug: false, select_by: Some(SelectBy::Color) },
    );
    add("BabyAI-OpenDoorLoc-v0", 8, 3, 3, None, K::OpenDoor { debug: false, select_by: Some(SelectBy::Loc) });
    let two = |first, second, strict| K::OpenTwoDoors { first, second, strict };
    add("BabyAI-OpenTwoDoors-v0", 6, 3, 3, Some(720), two(None, None, false));
    add("BabyAI-OpenRedBlueDoors-v0", 6, 3, 3, Some(720), two(Some(Color::Red), Some(Color::Blue), false));
    add(
        "BabyAI-OpenRedBlueDoorsDebug-v0",
        6,
        3,
        3,
        Some(720),
        two(Some(Color::Red), Some(Color::Blue), true),
    );
    add("BabyAI-OpenDoorsOrderN2-v0", 6, 3, 3, Some(720), K::OpenDoorsOrder { num_doors: 2, debug: false });
    add("BabyAI-OpenDoorsOrderN4-v0", 6, 3, 3, Some(720), K::OpenDoorsOrder { num_doors: 4, debug: false });
    add(
        "BabyAI-OpenDoorsOrderN2Debug-v0",
        6,
        3,
        3,
        Some(720),
        K::OpenDoorsOrder { num_doors: 2, debug: true },
    );
    add(
        "BabyAI-OpenDoorsOrderN4Debug-v0",
        6,
        3,
        3,
        Some(720),
        K::OpenDoorsOrder { num_doors: 4, debug: true },
    );
    add("BabyAI-Pickup-v0", 8, 3, 3, None, K::Pickup);
    add("BabyAI-UnblockPickup-v0", 8, 3, 3, None, K::UnblockPickup);
    add(
        "BabyAI-PickupLoc-v0",
        8,
        1,
        1,
        None,
        levelgen(8, 0.0, true, false, true, &[ActionKind::Pickup], &[InstrKind::Action]),
    );
    add("BabyAI-PickupDist-v0", 7, 1, 1, None, K::PickupDist { debug: false });
    add("BabyAI-PickupDistDebug-v0", 7, 1, 1, None, K::PickupDist { debug: true });
    add("BabyAI-PickupAbove-v0", 6, 3, 3, Some(288), K::PickupAbove);
    add("BabyAI-PutNextLocal-v0", 8, 1, 1, None, K::PutNextLocal { num_objs: 8 });
    add("BabyAI-PutNextLocalS5N3-v0", 5, 1, 1, None, K::PutNextLocal { num_objs: 3 });
    add("BabyAI-PutNextLocalS6N4-v0", 6, 1, 1, None, K::PutNextLocal { num_objs: 4 });
    for (id, rs, n, carrying) in [
        ("BabyAI-PutNextS4N1-v0", 4, 1, false),
        ("BabyAI-PutNextS5N2-v0", 5, 2, false),
        ("BabyAI-PutNextS5N1-v0", 5, 1, false),
        ("BabyAI-PutNextS6N3-v0", 6, 3, false),
        ("BabyAI-PutNextS7N4-v0", 7, 4, false),
        ("BabyAI-PutNextS5N2Carrying-v0", 5, 2, true),
        ("BabyAI-PutNextS6N3Carrying-v0", 6, 3, true),
        ("BabyAI-PutNextS7N4Carrying-v0", 7, 4, true),
    ] {
        let max = Some(8 * (rs * rs) as u32);
        add(id, rs, 1, 2, max, K::PutNext { objs_per_room: n, start_carrying: carrying });
    }
    add("BabyAI-Unlock-v0", 8, 3, 3, None, K::Unlock);
    add("BabyAI-UnlockLocal-v0", 8, 3, 3, None, K::UnlockLocal { distractors: false });
    add("BabyAI-UnlockLocalDist-v0", 8, 3, 3, None, K::UnlockLocal { distractors: true });
    add("BabyAI-KeyInBox-v0", 8, 3, 3, None, K::KeyInBox);
    // Minigrid tests `max is None` instead of `max_steps`, so the step limit stays automatic (72).
    add("BabyAI-UnlockPickup-v0", 6, 1, 2, None, K::UnlockPickup { distractors: false });
    add("BabyAI-UnlockPickupDist-v0", 6, 1, 2, None, K::UnlockPickup { distractors: true });
    add("BabyAI-BlockedUnlockPickup-v0", 6, 1, 2, Some(576), K::BlockedUnlockPickup);
    add("BabyAI-UnlockToUnlock-v0", 6, 1, 3, Some(1080), K::UnlockToUnlock);
    add("BabyAI-ActionObjDoor-v0", 7, 3, 3, None, K::ActionObjDoor);
    for (id, rs) in [("BabyAI-FindObjS5-v0", 5), ("BabyAI-FindObjS6-v0", 6), ("BabyAI-FindObjS7-v0", 7)] {
        add(id, rs, 3, 3, Some(20 * (rs * rs) as u32), K::FindObj);
    }
    for (id, rs, rows) in [
        ("BabyAI-KeyCorridor-v0", 6, 3),
        ("BabyAI-KeyCorridorS3R1-v0", 3, 1),
        ("BabyAI-KeyCorridorS3R2-v0", 3, 2),
        ("BabyAI-KeyCorridorS3R3-v0", 3, 3),
        ("BabyAI-KeyCorridorS4R3-v0", 4, 3),
        ("BabyAI-KeyCorridorS5R3-v0", 5, 3),
        ("BabyAI-KeyCorridorS6R3-v0", 6, 3),
    ] {
        add(id, rs, rows, 3, Some(30 * (rs * rs) as u32), K::KeyCorridor);
    }
    for (id, rs) in [
        ("BabyAI-OneRoomS8-v0", 8),
        ("BabyAI-OneRoomS12-v0", 12),
        ("BabyAI-OneRoomS16-v0", 16),
        ("BabyAI-OneRoomS20-v0", 20),
    ] {
        add(id, rs, 1, 1, None, K::OneRoom);
    }
    add("BabyAI-MoveTwoAcrossS5N2-v0", 5, 1, 2, Some(16 * 25), K::MoveTwoAcross { objs_per_room: 2 });
    add("BabyAI-MoveTwoAcrossS8N9-v0", 8, 1, 2, Some(16 * 64), K::MoveTwoAcross { objs_per_room: 9 });
    let synth = || levelgen(18, 0.5, false, true, false, &ALL_ACTIONS, &[InstrKind::Action]);
    add("BabyAI-Synth-v0", 8, 3, 3, None, synth());
    add("BabyAI-SynthS5R2-v0", 5, 2, 3, None, synth());
    add(
        "BabyAI-SynthLoc-v0",
        8,
        3,
        3,
        None,
        levelgen(18, 0.5, true, true, false, &ALL_ACTIONS, &[InstrKind::Action]),
    );
    add("BabyAI-SynthSeq-v0", 8, 3, 3, None, levelgen(18, 0.5, true, true, false, &ALL_ACTIONS, &ALL_INSTRS));
    add(
        "BabyAI-MiniBossLevel-v0",
        5,
        2,
        2,
        None,
        levelgen(7, 0.25, true, true, true, &ALL_ACTIONS, &ALL_INSTRS),
    );
    add("BabyAI-BossLevel-v0", 8, 3, 3, None, levelgen(18, 0.5, true, true, true, &ALL_ACTIONS, &ALL_INSTRS));
    add(
        "BabyAI-BossLevelNoUnlock-v0",
        8,
        3,
        3,
        None,
        levelgen(18, 0.0, true, true, false, &ALL_ACTIONS, &ALL_INSTRS),
    );
    // Extensions: babyai's maze PutNext, then the thesis levels (8x8 room, 3 distractors, only one
    // object of the goal's type/colour; thesis Table 4.5).
    add("BabyAI-PutNext-v0", 8, 3, 3, None, K::PutNextMaze);
    let obj = |t| K::CustomGoToObj { obj_type: Some(t), only_one: true, num_dists: Some(3) };
    let col = |c| K::CustomGoToColor { obj_color: Some(c), only_one: true, num_dists: Some(3) };
    add("Custom-GoToObjK-v0", 8, 1, 1, None, obj(ObjectType::Key));
    add("Custom-GoToObjBx-v0", 8, 1, 1, None, obj(ObjectType::Box));
    add("Custom-GoToObjBl-v0", 8, 1, 1, None, obj(ObjectType::Ball));
    add("Custom-GoToColorR-v0", 8, 1, 1, None, col(Color::Red));
    add("Custom-GoToColorG-v0", 8, 1, 1, None, col(Color::Green));
    add("Custom-GoToColorB-v0", 8, 1, 1, None, col(Color::Blue));
    add(
        "Custom-GoToObj-v0",
        8,
        1,
        1,
        None,
        K::CustomGoToObj { obj_type: None, only_one: false, num_dists: None },
    );
    add(
        "Custom-GoToColor-v0",
        8,
        1,
        1,
        None,
        K::CustomGoToColor { obj_color: None, only_one: false, num_dists: None },
    );
    v
}

/// The thesis levels' palette, sorted like Minigrid's `COLOR_NAMES` (random draws index it).
pub const THESIS_COLORS: [Color; 3] = [Color::Blue, Color::Green, Color::Red];
/// The thesis levels' object types, sorted.
pub const THESIS_TYPES: [ObjectType; 3] = [ObjectType::Ball, ObjectType::Box, ObjectType::Key];

/// State that Minigrid keeps on the env object across episodes and rejected attempts.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PersistentState {
    /// LevelGen's `locked_room`, never cleared (spec §10 item 4): room `(i, j)`.
    pub locked_room: Option<(usize, usize)>,
    /// Whether `locked_room` was set during the current attempt (only then is it the same room
    /// object as the current grid's, for Minigrid's identity test).
    pub locked_room_fresh: bool,
    /// PutNext*Carrying: the object to carry after reset.
    pub carry_after_reset: Option<ObjId>,
}

fn desc(kind: ObjectType, color: Option<Color>) -> ObjDesc {
    ObjDesc::new(Some(kind), color, None)
}

fn desc_of(g: &Gen<'_>, id: ObjId) -> ObjDesc {
    let o = g.grid.obj(id);
    desc(o.kind, Some(o.color))
}

/// Scene for description matching during generation.
pub fn gen_scene<'b>(g: &'b Gen<'_>) -> Scene<'b> {
    let (i, j) = g.room_index_from_pos(g.agent_pos.0, g.agent_pos.1);
    Scene {
        grid: &g.grid,
        agent_pos: g.agent_pos,
        agent_dir: g.agent_dir,
        agent_room: (g.room(i, j).top, g.room_size),
    }
}

/// The goal a generated level's mission describes and its distractors, for decorrelation
/// ([`super::confound::Confound::decorrelate_scene`]); `None` where the level has no single goal
/// among distractors (every level but the thesis' `Custom-GoToObj*`/`Custom-GoToColor*`, whose
/// goal is the first object added and whose other objects are the distractors, in order).
pub fn goal_of(g: &Gen<'_>, kind: &LevelKind) -> Option<Goal> {
    let by_type = match kind {
        LevelKind::CustomGoToObj { .. } => true,
        LevelKind::CustomGoToColor { .. } => false,
        _ => return None,
    };
    // Both levels are one room: every object went through `add_object(0, 0, ..)`.
    let (&goal, distractors) = g.room(0, 0).objs.split_first()?;
    let o = g.grid.obj(goal);
    Some(Goal {
        kind: by_type.then_some(o.kind),
        color: (!by_type).then_some(o.color),
        distractors: distractors.to_vec(),
    })
}

/// Minigrid's `gen_mission` for `kind`: fills the world and returns the instruction.
pub fn gen_mission(g: &mut Gen<'_>, kind: &LevelKind, st: &mut PersistentState) -> GenResult<Instr> {
    use LevelKind as K;
    st.locked_room_fresh = false;
    st.carry_after_reset = None;
    Ok(match kind {
        K::GoToRedBallGrey { num_dists } | K::GoToRedBall { num_dists } => {
            g.place_agent(None, None)?;
            let (obj, _) = g.add_object(0, 0, Some(ObjectType::Ball), Some(Color::Red))?;
            let dists = g.add_distractors(None, None, *num_dists, false)?;
            if matches!(kind, K::GoToRedBallGrey { .. }) {
                for d in dists {
                    g.grid.obj_mut(d).color = Color::Grey;
                }
            }
            g.check_objs_reachable()?;
            Instr::goto(desc_of(g, obj))
        }
        K::GoToObj => {
            g.place_agent(None, None)?;
            let objs = g.add_distractors(None, None, 1, true)?;
            Instr::goto(desc_of(g, objs[0]))
        }
        K::GoToLocal { num_dists } => {
            g.place_agent(None, None)?;
            let objs = g.add_distractors(None, None, *num_dists, false)?;
            g.check_objs_reachable()?;
            let obj = g.rng.rand_elem(&objs);
            Instr::goto(desc_of(g, obj))
        }
        K::GoTo { num_dists, doors_open } => {
            g.place_agent(None, None)?;
            g.connect_all(&Color::NAMES_SORTED, 5000)?;
            let objs = g.add_distractors(None, None, *num_dists, false)?;
            g.check_objs_reachable()?;
            let obj = g.rng.rand_elem(&objs);
            let instr = Instr::goto(desc_of(g, obj));
            if *doors_open {
                g.open_all_doors();
            }
            instr
        }
        K::GoToImpUnlock | K::Unlock => {
            let id = g.rng.rand_int(0, g.num_cols as i64) as usize;
            let jd = g.rng.rand_int(0, g.num_rows as i64) as usize;
            let (door, _) = g.add_door(id, jd, None, None, Some(true));
            let door_color = g.grid.obj(door).color;
            // Minigrid's "key in another room" test compares numpy ints by identity and never
            // fires (spec §10 item 1): one draw, whichever room it names.
            let ik = g.rng.rand_int(0, g.num_cols as i64) as usize;
            let jk = g.rng.rand_int(0, g.num_rows as i64) as usize;
            g.add_object(ik, jk, Some(ObjectType::Key), Some(door_color))?;
            let per_room = if matches!(kind, K::Unlock) {
                if g.rng.rand_bool() {
                    let colors: Vec<Color> =
                        Color::NAMES_SORTED.iter().copied().filter(|&c| c != door_color).collect();
                    g.connect_all(&colors, 5000)?;
                } else {
                    g.connect_all(&Color::NAMES_SORTED, 5000)?;
                }
                3
            } else {
                g.connect_all(&Color::NAMES_SORTED, 5000)?;
                2
            };
            // The "not the locked room" test is also an identity test that never fires.
            for i in 0..g.num_cols {
                for j in 0..g.num_rows {
                    g.add_distractors(Some(i), Some(j), per_room, false)?;
                }
            }
            loop {
                g.place_agent(None, None)?;
                if g.room_index_from_pos(g.agent_pos.0, g.agent_pos.1) != (id, jd) {
                    break;
                }
            }
            g.check_objs_reachable()?;
            if matches!(kind, K::Unlock) {
                Instr::open(desc(ObjectType::Door, Some(door_color)), false)
            } else {
                let objs = g.add_distractors(Some(id), Some(jd), 1, false)?;
                Instr::goto(desc_of(g, objs[0]))
            }
        }
        K::GoToRedBlueBall { num_dists } => {
            g.place_agent(None, None)?;
            let dists = g.add_distractors(None, None, *num_dists, false)?;
            for d in dists {
                let o = g.grid.obj(d);
                if o.kind == ObjectType::Ball && (o.color == Color::Blue || o.color == Color::Red) {
                    return Err(GenError::Reject("can only have one blue or red ball"));
                }
            }
            let color = g.rng.rand_elem(&[Color::Red, Color::Blue]);
            let (obj, _) = g.add_object(0, 0, Some(ObjectType::Ball), Some(color))?;
            g.check_objs_reachable()?;
            Instr::goto(desc_of(g, obj))
        }
        K::GoToDoor => {
            let mut doors = Vec::new();
            for _ in 0..4 {
                doors.push(g.add_door(1, 1, None, None, None).0);
            }
            g.place_agent(Some(1), Some(1))?;
            let d = g.rng.rand_elem(&doors);
            Instr::goto(desc(ObjectType::Door, Some(g.grid.obj(d).color)))
        }
        K::GoToObjDoor => {
            g.place_agent(Some(1), Some(1))?;
            let mut objs = g.add_distractors(Some(1), Some(1), 8, false)?;
            for _ in 0..4 {
                objs.push(g.add_door(1, 1, None, None, None).0);
            }
            g.check_objs_reachable()?;
            let obj = g.rng.rand_elem(&objs);
            Instr::goto(desc_of(g, obj))
        }
        K::Open => {
            g.place_agent(None, None)?;
            g.connect_all(&Color::NAMES_SORTED, 5000)?;
            g.add_distractors(None, None, 18, false)?;
            g.check_objs_reachable()?;
            // Column-major over rooms; each door appears once per adjacent room (twice).
            let mut doors = Vec::new();
            for i in 0..g.num_cols {
                for j in 0..g.num_rows {
                    for slot in g.room(i, j).doors {
                        if let DoorSlot::Door(d) = slot {
                            doors.push(d);
                        }
                    }
                }
            }
            let d = g.rng.rand_elem(&doors);
            Instr::open(desc_of(g, d), false)
        }
        K::OpenRedDoor => {
            g.add_door(0, 0, Some(0), Some(Color::Red), Some(false));
            g.place_agent(Some(0), Some(0))?;
            Instr::open(desc(ObjectType::Door, Some(Color::Red)), false)
        }
        K::OpenDoor { debug, select_by } => {
            let colors = g.rng.rand_subset(&Color::NAMES_SORTED, 4);
            let mut doors = Vec::new();
            for (k, &c) in colors.iter().enumerate() {
                doors.push(g.add_door(1, 1, Some(k), Some(c), Some(false)).0);
            }
            let select_by = select_by.unwrap_or_else(|| g.rng.rand_elem(&[SelectBy::Color, SelectBy::Loc]));
            let d = match select_by {
                SelectBy::Color => desc(ObjectType::Door, Some(g.grid.obj(doors[0]).color)),
                SelectBy::Loc => ObjDesc::new(Some(ObjectType::Door), None, Some(g.rng.rand_elem(&Loc::ALL))),
            };
            g.place_agent(Some(1), Some(1))?;
            Instr::open(d, *debug)
        }
        K::OpenTwoDoors { first, second, strict } => {
            let colors = g.rng.rand_subset(&Color::NAMES_SORTED, 2);
            let (c1, c2) = (first.unwrap_or(colors[0]), second.unwrap_or(colors[1]));
            let d1 = g.add_door(1, 1, Some(2), Some(c1), Some(false)).0;
            let d2 = g.add_door(1, 1, Some(0), Some(c2), Some(false)).0;
            g.place_agent(Some(1), Some(1))?;
            Instr::before(Instr::open(desc_of(g, d1), *strict), Instr::open(desc_of(g, d2), false), false)
        }
        K::OpenDoorsOrder { num_doors, debug } => {
            let colors = g.rng.rand_subset(&Color::NAMES_SORTED, *num_doors);
            let mut doors = Vec::new();
            for &c in &colors {
                doors.push(g.add_door(1, 1, None, Some(c), Some(false)).0);
            }
            g.place_agent(Some(1), Some(1))?;
            let pair = g.rng.rand_subset(&doors, 2);
            let (d1, d2) = (desc_of(g, pair[0]), desc_of(g, pair[1]));
            match g.rng.rand_int(0, 3) {
                0 => Instr::open(d1, *debug),
                1 => Instr::before(Instr::open(d1, *debug), Instr::open(d2, *debug), false),
                _ => Instr::after(Instr::open(d1, *debug), Instr::open(d2, *debug), false),
            }
        }
        K::Pickup | K::UnblockPickup => {
            g.place_agent(None, None)?;
            g.connect_all(&Color::NAMES_SORTED, 5000)?;
            let n = if matches!(kind, K::Pickup) { 18 } else { 20 };
            let objs = g.add_distractors(None, None, n, false)?;
            if matches!(kind, K::Pickup) {
                g.check_objs_reachable()?;
            } else if g.objs_reachable() {
                return Err(GenError::Reject("all objects reachable"));
            }
            let obj = g.rng.rand_elem(&objs);
            Instr::pickup(desc_of(g, obj), false)
        }
        K::PickupDist { debug } => {
            let objs = g.add_distractors(None, None, 5, true)?;
            g.place_agent(Some(0), Some(0))?;
            let obj = g.rng.rand_elem(&objs);
            let (t, c) = (g.grid.obj(obj).kind, g.grid.obj(obj).color);
            #[derive(Clone, Copy, PartialEq)]
            enum By {
                Type,
                Color,
                Both,
            }
            let d = match g.rng.rand_elem(&[By::Type, By::Color, By::Both]) {
                By::Color => ObjDesc::new(None, Some(c), None),
                By::Type => ObjDesc::new(Some(t), None, None),
                By::Both => ObjDesc::new(Some(t), Some(c), None),
            };
            Instr::pickup(d, *debug)
        }
        K::PickupAbove => {
            let (obj, _) = g.add_object(1, 0, None, None)?;
            g.add_door(1, 1, Some(3), None, Some(false));
            g.place_agent(Some(1), Some(1))?;
            g.connect_all(&Color::NAMES_SORTED, 5000)?;
            Instr::pickup(desc_of(g, obj), false)
        }
        K::PutNextLocal { num_objs } => {
            g.place_agent(None, None)?;
            let objs = g.add_distractors(None, None, *num_objs, true)?;
            g.check_objs_reachable()?;
            let pair = g.rng.rand_subset(&objs, 2);
            Instr::put_next(desc_of(g, pair[0]), desc_of(g, pair[1]), false)
        }
        K::PutNext { objs_per_room, start_carrying } => {
            g.place_agent(Some(0), Some(0))?;
            let left = g.add_distractors(Some(0), Some(0), *objs_per_room, true)?;
            let right = g.add_distractors(Some(1), Some(0), *objs_per_room, true)?;
            g.remove_wall(0, 0, 0);
            let mut a = g.rng.rand_elem(&left);
            let mut b = g.rng.rand_elem(&right);
            if g.rng.rand_bool() {
                std::mem::swap(&mut a, &mut b);
            }
            if *start_carrying {
                st.carry_after_reset = Some(a);
            }
            Instr::put_next(desc_of(g, a), desc_of(g, b), false)
        }
        K::UnlockLocal { distractors } => {
            let (door, _) = g.add_door(1, 1, None, None, Some(true));
            let c = g.grid.obj(door).color;
            g.add_object(1, 1, Some(ObjectType::Key), Some(c))?;
            if *distractors {
                g.add_distractors(Some(1), Some(1), 3, true)?;
            }
            g.place_agent(Some(1), Some(1))?;
            Instr::open(desc(ObjectType::Door, None), false)
        }
        K::KeyInBox => {
            let (door, _) = g.add_door(1, 1, None, None, Some(true));
            let key = g.grid.add_object(WorldObj::new(ObjectType::Key, g.grid.obj(door).color));
            let mut bx = WorldObj::new(ObjectType::Box, Color::random(g.rng));
            bx.contains = Some(key);
            g.place_in_room(1, 1, bx)?;
            g.place_agent(Some(1), Some(1))?;
            Instr::open(desc(ObjectType::Door, None), false)
        }
        K::UnlockPickup { distractors } => {
            let (obj, _) = g.add_object(1, 0, Some(ObjectType::Box), None)?;
            let (door, _) = g.add_door(0, 0, Some(0), None, Some(true));
            g.add_object(0, 0, Some(ObjectType::Key), Some(g.grid.obj(door).color))?;
            if *distractors {
                g.add_distractors(None, None, 4, true)?;
            }
            g.place_agent(Some(0), Some(0))?;
            Instr::pickup(desc_of(g, obj), false)
        }
        K::BlockedUnlockPickup => {
            let (obj, _) = g.add_object(1, 0, Some(ObjectType::Box), None)?;
            let (door, pos) = g.add_door(0, 0, Some(0), None, Some(true));
            let color = Color::random(g.rng);
            // Written straight into the grid: no positions, not in the room's objects.
            g.grid.put((pos.0 - 1) as usize, pos.1 as usize, WorldObj::new(ObjectType::Ball, color));
            g.add_object(0, 0, Some(ObjectType::Key), Some(g.grid.obj(door).color))?;
            g.place_agent(Some(0), Some(0))?;
            Instr::pickup(desc(g.grid.obj(obj).kind, None), false)
        }
        K::UnlockToUnlock => {
            let colors = g.rng.rand_subset(&Color::NAMES_SORTED, 2);
            g.add_door(0, 0, Some(0), Some(colors[0]), Some(true));
            g.add_object(2, 0, Some(ObjectType::Key), Some(colors[0]))?;
            g.add_door(1, 0, Some(0), Some(colors[1]), Some(true));
            g.add_object(1, 0, Some(ObjectType::Key), Some(colors[1]))?;
            let (obj, _) = g.add_object(0, 0, Some(ObjectType::Ball), None)?;
            g.place_agent(Some(1), Some(0))?;
            Instr::pickup(desc(g.grid.obj(obj).kind, None), false)
        }
        K::ActionObjDoor => {
            let mut objs = g.add_distractors(Some(1), Some(1), 5, true)?;
            for _ in 0..4 {
                objs.push(g.add_door(1, 1, None, None, Some(false)).0);
            }
            g.place_agent(Some(1), Some(1))?;
            let obj = g.rng.rand_elem(&objs);
            let d = desc_of(g, obj);
            let is_door = g.grid.obj(obj).kind == ObjectType::Door;
            match (is_door, g.rng.rand_bool()) {
                (_, true) => Instr::goto(d),
                (true, false) => Instr::open(d, false),
                (false, false) => Instr::pickup(d, false),
            }
        }
        K::FindObj => {
            // Minigrid draws (row, col) and passes them as (col, row); harmless on square layouts.
            let i = g.rng.rand_int(0, g.num_rows as i64) as usize;
            let j = g.rng.rand_int(0, g.num_cols as i64) as usize;
            let (obj, _) = g.add_object(i, j, None, None)?;
            g.place_agent(Some(1), Some(1))?;
            g.connect_all(&Color::NAMES_SORTED, 5000)?;
            Instr::pickup(desc(g.grid.obj(obj).kind, None), false)
        }
        K::KeyCorridor => {
            for j in 1..g.num_rows {
                g.remove_wall(1, j, 3);
            }
            let r = g.rng.rand_int(0, g.num_rows as i64) as usize;
            let (door, _) = g.add_door(2, r, Some(2), None, Some(true));
            let (obj, _) = g.add_object(2, r, Some(ObjectType::Ball), None)?;
            let kr = g.rng.rand_int(0, g.num_rows as i64) as usize;
            g.add_object(0, kr, Some(ObjectType::Key), Some(g.grid.obj(door).color))?;
            g.place_agent(Some(1), Some(g.num_rows / 2))?;
            g.connect_all(&Color::NAMES_SORTED, 5000)?;
            Instr::pickup(desc(g.grid.obj(obj).kind, None), false)
        }
        K::OneRoom => {
            let (obj, _) = g.add_object(0, 0, Some(ObjectType::Ball), None)?;
            g.place_agent(None, None)?;
            Instr::pickup(desc(g.grid.obj(obj).kind, None), false)
        }
        K::MoveTwoAcross { objs_per_room } => {
            g.place_agent(Some(0), Some(0))?;
            let left = g.add_distractors(Some(0), Some(0), *objs_per_room, true)?;
            let right = g.add_distractors(Some(1), Some(0), *objs_per_room, true)?;
            g.remove_wall(0, 0, 0);
            let l = g.rng.rand_subset(&left, 2);
            let r = g.rng.rand_subset(&right, 2);
            let (a, b, c, d) = (l[0], r[0], r[1], l[1]);
            Instr::before(
                Instr::put_next(desc_of(g, a), desc_of(g, b), false),
                Instr::put_next(desc_of(g, c), desc_of(g, d), false),
                false,
            )
        }
        K::LevelGen(p) => levelgen_mission(g, p, st)?,
        K::PutNextMaze => {
            g.place_agent(None, None)?;
            g.connect_all(&Color::NAMES_SORTED, 5000)?;
            let objs = g.add_distractors(None, None, 18, false)?;
            g.check_objs_reachable()?;
            let pair = g.rng.rand_subset(&objs, 2);
            Instr::put_next(desc_of(g, pair[0]), desc_of(g, pair[1]), false)
        }
        K::CustomGoToObj { obj_type, only_one, num_dists } => {
            g.place_agent(None, None)?;
            let goal_type = obj_type.unwrap_or_else(|| g.rng.rand_elem(&THESIS_TYPES));
            let n = num_dists.unwrap_or_else(|| g.rng.rand_int(0, 8) as usize);
            let drawn = g.rng.rand_elem(&THESIS_COLORS);
            let goal_color = g.confound.fix_color(goal_type, drawn, &THESIS_COLORS, g.rng);
            g.add_object(0, 0, Some(goal_type), Some(goal_color))?;
            let types: Vec<ObjectType> =
                THESIS_TYPES.iter().copied().filter(|&t| !(*only_one && t == goal_type)).collect();
            for _ in 0..n {
                let t = g.rng.rand_elem(&types);
                let drawn = g.rng.rand_elem(&THESIS_COLORS);
                let c = g.confound.fix_color(t, drawn, &THESIS_COLORS, g.rng);
                g.add_object(0, 0, Some(t), Some(c))?;
            }
            g.check_objs_reachable()?;
            Instr::goto(ObjDesc::new(Some(goal_type), None, None))
        }
        K::CustomGoToColor { obj_color, only_one, num_dists } => {
            g.place_agent(None, None)?;
            let goal_color = obj_color.unwrap_or_else(|| g.rng.rand_elem(&THESIS_COLORS));
            let n = num_dists.unwrap_or_else(|| g.rng.rand_int(0, 8) as usize);
            let drawn = g.rng.rand_elem(&THESIS_TYPES);
            let goal_type = g.confound.fix_type(goal_color, drawn, &THESIS_TYPES, g.rng);
            g.add_object(0, 0, Some(goal_type), Some(goal_color))?;
            let colors: Vec<Color> =
                THESIS_COLORS.iter().copied().filter(|&c| !(*only_one && c == goal_color)).collect();
            for _ in 0..n {
                let c = g.rng.rand_elem(&colors);
                let drawn = g.rng.rand_elem(&THESIS_TYPES);
                let t = g.confound.fix_type(c, drawn, &THESIS_TYPES, g.rng);
                g.add_object(0, 0, Some(t), Some(c))?;
            }
            g.check_objs_reachable()?;
            Instr::goto(ObjDesc::new(None, Some(goal_color), None))
        }
    })
}

fn levelgen_mission(g: &mut Gen<'_>, p: &LevelGenParams, st: &mut PersistentState) -> GenResult<Instr> {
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
