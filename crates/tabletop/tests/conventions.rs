//! CALVIN's conventions, each against its definition in `calvin_env`: the switch/bulb transition
//! rule (`scene/objects/switch.py`), the gripper's forces (`robot/robot.py`), absolute actions
//! in both forms and their independence from the relative target (`Robot.apply_action`), and
//! `rel_actions` (`utils.to_relative_action`).

use nalgebra::Vector3;
use tabletop::env::{to_relative_action, MAX_REL_ORN, MAX_REL_POS};
use tabletop::euler::quaternion_from_euler;
use tabletop::robot::{GRIP_FORCE, OPEN_FORCE};
use tabletop::{Action, TabletopEnv};

fn rest_state(env: &mut TabletopEnv) -> ([f64; 15], [f64; 24]) {
    let obs = env.reset(3).unwrap();
    (obs.robot_obs, obs.scene_obs)
}

fn hold(env: &mut TabletopEnv) -> [f64; 24] {
    env.step(&Action::Relative([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])).unwrap().scene_obs
}

#[test]
fn the_bulb_changes_only_when_the_switch_crosses_its_threshold() {
    let mut env = TabletopEnv::new();
    let (robot, mut scene) = rest_state(&mut env);
    // An inconsistent start, the bulb lit with the lever down: CALVIN's switch starts OFF and
    // stays OFF, so nothing turns the light off (the old level rule turned it off at once).
    scene[3] = 0.0;
    scene[4] = 1.0;
    env.reset_to_state(&robot, &scene).unwrap();
    for _ in 0..5 {
        assert_eq!(hold(&mut env)[4], 1.0, "a lit bulb with the lever down stays lit");
    }
    // The lever up with the bulb off: the first step's switch logic sees ON and lights it.
    scene[3] = 0.088;
    scene[4] = 0.0;
    env.reset_to_state(&robot, &scene).unwrap();
    assert_eq!(env.observation().scene_obs[4], 0.0, "the reset itself runs no switch logic");
    assert_eq!(hold(&mut env)[4], 1.0);
}

#[test]
fn the_gripper_closes_with_200_n_and_opens_with_2_n_as_calvins_gripper_force() {
    // `gripper_force: 200`; opening uses `gripper_force / 100`.
    assert_eq!(GRIP_FORCE, 200.0);
    assert_eq!(OPEN_FORCE, GRIP_FORCE / 100.0);
    let mut env = TabletopEnv::new();
    env.reset(0).unwrap();
    let mut obs = env.observation();
    for _ in 0..15 {
        obs = env.step(&Action::Relative([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])).unwrap();
    }
    assert!(obs.robot_obs[6] < 0.005, "closed in 0.5 s: width {}", obs.robot_obs[6]);
    for _ in 0..15 {
        obs = env.step(&Action::Relative([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])).unwrap();
    }
    assert!(obs.robot_obs[6] > 0.075, "open again in 0.5 s at 2 N: width {}", obs.robot_obs[6]);
}

#[test]
fn an_8d_absolute_action_with_a_quaternion_equals_the_7d_euler_one() {
    let mut a = TabletopEnv::new();
    let mut b = TabletopEnv::new();
    let start = a.observation().robot_obs;
    let euler = [start[3], start[4] + 0.05, start[5] - 0.1];
    let pos = [start[0] + 0.03, start[1] - 0.02, start[2] - 0.02];
    let q = quaternion_from_euler(&Vector3::from(euler));
    let q = q.quaternion();
    for _ in 0..5 {
        a.step(&Action::Absolute([pos[0], pos[1], pos[2], euler[0], euler[1], euler[2], 1.0])).unwrap();
        // CALVIN's 8-D form: position, quaternion (x, y, z, w), gripper; any norm is normalised.
        let s = 2.0;
        b.step(&Action::AbsoluteQuaternion([
            pos[0],
            pos[1],
            pos[2],
            s * q.i,
            s * q.j,
            s * q.k,
            s * q.w,
            1.0,
        ]))
        .unwrap();
    }
    let (ra, rb) = (a.observation().robot_obs, b.observation().robot_obs);
    for k in 0..15 {
        assert!((ra[k] - rb[k]).abs() < 1e-9, "robot_obs[{k}]: {} vs {}", ra[k], rb[k]);
    }
    assert!((ra[0] - pos[0]).abs() < 2e-3 && (ra[2] - pos[2]).abs() < 2e-3, "reached {ra:?}");
    let zero = Action::AbsoluteQuaternion([pos[0], pos[1], pos[2], 0.0, 0.0, 0.0, 0.0, 1.0]);
    assert!(b.step(&zero).unwrap_err().to_string().contains("zero norm"));
}

#[test]
fn absolute_and_joint_actions_leave_the_relative_target_where_it_was() {
    // CALVIN's relative actions add to `target_pos`, set at reset only: an absolute move in
    // between does not move it, so the next relative step heads back toward the old target.
    let mut env = TabletopEnv::new();
    let start = env.observation().robot_obs;
    for _ in 0..10 {
        env.step(&Action::Absolute([start[0] + 0.08, start[1], start[2], start[3], start[4], start[5], 1.0]))
            .unwrap();
    }
    let moved = env.observation().robot_obs;
    assert!(moved[0] - start[0] > 0.07, "the absolute action moved the TCP: {moved:?}");
    let back = env.step(&Action::Relative([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])).unwrap().robot_obs;
    assert!(back[0] < moved[0] - 0.01, "a zero relative action returns toward the reset target: {back:?}");
}

#[test]
fn rel_actions_are_calvins_clipped_scaled_differences() {
    let mut robot = [0.0; 15];
    robot[..6].copy_from_slice(&[0.1, -0.2, 0.5, 3.1, 0.0, -3.1]);
    // Position: one within the clip, two beyond it; Euler: across ±π the wrapped difference.
    let action = [0.11, -0.25, 0.55, -3.1, 0.01, 3.1, -1.0];
    let rel = to_relative_action(&action, &robot);
    let expected_turn = |from: f64, to: f64| {
        let d =
            (to - from + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
        d.clamp(-MAX_REL_ORN, MAX_REL_ORN) / MAX_REL_ORN
    };
    assert!((rel[0] - 0.01 / MAX_REL_POS).abs() < 1e-12);
    assert_eq!(rel[1], -1.0);
    assert_eq!(rel[2], 1.0);
    // 3.1 → −3.1 is +0.083 rad the short way, clipped to +0.05: +1, not −1.
    assert_eq!(rel[3], 1.0);
    assert!((rel[3] - expected_turn(3.1, -3.1)).abs() < 1e-12);
    assert!((rel[4] - 0.2).abs() < 1e-12);
    assert_eq!(rel[5], -1.0);
    assert_eq!(rel[6], -1.0);
}
