//! End-to-end pipeline on the bundled SYNTHETIC campaign `recordings/cypress-bayou`:
//! `run` (ingest → predict → check), the reports, and the bad inputs of predict and check.
//!
//! The full run is done once (shared by the tests that read its outputs); each bad-input
//! case works on its own copy of the campaign and must exit with code 2 and a message that
//! names the file and the field, leaving the inputs unchanged.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use crate::support::{copy_dir, TempDir};

fn campaign_dir() -> PathBuf {
    crate::support::root().join("recordings/cypress-bayou")
}

fn bridgebounds(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .args(args)
        .output()
        .expect("run bridgebounds")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The outputs of one `bridgebounds run` of the bundled campaign.
struct RunOutputs {
    _tmp: TempDir,
    out: PathBuf,
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn full_run() -> &'static RunOutputs {
    static R: OnceLock<RunOutputs> = OnceLock::new();
    R.get_or_init(|| {
        let tmp = TempDir::new("run");
        let out = tmp.join("out");
        let o = bridgebounds(&["run", s(&campaign_dir()), "--out", s(&out)]);
        RunOutputs {
            _tmp: tmp,
            out,
            code: o.status.code(),
            stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        }
    })
}

#[test]
fn run_passes_run1_fails_run2_exit_1() {
    let r = full_run();
    assert_eq!(
        r.code,
        Some(1),
        "stdout:\n{}\nstderr:\n{}",
        r.stdout,
        r.stderr
    );
    assert!(r.stdout.contains("run run1: PASS"), "{}", r.stdout);
    assert!(r.stdout.contains("run run2: FAIL"), "{}", r.stdout);
    assert!(r.stdout.contains("SYNTHETIC"), "{}", r.stdout);
    for f in [
        "campaign.mcap",
        "campaign.bounds.mcap",
        "check.json",
        "check.junit.xml",
        "report.html",
    ] {
        assert!(r.out.join(f).is_file(), "{f} written");
    }
    // Progress on stderr: the three stages and the alignment of run 2.
    for n in ["[1/3] ingest", "[2/3] predict", "[3/3] check", "entry at"] {
        assert!(r.stderr.contains(n), "stderr lacks {n:?}:\n{}", r.stderr);
    }
}

#[test]
fn html_report_shows_the_verdicts_and_a_plot_per_sensor_and_run() {
    let r = full_run();
    let text = std::fs::read_to_string(r.out.join("report.html")).unwrap();
    assert!(text.len() < 5_000_000, "{} bytes", text.len());
    assert!(!text.contains("<script") && !text.contains("<link"));
    assert_eq!(text.matches("<svg class=\"plot\"").count(), 2 * 14);
    // The matrix: run1 passes, run2 fails; the failing plots mark samples outside and
    // annotate the worst exceedance.
    let matrix = &text[text.find("id=\"summary\"").unwrap()..text.find("<h2>Campaign").unwrap()];
    assert!(
        matrix.contains("<td class=\"pass\"><b>pass</b>"),
        "{matrix}"
    );
    assert!(
        matrix.contains("<td class=\"fail\"><b>fail</b>"),
        "{matrix}"
    );
    let run2 = &text[text.find("id=\"run-run2\"").unwrap()..];
    assert!(run2.contains("class=\"out\"") && run2.contains("worst exceedance"));
    assert!(text.contains("girder.E"), "the fitted parameters");
    assert_eq!(
        text.matches("class=\"hash\"").count(),
        1 + 8,
        "the MCAP and its 8 attachments"
    );
}

#[test]
fn json_report_has_the_figures() {
    let r = full_run();
    let text = std::fs::read_to_string(r.out.join("check.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["verdict"], "fail");
    let runs = v["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[0]["run"], "run1");
    assert_eq!(runs[0]["verdict"], "pass");
    assert_eq!(runs[1]["verdict"], "fail");
    assert_eq!(runs[0]["alignment"], "recorded-verified");
    assert_eq!(runs[1]["alignment"], "estimated");
    // run 2 (girder E far below the interval): the free fit says so
    let diag = runs[1]["diagnosis"].as_array().unwrap();
    assert!(
        diag.iter()
            .any(|d| d.as_str().unwrap().starts_with("girder.E")),
        "{diag:?}"
    );
    assert!(runs[0]["diagnosis"]
        .as_array()
        .unwrap()
        .iter()
        .all(|d| !d.as_str().unwrap().starts_with("girder.E")));
    for run in runs {
        let sensors = run["sensors"].as_array().unwrap();
        assert_eq!(sensors.len(), 14);
        for sn in sensors {
            for key in [
                "sensor",
                "verdict",
                "fraction_inside",
                "samples",
                "tolerance",
                "noise_sigma",
                "noise_source",
                "measured_peak",
                "peak_lower",
                "peak_upper",
                "peak_inside",
                "worst_exceedance",
                "worst_exceedance_time",
                "worst_exceedance_s",
                "baseline_offset",
                "drift",
            ] {
                assert!(sn.get(key).is_some(), "sensor object lacks {key}: {sn}");
            }
            assert!(sn["samples"].as_u64().unwrap() > 300, "{sn}");
        }
    }
    // Run 1: every sensor passes; run 2: the girder-4 deflection is clearly outside.
    assert!(runs[0]["sensors"]
        .as_array()
        .unwrap()
        .iter()
        .all(|x| x["verdict"] == "pass"));
    let g4 = runs[1]["sensors"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["sensor"] == "G4-D")
        .unwrap();
    assert_eq!(g4["verdict"], "fail");
    assert_eq!(g4["peak_inside"], false);
    assert!(g4["measured_peak"].as_f64().unwrap() < g4["peak_lower"].as_f64().unwrap());
    // check --json prints the same report on stdout, with the same exit code.
    let o = bridgebounds(&["check", s(&r.out.join("campaign.bounds.mcap")), "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let w: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(w["runs"][0]["verdict"], "pass");
    assert_eq!(w["runs"][1]["verdict"], "fail");
}

/// A minimal XML well-formedness check: balanced, properly nested tags, quoted attributes.
fn check_xml(text: &str) -> Vec<(String, String)> {
    let mut stack: Vec<String> = Vec::new();
    let mut elements = Vec::new();
    let mut rest = text;
    if let Some(r) = rest.strip_prefix("<?xml") {
        rest = &r[r.find("?>").expect("end of declaration") + 2..];
    }
    while let Some(i) = rest.find('<') {
        assert!(
            !rest[..i].contains('>'),
            "stray '>' in text: {:?}",
            &rest[..i]
        );
        let j = rest[i..].find('>').expect("unclosed tag") + i;
        let tag = &rest[i + 1..j];
        assert!(!tag.contains('<'), "'<' inside a tag: {tag}");
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(stack.pop().as_deref(), Some(name.trim()), "nesting");
        } else {
            let self_closing = tag.ends_with('/');
            let body = tag.trim_end_matches('/');
            let name = body.split_whitespace().next().unwrap().to_string();
            assert_eq!(body.matches('"').count() % 2, 0, "quotes in {tag}");
            elements.push((name.clone(), body.to_string()));
            if !self_closing {
                stack.push(name);
            }
        }
        rest = &rest[j + 1..];
    }
    assert!(stack.is_empty(), "unclosed elements {stack:?}");
    elements
}

#[test]
fn junit_is_well_formed_with_one_testcase_per_sensor() {
    let r = full_run();
    let text = std::fs::read_to_string(r.out.join("check.junit.xml")).unwrap();
    let el = check_xml(&text);
    let cases: Vec<&(String, String)> = el.iter().filter(|e| e.0 == "testcase").collect();
    assert_eq!(cases.len(), 28, "14 sensors × 2 runs");
    let failures = el.iter().filter(|e| e.0 == "failure").count();
    assert!(
        (1..=14).contains(&failures),
        "failures only in run 2: {failures}"
    );
    assert_eq!(el.iter().filter(|e| e.0 == "testsuite").count(), 2);
    // check --junit writes the same.
    let tmp = TempDir::new("junit");
    let j = tmp.join("j.xml");
    let o = bridgebounds(&[
        "check",
        s(&r.out.join("campaign.bounds.mcap")),
        "--junit",
        s(&j),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(std::fs::read_to_string(&j).unwrap(), text);
}

#[test]
fn bounds_file_holds_inputs_and_metadata() {
    let r = full_run();
    let o = bridgebounds(&["info", s(&r.out.join("campaign.bounds.mcap")), "--full"]);
    assert_eq!(o.status.code(), Some(0));
    let info = String::from_utf8_lossy(&o.stdout);
    for n in [
        "/sensor/G4-D/deflection",
        "/bounds/G4-D/deflection",
        "/bounds/G7-S/strain",
        "/road/profile/lane1-left",
        "raw/run1_deflection.dat",
        "profile/lane1.erd",
        "predict.run1",
        "predict.run2",
        "baseline_offset",
        "fit_in_box",
        "program = bridgebounds",
    ] {
        assert!(info.contains(n), "info lacks {n:?}:\n{info}");
    }
}

/// `run` works in a temporary directory renamed into place at the end; what it writes must
/// name the final files, never the temporary directory.
#[test]
fn run_outputs_name_the_final_directory() {
    let r = full_run();
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(r.out.join("check.json")).unwrap()).unwrap();
    assert_eq!(
        json["file"].as_str(),
        Some(s(&r.out.join("campaign.bounds.mcap")))
    );
    let html = std::fs::read_to_string(r.out.join("report.html")).unwrap();
    assert!(html.contains(&format!(
        "check of <code>{}</code>",
        r.out.join("campaign.bounds.mcap").display()
    )));
    let o = bridgebounds(&["info", s(&r.out.join("campaign.bounds.mcap")), "--full"]);
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(
        info.contains(&format!(
            "input = {}",
            r.out.join("campaign.mcap").display()
        )),
        "the predict metadata does not name the final campaign.mcap:\n{info}"
    );
    for name in [
        "check.json",
        "report.html",
        "check.junit.xml",
        "campaign.bounds.mcap",
    ] {
        let bytes = std::fs::read(r.out.join(name)).unwrap();
        assert!(
            !bytes.windows(5).any(|w| w == b".tmp-"),
            "{name} names the temporary directory"
        );
    }
}

#[test]
fn corrupted_bounds_file_is_invalid_data() {
    let r = full_run();
    let tmp = TempDir::new("corrupt");
    let mut bytes = std::fs::read(r.out.join("campaign.bounds.mcap")).unwrap();
    // Walk the records after the magic to the first chunk (opcode 0x06) and flip a byte in
    // the middle of it.
    let mut pos = 8usize;
    let chunk = loop {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if op == 0x06 {
            break (pos + 9, len);
        }
        pos += 9 + len;
    };
    bytes[chunk.0 + chunk.1 / 2] ^= 0x5a;
    let bad = tmp.join("bad.bounds.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let o = bridgebounds(&["check", s(&bad)]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "stderr:\n{stderr}");
    assert!(stderr.contains("invalid"), "{stderr}");
    assert!(!String::from_utf8_lossy(&o.stdout).contains("PASS"));
    // --json must not report a verdict either.
    let o = bridgebounds(&["check", s(&bad), "--json"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(o.stdout.is_empty());
}

#[test]
fn check_of_a_file_without_bounds_is_bad_input() {
    let r = full_run();
    let o = bridgebounds(&["check", s(&r.out.join("campaign.mcap"))]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("predict"), "{stderr}");
}

#[test]
fn predict_refuses_to_overwrite_its_input() {
    let r = full_run();
    let tmp = TempDir::new("overwrite");
    let input = tmp.join("campaign.mcap");
    std::fs::copy(r.out.join("campaign.mcap"), &input).unwrap();
    let before = std::fs::read(&input).unwrap();
    let o = bridgebounds(&["predict", s(&input), "-o", s(&input)]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("refusing"), "{stderr}");
    assert_eq!(std::fs::read(&input).unwrap(), before, "input untouched");
    let n = std::fs::read_dir(&tmp.0).unwrap().count();
    assert_eq!(n, 1, "no temporary file left");
}

/// Copies the campaign, edits its manifest, runs the pipeline and expects exit 2 with
/// every needle in stderr and no bounds file.
fn bad_campaign(tag: &str, from: &str, to: &str, needles: &[&str]) {
    let tmp = TempDir::new(tag);
    let dir = tmp.join("cypress-bayou");
    copy_dir(&campaign_dir(), &dir);
    let path = dir.join("campaign.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains(from), "manifest lacks {from:?}");
    let edited = text.replacen(from, to, 1);
    std::fs::write(&path, &edited).unwrap();
    let out = tmp.join("out");
    let o = bridgebounds(&["run", s(&dir), "--out", s(&out)]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "stderr:\n{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "stderr lacks {n:?}:\n{stderr}");
    }
    assert!(!out.join("campaign.bounds.mcap").exists());
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        edited,
        "input untouched"
    );
}

#[test]
fn missing_speed_is_named() {
    bad_campaign(
        "speed",
        "speed = \"17.88 m/s\"\n",
        "",
        &["campaign.toml", "speed"],
    );
}

#[test]
fn short_profile_names_the_file_and_lengths() {
    // The profile then starts 20 m before the bridge, but the 30 m approach plus the
    // truck's 5.2 m need 35.2 m.
    bad_campaign(
        "profile",
        "x_start = \"-40 m\"",
        "x_start = \"-20 m\"",
        &[
            "profile/lane1.erd",
            "approach 30.00 m",
            "bridge 50.29 m",
            "vehicle 5.20 m",
        ],
    );
}

#[test]
fn unknown_interval_parameter_lists_valid_names() {
    bad_campaign(
        "param",
        "name = \"girder.E\"",
        "name = \"girder.Q\"",
        &["campaign.toml", "girder.Q", "valid names", "girder.E"],
    );
}

#[test]
fn bad_subinterval_option_is_named() {
    bad_campaign(
        "subint",
        "subintervals = \"auto:2:2\"",
        "subintervals = \"auto:2:zero\"",
        &["predict.subintervals", "zero"],
    );
}

/// A deflection file that stops 4.5 s into run 1, as the truck comes on (a logger's card
/// full, a cable pulled): its sensors' quiet samples are inside the envelope, but the
/// crossing is not in them, so they cannot be judged (they passed before), and the strain
/// gauges, whose file is whole, are judged as before.
#[test]
fn a_record_that_stops_before_the_peak_cannot_be_judged() {
    let tmp = TempDir::new("stops-early");
    let c = tmp.join("campaign");
    copy_dir(&campaign_dir(), &c);
    let defl = c.join("raw/run1_deflection.dat");
    let text = std::fs::read_to_string(&defl).unwrap();
    let cut: String = text
        .lines()
        .take(4 + 450)
        .map(|l| format!("{l}\r\n"))
        .collect();
    std::fs::write(&defl, cut).unwrap();
    let out = tmp.join("out");
    let o = bridgebounds(&["run", s(&c), "--out", s(&out)]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("check.json")).unwrap()).unwrap();
    let run1 = &json["runs"][0];
    assert_eq!(run1["run"], "run1");
    let mut judged = 0;
    for sensor in run1["sensors"].as_array().unwrap() {
        let (id, verdict) = (sensor["sensor"].as_str().unwrap(), &sensor["verdict"]);
        let message = sensor["message"].as_str().unwrap();
        if id.ends_with("-D") {
            assert_eq!(verdict, "cannot judge", "{id}: {message}\n{stdout}");
            assert!(
                message.contains("end at 2026-05-03T10:15:04.49")
                    && message.contains("before the predicted peak at 2026-05-03T10:15:0")
                    && message.contains("the crossing is not in the record"),
                "{id}: {message}"
            );
        } else {
            assert_ne!(verdict, "cannot judge", "{id}: {message}");
            judged += 1;
        }
    }
    assert_eq!(judged, 7);
}
