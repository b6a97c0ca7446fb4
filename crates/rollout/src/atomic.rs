//! Atomic file writes: a reader of a dataset directory sees a file whole or not at all, so a
//! killed run leaves nothing half-written to resume from.

use std::io::Write;
use std::path::{Path, PathBuf};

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
