//! Benchmark of `watch`: how long after a run's last file is complete its verdict is known.
//!
//! Replays a day of the bundled campaign, cut to 6 sensors (LVDTs and strain gauges of
//! girders 1–3, the lane's side), into a watched folder at real time ×10: each run's 10 s
//! record is appended to its two files (TOA5 deflection, CSV strain) in 10 chunks, one every
//! 100 ms, then the next run follows after a pause of `--gap-s` (20 s: the crew's 15 minutes
//! between crossings would be 90 s at ×10; 20 s is more than a run takes to judge, so runs
//! do not queue, and keeps the bench short). Runs alternate between the
//! campaign's passing and failing run. The watch runs in this process through the library
//! (`bridgebounds::watch::watch`), with the default settle time (2 s) unless `--settle-ms`.
//!
//! Prints, per run, the time from the last write of its files to its verdict (the figure of
//! the target: ≤ 5 s on 2 cores, refinement included) and to the outputs holding it (the
//! `Written` event: they are written in the background), then the verdict's median and
//! the largest.
//!
//!     cargo run --release --example bench_watch [-- --runs 6 --settle-ms 2000 --gap-s 20]
//!
//! With `--detect` the day is one continuous record instead (two files appended to all
//! day, the logger writing rows at rest between the crossings, 1 s of record every 100 ms),
//! whose crossings the manifest does not list: `[record.detect]` finds them on G1-D
//! (`--gap-s`: seconds of record at rest before each crossing, default 60, 6 s at ×10). It
//! prints, per crossing, the time from the last write of its own rows to its detection (the
//! record must run on past it: the merge gap, the post-trigger time and half the baseline,
//! 9.3 s of record here, 0.93 s at ×10), from the detection to its verdict and from the
//! verdict to the outputs holding it; the summary adds the verdict after the crossing's last
//! row (where crossings queue, the detection waits too).
//!
//! With `--detect --long-sum` the strain file is in long format (`time,sensor,value`, a line
//! per sample) and the record's first file, and the crossings are found on the summed
//! response of its three channels (`--threshold`, in noise σ, default 30).
//!
//! A long day (`--detect --prefill-s 3600`): the record already holds that much of the
//! logger at rest when the watch starts (written at once), so every crossing is cut from a
//! long record; with `--runs 10` the summary gives the first and the last crossing's
//! figures and, per run, the `watch: run …` lines: the ingest, predict and check of the run
//! alone (before its verdict), which must grow neither with the record nor with the runs
//! judged, then the outputs of all the runs judged (after the verdict).

use bridgebounds::watch::{watch, Event, WatchOptions};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const KEEP: [&str; 6] = ["G1-D", "G2-D", "G3-D", "G1-S", "G2-S", "G3-S"];

fn bundled() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/cypress-bayou")
}

fn arg(name: &str, default: u64) -> u64 {
    let a: Vec<String> = std::env::args().collect();
    a.iter()
        .position(|x| x == name)
        .and_then(|i| a.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The bundled manifest's head (campaign, models, lanes) with only the kept sensors.
fn sensors_kept(head: &str) -> String {
    let mut out = String::new();
    let mut skipping = false;
    let mut block = String::new();
    for line in head.split_inclusive('\n') {
        let t = line.trim_start();
        if t.starts_with('[') {
            if !skipping {
                out.push_str(&block);
            }
            block.clear();
            skipping = false;
        }
        if let Some(id) = t.strip_prefix("id = \"") {
            let id = id.split('"').next().unwrap_or("");
            skipping = block.starts_with("[[sensor]]") && !KEEP.contains(&id);
        }
        block.push_str(line);
    }
    if !skipping {
        out.push_str(&block);
    }
    out
}

/// A run's manifest table: `base` 1 (entry time recorded) or 2, starting at `hh:mm`.
fn run_table(k: usize, base: usize, hh: u32, mm: u32) -> String {
    let cols: String = (1..=3)
        .map(|i| format!("\"G{i}-D\" = \"Defl({i})\"\n"))
        .collect();
    let entry = if base == 1 {
        "entry_time = \"3.678 s\"\n"
    } else {
        ""
    };
    format!(
        r#"
[[run]]
id = "r{k}"
lane = "lane1"
direction = "increasing-x"
speed = "17.88 m/s"
start = "2026-05-03T{hh:02}:{mm:02}:00-05:00"
{entry}[[run.file]]
path = "raw/r{k}_deflection.dat"
format = "toa5"
ignore_columns = ["BattV", "Defl(4)", "Defl(5)", "Defl(6)", "Defl(7)"]
[run.file.columns]
{cols}[[run.file]]
path = "raw/r{k}_strain.csv"
format = "csv-wide"
time_format = "relative-s"
ignore_columns = ["temp_C", "G4-S", "G5-S", "G6-S", "G7-S"]
"#
    )
}

/// The run's two files, the base run's data moved to `hh:mm`.
fn run_files(base: usize, hh: u32, mm: u32) -> [Vec<u8>; 2] {
    let raw = |f: &str| std::fs::read_to_string(bundled().join("raw").join(f)).unwrap();
    let from = if base == 1 { "10:15:" } else { "10:30:" };
    let defl =
        raw(&format!("run{base}_deflection.dat")).replace(from, &format!("{hh:02}:{mm:02}:"));
    let strain = raw(&format!("run{base}_strain.csv"));
    [defl.into_bytes(), strain.into_bytes()]
}

/// `--long-sum`: the `--detect` day's strain file in long format, searched by `"sum"`.
static LONG_SUM: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn long_sum() -> bool {
    LONG_SUM.load(std::sync::atomic::Ordering::Relaxed)
}

/// The `[[record]]` of the `--detect` day, detecting its runs on G1-D (with `--long-sum`:
/// on the summed response of its strain file's three channels, that file first and in long
/// format).
fn record_table() -> String {
    let cols: String = (1..=3)
        .map(|i| format!("\"G{i}-D\" = \"Defl({i})\"\n"))
        .collect();
    if long_sum() {
        return format!(
            r#"
[[record]]
id = "day"
start = "2026-05-03T10:15:00-05:00"
[[record.file]]
path = "raw/day_strain.csv"
format = "csv-long"
time_format = "relative-s"
[[record.file]]
path = "raw/day_deflection.dat"
format = "toa5"
ignore_columns = ["BattV", "Defl(4)", "Defl(5)", "Defl(6)", "Defl(7)"]
[record.file.columns]
{cols}[record.detect]
channel = "sum"
threshold = {}
pre_s = 5.5
post_s = 1.8
baseline_s = 4
lane = "lane1"
direction = "increasing-x"
speed = "17.88 m/s"
"#,
            arg("--threshold", 30)
        );
    }
    format!(
        r#"
[[record]]
id = "day"
start = "2026-05-03T10:15:00-05:00"
[[record.file]]
path = "raw/day_deflection.dat"
format = "toa5"
ignore_columns = ["BattV", "Defl(4)", "Defl(5)", "Defl(6)", "Defl(7)"]
[record.file.columns]
{cols}[[record.file]]
path = "raw/day_strain.csv"
format = "csv-wide"
time_format = "relative-s"
ignore_columns = ["temp_C", "G4-S", "G5-S", "G6-S", "G7-S"]
[record.detect]
channel = "G1-D"
threshold = 0.5
pre_s = 5.5
post_s = 1.8
baseline_s = 4
lane = "lane1"
direction = "increasing-x"
speed = "17.88 m/s"
"#
    )
}

/// One second of record `[from, from + 1)` s after 10:15:00 of the `--detect` day: the rows
/// of a crossing (`Some(base run, its start)`) or of the logger at rest (run 1's first 3 s,
/// repeated). Gives the deflection and strain rows.
fn day_second(from: u64, crossing: Option<(usize, u64)>) -> [String; 2] {
    static RAW: std::sync::OnceLock<[[String; 2]; 2]> = std::sync::OnceLock::new();
    let raw = RAW.get_or_init(|| {
        let read = |f: &str| std::fs::read_to_string(bundled().join("raw").join(f)).unwrap();
        [1, 2].map(|b| {
            [
                read(&format!("run{b}_deflection.dat")),
                read(&format!("run{b}_strain.csv")),
            ]
        })
    });
    let (base, src0) = match crossing {
        Some((b, start)) => (b, (from - start) as f64),
        None => (1, (from % 3) as f64),
    };
    let [defl, strain] = &raw[base - 1];
    let mut d = String::new();
    for l in defl.lines().skip(4) {
        let (stamp, rest) = l.split_once(',').unwrap();
        let secs: f64 = stamp[18..stamp.len() - 1].parse().unwrap();
        if secs < src0 || secs >= src0 + 1.0 {
            continue;
        }
        let t = 15.0 * 60.0 + from as f64 + (secs - src0);
        let (m, sec) = ((t / 60.0).floor(), t - 60.0 * (t / 60.0).floor());
        let (h, m) = (10 + m as u64 / 60, m as u64 % 60);
        let (_, rest) = rest.split_once(',').unwrap();
        d.push_str(&format!(
            "\"2026-05-03 {h:02}:{m:02}:{sec:05.2}\",0,{rest}\r\n"
        ));
    }
    let mut s = String::new();
    for l in strain.lines().skip(1) {
        let (t, rest) = l.split_once(',').unwrap();
        let t: f64 = t.parse().unwrap();
        if t < src0 || t >= src0 + 1.0 {
            continue;
        }
        let t = from as f64 + (t - src0);
        if long_sum() {
            // A line per sample of G1-S, G2-S and G3-S, in time order.
            for (g, v) in rest.split(',').take(3).enumerate() {
                s.push_str(&format!("{t:.2},G{}-S,{v}\n", g + 1));
            }
        } else {
            s.push_str(&format!("{t:.2},{rest}\n"));
        }
    }
    [d, s]
}

/// The `--detect` day: `runs` crossings, `gap_s` of record at rest before each, replayed at
/// ×10; gives the wall time of each crossing's last row and of its detection and verdict.
fn bench_detect(runs: usize, gap_s: u64, prefill_s: u64, settle: Duration) {
    let root = std::env::temp_dir().join(format!("bb-bench-watch-d-{}", std::process::id()));
    let dir = root.join("campaign");
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(dir.join("raw")).unwrap();
    std::fs::create_dir_all(dir.join("profile")).unwrap();
    for f in ["bridge.toml", "truck.toml", "profile/lane1.erd"] {
        std::fs::copy(bundled().join(f), dir.join(f)).unwrap();
    }
    let text = std::fs::read_to_string(bundled().join("campaign.toml")).unwrap();
    let head = sensors_kept(&text[..text.find("[[run]]").unwrap()]);
    let tail = &text[text.find("[[road_profile]]").unwrap()..];
    std::fs::write(
        dir.join("campaign.toml"),
        format!("{head}{}\n{tail}", record_table()),
    )
    .unwrap();
    let defl_head: String = std::fs::read_to_string(bundled().join("raw/run1_deflection.dat"))
        .unwrap()
        .lines()
        .take(4)
        .map(|l| format!("{l}\r\n"))
        .collect();
    let strain_head = match long_sum() {
        true => "time,sensor,value\n",
        false => "time,G1-S,G2-S,G3-S,G4-S,G5-S,G6-S,G7-S,temp_C\n",
    };
    let paths = [
        dir.join("raw/day_deflection.dat"),
        dir.join("raw/day_strain.csv"),
    ];
    // The long day's record so far: the logger at rest, written at once.
    let mut pre = [defl_head, strain_head.to_string()];
    for t in 0..prefill_s {
        let [d, s] = day_second(t, None);
        pre[0].push_str(&d);
        pre[1].push_str(&s);
    }
    std::fs::write(&paths[0], &pre[0]).unwrap();
    std::fs::write(&paths[1], &pre[1]).unwrap();
    if prefill_s > 0 {
        eprintln!(
            "record prefilled with {prefill_s} s at rest: {} + {} bytes",
            pre[0].len(),
            pre[1].len()
        );
    }
    drop(pre);
    let events: Arc<Mutex<Vec<(String, Instant)>>> = Arc::default();
    let ev = events.clone();
    let (d, out) = (dir.clone(), root.join("out"));
    let watcher = std::thread::spawn(move || {
        let opts = WatchOptions {
            settle,
            until_complete: true,
            ..WatchOptions::default()
        };
        watch(&d, &out, &opts, &mut |e: Event<'_>| match e {
            Event::Detected { runs, .. } => {
                for r in runs {
                    ev.lock()
                        .unwrap()
                        .push((format!("detected {r}"), Instant::now()));
                }
            }
            Event::Verdict { check, .. } => {
                println!("{}: {}", check.run, check.verdict);
                ev.lock()
                    .unwrap()
                    .push((format!("verdict {}", check.run), Instant::now()));
            }
            Event::Written { run, .. } => {
                ev.lock()
                    .unwrap()
                    .push((format!("written {run}"), Instant::now()));
            }
            Event::Failed { run, message } => eprintln!("{run}: cannot be judged: {message}"),
            Event::Progress(line) if line.starts_with("watch:") => eprintln!("{line}"),
            _ => {}
        })
        .expect("watch")
    });
    std::thread::sleep(Duration::from_millis(500));
    let mut ends = Vec::new();
    let mut t = prefill_s;
    for k in 0..=runs {
        for _ in 0..gap_s {
            append_second(&paths, day_second(t, None));
            t += 1;
        }
        if k == runs {
            break;
        }
        let start = t;
        for _ in 0..10 {
            append_second(&paths, day_second(t, Some((1 + k % 2, start))));
            t += 1;
        }
        // The crossing's last row was written before the last 100 ms pause.
        ends.push(Instant::now() - Duration::from_millis(100));
    }
    watcher.join().expect("watch thread");
    let ev = events.lock().unwrap();
    let at = |what: String| ev.iter().find(|(w, _)| *w == what).map(|(_, t)| *t);
    let (mut to_detect, mut to_verdict, mut total) = (Vec::new(), Vec::new(), Vec::new());
    for (k, end) in ends.iter().enumerate() {
        let id = format!("day-{}", k + 1);
        if let (Some(d), Some(v)) = (at(format!("detected {id}")), at(format!("verdict {id}"))) {
            let (a, b) = ((d - *end).as_secs_f64(), (v - d).as_secs_f64());
            let written = at(format!("written {id}")).map(|w| (w - v).as_secs_f64());
            let written = written.map_or("never".into(), |w| format!("{w:.2} s"));
            println!("{id}: detected {a:.2} s after its last row, verdict {b:.2} s after that, the outputs holding it written {written} after the verdict");
            to_detect.push(a);
            to_verdict.push(b);
            total.push(a + b);
        }
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN),
            v.last().copied().unwrap_or(f64::NAN),
        )
    };
    if let (Some(a), Some(b)) = (to_verdict.first(), to_verdict.last()) {
        println!(
            "first crossing: detected {:.2} s after its last row, verdict {a:.2} s after that; last (day-{}): detected {:.2} s after, verdict {b:.2} s after that",
            to_detect[0],
            to_verdict.len(),
            to_detect[to_detect.len() - 1]
        );
    }
    let ((d50, dmax), (v50, vmax)) = (med(&mut to_detect), med(&mut to_verdict));
    let (t50, tmax) = med(&mut total);
    println!(
        "watch bench --detect: {} of {runs} crossings detected and judged, 6 sensors, at ×10: detection after the crossing's last row median {d50:.2} s, largest {dmax:.2} s; verdict after the detection median {v50:.2} s, largest {vmax:.2} s; verdict after the crossing's last row median {t50:.2} s, largest {tmax:.2} s",
        to_detect.len()
    );
    let _ = std::fs::remove_dir_all(&root);
}

/// Appends one second of record to the two files, then waits 100 ms (×10).
fn append_second(paths: &[PathBuf; 2], rows: [String; 2]) {
    for (p, r) in paths.iter().zip(&rows) {
        let mut f = std::fs::OpenOptions::new().append(true).open(p).unwrap();
        f.write_all(r.as_bytes()).unwrap();
    }
    std::thread::sleep(Duration::from_millis(100));
}

fn main() {
    let runs = arg("--runs", 6) as usize;
    if std::env::args().any(|a| a == "--long-sum") {
        LONG_SUM.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    if std::env::args().any(|a| a == "--detect") {
        let settle = Duration::from_millis(arg("--settle-ms", 2000));
        return bench_detect(runs, arg("--gap-s", 60), arg("--prefill-s", 0), settle);
    }
    let settle = Duration::from_millis(arg("--settle-ms", 2000));
    let gap = Duration::from_secs(arg("--gap-s", 20));
    let root = std::env::temp_dir().join(format!("bb-bench-watch-{}", std::process::id()));
    let dir = root.join("campaign");
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(dir.join("raw")).unwrap();
    std::fs::create_dir_all(dir.join("profile")).unwrap();
    for f in ["bridge.toml", "truck.toml", "profile/lane1.erd"] {
        std::fs::copy(bundled().join(f), dir.join(f)).unwrap();
    }
    let text = std::fs::read_to_string(bundled().join("campaign.toml")).unwrap();
    let head = sensors_kept(&text[..text.find("[[run]]").unwrap()]);
    let tail = &text[text.find("[[road_profile]]").unwrap()..];
    let mut plan = Vec::new();
    let mut tables = String::new();
    for k in 0..runs {
        let minutes = 10 * 60 + 15 + 15 * k as u32;
        let (hh, mm) = (minutes / 60, minutes % 60);
        let base = 1 + k % 2;
        tables.push_str(&run_table(k + 1, base, hh, mm));
        plan.push((format!("r{}", k + 1), run_files(base, hh, mm)));
    }
    std::fs::write(dir.join("campaign.toml"), format!("{head}{tables}\n{tail}")).unwrap();

    let last_write: Arc<Mutex<BTreeMap<String, Instant>>> = Arc::default();
    let latencies: Arc<Mutex<Vec<(String, String, f64)>>> = Arc::default();
    let (lw, lat) = (last_write.clone(), latencies.clone());
    let (d, out) = (dir.clone(), root.join("out"));
    let watcher = std::thread::spawn(move || {
        let opts = WatchOptions {
            settle,
            until_complete: true,
            ..WatchOptions::default()
        };
        watch(&d, &out, &opts, &mut |e: Event<'_>| match e {
            Event::Verdict { check, .. } => {
                let t = lw.lock().unwrap().get(&check.run).copied();
                let s = t.map(|t| t.elapsed().as_secs_f64()).unwrap_or(f64::NAN);
                println!(
                    "{}: {} {s:.2} s after its last write",
                    check.run, check.verdict
                );
                lat.lock()
                    .unwrap()
                    .push((check.run.clone(), check.verdict.to_string(), s));
            }
            Event::Written { run, .. } => {
                let t = lw.lock().unwrap().get(run).copied();
                let s = t.map(|t| t.elapsed().as_secs_f64()).unwrap_or(f64::NAN);
                println!("{run}: the outputs holding it written {s:.2} s after its last write");
            }
            Event::Failed { run, message } => eprintln!("{run}: cannot be judged: {message}"),
            Event::Stalled { run, why } => eprintln!("{run}: waiting: {why}"),
            Event::Progress(line) if line.starts_with("watch:") => eprintln!("{line}"),
            Event::Started { setup, .. } => {
                eprintln!("model set up in {:.2} s", setup.as_secs_f64())
            }
            _ => {}
        })
        .expect("watch")
    });
    std::thread::sleep(Duration::from_millis(500));
    for (id, files) in &plan {
        let paths = [
            dir.join(format!("raw/{id}_deflection.dat")),
            dir.join(format!("raw/{id}_strain.csv")),
        ];
        let pieces: Vec<Vec<&[u8]>> = files
            .iter()
            .map(|b| {
                let lines: Vec<&[u8]> = b.split_inclusive(|&c| c == b'\n').collect();
                let per = lines.len().div_ceil(10);
                lines
                    .chunks(per)
                    .map(|c| {
                        let start = c[0].as_ptr() as usize - b.as_ptr() as usize;
                        &b[start..start + c.iter().map(|l| l.len()).sum::<usize>()]
                    })
                    .collect()
            })
            .collect();
        for k in 0..10 {
            for (p, chunks) in paths.iter().zip(&pieces) {
                if let Some(c) = chunks.get(k) {
                    let mut f = std::fs::OpenOptions::new()
                        .create(true)
                        .append(true)
                        .open(p)
                        .unwrap();
                    f.write_all(c).unwrap();
                }
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        last_write
            .lock()
            .unwrap()
            .insert(id.clone(), Instant::now());
        std::thread::sleep(gap);
    }
    let summary = watcher.join().expect("watch thread");
    let mut l: Vec<f64> = latencies.lock().unwrap().iter().map(|x| x.2).collect();
    l.sort_by(f64::total_cmp);
    println!(
        "watch bench: {} runs judged of {runs}, 6 sensors, settle {} ms: verdict after the last write median {:.2} s, largest {:.2} s (the model set up at the start, before the first run)",
        summary.judged.len(),
        settle.as_millis(),
        l.get(l.len() / 2).copied().unwrap_or(f64::NAN),
        l.last().copied().unwrap_or(f64::NAN),
    );
    let _ = std::fs::remove_dir_all(&root);
}
