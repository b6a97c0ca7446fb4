//! The agent's egocentric view (Minigrid's `gen_obs_grid`): which cell codes it sees where.
//!
//! View cell `(vx, vy)` is the world cell `agent + f * (V-1-vy) + r * (vx - V/2)` with `f` the
//! facing vector and `r` the vector to the agent's right, so the agent sits at `(V/2, V-1)` looking
//! towards `vy = 0`. Cells outside the world are grey walls. Occlusion follows
//! [`crate::visibility`]; the agent's own cell shows the carried object (or nothing).

use crate::grid::CodeMap;
use crate::object::{code_encoding, CellCode, EMPTY_CODE};
use crate::visibility::{process_vis_rows, MAX_ROW_BITS};

/// Largest supported view side (one 64-bit mask per view row).
pub const MAX_VIEW_SIZE: usize = MAX_ROW_BITS;

/// Where a view lies in the world.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ViewPose {
    /// World position of view cell `(0, 0)` (far left).
    pub corner: (i64, i64),
    /// The agent's facing vector.
    pub forward: (i64, i64),
    /// The vector to the agent's right.
    pub right: (i64, i64),
}

/// Scratch buffers for one view, reused across steps so the hot path never allocates.
#[derive(Clone, Debug)]
pub struct View {
    size: usize,
    /// `[vx][vy]`: the code of what stands there, before occlusion.
    codes: Vec<CellCode>,
    /// Per view row `vy`: bit `vx` set if the cell lets sight through.
    transparent: Vec<u64>,
    /// Per view row `vy`: bit `vx` set if the agent sees the cell.
    seen: Vec<u64>,
}

impl View {
    /// Buffers for a `size x size` view. Panics unless `size` is odd and in `3..=MAX_VIEW_SIZE`
    /// (`GridEnv` checks this and returns an error first).
    pub fn new(size: usize) -> Self {
        assert!(size % 2 == 1 && (3..=MAX_VIEW_SIZE).contains(&size), "invalid view size {size}");
        Self { size, codes: vec![EMPTY_CODE; size * size], transparent: vec![0; size], seen: vec![0; size] }
    }

    /// View side.
    #[inline]
    pub fn size(&self) -> usize {
        self.size
    }

    /// Recompute the view from the world's codes. Panics if the view reaches past the codes'
    /// margin (the env keeps the margin at least `V - 1`).
    #[inline]
    pub fn compute(&mut self, codes: &CodeMap, pose: ViewPose, carried: CellCode, see_through_walls: bool) {
        // The default view size gets its own copy with the size a constant, so loops unroll.
        match self.size {
            7 => self.compute_sized(7, codes, pose, carried, see_through_walls),
            v => self.compute_sized(v, codes, pose, carried, see_through_walls),
        }
    }

    #[inline(always)]
    fn compute_sized(
        &mut self,
        v: usize,
        codes: &CodeMap,
        pose: ViewPose,
        carried: CellCode,
        see_through_walls: bool,
    ) {
        let ViewPose { corner, forward: f, right: r } = pose;
        let data = codes.data();
        let pitch = codes.pitch() as i64;
        let far = (v - 1) as i64;
        let (rx, ry, fx, fy) = (r.0 * far, r.1 * far, f.0 * far, f.1 * far);
        // The view is a rectangle: if its four corners lie in the margin, every cell does.
        assert!(
            codes.in_margin(corner.0, corner.1)
                && codes.in_margin(corner.0 + rx, corner.1 + ry)
                && codes.in_margin(corner.0 - fx, corner.1 - fy)
                && codes.in_margin(corner.0 + rx - fx, corner.1 + ry - fy),
            "the view reaches past the codes' margin of {}",
            codes.pad()
        );
        assert!(self.codes.len() == v * v && self.transparent.len() == v);
        // Steps through the padded array: one view column to the right, one view row nearer.
        let (right, nearer) = (r.1 * pitch + r.0, -(f.1 * pitch + f.0));
        let mut row_start = codes.index(corner.0, corner.1) as i64;
        // Row by row (vy), so each row's transparency mask builds up in a register.
        for (vy, transparent) in self.transparent.iter_mut().enumerate() {
            let mut mask = 0u64;
            for vx in 0..v {
                // SAFETY: the cell lies inside the view rectangle, whose corners were checked to be
                // inside the margin above, and `data` covers the whole margin.
                let code = unsafe { *data.get_unchecked((row_start + vx as i64 * right) as usize) };
                self.codes[vx * v + vy] = code;
                // The transparency byte is exactly 0 or 1.
                mask |= ((code >> 24) as u64) << vx;
            }
            *transparent = mask;
            row_start += nearer;
        }
        if see_through_walls {
            self.seen.fill((1u64 << v) - 1);
        } else {
            process_vis_rows(v, &self.transparent, &mut self.seen);
        }
        self.codes[(v / 2) * v + v - 1] = carried;
    }

    /// Bit `vx` set where the agent sees view cell `(vx, vy)`.
    #[inline]
    pub fn seen_row(&self, vy: usize) -> u64 {
        self.seen[vy]
    }

    /// Whether the agent sees view cell `(vx, vy)`.
    #[inline]
    pub fn seen(&self, vx: usize, vy: usize) -> bool {
        (self.seen[vy] >> vx) & 1 == 1
    }

    /// What the agent sees at `(vx, vy)`: the cell's code, or an empty cell if hidden (Minigrid
    /// blanks hidden cells in the view grid, which is what the agent-view frame draws).
    #[inline]
    pub fn shown_code(&self, vx: usize, vy: usize) -> CellCode {
        if self.seen(vx, vy) {
            self.codes[vx * self.size + vy]
        } else {
            EMPTY_CODE
        }
    }

    /// The observation image: `V x V x 3`, `[vx][vy][channel]`, hidden cells `(0, 0, 0)`.
    #[inline]
    pub fn encode_into(&self, out: &mut [u8]) {
        match self.size {
            7 => self.encode_sized(7, out),
            v => self.encode_sized(v, out),
        }
    }

    #[inline(always)]
    fn encode_sized(&self, v: usize, out: &mut [u8]) {
        let n = v * v;
        assert_eq!(out.len(), 3 * n, "encode_into: wrong buffer length");
        assert!(self.codes.len() == n && self.seen.len() == v);
        let masked = |k: usize| {
            let (vx, vy) = (k / v, k % v);
            // Mask instead of branching: visibility is data-dependent and mispredicts.
            self.codes[k] & (((self.seen[vy] >> vx) & 1) as u32).wrapping_neg()
        };
        // Four-byte stores, each overlapping the next cell's first byte (rewritten right after).
        let mut k = 0;
        for vx in 0..v {
            let seen_bit = |vy: usize| (((self.seen[vy] >> vx) & 1) as u32).wrapping_neg();
            for vy in 0..v {
                if k + 1 < n {
                    let code = self.codes[k] & seen_bit(vy);
                    out[3 * k..3 * k + 4].copy_from_slice(&code.to_le_bytes());
                }
                k += 1;
            }
        }
        out[3 * (n - 1)..].copy_from_slice(&code_encoding(masked(n - 1)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;

    fn pose(corner: (i64, i64)) -> ViewPose {
        ViewPose { corner, forward: (0, -1), right: (1, 0) }
    }

    #[test]
    fn view_inside_the_margin_is_fine() {
        let mut g = Grid::new(5, 5).unwrap();
        g.set_code_padding(6);
        let mut v = View::new(7);
        // Agent at (0, 0) facing north: the view spans x -3..=3, y -6..=0.
        v.compute(g.codes(), pose((-3, -6)), EMPTY_CODE, false);
        assert!(v.seen(3, 6));
    }

    #[test]
    #[should_panic(expected = "margin")]
    fn view_past_the_margin_panics_instead_of_reading_out_of_bounds() {
        let mut g = Grid::new(5, 5).unwrap();
        g.set_code_padding(2);
        let mut v = View::new(7);
        v.compute(g.codes(), pose((-3, -6)), EMPTY_CODE, false);
    }
}
