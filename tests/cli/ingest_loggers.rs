//! Field data as it comes (issue 10, items 1–3): delimited text of any logger, LabVIEW LVM,
//! HBM catman ASCII, Campbell TOB1 (a fixture written by the documented layout), declared
//! rates checked against the time column, runs cut from a day-long record, and `init`.
//!
//! Every fixture is generated here, deterministically (a seeded LCG for the noise), in the
//! shape its logger writes; the numbers are synthetic.

use crate::support::*;
use bridgebounds::campaign::Campaign;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const HEAD: &str = GENERATED_CAMPAIGN_HEAD;

fn sensor(id: &str, kind: &str, unit: &str, rate: f64) -> String {
    format!(
        "[[sensor]]\nid = \"{id}\"\nkind = \"{kind}\"\ngirder = 1\nspan = 1\nx = \"5 m\"\ny = \"1 m\"\nunit = \"{unit}\"\nsample_rate_hz = {rate}\n\n"
    )
}

const RUN: &str = "[[run]]\nid = \"run1\"\nlane = \"1.8 m\"\ndirection = \"increasing-x\"\nspeed = \"10 m/s\"\nstart = \"2026-05-03T10:15:00+02:00\"\n";

/// A campaign directory with `manifest` and `files` (relative path, bytes).
fn campaign(tmp: &TempDir, manifest: &str, files: &[(&str, Vec<u8>)]) -> PathBuf {
    let dir = tmp.join("c");
    std::fs::create_dir_all(dir.join("raw")).unwrap();
    std::fs::write(dir.join("campaign.toml"), manifest).unwrap();
    std::fs::write(dir.join("bridge.toml"), "# placeholder\n").unwrap();
    std::fs::write(dir.join("truck.toml"), "# placeholder\n").unwrap();
    for (p, b) in files {
        std::fs::write(dir.join(p), b).unwrap();
    }
    dir
}

/// Reads a campaign with the library: the samples per manifest sensor, and the runs.
fn read(dir: &Path) -> (Vec<bridgebounds::campaign::SensorSeries>, Vec<String>) {
    let c = Campaign::load(dir).expect("manifest");
    let data =
        bridgebounds::ingest::read_campaign(&c, &bridgebounds::progress::Silent).expect("ingest");
    (
        data.series.clone(),
        data.runs.iter().map(|r| r.id.clone()).collect(),
    )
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

/// An NI cDAQ text export: two `#` comment lines, space-separated (double spaces, a trailing
/// space), no header row, 1024 Hz, columns time, S1 [µε], S2 [µε], D1 [mm].
fn cdaq(seconds: usize) -> Vec<u8> {
    let mut s = String::from("# NI cDAQ-9178 strain test export 2026-05-03 10:15:00\n# Time[s]  S1[ue]  S2[ue]  D1[mm]\n");
    let mut r = Lcg(7);
    for i in 0..seconds * 1024 {
        let t = i as f64 / 1024.0;
        let bump = (std::f64::consts::PI * (t / seconds as f64)).sin();
        let _ = writeln!(
            s,
            "{t:.6}  {:.2} {:.2}  {:.4}{}",
            -1516.9 + 80.0 * bump + r.noise(),
            12.5 + 60.0 * bump + r.noise(),
            -2.0 * bump + 0.01 * r.noise(),
            if i % 7 == 0 { " " } else { "" }
        );
    }
    s.into_bytes()
}

fn cdaq_manifest(rate: f64, extra: &str) -> String {
    format!(
        "{HEAD}\n{}{}{}{RUN}\n[[run.file]]\npath = \"raw/cdaq.txt\"\nformat = \"csv-wide\"\nheader = false\ncomment_prefix = \"#\"\ndelimiter = \" \"\ntime_column = 1\n{extra}[run.file.columns]\nS1 = 2\nS2 = 3\nD1 = 4\n",
        sensor("S1", "strain", "µε", rate),
        sensor("S2", "strain", "µε", rate),
        sensor("D1", "deflection", "mm", rate)
    )
}

#[test]
fn cdaq_text_without_header_ingests_with_a_manifest_alone() {
    let tmp = TempDir::new("cdaq");
    let dir = campaign(
        &tmp,
        &cdaq_manifest(1024.0, ""),
        &[("raw/cdaq.txt", cdaq(10))],
    );
    let (series, runs) = read(&dir);
    assert_eq!(runs, vec!["run1"]);
    for s in &series {
        assert_eq!(s.len(), 10 * 1024, "{}", s.sensor_id);
        assert!(s.flags.iter().all(|&f| f == 0), "{}: no flags", s.sensor_id);
    }
    // First S1 sample: −1516.9 µε ± noise, in SI; second sample 1/1024 s later.
    assert!(
        (series[0].value[0] + 1516.9e-6).abs() < 1e-6,
        "{}",
        series[0].value[0]
    );
    assert_eq!(
        series[0].log_time[1] - series[0].log_time[0],
        977_000,
        "0.000977 s as written"
    );
    assert!(
        (series[2].value[5120] + 2.0e-3).abs() < 1e-4,
        "D1 at mid-record in m"
    );
    // And through the command line, with the MCAP written.
    let out = tmp.join("cdaq.mcap");
    let o = bridgebounds(&[
        "ingest",
        dir.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.exists());
}

#[test]
fn a_declared_rate_that_the_time_column_contradicts_is_refused() {
    let tmp = TempDir::new("cdaq-rate");
    let dir = campaign(
        &tmp,
        &cdaq_manifest(1000.0, ""),
        &[("raw/cdaq.txt", cdaq(2))],
    );
    ingest_fails(
        &tmp,
        &dir,
        &["sample_rate_hz = 1000", "1024 Hz", "raw/cdaq.txt", "\"S1\""],
    );
}

#[test]
fn a_space_separated_file_read_with_commas_suggests_the_delimiter() {
    let tmp = TempDir::new("cdaq-delim");
    let m = format!(
        "{HEAD}\n{}{RUN}\n[[run.file]]\npath = \"raw/t.txt\"\nformat = \"csv-wide\"\n",
        sensor("S1", "strain", "µε", 100.0)
    );
    let text = "time  S1\n0.00  1.0\n0.01  2.0\n";
    let dir = campaign(&tmp, &m, &[("raw/t.txt", text.as_bytes().to_vec())]);
    ingest_fails(&tmp, &dir, &["raw/t.txt", "line 1", "delimiter = \" \""]);
}

#[test]
fn semicolons_decimal_commas_a_units_row_and_trailing_delimiters() {
    let tmp = TempDir::new("semicolon");
    let m = format!(
        "{HEAD}\n{}{}{RUN}\n[[run.file]]\npath = \"raw/s.csv\"\nformat = \"csv-wide\"\ndelimiter = \";\"\ndecimal = \",\"\nunits_row = true\nignore_columns = [\"T_panel\"]\n",
        sensor("S1", "strain", "µε", 100.0),
        sensor("D1", "deflection", "mm", 100.0)
    );
    let mut text = String::from("time;S1;D1;T_panel;\ns;µε;mm;°C;\n");
    for i in 0..300 {
        let _ = writeln!(text, "{},{:02};{},5;-{},25;21,5;", i / 100, i % 100, i, i);
    }
    let dir = campaign(&tmp, &m, &[("raw/s.csv", text.into_bytes())]);
    let (series, _) = read(&dir);
    assert_eq!(series[0].len(), 300);
    assert!(
        (series[0].value[2] - 2.5e-6).abs() < 1e-15,
        "{}",
        series[0].value[2]
    );
    assert!(
        (series[1].value[3] + 3.25e-3).abs() < 1e-12,
        "{}",
        series[1].value[3]
    );
    assert_eq!(series[0].log_time[1] - series[0].log_time[0], 10_000_000);
}

#[test]
fn comment_lines_are_skipped_anywhere_when_declared_and_named_when_not() {
    let tmp = TempDir::new("comments");
    let body = "time S1\n0.00 1\n0.01 2\n# operator note: truck on the bridge\n0.02 3\n0.03 4\n";
    let m = |extra: &str| {
        format!(
            "{HEAD}\n{}{RUN}\n[[run.file]]\npath = \"raw/t.txt\"\nformat = \"csv-wide\"\ndelimiter = \" \"\n{extra}",
            sensor("S1", "strain", "µε", 100.0)
        )
    };
    let dir = campaign(
        &tmp,
        &m("comment_prefix = \"#\"\n"),
        &[("raw/t.txt", body.as_bytes().to_vec())],
    );
    let (series, _) = read(&dir);
    assert_eq!(series[0].len(), 4);
    std::fs::write(dir.join("campaign.toml"), m("")).unwrap();
    ingest_fails(
        &tmp,
        &dir,
        &["raw/t.txt", "line 4", "comment_prefix = \"#\""],
    );
}

#[test]
fn ragged_rows_and_columns_past_the_last_are_named() {
    let tmp = TempDir::new("ragged");
    let mut text = String::from_utf8(cdaq(1)).unwrap();
    text = text.replacen("0.001953  ", "0.001953  1.0\n0.0019531  ", 1); // a short row
    let dir = campaign(
        &tmp,
        &cdaq_manifest(1024.0, ""),
        &[("raw/cdaq.txt", text.into_bytes())],
    );
    ingest_fails(
        &tmp,
        &dir,
        &["raw/cdaq.txt", "line 5", "expected 4 fields", "found 2"],
    );
    let tmp2 = TempDir::new("past-last");
    let m = cdaq_manifest(1024.0, "").replace("D1 = 4", "D1 = 9");
    let dir = campaign(&tmp2, &m, &[("raw/cdaq.txt", cdaq(1))]);
    ingest_fails(&tmp2, &dir, &["raw/cdaq.txt", "column 9", "has 4 columns"]);
}

#[test]
fn a_decimal_comma_in_a_comma_separated_file_is_named() {
    let tmp = TempDir::new("decimal-comma");
    let m = format!(
        "{HEAD}\n{}{RUN}\n[[run.file]]\npath = \"raw/t.csv\"\nformat = \"csv-wide\"\n",
        sensor("S1", "strain", "µε", 100.0)
    );
    let dir = campaign(
        &tmp,
        &m,
        &[("raw/t.csv", b"time,S1\n0,00,1,5\n0,01,2,5\n".to_vec())],
    );
    ingest_fails(&tmp, &dir, &["raw/t.csv", "line 2", "decimal comma"]);
    // Declaring decimal = "," with the comma delimiter is a manifest error.
    let m2 = m.replace(
        "format = \"csv-wide\"\n",
        "format = \"csv-wide\"\ndecimal = \",\"\n",
    );
    std::fs::write(dir.join("campaign.toml"), m2).unwrap();
    ingest_fails(
        &tmp,
        &dir,
        &["campaign.toml", "decimal", "another delimiter"],
    );
}

/// An NI LabVIEW Measurement file as the NI specification lays it out: file header, one
/// segment header, column names with `Comment`, tab-separated rows.
fn lvm(x_columns: &str, decimal: &str, n: usize) -> Vec<u8> {
    let mut s = format!(
        "LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\nDecimal_Separator\t{decimal}\nMulti_Headings\tNo\nX_Columns\t{x_columns}\nTime_Pref\tRelative\nOperator\ttest\nDate\t2026/05/03\nTime\t10:15:00.000000\n***End_of_Header***\t\n\t\nChannels\t2\t\nSamples\t{n}\t{n}\t\nDate\t2026/05/03\t2026/05/03\t\nTime\t10:15:00.000000\t10:15:00.000000\t\nX_Dimension\tTime\tTime\t\nX0\t0.0000000000000000E+0\t0.0000000000000000E+0\t\nDelta_X\t0.001000\t0.001000\t\n***End_of_Header***\t\t\t\n"
    );
    s.push_str(if x_columns == "One" {
        "X_Value\tS1\tD1\tComment\n"
    } else {
        "S1\tD1\tComment\n"
    });
    for i in 0..n {
        let t = format!("{:.6}", i as f64 * 1e-3);
        let row = format!("{:.3}\t{:.4}", i as f64 * 0.5, -(i as f64) * 0.01);
        let row = if x_columns == "One" {
            format!("{t}\t{row}")
        } else {
            row
        };
        let row = if decimal == "," {
            row.replace('.', ",")
        } else {
            row
        };
        s.push_str(&row);
        s.push_str(if i == 3 { "\tmarker\n" } else { "\n" });
    }
    s.into_bytes()
}

fn two_sensor_manifest(path: &str, format: &str, rate: f64, columns: &str) -> String {
    format!(
        "{HEAD}\n{}{}{RUN}\n[[run.file]]\npath = \"{path}\"\nformat = \"{format}\"\n{columns}",
        sensor("S1", "strain", "µε", rate),
        sensor("D1", "deflection", "mm", rate)
    )
}

#[test]
fn labview_lvm_with_and_without_an_x_column() {
    for (x, dec) in [("One", "."), ("No", ","), ("One", ",")] {
        let tmp = TempDir::new("lvm");
        let m = two_sensor_manifest("raw/t.lvm", "lvm", 1000.0, "");
        let dir = campaign(&tmp, &m, &[("raw/t.lvm", lvm(x, dec, 2000))]);
        let (series, _) = read(&dir);
        assert_eq!(series[0].len(), 2000, "X_Columns {x}");
        assert_eq!(
            series[0].log_time[7] - series[0].log_time[0],
            7_000_000,
            "X_Columns {x}"
        );
        assert!((series[0].value[4] - 2.0e-6).abs() < 1e-15, "S1 in SI");
        assert!((series[1].value[10] + 0.1e-3).abs() < 1e-12, "D1 in SI");
    }
    let tmp = TempDir::new("lvm-bad");
    let m = two_sensor_manifest("raw/t.lvm", "lvm", 1000.0, "");
    let mut bad = lvm("One", ".", 10);
    bad.splice(0..9, b"LabVIEW M".iter().copied().rev());
    let dir = campaign(&tmp, &m, &[("raw/t.lvm", bad)]);
    ingest_fails(&tmp, &dir, &["raw/t.lvm", "line 1", "LabVIEW Measurement"]);
}

/// An HBM catman ASCII export: metadata lines, channel names, units, tab-separated rows
/// with decimal commas.
fn catman(n: usize) -> Vec<u8> {
    let mut s = String::from("catman Easy/AP export\nFile\tC:\\data\\bridge.bin\nT0\t03.05.2026 10:15:00\n\nTime  1 - default sample rate\tSG_1\tLVDT_1\ns\tµm/m\tmm\n");
    for i in 0..n {
        let _ = writeln!(
            s,
            "{}\t{}\t{}",
            format!("{:.6}", i as f64 / 600.0).replace('.', ","),
            format!("{:.2}", i as f64).replace('.', ","),
            format!("{:.3}", -0.5).replace('.', ",")
        );
    }
    s.into_bytes()
}

#[test]
fn hbm_catman_ascii_export() {
    let tmp = TempDir::new("catman");
    let m = two_sensor_manifest(
        "raw/t.txt",
        "catman",
        600.0,
        "[run.file.columns]\nS1 = \"SG_1\"\nD1 = \"LVDT_1\"\n",
    );
    let dir = campaign(&tmp, &m, &[("raw/t.txt", catman(1200))]);
    let (series, _) = read(&dir);
    assert_eq!(series[0].len(), 1200);
    assert!(
        (series[0].value[6] - 6.0e-6).abs() < 1e-15,
        "{}",
        series[0].value[6]
    );
    assert!((series[1].value[0] + 0.5e-3).abs() < 1e-12);
    // By position too.
    let m = two_sensor_manifest(
        "raw/t.txt",
        "catman",
        600.0,
        "[run.file.columns]\nS1 = 2\nD1 = 3\n",
    );
    std::fs::write(dir.join("campaign.toml"), m).unwrap();
    assert_eq!(read(&dir).0[1].len(), 1200);
}

/// A Campbell TOB1 file by the LoggerNet layout: five quoted, comma-separated ASCII header
/// lines ended by CR LF, then binary records: SECONDS, NANOSECONDS, RECORD (ULONG, LSB
/// first), S1 (IEEE4, LSB first), D1 (FP2, MSB first).
fn tob1(n: usize) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(b"\"TOB1\",\"Bridge\",\"CR1000X\",\"1234\",\"CR1000X.Std.05\",\"CPU:test.CR1X\",\"4321\",\"Fast\"\r\n");
    b.extend_from_slice(b"\"SECONDS\",\"NANOSECONDS\",\"RECORD\",\"S1\",\"D1\"\r\n");
    b.extend_from_slice(b"\"SECONDS\",\"NANOSECONDS\",\"RN\",\"ue\",\"mm\"\r\n");
    b.extend_from_slice(b"\"\",\"\",\"\",\"Smp\",\"Smp\"\r\n");
    b.extend_from_slice(b"\"ULONG\",\"ULONG\",\"ULONG\",\"IEEE4\",\"FP2\"\r\n");
    // 2026-05-03T10:15:00 local (+02:00) = 08:15:00 UTC; seconds since 1990-01-01.
    let utc = 1_777_796_100i64;
    let local_since_1990 = (utc + 7200 - 631_152_000) as u32;
    for i in 0..n as u32 {
        let ns = (i % 100) * 10_000_000;
        let s = local_since_1990 + i / 100;
        b.extend_from_slice(&s.to_le_bytes());
        b.extend_from_slice(&ns.to_le_bytes());
        b.extend_from_slice(&(1000 + i).to_le_bytes());
        b.extend_from_slice(&(i as f32 * 0.25).to_le_bytes());
        b.extend_from_slice(
            &bridgebounds::ingest::tob1::to_fp2(-(i as f64 % 50.0) * 0.1).to_be_bytes(),
        );
    }
    b
}

#[test]
fn campbell_tob1_by_the_documented_layout() {
    let tmp = TempDir::new("tob1");
    let m = two_sensor_manifest("raw/t.dat", "tob1", 100.0, "");
    let dir = campaign(&tmp, &m, &[("raw/t.dat", tob1(500))]);
    let (series, _) = read(&dir);
    assert_eq!(series[0].len(), 500);
    assert_eq!(
        series[0].log_time[0], 1_777_796_100_000_000_000,
        "local clock at +02:00 → UTC"
    );
    assert_eq!(series[0].log_time[1] - series[0].log_time[0], 10_000_000);
    assert!((series[0].value[8] - 2.0e-6).abs() < 1e-15);
    assert!(
        (series[1].value[7] + 0.7e-3).abs() < 1e-12,
        "{}",
        series[1].value[7]
    );
    assert_eq!(series[0].sequence[3], 1003, "RECORD is the sequence");
}

#[test]
fn tob1_with_a_wrong_magic_or_truncated_names_the_byte_offset() {
    let tmp = TempDir::new("tob1-magic");
    let m = two_sensor_manifest("raw/t.dat", "tob1", 100.0, "");
    let mut bad = tob1(10);
    bad[1] = b'X';
    let dir = campaign(&tmp, &m, &[("raw/t.dat", bad)]);
    ingest_fails(&tmp, &dir, &["raw/t.dat", "byte offset 0", "TOB1"]);
    let tmp2 = TempDir::new("tob1-trunc");
    let full = tob1(10);
    let header = full.len() - 10 * 18;
    let cut = full[..full.len() - 5].to_vec();
    let dir = campaign(&tmp2, &m, &[("raw/t.dat", cut)]);
    let expect = format!("byte offset {}", header + 9 * 18);
    ingest_fails(
        &tmp2,
        &dir,
        &[
            "raw/t.dat",
            &expect,
            "truncated",
            "record 10 has 13 of its 18 bytes",
        ],
    );
}

/// A day of logging at 4 Hz (time S1 S2, space-separated, relative seconds) with five
/// crossings, noise and a slow thermal drift.
fn day(crossings: &[f64]) -> Vec<u8> {
    let mut s = String::from("time S1 S2\n");
    let mut r = Lcg(11);
    for i in 0..24 * 3600 * 4 {
        let t = i as f64 / 4.0;
        let drift = 150.0 * (2.0 * std::f64::consts::PI * t / 86_400.0).sin();
        let resp: f64 = crossings
            .iter()
            .map(|&c| {
                if (t - c).abs() < 4.0 {
                    1.0 - ((t - c) / 4.0).powi(2)
                } else {
                    0.0
                }
            })
            .sum();
        let _ = writeln!(
            s,
            "{t:.2} {:.2} {:.2}",
            drift + 90.0 * resp + 2.0 * r.noise(),
            0.5 * drift + 50.0 * resp + 2.0 * r.noise()
        );
    }
    s.into_bytes()
}

/// Replaces every TODO the engineer would fill in a skeleton written by `init`.
fn fill_todos(text: &str) -> String {
    text.lines()
        .map(|l| {
            let key = l.split(" = ").next().unwrap_or("");
            if !l.contains("\"TODO") {
                return l.to_string();
            }
            match key {
                "girder" | "span" => format!("{key} = 1"),
                "x" => "x = \"5 m\"".into(),
                "y" => "y = \"1 m\"".into(),
                "kind" => "kind = \"strain\"".into(),
                "unit" => "unit = \"µε\"".into(),
                "lane" => "lane = \"1.8 m\"".into(),
                "direction" => "direction = \"increasing-x\"".into(),
                "speed" => "speed = \"10 m/s\"".into(),
                "start" => "start = \"2026-05-03T00:00:00+02:00\"".into(),
                "model" if l.contains("bridge") => "model = \"bridge.toml\"".into(),
                "model" => "model = \"truck.toml\"".into(),
                _ => l.to_string(),
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn a_day_long_record_with_five_crossings_gives_five_runs() {
    let tmp = TempDir::new("day");
    let crossings = [3_600.5, 20_000.0, 41_000.25, 60_000.0, 80_000.0];
    let dir = campaign(&tmp, "", &[("raw/day.txt", day(&crossings))]);
    std::fs::remove_file(dir.join("campaign.toml")).unwrap();
    let o = bridgebounds(&[
        "init",
        dir.to_str().unwrap(),
        "--detect",
        "S1",
        "--threshold",
        "30",
        "--pre",
        "10",
        "--post",
        "10",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{}\n{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("5 run(s) detected"), "{stdout}");
    let skeleton = std::fs::read_to_string(dir.join("campaign.toml")).unwrap();
    assert_eq!(skeleton.matches("[[run]]").count(), 5, "{skeleton}");
    assert_eq!(skeleton.matches("[[record]]").count(), 1);
    assert!(skeleton.contains("sample_rate_hz = 4"), "{skeleton}");
    assert!(skeleton.contains("delimiter = \" \""));
    // Until the TODOs are filled, ingest refuses the skeleton and names a line.
    ingest_fails(&tmp, &dir, &["campaign.toml", "line"]);
    std::fs::write(dir.join("campaign.toml"), fill_todos(&skeleton)).unwrap();
    let c = Campaign::load(&dir).expect("filled skeleton parses");
    let data =
        bridgebounds::ingest::read_campaign(&c, &bridgebounds::progress::Silent).expect("ingest");
    assert_eq!(data.runs.len(), 5);
    for (r, &tc) in data.runs.iter().zip(&crossings) {
        let from =
            (r.sensors["S1"].first_ns as f64 - c.manifest.records[0].start.unix_ns() as f64) / 1e9;
        let to =
            (r.sensors["S1"].last_ns as f64 - c.manifest.records[0].start.unix_ns() as f64) / 1e9;
        assert!(
            from < tc - 10.0 && from > tc - 16.0,
            "{}: {from}..{to} around {tc}",
            r.id
        );
        assert!(
            to > tc + 10.0 && to < tc + 16.0,
            "{}: {from}..{to} around {tc}",
            r.id
        );
        assert_eq!(r.sensors["S1"].samples, r.sensors["S2"].samples);
    }
    // The summed response finds the same five.
    std::fs::remove_file(dir.join("campaign.toml")).unwrap();
    let o = bridgebounds(&[
        "init",
        dir.to_str().unwrap(),
        "--detect",
        "sum",
        "--threshold",
        "40",
    ]);
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("5 run(s) detected"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

/// The bundled campaign's directory holds an ERD road profile beside the loggers' files:
/// `init` must not read it as data (it failed on its header), and names it in a
/// `[[road_profile]]` entry.
#[test]
fn init_leaves_road_profiles_to_the_road_profile_table() {
    let tmp = TempDir::new("init-erd");
    let dir = tmp.join("c");
    crate::support::copy_dir(
        &crate::support::root().join("recordings/cypress-bayou"),
        &dir,
    );
    std::fs::remove_file(dir.join("campaign.toml")).unwrap();
    let o = bridgebounds(&["init", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = std::fs::read_to_string(dir.join("campaign.toml")).unwrap();
    assert_eq!(s.matches("[[run]]").count(), 4, "{s}");
    assert!(!s.contains("lane1.erd\"\nformat = \"csv"), "{s}");
    assert!(
        s.contains("[[road_profile]]\npath = \"profile/lane1.erd\"\nformat = \"erd\""),
        "{s}"
    );
    toml::from_str::<toml::Value>(&s).expect("the skeleton is TOML");
}

#[test]
fn init_sniffs_the_cdaq_layout_and_refuses_to_overwrite() {
    let tmp = TempDir::new("init-cdaq");
    let dir = campaign(
        &tmp,
        "",
        &[
            ("raw/cdaq.txt", cdaq(3)),
            ("raw/t.dat", tob1(300)),
            ("raw/t.lvm", lvm("One", ".", 500)),
        ],
    );
    std::fs::remove_file(dir.join("campaign.toml")).unwrap();
    let o = bridgebounds(&["init", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = std::fs::read_to_string(dir.join("campaign.toml")).unwrap();
    for needle in [
        "header = false",
        "comment_prefix = \"#\"",
        "delimiter = \" \"",
        "time_column = 1",
        "sample_rate_hz = 1024",
        "format = \"tob1\"",
        "sample_rate_hz = 100",
        "format = \"lvm\"",
        "sample_rate_hz = 1000",
        "kind = \"strain\"",
        "unit = \"ue\"",
    ] {
        assert!(s.contains(needle), "skeleton lacks {needle:?}:\n{s}");
    }
    assert_eq!(s.matches("[[run]]").count(), 3);
    let again = bridgebounds(&["init", dir.to_str().unwrap()]);
    assert_eq!(
        again.status.code(),
        Some(2),
        "an existing manifest is not overwritten without --force"
    );
    // The filled skeleton ingests the three files.
    std::fs::write(dir.join("campaign.toml"), fill_todos(&s)).unwrap();
    let (_, runs) = read(&dir);
    assert_eq!(runs.len(), 3);
}

#[test]
fn runs_cut_from_a_record_by_windows() {
    let tmp = TempDir::new("windows");
    let m = format!(
        "{HEAD}\n{}{}[[record]]\nid = \"day\"\nstart = \"2026-05-03T00:00:00+02:00\"\n[[record.file]]\npath = \"raw/day.txt\"\nformat = \"csv-wide\"\ndelimiter = \" \"\n\n[[run]]\nid = \"a\"\nlane = \"1.8 m\"\ndirection = \"increasing-x\"\nspeed = \"10 m/s\"\nrecord = \"day\"\nwindow = [\"3590 s\", \"3610 s\"]\n\n[[run]]\nid = \"b\"\nlane = \"1.8 m\"\ndirection = \"decreasing-x\"\nspeed = \"10 m/s\"\nrecord = \"day\"\nwindow = [\"2026-05-03T05:33:10+02:00\", \"2026-05-03T05:33:30+02:00\"]\n",
        sensor("S1", "strain", "µε", 4.0),
        sensor("S2", "strain", "µε", 4.0)
    );
    let dir = campaign(&tmp, &m, &[("raw/day.txt", day(&[3600.0, 20_000.0]))]);
    let c = Campaign::load(&dir).unwrap();
    assert_eq!(
        c.manifest.runs[1].start.unix_ns(),
        c.manifest.records[0].start.unix_ns() + 19_990 * 1_000_000_000
    );
    let data = bridgebounds::ingest::read_campaign(&c, &bridgebounds::progress::Silent).unwrap();
    assert_eq!(
        data.runs[0].sensors["S1"].samples, 81,
        "20 s at 4 Hz, both ends"
    );
    assert_eq!(data.series[0].len(), 162);
    let attached = data
        .files
        .iter()
        .filter(|f| f.name == "raw/day.txt")
        .count();
    assert_eq!(attached, 1, "the record's file is attached once");
    // A window without a record, and a record without a window, are manifest errors.
    std::fs::write(
        dir.join("campaign.toml"),
        m.replacen("record = \"day\"\n", "", 1),
    )
    .unwrap();
    ingest_fails(&tmp, &dir, &["campaign.toml", "window", "record = "]);
    std::fs::write(
        dir.join("campaign.toml"),
        m.replacen("window = [\"3590 s\", \"3610 s\"]\n", "", 1),
    )
    .unwrap();
    ingest_fails(&tmp, &dir, &["campaign.toml", "needs window"]);
}
