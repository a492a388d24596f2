//! Runs in decreasing x: the bundled campaign turned by 180° about the bridge's centre
//! must give the same bounds.
//!
//! The Cypress Bayou model is symmetric (three equal spans, girders placed symmetrically,
//! diaphragms at the ends and midspan), so a truck driving in −x in the lane at W − y, with
//! the profile laid out in −x and every sensor moved to (span 4 − s, girder 8 − g), is the
//! same physical problem as the original run. `predict` mirrors decreasing-x runs
//! internally; this checks that the mirroring of spans, girders, lanes and the road profile
//! is right by comparing the peak bounds of both files.

use crate::support::copy_dir;

use bridgebounds::store::CampaignReader;
use std::path::{Path, PathBuf};
use std::process::Command;

fn campaign_dir() -> PathBuf {
    crate::support::root().join("recordings/cypress-bayou")
}

fn predict(dir: &Path, out: &Path) {
    let o = Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .args(["run", dir.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The manifest turned by 180°: runs in −x in the lane at W − y, profile laid in −x from
/// the far end, sensors at span 1, girder 8 − g and y = W − y.
fn rotated(text: &str) -> String {
    let mut parts: Vec<String> = text.split("[[sensor]]").map(str::to_string).collect();
    for p in parts.iter_mut().skip(1) {
        let g: usize = p
            .lines()
            .find_map(|l| l.strip_prefix("girder = "))
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        *p = p.replacen(
            &format!("girder = {g}\nspan = 3"),
            &format!("girder = {}\nspan = 1", 8 - g),
            1,
        );
        // The sensor moves across the deck with its girder: y → W − y (W = 12.8 m).
        let y_line = p
            .lines()
            .find(|l| l.starts_with("y = \""))
            .unwrap()
            .to_string();
        let y: f64 = y_line[5..].trim_end_matches(" m\"").parse().unwrap();
        *p = p.replacen(&y_line, &format!("y = \"{:.2} m\"", 12.8 - y), 1);
    }
    parts
        .join("[[sensor]]")
        .replace(
            "direction = \"increasing-x\"",
            "direction = \"decreasing-x\"",
        )
        .replace("lane = \"lane1\"", "lane = \"9.45 m\"")
        .replace(
            "x_start = \"-40 m\"",
            "x_start = \"90.292 m\"\ndirection = \"decreasing-x\"",
        )
        .replace("y = \"4.265 m\"", "y = \"8.535 m\"")
        .replace("y = \"2.435 m\"", "y = \"10.365 m\"")
}

#[test]
fn decreasing_x_run_equals_the_rotated_increasing_run() {
    let tmp = std::env::temp_dir().join(format!("bridgebounds-mirror-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let a = tmp.join("a");
    let b = tmp.join("b");
    copy_dir(&campaign_dir(), &a);
    copy_dir(&campaign_dir(), &b);
    let text = std::fs::read_to_string(b.join("campaign.toml")).unwrap();
    let rot = rotated(&text);
    assert_ne!(rot, text);
    assert!(rot.contains("girder = 7\nspan = 1"));
    std::fs::write(b.join("campaign.toml"), rot).unwrap();
    predict(&a, &tmp.join("a-out"));
    predict(&b, &tmp.join("b-out"));
    let ra = CampaignReader::open(&tmp.join("a-out/campaign.bounds.mcap")).unwrap();
    let rb = CampaignReader::open(&tmp.join("b-out/campaign.bounds.mcap")).unwrap();
    use bridgebounds::store::records::{from_metadata, PredictionRecord};
    let ma: PredictionRecord = from_metadata(ra.metadata("predict.run1").unwrap()).unwrap();
    let mb: PredictionRecord = from_metadata(rb.metadata("predict.run1").unwrap()).unwrap();
    let mut compared = 0;
    for (k_s, s) in ra.manifest().sensors.iter().enumerate() {
        let (pa, pb) = (&ma.sensors[k_s], &mb.sensors[k_s]);
        for key in ["peak_lower", "peak_upper", "peak_midpoint"] {
            let k = format!("{}.{key}", s.id);
            let pick = |p: &bridgebounds::store::records::SensorPredictionRecord| match key {
                "peak_lower" => p.peak_lower,
                "peak_upper" => p.peak_upper,
                _ => p.peak_midpoint,
            };
            let (va, vb) = (pick(pa), pick(pb));
            let scale: f64 = pa.peak_lower.abs().max(1e-9);
            assert!(
                (va - vb).abs() <= 1e-6 * scale,
                "{k}: increasing-x {va:e}, rotated decreasing-x {vb:e}"
            );
            compared += 1;
        }
        // The bounds time histories too.
        let ba = ra.bounds_series(&s.id).unwrap().unwrap();
        let bb = rb.bounds_series(&s.id).unwrap().unwrap();
        assert_eq!(ba.log_time, bb.log_time);
        let peak = ba
            .lower
            .iter()
            .chain(&ba.upper)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..ba.lower.len() {
            assert!(
                (ba.lower[i] - bb.lower[i]).abs() <= 1e-6 * peak,
                "{} lower at {i}",
                s.id
            );
            assert!(
                (ba.upper[i] - bb.upper[i]).abs() <= 1e-6 * peak,
                "{} upper at {i}",
                s.id
            );
        }
    }
    assert_eq!(compared, 42);
    let _ = std::fs::remove_dir_all(&tmp);
}
