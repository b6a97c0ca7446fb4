//! Shards: MCAP files of episodes, a zstd chunk per episode (plus its camera chunks), with an
//! episode index for random access and a metadata record describing how they were made.
//!
//! Layout of a shard (all standard MCAP records, so any MCAP tool opens it):
//! - schemas: the record's (`nlgoals.Episode` or `nlgoals.TabletopEpisode`, see
//!   [`Record`](crate::record::Record)) and, with images, `foxglove.RawImage`, as protobuf `FileDescriptorSet`s;
//! - channels `/episodes` and the image channels: `/frames` (BabyAI frames rendered at a tile
//!   size) or the record's own streams (the tabletop's cameras, e.g. `/rgb_static`);
//! - metadata `nlgoals` (see [`ShardMeta`]);
//! - per episode one chunk holding its `/episodes` message at `log_time = index * 10 s` and one
//!   image per state and channel, 100 ms apart (closer for episodes over 100 states): BabyAI
//!   frames in that same chunk, the tabletop's camera streams in following chunks of
//!   [`FRAMES_PER_CHUNK`] states (as the record's [`FrameChunks`](crate::record::FrameChunks) says);
//! - attachment `episode_index`: per episode 16 little-endian bytes — chunk offset (u64), length in
//!   actions (u32), task (u16), flags (u16, bit 0 = success);
//! - the summary (chunk, attachment and metadata indexes, statistics).
//!
//! Split by concept: [`format`](mod@format) (the layout's constants, the metadata and the index rows),
//! [`writer`], [`reader`] and [`chunk`] (chunk parsing for random access).

pub mod chunk;
pub mod format;
pub mod reader;
pub mod writer;

pub use chunk::ChunkBuffer;
pub use format::{
    DataError, IndexEntry, ShardMeta, FORMAT_VERSION, FRAMES_PER_CHUNK, MAX_EPISODES, MAX_EPISODE_LENGTH,
};
pub use reader::Shard;
pub use writer::ShardWriter;
