//! Progress bars as a user meets them: drawn on a terminal (the refinement's stages and the
//! Monte Carlo of `bounds`, under `script`'s pseudo-terminal), and absent when stderr is a
//! pipe or a file, where only the commands' lines remain (no bar, no carriage return, no
//! escape sequence).

use crate::support::{bin, fixture_dir, root, stderr, tmpdir};
use std::process::Command;

/// `bounds` with the refinement (27 parameters: sign patterns, the vertex-flip search of 480
/// solves, the split) and 60 Monte Carlo samples (a few seconds).
fn bounds_args() -> Vec<String> {
    let p = |rel: &str| root().join(rel).display().to_string();
    [
        "bounds",
        "--bridge",
        &p("examples/paper/bridge.toml"),
        "--vehicle",
        &p("examples/paper/truck.toml"),
        "--params",
        &p("examples/paper/parameters.toml"),
        "--speed",
        "20",
        "--lane",
        "right",
        "--response",
        "deflection:4",
        "--mc",
        "60",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn assert_no_bar(what: &str, err: &str) {
    for needle in ["\r", "\u{1b}[", " left", "elapsed"] {
        assert!(
            !err.contains(needle),
            "{what}: progress drawn on a stderr that is not a terminal ({needle:?}): {err:?}"
        );
    }
}

#[test]
fn no_progress_is_drawn_when_stderr_is_not_a_terminal() {
    let o = bin().args(bounds_args()).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_no_bar("bounds --mc", &stderr(&o));
    assert!(!stderr(&o).contains("Monte Carlo"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("refinement:"), "{}", stderr(&o));

    let tmp = tmpdir("progress");
    let out = tmp.join("f.mcap");
    let o = bin()
        .arg("ingest")
        .arg(fixture_dir())
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_no_bar("ingest", &stderr(&o));
    assert!(!stderr(&o).contains("reading raw files"), "{}", stderr(&o));
}

#[test]
fn progress_is_drawn_on_a_terminal() {
    // util-linux `script` runs the command on a pseudo-terminal and copies what it drew.
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("SKIP progress_is_drawn_on_a_terminal: `script` (util-linux) is not installed");
        return;
    }
    let quoted: Vec<String> = std::iter::once(env!("CARGO_BIN_EXE_bridgebounds").to_string())
        .chain(bounds_args())
        .map(|a| format!("'{}'", a.replace('\'', r"'\''")))
        .collect();
    let o = Command::new("script")
        .args(["-q", "-e", "-c", &quoted.join(" "), "/dev/null"])
        .env("TERM", "xterm")
        .output()
        .unwrap();
    let drawn = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{drawn}");
    assert!(
        drawn.contains("Monte Carlo [") && drawn.contains("/60"),
        "no Monte Carlo bar on a terminal: {drawn:?}"
    );
    assert!(
        drawn.contains(" left"),
        "no estimate of the rest: {drawn:?}"
    );
    // inside the refinement: where it is and how many solves of how many
    for stage in ["refinement: enumeration [", "refinement: flip search ["] {
        assert!(drawn.contains(stage), "no {stage:?} bar: {drawn:?}");
    }
    assert!(
        drawn.contains("/480"),
        "no count of the flip search's solves: {drawn:?}"
    );
}
