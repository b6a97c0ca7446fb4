//! Minigrid's tile rasteriser, reproduced pixel for pixel, and a per-tile-size sprite cache.
//!
//! A tile is drawn at three times its size (3x3 supersampling), each shape painting the sub-pixels
//! whose centres satisfy its predicate, then averaged down. The float arithmetic deliberately mirrors
//! numpy's (float32 vertices, float64 queries, two successive means, truncation on store) so that
//! every pixel equals Minigrid's.

use crate::object::{Color, ObjectType};

/// Sub-pixels per tile side per pixel (Minigrid's `subdivs`).
const SUBDIVS: usize = 3;
const GRID_LINE: [u8; 3] = [100, 100, 100];
const BLACK: [u8; 3] = [0, 0, 0];
const AGENT_RED: [u8; 3] = [255, 0, 0];
const LAVA_ORANGE: [u8; 3] = [255, 128, 0];

/// A supersampled RGB canvas for one tile.
struct Canvas {
    side: usize,
    px: Vec<u8>,
}

impl Canvas {
    fn new(side: usize) -> Self {
        Self { side, px: vec![0; side * side * 3] }
    }

    /// Paint every sub-pixel whose centre, in normalised tile coordinates, satisfies `inside`.
    fn fill(&mut self, inside: impl Fn(f64, f64) -> bool, color: [u8; 3]) {
        let s = self.side as f64;
        for y in 0..self.side {
            let yf = (y as f64 + 0.5) / s;
            for x in 0..self.side {
                let xf = (x as f64 + 0.5) / s;
                if inside(xf, yf) {
                    let o = (y * self.side + x) * 3;
                    self.px[o..o + 3].copy_from_slice(&color);
                }
            }
        }
    }

    /// Blend 30% towards white, truncating (Minigrid's `highlight_img`).
    fn highlight(&mut self) {
        for v in &mut self.px {
            *v = (*v as f64 + 0.3 * (255 - *v) as f64) as u8;
        }
    }

    /// Average each 3x3 block: mean over x then over y in float64, truncated (Minigrid's `downsample`).
    fn downsample(&self, tile_size: usize) -> Vec<u8> {
        let mut out = vec![0; tile_size * tile_size * 3];
        for ty in 0..tile_size {
            for tx in 0..tile_size {
                for ch in 0..3 {
                    let mut row_means = [0f64; SUBDIVS];
                    for (sy, m) in row_means.iter_mut().enumerate() {
                        let y = ty * SUBDIVS + sy;
                        let mut sum = 0f64;
                        for sx in 0..SUBDIVS {
                            let x = tx * SUBDIVS + sx;
                            sum += self.px[(y * self.side + x) * 3 + ch] as f64;
                        }
                        *m = sum / SUBDIVS as f64;
                    }
                    let mean = row_means.iter().fold(0f64, |a, b| a + b) / SUBDIVS as f64;
                    out[(ty * tile_size + tx) * 3 + ch] = mean as u8;
                }
            }
        }
        out
    }
}

fn rect(xmin: f64, xmax: f64, ymin: f64, ymax: f64) -> impl Fn(f64, f64) -> bool {
    move |x, y| x >= xmin && x <= xmax && y >= ymin && y <= ymax
}

fn circle(cx: f64, cy: f64, r: f64) -> impl Fn(f64, f64) -> bool {
    move |x, y| (x - cx) * (x - cx) + (y - cy) * (y - cy) <= r * r
}

/// Segment of half-width `r`; the endpoints are float32 as in Minigrid, queries float64.
fn line(x0: f64, y0: f64, x1: f64, y1: f64, r: f64) -> impl Fn(f64, f64) -> bool {
    let p0 = [x0 as f32, y0 as f32];
    let p1 = [x1 as f32, y1 as f32];
    let d = [p1[0] - p0[0], p1[1] - p0[1]];
    let dist = (d[0] * d[0] + d[1] * d[1]).sqrt();
    let dir = [d[0] / dist, d[1] / dist];
    let (xmin, xmax) = (x0.min(x1) - r, x0.max(x1) + r);
    let (ymin, ymax) = (y0.min(y1) - r, y0.max(y1) + r);
    move |x, y| {
        if x < xmin || x > xmax || y < ymin || y > ymax {
            return false;
        }
        let pq = [x - p0[0] as f64, y - p0[1] as f64];
        let a = (pq[0] * dir[0] as f64 + pq[1] * dir[1] as f64).clamp(0.0, dist as f64);
        let p = [p0[0] as f64 + a * dir[0] as f64, p0[1] as f64 + a * dir[1] as f64];
        let (dx, dy) = (x - p[0], y - p[1]);
        (dx * dx + dy * dy).sqrt() <= r
    }
}

/// Barycentric triangle test with numpy's mixed float32/float64 promotion.
fn triangle(a: (f64, f64), b: (f64, f64), c: (f64, f64)) -> impl Fn(f64, f64) -> bool {
    let a = [a.0 as f32, a.1 as f32];
    let b = [b.0 as f32, b.1 as f32];
    let c = [c.0 as f32, c.1 as f32];
    let v0 = [c[0] - a[0], c[1] - a[1]];
    let v1 = [b[0] - a[0], b[1] - a[1]];
    let dot00 = v0[0] * v0[0] + v0[1] * v0[1];
    let dot01 = v0[0] * v1[0] + v0[1] * v1[1];
    let dot11 = v1[0] * v1[0] + v1[1] * v1[1];
    let inv_denom = (1.0 / (dot00 * dot11 - dot01 * dot01)) as f64;
    let (dot00, dot01, dot11) = (dot00 as f64, dot01 as f64, dot11 as f64);
    let v0 = [v0[0] as f64, v0[1] as f64];
    let v1 = [v1[0] as f64, v1[1] as f64];
    move |x, y| {
        let v2 = [x - a[0] as f64, y - a[1] as f64];
        let dot02 = v0[0] * v2[0] + v0[1] * v2[1];
        let dot12 = v1[0] * v2[0] + v1[1] * v2[1];
        let u = (dot11 * dot02 - dot01 * dot12) * inv_denom;
        let v = (dot00 * dot12 - dot01 * dot02) * inv_denom;
        u >= 0.0 && v >= 0.0 && (u + v) < 1.0
    }
}

/// `inside` rotated by `theta` about `(cx, cy)` (Minigrid's `rotate_fn`).
fn rotated(inside: impl Fn(f64, f64) -> bool, cx: f64, cy: f64, theta: f64) -> impl Fn(f64, f64) -> bool {
    let (c, s) = ((-theta).cos(), (-theta).sin());
    move |x, y| {
        let (dx, dy) = (x - cx, y - cy);
        inside(cx + dx * c - dy * s, cy + dy * c + dx * s)
    }
}

fn scaled(color: [u8; 3], k: f64) -> [u8; 3] {
    color.map(|v| (k * v as f64) as u8)
}

/// Draw the object encoded by `enc` (type, colour, state) onto the canvas.
fn draw_object(cv: &mut Canvas, enc: [u8; 3]) {
    let Some(kind) = ObjectType::from_index(enc[0]) else {
        return;
    };
    let c = Color::from_index(enc[1]).unwrap_or(Color::Red).rgb();
    match kind {
        ObjectType::Wall | ObjectType::Goal => cv.fill(rect(0.0, 1.0, 0.0, 1.0), c),
        ObjectType::Floor => cv.fill(rect(0.031, 1.0, 0.031, 1.0), c.map(|v| (v as f64 / 2.0) as u8)),
        ObjectType::Lava => {
            cv.fill(rect(0.0, 1.0, 0.0, 1.0), LAVA_ORANGE);
            for i in 0..3 {
                let ylo = 0.3 + 0.2 * i as f64;
                let yhi = 0.4 + 0.2 * i as f64;
                cv.fill(line(0.1, ylo, 0.3, yhi, 0.03), BLACK);
                cv.fill(line(0.3, yhi, 0.5, ylo, 0.03), BLACK);
                cv.fill(line(0.5, ylo, 0.7, yhi, 0.03), BLACK);
                cv.fill(line(0.7, yhi, 0.9, ylo, 0.03), BLACK);
            }
        }
        ObjectType::Door => match enc[2] {
            0 => {
                cv.fill(rect(0.88, 1.0, 0.0, 1.0), c);
                cv.fill(rect(0.92, 0.96, 0.04, 0.96), BLACK);
            }
            2 => {
                cv.fill(rect(0.0, 1.0, 0.0, 1.0), c);
                cv.fill(rect(0.06, 0.94, 0.06, 0.94), scaled(c, 0.45));
                cv.fill(rect(0.52, 0.75, 0.50, 0.56), c);
            }
            _ => {
                cv.fill(rect(0.0, 1.0, 0.0, 1.0), c);
                cv.fill(rect(0.04, 0.96, 0.04, 0.96), BLACK);
                cv.fill(rect(0.08, 0.92, 0.08, 0.92), c);
                cv.fill(rect(0.12, 0.88, 0.12, 0.88), BLACK);
                cv.fill(circle(0.75, 0.50, 0.08), c);
            }
        },
        ObjectType::Key => {
            cv.fill(rect(0.50, 0.63, 0.31, 0.88), c);
            cv.fill(rect(0.38, 0.50, 0.59, 0.66), c);
            cv.fill(rect(0.38, 0.50, 0.81, 0.88), c);
            cv.fill(circle(0.56, 0.28, 0.190), c);
            cv.fill(circle(0.56, 0.28, 0.064), BLACK);
        }
        ObjectType::Ball => cv.fill(circle(0.5, 0.5, 0.31), c),
        ObjectType::Box => {
            cv.fill(rect(0.12, 0.88, 0.12, 0.88), c);
            cv.fill(rect(0.18, 0.82, 0.18, 0.82), BLACK);
            cv.fill(rect(0.16, 0.84, 0.47, 0.53), c);
        }
        ObjectType::Unseen | ObjectType::Empty | ObjectType::Agent => {}
    }
}

/// Rasterise one tile: `enc` is the cell's encoding (`None` = empty), `agent_dir` the agent drawn
/// on it, if any. Returns `tile_size * tile_size * 3` bytes, row-major RGB.
pub fn render_tile(
    enc: Option<[u8; 3]>,
    agent_dir: Option<u8>,
    highlight: bool,
    tile_size: usize,
) -> Vec<u8> {
    let mut cv = Canvas::new(tile_size * SUBDIVS);
    cv.fill(rect(0.0, 0.031, 0.0, 1.0), GRID_LINE);
    cv.fill(rect(0.0, 1.0, 0.0, 0.031), GRID_LINE);
    if let Some(enc) = enc {
        draw_object(&mut cv, enc);
    }
    if let Some(dir) = agent_dir {
        let tri = triangle((0.12, 0.19), (0.87, 0.50), (0.12, 0.81));
        let theta = 0.5 * std::f64::consts::PI * dir as f64;
        cv.fill(rotated(tri, 0.5, 0.5, theta), AGENT_RED);
    }
    if highlight {
        cv.highlight();
    }
    cv.downsample(tile_size)
}

/// Number of distinct tile keys: (11 types x 6 colours x 3 states) x (no agent + 4 dirs) x highlight.
const NUM_KEYS: usize = 11 * 6 * 3 * 5 * 2;

/// Dense index of a tile key; empty cells use the `Empty` encoding `(1, 0, 0)`.
#[inline]
fn key_index(enc: [u8; 3], agent_dir: Option<u8>, highlight: bool) -> usize {
    let obj = (enc[0] as usize * 6 + enc[1] as usize) * 3 + enc[2] as usize;
    let agent = agent_dir.map_or(0, |d| d as usize + 1);
    (obj * 5 + agent) * 2 + highlight as usize
}

/// Rendered tiles for one tile size, filled lazily; keyed like Minigrid's cache (encoding, agent
/// direction, highlight), so it is exact.
#[derive(Clone, Debug)]
pub struct TileCache {
    tile_size: usize,
    tiles: Vec<Option<Box<[u8]>>>,
}

impl TileCache {
    /// An empty cache for tiles of `tile_size` pixels. Panics if `tile_size` is 0.
    pub fn new(tile_size: usize) -> Self {
        assert!(tile_size > 0, "tile_size must be positive");
        Self { tile_size, tiles: vec![None; NUM_KEYS] }
    }

    /// Tile side in pixels.
    pub fn tile_size(&self) -> usize {
        self.tile_size
    }

    /// The tile for a cell encoding (`(1, 0, 0)` for empty), rasterising it on first use.
    /// `enc` must be an encoding a world object produces (type <= 10, colour < 6, state < 3).
    #[inline]
    pub fn tile(&mut self, enc: [u8; 3], agent_dir: Option<u8>, highlight: bool) -> &[u8] {
        let ts = self.tile_size;
        self.tiles[key_index(enc, agent_dir, highlight)].get_or_insert_with(|| {
            let obj = if enc[0] == ObjectType::Empty as u8 { None } else { Some(enc) };
            render_tile(obj, agent_dir, highlight, ts).into_boxed_slice()
        })
    }
}

/// The last frame drawn at one (tile size, columns, rows), with the tile key of every cell, so a
/// redraw only repaints cells whose key changed and then copies the frame out in one go.
#[derive(Clone, Debug)]
struct FrameCache {
    tile_size: usize,
    cols: usize,
    rows: usize,
    /// Tile key per cell, row-major; `usize::MAX` until first drawn.
    keys: Vec<usize>,
    pixels: Vec<u8>,
}

/// Tile caches for every tile size in use, and the last frame of each frame shape.
#[derive(Clone, Debug, Default)]
pub struct Renderer {
    caches: Vec<TileCache>,
    frames: Vec<FrameCache>,
}

impl Renderer {
    /// A renderer with no cached tiles.
    pub fn new() -> Self {
        Self::default()
    }

    /// The cache for `tile_size`, created on first use.
    pub fn cache(&mut self, tile_size: usize) -> &mut TileCache {
        let i = self.cache_index(tile_size);
        &mut self.caches[i]
    }

    fn cache_index(&mut self, tile_size: usize) -> usize {
        match self.caches.iter().position(|c| c.tile_size == tile_size) {
            Some(i) => i,
            None => {
                self.caches.push(TileCache::new(tile_size));
                self.caches.len() - 1
            }
        }
    }

    /// Draw a `cols x rows` grid of tiles; returns the frame (`rows*ts x cols*ts x 3`, row-major
    /// RGB), which stays valid until the next draw. `cell(i, j)` gives each cell's encoding, agent
    /// direction and highlight flag.
    pub fn draw_grid(
        &mut self,
        tile_size: usize,
        cols: usize,
        rows: usize,
        mut cell: impl FnMut(usize, usize) -> ([u8; 3], Option<u8>, bool),
    ) -> &[u8] {
        let row_bytes = cols * tile_size * 3;
        let fi =
            match self.frames.iter().position(|f| (f.tile_size, f.cols, f.rows) == (tile_size, cols, rows)) {
                Some(i) => i,
                None => {
                    self.frames.push(FrameCache {
                        tile_size,
                        cols,
                        rows,
                        keys: vec![usize::MAX; cols * rows],
                        pixels: vec![0; rows * tile_size * row_bytes],
                    });
                    self.frames.len() - 1
                }
            };
        let ci = self.cache_index(tile_size);
        let (frame, cache) = (&mut self.frames[fi], &mut self.caches[ci]);
        for j in 0..rows {
            for i in 0..cols {
                let (enc, dir, hl) = cell(i, j);
                let key = key_index(enc, dir, hl);
                if frame.keys[j * cols + i] == key {
                    continue;
                }
                frame.keys[j * cols + i] = key;
                let tile = cache.tile(enc, dir, hl);
                for ty in 0..tile_size {
                    let src = &tile[ty * tile_size * 3..(ty + 1) * tile_size * 3];
                    let o = (j * tile_size + ty) * row_bytes + i * tile_size * 3;
                    frame.pixels[o..o + tile_size * 3].copy_from_slice(src);
                }
            }
        }
        &frame.pixels
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Goldens from the spec (§4.1), measured with Minigrid.
    #[test]
    fn empty_tile_edges_match_minigrid() {
        let t = render_tile(None, None, false, 8);
        assert_eq!(t[0], 55);
        assert_eq!(t[3], 33);
        assert_eq!(t[8 * 3], 33);
        assert_eq!(t[(8 + 1) * 3], 0);
        let t = render_tile(None, None, false, 32);
        assert!(t[..32 * 3].iter().all(|&v| v == 100));
        assert_eq!(t[(32 + 1) * 3], 0);
    }

    #[test]
    fn cache_returns_the_rasterised_tile() {
        let mut c = TileCache::new(8);
        let direct = render_tile(Some([5, 0, 0]), Some(2), true, 8);
        assert_eq!(c.tile([5, 0, 0], Some(2), true), &direct[..]);
        assert_eq!(c.tile([5, 0, 0], Some(2), true), &direct[..]);
    }
}
