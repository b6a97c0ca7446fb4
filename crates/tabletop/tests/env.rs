//! The environment layer: CALVIN's action scaling, sampling resets (valid, deterministic), resets
//! from state vectors, and clear errors for bad input.

use tabletop::env::{Action, TabletopEnv, TabletopError, MAX_REL_POS};
use tabletop::panda::Q0;
use tabletop::scene::{Block, SURFACES};

/// Step `action`, then hold (zero relative motion, same gripper) until the arm's position motors
/// have caught up with the target: CALVIN's arm lags its target by about half the error per step.
fn step_and_settle(env: &mut TabletopEnv, action: [f64; 7]) -> [f64; 15] {
    env.step(&Action::Relative(action)).unwrap();
    let hold = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, action[6]];
    for _ in 0..15 {
        env.step(&Action::Relative(hold)).unwrap();
    }
    env.observation().robot_obs
}

#[test]
fn a_unit_relative_action_moves_the_target_two_centimetres_and_the_tcp_follows() {
    let mut env = TabletopEnv::new();
    let before = env.observation().robot_obs;
    for axis in 0..3 {
        let mut a = [0.0; 7];
        a[axis] = 1.0;
        a[6] = 1.0;
        let start = env.observation().robot_obs;
        // One step covers part of the way (the motors lag, as PyBullet's do)...
        let first = env.step(&Action::Relative(a)).unwrap().robot_obs;
        let moved = first[axis] - start[axis];
        assert!(
            moved > 0.3 * MAX_REL_POS && moved < 0.9 * MAX_REL_POS,
            "axis {axis}: {moved} after one step"
        );
        // ...and holding brings the TCP to the target, 2 cm on.
        let mut hold = [0.0; 7];
        hold[6] = 1.0;
        for _ in 0..15 {
            env.step(&Action::Relative(hold)).unwrap();
        }
        let after = env.observation().robot_obs;
        for k in 0..3 {
            let want = if k == axis { MAX_REL_POS } else { 0.0 };
            assert!(
                (after[k] - start[k] - want).abs() < 1e-3,
                "axis {axis}: {:?} -> {:?}",
                &start[..3],
                &after[..3]
            );
        }
    }
    // The orientation target is kept.
    let after = env.observation().robot_obs;
    assert!((after[5] - before[5]).abs() < 2e-3);
    // A yaw action turns the target by 0.05 rad.
    let after_yaw = step_and_settle(&mut env, [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0]);
    assert!((after_yaw[5] - after[5] - 0.05).abs() < 2e-3, "{} -> {}", after[5], after_yaw[5]);
}

#[test]
fn joint_actions_skip_ik() {
    let mut env = TabletopEnv::new();
    let mut a = [0.0; 8];
    a[..7].copy_from_slice(&Q0);
    a[0] += 0.05;
    a[7] = -1.0;
    let obs = env.step(&Action::JointAbsolute(a)).unwrap().robot_obs;
    assert_eq!(env.world().joint_targets()[0], a[0], "the motors aim at the joints given");
    assert!(obs[14] == -1.0);
    for _ in 0..10 {
        env.step(&Action::JointAbsolute(a)).unwrap();
    }
    let obs = env.observation().robot_obs;
    assert!((obs[7] - a[0]).abs() < 1e-3, "{} vs {}", obs[7], a[0]);
    // Relative joint actions add to the measured joints (CALVIN's `joint_rel`).
    let q1 = obs[8];
    env.step(&Action::JointRelative([0.0, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])).unwrap();
    assert!((env.world().joint_targets()[1] - q1 - 0.01).abs() < 1e-12);
}

#[test]
fn joint_actions_reach_the_motors_unclipped_as_calvins_do() {
    // Joint 4's upper limit is -0.0698 rad. CALVIN hands a joint action to its position motors
    // as given, and PyBullet drives the joint past the URDF limit (-0.015 after 35 steps toward
    // 0.5 from the neutral pose, measured with calvin_env); IK solutions stay clipped.
    let mut env = TabletopEnv::new();
    let mut a = [0.0; 8];
    a[..7].copy_from_slice(&Q0);
    a[3] = 0.5;
    a[7] = 1.0;
    for _ in 0..35 {
        env.step(&Action::JointAbsolute(a)).unwrap();
    }
    assert_eq!(env.world().joint_targets()[3], 0.5);
    let q4 = env.observation().robot_obs[10];
    assert!(q4 > -0.0698 && (q4 - -0.0148).abs() < 0.01, "joint 4 at {q4}");
}

#[test]
fn sampled_starts_are_valid_and_reproducible() {
    let mut env = TabletopEnv::new();
    let mut seen_surfaces = std::collections::HashSet::new();
    for seed in 0..12u64 {
        let obs = env.reset(seed).unwrap();
        let info = env.scene_info();
        for b in Block::ALL {
            let k = 6 + 6 * b.index();
            let (x, y, z) = (obs.scene_obs[k], obs.scene_obs[k + 1], obs.scene_obs[k + 2]);
            let surface = SURFACES.iter().position(|s| {
                (s.x[0] - 0.01..=s.x[1] + 0.01).contains(&x) && (s.y[0] - 0.01..=s.y[1] + 0.01).contains(&y)
            });
            assert!(surface.is_some(), "seed {seed}: {b:?} at ({x}, {y}) is on no surface");
            seen_surfaces.insert(surface);
            assert!((z - 0.46).abs() < 3e-3, "seed {seed}: {b:?} z {z}");
            assert!(info.block(b).contacts.bodies().blocks().is_empty(), "seed {seed}: blocks touch");
        }
        assert!(obs.scene_obs[..6].iter().all(|v| v.abs() < 1e-3));
        let again = env.reset(seed).unwrap();
        assert_eq!(obs.scene_obs.map(f64::to_bits), again.scene_obs.map(f64::to_bits), "seed {seed}");
    }
    assert_eq!(seen_surfaces.len(), 3, "every surface is drawn");
    let a = env.reset(1).unwrap().scene_obs;
    let b = env.reset(2).unwrap().scene_obs;
    assert_ne!(a, b);
}

#[test]
fn reset_to_state_depends_only_on_the_vectors_not_on_the_envs_history() {
    let mut source = TabletopEnv::new();
    source.reset(3).unwrap();
    let state = source.observation();
    let action = Action::Relative([0.4, 0.1, -0.6, 0.0, 0.2, 0.1, -1.0]);
    let run = |env: &mut TabletopEnv| {
        let mut trace = vec![env.reset_to_state(&state.robot_obs, &state.scene_obs).unwrap()];
        for _ in 0..40 {
            trace.push(env.step(&action).unwrap());
        }
        trace.iter().map(|o| (o.robot_obs, o.scene_obs)).collect::<Vec<_>>()
    };
    let fresh = run(&mut TabletopEnv::new());
    let mut used = TabletopEnv::new();
    used.reset(11).unwrap();
    for _ in 0..25 {
        used.step(&Action::Relative([-0.5, 0.3, -0.4, 0.1, 0.0, -0.3, 1.0])).unwrap();
    }
    assert_eq!(run(&mut used), fresh, "an env with a history resets to the same trajectory, bit for bit");
    assert_eq!(run(&mut used), fresh, "and so does the same env reset twice");
}

#[test]
fn a_state_round_trips_through_reset_to_state() {
    let mut env = TabletopEnv::new();
    env.reset(5).unwrap();
    for _ in 0..10 {
        env.step(&Action::Relative([0.3, -0.2, -0.5, 0.0, 0.0, 0.2, -1.0])).unwrap();
    }
    let mut state = env.observation();
    state.scene_obs[1] = 0.15; // drawer half open
    state.scene_obs[5] = 1.0; // LED on
    let mut other = TabletopEnv::new();
    let got = other.reset_to_state(&state.robot_obs, &state.scene_obs).unwrap();
    // Joints are set, then CALVIN's one physics step at reset lets them sag a hair under gravity.
    for k in 7..14 {
        assert!((got.robot_obs[k] - state.robot_obs[k]).abs() < 1e-4, "joint {}", k - 7);
    }
    for k in 0..6 {
        assert!((got.robot_obs[k] - state.robot_obs[k]).abs() < 1e-4, "the TCP follows the joints");
    }
    assert!((got.scene_obs[1] - 0.15).abs() < 1e-3 && got.scene_obs[5] == 1.0);
    for k in 6..24 {
        assert!(
            (got.scene_obs[k] - state.scene_obs[k]).abs() < 5e-3,
            "scene_obs[{k}]: {} vs {}",
            got.scene_obs[k],
            state.scene_obs[k]
        );
    }
}

#[test]
fn bad_input_is_refused_with_its_field_and_index() {
    let mut env = TabletopEnv::new();
    let obs = env.observation();
    let mut scene = obs.scene_obs;
    scene[13] = f64::NAN;
    let err = env.reset_to_state(&obs.robot_obs, &scene).unwrap_err();
    assert!(matches!(err, TabletopError::NotFinite { field: "scene_obs", index: 13, .. }));
    assert!(err.to_string().contains("scene_obs[13]"));
    let err = env.reset_to_state(&obs.robot_obs[..14], &obs.scene_obs).unwrap_err();
    assert_eq!(err.to_string(), "robot_obs has 14 entries; expected 15");
    let err = env.step(&Action::Relative([0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 1.0])).unwrap_err();
    assert!(err.to_string().starts_with("action[1] is inf"));
}
