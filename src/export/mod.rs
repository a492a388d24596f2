//! Rerun export: replay a checked campaign in the Rerun viewer.
//!
//! Reads a bounds MCAP (after `predict`) and the check's verdicts, and logs: per sensor the
//! measured, lower, midpoint and upper series (one entity each, consistent colours, unit in
//! the name) and the samples outside the bounds as points; the verdicts as text-log entries
//! at the worst exceedance; a 3D scene with the grillage, its quasi-static deflected shape
//! under the truck's wheel loads (exaggerated), the truck's wheels and body as boxes, and
//! the sensors coloured by verdict; the road profile of each wheel track against distance;
//! and a default layout. Timelines: `time` (the test's real time), `since_entry` and
//! `position_mm` (the front axle's position along the bridge).
//!
//! It knows the store's reading API, the check report and Rerun; no physics beyond asking
//! the bridge model for a static deflection.

use crate::check::{CheckOptions, CheckReport};
use crate::dynamics::system::{BridgeSystem, ModalOptions};
use crate::model::bridge::{Bridge, BridgeSpec};
use crate::model::vehicle::Vehicle;
use crate::store::CampaignReader;
use rerun::blueprint::{
    Blueprint, ContainerLike, Horizontal, Spatial3DView, TextLogView, TimeSeriesView, Vertical,
};
use rerun::TimeColumn;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{0}")]
    Store(#[from] crate::store::StoreError),
    #[error("{0}")]
    Check(#[from] crate::check::CheckError),
    #[error("rerun: {0}")]
    Rerun(String),
    #[error("{0}")]
    Input(String),
}

fn rr<E: std::fmt::Display>(e: E) -> ExportError {
    ExportError::Rerun(e.to_string())
}

/// Where the recording goes.
pub enum Sink {
    File(PathBuf),
    Connect(String),
    Spawn,
}

/// What was exported.
#[derive(Debug, Default)]
pub struct ExportSummary {
    pub sensors: usize,
    pub with_bounds: usize,
    pub samples: usize,
    pub violations: usize,
    pub frames: usize,
}

const MEASURED: [u8; 4] = [20, 20, 20, 255];
const BOUND: [u8; 4] = [214, 39, 40, 255];
const MIDPOINT: [u8; 4] = [31, 119, 180, 255];
const PASS: [u8; 4] = [44, 160, 44, 255];
const FAIL: [u8; 4] = [214, 39, 40, 255];

fn unit_label(unit: &str, quantity: &str) -> (&'static str, f64) {
    match (quantity, unit) {
        ("deflection", _) => ("mm", 1e3),
        ("strain", _) => ("µε", 1e6),
        _ => ("", 1.0),
    }
}

/// Exports `path` (a bounds MCAP) to `sink`; `exaggeration` scales the 3D deflected shape.
pub fn export(path: &Path, sink: Sink, exaggeration: f64) -> Result<ExportSummary, ExportError> {
    // Verdicts need bounds; a campaign MCAP without them is exported with its measured
    // channels only. Invalid data is always an error.
    let report: Option<CheckReport> = match crate::check::check(path, &CheckOptions::default()) {
        Ok(r) => Some(r),
        Err(e) if e.is_invalid_data() => return Err(e.into()),
        Err(_) => None,
    };
    let check_runs: &[crate::check::RunCheck] =
        report.as_ref().map(|r| r.runs.as_slice()).unwrap_or(&[]);
    let (reader, _) = CampaignReader::open_verified(path)?;
    let manifest = reader.manifest().clone();
    // Sensors are read and sent one at a time, so memory holds one sensor's samples (and
    // Rerun's copy of them while it is sent), however long the recording.
    let sensor_ids: Vec<String> = manifest.sensors.iter().map(|s| s.id.clone()).collect();
    let mut summary = ExportSummary::default();

    // Entity paths: sensors/<id>/<span-girder>/<quantity>.
    let entity = |id: &str, quantity: &str| -> String {
        let s = manifest.sensors.iter().find(|s| s.id == id);
        match s {
            Some(s) => format!(
                "sensors/{}/span{}_girder{}/{}",
                id, s.span, s.girder, quantity
            ),
            None => format!("sensors/{id}/{quantity}"),
        }
    };
    let verdict_of = |id: &str| -> Option<&str> {
        check_runs
            .iter()
            .flat_map(|r| r.sensors.iter())
            .filter(|s| s.sensor == id)
            .map(|s| s.verdict.as_str())
            .find(|v| *v == "fail")
            .or_else(|| {
                check_runs
                    .iter()
                    .flat_map(|r| r.sensors.iter())
                    .find(|s| s.sensor == id)
                    .map(|s| s.verdict.as_str())
            })
    };

    // Layout: time series per quantity, the 3D view, the road, the verdict log.
    let quantities: Vec<String> = {
        let mut q: Vec<String> = manifest
            .sensors
            .iter()
            .map(|s| s.kind.quantity().to_string())
            .collect();
        q.sort();
        q.dedup();
        q
    };
    let mut plots: Vec<ContainerLike> = quantities
        .iter()
        .map(|q| {
            let (u, _) = unit_label("", q);
            TimeSeriesView::new(format!("{q} [{u}]"))
                .with_contents([format!("+ /sensors/**/{q}/**")])
                .into()
        })
        .collect();
    plots.push(
        TimeSeriesView::new("road profile [mm] vs distance")
            .with_origin("/road")
            .into(),
    );
    let blueprint = Blueprint::new(Horizontal::new([
        Vertical::new(plots).into(),
        Vertical::new([
            Spatial3DView::new(format!("bridge (deflection ×{exaggeration:.0})"))
                .with_origin("/world")
                .into(),
            TextLogView::new("verdicts").with_origin("/verdicts").into(),
        ])
        .into(),
    ]));
    let builder = rerun::RecordingStreamBuilder::new("bridgebounds")
        .recording_id(format!("{}", manifest.campaign.name))
        .with_blueprint(blueprint);
    let rec = match &sink {
        Sink::File(p) => builder.save(p).map_err(rr)?,
        Sink::Connect(url) => {
            probe(url)?;
            builder.connect_grpc_opts(url.clone()).map_err(rr)?
        }
        Sink::Spawn => builder.spawn().map_err(rr)?,
    };

    // Per-run entry times (ns) for the since-entry and position timelines.
    let entries: Vec<(u64, u64, i64, f64)> = reader
        .runs()
        .iter()
        .map(|r| {
            let entry = check_runs
                .iter()
                .find(|c| c.run == r.id)
                .and_then(|c| c.entry_time.as_deref())
                .and_then(|s| chrono::DateTime::parse_from_rfc3339(s).ok())
                .and_then(|t| t.timestamp_nanos_opt())
                .map(|n| n as i64)
                .or(r.entry_time_ns.map(|n| n as i64))
                .unwrap_or(r.start_ns as i64);
            (r.start_ns, r.end_ns, entry, r.speed)
        })
        .collect();
    let run_of = |t: u64| entries.iter().find(|e| t >= e.0 && t <= e.1).copied();
    let timelines = |times: &[u64]| -> Vec<TimeColumn> {
        let since: Vec<f64> = times
            .iter()
            .map(|&t| {
                run_of(t)
                    .map(|e| (t as i64 - e.2) as f64 * 1e-9)
                    .unwrap_or(f64::NAN)
            })
            .collect();
        let pos: Vec<i64> = times
            .iter()
            .zip(&since)
            .map(|(&t, s)| {
                run_of(t)
                    .map(|e| (s * e.3 * 1000.0).round() as i64)
                    .unwrap_or(0)
            })
            .collect();
        vec![
            TimeColumn::new_timestamp_nanos_since_epoch("time", times.iter().map(|&t| t as i64)),
            TimeColumn::new_duration_secs("since_entry", since),
            TimeColumn::new_sequence("position_mm", pos),
        ]
    };

    for id in &sensor_ids {
        let s = &reader.sensor_series(id)?;
        let (unit, scale) = unit_label(&s.unit, &s.quantity);
        let base = entity(&s.sensor_id, &s.quantity);
        summary.sensors += 1;
        summary.samples += s.value.len();
        let log_line = |name: &str,
                        color: [u8; 4],
                        width: f32,
                        values: &[f64],
                        times: &[u64]|
         -> Result<(), ExportError> {
            let path = format!("{base}/{name}");
            rec.log_static(
                path.as_str(),
                &rerun::SeriesLines::new()
                    .with_colors([rerun::Color::from_unmultiplied_rgba(
                        color[0], color[1], color[2], color[3],
                    )])
                    .with_names([format!("{} {name} [{unit}]", s.sensor_id)])
                    .with_widths([width]),
            )
            .map_err(rr)?;
            rec.send_columns(
                path.as_str(),
                timelines(times),
                rerun::Scalars::new(values.iter().map(|v| v * scale))
                    .columns_of_unit_batches()
                    .map_err(rr)?,
            )
            .map_err(rr)?;
            Ok(())
        };
        log_line("measured", MEASURED, 1.5, &s.value, &s.log_time)?;
        if let Some(b) = reader.bounds_series(&s.sensor_id)? {
            summary.with_bounds += 1;
            log_line("lower", BOUND, 1.0, &b.lower, &b.log_time)?;
            log_line("midpoint", MIDPOINT, 1.0, &b.midpoint, &b.log_time)?;
            log_line("upper", BOUND, 1.0, &b.upper, &b.log_time)?;
            // Samples outside [lower − tol, upper + tol] (the check's tolerance).
            let tol = check_runs
                .iter()
                .flat_map(|r| r.sensors.iter())
                .find(|c| c.sensor == s.sensor_id)
                .map(|c| c.tolerance)
                .unwrap_or(0.0);
            let mut vt = Vec::new();
            let mut vv = Vec::new();
            for (k, &t) in s.log_time.iter().enumerate() {
                if let Ok(j) = b.log_time.binary_search(&t) {
                    let v = s.value[k];
                    if v.is_finite() && (v < b.lower[j] - tol || v > b.upper[j] + tol) {
                        vt.push(t);
                        vv.push(v);
                    }
                }
            }
            summary.violations += vt.len();
            let path = format!("{base}/outside");
            rec.log_static(
                path.as_str(),
                &rerun::SeriesPoints::new()
                    .with_colors([rerun::Color::from_unmultiplied_rgba(
                        FAIL[0], FAIL[1], FAIL[2], FAIL[3],
                    )])
                    .with_names([format!("{} outside bounds [{unit}]", s.sensor_id)])
                    .with_markers([rerun::components::MarkerShape::Cross])
                    .with_marker_sizes([4.0]),
            )
            .map_err(rr)?;
            if !vt.is_empty() {
                rec.send_columns(
                    path.as_str(),
                    timelines(&vt),
                    rerun::Scalars::new(vv.iter().map(|v| v * scale))
                        .columns_of_unit_batches()
                        .map_err(rr)?,
                )
                .map_err(rr)?;
            }
        } else {
            eprintln!(
                "note: sensor {} has no bounds channel; exported as measured only",
                s.sensor_id
            );
        }
    }
    if summary.with_bounds == 0 {
        eprintln!("note: {} has no /bounds channels (run `bridgebounds predict` first); exported the measured channels only", path.display());
    }

    // Verdicts as text-log entries at the worst exceedance (or the measured peak).
    for run in check_runs {
        for c in &run.sensors {
            let at = c
                .worst_exceedance_time
                .as_deref()
                .or(c.measured_peak_time.as_deref());
            if let Some(ns) = at
                .and_then(|s| chrono::DateTime::parse_from_rfc3339(s).ok())
                .and_then(|t| t.timestamp_nanos_opt())
            {
                rec.set_timestamp_nanos_since_epoch("time", ns);
            }
            let level = if c.verdict == "pass" {
                rerun::TextLogLevel::INFO
            } else {
                rerun::TextLogLevel::ERROR
            };
            rec.log(
                format!("verdicts/{}/{}", run.run, c.sensor).as_str(),
                &rerun::TextLog::new(format!(
                    "{} {}: {} — {}",
                    run.run,
                    c.sensor,
                    c.verdict.to_uppercase(),
                    c.message
                ))
                .with_level(level),
            )
            .map_err(rr)?;
        }
        let level = if run.verdict == "pass" {
            rerun::TextLogLevel::INFO
        } else {
            rerun::TextLogLevel::ERROR
        };
        rec.log(
            format!("verdicts/{}", run.run).as_str(),
            &rerun::TextLog::new(format!("run {}: {}", run.run, run.verdict.to_uppercase()))
                .with_level(level),
        )
        .map_err(rr)?;
    }
    rec.reset_time();

    // Road profile under each wheel track against distance.
    if let Ok(profile) = reader.road_profile() {
        for t in &profile.tracks {
            let path = format!("road/{}", t.name);
            rec.log_static(
                path.as_str(),
                &rerun::SeriesLines::new().with_names([format!("{} [mm]", t.name)]),
            )
            .map_err(rr)?;
            let pos: Vec<i64> = t.x.iter().map(|x| (x * 1000.0).round() as i64).collect();
            rec.send_columns(
                path.as_str(),
                [TimeColumn::new_sequence("position_mm", pos)],
                rerun::Scalars::new(t.elevation.iter().map(|v| v * 1e3))
                    .columns_of_unit_batches()
                    .map_err(rr)?,
            )
            .map_err(rr)?;
        }
    }

    // 3D scene.
    let (_, btext) = reader.bridge_model()?;
    let (_, vtext) = reader.vehicle_model()?;
    let bspec: BridgeSpec = toml::from_str(&String::from_utf8_lossy(&btext))
        .map_err(|e| ExportError::Input(format!("attached bridge model: {e}")))?;
    let bridge = Bridge::from_spec(bspec, Path::new("<attached bridge model>"))
        .map_err(|e| ExportError::Input(e.to_string()))?;
    let vehicle = Vehicle::from_toml(
        &String::from_utf8_lossy(&vtext),
        Path::new("<attached vehicle model>"),
    )
    .map_err(|e| ExportError::Input(e.to_string()))?;
    let sys = BridgeSystem::new(
        bridge,
        ModalOptions {
            max_modes: 1,
            ..ModalOptions::default()
        },
    )
    .map_err(|e| ExportError::Input(e.to_string()))?;
    rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
        .map_err(rr)?;
    let strips = |uz: &dyn Fn(usize) -> f64| -> Vec<Vec<[f32; 3]>> {
        let mut out = Vec::new();
        for span in &sys.bridge.spans {
            for g in &span.girders {
                out.push(
                    g.nodes
                        .iter()
                        .map(|&n| {
                            let p = sys.bridge.fe.nodes[n].xyz;
                            [p[0] as f32, p[1] as f32, (uz(n) * exaggeration) as f32]
                        })
                        .collect(),
                );
            }
            let nl = span.girders[0].nodes.len();
            for i in 0..nl {
                out.push(
                    span.girders
                        .iter()
                        .map(|g| {
                            let n = g.nodes[i];
                            let p = sys.bridge.fe.nodes[n].xyz;
                            [p[0] as f32, p[1] as f32, (uz(n) * exaggeration) as f32]
                        })
                        .collect(),
                );
            }
        }
        out
    };
    rec.log_static(
        "world/bridge/undeformed",
        &rerun::LineStrips3D::new(strips(&|_| 0.0))
            .with_radii([0.01])
            .with_colors([rerun::Color::from_unmultiplied_rgba(170, 170, 170, 255)]),
    )
    .map_err(rr)?;
    // Sensors coloured by verdict.
    let mut pts = Vec::new();
    let mut cols = Vec::new();
    let mut labels = Vec::new();
    for s in &manifest.sensors {
        if let Some(span) = sys
            .bridge
            .spans
            .iter()
            .find(|sp| sp.number == s.span as usize)
        {
            if let Some(g) = span.girders.iter().find(|g| g.number == s.girder as usize) {
                pts.push([(span.x_start + s.x.0) as f32, g.y as f32, 0.0f32]);
                let c = if verdict_of(&s.id) == Some("fail") {
                    FAIL
                } else {
                    PASS
                };
                cols.push(rerun::Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3]));
                labels.push(s.id.clone());
            }
        }
    }
    rec.log_static(
        "world/sensors",
        &rerun::Points3D::new(pts)
            .with_colors(cols)
            .with_labels(labels)
            .with_radii([0.08]),
    )
    .map_err(rr)?;
    // Frames: every 50 ms of each run, the quasi-static deflected shape under the static
    // wheel loads at that position, and the truck.
    for &(start, end, entry, speed) in &entries {
        let mut t = start.max(entry.max(0) as u64);
        let t_end = end.min(
            (entry as f64 + ((sys.bridge.length() + vehicle.length()) / speed.max(0.1)) * 1e9)
                as u64,
        );
        while t <= t_end {
            let x_front = (t as i64 - entry) as f64 * 1e-9 * speed;
            let lane_y = reader
                .runs()
                .iter()
                .find(|r| r.start_ns == start)
                .map(|r| r.lane_y)
                .unwrap_or(sys.bridge.deck_width / 2.0);
            let loads: Vec<(f64, f64, f64)> = vehicle
                .contacts
                .iter()
                .map(|c| (x_front - c.x, lane_y + c.y, c.static_load))
                .filter(|(x, _, _)| sys.bridge.span_at(*x).is_some())
                .collect();
            let d = sys
                .static_displacement(&loads)
                .map_err(|e| ExportError::Input(e.to_string()))?;
            let uz = |n: usize| sys.map.eq(n, 2).map(|e| d[e]).unwrap_or(0.0);
            rec.set_timestamp_nanos_since_epoch("time", t as i64);
            rec.set_duration_secs("since_entry", (t as i64 - entry) as f64 * 1e-9);
            rec.set_time_sequence("position_mm", (x_front * 1000.0).round() as i64);
            rec.log(
                "world/bridge/deflected",
                &rerun::LineStrips3D::new(strips(&uz))
                    .with_radii([0.02])
                    .with_colors([rerun::Color::from_unmultiplied_rgba(31, 119, 180, 255)]),
            )
            .map_err(rr)?;
            let centers: Vec<[f32; 3]> = vehicle
                .contacts
                .iter()
                .map(|c| [(x_front - c.x) as f32, (lane_y + c.y) as f32, 0.5])
                .collect();
            let halves: Vec<[f32; 3]> = vehicle
                .contacts
                .iter()
                .map(|_| [0.5f32, 0.15, 0.5])
                .collect();
            rec.log(
                "world/truck/wheels",
                &rerun::Boxes3D::from_centers_and_half_sizes(centers, halves)
                    .with_colors([rerun::Color::from_unmultiplied_rgba(60, 60, 60, 255)]),
            )
            .map_err(rr)?;
            let len = vehicle.length().max(2.0);
            rec.log(
                "world/truck/body",
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    [[(x_front - len / 2.0) as f32, lane_y as f32, 2.0]],
                    [[
                        (len / 2.0 + 0.5) as f32,
                        (vehicle.half_width() + 0.3) as f32,
                        1.0,
                    ]],
                )
                .with_colors([rerun::Color::from_unmultiplied_rgba(255, 165, 0, 255)]),
            )
            .map_err(rr)?;
            summary.frames += 1;
            t += 50_000_000;
        }
    }
    // A viewer that stops answering must not hang the export.
    rec.flush_with_timeout(std::time::Duration::from_secs(30))
        .map_err(|e| {
            ExportError::Rerun(format!("could not deliver the recording within 30 s: {e}"))
        })?;
    Ok(summary)
}

/// Checks that something listens at the viewer URL (TCP connect, 3 s timeout), so that a
/// wrong address is an error at once rather than a silent wait.
fn probe(url: &str) -> Result<(), ExportError> {
    use std::net::ToSocketAddrs;
    let rest = url.split("://").nth(1).unwrap_or(url);
    let hostport = rest.split('/').next().unwrap_or(rest);
    let addrs: Vec<_> = hostport
        .to_socket_addrs()
        .map_err(|e| {
            ExportError::Input(format!("--connect {url}: cannot resolve `{hostport}`: {e}"))
        })?
        .collect();
    for a in &addrs {
        if std::net::TcpStream::connect_timeout(a, std::time::Duration::from_secs(3)).is_ok() {
            return Ok(());
        }
    }
    Err(ExportError::Input(format!(
        "--connect {url}: no Rerun viewer answers at {hostport} (start one with `rerun`, from `pip install rerun-sdk==0.36.3`, or use --rrd FILE)"
    )))
}
