//! The robot's body as CALVIN's PyBullet runs it: a dynamic multibody whose link bodies sit
//! where the kinematics put them, driven by PyBullet-style position motors (a tenth of the error
//! per 240 Hz substep, at most 2 rad/s, at most 200 N·m), with colliders on the links and hand
//! that touch the desk and report those contacts by link.

use nalgebra::{Isometry3, Translation3, Vector3};
use tabletop::oracle::Part;
use tabletop::panda::Joints;
use tabletop::robot::{ARM_MAX_VELOCITY, POSITION_GAIN};
use tabletop::scene::TableLink;
use tabletop::world::{World, CONTROL_DT, SUBSTEPS};

/// Hold the TCP at `p` (orientation kept) for `steps` control steps.
fn hold_tcp(world: &mut World, p: Vector3<f64>, steps: usize) {
    let rot = world.tcp().rotation;
    for _ in 0..steps {
        world.step_tcp(&Isometry3::from_parts(Translation3::from(p), rot), 1.0);
    }
}

#[test]
fn the_link_bodies_sit_where_the_kinematics_of_the_measured_joints_put_them() {
    let mut world = World::new(None);
    let q = world.joints() + Joints::from_fn(|i, _| 0.15 * (i as f64 - 3.0) / 3.0);
    for _ in 0..20 {
        world.step_joints(&q);
    }
    let frames = world.arm().frames(&world.joints());
    for (i, pose) in world.link_poses().iter().enumerate() {
        let fk = frames.links[i];
        let dp = (pose.translation.vector - fk.translation.vector).norm();
        let dr = (pose.rotation * fk.rotation.inverse()).angle();
        assert!(dp < 1e-4 && dr < 1e-4, "link {}: {dp} m, {dr} rad", i + 1);
    }
}

#[test]
fn the_motors_lag_as_pybullets_position_control_does() {
    let mut world = World::new(None);
    // A small step: each substep closes POSITION_GAIN of the error, 1 − 0.9⁸ ≈ 57% per control step.
    let start = world.joints();
    let mut target = start;
    target[0] += 0.02;
    world.step_joints(&target);
    let covered = (world.joints()[0] - start[0]) / 0.02;
    let expected = 1.0 - (1.0 - POSITION_GAIN).powi(SUBSTEPS as i32);
    assert!((covered - expected).abs() < 0.03, "covered {covered}, PyBullet's rule gives {expected}");
    // A large step: the joint speed is capped at CALVIN's 2 rad/s.
    let start = world.joints();
    let mut far = start;
    far[0] += 1.0;
    world.step_joints(&far);
    let moved = world.joints()[0] - start[0];
    let cap = ARM_MAX_VELOCITY * CONTROL_DT;
    assert!(moved > 0.8 * cap && moved < 1.02 * cap, "moved {moved} rad in one step, cap {cap}");
    // Given time, the joints reach the target.
    for _ in 0..40 {
        world.step_joints(&far);
    }
    assert!((world.joints()[0] - far[0]).abs() < 2e-3);
}

#[test]
fn the_hand_stops_on_the_desk_and_the_contact_is_reported() {
    let mut world = World::new(Some([
        ([0.30, -0.10, 0.46], 0.0),
        ([0.30, -0.03, 0.46], 0.0),
        ([-0.30, -0.10, 0.46], 0.0),
    ]));
    // Aim the TCP 8 cm under the work surface (top at 0.44), away from the blocks.
    let below = Vector3::new(0.0, -0.10, 0.36);
    let rot = world.tcp().rotation;
    for _ in 0..60 {
        let now = world.tcp().translation.vector;
        let d = below - now;
        let step = if d.norm() > 0.015 { d.normalize() * 0.015 } else { d };
        world.step_tcp(&Isometry3::from_parts(Translation3::from(now + step), rot), -1.0);
    }
    hold_tcp(&mut world, below, 20);
    let z = world.tcp().translation.vector.z;
    // The closed pads reach 1.5 cm below the TCP: the TCP stays about that far above the table.
    assert!(z > 0.44 + 0.005, "the TCP went to {z}, through the desk");
    let pairs = world.robot_contact_pairs();
    assert!(
        pairs
            .iter()
            .any(|&(r, other)| matches!(r, Part::Robot(9 | 11)) && other == Part::Table(TableLink::Base)),
        "{pairs:?}"
    );
    assert!(world.scene_info().robot_contacts.parts().any(|p| p == Part::Table(TableLink::Base)));
}

#[test]
fn the_desk_stops_the_arm_short_of_its_joint_targets() {
    let mut world = World::new(None);
    // Swing the shoulder round toward the desk's back and down: the gripper meets the back
    // block and the shelf, and the arm stays there, short of its targets, its motors at their
    // limit.
    let mut q = world.joints();
    q[0] = 0.9;
    q[1] = 1.76;
    q[3] = -0.3;
    for _ in 0..90 {
        world.step_joints(&q);
    }
    let pairs = world.robot_contact_pairs();
    assert!(
        pairs.iter().any(|&(r, other)| matches!(r, Part::Robot(_)) && other == Part::Table(TableLink::Base)),
        "the robot touches no desk part: {pairs:?}"
    );
    let q_now = world.joints();
    assert!(q[0] - q_now[0] > 0.2, "the shoulder went to {} of its target {}", q_now[0], q[0]);
    assert_eq!(
        world.joint_targets(),
        tabletop::panda::clamp_to_limits(&q),
        "the targets stay where they were set"
    );
}
