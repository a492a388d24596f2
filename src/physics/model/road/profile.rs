//! Road profiles on a distance grid: tracks, the elevation and slope under a wheel, and the
//! road a crossing sees (resampled to wheel paths, the tyre's moving average, flat lead-in
//! and lead-out).
//!
//! It knows nothing of files, PSDs or time stepping: elevations along a distance axis.

use super::*;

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

#[cfg(test)]
#[allow(clippy::needless_range_loop, clippy::too_many_arguments)]
mod tests {
    use super::*;
    #[allow(unused_imports)]
    use crate::model::road::test_support::*;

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
}
