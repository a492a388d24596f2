//! The manifest's `[[run]]` and `[[record]]` tables, cut out of its text verbatim.
//!
//! `watch` ingests the runs recorded so far through a manifest that lists only them (the
//! reader of a campaign file expects every manifest run in it), and recognises that the
//! model set-up still holds after a manifest edit by comparing the text without its runs
//! and records. Everything else of the text (comments, order, formatting) is kept byte for
//! byte. This module knows TOML table headers, nothing of what the tables mean.

/// A table header line's name and whether it is an array-of-tables header: `[[run.file]]
/// # x` → `("run.file", true)`. `None` for any other line (keys, values, the rows of a
/// multi-line array).
fn header(line: &str) -> Option<(String, bool)> {
    let t = line.trim();
    let double = t.starts_with("[[");
    let open = if double { 2 } else { 1 };
    if !t.starts_with('[') {
        return None;
    }
    let rest = &t[open..];
    let close = if double { "]]" } else { "]" };
    let end = rest.find(close)?;
    let name: String = rest[..end].trim().to_string();
    let after = rest[end + close.len()..].trim();
    let plain = |c: char| c.is_ascii_alphanumeric() || "_-. \"'".contains(c);
    if name.is_empty() || !name.chars().all(plain) || !(after.is_empty() || after.starts_with('#'))
    {
        return None;
    }
    let name = name
        .split('.')
        .map(|p| p.trim().trim_matches('"').trim_matches('\''))
        .collect::<Vec<_>>()
        .join(".");
    Some((name, double))
}

/// The text with the `[[table]]` entries (and their sub-tables `[table.x]`, `[[table.x]]`)
/// whose 0-based index `keep` refuses left out.
pub fn filter_tables(text: &str, table: &str, keep: impl Fn(usize) -> bool) -> String {
    let sub = format!("{table}.");
    let mut out = String::with_capacity(text.len());
    // Index of the entry being copied or skipped; None outside the table.
    let mut current: Option<usize> = None;
    let mut count = 0usize;
    for line in text.split_inclusive('\n') {
        if let Some((name, double)) = header(line) {
            if name == table && double {
                current = Some(count);
                count += 1;
            } else if !name.starts_with(&sub) {
                current = None;
            }
        }
        if current.is_none_or(&keep) {
            out.push_str(line);
        }
    }
    out
}

/// The part of the text the model set-up depends on: everything but the runs and records.
pub fn setup_part(text: &str) -> String {
    let no_runs = filter_tables(text, "run", |_| false);
    filter_tables(&no_runs, "record", |_| false)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "[campaign]\nname = \"x\"\n\n[[run]]\nid = \"a\"\n[[run.file]]\npath = \"a.csv\"\n[run.file.columns]\n\"S\" = \"s\"\n\n# second run\n[[run]] # b\nid = \"b\"\nvalid = [\n  [1, 2],\n]\n[[ run . file ]]\npath = \"b.csv\"\n\n[[interval]]\nname = \"girder.E\"\n";

    #[test]
    fn runs_are_cut_out_verbatim() {
        let only_b = filter_tables(TEXT, "run", |i| i == 1);
        assert!(!only_b.contains("id = \"a\"") && !only_b.contains("a.csv"));
        assert!(only_b.contains("id = \"b\"") && only_b.contains("b.csv"));
        assert!(only_b.contains("[1, 2],"), "array rows are not headers");
        assert!(only_b.contains("[[interval]]\nname = \"girder.E\""));
        assert!(only_b.starts_with("[campaign]\nname = \"x\"\n"));
        assert_eq!(filter_tables(TEXT, "run", |_| true), TEXT);
        let none = setup_part(TEXT);
        assert!(!none.contains("[[run]]") && none.contains("[[interval]]"));
    }

    #[test]
    fn headers_are_recognised_and_values_are_not() {
        assert_eq!(header("[[run.file]] # x"), Some(("run.file".into(), true)));
        assert_eq!(header("  [ predict ]"), Some(("predict".into(), false)));
        assert_eq!(header("[1, 2],"), None);
        assert_eq!(header("[\"a\", \"b\"]"), None);
        assert_eq!(header("x = [1]"), None);
    }
}
