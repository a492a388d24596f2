//! NI LabVIEW Measurement files (`.lvm`, text): the file header (`LabVIEW Measurement`,
//! `Separator`, `Decimal_Separator`, `X_Columns`, `Time_Pref`, `Date`, `Time`, ended by
//! `***End_of_Header***`), one segment header (`Channels`, `Samples`, `X0`, `Delta_X`, …,
//! ended the same way), the column-name row (`X_Value`, channels, `Comment`) and the data.
//!
//! With `X_Columns = One` the time is the `X_Value` column (seconds after the run's start, or,
//! with `Time_Pref = Absolute` and an X0 past 1904 + 30 years, seconds since LabVIEW's
//! 1904-01-01 UTC epoch); with `X_Columns = No` it is X0 + i·Delta_X. Several X columns
//! (`Multi`) and files with more than one segment are refused with a message saying so.
//! The data rows are read by [`super::delimited`]. This module knows the LVM header; it must
//! not know the MCAP layout or any physics.

use super::delimited::{cell, lines_of, next_line, Delim, Layout, LineReader, Text, TextTable};
use super::table::{FileContext, FileData, Parsed, SampleSink, Sinks};
use super::IngestError;
use std::collections::BTreeMap;

/// Seconds from LabVIEW's epoch (1904-01-01 UTC) to the Unix epoch.
const LABVIEW_EPOCH_S: i128 = 2_082_844_800;

const END: &[u8] = b"***End_of_Header***";

struct Header {
    sep: u8,
    decimal_comma: bool,
    x_columns: String,
    absolute: bool,
    x0: f64,
    delta_x: f64,
}

fn key_value(l: &[u8], sep: u8) -> (String, Vec<String>) {
    let mut it = l
        .split(|&b| b == sep)
        .map(|c| String::from_utf8_lossy(c).trim().to_string());
    let k = it.next().unwrap_or_default();
    (k, it.filter(|v| !v.is_empty()).collect())
}

fn err(ctx: &FileContext<'_>, line: u64, m: String) -> IngestError {
    IngestError::format(ctx.shown, Some(line), m)
}

/// Reads the file and segment headers; returns them with the lines reader positioned at
/// the column-name row.
fn headers<'a>(
    ctx: &FileContext<'_>,
    text: Text<'a>,
    facts: &mut BTreeMap<String, String>,
) -> Result<(Header, LineReader<'a>), IngestError> {
    let mut lines = lines_of(ctx, text, 0, 1)?;
    let first = next_line(ctx, &mut lines)?.map(|(_, l)| l).unwrap_or(b"");
    if !first.starts_with(b"LabVIEW Measurement") {
        return Err(err(
            ctx,
            1,
            format!(
                "expected an LVM file (first line \"LabVIEW Measurement\"); found \"{}\"",
                super::hints::show(first)
            ),
        ));
    }
    let mut h = Header {
        sep: b'\t',
        decimal_comma: false,
        x_columns: "One".into(),
        absolute: false,
        x0: 0.0,
        delta_x: 0.0,
    };
    let mut ends = 0;
    let mut last_line = 1;
    while let Some((n, l)) = next_line(ctx, &mut lines)? {
        last_line = n;
        let t = crate::campaign::time::trim_ascii(l);
        if t.starts_with(END) {
            ends += 1;
            if ends == 2 {
                break;
            }
            continue;
        }
        if t.is_empty() {
            continue;
        }
        header_line(ctx, &mut h, ends, n, t, facts)?;
    }
    if ends < 2 {
        return Err(err(ctx, last_line, format!(
            "truncated LVM header: expected a file header and a segment header, each ended by {}; found {ends}",
            String::from_utf8_lossy(END)
        )));
    }
    Ok((h, lines))
}

/// One `key<sep>value…` line `t` (line `n`) of the file header (`ends` = 0) or the segment
/// header (1).
fn header_line(
    ctx: &FileContext<'_>,
    h: &mut Header,
    ends: u32,
    n: u64,
    t: &[u8],
    facts: &mut BTreeMap<String, String>,
) -> Result<(), IngestError> {
    // The Separator line is written with the separator it names.
    if t.starts_with(b"Separator") {
        h.sep = if t.contains(&b'\t') { b'\t' } else { b',' };
    }
    let (k, v) = key_value(t, h.sep);
    let v0 = v.first().cloned().unwrap_or_default();
    match (ends, k.as_str()) {
        (0, "Decimal_Separator") => h.decimal_comma = v0 == ",",
        (0, "X_Columns") => h.x_columns = v0.clone(),
        (0, "Time_Pref") => h.absolute = v0.eq_ignore_ascii_case("absolute"),
        (1, "X0") => {
            h.x0 = parse_num(&v0, h.decimal_comma)
                .ok_or_else(|| err(ctx, n, format!("X0: expected a number; found \"{v0}\"")))?
        }
        (1, "Delta_X") => {
            h.delta_x = parse_num(&v0, h.decimal_comma).ok_or_else(|| {
                err(
                    ctx,
                    n,
                    format!("Delta_X: expected a number; found \"{v0}\""),
                )
            })?
        }
        _ => {}
    }
    if !k.is_empty() && facts.len() < 40 {
        let scope = if ends == 0 { "lvm" } else { "lvm.segment" };
        facts.insert(format!("{scope}.{k}"), v.join(" "));
    }
    Ok(())
}

fn parse_num(s: &str, comma: bool) -> Option<f64> {
    let s = if comma {
        s.replace(',', ".")
    } else {
        s.to_string()
    };
    s.trim().parse().ok().filter(|v: &f64| v.is_finite())
}

/// Reads an LVM file.
pub fn read_lvm(ctx: &FileContext<'_>, bytes: &[u8]) -> Result<FileData, IngestError> {
    let mut sink = super::table::memory_sink(ctx.manifest);
    Ok(read_lvm_from(ctx, Text::Bytes(bytes), &mut sink)?.0.into())
}

/// The column-name row after the headers (blank lines skipped): its line and names, the
/// `Comment` column (or an empty last name) left out, and whether one was.
fn names_row(
    ctx: &FileContext<'_>,
    layout: &Layout,
    lines: &mut LineReader<'_>,
) -> Result<(u64, Vec<String>, bool), IngestError> {
    let (names_line, names) = loop {
        match next_line(ctx, lines)? {
            Some((_, l)) if crate::campaign::time::trim_ascii(l).is_empty() => continue,
            Some((n, l)) => break (n, l),
            None => {
                return Err(IngestError::format(
                    ctx.shown,
                    None,
                    "no column-name row after the LVM headers".into(),
                ))
            }
        }
    };
    let mut f = Vec::new();
    layout.split(names, &mut f);
    let mut header: Vec<String> = f
        .iter()
        .map(|&r| String::from_utf8_lossy(cell(names, r)).into_owned())
        .collect();
    let optional_last = header.last().is_some_and(|x| x == "Comment");
    if optional_last || header.last().is_some_and(|x| x.is_empty()) {
        header.pop();
    }
    Ok((names_line, header, optional_last))
}

/// The time column by `X_Columns`: the `X_Value` column (`One`), or none (`No`: X0 + i·Δx,
/// noted in `facts`); other layouts are refused.
fn time_column(
    ctx: &FileContext<'_>,
    h: &Header,
    names_line: u64,
    facts: &mut BTreeMap<String, String>,
) -> Result<Option<crate::campaign::ColumnRef>, IngestError> {
    let time = match h.x_columns.as_str() {
        "One" => Some(ctx.spec.time_column_ref()),
        "No" => {
            if !(h.delta_x > 0.0) {
                return Err(err(ctx, names_line, format!("X_Columns = No needs a positive Delta_X in the segment header; found {}", h.delta_x)));
            }
            if matches!(ctx.spec.time_column, Some(_)) {
                return Err(err(ctx, names_line, "this LVM file has no X column (X_Columns = No): its time is X0 + i·Delta_X; expected no time_column".into()));
            }
            let x0_ns = if h.absolute && h.x0 > 9.5e8 {
                (h.x0 * 1e9) as i128 - LABVIEW_EPOCH_S * 1_000_000_000 - ctx.run_start_ns as i128
            } else {
                (h.x0 * 1e9) as i128
            };
            facts.insert("lvm.x0_ns".into(), x0_ns.to_string());
            facts.insert("lvm.delta_x_ns".into(), format!("{}", h.delta_x * 1e9));
            None
        }
        other => {
            return Err(err(ctx, names_line, format!(
                "X_Columns = {other}: only files with one X column (One) or none (No) are read; export with a single time column"
            )))
        }
    };
    // Absolute X values: seconds since 1904.
    if time.is_some() && h.absolute && h.x0 > 9.5e8 {
        facts.insert(
            "lvm.absolute_origin_ns".into(),
            (-LABVIEW_EPOCH_S * 1_000_000_000).to_string(),
        );
    }
    Ok(time)
}

/// An LVM file from `text` into sinks made by `sink`; for a file, also its `(size, CRC-32)`.
pub(crate) fn read_lvm_from<S: SampleSink>(
    ctx: &FileContext<'_>,
    text: Text<'_>,
    sink: &mut Sinks<'_, S>,
) -> Result<Parsed<S>, IngestError> {
    let mut facts = BTreeMap::new();
    facts.insert("format".to_string(), "lvm".to_string());
    let (h, mut lines) = headers(ctx, text, &mut facts)?;
    let layout = Layout {
        delim: Delim::Byte(h.sep),
        decimal_comma: ctx
            .spec
            .decimal
            .map(|d| d == ',')
            .unwrap_or(h.decimal_comma),
        comment: None,
    };
    let (names_line, header, optional_last) = names_row(ctx, &layout, &mut lines)?;
    let time = time_column(ctx, &h, names_line, &mut facts)?;
    let data_start = lines.offset();
    drop(lines);
    let nfields = header.len();
    let table = TextTable {
        layout,
        header: Some(header),
        header_line: names_line,
        units: None,
        data_start,
        data_line: names_line + 1,
        nfields,
        time,
        optional_last,
        stop: Some(END),
        facts,
    };
    // A second segment would be read as data: a header line where a row is expected is an
    // error, and any error of the data is reported as the second segment when there is one
    // (the data are read once, not searched first).
    super::delimited::read_table_rows(ctx, text, table, sink).map_err(|e| {
        match second_segment(ctx, text, data_start, names_line + 1) {
            Ok(Some(n)) => err(ctx, n, "a second LVM segment: files with one segment are read; export each segment to its own file".into()),
            Ok(None) => e,
            Err(io) => io,
        }
    })
}

/// The line of the first `***End_of_Header***` at or after byte `start` (line `line`).
fn second_segment(
    ctx: &FileContext<'_>,
    text: Text<'_>,
    start: u64,
    line: u64,
) -> Result<Option<u64>, IngestError> {
    let mut lines = lines_of(ctx, text, start, line)?;
    while let Some((n, l)) = next_line(ctx, &mut lines)? {
        if crate::campaign::time::trim_ascii(l).starts_with(END) {
            return Ok(Some(n));
        }
    }
    Ok(None)
}
