//! HBM catman ASCII exports: optional metadata lines (file, date, sample rate, …), a row of
//! channel names, a row of units, then one row per sample, tab- or semicolon-separated,
//! with a decimal point or comma. catman writes the time channel first (`Time  1 -
//! default sample rate`), so the default time column is column 1, in seconds after the
//! run's start.
//!
//! The header is found from the data: the first line whose every field is a number starts
//! the data; the line before it is the units row and the one before that the channel names
//! (a single header line is taken as the names). Metadata lines above are kept as facts.
//! The rows are read by [`super::delimited`]. This module knows the catman layout; it must
//! not know the MCAP layout or any physics.

use super::delimited::{cell, lines_of, next_line, Delim, Layout, Text, TextTable};
use super::table::{FileContext, FileData, Parsed, SampleSink, Sinks};
use super::IngestError;
use std::collections::BTreeMap;

/// Lines of header looked through for the start of the data.
const MAX_HEADER_LINES: usize = 200;

fn is_number(c: &[u8], comma: bool) -> bool {
    let s = String::from_utf8_lossy(c);
    let s = if comma {
        s.replace(',', ".")
    } else {
        s.into_owned()
    };
    s.trim().parse::<f64>().is_ok()
}

/// Reads a catman ASCII export.
pub fn read_catman(ctx: &FileContext<'_>, bytes: &[u8]) -> Result<FileData, IngestError> {
    let mut sink = super::table::memory_sink(ctx.manifest);
    Ok(read_catman_from(ctx, Text::Bytes(bytes), &mut sink)?
        .0
        .into())
}

/// The first lines looked through for the start of the data: `(line, text, byte offset)`.
type Head = Vec<(u64, Vec<u8>, u64)>;

fn head_lines(ctx: &FileContext<'_>, text: Text<'_>) -> Result<Head, IngestError> {
    let mut it = lines_of(ctx, text, 0, 1)?;
    let mut v = Vec::new();
    while v.len() < MAX_HEADER_LINES {
        let at = it.offset();
        match next_line(ctx, &mut it)? {
            Some((n, l)) => v.push((n, l.to_vec(), at)),
            None => break,
        }
    }
    Ok(v)
}

/// The first line of numbers (at least two) among `head`: its index; sets the layout's
/// decimal separator from it (unless declared).
fn data_row(ctx: &FileContext<'_>, head: &Head, layout: &mut Layout) -> Option<usize> {
    let mut f = Vec::new();
    for (k, (_, l, _)) in head.iter().enumerate() {
        if crate::campaign::time::trim_ascii(l).is_empty() {
            continue;
        }
        layout.split(l, &mut f);
        let comma = ctx
            .spec
            .decimal
            .map(|d| d == ',')
            .unwrap_or_else(|| l.contains(&b','));
        let cells: Vec<&[u8]> = f
            .iter()
            .map(|&r| cell(l, r))
            .filter(|c| !c.is_empty())
            .collect();
        if cells.len() >= 2 && cells.iter().all(|c| is_number(c, comma)) {
            layout.decimal_comma = comma;
            return Some(k);
        }
    }
    None
}

/// A catman ASCII export from `text` into sinks made by `sink`; for a file, also its
/// `(size, CRC-32)`.
pub(crate) fn read_catman_from<S: SampleSink>(
    ctx: &FileContext<'_>,
    text: Text<'_>,
    sink: &mut Sinks<'_, S>,
) -> Result<Parsed<S>, IngestError> {
    let mut facts = BTreeMap::new();
    facts.insert("format".to_string(), "catman".to_string());
    let head = head_lines(ctx, text)?;
    let tabs = head.iter().any(|(_, l, _)| l.contains(&b'\t'));
    let sep = if tabs { b'\t' } else { b';' };
    let mut layout = Layout {
        delim: Delim::Byte(sep),
        decimal_comma: ctx.spec.decimal == Some(','),
        comment: None,
    };
    let Some(d) = data_row(ctx, &head, &mut layout) else {
        return Err(IngestError::format(ctx.shown, None, format!(
            "no data rows (a line of numbers separated by '{}') in the first {} lines: is this a catman ASCII export?",
            (sep as char).escape_default(), head.len().min(MAX_HEADER_LINES)
        )));
    };
    let prev: Vec<usize> = (0..d)
        .rev()
        .filter(|&k| !crate::campaign::time::trim_ascii(&head[k].1).is_empty())
        .take(2)
        .collect();
    let mut f = Vec::new();
    let row = |k: usize, f: &mut Vec<(usize, usize)>| -> Vec<String> {
        layout.split(&head[k].1, f);
        f.iter()
            .map(|&r| String::from_utf8_lossy(cell(&head[k].1, r)).into_owned())
            .collect()
    };
    let (names_k, units) = match prev.as_slice() {
        [u, n, ..] => (*n, Some(row(*u, &mut f))),
        [n] => (*n, None),
        [] => {
            return Err(IngestError::format(
                ctx.shown,
                Some(head[d].0),
                "no channel-name row before the first data row".into(),
            ))
        }
    };
    let mut header = row(names_k, &mut f);
    while header.len() > 1 && header.last().is_some_and(|h| h.is_empty()) {
        header.pop();
    }
    for (n, l, _) in head.iter().take(names_k) {
        let t = String::from_utf8_lossy(l).trim().to_string();
        if !t.is_empty() && facts.len() < 40 {
            facts.insert(format!("catman.line{n}"), t.replace('\t', " "));
        }
    }
    let nfields = header.len();
    let table = TextTable {
        layout,
        header: Some(header),
        header_line: head[names_k].0,
        units,
        data_start: head[d].2,
        data_line: head[d].0,
        nfields,
        time: Some(ctx.spec.time_column_ref()),
        optional_last: false,
        stop: None,
        facts,
    };
    drop(head);
    super::delimited::read_table_rows(ctx, text, table, sink)
}
