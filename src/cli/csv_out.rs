//! The CSV files the commands write (simulate's time histories, road synth's profile, the
//! reproduced tables), through the `csv` crate: fields quoted where they need it, every record
//! as long as the header, `\n` line ends.
//!
//! It knows nothing of what the columns mean; the commands format each field.

use anyhow::{Context, Result};
use std::fmt::{Display, Write as _};

/// A CSV document being built in memory, record by record.
pub struct CsvOut {
    w: csv::Writer<Vec<u8>>,
    field: String,
}

impl CsvOut {
    /// An empty document; its first record is the header.
    pub fn new() -> CsvOut {
        CsvOut {
            w: csv::WriterBuilder::new()
                .terminator(csv::Terminator::Any(b'\n'))
                .from_writer(Vec::new()),
            field: String::new(),
        }
    }

    /// Appends one field to the current record, formatted as `Display` does (with the
    /// format's precision: `format_args!("{:.6}", x)`).
    pub fn field(&mut self, value: impl Display) -> Result<()> {
        self.field.clear();
        let _ = write!(self.field, "{value}");
        self.w.write_field(&self.field).context("CSV field")
    }

    /// Ends the current record (an error when it is not as long as the header).
    pub fn end(&mut self) -> Result<()> {
        self.w
            .write_record(None::<&[u8]>)
            .context("CSV record not as long as the header")
    }

    /// Appends `fields` as one whole record.
    pub fn record<I: IntoIterator<Item = T>, T: Display>(&mut self, fields: I) -> Result<()> {
        for f in fields {
            self.field(f)?;
        }
        self.end()
    }

    /// The document's bytes.
    pub fn into_bytes(self) -> Result<Vec<u8>> {
        self.w
            .into_inner()
            .map_err(|e| anyhow::anyhow!("CSV: {}", e.error()))
    }
}

impl Default for CsvOut {
    fn default() -> Self {
        CsvOut::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_quoted_only_where_needed() {
        let mut c = CsvOut::new();
        c.record(["time [s]", "a,b", "say \"hi\"", "y=+0.9m"])
            .unwrap();
        c.field(format_args!("{:.3}", 1.0f64)).unwrap();
        c.field(format_args!("{:.2e}", 12345.0f64)).unwrap();
        c.field("").unwrap();
        c.field(-4).unwrap();
        c.end().unwrap();
        let text = String::from_utf8(c.into_bytes().unwrap()).unwrap();
        assert_eq!(
            text,
            "time [s],\"a,b\",\"say \"\"hi\"\"\",y=+0.9m\n1.000,1.23e4,,-4\n"
        );
    }

    #[test]
    fn a_record_of_another_length_is_an_error() {
        let mut c = CsvOut::new();
        c.record(["a", "b"]).unwrap();
        c.field(1).unwrap();
        assert!(c.end().is_err());
    }
}
