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

/// The data of the attachment record at `offset` (`length` bytes, as its summary index says), its
/// sizes bounds-checked and its CRC verified. Our own parser: `mcap::read::attachment` panics on
/// a record shorter than its header claims, and on an offset + length that overflows.
pub fn attachment_data(file: &[u8], offset: u64, length: u64) -> Result<&[u8], String> {
    let range = offset
        .checked_add(length)
        .filter(|&end| end <= file.len() as u64)
        .map(|end| offset as usize..end as usize);
    let bytes =
        range.and_then(|r| file.get(r)).ok_or("the attachment index points past the end of the file")?;
    let (op, body, after) = record(bytes).map_err(|e| format!("attachment {e}"))?;
    if op != mcap::records::op::ATTACHMENT || !after.is_empty() {
        return Err(format!("the attachment index points at opcode {op:#04x}, not one attachment record"));
    }
    // log_time u64, create_time u64, name and media_type (u32 length + bytes), data (u64 length +
    // bytes), crc u32 of everything before it.
    let mut at = 16;
    for _ in 0..2 {
        let n = u32::from_le_bytes(le(body, at)?) as usize;
        at = at.checked_add(4 + n).filter(|&a| a <= body.len()).ok_or("attachment name truncated")?;
    }
    let n = u64::from_le_bytes(le(body, at)?);
    let start = at + 8;
    let end = usize::try_from(n).ok().and_then(|n| start.checked_add(n)).filter(|&e| e <= body.len());
    let end = end.ok_or_else(|| format!("attachment claims {n} bytes of data, the record holds fewer"))?;
    let crc = u32::from_le_bytes(le(body, end)?);
    if end + 4 != body.len() {
        return Err("attachment record has bytes after its CRC".into());
    }
    if crc != 0 && crc32fast::hash(&body[..end]) != crc {
        return Err(format!("attachment CRC mismatch (stored {crc:08x}): the data is corrupted"));
    }
    Ok(&body[start..end])
}

/// Check that the summary section (from `summary_start` to the footer) is a sequence of whole
/// records and holds no attachment record, before `mcap`'s summary reader parses it (its
/// attachment parsing panics on a short record).
pub fn check_summary_records(file: &[u8], summary_start: u64) -> Result<(), String> {
    // The footer record (opcode, length, 20 bytes) and the closing magic end the file.
    let footer_at = file.len().checked_sub(8 + 29).ok_or("file too short for a footer")?;
    if summary_start == 0 {
        return Ok(());
    }
    let start = usize::try_from(summary_start).ok().filter(|&s| s >= 8 && s <= footer_at);
    let mut records = start.map(|s| &file[s..footer_at]).ok_or("summary_start points outside the file")?;
    while !records.is_empty() {
        let (op, _, after) = record(records).map_err(|e| format!("summary {e}"))?;
        if op == mcap::records::op::ATTACHMENT {
            return Err("the summary section holds an attachment record".into());
        }
        records = after;
    }
    Ok(())
}
