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

use crate::campaign::{Manifest, RawFormat, Record, RecordDetect, SensorSeries};
use crate::ingest::detect::StreamDetector;
use crate::ingest::runs::{detection_series, final_detections, spec_of, Detection, Finality};

/// One record's detector and what it has been fed.
pub(super) struct RecordDetection {
    /// What the detection depends on besides the samples: the `[record.detect]` and the
    /// sensors (how the series are chosen and scaled).
    key: String,
    /// Per file of the record, the whole read its samples continue.
    epochs: Vec<u64>,
    /// Samples fed (the same index in every detection series), and the last one's time.
    fed: usize,
    last_t: Option<u64>,
    det: StreamDetector,
    /// Samples fed, counted across the states made again (a measure of the work done).
    pub(super) work: u64,
}

impl RecordDetection {
    fn new(m: &Manifest, d: &RecordDetect, key: String, epochs: Vec<u64>, n: usize) -> Self {
        RecordDetection {
            key,
            epochs,
            fed: 0,
            last_t: None,
            det: StreamDetector::new(spec_of(m, d), n, d.post_s),
            work: 0,
        }
    }

    /// Feeds what `series` hold past the samples fed before and gives the crossings final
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
        // The summed response adds its channels by index, those as long as the first: one
        // of unequal length is left out on the finished record, which a look cannot know
        // of a long CSV (a row per sample); wide formats give every channel every row.
        let aligned = series.iter().all(|s| s.len() == lead.len());
        let long = rec.files.first().map(|f| f.format) == Some(RawFormat::CsvLong);
        if !aligned || (d.channel == "sum" && long) {
            return match finality {
                Finality::Finished => final_detections(m, d, &series, finality),
                Finality::Growing => Vec::new(),
            };
        }
        let key = format!("{d:?}\n{:?}", m.sensors);
        let fresh = match state {
            Some(s) => !s.continues(&key, &epochs, lead, series.len()),
            None => true,
        };
        if fresh {
            let work = state.as_ref().map_or(0, |s| s.work);
            let mut s = RecordDetection::new(m, d, key, epochs, series.len());
            s.work = work;
            *state = Some(s);
        }
        let s = state.as_mut().expect("made above");
        s.feed(&series);
        match finality {
            Finality::Growing => s.det.settled(),
            Finality::Finished => s.det.finished(),
        }
    }

    /// True when the samples fed so far are the first of `lead` (and its companions): the
    /// same detection, no file read whole since, the same channels, and the last sample fed
    /// still there.
    fn continues(&self, key: &str, epochs: &[u64], lead: &SensorSeries, channels: usize) -> bool {
        let last_same = match self.fed.checked_sub(1) {
            None => true,
            Some(i) => lead.log_time.get(i).copied() == self.last_t,
        };
        self.key == key
            && self.epochs == epochs
            && self.fed <= lead.len()
            && channels == self.channels()
            && last_same
    }

    fn channels(&self) -> usize {
        self.det.channels()
    }

    /// Feeds the samples of `series` not fed yet, in time order.
    fn feed(&mut self, series: &[&SensorSeries]) {
        let lead = series[0];
        let mut x = vec![0.0; series.len()];
        for i in self.fed..lead.len() {
            for (v, s) in x.iter_mut().zip(series) {
                *v = s.value[i];
            }
            self.det.push(lead.log_time[i], &x);
        }
        self.work += (lead.len() - self.fed) as u64;
        self.fed = lead.len();
        self.last_t = lead.log_time.last().copied();
    }

    /// Samples the detector holds (bounded by its baseline window, not the record).
    #[cfg(test)]
    pub(super) fn held(&self) -> usize {
        self.det.held()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ingest::threshold::finished_detections;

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
    fn record(
        seed: u64,
        n: usize,
        centres: &[f64],
        jitter_ns: u64,
        pause: bool,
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
                s.push(t_ns, v * 1e-6, 0, i as u32);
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

    /// The record's first `k` samples (of every channel).
    fn prefix(whole: &[(usize, SensorSeries)], k: usize) -> Vec<(usize, SensorSeries)> {
        whole
            .iter()
            .map(|(slot, s)| match k {
                0 => (*slot, s.window(0, 0)),
                _ => (*slot, s.window(0, s.log_time[k - 1] + 1)),
            })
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
            let part = prefix(whole, k);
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
        let (mut compared, mut while_growing) = (0, 0);
        for (seed, n, centres, jitter, pause) in records {
            let whole = record(seed, n, &centres, jitter, pause);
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
                        // `run`'s ingest: the streaming detector over the finished record.
                        let mut pass = StreamDetector::new(spec.clone(), series.len(), d.post_s);
                        for i in 0..n {
                            let x: Vec<f64> = series.iter().map(|s| s.value[i]).collect();
                            pass.push(series[0].log_time[i], &x);
                        }
                        assert_eq!(pass.finish(), reference, "{seed} {channel} {baseline_s}");
                        let what =
                            format!("record {seed}, {channel}, baseline {baseline_s} s, {pp:?}");
                        for (k, max_chunk) in [(0u64, 50), (1, 700), (2, 6000)] {
                            let (taken, state) = taken_look_by_look(
                                &m,
                                &rec,
                                &whole,
                                seed * 10 + k,
                                max_chunk,
                                None,
                                &reference,
                            );
                            let got: Vec<Detection> = taken.iter().map(|x| x.0).collect();
                            assert_eq!(got, reference, "{what}, chunks ≤ {max_chunk}");
                            assert_eq!(state.work, n as u64, "{what}: every sample fed once");
                            if n > 10_001 {
                                let window = (baseline_s * 100.0) as usize + 3;
                                assert!(state.held() <= window, "{what}: holds {}", state.held());
                            }
                            while_growing += taken.iter().filter(|x| x.1).count();
                        }
                        let (taken, state) =
                            taken_look_by_look(&m, &rec, &whole, seed, 900, Some(7), &reference);
                        let got: Vec<Detection> = taken.iter().map(|x| x.0).collect();
                        assert_eq!(got, reference, "{what}, a file read whole again");
                        assert!(state.work > n as u64, "{what}: fed again from the start");
                        compared += reference.len();
                    }
                }
            }
        }
        // Not vacuous: crossings were found (141), and of the three feeds of each more than
        // two thirds were taken while the record grew (360 of 423).
        assert!(
            compared > 100 && while_growing > 2 * compared,
            "{compared} compared, {while_growing} taken while growing"
        );
    }
}
