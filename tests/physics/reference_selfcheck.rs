//! Self-checks of the reference solutions in `tests/common/reference.rs`.
//!
//! These tests check the references against each other, against brute-force
//! integration and against the numbers in `/work/shared/notes/vbi-domain.md` §6.
//! They do not use the crate's own solver.

use crate::reference::*;
use std::f64::consts::PI;

// Beam of notes §6.1 / §6.2 set (i).
const L: f64 = 25.0;
const E: f64 = 2.87e9;
const I: f64 = 2.9;
const MU: f64 = 2303.0;
const MV: f64 = 5750.0;
const G: f64 = 9.81;

fn ei() -> f64 {
    E * I
}

fn p_load() -> f64 {
    MV * G
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// Brute-force classic RK4 of `q̈ + 2ω_b q̇ + ω_j² q = f sin(Ωt)·[t ≤ T]` from
/// rest. Steps are aligned so that `T` is a step boundary. Returns `(t_k, q_k)`.
fn rk4_mode(
    omega_j: f64,
    omega_b: f64,
    f: f64,
    big_omega: f64,
    t_leave: f64,
    t_end: f64,
    h0: f64,
) -> Vec<(f64, f64)> {
    let n_on = (t_leave / h0).ceil() as usize;
    let h = t_leave / n_on as f64;
    let n_tot = n_on + ((t_end - t_leave) / h).ceil() as usize;
    let rhs = |t: f64, q: f64, v: f64, on: bool| -> (f64, f64) {
        let load = if on { f * (big_omega * t).sin() } else { 0.0 };
        (v, load - 2.0 * omega_b * v - omega_j * omega_j * q)
    };
    let (mut q, mut v) = (0.0, 0.0);
    let mut out = vec![(0.0, 0.0)];
    for k in 0..n_tot {
        let t = k as f64 * h;
        let on = k < n_on;
        let (a1, b1) = rhs(t, q, v, on);
        let (a2, b2) = rhs(t + 0.5 * h, q + 0.5 * h * a1, v + 0.5 * h * b1, on);
        let (a3, b3) = rhs(t + 0.5 * h, q + 0.5 * h * a2, v + 0.5 * h * b2, on);
        let (a4, b4) = rhs(t + h, q + h * a3, v + h * b3, on);
        q += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        v += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
        out.push(((k + 1) as f64 * h, q));
    }
    out
}

/// Frýba's series written out literally as in notes §6.1 (no rearrangement),
/// forced phase only. It cannot be used at resonance or for over-damped modes.
fn fryba_literal(c: f64, omega_b: f64, x: f64, t: f64, n: usize) -> f64 {
    let (l, ej, mu, p) = (L, ei(), MU, p_load());
    let omega1 = ss_beam_circular_frequency(1, l, ej, mu);
    let omega = PI * c / l;
    let alpha = omega / omega1;
    let beta = omega_b / omega1;
    let v0 = 2.0 * p * l.powi(3) / (PI.powi(4) * ej);
    let mut sum = 0.0;
    for jj in 1..=n {
        let j = jj as f64;
        let j2 = j * j;
        let wj = j2 * omega1;
        let wpj = (wj * wj - omega_b * omega_b).sqrt();
        let term = if omega_b == 0.0 {
            ((j * omega * t).sin() - alpha / j * (wj * t).sin()) / (j2 * (j2 - alpha * alpha))
        } else {
            let den = j2 * (j2 * (j2 - alpha * alpha).powi(2) + 4.0 * alpha * alpha * beta * beta);
            let e = (-omega_b * t).exp();
            (j2 * (j2 - alpha * alpha) * (j * omega * t).sin()
                - j * alpha * (j2 * (j2 - alpha * alpha) - 2.0 * beta * beta)
                    / (j2 * j2 - beta * beta).sqrt()
                    * e
                    * (wpj * t).sin()
                - 2.0 * j * alpha * beta * ((j * omega * t).cos() - e * (wpj * t).cos()))
                / den
        };
        sum += (j * PI * x / l).sin() * term;
    }
    v0 * sum
}

#[test]
fn beam_frequencies() {
    let f1 = ss_beam_frequency(1, L, ei(), MU);
    // Notes §0/§6.2: f1 = 4.778 Hz (ω1 = 30.0 rad/s).
    assert!((f1 - 4.778).abs() < 5e-4, "f1 = {f1}");
    for n in 1..=5 {
        let fnn = ss_beam_frequency(n, L, ei(), MU);
        assert!(rel(fnn, (n * n) as f64 * f1) < 1e-14);
        let w = ss_beam_circular_frequency(n, L, ei(), MU);
        assert!(rel(w, 2.0 * PI * fnn) < 1e-14);
        // Independent form ω_n = (nπ/L)² sqrt(EI/m).
        assert!(rel(w, (n as f64 * PI / L).powi(2) * (ei() / MU).sqrt()) < 1e-14);
    }
}

/// Every mode of the closed form (forced phase and analytic continuation into
/// free vibration) against brute-force RK4 of the same modal ODE. The cases
/// cover ordinary, resonant, near-resonant, lightly, heavily, critically and
/// over-damped modes.
#[test]
fn fryba_modes_match_direct_integration() {
    let (l, ej, mu, p) = (L, ei(), MU, p_load());
    let w1 = ss_beam_circular_frequency(1, l, ej, mu);
    let f1 = ss_beam_frequency(1, l, ej, mu);
    let c_of_alpha = |a: f64| a * 2.0 * f1 * l;
    // (speed c, ω_b, modes j)
    let cases: Vec<(f64, f64, Vec<usize>)> = vec![
        (27.78, 0.0, vec![1, 2, 3]),
        (27.78, 0.6, vec![1, 2, 3]),
        (119.5, 0.0, vec![1, 2]),
        (119.5, 0.6, vec![1, 2]),
        (c_of_alpha(1.0), 0.0, vec![1, 2]), // mode 1 in exact resonance
        (c_of_alpha(2.0), 0.0, vec![1, 2]), // mode 2 in exact resonance
        (c_of_alpha(1.0 + 1e-9), 0.0, vec![1]), // near resonance
        (c_of_alpha(1.0), 1e-6 * w1, vec![1]), // resonance, tiny damping
        (c_of_alpha(1.0), 0.05 * w1, vec![1]), // resonance, 5 % damping
        (c_of_alpha(0.3), 0.7 * w1, vec![1, 2]), // heavy damping (literal branch)
        (c_of_alpha(0.3), w1, vec![1]),     // critically damped mode 1
        (c_of_alpha(0.3), 3.0 * w1, vec![1, 2, 3]), // over-damped mode 1
    ];
    let f = 2.0 * p / (mu * l);
    for (c, ob, modes) in cases {
        let t_leave = l / c;
        let t_end = t_leave + 0.6;
        for j in modes {
            let wj = ss_beam_circular_frequency(j, l, ej, mu);
            let big_omega = j as f64 * PI * c / l;
            let h0 = (1.5e-3 / wj).min(t_leave / 200.0);
            let hist = rk4_mode(wj, ob, f, big_omega, t_leave, t_end, h0);
            let qmax = hist.iter().fold(0.0f64, |a, &(_, q)| a.max(q.abs()));
            let stride = (hist.len() / 3000).max(1);
            let mut err = 0.0f64;
            for &(t, q) in hist.iter().step_by(stride).chain(hist.last()) {
                let qa = fryba_mode(j, l, ej, mu, p, c, ob, t);
                err = err.max((qa - q).abs());
            }
            assert!(
                err <= 1e-9 * qmax,
                "c={c} ob={ob} j={j}: max err {err:e} vs max |q| {qmax:e}"
            );
        }
    }
}

/// The rearranged, cancellation-free evaluation equals the series written
/// literally as in the notes, away from resonance.
#[test]
fn fryba_equals_literal_series() {
    let (l, ej, mu, p) = (L, ei(), MU, p_load());
    for &c in &[27.78, 60.0, 119.5, 300.0] {
        for &ob in &[0.0, 0.6, 5.0] {
            let t_leave = l / c;
            let mut vmax = 0.0f64;
            let mut err = 0.0f64;
            for k in 0..=200 {
                let t = t_leave * k as f64 / 200.0;
                for &x in &[0.2 * l, 0.5 * l, 0.77 * l] {
                    let a = fryba_moving_force(l, ej, mu, p, c, ob, x, t, 20);
                    let b = fryba_literal(c, ob, x, t, 20);
                    vmax = vmax.max(b.abs());
                    err = err.max((a - b).abs());
                }
            }
            assert!(err <= 1e-11 * vmax, "c={c} ob={ob}: {err:e} vs {vmax:e}");
        }
    }
}

/// Undamped resonance (α = j): the analytical limit `v₀/(2j⁴)(sin τ − τ cos τ)`,
/// and continuity of the closed form across α = 1.
#[test]
fn fryba_resonance_limit() {
    let (l, ej, mu, p) = (L, ei(), MU, p_load());
    let f1 = ss_beam_frequency(1, l, ej, mu);
    let v0 = 2.0 * p * l.powi(3) / (PI.powi(4) * ej);
    for j in 1..=3usize {
        let wj = ss_beam_circular_frequency(j, l, ej, mu);
        let c = j as f64 * 2.0 * f1 * l; // α = j
        for k in 1..=50 {
            let t = l / c * k as f64 / 50.0;
            let tau = wj * t;
            let expect = v0 / (2.0 * (j as f64).powi(4)) * (tau.sin() - tau * tau.cos());
            let got = fryba_mode(j, l, ej, mu, p, c, 0.0, t);
            assert!(
                (got - expect).abs() <= 1e-13 * v0,
                "j={j} t={t}: {got} vs {expect}"
            );
        }
    }
    // Continuity across resonance (no blow-up, O(δ) change).
    let c1 = 2.0 * f1 * l;
    let t = l / c1;
    let q0 = fryba_mode(1, l, ej, mu, p, c1, 0.0, t);
    for &d in &[1e-12, 1e-9, 1e-6] {
        for &s in &[-1.0, 1.0] {
            let q = fryba_mode(1, l, ej, mu, p, c1 * (1.0 + s * d), 0.0, t);
            assert!(
                (q - q0).abs() <= 10.0 * d * v0 + 1e-15 * v0,
                "δ={d}: {q} vs {q0}"
            );
        }
    }
}

/// Static deflection (notes §6.1: PL³/48EI = 2.2062 mm), and the quasi-static
/// limit of a very slow crossing.
#[test]
fn fryba_static_limit() {
    let (l, ej, mu, p) = (L, ei(), MU, p_load());
    let st = p * l.powi(3) / (48.0 * ej);
    assert!(rel(st, 2.2062e-3) < 1e-4, "static {st}");
    // v₀ = 2Pl³/(π⁴EJ) ≈ Pl³/(48EJ) (ratio 96/π⁴ = 0.9855).
    let v0 = 2.0 * p * l.powi(3) / (PI.powi(4) * ej);
    assert!(rel(v0 / st, 96.0 / PI.powi(4)) < 1e-14);
    // Load at midspan during a crossing at 0.005 m/s (α ≈ 2e-5): static
    // influence line. The 50-mode truncation and the dynamic part are both
    // < 1e-4.
    let c = 0.005;
    let v = fryba_moving_force(l, ej, mu, p, c, 0.0, 0.5 * l, 0.5 * l / c, 50);
    assert!(rel(v, st) < 1e-4, "slow crossing {v} vs {st}");
    // Quarter span, load at 0.3 l: v = P b x (l² − b² − x²)/(6 EI l), b = 0.7 l, x = 0.25 l.
    let (xa, b) = (0.25 * l, 0.7 * l);
    let expect = p * b * xa * (l * l - b * b - xa * xa) / (6.0 * ej * l);
    let v = fryba_moving_force(l, ej, mu, p, c, 0.0, xa, 0.3 * l / c, 50);
    assert!(rel(v, expect) < 1e-4, "quarter span {v} vs {expect}");
}

/// Table of notes §6.1 (25 modes; the peak includes 0.5 s of free vibration
/// after exit, but all these peaks occur in the forced phase).
#[test]
fn fryba_table_notes_6_1() {
    let (l, ej, mu, p) = (L, ei(), MU, p_load());
    let st = p * l.powi(3) / (48.0 * ej);
    let n = 25;
    let cases = [
        (27.78, 0.0, 2.3969e-3),
        (27.78, 0.6, 2.3478e-3),
        (119.5, 0.0, 3.7627e-3),
        (119.5, 0.6, 3.6607e-3),
    ];
    for (c, ob, expect) in cases {
        let (pk, tp) = fryba_peak_midspan(l, ej, mu, p, c, ob, n, l / c + 0.5, 1e-4);
        assert!(rel(pk, expect) < 1e-3, "c={c} ob={ob}: {pk} vs {expect}");
        assert!(tp <= l / c, "peak should be in the forced phase");
    }
    let (pk, _) = fryba_peak_midspan(l, ej, mu, p, 27.78, 0.0, n, l / 27.78, 1e-4);
    assert!(rel(pk / st, 1.0865) < 1e-3, "DAF {}", pk / st);
    let (pk, _) = fryba_peak_midspan(l, ej, mu, p, 119.5, 0.0, n, l / 119.5, 1e-4);
    assert!(rel(pk / st, 1.706) < 1e-3, "DAF {}", pk / st);
    // α = c/(2 f1 l) of the table.
    let f1 = ss_beam_frequency(1, l, ej, mu);
    assert!((27.78 / (2.0 * f1 * l) - 0.116).abs() < 5e-4);
    assert!((119.5 / (2.0 * f1 * l) - 0.5).abs() < 5e-4);
    // Notes §0: the forced-phase undamped DAF peaks at ≈ 1.73 near α ≈ 0.6.
    let c = 0.6 * 2.0 * f1 * l;
    let (pk, _) = fryba_peak_midspan(l, ej, mu, p, c, 0.0, n, l / c, 5e-5);
    assert!((pk / st - 1.73).abs() < 5e-3, "DAF(α=0.6) {}", pk / st);
}

/// The golden-section refinement finds the true maximum of the series.
#[test]
fn fryba_peak_refinement() {
    let (l, ej, mu, p) = (L, ei(), MU, p_load());
    let (pk, tp) = fryba_peak_midspan(l, ej, mu, p, 27.78, 0.0, 10, l / 27.78, 1e-3);
    let (pk_fine, _) = fryba_peak_midspan(l, ej, mu, p, 27.78, 0.0, 10, l / 27.78, 2e-5);
    assert!(rel(pk, pk_fine) < 1e-12);
    let v = |t: f64| fryba_moving_force(l, ej, mu, p, 27.78, 0.0, 0.5 * l, t, 10);
    assert!(v(tp - 1e-4) <= pk && v(tp + 1e-4) <= pk);
}

fn peak_down(h: &SprungMassHistory) -> (f64, f64) {
    let (k, w) = h
        .midspan_deflection
        .iter()
        .enumerate()
        .fold((0, 0.0), |a, (k, &w)| if w < a.1 { (k, w) } else { a });
    (-w, h.time[k])
}

/// Notes §6.2, parameter set (i), undamped.
#[test]
fn sprung_mass_benchmark_set_i() {
    let mut pr = SprungMassParams::yang_yau_benchmark();
    pr.dt = 2e-5;
    let h = sprung_mass_on_beam(&pr);
    assert!(rel(h.t_leave, 0.9) < 1e-12);
    assert!(rel(*h.time.last().unwrap(), h.t_leave) < 1e-14);
    let (pk, tp) = peak_down(&h);
    assert!(rel(pk, 2.408e-3) < 2e-3, "10-mode peak {pk}");
    assert!((tp - 0.371).abs() < 2e-3, "10-mode peak time {tp}");
    let st = MV * G * L.powi(3) / (48.0 * ei());
    assert!(rel(pk / st, 1.091) < 1e-3, "DAF {}", pk / st);
    // Vehicle response during the crossing.
    let amax = h
        .vehicle_acceleration
        .iter()
        .fold(0.0f64, |a, &x| a.max(x.abs()));
    assert!(rel(amax, 0.148) < 5e-3, "vehicle peak accel {amax}");
    let zmin = h
        .vehicle_displacement
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let zmax = h
        .vehicle_displacement
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        rel(zmin, -2.59e-3) < 5e-3 && rel(zmax, 0.50e-3) < 1e-2,
        "z {zmin} {zmax}"
    );
    // The downward contact force equals M_v (g + z̈): the spring pushes the
    // beam down as hard as it pushes the mass up (action = reaction).
    for k in 0..h.time.len() {
        let fc = MV * (G + h.vehicle_acceleration[k]);
        assert!(
            (h.contact_force[k] - fc).abs() < 1e-9 * MV * G,
            "k={k} t={} {} vs {fc}",
            h.time[k],
            h.contact_force[k]
        );
    }

    // 1 mode (Biggs).
    pr.n_modes = 1;
    let h1 = sprung_mass_on_beam(&pr);
    let (pk1, _) = peak_down(&h1);
    assert!(rel(pk1, 2.384e-3) < 2e-3, "1-mode peak {pk1}");
}

/// Halving the RK4 step changes nothing visible (temporal convergence).
#[test]
fn sprung_mass_step_convergence() {
    let mut pr = SprungMassParams::yang_yau_benchmark();
    pr.dt = 2e-5;
    let a = sprung_mass_on_beam(&pr);
    pr.dt = 4e-5;
    let b = sprung_mass_on_beam(&pr);
    let (pa, _) = peak_down(&a);
    let (pb, _) = peak_down(&b);
    assert!(rel(pa, pb) < 1e-7, "{pa} vs {pb}");
}

/// With `constant_force = true` the beam carries exactly M_v g. The midspan
/// history must equal −Frýba (sign conventions differ) in the forced and free
/// phases, undamped and with Frýba damping.
#[test]
fn sprung_mass_constant_force_equals_fryba() {
    let (l, ej, mu, p) = (L, ei(), MU, p_load());
    for (damping, ob) in [
        (BeamDamping::Undamped, 0.0),
        (BeamDamping::UniformOmegaB(0.6), 0.6),
    ] {
        let mut pr = SprungMassParams::yang_yau_benchmark();
        pr.constant_force = true;
        pr.beam_damping = damping;
        pr.dt = 1e-5;
        pr.t_after = 0.4;
        pr.record_every = 10;
        let h = sprung_mass_on_beam(&pr);
        assert!(*h.time.last().unwrap() >= h.t_leave + 0.4 - 1e-12);
        let mut err = 0.0f64;
        let mut wmax = 0.0f64;
        for (k, &t) in h.time.iter().enumerate() {
            let v = fryba_moving_force(l, ej, mu, p, pr.speed, ob, 0.5 * l, t, pr.n_modes);
            err = err.max((h.midspan_deflection[k] + v).abs());
            wmax = wmax.max(v.abs());
        }
        assert!(
            err <= 1e-9 * wmax,
            "ob={ob}: max err {err:e} vs peak {wmax:e}"
        );
    }
}

/// A uniform damping ratio damps the response, and the modal-ratio and
/// ω_b forms agree when they coincide for mode 1 (1-mode model).
#[test]
fn sprung_mass_damping_options() {
    let mut pr = SprungMassParams::yang_yau_benchmark();
    pr.n_modes = 1;
    pr.dt = 4e-5;
    pr.t_after = 1.0;
    let und = sprung_mass_on_beam(&pr);
    let w1 = ss_beam_circular_frequency(1, L, ei(), MU);
    pr.beam_damping = BeamDamping::UniformRatio(0.02);
    let a = sprung_mass_on_beam(&pr);
    pr.beam_damping = BeamDamping::UniformOmegaB(0.02 * w1);
    let b = sprung_mass_on_beam(&pr);
    let (pu, _) = peak_down(&und);
    let (pa, _) = peak_down(&a);
    let (pb, _) = peak_down(&b);
    assert!(pa < pu);
    assert!(rel(pa, pb) < 1e-12);
}
