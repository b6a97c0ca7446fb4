//! Every registered BabyAI level (Minigrid 3.1 ids and parameters) as data, and the mission
//! generators that build them, each in Minigrid's exact RNG order, split by family as Minigrid's
//! `minigrid/envs/babyai/` splits them: `registry` (ids, layouts, parameters) and the generators
//! of `goto`, `open`, `pickup`, `putnext`, `unlock`, `other`, `levelgen` (LevelGen,
//! the synth levels, `validate_instrs`) and `thesis` (the `Custom-*` levels).

mod goto;
mod levelgen;
mod open;
mod other;
mod pickup;
mod putnext;
mod registry;
mod thesis;
mod unlock;

pub use levelgen::{validate_instrs, ActionKind, InstrKind, LevelGenParams};
pub use registry::{all_levels, level_config, level_ids, LevelConfig, LevelKind, Origin, SelectBy};
pub use thesis::{goal_of, level_naming, named_goal, THESIS_COLORS, THESIS_TYPES};

use super::instr::{Instr, ObjDesc, Scene};
use super::roomgrid::{Gen, GenResult};
use crate::object::{Color, ObjId, ObjectType};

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

/// Minigrid's `gen_mission` for `kind`: fills the world and returns the instruction.
pub fn gen_mission(g: &mut Gen<'_>, kind: &LevelKind, st: &mut PersistentState) -> GenResult<Instr> {
    use LevelKind as K;
    st.locked_room_fresh = false;
    st.carry_after_reset = None;
    match kind {
        K::GoToRedBallGrey { .. }
        | K::GoToRedBall { .. }
        | K::GoToObj
        | K::GoToLocal { .. }
        | K::GoTo { .. }
        | K::GoToRedBlueBall { .. }
        | K::GoToDoor
        | K::GoToObjDoor => goto::gen_mission(g, kind),
        K::Open | K::OpenRedDoor | K::OpenDoor { .. } | K::OpenTwoDoors { .. } | K::OpenDoorsOrder { .. } => {
            open::gen_mission(g, kind)
        }
        K::Pickup | K::UnblockPickup | K::PickupDist { .. } | K::PickupAbove => pickup::gen_mission(g, kind),
        K::PutNextLocal { .. } | K::PutNext { .. } | K::PutNextMaze => putnext::gen_mission(g, kind, st),
        K::GoToImpUnlock
        | K::Unlock
        | K::UnlockLocal { .. }
        | K::KeyInBox
        | K::UnlockPickup { .. }
        | K::BlockedUnlockPickup
        | K::UnlockToUnlock => unlock::gen_mission(g, kind),
        K::ActionObjDoor | K::FindObj | K::KeyCorridor | K::OneRoom | K::MoveTwoAcross { .. } => {
            other::gen_mission(g, kind)
        }
        K::LevelGen(p) => levelgen::gen_mission(g, p, st),
        K::CustomGoToObj { .. }
        | K::CustomGoToColor { .. }
        | K::CustomGoToColorObj { .. }
        | K::CustomGoToRegion { .. } => thesis::gen_mission(g, kind),
    }
}
