//! CALVIN's two RGB-D cameras as pinhole models (spec §3): OpenGL `lookAt` view, vertical field of
//! view, aspect 1, pixel (0, 0) top-left, depth as eye-space z in metres.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// A pinhole camera with PyBullet's `computeViewMatrix` / `computeProjectionMatrixFOV` semantics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position (world).
    pub eye: Point3<f64>,
    /// Point looked at (world).
    pub target: Point3<f64>,
    /// Up direction (world; need not be orthogonal to the view direction).
    pub up: Vector3<f64>,
    /// Vertical field of view (degrees).
    pub fov_y_deg: f64,
    /// Near clipping distance (m).
    pub near: f64,
    /// Far clipping distance (m); background pixels read this depth.
    pub far: f64,
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
}

/// Pose of the gripper camera link in the hand frame: offset (−0.1, 0, 0), URDF rpy (1.3, 0, −1.57).
pub fn gripper_camera_mount() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(-0.1, 0.0, 0.0),
        UnitQuaternion::from_euler_angles(1.3, 0.0, -1.57),
    )
}

impl Camera {
    /// CALVIN's static camera: 200x200, 10° vertical fov, 4.2 m from the desk, from the front right.
    pub fn static_camera() -> Self {
        Self {
            eye: Point3::new(2.871459, -2.166602, 2.555160),
            target: Point3::new(-0.026242, -0.030233, 0.392000),
            up: Vector3::new(0.404140, 0.226298, 0.886262),
            fov_y_deg: 10.0,
            near: 0.01,
            far: 10.0,
            width: 200,
            height: 200,
        }
    }

    /// CALVIN's gripper camera for a hand pose: 84x84, 75° fov, on the `gripper_cam` link, looking
    /// along the link's +y (mostly along the fingers) with the link's −z as up.
    pub fn gripper_camera(hand: &Isometry3<f64>) -> Self {
        let link = hand * gripper_camera_mount();
        let eye = Point3::from(link.translation.vector);
        let forward = link.rotation * Vector3::y();
        let up = -(link.rotation * Vector3::z());
        Self { eye, target: eye + forward, up, fov_y_deg: 75.0, near: 0.01, far: 2.0, width: 84, height: 84 }
    }

    /// World → eye transform (OpenGL: x right, y up, looking down −z).
    pub fn view(&self) -> Isometry3<f64> {
        Isometry3::look_at_rh(&self.eye, &self.target, &self.up)
    }

    /// Focal length in pixels (vertical fov; square pixels).
    pub fn focal_px(&self) -> f64 {
        self.height as f64 / 2.0 / (self.fov_y_deg.to_radians() / 2.0).tan()
    }

    /// Where the world point `p` lands: continuous pixel coordinates (u right, v down, (0, 0) the
    /// top-left corner of the image) and its eye-space depth; `None` behind the near plane.
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let e = self.view() * p;
        self.project_eye(&e)
    }

    /// [`Camera::project`] for a point already in eye coordinates.
    pub fn project_eye(&self, e: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let depth = -e.z;
        if depth < self.near {
            return None;
        }
        let f = self.focal_px();
        let u = self.width as f64 / 2.0 + f * e.x / depth;
        let v = self.height as f64 / 2.0 - f * e.y / depth;
        Some((u, v, depth))
    }
}
