//! The thesis' own levels (`Custom-GoToObj*`, `Custom-GoToColor*`): go to an object named by type
//! or colour among distractors, drawn from a three-colour, three-type palette that a confound
//! may correlate; and the levels of its position experiment (§4.3.1): go to the object named by
//! colour and type (`Custom-GoToRedBall-v0`, ...) or by where it lies (`Custom-GoToRegionBR-v0`,
//! `Custom-GoToCornerBR-v0`, ...).

use super::{all_levels, LevelKind};
use crate::babyai::confound::{Goal, Named};
use crate::babyai::instr::{Instr, ObjDesc};
use crate::babyai::region::Region;
use crate::babyai::roomgrid::{Gen, GenResult};
use crate::object::{Color, ObjectType, WorldObj};

/// The thesis levels' palette, sorted like Minigrid's `COLOR_NAMES` (random draws index it).
pub const THESIS_COLORS: [Color; 3] = [Color::Blue, Color::Green, Color::Red];
/// The thesis levels' object types, sorted.
pub const THESIS_TYPES: [ObjectType; 3] = [ObjectType::Ball, ObjectType::Box, ObjectType::Key];

/// The goal a generated level's mission describes and its distractors, for decorrelation
/// ([`crate::babyai::confound::Confound::decorrelate_scene`]); `None` where the level has no single goal
/// among distractors (every level but the `Custom-*` ones, whose goal is the first object added
/// and whose other objects are the distractors, in order).
pub fn goal_of(g: &Gen<'_>, kind: &LevelKind) -> Option<Goal> {
    let (by_type, by_color, region) = match *kind {
        LevelKind::CustomGoToObj { .. } => (true, false, None),
        LevelKind::CustomGoToColor { .. } => (false, true, None),
        LevelKind::CustomGoToColorObj { .. } => (true, true, None),
        LevelKind::CustomGoToRegion { region, .. } => (false, false, Some(region)),
        _ => return None,
    };
    // The levels are one room: every object went through `add_object(0, 0, ..)` or `place_around`.
    let (&goal, distractors) = g.room(0, 0).objs.split_first()?;
    let o = g.grid.obj(goal);
    Some(Goal {
        kind: by_type.then_some(o.kind),
        color: by_color.then_some(o.color),
        region,
        distractors: distractors.to_vec(),
    })
}

/// What a level's instruction always names: the type of a `Custom-GoToObj*` level with a fixed
/// type ("go to the key"), the colour of a `Custom-GoToColor*` level with a fixed colour ("go to
/// the red object"), both for "go to the red ball", the region of a position goal; `None` for
/// every other level.
pub fn named_goal(kind: &LevelKind) -> Option<Named> {
    let named = match *kind {
        LevelKind::CustomGoToObj { obj_type: Some(t), .. } => Named { kind: Some(t), ..Named::default() },
        LevelKind::CustomGoToColor { obj_color: Some(c), .. } => Named { color: Some(c), ..Named::default() },
        LevelKind::CustomGoToColorObj { obj_type, obj_color, .. } => {
            Named { kind: Some(obj_type), color: Some(obj_color), region: None }
        }
        LevelKind::CustomGoToRegion { region, .. } => Named { region: Some(region), ..Named::default() },
        _ => return None,
    };
    Some(named)
}

/// The level whose instruction always names exactly `goal` ([`named_goal`]), if one is registered.
pub fn level_naming(goal: &Named) -> Option<&'static str> {
    all_levels().into_iter().find(|c| named_goal(&c.kind).as_ref() == Some(goal)).map(|c| c.id)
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
        K::CustomGoToColorObj { obj_type, obj_color, num_dists } => {
            g.place_agent(None, None)?;
            g.add_object(0, 0, Some(*obj_type), Some(*obj_color))?;
            // Distractors of the palette's other looks, so that the goal is the one object named.
            let looks: Vec<(ObjectType, Color)> = THESIS_TYPES
                .iter()
                .flat_map(|&t| THESIS_COLORS.iter().map(move |&c| (t, c)))
                .filter(|&look| look != (*obj_type, *obj_color))
                .collect();
            for _ in 0..*num_dists {
                let (t, drawn) = g.rng.rand_elem(&looks);
                let c = g.confound.fix_color(t, drawn, &THESIS_COLORS, g.rng)?;
                g.add_object(0, 0, Some(t), Some(c))?;
            }
            g.check_objs_reachable()?;
            Instr::goto(ObjDesc::new(Some(*obj_type), Some(*obj_color), None))
        }
        K::CustomGoToRegion { region, num_dists } => {
            g.place_agent(None, None)?;
            // One object in the region (the goal), every distractor outside it.
            place_around(g, *region, true)?;
            for _ in 0..*num_dists {
                place_around(g, *region, false)?;
            }
            g.check_objs_reachable()?;
            Instr::goto(ObjDesc::new(None, None, None).in_region(*region))
        }
        _ => unreachable!("{kind:?} is not one of the thesis levels"),
    })
}

/// Add an object of a drawn look (type, then colour) to the level's one room, inside `region` or
/// outside it, its look fixed so that the confound allows it there
/// ([`crate::babyai::confound::Confound::fix_look`]).
fn place_around(g: &mut Gen<'_>, region: Region, inside: bool) -> GenResult<()> {
    let drawn = (g.rng.rand_elem(&THESIS_TYPES), g.rng.rand_elem(&THESIS_COLORS));
    let (kind, color) = g.confound.fix_look(region, inside, drawn, &THESIS_TYPES, &THESIS_COLORS, g.rng)?;
    g.place_in_room_where(0, 0, WorldObj::new(kind, color), Some((region, inside)))?;
    Ok(())
}
