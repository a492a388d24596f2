//! The CLI end to end on the fixture campaign: `bridgebounds ingest` then `bridgebounds
//! info`, and the official Python `mcap` reader (tests/python/test_mcap_interop.py) checking
//! the file against the raw files. The Python part is skipped, with a message, when
//! `python3 -c "import mcap"` fails, unless `BRIDGEBOUNDS_REQUIRE_PYTHON_MCAP` is set (CI
//! sets it and installs the package: `pip install mcap==1.6.0`), when it fails instead.

use crate::support::*;
use std::process::Command;

#[test]
fn cli_ingest_info_and_python_mcap_reader() {
    let tmp = TempDir::new("interop");
    let out = tmp.join("fixture.mcap");
    let fixture = fixture_dir();
    let o = bridgebounds(&[
        "ingest",
        fixture.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "ingest failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains("5 sensors, 2 runs, 1041 samples; 4 profile tracks, 480 profile samples"),
        "{stdout}"
    );
    assert!(
        stdout.contains("flagged samples: 3 after gaps, 2 NaN/missing, 1 infinite, 1 out of range"),
        "{stdout}"
    );
    assert!(
        o.stderr.is_empty(),
        "no progress output when not on a terminal"
    );

    let o = bridgebounds(&["info", "--verify", out.to_str().unwrap()]);
    let info = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for needle in [
        "library:      bridgebounds",
        "messages:     1523",
        "start:        2026-05-03T15:00:00Z",
        "end:          2026-05-03T15:30:00.990Z",
        "zstd: [1/1 chunks]",
        "/sensor/G1-D/deflection",
        "147 msgs",
        "bridgebounds.SensorSample [jsonschema] [json] unit=m",
        "attachments:  8",
        "raw/run1_deflection.dat  [text/plain]",
        "quality: 31 keys",
        "crc:          ok",
    ] {
        assert!(info.contains(needle), "info lacks {needle:?}:\n{info}");
    }

    let script = crate::support::root().join("tests/python/test_mcap_interop.py");
    let probe = Command::new("python3").args(["-c", "import mcap"]).output();
    if !probe.map(|p| p.status.success()).unwrap_or(false) {
        // CI sets BRIDGEBOUNDS_REQUIRE_PYTHON_MCAP=1 (it pip-installs mcap): no silent skip there.
        assert!(
            std::env::var_os("BRIDGEBOUNDS_REQUIRE_PYTHON_MCAP").is_none(),
            "BRIDGEBOUNDS_REQUIRE_PYTHON_MCAP is set but `python3 -c \"import mcap\"` fails"
        );
        println!(
            "SKIP python interop: `python3 -c \"import mcap\"` failed; install it with \
             `pip install mcap==1.6.0` to run {}",
            script.display()
        );
        return;
    }
    let o = Command::new("python3")
        .arg(&script)
        .arg(&out)
        .arg(&fixture)
        .output()
        .expect("run python3");
    let stdout = String::from_utf8_lossy(&o.stdout);
    println!("{stdout}{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        o.status.success(),
        "the Python mcap reader rejected the file or its contents"
    );
    assert!(stdout.contains("checks: all"), "{stdout}");
}
