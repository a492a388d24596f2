//! Verdicts of a predicted campaign, and their reports.
//!
//! [`check`] opens a file written by `predict` (after validating every CRC: a damaged file
//! is an error, never a pass), reads each run's typed [`PredictionRecord`] and judges it:
//!
//! - **tolerance** of each channel `tol = model error + z·σ`: the declared model error
//!   (`[check] model_error`, a fraction of the channel's predicted peak) and the noise σ
//!   (the manifest's, else the pre-crossing window's); `z` is the Šidák-corrected normal
//!   quantile for a 95 % family-wise level over every sample judged in the run (the
//!   threshold of error-domain model falsification, Goulet & Smith), or `--noise-sigmas`;
//! - **envelope**: the attained bounds, widened by the tolerance and, in time, to their
//!   extremes over t ± Δt (Δt: 3 σ of the alignment's entry time); a channel lies inside when
//!   at least `min_inside` (default 99 %) of its samples do and its peak lies within the
//!   widened peak bounds;
//! - **falsification**: the in-box fit explains the run when every channel's largest
//!   residual is within its tolerance;
//! - **verdict**: a run passes when it can be judged (alignment identifiable, data present),
//!   every channel lies inside its envelope and the in-box fit explains it. Each failure says
//!   why, and the free fit says which parameters explain it.
//!
//! Reports: [`CheckReport::table`] (terminal, values relative to the baseline),
//! [`CheckReport::to_json`], [`CheckReport::to_junit`] (one test case per run and sensor,
//! `junit`).
//! This module reads the store and its records; it knows nothing of how they were computed.

mod junit;

use crate::campaign::{flags, time::format_ns, Manifest};
use crate::store::records::{
    from_metadata, prediction_record_name, AlignmentSource, CampaignFitRecord, FitRecord,
    PredictionRecord, CAMPAIGN_RECORD,
};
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
    /// The file holds no predicted bounds, or their records are inconsistent.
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
    /// Noise multiple of the tolerance; `None`: the Šidák-corrected quantile.
    pub noise_sigmas: Option<f64>,
    /// Minimum fraction of samples inside the envelope.
    pub min_inside: f64,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            noise_sigmas: None,
            min_inside: 0.99,
        }
    }
}

/// The verdict of a sensor, a run or a campaign (written "pass", "fail", "cannot judge").
/// Nothing judged yet cannot be judged: the default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub enum Verdict {
    #[serde(rename = "pass")]
    Pass,
    #[serde(rename = "fail")]
    Fail,
    #[default]
    #[serde(rename = "cannot judge")]
    CannotJudge,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Verdict {
    pub fn as_str(&self) -> &'static str {
        match self {
            Verdict::Pass => "pass",
            Verdict::Fail => "fail",
            Verdict::CannotJudge => "cannot judge",
        }
    }
}

/// The evaluation of one sensor in one run (SI values; `unit` names their unit).
#[derive(Clone, Debug, Default, Serialize)]
pub struct SensorCheck {
    pub sensor: String,
    pub quantity: String,
    pub unit: String,
    pub verdict: Verdict,
    /// Why it failed (empty on a pass).
    pub message: String,
    /// Valid samples evaluated in the crossing window.
    pub samples: usize,
    pub inside: usize,
    pub fraction_inside: f64,
    pub noise_sigma: f64,
    /// `manifest`, `pre-crossing`, `post-crossing`, `differences` or `none`.
    pub noise_source: String,
    pub model_error: f64,
    /// model error + z·σ.
    pub tolerance: f64,
    pub measured_peak: Option<f64>,
    /// Measured peak minus the baseline at its time.
    pub measured_peak_change: Option<f64>,
    pub measured_peak_time: Option<String>,
    pub peak_lower: Option<f64>,
    pub peak_upper: Option<f64>,
    /// The same relative to the baseline.
    pub peak_lower_change: Option<f64>,
    pub peak_upper_change: Option<f64>,
    pub peak_inside: bool,
    /// Largest distance outside the time-tolerant envelope (0 when never outside).
    pub worst_exceedance: f64,
    pub worst_exceedance_time: Option<String>,
    /// Seconds since the entry of the worst exceedance.
    pub worst_exceedance_s: Option<f64>,
    /// Largest |measured − in-box fit| and whether it is within the tolerance.
    pub fit_residual: Option<f64>,
    /// The same for the quasi-static part (moving average over one period of the lowest
    /// vehicle or bridge frequency): what the falsification compares with the tolerance.
    pub fit_quasi_static_residual: Option<f64>,
    /// Its tolerance: the model error scaled as the smoothing scales the response, plus
    /// z·σ/√(samples per window).
    pub fit_tolerance: Option<f64>,
    pub fit_explains: Option<bool>,
    /// Inside the time-tolerant envelope (enough samples and the peak).
    pub inside_envelope: Option<bool>,
    pub baseline_offset: Option<f64>,
    pub drift: Option<f64>,
    /// Times (ns) of the samples counted outside the envelope, for the report's markers.
    #[serde(skip)]
    pub outside_ns: Vec<u64>,
    /// The envelope the samples were judged against, for the report's plots.
    #[serde(skip)]
    pub envelope: Option<JudgedEnvelope>,
}

/// The time-tolerant bounds widened by the tolerance, at the bounds' times (SI).
#[derive(Clone, Debug, Default)]
pub struct JudgedEnvelope {
    pub log_time: Vec<u64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl SensorCheck {
    pub fn passed(&self) -> bool {
        self.verdict == Verdict::Pass
    }
}

/// The evaluation of one run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RunCheck {
    pub run: String,
    pub verdict: Verdict,
    /// Why (empty on a pass).
    pub reasons: Vec<String>,
    pub entry_time: Option<String>,
    /// How the entry was fixed (`estimated`, `recorded-verified`, `recorded`, `none`).
    pub alignment: Option<AlignmentSource>,
    pub alignment_sigma_s: Option<f64>,
    pub alignment_explained: Option<f64>,
    pub entry_shift_from_recorded_s: Option<f64>,
    pub speed_factor: Option<f64>,
    /// Standard uncertainty of the speed factor.
    pub speed_factor_sigma: Option<f64>,
    pub time_tolerance_s: Option<f64>,
    /// Whether the alignment is identifiable (a run whose alignment is not cannot be
    /// judged), and why not.
    pub alignment_identifiable: bool,
    pub alignment_problem: String,
    /// The road the crossing was solved on and the time step (as predict recorded them).
    pub road: String,
    pub time_step: String,
    /// z of the noise part of the tolerance.
    pub noise_z: f64,
    pub fit_in_box: Option<FitRecord>,
    pub fit_free: Option<FitRecord>,
    /// "girder.E = 0.79 × midpoint ± 0.01, outside [0.853, 1.147]" for every free-fit
    /// parameter outside its interval.
    pub diagnosis: Vec<String>,
    pub notes: Vec<String>,
    pub sensors: Vec<SensorCheck>,
}

/// The whole check.
#[derive(Clone, Debug, Default, Serialize)]
pub struct CheckReport {
    pub file: PathBuf,
    pub campaign: String,
    pub synthetic: bool,
    pub verdict: Verdict,
    pub options: CheckOptions,
    pub model_error: Option<f64>,
    pub campaign_fit: Option<CampaignFitRecord>,
    pub runs: Vec<RunCheck>,
}

fn fmt_si(v: f64, unit: &str) -> String {
    match unit {
        "m" => format!("{:.3} mm", v * 1e3),
        "m/m" => format!("{:.1} µε", v * 1e6),
        u => format!("{v:.4e} {u}"),
    }
}

/// Standard normal quantile (Acklam's rational approximation, |error| < 1.2e-9).
pub fn normal_quantile(p: f64) -> f64 {
    let a = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383577518672690e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    let b = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    let c = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    let d = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let pl = 0.02425;
    if p < pl {
        let q = (-2.0 * p.ln()).sqrt();
        (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5])
            / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
    } else if p <= 1.0 - pl {
        let q = p - 0.5;
        let r = q * q;
        (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
            / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
    } else {
        -normal_quantile(1.0 - p)
    }
}

/// Šidák-corrected two-sided z for `n` comparisons at family-wise level 95 %.
pub fn sidak_z(n: usize) -> f64 {
    let n = n.max(1) as f64;
    // 1 − 0.95^(1/n), computed without cancellation.
    let p_each = -(0.95f64.ln() / n).exp_m1();
    normal_quantile(1.0 - p_each / 2.0)
}

fn validate(opts: &CheckOptions) -> Result<(), CheckError> {
    if let Some(z) = opts.noise_sigmas {
        if !(z >= 0.0 && z.is_finite()) {
            return Err(CheckError::Options(format!(
                "--noise-sigmas must be a non-negative number, found {z}"
            )));
        }
    }
    if !(0.0..=1.0).contains(&opts.min_inside) {
        return Err(CheckError::Options(format!(
            "--min-inside must lie in [0, 1], found {}",
            opts.min_inside
        )));
    }
    Ok(())
}

/// Judges every run of a predicted campaign file.
pub fn check(path: &Path, opts: &CheckOptions) -> Result<CheckReport, CheckError> {
    validate(opts)?;
    let shown = path.display().to_string();
    let (reader, _) = CampaignReader::open_verified(path)?;
    let m: &Manifest = reader.manifest();
    let mut bounds = Vec::new();
    for s in &m.sensors {
        bounds.push(reader.bounds_series(&s.id)?);
    }
    if bounds.iter().all(|b| b.is_none()) {
        return Err(CheckError::NotPredicted {
            path: shown,
            message: "no /bounds/… channels: run `bridgebounds predict` on it first".into(),
        });
    }
    let mut records = Vec::new();
    for run in reader.runs() {
        let name = prediction_record_name(&run.id);
        let rec: PredictionRecord = reader
            .metadata(&name)
            .ok_or_else(|| format!("no `{name}` record"))
            .and_then(from_metadata)
            .map_err(|e| CheckError::NotPredicted {
                path: shown.clone(),
                message: format!("run \"{}\": {e} (predicted by an older bridgebounds? run `bridgebounds predict` again)", run.id),
            })?;
        records.push(rec);
    }
    // Only the crossing windows are judged (envelope reads samples in [w0, w1]): read just
    // those, in one pass, instead of every sample of the recording.
    let windows: Vec<(u64, u64)> = records
        .iter()
        .map(|r| (r.window_ns.0, r.window_ns.1.saturating_add(1)))
        .collect();
    let series = reader.sensor_windows(&windows)?;
    let mut runs = Vec::new();
    let mut model_error = None;
    for ((run, rec), series) in reader.runs().iter().zip(&records).zip(&series) {
        model_error = Some(rec.model_error_fraction);
        runs.push(judge_run(m, run, rec, &bounds, series, opts));
    }
    let campaign_fit = reader
        .metadata(CAMPAIGN_RECORD)
        .and_then(|md| from_metadata(md).ok());
    let verdict = if runs.iter().any(|r| r.verdict == Verdict::Fail) {
        Verdict::Fail
    } else if runs.iter().any(|r| r.verdict != Verdict::Pass) {
        Verdict::CannotJudge
    } else {
        Verdict::Pass
    };
    Ok(CheckReport {
        file: path.to_path_buf(),
        campaign: m.campaign.name.clone(),
        synthetic: m.campaign.synthetic,
        verdict,
        options: *opts,
        model_error,
        campaign_fit,
        runs,
    })
}

/// The envelope widened in time: extremes of lower and upper over ±`half` samples' times.
fn time_tolerant(
    b: &crate::store::BoundsSeries,
    r: std::ops::Range<usize>,
    dt_ns: f64,
) -> (Vec<f64>, Vec<f64>) {
    let (lo, hi): (Vec<f64>, Vec<f64>) = r
        .clone()
        .map(|i| {
            let t = b.log_time[i] as f64;
            let a = b.log_time[r.clone()].partition_point(|&x| (x as f64) < t - dt_ns) + r.start;
            let z = b.log_time[r.clone()].partition_point(|&x| (x as f64) <= t + dt_ns) + r.start;
            let lo = b.lower[a..z.max(a + 1)]
                .iter()
                .cloned()
                .fold(f64::INFINITY, f64::min);
            let hi = b.upper[a..z.max(a + 1)]
                .iter()
                .cloned()
                .fold(f64::NEG_INFINITY, f64::max);
            (lo, hi)
        })
        .unzip();
    (lo, hi)
}

fn judge_run(
    m: &Manifest,
    run: &crate::store::RunRecord,
    rec: &PredictionRecord,
    bounds: &[Option<crate::store::BoundsSeries>],
    series: &[crate::campaign::SensorSeries],
    opts: &CheckOptions,
) -> RunCheck {
    let offset = m.utc_offset();
    let (w0, w1) = rec.window_ns;
    let entry_ns = rec.alignment.entry_ns;
    let total: usize = rec.sensors.iter().map(|s| s.samples).sum();
    let z = opts.noise_sigmas.unwrap_or_else(|| sidak_z(total));
    let dt_ns = rec.alignment.time_tolerance_s.max(0.0) * 1e9;
    let mut sensors = Vec::new();
    for (k, sensor) in m.sensors.iter().enumerate() {
        let sp = rec.sensors.get(k);
        let mut c = new_sensor_check(sensor, sp, z);
        if run.missing_sensors.contains(&sensor.id) {
            c.verdict = Verdict::Pass;
            c.message = "declared missing in this run; not evaluated".into();
            sensors.push(c);
            continue;
        }
        if let (Some(b), Some(sp)) = (&bounds[k], sp) {
            envelope(&mut c, b, &series[k], (w0, w1), dt_ns, sp, entry_ns, offset);
        } else {
            c.message = "no predicted bounds for this sensor".into();
            c.verdict = Verdict::CannotJudge;
        }
        if let (Some(f), false) = (&rec.fit_in_box, c.verdict == Verdict::CannotJudge) {
            fit_evidence(&mut c, f, m, k, z);
        }
        sensor_verdict(&mut c, opts);
        sensors.push(c);
    }
    let (verdict, reasons) = run_verdict(rec, &sensors);
    RunCheck {
        run: run.id.clone(),
        verdict,
        reasons,
        entry_time: Some(format_ns(entry_ns, offset)),
        alignment: Some(rec.alignment.source),
        alignment_sigma_s: Some(rec.alignment.sigma_entry_s).filter(|v| v.is_finite()),
        alignment_explained: Some(rec.alignment.explained),
        entry_shift_from_recorded_s: rec.alignment.shift_s,
        speed_factor: Some(rec.alignment.speed_factor),
        speed_factor_sigma: Some(rec.alignment.sigma_speed_factor).filter(|v| v.is_finite()),
        time_tolerance_s: Some(rec.alignment.time_tolerance_s),
        alignment_identifiable: rec.alignment.source != AlignmentSource::None,
        alignment_problem: rec.alignment.problem.clone(),
        road: rec.road.clone(),
        time_step: rec.time_step.clone(),
        noise_z: z,
        fit_in_box: rec.fit_in_box.clone(),
        fit_free: rec.fit_free.clone(),
        diagnosis: diagnosis(rec.fit_free.as_ref()),
        notes: rec.notes.clone(),
        sensors,
    }
}

/// What the in-box fit says of sensor `k`: its residuals and whether the fit explains the
/// record within the model error and the noise (`fit_explains`).
fn fit_evidence(c: &mut SensorCheck, f: &FitRecord, m: &Manifest, k: usize, z: f64) {
    let (Some(&r), Some(&q)) = (f.max_residual.get(k), f.quasi_static_residual.get(k)) else {
        return;
    };
    if !(q.is_finite() && c.samples > 0) {
        return;
    }
    let quantity = m.sensors[k].kind.quantity();
    // As the model error's floor (half the largest peak of the quantity), its scale is that
    // of the quantity's most smoothing-resistant channel.
    let scale = (0..m.sensors.len())
        .filter(|&j| m.sensors[j].kind.quantity() == quantity)
        .filter_map(|j| f.quasi_static_scale.get(j).copied())
        .filter(|v| v.is_finite())
        .fold(f64::NAN, f64::max);
    let scale = if scale.is_finite() { scale } else { 1.0 };
    let n = f
        .window_samples
        .get(k)
        .copied()
        .filter(|v| v.is_finite())
        .unwrap_or(1.0);
    c.fit_residual = Some(r);
    c.fit_quasi_static_residual = Some(q);
    c.fit_tolerance = Some(c.model_error * scale + z * c.noise_sigma / n.max(1.0).sqrt());
    c.fit_explains = c.fit_tolerance.map(|t| q <= t);
}

fn new_sensor_check(
    sensor: &crate::campaign::Sensor,
    sp: Option<&crate::store::records::SensorPredictionRecord>,
    z: f64,
) -> SensorCheck {
    let (sigma, source, me) = sp
        .map(|s| (s.noise_sigma, s.noise_source.clone(), s.model_error))
        .unwrap_or((0.0, "none".into(), 0.0));
    let sigma = if sigma.is_finite() { sigma } else { 0.0 };
    SensorCheck {
        sensor: sensor.id.clone(),
        quantity: sensor.kind.quantity().to_string(),
        unit: sensor.kind.si_unit().to_string(),
        verdict: Verdict::Fail,
        message: String::new(),
        samples: 0,
        inside: 0,
        fraction_inside: 0.0,
        noise_sigma: sigma,
        noise_source: source,
        model_error: me,
        tolerance: me + z * sigma,
        measured_peak: None,
        measured_peak_change: None,
        measured_peak_time: None,
        peak_lower: sp.map(|s| s.peak_lower),
        peak_upper: sp.map(|s| s.peak_upper),
        peak_lower_change: sp.map(|s| s.peak_lower - s.baseline_offset),
        peak_upper_change: sp.map(|s| s.peak_upper - s.baseline_offset),
        peak_inside: false,
        worst_exceedance: 0.0,
        worst_exceedance_time: None,
        worst_exceedance_s: None,
        fit_residual: None,
        fit_quasi_static_residual: None,
        fit_tolerance: None,
        fit_explains: None,
        inside_envelope: None,
        baseline_offset: sp.map(|s| s.baseline_offset),
        drift: sp.and_then(|s| s.drift),
        outside_ns: Vec::new(),
        envelope: None,
    }
}

/// Samples inside the time-tolerant envelope, the peak and the worst exceedance.
#[allow(clippy::too_many_arguments)]
fn envelope(
    c: &mut SensorCheck,
    b: &crate::store::BoundsSeries,
    s: &crate::campaign::SensorSeries,
    (w0, w1): (u64, u64),
    dt_ns: f64,
    sp: &crate::store::records::SensorPredictionRecord,
    entry_ns: u64,
    offset: crate::campaign::time::UtcOffset,
) {
    let tol = c.tolerance;
    let br = b.log_time.partition_point(|&t| t < w0)..b.log_time.partition_point(|&t| t <= w1);
    let (lo_t, hi_t) = time_tolerant(b, br.clone(), dt_ns);
    c.envelope = Some(JudgedEnvelope {
        log_time: b.log_time[br.clone()].to_vec(),
        lower: lo_t.iter().map(|v| v - tol).collect(),
        upper: hi_t.iter().map(|v| v + tol).collect(),
    });
    let sign = sp.peak_sign;
    let mut peak: Option<(f64, u64, f64)> = None;
    let mut worst: (f64, u64) = (0.0, 0);
    let mut judged: Option<(u64, u64)> = None;
    let mut nearest: Option<u64> = None;
    let mut j = s.range(w0, w1.saturating_add(1)).start;
    for (n, bi) in br.enumerate() {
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
        judged = Some((judged.map_or(t, |j| j.0), t));
        if let Some(at) = sp.peak_ns {
            if nearest.is_none_or(|n| n.abs_diff(at) > t.abs_diff(at)) {
                nearest = Some(t);
            }
        }
        let (lo, hi) = (lo_t[n], hi_t[n]);
        if v >= lo - tol && v <= hi + tol {
            c.inside += 1;
        } else {
            c.outside_ns.push(t);
        }
        let out = (lo - tol - v).max(v - hi - tol).max(0.0);
        if out > worst.0 {
            worst = (out, t);
        }
        if peak.is_none_or(|(p, _, _)| sign * v > sign * p) {
            peak = Some((v, t, b.midpoint[bi]));
        }
    }
    if c.samples == 0 {
        c.message = "no valid measured samples in the crossing window".into();
        c.verdict = Verdict::CannotJudge;
        return;
    }
    // Only a response that leaves its baseline has a peak to miss (a flat prediction's is
    // at the window's start).
    let rises = (sp.peak_midpoint - sp.baseline_offset).abs() > c.tolerance;
    if let (Some((first, last)), Some(at), Some(near), true) = (judged, sp.peak_ns, nearest, rises)
    {
        // The time tolerance and two of the sensor's own sample intervals.
        let interval = (last - first) / (c.samples as u64 - 1).max(1);
        let slack = dt_ns as u64 + 2 * interval;
        if let Some(why) = peak_not_recorded((first, last, near), at, slack, offset) {
            c.message = why;
            c.verdict = Verdict::CannotJudge;
            return;
        }
    }
    c.fraction_inside = c.inside as f64 / c.samples as f64;
    if let Some((p, t, _)) = peak {
        c.measured_peak = Some(p);
        c.measured_peak_change = Some(p - sp.baseline_offset);
        c.measured_peak_time = Some(format_ns(t, offset));
        c.peak_inside = p >= sp.peak_lower - tol && p <= sp.peak_upper + tol;
    }
    c.worst_exceedance = worst.0;
    if worst.0 > 0.0 {
        c.worst_exceedance_time = Some(format_ns(worst.1, offset));
        c.worst_exceedance_s = Some((worst.1 as f64 - entry_ns as f64) * 1e-9);
    }
}

/// Why a sensor whose valid samples in the crossing window run from `first` to `last`, the
/// one nearest the predicted peak at `at` being at `near`, cannot be judged: they do not
/// reach the peak, or have a gap there (an over-range or dead stretch), beyond `slack`.
/// Such a record (a file that stops as the truck comes on, a logger started late) would
/// pass on its quiet samples alone.
fn peak_not_recorded(
    (first, last, near): (u64, u64, u64),
    at: u64,
    slack: u64,
    offset: crate::campaign::time::UtcOffset,
) -> Option<String> {
    let when = |ns| format_ns(ns, offset);
    if last.saturating_add(slack) < at {
        Some(format!(
            "its valid samples in the crossing window end at {}, before the predicted peak at {}: the crossing is not in the record",
            when(last),
            when(at)
        ))
    } else if first > at.saturating_add(slack) {
        Some(format!(
            "its valid samples in the crossing window start at {}, after the predicted peak at {}: the crossing is not in the record",
            when(first),
            when(at)
        ))
    } else if near.abs_diff(at) > slack {
        Some(format!(
            "it has no valid sample near the predicted peak at {} (the nearest at {}): the peak is not in the record",
            when(at),
            when(near)
        ))
    } else {
        None
    }
}

fn sensor_verdict(c: &mut SensorCheck, opts: &CheckOptions) {
    if c.verdict == Verdict::CannotJudge {
        return;
    }
    let unit = c.unit.clone();
    let mut why = Vec::new();
    // The time-tolerant envelope judges every sample, the peak included; the peak test
    // against the peak bounds (which know no time tolerance) is reported, not voted.
    c.inside_envelope = Some(c.fraction_inside >= opts.min_inside);
    if c.fraction_inside < opts.min_inside {
        why.push(format!(
            "{:.1} % of samples inside the envelope ± {} (required {:.1} %)",
            100.0 * c.fraction_inside,
            fmt_si(c.tolerance, &unit),
            100.0 * opts.min_inside
        ));
    }
    if !c.peak_inside && !why.is_empty() {
        if let (Some(p), Some(lo), Some(hi)) = (
            c.measured_peak_change,
            c.peak_lower_change,
            c.peak_upper_change,
        ) {
            why.push(format!(
                "peak change {} outside the peak bounds [{}, {}] ± {}",
                fmt_si(p, &unit),
                fmt_si(lo, &unit),
                fmt_si(hi, &unit),
                fmt_si(c.tolerance, &unit)
            ));
        }
    }
    if c.fit_explains == Some(false) {
        why.push(format!(
            "no parameter set inside the intervals explains it: the best in-box fit misses its quasi-static part by {} (tolerance {})",
            fmt_si(c.fit_quasi_static_residual.unwrap_or(f64::NAN), &unit),
            fmt_si(c.fit_tolerance.unwrap_or(f64::NAN), &unit)
        ));
    }
    if why.is_empty() {
        c.verdict = Verdict::Pass;
    } else {
        if c.worst_exceedance > 0.0 {
            why.push(format!(
                "worst exceedance {} at {:+.3} s after entry",
                fmt_si(c.worst_exceedance, &unit),
                c.worst_exceedance_s.unwrap_or(f64::NAN)
            ));
        }
        c.verdict = Verdict::Fail;
        c.message = why.join("; ");
    }
}

fn run_verdict(rec: &PredictionRecord, sensors: &[SensorCheck]) -> (Verdict, Vec<String>) {
    if !rec.cannot_judge.is_empty() {
        return (Verdict::CannotJudge, vec![rec.cannot_judge.clone()]);
    }
    if rec.alignment.source == AlignmentSource::None {
        return (
            Verdict::CannotJudge,
            vec![format!(
                "alignment not identifiable: {}",
                rec.alignment.problem
            )],
        );
    }
    let mut reasons = Vec::new();
    let outside: Vec<&str> = sensors
        .iter()
        .filter(|s| s.inside_envelope == Some(false))
        .map(|s| s.sensor.as_str())
        .collect();
    if !outside.is_empty() {
        reasons.push(format!("outside the envelope: {}", outside.join(", ")));
    }
    let unexplained: Vec<&str> = sensors
        .iter()
        .filter(|s| s.fit_explains == Some(false))
        .map(|s| s.sensor.as_str())
        .collect();
    if !unexplained.is_empty() {
        reasons.push(format!(
            "not explainable by any parameter set inside the intervals: {}",
            unexplained.join(", ")
        ));
    }
    if rec.fit_in_box.is_none() {
        reasons.push("no in-box fit: the run cannot be falsified".into());
        return (Verdict::CannotJudge, reasons);
    }
    let undetermined: Vec<&str> = sensors
        .iter()
        .filter(|s| s.verdict == Verdict::CannotJudge)
        .map(|s| s.sensor.as_str())
        .collect();
    // A sensor declared missing is not judged either (it passes with no samples).
    let judged = sensors
        .iter()
        .filter(|s| s.verdict != Verdict::CannotJudge && s.samples > 0)
        .count();
    if reasons.is_empty() && !undetermined.is_empty() && judged == 0 {
        return (
            Verdict::CannotJudge,
            vec![format!(
                "no sensor could be judged ({})",
                undetermined.join(", ")
            )],
        );
    }
    if reasons.is_empty() {
        (Verdict::Pass, reasons)
    } else {
        (Verdict::Fail, reasons)
    }
}

/// One line per free-fit parameter outside its interval.
fn diagnosis(free: Option<&FitRecord>) -> Vec<String> {
    let Some(f) = free else { return vec![] };
    f.parameters
        .iter()
        .filter(|p| {
            !p.fixed
                && p.identifiable
                && (p.ratio < p.ratio_lower - 1e-9 || p.ratio > p.ratio_upper + 1e-9)
        })
        .map(|p| {
            format!(
                "{} = {:.3} × midpoint ± {:.3}, outside [{:.3}, {:.3}]",
                p.name, p.ratio, p.ratio_se, p.ratio_lower, p.ratio_upper
            )
        })
        .collect()
}

fn run_table(o: &mut String, r: &RunCheck) {
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| {
        v.filter(|x| x.is_finite())
            .map(f)
            .unwrap_or_else(|| "?".into())
    };
    let _ = writeln!(
        o,
        "\nrun {}: {}   entry {} ({})",
        r.run,
        r.verdict.as_str().to_uppercase(),
        r.entry_time.as_deref().unwrap_or("?"),
        r.alignment.map_or("?", |a| a.as_str()),
    );
    let _ = writeln!(
        o,
        "  alignment: {}; entry ± {} s (judged over ± {} s), explains {} of the signal, speed × {} ± {}",
        if r.alignment_identifiable {
            "identifiable".to_string()
        } else {
            format!("NOT identifiable ({})", r.alignment_problem)
        },
        opt(r.alignment_sigma_s, &|v| format!("{v:.3}")),
        opt(r.time_tolerance_s, &|v| format!("{v:.3}")),
        opt(r.alignment_explained, &|v| format!("{:.1} %", 100.0 * v)),
        opt(r.speed_factor, &|v| format!("{v:.4}")),
        opt(r.speed_factor_sigma, &|v| format!("{v:.4}")),
    );
    if !r.road.is_empty() {
        let _ = writeln!(o, "  road: {}", r.road);
    }
    if !r.time_step.is_empty() {
        let _ = writeln!(o, "  time step: {}", r.time_step);
    }
    for why in &r.reasons {
        let _ = writeln!(o, "  why: {why}");
    }
    for d in &r.diagnosis {
        let _ = writeln!(o, "  diagnosis (free fit): {d}");
    }
    for n in &r.notes {
        let _ = writeln!(o, "  note: {n}");
    }
    sensor_rows(o, &r.sensors);
}

/// The run's sensors as fixed-width rows: samples inside, tolerance, peak change and its
/// bounds, peak inside, the fit's quasi-static residual, the worst exceedance, the verdict.
fn sensor_rows(o: &mut String, sensors: &[SensorCheck]) {
    let _ = writeln!(
        o,
        "  {:<10} {:<10} {:>8} {:>11} {:>12} {:>25} {:>6} {:>11} {:>12}  verdict",
        "sensor",
        "quantity",
        "inside",
        "tolerance",
        "peak Δ",
        "peak bounds Δ",
        "in",
        "fit q-s",
        "worst exc."
    );
    for s in sensors {
        let peak = s
            .measured_peak_change
            .map(|p| fmt_si(p, &s.unit))
            .unwrap_or_else(|| "-".into());
        let pb = match (s.peak_lower_change, s.peak_upper_change) {
            (Some(a), Some(b)) => format!("[{}, {}]", fmt_si(a, &s.unit), fmt_si(b, &s.unit)),
            _ => "-".into(),
        };
        let _ = writeln!(
            o,
            "  {:<10} {:<10} {:>7.1}% {:>11} {:>12} {:>25} {:>6} {:>11} {:>12}  {}",
            s.sensor,
            s.quantity,
            100.0 * s.fraction_inside,
            fmt_si(s.tolerance, &s.unit),
            peak,
            pb,
            if s.peak_inside { "yes" } else { "NO" },
            s.fit_quasi_static_residual
                .map(|v| fmt_si(v, &s.unit))
                .unwrap_or_else(|| "-".into()),
            fmt_si(s.worst_exceedance, &s.unit),
            s.verdict.as_str().to_uppercase()
        );
    }
}

impl CheckReport {
    /// True when every sensor of every run passes.
    pub fn passed(&self) -> bool {
        self.verdict == Verdict::Pass
    }

    /// True when some run failed (exit code 1); a campaign with runs that cannot be judged
    /// and none failed exits with 2.
    pub fn failed(&self) -> bool {
        self.verdict == Verdict::Fail
    }

    /// A readable table, one line per run and sensor; values relative to the baseline.
    pub fn table(&self) -> String {
        let mut o = String::new();
        let _ = writeln!(
            o,
            "check of {} ({}{}): model error {}, noise z {}, pass when ≥ {:.0} % inside the envelope, the peak within its bounds and the in-box fit within the tolerance\nvalues are changes from each run's baseline (its zero offset and drift removed; `peak Δ`, `peak bounds Δ`); --json gives the absolute values too",
            self.file.display(),
            self.campaign,
            if self.synthetic { ", SYNTHETIC data" } else { "" },
            self.model_error.map(|e| format!("{:.1} % of each peak", 100.0 * e)).unwrap_or_else(|| "-".into()),
            self.options.noise_sigmas.map(|z| format!("{z}")).unwrap_or_else(|| "Šidák 95 %".into()),
            100.0 * self.options.min_inside
        );
        for r in &self.runs {
            run_table(&mut o, r);
        }
        if let Some(c) = &self.campaign_fit {
            let _ = writeln!(
                o,
                "\ncampaign fit of the bridge parameters to runs {}:",
                c.runs.join(", ")
            );
            for p in c
                .fit
                .parameters
                .iter()
                .filter(|p| p.identifiable && !p.name.starts_with("vehicle."))
            {
                let _ = writeln!(
                    o,
                    "  {} = {:.3} × midpoint ± {:.3} (interval [{:.3}, {:.3}])",
                    p.name, p.ratio, p.ratio_se, p.ratio_lower, p.ratio_upper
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
            "\noverall: {} ({} of {} sensor checks did not pass)",
            self.verdict.as_str().to_uppercase(),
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
}

#[cfg(test)]
mod tests {
    /// The samples must reach the predicted peak: not end before it, not start after it,
    /// no gap around it, each beyond the slack.
    #[test]
    fn a_peak_outside_the_samples_or_in_a_gap_is_not_recorded() {
        use super::peak_not_recorded as not;
        let z = crate::campaign::time::UtcOffset(0);
        let s = 1_000_000_000u64;
        assert_eq!(not((0, 10 * s, 5 * s), 5 * s, 20_000_000, z), None);
        // At the window's edges, within the slack.
        assert_eq!(
            not((0, 10 * s, 10 * s), 10 * s + 15_000_000, 20_000_000, z),
            None
        );
        let end = not((0, 4 * s, 4 * s), 5 * s, 20_000_000, z).unwrap();
        assert!(
            end.contains("end at") && end.contains("before the predicted peak"),
            "{end}"
        );
        let start = not((6 * s, 10 * s, 6 * s), 5 * s, 20_000_000, z).unwrap();
        assert!(
            start.contains("start at") && start.contains("after"),
            "{start}"
        );
        let gap = not((0, 10 * s, 4 * s), 5 * s, 20_000_000, z).unwrap();
        assert!(
            gap.contains("no valid sample near the predicted peak"),
            "{gap}"
        );
    }

    #[test]
    fn verdict_names_are_the_serialised_ones() {
        for v in [Verdict::Pass, Verdict::Fail, Verdict::CannotJudge] {
            assert_eq!(serde_json::to_value(v).unwrap(), v.as_str());
            assert_eq!(v.to_string(), v.as_str());
        }
    }

    use super::*;

    #[test]
    fn normal_quantile_and_sidak_match_tables() {
        assert!((normal_quantile(0.975) - 1.959964).abs() < 1e-6);
        assert!((normal_quantile(0.5)).abs() < 1e-12);
        assert!((normal_quantile(1e-6) + 4.753424).abs() < 1e-5);
        // one comparison: the plain two-sided 95 % quantile
        assert!((sidak_z(1) - 1.959964).abs() < 1e-6);
        // 1 − 0.95^(1/10) = 0.0051162 → z = 2.79963 (Python's statistics.NormalDist)
        assert!((sidak_z(10) - 2.799625).abs() < 1e-5);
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
                noise_sigmas: Some(-1.0),
                min_inside: 0.95,
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("--noise-sigmas"), "{e}");
        let e = check(
            Path::new("/nonexistent.mcap"),
            &CheckOptions {
                noise_sigmas: Some(3.0),
                min_inside: 1.5,
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("--min-inside"), "{e}");
    }
}
