//! Measured-vs-bounds evaluation of a predicted campaign, and its reports.
//!
//! [`check`] opens a file written by `predict` (after validating every CRC: a damaged file
//! is an error, never a pass) and evaluates, for every run and sensor, the samples inside the
//! run's crossing window (the span of its `/bounds/…` samples):
//!
//! - **tolerance** `tol = k·σ`, σ the sensor's noise: the manifest's `noise` when given
//!   (converted to SI), else the standard deviation of the valid pre-crossing samples (run
//!   start to the entry); `k` = `noise_sigmas` (default 3);
//! - **fraction inside**: valid samples with `lower − tol ≤ value ≤ upper + tol`;
//! - **peak**: the measured extreme in the direction of the predicted peak (minimum for a
//!   downward deflection), and whether it lies in `[peak_lower − tol, peak_upper + tol]`;
//! - **worst exceedance**: the largest distance of a sample outside `[lower, upper]` (without
//!   the tolerance; 0 when every sample is inside), with its time (RFC 3339 in the campaign's
//!   offset, and seconds since the entry);
//! - **verdict**: pass when the fraction inside ≥ `min_inside` (default 0.95) and the peak
//!   lies inside its bounds.
//!
//! The baseline is already in the bounds (see `predict`), so raw values are compared as
//! stored. Reports: [`CheckReport::table`] (terminal), [`CheckReport::to_json`],
//! [`CheckReport::to_junit`] (one test case per run and sensor).
//!
//! This module reads the store and the `predict.<run>` metadata; it knows nothing of the
//! physics or of how the bounds were computed.

use crate::campaign::{flags, time::format_ns, Manifest};
use crate::store::{CampaignReader, StoreError};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Errors of the check stage.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// The file cannot be read, or its CRCs or structure are invalid.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The file holds no predicted bounds, or their metadata are inconsistent.
    #[error("{path}: {message}")]
    NotPredicted { path: String, message: String },
    /// Bad options.
    #[error("{0}")]
    Options(String),
}

impl CheckError {
    /// True when the file is damaged (CRC or structure): reported as invalid data.
    pub fn is_invalid_data(&self) -> bool {
        matches!(self, CheckError::Store(e) if e.is_invalid_data())
    }
}

/// Options of the check.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct CheckOptions {
    /// Tolerance in noise standard deviations.
    pub noise_sigmas: f64,
    /// Minimum fraction of samples inside the bounds for a pass.
    pub min_inside: f64,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            noise_sigmas: 3.0,
            min_inside: 0.95,
        }
    }
}

/// The evaluation of one sensor in one run (SI values; `unit` names their unit).
#[derive(Clone, Debug, Serialize)]
pub struct SensorCheck {
    pub sensor: String,
    pub quantity: String,
    pub unit: String,
    /// "pass" or "fail".
    pub verdict: String,
    /// Why it failed (empty on a pass).
    pub message: String,
    /// Valid samples evaluated in the crossing window.
    pub samples: usize,
    pub inside: usize,
    pub fraction_inside: f64,
    pub noise_sigma: f64,
    /// `manifest`, `pre-crossing` or `none`.
    pub noise_source: String,
    pub tolerance: f64,
    pub measured_peak: Option<f64>,
    pub measured_peak_time: Option<String>,
    pub peak_lower: Option<f64>,
    pub peak_upper: Option<f64>,
    pub peak_inside: bool,
    /// Largest distance outside [lower, upper] (0 when never outside).
    pub worst_exceedance: f64,
    pub worst_exceedance_time: Option<String>,
    /// Seconds since the entry of the worst exceedance.
    pub worst_exceedance_s: Option<f64>,
    /// Pre-crossing mean that `predict` took as the zero (already in the bounds).
    pub baseline_offset: Option<f64>,
    /// Post-crossing mean − pre-crossing mean, as `predict` measured it.
    pub drift: Option<f64>,
}

impl SensorCheck {
    pub fn passed(&self) -> bool {
        self.verdict == "pass"
    }
}

/// The evaluation of one run.
#[derive(Clone, Debug, Serialize)]
pub struct RunCheck {
    pub run: String,
    pub verdict: String,
    pub entry_time: Option<String>,
    pub alignment: Option<String>,
    pub sensors: Vec<SensorCheck>,
}

/// The whole check.
#[derive(Clone, Debug, Serialize)]
pub struct CheckReport {
    pub file: PathBuf,
    pub campaign: String,
    pub synthetic: bool,
    pub verdict: String,
    pub options: CheckOptions,
    pub runs: Vec<RunCheck>,
}

fn num(md: &std::collections::BTreeMap<String, String>, key: &str) -> Option<f64> {
    md.get(key).and_then(|v| v.parse().ok())
}

fn fmt_si(v: f64, unit: &str) -> String {
    match unit {
        "m" => format!("{:.3} mm", v * 1e3),
        "m/m" => format!("{:.1} µε", v * 1e6),
        u => format!("{v:.4e} {u}"),
    }
}

/// Evaluates every run and sensor of a predicted campaign file.
pub fn check(path: &Path, opts: &CheckOptions) -> Result<CheckReport, CheckError> {
    if !(opts.noise_sigmas >= 0.0 && opts.noise_sigmas.is_finite()) {
        return Err(CheckError::Options(format!(
            "--noise-sigmas must be a non-negative number, found {}",
            opts.noise_sigmas
        )));
    }
    if !(0.0..=1.0).contains(&opts.min_inside) {
        return Err(CheckError::Options(format!(
            "--min-inside must lie in [0, 1], found {}",
            opts.min_inside
        )));
    }
    let shown = path.display().to_string();
    let (reader, _) = CampaignReader::open_verified(path)?;
    let m: &Manifest = reader.manifest();
    let offset = m.utc_offset();
    let mut bounds = Vec::new();
    let mut any = false;
    for s in &m.sensors {
        let b = reader.bounds_series(&s.id)?;
        any |= b.is_some();
        bounds.push(b);
    }
    if !any {
        return Err(CheckError::NotPredicted {
            path: shown,
            message: "no /bounds/… channels: run `bridgebounds predict` on it first".into(),
        });
    }
    let series = reader.all_sensor_series()?;
    let mut runs = Vec::new();
    for run in reader.runs() {
        let md = reader
            .metadata(&crate::predict::run_record_name(&run.id))
            .cloned()
            .unwrap_or_default();
        let entry_ns = md
            .get("entry_ns")
            .and_then(|v| v.parse::<u64>().ok())
            .or(run.entry_time_ns);
        let (w0, w1) = match (
            md.get("window_start_ns")
                .and_then(|v| v.parse::<u64>().ok()),
            md.get("window_end_ns").and_then(|v| v.parse::<u64>().ok()),
        ) {
            (Some(a), Some(b)) => (a, b),
            _ => (run.start_ns, run.end_ns),
        };
        let mut sensors = Vec::new();
        for (k, sensor) in m.sensors.iter().enumerate() {
            let unit = sensor.kind.si_unit().to_string();
            let mut c = SensorCheck {
                sensor: sensor.id.clone(),
                quantity: sensor.kind.quantity().to_string(),
                unit: unit.clone(),
                verdict: "fail".into(),
                message: String::new(),
                samples: 0,
                inside: 0,
                fraction_inside: 0.0,
                noise_sigma: 0.0,
                noise_source: "none".into(),
                tolerance: 0.0,
                measured_peak: None,
                measured_peak_time: None,
                peak_lower: num(&md, &format!("{}.peak_lower", sensor.id)),
                peak_upper: num(&md, &format!("{}.peak_upper", sensor.id)),
                peak_inside: false,
                worst_exceedance: 0.0,
                worst_exceedance_time: None,
                worst_exceedance_s: None,
                baseline_offset: num(&md, &format!("{}.baseline_offset", sensor.id)),
                drift: num(&md, &format!("{}.drift", sensor.id)),
            };
            if run.missing_sensors.contains(&sensor.id) {
                c.verdict = "pass".into();
                c.message = "declared missing in this run; not evaluated".into();
                sensors.push(c);
                continue;
            }
            let s = &series[k];
            // Noise.
            if let Some(n) = sensor.noise {
                c.noise_sigma = n.abs() * sensor.data_unit().to_si();
                c.noise_source = "manifest".into();
            } else if let Some(e) = entry_ns {
                let r = s.range(run.start_ns, e);
                let v: Vec<f64> = r
                    .filter(|&i| s.flags[i] & flags::INVALID == 0 && s.value[i].is_finite())
                    .map(|i| s.value[i])
                    .collect();
                if v.len() >= 10 {
                    let mean = v.iter().sum::<f64>() / v.len() as f64;
                    let var =
                        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
                    c.noise_sigma = var.sqrt();
                    c.noise_source = "pre-crossing".into();
                }
            }
            c.tolerance = opts.noise_sigmas * c.noise_sigma;
            let tol = c.tolerance;
            let Some(b) = &bounds[k] else {
                c.message = "no predicted bounds for this sensor".into();
                sensors.push(c);
                continue;
            };
            let br =
                b.log_time.partition_point(|&t| t < w0)..b.log_time.partition_point(|&t| t <= w1);
            let sign = num(&md, &format!("{}.peak_sign", sensor.id)).unwrap_or(-1.0);
            let mut peak: Option<(f64, u64)> = None;
            let mut worst: (f64, u64) = (0.0, 0);
            let mut j = s.range(w0, w1.saturating_add(1)).start;
            for bi in br {
                let t = b.log_time[bi];
                while j < s.len() && s.log_time[j] < t {
                    j += 1;
                }
                if j >= s.len() || s.log_time[j] != t {
                    continue;
                }
                let v = s.value[j];
                if !v.is_finite() || s.flags[j] & flags::INVALID != 0 {
                    continue;
                }
                c.samples += 1;
                let (lo, hi) = (b.lower[bi], b.upper[bi]);
                if v >= lo - tol && v <= hi + tol {
                    c.inside += 1;
                }
                let out = (lo - v).max(v - hi).max(0.0);
                if out > worst.0 {
                    worst = (out, t);
                }
                if peak.is_none_or(|(p, _)| sign * v > sign * p) {
                    peak = Some((v, t));
                }
            }
            if c.samples == 0 {
                c.message = "no valid measured samples in the crossing window".into();
                sensors.push(c);
                continue;
            }
            c.fraction_inside = c.inside as f64 / c.samples as f64;
            if let Some((p, t)) = peak {
                c.measured_peak = Some(p);
                c.measured_peak_time = Some(format_ns(t, offset));
                c.peak_inside = match (c.peak_lower, c.peak_upper) {
                    (Some(lo), Some(hi)) => p >= lo - tol && p <= hi + tol,
                    _ => false,
                };
            }
            c.worst_exceedance = worst.0;
            if worst.0 > 0.0 {
                c.worst_exceedance_time = Some(format_ns(worst.1, offset));
                c.worst_exceedance_s = entry_ns.map(|e| (worst.1 as f64 - e as f64) * 1e-9);
            }
            let mut why = Vec::new();
            if c.fraction_inside < opts.min_inside {
                why.push(format!(
                    "{:.1} % of samples inside the bounds ± {} (required {:.1} %)",
                    100.0 * c.fraction_inside,
                    fmt_si(tol, &unit),
                    100.0 * opts.min_inside
                ));
            }
            if !c.peak_inside {
                why.push(match (c.measured_peak, c.peak_lower, c.peak_upper) {
                    (Some(p), Some(lo), Some(hi)) => format!(
                        "measured peak {} outside the peak bounds [{}, {}] ± {}",
                        fmt_si(p, &unit),
                        fmt_si(lo, &unit),
                        fmt_si(hi, &unit),
                        fmt_si(tol, &unit)
                    ),
                    _ => "no peak bounds recorded for this run".into(),
                });
            }
            if why.is_empty() {
                c.verdict = "pass".into();
            } else {
                if c.worst_exceedance > 0.0 {
                    why.push(format!(
                        "worst exceedance {} at {:+.3} s after entry",
                        fmt_si(c.worst_exceedance, &unit),
                        c.worst_exceedance_s.unwrap_or(f64::NAN)
                    ));
                }
                c.message = why.join("; ");
            }
            sensors.push(c);
        }
        let verdict = if sensors.iter().all(|s| s.passed()) {
            "pass"
        } else {
            "fail"
        };
        runs.push(RunCheck {
            run: run.id.clone(),
            verdict: verdict.into(),
            entry_time: entry_ns.map(|e| format_ns(e, offset)),
            alignment: md.get("alignment").cloned(),
            sensors,
        });
    }
    let verdict = if runs.iter().all(|r| r.verdict == "pass") {
        "pass"
    } else {
        "fail"
    };
    Ok(CheckReport {
        file: path.to_path_buf(),
        campaign: m.campaign.name.clone(),
        synthetic: m.campaign.synthetic,
        verdict: verdict.into(),
        options: *opts,
        runs,
    })
}

fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 && c != '\n' && c != '\t' => {}
            c => o.push(c),
        }
    }
    o
}

impl CheckReport {
    /// True when every sensor of every run passes.
    pub fn passed(&self) -> bool {
        self.verdict == "pass"
    }

    /// A readable table, one line per run and sensor.
    pub fn table(&self) -> String {
        let mut o = String::new();
        let _ = writeln!(
            o,
            "check of {} ({}{}): tolerance {} noise σ, pass when ≥ {:.0} % inside and the peak within its bounds",
            self.file.display(),
            self.campaign,
            if self.synthetic { ", SYNTHETIC data" } else { "" },
            self.options.noise_sigmas,
            100.0 * self.options.min_inside
        );
        for r in &self.runs {
            let _ = writeln!(
                o,
                "\nrun {}: {}   entry {} ({})",
                r.run,
                r.verdict.to_uppercase(),
                r.entry_time.as_deref().unwrap_or("?"),
                r.alignment.as_deref().unwrap_or("?")
            );
            let _ = writeln!(
                o,
                "  {:<10} {:<10} {:>8} {:>11} {:>12} {:>25} {:>6} {:>12} {:>9}  verdict",
                "sensor",
                "quantity",
                "inside",
                "tolerance",
                "peak",
                "peak bounds",
                "in",
                "worst exc.",
                "at [s]"
            );
            for s in &r.sensors {
                let peak = s
                    .measured_peak
                    .map(|p| fmt_si(p, &s.unit))
                    .unwrap_or_else(|| "-".into());
                let pb = match (s.peak_lower, s.peak_upper) {
                    (Some(a), Some(b)) => {
                        format!("[{}, {}]", fmt_si(a, &s.unit), fmt_si(b, &s.unit))
                    }
                    _ => "-".into(),
                };
                let at = s
                    .worst_exceedance_s
                    .map(|t| format!("{t:+.2}"))
                    .unwrap_or_else(|| "-".into());
                let _ = writeln!(
                    o,
                    "  {:<10} {:<10} {:>7.1}% {:>11} {:>12} {:>25} {:>6} {:>12} {:>9}  {}",
                    s.sensor,
                    s.quantity,
                    100.0 * s.fraction_inside,
                    fmt_si(s.tolerance, &s.unit),
                    peak,
                    pb,
                    if s.peak_inside { "yes" } else { "NO" },
                    fmt_si(s.worst_exceedance, &s.unit),
                    at,
                    s.verdict.to_uppercase()
                );
            }
        }
        let n: usize = self.runs.iter().map(|r| r.sensors.len()).sum();
        let failed: usize = self
            .runs
            .iter()
            .map(|r| r.sensors.iter().filter(|s| !s.passed()).count())
            .sum();
        let _ = writeln!(
            o,
            "\noverall: {} ({} of {} sensor checks failed)",
            self.verdict.to_uppercase(),
            failed,
            n
        );
        o
    }

    /// The report as JSON: `{verdict, options, runs: [{run, verdict, sensors: [{sensor,
    /// verdict, fraction_inside, …}]}]}`.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("the report serialises")
    }

    /// A JUnit XML report: one `<testsuite>` per run, one `<testcase>` per sensor.
    pub fn to_junit(&self) -> String {
        let mut o = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let total: usize = self.runs.iter().map(|r| r.sensors.len()).sum();
        let failed: usize = self
            .runs
            .iter()
            .map(|r| r.sensors.iter().filter(|s| !s.passed()).count())
            .sum();
        let _ = writeln!(
            o,
            "<testsuites name=\"bridgebounds check: {}\" tests=\"{total}\" failures=\"{failed}\">",
            xml_escape(&self.campaign)
        );
        for r in &self.runs {
            let f = r.sensors.iter().filter(|s| !s.passed()).count();
            let _ = writeln!(
                o,
                "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{f}\" errors=\"0\">",
                xml_escape(&r.run),
                r.sensors.len()
            );
            for s in &r.sensors {
                let name = format!("{}/{}", s.sensor, s.quantity);
                let _ = write!(
                    o,
                    "    <testcase classname=\"{}.{}\" name=\"{}\"",
                    xml_escape(&self.campaign.replace('.', "_")),
                    xml_escape(&r.run),
                    xml_escape(&name)
                );
                if s.passed() {
                    o.push_str("/>\n");
                } else {
                    let _ = writeln!(
                        o,
                        ">\n      <failure message=\"{}\" type=\"outside-bounds\">{}</failure>\n    </testcase>",
                        xml_escape(&s.message),
                        xml_escape(&format!(
                            "fraction inside {:.4}, peak {:?} in [{:?}, {:?}], tolerance {:e} ({}), worst exceedance {:e} at {}",
                            s.fraction_inside,
                            s.measured_peak,
                            s.peak_lower,
                            s.peak_upper,
                            s.tolerance,
                            s.noise_source,
                            s.worst_exceedance,
                            s.worst_exceedance_time.as_deref().unwrap_or("-")
                        ))
                    );
                }
            }
            o.push_str("  </testsuite>\n");
        }
        o.push_str("</testsuites>\n");
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xml_escape_escapes_markup_and_drops_control_characters() {
        assert_eq!(
            xml_escape("a<b>&\"c\"'\u{1}"),
            "a&lt;b&gt;&amp;&quot;c&quot;&apos;"
        );
    }

    #[test]
    fn si_values_are_shown_in_engineering_units() {
        assert_eq!(fmt_si(-1.5e-3, "m"), "-1.500 mm");
        assert_eq!(fmt_si(6.25e-5, "m/m"), "62.5 µε");
    }

    #[test]
    fn bad_options_are_rejected_before_reading() {
        let e = check(
            Path::new("/nonexistent.mcap"),
            &CheckOptions {
                noise_sigmas: -1.0,
                min_inside: 0.95,
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("--noise-sigmas"), "{e}");
        let e = check(
            Path::new("/nonexistent.mcap"),
            &CheckOptions {
                noise_sigmas: 3.0,
                min_inside: 1.5,
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("--min-inside"), "{e}");
    }
}
