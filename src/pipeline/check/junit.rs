//! The check's report as JUnit XML (one `<testsuite>` per run, one `<testcase>` per sensor),
//! built on `quick-junit`'s data model and serializer (cargo-nextest's): it escapes every
//! attribute and text, drops the control characters XML 1.0 forbids and keeps the counts of
//! tests and failures from the cases themselves.
//!
//! It knows the [`CheckReport`] it renders; nothing of how the verdicts were reached.

use super::{CheckReport, SensorCheck, Verdict};
use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};

/// `s` without the two non-characters XML 1.0 forbids that `quick-junit` lets through
/// (it drops the forbidden control characters itself).
fn xml_chars(s: &str) -> String {
    s.chars()
        .filter(|c| !matches!(c, '\u{FFFE}' | '\u{FFFF}'))
        .collect()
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

/// One sensor's test case: a success, or a failure of type `outside-bounds` or `cannot-judge`
/// whose message is the check's and whose text gives the figures.
fn test_case(classname: &str, s: &SensorCheck) -> TestCase {
    let status = if s.passed() {
        TestCaseStatus::success()
    } else {
        let mut failure = TestCaseStatus::non_success(NonSuccessKind::Failure);
        let kind = if s.verdict == Verdict::CannotJudge {
            "cannot-judge"
        } else {
            "outside-bounds"
        };
        failure
            .set_message(xml_chars(&s.message))
            .set_type(kind)
            .set_description(xml_chars(&failure_text(s)));
        failure
    };
    let mut case = TestCase::new(xml_chars(&format!("{}/{}", s.sensor, s.quantity)), status);
    case.set_classname(xml_chars(classname));
    case
}

impl CheckReport {
    /// A JUnit XML report: one `<testsuite>` per run, one `<testcase>` per sensor; a sensor
    /// that did not pass has a `<failure>` of type `outside-bounds` or `cannot-judge`.
    pub fn to_junit(&self) -> String {
        let mut report = Report::new(xml_chars(&format!("bridgebounds check: {}", self.campaign)));
        let class_prefix = self.campaign.replace('.', "_");
        for r in &self.runs {
            let mut suite = TestSuite::new(xml_chars(&r.run));
            let classname = format!("{class_prefix}.{}", r.run);
            suite.add_test_cases(r.sensors.iter().map(|s| test_case(&classname, s)));
            report.add_test_suite(suite);
        }
        report
            .to_string()
            .expect("serialising XML into a String cannot fail")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::RunCheck;

    fn sensor(name: &str, passed: bool, message: &str) -> SensorCheck {
        SensorCheck {
            sensor: name.into(),
            verdict: if passed { Verdict::Pass } else { Verdict::Fail },
            message: message.into(),
            ..SensorCheck::default()
        }
    }

    #[test]
    fn markup_is_escaped_and_forbidden_characters_dropped() {
        let report = CheckReport {
            campaign: "c<1>".into(),
            runs: vec![RunCheck {
                run: "run \"1\"".into(),
                sensors: vec![
                    sensor("G1&D", true, ""),
                    sensor("G2", false, "peak 3 > 2 \u{1b}[31m\u{1}\u{FFFF}'x'"),
                ],
                ..RunCheck::default()
            }],
            ..CheckReport::default()
        };
        let xml = report.to_junit();
        assert!(xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>"));
        assert!(
            xml.contains("name=\"bridgebounds check: c&lt;1&gt;\""),
            "{xml}"
        );
        assert!(
            xml.contains("<testsuites name=\"bridgebounds check: c&lt;1&gt;\" tests=\"2\""),
            "{xml}"
        );
        assert_eq!(xml.matches("failures=\"1\"").count(), 2, "{xml}");
        assert!(xml.contains("name=\"run &quot;1&quot;\""), "{xml}");
        assert!(xml.contains("name=\"G1&amp;D/"), "{xml}");
        assert!(xml.contains("type=\"outside-bounds\""), "{xml}");
        assert!(
            xml.contains("message=\"peak 3 &gt; 2 &apos;x&apos;\""),
            "{xml}"
        );
        for forbidden in ['\u{1}', '\u{1b}', '\u{FFFF}'] {
            assert!(!xml.contains(forbidden), "{forbidden:?} in {xml}");
        }
    }
}
