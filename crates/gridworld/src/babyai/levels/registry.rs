//! Every registered BabyAI level as data: its id (Minigrid 3.1's, babyai's, the thesis'), layout,
//! step limit and generator parameters, in Minigrid's registration order.

use super::levelgen::{ActionKind, InstrKind, LevelGenParams};
use crate::babyai::region::Region;
use crate::object::{Color, ObjectType};

/// Which generator a level runs, with its parameters (Minigrid's class of the same name and its
/// constructor arguments, unless said otherwise).
#[derive(Clone, Debug, PartialEq)]
pub enum LevelKind {
    /// Go to the red ball; the distractors are grey.
    GoToRedBallGrey {
        /// Distractors.
        num_dists: usize,
    },
    /// Go to the red ball among distractors.
    GoToRedBall {
        /// Distractors.
        num_dists: usize,
    },
    /// Go to the one object in the room.
    GoToObj,
    /// Go to an object among distractors in one room.
    GoToLocal {
        /// Distractors.
        num_dists: usize,
    },
    /// Go to an object anywhere in a maze of rooms.
    GoTo {
        /// Distractors.
        num_dists: usize,
        /// Whether every door starts open.
        doors_open: bool,
    },
    /// Go to an object behind a locked door whose key lies elsewhere.
    GoToImpUnlock,
    /// Go to the red or the blue ball among distractors.
    GoToRedBlueBall {
        /// Distractors.
        num_dists: usize,
    },
    /// Go to one of four doors.
    GoToDoor,
    /// Go to an object or one of four doors.
    GoToObjDoor,
    /// Open a door anywhere in a maze of rooms.
    Open,
    /// Open the red door.
    OpenRedDoor,
    /// Open one of four doors, named by colour or location.
    OpenDoor {
        /// Minigrid's `debug`: fail on opening a wrong door.
        debug: bool,
        /// How the door is described (none: drawn).
        select_by: Option<SelectBy>,
    },
    /// Open two doors in order.
    OpenTwoDoors {
        /// Colour of the first door (none: drawn).
        first: Option<Color>,
        /// Colour of the second door (none: drawn).
        second: Option<Color>,
        /// Fail on opening the second door first.
        strict: bool,
    },
    /// Open one or two of several doors, in the order the mission says.
    OpenDoorsOrder {
        /// Doors in the room.
        num_doors: usize,
        /// Minigrid's `debug`: fail on a wrong door.
        debug: bool,
    },
    /// Pick up an object anywhere in a maze of rooms.
    Pickup,
    /// Pick up an object where some object blocks the way.
    UnblockPickup,
    /// Pick up an object described by type, colour or both.
    PickupDist {
        /// Minigrid's `debug`: fail on picking up a wrong object.
        debug: bool,
    },
    /// Pick up an object in the room above.
    PickupAbove,
    /// Put an object next to another in one room.
    PutNextLocal {
        /// Objects in the room.
        num_objs: usize,
    },
    /// Put an object of one room next to an object of the other.
    PutNext {
        /// Objects in each room.
        objs_per_room: usize,
        /// Whether the agent starts carrying the object to move.
        start_carrying: bool,
    },
    /// Open a locked door whose key lies in another room.
    Unlock,
    /// Open a locked door whose key lies in the same room.
    UnlockLocal {
        /// Whether there are distractors.
        distractors: bool,
    },
    /// Open a locked door whose key is inside a box.
    KeyInBox,
    /// Pick up a box behind a locked door.
    UnlockPickup {
        /// Whether there are distractors.
        distractors: bool,
    },
    /// Pick up a box behind a locked door that a ball blocks.
    BlockedUnlockPickup,
    /// Unlock a door with a key found behind another locked door, then pick up a ball.
    UnlockToUnlock,
    /// Go to, open or pick up an object or a door.
    ActionObjDoor,
    /// Pick up an object in a random room.
    FindObj,
    /// Pick up a ball behind a locked door off a corridor.
    KeyCorridor,
    /// Pick up the ball in one room.
    OneRoom,
    /// Two put-next instructions across two rooms, in order.
    MoveTwoAcross {
        /// Objects in each room.
        objs_per_room: usize,
    },
    /// LevelGen: random instructions over random rooms.
    LevelGen(LevelGenParams),
    /// babyai's ICLR-19 `PutNext` (3x3 maze), which Minigrid never ported.
    PutNextMaze,
    /// Thesis: "go to the {type}" among `num_dists` distractors (red/green/blue palette).
    CustomGoToObj {
        /// The goal's type (none: drawn).
        obj_type: Option<ObjectType>,
        /// Whether the goal's type is the only one of its kind.
        only_one: bool,
        /// Distractors (none: drawn from 0..8).
        num_dists: Option<usize>,
    },
    /// Thesis: "go to the {colour} object" among `num_dists` distractors.
    CustomGoToColor {
        /// The goal's colour (none: drawn).
        obj_color: Option<Color>,
        /// Whether the goal's colour is the only one of its kind.
        only_one: bool,
        /// Distractors (none: drawn from 0..8).
        num_dists: Option<usize>,
    },
    /// Thesis §4.3.1's first mixture: "go to the {colour} {type}" among `num_dists` distractors
    /// of the palette's other looks.
    CustomGoToColorObj {
        /// The goal's type.
        obj_type: ObjectType,
        /// The goal's colour.
        obj_color: Color,
        /// Distractors.
        num_dists: usize,
    },
    /// A position goal: "go to the object in the bottom right", one object in the region and
    /// `num_dists` distractors outside it.
    CustomGoToRegion {
        /// Where the goal lies.
        region: Region,
        /// Distractors.
        num_dists: usize,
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
    // Go to the {colour} {type} (thesis §4.3.1), then position goals (quadrants and corners).
    let color_obj = |t, c| K::CustomGoToColorObj { obj_type: t, obj_color: c, num_dists: 3 };
    for (id, t, c) in [
        ("Custom-GoToRedBall-v0", ObjectType::Ball, Color::Red),
        ("Custom-GoToRedBox-v0", ObjectType::Box, Color::Red),
        ("Custom-GoToRedKey-v0", ObjectType::Key, Color::Red),
        ("Custom-GoToGreenBall-v0", ObjectType::Ball, Color::Green),
        ("Custom-GoToGreenBox-v0", ObjectType::Box, Color::Green),
        ("Custom-GoToGreenKey-v0", ObjectType::Key, Color::Green),
        ("Custom-GoToBlueBall-v0", ObjectType::Ball, Color::Blue),
        ("Custom-GoToBlueBox-v0", ObjectType::Box, Color::Blue),
        ("Custom-GoToBlueKey-v0", ObjectType::Key, Color::Blue),
    ] {
        add(id, 8, 1, 1, None, color_obj(t, c));
    }
    let region = |r: &str| K::CustomGoToRegion { region: r.parse().expect("a region name"), num_dists: 3 };
    for (id, r) in [
        ("Custom-GoToRegionTL-v0", "top-left"),
        ("Custom-GoToRegionTR-v0", "top-right"),
        ("Custom-GoToRegionBL-v0", "bottom-left"),
        ("Custom-GoToRegionBR-v0", "bottom-right"),
        ("Custom-GoToCornerTL-v0", "top-left-corner"),
        ("Custom-GoToCornerTR-v0", "top-right-corner"),
        ("Custom-GoToCornerBL-v0", "bottom-left-corner"),
        ("Custom-GoToCornerBR-v0", "bottom-right-corner"),
    ] {
        add(id, 8, 1, 1, None, region(r));
    }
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
