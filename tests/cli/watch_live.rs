//! `bridgebounds watch` on a folder being written: the bundled campaign's runs are written
//! chunk by chunk (and, as a continuous record, appended to two files all day) while the
//! watch runs; every run must be judged once, in order, with the verdict `run` gives on the
//! finished folder; a record that a logger thread appends to faster than a run is ingested
//! must not hold its runs back. Bad input: a file that stops half-way through the crossing (never
//! judged, reported after the timeout), a manifest edited into an invalid state (reported,
//! watching goes on), Ctrl-C (clean end, consistent outputs, no temporary files) and, with
//! the viewer, the streamed .rrd holding every run (and, for detected runs, every sample of
//! their record streamed live once) and a viewer that goes away.
//!
//! Nothing here depends on timing luck: the writer appends a chunk every 10 ms while a file
//! counts as complete only after 1.5 s without change (`--settle-ms`), and every wait for
//! the watch's output has a timeout of minutes.

use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use crate::support::TempDir;

const SETTLE_MS: &str = "1500";
const LONG: Duration = Duration::from_secs(300);

fn bundled() -> PathBuf {
    crate::support::root().join("recordings/cypress-bayou")
}

/// A campaign directory with the bundled manifest, models and profile, and an empty raw/.
fn empty_campaign(dir: &Path, manifest: &str) {
    std::fs::create_dir_all(dir.join("raw")).unwrap();
    std::fs::create_dir_all(dir.join("profile")).unwrap();
    for f in ["bridge.toml", "truck.toml", "profile/lane1.erd"] {
        std::fs::copy(bundled().join(f), dir.join(f)).unwrap();
    }
    std::fs::write(dir.join("campaign.toml"), manifest).unwrap();
}

/// Lines of the watch's stdout and stderr as they come.
struct Watcher {
    child: Child,
    lines: Receiver<(bool, String)>,
    stdout: Vec<String>,
    stderr: Vec<String>,
}

impl Watcher {
    fn start(campaign: &Path, out: &Path, extra: &[&str]) -> Watcher {
        Watcher::start_with(campaign, out, "3", extra)
    }

    /// [`Watcher::start`] with the timeout (`--timeout-s`) given.
    fn start_with(campaign: &Path, out: &Path, timeout_s: &str, extra: &[&str]) -> Watcher {
        let mut child = Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
            .arg("watch")
            .arg(campaign)
            .arg("--out")
            .arg(out)
            .args(["--settle-ms", SETTLE_MS, "--timeout-s", timeout_s])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start bridgebounds watch");
        let (tx, rx) = std::sync::mpsc::channel();
        let out = child.stdout.take().unwrap();
        let err = child.stderr.take().unwrap();
        let tx2 = tx.clone();
        std::thread::spawn(move || {
            for l in std::io::BufReader::new(out).lines().map_while(Result::ok) {
                let _ = tx.send((true, l));
            }
        });
        std::thread::spawn(move || {
            for l in std::io::BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx2.send((false, l));
            }
        });
        let mut w = Watcher {
            child,
            lines: rx,
            stdout: vec![],
            stderr: vec![],
        };
        w.wait_for(false, "watching with", LONG);
        w
    }

    /// Waits for a line of stdout (`out`) or stderr containing `what`; panics with the log
    /// after `timeout`.
    fn wait_for(&mut self, out: bool, what: &str, timeout: Duration) -> String {
        let t0 = Instant::now();
        let seen = |v: &Vec<String>| v.iter().find(|l| l.contains(what)).cloned();
        loop {
            if let Some(l) = seen(if out { &self.stdout } else { &self.stderr }) {
                return l;
            }
            let left = timeout.saturating_sub(t0.elapsed());
            match self.lines.recv_timeout(left.max(Duration::from_millis(1))) {
                Ok((true, l)) => self.stdout.push(l),
                Ok((false, l)) => self.stderr.push(l),
                Err(RecvTimeoutError::Timeout) if t0.elapsed() < timeout => {}
                Err(_) => panic!(
                    "no line with `{what}` within {timeout:?}\nstdout:\n{}\nstderr:\n{}",
                    self.stdout.join("\n"),
                    self.stderr.join("\n")
                ),
            }
        }
    }

    /// Everything printed so far (non-blocking).
    fn drain(&mut self) {
        while let Ok((o, l)) = self.lines.try_recv() {
            if o {
                self.stdout.push(l)
            } else {
                self.stderr.push(l)
            }
        }
    }

    fn verdict_lines(&mut self) -> Vec<String> {
        self.drain();
        self.stdout
            .iter()
            .filter(|l| l.starts_with("run "))
            .cloned()
            .collect()
    }

    /// Waits for the process to end (it ends by itself with --until-complete).
    fn finish(mut self) -> (i32, Vec<String>, Vec<String>) {
        let t0 = Instant::now();
        let code = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s.code().unwrap_or(-1);
            }
            assert!(t0.elapsed() < LONG, "watch did not end");
            std::thread::sleep(Duration::from_millis(50));
        };
        std::thread::sleep(Duration::from_millis(200));
        self.drain();
        (
            code,
            std::mem::take(&mut self.stdout),
            std::mem::take(&mut self.stderr),
        )
    }
}

impl Drop for Watcher {
    /// A test that fails leaves no watch running.
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Appends the files' bytes (whole lines) in about `chunks` pieces each, interleaved, one
/// piece every 10 ms; `upto` gives the range of each file's lines written (from, to).
fn write_chunked(files: &[(PathBuf, Vec<u8>)], chunks: usize, upto: &[(usize, usize)]) {
    let pieces: Vec<Vec<&[u8]>> = files
        .iter()
        .zip(upto)
        .map(|((_, bytes), &(from, to))| {
            let lines: Vec<&[u8]> = bytes.split_inclusive(|&b| b == b'\n').collect();
            let part = &lines[from..to.min(lines.len())];
            let per = part.len().div_ceil(chunks).max(1);
            part.chunks(per)
                .map(|c| {
                    let start = c[0].as_ptr() as usize - bytes.as_ptr() as usize;
                    let len: usize = c.iter().map(|l| l.len()).sum();
                    &bytes[start..start + len]
                })
                .collect()
        })
        .collect();
    let paths: Vec<&Path> = files.iter().map(|(p, _)| p.as_path()).collect();
    append_interleaved(&paths, &pieces);
}

/// Appends each file's pieces in turn (the first of each, then the second…), one round
/// every 10 ms.
fn append_interleaved(paths: &[&Path], pieces: &[Vec<&[u8]>]) {
    let most = pieces.iter().map(Vec::len).max().unwrap_or(0);
    for k in 0..most {
        for (path, p) in paths.iter().zip(pieces) {
            if let Some(chunk) = p.get(k) {
                let mut f = std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(path)
                    .unwrap();
                f.write_all(chunk).unwrap();
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn lines_of(bytes: &[u8]) -> usize {
    bytes.split_inclusive(|&b| b == b'\n').count()
}

/// (run, verdict) of a check.json.
fn verdicts(check_json: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(check_json).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["run"].as_str().unwrap().to_string(),
                r["verdict"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// `bridgebounds run` on a finished campaign folder: its verdicts.
fn run_verdicts(campaign: &Path, out: &Path) -> Vec<(String, String)> {
    let o = Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .arg("run")
        .arg(campaign)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    verdicts(&out.join("check.json"))
}

/// No hidden temporary file or directory (`.NAME.tmp-…`) left in `dir`.
fn no_temporaries(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp-"), "temporary left behind: {name}");
    }
}

fn raw(name: &str) -> Vec<u8> {
    std::fs::read(bundled().join("raw").join(name)).unwrap()
}

/// The verdict in a line `run ID: VERDICT…`.
/// `run` on the finished folder `campaign` (into `ref_dir`): its verdicts, which must be the
/// bundled campaign's (run 1 passes, run 2 fails: `why` says why they are), and the watch's
/// verdict lines `got` equal to them.
fn judged_as_run(
    got: &[(String, String)],
    campaign: &Path,
    ref_dir: &Path,
    stderr: &[String],
    why: &str,
) -> Vec<(String, String)> {
    let reference = run_verdicts(campaign, ref_dir);
    let bundled: Vec<(String, String)> = vec![
        ("run1".into(), "pass".into()),
        ("run2".into(), "fail".into()),
    ];
    assert_eq!(reference, bundled, "{why}");
    assert_eq!(got, reference, "{}", stderr.join("\n"));
    reference
}

/// The (run, verdict) of every verdict line of a watch's standard output, in order.
fn verdict_lines_of(stdout: &[String]) -> Vec<(String, String)> {
    stdout
        .iter()
        .filter(|l| l.starts_with("run "))
        .map(|l| verdict_of(l))
        .collect()
}

fn verdict_of(line: &str) -> (String, String) {
    let rest = line.strip_prefix("run ").unwrap();
    let (id, tail) = rest.split_once(": ").unwrap();
    let v = tail
        .split(|c| c == ':' || c == '(')
        .next()
        .unwrap()
        .trim()
        .to_lowercase();
    (id.to_string(), v)
}

#[test]
fn runs_written_chunk_by_chunk_are_judged_once_in_order_as_run_judges_them() {
    let t = TempDir::new("chunks");
    let c = t.join("campaign");
    let manifest = std::fs::read_to_string(bundled().join("campaign.toml")).unwrap();
    empty_campaign(&c, &manifest);
    let reference = run_verdicts(&bundled(), &t.join("ref"));
    assert_eq!(reference.len(), 2);
    #[allow(unused_mut)]
    let mut extra: Vec<String> = vec!["--until-complete".into()];
    #[cfg(feature = "viz")]
    extra.extend([
        "--rrd".to_string(),
        t.join("live.rrd").display().to_string(),
    ]);
    let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
    let out = t.join("out");
    let mut w = Watcher::start(&c, &out, &extra);

    // Run 1, both files chunk by chunk.
    let run1 = [
        (
            c.join("raw/run1_deflection.dat"),
            raw("run1_deflection.dat"),
        ),
        (c.join("raw/run1_strain.csv"), raw("run1_strain.csv")),
    ];
    let all1: Vec<(usize, usize)> = run1.iter().map(|(_, b)| (0, lines_of(b))).collect();
    write_chunked(&run1, 25, &all1);
    w.wait_for(true, "run run1:", LONG);

    // Run 2: the strain file whole, the deflection file stopped a third of the way, before
    // the truck has left the bridge: never judged, reported after the timeout.
    let run2 = [
        (
            c.join("raw/run2_deflection.dat"),
            raw("run2_deflection.dat"),
        ),
        (c.join("raw/run2_strain.csv"), raw("run2_strain.csv")),
    ];
    let n_defl = lines_of(&run2[0].1);
    let third = 4 + (n_defl - 4) / 3;
    write_chunked(&run2, 20, &[(0, third), (0, lines_of(&run2[1].1))]);
    let stalled = w.wait_for(false, "run run2 not judged yet", LONG);
    assert!(stalled.contains("before the crossing"), "{stalled}");
    assert!(stalled.contains("run2_deflection.dat"), "{stalled}");
    assert_eq!(w.verdict_lines().len(), 1, "half a run was judged");

    // A manifest being written again (empty for a moment): not reported.
    std::fs::write(c.join("campaign.toml"), "").unwrap();
    std::thread::sleep(Duration::from_millis(700));
    std::fs::write(c.join("campaign.toml"), &manifest).unwrap();
    // A manifest edited into an invalid state: reported, the watch goes on.
    std::fs::write(c.join("campaign.toml"), "[campaign\nname = \n").unwrap();
    let bad = w.wait_for(false, "watch: manifest:", LONG);
    assert!(bad.contains("campaign.toml"), "{bad}");
    std::fs::write(c.join("campaign.toml"), &manifest).unwrap();

    // The rest of run 2's deflection file.
    write_chunked(&run2[..1], 20, &[(third, n_defl)]);
    let (code, stdout, stderr) = {
        w.wait_for(true, "run run2:", LONG);
        w.finish()
    };
    let lines: Vec<&String> = stdout.iter().filter(|l| l.starts_with("run ")).collect();
    assert_eq!(
        lines.len(),
        2,
        "each run judged once:\n{}",
        stdout.join("\n")
    );
    let got: Vec<(String, String)> = lines.iter().map(|l| verdict_of(l)).collect();
    assert_eq!(
        got, reference,
        "verdict lines as `run` judges the finished folder"
    );
    assert_eq!(
        verdicts(&out.join("check.json")),
        reference,
        "check.json as `run`'s"
    );
    assert_eq!(code, 1, "run2 fails by design\n{}", stderr.join("\n"));
    let manifest_lines: Vec<&String> = stderr
        .iter()
        .filter(|l| l.contains("watch: manifest:"))
        .collect();
    assert_eq!(
        manifest_lines.len(),
        1,
        "only the invalid edit: {manifest_lines:?}"
    );
    same_outputs_as_run(&out, &t.join("ref"));
    no_temporaries(&t.0);
    no_temporaries(&out);
    #[cfg(feature = "viz")]
    rrd_holds_every_run(&t.join("live.rrd"), &["run1", "run2"]);
}

/// The .rrd read back with Rerun's own reader (skipped without rerun-sdk, like the export's
/// read-back test): every run in `runs` with its series, bounds and verdicts, and its live
/// samples (`args` as `tests/python/test_watch_rrd.py` takes them after the runs).
#[cfg(feature = "viz")]
fn rrd_holds_every_run(rrd: &Path, runs: &[&str]) {
    rrd_check(rrd, runs, &[]);
}

#[cfg(feature = "viz")]
fn rrd_check(rrd: &Path, runs: &[&str], args: &[String]) {
    assert!(rrd.is_file(), "the streamed .rrd is written");
    let py = std::env::var("BRIDGEBOUNDS_RERUN_PYTHON").unwrap_or_else(|_| "python3".into());
    let has = Command::new(&py)
        .args(["-c", "import rerun.experimental"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !has {
        let msg = "SKIP watch .rrd read-back: no Python with rerun-sdk[datafusion]==0.36.3 (set BRIDGEBOUNDS_RERUN_PYTHON)";
        if std::env::var("BRIDGEBOUNDS_REQUIRE_RERUN").is_ok_and(|v| v == "1") {
            panic!("{msg}");
        }
        eprintln!("{msg}");
        return;
    }
    let o = Command::new(&py)
        .arg(crate::support::root().join("tests/python/test_watch_rrd.py"))
        .arg(rrd)
        .args(runs)
        .args(args)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        o.status.success() && text.contains("all checks passed"),
        "{text}"
    );
}

/// The bundled campaign's manifest with its runs replaced by one `[[record]] day` of two
/// files (deflection TOA5, strain CSV, both loggers' seven channels) and the bundled run 1
/// and run 2 cut from it by windows: run 1 from 0 s to `run1_end` (entry time recorded),
/// run 2 over `run2` (times after the record's start, `"900 s"`).
fn day_record_manifest(run1_end: &str, run2: (&str, &str)) -> String {
    let text = std::fs::read_to_string(bundled().join("campaign.toml")).unwrap();
    let head = &text[..text.find("[[run]]").unwrap()];
    let tail = &text[text.find("[[road_profile]]").unwrap()..];
    let cols = (1..=7)
        .map(|i| format!("\"G{i}-D\" = \"Defl({i})\"\n"))
        .collect::<String>();
    let (run2_start, run2_end) = run2;
    let record = format!(
        r#"[[record]]
id = "day"
start = "2026-05-03T10:15:00-05:00"
[[record.file]]
path = "raw/day_deflection.dat"
format = "toa5"
ignore_columns = ["BattV"]
[record.file.columns]
{cols}[[record.file]]
path = "raw/day_strain.csv"
format = "csv-wide"
time_format = "relative-s"
ignore_columns = ["temp_C"]

[[run]]
id = "run1"
lane = "lane1"
direction = "increasing-x"
speed = "17.88 m/s"
record = "day"
window = ["0 s", "{run1_end}"]
entry_time = "3.678 s"

[[run]]
id = "run2"
lane = "lane1"
direction = "increasing-x"
speed = "17.88 m/s"
record = "day"
window = ["{run2_start}", "{run2_end}"]

"#
    );
    format!("{head}{record}{tail}")
}

/// The bundled campaign as one continuous record: both loggers append to one file each
/// all day (run 1's rows, then run 2's 900 s later), the runs cut by windows.
fn record_campaign(dir: &Path) -> (String, Vec<(PathBuf, Vec<u8>)>, [usize; 2]) {
    // Deflection (TOA5, absolute times): run 1's header and rows, then run 2's rows.
    let d1 = raw("run1_deflection.dat");
    let d2 = raw("run2_deflection.dat");
    let d2_rows: Vec<&[u8]> = d2.split_inclusive(|&b| b == b'\n').skip(4).collect();
    let mut defl = d1.clone();
    let d1_lines = lines_of(&d1);
    d2_rows.iter().for_each(|l| defl.extend_from_slice(l));
    // Strain (CSV, seconds after the record's start): run 2's rows shifted by 900 s.
    let s1 = raw("run1_strain.csv");
    let s2 = String::from_utf8(raw("run2_strain.csv")).unwrap();
    let mut strain = s1.clone();
    let s1_lines = lines_of(&s1);
    let mut last2 = 0.0f64;
    for l in s2.lines().skip(1) {
        let (t, rest) = l.split_once(',').unwrap();
        let t: f64 = t.parse::<f64>().unwrap() + 900.0;
        last2 = t;
        strain.extend_from_slice(format!("{t:.2},{rest}\n").as_bytes());
    }
    let last1 = String::from_utf8_lossy(&s1)
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse::<f64>()
        .unwrap();
    // The deflection logger's last rows: 10:15:09.77 and 10:30:10.37.
    let end1 = last1.min(9.77);
    let end2 = last2.min(910.37);
    let manifest = day_record_manifest(&format!("{end1} s"), ("900 s", &format!("{end2} s")));
    empty_campaign(dir, &manifest);
    (
        manifest,
        vec![
            (dir.join("raw/day_deflection.dat"), defl),
            (dir.join("raw/day_strain.csv"), strain),
        ],
        [d1_lines, s1_lines],
    )
}

#[test]
fn a_continuous_record_growing_by_appends_is_cut_into_its_runs_as_they_end() {
    let t = TempDir::new("record");
    let c = t.join("campaign");
    let (_, files, run1_lines) = record_campaign(&c);
    let out = t.join("out");
    let mut w = Watcher::start(&c, &out, &["--until-complete"]);
    // Run 1's rows: judged while the record goes on (run 2 not written yet).
    write_chunked(&files, 25, &[(0, run1_lines[0]), (0, run1_lines[1])]);
    w.wait_for(true, "run run1:", LONG);
    assert_eq!(w.verdict_lines().len(), 1);
    // Run 2's rows appended to the same files.
    let n: Vec<usize> = files.iter().map(|(_, b)| lines_of(b)).collect();
    write_chunked(&files, 25, &[(run1_lines[0], n[0]), (run1_lines[1], n[1])]);
    w.wait_for(true, "run run2:", LONG);
    let (code, stdout, stderr) = w.finish();
    let got = verdict_lines_of(&stdout);
    judged_as_run(&got, &c, &t.join("ref"), &stderr, "the bundled verdicts");
    same_outputs_as_run(&out, &t.join("ref"));
    assert_eq!(code, 1);
    no_temporaries(&t.0);
}

/// The watch's outputs hold what `run`'s on the finished folder hold: the same check
/// (every run's verdict, reasons, fits and the campaign fit; only the bounds file's path
/// differs), the same runs in the bounds file, the same JUnit test cases.
fn same_outputs_as_run(watch_out: &Path, run_out: &Path) {
    let check = |dir: &Path| {
        let text = std::fs::read_to_string(dir.join("check.json")).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v.as_object_mut().unwrap().remove("file");
        v
    };
    let (w, r) = (check(watch_out), check(run_out));
    assert_eq!(w["verdict"], r["verdict"]);
    assert_eq!(w["runs"], r["runs"], "the runs' checks as `run`'s");
    assert_eq!(w, r, "check.json as `run`'s (but the bounds file's path)");
    let ids = |dir: &Path| {
        let b = bridgebounds::store::CampaignReader::open(&dir.join("campaign.bounds.mcap"));
        let ids: Vec<String> = b.unwrap().runs().iter().map(|r| r.id.clone()).collect();
        ids
    };
    assert_eq!(ids(watch_out), ids(run_out));
    let cases = |dir: &Path| {
        let x = std::fs::read_to_string(dir.join("check.junit.xml")).unwrap();
        x.matches("<testcase").count()
    };
    assert_eq!(cases(watch_out), cases(run_out));
    assert!(watch_out.join("report.html").is_file());
}

/// Seconds since 1990-01-01 on the logger's clock of a TOA5 time `"2026-05-03 HH:MM:SS.ss"`,
/// and its nanoseconds.
fn campbell_time(stamp: &str) -> (u32, u32) {
    let t = stamp.trim_matches('"');
    assert!(t.starts_with("2026-05-03 "), "{t}");
    let hms: Vec<&str> = t[11..].split(':').collect();
    let (h, m): (u32, u32) = (hms[0].parse().unwrap(), hms[1].parse().unwrap());
    let (s, cs) = hms[2].split_once('.').unwrap();
    let (s, cs): (u32, u32) = (s.parse().unwrap(), cs.parse().unwrap());
    // 2026-05-03T00:00:00 is 1 777 766 400 s after 1970; the Campbell epoch 631 152 000.
    let midnight = 1_777_766_400u32 - 631_152_000;
    (midnight + h * 3600 + m * 60 + s, cs * 10_000_000)
}

/// A TOA5 file's rows as TOB1 records (SECONDS, NANOSECONDS, RECORD, the seven deflections
/// as IEEE8, so the values are the ones the text gives, and BattV as IEEE4): the file's
/// header and its records.
fn toa5_as_tob1(toa5: &[u8]) -> (Vec<u8>, Vec<Vec<u8>>) {
    let mut head = Vec::new();
    head.extend_from_slice(b"\"TOB1\",\"CypressBayou\",\"CR6\",\"7319\",\"CR6.Std.12.01\",\"CPU:bridge_test.CR6\",\"28815\",\"Defl100Hz\"\r\n");
    let defl: Vec<String> = (1..=7).map(|i| format!("\"Defl({i})\"")).collect();
    head.extend(
        format!(
            "\"SECONDS\",\"NANOSECONDS\",\"RECORD\",{},\"BattV\"\r\n",
            defl.join(",")
        )
        .bytes(),
    );
    head.extend(
        format!(
            "\"SECONDS\",\"NANOSECONDS\",\"RN\",{}\"Volts\"\r\n",
            "\"V\",".repeat(7)
        )
        .bytes(),
    );
    head.extend(format!("\"\",\"\",\"\",{}\"Smp\"\r\n", "\"Smp\",".repeat(7)).bytes());
    head.extend(
        format!(
            "\"ULONG\",\"ULONG\",\"ULONG\",{}\"IEEE4\"\r\n",
            "\"IEEE8\",".repeat(7)
        )
        .bytes(),
    );
    let text = String::from_utf8(toa5.to_vec()).unwrap();
    let records = text
        .lines()
        .skip(4)
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            assert_eq!(cells.len(), 10, "{l}");
            let (s, ns) = campbell_time(cells[0]);
            let mut r = Vec::with_capacity(72);
            r.extend_from_slice(&s.to_le_bytes());
            r.extend_from_slice(&ns.to_le_bytes());
            r.extend_from_slice(&cells[1].parse::<u32>().unwrap().to_le_bytes());
            for c in &cells[2..9] {
                r.extend_from_slice(&c.parse::<f64>().unwrap().to_le_bytes());
            }
            r.extend_from_slice(&cells[9].parse::<f32>().unwrap().to_le_bytes());
            r
        })
        .collect();
    (head, records)
}

#[test]
fn a_tob1_record_growing_by_appends_cut_mid_record_is_judged_as_the_finished_file() {
    let t = TempDir::new("tob1-record");
    let c = t.join("campaign");
    let (manifest, files, run1_lines) = record_campaign(&c);
    // The deflection logger writes TOB1: the same rows as binary records.
    let manifest = manifest.replace(
        "path = \"raw/day_deflection.dat\"\nformat = \"toa5\"",
        "path = \"raw/day_deflection.tob\"\nformat = \"tob1\"",
    );
    assert!(manifest.contains("format = \"tob1\""));
    std::fs::write(c.join("campaign.toml"), &manifest).unwrap();
    let (head, records) = toa5_as_tob1(&files[0].1);
    let run1_records = run1_lines[0] - 4;
    let tob: Vec<u8> = head
        .iter()
        .copied()
        .chain(records.iter().flatten().copied())
        .collect();
    let run1_end = head.len() + run1_records * records[0].len();
    let tob_path = c.join("raw/day_deflection.tob");
    let strain = &files[1];
    // Pieces of 997 bytes (records are 72): nearly every write ends inside a record; run 1's
    // last piece brings the first of run 2's records (the logger runs on).
    let cut = |from: usize, to: usize| -> Vec<&[u8]> { tob[from..to].chunks(997).collect() };
    let lines = |from: usize, to: usize| -> Vec<&[u8]> {
        let all: Vec<&[u8]> = strain.1.split_inclusive(|&b| b == b'\n').collect();
        all[from..to]
            .chunks(20)
            .map(|c| {
                let start = c[0].as_ptr() as usize - strain.1.as_ptr() as usize;
                &strain.1[start..start + c.iter().map(|l| l.len()).sum::<usize>()]
            })
            .collect()
    };
    let out = t.join("out");
    let mut w = Watcher::start(&c, &out, &["--until-complete"]);
    let paths = [tob_path.as_path(), strain.0.as_path()];
    append_interleaved(&paths, &[cut(0, run1_end + 500), lines(0, run1_lines[1])]);
    w.wait_for(true, "run run1:", LONG);
    assert_eq!(w.verdict_lines().len(), 1);
    let n = lines_of(&strain.1);
    append_interleaved(
        &paths,
        &[cut(run1_end + 500, tob.len()), lines(run1_lines[1], n)],
    );
    w.wait_for(true, "run run2:", LONG);
    let (code, stdout, stderr) = w.finish();
    let got = verdict_lines_of(&stdout);
    judged_as_run(
        &got,
        &c,
        &t.join("ref"),
        &stderr,
        "the TOB1 records hold the TOA5 rows' values",
    );
    same_outputs_as_run(&out, &t.join("ref"));
    assert_eq!(code, 1);
    no_temporaries(&t.0);
    no_temporaries(&out);
}

/// Seconds of record between the two crossings of [`growing_day`].
const GROWING_GAP_S: u64 = 30;

/// A row's time as TOA5 writes it: `"2026-05-03 HH:MM:SS.ss"`, `cs` centiseconds after
/// 10:15:00.
fn toa5_stamp(cs: u64) -> String {
    let t = 15 * 60 * 100 + cs;
    let (h, m, c) = (10 + t / 360_000, (t / 6000) % 60, t % 6000);
    format!("\"2026-05-03 {h:02}:{m:02}:{:02}.{:02}\"", c / 100, c % 100)
}

/// The values of each row of a bundled file by centisecond of its run: the deflection
/// file's cells after TIMESTAMP and RECORD, the strain file's after the time.
fn rows_by_cs(name: &str) -> BTreeMap<u64, String> {
    let text = String::from_utf8(raw(name)).unwrap();
    let toa5 = name.ends_with(".dat");
    text.lines()
        .skip(if toa5 { 4 } else { 1 })
        .map(|l| {
            let (t, rest) = l.split_once(',').unwrap();
            let secs: f64 = if toa5 {
                t[18..t.len() - 1].parse().unwrap()
            } else {
                t.parse().unwrap()
            };
            let rest = if toa5 {
                rest.split_once(',').unwrap().1
            } else {
                rest
            };
            ((secs * 100.0).round() as u64, rest.to_string())
        })
        .collect()
}

/// A day logged at 100 Hz into one record of two files, row by row: the bundled run 1 at
/// 0 s, the logger at rest, run 2 at [`GROWING_GAP_S`], then at rest for as long as asked.
struct GrowingDay {
    runs: [[BTreeMap<u64, String>; 2]; 2],
}

impl GrowingDay {
    fn new() -> GrowingDay {
        let files = |r: &str| {
            [
                rows_by_cs(&format!("{r}_deflection.dat")),
                rows_by_cs(&format!("{r}_strain.csv")),
            ]
        };
        GrowingDay {
            runs: [files("run1"), files("run2")],
        }
    }

    /// The last centisecond of a run's rows in file `f` (0 deflection, 1 strain).
    fn end_cs(&self, run: usize, f: usize) -> u64 {
        let offset = run as u64 * GROWING_GAP_S * 100;
        offset + *self.runs[run][f].keys().last().unwrap()
    }

    /// The rows of both files at centisecond `cs` of the record (a file whose run has no row
    /// there is at rest: run 1's first 3 s, repeated).
    fn rows(&self, cs: u64) -> [String; 2] {
        let gap = GROWING_GAP_S * 100;
        let cell = |f: usize| {
            let run2 = cs.checked_sub(gap).and_then(|k| self.runs[1][f].get(&k));
            run2.or_else(|| self.runs[0][f].get(&cs).filter(|_| cs < gap))
                .unwrap_or_else(|| &self.runs[0][f][&(cs % 300)])
                .clone()
        };
        [
            format!("{},{},{}\r\n", toa5_stamp(cs), 10_000 + cs, cell(0)),
            format!("{}.{:02},{}\n", cs / 100, cs % 100, cell(1)),
        ]
    }
}

/// The manifest of the growing day: its record and its two runs cut by windows.
fn growing_day_campaign(dir: &Path, day: &GrowingDay) -> [PathBuf; 2] {
    let end = |run: usize| {
        let cs = day.end_cs(run, 0).min(day.end_cs(run, 1));
        format!("{}.{:02}", cs / 100, cs % 100)
    };
    let run2_start = format!("{GROWING_GAP_S} s");
    let manifest = day_record_manifest(
        &format!("{} s", end(0)),
        (&run2_start, &format!("{} s", end(1))),
    );
    empty_campaign(dir, &manifest);
    let paths = [
        dir.join("raw/day_deflection.dat"),
        dir.join("raw/day_strain.csv"),
    ];
    let d = String::from_utf8(raw("run1_deflection.dat")).unwrap();
    let d_head: String = d.lines().take(4).map(|l| format!("{l}\r\n")).collect();
    let s_head = format!(
        "{}\n",
        String::from_utf8(raw("run1_strain.csv"))
            .unwrap()
            .lines()
            .next()
            .unwrap()
    );
    std::fs::write(&paths[0], d_head).unwrap();
    std::fs::write(&paths[1], s_head).unwrap();
    paths
}

/// A logger appending to the day's two files faster than a run is ingested (10 rows of
/// each, 0.1 s of record, every 10 ms: real time ×10) until `stop`; gives the rows written.
fn log_until(
    paths: [PathBuf; 2],
    day: GrowingDay,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let mut files: Vec<std::fs::File> = paths
            .iter()
            .map(|p| std::fs::OpenOptions::new().append(true).open(p).unwrap())
            .collect();
        let mut cs = 0;
        let t0 = Instant::now();
        while !stop.load(std::sync::atomic::Ordering::SeqCst) && t0.elapsed() < LONG {
            let mut chunk = [String::new(), String::new()];
            for _ in 0..10 {
                let rows = day.rows(cs);
                chunk[0].push_str(&rows[0]);
                chunk[1].push_str(&rows[1]);
                cs += 1;
            }
            for (f, c) in files.iter_mut().zip(&chunk) {
                f.write_all(c.as_bytes()).unwrap();
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        cs
    })
}

#[test]
fn a_record_growing_faster_than_an_ingest_never_holds_a_run_back() {
    let t = TempDir::new("growing");
    let c = t.join("campaign");
    let day = GrowingDay::new();
    let paths = growing_day_campaign(&c, &day);
    let run2_end = day.end_cs(1, 0).max(day.end_cs(1, 1));
    let out = t.join("out");
    let mut w = Watcher::start(&c, &out, &["--until-complete", "-v"]);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let logger = log_until(paths.clone(), day, stop.clone());
    // Both runs are judged while the logger goes on appending (it stops only after).
    w.wait_for(true, "run run1:", LONG);
    w.wait_for(true, "run run2:", LONG);
    let sizes: Vec<u64> = paths
        .iter()
        .map(|p| std::fs::metadata(p).unwrap().len())
        .collect();
    std::thread::sleep(Duration::from_millis(100));
    let grew = paths
        .iter()
        .zip(&sizes)
        .all(|(p, &n)| std::fs::metadata(p).unwrap().len() > n);
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let rows = logger.join().unwrap();
    assert!(grew, "the record was still growing when run 2 was judged");
    assert!(
        rows > run2_end,
        "{rows} rows: the logger went on past run 2"
    );
    let (code, stdout, stderr) = w.finish();
    let got = verdict_lines_of(&stdout);
    // `run` on the finished folder: the same verdicts, each run judged once, in order.
    let reference = judged_as_run(&got, &c, &t.join("ref"), &stderr, "the bundled verdicts");
    assert_eq!(verdicts(&out.join("check.json")), reference);
    assert!(
        !stderr.iter().any(|l| l.contains("changed while it was")),
        "no run waited for a look at which the record did not grow:\n{}",
        stderr.join("\n")
    );
    assert_eq!(code, 1);
    no_temporaries(&t.0);
    no_temporaries(&out);
}

#[test]
fn ctrl_c_ends_the_watch_with_consistent_outputs_and_no_temporaries() {
    let t = TempDir::new("sigint");
    let c = t.join("campaign");
    let manifest = std::fs::read_to_string(bundled().join("campaign.toml")).unwrap();
    empty_campaign(&c, &manifest);
    for f in ["run1_deflection.dat", "run1_strain.csv"] {
        std::fs::write(c.join("raw").join(f), raw(f)).unwrap();
    }
    let out = t.join("out");
    let mut w = Watcher::start(&c, &out, &[]);
    w.wait_for(true, "run run1: PASS", LONG);
    w.wait_for(false, "holds 1 run(s)", LONG);
    let pid = w.child.id().to_string();
    let k = Command::new("kill").args(["-INT", &pid]).status().unwrap();
    assert!(k.success());
    let (code, _, stderr) = w.finish();
    assert_eq!(code, 0, "run1 passes: {}", stderr.join("\n"));
    assert!(
        stderr
            .iter()
            .any(|l| l.contains("watch: stopped") && l.contains("not judged: run2")),
        "{}",
        stderr.join("\n")
    );
    // The outputs hold run 1 consistently: the check and the bounds file agree.
    assert_eq!(
        verdicts(&out.join("check.json")),
        vec![("run1".to_string(), "pass".to_string())]
    );
    let r = bridgebounds::store::CampaignReader::open(&out.join("campaign.bounds.mcap")).unwrap();
    let ids: Vec<&str> = r.runs().iter().map(|r| r.id.as_str()).collect();
    assert_eq!(ids, ["run1"]);
    no_temporaries(&t.0);
    no_temporaries(&out);
    // An existing output directory needs --force.
    let o = Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .arg("watch")
        .arg(&c)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--force")
            || String::from_utf8_lossy(&o.stderr).contains("exists")
    );
}

/// A viewer that goes away: the watch says the stream was lost and goes on judging and
/// writing. The "viewer" is a TCP listener that takes whatever is sent.
#[cfg(feature = "viz")]
#[test]
fn a_viewer_that_goes_away_does_not_stop_the_judging() {
    use std::io::Read;
    let t = TempDir::new("viewer");
    let c = t.join("campaign");
    let manifest = std::fs::read_to_string(bundled().join("campaign.toml")).unwrap();
    empty_campaign(&c, &manifest);
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop2 = stop.clone();
    listener.set_nonblocking(true).unwrap();
    let viewer = std::thread::spawn(move || {
        let mut conns = Vec::new();
        while !stop2.load(std::sync::atomic::Ordering::SeqCst) {
            if let Ok((s, _)) = listener.accept() {
                s.set_nonblocking(true).unwrap();
                conns.push(s);
            }
            let mut buf = [0u8; 65536];
            for s in conns.iter_mut() {
                let _ = s.read(&mut buf);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        // Dropping the listener and the connections: the viewer is gone.
    });
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let out = t.join("out");
    let mut w = Watcher::start(&c, &out, &["--until-complete", "--connect", &url]);
    for f in ["run1_deflection.dat", "run1_strain.csv"] {
        std::fs::write(c.join("raw").join(f), raw(f)).unwrap();
    }
    w.wait_for(true, "run run1:", LONG);
    w.wait_for(false, "holds 1 run(s)", LONG);
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    viewer.join().unwrap();
    for f in ["run2_deflection.dat", "run2_strain.csv"] {
        std::fs::write(c.join("raw").join(f), raw(f)).unwrap();
    }
    w.wait_for(true, "run run2:", LONG);
    let lost = w.wait_for(false, "was lost", LONG);
    assert!(lost.contains(&url), "{lost}");
    let (code, _, stderr) = w.finish();
    assert_eq!(code, 1, "{}", stderr.join("\n"));
    assert_eq!(
        verdicts(&out.join("check.json")).len(),
        2,
        "outputs still written"
    );
}

/// Seconds between the crossings of the detected day.
const DAY_STEP_S: u64 = 120;

/// Seconds of the detected day at rest before its first crossing: the detection's window
/// is fixed by the logger's rate once 5 001 intervals are in (50 s at 100 Hz), so every
/// crossing after is taken while the record grows.
const DAY_REST_S: u64 = 60;

/// A day of four crossings (the bundled run 1, run 2, run 1, run 2, one every 120 s after
/// [`DAY_REST_S`] at rest, then 3 s at rest) in one record that the manifest does not cut:
/// `[record.detect]` finds them on G1-D. Gives the manifest and, per crossing, the rows of
/// each of the two files (the first piece starts with the headers and the rest).
fn detected_day(dir: &Path) -> (String, Vec<[Vec<u8>; 2]>) {
    let text = std::fs::read_to_string(bundled().join("campaign.toml")).unwrap();
    let head = &text[..text.find("[[run]]").unwrap()];
    let tail = &text[text.find("[[road_profile]]").unwrap()..];
    let mut pieces = Vec::new();
    // The logger at rest: run 1's first 3 s, repeated, RECORD counting up to the first
    // crossing's 10 000.
    let rest = [
        rows_by_cs("run1_deflection.dat"),
        rows_by_cs("run1_strain.csv"),
    ];
    let rest_rows = DAY_REST_S * 100;
    let mut at_rest = [String::new(), String::new()];
    for cs in 0..rest_rows {
        let rec = 10_000 - rest_rows + cs;
        let [d, s] = [&rest[0][&(cs % 300)], &rest[1][&(cs % 300)]];
        at_rest[0].push_str(&format!("{},{rec},{d}\r\n", toa5_stamp(cs)));
        at_rest[1].push_str(&format!("{}.{:02},{s}\n", cs / 100, cs % 100));
    }
    // Four crossings, then 3 s of the logger running on at rest (run 1's approach).
    for k in 0..5u64 {
        let src = if k % 2 == 0 { "run1" } else { "run2" };
        let upto = if k == 4 { 3.0 } else { f64::INFINITY };
        let defl = String::from_utf8(raw(&format!("{src}_deflection.dat"))).unwrap();
        let mut d = String::new();
        for (i, l) in defl.lines().enumerate() {
            if i < 4 {
                if k == 0 {
                    d.push_str(l);
                    d.push_str("\r\n");
                    if i == 3 {
                        d.push_str(&at_rest[0]);
                    }
                }
                continue;
            }
            // "2026-05-03 10:MM:SS.ss",RECORD,... → the crossing's minute of the day.
            let (stamp, rest) = l.split_once(',').unwrap();
            let (_, rest) = rest.split_once(',').unwrap();
            let secs: f64 = stamp[18..stamp.len() - 1].parse().unwrap();
            if secs >= upto {
                break;
            }
            let t = 15.0 * 60.0 + (DAY_REST_S + k * DAY_STEP_S) as f64 + secs;
            let (m, s) = ((t / 60.0).floor(), t - 60.0 * (t / 60.0).floor());
            let rec = 10_000 + k * 1_000 + (i as u64 - 4);
            d.push_str(&format!(
                "\"2026-05-03 10:{m:02}:{s:05.2}\",{rec},{rest}\r\n"
            ));
        }
        let strain = String::from_utf8(raw(&format!("{src}_strain.csv"))).unwrap();
        let mut s = String::new();
        for l in strain.lines().skip(1) {
            let (t, rest) = l.split_once(',').unwrap();
            if t.parse::<f64>().unwrap() >= upto {
                break;
            }
            let t: f64 = t.parse::<f64>().unwrap() + (DAY_REST_S + k * DAY_STEP_S) as f64;
            s.push_str(&format!("{t:.2},{rest}\n"));
        }
        if k == 0 {
            s.insert_str(0, &at_rest[1]);
            s.insert_str(0, &format!("{}\n", strain.lines().next().unwrap()));
        }
        pieces.push([d.into_bytes(), s.into_bytes()]);
    }
    let cols = (1..=7)
        .map(|i| format!("\"G{i}-D\" = \"Defl({i})\"\n"))
        .collect::<String>();
    let record = format!(
        r#"[[record]]
id = "day"
start = "2026-05-03T10:15:00-05:00"
[[record.file]]
path = "raw/day_deflection.dat"
format = "toa5"
ignore_columns = ["BattV"]
[record.file.columns]
{cols}[[record.file]]
path = "raw/day_strain.csv"
format = "csv-wide"
time_format = "relative-s"
ignore_columns = ["temp_C"]
[record.detect]
channel = "G1-D"
threshold = 0.5
pre_s = 5.5
post_s = 1.8
baseline_s = 4
lane = "lane1"
direction = "increasing-x"
speed = "17.88 m/s"
plan = [{{ id = "first", description = "the first crossing of the plan" }}]

"#
    );
    let manifest = format!("{head}{record}{tail}");
    empty_campaign(dir, &manifest);
    (manifest, pieces)
}

/// Appends crossing `k`'s rows to the day's two files in 40 chunks, one every 60 ms (the
/// files never rest for the settle time while the day goes on).
fn append_crossing(dir: &Path, pieces: &[[Vec<u8>; 2]], k: usize) {
    append_pieces(
        dir,
        ["raw/day_deflection.dat", "raw/day_strain.csv"],
        &pieces[k],
    );
}

/// Appends `pieces` to `files` in 40 chunks, one every 60 ms.
fn append_pieces(dir: &Path, files: [&str; 2], pieces: &[Vec<u8>; 2]) {
    let lines: Vec<Vec<&[u8]>> = pieces
        .iter()
        .map(|b| b.split_inclusive(|&c| c == b'\n').collect())
        .collect();
    const CHUNKS: usize = 40;
    for c in 0..CHUNKS {
        for (f, l) in files.iter().zip(&lines) {
            let per = l.len().div_ceil(CHUNKS);
            let part = l.iter().skip(c * per).take(per);
            let mut out = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(dir.join(f))
                .unwrap();
            for line in part {
                out.write_all(line).unwrap();
            }
        }
        std::thread::sleep(Duration::from_millis(60));
    }
}

/// The detected day's four crossings judged once, in order, with the verdicts `run` gives
/// on the finished folder, in the verdict lines, the outputs' check and the exit code; gives
/// the runs' ids.
fn day_judged_as_run(
    campaign: &Path,
    ref_dir: &Path,
    out: &Path,
    (code, stdout, stderr): (i32, &[String], &[String]),
) -> Vec<String> {
    let got = verdict_lines_of(stdout);
    let ids: Vec<String> = got.iter().map(|(id, _)| id.clone()).collect();
    assert_eq!(
        ids,
        ["first", "day-2", "day-3", "day-4"],
        "{}",
        stderr.join("\n")
    );
    let reference = run_verdicts(campaign, ref_dir);
    assert_eq!(got, reference, "{}", stderr.join("\n"));
    assert_eq!(verdicts(&out.join("check.json")), reference);
    let fails = reference.iter().filter(|(_, v)| v == "fail").count();
    assert_eq!(code, if fails > 0 { 1 } else { 0 });
    ids
}

#[test]
fn crossings_detected_in_a_growing_record_are_judged_once_in_order_as_run_judges_them() {
    let t = TempDir::new("detected");
    let c = t.join("campaign");
    let (_, pieces) = detected_day(&c);
    let out = t.join("out");
    #[allow(unused_mut)]
    let mut extra: Vec<String> = vec!["--until-complete".into()];
    #[cfg(feature = "viz")]
    extra.extend([
        "--rrd".to_string(),
        t.join("live.rrd").display().to_string(),
    ]);
    let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
    // A long timeout: the record is taken as finished only at the end (it settles).
    let mut w = Watcher::start_with(&c, &out, "600", &extra);
    append_crossing(&c, &pieces, 0);
    append_crossing(&c, &pieces, 1);
    // Mid-day the deflection file is replaced (a copy renamed over it, as a sync tool
    // does), holding crossing 3 too; then the strain file is truncated and written again.
    let defl = c.join("raw/day_deflection.dat");
    let mut whole = std::fs::read(&defl).unwrap();
    whole.extend_from_slice(&pieces[2][0]);
    let part = c.join("raw/.day_deflection.dat.part");
    std::fs::write(&part, &whole).unwrap();
    std::fs::rename(&part, &defl).unwrap();
    let strain = c.join("raw/day_strain.csv");
    let mut s = std::fs::read(&strain).unwrap();
    s.extend_from_slice(&pieces[2][1]);
    std::fs::write(&strain, &s).unwrap();
    append_crossing(&c, &pieces, 3);
    append_crossing(&c, &pieces, 4);
    // Crossings 1–3 are final as the next one's data come in; crossing 4, the day's last,
    // once the record has settled at the end of the watch.
    w.wait_for(true, "run day-4:", LONG);
    let (code, stdout, stderr) = w.finish();
    // `run` on the finished folder detects the same crossings and gives the same verdicts.
    let ids = day_judged_as_run(&c, &t.join("ref"), &out, (code, &stdout, &stderr));
    assert!(
        stderr.iter().any(|l| l.contains("crossing(s) detected")),
        "{}",
        stderr.join("\n")
    );
    no_temporaries(&t.0);
    // The viewer got every sample of the record live, once, under the record (the crossings
    // were not known while they were recorded), then each detected run and its verdict.
    #[cfg(feature = "viz")]
    {
        let rows = |f: &str, head: usize| lines_of(&std::fs::read(c.join(f)).unwrap()) - head;
        let live = [
            "--live".to_string(),
            "day".to_string(),
            format!("deflection:7:{}", rows("raw/day_deflection.dat", 4)),
            format!("strain:7:{}", rows("raw/day_strain.csv", 1)),
        ];
        let ids: Vec<&str> = ids.iter().map(String::as_str).collect();
        rrd_check(&t.join("live.rrd"), &ids, &live);
    }
}

/// The detected day with its strain file in long format (`time,sensor,value`, a line per
/// sample, in time order) as the record's first file, searched by the summed response of
/// its seven channels: G3-S misses one sample in 13 and 2 s in its second crossing, and
/// G5-S is stamped 3 ms after the others, so no two channels have the same length and
/// only G1-S, G2-S, G4-S, G6-S and G7-S share their instants. Gives the manifest and the
/// pieces (strain, deflection) per crossing.
fn long_detected_day(dir: &Path) -> (String, Vec<[Vec<u8>; 2]>) {
    let (manifest, pieces) = detected_day(dir);
    let mut sample = 0usize;
    let long: Vec<[Vec<u8>; 2]> = pieces
        .iter()
        .enumerate()
        .map(|(k, [defl, strain])| {
            let mut out = String::new();
            if k == 0 {
                out.push_str("time,sensor,value\n");
            }
            let text = std::str::from_utf8(strain).unwrap();
            for line in text.lines().filter(|l| !l.starts_with("time")) {
                let cells: Vec<&str> = line.split(',').collect();
                let t: f64 = cells[0].parse().unwrap();
                for g in 1..=7 {
                    let gap = k == 1 && (6.0..8.0).contains(&(t % DAY_STEP_S as f64));
                    if g == 3 && (sample % 13 == 5 || gap) {
                        continue;
                    }
                    let stamp = if g == 5 { t + 0.003 } else { t };
                    out.push_str(&format!("{stamp:.3},G{g}-S,{}\n", cells[g]));
                }
                sample += 1;
            }
            [out.into_bytes(), defl.clone()]
        })
        .collect();
    let old = manifest[manifest.find("[[record]]").unwrap()..]
        .split("[[road_profile]]")
        .next()
        .unwrap()
        .to_string();
    let cols = (1..=7)
        .map(|i| format!("\"G{i}-D\" = \"Defl({i})\"\n"))
        .collect::<String>();
    let record = format!(
        r#"[[record]]
id = "day"
start = "2026-05-03T10:15:00-05:00"
[[record.file]]
path = "raw/day_strain.csv"
format = "csv-long"
time_format = "relative-s"
[[record.file]]
path = "raw/day_deflection.dat"
format = "toa5"
ignore_columns = ["BattV"]
[record.file.columns]
{cols}[record.detect]
channel = "sum"
threshold = 60
pre_s = 5.5
post_s = 1.8
baseline_s = 4
lane = "lane1"
direction = "increasing-x"
speed = "17.88 m/s"
plan = [{{ id = "first", description = "the first crossing of the plan" }}]

"#
    );
    let manifest = manifest.replace(&old, &record);
    std::fs::write(dir.join("campaign.toml"), &manifest).unwrap();
    (manifest, long)
}

/// Appends crossing `k`'s lines to the long strain file and the deflection file.
fn append_long_crossing(dir: &Path, pieces: &[[Vec<u8>; 2]], k: usize) {
    append_pieces(
        dir,
        ["raw/day_strain.csv", "raw/day_deflection.dat"],
        &pieces[k],
    );
}

#[test]
fn crossings_of_the_summed_response_of_a_growing_long_file_are_judged_while_it_grows() {
    let t = TempDir::new("detected-long");
    let c = t.join("campaign");
    let (_, pieces) = long_detected_day(&c);
    let out = t.join("out");
    let mut w = Watcher::start_with(&c, &out, "600", &["--until-complete"]);
    append_long_crossing(&c, &pieces, 0);
    append_long_crossing(&c, &pieces, 1);
    // The first crossing is judged while the record grows: the rows of a long file are
    // taken once the lead channel is two samples past them, whatever its companions'
    // lengths (it used to wait for the finished file).
    w.wait_for(true, "run first:", LONG);
    append_long_crossing(&c, &pieces, 2);
    w.wait_for(true, "run day-2:", LONG);
    append_long_crossing(&c, &pieces, 3);
    append_long_crossing(&c, &pieces, 4);
    w.wait_for(true, "run day-4:", LONG);
    let (code, stdout, stderr) = w.finish();
    // `run` on the finished folder detects the same crossings and gives the same verdicts.
    day_judged_as_run(&c, &t.join("ref"), &out, (code, &stdout, &stderr));
    assert!(
        !stderr.iter().any(|l| l.contains("not in time order")),
        "{}",
        stderr.join("\n")
    );
    no_temporaries(&t.0);
}

/// A garbled line in a growing record (a logger's noisy serial link): the watch says so
/// once, without `-v`, naming the file and line, goes on watching, and takes the crossings
/// again once the line is corrected in place; the verdicts are `run`'s on the corrected
/// folder.
#[test]
fn a_bad_line_in_a_growing_record_is_said_once_and_the_day_goes_on_once_corrected() {
    let t = TempDir::new("bad-line");
    let c = t.join("campaign");
    let (_, mut pieces) = detected_day(&c);
    // Crossing 2's first deflection row garbled.
    let text = String::from_utf8(pieces[1][0].clone()).unwrap();
    let (first, rest) = text.split_once('\n').unwrap();
    let cells: Vec<&str> = first.split(',').collect();
    let bad = format!("{},{},0.1#7,{}\n", cells[0], cells[1], cells[3..].join(","));
    let good = first.to_string() + "\n";
    pieces[1][0] = format!("{bad}{rest}").into_bytes();
    let out = t.join("out");
    let mut w = Watcher::start_with(&c, &out, "600", &["--until-complete"]);
    append_crossing(&c, &pieces, 0);
    append_crossing(&c, &pieces, 1);
    append_crossing(&c, &pieces, 2);
    let said = w.wait_for(false, "wait until the file is corrected", LONG);
    assert!(
        said.contains("raw/day_deflection.dat") && said.contains("line "),
        "{said}"
    );
    // The line corrected by hand (the file truncated and written again: the look that
    // finds it empty waits quietly).
    let defl = c.join("raw/day_deflection.dat");
    let text = std::fs::read_to_string(&defl).unwrap();
    assert!(text.contains(&bad));
    std::fs::write(&defl, text.replacen(&bad, &good, 1)).unwrap();
    append_crossing(&c, &pieces, 3);
    append_crossing(&c, &pieces, 4);
    w.wait_for(true, "run day-4:", LONG);
    let (_, stdout, stderr) = w.finish();
    let warnings = stderr
        .iter()
        .filter(|l| l.contains("wait until the file is corrected"))
        .count();
    assert_eq!(warnings, 1, "said once: {}", stderr.join("\n"));
    let got = verdict_lines_of(&stdout);
    assert_eq!(
        got,
        run_verdicts(&c, &t.join("ref")),
        "{}",
        stderr.join("\n")
    );
    assert!(
        stdout
            .iter()
            .all(|l| !l.starts_with("run ") || l.contains("s after its crossing was detected")),
        "{}",
        stdout.join("\n")
    );
}
