//! The thesis' own levels (`Custom-GoToObj*`, `Custom-GoToColor*`): go to an object named by type
//! or colour among distractors, drawn from a three-colour, three-type palette that a confound
//! may correlate.

use super::{all_levels, LevelKind};
use crate::babyai::confound::{Attribute, Goal};
use crate::babyai::instr::{Instr, ObjDesc};
use crate::babyai::roomgrid::{Gen, GenResult};
use crate::object::{Color, ObjectType};

/// The thesis levels' palette, sorted like Minigrid's `COLOR_NAMES` (random draws index it).
pub const THESIS_COLORS: [Color; 3] = [Color::Blue, Color::Green, Color::Red];
/// The thesis levels' object types, sorted.
pub const THESIS_TYPES: [ObjectType; 3] = [ObjectType::Ball, ObjectType::Box, ObjectType::Key];

/// The goal a generated level's mission describes and its distractors, for decorrelation
/// ([`crate::babyai::confound::Confound::decorrelate_scene`]); `None` where the level has no single goal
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

/// The one attribute value a level's instruction always names: the type of a `Custom-GoToObj*`
/// level with a fixed type ("go to the key"), the colour of a `Custom-GoToColor*` level with a fixed
/// colour ("go to the red object"); `None` for every other level.
pub fn named_goal(kind: &LevelKind) -> Option<Attribute> {
    match *kind {
        LevelKind::CustomGoToObj { obj_type: Some(t), .. } => Some(Attribute::Type(t)),
        LevelKind::CustomGoToColor { obj_color: Some(c), .. } => Some(Attribute::Color(c)),
        _ => None,
    }
}

/// The level whose instruction always names `goal` ([`named_goal`]), if one is registered.
pub fn level_naming(goal: Attribute) -> Option<&'static str> {
    all_levels().into_iter().find(|c| named_goal(&c.kind) == Some(goal)).map(|c| c.id)
}

/// `gen_mission` of the thesis levels.
pub(super) fn gen_mission(g: &mut Gen<'_>, kind: &LevelKind) -> GenResult<Instr> {
    use LevelKind as K;
    Ok(match kind {
        K::CustomGoToObj { obj_type, only_one, num_dists } => {
            g.place_agent(None, None)?;
            let goal_type = obj_type.unwrap_or_else(|| g.rng.rand_elem(&THESIS_TYPES));
            let n = num_dists.unwrap_or_else(|| g.rng.rand_int(0, 8) as usize);
            let drawn = g.rng.rand_elem(&THESIS_COLORS);
            let goal_color = g.confound.fix_color(goal_type, drawn, &THESIS_COLORS, g.rng)?;
            g.add_object(0, 0, Some(goal_type), Some(goal_color))?;
            let types: Vec<ObjectType> =
                THESIS_TYPES.iter().copied().filter(|&t| !(*only_one && t == goal_type)).collect();
            for _ in 0..n {
                let t = g.rng.rand_elem(&types);
                let drawn = g.rng.rand_elem(&THESIS_COLORS);
                let c = g.confound.fix_color(t, drawn, &THESIS_COLORS, g.rng)?;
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
            let goal_type = g.confound.fix_type(goal_color, drawn, &THESIS_TYPES, g.rng)?;
            g.add_object(0, 0, Some(goal_type), Some(goal_color))?;
            let colors: Vec<Color> =
                THESIS_COLORS.iter().copied().filter(|&c| !(*only_one && c == goal_color)).collect();
            for _ in 0..n {
                let c = g.rng.rand_elem(&colors);
                let drawn = g.rng.rand_elem(&THESIS_TYPES);
                let t = g.confound.fix_type(c, drawn, &THESIS_TYPES, g.rng)?;
                g.add_object(0, 0, Some(t), Some(c))?;
            }
            g.check_objs_reachable()?;
            Instr::goto(ObjDesc::new(None, Some(goal_color), None))
        }
        _ => unreachable!("{kind:?} is not one of the thesis levels"),
    })
}
