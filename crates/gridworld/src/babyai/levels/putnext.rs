//! The put-next levels (Minigrid's `minigrid/envs/babyai/putnext.py`, and babyai's ICLR-19
//! `PutNext` maze, which Minigrid never ported).

use super::{desc_of, LevelKind, PersistentState};
use crate::babyai::instr::Instr;
use crate::babyai::roomgrid::{Gen, GenResult};
use crate::object::Color;

/// Minigrid's `gen_mission` of the put-next levels.
pub(super) fn gen_mission(g: &mut Gen<'_>, kind: &LevelKind, st: &mut PersistentState) -> GenResult<Instr> {
    use LevelKind as K;
    Ok(match kind {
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
        K::PutNextMaze => {
            g.place_agent(None, None)?;
            g.connect_all(&Color::NAMES_SORTED, 5000)?;
            let objs = g.add_distractors(None, None, 18, false)?;
            g.check_objs_reachable()?;
            let pair = g.rng.rand_subset(&objs, 2);
            Instr::put_next(desc_of(g, pair[0]), desc_of(g, pair[1]), false)
        }
        _ => unreachable!("{kind:?} is not one of the put-next levels"),
    })
}
