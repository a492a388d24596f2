// Helpers that run the bridgebounds binary (included only by the root package's test binary,
// the one cargo builds the binary for).

use std::process::{Command, Output};

/// The bridgebounds binary as a command to add arguments to.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
}

/// Runs the bridgebounds binary.
pub fn bridgebounds(args: &[&str]) -> Output {
    bin().args(args).output().expect("run bridgebounds")
}

/// The standard error of a finished command, as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts a refusal as a user meets one: exit code 2, no panic, and every needle in stderr.
pub fn fails_with(o: Output, needles: &[&str]) {
    let err = stderr(&o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "expected exit code 2, stderr: {err}"
    );
    assert!(!err.contains("panicked"), "panic: {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
}

/// Ingests `dir` into `tmp/out/out.mcap` with the command line and asserts a clean failure:
/// exit 2, every needle in stderr, no output and no temporary file left, the inputs
/// unchanged. Returns stderr.
pub fn ingest_fails(tmp: &TempDir, dir: &Path, needles: &[&str]) -> String {
    let before = snapshot(dir);
    let out_dir = tmp.join("out");
    std::fs::create_dir_all(&out_dir).unwrap();
    let out = out_dir.join("out.mcap");
    let o = bridgebounds(&["ingest", dir.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "exit code; stderr:\n{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "stderr lacks {n:?}:\n{stderr}");
    }
    assert!(!out.exists(), "no output on failure");
    assert_eq!(
        std::fs::read_dir(&out_dir).unwrap().count(),
        0,
        "no temporary file left"
    );
    assert_eq!(snapshot(dir), before, "inputs unchanged");
    stderr
}
