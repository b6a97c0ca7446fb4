//! The levels of Minigrid's `minigrid/envs/babyai/other.py`: ActionObjDoor, FindObj, KeyCorridor,
//! OneRoom, MoveTwoAcross.

use super::{desc, desc_of, LevelKind};
use crate::babyai::instr::Instr;
use crate::babyai::roomgrid::{Gen, GenResult};
use crate::object::{Color, ObjectType};

/// Minigrid's `gen_mission` of the other levels.
pub(super) fn gen_mission(g: &mut Gen<'_>, kind: &LevelKind) -> GenResult<Instr> {
    use LevelKind as K;
    Ok(match kind {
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
        _ => unreachable!("{kind:?} is not one of the other levels"),
    })
}
