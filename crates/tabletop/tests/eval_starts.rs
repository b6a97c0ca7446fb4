//! CALVIN's evaluation starts: the fixture (`tests/data/`, from `nlgoals.eval.chains`) against the
//! Rust enumeration of the 192 symbolic states, and the sampler of layouts like CALVIN's that
//! play uses.

use std::collections::HashSet;
use tabletop::eval_starts::{
    parse_chains, parse_starts, sample_eval_start, sample_scene_obs, symbolic_start_states, BlockPlace,
    SLIDER_LEFT_SPOT, SLIDER_RIGHT_SPOT, TABLE_SPOTS, YAW_RANGE,
};
use tabletop::scene::Block;
use tabletop::TabletopEnv;

const STARTS: &str = include_str!("data/calvin_eval_starts.csv");
const CHAINS: &str = include_str!("data/calvin_eval_chains.csv");

#[test]
fn the_fixture_holds_calvins_192_starts_and_1000_chains() {
    let starts = parse_starts(STARTS).unwrap();
    let chains = parse_chains(CHAINS).unwrap();
    assert_eq!(starts.len(), 192);
    assert_eq!(chains.len(), 1000);
    // The symbolic states in CALVIN's order are the Rust enumeration's.
    let states = symbolic_start_states();
    assert_eq!(starts.iter().map(|s| s.state).collect::<Vec<_>>(), states);
    assert_eq!(states.iter().collect::<HashSet<_>>().len(), 192);
    // np.array_split(1000 chains, 192 states): 40 states get 6, the rest 5.
    let mut per_start = [0usize; 192];
    for c in &chains {
        per_start[c.start] += 1;
    }
    assert_eq!(per_start.iter().filter(|&&n| n == 6).count(), 40);
    assert_eq!(per_start.iter().filter(|&&n| n == 5).count(), 152);
    // The first chain is CALVIN's.
    let names: Vec<_> = chains[0].tasks.iter().map(|t| t.name()).collect();
    assert_eq!(chains[0].start, 190);
    assert_eq!(
        names,
        [
            "rotate_blue_block_right",
            "move_slider_right",
            "lift_red_block_slider",
            "place_in_slider",
            "turn_off_lightbulb"
        ]
    );
    // The arm starts at rest, as the env's own reset puts it (there the motors hold it against
    // gravity after reset's physics step, a few 1e-5 rad off q0).
    let rest = TabletopEnv::new().observation().robot_obs;
    for s in &starts {
        assert!(s.robot_obs.iter().zip(&rest).enumerate().all(|(i, (a, b))| i == 6 || (a - b).abs() < 1e-4));
    }
}

#[test]
fn the_sampler_lays_each_state_out_as_calvin_does() {
    let starts = parse_starts(STARTS).unwrap();
    let mut rng = nprandom::NpRandom::from_seed(7);
    let near = |a: &[f64], b: &[f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9);
    for s in &starts {
        let scene = sample_scene_obs(&s.state, &mut rng);
        // Mechanisms and lights exactly CALVIN's; blocks on the same spots (the table spots'
        // order and the yaws are drawn differently), upright, yaw in π/2 ± π/8.
        assert_eq!(scene[..6], s.scene_obs[..6], "{:?}", s.state);
        let table: Vec<usize> = Block::ALL
            .iter()
            .filter(|b| s.state.blocks[b.index()] == BlockPlace::Table)
            .map(|b| b.index())
            .collect();
        for b in Block::ALL {
            let k = 6 + 6 * b.index();
            let (ours, theirs) = (&scene[k..k + 6], &s.scene_obs[k..k + 6]);
            match s.state.blocks[b.index()] {
                BlockPlace::SliderLeft => {
                    assert!(near(&ours[..3], &SLIDER_LEFT_SPOT) && near(&theirs[..3], &SLIDER_LEFT_SPOT))
                }
                BlockPlace::SliderRight => {
                    assert!(near(&ours[..3], &SLIDER_RIGHT_SPOT) && near(&theirs[..3], &SLIDER_RIGHT_SPOT))
                }
                BlockPlace::Table => {
                    assert!(TABLE_SPOTS.iter().any(|p| near(&ours[..3], p)));
                    assert!(TABLE_SPOTS.iter().any(|p| near(&theirs[..3], p)));
                }
            }
            assert_eq!((ours[3], ours[4]), (0.0, 0.0));
            assert!((YAW_RANGE[0]..=YAW_RANGE[1]).contains(&ours[5]));
        }
        // Two blocks on the table take the two spots.
        if table.len() == 2 {
            let (a, b) = (6 + 6 * table[0], 6 + 6 * table[1]);
            assert_ne!(scene[a], scene[b]);
        }
    }
}

#[test]
fn sampled_eval_starts_cover_all_192_layouts_and_both_spot_orders() {
    let mut rng = nprandom::NpRandom::from_seed(2024);
    let mut seen = HashSet::new();
    let mut red_spots = HashSet::new();
    for _ in 0..3000 {
        let (i, scene) = sample_eval_start(&mut rng);
        seen.insert(i);
        if symbolic_start_states()[i].blocks[0] == BlockPlace::Table {
            red_spots.insert((scene[6] * 100.0).round() as i64);
        }
    }
    assert_eq!(seen.len(), 192);
    assert_eq!(red_spots, HashSet::from([5, 23]));
}
