//! Independent reference solutions for the integration tests of `bridgebounds`.
//!
//! This module uses only `std` and none of the crate's own code. The tests can
//! therefore compare the crate's vehicle–bridge interaction (VBI) solver with
//! results obtained another way. It provides:
//!
//! * [`ss_beam_frequency`]: natural frequencies of a simply supported
//!   Euler–Bernoulli beam.
//! * [`fryba_moving_force`] and [`fryba_peak_midspan`]: Frýba's closed-form
//!   modal series for a constant force moving over a simply supported beam with
//!   viscous damping. Source: L. Frýba, *Vibration of Solids and Structures
//!   under Moving Loads* (1972/1999), ch. 1 (damped simply supported beam
//!   under a moving constant force). The notation is that of
//!   `/work/shared/notes/vbi-domain.md` §6.1. The series is
//!   continued analytically into the free-vibration phase after the load
//!   leaves the span.
//! * [`sprung_mass_on_beam`]: the Biggs (1964, §8.5, as cited in notes §6.2)
//!   / Yang & Yau (1997) benchmark of a sprung mass crossing a simply
//!   supported beam. The beam is represented by its first `n` analytical sine
//!   modes. The coupled modal equations are integrated with the classic
//!   fixed-step 4th-order Runge–Kutta method.
//!
//! # Sign conventions (read before comparing)
//!
//! * **Frýba functions:** displacement is positive **downward**, the
//!   direction of a positive force `p`. This is the convention of Frýba's book.
//! * **Sprung-mass benchmark:** beam deflection `w` and vehicle displacement `z`
//!   are both positive **upward**. A downward midspan deflection is therefore
//!   negative. For a constant force the two are related by
//!   `w_sprung(x, t) = -fryba_moving_force(..., x, t, ...)`.
//!
//! Units are SI throughout (m, s, kg, N, Pa, m⁴). Angular frequencies are in
//! rad/s. Frequencies are in Hz.

use std::f64::consts::PI;

// ---------------------------------------------------------------------------
// Beam frequencies
// ---------------------------------------------------------------------------

/// Natural frequency in **Hz** of mode `n` (1-based) of a simply supported
/// Euler–Bernoulli beam.
///
/// Source: the classical textbook result for a pinned–pinned Euler–Bernoulli
/// beam, mode shapes `sin(nπx/l)` (e.g. Clough & Penzien, *Dynamics of
/// Structures*; Frýba 1972 ch. 1; notes §6.4):
///
/// `f_n = n² π / (2 l²) · sqrt(ei / mu)`, i.e. `ω_n = (nπ/l)² sqrt(ei/mu)`.
///
/// * `l` span (m), `ei` bending stiffness (N·m²), `mu` mass per length (kg/m).
pub fn ss_beam_frequency(n: usize, l: f64, ei: f64, mu: f64) -> f64 {
    let nf = n as f64;
    nf * nf * PI / (2.0 * l * l) * (ei / mu).sqrt()
}

/// Circular natural frequency (rad/s) of mode `n` of a simply supported beam,
/// `ω_n = (nπ/l)² sqrt(ei/mu) = 2π·ss_beam_frequency(n, ...)`.
pub fn ss_beam_circular_frequency(n: usize, l: f64, ei: f64, mu: f64) -> f64 {
    let k = n as f64 * PI / l;
    k * k * (ei / mu).sqrt()
}

// ---------------------------------------------------------------------------
// Small numerically careful helpers
// ---------------------------------------------------------------------------

/// `sin(x)/x`, with the series `1 − x²/6 + x⁴/120` for small `|x|`.
fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        let x2 = x * x;
        1.0 - x2 / 6.0 + x2 * x2 / 120.0
    } else {
        x.sin() / x
    }
}

/// `sinh(x)/x`, with the series `1 + x²/6 + x⁴/120` for small `|x|`.
fn sinhc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        let x2 = x * x;
        1.0 + x2 / 6.0 + x2 * x2 / 120.0
    } else {
        x.sinh() / x
    }
}

/// `(e^u − 1)/u`, with the series `1 + u/2 + u²/6` for small `|u|`.
fn exprel(u: f64) -> f64 {
    if u.abs() < 1e-5 {
        1.0 + u / 2.0 + u * u / 6.0
    } else {
        u.exp_m1() / u
    }
}

/// Damped free-vibration basis of `q̈ + 2 ω_b q̇ + ω_j² q = 0`.
///
/// Returns `(ce, se)` with
/// `ce(s) = e^{−ω_b s} cos(ω' s)` and `se(s) = e^{−ω_b s} sin(ω' s)/ω'`,
/// where `ω'² = ω_j² − ω_b²`. Over-damped modes (`ω'² < 0`) use
/// cosh/sinh. The critically damped case is the continuous limit
/// (`se = s e^{−ω_b s}`).
///
/// The free response from `(q0, v0)` is then
/// `q(s) = q0 (ce + ω_b se) + v0 se` and `q̇(s) = v0 (ce − ω_b se) − q0 ω_j² se`.
fn free_basis(omega_j: f64, omega_b: f64, s: f64) -> (f64, f64) {
    let wp2 = (omega_j - omega_b) * (omega_j + omega_b);
    if wp2 >= 0.0 {
        let wp = wp2.sqrt();
        let e = (-omega_b * s).exp();
        (e * (wp * s).cos(), e * s * sinc(wp * s))
    } else {
        let kappa = (-wp2).sqrt();
        if kappa * s <= 1.0 {
            let e = (-omega_b * s).exp();
            (e * (kappa * s).cosh(), e * s * sinhc(kappa * s))
        } else {
            // e^{-ω_b s} cosh(κ s) and e^{-ω_b s} sinh(κ s)/κ without overflow.
            let ep = ((kappa - omega_b) * s).exp();
            let em = (-(kappa + omega_b) * s).exp();
            (0.5 * (ep + em), 0.5 * (ep - em) / kappa)
        }
    }
}

// ---------------------------------------------------------------------------
// Frýba: constant force moving over a damped simply supported beam
// ---------------------------------------------------------------------------

/// Zero-initial-state response `(q, q̇)` of one modal equation under a
/// harmonic force (forced phase of Frýba's solution):
///
/// `q̈ + 2 ω_b q̇ + ω_j² q = f sin(Ω t)`, `q(0) = q̇(0) = 0`.
///
/// For Frýba's moving force `f = 2P/(μ l)`, `Ω = jπc/l` and `ω_j = j²ω₁`.
/// The exact solution is
///
/// `q = A sin Ωt + B cos Ωt − B e^{−ω_b t}(cos ω't + (ω_b/ω') sin ω't)
///      − A (Ω/ω') e^{−ω_b t} sin ω't`,
///
/// with `A = f (ω_j² − Ω²)/D`, `B = −2 f ω_b Ω / D`,
/// `D = (ω_j² − Ω²)² + 4ω_b²Ω²` and `ω'² = ω_j² − ω_b²`. In Frýba's
/// dimensionless variables (`α = ω/ω₁`, `β = ω_b/ω₁`, `v₀ = f/ω₁²`) this is
/// term by term the series of notes §6.1. Frýba's bracket multiplies
/// `v₀/(j²[j²(j²−α²)² + 4α²β²])`: its first term is `A sin Ωt`, its second
/// the `sin ω't` homogeneous term and its third the `B (cos Ωt − e^{…} cos ω't)`
/// term.
///
/// **Numerics.** Near resonance (`Ω ≈ ω_j`) with little damping, `A` and/or
/// `B` become huge while the brackets they multiply become tiny. The literal
/// formula then cancels catastrophically, and at exact undamped resonance
/// (`α = j`) it is 0/0. For `ω_b < ω_j/2` the function therefore uses an
/// algebraically identical rearrangement. Every bracket is written as a
/// multiple of `d = Ω − ω' = (ω_b² − (ω_j² − Ω²))/(Ω + ω')` or of `ω_b`, using
/// `sin a − sin b = 2 cos((a+b)/2) sin((a−b)/2)`, the same for cos, and
/// `1 − e^{−ω_b t} = ω_b t·exprel(−ω_b t)`. Only the bounded products `A·d`,
/// `A·ω_b`, `B·d`, `B·ω_b` then appear. In the undamped case
/// `A·d = −f/(Ω + ω_j)` exactly. At `Ω = ω_j` this reproduces the analytical
/// resonance limit `q = f/(2ω_j²)·(sin τ − τ cos τ)`, `τ = ω_j t`, with no
/// division by zero. Damping with `ω_b ≤ 1e-12·ω_j` is treated as zero: the
/// relative error of that is `O(ω_b t)`.
/// Heavily damped modes (`ω_b ≥ ω_j/2`, including over-damped ones) are far
/// from any cancellation. They use the literal formula with the general
/// free-vibration basis [`free_basis`].
pub fn harmonic_mode_forced(
    omega_j: f64,
    omega_b: f64,
    f: f64,
    big_omega: f64,
    t: f64,
) -> (f64, f64) {
    let om = big_omega;
    let x = (omega_j - om) * (omega_j + om); // ω_j² − Ω²
    if omega_b >= 0.5 * omega_j {
        // Literal formula, general basis (no cancellation problem here).
        let dd = x * x + 4.0 * omega_b * omega_b * om * om;
        let a = f * x / dd;
        let b = -2.0 * f * omega_b * om / dd;
        let (ce, se) = free_basis(omega_j, omega_b, t);
        let g = ce + omega_b * se;
        let h = se;
        let gd = -omega_j * omega_j * se;
        let hd = ce - omega_b * se;
        let (s, c) = (om * t).sin_cos();
        let q = a * s + b * c - b * g - a * om * h;
        let qd = a * om * c - b * om * s - b * gd - a * om * hd;
        return (q, qd);
    }
    let damped = omega_b > 1e-12 * omega_j;
    let ob = if damped { omega_b } else { 0.0 };
    let wp = ((omega_j - ob) * (omega_j + ob)).sqrt(); // ω'
    let d = (ob * ob - x) / (om + wp); // Ω − ω'
    let m = 0.5 * (om + wp);
    let (ad, aw, bd, bw) = if damped {
        let dd = x * x + 4.0 * ob * ob * om * om;
        let a = f * x / dd;
        let b = -2.0 * f * ob * om / dd;
        (a * d, a * ob, b * d, b * ob)
    } else {
        (-f / (om + omega_j), 0.0, 0.0, 0.0)
    };
    let sc = sinc(0.5 * d * t);
    let e = (-ob * t).exp();
    let er = t * exprel(-ob * t); // (1 − e^{−ω_b t})/ω_b
    let (s1, c1) = (wp * t).sin_cos();
    let (sm, cm) = (m * t).sin_cos();
    let s1w = s1 / wp;
    let q = ad * (t * cm * sc - s1w)
        + aw * (om / wp) * er * s1
        + bd * (-t * sm * sc)
        + bw * (er * c1 - e * s1w);
    let qd = ad * om * (-t * sm * sc)
        + aw * om * (er * c1 + e * s1w)
        + bd * (-om * t * cm * sc - s1)
        + bw * (ob * s1w - omega_j * omega_j * er * s1w);
    (q, qd)
}

/// Modal coordinate `q_j(t)` of Frýba's moving-force problem. Here
/// `v(x,t) = Σ_j q_j(t) sin(jπx/l)` and `v` is positive downward.
///
/// Forced phase `0 ≤ t ≤ T = l/c`: [`harmonic_mode_forced`] with
/// `f = 2p/(mu l)`, `Ω = jπc/l`, `ω_j = (jπ/l)² sqrt(ei/mu)`.
/// Free phase `t > T`: the analytically computed state `(q_j(T), q̇_j(T))`
/// evolves as damped free vibration,
/// `q(s) = e^{−ω_b s}[q_T cos ω's + (q̇_T + ω_b q_T)/ω' sin ω's]`, `s = t − T`.
/// For `t < 0` the result is 0.
#[allow(clippy::too_many_arguments)]
pub fn fryba_mode(j: usize, l: f64, ei: f64, mu: f64, p: f64, c: f64, omega_b: f64, t: f64) -> f64 {
    assert!(c > 0.0, "fryba: speed must be positive");
    if t <= 0.0 {
        return 0.0;
    }
    let omega_j = ss_beam_circular_frequency(j, l, ei, mu);
    let f = 2.0 * p / (mu * l);
    let big_omega = j as f64 * PI * c / l;
    let t_leave = l / c;
    if t <= t_leave {
        harmonic_mode_forced(omega_j, omega_b, f, big_omega, t).0
    } else {
        let (q0, v0) = harmonic_mode_forced(omega_j, omega_b, f, big_omega, t_leave);
        let (ce, se) = free_basis(omega_j, omega_b, t - t_leave);
        q0 * (ce + omega_b * se) + v0 * se
    }
}

/// Displacement (m, **positive downward**) of a simply supported
/// Euler–Bernoulli beam under a constant force moving across it, from
/// Frýba's closed-form modal series.
///
/// Source: Frýba (1972/1999) §1.3; notes §6.1. Beam: span `l`, bending
/// stiffness `ei` (= EJ), mass per length `mu`, viscous damping
/// `C = 2 mu omega_b` (the same circular damping frequency `omega_b` for every
/// mode; `omega_b = 0` is undamped). Load: constant force `p` (N, positive
/// downward), entering at `x = 0` at `t = 0` and moving at speed `c > 0`.
///
/// With `ω_j = j²π²/l²·sqrt(EJ/μ)`, `ω = πc/l`, `α = ω/ω₁`, `β = ω_b/ω₁`,
/// `ω'_j² = ω_j² − ω_b²` and `v₀ = 2Pl³/(π⁴EJ)`, the forced phase
/// (`0 ≤ t ≤ l/c`) is
///
/// `v(x,t) = v₀ Σ_{j=1}^{n} sin(jπx/l) / (j²[j²(j²−α²)² + 4α²β²]) ×
///   { j²(j²−α²) sin jωt − jα(j²(j²−α²) − 2β²)/sqrt(j⁴−β²)·e^{−ω_b t} sin ω'_j t
///     − 2jαβ (cos jωt − e^{−ω_b t} cos ω'_j t) }`.
///
/// Undamped, this reduces to
/// `v = v₀ Σ sin(jπx/l)[sin jωt − (α/j) sin ω_j t]/(j²(j²−α²))`.
/// The term with `α = j` (mode `j` in resonance, `jω = ω_j`) is its analytical
/// limit `v₀/(2j⁴)(sin τ − τ cos τ)` with `τ = ω_j t`. After the load leaves
/// (`t > l/c`), each mode continues as damped free vibration from its
/// analytically computed displacement and velocity at `t = l/c`. For how each
/// mode is evaluated without cancellation see [`harmonic_mode_forced`].
/// The sum is truncated after `n_modes` modes.
#[allow(clippy::too_many_arguments)]
pub fn fryba_moving_force(
    l: f64,
    ei: f64,
    mu: f64,
    p: f64,
    c: f64,
    omega_b: f64,
    x: f64,
    t: f64,
    n_modes: usize,
) -> f64 {
    (1..=n_modes)
        .map(|j| (j as f64 * PI * x / l).sin() * fryba_mode(j, l, ei, mu, p, c, omega_b, t))
        .sum()
}

/// Peak **downward** midspan displacement of Frýba's moving-force solution,
/// and the time at which it occurs: `(max_t v(l/2, t), argmax)` over
/// `0 ≤ t ≤ t_end`.
///
/// Method: sample [`fryba_moving_force`] at `x = l/2` on the grid `t = k·dt`
/// (plus `t_end`), then refine the best sample by golden-section search over
/// its two neighbouring intervals. The result is accurate to near machine
/// precision provided `dt` resolves the highest contributing mode (a few
/// samples per period of the dominant response). `v` is positive downward, so
/// the peak is the signed maximum (largest downward deflection), not a
/// maximum absolute value.
#[allow(clippy::too_many_arguments)]
pub fn fryba_peak_midspan(
    l: f64,
    ei: f64,
    mu: f64,
    p: f64,
    c: f64,
    omega_b: f64,
    n_modes: usize,
    t_end: f64,
    dt: f64,
) -> (f64, f64) {
    assert!(dt > 0.0 && t_end > 0.0);
    let v = |t: f64| fryba_moving_force(l, ei, mu, p, c, omega_b, 0.5 * l, t, n_modes);
    let n = (t_end / dt).floor() as usize;
    let mut times: Vec<f64> = (0..=n).map(|k| k as f64 * dt).collect();
    if *times.last().unwrap() < t_end {
        times.push(t_end);
    }
    let mut kbest = 0;
    let mut vbest = f64::NEG_INFINITY;
    for (k, &t) in times.iter().enumerate() {
        let val = v(t);
        if val > vbest {
            vbest = val;
            kbest = k;
        }
    }
    let mut a = times[kbest.saturating_sub(1)];
    let mut b = times[(kbest + 1).min(times.len() - 1)];
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut x1 = b - g * (b - a);
    let mut x2 = a + g * (b - a);
    let mut f1 = v(x1);
    let mut f2 = v(x2);
    for _ in 0..80 {
        if f1 > f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = v(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = v(x2);
        }
    }
    let (tr, vr) = if f1 > f2 { (x1, f1) } else { (x2, f2) };
    if vr > vbest {
        (vr, tr)
    } else {
        (vbest, times[kbest])
    }
}

// ---------------------------------------------------------------------------
// Sprung mass moving over a simply supported beam (Biggs / Yang & Yau)
// ---------------------------------------------------------------------------

/// Modal damping of the beam in [`sprung_mass_on_beam`].
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum BeamDamping {
    /// No beam damping (default).
    #[default]
    Undamped,
    /// The same damping ratio `ζ` in every mode: `q̈_j + 2ζω_j q̇_j + ω_j² q_j = …`.
    UniformRatio(f64),
    /// Frýba's damping `C = 2μω_b`, i.e. `q̈_j + 2ω_b q̇_j + ω_j² q_j = …`
    /// (the same circular damping frequency in every mode).
    UniformOmegaB(f64),
}

/// Inputs of [`sprung_mass_on_beam`] (SI units).
#[derive(Clone, Debug)]
pub struct SprungMassParams {
    /// Span `L` (m).
    pub span: f64,
    /// Young's modulus `E` (Pa).
    pub e: f64,
    /// Second moment of area `I` (m⁴).
    pub i: f64,
    /// Beam mass per length `m` (kg/m).
    pub mass_per_length: f64,
    /// Vehicle (sprung) mass `M_v` (kg).
    pub vehicle_mass: f64,
    /// Suspension stiffness `k_v` (N/m).
    pub vehicle_stiffness: f64,
    /// Suspension damping `c_v` (N·s/m), 0 for the classical benchmark.
    pub vehicle_damping: f64,
    /// Constant speed `v` (m/s).
    pub speed: f64,
    /// Number of sine modes of the beam.
    pub n_modes: usize,
    /// Modal damping of the beam.
    pub beam_damping: BeamDamping,
    /// Gravitational acceleration (m/s²), default 9.81.
    pub gravity: f64,
    /// Requested RK4 step (s). The step actually used is `T/ceil(T/dt)` with
    /// `T = L/v`, so that the exit time falls on a step.
    pub dt: f64,
    /// Extra simulated time after the vehicle has left the beam (s).
    pub t_after: f64,
    /// If `true`, the load on the beam is exactly `M_v g` (a moving constant
    /// force) and does not feed back from the vehicle. The vehicle ODE is still
    /// integrated as a passive oscillator driven by the beam.
    pub constant_force: bool,
    /// Store every `record_every`-th step (1 = every step; the last step is
    /// always stored).
    pub record_every: usize,
}

impl SprungMassParams {
    /// Parameter set (i) of notes §6.2 (Yang & Yau 1997 as recalled; beam values
    /// as in ROSE `moving_vehicle.py`): L = 25 m, E = 2.87e9 Pa, I = 2.9 m⁴,
    /// m = 2303 kg/m, M_v = 5750 kg, k_v = 1595e3 N/m, c_v = 0,
    /// v = 100 km/h, 10 modes, undamped, g = 9.81, dt = 1e-5 s.
    pub fn yang_yau_benchmark() -> Self {
        SprungMassParams {
            span: 25.0,
            e: 2.87e9,
            i: 2.9,
            mass_per_length: 2303.0,
            vehicle_mass: 5750.0,
            vehicle_stiffness: 1595e3,
            vehicle_damping: 0.0,
            speed: 100.0 / 3.6,
            n_modes: 10,
            beam_damping: BeamDamping::Undamped,
            gravity: 9.81,
            dt: 1e-5,
            t_after: 0.0,
            constant_force: false,
            record_every: 1,
        }
    }
}

/// Time histories returned by [`sprung_mass_on_beam`]. All vectors have the
/// same length. Displacements are positive **upward**.
#[derive(Clone, Debug, Default)]
pub struct SprungMassHistory {
    /// Time (s), starting at 0 when the vehicle is at the left support.
    pub time: Vec<f64>,
    /// Beam deflection at midspan (m, upward positive: downward is negative).
    pub midspan_deflection: Vec<f64>,
    /// Vehicle displacement `z` from its static equilibrium (m, upward).
    pub vehicle_displacement: Vec<f64>,
    /// Vehicle acceleration `z̈` (m/s², upward).
    pub vehicle_acceleration: Vec<f64>,
    /// Downward contact force on the beam (N); 0 after the vehicle has left.
    pub contact_force: Vec<f64>,
    /// Time at which the vehicle leaves the beam, `L/v` (s).
    pub t_leave: f64,
    /// RK4 step actually used (s).
    pub dt_used: f64,
}

/// Sprung mass crossing a simply supported beam: the Biggs (1964, §8.5) /
/// Yang & Yau (1997) benchmark (notes §6.2). The solution is semi-analytical
/// (modal) and integrated with fixed-step classic RK4.
///
/// **Model.** Beam: Euler–Bernoulli, simply supported, span `L`, `EI`, `m`.
/// It is represented by the analytical mass-normalised modes
/// `φ_j(x) = sqrt(2/(mL)) sin(jπx/L)` with `ω_j = (jπ/L)² sqrt(EI/m)`,
/// `j = 1..n`. Vehicle: point mass `M_v` on a linear spring `k_v` and an
/// optional dashpot `c_v`. The contact point moves at `x_c = v t` from the left
/// support (`t = 0`) to the right support (`t = T = L/v`).
///
/// **Unknowns and signs** (all positive upward):
/// * `w(x,t) = Σ φ_j(x) q_j(t)` is the beam deflection;
/// * `z(t)` is the vehicle displacement measured from its static equilibrium
///   position on an undeflected beam;
/// * `w_c = w(x_c, t)` is the deflection under the wheel, and
///   `ẇ_c = d/dt w(x_c(t), t) = Σ φ_j(x_c) q̇_j + v Σ φ_j'(x_c) q_j` is the
///   total (convective) rate, i.e. the true rate of change of the spring
///   length.
///
/// **Derivation.** The spring compression is `δ_st + (w_c − z)` with
/// `δ_st = M_v g/k_v`. It pushes the mass up and the beam down with
/// `k_v(δ_st + w_c − z) + c_v(ẇ_c − ż)`. Newton for the mass then gives
/// `M_v z̈ = −M_v g + k_v δ_st + k_v(w_c − z) + c_v(ẇ_c − ż)`, i.e.
///
/// `M_v z̈ = k_v (w_c − z) + c_v (ẇ_c − ż)`,
///
/// and the **downward** contact force on the beam is
///
/// `F_c = M_v g + k_v (w_c − z) + c_v (ẇ_c − ż) = M_v (g + z̈)`.
///
/// (Checks: if the beam rises under a stationary mass, `w_c > z`, the spring is
/// compressed more and pushes the beam down harder. A mass accelerating upward
/// needs more than its weight from the spring, and so does the beam:
/// `F_c = M_v(g + z̈)`. Writing the force as `M_v g − k_v(w_c − z) − …` would
/// break Newton's third law.) The modal equations are
///
/// `q̈_j + c_j q̇_j + ω_j² q_j = −F_c φ_j(x_c)`,
///
/// with `c_j = 0`, `2ζω_j` or `2ω_b` according to [`BeamDamping`].
///
/// With `constant_force = true` the beam load is `F_c = M_v g` exactly, so the
/// beam response is Frýba's moving force with `P = M_v g` (sign-flipped).
///
/// **Initial state:** `q_j = q̇_j = 0`, `z = ż = 0`, so the vehicle is in static
/// equilibrium at `x = 0` and the beam at rest.
///
/// **After exit** (`t > T`): no load on the beam (free vibration). The vehicle
/// continues on a rigid, smooth ground at the level of the supports
/// (`w_c = ẇ_c = 0`).
///
/// **Integration:** classic 4th-order Runge–Kutta on the state
/// `(q, q̇, z, ż)` with a fixed step `h = T/ceil(T/dt)`, so that the exit
/// falls exactly on a step boundary. The loop runs until `T + t_after`
/// (the final step is shortened if needed). The vehicle acceleration is
/// recorded from the equation of motion at each stored state.
pub fn sprung_mass_on_beam(params: &SprungMassParams) -> SprungMassHistory {
    let p = params;
    assert!(p.speed > 0.0 && p.dt > 0.0 && p.n_modes > 0 && p.span > 0.0);
    let n = p.n_modes;
    let l = p.span;
    let ei = p.e * p.i;
    let m = p.mass_per_length;
    let v = p.speed;
    let mv = p.vehicle_mass;
    let kv = p.vehicle_stiffness;
    let cv = p.vehicle_damping;
    let g = p.gravity;
    let t_leave = l / v;
    let norm = (2.0 / (m * l)).sqrt();
    let omega: Vec<f64> = (1..=n)
        .map(|j| ss_beam_circular_frequency(j, l, ei, m))
        .collect();
    let damp: Vec<f64> = omega
        .iter()
        .map(|&w| match p.beam_damping {
            BeamDamping::Undamped => 0.0,
            BeamDamping::UniformRatio(z) => 2.0 * z * w,
            BeamDamping::UniformOmegaB(ob) => 2.0 * ob,
        })
        .collect();
    let kj: Vec<f64> = (1..=n).map(|j| j as f64 * PI / l).collect();
    let phi_mid: Vec<f64> = kj.iter().map(|&k| norm * (k * 0.5 * l).sin()).collect();

    // Contact kinematics and force for a state y = (q[0..n], qd[0..n], z, zd).
    // Returns (F_c downward, z̈, φ_j(x_c) per mode or empty if off the beam).
    let contact = |t: f64, y: &[f64], phi: &mut [f64]| -> (f64, f64, bool) {
        let z = y[2 * n];
        let zd = y[2 * n + 1];
        let on = t <= t_leave;
        let (mut wc, mut wcd) = (0.0, 0.0);
        if on {
            let xc = v * t;
            for j in 0..n {
                let (s, c) = (kj[j] * xc).sin_cos();
                phi[j] = norm * s;
                wc += phi[j] * y[j];
                wcd += phi[j] * y[n + j] + v * norm * kj[j] * c * y[j];
            }
        }
        let spring = kv * (wc - z) + cv * (wcd - zd);
        let zdd = spring / mv;
        let fc = if !on {
            0.0
        } else if p.constant_force {
            mv * g
        } else {
            mv * g + spring
        };
        (fc, zdd, on)
    };

    let mut phi = vec![0.0; n];
    let mut deriv = |t: f64, y: &[f64], dy: &mut [f64]| {
        let (fc, zdd, on) = contact(t, y, &mut phi);
        for j in 0..n {
            let load = if on { -fc * phi[j] } else { 0.0 };
            dy[j] = y[n + j];
            dy[n + j] = load - damp[j] * y[n + j] - omega[j] * omega[j] * y[j];
        }
        dy[2 * n] = y[2 * n + 1];
        dy[2 * n + 1] = zdd;
    };

    let nsteps_on = (t_leave / p.dt).ceil().max(1.0) as usize;
    let h = t_leave / nsteps_on as f64;
    let t_end = t_leave + p.t_after.max(0.0);
    let dim = 2 * n + 2;
    let mut y = vec![0.0; dim];
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
        vec![0.0; dim],
        vec![0.0; dim],
        vec![0.0; dim],
        vec![0.0; dim],
        vec![0.0; dim],
    );

    let mut hist = SprungMassHistory {
        t_leave,
        dt_used: h,
        ..Default::default()
    };
    let mut phi_rec = vec![0.0; n];
    let mut record = |t: f64, y: &[f64], hist: &mut SprungMassHistory| {
        let (fc, zdd, _) = contact(t, y, &mut phi_rec);
        hist.time.push(t);
        hist.midspan_deflection
            .push((0..n).map(|j| phi_mid[j] * y[j]).sum());
        hist.vehicle_displacement.push(y[2 * n]);
        hist.vehicle_acceleration.push(zdd);
        hist.contact_force.push(fc);
    };
    let every = p.record_every.max(1);
    record(0.0, &y, &mut hist);
    let mut step = 0usize;
    let mut t = 0.0;
    while t < t_end * (1.0 - 1e-14) {
        step += 1;
        // Steps on the beam end exactly at t_leave; later steps use the same h,
        // the last one shortened to hit t_end.
        let t_next = if step < nsteps_on {
            step as f64 * h
        } else if step == nsteps_on {
            t_leave
        } else {
            (t_leave + (step - nsteps_on) as f64 * h).min(t_end)
        };
        let hs = t_next - t;
        deriv(t, &y, &mut k1);
        for i in 0..dim {
            tmp[i] = y[i] + 0.5 * hs * k1[i];
        }
        deriv(t + 0.5 * hs, &tmp, &mut k2);
        for i in 0..dim {
            tmp[i] = y[i] + 0.5 * hs * k2[i];
        }
        deriv(t + 0.5 * hs, &tmp, &mut k3);
        for i in 0..dim {
            tmp[i] = y[i] + hs * k3[i];
        }
        // At t_next = t_leave the contact is at x = L, where φ_j = 0, so the
        // on-beam and off-beam right-hand sides agree there.
        deriv(t_next, &tmp, &mut k4);
        for i in 0..dim {
            y[i] += hs / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        t = t_next;
        if step % every == 0 || t >= t_end * (1.0 - 1e-14) {
            record(t, &y, &mut hist);
        }
    }
    hist
}
