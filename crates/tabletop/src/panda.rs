//! The Franka Panda with CALVIN's long fingers: forward kinematics to the TCP (modified DH), the
//! geometric Jacobian, and a damped-least-squares IK with a null-space pull toward the rest pose
//! and CALVIN's joint limits (spec §2.1-§2.2). Everything is fixed-size: nothing allocates.

use nalgebra::{Isometry3, Matrix6, SMatrix, SVector, Translation3, UnitQuaternion, Vector3, Vector6};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

/// The seven arm joint angles (rad).
pub type Joints = SVector<f64, 7>;
/// The TCP's geometric Jacobian: rows 0-2 linear, 3-5 angular velocity, world frame.
pub type Jacobian = SMatrix<f64, 6, 7>;

/// Modified-DH link lengths `a_{i-1}` (m).
pub const DH_A: [f64; 7] = [0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088];
/// Modified-DH link offsets `d_i` (m).
pub const DH_D: [f64; 7] = [0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0];
/// Modified-DH twists `alpha_{i-1}` (rad).
pub const DH_ALPHA: [f64; 7] = [0.0, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2];
/// link7 → flange (link8) along z (m).
pub const FLANGE_OFFSET: f64 = 0.107;
/// flange → hand rotation about z (rad).
pub const HAND_YAW: f64 = -FRAC_PI_4;
/// hand → TCP along the hand's z axis (m); the fingertips reach about 1.5 cm further.
pub const TCP_OFFSET: f64 = 0.14;
/// The fixed base position in the CALVIN world frame (yaw 0).
pub const BASE_POSITION: [f64; 3] = [-0.34, -0.46, 0.24];
/// CALVIN's initial (and IK rest) joint configuration.
pub const Q0: [f64; 7] =
    [-1.21779206, 1.03987646, 2.11978261, -2.34205014, -0.87015947, 1.64119353, 0.55344866];
/// The lower joint limits CALVIN clips IK output to (tighter than the URDF's).
pub const JOINT_LOWER: [f64; 7] = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973];
/// The upper joint limits CALVIN clips IK output to.
pub const JOINT_UPPER: [f64; 7] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
/// Each finger's travel (m): the opening width is their sum, 0 to 0.08.
pub const FINGER_MAX: f64 = 0.04;

/// The rest pose [`Q0`] as a vector.
pub fn q0() -> Joints {
    Joints::from_column_slice(&Q0)
}

/// `q` clamped to CALVIN's joint limits.
pub fn clamp_to_limits(q: &Joints) -> Joints {
    Joints::from_fn(|i, _| q[i].clamp(JOINT_LOWER[i], JOINT_UPPER[i]))
}

/// World poses of every link frame for one configuration.
#[derive(Clone, Copy, Debug)]
pub struct ArmFrames {
    /// Frame of link i+1 (its joint axis is the frame's z axis).
    pub links: [Isometry3<f64>; 7],
    /// The flange (link8).
    pub flange: Isometry3<f64>,
    /// `panda_hand`, where the fingers and the gripper camera are mounted.
    pub hand: Isometry3<f64>,
    /// The tool centre point (CALVIN's link 15, `tcp`).
    pub tcp: Isometry3<f64>,
}

/// Settings of [`Panda::solve_ik`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkConfig {
    /// Damping λ of the least-squares step (larger: steadier near singularities, slower).
    pub damping: f64,
    /// Gain of the null-space pull toward `rest` per iteration.
    pub null_gain: f64,
    /// Iteration cap.
    pub max_iterations: usize,
    /// Stop when both the position (m) and the orientation (rad) errors are below this.
    pub tolerance: f64,
    /// The pose the redundant DOF is pulled toward (CALVIN: q0).
    pub rest: [f64; 7],
}

impl Default for IkConfig {
    fn default() -> Self {
        Self { damping: 0.05, null_gain: 0.2, max_iterations: 50, tolerance: 1e-5, rest: Q0 }
    }
}

/// What [`Panda::solve_ik`] found.
#[derive(Clone, Copy, Debug)]
pub struct IkSolution {
    /// The joint angles, always within CALVIN's limits.
    pub q: Joints,
    /// Remaining TCP position error (m).
    pub position_error: f64,
    /// Remaining TCP orientation error (rad).
    pub orientation_error: f64,
    /// Iterations used.
    pub iterations: usize,
    /// Whether both errors fell below the tolerance.
    pub converged: bool,
}

/// The arm's kinematics around a base pose.
#[derive(Clone, Copy, Debug)]
pub struct Panda {
    /// The base (link0) pose in the world.
    pub base: Isometry3<f64>,
}

impl Default for Panda {
    fn default() -> Self {
        let [x, y, z] = BASE_POSITION;
        Self { base: Isometry3::translation(x, y, z) }
    }
}

fn rot_x(a: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a))
}

fn rot_z(a: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a))
}

impl Panda {
    /// Every link frame for joint angles `q`.
    pub fn frames(&self, q: &Joints) -> ArmFrames {
        let mut t = self.base;
        let mut links = [Isometry3::identity(); 7];
        for (i, link) in links.iter_mut().enumerate() {
            t = t
                * rot_x(DH_ALPHA[i])
                * Isometry3::translation(DH_A[i], 0.0, 0.0)
                * rot_z(q[i])
                * Isometry3::translation(0.0, 0.0, DH_D[i]);
            *link = t;
        }
        let flange = t * Isometry3::translation(0.0, 0.0, FLANGE_OFFSET);
        let hand = flange * rot_z(HAND_YAW);
        let tcp = hand * Isometry3::translation(0.0, 0.0, TCP_OFFSET);
        ArmFrames { links, flange, hand, tcp }
    }

    /// The TCP pose for joint angles `q`.
    pub fn tcp(&self, q: &Joints) -> Isometry3<f64> {
        self.frames(q).tcp
    }

    /// The TCP's geometric Jacobian at `q`, with the TCP pose.
    pub fn jacobian(&self, q: &Joints) -> (Jacobian, Isometry3<f64>) {
        let f = self.frames(q);
        let p = f.tcp.translation.vector;
        let mut j = Jacobian::zeros();
        for (i, link) in f.links.iter().enumerate() {
            // Joint i turns about its link frame's z axis, through that frame's origin.
            let z = link.rotation * Vector3::z();
            let v = z.cross(&(p - link.translation.vector));
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
        }
        (j, f.tcp)
    }

    /// Joint angles that put the TCP at `target`, starting from `start` (warm start: the current
    /// joints), by damped least squares with the redundant DOF pulled toward `config.rest` and
    /// every iterate clamped to CALVIN's limits. Unreachable targets give the closest iterate,
    /// with `converged == false`.
    pub fn solve_ik(&self, target: &Isometry3<f64>, start: &Joints, config: &IkConfig) -> IkSolution {
        let rest = Joints::from_column_slice(&config.rest);
        let lambda2 = config.damping * config.damping;
        let mut q = clamp_to_limits(start);
        let mut iterations = 0;
        loop {
            let (j, tcp) = self.jacobian(&q);
            let dp = target.translation.vector - tcp.translation.vector;
            let dr = (target.rotation * tcp.rotation.inverse()).scaled_axis();
            let (pe, re) = (dp.norm(), dr.norm());
            let converged = pe < config.tolerance && re < config.tolerance;
            if converged || iterations == config.max_iterations {
                return IkSolution { q, position_error: pe, orientation_error: re, iterations, converged };
            }
            let e = Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z);
            let jjt = j * j.transpose();
            let (Some(damped), Some(exact)) = (
                (jjt + Matrix6::identity() * lambda2).try_inverse(),
                // The null-space projector needs the (nearly) undamped pseudo-inverse: a damped
                // one leaks the rest-pose pull into the task and leaves a residual error.
                (jjt + Matrix6::identity() * 1e-10).try_inverse(),
            ) else {
                return IkSolution { q, position_error: pe, orientation_error: re, iterations, converged };
            };
            let null = SMatrix::<f64, 7, 7>::identity() - j.transpose() * exact * j;
            let dq = j.transpose() * damped * e + null * ((rest - q) * config.null_gain);
            q = clamp_to_limits(&(q + dq));
            iterations += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::euler::euler_from_quaternion;

    #[test]
    fn fk_of_q0_is_calvins_measured_initial_tcp() {
        let tcp = Panda::default().tcp(&q0());
        let p = tcp.translation.vector;
        assert!((p - Vector3::new(0.02587, -0.23131, 0.57128)).amax() < 1e-5, "{p}");
        let e = euler_from_quaternion(&tcp.rotation);
        assert!((e - Vector3::new(3.09045, -0.02909, 1.50014)).amax() < 1e-5, "{e}");
    }

    #[test]
    fn the_jacobian_matches_finite_differences() {
        let arm = Panda::default();
        let q = q0() + Joints::from_fn(|i, _| 0.1 * (i as f64 - 3.0));
        let (j, tcp) = arm.jacobian(&q);
        let h = 1e-7;
        for i in 0..7 {
            let mut qh = q;
            qh[i] += h;
            let t = arm.tcp(&qh);
            let dv = (t.translation.vector - tcp.translation.vector) / h;
            let dw = (t.rotation * tcp.rotation.inverse()).scaled_axis() / h;
            assert!((dv - j.fixed_view::<3, 1>(0, i)).amax() < 1e-5, "column {i}");
            assert!((dw - j.fixed_view::<3, 1>(3, i)).amax() < 1e-5, "column {i}");
        }
    }
}
