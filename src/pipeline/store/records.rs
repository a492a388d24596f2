//! Typed records that the predict stage hands to the check stage (and to the report and the
//! exporter) through the bounds MCAP file: one [`PredictionRecord`] per run and one
//! [`CampaignFitRecord`] for the campaign, stored as JSON in the metadata records
//! `predict.<run>` and `predict.campaign` under the key `record`.
//!
//! Also the run description of each run (`/run/<id>`, [`RunRecord`]) and the bounds series
//! of a sensor ([`BoundsSeries`]), so that the reader and the writer depend on this module and
//! not on each other.
//!
//! Reader and writer both use these types, so nothing travels as `format!`ed keys. Values are
//! SI; times are ns since the Unix epoch unless a field says seconds. This module knows the
//! layout of the records, not how they are computed.

use crate::campaign::Direction;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Name of the metadata record of a run's prediction.
pub fn prediction_record_name(run_id: &str) -> String {
    format!("predict.{run_id}")
}

/// Name of the metadata record of the campaign-wide fit.
pub const CAMPAIGN_RECORD: &str = "predict.campaign";

/// Key of the JSON record inside a metadata record.
pub const RECORD_KEY: &str = "record";

/// How the entry time of a run was fixed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlignmentSource {
    /// Estimated from the data (no entry time was recorded).
    Estimated,
    /// A recorded entry time, verified (and corrected) by the data.
    RecordedVerified,
    /// A recorded entry time the data could not verify; used as recorded.
    Recorded,
    /// Neither recorded nor identifiable from the data.
    None,
}

impl AlignmentSource {
    /// The name written in the check report (as serialised).
    pub fn as_str(&self) -> &'static str {
        match self {
            AlignmentSource::Estimated => "estimated",
            AlignmentSource::RecordedVerified => "recorded-verified",
            AlignmentSource::Recorded => "recorded",
            AlignmentSource::None => "none",
        }
    }
}

/// The alignment of a run's record with the prediction.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct AlignmentRecord {
    pub source: AlignmentSource,
    /// Entry time used (front axle at the first support).
    pub entry_ns: u64,
    pub recorded_entry_ns: Option<u64>,
    /// Estimated minus recorded entry (s), when both exist.
    pub shift_s: Option<f64>,
    /// Standard uncertainty of the entry time (s).
    #[serde(deserialize_with = "nan_if_null")]
    pub sigma_entry_s: f64,
    /// True / recorded speed, and its standard uncertainty.
    #[serde(deserialize_with = "nan_if_null")]
    pub speed_factor: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub sigma_speed_factor: f64,
    /// Fraction of the measured signal the aligned midpoint prediction explains.
    #[serde(deserialize_with = "nan_if_null")]
    pub explained: f64,
    /// Time tolerance applied to the envelope (s): extremes over t ± this.
    #[serde(deserialize_with = "nan_if_null")]
    pub time_tolerance_s: f64,
    /// Why the alignment cannot be trusted (empty when it can).
    pub problem: String,
}

/// One fitted parameter.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FittedParameter {
    pub name: String,
    #[serde(deserialize_with = "nan_if_null")]
    pub value: f64,
    /// Standard error (NaN when not identifiable).
    #[serde(deserialize_with = "nan_if_null")]
    pub se: f64,
    /// value / midpoint, and its standard error.
    #[serde(deserialize_with = "nan_if_null")]
    pub ratio: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub ratio_se: f64,
    /// The interval, as ratios to the midpoint.
    #[serde(deserialize_with = "nan_if_null")]
    pub ratio_lower: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub ratio_upper: f64,
    pub inside: bool,
    pub identifiable: bool,
    /// Held fixed in this fit (not identifiable from the in-box fit).
    pub fixed: bool,
}

/// A fit of the interval parameters to a run (or to the campaign).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FitRecord {
    /// Constrained to the interval box (falsification) or free (calibration).
    pub in_box: bool,
    pub converged: bool,
    pub iterations: usize,
    pub solves: usize,
    pub parameters: Vec<FittedParameter>,
    /// Fitted entry time minus the alignment's (s), and the fitted speed factor.
    #[serde(deserialize_with = "nan_if_null")]
    pub entry_shift_s: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub speed_factor: f64,
    /// Per sensor (in manifest order): largest and RMS |measured − fitted| (SI).
    #[serde(deserialize_with = "nans_if_null")]
    pub max_residual: Vec<f64>,
    #[serde(deserialize_with = "nans_if_null")]
    pub rms_residual: Vec<f64>,
    /// Per sensor: the largest |residual| of the quasi-static part (moving average over
    /// `smoothing_s`), what the falsification compares with the tolerance.
    #[serde(deserialize_with = "nans_if_null")]
    pub quasi_static_residual: Vec<f64>,
    /// Per sensor: the fitted model's quasi-static peak over its raw peak, and the samples
    /// per smoothing window; they scale the tolerance of the quasi-static residual.
    #[serde(deserialize_with = "nans_if_null")]
    pub quasi_static_scale: Vec<f64>,
    #[serde(deserialize_with = "nans_if_null")]
    pub window_samples: Vec<f64>,
    #[serde(deserialize_with = "nan_if_null")]
    pub smoothing_s: f64,
    /// What the data determine of the parameters (rank of their information).
    #[serde(default)]
    pub identifiability: IdentifiabilityRecord,
}

/// How many independent combinations of the free parameters the data determine better than
/// the intervals (a standard error below one half-width), and the combinations they do not.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct IdentifiabilityRecord {
    pub rank: usize,
    pub free: usize,
    pub weak: Vec<WeakDirectionRecord>,
}

/// A combination of parameters the data do not determine.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct WeakDirectionRecord {
    /// Standard error along the combination, in interval half-widths (null: the
    /// sensitivities are linearly dependent, no information at all).
    #[serde(deserialize_with = "nan_if_null")]
    pub se: f64,
    /// (parameter, weight) of the unit direction, largest first.
    pub parameters: Vec<(String, f64)>,
}

impl WeakDirectionRecord {
    /// `0.71·girder.E + 0.70·tyres (± 2.3 half-widths)`.
    pub fn describe(&self) -> String {
        let terms: Vec<String> = self
            .parameters
            .iter()
            .enumerate()
            .map(|(k, (n, w))| match (k, *w < 0.0) {
                (0, _) => format!("{w:.2}·{n}"),
                (_, true) => format!("− {:.2}·{n}", -w),
                (_, false) => format!("+ {w:.2}·{n}"),
            })
            .collect();
        let se = if self.se.is_finite() {
            format!("± {:.1} half-widths", self.se)
        } else {
            "no information".to_string()
        };
        format!("{} ({se})", terms.join(" "))
    }
}

/// What predict found for one sensor in one run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SensorPredictionRecord {
    pub sensor_id: String,
    pub quantity: String,
    /// Peak bounds used by the check (baseline at the peak added), and the midpoint peak.
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_lower: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_upper: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_midpoint: f64,
    /// +1 the peak is a maximum, −1 a minimum.
    #[serde(deserialize_with = "nan_if_null")]
    pub peak_sign: f64,
    /// The expansion's (outer) peak bounds and the gap to the attained ones (fraction of
    /// the peak).
    #[serde(deserialize_with = "nan_if_null")]
    pub outer_peak_lower: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub outer_peak_upper: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub refinement_gap: f64,
    /// Baseline: the pre-crossing mean, and post − pre (drift), SI.
    #[serde(deserialize_with = "nan_if_null")]
    pub baseline_offset: f64,
    pub drift: Option<f64>,
    pub pre_samples: usize,
    pub post_samples: usize,
    /// Noise standard deviation (SI) and where it came from (`manifest`, `pre-crossing`,
    /// `post-crossing`, `none`).
    #[serde(deserialize_with = "nan_if_null")]
    pub noise_sigma: f64,
    pub noise_source: String,
    /// Model error (SI): the declared fraction times |peak midpoint|.
    #[serde(deserialize_with = "nan_if_null")]
    pub model_error: f64,
    /// Samples of the sensor in the run.
    pub samples: usize,
    /// When the midpoint's peak is, ns of the store (none in a bounds file written before
    /// 2026-12-23): the check refuses to judge a sensor whose samples do not reach it.
    #[serde(default)]
    pub peak_ns: Option<u64>,
}

/// What predict found for one run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PredictionRecord {
    pub run_id: String,
    /// `refined` (the default), `iam`, or `iam+subintervals (…)`.
    pub method: String,
    pub alignment: AlignmentRecord,
    /// Crossing window covered by the bounds, and the last axle leaving the bridge (ns).
    pub window_ns: (u64, u64),
    pub exit_ns: u64,
    #[serde(deserialize_with = "nan_if_null")]
    pub speed_recorded: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub speed_used: f64,
    pub solves: usize,
    /// The refinement's outer estimate (split of the box) and whether the inner bound is
    /// exact for a monotone response.
    pub refinement_split: String,
    pub refinement_exact: bool,
    pub sensors: Vec<SensorPredictionRecord>,
    pub fit_in_box: Option<FitRecord>,
    pub fit_free: Option<FitRecord>,
    /// Declared model error (fraction of each channel's predicted peak).
    #[serde(deserialize_with = "nan_if_null")]
    pub model_error_fraction: f64,
    /// Why this run cannot be judged (empty when it can).
    pub cannot_judge: String,
    pub notes: Vec<String>,
    /// The road the crossing was solved on (measured, smooth, or an ISO class with its
    /// seed); empty in files written before it was recorded.
    #[serde(default)]
    pub road: String,
    /// The time step and how it was chosen (`1.040 ms (auto: …)`).
    #[serde(default)]
    pub time_step: String,
}

/// The campaign-wide fit: the bridge parameters shared by every run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CampaignFitRecord {
    pub runs: Vec<String>,
    pub fit: FitRecord,
}

/// Wraps a record as a metadata map.
pub fn to_metadata<T: Serialize>(record: &T) -> BTreeMap<String, String> {
    let mut md = BTreeMap::new();
    md.insert(
        RECORD_KEY.to_string(),
        serde_json::to_string(record).unwrap_or_else(|_| "null".into()),
    );
    md
}

/// Reads a record back from a metadata map; `Err` names what is wrong.
pub fn from_metadata<T: for<'de> Deserialize<'de>>(
    md: &BTreeMap<String, String>,
) -> Result<T, String> {
    let text = md
        .get(RECORD_KEY)
        .ok_or_else(|| format!("no `{RECORD_KEY}` entry"))?;
    serde_json::from_str(text).map_err(|e| format!("the `{RECORD_KEY}` entry does not parse: {e}"))
}

/// serde_json writes NaN and ±∞ as `null`; read `null` back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn nans_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?
        .into_iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect())
}

/// One raw file of a run, as recorded in the run description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunFileRecord {
    pub path: String,
    pub format: String,
}

/// Sample and flag counts of one sensor in one run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSensorQuality {
    pub samples: u64,
    pub gaps: u64,
    pub nan: u64,
    pub inf: u64,
    pub out_of_range: u64,
    pub first_ns: u64,
    pub last_ns: u64,
}

/// A run description (`/run/<id>`, `schemas/run.json`). Times are ns since the Unix epoch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    pub id: String,
    /// Lane name, or empty when the manifest gave a position.
    pub lane: String,
    /// Deck y of the lane centreline, m.
    pub lane_y: f64,
    /// Written `increasing-x` or `decreasing-x`.
    pub direction: Direction,
    /// m/s.
    pub speed: f64,
    /// RFC 3339.
    pub start: String,
    pub start_ns: u64,
    /// Time of the last sample of the run.
    pub end_ns: u64,
    /// Recorded bridge entry time, if given.
    pub entry_time_ns: Option<u64>,
    #[serde(default)]
    pub description: Option<String>,
    pub files: Vec<RunFileRecord>,
    pub missing_sensors: Vec<String>,
    pub sensors: BTreeMap<String, RunSensorQuality>,
}

/// Predicted bounds of one sensor (`/bounds/<id>/<quantity>`), SI.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BoundsSeries {
    pub sensor_id: String,
    pub quantity: String,
    pub unit: String,
    pub log_time: Vec<u64>,
    pub midpoint: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl BoundsSeries {
    /// An empty series.
    pub fn new(sensor_id: &str, quantity: &str, unit: &str) -> Self {
        BoundsSeries {
            sensor_id: sensor_id.into(),
            quantity: quantity.into(),
            unit: unit.into(),
            ..Default::default()
        }
    }

    /// Appends one sample.
    pub fn push(&mut self, t: u64, midpoint: f64, lower: f64, upper: f64) {
        self.log_time.push(t);
        self.midpoint.push(midpoint);
        self.lower.push(lower);
        self.upper.push(upper);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_names_are_the_serialised_ones() {
        use AlignmentSource::*;
        for a in [Estimated, RecordedVerified, Recorded, None] {
            assert_eq!(serde_json::to_value(a).unwrap(), a.as_str());
        }
    }

    #[test]
    fn non_finite_values_survive_the_round_trip_as_nan() {
        let r = FittedParameter {
            name: "girder.E".into(),
            value: 2.0e10,
            se: f64::NAN,
            ratio: 0.8,
            ratio_se: f64::INFINITY,
            ratio_lower: 0.853,
            ratio_upper: 1.147,
            inside: false,
            identifiable: false,
            fixed: false,
        };
        let md = to_metadata(&r);
        let back: FittedParameter = from_metadata(&md).unwrap();
        assert!(back.se.is_nan() && back.ratio_se.is_nan());
        assert_eq!(back.ratio, 0.8);
        assert!(from_metadata::<FittedParameter>(&BTreeMap::new())
            .unwrap_err()
            .contains("record"));
    }
}
