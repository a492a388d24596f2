//! Threshold detection of crossings as one streaming pass, with memory bounded by the
//! detector's baseline, not by the record.
//!
//! [`StreamDetector`] takes the samples of the detection channels in time order and gives
//! exactly what [`super::runs::final_detections`] with [`super::runs::Finality::Finished`]
//! gives on the whole series: the same moving baseline (the same running prefix sums, so
//! the same floating-point values), the same noise weights of the summed response, the same
//! merging, pre- and post-trigger widening and end of window at a sample. It is used three
//! ways: over a finished record at ingest ([`StreamDetector::finish`]); fed a growing
//! record's new samples look after look by `watch` ([`StreamDetector::settled`]: the
//! crossings that more samples can no longer change; [`StreamDetector::finished`]: the
//! record taken as finished, the detector going on), so the work per look is what was
//! added; and fed a file's rows as they are read by `init --detect`
//! ([`StreamDetector::crossings`]: what [`super::threshold::detect`] gives on the series
//! read whole, a crossing cut off by the record's end included).
//!
//! **What it holds**: a head of the first samples until the baseline window is fixed — the
//! rate (the median of the first 10 000 intervals) is fixed once more than half of those
//! intervals are in and every median the rest could give yields the same window
//! ([`pinned_window`]); at the latest at 10 001 samples — and, for the summed response, the
//! noise prefix (the first `baseline_s`) and half a window after it; then a ring of one
//! baseline window (2·h + 2 samples, h half the window) of times, values and prefix sums
//! per channel, and one small group per crossing found. So it is bounded by
//! max(10 001, `baseline_s` + half of it, in samples) × channels, not by the record; a
//! record shorter than the head is judged whole from the head.
//!
//! [`detect_in_record`] runs it over a record's files, parsed from disk into spill files
//! (every file, so that a malformed one is reported as before). This module knows the
//! detection rule and samples; it must not know raw formats (files are read through
//! [`super::read::read_streamed`]), the MCAP layout or any physics.

use super::rows::{in_row, SampleSource};
use super::threshold::{noise_sigma, spec_of, DetectSpec, Detection};
use crate::campaign::{Campaign, Record, SensorSeries};
use crate::store::spill::{SpillFile, SpillWriter};
use std::collections::VecDeque;
use std::path::Path;
use std::sync::Arc;

/// Samples the rate is measured on (as [`super::threshold::median_interval_ns`]).
const RATE_SAMPLES: usize = 10_001;

/// Half the intervals the rate is the median of: with more than this many known, the
/// median is bounded by them ([`pinned_window`]).
const HALF_INTERVALS: usize = (RATE_SAMPLES - 1) / 2;

/// How often (in samples of the head) fixing the window early is tried.
const PIN_EVERY: usize = 1024;

/// The baseline window `(w, h)` for a sample interval of `dt` ns, as [`super::threshold::detect`]
/// takes it (before clamping to the record, which a record as long as `w` does not need).
fn window_of(baseline_s: f64, dt: f64) -> (usize, usize) {
    let w = ((baseline_s * 1e9 / dt) as usize).max(3);
    (w, (w / 2).max(1))
}

/// The baseline window of a record whose first samples are at `times`, when no later
/// sample can change it. The rate is the median of the record's first (up to) 10 000
/// intervals, taken at rank ⌊N/2⌋ of N sorted intervals. With m ≥ 5 001 of them known
/// (sorted, ranks from 0) and u = N − m unknown, N ≤ 10 000, that median is at least the
/// known one of rank ⌊N/2⌋ − u ≥ m − 5 000 and at most the known one of rank
/// ⌊N/2⌋ ≤ 5 000, wherever the unknown ones fall and however many there will be: when
/// both bounds give the same window, it is the finished record's.
pub(crate) fn pinned_window(times: &[u64], baseline_s: f64) -> Option<(usize, usize)> {
    let n = times.len().min(RATE_SAMPLES);
    let m = n.checked_sub(1)?;
    if m <= HALF_INTERVALS {
        return None;
    }
    let mut d: Vec<u64> = times[..n]
        .windows(2)
        .map(|w| w[1].saturating_sub(w[0]))
        .collect();
    d.sort_unstable();
    let lo = window_of(baseline_s, d[m - HALF_INTERVALS] as f64);
    let hi = window_of(baseline_s, d[HALF_INTERVALS] as f64);
    (lo == hi).then_some(lo)
}

/// The merge gap of a spec, ns: detections closer than this are one.
fn gap_ns(spec: &DetectSpec) -> u64 {
    let min_gap = if spec.min_gap_s > 0.0 {
        spec.min_gap_s
    } else {
        spec.pre_s + spec.post_s
    };
    (min_gap * 1e9) as u64
}

/// A group of samples above the threshold: first and last time, peak, and the latest
/// sample time within the post-trigger time of its last.
#[derive(Clone)]
struct Group {
    first: u64,
    last: u64,
    peak: f64,
    tail: u64,
}

/// The detector once the window is known. The window's samples are kept flat: per sample
/// its time, and per channel its value and the prefix sum and count of the finite values
/// before it (the running sums of [`super::threshold::departure`], in the same order).
#[derive(Clone)]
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
    /// Time of the last sample whose departure is known (`next - 1`).
    emitted: Option<u64>,
    pre: Vec<f64>,
    cnt: Vec<u32>,
    groups: Vec<Group>,
}

/// Detection over samples streamed in time order; see the module documentation.
#[derive(Clone)]
pub struct StreamDetector {
    spec: DetectSpec,
    post_ns: u64,
    channels: usize,
    /// The first samples, until the window is fixed and (summed response) the noise
    /// prefix is in: their times, and their values (`channels` per sample).
    head_t: Vec<u64>,
    head_x: Vec<f64>,
    /// The baseline window `(w, h)` once the rate is fixed.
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
            head_t: Vec::new(),
            head_x: Vec::new(),
            window: None,
            running: None,
            first: None,
            last: 0,
        }
    }

    /// The next sample: its time (after the last one's) and one value per channel.
    pub fn push(&mut self, t: u64, x: &[f64]) {
        debug_assert_eq!(x.len(), self.channels);
        self.first.get_or_insert(t);
        self.last = t;
        match &mut self.running {
            Some(r) => r.push(&self.spec, t, x),
            None => {
                self.head_t.push(t);
                self.head_x.extend_from_slice(x);
                let n = self.head_t.len();
                // Fixing the window sorts the head's intervals: tried now and then (the
                // result does not depend on when), at the latest when the rate is known.
                if self.window.is_some()
                    || n == RATE_SAMPLES
                    || (n > HALF_INTERVALS && n % PIN_EVERY == 0)
                {
                    self.try_start();
                }
            }
        }
    }

    /// Channels per sample.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Samples held (the head, or the ring of the window): what the detector's memory
    /// grows with.
    pub fn held(&self) -> usize {
        self.running
            .as_ref()
            .map_or(self.head_t.len(), |r| r.ts.len())
    }

    /// Starts the window once the head holds what the rate, the window and the noise
    /// prefix need.
    fn try_start(&mut self) {
        if self.window.is_none() {
            self.window = pinned_window(&self.head_t, self.spec.baseline_s);
        }
        let Some((w, h)) = self.window else {
            return;
        };
        if self.head_t.len() < w {
            return;
        }
        let sigma = match self.spec.channel {
            Some(_) => Vec::new(),
            None => match self.noise_weights(w, h) {
                Some(s) => s,
                None => return, // the noise prefix (and its window) is not in the head yet
            },
        };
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
            emitted: None,
            pre: vec![0.0; ch],
            cnt: vec![0; ch],
            groups: Vec::new(),
        };
        let (ts, xs) = (
            std::mem::take(&mut self.head_t),
            std::mem::take(&mut self.head_x),
        );
        for (i, &t) in ts.iter().enumerate() {
            r.push(&self.spec, t, &xs[i * ch..(i + 1) * ch]);
        }
        self.running = Some(r);
    }

    /// The summed response's noise σ per channel, over the record's first `baseline_s`
    /// (`None` until that prefix and half a window after it are in the head).
    fn noise_weights(&self, w: usize, h: usize) -> Option<Vec<f64>> {
        let n = self.head_t.len();
        let noise_end = self
            .head_t
            .first()?
            .saturating_add((self.spec.baseline_s * 1e9) as u64);
        let k = self.head_t.partition_point(|&t| t < noise_end);
        if k == n || n < k.max(1) + h {
            return None;
        }
        let ch = self.channels;
        let sigma = (0..ch)
            .map(|c| {
                let x: Vec<f64> = (0..n).map(|i| self.head_x[i * ch + c]).collect();
                noise_sigma(&x, &super::threshold::departure(&x, w), k)
            })
            .collect();
        Some(sigma)
    }

    /// The crossings of a record that goes on growing which more samples can no longer
    /// change, in time order: the window fixed, and past the last sample above the
    /// threshold, more than the merge gap and the post-trigger time of samples whose
    /// departure is known (those with half a window after them). Exactly the first ones
    /// [`Self::finished`] gives on the finished record, whatever follows.
    pub fn settled(&mut self) -> Vec<Detection> {
        if self.running.is_none() {
            self.try_start();
        }
        let (Some(t0), Some(r)) = (self.first, &self.running) else {
            return Vec::new();
        };
        let Some(upto) = r.emitted else {
            return Vec::new();
        };
        let reach = gap_ns(&self.spec).max(self.post_ns);
        r.groups
            .iter()
            .take_while(|g| upto > g.last.saturating_add(reach))
            .filter(|g| g.last > g.first) // a lone sample above the threshold is a spike
            .map(|g| self.detection(g, t0))
            .collect()
    }

    /// The detections of the record as if it ended with the last sample pushed, in time
    /// order; the detector itself goes on (the record may grow after all).
    pub fn finished(&self) -> Vec<Detection> {
        let (Some(t0), t1) = (self.first, self.last) else {
            return Vec::new();
        };
        let Some(groups) = self.final_groups() else {
            return self.judge_head();
        };
        let post_ns = self.post_ns;
        groups
            .iter()
            .filter(|g| g.last > g.first) // a lone sample above the threshold is a spike
            .filter(|g| (g.last + post_ns).min(t1) == g.last.saturating_add(post_ns))
            .map(|g| self.detection(g, t0))
            .collect()
    }

    /// Every crossing of the record as if it ended with the last sample pushed, as
    /// [`super::threshold::detect`] gives them on the series read whole: a crossing whose
    /// post-trigger time reaches past the record's end is kept, its window cut at the last
    /// sample, and a window ends at the post-trigger time, not at a sample (what `init`
    /// lists for the engineer, who may cut the window by hand).
    pub fn crossings(&self) -> Vec<Detection> {
        let (Some(t0), t1) = (self.first, self.last) else {
            return Vec::new();
        };
        let Some(groups) = self.final_groups() else {
            let series = self.head_series();
            let refs: Vec<&SensorSeries> = series.iter().collect();
            return super::threshold::detect(&refs, &self.spec);
        };
        let post = (self.spec.post_s * 1e9) as u64;
        groups
            .iter()
            .filter(|g| g.last > g.first) // a lone sample above the threshold is a spike
            .map(|g| Detection {
                to_ns: (g.last + post).min(t1),
                ..self.detection(g, t0)
            })
            .collect()
    }

    /// The groups of the record as if it ended with the last sample pushed (the
    /// departures of its last half window taken with the window cut at its end), or
    /// `None` while the record is all in the head.
    fn final_groups(&self) -> Option<Vec<Group>> {
        let mut r = self.running.clone()?;
        while r.next < r.pushed {
            r.emit(&self.spec, r.pushed);
        }
        Some(r.groups)
    }

    /// The detections of the whole record, in time order.
    pub fn finish(self) -> Vec<Detection> {
        self.finished()
    }

    /// A group's crossing: widened by the pre-trigger time (not before the record's first
    /// sample `t0`), ending at its last sample within the post-trigger time.
    fn detection(&self, g: &Group, t0: u64) -> Detection {
        Detection {
            from_ns: g
                .first
                .saturating_sub((self.spec.pre_s * 1e9) as u64)
                .max(t0),
            to_ns: g.tail.max(g.last),
            first_above_ns: g.first,
            last_above_ns: g.last,
            peak: g.peak,
        }
    }

    /// A record too short to fill the head: judged whole, as [`super::threshold::detect`] does.
    fn judge_head(&self) -> Vec<Detection> {
        let series = self.head_series();
        let refs: Vec<&SensorSeries> = series.iter().collect();
        super::threshold::finished_detections(&self.spec, self.post_ns, &refs)
    }

    /// The head's samples as one series per channel.
    fn head_series(&self) -> Vec<SensorSeries> {
        let ch = self.channels;
        (0..ch)
            .map(|c| {
                let mut s = SensorSeries::new("", "", "");
                for (i, &t) in self.head_t.iter().enumerate() {
                    s.push(t, self.head_x[i * ch + c], 0, i as u32);
                }
                s
            })
            .collect()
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
        self.emitted = Some(t);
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
            match self.groups.last_mut() {
                Some(g) if t - g.last <= gap_ns(spec) => {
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
pub(crate) fn spill_record(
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
            part: false,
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
        let (w, parsed) = super::read::read_streamed(&ctx, &path, opened, &mut sink)?;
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
pub(crate) fn detect_in_files(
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
    // (the summed response, aligned at the first one's instants by super::rows).
    let chosen: Vec<&SpillFile> = if d.channel == "sum" {
        match files.is_empty() {
            true => Vec::new(),
            false => series(0).iter().map(|(_, s)| &*s.0).collect(),
        }
    } else {
        let slot = m.sensors.iter().position(|s| s.id == d.channel);
        (0..files.len())
            .flat_map(|k| series(k).iter())
            .filter(|(k, _)| Some(*k) == slot)
            .map(|(_, s)| &*s.0)
            .take(1)
            .collect()
    };
    if chosen.is_empty() {
        return Ok(Vec::new());
    }
    let shown = rec
        .files
        .first()
        .map(|f| f.path.clone())
        .unwrap_or_default();
    let io = |source| super::IngestError::Scratch {
        path: shown.clone(),
        source,
    };
    let mut sources = chosen
        .iter()
        .map(|s| s.cursor(0..s.len()).map(Peeked::new))
        .collect::<std::io::Result<Vec<_>>>()
        .map_err(io)?;
    // The lead first, as runs::detection_series puts it.
    let starts = sources
        .iter_mut()
        .map(|s| s.peek().map(|p| p.map(|(t, _)| t)))
        .collect::<std::io::Result<Vec<_>>>()
        .map_err(io)?;
    super::rows::lead_first(&mut sources, starts);
    let mut det = StreamDetector::new(spec_of(m, d), chosen.len(), d.post_s);
    stream_rows(&mut sources, |t, x| det.push(t, x)).map_err(io)?;
    Ok(det.finish())
}

/// A spill file's samples with one looked at ahead.
struct Peeked {
    cursor: crate::store::spill::SpillCursor,
    next: Option<(u64, f64)>,
    looked: bool,
}

impl Peeked {
    fn new(cursor: crate::store::spill::SpillCursor) -> Self {
        Peeked {
            cursor,
            next: None,
            looked: false,
        }
    }
}

impl SampleSource for Peeked {
    fn peek(&mut self) -> std::io::Result<Option<(u64, f64)>> {
        if !self.looked {
            self.next = self.cursor.next_sample()?.map(|s| (s.t, s.v));
            self.looked = true;
        }
        Ok(self.next)
    }
    fn advance(&mut self) {
        self.looked = false;
    }
}

/// Every row of the finished record read through `sources` (the lead first) to `push`: the
/// rows [`super::rows::values_at_lead`] gives, a sample at a time.
fn stream_rows<S: SampleSource>(
    sources: &mut [S],
    mut push: impl FnMut(u64, &[f64]),
) -> std::io::Result<()> {
    let mut x = vec![0.0; sources.len()];
    let Some((mut t, mut v)) = sources[0].peek()? else {
        return Ok(());
    };
    sources[0].advance();
    loop {
        let next = sources[0].peek()?;
        let to = next.map(|(n, _)| n);
        x[0] = v;
        for (c, src) in sources.iter_mut().enumerate().skip(1) {
            x[c] = in_row(src, t, to)?;
        }
        push(t, &x);
        match next {
            Some(n) => {
                (t, v) = n;
                sources[0].advance();
            }
            None => return Ok(()),
        }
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

    /// The rows read from spill files (`run`'s ingest) are those of the series in memory
    /// (`watch`, the whole-series rule), for channels that share no instant: a lead with a
    /// pause, one late and with dropouts, one early and ending after the lead.
    #[test]
    fn rows_streamed_from_spill_files_are_those_in_memory() {
        let all = channels(30_000, 3);
        let mut shifted: Vec<SensorSeries> = Vec::new();
        for (k, s) in all.iter().enumerate() {
            let mut o = SensorSeries::new("s", "", "");
            for i in 0..s.len() {
                let t = s.log_time[i];
                match k {
                    1 if i % 7 == 3 || (4_000..4_200).contains(&i) => continue,
                    1 => o.push(t + 3_000_000, s.value[i], 0, i as u32),
                    2 => o.push(t + 20_000_000 - 2_000_000, s.value[i], 0, i as u32),
                    _ if i > 29_000 => break,
                    _ => o.push(t, s.value[i], 0, i as u32),
                }
            }
            shifted.push(o);
        }
        let dir = std::env::temp_dir().join(format!("bridgebounds-rows-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let files: Vec<SpillFile> = shifted
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let mut w = SpillWriter::create(&dir.join(format!("{k}.samples"))).unwrap();
                for i in 0..s.len() {
                    w.push(crate::store::spill::Sample {
                        t: s.log_time[i],
                        v: s.value[i],
                        flags: 0,
                        seq: i as u32,
                    })
                    .unwrap();
                }
                w.finish().unwrap()
            })
            .collect();
        let mut sources: Vec<Peeked> = files
            .iter()
            .map(|f| Peeked::new(f.cursor(0..f.len()).unwrap()))
            .collect();
        let mut got: Vec<(u64, Vec<f64>)> = Vec::new();
        stream_rows(&mut sources, |t, x| got.push((t, x.to_vec()))).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let refs: Vec<&SensorSeries> = shifted.iter().collect();
        let want = super::super::rows::values_at_lead(&refs);
        assert_eq!(got.len(), shifted[0].len());
        let mut missing = 0;
        for (i, (t, x)) in got.iter().enumerate() {
            assert_eq!(*t, shifted[0].log_time[i]);
            for c in 0..3 {
                let (a, b) = (x[c], want[c][i]);
                assert!(
                    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                    "{i} {c}"
                );
                missing += (c == 1 && b.is_nan()) as usize;
            }
        }
        // The dropouts (one in seven, and 200 in a row) are the late channel's NaN rows,
        // with the samples NaN already (one in 1 777).
        assert!(missing > 29_000 / 7 + 150, "{missing}");
        // And the streamed rows' crossings are the whole-series rule's.
        let spec = DetectSpec {
            channel: None,
            threshold: 40.0,
            pre_s: 3.0,
            post_s: 2.0,
            min_gap_s: 0.0,
            baseline_s: 4.0,
        };
        let mut det = StreamDetector::new(spec.clone(), 3, spec.post_s);
        for (t, x) in &got {
            det.push(*t, x);
        }
        let want = super::super::threshold::finished_detections(&spec, 2_000_000_000, &refs);
        assert!(want.len() >= 3, "{want:?}");
        assert_eq!(det.finish(), want);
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
                            super::super::threshold::finished_detections(&spec, post, series)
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

    /// `crossings` is the whole-series rule itself (every crossing, one cut off by the
    /// record's end included, its window cut at the last sample): the record ended at every
    /// sample from before a crossing to past its post-trigger time, at every 97th sample
    /// elsewhere (the head filling, the window pinned, the noise prefix in), and begun
    /// inside a crossing.
    #[test]
    fn streamed_crossings_equal_detect_wherever_the_record_ends() {
        let all = channels(34_000, 7);
        let (mut compared, mut cut) = (0, 0);
        // Sample 3 950 is at 39.5 s, inside the crossing at 40 s.
        for start in [0, 3_950] {
            let part: Vec<SensorSeries> = all
                .iter()
                .map(|s| s.window(s.log_time[start], u64::MAX))
                .collect();
            for (channel, threshold, from) in
                [(Some(0), 1.5, 0), (None, 40.0, 0), (Some(0), 0.3, 1)]
            {
                let series: Vec<&SensorSeries> = match channel {
                    Some(_) => vec![&part[from]],
                    None => part.iter().collect(),
                };
                let spec = DetectSpec {
                    channel,
                    threshold,
                    pre_s: 3.0,
                    post_s: 2.0,
                    min_gap_s: 0.0,
                    baseline_s: 30.0,
                };
                let mut d = StreamDetector::new(spec.clone(), series.len(), spec.post_s);
                let mut x = vec![0.0; series.len()];
                // The crossing at 330 s is sample 30 000 of the record (a 30 s pause at 250 s).
                let end_of_crossing = |n: usize| (29_700..30_500).contains(&(n + start));
                for n in 1..=series[0].len() {
                    for (k, s) in series.iter().enumerate() {
                        x[k] = s.value[n - 1];
                    }
                    d.push(series[0].log_time[n - 1], &x);
                    if !(end_of_crossing(n) || n % 97 == 0 || n == series[0].len()) {
                        continue;
                    }
                    let whole: Vec<SensorSeries> = series
                        .iter()
                        .map(|s| s.window(0, s.log_time[n - 1] + 1))
                        .collect();
                    let refs: Vec<&SensorSeries> = whole.iter().collect();
                    let want = super::super::threshold::detect(&refs, &spec);
                    assert_eq!(d.crossings(), want, "start {start}, {n} samples, {spec:?}");
                    compared += want.len();
                    let t1 = series[0].log_time[n - 1];
                    cut += want
                        .iter()
                        .filter(|w| w.to_ns == t1 && w.last_above_ns + 2_000_000_000 > t1)
                        .count();
                }
            }
        }
        // Not vacuous: crossings were compared, hundreds of them cut off by the end.
        assert!(
            compared > 1000 && cut > 300,
            "{compared} compared, {cut} cut off"
        );
    }
}
