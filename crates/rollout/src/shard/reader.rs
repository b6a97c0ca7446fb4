//! Reading a shard: memory-mapped, checked on opening (complete MCAP, our metadata, an index that
//! fits the file), records decoded one chunk read each, image streams read by state range.

use super::chunk::{attachment_data, check_summary_records, le, message_on, record, ChunkBuffer};
use super::format::{
    frame_period, DataError, IndexEntry, ShardMeta, EPISODE_SPAN_NS, EPISODE_TOPIC, INDEX_ATTACHMENT,
    INDEX_ENTRY_BYTES, MAX_EPISODES, MAX_EPISODE_LENGTH, METADATA_NAME,
};
use crate::babyai::Episode;
use crate::record::Record;
use crate::schema::RawImage;
use mcap::Summary;
use prost::Message;
use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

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
        let footer = mcap::read::footer(&map).map_err(|e| {
            err(
                Some(len),
                format!("not a complete MCAP file ({e}); {len} bytes, the footer is missing: truncated?"),
            )
        })?;
        check_summary_records(&map, footer.summary_start).map_err(|e| {
            err(Some(footer.summary_start), format!("the summary section is unreadable ({e})"))
        })?;
        let summary = Summary::read(&map)
            .map_err(|e| err(None, format!("the summary section is unreadable ({e})")))?
            .ok_or_else(|| err(None, "the MCAP file has no summary section".into()))?;
        let meta_index =
            summary.metadata_indexes.iter().find(|m| m.name == METADATA_NAME).ok_or_else(|| {
                err(None, format!("no `{METADATA_NAME}` metadata record: not an nlgoals shard"))
            })?;
        // `mcap::read::metadata` slices `offset..offset + length` unchecked.
        if meta_index.offset.checked_add(meta_index.length).is_none_or(|end| end > len) {
            return Err(err(
                Some(meta_index.offset),
                "the metadata index points past the end of the file".into(),
            ));
        }
        let record = mcap::read::metadata(&map, meta_index)
            .map_err(|e| err(Some(meta_index.offset), format!("metadata record unreadable ({e})")))?;
        let meta = ShardMeta::from_map(path, &record.metadata)?;
        let at_index = summary
            .attachment_indexes
            .iter()
            .find(|a| a.name == INDEX_ATTACHMENT)
            .ok_or_else(|| err(None, format!("no `{INDEX_ATTACHMENT}` attachment")))?;
        let data = attachment_data(&map, at_index.offset, at_index.length)
            .map_err(|e| err(Some(at_index.offset), format!("episode index unreadable ({e})")))?;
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
        if let Some((k, e)) = index.iter().enumerate().find(|(_, e)| e.length > MAX_EPISODE_LENGTH) {
            return Err(err(
                Some(at_index.offset),
                format!(
                    "index entry {k} has length {}, over the {MAX_EPISODE_LENGTH} an episode may have",
                    e.length
                ),
            ));
        }
        if meta.first_episode.checked_add(meta.episodes).is_none_or(|end| end > MAX_EPISODES) {
            return Err(err(
                None,
                format!(
                    "metadata: episodes {}..+{} are beyond the {MAX_EPISODES} a dataset can index",
                    meta.first_episode, meta.episodes
                ),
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

    /// Check that the shard is the one `expected` describes (its place in the split, the
    /// configuration and the build that writes it): a copied, renamed or foreign shard would
    /// duplicate or mix episodes.
    pub fn check_is(&self, expected: &ShardMeta) -> Result<(), DataError> {
        let m = &self.meta;
        let identity = |m: &ShardMeta| (m.split.clone(), m.shard, m.num_shards, m.first_episode, m.episodes);
        let (found, want) = (identity(m), identity(expected));
        let fail = |what: String| Err(DataError::new(&self.path, None, what));
        if found != want {
            return fail(format!(
                "holds {} shard {} of {} (episodes {}.. x{}), expected {} shard {} of {} (episodes {}.. x{})",
                found.0, found.1, found.2, found.3, found.4, want.0, want.1, want.2, want.3, want.4
            ));
        }
        if m.config != expected.config {
            return fail("written with another configuration".into());
        }
        if (&m.crate_version, &m.git_revision) != (&expected.crate_version, &expected.git_revision) {
            return fail(format!(
                "written by rollout {} (git {}), this is {} (git {}); shards record their generator, so \
                 mixing builds would change the bytes: use the same build, or another --out",
                m.crate_version, m.git_revision, expected.crate_version, expected.git_revision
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
        if let Some(missing) = out.iter().position(Option::is_none) {
            return Err(err(format!("no image of state {} on {topic}", missing + range.start)));
        }
        let images: Vec<RawImage> = out.into_iter().flatten().collect();
        // One stream, one shape: callers stack the frames into one array.
        let shape = |im: &RawImage| (im.width, im.height, im.encoding.clone());
        if let Some(t) = images.iter().position(|im| shape(im) != shape(&images[0])) {
            let ((w0, h0, e0), (w, h, e)) = (shape(&images[0]), shape(&images[t]));
            return Err(err(format!(
                "image of state {} on {topic} is {w}x{h} {e}, the stream's first {w0}x{h0} {e0}",
                t + range.start
            )));
        }
        Ok(images)
    }
}
