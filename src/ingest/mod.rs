//! Ingest: raw field recordings → typed samples in SI → a campaign MCAP file.
//!
//! Readers for generic CSV (wide: one time column and one column per sensor; long: time,
//! sensor, value), Campbell Scientific TOA5 tables ([`table`]) and road profiles in ERD and
//! CSV ([`profile`]). Calibration and unit conversion happen here, at the edge; times
//! become ns since the Unix epoch (absolute, or relative to the run's start). Nothing is
//! dropped silently: gaps (an interval > 1.5 × nominal), missing/NaN/INF values and values
//! outside `valid_range` are kept and flagged, and counted per run and sensor; time that
//! does not increase is an error naming the file and line. Every sensor of the manifest must
//! appear in exactly one file of every run (unless declared in `missing_sensors`), and every
//! column must be a sensor or listed in `ignore_columns`.
//!
//! This module knows raw formats; it must not know the MCAP layout (it hands an
//! [`IngestedCampaign`] to [`crate::store::write_ingested`]) or any physics.
//!
//! Files are parsed in parallel (one thread per core), each from its bytes in memory with
//! one reused CSV record and no allocation per sample; parsing 5 M samples takes about
//! 0.5 s, and the whole ingest, MCAP writing included, about 1.7 M samples/s
//! (`cargo run --release --example bench_ingest`).

pub mod catman;
pub mod delimited;
pub mod lvm;
pub mod profile;
pub mod runs;
pub mod sniff;
pub mod table;
pub mod tob1;

use crate::campaign::{
    flags, Campaign, CampaignError, ProfileTrack, QualityCounts, RawFormat, RoadProfile,
    SensorSeries,
};
use crate::store::{
    self, IngestedCampaign, InputFile, RunFileRecord, RunRecord, RunSensorQuality, StoreError,
    WriteSummary,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Errors of ingest: a bad manifest, an unreadable or malformed raw file, data that does not
/// match the manifest, or a failure writing the output.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    #[error(transparent)]
    Campaign(#[from] CampaignError),
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("{path}: cannot read: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A raw file does not match its declared format or the manifest.
    #[error("{path}:{} {message}", line.map(|l| format!(" line {l}:")).unwrap_or_default())]
    Format {
        path: String,
        line: Option<u64>,
        message: String,
    },
    /// The data of a run do not cover the manifest's sensors (or cover one twice).
    #[error("{manifest}: run \"{run}\": {message}")]
    Coverage {
        manifest: String,
        run: String,
        message: String,
    },
}

/// Longest message a format error carries.
pub const MAX_MESSAGE_CHARS: usize = 400;

fn shorten_message(m: String) -> String {
    let n = m.chars().count();
    if n <= MAX_MESSAGE_CHARS {
        return m;
    }
    let head: String = m.chars().take(MAX_MESSAGE_CHARS - 100).collect();
    let tail: String = m.chars().skip(n - 60).collect();
    format!(
        "{head} … [{} characters cut] … {tail}",
        n - (MAX_MESSAGE_CHARS - 100) - 60
    )
}

impl IngestError {
    /// A format error. Messages quote the offending text; a quote of a huge line (a 10 MB
    /// line without separators) is cut to [`MAX_MESSAGE_CHARS`] characters.
    pub(crate) fn format(path: &str, line: Option<u64>, message: String) -> Self {
        IngestError::Format {
            path: path.to_string(),
            line,
            message: shorten_message(message),
        }
    }
}

/// Progress of an ingest: `stage` is `"read"` (units: bytes of raw files) or `"write"`
/// (units: messages).
pub type ProgressFn<'a> = dyn FnMut(&str, u64, u64) + 'a;

/// What [`ingest`] did.
#[derive(Debug, Clone)]
pub struct IngestReport {
    pub output: PathBuf,
    pub sensors: usize,
    pub runs: usize,
    pub tracks: usize,
    pub sensor_samples: u64,
    pub profile_samples: u64,
    pub quality: QualityCounts,
    pub written: WriteSummary,
}

fn media_type(name: &str, format: Option<RawFormat>) -> &'static str {
    let lower = name.to_ascii_lowercase();
    match format {
        Some(RawFormat::CsvWide | RawFormat::CsvLong) => return "text/csv",
        Some(RawFormat::Toa5 | RawFormat::Lvm | RawFormat::Catman) => return "text/plain",
        Some(RawFormat::Tob1) => return "application/octet-stream",
        None => {}
    }
    if lower.ends_with(".toml") {
        "application/toml"
    } else if lower.ends_with(".json") {
        "application/json"
    } else if lower.ends_with(".csv") {
        "text/csv"
    } else if lower.ends_with(".erd") || lower.ends_with(".txt") || lower.ends_with(".dat") {
        "text/plain"
    } else {
        "application/octet-stream"
    }
}

fn read_file(c: &Campaign, rel: &str) -> Result<(PathBuf, Vec<u8>), IngestError> {
    let p = c.resolve(rel);
    let data = crate::input::read_file(&p, crate::input::MAX_DATA_BYTES).map_err(|source| {
        IngestError::Io {
            path: rel.to_string(),
            source,
        }
    })?;
    Ok((p, data))
}

/// Marks samples that follow an interval longer than 1.5 × the nominal one.
pub fn flag_gaps(s: &mut SensorSeries, nominal_dt_ns: f64) {
    let limit = 1.5 * nominal_dt_ns;
    for i in 1..s.len() {
        if (s.log_time[i] - s.log_time[i - 1]) as f64 > limit {
            s.flags[i] |= flags::GAP_BEFORE;
        }
    }
}

struct Task<'a> {
    run: usize,
    file: usize,
    shown: &'a str,
    bytes: &'a [u8],
}

/// Reads every raw and profile file of a campaign into SI samples, ready for
/// [`store::write_ingested`].
pub fn read_campaign<'a>(
    c: &'a Campaign,
    progress: &mut ProgressFn<'_>,
) -> Result<IngestedCampaign<'a>, IngestError> {
    let m = &c.manifest;
    let manifest_shown = c.manifest_display();
    let mut files: Vec<InputFile> = Vec::new();
    for rel in [&m.bridge.model, &m.vehicle.model] {
        let (source, data) = read_file(c, rel)?;
        if !files.iter().any(|f| &f.name == rel) {
            files.push(InputFile {
                name: rel.clone(),
                media_type: media_type(rel, None).into(),
                data,
                source,
                on_disk: None,
            });
        }
    }
    // Raw data files (read once; released once parsed, attached from disk).
    // A file shared by runs (a continuous record) is read once; a run's later copies
    // stay empty and its parse reads the first copy.
    let mut raw: Vec<Vec<Vec<u8>>> = Vec::new();
    let mut raw_paths: Vec<Vec<PathBuf>> = Vec::new();
    let mut first_of: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    for (ri, r) in m.runs.iter().enumerate() {
        let mut v = Vec::new();
        let mut p = Vec::new();
        for (fi, f) in r.files.iter().enumerate() {
            if let Some(&(r0, f0)) = first_of.get(f.path.as_str()) {
                v.push(Vec::new());
                p.push(raw_paths[r0][f0].clone());
                continue;
            }
            let (path, data) = read_file(c, &f.path)?;
            first_of.insert(f.path.as_str(), (ri, fi));
            v.push(data);
            p.push(path);
        }
        raw.push(v);
        raw_paths.push(p);
    }
    let tasks: Vec<Task<'_>> = m
        .runs
        .iter()
        .enumerate()
        .flat_map(|(ri, r)| {
            let raw = &raw;
            let first_of = &first_of;
            r.files.iter().enumerate().map(move |(fi, f)| {
                let (r0, f0) = first_of[f.path.as_str()];
                Task {
                    run: ri,
                    file: fi,
                    shown: f.path.as_str(),
                    bytes: &raw[r0][f0],
                }
            })
        })
        .collect();
    let total_bytes: u64 = tasks.iter().map(|t| t.bytes.len() as u64).sum();
    progress("read", 0, total_bytes);
    let results = parse_parallel(c, &tasks, total_bytes, progress);
    // The raw bytes are released once parsed: the attachments are streamed from the files
    // at write time and must have the size and CRC of what was parsed.
    let task_of: BTreeMap<(usize, usize), usize> = tasks
        .iter()
        .enumerate()
        .map(|(i, t)| ((t.run, t.file), i))
        .collect();
    drop(tasks);
    let parsed: Vec<Vec<(u64, u32)>> = raw
        .iter_mut()
        .map(|files| {
            files
                .iter_mut()
                .map(|b| {
                    let facts = (b.len() as u64, crc32fast::hash(b));
                    *b = Vec::new();
                    facts
                })
                .collect()
        })
        .collect();

    // Assemble per run, in order of start time.
    let mut order: Vec<usize> = (0..m.runs.len()).collect();
    order.sort_by_key(|&i| m.runs[i].start.unix_ns());
    let mut results: Vec<Option<Result<table::FileData, IngestError>>> =
        results.into_iter().map(Some).collect();
    let index_of = |ri: usize, fi: usize| task_of[&(ri, fi)];
    let mut all: Vec<SensorSeries> = m
        .sensors
        .iter()
        .map(|s| SensorSeries::new(&s.id, s.kind.quantity(), s.kind.si_unit()))
        .collect();
    let mut last_run: Vec<Option<(String, u64)>> = vec![None; m.sensors.len()];
    let mut run_records: Vec<(usize, RunRecord)> = Vec::new();
    let mut extra_metadata: Vec<(String, BTreeMap<String, String>)> = Vec::new();
    for &ri in &order {
        let run = &m.runs[ri];
        let coverage = |message: String| IngestError::Coverage {
            manifest: manifest_shown.clone(),
            run: run.id.clone(),
            message,
        };
        let mut per: Vec<Option<(SensorSeries, &str)>> = vec![None; m.sensors.len()];
        for (fi, f) in run.files.iter().enumerate() {
            let data = results[index_of(ri, fi)]
                .take()
                .expect("each result used once")?;
            let mut facts = data.facts;
            facts.insert("run".into(), run.id.clone());
            let key = format!("file:{}", f.path);
            match extra_metadata.iter_mut().find(|(k, _)| *k == key) {
                Some((_, md)) => {
                    let runs = md.entry("run".into()).or_default();
                    runs.push(',');
                    runs.push_str(&run.id);
                }
                None => extra_metadata.push((key, facts)),
            }
            for (slot, s) in data.series {
                let s = match run.window_ns {
                    Some((a, b)) => s.window(a, b.saturating_add(1)),
                    None => s,
                };
                if let Some((_, other)) = &per[slot] {
                    return Err(coverage(format!(
                        "sensor \"{}\" appears in two files: {other} and {}",
                        m.sensors[slot].id, f.path
                    )));
                }
                per[slot] = Some((s, f.path.as_str()));
            }
        }
        let mut sensors = BTreeMap::new();
        let mut end_ns = run.start.unix_ns();
        for (slot, sensor) in m.sensors.iter().enumerate() {
            let declared_missing = run.missing_sensors.iter().any(|x| x == &sensor.id);
            match per[slot].take() {
                None if declared_missing => {}
                None => {
                    return Err(coverage(format!(
                        "sensor \"{}\" is in the manifest but in none of the run's files ({}); \
                         map its column in [run.file.columns] or list it in missing_sensors",
                        sensor.id,
                        run.files
                            .iter()
                            .map(|f| f.path.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )))
                }
                Some((_, file)) if declared_missing => {
                    return Err(coverage(format!(
                        "sensor \"{}\" is listed in missing_sensors but has data in {file}",
                        sensor.id
                    )))
                }
                Some((mut s, file)) => {
                    if s.is_empty() {
                        return Err(coverage(format!(
                            "sensor \"{}\" has no samples in {file}",
                            sensor.id
                        )));
                    }
                    runs::check_rate(sensor, &s, file).map_err(&coverage)?;
                    flag_gaps(&mut s, sensor.nominal_dt_ns());
                    let q = s.quality();
                    let (first, last) = (s.log_time[0], *s.log_time.last().expect("non-empty"));
                    if let Some((prev_run, prev_last)) = &last_run[slot] {
                        if first <= *prev_last {
                            return Err(coverage(format!(
                                "sensor \"{}\": this run starts at {} but run \"{prev_run}\" ends at {}: runs overlap in time",
                                sensor.id,
                                crate::campaign::time::format_ns(first, m.utc_offset()),
                                crate::campaign::time::format_ns(*prev_last, m.utc_offset())
                            )));
                        }
                    }
                    last_run[slot] = Some((run.id.clone(), last));
                    end_ns = end_ns.max(last);
                    sensors.insert(
                        sensor.id.clone(),
                        RunSensorQuality {
                            samples: q.samples,
                            gaps: q.gaps,
                            nan: q.nan,
                            inf: q.inf,
                            out_of_range: q.out_of_range,
                            first_ns: first,
                            last_ns: last,
                        },
                    );
                    let dst = &mut all[slot];
                    if dst.is_empty() {
                        // The first run of this sensor: moved, not copied.
                        dst.log_time = s.log_time;
                        dst.value = s.value;
                        dst.flags = s.flags;
                        dst.sequence = s.sequence;
                    } else {
                        dst.log_time.extend_from_slice(&s.log_time);
                        dst.value.extend_from_slice(&s.value);
                        dst.flags.extend_from_slice(&s.flags);
                        dst.sequence.extend_from_slice(&s.sequence);
                    }
                }
            }
        }
        let start_ns = run.start.unix_ns();
        run_records.push((
            ri,
            RunRecord {
                id: run.id.clone(),
                lane: match &run.lane {
                    crate::campaign::quantity::LaneRef::Name(n) => n.clone(),
                    crate::campaign::quantity::LaneRef::Position(_) => String::new(),
                },
                lane_y: m.lane_y(run),
                direction: run.direction.as_str().into(),
                speed: run.speed.0,
                start: run.start.to_rfc3339(),
                start_ns,
                end_ns,
                entry_time_ns: run.entry_time.and_then(|e| e.unix_ns(start_ns)),
                description: run.description.clone(),
                files: run
                    .files
                    .iter()
                    .map(|f| RunFileRecord {
                        path: f.path.clone(),
                        format: f.format.as_str().into(),
                    })
                    .collect(),
                missing_sensors: run.missing_sensors.clone(),
                sensors,
            },
        ));
    }
    run_records.sort_by_key(|(ri, _)| *ri);
    let runs: Vec<RunRecord> = run_records.into_iter().map(|(_, r)| r).collect();
    for (ri, r) in m.runs.iter().enumerate() {
        for (fi, f) in r.files.iter().enumerate() {
            if !files.iter().any(|x| x.name == f.path) && first_of[f.path.as_str()] == (ri, fi) {
                files.push(InputFile {
                    name: f.path.clone(),
                    media_type: media_type(&f.path, Some(f.format)).into(),
                    data: Vec::new(),
                    source: raw_paths[ri][fi].clone(),
                    on_disk: Some(parsed[ri][fi]),
                });
            }
        }
    }

    // Road profiles.
    let mut tracks: Vec<ProfileTrack> = Vec::new();
    let mut track_md = Vec::new();
    let mut profile_md = BTreeMap::new();
    for (i, p) in m.road_profiles.iter().enumerate() {
        let (path, data) = read_file(c, &p.path)?;
        let pd = profile::read_profile(p, &p.path, &path, &data)?;
        for (k, v) in pd.facts {
            profile_md.insert(format!("file.{i}.{k}"), v);
        }
        profile_md.insert(format!("file.{i}.path"), p.path.clone());
        profile_md.insert(format!("file.{i}.x_start_m"), format!("{}", p.x_start.0));
        profile_md.insert(
            format!("file.{i}.direction"),
            p.direction
                .unwrap_or(crate::campaign::Direction::IncreasingX)
                .as_str()
                .into(),
        );
        profile_md.insert(
            format!("file.{i}.filtered"),
            p.filtered.clone().unwrap_or_else(|| "not stated".into()),
        );
        if let Some(d) = &p.description {
            profile_md.insert(format!("file.{i}.description"), d.clone());
        }
        tracks.extend(pd.tracks);
        track_md.extend(pd.track_metadata);
        if !files.iter().any(|x| x.name == p.path) {
            files.push(InputFile {
                name: p.path.clone(),
                media_type: media_type(&p.path, None).into(),
                data,
                source: path,
                on_disk: None,
            });
        }
    }
    if !tracks.is_empty() {
        for t in &tracks {
            if let Some((a, b)) = t.extent() {
                profile_md.insert(format!("track.{}.x_range_m", t.name), format!("{a},{b}"));
            }
            profile_md.insert(format!("track.{}.y_m", t.name), format!("{}", t.y));
            profile_md.insert(
                format!("track.{}.missing", t.name),
                t.flags.iter().filter(|&&f| f != 0).count().to_string(),
            );
        }
        extra_metadata.push(("road_profile".into(), profile_md));
    }

    Ok(IngestedCampaign {
        manifest: m,
        manifest_text: &c.manifest_text,
        manifest_path: c.manifest_path.clone(),
        files,
        series: all,
        profile: RoadProfile { tracks },
        profile_channel_metadata: track_md,
        runs,
        extra_metadata,
    })
}

fn parse_parallel(
    c: &Campaign,
    tasks: &[Task<'_>],
    total_bytes: u64,
    progress: &mut ProgressFn<'_>,
) -> Vec<Result<table::FileData, IngestError>> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let m = &c.manifest;
    let parse = |t: &Task<'_>| {
        let run = &m.runs[t.run];
        let spec = &run.files[t.file];
        let ctx = table::FileContext {
            manifest: m,
            shown: t.shown,
            spec,
            run_start_ns: run.time_origin_ns,
            utc_offset: spec
                .utc_offset
                .map(|o| o.0)
                .unwrap_or_else(|| m.utc_offset()),
        };
        table::read_table(&ctx, t.bytes)
    };
    let workers = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(tasks.len())
        .max(1);
    let mut results: Vec<Option<Result<table::FileData, IngestError>>> =
        (0..tasks.len()).map(|_| None).collect();
    if workers == 1 {
        let mut done = 0;
        for (i, t) in tasks.iter().enumerate() {
            results[i] = Some(parse(t));
            done += t.bytes.len() as u64;
            progress("read", done, total_bytes);
        }
    } else {
        let next = AtomicUsize::new(0);
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::scope(|s| {
            for _ in 0..workers {
                let tx = tx.clone();
                let next = &next;
                let parse = &parse;
                s.spawn(move || loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= tasks.len() {
                        break;
                    }
                    if tx.send((i, parse(&tasks[i]))).is_err() {
                        break;
                    }
                });
            }
            drop(tx);
            let mut done = 0;
            for (i, r) in rx {
                done += tasks[i].bytes.len() as u64;
                results[i] = Some(r);
                progress("read", done, total_bytes);
            }
        });
    }
    results
        .into_iter()
        .map(|r| r.expect("every task ran"))
        .collect()
}

/// Ingests the campaign at `campaign` (a directory holding `campaign.toml`, or a manifest
/// path) into the MCAP file `output`. Inputs are never modified; `output` must not be one.
pub fn ingest(
    campaign: &Path,
    output: &Path,
    progress: &mut ProgressFn<'_>,
) -> Result<IngestReport, IngestError> {
    let c = runs::with_detected_runs(Campaign::load(campaign)?)?;
    let data = read_campaign(&c, progress)?;
    let mut quality = QualityCounts::default();
    for s in &data.series {
        quality.add(&s.quality());
    }
    let sensor_samples = data.series.iter().map(|s| s.len() as u64).sum();
    let profile_samples = data.profile.tracks.iter().map(|t| t.x.len() as u64).sum();
    let written = store::write_ingested(output, &data, &mut |d, t| progress("write", d, t))?;
    Ok(IngestReport {
        output: output.to_path_buf(),
        sensors: c.manifest.sensors.len(),
        runs: c.manifest.runs.len(),
        tracks: data.profile.tracks.len(),
        sensor_samples,
        profile_samples,
        quality,
        written,
    })
}
