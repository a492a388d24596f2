//! Road profiles: roughness PSDs, random profile synthesis with correlated parallel wheel
//! tracks, measured profiles resampled to wheel paths, and the two summary numbers engineers
//! quote for a road (the International Roughness Index and the ISO 8608 class).
//!
//! * [`RoughnessPsd`] — ISO 8608 classes, the single-slope power law of Huang / Deng & Cai
//!   and the two-slope Dodds & Robson form, as one-sided displacement PSDs G(n) in m³/cycle
//!   (∫ G dn = variance) over the spatial frequency n in cycle/m.
//! * [`synthesize`] — stationary Gaussian profiles by the spectral representation, evaluated
//!   with one inverse FFT per pair of tracks; tracks are correlated by the isotropic-surface
//!   [`coherence`]. An explicit seed gives bit-identical output.
//! * [`RoadProfile`] — one or more parallel tracks on a common distance grid, queried by
//!   [`RoadProfile::at`] for the elevation and slope under a wheel at (x, y).
//! * [`iri`] and [`iso_class`] — ASTM E1926 IRI and an ISO 8608 class estimate.
//!
//! SI units throughout: metres and cycles per metre; the IRI is returned in m/km.
//! This module knows nothing of files, of the bridge or of time stepping: it deals in
//! elevations along a distance axis, and the callers (`ingest`, `dynamics`) convert.
//!
//! One file per topic, each with its tests: `spectrum` (ISO classes and PSDs), `profile`
//! (tracks, the road a crossing sees), `synthesis` (spectral representation), `coherence`,
//! `iri`, `iso` (the class estimate). This file holds what they share: the constants, the
//! error type, the input checks and the imports (`use super::*` in each).

use nalgebra::{SMatrix, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustfft::num_complex::Complex64;
use rustfft::FftPlannerScalar;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};
use std::fmt;
use std::str::FromStr;

/// ISO 8608 reference spatial frequency n0 (cycle/m).
pub const ISO_N0: f64 = 0.1;
/// ISO 8608 waviness (the exponent of the single-slope PSD).
pub const ISO_WAVINESS: f64 = 2.0;
/// Reference frequency of the Huang / Deng & Cai power law, n0 = 1/(2π) cycle/m.
pub const POWER_LAW_N0: f64 = 1.0 / (2.0 * PI);
/// IRI reference speed, 80 km/h in m/s.
pub const IRI_SPEED: f64 = 80.0 / 3.6;
/// IRI moving-average (tyre footprint) base length (m).
pub const IRI_BASE_LENGTH: f64 = 0.25;
/// IRI initialisation length (m): the state starts from the mean slope over it.
pub const IRI_INIT_LENGTH: f64 = 11.0;
/// Spatial-frequency band (cycle/m) over which [`iso_class`] fits Gd(n0).
pub const ISO_FIT_BAND: (f64, f64) = (0.011, 2.83);

/// Largest FFT [`synthesize`] will allocate (2²⁴ complex points, 256 MiB per pair of
/// tracks).
const MAX_FFT_LEN: usize = 1 << 24;

/// The one error type of the road module. Every message names the field or quantity and
/// what was expected.
#[derive(Debug, Clone, thiserror::Error)]
pub enum RoadError {
    /// A scalar input outside its valid range.
    #[error("road: `{field}` must be {expected}, found {found}")]
    Invalid {
        field: String,
        expected: &'static str,
        found: String,
    },
    /// A roughness name that [`RoughnessPsd::from_name`] does not know.
    #[error(
        "road: unknown roughness `{name}`: expected one of A, B, C, D, E, F, G, H \
         (ISO 8608 classes, any case) or very-good, good, average, poor"
    )]
    UnknownRoughness { name: String },
    /// A string that is not an ISO 8608 class letter.
    #[error("road: unknown ISO 8608 class `{name}`: expected one of A, B, C, D, E, F, G, H")]
    UnknownIsoClass { name: String },
    /// A NaN or infinite sample.
    #[error("road: {what}: sample {index} is {value}, expected a finite elevation (m)")]
    NonFinite {
        what: String,
        index: usize,
        value: f64,
    },
    /// A track whose sample count differs from the first track's.
    #[error(
        "road: track `{track}` has {found} samples, expected {expected} \
         (all tracks share one distance grid)"
    )]
    TrackLength {
        track: String,
        found: usize,
        expected: usize,
    },
    /// Two tracks at the same lateral offset.
    #[error(
        "road: tracks {first} and {second} both have lateral offset {offset} m; \
         lateral offsets must be distinct"
    )]
    DuplicateOffset {
        first: usize,
        second: usize,
        offset: f64,
    },
    /// A profile too short for the requested analysis.
    #[error(
        "road: {what} is {found_m} m long ({samples} samples), at least {required_m} m is needed"
    )]
    TooShort {
        what: &'static str,
        found_m: f64,
        samples: usize,
        required_m: f64,
    },
    /// A synthesis grid that would need an unreasonably large FFT.
    #[error(
        "road: synthesis would need an FFT of {needed} points (length {length} m, dx {dx} m, \
         band.n_min {n_min} cycle/m), more than the limit {limit}; increase dx or band.n_min"
    )]
    TooLarge {
        needed: f64,
        length: f64,
        dx: f64,
        n_min: f64,
        limit: usize,
    },
}

fn invalid(
    field: impl Into<String>,
    expected: &'static str,
    found: impl fmt::Display,
) -> RoadError {
    RoadError::Invalid {
        field: field.into(),
        expected,
        found: found.to_string(),
    }
}

fn check_positive(field: &str, v: f64) -> Result<(), RoadError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, "positive and finite", v))
    }
}

fn check_finite(field: &str, v: f64) -> Result<(), RoadError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, "finite", v))
    }
}

fn check_samples(what: &str, elevation: &[f64]) -> Result<(), RoadError> {
    match elevation.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(RoadError::NonFinite {
            what: what.to_string(),
            index,
            value: elevation[index],
        }),
        None => Ok(()),
    }
}

/// Number of grid points x0 + i·dx, i = 0..n−1, that cover `length` (at least 2).
fn sample_count(length: f64, dx: f64) -> usize {
    let intervals = (length / dx - 1e-9).ceil().max(1.0);
    intervals as usize + 1
}

mod coherence;
mod iri;
mod iso;
mod profile;
mod spectrum;
mod synthesis;

pub use coherence::*;
pub use iri::*;
pub use iso::*;
pub use profile::*;
pub use spectrum::*;
pub use synthesis::*;

/// Helpers the tests of every topic share.
#[cfg(test)]
mod test_support {
    pub fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    pub fn mean_square(v: &[f64]) -> f64 {
        v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64
    }
}
