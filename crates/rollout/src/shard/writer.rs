//! Writing a shard into memory: the record's schema and the image channels, the metadata, then per
//! episode its `/episodes` message and its image streams, chunked as the record asks, and finally
//! the episode index.

use super::format::{
    frame_period, IndexEntry, ShardMeta, EPISODE_SPAN_NS, EPISODE_TOPIC, FRAME_TOPIC, INDEX_ATTACHMENT,
    INDEX_MEDIA_TYPE, METADATA_NAME,
};
use crate::record::{FrameChunks, ImageStream, Record};
use crate::schema::{raw_image_descriptor, RawImage, RAW_IMAGE_SCHEMA};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, WriteOptions, Writer};
use prost::Message;
use std::borrow::Cow;
use std::cell::Cell;
use std::collections::BTreeMap;
use std::io::{Cursor, Seek, SeekFrom, Write};
use std::rc::Rc;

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
    /// Channel of each image topic: `/frames` if the shard has frames, then `meta.image_topics`.
    image_channels: Vec<(String, u16)>,
    index: Vec<u8>,
    sequence: u32,
    buf: Vec<u8>,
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
        let mut image_channels = Vec::new();
        if meta.frames_tile_size.is_some() {
            image_channels.push((FRAME_TOPIC.to_string(), image_channel(&mut mcap, FRAME_TOPIC)?));
        }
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
            image_channels,
            index: Vec::new(),
            sequence: 0,
            buf: Vec::new(),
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

    /// The image streams of a record, one message per state on their channels, in chunks as
    /// `chunks` says.
    fn write_streams(
        &mut self,
        streams: &[ImageStream],
        chunks: FrameChunks,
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
        let group_size = match chunks {
            FrameChunks::WithMessage => states.max(1),
            FrameChunks::Groups(n) => n,
        };
        for group in (0..states).step_by(group_size) {
            if let FrameChunks::Groups(_) = chunks {
                // The message's chunk stays small, and a window of frames costs one or two chunk
                // reads.
                self.mcap.flush().map_err(write_err)?;
            }
            for stream in streams {
                let channel = self.image_channels.iter().find(|(t, _)| t == stream.topic).expect("checked").1;
                stream.frame_id.clone_into(&mut self.image.frame_id);
                stream.encoding.clone_into(&mut self.image.encoding);
                let n = stream.frame_bytes();
                for t in group..(group + group_size).min(states) {
                    self.image.data.clear();
                    self.image.data.extend_from_slice(&stream.data[t * n..(t + 1) * n]);
                    let step = stream.width * stream.pixel_bytes;
                    self.write_image(channel, t0 + t as u64 * period, stream.width, stream.height, step)?;
                }
            }
        }
        Ok(())
    }

    /// Append a record as its own chunk (or chunks), with its image streams `images`.
    pub fn write<R: Record>(&mut self, rec: &R, images: &[ImageStream]) -> Result<(), String> {
        let offset = self.pos.get();
        let t0 = self.write_message(rec)?;
        let states = rec.length() as usize + 1;
        self.write_streams(images, R::FRAME_CHUNKS, t0, frame_period(states), states)?;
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
