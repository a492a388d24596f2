//! How bridgebounds reads an input file: only a regular file (after following symbolic
//! links), and only up to a size limit, so that a directory, a FIFO, a device such as
//! `/dev/zero` or a symbolic-link loop is reported as what it is — never as "does not exist",
//! never read forever.
//!
//! The errors are `std::io::Error`s with a plain message, so every caller's existing
//! "`FILE`: read: …" wrapping names the file.

use std::io::{Error, ErrorKind, Read};
use std::path::Path;

/// Limit for text inputs: manifests, model files, parameter files (16 MiB).
pub const MAX_TEXT_BYTES: u64 = 16 << 20;
/// Limit for data inputs: raw logger files and MCAP files (8 GiB).
pub const MAX_DATA_BYTES: u64 = 8 << 30;

/// Opens a regular file of at most `max` bytes for reading; returns it with its size.
pub fn open_regular(path: &Path, max: u64) -> std::io::Result<(std::fs::File, u64)> {
    let meta = std::fs::metadata(path)?;
    let ft = meta.file_type();
    if ft.is_dir() {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            "is a directory, expected a file",
        ));
    }
    if !ft.is_file() {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            "is not a regular file (a device, FIFO or socket); expected a file",
        ));
    }
    if meta.len() > max {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!(
                "is {} bytes, more than the {max} this program reads",
                meta.len()
            ),
        ));
    }
    Ok((std::fs::File::open(path)?, meta.len()))
}

/// Reads a regular file of at most `max` bytes.
pub fn read_file(path: &Path, max: u64) -> std::io::Result<Vec<u8>> {
    let (f, len) = open_regular(path, max)?;
    let mut buf = Vec::with_capacity(len as usize);
    // `take` guards against a file that grows while it is read.
    f.take(max + 1).read_to_end(&mut buf)?;
    if buf.len() as u64 > max {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!("grew beyond {max} bytes while being read"),
        ));
    }
    Ok(buf)
}

/// Reads a UTF-8 text file of at most [`MAX_TEXT_BYTES`].
pub fn read_text(path: &Path) -> std::io::Result<String> {
    let buf = read_file(path, MAX_TEXT_BYTES)?;
    String::from_utf8(buf).map_err(|e| {
        Error::new(
            ErrorKind::InvalidData,
            format!(
                "is not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_what_is_not_a_regular_file() {
        let e = read_file(Path::new("."), 10).unwrap_err();
        assert!(e.to_string().contains("directory"), "{e}");
        #[cfg(unix)]
        {
            let e = read_file(Path::new("/dev/zero"), 10).unwrap_err();
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
        let e = read_file(Path::new("/nonexistent/x"), 10).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::NotFound);
    }
}
