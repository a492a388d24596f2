//! Integrity check of an MCAP file: every chunk CRC, the data-section CRC, the summary CRC
//! and every attachment CRC, plus the structure (magic, records, summary).
//!
//! The file is read record by record from a random-access source ([`super::source`]): a
//! chunk at a time, an attachment in fixed-size pieces, so memory does not grow with it.
//!
//! The `check` stage calls this before trusting a file: a file that fails is invalid data
//! (exit code 2), never a pass. The Python `mcap` reader checks only chunk CRCs (and, when
//! not seeking, the data-section CRC); this check is stricter.

use super::source::{crc_of, read_at, read_vec, FileSource, RandomAccess, SliceSource};
use super::structure::{chunk_records, read_summary, Structure};
use super::{guard, mcap_err, StoreError};
use mcap::records::op;
use std::path::Path;

/// Footer record: opcode, length, summary_start, summary_offset_start, summary_crc.
const FOOTER_RECORD: u64 = 1 + 8 + 8 + 8 + 4;

/// What [`verify_bytes`] checked.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct VerifyReport {
    /// Chunks in the file (each with its CRC checked when it has one).
    pub chunks: u64,
    /// Chunks whose CRC field was 0 (no CRC written, nothing to check).
    pub chunks_without_crc: u64,
    pub messages: u64,
    pub attachments: u64,
    pub metadata: u64,
    /// Whether the file carries a data-section CRC (it was checked if so).
    pub data_section_crc: bool,
    /// Whether the file carries a summary-section CRC (it was checked if so).
    pub summary_crc: bool,
}

/// Verifies a file, reading it in pieces (never held whole). See [`verify_bytes`].
pub fn verify_file(path: &Path) -> Result<VerifyReport, StoreError> {
    let shown = path.display().to_string();
    let src = FileSource::open(path).map_err(|source| StoreError::Io {
        path: shown.clone(),
        action: "read",
        source,
    })?;
    verify_source(&src, &shown)
}

/// Verifies an MCAP file held in memory. `shown` names it in errors.
///
/// Fails with [`StoreError::Corrupt`] on any CRC mismatch and with [`StoreError::Mcap`] or
/// [`StoreError::Corrupt`] on structural damage (truncation, bad magic, bad records).
pub fn verify_bytes(buf: &[u8], shown: &str) -> Result<VerifyReport, StoreError> {
    verify_source(&SliceSource(buf), shown)
}

/// Verifies an MCAP file read from a random-access source: one record (a chunk, or an
/// attachment's fixed-size pieces) at a time.
pub(crate) fn verify_source(
    src: &dyn RandomAccess,
    shown: &str,
) -> Result<VerifyReport, StoreError> {
    guard(shown, || verify_inner(src, shown))
}

fn verify_inner(src: &dyn RandomAccess, shown: &str) -> Result<VerifyReport, StoreError> {
    let st = super::structure::check_structure_in(src, shown, super::structure::Crcs::Required)?;
    let mut report = VerifyReport {
        summary_crc: st.summary_crc != 0,
        data_section_crc: st.data_crc != 0,
        ..Default::default()
    };
    verify_records(src, shown, &st, &mut report)?;
    verify_summary(src, shown, &st, &mut report)?;
    Ok(report)
}

/// Every record from the header to the footer, in file order (the structure check has
/// bounded each length to its section): chunks decompressed with their CRC checked and
/// their records parsed, attachments' CRCs computed in pieces, every other record parsed
/// so malformed bodies are caught.
fn verify_records(
    src: &dyn RandomAccess,
    shown: &str,
    st: &Structure,
    report: &mut VerifyReport,
) -> Result<(), StoreError> {
    let mut past_data_end = false;
    let mut at = 8u64;
    let end = st.footer_at + FOOTER_RECORD;
    while at < end {
        let mut header = [0u8; 9];
        read_at(src, shown, &mut header, at)?;
        let opcode = header[0];
        let len = u64::from_le_bytes(header[1..9].try_into().expect("8 bytes"));
        let next = (at + 9)
            .checked_add(len)
            .filter(|&n| n <= end)
            .ok_or_else(|| {
                StoreError::corrupt(
                    shown,
                    format!("record 0x{opcode:02X} at byte {at} leaves the file"),
                )
            })?;
        match opcode {
            op::CHUNK if !past_data_end => {
                let mut size = [0u8; 8];
                read_at(src, shown, &mut size, at + 9 + 16)?;
                chunk_records(
                    src,
                    shown,
                    at..next,
                    u64::from_le_bytes(size),
                    |code, data| {
                        if code == op::MESSAGE {
                            report.messages += 1;
                        }
                        mcap::parse_record(code, data).map_err(mcap_err(shown))?;
                        Ok(())
                    },
                )?;
            }
            op::ATTACHMENT if !past_data_end => {
                report.attachments += 1;
                check_attachment_crc(src, shown, at + 9..next)?;
            }
            _ => {
                match opcode {
                    op::MESSAGE if !past_data_end => report.messages += 1,
                    op::METADATA if !past_data_end => report.metadata += 1,
                    op::DATA_END | op::CHUNK_INDEX | op::STATISTICS | op::SUMMARY_OFFSET => {
                        past_data_end = true
                    }
                    _ => {}
                }
                let body = read_vec(src, shown, at + 9..next)?;
                mcap::parse_record(opcode, &body).map_err(mcap_err(shown))?;
            }
        }
        at = next;
    }
    Ok(())
}

/// Chunk count and CRC presence from the summary (each chunk's CRC was checked by
/// [`verify_records`]), and the statistics' message count against the messages found.
fn verify_summary(
    src: &dyn RandomAccess,
    shown: &str,
    st: &Structure,
    report: &mut VerifyReport,
) -> Result<(), StoreError> {
    let summary = read_summary(src, shown, st)?;
    report.chunks = summary.chunk_indexes.len() as u64;
    for ci in &summary.chunk_indexes {
        let mut crc = [0u8; 4];
        let crc_at = ci.chunk_start_offset.saturating_add(9 + 16 + 8);
        if crc_at.saturating_add(4) <= src.len() {
            read_at(src, shown, &mut crc, crc_at)?;
            if u32::from_le_bytes(crc) == 0 {
                report.chunks_without_crc += 1;
            }
        }
    }
    if let Some(stats) = &summary.stats {
        if stats.message_count != report.messages {
            return Err(StoreError::corrupt(
                shown,
                format!(
                    "statistics count {} messages but the data section holds {}",
                    stats.message_count, report.messages
                ),
            ));
        }
    }
    Ok(())
}

/// Checks an attachment record's CRC (over its body but the last 4 bytes, which hold it),
/// reading the body in pieces.
fn check_attachment_crc(
    src: &dyn RandomAccess,
    shown: &str,
    body: std::ops::Range<u64>,
) -> Result<(), StoreError> {
    let corrupt = |detail: String| StoreError::Corrupt {
        path: shown.to_string(),
        detail,
    };
    if body.end - body.start < 4 {
        return Err(corrupt("attachment record too short".into()));
    }
    let crc_at = body.end - 4;
    let calculated = crc_of(src, shown, body.start..crc_at)?;
    let mut crc = [0u8; 4];
    read_at(src, shown, &mut crc, crc_at)?;
    let saved = u32::from_le_bytes(crc);
    if saved == 0 {
        return Err(corrupt(
            "an attachment has no CRC, so its integrity cannot be checked".into(),
        ));
    }
    if saved != calculated {
        return Err(corrupt(format!(
            "Attachment CRC failed (expected {saved:08X}, got {calculated:08X})"
        )));
    }
    Ok(())
}
