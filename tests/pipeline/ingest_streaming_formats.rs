//! The streamed ingest of the other raw formats (issue 11, item 5): `csv-long`, delimited
//! text with text options, LabVIEW LVM, HBM catman ASCII and Campbell TOB1 are read from
//! disk through a bounded buffer (text, CSV) or a chunk of whole records (TOB1), never
//! whole, and spilled per sensor. The MCAP file must equal the in-memory path's
//! (`read_campaign`) byte for byte, for a run of its own and for runs cut from a shared
//! record by windows, and a malformed file must give the same message (file, line or byte
//! offset, text) both ways, at the line or offset the edit put the fault.
//!
//! Every fixture is generated here (a seeded LCG for the noise) in its logger's shape,
//! larger than one 64 KiB read buffer or TOB1 chunk; the numbers are synthetic.

use super::ingest_streaming::{assert_same_mcap, in_memory, out_dirs, replace_line, streamed};
use crate::support::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const HEAD: &str = GENERATED_CAMPAIGN_HEAD;

fn sensors(rate: f64) -> String {
    format!(
        "[[sensor]]\nid = \"S1\"\nkind = \"strain\"\ngirder = 1\nspan = 1\nx = \"5 m\"\ny = \"1 m\"\nunit = \"µε\"\nsample_rate_hz = {rate}\nvalid_range = [-900.0, 900.0]\n\n\
         [[sensor]]\nid = \"D1\"\nkind = \"deflection\"\ngirder = 1\nspan = 1\nx = \"5 m\"\ny = \"1 m\"\nunit = \"mm\"\nsample_rate_hz = {rate}\n\n"
    )
}

/// A campaign of one run whose one file is `rel`, described by `file` (TOML lines).
fn one_run(rate: f64, rel: &str, file: &str) -> String {
    format!(
        "{HEAD}\n{}[[run]]\nid = \"run1\"\nlane = \"1.8 m\"\ndirection = \"increasing-x\"\nspeed = \"10 m/s\"\nstart = \"2026-05-03T10:15:00+02:00\"\n\n[[run.file]]\npath = \"{rel}\"\n{file}",
        sensors(rate)
    )
}

/// A campaign whose two runs are cut by windows from one record `rel`.
fn two_windows(rate: f64, rel: &str, file: &str, a: [&str; 2], b: [&str; 2]) -> String {
    let run = |id: &str, w: [&str; 2]| {
        format!(
            "[[run]]\nid = \"{id}\"\nlane = \"1.8 m\"\ndirection = \"increasing-x\"\nspeed = \"10 m/s\"\nrecord = \"day\"\nwindow = [\"{}\", \"{}\"]\n\n",
            w[0], w[1]
        )
    };
    format!(
        "{HEAD}\n{}[[record]]\nid = \"day\"\nstart = \"2026-05-03T10:15:00+02:00\"\n[[record.file]]\npath = \"{rel}\"\n{file}\n{}{}",
        sensors(rate),
        run("a", a),
        run("b", b)
    )
}

fn campaign(tmp: &TempDir, tag: &str, manifest: &str, rel: &str, bytes: &[u8]) -> PathBuf {
    let dir = tmp.join(tag);
    std::fs::create_dir_all(dir.join("raw")).unwrap();
    std::fs::write(dir.join("campaign.toml"), manifest).unwrap();
    std::fs::write(dir.join("bridge.toml"), "# placeholder\n").unwrap();
    std::fs::write(dir.join("truck.toml"), "# placeholder\n").unwrap();
    std::fs::write(dir.join(rel), bytes).unwrap();
    dir
}

struct Lcg(u64);
impl Lcg {
    fn noise(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }
}

/// A strain reading of row `i`: noise, and now and then NAN, INF or out of range.
fn strain(i: usize, r: &mut Lcg) -> String {
    match i % 997 {
        11 => "NAN".into(),
        13 => "INF".into(),
        17 => "1500.0".into(),
        _ => format!("{:.3}", 40.0 * r.noise()),
    }
}

/// csv-long at 100 Hz: a comment line (skipped), a `note` column (ignored), S1 and D1 rows
/// interleaved, blank lines now and then.
const LONG: &str = "format = \"csv-long\"\nskip_lines = 1\ntime_format = \"relative-s\"\nignore_columns = [\"note\"]\n";
fn long(n: usize) -> Vec<u8> {
    let mut s = String::from("# exported by a logger\ntime,sensor,value,note\n");
    let mut r = Lcg(3);
    for i in 0..n {
        let t = format!("{:.2}", i as f64 / 100.0);
        let _ = writeln!(s, "{t},S1,{},ok", strain(i, &mut r));
        let _ = writeln!(s, "{t},D1,{:.4},", -0.5 + 0.01 * r.noise());
        if i % 301 == 7 {
            s.push('\n');
        }
    }
    s.into_bytes()
}

/// Semicolons, decimal commas, a units row, `#` comments (also inside the data), trailing
/// delimiters, CRLF line ends; 200 Hz.
const SEMICOLON: &str = "format = \"csv-wide\"\ndelimiter = \";\"\ndecimal = \",\"\nunits_row = true\ncomment_prefix = \"#\"\ntime_format = \"relative-s\"\n";
fn semicolon(n: usize) -> Vec<u8> {
    let mut s = String::from("# logger export\r\ntime;S1;D1;\r\ns;ue;mm;\r\n");
    let mut r = Lcg(5);
    for i in 0..n {
        let row = format!(
            "{:.3};{};{:.4};",
            i as f64 / 200.0,
            strain(i, &mut r),
            0.02 * r.noise()
        );
        s.push_str(&row.replace('.', ","));
        s.push_str("\r\n");
        if i % 500 == 250 {
            s.push_str("# marker\r\n");
        }
    }
    s.into_bytes()
}

/// No header row, space-separated (runs of blanks), columns by position; 256 Hz.
const SPACES: &str = "format = \"csv-wide\"\nheader = false\ndelimiter = \" \"\ntime_column = 1\ntime_format = \"relative-s\"\n[run.file.columns]\nS1 = 3\nD1 = 2\n";
fn spaces(n: usize) -> Vec<u8> {
    let mut s = String::new();
    let mut r = Lcg(7);
    for i in 0..n {
        let _ = writeln!(
            s,
            "  {:.6}  {:.4}\t{}{}",
            i as f64 / 256.0,
            0.1 * r.noise(),
            strain(i, &mut r),
            if i % 5 == 0 { " " } else { "" }
        );
    }
    s.into_bytes()
}

/// An LVM file (NI layout: file header, one segment header, column names with `Comment`)
/// at 1000 Hz; `x_columns` "One" (an X_Value column) or "No" (X0 + i·Delta_X).
fn lvm(x_columns: &str, decimal: &str, n: usize) -> Vec<u8> {
    let mut s = format!(
        "LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\nDecimal_Separator\t{decimal}\nMulti_Headings\tNo\nX_Columns\t{x_columns}\nTime_Pref\tRelative\nOperator\ttest\nDate\t2026/05/03\nTime\t10:15:00.000000\n***End_of_Header***\t\n\t\nChannels\t2\t\nSamples\t{n}\t{n}\t\nDate\t2026/05/03\t2026/05/03\t\nTime\t10:15:00.000000\t10:15:00.000000\t\nX_Dimension\tTime\tTime\t\nX0\t0.0000000000000000E+0\t0.0000000000000000E+0\t\nDelta_X\t0.001000\t0.001000\t\n***End_of_Header***\t\t\t\n"
    );
    s.push_str(if x_columns == "One" {
        "X_Value\tS1\tD1\tComment\n"
    } else {
        "S1\tD1\tComment\n"
    });
    let mut r = Lcg(9);
    for i in 0..n {
        let mut row = format!("{}\t{:.4}", strain(i, &mut r), 0.3 * r.noise());
        if x_columns == "One" {
            row = format!("{:.6}\t{row}", i as f64 * 1e-3);
        }
        if decimal == "," {
            row = row.replace('.', ",");
        }
        s.push_str(&row);
        s.push_str(if i % 1000 == 3 { "\tmarker\n" } else { "\n" });
    }
    s.into_bytes()
}

/// An HBM catman ASCII export at 600 Hz: metadata lines, channel names, units, tab-separated
/// rows with decimal commas.
const CATMAN: &str = "format = \"catman\"\n[run.file.columns]\nS1 = \"SG_1\"\nD1 = \"LVDT_1\"\n";
fn catman(n: usize) -> Vec<u8> {
    let mut s = String::from("catman Easy/AP export\nFile\tC:\\data\\bridge.bin\nT0\t03.05.2026 10:15:00\n\nTime  1 - default sample rate\tSG_1\tLVDT_1\ns\tµm/m\tmm\n");
    let mut r = Lcg(13);
    for i in 0..n {
        let row = format!(
            "{:.6}\t{}\t{:.3}",
            i as f64 / 600.0,
            strain(i, &mut r),
            -0.5 + r.noise()
        );
        let _ = writeln!(s, "{}", row.replace('.', ","));
    }
    s.into_bytes()
}

/// A Campbell TOB1 file at 100 Hz by the LoggerNet layout: five quoted header lines (CR
/// LF), then 18-byte records SECONDS, NANOSECONDS, RECORD (ULONG), S1 (IEEE4), D1 (FP2).
fn tob1(n: usize) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(b"\"TOB1\",\"Bridge\",\"CR1000X\",\"1234\",\"CR1000X.Std.05\",\"CPU:test.CR1X\",\"4321\",\"Fast\"\r\n");
    b.extend_from_slice(b"\"SECONDS\",\"NANOSECONDS\",\"RECORD\",\"S1\",\"D1\"\r\n");
    b.extend_from_slice(b"\"SECONDS\",\"NANOSECONDS\",\"RN\",\"ue\",\"mm\"\r\n");
    b.extend_from_slice(b"\"\",\"\",\"\",\"Smp\",\"Smp\"\r\n");
    b.extend_from_slice(b"\"ULONG\",\"ULONG\",\"ULONG\",\"IEEE4\",\"FP2\"\r\n");
    // 2026-05-03T10:15:00 local (+02:00); seconds since 1990-01-01 on the logger's clock.
    let local_since_1990 = (1_777_796_100i64 + 7200 - 631_152_000) as u32;
    let mut r = Lcg(17);
    for i in 0..n as u32 {
        b.extend_from_slice(&(local_since_1990 + i / 100).to_le_bytes());
        b.extend_from_slice(&((i % 100) * 10_000_000).to_le_bytes());
        b.extend_from_slice(&(1000 + i).to_le_bytes());
        let s1 = if i % 997 == 11 {
            f32::NAN
        } else {
            (40.0 * r.noise()) as f32
        };
        b.extend_from_slice(&s1.to_le_bytes());
        let d1 = bridgebounds::ingest::tob1::to_fp2(-(i as f64 % 50.0) * 0.1);
        b.extend_from_slice(&d1.to_be_bytes());
    }
    b
}

/// Bytes of the TOB1 header of [`tob1`].
fn tob1_header_len() -> usize {
    tob1(0).len()
}

/// Samples of `sensor` in each run of the MCAP file `out`.
fn samples(out: &Path, sensor: &str) -> Vec<u64> {
    let r = bridgebounds::store::CampaignReader::open(out).unwrap();
    r.runs().iter().map(|x| x.sensors[sensor].samples).collect()
}

/// A fixture: tag, rate in Hz, file, its `[[run.file]]` lines, its bytes, its rows.
type Case = (&'static str, f64, &'static str, &'static str, Vec<u8>, u64);

#[test]
fn every_format_streams_to_the_same_mcap_as_in_memory() {
    let tmp = TempDir::new("stream-formats");
    let lvm_spec = "format = \"lvm\"\n";
    let cases: [Case; 7] = [
        ("long", 100.0, "raw/t.csv", LONG, long(6000), 6000),
        (
            "semicolon",
            200.0,
            "raw/t.csv",
            SEMICOLON,
            semicolon(6000),
            6000,
        ),
        ("spaces", 256.0, "raw/t.txt", SPACES, spaces(6000), 6000),
        (
            "lvm-x",
            1000.0,
            "raw/t.lvm",
            lvm_spec,
            lvm("One", ".", 6000),
            6000,
        ),
        (
            "lvm-no-x",
            1000.0,
            "raw/t.lvm",
            lvm_spec,
            lvm("No", ",", 12000),
            12000,
        ),
        ("catman", 600.0, "raw/t.txt", CATMAN, catman(6000), 6000),
        (
            "tob1",
            100.0,
            "raw/t.dat",
            "format = \"tob1\"\n",
            tob1(8000),
            8000,
        ),
    ];
    for (tag, rate, rel, spec, bytes, n) in cases {
        assert!(bytes.len() > 1 << 17, "{tag}: more than two buffers");
        let dir = campaign(&tmp, tag, &one_run(rate, rel, spec), rel, &bytes);
        assert_same_mcap(&tmp, &dir, tag);
        let (_, b) = out_dirs(&tmp, &format!("{tag}-count"));
        streamed(&tmp, &dir, &b).unwrap();
        assert_eq!(samples(&b, "S1"), vec![n], "{tag}: every row read");
        assert_eq!(samples(&b, "D1"), vec![n], "{tag}: every row read");
    }
}

#[test]
fn runs_cut_by_windows_from_a_streamed_record_equal_in_memory() {
    let tmp = TempDir::new("stream-formats-record");
    // 80 s of TOB1 at 100 Hz, 60 s of catman at 600 Hz.
    let cases: Vec<(&str, String, &str, Vec<u8>, Vec<u64>)> = vec![
        (
            "tob1",
            two_windows(
                100.0,
                "raw/day.dat",
                "format = \"tob1\"\n",
                ["10 s", "20 s"],
                ["40 s", "60.5 s"],
            ),
            "raw/day.dat",
            tob1(8000),
            vec![1001, 2051],
        ),
        (
            "catman",
            two_windows(
                600.0,
                "raw/day.txt",
                "format = \"catman\"\n[record.file.columns]\nS1 = \"SG_1\"\nD1 = \"LVDT_1\"\n",
                ["1 s", "2 s"],
                ["5 s", "9 s"],
            ),
            "raw/day.txt",
            catman(6000),
            vec![601, 2401],
        ),
    ];
    for (tag, manifest, rel, bytes, want) in cases {
        let dir = campaign(&tmp, tag, &manifest, rel, &bytes);
        assert_same_mcap(&tmp, &dir, tag);
        let (_, b) = out_dirs(&tmp, &format!("{tag}-count"));
        streamed(&tmp, &dir, &b).unwrap();
        assert_eq!(samples(&b, "S1"), want, "{tag}: the windows, both ends");
    }
}

/// The in-memory and streamed messages for the campaign at `dir` (both must fail, and
/// leave no output).
fn both_errors(tmp: &TempDir, dir: &Path, tag: &str) -> (String, String) {
    let (a, b) = out_dirs(tmp, tag);
    let mem = in_memory(dir, &a).expect_err("in-memory ingest fails");
    let st = streamed(tmp, dir, &b).expect_err("streamed ingest fails");
    assert!(!b.exists(), "{tag}: no output after a failure");
    (mem, st)
}

/// The 1-based line of the first line of `text` that starts with `prefix`.
fn line_of(text: &str, prefix: &str) -> usize {
    text.lines().position(|l| l.starts_with(prefix)).unwrap() + 1
}

type Edit = Box<dyn Fn(&str) -> (String, String)>;

/// A text fixture edited by `edit`, which returns the new text and what the message must
/// hold (e.g. its line).
fn text_case(
    manifest: String,
    rel: &'static str,
    bytes: Vec<u8>,
    edit: Edit,
) -> (String, &'static str, Vec<u8>, String) {
    let text = String::from_utf8(bytes).unwrap();
    let (edited, needle) = edit(&text);
    assert_ne!(edited, text, "the edit changed the file");
    (manifest, rel, edited.into_bytes(), needle)
}

#[test]
fn streamed_errors_of_every_format_name_the_same_place_as_in_memory() {
    let tmp = TempDir::new("stream-formats-errors");
    let lvm_m = || one_run(1000.0, "raw/t.lvm", "format = \"lvm\"\n");
    let second_segment = "***End_of_Header***\t\t\t\nX_Value\tS1\tD1\n0.0\t1.0\t2.0\n";
    let cases: Vec<(&str, (String, &'static str, Vec<u8>, String))> = vec![
        (
            "long-unknown-sensor",
            text_case(
                one_run(100.0, "raw/t.csv", LONG),
                "raw/t.csv",
                long(3000),
                Box::new(|t: &str| {
                    let n = line_of(t, "20.00,D1");
                    (
                        replace_line(t, n, &|l: &str| l.replace("D1", "D9")),
                        format!("line {n}: sensor \"D9\""),
                    )
                }),
            ),
        ),
        (
            "long-not-increasing",
            text_case(
                one_run(100.0, "raw/t.csv", LONG),
                "raw/t.csv",
                long(3000),
                Box::new(|t: &str| {
                    let n = line_of(t, "25.00,S1");
                    let prev = line_of(t, "24.99,S1");
                    (
                    replace_line(t, n, &|l: &str| l.replacen("25.00", "24.99", 1)),
                    format!("line {n}: time is not increasing for sensor \"S1\": \"24.99\" is equal to its previous sample (line {prev})"),
                )
                }),
            ),
        ),
        (
            "semicolon-bad-number",
            text_case(
                one_run(200.0, "raw/t.csv", SEMICOLON),
                "raw/t.csv",
                semicolon(3000),
                Box::new(|t: &str| {
                    let n = line_of(t, "12,000;");
                    (
                        replace_line(t, n, &|l: &str| {
                            format!("12,000;abc;{}", l.rsplitn(3, ';').nth(1).unwrap())
                        }),
                        format!("line {n}: column \"S1\""),
                    )
                }),
            ),
        ),
        (
            "spaces-ragged",
            text_case(
                one_run(256.0, "raw/t.txt", SPACES),
                "raw/t.txt",
                spaces(3000),
                Box::new(|t: &str| {
                    let n = 2100;
                    (
                        replace_line(t, n, &|l: &str| format!("{l} 1.0")),
                        format!("line {n}: expected 3 fields"),
                    )
                }),
            ),
        ),
        (
            "lvm-bad-value",
            text_case(
                lvm_m(),
                "raw/t.lvm",
                lvm("One", ".", 3000),
                Box::new(|t: &str| {
                    let n = line_of(t, "2.500000\t");
                    (
                        replace_line(t, n, &|l: &str| l.replacen('\t', "\tx", 1)),
                        format!("line {n}: column \"S1\""),
                    )
                }),
            ),
        ),
        (
            "lvm-second-segment",
            text_case(
                lvm_m(),
                "raw/t.lvm",
                lvm("One", ".", 3000),
                Box::new(move |t: &str| {
                    let n = t.lines().count() + 1;
                    (
                        format!("{t}{second_segment}"),
                        format!("line {n}: a second LVM segment"),
                    )
                }),
            ),
        ),
        (
            // A bad row before the second segment: the segment is named, as when the file
            // was searched for it before its rows were read.
            "lvm-bad-row-then-second-segment",
            text_case(
                lvm_m(),
                "raw/t.lvm",
                lvm("One", ".", 3000),
                Box::new(move |t: &str| {
                    let n = t.lines().count() + 1;
                    let bad = line_of(t, "1.000000\t");
                    let t = replace_line(t, bad, &|l: &str| l.replacen('\t', "\tx", 1));
                    (
                        format!("{t}{second_segment}"),
                        format!("line {n}: a second LVM segment"),
                    )
                }),
            ),
        ),
        (
            "catman-bad-value",
            text_case(
                one_run(600.0, "raw/t.txt", CATMAN),
                "raw/t.txt",
                catman(3000),
                Box::new(|t: &str| {
                    let n = line_of(t, "3,000000\t");
                    (
                        replace_line(t, n, &|l: &str| l.replacen('\t', "\t1,2,3", 1)),
                        format!("line {n}:"),
                    )
                }),
            ),
        ),
    ];
    let tob1_m = || one_run(100.0, "raw/t.dat", "format = \"tob1\"\n");
    let h = tob1_header_len();
    let mut truncated = tob1(5000);
    truncated.truncate(truncated.len() - 5);
    let mut backwards = tob1(5000);
    let k = 3210; // record k + 1 gets the seconds of record k − 99
    let s_prev = u32::from_le_bytes(backwards[h + (k - 99) * 18..][..4].try_into().unwrap());
    backwards[h + k * 18..][..4].copy_from_slice(&(s_prev - 1).to_le_bytes());
    let binary = vec![
        (
            "tob1-truncated",
            (
                tob1_m(),
                "raw/t.dat",
                truncated,
                format!(
                    "byte offset {}: truncated TOB1 file: record 5000 has 13 of its 18 bytes",
                    h + 4999 * 18
                ),
            ),
        ),
        (
            "tob1-not-increasing",
            (
                tob1_m(),
                "raw/t.dat",
                backwards,
                format!(
                    "byte offset {}: record {}: time is not increasing (before the previous record)",
                    h + k * 18,
                    k + 1
                ),
            ),
        ),
    ];
    for (tag, (manifest, rel, bytes, needle)) in cases.into_iter().chain(binary) {
        let dir = campaign(&tmp, tag, &manifest, rel, &bytes);
        let (mem, st) = both_errors(&tmp, &dir, tag);
        assert_eq!(st, mem, "{tag}: streamed and in-memory messages differ");
        assert!(
            st.contains(rel) && st.contains(&needle),
            "{tag}: {st}\nwanted: {needle}"
        );
    }
}

/// Two hours of a logger at 20 Hz (time S1 D1, space-separated, relative seconds) with a
/// slow drift, noise, NaN readings and crossings at `at` s.
fn day(at: &[f64]) -> Vec<u8> {
    let mut s = String::from("time S1 D1\n");
    let mut r = Lcg(19);
    for i in 0..2 * 3600 * 20 {
        let t = i as f64 / 20.0;
        let drift = 30.0 * (2.0 * std::f64::consts::PI * t / 7200.0).sin();
        let resp: f64 = at
            .iter()
            .map(|&c| (1.0 - ((t - c) / 4.0).powi(2)).max(0.0))
            .sum();
        let s1 = if i % 4001 == 9 {
            "NAN".to_string()
        } else {
            format!("{:.2}", drift + 90.0 * resp + 2.0 * r.noise())
        };
        let _ = writeln!(s, "{t:.2} {s1} {:.4}", -0.8 * resp + 0.01 * r.noise());
    }
    s.into_bytes()
}

#[test]
fn runs_detected_in_one_streaming_pass_are_those_of_the_whole_record() {
    use bridgebounds::campaign::Campaign;
    use bridgebounds::ingest::runs;
    let tmp = TempDir::new("stream-detect");
    // The last crossing's post-trigger time is past the end of the record: not taken.
    let at = [600.25, 2000.0, 2004.0, 5000.5, 7199.0];
    let file = "format = \"csv-wide\"\ndelimiter = \" \"\ntime_format = \"relative-s\"\n";
    for (tag, detect) in [
        (
            "channel",
            "channel = \"S1\"\nthreshold = 40\nbaseline_s = 60",
        ),
        ("sum", "channel = \"sum\"\nthreshold = 30\nbaseline_s = 120"),
    ] {
        let manifest = format!(
            "{HEAD}\n{}[[record]]\nid = \"day\"\nstart = \"2026-05-03T08:00:00+02:00\"\n[[record.file]]\npath = \"raw/day.txt\"\n{file}[record.detect]\n{detect}\npre_s = 6\npost_s = 6\nlane = \"1.8 m\"\ndirection = \"increasing-x\"\nspeed = \"10 m/s\"\n",
            sensors(20.0)
        );
        let dir = campaign(&tmp, tag, &manifest, "raw/day.txt", &day(&at));
        let scratch = tmp.join(format!("{tag}-scratch"));
        std::fs::create_dir_all(&scratch).unwrap();
        let c = runs::with_detected_runs(Campaign::load(&dir).unwrap(), &scratch).unwrap();
        let windows: Vec<(u64, u64)> = c
            .manifest
            .runs
            .iter()
            .map(|r| r.window_ns.unwrap())
            .collect();
        // The same detection on the record read whole.
        let c0 = Campaign::load(&dir).unwrap();
        let rec = &c0.manifest.records[0];
        let ctx = bridgebounds::ingest::table::FileContext {
            manifest: &c0.manifest,
            shown: "raw/day.txt",
            spec: &rec.files[0],
            run_start_ns: rec.start.unix_ns(),
            utc_offset: c0.manifest.utc_offset(),
            part: false,
        };
        let bytes = std::fs::read(dir.join("raw/day.txt")).unwrap();
        let data = bridgebounds::ingest::read::read_table(&ctx, &bytes).unwrap();
        let d = rec.detect.as_ref().unwrap();
        let series = runs::detection_series(&c0.manifest, d, &[&data.series[..]]);
        let whole: Vec<(u64, u64)> =
            runs::final_detections(&c0.manifest, d, &series, runs::Finality::Finished)
                .iter()
                .map(|x| (x.from_ns, x.to_ns))
                .collect();
        assert_eq!(windows, whole, "{tag}");
        assert_eq!(
            windows.len(),
            3,
            "{tag}: two crossings merged, the last cut: {windows:?}"
        );
        assert!(
            std::fs::read_dir(&scratch).unwrap().next().is_none(),
            "{tag}: spill files removed"
        );
        // And ingest of the detected runs streams them, as in memory, from the parse the
        // detection made: the record is not read again (nothing left to read).
        assert_same_mcap(&tmp, &dir, tag);
        let (_, b) = out_dirs(&tmp, &format!("{tag}-read"));
        let recorder = bridgebounds::progress::Recorder::default();
        bridgebounds::ingest::ingest(&dir, &b, &recorder).unwrap();
        let to_read: Vec<u64> = (recorder.recorded().stages.iter())
            .filter(|s| s.label == bridgebounds::ingest::READ_STAGE)
            .map(|s| s.total)
            .collect();
        assert!(!to_read.is_empty(), "{tag}: no read stage");
        assert!(to_read.iter().all(|&t| t == 0), "{tag}: {to_read:?}");
        assert_eq!(samples(&b, "S1").len(), 3, "{tag}");
    }
}
