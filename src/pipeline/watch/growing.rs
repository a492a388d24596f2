//! A raw file that grows by appends (a logger's continuous record), read incrementally.
//!
//! [`Growing::update`] reads only the bytes appended since the last look, up to the last
//! whole line, and parses them with the file's header lines in front (the lines before the
//! first data row, found once), so a day of logging is not parsed again at every look. The
//! file is read whole again when it shrank, was replaced (another device or inode: a copy
//! renamed over it), or when the new rows do not continue the old ones in time (a format
//! whose times count from the file's first row, or a rewritten file of the same length or
//! longer). A binary file (TOB1) is read the same way by whole records: its five header
//! lines are the header (parsed once, with the record size they give), the records after
//! them the rows; a partial last record waits for the rest of its bytes.
//!
//! What was read is a **snapshot** ([`Growing::snapshot`]): the file's first `offset` bytes
//! (whole lines or records), their CRC-32 (kept up to date as appends are read) and the samples parsed
//! from them, the same samples a whole read of those bytes gives (sequence numbers that
//! count rows go on counting across appends). `watch` ingests runs from it, so a file that
//! goes on growing while a run is judged never makes the run wait.
//!
//! The lines after the header are parsed in **blocks** of whole lines (at most [`BLOCK`]
//! bytes, small appends merged into the last block), each with its byte range, the span of
//! its samples' times and its CRC-32, so [`Growing::excerpt`] gives the header and the
//! blocks that meet given time windows, read back from the file and checked against their
//! CRC: what the campaign file attaches of a record for the runs cut from it, bounded by
//! their windows, not by the record. This module knows files and the ingest's table reader;
//! nothing of runs, detection or the watch's loop.

use crate::campaign::{RawFormat, SensorSeries};
use crate::ingest::read::read_table;
use crate::ingest::table::FileContext;
use crate::ingest::IngestError;
use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Header lines looked for before the first data row.
const MAX_HEAD_LINES: usize = 64;

/// Largest block of lines parsed in one piece (and the grain of an excerpt).
pub const BLOCK: usize = 256 * 1024;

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

/// How the bytes after the header divide into rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Grain {
    /// Text: lines ended by a line feed.
    Lines,
    /// TOB1: binary records of this many bytes.
    Records(usize),
}

impl Grain {
    /// The whole rows at the start of `bytes` (which start at a row).
    fn whole(self, bytes: &[u8]) -> &[u8] {
        match self {
            Grain::Lines => whole_lines(bytes),
            Grain::Records(size) => &bytes[..bytes.len() / size * size],
        }
    }

    /// The last row of whole rows.
    fn last(self, data: &[u8]) -> &[u8] {
        match self {
            Grain::Lines => last_line(data),
            Grain::Records(size) => &data[data.len().saturating_sub(size)..],
        }
    }

    /// Whole rows cut into pieces of at most [`BLOCK`] bytes (a longer row is a piece alone).
    fn pieces(self, rows: &[u8]) -> Vec<&[u8]> {
        match self {
            Grain::Lines => pieces(rows),
            Grain::Records(size) => rows.chunks((BLOCK / size).max(1) * size).collect(),
        }
    }
}

/// Whole lines parsed in one piece: where they are, the span of their samples' times and
/// their CRC-32.
#[derive(Clone)]
struct Block {
    offset: u64,
    len: u64,
    /// Times of the earliest and latest sample in it (`None`: no samples).
    span: Option<(u64, u64)>,
    crc: crc32fast::Hasher,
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
    /// Lines, or a TOB1 file's records.
    grain: Grain,
    /// The last whole line (record) parsed: a file rewritten in place is one where it changed.
    last_line: Vec<u8>,
    /// The samples so far, by manifest slot (as [`read_table`] gives them).
    pub series: Vec<(usize, SensorSeries)>,
    /// The file's facts (as [`read_table`] gives them for the bytes read).
    pub facts: BTreeMap<String, String>,
    /// CRC-32 of the bytes read (`..offset`).
    crc: crc32fast::Hasher,
    /// The lines after the header, as parsed (empty when there is no header: read whole).
    blocks: Vec<Block>,
    /// Times the file was read whole.
    pub rereads: u64,
}

/// The bytes of a file read so far and their samples (see the module docs).
pub struct Snapshot<'g> {
    /// Bytes read: the file's first `len` bytes.
    pub len: u64,
    /// Their CRC-32.
    pub crc: u32,
    pub series: &'g [(usize, SensorSeries)],
    pub facts: &'g BTreeMap<String, String>,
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

/// Whole lines cut into pieces of at most [`BLOCK`] bytes (a longer line is a piece alone).
fn pieces(lines: &[u8]) -> Vec<&[u8]> {
    let mut out = Vec::new();
    let mut rest = lines;
    while !rest.is_empty() {
        let cut = if rest.len() <= BLOCK {
            rest.len()
        } else {
            match rest[..BLOCK].iter().rposition(|&b| b == b'\n') {
                Some(i) => i + 1,
                None => rest
                    .iter()
                    .position(|&b| b == b'\n')
                    .map_or(rest.len(), |i| i + 1),
            }
        };
        out.push(&rest[..cut]);
        rest = &rest[cut..];
    }
    out
}

/// The span of the samples' times of a parse.
fn span_of(series: &[(usize, SensorSeries)]) -> Option<(u64, u64)> {
    let firsts = series.iter().filter_map(|(_, s)| s.log_time.first());
    let lasts = series.iter().filter_map(|(_, s)| s.log_time.last());
    Some((*firsts.min()?, *lasts.max()?))
}

impl Growing {
    pub fn new(path: PathBuf) -> Growing {
        Growing {
            path,
            id: None,
            offset: 0,
            head: None,
            grain: Grain::Lines,
            last_line: Vec::new(),
            series: Vec::new(),
            facts: BTreeMap::new(),
            crc: crc32fast::Hasher::new(),
            blocks: Vec::new(),
            rereads: 0,
        }
    }

    /// Bytes parsed so far.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    /// What was read so far (nothing before the first [`update`](Self::update)).
    pub fn snapshot(&self) -> Option<Snapshot<'_>> {
        self.id.map(|_| Snapshot {
            len: self.offset,
            crc: self.crc.clone().finalize(),
            series: &self.series,
            facts: &self.facts,
        })
    }

    /// The header lines and every block of lines with a sample in one of `windows`
    /// (inclusive ns ranges), in file order, read back from the file and checked against
    /// the CRC they had when parsed: a file of the same format whose samples in the windows
    /// are those read. `None` when the file is not read in blocks (no header found, binary).
    pub fn excerpt(&self, windows: &[(u64, u64)]) -> Result<Option<Vec<u8>>, IngestError> {
        let Some(head) = self.head.as_ref().filter(|_| !self.blocks.is_empty()) else {
            return Ok(None);
        };
        let mut out = head.clone();
        let meets = |b: &Block| {
            b.span
                .is_some_and(|(lo, hi)| windows.iter().any(|&(a, z)| lo <= z && a <= hi))
        };
        for b in self.blocks.iter().filter(|b| meets(b)) {
            let bytes = self.read_from(b.offset, b.offset + b.len)?;
            if bytes.len() as u64 != b.len || crc32fast::hash(&bytes) != b.crc.clone().finalize() {
                return Err(io_error(
                    &self.path,
                    std::io::Error::other(format!(
                        "bytes {}..{} changed since they were read",
                        b.offset,
                        b.offset + b.len
                    )),
                ));
            }
            out.extend_from_slice(&bytes);
        }
        Ok(Some(out))
    }

    /// Reads what was appended since the last look (see the module docs).
    pub fn update(&mut self, ctx: &FileContext<'_>) -> Result<Update, IngestError> {
        let meta = std::fs::metadata(&self.path).map_err(|e| io_error(&self.path, e))?;
        let id = file_id(&meta);
        let incremental = self.head.is_some()
            && self.id == id
            && meta.len() >= self.offset
            && (self.grain == Grain::Lines) == (ctx.spec.format != RawFormat::Tob1);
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
        let chunk = self.grain.whole(&new[back as usize..]);
        if chunk.is_empty() {
            return Ok(Update::Unchanged);
        }
        for piece in self.grain.pieces(chunk) {
            // A piece that does not parse on its own (a format the header trick does not
            // fit) or does not continue the rows before: the whole file says what is wrong,
            // or reads.
            if !self.append(ctx, piece) {
                return self.reread(ctx);
            }
        }
        Ok(Update::Appended)
    }

    /// Parses whole lines that follow the bytes read (with the header in front) and appends
    /// their samples and their block; false when they do not parse alone or do not continue
    /// the samples before (nothing is changed then).
    fn append(&mut self, ctx: &FileContext<'_>, piece: &[u8]) -> bool {
        let head = self.head.as_deref().unwrap_or_default();
        let mut text = Vec::with_capacity(head.len() + piece.len());
        text.extend_from_slice(head);
        text.extend_from_slice(piece);
        // The lines appended are a part of the file: a mapped sensor of a long-format file
        // without lines in them is not an error (a whole read still says so).
        let part = FileContext { part: true, ..*ctx };
        let Ok(d) = read_table(&part, &text) else {
            return false;
        };
        let first = self.blocks.is_empty() && self.series.is_empty();
        let long = ctx.spec.format == crate::campaign::RawFormat::CsvLong;
        if !first && !self.continues(&d.series, long) {
            return false;
        }
        let span = span_of(&d.series);
        if first {
            self.series = d.series;
            self.facts = d.facts;
        } else {
            self.extend(d.series);
            add_rows(&mut self.facts, d.facts.get("rows").cloned());
        }
        let mut crc = crc32fast::Hasher::new();
        crc.update(piece);
        self.push_block(piece.len() as u64, span, crc);
        self.crc.update(piece);
        self.offset += piece.len() as u64;
        self.last_line = self.grain.last(piece).to_vec();
        true
    }

    /// Appends a parse's samples (which continue the series); a sensor first seen in it (a
    /// long-format file) joins the series in slot order, as a whole read gives them.
    fn extend(&mut self, parsed: Vec<(usize, SensorSeries)>) {
        for (slot, s) in parsed {
            if !self.series.iter().any(|(k, _)| *k == slot) {
                let at = self.series.partition_point(|(k, _)| *k < slot);
                self.series.insert(at, (slot, s));
                continue;
            }
            if let Some((_, dst)) = self.series.iter_mut().find(|(k, _)| *k == slot) {
                let shift = if counts(&dst.sequence) && counts(&s.sequence) {
                    dst.len() as u32
                } else {
                    0
                };
                dst.log_time.extend_from_slice(&s.log_time);
                dst.value.extend_from_slice(&s.value);
                dst.flags.extend_from_slice(&s.flags);
                dst.sequence
                    .extend(s.sequence.iter().map(|q| q.wrapping_add(shift)));
            }
        }
    }

    /// Adds the block of `len` bytes at the end of those read, merged into the last block
    /// while that stays under [`BLOCK`] bytes.
    fn push_block(&mut self, len: u64, span: Option<(u64, u64)>, crc: crc32fast::Hasher) {
        if let Some(last) = self.blocks.last_mut() {
            if last.len + len <= BLOCK as u64 {
                last.len += len;
                last.crc.combine(&crc);
                last.span = match (last.span, span) {
                    (Some((a, b)), Some((c, d))) => Some((a.min(c), b.max(d))),
                    (x, y) => x.or(y),
                };
                return;
            }
        }
        self.blocks.push(Block {
            offset: self.offset,
            len,
            span,
            crc,
        });
    }

    /// True when each channel of `parsed` starts after its last sample so far. A wide format
    /// gives every channel in every piece; a long-format file's piece (a line per sample)
    /// may lack a channel (a dropout, a slower channel) or bring one first seen (a sensor
    /// switched on), which a whole read gives in slot order.
    fn continues(&self, parsed: &[(usize, SensorSeries)], long: bool) -> bool {
        let sorted = |v: &[(usize, SensorSeries)]| v.windows(2).all(|w| w[0].0 < w[1].0);
        (parsed.len() == self.series.len() || (long && sorted(&self.series) && sorted(parsed)))
            && parsed.iter().all(|(slot, s)| {
                let old = self.series.iter().find(|(k, _)| k == slot);
                match (old.map(|(_, o)| o.log_time.last()), s.log_time.first()) {
                    (Some(Some(a)), Some(b)) => b > a,
                    (Some(Some(_)), None) => true,
                    (None, _) => long,
                    (Some(None), _) => false,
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

    /// Reads the whole file (through its last whole line or record), finds its header and
    /// parses the rows after it in blocks; in one piece when that does not give what a
    /// whole read gives (no header found, a block that does not parse alone or continue).
    /// On error nothing is changed: the last good snapshot stays.
    fn reread(&mut self, ctx: &FileContext<'_>) -> Result<Update, IngestError> {
        let meta = std::fs::metadata(&self.path).map_err(|e| io_error(&self.path, e))?;
        let bytes = crate::input::read_file(&self.path, crate::input::MAX_DATA_BYTES)
            .map_err(|e| io_error(&self.path, e))?;
        let (grain, data, head) = match ctx.spec.format {
            RawFormat::Tob1 => tob1_rows(ctx, &bytes),
            _ => {
                let data = whole_lines(&bytes);
                (Grain::Lines, data, header_lines(ctx, data))
            }
        };
        let mut fresh = Growing::new(self.path.clone());
        fresh.id = file_id(&meta);
        fresh.rereads = self.rereads + 1;
        fresh.grain = grain;
        if let Some(head) = &head {
            let mut blocks = Growing::new(self.path.clone());
            blocks.id = fresh.id;
            blocks.rereads = fresh.rereads;
            blocks.grain = grain;
            blocks.crc.update(head);
            blocks.offset = head.len() as u64;
            blocks.head = Some(head.clone());
            if grain
                .pieces(&data[head.len()..])
                .into_iter()
                .all(|p| blocks.append(ctx, p))
            {
                *self = blocks;
                return Ok(Update::Reread);
            }
        }
        let parsed = read_table(ctx, data)?;
        fresh.series = parsed.series;
        fresh.facts = parsed.facts;
        fresh.crc.update(data);
        fresh.offset = data.len() as u64;
        fresh.last_line = grain.last(data).to_vec();
        if let Some(head) = head {
            // One block of every line after the header.
            let body = &data[head.len()..];
            let mut crc = crc32fast::Hasher::new();
            crc.update(body);
            fresh.blocks.push(Block {
                offset: head.len() as u64,
                len: body.len() as u64,
                span: span_of(&fresh.series),
                crc,
            });
            fresh.head = Some(head);
        }
        *self = fresh;
        Ok(Update::Reread)
    }
}

/// True when sequence numbers count the samples (`0, 1, …, n - 1`: a file without a RECORD
/// column): those of an appended chunk, counted from its first row, then go on counting
/// from the samples before, as in a whole read.
fn counts(seq: &[u32]) -> bool {
    seq.first() == Some(&0) && seq.last().is_some_and(|&l| l as usize + 1 == seq.len())
}

/// Adds the data rows of an appended chunk to the file's `rows` fact (when it has one).
fn add_rows(facts: &mut BTreeMap<String, String>, chunk_rows: Option<String>) {
    let (Some(old), Some(new)) = (facts.get("rows"), chunk_rows) else {
        return;
    };
    if let (Ok(a), Ok(b)) = (old.parse::<u64>(), new.parse::<u64>()) {
        facts.insert("rows".into(), (a + b).to_string());
    }
}

/// The last line of whole lines (with its line feed).
fn last_line(data: &[u8]) -> &[u8] {
    let body = &data[..data.len().saturating_sub(1)];
    let start = body.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    &data[start..]
}

/// A TOB1 file's bytes through its last whole record, and its header (the five lines) when
/// at least one record follows it: a partial last record is left for a later look. The
/// whole bytes, without a header, when the header does not parse (the read says why).
fn tob1_rows<'b>(ctx: &FileContext<'_>, bytes: &'b [u8]) -> (Grain, &'b [u8], Option<Vec<u8>>) {
    let Ok((data_at, size)) = crate::ingest::tob1::record_span(ctx.shown, bytes) else {
        return (Grain::Lines, bytes, None);
    };
    let grain = Grain::Records(size);
    let data = &bytes[..data_at + grain.whole(&bytes[data_at..]).len()];
    let head = (data.len() > data_at).then(|| bytes[..data_at].to_vec());
    (grain, data, head)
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

    /// The context of the manifest's first run's first file.
    fn run_file(m: &Manifest) -> FileContext<'_> {
        let spec = &m.runs[0].files[0];
        FileContext {
            manifest: m,
            shown: spec.path.as_str(),
            spec,
            run_start_ns: m.runs[0].start.unix_ns(),
            utc_offset: m.utc_offset(),
            part: false,
        }
    }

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
            assert_eq!(
                sa.sequence, sb.sequence,
                "sequence numbers as a whole read's"
            );
        }
    }

    /// The snapshot is the file's whole lines: their length and CRC, and the samples.
    fn snapshot_is_whole_lines(g: &Growing, path: &Path) {
        let bytes = std::fs::read(path).unwrap();
        let lines = whole_lines(&bytes);
        let snap = g.snapshot().unwrap();
        assert_eq!(snap.len, lines.len() as u64);
        assert_eq!(snap.crc, crc32fast::hash(lines));
        assert_eq!(snap.series.len(), g.series.len());
    }

    #[test]
    fn appends_are_read_alone_and_give_what_a_whole_read_gives() {
        let dir = std::env::temp_dir().join(format!("bb-growing-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.csv");
        let m = Manifest::from_toml_str(MANIFEST, "campaign.toml").unwrap();
        let ctx = run_file(&m);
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
        snapshot_is_whole_lines(&g, &path);
        f.write_all(b"2\n").unwrap();
        f.write_all(rows(121, 200).as_bytes()).unwrap();
        assert_eq!(g.update(&ctx).unwrap(), Update::Appended);
        assert_eq!(g.rereads, 1, "appends are not read whole");
        same(&g.series, &whole(&ctx, &path));
        snapshot_is_whole_lines(&g, &path);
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
        snapshot_is_whole_lines(&g, &path);
        // Rewritten in place, longer, with rows that do not continue the old ones.
        let other: String = rows(0, 95).replace(",", ",1");
        std::fs::write(&path, format!("# logger\ntime,a,b\n{other}")).unwrap();
        g.update(&ctx).unwrap();
        same(&g.series, &whole(&ctx, &path));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A long-format file (a line per sample) grows by pieces that lack a sensor (a dropout
    /// across looks) or bring one first seen (B switched on late): read by appends alone,
    /// the samples and sequence numbers a whole read gives. With B mapped by
    /// `[run.file.columns]`, a whole read without its lines is the error `run` gives.
    #[test]
    fn a_long_file_whose_pieces_lack_a_sensor_is_read_by_appends() {
        let dir = std::env::temp_dir().join(format!("bb-growing-long-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.csv");
        let long = MANIFEST
            .replace("format = \"csv-wide\"", "format = \"csv-long\"")
            .replace("comment_prefix = \"#\"\n", "");
        let by_id = long.replace("[run.file.columns]\n\"A\" = \"a\"\n\"B\" = \"b\"\n", "");
        let mapped = long.replace(
            "\"A\" = \"a\"\n\"B\" = \"b\"",
            "\"A\" = \"A\"\n\"B\" = \"B\"",
        );
        let m = Manifest::from_toml_str(&by_id, "campaign.toml").unwrap();
        let ctx = run_file(&m);
        // A alone for 2 s, then A and B; B without lines for 3 s from 5 s.
        let lines = |from: usize, to: usize| -> String {
            (from..to)
                .map(|i| {
                    let t = i as f64 * 0.1;
                    let mut l = format!("{t:.1},A,{}\n", i % 7);
                    if i >= 20 && !(50..80).contains(&i) {
                        l.push_str(&format!("{t:.1},B,{}\n", (i * 3) % 11));
                    }
                    l
                })
                .collect()
        };
        std::fs::write(&path, format!("time,sensor,value\n{}", lines(0, 10))).unwrap();
        let mut g = Growing::new(path.clone());
        assert_eq!(g.update(&ctx).unwrap(), Update::Reread);
        assert_eq!(g.series.len(), 1);
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap();
        for (a, b) in [(10, 30), (30, 55), (55, 60), (60, 75), (75, 100)] {
            f.write_all(lines(a, b).as_bytes()).unwrap();
            assert_eq!(g.update(&ctx).unwrap(), Update::Appended, "lines {a}..{b}");
            same(&g.series, &whole(&ctx, &path));
        }
        assert_eq!(g.rereads, 1, "appends are not read whole");
        assert_eq!(g.series.len(), 2);
        assert_eq!(g.series[1].1.len(), 100 - 20 - 30);
        // B mapped: a whole read of a file without its lines says so, as `run` does.
        let m = Manifest::from_toml_str(&mapped, "campaign.toml").unwrap();
        let ctx = run_file(&m);
        std::fs::write(&path, format!("time,sensor,value\n{}", lines(0, 10))).unwrap();
        let e = Growing::new(path.clone()).update(&ctx).err().unwrap();
        assert!(e.to_string().contains("no rows for sensor \"B\""), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_excerpt_holds_the_samples_of_its_windows_and_is_refused_when_they_changed() {
        let dir = std::env::temp_dir().join(format!("bb-growing-x-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.csv");
        let m = Manifest::from_toml_str(MANIFEST, "campaign.toml").unwrap();
        let ctx = run_file(&m);
        // More than a block read whole, then appends: several blocks.
        std::fs::write(&path, format!("# logger\ntime,a,b\n{}", rows(0, 40_000))).unwrap();
        let mut g = Growing::new(path.clone());
        g.update(&ctx).unwrap();
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap();
        for k in 0..50 {
            f.write_all(rows(40_000 + 100 * k, 40_100 + 100 * k).as_bytes())
                .unwrap();
            g.update(&ctx).unwrap();
        }
        assert!(g.blocks.len() >= 2, "{} blocks", g.blocks.len());
        same(&g.series, &whole(&ctx, &path));
        let t0 = m.runs[0].start.unix_ns();
        let windows = [
            (t0 + 1_000_000_000_000, t0 + 1_010_000_000_000),
            (t0 + 4_400_000_000_000, t0 + 4_410_000_000_000),
        ];
        let x = g.excerpt(&windows).unwrap().unwrap();
        assert!(x.len() < BLOCK * 4, "an excerpt of {} bytes", x.len());
        let part = read_table(&ctx, &x).unwrap().series;
        for ((_, a), (_, b)) in part.iter().zip(&g.series) {
            for &(lo, hi) in &windows {
                let (wa, wb) = (a.window(lo, hi + 1), b.window(lo, hi + 1));
                assert!(!wa.is_empty());
                assert_eq!(wa.log_time, wb.log_time);
                assert_eq!(wa.value, wb.value);
            }
        }
        // A block rewritten in place (same length): the excerpt is refused.
        let mut bytes = std::fs::read(&path).unwrap();
        let at = bytes.len() - 30;
        bytes[at] = if bytes[at] == b'1' { b'2' } else { b'1' };
        std::fs::write(&path, &bytes).unwrap();
        let late = [(t0 + 4_400_000_000_000, t0 + 4_410_000_000_000)];
        let e = g.excerpt(&late).unwrap_err().to_string();
        assert!(e.contains("changed since they were read"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A TOB1 file of `n` records (SECONDS, NANOSECONDS, RECORD, then the two sensors' IEEE4
    /// and FP2 fields) at 10 Hz from the manifest's start, logger clock at UTC−5.
    fn tob1(n: u32) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(b"\"TOB1\",\"B\",\"CR6\",\"1\",\"OS\",\"CPU:t\",\"2\",\"Fast\"\r\n");
        b.extend_from_slice(b"\"SECONDS\",\"NANOSECONDS\",\"RECORD\",\"a\",\"b\"\r\n");
        b.extend_from_slice(b"\"SECONDS\",\"NANOSECONDS\",\"RN\",\"mm\",\"ue\"\r\n");
        b.extend_from_slice(b"\"\",\"\",\"\",\"Smp\",\"Smp\"\r\n");
        b.extend_from_slice(b"\"ULONG\",\"ULONG\",\"ULONG\",\"IEEE4\",\"FP2\"\r\n");
        // 2026-05-03T10:00:00 on the logger's clock, in seconds since 1990-01-01.
        let t0 = (1_777_820_400i64 - 5 * 3600 - crate::ingest::tob1::CAMPBELL_EPOCH_S) as u32;
        for i in 0..n {
            b.extend_from_slice(&(t0 + i / 10).to_le_bytes());
            b.extend_from_slice(&((i % 10) * 100_000_000).to_le_bytes());
            b.extend_from_slice(&(500 + i).to_le_bytes());
            b.extend_from_slice(&((i % 13) as f32 * 0.25).to_le_bytes());
            let v = crate::ingest::tob1::to_fp2((i % 7) as f64 - 3.0);
            b.extend_from_slice(&v.to_be_bytes());
        }
        b
    }

    #[test]
    fn a_tob1_file_is_read_by_whole_records_as_it_grows_and_gives_what_a_whole_read_gives() {
        let dir = std::env::temp_dir().join(format!("bb-growing-tob1-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.dat");
        let text = MANIFEST.replace(
            "path = \"x.csv\"\nformat = \"csv-wide\"\ntime_format = \"relative-s\"\ncomment_prefix = \"#\"",
            "path = \"x.dat\"\nformat = \"tob1\"",
        );
        let m = Manifest::from_toml_str(&text, "campaign.toml").unwrap();
        let spec = &m.runs[0].files[0];
        assert_eq!(spec.format, RawFormat::Tob1);
        let ctx = run_file(&m);
        let full = tob1(30_000);
        let head = tob1(0).len();
        let size = 4 + 4 + 4 + 4 + 2;
        // The header and two records and a half, then appends cut anywhere (mid-record),
        // more than a block in one of them.
        let mut cuts = vec![
            head + 2 * size + 7,
            head + 2 * size + 9,
            head + 40 * size + 3,
        ];
        cuts.extend([70_001, 70_002, 400_123, 400_124 + size, full.len()]);
        std::fs::write(&path, &full[..cuts[0]]).unwrap();
        let mut g = Growing::new(path.clone());
        assert_eq!(g.update(&ctx).unwrap(), Update::Reread);
        let mut done = cuts[0];
        for &cut in &cuts[1..] {
            let mut f = std::fs::OpenOptions::new()
                .append(true)
                .open(&path)
                .unwrap();
            f.write_all(&full[done..cut]).unwrap();
            done = cut;
            let u = g.update(&ctx).unwrap();
            assert_ne!(u, Update::Reread, "appends are not read whole (at {cut})");
            // Through the last whole record: a partial one waits.
            let whole = head + (cut - head) / size * size;
            let snap = g.snapshot().unwrap();
            assert_eq!(snap.len, whole as u64, "at {cut}");
            assert_eq!(snap.crc, crc32fast::hash(&full[..whole]));
            let expect = read_table(&ctx, &full[..whole]).unwrap();
            same(&g.series, &expect.series);
            assert_eq!(g.facts, expect.facts, "the facts a whole read gives");
        }
        assert_eq!(g.rereads, 1);
        assert_eq!(g.series[0].1.len(), 30_000);
        assert!(g.blocks.len() >= 2, "{} blocks", g.blocks.len());
        // The excerpt of a window is a TOB1 file holding the window's samples.
        let t0 = m.runs[0].start.unix_ns();
        let w = (t0 + 1_000_000_000_000, t0 + 1_010_000_000_000);
        let x = g.excerpt(&[w]).unwrap().unwrap();
        assert!(x.len() < 3 * BLOCK, "an excerpt of {} bytes", x.len());
        let part = read_table(&ctx, &x).unwrap().series;
        for ((_, a), (_, b)) in part.iter().zip(&g.series) {
            let (wa, wb) = (a.window(w.0, w.1 + 1), b.window(w.0, w.1 + 1));
            assert_eq!(wa.len(), 101);
            assert_eq!(wa.log_time, wb.log_time);
            assert_eq!(wa.value, wb.value);
            assert_eq!(wa.sequence, wb.sequence);
        }
        // A record rewritten in place: read whole again, as a whole read gives it.
        let mut bytes = full.clone();
        let at = bytes.len() - 3;
        bytes[at] ^= 0x40;
        std::fs::write(&path, &bytes).unwrap();
        std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap()
            .write_all(&tob1(30_001)[full.len()..])
            .unwrap();
        assert_eq!(g.update(&ctx).unwrap(), Update::Reread);
        let now = std::fs::read(&path).unwrap();
        same(&g.series, &read_table(&ctx, &now).unwrap().series);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
