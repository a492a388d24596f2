//! `CampaignReader::sensor_windows` (what predict and check read instead of every sample):
//! for any set of time windows, overlapping or not, empty or covering everything, it must
//! give exactly the windows of `all_sensor_series`.

use crate::support::*;
use bridgebounds::store::CampaignReader;

#[test]
fn windows_equal_windows_of_all_series() {
    let tmp = TempDir::new("windows");
    let input = ingest_fixture(&tmp);
    let r = CampaignReader::open(&input).unwrap();
    let all = r.all_sensor_series().unwrap();
    let t_min = all
        .iter()
        .filter_map(|s| s.log_time.first())
        .min()
        .copied()
        .unwrap();
    let t_max = all
        .iter()
        .filter_map(|s| s.log_time.last())
        .max()
        .copied()
        .unwrap();
    let span = t_max - t_min;
    let mut windows: Vec<(u64, u64)> = r
        .runs()
        .iter()
        .map(|run| (run.start_ns, run.end_ns.saturating_add(1)))
        .collect();
    windows.extend([
        (0, u64::MAX),                        // everything
        (t_min + span / 3, t_min + span / 3), // empty
        (t_min + span / 4, t_min + span / 2), // overlaps the next
        (t_min + span / 3, t_min + 2 * span / 3 + 1),
        (t_max, t_max + 1), // the last sample only
    ]);
    let got = r.sensor_windows(&windows).unwrap();
    assert_eq!(got.len(), windows.len());
    let mut nonempty = 0;
    for (w, &(t0, t1)) in windows.iter().enumerate() {
        assert_eq!(got[w].len(), all.len());
        for (k, s) in all.iter().enumerate() {
            let want = s.window(t0, t1);
            let g = &got[w][k];
            assert_eq!(g.sensor_id, want.sensor_id);
            assert_eq!(g.log_time, want.log_time, "window {w} sensor {k}");
            assert_eq!(g.flags, want.flags);
            assert_eq!(g.sequence, want.sequence);
            assert_eq!(g.value.len(), want.value.len());
            for (a, b) in g.value.iter().zip(&want.value) {
                assert!(a == b || (a.is_nan() && b.is_nan()), "{a} vs {b}");
            }
            nonempty += usize::from(!g.log_time.is_empty());
        }
    }
    assert!(nonempty > all.len(), "the windows hold samples");
    // The whole-range window is the whole series.
    let whole = &got[windows.len() - 5];
    for (k, s) in all.iter().enumerate() {
        assert_eq!(whole[k].log_time, s.log_time);
    }
}
