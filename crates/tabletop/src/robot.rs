//! The Panda as a dynamic body, as CALVIN's PyBullet runs it: a reduced-coordinate multibody on a
//! fixed base (seven revolute links, the hand on link 7, two prismatic fingers), box colliders on
//! the links and the hand, and PyBullet's position control emulated exactly.
//!
//! PyBullet's `POSITION_CONTROL` is a velocity constraint, not a spring: each substep the joint
//! is driven toward the velocity `clamp(gain · (target − q) / dt, ±max_velocity)` with gain 0.1,
//! by at most `force` (spec §2.2). Rapier's joint motors take a target velocity and a force cap
//! per DOF, so each substep [`RobotBody::servo`] writes that velocity into them: the arm lags its
//! target (about a tenth of the remaining error per substep), gives way to anything that resists
//! it with more than 200 N·m, and the contacts it makes are physical.

use crate::oracle::Part;
use crate::panda::{self, Joints, Panda, DH_A, DH_ALPHA, DH_D, FINGER_MAX, FLANGE_OFFSET, HAND_YAW};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use std::f64::consts::FRAC_PI_2;

/// PyBullet's default position gain of `POSITION_CONTROL` (fraction of the error per substep).
pub const POSITION_GAIN: f64 = 0.1;
/// CALVIN's `max_joint_force` on every arm joint (N·m).
pub const ARM_FORCE: f32 = 200.0;
/// CALVIN's arm `max_velocity` (rad/s).
pub const ARM_MAX_VELOCITY: f64 = 2.0;
/// CALVIN's finger `maxVelocity` (m/s).
pub const FINGER_MAX_VELOCITY: f64 = 1.0;
/// Closing force of each finger (N): CALVIN's `gripper_force`.
pub const GRIP_FORCE: f32 = 200.0;
/// Opening force of each finger (N): CALVIN opens with a hundredth of the closing force.
pub const OPEN_FORCE: f32 = 2.0;
/// Damping factor of the velocity motors: large, so that the velocity constraint is rigid up to
/// its force cap, as Bullet's motor rows are.
const SERVO_DAMPING: f32 = 1.0e6;
/// Link masses of CALVIN's URDF (kg): links 1-7, the hand, each finger (spec §2.1).
const LINK_MASSES: [f32; 7] = [2.7, 2.73, 2.04, 2.08, 3.0, 1.3, 0.2];
const HAND_MASS: f32 = 0.81;
const FINGER_MASS: f32 = 0.1;
/// Each arm link's collider: the box bounding the link's collision mesh in its own frame (the
/// Panda's meshes as pybullet_data and CALVIN ship them; min and max corners, m). Boxes rather
/// than the meshes' convex pieces: a few percent more volume around the elbow and the wrist.
const LINK_BOXES: [([f64; 3], [f64; 3]); 7] = [
    ([-0.055, -0.129, -0.192], [0.055, 0.055, 0.055]),
    ([-0.055, -0.194, -0.055], [0.055, 0.055, 0.129]),
    ([-0.055, -0.055, -0.121], [0.138, 0.111, 0.055]),
    ([-0.138, -0.055, -0.055], [0.055, 0.124, 0.111]),
    ([-0.055, -0.055, -0.265], [0.055, 0.13, 0.052]),
    ([-0.048, -0.051, -0.044], [0.132, 0.082, 0.056]),
    // Link 7: a round flange (r 0.044) with a bulge along the hand's y axis, so the box is
    // taken in axes turned with the hand (its bounds in link 7's own axes are a square whose
    // corner would stick out 9 cm across the fingers).
    ([-0.044, -0.044, 0.052], [0.044, 0.081, 0.107]),
];
/// The hand's collider in the hand frame (its collision mesh's bounds): 20 cm across the fingers.
const HAND_BOX: ([f64; 3], [f64; 3]) = ([-0.032, -0.104, -0.026], [0.032, 0.1, 0.066]);
/// Finger pad half extents (x along the hand's x, y across the grasp, z along the fingers).
pub const FINGER_HALF: [f32; 3] = [0.011, 0.006, 0.03];
/// Finger pads' centre below the hand (m): they span 0.095-0.155, around the TCP at 0.14.
const FINGER_PAD_Z: f64 = 0.125;
/// Finger joints' origin below the hand (m).
const FINGER_BASE_Z: f64 = 0.0584;

fn pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32),
    )
}

fn isometry(p: &Pose) -> Isometry3<f64> {
    let (t, r) = (p.translation, p.rotation);
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            r.w as f64, r.x as f64, r.y as f64, r.z as f64,
        )),
    )
}

fn rot(axis: &nalgebra::Unit<Vector3<f64>>, angle: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(axis, angle))
}

/// The fixed transform from link 7's frame to the hand's.
pub fn hand_in_link7() -> Isometry3<f64> {
    Isometry3::translation(0.0, 0.0, FLANGE_OFFSET) * rot(&Vector3::z_axis(), HAND_YAW)
}

/// A box given by its corners as (centre pose, half extents).
fn corner_box((min, max): ([f64; 3], [f64; 3])) -> (Isometry3<f64>, Vector3<f64>) {
    let (min, max) = (Vector3::from(min), Vector3::from(max));
    (
        Isometry3::translation((min.x + max.x) / 2.0, (min.y + max.y) / 2.0, (min.z + max.z) / 2.0),
        (max - min) / 2.0,
    )
}

/// The robot's bodies, joints and colliders in a rapier world.
#[derive(Clone, Debug)]
pub struct RobotBody {
    /// Arm link bodies (links 1-7; link 7 carries the hand).
    pub links: [RigidBodyHandle; 7],
    /// Finger bodies (left, right).
    pub fingers: [RigidBodyHandle; 2],
    /// Every robot collider, tagged with its CALVIN link index.
    pub colliders: Vec<ColliderHandle>,
    /// Any of the multibody's joints, to find it again.
    handle: MultibodyJointHandle,
    /// Multibody link ids of the arm joints and the finger joints.
    arm_ids: [usize; 7],
    finger_ids: [usize; 2],
    /// Motor targets of the arm joints (rad).
    target: Joints,
    /// Motor target of each finger (m) and the force cap (N).
    finger_target: f64,
    finger_force: f32,
}

/// Spatial index of a revolute joint's free angle (AngX) and a prismatic joint's travel (LinX).
const ANG_X: usize = 3;
const LIN_X: usize = 0;

impl RobotBody {
    /// Build the robot at joint angles `q` with the fingers open, each collider's user data set
    /// by `code` from its [`Part`], colliders made by `collider` (friction rules are the world's).
    pub fn insert(
        physics: &mut PhysicsWorld,
        arm: &Panda,
        q: &Joints,
        code: impl Fn(Part) -> u128,
        mut collider: impl FnMut(ColliderBuilder, Part) -> ColliderBuilder,
    ) -> Self {
        let frames = arm.frames(q);
        let root = physics.insert_body(RigidBodyBuilder::fixed().pose(pose(&arm.base)));
        // Joint frames map rapier's free x axis onto the joint's z (revolute) or travel axis.
        let x_to_z = rot(&Vector3::y_axis(), -FRAC_PI_2);
        let mut colliders = Vec::new();
        let mut links = [root; 7];
        let mut arm_joints = Vec::with_capacity(7);
        let mut parent = root;
        for i in 0..7 {
            let body = physics
                .insert_body(RigidBodyBuilder::dynamic().can_sleep(false).pose(pose(&frames.links[i])));
            let (at, half) = corner_box(LINK_BOXES[i]);
            let turn = if i == 6 { rot(&Vector3::z_axis(), HAND_YAW) } else { Isometry3::identity() };
            let mut parts = vec![((turn * at, half), Part::Robot(i as u8), LINK_MASSES[i])];
            if i == 6 {
                let (at, half) = corner_box(HAND_BOX);
                parts.push(((hand_in_link7() * at, half), Part::Robot(8), HAND_MASS));
            }
            for ((at, h), part, mass) in parts {
                let b = ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32)
                    .position(pose(&at))
                    .mass(mass)
                    .user_data(code(part));
                colliders.push(physics.insert_collider(collider(b, part), Some(body)));
            }
            let dh = rot(&Vector3::x_axis(), DH_ALPHA[i])
                * Isometry3::translation(DH_A[i], 0.0, 0.0)
                * Isometry3::translation(0.0, 0.0, DH_D[i]);
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(pose(&(dh * x_to_z)))
                .local_frame2(pose(&x_to_z))
                .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                .motor_velocity(JointAxis::AngX, 0.0, SERVO_DAMPING)
                .motor_max_force(JointAxis::AngX, ARM_FORCE)
                .build();
            let handle = physics.multibody_joints.insert(parent, body, joint, true).expect("a tree");
            arm_joints.push(handle);
            links[i] = body;
            parent = body;
        }
        let mut fingers = [root; 2];
        let mut finger_joints = Vec::with_capacity(2);
        for (k, side) in [1.0f64, -1.0].into_iter().enumerate() {
            let foot = hand_in_link7() * Isometry3::translation(0.0, 0.0, FINGER_BASE_Z);
            let x_to_side = rot(&Vector3::z_axis(), side * FRAC_PI_2);
            let at = frames.links[6] * foot * Isometry3::translation(0.0, side * FINGER_MAX, 0.0);
            let body = physics.insert_body(RigidBodyBuilder::dynamic().can_sleep(false).pose(pose(&at)));
            let part = Part::Robot(if k == 0 { 9 } else { 11 });
            let pad = ColliderBuilder::cuboid(FINGER_HALF[0], FINGER_HALF[1], FINGER_HALF[2])
                .translation(Vector::new(
                    0.0,
                    (side as f32) * FINGER_HALF[1],
                    (FINGER_PAD_Z - FINGER_BASE_Z) as f32,
                ))
                .mass(FINGER_MASS)
                .user_data(code(part));
            colliders.push(physics.insert_collider(collider(pad, part), Some(body)));
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_PRISMATIC_AXES)
                .local_frame1(pose(&(foot * x_to_side)))
                .local_frame2(pose(&x_to_side))
                .limits(JointAxis::LinX, [0.0, FINGER_MAX as f32])
                .motor_model(JointAxis::LinX, MotorModel::ForceBased)
                .motor_velocity(JointAxis::LinX, 0.0, SERVO_DAMPING)
                .motor_max_force(JointAxis::LinX, OPEN_FORCE)
                .build();
            finger_joints.push(physics.multibody_joints.insert(links[6], body, joint, true).expect("a tree"));
            fingers[k] = body;
        }
        if let Some((mb, _)) = physics.multibody_joints.get_mut(arm_joints[0]) {
            // PyBullet does not collide a URDF's links with each other unless asked to.
            mb.set_self_contacts_enabled(false);
        }
        let id = |h: &MultibodyJointHandle| physics.multibody_joints.get(*h).map_or(0, |(_, link)| link);
        let arm_ids = std::array::from_fn(|i| id(&arm_joints[i]));
        let finger_ids = std::array::from_fn(|k| id(&finger_joints[k]));
        let mut robot = Self {
            links,
            fingers,
            colliders,
            handle: arm_joints[0],
            arm_ids,
            finger_ids,
            target: *q,
            finger_target: FINGER_MAX,
            finger_force: OPEN_FORCE,
        };
        robot.teleport(physics, q, FINGER_MAX);
        robot
    }

    /// The arm's joint angles now (rad).
    pub fn joints(&self, physics: &PhysicsWorld) -> Joints {
        let coord =
            |mb: &Multibody, i: usize| mb.link(self.arm_ids[i]).map_or(0.0, |l| l.joint().coords()[ANG_X]);
        match physics.multibody_joints.get(self.handle) {
            Some((mb, _)) => Joints::from_fn(|i, _| coord(mb, i) as f64),
            None => self.target,
        }
    }

    /// Each finger's travel now (m, 0 closed to 0.04 open).
    pub fn finger_positions(&self, physics: &PhysicsWorld) -> [f64; 2] {
        let Some((mb, _)) = physics.multibody_joints.get(self.handle) else { return [0.0; 2] };
        self.finger_ids.map(|id| mb.link(id).map_or(0.0, |l| l.joint().coords()[LIN_X] as f64))
    }

    /// World poses of the link bodies (links 1-7), as the physics has them.
    pub fn link_poses(&self, physics: &PhysicsWorld) -> [Isometry3<f64>; 7] {
        self.links.map(|h| physics.bodies.get(h).map_or(Isometry3::identity(), |b| isometry(b.position())))
    }

    /// The arm's motor targets (rad).
    pub fn target(&self) -> Joints {
        self.target
    }

    /// Set the arm's motor targets (clamped to CALVIN's limits, as CALVIN clips its IK output).
    pub fn set_target(&mut self, q: &Joints) {
        self.target = panda::clamp_to_limits(q);
    }

    /// Set the arm's motor targets as given: CALVIN's joint actions reach its motors unclipped,
    /// and PyBullet's position motors then drive a joint past its URDF limit.
    pub fn set_target_unclipped(&mut self, q: &Joints) {
        self.target = *q;
    }

    /// Set both fingers' motor target (m) and force cap (N).
    pub fn set_fingers(&mut self, target: f64, force: f32) {
        self.finger_target = target;
        self.finger_force = force;
    }

    /// Put the joints at `q` and each finger at `finger` (m) at rest, with the motors aimed there
    /// (PyBullet's `resetJointState` plus CALVIN's reset of the motor targets).
    pub fn teleport(&mut self, physics: &mut PhysicsWorld, q: &Joints, finger: f64) {
        let q = panda::clamp_to_limits(q);
        let now = self.joints(physics);
        let fingers = self.finger_positions(physics);
        let PhysicsWorld { multibody_joints, bodies, .. } = physics;
        let Some((mb, _)) = multibody_joints.get_mut(self.handle) else { return };
        let mut disp = vec![0.0; mb.ndofs()];
        let dof = |mb: &Multibody, id: usize| mb.link(id).map_or(0, |l| l.assembly_id());
        for (i, &id) in self.arm_ids.iter().enumerate() {
            disp[dof(mb, id)] = (q[i] - now[i]) as f32;
        }
        for (&id, now) in self.finger_ids.iter().zip(fingers) {
            disp[dof(mb, id)] = (finger.clamp(0.0, FINGER_MAX) - now) as f32;
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(bodies, true);
        mb.update_rigid_bodies(bodies, true);
        for h in self.links.iter().chain(&self.fingers) {
            if let Some(b) = bodies.get_mut(*h) {
                b.set_linvel(Vector::ZERO, true);
                b.set_angvel(Vector::ZERO, true);
            }
        }
        self.target = q;
    }

    /// Write this substep's motor velocities: PyBullet's position control toward the targets.
    pub fn servo(&self, physics: &mut PhysicsWorld) {
        let dt = physics.integration_parameters.dt as f64;
        let q = self.joints(physics);
        let fingers = self.finger_positions(physics);
        let velocity =
            |target: f64, now: f64, cap: f64| (POSITION_GAIN * (target - now) / dt).clamp(-cap, cap) as f32;
        let Some((mb, _)) = physics.multibody_joints.get_mut(self.handle) else { return };
        for (i, &id) in self.arm_ids.iter().enumerate() {
            if let Some(link) = mb.link_mut(id) {
                let v = velocity(self.target[i], q[i], ARM_MAX_VELOCITY);
                link.joint.data.set_motor_velocity(JointAxis::AngX, v, SERVO_DAMPING);
            }
        }
        for (&id, now) in self.finger_ids.iter().zip(fingers) {
            if let Some(link) = mb.link_mut(id) {
                let v = velocity(self.finger_target, now, FINGER_MAX_VELOCITY);
                link.joint.data.set_motor_velocity(JointAxis::LinX, v, SERVO_DAMPING);
                link.joint.data.set_motor_max_force(JointAxis::LinX, self.finger_force);
            }
        }
    }
}
