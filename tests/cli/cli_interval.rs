//! `bridgebounds bounds` and `reproduce` as a user meets them: a full run with subintervals,
//! the refinement and Monte Carlo, `--method iam` without the refinement, and the bad inputs
//! of the interval method (exit code 2 or a warning).

use crate::support::{fails_with, root, stderr, tmpdir};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bounds(params: &PathBuf, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .arg("bounds")
        .arg("--bridge")
        .arg(root().join("examples/paper/bridge.toml"))
        .arg("--vehicle")
        .arg(root().join("examples/paper/truck.toml"))
        .arg("--params")
        .arg(params)
        .args([
            "--speed",
            "20",
            "--lane",
            "right",
            "--response",
            "deflection:4",
        ])
        .args(extra)
        .output()
        .unwrap()
}

fn params_file(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, body).unwrap();
    p
}

#[test]
fn bounds_with_subintervals_and_monte_carlo() {
    let dir = tmpdir("run");
    let out = dir.join("out");
    let o = bounds(
        &root().join("examples/paper/parameters.toml"),
        &[
            "--subintervals",
            "a1:2,a10:2",
            "--mc",
            "40",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("contributions to the width"), "{stdout}");
    assert!(stdout.contains("Monte Carlo convergence"), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let r = &v["responses"][0];
    let (lo, mid, hi) = (
        r["iam"]["lower"].as_f64().unwrap(),
        r["iam"]["midpoint"].as_f64().unwrap(),
        r["iam"]["upper"].as_f64().unwrap(),
    );
    assert!(lo < mid && mid < hi, "{lo} {mid} {hi}");
    // 40 samples lie inside the first-order box at η = 0.1 (the IAM is conservative here)
    let (mlo, mhi) = (r["mcm"][0].as_f64().unwrap(), r["mcm"][1].as_f64().unwrap());
    assert!(
        lo <= mlo && mhi <= hi,
        "MCM [{mlo}, {mhi}] vs IAM [{lo}, {hi}]"
    );
    assert_eq!(v["iam_solves"], 28);
    let csv = std::fs::read_to_string(out.join("bounds.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains("iam_sub_lower"));
    // the refinement runs by default: printed beside the others, in both files
    for col in [
        "refined [lower, upper]",
        "refined outer",
        "gap %",
        "refinement: ",
    ] {
        assert!(stdout.contains(col), "`{col}` not in: {stdout}");
    }
    assert!(
        stdout.contains("Monte Carlo peak"),
        "no statement about Monte Carlo inside the refined bounds: {stdout}"
    );
    let header = csv.lines().next().unwrap();
    for col in [
        "refined_lower",
        "refined_upper",
        "refined_outer_lower",
        "refined_outer_upper",
    ] {
        assert!(header.contains(col), "`{col}` not in {header}");
    }
    assert_eq!(v["method"], "refined");
    let rf = &r["refined"];
    let f = |k: &str| {
        rf[k]
            .as_f64()
            .unwrap_or_else(|| panic!("refined.{k} in {rf}"))
    };
    // attained ⊂ outer, the midpoint inside, the IAM's own bound within the outer one
    assert!(f("outer_lower") <= f("lower") && f("lower") <= mid, "{rf}");
    assert!(mid <= f("upper") && f("upper") <= f("outer_upper"), "{rf}");
    assert!(f("gap") >= 0.0, "{rf}");
    // a full solve at the recorded λ of the lower bound is in the box
    for l in rf["lambda_lower"].as_array().unwrap() {
        assert!(l.as_f64().unwrap().abs() <= 1.0, "{rf}");
    }
    assert!(r["mcm_inside_refined"].is_boolean(), "{r}");
    let solves = v["refinement"]["solves"].as_u64().unwrap();
    // the enumeration and the split within `max_solves` (160), the vertex-flip search of a
    // large box (ascents and kicked restarts) within its own 480
    assert!((30..=640).contains(&solves), "{solves} solves");
}

#[test]
fn bounds_method_iam_skips_the_refinement() {
    let dir = tmpdir("iam");
    let out = dir.join("out");
    let o = bounds(
        &root().join("examples/paper/parameters.toml"),
        &["--method", "iam", "--out", out.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("refinement: skipped"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("bounds.csv")).unwrap();
    assert!(
        !csv.lines().next().unwrap().contains("refined"),
        "{}",
        csv.lines().next().unwrap()
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(v["method"], "iam");
    assert!(
        v["refinement"].is_null() && v["responses"][0]["refined"].is_null(),
        "{v}"
    );
}

#[test]
fn bad_refinement_options_are_refused() {
    let dir = tmpdir("badref");
    let ok = params_file(
        &dir,
        "p.toml",
        "[[parameter]]\nname = \"girder.E\"\neta = 0.1\n",
    );
    fails_with(
        bounds(&ok, &["--method", "exact"]),
        &["--method", "refined", "iam"],
    );
    fails_with(
        bounds(&ok, &["--refine-tolerance", "0"]),
        &["--refine-tolerance", "greater than 0"],
    );
    fails_with(
        bounds(&ok, &["--refine-tolerance", "nan"]),
        &["--refine-tolerance"],
    );
    fails_with(bounds(&ok, &["--max-solves", "5"]), &["--max-solves", "10"]);
    fails_with(
        bounds(&ok, &["--method", "iam", "--max-solves", "100"]),
        &["--max-solves", "--method refined"],
    );
}

#[test]
fn bad_interval_inputs_are_refused() {
    let dir = tmpdir("bad");
    let one = |body: &str| params_file(&dir, "p.toml", body);
    fails_with(
        bounds(&one("[[parameter]]\nname = \"girder.E\"\neta = 1.5\n"), &[]),
        &["girder.E", "eta", "[0, 1)"],
    );
    fails_with(
        bounds(
            &one("[[parameter]]\nname = \"girder.E\"\nlower = 3e10\nupper = 2e10\n"),
            &[],
        ),
        &["girder.E", "lower <= upper"],
    );
    fails_with(
        bounds(
            &one("[[parameter]]\nname = \"girder.Ex\"\neta = 0.1\n"),
            &[],
        ),
        &[
            "girder.Ex",
            "valid names",
            "girder.Iy",
            "vehicle.steer.tyre.k",
        ],
    );
    fails_with(
        bounds(
            &one("[[parameter]]\nname = \"girder.E\"\nmidpoint = 0.0\neta = 0.1\n"),
            &[],
        ),
        &["midpoint of zero"],
    );
    fails_with(
        bounds(&one("[[parameter]]\nname = \"girder.E\"\n"), &[]),
        &["eta", "lower"],
    );
    fails_with(
        bounds(
            &one("[[parameter]]\nname = \"girder.E\"\neta = 0.1\nsigma = 2\n"),
            &[],
        ),
        &["p.toml", "sigma"],
    );
    let ok = one("[[parameter]]\nname = \"girder.E\"\neta = 0.1\n");
    fails_with(
        bounds(&ok, &["--subintervals", "girder.E:0"]),
        &["at least 1"],
    );
    fails_with(
        bounds(&ok, &["--subintervals", "girder.Q:2"]),
        &["girder.Q", "not one of the interval parameters"],
    );
    fails_with(bounds(&ok, &["--mc", "0"]), &["sample count"]);
    fails_with(bounds(&ok, &["--eta=-0.1"]), &["--eta"]);
    // a parameter that cannot move a vertical response: in-plane bending of the diaphragms
    let o = bounds(&one("[[parameter]]\nname = \"girder.E\"\neta = 0.1\n[[parameter]]\nname = \"diaphragm.Iz\"\neta = 0.1\n"), &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning: parameter `diaphragm.Iz` does not affect"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn reproduce_refuses_bad_counts() {
    let run = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
            .arg("reproduce")
            .args(extra)
            .output()
            .unwrap()
    };
    fails_with(run(&["--table", "5"]), &["--table"]);
    fails_with(run(&["--table", "2", "--samples", "0"]), &["--samples"]);
    fails_with(run(&["--table", "2", "--profiles", "0"]), &["--profiles"]);
}
