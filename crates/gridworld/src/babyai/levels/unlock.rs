//! The unlock levels (Minigrid's `minigrid/envs/babyai/unlock.py`), and GoToImpUnlock, whose
//! generator is Unlock's up to its last step.

use super::{desc, desc_of, LevelKind};
use crate::babyai::instr::Instr;
use crate::babyai::roomgrid::{Gen, GenResult};
use crate::object::{Color, ObjectType, WorldObj};

/// Minigrid's `gen_mission` of the unlock levels.
pub(super) fn gen_mission(g: &mut Gen<'_>, kind: &LevelKind) -> GenResult<Instr> {
    use LevelKind as K;
    Ok(match kind {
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
        _ => unreachable!("{kind:?} is not one of the unlock levels"),
    })
}
