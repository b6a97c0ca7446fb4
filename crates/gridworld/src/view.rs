//! The agent's egocentric view (Minigrid's `gen_obs_grid`): which cell codes it sees where.
//!
//! View cell `(vx, vy)` is the world cell `agent + f * (V-1-vy) + r * (vx - V/2)` with `f` the
//! facing vector and `r` the vector to the agent's right, so the agent sits at `(V/2, V-1)` looking
//! towards `vy = 0`. Cells outside the world are grey walls. Occlusion follows
//! [`crate::visibility`]; the agent's own cell shows the carried object (or nothing).

use crate::object::{code_encoding, code_transparent, CellCode, EMPTY_CODE, OUTSIDE_WALL_CODE};
use crate::visibility::{process_vis_rows, MAX_ROW_BITS};

/// Largest supported view side (one 64-bit mask per view row).
pub const MAX_VIEW_SIZE: usize = MAX_ROW_BITS;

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
    /// Buffers for a `size x size` view (`3 <= size <= MAX_VIEW_SIZE`, odd; checked by the env).
    pub fn new(size: usize) -> Self {
        Self {
            size,
            codes: vec![EMPTY_CODE; size * size],
            transparent: vec![0; size],
            seen: vec![0; size],
        }
    }

    /// View side.
    #[inline]
    pub fn size(&self) -> usize {
        self.size
    }

    /// Recompute the view. `codes` is the world's row-major cell codes (`w x h`),
    /// `corner` the world position of view cell `(0, 0)`, `f`/`r` the facing and right vectors.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn compute(
        &mut self,
        codes: &[CellCode],
        dims: (i64, i64),
        corner: (i64, i64),
        f: (i64, i64),
        r: (i64, i64),
        carried: CellCode,
        see_through_walls: bool,
    ) {
        // The default view size gets its own copy with the size a constant, so loops unroll.
        match self.size {
            7 => self.compute_sized(7, codes, dims, corner, f, r, carried, see_through_walls),
            v => self.compute_sized(v, codes, dims, corner, f, r, carried, see_through_walls),
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn compute_sized(
        &mut self,
        v: usize,
        codes: &[CellCode],
        (w, h): (i64, i64),
        corner: (i64, i64),
        f: (i64, i64),
        r: (i64, i64),
        carried: CellCode,
        see_through_walls: bool,
    ) {
        // Row by row (vy), so each row's transparency mask builds up in a register.
        let mut row_start = corner;
        for (vy, transparent) in self.transparent.iter_mut().enumerate() {
            let (mut x, mut y) = row_start;
            let mut mask = 0u64;
            for vx in 0..v {
                // One unsigned compare per axis also rejects negative coordinates.
                let inside = (x as u64) < w as u64 && (y as u64) < h as u64;
                let code = if inside {
                    codes[(y * w + x) as usize]
                } else {
                    OUTSIDE_WALL_CODE
                };
                self.codes[vx * v + vy] = code;
                mask |= (code_transparent(code) as u64) << vx;
                x += r.0;
                y += r.1;
            }
            *transparent = mask;
            row_start = (row_start.0 - f.0, row_start.1 - f.1);
        }
        if see_through_walls {
            self.seen.fill((1u64 << v) - 1);
        } else {
            process_vis_rows(v, &self.transparent, &mut self.seen);
        }
        self.codes[(v / 2) * v + v - 1] = carried;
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
