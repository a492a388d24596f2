//! The store API a later stage uses: copy a campaign file, add bounds channels and
//! metadata, read them back; refuse to overwrite inputs; detect corrupted files by CRC.

use crate::support::*;
use bridgebounds::store::{
    verify_bytes, BoundsSample, BoundsSeries, CampaignReader, CampaignWriter, FileInfo, StoreError,
};
use std::collections::BTreeMap;

#[test]
fn copy_from_then_add_bounds_and_metadata() {
    let tmp = TempDir::new("copy");
    let input = ingest_fixture(&tmp);
    let input_bytes = std::fs::read(&input).unwrap();
    let r = CampaignReader::open(&input).unwrap();
    let out = tmp.join("fixture.bounds.mcap");

    let mut w = CampaignWriter::create(&out, std::slice::from_ref(&input)).unwrap();
    let copied = w.copy_from(&r).unwrap();
    assert_eq!(copied, FileInfo::read(&input).unwrap().messages);
    let measured = r.sensor_series("G1-D").unwrap();
    let mut b = BoundsSeries::new("G1-D", "deflection", "m");
    for (i, &t) in measured.log_time.iter().enumerate() {
        let m = if measured.value[i].is_nan() {
            0.0
        } else {
            measured.value[i]
        };
        b.push(t, m, m - 1e-4, m + 1e-4);
    }
    let mut extra = BTreeMap::new();
    extra.insert("peak_lower".to_string(), "-0.0017".to_string());
    let ch = w
        .add_bounds_channel("G1-D", "deflection", "m", extra)
        .unwrap();
    w.write_bounds_series(ch, &b).unwrap();
    // A single sample through the per-sample call, on a second sensor.
    let ch2 = w
        .add_bounds_channel("G2-D", "deflection", "m", BTreeMap::new())
        .unwrap();
    w.write_bounds(
        ch2,
        measured.log_time[0],
        0,
        &BoundsSample {
            midpoint: -1e-3,
            lower: -2e-3,
            upper: 0.0,
        },
    )
    .unwrap();
    let peaks = w
        .add_custom_channel(
            "/bounds/peaks",
            "test.Peaks",
            r#"{"type":"object","properties":{"sensor":{"type":"string"},"upper":{"type":"number"}}}"#,
            BTreeMap::new(),
        )
        .unwrap();
    w.write_json(
        peaks,
        measured.log_time[0],
        0,
        &serde_json::json!({"sensor": "G1-D", "upper": -1e-3}),
    )
    .unwrap();
    w.set_metadata(
        "predict",
        BTreeMap::from([("method".to_string(), "taylor".to_string())]),
    );
    let summary = w.finish().unwrap();
    assert_eq!(summary.messages, copied + b.log_time.len() as u64 + 2);

    assert_eq!(
        std::fs::read(&input).unwrap(),
        input_bytes,
        "the input is not touched"
    );
    let o = CampaignReader::open(&out).unwrap();
    let mut topics = r.topics();
    topics.push("/bounds/G1-D/deflection".into());
    topics.push("/bounds/G2-D/deflection".into());
    topics.push("/bounds/peaks".into());
    topics.sort();
    assert_eq!(o.topics(), topics);
    assert_eq!(o.manifest_text(), r.manifest_text());
    assert_eq!(o.attachment_names(), r.attachment_names());
    assert_eq!(o.runs(), r.runs());
    assert_eq!(o.road_profile().unwrap(), r.road_profile().unwrap());
    let a = o.sensor_series("G1-D").unwrap();
    assert_eq!(a.log_time, measured.log_time);
    assert_eq!(a.flags, measured.flags);
    assert_eq!(o.metadata("predict").unwrap()["method"], "taylor");
    assert_eq!(o.metadata("campaign"), r.metadata("campaign"));
    let back = o.bounds_series("G1-D").unwrap().unwrap();
    assert_eq!(back, b);
    assert_eq!(o.bounds_series("G2-D").unwrap().unwrap().lower, [-2e-3]);
    assert_eq!(o.bounds_series("G3-D").unwrap(), None);
    let md = o.channel_metadata("/bounds/G1-D/deflection").unwrap();
    assert_eq!(md["measured_topic"], "/sensor/G1-D/deflection");
    assert_eq!(md["peak_lower"], "-0.0017");
    assert_eq!(r.bounds_series("G1-D").unwrap(), None);
    let p = o.raw_messages("/bounds/peaks").unwrap();
    assert_eq!(
        String::from_utf8_lossy(&p[0].data),
        r#"{"sensor":"G1-D","upper":-0.001}"#
    );
    o.verify().unwrap();

    // Filtering drops channels (e.g. old bounds when predicting again).
    let again = tmp.join("again.mcap");
    let mut w = CampaignWriter::create(&again, std::slice::from_ref(&out)).unwrap();
    w.copy_from_filtered(&o, |t| !t.starts_with("/bounds/"))
        .unwrap();
    w.finish().unwrap();
    assert_eq!(CampaignReader::open(&again).unwrap().topics(), r.topics());
}

#[test]
fn refuses_to_overwrite_an_input_and_cleans_up() {
    let tmp = TempDir::new("overwrite");
    let input = ingest_fixture(&tmp);
    let before = std::fs::read(&input).unwrap();
    let err = CampaignWriter::create(&input, std::slice::from_ref(&input))
        .err()
        .expect("must refuse");
    assert!(matches!(err, StoreError::OverwriteInput { .. }), "{err}");
    assert!(err.to_string().contains("refusing to write"), "{err}");
    // The same file through another path is refused too.
    let other = tmp.path().join(".").join("fixture.mcap");
    assert!(CampaignWriter::create(&other, std::slice::from_ref(&input)).is_err());
    assert_eq!(std::fs::read(&input).unwrap(), before);
    // A writer dropped before finish leaves nothing behind.
    {
        let _w = CampaignWriter::create(&tmp.join("unfinished.mcap"), &[]).unwrap();
    }
    assert_eq!(tmp.entries(), ["fixture.mcap"]);
}

fn corrupt(bytes: &[u8], at: usize) -> Vec<u8> {
    let mut b = bytes.to_vec();
    b[at] ^= 0x5a;
    b
}

#[test]
fn crc_check_detects_flipped_bytes_and_truncation() {
    let tmp = TempDir::new("crc");
    let input = ingest_fixture(&tmp);
    let good = std::fs::read(&input).unwrap();
    let report = verify_bytes(&good, "good").unwrap();
    assert!(report.data_section_crc && report.summary_crc);
    assert_eq!(report.chunks_without_crc, 0);

    let summary = mcap::Summary::read(&good).unwrap().unwrap();
    // Inside the compressed chunk data.
    let ci = &summary.chunk_indexes[0];
    let at = (ci.compressed_data_offset().unwrap() + ci.compressed_size / 2) as usize;
    let e = verify_bytes(&corrupt(&good, at), "chunk").unwrap_err();
    assert!(e.is_invalid_data(), "{e}");
    // Inside an attachment (stored uncompressed): its CRC and the data-section CRC catch it.
    let ai = summary
        .attachment_indexes
        .iter()
        .find(|a| a.name == "raw/run2_all.csv")
        .unwrap();
    let at = (ai.offset + ai.length - 100) as usize;
    let e = verify_bytes(&corrupt(&good, at), "attachment").unwrap_err();
    assert!(matches!(e, StoreError::Corrupt { .. }), "{e}");
    assert!(e.to_string().contains("CRC"), "{e}");
    // Inside a metadata record: the data-section CRC catches it.
    let mi = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "quality")
        .unwrap();
    let at = (mi.offset + mi.length - 3) as usize;
    let e = verify_bytes(&corrupt(&good, at), "metadata").unwrap_err();
    assert!(e.is_invalid_data(), "{e}");
    assert!(e.to_string().contains("CRC"), "{e}");
    // Inside the summary (a channel record repeated there): the summary CRC catches it.
    let footer = mcap::read::footer(&good).unwrap();
    let at = footer.summary_start as usize + 40;
    let e = verify_bytes(&corrupt(&good, at), "summary").unwrap_err();
    assert!(e.is_invalid_data(), "{e}");

    // Truncated files are invalid, for the reader, the CRC check and info.
    let cut = tmp.join("cut.mcap");
    std::fs::write(&cut, &good[..good.len() / 2]).unwrap();
    let e = CampaignReader::open(&cut).unwrap_err();
    assert!(e.is_invalid_data(), "{e}");
    assert!(verify_bytes(&good[..good.len() / 2], "cut")
        .unwrap_err()
        .is_invalid_data());
    assert!(FileInfo::read(&cut)
        .unwrap_err()
        .to_string()
        .contains("cut.mcap"));
    // Not MCAP at all.
    assert!(verify_bytes(b"hello, this is not an MCAP file at all, just text", "text").is_err());
}

#[test]
fn info_summarises_the_file() {
    let tmp = TempDir::new("info");
    let input = ingest_fixture(&tmp);
    let info = FileInfo::read(&input).unwrap();
    assert!(info.library.starts_with("bridgebounds"));
    assert_eq!(info.messages, 1041 + 480 + 2);
    assert_eq!(info.start_ns, Some(1_777_820_400_000_000_000));
    assert_eq!(info.end_ns, Some(1_777_822_200_990_000_000));
    assert!(info.compression.contains_key("zstd"));
    assert_eq!(info.channels.len(), 11);
    let g1 = info
        .channels
        .iter()
        .find(|c| c.topic == "/sensor/G1-D/deflection")
        .unwrap();
    assert_eq!(g1.messages, 147);
    assert_eq!(g1.schema_name.as_deref(), Some("bridgebounds.SensorSample"));
    assert_eq!(g1.schema_encoding.as_deref(), Some("jsonschema"));
    assert_eq!(info.attachments.len(), 8);
    let text = info.to_string();
    for needle in [
        "messages:     1523",
        "2026-05-03T15:00:00Z",
        "zstd",
        "/road/profile/lane1-left",
        "campaign.toml",
        "quality:",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
    assert!(info.render(true).len() > text.len());
}
