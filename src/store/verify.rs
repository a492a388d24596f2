//! Integrity check of an MCAP file: every chunk CRC, the data-section CRC, the summary CRC
//! and every attachment CRC, plus the structure (magic, records, summary).
//!
//! The `check` stage calls this before trusting a file: a file that fails is invalid data
//! (exit code 2), never a pass. The Python `mcap` reader checks only chunk CRCs (and, when
//! not seeking, the data-section CRC); this check is stricter.

use super::{guard, mcap_err, StoreError};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::path::Path;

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

/// Reads and verifies a file. See [`verify_bytes`].
pub fn verify_file(path: &Path) -> Result<VerifyReport, StoreError> {
    let shown = path.display().to_string();
    let buf = crate::input::read_file(path, crate::input::MAX_DATA_BYTES).map_err(|source| {
        StoreError::Io {
            path: shown.clone(),
            action: "read",
            source,
        }
    })?;
    verify_bytes(&buf, &shown)
}

/// Verifies an MCAP file held in memory. `shown` names it in errors.
///
/// Fails with [`StoreError::Corrupt`] on any CRC mismatch and with [`StoreError::Mcap`] or
/// [`StoreError::Corrupt`] on structural damage (truncation, bad magic, bad records).
pub fn verify_bytes(buf: &[u8], shown: &str) -> Result<VerifyReport, StoreError> {
    guard(shown, || verify_inner(buf, shown))
}

fn verify_inner(buf: &[u8], shown: &str) -> Result<VerifyReport, StoreError> {
    super::structure::check_structure(buf, shown, super::structure::Crcs::Required)?;
    let corrupt = |detail: String| StoreError::Corrupt {
        path: shown.to_string(),
        detail,
    };
    let footer = mcap::read::footer(buf).map_err(mcap_err(shown))?;
    let mut report = VerifyReport {
        summary_crc: footer.summary_crc != 0,
        ..Default::default()
    };
    let opts = LinearReaderOptions::default()
        .with_emit_chunks(false)
        .with_validate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_check_finishes_after_end_magic(true)
        .with_record_length_limit(buf.len());
    let mut reader = LinearReader::new_with_options(opts);
    let mut pos = 0usize;
    let mut past_data_end = false;
    while let Some(event) = reader.next_event() {
        match event.map_err(mcap_err(shown))? {
            LinearReadEvent::ReadRequest(n) => {
                let n = n.min(buf.len() - pos);
                reader.insert(n).copy_from_slice(&buf[pos..pos + n]);
                reader.notify_read(n);
                pos += n;
            }
            LinearReadEvent::Record { data, opcode } => {
                use mcap::records::op;
                match opcode {
                    op::MESSAGE if !past_data_end => report.messages += 1,
                    op::ATTACHMENT if !past_data_end => {
                        report.attachments += 1;
                        if data.len() < 4 {
                            return Err(corrupt("attachment record too short".into()));
                        }
                        let (body, crc) = data.split_at(data.len() - 4);
                        let saved = u32::from_le_bytes(crc.try_into().expect("4 bytes"));
                        let calculated = crc32fast::hash(body);
                        if saved == 0 {
                            return Err(corrupt(
                                "an attachment has no CRC, so its integrity cannot be checked"
                                    .into(),
                            ));
                        }
                        if saved != calculated {
                            return Err(corrupt(format!(
                                "Attachment CRC failed (expected {saved:08X}, got {calculated:08X})"
                            )));
                        }
                    }
                    op::METADATA if !past_data_end => report.metadata += 1,
                    op::DATA_END => past_data_end = true,
                    op::CHUNK_INDEX | op::STATISTICS | op::SUMMARY_OFFSET => past_data_end = true,
                    _ => {}
                }
                // Parse every record so malformed bodies are caught.
                mcap::parse_record(opcode, data).map_err(mcap_err(shown))?;
            }
        }
    }
    // Chunk count and CRC presence from the summary (the reader checked each chunk's CRC).
    let summary = mcap::Summary::read(buf).map_err(mcap_err(shown))?;
    if let Some(s) = &summary {
        report.chunks = s.chunk_indexes.len() as u64;
        for ci in &s.chunk_indexes {
            let start = ci.chunk_start_offset as usize + 9 + 16 + 8;
            if let Some(b) = buf.get(start..start + 4) {
                if u32::from_le_bytes(b.try_into().expect("4 bytes")) == 0 {
                    report.chunks_without_crc += 1;
                }
            }
        }
        if let Some(st) = &s.stats {
            if st.message_count != report.messages {
                return Err(corrupt(format!(
                    "statistics count {} messages but the data section holds {}",
                    st.message_count, report.messages
                )));
            }
        }
    }
    // Data-section CRC presence: the DataEnd record sits just before the summary (or footer).
    let data_end_at = if footer.summary_start != 0 {
        footer.summary_start as usize
    } else {
        buf.len() - 8 - 29
    }
    .checked_sub(13);
    if let Some(at) = data_end_at {
        if buf.get(at) == Some(&mcap::records::op::DATA_END) {
            let crc = u32::from_le_bytes(buf[at + 9..at + 13].try_into().expect("4 bytes"));
            report.data_section_crc = crc != 0;
        }
    }
    Ok(report)
}
