//! Prediction of interval bounds for a whole campaign, from its MCAP file.
//!
//! [`predict`] reads a campaign written by `ingest` and, for every run, builds the crossing
//! the manifest describes and runs the interval analysis method on it:
//!
//! - **models**: the bridge and vehicle TOML files attached to the MCAP file (never the files
//!   on disk, so a campaign file is self-contained);
//! - **interval parameters**: the manifest's `[[interval]]` entries. A name with `*` that
//!   matches several quantities (`vehicle.*.tyre.k`) becomes one parameter that moves all of
//!   them in proportion (each keeps its own midpoint; η applies to all);
//! - **road**: the measured profile tracks near the run's wheel paths (within the vehicle's
//!   half width + 1 m of the lane centre), with lateral offsets relative to the lane centre
//!   (+y to the vehicle's left). For a run in `decreasing-x` the whole problem is mirrored
//!   (x → L − x, y → W − y): the bridge spans are reversed, girders renumbered from the other
//!   edge, the profile reversed, so the analysis always runs in +x;
//! - **responses**: each sensor's deflection or bottom-fibre strain at its girder, span and
//!   `x / span length`;
//! - **method**: IAM (Taylor expansion with Eq. 9 sensitivities, exact/LP peak bounds), with
//!   subintervals when the manifest's `[predict]` table asks (`subintervals = "auto:K:L"`,
//!   `"NAME:L,NAME:L"` or an integer L for every parameter); `dt` (default 1e-3 s).
//!
//! **Time alignment.** Prediction time 0 is the front axle at the start of the approach;
//! the *entry* is the front axle at the first support the vehicle meets. When the run
//! records `entry_time`, that fixes the alignment; otherwise the entry is found by
//! maximising the summed Pearson correlation between the midpoint prediction and every
//! measured channel (10 ms grid, then 0.5 ms), and reported (`alignment =
//! cross-correlation`, `xcorr`).
//!
//! **Baseline.** The mean of each channel's valid samples before the entry (pre-crossing)
//! is its zero. The raw channels are never modified: the offset is **added to the stored
//! bounds** (so `/bounds/<id>/<q>` plots directly over `/sensor/<id>/<q>`), and recorded
//! with the drift (post-crossing mean − pre-crossing mean, post = from 1 s after the last
//! axle leaves the bridge) in the `predict.<run>` metadata record.
//!
//! **Output.** Every input channel, attachment and metadata record is copied; old
//! `/bounds/…` channels are dropped. One bounds channel per sensor holds the bounds at the
//! measured sample times inside each run's crossing window. Metadata records: `predict`
//! (method, parameters, program version, options) and `predict.<run>` (entry, alignment,
//! per-sensor peak bounds with the baseline applied, baseline offset, drift).
//!
//! This module knows the store's API and the interval method's API; it does not know MCAP
//! records or raw file formats, and it computes no physics itself.

use crate::campaign::{flags, Manifest, Sensor, SensorKind, SensorSeries};
use crate::dynamics::system::{ModalOptions, ResponseKind, ResponseLocation};
use crate::interval::params::{ParamError, ParamFile, ParamSpec, ParametricModel};
use crate::interval::pso::PsoOptions;
use crate::interval::reference::{iam_bounds, subinterval_bounds, BoundsSet};
use crate::interval::{Analysis, IamResult, IntervalError, Scenario};
use crate::model::bridge::{describe_toml_error, Bridge, BridgeSpec, Stations};
use crate::model::road::{RoadProfile as ModelRoad, Track};
use crate::model::vehicle::VehicleSpec;
use crate::store::{BoundsSeries, CampaignReader, CampaignWriter, RunRecord, StoreError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Errors of the predict stage.
#[derive(Debug, thiserror::Error)]
pub enum PredictError {
    #[error(transparent)]
    Store(#[from] StoreError),
    /// An attached model file does not parse.
    #[error("{file}: {message}")]
    Model { file: String, message: String },
    /// The manifest's interval parameters or `[predict]` options are not acceptable.
    #[error("{file}: {field}: {message}")]
    Manifest {
        file: String,
        field: String,
        message: String,
    },
    /// The road profile cannot serve a run.
    #[error("{file}: {message}")]
    Profile { file: String, message: String },
    /// A run cannot be predicted (missing speed, lane off the deck, …).
    #[error("{file}: run \"{run}\": {message}")]
    Run {
        file: String,
        run: String,
        message: String,
    },
    #[error("{file}: {source}")]
    Interval {
        file: String,
        #[source]
        source: IntervalError,
    },
}

impl PredictError {
    /// True when the input file is damaged (reported as invalid data).
    pub fn is_invalid_data(&self) -> bool {
        matches!(self, PredictError::Store(e) if e.is_invalid_data())
    }
}

/// Options of the predict stage (from the manifest's `[predict]` table).
#[derive(Clone, Debug)]
pub struct PredictOptions {
    /// Time step of the crossing (s).
    pub dt: f64,
    /// Subinterval request as written in the manifest.
    pub subintervals: Option<String>,
    pub pso: PsoOptions,
}

impl Default for PredictOptions {
    fn default() -> Self {
        PredictOptions {
            dt: 1e-3,
            subintervals: None,
            pso: PsoOptions::default(),
        }
    }
}

impl PredictOptions {
    /// Reads `[predict]`: `subintervals` (string or integer), `dt` (s), `seed`.
    pub fn from_manifest(m: &Manifest, file: &str) -> Result<PredictOptions, PredictError> {
        let mut o = PredictOptions::default();
        let Some(t) = &m.predict else { return Ok(o) };
        let bad = |field: &str, message: String| PredictError::Manifest {
            file: file.to_string(),
            field: format!("predict.{field}"),
            message,
        };
        for (k, v) in t {
            match k.as_str() {
                "subintervals" => {
                    o.subintervals = Some(match v {
                        toml::Value::String(s) => s.clone(),
                        toml::Value::Integer(i) if *i >= 1 => i.to_string(),
                        other => {
                            return Err(bad(
                                k,
                                format!("expected \"auto:K:L\", \"NAME:L,…\" or an integer ≥ 1, found {other:?}"),
                            ))
                        }
                    })
                }
                "dt" => {
                    let dt = v.as_float().or(v.as_integer().map(|i| i as f64));
                    match dt {
                        Some(dt) if dt > 0.0 && dt <= 0.01 => o.dt = dt,
                        _ => return Err(bad(k, format!("expected a time step in s in (0, 0.01], found {v:?}"))),
                    }
                }
                "seed" => match v.as_integer() {
                    Some(s) if s >= 0 => o.pso.seed = s as u64,
                    _ => return Err(bad(k, format!("expected a non-negative integer, found {v:?}"))),
                },
                other => {
                    return Err(bad(
                        other,
                        "unknown option; expected subintervals, dt or seed".into(),
                    ))
                }
            }
        }
        Ok(o)
    }
}

/// What was predicted for one sensor in one run.
#[derive(Clone, Debug)]
pub struct SensorPrediction {
    pub sensor_id: String,
    pub quantity: String,
    /// Bounds at the measured sample times inside the crossing, baseline offset added.
    pub bounds: BoundsSeries,
    /// Peak bounds, baseline offset added (SI).
    pub peak_lower: f64,
    pub peak_upper: f64,
    pub peak_midpoint: f64,
    /// +1: the peak is a maximum; −1: a minimum.
    pub peak_sign: f64,
    /// Pre-crossing mean (SI), the measurement's zero.
    pub baseline_offset: f64,
    pub pre_samples: usize,
    /// Post-crossing mean − pre-crossing mean (SI), when both segments have samples.
    pub drift: Option<f64>,
}

/// What was predicted for one run.
#[derive(Clone, Debug)]
pub struct RunPrediction {
    pub run_id: String,
    /// Front axle at the first support (ns since the Unix epoch).
    pub entry_ns: u64,
    /// `recorded` or `cross-correlation`.
    pub alignment: String,
    /// Mean Pearson correlation of midpoint and measurement at the chosen alignment.
    pub correlation: f64,
    /// Crossing window covered by the bounds (ns).
    pub window_ns: (u64, u64),
    /// Time the last axle leaves the bridge (ns).
    pub exit_ns: u64,
    pub solves: usize,
    pub sensors: Vec<SensorPrediction>,
    /// Notes for the report (filled NaNs in the profile, sensors without data…).
    pub notes: Vec<String>,
}

/// Result of [`predict`].
#[derive(Clone, Debug)]
pub struct PredictReport {
    pub output: PathBuf,
    pub method: String,
    pub parameters: Vec<(String, f64, f64, f64)>,
    pub runs: Vec<RunPrediction>,
}

/// Name of the metadata record of a run's prediction.
pub fn run_record_name(run_id: &str) -> String {
    format!("predict.{run_id}")
}

fn glob(pattern: &str, name: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == name,
        Some((a, b)) => name.len() >= a.len() + b.len() && name.starts_with(a) && name.ends_with(b),
    }
}

/// The manifest's `[[interval]]` entries as a parameter file (wildcards expanded).
pub fn param_file(m: &Manifest, bspec: &BridgeSpec, vspec: &VehicleSpec) -> ParamFile {
    let valid = ParametricModel::valid_names(bspec, vspec);
    let parameters = m
        .intervals
        .iter()
        .map(|iv| {
            let targets = if iv.name.contains('*') {
                let t: Vec<String> = valid
                    .iter()
                    .filter(|n| glob(&iv.name, n))
                    .cloned()
                    .collect();
                if t.len() > 1 {
                    t
                } else {
                    vec![]
                }
            } else {
                vec![]
            };
            ParamSpec {
                name: iv.name.clone(),
                targets,
                label: None,
                midpoint: iv.midpoint,
                eta: iv.eta,
                lower: iv.lower,
                upper: iv.upper,
            }
        })
        .collect();
    ParamFile {
        eta: None,
        parameters,
    }
}

/// The spec mirrored for a crossing in −x: spans reversed, diaphragm fractions mirrored.
/// Girders are placed symmetrically by the grillage generator, so y → W − y only renumbers.
fn mirrored(spec: &BridgeSpec) -> BridgeSpec {
    let mut s = spec.clone();
    s.span_lengths.reverse();
    if let Some(d) = s.diaphragms.as_mut() {
        if let Stations::Fractions(f) = &mut d.stations {
            for v in f.iter_mut() {
                *v = 1.0 - *v;
            }
            f.reverse();
        }
    }
    for l in s.lanes.iter_mut() {
        l.center = s.deck_width - l.center;
    }
    s
}

/// Linear interpolation of `y` sampled at t0 + i·dt.
fn interp(y: &[f64], dt: f64, t: f64) -> f64 {
    if y.is_empty() {
        return f64::NAN;
    }
    let u = t / dt;
    if u <= 0.0 {
        return y[0];
    }
    let last = (y.len() - 1) as f64;
    if u >= last {
        return y[y.len() - 1];
    }
    let i = u.floor() as usize;
    let f = u - i as f64;
    y[i] + f * (y[i + 1] - y[i])
}

fn mean_of(s: &SensorSeries, r: std::ops::Range<usize>) -> Option<(f64, usize)> {
    let mut sum = 0.0;
    let mut n = 0usize;
    for i in r {
        if s.flags[i] & flags::INVALID == 0 && s.value[i].is_finite() {
            sum += s.value[i];
            n += 1;
        }
    }
    (n > 0).then(|| (sum / n as f64, n))
}

/// Builds the analysis road for a run: the tracks near the wheel paths, in the vehicle's
/// frame, on one grid; checks that it covers `[need_from, need_to]` (vehicle frame).
#[allow(clippy::too_many_arguments)]
fn run_road(
    profile: &crate::campaign::RoadProfile,
    file: &str,
    run: &RunRecord,
    decreasing: bool,
    bridge_len: f64,
    half_width: f64,
    need: (f64, f64),
    lengths: (f64, f64, f64),
    notes: &mut Vec<String>,
) -> Result<ModelRoad, PredictError> {
    let near: Vec<&crate::campaign::ProfileTrack> = profile
        .tracks
        .iter()
        .filter(|t| (t.y - run.lane_y).abs() <= half_width + 1.0 && t.x.len() >= 2)
        .collect();
    if near.is_empty() {
        let nearest = profile
            .nearest_track(run.lane_y)
            .map(|t| format!("the nearest track is \"{}\" at y = {:.2} m", t.name, t.y))
            .unwrap_or_else(|| "the file holds no road-profile track".into());
        return Err(PredictError::Profile {
            file: file.to_string(),
            message: format!(
                "run \"{}\": no road-profile track within {:.2} m of the lane centre y = {:.2} m ({nearest})",
                run.id,
                half_width + 1.0,
                run.lane_y
            ),
        });
    }
    // Tracks in the vehicle frame: x' = x or L − x, offset relative to the lane, +y left.
    // (name, source file, lateral offset, x in the vehicle frame, elevation)
    type VehicleFrameTrack = (String, String, f64, Vec<f64>, Vec<f64>);
    let mut tracks: Vec<VehicleFrameTrack> = Vec::new();
    for t in &near {
        let (mut xs, mut es): (Vec<f64>, Vec<f64>) = (t.x.clone(), t.elevation.clone());
        let off = if decreasing {
            xs = xs.iter().rev().map(|x| bridge_len - x).collect();
            es.reverse();
            run.lane_y - t.y
        } else {
            t.y - run.lane_y
        };
        // Fill NaN samples by linear interpolation between valid neighbours.
        let valid: Vec<usize> = (0..es.len()).filter(|&i| es[i].is_finite()).collect();
        if valid.len() < 2 {
            return Err(PredictError::Profile {
                file: t.source.clone(),
                message: format!("track \"{}\" has fewer than two valid samples", t.name),
            });
        }
        let filled = es.len() - valid.len();
        if filled > 0 {
            notes.push(format!(
                "{}: track \"{}\": {filled} missing elevation samples filled by linear interpolation",
                t.source, t.name
            ));
            let mut k = 0;
            for i in 0..es.len() {
                if es[i].is_finite() {
                    continue;
                }
                while k + 1 < valid.len() && valid[k + 1] < i {
                    k += 1;
                }
                let (a, b) = if valid[k] > i {
                    (valid[k], valid[k])
                } else if k + 1 < valid.len() {
                    (valid[k], valid[k + 1])
                } else {
                    (valid[k], valid[k])
                };
                es[i] = if a == b {
                    es[a]
                } else {
                    es[a] + (es[b] - es[a]) * (xs[i] - xs[a]) / (xs[b] - xs[a])
                };
            }
        }
        tracks.push((t.name.clone(), t.source.clone(), off, xs, es));
    }
    // Coverage of every track.
    let (approach, bridge, vehicle) = lengths;
    for (name, source, _, xs, _) in &tracks {
        let (lo, hi) = (xs[0], xs[xs.len() - 1]);
        if lo > need.0 + 1e-6 || hi < need.1 - 1e-6 {
            let (blo, bhi) = if decreasing {
                (bridge_len - hi, bridge_len - lo)
            } else {
                (lo, hi)
            };
            return Err(PredictError::Profile {
                file: source.clone(),
                message: format!(
                    "track \"{name}\" covers bridge x = {blo:.2} to {bhi:.2} m ({:.2} m), but run \"{}\" needs {:.2} m: approach {approach:.2} m + bridge {bridge:.2} m + vehicle {vehicle:.2} m (x = {:.2} to {:.2} m along its travel)",
                    bhi - blo,
                    run.id,
                    need.1 - need.0,
                    need.0,
                    need.1
                ),
            });
        }
    }
    let dx = tracks
        .iter()
        .map(|t| (t.3[t.3.len() - 1] - t.3[0]) / (t.3.len() - 1) as f64)
        .fold(f64::INFINITY, f64::min)
        .max(0.005);
    // On the first track's grid, so its samples are used as they are.
    let g0 = tracks[0].3[0];
    let x0 = g0 + ((need.0 - dx - g0) / dx).floor() * dx;
    let x1 = need.1 + dx;
    let n = ((x1 - x0) / dx).ceil() as usize + 1;
    // Remove the common mean level (the profile's datum is arbitrary).
    let mut out: Vec<Track> = Vec::new();
    for (name, _, off, xs, es) in &tracks {
        if out.iter().any(|t| (t.lateral_offset - off).abs() < 1e-6) {
            continue;
        }
        let elevation: Vec<f64> = (0..n)
            .map(|i| {
                let x = x0 + i as f64 * dx;
                let k = xs.partition_point(|v| *v <= x);
                if k == 0 {
                    es[0]
                } else if k >= xs.len() {
                    es[es.len() - 1]
                } else {
                    let f = (x - xs[k - 1]) / (xs[k] - xs[k - 1]);
                    es[k - 1] + f * (es[k] - es[k - 1])
                }
            })
            .collect();
        out.push(Track {
            name: name.clone(),
            lateral_offset: *off,
            elevation,
        });
    }
    let mean = out.iter().flat_map(|t| t.elevation.iter()).sum::<f64>()
        / out.iter().map(|t| t.elevation.len()).sum::<usize>() as f64;
    for t in &mut out {
        for e in &mut t.elevation {
            *e -= mean;
        }
    }
    ModelRoad::new(x0, dx, out).map_err(|e| PredictError::Profile {
        file: file.to_string(),
        message: format!("run \"{}\": {e}", run.id),
    })
}

/// Predicts the bounds of every run of the campaign in `input` and writes `output`
/// (temporary file renamed into place; `output` must not be `input`). `progress` receives
/// one line per step.
pub fn predict(
    input: &Path,
    output: &Path,
    progress: &mut dyn FnMut(&str),
) -> Result<PredictReport, PredictError> {
    let shown = input.display().to_string();
    // Refuse early, before any work, to overwrite the input.
    let writer_check = CampaignWriter::create(output, &[input.to_path_buf()]);
    drop(writer_check?);
    let (reader, _) = CampaignReader::open_verified(input)?;
    let m = reader.manifest().clone();
    let manifest_file = format!("{shown} (attachment campaign.toml)");
    let opts = PredictOptions::from_manifest(&m, &manifest_file)?;
    // Models.
    let (bname, bbytes) = reader.bridge_model()?;
    let (vname, vbytes) = reader.vehicle_model()?;
    let btext = String::from_utf8_lossy(&bbytes).into_owned();
    let vtext = String::from_utf8_lossy(&vbytes).into_owned();
    let bspec: BridgeSpec = toml::from_str(&btext).map_err(|e| PredictError::Model {
        file: bname.clone(),
        message: describe_toml_error(&btext, &e),
    })?;
    let vspec: VehicleSpec = toml::from_str(&vtext).map_err(|e| PredictError::Model {
        file: vname.clone(),
        message: describe_toml_error(&vtext, &e),
    })?;
    if m.intervals.is_empty() {
        return Err(PredictError::Manifest {
            file: manifest_file,
            field: "interval".into(),
            message: "no [[interval]] parameters: nothing to bound".into(),
        });
    }
    let pfile = param_file(&m, &bspec, &vspec);
    let bridge0 =
        Bridge::from_spec(bspec.clone(), Path::new(&bname)).map_err(|e| PredictError::Model {
            file: bname.clone(),
            message: e.to_string(),
        })?;
    let bridge_len = bridge0.length();
    let deck_width = bridge0.deck_width;
    let n_spans = bridge0.spans.len();
    let n_girders = bridge0.spans.first().map(|s| s.girders.len()).unwrap_or(0);
    let manifest_text = reader.manifest_text().to_string();
    let param_err = |e: ParamError| {
        // Name the [[interval]] entry (and its line in the manifest) the error is about.
        let idx = match &e {
            ParamError::Param { name, .. } => m
                .intervals
                .iter()
                .position(|iv| &iv.name == name || (iv.name.contains('*') && glob(&iv.name, name))),
            _ => None,
        };
        let field = match idx {
            Some(i) => format!("interval[{i}].name"),
            None => "interval".into(),
        };
        let line = crate::campaign::manifest::locate_line(&manifest_text, &field);
        PredictError::Manifest {
            file: match line {
                Some(l) => format!("{manifest_file}: line {l}"),
                None => manifest_file.clone(),
            },
            field,
            message: e.to_string(),
        }
    };
    // Sensor locations in the bridge's own frame (validated once).
    let mut sensor_loc: Vec<(ResponseKind, usize, usize, f64)> = Vec::new();
    for (i, s) in m.sensors.iter().enumerate() {
        let field = format!("sensor[{i}] (\"{}\")", s.id);
        let bad = |msg: String| PredictError::Manifest {
            file: manifest_file.clone(),
            field: field.clone(),
            message: msg,
        };
        let span = bridge0
            .spans
            .iter()
            .find(|sp| sp.number == s.span as usize)
            .ok_or_else(|| {
                bad(format!(
                    "span {} does not exist in {bname} ({n_spans} spans)",
                    s.span
                ))
            })?;
        if s.girder == 0 || s.girder as usize > n_girders {
            return Err(bad(format!(
                "girder {} does not exist in {bname} ({n_girders} girders)",
                s.girder
            )));
        }
        let f = s.x.0 / span.length;
        if !(0.0..=1.0).contains(&f) {
            return Err(bad(format!(
                "x = {:.3} m lies outside span {} (0 to {:.3} m)",
                s.x.0, s.span, span.length
            )));
        }
        let kind = match s.kind {
            SensorKind::Deflection => ResponseKind::Deflection,
            SensorKind::Strain => {
                if matches!(s.fibre, Some(crate::campaign::Fibre::Top)) {
                    return Err(bad(
                        "top-fibre strain is not predicted (only bottom-fibre)".into()
                    ));
                }
                ResponseKind::Strain
            }
        };
        sensor_loc.push((kind, s.span as usize, s.girder as usize, f));
    }
    let series = reader.all_sensor_series()?;
    let profile = reader.road_profile()?;
    let mut analyses: [Option<Analysis>; 2] = [None, None];
    let mut runs_out = Vec::new();
    let mut method = String::from("iam");
    let mut parameters = Vec::new();
    for run in reader.runs() {
        let run_err = |message: String| PredictError::Run {
            file: shown.clone(),
            run: run.id.clone(),
            message,
        };
        if !(run.speed.is_finite() && run.speed > 0.0) {
            return Err(run_err(format!(
                "field `speed`: expected a positive speed, found {} m/s",
                run.speed
            )));
        }
        if !run.lane_y.is_finite() {
            return Err(run_err(
                "field `lane`: the lane has no lateral position".into(),
            ));
        }
        let decreasing = match run.direction.as_str() {
            "increasing-x" => false,
            "decreasing-x" => true,
            other => {
                return Err(run_err(format!(
                    "field `direction`: unknown direction \"{other}\""
                )))
            }
        };
        let slot = decreasing as usize;
        if analyses[slot].is_none() {
            let spec = if decreasing {
                mirrored(&bspec)
            } else {
                bspec.clone()
            };
            let model = ParametricModel::new(
                Path::new(&bname),
                Path::new(&vname),
                spec,
                vspec.clone(),
                &pfile,
            )
            .map_err(param_err)?;
            let locations = sensor_loc
                .iter()
                .map(|(k, span, girder, f)| {
                    let loc = if decreasing {
                        ResponseLocation {
                            span: n_spans + 1 - span,
                            girder: n_girders + 1 - girder,
                            x_fraction: 1.0 - f,
                        }
                    } else {
                        ResponseLocation {
                            span: *span,
                            girder: *girder,
                            x_fraction: *f,
                        }
                    };
                    (k.clone(), loc)
                })
                .collect();
            let an = Analysis::new(model, locations, ModalOptions::default()).map_err(|e| {
                PredictError::Interval {
                    file: bname.clone(),
                    source: e,
                }
            })?;
            analyses[slot] = Some(an);
        }
        let an = analyses[slot].as_ref().expect("built above");
        if parameters.is_empty() {
            parameters = an
                .model
                .params
                .iter()
                .map(|p| (p.name.clone(), p.midpoint, p.lower(), p.upper()))
                .collect();
        }
        let lane = if decreasing {
            deck_width - run.lane_y
        } else {
            run.lane_y
        };
        let crossing0 =
            crate::dynamics::vbi::Crossing::over(&an.base, &an.vehicle, run.speed, lane, opts.dt);
        let vlen = an.vehicle.length();
        let mut notes = Vec::new();
        let road = run_road(
            &profile,
            &shown,
            run,
            decreasing,
            bridge_len,
            an.vehicle.half_width(),
            (crossing0.x_start - vlen, crossing0.x_end),
            (an.base.bridge.approach_length, bridge_len, vlen),
            &mut notes,
        )?;
        let sc = Scenario {
            speed: run.speed,
            lane_center: lane,
            dt: opts.dt,
            road,
            x_start: None,
            x_end: None,
        };
        progress(&format!(
            "predict: run {}: IAM, {} parameters, {} sensors, {:.1} m/s, lane y = {:.2} m{}",
            run.id,
            an.model.params.len(),
            m.sensors.len(),
            run.speed,
            run.lane_y,
            if decreasing {
                " (decreasing x, mirrored)"
            } else {
                ""
            }
        ));
        let iam = an.iam(&sc).map_err(|e| PredictError::Interval {
            file: shown.clone(),
            source: e,
        })?;
        let mut bounds: BoundsSet = iam_bounds(&iam, &opts.pso);
        let mut solves = iam.solves;
        if let Some(s) = &opts.subintervals {
            let split = crate::interval::reference::parse_subintervals(s, &an.model, &iam)
                .map_err(|msg| PredictError::Manifest {
                    file: manifest_file.clone(),
                    field: "predict.subintervals".into(),
                    message: msg,
                })?;
            let names: Vec<String> = split
                .iter()
                .map(|(i, l)| format!("{}:{l}", an.model.params[*i].name))
                .collect();
            progress(&format!(
                "predict: run {}: subintervals {}",
                run.id,
                names.join(", ")
            ));
            let sub = subinterval_bounds(an, &sc, &split, &opts.pso).map_err(|e| {
                PredictError::Interval {
                    file: shown.clone(),
                    source: e,
                }
            })?;
            solves += sub.solves;
            bounds = sub;
            method = format!("iam+subintervals ({})", names.join(", "));
        }
        // Time base: t_e = time of the front axle at x' = 0.
        let t_e = -crossing0.x_start / run.speed;
        let t_end = *iam.time.last().unwrap_or(&0.0);
        let dt = opts.dt;
        let run_series: Vec<SensorSeries> = series
            .iter()
            .map(|s| s.window(run.start_ns, run.end_ns.saturating_add(1)))
            .collect();
        let (entry_ns, alignment, corr) = match run.entry_time_ns {
            Some(e) => {
                let c = correlation_at(&run_series, &iam, dt, t_e, e as f64);
                (e, "recorded".to_string(), c)
            }
            None => {
                let (e, c) = align(&run_series, &iam, dt, t_e, t_end, run).ok_or_else(|| {
                    run_err("no entry_time recorded and too few measured samples to find it by cross-correlation".into())
                })?;
                (e, "cross-correlation".to_string(), c)
            }
        };
        progress(&format!(
            "predict: run {}: entry at {} ({alignment}, correlation {corr:.3})",
            run.id,
            crate::campaign::time::format_ns(entry_ns, m.utc_offset())
        ));
        let to_ns = |t: f64| (entry_ns as f64 + (t - t_e) * 1e9).max(0.0) as u64;
        let (w0, w1) = (to_ns(0.0), to_ns(t_end));
        let exit_ns = to_ns(t_e + (bridge_len + vlen) / run.speed);
        let mut sensors = Vec::new();
        for (k, s) in run_series.iter().enumerate() {
            let sensor: &Sensor = &m.sensors[k];
            if run.missing_sensors.contains(&sensor.id) || s.is_empty() {
                notes.push(format!("sensor {} recorded nothing in this run", sensor.id));
            }
            let pre = mean_of(s, s.range(run.start_ns, entry_ns));
            let post = mean_of(s, s.range(exit_ns + 1_000_000_000, u64::MAX));
            let offset = pre.map(|p| p.0).unwrap_or(0.0);
            if pre.is_none() && !s.is_empty() {
                notes.push(format!(
                    "sensor {}: no pre-crossing samples; zero baseline assumed",
                    sensor.id
                ));
            }
            let drift = match (pre, post) {
                (Some(a), Some(b)) => Some(b.0 - a.0),
                _ => None,
            };
            let mut b =
                BoundsSeries::new(&sensor.id, sensor.kind.quantity(), sensor.kind.si_unit());
            let r = s.range(w0, w1.saturating_add(1));
            for i in r {
                let t = (s.log_time[i] as f64 - entry_ns as f64) * 1e-9 + t_e;
                b.push(
                    s.log_time[i],
                    interp(&iam.midpoint[k], dt, t) + offset,
                    interp(&bounds.lower[k], dt, t) + offset,
                    interp(&bounds.upper[k], dt, t) + offset,
                );
            }
            let pk = &bounds.peak[k];
            sensors.push(SensorPrediction {
                sensor_id: sensor.id.clone(),
                quantity: sensor.kind.quantity().to_string(),
                bounds: b,
                peak_lower: pk.lower + offset,
                peak_upper: pk.upper + offset,
                peak_midpoint: pk.midpoint + offset,
                peak_sign: pk.sign,
                baseline_offset: offset,
                pre_samples: pre.map(|p| p.1).unwrap_or(0),
                drift,
            });
        }
        runs_out.push(RunPrediction {
            run_id: run.id.clone(),
            entry_ns,
            alignment,
            correlation: corr,
            window_ns: (w0, w1),
            exit_ns,
            solves,
            sensors,
            notes,
        });
    }
    // Write.
    let mut w = CampaignWriter::create(output, &[input.to_path_buf()])?;
    w.copy_from_filtered(&reader, |t| !t.starts_with("/bounds/"))?;
    for (k, sensor) in m.sensors.iter().enumerate() {
        let mut md = BTreeMap::new();
        md.insert("method".into(), method.clone());
        md.insert(
            "baseline".into(),
            "pre-crossing mean of the run added to the bounds".into(),
        );
        for rp in &runs_out {
            let sp = &rp.sensors[k];
            md.insert(
                format!("{}.peak_lower", rp.run_id),
                format!("{:e}", sp.peak_lower),
            );
            md.insert(
                format!("{}.peak_upper", rp.run_id),
                format!("{:e}", sp.peak_upper),
            );
        }
        let ch = w.add_bounds_channel(
            &sensor.id,
            sensor.kind.quantity(),
            sensor.kind.si_unit(),
            md,
        )?;
        let mut all = BoundsSeries::new(&sensor.id, sensor.kind.quantity(), sensor.kind.si_unit());
        for rp in &runs_out {
            let b = &rp.sensors[k].bounds;
            all.log_time.extend_from_slice(&b.log_time);
            all.midpoint.extend_from_slice(&b.midpoint);
            all.lower.extend_from_slice(&b.lower);
            all.upper.extend_from_slice(&b.upper);
        }
        w.write_bounds_series(ch, &all)?;
    }
    let mut md = BTreeMap::new();
    md.insert("method".into(), method.clone());
    md.insert(
        "program".into(),
        format!("bridgebounds {}", env!("CARGO_PKG_VERSION")),
    );
    md.insert("input".into(), shown.clone());
    md.insert("dt_s".into(), format!("{}", opts.dt));
    md.insert(
        "subintervals".into(),
        opts.subintervals.clone().unwrap_or_else(|| "none".into()),
    );
    md.insert("bridge_model".into(), bname.clone());
    md.insert("vehicle_model".into(), vname.clone());
    md.insert(
        "baseline".into(),
        "pre-crossing mean added to the bounds; raw channels unchanged".into(),
    );
    md.insert(
        "runs".into(),
        runs_out
            .iter()
            .map(|r| r.run_id.as_str())
            .collect::<Vec<_>>()
            .join(","),
    );
    for (name, mid, lo, hi) in &parameters {
        md.insert(
            format!("parameter.{name}"),
            format!("midpoint={mid:e} lower={lo:e} upper={hi:e}"),
        );
    }
    w.set_metadata("predict", md);
    for rp in &runs_out {
        let mut md = BTreeMap::new();
        md.insert("entry_ns".into(), rp.entry_ns.to_string());
        md.insert(
            "entry_time".into(),
            crate::campaign::time::format_ns(rp.entry_ns, m.utc_offset()),
        );
        md.insert("alignment".into(), rp.alignment.clone());
        md.insert("correlation".into(), format!("{:.4}", rp.correlation));
        md.insert("window_start_ns".into(), rp.window_ns.0.to_string());
        md.insert("window_end_ns".into(), rp.window_ns.1.to_string());
        md.insert("exit_ns".into(), rp.exit_ns.to_string());
        md.insert("solves".into(), rp.solves.to_string());
        for (i, n) in rp.notes.iter().enumerate() {
            md.insert(format!("note.{i}"), n.clone());
        }
        for sp in &rp.sensors {
            let id = &sp.sensor_id;
            md.insert(format!("{id}.peak_lower"), format!("{:e}", sp.peak_lower));
            md.insert(format!("{id}.peak_upper"), format!("{:e}", sp.peak_upper));
            md.insert(
                format!("{id}.peak_midpoint"),
                format!("{:e}", sp.peak_midpoint),
            );
            md.insert(format!("{id}.peak_sign"), format!("{}", sp.peak_sign));
            md.insert(
                format!("{id}.baseline_offset"),
                format!("{:e}", sp.baseline_offset),
            );
            md.insert(format!("{id}.pre_samples"), sp.pre_samples.to_string());
            if let Some(d) = sp.drift {
                md.insert(format!("{id}.drift"), format!("{d:e}"));
            }
        }
        w.set_metadata(&run_record_name(&rp.run_id), md);
    }
    w.finish()?;
    Ok(PredictReport {
        output: output.to_path_buf(),
        method,
        parameters,
        runs: runs_out,
    })
}

/// Mean Pearson correlation over the sensors of the midpoint prediction placed with the
/// entry at `entry_ns` and the measurement (only channels with ≥ 10 samples in the window).
fn correlation_at(
    series: &[SensorSeries],
    iam: &IamResult,
    dt: f64,
    t_e: f64,
    entry_ns: f64,
) -> f64 {
    let t_end = *iam.time.last().unwrap_or(&0.0);
    let mut total = 0.0;
    let mut count = 0usize;
    for (k, s) in series.iter().enumerate() {
        let w0 = entry_ns - t_e * 1e9;
        let w1 = entry_ns + (t_end - t_e) * 1e9;
        if w1 < 0.0 {
            continue;
        }
        let r = s.range(w0.max(0.0) as u64, w1 as u64);
        let (mut sm, mut sp, mut smm, mut spp, mut smp, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for i in r {
            let v = s.value[i];
            if !v.is_finite() || s.flags[i] & flags::INVALID != 0 {
                continue;
            }
            let t = (s.log_time[i] as f64 - entry_ns) * 1e-9 + t_e;
            let p = interp(&iam.midpoint[k], dt, t);
            sm += v;
            sp += p;
            smm += v * v;
            spp += p * p;
            smp += v * p;
            n += 1.0;
        }
        if n < 10.0 {
            continue;
        }
        let cov = smp - sm * sp / n;
        let vm = smm - sm * sm / n;
        let vp = spp - sp * sp / n;
        if vm > 0.0 && vp > 0.0 {
            total += cov / (vm * vp).sqrt();
            count += 1;
        }
    }
    if count == 0 {
        f64::NAN
    } else {
        total / count as f64
    }
}

/// Finds the entry time by maximising [`correlation_at`] over entries that keep the whole
/// prediction inside the run (10 ms grid, then 0.5 ms around the best).
fn align(
    series: &[SensorSeries],
    iam: &IamResult,
    dt: f64,
    t_e: f64,
    t_end: f64,
    run: &RunRecord,
) -> Option<(u64, f64)> {
    let lo = run.start_ns as f64 + t_e * 1e9;
    let hi = (run.end_ns as f64 - (t_end - t_e) * 1e9).max(lo);
    let search = |a: f64, b: f64, step: f64| -> Option<(f64, f64)> {
        let mut best: Option<(f64, f64)> = None;
        let mut e = a;
        while e <= b + 0.5 * step {
            let c = correlation_at(series, iam, dt, t_e, e);
            if c.is_finite() && best.is_none_or(|(_, bc)| c > bc) {
                best = Some((e, c));
            }
            e += step;
        }
        best
    };
    let (e, _) = search(lo, hi, 10e6)?;
    let (e, c) = search((e - 10e6).max(lo), (e + 10e6).min(hi), 0.5e6)?;
    // Reported to 0.1 ms: finer is below the sample interval and only noise.
    Some(((e / 1e5).round() as u64 * 100_000, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glob_matches_one_wildcard() {
        assert!(glob("vehicle.*.tyre.k", "vehicle.front.tyre.k"));
        assert!(glob("vehicle.*.tyre.k", "vehicle.rear.tyre.k"));
        assert!(!glob("vehicle.*.tyre.k", "vehicle.rear.tyre.c"));
        assert!(glob("girder.E", "girder.E"));
        assert!(!glob("girder.E", "girder.Iy"));
    }

    #[test]
    fn interpolation_clamps_at_the_ends() {
        let y = [0.0, 1.0, 4.0];
        assert_eq!(interp(&y, 0.5, -1.0), 0.0);
        assert_eq!(interp(&y, 0.5, 0.25), 0.5);
        assert_eq!(interp(&y, 0.5, 0.75), 2.5);
        assert_eq!(interp(&y, 0.5, 9.0), 4.0);
    }

    #[test]
    fn mirrored_spec_reverses_spans_and_stations() {
        let text = r#"
name = "t"
span_lengths = [10.0, 12.0]
girders = 3
girder_spacing = 2.0
elements_per_girder = 10
deck_width = 7.0
lanes = [{ name = "a", center = 2.0 }]
[girder]
E = 3e10
A = 0.3
Iy = 0.04
Iz = 0.005
J = 0.006
mass_per_length = 800.0
depth = 1.0
neutral_axis_height = 0.5
[diaphragms]
stations = [0.0, 0.3, 1.0]
"#;
        let spec: BridgeSpec = toml::from_str(text).unwrap();
        let m = mirrored(&spec);
        assert_eq!(m.span_lengths, vec![12.0, 10.0]);
        assert_eq!(m.lanes[0].center, 5.0);
        match &m.diaphragms.as_ref().unwrap().stations {
            Stations::Fractions(f) => assert_eq!(f, &vec![0.0, 0.7, 1.0]),
            _ => panic!("fractions expected"),
        }
    }

    #[test]
    fn predict_options_are_validated() {
        let base = include_str!("../../recordings/cypress-bayou/campaign.toml");
        let m = Manifest::from_toml_str(base, "campaign.toml").unwrap();
        let o = PredictOptions::from_manifest(&m, "campaign.toml").unwrap();
        assert_eq!(o.subintervals.as_deref(), Some("auto:2:2"));
        let bad = base.replace("subintervals = \"auto:2:2\"", "subintervals = 0");
        let m = Manifest::from_toml_str(&bad, "campaign.toml").unwrap();
        let e = PredictOptions::from_manifest(&m, "campaign.toml").unwrap_err();
        assert!(e.to_string().contains("predict.subintervals"), "{e}");
        let bad = base.replace("subintervals = \"auto:2:2\"", "colour = 1");
        let m = Manifest::from_toml_str(&bad, "campaign.toml").unwrap();
        let e = PredictOptions::from_manifest(&m, "campaign.toml").unwrap_err();
        assert!(e.to_string().contains("predict.colour"), "{e}");
    }
}
