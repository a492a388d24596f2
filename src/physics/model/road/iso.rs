//! The ISO 8608 class of a measured profile: the displacement PSD by Welch's method over the
//! standard's fitting band, its level at n₀ and the class of that level.
//!
//! It knows nothing of files: one elevation track on a uniform grid.

use super::*;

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
pub(super) fn welch_spectra(x: &[f64], seg: usize) -> (Vec<Vec<Complex64>>, f64) {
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
    #[allow(unused_imports)]
    use crate::model::road::test_support::*;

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
