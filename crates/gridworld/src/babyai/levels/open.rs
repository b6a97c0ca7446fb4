//! The door-opening levels (Minigrid's `minigrid/envs/babyai/open.py`).

use super::{desc, desc_of, LevelKind, SelectBy};
use crate::babyai::instr::{Instr, Loc, ObjDesc};
use crate::babyai::roomgrid::{DoorSlot, Gen, GenResult};
use crate::object::{Color, ObjectType};

/// Minigrid's `gen_mission` of the open levels.
pub(super) fn gen_mission(g: &mut Gen<'_>, kind: &LevelKind) -> GenResult<Instr> {
    use LevelKind as K;
    Ok(match kind {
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
        _ => unreachable!("{kind:?} is not one of the open levels"),
    })
}
