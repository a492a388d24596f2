//! Bad input through the command line: each case must exit with code 2, name the file and
//! the line or field with what was expected and found, write no output (not even a
//! temporary file), and leave every input byte for byte as it was.

use crate::support::*;

#[test]
fn missing_column() {
    let tmp = TempDir::new("bad-missing-col");
    let dir = copy_fixture(&tmp);
    edit(
        &dir.join("campaign.toml"),
        "\"G3-D\" = \"Defl(3)\"",
        "\"G3-D\" = \"Defl(9)\"",
    );
    ingest_fails(
        &tmp,
        &dir,
        &[
            "raw/run1_deflection.dat: line 2:",
            "missing column \"Defl(9)\" for sensor \"G3-D\"",
            "Defl(3)",
        ],
    );
}

#[test]
fn extra_column_not_in_manifest() {
    let tmp = TempDir::new("bad-extra-col");
    let dir = copy_fixture(&tmp);
    edit(
        &dir.join("campaign.toml"),
        "ignore_columns = [\"temp_C\"]",
        "ignore_columns = []",
    );
    ingest_fails(
        &tmp,
        &dir,
        &[
            "raw/run1_strain.csv: line 2:",
            "column \"temp_C\" is not a sensor in the manifest",
            "ignore_columns",
        ],
    );
}

#[test]
fn row_with_missing_field() {
    let tmp = TempDir::new("bad-row");
    let dir = copy_fixture(&tmp);
    edit(
        &dir.join("raw/run1_strain.csv"),
        "\n0.05,",
        "\n0.05,1.0,21.5\n0.055,",
    );
    ingest_fails(
        &tmp,
        &dir,
        &[
            "raw/run1_strain.csv: line 8:",
            "expected 4 fields",
            "found 3",
        ],
    );
}

#[test]
fn sensor_in_data_but_not_in_manifest() {
    let tmp = TempDir::new("bad-unknown-sensor");
    let dir = copy_fixture(&tmp);
    edit(&dir.join("raw/run2_all.csv"), "-05:00,D2,", "-05:00,D7,");
    ingest_fails(
        &tmp,
        &dir,
        &[
            "raw/run2_all.csv: line 3:",
            "sensor \"D7\" in the data is not in the manifest",
            "D1",
        ],
    );
}

#[test]
fn sensor_in_manifest_but_not_in_data() {
    let tmp = TempDir::new("bad-no-data");
    let dir = copy_fixture(&tmp);
    edit(
        &dir.join("campaign.toml"),
        "[[run]]\nid = \"run1\"",
        "[[sensor]]\nid = \"G4-D\"\nkind = \"deflection\"\ngirder = 4\nspan = 3\nx = 8.382\ny = 6.39\nunit = \"mm\"\nsample_rate_hz = 50\n\n[[run]]\nid = \"run1\"",
    );
    ingest_fails(
        &tmp,
        &dir,
        &[
            "campaign.toml: run \"run1\"",
            "sensor \"G4-D\" is in the manifest but in none of the run's files",
            "missing_sensors",
        ],
    );
}

#[test]
fn unknown_unit() {
    let tmp = TempDir::new("bad-unit");
    let dir = copy_fixture(&tmp);
    edit(
        &dir.join("campaign.toml"),
        "unit = \"ue\"",
        "unit = \"furlong\"",
    );
    ingest_fails(
        &tmp,
        &dir,
        &[
            "campaign.toml",
            "line 83",
            "unknown unit \"furlong\"",
            "mm",
            "µε",
        ],
    );
}

#[test]
fn unit_of_the_wrong_kind() {
    let tmp = TempDir::new("bad-unit-kind");
    let dir = copy_fixture(&tmp);
    edit(&dir.join("campaign.toml"), "unit = \"ue\"", "unit = \"mm\"");
    ingest_fails(
        &tmp,
        &dir,
        &[
            "campaign.toml: line",
            "sensor[4] (\"G2-S\").unit",
            "a strain sensor needs a unit of strain",
        ],
    );
}

#[test]
fn run_without_speed() {
    let tmp = TempDir::new("bad-speed");
    let dir = copy_fixture(&tmp);
    edit(&dir.join("campaign.toml"), "speed = \"64.4 km/h\"\n", "");
    ingest_fails(
        &tmp,
        &dir,
        &["campaign.toml", "line", "missing field `speed`"],
    );
}

#[test]
fn speed_without_unit() {
    let tmp = TempDir::new("bad-speed-unit");
    let dir = copy_fixture(&tmp);
    edit(
        &dir.join("campaign.toml"),
        "speed = \"64.4 km/h\"",
        "speed = 64.4",
    );
    ingest_fails(
        &tmp,
        &dir,
        &[
            "campaign.toml",
            "expected a speed with its unit",
            "64.4",
            "km/h",
        ],
    );
}

#[test]
fn unknown_manifest_key() {
    let tmp = TempDir::new("bad-key");
    let dir = copy_fixture(&tmp);
    edit(
        &dir.join("campaign.toml"),
        "sample_rate_hz = 100\nfibre",
        "sample_rate_hz = 100\ncolour = \"red\"\nfibre",
    );
    ingest_fails(
        &tmp,
        &dir,
        &["campaign.toml", "line", "unknown field `colour`"],
    );
}

#[test]
fn time_not_increasing() {
    let tmp = TempDir::new("bad-time");
    let dir = copy_fixture(&tmp);
    edit(&dir.join("raw/run1_strain.csv"), "\n0.11,", "\n0.10,");
    ingest_fails(
        &tmp,
        &dir,
        &[
            "raw/run1_strain.csv: line 14:",
            "time is not increasing",
            "\"0.10\" is equal to the previous sample (line 13)",
        ],
    );
    let tmp = TempDir::new("bad-time-toa5");
    let dir = copy_fixture(&tmp);
    edit(
        &dir.join("raw/run1_deflection.dat"),
        "\"2026-05-03 10:15:00.10\"",
        "\"2026-05-03 10:14:00.10\"",
    );
    ingest_fails(
        &tmp,
        &dir,
        &[
            "raw/run1_deflection.dat: line 10:",
            "before the previous sample (line 9)",
        ],
    );
}

#[test]
fn not_a_number() {
    let tmp = TempDir::new("bad-number");
    let dir = copy_fixture(&tmp);
    edit(
        &dir.join("raw/run1_deflection.dat"),
        ",1003,",
        ",1003,1.2.3,",
    );
    // One more field than the header: caught as a field-count error naming the line.
    ingest_fails(
        &tmp,
        &dir,
        &["raw/run1_deflection.dat: line 8:", "expected 6 fields"],
    );
    let tmp = TempDir::new("bad-number-2");
    let dir = copy_fixture(&tmp);
    let p = dir.join("raw/run1_deflection.dat");
    let s = std::fs::read_to_string(&p).unwrap();
    let line8 = s.split("\r\n").nth(7).unwrap().to_string();
    let mut f: Vec<&str> = line8.split(',').collect();
    f[2] = "oops";
    std::fs::write(&p, s.replacen(&line8, &f.join(","), 1)).unwrap();
    ingest_fails(
        &tmp,
        &dir,
        &[
            "raw/run1_deflection.dat: line 8:",
            "column \"Defl(1)\": expected a number, NAN or INF; found \"oops\"",
        ],
    );
}

#[test]
fn not_a_toa5_file() {
    let tmp = TempDir::new("bad-toa5");
    let dir = copy_fixture(&tmp);
    edit(&dir.join("raw/run1_deflection.dat"), "\"TOA5\"", "\"TOB1\"");
    ingest_fails(
        &tmp,
        &dir,
        &[
            "raw/run1_deflection.dat: line 1:",
            "expected a TOA5 file",
            "TOB1",
        ],
    );
}

#[test]
fn missing_raw_file() {
    let tmp = TempDir::new("bad-missing-file");
    let dir = copy_fixture(&tmp);
    std::fs::remove_file(dir.join("raw/run2_all.csv")).unwrap();
    ingest_fails(
        &tmp,
        &dir,
        &[
            "campaign.toml: line",
            "run[1].file[0].path",
            "\"raw/run2_all.csv\" does not exist",
        ],
    );
}

#[test]
fn truncated_erd_profile() {
    let tmp = TempDir::new("bad-erd");
    let dir = copy_fixture(&tmp);
    let p = dir.join("profile/lane1.erd");
    let s = std::fs::read_to_string(&p).unwrap();
    let kept: Vec<&str> = s.lines().take(s.lines().count() - 10).collect();
    std::fs::write(&p, kept.join("\n")).unwrap();
    ingest_fails(
        &tmp,
        &dir,
        &[
            "profile/lane1.erd",
            "expected 320 numbers after END",
            "found 300",
        ],
    );
}

#[test]
fn binary_erd_profile() {
    let tmp = TempDir::new("bad-erd-bin");
    let dir = copy_fixture(&tmp);
    let p = dir.join("profile/lane1.erd");
    let s = std::fs::read_to_string(&p).unwrap();
    let header: String = s.lines().take(8).map(|l| format!("{l}\n")).collect();
    std::fs::write(&p, header).unwrap();
    std::fs::write(dir.join("profile/lane1.bin"), [0u8; 64]).unwrap();
    ingest_fails(
        &tmp,
        &dir,
        &[
            "profile/lane1.erd: line 8:",
            "binary ERD data",
            "not supported",
        ],
    );
}

#[test]
fn erd_channel_out_of_range() {
    let tmp = TempDir::new("bad-erd-chan");
    let dir = copy_fixture(&tmp);
    edit(&dir.join("campaign.toml"), "channel = 2", "channel = 3");
    ingest_fails(
        &tmp,
        &dir,
        &[
            "profile/lane1.erd",
            "track \"lane1-right\": channel 3 requested but the file has 2 channel(s)",
        ],
    );
}

#[test]
fn runs_overlapping_in_time() {
    let tmp = TempDir::new("bad-overlap");
    let dir = copy_fixture(&tmp);
    edit(
        &dir.join("campaign.toml"),
        "start = \"2026-05-03T10:15:00-05:00\"",
        "start = \"2026-05-03T10:29:59.5-05:00\"",
    );
    ingest_fails(
        &tmp,
        &dir,
        &["run \"run2\"", "sensor \"G1-S\"", "runs overlap in time"],
    );
}

#[test]
fn output_must_not_be_an_input() {
    let tmp = TempDir::new("bad-overwrite");
    let dir = copy_fixture(&tmp);
    let before = snapshot(&dir);
    let target = dir.join("raw/run1_strain.csv");
    let o = bridgebounds(&[
        "ingest",
        dir.to_str().unwrap(),
        "-o",
        target.to_str().unwrap(),
    ]);
    // Without --force the existing file is refused as an existing output…
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--force"), "{stderr}");
    // …and with --force it is still refused, as an input.
    let o = bridgebounds(&[
        "ingest",
        dir.to_str().unwrap(),
        "-o",
        target.to_str().unwrap(),
        "--force",
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("refusing to write") && stderr.contains("run1_strain.csv"),
        "{stderr}"
    );
    assert_eq!(
        snapshot(&dir),
        before,
        "inputs unchanged, no temporary files"
    );
}

#[test]
fn info_on_bad_mcap_files() {
    let tmp = TempDir::new("bad-info");
    let good = ingest_fixture(&tmp);
    let bytes = std::fs::read(&good).unwrap();
    let cut = tmp.join("truncated.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let o = bridgebounds(&["info", cut.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("truncated.mcap") && stderr.contains("truncated"),
        "{stderr}"
    );

    let text = tmp.join("text.mcap");
    std::fs::write(&text, "time,value\n0,1\n").unwrap();
    let o = bridgebounds(&["info", text.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));

    // A flipped byte in an attachment: nothing is decoded from a file whose CRCs fail, so
    // info and info --verify both refuse it as corrupted, naming the CRC.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let a = summary
        .attachment_indexes
        .iter()
        .find(|a| a.name == "raw/run1_strain.csv")
        .unwrap();
    let mut bad = bytes.clone();
    bad[(a.offset + a.length / 2) as usize] ^= 1;
    let flipped = tmp.join("flipped.mcap");
    std::fs::write(&flipped, &bad).unwrap();
    let o = bridgebounds(&["info", flipped.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("data section CRC failed"), "{stderr}");
    let o = bridgebounds(&["info", "--verify", flipped.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("corrupted MCAP") && stderr.contains("CRC"),
        "{stderr}"
    );
}
