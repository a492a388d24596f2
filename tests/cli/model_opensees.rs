//! `model export --opensees` (issue 10, item 6): the OpenSeesPy script of the paper bridge,
//! consistent and lumped mass, run with openseespy; its first 10 frequencies must match
//! `model modes` within 0.5 %.
//!
//! Needs `python3` with openseespy (`.ci/run` installs it). Without it the comparison is
//! skipped with a message, unless `BRIDGEBOUNDS_REQUIRE_OPENSEES=1` (set by `.ci/run`), which
//! makes a missing openseespy a failure. The interpreter is `BRIDGEBOUNDS_OPENSEES_PYTHON`
//! when set, else `python3` from PATH.

use crate::support::{bin, paper_bridge, tmpdir};
use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> String {
    std::env::var("BRIDGEBOUNDS_OPENSEES_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// True when openseespy can be found; otherwise skips (false) or, when required, fails.
fn have_openseespy() -> bool {
    let ok = Command::new(python())
        .args([
            "-c",
            "import importlib.util, sys; sys.exit(0 if importlib.util.find_spec('openseespy') else 1)",
        ])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        let msg = format!(
            "openseespy not found for `{}` (pip install openseespy): OpenSees comparison skipped",
            python()
        );
        if std::env::var("BRIDGEBOUNDS_REQUIRE_OPENSEES").is_ok_and(|v| v == "1") {
            panic!("{msg} (BRIDGEBOUNDS_REQUIRE_OPENSEES=1 makes this a failure)");
        }
        eprintln!("SKIPPED: {msg}");
    }
    ok
}

fn export(bridge: &Path, script: &Path) -> String {
    let o = bin()
        .args(["model", "export"])
        .arg(bridge)
        .arg("--opensees")
        .arg(script)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::read_to_string(script).unwrap()
}

fn our_frequencies(bridge: &Path) -> Vec<f64> {
    let o = bin()
        .args(["model", "modes"])
        .arg(bridge)
        .args(["--count", "10", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v["frequencies_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_f64().unwrap())
        .collect()
}

fn opensees_frequencies(script: &Path) -> Vec<f64> {
    let o = Command::new(python())
        .arg(script)
        .args(["--modes", "10"])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{} failed: {}",
        script.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out
        .lines()
        .rev()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no JSON line in: {out}"));
    let v: serde_json::Value = serde_json::from_str(line).unwrap();
    v["frequencies_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_f64().unwrap())
        .collect()
}

fn lumped_variant(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(paper_bridge()).unwrap();
    assert!(text.contains("mass = \"consistent\""));
    let p = dir.join("lumped.toml");
    std::fs::write(
        &p,
        text.replacen("mass = \"consistent\"", "mass = \"lumped\"", 1),
    )
    .unwrap();
    p
}

#[test]
fn the_script_holds_the_model_and_mirrors_its_mass_form() {
    let dir = tmpdir("text");
    let text = export(&paper_bridge(), &dir.join("model.py"));
    for needle in [
        "elasticBeamColumn",
        "geomTransf(\"Linear\"",
        "ops.rayleigh(RAYLEIGH_ALPHA, RAYLEIGH_BETA",
        "ops.recorder(\"Node\"",
        "MASS_FLAGS = [\"-cMass\"]",
        "NODAL_ROTATIONAL_MASS = [\n    (",
        "MIDSPAN_NODES = {\n    1: [",
    ] {
        assert!(text.contains(needle), "`{needle}` not in the script");
    }
    let lumped = export(&lumped_variant(&dir), &dir.join("lumped.py"));
    assert!(lumped.contains("MASS_FLAGS = []"));
    // Exported twice: the same bytes.
    assert_eq!(text, export(&paper_bridge(), &dir.join("again.py")));
    // An existing script is not replaced without --force.
    let o = bin()
        .args(["model", "export"])
        .arg(paper_bridge())
        .arg("--opensees")
        .arg(dir.join("model.py"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn opensees_gives_our_first_ten_frequencies() {
    if !have_openseespy() {
        return;
    }
    let dir = tmpdir("eigen");
    for bridge in [paper_bridge(), lumped_variant(&dir)] {
        let name = bridge.file_stem().unwrap().to_string_lossy().into_owned();
        let script = dir.join(format!("{name}.py"));
        export(&bridge, &script);
        let ours = our_frequencies(&bridge);
        let theirs = opensees_frequencies(&script);
        assert_eq!(ours.len(), 10);
        assert_eq!(theirs.len(), 10, "{theirs:?}");
        for (i, (a, b)) in ours.iter().zip(&theirs).enumerate() {
            let d = (b - a).abs() / a;
            eprintln!(
                "{name} mode {}: {a:.4} Hz here, {b:.4} Hz in OpenSees ({:+.3} %)",
                i + 1,
                100.0 * (b - a) / a
            );
            assert!(
                d < 0.005,
                "{name} mode {}: {a} Hz here, {b} Hz in OpenSees ({:.2} %)",
                i + 1,
                d * 100.0
            );
        }
    }
}
