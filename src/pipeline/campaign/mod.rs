//! The campaign: what was tested and how it was recorded.
//!
//! A campaign is a directory with a `campaign.toml` manifest ([`Manifest`], JSON Schema in
//! `schemas/campaign.schema.json`) that names the bridge and vehicle model files, the lanes,
//! the sensors with their calibration, the runs with their raw data files, the road-profile
//! files and the interval parameters. This module parses and validates the manifest, converts
//! units to SI ([`units`], [`quantity`]), parses time stamps ([`time`]) and defines the plain
//! data types of measured data ([`series`]).
//!
//! It must not know about raw file formats (that is `ingest`), MCAP (that is `store`) or
//! physics (the model files are carried as paths and bytes; only the bridge model's deck
//! geometry is read, by [`deck`], to check the manifest's positions against it).
//!
//! # Example manifest
//!
//! ```toml
//! [campaign]
//! name = "Cypress Bayou span 3 load test"
//! start = "2026-05-03T09:00:00-05:00"      # test date and time with its UTC offset
//! utc_offset = "-05:00"                    # offset of logger clocks (default: that of start)
//! synthetic = false
//!
//! [bridge]
//! name = "Cypress Bayou bridge"
//! location = "Louisiana, USA"
//! model = "bridge.toml"                    # relative to the campaign directory
//!
//! [vehicle]
//! name = "2-axle dump truck"
//! model = "truck.toml"
//! axle_weights = ["86.4 kN", "212.5 kN"]   # measured, front to rear
//!
//! [[lane]]
//! name = "lane1"
//! y = "2.4 m"                              # deck y of the lane centreline
//!
//! [[sensor]]
//! id = "G1-D"
//! kind = "deflection"                      # deflection | strain
//! girder = 1
//! span = 3
//! x = "8.382 m"                            # along the span from its entry support
//! y = "0 m"                                # across the deck
//! unit = "mm"                              # unit of the raw data after calibration
//! scale = 1.0                              # value = scale * raw + offset
//! offset = 0.0
//! sample_rate_hz = 200
//! valid_range = [-50.0, 10.0]              # in `unit`; outside is flagged
//!
//! [[run]]
//! id = "run1"
//! lane = "lane1"                           # or a lateral position, "2.4 m"
//! direction = "increasing-x"
//! speed = "17.88 m/s"                      # m/s, km/h, mph, ft/s
//! start = "2026-05-03T10:15:00-05:00"
//! entry_time = "3.20 s"                    # optional; or an ISO-8601 date-time
//! [[run.file]]
//! path = "raw/run1.dat"
//! format = "toa5"                          # csv-wide | csv-long | toa5
//! [run.file.columns]                       # sensor id = name in the file
//! "G1-D" = "Defl(1)"
//!
//! [[road_profile]]
//! path = "profile/lane1.erd"
//! format = "erd"                           # erd | csv
//! x_start = "-60 m"                        # bridge x of the first sample
//! [[road_profile.track]]
//! name = "lane1-left"
//! channel = 1
//! y = "1.5 m"
//!
//! [[interval]]
//! name = "girder.E"
//! eta = 0.147                              # or lower = …, upper = …
//! ```

pub mod deck;
pub mod manifest;
pub mod quantity;
pub mod series;
pub mod time;
pub mod units;

pub use manifest::{
    BridgeInfo, CampaignInfo, ColumnRef, Direction, Fibre, IntervalSpec, Lane, Manifest,
    PlannedRun, ProfileFormat, ProfileTrackSpec, RawFile, RawFormat, Record, RecordDetect,
    RoadProfileFile, Run, Sensor, SensorKind, TimeFormat, VehicleInfo,
};
pub use series::{flags, ProfileTrack, QualityCounts, RoadProfile, SensorSeries};

use std::path::{Path, PathBuf};

/// The manifest's default file name inside a campaign directory.
pub const MANIFEST_FILE: &str = "campaign.toml";

/// Errors of the campaign module: a manifest that cannot be read, parsed or validated.
#[derive(Debug, thiserror::Error)]
pub enum CampaignError {
    /// The manifest or a file it names could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The manifest is not valid TOML or does not match the manifest types
    /// (the message from the TOML parser names the line and column).
    #[error("{path}: {message}")]
    Toml { path: String, message: String },
    /// A field has a value that is well-formed but not acceptable.
    #[error("{path}:{} {field}: {message}", line.map(|l| format!(" line {l}:")).unwrap_or_default())]
    Invalid {
        path: String,
        /// 1-based line of the field in the manifest, when it can be located.
        line: Option<usize>,
        field: String,
        message: String,
    },
    /// The manifest names a file that does not exist.
    #[error("{path}:{} {field}: file \"{file}\" does not exist (expected at {resolved})", line.map(|l| format!(" line {l}:")).unwrap_or_default())]
    MissingFile {
        path: String,
        line: Option<usize>,
        field: String,
        file: String,
        resolved: String,
    },
    /// The manifest names a path that is not a readable regular file, or one outside the
    /// campaign directory without `allow_outside = true`.
    #[error("{path}:{} {field}: \"{file}\" {message}", line.map(|l| format!(" line {l}:")).unwrap_or_default())]
    BadFile {
        path: String,
        line: Option<usize>,
        field: String,
        file: String,
        message: String,
    },
}

/// A campaign on disk: its directory, the manifest text and the parsed manifest.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The campaign directory; manifest paths are relative to it.
    pub dir: PathBuf,
    /// Path of the manifest file.
    pub manifest_path: PathBuf,
    /// The manifest text exactly as read (stored verbatim as an attachment).
    pub manifest_text: String,
    pub manifest: Manifest,
}

impl Campaign {
    /// Loads a campaign from a directory (reading `campaign.toml`) or from a manifest path,
    /// and checks that every file it references exists.
    pub fn load(path: &Path) -> Result<Campaign, CampaignError> {
        let (dir, manifest_path) = if path.is_dir() {
            (path.to_path_buf(), path.join(MANIFEST_FILE))
        } else {
            let dir = path
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_else(|| PathBuf::from("."));
            let dir = if dir.as_os_str().is_empty() {
                PathBuf::from(".")
            } else {
                dir
            };
            (dir, path.to_path_buf())
        };
        let shown = manifest_path.display().to_string();
        let manifest_text =
            crate::input::read_text(&manifest_path).map_err(|source| CampaignError::Io {
                path: shown.clone(),
                source,
            })?;
        Campaign::from_text(dir, manifest_path, manifest_text)
    }

    /// A campaign whose manifest text is given rather than read from `manifest_path` (which
    /// names it in messages), checked like [`load`](Self::load): `watch` judges the runs
    /// recorded so far through a manifest that lists only them.
    pub fn from_text(
        dir: PathBuf,
        manifest_path: PathBuf,
        manifest_text: String,
    ) -> Result<Campaign, CampaignError> {
        let shown = manifest_path.display().to_string();
        let manifest = Manifest::from_toml_str(&manifest_text, &shown)?;
        let campaign = Campaign {
            dir,
            manifest_path,
            manifest_text,
            manifest,
        };
        for (field, file) in campaign.manifest.referenced_files() {
            campaign.check_file(&field, file)?;
        }
        campaign.check_deck_positions()?;
        Ok(campaign)
    }

    /// Checks the positions of sensors, lanes and profile tracks against the deck of the
    /// bridge model ([`deck`]). A model that does not load as a bridge model is not judged
    /// here: ingest carries it verbatim and `predict` reports what is wrong with it.
    fn check_deck_positions(&self) -> Result<(), CampaignError> {
        let rel = &self.manifest.bridge.model;
        let Ok(bridge) = crate::model::bridge::Bridge::from_file(&self.resolve(rel)) else {
            return Ok(());
        };
        let geometry = deck::DeckGeometry::of_bridge(&bridge, rel);
        deck::check_positions(
            &self.manifest,
            &geometry,
            &self.manifest_display(),
            &self.manifest_text,
        )
    }

    /// Checks that a manifest path names a regular file inside the campaign directory (or
    /// anywhere, with `allow_outside = true`).
    fn check_file(&self, field: &str, file: &str) -> Result<(), CampaignError> {
        let line = manifest::locate_line(&self.manifest_text, field);
        let bad = |message: String| CampaignError::BadFile {
            path: self.manifest_display(),
            line,
            field: field.to_string(),
            file: file.to_string(),
            message,
        };
        let resolved = self.resolve(file);
        let meta = match std::fs::metadata(&resolved) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(CampaignError::MissingFile {
                    path: self.manifest_display(),
                    line,
                    field: field.to_string(),
                    file: file.to_string(),
                    resolved: resolved.display().to_string(),
                })
            }
            Err(e) => return Err(bad(format!("cannot be read: {e}"))),
        };
        if meta.is_dir() {
            return Err(bad("is a directory, expected a file".into()));
        }
        if !meta.is_file() {
            return Err(bad(
                "is not a regular file (a device, FIFO or socket); expected a file".into(),
            ));
        }
        if self.manifest.campaign.allow_outside {
            return Ok(());
        }
        let p = Path::new(file);
        let escapes = p.is_absolute()
            || p.components()
                .any(|c| matches!(c, std::path::Component::ParentDir));
        let inside = match (resolved.canonicalize(), self.dir.canonicalize()) {
            (Ok(f), Ok(d)) => f.starts_with(d),
            _ => false,
        };
        if escapes || !inside {
            return Err(bad(format!(
                "leaves the campaign directory {}; give a path inside it, or set `allow_outside = true` in [campaign]",
                self.dir.display()
            )));
        }
        Ok(())
    }

    /// Resolves a manifest path against the campaign directory.
    pub fn resolve(&self, rel: &str) -> PathBuf {
        let p = Path::new(rel);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.dir.join(p)
        }
    }

    /// The manifest path as shown in messages.
    pub fn manifest_display(&self) -> String {
        self.manifest_path.display().to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
[campaign]
name = "t"
start = "2026-05-03T10:00:00-05:00"
[bridge]
name = "b"
model = "bridge.toml"
[vehicle]
model = "truck.toml"
axle_weights = ["86.4 kN", "48.6 kip"]
[[lane]]
name = "lane1"
y = "6 ft"
[[sensor]]
id = "G1-D"
kind = "deflection"
girder = 1
span = 3
x = "8.382 m"
y = 0
unit = "in"
sample_rate_hz = 100
[[run]]
id = "run1"
lane = "lane1"
direction = "increasing-x"
speed = "40 mph"
start = 2026-05-03T10:15:00-05:00
entry_time = "2.5 s"
[[run.file]]
path = "raw/run1.csv"
format = "csv-wide"
[[interval]]
name = "girder.E"
eta = 0.147
"#;

    #[test]
    fn parses_minimal_manifest_in_si() {
        let m = Manifest::from_toml_str(MINIMAL, "campaign.toml").unwrap();
        assert!((m.runs[0].speed.0 - 17.8816).abs() < 1e-9);
        assert!((m.lanes[0].y.0 - 1.8288).abs() < 1e-12);
        assert!((m.vehicle.axle_weights[1].0 - 48.6 * 4448.2216152605).abs() < 1e-6);
        assert_eq!(m.utc_offset(), time::UtcOffset(-5 * 3600));
        assert!((m.sensors[0].to_si(1.0) - 0.0254).abs() < 1e-15);
        assert_eq!(m.runs[0].start.unix_ns(), 1_777_821_300_000_000_000);
        assert!((m.lane_y(&m.runs[0]) - 1.8288).abs() < 1e-12);
    }

    /// A manifest that uses every optional key; it must parse, and every key must be a
    /// property in `schemas/campaign.schema.json` (guards the schema against drift).
    const FULL: &str = r#"
[campaign]
name = "full"
start = "2026-05-03T10:00:00-05:00"
utc_offset = "-05:00"
operator = "me"
description = "every key"
synthetic = true
[bridge]
name = "b"
location = "here"
model = "bridge.toml"
[vehicle]
name = "truck"
model = "truck.toml"
axle_weights = ["86.4 kN"]
[[lane]]
name = "lane1"
y = "6 ft"
width = "12 ft"
[[sensor]]
id = "G1-S"
kind = "strain"
girder = 1
span = 3
x = "8.382 m"
y = 0
unit = "ue"
scale = 1.0
offset = 0.0
sample_rate_hz = 100
valid_range = [-500.0, 500.0]
noise = 2.0
fibre = "bottom"
description = "gauge"
[[run]]
id = "run1"
lane = "lane1"
direction = "decreasing-x"
speed = "40 mph"
start = "2026-05-03T10:15:00-05:00"
entry_time = "2026-05-03T10:15:02-05:00"
description = "d"
missing_sensors = []
[[run.file]]
path = "raw/run1.csv"
format = "csv-long"
time_column = "t"
time_format = "unix-ms"
utc_offset = "Z"
delimiter = ";"
skip_lines = 2
sensor_column = "s"
value_column = "v"
ignore_columns = ["x"]
[run.file.columns]
"G1-S" = "S1"
[[run]]
id = "run2"
lane = "lane1"
direction = "increasing-x"
speed = "40 mph"
record = "day"
window = ["10 s", "70 s"]
[[record]]
id = "day"
start = "2026-05-03T11:00:00-05:00"
description = "a day of logging"
[[record.file]]
path = "raw/day.txt"
format = "csv-wide"
time_column = 1
delimiter = " "
header = false
comment_prefix = "%"
decimal = "."
units_row = false
[record.file.columns]
"G1-S" = 2
[[road_profile]]
path = "p.csv"
format = "csv"
x_start = "-20 m"
direction = "increasing-x"
unit = "mm"
x_unit = "m"
x_column = "x"
delimiter = ","
filtered = "none"
description = "d"
[[road_profile.track]]
name = "left"
y = 1.0
column = "l"
[[interval]]
name = "girder.E"
eta = 0.147
description = "d"
[[interval]]
name = "vehicle.tire.k"
lower = 1.0
upper = 2.0
midpoint = 1.5
[predict]
subintervals = 2
"#;

    fn check_keys(
        v: &toml::Value,
        schema: &serde_json::Value,
        root: &serde_json::Value,
        path: &str,
    ) {
        let schema = match schema.get("$ref").and_then(|r| r.as_str()) {
            Some(r) => root
                .pointer(r.trim_start_matches('#'))
                .expect("ref resolves"),
            None => schema,
        };
        match v {
            toml::Value::Table(t) => {
                let Some(props) = schema.get("properties").and_then(|p| p.as_object()) else {
                    return; // free-form tables (columns, predict)
                };
                for (k, x) in t {
                    let sub = props
                        .get(k)
                        .unwrap_or_else(|| panic!("schema lacks {path}.{k}"));
                    check_keys(x, sub, root, &format!("{path}.{k}"));
                }
                for r in schema
                    .get("required")
                    .and_then(|r| r.as_array())
                    .into_iter()
                    .flatten()
                {
                    assert!(
                        t.contains_key(r.as_str().unwrap()),
                        "{path}: schema requires {r}"
                    );
                }
            }
            toml::Value::Array(a) => {
                if let Some(items) = schema.get("items") {
                    for x in a {
                        check_keys(x, items, root, &format!("{path}[]"));
                    }
                }
            }
            _ => {}
        }
    }

    #[test]
    fn schema_describes_every_manifest_key() {
        Manifest::from_toml_str(FULL, "full.toml").unwrap();
        let schema: serde_json::Value =
            serde_json::from_str(include_str!("../../../schemas/campaign.schema.json")).unwrap();
        let v: toml::Value = toml::from_str(FULL).unwrap();
        check_keys(&v, &schema, &schema, "");
        let fixture: toml::Value = toml::from_str(include_str!(
            "../../../tests/fixtures/campaign/campaign.toml"
        ))
        .unwrap();
        check_keys(&fixture, &schema, &schema, "");
        // And the other way round: every schema property of a sensor is accepted by serde.
        let props = schema["properties"]["sensor"]["items"]["properties"]
            .as_object()
            .unwrap();
        for k in props.keys() {
            assert!(
                FULL.contains(&format!("\n{k} = ")),
                "FULL lacks sensor key {k}"
            );
        }
    }

    fn err_of(text: &str) -> String {
        Manifest::from_toml_str(text, "campaign.toml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn unknown_unit_lists_valid_units_and_line() {
        let e = err_of(&MINIMAL.replace("unit = \"in\"", "unit = \"furlong\""));
        assert!(e.contains("campaign.toml"), "{e}");
        assert!(e.contains("line 21"), "{e}");
        assert!(e.contains("furlong") && e.contains("mm"), "{e}");
    }

    #[test]
    fn missing_speed_is_named() {
        let e = err_of(&MINIMAL.replace("speed = \"40 mph\"\n", ""));
        assert!(e.contains("missing field `speed`"), "{e}");
        assert!(e.contains("line"), "{e}");
    }

    #[test]
    fn bare_speed_needs_unit() {
        let e = err_of(&MINIMAL.replace("\"40 mph\"", "17.88"));
        assert!(e.contains("with its unit"), "{e}");
    }

    #[test]
    fn unknown_keys_are_errors() {
        let e = err_of(&MINIMAL.replace("girder = 1", "girder = 1\ncolour = \"red\""));
        assert!(e.contains("unknown field `colour`"), "{e}");
    }

    #[test]
    fn cross_field_errors_name_the_field() {
        let e = err_of(&MINIMAL.replace("lane = \"lane1\"", "lane = \"lane9\""));
        assert!(
            e.contains("run[0] (\"run1\").lane") && e.contains("lane9"),
            "{e}"
        );
        assert!(e.contains("campaign.toml: line 25: run[0]"), "{e}");
        let e = err_of(&MINIMAL.replace("unit = \"in\"", "unit = \"ue\""));
        assert!(
            e.contains("deflection sensor needs a unit of deflection"),
            "{e}"
        );
        let e = err_of(&MINIMAL.replace("eta = 0.147", "eta = 0.147\nlower = 1.0"));
        assert!(e.contains("interval[0]"), "{e}");
        let e = err_of(&MINIMAL.replace(
            "start = \"2026-05-03T10:00:00-05:00\"",
            "start = \"2026-05-03T10:00:00\"",
        ));
        assert!(e.contains("no offset"), "{e}");
    }
}
