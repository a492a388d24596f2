//! The campaign manifest (`campaign.toml`): serde types and cross-field validation.
//!
//! Field names and meanings are mirrored in `schemas/campaign.schema.json`. Unknown keys
//! are errors. Quantities carry their units (see [`super::quantity`]); the parsed values
//! are SI. Paths are relative to the campaign directory and are only carried here:
//! reading the files is the job of `ingest`.

use super::quantity::{
    DataUnitField, Force, LaneRef, Length, LengthUnitField, Offset, RunTime, Speed, Timestamp,
};
use super::time::UtcOffset;
use super::units::DataUnit;
use super::CampaignError;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

/// Latest entry time after a run's start accepted (one hour).
pub const MAX_ENTRY_AFTER_START_NS: i64 = 3_600_000_000_000;

/// Most sub-boxes a subinterval request may make (each is a full IAM analysis; the paper's
/// auto:3:2 makes 8).
pub const MAX_SUBINTERVAL_BOXES: u64 = 4096;

/// Checks the number of sub-boxes of a subinterval request (`L`, `auto:K:L`, `NAME:L,…`)
/// against [`MAX_SUBINTERVAL_BOXES`]; `n_params` is the number of interval parameters. A
/// request that does not parse is left to the analysis, which names what it expected.
pub fn check_subinterval_boxes(spec: &str, n_params: usize) -> Result<(), String> {
    let spec = spec.trim();
    let parse = |t: &str| t.trim().parse::<u64>().ok();
    let boxes: Option<f64> = if let Some(l) = parse(spec) {
        Some((l as f64).powi(n_params.min(i32::MAX as usize) as i32))
    } else if let Some(rest) = spec.strip_prefix("auto:") {
        rest.split_once(':').and_then(|(k, l)| {
            let k = parse(k)?.min(n_params.max(1) as u64);
            Some((parse(l)? as f64).powi(k.min(i32::MAX as u64) as i32))
        })
    } else {
        spec.split(',')
            .map(|p| {
                p.rsplit_once(':')
                    .and_then(|(_, l)| parse(l))
                    .map(|l| l as f64)
            })
            .try_fold(1.0, |acc, l| l.map(|l| acc * l))
    };
    match boxes {
        Some(b) if b > MAX_SUBINTERVAL_BOXES as f64 => Err(format!(
            "`{spec}` makes {b:.0} sub-boxes (the product of the subinterval counts), each a full analysis; at most {MAX_SUBINTERVAL_BOXES} are accepted"
        )),
        _ => Ok(()),
    }
}

/// A whole campaign manifest.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Test-level facts.
    pub campaign: CampaignInfo,
    /// The bridge and its model file.
    pub bridge: BridgeInfo,
    /// The test vehicle, its model file and measured axle weights.
    pub vehicle: VehicleInfo,
    /// Named lanes (`[[lane]]`).
    #[serde(default, rename = "lane")]
    pub lanes: Vec<Lane>,
    /// Sensors (`[[sensor]]`).
    #[serde(rename = "sensor")]
    pub sensors: Vec<Sensor>,
    /// Vehicle crossings (`[[run]]`); may be empty when a `[[record]]` detects its runs.
    #[serde(default, rename = "run")]
    pub runs: Vec<Run>,
    /// Continuous recordings (`[[record]]`): files holding many crossings, cut into runs by
    /// each run's `window`.
    #[serde(default, rename = "record")]
    pub records: Vec<Record>,
    /// Road profile files (`[[road_profile]]`).
    #[serde(default, rename = "road_profile")]
    pub road_profiles: Vec<RoadProfileFile>,
    /// Interval parameters (`[[interval]]`), validated by the interval module.
    #[serde(default, rename = "interval")]
    pub intervals: Vec<IntervalSpec>,
    /// Options for the predict stage, carried verbatim; the predict stage validates them.
    #[serde(default)]
    pub predict: Option<toml::Table>,
    /// Options for the verdict (`[check]`: `model_error`, …), carried verbatim; the predict
    /// and check stages validate them.
    #[serde(default)]
    pub check: Option<toml::Table>,
    /// The text being validated, kept only to locate fields for error messages.
    #[serde(skip)]
    source: Option<String>,
}

/// The 1-based line of a field path like `run[0] ("run1").file[1].columns` in a manifest
/// text, or of its deepest existing parent.
pub fn locate_line(text: &str, field: &str) -> Option<usize> {
    let doc = toml_edit::ImDocument::parse(text).ok()?;
    // Drop the human-readable ` ("id")` labels, then walk `name[index]` segments.
    let mut clean = String::with_capacity(field.len());
    let mut rest = field;
    while let Some(i) = rest.find(" (\"") {
        clean.push_str(&rest[..i]);
        match rest[i + 3..].find("\")") {
            Some(j) => rest = &rest[i + 3 + j + 2..],
            None => {
                rest = "";
            }
        }
    }
    clean.push_str(rest);
    let mut item = doc.as_item();
    let mut best = None;
    for seg in clean.split('.') {
        let seg = seg.split('/').next().unwrap_or(seg);
        let (name, index) = match seg.find('[') {
            Some(i) => (
                &seg[..i],
                seg[i + 1..].trim_end_matches(']').parse::<usize>().ok(),
            ),
            None => (seg, None),
        };
        let Some(next) = item.get(name) else { break };
        item = next;
        best = item.span().or(best);
        if let Some(ix) = index {
            let Some(next) = item.get(ix) else { break };
            item = next;
            best = item.span().or(best);
        }
    }
    let start = best?.start;
    Some(
        text[..start.min(text.len())]
            .bytes()
            .filter(|&b| b == b'\n')
            .count()
            + 1,
    )
}

/// `[campaign]`: test-level facts.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignInfo {
    /// Campaign name.
    pub name: String,
    /// Test date and time with UTC offset.
    pub start: Timestamp,
    /// Offset of logger clocks that write local time without a zone (TOA5, many CSVs);
    /// defaults to the offset of `start`.
    #[serde(default)]
    pub utc_offset: Option<Offset>,
    /// Who ran the test.
    #[serde(default)]
    pub operator: Option<String>,
    /// Free text. Required when `synthetic = true`: say how the data were made.
    #[serde(default)]
    pub description: Option<String>,
    /// True when the data are synthetic (generated, not measured).
    #[serde(default)]
    pub synthetic: bool,
    /// Allow file paths that leave the campaign directory (absolute paths, `..`, symbolic
    /// links pointing elsewhere). Off by default, so a manifest cannot make ingest attach
    /// an arbitrary file (`/etc/passwd`) to the MCAP.
    #[serde(default)]
    pub allow_outside: bool,
}

/// `[bridge]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeInfo {
    pub name: String,
    #[serde(default)]
    pub location: Option<String>,
    /// Bridge model file, relative to the campaign directory (format defined by `model`).
    pub model: String,
}

/// `[vehicle]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleInfo {
    #[serde(default)]
    pub name: Option<String>,
    /// Vehicle model file, relative to the campaign directory (format defined by `model`).
    pub model: String,
    /// Measured axle weights, front to rear, in N.
    #[serde(default)]
    pub axle_weights: Vec<Force>,
}

/// `[[lane]]`: a named lane and the lateral position of its centreline.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lane {
    pub name: String,
    /// Deck `y` of the lane centreline, m.
    pub y: Length,
    #[serde(default)]
    pub width: Option<Length>,
}

/// What a sensor measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorKind {
    Deflection,
    Strain,
}

impl SensorKind {
    /// The quantity name used in topics (`/sensor/<id>/<quantity>`).
    pub fn quantity(self) -> &'static str {
        match self {
            Self::Deflection => "deflection",
            Self::Strain => "strain",
        }
    }

    /// The SI unit of the stored values.
    pub fn si_unit(self) -> &'static str {
        match self {
            Self::Deflection => "m",
            Self::Strain => "m/m",
        }
    }

    /// Parses `deflection` / `strain`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "deflection" => Some(Self::Deflection),
            "strain" => Some(Self::Strain),
            _ => None,
        }
    }
}

/// Which fibre of the girder section a strain gauge sits on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fibre {
    Bottom,
    Top,
}

impl Fibre {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Bottom => "bottom",
            Self::Top => "top",
        }
    }
}

/// `[[sensor]]`.
///
/// Calibration: `value[unit] = scale · raw + offset`; the stored value is `value` in SI.
/// `valid_range` and `noise` are in `unit` (after calibration).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    /// Identifier, also the topic segment: letters, digits, `_`, `-`, `.`.
    pub id: String,
    pub kind: SensorKind,
    /// Girder number (1 = first girder from the deck's y origin).
    pub girder: u32,
    /// Span number (1 = first span from x = 0).
    pub span: u32,
    /// Position along the span from its entry support, m.
    pub x: Length,
    /// Position across the deck, m.
    pub y: Length,
    /// Unit of the raw data after calibration.
    pub unit: DataUnitField,
    #[serde(default = "one")]
    pub scale: f64,
    #[serde(default)]
    pub offset: f64,
    /// Nominal sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Plausible range `[min, max]` in `unit`; samples outside are flagged, not dropped.
    #[serde(default)]
    pub valid_range: Option<[f64; 2]>,
    /// Sensor noise (one standard deviation) in `unit`, for the check stage's tolerance.
    #[serde(default)]
    pub noise: Option<f64>,
    /// Strain gauges: the fibre of the section (default bottom).
    #[serde(default)]
    pub fibre: Option<Fibre>,
    #[serde(default)]
    pub description: Option<String>,
}

fn one() -> f64 {
    1.0
}

impl Sensor {
    /// The raw data unit.
    pub fn data_unit(&self) -> DataUnit {
        self.unit.0
    }

    /// Converts a raw reading to SI: calibration, then unit conversion.
    #[inline]
    pub fn to_si(&self, raw: f64) -> f64 {
        (self.scale * raw + self.offset) * self.unit.0.to_si()
    }

    /// Nominal sample interval in ns.
    pub fn nominal_dt_ns(&self) -> f64 {
        1e9 / self.sample_rate_hz
    }

    /// The MCAP topic of this sensor.
    pub fn topic(&self) -> String {
        format!("/sensor/{}/{}", self.id, self.kind.quantity())
    }
}

/// Travel direction of a run along the bridge x axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Direction {
    IncreasingX,
    DecreasingX,
}

impl Direction {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::IncreasingX => "increasing-x",
            Self::DecreasingX => "decreasing-x",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "increasing-x" => Some(Self::IncreasingX),
            "decreasing-x" => Some(Self::DecreasingX),
            _ => None,
        }
    }
}

/// `[[run]]`: one crossing of the test vehicle.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Run {
    /// Identifier, also a topic segment.
    pub id: String,
    pub lane: LaneRef,
    pub direction: Direction,
    pub speed: Speed,
    /// Start of the recording; relative file times count from here. A run cut from a
    /// `[[record]]` may leave it out: it is then the start of its window.
    #[serde(rename = "start", default)]
    start_field: Option<Timestamp>,
    /// The run's start (as written, or resolved from its record window).
    #[serde(skip, default = "Timestamp::epoch")]
    pub start: Timestamp,
    /// The `[[record]]` this run is cut from (its files are the record's).
    #[serde(default)]
    pub record: Option<String>,
    /// `[from, to]` of the run in its record: instants, or durations after the record's
    /// start (`"125 s"`). Required with `record`.
    #[serde(default)]
    pub window: Option<[RunTime; 2]>,
    /// Resolved window in ns since the Unix epoch (runs cut from a record).
    #[serde(skip)]
    pub window_ns: Option<(u64, u64)>,
    /// Where relative file times count from: the record's start for a run cut from one,
    /// else the run's start.
    #[serde(skip)]
    pub time_origin_ns: u64,
    /// Recorded time at which the front axle entered the bridge, if known.
    #[serde(default)]
    pub entry_time: Option<RunTime>,
    #[serde(default)]
    pub description: Option<String>,
    /// Sensors that recorded nothing in this run (declared, so their absence is not an error).
    #[serde(default)]
    pub missing_sensors: Vec<String>,
    /// Raw data files (`[[run.file]]`); a run cut from a record has the record's.
    #[serde(rename = "file", default)]
    pub files: Vec<RawFile>,
}

/// `[[record]]`: a continuous recording (a day of logging) in one or more files, from which
/// runs are cut by their `window`. Runs can be found in it with `bridgebounds init`
/// (threshold detection), which lists them for the engineer to name.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    /// Identifier runs refer to (`record = "day1"`).
    pub id: String,
    /// Start of the recording; relative file times count from here.
    pub start: Timestamp,
    #[serde(default)]
    pub description: Option<String>,
    /// The record's files (`[[record.file]]`), read like a run's.
    #[serde(rename = "file")]
    pub files: Vec<RawFile>,
    /// Runs found in the record by a threshold (`[record.detect]`), besides those listed.
    #[serde(default)]
    pub detect: Option<RecordDetect>,
}

/// `[record.detect]`: the record's crossings are found by a threshold (as `init --detect`
/// finds them) and become runs `<record>-<n>` (the n-th crossing of the record, from 1),
/// cut by the detected window. A crossing takes its vehicle data from the n-th entry of
/// `plan` (the test plan, in the order driven) where it gives them, else from the
/// defaults here. A detection overlapping a run listed with `record = "<id>"` is that run.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordDetect {
    /// A sensor id (its departure from the moving baseline, in the sensor's unit), or
    /// `"sum"`: the summed response of the channels of the record's first file, each in
    /// units of its noise.
    pub channel: String,
    pub threshold: f64,
    /// Kept before the first and after the last sample above the threshold, s.
    pub pre_s: f64,
    pub post_s: f64,
    /// Length of the moving-average baseline, s (default 60).
    #[serde(default = "default_baseline_s")]
    pub baseline_s: f64,
    /// Detections closer than this are one crossing, s (default: pre_s + post_s).
    #[serde(default)]
    pub min_gap_s: f64,
    /// The vehicle data of a crossing the plan says nothing of (as in a `[[run]]`).
    pub lane: toml::Value,
    pub direction: toml::Value,
    pub speed: toml::Value,
    /// The test plan: entry n is the n-th crossing detected.
    #[serde(default)]
    pub plan: Vec<PlannedRun>,
}

fn default_baseline_s() -> f64 {
    60.0
}

/// One entry of `[record.detect].plan`: what is known of a crossing before it is driven.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannedRun {
    pub id: Option<String>,
    pub lane: Option<toml::Value>,
    pub direction: Option<toml::Value>,
    pub speed: Option<toml::Value>,
    pub description: Option<String>,
}

/// A column of a raw file: by name (a header cell) or by 1-based position.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(untagged)]
pub enum ColumnRef {
    Index(u64),
    Name(String),
}

impl ColumnRef {
    /// The name, when the column is given by name.
    pub fn as_name(&self) -> Option<&str> {
        match self {
            ColumnRef::Name(n) => Some(n),
            ColumnRef::Index(_) => None,
        }
    }
}

impl std::fmt::Display for ColumnRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ColumnRef::Name(n) => write!(f, "\"{n}\""),
            ColumnRef::Index(i) => write!(f, "column {i}"),
        }
    }
}

/// Raw data file layouts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RawFormat {
    /// One time column and one column per sensor.
    CsvWide,
    /// Columns time, sensor, value: one row per sample.
    CsvLong,
    /// Campbell Scientific TOA5 data-logger table.
    Toa5,
    /// NI LabVIEW Measurement file (`.lvm`, text).
    Lvm,
    /// HBM catman ASCII export.
    Catman,
    /// Campbell Scientific TOB1 (binary table).
    Tob1,
}

impl RawFormat {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::CsvWide => "csv-wide",
            Self::CsvLong => "csv-long",
            Self::Toa5 => "toa5",
            Self::Lvm => "lvm",
            Self::Catman => "catman",
            Self::Tob1 => "tob1",
        }
    }
}

/// How the time column is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeFormat {
    /// Seconds after the run's `start`.
    RelativeS,
    /// Milliseconds after the run's `start`.
    RelativeMs,
    /// Seconds since the Unix epoch.
    UnixS,
    /// Milliseconds since the Unix epoch.
    UnixMs,
    /// Nanoseconds since the Unix epoch.
    UnixNs,
    /// `YYYY-MM-DD HH:MM:SS[.f][offset]`; without an offset, in the file's `utc_offset`.
    Datetime,
}

/// `[[run.file]]`: one raw data file and how to read it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFile {
    /// Path relative to the campaign directory.
    pub path: String,
    pub format: RawFormat,
    /// Time column: a name or a 1-based position. Default: `TIMESTAMP` (toa5), `X_Value`
    /// (lvm), column 1 (catman) or `time` (csv).
    #[serde(default)]
    pub time_column: Option<ColumnRef>,
    /// Default: `datetime` (toa5) or `relative-s` (csv).
    #[serde(default)]
    pub time_format: Option<TimeFormat>,
    /// Offset of local `datetime` stamps; default `campaign.utc_offset`.
    #[serde(default)]
    pub utc_offset: Option<Offset>,
    /// CSV delimiter (default `,`).
    #[serde(default)]
    pub delimiter: Option<char>,
    /// Lines to skip before the CSV header line.
    #[serde(default)]
    pub skip_lines: usize,
    /// Whether the file has a header row of column names (default true). Without one,
    /// columns are given by 1-based position (`time_column = 1`, `S1 = 2`).
    #[serde(default)]
    pub header: Option<bool>,
    /// Lines starting with this text (after leading blanks) are comments, skipped anywhere.
    #[serde(default)]
    pub comment_prefix: Option<String>,
    /// Decimal separator of the numbers: `.` (default) or `,`.
    #[serde(default)]
    pub decimal: Option<char>,
    /// A row of units follows the header row (recorded, not parsed as data).
    #[serde(default)]
    pub units_row: bool,
    /// csv-long: the sensor-name column (default `sensor`).
    #[serde(default)]
    pub sensor_column: Option<String>,
    /// csv-long: the value column (default `value`).
    #[serde(default)]
    pub value_column: Option<String>,
    /// Columns present in the file that are not sensors (battery voltage, panel temperature…).
    #[serde(default)]
    pub ignore_columns: Vec<String>,
    /// Sensor id → column name or 1-based position (wide, toa5, lvm, catman) or name in
    /// the sensor column (long). Without it, the names in the file are the sensor ids.
    #[serde(default)]
    pub columns: BTreeMap<String, ColumnRef>,
}

impl RawFile {
    /// The time column with its default.
    pub fn time_column_ref(&self) -> ColumnRef {
        self.time_column
            .clone()
            .unwrap_or_else(|| match self.format {
                RawFormat::Toa5 => ColumnRef::Name("TIMESTAMP".into()),
                RawFormat::Lvm => ColumnRef::Name("X_Value".into()),
                RawFormat::Catman => ColumnRef::Index(1),
                RawFormat::Tob1 => ColumnRef::Name("SECONDS".into()),
                _ => ColumnRef::Name("time".into()),
            })
    }

    /// The time column name with its default (`""` for a column given by position).
    pub fn time_column(&self) -> &str {
        match &self.time_column {
            Some(ColumnRef::Name(n)) => n,
            Some(ColumnRef::Index(_)) => "",
            None => match self.format {
                RawFormat::Toa5 => "TIMESTAMP",
                RawFormat::Lvm => "X_Value",
                RawFormat::Tob1 => "SECONDS",
                RawFormat::Catman => "",
                _ => "time",
            },
        }
    }

    /// True when a csv-wide file needs the any-logger text reader (no header, comments,
    /// whitespace runs, decimal comma, a units row, columns by position).
    pub fn uses_text_options(&self) -> bool {
        self.header == Some(false)
            || self.comment_prefix.is_some()
            || self.decimal == Some(',')
            || self.units_row
            || matches!(self.delimiter, Some(' ' | '\t'))
            || matches!(self.time_column, Some(ColumnRef::Index(_)))
            || self
                .columns
                .values()
                .any(|c| matches!(c, ColumnRef::Index(_)))
    }

    /// The time format with its default.
    pub fn time_format(&self) -> TimeFormat {
        self.time_format.unwrap_or(match self.format {
            RawFormat::Toa5 => TimeFormat::Datetime,
            _ => TimeFormat::RelativeS,
        })
    }
}

/// Road profile file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProfileFormat {
    /// UMTRI ERD (text data section).
    Erd,
    /// CSV with a distance column and one column per track.
    Csv,
}

impl ProfileFormat {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Erd => "erd",
            Self::Csv => "csv",
        }
    }
}

/// `[[road_profile]]`: a profile file and its tracks.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadProfileFile {
    pub path: String,
    pub format: ProfileFormat,
    /// Bridge x of the first sample (negative: on the approach before the entry support).
    pub x_start: Length,
    /// Direction in which the profiler travelled (default increasing-x).
    #[serde(default)]
    pub direction: Option<Direction>,
    /// Elevation unit. ERD: defaults to `UNITSNAM`; CSV: required.
    #[serde(default)]
    pub unit: Option<LengthUnitField>,
    /// Distance unit. ERD: defaults to `XUNITS`; CSV: default m.
    #[serde(default)]
    pub x_unit: Option<LengthUnitField>,
    /// CSV: the distance column (default `x`).
    #[serde(default)]
    pub x_column: Option<String>,
    #[serde(default)]
    pub delimiter: Option<char>,
    /// Whether the exporter filtered the profile, and how (recorded in metadata).
    #[serde(default)]
    pub filtered: Option<String>,
    #[serde(default)]
    pub description: Option<String>,
    /// Tracks (`[[road_profile.track]]`).
    #[serde(rename = "track")]
    pub tracks: Vec<ProfileTrackSpec>,
}

/// `[[road_profile.track]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileTrackSpec {
    /// Track name, also the topic segment (`/road/profile/<name>`).
    pub name: String,
    /// Deck y of the wheel path, m.
    pub y: Length,
    /// ERD: 1-based channel number.
    #[serde(default)]
    pub channel: Option<usize>,
    /// CSV: column name (default: the track name).
    #[serde(default)]
    pub column: Option<String>,
}

/// `[[interval]]`: an uncertain-but-bounded parameter. Names are validated by the interval
/// module; here only the shape is checked (η, or lower and upper).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntervalSpec {
    /// Parameter name, e.g. `girder.E`.
    pub name: String,
    /// Uncertainty level η: bounds are midpoint·(1 ∓ η).
    #[serde(default)]
    pub eta: Option<f64>,
    #[serde(default)]
    pub lower: Option<f64>,
    #[serde(default)]
    pub upper: Option<f64>,
    /// Midpoint, SI; default: the model's nominal value.
    #[serde(default)]
    pub midpoint: Option<f64>,
    #[serde(default)]
    pub description: Option<String>,
}

/// The lane, direction and speed a detected run would take, each parsed as a run's own
/// field would be (`field` is the prefix of their names in messages).
fn check_vehicle_fields(
    field: &str,
    lane: Option<&toml::Value>,
    dir: Option<&toml::Value>,
    speed: Option<&toml::Value>,
    bad: &dyn Fn(String, String) -> CampaignError,
) -> Result<(), CampaignError> {
    let msg = |e: toml::de::Error| e.to_string().trim_end().to_string();
    if let Some(v) = lane {
        v.clone()
            .try_into::<LaneRef>()
            .map_err(|e| bad(format!("{field}lane"), msg(e)))?;
    }
    if let Some(v) = dir {
        v.clone()
            .try_into::<Direction>()
            .map_err(|e| bad(format!("{field}direction"), msg(e)))?;
    }
    if let Some(v) = speed {
        v.clone()
            .try_into::<Speed>()
            .map_err(|e| bad(format!("{field}speed"), msg(e)))?;
    }
    Ok(())
}

/// True for identifiers usable as a topic segment.
pub fn is_topic_safe(id: &str) -> bool {
    !id.is_empty()
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
        && id != "."
        && id != ".."
}

impl Manifest {
    /// Parses and validates a manifest. `origin` names the text in errors (a path).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Manifest, CampaignError> {
        let mut m: Manifest = toml::from_str(text).map_err(|e| CampaignError::Toml {
            path: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        m.source = Some(text.to_string());
        m.resolve_records();
        m.validate(origin)?;
        m.source = None;
        Ok(m)
    }

    /// Offset for local time stamps without a zone.
    pub fn utc_offset(&self) -> UtcOffset {
        self.campaign
            .utc_offset
            .map(|o| o.0)
            .unwrap_or_else(|| self.campaign.start.offset())
    }

    /// Looks a sensor up by id.
    pub fn sensor(&self, id: &str) -> Option<&Sensor> {
        self.sensors.iter().find(|s| s.id == id)
    }

    /// Looks a run up by id.
    pub fn run(&self, id: &str) -> Option<&Run> {
        self.runs.iter().find(|r| r.id == id)
    }

    /// Lateral position (deck y, m) of a run's lane centre.
    pub fn lane_y(&self, run: &Run) -> f64 {
        match &run.lane {
            LaneRef::Position(l) => l.0,
            LaneRef::Name(n) => self
                .lanes
                .iter()
                .find(|l| &l.name == n)
                .map(|l| l.y.0)
                .unwrap_or(f64::NAN),
        }
    }

    /// Every file the manifest references, with the field that names it
    /// (`bridge.model`, `run[0].file[1].path`, …).
    pub fn referenced_files(&self) -> Vec<(String, &str)> {
        let mut v = vec![
            ("bridge.model".to_string(), self.bridge.model.as_str()),
            ("vehicle.model".to_string(), self.vehicle.model.as_str()),
        ];
        for (i, r) in self.runs.iter().enumerate() {
            for (j, f) in r.files.iter().enumerate() {
                v.push((format!("run[{i}].file[{j}].path"), f.path.as_str()));
            }
        }
        for (i, p) in self.road_profiles.iter().enumerate() {
            v.push((format!("road_profile[{i}].path"), p.path.as_str()));
        }
        v
    }

    /// Gives every run its start, time origin and files: a run cut from a `[[record]]` takes
    /// the record's files, counts relative times from the record's start and starts at its
    /// window's start unless it states `start`. Unknown records are left to `validate`.
    fn resolve_records(&mut self) {
        for r in &mut self.runs {
            let rec = r
                .record
                .as_ref()
                .and_then(|id| self.records.iter().find(|x| &x.id == id));
            match (rec, r.window) {
                (Some(rec), Some([a, b])) => {
                    let origin = rec.start.unix_ns();
                    let (a, b) = (a.unix_ns(origin), b.unix_ns(origin));
                    if let (Some(a), Some(b)) = (a, b) {
                        r.window_ns = Some((a, b));
                        r.start = r
                            .start_field
                            .unwrap_or_else(|| Timestamp::from_unix_ns(a, rec.start.offset()));
                    }
                    r.time_origin_ns = origin;
                    if r.files.is_empty() {
                        r.files = rec.files.clone();
                    }
                }
                _ => {
                    if let Some(s) = r.start_field {
                        r.start = s;
                        r.time_origin_ns = s.unix_ns();
                    }
                }
            }
        }
    }

    /// Checks records and the record fields of runs.
    fn validate_records(
        &self,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<(), CampaignError> {
        let mut ids = BTreeSet::new();
        for (i, rec) in self.records.iter().enumerate() {
            if !is_topic_safe(&rec.id) {
                return Err(bad(
                    format!("record[{i}].id"),
                    format!(
                        "expected letters, digits, '_', '-' or '.'; found \"{}\"",
                        rec.id
                    ),
                ));
            }
            if !ids.insert(rec.id.as_str()) {
                return Err(bad(
                    format!("record[{i}].id"),
                    format!("duplicate record id \"{}\"", rec.id),
                ));
            }
            if rec.files.is_empty() {
                return Err(bad(
                    format!("record[{i}].file"),
                    "expected at least one [[record.file]]".into(),
                ));
            }
            if let Some(d) = &rec.detect {
                let f = |name: &str| format!("record[{i}] (\"{}\").detect.{name}", rec.id);
                self.validate_detect(d, &f, bad)?;
            }
        }
        for (i, r) in self.runs.iter().enumerate() {
            let f = |name: &str| format!("run[{i}] (\"{}\").{name}", r.id);
            match (&r.record, &r.window) {
                (None, None) if r.start_field.is_none() => {
                    return Err(bad(f("start"), "expected the run's start (a date-time with offset), or record = \"<id>\" and window = [from, to]".into()))
                }
                (None, None) => {}
                (None, Some(_)) => {
                    return Err(bad(f("window"), "a window cuts a run from a record; expected record = \"<id of a [[record]]>\" too".into()))
                }
                (Some(id), _) if !ids.contains(id.as_str()) => {
                    let known: Vec<_> = ids.iter().copied().collect();
                    return Err(bad(f("record"), format!(
                        "expected the id of a [[record]] ({}); found \"{id}\"",
                        if known.is_empty() { "none defined".to_string() } else { known.join(", ") }
                    )));
                }
                (Some(_), None) => {
                    return Err(bad(f("window"), "a run cut from a record needs window = [from, to] (e.g. [\"125 s\", \"190 s\"] after the record's start)".into()))
                }
                (Some(id), Some(_)) => {
                    let Some((a, b)) = r.window_ns else {
                        return Err(bad(f("window"), "the window lies before 1970".into()));
                    };
                    if b <= a {
                        return Err(bad(f("window"), format!(
                            "expected [from, to] with from before to; found a window of {} s",
                            (b as f64 - a as f64) / 1e9
                        )));
                    }
                    let rec = self.records.iter().find(|x| &x.id == id).expect("checked");
                    if r.files.len() != rec.files.len() || r.files.iter().zip(&rec.files).any(|(x, y)| x.path != y.path) {
                        return Err(bad(f("file"), "a run cut from a record reads the record's files; expected no [[run.file]] of its own".into()));
                    }
                }
            }
        }
        Ok(())
    }

    /// Checks a record's `[record.detect]`: the channel, positive finite times and
    /// threshold, and vehicle data a run would accept.
    fn validate_detect(
        &self,
        d: &RecordDetect,
        f: &dyn Fn(&str) -> String,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<(), CampaignError> {
        if d.channel != "sum" && self.sensor(&d.channel).is_none() {
            return Err(bad(
                f("channel"),
                format!(
                    "expected \"sum\" or a sensor id ({}); found \"{}\"",
                    self.sensors
                        .iter()
                        .map(|s| s.id.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                    d.channel
                ),
            ));
        }
        let positive = [("threshold", d.threshold), ("baseline_s", d.baseline_s)];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(
                    f(name),
                    format!("expected a number above 0; found {v}"),
                ));
            }
        }
        for (name, v) in [
            ("pre_s", d.pre_s),
            ("post_s", d.post_s),
            ("min_gap_s", d.min_gap_s),
        ] {
            if !(v.is_finite() && (0.0..=3600.0).contains(&v)) {
                return Err(bad(
                    f(name),
                    format!("expected seconds from 0 to 3600; found {v}"),
                ));
            }
        }
        check_vehicle_fields(
            &f(""),
            Some(&d.lane),
            Some(&d.direction),
            Some(&d.speed),
            bad,
        )?;
        for (k, p) in d.plan.iter().enumerate() {
            check_vehicle_fields(
                &f(&format!("plan[{k}].")),
                p.lane.as_ref(),
                p.direction.as_ref(),
                p.speed.as_ref(),
                bad,
            )?;
            if let Some(id) = &p.id {
                if !is_topic_safe(id) {
                    return Err(bad(
                        f(&format!("plan[{k}].id")),
                        format!("expected letters, digits, '_', '-' or '.'; found \"{id}\""),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Checks the reading options of one raw file (`field` names it in messages).
    fn validate_file_options(
        file: &RawFile,
        ff: &dyn Fn(&str) -> String,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<(), CampaignError> {
        let fmt = file.format;
        Self::validate_column_positions(file, ff, bad)?;
        let text_only = file.header.is_some() || file.comment_prefix.is_some() || file.units_row;
        if text_only && fmt != RawFormat::CsvWide {
            return Err(bad(ff("header"), format!(
                "header, comment_prefix and units_row are options of csv-wide files; a {} file has its own header",
                fmt.as_str()
            )));
        }
        if matches!(fmt, RawFormat::Lvm | RawFormat::Catman | RawFormat::Tob1)
            && (file.delimiter.is_some() || file.skip_lines > 0)
        {
            return Err(bad(
                ff("delimiter"),
                format!(
                    "a {} file declares its own layout; expected no delimiter or skip_lines",
                    fmt.as_str()
                ),
            ));
        }
        if fmt == RawFormat::Tob1 && (file.time_column.is_some() || file.time_format.is_some()) {
            return Err(bad(ff("time_column"), "TOB1 time is always its SECONDS and NANOSECONDS fields; expected no time_column or time_format".into()));
        }
        if file.header == Some(false) {
            Self::validate_headerless(file, ff, bad)?;
        }
        match file.decimal {
            None | Some('.') => {}
            Some(',') if file.delimiter.unwrap_or(',') == ',' => {
                return Err(bad(ff("decimal"), "a decimal comma needs another delimiter: expected delimiter = \";\" (or a tab or space) with decimal = \",\"".into()))
            }
            Some(',') => {}
            Some(c) => return Err(bad(ff("decimal"), format!("expected \".\" or \",\"; found '{c}'"))),
        }
        if let Some(p) = &file.comment_prefix {
            if p.trim().is_empty() {
                return Err(bad(
                    ff("comment_prefix"),
                    "expected a non-blank prefix like \"#\"".into(),
                ));
            }
        }
        Ok(())
    }

    /// Columns by position are numbered from 1 and only for the text formats that have them.
    fn validate_column_positions(
        file: &RawFile,
        ff: &dyn Fn(&str) -> String,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<(), CampaignError> {
        let fmt = file.format;
        let indexed = matches!(file.time_column, Some(ColumnRef::Index(_)))
            || file
                .columns
                .values()
                .any(|c| matches!(c, ColumnRef::Index(_)));
        if let Some(ColumnRef::Index(0)) = file.time_column {
            return Err(bad(ff("time_column"), "columns are numbered from 1".into()));
        }
        if let Some((sid, _)) = file
            .columns
            .iter()
            .find(|(_, c)| **c == ColumnRef::Index(0))
        {
            return Err(bad(
                ff("columns"),
                format!("\"{sid}\" = 0: columns are numbered from 1"),
            ));
        }
        if indexed && !matches!(fmt, RawFormat::CsvWide | RawFormat::Lvm | RawFormat::Catman) {
            return Err(bad(ff("columns"), format!(
                "columns by position are for csv-wide, lvm and catman files; this file is {}: give names",
                fmt.as_str()
            )));
        }
        Ok(())
    }

    /// A file without a header row names its time and every sensor by position.
    fn validate_headerless(
        file: &RawFile,
        ff: &dyn Fn(&str) -> String,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<(), CampaignError> {
        let time_ok = matches!(file.time_column, Some(ColumnRef::Index(_)));
        let names: Vec<_> = file
            .columns
            .iter()
            .filter(|(_, c)| c.as_name().is_some())
            .map(|(k, _)| k.as_str())
            .collect();
        if !time_ok || file.columns.is_empty() || !names.is_empty() {
            return Err(bad(ff("columns"), format!(
                "a file without a header row has no column names: give time_column = <position> and every sensor as [run.file.columns] \"<sensor>\" = <position> (1-based){}",
                if names.is_empty() { String::new() } else { format!("; given by name: {}", names.join(", ")) }
            )));
        }
        Ok(())
    }

    fn validate(&self, origin: &str) -> Result<(), CampaignError> {
        let bad = |field: String, message: String| CampaignError::Invalid {
            path: origin.to_string(),
            line: self.source.as_deref().and_then(|t| locate_line(t, &field)),
            field,
            message,
        };
        self.validate_campaign(&bad)?;
        let lane_names = self.validate_lanes(&bad)?;
        let ids = self.validate_sensors(&bad)?;
        self.validate_runs(&bad, &lane_names, &ids)?;
        self.validate_road_profiles(&bad)?;
        self.validate_intervals(&bad)
    }

    /// The campaign's name and description, and `[predict] subintervals` against the intervals.
    fn validate_campaign(
        &self,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<(), CampaignError> {
        if let Some(sub) = self.predict.as_ref().and_then(|t| t.get("subintervals")) {
            let text = match sub {
                toml::Value::String(s) => Some(s.clone()),
                toml::Value::Integer(i) => Some(i.to_string()),
                _ => None,
            };
            if let Some(text) = text {
                check_subinterval_boxes(&text, self.intervals.len())
                    .map_err(|m| bad("predict.subintervals".into(), m))?;
            }
        }
        if self.campaign.name.trim().is_empty() {
            return Err(bad(
                "campaign.name".into(),
                "expected a non-empty name".into(),
            ));
        }
        if self.campaign.synthetic
            && self
                .campaign
                .description
                .as_deref()
                .is_none_or(|d| d.trim().is_empty())
        {
            return Err(bad(
                "campaign.description".into(),
                "a synthetic campaign must say how its data were generated; found no description"
                    .into(),
            ));
        }
        Ok(())
    }

    /// Lane names are unique; returns them.
    fn validate_lanes(
        &self,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<BTreeSet<&str>, CampaignError> {
        let mut lane_names = BTreeSet::new();
        for (i, l) in self.lanes.iter().enumerate() {
            if !lane_names.insert(l.name.as_str()) {
                return Err(bad(
                    format!("lane[{i}].name"),
                    format!("duplicate lane name \"{}\"", l.name),
                ));
            }
        }
        Ok(lane_names)
    }

    /// At least one sensor, ids unique and topic-safe, each sensor's fields; returns the ids.
    fn validate_sensors(
        &self,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<BTreeSet<&str>, CampaignError> {
        if self.sensors.is_empty() {
            return Err(bad(
                "sensor".into(),
                "expected at least one [[sensor]]".into(),
            ));
        }
        let mut ids = BTreeSet::new();
        for (i, s) in self.sensors.iter().enumerate() {
            let f = |name: &str| format!("sensor[{i}] (\"{}\").{name}", s.id);
            if !is_topic_safe(&s.id) {
                return Err(bad(
                    format!("sensor[{i}].id"),
                    format!(
                        "expected letters, digits, '_', '-' or '.'; found \"{}\"",
                        s.id
                    ),
                ));
            }
            if !ids.insert(s.id.as_str()) {
                return Err(bad(
                    format!("sensor[{i}].id"),
                    format!("duplicate sensor id \"{}\"", s.id),
                ));
            }
            Self::validate_sensor(s, &f, bad)?;
        }
        Ok(ids)
    }

    /// One sensor's unit, rate, calibration, range, noise and position numbering.
    fn validate_sensor(
        s: &Sensor,
        f: &dyn Fn(&str) -> String,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<(), CampaignError> {
        match (s.kind, s.unit.0) {
            (SensorKind::Deflection, DataUnit::Length(_))
            | (SensorKind::Strain, DataUnit::Strain(_)) => {}
            (k, u) => {
                let valid = match k {
                    SensorKind::Deflection => super::units::LengthUnit::VALID,
                    SensorKind::Strain => super::units::StrainUnit::VALID,
                };
                return Err(bad(
                    f("unit"),
                    format!(
                        "a {} sensor needs a unit of {}: {valid}; found \"{u}\"",
                        k.quantity(),
                        k.quantity()
                    ),
                ));
            }
        }
        if !(s.sample_rate_hz.is_finite() && s.sample_rate_hz > 0.0) {
            return Err(bad(
                f("sample_rate_hz"),
                format!("expected a positive rate in Hz; found {}", s.sample_rate_hz),
            ));
        }
        if !(s.scale.is_finite() && s.scale != 0.0) {
            return Err(bad(
                f("scale"),
                format!(
                    "expected a finite non-zero calibration scale; found {}",
                    s.scale
                ),
            ));
        }
        if !s.offset.is_finite() {
            return Err(bad(
                f("offset"),
                format!("expected a finite calibration offset; found {}", s.offset),
            ));
        }
        if let Some([lo, hi]) = s.valid_range {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(bad(
                    f("valid_range"),
                    format!("expected [min, max] with min < max; found [{lo}, {hi}]"),
                ));
            }
        }
        if let Some(n) = s.noise {
            if !(n.is_finite() && n >= 0.0) {
                return Err(bad(
                    f("noise"),
                    format!("expected a non-negative noise level; found {n}"),
                ));
            }
        }
        if s.girder == 0 || s.span == 0 {
            return Err(bad(
                f("girder/span"),
                "girders and spans are numbered from 1".into(),
            ));
        }
        if s.fibre.is_some() && s.kind != SensorKind::Strain {
            return Err(bad(f("fibre"), "only strain sensors have a fibre".into()));
        }
        Ok(())
    }

    /// Runs (or a detecting record), records, run ids, lanes, entry times, missing sensors and
    /// each run file's options against the sensors.
    fn validate_runs(
        &self,
        bad: &dyn Fn(String, String) -> CampaignError,
        lane_names: &BTreeSet<&str>,
        ids: &BTreeSet<&str>,
    ) -> Result<(), CampaignError> {
        if self.runs.is_empty() && !self.records.iter().any(|r| r.detect.is_some()) {
            return Err(bad(
                "run".into(),
                "expected at least one [[run]] (or a [[record]] with [record.detect])".into(),
            ));
        }
        self.validate_records(bad)?;
        for (i, rec) in self.records.iter().enumerate() {
            for (j, file) in rec.files.iter().enumerate() {
                let ff = |name: &str| format!("record[{i}] (\"{}\").file[{j}].{name}", rec.id);
                Self::validate_file_options(file, &ff, bad)?;
            }
        }
        let mut run_ids = BTreeSet::new();
        for (i, r) in self.runs.iter().enumerate() {
            let f = |name: &str| format!("run[{i}] (\"{}\").{name}", r.id);
            if !is_topic_safe(&r.id) {
                return Err(bad(
                    format!("run[{i}].id"),
                    format!(
                        "expected letters, digits, '_', '-' or '.'; found \"{}\"",
                        r.id
                    ),
                ));
            }
            if !run_ids.insert(r.id.as_str()) {
                return Err(bad(
                    format!("run[{i}].id"),
                    format!("duplicate run id \"{}\"", r.id),
                ));
            }
            if let LaneRef::Name(n) = &r.lane {
                if !lane_names.contains(n.as_str()) {
                    let known: Vec<_> = lane_names.iter().copied().collect();
                    return Err(bad(
                        f("lane"),
                        format!(
                            "expected a [[lane]] name ({}) or a lateral position like \"1.83 m\"; found \"{n}\"",
                            if known.is_empty() { "none defined".to_string() } else { known.join(", ") }
                        ),
                    ));
                }
            }
            Self::validate_entry_time(r, &f, bad)?;
            for m in &r.missing_sensors {
                if !ids.contains(m.as_str()) {
                    return Err(bad(
                        f("missing_sensors"),
                        format!("\"{m}\" is not a [[sensor]] id"),
                    ));
                }
            }
            if r.files.is_empty() {
                return Err(bad(f("file"), "expected at least one [[run.file]]".into()));
            }
            for (j, file) in r.files.iter().enumerate() {
                let ff = |name: &str| format!("run[{i}] (\"{}\").file[{j}].{name}", r.id);
                Self::validate_file_options(file, &ff, bad)?;
                for sid in file.columns.keys() {
                    if !ids.contains(sid.as_str()) {
                        return Err(bad(
                            ff("columns"),
                            format!("\"{sid}\" is not a [[sensor]] id (keys are sensor ids, values are names in the file)"),
                        ));
                    }
                }
                Self::validate_raw_format_options(file, &ff, bad)?;
            }
        }
        Ok(())
    }

    /// A run's entry time lies within the allowed time after its start.
    fn validate_entry_time(
        r: &Run,
        f: &dyn Fn(&str) -> String,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<(), CampaignError> {
        if let Some(RunTime::At(t)) = &r.entry_time {
            let d = t.unix_ns() as i128 - r.start.unix_ns() as i128;
            if !(0..=MAX_ENTRY_AFTER_START_NS as i128).contains(&d) {
                return Err(bad(
                    f("entry_time"),
                    format!(
                        "expected an instant within {} s after the run start; found {} s after it",
                        MAX_ENTRY_AFTER_START_NS / 1_000_000_000,
                        d as f64 / 1e9
                    ),
                ));
            }
        }
        if let Some(RunTime::AfterStart(ns)) = r.entry_time {
            if ns > MAX_ENTRY_AFTER_START_NS {
                return Err(bad(
                    f("entry_time"),
                    format!(
                        "expected the vehicle to enter within {} s of the run start; found {} s",
                        MAX_ENTRY_AFTER_START_NS / 1_000_000_000,
                        ns as f64 / 1e9
                    ),
                ));
            }
            if ns < 0 {
                return Err(bad(
                    f("entry_time"),
                    format!(
                        "expected a time after the run start; found {} s",
                        ns as f64 / 1e9
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Options that only some raw formats have (long CSV columns; TOA5's fixed layout).
    fn validate_raw_format_options(
        file: &RawFile,
        ff: &dyn Fn(&str) -> String,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<(), CampaignError> {
        let long_only = file.sensor_column.is_some() || file.value_column.is_some();
        if long_only && file.format != RawFormat::CsvLong {
            return Err(bad(
                ff("sensor_column"),
                format!(
                    "only csv-long files have sensor/value columns; this file is {}",
                    file.format.as_str()
                ),
            ));
        }
        if (file.delimiter.is_some() || file.skip_lines > 0) && file.format == RawFormat::Toa5 {
            return Err(bad(
                ff("delimiter"),
                "TOA5 files are always comma-separated with four header lines".into(),
            ));
        }
        if file.format == RawFormat::Toa5 && !matches!(file.time_format(), TimeFormat::Datetime) {
            return Err(bad(
                ff("time_format"),
                "TOA5 TIMESTAMPs are date-times; expected \"datetime\"".into(),
            ));
        }
        Ok(())
    }

    /// Road profiles: tracks present, named uniquely, selected the way their format allows.
    fn validate_road_profiles(
        &self,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<(), CampaignError> {
        let mut tracks = BTreeSet::new();
        for (i, p) in self.road_profiles.iter().enumerate() {
            if p.tracks.is_empty() {
                return Err(bad(
                    format!("road_profile[{i}].track"),
                    "expected at least one [[road_profile.track]]".into(),
                ));
            }
            if p.format == ProfileFormat::Csv && p.unit.is_none() {
                return Err(bad(
                    format!("road_profile[{i}].unit"),
                    "a CSV profile needs its elevation unit (e.g. \"mm\")".into(),
                ));
            }
            for (j, t) in p.tracks.iter().enumerate() {
                let f = format!("road_profile[{i}].track[{j}]");
                if !is_topic_safe(&t.name) {
                    return Err(bad(
                        format!("{f}.name"),
                        format!(
                            "expected letters, digits, '_', '-' or '.'; found \"{}\"",
                            t.name
                        ),
                    ));
                }
                if !tracks.insert(t.name.as_str()) {
                    return Err(bad(
                        format!("{f}.name"),
                        format!("duplicate track name \"{}\"", t.name),
                    ));
                }
                match p.format {
                    ProfileFormat::Erd if t.channel.is_none() => {
                        return Err(bad(
                            format!("{f}.channel"),
                            "an ERD track needs its 1-based channel number".into(),
                        ))
                    }
                    ProfileFormat::Erd if t.column.is_some() => {
                        return Err(bad(
                            format!("{f}.column"),
                            "ERD tracks are selected by channel, not column".into(),
                        ))
                    }
                    ProfileFormat::Csv if t.channel.is_some() => {
                        return Err(bad(
                            format!("{f}.channel"),
                            "CSV tracks are selected by column, not channel".into(),
                        ))
                    }
                    _ => {}
                }
                if t.channel == Some(0) {
                    return Err(bad(
                        format!("{f}.channel"),
                        "channels are numbered from 1".into(),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Interval parameters: shape only (the names are resolved against the models by predict).
    fn validate_intervals(
        &self,
        bad: &dyn Fn(String, String) -> CampaignError,
    ) -> Result<(), CampaignError> {
        let mut names = BTreeSet::new();
        for (i, p) in self.intervals.iter().enumerate() {
            let f = |n: &str| format!("interval[{i}] (\"{}\").{n}", p.name);
            if p.name.trim().is_empty() {
                return Err(bad(
                    format!("interval[{i}].name"),
                    "expected a parameter name like \"girder.E\"".into(),
                ));
            }
            if !names.insert(p.name.as_str()) {
                return Err(bad(
                    format!("interval[{i}].name"),
                    format!("duplicate interval parameter \"{}\"", p.name),
                ));
            }
            match (p.eta, p.lower, p.upper) {
                (Some(eta), None, None) => {
                    if !(eta.is_finite() && eta > 0.0 && eta < 1.0) {
                        return Err(bad(f("eta"), format!("expected 0 < η < 1; found {eta}")));
                    }
                }
                (None, Some(lo), Some(hi)) => {
                    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                        return Err(bad(
                            f("lower"),
                            format!("expected lower < upper; found [{lo}, {hi}]"),
                        ));
                    }
                    if let Some(m) = p.midpoint {
                        if !(lo..=hi).contains(&m) {
                            return Err(bad(
                                f("midpoint"),
                                format!("midpoint {m} is outside [{lo}, {hi}]"),
                            ));
                        }
                    }
                }
                _ => {
                    return Err(bad(
                        f("eta"),
                        "expected either eta = <level> or both lower = <…> and upper = <…>".into(),
                    ))
                }
            }
        }
        Ok(())
    }
}
