//! The pick-up levels (Minigrid's `minigrid/envs/babyai/pickup.py`).

use super::{desc_of, LevelKind};
use crate::babyai::instr::{Instr, ObjDesc};
use crate::babyai::roomgrid::{Gen, GenError, GenResult};
use crate::object::Color;

/// Minigrid's `gen_mission` of the pick-up levels.
pub(super) fn gen_mission(g: &mut Gen<'_>, kind: &LevelKind) -> GenResult<Instr> {
    use LevelKind as K;
    Ok(match kind {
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
        _ => unreachable!("{kind:?} is not one of the pick-up levels"),
    })
}
