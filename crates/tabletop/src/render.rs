//! A CPU rasteriser for the RGB-D cameras: flat-coloured triangles, Lambert + ambient shading with
//! one directional light, near-plane clipping, back-face culling, perspective-correct depth, a
//! top-left-style fill rule (shared edges are drawn once) and eye-space depth output in metres.
//! Output buffers are reused across frames; rendering allocates nothing ([`StaticLayer`], a fixed
//! camera's stored view of geometry that never moves, allocates once when made).
//!
//! Every pixel's depth is computed by the same floating-point expressions as a plain per-pixel
//! loop over each triangle's bounding box in list order; the speed comes from testing only the
//! pixels that can change (row spans, skipping provably hidden pixels, the static layer), so the
//! images are bit for bit those of that loop (the unit tests keep it as the reference).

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
    let light = lighting.toward_light.normalize();
    // Back to front, keeping ties to the earlier triangle, is the same image as front to back
    // letting a later triangle win ties (`Ties::Later`): each pixel ends with the earliest of the
    // triangles nearest to it either way. This order draws near things first, so that `raster`
    // can skip most hidden pixels without computing their depth.
    let (depth, rgb) = (&mut out.depth, &mut out.rgb);
    let mark = |_, tri: &Triangle, n: &Vector3<f64>| shaded(tri, n, lighting, &light);
    let put = |i: usize, color: [u8; 3]| rgb[i * 3..i * 3 + 3].copy_from_slice(&color);
    draw(camera, triangles.iter().enumerate().rev(), Ties::Later, depth, mark, put);
    fill_background(camera, lighting, out);
}

/// A fixed camera's view of triangles that never move (the desk): its depth image and, per
/// pixel, which triangle is seen. [`render_over`] starts a frame from it instead of drawing those
/// triangles again; their colours are taken from the frame's own list, so lights may change.
#[derive(Clone, Debug)]
pub struct StaticLayer {
    camera: Camera,
    triangles: Vec<[Point3<f64>; 3]>,
    depth: Vec<f32>,
    /// Index into `triangles`, or `NONE`.
    seen: Vec<u16>,
}

impl StaticLayer {
    const NONE: u16 = u16::MAX;

    /// `camera`'s view of `triangles` (at most 65535; their colours do not matter).
    pub fn new(camera: &Camera, triangles: &[Triangle]) -> Self {
        assert!(triangles.len() < usize::from(Self::NONE), "too many static triangles");
        let pixels = camera.width * camera.height;
        let (mut depth, mut seen) = (vec![f32::INFINITY; pixels], vec![Self::NONE; pixels]);
        // As in `render`: back to front, ties to the later-drawn (earlier-listed) triangle.
        let mark = |k: usize, _: &Triangle, _: &Vector3<f64>| k as u16;
        let put = |i: usize, k: u16| seen[i] = k;
        draw(camera, triangles.iter().enumerate().rev(), Ties::Later, &mut depth, mark, put);
        Self { camera: *camera, triangles: triangles.iter().map(|t| t.v).collect(), depth, seen }
    }

    /// How many triangles the layer holds: the prefix of a frame's list it stands for.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// Whether the layer holds no triangles.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }
}

/// [`render`] through the layer's camera, with `triangles` starting with the layer's triangles
/// (the same vertices; colours may differ): bit for bit the same image, drawing only the rest.
pub fn render_over(layer: &StaticLayer, triangles: &[Triangle], lighting: &Lighting, out: &mut RgbdImage) {
    let camera = &layer.camera;
    let (fixed, rest) = triangles.split_at(layer.len());
    assert!(fixed.iter().zip(&layer.triangles).all(|(t, v)| t.v == *v), "not the layer's triangles");
    if out.width != camera.width || out.height != camera.height {
        *out = RgbdImage::for_camera(camera);
    }
    let light = lighting.toward_light.normalize();
    // The layer's pixels in this frame's colours of its triangles (shaded once per run of
    // pixels showing the same triangle).
    out.depth.copy_from_slice(&layer.depth);
    let mut last = (StaticLayer::NONE, [0; 3]);
    for (c, &k) in out.rgb.chunks_exact_mut(3).zip(&layer.seen) {
        if k == StaticLayer::NONE {
            continue;
        }
        if k != last.0 {
            let tri = &fixed[usize::from(k)];
            let n = (tri.v[1] - tri.v[0]).cross(&(tri.v[2] - tri.v[0]));
            last = (k, shaded(tri, &n, lighting, &light));
        }
        c.copy_from_slice(&last.1);
    }
    // Then the rest in list order, the earlier triangle keeping ties: what drawing the whole list
    // front to back does once the layer's triangles are drawn.
    let (depth, rgb) = (&mut out.depth, &mut out.rgb);
    let mark = |_, tri: &Triangle, n: &Vector3<f64>| shaded(tri, n, lighting, &light);
    let put = |i: usize, color: [u8; 3]| rgb[i * 3..i * 3 + 3].copy_from_slice(&color);
    draw(camera, rest.iter().enumerate(), Ties::Earlier, depth, mark, put);
    fill_background(camera, lighting, out);
}

/// Which of two triangles at the same depth keeps a pixel.
#[derive(Clone, Copy, PartialEq)]
enum Ties {
    /// The one drawn first.
    Earlier,
    /// The one drawn later.
    Later,
}

/// Flat Lambert + ambient colour of `tri` with (unnormalised) normal `n`.
fn shaded(tri: &Triangle, n: &Vector3<f64>, lighting: &Lighting, light: &Vector3<f64>) -> [u8; 3] {
    let shade = lighting.ambient + lighting.diffuse * (n.normalize().dot(light).max(0.0) as f32);
    tri.color.map(|c| (c * shade).clamp(0.0, 1.0) * 255.0 + 0.5).map(|c| c as u8)
}

/// Pixels nothing was drawn on: the far depth and the background colour.
fn fill_background(camera: &Camera, lighting: &Lighting, out: &mut RgbdImage) {
    for (d, c) in out.depth.iter_mut().zip(out.rgb.chunks_exact_mut(3)) {
        if !d.is_finite() {
            *d = camera.far as f32;
            c.copy_from_slice(&lighting.background);
        }
    }
}

/// Cull, clip and project each front-facing triangle in `triangles`' order and rasterise it into
/// `depth` (`camera`'s size): `put(pixel, mark(index, tri, normal))` for each pixel it wins.
fn draw<'a, M: Copy>(
    camera: &Camera,
    triangles: impl Iterator<Item = (usize, &'a Triangle)>,
    ties: Ties,
    depth: &mut [f32],
    mark: impl Fn(usize, &Triangle, &Vector3<f64>) -> M,
    mut put: impl FnMut(usize, M),
) {
    let view = camera.view();
    for (index, tri) in triangles {
        let n = (tri.v[1] - tri.v[0]).cross(&(tri.v[2] - tri.v[0]));
        if n.dot(&(camera.eye - tri.v[0])) <= 0.0 {
            continue; // back face (or edge-on)
        }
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
        let m = mark(index, tri, &n);
        let mut paint = |i| put(i, m);
        // The clipped polygon's fan, in drawing order too.
        let mut fan =
            |k: usize| raster(camera, depth, [screen[0], screen[k], screen[k + 1]], ties, &mut paint);
        match ties {
            Ties::Earlier => (1..len - 1).for_each(&mut fan),
            Ties::Later => (1..len - 1).rev().for_each(&mut fan),
        }
    }
}

/// Rasterise one screen-space triangle into `depth` (`camera`'s size) where it is nearer (or as
/// near, with `Ties::Later`), calling `paint` with each pixel it takes.
fn raster(
    camera: &Camera,
    depth: &mut [f32],
    mut t: [ScreenVertex; 3],
    ties: Ties,
    paint: &mut impl FnMut(usize),
) {
    let mut area = edge(&t[0], &t[1], t[2].u, t[2].v);
    if area.abs() < 1e-12 {
        return;
    }
    if area < 0.0 {
        t.swap(1, 2);
        area = -area;
    }
    let fold =
        |f: fn(&ScreenVertex) -> f64, init: f64, pick: fn(f64, f64) -> f64| t.iter().map(f).fold(init, pick);
    let (u_lo, u_hi) = (fold(|s| s.u, f64::INFINITY, f64::min), fold(|s| s.u, f64::NEG_INFINITY, f64::max));
    let (v_lo, v_hi) = (fold(|s| s.v, f64::INFINITY, f64::min), fold(|s| s.v, f64::NEG_INFINITY, f64::max));
    let (w, h) = (camera.width as f64, camera.height as f64);
    let (umin, umax, vmin, vmax) = (u_lo.max(0.0), u_hi.min(w), v_lo.max(0.0), v_hi.min(h));
    if umin >= umax || vmin >= vmax {
        return;
    }
    let edges = [(1, 2), (2, 0), (0, 1)];
    let owns = edges.map(|(a, b)| owns_boundary(&t[a], &t[b]));
    // `edge(a, b, u, v)` split into its row part and its column factor: the same two products
    // and one subtraction per pixel, so every edge value is bit-identical to `edge`'s.
    let du = edges.map(|(a, b)| t[b].u - t[a].u);
    let dv = edges.map(|(a, b)| t[b].v - t[a].v);
    let au = edges.map(|(a, _)| t[a].u);
    let av = edges.map(|(a, _)| t[a].v);
    // Only for estimating where a row crosses an edge.
    let rdv = dv.map(|d| 1.0 / d);
    let inv = [1.0 / t[0].depth, 1.0 / t[1].depth, 1.0 / t[2].depth];
    let far = camera.far;
    // Bound on how far a computed reciprocal depth is off the exact (affine) one, for
    // `hidden_threshold`: the edge values and the area are each off by a few ulps of products of
    // at most the triangle's screen extents (pixel centres lie within a pixel of its bounding
    // box), so the weights by a few ulps of `products / area` each, plus the roundings of the
    // weighted sum; all times the largest vertex reciprocal depth, and counted generously.
    let (width, height) = (u_hi - u_lo, v_hi - v_lo);
    let products = width * (height + 1.0) + height * (width + 1.0);
    let max_inv = inv.iter().fold(0.0f64, |m, &x| m.max(x));
    let bound = 64.0 * f64::EPSILON * (products / area + 1.0) * max_inv;
    let (px_lo, px_hi) = (umin.floor() as usize, (umax.ceil() as usize).min(camera.width));
    for py in (vmin.floor() as usize)..(vmax.ceil() as usize).min(camera.height) {
        let pv = py as f64 + 0.5;
        let row = [0, 1, 2].map(|k| du[k] * (pv - av[k]));
        // (`px as u32` converts in one instruction; the value is the same.)
        let e = |k: usize, px: usize| row[k] - dv[k] * ((px as u32 as f64 + 0.5) - au[k]);
        let holds = |k: usize, px: usize| {
            let e = e(k, px);
            !(e < 0.0 || (e == 0.0 && !owns[k]))
        };
        // Along a row each edge value is monotone in the column (every operation rounds
        // monotonically), so each edge's pixels are a prefix or a suffix of the row and the
        // triangle's a span: find its ends from the line's crossing, then step to the exact
        // boundary with the same test as per pixel. Pixels outside it are never tested.
        let (mut lo, mut hi) = (px_lo, px_hi);
        for k in 0..3 {
            if lo >= hi {
                break;
            }
            if dv[k] == 0.0 {
                if !holds(k, lo) {
                    hi = lo;
                }
                continue;
            }
            // The first column past the edge's zero crossing, estimated (NaN goes to `lo`) and
            // clamped into the span; usually exact, so each check below runs once.
            let cross = au[k] + row[k] * rdv[k] - 0.5;
            // (Truncation is the floor of these non-negative values.)
            let clamp = |x: f64| x.max(lo as f64).min(hi as f64);
            if dv[k] > 0.0 {
                // Values fall along the row: the edge holds on a prefix [lo, c).
                let x = clamp(cross);
                let mut c = x as u32 as usize;
                c += usize::from((c as f64) < x);
                if c > lo && !holds(k, c - 1) {
                    c -= 1;
                    while c > lo && !holds(k, c - 1) {
                        c -= 1;
                    }
                } else {
                    while c < hi && holds(k, c) {
                        c += 1;
                    }
                }
                hi = c;
            } else {
                // Values rise: the edge holds on a suffix [c, hi).
                let mut c = clamp(cross + 1.0) as u32 as usize;
                if c < hi && !holds(k, c) {
                    c += 1;
                    while c < hi && !holds(k, c) {
                        c += 1;
                    }
                } else {
                    while c > lo && holds(k, c - 1) {
                        c -= 1;
                    }
                }
                lo = c;
            }
        }
        if lo >= hi {
            continue;
        }
        let depth_at = |px: usize| {
            let lambda = [e(0, px) / area, e(1, px) / area, e(2, px) / area];
            // Depth is not linear in screen space; its reciprocal is.
            1.0 / (lambda[0] * inv[0] + lambda[1] * inv[1] + lambda[2] * inv[2])
        };
        let hidden_below = hidden_threshold(depth_at(lo).min(depth_at(hi - 1)), bound);
        let i = py * camera.width;
        for (px, d) in (lo..hi).zip(&mut depth[i + lo..i + hi]) {
            if *d < hidden_below {
                continue; // nearer than any depth this triangle has in this span
            }
            let z = depth_at(px);
            let wins = match ties {
                Ties::Earlier => (z as f32) < *d,
                Ties::Later => (z as f32) <= *d,
            };
            if z <= far && wins {
                *d = z as f32;
                paint(i + px);
            }
        }
    }
}

/// A stored depth below this is nearer than any depth [`raster`] computes in a row span whose end
/// pixels' computed depths are at least `nearest_end`, given `bound` on the error of a computed
/// reciprocal depth; −∞ (skip nothing) where that error is not small.
///
/// Why it is safe: the exact reciprocal depth is affine along a row, so over a span it is largest
/// at an end; the computed one is within `bound` of it everywhere. So no pixel of the span computes
/// a reciprocal depth above the ends' largest plus twice `bound`, i.e. a depth below `nearest_end`
/// by more than a relative `2 * bound * nearest_end` (< 1e-6 here) and a few ulps. The threshold
/// sits 1e-4 below `nearest_end`, and rounding to f32 keeps the order.
fn hidden_threshold(nearest_end: f64, bound: f64) -> f32 {
    let slack = 2.0 * bound * nearest_end;
    if slack.is_nan() || slack >= 1e-6 {
        return f32::NEG_INFINITY;
    }
    (nearest_end * (1.0 - 1e-4)) as f32
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::World;

    /// The plain rasteriser these functions must match bit for bit: every pixel of each
    /// triangle's bounding box tested, triangles in list order, the earlier keeping ties.
    fn reference(camera: &Camera, triangles: &[Triangle], lighting: &Lighting) -> RgbdImage {
        let mut out = RgbdImage::for_camera(camera);
        out.depth.fill(f32::INFINITY);
        let light = lighting.toward_light.normalize();
        let view = camera.view();
        for tri in triangles {
            let n = (tri.v[1] - tri.v[0]).cross(&(tri.v[2] - tri.v[0]));
            if n.dot(&(camera.eye - tri.v[0])) <= 0.0 {
                continue;
            }
            let rgb = shaded(tri, &n, lighting, &light);
            let eye = tri.v.map(|p| view * p);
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
                    poly[len] = a + (b - a) * (da / (da - db));
                    len += 1;
                }
            }
            if len < 3 {
                continue;
            }
            let f = camera.focal_px();
            let (cu, cv) = (camera.width as f64 / 2.0, camera.height as f64 / 2.0);
            let screen = poly.map(|p| {
                let depth = (-p.z).max(camera.near);
                ScreenVertex { u: cu + f * p.x / depth, v: cv - f * p.y / depth, depth }
            });
            for k in 1..len - 1 {
                let mut t = [screen[0], screen[k], screen[k + 1]];
                let mut area = edge(&t[0], &t[1], t[2].u, t[2].v);
                if area.abs() < 1e-12 {
                    continue;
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
                    continue;
                }
                let edges = [(1, 2), (2, 0), (0, 1)];
                let owns = edges.map(|(a, b)| owns_boundary(&t[a], &t[b]));
                let inv = t.map(|s| 1.0 / s.depth);
                for py in (vmin.floor() as usize)..(vmax.ceil() as usize).min(out.height) {
                    for px in (umin.floor() as usize)..(umax.ceil() as usize).min(out.width) {
                        let (pu, pv) = (px as f64 + 0.5, py as f64 + 0.5);
                        let e = edges.map(|(a, b)| edge(&t[a], &t[b], pu, pv));
                        if (0..3).any(|k| e[k] < 0.0 || (e[k] == 0.0 && !owns[k])) {
                            continue;
                        }
                        let l = e.map(|e| e / area);
                        let depth = 1.0 / (l[0] * inv[0] + l[1] * inv[1] + l[2] * inv[2]);
                        let i = py * out.width + px;
                        if depth <= camera.far && (depth as f32) < out.depth[i] {
                            out.depth[i] = depth as f32;
                            out.rgb[i * 3..i * 3 + 3].copy_from_slice(&rgb);
                        }
                    }
                }
            }
        }
        fill_background(camera, lighting, &mut out);
        out
    }

    fn same(a: &RgbdImage, b: &RgbdImage) -> bool {
        a.rgb == b.rgb && a.depth.iter().map(|d| d.to_bits()).eq(b.depth.iter().map(|d| d.to_bits()))
    }

    #[test]
    fn render_and_the_static_layer_match_the_plain_rasteriser_bit_for_bit() {
        let world = World::new(None);
        let (mut tris, lighting) = (Vec::new(), Lighting::default());
        world.push_triangles(&mut tris);
        let hand = world.arm().frames(&world.joints()).hand;
        let fixed = Camera::static_camera();
        // The static camera, the gripper camera, and one right at the desk (near-plane clipping).
        let close =
            Camera { eye: Point3::new(0.0, -0.25, 0.47), target: Point3::new(0.0, 0.1, 0.44), ..fixed };
        let mut out = RgbdImage::new(1, 1);
        for camera in [fixed, Camera::gripper_camera(&hand), close] {
            render(&camera, &tris, &lighting, &mut out);
            assert!(same(&out, &reference(&camera, &tris, &lighting)));
        }
        // Over a static layer of the first boxes, with their colours changed after it was made.
        let layer = StaticLayer::new(&fixed, &tris[..240]);
        for t in &mut tris[..240] {
            t.color = [t.color[1], t.color[2], t.color[0]];
        }
        render_over(&layer, &tris, &lighting, &mut out);
        assert!(same(&out, &reference(&fixed, &tris, &lighting)));
    }
}
