//! Frames re-rendered from stored states, pixel-identical to Minigrid's full top-down render
//! (`RGBImgObsWrapper`, no highlighting) of the same state: for viewing, and as the `/frames`
//! image stream of datasets that store frames.

use super::Episode;
use crate::record::ImageStream;
use crate::shard::format::FRAME_TOPIC;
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

/// Renders an episode's states into the `/frames` image stream, reusing its buffers.
#[derive(Clone, Debug)]
pub struct FrameRenderer {
    tile_size: usize,
    renderer: Renderer,
    stream: ImageStream,
}

impl FrameRenderer {
    /// A renderer of frames at `tile_size` pixels per cell.
    pub fn new(tile_size: usize) -> Self {
        let stream = ImageStream {
            topic: FRAME_TOPIC,
            frame_id: "grid",
            encoding: "rgb8",
            pixel_bytes: 3,
            ..ImageStream::default()
        };
        Self { tile_size, renderer: Renderer::new(), stream }
    }

    /// Every state of `ep`, rendered.
    pub fn render(&mut self, ep: &Episode) -> &ImageStream {
        let (h, w) = frame_shape(ep, self.tile_size);
        (self.stream.width, self.stream.height) = (w as u32, h as u32);
        self.stream.data.clear();
        for t in 0..ep.len() + 1 {
            let px = render_state(&mut self.renderer, ep, t, self.tile_size);
            self.stream.data.extend_from_slice(px);
        }
        &self.stream
    }
}
