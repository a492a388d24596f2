//! Fault injection (issue 11): `ingest`, `run` and (with the `viz` feature) `export` are killed
//! at random points while they replace an earlier output. After SIGKILL the output must be
//! the earlier one, byte for byte, or — when the child finished first — a complete new one;
//! the next run removes what the killed one left. After SIGTERM no temporary file remains.
//! Kill times are drawn from a fixed seed over the command's measured duration.

use crate::support::TempDir;
use rand::{Rng, SeedableRng};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

fn campaign() -> PathBuf {
    crate::support::root().join("recordings/cypress-bayou")
}

fn spawn(args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn temps_in(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp-"))
        .collect()
}

/// Kills `args` `rounds` times at random points with `signal`; `read` returns the output's
/// bytes, `whole` tells a complete output of a writer killed after its rename from a torn
/// one (for outputs whose bytes differ from run to run; `|_| false` where they do not).
/// Returns how many kills landed before the child finished.
fn kill_rounds(
    dir: &Path,
    args: &[&str],
    signal: i32,
    rounds: usize,
    (read, whole): (&dyn Fn() -> Vec<u8>, &dyn Fn(&[u8]) -> bool),
) -> usize {
    let t0 = Instant::now();
    let st = spawn(args).wait().unwrap();
    assert!(st.code().is_some_and(|c| c <= 1), "{args:?}: {st:?}");
    let full = t0.elapsed();
    let mut previous = read();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11 + signal as u64);
    let mut killed = 0;
    for _ in 0..rounds {
        let mut child = spawn(args);
        std::thread::sleep(full.mul_f64(rng.random_range(0.05..1.0)));
        // SAFETY: signalling our own child.
        unsafe { libc::kill(child.id() as i32, signal) };
        let st = child.wait().unwrap();
        let now = read();
        if st.signal() == Some(signal) || st.code() == Some(128 + signal) {
            killed += 1;
            assert!(
                now == previous || whole(&now),
                "{args:?}: the output changed under a killed writer"
            );
            previous = now;
            if signal != libc::SIGKILL {
                assert!(
                    temps_in(dir).is_empty(),
                    "{args:?}: {:?} left after signal {signal}",
                    temps_in(dir)
                );
            }
        } else {
            assert!(st.code().is_some_and(|c| c <= 1), "{args:?}: {st:?}");
            previous = now;
        }
    }
    // The next writer removes whatever the killed ones left.
    let st = spawn(args).wait().unwrap();
    assert!(st.code().is_some_and(|c| c <= 1), "{st:?}");
    assert!(
        temps_in(dir).is_empty(),
        "{args:?}: {:?} left",
        temps_in(dir)
    );
    killed
}

#[test]
fn killed_ingest_leaves_the_old_output() {
    let tmp = TempDir::new("kill-ingest");
    let out = tmp.join("campaign.mcap");
    let c = campaign();
    let args = [
        "ingest",
        c.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--force",
        "-q",
    ];
    let read = || std::fs::read(&out).unwrap();
    let k9 = kill_rounds(tmp.path(), &args, libc::SIGKILL, 6, (&read, &|_| false));
    let k15 = kill_rounds(tmp.path(), &args, libc::SIGTERM, 6, (&read, &|_| false));
    assert!(k9 + k15 > 0, "no kill landed while ingest ran");
}

#[test]
fn killed_run_leaves_the_old_directory() {
    let tmp = TempDir::new("kill-run");
    let out = tmp.join("out");
    let c = campaign();
    let args = [
        "run",
        c.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--force",
    ];
    let read = || {
        // The report is deterministic; the directory must hold the complete set.
        let mut v = std::fs::read(out.join("check.json")).unwrap();
        v.extend(std::fs::read(out.join("campaign.mcap")).unwrap());
        v
    };
    // Few rounds: each is a whole run (ingest, predict, check).
    let killed = kill_rounds(tmp.path(), &args, libc::SIGKILL, 2, (&read, &|_| false))
        + kill_rounds(tmp.path(), &args, libc::SIGTERM, 1, (&read, &|_| false));
    assert!(killed > 0);
}

#[cfg(feature = "viz")]
#[test]
fn killed_export_leaves_the_old_rrd() {
    let tmp = TempDir::new("kill-export");
    let out = tmp.join("run");
    let c = campaign();
    let st = spawn(&["run", c.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .wait()
        .unwrap();
    assert_eq!(st.code(), Some(1));
    let bounds = out.join("campaign.bounds.mcap");
    let rrd = tmp.join("x.rrd");
    let args = [
        "export",
        bounds.to_str().unwrap(),
        "--rrd",
        rrd.to_str().unwrap(),
        "--force",
    ];
    let read = || std::fs::read(&rrd).unwrap();
    // Two exports differ (the recording's id and times); a whole .rrd ends with the footer
    // Rerun writes last, a torn one does not.
    let whole = |b: &[u8]| b.ends_with(b"RRF2FOOT\x01\x00\x00\x00");
    assert!(whole(&std::fs::read(out.join("campaign.rrd")).unwrap()));
    let killed = kill_rounds(tmp.path(), &args, libc::SIGKILL, 4, (&read, &whole))
        + kill_rounds(tmp.path(), &args, libc::SIGTERM, 4, (&read, &whole));
    assert!(killed > 0);
}
