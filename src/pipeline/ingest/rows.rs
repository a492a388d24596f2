//! The rows the summed response is detected on, from channels that need not share their
//! sample instants.
//!
//! The rows are the instants of the lead channel (of the record's first file's channels, the
//! one whose samples start first: [`lead_first`]). In row `i`, a channel's value is its first
//! finite sample at or after the lead's instant `t_i` and before the next one `t_{i+1}`
//! (after `t_i` for the last row); NaN — no
//! departure from the baseline — when it has none there. Channels sampled at the same
//! instants, as every wide format gives them, keep their own samples ([`values_at_lead`]
//! hands them over as they are). A long-format file (a line per sample) whose channels have
//! dropouts, or stamps a little apart, is aligned by time, never by index: a row depends
//! only on the samples before the lead's next instant, so it does not change as the record
//! grows. The earlier rule (sum by index the channels as long as the first, leave out the
//! others) could not be applied to a growing file, whose channels' lengths differ from look
//! to look.
//!
//! That makes the rows causal: in a record written in time order, row `i` is complete once
//! the lead has its sample `i + 2` (one instant of slack for the channels of one scan
//! written in any order). [`RowCursor`] gives a growing record's rows as they become
//! complete, and says when a sample came in that belonged to a row already given (the
//! record is not written in time order). The rows it gives are those of the finished
//! record.
//!
//! This module knows samples and times; it must not know formats, files or the detection
//! rule.

use crate::campaign::SensorSeries;
use std::borrow::Cow;

/// A channel's samples in time order, one at a time.
pub(crate) trait SampleSource {
    /// The next sample's time and value, without taking it.
    fn peek(&mut self) -> std::io::Result<Option<(u64, f64)>>;
    /// Takes the sample [`Self::peek`] gave.
    fn advance(&mut self);
}

/// The value of `src` in the row from `from` to `to` (`None`: no end): its first finite
/// sample at or after `from` and before `to`, or NaN; every sample before `to` is taken.
pub(crate) fn in_row<S: SampleSource>(
    src: &mut S,
    from: u64,
    to: Option<u64>,
) -> std::io::Result<f64> {
    let before_end = |t: u64| to.is_none_or(|e| t < e);
    let mut value = f64::NAN;
    while let Some((t, v)) = src.peek()? {
        if !before_end(t) {
            break;
        }
        if t >= from && !value.is_finite() {
            value = v;
        }
        src.advance();
    }
    Ok(value)
}

/// The index of the lead among channels whose first samples are at `starts` (`None`: no
/// sample yet): the one that starts first, the first listed of those that start together
/// (every wide format: the file's first column). In a record written in time order a
/// channel seen later starts later, so the lead, once the record's first scan is in, stays
/// the lead however the channels' order in the file's parse changes.
fn lead_of(starts: impl IntoIterator<Item = Option<u64>>) -> usize {
    starts
        .into_iter()
        .enumerate()
        .min_by_key(|&(k, t)| (t.is_none(), t, k))
        .map_or(0, |(k, _)| k)
}

/// Moves the lead of `channels`, whose first samples are at `starts` ([`lead_of`]), to the
/// front; the others keep their order.
pub(crate) fn lead_first<T>(channels: &mut Vec<T>, starts: impl IntoIterator<Item = Option<u64>>) {
    if channels.is_empty() {
        return;
    }
    let lead = channels.remove(lead_of(starts));
    channels.insert(0, lead);
}

/// An in-memory series read from position `at`.
struct At<'a> {
    series: &'a SensorSeries,
    at: &'a mut usize,
}

impl SampleSource for At<'_> {
    fn peek(&mut self) -> std::io::Result<Option<(u64, f64)>> {
        let k = *self.at;
        Ok(self
            .series
            .log_time
            .get(k)
            .map(|&t| (t, self.series.value[k])))
    }
    fn advance(&mut self) {
        *self.at += 1;
    }
}

/// Every channel's values at the lead's (`series[0]`'s) instants, the whole record: a
/// channel sampled at the lead's instants as it is.
pub(crate) fn values_at_lead<'a>(series: &[&'a SensorSeries]) -> Vec<Cow<'a, [f64]>> {
    let Some(lead) = series.first() else {
        return Vec::new();
    };
    let t = &lead.log_time;
    series
        .iter()
        .map(|s| {
            // At the lead's instants (strictly increasing: every reader refuses a time that
            // does not increase), a channel's row values are its own samples.
            if s.log_time == *t {
                return Cow::Borrowed(&s.value[..]);
            }
            let mut at = 0;
            let mut src = At {
                series: s,
                at: &mut at,
            };
            let values = (0..t.len())
                .map(|i| {
                    in_row(&mut src, t[i], t.get(i + 1).copied()).expect("in memory: no error")
                })
                .collect();
            Cow::Owned(values)
        })
        .collect()
}

/// A sample came in that belonged to a row already given: the record's lines are not in
/// time order.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct OutOfOrder {
    /// The channel (its index in the series) and the sample's time, ns.
    pub channel: usize,
    pub t: u64,
    /// The end of the last row given, ns.
    pub given_to: u64,
}

/// How far a growing record's rows have been given: the lead's next row, and each
/// channel's next sample.
#[derive(Debug, Clone, Default)]
pub(crate) struct RowCursor {
    lead: usize,
    at: Vec<usize>,
    /// The end of the last row given (the lead's instant after it).
    given_to: Option<u64>,
    x: Vec<f64>,
}

impl RowCursor {
    /// A cursor at the record's first row, over `channels` channels.
    pub(crate) fn new(channels: usize) -> Self {
        RowCursor {
            lead: 0,
            at: vec![0; channels],
            given_to: None,
            x: vec![0.0; channels],
        }
    }

    /// Rows given so far.
    pub(crate) fn rows(&self) -> usize {
        self.lead
    }

    /// Gives `push` the rows of `series` (the lead first, as many as the cursor was made
    /// for) complete after those given before: with `finished`, every row to the record's
    /// end; else those with two more lead samples after them. Refuses, before giving any
    /// row, a record whose channels have a sample before the end of the rows given whose
    /// place was not taken.
    pub(crate) fn feed(
        &mut self,
        series: &[&SensorSeries],
        finished: bool,
        mut push: impl FnMut(u64, &[f64]),
    ) -> Result<(), OutOfOrder> {
        debug_assert_eq!(series.len(), self.at.len());
        self.check_order(series)?;
        let t = &series[0].log_time;
        let upto = if finished {
            t.len()
        } else {
            t.len().saturating_sub(2)
        };
        while self.lead < upto {
            let i = self.lead;
            let to = t.get(i + 1).copied();
            for (c, s) in series.iter().enumerate() {
                let mut src = At {
                    series: s,
                    at: &mut self.at[c],
                };
                self.x[c] = in_row(&mut src, t[i], to).expect("in memory: no error");
            }
            push(t[i], &self.x);
            self.lead += 1;
            self.given_to = to;
        }
        Ok(())
    }

    /// Every channel's next sample is at or after the end of the rows given.
    fn check_order(&self, series: &[&SensorSeries]) -> Result<(), OutOfOrder> {
        let Some(given_to) = self.given_to else {
            return Ok(());
        };
        for (c, s) in series.iter().enumerate() {
            if let Some(&t) = s.log_time.get(self.at[c]) {
                if t < given_to {
                    return Err(OutOfOrder {
                        channel: c,
                        t,
                        given_to,
                    });
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(samples: &[(u64, f64)]) -> SensorSeries {
        let mut s = SensorSeries::new("s", "strain", "m/m");
        for (k, &(t, v)) in samples.iter().enumerate() {
            s.push(t, v, 0, k as u32);
        }
        s
    }

    fn same(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
    }

    #[test]
    fn a_channel_at_the_leads_instants_is_itself_and_others_are_taken_by_time() {
        let lead = series(&[(10, 1.0), (20, 2.0), (30, 3.0), (40, 4.0)]);
        // Same instants: borrowed, the same values.
        let twin = series(&[(10, 5.0), (20, 6.0), (30, 7.0), (40, 8.0)]);
        // A dropout at 20, a sample before the lead's first, two in one row, late stamps.
        let odd = series(&[
            (5, 9.0),
            (13, 1.5),
            (33, 3.5),
            (36, 3.7),
            (47, 4.5),
            (90, 9.9),
        ]);
        let v = values_at_lead(&[&lead, &twin, &odd]);
        assert!(matches!(v[0], Cow::Borrowed(_)) && matches!(v[1], Cow::Borrowed(_)));
        assert!(same(&v[1], &[5.0, 6.0, 7.0, 8.0]));
        // Rows [10,20), [20,30), [30,40), [40,∞): 13 → 1.5; none; 33 (36 dropped); 47.
        assert!(same(&v[2], &[1.5, f64::NAN, 3.5, 4.5]), "{:?}", v[2]);
    }

    /// A seeded generator of numbers in [0, 1).
    fn lcg(x: &mut u64) -> f64 {
        *x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*x >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Three channels as a long-format file gives them: the lead at 10 ms, one with
    /// dropouts and stamps 0–3 ms late, one stamped 2 ms early; the samples in the order a
    /// logger writes them (by time).
    fn long_record(n: usize, seed: u64) -> Vec<SensorSeries> {
        let mut r = seed;
        let mut out = vec![series(&[]), series(&[]), series(&[])];
        for i in 0..n as u64 {
            let t = 1_000_000_000 + i * 10_000_000;
            out[0].push(t, i as f64, 0, i as u32);
            if lcg(&mut r) > 0.1 {
                let late = (lcg(&mut r) * 3e6) as u64;
                out[1].push(t + late, -(i as f64), 0, i as u32);
            }
            out[2].push(t - 2_000_000, 0.5 * i as f64, 0, i as u32);
        }
        out
    }

    /// The series as a look at a growing file would give them: the samples before `until`.
    fn upto(series: &[SensorSeries], until: u64) -> Vec<SensorSeries> {
        series
            .iter()
            .map(|s| {
                let k = s.log_time.partition_point(|&t| t < until);
                let mut p = SensorSeries::new("s", "strain", "m/m");
                for i in 0..k {
                    p.push(s.log_time[i], s.value[i], 0, i as u32);
                }
                p
            })
            .collect()
    }

    #[test]
    fn rows_given_look_by_look_are_those_of_the_finished_record() {
        for seed in 1..=5u64 {
            let whole = long_record(3_000, seed);
            let refs: Vec<&SensorSeries> = whole.iter().collect();
            let want = values_at_lead(&refs);
            let mut cursor = RowCursor::new(3);
            let mut got: Vec<(u64, Vec<f64>)> = Vec::new();
            let mut r = seed;
            let mut until = 1_000_000_000;
            let end = *whole[0].log_time.last().unwrap() + 1;
            while until < end {
                until = (until + (lcg(&mut r) * 400e6) as u64).min(end);
                let part = upto(&whole, until);
                let refs: Vec<&SensorSeries> = part.iter().collect();
                cursor
                    .feed(&refs, false, |t, x| got.push((t, x.to_vec())))
                    .expect("in time order");
            }
            // Two rows wait for the record to be taken as finished.
            assert_eq!(got.len(), 3_000 - 2);
            cursor
                .feed(&refs, true, |t, x| got.push((t, x.to_vec())))
                .unwrap();
            assert_eq!(cursor.rows(), 3_000);
            for (i, (t, x)) in got.iter().enumerate() {
                assert_eq!(*t, whole[0].log_time[i]);
                for c in 0..3 {
                    assert!(same(&x[c..=c], &want[c][i..=i]), "row {i} channel {c}");
                }
            }
            // The late channel lost its dropouts only; the early one sits in the row before.
            let missing = want[1].iter().filter(|v| v.is_nan()).count();
            let dropped = 3_000 - whole[1].len();
            assert_eq!(missing, dropped, "seed {seed}");
            assert_eq!(want[2][0].to_bits(), 0.5f64.to_bits());
            assert!(want[2][2_999].is_nan());
        }
    }

    /// The logger writes a scan's lines in the order lead, late channel, early channel: the
    /// early one's line (stamped 2 ms before the lead's) comes after the lead's. Cut after
    /// any line, the rows given are the finished record's: the one instant of slack.
    #[test]
    fn a_scans_lines_in_any_order_give_the_rows_of_the_finished_record() {
        let whole = long_record(400, 11);
        let refs: Vec<&SensorSeries> = whole.iter().collect();
        let want = values_at_lead(&refs);
        // The lines in the file's order: (channel, index in its series).
        let mut lines = Vec::new();
        let mut next = [0usize; 3];
        for i in 0..400 {
            let t = whole[0].log_time[i];
            for c in 0..3 {
                let s = &whole[c];
                while next[c] < s.len() && s.log_time[next[c]] < t + 5_000_000 {
                    lines.push((c, next[c]));
                    next[c] += 1;
                }
            }
        }
        assert_eq!(
            lines.len(),
            whole.iter().map(SensorSeries::len).sum::<usize>()
        );
        let mut cursor = RowCursor::new(3);
        let mut got: Vec<Vec<f64>> = Vec::new();
        for cut in 0..=lines.len() {
            let mut part: Vec<SensorSeries> = (0..3).map(|_| series(&[])).collect();
            for &(c, k) in &lines[..cut] {
                part[c].push(whole[c].log_time[k], whole[c].value[k], 0, k as u32);
            }
            let refs: Vec<&SensorSeries> = part.iter().collect();
            cursor
                .feed(&refs, cut == lines.len(), |_, x| got.push(x.to_vec()))
                .expect("a scan's lines within one instant");
        }
        assert_eq!(got.len(), 400);
        for (i, x) in got.iter().enumerate() {
            for c in 0..3 {
                assert!(same(&x[c..=c], &want[c][i..=i]), "row {i} channel {c}");
            }
        }
    }

    #[test]
    fn the_lead_is_the_channel_that_starts_first() {
        assert_eq!(lead_of([Some(5), Some(3), Some(3), None]), 1);
        assert_eq!(lead_of([None, Some(9)]), 1);
        assert_eq!(lead_of([Some(1), Some(1)]), 0);
        assert_eq!(lead_of([None, None]), 0);
    }

    #[test]
    fn a_sample_for_a_row_already_given_is_refused() {
        // Written channel by channel: the lead's day first, the other's after it.
        let whole = long_record(100, 7);
        let lead_only = vec![whole[0].clone(), series(&[]), series(&[])];
        let refs: Vec<&SensorSeries> = lead_only.iter().collect();
        let mut cursor = RowCursor::new(3);
        cursor.feed(&refs, false, |_, _| {}).unwrap();
        assert_eq!(cursor.rows(), 98);
        let refs: Vec<&SensorSeries> = whole.iter().collect();
        let e = cursor
            .feed(&refs, false, |_, _| panic!("no row"))
            .unwrap_err();
        assert_eq!(e.channel, 1);
        assert_eq!(e.given_to, whole[0].log_time[98]);
    }
}
