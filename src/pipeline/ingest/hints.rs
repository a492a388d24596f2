//! What an ingest error adds about the line it names: the cell shown (cut at 40 characters),
//! and the likely cause of a wrong field count (another delimiter, a decimal comma in a
//! comma-separated file, a comment line).
//!
//! Shared by the CSV readers of `table` and the text readers of `delimited`, `lvm` and
//! `catman`; it knows bytes and delimiters only, not the formats nor the manifest.

/// `cell` as a message shows it: lossy UTF-8, at most 40 characters and an ellipsis.
pub(crate) fn show(cell: &[u8]) -> String {
    let s = String::from_utf8_lossy(cell);
    if s.chars().count() > 40 {
        format!("{}…", s.chars().take(40).collect::<String>())
    } else {
        s.into_owned()
    }
}

/// What to say when a wrong delimiter is the likely cause: `line` split into
/// `found_fields` with `delim`; names the delimiter that would split it, if any.
pub fn delimiter_hint(line: &[u8], delim: u8, found_fields: usize) -> String {
    if found_fields > 1 {
        return String::new();
    }
    let line = crate::campaign::time::trim_ascii(line);
    let count = |b: u8| line.iter().filter(|&&c| c == b).count();
    let suggestion = if delim != b'\t' && count(b'\t') > 0 {
        Some("delimiter = \"\\t\"")
    } else if delim != b';' && count(b';') > 0 {
        Some("delimiter = \";\"")
    } else if delim != b' ' && count(b' ') > 0 {
        Some("delimiter = \" \" (runs of spaces count as one)")
    } else if delim != b',' && count(b',') > 0 {
        Some("delimiter = \",\"")
    } else {
        None
    };
    match suggestion {
        Some(s) => format!(
            " (the line has one field with delimiter '{}': is the file separated otherwise? try {s})",
            (delim as char).escape_default()
        ),
        None => String::new(),
    }
}

/// Hint for a row with more fields than expected in a comma-separated file holding
/// numbers like `1,5`: a decimal comma.
pub(crate) fn decimal_comma_hint(
    comma_delimited: bool,
    line: &[u8],
    expected: usize,
    found: usize,
) -> &'static str {
    if comma_delimited && found > expected {
        let digits_around = line
            .windows(3)
            .any(|w| w[0].is_ascii_digit() && w[1] == b',' && w[2].is_ascii_digit());
        if digits_around {
            return " (numbers with a decimal comma in a comma-separated file? a file written with decimal = \",\" needs another delimiter, e.g. delimiter = \";\" — or the row is ragged)";
        }
    }
    ""
}

/// What to add to a "wrong number of fields" error about `line` (comma-separated CSV read
/// by the csv crate): a decimal comma, a comment line, or another delimiter.
pub fn ragged_hint(line: &[u8], delim: u8, expected: usize, found: usize) -> String {
    let h = decimal_comma_hint(delim == b',', line, expected, found);
    if !h.is_empty() {
        return h.to_string();
    }
    let t = crate::campaign::time::trim_ascii(line);
    if t.first().is_some_and(|b| matches!(b, b'#' | b'%' | b'/')) {
        return format!(
            " (a comment line? declare comment_prefix = \"{}\")",
            show(&t[..1])
        );
    }
    delimiter_hint(line, delim, found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hints_name_the_likely_delimiter() {
        assert!(delimiter_hint(b"0.0 1.0 2.0", b',', 1).contains("delimiter = \" \""));
        assert!(delimiter_hint(b"0.0\t1.0", b',', 1).contains("\\t"));
        assert!(delimiter_hint(b"0,0;1,0", b',', 1).contains("\";\""));
        assert_eq!(delimiter_hint(b"0.0,1.0", b',', 2), "");
        assert!(decimal_comma_hint(true, b"0,1,5,2,5", 3, 5).contains("decimal comma"));
        assert_eq!(decimal_comma_hint(false, b"0,1,5,2,5", 3, 5), "");
        assert!(ragged_hint(b"# note", b',', 3, 1).contains("comment_prefix = \"#\""));
        assert_eq!(show(&[b'x'; 50]), format!("{}…", "x".repeat(40)));
    }
}
