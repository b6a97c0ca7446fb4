//! Shards: MCAP files of episodes, a zstd chunk per episode (plus its camera chunks), with an
//! episode index for random access and a metadata record describing how they were made.
//!
//! Layout of a shard (all standard MCAP records, so any MCAP tool opens it):
//! - schemas: the record's (`nlgoals.Episode` or `nlgoals.TabletopEpisode`, see
//!   [`Record`]) and, with images, `foxglove.RawImage`, as protobuf `FileDescriptorSet`s;
//! - channels `/episodes` and the image channels: `/frames` (BabyAI frames rendered at a tile
//!   size) or the record's own streams (the tabletop's cameras, e.g. `/rgb_static`);
//! - metadata `nlgoals` (see [`ShardMeta`]);
//! - per episode one chunk holding its `/episodes` message at `log_time = index * 10 s` and one
//!   image per state and channel, 100 ms apart (closer for episodes over 100 states): BabyAI
//!   frames in that same chunk, a record's camera streams in following chunks of
//!   [`FRAMES_PER_CHUNK`] states;
//! - attachment `episode_index`: per episode 16 little-endian bytes — chunk offset (u64), length in
//!   actions (u32), task (u16), flags (u16, bit 0 = success);
//! - the summary (chunk, attachment and metadata indexes, statistics).

use crate::episode::Episode;
use crate::record::{ImageStream, Record};
use crate::schema::{raw_image_descriptor, RawImage, RAW_IMAGE_SCHEMA};
use gridworld::Renderer;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Summary, WriteOptions, Writer};
use prost::Message;
use std::borrow::Cow;
use std::cell::Cell;
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::io::{Cursor, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// Topic of the episode messages.
pub const EPISODE_TOPIC: &str = "/episodes";
/// Topic of the rendered frames.
pub const FRAME_TOPIC: &str = "/frames";
/// Name of the episode-index attachment.
pub const INDEX_ATTACHMENT: &str = "episode_index";
/// Media type of the episode-index attachment.
pub const INDEX_MEDIA_TYPE: &str = "application/vnd.nlgoals.episode-index.v1";
/// Name of the shard's metadata record.
pub const METADATA_NAME: &str = "nlgoals";
/// Version of the shard layout; readers refuse others.
pub const FORMAT_VERSION: u32 = 1;
/// Log-time span of one episode, nanoseconds.
pub const EPISODE_SPAN_NS: u64 = 10_000_000_000;
const FRAME_PERIOD_NS: u64 = 100_000_000;
/// States per chunk of a record's image streams (the record's message has its own chunk).
pub const FRAMES_PER_CHUNK: usize = 32;
const INDEX_ENTRY_BYTES: usize = 16;

/// A data error: what is wrong, in which file, at which byte offset if known.
#[derive(Clone, Debug, PartialEq)]
pub struct DataError {
    /// The file.
    pub path: PathBuf,
    /// Byte offset in the file, where known.
    pub offset: Option<u64>,
    /// What is wrong.
    pub message: String,
}

impl DataError {
    /// An error in `path`.
    pub fn new(path: &Path, offset: Option<u64>, message: impl Into<String>) -> Self {
        Self { path: path.to_path_buf(), offset, message: message.into() }
    }
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.offset {
            Some(o) => write!(f, "{}: {} (at byte offset {o})", self.path.display(), self.message),
            None => write!(f, "{}: {}", self.path.display(), self.message),
        }
    }
}

impl std::error::Error for DataError {}

/// One row of a shard's episode index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IndexEntry {
    /// Byte offset of the episode's chunk record.
    pub offset: u64,
    /// Number of actions.
    pub length: u32,
    /// Task id.
    pub task: u16,
    /// Whether the episode succeeded.
    pub success: bool,
}

impl IndexEntry {
    fn to_bytes(self) -> [u8; INDEX_ENTRY_BYTES] {
        let mut b = [0; INDEX_ENTRY_BYTES];
        b[..8].copy_from_slice(&self.offset.to_le_bytes());
        b[8..12].copy_from_slice(&self.length.to_le_bytes());
        b[12..14].copy_from_slice(&self.task.to_le_bytes());
        b[14..16].copy_from_slice(&(self.success as u16).to_le_bytes());
        b
    }

    fn from_bytes(b: &[u8]) -> Self {
        Self {
            offset: u64::from_le_bytes(b[..8].try_into().expect("8")),
            length: u32::from_le_bytes(b[8..12].try_into().expect("4")),
            task: u16::from_le_bytes(b[12..14].try_into().expect("2")),
            success: u16::from_le_bytes(b[14..16].try_into().expect("2")) & 1 == 1,
        }
    }
}

/// What a shard says about itself (its `nlgoals` metadata record).
#[derive(Clone, Debug, PartialEq)]
pub struct ShardMeta {
    /// `"train"` or `"val"`.
    pub split: String,
    /// Shard number within its split.
    pub shard: u32,
    /// Shards in the split.
    pub num_shards: u32,
    /// Index (in the split) of the shard's first episode.
    pub first_episode: u64,
    /// Episodes in the shard.
    pub episodes: u64,
    /// Task names, task id = index.
    pub tasks: Vec<String>,
    /// The generator configuration, JSON.
    pub config: String,
    /// Version of the crate that wrote it.
    pub crate_version: String,
    /// Git revision of the tree it was built from (`unknown` outside a checkout).
    pub git_revision: String,
    /// Tile size of the `/frames` channel, if the shard has one.
    pub frames_tile_size: Option<u32>,
    /// Topics of the record's own image streams (none for BabyAI).
    pub image_topics: Vec<String>,
}

impl ShardMeta {
    fn to_map(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert("format_version".into(), FORMAT_VERSION.to_string());
        m.insert("split".into(), self.split.clone());
        m.insert("shard".into(), self.shard.to_string());
        m.insert("num_shards".into(), self.num_shards.to_string());
        m.insert("first_episode".into(), self.first_episode.to_string());
        m.insert("episodes".into(), self.episodes.to_string());
        m.insert("tasks".into(), serde_json::to_string(&self.tasks).expect("strings serialise"));
        m.insert("config".into(), self.config.clone());
        m.insert("crate_version".into(), self.crate_version.clone());
        m.insert("git_revision".into(), self.git_revision.clone());
        if let Some(t) = self.frames_tile_size {
            m.insert("frames_tile_size".into(), t.to_string());
        }
        if !self.image_topics.is_empty() {
            m.insert(
                "image_topics".into(),
                serde_json::to_string(&self.image_topics).expect("strings serialise"),
            );
        }
        m
    }

    fn from_map(path: &Path, m: &BTreeMap<String, String>) -> Result<Self, DataError> {
        let get = |k: &str| {
            m.get(k).ok_or_else(|| {
                DataError::new(path, None, format!("metadata `{METADATA_NAME}` lacks key {k:?}"))
            })
        };
        let num = |k: &str| {
            get(k)?
                .parse::<u64>()
                .map_err(|e| DataError::new(path, None, format!("metadata key {k:?} is not a number ({e})")))
        };
        let version = num("format_version")?;
        if version != FORMAT_VERSION as u64 {
            return Err(DataError::new(
                path,
                None,
                format!("shard format version {version}; this reader understands {FORMAT_VERSION}"),
            ));
        }
        let tasks = serde_json::from_str(get("tasks")?).map_err(|e| {
            DataError::new(path, None, format!("metadata key \"tasks\" is not a JSON list ({e})"))
        })?;
        let image_topics = match m.get("image_topics") {
            Some(text) => serde_json::from_str(text).map_err(|e| {
                DataError::new(path, None, format!("metadata key \"image_topics\" is not a JSON list ({e})"))
            })?,
            None => Vec::new(),
        };
        Ok(Self {
            image_topics,
            split: get("split")?.clone(),
            shard: num("shard")? as u32,
            num_shards: num("num_shards")? as u32,
            first_episode: num("first_episode")?,
            episodes: num("episodes")?,
            tasks,
            config: get("config")?.clone(),
            crate_version: get("crate_version")?.clone(),
            git_revision: get("git_revision")?.clone(),
            frames_tile_size: m
                .get("frames_tile_size")
                .map(|_| num("frames_tile_size"))
                .transpose()?
                .map(|t| t as u32),
        })
    }
}

/// An in-memory sink that shares its position, so chunk offsets are known as chunks are written.
struct Tracked {
    inner: Cursor<Vec<u8>>,
    pos: Rc<Cell<u64>>,
}

impl Write for Tracked {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.pos.set(self.inner.position());
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Tracked {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        let p = self.inner.seek(to)?;
        self.pos.set(p);
        Ok(p)
    }
}

fn write_err(e: mcap::McapError) -> String {
    format!("MCAP write failed: {e}")
}

/// Writes one shard into memory; [`ShardWriter::finish`] returns its bytes.
pub struct ShardWriter {
    mcap: Writer<Tracked>,
    pos: Rc<Cell<u64>>,
    episode_channel: u16,
    frames: Option<(u16, usize)>,
    /// Channel of each of `meta.image_topics`.
    image_channels: Vec<(String, u16)>,
    index: Vec<u8>,
    sequence: u32,
    buf: Vec<u8>,
    renderer: Renderer,
    image: RawImage,
}

impl ShardWriter {
    /// A shard of `R` records with `meta`.
    pub fn new<R: Record>(meta: &ShardMeta) -> Result<Self, String> {
        let pos = Rc::new(Cell::new(0));
        let sink = Tracked { inner: Cursor::new(Vec::new()), pos: pos.clone() };
        // One zstd context per writer: shards are written in parallel already.
        let options = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .chunk_size(None)
            .library(format!("nlgoals-rollout {}", env!("CARGO_PKG_VERSION")));
        let mut mcap = options.create(sink).map_err(write_err)?;
        let schema = mcap.add_schema(R::SCHEMA, "protobuf", &R::descriptor()).map_err(write_err)?;
        let episode_channel =
            mcap.add_channel(schema, EPISODE_TOPIC, "protobuf", &BTreeMap::new()).map_err(write_err)?;
        let mut image_schema = None;
        let mut image_channel = |mcap: &mut Writer<Tracked>, topic: &str| -> Result<u16, String> {
            let schema = match image_schema {
                Some(s) => s,
                None => *image_schema.insert(
                    mcap.add_schema(RAW_IMAGE_SCHEMA, "protobuf", &raw_image_descriptor())
                        .map_err(write_err)?,
                ),
            };
            mcap.add_channel(schema, topic, "protobuf", &BTreeMap::new()).map_err(write_err)
        };
        let frames = match meta.frames_tile_size {
            Some(tile) => Some((image_channel(&mut mcap, FRAME_TOPIC)?, tile as usize)),
            None => None,
        };
        let mut image_channels = Vec::new();
        for topic in &meta.image_topics {
            if topic == EPISODE_TOPIC
                || topic == FRAME_TOPIC
                || image_channels.iter().any(|(t, _)| t == topic)
            {
                return Err(format!("image topic {topic:?} is reserved or repeated"));
            }
            image_channels.push((topic.clone(), image_channel(&mut mcap, topic)?));
        }
        mcap.write_metadata(&Metadata { name: METADATA_NAME.into(), metadata: meta.to_map() })
            .map_err(write_err)?;
        // Close the chunk holding the schemas and channels, so each episode's chunk is its own.
        mcap.flush().map_err(write_err)?;
        Ok(Self {
            mcap,
            pos,
            episode_channel,
            frames,
            image_channels,
            index: Vec::new(),
            sequence: 0,
            buf: Vec::new(),
            renderer: Renderer::new(),
            image: RawImage { frame_id: "grid".into(), encoding: "rgb8".into(), ..Default::default() },
        })
    }

    fn header(&mut self, channel_id: u16, time: u64) -> MessageHeader {
        self.sequence += 1;
        MessageHeader { channel_id, sequence: self.sequence, log_time: time, publish_time: time }
    }

    /// Write one image message on `channel` at `time`; `self.image` holds everything but the
    /// timestamp and its size fields.
    fn write_image(
        &mut self,
        channel: u16,
        time: u64,
        width: u32,
        height: u32,
        step: u32,
    ) -> Result<(), String> {
        self.image.timestamp = Some(prost_types::Timestamp {
            seconds: (time / 1_000_000_000) as i64,
            nanos: (time % 1_000_000_000) as i32,
        });
        (self.image.width, self.image.height, self.image.step) = (width, height, step);
        self.buf.clear();
        self.image.encode(&mut self.buf).map_err(|e| format!("frame does not encode: {e}"))?;
        let header = self.header(channel, time);
        self.mcap.write_to_known_channel(&header, &self.buf).map_err(write_err)
    }

    /// The image streams of `rec`, one message per state on their channels.
    fn write_streams(
        &mut self,
        streams: &[ImageStream],
        t0: u64,
        period: u64,
        states: usize,
    ) -> Result<(), String> {
        for stream in streams {
            if !self.image_channels.iter().any(|(t, _)| t == stream.topic) {
                return Err(format!("image topic {:?} is not among the shard's", stream.topic));
            }
            if stream.frames() != states || stream.data.len() != states * stream.frame_bytes() {
                return Err(format!(
                    "image stream {} holds {} bytes, expected {states} frames of {}",
                    stream.topic,
                    stream.data.len(),
                    stream.frame_bytes()
                ));
            }
        }
        // The message's chunk stays small, and a window of frames costs one or two chunk reads.
        for group in (0..states).step_by(FRAMES_PER_CHUNK) {
            self.mcap.flush().map_err(write_err)?;
            for stream in streams {
                let channel = self.image_channels.iter().find(|(t, _)| t == stream.topic).expect("checked").1;
                stream.frame_id.clone_into(&mut self.image.frame_id);
                stream.encoding.clone_into(&mut self.image.encoding);
                let n = stream.frame_bytes();
                for t in group..(group + FRAMES_PER_CHUNK).min(states) {
                    self.image.data.clear();
                    self.image.data.extend_from_slice(&stream.data[t * n..(t + 1) * n]);
                    let step = stream.width * stream.pixel_bytes;
                    self.write_image(channel, t0 + t as u64 * period, stream.width, stream.height, step)?;
                }
            }
        }
        Ok(())
    }

    /// Append a BabyAI episode as its own chunk, with its rendered frames if the shard has them.
    pub fn write(&mut self, ep: &Episode) -> Result<(), String> {
        let offset = self.pos.get();
        let t0 = self.write_message(ep)?;
        if let Some((channel, tile)) = self.frames {
            let period = frame_period(ep.len() + 1);
            "grid".clone_into(&mut self.image.frame_id);
            "rgb8".clone_into(&mut self.image.encoding);
            for t in 0..ep.len() + 1 {
                let px = crate::render::render_state(&mut self.renderer, ep, t, tile);
                self.image.data.clear();
                self.image.data.extend_from_slice(px);
                let (w, h) = (ep.width * tile as u32, ep.height * tile as u32);
                self.write_image(channel, t0 + t as u64 * period, w, h, w * 3)?;
            }
        }
        self.end_episode(ep, offset)
    }

    /// Append any record as its own chunk, with its image streams.
    pub fn write_record<R: Record>(&mut self, rec: &R) -> Result<(), String> {
        let offset = self.pos.get();
        let t0 = self.write_message(rec)?;
        let states = rec.length() as usize + 1;
        self.write_streams(rec.images(), t0, frame_period(states), states)?;
        self.end_episode(rec, offset)
    }

    /// The `/episodes` message of `rec`; its log time.
    fn write_message<R: Record>(&mut self, rec: &R) -> Result<u64, String> {
        let t0 = rec.index() * EPISODE_SPAN_NS;
        self.buf.clear();
        rec.encode_message(&mut self.buf)?;
        let header = self.header(self.episode_channel, t0);
        self.mcap.write_to_known_channel(&header, &self.buf).map_err(write_err)?;
        Ok(t0)
    }

    /// Close the episode's chunk and add its index row.
    fn end_episode<R: Record>(&mut self, rec: &R, offset: u64) -> Result<(), String> {
        self.mcap.flush().map_err(write_err)?;
        let entry = IndexEntry {
            offset,
            length: rec.length(),
            task: u16::try_from(rec.task())
                .map_err(|_| format!("task id {} does not fit the index", rec.task()))?,
            success: rec.success(),
        };
        self.index.extend_from_slice(&entry.to_bytes());
        Ok(())
    }

    /// Write the index and the summary; the shard's bytes.
    pub fn finish(mut self) -> Result<Vec<u8>, String> {
        let index = std::mem::take(&mut self.index);
        self.mcap
            .attach(&Attachment {
                log_time: 0,
                create_time: 0,
                name: INDEX_ATTACHMENT.into(),
                media_type: INDEX_MEDIA_TYPE.into(),
                data: Cow::Owned(index),
            })
            .map_err(write_err)?;
        self.mcap.finish().map_err(write_err)?;
        Ok(self.mcap.into_inner().inner.into_inner())
    }
}

/// Time between the images of an episode of `states` states.
fn frame_period(states: usize) -> u64 {
    FRAME_PERIOD_NS.min(EPISODE_SPAN_NS / states as u64)
}

/// Write `bytes` to `path` atomically: a temporary file beside it, fsync, rename, fsync the
/// directory. A reader sees the old file or the whole new one, never a part; concurrent writers
/// (parts of one dataset writing the same `config.json`) each use their own temporary file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    // Unique even across machines sharing the directory (containers often share a pid): pid,
    // counter and clock, and `create_new` so a collision is retried, never shared.
    let (tmp, mut f) = loop {
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let nanos =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        let mut name = temp_prefix(path).into_os_string();
        name.push(format!("{}-{n}-{nanos:x}", std::process::id()));
        let tmp = PathBuf::from(name);
        match std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => break (tmp, f),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    };
    f.write_all(bytes)?;
    f.sync_all()?;
    drop(f);
    std::fs::rename(&tmp, path)?;
    if let Some(dir) = path.parent() {
        // Make the rename itself durable.
        std::fs::File::open(if dir.as_os_str().is_empty() { Path::new(".") } else { dir })?.sync_all()?;
    }
    Ok(())
}

/// The prefix of [`write_atomic`]'s temporary files for `path` (`<name>.tmp-`).
pub fn temp_prefix(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp-");
    path.with_file_name(name)
}

/// Remove temporary files a killed [`write_atomic`] of `path` left behind.
pub fn remove_temp_files(path: &Path) -> std::io::Result<()> {
    let prefix = temp_prefix(path);
    let (Some(dir), Some(prefix)) = (path.parent(), prefix.file_name()) else { return Ok(()) };
    let prefix = prefix.to_string_lossy().into_owned();
    for entry in std::fs::read_dir(if dir.as_os_str().is_empty() { Path::new(".") } else { dir })? {
        let entry = entry?;
        if entry.file_name().to_string_lossy().starts_with(&prefix) {
            std::fs::remove_file(entry.path())?;
        }
    }
    Ok(())
}

/// A shard opened for reading (memory-mapped).
pub struct Shard {
    path: PathBuf,
    map: memmap2::Mmap,
    summary: Summary,
    meta: ShardMeta,
    index: Vec<IndexEntry>,
    episode_channel: u16,
    episode_schema: String,
}

impl fmt::Debug for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Shard").field("path", &self.path).field("meta", &self.meta).finish()
    }
}

impl Shard {
    /// Open and check a shard: complete MCAP, our metadata, an index that fits the file.
    pub fn open(path: &Path) -> Result<Self, DataError> {
        let err = |offset, message: String| DataError::new(path, offset, message);
        let file = std::fs::File::open(path).map_err(|e| err(None, format!("cannot open: {e}")))?;
        // SAFETY: shards are written once (atomically) and never modified in place.
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| err(None, format!("cannot map: {e}")))?;
        let len = map.len() as u64;
        mcap::read::footer(&map).map_err(|e| {
            err(
                Some(len),
                format!("not a complete MCAP file ({e}); {len} bytes, the footer is missing: truncated?"),
            )
        })?;
        let summary = Summary::read(&map)
            .map_err(|e| err(None, format!("the summary section is unreadable ({e})")))?
            .ok_or_else(|| err(None, "the MCAP file has no summary section".into()))?;
        let meta_index =
            summary.metadata_indexes.iter().find(|m| m.name == METADATA_NAME).ok_or_else(|| {
                err(None, format!("no `{METADATA_NAME}` metadata record: not an nlgoals shard"))
            })?;
        let record = mcap::read::metadata(&map, meta_index)
            .map_err(|e| err(Some(meta_index.offset), format!("metadata record unreadable ({e})")))?;
        let meta = ShardMeta::from_map(path, &record.metadata)?;
        let at_index = summary
            .attachment_indexes
            .iter()
            .find(|a| a.name == INDEX_ATTACHMENT)
            .ok_or_else(|| err(None, format!("no `{INDEX_ATTACHMENT}` attachment")))?;
        let attachment = mcap::read::attachment(&map, at_index)
            .map_err(|e| err(Some(at_index.offset), format!("episode index unreadable ({e})")))?;
        let data = &attachment.data;
        let want = meta.episodes.checked_mul(INDEX_ENTRY_BYTES as u64);
        if want != Some(data.len() as u64) {
            return Err(err(
                Some(at_index.offset),
                format!(
                    "episode index has {} bytes, expected 16 per episode for {} episodes",
                    data.len(),
                    meta.episodes
                ),
            ));
        }
        let index: Vec<IndexEntry> =
            data.chunks_exact(INDEX_ENTRY_BYTES).map(IndexEntry::from_bytes).collect();
        if let Some((k, e)) = index.iter().enumerate().find(|(_, e)| e.offset >= len) {
            return Err(err(
                Some(at_index.offset),
                format!("index entry {k} points past the end ({})", e.offset),
            ));
        }
        if let Some((k, e)) = index.iter().enumerate().find(|(_, e)| e.task as usize >= meta.tasks.len()) {
            return Err(err(
                Some(at_index.offset),
                format!("index entry {k} has task {} of {}", e.task, meta.tasks.len()),
            ));
        }
        let channel = summary
            .channels
            .values()
            .find(|c| c.topic == EPISODE_TOPIC)
            .ok_or_else(|| err(None, format!("no {EPISODE_TOPIC} channel")))?;
        let episode_channel = channel.id;
        let episode_schema = channel.schema.as_ref().map_or_else(String::new, |s| s.name.clone());
        Ok(Self { path: path.to_path_buf(), map, summary, meta, index, episode_channel, episode_schema })
    }

    /// Check that the shard is the one `spec` of a dataset made with `config_json` by this very
    /// build: a copied, renamed or foreign shard would duplicate or mix episodes.
    pub fn check_is(&self, spec: &crate::config::ShardSpec, config_json: &str) -> Result<(), DataError> {
        let m = &self.meta;
        let found = (m.split.as_str(), m.shard, m.num_shards, m.first_episode, m.episodes);
        let want = (
            spec.split.name(),
            spec.shard,
            spec.num_shards,
            spec.episodes.start,
            spec.episodes.end - spec.episodes.start,
        );
        let fail = |what: String| Err(DataError::new(&self.path, None, what));
        if found != want {
            return fail(format!(
                "holds {} shard {} of {} (episodes {}.. x{}), expected {} shard {} of {} (episodes {}.. x{})",
                found.0, found.1, found.2, found.3, found.4, want.0, want.1, want.2, want.3, want.4
            ));
        }
        if m.config != config_json {
            return fail("written with another configuration".into());
        }
        if (m.crate_version.as_str(), m.git_revision.as_str())
            != (env!("CARGO_PKG_VERSION"), crate::dataset::GIT_REVISION)
        {
            return fail(format!(
                "written by rollout {} (git {}), this is {} (git {}); shards record their generator, so \
                 mixing builds would change the bytes: use the same build, or another --out",
                m.crate_version,
                m.git_revision,
                env!("CARGO_PKG_VERSION"),
                crate::dataset::GIT_REVISION
            ));
        }
        Ok(())
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The shard's metadata.
    pub fn meta(&self) -> &ShardMeta {
        &self.meta
    }

    /// Episodes in the shard.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether the shard has no episodes.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// The episode index.
    pub fn index(&self) -> &[IndexEntry] {
        &self.index
    }

    /// Number of chunks in the file.
    pub fn chunk_count(&self) -> usize {
        self.summary.chunk_indexes.len()
    }

    /// Channel ids by topic.
    pub fn topics(&self) -> HashMap<String, u16> {
        self.summary.channels.values().map(|c| (c.topic.clone(), c.id)).collect()
    }

    /// Decode episode `k` of the shard (one chunk read); checks it against the index.
    pub fn episode(&self, k: usize) -> Result<Episode, DataError> {
        self.episode_with(k, &mut ChunkBuffer::default())
    }

    /// [`Shard::episode`] reusing `buf`'s decompression context and buffer.
    pub fn episode_with(&self, k: usize, buf: &mut ChunkBuffer) -> Result<Episode, DataError> {
        self.record_with(k, buf)
    }

    /// Schema name of the shard's episode messages.
    pub fn episode_schema(&self) -> &str {
        &self.episode_schema
    }

    /// Decode record `k` (its `/episodes` message only; see [`Shard::images`]), checked against
    /// the index; an error if the shard holds another kind of record.
    pub fn record_with<R: Record>(&self, k: usize, buf: &mut ChunkBuffer) -> Result<R, DataError> {
        if self.episode_schema != R::SCHEMA {
            return Err(DataError::new(
                &self.path,
                None,
                format!("holds {} episodes, not {}", self.episode_schema, R::SCHEMA),
            ));
        }
        let entry = self.entry(k)?;
        let at = entry.offset;
        let err = |message: String| DataError::new(&self.path, Some(at), format!("episode {k}: {message}"));
        let records = buf.decompress(&self.map, at).map_err(err)?;
        let data = message_on(records, self.episode_channel).map_err(err)?;
        let ep = R::decode_message(data).map_err(|e| err(format!("episode message undecodable ({e})")))?;
        ep.validate().map_err(|e| err(format!("episode message invalid: {e}")))?;
        let want = (self.meta.first_episode + k as u64, u32::from(entry.task), entry.length);
        if (ep.index(), ep.task(), ep.length()) != want || ep.split() != self.meta.split {
            return Err(err(format!(
                "episode message (index {}, task {}, length {}) disagrees with the index ({}, {}, {})",
                ep.index(),
                ep.task(),
                ep.length(),
                want.0,
                want.1,
                want.2
            )));
        }
        Ok(ep)
    }

    /// Index row `k`, or an error naming the shard.
    fn entry(&self, k: usize) -> Result<IndexEntry, DataError> {
        self.index.get(k).copied().ok_or_else(|| {
            DataError::new(
                &self.path,
                None,
                format!("episode {k} out of range ({} in the shard)", self.len()),
            )
        })
    }

    /// The images of episode `k` on `topic`, one per state in order, checked for size.
    pub fn images(&self, k: usize, topic: &str, buf: &mut ChunkBuffer) -> Result<Vec<RawImage>, DataError> {
        let states = self.entry(k)?.length as usize + 1;
        self.images_range(k, topic, 0..states, buf)
    }

    /// The images of states `range` of episode `k` on `topic`, in order: only the chunks holding
    /// them are read.
    pub fn images_range(
        &self,
        k: usize,
        topic: &str,
        range: std::ops::Range<usize>,
        buf: &mut ChunkBuffer,
    ) -> Result<Vec<RawImage>, DataError> {
        let entry = self.entry(k)?;
        let at = entry.offset;
        let err = |message: String| DataError::new(&self.path, Some(at), format!("episode {k}: {message}"));
        let states = entry.length as usize + 1;
        if range.start > range.end || range.end > states {
            return Err(err(format!("states {}..{} out of range ({states} states)", range.start, range.end)));
        }
        let channel = self
            .summary
            .channels
            .values()
            .find(|c| c.topic == topic && topic != EPISODE_TOPIC)
            .map(|c| c.id)
            .ok_or_else(|| DataError::new(&self.path, None, format!("no image channel {topic:?}")))?;
        let (t0, period) = ((self.meta.first_episode + k as u64) * EPISODE_SPAN_NS, frame_period(states));
        let (lo, hi) = (t0 + range.start as u64 * period, t0 + range.end as u64 * period);
        let end = self.index.get(k + 1).map_or(u64::MAX, |e| e.offset);
        let mut chunks: Vec<u64> = self
            .summary
            .chunk_indexes
            .iter()
            .filter(|c| (at..end).contains(&c.chunk_start_offset))
            .filter(|c| c.message_start_time < hi && c.message_end_time >= lo)
            .map(|c| c.chunk_start_offset)
            .collect();
        chunks.sort_unstable();
        let mut out: Vec<Option<RawImage>> = vec![None; range.len()];
        for offset in chunks {
            let err =
                |message: String| DataError::new(&self.path, Some(offset), format!("episode {k}: {message}"));
            let mut records = buf.decompress(&self.map, offset).map_err(err)?;
            while !records.is_empty() {
                let (op, body, after) = record(records).map_err(err)?;
                records = after;
                if op != mcap::records::op::MESSAGE
                    || u16::from_le_bytes(le(body, 0).map_err(err)?) != channel
                {
                    continue;
                }
                let time = u64::from_le_bytes(le(body, 6).map_err(err)?);
                if !(lo..hi).contains(&time) || (time - t0) % period != 0 {
                    continue;
                }
                let slot = ((time - t0) / period) as usize - range.start;
                let data = body.get(22..).ok_or_else(|| err("message record truncated".into()))?;
                let image =
                    RawImage::decode(data).map_err(|e| err(format!("image message undecodable ({e})")))?;
                let px = match image.encoding.as_str() {
                    "rgb8" => 3,
                    "32FC1" => 4,
                    other => return Err(err(format!("image encoding {other:?} is not rgb8 or 32FC1"))),
                };
                let (w, h) = (image.width as usize, image.height as usize);
                if image.step as usize != w * px || image.data.len() != w * h * px {
                    return Err(err(format!(
                        "image of state {} on {topic} holds {} bytes, {w}x{h} {} needs {}",
                        slot + range.start,
                        image.data.len(),
                        image.encoding,
                        w * h * px
                    )));
                }
                if out[slot].replace(image).is_some() {
                    return Err(err(format!("two images of state {} on {topic}", slot + range.start)));
                }
            }
        }
        match out.iter().position(Option::is_none) {
            Some(missing) => Err(err(format!("no image of state {} on {topic}", missing + range.start))),
            None => Ok(out.into_iter().map(|im| im.expect("checked")).collect()),
        }
    }
}

/// A reusable zstd context and buffer for reading chunks.
#[derive(Default)]
pub struct ChunkBuffer {
    zstd: Option<zstd::bulk::Decompressor<'static>>,
    out: Vec<u8>,
}

/// Little-endian reads that fail with a message instead of panicking.
fn le<const N: usize>(b: &[u8], at: usize) -> Result<[u8; N], String> {
    b.get(at..at + N).map(|s| s.try_into().expect("N bytes")).ok_or_else(|| "record truncated".to_string())
}

/// Largest believable decompressed chunk, against corrupted size fields.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

impl ChunkBuffer {
    /// Check and decompress the chunk record at `at`; its records (opcode, length, body)*. Every
    /// size is bounds-checked before use and the CRC of the decompressed bytes is verified — a
    /// damaged file gives an error, never a huge allocation or a panic.
    pub fn decompress<'a>(&'a mut self, file: &[u8], at: u64) -> Result<&'a [u8], String> {
        let head =
            file.get(at as usize..).filter(|h| !h.is_empty()).ok_or("chunk past the end of the file")?;
        let (op, body, _) = record(head).map_err(|e| format!("chunk {e}"))?;
        if op != mcap::records::op::CHUNK {
            return Err(format!("expected a chunk record, found opcode {op:#04x}"));
        }
        let uncompressed = u64::from_le_bytes(le(body, 16)?);
        let crc = u32::from_le_bytes(le(body, 24)?);
        let name_len = u32::from_le_bytes(le(body, 28)?) as usize;
        let name = body.get(32..32 + name_len).ok_or("chunk compression name truncated")?;
        let rec_at = 32 + name_len;
        let rec_len = u64::from_le_bytes(le(body, rec_at)?);
        let data = body.get(rec_at + 8..).ok_or("chunk records truncated")?;
        if data.len() as u64 != rec_len {
            return Err(format!("chunk records claim {rec_len} bytes, the record holds {}", data.len()));
        }
        if uncompressed > MAX_CHUNK_BYTES || uncompressed > (rec_len + 64) * 4096 {
            return Err(format!("chunk claims {uncompressed} decompressed bytes from {rec_len}: corrupted"));
        }
        match name {
            b"zstd" => {
                if self.zstd.is_none() {
                    let d = zstd::bulk::Decompressor::new().map_err(|e| format!("zstd: {e}"))?;
                    self.zstd = Some(d);
                }
                self.out.clear();
                self.out.reserve(uncompressed as usize);
                let n = self
                    .zstd
                    .as_mut()
                    .expect("set above")
                    .decompress_to_buffer(data, &mut self.out)
                    .map_err(|e| format!("chunk does not decompress ({e})"))?;
                if n as u64 != uncompressed {
                    return Err(format!("chunk decompressed to {n} bytes, its header says {uncompressed}"));
                }
            }
            b"" => {
                self.out.clear();
                self.out.extend_from_slice(data);
            }
            other => {
                return Err(format!("unsupported chunk compression {:?}", String::from_utf8_lossy(other)))
            }
        }
        if crc != 0 && crc32fast::hash(&self.out) != crc {
            return Err(format!("chunk CRC mismatch (stored {crc:08x}): the data is corrupted"));
        }
        Ok(&self.out)
    }
}

/// The MCAP record at the start of `bytes`: (opcode, body, what follows), its length checked.
fn record(bytes: &[u8]) -> Result<(u8, &[u8], &[u8]), String> {
    let len = u64::from_le_bytes(le(bytes, 1)?);
    let rest = &bytes[9..];
    if (rest.len() as u64) < len {
        return Err(format!("record claims {len} bytes, only {} remain", rest.len()));
    }
    let (body, after) = rest.split_at(len as usize);
    Ok((bytes[0], body, after))
}

/// The data of the first message on `channel` among chunk `records`.
fn message_on(mut records: &[u8], channel: u16) -> Result<&[u8], String> {
    while !records.is_empty() {
        let (op, body, after) = record(records)?;
        if op == mcap::records::op::MESSAGE && u16::from_le_bytes(le(body, 0)?) == channel {
            // channel u16, sequence u32, log_time u64, publish_time u64, then the data.
            return body.get(22..).ok_or_else(|| "message record truncated".to_string());
        }
        records = after;
    }
    Err(format!("chunk holds no {EPISODE_TOPIC} message"))
}
