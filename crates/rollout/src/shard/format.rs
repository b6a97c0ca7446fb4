//! The stored shard format: topics, names and versions, the `nlgoals` metadata record
//! ([`ShardMeta`]), the episode index rows ([`IndexEntry`]) and the log-time grid; the layout they
//! make is described in [`super`].

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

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
/// Version of the stored format (shards and manifest) this build writes: 2 stores the
/// configuration's world settings under `world`; 1 stored BabyAI's at the top level, the
/// tabletop's in an optional `tabletop` part (see `config::v1`).
pub const FORMAT_VERSION: u32 = 2;
/// Versions readers accept: the layout of the records is the same in both.
pub const READABLE_VERSIONS: [u32; 2] = [1, 2];
/// Log-time span of one episode, nanoseconds.
pub const EPISODE_SPAN_NS: u64 = 10_000_000_000;
/// The most episodes a dataset indexes: each has its own `EPISODE_SPAN_NS` window of a `u64` time axis.
pub const MAX_EPISODES: u64 = u64::MAX / EPISODE_SPAN_NS;
/// The most actions an episode may have (a bound the reader holds a shard's index to).
pub const MAX_EPISODE_LENGTH: u32 = 1 << 20;
pub(super) const FRAME_PERIOD_NS: u64 = 100_000_000;
/// States per chunk of a record's image streams (the record's message has its own chunk).
pub const FRAMES_PER_CHUNK: usize = 32;
pub(super) const INDEX_ENTRY_BYTES: usize = 16;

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
    pub(super) fn to_bytes(self) -> [u8; INDEX_ENTRY_BYTES] {
        let mut b = [0; INDEX_ENTRY_BYTES];
        b[..8].copy_from_slice(&self.offset.to_le_bytes());
        b[8..12].copy_from_slice(&self.length.to_le_bytes());
        b[12..14].copy_from_slice(&self.task.to_le_bytes());
        b[14..16].copy_from_slice(&(self.success as u16).to_le_bytes());
        b
    }

    pub(super) fn from_bytes(b: &[u8]) -> Self {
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
    pub(super) fn to_map(&self) -> BTreeMap<String, String> {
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

    pub(super) fn from_map(path: &Path, m: &BTreeMap<String, String>) -> Result<Self, DataError> {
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
        if !READABLE_VERSIONS.iter().any(|&v| u64::from(v) == version) {
            return Err(DataError::new(
                path,
                None,
                format!("shard format version {version}; this reader understands {READABLE_VERSIONS:?}"),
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

/// Time between the images of an episode of `states` states.
pub(super) fn frame_period(states: usize) -> u64 {
    FRAME_PERIOD_NS.min(EPISODE_SPAN_NS / states as u64)
}
