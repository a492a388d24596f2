//! Threshold detection of crossings as one streaming pass over a finished record, with
//! memory bounded by the detector's baseline, not by the record.
//!
//! [`StreamDetector`] takes the samples of the detection channels in time order and gives
//! exactly what [`super::runs::final_detections`] with [`super::runs::Finality::Finished`]
//! gives on the whole series: the same moving baseline (the same running prefix sums, so
//! the same floating-point values), the same noise weights of the summed response, the same
//! merging, pre- and post-trigger widening and end of window at a sample. It holds the
//! first samples until the rate (the median of the first 10 000 intervals), the baseline
//! window and, for the summed response, the noise prefix are known (a record shorter than
//! that is judged whole, as before), then a window of the baseline's length.
//!
//! [`detect_in_record`] runs it over a record's files, parsed from disk into spill files
//! (every file, so that a malformed one is reported as before). This module knows the
//! detection rule and samples; it must not know raw formats (files are read through
//! [`super::table::read_streamed`]), the MCAP layout or any physics.

use super::runs::{median_interval_ns, noise_sigma, spec_of, DetectSpec, Detection};
use crate::campaign::{Campaign, Record, SensorSeries};
use crate::store::spill::{SpillFile, SpillWriter};
use std::collections::{BTreeMap, VecDeque};
use std::path::Path;
use std::sync::Arc;

/// Samples the rate is measured on (as [`median_interval_ns`]).
const RATE_SAMPLES: usize = 10_001;

/// A group of samples above the threshold: first and last time, peak, and the latest
/// sample time within the post-trigger time of its last.
struct Group {
    first: u64,
    last: u64,
    peak: f64,
    tail: u64,
}

/// The detector once the window is known. The window's samples are kept flat: per sample
/// its time, and per channel its value and the prefix sum and count of the finite values
/// before it (the running sums of [`super::runs::departure`], in the same order).
struct Running {
    channels: usize,
    h: usize,
    /// Noise σ per channel (summed response); empty for one channel.
    sigma: Vec<f64>,
    ts: VecDeque<u64>,
    xs: VecDeque<f64>,
    pres: VecDeque<f64>,
    cnts: VecDeque<u32>,
    /// Index of the window's first sample.
    ring_start: usize,
    /// Samples pushed, and the index whose departure is next.
    pushed: usize,
    next: usize,
    pre: Vec<f64>,
    cnt: Vec<u32>,
    groups: Vec<Group>,
}

/// Detection over samples streamed in time order; see the module documentation.
pub struct StreamDetector {
    spec: DetectSpec,
    post_ns: u64,
    channels: usize,
    head: Vec<(u64, Vec<f64>)>,
    /// The baseline window `(w, h)` once the rate is known.
    window: Option<(usize, usize)>,
    running: Option<Running>,
    first: Option<u64>,
    last: u64,
}

impl StreamDetector {
    /// A detector of `spec` over `channels` channels (one for a channel's departure; every
    /// channel of the summed response), `post_s` the post-trigger time of the record's
    /// `[record.detect]`.
    pub fn new(spec: DetectSpec, channels: usize, post_s: f64) -> Self {
        StreamDetector {
            spec,
            post_ns: (post_s * 1e9) as u64,
            channels,
            head: Vec::new(),
            window: None,
            running: None,
            first: None,
            last: 0,
        }
    }

    /// The next sample: its time and one value per channel.
    pub fn push(&mut self, t: u64, x: &[f64]) {
        debug_assert_eq!(x.len(), self.channels);
        self.first.get_or_insert(t);
        self.last = t;
        match &mut self.running {
            Some(r) => r.push(&self.spec, t, x),
            None => {
                self.head.push((t, x.to_vec()));
                self.try_start();
            }
        }
    }

    /// Starts the window once the head holds what the rate, the window and the noise
    /// prefix need.
    fn try_start(&mut self) {
        let n = self.head.len();
        if n < RATE_SAMPLES {
            return;
        }
        let (w, h) = *self.window.get_or_insert_with(|| {
            let times: Vec<u64> = self.head[..RATE_SAMPLES].iter().map(|e| e.0).collect();
            let dt = median_interval_ns(&times).unwrap_or(1e9);
            let w = ((self.spec.baseline_s * 1e9 / dt) as usize).max(3);
            (w, (w / 2).max(1))
        });
        if n < w {
            return;
        }
        let mut sigma = Vec::new();
        if self.spec.channel.is_none() {
            let noise_end = self.head[0]
                .0
                .saturating_add((self.spec.baseline_s * 1e9) as u64);
            let k = self.head.partition_point(|e| e.0 < noise_end);
            if k == n || n < k.max(1) + h {
                return; // the noise prefix (and its window) is not in the head yet
            }
            for c in 0..self.channels {
                let x: Vec<f64> = self.head.iter().map(|e| e.1[c]).collect();
                sigma.push(noise_sigma(&super::runs::departure(&x, w), k));
            }
        }
        let ch = self.channels;
        let mut r = Running {
            channels: ch,
            h,
            sigma,
            ts: VecDeque::with_capacity(2 * h + 2),
            xs: VecDeque::with_capacity((2 * h + 2) * ch),
            pres: VecDeque::with_capacity((2 * h + 2) * ch),
            cnts: VecDeque::with_capacity((2 * h + 2) * ch),
            ring_start: 0,
            pushed: 0,
            next: 0,
            pre: vec![0.0; ch],
            cnt: vec![0; ch],
            groups: Vec::new(),
        };
        for (t, x) in std::mem::take(&mut self.head) {
            r.push(&self.spec, t, &x);
        }
        self.running = Some(r);
    }

    /// The detections of the whole record, in time order.
    pub fn finish(mut self) -> Vec<Detection> {
        let (Some(t0), t1) = (self.first, self.last) else {
            return Vec::new();
        };
        let Some(mut r) = self.running.take() else {
            return self.judge_head();
        };
        while r.next < r.pushed {
            r.emit(&self.spec, r.pushed);
        }
        let (pre_ns, post_ns) = ((self.spec.pre_s * 1e9) as u64, self.post_ns);
        r.groups
            .into_iter()
            .filter(|g| g.last > g.first) // a lone sample above the threshold is a spike
            .filter(|g| (g.last + post_ns).min(t1) == g.last.saturating_add(post_ns))
            .map(|g| Detection {
                from_ns: g.first.saturating_sub(pre_ns).max(t0),
                to_ns: g.tail.max(g.last),
                first_above_ns: g.first,
                last_above_ns: g.last,
                peak: g.peak,
            })
            .collect()
    }

    /// A record too short to fill the head: judged whole, as [`super::runs::detect`] does.
    fn judge_head(self) -> Vec<Detection> {
        let series: Vec<SensorSeries> = (0..self.channels)
            .map(|c| {
                let mut s = SensorSeries::new("", "", "");
                for (i, (t, x)) in self.head.iter().enumerate() {
                    s.push(*t, x[c], 0, i as u32);
                }
                s
            })
            .collect();
        let refs: Vec<&SensorSeries> = series.iter().collect();
        super::runs::finished_detections(&self.spec, self.post_ns, &refs)
    }
}

impl Running {
    fn push(&mut self, spec: &DetectSpec, t: u64, x: &[f64]) {
        self.ts.push_back(t);
        for (c, &v) in x.iter().enumerate() {
            self.xs.push_back(v);
            self.pres.push_back(self.pre[c]);
            self.cnts.push_back(self.cnt[c]);
            let ok = v.is_finite();
            self.pre[c] += if ok { v } else { 0.0 };
            self.cnt[c] += ok as u32;
        }
        self.pushed += 1;
        // The departure of sample i needs the samples up to i + h.
        while self.next + self.h < self.pushed {
            self.emit(spec, self.next + self.h + 1);
        }
    }

    /// The prefix sum and count of channel `c` before index `b` (`b == pushed`: all).
    #[inline]
    fn prefix(&self, b: usize, c: usize) -> (f64, u32) {
        if b == self.pushed {
            (self.pre[c], self.cnt[c])
        } else {
            let k = (b - self.ring_start) * self.channels + c;
            (self.pres[k], self.cnts[k])
        }
    }

    /// The departure signal of sample `next` (its window ending before `b`), then the
    /// groups; drops the samples no window needs any more.
    fn emit(&mut self, spec: &DetectSpec, b: usize) {
        let i = self.next;
        let a = i.saturating_sub(self.h);
        let t = self.ts[i - self.ring_start];
        let mut v = 0.0;
        for c in 0..self.channels {
            let (pb, cb) = self.prefix(b, c);
            let (pa, ca) = self.prefix(a, c);
            let base = (pb - pa) / (cb - ca).max(1) as f64;
            let x = self.xs[(i - self.ring_start) * self.channels + c];
            let d = if x.is_finite() { x - base } else { 0.0 };
            match spec.channel {
                Some(_) => v = d.abs(),
                None if self.sigma[c] > 0.0 => v += d.abs() / self.sigma[c],
                None => {}
            }
        }
        self.group(spec, t, v);
        self.next += 1;
        while self.ring_start + self.h < self.next {
            self.ts.pop_front();
            for _ in 0..self.channels {
                self.xs.pop_front();
                self.pres.pop_front();
                self.cnts.pop_front();
            }
            self.ring_start += 1;
        }
    }

    /// Sample at `t` with signal `v`: merged into the last group, or a new one; the tails
    /// of groups whose post-trigger time reaches `t` move to it.
    fn group(&mut self, spec: &DetectSpec, t: u64, v: f64) {
        if v > spec.threshold {
            let min_gap = if spec.min_gap_s > 0.0 {
                spec.min_gap_s
            } else {
                spec.pre_s + spec.post_s
            };
            let gap_ns = (min_gap * 1e9) as u64;
            match self.groups.last_mut() {
                Some(g) if t - g.last <= gap_ns => {
                    g.last = t;
                    g.peak = g.peak.max(v);
                }
                _ => self.groups.push(Group {
                    first: t,
                    last: t,
                    peak: v,
                    tail: t,
                }),
            }
        }
        let post = (spec.post_s * 1e9) as u64;
        for g in self.groups.iter_mut().rev() {
            if g.last.saturating_add(post) < t {
                break;
            }
            g.tail = t;
        }
    }
}

/// One file of a record parsed into spill files: how it was read ([`super::alike_key`])
/// and its parse, as the ingest of the record's runs uses it.
pub(crate) type RecordFile = (String, super::SpilledParse);

/// Parses every file of record `ri` from disk into spill files in `scratch` (per file, per
/// sensor slot, in the order the file gives them).
fn spill_record(
    c: &Campaign,
    ri: usize,
    scratch: &Path,
) -> Result<Vec<RecordFile>, super::IngestError> {
    let rec = &c.manifest.records[ri];
    let mut out = Vec::new();
    for (k, f) in rec.files.iter().enumerate() {
        let ctx = super::table::FileContext {
            manifest: &c.manifest,
            shown: &f.path,
            spec: f,
            run_start_ns: rec.start.unix_ns(),
            utc_offset: f
                .utc_offset
                .map(|o| o.0)
                .unwrap_or_else(|| c.manifest.utc_offset()),
        };
        let path = c.resolve(&f.path);
        let opened =
            crate::input::open_regular(&path, crate::input::MAX_DATA_BYTES).map_err(|source| {
                super::IngestError::Io {
                    path: f.path.clone(),
                    source,
                }
            })?;
        let scratch_err = |source| super::IngestError::Scratch {
            path: f.path.clone(),
            source,
        };
        let name =
            |slot: usize| scratch.join(format!("detect-record{ri}-file{k}-sensor{slot}.samples"));
        let mut sink =
            |col: &super::table::Col| SpillWriter::create(&name(col.slot)).map_err(scratch_err);
        let (w, parsed) = super::table::read_streamed(&ctx, &path, opened, &mut sink)?;
        let series = w
            .series
            .into_iter()
            .map(|(slot, w)| {
                let file = Arc::new(w.finish().map_err(scratch_err)?);
                Ok((slot, (file, f.path.clone())))
            })
            .collect::<Result<Vec<_>, super::IngestError>>()?;
        let parse = super::ParsedFile {
            series,
            facts: w.facts,
        };
        out.push((super::alike_key(&ctx), (parse, parsed)));
    }
    Ok(out)
}

/// The campaign with the runs its records detect, as [`super::runs::with_detected_runs`],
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
        let files = spill_record(&c, ri, scratch)?;
        let dets = detect_in_files(&c, rec, &files)?;
        extra.push_str(&super::runs::detected_run_tables(
            &c.manifest,
            rec,
            &dets,
            1,
        ));
        parsed.extend(files);
    }
    Ok((super::runs::with_run_tables(c, extra)?, parsed))
}

/// The finished record's crossings by its `[record.detect]`, in one streaming pass over its
/// files spilled to `scratch`: the same as [`super::runs::final_detections`] with
/// [`super::runs::Finality::Finished`] on the series read whole.
pub fn detect_in_record(
    c: &Campaign,
    ri: usize,
    scratch: &Path,
) -> Result<Vec<Detection>, super::IngestError> {
    let files = spill_record(c, ri, scratch)?;
    detect_in_files(c, &c.manifest.records[ri], &files)
}

/// The crossings of record `rec` whose files are `files`.
fn detect_in_files(
    c: &Campaign,
    rec: &Record,
    files: &[RecordFile],
) -> Result<Vec<Detection>, super::IngestError> {
    let Some(d) = &rec.detect else {
        return Ok(Vec::new());
    };
    let m = &c.manifest;
    let series = |k: usize| &(files[k].1).0.series;
    // As runs::detection_series: the channel's first series, or the first file's series
    // (those as long as the first: detect sums by index).
    let chosen: Vec<&SpillFile> = if d.channel == "sum" {
        let first: &[(usize, (Arc<SpillFile>, String))] =
            if files.is_empty() { &[] } else { series(0) };
        let n = first.first().map(|(_, s)| s.0.len());
        first
            .iter()
            .filter(|(_, s)| Some(s.0.len()) == n)
            .map(|(_, s)| &*s.0)
            .collect()
    } else {
        let slot = m.sensors.iter().position(|s| s.id == d.channel);
        (0..files.len())
            .flat_map(|k| series(k).iter())
            .filter(|(k, _)| Some(*k) == slot)
            .map(|(_, s)| &*s.0)
            .take(1)
            .collect()
    };
    let Some(lead) = chosen.first() else {
        return Ok(Vec::new());
    };
    let shown = rec
        .files
        .first()
        .map(|f| f.path.clone())
        .unwrap_or_default();
    let io = |source| super::IngestError::Scratch {
        path: shown.clone(),
        source,
    };
    let mut cursors = chosen
        .iter()
        .map(|s| s.cursor(0..lead.len()))
        .collect::<std::io::Result<Vec<_>>>()
        .map_err(io)?;
    let mut det = StreamDetector::new(spec_of(m, d), chosen.len(), d.post_s);
    let mut x = vec![0.0; chosen.len()];
    loop {
        let mut t = None;
        for (k, cur) in cursors.iter_mut().enumerate() {
            match cur.next_sample().map_err(io)? {
                Some(s) => {
                    x[k] = s.v;
                    t.get_or_insert(s.t);
                }
                None => return Ok(det.finish()),
            }
        }
        det.push(t.expect("one channel at least"), &x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three channels at 100 Hz: noise, a slow drift, crossings (some close enough to
    /// merge), a spike, NaN readings, a pause of the logger; seeded.
    fn channels(n: usize, seed: u64) -> Vec<SensorSeries> {
        let mut x = seed;
        let mut noise = move || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let bump = |t: f64, c: f64, a: f64| {
            if (t - c).abs() < 2.0 {
                a * (1.0 - ((t - c) / 2.0).powi(2))
            } else {
                0.0
            }
        };
        let mut out: Vec<SensorSeries> = (0..3).map(|_| SensorSeries::new("s", "", "")).collect();
        for i in 0..n {
            // A 30 s pause of the logger after 250 s.
            let t_ns = i as u64 * 10_000_000 + if i >= 25_000 { 30_000_000_000 } else { 0 };
            let t = t_ns as f64 / 1e9;
            let crossings = [40.0, 44.0, 130.0, 246.0, 330.0, 347.0]
                .iter()
                .map(|&c| bump(t, c, 5.0))
                .sum::<f64>();
            for (k, s) in out.iter_mut().enumerate() {
                let mut v = 0.02 * t.sin() + 0.1 * noise() + crossings * (1.0 + k as f64);
                if i % 1777 == 5 {
                    v = f64::NAN;
                }
                if i == 9000 && k == 0 {
                    v += 40.0; // a spike: one sample above the threshold
                }
                s.push(t_ns, v, 0, i as u32);
            }
        }
        out
    }

    fn streamed(series: &[&SensorSeries], spec: &DetectSpec, post: u64) -> Vec<Detection> {
        let mut d = StreamDetector::new(spec.clone(), series.len(), post as f64 / 1e9);
        let mut x = vec![0.0; series.len()];
        for i in 0..series[0].len() {
            for (k, s) in series.iter().enumerate() {
                x[k] = s.value[i];
            }
            d.push(series[0].log_time[i], &x);
        }
        d.finish()
    }

    #[test]
    fn streamed_detections_equal_the_whole_series_ones() {
        let mut compared = 0;
        for (n, seed) in [(40_000, 1), (36_000, 2), (12_000, 3), (4_000, 4), (2, 5)] {
            let all = channels(n, seed);
            let refs: Vec<&SensorSeries> = all.iter().collect();
            for baseline_s in [4.0, 30.0, 90.0, 500.0] {
                for (channel, threshold, series) in [
                    (Some(0), 1.5, &refs[..1]),
                    (Some(0), 0.3, &refs[1..2]),
                    (None, 40.0, &refs[..]),
                    (None, 400.0, &refs[..]),
                ] {
                    for (pre_s, post_s, min_gap_s) in [(3.0, 2.0, 0.0), (1.0, 30.0, 5.0)] {
                        let spec = DetectSpec {
                            channel,
                            threshold,
                            pre_s,
                            post_s,
                            min_gap_s,
                            baseline_s,
                        };
                        let post = (post_s * 1e9) as u64;
                        let want = if n < 3 {
                            Vec::new()
                        } else {
                            super::super::runs::finished_detections(&spec, post, series)
                        };
                        let got = streamed(series, &spec, post);
                        assert_eq!(got, want, "n {n}, {spec:?}");
                        compared += want.len();
                    }
                }
            }
        }
        // The comparison is not vacuous: crossings were found (and merged, and cut).
        assert!(compared > 100, "{compared} detections compared");
    }
}
