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

use super::delimited::{cell, Delim, Layout, Lines, TextTable};
use super::table::{FileContext, FileData};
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
    let mut facts = BTreeMap::new();
    facts.insert("format".to_string(), "catman".to_string());
    let head: Vec<(u64, &[u8], usize)> = {
        let mut it = Lines::new(bytes, 0, 1);
        let mut v = Vec::new();
        while v.len() < MAX_HEADER_LINES {
            let at = it.offset();
            match it.next() {
                Some((n, l)) => v.push((n, l, at)),
                None => break,
            }
        }
        v
    };
    let tabs = head.iter().any(|(_, l, _)| l.contains(&b'\t'));
    let sep = if tabs { b'\t' } else { b';' };
    let mut layout = Layout {
        delim: Delim::Byte(sep),
        decimal_comma: ctx.spec.decimal == Some(','),
        comment: None,
    };
    let mut f = Vec::new();
    let mut data_at = None;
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
            data_at = Some(k);
            break;
        }
    }
    let Some(d) = data_at else {
        return Err(IngestError::format(ctx.shown, None, format!(
            "no data rows (a line of numbers separated by '{}') in the first {} lines: is this a catman ASCII export?",
            (sep as char).escape_default(), head.len().min(MAX_HEADER_LINES)
        )));
    };
    let prev: Vec<usize> = (0..d)
        .rev()
        .filter(|&k| !crate::campaign::time::trim_ascii(head[k].1).is_empty())
        .take(2)
        .collect();
    let row = |k: usize, f: &mut Vec<(usize, usize)>| -> Vec<String> {
        layout.split(head[k].1, f);
        f.iter()
            .map(|&r| String::from_utf8_lossy(cell(head[k].1, r)).into_owned())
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
        facts,
    };
    super::delimited::read_table_rows(ctx, bytes, table)
}
