//! Issue 11, "nothing lost, nothing crashes": the output rule of every command, quiet exits on
//! a closed stdout, and the numeric arguments.
//!
//! Every refusal must exit with code 2, name the path and leave every input byte-identical;
//! no test may see a panic message or a leftover temporary file.

use crate::support::stderr;
use crate::support::{bridgebounds, copy_fixture, edit, fixture_dir, snapshot, TempDir};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

/// Asserts exit code 2, no panic, and every needle in stderr.
fn refused(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        !e.contains("panicked") && !e.contains("internal error"),
        "{e}"
    );
    for n in needles {
        assert!(e.contains(n), "`{n}` not in: {e}");
    }
}

fn no_temp_files(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(
            !name.contains(".tmp-"),
            "temporary file left in {}: {name}",
            dir.display()
        );
    }
}

/// The bundled campaign run once: (temp dir, out dir) shared by the tests below.
fn campaign_run() -> &'static (PathBuf, PathBuf) {
    static RUN: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    RUN.get_or_init(|| {
        let tmp = std::env::temp_dir().join(format!("bb-reliability-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir_all(&tmp).unwrap();
        let out = tmp.join("out");
        let campaign = crate::support::root().join("recordings/cypress-bayou");
        let o = bridgebounds(&[
            "run",
            campaign.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        (tmp, out)
    })
}

/// Runs the binary with `args` and a standard output whose reader has gone (every write
/// gets EPIPE).
fn with_closed_stdout(args: &[&str]) -> Output {
    let mut fds = [0i32; 2];
    // SAFETY: a fresh pipe; the read end is closed at once, so every write gets EPIPE.
    assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
    unsafe { libc::close(fds[0]) };
    use std::os::fd::FromRawFd;
    let write_end = unsafe { std::os::fd::OwnedFd::from_raw_fd(fds[1]) };
    Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .args(args)
        .stdout(Stdio::from(write_end))
        .stderr(Stdio::piped())
        .output()
        .unwrap()
}

#[test]
fn closed_stdout_ends_quietly() {
    let dir = TempDir::new("epipe");
    let mcap = crate::support::ingest_fixture(&dir);
    let o = with_closed_stdout(&["info", mcap.to_str().unwrap(), "--full"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(o.stderr.is_empty(), "{}", stderr(&o));
}

/// `check --json … | head` must not make a failing campaign exit 0 (the code of a pass), nor
/// leave its files unwritten.
#[test]
fn closed_stdout_keeps_the_verdict_and_the_outputs() {
    let (_, out) = campaign_run();
    let dir = TempDir::new("epipe-check");
    let b = out.join("campaign.bounds.mcap");
    let junit = dir.join("j.xml");
    for json in [true, false] {
        let mut args = vec![
            "check",
            b.to_str().unwrap(),
            "--junit",
            junit.to_str().unwrap(),
            "--force",
        ];
        if json {
            args.push("--json");
        }
        let o = with_closed_stdout(&args);
        assert_eq!(o.status.code(), Some(1), "json {json}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
        let written = std::fs::read_to_string(&junit).unwrap();
        assert!(written.contains("<failure"), "{written}");
        std::fs::remove_file(&junit).unwrap();
    }
}

/// Two outputs of one command naming one file: the second would silently replace the first.
#[test]
fn two_outputs_on_one_file_are_refused() {
    let (_, out) = campaign_run();
    let dir = TempDir::new("same-outputs");
    let b = out.join("campaign.bounds.mcap");
    let x = dir.join("r.x");
    let alias = dir.join(".").join("r.x");
    let o = bridgebounds(&[
        "check",
        b.to_str().unwrap(),
        "--html",
        x.to_str().unwrap(),
        "--junit",
        alias.to_str().unwrap(),
    ]);
    refused(&o, &["the same file", "r.x"]);
    assert!(!x.exists(), "an output was written");
}

#[test]
fn numeric_arguments_are_validated() {
    let bridge = crate::support::root().join("examples/paper/bridge.toml");
    let b = bridge.to_str().unwrap();
    let dir = TempDir::new("numbers");
    let out = dir.join("x.csv");
    let o = out.to_str().unwrap();
    let sim = |extra: &[&str]| {
        let mut args = vec![
            "simulate",
            "--bridge",
            b,
            "--vehicle",
            "paper-5-axle",
            "-o",
            o,
        ];
        args.extend_from_slice(extra);
        bridgebounds(&args)
    };
    refused(
        &sim(&["--speed", "20", "--lane", "y=nan"]),
        &["--lane", "finite"],
    );
    refused(
        &sim(&["--speed", "20", "--lane", "y=inf"]),
        &["--lane", "finite"],
    );
    refused(
        &sim(&["--speed", "nan", "--lane", "right"]),
        &["--speed", "number"],
    );
    refused(
        &sim(&["--speed", "1e9", "--lane", "right"]),
        &["--speed", "100"],
    );
    refused(&sim(&["--speed", "-3", "--lane", "right"]), &["--speed"]);
    refused(
        &sim(&["--speed", "20", "--lane", "right", "--dt", "1e-7"]),
        &["steps", "dt"],
    );
    refused(
        &sim(&["--speed", "20", "--lane", "right", "--max-mode-hz", "inf"]),
        &["--max-mode-hz"],
    );
    let params = crate::support::root().join("examples/paper/parameters.toml");
    let bounds = |extra: &[&str]| {
        let mut args = vec![
            "bounds",
            "--bridge",
            b,
            "--vehicle",
            "paper-5-axle",
            "--params",
            params.to_str().unwrap(),
            "--speed",
            "20",
            "--lane",
            "right",
        ];
        args.extend_from_slice(extra);
        bridgebounds(&args)
    };
    refused(&bounds(&["--pso-particles", "0"]), &["--pso-particles"]);
    refused(
        &bounds(&["--pso-iterations", "100000000"]),
        &["--pso-iterations"],
    );
    refused(
        &bounds(&["--pso-particles", "10000", "--pso-iterations", "100000"]),
        &["evaluations"],
    );
    refused(&bounds(&["--mc", "100000000"]), &["--mc", "--allow-large"]);
    refused(&bounds(&["--eta", "nan"]), &["--eta"]);
    refused(&bounds(&["--eta", "1.5"]), &["--eta"]);
    assert!(!out.exists());
}

#[test]
fn outputs_never_replace_inputs_or_nodes() {
    let (_, out) = campaign_run();
    let bounds = out.join("campaign.bounds.mcap");
    let mcap = out.join("campaign.mcap");
    let before = snapshot(out);
    let alias = out.join("../out/campaign.bounds.mcap");
    let b = bounds.to_str().unwrap();
    refused(
        &bridgebounds(&["check", b, "--junit", alias.to_str().unwrap(), "--force"]),
        &["refusing to write", "input"],
    );
    refused(
        &bridgebounds(&[
            "predict",
            mcap.to_str().unwrap(),
            "-o",
            mcap.to_str().unwrap(),
            "--force",
        ]),
        &["refusing to write", "input"],
    );
    refused(
        &bridgebounds(&[
            "predict",
            mcap.to_str().unwrap(),
            "-o",
            "/dev/null",
            "--force",
        ]),
        &["/dev/null", "not a regular file"],
    );
    refused(
        &bridgebounds(&[
            "predict",
            mcap.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--force",
        ]),
        &["a directory"],
    );
    // An existing output needs --force, in every writing command.
    let junit = out.join("check.junit.xml");
    refused(
        &bridgebounds(&["check", b, "--junit", junit.to_str().unwrap()]),
        &["--force"],
    );
    refused(
        &bridgebounds(&["predict", mcap.to_str().unwrap(), "-o", b]),
        &["--force"],
    );
    refused(
        &bridgebounds(&[
            "ingest",
            fixture_dir().to_str().unwrap(),
            "-o",
            mcap.to_str().unwrap(),
        ]),
        &["--force"],
    );
    assert_eq!(snapshot(out), before, "an output replaced an existing file");
    no_temp_files(out);
}

#[test]
fn simulate_never_replaces_its_model() {
    let dir = TempDir::new("sim-model");
    let bridge = dir.join("bridge.toml");
    std::fs::copy(
        crate::support::root().join("examples/paper/bridge.toml"),
        &bridge,
    )
    .unwrap();
    let before = std::fs::read(&bridge).unwrap();
    let alias = dir.join("./bridge.toml");
    let o = bridgebounds(&[
        "simulate",
        "--bridge",
        bridge.to_str().unwrap(),
        "--vehicle",
        "paper-5-axle",
        "--speed",
        "20",
        "--lane",
        "right",
        "-o",
        alias.to_str().unwrap(),
        "--force",
    ]);
    refused(&o, &["refusing to write", "bridge.toml"]);
    assert_eq!(std::fs::read(&bridge).unwrap(), before);
}

#[test]
fn run_replaces_its_directory_only_with_force() {
    let (tmp, out) = campaign_run();
    let campaign = crate::support::root().join("recordings/cypress-bayou");
    let c = campaign.to_str().unwrap();
    let o = out.to_str().unwrap();
    let before = snapshot(out);
    refused(
        &bridgebounds(&["run", c, "--out", o]),
        &["exists", "--force"],
    );
    assert_eq!(snapshot(out), before);
    // The campaign directory itself is never an output directory.
    refused(
        &bridgebounds(&["run", c, "--out", c, "--force"]),
        &["input"],
    );
    // A directory holding files that run did not write is never replaced.
    let other = tmp.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), b"mine").unwrap();
    refused(
        &bridgebounds(&["run", c, "--out", other.to_str().unwrap(), "--force"]),
        &["notes.txt"],
    );
    assert_eq!(std::fs::read(other.join("notes.txt")).unwrap(), b"mine");
    no_temp_files(tmp);
}

#[test]
fn manifest_paths_stay_inside_the_campaign() {
    let tmp = TempDir::new("outside");
    let dir = copy_fixture(&tmp);
    let manifest = dir.join("campaign.toml");
    let text = std::fs::read_to_string(&manifest).unwrap();
    let model_line = "model = \"bridge.toml\"";
    assert!(text.contains(model_line));
    let out = tmp.join("x.mcap");
    let ingest = || bridgebounds(&["ingest", dir.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    edit(&manifest, model_line, "model = \"/etc/passwd\"");
    refused(
        &ingest(),
        &[
            "bridge.model",
            "leaves the campaign directory",
            "allow_outside",
        ],
    );
    std::fs::write(&manifest, &text).unwrap();
    std::fs::copy(dir.join("bridge.toml"), tmp.join("bridge.toml")).unwrap();
    edit(&manifest, model_line, "model = \"../bridge.toml\"");
    refused(&ingest(), &["leaves the campaign directory"]);
    edit(
        &manifest,
        "synthetic = true",
        "synthetic = true\nallow_outside = true",
    );
    let o = ingest();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    std::fs::remove_file(&out).unwrap();
    // A directory named as a file is reported as a directory, not as missing.
    std::fs::write(&manifest, &text).unwrap();
    std::fs::create_dir_all(dir.join("dir.toml")).unwrap();
    edit(&manifest, model_line, "model = \"dir.toml\"");
    refused(&ingest(), &["is a directory"]);
    assert!(!stderr(&ingest()).contains("does not exist"));
}
