//! `bridgebounds bounds` and `reproduce` as a user meets them: a full run with subintervals,
//! the refinement and Monte Carlo (bounds.csv read back with the `csv` crate), `--method iam`
//! without the refinement, `reproduce`'s tables and figure (SVG and PNG), and the bad inputs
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
    read_bounds_csv(&out.join("bounds.csv"), lo);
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

/// bounds.csv read back with the `csv` crate: one response's 13 columns (midpoint, IAM,
/// subintervals, refined attained and outer, Monte Carlo) after time and axle position, every
/// record as long as the header, numbers throughout, time increasing, the midpoint inside
/// the IAM's bounds at every step, and the IAM's lowest value the peak's lower bound
/// `iam_lower` (m) of summary.json.
fn read_bounds_csv(path: &Path, iam_lower: f64) {
    let mut rd = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = rd.headers().unwrap().iter().map(String::from).collect();
    let r = "deflection span1 girder4 x=0.500";
    let want: Vec<String> = ["time [s]".to_string(), "front_axle_x [m]".to_string()]
        .into_iter()
        .chain(
            [
                "midpoint",
                "iam_lower",
                "iam_upper",
                "iam_sub_lower",
                "iam_sub_upper",
                "refined_lower",
                "refined_upper",
                "refined_outer_lower",
                "refined_outer_upper",
                "mcm_lower",
                "mcm_upper",
            ]
            .iter()
            .map(|c| format!("{r} {c}")),
        )
        .collect();
    assert_eq!(header, want);
    let rows: Vec<Vec<f64>> = rd
        .records()
        .map(|rec| {
            let rec = rec.unwrap();
            assert_eq!(rec.len(), header.len());
            rec.iter().map(|f| f.parse::<f64>().unwrap()).collect()
        })
        .collect();
    assert!(rows.len() > 100, "{} rows", rows.len());
    assert!(
        rows.windows(2).all(|w| w[1][0] > w[0][0]),
        "time not increasing"
    );
    for row in &rows {
        let (mid, lo, hi) = (row[2], row[3], row[4]);
        assert!(lo <= mid && mid <= hi, "{row:?}");
    }
    // the peak's far bound is the extreme of the per-step bounds (a deflection: downwards)
    let min_lower = rows.iter().map(|r| r[3]).fold(f64::INFINITY, f64::min);
    assert!(
        (min_lower - iam_lower).abs() <= 1e-6 * iam_lower.abs(),
        "{min_lower} vs {iam_lower}"
    );
}

/// A tiny check that `text` is well-formed XML as an SVG writer makes it: every tag closed
/// in order, quotes balanced, no stray `<` or `&`.
fn assert_well_formed(text: &str) {
    let mut open: Vec<&str> = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find('<') {
        let body = &rest[..i];
        assert!(!body.contains('>'), "stray '>' in {body:?}");
        for (j, _) in body.match_indices('&') {
            let ent = &body[j..body[j..].find(';').map(|e| j + e + 1).unwrap_or(body.len())];
            assert!(
                ["&amp;", "&lt;", "&gt;", "&quot;"].contains(&ent),
                "bad entity {ent:?}"
            );
        }
        let end = rest[i..].find('>').expect("unclosed tag") + i;
        let tag = &rest[i + 1..end];
        assert_eq!(tag.matches('"').count() % 2, 0, "quotes in <{tag}>");
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(open.pop(), Some(name), "</{name}> closes the wrong tag");
        } else if !tag.starts_with('?') && !tag.ends_with('/') {
            open.push(tag.split_whitespace().next().unwrap());
        }
        rest = &rest[end + 1..];
    }
    assert!(open.is_empty(), "unclosed: {open:?}");
}

#[test]
fn reproduce_writes_its_figure_as_svg_and_png() {
    let dir = tmpdir("repro-fig");
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .args(["reproduce", "--table", "2", "--quick", "--profiles", "1"])
        .args(["--samples", "20", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["table2.csv", "table2.md"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let svg = std::fs::read_to_string(out.join("fig8_deflection_bounds.svg")).unwrap();
    assert!(svg.starts_with("<?xml") && svg.trim_end().ends_with("</svg>"));
    assert_well_formed(&svg);
    // four panels (one per η), each with its title, axes and legend in lower case
    assert_eq!(svg.matches("<svg class=\"plot\"").count(), 4);
    for eta in ["0.01", "0.05", "0.1", "0.15"] {
        let title = format!("deflection at midspan of girder 4 · 20 m/s · η = {eta}<");
        assert!(svg.contains(&title), "no panel titled {title:?}");
    }
    for text in [
        ">IAM bounds<",
        ">Monte Carlo, 20 samples<",
        ">nominal (midpoint)<",
        ">time (s)<",
        ">deflection (mm)<",
    ] {
        assert_eq!(svg.matches(text).count(), 4, "{text} not in every panel");
    }
    // every series drawn: per panel the two IAM and two Monte Carlo lines, the midpoint and
    // one legend sample of each
    for class in ["iam", "mcm", "mid"] {
        assert!(
            svg.contains(&format!(".{class}{{")),
            "no style for .{class}"
        );
    }
    assert_eq!(svg.matches("<path class=\"iam\" d=\"M").count(), 12);
    assert_eq!(svg.matches("<path class=\"mcm\" d=\"M").count(), 12);
    assert_eq!(svg.matches("<path class=\"mid\" d=\"M").count(), 8);
    assert_eq!(svg.matches("<path class=\"band\"").count(), 4);
    // the PNG: 2 × 2 panels of 560 × 320 px at twice the size, with the lines' colours
    let dec =
        png::Decoder::new(std::fs::File::open(out.join("fig8_deflection_bounds.png")).unwrap());
    let mut reader = dec.read_info().unwrap();
    assert_eq!((reader.info().width, reader.info().height), (2240, 1280));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let count = |c: [u8; 3]| buf.chunks(3).filter(|p| *p == c).count();
    let iam = bridgebounds::report::figure::BAND_COLOR;
    assert!(count(iam) > 2000, "IAM lines: {} px", count(iam));
    assert!(
        count([0xd8, 0x43, 0x15]) > 1000,
        "Monte Carlo lines: {} px",
        count([0xd8, 0x43, 0x15])
    );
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
