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
//! **Set up once, run per run.** [`Predictor::new`] does what does not depend on a run (the
//! models parsed, parameters and sensor locations validated, the model of each direction of
//! travel assembled with its modes); [`Predictor::run`] predicts one run. [`predict`] runs
//! every run of a file through it, `watch` each run as it is recorded: one code path.
//!
//! This module knows the store's API and the interval method's API; it does not know MCAP
//! records or raw file formats, and it computes no physics itself.

mod evidence;
mod motion;

pub use motion::{midpoint_motions, DeckMotion};

use crate::campaign::{Direction, Manifest, Sensor, SensorKind, SensorSeries};
use crate::dynamics::system::{ModalOptions, ResponseKind, ResponseLocation};
use crate::interval::fit;
use crate::interval::params::{ParamError, ParamFile, ParamSpec, ParametricModel};
use crate::interval::pso::PsoOptions;
use crate::interval::reference::{iam_bounds, subinterval_bounds, BoundsSet};
use crate::interval::refine::{self, RefineOptions};
use crate::interval::{Analysis, IamResult, IntervalError, Scenario};
use crate::model::bridge::{describe_toml_error, Bridge, BridgeSpec, Stations};
use crate::model::road::{
    parse_flat, synthesize, Band, CrossingRoadOptions, IsoClass, RoadProfile as ModelRoad,
    RoughnessPsd, Track, TyreFilter,
};
use crate::model::vehicle::VehicleSpec;
use crate::progress::Progress;
use crate::store::records::{
    prediction_record_name, to_metadata, AlignmentRecord, AlignmentSource, CampaignFitRecord,
    FitRecord, PredictionRecord, SensorPredictionRecord, CAMPAIGN_RECORD,
};
use crate::store::{BoundsSeries, CampaignReader, CampaignWriter, RunRecord, StoreError};
use rayon::prelude::*;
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

/// How the bounds are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoundsMethod {
    /// The expansion refined with full solves (the default).
    Refined,
    /// The first-order expansion alone (optionally with subintervals).
    Iam,
}

/// Options of the predict stage (from the manifest's `[predict]` and `[check]` tables).
#[derive(Clone, Debug)]
pub struct PredictOptions {
    /// Time step of the crossing (s).
    pub dt: f64,
    /// The time step the manifest sets (`None`: derived from the retained modes).
    pub dt_set: Option<f64>,
    /// Subinterval request as written in the manifest (method `iam`).
    pub subintervals: Option<String>,
    pub pso: PsoOptions,
    pub method: BoundsMethod,
    pub refine: RefineOptions,
    /// Declared model error, a fraction of each channel's predicted peak (`[check]
    /// model_error`, default 5 %).
    pub model_error: f64,
    /// The road of the crossings (`road`, `road_seed`).
    pub road: RoadChoice,
    /// How a measured profile is prepared (`tyre_filter`, `lead_in`, `lead_out`).
    pub road_prep: CrossingRoadOptions,
}

/// The road of a campaign's crossings (`[predict] road`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RoadChoice {
    /// The measured profile of `[[road_profile]]` (`road = "profile"`, the default when the
    /// campaign has one).
    Measured,
    /// A smooth road (`road = "smooth"`).
    Smooth,
    /// An ISO 8608 class synthesised with a seed (`road = "iso:B"`, `road_seed`, default 1):
    /// the bounds hold for that sample of roughness only.
    Iso { class: IsoClass, seed: u64 },
}

impl RoadChoice {
    /// `profile`, `smooth` or `iso:<class A–H>`.
    fn parse(v: &str, seed: u64) -> Option<RoadChoice> {
        match v.trim() {
            "profile" => Some(RoadChoice::Measured),
            "smooth" => Some(RoadChoice::Smooth),
            other => other
                .strip_prefix("iso:")
                .and_then(|c| c.trim().parse::<IsoClass>().ok())
                .map(|class| RoadChoice::Iso { class, seed }),
        }
    }

    /// The road as the reports state it.
    pub fn describe(&self) -> String {
        match self {
            RoadChoice::Measured => "the measured profile ([[road_profile]])".into(),
            RoadChoice::Smooth => "smooth (no roughness; [predict] road = \"smooth\")".into(),
            RoadChoice::Iso { class, seed } => format!(
                "ISO 8608 class {class} synthesised with road_seed = {seed} ([predict] road = \"iso:{class}\"): the bounds hold for this sample of roughness only"
            ),
        }
    }
}

impl Default for PredictOptions {
    fn default() -> Self {
        PredictOptions {
            dt: 1e-3,
            dt_set: None,
            subintervals: None,
            pso: PsoOptions::default(),
            method: BoundsMethod::Refined,
            refine: RefineOptions::default(),
            model_error: 0.05,
            road: RoadChoice::Measured,
            road_prep: CrossingRoadOptions::default(),
        }
    }
}

/// Reads a fraction written as `"5 %"`, `"5%"` or a number (a fraction, e.g. 0.05).
pub fn parse_fraction(v: &toml::Value) -> Option<f64> {
    let f = match v {
        toml::Value::String(s) => {
            let t = s.trim();
            match t.strip_suffix('%') {
                Some(p) => p.trim().parse::<f64>().ok().map(|x| x / 100.0),
                None => t.parse::<f64>().ok(),
            }
        }
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }?;
    (f.is_finite() && (0.0..1.0).contains(&f)).then_some(f)
}

impl PredictOptions {
    /// Reads `[predict]`: `subintervals` (string or integer), `dt` (s), `seed`.
    pub fn from_manifest(m: &Manifest, file: &str) -> Result<PredictOptions, PredictError> {
        let mut o = PredictOptions::default();
        if let Some(c) = &m.check {
            if let Some(v) = c.get("model_error") {
                o.model_error = parse_fraction(v).ok_or_else(|| PredictError::Manifest {
                    file: file.to_string(),
                    field: "check.model_error".into(),
                    message: format!("expected a fraction of the predicted peak such as \"5 %\" (0 to 100 %), found {v:?}"),
                })?;
            }
        }
        let Some(t) = &m.predict else {
            o.road = road_choice(m, &toml::Table::new(), file)?;
            return Ok(o);
        };
        for (k, v) in t {
            o.set_option(k, v, file)?;
        }
        o.road = road_choice(m, t, file)?;
        Ok(o)
    }

    /// One `[predict]` option (`road` and `road_seed` are read together by `road_choice`).
    fn set_option(&mut self, k: &str, v: &toml::Value, file: &str) -> Result<(), PredictError> {
        let bad = |field: &str, message: String| PredictError::Manifest {
            file: file.to_string(),
            field: format!("predict.{field}"),
            message,
        };
        let o = self;
        match k {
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
                        Some(dt) if dt > 0.0 && dt <= 0.01 => o.dt_set = Some(dt),
                        None if v.as_str() == Some("auto") => o.dt_set = None,
                        _ => return Err(bad(k, format!("expected a time step in s in (0, 0.01] or \"auto\", found {v:?}"))),
                    }
                }
                "road" | "road_seed" => {} // read below, together
                "tyre_filter" => {
                    o.road_prep.tyre_filter = v.as_str().and_then(TyreFilter::parse).ok_or_else(|| {
                        bad(k, format!("expected \"auto\", \"off\" or a base length of at most 5 m such as \"250mm\", found {v:?}"))
                    })?
                }
                "lead_in" | "lead_out" => {
                    let flat = v.as_str().and_then(parse_flat).ok_or_else(|| {
                        bad(k, format!("expected \"flat\" or \"flat:LEN\" (LEN in m), found {v:?}"))
                    })?;
                    if k == "lead_in" {
                        o.road_prep.lead_in = Some(flat);
                    } else {
                        o.road_prep.lead_out = Some(flat);
                    }
                }
                "method" => {
                    o.method = match v.as_str() {
                        Some("refined") => BoundsMethod::Refined,
                        Some("iam") => BoundsMethod::Iam,
                        _ => return Err(bad(k, format!("expected \"refined\" or \"iam\", found {v:?}"))),
                    }
                }
                "refine_tolerance" => match parse_fraction(v) {
                    Some(f) if f > 0.0 => o.refine.tolerance = f,
                    _ => return Err(bad(k, format!("expected a fraction of the peak such as \"2 %\", found {v:?}"))),
                },
                "max_solves" => match v.as_integer() {
                    Some(n) if (10..=100_000).contains(&n) => o.refine.max_solves = n as usize,
                    _ => return Err(bad(k, format!("expected an integer in [10, 100000], found {v:?}"))),
                },
                "seed" => match v.as_integer() {
                    Some(s) if s >= 0 => o.pso.seed = s as u64,
                    _ => return Err(bad(k, format!("expected a non-negative integer, found {v:?}"))),
                },
                other => {
                    return Err(bad(
                        other,
                        "unknown option; expected method, subintervals, refine_tolerance, max_solves, dt, seed, road, road_seed, tyre_filter, lead_in or lead_out".into(),
                    ))
                }
            }
        Ok(())
    }
}

/// What was predicted for one run: the typed record and the bounds on the sensors' times.
#[derive(Clone, Debug)]
pub struct RunPrediction {
    pub record: PredictionRecord,
    /// Per sensor (manifest order), baseline added.
    pub bounds: Vec<BoundsSeries>,
}

/// Result of [`predict`].
#[derive(Clone, Debug)]
pub struct PredictReport {
    pub output: PathBuf,
    pub method: String,
    pub parameters: Vec<(String, f64, f64, f64)>,
    pub runs: Vec<RunPrediction>,
    pub campaign_fit: Option<CampaignFitRecord>,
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

/// The parametric model of one direction of travel (`decreasing`: in −x, the bridge
/// mirrored) from the named bridge and vehicle specs: what [`Predictor::prepare_direction`]
/// and the replay's motion both solve.
fn direction_model(
    (bridge_file, bridge): (&str, &BridgeSpec),
    (vehicle_file, vehicle): (&str, &VehicleSpec),
    pfile: &ParamFile,
    decreasing: bool,
) -> Result<ParametricModel, ParamError> {
    let spec = if decreasing {
        mirrored(bridge)
    } else {
        bridge.clone()
    };
    ParametricModel::new(
        Path::new(bridge_file),
        Path::new(vehicle_file),
        spec,
        vehicle.clone(),
        pfile,
    )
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

/// The road of `[predict]` (`t`): `road` and `road_seed`; without `road`, the measured
/// profile, which the campaign must then have.
fn road_choice(m: &Manifest, t: &toml::Table, file: &str) -> Result<RoadChoice, PredictError> {
    let bad = |field: &str, message: String| PredictError::Manifest {
        file: file.to_string(),
        field: format!("predict.{field}"),
        message,
    };
    let seed = match t.get("road_seed") {
        None => 1,
        Some(v) => match v.as_integer() {
            Some(s) if s >= 0 => s as u64,
            _ => {
                return Err(bad(
                    "road_seed",
                    format!("expected a non-negative integer, found {v:?}"),
                ))
            }
        },
    };
    let choice = match t.get("road") {
        None => RoadChoice::Measured,
        Some(v) => v.as_str().and_then(|s| RoadChoice::parse(s, seed)).ok_or_else(|| {
            bad("road", format!("expected \"profile\", \"smooth\" or an ISO 8608 class \"iso:A\" … \"iso:H\", found {v:?}"))
        })?,
    };
    if t.contains_key("road_seed") && !matches!(choice, RoadChoice::Iso { .. }) {
        return Err(bad(
            "road_seed",
            "a seed is for a synthesised road (road = \"iso:<class>\")".into(),
        ));
    }
    if choice == RoadChoice::Measured && m.road_profiles.is_empty() {
        return Err(bad(
            "road",
            "the campaign has no [[road_profile]]: give road = \"smooth\", or an ISO 8608 class such as road = \"iso:B\" with road_seed = 1 (the bounds then hold for that sample of roughness only)".into(),
        ));
    }
    Ok(choice)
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

/// Sample spacing of a synthesised ISO 8608 road (m): what `road synth` writes, a tenth of
/// the tyre base.
const ISO_ROAD_DX_M: f64 = 0.025;
/// Finest grid a measured profile is put on before the tyre filter (m).
const FINEST_PROFILE_DX_M: f64 = 1e-3;

/// What a run's crossing needs of its road, in the vehicle's frame (m): x from `from` to
/// `to`, then `flat_after` of free vibration; for messages the lengths that make it up.
struct RoadNeed {
    from: f64,
    to: f64,
    flat_after: f64,
    approach: f64,
    bridge: f64,
    vehicle: f64,
}

/// The road of a run's crossing in the vehicle's frame: the one `[predict] road` chooses
/// (measured, smooth or a synthesised ISO class), stated in `notes`.
fn run_road(
    ctx: &RunContext,
    an: &Analysis,
    run: &RunRecord,
    decreasing: bool,
    profile: &crate::campaign::RoadProfile,
    need: &RoadNeed,
    notes: &mut Vec<String>,
) -> Result<ModelRoad, PredictError> {
    let (x0, x1) = (need.from - 1.0, need.to + need.flat_after + 1.0);
    let road_err = |e: crate::model::road::RoadError| PredictError::Profile {
        file: ctx.shown.to_string(),
        message: format!("run \"{}\": {e}", run.id),
    };
    match ctx.opts.road {
        RoadChoice::Smooth => Ok(ModelRoad::flat(x0, x1 - x0, 0.05)),
        RoadChoice::Iso { class, seed } => {
            let mut offsets: Vec<f64> = an.vehicle.contacts.iter().map(|c| c.y).collect();
            offsets.sort_by(f64::total_cmp);
            offsets.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
            if offsets.is_empty() {
                offsets.push(0.0);
            }
            let psd = RoughnessPsd::Iso8608 { class };
            synthesize(
                &psd,
                Band::default(),
                x0,
                x1 - x0,
                ISO_ROAD_DX_M,
                &offsets,
                seed,
            )
            .map_err(road_err)
        }
        RoadChoice::Measured => {
            let tracks = vehicle_frame_tracks(
                ctx,
                run,
                decreasing,
                profile,
                an.vehicle.half_width(),
                notes,
            )?;
            let road = grid_road(&tracks, need).map_err(road_err)?;
            let road = road.for_crossing(
                &ctx.opts.road_prep,
                need.from,
                need.to,
                "[predict] tyre_filter = \"off\"",
                notes,
            );
            let mut sources: Vec<&str> = tracks.iter().map(|t| t.1.as_str()).collect();
            sources.dedup();
            check_road_covers(
                &sources.join(", "),
                run,
                ctx.bridge_len,
                decreasing,
                &road,
                need,
            )?;
            Ok(road)
        }
    }
}

/// One measured track in the vehicle frame: (name, source file, lateral offset relative to
/// the lane, +y left; x along the travel; elevation).
type VehicleFrameTrack = (String, String, f64, Vec<f64>, Vec<f64>);

/// The measured tracks near the run's wheel paths (within the vehicle's half width + 1 m
/// of the lane centre) in the vehicle frame (x' = x or L − x), missing samples filled by
/// linear interpolation (said in `notes`).
fn vehicle_frame_tracks(
    ctx: &RunContext,
    run: &RunRecord,
    decreasing: bool,
    profile: &crate::campaign::RoadProfile,
    half_width: f64,
    notes: &mut Vec<String>,
) -> Result<Vec<VehicleFrameTrack>, PredictError> {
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
            file: ctx.shown.to_string(),
            message: format!(
                "run \"{}\": no road-profile track within {:.2} m of the lane centre y = {:.2} m ({nearest}); [predict] road = \"smooth\" or \"iso:<class>\" predicts without it",
                run.id,
                half_width + 1.0,
                run.lane_y
            ),
        });
    }
    let mut tracks = Vec::new();
    for t in &near {
        let (mut xs, mut es): (Vec<f64>, Vec<f64>) = (t.x.clone(), t.elevation.clone());
        let off = if decreasing {
            xs = xs.iter().rev().map(|x| ctx.bridge_len - x).collect();
            es.reverse();
            run.lane_y - t.y
        } else {
            t.y - run.lane_y
        };
        let filled = fill_missing(&xs, &mut es).ok_or_else(|| PredictError::Profile {
            file: t.source.clone(),
            message: format!("track \"{}\" has fewer than two valid samples", t.name),
        })?;
        if filled > 0 {
            notes.push(format!(
                "{}: track \"{}\": {filled} missing elevation samples filled by linear interpolation",
                t.source, t.name
            ));
        }
        tracks.push((t.name.clone(), t.source.clone(), off, xs, es));
    }
    Ok(tracks)
}

/// Fills NaN elevations by linear interpolation between valid neighbours (held at the
/// ends); the number filled, or `None` with fewer than two valid samples.
fn fill_missing(xs: &[f64], es: &mut [f64]) -> Option<usize> {
    let valid: Vec<usize> = (0..es.len()).filter(|&i| es[i].is_finite()).collect();
    if valid.len() < 2 {
        return None;
    }
    let mut k = 0;
    for i in 0..es.len() {
        if es[i].is_finite() {
            continue;
        }
        while k + 1 < valid.len() && valid[k + 1] < i {
            k += 1;
        }
        let (a, b) = if valid[k] > i || k + 1 >= valid.len() {
            (valid[k], valid[k])
        } else {
            (valid[k], valid[k + 1])
        };
        es[i] = if a == b {
            es[a]
        } else {
            es[a] + (es[b] - es[a]) * (xs[i] - xs[a]) / (xs[b] - xs[a])
        };
    }
    Some(es.len() - valid.len())
}

/// The tracks on one grid (the first track's, at its finest spacing but not below 1 mm),
/// over what the tracks hold in common of the crossing's extent, less their common mean (a
/// profile's datum is arbitrary).
fn grid_road(
    tracks: &[VehicleFrameTrack],
    need: &RoadNeed,
) -> Result<ModelRoad, crate::model::road::RoadError> {
    let dx = tracks
        .iter()
        .map(|t| (t.3[t.3.len() - 1] - t.3[0]) / (t.3.len() - 1) as f64)
        .fold(f64::INFINITY, f64::min)
        .max(FINEST_PROFILE_DX_M);
    let lo = tracks
        .iter()
        .map(|t| t.3[0])
        .fold(f64::NEG_INFINITY, f64::max);
    let hi = tracks
        .iter()
        .map(|t| t.3[t.3.len() - 1])
        .fold(f64::INFINITY, f64::min);
    // On the first track's grid, so its samples are used as they are.
    let g0 = tracks[0].3[0];
    let from = (need.from - dx).max(lo);
    let to = (need.to + dx + need.flat_after).min(hi).max(from + dx);
    let x0 = g0 + ((from - g0) / dx - 1e-9).ceil() * dx;
    let n = (((to - x0) / dx + 1e-9).floor() as usize + 1).max(2);
    let mut out: Vec<Track> = Vec::new();
    for (name, _, off, xs, es) in tracks {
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
    let count = out.iter().map(|t| t.elevation.len()).sum::<usize>().max(1);
    let mean = out.iter().flat_map(|t| t.elevation.iter()).sum::<f64>() / count as f64;
    for t in &mut out {
        for e in &mut t.elevation {
            *e -= mean;
        }
    }
    ModelRoad::new(x0, dx, out)
}

/// Refuses a measured road that does not cover the crossing, naming the `[predict]` keys
/// that fix it.
fn check_road_covers(
    sources: &str,
    run: &RunRecord,
    bridge_len: f64,
    decreasing: bool,
    road: &ModelRoad,
    need: &RoadNeed,
) -> Result<(), PredictError> {
    let (short_start, short_end) = road.falls_short(need.from, need.to);
    if !(short_start || short_end) {
        return Ok(());
    }
    let (lo, hi) = (road.x0, road.x_end());
    let (blo, bhi) = if decreasing {
        (bridge_len - hi, bridge_len - lo)
    } else {
        (lo, hi)
    };
    let mut fixes = Vec::new();
    if short_start {
        fixes.push("[predict] lead_in = \"flat\" (or \"flat:LEN\") for a flat road before it");
    }
    if short_end {
        fixes.push("[predict] lead_out = \"flat\" for a flat road after it");
    }
    Err(PredictError::Profile {
        file: sources.to_string(),
        message: format!(
            "run \"{}\": the road profile covers bridge x = {blo:.2} to {bhi:.2} m ({:.2} m), but the run needs {:.2} m: approach {:.2} m + bridge {:.2} m + vehicle {:.2} m (x = {:.2} to {:.2} m along its travel); give {}",
            run.id,
            bhi - blo,
            need.to - need.from,
            need.approach,
            need.bridge,
            need.vehicle,
            need.from,
            need.to,
            fixes.join(", ")
        ),
    })
}

/// Predicts the bounds of every run of the campaign in `input` and writes `output`
/// (temporary file renamed into place; `output` must not be `input`). `progress` receives
/// one note per step and one stage, "predict", of [`RUN_STEPS`] units per run. The model is
/// set up once ([`Predictor::new`]) and every run goes through [`Predictor::run`], the code
/// path `watch` uses for one run at a time.
pub fn predict(
    input: &Path,
    output: &Path,
    progress: &(dyn Progress + Sync),
) -> Result<PredictReport, PredictError> {
    predict_as(input, input, output, progress)
}

/// [`predict`], with the input named `input_shown` in the output's metadata and in messages:
/// `run` predicts from its temporary directory, and the file must name the final one.
pub fn predict_as(
    input: &Path,
    input_shown: &Path,
    output: &Path,
    progress: &(dyn Progress + Sync),
) -> Result<PredictReport, PredictError> {
    // Refuse early, before any work, to overwrite the input.
    let writer_check = CampaignWriter::create(output, &[input.to_path_buf()]);
    drop(writer_check?);
    let (reader, _) = CampaignReader::open_verified(input)?;
    let mut predictor = Predictor::from_reader(&reader)?;
    predictor.shown = input_shown.display().to_string();
    // Each run's window of every sensor, read in one pass (samples outside every run are
    // never held; the same samples as windows of all_sensor_series).
    let run_series_all = reader.sensor_windows(&run_windows(reader.runs()))?;
    let profile = reader.road_profile()?;
    // Runs are independent: two at a time keep both cores busy through the serial parts of
    // a run (the fits' trial solves), the refinement's parallel solves share the pool.
    let stage = crate::progress::stage(progress, "predict", RUN_STEPS * reader.runs().len() as u64);
    let outcomes: Vec<RunOutcome> = reader
        .runs()
        .par_iter()
        .zip(run_series_all.into_par_iter())
        .map(|(run, run_series)| predictor.run(run, &profile, run_series, progress))
        .collect::<Result<_, _>>()?;
    drop(stage);
    let campaign_fit = predictor.campaign_fit(&outcomes, progress)?;
    predictor.write(&reader, output, &outcomes, campaign_fit.as_ref())?;
    Ok(predictor.report(output, outcomes, campaign_fit))
}

/// The units of progress [`Predictor::run`] advances by for one run: the alignment, the
/// fits, the expansion (IAM) and the bounds.
pub const RUN_STEPS: u64 = 4;

/// The sample windows `[start, end + 1)` of runs, for [`CampaignReader::sensor_windows`].
pub fn run_windows(runs: &[RunRecord]) -> Vec<(u64, u64)> {
    runs.iter()
        .map(|r| (r.start_ns, r.end_ns.saturating_add(1)))
        .collect()
}

/// The campaign's model, set up once and reused for every run: the attached models
/// parsed, the interval parameters and sensor locations validated, and per direction of
/// travel the assembled parametric model with its modes and factorisations. [`predict`]
/// runs a whole campaign file through it; `watch` one run at a time as they are recorded,
/// so both give the same bounds and the same verdict.
pub struct Predictor {
    shown: String,
    manifest_file: String,
    manifest: Manifest,
    manifest_text: String,
    opts: PredictOptions,
    bname: String,
    vname: String,
    bspec: BridgeSpec,
    vspec: VehicleSpec,
    pfile: ParamFile,
    bridge_len: f64,
    deck_width: f64,
    n_spans: usize,
    n_girders: usize,
    /// Sensor locations in the bridge's own frame: (kind, span, girder, x / span length).
    sensor_loc: Vec<(ResponseKind, usize, usize, f64)>,
    /// The analysis of each direction of travel (increasing x, decreasing x), when used.
    analyses: [Option<Analysis>; 2],
}

/// The bridge and vehicle model files of a campaign (name as in the manifest), parsed.
pub(crate) struct ModelSpecs {
    pub bridge_file: String,
    pub vehicle_file: String,
    pub bridge: BridgeSpec,
    pub vehicle: VehicleSpec,
}

impl ModelSpecs {
    /// Parses the bridge and vehicle model files `(name, bytes)`; an error names the file
    /// and the line.
    pub fn parse(
        bridge: (String, Vec<u8>),
        vehicle: (String, Vec<u8>),
    ) -> Result<ModelSpecs, PredictError> {
        let ((bridge_file, bbytes), (vehicle_file, vbytes)) = (bridge, vehicle);
        let btext = String::from_utf8_lossy(&bbytes).into_owned();
        let vtext = String::from_utf8_lossy(&vbytes).into_owned();
        let bridge: BridgeSpec = toml::from_str(&btext).map_err(|e| PredictError::Model {
            file: bridge_file.clone(),
            message: describe_toml_error(&btext, &e),
        })?;
        let vehicle: VehicleSpec = toml::from_str(&vtext).map_err(|e| PredictError::Model {
            file: vehicle_file.clone(),
            message: describe_toml_error(&vtext, &e),
        })?;
        Ok(ModelSpecs {
            bridge_file,
            vehicle_file,
            bridge,
            vehicle,
        })
    }
}

/// A run's prediction with what the campaign fit and the writer need (cloned for `watch`'s
/// writer of the outputs, which works beside the next run's prediction).
#[derive(Clone)]
pub struct RunOutcome {
    pub record: PredictionRecord,
    /// Per sensor (manifest order), baseline added.
    pub bounds: Vec<BoundsSeries>,
    /// Best-fit history per sensor: (log times, values).
    fitted: Vec<(Vec<u64>, Vec<f64>)>,
    /// The run as the campaign fit sees it (None when it cannot be judged).
    fit_input: Option<FitInput>,
}

/// A run as the campaign fit sees it: (direction slot, scenario, entry in prediction time,
/// channels, fitted entry T0, speed factor c, T0 range, c range).
type FitInput = (usize, Scenario, f64, Vec<fit::Channel>, f64, f64, f64, f64);

impl Predictor {
    /// Sets the model up from the campaign file `reader` (its attached models and manifest)
    /// for every direction of travel its runs use.
    pub fn from_reader(reader: &CampaignReader) -> Result<Predictor, PredictError> {
        let shown = reader.path().display().to_string();
        let mut p = Predictor::new(
            reader.manifest(),
            reader.manifest_text(),
            &shown,
            reader.bridge_model()?,
            reader.vehicle_model()?,
        )?;
        for run in reader.runs() {
            p.prepare(run)?;
        }
        Ok(p)
    }

    /// Sets the model up from a manifest (its text, for line numbers in messages) and the
    /// bridge and vehicle model files (name as in the manifest, bytes); `shown` names the
    /// campaign in messages. No direction of travel is set up yet ([`prepare`](Self::prepare),
    /// [`prepare_direction`](Self::prepare_direction)).
    pub fn new(
        m: &Manifest,
        manifest_text: &str,
        shown: &str,
        bridge: (String, Vec<u8>),
        vehicle: (String, Vec<u8>),
    ) -> Result<Predictor, PredictError> {
        let shown = shown.to_string();
        let m = m.clone();
        let manifest_file = format!("{shown} (attachment campaign.toml)");
        let opts = PredictOptions::from_manifest(&m, &manifest_file)?;
        let opts = PredictOptions {
            dt: opts.dt_set.unwrap_or_else(|| default_dt(&m)),
            ..opts
        };
        let ModelSpecs {
            bridge_file: bname,
            vehicle_file: vname,
            bridge: bspec,
            vehicle: vspec,
        } = ModelSpecs::parse(bridge, vehicle)?;
        if m.intervals.is_empty() {
            return Err(PredictError::Manifest {
                file: manifest_file,
                field: "interval".into(),
                message: "no [[interval]] parameters: nothing to bound".into(),
            });
        }
        let pfile = param_file(&m, &bspec, &vspec);
        let bridge0 = Bridge::from_spec(bspec.clone(), Path::new(&bname)).map_err(|e| {
            PredictError::Model {
                file: bname.clone(),
                message: e.to_string(),
            }
        })?;
        let n_girders = bridge0.spans.first().map(|s| s.girders.len()).unwrap_or(0);
        let sensor_loc = sensor_frame(&m, &bridge0, &bname, &manifest_file)?;
        Ok(Predictor {
            shown,
            manifest_file,
            manifest_text: manifest_text.to_string(),
            manifest: m,
            opts,
            bname,
            vname,
            bspec,
            vspec,
            pfile,
            bridge_len: bridge0.length(),
            deck_width: bridge0.deck_width,
            n_spans: bridge0.spans.len(),
            n_girders,
            sensor_loc,
            analyses: [None, None],
        })
    }

    fn ctx(&self) -> RunContext<'_> {
        RunContext {
            shown: &self.shown,
            manifest_file: &self.manifest_file,
            sensors: &self.manifest.sensors,
            opts: &self.opts,
            bridge_len: self.bridge_len,
            deck_width: self.deck_width,
            utc_offset: self.manifest.utc_offset(),
        }
    }

    /// Checks the run's speed, lane and direction and sets up the model of its direction of
    /// travel if it is not yet (assembly, modes: the expensive part, done once).
    pub fn prepare(&mut self, run: &RunRecord) -> Result<(), PredictError> {
        let decreasing = run_direction(&self.ctx(), run)?;
        self.prepare_direction(decreasing)
    }

    /// Sets up the model of a direction of travel (`decreasing`: in −x, mirrored) if it is
    /// not yet.
    pub fn prepare_direction(&mut self, decreasing: bool) -> Result<(), PredictError> {
        let slot = decreasing as usize;
        if self.analyses[slot].is_some() {
            return Ok(());
        }
        let model = direction_model(
            (&self.bname, &self.bspec),
            (&self.vname, &self.vspec),
            &self.pfile,
            decreasing,
        )
        .map_err(|e| self.param_err(e))?;
        let locations =
            sensor_locations(&self.sensor_loc, decreasing, self.n_spans, self.n_girders);
        let an = Analysis::new(model, locations, modal_options(&self.manifest)).map_err(|e| {
            PredictError::Interval {
                file: self.bname.clone(),
                source: e,
            }
        })?;
        self.analyses[slot] = Some(an);
        Ok(())
    }

    /// Names the `[[interval]]` entry (and its line in the manifest) a parameter error is
    /// about.
    fn param_err(&self, e: ParamError) -> PredictError {
        let m = &self.manifest;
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
        let line = crate::campaign::manifest::locate_line(&self.manifest_text, &field);
        PredictError::Manifest {
            file: match line {
                Some(l) => format!("{}: line {l}", self.manifest_file),
                None => self.manifest_file.clone(),
            },
            field,
            message: e.to_string(),
        }
    }

    /// Predicts, aligns and fits one run from its sensors' samples (`run_series`, manifest
    /// order, the run's window) on the campaign's road `profile`. The run's direction must
    /// have been [`prepare`](Self::prepare)d. Notes each step to `progress` and advances it
    /// by [`RUN_STEPS`] units.
    pub fn run(
        &self,
        run: &RunRecord,
        profile: &crate::campaign::RoadProfile,
        run_series: Vec<SensorSeries>,
        progress: &dyn Progress,
    ) -> Result<RunOutcome, PredictError> {
        let ctx = self.ctx();
        let decreasing = run_direction(&ctx, run)?;
        let an = self.analyses[decreasing as usize]
            .as_ref()
            .ok_or_else(|| PredictError::Run {
                file: self.shown.clone(),
                run: run.id.clone(),
                message: "the model of this direction of travel was not set up".into(),
            })?;
        predict_run(&ctx, an, run, decreasing, profile, run_series, progress)
    }

    /// When the last axle of `run` leaves the bridge (ns), if the truck keeps its recorded
    /// speed: from the recorded entry time, else from the run's start with the front axle at
    /// the start of the approach (prediction time 0). `None` before the run's direction is
    /// set up.
    pub fn exit_ns(&self, run: &RunRecord) -> Option<u64> {
        let decreasing = run_direction(&self.ctx(), run).ok()?;
        let an = self.analyses[decreasing as usize].as_ref()?;
        let entry_s = match run.entry_time_ns {
            Some(e) => (e as f64 - run.start_ns as f64) * 1e-9,
            None => an.base.bridge.approach_length / run.speed,
        };
        let exit_s = entry_s + (self.bridge_len + an.vehicle.length()) / run.speed;
        Some(run.start_ns.saturating_add((exit_s.max(0.0) * 1e9) as u64))
    }

    /// One fit of the bridge parameters to every judgeable run of `outcomes` (vehicle
    /// parameters and timing per run), when there are at least two.
    pub fn campaign_fit(
        &self,
        outcomes: &[RunOutcome],
        progress: &dyn Progress,
    ) -> Result<Option<CampaignFitRecord>, PredictError> {
        campaign_fit(&self.analyses, outcomes, progress)
    }

    /// The parameters as (name, midpoint, lower, upper).
    fn parameters(&self) -> Vec<(String, f64, f64, f64)> {
        self.analyses
            .iter()
            .flatten()
            .next()
            .map(|an| {
                an.model
                    .params
                    .iter()
                    .map(|p| (p.name.clone(), p.midpoint, p.lower(), p.upper()))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Writes the bounds file `output`: every channel of `reader` (the campaign the runs
    /// were read from), the bounds and best fits of `outcomes` and their records.
    pub fn write(
        &self,
        reader: &CampaignReader,
        output: &Path,
        outcomes: &[RunOutcome],
        campaign: Option<&CampaignFitRecord>,
    ) -> Result<(), PredictError> {
        let input = reader.path();
        write_prediction(
            reader,
            input,
            output,
            &self.manifest,
            &self.opts,
            &self.bname,
            &self.vname,
            &self.shown,
            &method_of(outcomes),
            &self.parameters(),
            outcomes,
            campaign,
        )
    }

    /// The report of a prediction written to `output`.
    pub fn report(
        &self,
        output: &Path,
        outcomes: Vec<RunOutcome>,
        campaign_fit: Option<CampaignFitRecord>,
    ) -> PredictReport {
        PredictReport {
            output: output.to_path_buf(),
            method: method_of(&outcomes),
            parameters: self.parameters(),
            runs: outcomes
                .into_iter()
                .map(|o| RunPrediction {
                    record: o.record,
                    bounds: o.bounds,
                })
                .collect(),
            campaign_fit,
        }
    }
}

fn method_of(outcomes: &[RunOutcome]) -> String {
    outcomes
        .first()
        .map(|o| o.record.method.clone())
        .unwrap_or_else(|| "refined".into())
}

/// Sensor locations in the bridge's own frame, validated against the bridge model.
fn sensor_frame(
    m: &Manifest,
    bridge0: &Bridge,
    bname: &str,
    manifest_file: &str,
) -> Result<Vec<(ResponseKind, usize, usize, f64)>, PredictError> {
    let n_spans = bridge0.spans.len();
    let n_girders = bridge0.spans.first().map(|s| s.girders.len()).unwrap_or(0);
    let mut sensor_loc = Vec::new();
    for (i, s) in m.sensors.iter().enumerate() {
        let field = format!("sensor[{i}] (\"{}\")", s.id);
        let bad = |msg: String| PredictError::Manifest {
            file: manifest_file.to_string(),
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
    Ok(sensor_loc)
}

/// The bridge modes a campaign's records can resolve: up to 0.4 × the highest sample rate
/// (20–100 Hz); the mode-acceleration static correction carries the rest quasi-statically.
fn modal_options(m: &Manifest) -> ModalOptions {
    let fs = m
        .sensors
        .iter()
        .map(|s| s.sample_rate_hz)
        .fold(0.0f64, f64::max);
    ModalOptions {
        max_frequency_hz: (0.4 * fs).clamp(20.0, 100.0),
        ..ModalOptions::default()
    }
}

/// The default time step for a campaign: 12 steps per period of the highest retained mode,
/// at most 2 ms.
fn default_dt(m: &Manifest) -> f64 {
    let f = modal_options(m).max_frequency_hz;
    (1.0 / (12.0 * f)).min(2e-3)
}

/// A run's crossing as the solves see it: time step, lane, extent and the road beneath.
struct RunCrossing {
    dt: f64,
    lane: f64,
    crossing: crate::dynamics::vbi::Crossing,
    road: ModelRoad,
    /// Distance driven after the last axle leaves the bridge, plus 10 % (the road held flat).
    free_x: f64,
    /// The road and the time step as the reports state them.
    road_text: String,
    time_step_text: String,
}

/// The crossing of `run` (mirrored when `decreasing`): the road `[predict]` chooses over
/// its extent with 1.5 s of free vibration after the last axle leaves, and the manifest's
/// time step or the one the crossing's dynamics and the road's spacing need (`dt = "auto"`,
/// the default). `predict_run` and the replay's motion share it, so the replay shows the
/// crossing the bounds were computed for.
fn run_crossing(
    ctx: &RunContext,
    an: &Analysis,
    run: &RunRecord,
    decreasing: bool,
    profile: &crate::campaign::RoadProfile,
    notes: &mut Vec<String>,
) -> Result<RunCrossing, PredictError> {
    let lane = if decreasing {
        ctx.deck_width - run.lane_y
    } else {
        run.lane_y
    };
    let mut crossing =
        crate::dynamics::vbi::Crossing::over(&an.base, &an.vehicle, run.speed, lane, ctx.opts.dt);
    let vlen = an.vehicle.length();
    let free_x = 1.5 * run.speed * 1.1;
    let need = RoadNeed {
        from: crossing.x_start - vlen,
        to: crossing.x_end,
        flat_after: free_x,
        approach: an.base.bridge.approach_length,
        bridge: ctx.bridge_len,
        vehicle: vlen,
    };
    let road = run_road(ctx, an, run, decreasing, profile, &need, notes)?;
    let road_text = ctx.opts.road.describe();
    let rough = ctx.opts.road != RoadChoice::Smooth;
    let (dt, time_step_text) = match ctx.opts.dt_set {
        Some(dt) => (dt, format!("{:.3} ms ([predict] dt)", dt * 1000.0)),
        None => {
            let fv = an.vehicle.frequencies_hz().last().copied().unwrap_or(0.0);
            let step = crate::interval::auto_time_step(
                fv,
                run.speed,
                ctx.opts.dt,
                rough.then_some(road.dx),
            );
            let text = format!("{:.3} ms (auto: {})", step.dt * 1000.0, step.reason);
            (step.dt, text)
        }
    };
    crossing.dt = dt;
    if ctx.opts.road == RoadChoice::Measured {
        if let Some(w) = crate::interval::time_step_skips_profile(road.dx, run.speed, dt) {
            notes.push(format!(
                "warning: {w}; [predict] dt = {:.2e} or less, or a longer tyre_filter, follows it",
                road.dx / run.speed
            ));
        }
    }
    Ok(RunCrossing {
        dt,
        lane,
        crossing,
        road,
        free_x,
        road_text,
        time_step_text,
    })
}

/// What every run's prediction needs to know of the campaign.
struct RunContext<'a> {
    shown: &'a str,
    manifest_file: &'a str,
    sensors: &'a [Sensor],
    opts: &'a PredictOptions,
    bridge_len: f64,
    deck_width: f64,
    utc_offset: crate::campaign::time::UtcOffset,
}

fn run_direction(ctx: &RunContext, run: &RunRecord) -> Result<bool, PredictError> {
    let run_err = |message: String| PredictError::Run {
        file: ctx.shown.to_string(),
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
    Ok(run.direction == Direction::DecreasingX)
}

/// Response locations in the analysis frame (mirrored for a run in −x).
fn sensor_locations(
    sensor_loc: &[(ResponseKind, usize, usize, f64)],
    decreasing: bool,
    n_spans: usize,
    n_girders: usize,
) -> Vec<(ResponseKind, ResponseLocation)> {
    sensor_loc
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
        .collect()
}

/// Signed peak magnitude of every history (for the model-error scale).
fn peak_magnitudes(h: &[Vec<f64>]) -> Vec<f64> {
    h.iter()
        .map(|v| v.iter().fold(0.0f64, |a, x| a.max(x.abs())))
        .collect()
}

/// The bounds of one run: the expansion, refined with full solves unless the method is `iam`.
fn run_bounds(
    ctx: &RunContext,
    an: &Analysis,
    sc: &Scenario,
    iam: &IamResult,
    run: &RunRecord,
    notes: &mut Vec<String>,
    progress: &dyn Progress,
) -> Result<(BoundsSet, String, usize, String, bool, Vec<(f64, f64, f64)>), PredictError> {
    let ierr = |e: IntervalError| PredictError::Interval {
        file: ctx.shown.to_string(),
        source: e,
    };
    let opts = ctx.opts;
    if opts.method == BoundsMethod::Iam {
        return expansion_bounds(ctx, an, sc, iam, run, progress);
    }
    if let Some(s) = &opts.subintervals {
        // Validated here too: with the refinement the split is adaptive, but a bad request
        // in the manifest is still an error, not silently ignored.
        crate::interval::reference::parse_subintervals(s, &an.model, iam).map_err(|msg| {
            PredictError::Manifest {
                file: ctx.manifest_file.to_string(),
                field: "predict.subintervals".into(),
                message: format!(
                    "{msg} (used with method = \"iam\"; the refinement splits adaptively)"
                ),
            }
        })?;
    }
    let r = refine::refine(an, sc, iam, &opts.pso, &opts.refine).map_err(ierr)?;
    notes.extend(r.notes.iter().cloned());
    let outer: Vec<(f64, f64, f64)> = r
        .outer
        .peak
        .iter()
        .zip(&r.gap)
        .map(|(p, g)| (p.lower, p.upper, *g))
        .collect();
    let worst = r.gap.iter().cloned().fold(0.0f64, f64::max);
    progress.note(&format!(
        "predict: run {}: refined with {} full solves (outer over {}), largest gap {:.1} %{}",
        run.id,
        r.solves,
        refine::describe_split(an, &r.split),
        100.0 * worst,
        if r.exact {
            ", exact for a monotone response"
        } else {
            ""
        }
    ));
    Ok((
        r.attained(),
        "refined".into(),
        r.solves,
        refine::describe_split(an, &r.split),
        r.exact,
        outer,
    ))
}

/// The bounds of method `iam`: the expansion, over the subintervals the manifest asks for.
fn expansion_bounds(
    ctx: &RunContext,
    an: &Analysis,
    sc: &Scenario,
    iam: &IamResult,
    run: &RunRecord,
    progress: &dyn Progress,
) -> Result<(BoundsSet, String, usize, String, bool, Vec<(f64, f64, f64)>), PredictError> {
    let opts = ctx.opts;
    let mut bounds = iam_bounds(iam, &opts.pso);
    let mut method = String::from("iam");
    if let Some(s) = &opts.subintervals {
        let split =
            crate::interval::reference::parse_subintervals(s, &an.model, iam).map_err(|msg| {
                PredictError::Manifest {
                    file: ctx.manifest_file.to_string(),
                    field: "predict.subintervals".into(),
                    message: msg,
                }
            })?;
        let names = refine::describe_split(an, &split);
        progress.note(&format!("predict: run {}: subintervals {names}", run.id));
        bounds = subinterval_bounds(an, sc, &split, &opts.pso).map_err(|e| interval_err(ctx, e))?;
        method = format!("iam+subintervals ({names})");
    }
    let outer: Vec<(f64, f64, f64)> = bounds
        .peak
        .iter()
        .map(|p| (p.lower, p.upper, 0.0))
        .collect();
    let solves = bounds.solves;
    Ok((bounds, method, solves, "none".into(), false, outer))
}

/// The frame every solve of one run shares: its time step, lane, road and extent.
struct RunFrame {
    dt: f64,
    lane: f64,
    road: ModelRoad,
    /// Where the front axle starts (m, negative: before the bridge).
    x_start: f64,
    /// Where the solves end: the crossing plus the free vibration after it.
    x_end: f64,
    vehicle_length: f64,
    /// Each sensor's noise from the manifest, SI (0: not given).
    manifest_noise: Vec<f64>,
}

impl RunFrame {
    fn new(ctx: &RunContext, an: &Analysis, rc: &RunCrossing) -> RunFrame {
        let manifest_noise = ctx
            .sensors
            .iter()
            .map(|s| {
                s.noise
                    .map(|n| n.abs() * s.data_unit().to_si())
                    .unwrap_or(0.0)
            })
            .collect();
        RunFrame {
            dt: rc.dt,
            lane: rc.lane,
            road: rc.road.clone(),
            x_start: rc.crossing.x_start,
            x_end: rc.crossing.x_end + rc.free_x / 1.1,
            vehicle_length: an.vehicle.length(),
            manifest_noise,
        }
    }

    /// The crossing at `speed`.
    fn scenario(&self, speed: f64) -> Scenario {
        Scenario {
            speed,
            lane_center: self.lane,
            dt: self.dt,
            road: self.road.clone(),
            x_start: None,
            x_end: Some(self.x_end),
        }
    }
}

/// A run aligned on its record (step 1 of [`predict_run`]).
struct Aligned {
    chans: Vec<fit::Channel>,
    a: fit::Alignment,
    arec: AlignmentRecord,
    /// Entry time from the alignment (s after the run's start) and its speed factor.
    t0a: f64,
    ca: f64,
    sample_dt: f64,
    recorded_s: Option<f64>,
    model_abs: Vec<f64>,
    /// Entry time of the prediction (s after its start) at the recorded speed.
    t_e0: f64,
    /// Why the run cannot be judged (empty: it can).
    cannot_judge: String,
}

/// Step 1: the alignment at the recorded speed, from the midpoint prediction; one solve
/// gives both the dynamic midpoint (model-error scale) and the quasi-static histories the
/// alignment matches.
fn align_run(
    ctx: &RunContext,
    an: &Analysis,
    run: &RunRecord,
    frame: &RunFrame,
    run_series: &[SensorSeries],
) -> Result<Aligned, PredictError> {
    let opts = ctx.opts;
    let sol0 = an
        .crossing_at(&frame.scenario(run.speed), &an.model.midpoint())
        .map_err(|e| interval_err(ctx, e))?;
    let (mid0, static0) = (sol0.responses, sol0.static_responses);
    let peaks = peak_magnitudes(&mid0);
    let model_abs = model_errors(ctx, &peaks, opts.model_error);
    let floor: Vec<f64> = peaks
        .iter()
        .map(|p| opts.model_error.max(0.01) * p)
        .collect();
    let mut chans =
        evidence::measured_channels(run_series, run.start_ns, &frame.manifest_noise, &floor);
    let t_e0 = -frame.x_start / run.speed;
    let crossing_s = (ctx.bridge_len + frame.vehicle_length) / run.speed;
    let mut setup =
        evidence::align_setup(&chans, run.speed, crossing_s, t_e0, frame.vehicle_length);
    setup.c_range = (0.95, 1.05);
    let predicted = fit::Predicted {
        history: &static0,
        dt: frame.dt,
        t_e: t_e0,
    };
    let a = fit::align(&predicted, &chans, &setup);
    let sample_dt = median_interval(&chans);
    let recorded_s = run
        .entry_time_ns
        .map(|e| (e as f64 - run.start_ns as f64) * 1e-9);
    let (arec, t0a) = evidence::alignment_record(&a, recorded_s, run.start_ns, sample_dt);
    let ca = if a.problem.is_empty() { a.c } else { 1.0 };
    // Noise from the alignment's baseline windows (refined later with the fitted entry).
    let bl0 = evidence::baselines(&chans, t0a, t0a + crossing_s / ca, 0.5);
    let noise0 = noise_levels(ctx, &chans, &bl0, &frame.manifest_noise);
    for (k, ch) in chans.iter_mut().enumerate() {
        ch.sigma = noise0[k].0;
        ch.model_error = model_abs[k].max(1e-3 * peaks[k]);
    }
    let mut cannot_judge = if arec.source == AlignmentSource::None {
        format!("alignment not identifiable: {}", arec.problem)
    } else {
        String::new()
    };
    if chans.iter().all(|c| c.t.is_empty()) {
        cannot_judge = "no sensor recorded valid samples in this run".into();
    }
    Ok(Aligned {
        chans,
        a,
        arec,
        t0a,
        ca,
        sample_dt,
        recorded_s,
        model_abs,
        t_e0,
        cannot_judge,
    })
}

/// The fits of one run (step 2 of [`predict_run`]) and the run as they saw it (which the
/// campaign fit reuses).
struct RunFits<'a> {
    /// In the box and free; `None` when the run cannot be judged.
    fits: Option<(fit::FitResult, fit::FitResult)>,
    fit_run: fit::FitRun<'a>,
    smoothing_s: f64,
}

/// The run as the campaign fit sees it: direction, scenario, entry, channels, the fitted
/// entry `t0` and speed factor `c`, and their ranges.
fn campaign_input(fr: fit::FitRun<'_>, decreasing: bool, t0: f64, c: f64) -> FitInput {
    (
        decreasing as usize,
        fr.scenario,
        fr.t_e,
        fr.channels,
        t0,
        c,
        fr.t0_range,
        fr.c_range,
    )
}

/// Step 2: the in-box fit (falsification) and the free fit (calibration) at the aligned
/// speed, over the record's window around the crossing.
fn fit_run<'a>(
    ctx: &RunContext,
    an: &'a Analysis,
    run: &RunRecord,
    frame: &RunFrame,
    al: &Aligned,
    progress: &dyn Progress,
) -> Result<RunFits<'a>, PredictError> {
    let t_end0 = (frame.x_end - frame.x_start) / run.speed;
    let t_e1 = al.t_e0 / al.ca;
    let (from, to) = (
        al.t0a - t_e1 - 0.5,
        al.t0a + (t_end0 - al.t_e0) / al.ca + 0.5,
    );
    let fit_run = fit::FitRun {
        analysis: an,
        scenario: frame.scenario(run.speed * al.ca),
        t_e: t_e1,
        channels: evidence::windowed(&al.chans, from, to),
        t0: al.t0a,
        c: 1.0,
        t0_range: (4.0 * al.a.sigma_t0).clamp(2.0 * al.sample_dt, 0.5),
        c_range: (4.0 * al.a.sigma_c).clamp(0.005, 0.03),
    };
    let smoothing_s = quasi_static_window(an);
    let fits = if al.cannot_judge.is_empty() {
        progress.note(&format!(
            "predict: run {}: fitting the parameters in the box and free",
            run.id
        ));
        let shared = vec![false; an.model.params.len()];
        Some(
            evidence::run_fits(std::slice::from_ref(&fit_run), shared, smoothing_s)
                .map_err(|e| interval_err(ctx, e))?,
        )
    } else {
        None
    };
    Ok(RunFits {
        fits,
        fit_run,
        smoothing_s,
    })
}

/// The run's entry time (s after its start) and speed factor from the fit that explains it
/// best, written into the alignment record: the free one (at least as good as the box by
/// construction). For a bridge outside the box the in-box fit stretches the crossing in time
/// to mimic the softer shape (up to 30 ms and 8 % in speed on the bench's damaged fast runs);
/// inside the box the two coincide. Returns (T0, c of the fit).
fn fitted_timing(
    al: &mut Aligned,
    run: &RunRecord,
    fits: Option<&(fit::FitResult, fit::FitResult)>,
) -> (f64, f64) {
    let timing = fits.map(|(boxed, free)| {
        if free.runs[0].t0.is_finite() && free.cost <= boxed.cost {
            &free.runs[0]
        } else {
            &boxed.runs[0]
        }
    });
    let (t0, c_fit) = match timing {
        Some(f) if f.t0.is_finite() => (f.t0, f.c),
        _ => (al.t0a, 1.0),
    };
    let arec = &mut al.arec;
    if let Some(b) = timing {
        arec.entry_ns = (run.start_ns as f64 + t0 * 1e9).max(0.0) as u64;
        let se = b.se_t0;
        if se.is_finite() && arec.source != AlignmentSource::Recorded {
            arec.sigma_entry_s = se.max(al.a.sigma_t0.min(0.05));
            arec.time_tolerance_s = (3.0 * arec.sigma_entry_s).max(0.5 * al.sample_dt);
        }
        arec.shift_s = al
            .recorded_s
            .map(|r| t0 - r)
            .filter(|_| arec.source == AlignmentSource::RecordedVerified);
        arec.sigma_speed_factor = (al.ca * b.se_c).max(al.a.sigma_c);
    }
    arec.speed_factor = al.ca * c_fit;
    (t0, c_fit)
}

/// The bounds of one run at its fitted speed (step 3 of [`predict_run`]).
struct RunBounds {
    speed: f64,
    iam: IamResult,
    bounds: BoundsSet,
    method: String,
    solves: usize,
    split: String,
    exact: bool,
    /// Per sensor the outer peak bounds and the gap: (lower, upper, gap).
    outer: Vec<(f64, f64, f64)>,
}

/// Step 3: the expansion (IAM) and the bounds at the fitted speed; advances `progress` by
/// one unit after each.
#[allow(clippy::too_many_arguments)]
fn bounds_at_fitted_speed(
    ctx: &RunContext,
    an: &Analysis,
    run: &RunRecord,
    frame: &RunFrame,
    speed_factor: f64,
    decreasing: bool,
    notes: &mut Vec<String>,
    progress: &dyn Progress,
) -> Result<RunBounds, PredictError> {
    let speed = run.speed * speed_factor;
    let sc = frame.scenario(speed);
    progress.note(&format!(
        "predict: run {}: {} parameters, {} sensors, {speed:.2} m/s (recorded {:.2}), lane y = {:.2} m{}",
        run.id,
        an.model.params.len(),
        ctx.sensors.len(),
        run.speed,
        run.lane_y,
        if decreasing { " (decreasing x, mirrored)" } else { "" }
    ));
    let iam = an.iam(&sc).map_err(|e| interval_err(ctx, e))?;
    progress.advance(1);
    let (bounds, method, solves, split, exact, outer) =
        run_bounds(ctx, an, &sc, &iam, run, notes, progress)?;
    progress.advance(1);
    Ok(RunBounds {
        speed,
        iam,
        bounds,
        method,
        solves,
        split,
        exact,
        outer,
    })
}

/// An error of the interval method on the campaign file.
fn interval_err(ctx: &RunContext, e: IntervalError) -> PredictError {
    PredictError::Interval {
        file: ctx.shown.to_string(),
        source: e,
    }
}

/// Predicts, aligns and fits one run: align the midpoint on the record (entry time and
/// speed), fit the parameters in the box (falsification) from there, compute the bounds at
/// the fitted speed, take the baselines from the windows the fitted entry places before and
/// after the crossing, and fit again without the box (calibration). Advances `progress` by
/// [`RUN_STEPS`] units.
fn predict_run(
    ctx: &RunContext,
    an: &Analysis,
    run: &RunRecord,
    decreasing: bool,
    profile: &crate::campaign::RoadProfile,
    run_series: Vec<SensorSeries>,
    progress: &dyn Progress,
) -> Result<RunOutcome, PredictError> {
    let mut notes = Vec::new();
    let rc = run_crossing(ctx, an, run, decreasing, profile, &mut notes)?;
    progress.note(&format!(
        "predict: run {}: road {}; time step {}",
        run.id, rc.road_text, rc.time_step_text
    ));
    let frame = RunFrame::new(ctx, an, &rc);
    // 1. Alignment at the recorded speed, from the midpoint prediction.
    let mut al = align_run(ctx, an, run, &frame, &run_series)?;
    progress.advance(1);
    // 2. In-box and free fits at the aligned speed; their entry time and speed are the run's.
    let rf = fit_run(ctx, an, run, &frame, &al, progress)?;
    progress.advance(1);
    let (t0, c_fit) = fitted_timing(&mut al, run, rf.fits.as_ref());
    describe_alignment(ctx, run, &al.arec, &al.a, &mut notes, progress);
    // 3. Bounds at the fitted speed.
    let b = bounds_at_fitted_speed(
        ctx,
        an,
        run,
        &frame,
        al.arec.speed_factor,
        decreasing,
        &mut notes,
        progress,
    )?;
    // 4. Baselines, noise and the sensors' outputs from the fitted entry.
    let placed = place_outputs(
        ctx,
        run,
        &frame,
        &al,
        &b,
        t0,
        &run_series,
        &mut notes,
        progress,
    );
    // 5. The fits as records, and the run as the campaign fit sees it.
    let (fit_in_box, fit_free, fitted) = fit_outputs(
        an,
        rf.fits.as_ref(),
        run,
        al.t0a,
        rf.smoothing_s,
        ctx.sensors.len(),
        &mut notes,
    );
    let fit_input = al
        .cannot_judge
        .is_empty()
        .then(|| campaign_input(rf.fit_run, decreasing, t0, c_fit));
    let fits = (fit_in_box, fit_free);
    let (record, bounds) = prediction_record(ctx, run, al, b, placed, fits, notes, rc);
    Ok(RunOutcome {
        record,
        bounds,
        fitted,
        fit_input,
    })
}

/// The typed record of one run's prediction (its times in ns of the store) and the bounds
/// series placed on the sensors' times.
#[allow(clippy::too_many_arguments)]
fn prediction_record(
    ctx: &RunContext,
    run: &RunRecord,
    al: Aligned,
    b: RunBounds,
    placed: Placed,
    (fit_in_box, fit_free): (Option<FitRecord>, Option<FitRecord>),
    notes: Vec<String>,
    rc: RunCrossing,
) -> (PredictionRecord, Vec<BoundsSeries>) {
    let to_ns = |s: f64| (run.start_ns as f64 + s * 1e9).max(0.0) as u64;
    let record = PredictionRecord {
        run_id: run.id.clone(),
        method: b.method,
        alignment: al.arec,
        window_ns: (to_ns(placed.window_s.0), to_ns(placed.window_s.1)),
        exit_ns: to_ns(placed.exit_s),
        speed_recorded: run.speed,
        speed_used: b.speed,
        solves: b.solves,
        refinement_split: b.split,
        refinement_exact: b.exact,
        sensors: placed.sensors,
        fit_in_box,
        fit_free,
        model_error_fraction: ctx.opts.model_error,
        cannot_judge: al.cannot_judge,
        notes,
        road: rc.road_text,
        time_step: rc.time_step_text,
    };
    (record, placed.series)
}

/// The sensors' outputs of one run placed in time (step 4 of [`predict_run`]).
struct Placed {
    sensors: Vec<SensorPredictionRecord>,
    series: Vec<BoundsSeries>,
    /// The prediction's window and the last axle's exit, s after the run's start.
    window_s: (f64, f64),
    exit_s: f64,
}

/// Step 4: the baselines from the windows the fitted entry `t0` places before and after the
/// crossing, the noise from them, a warning when the record ends on the bridge, and every
/// sensor's record and bounds series.
#[allow(clippy::too_many_arguments)]
fn place_outputs(
    ctx: &RunContext,
    run: &RunRecord,
    frame: &RunFrame,
    al: &Aligned,
    b: &RunBounds,
    t0: f64,
    run_series: &[SensorSeries],
    notes: &mut Vec<String>,
    progress: &dyn Progress,
) -> Placed {
    let t_e = -frame.x_start / b.speed;
    let exit_s = t0 + (ctx.bridge_len + frame.vehicle_length) / b.speed;
    let sigma = al.arec.sigma_entry_s;
    let margin = 0.25 + if sigma.is_finite() { 3.0 * sigma } else { 0.5 };
    let bl = evidence::baselines(&al.chans, t0, exit_s, margin);
    let noise = noise_levels(ctx, &al.chans, &bl, &frame.manifest_noise);
    let t_end = *b.iam.time.last().unwrap_or(&0.0);
    let window_s = (t0 - t_e, t0 + (t_end - t_e));
    if let Some(w) = record_ends_early(run, &al.chans, exit_s, window_s.1 - 2.0 * al.sample_dt) {
        progress.note(&format!("warning: run {}: {w}", run.id));
        notes.push(format!("warning: {w}"));
    }
    let timing = RunTiming {
        dt: frame.dt,
        t_e,
        t0,
        window_s,
    };
    let evidence = RunEvidence {
        series: run_series,
        chans: &al.chans,
        baselines: &bl,
        noise: &noise,
        model_error: &al.model_abs,
    };
    let (sensors, series) = sensor_outputs(
        ctx, run, &evidence, &b.iam, &b.bounds, &b.outer, &timing, notes,
    );
    Placed {
        sensors,
        series,
        window_s,
        exit_s,
    }
}

/// A run's timing as its outputs need it: the solve's step, the entry in prediction time
/// (`t_e`) and in record time (`t0`, s after the run's start), the bounds' window (s after
/// the run's start).
struct RunTiming {
    dt: f64,
    t_e: f64,
    t0: f64,
    window_s: (f64, f64),
}

/// What a run recorded, per sensor (manifest order): the samples of its window, the
/// channels the fits see, their baselines, noise (σ, source) and absolute model error.
struct RunEvidence<'a> {
    series: &'a [SensorSeries],
    chans: &'a [fit::Channel],
    baselines: &'a [evidence::Baseline],
    noise: &'a [(f64, &'static str)],
    model_error: &'a [f64],
}

/// Per sensor the bounds at its sample times inside the window (baseline added) and its
/// prediction record (peak bounds with the baseline at the peak, baseline, noise), with a
/// note for each sensor that recorded nothing and each baseline.
#[allow(clippy::too_many_arguments)]
fn sensor_outputs(
    ctx: &RunContext,
    run: &RunRecord,
    ev: &RunEvidence,
    iam: &IamResult,
    bounds: &BoundsSet,
    outer: &[(f64, f64, f64)],
    w: &RunTiming,
    notes: &mut Vec<String>,
) -> (Vec<SensorPredictionRecord>, Vec<BoundsSeries>) {
    let to_ns = |s: f64| (run.start_ns as f64 + s * 1e9).max(0.0) as u64;
    let mut sensors = Vec::new();
    let mut series_out = Vec::new();
    for (k, sensor) in ctx.sensors.iter().enumerate() {
        let s = &ev.series[k];
        if run.missing_sensors.contains(&sensor.id) || ev.chans[k].t.is_empty() {
            notes.push(format!("sensor {} recorded nothing in this run", sensor.id));
        }
        describe_baseline(&sensor.id, &ev.baselines[k], &ev.chans[k], notes);
        let mut b = BoundsSeries::new(&sensor.id, sensor.kind.quantity(), sensor.kind.si_unit());
        for i in s.range(to_ns(w.window_s.0), to_ns(w.window_s.1).saturating_add(1)) {
            let tau = (s.log_time[i] as f64 - run.start_ns as f64) * 1e-9;
            let t = w.t_e + (tau - w.t0);
            let z = ev.baselines[k].at(tau);
            b.push(
                s.log_time[i],
                interp(&iam.midpoint[k], w.dt, t) + z,
                interp(&bounds.lower[k], w.dt, t) + z,
                interp(&bounds.upper[k], w.dt, t) + z,
            );
        }
        let pk = &bounds.peak[k];
        let peak_s = w.t0 + pk.midpoint_step as f64 * w.dt - w.t_e;
        let z = ev.baselines[k].at(peak_s);
        sensors.push(SensorPredictionRecord {
            sensor_id: sensor.id.clone(),
            quantity: sensor.kind.quantity().to_string(),
            peak_lower: pk.lower + z,
            peak_upper: pk.upper + z,
            peak_midpoint: pk.midpoint + z,
            peak_sign: pk.sign,
            outer_peak_lower: outer[k].0 + z,
            outer_peak_upper: outer[k].1 + z,
            refinement_gap: outer[k].2,
            baseline_offset: ev.baselines[k].at(w.t0),
            drift: ev.baselines[k].drift(),
            pre_samples: ev.baselines[k].pre.map(|p| p.1).unwrap_or(0),
            post_samples: ev.baselines[k].post.map(|p| p.1).unwrap_or(0),
            noise_sigma: ev.noise[k].0,
            noise_source: ev.noise[k].1.to_string(),
            model_error: ev.model_error[k],
            samples: ev.chans[k].t.len(),
            peak_ns: Some(to_ns(peak_s)),
        });
        series_out.push(b);
    }
    (sensors, series_out)
}

/// The in-box and free fits of a run as records (`t0a`: the alignment's entry, s after
/// the run's start), described in `notes`, with the in-box best fit per sensor as (log times,
/// values); empty when the run could not be fitted.
#[allow(clippy::type_complexity)]
fn fit_outputs(
    an: &Analysis,
    fits: Option<&(fit::FitResult, fit::FitResult)>,
    run: &RunRecord,
    t0a: f64,
    smoothing_s: f64,
    n_sensors: usize,
    notes: &mut Vec<String>,
) -> (
    Option<FitRecord>,
    Option<FitRecord>,
    Vec<(Vec<u64>, Vec<f64>)>,
) {
    match fits {
        Some((boxed, free)) => {
            describe_fits(an, boxed, free, notes);
            let fitted: Vec<(Vec<u64>, Vec<f64>)> = boxed.runs[0]
                .times
                .iter()
                .zip(&boxed.runs[0].fitted)
                .map(|(ts, f)| {
                    (
                        ts.iter()
                            .map(|t| (run.start_ns as f64 + (t * 1e9).round()) as u64)
                            .collect(),
                        f.clone(),
                    )
                })
                .collect();
            (
                Some(evidence::fit_record(
                    an,
                    boxed,
                    0,
                    true,
                    t0a,
                    &[],
                    smoothing_s,
                )),
                Some(evidence::fit_record(
                    an,
                    free,
                    0,
                    false,
                    t0a,
                    &boxed.not_identifiable,
                    smoothing_s,
                )),
                fitted,
            )
        }
        None => (None, None, vec![(vec![], vec![]); n_sensors]),
    }
}

/// A warning when the run's record ends before its crossing does: the last valid sample of
/// every channel (s after the run's start) before the last axle leaves the bridge
/// (`exit_s`), or before the end of the free vibration the bounds follow (`end_s`, less
/// the caller's tolerance of a sample or two).
fn record_ends_early(
    run: &RunRecord,
    chans: &[fit::Channel],
    exit_s: f64,
    end_s: f64,
) -> Option<String> {
    let last = chans
        .iter()
        .filter_map(|c| c.t.last().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    if !last.is_finite() || last >= end_s {
        return None;
    }
    let window_end = (run.end_ns as f64 - run.start_ns as f64) * 1e-9;
    let ends = if window_end > last + 0.5 {
        format!("the record's last valid sample is {last:.2} s after the run's start (its window runs to {window_end:.2} s)")
    } else {
        format!("the record ends {last:.2} s after the run's start")
    };
    Some(if last < exit_s {
        format!(
            "{ends}, {:.2} s before the last axle leaves the bridge (at {exit_s:.2} s): the vehicle is still on the bridge when it ends; only the samples recorded are judged",
            exit_s - last
        )
    } else {
        format!(
            "{ends}, {:.2} s into the {:.2} s of free vibration after the last axle leaves (at {exit_s:.2} s) that the bounds follow",
            last - exit_s,
            end_s - exit_s
        )
    })
}

fn describe_fits(
    an: &Analysis,
    boxed: &fit::FitResult,
    free: &fit::FitResult,
    notes: &mut Vec<String>,
) {
    if !boxed.not_identifiable.is_empty() {
        notes.push(format!(
            "not identifiable from this run (standard error beyond the interval's half-width; held at the in-box value in the free fit): {}",
            boxed.not_identifiable.iter().map(|&i| an.model.params[i].name.as_str()).collect::<Vec<_>>().join(", ")
        ));
    }
    let id = &boxed.identifiability;
    if !id.weak.is_empty() {
        let weak: Vec<String> = evidence::identifiability_record(an, id)
            .weak
            .iter()
            .map(|w| w.describe())
            .collect();
        notes.push(format!(
            "the run determines {} of {} parameter combinations better than the intervals; not determined: {}",
            id.rank,
            id.free,
            weak.join("; ")
        ));
    }
    for (f, what) in [(boxed, "in-box"), (free, "free")] {
        if !f.converged {
            notes.push(format!(
                "the {what} fit did not converge within {} iterations",
                f.iterations
            ));
        }
    }
}

/// The model error of every channel: the declared fraction of its predicted peak, but not
/// less than that fraction of half the largest peak of the same quantity in the run. A
/// grillage's error in the transverse distribution is an absolute error shared by the
/// girders; relative to the small peak of a far, lightly loaded girder it would be tens of
/// per cent (seen on the independent test bench).
fn model_errors(ctx: &RunContext, peaks: &[f64], fraction: f64) -> Vec<f64> {
    (0..peaks.len())
        .map(|k| {
            let q = ctx.sensors[k].kind.quantity();
            let largest = (0..peaks.len())
                .filter(|&j| ctx.sensors[j].kind.quantity() == q)
                .map(|j| peaks[j])
                .fold(0.0f64, f64::max);
            fraction * peaks[k].max(0.5 * largest)
        })
        .collect()
}

/// Width of the moving average that separates the quasi-static residual from the dynamics:
/// one period of the lowest natural frequency of the vehicle (its body bounce, 1.5–3 Hz for
/// trucks) or of the bridge, whichever is lower; 0.2–1 s.
fn quasi_static_window(an: &Analysis) -> f64 {
    let v = &an.vehicle;
    let lowest_vehicle = v
        .mass
        .clone()
        .cholesky()
        .and_then(|l| {
            let li = l.inverse();
            let li = li.lower_triangle();
            let a = &li * &v.stiffness * li.transpose();
            let e = nalgebra::SymmetricEigen::new(a);
            e.eigenvalues
                .iter()
                .cloned()
                .filter(|x| *x > 0.0)
                .reduce(f64::min)
        })
        .map(|l| l.sqrt() / std::f64::consts::TAU);
    let bridge = an
        .base
        .modes
        .eigenvalues
        .first()
        .map(|l| l.max(0.0).sqrt() / std::f64::consts::TAU);
    let f = [lowest_vehicle, bridge]
        .into_iter()
        .flatten()
        .filter(|f| *f > 0.0)
        .fold(f64::INFINITY, f64::min);
    if f.is_finite() {
        (1.0 / f).clamp(0.2, 1.0)
    } else {
        0.5
    }
}

/// Median sample interval over the channels (s).
fn median_interval(chans: &[fit::Channel]) -> f64 {
    let mut d: Vec<f64> = chans
        .iter()
        .flat_map(|c| c.t.windows(2).map(|w| w[1] - w[0]))
        .filter(|d| *d > 0.0)
        .collect();
    if d.is_empty() {
        return 0.01;
    }
    let mid = d.len() / 2;
    *d.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1
}

/// Noise of every sensor: the manifest's, else the pre- (or post-) crossing window's SD, else
/// a robust estimate from the sample-to-sample differences.
fn noise_levels(
    ctx: &RunContext,
    chans: &[fit::Channel],
    bl: &[evidence::Baseline],
    manifest: &[f64],
) -> Vec<(f64, &'static str)> {
    (0..ctx.sensors.len())
        .map(|k| {
            if ctx.sensors[k].noise.is_some() {
                return (manifest[k], "manifest");
            }
            if let Some(s) = bl[k].sigma {
                return s;
            }
            let mut d: Vec<f64> = chans[k].y.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
            if d.len() < 10 {
                return (0.0, "none");
            }
            let mid = d.len() / 2;
            let mad = *d.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1;
            (1.4826 * mad / std::f64::consts::SQRT_2, "differences")
        })
        .collect()
}

fn describe_alignment(
    ctx: &RunContext,
    run: &RunRecord,
    arec: &AlignmentRecord,
    a: &fit::Alignment,
    notes: &mut Vec<String>,
    progress: &dyn Progress,
) {
    let when = crate::campaign::time::format_ns(arec.entry_ns, ctx.utc_offset);
    match arec.source {
        AlignmentSource::None => notes.push(format!("the run cannot be aligned: {}", a.problem)),
        AlignmentSource::Recorded => notes.push(format!(
            "the data cannot verify the recorded entry time ({}); it is used as recorded",
            a.problem
        )),
        _ => {}
    }
    if let Some(shift) = arec.shift_s {
        if shift.abs() > (3.0 * arec.sigma_entry_s).max(0.02) {
            notes.push(format!(
                "the recorded entry time is {:+.3} s off the data's alignment (± {:.3} s); the data's is used",
                -shift, arec.sigma_entry_s
            ));
        }
    }
    if (arec.speed_factor - 1.0).abs() > (3.0 * arec.sigma_speed_factor).max(0.005)
        && arec.source != AlignmentSource::None
    {
        notes.push(format!(
            "the data's speed is {:.2} m/s, {:+.1} % from the recorded {:.2} m/s; bounds computed at the data's speed",
            run.speed * arec.speed_factor,
            100.0 * (arec.speed_factor - 1.0),
            run.speed
        ));
    }
    progress.note(&format!(
        "predict: run {}: entry at {when} ({:?}, ± {:.3} s, speed × {:.4}, explains {:.1} % of the signal)",
        run.id,
        arec.source,
        arec.sigma_entry_s,
        arec.speed_factor,
        100.0 * arec.explained
    ));
}

fn describe_baseline(
    id: &str,
    bl: &evidence::Baseline,
    ch: &fit::Channel,
    notes: &mut Vec<String>,
) {
    if ch.t.is_empty() {
        return;
    }
    match (bl.pre, bl.post) {
        (Some(_), Some(_)) => {}
        (Some(_), None) => notes.push(format!(
            "sensor {id}: the record ends too soon after the truck leaves for a post-crossing window; drift not corrected"
        )),
        (None, Some(_)) => notes.push(format!(
            "sensor {id}: the record starts too late for a pre-crossing window; the zero is the post-crossing mean"
        )),
        (None, None) => notes.push(format!(
            "sensor {id}: the record is too short for a baseline window before or after the crossing; zero assumed"
        )),
    }
}

/// One fit of the bridge parameters to every judgeable run (vehicle parameters and timing per
/// run), when the campaign has at least two.
fn campaign_fit(
    analyses: &[Option<Analysis>; 2],
    outcomes: &[RunOutcome],
    progress: &dyn Progress,
) -> Result<Option<CampaignFitRecord>, PredictError> {
    let inputs: Vec<(
        &str,
        &(usize, Scenario, f64, Vec<fit::Channel>, f64, f64, f64, f64),
    )> = outcomes
        .iter()
        .filter_map(|o| o.fit_input.as_ref().map(|f| (o.record.run_id.as_str(), f)))
        .collect();
    if inputs.len() < 2 {
        return Ok(None);
    }
    let Some(an0) = analyses.iter().flatten().next() else {
        return Ok(None);
    };
    progress.note(&format!(
        "predict: campaign fit of the bridge parameters to {} runs",
        inputs.len()
    ));
    let runs: Vec<fit::FitRun> = inputs
        .iter()
        .filter_map(|(_, (slot, sc, t_e, ch, t0, c, tr, cr))| {
            analyses[*slot].as_ref().map(|an| fit::FitRun {
                analysis: an,
                scenario: sc.clone(),
                t_e: *t_e,
                channels: ch.clone(),
                t0: *t0,
                c: *c,
                t0_range: *tr,
                c_range: *cr,
            })
        })
        .collect();
    let shared: Vec<bool> = (0..an0.model.params.len())
        .map(|i| an0.model.is_bridge_param(i))
        .collect();
    let np = shared.len();
    // Start from the runs' own free fits, the shared parameters at their median: close to
    // the campaign's optimum, so that a few iterations suffice.
    let lambda_of = |f: &FitRecord| -> Vec<f64> {
        f.parameters
            .iter()
            .map(|p| (p.ratio - 1.0) / ((p.ratio_upper - p.ratio_lower) / 2.0))
            .map(|l| if l.is_finite() { l } else { 0.0 })
            .collect()
    };
    let mut start: Vec<Vec<f64>> = outcomes
        .iter()
        .filter(|o| o.fit_input.is_some())
        .map(|o| {
            o.record
                .fit_free
                .as_ref()
                .or(o.record.fit_in_box.as_ref())
                .map(lambda_of)
                .unwrap_or(vec![0.0; np])
        })
        .collect();
    for i in (0..np).filter(|&i| shared[i]) {
        let mut v: Vec<f64> = start.iter().map(|l| l[i]).collect();
        v.sort_by(f64::total_cmp);
        let median = v[v.len() / 2];
        start.iter_mut().for_each(|l| l[i] = median);
    }
    let smoothing_s = quasi_static_window(an0);
    let opts = fit::FitOptions {
        in_box: false,
        max_iterations: 6,
        shared,
        fixed: vec![false; np],
        smoothing_s,
    };
    let free = match fit::fit(&runs, &start, &opts) {
        Ok(f) => f,
        Err(e) => {
            progress.note(&format!("predict: campaign fit abandoned: {e}"));
            return Ok(None);
        }
    };
    Ok(Some(CampaignFitRecord {
        runs: inputs.iter().map(|(id, _)| id.to_string()).collect(),
        fit: evidence::fit_record(an0, &free, 0, false, runs[0].t0, &[], smoothing_s),
    }))
}

/// Writes the bounds file: every input channel, the bounds and best-fit channels, and the
/// typed prediction records.
#[allow(clippy::too_many_arguments)]
fn write_prediction(
    reader: &CampaignReader,
    input: &Path,
    output: &Path,
    m: &Manifest,
    opts: &PredictOptions,
    bname: &str,
    vname: &str,
    shown: &str,
    method: &str,
    parameters: &[(String, f64, f64, f64)],
    outcomes: &[RunOutcome],
    campaign: Option<&CampaignFitRecord>,
) -> Result<(), PredictError> {
    let mut w = CampaignWriter::create(output, &[input.to_path_buf()])?;
    w.copy_from_filtered(reader, |t| {
        !t.starts_with("/bounds/") && !t.starts_with("/fit/")
    })?;
    for (k, sensor) in m.sensors.iter().enumerate() {
        write_sensor_bounds(&mut w, k, sensor, method, outcomes)?;
        write_sensor_fit(&mut w, k, sensor, outcomes)?;
    }
    let models = (bname, vname, shown);
    w.set_metadata(
        "predict",
        predict_metadata(opts, models, method, parameters, outcomes),
    );
    for o in outcomes {
        w.set_metadata(
            &prediction_record_name(&o.record.run_id),
            to_metadata(&o.record),
        );
    }
    if let Some(c) = campaign {
        w.set_metadata(CAMPAIGN_RECORD, to_metadata(c));
    }
    w.finish()?;
    Ok(())
}

/// Sensor `k`'s bounds channel: every run's bounds, in run order.
fn write_sensor_bounds(
    w: &mut CampaignWriter,
    k: usize,
    sensor: &Sensor,
    method: &str,
    outcomes: &[RunOutcome],
) -> Result<(), PredictError> {
    let mut md = BTreeMap::new();
    md.insert("method".into(), method.to_string());
    md.insert(
        "baseline".into(),
        "pre- and post-crossing means of the run added to the bounds".into(),
    );
    let (quantity, unit) = (sensor.kind.quantity(), sensor.kind.si_unit());
    let ch = w.add_bounds_channel(&sensor.id, quantity, unit, md)?;
    let mut all = BoundsSeries::new(&sensor.id, quantity, unit);
    for o in outcomes {
        let b = &o.bounds[k];
        all.log_time.extend_from_slice(&b.log_time);
        all.midpoint.extend_from_slice(&b.midpoint);
        all.lower.extend_from_slice(&b.lower);
        all.upper.extend_from_slice(&b.upper);
    }
    w.write_bounds_series(ch, &all)?;
    Ok(())
}

/// Sensor `k`'s in-box best-fit channel: every run's fitted history, in run order.
fn write_sensor_fit(
    w: &mut CampaignWriter,
    k: usize,
    sensor: &Sensor,
    outcomes: &[RunOutcome],
) -> Result<(), PredictError> {
    let mut md = BTreeMap::new();
    md.insert("sensor_id".into(), sensor.id.clone());
    md.insert("unit".into(), sensor.kind.si_unit().into());
    md.insert(
        "what".into(),
        "in-box best fit (model + fitted zero offset and drift)".into(),
    );
    let fch = w.add_channel(
        &crate::store::fit_topic(&sensor.id, sensor.kind.quantity()),
        crate::store::schemas::MessageSchema::SensorSample,
        md,
    )?;
    let mut seq = 0u32;
    for o in outcomes {
        let (ts, vs) = &o.fitted[k];
        for (t, v) in ts.iter().zip(vs) {
            w.write_sensor_sample(fch, *t, seq, *v, 0)?;
            seq += 1;
        }
    }
    Ok(())
}

/// The `predict` metadata record: the method, program, input, time step, road, options,
/// models `(bridge, vehicle, input shown)`, runs and the parameters' intervals.
fn predict_metadata(
    opts: &PredictOptions,
    (bname, vname, shown): (&str, &str, &str),
    method: &str,
    parameters: &[(String, f64, f64, f64)],
    outcomes: &[RunOutcome],
) -> BTreeMap<String, String> {
    let mut md = BTreeMap::new();
    md.insert("method".into(), method.to_string());
    md.insert(
        "program".into(),
        format!("bridgebounds {}", env!("CARGO_PKG_VERSION")),
    );
    md.insert("input".into(), shown.to_string());
    md.insert(
        "dt".into(),
        match opts.dt_set {
            Some(dt) => format!("{dt} s"),
            None => format!("auto (finest {} s; each run's step in its record)", opts.dt),
        },
    );
    md.insert("dt_s".into(), format!("{}", opts.dt));
    md.insert("road".into(), opts.road.describe());
    for o in outcomes {
        md.insert(
            format!("time_step.{}", o.record.run_id),
            o.record.time_step.clone(),
        );
    }
    md.insert(
        "subintervals".into(),
        opts.subintervals.clone().unwrap_or_else(|| "none".into()),
    );
    md.insert("model_error".into(), format!("{}", opts.model_error));
    md.insert("bridge_model".into(), bname.to_string());
    md.insert("vehicle_model".into(), vname.to_string());
    md.insert(
        "runs".into(),
        outcomes
            .iter()
            .map(|r| r.record.run_id.as_str())
            .collect::<Vec<_>>()
            .join(","),
    );
    for (name, mid, lo, hi) in parameters {
        md.insert(
            format!("parameter.{name}"),
            format!("midpoint={mid:e} lower={lo:e} upper={hi:e}"),
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn road_choices_parse() {
        assert_eq!(RoadChoice::parse("smooth", 1), Some(RoadChoice::Smooth));
        assert_eq!(RoadChoice::parse("profile", 1), Some(RoadChoice::Measured));
        assert_eq!(
            RoadChoice::parse("iso:C", 9),
            Some(RoadChoice::Iso {
                class: IsoClass::C,
                seed: 9
            })
        );
        assert_eq!(RoadChoice::parse("iso:Z", 1), None);
        assert_eq!(RoadChoice::parse("B", 1), None);
        let d = RoadChoice::Iso {
            class: IsoClass::B,
            seed: 4,
        }
        .describe();
        assert!(
            d.contains("class B") && d.contains("road_seed = 4") && d.contains("this sample"),
            "{d}"
        );
    }

    #[test]
    fn missing_profile_samples_are_filled_between_neighbours() {
        let xs = [0.0, 1.0, 2.0, 3.0, 4.0];
        let mut es = [f64::NAN, 1.0, f64::NAN, 3.0, f64::NAN];
        assert_eq!(fill_missing(&xs, &mut es), Some(3));
        assert_eq!(es, [1.0, 1.0, 2.0, 3.0, 3.0]);
        let mut one = [f64::NAN, 1.0];
        assert_eq!(fill_missing(&xs[..2], &mut one), None);
    }

    #[test]
    fn a_record_ending_early_is_said_with_where_the_vehicle_is() {
        let run = RunRecord {
            id: "r".into(),
            lane: String::new(),
            lane_y: 0.0,
            direction: Direction::IncreasingX,
            speed: 17.88,
            start: String::new(),
            start_ns: 0,
            end_ns: 6_000_000_000,
            entry_time_ns: None,
            description: None,
            files: vec![],
            missing_sensors: vec![],
            sensors: BTreeMap::new(),
        };
        let ch = |last: f64| fit::Channel {
            t: vec![0.0, last],
            y: vec![0.0, 0.0],
            sigma: 0.0,
            model_error: 0.0,
        };
        let on = record_ends_early(&run, &[ch(6.0)], 6.8, 8.3).unwrap();
        assert!(
            on.contains("still on the bridge") && on.contains("0.80 s before"),
            "{on}"
        );
        let tail = record_ends_early(&run, &[ch(7.5)], 6.8, 8.3).unwrap();
        assert!(tail.contains("free vibration"), "{tail}");
        assert!(record_ends_early(&run, &[ch(8.3)], 6.8, 8.3).is_none());
    }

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
        let base = include_str!("../../../recordings/cypress-bayou/campaign.toml");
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
