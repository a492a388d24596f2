//! `bridgebounds init`: sniffs the raw files of a directory — format, delimiter, decimal
//! separator, comment prefix, header and units rows, columns, sample rate, span of time —
//! and writes a commented `campaign.toml` skeleton with every sensor and run it could find
//! and a `TODO` for what only the engineer knows (positions, lanes, speeds, models). Long
//! records are searched for crossings ([`super::runs::detect`]) on request; each found
//! crossing becomes a `[[run]]` cut from a `[[record]]` by its window, listed for the
//! engineer to name.
//!
//! Files are read with the ingest readers themselves, through a probe manifest that maps
//! every column as a generic channel (raw values, no calibration), so what `init` reports is
//! what `ingest` will read. Memory is bounded by a prefix, not by the file: the layout is
//! sniffed from the first [`HEAD_BYTES`] (a TOB1 header from the first [`PREFIX_BYTES`]),
//! and the whole file is then streamed from disk through the ingest reader (every row is
//! checked, as `ingest` will) into a summary per column — its first 10 001 times (the
//! rate's median), its count and its first and last time. A search for crossings
//! (`--detect`) is fed the rows as they are read: the streaming detector of
//! [`super::detect`] gives what [`super::runs::detect`] gives on the series read whole
//! (a crossing cut off by the file's end included), holding one baseline window, not the
//! file. This module knows file layouts and the manifest's text; it must not know the MCAP
//! layout or any physics.

use super::detect::StreamDetector;
use super::runs::{median_interval_ns, show_rate, DetectSpec, Detection};
use super::table::{FileContext, SampleSink};
use super::IngestError;
use crate::campaign::{time::format_ns, Manifest, RawFormat};
use std::cell::RefCell;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// Most files looked at.
pub const MAX_FILES: usize = 200;

/// Bytes of a file's start its layout is sniffed from.
pub const HEAD_BYTES: usize = 64 << 10;

/// Bytes of a file's start read to sniff it (a TOB1 header may be this long).
pub const PREFIX_BYTES: usize = 1 << 20;

/// How the columns of a text file are laid out (what the manifest must say).
#[derive(Debug, Clone, Default)]
pub struct TextLayout {
    pub delimiter: Option<char>,
    pub decimal_comma: bool,
    pub comment_prefix: Option<String>,
    pub header: bool,
    pub units_row: bool,
}

/// One sniffed raw file.
#[derive(Debug, Clone)]
pub struct Sniffed {
    /// Path relative to the directory.
    pub rel: String,
    pub format: RawFormat,
    pub layout: TextLayout,
    pub time_format: &'static str,
    /// Columns other than time (and RECORD): (name in the manifest's column map, unit if known).
    pub channels: Vec<(String, Option<String>)>,
    /// True when the channels are mapped by 1-based position.
    pub by_position: bool,
    /// 1-based time column for files mapped by position.
    pub time_position: usize,
    pub rate_hz: Option<f64>,
    pub first_ns: u64,
    pub last_ns: u64,
    pub rows: u64,
    /// True when times are relative (they count from a start the engineer gives).
    pub relative: bool,
    pub detections: Vec<Detection>,
}

/// What to detect runs on: `None` channel = the summed response.
#[derive(Debug, Clone)]
pub struct DetectRequest {
    pub channel: Option<String>,
    pub threshold: f64,
    pub pre_s: f64,
    pub post_s: f64,
}

fn is_num(c: &str, comma: bool) -> bool {
    let c = c.trim().trim_matches('"');
    let c = if comma {
        c.replace(',', ".")
    } else {
        c.to_string()
    };
    c.parse::<f64>().is_ok()
}

fn split_with(line: &str, d: char) -> Vec<String> {
    if d == ' ' {
        line.split_whitespace().map(str::to_string).collect()
    } else {
        line.split(d)
            .map(|c| c.trim().trim_matches('"').to_string())
            .collect()
    }
}

/// Detects the layout of a delimited text file from its first lines.
pub fn text_layout(head: &str) -> TextLayout {
    let lines: Vec<&str> = head
        .lines()
        .take(60)
        .map(|l| l.trim_end_matches('\r'))
        .collect();
    let comment_prefix = ["#", "%", "//"]
        .into_iter()
        .find(|p| lines.iter().any(|l| l.trim_start().starts_with(p)))
        .map(str::to_string);
    let content: Vec<&str> = lines
        .iter()
        .copied()
        .filter(|l| {
            !l.trim().is_empty()
                && !comment_prefix
                    .as_deref()
                    .is_some_and(|p| l.trim_start().starts_with(p))
        })
        .collect();
    let tail = &content[content
        .len()
        .saturating_sub(20)
        .min(content.len().saturating_sub(1))..];
    let delimiter = ['\t', ';', ',', ' '].into_iter().find(|&d| {
        let counts: Vec<usize> = tail
            .iter()
            .map(|l| split_with(l.trim_end_matches(d), d).len())
            .collect();
        counts.first().is_some_and(|&n| n >= 2) && counts.iter().all(|&n| n == counts[0])
    });
    let d = delimiter.unwrap_or(',');
    let decimal_comma = d != ',' && tail.iter().any(|l| l.contains(','));
    let row_numeric = |l: &str| {
        split_with(l.trim_end_matches(d), d)
            .iter()
            .filter(|c| !c.is_empty())
            .all(|c| is_num(c, decimal_comma))
    };
    let header = content.first().is_some_and(|l| !row_numeric(l));
    let units_row = header && content.get(1).is_some_and(|l| !row_numeric(l));
    TextLayout {
        delimiter: Some(d),
        decimal_comma,
        comment_prefix,
        header,
        units_row,
    }
}

fn first_data_cells(head: &str, l: &TextLayout) -> (Vec<String>, Option<Vec<String>>, Vec<String>) {
    let d = l.delimiter.unwrap_or(',');
    let mut content = head
        .lines()
        .map(|x| x.trim_end_matches('\r'))
        .filter(|x| {
            !x.trim().is_empty()
                && !l
                    .comment_prefix
                    .as_deref()
                    .is_some_and(|p| x.trim_start().starts_with(p))
        })
        .map(|x| {
            let mut c = split_with(x, d);
            if c.len() > 1 && c.last().is_some_and(|s| s.is_empty()) {
                c.pop();
            }
            c
        });
    let header = if l.header {
        content.next().unwrap_or_default()
    } else {
        Vec::new()
    };
    let units = if l.units_row { content.next() } else { None };
    (header, units, content.next().unwrap_or_default())
}

fn time_format_of(cell: &str, comma: bool) -> (&'static str, bool) {
    let c = cell.trim().trim_matches('"');
    if is_num(c, comma) {
        let v: f64 = c.replace(',', ".").parse().unwrap_or(0.0);
        if v > 1e17 {
            ("unix-ns", false)
        } else if v > 1e11 {
            ("unix-ms", false)
        } else if v > 9e8 {
            ("unix-s", false)
        } else {
            ("relative-s", true)
        }
    } else {
        ("datetime", false)
    }
}

/// A TOML string literal.
pub fn q(s: &str) -> String {
    let mut o = String::from("\"");
    for ch in s.chars() {
        match ch {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            '\t' => o.push_str("\\t"),
            c if c.is_control() => {
                let _ = write!(o, "\\u{:04X}", c as u32);
            }
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// A sensor id made from a column name (letters, digits, `_`, `-`, `.`).
pub fn sensor_id(name: &str, fallback: &str) -> String {
    let id: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let id = id.trim_matches('_').to_string();
    if id.is_empty() || id == "." || id == ".." {
        fallback.to_string()
    } else {
        id
    }
}

/// The `[[run.file]]` lines (path, format, layout, time) of a sniffed file.
fn file_spec(f: &Sniffed, table: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "[[{table}]]\npath = {}\nformat = \"{}\"",
        q(&f.rel),
        f.format.as_str()
    );
    if f.format == RawFormat::CsvWide {
        let l = &f.layout;
        if let Some(d) = l.delimiter.filter(|&d| d != ',') {
            let _ = writeln!(
                s,
                "delimiter = {}{}",
                q(&d.to_string()),
                if d == ' ' {
                    "   # runs of blanks count as one"
                } else {
                    ""
                }
            );
        }
        if l.decimal_comma {
            let _ = writeln!(s, "decimal = \",\"");
        }
        if let Some(p) = &l.comment_prefix {
            let _ = writeln!(s, "comment_prefix = {}", q(p));
        }
        if !l.header {
            let _ = writeln!(
                s,
                "header = false   # no header row: columns by 1-based position"
            );
        }
        if l.units_row {
            let _ = writeln!(s, "units_row = true");
        }
    }
    if f.by_position && f.format != RawFormat::Catman {
        let _ = writeln!(s, "time_column = {}", f.time_position);
    }
    if f.format == RawFormat::CsvWide {
        let _ = writeln!(
            s,
            "time_format = \"{}\"{}",
            f.time_format,
            if f.relative {
                "   # seconds after the start"
            } else {
                ""
            }
        );
    }
    s
}

/// The probe manifest: every channel of `f` a generic sensor read raw (unit m, no
/// calibration), one run, so the ingest reader reads the file as `init` describes it.
fn probe_manifest(f: &Sniffed) -> String {
    let mut m = String::from(
        "[campaign]\nname = \"probe\"\nstart = \"2000-01-01T00:00:00Z\"\n[bridge]\nname = \"b\"\nmodel = \"b.toml\"\n[vehicle]\nmodel = \"v.toml\"\n",
    );
    for k in 0..f.channels.len() {
        let _ = writeln!(m, "[[sensor]]\nid = \"c{k}\"\nkind = \"deflection\"\ngirder = 1\nspan = 1\nx = 0\ny = 0\nunit = \"m\"\nsample_rate_hz = 1");
    }
    let _ = writeln!(m, "[[run]]\nid = \"probe\"\nlane = \"0 m\"\ndirection = \"increasing-x\"\nspeed = \"1 m/s\"\nstart = \"2000-01-01T00:00:00Z\"");
    m.push_str(&file_spec(f, "run.file"));
    m.push_str("[run.file.columns]\n");
    for (k, (name, _)) in f.channels.iter().enumerate() {
        let _ = writeln!(m, "c{k} = {name}");
    }
    m
}

/// What the probe keeps of a column's times: the first [`RATE_TIMES`] (the rate's median
/// interval), the count, the first and the last.
#[derive(Debug, Default, Clone, PartialEq)]
struct TimeSummary {
    head: Vec<u64>,
    n: u64,
    last: u64,
}

/// Times the median interval is taken over (as [`median_interval_ns`]).
const RATE_TIMES: usize = 10_001;

impl SampleSink for TimeSummary {
    fn push_sample(&mut self, t: u64, _: f64, _: u8, _: u32) -> std::io::Result<()> {
        if self.head.len() < RATE_TIMES {
            self.head.push(t);
        }
        self.n += 1;
        self.last = t;
        Ok(())
    }
}

impl TimeSummary {
    /// Fills `f`'s rate and span: the mean rate over the file where it agrees with the
    /// median interval (times written with few decimals jitter by one digit), else the
    /// median's.
    fn describe(&self, f: &mut Sniffed) {
        let median = median_interval_ns(&self.head).map(|dt| 1e9 / dt);
        let first = self.head.first().copied();
        let mean = match first {
            Some(a) if self.last > a => Some((self.n - 1) as f64 * 1e9 / (self.last - a) as f64),
            _ => None,
        };
        f.rate_hz = match (median, mean) {
            (Some(md), Some(mn)) if (mn / md - 1.0).abs() < 0.01 => Some(mn),
            (md, _) => md,
        };
        f.first_ns = first.unwrap_or(0);
        f.last_ns = self.last;
    }
}

/// Reads the file at `path` (`opened`) through the probe manifest, streamed from disk;
/// fills rate, span and rows. With `spec` (a search for crossings) the rows are fed to a
/// [`StreamDetector`] as they are read and its crossings returned; either way only each
/// column's [`TimeSummary`] and the detector's window are held, not the samples.
fn probe(
    f: &mut Sniffed,
    path: &Path,
    opened: (std::fs::File, u64),
    spec: Option<DetectSpec>,
) -> Result<Vec<Detection>, IngestError> {
    let text = probe_manifest(f);
    let m = Manifest::from_toml_str(&text, &format!("{} (probe manifest of init)", f.rel))?;
    let ctx = FileContext {
        manifest: &m,
        shown: &f.rel,
        spec: &m.runs[0].files[0],
        run_start_ns: 0,
        utc_offset: crate::campaign::time::UtcOffset(0),
        part: false,
    };
    use super::read::read_streamed as read;
    let (summary, rows, found) = match spec {
        None => {
            let mut sink = |_: &super::table::Col| Ok(TimeSummary::default());
            let (w, _) = read(&ctx, path, opened, &mut sink)?;
            let first = w.series.into_iter().next().map(|(_, s)| s);
            (first, w.rows, Vec::new())
        }
        Some(spec) => {
            let feed = Rc::new(RefCell::new(RowFeed::new(spec)));
            let mut sink = |_: &super::table::Col| Ok(feed.borrow_mut().column(&feed));
            let (w, _) = read(&ctx, path, opened, &mut sink)?;
            let first = w.series.into_iter().next().map(|(_, s)| s.times);
            let found = feed
                .borrow_mut()
                .crossings()
                .map_err(|e| IngestError::Format {
                    path: f.rel.clone(),
                    line: None,
                    message: e,
                })?;
            (first, w.rows, found)
        }
    };
    if let Some(s) = summary {
        s.describe(f);
    }
    f.rows = rows;
    Ok(found)
}

/// The rows of a file, which the reader gives a column at a time, assembled and fed to a
/// detector: every column (the summed response) or the one searched (a channel). The
/// readers give each row's columns one after the other, at the row's time, which
/// increases from row to row; a row is complete when the next one starts (or the file
/// ends).
struct RowFeed {
    spec: DetectSpec,
    /// Columns the reader made sinks for (the series `detect` would be given, in order).
    columns: usize,
    detector: Option<StreamDetector>,
    /// The row being assembled: its time, the values for the detector, columns seen.
    t: Option<u64>,
    x: Vec<f64>,
    seen: usize,
    /// A row that lacked a column (the readers never give one): the error at the end.
    ragged: Option<String>,
}

impl RowFeed {
    fn new(spec: DetectSpec) -> Self {
        RowFeed {
            spec,
            columns: 0,
            detector: None,
            t: None,
            x: Vec::new(),
            seen: 0,
            ragged: None,
        }
    }

    /// The sink of the reader's next column.
    fn column(&mut self, me: &Rc<RefCell<RowFeed>>) -> ColumnFeed {
        self.columns += 1;
        ColumnFeed {
            k: self.columns - 1,
            times: TimeSummary::default(),
            feed: Rc::clone(me),
        }
    }

    /// Column `k`'s sample of the row at `t`.
    fn push(&mut self, k: usize, t: u64, v: f64) {
        if self.t != Some(t) {
            self.end_row();
            self.t = Some(t);
        }
        match self.spec.channel {
            None => {
                self.x.resize(self.columns, 0.0);
                self.x[k] = v;
            }
            Some(c) if c == k => {
                self.x.resize(1, 0.0);
                self.x[0] = v;
            }
            Some(_) => {}
        }
        self.seen += 1;
    }

    /// Feeds the assembled row to the detector (made at the first row, when the columns
    /// are known).
    fn end_row(&mut self) {
        let Some(t) = self.t.take() else {
            return;
        };
        if self.seen != self.columns || self.spec.channel.is_some_and(|c| c >= self.columns) {
            self.ragged.get_or_insert(format!(
                "init --detect: the row at {t} ns gave {} of {} columns",
                self.seen, self.columns
            ));
        }
        self.seen = 0;
        let spec = &self.spec;
        let x = &self.x;
        self.detector
            .get_or_insert_with(|| {
                let channels = if spec.channel.is_some() { 1 } else { x.len() };
                // A channel's index is into the series given; the detector is given one.
                let one = DetectSpec {
                    channel: spec.channel.map(|_| 0),
                    ..spec.clone()
                };
                StreamDetector::new(one, channels, spec.post_s)
            })
            .push(t, x);
    }

    /// The crossings of the whole file, as [`super::threshold::detect`] gives them on
    /// its series read whole.
    fn crossings(&mut self) -> Result<Vec<Detection>, String> {
        self.end_row();
        if let Some(e) = self.ragged.take() {
            return Err(e);
        }
        Ok(self
            .detector
            .as_ref()
            .map_or_else(Vec::new, StreamDetector::crossings))
    }
}

/// The reader's sink for column `k` of a file searched for crossings: the column's
/// [`TimeSummary`], its samples to the shared [`RowFeed`].
struct ColumnFeed {
    k: usize,
    times: TimeSummary,
    feed: Rc<RefCell<RowFeed>>,
}

impl SampleSink for ColumnFeed {
    fn push_sample(&mut self, t: u64, v: f64, f: u8, seq: u32) -> std::io::Result<()> {
        self.times.push_sample(t, v, f, seq)?;
        self.feed.borrow_mut().push(self.k, t, v);
        Ok(())
    }
}

/// The first `max` bytes of the file at `path` (all of a shorter one), and the file's
/// size.
fn read_prefix(path: &Path, max: usize) -> std::io::Result<(Vec<u8>, u64)> {
    use std::io::Read;
    let (file, size) = crate::input::open_regular(path, crate::input::MAX_DATA_BYTES)?;
    let mut prefix = Vec::with_capacity(max.min(size as usize));
    file.take(max as u64).read_to_end(&mut prefix)?;
    Ok((prefix, size))
}

/// Sniffs one file; `Ok(None)` for files that are not raw data (models, notes).
pub fn sniff_file(
    dir: &Path,
    path: &Path,
    req: Option<&DetectRequest>,
) -> Result<Option<Sniffed>, IngestError> {
    let rel = path
        .strip_prefix(dir)
        .unwrap_or(path)
        .to_string_lossy()
        .replace('\\', "/");
    let shown = rel.clone();
    let io = move |source| IngestError::Io {
        path: shown.clone(),
        source,
    };
    let (prefix, size) = read_prefix(path, PREFIX_BYTES).map_err(&io)?;
    let Some(mut f) = sniff_head(rel, &prefix, size)? else {
        return Ok(None);
    };
    let opened = crate::input::open_regular(path, crate::input::MAX_DATA_BYTES).map_err(io)?;
    let spec = req.and_then(|r| detect_spec(&f, r));
    f.detections = probe(&mut f, path, opened, spec)?;
    Ok(Some(f))
}

/// The format, layout and channels of file `rel` (of `size` bytes) from its first bytes
/// `bytes` (at least [`PREFIX_BYTES`] of a longer file); `Ok(None)` when it is not raw
/// data. Rate, span and rows are left for [`probe`].
fn sniff_head(rel: String, bytes: &[u8], size: u64) -> Result<Option<Sniffed>, IngestError> {
    let head_bytes = &bytes[..bytes.len().min(HEAD_BYTES)];
    let mut f = Sniffed {
        rel,
        format: RawFormat::CsvWide,
        layout: TextLayout::default(),
        time_format: "relative-s",
        channels: Vec::new(),
        by_position: false,
        time_position: 1,
        rate_hz: None,
        first_ns: 0,
        last_ns: 0,
        rows: 0,
        relative: true,
        detections: Vec::new(),
    };
    if bytes.starts_with(ERD_MAGIC) {
        // A road profile (see `road_profile_block`), not a logger's data.
        return Ok(None);
    }
    if bytes.starts_with(b"\"TOB1\"") {
        let (h, _) = super::tob1::header(&f.rel, bytes, size)?;
        f.format = RawFormat::Tob1;
        f.relative = false;
        f.channels = named(&h[1], &["SECONDS", "NANOSECONDS", "RECORD"], Some(&h[2]));
    } else if bytes.starts_with(b"\"TOA5\"") {
        sniff_toa5(&mut f, head_bytes);
    } else if bytes.starts_with(b"LabVIEW Measurement")
        || std::str::from_utf8(head_bytes).is_ok_and(|h| h.to_ascii_lowercase().contains("catman"))
    {
        sniff_lvm_or_catman(
            &mut f,
            head_bytes,
            bytes.starts_with(b"LabVIEW Measurement"),
        );
    } else if !sniff_text(&mut f, head_bytes) {
        return Ok(None);
    }
    Ok((!f.channels.is_empty()).then_some(f))
}

/// A TOA5 file: its field names (less the time and RECORD) with their units.
fn sniff_toa5(f: &mut Sniffed, head_bytes: &[u8]) {
    let head = String::from_utf8_lossy(head_bytes);
    let ls: Vec<Vec<String>> = head.lines().take(3).map(|l| split_with(l, ',')).collect();
    f.format = RawFormat::Toa5;
    f.relative = false;
    f.time_format = "datetime";
    f.channels = named(
        ls.get(1).map(Vec::as_slice).unwrap_or(&[]),
        &["TIMESTAMP", "RECORD"],
        ls.get(2).map(Vec::as_slice),
    );
}

/// An LVM or catman file: its channels by position (after the time column).
fn sniff_lvm_or_catman(f: &mut Sniffed, head_bytes: &[u8], lvm: bool) {
    f.format = if lvm {
        RawFormat::Lvm
    } else {
        RawFormat::Catman
    };
    f.by_position = true;
    let n = if lvm {
        lvm_width(head_bytes)
    } else {
        catman_width(head_bytes)
    };
    f.channels = (2..=n).map(|k| (k.to_string(), None)).collect();
}

/// Delimited text: its layout, time format and channels (by name, or by position without
/// a header of distinct names); false when the head is not text that looks like data.
fn sniff_text(f: &mut Sniffed, head_bytes: &[u8]) -> bool {
    let Ok(head) = std::str::from_utf8(&head_bytes[..head_bytes.len() - utf8_tail(head_bytes)])
    else {
        return false;
    };
    if !looks_like_data(head) {
        return false;
    }
    f.layout = text_layout(head);
    let (header, units, data) = first_data_cells(head, &f.layout);
    let (tf, rel) = time_format_of(
        data.first().map(String::as_str).unwrap_or(""),
        f.layout.decimal_comma,
    );
    f.time_format = tf;
    f.relative = rel;
    f.by_position = !f.layout.header
        || header
            .iter()
            .collect::<std::collections::BTreeSet<_>>()
            .len()
            != header.len();
    f.channels = (2..=data.len())
        .map(|k| {
            let unit = units.as_ref().and_then(|u| u.get(k - 1)).cloned();
            match header.get(k - 1) {
                Some(h) if !f.by_position => (q(h), unit),
                _ => (k.to_string(), unit),
            }
        })
        .collect();
    true
}

fn utf8_tail(b: &[u8]) -> usize {
    // Bytes of a multi-byte character cut at the end of the 64 KB head.
    (0..b.len().min(4))
        .find(|&k| std::str::from_utf8(&b[..b.len() - k]).is_ok())
        .unwrap_or(0)
}

fn looks_like_data(head: &str) -> bool {
    let digits = head.bytes().filter(u8::is_ascii_digit).count();
    digits * 3 > head.len()
        && !head.trim_start().starts_with('[')
        && !head.trim_start().starts_with('{')
}

fn named(
    names: &[String],
    skip: &[&str],
    units: Option<&[String]>,
) -> Vec<(String, Option<String>)> {
    names
        .iter()
        .enumerate()
        .filter(|(_, n)| !skip.contains(&n.as_str()))
        .map(|(j, n)| {
            (
                q(n),
                units
                    .and_then(|u| u.get(j))
                    .cloned()
                    .filter(|u| !u.is_empty()),
            )
        })
        .collect()
}

fn lvm_width(head: &[u8]) -> usize {
    let text = String::from_utf8_lossy(head);
    let mut ends = 0;
    for l in text.lines() {
        if l.trim().starts_with("***End_of_Header***") {
            ends += 1;
        } else if ends == 2 && !l.trim().is_empty() {
            let cells: Vec<&str> = l.trim_end_matches('\r').split('\t').collect();
            return cells
                .iter()
                .filter(|c| !c.trim().is_empty() && c.trim() != "Comment")
                .count();
        }
    }
    0
}

fn catman_width(head: &[u8]) -> usize {
    let text = String::from_utf8_lossy(head);
    let sep = if text.contains('\t') { '\t' } else { ';' };
    text.lines()
        .map(|l| split_with(l.trim_end_matches('\r'), sep))
        .find(|c| {
            c.len() >= 2
                && c.iter()
                    .filter(|x| !x.is_empty())
                    .all(|x| is_num(x, x.contains(',')))
        })
        .map(|c| c.iter().filter(|x| !x.is_empty()).count())
        .unwrap_or(0)
}

/// The detection spec of request `r` on file `f`: the channel as its index among the
/// file's columns; `None` when the file has no column of that name (nothing to search).
fn detect_spec(f: &Sniffed, r: &DetectRequest) -> Option<DetectSpec> {
    let channel = match &r.channel {
        None => None,
        Some(c) => Some(f.channels.iter().position(|(name, _)| {
            let bare = name.trim_matches('"');
            bare == c || sensor_id(bare, "") == *c || *name == *c
        })?),
    };
    Some(DetectSpec {
        channel,
        threshold: r.threshold,
        pre_s: r.pre_s,
        post_s: r.post_s,
        min_gap_s: 0.0,
        baseline_s: 60.0,
    })
}

/// The raw files of a directory and its subdirectories (one level), sorted.
pub fn candidate_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut dirs = vec![(dir.to_path_buf(), 0)];
    while let Some((d, depth)) = dirs.pop() {
        for e in std::fs::read_dir(&d)? {
            let e = e?;
            let p = e.path();
            let ft = e.file_type()?;
            let name = e.file_name().to_string_lossy().to_string();
            if name.starts_with('.') {
                continue;
            }
            if ft.is_dir() && depth < 2 {
                dirs.push((p, depth + 1));
            } else if ft.is_file()
                && !name.ends_with(".toml")
                && !name.ends_with(".json")
                && !name.ends_with(".mcap")
                && !name.ends_with(".md")
            {
                out.push(p);
            }
        }
    }
    out.sort();
    out.truncate(MAX_FILES);
    Ok(out)
}

/// The first bytes of an ERD road-profile file.
const ERD_MAGIC: &[u8] = b"ERDFILE";

/// The ERD road profiles among `files` ([`candidate_files`] of `dir`), as paths relative
/// to `dir`.
pub fn road_profiles(dir: &Path, files: &[PathBuf]) -> std::io::Result<Vec<String>> {
    let mut out = Vec::new();
    for p in files {
        let (head, _) = read_prefix(p, ERD_MAGIC.len())?;
        if head.starts_with(ERD_MAGIC) {
            let rel = p
                .strip_prefix(dir)
                .unwrap_or(p)
                .to_string_lossy()
                .replace('\\', "/");
            out.push(rel);
        }
    }
    Ok(out)
}

/// The manifest's `[[road_profile]]` entries for the ERD files found (commented TODOs: the
/// profile's position on the deck and its wheel-path tracks are the engineer's to say).
pub fn road_profile_block(profiles: &[String]) -> String {
    let mut s = String::new();
    for p in profiles {
        let _ = writeln!(
            s,
            "\n[[road_profile]]\npath = {}\nformat = \"erd\"\nx_start = \"TODO m\"   # deck x of the profile's first sample\nfiltered = \"none\"\n[[road_profile.track]]\nname = \"TODO-left\"\nchannel = 1\ny = \"TODO m\"   # deck y of the wheel path\n",
            q(p)
        );
    }
    s
}

/// Sniffs every raw file of `dir`.
pub fn sniff_dir(dir: &Path, req: Option<&DetectRequest>) -> Result<Vec<Sniffed>, IngestError> {
    let files = candidate_files(dir).map_err(|source| IngestError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    let mut out = Vec::new();
    for p in files {
        if let Some(s) = sniff_file(dir, &p, req)? {
            out.push(s);
        }
    }
    Ok(out)
}

fn kind_of(unit: Option<&str>) -> (&'static str, String) {
    match unit.map(|u| u.trim()) {
        Some(u) if crate::campaign::units::StrainUnit::parse(u).is_some() => ("\"strain\"", q(u)),
        Some(u) if crate::campaign::units::LengthUnit::parse(u).is_some() => {
            ("\"deflection\"", q(u))
        }
        _ => (
            "\"TODO: strain or deflection\"",
            "\"TODO: unit after calibration, e.g. µε or mm\"".into(),
        ),
    }
}

/// Seconds after `origin` for a window bound.
fn secs(ns: u64, origin: u64) -> String {
    format!("{:.3} s", (ns as f64 - origin as f64) / 1e9)
}

/// A file's name (with its extension, so `t.lvm` and `t.dat` differ) as an id.
fn stem(rel: &str) -> String {
    sensor_id(rel.rsplit('/').next().unwrap_or(rel), "file")
}

/// Sensor ids of a file's channels, in order (unique over the campaign).
fn channel_ids(f: &Sniffed) -> Vec<String> {
    f.channels
        .iter()
        .map(|(name, _)| {
            let bare = name.trim_matches('"');
            if f.by_position {
                format!("{}-c{bare}", stem(&f.rel))
            } else {
                sensor_id(bare, &format!("{}-{bare}", stem(&f.rel)))
            }
        })
        .collect()
}

fn columns_block(f: &Sniffed, table: &str) -> String {
    let mut s = format!("[{table}.columns]   # sensor id = its column in the file\n");
    for (id, (name, _)) in channel_ids(f).iter().zip(&f.channels) {
        let _ = writeln!(s, "{} = {name}", q(id));
    }
    s
}

fn describe(f: &Sniffed) -> String {
    let rate = f
        .rate_hz
        .map(|r| format!("{} Hz", show_rate(r)))
        .unwrap_or_else(|| "rate unknown".into());
    let span = (f.last_ns.saturating_sub(f.first_ns)) as f64 / 1e9;
    let when = if f.relative {
        format!(
            "{:.3}–{:.3} s",
            f.first_ns as f64 / 1e9,
            f.last_ns as f64 / 1e9
        )
    } else {
        format!(
            "{} to {}",
            format_ns(f.first_ns, crate::campaign::time::UtcOffset(0)),
            format_ns(f.last_ns, crate::campaign::time::UtcOffset(0))
        )
    };
    format!(
        "{}: {}, {} channels, {} rows at {rate}, {when} ({span:.1} s)",
        f.rel,
        f.format.as_str(),
        f.channels.len(),
        f.rows
    )
}

fn sensors_block(files: &[Sniffed]) -> String {
    let mut s = String::new();
    let mut seen = std::collections::BTreeSet::new();
    for f in files {
        for (id, (name, unit)) in channel_ids(f).iter().zip(&f.channels) {
            if !seen.insert(id.clone()) {
                continue;
            }
            let (kind, unit) = kind_of(unit.as_deref());
            let rate = f
                .rate_hz
                .map(|r| show_rate(r))
                .unwrap_or_else(|| "\"TODO: Hz\"".into());
            let _ = writeln!(
                s,
                "[[sensor]]   # {} column {name}\nid = {}\nkind = {kind}\ngirder = \"TODO: girder number (1 = first from the deck's y = 0 edge)\"\nspan = \"TODO: span number (1 = first from x = 0)\"\nx = \"TODO: position along the span from its entry support, e.g. 8.38 m\"\ny = \"TODO: position across the deck, e.g. 2.13 m\"\nunit = {unit}\n# scale = 1.0     # TODO: calibration, value = scale · raw + offset\nsample_rate_hz = {rate}   # measured from the time column\n",
                f.rel,
                q(id)
            );
        }
    }
    s
}

const RUN_TODO: &str = "lane = \"TODO: a [[lane]] name or the lane centre's y, e.g. 1.83 m\"\ndirection = \"TODO: increasing-x or decreasing-x\"\nspeed = \"TODO: e.g. 40 km/h\"\n";

/// `missing_sensors = [...]` for a run of `f`: the sensors found only in other files.
fn missing_line(f: &Sniffed, all: &[String]) -> String {
    let own = channel_ids(f);
    let other: Vec<String> = all
        .iter()
        .filter(|id| !own.contains(id))
        .map(|id| q(id))
        .collect();
    if other.is_empty() {
        String::new()
    } else {
        format!(
            "missing_sensors = [{}]   # sensors of the other files\n",
            other.join(", ")
        )
    }
}

fn runs_block(files: &[Sniffed]) -> String {
    let mut all: Vec<String> = Vec::new();
    for f in files {
        for id in channel_ids(f) {
            if !all.contains(&id) {
                all.push(id);
            }
        }
    }
    let mut s = String::new();
    for f in files {
        let st = stem(&f.rel);
        let missing = missing_line(f, &all);
        let start = if f.relative {
            "\"TODO: the instant the file's time 0 is, e.g. 2026-05-03T10:15:00+02:00\"".to_string()
        } else {
            q(&format_ns(f.first_ns, crate::campaign::time::UtcOffset(0)))
        };
        if f.detections.is_empty() {
            let _ = writeln!(
                s,
                "[[run]]   # {}\nid = {}\n{RUN_TODO}start = {start}\n{missing}",
                describe(f),
                q(&st)
            );
            s.push_str(&file_spec(f, "run.file"));
            s.push_str(&columns_block(f, "run.file"));
            s.push('\n');
            continue;
        }
        let origin = if f.relative { 0 } else { f.first_ns };
        let _ = writeln!(
            s,
            "[[record]]   # {}\nid = {}\nstart = {start}",
            describe(f),
            q(&st)
        );
        s.push_str(&file_spec(f, "record.file"));
        s.push_str(&columns_block(f, "record.file"));
        s.push('\n');
        for (k, d) in f.detections.iter().enumerate() {
            let _ = writeln!(
                s,
                "[[run]]   # crossing {} of {}: above the threshold {}–{} (peak {:.4}); TODO: name it\nid = {}\nrecord = {}\nwindow = [{}, {}]\n{RUN_TODO}{missing}",
                k + 1,
                f.detections.len(),
                secs(d.first_above_ns, origin),
                secs(d.last_above_ns, origin),
                d.peak,
                q(&format!("{st}-run{}", k + 1)),
                q(&st),
                q(&secs(d.from_ns, origin)),
                q(&secs(d.to_ns, origin)),
            );
        }
    }
    s
}

/// The commented `campaign.toml` skeleton for the sniffed files of directory `name`.
pub fn skeleton(name: &str, files: &[Sniffed], req: Option<&DetectRequest>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# campaign.toml written by `bridgebounds init` from {} raw file(s):",
        files.len()
    );
    for f in files {
        let _ = writeln!(s, "#   {}", describe(f));
    }
    if let Some(r) = req {
        let n: usize = files.iter().map(|f| f.detections.len()).sum();
        let _ = writeln!(
            s,
            "# Runs detected: {n}, by a threshold of {} on {} ({} s before, {} s after).",
            r.threshold,
            r.channel
                .as_deref()
                .map(|c| format!("channel {c}'s departure from its 60 s moving mean"))
                .unwrap_or_else(
                    || "the summed response (each channel in units of its noise)".into()
                ),
            r.pre_s,
            r.post_s
        );
    }
    s.push_str("# Every TODO is something only the engineer knows; ingest refuses the file until each is\n# replaced (the error names its line). Layout, columns and rates were read from the files.\n\n");
    let start = files
        .iter()
        .filter(|f| !f.relative)
        .map(|f| f.first_ns)
        .min();
    let _ = writeln!(
        s,
        "[campaign]\nname = {}\nstart = {}\n# utc_offset = \"+01:00\"   # TODO if the loggers write local time without a zone\ndescription = \"TODO: what was tested, by whom\"\n",
        q(name),
        start.map(|t| q(&format_ns(t, crate::campaign::time::UtcOffset(0)))).unwrap_or_else(|| "\"TODO: test date and time with offset, e.g. 2026-05-03T10:00:00+02:00\"".into())
    );
    s.push_str("[bridge]\nname = \"TODO: bridge name\"\nmodel = \"TODO-bridge.toml\"   # TODO: the bridge model (see examples/paper/bridge.toml)\n\n");
    s.push_str("[vehicle]\nmodel = \"TODO-truck.toml\"   # TODO: the vehicle model, or a preset file from examples/vehicles/\n# axle_weights = [\"TODO kN\"]   # measured, front to rear\n\n");
    s.push_str(
        "# [[lane]]\n# name = \"lane1\"\n# y = \"TODO m\"   # deck y of the lane centre line\n\n",
    );
    s.push_str(&sensors_block(files));
    s.push_str(&runs_block(files));
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::SensorSeries;

    /// The crossings in a file's series read whole, as `init --detect` searched them
    /// before it streamed: the whole-series rule.
    fn detect_in(
        f: &Sniffed,
        series: &[SensorSeries],
        r: &DetectRequest,
    ) -> Result<Vec<Detection>, IngestError> {
        let Some(spec) = detect_spec(f, r) else {
            return Ok(Vec::new());
        };
        let refs: Vec<&SensorSeries> = series.iter().collect();
        Ok(super::super::runs::detect(&refs, &spec))
    }

    /// The sniff of a file read whole, as `init` did before it read a prefix and streamed
    /// the rest: the head sniffed from all of `bytes`, the rate, span and rows from the
    /// series read whole (the former `probe`), the crossings searched in those series.
    fn sniff_whole(
        rel: &str,
        bytes: &[u8],
        req: Option<&DetectRequest>,
    ) -> Result<Option<Sniffed>, IngestError> {
        let Some(mut f) = sniff_head(rel.to_string(), bytes, bytes.len() as u64)? else {
            return Ok(None);
        };
        let m = Manifest::from_toml_str(&probe_manifest(&f), "probe")?;
        let ctx = FileContext {
            manifest: &m,
            shown: &f.rel,
            spec: &m.runs[0].files[0],
            run_start_ns: 0,
            utc_offset: crate::campaign::time::UtcOffset(0),
            part: false,
        };
        let data = super::super::read::read_table(&ctx, bytes)?;
        let series: Vec<SensorSeries> = data.series.into_iter().map(|(_, s)| s).collect();
        if let Some(s) = series.first() {
            let median = median_interval_ns(&s.log_time).map(|dt| 1e9 / dt);
            let mean = match (s.log_time.first(), s.log_time.last()) {
                (Some(&a), Some(&b)) if b > a => Some((s.len() - 1) as f64 * 1e9 / (b - a) as f64),
                _ => None,
            };
            f.rate_hz = match (median, mean) {
                (Some(md), Some(mn)) if (mn / md - 1.0).abs() < 0.01 => Some(mn),
                (md, _) => md,
            };
            f.first_ns = s.log_time.first().copied().unwrap_or(0);
            f.last_ns = s.log_time.last().copied().unwrap_or(0);
        }
        f.rows = data.rows;
        if let Some(r) = req {
            f.detections = detect_in(&f, &series, r)?;
        }
        Ok(Some(f))
    }

    struct Lcg(u64);
    impl Lcg {
        fn noise(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        }
    }

    /// Readings of row `i` at 100 Hz, a row skipped after every 1000 (the mean rate, 99.9
    /// Hz, is the one reported, so the count of rows matters): noise, and a crossing every
    /// 200 s.
    fn reading(i: usize, r: &mut Lcg) -> (f64, [f64; 2]) {
        let t = (i + i / 1000) as f64 / 100.0;
        let c = (t / 200.0).round() * 200.0 + 60.0;
        let bump = (1.0 - ((t - c) / 3.0).powi(2)).max(0.0);
        (t, [80.0 * bump + r.noise(), -0.9 * bump + 0.01 * r.noise()])
    }

    /// Rows after `head`, written by `row` until the file passes `bytes`.
    fn rows(head: &str, bytes: usize, row: &dyn Fn(usize, f64, [f64; 2]) -> String) -> Vec<u8> {
        let mut s = head.to_string();
        let mut r = Lcg(11);
        let mut i = 0;
        while s.len() < bytes {
            let (t, x) = reading(i, &mut r);
            s.push_str(&row(i, t, x));
            i += 1;
        }
        s.into_bytes()
    }

    /// A TOB1 file of `n` records (SECONDS, NANOSECONDS, RECORD, two IEEE4 values).
    fn tob1(n: usize) -> Vec<u8> {
        let mut b = b"\"TOB1\",\"B\",\"CR1000X\",\"1\",\"os\",\"prog\",\"1\",\"Fast\"\r\n\"SECONDS\",\"NANOSECONDS\",\"RECORD\",\"S1\",\"D1\"\r\n\"SECONDS\",\"NANOSECONDS\",\"RN\",\"ue\",\"mm\"\r\n\"\",\"\",\"\",\"Smp\",\"Smp\"\r\n\"ULONG\",\"ULONG\",\"ULONG\",\"IEEE4\",\"IEEE4\"\r\n".to_vec();
        let mut r = Lcg(13);
        for i in 0..n {
            let (t, x) = reading(i, &mut r);
            let cs = (t * 100.0).round() as u32;
            b.extend((1_146_000_000 + cs / 100).to_le_bytes());
            b.extend(((cs % 100) * 10_000_000).to_le_bytes());
            b.extend((i as u32).to_le_bytes());
            for v in x {
                b.extend((v as f32).to_le_bytes());
            }
        }
        b
    }

    /// Generated files of every format init sniffs, each larger than the prefix it reads.
    fn large_files() -> Vec<(&'static str, Vec<u8>)> {
        let big = PREFIX_BYTES + PREFIX_BYTES / 2;
        let lvm = "LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\nDecimal_Separator\t.\nMulti_Headings\tNo\nX_Columns\tOne\nTime_Pref\tRelative\nOperator\tt\nDate\t2026/05/03\nTime\t10:00:00.000000\n***End_of_Header***\t\n\t\nChannels\t2\t\nDelta_X\t0.010000\t0.010000\t\n***End_of_Header***\t\t\t\nX_Value\tS1\tD1\tComment\n";
        let catman = "catman Easy/AP export\nFile\tC:\\data\\b.bin\n\nTime  1 - default sample rate\tSG_1\tLVDT_1\ns\tµm/m\tmm\n";
        let toa5 = "\"TOA5\",\"B\",\"CR1000X\",\"1\",\"os\",\"prog\",\"1\",\"Fast\"\n\"TIMESTAMP\",\"RECORD\",\"S1\",\"D1\"\n\"TS\",\"RN\",\"ue\",\"mm\"\n\"\",\"\",\"Smp\",\"Smp\"\n";
        let stamp = |t: f64| {
            let cs = (t * 100.0).round() as u64;
            let (m, s, c) = (cs / 6000, cs / 100 % 60, cs % 100);
            format!(
                "\"2026-05-03 {:02}:{:02}:{s:02}.{c:02}\"",
                10 + m / 60,
                m % 60
            )
        };
        vec![
            (
                "spaces.txt",
                rows("time S1 D1\n", big, &|_, t, x| {
                    format!("{t:.2} {:.3} {:.4}\n", x[0], x[1])
                }),
            ),
            (
                "semicolon.csv",
                rows("# export\ntime;S1;D1\ns;ue;mm\n", big, &|i, t, x| {
                    let note = if i % 7001 == 5 { "# marker\n" } else { "" };
                    format!("{note}{t:.2};{:.3};{:.4}\n", x[0], x[1]).replace('.', ",")
                }),
            ),
            (
                "log.dat",
                rows(toa5, big, &|i, t, x| {
                    format!("{},{i},{:.3},{:.4}\n", stamp(t), x[0], x[1])
                }),
            ),
            (
                "rec.lvm",
                rows(lvm, big, &|_, t, x| {
                    format!("{t:.6}\t{:.3}\t{:.4}\n", x[0], x[1])
                }),
            ),
            (
                "cat.txt",
                rows(catman, big, &|_, t, x| {
                    format!("{t:.6}\t{:.3}\t{:.4}\n", x[0], x[1]).replace('.', ",")
                }),
            ),
            ("fast.dat", tob1(big / 20)),
        ]
    }

    /// Sniffs `path` both ways (with and without a search for crossings) and compares.
    fn same_both_ways(dir: &Path, path: &Path) -> usize {
        let bytes = std::fs::read(path).unwrap();
        let rel = path
            .strip_prefix(dir)
            .unwrap()
            .to_string_lossy()
            .to_string();
        let req = DetectRequest {
            channel: None,
            threshold: 10.0,
            pre_s: 5.0,
            post_s: 5.0,
        };
        let mut found = 0;
        for req in [None, Some(&req)] {
            let streamed = sniff_file(dir, path, req).map_err(|e| e.to_string());
            let whole = sniff_whole(&rel, &bytes, req).map_err(|e| e.to_string());
            assert_eq!(format!("{streamed:?}"), format!("{whole:?}"), "{rel}");
            found += streamed.map_or(0, |f| f.map_or(0, |f| f.detections.len()));
        }
        found
    }

    #[test]
    fn a_file_larger_than_the_prefix_sniffs_as_when_read_whole() {
        let dir = std::env::temp_dir().join(format!("bridgebounds-sniff-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let files = large_files();
        for (name, bytes) in &files {
            assert!(bytes.len() > PREFIX_BYTES, "{name}: larger than the prefix");
            std::fs::write(dir.join(name), bytes).unwrap();
            let f = sniff_file(&dir, &dir.join(name), None)
                .unwrap()
                .expect(name);
            assert!(f.rows > 10_001, "{name}: more rows than the rate's head");
            let rate = f.rate_hz.unwrap();
            assert!(
                (rate - 99.9).abs() < 0.01,
                "{name}: the mean rate, {rate} Hz"
            );
            assert!(
                same_both_ways(&dir, &dir.join(name)) > 0,
                "{name}: crossings found"
            );
        }
        // A fault after the prefix is still found, with the same message.
        let (name, bytes) = &files[0];
        let mut bad = bytes.clone();
        bad.extend_from_slice(b"99999.00 1.0 x\n");
        std::fs::write(dir.join(name), &bad).unwrap();
        let e = sniff_file(&dir, &dir.join(name), None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected a number"), "{e}");
        same_both_ways(&dir, &dir.join(name));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A space-separated record of rows `from..to` at 100 Hz (row i at i/100 s): seeded
    /// noise, and crossings centred at `centres` (s), each above a threshold of 20 on S1
    /// for about 4 s.
    fn record(from: usize, to: usize, centres: &[f64]) -> Vec<u8> {
        let mut s = String::from("time S1 D1\n");
        let mut r = Lcg(17);
        for i in from..to {
            let t = i as f64 / 100.0;
            let bump: f64 = centres
                .iter()
                .map(|c| (1.0 - ((t - c) / 3.0).powi(2)).max(0.0))
                .sum();
            let (a, b) = (80.0 * bump + r.noise(), -0.9 * bump + 0.01 * r.noise());
            let _ = writeln!(s, "{t:.2} {a:.3} {b:.4}");
        }
        s.into_bytes()
    }

    /// The manifest `init` writes for the files of `dir`, streamed (as the binary does) and
    /// from the series read whole (the whole-series rule, as before it streamed).
    fn skeletons(dir: &Path, req: &DetectRequest) -> (String, String, Vec<Sniffed>) {
        let streamed = sniff_dir(dir, Some(req)).unwrap();
        let whole: Vec<Sniffed> = candidate_files(dir)
            .unwrap()
            .iter()
            .map(|p| {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().to_string();
                sniff_whole(&rel, &std::fs::read(p).unwrap(), Some(req))
                    .unwrap()
                    .unwrap()
            })
            .collect();
        (
            skeleton("c", &streamed, Some(req)),
            skeleton("c", &whole, Some(req)),
            streamed,
        )
    }

    /// `init --detect` streamed writes the manifest of the whole-series rule byte for byte:
    /// crossings in the middle of a record, one the record begins inside, noise alone, and
    /// a record ending inside a crossing and at one sample before, at and after the end of
    /// its post-trigger time (an off-by-one in the rows fed, the first or the last, moves a
    /// window by 10 ms: a different manifest); for the summed response and a channel.
    #[test]
    fn init_detect_streamed_writes_the_whole_series_manifest() {
        let root =
            std::env::temp_dir().join(format!("bridgebounds-init-detect-{}", std::process::id()));
        let centres = [100.0, 250.0, 400.0];
        // Thresholds above the moving mean's rise near a crossing (its 60 s window holds
        // the bump): only the bump's own samples are above them, wherever the record ends.
        let sum = DetectRequest {
            channel: None,
            threshold: 100.0,
            pre_s: 5.0,
            post_s: 5.0,
        };
        let s1 = DetectRequest {
            channel: Some("S1".into()),
            threshold: 20.0,
            ..sum.clone()
        };
        // The summed response weighs channels by their noise over the first 60 s: a record
        // that begins inside a crossing is searched at a lower threshold.
        let low = DetectRequest {
            threshold: 10.0,
            ..sum.clone()
        };
        let post_ns = 5_000_000_000;
        let cases = [
            (&sum, vec![3, 3, 3, 3, 3, 0, 0]),
            (&s1, vec![3, 3, 3, 3, 3, 2, 0]),
            (&low, vec![2, 0]),
        ];
        for (k, (req, runs)) in cases.into_iter().enumerate() {
            let dir = root.join(k.to_string());
            std::fs::create_dir_all(&dir).unwrap();
            let write = |name: &str, from, to, centres: &[f64]| {
                std::fs::write(dir.join(name), record(from, to, centres)).unwrap()
            };
            let ends = runs.len() > 2;
            if ends {
                write("a-middle.txt", 0, 50_000, &centres);
                write("b-inside.txt", 0, 40_050, &centres);
                // The record that ends exactly at its last crossing's post-trigger time (its
                // last sample above the threshold moves as the end moves the baseline:
                // searched), and one sample shorter and longer.
                let at_post = (40_500..41_000)
                    .find(|&to| {
                        let f = sniff_whole("t.txt", &record(0, to, &centres), Some(req));
                        let f = f.unwrap().unwrap();
                        f.detections.len() == 3
                            && f.detections[2].last_above_ns + post_ns == f.last_ns
                    })
                    .expect("a record ending at its post-trigger time");
                write("c-post-less-one.txt", 0, at_post - 1, &centres);
                write("d-post.txt", 0, at_post, &centres);
                write("e-post-and-one.txt", 0, at_post + 1, &centres);
            }
            // Begins 1 s before the peak of the crossing at 100 s, above the threshold.
            write("f-start.txt", 9_900, 35_000, &centres);
            write("g-noise.txt", 0, 30_000, &[]);
            let (a, b, files) = skeletons(&dir, req);
            assert_eq!(a, b, "{req:?}");
            let found: Vec<usize> = files.iter().map(|f| f.detections.len()).collect();
            assert_eq!(found, runs, "{req:?}");
            if ends {
                // The cut windows end at the file's last sample.
                let x = files[1].detections[2];
                assert!(x.to_ns == files[1].last_ns && x.last_above_ns + post_ns > x.to_ns);
                let x = files[3].detections[2];
                assert!(x.to_ns == files[3].last_ns && x.last_above_ns + post_ns == x.to_ns);
            }
            // The one begun inside a crossing, at its first sample.
            let start = &files[files.len() - 2];
            if let Some(x) = start.detections.first() {
                assert!(x.from_ns == start.first_ns && x.first_above_ns == start.first_ns);
            }
        }
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn the_bundled_and_fixture_files_sniff_as_when_read_whole() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        for d in ["recordings/cypress-bayou", "tests/fixtures/campaign"] {
            let dir = root.join(d);
            for p in candidate_files(&dir).unwrap() {
                same_both_ways(&dir, &p);
            }
        }
    }
}
