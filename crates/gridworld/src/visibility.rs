//! Minigrid's occlusion rule (`process_vis`) on the agent's `V x V` view, in two equivalent forms:
//! the cell-by-cell sweep, and a row-at-a-time bitmask version used on the hot path.
//!
//! The view is indexed `[i][j]` with `i` = vx (the agent's left to right) and `j` = vy (far to
//! near); the agent sits at `(V/2, V-1)`. Rows are processed from the agent's row outwards. Within a
//! row, light first sweeps right, then left; a lit transparent cell lights its neighbour in the sweep
//! direction and the two cells diagonally and straight ahead in the next row. Opaque cells (walls,
//! shut doors, the outside) are lit but pass nothing on.

/// Largest view side the bitmask form handles (one `u64` per row, one spare bit for carries).
pub const MAX_ROW_BITS: usize = 63;

/// The reference sweep: `opaque` and `vis` are `V * V`, indexed `i * v + j`.
pub fn process_vis_cells(v: usize, opaque: &[bool], vis: &mut [bool]) {
    vis.fill(false);
    vis[(v / 2) * v + v - 1] = true;
    for j in (0..v).rev() {
        for i in 0..v - 1 {
            let k = i * v + j;
            if !vis[k] || opaque[k] {
                continue;
            }
            vis[k + v] = true;
            if j > 0 {
                vis[k + v - 1] = true;
                vis[k - 1] = true;
            }
        }
        for i in (1..v).rev() {
            let k = i * v + j;
            if !vis[k] || opaque[k] {
                continue;
            }
            vis[k - v] = true;
            if j > 0 {
                vis[k - v - 1] = true;
                vis[k - 1] = true;
            }
        }
    }
}

/// Cells reached from `seeds` by moving towards higher bits through `transparent` cells; the first
/// opaque cell of each run is reached too. Bits at or above `width` are dropped.
#[inline(always)]
fn fill_up(seeds: u64, transparent: u64, width: usize) -> u64 {
    // Adding `transparent` to the transparent seeds carries each seed through its run of ones and
    // stops on the first zero above it; XOR with `transparent` marks exactly the cells passed.
    let carried = ((seeds & transparent) + transparent) ^ transparent;
    (seeds | carried) & ((1u64 << width) - 1)
}

/// Cells reached from `seeds` by moving towards lower bits through `transparent` cells, the first
/// opaque cell of each run included. Kogge-Stone fill: runs of up to `width` cells take
/// `ceil(log2(width))` doubling steps.
#[inline(always)]
fn fill_down(seeds: u64, transparent: u64, width: usize) -> u64 {
    // `pass` = lit transparent cells, which light their lower neighbour.
    let (mut pass, mut run) = (seeds & transparent, transparent);
    let mut step = 1;
    while step < width {
        pass |= run & (pass >> step);
        run &= run >> step;
        step <<= 1;
    }
    seeds | (pass >> 1)
}

/// The bitmask sweep: bit `i` of `transparent[j]` says whether view cell `(i, j)` lets light
/// through; on return bit `i` of `vis[j]` says whether it is seen. Needs `3 <= v <= MAX_ROW_BITS`.
#[inline(always)]
pub fn process_vis_rows(v: usize, transparent: &[u64], vis: &mut [u64]) {
    debug_assert!((3..=MAX_ROW_BITS).contains(&v));
    let all = (1u64 << v) - 1;
    let mut seeds = 1u64 << (v / 2);
    for j in (0..v).rev() {
        let t = transparent[j] & all;
        // Sweep right: every lit transparent cell below the last column lights its right neighbour.
        let right = fill_up(seeds, t, v);
        let pass_right = right & t & (all >> 1);
        // Then sweep left from everything lit so far.
        let lit = fill_down(right, t, v);
        let pass_left = lit & t & !1;
        vis[j] = lit;
        // Lit cells that passed light on also light the cells ahead and diagonally ahead.
        seeds = pass_right | (pass_right << 1) | pass_left | (pass_left >> 1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nprandom::NpRandom;

    #[test]
    fn bitmask_sweep_equals_cell_sweep() {
        let mut rng = NpRandom::from_seed(5);
        for v in (3..=MAX_ROW_BITS).step_by(2) {
            for trial in 0..300 {
                let density = [0.0, 0.1, 0.3, 0.6, 0.9][trial % 5];
                let opaque: Vec<bool> = (0..v * v).map(|_| rng.uniform(0.0, 1.0) < density).collect();
                let mut vis = vec![false; v * v];
                process_vis_cells(v, &opaque, &mut vis);
                let mut rows = vec![0u64; v];
                for i in 0..v {
                    for j in 0..v {
                        rows[j] |= (!opaque[i * v + j] as u64) << i;
                    }
                }
                let mut vis_rows = vec![0u64; v];
                process_vis_rows(v, &rows, &mut vis_rows);
                for i in 0..v {
                    for j in 0..v {
                        let bit = vis_rows[j] >> i & 1 == 1;
                        assert_eq!(bit, vis[i * v + j], "v={v} trial={trial} cell=({i},{j})");
                    }
                }
            }
        }
    }
}
