//! Frames re-rendered from stored states, pixel-identical to Minigrid's full top-down render
//! (`RGBImgObsWrapper`, no highlighting) of the same state.

use crate::episode::Episode;
use gridworld::Renderer;

/// `(height, width)` in pixels of a frame of `ep` at `tile_size`.
pub fn frame_shape(ep: &Episode, tile_size: usize) -> (usize, usize) {
    (ep.height as usize * tile_size, ep.width as usize * tile_size)
}

/// State `t` of `ep` as `H x W x 3` RGB; valid until the renderer draws again.
pub fn render_state<'r>(renderer: &'r mut Renderer, ep: &Episode, t: usize, tile_size: usize) -> &'r [u8] {
    let (w, h) = (ep.width as usize, ep.height as usize);
    let grid = ep.grid(t);
    let [ax, ay, dir] = ep.pose(t);
    renderer.draw_grid(tile_size, w, h, |i, j| {
        let o = (i * h + j) * 3;
        let here = (i, j) == (ax as usize, ay as usize);
        ([grid[o], grid[o + 1], grid[o + 2]], here.then_some(dir), false)
    })
}
