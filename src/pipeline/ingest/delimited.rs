//! Delimited text of any logger: the reader behind `csv-wide` files with text options
//! (`header = false`, `comment_prefix`, `decimal = ","`, `units_row`, a space or tab
//! delimiter, columns by 1-based position), and the data section of LabVIEW LVM and HBM
//! catman exports, whose own headers are parsed in [`super::lvm`] and [`super::catman`].
//!
//! A file is read line by line, from its bytes or from disk ([`Text`]: each pass reads the
//! file again from its start through a 64 KiB buffer, never holding it whole), one reused
//! list of field ranges, no allocation per sample; the samples go to a sink per column. A space or tab delimiter takes any run of blanks as one and
//! ignores leading and trailing blanks; a trailing delimiter (`1,2,3,`) is accepted; cells
//! may be quoted. Comment lines are skipped anywhere; without a `comment_prefix` a comment
//! inside the data is an error that says which prefix to declare. When a wrong delimiter
//! is the likely cause of an error (one field per line where the text holds tabs, runs of
//! spaces or semicolons), the message says which `delimiter` to try.
//!
//! This module knows text layouts; it must not know the MCAP layout or any physics.

use super::hints::{decimal_comma_hint, delimiter_hint, show};
use super::table::{Col, FileContext, FileData, Parsed, SampleSink, Sinks, TimeParser};
use super::IngestError;
use crate::campaign::ColumnRef;
use std::collections::BTreeMap;

/// How fields are separated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delim {
    /// One byte; two in a row make an empty field.
    Byte(u8),
    /// Any run of spaces and tabs.
    Blanks,
}

/// A text layout: delimiter, decimal separator and comment prefix.
#[derive(Debug, Clone)]
pub struct Layout {
    pub delim: Delim,
    pub decimal_comma: bool,
    pub comment: Option<Vec<u8>>,
}

impl Layout {
    /// The layout a manifest file entry declares (`delimiter`, `decimal`, `comment_prefix`).
    pub fn of(ctx: &FileContext<'_>) -> Result<Layout, IngestError> {
        let d = ctx.spec.delimiter.unwrap_or(',');
        if !d.is_ascii() {
            return Err(IngestError::format(
                ctx.shown,
                None,
                format!("the delimiter must be an ASCII character; found '{d}'"),
            ));
        }
        Ok(Layout {
            delim: if d == ' ' || d == '\t' {
                Delim::Blanks
            } else {
                Delim::Byte(d as u8)
            },
            decimal_comma: ctx.spec.decimal == Some(','),
            comment: ctx
                .spec
                .comment_prefix
                .as_ref()
                .map(|p| p.trim().as_bytes().to_vec()),
        })
    }

    /// True for a comment line.
    #[inline]
    pub fn is_comment(&self, line: &[u8]) -> bool {
        match &self.comment {
            Some(p) => crate::campaign::time::trim_ascii(line).starts_with(p),
            None => false,
        }
    }

    /// Splits `line` (without its line end) into field ranges.
    #[inline]
    pub fn split(&self, line: &[u8], out: &mut Vec<(usize, usize)>) {
        out.clear();
        match self.delim {
            Delim::Byte(d) => {
                let mut a = 0;
                for (i, &b) in line.iter().enumerate() {
                    if b == d {
                        out.push((a, i));
                        a = i + 1;
                    }
                }
                out.push((a, line.len()));
            }
            Delim::Blanks => {
                let mut i = 0;
                let n = line.len();
                while i < n {
                    while i < n && (line[i] == b' ' || line[i] == b'\t') {
                        i += 1;
                    }
                    if i == n {
                        break;
                    }
                    let a = i;
                    while i < n && line[i] != b' ' && line[i] != b'\t' {
                        i += 1;
                    }
                    out.push((a, i));
                }
                if out.is_empty() {
                    out.push((0, 0));
                }
            }
        }
    }
}

/// A cell without blanks and surrounding quotes.
#[inline]
pub fn cell(line: &[u8], (a, b): (usize, usize)) -> &[u8] {
    let c = crate::campaign::time::trim_ascii(&line[a..b]);
    if c.len() >= 2 && c[0] == b'"' && c[c.len() - 1] == b'"' {
        &c[1..c.len() - 1]
    } else {
        c
    }
}

/// `cell` with a decimal comma turned into a point (into `buf`), when the layout has one.
#[inline]
fn number_cell<'b>(c: &'b [u8], comma: bool, buf: &'b mut [u8; 64]) -> &'b [u8] {
    if !comma || !c.contains(&b',') || c.len() > buf.len() {
        return c;
    }
    for (i, &b) in c.iter().enumerate() {
        buf[i] = if b == b',' { b'.' } else { b };
    }
    &buf[..c.len()]
}

/// Lines of `bytes` from byte `start`: `(1-based line number, line without its end)`.
pub struct Lines<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: u64,
}

impl<'a> Lines<'a> {
    pub fn new(bytes: &'a [u8], start: usize, first_line: u64) -> Self {
        Lines {
            bytes,
            pos: start.min(bytes.len()),
            line: first_line,
        }
    }

    /// Byte offset of the next line.
    pub fn offset(&self) -> usize {
        self.pos
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = (u64, &'a [u8]);
    #[inline]
    fn next(&mut self) -> Option<(u64, &'a [u8])> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let rest = &self.bytes[self.pos..];
        let (mut l, adv) = match memchr_nl(rest) {
            Some(i) => (&rest[..i], i + 1),
            None => (rest, rest.len()),
        };
        if l.last() == Some(&b'\r') {
            l = &l[..l.len() - 1];
        }
        self.pos += adv;
        let n = self.line;
        self.line += 1;
        Some((n, l))
    }
}

#[inline]
fn memchr_nl(s: &[u8]) -> Option<usize> {
    s.iter().position(|&b| b == b'\n')
}

/// Where a text file's lines come from: its bytes in memory, or the file itself, read from
/// the start again for every pass (header, first data row, rows) through a bounded buffer.
#[derive(Clone, Copy)]
pub enum Text<'a> {
    Bytes(&'a [u8]),
    File(&'a std::path::Path),
}

impl<'a> Text<'a> {
    /// The lines from byte `start` on, the first numbered `first_line`.
    pub fn lines(&self, start: u64, first_line: u64) -> std::io::Result<LineReader<'a>> {
        let src = match *self {
            Text::Bytes(b) => Source::Bytes(Lines::new(b, start as usize, first_line)),
            Text::File(p) => {
                use std::io::Read;
                let hashing = super::table::HashingReader::new(std::fs::File::open(p)?);
                let mut r = std::io::BufReader::with_capacity(1 << 16, hashing);
                // Read, not sought: the hash covers the file from its first byte.
                std::io::copy(&mut (&mut r).take(start), &mut std::io::sink())?;
                Source::File(r, first_line)
            }
        };
        Ok(LineReader {
            src,
            pos: start,
            buf: Vec::new(),
        })
    }
}

enum Source<'a> {
    Bytes(Lines<'a>),
    /// The file and the number of its next line.
    File(
        std::io::BufReader<super::table::HashingReader<std::fs::File>>,
        u64,
    ),
}

/// Lines of a [`Text`], one at a time: `(1-based line number, line without its end)`. A
/// file's line is read into one reused buffer.
pub struct LineReader<'a> {
    src: Source<'a>,
    pos: u64,
    buf: Vec<u8>,
}

impl LineReader<'_> {
    /// The next line, `None` at the end.
    pub fn next_line(&mut self) -> std::io::Result<Option<(u64, &[u8])>> {
        use std::io::BufRead;
        match &mut self.src {
            Source::Bytes(lines) => {
                let r = lines.next();
                self.pos = lines.offset() as u64;
                Ok(r)
            }
            Source::File(r, line) => {
                self.buf.clear();
                let n = r.read_until(b'\n', &mut self.buf)?;
                if n == 0 {
                    return Ok(None);
                }
                self.pos += n as u64;
                let mut l = &self.buf[..];
                if l.last() == Some(&b'\n') {
                    l = &l[..l.len() - 1];
                }
                if l.last() == Some(&b'\r') {
                    l = &l[..l.len() - 1];
                }
                let k = *line;
                *line += 1;
                Ok(Some((k, l)))
            }
        }
    }

    /// Byte offset of the next line.
    pub fn offset(&self) -> u64 {
        self.pos
    }

    /// For a file read from its start: reads it to the end and returns its `(size, CRC-32)`
    /// (what the attachment must match); `None` for bytes.
    pub fn finish(self) -> std::io::Result<Option<(u64, u32)>> {
        match self.src {
            Source::Bytes(_) => Ok(None),
            Source::File(mut r, _) => {
                std::io::copy(&mut r, &mut std::io::sink())?;
                Ok(Some(r.into_inner().finish()))
            }
        }
    }
}

/// The next line of `r`; a read error names the file.
pub(crate) fn next_line<'r>(
    ctx: &FileContext<'_>,
    r: &'r mut LineReader<'_>,
) -> Result<Option<(u64, &'r [u8])>, IngestError> {
    r.next_line().map_err(|source| IngestError::Io {
        path: ctx.shown.to_string(),
        source,
    })
}

/// The lines of `text` from `start`; an open or read error names the file.
pub(crate) fn lines_of<'a>(
    ctx: &FileContext<'_>,
    text: Text<'a>,
    start: u64,
    first_line: u64,
) -> Result<LineReader<'a>, IngestError> {
    text.lines(start, first_line)
        .map_err(|source| IngestError::Io {
            path: ctx.shown.to_string(),
            source,
        })
}

/// How a row's time is found.
pub enum TimeSource {
    /// In a field, parsed by the file's time format.
    Field(usize),
    /// Not in the file: `origin + index · step` ns (LVM without an X column).
    Step { origin_ns: i128, step_ns: f64 },
    /// In a field holding seconds, offset to the Unix epoch by `origin_ns` (LVM absolute X).
    Seconds { field: usize, origin_ns: i128 },
}

/// A table located in a text file: its layout, column names (if it has a header row),
/// units (if it has a units row) and where its data begin.
pub struct TextTable {
    pub layout: Layout,
    pub header: Option<Vec<String>>,
    pub header_line: u64,
    pub units: Option<Vec<String>>,
    pub data_start: u64,
    pub data_line: u64,
    /// Fields per row (from the header, else from the first data row).
    pub nfields: usize,
    /// The time column as the manifest gives it, with its default (`None`: not in the file).
    pub time: Option<ColumnRef>,
    /// Rows may carry one more field than `nfields`, ignored (LVM's `Comment` column).
    pub optional_last: bool,
    /// A line starting with this (trimmed) is an error where a row is expected (LVM's
    /// `***End_of_Header***` of a second segment; the LVM reader names it).
    pub stop: Option<&'static [u8]>,
    pub facts: BTreeMap<String, String>,
}

/// Reads a `csv-wide` file with text options.
pub fn read_text(ctx: &FileContext<'_>, bytes: &[u8]) -> Result<FileData, IngestError> {
    let mut sink = super::table::memory_sink(ctx.manifest);
    Ok(read_text_from(ctx, Text::Bytes(bytes), &mut sink)?.0.into())
}

/// The first line after the skipped ones that is neither blank nor a comment:
/// `(line number, text, byte offset)`; comment lines above it go to `facts`.
fn first_line(
    ctx: &FileContext<'_>,
    layout: &Layout,
    lines: &mut LineReader<'_>,
    facts: &mut BTreeMap<String, String>,
) -> Result<(Option<(u64, Vec<u8>, u64)>, u64), IngestError> {
    let mut skipped = 0;
    while skipped < ctx.spec.skip_lines && next_line(ctx, lines)?.is_some() {
        skipped += 1;
    }
    let mut comments = 0u64;
    loop {
        let at = lines.offset();
        let Some((n, l)) = next_line(ctx, lines)? else {
            return Ok((None, comments));
        };
        if layout.is_comment(l) {
            comments += 1;
            if comments <= 8 {
                facts.insert(
                    format!("comment.{n}"),
                    String::from_utf8_lossy(l).into_owned(),
                );
            }
            continue;
        }
        if crate::campaign::time::trim_ascii(l).is_empty() {
            continue;
        }
        return Ok((Some((n, l.to_vec(), at)), comments));
    }
}

/// A `csv-wide` file with text options from `text` into sinks made by `sink`; for a file,
/// also its `(size, CRC-32)`.
pub(crate) fn read_text_from<S: SampleSink>(
    ctx: &FileContext<'_>,
    text: Text<'_>,
    sink: &mut Sinks<'_, S>,
) -> Result<Parsed<S>, IngestError> {
    let layout = Layout::of(ctx)?;
    let mut lines = lines_of(ctx, text, 0, 1)?;
    let mut fields = Vec::new();
    let mut facts = BTreeMap::new();
    facts.insert("format".to_string(), "csv-wide".to_string());
    let (first, comments) = first_line(ctx, &layout, &mut lines, &mut facts)?;
    let Some((first_n, first_l, first_at)) = first else {
        return Err(IngestError::format(
            ctx.shown,
            None,
            "no data: every line is blank, skipped or a comment".into(),
        ));
    };
    layout.split(&first_l, &mut fields);
    let nfields = fields.len();
    let has_header = ctx.spec.header != Some(false);
    let (header, header_line, data_start, data_line) = if has_header {
        let h: Vec<String> = fields
            .iter()
            .map(|&r| String::from_utf8_lossy(cell(&first_l, r)).into_owned())
            .collect();
        (Some(h), first_n, lines.offset(), first_n + 1)
    } else {
        (None, first_n, first_at, first_n)
    };
    drop(lines);
    let (units, data_start, data_line) = if ctx.spec.units_row {
        units_row(ctx, &layout, text, data_start, data_line)?
    } else {
        (None, data_start, data_line)
    };
    let nfields = match &header {
        Some(h) if h.len() > 1 && h.last().is_some_and(|x| x.is_empty()) => h.len() - 1,
        _ => nfields,
    };
    let mut header = header;
    if let Some(h) = &mut header {
        h.truncate(nfields);
    }
    if comments > 0 {
        facts.insert("comment_lines_in_header".into(), comments.to_string());
    }
    let table = TextTable {
        layout,
        header,
        header_line,
        units,
        data_start,
        data_line,
        nfields,
        time: Some(ctx.spec.time_column_ref()),
        optional_last: false,
        stop: None,
        facts,
    };
    read_table_rows(ctx, text, table, sink)
}

/// The units row after the header: its cells, and where the data then begin.
fn units_row(
    ctx: &FileContext<'_>,
    layout: &Layout,
    text: Text<'_>,
    start: u64,
    line: u64,
) -> Result<(Option<Vec<String>>, u64, u64), IngestError> {
    let mut fields = Vec::new();
    let mut rest = lines_of(ctx, text, start, line)?;
    while let Some((n, l)) = next_line(ctx, &mut rest)? {
        if layout.is_comment(l) || crate::campaign::time::trim_ascii(l).is_empty() {
            continue;
        }
        layout.split(l, &mut fields);
        let cells = fields
            .iter()
            .map(|&r| String::from_utf8_lossy(cell(l, r)).into_owned())
            .collect();
        return Ok((Some(cells), rest.offset(), n + 1));
    }
    Ok((None, rest.offset(), line))
}

/// The field of a column reference, or an error naming the file, line and columns found.
fn field_of(
    ctx: &FileContext<'_>,
    t: &TextTable,
    what: &str,
    c: &ColumnRef,
    first_data: &[u8],
) -> Result<usize, IngestError> {
    match c {
        ColumnRef::Index(i) => {
            let i = *i as usize;
            if i == 0 || i > t.nfields {
                return Err(IngestError::format(
                    ctx.shown,
                    Some(if t.header.is_some() { t.header_line } else { t.data_line }),
                    format!(
                        "{what} is column {i}, but the file has {} columns{}",
                        t.nfields,
                        match t.layout.delim {
                            Delim::Byte(d) => delimiter_hint(first_data, d, t.nfields),
                            Delim::Blanks => String::new(),
                        }
                    ),
                ));
            }
            Ok(i - 1)
        }
        ColumnRef::Name(n) => match &t.header {
            Some(h) => h.iter().position(|x| x == n).ok_or_else(|| {
                IngestError::format(
                    ctx.shown,
                    Some(t.header_line),
                    format!(
                        "missing {what} \"{n}\"; found columns: {}{}",
                        h.join(", "),
                        match t.layout.delim {
                            Delim::Byte(d) => delimiter_hint(first_data, d, h.len()),
                            Delim::Blanks => String::new(),
                        }
                    ),
                )
            }),
            None => Err(IngestError::format(
                ctx.shown,
                None,
                format!("{what} is given by name \"{n}\", but the file has no header row: give its 1-based position"),
            )),
        },
    }
}

/// The sensor columns of a table: every column is the time, a sensor or ignored.
fn sensor_columns(
    ctx: &FileContext<'_>,
    t: &TextTable,
    time_field: Option<usize>,
    first_data: &[u8],
) -> Result<Vec<Col>, IngestError> {
    let mut cols = if ctx.spec.columns.is_empty() {
        columns_by_header(ctx, t, time_field)?
    } else {
        let cols = mapped_columns(ctx, t, time_field, first_data)?;
        check_every_column_used(ctx, t, time_field, &cols)?;
        cols
    };
    if cols.is_empty() {
        return Err(IngestError::format(
            ctx.shown,
            None,
            "no sensor columns in this file".into(),
        ));
    }
    cols.sort_by_key(|c| c.field);
    Ok(cols)
}

/// Without [run.file.columns]: every header name but the time and the ignored ones is a
/// sensor id of the manifest.
fn columns_by_header(
    ctx: &FileContext<'_>,
    t: &TextTable,
    time_field: Option<usize>,
) -> Result<Vec<Col>, IngestError> {
    let m = ctx.manifest;
    let Some(h) = &t.header else {
        return Err(IngestError::format(
            ctx.shown,
            None,
            "no header row and no [run.file.columns]: give each sensor's 1-based column".into(),
        ));
    };
    let mut cols = Vec::new();
    for (j, name) in h.iter().enumerate() {
        if Some(j) == time_field || ctx.spec.ignore_columns.iter().any(|c| c == name) {
            continue;
        }
        let Some(slot) = m.sensors.iter().position(|s| &s.id == name) else {
            return Err(IngestError::format(
                ctx.shown,
                Some(t.header_line),
                format!(
                    "column \"{name}\" is not a sensor in the manifest (map it in [run.file.columns] or list it in ignore_columns)"
                ),
            ));
        };
        cols.push(Col::for_sensor(m, slot, j));
    }
    Ok(cols)
}

/// With [run.file.columns]: each mapped sensor's column, none of them the time column and no
/// column mapped twice.
fn mapped_columns(
    ctx: &FileContext<'_>,
    t: &TextTable,
    time_field: Option<usize>,
    first_data: &[u8],
) -> Result<Vec<Col>, IngestError> {
    let m = ctx.manifest;
    let mut cols: Vec<Col> = Vec::new();
    for (sid, c) in &ctx.spec.columns {
        let slot = m
            .sensors
            .iter()
            .position(|s| &s.id == sid)
            .expect("validated");
        let field = field_of(
            ctx,
            t,
            &format!("the column of sensor \"{sid}\""),
            c,
            first_data,
        )?;
        if Some(field) == time_field {
            return Err(IngestError::format(
                ctx.shown,
                None,
                format!("sensor \"{sid}\" is mapped to the time column ({c})"),
            ));
        }
        if let Some(other) = cols.iter().find(|x| x.field == field) {
            return Err(IngestError::format(
                ctx.shown,
                None,
                format!(
                    "sensors \"{}\" and \"{sid}\" are both mapped to column {}",
                    m.sensors[other.slot].id,
                    field + 1
                ),
            ));
        }
        cols.push(Col::for_sensor(m, slot, field));
    }
    Ok(cols)
}

/// Every column of a mapped table is the time, a sensor or listed in ignore_columns (by name,
/// or by position as text).
fn check_every_column_used(
    ctx: &FileContext<'_>,
    t: &TextTable,
    time_field: Option<usize>,
    cols: &[Col],
) -> Result<(), IngestError> {
    for j in 0..t.nfields {
        let name = t.header.as_ref().and_then(|h| h.get(j)).cloned();
        let ignored = ctx
            .spec
            .ignore_columns
            .iter()
            .any(|c| Some(c) == name.as_ref() || c.parse::<usize>().ok() == Some(j + 1));
        if Some(j) != time_field && !ignored && !cols.iter().any(|c| c.field == j) {
            return Err(IngestError::format(
                ctx.shown,
                Some(if t.header.is_some() { t.header_line } else { t.data_line }),
                format!(
                    "column {}{} is neither the time nor a sensor: map it in [run.file.columns] or list it in ignore_columns (by name{})",
                    j + 1,
                    name.as_ref().map(|n| format!(" (\"{n}\")")).unwrap_or_default(),
                    if t.header.is_some() { "" } else { ", or its position as text: \"4\"" }
                ),
            ));
        }
    }
    Ok(())
}

/// The first data row that is neither blank nor a comment (for the hints of messages).
fn first_data_line(
    ctx: &FileContext<'_>,
    text: Text<'_>,
    t: &TextTable,
) -> Result<Vec<u8>, IngestError> {
    let mut lines = lines_of(ctx, text, t.data_start, t.data_line)?;
    while let Some((_, l)) = next_line(ctx, &mut lines)? {
        if !t.layout.is_comment(l) && !crate::campaign::time::trim_ascii(l).is_empty() {
            return Ok(l.to_vec());
        }
    }
    Ok(Vec::new())
}

/// How the rows' times are found: the time field, or (LVM) absolute seconds or X0 + i·Δx.
fn time_source(ctx: &FileContext<'_>, t: &TextTable, time_field: Option<usize>) -> TimeSource {
    match (time_field, t.facts.get("lvm.absolute_origin_ns")) {
        (Some(f), Some(o)) => TimeSource::Seconds {
            field: f,
            origin_ns: o.parse().unwrap_or(0),
        },
        (Some(f), None) => TimeSource::Field(f),
        (None, _) => TimeSource::Step {
            origin_ns: ctx.run_start_ns as i128
                + t.facts
                    .get("lvm.x0_ns")
                    .and_then(|v| v.parse::<i128>().ok())
                    .unwrap_or(0),
            step_ns: t
                .facts
                .get("lvm.delta_x_ns")
                .and_then(|v| v.parse().ok())
                .unwrap_or(0.0),
        },
    }
}

/// The table's units, columns and time column, as facts.
fn note_columns(t: &mut TextTable, cols: &[Col], time_field: Option<usize>) {
    if let (Some(h), Some(u)) = (&t.header, &t.units) {
        for c in cols {
            if let (Some(n), Some(unit)) = (h.get(c.field), u.get(c.field)) {
                t.facts.insert(format!("units.{n}"), unit.clone());
            }
        }
    } else if let Some(u) = &t.units {
        for c in cols {
            if let Some(unit) = u.get(c.field) {
                t.facts
                    .insert(format!("units.column{}", c.field + 1), unit.clone());
            }
        }
    }
    if let Some(h) = &t.header {
        t.facts.insert("columns".into(), h.join(","));
    }
    t.facts.insert(
        "time_column".into(),
        match (&t.time, time_field) {
            (Some(c), Some(f)) => format!("{c} (field {})", f + 1),
            _ => "none: X0 + i·Delta_X".into(),
        },
    );
}

/// Reads the data rows of a located table from `text` into sinks made by `sink` (one per
/// sensor column); for a file, also its `(size, CRC-32)`.
pub(crate) fn read_table_rows<S: SampleSink>(
    ctx: &FileContext<'_>,
    text: Text<'_>,
    mut t: TextTable,
    sink: &mut Sinks<'_, S>,
) -> Result<Parsed<S>, IngestError> {
    let first = first_data_line(ctx, text, &t)?;
    let time_field = match &t.time {
        Some(c) => Some(field_of(ctx, &t, "the time column", c, &first)?),
        None => None,
    };
    let source = time_source(ctx, &t, time_field);
    let cols = sensor_columns(ctx, &t, time_field, &first)?;
    note_columns(&mut t, &cols, time_field);
    let tp = TimeParser {
        format: ctx.spec.time_format(),
        run_start_ns: ctx.run_start_ns as i128,
        offset: ctx.utc_offset,
    };
    let mut sinks = cols
        .iter()
        .map(|c| sink(c))
        .collect::<Result<Vec<S>, _>>()?;
    let (rows, file) = row_loop(ctx, text, &t, &source, &tp, &cols, &mut sinks)?;
    t.facts.insert("rows".into(), rows.to_string());
    let data = super::table::WideData {
        series: cols.iter().map(|c| c.slot).zip(sinks).collect(),
        rows,
        facts: t.facts,
    };
    Ok((data, file))
}

fn row_error(ctx: &FileContext<'_>, line: u64, message: String) -> IngestError {
    IngestError::format(ctx.shown, Some(line), message)
}

#[allow(clippy::too_many_arguments)]
fn row_time(
    ctx: &FileContext<'_>,
    t: &TextTable,
    source: &TimeSource,
    tp: &TimeParser,
    l: &[u8],
    fields: &[(usize, usize)],
    row: u64,
    n: u64,
) -> Result<i128, IngestError> {
    let mut buf = [0u8; 64];
    let parse_err = |c: &[u8]| {
        let comment = if !c.is_empty()
            && !c[0].is_ascii_digit()
            && !matches!(c[0], b'-' | b'+' | b'.')
            && t.layout.comment.is_none()
        {
            format!(
                " (a comment line? declare comment_prefix = \"{}\")",
                show(&c[..1])
            )
        } else {
            String::new()
        };
        row_error(
            ctx,
            n,
            format!(
                "time column: expected {}; found \"{}\"{comment}",
                tp.expected(),
                show(c)
            ),
        )
    };
    match *source {
        TimeSource::Field(f) => {
            let c = cell(l, fields[f]);
            tp.parse(number_cell(c, t.layout.decimal_comma, &mut buf))
                .ok_or_else(|| parse_err(c))
        }
        TimeSource::Seconds { field, origin_ns } => {
            let c = cell(l, fields[field]);
            let s = crate::campaign::time::parse_decimal_time(
                number_cell(c, t.layout.decimal_comma, &mut buf),
                9,
            )
            .ok_or_else(|| parse_err(c))?;
            Ok(origin_ns + s as i128)
        }
        TimeSource::Step { origin_ns, step_ns } => {
            Ok(origin_ns + (row as f64 * step_ns).round() as i128)
        }
    }
}

/// The error for a row of `found` fields where the table has `t.nfields`, with a hint at the
/// likely cause (a decimal comma, another delimiter, a comment line).
fn ragged(ctx: &FileContext<'_>, t: &TextTable, l: &[u8], n: u64, found: usize) -> IngestError {
    let hint = match t.layout.delim {
        Delim::Byte(d) => {
            let h = decimal_comma_hint(t.layout.delim == Delim::Byte(b','), l, t.nfields, found);
            if h.is_empty() {
                delimiter_hint(l, d, found)
            } else {
                h.to_string()
            }
        }
        Delim::Blanks => String::new(),
    };
    let comment = if t.layout.comment.is_none()
        && crate::campaign::time::trim_ascii(l)
            .first()
            .is_some_and(|b| matches!(b, b'#' | b'%' | b';' | b'/'))
    {
        format!(
            " (a comment line? declare comment_prefix = \"{}\")",
            show(&crate::campaign::time::trim_ascii(l)[..1])
        )
    } else {
        String::new()
    };
    row_error(
        ctx,
        n,
        format!(
            "expected {} fields as in {} {}; found {}{hint}{comment}",
            t.nfields,
            if t.header.is_some() {
                "the header, line"
            } else {
                "the first data row, line"
            },
            if t.header.is_some() {
                t.header_line
            } else {
                t.data_line
            },
            found
        ),
    )
}

/// The rows of a table into `out` (one sink per column of `cols`); returns the rows read
/// and, for a file, its `(size, CRC-32)`.
fn row_loop<S: SampleSink>(
    ctx: &FileContext<'_>,
    text: Text<'_>,
    t: &TextTable,
    source: &TimeSource,
    tp: &TimeParser,
    cols: &[Col],
    out: &mut [S],
) -> Result<(u64, Option<(u64, u32)>), IngestError> {
    let mut fields: Vec<(usize, usize)> = Vec::with_capacity(t.nfields + 2);
    let mut prev: Option<(i128, u64)> = None;
    let mut rows = 0u64;
    let mut lines = lines_of(ctx, text, t.data_start, t.data_line)?;
    while let Some((n, l)) = next_line(ctx, &mut lines)? {
        if t.layout.is_comment(l) {
            continue;
        }
        let trimmed = crate::campaign::time::trim_ascii(l);
        if trimmed.is_empty() {
            continue;
        }
        if t.stop.is_some_and(|m| trimmed.starts_with(m)) {
            return Err(row_error(ctx, n, format!("unexpected \"{}\"", show(l))));
        }
        t.layout.split(l, &mut fields);
        if fields.len() == t.nfields + 1
            && (t.optional_last || cell(l, fields[t.nfields]).is_empty())
        {
            fields.pop(); // trailing delimiter, or a comment cell
        }
        if fields.len() != t.nfields {
            return Err(ragged(ctx, t, l, n, fields.len()));
        }
        let time = row_time(ctx, t, source, tp, l, &fields, rows, n)?;
        if let Some((pt, pline)) = prev {
            if time <= pt {
                return Err(row_error(
                    ctx,
                    n,
                    format!(
                        "time is not increasing: {} the previous sample (line {pline})",
                        if time == pt { "equal to" } else { "before" }
                    ),
                ));
            }
        }
        if !(0..=u64::MAX as i128).contains(&time) {
            return Err(row_error(ctx, n, "time is before 1970".into()));
        }
        prev = Some((time, n));
        row_values(ctx, t, cols, l, &fields, n, (time as u64, rows as u32), out)?;
        rows += 1;
    }
    let file = lines.finish().map_err(|source| IngestError::Io {
        path: ctx.shown.to_string(),
        source,
    })?;
    Ok((rows, file))
}

/// The values of one row (line `n`, its field ranges `fields`) at `(time, sequence)`, one
/// into each sink.
#[allow(clippy::too_many_arguments)]
#[inline]
fn row_values<S: SampleSink>(
    ctx: &FileContext<'_>,
    t: &TextTable,
    cols: &[Col],
    l: &[u8],
    fields: &[(usize, usize)],
    n: u64,
    (time, seq): (u64, u32),
    out: &mut [S],
) -> Result<(), IngestError> {
    let mut buf = [0u8; 64];
    for (k, c) in cols.iter().enumerate() {
        let raw = cell(l, fields[c.field]);
        let v = number_cell(raw, t.layout.decimal_comma, &mut buf);
        let (x, f) = super::table::parse_value(v).map_err(|_| {
            let name = t
                .header
                .as_ref()
                .and_then(|h| h.get(c.field))
                .map(|h| format!("\"{h}\""))
                .unwrap_or_else(|| format!("{}", c.field + 1));
            let comma = if !t.layout.decimal_comma && raw.contains(&b',') {
                " (a decimal comma? declare decimal = \",\")"
            } else {
                ""
            };
            row_error(
                ctx,
                n,
                format!(
                    "column {name}: expected a number, NAN or INF; found \"{}\"{comma}",
                    show(raw)
                ),
            )
        })?;
        let (x, f) = c.calibrate(x, f);
        out[k]
            .push_sample(time, x, f, seq)
            .map_err(|source| IngestError::Scratch {
                path: ctx.shown.to_string(),
                source,
            })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blanks_collapse_and_bytes_do_not() {
        let l = Layout {
            delim: Delim::Blanks,
            decimal_comma: false,
            comment: None,
        };
        let mut f = Vec::new();
        let line = b"  0.000  1.5\t 2.5  ";
        l.split(line, &mut f);
        let cells: Vec<&[u8]> = f.iter().map(|&r| cell(line, r)).collect();
        assert_eq!(cells, vec![&b"0.000"[..], b"1.5", b"2.5"]);
        let l = Layout {
            delim: Delim::Byte(b';'),
            decimal_comma: true,
            comment: None,
        };
        let line = b"0,5;;\"3,25\"";
        l.split(line, &mut f);
        assert_eq!(f.len(), 3);
        let mut buf = [0u8; 64];
        assert_eq!(number_cell(cell(line, f[2]), true, &mut buf), b"3.25");
    }
}
