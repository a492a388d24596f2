//! The one profile reader as a user meets it (issue 10, item 4): a 20 m laser profile at
//! 1 mm (`Distance_m,Profile_mm`, made here from a seeded ISO 8608 class C road plus a
//! texture ripple) through `road stats` (its IRI against a second quarter-car implementation
//! written in this file) and through `simulate` with a flat lead-in; the units of the file
//! (mm against m, a unit the column name contradicts, mm values in a metres layout); and
//! bad input (wrong unit, missing column, non-monotonic distance) named by file and line.

use crate::support::{bin, fails_with, paper_bridge, stderr, tmpdir};
use bridgebounds::model::road::{synthesize, Band, IsoClass, RoughnessPsd};
use std::path::Path;
use std::process::Output;

const DX: f64 = 0.001;
const LENGTH: f64 = 20.0;

/// The profile in m at 1 mm: ISO class C (seed 10) plus a 0.3 mm ripple of 12 mm wavelength
/// (texture a tyre envelops).
fn profile_m() -> Vec<f64> {
    let psd = RoughnessPsd::Iso8608 { class: IsoClass::C };
    let p = synthesize(&psd, Band::default(), 0.0, LENGTH, DX, &[0.0], 10).unwrap();
    p.tracks[0]
        .elevation
        .iter()
        .enumerate()
        .map(|(i, e)| e + 3e-4 * (std::f64::consts::TAU * i as f64 * DX / 0.012).sin())
        .collect()
}

/// Writes the profile with `header`, x in m, elevations times `scale`.
fn write_profile(path: &Path, header: &str, e: &[f64], scale: f64) {
    let mut s = format!("{header}\n");
    for (i, v) in e.iter().enumerate() {
        s += &format!("{:.3},{:.6}\n", i as f64 * DX, v * scale);
    }
    std::fs::write(path, s).unwrap();
}

/// A second IRI: the golden quarter car driven by the displacement of the 250 mm
/// moving-average profile (linear between samples), integrated in time by RK4 with 8 steps
/// per sample, started on the slope of the first 11 m (ASTM E1926), with
/// IRI = mean |ż_s − ż_u| / v at the samples.
fn iri_displacement_rk4(y: &[f64], dx: f64) -> f64 {
    let (k1, k2, c, mu, v) = (653.0, 63.3, 6.0, 0.15, 80.0 / 3.6);
    let k = (0.25 / dx).round() as usize;
    let p: Vec<f64> = (0..=y.len() - k)
        .map(|i| y[i..i + k].iter().sum::<f64>() / k as f64)
        .collect();
    let i11 = (11.0 / dx).round() as usize;
    let s11 = (y[i11] - y[0]) / (i11 as f64 * dx);
    // State: z_s, ż_s, z_u, ż_u (per unit sprung mass); road r(t) linear over each sample.
    let f = |z: [f64; 4], r: f64, rdot: f64| -> [f64; 4] {
        let _ = rdot;
        let susp = k2 * (z[2] - z[0]) + c * (z[3] - z[1]);
        [z[1], susp, z[3], (-susp - k1 * (z[2] - r)) / mu]
    };
    let mut z = [p[0], s11 * v, p[0], s11 * v];
    let sub = 8;
    let h = dx / v / sub as f64;
    let mut sum = 0.0;
    for w in p.windows(2) {
        let rate = (w[1] - w[0]) / (dx / v);
        for j in 0..sub {
            let r = |t: f64| w[0] + rate * (j as f64 * h + t);
            let add = |z: [f64; 4], d: [f64; 4], s: f64| {
                [
                    z[0] + s * d[0],
                    z[1] + s * d[1],
                    z[2] + s * d[2],
                    z[3] + s * d[3],
                ]
            };
            let a = f(z, r(0.0), rate);
            let b = f(add(z, a, h / 2.0), r(h / 2.0), rate);
            let cc = f(add(z, b, h / 2.0), r(h / 2.0), rate);
            let d = f(add(z, cc, h), r(h), rate);
            for q in 0..4 {
                z[q] += h / 6.0 * (a[q] + 2.0 * b[q] + 2.0 * cc[q] + d[q]);
            }
        }
        sum += (z[1] - z[3]).abs() / v;
    }
    1000.0 * sum / (p.len() - 1) as f64
}

fn stats_json(args: &[&str], file: &Path) -> serde_json::Value {
    let o = bin()
        .args(["road", "stats", "--json"])
        .arg(file)
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v[0].clone()
}

#[test]
fn road_stats_gives_the_iri_of_a_20_m_profile_at_1_mm() {
    let dir = tmpdir("stats");
    let e = profile_m();
    let mm = dir.join("laser.csv");
    write_profile(&mm, "Distance_m,Profile_mm", &e, 1000.0);
    let t = stats_json(&[], &mm);
    let iri = t["iri_m_per_km"].as_f64().unwrap();
    // The file holds 6 decimals of mm: compare against the same rounded values.
    let rounded: Vec<f64> = e.iter().map(|v| (v * 1e9).round() / 1e9).collect();
    let want = iri_displacement_rk4(&rounded, DX);
    assert!(
        (iri - want).abs() < 1e-4 * want,
        "IRI {iri} m/km, the displacement-driven RK4 quarter car gives {want}"
    );
    assert!(iri > 0.5 && iri < 20.0, "IRI {iri}");
    assert_eq!(t["iri_standard_init"], true);
    assert_eq!(t["iso8608_class"], serde_json::Value::Null);
    let need = t["iso8608_min_length_m"].as_f64().unwrap();
    assert_eq!(need, 32.8, "the ISO minimum is printed round");
    // The text output says why there is no class, in round numbers.
    let o = bin().args(["road", "stats"]).arg(&mm).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("at least 32.8 m"), "{out}");
    assert!(
        out.contains("elevations in mm (from the column name `Profile_mm`)"),
        "{out}"
    );
    assert!(!out.contains("0000000"), "unrounded number in: {out}");

    // The same road in metres, and through a sidecar, gives the same IRI.
    let m = dir.join("laser_m.csv");
    write_profile(&m, "Distance_m,Profile_m", &e, 1.0);
    let t_m = stats_json(&[], &m);
    let iri_m = t_m["iri_m_per_km"].as_f64().unwrap();
    assert!((iri_m - iri).abs() < 1e-6 * iri, "{iri_m} vs {iri}");
    let side = dir.join("laser.toml");
    std::fs::write(
        &side,
        "unit = \"mm\"\nx_column = \"Distance_m\"\n[[track]]\nname = \"left\"\ncolumn = \"Profile_mm\"\ny = 0.9\n",
    )
    .unwrap();
    let t_s = stats_json(&["--profile-spec", side.to_str().unwrap()], &mm);
    assert_eq!(t_s["track"], "left");
    assert_eq!(t_s["lateral_offset_m"], 0.9);
    assert!((t_s["iri_m_per_km"].as_f64().unwrap() - iri).abs() < 1e-12 * iri);

    // A 6 m piece starts from its whole slope, and says so.
    let short = dir.join("short.csv");
    write_profile(&short, "Distance_m,Profile_mm", &e[..6001], 1000.0);
    let o = bin().args(["road", "stats"]).arg(&short).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("slope over the whole profile (6 m)"), "{out}");
}

#[test]
fn a_mm_profile_never_passes_as_metres() {
    let dir = tmpdir("units");
    let e = profile_m();
    let mm = dir.join("laser.csv");
    write_profile(&mm, "Distance_m,Profile_mm", &e, 1000.0);
    // The column says mm, the flag says m.
    fails_with(
        bin()
            .args(["road", "stats"])
            .arg(&mm)
            .args(["--profile-unit", "m"])
            .output()
            .unwrap(),
        &["laser.csv", "line 1", "Profile_mm", "named in mm"],
    );
    // mm values renamed into the `road synth` layout (metres): refused by their slopes.
    let renamed = dir.join("renamed.csv");
    write_profile(&renamed, "distance_m,y=0", &e, 1000.0);
    fails_with(
        bin()
            .args(["road", "stats"])
            .arg(&renamed)
            .output()
            .unwrap(),
        &["renamed.csv", "not a road profile in m", "--profile-unit"],
    );
    // A column without a unit in its name needs the unit.
    let bare = dir.join("bare.csv");
    write_profile(&bare, "x,elevation", &e, 1000.0);
    fails_with(
        bin().args(["road", "stats"]).arg(&bare).output().unwrap(),
        &["bare.csv", "elevation unit", "--profile-unit"],
    );
    let t = stats_json(&["--profile-unit", "mm"], &bare);
    assert!(t["iri_m_per_km"].as_f64().unwrap() > 0.5);
}

#[test]
fn bad_profiles_name_the_file_and_line() {
    let dir = tmpdir("bad");
    let e = profile_m();
    let mm = dir.join("laser.csv");
    write_profile(&mm, "Distance_m,Profile_mm", &e[..3000], 1000.0);
    let run = |file: &Path, args: &[&str]| {
        bin()
            .args(["road", "stats"])
            .arg(file)
            .args(args)
            .output()
            .unwrap()
    };
    fails_with(
        run(&mm, &["--profile-unit", "furlong"]),
        &["unknown length unit", "furlong", "mm"],
    );
    fails_with(
        run(&mm, &["--profile-x-column", "Station"]),
        &["laser.csv", "line 1", "Station", "Distance_m, Profile_mm"],
    );
    fails_with(
        run(&mm, &["--profile-track", "Left_mm=0.9"]),
        &["laser.csv", "Left_mm", "found columns"],
    );
    let text = std::fs::read_to_string(&mm).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.swap(101, 102);
    let swapped = dir.join("swapped.csv");
    std::fs::write(&swapped, lines.join("\n")).unwrap();
    fails_with(
        run(&swapped, &[]),
        &["swapped.csv", "line 103", "not monotonic"],
    );
    let garbled = dir.join("garbled.csv");
    std::fs::write(&garbled, text.replacen("0.005,", "0.005,x", 1)).unwrap();
    fails_with(run(&garbled, &[]), &["garbled.csv", "line 7", "elevation"]);
}

fn simulate(profile: &Path, vehicle: &str, extra: &[&str], out: &Path) -> Output {
    bin()
        .args(["simulate", "--bridge"])
        .arg(paper_bridge())
        .args(["--vehicle", vehicle, "--speed", "20", "--lane", "right"])
        .arg("--profile")
        .arg(profile)
        .args(["--response", "deflection:4", "-o"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn peak(csv: &Path) -> f64 {
    let text = std::fs::read_to_string(csv).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse::<f64>().unwrap().abs())
        .fold(0.0, f64::max)
}

#[test]
fn simulate_drives_the_20_m_profile_with_a_flat_lead_in() {
    let dir = tmpdir("sim");
    let e = profile_m();
    let mm = dir.join("laser.csv");
    write_profile(&mm, "Distance_m,Profile_mm", &e, 1000.0);
    // The profile starts 5 m before the bridge: too short for the 50 m approach.
    let at = ["--profile-x-start", "-5"];
    fails_with(
        simulate(&mm, "quarter-car", &at, &dir.join("a.csv")),
        &[
            "laser.csv",
            "covers x = -5 to 15 m",
            "--lead-in flat",
            "--approach",
        ],
    );
    // The 5-axle truck is 12.1 m long: the end is short too, and the message says so.
    fails_with(
        simulate(&mm, "paper-5-axle", &at, &dir.join("b.csv")),
        &["--lead-in flat", "--lead-out flat"],
    );
    let lead = ["--profile-x-start", "-5", "--lead-in", "flat"];
    let o = simulate(&mm, "quarter-car", &lead, &dir.join("flat.csv"));
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("flat lead-in: x = -50"), "{err}");
    assert!(
        err.contains("tyre-enveloping moving average over 250 mm"),
        "{err}"
    );
    assert!(!err.contains("skip profile detail"), "{err}");
    // Unfiltered, the tyre point meets the 1 mm texture 20 mm apart: warned.
    let raw: Vec<&str> = lead
        .iter()
        .copied()
        .chain(["--tyre-filter", "off"])
        .collect();
    let o = simulate(&mm, "quarter-car", &raw, &dir.join("raw.csv"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("skip profile detail"), "{}", stderr(&o));
    // The filter changes what the vehicle feels; with it, halving the step hardly matters.
    let (p_flat, p_raw) = (peak(&dir.join("flat.csv")), peak(&dir.join("raw.csv")));
    assert!(p_flat > 0.0 && (p_flat - p_raw).abs() > 1e-6 * p_flat);
    let half: Vec<&str> = lead.iter().copied().chain(["--dt", "0.0005"]).collect();
    let o = simulate(&mm, "quarter-car", &half, &dir.join("half.csv"));
    assert!(o.status.success(), "{}", stderr(&o));
    let p_half = peak(&dir.join("half.csv"));
    assert!(
        (p_half - p_flat).abs() < 0.01 * p_flat,
        "peak {p_flat} at 1 ms, {p_half} at 0.5 ms"
    );
    // A shorter approach instead of the lead-in.
    let o = simulate(
        &mm,
        "quarter-car",
        &["--profile-x-start", "-5", "--approach", "4"],
        &dir.join("short.csv"),
    );
    assert!(o.status.success(), "{}", stderr(&o));
}
