//! The threshold rule that finds crossings in a record read whole: a channel's departure
//! from its moving baseline (in the channel's unit), or the summed response of every
//! channel (each departure in units of its own noise, at the first channel's instants:
//! [`super::rows`]), above a threshold, widened by pre-
//! and post-trigger times, nearby detections merged ([`detect`]); on a finished record only
//! the crossings whose post-trigger time is in the data, each ending at a sample
//! ([`finished_detections`]). The streaming detector of [`super::detect`] gives the same
//! crossings a sample at a time; `init` lists them, [`super::runs`] cuts runs by them. This
//! module knows samples and times; it must not know file formats, run tables or the MCAP
//! layout.

use crate::campaign::{Manifest, RecordDetect, SensorSeries};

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
    /// Length of the moving-average baseline, s. The summed response weighs each channel by
    /// its noise over the record's first `baseline_s` (a prefix, so that detections in a
    /// growing record do not change as it grows).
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
pub(crate) fn departure(x: &[f64], w: usize) -> Vec<f64> {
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

/// Robust noise σ of the departure `d` of the values `x` (1.4826 · median absolute value),
/// at least 10⁻³ of its largest value (a quantised or noiseless channel would otherwise
/// weigh infinitely), both over the first `k` rows where the channel has a finite value:
/// the rows it has no sample in (its departure 0) would otherwise make the median 0 for a
/// channel with a sample in fewer than half of them (a slower channel of a long-format
/// file, long dropouts), and give it a thousand times its weight.
pub(crate) fn noise_sigma(x: &[f64], d: &[f64], k: usize) -> f64 {
    let k = k.max(1).min(d.len());
    let own: Vec<f64> = (0..k).filter(|&i| x[i].is_finite()).map(|i| d[i]).collect();
    let peak = own.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    noise_mad(&own).max(1e-3 * peak)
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

/// Finds crossings in `series`: the channel's, or the summed response of all of them at the
/// first one's instants ([`super::rows`]).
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
            let noise_end = t[0].saturating_add((spec.baseline_s * 1e9) as u64);
            let k = t.partition_point(|&x| x < noise_end);
            for values in super::rows::values_at_lead(series) {
                let d = departure(&values, w);
                let sigma = noise_sigma(&values, &d, k);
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

/// The detection spec of a `[record.detect]`, with the channel as an index into the
/// series [`detection_series`] gives and a channel's threshold from its `unit` to SI.
pub(crate) fn spec_of(m: &Manifest, d: &RecordDetect) -> DetectSpec {
    let to_si = m.sensor(&d.channel).map_or(1.0, |s| s.data_unit().to_si());
    DetectSpec {
        channel: (d.channel != "sum").then_some(0),
        threshold: d.threshold * to_si,
        pre_s: d.pre_s,
        post_s: d.post_s,
        min_gap_s: d.min_gap_s,
        baseline_s: d.baseline_s,
    }
}

/// The crossings of a finished record (`series` non-empty): those whose post-trigger time
/// (`post` ns) is in the data, each ending at a sample.
pub(crate) fn finished_detections(
    spec: &DetectSpec,
    post: u64,
    series: &[&SensorSeries],
) -> Vec<Detection> {
    let found = detect(series, spec)
        .into_iter()
        .filter(|x| x.to_ns == x.last_above_ns.saturating_add(post));
    end_at_samples(&series[0].log_time, found)
}

/// A window ends at its last sample: the post-trigger time may reach into a pause of the
/// logger, where the record has no data to wait for.
fn end_at_samples(t: &[u64], found: impl Iterator<Item = Detection>) -> Vec<Detection> {
    found
        .map(|mut x| {
            let k = t.partition_point(|&v| v <= x.to_ns);
            x.to_ns = t[k.max(1) - 1].max(x.last_above_ns);
            x
        })
        .collect()
}
