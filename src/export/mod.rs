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
    Blueprint, ContainerLike, Horizontal, Spatial3DView, Tabs, TextLogView, TimePanel,
    TimeSeriesView, Vertical,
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

const MEASURED: [u8; 4] = [235, 235, 235, 255];
const BOUND: [u8; 4] = [214, 39, 40, 255];
const MIDPOINT: [u8; 4] = [31, 119, 180, 255];
const PASS: [u8; 4] = [44, 160, 44, 255];
/// The in-box best fit (orange): the model inside the intervals closest to the record.
const BEST_FIT: [u8; 4] = [255, 127, 14, 255];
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

    // Entity paths: runs/<run>/<quantity>/<sensor id>/{measured,lower,midpoint,upper,best_fit,outside},
    // so that each run is replayed on its own (its time since entry starts at 0).
    let entity =
        |run: &str, id: &str, quantity: &str| -> String { format!("runs/{run}/{quantity}/{id}") };
    let verdict_of = |run: &str, id: &str| -> Option<&str> {
        check_runs
            .iter()
            .find(|r| r.run == run)
            .and_then(|r| r.sensors.iter().find(|s| s.sensor == id))
            .map(|s| s.verdict.as_str())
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
    // One tab per run: a time-series panel per quantity, the 3D view and the verdict log.
    let mut tabs: Vec<ContainerLike> = Vec::new();
    for run in reader.runs() {
        let plots: Vec<ContainerLike> = quantities
            .iter()
            .map(|q| {
                let (u, _) = unit_label("", q);
                TimeSeriesView::new(format!("{} {q} [{u}]", run.id))
                    .with_origin(format!("/runs/{}/{q}", run.id))
                    .into()
            })
            .collect();
        tabs.push(
            Horizontal::new([
                Vertical::new(plots).into(),
                Vertical::new([
                    Spatial3DView::new(format!(
                        "{} bridge (deflection ×{exaggeration:.0})",
                        run.id
                    ))
                    .with_origin("/world")
                    .with_contents([
                        "+ /world/bridge/**".to_string(),
                        format!("+ /world/{}/**", run.id),
                    ])
                    .into(),
                    TextLogView::new(format!("{} verdicts", run.id))
                        .with_origin(format!("/verdicts/{}", run.id))
                        .into(),
                ])
                .into(),
            ])
            .with_name(run.id.clone())
            .into(),
        );
    }
    tabs.push(
        TimeSeriesView::new("road profile [mm] against distance (timeline position_mm)")
            .with_origin("/road")
            .into(),
    );
    // Open on the time since the truck entered the bridge; the real time and the position
    // along the bridge are the other timelines.
    let blueprint = Blueprint::new(Tabs::new(tabs))
        .with_time_panel(TimePanel::new().with_timeline("since_entry"));
    let builder = rerun::RecordingStreamBuilder::new("bridgebounds")
        .recording_id(format!("{}", manifest.campaign.name))
        .with_blueprint(blueprint);
    // A file is written to a temporary file beside it and renamed into place at the end
    // (crate::output), so a killed export leaves the old .rrd or the new one.
    let mut atomic = None;
    let rec = match &sink {
        Sink::File(p) => {
            let f = crate::output::AtomicFile::create(p, &[path.to_path_buf()], true)
                .map_err(|e| ExportError::Input(e.to_string()))?;
            let rec = builder.save(f.temp_path()).map_err(rr)?;
            atomic = Some(f);
            rec
        }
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
        let bounds = reader.bounds_series(&s.sensor_id)?;
        let best_fit = reader.fit_series(&s.sensor_id)?;
        summary.sensors += 1;
        summary.samples += s.value.len();
        if bounds.is_some() {
            summary.with_bounds += 1;
        } else {
            eprintln!(
                "note: sensor {} has no bounds channel; exported as measured only",
                s.sensor_id
            );
        }
        for run in reader.runs() {
            let base = entity(&run.id, &s.sensor_id, &s.quantity);
            let window = |times: &[u64]| -> Vec<usize> {
                (0..times.len())
                    .filter(|&k| times[k] >= run.start_ns && times[k] <= run.end_ns)
                    .collect()
            };
            let log_line = |name: &str,
                            color: [u8; 4],
                            width: f32,
                            values: &[f64],
                            times: &[u64]|
             -> Result<(), ExportError> {
                let idx = window(times);
                if idx.is_empty() {
                    return Ok(());
                }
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
                let t: Vec<u64> = idx.iter().map(|&k| times[k]).collect();
                rec.send_columns(
                    path.as_str(),
                    timelines(&t),
                    rerun::Scalars::new(idx.iter().map(|&k| values[k] * scale))
                        .columns_of_unit_batches()
                        .map_err(rr)?,
                )
                .map_err(rr)?;
                Ok(())
            };
            log_line("measured", MEASURED, 1.5, &s.value, &s.log_time)?;
            let Some(b) = &bounds else { continue };
            log_line("lower", BOUND, 1.0, &b.lower, &b.log_time)?;
            log_line("midpoint", MIDPOINT, 1.0, &b.midpoint, &b.log_time)?;
            log_line("upper", BOUND, 1.0, &b.upper, &b.log_time)?;
            if let Some((times, values)) = &best_fit {
                log_line("best_fit", BEST_FIT, 1.0, values, times)?;
            }
            // Samples outside [lower − tol, upper + tol] (the check's tolerance for this run).
            let tol = check_runs
                .iter()
                .find(|r| r.run == run.id)
                .and_then(|r| r.sensors.iter().find(|c| c.sensor == s.sensor_id))
                .map(|c| c.tolerance)
                .unwrap_or(0.0);
            let mut vt = Vec::new();
            let mut vv = Vec::new();
            for k in window(&s.log_time) {
                let t = s.log_time[k];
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
    // Sensors coloured by each run's verdict.
    for run in reader.runs() {
        let mut pts = Vec::new();
        let mut cols = Vec::new();
        let mut labels = Vec::new();
        for s in &manifest.sensors {
            let Some(span) = sys
                .bridge
                .spans
                .iter()
                .find(|sp| sp.number == s.span as usize)
            else {
                continue;
            };
            let Some(g) = span.girders.iter().find(|g| g.number == s.girder as usize) else {
                continue;
            };
            // deflection and strain sensors of a girder share a location: offset strain a little
            let dz = if s.kind.quantity() == "strain" {
                -0.3f32
            } else {
                0.0
            };
            pts.push([(span.x_start + s.x.0) as f32, g.y as f32, dz]);
            let c = if verdict_of(&run.id, &s.id) == Some("fail") {
                FAIL
            } else {
                PASS
            };
            cols.push(rerun::Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3]));
            labels.push(s.id.clone());
        }
        rec.log_static(
            format!("world/{}/sensors", run.id).as_str(),
            &rerun::Points3D::new(pts)
                .with_colors(cols)
                .with_labels(labels)
                .with_radii([0.08]),
        )
        .map_err(rr)?;
    }
    // Frames: every 50 ms of each run, the quasi-static deflected shape under the static
    // wheel loads at that position, and the truck.
    for (run, &(start, end, entry, speed)) in reader.runs().iter().zip(&entries) {
        let mut t = start.max(entry.max(0) as u64);
        let t_end = end.min(
            (entry as f64 + ((sys.bridge.length() + vehicle.length()) / speed.max(0.1)) * 1e9)
                as u64,
        );
        while t <= t_end {
            let x_front = (t as i64 - entry) as f64 * 1e-9 * speed;
            let lane_y = run.lane_y;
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
                format!("world/{}/bridge_deflected", run.id).as_str(),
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
                format!("world/{}/truck/wheels", run.id).as_str(),
                &rerun::Boxes3D::from_centers_and_half_sizes(centers, halves)
                    .with_colors([rerun::Color::from_unmultiplied_rgba(60, 60, 60, 255)]),
            )
            .map_err(rr)?;
            let len = vehicle.length().max(2.0);
            rec.log(
                format!("world/{}/truck/body", run.id).as_str(),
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
    drop(rec);
    if let Some(f) = atomic {
        f.commit().map_err(|e| ExportError::Input(e.to_string()))?;
    }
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
