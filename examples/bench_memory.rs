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
//! With `--formats`, it measures `ingest` alone on a recording of that size in each of
//! the other streamed formats instead: `csv-long`, delimited text with text options
//! (semicolons, decimal commas, a units row, comments), LabVIEW LVM, HBM catman, Campbell
//! TOB1, a space-separated day-long record whose runs `[record.detect]` finds (a
//! crossing every 20 minutes), and the same record with one run cut from it by a window of
//! 60 s (`window`); each generated here (seeded), 3 channels at 100 Hz. Each is also
//! written by the in-memory path (`read_campaign` + `write_ingested`: the files read whole
//! and the samples held, as `ingest` read these formats before they were streamed; a
//! record shared by runs parsed once, keeping the runs' windows) in a child of its own,
//! for its peak RSS, and the two MCAP files compared. On the day-long record it also
//! measures `init --detect sum` and `init` (the manifest `init` writes for the directory;
//! with `INIT_BASE_BIN=<a binary built before>`, that binary's too, and the manifests
//! compared).
//!
//! ```text
//! cargo build --release && cargo run --release --example bench_memory      # ~200 MB
//! cargo run --release --example bench_memory -- 50      # a 50 MB recording
//! cargo run --release --example bench_memory -- --formats 200
//! cargo run --release --example bench_memory -- --formats 200 tob1 detect window   # only those
//! INIT_BASE_BIN=/tmp/base/bridgebounds cargo run --release --example bench_memory -- --formats 200 detect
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

/// The sensors of the `--formats` campaigns: two strain gauges and an LVDT at 100 Hz.
const SENSORS: &str = "[[sensor]]\nid = \"S1\"\nkind = \"strain\"\ngirder = 1\nspan = 1\nx = \"5 m\"\ny = \"1 m\"\nunit = \"µε\"\nsample_rate_hz = 100\n\n\
[[sensor]]\nid = \"S2\"\nkind = \"strain\"\ngirder = 2\nspan = 1\nx = \"5 m\"\ny = \"3 m\"\nunit = \"µε\"\nsample_rate_hz = 100\n\n\
[[sensor]]\nid = \"D1\"\nkind = \"deflection\"\ngirder = 1\nspan = 1\nx = \"5 m\"\ny = \"1 m\"\nunit = \"mm\"\nsample_rate_hz = 100\n\n";

/// A `--formats` campaign: the file entry (`path` and how to read it) of one run, or of a
/// record whose runs `[record.detect]` finds (`detect`), or of a record one run is cut from
/// by a window of 60 s, 10 h into the record (`window`).
fn formats_manifest(name: &str, file: &str) -> String {
    let head = "[campaign]\nname = \"formats\"\nstart = \"2026-05-03T00:00:00+02:00\"\nsynthetic = true\ndescription = \"Generated by examples/bench_memory.rs --formats (seeded).\"\n\n[bridge]\nname = \"b\"\nmodel = \"bridge.toml\"\n\n[vehicle]\nmodel = \"truck.toml\"\n\n";
    let record = format!("{head}{SENSORS}[[record]]\nid = \"day\"\nstart = \"2026-05-03T00:00:00+02:00\"\n[[record.file]]\n{file}");
    if name == "detect" {
        format!("{record}[record.detect]\nchannel = \"sum\"\nthreshold = 40\npre_s = 6\npost_s = 6\nlane = \"1.8 m\"\ndirection = \"increasing-x\"\nspeed = \"10 m/s\"\n")
    } else if name == "window" {
        format!("{record}\n[[run]]\nid = \"run1\"\nlane = \"1.8 m\"\ndirection = \"increasing-x\"\nspeed = \"10 m/s\"\nrecord = \"day\"\nwindow = [\"36270 s\", \"36330 s\"]\n")
    } else {
        format!("{head}{SENSORS}[[run]]\nid = \"run1\"\nlane = \"1.8 m\"\ndirection = \"increasing-x\"\nspeed = \"10 m/s\"\nstart = \"2026-05-03T00:00:00+02:00\"\n\n[[run.file]]\n{file}")
    }
}

/// The readings of row `i` (S1, S2 in µε, D1 in mm): noise, and a crossing every 20 min.
fn readings(i: u64, rng: &mut ChaCha8Rng) -> [f64; 3] {
    let t = i as f64 / 100.0;
    let c = (t / 1200.0).round() * 1200.0 + 300.0;
    let bump = (1.0 - ((t - c) / 4.0).powi(2)).max(0.0);
    [
        60.0 * bump + 2.0 * (rng.random::<f64>() - 0.5),
        40.0 * bump + 2.0 * (rng.random::<f64>() - 0.5),
        -0.8 * bump + 0.01 * (rng.random::<f64>() - 0.5),
    ]
}

/// Writes rows `row(i, readings)` after `head` until the file holds `bytes`; returns rows.
fn write_rows(
    path: &Path,
    bytes: u64,
    head: &[u8],
    row: &mut dyn FnMut(u64, [f64; 3], &mut Vec<u8>),
) -> std::io::Result<u64> {
    let mut f = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(path)?);
    f.write_all(head)?;
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let (mut written, mut i, mut line) = (head.len() as u64, 0u64, Vec::with_capacity(256));
    while written < bytes {
        line.clear();
        let x = readings(i, &mut rng);
        row(i, x, &mut line);
        f.write_all(&line)?;
        written += line.len() as u64;
        i += 1;
    }
    f.flush()?;
    Ok(i)
}

/// The `--formats` recordings: (name, file entry, generator of the file at a size).
type Gen = fn(&Path, u64) -> std::io::Result<u64>;
fn formats() -> Vec<(&'static str, &'static str, Gen)> {
    use std::io::Write as W;
    vec![
        (
            "csv-long",
            "path = \"raw/rec.csv\"\nformat = \"csv-long\"\ntime_format = \"relative-s\"\n",
            |p, b| {
                write_rows(p, b, b"time,sensor,value\n", &mut |i, x, l| {
                    let t = i as f64 / 100.0;
                    let _ = write!(l, "{t:.2},S1,{:.3}\n{t:.2},S2,{:.3}\n{t:.2},D1,{:.4}\n", x[0], x[1], x[2]);
                })
            },
        ),
        (
            "text",
            "path = \"raw/rec.csv\"\nformat = \"csv-wide\"\ndelimiter = \";\"\ndecimal = \",\"\nunits_row = true\ncomment_prefix = \"#\"\ntime_format = \"relative-s\"\n",
            |p, b| {
                write_rows(p, b, b"# logger export\ntime;S1;S2;D1\ns;ue;ue;mm\n", &mut |i, x, l| {
                    let row = format!("{:.2};{:.3};{:.3};{:.4}\n", i as f64 / 100.0, x[0], x[1], x[2]);
                    l.extend(row.replace('.', ",").bytes());
                })
            },
        ),
        (
            "lvm",
            "path = \"raw/rec.lvm\"\nformat = \"lvm\"\n",
            |p, b| {
                let head = "LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\nDecimal_Separator\t.\nMulti_Headings\tNo\nX_Columns\tOne\nTime_Pref\tRelative\nOperator\tbench\nDate\t2026/05/03\nTime\t00:00:00.000000\n***End_of_Header***\t\n\t\nChannels\t3\t\nDelta_X\t0.010000\t0.010000\t0.010000\t\n***End_of_Header***\t\t\t\t\nX_Value\tS1\tS2\tD1\tComment\n";
                write_rows(p, b, head.as_bytes(), &mut |i, x, l| {
                    let _ = writeln!(l, "{:.6}\t{:.3}\t{:.3}\t{:.4}", i as f64 / 100.0, x[0], x[1], x[2]);
                })
            },
        ),
        (
            "catman",
            "path = \"raw/rec.txt\"\nformat = \"catman\"\n[run.file.columns]\nS1 = \"SG_1\"\nS2 = \"SG_2\"\nD1 = \"LVDT_1\"\n",
            |p, b| {
                let head = "catman Easy/AP export\nFile\tC:\\data\\bridge.bin\n\nTime  1 - default sample rate\tSG_1\tSG_2\tLVDT_1\ns\tµm/m\tµm/m\tmm\n";
                write_rows(p, b, head.as_bytes(), &mut |i, x, l| {
                    let row = format!("{:.6}\t{:.3}\t{:.3}\t{:.4}\n", i as f64 / 100.0, x[0], x[1], x[2]);
                    l.extend(row.replace('.', ",").bytes());
                })
            },
        ),
        (
            "tob1",
            "path = \"raw/rec.dat\"\nformat = \"tob1\"\n",
            |p, b| {
                let head = "\"TOB1\",\"Bridge\",\"CR1000X\",\"1234\",\"CR1000X.Std.05\",\"CPU:bench.CR1X\",\"4321\",\"Fast\"\r\n\"SECONDS\",\"NANOSECONDS\",\"RECORD\",\"S1\",\"S2\",\"D1\"\r\n\"SECONDS\",\"NANOSECONDS\",\"RN\",\"ue\",\"ue\",\"mm\"\r\n\"\",\"\",\"\",\"Smp\",\"Smp\",\"Smp\"\r\n\"ULONG\",\"ULONG\",\"ULONG\",\"IEEE4\",\"IEEE4\",\"IEEE4\"\r\n";
                // 2026-05-03T00:00:00 local (+02:00): seconds since 1990 on the logger's clock.
                let s0 = (1_777_759_200i64 + 7200 - 631_152_000) as u32;
                write_rows(p, b, head.as_bytes(), &mut |i, x, l| {
                    let i = i as u32;
                    l.extend((s0 + i / 100).to_le_bytes());
                    l.extend(((i % 100) * 10_000_000).to_le_bytes());
                    l.extend(i.to_le_bytes());
                    for v in x {
                        l.extend((v as f32).to_le_bytes());
                    }
                })
            },
        ),
        ("detect", DAY_FILE, day_record),
        ("window", DAY_FILE, day_record),
    ]
}

/// The space-separated day-long record of `detect` and `window`.
const DAY_FILE: &str = "path = \"raw/day.txt\"\nformat = \"csv-wide\"\ndelimiter = \" \"\ntime_format = \"relative-s\"\n";
fn day_record(p: &Path, b: u64) -> std::io::Result<u64> {
    write_rows(p, b, b"time S1 S2 D1\n", &mut |i, x, l| {
        let _ = writeln!(
            l,
            "{:.2} {:.3} {:.3} {:.4}",
            i as f64 / 100.0,
            x[0],
            x[1],
            x[2]
        );
    })
}

/// `--formats`: peak RSS of `ingest` on a recording of `mb` MB in each streamed format.
fn bench_formats(bin: &Path, mb: f64) {
    let tmp =
        std::env::temp_dir().join(format!("bridgebounds-bench-formats-{}", std::process::id()));
    let mut over = false;
    let mut lines = Vec::new();
    // Format names among the arguments: only those.
    let only: Vec<String> = std::env::args()
        .filter(|a| formats().iter().any(|f| f.0 == a))
        .collect();
    for (name, file, generate) in formats() {
        if !only.is_empty() && !only.iter().any(|o| o == name) {
            continue;
        }
        let _ = std::fs::remove_dir_all(&tmp);
        let dir = tmp.join("campaign");
        std::fs::create_dir_all(dir.join("raw")).expect("campaign directory");
        std::fs::write(dir.join("bridge.toml"), "# placeholder\n").expect("model");
        std::fs::write(dir.join("truck.toml"), "# placeholder\n").expect("model");
        std::fs::write(dir.join("campaign.toml"), formats_manifest(name, file)).expect("manifest");
        let rel = file.split('"').nth(1).expect("path");
        let t = Instant::now();
        let rows = generate(&dir.join(rel), (mb * 1e6) as u64).expect("write the recording");
        let size = std::fs::metadata(dir.join(rel)).expect("recording").len();
        let gen_s = t.elapsed().as_secs_f64();
        let out = tmp.join("campaign.mcap");
        let args = ["ingest", dir.to_str().unwrap(), "-o", out.to_str().unwrap()];
        let (code, rss, secs, stderr, stdout) = measure(bin, &args);
        if code != 0 {
            eprintln!("{name}: ingest failed with exit {code}:\n{stderr}");
            std::process::exit(2);
        }
        let words: Vec<&str> = stdout.split_whitespace().collect();
        let before = |what: &str| {
            (words.windows(2))
                .find(|w| w[1] == what)
                .map_or("?", |w| w[0])
                .to_string()
        };
        let (runs, samples) = (before("runs,"), before("samples;"));
        let ok = rss <= TARGET_MB;
        over |= !ok;
        println!(
            "{name:9} {:6.1} MB, {rows} rows ({gen_s:.1} s to write): ingest peak RSS {rss:6.1} MB (target {TARGET_MB} MB: {}) in {secs:.1} s, {runs} run(s), {samples} samples",
            size as f64 / 1e6,
            if ok { "met" } else { "NOT met" }
        );
        lines.push(format!("peak_rss_mb_ingest_{name}={rss:.1}"));
        // For comparison: the in-memory path (every raw file read whole, samples held; how
        // ingest read these formats before they were streamed), in a child of its own.
        let me = std::env::current_exe().expect("current exe");
        let mem_out = tmp.join("in-memory.mcap");
        let args = [
            "--in-memory",
            dir.to_str().unwrap(),
            mem_out.to_str().unwrap(),
        ];
        let (code, mem_rss, mem_secs, stderr, _) = measure(&me, &args);
        if code != 0 {
            eprintln!("{name}: the in-memory path failed with exit {code}:\n{stderr}");
            std::process::exit(2);
        }
        // Compared a buffer at a time: the children's peak RSS from wait4 counts this
        // process's own high-water mark (a spawned child starts from its memory map).
        let same = same_bytes(&out, &mem_out).expect("compare the MCAP files");
        println!(
            "          in memory (read_campaign + write_ingested): peak RSS {mem_rss:6.1} MB in {mem_secs:.1} s; MCAP files {}",
            if same { "identical" } else { "DIFFER" }
        );
        lines.push(format!("peak_rss_mb_in_memory_{name}={mem_rss:.1}"));
        over |= (name == "detect" && !bench_init(bin, &dir, &tmp, &mut lines)) || !same;
    }
    let _ = std::fs::remove_dir_all(&tmp);
    for l in lines {
        println!("{l}");
    }
    if over {
        std::process::exit(1);
    }
}

/// `init --detect sum` (and `init` alone) on the directory of the day-long record `dir`:
/// peak RSS and time; with `INIT_BASE_BIN` (a binary built before) that one's too, and the
/// two manifests compared. False when a target is missed or the manifests differ.
fn bench_init(bin: &Path, dir: &Path, tmp: &Path, lines: &mut Vec<String>) -> bool {
    let base = std::env::var_os("INIT_BASE_BIN").map(PathBuf::from);
    let mut ok = true;
    for (what, detect) in [("init_detect", true), ("init", false)] {
        let mut outs = Vec::new();
        for (who, b) in [("", Some(bin.to_path_buf())), ("base ", base.clone())] {
            let Some(b) = b else { continue };
            let out = tmp.join(format!("{who}{what}.toml").replace(' ', "-"));
            let mut args = vec!["init", dir.to_str().unwrap(), "-o", out.to_str().unwrap()];
            if detect {
                args.extend(["--detect", "sum"]);
            }
            let (code, rss, secs, stderr, stdout) = measure(&b, &args);
            if code != 0 {
                eprintln!("{who}{what} failed with exit {code}:\n{stderr}");
                std::process::exit(2);
            }
            let words: Vec<&str> = stdout.split_whitespace().collect();
            let runs = (words.windows(2))
                .find(|w| w[1] == "run(s)")
                .map_or(String::new(), |w| format!(", {} run(s) detected", w[0]));
            let met = rss <= TARGET_MB;
            // The target is this build's; the base binary's figure is for comparison.
            ok &= met || !who.is_empty();
            println!(
                "          {who}init DIR{}: peak RSS {rss:6.1} MB (target {TARGET_MB} MB: {}) in {secs:.1} s{runs}",
                if detect { " --detect sum" } else { "" },
                if met { "met" } else { "NOT met" }
            );
            lines.push(format!(
                "peak_rss_mb_{}{what}={rss:.1}",
                who.replace(' ', "_")
            ));
            outs.push(out);
        }
        if let [a, b] = &outs[..] {
            let same = same_bytes(a, b).expect("compare the manifests");
            println!(
                "          {what}: manifests of the two binaries {}",
                if same { "identical" } else { "DIFFER" }
            );
            ok &= same;
        }
    }
    ok
}

/// True when the files at `a` and `b` hold the same bytes (read a buffer at a time).
fn same_bytes(a: &Path, b: &Path) -> std::io::Result<bool> {
    use std::io::Read;
    let (mut fa, mut fb) = (std::fs::File::open(a)?, std::fs::File::open(b)?);
    if fa.metadata()?.len() != fb.metadata()?.len() {
        return Ok(false);
    }
    let (mut ba, mut bb) = (vec![0u8; 1 << 16], vec![0u8; 1 << 16]);
    loop {
        let n = fa.read(&mut ba)?;
        if n == 0 {
            return Ok(true);
        }
        fb.read_exact(&mut bb[..n])?;
        if ba[..n] != bb[..n] {
            return Ok(false);
        }
    }
}

/// `--in-memory DIR OUT`: the in-memory path on the campaign at DIR (run as a child, so
/// that its peak RSS is its own), with the runs its records detect.
fn in_memory(dir: &Path, out: &Path) {
    let c = bridgebounds::campaign::Campaign::load(dir).expect("manifest");
    let scratch = out.with_extension("detect-scratch");
    std::fs::create_dir_all(&scratch).expect("scratch");
    let c = bridgebounds::ingest::runs::with_detected_runs(c, &scratch).expect("detect");
    let _ = std::fs::remove_dir_all(&scratch);
    let data =
        bridgebounds::ingest::read_campaign(&c, &bridgebounds::progress::Silent).expect("read");
    bridgebounds::store::write_ingested(out, &data, &bridgebounds::progress::Silent)
        .expect("write");
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() == 4 && args[1] == "--in-memory" {
        return in_memory(Path::new(&args[2]), Path::new(&args[3]));
    }
    let formats_mode = std::env::args().any(|a| a == "--formats");
    let mb: f64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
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
    if formats_mode {
        return bench_formats(&bin, mb);
    }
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
