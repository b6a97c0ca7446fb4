//! The go-to levels (Minigrid's `minigrid/envs/babyai/goto.py`; GoToImpUnlock shares Unlock's
//! generator, in `unlock`).

use super::{desc, desc_of, LevelKind};
use crate::babyai::instr::Instr;
use crate::babyai::roomgrid::{Gen, GenError, GenResult};
use crate::object::{Color, ObjectType};

/// Minigrid's `gen_mission` of the go-to levels.
pub(super) fn gen_mission(g: &mut Gen<'_>, kind: &LevelKind) -> GenResult<Instr> {
    use LevelKind as K;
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
        _ => unreachable!("{kind:?} is not one of the go-to levels"),
    })
}
