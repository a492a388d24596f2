//! The Rerun exporter, read back through Rerun's own reader (the Python `rerun-sdk` of the
//! same version, `rerun.experimental.RrdReader`), and its bad inputs.
#![cfg(feature = "viz")]

use crate::support::{bin, root};
use std::process::Command;

/// The Python with rerun-sdk: $BRIDGEBOUNDS_RERUN_PYTHON, else `python3` if it imports rerun.
fn rerun_python() -> Option<String> {
    let candidates = [
        std::env::var("BRIDGEBOUNDS_RERUN_PYTHON").ok(),
        Some("python3".to_string()),
    ];
    candidates.into_iter().flatten().find(|p| {
        Command::new(p)
            .args(["-c", "import rerun.experimental, mcap"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    })
}

/// The replay's deflected deck is the midpoint dynamic solution the bounds were computed
/// for: at every deflection sensor, its displacement at the sensor's node follows the stored
/// midpoint bound (minus the baseline, taken at the first frame, before the entry) within
/// 5 % of the peak, frame by frame.
fn motion_follows_the_midpoint(bounds_mcap: &std::path::Path) {
    use bridgebounds::model::bridge::{Bridge, BridgeSpec};
    let reader = bridgebounds::store::CampaignReader::open(bounds_mcap).unwrap();
    let motions = bridgebounds::predict::midpoint_motions(&reader, 20.0).unwrap();
    assert_eq!(
        motions.len(),
        reader.runs().len(),
        "a motion per predicted run"
    );
    let (_, btext) = reader.bridge_model().unwrap();
    let spec: BridgeSpec = toml::from_str(&String::from_utf8_lossy(&btext)).unwrap();
    let bridge = Bridge::from_spec(spec, std::path::Path::new("bridge.toml")).unwrap();
    let mut compared = 0;
    for m in &motions {
        let frames = m.times_ns.len();
        assert!(frames >= 40, "{}: {frames} frames at 20 fps", m.run);
        assert!(m.uz.iter().all(|f| f.len() == m.nodes.len()));
        for s in reader
            .manifest()
            .sensors
            .iter()
            .filter(|s| s.kind.quantity() == "deflection")
        {
            let span = bridge
                .spans
                .iter()
                .find(|sp| sp.number == s.span as usize)
                .unwrap();
            let g = span
                .girders
                .iter()
                .find(|g| g.number == s.girder as usize)
                .unwrap();
            let (x, y) = (span.x_start + s.x.0, g.y);
            let (node, dist) = (0..m.nodes.len())
                .map(|n| (n, (m.nodes[n][0] - x).hypot(m.nodes[n][1] - y)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap();
            assert!(
                dist < 0.05,
                "{}: no node at the sensor ({dist} m away)",
                s.id
            );
            let b = reader.bounds_series(&s.id).unwrap().unwrap();
            let mid_at = |t: u64| -> Option<f64> {
                let i = b.log_time.partition_point(|&u| u <= t);
                if i == 0 || i >= b.log_time.len() {
                    return None;
                }
                let (t0, t1) = (b.log_time[i - 1] as f64, b.log_time[i] as f64);
                let f = (t as f64 - t0) / (t1 - t0);
                Some(b.midpoint[i - 1] + f * (b.midpoint[i] - b.midpoint[i - 1]))
            };
            let pairs: Vec<(f64, f64)> = (0..frames)
                .filter_map(|k| mid_at(m.times_ns[k]).map(|v| (v, m.uz[k][node] as f64)))
                .collect();
            assert!(
                pairs.len() >= 20,
                "{} {}: {} frames inside the bounds window",
                m.run,
                s.id,
                pairs.len()
            );
            let (m0, u0) = pairs[0];
            let peak = pairs.iter().fold(0.0f64, |a, p| a.max((p.0 - m0).abs()));
            let worst = pairs
                .iter()
                .fold(0.0f64, |a, p| a.max(((p.0 - m0) - (p.1 - u0)).abs()));
            assert!(peak > 1e-4, "{}: peak {peak} m", s.id);
            assert!(
                worst <= 0.05 * peak,
                "{} {}: deck motion differs from the midpoint bound by {worst:.2e} m (peak {peak:.2e} m)",
                m.run,
                s.id
            );
            compared += 1;
        }
    }
    assert!(compared >= 7, "{compared} sensor histories compared");
}

#[test]
fn export_of_the_bundled_campaign_reads_back_in_rerun() {
    let dir = std::env::temp_dir().join(format!("bb-export-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = bin()
        .arg("run")
        .arg(root().join("recordings/cypress-bayou"))
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let rrd = dir.join("campaign.rrd");
    assert!(rrd.exists(), "run exports an .rrd beside its output");
    motion_follows_the_midpoint(&dir.join("campaign.bounds.mcap"));
    assert!(String::from_utf8_lossy(&o.stderr).contains("open it with: rerun"));
    // the export command itself, and its refusal to overwrite
    let out = dir.join("again.rrd");
    let o = bin()
        .arg("export")
        .arg(dir.join("campaign.bounds.mcap"))
        .arg("--rrd")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bin()
        .arg("export")
        .arg(dir.join("campaign.bounds.mcap"))
        .arg("--rrd")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    // an MCAP without bounds exports the measured channels and says so
    let o = bin()
        .arg("export")
        .arg(dir.join("campaign.mcap"))
        .arg("--rrd")
        .arg(dir.join("measured.rrd"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no /bounds channels"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // a viewer URL that does not answer: a clear error at once, no hang
    let t = std::time::Instant::now();
    let o = bin()
        .arg("export")
        .arg(dir.join("campaign.bounds.mcap"))
        .args(["--connect", "rerun+http://127.0.0.1:1/proxy"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no Rerun viewer answers"));
    assert!(t.elapsed().as_secs() < 10);
    match rerun_python() {
        Some(py) => {
            let o = Command::new(py)
                .arg(root().join("tests/python/test_rrd_readback.py"))
                .arg(&rrd)
                .arg(dir.join("campaign.bounds.mcap"))
                .output()
                .unwrap();
            let text = format!(
                "{}{}",
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            );
            assert!(o.status.success(), "{text}");
            assert!(text.contains("all checks passed"), "{text}");
        }
        None => {
            let msg = "SKIP rrd read-back: no Python with rerun-sdk[datafusion]==0.36.3 (set BRIDGEBOUNDS_RERUN_PYTHON)";
            if std::env::var("BRIDGEBOUNDS_REQUIRE_RERUN").is_ok_and(|v| v == "1") {
                panic!("{msg}");
            }
            eprintln!("{msg}");
        }
    }
}
