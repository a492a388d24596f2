//! Issue 10, item 5: field data as it comes, on the predict and check side. A campaign
//! without a measured profile predicts on a smooth or a synthesised ISO 8608 road (stated
//! in the reports, the seed used); `dt = "auto"` chooses and states the time step; a record
//! that ends before the crossing is warned about; `info` gives each run's rates; an error is
//! said once; every writing command refuses an existing output without `--force` (exit 2,
//! the file untouched) and replaces it with `--force`.
//!
//! The campaign is the bundled one with `method = "iam"` (the expansion alone) to keep the
//! solves few; what is tested here is the road, the step and the reports, not the bounds.

use crate::support::{bridgebounds, copy_dir, edit, stderr, TempDir};
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn bundled() -> PathBuf {
    crate::support::root().join("recordings/cypress-bayou")
}

/// The bundled campaign copied into `dir/name`, its `[[road_profile]]` tables removed when
/// `profile` is false, predicting with the expansion alone plus the `[predict]` lines
/// `predict`.
fn campaign(dir: &TempDir, name: &str, profile: bool, predict: &str) -> PathBuf {
    let c = dir.join(name);
    copy_dir(&bundled(), &c);
    let path = c.join("campaign.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut out = Vec::new();
    let mut skip = false;
    for line in text.lines() {
        if line.starts_with('[') {
            skip = !profile && line.starts_with("[[road_profile");
        }
        if !skip {
            out.push(line);
        }
    }
    let text = out.join("\n") + "\n";
    assert!(profile || !text.contains("road_profile"));
    std::fs::write(&path, text).unwrap();
    edit(
        &path,
        "[predict]\nsubintervals = \"auto:2:2\"\n",
        &format!("[predict]\nmethod = \"iam\"\n{predict}"),
    );
    c
}

/// Ingests and predicts `c` into `dir`; returns (the predict output, the bounds file).
fn predict(dir: &TempDir, c: &Path, tag: &str) -> (Output, PathBuf) {
    let mcap = dir.join(&format!("{tag}.mcap"));
    let o = bridgebounds(&["ingest", s(c), "-o", s(&mcap)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let bounds = dir.join(&format!("{tag}.bounds.mcap"));
    let o = bridgebounds(&["predict", s(&mcap), "-o", s(&bounds)]);
    (o, bounds)
}

fn check_json(bounds: &Path) -> serde_json::Value {
    let o = bridgebounds(&["check", s(bounds), "--json"]);
    assert!(matches!(o.status.code(), Some(0..=2)), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Peak bounds (lower, upper) of every sensor of every run, changes from the baseline.
fn peak_bounds(j: &serde_json::Value) -> Vec<(f64, f64)> {
    j["runs"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r["sensors"].as_array().unwrap().iter())
        .map(|s| {
            (
                s["peak_lower_change"].as_f64().unwrap(),
                s["peak_upper_change"].as_f64().unwrap(),
            )
        })
        .collect()
}

/// The number a time-step statement starts with ("1.398 ms (auto: …)"), in s.
fn step_s(text: &str) -> f64 {
    let ms: f64 = text.split_whitespace().next().unwrap().parse().unwrap();
    ms * 1e-3
}

#[test]
fn a_campaign_without_a_profile_says_which_road_to_give() {
    let dir = TempDir::new("noprofile");
    let c = campaign(&dir, "c", false, "");
    let (o, bounds) = predict(&dir, &c, "none");
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    for n in [
        "predict.road",
        "no [[road_profile]]",
        "road = \"smooth\"",
        "iso:B",
    ] {
        assert!(e.contains(n), "`{n}` not in: {e}");
    }
    assert!(!bounds.exists());
    // A class that is not one, and a seed without a synthesised road.
    for (i, (lines, needle)) in [
        ("road = \"iso:Q\"\n", "iso:A"),
        ("road = \"smooth\"\nroad_seed = 3\n", "road_seed"),
        ("road = \"iso:B\"\ntyre_filter = \"huge\"\n", "tyre_filter"),
        ("road = \"iso:B\"\nlead_in = \"ramp\"\n", "lead_in"),
        ("road = \"iso:B\"\ndt = \"fast\"\n", "\"auto\""),
    ]
    .iter()
    .enumerate()
    {
        let c = campaign(&dir, &format!("bad{i}"), false, lines);
        let (o, bounds) = predict(&dir, &c, &format!("bad{i}"));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{lines}: {e}");
        assert!(e.contains(needle), "{lines}: `{needle}` not in: {e}");
        assert!(!bounds.exists());
    }
}

#[test]
fn an_iso_road_is_stated_with_its_seed_and_reproduced_by_it() {
    let dir = TempDir::new("iso");
    let c7 = campaign(&dir, "c7", false, "road = \"iso:B\"\nroad_seed = 7\n");
    let (o, b7) = predict(&dir, &c7, "seed7");
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{e}");
    assert!(e.contains("ISO 8608 class B"), "{e}");
    let j7 = check_json(&b7);
    for r in j7["runs"].as_array().unwrap() {
        let road = r["road"].as_str().unwrap();
        for n in [
            "ISO 8608 class B",
            "road_seed = 7",
            "this sample of roughness only",
        ] {
            assert!(road.contains(n), "`{n}` not in {road}");
        }
        // dt = "auto" (the default) on the synthesised road's 25 mm spacing at 17.88 m/s:
        // the dynamics would allow 2 ms (the finest step of modes to 40 Hz), one sample per
        // step needs 0.025 / 17.88 s.
        let step = r["time_step"].as_str().unwrap();
        assert!(step.contains("auto"), "{step}");
        let want = 0.025 / 17.88;
        assert!((step_s(step) - want).abs() < 1e-6, "{step} vs {want}");
    }
    // The table and the HTML report say it too.
    let o = bridgebounds(&["check", s(&b7)]);
    let table = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        table.contains("road: ISO 8608 class B synthesised with road_seed = 7"),
        "{table}"
    );
    assert!(table.contains("time step: "), "{table}");
    let html = dir.join("r.html");
    let o = bridgebounds(&["check", s(&b7), "--html", s(&html)]);
    assert!(matches!(o.status.code(), Some(0..=2)), "{}", stderr(&o));
    let h = std::fs::read_to_string(&html).unwrap();
    assert!(
        h.contains("<b>Road</b>: ISO 8608 class B"),
        "no road in the report"
    );
    // The same seed gives the same road, hence the same bounds; another seed another road.
    let (o, b7b) = predict(&dir, &c7, "seed7b");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(peak_bounds(&check_json(&b7b)), peak_bounds(&j7));
    let c8 = campaign(&dir, "c8", false, "road = \"iso:B\"\nroad_seed = 8\n");
    let (o, b8) = predict(&dir, &c8, "seed8");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_ne!(peak_bounds(&check_json(&b8)), peak_bounds(&j7));
}

#[test]
fn a_smooth_road_and_a_set_time_step_are_stated() {
    let dir = TempDir::new("smooth");
    let c = campaign(&dir, "c", false, "road = \"smooth\"\ndt = 0.0015\n");
    let (o, b) = predict(&dir, &c, "smooth");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let j = check_json(&b);
    for r in j["runs"].as_array().unwrap() {
        assert!(
            r["road"].as_str().unwrap().starts_with("smooth"),
            "{}",
            r["road"]
        );
        let step = r["time_step"].as_str().unwrap();
        assert!(step.contains("[predict] dt"), "{step}");
        assert!((step_s(step) - 0.0015).abs() < 1e-9, "{step}");
    }
    // With the measured profile and dt = "auto": the profile is stated, and on its 50 mm
    // spacing at 17.88 m/s (2.8 ms a sample) the dynamics' 2 ms step stands.
    let c = campaign(&dir, "m", true, "dt = \"auto\"\n");
    let (o, b) = predict(&dir, &c, "measured");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let j = check_json(&b);
    for r in j["runs"].as_array().unwrap() {
        assert!(
            r["road"].as_str().unwrap().contains("measured profile"),
            "{}",
            r["road"]
        );
        let step = r["time_step"].as_str().unwrap();
        assert!((step_s(step) - 0.002).abs() < 1e-9, "{step}");
    }
    // The table says the values are changes from the baseline and how sure the alignment
    // is; the JSON keeps the absolute values beside the changes.
    let o = bridgebounds(&["check", s(&b)]);
    let table = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        table.contains("values are changes from each run's baseline"),
        "{table}"
    );
    assert!(
        table.contains("alignment: identifiable; entry ±"),
        "{table}"
    );
    for r in j["runs"].as_array().unwrap() {
        assert_eq!(r["alignment_identifiable"], serde_json::Value::Bool(true));
        assert!(r["time_tolerance_s"].as_f64().unwrap() > 0.0);
        assert!(r["speed_factor_sigma"].as_f64().unwrap() > 0.0);
        for s in r["sensors"].as_array().unwrap() {
            let (abs, rel, off) = (
                s["measured_peak"].as_f64().unwrap(),
                s["measured_peak_change"].as_f64().unwrap(),
                s["baseline_offset"].as_f64().unwrap(),
            );
            // The baseline at the peak drifts from its value at the entry by at most the
            // run's drift.
            let drift = s["drift"].as_f64().unwrap_or(0.0).abs();
            assert!((abs - rel - off).abs() <= drift + 1e-12, "{s}");
        }
    }
}

/// Keeps the header and the first `rows` data rows of a raw file.
fn truncate_rows(path: &Path, header: usize, rows: usize) {
    let text = std::fs::read_to_string(path).unwrap();
    let kept: Vec<&str> = text.lines().take(header + rows).collect();
    assert_eq!(kept.len(), header + rows, "{} is shorter", path.display());
    std::fs::write(path, kept.join("\n") + "\n").unwrap();
}

#[test]
fn a_record_that_ends_on_the_bridge_is_warned_about() {
    let dir = TempDir::new("short");
    let c = campaign(&dir, "c", true, "");
    // Run 1 enters at 3.68 s and its last axle leaves 3.1 s later: 6 s of record end with
    // the truck on the bridge. TOA5: four header lines; the CSV: one.
    truncate_rows(&c.join("raw/run1_deflection.dat"), 4, 600);
    truncate_rows(&c.join("raw/run1_strain.csv"), 1, 600);
    let (o, b) = predict(&dir, &c, "short");
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{e}");
    assert!(e.contains("warning: run run1: the record ends"), "{e}");
    assert!(e.contains("still on the bridge"), "{e}");
    assert!(!e.contains("warning: run run2"), "{e}");
    let j = check_json(&b);
    let notes = j["runs"][0]["notes"].to_string();
    assert!(notes.contains("still on the bridge"), "{notes}");
}

/// The bundled campaign predicted once (measured profile, `iam`): (dir, mcap, bounds).
fn predicted() -> &'static (TempDir, PathBuf, PathBuf) {
    static P: OnceLock<(TempDir, PathBuf, PathBuf)> = OnceLock::new();
    P.get_or_init(|| {
        let dir = TempDir::new("predicted");
        let c = campaign(&dir, "c", true, "");
        let (o, b) = predict(&dir, &c, "campaign");
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let mcap = dir.join("campaign.mcap");
        (dir, mcap, b)
    })
}

#[test]
fn info_gives_each_runs_rates() {
    let (_, _, b) = predicted();
    let o = bridgebounds(&["info", s(b)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    // Over the whole file (15 min between the two runs) a 100 Hz channel shows about 2 Hz.
    assert!(out.contains("Hz over the file"), "{out}");
    let runs = out.split("runs:").nth(1).expect("a runs section");
    for run in ["run1:", "run2:"] {
        assert!(runs.contains(run), "{runs}");
    }
    let mut lines = 0;
    for l in runs
        .lines()
        .filter(|l| l.contains("/sensor/") || l.contains("/bounds/"))
    {
        assert!(l.contains(" 100.00 Hz (declared 100 Hz)"), "{l}");
        assert!(!l.contains("DISAGREES"), "{l}");
        lines += 1;
    }
    // 14 sensors and their bounds in each of the two runs.
    assert_eq!(lines, 2 * 2 * 14, "{runs}");
}

/// Sentences of a message: its parts between `:`, `;`, `(`, `)` and `. `, trimmed, of at
/// least 20 characters (shorter ones, such as a field name, may well recur).
fn sentences(text: &str) -> Vec<String> {
    text.replace(". ", "\u{1}")
        .split(|c: char| matches!(c, ':' | ';' | '(' | ')' | '\u{1}' | '\n'))
        .map(|p| p.trim().to_string())
        .filter(|p| p.chars().count() >= 20)
        .collect()
}

/// Runs a command that must fail (exit 2) and asserts that no sentence of its error
/// message (the `error:` lines; progress lines name each run alike) is said twice.
fn said_once(args: &[&str]) {
    let o = bridgebounds(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
    let message: String = e
        .lines()
        .skip_while(|l| !l.starts_with("error:"))
        .collect::<Vec<_>>()
        .join("\n");
    assert!(!message.is_empty(), "{args:?}: no error line in: {e}");
    let all = sentences(&message);
    for p in &all {
        assert_eq!(
            all.iter().filter(|q| *q == p).count(),
            1,
            "{args:?}: `{p}` said more than once in: {e}"
        );
    }
}

#[test]
fn every_error_is_said_once() {
    let dir = TempDir::new("once");
    // The time step of the issue: too large for the vehicle's modes, through `run`.
    let c = campaign(&dir, "dt", true, "dt = 0.01\n");
    said_once(&["run", s(&c), "--out", s(&dir.join("out"))]);
    let mcap = dir.join("dt.mcap");
    let o = bridgebounds(&["ingest", s(&c), "-o", s(&mcap)]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    said_once(&["predict", s(&mcap), "-o", s(&dir.join("b.mcap"))]);
    // A missing manifest, a missing file, a file that is not MCAP, a bad model, a bad
    // profile, a bad manifest value.
    said_once(&["ingest", s(dir.path()), "-o", s(&dir.join("x.mcap"))]);
    said_once(&["info", s(&dir.join("missing.mcap"))]);
    let text = dir.join("not.mcap");
    std::fs::write(&text, "not an MCAP file\n").unwrap();
    said_once(&["check", s(&text)]);
    said_once(&["info", s(&text)]);
    let bridge = dir.join("bridge.toml");
    std::fs::write(&bridge, "[deck]\nwidth = \"wide\"\n").unwrap();
    said_once(&["model", "modes", s(&bridge)]);
    let profile = dir.join("p.csv");
    std::fs::write(&profile, "distance_m,y=0\n0,0\n1,x\n").unwrap();
    said_once(&["road", "stats", s(&profile)]);
    let c = campaign(&dir, "speed", true, "");
    edit(
        &c.join("campaign.toml"),
        "speed = \"17.88 m/s\"",
        "speed = \"fast\"",
    );
    said_once(&["ingest", s(&c), "-o", s(&dir.join("y.mcap"))]);
}

/// Runs a writing command twice over `out`: without `--force` it must exit 2 naming
/// `--force` and leave the file as it was; with `--force` it must replace it.
fn refuses_then_replaces(args: &[&str], out: &Path) {
    if !out.exists() {
        let o = bridgebounds(args);
        assert!(
            matches!(o.status.code(), Some(0) | Some(1)),
            "{args:?}: {}",
            stderr(&o)
        );
    }
    assert!(out.exists(), "{args:?} did not write {}", out.display());
    let marker = b"an existing file the command must not replace silently\n";
    std::fs::write(out, marker).unwrap();
    let o = bridgebounds(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
    assert!(e.contains("--force"), "{args:?}: {e}");
    assert_eq!(std::fs::read(out).unwrap(), marker, "{args:?} replaced it");
    let mut forced = args.to_vec();
    forced.push("--force");
    let o = bridgebounds(&forced);
    assert!(
        matches!(o.status.code(), Some(0) | Some(1)),
        "{forced:?}: {}",
        stderr(&o)
    );
    assert_ne!(
        std::fs::read(out).unwrap(),
        marker,
        "{forced:?} did not replace it"
    );
}

#[test]
fn every_writing_command_needs_force_to_replace() {
    let (dir, mcap, bounds) = predicted();
    let c = dir.join("c");
    refuses_then_replaces(&["ingest", s(&c), "-o", s(mcap)], mcap);
    let b2 = dir.join("again.bounds.mcap");
    refuses_then_replaces(&["predict", s(mcap), "-o", s(&b2)], &b2);
    let junit = dir.join("check.xml");
    refuses_then_replaces(&["check", s(bounds), "--junit", s(&junit)], &junit);
    let html = dir.join("report.html");
    refuses_then_replaces(&["check", s(bounds), "--html", s(&html)], &html);
    let png = dir.join("png");
    let o = bridgebounds(&["check", s(bounds), "--png", s(&png)]);
    assert!(matches!(o.status.code(), Some(0..=1)), "{}", stderr(&o));
    refuses_then_replaces(
        &["check", s(bounds), "--png", s(&png)],
        &png.join("run1_G1-D.png"),
    );
    let paper = crate::support::root().join("examples/paper/bridge.toml");
    let sim = dir.join("sim.csv");
    refuses_then_replaces(
        &[
            "simulate",
            "--bridge",
            s(&paper),
            "--vehicle",
            "dump-truck-2-axle",
            "--speed",
            "20",
            "--lane",
            "right",
            "-o",
            s(&sim),
        ],
        &sim,
    );
    let fe = dir.join("fe.json");
    refuses_then_replaces(&["model", "export", s(&paper), "--json", s(&fe)], &fe);
    let py = dir.join("model.py");
    refuses_then_replaces(&["model", "export", s(&paper), "--opensees", s(&py)], &py);
    let road = dir.join("road.csv");
    refuses_then_replaces(
        &[
            "road",
            "synth",
            "--class",
            "B",
            "--length",
            "50",
            "-o",
            s(&road),
        ],
        &road,
    );
    let raw = dir.join("raw-only");
    copy_dir(&c.join("raw"), &raw);
    refuses_then_replaces(&["init", s(&raw)], &raw.join("campaign.toml"));
    #[cfg(feature = "viz")]
    {
        let rrd = dir.join("replay.rrd");
        refuses_then_replaces(&["export", s(bounds), "--rrd", s(&rrd)], &rrd);
    }
}

#[test]
fn run_and_bounds_need_force_to_replace_their_directories() {
    let dir = TempDir::new("force-dirs");
    let c = campaign(&dir, "c", true, "");
    let out = dir.join("out");
    refuses_then_replaces(&["run", s(&c), "--out", s(&out)], &out.join("check.json"));
    let paper = crate::support::root().join("examples/paper");
    let bdir = dir.join("bounds");
    refuses_then_replaces(
        &[
            "bounds",
            "--bridge",
            s(&paper.join("bridge.toml")),
            "--vehicle",
            "paper-5-axle",
            "--params",
            s(&paper.join("parameters.toml")),
            "--speed",
            "20",
            "--lane",
            "right",
            "--method",
            "iam",
            "--out",
            s(&bdir),
        ],
        &bdir.join("bounds.csv"),
    );
}

/// `reproduce` and `watch` refuse an earlier output before any work (their `--force` runs
/// take minutes or a whole day, so only the refusal is tested here): exit 2, `--force`
/// named, the file as it was.
#[test]
fn reproduce_and_watch_refuse_an_existing_output_without_force() {
    let dir = TempDir::new("force-long");
    let marker = b"an earlier output\n";
    let repro = dir.join("repro");
    std::fs::create_dir_all(&repro).unwrap();
    std::fs::write(repro.join("table2.md"), marker).unwrap();
    let watch_out = dir.join("watch-out");
    std::fs::create_dir_all(&watch_out).unwrap();
    std::fs::write(watch_out.join("check.json"), marker).unwrap();
    let c = dir.join("c");
    copy_dir(&bundled(), &c);
    for (args, kept) in [
        (
            vec!["reproduce", "--table", "2", "--quick", "--out", s(&repro)],
            repro.join("table2.md"),
        ),
        (
            vec!["watch", s(&c), "--out", s(&watch_out), "--until-complete"],
            watch_out.join("check.json"),
        ),
    ] {
        let o = bridgebounds(&args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains("--force"), "{args:?}: {e}");
        assert_eq!(
            std::fs::read(&kept).unwrap(),
            marker,
            "{args:?} replaced it"
        );
    }
}
