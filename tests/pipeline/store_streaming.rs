//! The reader over a file reads it by offset, one chunk at a time (issue 11, item 5): after
//! opening (whose CRC pass streams the whole file once), a run's window of every sensor
//! reads only the chunks that meet it, and one sensor's series never reads the raw-file
//! attachments; every result equals the in-memory reader's. A writer copying from it streams
//! the attachments and refuses one whose bytes no longer match their CRC. A growing file
//! (`watch`'s record) is attached as the prefix that was parsed, refused when that prefix
//! changed.

use crate::support::*;
use bridgebounds::store::{CampaignReader, CampaignWriter, FileSource, RandomAccess};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// The bundled campaign with 5 minutes of quiet 100 Hz rows recorded before run 1 (the
/// run's first reading repeated), ingested: a file of many chunks, most of them before
/// the runs.
fn long_campaign(tmp: &TempDir) -> PathBuf {
    let root = crate::support::root();
    let dir = tmp.join("campaign");
    copy_dir(&root.join("recordings/cypress-bayou"), &dir);
    let raw = dir.join("raw/run1_deflection.dat");
    let text = std::fs::read_to_string(&raw).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let first = lines[4];
    let values = &first[first.find(',').unwrap() + 1..];
    let values = &values[values.find(',').unwrap()..];
    let n: u64 = 30_000;
    let run_start_cs: u64 = (10 * 3600 + 15 * 60) * 100;
    let mut out = String::new();
    for l in &lines[..4] {
        out.push_str(l);
        out.push('\n');
    }
    for k in 0..n {
        let cs = run_start_cs - n + k;
        let (h, m, s, c) = (cs / 360_000, cs / 6000 % 60, cs / 100 % 60, cs % 100);
        out.push_str(&format!(
            "\"2026-05-03 {h:02}:{m:02}:{s:02}.{c:02}\",{k}{values}\n"
        ));
    }
    for l in &lines[4..] {
        out.push_str(l);
        out.push('\n');
    }
    std::fs::write(&raw, out).unwrap();
    let mcap = tmp.join("long.mcap");
    bridgebounds::ingest::ingest(&dir, &mcap, &bridgebounds::progress::Silent).unwrap();
    mcap
}

/// A file source that counts the bytes read from it.
struct Counting {
    inner: FileSource,
    read: AtomicU64,
}

impl RandomAccess for Counting {
    fn len(&self) -> u64 {
        self.inner.len()
    }

    fn read_exact_at(&self, buf: &mut [u8], offset: u64) -> std::io::Result<()> {
        self.read.fetch_add(buf.len() as u64, Ordering::Relaxed);
        self.inner.read_exact_at(buf, offset)
    }
}

fn same_series(a: &bridgebounds::store::SensorSeries, b: &bridgebounds::store::SensorSeries) {
    assert_eq!(a.sensor_id, b.sensor_id);
    assert_eq!(a.log_time, b.log_time);
    assert_eq!(a.flags, b.flags);
    assert_eq!(a.sequence, b.sequence);
    assert_eq!(a.value.len(), b.value.len());
    for (x, y) in a.value.iter().zip(&b.value) {
        assert!(x == y || (x.is_nan() && y.is_nan()), "{x} vs {y}");
    }
}

#[test]
fn a_reader_over_the_file_reads_only_what_is_asked_and_equals_the_in_memory_one() {
    let tmp = TempDir::new("streaming");
    let input = long_campaign(&tmp);
    let bytes = std::fs::read(&input).unwrap();
    let size = bytes.len() as u64;
    let src = Arc::new(Counting {
        inner: FileSource::open(&input).unwrap(),
        read: AtomicU64::new(0),
    });
    let r = CampaignReader::from_source(&input, src.clone()).unwrap();
    let opened = src.read.swap(0, Ordering::Relaxed);
    let mem = CampaignReader::from_bytes(&input, bytes).unwrap();

    // One sensor's series: the chunks, not the raw files attached to the campaign.
    let id = r.manifest().sensors[0].id.clone();
    let one = r.sensor_series(&id).unwrap();
    let for_one = src.read.swap(0, Ordering::Relaxed);
    same_series(&one, &mem.sensor_series(&id).unwrap());
    let attached: u64 = r
        .attachment_names()
        .iter()
        .map(|n| r.attachment(n).unwrap().unwrap().len() as u64)
        .sum();
    src.read.store(0, Ordering::Relaxed);
    assert!(
        for_one <= size - attached,
        "one sensor read {for_one} of {size} bytes ({attached} are attachments)"
    );

    // One run's window of every sensor: only the chunks that meet it.
    let run = &r.runs()[0];
    let w = [(run.start_ns, run.end_ns.saturating_add(1))];
    let got = r.sensor_windows(&w).unwrap();
    let for_window = src.read.swap(0, Ordering::Relaxed);
    let want = mem.sensor_windows(&w).unwrap();
    for (g, m) in got[0].iter().zip(&want[0]) {
        same_series(g, m);
    }
    assert!(
        got[0].iter().any(|s| !s.is_empty()),
        "the run's window holds samples"
    );
    assert!(
        for_window * 4 < for_one,
        "a run's window read {for_window} bytes, all of one sensor {for_one}"
    );
    eprintln!(
        "file {size} B: open {opened} B, one sensor {for_one} B, one run's window {for_window} B"
    );

    // Everything else the same as the in-memory reader.
    for (a, b) in r
        .all_sensor_series()
        .unwrap()
        .iter()
        .zip(&mem.all_sensor_series().unwrap())
    {
        same_series(a, b);
    }
    assert_eq!(r.runs(), mem.runs());
    assert_eq!(r.metadata_records(), mem.metadata_records());
    assert_eq!(r.manifest_text(), mem.manifest_text());
    assert_eq!(r.road_profile().unwrap(), mem.road_profile().unwrap());
    for n in r.attachment_names() {
        assert_eq!(
            r.attachment(&n).unwrap(),
            mem.attachment(&n).unwrap(),
            "{n}"
        );
    }
    assert_eq!(r.verify().unwrap(), mem.verify().unwrap());
    assert_eq!(r.file_len(), size);
}

#[test]
fn a_copy_streams_attachments_and_refuses_one_changed_after_opening() {
    let tmp = TempDir::new("streaming-copy");
    let input = ingest_fixture(&tmp);
    let good = std::fs::read(&input).unwrap();

    // A copy read from the file equals a copy read from memory, byte for byte.
    let from_file = tmp.join("from-file.mcap");
    let from_mem = tmp.join("from-mem.mcap");
    for (reader, out) in [
        (CampaignReader::open(&input).unwrap(), &from_file),
        (
            CampaignReader::from_bytes(&input, good.clone()).unwrap(),
            &from_mem,
        ),
    ] {
        let mut w = CampaignWriter::create(out, std::slice::from_ref(&input)).unwrap();
        w.copy_from(&reader).unwrap();
        w.finish().unwrap();
    }
    assert_eq!(
        std::fs::read(&from_file).unwrap(),
        std::fs::read(&from_mem).unwrap()
    );
    CampaignReader::open_verified(&from_file).unwrap();

    // The input changes (same size) after it was opened: the copy of the changed attachment
    // fails on its CRC and no output is left.
    let r = CampaignReader::open(&input).unwrap();
    let summary = mcap::Summary::read(&good).unwrap().unwrap();
    let ai = summary
        .attachment_indexes
        .iter()
        .max_by_key(|a| a.data_size)
        .unwrap();
    let mut changed = good.clone();
    let at = (ai.offset + ai.length - 4 - ai.data_size / 2) as usize;
    changed[at] ^= 0x20;
    std::fs::write(&input, &changed).unwrap();
    let out = tmp.join("changed.mcap");
    let mut w = CampaignWriter::create(&out, std::slice::from_ref(&input)).unwrap();
    w.copy_from(&r).unwrap();
    let e = w.finish().unwrap_err();
    assert!(e.is_invalid_data(), "{e}");
    assert!(e.to_string().contains("CRC"), "{e}");
    assert!(!out.exists(), "no partial output");
}

/// The attachment's bytes of `name` in the MCAP file `path`.
fn attachment_bytes(path: &std::path::Path, name: &str) -> Vec<u8> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let ai = summary
        .attachment_indexes
        .iter()
        .find(|a| a.name == name)
        .unwrap();
    mcap::read::attachment(&bytes, ai)
        .unwrap()
        .data
        .into_owned()
}

#[test]
fn a_growing_file_is_attached_as_the_prefix_that_was_parsed_and_refused_when_it_changed() {
    let tmp = TempDir::new("streaming-prefix");
    let raw = tmp.join("day.csv");
    let parsed = b"time,a\n0.00,1\n0.01,2\n".to_vec();
    std::fs::write(&raw, &parsed).unwrap();
    let expected = (parsed.len() as u64, crc32fast::hash(&parsed));
    // The logger goes on appending after the bytes were parsed.
    let mut grown = parsed.clone();
    grown.extend_from_slice(b"0.02,3\n0.03,");
    std::fs::write(&raw, &grown).unwrap();
    let out = tmp.join("prefix.mcap");
    let inputs = std::slice::from_ref(&raw);
    let mut w = CampaignWriter::create(&out, inputs).unwrap();
    w.attach_prefix_from_file("raw/day.csv", "text/csv", 0, &raw, expected)
        .unwrap();
    w.finish().unwrap();
    assert_eq!(
        attachment_bytes(&out, "raw/day.csv"),
        parsed,
        "the bytes parsed"
    );
    // A file of its own must still be as parsed: grown, it is refused.
    let exact = tmp.join("exact.mcap");
    let mut w = CampaignWriter::create(&exact, inputs).unwrap();
    let e = w
        .attach_now_from_file("raw/day.csv", "text/csv", 0, &raw, expected)
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("changed while it was being ingested"),
        "{e}"
    );
    drop(w);
    assert!(!exact.exists(), "no partial output");
    // The parsed bytes rewritten in place (same length): the prefix no longer has the CRC.
    let mut rewritten = grown.clone();
    rewritten[8] = b'9';
    std::fs::write(&raw, &rewritten).unwrap();
    let again = tmp.join("again.mcap");
    let mut w = CampaignWriter::create(&again, inputs).unwrap();
    let e = w
        .attach_prefix_from_file("raw/day.csv", "text/csv", 0, &raw, expected)
        .unwrap_err();
    assert!(e.to_string().contains("CRC"), "{e}");
    drop(w);
    assert!(!again.exists(), "no partial output");
    // Shorter than what was parsed (truncated): refused.
    std::fs::write(&raw, &parsed[..10]).unwrap();
    let mut w = CampaignWriter::create(&again, inputs).unwrap();
    let e = w
        .attach_prefix_from_file("raw/day.csv", "text/csv", 0, &raw, expected)
        .unwrap_err();
    assert!(e.to_string().contains("bytes"), "{e}");
}
