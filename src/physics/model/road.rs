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

// ---------------------------------------------------------------------------------------
// ISO classes and PSDs
// ---------------------------------------------------------------------------------------

/// ISO 8608 road class, A (very good) to H (very poor).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum IsoClass {
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    H,
}

impl IsoClass {
    /// All classes, best first.
    pub const ALL: [IsoClass; 8] = [
        IsoClass::A,
        IsoClass::B,
        IsoClass::C,
        IsoClass::D,
        IsoClass::E,
        IsoClass::F,
        IsoClass::G,
        IsoClass::H,
    ];

    /// 0 for A … 7 for H.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Geometric-mean Gd(n0) of the class (m³): 16e-6 · 4^k, i.e. A 16e-6 … H 262144e-6.
    pub fn gd_mean(self) -> f64 {
        16e-6 * 4f64.powi(self.index() as i32)
    }

    /// Nominal class limits [lower, upper) of Gd(n0) (m³): 2^(2k+3)·1e-6 to 2^(2k+5)·1e-6.
    /// [`IsoClass::from_gd`] treats A as open below and H as open above.
    pub fn gd_limits(self) -> (f64, f64) {
        let m = self.gd_mean();
        (m / 2.0, m * 2.0)
    }

    /// The class whose [lower, upper) limits contain `gd` (m³); below 32e-6 is A, from
    /// 131072e-6 up is H.
    pub fn from_gd(gd: f64) -> IsoClass {
        IsoClass::ALL
            .iter()
            .copied()
            .find(|c| gd < c.gd_limits().1)
            .unwrap_or(IsoClass::H)
    }
}

impl fmt::Display for IsoClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = ["A", "B", "C", "D", "E", "F", "G", "H"][self.index()];
        f.write_str(s)
    }
}

impl FromStr for IsoClass {
    type Err = RoadError;
    /// "A".."H", case-insensitive, surrounding whitespace ignored.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        IsoClass::ALL
            .iter()
            .copied()
            .find(|c| c.to_string().eq_ignore_ascii_case(t))
            .ok_or_else(|| RoadError::UnknownIsoClass {
                name: s.to_string(),
            })
    }
}

/// Road roughness as a one-sided displacement PSD G(n) (m³/cycle, n in cycle/m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum RoughnessPsd {
    /// ISO 8608: Gd(n) = Gd(n0) (n/n0)^-w, n0 = 0.1 cycle/m, w = 2, with the class's
    /// geometric-mean Gd(n0) (A 16e-6, B 64e-6, … H 262144e-6 m³).
    Iso8608 { class: IsoClass },
    /// Single-slope power law, the form of Huang / Deng & Cai: g0 (m³/cycle) at n0
    /// (cycle/m; n0 = 1/(2π) in that literature), exponent w.
    PowerLaw { g0: f64, n0: f64, w: f64 },
    /// Dodds & Robson two-slope form: g0 at n0, exponent w1 for n ≤ n0 and w2 above.
    DoddsRobson { g0: f64, n0: f64, w1: f64, w2: f64 },
}

impl RoughnessPsd {
    /// "A".."H" (ISO 8608 classes, case-insensitive) or "very-good" / "good" / "average" /
    /// "poor" (Huang / Deng & Cai power law with n0 = 1/(2π), w = 2 and g0 = 5e-6, 20e-6,
    /// 80e-6, 256e-6 m³/cycle). Case, '-', '_' and spaces are ignored in the word names,
    /// so "very_good", "verygood" and "Very Good" are accepted too.
    pub fn from_name(name: &str) -> Result<Self, RoadError> {
        if let Ok(class) = name.parse::<IsoClass>() {
            return Ok(RoughnessPsd::Iso8608 { class });
        }
        let key: String = name
            .chars()
            .filter(|c| !matches!(c, '-' | '_' | ' ' | '\t'))
            .collect::<String>()
            .to_ascii_lowercase();
        let g0 = match key.as_str() {
            "verygood" => 5e-6,
            "good" => 20e-6,
            "average" => 80e-6,
            "poor" => 256e-6,
            _ => {
                return Err(RoadError::UnknownRoughness {
                    name: name.to_string(),
                })
            }
        };
        Ok(RoughnessPsd::PowerLaw {
            g0,
            n0: POWER_LAW_N0,
            w: 2.0,
        })
    }

    /// Checks that the coefficients are usable: g0 and n0 positive and finite, exponents
    /// finite.
    pub fn validate(&self) -> Result<(), RoadError> {
        match *self {
            RoughnessPsd::Iso8608 { .. } => Ok(()),
            RoughnessPsd::PowerLaw { g0, n0, w } => {
                check_positive("psd.g0", g0)?;
                check_positive("psd.n0", n0)?;
                check_finite("psd.w", w)
            }
            RoughnessPsd::DoddsRobson { g0, n0, w1, w2 } => {
                check_positive("psd.g0", g0)?;
                check_positive("psd.n0", n0)?;
                check_finite("psd.w1", w1)?;
                check_finite("psd.w2", w2)
            }
        }
    }

    /// One-sided displacement PSD G(n) in m³/cycle, so that ∫ G dn = variance.
    /// Zero for n ≤ 0 (the power laws have no finite DC value; profiles carry no mean).
    pub fn density(&self, n: f64) -> f64 {
        if n.is_nan() {
            return f64::NAN;
        }
        if n <= 0.0 {
            return 0.0;
        }
        match *self {
            RoughnessPsd::Iso8608 { class } => class.gd_mean() * (n / ISO_N0).powf(-ISO_WAVINESS),
            RoughnessPsd::PowerLaw { g0, n0, w } => g0 * (n / n0).powf(-w),
            RoughnessPsd::DoddsRobson { g0, n0, w1, w2 } => {
                let w = if n <= n0 { w1 } else { w2 };
                g0 * (n / n0).powf(-w)
            }
        }
    }

    /// ∫ G dn over [a, b] (m²), in closed form. Zero when b ≤ a; the part of [a, b] at
    /// n ≤ 0 contributes nothing.
    pub fn integral(&self, a: f64, b: f64) -> f64 {
        let a = a.max(0.0);
        if b.is_nan() || b <= a {
            return 0.0;
        }
        match *self {
            RoughnessPsd::Iso8608 { class } => {
                power_law_integral(class.gd_mean(), ISO_N0, ISO_WAVINESS, a, b)
            }
            RoughnessPsd::PowerLaw { g0, n0, w } => power_law_integral(g0, n0, w, a, b),
            RoughnessPsd::DoddsRobson { g0, n0, w1, w2 } => {
                let low = if a < n0 {
                    power_law_integral(g0, n0, w1, a, b.min(n0))
                } else {
                    0.0
                };
                let high = if b > n0 {
                    power_law_integral(g0, n0, w2, a.max(n0), b)
                } else {
                    0.0
                };
                low + high
            }
        }
    }

    /// Variance σ² (m²) of a profile band-limited to `band`: ∫ G dn over the band.
    pub fn variance(&self, band: Band) -> f64 {
        self.integral(band.n_min, band.n_max)
    }
}

/// ∫_a^b g0 (n/n0)^-w dn for 0 ≤ a < b, stable near w = 1 and for a = 0 when w < 1.
fn power_law_integral(g0: f64, n0: f64, w: f64, a: f64, b: f64) -> f64 {
    // Substitute u = n/n0: g0·n0·∫ u^-w du = g0·n0·[u^p/p], p = 1 − w.
    let p = 1.0 - w;
    let (ua, ub) = (a / n0, b / n0);
    if ua == 0.0 {
        return if p > 0.0 {
            g0 * n0 * ub.powf(p) / p
        } else {
            f64::INFINITY
        };
    }
    let (la, lb) = (ua.ln(), ub.ln());
    let dl = lb - la;
    let core = if p == 0.0 {
        dl
    } else {
        // u_a^p · (e^{p·Δl} − 1)/p without cancellation for small p.
        (p * dl).exp_m1() / p
    };
    g0 * n0 * (p * la).exp() * core
}

/// Spatial-frequency band used for synthesis (cycle/m); the default is [0.01, 4].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Band {
    pub n_min: f64,
    pub n_max: f64,
}

impl Default for Band {
    fn default() -> Self {
        Band {
            n_min: 0.01,
            n_max: 4.0,
        }
    }
}

impl Band {
    /// 0 < n_min < n_max, both finite.
    pub fn validate(&self) -> Result<(), RoadError> {
        check_positive("band.n_min", self.n_min)?;
        check_positive("band.n_max", self.n_max)?;
        if self.n_max <= self.n_min {
            return Err(invalid(
                "band.n_max",
                "greater than band.n_min",
                format!("{} (n_min {})", self.n_max, self.n_min),
            ));
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// Profiles
// ---------------------------------------------------------------------------------------

/// One longitudinal elevation track of a profile, sampled at x0 + i·dx.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Track {
    /// Label, e.g. "left" or "y+0.900".
    pub name: String,
    /// Transverse position relative to the vehicle path's centre line (m, +y to the left).
    pub lateral_offset: f64,
    /// Elevations (m) at x0 + i·dx.
    pub elevation: Vec<f64>,
}

impl Track {
    /// Elevation and slope of this track at grid coordinate u = (x − x0)/dx, from the
    /// Catmull–Rom cubic (see [`RoadProfile::at`]); flat outside the samples.
    fn cubic_at(&self, u: f64, dx: f64) -> (f64, f64) {
        let e = &self.elevation;
        let n = e.len();
        match n {
            0 => return (0.0, 0.0),
            1 => return (e[0], 0.0),
            _ => {}
        }
        if u.is_nan() {
            return (f64::NAN, f64::NAN);
        }
        if u <= 0.0 {
            return if u == 0.0 {
                (e[0], (e[1] - e[0]) / dx)
            } else {
                (e[0], 0.0)
            };
        }
        let last = (n - 1) as f64;
        if u >= last {
            return if u == last {
                (e[n - 1], (e[n - 1] - e[n - 2]) / dx)
            } else {
                (e[n - 1], 0.0)
            };
        }
        let i = (u.floor() as usize).min(n - 2);
        let t = u - i as f64;
        let (p0, p1) = (e[i], e[i + 1]);
        // Tangents per grid interval: central differences inside, one-sided at the ends.
        let m0 = if i == 0 {
            p1 - p0
        } else {
            0.5 * (p1 - e[i - 1])
        };
        let m1 = if i + 2 == n {
            p1 - p0
        } else {
            0.5 * (e[i + 2] - p0)
        };
        let (t2, t3) = (t * t, t * t * t);
        let value = (2.0 * t3 - 3.0 * t2 + 1.0) * p0
            + (t3 - 2.0 * t2 + t) * m0
            + (-2.0 * t3 + 3.0 * t2) * p1
            + (t3 - t2) * m1;
        let dvalue = (6.0 * t2 - 6.0 * t) * p0
            + (3.0 * t2 - 4.0 * t + 1.0) * m0
            + (-6.0 * t2 + 6.0 * t) * p1
            + (3.0 * t2 - 2.0 * t) * m1;
        (value, dvalue / dx)
    }

    /// Piecewise-linear elevation at grid coordinate u, flat outside the samples.
    fn linear_at(&self, u: f64) -> f64 {
        let e = &self.elevation;
        let n = e.len();
        if n == 0 {
            return 0.0;
        }
        if u <= 0.0 {
            return e[0];
        }
        if u >= (n - 1) as f64 {
            return e[n - 1];
        }
        let i = (u.floor() as usize).min(n - 2);
        let t = u - i as f64;
        e[i] + t * (e[i + 1] - e[i])
    }
}

/// A road profile with one or more parallel tracks on a common distance grid x0 + i·dx.
///
/// `lateral_offset` of a track is its transverse position relative to the vehicle path's
/// centre line (m, +y to the left, e.g. −0.9 and +0.9). Tracks may be in any order.
/// The fields are public for plain-data hand-off; [`RoadProfile::new`] (and
/// [`RoadProfile::validate`]) check the invariants.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoadProfile {
    /// Distance of the first sample (m).
    pub x0: f64,
    /// Sample spacing (m).
    pub dx: f64,
    pub tracks: Vec<Track>,
}

impl RoadProfile {
    /// A smooth road: one track "flat" at lateral offset 0 with zero elevation, covering
    /// [x0, x0 + length] (rounded up to whole dx, at least two samples).
    ///
    /// # Panics
    /// If `dx` is not positive and finite, or `x0`/`length` are not finite.
    pub fn flat(x0: f64, length: f64, dx: f64) -> Self {
        assert!(dx.is_finite() && dx > 0.0, "RoadProfile::flat: dx = {dx}");
        assert!(
            x0.is_finite() && length.is_finite(),
            "RoadProfile::flat: x0 = {x0}, length = {length}"
        );
        let n = sample_count(length.max(0.0), dx);
        RoadProfile {
            x0,
            dx,
            tracks: vec![Track {
                name: "flat".to_string(),
                lateral_offset: 0.0,
                elevation: vec![0.0; n],
            }],
        }
    }

    /// A validated profile: dx positive and finite, x0 finite, at least one track, all
    /// tracks of equal length ≥ 2 with finite values, distinct finite lateral offsets.
    pub fn new(x0: f64, dx: f64, tracks: Vec<Track>) -> Result<Self, RoadError> {
        let p = RoadProfile { x0, dx, tracks };
        p.validate()?;
        Ok(p)
    }

    /// Checks the invariants listed at [`RoadProfile::new`].
    pub fn validate(&self) -> Result<(), RoadError> {
        check_finite("profile.x0", self.x0)?;
        check_positive("profile.dx", self.dx)?;
        let first = self
            .tracks
            .first()
            .ok_or_else(|| invalid("profile.tracks", "at least one track", "none"))?;
        let expected = first.elevation.len();
        if expected < 2 {
            return Err(RoadError::TrackLength {
                track: first.name.clone(),
                found: expected,
                expected: 2,
            });
        }
        for (i, t) in self.tracks.iter().enumerate() {
            check_finite(
                &format!("track `{}`.lateral_offset", t.name),
                t.lateral_offset,
            )?;
            if t.elevation.len() != expected {
                return Err(RoadError::TrackLength {
                    track: t.name.clone(),
                    found: t.elevation.len(),
                    expected,
                });
            }
            check_samples(&format!("track `{}` elevation", t.name), &t.elevation)?;
            for (j, u) in self.tracks[..i].iter().enumerate() {
                if u.lateral_offset == t.lateral_offset {
                    return Err(RoadError::DuplicateOffset {
                        first: j,
                        second: i,
                        offset: t.lateral_offset,
                    });
                }
            }
        }
        Ok(())
    }

    /// Number of samples per track.
    pub fn n_samples(&self) -> usize {
        self.tracks.first().map_or(0, |t| t.elevation.len())
    }

    /// Distance of sample i (m).
    pub fn x_at(&self, i: usize) -> f64 {
        self.x0 + i as f64 * self.dx
    }

    /// Length covered by the samples, (n − 1)·dx (m).
    pub fn length(&self) -> f64 {
        self.n_samples().saturating_sub(1) as f64 * self.dx
    }

    /// Distance of the last sample (m).
    pub fn x_end(&self) -> f64 {
        self.x0 + self.length()
    }

    /// Elevation (m) and slope d elevation/dx (m/m) at distance x for a wheel at lateral
    /// offset y.
    ///
    /// Along x each track is interpolated by a Catmull–Rom cubic (cubic Hermite with
    /// central-difference tangents, one-sided at the ends): it passes through the samples,
    /// reproduces straight grades exactly (and quadratics away from the ends), and its
    /// slope is the exact derivative of the returned elevation and continuous, so a
    /// solver's contact velocity v·slope has no jumps at the sample points. Across y the
    /// result is interpolated linearly between the two tracks that bracket y, and clamped
    /// to the outermost track outside their range. Outside [x0, x_end] the profile is
    /// continued flat at the end value with zero slope (at exactly x0 or x_end the slope
    /// is the one-sided end slope). A NaN x or y gives NaNs. O(tracks) per call.
    pub fn at(&self, x: f64, y: f64) -> (f64, f64) {
        if y.is_nan() {
            return (f64::NAN, f64::NAN);
        }
        let u = (x - self.x0) / self.dx;
        let mut lo: Option<&Track> = None;
        let mut hi: Option<&Track> = None;
        for t in &self.tracks {
            let o = t.lateral_offset;
            if o <= y && lo.is_none_or(|l| o > l.lateral_offset) {
                lo = Some(t);
            }
            if o >= y && hi.is_none_or(|h| o < h.lateral_offset) {
                hi = Some(t);
            }
        }
        match (lo, hi) {
            (Some(l), Some(h)) if l.lateral_offset < h.lateral_offset => {
                let w = (y - l.lateral_offset) / (h.lateral_offset - l.lateral_offset);
                let (el, sl) = l.cubic_at(u, self.dx);
                let (eh, sh) = h.cubic_at(u, self.dx);
                (el + w * (eh - el), sl + w * (sh - sl))
            }
            (Some(t), _) | (None, Some(t)) => t.cubic_at(u, self.dx),
            (None, None) => (0.0, 0.0),
        }
    }

    /// The profile resampled by linear interpolation onto x0 + i·dx, covering [x0, x_end]
    /// (the last sample may lie up to one dx beyond x_end, where the profile is flat).
    /// Point resampling does not filter: to go much coarser, [`RoadProfile::smoothed`]
    /// first so the short wavelengths do not alias.
    ///
    /// # Panics
    /// If `dx` is not positive and finite.
    pub fn resampled(&self, dx: f64) -> RoadProfile {
        assert!(
            dx.is_finite() && dx > 0.0,
            "RoadProfile::resampled: dx = {dx}"
        );
        let n = sample_count(self.length(), dx);
        let tracks = self
            .tracks
            .iter()
            .map(|t| Track {
                name: t.name.clone(),
                lateral_offset: t.lateral_offset,
                elevation: (0..n)
                    .map(|i| t.linear_at(i as f64 * dx / self.dx))
                    .collect(),
            })
            .collect();
        RoadProfile {
            x0: self.x0,
            dx,
            tracks,
        }
    }

    /// Moving-average smoothing over a base length (the tyre-patch filter): each sample
    /// becomes the exact mean of the piecewise-linear profile over [x − base/2, x + base/2],
    /// centred (no shift) for any base/dx ratio, with the flat continuation used beyond the
    /// ends. A sinusoid of wavelength λ is attenuated by sin(πb/λ)/(πb/λ). Same grid as
    /// the input; a base ≤ 0 returns the profile unchanged. O(n) per track.
    ///
    /// # Panics
    /// If `base` is NaN or infinite.
    pub fn smoothed(&self, base: f64) -> RoadProfile {
        assert!(base.is_finite(), "RoadProfile::smoothed: base = {base}");
        if base <= 0.0 {
            return self.clone();
        }
        let dx = self.dx;
        let half = 0.5 * base / dx; // half base in grid units
        let tracks = self
            .tracks
            .iter()
            .map(|t| {
                let e = &t.elevation;
                let n = e.len();
                if n < 2 {
                    return t.clone();
                }
                let reference = e[0];
                // cum[i] = ∫_{x0}^{x_i} (r − reference) dx, in units of dx.
                let mut cum = vec![0.0; n];
                for i in 1..n {
                    cum[i] = cum[i - 1] + 0.5 * (e[i - 1] + e[i]) - reference;
                }
                let integral = |u: f64| -> f64 {
                    let last = (n - 1) as f64;
                    if u <= 0.0 {
                        u * (e[0] - reference)
                    } else if u >= last {
                        cum[n - 1] + (u - last) * (e[n - 1] - reference)
                    } else {
                        let i = (u.floor() as usize).min(n - 2);
                        let s = u - i as f64;
                        cum[i] + s * (e[i] - reference) + 0.5 * s * s * (e[i + 1] - e[i])
                    }
                };
                let elevation = (0..n)
                    .map(|i| {
                        let u = i as f64;
                        reference + (integral(u + half) - integral(u - half)) / (2.0 * half)
                    })
                    .collect();
                Track {
                    name: t.name.clone(),
                    lateral_offset: t.lateral_offset,
                    elevation,
                }
            })
            .collect();
        RoadProfile {
            x0: self.x0,
            dx,
            tracks,
        }
    }

    /// The profile with a flat approach prepended so that it starts at or before x_start
    /// (on the same grid: the new x0 is x0 − m·dx, m = ⌈(x0 − x_start)/dx⌉), every track
    /// continued at its first elevation. Returned unchanged if it already starts there.
    ///
    /// # Panics
    /// If `x_start` is not finite.
    pub fn with_lead_in(&self, x_start: f64) -> RoadProfile {
        assert!(
            x_start.is_finite(),
            "RoadProfile::with_lead_in: x_start = {x_start}"
        );
        if x_start >= self.x0 {
            return self.clone();
        }
        let m = ((self.x0 - x_start) / self.dx - 1e-9).ceil().max(1.0) as usize;
        let tracks = self
            .tracks
            .iter()
            .map(|t| {
                let first = t.elevation.first().copied().unwrap_or(0.0);
                let mut elevation = Vec::with_capacity(m + t.elevation.len());
                elevation.resize(m, first);
                elevation.extend_from_slice(&t.elevation);
                Track {
                    name: t.name.clone(),
                    lateral_offset: t.lateral_offset,
                    elevation,
                }
            })
            .collect();
        RoadProfile {
            x0: self.x0 - m as f64 * self.dx,
            dx: self.dx,
            tracks,
        }
    }

    /// IRI (m/km) of every track, in track order (see [`iri`]).
    pub fn iri(&self) -> Result<Vec<f64>, RoadError> {
        self.tracks
            .iter()
            .map(|t| iri(&t.elevation, self.dx))
            .collect()
    }
}

// ---------------------------------------------------------------------------------------
// The road a crossing sees
// ---------------------------------------------------------------------------------------

/// Default base of the tyre-enveloping moving average (m): the IRI's tyre footprint.
pub const TYRE_BASE_M: f64 = 0.25;
/// [`TyreFilter::Auto`] filters profiles sampled at this spacing or finer (m): a 25th of the
/// tyre's contact length, texture resolution rather than unevenness.
pub const TEXTURE_SPACING_M: f64 = 0.01;
/// Longest tyre-filter base accepted (m).
pub const MAX_TYRE_BASE_M: f64 = 5.0;

/// The tyre-enveloping moving average a measured profile gets before a crossing.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum TyreFilter {
    /// [`TYRE_BASE_M`] on profiles sampled every [`TEXTURE_SPACING_M`] or finer.
    #[default]
    Auto,
    /// The profile as sampled.
    Off,
    /// A moving average over this base (m).
    Base(f64),
}

impl TyreFilter {
    /// `auto`, `off`, or a base length of at most 5 m (`250mm`, or `0.3` in m); `None` for
    /// anything else.
    pub fn parse(spec: &str) -> Option<TyreFilter> {
        let s = spec.trim();
        match s {
            "auto" => return Some(TyreFilter::Auto),
            "off" => return Some(TyreFilter::Off),
            _ => {}
        }
        let (num, per_m) = match s.strip_suffix("mm") {
            Some(v) => (v, 1000.0),
            None => (s.strip_suffix('m').unwrap_or(s), 1.0),
        };
        num.trim()
            .parse::<f64>()
            .ok()
            .map(|v| v / per_m)
            .filter(|v| v.is_finite() && *v > 0.0 && *v <= MAX_TYRE_BASE_M)
            .map(TyreFilter::Base)
    }

    /// The base (m) applied to a profile sampled every `dx` m, if any.
    pub fn base_for(self, dx: f64) -> Option<f64> {
        match self {
            TyreFilter::Off => None,
            TyreFilter::Auto => (dx <= TEXTURE_SPACING_M * (1.0 + 1e-9)).then_some(TYRE_BASE_M),
            TyreFilter::Base(b) => Some(b),
        }
    }
}

/// A flat extension of a profile: `flat` (as far as the crossing needs, `Some(None)`) or
/// `flat:LEN` (LEN m, `Some(Some(LEN))`); `None` for anything else.
pub fn parse_flat(spec: &str) -> Option<Option<f64>> {
    let s = spec.trim();
    if s == "flat" {
        return Some(None);
    }
    s.strip_prefix("flat:")
        .and_then(|v| v.trim().trim_end_matches('m').trim().parse::<f64>().ok())
        .filter(|v| v.is_finite() && *v >= 0.0 && *v <= 1e5)
        .map(Some)
}

/// How a measured profile is prepared for a crossing: the tyre filter, and flat roads
/// before and after the samples on request (`Some(None)`: as far as needed).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CrossingRoadOptions {
    pub tyre_filter: TyreFilter,
    pub lead_in: Option<Option<f64>>,
    pub lead_out: Option<Option<f64>>,
}

impl RoadProfile {
    /// The profile as a crossing over x ∈ [`from`, `to`] sees it: tyre-filtered (then
    /// resampled to a tenth of the base when that is coarser), extended flat before and
    /// after on request. Pushes one note per step onto `notes`; `off_hint` says how the
    /// caller turns the filter off (`--tyre-filter off`). Coverage is the caller's check
    /// ([`RoadProfile::x0`], [`RoadProfile::x_end`]).
    pub fn for_crossing(
        self,
        opts: &CrossingRoadOptions,
        from: f64,
        to: f64,
        off_hint: &str,
        notes: &mut Vec<String>,
    ) -> RoadProfile {
        let mut road = self;
        if let Some(b) = opts.tyre_filter.base_for(road.dx) {
            let dx0 = road.dx;
            road = road.smoothed(b);
            let coarse = b / 10.0;
            if coarse > dx0 * (1.0 + 1e-9) {
                road = road.resampled(coarse);
            }
            notes.push(format!(
                "tyre-enveloping moving average over {} mm (the profile is sampled every {} mm, far finer than a tyre's contact length), then sampled every {} mm; {off_hint} feeds the raw profile",
                round_length(b * 1000.0),
                round_length(dx0 * 1000.0),
                round_length(road.dx * 1000.0)
            ));
        }
        if let Some(len) = opts.lead_in {
            let len = len.unwrap_or((road.x0 - from).max(0.0) + road.dx);
            if len > 0.0 {
                let x0 = road.x0;
                road = road.with_lead_in(x0 - len);
                notes.push(format!(
                    "flat lead-in: x = {} to {} m held at the profile's first elevation",
                    round_length(road.x0),
                    round_length(x0)
                ));
            }
        }
        if let Some(len) = opts.lead_out {
            let len = len.unwrap_or((to - road.x_end()).max(0.0) + road.dx);
            let m = (len / road.dx - 1e-9).ceil().max(0.0) as usize;
            if m > 0 {
                let x1 = road.x_end();
                for t in &mut road.tracks {
                    let last = *t.elevation.last().unwrap_or(&0.0);
                    t.elevation.resize(t.elevation.len() + m, last);
                }
                notes.push(format!(
                    "flat lead-out: x = {} to {} m held at the profile's last elevation",
                    round_length(x1),
                    round_length(road.x_end())
                ));
            }
        }
        road
    }

    /// Whether the samples fall short of [`from`, `to`] at the start and at the end.
    pub fn falls_short(&self, from: f64, to: f64) -> (bool, bool) {
        let tol = 1e-6 + 1e-9 * to.abs().max(from.abs());
        (self.x0 > from + tol, self.x_end() < to - tol)
    }
}

// ---------------------------------------------------------------------------------------
// Synthesis
// ---------------------------------------------------------------------------------------

/// The discrete spectrum [`synthesize`] uses: FFT bins k·dn, k = 1 … M/2 − 1, each
/// carrying amplitude A_k = sqrt(2 ∫_bin G dn), the PSD integrated exactly over the bin
/// [k − ½, k + ½]·dn ∩ band. So Σ A_k²/2 equals ∫ G dn over the represented band to
/// rounding, however coarse the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct SpectralGrid {
    /// FFT length M; the synthesized profile is one stretch of a signal with period M·dx.
    pub fft_len: usize,
    /// Sample spacing (m).
    pub dx: f64,
    /// Frequency spacing 1/(M·dx) (cycle/m).
    pub dn: f64,
    /// The band actually represented: n_max is clipped just below the Nyquist frequency
    /// 1/(2 dx) when the requested band reaches beyond it.
    pub band: Band,
    /// FFT bin index k of each line.
    pub bins: Vec<usize>,
    /// Line frequency k·dn (cycle/m).
    pub frequency: Vec<f64>,
    /// Line amplitude A_k (m).
    pub amplitude: Vec<f64>,
}

impl SpectralGrid {
    /// Σ A_k²/2 (m²), the variance of a synthesized track over a full period.
    pub fn variance(&self) -> f64 {
        self.amplitude.iter().map(|a| 0.5 * a * a).sum()
    }
}

/// The spectral lines used to synthesize `length` metres at spacing `dx`.
///
/// The FFT length M is the smallest power of two with M ≥ the number of samples,
/// dn = 1/(M·dx) ≤ band.n_min/4 (so the steep low-frequency end is resolved) and at least
/// 1024 lines in the band. Cost: O(M log M) per track.
pub fn spectral_grid(
    psd: &RoughnessPsd,
    band: Band,
    length: f64,
    dx: f64,
) -> Result<SpectralGrid, RoadError> {
    psd.validate()?;
    band.validate()?;
    check_positive("length", length)?;
    check_positive("dx", dx)?;
    let n_samples = sample_count(length, dx) as f64;
    let m_resolution = 4.0 / (band.n_min * dx);
    let m_lines = 1024.0 / ((band.n_max - band.n_min) * dx);
    let needed = n_samples.max(m_resolution).max(m_lines).max(16.0).ceil();
    if needed > MAX_FFT_LEN as f64 {
        return Err(RoadError::TooLarge {
            needed,
            length,
            dx,
            n_min: band.n_min,
            limit: MAX_FFT_LEN,
        });
    }
    let m = (needed as usize).next_power_of_two();
    let dn = 1.0 / (m as f64 * dx);
    let n_hi = band.n_max.min((m / 2) as f64 * dn - 0.5 * dn);
    if n_hi <= band.n_min {
        return Err(invalid(
            "band.n_min",
            "below the Nyquist frequency 1/(2 dx)",
            format!(
                "{} cycle/m (Nyquist {} cycle/m for dx {dx} m)",
                band.n_min,
                0.5 / dx
            ),
        ));
    }
    let k_first = ((band.n_min / dn + 0.5).floor() as usize).max(1);
    let k_last = ((n_hi / dn + 0.5).ceil() as usize).min(m / 2 - 1);
    let mut grid = SpectralGrid {
        fft_len: m,
        dx,
        dn,
        band: Band {
            n_min: band.n_min,
            n_max: n_hi,
        },
        bins: Vec::new(),
        frequency: Vec::new(),
        amplitude: Vec::new(),
    };
    for k in k_first..=k_last {
        let lo = ((k as f64 - 0.5) * dn).max(band.n_min);
        let hi = ((k as f64 + 0.5) * dn).min(n_hi);
        if hi > lo {
            let var = psd.integral(lo, hi);
            grid.bins.push(k);
            grid.frequency.push(k as f64 * dn);
            grid.amplitude.push((2.0 * var).sqrt());
        }
    }
    Ok(grid)
}

/// A random road profile: stationary Gaussian tracks at the given lateral offsets (m),
/// with one-sided PSD `psd` over `band`, covering [x0, x0 + length] at spacing dx.
///
/// Spectral representation r_i(x_j) = Re Σ_k C_ik e^{2πi n_k (x_j − x0)}, evaluated with
/// one inverse FFT per track (lines from [`spectral_grid`]). Per line k the coefficients
/// are C_ik = A_k Σ_m L_im(n_k) e^{iθ_mk}, with θ_mk independent U(0, 2π) and L the
/// Cholesky factor of the coherence matrix Γ_ij = γ(n_k, |y_i − y_j|) ([`coherence`]);
/// for two tracks L = [[1, 0], [γ, √(1−γ²)]], i.e. r_R = γ·r_L + √(1−γ²)·(independent).
/// Every track then has PSD G and every pair the cross-PSD γG. A semi-definite Γ (tracks
/// so close that γ ≈ 1) is handled by dropping zero pivots.
///
/// Phases of source m come from `ChaCha8Rng::seed_from_u64(seed)` on stream m, so the same
/// inputs and seed give bit-identical output (the FFT is rustfft's scalar planner, so no
/// CPU-feature dispatch changes the rounding), and adding tracks does not change the
/// first one (beyond rounding: tracks are computed two per complex FFT). Tracks are
/// returned in the order of `lateral_offsets`, named "y+0.900" etc.
///
/// Cost: O(M log M) per pair of tracks plus O(lines · tracks²) for the coherence; 200 m
/// at 0.01 m with two tracks takes about 2 ms in a release build.
#[allow(clippy::needless_range_loop)] // one index runs over several parallel arrays
pub fn synthesize(
    psd: &RoughnessPsd,
    band: Band,
    x0: f64,
    length: f64,
    dx: f64,
    lateral_offsets: &[f64],
    seed: u64,
) -> Result<RoadProfile, RoadError> {
    check_finite("x0", x0)?;
    if lateral_offsets.is_empty() {
        return Err(invalid("lateral_offsets", "at least one offset", "none"));
    }
    for (i, &y) in lateral_offsets.iter().enumerate() {
        check_finite(&format!("lateral_offsets[{i}]"), y)?;
        if let Some(j) = lateral_offsets[..i].iter().position(|&o| o == y) {
            return Err(RoadError::DuplicateOffset {
                first: j,
                second: i,
                offset: y,
            });
        }
    }
    let grid = spectral_grid(psd, band, length, dx)?;
    let n_samples = sample_count(length, dx);
    let nt = lateral_offsets.len();
    let nb = grid.bins.len();

    // Unit phasors e^{iθ} of each independent source, one ChaCha stream per source.
    let phasors: Vec<Vec<Complex64>> = (0..nt)
        .map(|m| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(m as u64);
            (0..nb)
                .map(|_| Complex64::from_polar(1.0, TAU * rng.random::<f64>()))
                .collect()
        })
        .collect();

    // Tracks go two per complex FFT: with Hermitian spectra D_a, D_b (each the one-sided
    // C spread as C/2 at bin k and conj(C)/2 at M − k), IFFT(D_a + i·D_b) has track a in
    // its real part and track b in its imaginary part.
    let m = grid.fft_len;
    let mut buffers = vec![vec![Complex64::new(0.0, 0.0); m]; nt.div_ceil(2)];
    let mut gamma = vec![0.0; nt * nt];
    let mut chol = vec![0.0; nt * nt];
    let i_unit = Complex64::new(0.0, 1.0);
    for b in 0..nb {
        let n = grid.frequency[b];
        for i in 0..nt {
            gamma[i * nt + i] = 1.0;
            for j in 0..i {
                let g = coherence(n, lateral_offsets[i] - lateral_offsets[j]);
                gamma[i * nt + j] = g;
                gamma[j * nt + i] = g;
            }
        }
        cholesky_semidefinite(&gamma, nt, &mut chol);
        let half_a = 0.5 * grid.amplitude[b];
        let k = grid.bins[b];
        for i in 0..nt {
            let mut c = Complex64::new(0.0, 0.0);
            for s in 0..=i {
                c += phasors[s][b] * chol[i * nt + s];
            }
            let c = c * half_a;
            let buf = &mut buffers[i / 2];
            if i % 2 == 0 {
                buf[k] += c;
                buf[m - k] += c.conj();
            } else {
                buf[k] += i_unit * c;
                buf[m - k] += i_unit * c.conj();
            }
        }
    }

    let fft = plan_fft(m, true);
    let mut scratch = vec![Complex64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut elevations: Vec<Vec<f64>> = Vec::with_capacity(nt);
    for (p, mut buf) in buffers.into_iter().enumerate() {
        fft.process_with_scratch(&mut buf, &mut scratch);
        elevations.push(buf[..n_samples].iter().map(|c| c.re).collect());
        if 2 * p + 1 < nt {
            elevations.push(buf[..n_samples].iter().map(|c| c.im).collect());
        }
    }
    let tracks = elevations
        .into_iter()
        .zip(lateral_offsets)
        .map(|(elevation, &y)| Track {
            name: format!("y{y:+.3}"),
            lateral_offset: y,
            elevation,
        })
        .collect();
    Ok(RoadProfile { x0, dx, tracks })
}

thread_local! {
    /// Per-thread FFT planner, so repeated syntheses and PSD estimates reuse twiddle
    /// tables. Only power-of-two lengths are planned here, so the cache stays small. The
    /// scalar planner is used so that results do not depend on the CPU's SIMD features.
    static PLANNER: std::cell::RefCell<FftPlannerScalar<f64>> =
        std::cell::RefCell::new(FftPlannerScalar::new());
}

fn plan_fft(len: usize, inverse: bool) -> std::sync::Arc<dyn rustfft::Fft<f64>> {
    PLANNER.with(|p| {
        let mut p = p.borrow_mut();
        if inverse {
            p.plan_fft_inverse(len)
        } else {
            p.plan_fft_forward(len)
        }
    })
}

/// Lower Cholesky factor of the symmetric positive semi-definite n×n matrix `a` (row-major)
/// into `l`; pivots below 1e-13 are treated as zero (their column is dropped).
fn cholesky_semidefinite(a: &[f64], n: usize, l: &mut [f64]) {
    l.iter_mut().for_each(|v| *v = 0.0);
    for j in 0..n {
        let d = a[j * n + j] - (0..j).map(|p| l[j * n + p] * l[j * n + p]).sum::<f64>();
        if d <= 1e-13 {
            continue;
        }
        let ljj = d.sqrt();
        l[j * n + j] = ljj;
        for i in j + 1..n {
            let s = a[i * n + j] - (0..j).map(|p| l[i * n + p] * l[j * n + p]).sum::<f64>();
            l[i * n + j] = s / ljj;
        }
    }
}

/// Coherence between parallel tracks a distance b (m) apart at spatial frequency n
/// (cycle/m): γ = z·K₁(z), z = 2π|n||b|, with γ = 1 at z = 0 and γ → 0 as z grows.
///
/// Assumption: the paper uses the semi-analytical coherence of Oliva et al. (2013), whose
/// exact form was not available. This is the exact result for a homogeneous, isotropic
/// road surface whose one-dimensional PSD has waviness w = 2 (2-D spectrum ∝ k⁻³,
/// Kamash & Robson 1978): the ratio of cross- to auto-spectrum, real, no phase. For
/// b = 1.8 m it gives 0.982, 0.798, 0.548, 0.226, 0.011 at n = 0.01, 0.05, 0.1, 0.2, 0.5.
/// It is used for every PSD form, including w ≠ 2.
pub fn coherence(n: f64, b: f64) -> f64 {
    let z = TAU * n.abs() * b.abs();
    if z.is_nan() {
        return f64::NAN;
    }
    if z < 1e-12 {
        return 1.0;
    }
    if z > 745.0 {
        return 0.0;
    }
    z * (-z).exp() * scaled_k1(z)
}

/// Modified Bessel function of the second kind of order one, K₁(x), for x > 0 (NaN for
/// x ≤ 0 or NaN; 0 when it underflows).
pub fn bessel_k1(x: f64) -> f64 {
    if x.is_nan() || x <= 0.0 {
        return f64::NAN;
    }
    if x > 745.0 {
        return 0.0;
    }
    (-x).exp() * scaled_k1(x)
}

/// eˣ·K₁(x) for x > 0 from K₁(x) = ∫₀^∞ e^{−x cosh t} cosh t dt by the trapezoidal rule
/// with step h = min(0.2, 0.5/√x). The integrand is analytic in the strip |Im t| < π/2
/// and decays double-exponentially, so the rule converges geometrically (error of order
/// e^{−π²/h} ≈ e^{−49} for small x; for large x the integrand is a Gaussian of width 1/√x
/// and the error is of order e^{−2π²/(h²x)} ≤ e^{−78}). Checked against a rule with a
/// ten times finer step over x ∈ [1e-4, 700]: agreement to 6e-14 relative. 10–70 terms.
fn scaled_k1(x: f64) -> f64 {
    let h = 0.2f64.min(0.5 / x.sqrt());
    let eh = h.exp();
    let mut et = 1.0; // e^{jh}
    let mut sum = 0.5; // f(0)/2 with f(t) = e^{−x(cosh t − 1)} cosh t
    for _ in 1..10_000 {
        et *= eh;
        let cosh = 0.5 * (et + 1.0 / et);
        let term = (-x * (cosh - 1.0)).exp() * cosh;
        sum += term;
        if cosh * x >= 1.0 && term < 1e-18 * sum {
            break;
        }
    }
    h * sum
}

// ---------------------------------------------------------------------------------------
// IRI
// ---------------------------------------------------------------------------------------

/// The ASTM E1926 "golden car" per unit sprung mass: tyre k1 = 653 s⁻², suspension
/// k2 = 63.3 s⁻², damper c = 6.0 s⁻¹, unsprung/sprung mass μ = 0.15.
const GOLDEN_K1: f64 = 653.0;
const GOLDEN_K2: f64 = 63.3;
const GOLDEN_C: f64 = 6.0;
const GOLDEN_MU: f64 = 0.15;

type Mat4 = SMatrix<f64, 4, 4>;
type Vec4 = SVector<f64, 4>;

/// State matrix A and input vector B of the golden quarter car, state
/// (z_s, ż_s, z_u, ż_u), input the road (here: the road slope, see [`iri`]).
fn golden_car() -> (Mat4, Vec4) {
    let (k1, k2, c, mu) = (GOLDEN_K1, GOLDEN_K2, GOLDEN_C, GOLDEN_MU);
    #[rustfmt::skip]
    let a = Mat4::new(
        0.0,      1.0,     0.0,              0.0,
        -k2,      -c,      k2,               c,
        0.0,      0.0,     0.0,              1.0,
        k2 / mu,  c / mu,  -(k1 + k2) / mu,  -c / mu,
    );
    let b = Vec4::new(0.0, 0.0, 0.0, k1 / mu);
    (a, b)
}

/// Matrix exponential by scaling and squaring: scale A by 2^-s so that ‖A‖₁ ≤ 1/2, sum
/// the Taylor series to machine precision (≤ 30 terms, 0.5^18/18! < 1e-21), square s times.
fn expm<const D: usize>(a: &SMatrix<f64, D, D>) -> SMatrix<f64, D, D> {
    let norm = (0..D)
        .map(|j| a.column(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let s = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scaled = a * 0.5f64.powi(s);
    let mut sum = SMatrix::<f64, D, D>::identity();
    let mut term = SMatrix::<f64, D, D>::identity();
    for j in 1..=30 {
        term = term * scaled / j as f64;
        sum += term;
        if term.abs().max() <= 1e-18 * sum.abs().max() {
            break;
        }
    }
    for _ in 0..s {
        sum = sum * sum;
    }
    sum
}

/// Exact zero-order-hold discretisation over dt: (Φ = e^{A dt}, Γ = ∫₀^dt e^{Aτ} dτ B),
/// both read off the exponential of the augmented 5×5 matrix [[A, B], [0, 0]]·dt (no A⁻¹).
fn discretize(a: &Mat4, b: &Vec4, dt: f64) -> (Mat4, Vec4) {
    let mut aug = SMatrix::<f64, 5, 5>::zeros();
    aug.fixed_view_mut::<4, 4>(0, 0).copy_from(&(a * dt));
    aug.fixed_view_mut::<4, 1>(0, 4).copy_from(&(b * dt));
    let e = expm(&aug);
    (
        e.fixed_view::<4, 4>(0, 0).into(),
        e.fixed_view::<4, 1>(0, 4).into(),
    )
}

/// Shortest profile [`iri`] accepts (m). Below it the IRI is dominated by the initial state:
/// a metre holds four moving-average bases but under a twentieth of the 18 m wavelength
/// the golden car's body mode responds to at 80 km/h.
pub const IRI_MIN_LENGTH: f64 = 1.0;

/// An IRI with the initialisation it used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iri {
    /// International Roughness Index (m/km).
    pub m_per_km: f64,
    /// Length over which the initial slope was taken (m): 11 m by ASTM E1926, the whole
    /// profile when it is shorter than 11 m plus one moving-average base.
    pub init_length_m: f64,
    /// True when the standard's 11 m initialisation was used.
    pub standard_init: bool,
}

/// International Roughness Index (m/km) of one track: elevations in metres at spacing dx.
/// See [`iri_with_init`]; this returns the index alone.
pub fn iri(elevation: &[f64], dx: f64) -> Result<f64, RoadError> {
    iri_with_init(elevation, dx).map(|i| i.m_per_km)
}

/// International Roughness Index of one track, with the initialisation it used.
///
/// ASTM E1926 / Sayers (1986): the golden quarter car at 80 km/h. When dx < 0.25 m the
/// profile is first smoothed by a moving average of k = round(0.25/dx) samples, which
/// the algorithm applies as the slope input s_i = (y_{i+k} − y_i)/(k·dx), i = 0 … n−k−1.
/// The state starts at (s₁₁, 0, s₁₁, 0) with s₁₁ the slope over the first 11 m (the
/// standard's rule), and is advanced exactly per sample (state-transition matrix from the
/// matrix exponential, input held over the sample). Driven by the slope, the displacement
/// states are the sprung and unsprung velocities divided by the speed, so
/// IRI = 1000·mean|z₁ − z₃|. A straight grade gives exactly zero. O(n).
///
/// A profile shorter than 11 m plus one base (but at least [`IRI_MIN_LENGTH`]) starts from
/// the slope over its whole length instead: the same rule with the longest initialisation
/// the profile holds (a straight grade still gives zero; the result is flagged by
/// `standard_init = false` and callers say so).
///
/// Errors: dx not positive, a NaN or infinite sample (its index is named), or a profile
/// shorter than [`IRI_MIN_LENGTH`] or one moving-average base.
pub fn iri_with_init(elevation: &[f64], dx: f64) -> Result<Iri, RoadError> {
    check_positive("dx", dx)?;
    check_samples("IRI elevation", elevation)?;
    let n = elevation.len();
    let k = if dx < IRI_BASE_LENGTH {
        ((IRI_BASE_LENGTH / dx).round() as usize).max(1)
    } else {
        1
    };
    let length = n.saturating_sub(1) as f64 * dx;
    if n < k + 2 || length < IRI_MIN_LENGTH * (1.0 - 1e-9) {
        return Err(RoadError::TooShort {
            what: "IRI profile",
            found_m: round_length(length),
            samples: n,
            required_m: round_up_length(IRI_MIN_LENGTH.max((k + 1) as f64 * dx)),
        });
    }
    let i11 = ((IRI_INIT_LENGTH / dx).round() as usize).max(1);
    let standard_init = n > i11 + k;
    let i_init = if standard_init { i11 } else { n - 1 };
    let (a, b) = golden_car();
    let (phi, gam) = discretize(&a, &b, dx / IRI_SPEED);
    let s0 = (elevation[i_init] - elevation[0]) / (i_init as f64 * dx);
    let mut z = Vec4::new(s0, 0.0, s0, 0.0);
    let base = k as f64 * dx;
    let steps = n - k;
    let mut sum = 0.0;
    for i in 0..steps {
        let slope = (elevation[i + k] - elevation[i]) / base;
        z = phi * z + gam * slope;
        sum += (z[0] - z[2]).abs();
    }
    Ok(Iri {
        m_per_km: 1000.0 * sum / steps as f64,
        init_length_m: i_init as f64 * dx,
        standard_init,
    })
}

/// A length rounded to the millimetre, for messages (19.99, not 19.990000000000002).
pub fn round_length(m: f64) -> f64 {
    if m.is_finite() {
        (m * 1000.0).round() / 1000.0
    } else {
        m
    }
}

/// A required length rounded up to three significant digits, for messages: 32.767 → 32.8,
/// 11.25 → 11.3. Computed so that the result prints without binary noise.
pub fn round_up_length(m: f64) -> f64 {
    if !(m.is_finite() && m > 0.0) {
        return m;
    }
    let e = m.log10().floor() as i32 - 2;
    if e >= 0 {
        let s = 10f64.powi(e);
        (m / s - 1e-9).ceil() * s
    } else {
        let s = 10f64.powi(-e);
        (m * s - 1e-9).ceil() / s
    }
}

// ---------------------------------------------------------------------------------------
// ISO 8608 class estimate
// ---------------------------------------------------------------------------------------

/// Periodic Hann window of length m.
fn hann(m: usize) -> Vec<f64> {
    (0..m)
        .map(|j| 0.5 - 0.5 * (TAU * j as f64 / m as f64).cos())
        .collect()
}

/// Welch segments: Hann-windowed, 50 % overlapping, each segment's mean removed; returns
/// each segment's forward FFT and Σw². One-sided PSD at bin k (0 < k < seg/2) is
/// 2·dx·|X_k|²/Σw², averaged over the segments.
fn welch_spectra(x: &[f64], seg: usize) -> (Vec<Vec<Complex64>>, f64) {
    let win = hann(seg);
    let w2: f64 = win.iter().map(|w| w * w).sum();
    let fft = plan_fft(seg, false);
    let mut out = Vec::new();
    let mut start = 0;
    while start + seg <= x.len() {
        let s = &x[start..start + seg];
        let mean = s.iter().sum::<f64>() / seg as f64;
        let mut buf: Vec<Complex64> = s
            .iter()
            .zip(&win)
            .map(|(v, w)| Complex64::new((v - mean) * w, 0.0))
            .collect();
        fft.process(&mut buf);
        out.push(buf);
        start += seg / 2;
    }
    (out, w2)
}

/// Largest power of two ≤ n (n ≥ 1).
fn prev_power_of_two(n: usize) -> usize {
    1 << (usize::BITS - 1 - n.leading_zeros())
}

/// Estimate the ISO 8608 class of a profile (elevations in m at spacing dx) and return it
/// with the fitted Gd(n0) (m³, n0 = 0.1 cycle/m).
///
/// Method: remove the least-squares line (grade), Welch PSD (Hann, 50 % overlap, segments
/// of a power of two ≤ n/4 samples and no longer than needed to reach 0.011 cycle/m),
/// average Gd = G(n)·(n/n0)² within third-octave bands over the part of [0.011, 2.83]
/// cycle/m that the profile resolves (from 4 bins above DC up to 0.8× Nyquist), then fit
/// Gd(n0) with the waviness fixed at w = 2 by least squares on log-log with every band
/// weighted equally (the geometric mean of the band values). The class is the one whose
/// [lower, upper) limits contain the fit ([`IsoClass::from_gd`]).
///
/// Errors: dx not positive, a NaN sample (its index is named), or a profile too short to
/// resolve two octaves of the fit band.
pub fn iso_class(elevation: &[f64], dx: f64) -> Result<(IsoClass, f64), RoadError> {
    check_positive("dx", dx)?;
    check_samples("ISO 8608 elevation", elevation)?;
    let n = elevation.len();
    let (fit_lo, fit_hi) = ISO_FIT_BAND;
    let n_hi = fit_hi.min(0.4 / dx);
    // Two octaves: 4 bins above DC must lie at or below n_hi/4.
    let seg_needed = ((16.0 / (n_hi * dx)).ceil() as usize)
        .max(16)
        .next_power_of_two();
    if n < 4 * seg_needed || n_hi <= fit_lo {
        return Err(RoadError::TooShort {
            what: "profile for an ISO 8608 class estimate",
            found_m: round_length(n.saturating_sub(1) as f64 * dx),
            samples: n,
            required_m: round_up_length((4 * seg_needed - 1) as f64 * dx),
        });
    }
    // Remove the grade (least-squares line through the samples).
    let nf = n as f64;
    let xm = 0.5 * (nf - 1.0);
    let ym = elevation.iter().sum::<f64>() / nf;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, &y) in elevation.iter().enumerate() {
        let d = i as f64 - xm;
        sxy += d * (y - ym);
        sxx += d * d;
    }
    let slope = sxy / sxx;
    let detrended: Vec<f64> = elevation
        .iter()
        .enumerate()
        .map(|(i, &y)| y - ym - slope * (i as f64 - xm))
        .collect();

    let seg_cap = ((4.0 / (fit_lo * dx)).ceil() as usize).next_power_of_two();
    let seg = prev_power_of_two(n / 4).min(seg_cap);
    let (spectra, w2) = welch_spectra(&detrended, seg);
    let dn = 1.0 / (seg as f64 * dx);
    let scale = 2.0 * dx / (w2 * spectra.len() as f64);
    let n_lo = fit_lo.max(4.0 * dn);

    let third = 2f64.powf(1.0 / 3.0);
    let mut log_gd = Vec::new();
    let mut lo = n_lo;
    while lo < n_hi * (1.0 - 1e-12) {
        let hi = (lo * third).min(n_hi);
        let k_lo = (lo / dn).ceil() as usize;
        let (mut acc, mut count) = (0.0, 0usize);
        let mut k = k_lo;
        while (k as f64) * dn < hi && k < seg / 2 {
            let nk = k as f64 * dn;
            let g = scale * spectra.iter().map(|s| s[k].norm_sqr()).sum::<f64>();
            acc += g * (nk / ISO_N0).powi(2);
            count += 1;
            k += 1;
        }
        if count > 0 && acc > 0.0 {
            log_gd.push((acc / count as f64).ln());
        }
        lo = hi;
    }
    if log_gd.len() < 3 {
        return Err(RoadError::TooShort {
            what: "profile for an ISO 8608 class estimate",
            found_m: round_length((n - 1) as f64 * dx),
            samples: n,
            required_m: round_up_length((4 * seg_needed - 1) as f64 * dx),
        });
    }
    let gd = (log_gd.iter().sum::<f64>() / log_gd.len() as f64).exp();
    Ok((IsoClass::from_gd(gd), gd))
}

#[cfg(test)]
#[allow(clippy::needless_range_loop, clippy::too_many_arguments)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    fn mean_square(v: &[f64]) -> f64 {
        v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64
    }

    // ---- The road a crossing sees ---------------------------------------------------

    #[test]
    fn tyre_filter_and_flat_extensions_parse() {
        assert_eq!(TyreFilter::parse("auto"), Some(TyreFilter::Auto));
        assert_eq!(TyreFilter::parse("off"), Some(TyreFilter::Off));
        assert_eq!(TyreFilter::parse("300mm"), Some(TyreFilter::Base(0.3)));
        assert_eq!(TyreFilter::parse("0.2"), Some(TyreFilter::Base(0.2)));
        assert_eq!(TyreFilter::parse("6"), None);
        assert_eq!(TyreFilter::parse("-1"), None);
        assert_eq!(TyreFilter::Auto.base_for(0.001), Some(TYRE_BASE_M));
        assert_eq!(TyreFilter::Auto.base_for(0.025), None);
        assert_eq!(parse_flat("flat"), Some(None));
        assert_eq!(parse_flat("flat:40 m"), Some(Some(40.0)));
        assert_eq!(parse_flat("ramp"), None);
    }

    #[test]
    fn a_crossing_road_is_filtered_and_extended_flat_as_asked() {
        // A sinusoid of 0.5 m wavelength at 1 mm: the 250 mm moving average attenuates it by
        // sin(πb/λ)/(πb/λ) = sin(π/2)/(π/2) = 2/π; then sampled every 25 mm.
        let (dx, n) = (0.001, 20_001);
        let lambda = 0.5;
        let e: Vec<f64> = (0..n)
            .map(|i| (TAU * i as f64 * dx / lambda).sin())
            .collect();
        let road = RoadProfile::new(
            0.0,
            dx,
            vec![Track {
                name: "t".into(),
                lateral_offset: 0.0,
                elevation: e,
            }],
        )
        .unwrap();
        let opts = CrossingRoadOptions {
            tyre_filter: TyreFilter::Auto,
            lead_in: Some(None),
            lead_out: Some(Some(5.0)),
        };
        let mut notes = Vec::new();
        let r = road.for_crossing(&opts, -10.0, 20.0, "off", &mut notes);
        assert!((r.dx - 0.025).abs() < 1e-12, "{}", r.dx);
        // Amplitude in the middle, away from the ends.
        let mid: Vec<f64> = (0..r.n_samples())
            .filter(|&i| (5.0..15.0).contains(&r.x_at(i)))
            .map(|i| r.tracks[0].elevation[i])
            .collect();
        let amp = mid.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!((amp - 2.0 / PI).abs() < 2e-3, "{amp}");
        // Lead-in as far as needed (one sample more), lead-out 5 m, both flat.
        assert!(r.x0 <= -10.0 && r.x0 > -10.0 - 2.0 * r.dx, "{}", r.x0);
        assert!((r.x_end() - 25.0).abs() <= r.dx, "{}", r.x_end());
        let first = r.tracks[0].elevation[0];
        assert!(r.tracks[0].elevation[..10].iter().all(|v| *v == first));
        assert_eq!(r.falls_short(-10.0, 25.0), (false, false));
        assert_eq!(r.falls_short(-11.0, 26.0), (true, true));
        assert_eq!(notes.len(), 3, "{notes:?}");
        assert!(notes[0].contains("250 mm") && notes[0].contains("off feeds the raw profile"));
    }

    // ---- PSD -----------------------------------------------------------------------

    #[test]
    fn psd_reference_values() {
        let b = RoughnessPsd::Iso8608 { class: IsoClass::B };
        assert!(rel(b.density(0.1), 64e-6) < 1e-14);
        // w = 2: doubling n quarters G.
        assert!(rel(b.density(0.2), 16e-6) < 1e-14);
        let means = [
            16.0, 64.0, 256.0, 1024.0, 4096.0, 16384.0, 65536.0, 262144.0,
        ];
        for (c, m) in IsoClass::ALL.iter().zip(means) {
            assert!(rel(c.gd_mean(), m * 1e-6) < 1e-14, "{c}");
        }
        let good = RoughnessPsd::from_name("good").unwrap();
        assert!(rel(good.density(1.0 / (2.0 * PI)), 20e-6) < 1e-14);
        // "good" is ISO Gd(0.1) = 20e-6·(0.1·2π)^-2 = 50.66e-6, inside class B.
        assert!(rel(good.density(0.1), 50.66e-6) < 1e-3);
        let dr = RoughnessPsd::DoddsRobson {
            g0: 1e-5,
            n0: 0.2,
            w1: 3.0,
            w2: 1.5,
        };
        assert!(rel(dr.density(0.1), 1e-5 * 8.0) < 1e-14);
        assert!(rel(dr.density(0.8), 1e-5 / 8.0) < 1e-14);
        assert_eq!(dr.density(0.0), 0.0);
        assert_eq!(dr.density(-1.0), 0.0);
    }

    #[test]
    fn psd_from_name() {
        for (s, c) in [("b", IsoClass::B), ("C", IsoClass::C), (" h ", IsoClass::H)] {
            assert_eq!(
                RoughnessPsd::from_name(s).unwrap(),
                RoughnessPsd::Iso8608 { class: c }
            );
        }
        for (s, g0) in [
            ("very-good", 5e-6),
            ("very_good", 5e-6),
            ("verygood", 5e-6),
            ("Very Good", 5e-6),
            ("good", 20e-6),
            ("AVERAGE", 80e-6),
            ("poor", 256e-6),
        ] {
            assert_eq!(
                RoughnessPsd::from_name(s).unwrap(),
                RoughnessPsd::PowerLaw {
                    g0,
                    n0: POWER_LAW_N0,
                    w: 2.0
                },
                "{s}"
            );
        }
        let err = RoughnessPsd::from_name("excellent")
            .unwrap_err()
            .to_string();
        assert!(err.contains("excellent") && err.contains("very-good") && err.contains("A, B"));
    }

    #[test]
    fn iso_class_parse_display_and_limits() {
        for c in IsoClass::ALL {
            assert_eq!(c.to_string().parse::<IsoClass>().unwrap(), c);
            assert_eq!(c.to_string().to_lowercase().parse::<IsoClass>().unwrap(), c);
            let (lo, hi) = c.gd_limits();
            assert_eq!(IsoClass::from_gd(c.gd_mean()), c);
            assert_eq!(IsoClass::from_gd(lo), c, "lower limit is inclusive");
            if c != IsoClass::H {
                assert_eq!(IsoClass::from_gd(hi).index(), c.index() + 1);
            }
        }
        assert_eq!(IsoClass::B.gd_limits(), (32e-6, 128e-6));
        assert_eq!(IsoClass::from_gd(31.99e-6), IsoClass::A);
        assert_eq!(IsoClass::from_gd(1e-9), IsoClass::A);
        assert_eq!(IsoClass::from_gd(131072e-6), IsoClass::H);
        assert_eq!(IsoClass::from_gd(1.0), IsoClass::H);
        assert!("I"
            .parse::<IsoClass>()
            .unwrap_err()
            .to_string()
            .contains("`I`"));
    }

    #[test]
    fn psd_variance_closed_form() {
        // σ² = Gd·n0²·(1/n1 − 1/n2) for w = 2: A 3.99 mm, B 7.99, C 15.98, D 31.96.
        for (c, sigma_mm) in [
            (IsoClass::A, 3.995),
            (IsoClass::B, 7.990),
            (IsoClass::C, 15.980),
            (IsoClass::D, 31.960),
        ] {
            let psd = RoughnessPsd::Iso8608 { class: c };
            let exact = c.gd_mean() * 0.01 * (1.0 / 0.01 - 1.0 / 4.0);
            assert!(rel(psd.variance(Band::default()), exact) < 1e-12);
            assert!(rel(1e3 * exact.sqrt(), sigma_mm) < 2e-4, "{c}");
        }
        // Closed forms against a fine midpoint rule in log n, including w = 1 and the
        // two-slope split.
        let cases = [
            RoughnessPsd::PowerLaw {
                g0: 2e-5,
                n0: 0.3,
                w: 1.0,
            },
            RoughnessPsd::PowerLaw {
                g0: 2e-5,
                n0: 0.3,
                w: 2.7,
            },
            RoughnessPsd::DoddsRobson {
                g0: 1e-5,
                n0: POWER_LAW_N0,
                w1: 2.0,
                w2: 1.4,
            },
        ];
        for psd in cases {
            let (a, b) = (0.02, 3.0);
            let m = 200_000;
            let (la, lb) = (f64::ln(a), f64::ln(b));
            let h = (lb - la) / m as f64;
            let num: f64 = (0..m)
                .map(|i| {
                    let n = (la + (i as f64 + 0.5) * h).exp();
                    psd.density(n) * n * h
                })
                .sum();
            assert!(rel(psd.integral(a, b), num) < 1e-6, "{psd:?}");
        }
        // Nearly w = 1 must not cancel catastrophically.
        let near = RoughnessPsd::PowerLaw {
            g0: 1.0,
            n0: 1.0,
            w: 1.0 + 1e-12,
        };
        assert!(rel(near.integral(0.1, 10.0), 100f64.ln()) < 1e-9);
    }

    // ---- Spectral grid and synthesis ------------------------------------------------

    #[test]
    fn spectral_grid_carries_the_band_variance() {
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::A };
        let grid = spectral_grid(&psd, Band::default(), 200.0, 0.05).unwrap();
        assert!(grid.fft_len.is_power_of_two());
        assert!(grid.dn <= 0.01 / 4.0);
        assert!(grid.frequency.len() >= 1024);
        let exact = 16e-6 * 0.01 * (100.0 - 0.25);
        assert!(rel(grid.variance(), exact) < 1e-9, "{}", grid.variance());
        assert!(rel(grid.variance(), psd.variance(grid.band)) < 1e-12);
        // A band above Nyquist is clipped: dx = 0.25 m represents n < 2 cycle/m.
        let coarse = spectral_grid(&psd, Band::default(), 200.0, 0.25).unwrap();
        assert!(coarse.band.n_max < 2.0 && coarse.band.n_max > 1.99);
        assert!(rel(coarse.variance(), psd.variance(coarse.band)) < 1e-12);
        // Lines sit at their FFT bins.
        for (k, n) in grid.bins.iter().zip(&grid.frequency) {
            assert_eq!(*n, *k as f64 * grid.dn);
        }
    }

    #[test]
    fn synthesized_variance_matches_psd_integral() {
        // The mean square over a 2 km window fluctuates by ~5 % per track (the n⁻² spectrum
        // puts half the variance below 0.02 cycle/m); 16 seeds × 2 tracks bring that to ~1 %.
        for (class, sigma_mm) in [(IsoClass::A, 3.99), (IsoClass::B, 7.99)] {
            let psd = RoughnessPsd::Iso8608 { class };
            let exact = psd.variance(Band::default()).sqrt();
            assert!((1e3 * exact - sigma_mm).abs() < 0.006);
            let seeds = 1u64..=16;
            let mut ms = 0.0;
            for seed in seeds.clone() {
                let p = synthesize(&psd, Band::default(), 0.0, 2000.0, 0.05, &[-0.9, 0.9], seed)
                    .unwrap();
                for t in &p.tracks {
                    ms += mean_square(&t.elevation);
                }
            }
            let sigma = (ms / (2 * seeds.count()) as f64).sqrt();
            assert!(
                rel(sigma, exact) < 0.02,
                "class {class}: σ = {} mm, expected {} mm",
                1e3 * sigma,
                1e3 * exact
            );
        }
    }

    #[test]
    fn synthesis_full_period_variance_is_exact() {
        // Over exactly one FFT period the mean square of a track is Σ A²/2 (Parseval),
        // whatever the phases: checks the FFT scaling and bin placement. Tracks 1 km apart
        // are independent (γ < 1e-20), so both have exact line amplitudes; they share one
        // complex FFT, so this also checks that they do not leak into each other.
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::C };
        let grid = spectral_grid(&psd, Band::default(), 100.0, 0.05).unwrap();
        let length = (grid.fft_len - 1) as f64 * 0.05;
        let p = synthesize(&psd, Band::default(), 0.0, length, 0.05, &[0.0, 1000.0], 9).unwrap();
        assert_eq!(p.n_samples(), grid.fft_len);
        for t in &p.tracks {
            let ms = mean_square(&t.elevation);
            assert!(
                rel(ms, grid.variance()) < 1e-9,
                "{ms} vs {}",
                grid.variance()
            );
        }
        let dot: f64 = p.tracks[0]
            .elevation
            .iter()
            .zip(&p.tracks[1].elevation)
            .map(|(a, b)| a * b)
            .sum();
        assert!(dot.abs() / (p.n_samples() as f64) < 0.2 * grid.variance());
    }

    #[test]
    fn synthesis_is_deterministic() {
        let psd = RoughnessPsd::from_name("good").unwrap();
        let run = |seed, offsets: &[f64]| {
            synthesize(&psd, Band::default(), 5.0, 150.0, 0.02, offsets, seed).unwrap()
        };
        let a = run(42, &[-0.9, 0.9]);
        let b = run(42, &[-0.9, 0.9]);
        assert_eq!(a, b);
        let c = run(43, &[-0.9, 0.9]);
        assert_ne!(a.tracks[0].elevation, c.tracks[0].elevation);
        assert_ne!(a.tracks[1].elevation, c.tracks[1].elevation);
        // The two tracks differ, and the first track does not depend on the others.
        assert_ne!(a.tracks[0].elevation, a.tracks[1].elevation);
        let d = run(42, &[-0.9, 0.9, 1.2]);
        assert_eq!(a.tracks[0].elevation, d.tracks[0].elevation);
        assert_eq!(a.x0, 5.0);
        assert_eq!(a.n_samples(), 7501);
        assert_eq!(a.tracks[1].name, "y+0.900");
        assert_eq!(a.tracks[0].lateral_offset, -0.9);
        assert!(a.validate().is_ok());
    }

    #[test]
    fn synthesis_errors() {
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::B };
        let band = Band::default();
        let e = synthesize(&psd, band, 0.0, 100.0, 0.05, &[], 1).unwrap_err();
        assert!(e.to_string().contains("lateral_offsets"));
        let e = synthesize(&psd, band, 0.0, 100.0, 0.05, &[0.9, 0.9], 1).unwrap_err();
        assert!(matches!(
            e,
            RoadError::DuplicateOffset {
                first: 0,
                second: 1,
                ..
            }
        ));
        let e = synthesize(&psd, band, 0.0, 100.0, 0.0, &[0.0], 1).unwrap_err();
        assert!(e.to_string().contains("`dx`"));
        let e = synthesize(&psd, band, 0.0, f64::NAN, 0.05, &[0.0], 1).unwrap_err();
        assert!(e.to_string().contains("`length`"));
        let bad = Band {
            n_min: 2.0,
            n_max: 1.0,
        };
        let e = synthesize(&psd, bad, 0.0, 100.0, 0.05, &[0.0], 1).unwrap_err();
        assert!(e.to_string().contains("band.n_max"));
        let tiny = Band {
            n_min: 1e-9,
            n_max: 4.0,
        };
        let e = synthesize(&psd, tiny, 0.0, 100.0, 0.05, &[0.0], 1).unwrap_err();
        assert!(matches!(e, RoadError::TooLarge { .. }));
        let above = Band {
            n_min: 30.0,
            n_max: 40.0,
        };
        let e = synthesize(&psd, above, 0.0, 100.0, 0.05, &[0.0], 1).unwrap_err();
        assert!(e.to_string().contains("Nyquist"));
        let neg = RoughnessPsd::PowerLaw {
            g0: -1.0,
            n0: 0.1,
            w: 2.0,
        };
        let e = synthesize(&neg, band, 0.0, 100.0, 0.05, &[0.0], 1).unwrap_err();
        assert!(e.to_string().contains("psd.g0"));
    }

    #[test]
    fn synthesis_of_a_long_profile_has_every_sample() {
        // (Its speed is a benchmark figure, not a timed test: a shared machine makes timing
        // assertions fail for reasons that are not bugs.)
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::B };
        let p = synthesize(&psd, Band::default(), 0.0, 200.0, 0.01, &[-0.9, 0.9], 2).unwrap();
        assert_eq!(p.n_samples(), 20001);
    }

    // ---- Coherence ------------------------------------------------------------------

    #[test]
    fn bessel_k1_known_values() {
        for (x, k) in [
            (0.1, 9.853844780870606),
            (1.0, 0.6019072301972346),
            (2.0, 0.1398658818165224),
            (5.0, 0.004044613445452164),
        ] {
            assert!(rel(bessel_k1(x), k) < 1e-13, "K1({x}) = {}", bessel_k1(x));
        }
        // Small argument: K1(x) ≈ 1/x + (x/2)ln(x/2) + …; large: √(π/2x) e^-x (1 + 3/8x).
        let x = 1e-6;
        assert!(rel(bessel_k1(x), 1.0 / x) < 1e-10);
        let x = 400.0f64;
        let asym =
            (PI / (2.0 * x)).sqrt() * (-x).exp() * (1.0 + 3.0 / (8.0 * x) - 15.0 / (128.0 * x * x));
        assert!(rel(bessel_k1(x), asym) < 1e-8);
        assert!(bessel_k1(0.0).is_nan());
        assert_eq!(bessel_k1(800.0), 0.0);
    }

    #[test]
    fn coherence_reference_values() {
        for (n, g) in [
            (0.01, 0.982),
            (0.05, 0.798),
            (0.1, 0.548),
            (0.2, 0.226),
            (0.5, 0.011),
        ] {
            let c = coherence(n, 1.8);
            assert!((c - g).abs() < 0.002, "γ({n}, 1.8) = {c}, expected {g}");
        }
        for (n, g) in [(0.01, 0.979), (0.05, 0.769), (0.1, 0.500), (0.2, 0.183)] {
            assert!((coherence(n, 2.0) - g).abs() < 0.002);
        }
        assert_eq!(coherence(0.0, 1.8), 1.0);
        assert_eq!(coherence(0.3, 0.0), 1.0);
        assert_eq!(coherence(-0.1, 1.8), coherence(0.1, -1.8));
        assert_eq!(coherence(1e3, 1.8), 0.0);
        let mut prev = 1.0;
        for i in 1..200 {
            let c = coherence(i as f64 * 0.01, 1.8);
            assert!(c < prev && c > 0.0);
            prev = c;
        }
    }

    /// Real part of the coherency between two signals, estimated by Welch over the bins
    /// with n in [lo, hi); also the PSD-weighted mean of γ over the same bins.
    fn empirical_coherence(
        a: &[f64],
        b: &[f64],
        dx: f64,
        seg: usize,
        lo: f64,
        hi: f64,
        expected: impl Fn(f64) -> f64,
        psd: &RoughnessPsd,
    ) -> (f64, f64) {
        let (sa, _) = welch_spectra(a, seg);
        let (sb, _) = welch_spectra(b, seg);
        let dn = 1.0 / (seg as f64 * dx);
        let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
        let (mut wsum, mut gsum) = (0.0, 0.0);
        for k in 1..seg / 2 {
            let n = k as f64 * dn;
            if n < lo || n >= hi {
                continue;
            }
            for (x, y) in sa.iter().zip(&sb) {
                saa += x[k].norm_sqr();
                sbb += y[k].norm_sqr();
                sab += (x[k] * y[k].conj()).re;
            }
            wsum += psd.density(n);
            gsum += psd.density(n) * expected(n);
        }
        (sab / (saa * sbb).sqrt(), gsum / wsum)
    }

    #[test]
    fn synthesized_tracks_follow_coherence() {
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::C };
        let dx = 0.1;
        let offsets = [-0.9, 0.9, 1.2];
        let p = synthesize(&psd, Band::default(), 0.0, 8000.0, dx, &offsets, 7).unwrap();
        let pairs = [(0usize, 1usize), (1, 2), (0, 2)];
        for (i, j) in pairs {
            let b = (offsets[i] - offsets[j]).abs();
            for n in [0.05, 0.1, 0.2, 0.5, 1.0] {
                let (est, want) = empirical_coherence(
                    &p.tracks[i].elevation,
                    &p.tracks[j].elevation,
                    dx,
                    1024,
                    n / 1.15,
                    n * 1.15,
                    |m| coherence(m, b),
                    &psd,
                );
                assert!(
                    (est - want).abs() < 0.06,
                    "tracks {i},{j} (b = {b} m), n = {n}: estimated {est}, expected {want}"
                );
            }
        }
    }

    // ---- Profiles -------------------------------------------------------------------

    fn track(name: &str, y: f64, e: Vec<f64>) -> Track {
        Track {
            name: name.into(),
            lateral_offset: y,
            elevation: e,
        }
    }

    #[test]
    fn profile_validation() {
        let ok = RoadProfile::new(
            0.0,
            0.1,
            vec![
                track("l", 0.9, vec![0.0; 5]),
                track("r", -0.9, vec![0.0; 5]),
            ],
        );
        assert!(ok.is_ok());
        let e = RoadProfile::new(
            0.0,
            0.1,
            vec![
                track("l", 0.9, vec![0.0; 5]),
                track("r", -0.9, vec![0.0; 4]),
            ],
        )
        .unwrap_err();
        assert!(e.to_string().contains("`r`") && e.to_string().contains("4 samples"));
        let mut bad = vec![0.0; 5];
        bad[3] = f64::NAN;
        let e = RoadProfile::new(0.0, 0.1, vec![track("l", 0.9, bad)]).unwrap_err();
        assert!(matches!(e, RoadError::NonFinite { index: 3, .. }), "{e}");
        assert!(e.to_string().contains("sample 3") && e.to_string().contains("`l`"));
        let e = RoadProfile::new(
            0.0,
            0.1,
            vec![track("a", 0.5, vec![0.0; 5]), track("b", 0.5, vec![0.0; 5])],
        )
        .unwrap_err();
        assert!(matches!(e, RoadError::DuplicateOffset { .. }));
        assert!(RoadProfile::new(0.0, 0.1, vec![]).is_err());
        assert!(RoadProfile::new(0.0, 0.1, vec![track("a", 0.0, vec![1.0])]).is_err());
        assert!(
            RoadProfile::new(0.0, -0.1, vec![track("a", 0.0, vec![1.0; 3])])
                .unwrap_err()
                .to_string()
                .contains("profile.dx")
        );
    }

    #[test]
    fn flat_profile() {
        let p = RoadProfile::flat(-10.0, 50.0, 0.2);
        assert_eq!(p.n_samples(), 251);
        assert!((p.x_end() - 40.0).abs() < 1e-12);
        assert!((p.length() - 50.0).abs() < 1e-12);
        assert_eq!(p.at(3.3, 0.7), (0.0, 0.0));
        assert!(p.validate().is_ok());
        // A length that is not a multiple of dx is covered.
        let q = RoadProfile::flat(0.0, 1.05, 0.1);
        assert!(q.x_end() >= 1.05);
        assert_eq!(q.n_samples(), 12);
    }

    #[test]
    fn at_interpolates_and_continues_flat() {
        let dx = 0.5;
        let x0 = 2.0;
        let n = 21;
        // Left track: grade 0.02; right track: quadratic.
        let grade: Vec<f64> = (0..n).map(|i| 0.1 + 0.02 * (i as f64 * dx)).collect();
        let quad = |x: f64| 1e-3 * (x - x0) * (x - x0);
        let quad_v: Vec<f64> = (0..n).map(|i| quad(x0 + i as f64 * dx)).collect();
        let p = RoadProfile::new(
            x0,
            dx,
            vec![
                track("left", 0.9, grade.clone()),
                track("right", -0.9, quad_v.clone()),
            ],
        )
        .unwrap();
        // Nodes reproduced.
        for i in 0..n {
            let x = x0 + i as f64 * dx;
            assert!((p.at(x, 0.9).0 - grade[i]).abs() < 1e-15);
            assert!((p.at(x, -0.9).0 - quad_v[i]).abs() < 1e-15);
        }
        // Grade exact everywhere inside, including the end intervals.
        for x in [2.0, 2.1, 2.37, 5.55, 11.9, 12.0] {
            let (e, s) = p.at(x, 0.9);
            assert!((e - (0.1 + 0.02 * (x - x0))).abs() < 1e-14, "x = {x}");
            assert!((s - 0.02).abs() < 1e-13, "x = {x}");
        }
        // Quadratic exact away from the end intervals.
        for x in [3.1, 4.77, 10.2] {
            let (e, s) = p.at(x, -0.9);
            assert!((e - quad(x)).abs() < 1e-15);
            assert!((s - 2e-3 * (x - x0)).abs() < 1e-14);
        }
        // Lateral: linear between the tracks, clamped outside.
        let x = 6.3;
        let (el, sl) = p.at(x, 0.9);
        let (er, sr) = p.at(x, -0.9);
        let (em, sm) = p.at(x, 0.0);
        assert!((em - 0.5 * (el + er)).abs() < 1e-15 && (sm - 0.5 * (sl + sr)).abs() < 1e-15);
        let (eq, _) = p.at(x, 0.45);
        assert!((eq - (er + 0.75 * (el - er))).abs() < 1e-15);
        assert_eq!(p.at(x, 3.0), p.at(x, 0.9));
        assert_eq!(p.at(x, -3.0), p.at(x, -0.9));
        // Outside the profile: flat, zero slope.
        assert_eq!(p.at(-5.0, 0.9), (grade[0], 0.0));
        assert_eq!(p.at(100.0, 0.9), (grade[n - 1], 0.0));
        assert_eq!(p.at(12.0001, -0.9), (quad_v[n - 1], 0.0));
        let (e, s) = p.at(f64::NAN, 0.0);
        assert!(e.is_nan() && s.is_nan());
        let (e, s) = p.at(3.0, f64::NAN);
        assert!(e.is_nan() && s.is_nan());
    }

    #[test]
    fn at_slope_is_the_derivative_of_elevation() {
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::D };
        let p = synthesize(&psd, Band::default(), 0.0, 30.0, 0.1, &[-0.9, 0.9], 3).unwrap();
        let h = 1e-6;
        let mut x = 0.013;
        while x < 29.9 {
            for y in [-0.9, 0.2, 0.9] {
                let (_, s) = p.at(x, y);
                let fd = (p.at(x + h, y).0 - p.at(x - h, y).0) / (2.0 * h);
                assert!((s - fd).abs() < 1e-6, "x = {x}, y = {y}: {s} vs {fd}");
            }
            x += 0.0731;
        }
        // Slope continuous across a node.
        let node = 10.0;
        let s_left = p.at(node - 1e-9, 0.9).1;
        let s_right = p.at(node + 1e-9, 0.9).1;
        assert!((s_left - s_right).abs() < 1e-6);
    }

    #[test]
    fn resampled_profile() {
        let e: Vec<f64> = (0..101).map(|i| 0.5 - 0.01 * i as f64 * 0.025).collect();
        let p = RoadProfile::new(1.0, 0.025, vec![track("m", 0.0, e)]).unwrap();
        let q = p.resampled(0.1);
        assert_eq!(q.dx, 0.1);
        assert_eq!(q.x0, 1.0);
        assert_eq!(q.n_samples(), 26);
        for (i, v) in q.tracks[0].elevation.iter().enumerate() {
            assert!((v - (0.5 - 0.01 * i as f64 * 0.1)).abs() < 1e-14);
        }
        // A spacing that does not divide the length: covered, flat beyond x_end.
        let r = p.resampled(0.3);
        assert!(r.x_end() >= p.x_end());
        assert_eq!(
            *r.tracks[0].elevation.last().unwrap(),
            p.tracks[0].elevation[100]
        );
        // Refining a piecewise-linear profile reproduces it at the old nodes.
        let s = synthesize(
            &RoughnessPsd::Iso8608 { class: IsoClass::B },
            Band::default(),
            0.0,
            20.0,
            0.1,
            &[0.0],
            5,
        )
        .unwrap();
        let f = s.resampled(0.025);
        for i in 0..s.n_samples() {
            assert!((f.tracks[0].elevation[4 * i] - s.tracks[0].elevation[i]).abs() < 1e-15);
        }
    }

    #[test]
    fn smoothed_profile() {
        let dx = 0.01;
        let n = 2001;
        // Constant and straight grade are unchanged inside (a boxcar mean of a line is the line).
        let line: Vec<f64> = (0..n).map(|i| 3.0 + 0.05 * i as f64 * dx).collect();
        let p = RoadProfile::new(0.0, dx, vec![track("t", 0.0, line.clone())]).unwrap();
        let s = p.smoothed(0.25);
        for i in 13..n - 13 {
            assert!((s.tracks[0].elevation[i] - line[i]).abs() < 1e-12);
        }
        // Sinusoid: attenuated by sinc(π b/λ), no phase shift.
        let lambda = 1.0;
        let a = 0.01;
        let sine: Vec<f64> = (0..n)
            .map(|i| a * (TAU * i as f64 * dx / lambda).sin())
            .collect();
        let p = RoadProfile::new(0.0, dx, vec![track("t", 0.0, sine.clone())]).unwrap();
        for base in [0.25, 0.3, 0.123] {
            let s = p.smoothed(base);
            // The boxcar acts on the piecewise-linear interpolant of the samples, whose
            // fundamental carries the extra factor sinc²(π dx/λ); its images near 1/dx are
            // negligible (< 1e-6 a). A half-sample shift would be an error of 0.03 a.
            let z = PI * base / lambda;
            let zl = PI * dx / lambda;
            let gain = z.sin() / z * (zl.sin() / zl).powi(2);
            let mut worst: f64 = 0.0;
            for i in 100..n - 100 {
                let want = gain * sine[i];
                worst = worst.max((s.tracks[0].elevation[i] - want).abs());
            }
            assert!(worst < 1e-5 * a, "base {base}: worst error {worst}");
        }
        assert_eq!(p.smoothed(0.0), p);
    }

    #[test]
    fn lead_in() {
        let e: Vec<f64> = (0..11).map(|i| 0.01 * i as f64).collect();
        let p = RoadProfile::new(0.0, 0.5, vec![track("t", 0.0, e.clone())]).unwrap();
        let q = p.with_lead_in(-3.2);
        assert!(q.x0 <= -3.2 && q.x0 > -3.2 - 0.5);
        assert!((q.x0 + 3.5).abs() < 1e-12);
        let m = q.n_samples() - p.n_samples();
        assert_eq!(m, 7);
        assert!(q.tracks[0].elevation[..m].iter().all(|&v| v == e[0]));
        assert_eq!(&q.tracks[0].elevation[m..], &e[..]);
        assert!((q.x_end() - p.x_end()).abs() < 1e-12);
        assert_eq!(p.with_lead_in(0.0), p);
        assert_eq!(p.with_lead_in(2.0), p);
        assert!(q.validate().is_ok());
    }

    // ---- Matrix exponential ---------------------------------------------------------

    #[test]
    fn expm_known_cases() {
        // Rotation generator: e^{[[0, θ], [−θ, 0]]} = [[cos θ, sin θ], [−sin θ, cos θ]].
        for theta in [0.3, 2.0, 17.0] {
            let a = SMatrix::<f64, 2, 2>::new(0.0, theta, -theta, 0.0);
            let e = expm(&a);
            let want =
                SMatrix::<f64, 2, 2>::new(theta.cos(), theta.sin(), -theta.sin(), theta.cos());
            assert!(
                (e - want).abs().max() < 1e-13 * (1.0 + theta),
                "θ = {theta}"
            );
        }
        // Diagonal.
        let d = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::<f64, 3>::new(-30.0, 0.0, 4.5));
        let e = expm(&d);
        assert!(rel(e[(0, 0)], (-30f64).exp()) < 1e-12);
        assert!(rel(e[(1, 1)], 1.0) < 1e-15);
        assert!(rel(e[(2, 2)], 4.5f64.exp()) < 1e-13);
        assert_eq!(e[(0, 1)], 0.0);
        // Nilpotent: e^N = I + N + N²/2.
        let nil = SMatrix::<f64, 3, 3>::new(0.0, 2.0, 3.0, 0.0, 0.0, 5.0, 0.0, 0.0, 0.0);
        let want = SMatrix::<f64, 3, 3>::identity() + nil + nil * nil / 2.0;
        assert!((expm(&nil) - want).abs().max() < 1e-13);
        // Golden car: e^{A t} e^{−A t} = I, and the ZOH input term against a fine quadrature.
        let (a, b) = golden_car();
        for dt in [0.0025 / IRI_SPEED, 0.25 / IRI_SPEED, 0.05] {
            let (fwd, bwd) = (expm(&(a * dt)), expm(&(a * -dt)));
            let err = (fwd * bwd - Mat4::identity()).abs().max();
            let scale = fwd.abs().max() * bwd.abs().max();
            assert!(
                err < 1e-13 * scale,
                "dt = {dt}: |e^At e^-At - I| = {err}, scale {scale}"
            );
            let (phi, gam) = discretize(&a, &b, dt);
            assert!((phi - expm(&(a * dt))).abs().max() < 1e-14);
            let m = 2000;
            let h = dt / m as f64;
            let mut q = Vec4::zeros();
            for i in 0..m {
                q += expm(&(a * ((i as f64 + 0.5) * h))) * b * h;
            }
            assert!((gam - q).abs().max() < 1e-6 * q.abs().max(), "dt = {dt}");
        }
    }

    // ---- IRI ------------------------------------------------------------------------

    #[test]
    fn iri_flat_and_grade_are_zero() {
        let flat = vec![0.0; 4001];
        assert!(iri(&flat, 0.025).unwrap().abs() < 1e-12);
        let grade: Vec<f64> = (0..4001).map(|i| 12.0 + 0.03 * i as f64 * 0.025).collect();
        assert!(iri(&grade, 0.025).unwrap().abs() < 1e-9);
        let grade: Vec<f64> = (0..401).map(|i| -0.05 * i as f64 * 0.25).collect();
        assert!(iri(&grade, 0.25).unwrap().abs() < 1e-9);
    }

    #[test]
    fn iri_is_linear_and_offset_invariant() {
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::B };
        let p = synthesize(&psd, Band::default(), 0.0, 300.0, 0.05, &[0.0], 11).unwrap();
        let e = &p.tracks[0].elevation;
        let base = iri(e, 0.05).unwrap();
        assert!(base > 0.5 && base < 10.0, "class B IRI = {base}");
        let doubled: Vec<f64> = e.iter().map(|v| 2.0 * v).collect();
        assert!(rel(iri(&doubled, 0.05).unwrap(), 2.0 * base) < 1e-12);
        let shifted: Vec<f64> = e.iter().map(|v| v + 250.0).collect();
        assert!(rel(iri(&shifted, 0.05).unwrap(), base) < 1e-8);
        let graded: Vec<f64> = e
            .iter()
            .enumerate()
            .map(|(i, v)| v + 0.04 * i as f64 * 0.05)
            .collect();
        assert!(rel(iri(&graded, 0.05).unwrap(), base) < 1e-8);
        assert_eq!(p.iri().unwrap(), vec![base]);
    }

    /// Golden-car transfer function from road elevation to z_s − z_u at angular
    /// frequency ω (rad/s). From the per-unit-sprung-mass equations
    ///   z̈_s = −k2(z_s − z_u) − c(ż_s − ż_u)
    ///   μ z̈_u = k2(z_s − z_u) + c(ż_s − ż_u) − k1(z_u − r)
    /// with P = k2 + iωc and D = P − ω²: Z_s = P Z_u / D,
    /// Z_u = k1 R / (P + k1 − μω² − P²/D), and H_rel = (Z_s − Z_u)/R = (Z_u/R) ω²/D.
    fn h_rel(omega: f64) -> Complex64 {
        let (k1, k2, c, mu) = (GOLDEN_K1, GOLDEN_K2, GOLDEN_C, GOLDEN_MU);
        let w2 = omega * omega;
        let p = Complex64::new(k2, omega * c);
        let d = p - w2;
        let zu = k1 / (p + k1 - mu * w2 - p * p / d);
        zu * w2 / d
    }

    #[test]
    fn iri_of_a_sinusoid_matches_the_frequency_response() {
        // Road r(x) = a sin(2πx/λ) passed at speed v: ω = 2πv/λ. In steady state
        // ż_s − ż_u = |H_rel(ω)|·a·ω·cos(…), and IRI = mean|ż_s − ż_u|/v (the slope-driven
        // states are velocities over v), so with mean|cos| = 2/π:
        //   IRI = (2/π)·|H_rel|·a·ω/v = (2/π)·|H_rel|·(2πa/λ) = |H_rel|·4a/λ   (×1000 → m/km).
        // The discrete algorithm sees a_eff = a·G_ma·G_lin: G_ma = |sin(πk dx/λ)/(k sin(π dx/λ))|
        // is the gain of the k-sample moving average, G_lin = sinc²(π dx/λ) that of the
        // piecewise-linear (slope held per sample) input between samples.
        let dx = 0.05;
        let a = 0.002;
        let k = 5.0;
        for lambda in [2.3f64, 5.0, 15.0] {
            let periods = (2000.0 / lambda).round();
            let n = (periods * lambda / dx).round() as usize + 1;
            let e: Vec<f64> = (0..n)
                .map(|i| a * (TAU * i as f64 * dx / lambda).sin())
                .collect();
            let got = iri(&e, dx).unwrap();
            let z = PI * dx / lambda;
            let g_ma = ((PI * k * dx / lambda).sin() / (k * z.sin())).abs();
            let g_lin = (z.sin() / z).powi(2);
            let omega = TAU * IRI_SPEED / lambda;
            let want = 1000.0 * h_rel(omega).norm() * 4.0 * a * g_ma * g_lin / lambda;
            assert!(
                rel(got, want) < 0.005,
                "λ = {lambda} m: IRI {got} m/km, frequency response gives {want}"
            );
        }
        // The wheel-hop and body-bounce peaks are where the literature puts them.
        let g = |l: f64| h_rel(TAU * IRI_SPEED / l).norm() / l;
        assert!(g(2.3) > g(1.5) && g(2.3) > g(3.5));
        assert!(h_rel(TAU * IRI_SPEED / 15.5).norm() > h_rel(TAU * IRI_SPEED / 8.0).norm());
    }

    #[test]
    fn golden_car_constants() {
        // ASTM E1926 values, and the undamped natural frequencies they imply: roots of
        // μω⁴ − (μk2 + k1 + k2)ω² + k1k2 = 0, 1.21 Hz (body) and 11.0 Hz (wheel hop).
        assert_eq!(
            (GOLDEN_K1, GOLDEN_K2, GOLDEN_C, GOLDEN_MU),
            (653.0, 63.3, 6.0, 0.15)
        );
        assert!((IRI_SPEED - 22.2222).abs() < 1e-4);
        let (k1, k2, mu) = (GOLDEN_K1, GOLDEN_K2, GOLDEN_MU);
        let bq = mu * k2 + k1 + k2;
        let disc = (bq * bq - 4.0 * mu * k1 * k2).sqrt();
        let f_body = ((bq - disc) / (2.0 * mu)).sqrt() / TAU;
        let f_hop = ((bq + disc) / (2.0 * mu)).sqrt() / TAU;
        assert!((f_body - 1.21).abs() < 0.005 && (f_hop - 11.0).abs() < 0.05);
        // The undamped state matrix has eigenvalues ±iω at exactly those frequencies:
        // det(A² + ω²I) = 0 ⇔ A² + ω² I is singular.
        let (mut a, _) = golden_car();
        a[(1, 1)] = 0.0;
        a[(1, 3)] = 0.0;
        a[(3, 1)] = 0.0;
        a[(3, 3)] = 0.0;
        for f in [f_body, f_hop] {
            let w2 = (TAU * f).powi(2);
            let m = a * a + Mat4::identity() * w2;
            assert!(m.determinant().abs() < 1e-9 * w2.powi(4), "f = {f}");
        }
    }

    /// Independent IRI: ASTM preprocessing written out directly, the quarter-car ODE
    /// integrated with RK4 (20 substeps per sample, slope held over each sample).
    fn iri_rk4(y: &[f64], dx: f64) -> f64 {
        let (k1, k2, c, mu) = (GOLDEN_K1, GOLDEN_K2, GOLDEN_C, GOLDEN_MU);
        let f = |z: [f64; 4], u: f64| -> [f64; 4] {
            let susp = k2 * (z[2] - z[0]) + c * (z[3] - z[1]);
            [z[1], susp, z[3], (-susp - k1 * (z[2] - u)) / mu]
        };
        let k = if dx < 0.25 {
            (0.25 / dx).round() as usize
        } else {
            1
        };
        // Moving average of k samples, then slopes of the averaged profile.
        let avg: Vec<f64> = (0..=y.len() - k)
            .map(|i| y[i..i + k].iter().sum::<f64>() / k as f64)
            .collect();
        // The standard's 11 m, or the whole profile when it is shorter (see iri_with_init).
        let i11 = ((11.0 / dx).round() as usize).min(y.len() - 1);
        let s0 = (y[i11] - y[0]) / (i11 as f64 * dx);
        let mut z = [s0, 0.0, s0, 0.0];
        let sub = 20;
        let h = dx / IRI_SPEED / sub as f64;
        let mut sum = 0.0;
        for w in avg.windows(2) {
            let u = (w[1] - w[0]) / dx;
            for _ in 0..sub {
                let add = |z: [f64; 4], d: [f64; 4], s: f64| -> [f64; 4] {
                    [
                        z[0] + s * d[0],
                        z[1] + s * d[1],
                        z[2] + s * d[2],
                        z[3] + s * d[3],
                    ]
                };
                let r1 = f(z, u);
                let r2 = f(add(z, r1, h / 2.0), u);
                let r3 = f(add(z, r2, h / 2.0), u);
                let r4 = f(add(z, r3, h), u);
                for j in 0..4 {
                    z[j] += h / 6.0 * (r1[j] + 2.0 * r2[j] + 2.0 * r3[j] + r4[j]);
                }
            }
            sum += (z[0] - z[2]).abs();
        }
        1000.0 * sum / (avg.len() - 1) as f64
    }

    #[test]
    fn iri_matches_an_rk4_integration() {
        for (class, dx, seed) in [
            (IsoClass::C, 0.05, 1u64),
            (IsoClass::A, 0.025, 2),
            (IsoClass::B, 0.25, 3),
        ] {
            let psd = RoughnessPsd::Iso8608 { class };
            let p = synthesize(&psd, Band::default(), 0.0, 200.0, dx, &[0.0], seed).unwrap();
            let e = &p.tracks[0].elevation;
            let exact = iri(e, dx).unwrap();
            let rk4 = iri_rk4(e, dx);
            assert!(
                rel(exact, rk4) < 1e-6,
                "class {class}, dx {dx}: {exact} vs RK4 {rk4}"
            );
        }
    }

    #[test]
    fn iri_of_a_short_profile_starts_from_its_whole_slope() {
        // 6 m at 1 cm: shorter than the 11 m initialisation, so the initial slope is the one
        // over the whole profile; the RK4 integration with that same start agrees.
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::C };
        let p = synthesize(&psd, Band::default(), 0.0, 6.0, 0.01, &[0.0], 9).unwrap();
        let e = &p.tracks[0].elevation;
        let got = iri_with_init(e, 0.01).unwrap();
        assert!(!got.standard_init);
        assert!((got.init_length_m - 6.0).abs() < 1e-9);
        assert!(rel(got.m_per_km, iri_rk4(e, 0.01)) < 1e-6);
        // A straight grade is still exactly zero.
        let grade: Vec<f64> = (0..601).map(|i| 0.03 * i as f64 * 0.01).collect();
        assert!(iri(&grade, 0.01).unwrap().abs() < 1e-9);
    }

    #[test]
    fn lengths_in_messages_are_round() {
        assert_eq!(round_up_length(32.767), 32.8);
        assert_eq!(round_up_length(11.25), 11.3);
        assert_eq!(round_up_length(19.990000000000002), 20.0);
        assert_eq!(round_up_length(1.0), 1.0);
        assert_eq!(round_up_length(250.4), 251.0);
        assert_eq!(round_length(19.990000000000002), 19.99);
        assert_eq!(format!("{}", round_up_length(0.30000000000000004)), "0.3");
    }

    #[test]
    fn iri_is_nearly_independent_of_dx_for_band_limited_profiles() {
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::B };
        let band = Band {
            n_min: 0.02,
            n_max: 0.3,
        };
        let p = synthesize(&psd, band, 0.0, 1000.0, 0.025, &[0.0], 4).unwrap();
        let fine = &p.tracks[0].elevation;
        let coarse: Vec<f64> = fine.iter().step_by(10).copied().collect();
        let a = iri(fine, 0.025).unwrap();
        let b = iri(&coarse, 0.25).unwrap();
        assert!(rel(b, a) < 0.01, "dx 0.025: {a}, dx 0.25: {b}");
    }

    #[test]
    fn iri_errors() {
        let mut e = vec![0.0; 1000];
        e[517] = f64::NAN;
        let err = iri(&e, 0.05).unwrap_err();
        assert!(matches!(err, RoadError::NonFinite { index: 517, .. }));
        assert!(err.to_string().contains("sample 517"));
        let short = vec![0.0; 20]; // 0.95 m at 0.05 m
        let err = iri(&short, 0.05).unwrap_err();
        assert!(matches!(err, RoadError::TooShort { .. }));
        assert!(err.to_string().contains("0.95 m long"), "{err}");
        assert!(err.to_string().contains("at least 1 m"), "{err}");
        assert!(iri(&vec![0.0; 21], 0.05).is_ok());
        // 11 m plus one base (226 samples at 0.05 m) is where the standard's rule starts.
        assert!(iri_with_init(&vec![0.0; 226], 0.05).unwrap().standard_init);
        let i = iri_with_init(&vec![0.0; 225], 0.05).unwrap();
        assert!(!i.standard_init && (i.init_length_m - 11.2).abs() < 1e-9);
        assert!(iri(&vec![0.0; 1000], 0.0)
            .unwrap_err()
            .to_string()
            .contains("`dx`"));
        assert!(iri(&vec![0.0; 1000], f64::NAN).is_err());
    }

    // ---- ISO class ------------------------------------------------------------------

    #[test]
    fn iso_class_of_synthesized_profiles() {
        let dx = 0.05;
        for seed in [1u64, 2, 3] {
            let psd = RoughnessPsd::Iso8608 { class: IsoClass::C };
            let p = synthesize(&psd, Band::default(), 0.0, 1000.0, dx, &[-0.9, 0.9], seed).unwrap();
            for t in &p.tracks {
                let (class, gd) = iso_class(&t.elevation, dx).unwrap();
                assert_eq!(class, IsoClass::C, "seed {seed}: Gd = {gd}");
                assert!(rel(gd, 256e-6) < 0.25, "seed {seed}: Gd = {gd}");
            }
        }
        // Other classes and a shorter profile on another grid; a grade does not matter.
        for (class, dx, len) in [(IsoClass::A, 0.1, 500.0), (IsoClass::E, 0.025, 300.0)] {
            let psd = RoughnessPsd::Iso8608 { class };
            let p = synthesize(&psd, Band::default(), 0.0, len, dx, &[0.0], 5).unwrap();
            let e: Vec<f64> = p.tracks[0]
                .elevation
                .iter()
                .enumerate()
                .map(|(i, v)| v + 0.03 * i as f64 * dx)
                .collect();
            let (got, gd) = iso_class(&e, dx).unwrap();
            assert_eq!(got, class, "Gd = {gd}");
            assert!(rel(gd, class.gd_mean()) < 0.25, "class {class}: Gd = {gd}");
        }
    }

    #[test]
    fn iso_class_errors() {
        let err = iso_class(&vec![0.0; 100], 0.05).unwrap_err();
        assert!(matches!(err, RoadError::TooShort { .. }), "{err}");
        let mut e = vec![0.001; 5000];
        e[42] = f64::INFINITY;
        let err = iso_class(&e, 0.05).unwrap_err();
        assert!(err.to_string().contains("sample 42"));
        assert!(iso_class(&e, -1.0).is_err());
    }
}
