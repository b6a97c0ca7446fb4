//! MCAP chunk and record parsing for random access: every size bounds-checked and every CRC
//! verified, so a damaged file gives an error, never a huge allocation or a panic.

use super::format::EPISODE_TOPIC;

/// A reusable zstd context and buffer for reading chunks.
#[derive(Default)]
pub struct ChunkBuffer {
    zstd: Option<zstd::bulk::Decompressor<'static>>,
    out: Vec<u8>,
}

/// Little-endian reads that fail with a message instead of panicking.
pub fn le<const N: usize>(b: &[u8], at: usize) -> Result<[u8; N], String> {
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
pub fn record(bytes: &[u8]) -> Result<(u8, &[u8], &[u8]), String> {
    let len = u64::from_le_bytes(le(bytes, 1)?);
    let rest = &bytes[9..];
    if (rest.len() as u64) < len {
        return Err(format!("record claims {len} bytes, only {} remain", rest.len()));
    }
    let (body, after) = rest.split_at(len as usize);
    Ok((bytes[0], body, after))
}

/// The data of the first message on `channel` among chunk `records`.
pub fn message_on(mut records: &[u8], channel: u16) -> Result<&[u8], String> {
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
