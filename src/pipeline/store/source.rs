//! Random-access sources of a store file: positioned reads of a file on disk, or of bytes in
//! memory, so that the readers hold the summary and one record or chunk at a time, never the
//! whole file.
//!
//! This module knows nothing about MCAP: it reads byte ranges, in fixed-size pieces when a
//! range may be large (a CRC over the data section, an attachment being copied). Callers pass
//! only ranges whose lengths they have checked against the file; a range past the end is an
//! error, never an allocation.

use super::StoreError;
use std::fs::File;
use std::io::{Error, ErrorKind};
use std::ops::Range;
use std::path::Path;

/// Size of the pieces in which large ranges are read (and of the one buffer they reuse).
pub const PIECE_BYTES: usize = 1 << 20;

/// A byte source that can be read at any offset (`&self`: safe to share between readers and
/// writers that copy from it).
pub trait RandomAccess: Send + Sync {
    /// Size in bytes (fixed when the source was opened).
    fn len(&self) -> u64;

    /// True when the source holds no bytes.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Fills `buf` with the bytes at `offset..offset + buf.len()`; an error if they are not all
    /// there.
    fn read_exact_at(&self, buf: &mut [u8], offset: u64) -> std::io::Result<()>;
}

fn past_end(offset: u64, n: usize, len: u64) -> Error {
    Error::new(
        ErrorKind::UnexpectedEof,
        format!(
            "bytes {offset}..{} are past the end ({len} bytes)",
            offset + n as u64
        ),
    )
}

/// A regular file on disk, read with positioned reads (`pread` on unix).
pub struct FileSource {
    #[cfg(unix)]
    file: File,
    #[cfg(not(unix))]
    file: std::sync::Mutex<File>,
    len: u64,
}

impl FileSource {
    /// Opens a regular file of at most [`crate::input::MAX_DATA_BYTES`] (the same rule and
    /// messages as [`crate::input::read_file`]).
    pub fn open(path: &Path) -> std::io::Result<FileSource> {
        let (file, len) = crate::input::open_regular(path, crate::input::MAX_DATA_BYTES)?;
        #[cfg(not(unix))]
        let file = std::sync::Mutex::new(file);
        Ok(FileSource { file, len })
    }
}

impl RandomAccess for FileSource {
    fn len(&self) -> u64 {
        self.len
    }

    fn read_exact_at(&self, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
        if offset
            .checked_add(buf.len() as u64)
            .is_none_or(|e| e > self.len)
        {
            return Err(past_end(offset, buf.len(), self.len));
        }
        #[cfg(unix)]
        {
            std::os::unix::fs::FileExt::read_exact_at(&self.file, buf, offset)
        }
        #[cfg(not(unix))]
        {
            use std::io::{Read, Seek, SeekFrom};
            let mut f = self
                .file
                .lock()
                .map_err(|_| Error::other("file lock poisoned"))?;
            f.seek(SeekFrom::Start(offset))?;
            f.read_exact(buf)
        }
    }
}

/// Bytes in memory (`CampaignReader::from_bytes`, tests).
pub struct MemSource(pub Vec<u8>);

impl RandomAccess for MemSource {
    fn len(&self) -> u64 {
        self.0.len() as u64
    }

    fn read_exact_at(&self, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
        SliceSource(&self.0).read_exact_at(buf, offset)
    }
}

/// Borrowed bytes in memory (`verify_bytes`, `check_structure` of a buffer).
pub struct SliceSource<'a>(pub &'a [u8]);

impl RandomAccess for SliceSource<'_> {
    fn len(&self) -> u64 {
        self.0.len() as u64
    }

    fn read_exact_at(&self, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
        let src = usize::try_from(offset)
            .ok()
            .and_then(|a| Some(a..a.checked_add(buf.len())?))
            .and_then(|r| self.0.get(r))
            .ok_or_else(|| past_end(offset, buf.len(), self.len()))?;
        buf.copy_from_slice(src);
        Ok(())
    }
}

fn io_err(shown: &str, source: Error) -> StoreError {
    StoreError::Io {
        path: shown.to_string(),
        action: "read",
        source,
    }
}

/// Reads `buf.len()` bytes at `offset`.
pub(crate) fn read_at(
    src: &dyn RandomAccess,
    shown: &str,
    buf: &mut [u8],
    offset: u64,
) -> Result<(), StoreError> {
    src.read_exact_at(buf, offset).map_err(|e| io_err(shown, e))
}

/// Reads the bytes of `range`, which the caller has checked against the file's structure
/// (a record whose length was bounded by its section): refused if it leaves the source.
pub(crate) fn read_vec(
    src: &dyn RandomAccess,
    shown: &str,
    range: Range<u64>,
) -> Result<Vec<u8>, StoreError> {
    if range.start > range.end || range.end > src.len() {
        return Err(StoreError::Corrupt {
            path: shown.to_string(),
            detail: format!(
                "a record at bytes {}..{} leaves the file ({} bytes)",
                range.start,
                range.end,
                src.len()
            ),
        });
    }
    let n = usize::try_from(range.end - range.start).map_err(|_| StoreError::Corrupt {
        path: shown.to_string(),
        detail: format!("a record of {} bytes is too large", range.end - range.start),
    })?;
    let mut v = vec![0u8; n];
    read_at(src, shown, &mut v, range.start)?;
    Ok(v)
}

/// Calls `f` with the bytes of `range` in order, in pieces of at most [`PIECE_BYTES`] (one
/// buffer, reused).
pub(crate) fn for_each_piece(
    src: &dyn RandomAccess,
    shown: &str,
    range: Range<u64>,
    mut f: impl FnMut(&[u8]) -> Result<(), StoreError>,
) -> Result<(), StoreError> {
    if range.end > src.len() {
        return Err(io_err(shown, past_end(range.start, 0, src.len())));
    }
    let total = range.end.saturating_sub(range.start);
    let mut buf = vec![0u8; (total.min(PIECE_BYTES as u64)) as usize];
    let mut at = range.start;
    while at < range.end {
        let n = ((range.end - at) as usize).min(buf.len());
        read_at(src, shown, &mut buf[..n], at)?;
        f(&buf[..n])?;
        at += n as u64;
    }
    Ok(())
}

/// CRC-32 (the MCAP one) of `range`, read in pieces.
pub(crate) fn crc_of(
    src: &dyn RandomAccess,
    shown: &str,
    range: Range<u64>,
) -> Result<u32, StoreError> {
    let mut h = crc32fast::Hasher::new();
    for_each_piece(src, shown, range, |p| {
        h.update(p);
        Ok(())
    })?;
    Ok(h.finalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_cover_the_range_and_the_crc_matches_one_pass() {
        let data: Vec<u8> = (0..(3 * PIECE_BYTES + 17)).map(|i| (i * 7) as u8).collect();
        let src = MemSource(data.clone());
        let mut seen = Vec::new();
        for_each_piece(&src, "x", 5..data.len() as u64, |p| {
            assert!(p.len() <= PIECE_BYTES);
            seen.extend_from_slice(p);
            Ok(())
        })
        .unwrap();
        assert_eq!(seen, data[5..]);
        assert_eq!(
            crc_of(&src, "x", 5..data.len() as u64).unwrap(),
            crc32fast::hash(&data[5..])
        );
        assert!(read_vec(&src, "x", 0..data.len() as u64 + 1).is_err());
        let mut b = [0u8; 4];
        assert!(src.read_exact_at(&mut b, data.len() as u64 - 3).is_err());
    }
}
