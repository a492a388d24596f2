//! A raw file that grows by appends (a logger's continuous record), read incrementally.
//!
//! [`Growing::update`] reads only the bytes appended since the last look, up to the last
//! whole line, and parses them with the file's header lines in front (the lines before the
//! first data row, found once), so a day of logging is not parsed again at every look. The
//! file is read whole again when it shrank, was replaced (another device or inode: a copy
//! renamed over it), or when the new rows do not continue the old ones in time (a format
//! whose times count from the file's first row, or a rewritten file of the same length or
//! longer). Binary files (TOB1) are read whole at each change. This module knows files and
//! the ingest's table reader; nothing of runs, detection or the watch's loop.

use crate::campaign::{RawFormat, SensorSeries};
use crate::ingest::table::{read_table, FileContext};
use crate::ingest::IngestError;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Header lines looked for before the first data row.
const MAX_HEAD_LINES: usize = 64;

/// What a look found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Update {
    /// No new whole line.
    Unchanged,
    /// New rows appended to the series.
    Appended,
    /// The file was read whole (first look, shrank, replaced, or not a continuation).
    Reread,
}

/// One growing file and its samples so far.
pub struct Growing {
    path: PathBuf,
    /// (device, inode) when last read.
    id: Option<(u64, u64)>,
    /// Bytes parsed: through the last whole line.
    offset: u64,
    /// The lines before the first data row; `None` when not found (read whole each time).
    head: Option<Vec<u8>>,
    /// The last whole line parsed: a file rewritten in place is one where it changed.
    last_line: Vec<u8>,
    /// The samples so far, by manifest slot (as [`read_table`] gives them).
    pub series: Vec<(usize, SensorSeries)>,
    /// Times the file was read whole.
    pub rereads: u64,
}

fn file_id(meta: &std::fs::Metadata) -> Option<(u64, u64)> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        Some((meta.dev(), meta.ino()))
    }
    #[cfg(not(unix))]
    {
        let _ = meta;
        None
    }
}

fn io_error(path: &Path, source: std::io::Error) -> IngestError {
    IngestError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The bytes through the last line feed.
fn whole_lines(bytes: &[u8]) -> &[u8] {
    let cut = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    &bytes[..cut]
}

impl Growing {
    pub fn new(path: PathBuf) -> Growing {
        Growing {
            path,
            id: None,
            offset: 0,
            head: None,
            last_line: Vec::new(),
            series: Vec::new(),
            rereads: 0,
        }
    }

    /// Bytes parsed so far.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    /// Reads what was appended since the last look (see the module docs).
    pub fn update(&mut self, ctx: &FileContext<'_>) -> Result<Update, IngestError> {
        let meta = std::fs::metadata(&self.path).map_err(|e| io_error(&self.path, e))?;
        let id = file_id(&meta);
        let incremental = self.head.is_some()
            && self.id == id
            && meta.len() >= self.offset
            && ctx.spec.format != RawFormat::Tob1;
        if !incremental {
            return self.reread(ctx);
        }
        if meta.len() == self.offset {
            return Ok(Update::Unchanged);
        }
        let back = self.last_line.len() as u64;
        let new = self.read_from(self.offset - back, meta.len())?;
        if new.get(..back as usize) != Some(&self.last_line[..]) {
            return self.reread(ctx); // rewritten in place
        }
        let chunk = whole_lines(&new[back as usize..]);
        if chunk.is_empty() {
            return Ok(Update::Unchanged);
        }
        let head = self.head.as_deref().unwrap_or_default();
        let mut text = Vec::with_capacity(head.len() + chunk.len());
        text.extend_from_slice(head);
        text.extend_from_slice(chunk);
        let parsed = match read_table(ctx, &text) {
            Ok(d) => d.series,
            // A chunk that does not parse on its own (a format the header trick does not
            // fit): the whole file says what is wrong, or reads.
            Err(_) => return self.reread(ctx),
        };
        if !self.continues(&parsed) {
            return self.reread(ctx);
        }
        for (slot, s) in parsed {
            if let Some((_, dst)) = self.series.iter_mut().find(|(k, _)| *k == slot) {
                dst.log_time.extend_from_slice(&s.log_time);
                dst.value.extend_from_slice(&s.value);
                dst.flags.extend_from_slice(&s.flags);
                dst.sequence.extend_from_slice(&s.sequence);
            }
        }
        self.offset += chunk.len() as u64;
        self.last_line = last_line(chunk).to_vec();
        Ok(Update::Appended)
    }

    /// True when `parsed` has the same channels and each starts after the last sample so far.
    fn continues(&self, parsed: &[(usize, SensorSeries)]) -> bool {
        parsed.len() == self.series.len()
            && parsed.iter().all(|(slot, s)| {
                let old = self.series.iter().find(|(k, _)| k == slot);
                match (old.and_then(|(_, o)| o.log_time.last()), s.log_time.first()) {
                    (Some(a), Some(b)) => b > a,
                    (Some(_), None) => true,
                    (None, _) => false,
                }
            })
    }

    /// Reads bytes `from..to` of the file (what was there when looked at).
    fn read_from(&self, from: u64, to: u64) -> Result<Vec<u8>, IngestError> {
        let mut f = std::fs::File::open(&self.path).map_err(|e| io_error(&self.path, e))?;
        f.seek(SeekFrom::Start(from))
            .map_err(|e| io_error(&self.path, e))?;
        let want = to.saturating_sub(from).min(crate::input::MAX_DATA_BYTES);
        let mut buf = Vec::new();
        f.take(want)
            .read_to_end(&mut buf)
            .map_err(|e| io_error(&self.path, e))?;
        Ok(buf)
    }

    /// Reads the whole file (through its last whole line) and finds its header lines.
    fn reread(&mut self, ctx: &FileContext<'_>) -> Result<Update, IngestError> {
        let meta = std::fs::metadata(&self.path).map_err(|e| io_error(&self.path, e))?;
        let bytes = crate::input::read_file(&self.path, crate::input::MAX_DATA_BYTES)
            .map_err(|e| io_error(&self.path, e))?;
        let binary = ctx.spec.format == RawFormat::Tob1;
        let data = if binary {
            &bytes[..]
        } else {
            whole_lines(&bytes)
        };
        let parsed = read_table(ctx, data)?;
        self.series = parsed.series;
        self.offset = data.len() as u64;
        self.id = file_id(&meta);
        self.head = if binary {
            None
        } else {
            header_lines(ctx, data)
        };
        self.last_line = last_line(data).to_vec();
        self.rereads += 1;
        Ok(Update::Reread)
    }
}

/// The last line of whole lines (with its line feed).
fn last_line(data: &[u8]) -> &[u8] {
    let body = &data[..data.len().saturating_sub(1)];
    let start = body.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    &data[start..]
}

/// The lines before the first data row: the shortest run of first lines that parses to a
/// sample, without its last line.
fn header_lines(ctx: &FileContext<'_>, data: &[u8]) -> Option<Vec<u8>> {
    let mut end = 0;
    for line in data.split_inclusive(|&b| b == b'\n').take(MAX_HEAD_LINES) {
        let upto = end + line.len();
        if let Ok(d) = read_table(ctx, &data[..upto]) {
            if d.series.iter().any(|(_, s)| !s.is_empty()) {
                return Some(data[..end].to_vec());
            }
        }
        end = upto;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::Manifest;
    use std::io::Write;

    const MANIFEST: &str = r##"
[campaign]
name = "t"
start = "2026-05-03T10:00:00-05:00"
[bridge]
name = "b"
model = "bridge.toml"
[vehicle]
model = "truck.toml"
[[sensor]]
id = "A"
kind = "deflection"
girder = 1
span = 1
x = "1 m"
y = "0 m"
unit = "mm"
sample_rate_hz = 10
[[sensor]]
id = "B"
kind = "strain"
girder = 1
span = 1
x = "1 m"
y = "0 m"
unit = "ue"
sample_rate_hz = 10
[[run]]
id = "r"
lane = "3 m"
direction = "increasing-x"
speed = "10 m/s"
start = "2026-05-03T10:00:00-05:00"
[[run.file]]
path = "x.csv"
format = "csv-wide"
time_format = "relative-s"
comment_prefix = "#"
[run.file.columns]
"A" = "a"
"B" = "b"
"##;

    fn rows(from: usize, to: usize) -> String {
        (from..to)
            .map(|i| format!("{:.1},{},{}\n", i as f64 * 0.1, i % 7, (i * 3) % 11))
            .collect()
    }

    fn whole(ctx: &FileContext<'_>, path: &Path) -> Vec<(usize, SensorSeries)> {
        read_table(ctx, whole_lines(&std::fs::read(path).unwrap()))
            .unwrap()
            .series
    }

    fn same(a: &[(usize, SensorSeries)], b: &[(usize, SensorSeries)]) {
        assert_eq!(a.len(), b.len());
        for ((ka, sa), (kb, sb)) in a.iter().zip(b) {
            assert_eq!(ka, kb);
            assert_eq!(sa.log_time, sb.log_time);
            assert_eq!(sa.value, sb.value);
            assert_eq!(sa.flags, sb.flags);
        }
    }

    #[test]
    fn appends_are_read_alone_and_give_what_a_whole_read_gives() {
        let dir = std::env::temp_dir().join(format!("bb-growing-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.csv");
        let m = Manifest::from_toml_str(MANIFEST, "campaign.toml").unwrap();
        let spec = &m.runs[0].files[0];
        let ctx = FileContext {
            manifest: &m,
            shown: "x.csv",
            spec,
            run_start_ns: m.runs[0].start.unix_ns(),
            utc_offset: m.utc_offset(),
        };
        std::fs::write(&path, format!("# logger\ntime,a,b\n{}", rows(0, 50))).unwrap();
        let mut g = Growing::new(path.clone());
        assert_eq!(g.update(&ctx).unwrap(), Update::Reread);
        // Appends, the last one ending inside a line.
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap();
        f.write_all(rows(50, 120).as_bytes()).unwrap();
        f.write_all(b"12.0,1,").unwrap();
        assert_eq!(g.update(&ctx).unwrap(), Update::Appended);
        assert_eq!(g.update(&ctx).unwrap(), Update::Unchanged);
        f.write_all(b"2\n").unwrap();
        f.write_all(rows(121, 200).as_bytes()).unwrap();
        assert_eq!(g.update(&ctx).unwrap(), Update::Appended);
        assert_eq!(g.rereads, 1, "appends are not read whole");
        same(&g.series, &whole(&ctx, &path));
        assert_eq!(g.series[0].1.len(), 200);
        // Truncated and written again: read whole.
        std::fs::write(&path, format!("# logger\ntime,a,b\n{}", rows(0, 30))).unwrap();
        assert_eq!(g.update(&ctx).unwrap(), Update::Reread);
        same(&g.series, &whole(&ctx, &path));
        // Replaced by a longer copy renamed over it (another inode).
        let tmp = dir.join("x.csv.part");
        std::fs::write(&tmp, format!("# logger\ntime,a,b\n{}", rows(0, 90))).unwrap();
        std::fs::rename(&tmp, &path).unwrap();
        assert_eq!(g.update(&ctx).unwrap(), Update::Reread);
        same(&g.series, &whole(&ctx, &path));
        assert_eq!(g.series[1].1.len(), 90);
        // Rewritten in place, longer, with rows that do not continue the old ones.
        let other: String = rows(0, 95).replace(",", ",1");
        std::fs::write(&path, format!("# logger\ntime,a,b\n{other}")).unwrap();
        g.update(&ctx).unwrap();
        same(&g.series, &whole(&ctx, &path));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
