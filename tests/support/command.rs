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
