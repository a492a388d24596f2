//! Campbell Scientific TOB1 (table-oriented binary, as LoggerNet writes it): five ASCII
//! header lines — file type (`"TOB1"`, station, logger, serial, OS, program, signature,
//! table), field names, units, processing, data types — each a line of quoted,
//! comma-separated cells ended by CR LF, then fixed-size binary records, one per row, with
//! no separators. Types: `ULONG`, `LONG` (4-byte integers), `IEEE4`/`IEEE4L` (4-byte IEEE
//! float, least significant byte first), `IEEE4B` (most significant first), `IEEE8`/`IEEE8L`/
//! `IEEE8B`, `FP2` (Campbell's 2-byte float, most significant byte first: sign, a 2-bit
//! negative decimal exponent, a 13-bit mantissa; 0x1FFF +INF, 0x9FFF −INF, 0x9FFE NAN),
//! `UINT2`/`INT2`, `BOOL` (1 byte), `BOOL2`, `BOOL4`, `SecNano`/`NSec` (4-byte seconds and
//! 4-byte nanoseconds) and `ASCII(n)`. Integers are least significant byte first.
//!
//! Time is the `SECONDS` and `NANOSECONDS` fields (or one `SecNano`/`NSec` field), seconds
//! since 1990-01-01 00:00:00 in the logger's clock, which is local time: `utc_offset` turns
//! it into UTC. `RECORD` becomes the sample sequence. A wrong magic, a header cell count
//! that differs between lines, an unknown type, or a file whose data are not a whole number
//! of records is an error naming the byte offset. The file is read from disk in chunks of
//! whole records ([`read_tob1_streamed`]) or from its bytes ([`read_tob1`]), the same
//! decoder for both. This module knows the TOB1 layout; it must not know the MCAP layout or
//! any physics.

use super::table::{Col, FileContext, FileData, Parsed, SampleSink, Sinks, WideData};
use super::IngestError;
use crate::campaign::flags;
use std::collections::BTreeMap;

/// Seconds from 1990-01-01T00:00:00 to the Unix epoch.
pub const CAMPBELL_EPOCH_S: i64 = 631_152_000;

/// Longest header accepted (the five lines), bytes.
const MAX_HEADER_BYTES: usize = 1 << 20;

/// A field type and its size in bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    ULong,
    Long,
    Ieee4L,
    Ieee4B,
    Ieee8L,
    Ieee8B,
    Fp2,
    UInt2,
    Int2,
    Bool1,
    Bool2,
    Bool4,
    SecNano,
    Ascii(usize),
}

impl Ty {
    pub fn parse(s: &str) -> Option<Ty> {
        Some(match s {
            "ULONG" | "UINT4" => Ty::ULong,
            "LONG" | "INT4" => Ty::Long,
            "IEEE4" | "IEEE4L" => Ty::Ieee4L,
            "IEEE4B" => Ty::Ieee4B,
            "IEEE8" | "IEEE8L" => Ty::Ieee8L,
            "IEEE8B" => Ty::Ieee8B,
            "FP2" => Ty::Fp2,
            "UINT2" => Ty::UInt2,
            "INT2" => Ty::Int2,
            "BOOL" => Ty::Bool1,
            "BOOL2" => Ty::Bool2,
            "BOOL4" => Ty::Bool4,
            "SecNano" | "NSec" => Ty::SecNano,
            _ => {
                let n = s.strip_prefix("ASCII(")?.strip_suffix(')')?.parse().ok()?;
                if n == 0 || n > 65_536 {
                    return None;
                }
                Ty::Ascii(n)
            }
        })
    }

    pub fn size(self) -> usize {
        match self {
            Ty::ULong | Ty::Long | Ty::Ieee4L | Ty::Ieee4B | Ty::Bool4 => 4,
            Ty::Ieee8L | Ty::Ieee8B | Ty::SecNano => 8,
            Ty::Fp2 | Ty::UInt2 | Ty::Int2 | Ty::Bool2 => 2,
            Ty::Bool1 => 1,
            Ty::Ascii(n) => n,
        }
    }

    /// The field's numeric value (`None` for text).
    #[inline]
    pub fn value(self, b: &[u8]) -> Option<f64> {
        let a4 = |b: &[u8]| [b[0], b[1], b[2], b[3]];
        let a8 = |b: &[u8]| [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
        Some(match self {
            Ty::ULong => u32::from_le_bytes(a4(b)) as f64,
            Ty::Long => i32::from_le_bytes(a4(b)) as f64,
            Ty::Ieee4L => f32::from_le_bytes(a4(b)) as f64,
            Ty::Ieee4B => f32::from_be_bytes(a4(b)) as f64,
            Ty::Ieee8L => f64::from_le_bytes(a8(b)),
            Ty::Ieee8B => f64::from_be_bytes(a8(b)),
            Ty::Fp2 => fp2(u16::from_be_bytes([b[0], b[1]])),
            Ty::UInt2 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Ty::Int2 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Ty::Bool1 => (b[0] != 0) as u8 as f64,
            Ty::Bool2 => (b[0] | b[1] != 0) as u8 as f64,
            Ty::Bool4 => (b.iter().take(4).any(|&x| x != 0)) as u8 as f64,
            Ty::SecNano | Ty::Ascii(_) => return None,
        })
    }
}

/// Decodes Campbell's FP2.
pub fn fp2(w: u16) -> f64 {
    match w {
        0x1FFF => return f64::INFINITY,
        0x9FFF => return f64::NEG_INFINITY,
        0x9FFE => return f64::NAN,
        _ => {}
    }
    let sign = if w & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = ((w >> 13) & 0x3) as i32;
    let mant = (w & 0x1FFF) as f64;
    sign * mant / 10f64.powi(exp)
}

/// Encodes a value as FP2 (the nearest representable; for fixtures and tests).
pub fn to_fp2(v: f64) -> u16 {
    if v.is_nan() {
        return 0x9FFE;
    }
    let sign: u16 = if v < 0.0 { 0x8000 } else { 0 };
    let a = v.abs();
    for exp in (0..4u16).rev() {
        let m = (a * 10f64.powi(exp as i32)).round();
        if m <= 8191.0 {
            return sign | (exp << 13) | m as u16;
        }
    }
    sign | 0x1FFE
}

/// The five header lines: cells of each, and the byte offset where the data begin.
/// `bytes` is the file or its first [`MAX_HEADER_BYTES`] (or more) bytes; `total` the
/// file's size.
pub fn header(
    shown: &str,
    bytes: &[u8],
    total: u64,
) -> Result<(Vec<Vec<String>>, usize), IngestError> {
    let at =
        |off: usize, m: String| IngestError::format(shown, None, format!("byte offset {off}: {m}"));
    if !bytes.starts_with(b"\"TOB1\"") {
        let seen = String::from_utf8_lossy(&bytes[..bytes.len().min(8)])
            .escape_debug()
            .to_string();
        return Err(at(
            0,
            format!("expected a TOB1 file (it starts with \"TOB1\" in quotes); found \"{seen}\""),
        ));
    }
    let mut lines = Vec::new();
    let mut pos = 0;
    for k in 0..5 {
        let rest = &bytes[pos..bytes.len().min(MAX_HEADER_BYTES)];
        let Some(nl) = rest.iter().position(|&b| b == b'\n') else {
            return Err(at(total as usize, format!("truncated TOB1 header: {k} of its 5 lines (file type, names, units, processing, data types)")));
        };
        let mut l = &rest[..nl];
        if l.last() == Some(&b'\r') {
            l = &l[..l.len() - 1];
        }
        let cells = String::from_utf8_lossy(l)
            .split(',')
            .map(|c| c.trim().trim_matches('"').to_string())
            .collect::<Vec<_>>();
        lines.push((pos, cells));
        pos += nl + 1;
    }
    let n = lines[1].1.len();
    for (k, (off, cells)) in lines.iter().enumerate().skip(2) {
        if cells.len() != n {
            return Err(at(
                *off,
                format!(
                    "TOB1 header line {} has {} cells; the field-name line has {n}",
                    k + 1,
                    cells.len()
                ),
            ));
        }
    }
    Ok((lines.into_iter().map(|(_, c)| c).collect(), pos))
}

/// Where the time of a record is.
enum TimeAt {
    SecondsNanos(usize, Option<usize>),
    SecNano(usize),
}

fn u32_at(r: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([r[o], r[o + 1], r[o + 2], r[o + 3]])
}

/// The sensor fields of a TOB1 file: every field is the time, RECORD, a sensor or ignored.
fn sensor_fields(
    ctx: &FileContext<'_>,
    h: &[Vec<String>],
    types: &[Ty],
    time: &TimeAt,
    record: Option<usize>,
) -> Result<Vec<Col>, IngestError> {
    let m = ctx.manifest;
    let names = &h[1];
    let at = |off: usize, msg: String| {
        IngestError::format(ctx.shown, None, format!("byte offset {off}: {msg}"))
    };
    let mut cols: Vec<Col> = Vec::new();
    let is_time = |j: usize| match *time {
        TimeAt::SecondsNanos(s, ns) => j == s || Some(j) == ns,
        TimeAt::SecNano(f) => j == f,
    };
    for (j, name) in names.iter().enumerate() {
        if is_time(j) || Some(j) == record || ctx.spec.ignore_columns.iter().any(|c| c == name) {
            continue;
        }
        let slot = if ctx.spec.columns.is_empty() {
            m.sensors.iter().position(|s| &s.id == name)
        } else {
            ctx.spec
                .columns
                .iter()
                .find(|(_, c)| c.as_name() == Some(name))
                .and_then(|(sid, _)| m.sensors.iter().position(|s| &s.id == sid))
        };
        let Some(slot) = slot else {
            return Err(at(0, format!(
                "field \"{name}\" is not a sensor in the manifest (map it in [run.file.columns] or list it in ignore_columns)"
            )));
        };
        if matches!(types[j], Ty::Ascii(_) | Ty::SecNano) {
            return Err(at(
                0,
                format!(
                    "field \"{name}\" of sensor \"{}\" holds {}, not numbers",
                    m.sensors[slot].id, h[4][j]
                ),
            ));
        }
        cols.push(Col::for_sensor(m, slot, j));
    }
    for (sid, c) in &ctx.spec.columns {
        let name = c.as_name().unwrap_or_default();
        if !names.iter().any(|n| n == name) {
            return Err(at(
                0,
                format!(
                    "missing field \"{name}\" for sensor \"{sid}\"; found fields: {}",
                    names.join(", ")
                ),
            ));
        }
    }
    if cols.is_empty() {
        return Err(at(0, "no sensor fields in this file".into()));
    }
    Ok(cols)
}

/// The record layout of a TOB1 file.
struct Layout<'a> {
    size: usize,
    offsets: &'a [usize],
    types: &'a [Ty],
    time: &'a TimeAt,
    record: Option<usize>,
}

/// Decodes the records of `body` (record `first` of the file on, at byte `data_at + first ·
/// size`) into `out`; `prev` is the time of the record before.
#[allow(clippy::too_many_arguments)]
fn decode<S: SampleSink>(
    ctx: &FileContext<'_>,
    body: &[u8],
    data_at: usize,
    first: usize,
    prev: &mut Option<i128>,
    l: &Layout<'_>,
    cols: &[Col],
    out: &mut [S],
) -> Result<(), IngestError> {
    let at = |off: usize, msg: String| {
        IngestError::format(ctx.shown, None, format!("byte offset {off}: {msg}"))
    };
    let (size, offsets, types, record) = (l.size, l.offsets, l.types, l.record);
    let local_to_utc = ctx.utc_offset.0 as i128 * 1_000_000_000;
    for (i, r) in body.chunks_exact(size).enumerate() {
        let i = first + i;
        let off = data_at + i * size;
        let (s, ns) = match *l.time {
            TimeAt::SecondsNanos(s, ns) => (
                u32_at(r, offsets[s]),
                ns.map(|f| u32_at(r, offsets[f])).unwrap_or(0),
            ),
            TimeAt::SecNano(f) => (u32_at(r, offsets[f]), u32_at(r, offsets[f] + 4)),
        };
        if ns >= 1_000_000_000 {
            return Err(at(off, format!("record {}: nanoseconds {ns} ≥ 10⁹", i + 1)));
        }
        let t = (s as i128 + CAMPBELL_EPOCH_S as i128) * 1_000_000_000 + ns as i128 - local_to_utc;
        if let Some(p) = *prev {
            if t <= p {
                return Err(at(
                    off,
                    format!(
                        "record {}: time is not increasing ({} the previous record)",
                        i + 1,
                        if t == p { "equal to" } else { "before" }
                    ),
                ));
            }
        }
        *prev = Some(t);
        let seq = match record {
            Some(f) => types[f]
                .value(&r[offsets[f]..])
                .map(|v| v as u32)
                .unwrap_or(i as u32),
            None => i as u32,
        };
        for (k, c) in cols.iter().enumerate() {
            let raw = types[c.field]
                .value(&r[offsets[c.field]..])
                .unwrap_or(f64::NAN);
            let f = if raw.is_nan() {
                flags::NAN
            } else if raw.is_infinite() {
                flags::INF
            } else {
                0
            };
            let (v, f) = c.calibrate(raw, f);
            out[k]
                .push_sample(t.max(0) as u64, v, f, seq)
                .map_err(|source| IngestError::Scratch {
                    path: ctx.shown.to_string(),
                    source,
                })?;
        }
    }
    Ok(())
}

/// The field types and offsets of a record and its size, from header line 5.
fn record_layout(
    shown: &str,
    h: &[Vec<String>],
) -> Result<(Vec<Ty>, Vec<usize>, usize), IngestError> {
    let names = &h[1];
    let mut types = Vec::with_capacity(names.len());
    let mut offsets = Vec::with_capacity(names.len());
    let mut size = 0usize;
    for (j, t) in h[4].iter().enumerate() {
        let ty = Ty::parse(t).ok_or_else(|| {
            IngestError::format(
                shown,
                None,
                format!(
                    "byte offset 0: field \"{}\" has the unknown TOB1 type \"{t}\" (header line 5)",
                    names[j]
                ),
            )
        })?;
        types.push(ty);
        offsets.push(size);
        size += ty.size();
    }
    Ok((types, offsets, size))
}

/// The header's facts: station, logger, …, columns, types and record size.
fn header_facts(h: &[Vec<String>], size: usize) -> BTreeMap<String, String> {
    let mut facts = BTreeMap::new();
    facts.insert("format".to_string(), "tob1".to_string());
    for (i, key) in [
        "station",
        "logger",
        "serial",
        "os",
        "program",
        "signature",
        "table",
    ]
    .iter()
    .enumerate()
    {
        if let Some(v) = h[0].get(i + 1) {
            facts.insert(format!("tob1.{key}"), v.clone());
        }
    }
    facts.insert("columns".into(), h[1].join(","));
    facts.insert("tob1.types".into(), h[4].join(","));
    facts.insert("tob1.record_bytes".into(), size.to_string());
    facts
}

/// Where the time is: `SECONDS` (and `NANOSECONDS`) fields, or a `SecNano` field.
fn time_fields(shown: &str, names: &[String], types: &[Ty]) -> Result<TimeAt, IngestError> {
    let pos = |n: &str| names.iter().position(|x| x == n);
    Ok(match (pos("SECONDS"), pos("NANOSECONDS")) {
        (Some(s), ns) => TimeAt::SecondsNanos(s, ns),
        (None, _) => match types.iter().position(|&t| t == Ty::SecNano) {
            Some(f) => TimeAt::SecNano(f),
            None => return Err(IngestError::format(shown, None, format!(
                "byte offset 0: no time: expected SECONDS and NANOSECONDS fields or a SecNano field; found fields: {}",
                names.join(", ")
            ))),
        },
    })
}

/// Where the records of a TOB1 file begin (the byte after its five header lines) and how
/// many bytes each holds, from the file's first bytes: what reading a growing file by
/// whole records needs (a partial last record waits for the rest of its bytes).
pub fn record_span(shown: &str, bytes: &[u8]) -> Result<(usize, usize), IngestError> {
    let (h, data_at) = header(shown, bytes, bytes.len() as u64)?;
    let (_, _, size) = record_layout(shown, &h)?;
    if size == 0 {
        return Err(IngestError::format(
            shown,
            None,
            format!("byte offset {data_at}: records of zero bytes"),
        ));
    }
    Ok((data_at, size))
}

/// Reads a TOB1 file.
pub fn read_tob1(ctx: &FileContext<'_>, bytes: &[u8]) -> Result<FileData, IngestError> {
    let mut sink = super::table::memory_sink(ctx.manifest);
    Ok(read_tob1_bytes(ctx, bytes, &mut sink)?.into())
}

/// A TOB1 file held in memory into sinks made by `sink`.
pub(crate) fn read_tob1_bytes<S: SampleSink>(
    ctx: &FileContext<'_>,
    bytes: &[u8],
    sink: &mut Sinks<'_, S>,
) -> Result<WideData<S>, IngestError> {
    let mut r = bytes;
    read_records(ctx, &mut r, bytes.len() as u64, sink)
}

/// A TOB1 file read from `file` (of `total` bytes) in chunks of whole records, into sinks
/// made by `sink`; also returns its `(size, CRC-32)`. Same results and messages as
/// [`read_tob1`] on the file's bytes.
pub(crate) fn read_tob1_streamed<S: SampleSink>(
    ctx: &FileContext<'_>,
    file: std::fs::File,
    total: u64,
    sink: &mut Sinks<'_, S>,
) -> Result<Parsed<S>, IngestError> {
    use std::io::Read;
    let mut hashing = super::table::HashingReader::new(file);
    let w = read_records(ctx, &mut (&mut hashing).take(total), total, sink)?;
    Ok((w, Some(hashing.finish())))
}

/// Fills `buf` from `r` as far as it has bytes; returns how many it read.
fn read_up_to(r: &mut impl std::io::Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Bytes of records decoded at a time (whole records, at least one).
const CHUNK_BYTES: usize = 1 << 16;

/// Decodes the records: those already read (`pending`, from the file's byte `data_at`),
/// then the rest of the `body_len` bytes of records from `r`, a chunk of whole records at a
/// time. Returns the records decoded.
#[allow(clippy::too_many_arguments)]
fn decode_chunks<S: SampleSink>(
    ctx: &FileContext<'_>,
    r: &mut impl std::io::Read,
    mut pending: Vec<u8>,
    data_at: usize,
    body_len: usize,
    layout: &Layout<'_>,
    cols: &[Col],
    out: &mut [S],
) -> Result<usize, IngestError> {
    let size = layout.size;
    let io = |source| IngestError::Io {
        path: ctx.shown.to_string(),
        source,
    };
    let chunk = (CHUNK_BYTES / size).max(1) * size;
    pending.drain(..data_at);
    let (mut done, mut prev) = (0usize, None);
    let mut remaining = body_len - pending.len();
    loop {
        let whole = pending.len() / size * size;
        let first = done;
        decode(
            ctx,
            &pending[..whole],
            data_at,
            first,
            &mut prev,
            layout,
            cols,
            out,
        )?;
        done += whole / size;
        pending.drain(..whole);
        if remaining == 0 {
            break;
        }
        let want = remaining.min(chunk);
        let old = pending.len();
        pending.resize(old + want, 0);
        r.read_exact(&mut pending[old..]).map_err(io)?;
        remaining -= want;
    }
    Ok(done)
}

/// The header from the first bytes of `r`, then the records, a chunk at a time.
fn read_records<S: SampleSink>(
    ctx: &FileContext<'_>,
    r: &mut impl std::io::Read,
    total: u64,
    sink: &mut Sinks<'_, S>,
) -> Result<WideData<S>, IngestError> {
    let shown = ctx.shown;
    let io = |source| IngestError::Io {
        path: shown.to_string(),
        source,
    };
    let mut pending = vec![0u8; (total as usize).min(MAX_HEADER_BYTES)];
    let got = read_up_to(r, &mut pending).map_err(io)?;
    pending.truncate(got);
    let (h, data_at) = header(shown, &pending, total)?;
    let at = |off: usize, msg: String| {
        IngestError::format(shown, None, format!("byte offset {off}: {msg}"))
    };
    let (types, offsets, size) = record_layout(shown, &h)?;
    let mut facts = header_facts(&h, size);
    let time = time_fields(shown, &h[1], &types)?;
    let record = h[1].iter().position(|x| x == "RECORD");
    let cols = sensor_fields(ctx, &h, &types, &time, record)?;
    if size == 0 {
        return Err(at(data_at, "records of zero bytes".into()));
    }
    let body_len = total as usize - data_at;
    if body_len % size != 0 {
        let whole = body_len / size;
        return Err(at(
            data_at + whole * size,
            format!(
                "truncated TOB1 file: record {} has {} of its {size} bytes",
                whole + 1,
                body_len % size
            ),
        ));
    }
    let nrec = body_len / size;
    let mut out = cols
        .iter()
        .map(|c| sink(c))
        .collect::<Result<Vec<S>, _>>()?;
    let layout = Layout {
        size,
        offsets: &offsets,
        types: &types,
        time: &time,
        record,
    };
    let done = decode_chunks(ctx, r, pending, data_at, body_len, &layout, &cols, &mut out)?;
    debug_assert_eq!(done, nrec);
    facts.insert("rows".into(), nrec.to_string());
    Ok(WideData {
        series: cols.iter().map(|c| c.slot).zip(out).collect(),
        rows: nrec as u64,
        facts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fp2_round_trips_and_decodes_specials() {
        for v in [0.0, 1.5, -2.25, 812.3, -7999.0, 0.001] {
            let w = to_fp2(v);
            assert!(
                (fp2(w) - v).abs() <= v.abs() * 5e-4 + 1e-3,
                "{v} -> {w:#x} -> {}",
                fp2(w)
            );
        }
        assert!(fp2(0x9FFE).is_nan());
        assert_eq!(fp2(0x1FFF), f64::INFINITY);
        // 0x4123: exponent 2, mantissa 0x0123 = 291 → 2.91.
        assert!((fp2(0x4123) - 2.91).abs() < 1e-12);
    }

    #[test]
    fn types_have_their_documented_sizes() {
        assert_eq!(Ty::parse("IEEE4").unwrap().size(), 4);
        assert_eq!(Ty::parse("FP2").unwrap().size(), 2);
        assert_eq!(Ty::parse("ASCII(16)").unwrap().size(), 16);
        assert_eq!(Ty::parse("SecNano").unwrap().size(), 8);
        assert!(Ty::parse("FLOAT").is_none());
    }
}
