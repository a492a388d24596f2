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
//! Files are parsed in parallel (one thread per core) with one reused CSV record and no
//! allocation per sample. [`ingest`] bounds memory by buffers, not by the recording
//! ([`read_campaign_spilled`]): every raw file is read from disk through a bounded buffer
//! (text and CSV line by line, TOB1 a chunk of whole records at a time; never held whole; a
//! message's line is found by reading the file again), a file that runs read alike (a
//! record cut by windows) once, keeping only the samples inside those runs' windows
//! ([`table::Windowed`]: every row is still read and checked, so a fault outside the
//! windows is reported as before), and every file's samples are spilled per sensor to a
//! scratch directory beside the output ([`crate::output::ScratchDir`]); a run's share of a
//! sensor is a segment of its file's spill (its window), with gaps flagged as it is read.
//! The runs a `[record.detect]` finds come from one streaming pass over the record
//! ([`detect`]), whose parse the ingest of those runs reuses. [`read_campaign`] does the
//! same in memory (every raw file read whole, a shared record parsed once into the samples
//! of its runs' windows, each run copying its own window) for callers that want the
//! samples (`watch`, tests); both share the assembly ([`SeriesStore`]) and give
//! byte-identical MCAP files (`tests/ingest_streaming.rs`).
//! Throughput: `cargo run --release --example bench_ingest`.

pub mod catman;
pub mod delimited;
pub mod detect;
pub mod hints;
pub mod lvm;
pub mod profile;
pub mod read;
pub(crate) mod rows;
pub mod runs;
pub mod sniff;
pub mod table;
pub mod threshold;
pub mod tob1;

use crate::campaign::{
    flags, Campaign, CampaignError, ProfileTrack, QualityCounts, RawFormat, RoadProfile,
    SensorSeries,
};
use crate::progress::{self, Progress};
use crate::store::spill::{Segment, SpillFile, SpillWriter, SpilledSeries};
use crate::store::{
    self, IngestedCampaign, InputFile, RunFileRecord, RunRecord, RunSensorQuality, StoreError,
    WriteSummary,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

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
    /// Samples could not be spilled to (or read back from) the scratch directory.
    #[error("{path}: cannot spill its samples to a temporary file beside the output: {source}")]
    Scratch {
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
    /// The windows of the runs that share this parse (`None`: every sample is used).
    windows: table::Windows,
}

/// One raw file's samples per sensor (`P`: in memory or spilled), as its reader gave them.
#[derive(Clone)]
pub(crate) struct ParsedFile<P> {
    pub(crate) series: Vec<(usize, P)>,
    pub(crate) facts: BTreeMap<String, String>,
}

/// The parses of the raw files and the uses left of each: a parse used by several runs (a
/// record they read alike) is shared (its last use takes it).
struct Parses<P> {
    slots: Vec<Option<Result<ParsedFile<P>, IngestError>>>,
    uses: Vec<usize>,
}

impl<P: Clone> Parses<P> {
    /// `results[k]`, used once per entry of `parse_of` that is `k`.
    fn new(results: Vec<Result<ParsedFile<P>, IngestError>>, parse_of: &[usize]) -> Self {
        let mut uses = vec![0; results.len()];
        for &k in parse_of {
            uses[k] += 1;
        }
        Parses {
            slots: results.into_iter().map(Some).collect(),
            uses,
        }
    }

    /// Parse `k` for one of its uses (an error ends the assembly: it is taken).
    fn get(&mut self, k: usize) -> Result<ParsedFile<P>, IngestError> {
        self.uses[k] -= 1;
        let slot = &mut self.slots[k];
        match slot {
            Some(Ok(p)) if self.uses[k] > 0 => Ok(p.clone()),
            _ => slot.take().expect("each parse used as counted"),
        }
    }
}

/// Where the assembly keeps the campaign's series: in memory ([`read_campaign`]) or as
/// spilled segments ([`read_campaign_spilled`]). A run's window of a file's samples is
/// `Taken`; the checks of a run see its length, first times and extent.
trait SeriesStore {
    type Part;
    type Taken;
    fn take(
        &self,
        part: Self::Part,
        window: Option<(u64, u64)>,
    ) -> Result<Self::Taken, IngestError>;
    fn len(t: &Self::Taken) -> u64;
    /// Times of the first (up to) 10 001 samples, for the rate check.
    fn head_times(t: &Self::Taken) -> Result<SensorSeries, IngestError>;
    fn extent(t: &Self::Taken) -> Result<(u64, u64), IngestError>;
    /// Flags the gaps (intervals above 1.5 × `nominal_dt_ns`) and counts the flags.
    fn flag_and_count(
        t: &mut Self::Taken,
        nominal_dt_ns: f64,
    ) -> Result<QualityCounts, IngestError>;
    fn append(&mut self, slot: usize, t: Self::Taken, q: &QualityCounts, first: u64, last: u64);
}

/// The in-memory store: one [`SensorSeries`] per sensor. A file's series are shared by
/// the runs that read it alike; each run copies its window (a run of its own file takes
/// the series, copied only if another run still holds it).
struct MemoryStore(Vec<SensorSeries>);

impl SeriesStore for MemoryStore {
    type Part = Arc<SensorSeries>;
    type Taken = SensorSeries;
    fn take(
        &self,
        s: Arc<SensorSeries>,
        w: Option<(u64, u64)>,
    ) -> Result<SensorSeries, IngestError> {
        Ok(match w {
            Some((a, b)) => s.window(a, b.saturating_add(1)),
            None => Arc::try_unwrap(s).unwrap_or_else(|s| (*s).clone()),
        })
    }
    fn len(t: &SensorSeries) -> u64 {
        t.len() as u64
    }
    fn head_times(t: &SensorSeries) -> Result<SensorSeries, IngestError> {
        let mut h = SensorSeries::new(&t.sensor_id, &t.quantity, &t.unit);
        h.log_time = t.log_time[..t.len().min(10_001)].to_vec();
        Ok(h)
    }
    fn extent(t: &SensorSeries) -> Result<(u64, u64), IngestError> {
        Ok((t.log_time[0], *t.log_time.last().expect("non-empty")))
    }
    fn flag_and_count(t: &mut SensorSeries, nominal: f64) -> Result<QualityCounts, IngestError> {
        flag_gaps(t, nominal);
        Ok(t.quality())
    }
    fn append(&mut self, slot: usize, s: SensorSeries, _: &QualityCounts, _: u64, _: u64) {
        let dst = &mut self.0[slot];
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

/// The spilled store: one [`SpilledSeries`] per sensor, segments of spill files.
struct SpillStore(Vec<SpilledSeries>);

fn scratch_err(file: &str) -> impl Fn(std::io::Error) -> IngestError + '_ {
    move |source| IngestError::Scratch {
        path: file.to_string(),
        source,
    }
}

impl SeriesStore for SpillStore {
    type Part = (Arc<SpillFile>, String);
    type Taken = (Segment, String);
    fn take(
        &self,
        (file, shown): (Arc<SpillFile>, String),
        w: Option<(u64, u64)>,
    ) -> Result<(Segment, String), IngestError> {
        let range = match w {
            Some((a, b)) => {
                let e = scratch_err(&shown);
                file.partition_point(a).map_err(&e)?
                    ..file.partition_point(b.saturating_add(1)).map_err(&e)?
            }
            None => 0..file.len(),
        };
        let seg = Segment {
            file,
            range,
            gap_limit_ns: f64::INFINITY,
        };
        Ok((seg, shown))
    }
    fn len((s, _): &(Segment, String)) -> u64 {
        s.len()
    }
    fn head_times((s, shown): &(Segment, String)) -> Result<SensorSeries, IngestError> {
        let mut h = SensorSeries::new("", "", "");
        let end = s.range.end.min(s.range.start + 10_001);
        h.log_time = s
            .file
            .times(s.range.start..end)
            .map_err(scratch_err(shown))?;
        Ok(h)
    }
    fn extent((s, shown): &(Segment, String)) -> Result<(u64, u64), IngestError> {
        let e = scratch_err(shown);
        let first = s.file.get(s.range.start).map_err(&e)?.t;
        Ok((first, s.file.get(s.range.end - 1).map_err(&e)?.t))
    }
    fn flag_and_count(
        (s, shown): &mut (Segment, String),
        nominal: f64,
    ) -> Result<QualityCounts, IngestError> {
        s.gap_limit_ns = 1.5 * nominal; // as flag_gaps

        s.quality().map_err(scratch_err(shown))
    }
    fn append(
        &mut self,
        slot: usize,
        (s, _): (Segment, String),
        q: &QualityCounts,
        a: u64,
        b: u64,
    ) {
        self.0[slot].push(s, q, a, b);
    }
}

/// What the assembly of the runs produced.
struct Assembled {
    runs: Vec<RunRecord>,
    extra_metadata: Vec<(String, BTreeMap<String, String>)>,
}

/// Assembles the parsed files run by run, in order of start time: coverage of the
/// manifest's sensors, windows, rates, gaps, quality and overlaps; the samples go to `store`.
/// `results` holds parse `task_of[(run, file)]` of each file.
fn assemble<S: SeriesStore>(
    c: &Campaign,
    store: &mut S,
    mut results: Parses<S::Part>,
    task_of: &BTreeMap<(usize, usize), usize>,
) -> Result<Assembled, IngestError>
where
    S::Part: Clone,
{
    let m = &c.manifest;
    let mut order: Vec<usize> = (0..m.runs.len()).collect();
    order.sort_by_key(|&i| m.runs[i].start.unix_ns());
    let mut last_run: Vec<Option<(String, u64)>> = vec![None; m.sensors.len()];
    let mut run_records: Vec<(usize, RunRecord)> = Vec::new();
    let mut extra_metadata: Vec<(String, BTreeMap<String, String>)> = Vec::new();
    for &ri in &order {
        let run = &m.runs[ri];
        let mut per: Vec<Option<(S::Taken, &str)>> = (0..m.sensors.len()).map(|_| None).collect();
        for (fi, f) in run.files.iter().enumerate() {
            let data = results.get(task_of[&(ri, fi)])?;
            note_file_facts(&mut extra_metadata, &run.id, &f.path, data.facts);
            for (slot, part) in data.series {
                let taken = store.take(part, run.window_ns)?;
                if let Some((_, other)) = &per[slot] {
                    return Err(coverage(
                        c,
                        &run.id,
                        format!(
                            "sensor \"{}\" appears in two files: {other} and {}",
                            m.sensors[slot].id, f.path
                        ),
                    ));
                }
                per[slot] = Some((taken, f.path.as_str()));
            }
        }
        let sensors = assemble_run(c, ri, store, per, &mut last_run)?;
        run_records.push((ri, run_record(c, ri, sensors)));
    }
    run_records.sort_by_key(|(ri, _)| *ri);
    Ok(Assembled {
        runs: run_records.into_iter().map(|(_, r)| r).collect(),
        extra_metadata,
    })
}

fn coverage(c: &Campaign, run: &str, message: String) -> IngestError {
    IngestError::Coverage {
        manifest: c.manifest_display(),
        run: run.to_string(),
        message,
    }
}

/// Records a file's facts as the metadata record `file:PATH` (a file shared by runs is
/// recorded once, with every run named).
fn note_file_facts(
    extra: &mut Vec<(String, BTreeMap<String, String>)>,
    run: &str,
    path: &str,
    mut facts: BTreeMap<String, String>,
) {
    facts.insert("run".into(), run.to_string());
    let key = format!("file:{path}");
    match extra.iter_mut().find(|(k, _)| *k == key) {
        Some((_, md)) => {
            let runs = md.entry("run".into()).or_default();
            runs.push(',');
            runs.push_str(run);
        }
        None => extra.push((key, facts)),
    }
}

/// Checks one run's samples of every sensor and adds them to `store`; returns the run's
/// quality per sensor.
fn assemble_run<S: SeriesStore>(
    c: &Campaign,
    ri: usize,
    store: &mut S,
    mut per: Vec<Option<(S::Taken, &str)>>,
    last_run: &mut [Option<(String, u64)>],
) -> Result<BTreeMap<String, RunSensorQuality>, IngestError> {
    let m = &c.manifest;
    let run = &m.runs[ri];
    let err = |message: String| coverage(c, &run.id, message);
    let mut sensors = BTreeMap::new();
    for (slot, sensor) in m.sensors.iter().enumerate() {
        let declared_missing = run.missing_sensors.iter().any(|x| x == &sensor.id);
        match per[slot].take() {
            None if declared_missing => {}
            None => {
                return Err(err(format!(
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
                return Err(err(format!(
                    "sensor \"{}\" is listed in missing_sensors but has data in {file}",
                    sensor.id
                )))
            }
            Some((mut s, file)) => {
                if S::len(&s) == 0 {
                    return Err(err(format!(
                        "sensor \"{}\" has no samples in {file}",
                        sensor.id
                    )));
                }
                runs::check_rate(sensor, &S::head_times(&s)?, file).map_err(&err)?;
                let q = S::flag_and_count(&mut s, sensor.nominal_dt_ns())?;
                let (first, last) = S::extent(&s)?;
                check_no_overlap(c, &sensor.id, first, &last_run[slot]).map_err(&err)?;
                last_run[slot] = Some((run.id.clone(), last));
                sensors.insert(sensor.id.clone(), run_sensor_quality(&q, first, last));
                store.append(slot, s, &q, first, last);
            }
        }
    }
    Ok(sensors)
}

fn check_no_overlap(
    c: &Campaign,
    sensor: &str,
    first: u64,
    prev: &Option<(String, u64)>,
) -> Result<(), String> {
    let Some((prev_run, prev_last)) = prev else {
        return Ok(());
    };
    if first > *prev_last {
        return Ok(());
    }
    let o = c.manifest.utc_offset();
    Err(format!(
        "sensor \"{sensor}\": this run starts at {} but run \"{prev_run}\" ends at {}: runs overlap in time",
        crate::campaign::time::format_ns(first, o),
        crate::campaign::time::format_ns(*prev_last, o)
    ))
}

fn run_sensor_quality(q: &QualityCounts, first: u64, last: u64) -> RunSensorQuality {
    RunSensorQuality {
        samples: q.samples,
        gaps: q.gaps,
        nan: q.nan,
        inf: q.inf,
        out_of_range: q.out_of_range,
        first_ns: first,
        last_ns: last,
    }
}

/// The run's record (channel `/run/<id>`); it ends at its last sample.
fn run_record(c: &Campaign, ri: usize, sensors: BTreeMap<String, RunSensorQuality>) -> RunRecord {
    let m = &c.manifest;
    let run = &m.runs[ri];
    let start_ns = run.start.unix_ns();
    let end_ns = sensors.values().map(|q| q.last_ns).fold(start_ns, u64::max);
    RunRecord {
        id: run.id.clone(),
        lane: match &run.lane {
            crate::campaign::quantity::LaneRef::Name(n) => n.clone(),
            crate::campaign::quantity::LaneRef::Position(_) => String::new(),
        },
        lane_y: m.lane_y(run),
        direction: run.direction,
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
    }
}

/// The bridge and vehicle model files, attached verbatim.
fn model_files(c: &Campaign) -> Result<Vec<InputFile>, IngestError> {
    let m = &c.manifest;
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
                prefix: false,
            });
        }
    }
    Ok(files)
}

/// The first `(run, file)` that names each raw file: a file shared by runs (a continuous
/// record) is attached once.
fn first_uses(c: &Campaign) -> BTreeMap<&str, (usize, usize)> {
    let mut first_of = BTreeMap::new();
    for (ri, r) in c.manifest.runs.iter().enumerate() {
        for (fi, f) in r.files.iter().enumerate() {
            first_of.entry(f.path.as_str()).or_insert((ri, fi));
        }
    }
    first_of
}

/// Adds every raw file once, streamed from disk at write time with the `(size, CRC-32)`
/// that was parsed.
fn add_raw_files(
    c: &Campaign,
    files: &mut Vec<InputFile>,
    first_of: &BTreeMap<&str, (usize, usize)>,
    parsed: &BTreeMap<(usize, usize), (u64, u32)>,
) {
    for (ri, r) in c.manifest.runs.iter().enumerate() {
        for (fi, f) in r.files.iter().enumerate() {
            if !files.iter().any(|x| x.name == f.path) && first_of[f.path.as_str()] == (ri, fi) {
                files.push(InputFile {
                    name: f.path.clone(),
                    media_type: media_type(&f.path, Some(f.format)).into(),
                    data: Vec::new(),
                    source: c.resolve(&f.path),
                    on_disk: Some(parsed[&(ri, fi)]),
                    prefix: false,
                });
            }
        }
    }
}

/// The road profiles: tracks, their channel metadata and the `road_profile` record; their
/// files are attached.
fn read_profiles(
    c: &Campaign,
    files: &mut Vec<InputFile>,
    extra_metadata: &mut Vec<(String, BTreeMap<String, String>)>,
) -> Result<(RoadProfile, Vec<BTreeMap<String, String>>), IngestError> {
    let m = &c.manifest;
    let mut tracks: Vec<ProfileTrack> = Vec::new();
    let mut track_md = Vec::new();
    let mut profile_md = BTreeMap::new();
    for (i, p) in m.road_profiles.iter().enumerate() {
        let (path, data) = read_file(c, &p.path)?;
        let pd = profile::read_profile(p, &p.path, &path, &data)?;
        for (k, v) in pd.facts {
            profile_md.insert(format!("file.{i}.{k}"), v);
        }
        let direction = p
            .direction
            .unwrap_or(crate::campaign::Direction::IncreasingX);
        let filtered = p.filtered.clone().unwrap_or_else(|| "not stated".into());
        profile_md.insert(format!("file.{i}.path"), p.path.clone());
        profile_md.insert(format!("file.{i}.x_start_m"), format!("{}", p.x_start.0));
        profile_md.insert(format!("file.{i}.direction"), direction.as_str().into());
        profile_md.insert(format!("file.{i}.filtered"), filtered);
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
                prefix: false,
            });
        }
    }
    if !tracks.is_empty() {
        for t in &tracks {
            if let Some((a, b)) = t.extent() {
                profile_md.insert(format!("track.{}.x_range_m", t.name), format!("{a},{b}"));
            }
            profile_md.insert(format!("track.{}.y_m", t.name), format!("{}", t.y));
            let missing = t.flags.iter().filter(|&&f| f != 0).count();
            profile_md.insert(format!("track.{}.missing", t.name), missing.to_string());
        }
        extra_metadata.push(("road_profile".into(), profile_md));
    }
    Ok((RoadProfile { tracks }, track_md))
}

/// The parse tasks: every file of every run, in manifest order.
fn task_keys(c: &Campaign) -> Vec<(usize, usize)> {
    let m = &c.manifest;
    (0..m.runs.len())
        .flat_map(|ri| (0..m.runs[ri].files.len()).map(move |fi| (ri, fi)))
        .collect()
}

fn file_context<'a>(c: &'a Campaign, ri: usize, fi: usize) -> table::FileContext<'a> {
    let m = &c.manifest;
    let run = &m.runs[ri];
    let spec = &run.files[fi];
    table::FileContext {
        manifest: m,
        shown: spec.path.as_str(),
        spec,
        run_start_ns: run.time_origin_ns,
        utc_offset: spec
            .utc_offset
            .map(|o| o.0)
            .unwrap_or_else(|| m.utc_offset()),
        part: false,
    }
}

/// The label of the stage of reading raw files (units: bytes), which [`ingest`] follows with
/// the writer's "writing MCAP" (units: messages).
pub const READ_STAGE: &str = "reading raw files";

/// Reads every raw and profile file of a campaign into SI samples in memory, ready for
/// [`store::write_ingested`]. The raw files are read whole; [`ingest`] streams them instead
/// (see [`read_campaign_spilled`]), with the same results.
pub fn read_campaign<'a>(
    c: &'a Campaign,
    progress: &dyn Progress,
) -> Result<IngestedCampaign<'a>, IngestError> {
    read_campaign_parsed(c, &BTreeMap::new(), progress)
}

/// A raw file its caller has already read and parsed (`watch`: a file read as it grows):
/// its samples per manifest slot (as [`read::read_table`] gives them), its facts and what
/// the campaign file attaches of it.
pub struct Parsed<'p> {
    pub series: &'p [(usize, SensorSeries)],
    pub facts: BTreeMap<String, String>,
    pub attach: Attach,
}

/// What the campaign file attaches of a file given [`Parsed`].
pub enum Attach {
    /// The file's first `len` bytes (those parsed), streamed from it at write time and
    /// checked against their CRC-32 `crc`; the file may have grown since.
    Prefix { len: u64, crc: u32 },
    /// These bytes: the file's header and the lines that hold the samples of its runs'
    /// windows, as parsed (a record's excerpt, bounded by the windows, not the record).
    Excerpt(Vec<u8>),
}

/// A run's share of a parsed file: its window of every series (the whole series for a run
/// of its own file).
fn parsed_share(p: &Parsed<'_>, window: Option<(u64, u64)>) -> ParsedFile<Arc<SensorSeries>> {
    let series = p
        .series
        .iter()
        .map(|(slot, s)| {
            let s = match window {
                Some((a, b)) => s.window(a, b.saturating_add(1)),
                None => s.clone(),
            };
            (*slot, Arc::new(s))
        })
        .collect();
    ParsedFile {
        series,
        facts: p.facts.clone(),
    }
}

/// The attachments of the files given parsed, as their [`Attach`] says.
fn attach_as_parsed(files: &mut [InputFile], parsed: &BTreeMap<String, Parsed<'_>>) {
    for f in files.iter_mut() {
        match parsed.get(&f.name).map(|p| &p.attach) {
            Some(Attach::Prefix { len, crc }) => {
                f.on_disk = Some((*len, *crc));
                f.prefix = true;
            }
            Some(Attach::Excerpt(bytes)) => {
                f.data = bytes.clone();
                f.on_disk = None;
            }
            None => {}
        }
    }
}

/// The parses the runs' files use and which one each `(run, file)` of `keys` uses: a run's
/// share of a file given parsed (one per use), then the parses of the files read here
/// (`done`, one per group of uses that read a file alike, `parse_of_read[j]` the group of
/// the `j`-th key not given parsed).
type Shares = (
    Vec<Result<ParsedFile<Arc<SensorSeries>>, IngestError>>,
    Vec<usize>,
);
fn file_results(
    c: &Campaign,
    keys: &[(usize, usize)],
    parsed: &BTreeMap<String, Parsed<'_>>,
    (done, parse_of_read): (Vec<Result<table::FileData, IngestError>>, Vec<usize>),
) -> Shares {
    let m = &c.manifest;
    let mut results = Vec::new();
    let mut parse_of = Vec::with_capacity(keys.len());
    let mut read = parse_of_read.into_iter();
    let given = keys
        .iter()
        .filter(|&&(ri, fi)| parsed.contains_key(&m.runs[ri].files[fi].path));
    let base = given.count();
    for &(ri, fi) in keys {
        match parsed.get(&m.runs[ri].files[fi].path) {
            Some(p) => {
                parse_of.push(results.len());
                results.push(Ok(parsed_share(p, m.runs[ri].window_ns)));
            }
            None => parse_of.push(base + read.next().expect("one group per key read")),
        }
    }
    results.extend(done.into_iter().map(|r| {
        r.map(|d| ParsedFile {
            series: d
                .series
                .into_iter()
                .map(|(k, s)| (k, Arc::new(s)))
                .collect(),
            facts: d.facts,
        })
    }));
    (results, parse_of)
}

/// [`read_campaign`] with the files of `parsed` (by manifest path) taken as they were
/// parsed instead of read again: a run cut from a record costs its window, not the record.
pub fn read_campaign_parsed<'a>(
    c: &'a Campaign,
    parsed: &BTreeMap<String, Parsed<'_>>,
    progress: &dyn Progress,
) -> Result<IngestedCampaign<'a>, IngestError> {
    let m = &c.manifest;
    let files = model_files(c)?;
    // A file shared by runs (a continuous record) is read once.
    let first_of = first_uses(c);
    let keys = task_keys(c);
    let path_of = |&(ri, fi): &(usize, usize)| m.runs[ri].files[fi].path.as_str();
    let mut raw: BTreeMap<&str, Vec<u8>> = BTreeMap::new();
    for k in &keys {
        let path = path_of(k);
        if !raw.contains_key(path) && !parsed.contains_key(path) {
            raw.insert(path, read_file(c, path)?.1);
        }
    }
    let to_parse: Vec<(usize, usize)> = keys
        .iter()
        .copied()
        .filter(|k| !parsed.contains_key(path_of(k)))
        .collect();
    // A file that runs read alike (a record cut by windows) is parsed once, keeping the
    // samples of their windows; each run copies its window of that.
    let (parse_of_read, reps, _) = alike_parses(c, &to_parse);
    let windows = parse_windows(c, &to_parse, &parse_of_read, reps.len());
    let tasks: Vec<Task<'_>> = reps
        .iter()
        .zip(windows)
        .map(|(&i, windows)| {
            let (ri, fi) = to_parse[i];
            let shown = m.runs[ri].files[fi].path.as_str();
            Task {
                run: ri,
                file: fi,
                shown,
                bytes: &raw[shown],
                windows,
            }
        })
        .collect();
    let total_bytes: u64 = tasks.iter().map(|t| t.bytes.len() as u64).sum();
    let stage = progress::stage(progress, READ_STAGE, total_bytes);
    let done = parse_parallel(c, &tasks, &stage);
    drop(stage);
    drop(tasks);
    // (A file given parsed is attached as its `attach` says, in `finish_campaign`.)
    let sums: BTreeMap<(usize, usize), (u64, u32)> = first_of
        .values()
        .map(|&k| {
            let b = raw.get(path_of(&k)).map_or(&[][..], |b| &b[..]);
            (k, (b.len() as u64, crc32fast::hash(b)))
        })
        .collect();
    // The raw bytes are released once parsed: the attachments are streamed from the files
    // at write time and must have the size and CRC of what was parsed.
    drop(raw);
    let (results, parse_of) = file_results(c, &keys, parsed, (done, parse_of_read));
    let task_of = keys.iter().copied().zip(parse_of.iter().copied()).collect();
    let results = Parses::new(results, &parse_of);
    let mut store = MemoryStore(empty_campaign_series(c));
    let assembled = assemble(c, &mut store, results, &task_of)?;
    finish_campaign(
        c,
        (files, parsed),
        &first_of,
        &sums,
        assembled,
        (store.0, Vec::new()),
    )
}

/// The campaign of the assembled runs: the raw files attached, the profiles read.
fn finish_campaign<'a>(
    c: &'a Campaign,
    (mut files, given): (Vec<InputFile>, &BTreeMap<String, Parsed<'_>>),
    first_of: &BTreeMap<&str, (usize, usize)>,
    parsed: &BTreeMap<(usize, usize), (u64, u32)>,
    mut assembled: Assembled,
    (series, spilled): (Vec<SensorSeries>, Vec<SpilledSeries>),
) -> Result<IngestedCampaign<'a>, IngestError> {
    add_raw_files(c, &mut files, first_of, parsed);
    attach_as_parsed(&mut files, given);
    let (profile, track_md) = read_profiles(c, &mut files, &mut assembled.extra_metadata)?;
    Ok(IngestedCampaign {
        manifest: &c.manifest,
        manifest_text: &c.manifest_text,
        manifest_path: c.manifest_path.clone(),
        files,
        series,
        spilled,
        profile,
        profile_channel_metadata: track_md,
        runs: assembled.runs,
        extra_metadata: assembled.extra_metadata,
    })
}

fn empty_campaign_series(c: &Campaign) -> Vec<SensorSeries> {
    c.manifest
        .sensors
        .iter()
        .map(|s| SensorSeries::new(&s.id, s.kind.quantity(), s.kind.si_unit()))
        .collect()
}

/// Like [`read_campaign`], with memory bounded by buffers, not by the recording: every raw
/// file is read from disk through a bounded buffer or chunk ([`read::read_streamed`]),
/// never whole, and its samples are spilled per sensor into `scratch` (a directory the
/// caller removes); the campaign's series are segments of those files
/// ([`IngestedCampaign::spilled`]), merged by the writer. A file that several runs read
/// alike (a continuous record cut by windows) is parsed once, only its runs' windows
/// spilled; each run takes its window of the spill files.
pub fn read_campaign_spilled<'a>(
    c: &'a Campaign,
    scratch: &Path,
    progress: &dyn Progress,
) -> Result<IngestedCampaign<'a>, IngestError> {
    read_spilled_with(c, scratch, BTreeMap::new(), progress)
}

/// [`read_campaign_spilled`] with some files already parsed into `scratch` (by the
/// detection of a record's runs), by the key of how they were read ([`alike_key`]).
fn read_spilled_with<'a>(
    c: &'a Campaign,
    scratch: &Path,
    mut pre: BTreeMap<String, SpilledParse>,
    progress: &dyn Progress,
) -> Result<IngestedCampaign<'a>, IngestError> {
    let m = &c.manifest;
    let files = model_files(c)?;
    let first_of = first_uses(c);
    let keys = task_keys(c);
    let sizes: Vec<u64> = keys
        .iter()
        .map(|&(ri, fi)| {
            let rel = &m.runs[ri].files[fi].path;
            let size = crate::input::open_regular(&c.resolve(rel), crate::input::MAX_DATA_BYTES);
            size.map(|(_, n)| n).map_err(|source| IngestError::Io {
                path: rel.clone(),
                source,
            })
        })
        .collect::<Result<_, _>>()?;
    let (parse_of, reps, rep_keys) = alike_parses(c, &keys);
    let windows = parse_windows(c, &keys, &parse_of, reps.len());
    let todo: Vec<usize> = (0..reps.len())
        .filter(|&k| !pre.contains_key(&rep_keys[k]))
        .collect();
    let total_bytes = todo.iter().map(|&k| sizes[reps[k]]).sum();
    let stage = progress::stage(progress, READ_STAGE, total_bytes);
    let done = run_parallel(todo.len(), &stage, |j| {
        let i = reps[todo[j]];
        let (ri, fi) = keys[i];
        let windows = windows[todo[j]].clone();
        (parse_spilled(c, (ri, fi, i), windows, scratch), sizes[i])
    });
    drop(stage);
    let mut done = done.into_iter();
    let mut parsed = BTreeMap::new();
    let results: Vec<Result<ParsedFile<(Arc<SpillFile>, String)>, IngestError>> = (0..reps.len())
        .map(|k| {
            let r = match pre.remove(&rep_keys[k]) {
                Some(p) => Ok(p),
                None => done.next().expect("one parse per file to read"),
            };
            r.map(|(p, facts)| {
                let key = keys[reps[k]];
                if first_of.values().any(|&f| f == key) {
                    parsed.insert(key, facts);
                }
                p
            })
        })
        .collect();
    let task_of = keys
        .iter()
        .zip(&parse_of)
        .map(|(&key, &k)| (key, k))
        .collect();
    let results = Parses::new(results, &parse_of);
    let mut store = SpillStore(
        m.sensors
            .iter()
            .map(|s| SpilledSeries::new(&s.id))
            .collect(),
    );
    let assembled = assemble(c, &mut store, results, &task_of)?;
    finish_campaign(
        c,
        (files, &BTreeMap::new()),
        &first_of,
        &parsed,
        assembled,
        (Vec::new(), store.0),
    )
}

/// How a file is read (path and entry, time origin, UTC offset): files read alike give the
/// same samples.
pub(crate) fn alike_key(ctx: &table::FileContext<'_>) -> String {
    format!("{:?}|{}|{}", ctx.spec, ctx.run_start_ns, ctx.utc_offset.0)
}

/// The windows each parse keeps (`parse_of[task]` the parse of `keys[task]`): the union of
/// its runs' windows, or `None` (every sample) when a run of its own file uses it.
fn parse_windows(
    c: &Campaign,
    keys: &[(usize, usize)],
    parse_of: &[usize],
    parses: usize,
) -> Vec<table::Windows> {
    (0..parses)
        .map(|k| {
            let uses = keys.iter().zip(parse_of).filter(|(_, &p)| p == k);
            table::window_union(uses.map(|(&(ri, _), _)| c.manifest.runs[ri].window_ns))
        })
        .collect()
}

/// Which parse each task uses (`parse_of[task]`), the task that makes each parse (`reps`,
/// the first of the tasks that read one file alike) and each parse's [`alike_key`].
fn alike_parses(c: &Campaign, keys: &[(usize, usize)]) -> (Vec<usize>, Vec<usize>, Vec<String>) {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let (mut reps, mut rep_keys) = (Vec::new(), Vec::new());
    let parse_of = keys
        .iter()
        .enumerate()
        .map(|(i, &(ri, fi))| {
            let how = alike_key(&file_context(c, ri, fi));
            *seen.entry(how.clone()).or_insert_with(|| {
                reps.push(i);
                rep_keys.push(how);
                reps.len() - 1
            })
        })
        .collect();
    (parse_of, reps, rep_keys)
}

/// A file parsed into spill files (per sensor slot, with the file's name for messages) and
/// its `(size, CRC-32)`.
pub(crate) type SpilledParse = (ParsedFile<(Arc<SpillFile>, String)>, (u64, u32));

/// Parses file `fi` of run `ri` (task `task`) into spill files in `scratch`, keeping the
/// samples inside `windows` (all for `None`); returns them with the file's `(size, CRC-32)`.
fn parse_spilled(
    c: &Campaign,
    (ri, fi, task): (usize, usize, usize),
    windows: table::Windows,
    scratch: &Path,
) -> Result<SpilledParse, IngestError> {
    let ctx = file_context(c, ri, fi);
    let path = c.resolve(ctx.shown);
    let io = |source| IngestError::Io {
        path: ctx.shown.to_string(),
        source,
    };
    let spill_path = |slot: usize| scratch.join(format!("task{task}-sensor{slot}.samples"));
    let opened = crate::input::open_regular(&path, crate::input::MAX_DATA_BYTES).map_err(io)?;
    let mut sink = |col: &table::Col| {
        let spill = SpillWriter::create(&spill_path(col.slot)).map_err(scratch_err(ctx.shown))?;
        Ok(table::Windowed::new(spill, windows.clone()))
    };
    let (w, parsed) = read::read_streamed(&ctx, &path, opened, &mut sink)?;
    let series = w
        .series
        .into_iter()
        .map(|(slot, w)| {
            let f = w.inner.finish().map_err(scratch_err(ctx.shown))?;
            Ok((slot, (Arc::new(f), ctx.shown.to_string())))
        })
        .collect::<Result<_, IngestError>>()?;
    Ok((
        ParsedFile {
            series,
            facts: w.facts,
        },
        parsed,
    ))
}

fn parse_parallel(
    c: &Campaign,
    tasks: &[Task<'_>],
    stage: &progress::Stage<'_>,
) -> Vec<Result<table::FileData, IngestError>> {
    run_parallel(tasks.len(), stage, |i| {
        let t = &tasks[i];
        let ctx = file_context(c, t.run, t.file);
        debug_assert_eq!(ctx.shown, t.shown);
        let mut memory = table::memory_sink(&c.manifest);
        let mut sink = |col: &table::Col| Ok(table::Windowed::new(memory(col)?, t.windows.clone()));
        let read = read::read_bytes(&ctx, t.bytes, &mut sink).map(|w| table::FileData {
            series: (w.series.into_iter())
                .map(|(slot, s)| (slot, s.inner))
                .collect(),
            rows: w.rows,
            facts: w.facts,
        });
        (read, t.bytes.len() as u64)
    })
}

/// Runs `job(i)` for `i < n` on one thread per core; each job returns its result and the
/// bytes it read, by which `stage` is advanced as jobs finish. Results in order of `i`.
fn run_parallel<T: Send>(
    n: usize,
    stage: &progress::Stage<'_>,
    job: impl Fn(usize) -> (T, u64) + Sync,
) -> Vec<T> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let workers = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(n)
        .max(1);
    let mut results: Vec<Option<T>> = (0..n).map(|_| None).collect();
    if workers == 1 {
        for (i, slot) in results.iter_mut().enumerate() {
            let (r, bytes) = job(i);
            *slot = Some(r);
            stage.advance(bytes);
        }
    } else {
        let next = AtomicUsize::new(0);
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::scope(|s| {
            for _ in 0..workers {
                let tx = tx.clone();
                let (next, job) = (&next, &job);
                s.spawn(move || loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n || tx.send((i, job(i))).is_err() {
                        break;
                    }
                });
            }
            drop(tx);
            for (i, (r, bytes)) in rx {
                results[i] = Some(r);
                stage.advance(bytes);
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
/// Samples are spilled to a scratch directory beside `output` while it is written (removed
/// on success, failure and signals), so memory does not grow with the recording.
pub fn ingest(
    campaign: &Path,
    output: &Path,
    progress: &dyn Progress,
) -> Result<IngestReport, IngestError> {
    let c = Campaign::load(campaign)?;
    // The output rule before any work (and before the scratch directory beside it); the
    // runs a record's detection adds read the record's files, already inputs.
    let mut inputs: Vec<PathBuf> = c
        .manifest
        .referenced_files()
        .into_iter()
        .map(|(_, rel)| c.resolve(rel))
        .collect();
    inputs.extend(
        (c.manifest.records.iter()).flat_map(|r| r.files.iter().map(|f| c.resolve(&f.path))),
    );
    inputs.push(c.manifest_path.clone());
    crate::output::check_output(output, &inputs, true).map_err(|e| match e {
        crate::output::OutputError::SameAsInput { output, input } => {
            StoreError::OverwriteInput { output, input }
        }
        other => StoreError::Output(other),
    })?;
    let scratch = crate::output::ScratchDir::beside(output).map_err(StoreError::Output)?;
    // A record's detection parses its files once; its runs take their windows of that.
    let (c, pre) = runs::with_detected_runs_parsed(c, scratch.path())?;
    let data = read_spilled_with(&c, scratch.path(), pre, progress)?;
    let mut quality = QualityCounts::default();
    let mut sensor_samples = 0;
    for s in data.sensor_summaries() {
        quality.add(&s.quality);
        sensor_samples += s.samples;
    }
    let profile_samples = data.profile.tracks.iter().map(|t| t.x.len() as u64).sum();
    let tracks = data.profile.tracks.len();
    let written = store::write_ingested(output, &data, progress)?;
    drop(data);
    drop(scratch);
    Ok(IngestReport {
        output: output.to_path_buf(),
        sensors: c.manifest.sensors.len(),
        runs: c.manifest.runs.len(),
        tracks,
        sensor_samples,
        profile_samples,
        quality,
        written,
    })
}
