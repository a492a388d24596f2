//! Which reader reads a raw data file: the dispatch on the manifest's format, over the
//! file's bytes in memory ([`read_table`], [`read_bytes`]) or over the file itself through a
//! bounded buffer ([`read_streamed`], which `ingest` uses). Both give the same samples and
//! the same messages.
//!
//! The readers themselves live in `table` (wide and long CSV, TOA5), `delimited` (CSV with
//! text options), `lvm`, `catman` and `tob1`; this module only chooses among them, so that
//! none of them needs to know the others.

use super::table::{
    memory_sink, read_long, read_long_streamed, read_wide, read_wide_streamed, FileContext,
    FileData, SampleSink, Sinks, WideData,
};
use super::IngestError;
use crate::campaign::RawFormat;
use std::path::Path;

/// Reads one raw data file.
pub fn read_table(ctx: &FileContext<'_>, bytes: &[u8]) -> Result<FileData, IngestError> {
    Ok(read_bytes(ctx, bytes, &mut memory_sink(ctx.manifest))?.into())
}

/// One raw data file held in memory, of any format, into sinks made by `sink` (as
/// [`read_streamed`] reads one from disk; the same results and messages).
pub(crate) fn read_bytes<S: SampleSink>(
    ctx: &FileContext<'_>,
    bytes: &[u8],
    sink: &mut Sinks<'_, S>,
) -> Result<WideData<S>, IngestError> {
    use super::delimited::Text;
    Ok(match ctx.spec.format {
        RawFormat::CsvWide if ctx.spec.uses_text_options() => {
            super::delimited::read_text_from(ctx, Text::Bytes(bytes), sink)?.0
        }
        RawFormat::CsvWide => read_wide(ctx, bytes, false, sink)?,
        RawFormat::Toa5 => read_wide(ctx, bytes, true, sink)?,
        RawFormat::CsvLong => read_long(ctx, bytes, sink)?,
        RawFormat::Lvm => super::lvm::read_lvm_from(ctx, Text::Bytes(bytes), sink)?.0,
        RawFormat::Catman => super::catman::read_catman_from(ctx, Text::Bytes(bytes), sink)?.0,
        RawFormat::Tob1 => super::tob1::read_tob1_bytes(ctx, bytes, sink)?,
    })
}

/// A raw file of any format read from disk through a bounded buffer or chunk (never held
/// whole) into sinks made by `sink`; also returns its `(size, CRC-32)`. `file` is `path`
/// opened, of `size` bytes. Same results and messages as [`read_table`] on its bytes.
pub(crate) fn read_streamed<S: SampleSink>(
    ctx: &FileContext<'_>,
    path: &Path,
    (file, size): (std::fs::File, u64),
    sink: &mut Sinks<'_, S>,
) -> Result<(WideData<S>, (u64, u32)), IngestError> {
    use super::delimited::Text;
    let text = Text::File(path);
    let (w, parsed) = match ctx.spec.format {
        RawFormat::CsvWide if ctx.spec.uses_text_options() => {
            super::delimited::read_text_from(ctx, text, sink)?
        }
        RawFormat::CsvWide | RawFormat::Toa5 => {
            let (w, p) = read_wide_streamed(ctx, path, file, sink)?;
            (w, Some(p))
        }
        RawFormat::CsvLong => {
            let (w, p) = read_long_streamed(ctx, path, file, sink)?;
            (w, Some(p))
        }
        RawFormat::Lvm => super::lvm::read_lvm_from(ctx, text, sink)?,
        RawFormat::Catman => super::catman::read_catman_from(ctx, text, sink)?,
        RawFormat::Tob1 => super::tob1::read_tob1_streamed(ctx, file, size, sink)?,
    };
    Ok((w, parsed.expect("a file read from disk is hashed")))
}
