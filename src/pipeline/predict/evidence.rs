//! The evidence of one run for its verdict: measured channels as the fit sees them, the joint
//! alignment, the baseline windows, and the in-box and free fits turned into store records.
//!
//! Steps, in the order `predict` calls them: [`measured_channels`] (valid samples, seconds
//! since the record's start), [`alignment_record`] (joint estimate of entry time and speed,
//! checked against a recorded entry), [`baselines`] (pre- and post-crossing windows that the
//! alignment places before the truck reaches the bridge and after it leaves), [`run_fits`]
//! (falsification: the box; calibration: free). This module turns numbers into records; the
//! numerics live in `interval::fit`.

use crate::campaign::{flags, SensorSeries};
use crate::interval::fit::{self, AlignSetup, Alignment, Channel, FitOptions, FitResult, FitRun};
use crate::interval::{Analysis, IntervalError};
use crate::store::records::{
    AlignmentRecord, AlignmentSource, FitRecord, FittedParameter, IdentifiabilityRecord,
    WeakDirectionRecord,
};

/// Valid samples of every sensor of a run as fit channels (time in s since `start_ns`).
/// `model_error[k]` is the model uncertainty of channel k (SI).
pub fn measured_channels(
    series: &[SensorSeries],
    start_ns: u64,
    noise: &[f64],
    model_error: &[f64],
) -> Vec<Channel> {
    series
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let mut ch = Channel {
                t: vec![],
                y: vec![],
                sigma: noise[k],
                model_error: model_error[k],
            };
            for i in 0..s.len() {
                if s.flags[i] & flags::INVALID == 0 && s.value[i].is_finite() {
                    ch.t.push((s.log_time[i] as f64 - start_ns as f64) * 1e-9);
                    ch.y.push(s.value[i]);
                }
            }
            ch
        })
        .collect()
}

/// The record span (s since start) covered by any channel.
pub fn record_span(chans: &[Channel]) -> (f64, f64) {
    let lo = chans
        .iter()
        .filter_map(|c| c.t.first())
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let hi = chans
        .iter()
        .filter_map(|c| c.t.last())
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// Turns an alignment (and a recorded entry time, s since start) into the store's record.
/// A recorded entry that the data confirm is "recorded-verified" and corrected by the data;
/// one that the data cannot check is used as recorded; without either, the run cannot be
/// aligned.
pub fn alignment_record(
    a: &Alignment,
    recorded_s: Option<f64>,
    start_ns: u64,
    sample_dt: f64,
) -> (AlignmentRecord, f64) {
    let identifiable = a.problem.is_empty();
    let (source, t0) = match (identifiable, recorded_s) {
        (true, Some(_)) => (AlignmentSource::RecordedVerified, a.t0),
        (true, None) => (AlignmentSource::Estimated, a.t0),
        (false, Some(r)) => (AlignmentSource::Recorded, r),
        (false, None) => (
            AlignmentSource::None,
            if a.t0.is_finite() { a.t0 } else { 0.0 },
        ),
    };
    let sigma = if identifiable { a.sigma_t0 } else { f64::NAN };
    // The envelope's time tolerance: 3 σ of the entry, at least half a sample interval.
    let tol = if identifiable {
        (3.0 * a.sigma_t0).max(0.5 * sample_dt)
    } else {
        0.5 * sample_dt
    };
    let entry_ns = (start_ns as f64 + t0 * 1e9).max(0.0) as u64;
    (
        AlignmentRecord {
            source,
            entry_ns,
            recorded_entry_ns: recorded_s.map(|r| (start_ns as f64 + r * 1e9).max(0.0) as u64),
            shift_s: recorded_s.filter(|_| identifiable).map(|r| a.t0 - r),
            sigma_entry_s: sigma,
            speed_factor: if identifiable { a.c } else { 1.0 },
            sigma_speed_factor: if identifiable { a.sigma_c } else { f64::NAN },
            explained: a.explained,
            time_tolerance_s: tol,
            problem: a.problem.clone(),
        },
        t0,
    )
}

/// Alignment set-up of a run.
pub fn align_setup(
    chans: &[Channel],
    speed: f64,
    crossing_s: f64,
    lead_s: f64,
    vehicle_length: f64,
) -> AlignSetup {
    AlignSetup {
        record: record_span(chans),
        speed,
        crossing_s,
        lead_s,
        vehicle_length,
        c_range: (0.9, 1.1),
        min_explained: 0.5,
    }
}

/// Baseline of one sensor from the windows before entry and after exit: (pre mean, pre
/// count, post mean, post count, centre times of the windows).
#[derive(Clone, Debug, Default)]
pub struct Baseline {
    pub pre: Option<(f64, usize, f64)>,
    pub post: Option<(f64, usize, f64)>,
    /// SD of the pre (or post) window about its mean (SI).
    pub sigma: Option<(f64, &'static str)>,
}

impl Baseline {
    /// Zero of the sensor at record time τ (s): the pre mean, drifting linearly to the post
    /// mean between the windows' centres.
    pub fn at(&self, tau: f64) -> f64 {
        match (self.pre, self.post) {
            (Some((a, _, ta)), Some((b, _, tb))) if tb > ta => {
                a + (b - a) * ((tau - ta) / (tb - ta)).clamp(0.0, 1.0)
            }
            (Some((a, _, _)), _) => a,
            (None, Some((b, _, _))) => b,
            (None, None) => 0.0,
        }
    }

    pub fn drift(&self) -> Option<f64> {
        Some(self.post?.0 - self.pre?.0)
    }
}

fn window_stats(ch: &Channel, from: f64, to: f64) -> Option<(f64, usize, f64, f64)> {
    let v: Vec<(f64, f64)> =
        ch.t.iter()
            .zip(&ch.y)
            .filter(|(t, _)| **t >= from && **t <= to)
            .map(|(t, y)| (*t, *y))
            .collect();
    if v.len() < 5 {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().map(|p| p.1).sum::<f64>() / n;
    let tc = v.iter().map(|p| p.0).sum::<f64>() / n;
    let sd = (v.iter().map(|p| (p.1 - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    Some((mean, v.len(), tc, sd))
}

/// Baselines of every channel: pre window [record start, entry − margin], post window
/// [exit + 1 s + margin, record end].
pub fn baselines(chans: &[Channel], entry_s: f64, exit_s: f64, margin_s: f64) -> Vec<Baseline> {
    chans
        .iter()
        .map(|ch| {
            let pre = window_stats(ch, f64::NEG_INFINITY, entry_s - margin_s);
            let post = window_stats(ch, exit_s + 1.0 + margin_s, f64::INFINITY);
            Baseline {
                pre: pre.map(|p| (p.0, p.1, p.2)),
                post: post.map(|p| (p.0, p.1, p.2)),
                sigma: pre
                    .map(|p| (p.3, "pre-crossing"))
                    .or(post.map(|p| (p.3, "post-crossing"))),
            }
        })
        .collect()
}

/// Restricts channels to the solved crossing window [from, to] (s since start).
pub fn windowed(chans: &[Channel], from: f64, to: f64) -> Vec<Channel> {
    chans
        .iter()
        .map(|c| c.samples_where(|t| t >= from && t <= to))
        .collect()
}

/// The in-box fit (falsification), then the free fit (calibration) from its result with the
/// parameters the in-box fit could not identify held at their in-box values.
pub fn run_fits(
    runs: &[FitRun],
    shared: Vec<bool>,
    smoothing_s: f64,
) -> Result<(FitResult, FitResult), IntervalError> {
    let np = runs[0].analysis.model.params.len();
    let boxed = fit::fit(
        runs,
        &vec![vec![0.0; np]; runs.len()],
        &FitOptions {
            in_box: true,
            max_iterations: 8,
            shared: shared.clone(),
            fixed: vec![false; np],
            smoothing_s,
        },
    )?;
    let fixed: Vec<bool> = (0..np)
        .map(|i| boxed.not_identifiable.contains(&i))
        .collect();
    // A converged in-box optimum strictly inside the box is a minimum of the same cost
    // without the box: the free fit would return it (it holds the same parameters fixed at
    // the same values), so it is taken as is — no solves, 0 iterations in its record.
    let interior = boxed.converged
        && boxed.runs.iter().all(|r| {
            r.lambda
                .iter()
                .enumerate()
                .all(|(i, l)| fixed[i] || l.abs() < 1.0 - 1e-6)
        });
    if interior {
        let mut free = boxed.clone();
        free.iterations = 0;
        free.solves = 0;
        return Ok((boxed, free));
    }
    // The free fit from the in-box optimum and from the midpoint; the better one is kept (a
    // bridge far outside the box can leave the in-box optimum in another basin).
    let opts = FitOptions {
        in_box: false,
        max_iterations: 10,
        shared,
        fixed,
        smoothing_s,
    };
    let from_box: Vec<Vec<f64>> = boxed.runs.iter().map(|r| r.lambda.clone()).collect();
    let from_mid = vec![vec![0.0; np]; runs.len()];
    let start = if fit::cost_at(runs, &from_mid, &opts)? < boxed.cost {
        from_mid
    } else {
        from_box
    };
    let free = fit::fit(runs, &start, &opts)?;
    Ok((boxed, free))
}

/// The store's record of run `r` of a fit.
pub fn fit_record(
    an: &Analysis,
    f: &FitResult,
    r: usize,
    in_box: bool,
    align_t0: f64,
    fixed: &[usize],
    smoothing_s: f64,
) -> FitRecord {
    let rf = &f.runs[r];
    let parameters = an
        .model
        .params
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let value = p.midpoint + p.radius * rf.lambda[i];
            let se = p.radius * rf.se_lambda[i];
            let identifiable = !f.not_identifiable.contains(&i);
            let m = p.midpoint;
            FittedParameter {
                name: p.name.clone(),
                value,
                se: if identifiable { se } else { f64::NAN },
                ratio: value / m,
                ratio_se: if identifiable { se / m.abs() } else { f64::NAN },
                ratio_lower: p.lower() / m,
                ratio_upper: p.upper() / m,
                inside: rf.lambda[i].abs() <= 1.0 + 1e-9,
                identifiable,
                fixed: fixed.contains(&i),
            }
        })
        .collect();
    FitRecord {
        in_box,
        converged: f.converged,
        iterations: f.iterations,
        solves: f.solves,
        parameters,
        entry_shift_s: rf.t0 - align_t0,
        speed_factor: rf.c,
        max_residual: rf.residuals.iter().map(|c| c.max_abs).collect(),
        rms_residual: rf.residuals.iter().map(|c| c.rms).collect(),
        quasi_static_residual: rf
            .residuals
            .iter()
            .map(|c| c.max_abs_quasi_static)
            .collect(),
        quasi_static_scale: rf.residuals.iter().map(|c| c.quasi_static_scale).collect(),
        window_samples: rf.residuals.iter().map(|c| c.window_samples).collect(),
        smoothing_s,
        identifiability: identifiability_record(an, &f.identifiability),
    }
}

/// The fit's identifiability with the parameters named.
pub fn identifiability_record(an: &Analysis, id: &fit::Identifiability) -> IdentifiabilityRecord {
    IdentifiabilityRecord {
        rank: id.rank,
        free: id.free,
        weak: id
            .weak
            .iter()
            .map(|w| WeakDirectionRecord {
                se: w.se,
                parameters: w
                    .weights
                    .iter()
                    .map(|&(i, x)| (an.model.params[i].name.clone(), x))
                    .collect(),
            })
            .collect(),
    }
}
