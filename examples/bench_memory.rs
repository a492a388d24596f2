//! Peak memory of `ingest`, `predict`, `check` and `info` on a ~200 MB recording.
//!
//! Builds a copy of the bundled campaign (`recordings/cypress-bayou`) in a temporary
//! directory in which the logger of run 1 had been recording for hours before the run: its
//! TOA5 file starts with quiet rows (the first reading of the run plus seeded noise of the
//! LVDT's size) so that it holds about 200 MB (≈2.1 M rows × 7 channels ≈ 14.5 M samples,
//! 5.8 h at 100 Hz), followed by the run's own 10 s; run 2 is moved one day later. (A run
//! that is itself 6 h long is not what predict is for: its alignment of run 1 did not end
//! within 20 minutes.) Then it runs the release binary's `ingest`, `predict`, `check`
//! and `info` (of the campaign MCAP) as child processes, one after the other, and reports each one's peak
//! resident set (`ru_maxrss` of that child, from `wait4`) against the target of issue 11
//! (300 MB).
//!
//! ```text
//! cargo build --release && cargo run --release --example bench_memory      # ~200 MB
//! cargo run --release --example bench_memory -- 50      # a 50 MB recording
//! ```
//!
//! The binary is `target/release/bridgebounds` beside this example (or `BRIDGEBOUNDS_BIN`).
//! Ends with `peak_rss_mb_<command>=<n>` lines and exit 1 if a command exceeds the target.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

const TARGET_MB: f64 = 300.0;
const SEED: u64 = 11;

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let dst = to.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &dst)?;
        } else {
            std::fs::copy(e.path(), dst)?;
        }
    }
    Ok(())
}

/// Prepends to run 1's TOA5 file about `target_bytes` of quiet rows recorded before the run
/// (the last reading before the crossing plus seeded noise), from about 04:30 on the same day.
fn extend_run1(path: &Path, target_bytes: u64) -> std::io::Result<u64> {
    use std::fmt::Write as _;
    let text = std::fs::read_to_string(path)?;
    let mut lines: Vec<&str> = text.lines().collect();
    let rows = lines.split_off(4);
    let first: Vec<&str> = rows[0].split(',').collect();
    let base: Vec<f64> = first[2..9].iter().map(|c| c.parse().unwrap()).collect();
    let row_bytes = rows[0].len() as u64 + 1;
    let n = target_bytes.saturating_sub(text.len() as u64) / row_bytes;
    // The bundled run starts at 10:15:00.00; rows at 100 Hz end 10 ms before it.
    let cs_end: u64 = (10 * 3600 + 15 * 60) * 100;
    assert!(
        n < cs_end,
        "the recording would start before midnight; ask for a smaller size"
    );
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    for l in &lines {
        writeln!(f, "{l}")?;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let mut line = String::with_capacity(128);
    for k in 0..n {
        let cs = cs_end - n + k;
        let (h, m, s, c) = (cs / 360_000, cs / 6000 % 60, cs / 100 % 60, cs % 100);
        line.clear();
        // RECORD numbers count from 0 (a logger program restarted before the run's 10000).
        let record = k;
        write!(line, "\"2026-05-03 {h:02}:{m:02}:{s:02}.{c:02}\",{record}").unwrap();
        for b in &base {
            // 0.004 V ≈ 0.01 mm of LVDT noise at 2.5 mm/V.
            let v = b + 0.004 * (rng.random::<f64>() - 0.5) * 3.46;
            write!(line, ",{v:.5}").unwrap();
        }
        line.push_str(",12.7\n");
        f.write_all(line.as_bytes())?;
    }
    for r in &rows {
        writeln!(f, "{r}")?;
    }
    f.flush()?;
    Ok(std::fs::metadata(path)?.len())
}

/// Moves run 2 one day later (manifest start and TOA5 time stamps).
fn shift_run2(dir: &Path) -> std::io::Result<()> {
    let m = dir.join("campaign.toml");
    let text = std::fs::read_to_string(&m)?;
    let from = "start = \"2026-05-03T10:30:00-05:00\"";
    assert!(text.contains(from), "bundled run 2 starts at 10:30");
    std::fs::write(
        &m,
        text.replace(from, "start = \"2026-05-04T10:30:00-05:00\""),
    )?;
    let d = dir.join("raw/run2_deflection.dat");
    let t = std::fs::read_to_string(&d)?;
    std::fs::write(&d, t.replace("\"2026-05-03 ", "\"2026-05-04 "))
}

/// Runs the binary with `args`; returns (exit code, peak RSS in MB, seconds, stderr, stdout).
fn measure(bin: &Path, args: &[&str]) -> (i32, f64, f64, String, String) {
    let err = std::env::temp_dir().join(format!("bench-memory-{}.err", std::process::id()));
    let out = std::env::temp_dir().join(format!("bench-memory-{}.out", std::process::id()));
    let t = Instant::now();
    let child = std::process::Command::new(bin)
        .args(args)
        .stdout(std::fs::File::create(&out).expect("stdout file"))
        .stderr(std::fs::File::create(&err).expect("stderr file"))
        .spawn()
        .expect("run bridgebounds");
    let pid = child.id() as libc::pid_t;
    let mut status: libc::c_int = 0;
    // SAFETY: plain FFI with valid pointers to locals; the child is ours and not waited for
    // elsewhere (std's Child is dropped without wait, which neither waits nor kills).
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4");
    drop(child);
    let secs = t.elapsed().as_secs_f64();
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        128 + libc::WTERMSIG(status)
    };
    let stderr = std::fs::read_to_string(&err).unwrap_or_default();
    let stdout = std::fs::read_to_string(&out).unwrap_or_default();
    let _ = std::fs::remove_file(&err);
    let _ = std::fs::remove_file(&out);
    (code, usage.ru_maxrss as f64 / 1024.0, secs, stderr, stdout)
}

fn main() {
    let mb: f64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(200.0);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let bin: PathBuf = std::env::var_os("BRIDGEBOUNDS_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            let exe = std::env::current_exe().expect("current exe");
            exe.parent()
                .and_then(Path::parent)
                .expect("target dir")
                .join("bridgebounds")
        });
    assert!(
        bin.is_file(),
        "{} not found: cargo build --release first",
        bin.display()
    );
    let tmp =
        std::env::temp_dir().join(format!("bridgebounds-bench-memory-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let dir = tmp.join("campaign");
    copy_dir(&root.join("recordings/cypress-bayou"), &dir).expect("copy the bundled campaign");
    shift_run2(&dir).expect("move run 2");
    let bytes =
        extend_run1(&dir.join("raw/run1_deflection.dat"), (mb * 1e6) as u64).expect("extend run 1");
    println!(
        "recording: run1_deflection.dat {:.1} MB (TOA5, 7 channels at 100 Hz)",
        bytes as f64 / 1e6
    );
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (mcap, bounds) = (tmp.join("campaign.mcap"), tmp.join("campaign.bounds.mcap"));
    let steps: [(&str, Vec<String>); 4] = [
        (
            "ingest",
            vec!["ingest".into(), s(&dir), "-o".into(), s(&mcap)],
        ),
        (
            "predict",
            vec!["predict".into(), s(&mcap), "-o".into(), s(&bounds)],
        ),
        ("check", vec!["check".into(), s(&bounds), "--json".into()]),
        ("info", vec!["info".into(), s(&mcap)]),
    ];
    let mut over = false;
    let mut lines = Vec::new();
    for (name, args) in &steps {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, rss, secs, stderr, stdout) = measure(&bin, &a);
        // check exits 1 by design (run 2 of the bundled campaign fails).
        if code != 0 && !(*name == "check" && code == 1) {
            eprintln!("{name} failed with exit {code}:\n{stderr}");
            std::process::exit(2);
        }
        let ok = rss <= TARGET_MB;
        over |= !ok;
        println!(
            "{name:8} peak RSS {rss:7.1} MB (target {TARGET_MB} MB: {}) in {secs:.1} s, exit {code}",
            if ok { "met" } else { "NOT met" }
        );
        lines.push(format!("peak_rss_mb_{name}={rss:.1}"));
        if *name == "ingest" {
            // The ingest report: "… N samples; …" and its own "…, R samples/s".
            let samples = stdout
                .split_whitespace()
                .collect::<Vec<_>>()
                .windows(2)
                .find(|w| w[1] == "samples;")
                .and_then(|w| w[0].parse::<f64>().ok())
                .unwrap_or(f64::NAN);
            println!(
                "         {samples:.0} samples: {:.0} samples/s over the process's wall time",
                samples / secs
            );
            lines.push(format!("ingest_samples_per_s={:.0}", samples / secs));
        }
    }
    if std::env::var_os("BENCH_KEEP").is_none() {
        let _ = std::fs::remove_dir_all(&tmp);
    } else {
        println!("kept {}", tmp.display());
    }
    for l in lines {
        println!("{l}");
    }
    if over {
        std::process::exit(1);
    }
}
