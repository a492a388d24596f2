//! The detection of a growing record's crossings, kept between looks.
//!
//! A `[record.detect]` record is looked at each time its files change. Detecting its
//! crossings again over everything read so far would cost the length of the record at every
//! look; [`RecordDetection`] keeps the streaming detector of `run`'s ingest
//! ([`crate::ingest::detect::StreamDetector`]: its baseline window, the position reached,
//! the crossings found) and feeds it only the samples added since the last look, so a look
//! costs what was added. The state starts again from the record's first sample when what
//! was read before may no longer hold: a file of the record read whole again (it shrank, was
//! replaced or rewritten: [`super::sources::Sources::epoch`]), the detection or the sensors
//! edited in the manifest, or the samples no longer continuing those fed. The crossings it
//! gives are those `run` finds on the finished files.
//!
//! This module knows the detection rule's inputs (the manifest's `[record.detect]`, the
//! series read) and nothing of files, runs' completeness or the outputs.

use crate::campaign::{Manifest, Record, RecordDetect, SensorSeries};
use crate::ingest::detect::StreamDetector;
use crate::ingest::rows::{OutOfOrder, RowCursor};
use crate::ingest::runs::{detection_series, final_detections, spec_of, Detection, Finality};

/// One record's detector and what it has been fed.
pub(super) struct RecordDetection {
    /// What the detection depends on besides the samples: the `[record.detect]` and the
    /// sensors (how the series are chosen and scaled).
    key: String,
    /// Per file of the record, the whole read its samples continue.
    epochs: Vec<u64>,
    /// The rows fed (at the lead channel's instants), and the last one's time.
    rows: RowCursor,
    last_t: Option<u64>,
    det: StreamDetector,
    /// Why the record's crossings wait for the finished record (its lines are not in time
    /// order), once found; and whether that was said.
    unordered: Option<String>,
    said: bool,
    /// Rows fed, counted across the states made again (a measure of the work done).
    pub(super) work: u64,
}

impl RecordDetection {
    fn new(m: &Manifest, d: &RecordDetect, key: String, epochs: Vec<u64>, n: usize) -> Self {
        RecordDetection {
            key,
            epochs,
            rows: RowCursor::new(n),
            last_t: None,
            det: StreamDetector::new(spec_of(m, d), n, d.post_s),
            unordered: None,
            said: false,
            work: 0,
        }
    }

    /// Feeds what `series` hold past the rows fed before and gives the crossings final
    /// under `finality`, in time order (all of them so far, not only new ones). `state` is
    /// the record's detector, made or made again here when it cannot go on (see the module
    /// docs); `epochs` are [`super::sources::Sources::epoch`] of the record's files.
    pub(super) fn look(
        state: &mut Option<RecordDetection>,
        m: &Manifest,
        rec: &Record,
        files: &[&[(usize, SensorSeries)]],
        epochs: Vec<u64>,
        finality: Finality,
    ) -> Vec<Detection> {
        let Some(d) = &rec.detect else {
            return Vec::new();
        };
        let series = detection_series(m, d, files);
        let Some(lead) = series.first() else {
            return Vec::new();
        };
        let key = format!("{d:?}\n{:?}", m.sensors);
        let fresh = match state {
            Some(s) => !s.continues(&key, &epochs, lead, series.len()),
            None => true,
        };
        if fresh {
            let mut s = RecordDetection::new(m, d, key, epochs, series.len());
            // A record found out of time order stays so (a whole read made after it does not
            // start its rows from a position that can tell), and is said once.
            if let Some(old) = state.take() {
                s.work = old.work;
                if old.key == s.key {
                    (s.unordered, s.said) = (old.unordered, old.said);
                }
            }
            *state = Some(s);
        }
        let s = state.as_mut().expect("made above");
        if s.unordered.is_none() {
            if let Err(e) = s.feed(&series) {
                s.unordered = Some(out_of_order(m, rec, &series, &e));
            }
        }
        if s.unordered.is_some() {
            return match finality {
                Finality::Finished => final_detections(m, d, &series, finality),
                Finality::Growing => Vec::new(),
            };
        }
        match finality {
            Finality::Growing => s.det.settled(),
            Finality::Finished => {
                // The last rows taken as the record's end, the detector going on without
                // them (the record may grow after all).
                let (mut rows, mut det) = (s.rows.clone(), s.det.clone());
                let _ = rows.feed(&series, true, |t, x| det.push(t, x));
                s.work += (rows.rows() - s.rows.rows()) as u64;
                det.finished()
            }
        }
    }

    /// Once: why the record's crossings wait for the finished record.
    pub(super) fn note(&mut self) -> Option<&str> {
        if self.said {
            return None;
        }
        let why = self.unordered.as_deref()?;
        self.said = true;
        Some(why)
    }

    /// True when the rows fed so far are the first of `lead` (and its companions): the
    /// same detection, no file read whole since, the same channels, and the lead's sample
    /// of the last row fed still there.
    fn continues(&self, key: &str, epochs: &[u64], lead: &SensorSeries, channels: usize) -> bool {
        let last_same = match self.rows.rows().checked_sub(1) {
            None => true,
            Some(i) => lead.log_time.get(i).copied() == self.last_t,
        };
        self.key == key
            && self.epochs == epochs
            && self.rows.rows() <= lead.len()
            && channels == self.channels()
            && last_same
    }

    fn channels(&self) -> usize {
        self.det.channels()
    }

    /// Feeds the rows of `series` complete since the last look, in time order.
    fn feed(&mut self, series: &[&SensorSeries]) -> Result<(), OutOfOrder> {
        let before = self.rows.rows();
        let det = &mut self.det;
        self.rows.feed(series, false, |t, x| det.push(t, x))?;
        let fed = self.rows.rows();
        self.work += (fed - before) as u64;
        if let Some(i) = fed.checked_sub(1) {
            self.last_t = Some(series[0].log_time[i]);
        }
        Ok(())
    }

    /// Samples the detector holds (bounded by its baseline window, not the record).
    #[cfg(test)]
    pub(super) fn held(&self) -> usize {
        self.det.held()
    }
}

/// What the watch says of a record whose lines are not in time order.
fn out_of_order(m: &Manifest, rec: &Record, series: &[&SensorSeries], e: &OutOfOrder) -> String {
    let at = |ns| crate::campaign::time::format_ns(ns, m.utc_offset());
    let file = rec.files.first().map_or("", |f| f.path.as_str());
    format!(
        "the lines of {file} are not in time order (sensor {} has a sample at {} after the rows to {} were taken); its crossings are detected once the record is finished",
        series[e.channel].sensor_id,
        at(e.t),
        at(e.given_to)
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ingest::threshold::{finished_detections, DetectSpec};

    /// A seeded generator of uniform numbers in [-0.5, 0.5).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// A record of three channels at 100 Hz (strain, µε-sized values in SI): noise, a slow
    /// drift, crossings at `centres` (s), NaN readings, a spike; with `jitter_ns`, a logger
    /// clock whose intervals vary (so the window is fixed late); with `pause`, 30 s without
    /// rows after 250 s.
    /// With `long`, the channels as a long-format file may give them: the second stamped
    /// 0–3 ms late and missing one sample in ten, the third stamped 2 ms early.
    fn record(
        seed: u64,
        n: usize,
        centres: &[f64],
        jitter_ns: u64,
        pause: bool,
        long: bool,
    ) -> Vec<(usize, SensorSeries)> {
        let mut r = Lcg(seed);
        let bump = |t: f64, c: f64| {
            if (t - c).abs() < 2.0 {
                5.0 * (1.0 - ((t - c) / 2.0).powi(2))
            } else {
                0.0
            }
        };
        let mut out: Vec<(usize, SensorSeries)> = (0..3)
            .map(|k| {
                (
                    k,
                    SensorSeries::new(&format!("s{}", k + 1), "strain", "m/m"),
                )
            })
            .collect();
        for i in 0..n {
            let jitter = (r.next() * jitter_ns as f64) as i64;
            let base = i as i64 * 10_000_000 + 1_000_000 + jitter;
            let late = if pause && i >= 25_000 {
                30_000_000_000
            } else {
                0
            };
            let t_ns = (base + late) as u64;
            let t = t_ns as f64 / 1e9;
            let crossing: f64 = centres.iter().map(|&c| bump(t, c)).sum();
            for (k, (_, s)) in out.iter_mut().enumerate() {
                let mut v = 0.01 * t + 0.1 * r.next() + crossing * (1.0 + k as f64);
                if i % 1777 == 5 {
                    v = f64::NAN;
                }
                if i == 9000 && k == 0 {
                    v += 40.0;
                }
                let (t_ns, kept) = match (long, k) {
                    (true, 1) => (t_ns + (r.next() * 3e6 + 1.5e6) as u64, r.next() > -0.4),
                    (true, 2) => (t_ns - 2_000_000, true),
                    _ => (t_ns, true),
                };
                if kept {
                    let seq = s.len() as u32;
                    s.push(t_ns, v * 1e-6, 0, seq);
                }
            }
        }
        out
    }

    fn manifest() -> Manifest {
        let sensors: String = (1..=3)
            .map(|k| {
                format!(
                    "[[sensor]]\nid = \"s{k}\"\nkind = \"strain\"\ngirder = 1\nspan = 1\nx = \"1 m\"\ny = \"0 m\"\nunit = \"ue\"\nsample_rate_hz = 100\n"
                )
            })
            .collect();
        Manifest::from_toml_str(
            &format!(
                r#"
[campaign]
name = "t"
start = "2026-05-03T10:00:00-05:00"
[bridge]
name = "b"
model = "b.toml"
[vehicle]
model = "v.toml"
{sensors}
[[record]]
id = "day"
start = "2026-05-03T10:00:00-05:00"
[[record.file]]
path = "day.csv"
format = "csv-wide"
time_format = "relative-s"
[record.detect]
channel = "sum"
threshold = 40
pre_s = 3
post_s = 2
lane = "l"
direction = "increasing-x"
speed = "10 m/s"
"#
            ),
            "m.toml",
        )
        .unwrap()
    }

    fn detect_spec(
        channel: &str,
        threshold: f64,
        baseline_s: f64,
        pp: (f64, f64, f64),
    ) -> RecordDetect {
        toml::from_str(&format!(
            "channel = \"{channel}\"\nthreshold = {threshold}\npre_s = {}\npost_s = {}\nmin_gap_s = {}\nbaseline_s = {baseline_s}\nlane = \"l\"\ndirection = \"increasing-x\"\nspeed = \"10 m/s\"",
            pp.0, pp.1, pp.2
        ))
        .unwrap()
    }

    /// The record up to its first channel's first `k` samples: every channel's samples up
    /// to that one's time (the lines a file written in time order holds).
    fn prefix(whole: &[(usize, SensorSeries)], k: usize) -> Vec<(usize, SensorSeries)> {
        let until = match k {
            0 => 0,
            _ => whole[0].1.log_time[k - 1] + 1,
        };
        whole
            .iter()
            .map(|(slot, s)| (*slot, s.window(0, until)))
            .collect()
    }

    /// What the watch takes look after look: feeds the record in seeded random chunks (up
    /// to `max_chunk` samples), takes the crossings final while it grows (those after the
    /// ones taken, as the watch does), then the rest once it is finished.
    /// `reread_at`: a look at which a file counts as read whole again. Gives the crossings
    /// taken, whether each was taken while growing, and the state.
    fn taken_look_by_look(
        m: &Manifest,
        rec: &Record,
        whole: &[(usize, SensorSeries)],
        seed: u64,
        max_chunk: usize,
        reread_at: Option<usize>,
        reference: &[Detection],
    ) -> (Vec<(Detection, bool)>, RecordDetection) {
        let mut r = Lcg(seed);
        let n = whole[0].1.len();
        let (mut state, mut taken) = (None, Vec::<(Detection, bool)>::new());
        let (mut k, mut look) = (0, 0);
        let mut epoch = 1;
        loop {
            let last = k == n;
            let part = if last {
                whole.to_vec()
            } else {
                prefix(whole, k)
            };
            let files = [&part[..]];
            if reread_at == Some(look) {
                epoch += 1;
            }
            let finality = if last {
                Finality::Finished
            } else {
                Finality::Growing
            };
            let found = RecordDetection::look(&mut state, m, rec, &files, vec![epoch], finality);
            assert!(
                found.len() <= reference.len() && found[..] == reference[..found.len()],
                "at {k} of {n} samples ({finality:?}): {found:?}\nreference {reference:?}"
            );
            let new: Vec<Detection> = found.into_iter().skip(taken.len()).collect();
            taken.extend(new.into_iter().map(|x| (x, !last)));
            if last {
                break;
            }
            let chunk = 1 + ((r.next() + 0.5) * max_chunk as f64) as usize;
            k = (k + chunk).min(n);
            look += 1;
        }
        (taken, state.expect("looked at"))
    }

    /// `run`'s ingest: the streaming detector over the finished record's rows.
    fn one_pass(spec: &DetectSpec, series: &[&SensorSeries], post_s: f64) -> Vec<Detection> {
        let mut pass = StreamDetector::new(spec.clone(), series.len(), post_s);
        let at_lead = crate::ingest::rows::values_at_lead(series);
        for i in 0..series[0].len() {
            let x: Vec<f64> = at_lead.iter().map(|v| v[i]).collect();
            pass.push(series[0].log_time[i], &x);
        }
        pass.finish()
    }

    /// Three feeds of the record look by look in seeded chunks of up to 50, 700 and 6 000
    /// samples: each takes the reference's crossings, every row once, holding at most
    /// `held` samples; gives how many were taken while the record grew.
    fn fed_in_chunks(
        m: &Manifest,
        rec: &Record,
        whole: &[(usize, SensorSeries)],
        seed: u64,
        held: Option<usize>,
        reference: &[Detection],
        what: &str,
    ) -> usize {
        let d = rec.detect.as_ref().expect("a detecting record");
        let rows = detection_series(m, d, &[whole])[0].len();
        let mut while_growing = 0;
        for (k, max_chunk) in [(0u64, 50), (1, 700), (2, 6000)] {
            let (taken, state) =
                taken_look_by_look(m, rec, whole, seed * 10 + k, max_chunk, None, reference);
            let got: Vec<Detection> = taken.iter().map(|x| x.0).collect();
            assert_eq!(got, reference, "{what}, chunks ≤ {max_chunk}");
            assert_eq!(state.work, rows as u64, "{what}: every row fed once");
            if let Some(window) = held {
                assert!(state.held() <= window, "{what}: holds {}", state.held());
            }
            while_growing += taken.iter().filter(|x| x.1).count();
        }
        while_growing
    }

    /// Every crossing centred at `centres` (s) lies in a window of `found`.
    fn covered<'a>(found: &[Detection], centres: impl Iterator<Item = &'a f64>, what: &str) {
        for c in centres {
            let at = (c * 1e9) as u64;
            assert!(
                found.iter().any(|x| x.from_ns <= at && at <= x.to_ns),
                "{what}: the crossing at {c} s: {found:?}"
            );
        }
    }

    /// A record fed look by look in random chunk sizes gives exactly the crossings of one
    /// whole pass (`run`'s streaming ingest pass and the whole-series rule), every sample
    /// fed once, the detector holding a baseline window, not the record; a file read whole
    /// again starts the detection anew with the same result.
    #[test]
    fn crossings_fed_in_random_chunks_are_those_of_one_whole_pass() {
        let m = manifest();
        let records = [
            // Crossings, two close enough to merge, a spike, NaN, one ending with the record.
            (1, 30_000, vec![40.0, 44.0, 130.0, 246.0, 299.0], 0, false),
            // A jittery clock and a pause of the logger.
            (
                2,
                36_000,
                vec![60.0, 180.0, 251.0, 300.0, 330.0, 347.0],
                400_000,
                true,
            ),
            // Close crossings early (before the window is fixed at 50 s), one at the end.
            (
                3,
                12_000,
                vec![20.0, 23.0, 26.0, 65.0, 110.0, 118.5],
                0,
                false,
            ),
            // Shorter than the rate's 5 001 intervals: only the finished record detects.
            (4, 4_000, vec![10.0, 30.0], 0, false),
        ];
        let records = records
            .into_iter()
            .map(|(seed, n, c, j, p)| (seed, n, c, j, p, false))
            // A long-format record: channels with dropouts and stamps apart.
            .chain([(
                5,
                30_000,
                vec![40.0, 44.0, 130.0, 246.0, 299.0],
                0,
                false,
                true,
            )])
            .chain([(
                6,
                36_000,
                vec![60.0, 180.0, 251.0, 347.0],
                400_000,
                true,
                true,
            )]);
        let (mut compared, mut while_growing, mut long_sums) = (0, 0, 0);
        for (seed, n, centres, jitter, pause, long) in records {
            let whole = record(seed, n, &centres, jitter, pause, long);
            for (channel, threshold) in [("s1", 1.5), ("s2", 0.3), ("sum", 40.0)] {
                for baseline_s in [4.0, 30.0] {
                    for pp in [(3.0, 2.0, 0.0), (1.0, 8.0, 5.0)] {
                        let d = detect_spec(channel, threshold, baseline_s, pp);
                        let mut rec = m.records[0].clone();
                        rec.detect = Some(d.clone());
                        let files = [&whole[..]];
                        let series = detection_series(&m, &d, &files);
                        let spec = spec_of(&m, &d);
                        let post = (d.post_s * 1e9) as u64;
                        let reference = finished_detections(&spec, post, &series);
                        let rows = series[0].len();
                        assert_eq!(
                            one_pass(&spec, &series, d.post_s),
                            reference,
                            "{seed} {channel} {baseline_s}"
                        );
                        let what =
                            format!("record {seed}, {channel}, baseline {baseline_s} s, {pp:?}");
                        let held = (n > 10_001).then_some((baseline_s * 100.0) as usize + 3);
                        while_growing +=
                            fed_in_chunks(&m, &rec, &whole, seed, held, &reference, &what);
                        let (taken, state) =
                            taken_look_by_look(&m, &rec, &whole, seed, 900, Some(7), &reference);
                        let got: Vec<Detection> = taken.iter().map(|x| x.0).collect();
                        assert_eq!(got, reference, "{what}, a file read whole again");
                        assert!(state.work > rows as u64, "{what}: fed again from the start");
                        compared += reference.len();
                        if long && channel == "sum" {
                            // The summed response of channels that share no instant still
                            // finds the crossings before the logger's pause.
                            let before_pause = centres.iter().filter(|&&c| c < 240.0);
                            covered(&reference, before_pause, &what);
                            long_sums += 1;
                        }
                    }
                }
            }
        }
        // Not vacuous: crossings were found (227), and of the three feeds of each more than
        // two thirds were taken while the record grew (606 of 681).
        assert_eq!(long_sums, 8, "the long records' summed responses");
        assert!(
            compared > 100 && while_growing > 2 * compared,
            "{compared} compared, {while_growing} taken while growing"
        );
    }

    /// A long file written channel by channel (the first channel's day, then the others'
    /// in turn, appended: the same whole read): once a channel's samples come in for rows
    /// already taken, the look says so once, and the crossings come from the finished
    /// record, the whole-series rule's.
    #[test]
    fn a_record_not_in_time_order_is_said_and_detected_once_finished() {
        let m = manifest();
        let whole = record(8, 30_000, &[40.0, 130.0, 246.0], 0, false, false);
        let d = detect_spec("sum", 40.0, 4.0, (3.0, 2.0, 0.0));
        let mut rec = m.records[0].clone();
        rec.detect = Some(d.clone());
        let files = [&whole[..]];
        let series = detection_series(&m, &d, &files);
        let reference = finished_detections(&spec_of(&m, &d), 2_000_000_000, &series);
        assert_eq!(reference.len(), 3);
        let half = whole[0].1.log_time[15_000];
        // The lead's day; then the others' first half; then all of it.
        let lead_only = vec![whole[0].clone()];
        let halves: Vec<(usize, SensorSeries)> = whole
            .iter()
            .enumerate()
            .map(|(k, (slot, s))| (*slot, if k == 0 { s.clone() } else { s.window(0, half) }))
            .collect();
        let mut state = None;
        let look = |state: &mut Option<RecordDetection>, f: &[(usize, SensorSeries)], fin| {
            RecordDetection::look(state, &m, &rec, &[f], vec![1], fin)
        };
        // The lead alone gives crossings (the watch takes them: it says so when the
        // detection later gives others).
        assert!(!look(&mut state, &lead_only, Finality::Growing).is_empty());
        look(&mut state, &halves, Finality::Growing);
        assert!(state.as_mut().unwrap().note().is_none());
        assert!(look(&mut state, &whole, Finality::Growing).is_empty());
        let why = state.as_mut().unwrap().note().expect("said").to_string();
        assert!(
            why.contains("not in time order") && why.contains("sensor s2"),
            "{why}"
        );
        assert!(state.as_mut().unwrap().note().is_none(), "said once");
        assert_eq!(look(&mut state, &whole, Finality::Finished), reference);
    }
}
