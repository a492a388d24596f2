//! Tabular raw data: generic CSV (wide and long) and Campbell Scientific TOA5.
//!
//! Each reader turns one file into per-sensor columns of (time, SI value, flags, sequence),
//! checking the header against the manifest (missing and extra columns are errors), and
//! time for strict monotonicity (an error naming the file and line). Missing, NaN and INF
//! values and values outside `valid_range` are kept and flagged. Parsing uses one reused
//! record (no allocation per sample), over the file's bytes or over the file itself through a
//! bounded buffer (`read_wide_streamed`, `read_long_streamed`; `read` chooses the reader of a
//! format, the other formats' readers live in their modules): the samples
//! go to a [`SampleSink`] per column (a series in memory, a spill file), and the line of a
//! message is found by reading the file again up to the record. Both give the same samples
//! and the same messages. This module must not know the MCAP layout.

use super::hints::show;
use super::IngestError;
use crate::campaign::time::{parse_datetime_fast, parse_decimal_time, UtcOffset};
use crate::campaign::{flags, Manifest, RawFile, RawFormat, SensorSeries, TimeFormat};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// What the reader needs to know about the run a file belongs to.
pub struct FileContext<'a> {
    pub manifest: &'a Manifest,
    /// The file's name in messages (its manifest path).
    pub shown: &'a str,
    pub spec: &'a RawFile,
    pub run_start_ns: u64,
    /// Offset for date-times without a zone.
    pub utc_offset: UtcOffset,
    /// Lines read as a part of the file (what a look at a growing file adds): a sensor of a
    /// long-format file without lines in them is not an error.
    pub part: bool,
}

/// One file's samples, per sensor.
pub struct FileData {
    /// `(index of the sensor in the manifest, its samples)`; gaps are not flagged yet.
    pub series: Vec<(usize, SensorSeries)>,
    /// Data rows read.
    pub rows: u64,
    /// Facts about the file for the metadata (TOA5 header, columns…).
    pub facts: BTreeMap<String, String>,
}

pub(crate) struct Col {
    pub(crate) field: usize,
    pub(crate) slot: usize,
    pub(crate) scale: f64,
    pub(crate) offset: f64,
    pub(crate) to_si: f64,
    pub(crate) range: Option<(f64, f64)>,
}

#[inline]
pub(crate) fn parse_value(cell: &[u8]) -> Result<(f64, u8), ()> {
    let t = crate::campaign::time::trim_ascii(cell);
    if t.is_empty() {
        return Ok((f64::NAN, flags::NAN));
    }
    let s = std::str::from_utf8(t).map_err(|_| ())?;
    match s.parse::<f64>() {
        Ok(v) if v.is_nan() => Ok((f64::NAN, flags::NAN)),
        Ok(v) if v.is_infinite() => Ok((f64::NAN, flags::INF)),
        Ok(v) => Ok((v, 0)),
        Err(_) => Err(()),
    }
}

/// One empty series per sensor column, with room for `rows` samples (an estimate).
pub(crate) fn empty_series(m: &Manifest, cols: &[Col], rows: usize) -> Vec<SensorSeries> {
    cols.iter()
        .map(|c| {
            let s = &m.sensors[c.slot];
            let mut ss = SensorSeries::new(&s.id, s.kind.quantity(), s.kind.si_unit());
            ss.log_time.reserve(rows);
            ss.value.reserve(rows);
            ss.flags.reserve(rows);
            ss.sequence.reserve(rows);
            ss
        })
        .collect()
}

impl Col {
    /// The converter of sensor `slot` of the manifest for field `field`.
    pub(crate) fn for_sensor(m: &Manifest, slot: usize, field: usize) -> Col {
        let s = &m.sensors[slot];
        Col {
            field,
            slot,
            scale: s.scale,
            offset: s.offset,
            to_si: s.data_unit().to_si(),
            range: s.valid_range.map(|[a, b]| (a, b)),
        }
    }

    #[inline]
    fn convert(&self, cell: &[u8]) -> Result<(f64, u8), ()> {
        let (raw, f) = parse_value(cell)?;
        Ok(self.calibrate(raw, f))
    }

    /// Calibrates a raw reading (`f`: its NAN/INF flag) into SI, flagging out-of-range.
    #[inline]
    pub(crate) fn calibrate(&self, raw: f64, mut f: u8) -> (f64, u8) {
        if f != 0 || !raw.is_finite() {
            let f = if f != 0 {
                f
            } else if raw.is_nan() {
                flags::NAN
            } else {
                flags::INF
            };
            return (f64::NAN, f);
        }
        let cal = self.scale * raw + self.offset;
        if let Some((lo, hi)) = self.range {
            if !(lo..=hi).contains(&cal) {
                f |= flags::OUT_OF_RANGE;
            }
        }
        (cal * self.to_si, f)
    }
}

pub(crate) struct TimeParser {
    pub(crate) format: TimeFormat,
    pub(crate) run_start_ns: i128,
    pub(crate) offset: UtcOffset,
}

impl TimeParser {
    #[inline]
    pub(crate) fn parse(&self, cell: &[u8]) -> Option<i128> {
        let v = match self.format {
            TimeFormat::RelativeS => self.run_start_ns + parse_decimal_time(cell, 0)? as i128,
            TimeFormat::RelativeMs => self.run_start_ns + parse_decimal_time(cell, 3)? as i128,
            TimeFormat::UnixS => parse_decimal_time(cell, 0)? as i128,
            TimeFormat::UnixMs => parse_decimal_time(cell, 3)? as i128,
            TimeFormat::UnixNs => parse_decimal_time(cell, 9)? as i128,
            TimeFormat::Datetime => parse_datetime_fast(cell)?.to_unix_ns(self.offset) as i128,
        };
        Some(v)
    }

    pub(crate) fn expected(&self) -> &'static str {
        match self.format {
            TimeFormat::RelativeS => "seconds after the run start (time_format = \"relative-s\")",
            TimeFormat::RelativeMs => {
                "milliseconds after the run start (time_format = \"relative-ms\")"
            }
            TimeFormat::UnixS => "seconds since the Unix epoch (time_format = \"unix-s\")",
            TimeFormat::UnixMs => "milliseconds since the Unix epoch (time_format = \"unix-ms\")",
            TimeFormat::UnixNs => "nanoseconds since the Unix epoch (time_format = \"unix-ns\")",
            TimeFormat::Datetime => {
                "a date-time like 2026-05-03 10:15:00.005 (time_format = \"datetime\")"
            }
        }
    }
}

/// Byte offset just after the first `n` lines.
fn skip_lines(bytes: &[u8], n: usize) -> usize {
    let mut pos = 0;
    for _ in 0..n {
        match bytes[pos..].iter().position(|&b| b == b'\n') {
            Some(i) => pos += i + 1,
            None => return bytes.len(),
        }
    }
    pos
}

fn delimiter(ctx: &FileContext<'_>) -> Result<u8, IngestError> {
    let d = ctx.spec.delimiter.unwrap_or(',');
    if !d.is_ascii() {
        return Err(IngestError::format(
            ctx.shown,
            None,
            format!("the delimiter must be an ASCII character; found '{d}'"),
        ));
    }
    Ok(d as u8)
}

/// A TOA5 file has four header lines: file type, field names, units, processing. A file with
/// fewer would have its first data rows taken for units and processing, silently; so the
/// units and processing lines must have one cell per field name and must not hold a
/// timestamp in the time column (TOA5 writes `TS` and an empty cell there).
fn check_toa5_header(
    shown: &str,
    header: &[String],
    time_field: usize,
    units: &[String],
    processing: &[String],
) -> Result<(), IngestError> {
    for (line, what, cells) in [(3, "units", units), (4, "processing", processing)] {
        let looks_like_data = cells.get(time_field).is_some_and(|c| {
            c.trim()
                .trim_matches('"')
                .starts_with(|ch: char| ch.is_ascii_digit())
        });
        if cells.len() != header.len() || looks_like_data {
            return Err(IngestError::format(
                shown,
                Some(line),
                format!(
                    "expected the TOA5 {what} line (a TOA5 header has 4 lines: file type, field names, units, processing) with {} cells; found {} cells{}",
                    header.len(),
                    cells.len(),
                    if looks_like_data { ", starting with a timestamp (is the header shorter than 4 lines?)" } else { "" }
                ),
            ));
        }
    }
    Ok(())
}

/// 1-based line of a byte offset into `data`, plus `line_offset` skipped lines. Computed
/// from the bytes because the csv crate's own line count is off by one after CRLF line
/// ends (TOA5 files use CRLF); the offset it reports then points at the previous `\n`.
fn line_at(data: &[u8], byte: u64, line_offset: u64) -> u64 {
    let mut b = (byte as usize).min(data.len());
    while b < data.len() && (data[b] == b'\n' || data[b] == b'\r') {
        b += 1;
    }
    data[..b].iter().filter(|&&c| c == b'\n').count() as u64 + 1 + line_offset
}

#[inline]
fn record_byte(rec: &csv::ByteRecord) -> u64 {
    rec.position().map(|p| p.byte()).unwrap_or(0)
}

/// Maps names in the file to sensor indices for this file.
fn name_map<'a>(ctx: &'a FileContext<'_>) -> HashMap<&'a str, usize> {
    let m = ctx.manifest;
    let mut map = HashMap::new();
    if ctx.spec.columns.is_empty() {
        for (i, s) in m.sensors.iter().enumerate() {
            map.insert(s.id.as_str(), i);
        }
    } else {
        for (sid, name) in &ctx.spec.columns {
            if let (Some(i), Some(name)) =
                (m.sensors.iter().position(|s| &s.id == sid), name.as_name())
            {
                map.insert(name, i);
            }
        }
    }
    map
}

/// Where a record of the CSV data is, for messages: its line and its raw text. Computed only
/// when a message needs them (a streamed file is then read again up to that point).
pub(crate) trait Locate {
    /// 1-based line of the record at `byte` of the CSV data (lines skipped before it
    /// counted). The csv crate's own line count is off by one after CRLF line ends (TOA5
    /// files use CRLF); the offset it reports then points at the previous `\n`, so line ends
    /// at `byte` are skipped first.
    fn line_at(&self, byte: u64) -> u64;
    /// The raw text of the line starting at `byte` (without its `\n`).
    fn raw_line(&self, byte: u64) -> Vec<u8>;
}

/// The CSV data in memory.
struct BytesLocator<'a> {
    data: &'a [u8],
    line_offset: u64,
}

impl Locate for BytesLocator<'_> {
    fn line_at(&self, byte: u64) -> u64 {
        line_at(self.data, byte, self.line_offset)
    }
    fn raw_line(&self, byte: u64) -> Vec<u8> {
        let at = &self.data[(byte as usize).min(self.data.len())..];
        at[..at.iter().position(|&b| b == b'\n').unwrap_or(at.len())].to_vec()
    }
}

/// The CSV data in a file from `data_start` on, read again for a message.
struct FileLocator<'a> {
    path: &'a Path,
    data_start: u64,
    line_offset: u64,
}

impl FileLocator<'_> {
    fn open_at(&self, byte: u64) -> std::io::Result<std::io::BufReader<std::fs::File>> {
        use std::io::{Seek, SeekFrom};
        let mut f = std::fs::File::open(self.path)?;
        f.seek(SeekFrom::Start(self.data_start + byte))?;
        Ok(std::io::BufReader::with_capacity(1 << 16, f))
    }

    fn count_lines(&self, byte: u64) -> std::io::Result<u64> {
        use std::io::BufRead;
        let mut r = self.open_at(0)?;
        let (mut pos, mut newlines) = (0u64, 0u64);
        loop {
            let buf = r.fill_buf()?;
            if buf.is_empty() {
                return Ok(newlines);
            }
            let mut used = 0;
            for &c in buf {
                if pos >= byte && c != b'\n' && c != b'\r' {
                    return Ok(newlines);
                }
                newlines += (c == b'\n') as u64;
                pos += 1;
                used += 1;
            }
            r.consume(used);
        }
    }
}

impl Locate for FileLocator<'_> {
    fn line_at(&self, byte: u64) -> u64 {
        self.count_lines(byte).unwrap_or(0) + 1 + self.line_offset
    }
    fn raw_line(&self, byte: u64) -> Vec<u8> {
        use std::io::{BufRead, Read};
        let mut out = Vec::new();
        if let Ok(r) = self.open_at(byte) {
            // A message quotes at most 400 characters; hints look at the line's separators.
            let _ = r
                .take(crate::input::MAX_TEXT_BYTES)
                .read_until(b'\n', &mut out);
        }
        if out.last() == Some(&b'\n') {
            out.pop();
        }
        out
    }
}

/// Where the samples of one column go: memory, or a spill file.
pub(crate) trait SampleSink {
    fn push_sample(&mut self, t: u64, v: f64, f: u8, seq: u32) -> std::io::Result<()>;
}

impl SampleSink for SensorSeries {
    #[inline]
    fn push_sample(&mut self, t: u64, v: f64, f: u8, seq: u32) -> std::io::Result<()> {
        self.push(t, v, f, seq);
        Ok(())
    }
}

impl SampleSink for crate::store::spill::SpillWriter {
    #[inline]
    fn push_sample(&mut self, t: u64, v: f64, flags: u8, seq: u32) -> std::io::Result<()> {
        self.push(crate::store::spill::Sample { t, v, flags, seq })
    }
}

/// The windows a parse keeps (`[from, to]` in ns, inclusive, sorted and disjoint), or
/// `None`: every sample.
pub(crate) type Windows = Option<std::sync::Arc<[(u64, u64)]>>;

/// A sink that keeps only the samples inside its windows (`[from, to]` in ns, inclusive,
/// sorted and disjoint): a record that runs are cut from by windows is still read whole,
/// so a fault anywhere in it is reported, but only the windows' samples are held. A
/// column's times increase (the readers refuse a file where they do not before its sample
/// reaches the sink), so one cursor over the windows suffices.
pub(crate) struct Windowed<S> {
    pub(crate) inner: S,
    windows: std::sync::Arc<[(u64, u64)]>,
    next: usize,
}

impl<S> Windowed<S> {
    /// `inner` fed the samples inside `windows` (every sample for `None`).
    pub(crate) fn new(inner: S, windows: Windows) -> Self {
        Windowed {
            inner,
            windows: windows.unwrap_or_else(|| std::sync::Arc::from([(0, u64::MAX)])),
            next: 0,
        }
    }
}

impl<S: SampleSink> SampleSink for Windowed<S> {
    #[inline]
    fn push_sample(&mut self, t: u64, v: f64, f: u8, seq: u32) -> std::io::Result<()> {
        while self.windows.get(self.next).is_some_and(|w| w.1 < t) {
            self.next += 1;
        }
        match self.windows.get(self.next) {
            Some(&(from, _)) if from <= t => self.inner.push_sample(t, v, f, seq),
            _ => Ok(()),
        }
    }
}

/// The union of inclusive windows `[from, to]`, sorted and disjoint (as [`Windowed`] takes
/// them); `None` (every sample) when any is `None`.
pub(crate) fn window_union(windows: impl IntoIterator<Item = Option<(u64, u64)>>) -> Windows {
    let mut w: Vec<(u64, u64)> = windows.into_iter().collect::<Option<_>>()?;
    w.sort_unstable();
    let mut out: Vec<(u64, u64)> = Vec::with_capacity(w.len());
    for (a, b) in w {
        match out.last_mut() {
            Some(last) if a <= last.1.saturating_add(1) => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    Some(out.into())
}

/// The header of a wide file: its columns and what each one is.
struct WideHeader {
    header: Vec<String>,
    header_line: u64,
    time_field: usize,
    record_field: Option<usize>,
    cols: Vec<Col>,
    facts: BTreeMap<String, String>,
}

/// The CSV records of a wide file, with what messages need to name a record.
struct WideRecords<'l, R: std::io::Read> {
    rdr: csv::Reader<R>,
    rec: csv::ByteRecord,
    loc: &'l dyn Locate,
    shown: &'l str,
    delim: u8,
    toa5: bool,
}

impl<R: std::io::Read> WideRecords<'_, R> {
    fn next(&mut self) -> Result<bool, IngestError> {
        let (shown, loc) = (self.shown, self.loc);
        self.rdr.read_byte_record(&mut self.rec).map_err(|e| {
            let line = e.position().map(|p| loc.line_at(p.byte()));
            IngestError::format(shown, line, format!("unreadable CSV: {e}"))
        })
    }

    fn line(&self) -> u64 {
        self.loc.line_at(record_byte(&self.rec))
    }

    fn cells(&self, trim: bool) -> Vec<String> {
        let t = |c: &[u8]| -> String {
            let c = if trim {
                crate::campaign::time::trim_ascii(c)
            } else {
                c
            };
            String::from_utf8_lossy(c).into_owned()
        };
        self.rec.iter().map(t).collect()
    }
}

fn csv_reader_of<R: std::io::Read>(r: R, delimiter: u8) -> csv::Reader<R> {
    csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .delimiter(delimiter)
        .buffer_capacity(1 << 16)
        .from_reader(r)
}

/// Reads the TOA5 file-type line (line 1) into `facts`.
fn read_toa5_first_line<R: std::io::Read>(
    r: &mut WideRecords<'_, R>,
    facts: &mut BTreeMap<String, String>,
) -> Result<(), IngestError> {
    if !r.next()? {
        return Err(IngestError::format(
            r.shown,
            Some(1),
            "empty file; expected a TOA5 header".into(),
        ));
    }
    if r.rec.get(0) != Some(b"TOA5") {
        return Err(IngestError::format(
            r.shown,
            Some(1),
            format!(
                "expected a TOA5 file (first field \"TOA5\"); found \"{}\"",
                show(r.rec.get(0).unwrap_or(b""))
            ),
        ));
    }
    let keys = [
        "station",
        "logger",
        "serial",
        "os",
        "program",
        "signature",
        "table",
    ];
    for (i, key) in keys.iter().enumerate() {
        if let Some(v) = r.rec.get(i + 1) {
            facts.insert(
                format!("toa5.{key}"),
                String::from_utf8_lossy(v).into_owned(),
            );
        }
    }
    Ok(())
}

/// Reads the TOA5 units and processing lines (lines 3 and 4).
fn read_toa5_units<R: std::io::Read>(
    r: &mut WideRecords<'_, R>,
) -> Result<(Vec<String>, Vec<String>), IngestError> {
    if !r.next()? {
        return Err(IngestError::format(
            r.shown,
            Some(3),
            "truncated TOA5 header: no units line".into(),
        ));
    }
    let units = r.cells(false);
    if !r.next()? {
        return Err(IngestError::format(
            r.shown,
            Some(4),
            "truncated TOA5 header: no processing line".into(),
        ));
    }
    Ok((units, r.cells(false)))
}

/// Reads the header lines and maps every column to a sensor, the time or `RECORD`.
fn read_wide_header<R: std::io::Read>(
    ctx: &FileContext<'_>,
    r: &mut WideRecords<'_, R>,
    line_offset: u64,
) -> Result<WideHeader, IngestError> {
    let mut facts = BTreeMap::new();
    facts.insert("format".to_string(), ctx.spec.format.as_str().to_string());
    if r.toa5 {
        read_toa5_first_line(r, &mut facts)?;
    }
    if !r.next()? {
        return Err(IngestError::format(
            ctx.shown,
            Some(line_offset + 1),
            "no header line".into(),
        ));
    }
    let mut header = r.cells(true);
    // A trailing delimiter (`a,b,c,`) leaves an empty last name; rows then end with one too.
    if !r.toa5 && header.len() > 1 && header.last().is_some_and(|h| h.is_empty()) {
        header.pop();
    }
    let header_line = r.line();
    let header_byte = record_byte(&r.rec);
    let (units, processing) = if r.toa5 {
        read_toa5_units(r)?
    } else {
        (Vec::new(), Vec::new())
    };
    let time_name = ctx.spec.time_column();
    let Some(time_field) = header.iter().position(|h| h == time_name) else {
        let hint = if r.toa5 {
            String::new()
        } else {
            let raw = r.loc.raw_line(header_byte);
            super::hints::delimiter_hint(&raw, r.delim, header.len())
        };
        return Err(IngestError::format(
            ctx.shown,
            Some(header_line),
            format!(
                "missing time column \"{time_name}\"; found columns: {}{hint}",
                header.join(", ")
            ),
        ));
    };
    if r.toa5 {
        check_toa5_header(ctx.shown, &header, time_field, &units, &processing)?;
    }
    let record_field = if r.toa5 {
        header.iter().position(|h| h == "RECORD")
    } else {
        None
    };
    let cols = wide_columns(ctx, &header, header_line, time_field, record_field)?;
    for c in &cols {
        if let Some(u) = units.get(c.field) {
            facts.insert(format!("toa5.units.{}", header[c.field]), u.clone());
        }
    }
    facts.insert("time_column".into(), time_name.to_string());
    facts.insert("columns".into(), header.join(","));
    Ok(WideHeader {
        header,
        header_line,
        time_field,
        record_field,
        cols,
        facts,
    })
}

/// The sensor columns of a wide header: missing, duplicate and unknown columns are errors.
fn wide_columns(
    ctx: &FileContext<'_>,
    header: &[String],
    header_line: u64,
    time_field: usize,
    record_field: Option<usize>,
) -> Result<Vec<Col>, IngestError> {
    let shown = ctx.shown;
    let err = |message: String| IngestError::format(shown, Some(header_line), message);
    // Missing columns first: a renamed column is then reported as missing, not as extra.
    for (sid, name) in &ctx.spec.columns {
        let name = name.as_name().unwrap_or_default();
        if !header.iter().any(|h| h == name) {
            return Err(err(format!(
                "missing column \"{name}\" for sensor \"{sid}\"; found columns: {}",
                header.join(", ")
            )));
        }
    }
    let names = name_map(ctx);
    let mut seen = HashMap::new();
    let mut cols = Vec::new();
    for (j, h) in header.iter().enumerate() {
        if let Some(prev) = seen.insert(h.as_str(), j) {
            return Err(err(format!(
                "duplicate column \"{h}\" (columns {} and {})",
                prev + 1,
                j + 1
            )));
        }
        if j == time_field
            || Some(j) == record_field
            || ctx.spec.ignore_columns.iter().any(|c| c == h)
        {
            continue;
        }
        let Some(&slot) = names.get(h.as_str()) else {
            let known: std::collections::BTreeSet<&str> = names.keys().copied().collect();
            return Err(err(format!(
                "column \"{h}\" is not a sensor in the manifest; expected one of: {} \
                 (map it in [run.file.columns] or list it in ignore_columns)",
                known.into_iter().collect::<Vec<_>>().join(", ")
            )));
        };
        cols.push(Col::for_sensor(ctx.manifest, slot, j));
    }
    if cols.is_empty() {
        return Err(err("no sensor columns in this file".into()));
    }
    Ok(cols)
}

/// The time of the current row, checked to increase after `prev` and to be after 1970.
fn row_time<R: std::io::Read>(
    ctx: &FileContext<'_>,
    r: &WideRecords<'_, R>,
    tp: &TimeParser,
    time_field: usize,
    prev: Option<(i128, u64)>,
) -> Result<u64, IngestError> {
    let time_name = ctx.spec.time_column();
    let tcell = &r.rec[time_field];
    let t = tp.parse(tcell).ok_or_else(|| {
        IngestError::format(
            ctx.shown,
            Some(r.line()),
            format!(
                "column \"{time_name}\": expected {}; found \"{}\"",
                tp.expected(),
                show(tcell)
            ),
        )
    })?;
    if let Some((pt, pbyte)) = prev {
        if t <= pt {
            return Err(IngestError::format(
                ctx.shown,
                Some(r.line()),
                format!(
                    "time is not increasing: \"{}\" is {} the previous sample (line {})",
                    show(tcell),
                    if t == pt { "equal to" } else { "before" },
                    r.loc.line_at(pbyte)
                ),
            ));
        }
    }
    if !(0..=u64::MAX as i128).contains(&t) {
        return Err(IngestError::format(
            ctx.shown,
            Some(r.line()),
            format!("time \"{}\" is before 1970", show(tcell)),
        ));
    }
    Ok(t as u64)
}

/// False for a blank line (skipped); an error for a row whose field count is not the
/// header's (one trailing empty field allowed).
fn row_shape<R: std::io::Read>(
    r: &WideRecords<'_, R>,
    h: &WideHeader,
) -> Result<bool, IngestError> {
    let rec = &r.rec;
    let nfields = h.header.len();
    if rec.len() == 1
        && rec
            .get(0)
            .is_some_and(|c| c.iter().all(u8::is_ascii_whitespace))
    {
        return Ok(false);
    }
    let trailing_ok = rec.len() == nfields + 1 && rec[nfields].iter().all(u8::is_ascii_whitespace);
    if rec.len() != nfields && !trailing_ok {
        let raw_line = r.loc.raw_line(record_byte(rec));
        return Err(IngestError::format(
            r.shown,
            Some(r.line()),
            format!(
                "expected {nfields} fields as in the header (line {}); found {}{}",
                h.header_line,
                rec.len(),
                super::hints::ragged_hint(&raw_line, r.delim, nfields, rec.len())
            ),
        ));
    }
    Ok(true)
}

/// Reads the data rows into one sink per sensor column; returns the rows read.
fn read_wide_rows<R: std::io::Read, S: SampleSink>(
    ctx: &FileContext<'_>,
    r: &mut WideRecords<'_, R>,
    h: &WideHeader,
    sinks: &mut [S],
) -> Result<u64, IngestError> {
    let tp = TimeParser {
        format: ctx.spec.time_format(),
        run_start_ns: ctx.run_start_ns as i128,
        offset: ctx.utc_offset,
    };
    let (mut prev_t, mut rows, mut seq_row) = (None, 0u64, 0u32);
    while r.next()? {
        if !row_shape(r, h)? {
            continue;
        }
        let t = row_time(ctx, r, &tp, h.time_field, prev_t)?;
        prev_t = Some((t as i128, record_byte(&r.rec)));
        let seq = match h.record_field {
            Some(rf) => std::str::from_utf8(crate::campaign::time::trim_ascii(&r.rec[rf]))
                .ok()
                .and_then(|s| s.parse::<u64>().ok())
                .map(|x| x as u32)
                .unwrap_or(seq_row),
            None => seq_row,
        };
        for (c, sink) in h.cols.iter().zip(sinks.iter_mut()) {
            let cell = &r.rec[c.field];
            let (v, f) = c.convert(cell).map_err(|_| {
                IngestError::format(
                    ctx.shown,
                    Some(r.line()),
                    format!(
                        "column \"{}\": expected a number, NAN or INF; found \"{}\"",
                        h.header[c.field],
                        show(cell)
                    ),
                )
            })?;
            sink.push_sample(t, v, f, seq)
                .map_err(|source| IngestError::Scratch {
                    path: ctx.shown.to_string(),
                    source,
                })?;
        }
        rows += 1;
        seq_row = seq_row.wrapping_add(1);
    }
    Ok(rows)
}

/// A file read into one sink per sensor column, made by a [`Sinks`] once the header is
/// known.
pub(crate) struct WideData<S> {
    pub(crate) series: Vec<(usize, S)>,
    pub(crate) rows: u64,
    pub(crate) facts: BTreeMap<String, String>,
}

impl From<WideData<SensorSeries>> for FileData {
    fn from(w: WideData<SensorSeries>) -> FileData {
        FileData {
            series: w.series,
            rows: w.rows,
            facts: w.facts,
        }
    }
}

/// Makes the sink of a sensor column (a series in memory, a spill file).
pub(crate) type Sinks<'s, S> = dyn FnMut(&Col) -> Result<S, IngestError> + 's;

/// What a reader gives: the samples, and for a file read from disk its `(size, CRC-32)`
/// (`None` when read from bytes the caller holds).
pub(crate) type Parsed<S> = (WideData<S>, Option<(u64, u32)>);

/// Sinks in memory: one empty series per sensor column.
pub(crate) fn memory_sink(
    m: &Manifest,
) -> impl FnMut(&Col) -> Result<SensorSeries, IngestError> + '_ {
    move |c: &Col| Ok(empty_series(m, std::slice::from_ref(c), 0).remove(0))
}

fn read_wide_records<R: std::io::Read, S: SampleSink>(
    ctx: &FileContext<'_>,
    r: &mut WideRecords<'_, R>,
    line_offset: u64,
    sink: &mut dyn FnMut(&Col) -> Result<S, IngestError>,
) -> Result<WideData<S>, IngestError> {
    let mut h = read_wide_header(ctx, r, line_offset)?;
    let mut sinks = h
        .cols
        .iter()
        .map(|c| sink(c))
        .collect::<Result<Vec<S>, _>>()?;
    let rows = read_wide_rows(ctx, r, &h, &mut sinks)?;
    h.facts.insert("rows".into(), rows.to_string());
    Ok(WideData {
        series: h.cols.iter().map(|c| c.slot).zip(sinks).collect(),
        rows,
        facts: h.facts,
    })
}

pub(crate) fn read_wide<S: SampleSink>(
    ctx: &FileContext<'_>,
    bytes: &[u8],
    toa5: bool,
    sink: &mut Sinks<'_, S>,
) -> Result<WideData<S>, IngestError> {
    let (start, line_offset, delim) = if toa5 {
        (0, 0, b',')
    } else {
        let n = ctx.spec.skip_lines;
        (skip_lines(bytes, n), n as u64, delimiter(ctx)?)
    };
    let data = &bytes[start..];
    let loc = BytesLocator { data, line_offset };
    let records = WideRecords {
        rdr: csv_reader_of(data, delim),
        rec: csv::ByteRecord::new(),
        loc: &loc,
        shown: ctx.shown,
        delim,
        toa5,
    };
    let mut records = records;
    read_wide_records(ctx, &mut records, line_offset, sink)
}

/// Counts the bytes read through it and their CRC-32 (the attachment must match them).
pub(crate) struct HashingReader<R> {
    inner: R,
    crc: crc32fast::Hasher,
    bytes: u64,
}

impl<R> HashingReader<R> {
    pub(crate) fn new(inner: R) -> Self {
        HashingReader {
            inner,
            crc: crc32fast::Hasher::new(),
            bytes: 0,
        }
    }

    /// The bytes read and their CRC-32.
    pub(crate) fn finish(self) -> (u64, u32) {
        (self.bytes, self.crc.finalize())
    }
}

impl<R: std::io::Read> std::io::Read for HashingReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.crc.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }
}

/// Skips `n` lines of `r` without holding them; returns the bytes skipped.
fn skip_lines_of(r: &mut impl std::io::BufRead, n: usize) -> std::io::Result<u64> {
    let mut skipped = 0u64;
    for _ in 0..n {
        loop {
            let buf = r.fill_buf()?;
            if buf.is_empty() {
                return Ok(skipped);
            }
            match buf.iter().position(|&b| b == b'\n') {
                Some(i) => {
                    r.consume(i + 1);
                    skipped += i as u64 + 1;
                    break;
                }
                None => {
                    let k = buf.len();
                    r.consume(k);
                    skipped += k as u64;
                }
            }
        }
    }
    Ok(skipped)
}

/// A wide CSV or TOA5 file read from `file` through a bounded buffer, line after line
/// (never held whole), into sinks made by `sink`; also returns the file's `(size, CRC-32)`.
/// Same results and messages as [`read_table`] on the file's bytes.
pub(crate) fn read_wide_streamed<S: SampleSink>(
    ctx: &FileContext<'_>,
    path: &Path,
    file: std::fs::File,
    sink: &mut Sinks<'_, S>,
) -> Result<(WideData<S>, (u64, u32)), IngestError> {
    stream_records(ctx, path, file, &mut |r, n| {
        read_wide_records(ctx, r, n, sink)
    })
}

/// The CSV records of a file read from disk.
type FileRecords<'l> = WideRecords<'l, std::io::BufReader<HashingReader<std::fs::File>>>;

/// Runs `read` over the CSV records of `file` (after its skipped lines, whose count it is
/// given) through a bounded buffer; returns its result and the file's `(size, CRC-32)`.
fn stream_records<S>(
    ctx: &FileContext<'_>,
    path: &Path,
    file: std::fs::File,
    read: &mut dyn FnMut(&mut FileRecords<'_>, u64) -> Result<WideData<S>, IngestError>,
) -> Result<(WideData<S>, (u64, u32)), IngestError> {
    let toa5 = ctx.spec.format == RawFormat::Toa5;
    let (n, delim) = if toa5 {
        (0, b',')
    } else {
        (ctx.spec.skip_lines, delimiter(ctx)?)
    };
    let io = |source| IngestError::Io {
        path: ctx.shown.to_string(),
        source,
    };
    let mut buffered = std::io::BufReader::with_capacity(1 << 16, HashingReader::new(file));
    let data_start = skip_lines_of(&mut buffered, n).map_err(io)?;
    let loc = FileLocator {
        path,
        data_start,
        line_offset: n as u64,
    };
    let mut records = WideRecords {
        rdr: csv_reader_of(buffered, delim),
        rec: csv::ByteRecord::new(),
        loc: &loc,
        shown: ctx.shown,
        delim,
        toa5,
    };
    let w = read(&mut records, n as u64)?;
    // The csv reader stopped at the end of the file: everything went through the hasher.
    let mut rest = records.rdr.into_inner();
    std::io::copy(&mut rest, &mut std::io::sink()).map_err(io)?;
    Ok((w, rest.into_inner().finish()))
}

/// A long-format CSV file read from disk through a bounded buffer (as [`read_wide_streamed`]
/// reads a wide one); also returns its `(size, CRC-32)`.
pub(crate) fn read_long_streamed<S: SampleSink>(
    ctx: &FileContext<'_>,
    path: &Path,
    file: std::fs::File,
    sink: &mut Sinks<'_, S>,
) -> Result<(WideData<S>, (u64, u32)), IngestError> {
    stream_records(ctx, path, file, &mut |r, n| {
        read_long_records(ctx, r, n, sink)
    })
}

/// The columns of a long file: time, sensor and value, and the sensors' names.
struct LongHeader<'c> {
    header: Vec<String>,
    header_line: u64,
    time_field: usize,
    sensor_field: usize,
    value_field: usize,
    time_name: &'c str,
    sensor_name: &'c str,
    value_name: &'c str,
    by_bytes: HashMap<Vec<u8>, usize>,
    /// The names a sensor may have in the data, sorted and joined, for a message.
    known: String,
}

/// Reads the header line of a long file: the time, sensor and value columns; any other
/// column must be in `ignore_columns`.
fn read_long_header<'c, R: std::io::Read>(
    ctx: &'c FileContext<'_>,
    r: &mut WideRecords<'_, R>,
    line_offset: u64,
) -> Result<LongHeader<'c>, IngestError> {
    let shown = ctx.shown;
    if !r.next()? {
        return Err(IngestError::format(
            shown,
            Some(line_offset + 1),
            "no header line".into(),
        ));
    }
    let header = r.cells(true);
    let header_line = r.line();
    let find = |name: &str, what: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            IngestError::format(
                shown,
                Some(header_line),
                format!(
                    "missing {what} column \"{name}\"; found columns: {}",
                    header.join(", ")
                ),
            )
        })
    };
    let time_name = ctx.spec.time_column();
    let sensor_name = ctx.spec.sensor_column.as_deref().unwrap_or("sensor");
    let value_name = ctx.spec.value_column.as_deref().unwrap_or("value");
    let tf = find(time_name, "time")?;
    let sf = find(sensor_name, "sensor")?;
    let vf = find(value_name, "value")?;
    for (j, h) in header.iter().enumerate() {
        if j != tf && j != sf && j != vf && !ctx.spec.ignore_columns.iter().any(|c| c == h) {
            return Err(IngestError::format(
                shown,
                Some(header_line),
                format!(
                    "unexpected column \"{h}\"; a csv-long file has the columns {time_name}, {sensor_name}, {value_name} \
                     (list others in ignore_columns)"
                ),
            ));
        }
    }
    let names = name_map(ctx);
    let known = names
        .keys()
        .copied()
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect::<Vec<_>>()
        .join(", ");
    Ok(LongHeader {
        by_bytes: names
            .iter()
            .map(|(k, v)| (k.as_bytes().to_vec(), *v))
            .collect(),
        known,
        header,
        header_line,
        time_field: tf,
        sensor_field: sf,
        value_field: vf,
        time_name,
        sensor_name,
        value_name,
    })
}

/// One sensor of a long file: its converter, sink, samples so far and previous time (with
/// the byte of its record).
struct LongSlot<S> {
    col: Col,
    sink: S,
    count: u32,
    prev: Option<(i128, u64)>,
}

/// The sensor of the current record: its slot (made with `sink` on its first row).
fn long_slot<'s, R: std::io::Read, S>(
    ctx: &FileContext<'_>,
    r: &WideRecords<'_, R>,
    h: &LongHeader<'_>,
    slots: &'s mut [Option<LongSlot<S>>],
    sink: &mut Sinks<'_, S>,
) -> Result<&'s mut LongSlot<S>, IngestError> {
    let name = crate::campaign::time::trim_ascii(&r.rec[h.sensor_field]);
    let Some(&slot) = h.by_bytes.get(name) else {
        return Err(IngestError::format(
            ctx.shown,
            Some(r.line()),
            format!(
                "sensor \"{}\" in the data is not in the manifest; expected one of: {}",
                show(name),
                h.known
            ),
        ));
    };
    if slots[slot].is_none() {
        let col = Col::for_sensor(ctx.manifest, slot, h.value_field);
        let s = sink(&col)?;
        slots[slot] = Some(LongSlot {
            col,
            sink: s,
            count: 0,
            prev: None,
        });
    }
    Ok(slots[slot].as_mut().expect("just made"))
}

/// The time of the current record of a long file, checked to increase after its sensor's
/// previous sample (`prev`: its time and record byte) and to be after 1970.
fn long_time<R: std::io::Read>(
    ctx: &FileContext<'_>,
    r: &WideRecords<'_, R>,
    h: &LongHeader<'_>,
    tp: &TimeParser,
    prev: Option<(i128, u64)>,
) -> Result<i128, IngestError> {
    let (shown, rec) = (ctx.shown, &r.rec);
    let name = crate::campaign::time::trim_ascii(&rec[h.sensor_field]);
    let tcell = &rec[h.time_field];
    let t = tp.parse(tcell).ok_or_else(|| {
        IngestError::format(
            shown,
            Some(r.line()),
            format!(
                "column \"{}\": expected {}; found \"{}\"",
                h.time_name,
                tp.expected(),
                show(tcell)
            ),
        )
    })?;
    if let Some((pt, pbyte)) = prev {
        if t <= pt {
            return Err(IngestError::format(
                shown,
                Some(r.line()),
                format!(
                    "time is not increasing for sensor \"{}\": \"{}\" is {} its previous sample (line {})",
                    show(name),
                    show(tcell),
                    if t == pt { "equal to" } else { "before" },
                    r.loc.line_at(pbyte)
                ),
            ));
        }
    }
    if !(0..=u64::MAX as i128).contains(&t) {
        return Err(IngestError::format(
            shown,
            Some(r.line()),
            format!("time \"{}\" is before 1970", show(tcell)),
        ));
    }
    Ok(t)
}

/// One data record of a long file into its sensor's sink; false for a blank line.
fn long_row<R: std::io::Read, S: SampleSink>(
    ctx: &FileContext<'_>,
    r: &WideRecords<'_, R>,
    h: &LongHeader<'_>,
    tp: &TimeParser,
    slots: &mut [Option<LongSlot<S>>],
    sink: &mut Sinks<'_, S>,
) -> Result<bool, IngestError> {
    let (shown, rec) = (ctx.shown, &r.rec);
    if rec.len() == 1
        && rec
            .get(0)
            .is_some_and(|c| c.iter().all(u8::is_ascii_whitespace))
    {
        return Ok(false);
    }
    let nfields = h.header.len();
    if rec.len() != nfields {
        return Err(IngestError::format(
            shown,
            Some(r.line()),
            format!(
                "expected {nfields} fields as in the header (line {}); found {}",
                h.header_line,
                rec.len()
            ),
        ));
    }
    let entry = long_slot(ctx, r, h, slots, sink)?;
    let t = long_time(ctx, r, h, tp, entry.prev)?;
    entry.prev = Some((t, record_byte(rec)));
    let cell = &rec[h.value_field];
    let (v, f) = entry.col.convert(cell).map_err(|_| {
        IngestError::format(
            shown,
            Some(r.line()),
            format!(
                "column \"{}\": expected a number, NAN or INF; found \"{}\"",
                h.value_name,
                show(cell)
            ),
        )
    })?;
    entry
        .sink
        .push_sample(t as u64, v, f, entry.count)
        .map_err(|source| IngestError::Scratch {
            path: shown.to_string(),
            source,
        })?;
    entry.count += 1;
    Ok(true)
}

/// The records of a long file (after its skipped lines) into one sink per sensor found,
/// made by `sink`; every sensor mapped in `[run.file.columns]` must have rows.
fn read_long_records<R: std::io::Read, S: SampleSink>(
    ctx: &FileContext<'_>,
    r: &mut WideRecords<'_, R>,
    line_offset: u64,
    sink: &mut Sinks<'_, S>,
) -> Result<WideData<S>, IngestError> {
    let m = ctx.manifest;
    let h = read_long_header(ctx, r, line_offset)?;
    let tp = TimeParser {
        format: ctx.spec.time_format(),
        run_start_ns: ctx.run_start_ns as i128,
        offset: ctx.utc_offset,
    };
    let mut slots: Vec<Option<LongSlot<S>>> = (0..m.sensors.len()).map(|_| None).collect();
    let mut rows = 0u64;
    while r.next()? {
        rows += long_row(ctx, r, &h, &tp, &mut slots, sink)? as u64;
    }
    for (sid, name) in ctx.spec.columns.iter().filter(|_| !ctx.part) {
        let slot = m
            .sensors
            .iter()
            .position(|s| &s.id == sid)
            .expect("validated");
        if slots[slot].is_none() {
            return Err(IngestError::format(
                ctx.shown,
                None,
                format!(
                    "no rows for sensor \"{sid}\" (named {name} in the {} column)",
                    h.sensor_name
                ),
            ));
        }
    }
    let mut facts = BTreeMap::new();
    facts.insert("format".to_string(), "csv-long".to_string());
    facts.insert("rows".into(), rows.to_string());
    facts.insert("columns".into(), h.header.join(","));
    let series = slots
        .into_iter()
        .enumerate()
        .filter_map(|(k, s)| s.map(|s| (k, s.sink)))
        .collect();
    Ok(WideData {
        series,
        rows,
        facts,
    })
}

pub(crate) fn read_long<S: SampleSink>(
    ctx: &FileContext<'_>,
    bytes: &[u8],
    sink: &mut Sinks<'_, S>,
) -> Result<WideData<S>, IngestError> {
    let n = ctx.spec.skip_lines;
    let line_offset = n as u64;
    let data = &bytes[skip_lines(bytes, n)..];
    let delim = delimiter(ctx)?;
    let loc = BytesLocator { data, line_offset };
    let mut records = WideRecords {
        rdr: csv_reader_of(data, delim),
        rec: csv::ByteRecord::new(),
        loc: &loc,
        shown: ctx.shown,
        delim,
        toa5: false,
    };
    read_long_records(ctx, &mut records, line_offset, sink)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_flagged_not_dropped() {
        assert_eq!(parse_value(b" 1.5 "), Ok((1.5, 0)));
        let (v, f) = parse_value(b"NAN").unwrap();
        assert!(v.is_nan() && f == flags::NAN);
        assert_eq!(parse_value(b"-INF").unwrap().1, flags::INF);
        assert_eq!(parse_value(b"").unwrap().1, flags::NAN);
        assert!(parse_value(b"1.2.3").is_err());
    }

    #[test]
    fn windows_are_merged_and_keep_only_their_samples() {
        let u = window_union([
            Some((50, 60)),
            Some((10, 20)),
            Some((21, 30)),
            Some((55, 70)),
        ]);
        assert_eq!(u.as_deref(), Some(&[(10, 30), (50, 70)][..]));
        assert_eq!(window_union([Some((1, 2)), None]), None);
        let mut w = Windowed::new(SensorSeries::new("s", "", ""), u);
        for t in 0..100 {
            w.push_sample(t, t as f64, 0, t as u32).unwrap();
        }
        let kept: Vec<u64> = (10..=30).chain(50..=70).collect();
        assert_eq!(
            w.inner.log_time, kept,
            "both ends of each window, inclusive"
        );
        assert_eq!(
            w.inner.sequence,
            kept.iter().map(|&t| t as u32).collect::<Vec<_>>()
        );
        let mut all = Windowed::new(SensorSeries::new("s", "", ""), None);
        all.push_sample(u64::MAX, 1.0, 0, 0).unwrap();
        assert_eq!(all.inner.len(), 1, "no windows: every sample");
    }
}
