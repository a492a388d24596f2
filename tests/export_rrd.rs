//! The Rerun exporter, read back through Rerun's own reader (the Python `rerun-sdk` of the
//! same version, `rerun.experimental.RrdReader`), and its bad inputs.
#![cfg(feature = "viz")]

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The Python with rerun-sdk: $BRIDGEBOUNDS_RERUN_PYTHON, else `python3` if it imports rerun.
fn rerun_python() -> Option<String> {
    let candidates = [
        std::env::var("BRIDGEBOUNDS_RERUN_PYTHON").ok(),
        Some("python3".to_string()),
    ];
    candidates.into_iter().flatten().find(|p| {
        Command::new(p)
            .args(["-c", "import rerun.experimental, mcap"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    })
}

#[test]
fn export_of_the_bundled_campaign_reads_back_in_rerun() {
    let dir = std::env::temp_dir().join(format!("bb-export-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = bin()
        .arg("run")
        .arg(root().join("recordings/cypress-bayou"))
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let rrd = dir.join("campaign.rrd");
    assert!(rrd.exists(), "run exports an .rrd beside its output");
    assert!(String::from_utf8_lossy(&o.stderr).contains("open it with: rerun"));
    // the export command itself, and its refusal to overwrite
    let out = dir.join("again.rrd");
    let o = bin()
        .arg("export")
        .arg(dir.join("campaign.bounds.mcap"))
        .arg("--rrd")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bin()
        .arg("export")
        .arg(dir.join("campaign.bounds.mcap"))
        .arg("--rrd")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    // an MCAP without bounds exports the measured channels and says so
    let o = bin()
        .arg("export")
        .arg(dir.join("campaign.mcap"))
        .arg("--rrd")
        .arg(dir.join("measured.rrd"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no /bounds channels"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // a viewer URL that does not answer: a clear error at once, no hang
    let t = std::time::Instant::now();
    let o = bin()
        .arg("export")
        .arg(dir.join("campaign.bounds.mcap"))
        .args(["--connect", "rerun+http://127.0.0.1:1/proxy"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no Rerun viewer answers"));
    assert!(t.elapsed().as_secs() < 10);
    match rerun_python() {
        Some(py) => {
            let o = Command::new(py)
                .arg(root().join("tests/python/test_rrd_readback.py"))
                .arg(&rrd)
                .arg(dir.join("campaign.bounds.mcap"))
                .output()
                .unwrap();
            let text = format!(
                "{}{}",
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            );
            assert!(o.status.success(), "{text}");
            assert!(text.contains("all checks passed"), "{text}");
        }
        None => {
            let msg = "SKIP rrd read-back: no Python with rerun-sdk[datafusion]==0.36.3 (set BRIDGEBOUNDS_RERUN_PYTHON)";
            if std::env::var("BRIDGEBOUNDS_REQUIRE_RERUN").is_ok_and(|v| v == "1") {
                panic!("{msg}");
            }
            eprintln!("{msg}");
        }
    }
}
