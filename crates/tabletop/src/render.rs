//! A CPU rasteriser for the RGB-D cameras: flat-coloured triangles, Lambert + ambient shading with
//! one directional light, near-plane clipping, back-face culling, perspective-correct depth, a
//! top-left-style fill rule (shared edges are drawn once) and eye-space depth output in metres.
//! Output buffers are reused across frames; rendering allocates nothing.

use crate::camera::Camera;
use nalgebra::{Isometry3, Point3, Vector3};

/// A flat-coloured world-space triangle, counter-clockwise seen from its visible side.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    /// Vertices (world, m).
    pub v: [Point3<f64>; 3],
    /// Base colour (RGB in 0..1).
    pub color: [f32; 3],
}

/// Light and background settings (PyBullet's TinyRenderer coefficients by default).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Direction toward the light (world; need not be unit).
    pub toward_light: Vector3<f64>,
    /// Ambient coefficient.
    pub ambient: f32,
    /// Diffuse coefficient.
    pub diffuse: f32,
    /// Colour of pixels that see nothing.
    pub background: [u8; 3],
}

impl Default for Lighting {
    fn default() -> Self {
        Self {
            toward_light: Vector3::new(0.6, -0.4, 1.0),
            ambient: 0.6,
            diffuse: 0.35,
            background: [178, 190, 204],
        }
    }
}

/// An RGB (row-major, 3 bytes per pixel) and depth (eye-space metres) image.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbdImage {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// `height * width * 3` bytes, row 0 at the top.
    pub rgb: Vec<u8>,
    /// `height * width` eye-space depths; the camera's `far` where nothing was drawn.
    pub depth: Vec<f32>,
}

impl RgbdImage {
    /// An image buffer for `camera`'s resolution.
    pub fn for_camera(camera: &Camera) -> Self {
        Self::new(camera.width, camera.height)
    }

    /// A `width` x `height` image buffer.
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, rgb: vec![0; width * height * 3], depth: vec![0.0; width * height] }
    }

    /// RGB of pixel (u, v) (column, row).
    pub fn pixel(&self, u: usize, v: usize) -> [u8; 3] {
        let i = (v * self.width + u) * 3;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Depth of pixel (u, v) (column, row).
    pub fn depth_at(&self, u: usize, v: usize) -> f32 {
        self.depth[v * self.width + u]
    }
}

/// Append the 12 triangles of a box with half extents `half` at `pose`, wound outward.
pub fn push_box(out: &mut Vec<Triangle>, pose: &Isometry3<f64>, half: &Vector3<f64>, color: [f32; 3]) {
    let c = |x: f64, y: f64, z: f64| pose * Point3::new(x * half.x, y * half.y, z * half.z);
    // Each face as (corner, u, v) with u x v the outward normal.
    let faces: [([f64; 3], [f64; 3], [f64; 3]); 6] = [
        ([1.0, -1.0, -1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        ([-1.0, -1.0, -1.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([-1.0, 1.0, -1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        ([-1.0, -1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([-1.0, -1.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([-1.0, -1.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
    ];
    for (o, u, v) in faces {
        let p = |a: f64, b: f64| {
            c(
                o[0] + 2.0 * (a * u[0] + b * v[0]),
                o[1] + 2.0 * (a * u[1] + b * v[1]),
                o[2] + 2.0 * (a * u[2] + b * v[2]),
            )
        };
        let (p00, p10, p11, p01) = (p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.0, 1.0));
        out.push(Triangle { v: [p00, p10, p11], color });
        out.push(Triangle { v: [p00, p11, p01], color });
    }
}

/// Screen-space vertex: pixel coordinates and eye-space depth.
#[derive(Clone, Copy)]
struct ScreenVertex {
    u: f64,
    v: f64,
    depth: f64,
}

fn edge(a: &ScreenVertex, b: &ScreenVertex, u: f64, v: f64) -> f64 {
    (b.u - a.u) * (v - a.v) - (b.v - a.v) * (u - a.u)
}

/// Whether the edge a→b owns the pixels exactly on it (one of the two triangles sharing an edge
/// traverses it each way, so exactly one of them draws those pixels).
fn owns_boundary(a: &ScreenVertex, b: &ScreenVertex) -> bool {
    let (dx, dy) = (b.u - a.u, b.v - a.v);
    dy < 0.0 || (dy == 0.0 && dx > 0.0)
}

/// Render `triangles` through `camera` into `out` (resized on the first call only).
pub fn render(camera: &Camera, triangles: &[Triangle], lighting: &Lighting, out: &mut RgbdImage) {
    if out.width != camera.width || out.height != camera.height {
        *out = RgbdImage::for_camera(camera);
    }
    out.depth.fill(f32::INFINITY);
    let view = camera.view();
    let light = lighting.toward_light.normalize();
    for tri in triangles {
        let n = (tri.v[1] - tri.v[0]).cross(&(tri.v[2] - tri.v[0]));
        if n.dot(&(camera.eye - tri.v[0])) <= 0.0 {
            continue; // back face (or edge-on)
        }
        let shade = lighting.ambient + lighting.diffuse * (n.normalize().dot(&light).max(0.0) as f32);
        let rgb = tri.color.map(|c| (c * shade).clamp(0.0, 1.0) * 255.0 + 0.5).map(|c| c as u8);
        let eye = tri.v.map(|p| view * p);
        // Clip against the near plane (eye z <= -near): at most 4 vertices remain.
        let mut poly = [Point3::origin(); 4];
        let mut len = 0;
        for i in 0..3 {
            let (a, b) = (eye[i], eye[(i + 1) % 3]);
            let (da, db) = (-a.z - camera.near, -b.z - camera.near);
            if da >= 0.0 {
                poly[len] = a;
                len += 1;
            }
            if (da >= 0.0) != (db >= 0.0) {
                let t = da / (da - db);
                poly[len] = a + (b - a) * t;
                len += 1;
            }
        }
        if len < 3 {
            continue;
        }
        let mut screen = [ScreenVertex { u: 0.0, v: 0.0, depth: 0.0 }; 4];
        let f = camera.focal_px();
        let (cu, cv) = (camera.width as f64 / 2.0, camera.height as f64 / 2.0);
        for (s, p) in screen.iter_mut().zip(&poly[..len]) {
            // Clipped vertices sit on the near plane up to rounding: project without rejecting.
            let depth = (-p.z).max(camera.near);
            *s = ScreenVertex { u: cu + f * p.x / depth, v: cv - f * p.y / depth, depth };
        }
        for k in 1..len - 1 {
            raster(camera, out, [screen[0], screen[k], screen[k + 1]], rgb);
        }
    }
    for (i, d) in out.depth.iter_mut().enumerate() {
        if !d.is_finite() {
            *d = camera.far as f32;
            out.rgb[i * 3..i * 3 + 3].copy_from_slice(&lighting.background);
        }
    }
}

fn raster(camera: &Camera, out: &mut RgbdImage, mut t: [ScreenVertex; 3], rgb: [u8; 3]) {
    let mut area = edge(&t[0], &t[1], t[2].u, t[2].v);
    if area.abs() < 1e-12 {
        return;
    }
    if area < 0.0 {
        t.swap(1, 2);
        area = -area;
    }
    let (w, h) = (out.width as f64, out.height as f64);
    let umin = t.iter().map(|s| s.u).fold(f64::INFINITY, f64::min).max(0.0);
    let umax = t.iter().map(|s| s.u).fold(f64::NEG_INFINITY, f64::max).min(w);
    let vmin = t.iter().map(|s| s.v).fold(f64::INFINITY, f64::min).max(0.0);
    let vmax = t.iter().map(|s| s.v).fold(f64::NEG_INFINITY, f64::max).min(h);
    if umin >= umax || vmin >= vmax {
        return;
    }
    let edges = [(1, 2), (2, 0), (0, 1)];
    let owns = edges.map(|(a, b)| owns_boundary(&t[a], &t[b]));
    let inv = [1.0 / t[0].depth, 1.0 / t[1].depth, 1.0 / t[2].depth];
    let far = camera.far;
    for py in (vmin.floor() as usize)..(vmax.ceil() as usize).min(out.height) {
        let pv = py as f64 + 0.5;
        for px in (umin.floor() as usize)..(umax.ceil() as usize).min(out.width) {
            let pu = px as f64 + 0.5;
            let mut lambda = [0.0; 3];
            let mut inside = true;
            for (k, &(a, b)) in edges.iter().enumerate() {
                let e = edge(&t[a], &t[b], pu, pv);
                if e < 0.0 || (e == 0.0 && !owns[k]) {
                    inside = false;
                    break;
                }
                lambda[k] = e / area;
            }
            if !inside {
                continue;
            }
            // Depth is not linear in screen space; its reciprocal is.
            let depth = 1.0 / (lambda[0] * inv[0] + lambda[1] * inv[1] + lambda[2] * inv[2]);
            let i = py * out.width + px;
            if depth <= far && (depth as f32) < out.depth[i] {
                out.depth[i] = depth as f32;
                out.rgb[i * 3..i * 3 + 3].copy_from_slice(&rgb);
            }
        }
    }
}
