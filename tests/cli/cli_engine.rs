//! The engine commands as a user meets them: `model modes|static|export` and `simulate`,
//! their outputs, and their errors on bad input (exit code 2, a message naming the file
//! and field, never a panic).

use crate::support::{bin, fails_with, paper_bridge, stderr, tmpdir};
use std::path::{Path, PathBuf};

/// Writes a variant of the paper bridge with one line replaced.
fn variant(dir: &Path, name: &str, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(paper_bridge()).unwrap();
    assert!(text.contains(from), "{from}");
    let p = dir.join(name);
    std::fs::write(&p, text.replacen(from, to, 1)).unwrap();
    p
}

#[test]
fn modes_json_lists_sorted_frequencies() {
    let o = bin()
        .args(["model", "modes"])
        .arg(paper_bridge())
        .args(["--count", "6", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f: Vec<f64> = v["frequencies_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(f.len(), 6);
    assert!(f.windows(2).all(|w| w[0] <= w[1]));
    assert!(f[0] > 5.0 && f[0] < 15.0, "first mode {} Hz", f[0]);
    assert_eq!(v["modes"][0]["family"], "vertical bending");
}

#[test]
fn static_reports_the_largest_deflection_under_the_load() {
    let o = bin()
        .args(["model", "static"])
        .arg(paper_bridge())
        .args(["--load", "6.095,7.005,100000", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let d = v["displacements"].as_array().unwrap();
    let min = d
        .iter()
        .min_by(|a, b| {
            a["uz_m"]
                .as_f64()
                .unwrap()
                .total_cmp(&b["uz_m"].as_f64().unwrap())
        })
        .unwrap();
    assert_eq!(min["girder"], 4);
    assert!((min["xyz"][0].as_f64().unwrap() - 6.095).abs() < 1e-9);
}

#[test]
fn export_then_explicit_model_gives_the_same_frequencies() {
    let dir = tmpdir("export");
    let fe = dir.join("fe.json");
    let o = bin()
        .args(["model", "export"])
        .arg(paper_bridge())
        .arg("--json")
        .arg(&fe)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&fe).unwrap()).unwrap();
    assert_eq!(v["format"], "bridgebounds.fe-model");
    assert_eq!(v["elements"][0]["group"], "girder-1");
    // refuses to overwrite without --force
    let o = bin()
        .args(["model", "export"])
        .arg(paper_bridge())
        .arg("--json")
        .arg(&fe)
        .output()
        .unwrap();
    fails_with(o, &["exists", "--force"]);
    // An explicit bridge built on the exported model, with the girder lines named.
    let mut lines = Vec::new();
    for g in 0..5 {
        lines.push(
            (0..19)
                .map(|l| (l * 5 + g).to_string())
                .collect::<Vec<_>>()
                .join(", "),
        );
    }
    let explicit = format!(
        "name = \"explicit\"\ndeck_width = 9.75\napproach_length = 50.0\nlanes = [{{ name = \"right\", center = 7.92 }}]\n[explicit]\nfe_model = \"fe.json\"\ngirder_lines = [{}]\n",
        lines.iter().map(|l| format!("[{l}]")).collect::<Vec<_>>().join(", ")
    );
    std::fs::write(dir.join("explicit.toml"), explicit).unwrap();
    let freqs = |p: &Path| -> Vec<f64> {
        let o = bin()
            .args(["model", "modes"])
            .arg(p)
            .args(["--count", "8", "--json"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["frequencies_hz"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let a = freqs(&paper_bridge());
    let b = freqs(&dir.join("explicit.toml"));
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-9 * x, "{x} vs {y}");
    }
}

#[test]
fn simulate_writes_a_csv_with_units_and_locations() {
    let dir = tmpdir("sim");
    let out = dir.join("out.csv");
    let o = bin()
        .args(["simulate", "--bridge"])
        .arg(paper_bridge())
        .args([
            "--vehicle",
            "paper-5-axle",
            "--speed",
            "20",
            "--lane",
            "right",
            "--road",
            "good",
            "--seed",
            "1",
        ])
        .args(["--response", "deflection:4", "--response", "moment:4"])
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let header = text.lines().next().unwrap();
    assert!(header.starts_with("time [s],front_axle_x [m],deflection span1 girder4 x=6.095m [m],moment span1 girder4 x=6.095m [N·m]"), "{header}");
    let rows = text.lines().count() - 1;
    assert!(rows > 3000, "{rows} rows");
    // Same seed, same output (bit for bit).
    let out2 = dir.join("out2.csv");
    let o = bin()
        .args(["simulate", "--bridge"])
        .arg(paper_bridge())
        .args([
            "--vehicle",
            "paper-5-axle",
            "--speed",
            "20",
            "--lane",
            "right",
            "--road",
            "good",
            "--seed",
            "1",
        ])
        .args(["--response", "deflection:4", "--response", "moment:4"])
        .arg("-o")
        .arg(&out2)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert_eq!(text, std::fs::read_to_string(&out2).unwrap());
}

#[test]
fn simulate_accepts_a_measured_profile_and_rejects_a_short_one() {
    let dir = tmpdir("profile");
    let mut csv = String::from("distance_m,y=-0.9,y=0.9\n");
    for i in 0..=2000 {
        let x = -70.0 + i as f64 * 0.05;
        csv += &format!(
            "{x:.3},{:.6},{:.6}\n",
            0.002 * (0.7 * x).sin(),
            0.002 * (0.7 * x + 0.3).sin()
        );
    }
    std::fs::write(dir.join("p.csv"), &csv).unwrap();
    let run = |profile: &str| {
        bin()
            .args(["simulate", "--bridge"])
            .arg(paper_bridge())
            .args([
                "--vehicle",
                "paper-5-axle",
                "--speed",
                "20",
                "--lane",
                "right",
                "--profile",
            ])
            .arg(dir.join(profile))
            .args(["--response", "deflection:4", "-o"])
            .arg(dir.join(format!("{profile}.out.csv")))
            .output()
            .unwrap()
    };
    let o = run("p.csv");
    assert!(o.status.success(), "{}", stderr(&o));
    let short: String = csv.lines().take(500).collect::<Vec<_>>().join("\n");
    std::fs::write(dir.join("short.csv"), short).unwrap();
    fails_with(run("short.csv"), &["short.csv", "covers", "needs"]);
    std::fs::write(dir.join("bad.csv"), "distance_m,y=0\n0,0\n0.05,abc\n").unwrap();
    fails_with(run("bad.csv"), &["bad.csv", "line 3", "abc"]);
}

#[test]
fn bad_bridge_files_name_the_file_and_field() {
    let dir = tmpdir("bad");
    let cases: Vec<(&str, &str, &str, Vec<&str>)> = vec![
        (
            "neg_e.toml",
            "E = 3.45e10",
            "E = -3.45e10",
            vec!["neg_e.toml", "girder.E", "positive"],
        ),
        (
            "zero_span.toml",
            "span_lengths = [12.19]",
            "span_lengths = [0.0]",
            vec!["span_lengths[0]", "positive"],
        ),
        ("nan.toml", "Iy = 4.012e-2", "Iy = nan", vec!["girder.Iy"]),
        (
            "unknown.toml",
            "girders = 5",
            "girders = 5\ngirdrs = 3",
            vec!["unknown.toml", "line", "girdrs"],
        ),
        (
            "syntax.toml",
            "girders = 5",
            "girders = = 5",
            vec!["syntax.toml", "line"],
        ),
        (
            "lane.toml",
            "center = 7.92",
            "center = 12.0",
            vec!["lanes[1].center", "outside the deck"],
        ),
        (
            "mass.toml",
            "weight_per_length = 1.431e4    # a4",
            "weight_per_length = 1.431e4\nmass_per_length = 1459.0",
            vec!["girder.mass_per_length", "not both"],
        ),
        (
            "wide.toml",
            "girder_spacing = 2.13",
            "girder_spacing = 3.0",
            vec!["girder_spacing", "wider than the deck"],
        ),
    ];
    for (name, from, to, needles) in cases {
        let p = variant(&dir, name, from, to);
        let o = bin().args(["model", "modes"]).arg(&p).output().unwrap();
        fails_with(o, &needles);
    }
    let o = bin()
        .args(["model", "modes"])
        .arg(dir.join("missing.toml"))
        .output()
        .unwrap();
    fails_with(o, &["missing.toml", "cannot read"]);
}

#[test]
fn bad_crossings_are_refused() {
    let dir = tmpdir("crossing");
    let sim = |extra: &[&str]| {
        bin()
            .args(["simulate", "--bridge"])
            .arg(paper_bridge())
            .args(extra)
            .arg("-o")
            .arg(dir.join("x.csv"))
            .output()
            .unwrap()
    };
    fails_with(
        sim(&[
            "--vehicle",
            "paper-5-axle",
            "--speed",
            "20",
            "--lane",
            "y=9.5",
        ]),
        &["run off the deck"],
    );
    fails_with(
        sim(&[
            "--vehicle",
            "paper-5-axle",
            "--speed",
            "-3",
            "--lane",
            "right",
        ]),
        &["speed"],
    );
    fails_with(
        sim(&[
            "--vehicle",
            "paper-5-axle",
            "--speed",
            "20",
            "--lane",
            "right",
            "--dt",
            "0.05",
        ]),
        &["too large for accuracy"],
    );
    fails_with(
        sim(&["--vehicle", "nope", "--speed", "20", "--lane", "right"]),
        &["nope"],
    );
    fails_with(
        sim(&[
            "--vehicle",
            "paper-5-axle",
            "--speed",
            "20",
            "--lane",
            "middle",
        ]),
        &["no such lane", "right"],
    );
    fails_with(
        sim(&[
            "--vehicle",
            "paper-5-axle",
            "--speed",
            "20",
            "--lane",
            "right",
            "--road",
            "bumpy",
        ]),
        &["bumpy"],
    );
    fails_with(
        sim(&[
            "--vehicle",
            "paper-5-axle",
            "--speed",
            "20",
            "--lane",
            "right",
            "--response",
            "deflection:9",
        ]),
        &["girder 9"],
    );
    // a vehicle wider than the deck
    let narrow = variant(&dir, "narrow.toml", "deck_width = 9.75", "deck_width = 1.5");
    let o = bin()
        .args(["simulate", "--bridge"])
        .arg(&narrow)
        .args([
            "--vehicle",
            "paper-5-axle",
            "--speed",
            "20",
            "--lane",
            "y=0.75",
            "-o",
        ])
        .arg(dir.join("y.csv"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

#[test]
fn multi_span_bridge_and_lumped_mass() {
    let dir = tmpdir("multi");
    let p = variant(
        &dir,
        "three.toml",
        "span_lengths = [12.19]",
        "span_lengths = [12.19, 12.19, 12.19]",
    );
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace("mass = \"consistent\"", "mass = \"lumped\"");
    std::fs::write(&p, text).unwrap();
    let o = bin()
        .args(["model", "modes"])
        .arg(&p)
        .args(["--count", "3", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let f: Vec<f64> = v["frequencies_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    // three identical independent spans: the fundamental appears three times
    assert!((f[0] - f[2]).abs() < 1e-6 * f[0], "{f:?}");
    let o = bin()
        .args(["simulate", "--bridge"])
        .arg(&p)
        .args([
            "--vehicle",
            "dump-truck-2-axle",
            "--speed",
            "17.88",
            "--lane",
            "right",
            "--response",
            "deflection:4:0.5:3",
            "--response",
            "deflection:4:0.5:1",
            "-o",
        ])
        .arg(dir.join("m.csv"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.join("m.csv")).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // span 1 peaks before span 3
    let argmin = |c: usize| {
        rows.iter()
            .enumerate()
            .min_by(|a, b| a.1[c].total_cmp(&b.1[c]))
            .unwrap()
            .0
    };
    assert!(argmin(3) < argmin(2));
}

#[test]
fn derived_time_step_follows_the_roughness_and_the_retained_modes() {
    let dir = tmpdir("dtauto");
    let o = bin()
        .args(["simulate", "--bridge"])
        .arg(paper_bridge())
        .args([
            "--vehicle",
            "dump-truck-2-axle",
            "--speed",
            "20",
            "--lane",
            "right",
            "--dt",
            "auto",
            "--response",
            "deflection:4",
            "-o",
        ])
        .arg(dir.join("a.csv"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    // The rule of predict's `dt = "auto"`: 12 steps per period of the roughness the tyres
    // pass at 20 m/s (v / 0.25 m = 80 Hz), faster than the dump truck's modes, and coarser
    // than 12 steps per period of the highest retained bridge mode (99 Hz).
    assert!(e.contains("(auto: 12 steps per period of 80.0 Hz"), "{e}");
    assert!(e.contains("highest retained bridge mode"), "{e}");
    let text = std::fs::read_to_string(dir.join("a.csv")).unwrap();
    let t: Vec<f64> = text
        .lines()
        .skip(1)
        .take(2)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    let dt = t[1] - t[0];
    assert!((dt - 1.0 / 960.0).abs() < 2e-6, "dt = {dt}");
    fails_with(
        bin()
            .args(["simulate", "--bridge"])
            .arg(paper_bridge())
            .args([
                "--vehicle",
                "dump-truck-2-axle",
                "--speed",
                "20",
                "--lane",
                "right",
                "--dt",
                "fast",
                "-o",
            ])
            .arg(dir.join("b.csv"))
            .output()
            .unwrap(),
        &["--dt", "auto"],
    );
}

#[test]
fn road_synth_then_stats_and_simulate_on_it() {
    let dir = tmpdir("road");
    let p = dir.join("c.csv");
    let o = bin()
        .args([
            "road", "synth", "--class", "C", "--length", "400", "--seed", "3", "-o",
        ])
        .arg(&p)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let o = bin()
        .args(["road", "stats", "--json"])
        .arg(&p)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for t in v.as_array().unwrap() {
        assert_eq!(t["iso8608_class"], "C");
        let iri = t["iri_m_per_km"].as_f64().unwrap();
        assert!(iri > 2.0 && iri < 20.0, "IRI {iri}");
    }
    let o = bin()
        .args(["simulate", "--bridge"])
        .arg(paper_bridge())
        .args([
            "--vehicle",
            "paper-5-axle",
            "--speed",
            "20",
            "--lane",
            "right",
            "--profile",
        ])
        .arg(&p)
        .args(["--response", "deflection:4", "-o"])
        .arg(dir.join("s.csv"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    fails_with(
        bin()
            .args(["road", "synth", "--class", "Q", "-o"])
            .arg(dir.join("q.csv"))
            .output()
            .unwrap(),
        &["--class `Q`"],
    );
}
