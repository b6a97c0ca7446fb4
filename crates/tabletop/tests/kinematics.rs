//! Panda kinematics against CALVIN's measured anchors, and the IK's contract: it reaches reachable
//! poses, stays inside CALVIN's joint limits, and keeps the redundant DOF near the rest pose.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tabletop::euler::euler_from_quaternion;
use tabletop::panda::{q0, IkConfig, Joints, Panda, JOINT_LOWER, JOINT_UPPER};

fn within_limits(q: &Joints) -> bool {
    (0..7).all(|i| JOINT_LOWER[i] <= q[i] && q[i] <= JOINT_UPPER[i])
}

/// A deterministic spread of configurations around q0 (no RNG dependency needed).
fn nearby_configurations() -> impl Iterator<Item = Joints> {
    (0..40).map(|k| {
        let k = k as f64;
        q0() + Joints::from_fn(|i, _| 0.35 * ((k * 1.7 + i as f64 * 2.3).sin()))
    })
}

#[test]
fn the_initial_tcp_points_down_with_roll_near_pi() {
    let tcp = Panda::default().tcp(&q0());
    let down = tcp.rotation * Vector3::z();
    assert!(down.z < -0.99, "the TCP's z axis points down: {down}");
    assert!(euler_from_quaternion(&tcp.rotation).x > 3.0);
}

#[test]
fn ik_recovers_the_pose_of_reachable_configurations() {
    let arm = Panda::default();
    let config = IkConfig::default();
    for q in nearby_configurations().map(|q| tabletop::panda::clamp_to_limits(&q)) {
        let target = arm.tcp(&q);
        let sol = arm.solve_ik(&target, &q0(), &config);
        assert!(sol.converged, "{sol:?} for {q}");
        assert!(within_limits(&sol.q));
        let got = arm.tcp(&sol.q);
        assert!((got.translation.vector - target.translation.vector).norm() < 1e-5);
        assert!(got.rotation.angle_to(&target.rotation) < 1e-5);
    }
}

#[test]
fn small_tcp_moves_from_rest_keep_the_arm_near_rest() {
    let arm = Panda::default();
    let start = arm.tcp(&q0());
    for (dx, dy, dz) in [(0.02, 0.0, 0.0), (0.0, -0.02, 0.0), (0.0, 0.0, -0.02), (0.01, 0.01, 0.01)] {
        let target = Isometry3::from_parts(
            Translation3::from(start.translation.vector + Vector3::new(dx, dy, dz)),
            start.rotation,
        );
        let sol = arm.solve_ik(&target, &q0(), &IkConfig::default());
        assert!(sol.converged);
        assert!((sol.q - q0()).amax() < 0.15, "a 2 cm move stays near q0: {}", sol.q - q0());
    }
    // The target the arm already holds needs no motion at all.
    let sol = arm.solve_ik(&start, &q0(), &IkConfig::default());
    assert!(sol.converged && sol.iterations == 0 && (sol.q - q0()).amax() < 1e-12);
}

#[test]
fn unreachable_targets_are_reported_and_still_respect_the_limits() {
    let arm = Panda::default();
    let far = Isometry3::from_parts(Translation3::new(1.5, 0.8, 0.5), UnitQuaternion::identity());
    let sol = arm.solve_ik(&far, &q0(), &IkConfig::default());
    assert!(!sol.converged && sol.position_error > 0.3);
    assert!(within_limits(&sol.q));
    // A start outside the limits is clamped first.
    let wild = Joints::from_element(5.0);
    let sol = arm.solve_ik(&arm.tcp(&q0()), &wild, &IkConfig::default());
    assert!(within_limits(&sol.q));
}

#[test]
fn ik_tracks_a_workspace_sweep_step_by_step_like_a_controller() {
    // The relative-action controller calls IK every step warm-started from the current joints:
    // sweep the TCP over the desk's work area in 2 cm steps and check every step converges.
    let arm = Panda::default();
    let home = arm.tcp(&q0());
    let mut q = q0();
    for step in 0..60 {
        let t = step as f64 / 59.0;
        let p = Vector3::new(-0.25 + 0.5 * t, -0.12 + 0.1 * (t * 6.0).sin(), 0.5 - 0.05 * t);
        let target = Isometry3::from_parts(Translation3::from(p), home.rotation);
        let sol = arm.solve_ik(&target, &q, &IkConfig::default());
        assert!(sol.converged, "step {step}: {sol:?}");
        q = sol.q;
    }
}
