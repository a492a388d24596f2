//! Bounded structural check of an MCAP file, run before anything is decoded from it.
//!
//! The MCAP library trusts the length fields it reads: a flipped bit in a chunk's
//! `uncompressed_size` or a record length asks it to allocate 10¹⁸ bytes, which aborts the
//! process (no panic to catch). So every reader of the store first calls [`check_structure`],
//! which reads only fixed-size fields and slices of the buffer, never allocating from a length
//! it read:
//!
//! 1. both magics, the footer, and `summary_start`/`summary_offset_start` inside the file;
//! 2. the **data-section CRC** (the DataEnd record, over every byte before it) and the
//!    **summary CRC** (the footer's, over the summary section and the footer's first fields):
//!    with both matching, every byte of the file is the one the writer wrote, so no flipped
//!    length can reach the decoder. With [`Crcs::Required`] a zero (absent) CRC is an error:
//!    a file whose integrity cannot be checked is invalid data, never trusted;
//! 3. a walk over every record of the data section and the summary: each length must fit in
//!    what is left of its section; every chunk, attachment and metadata index of the summary
//!    must point at the start of a record of its kind with that record's length (a chunk
//!    index also with its sizes), since the readers jump there; each chunk's header fields
//!    must fit in the chunk, its
//!    `uncompressed_size` must be at most [`MAX_CHUNK_BYTES`] and at most
//!    [`MAX_CHUNK_RATIO`] × its compressed size (equal to it when uncompressed), and (with
//!    [`Crcs::Required`]) its CRC non-zero; each attachment's length fields must fit in it.
//!
//! The check reads the file through a [`RandomAccess`] source in fixed-size reads (record
//! headers and fields) and computes the CRCs over pieces, so it never holds the file:
//! [`check_structure`] runs it over a buffer, [`check_structure_in`] over a file.
//!
//! A CRC match can be forged by someone who edits a file on purpose; step 3 still holds every
//! size to the file's own size, so even such a file cannot make the reader allocate without
//! bound.

use super::source::{crc_of, read_at, read_vec, RandomAccess, SliceSource};
use super::{guard, mcap_err, StoreError};
use std::ops::Range;

/// Magic bytes at both ends of an MCAP file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// Largest decompressed chunk accepted (the writer's chunks are about 1 MiB).
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;
/// Largest decompressed/compressed ratio accepted for a chunk (zstd on this layout's JSON
/// reaches about 10).
pub const MAX_CHUNK_RATIO: u64 = 1000;

const OP_FOOTER: u8 = 0x02;
const OP_CHUNK: u8 = 0x06;
const OP_CHUNK_INDEX: u8 = 0x08;
const OP_ATTACHMENT: u8 = 0x09;
const OP_ATTACHMENT_INDEX: u8 = 0x0A;
const OP_METADATA: u8 = 0x0C;
const OP_METADATA_INDEX: u8 = 0x0D;
const OP_DATA_END: u8 = 0x0F;
const FOOTER_RECORD: usize = 1 + 8 + 8 + 8 + 4;
const DATA_END_RECORD: usize = 1 + 8 + 4;

/// Whether absent (zero) CRCs are accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Crcs {
    /// Every CRC must be present and match (campaign files: the pipeline's readers).
    Required,
    /// CRCs that are present must match; absent ones are accepted (`info` of any MCAP file).
    IfPresent,
}

/// What the walk found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Structure {
    pub summary_start: u64,
    pub data_end_at: u64,
    pub records: u64,
    pub chunks: u64,
    /// Byte offset of the footer record.
    pub footer_at: u64,
    /// The footer's summary CRC (0: absent).
    pub summary_crc: u32,
    /// The DataEnd record's data-section CRC (0: absent).
    pub data_crc: u32,
}

fn u64_at(buf: &[u8], at: usize) -> Option<u64> {
    buf.get(at..at.checked_add(8)?)
        .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
}

fn u32_at(buf: &[u8], at: usize) -> Option<u32> {
    buf.get(at..at.checked_add(4)?)
        .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
}

/// Checks `buf` as described in the module docs. `shown` names the file in errors.
pub fn check_structure(buf: &[u8], shown: &str, crcs: Crcs) -> Result<Structure, StoreError> {
    check_structure_in(&SliceSource(buf), shown, crcs)
}

/// Like [`check_structure`], over any random-access source: fixed-size reads of record
/// headers and fields, and the CRCs computed over pieces, so the file is never held.
pub fn check_structure_in(
    src: &dyn RandomAccess,
    shown: &str,
    crcs: Crcs,
) -> Result<Structure, StoreError> {
    check_magic(src, shown)?;
    let footer = read_footer(src, shown)?;
    check_crc(
        footer.summary_crc,
        crc_of(src, shown, footer.summary_start..footer.at + 25)?,
        "summary",
        crcs,
        shown,
    )?;
    let (data_end_at, data_crc) = read_data_end(src, shown, footer.summary_start)?;
    check_crc(
        data_crc,
        crc_of(src, shown, 0..data_end_at)?,
        "data section",
        crcs,
        shown,
    )?;
    let mut s = Structure {
        summary_start: footer.summary_start,
        data_end_at,
        footer_at: footer.at,
        summary_crc: footer.summary_crc,
        data_crc,
        ..Default::default()
    };
    let mut targets = std::collections::HashMap::new();
    let data = Span {
        src,
        shown,
        from: 8,
        to: data_end_at,
    };
    walk(&data, crcs, &mut s, Section::Data(&mut targets))?;
    let summary = Span {
        src,
        shown,
        from: footer.summary_start,
        to: footer.at,
    };
    walk(&summary, crcs, &mut s, Section::Summary(&targets))?;
    Ok(s)
}

/// Long enough for an MCAP file, with the magic at both ends.
fn check_magic(src: &dyn RandomAccess, shown: &str) -> Result<(), StoreError> {
    let n = src.len();
    if n < (2 * MAGIC.len() + FOOTER_RECORD + DATA_END_RECORD) as u64 {
        return Err(StoreError::corrupt(
            shown,
            format!("{n} bytes is too short for an MCAP file"),
        ));
    }
    if &read_fixed::<8>(src, shown, 0)? != MAGIC {
        return Err(StoreError::corrupt(
            shown,
            "does not start with the MCAP magic".into(),
        ));
    }
    if &read_fixed::<8>(src, shown, n - 8)? != MAGIC {
        return Err(StoreError::corrupt(
            shown,
            "does not end with the MCAP magic (truncated or unfinished file)".into(),
        ));
    }
    Ok(())
}

/// The footer record's fields, each checked against the file before it is used.
struct Footer {
    at: u64,
    summary_start: u64,
    summary_crc: u32,
}

fn read_footer(src: &dyn RandomAccess, shown: &str) -> Result<Footer, StoreError> {
    let at = src.len() - 8 - FOOTER_RECORD as u64;
    let footer = read_fixed::<FOOTER_RECORD>(src, shown, at)?;
    if footer[0] != OP_FOOTER || u64_at(&footer, 1) != Some(20) {
        return Err(StoreError::corrupt(
            shown,
            format!("no footer record at byte {at}"),
        ));
    }
    let summary_start = u64_at(&footer, 9).expect("in bounds");
    let summary_offset_start = u64_at(&footer, 17).expect("in bounds");
    let summary_crc = u32_at(&footer, 25).expect("in bounds");
    if summary_start == 0 {
        return Err(StoreError::corrupt(
            shown,
            "no summary section (the file was not finished)".into(),
        ));
    }
    let lowest = (8 + DATA_END_RECORD) as u64;
    if summary_start < lowest || summary_start > at {
        return Err(StoreError::corrupt(
            shown,
            format!("footer: summary_start {summary_start} is outside the file ({lowest}..{at})"),
        ));
    }
    if summary_offset_start != 0
        && (summary_offset_start < summary_start || summary_offset_start > at)
    {
        return Err(StoreError::corrupt(
            shown,
            format!(
                "footer: summary_offset_start {summary_offset_start} is outside the summary section"
            ),
        ));
    }
    Ok(Footer {
        at,
        summary_start,
        summary_crc,
    })
}

/// The DataEnd record just before the summary: its offset and the data section's CRC.
fn read_data_end(
    src: &dyn RandomAccess,
    shown: &str,
    summary_start: u64,
) -> Result<(u64, u32), StoreError> {
    let data_end_at = summary_start - DATA_END_RECORD as u64;
    let data_end = read_fixed::<DATA_END_RECORD>(src, shown, data_end_at)?;
    if data_end[0] != OP_DATA_END || u64_at(&data_end, 1) != Some(4) {
        return Err(StoreError::corrupt(
            shown,
            format!("no DataEnd record just before the summary (byte {data_end_at})"),
        ));
    }
    Ok((data_end_at, u32_at(&data_end, 9).expect("in bounds")))
}

fn read_fixed<const N: usize>(
    src: &dyn RandomAccess,
    shown: &str,
    at: u64,
) -> Result<[u8; N], StoreError> {
    let mut b = [0u8; N];
    read_at(src, shown, &mut b, at)?;
    Ok(b)
}

fn check_crc(
    saved: u32,
    calculated: u32,
    what: &str,
    crcs: Crcs,
    shown: &str,
) -> Result<(), StoreError> {
    let corrupt = |detail: String| StoreError::Corrupt {
        path: shown.to_string(),
        detail,
    };
    if saved == 0 {
        return match crcs {
            Crcs::Required => Err(corrupt(format!(
                "the {what} has no CRC, so its integrity cannot be checked; a campaign file must carry every CRC"
            ))),
            Crcs::IfPresent => Ok(()),
        };
    }
    if saved != calculated {
        return Err(corrupt(format!(
            "{what} CRC failed (expected {saved:08X}, got {calculated:08X})"
        )));
    }
    Ok(())
}

/// What an index may point at: `offset → (opcode, record length with its header, chunk's
/// (compressed, uncompressed) sizes)`.
type Targets = std::collections::HashMap<u64, (u8, u64, (u64, u64))>;

enum Section<'a> {
    /// Collect the records that indexes may point at.
    Data(&'a mut Targets),
    /// Check the indexes against them.
    Summary(&'a Targets),
}

/// A section of the file: records at `from..to`.
struct Span<'a> {
    src: &'a dyn RandomAccess,
    shown: &'a str,
    from: u64,
    to: u64,
}

/// A record's body, read field by field: a field that does not fit in the body is `None`
/// (as a slice's `get` would say), one that does is read from the source.
struct Body<'a> {
    src: &'a dyn RandomAccess,
    shown: &'a str,
    start: u64,
    len: u64,
}

impl Body<'_> {
    fn field<const N: usize>(&self, at: u64) -> Result<Option<[u8; N]>, StoreError> {
        match at.checked_add(N as u64) {
            Some(end) if end <= self.len => Ok(Some(read_fixed::<N>(
                self.src,
                self.shown,
                self.start + at,
            )?)),
            _ => Ok(None),
        }
    }

    fn u64_at(&self, at: u64) -> Result<Option<u64>, StoreError> {
        Ok(self.field::<8>(at)?.map(u64::from_le_bytes))
    }

    fn u32_at(&self, at: u64) -> Result<Option<u32>, StoreError> {
        Ok(self.field::<4>(at)?.map(u32::from_le_bytes))
    }

    /// A length-prefixed string at `at`: the offset after it, if it fits.
    fn skip_string(&self, at: u64) -> Result<Option<u64>, StoreError> {
        let Some(n) = self.u32_at(at)? else {
            return Ok(None);
        };
        let end = at + 4 + u64::from(n);
        Ok((end <= self.len).then_some(end))
    }
}

/// Walks the records of `span`.
fn walk(
    span: &Span<'_>,
    crcs: Crcs,
    s: &mut Structure,
    mut section: Section<'_>,
) -> Result<(), StoreError> {
    let shown = span.shown;
    let corrupt = |detail: String| StoreError::Corrupt {
        path: shown.to_string(),
        detail,
    };
    let (to, mut at) = (span.to, span.from);
    while at < to {
        if to - at < 9 {
            return Err(corrupt(format!("truncated record header at byte {at}")));
        }
        let header = read_fixed::<9>(span.src, shown, at)?;
        let op = header[0];
        let len = u64_at(&header, 1).expect("in bounds");
        let left = to - at - 9;
        if len > left {
            return Err(corrupt(format!(
                "record 0x{op:02X} at byte {at} claims {len} bytes, but only {left} remain in its section"
            )));
        }
        let body = Body {
            src: span.src,
            shown,
            start: at + 9,
            len,
        };
        let total = 9 + len;
        match (&mut section, op) {
            (Section::Data(t), OP_CHUNK) => {
                let sizes = check_chunk(&body, at, crcs)?;
                t.insert(at, (op, total, sizes));
                s.chunks += 1;
            }
            (Section::Data(t), OP_ATTACHMENT) => {
                check_attachment(&body, at)?;
                t.insert(at, (op, total, (0, 0)));
            }
            (Section::Data(t), OP_METADATA) => {
                t.insert(at, (op, total, (0, 0)));
            }
            (Section::Summary(t), OP_CHUNK_INDEX | OP_ATTACHMENT_INDEX | OP_METADATA_INDEX) => {
                check_index(&body, op, at, t)?;
            }
            _ => {}
        }
        s.records += 1;
        at += total;
    }
    Ok(())
}

/// Checks that an index record points at a record of its kind, with its length and sizes.
fn check_index(body: &Body<'_>, op: u8, at: u64, targets: &Targets) -> Result<(), StoreError> {
    let corrupt = |detail: &str| StoreError::Corrupt {
        path: body.shown.to_string(),
        detail: format!("index record 0x{op:02X} at byte {at}: {detail}"),
    };
    let short = || corrupt("too short");
    let (offset, length, kind) = match op {
        OP_CHUNK_INDEX => (body.u64_at(16)?, body.u64_at(24)?, OP_CHUNK),
        OP_ATTACHMENT_INDEX => (body.u64_at(0)?, body.u64_at(8)?, OP_ATTACHMENT),
        _ => (body.u64_at(0)?, body.u64_at(8)?, OP_METADATA),
    };
    let (offset, length) = (offset.ok_or_else(short)?, length.ok_or_else(short)?);
    let Some(&(found, total, sizes)) = targets.get(&offset) else {
        return Err(corrupt(&format!(
            "points at byte {offset}, where no record of its kind starts"
        )));
    };
    if found != kind || total != length {
        return Err(corrupt(&format!(
            "points at byte {offset} with length {length}, which does not match the record there"
        )));
    }
    if op == OP_CHUNK_INDEX {
        let map_len = u64::from(body.u32_at(32)?.ok_or_else(short)?);
        let p = 36 + map_len + 8;
        let p = body.skip_string(p)?.ok_or_else(short)?;
        let compressed = body.u64_at(p)?.ok_or_else(short)?;
        let uncompressed = body.u64_at(p + 8)?.ok_or_else(short)?;
        if (compressed, uncompressed) != sizes {
            return Err(corrupt(&format!(
                "sizes {compressed}/{uncompressed} do not match the chunk's {}/{}",
                sizes.0, sizes.1
            )));
        }
    }
    Ok(())
}

/// Checks a chunk record's header; returns its (compressed, uncompressed) sizes.
fn check_chunk(body: &Body<'_>, at: u64, crcs: Crcs) -> Result<(u64, u64), StoreError> {
    let corrupt = |detail: String| StoreError::Corrupt {
        path: body.shown.to_string(),
        detail: format!("chunk at byte {at}: {detail}"),
    };
    let short = || corrupt("header too short".into());
    let uncompressed = body.u64_at(16)?.ok_or_else(short)?;
    let crc = body.u32_at(24)?.ok_or_else(short)?;
    let after_compression = body
        .skip_string(28)?
        .ok_or_else(|| corrupt("compression name does not fit".into()))?;
    let uncompressed_chunk = after_compression == 32;
    let records_len = body.u64_at(after_compression)?.ok_or_else(short)?;
    let left = body.len - after_compression - 8;
    if records_len != left {
        return Err(corrupt(format!(
            "records length {records_len} does not match the {left} bytes of the chunk"
        )));
    }
    if crc == 0 && crcs == Crcs::Required {
        return Err(corrupt("no CRC, so its integrity cannot be checked".into()));
    }
    if uncompressed_chunk && uncompressed != records_len {
        return Err(corrupt(format!(
            "uncompressed chunk of {records_len} bytes claims {uncompressed}"
        )));
    }
    let limit = MAX_CHUNK_BYTES.min(records_len.saturating_mul(MAX_CHUNK_RATIO).max(1 << 20));
    if uncompressed > limit {
        return Err(corrupt(format!(
            "claims {uncompressed} bytes decompressed from {records_len} (at most {limit} accepted)"
        )));
    }
    Ok((records_len, uncompressed))
}

fn check_attachment(body: &Body<'_>, at: u64) -> Result<(), StoreError> {
    let corrupt = |detail: String| StoreError::Corrupt {
        path: body.shown.to_string(),
        detail: format!("attachment at byte {at}: {detail}"),
    };
    let fits = (|| -> Result<Option<()>, StoreError> {
        // log_time, create_time, name
        let Some(p) = body.skip_string(16)? else {
            return Ok(None);
        };
        let Some(p) = body.skip_string(p)? else {
            return Ok(None); // media type
        };
        let Some(data_len) = body.u64_at(p)? else {
            return Ok(None);
        };
        let end = (p + 8).checked_add(data_len).and_then(|e| e.checked_add(4));
        Ok((end == Some(body.len)).then_some(()))
    })()?;
    fits.ok_or_else(|| corrupt("its length fields do not match its size".into()))
}

/// Reads the records of the chunk record at `range` (the whole record, opcode and length
/// included) and calls `f(opcode, body)` for each record inside it, with the record length
/// held to the chunk's own decompressed size (the MCAP library's own chunk iterator has no
/// limit: a corrupt record length inside a chunk would make it allocate without bound) and
/// the chunk's CRC checked. `range` must have been checked against the file's structure
/// (a chunk index of a checked file, or a record of a checked section).
pub(crate) fn chunk_records(
    src: &dyn RandomAccess,
    shown: &str,
    range: Range<u64>,
    uncompressed_size: u64,
    mut f: impl FnMut(u8, &[u8]) -> Result<(), StoreError>,
) -> Result<(), StoreError> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let bytes = read_vec(src, shown, range)?;
    let limit = usize::try_from(uncompressed_size)
        .unwrap_or(usize::MAX)
        .max(64);
    let opts = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_emit_chunks(false)
        .with_validate_chunk_crcs(true)
        .with_record_length_limit(limit);
    let mut reader = LinearReader::new_with_options(opts);
    let mut pos = 0usize;
    while let Some(event) = reader.next_event() {
        match event.map_err(mcap_err(shown))? {
            LinearReadEvent::ReadRequest(n) => {
                let n = n.min(bytes.len() - pos);
                reader.insert(n).copy_from_slice(&bytes[pos..pos + n]);
                reader.notify_read(n);
                pos += n;
            }
            LinearReadEvent::Record { data, opcode } => f(opcode, data)?,
        }
    }
    Ok(())
}

/// The summary section, read from the source (only the footer and the summary: the
/// structure check has bounded every record in it to the section).
pub(crate) fn read_summary(
    src: &dyn RandomAccess,
    shown: &str,
    st: &Structure,
) -> Result<mcap::Summary, StoreError> {
    use mcap::sans_io::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    let section = usize::try_from(st.footer_at - st.summary_start).unwrap_or(usize::MAX);
    let opts = SummaryReaderOptions::default()
        .with_file_size(src.len())
        .with_record_length_limit(section.max(64));
    let summary = guard(shown, || {
        let mut reader = SummaryReader::new_with_options(opts);
        let mut pos = 0u64;
        while let Some(event) = reader.next_event() {
            match event.map_err(mcap_err(shown))? {
                SummaryReadEvent::SeekRequest(to) => {
                    pos = match to {
                        std::io::SeekFrom::Start(p) => Some(p),
                        std::io::SeekFrom::End(d) => src.len().checked_add_signed(d),
                        std::io::SeekFrom::Current(d) => pos.checked_add_signed(d),
                    }
                    .filter(|&p| p <= src.len())
                    .ok_or_else(|| StoreError::Corrupt {
                        path: shown.to_string(),
                        detail: "summary reader asked for a position outside the file".into(),
                    })?;
                    reader.notify_seeked(pos);
                }
                SummaryReadEvent::ReadRequest(n) => {
                    let n = (n as u64).min(src.len() - pos) as usize;
                    read_at(src, shown, reader.insert(n), pos)?;
                    reader.notify_read(n);
                    pos += n as u64;
                }
            }
        }
        Ok(reader.finish())
    })?;
    summary.ok_or_else(|| StoreError::Corrupt {
        path: shown.to_string(),
        detail: "no summary section (the file was not finished)".into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiny_and_garbage_inputs_are_errors() {
        for buf in [&b""[..], b"\x89MCAP0\r\n", &[0u8; 100][..]] {
            assert!(check_structure(buf, "x", Crcs::IfPresent).is_err());
        }
        let mut b = Vec::new();
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&[0xFF; 64]);
        b.extend_from_slice(MAGIC);
        assert!(check_structure(&b, "x", Crcs::IfPresent).is_err());
    }
}
