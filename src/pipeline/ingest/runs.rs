//! Runs in continuous records, and the sample rate a file really has.
//!
//! [`check_rate`] compares a sensor's declared `sample_rate_hz` with the median interval of
//! its time column (a declared 1000 Hz on 1024 Hz data is an error, not a silent 2.4 %
//! error in every gap flag and time step). [`detect`] finds crossings in a long record: a
//! threshold on one channel's departure from its moving baseline (in the channel's unit),
//! or on the summed response of every channel (each departure in units of its own noise),
//! widened by pre- and post-trigger times; nearby detections are merged. The windows are
//! listed for the engineer to name (`bridgebounds init`).
//!
//! A `[[record]]` with `[record.detect]` has its runs detected at ingest
//! ([`with_detected_runs`]) and, while it grows, by `watch` (the streaming detector of
//! [`super::detect`] fed each look's new samples; [`final_detections`] with
//! [`Finality::Growing`] is the same rule over a series read whole: only crossings that more
//! data can no longer change); both write them as `[[run]]` tables cut by their windows
//! ([`detected_run_tables`]), so `run` on the finished folder and `watch` during the day
//! judge the same windows; at ingest the record is read in one streaming pass
//! ([`super::detect`]), not whole. This module knows samples,
//! times and the manifest's run tables; it must not know file formats, the MCAP layout or
//! any physics.

use super::threshold::finished_detections;
pub(crate) use super::threshold::spec_of;
pub use super::threshold::{detect, median_interval_ns, DetectSpec, Detection};
use crate::campaign::{Campaign, Manifest, Record, RecordDetect, Sensor, SensorSeries};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// Relative difference between declared and measured rates that is accepted.
pub const RATE_TOLERANCE: f64 = 0.01;

/// A rate for a message: within 0.1 % of an integer, the integer; else to 1 mHz.
pub fn show_rate(hz: f64) -> String {
    if (hz - hz.round()).abs() < 1e-3 * hz.max(1.0) {
        format!("{}", hz.round())
    } else {
        format!("{}", (hz * 1e3).round() / 1e3)
    }
}

/// Checks a sensor's declared rate against its samples from `file`.
pub fn check_rate(sensor: &Sensor, s: &SensorSeries, file: &str) -> Result<(), String> {
    let Some(dt) = median_interval_ns(&s.log_time) else {
        return Ok(());
    };
    let measured = 1e9 / dt;
    let declared = sensor.sample_rate_hz;
    if (measured / declared - 1.0).abs() > RATE_TOLERANCE {
        return Err(format!(
            "sensor \"{}\" declares sample_rate_hz = {} but the time column of {file} gives {} Hz (median interval {:.6} ms): expected sample_rate_hz = {}",
            sensor.id,
            show_rate(declared),
            show_rate(measured),
            dt / 1e6,
            show_rate(measured)
        ));
    }
    Ok(())
}

/// Which detections of a record are taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finality {
    /// The record is finished: every crossing whose post-trigger time is in the data.
    Finished,
    /// The record is growing: only crossings that more data cannot change (the baseline
    /// window fixed by the rate, and past their last sample above the threshold the merge
    /// gap, the post-trigger time and half the baseline in the data;
    /// [`super::detect::StreamDetector::settled`]).
    Growing,
}

/// The series a record's detection runs on: the channel's, or every channel of the
/// record's first file (`files[k]` are the series of file k, by manifest slot).
pub fn detection_series<'a>(
    m: &Manifest,
    d: &RecordDetect,
    files: &[&'a [(usize, SensorSeries)]],
) -> Vec<&'a SensorSeries> {
    if d.channel == "sum" {
        // The first file's channels, the lead first (super::rows).
        let mut series: Vec<&SensorSeries> = files
            .first()
            .map(|f| f.iter().map(|(_, s)| s).collect())
            .unwrap_or_default();
        let starts: Vec<Option<u64>> = series.iter().map(|s| s.log_time.first().copied()).collect();
        super::rows::lead_first(&mut series, starts);
        return series;
    }
    let slot = m.sensors.iter().position(|s| s.id == d.channel);
    files
        .iter()
        .flat_map(|f| f.iter())
        .filter(|(k, _)| Some(*k) == slot)
        .map(|(_, s)| s)
        .take(1)
        .collect()
}

/// The record's crossings that are final under `finality`, in time order.
pub fn final_detections(
    m: &Manifest,
    d: &RecordDetect,
    series: &[&SensorSeries],
    finality: Finality,
) -> Vec<Detection> {
    if series.is_empty() {
        return Vec::new();
    }
    let spec = spec_of(m, d);
    let post = (d.post_s * 1e9) as u64;
    match finality {
        Finality::Finished => finished_detections(&spec, post, series),
        Finality::Growing => {
            // The rows complete in a record written in time order (super::rows).
            let mut det = super::detect::StreamDetector::new(spec, series.len(), d.post_s);
            let mut rows = super::rows::RowCursor::new(series.len());
            // A cursor at the first row has given none that a sample could come too late for.
            if rows.feed(series, false, |t, x| det.push(t, x)).is_err() {
                return Vec::new();
            }
            det.settled()
        }
    }
}

/// Seconds after `origin` as a run time (`"-1.5 s"`), exact to the nanosecond.
fn after(ns: u64, origin: u64) -> String {
    let d = ns as i128 - origin as i128;
    let sign = if d < 0 { "-" } else { "" };
    let a = d.unsigned_abs();
    format!("{sign}{}.{:09} s", a / 1_000_000_000, a % 1_000_000_000)
}

/// The `[[run]]` tables of detections `from..` of a record (`first` is the 1-based number
/// of `dets[0]`); detections overlapping a run the manifest lists in the record are left
/// out (that run is the crossing). The text is appended to the manifest's.
pub fn detected_run_tables(m: &Manifest, rec: &Record, dets: &[Detection], first: usize) -> String {
    let Some(d) = &rec.detect else {
        return String::new();
    };
    let listed: Vec<(u64, u64)> = m
        .runs
        .iter()
        .filter(|r| r.record.as_deref() == Some(rec.id.as_str()))
        .filter_map(|r| r.window_ns)
        .collect();
    let origin = rec.start.unix_ns();
    let offset = m.utc_offset();
    let mut out = String::new();
    for (k, x) in dets.iter().enumerate() {
        let n = first + k;
        if listed.iter().any(|&(a, b)| a <= x.to_ns && x.from_ns <= b) {
            continue;
        }
        let plan = d.plan.get(n - 1);
        let pick = |p: Option<&toml::Value>, dflt: &toml::Value| toml_value(p.unwrap_or(dflt));
        let id = plan
            .and_then(|p| p.id.clone())
            .unwrap_or_else(|| format!("{}-{n}", rec.id));
        let what = format!(
            "crossing {n} of record {}: above the threshold from {} to {}, peak {:.4}",
            rec.id,
            crate::campaign::time::format_ns(x.first_above_ns, offset),
            crate::campaign::time::format_ns(x.last_above_ns, offset),
            x.peak
        );
        let description = plan.and_then(|p| p.description.clone()).unwrap_or(what);
        let _ = write!(
            out,
            "\n# detected by [record.detect] of record \"{}\" (added at ingest; not in the manifest on disk)\n[[run]]\nid = {}\nrecord = {}\nwindow = [\"{}\", \"{}\"]\nlane = {}\ndirection = {}\nspeed = {}\ndescription = {}\n",
            rec.id,
            quoted(&id),
            quoted(&rec.id),
            after(x.from_ns, origin),
            after(x.to_ns, origin),
            pick(plan.and_then(|p| p.lane.as_ref()), &d.lane),
            pick(plan.and_then(|p| p.direction.as_ref()), &d.direction),
            pick(plan.and_then(|p| p.speed.as_ref()), &d.speed),
            quoted(&description),
        );
    }
    out
}

/// A TOML basic string (JSON's escapes are TOML's).
fn quoted(s: &str) -> String {
    serde_json::Value::String(s.to_string()).to_string()
}

/// A scalar TOML value as written in a manifest (the vehicle data of `[record.detect]`,
/// validated as a run's before they get here).
fn toml_value(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => quoted(s),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(x) => format!("{x:?}"),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Datetime(d) => d.to_string(),
        toml::Value::Array(a) => format!(
            "[{}]",
            a.iter().map(toml_value).collect::<Vec<_>>().join(", ")
        ),
        toml::Value::Table(t) => format!(
            "{{ {} }}",
            t.iter()
                .map(|(k, v)| format!("{} = {}", quoted(k), toml_value(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// The campaign with the runs its records detect (`[record.detect]`, finished records)
/// added as `[[run]]` tables to its manifest text; unchanged without detection. Each
/// record is read from disk in one streaming pass ([`super::detect::detect_in_record`]),
/// its samples spilled to `scratch` (a directory the caller removes) and released.
pub fn with_detected_runs(c: Campaign, scratch: &Path) -> Result<Campaign, super::IngestError> {
    let mut extra = String::new();
    for (ri, rec) in c.manifest.records.iter().enumerate() {
        if rec.detect.is_some() {
            let dets = super::detect::detect_in_record(&c, ri, scratch)?;
            extra.push_str(&detected_run_tables(&c.manifest, rec, &dets, 1));
        }
    }
    with_run_tables(c, extra)
}

/// The campaign with the detected runs' tables `extra` appended to its manifest text; an
/// error when it then has no run at all.
pub(crate) fn with_run_tables(c: Campaign, extra: String) -> Result<Campaign, super::IngestError> {
    if extra.is_empty() {
        if c.manifest.runs.is_empty() {
            return Err(super::IngestError::Format {
                path: c.manifest_display(),
                line: None,
                message: "no [[run]] listed and no crossing detected in the records (lower [record.detect].threshold, or list the runs with `bridgebounds init --detect`)".into(),
            });
        }
        return Ok(c);
    }
    let mut text = c.manifest_text.clone();
    if !text.ends_with('\n') {
        text.push('\n');
    }
    text.push_str(&extra);
    Ok(Campaign::from_text(c.dir, c.manifest_path, text)?)
}

/// The campaign with the runs its records detect, as [`with_detected_runs`],
/// and the records' files as parsed for it (spilled to `scratch`), for the ingest of those
/// runs: a record is read once.
pub(crate) fn with_detected_runs_parsed(
    c: Campaign,
    scratch: &Path,
) -> Result<(Campaign, BTreeMap<String, super::SpilledParse>), super::IngestError> {
    let mut extra = String::new();
    let mut parsed = BTreeMap::new();
    for (ri, rec) in c.manifest.records.iter().enumerate() {
        if rec.detect.is_none() {
            continue;
        }
        let files = super::detect::spill_record(&c, ri, scratch)?;
        let dets = super::detect::detect_in_files(&c, rec, &files)?;
        extra.push_str(&detected_run_tables(&c.manifest, rec, &dets, 1));
        parsed.extend(files);
    }
    Ok((with_run_tables(c, extra)?, parsed))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(n: usize, dt_ns: u64, f: impl Fn(f64) -> f64) -> SensorSeries {
        let mut s = SensorSeries::new("s", "strain", "m/m");
        for i in 0..n {
            let t = i as u64 * dt_ns;
            s.push(t, f(t as f64 / 1e9), 0, i as u32);
        }
        s
    }

    #[test]
    fn three_bumps_are_three_runs_and_a_spike_is_none() {
        let bump = |t: f64, c: f64| {
            if (t - c).abs() < 2.0 {
                50.0 * (1.0 - ((t - c) / 2.0).powi(2))
            } else {
                0.0
            }
        };
        let s = series(10_000, 100_000_000, |t| {
            // Sensor noise (the summed response weighs channels by it).
            0.05 * (t * 37.0).sin()
                + bump(t, 100.0)
                + bump(t, 400.0)
                + bump(t, 800.0)
                + if (t - 600.0).abs() < 0.05 { 90.0 } else { 0.0 }
        });
        let spec = DetectSpec {
            channel: Some(0),
            threshold: 10.0,
            pre_s: 5.0,
            post_s: 5.0,
            min_gap_s: 0.0,
            baseline_s: 60.0,
        };
        let d = detect(&[&s], &spec);
        assert_eq!(d.len(), 3, "{d:?}");
        assert!(
            (d[1].from_ns as f64 / 1e9 - 393.5).abs() < 1.0,
            "{:?}",
            d[1]
        );
        let sum = DetectSpec {
            channel: None,
            threshold: 50.0,
            ..spec
        };
        assert_eq!(detect(&[&s], &sum).len(), 3);
    }

    /// A long-format record of a 100 Hz gauge and a 20 Hz one, both noisy, three crossings:
    /// the summed response finds the three (the slower channel, without a sample in four
    /// rows of five, weighed by the noise of its own samples: with the empty rows counted,
    /// its σ was a thousandth of its peak, and its every sample a crossing).
    #[test]
    fn a_slower_channel_in_the_sum_weighs_by_its_own_samples() {
        let bump = |t: f64, c: f64| {
            if (t - c).abs() < 2.0 {
                30.0 * (1.0 - ((t - c) / 2.0).powi(2))
            } else {
                0.0
            }
        };
        let mut x = 5u64;
        let mut noise = move || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut fast, mut slow) = (
            SensorSeries::new("a", "strain", "m/m"),
            SensorSeries::new("b", "strain", "m/m"),
        );
        for i in 0..60_000u64 {
            let t = i as f64 / 100.0;
            let v = bump(t, 150.0) + bump(t, 300.0) + bump(t, 450.0);
            fast.push(i * 10_000_000, v + noise(), 0, i as u32);
            if i % 5 == 2 {
                slow.push(i * 10_000_000, v + noise(), 0, i as u32 / 5);
            }
        }
        let sum = DetectSpec {
            channel: None,
            threshold: 40.0,
            pre_s: 3.0,
            post_s: 3.0,
            min_gap_s: 0.0,
            baseline_s: 60.0,
        };
        let d = detect(&[&fast, &slow], &sum);
        assert_eq!(d.len(), 3, "{d:?}");
        for (x, c) in d.iter().zip([150.0, 300.0, 450.0]) {
            let mid = (x.first_above_ns + x.last_above_ns) as f64 / 2e9;
            assert!((mid - c).abs() < 0.5, "{x:?}");
        }
    }

    /// A record `day` of one strain gauge at 10 Hz whose runs are detected on it.
    const ONE_SENSOR_DAY: &str = r#"
[campaign]
name = "t"
start = "2026-05-03T10:00:00-05:00"
[bridge]
name = "b"
model = "b.toml"
[vehicle]
model = "v.toml"
[[sensor]]
id = "s"
kind = "strain"
girder = 1
span = 1
x = "1 m"
y = "0 m"
unit = "ue"
sample_rate_hz = 10
[[record]]
id = "day"
start = "2026-05-03T10:00:00-05:00"
[[record.file]]
path = "day.csv"
format = "csv-wide"
time_format = "relative-s"
[record.detect]
channel = "s"
threshold = 1
pre_s = 5
post_s = 2
lane = "3 m"
direction = "increasing-x"
speed = "10 m/s"
"#;

    /// A growing record never gives a detection the finished one does not give: at every
    /// length, the growing rule's detections are the first ones of the finished record,
    /// equal to the sample, and each crossing is taken once the record runs on past it.
    #[test]
    fn a_growing_record_takes_exactly_the_finished_records_crossings() {
        let bump = |t: f64, c: f64| {
            if (t - c).abs() < 1.0 {
                3.0 * (1.0 - (t - c).powi(2))
            } else {
                0.0
            }
        };
        // At 10 Hz the window is fixed once 5 001 intervals are in (500.1 s): the
        // crossings come after.
        let whole = series(9000, 100_000_000, |t| {
            0.01 * (t * 37.0).sin()
                + bump(t, 640.0)
                + bump(t, 643.0)
                + bump(t, 720.0)
                + bump(t, 850.0)
        });
        let m = crate::campaign::Manifest::from_toml_str(ONE_SENSOR_DAY, "m.toml").unwrap();
        for channel in ["s", "sum"] {
            let d: RecordDetect = toml::from_str(&format!(
                "channel = \"{channel}\"\nthreshold = {}\npre_s = 5\npost_s = 2\nbaseline_s = 20\nlane = \"l\"\ndirection = \"increasing-x\"\nspeed = \"10 m/s\"",
                // "s" in its unit (µε): 1 in the SI values of the series.
                if channel == "sum" { 30.0 } else { 1.0e6 }
            ))
            .unwrap();
            let finished = final_detections(&m, &d, &[&whole], Finality::Finished);
            // Bumps 3 s apart are one crossing (merge gap 7 s).
            assert_eq!(finished.len(), 3, "{channel}: {finished:?}");
            let mut taken_at = Vec::new();
            for n in (50..=whole.len()).step_by(7) {
                let part = whole.window(0, whole.log_time[n - 1] + 1);
                let growing = final_detections(&m, &d, &[&part], Finality::Growing);
                assert!(growing.len() <= finished.len());
                assert_eq!(
                    growing[..],
                    finished[..growing.len()],
                    "{channel} at {n} samples"
                );
                if taken_at.len() < growing.len() {
                    taken_at.push(part.log_time[n - 1] as f64 / 1e9);
                }
            }
            assert_eq!(
                taken_at.len(),
                3,
                "{channel}: every crossing taken while growing"
            );
            // Taken once the record holds the merge gap (7 s) and then half the baseline and
            // one sample (101 samples, 10.1 s) past the last sample above the threshold.
            for (at, x) in taken_at.iter().zip(&finished) {
                let need = x.last_above_ns as f64 / 1e9 + 7.0 + 10.1;
                assert!(
                    *at >= need - 1e-6 && *at < need + 0.8,
                    "{channel}: {at} vs {need}"
                );
            }
        }
    }

    #[test]
    fn a_wrong_declared_rate_is_named() {
        let s = series(2000, 976_563, |_| 0.0); // 1024 Hz
        let mut sensor: Sensor = toml::from_str(
            "id = \"s\"\nkind = \"strain\"\ngirder = 1\nspan = 1\nx = 1.0\ny = 0.0\nunit = \"ue\"\nsample_rate_hz = 1000",
        )
        .unwrap();
        let e = check_rate(&sensor, &s, "raw.txt").unwrap_err();
        assert!(
            e.contains("1000") && e.contains("1024 Hz") && e.contains("raw.txt"),
            "{e}"
        );
        sensor.sample_rate_hz = 1024.0;
        assert!(check_rate(&sensor, &s, "raw.txt").is_ok());
    }
}
