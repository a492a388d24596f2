//! Runs in continuous records, and the sample rate a file really has.
//!
//! [`check_rate`] compares a sensor's declared `sample_rate_hz` with the median interval of
//! its time column (a declared 1000 Hz on 1024 Hz data is an error, not a silent 2.4 %
//! error in every gap flag and time step). [`detect`] finds crossings in a long record: a
//! threshold on one channel's departure from its moving baseline (in the channel's unit),
//! or on the summed response of every channel (each departure in units of its own noise),
//! widened by pre- and post-trigger times; nearby detections are merged. The windows are
//! listed for the engineer to name (`bridgebounds init`). This module knows samples and
//! times; it must not know file formats, the MCAP layout or any physics.

use crate::campaign::{Sensor, SensorSeries};

/// Relative difference between declared and measured rates that is accepted.
pub const RATE_TOLERANCE: f64 = 0.01;

/// Median of the first (up to) 10 000 sample intervals, ns.
pub fn median_interval_ns(t: &[u64]) -> Option<f64> {
    let n = t.len().min(10_001);
    if n < 3 {
        return None;
    }
    let mut d: Vec<u64> = t[..n]
        .windows(2)
        .map(|w| w[1].saturating_sub(w[0]))
        .collect();
    d.sort_unstable();
    Some(d[d.len() / 2] as f64)
}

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

/// What to detect on and how.
#[derive(Debug, Clone)]
pub struct DetectSpec {
    /// Index of the channel in the series given to [`detect`]; `None`: the summed response.
    pub channel: Option<usize>,
    /// Channel: departure from the baseline in the channel's values; sum: in noise σ.
    pub threshold: f64,
    pub pre_s: f64,
    pub post_s: f64,
    /// Detections closer than this are one run (default: pre + post).
    pub min_gap_s: f64,
    /// Length of the moving-average baseline, s.
    pub baseline_s: f64,
}

/// A detected crossing: its window and the peak of the detection signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    pub from_ns: u64,
    pub to_ns: u64,
    /// First and last sample above the threshold.
    pub first_above_ns: u64,
    pub last_above_ns: u64,
    pub peak: f64,
}

/// `x` minus its centred moving average over `w` samples (NaN counted as the baseline).
fn departure(x: &[f64], w: usize) -> Vec<f64> {
    let n = x.len();
    let h = (w / 2).max(1);
    let mut pre = vec![0.0f64; n + 1];
    let mut cnt = vec![0u32; n + 1];
    for i in 0..n {
        let ok = x[i].is_finite();
        pre[i + 1] = pre[i] + if ok { x[i] } else { 0.0 };
        cnt[i + 1] = cnt[i] + ok as u32;
    }
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(h);
            let b = (i + h + 1).min(n);
            let c = (cnt[b] - cnt[a]).max(1) as f64;
            let base = (pre[b] - pre[a]) / c;
            if x[i].is_finite() {
                x[i] - base
            } else {
                0.0
            }
        })
        .collect()
}

/// Robust noise σ of a departure signal (1.4826 · median absolute value), at least 10⁻³ of
/// its largest value (a quantised or noiseless channel would otherwise weigh infinitely).
fn noise_sigma(d: &[f64]) -> f64 {
    let peak = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    noise_mad(d).max(1e-3 * peak)
}

fn noise_mad(d: &[f64]) -> f64 {
    let step = (d.len() / 20_000).max(1);
    let mut a: Vec<f64> = d.iter().step_by(step).map(|v| v.abs()).collect();
    if a.is_empty() {
        return 0.0;
    }
    a.sort_by(|x, y| x.total_cmp(y));
    1.4826 * a[a.len() / 2]
}

/// Finds crossings in channels sampled at the same instants (`series[0]`'s times).
pub fn detect(series: &[&SensorSeries], spec: &DetectSpec) -> Vec<Detection> {
    let Some(first) = series.first() else {
        return Vec::new();
    };
    let t = &first.log_time;
    if t.len() < 3 {
        return Vec::new();
    }
    let dt = median_interval_ns(t).unwrap_or(1e9);
    let w = ((spec.baseline_s * 1e9 / dt) as usize).clamp(3, t.len());
    let signal: Vec<f64> = match spec.channel {
        Some(c) => departure(&series[c].value, w)
            .into_iter()
            .map(f64::abs)
            .collect(),
        None => {
            let mut sum = vec![0.0; t.len()];
            for s in series.iter().filter(|s| s.len() == t.len()) {
                let d = departure(&s.value, w);
                let sigma = noise_sigma(&d);
                if sigma > 0.0 {
                    for (acc, v) in sum.iter_mut().zip(&d) {
                        *acc += v.abs() / sigma;
                    }
                }
            }
            sum
        }
    };
    let min_gap = if spec.min_gap_s > 0.0 {
        spec.min_gap_s
    } else {
        spec.pre_s + spec.post_s
    };
    let gap_ns = (min_gap * 1e9) as u64;
    let mut groups: Vec<(usize, usize, f64)> = Vec::new();
    for (i, &v) in signal.iter().enumerate() {
        if v <= spec.threshold {
            continue;
        }
        match groups.last_mut() {
            Some(g) if t[i] - t[g.1] <= gap_ns => {
                g.1 = i;
                g.2 = g.2.max(v);
            }
            _ => groups.push((i, i, v)),
        }
    }
    let (t0, t1) = (t[0], *t.last().expect("non-empty"));
    groups
        .into_iter()
        .filter(|g| g.1 > g.0) // a lone sample above the threshold is a spike
        .map(|(a, b, peak)| Detection {
            from_ns: t[a].saturating_sub((spec.pre_s * 1e9) as u64).max(t0),
            to_ns: (t[b] + (spec.post_s * 1e9) as u64).min(t1),
            first_above_ns: t[a],
            last_above_ns: t[b],
            peak,
        })
        .collect()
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
            bump(t, 100.0)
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
