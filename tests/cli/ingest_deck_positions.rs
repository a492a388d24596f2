//! Positions off the deck, through the command line: a copy of the bundled campaign (whose
//! bridge model is a real one) with one position edited must be refused by `ingest` with exit
//! code 2 and a message naming the manifest field (sensor, lane, run or track), the value
//! and the allowed range; no output is written.

use crate::support::*;
use std::path::{Path, PathBuf};

/// A copy of `recordings/cypress-bayou` (7 girders at 1.83 m on a 12.8 m deck, three spans
/// of 16.764 m) in `tmp/campaign`.
fn bundled(tmp: &TempDir) -> PathBuf {
    let dst = tmp.join("campaign");
    copy_dir(
        &crate::support::root().join("recordings/cypress-bayou"),
        &dst,
    );
    dst
}

fn ingest(tmp: &TempDir, dir: &Path) -> (Option<i32>, String, PathBuf) {
    let out = tmp.join("out.mcap");
    let o = bridgebounds(&["ingest", dir.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        out,
    )
}

/// Edits the bundled manifest (first occurrence of `from`) and asserts a refusal naming
/// every needle.
fn refused(tag: &str, from: &str, to: &str, needles: &[&str]) {
    let tmp = TempDir::new(tag);
    let dir = bundled(&tmp);
    edit(&dir.join("campaign.toml"), from, to);
    let (code, stderr, out) = ingest(&tmp, &dir);
    assert_eq!(code, Some(2), "exit code; stderr:\n{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "stderr lacks {n:?}:\n{stderr}");
    }
    assert!(!out.exists(), "no output on failure");
    assert_eq!(
        tmp.entries(),
        vec!["campaign".to_string()],
        "no temporary file"
    );
}

#[test]
fn the_bundled_positions_are_on_the_deck() {
    let tmp = TempDir::new("deck-ok");
    let dir = bundled(&tmp);
    let (code, stderr, out) = ingest(&tmp, &dir);
    assert_eq!(code, Some(0), "stderr:\n{stderr}");
    assert!(out.exists());
}

#[test]
fn sensor_y_beyond_the_deck_edge() {
    refused(
        "deck-y-neg",
        "y = \"0.91 m\"",
        "y = \"-40 m\"",
        &[
            "campaign.toml: line 41: sensor[0] (\"G1-D\").y",
            "y = -40 m lies off the deck of bridge.toml",
            "expected 0 to 12.8 m",
        ],
    );
    refused(
        "deck-y-wide",
        "y = \"11.89 m\"",
        "y = \"13.5 m\"",
        &["sensor[6] (\"G7-D\").y", "y = 13.5 m", "0 to 12.8 m"],
    );
}

#[test]
fn sensor_y_on_another_girder() {
    refused(
        "deck-y-girder",
        "y = \"0.91 m\"",
        "y = \"6.40 m\"",
        &[
            "sensor[0] (\"G1-D\").y",
            "y = 6.4 m is not on girder 1",
            "line is at y = 0.91 m",
            "expected 0 to 1.825 m",
        ],
    );
}

#[test]
fn sensor_x_off_the_span() {
    refused(
        "deck-x",
        "x = \"8.382 m\"",
        "x = \"20 m\"",
        &[
            "sensor[0] (\"G1-D\").x",
            "x = 20 m lies off span 3 of bridge.toml",
            "expected 0 to 16.764 m",
        ],
    );
    refused(
        "deck-x-neg",
        "x = \"8.382 m\"",
        "x = \"-1 m\"",
        &["sensor[0] (\"G1-D\").x", "x = -1 m", "0 to 16.764 m"],
    );
}

#[test]
fn girder_or_span_that_does_not_exist() {
    refused(
        "deck-girder",
        "girder = 1\n",
        "girder = 9\n",
        &[
            "sensor[0] (\"G1-D\").girder",
            "girder 9 does not exist on span 3 of bridge.toml",
            "expected 1 to 7",
        ],
    );
    refused(
        "deck-span",
        "span = 3\n",
        "span = 4\n",
        &[
            "sensor[0] (\"G1-D\").span",
            "span 4 does not exist on bridge.toml",
            "expected 1 to 3",
        ],
    );
}

#[test]
fn lanes_of_runs_off_the_deck() {
    refused(
        "deck-lane",
        "y = \"3.35 m\"",
        "y = \"14 m\"",
        &[
            "lane[0] (\"lane1\").y",
            "the lane centre y = 14 m lies off the deck",
            "expected 0 to 12.8 m",
        ],
    );
    refused(
        "deck-run-lane",
        "lane = \"lane1\"",
        "lane = \"-2 m\"",
        &[
            "run[0] (\"run1\").lane",
            "the lane centre y = -2 m lies off the deck",
            "expected 0 to 12.8 m",
        ],
    );
}

#[test]
fn profile_track_off_the_deck() {
    refused(
        "deck-track",
        "y = \"4.265 m\"",
        "y = \"-0.5 m\"",
        &[
            "road_profile[0].track[0] (\"lane1-left\").y",
            "the track y = -0.5 m lies off the deck",
            "expected 0 to 12.8 m",
        ],
    );
}
