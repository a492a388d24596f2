//! Rerun export: replay a checked campaign in the Rerun viewer.
//!
//! Reads a bounds MCAP (after `predict`) with the check report of the same file (given by
//! the caller; the check is not run here) and logs: per run and sensor the measured, lower,
//! midpoint, upper and best-fit series (one entity each, the same colours everywhere) and
//! the samples outside the bounds as crosses; per run an overview of the measured peaks
//! against their peak bounds by girder; every verdict in the text log from the start of
//! the timeline and again at the worst exceedance; a 3D scene with the girders and slab at
//! their real depth, the sensors coloured by verdict, the deck's midpoint *dynamic*
//! deflected shape (from `predict::midpoint_motions`, at [`FPS`] frames per second,
//! exaggerated), the measured deflections at the sensors and the truck; the road profile of
//! each wheel track; and a default layout ([`layout`]): one small time-series panel per
//! sensor, the 3D view framed on the instrumented span. Timelines: `time` (the test's real
//! time), `since_entry` and `position_mm` (the front axle's distance from the entry).
//!
//! It knows the store's reading API, the check report and Rerun; no physics (the deflected
//! shape is predict's).

mod layout;
mod live;
mod scene;

pub use live::{Link, Live};

use crate::check::{CheckReport, RunCheck, SensorCheck, Verdict};
use crate::model::bridge::{Bridge, BridgeSpec};
use crate::model::vehicle::Vehicle;
use crate::predict::DeckMotion;
use crate::store::CampaignReader;
use layout::RunLayout;
use rerun::TimeColumn;
use scene::SensorMark;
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

/// How a series of `quantity` stored in `unit` is shown, and the factor from the stored
/// values: SI deflections (m) in mm, SI strains (m/m) in µε; any other unit as it is,
/// unscaled. An empty `unit` is the quantity's SI unit (what the store writes).
fn unit_label<'a>(unit: &'a str, quantity: &str) -> (&'a str, f64) {
    use crate::campaign::SensorKind;
    let kind = SensorKind::parse(quantity);
    if !unit.is_empty() && kind.map(SensorKind::si_unit) != Some(unit) {
        return (unit, 1.0);
    }
    match kind {
        Some(SensorKind::Deflection) => ("mm", 1e3),
        Some(SensorKind::Strain) => ("µε", 1e6),
        None => (unit, 1.0),
    }
}

/// Frames per second of the 3D deflected shape (decimated from the solver's steps).
pub const FPS: f64 = 20.0;

pub(crate) fn col(c: [u8; 4]) -> rerun::Color {
    rerun::Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3])
}

/// The three timelines of the recording, per run: (start, end, entry ns, speed m/s).
struct Clock {
    runs: Vec<(u64, u64, i64, f64)>,
    /// The earliest time since entry of any run (where the verdict log starts).
    first_since: f64,
}

impl Clock {
    fn new(reader: &CampaignReader, check_runs: &[RunCheck]) -> Clock {
        let runs: Vec<(u64, u64, i64, f64)> = reader
            .runs()
            .iter()
            .map(|r| {
                let entry = check_runs
                    .iter()
                    .find(|c| c.run == r.id)
                    .and_then(|c| c.entry_time.as_deref())
                    .and_then(parse_ns)
                    .or(r.entry_time_ns.map(|n| n as i64))
                    .unwrap_or(r.start_ns as i64);
                (r.start_ns, r.end_ns, entry, r.speed)
            })
            .collect();
        let first_since = runs
            .iter()
            .map(|e| (e.0 as i64 - e.2) as f64 * 1e-9)
            .fold(0.0f64, f64::min);
        Clock { runs, first_since }
    }

    fn run_of(&self, t: u64) -> Option<(u64, u64, i64, f64)> {
        self.runs.iter().find(|e| t >= e.0 && t <= e.1).copied()
    }

    fn since(&self, t: u64) -> f64 {
        self.run_of(t)
            .map(|e| (t as i64 - e.2) as f64 * 1e-9)
            .unwrap_or(f64::NAN)
    }

    fn position_mm(&self, t: u64, since: f64) -> i64 {
        self.run_of(t)
            .map(|e| (since * e.3 * 1000.0).round() as i64)
            .unwrap_or(0)
    }

    fn columns(&self, times: &[u64]) -> Vec<TimeColumn> {
        let since: Vec<f64> = times.iter().map(|&t| self.since(t)).collect();
        let pos: Vec<i64> = times
            .iter()
            .zip(&since)
            .map(|(&t, &s)| self.position_mm(t, s))
            .collect();
        vec![
            TimeColumn::new_timestamp_nanos_since_epoch("time", times.iter().map(|&t| t as i64)),
            TimeColumn::new_duration_secs("since_entry", since),
            TimeColumn::new_sequence("position_mm", pos),
        ]
    }

    /// Sets the stream's time to `t` (with `since` overriding the time since entry).
    fn set(&self, rec: &rerun::RecordingStream, t: u64, since: Option<f64>) {
        let s = since.unwrap_or_else(|| self.since(t));
        rec.set_timestamp_nanos_since_epoch("time", t as i64);
        // (`set_duration_secs` drops negative durations: the time before the entry.)
        rec.set_time(
            "since_entry",
            rerun::TimeCell::from_duration_nanos((s * 1e9).round() as i64),
        );
        rec.set_time_sequence("position_mm", self.position_mm(t, s));
    }
}

fn parse_ns(s: &str) -> Option<i64> {
    chrono::DateTime::parse_from_rfc3339(s)
        .ok()
        .and_then(|t| t.timestamp_nanos_opt())
}

/// The check of one sensor in one run.
fn check_of<'a>(runs: &'a [RunCheck], run: &str, id: &str) -> Option<&'a SensorCheck> {
    runs.iter()
        .find(|r| r.run == run)
        .and_then(|r| r.sensors.iter().find(|s| s.sensor == id))
}

/// A panel's title: the sensor, its verdict and (on a fail) its worst exceedance.
fn panel_title(id: &str, c: Option<&SensorCheck>, unit: &str, scale: f64) -> String {
    match c {
        None => format!("{id} [{unit}]"),
        Some(c) if c.verdict == Verdict::Fail && c.worst_exceedance > 0.0 => {
            format!("{id} FAIL {:.2} {unit}", c.worst_exceedance * scale)
        }
        // Inside the envelope, but no parameter set in the box explains the record.
        Some(c) if c.verdict == Verdict::Fail => format!("{id} FAIL (fit) [{unit}]"),
        Some(c) => format!("{id} {} [{unit}]", c.verdict),
    }
}

/// The bridge and vehicle attached to the MCAP.
fn models(reader: &CampaignReader) -> Result<(Bridge, Vehicle), ExportError> {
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
    Ok((bridge, vehicle))
}

/// Every sensor placed on the deck (deflection at the deck, strain at the girder soffit).
fn sensor_marks(manifest: &crate::campaign::Manifest, bridge: &Bridge) -> Vec<SensorMark> {
    let (depth, _) = scene::depths(bridge);
    let mut out = Vec::new();
    for s in &manifest.sensors {
        let Some(span) = bridge.spans.iter().find(|sp| sp.number == s.span as usize) else {
            continue;
        };
        let Some(g) = span.girders.iter().find(|g| g.number == s.girder as usize) else {
            continue;
        };
        let z = if s.kind.quantity() == "strain" {
            -depth
        } else {
            0.0
        };
        out.push(SensorMark {
            id: s.id.clone(),
            xyz: [(span.x_start + s.x.0) as f32, g.y as f32, z as f32],
        });
    }
    out
}

/// The quantities (sorted) and, per quantity, the sensor ids ordered by girder.
fn sensor_groups(manifest: &crate::campaign::Manifest) -> Vec<(String, Vec<String>)> {
    let mut q: Vec<String> = manifest
        .sensors
        .iter()
        .map(|s| s.kind.quantity().to_string())
        .collect();
    q.sort();
    q.dedup();
    q.into_iter()
        .map(|q| {
            let mut v: Vec<(u32, u32, f64, String)> = manifest
                .sensors
                .iter()
                .filter(|s| s.kind.quantity() == q)
                .map(|s| (s.girder, s.span, s.x.0, s.id.clone()))
                .collect();
            scene::by_girder(&mut v);
            (q, v.into_iter().map(|t| t.3).collect())
        })
        .collect()
}

/// Exports `path` (a bounds MCAP) to `sink` with the verdicts of `report` (the check of
/// the same file, or None for a campaign without bounds); `exaggeration` scales the 3D
/// deflected shape.
pub fn export(
    path: &Path,
    report: Option<&CheckReport>,
    sink: Sink,
    exaggeration: f64,
) -> Result<ExportSummary, ExportError> {
    let check_runs: &[RunCheck] = report.map(|r| r.runs.as_slice()).unwrap_or(&[]);
    let (reader, _) = CampaignReader::open_verified(path)?;
    let manifest = reader.manifest().clone();
    let (bridge, vehicle) = models(&reader)?;
    let marks = sensor_marks(&manifest, &bridge);
    let groups = sensor_groups(&manifest);
    // The midpoint dynamic solution of every predicted run, decimated to FPS.
    let motions = crate::predict::midpoint_motions(&reader, FPS)
        .map_err(|e| ExportError::Input(e.to_string()))?;
    let clock = Clock::new(&reader, check_runs);
    let run_ids: Vec<String> = reader.runs().iter().map(|r| r.id.clone()).collect();
    let mut layouts = Vec::new();
    for run in &run_ids {
        layouts.push(run_layout(
            run,
            &groups,
            check_runs,
            &bridge,
            &marks,
            exaggeration,
        ));
    }
    // The viewer opens on the first failing run (else the first run).
    let active = run_ids.iter().position(|id| {
        check_runs
            .iter()
            .any(|c| &c.run == id && c.verdict == Verdict::Fail)
    });
    let (bp, props) = layout::build(&layouts, active);
    let (rec, atomic) = open_stream(&sink, &manifest, path)?;
    layout::send(&rec, bp, props)?;
    rec.log_static(
        "legend",
        &rerun::TextDocument::new(layout::legend_markdown())
            .with_media_type(rerun::MediaType::markdown()),
    )
    .map_err(rr)?;
    // The small things first (verdicts, scene, overviews), so that a viewer still loading
    // the file already shows them; then the series and the frames.
    log_verdicts(&rec, &reader, &clock, check_runs)?;
    log_scene(&rec, &reader, &bridge, &marks, check_runs)?;
    let mut summary = ExportSummary::default();
    let measured = log_series(&rec, &reader, &clock, check_runs, &motions, &mut summary)?;
    if summary.with_bounds == 0 {
        eprintln!("note: {} has no /bounds channels (run `bridgebounds predict` first); exported the measured channels only", path.display());
    }
    log_road(&rec, &reader)?;
    log_frames(
        &rec,
        &clock,
        &motions,
        &measured,
        &bridge,
        &vehicle,
        exaggeration,
        &mut summary,
    )?;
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

/// The recording stream to the sink. A file is written to a temporary file beside it and
/// renamed into place at the end (crate::output), so a killed export leaves the old .rrd or
/// the new one: the returned `AtomicFile` is committed once the stream is flushed.
fn open_stream(
    sink: &Sink,
    manifest: &crate::campaign::Manifest,
    input: &Path,
) -> Result<(rerun::RecordingStream, Option<crate::output::AtomicFile>), ExportError> {
    let builder = rerun::RecordingStreamBuilder::new("bridgebounds")
        .recording_id(manifest.campaign.name.to_string());
    Ok(match sink {
        Sink::File(p) => {
            let f = crate::output::AtomicFile::create(p, &[input.to_path_buf()], true)
                .map_err(|e| ExportError::Input(e.to_string()))?;
            let rec = builder.save(f.temp_path()).map_err(rr)?;
            (rec, Some(f))
        }
        Sink::Connect(url) => {
            probe(url)?;
            (builder.connect_grpc_opts(url.clone()).map_err(rr)?, None)
        }
        Sink::Spawn => (builder.spawn().map_err(rr)?, None),
    })
}

/// The 3D frames of every run: the deck deflected by the midpoint dynamic solution, the
/// measured deflections and the truck, at FPS.
#[allow(clippy::too_many_arguments)]
fn log_frames(
    rec: &rerun::RecordingStream,
    clock: &Clock,
    motions: &[DeckMotion],
    measured: &FrameMeasurements,
    bridge: &Bridge,
    vehicle: &Vehicle,
    exaggeration: f64,
    summary: &mut ExportSummary,
) -> Result<(), ExportError> {
    let (depth, _) = scene::depths(bridge);
    let truck = (vehicle.length(), vehicle.half_width());
    for (m, meas) in motions.iter().zip(measured) {
        for k in 0..m.times_ns.len() {
            clock.set(rec, m.times_ns[k], None);
            scene::log_frame(rec, &m.run, m, k, exaggeration, depth, &meas[k], truck)?;
            summary.frames += 1;
        }
    }
    Ok(())
}

/// One run's tab: panels by quantity and girder, overview ranges, the 3D eye.
fn run_layout(
    run: &str,
    groups: &[(String, Vec<String>)],
    check_runs: &[RunCheck],
    bridge: &Bridge,
    marks: &[SensorMark],
    exaggeration: f64,
) -> RunLayout {
    let mut out = RunLayout {
        run: run.to_string(),
        groups: vec![],
        overviews: vec![],
        eye: scene::eye(bridge, marks),
        exaggeration,
    };
    for (q, ids) in groups {
        let (unit, scale) = unit_label("", q);
        let panels = ids
            .iter()
            .map(|id| layout::Panel {
                origin: format!("/runs/{run}/{q}/{id}"),
                title: panel_title(id, check_of(check_runs, run, id), unit, scale),
            })
            .collect();
        out.groups.push((q.clone(), panels));
        let checks: Vec<&SensorCheck> = ids
            .iter()
            .filter_map(|id| check_of(check_runs, run, id))
            .collect();
        if !checks.is_empty() {
            out.overviews.push((
                format!("/overview/{run}/{q}"),
                format!("{run} peak {q} [{unit}]: bounds (whisker), measured (dot)"),
                scene::overview(&checks, scale, unit).range,
            ));
        }
    }
    out
}

/// Measured deflections at the frames of each motion: `[motion][frame]` → (x, y, value m).
type FrameMeasurements = Vec<Vec<Vec<(f32, f32, f32)>>>;

/// Per sensor and run the measured, lower, midpoint, upper and best-fit series and the
/// samples outside the bounds; returns the measured deflections at the motions' frames.
/// Sensors are read and sent one at a time, so memory holds one sensor's samples (and
/// Rerun's copy of them while it is sent), however long the recording.
fn log_series(
    rec: &rerun::RecordingStream,
    reader: &CampaignReader,
    clock: &Clock,
    check_runs: &[RunCheck],
    motions: &[DeckMotion],
    summary: &mut ExportSummary,
) -> Result<FrameMeasurements, ExportError> {
    let manifest = reader.manifest();
    let bridge_marks = models(reader).map(|(b, _)| sensor_marks(manifest, &b))?;
    let mut at_frames: FrameMeasurements = motions
        .iter()
        .map(|m| vec![Vec::new(); m.times_ns.len()])
        .collect();
    for sensor in &manifest.sensors {
        let s = &reader.sensor_series(&sensor.id)?;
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
            let c = check_of(check_runs, &run.id, &s.sensor_id);
            summary.violations +=
                log_sensor_run(rec, clock, run, s, bounds.as_ref(), best_fit.as_ref(), c)?;
        }
        // The measured deflection (baseline removed) at every frame of every motion.
        let mark = bridge_marks.iter().find(|m| m.id == s.sensor_id);
        let (Some(mark), "deflection") = (mark, s.quantity.as_str()) else {
            continue;
        };
        for (m, frames) in motions.iter().zip(at_frames.iter_mut()) {
            let base = check_of(check_runs, &m.run, &s.sensor_id)
                .and_then(|c| c.baseline_offset)
                .unwrap_or(0.0);
            for (k, &t) in m.times_ns.iter().enumerate() {
                let i = s.log_time.partition_point(|&x| x <= t);
                if i == 0 || t - s.log_time[i - 1] > 1_000_000_000 {
                    continue;
                }
                let v = s.value[i - 1];
                if v.is_finite() {
                    frames[k].push((mark.xyz[0], mark.xyz[1], (v - base) as f32));
                }
            }
        }
    }
    Ok(at_frames)
}

/// One sensor in one run; returns the number of samples outside the bounds.
fn log_sensor_run(
    rec: &rerun::RecordingStream,
    clock: &Clock,
    run: &crate::store::RunRecord,
    s: &crate::campaign::SensorSeries,
    bounds: Option<&crate::store::BoundsSeries>,
    best_fit: Option<&(Vec<u64>, Vec<f64>)>,
    check: Option<&SensorCheck>,
) -> Result<usize, ExportError> {
    let (unit, scale) = unit_label(&s.unit, &s.quantity);
    let base = format!("runs/{}/{}/{}", run.id, s.quantity, s.sensor_id);
    let window = |times: &[u64]| -> Vec<usize> {
        (0..times.len())
            .filter(|&k| times[k] >= run.start_ns && times[k] <= run.end_ns)
            .collect()
    };
    let log_line = |name: &str, color: [u8; 4], width: f32, values: &[f64], times: &[u64]| {
        let idx = window(times);
        if idx.is_empty() {
            return Ok::<(), ExportError>(());
        }
        let path = format!("{base}/{name}");
        rec.log_static(
            path.as_str(),
            &rerun::SeriesLines::new()
                .with_colors([col(color)])
                .with_names([format!("{} {name} [{unit}]", s.sensor_id)])
                .with_widths([width]),
        )
        .map_err(rr)?;
        let t: Vec<u64> = idx.iter().map(|&k| times[k]).collect();
        rec.send_columns(
            path.as_str(),
            clock.columns(&t),
            rerun::Scalars::new(idx.iter().map(|&k| values[k] * scale))
                .columns_of_unit_batches()
                .map_err(rr)?,
        )
        .map_err(rr)?;
        Ok(())
    };
    log_line("measured", MEASURED, 1.5, &s.value, &s.log_time)?;
    let Some(b) = bounds else { return Ok(0) };
    log_line("lower", BOUND, 1.0, &b.lower, &b.log_time)?;
    log_line("midpoint", MIDPOINT, 1.0, &b.midpoint, &b.log_time)?;
    log_line("upper", BOUND, 1.0, &b.upper, &b.log_time)?;
    if let Some((times, values)) = best_fit {
        log_line("best_fit", BEST_FIT, 1.0, values, times)?;
    }
    // Samples outside [lower − tol, upper + tol] (the check's tolerance for this run).
    let tol = check.map(|c| c.tolerance).unwrap_or(0.0);
    let (vt, vv) = outside_samples(s, b, tol, &window(&s.log_time));
    let path = format!("{base}/outside");
    rec.log_static(
        path.as_str(),
        &rerun::SeriesPoints::new()
            .with_colors([col(FAIL)])
            .with_names([format!("{} outside bounds [{unit}]", s.sensor_id)])
            .with_markers([rerun::components::MarkerShape::Cross])
            .with_marker_sizes([4.0]),
    )
    .map_err(rr)?;
    if !vt.is_empty() {
        rec.send_columns(
            path.as_str(),
            clock.columns(&vt),
            rerun::Scalars::new(vv.iter().map(|v| v * scale))
                .columns_of_unit_batches()
                .map_err(rr)?,
        )
        .map_err(rr)?;
    }
    Ok(vt.len())
}

/// The measured samples (of those at `indices`) outside [lower − tol, upper + tol] at a time
/// the bounds have: their times and values.
fn outside_samples(
    s: &crate::campaign::SensorSeries,
    b: &crate::store::BoundsSeries,
    tol: f64,
    indices: &[usize],
) -> (Vec<u64>, Vec<f64>) {
    let mut vt = Vec::new();
    let mut vv = Vec::new();
    for &k in indices {
        let t = s.log_time[k];
        if let Ok(j) = b.log_time.binary_search(&t) {
            let v = s.value[k];
            if v.is_finite() && (v < b.lower[j] - tol || v > b.upper[j] + tol) {
                vt.push(t);
                vv.push(v);
            }
        }
    }
    (vt, vv)
}

/// The verdicts as text-log entries: every verdict at the start of the timeline (the
/// earliest time since entry of any run, at the run's first sample), and each sensor's
/// again at its worst exceedance (or its measured peak).
fn log_verdicts(
    rec: &rerun::RecordingStream,
    reader: &CampaignReader,
    clock: &Clock,
    check_runs: &[RunCheck],
) -> Result<(), ExportError> {
    for run in check_runs {
        let Some(r) = reader.runs().iter().find(|r| r.id == run.run) else {
            continue;
        };
        clock.set(rec, r.start_ns, Some(clock.first_since));
        let why = if run.reasons.is_empty() {
            String::new()
        } else {
            format!(" — {}", run.reasons.join("; "))
        };
        log_text(
            rec,
            &format!("verdicts/{}", run.run),
            format!(
                "run {}: {}{why}",
                run.run,
                run.verdict.as_str().to_uppercase()
            ),
            run.verdict,
        )?;
        for c in &run.sensors {
            log_sensor_verdict(rec, clock, r.start_ns, &run.run, c)?;
        }
    }
    rec.reset_time();
    Ok(())
}

/// A text-log entry of the verdict level (a pass is INFO, anything else ERROR).
fn log_text(
    rec: &rerun::RecordingStream,
    path: &str,
    body: String,
    verdict: Verdict,
) -> Result<(), ExportError> {
    let level = if verdict == Verdict::Pass {
        rerun::TextLogLevel::INFO
    } else {
        rerun::TextLogLevel::ERROR
    };
    rec.log(path, &rerun::TextLog::new(body).with_level(level))
        .map_err(rr)
}

/// One sensor's verdict at the start of the timeline, and again at its worst exceedance
/// (or its measured peak).
fn log_sensor_verdict(
    rec: &rerun::RecordingStream,
    clock: &Clock,
    run_start_ns: u64,
    run: &str,
    c: &SensorCheck,
) -> Result<(), ExportError> {
    clock.set(rec, run_start_ns, Some(clock.first_since));
    let (unit, scale) = unit_label(&c.unit, &c.quantity);
    let path = format!("verdicts/{run}/{}", c.sensor);
    let msg = if c.message.is_empty() {
        String::new()
    } else {
        format!(" — {}", c.message)
    };
    let verdict = c.verdict.as_str().to_uppercase();
    log_text(
        rec,
        &path,
        format!("{run} {}: {verdict}{msg}", c.sensor),
        c.verdict,
    )?;
    let at = c
        .worst_exceedance_time
        .as_deref()
        .or(c.measured_peak_time.as_deref())
        .and_then(parse_ns);
    let Some(ns) = at.filter(|&n| n >= 0) else {
        return Ok(());
    };
    clock.set(rec, ns as u64, None);
    let what = if c.worst_exceedance > 0.0 {
        format!(
            "worst exceedance {:.3} {unit} outside the bounds",
            c.worst_exceedance * scale
        )
    } else {
        "measured peak (inside the bounds)".to_string()
    };
    log_text(
        rec,
        &path,
        format!("{run} {}: {verdict}, {what}", c.sensor),
        c.verdict,
    )
}

/// Road profile under each wheel track against distance.
fn log_road(rec: &rerun::RecordingStream, reader: &CampaignReader) -> Result<(), ExportError> {
    let Ok(profile) = reader.road_profile() else {
        return Ok(());
    };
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
    Ok(())
}

/// The static scene: the deck, the sensors of each run by verdict and the peak overviews.
fn log_scene(
    rec: &rerun::RecordingStream,
    reader: &CampaignReader,
    bridge: &Bridge,
    marks: &[SensorMark],
    check_runs: &[RunCheck],
) -> Result<(), ExportError> {
    rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
        .map_err(rr)?;
    scene::log_bridge(rec, bridge)?;
    let groups = sensor_groups(reader.manifest());
    for run in reader.runs() {
        let verdict = |id: &str| check_of(check_runs, &run.id, id).map(|c| c.verdict);
        scene::log_sensors(rec, &run.id, marks, &verdict)?;
        for (q, ids) in &groups {
            let (unit, scale) = unit_label("", q);
            let checks: Vec<&SensorCheck> = ids
                .iter()
                .filter_map(|id| check_of(check_runs, &run.id, id))
                .collect();
            if !checks.is_empty() {
                scene::overview(&checks, scale, unit)
                    .log(rec, &format!("overview/{}/{q}", run.id))?;
            }
        }
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::unit_label;

    #[test]
    fn unit_label_scales_si_units_and_keeps_others() {
        assert_eq!(unit_label("m", "deflection"), ("mm", 1e3));
        assert_eq!(unit_label("", "deflection"), ("mm", 1e3));
        assert_eq!(unit_label("m/m", "strain"), ("µε", 1e6));
        // A unit that is not the quantity's SI unit is shown as stored, not rescaled.
        assert_eq!(unit_label("mm", "deflection"), ("mm", 1.0));
        assert_eq!(unit_label("µε", "strain"), ("µε", 1.0));
        assert_eq!(unit_label("kN", "force"), ("kN", 1.0));
    }
}
