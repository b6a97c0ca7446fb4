//! What a shard stores per episode: a protobuf message on the `/episodes` channel, plus any
//! number of image streams on Foxglove `RawImage` channels. The BabyAI [`Episode`](crate::babyai::Episode) and the
//! tabletop's [`TabletopRecord`](crate::tabletop::TabletopRecord) both implement [`Record`], so
//! generation, shards and datasets are written once for both.

use nprandom::NpRandom;

/// One camera's frames of an episode, one per state, concatenated.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ImageStream {
    /// Channel topic, e.g. `/rgb_static`.
    pub topic: &'static str,
    /// Coordinate frame named in each message.
    pub frame_id: &'static str,
    /// Foxglove encoding: `rgb8` or `32FC1` (little-endian `f32` depth).
    pub encoding: &'static str,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Bytes per pixel.
    pub pixel_bytes: u32,
    /// `states * height * width * pixel_bytes` bytes, row-major, state 0 first.
    pub data: Vec<u8>,
}

impl ImageStream {
    /// Bytes of one frame.
    pub fn frame_bytes(&self) -> usize {
        (self.width * self.height * self.pixel_bytes) as usize
    }

    /// Number of frames held.
    pub fn frames(&self) -> usize {
        self.data.len().checked_div(self.frame_bytes()).unwrap_or(0)
    }
}

/// Where a record's image streams go in a shard.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameChunks {
    /// In the chunk of the record's message (short episodes of small frames: BabyAI).
    WithMessage,
    /// In chunks of their own, this many states each (long episodes of camera frames).
    Groups(usize),
}

/// An episode as a shard stores it.
pub trait Record: Default + Clone + Send + Sync {
    /// Schema name of the `/episodes` messages.
    const SCHEMA: &'static str;
    /// Where its image streams go in a shard.
    const FRAME_CHUNKS: FrameChunks;
    /// The schema as a binary protobuf `FileDescriptorSet`.
    fn descriptor() -> Vec<u8>;
    /// Append the `/episodes` message to `buf`.
    fn encode_message(&self, buf: &mut Vec<u8>) -> Result<(), String>;
    /// Parse an `/episodes` message (image streams are read separately).
    fn decode_message(bytes: &[u8]) -> Result<Self, String>;
    /// Index in its split.
    fn index(&self) -> u64;
    /// `"train"` or `"val"`.
    fn split(&self) -> &str;
    /// Task id.
    fn task(&self) -> u32;
    /// Number of actions (states are one more).
    fn length(&self) -> u32;
    /// Whether the attempt succeeded.
    fn success(&self) -> bool;
    /// Record where the successful attempt belongs and how many were discarded before it.
    fn set_identity(&mut self, index: u64, split: &str, retries: u32);
    /// Reword the instruction with `rng` (sources without paraphrases ignore it).
    fn paraphrase(&mut self, _rng: &mut NpRandom) {}
    /// Check the message's internal consistency; the message names the field at fault.
    fn validate(&self) -> Result<(), String>;
}
