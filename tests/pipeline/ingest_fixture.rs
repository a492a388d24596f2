//! Ingest of the fixture campaign, read back through the store API: values, units,
//! calibration, times, flags, runs, road profile, attachments and metadata.

use crate::support::*;
use bridgebounds::campaign::flags;
use bridgebounds::store::CampaignReader;

const RUN1_NS: u64 = 1_777_821_300_000_000_000; // 2026-05-03T10:15:00-05:00
const RUN2_NS: u64 = 1_777_822_200_000_000_000; // 2026-05-03T10:30:00-05:00

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-9)
}

#[test]
fn sensor_series_are_si_with_flags_and_real_times() {
    let tmp = TempDir::new("fixture");
    let out = ingest_fixture(&tmp);
    let r = CampaignReader::open(&out).unwrap();

    // TOA5, run1: 100 records with 3 missing (a gap), then 50 samples of run2 (csv-long).
    let g1 = r.sensor_series("G1-D").unwrap();
    assert_eq!(g1.len(), 97 + 50);
    assert_eq!(
        (g1.quantity.as_str(), g1.unit.as_str()),
        ("deflection", "m")
    );
    assert_eq!(g1.log_time[0], RUN1_NS);
    assert_eq!(g1.log_time[1], RUN1_NS + 20_000_000);
    assert!(close(g1.value[1], -0.0305e-3), "{}", g1.value[1]);
    assert_eq!(g1.sequence[0], 1000, "TOA5 RECORD is the MCAP sequence");
    // Records 1037..1039 are missing: the sample after them is flagged as following a gap.
    assert_eq!(g1.sequence[37], 1040);
    assert_eq!(g1.flags[37] & flags::GAP_BEFORE, flags::GAP_BEFORE);
    assert_eq!(
        g1.flags
            .iter()
            .filter(|&&f| f & flags::GAP_BEFORE != 0)
            .count(),
        1
    );
    // "INF" at raw row 60 (index 57 after the gap) is kept, flagged, value NaN.
    assert_eq!(g1.flags[57], flags::INF);
    assert!(g1.value[57].is_nan());
    // Run 2 starts at its own time base (ISO date-times with offset in the long CSV).
    assert_eq!(g1.log_time[97], RUN2_NS);
    assert_eq!(g1.log_time[98], RUN2_NS + 20_000_000);
    assert_eq!(g1.flags[97], 0, "the first sample of a run is not a gap");

    let g2 = r.sensor_series("G2-D").unwrap();
    assert_eq!(g2.flags[20], flags::NAN);
    assert!(g2.value[20].is_nan());
    // -55 mm is outside valid_range [-50, 10]: kept and flagged.
    assert_eq!(g2.flags[72], flags::OUT_OF_RANGE);
    assert!(close(g2.value[72], -0.055));

    // Calibration: value[mm] = 2.5 * raw[V] + 0.1.
    let g3 = r.sensor_series("G3-D").unwrap();
    assert!(
        close(g3.value[1], (2.5 * -0.05396 + 0.1) * 1e-3),
        "{}",
        g3.value[1]
    );

    // Wide CSV with relative seconds, µε → strain; an empty cell is a flagged missing value.
    let s1 = r.sensor_series("G1-S").unwrap();
    assert_eq!((s1.len(), s1.unit.as_str()), (200 + 100, "m/m"));
    assert_eq!(s1.log_time[1], RUN1_NS + 10_000_000);
    assert_eq!(s1.sequence[1], 1);
    let s2 = r.sensor_series("G2-S").unwrap();
    assert_eq!(s2.flags[150], flags::NAN);
    assert_eq!(s2.quality().nan, 1);

    // One pass over the file gives the same series.
    let all = r.all_sensor_series().unwrap();
    assert_eq!(all.len(), 5);
    assert_eq!(all[0].log_time, g1.log_time);
    assert_eq!(all[1].flags, g2.flags);
    assert_eq!(all[3].sequence, s1.sequence);
    let same = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .all(|(x, y)| x == y || (x.is_nan() && y.is_nan()))
    };
    assert!(same(&all[2].value, &g3.value));

    // Quality summary in the metadata matches the flags.
    let q = r.metadata("quality").unwrap();
    assert_eq!(q["G1-D.samples"], "147");
    assert_eq!(q["G1-D.gaps"], "1");
    assert_eq!(q["G2-D.out_of_range"], "1");
    assert_eq!(q["total.nan"], "2");
    assert_eq!(q["total.inf"], "1");
}

#[test]
fn runs_profile_manifest_and_attachments_round_trip() {
    let tmp = TempDir::new("fixture-meta");
    let out = ingest_fixture(&tmp);
    let r = CampaignReader::open(&out).unwrap();

    let runs = r.runs();
    assert_eq!(runs.len(), 2);
    let r1 = r.run("run1").unwrap();
    assert!(close(r1.speed, 40.0 * 0.44704));
    assert_eq!(
        (r1.lane.as_str(), r1.direction.as_str()),
        ("lane1", "increasing-x")
    );
    assert!(close(r1.lane_y, 2.44));
    assert_eq!(r1.start_ns, RUN1_NS);
    assert_eq!(r1.entry_time_ns, Some(RUN1_NS + 350_000_000));
    assert_eq!(r1.end_ns, RUN1_NS + 1_990_000_000);
    assert_eq!(r1.sensors["G1-D"].samples, 97);
    assert_eq!(r1.sensors["G1-D"].gaps, 1);
    let r2 = r.run("run2").unwrap();
    assert_eq!(r2.lane, "");
    assert!(close(r2.lane_y, 3.2));
    assert!(close(r2.speed, 64.4 / 3.6));
    assert_eq!(r2.entry_time_ns, None);
    // A run's window selects its samples.
    let g1 = r.sensor_series("G1-D").unwrap();
    assert_eq!(g1.window(r2.start_ns, r2.end_ns + 1).len(), 50);

    // Road profile: ERD (mm, XUNITS m) and CSV (in, ft, measured in decreasing x).
    let p = r.road_profile().unwrap();
    let names: Vec<&str> = p.tracks.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(
        names,
        ["lane1-left", "lane1-right", "lane2-left", "lane2-right"]
    );
    let left = p.track("lane1-left").unwrap();
    assert_eq!(left.x.len(), 160);
    assert!(close(left.x[0], -10.0) && close(left.x[159], -10.0 + 159.0 * 0.25));
    assert!(close(left.elevation[1], 0.7949e-3));
    assert!(close(left.dx(), 0.25));
    assert!(close(left.y, 1.54));
    let l2 = p.track("lane2-left").unwrap();
    assert_eq!(l2.x.len(), 80);
    assert!(
        l2.x.windows(2).all(|w| w[0] < w[1]),
        "sorted by increasing x"
    );
    assert!(close(*l2.x.last().unwrap(), 40.0));
    assert!(close(l2.x[0], 40.0 - 79.0 * 0.5 * 0.3048));
    assert!(close(l2.elevation[78], 0.0099 * 0.0254));
    assert!(close(l2.y, 4.6));
    assert_eq!(p.nearest_track(3.0).unwrap().name, "lane1-right");

    // The manifest comes back from the file and parses to the same campaign.
    let fixture = fixture_dir();
    let text = std::fs::read_to_string(fixture.join("campaign.toml")).unwrap();
    assert_eq!(r.manifest_text(), text);
    assert_eq!(r.manifest().sensors.len(), 5);
    assert_eq!(r.manifest().intervals[0].name, "girder.E");
    assert_eq!(r.manifest().intervals[0].eta, Some(0.147));

    // Every referenced file is attached byte for byte; the models are reachable by role.
    for name in [
        "bridge.toml",
        "truck.toml",
        "raw/run1_deflection.dat",
        "raw/run1_strain.csv",
        "raw/run2_all.csv",
        "profile/lane1.erd",
        "profile/lane2.csv",
    ] {
        assert_eq!(
            r.attachment(name).unwrap().unwrap(),
            std::fs::read(fixture.join(name)).unwrap(),
            "{name}"
        );
    }
    let (name, bytes) = r.bridge_model().unwrap();
    assert_eq!(name, "bridge.toml");
    assert_eq!(bytes, std::fs::read(fixture.join("bridge.toml")).unwrap());
    assert_eq!(r.vehicle_model().unwrap().0, "truck.toml");
    assert_eq!(r.attachment("nope").unwrap(), None);

    // Campaign facts and channel metadata.
    let c = r.metadata("campaign").unwrap();
    assert_eq!(c["name"], "Ingest fixture");
    assert_eq!(c["synthetic"], "true");
    assert_eq!(c["utc_offset"], "-05:00");
    assert_eq!(c["vehicle.axle_weights_n"], "86400,212500");
    assert_eq!(r.metadata("ingest").unwrap()["layout"], "1");
    assert_eq!(
        r.metadata("intervals").unwrap()["vehicle.tire.k"],
        "lower=1600000;upper=2100000"
    );
    let md = r.channel_metadata("/sensor/G2-D/deflection").unwrap();
    assert_eq!(md["unit"], "m");
    assert_eq!(md["raw_unit"], "mm");
    assert_eq!(md["girder"], "2");
    assert!(close(md["x_m"].parse().unwrap(), 27.5 * 0.3048));
    let md = r.channel_metadata("/sensor/G3-D/deflection").unwrap();
    assert_eq!(
        (md["scale"].as_str(), md["offset"].as_str()),
        ("2.5", "0.1")
    );
    assert_eq!(
        r.channel_metadata("/sensor/G1-S/strain").unwrap()["fibre"],
        "bottom"
    );

    // The file verifies.
    let v = r.verify().unwrap();
    assert!(v.data_section_crc && v.summary_crc && v.chunks >= 1);
    assert_eq!(v.attachments, 8);
}

#[test]
fn ingest_is_deterministic_and_leaves_inputs_alone() {
    let tmp = TempDir::new("determinism");
    let before = snapshot(&fixture_dir());
    let a = tmp.join("a.mcap");
    let b = tmp.join("b.mcap");
    bridgebounds::ingest::ingest(&fixture_dir(), &a, &bridgebounds::progress::Silent).unwrap();
    bridgebounds::ingest::ingest(&fixture_dir(), &b, &bridgebounds::progress::Silent).unwrap();
    assert_eq!(
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        "same inputs, same bytes"
    );
    assert_eq!(snapshot(&fixture_dir()), before, "inputs unchanged");
    assert_eq!(
        tmp.entries(),
        ["a.mcap", "b.mcap"],
        "no temporary files left behind"
    );
}

#[test]
fn ingest_reports_reading_and_writing_to_their_totals() {
    let tmp = TempDir::new("progress");
    let out = tmp.join("p.mcap");
    let rec = bridgebounds::progress::Recorder::default();
    let report = bridgebounds::ingest::ingest(&fixture_dir(), &out, &rec).unwrap();
    let seen = rec.recorded();
    let labels: Vec<&str> = seen.stages.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(labels, ["reading raw files", "writing MCAP"], "{seen:?}");
    for s in &seen.stages {
        assert!(s.finished && s.depth == 0, "{s:?}");
        assert_eq!(s.done, s.total, "{s:?}");
    }
    // Reading counts the bytes of every raw file of every run, writing every message.
    let c = bridgebounds::campaign::Campaign::load(&fixture_dir()).unwrap();
    let raw_bytes: u64 = c
        .manifest
        .runs
        .iter()
        .flat_map(|r| &r.files)
        .map(|f| std::fs::metadata(c.resolve(&f.path)).unwrap().len())
        .sum();
    assert!(raw_bytes > 0);
    assert_eq!(seen.stages[0].total, raw_bytes);
    assert_eq!(seen.stages[1].total, report.written.messages);
    assert_eq!(seen.stray, 0);
}
