//! The International Roughness Index (ASTM E1926): the golden quarter-car driven over a
//! profile at 80 km/h, exactly discretised (matrix exponential), and the rounding of the
//! lengths it names in messages.
//!
//! It knows nothing of files or PSDs: one elevation track on a uniform grid.

use super::*;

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

#[cfg(test)]
#[allow(clippy::needless_range_loop, clippy::too_many_arguments)]
mod tests {
    use super::*;
    #[allow(unused_imports)]
    use crate::model::road::test_support::*;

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
}
