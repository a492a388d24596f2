//! The check's report as JUnit XML (one `<testsuite>` per run, one `<testcase>` per sensor),
//! written through a small XML writer that escapes every attribute and text and keeps the
//! elements balanced.
//!
//! It knows the [`CheckReport`] it renders and XML 1.0's rules for characters; nothing of how
//! the verdicts were reached.

use super::{CheckReport, SensorCheck};

/// Writes well-formed XML: elements opened and closed in order, attribute values and text
/// escaped, characters XML 1.0 does not allow dropped.
struct XmlWriter {
    out: String,
    open: Vec<&'static str>,
}

/// Where a piece of text goes: attribute values also escape the whitespace a parser would
/// otherwise normalise to a space.
#[derive(Clone, Copy, PartialEq)]
enum Context {
    Attribute,
    Text,
}

fn escape_into(out: &mut String, s: &str, ctx: Context) {
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' if ctx == Context::Attribute => out.push_str("&#10;"),
            '\t' if ctx == Context::Attribute => out.push_str("&#9;"),
            '\r' => out.push_str("&#13;"),
            '\n' | '\t' => out.push(ch),
            // Not allowed in XML 1.0 documents, not even as references.
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => {}
            c => out.push(c),
        }
    }
}

impl XmlWriter {
    fn new() -> Self {
        XmlWriter {
            out: String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"),
            open: Vec::new(),
        }
    }

    fn start_tag(&mut self, name: &str, attrs: &[(&str, &str)]) {
        for _ in 0..self.open.len() {
            self.out.push_str("  ");
        }
        self.out.push('<');
        self.out.push_str(name);
        for (k, v) in attrs {
            self.out.push(' ');
            self.out.push_str(k);
            self.out.push_str("=\"");
            escape_into(&mut self.out, v, Context::Attribute);
            self.out.push('"');
        }
    }

    /// `<name attrs…>` on its own line; closed by [`close`](Self::close).
    fn open(&mut self, name: &'static str, attrs: &[(&str, &str)]) {
        self.start_tag(name, attrs);
        self.out.push_str(">\n");
        self.open.push(name);
    }

    /// `<name attrs…/>`.
    fn empty(&mut self, name: &str, attrs: &[(&str, &str)]) {
        self.start_tag(name, attrs);
        self.out.push_str("/>\n");
    }

    /// `<name attrs…>text</name>` on one line.
    fn text_element(&mut self, name: &str, attrs: &[(&str, &str)], text: &str) {
        self.start_tag(name, attrs);
        self.out.push('>');
        escape_into(&mut self.out, text, Context::Text);
        self.out.push_str("</");
        self.out.push_str(name);
        self.out.push_str(">\n");
    }

    /// Closes the innermost open element.
    fn close(&mut self) {
        if let Some(name) = self.open.pop() {
            for _ in 0..self.open.len() {
                self.out.push_str("  ");
            }
            self.out.push_str("</");
            self.out.push_str(name);
            self.out.push_str(">\n");
        }
    }

    /// The document, every element closed.
    fn finish(mut self) -> String {
        while !self.open.is_empty() {
            self.close();
        }
        self.out
    }
}

/// The text of a failed sensor's `<failure>`: the figures behind the verdict.
fn failure_text(s: &SensorCheck) -> String {
    format!(
        "fraction inside {:.4}, peak {:?} in [{:?}, {:?}], tolerance {:e} ({}), worst exceedance {:e} at {}",
        s.fraction_inside,
        s.measured_peak,
        s.peak_lower,
        s.peak_upper,
        s.tolerance,
        s.noise_source,
        s.worst_exceedance,
        s.worst_exceedance_time.as_deref().unwrap_or("-")
    )
}

impl CheckReport {
    /// A JUnit XML report: one `<testsuite>` per run, one `<testcase>` per sensor; a sensor
    /// that did not pass has a `<failure>` of type `outside-bounds` or `cannot-judge`.
    pub fn to_junit(&self) -> String {
        let total: usize = self.runs.iter().map(|r| r.sensors.len()).sum();
        let failed: usize = self
            .runs
            .iter()
            .map(|r| r.sensors.iter().filter(|s| !s.passed()).count())
            .sum();
        let mut x = XmlWriter::new();
        x.open(
            "testsuites",
            &[
                ("name", &format!("bridgebounds check: {}", self.campaign)),
                ("tests", &total.to_string()),
                ("failures", &failed.to_string()),
            ],
        );
        let class_prefix = self.campaign.replace('.', "_");
        for r in &self.runs {
            let f = r.sensors.iter().filter(|s| !s.passed()).count();
            x.open(
                "testsuite",
                &[
                    ("name", &r.run),
                    ("tests", &r.sensors.len().to_string()),
                    ("failures", &f.to_string()),
                    ("errors", "0"),
                ],
            );
            let classname = format!("{class_prefix}.{}", r.run);
            for s in &r.sensors {
                let name = format!("{}/{}", s.sensor, s.quantity);
                let attrs = [("classname", classname.as_str()), ("name", name.as_str())];
                if s.passed() {
                    x.empty("testcase", &attrs);
                    continue;
                }
                x.open("testcase", &attrs);
                let kind = if s.verdict == "cannot judge" {
                    "cannot-judge"
                } else {
                    "outside-bounds"
                };
                x.text_element(
                    "failure",
                    &[("message", &s.message), ("type", kind)],
                    &failure_text(s),
                );
                x.close();
            }
            x.close();
        }
        x.finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn escaped(s: &str, ctx: Context) -> String {
        let mut o = String::new();
        escape_into(&mut o, s, ctx);
        o
    }

    #[test]
    fn markup_is_escaped_and_control_characters_dropped() {
        assert_eq!(
            escaped("a<b>&\"c\"'\u{1}\u{FFFF}", Context::Attribute),
            "a&lt;b&gt;&amp;&quot;c&quot;&apos;"
        );
        // In text, line breaks and tabs stay as they are.
        assert_eq!(
            escaped("\"a\"\n\tb<", Context::Text),
            "&quot;a&quot;\n\tb&lt;"
        );
    }

    #[test]
    fn whitespace_in_attributes_survives_normalisation() {
        assert_eq!(
            escaped("line 1\nline 2\tend\r", Context::Attribute),
            "line 1&#10;line 2&#9;end&#13;"
        );
    }

    #[test]
    fn elements_nest_indent_and_close() {
        let mut x = XmlWriter::new();
        x.open("a", &[("n", "1 & 2")]);
        x.empty("b", &[]);
        x.open("c", &[]);
        x.text_element("d", &[("k", "<v>")], "t & u");
        let doc = x.finish();
        assert_eq!(
            doc,
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
             <a n=\"1 &amp; 2\">\n  <b/>\n  <c>\n    <d k=\"&lt;v&gt;\">t &amp; u</d>\n  </c>\n</a>\n"
        );
    }
}
