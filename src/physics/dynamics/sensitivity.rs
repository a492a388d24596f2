//! Response sensitivities from the differentiated equation of motion (the paper's Eq. 9).
//!
//! For each parameter a_i the derivative s = ∂x/∂a_i of the coupled state obeys the same
//! equation as x, M s̈ + C(t) ṡ + K(t) s = ∂F/∂a_i − ∂M/∂a_i ẍ − ∂C/∂a_i ẋ − ∂K/∂a_i x,
//! so it is stepped with the same Newmark scheme and the same factorised contact system as
//! the midpoint solve, one extra right-hand side per parameter and step. The matrix
//! derivatives (bridge, in the retained modal basis; vehicle; tyre springs and dampers, which
//! enter the time-dependent coupling) are supplied by the caller, usually by central
//! differences (Eq. 10), which are exact for the stiffness, mass and damping terms that
//! depend linearly or quadratically on a parameter.
//!
//! This module knows the equation of motion, not what the parameters mean.

use crate::dynamics::system::{BridgeSystem, ResponseSpec};
use crate::dynamics::vbi::{dot, recoveries, Crossing, Recovery, SolveError, State, Stepper};
use crate::model::banded::SymBand;
use crate::model::road::RoadProfile;
use crate::model::vehicle::Vehicle;
use nalgebra::{DMatrix, DVector};

/// The derivative of the model matrices with respect to one parameter.
#[derive(Clone, Debug, Default)]
pub struct ModelDerivative {
    /// ∂K of the bridge over its free DOFs (band), for the static correction.
    pub bridge_k: Option<SymBand>,
    /// Φ₀ᵀ ∂K Φ₀ and Φ₀ᵀ ∂M Φ₀ in the retained modal basis.
    pub modal_k: Option<DMatrix<f64>>,
    pub modal_m: Option<DMatrix<f64>>,
    /// Vehicle mass, damping and stiffness (tyres to ground included) and gravity force.
    pub vehicle_m: Option<DMatrix<f64>>,
    pub vehicle_c: Option<DMatrix<f64>>,
    pub vehicle_k: Option<DMatrix<f64>>,
    pub vehicle_gravity: Option<DVector<f64>>,
    /// ∂k and ∂c of each tyre.
    pub tyre_k: Vec<f64>,
    pub tyre_c: Vec<f64>,
}

/// Midpoint histories and their sensitivities.
pub struct SensitivitySolution {
    pub time: Vec<f64>,
    pub front_axle_x: Vec<f64>,
    /// `[response][step]`
    pub responses: Vec<Vec<f64>>,
    /// `[parameter][response][step]`: ∂response/∂a_i with the response functional held at
    /// its midpoint (for a bending moment, the E·I factor of Eq. 14 is applied by the caller).
    pub sensitivities: Vec<Vec<Vec<f64>>>,
}

/// Per-parameter static-correction data of a response.
struct RecoveryDerivative {
    /// ζ = K⁻¹ ∂K K⁻¹ c
    zeta: Vec<f64>,
    /// ψ = Ω⁻² ∂K_r Ω⁻² Φᵀc
    psi: Vec<f64>,
}

/// Solves the midpoint crossing and the sensitivity of every response to every parameter.
pub fn solve_with_sensitivities(
    sys: &BridgeSystem,
    vehicle: &Vehicle,
    road: &RoadProfile,
    crossing: &Crossing,
    responses: &[ResponseSpec],
    derivs: &[ModelDerivative],
) -> Result<SensitivitySolution, SolveError> {
    let nsteps = crossing.validate(sys, vehicle)?;
    let mut stp = Stepper::new(sys, vehicle, road, crossing)?;
    let (nm, nv, nc) = (stp.nm, stp.nv, stp.nc);
    let np = derivs.len();
    let recov = recoveries(sys, responses);
    let rec = Recorder {
        vehicle,
        derivs,
        rderiv: recovery_derivatives(sys, &recov, derivs),
        recov: &recov,
        corr: sys.options.static_correction,
    };
    let mut st = stp.initial_state()?;
    let mut sens = initial_sensitivities(vehicle, &stp, &st, derivs);
    let n_out = nsteps + 1;
    let mut out = SensitivitySolution {
        time: Vec::with_capacity(n_out),
        front_axle_x: Vec::with_capacity(n_out),
        responses: vec![Vec::with_capacity(n_out); responses.len()],
        sensitivities: vec![vec![Vec::with_capacity(n_out); responses.len()]; np],
    };
    let mut force = vec![0.0; nc];
    let mut dforce = vec![0.0; nc];
    let mut fq = vec![0.0; nm];
    let mut fv = DVector::<f64>::zeros(nv);
    let mut tmp = vec![0.0; nm];
    rec.record(&stp, &st, &sens, &mut force, &mut dforce, &mut out);
    for step in 1..=nsteps {
        stp.prepare(step as f64 * crossing.dt)?;
        stp.road_forcing(&mut fq, &mut fv);
        stp.advance(&mut st, &fq, &fv);
        // Forcing of each sensitivity from the midpoint state at t_{n+1}.
        for (d, s) in derivs.iter().zip(sens.iter_mut()) {
            sensitivity_forcing(sys, vehicle, &stp, &st, d, &mut fq, &mut fv, &mut tmp);
            stp.advance(s, &fq, &fv);
        }
        rec.record(&stp, &st, &sens, &mut force, &mut dforce, &mut out);
    }
    Ok(out)
}

/// The static-correction derivatives of every response to every parameter (None where the
/// parameter does not change the bridge's stiffness, or without the static correction).
fn recovery_derivatives(
    sys: &BridgeSystem,
    recov: &[Recovery],
    derivs: &[ModelDerivative],
) -> Vec<Vec<Option<RecoveryDerivative>>> {
    let corr = sys.options.static_correction;
    derivs
        .iter()
        .map(|d| {
            recov
                .iter()
                .map(|rc| match (&d.bridge_k, &d.modal_k) {
                    (Some(dk), Some(dkr)) if corr => {
                        let mut zeta = vec![0.0; sys.map.n_free];
                        dk.mul_vec(&rc.kinv, &mut zeta);
                        sys.k_factor.solve_in_place(&mut zeta);
                        let v = dkr * &rc.flex;
                        let psi = v
                            .iter()
                            .zip(&sys.modes.eigenvalues)
                            .map(|(x, l)| x / l)
                            .collect();
                        Some(RecoveryDerivative { zeta, psi })
                    }
                    _ => None,
                })
                .collect()
        })
        .collect()
}

/// Initial sensitivities: ∂u0 = K_v⁻¹(∂F_G + Σ ∂k r L − ∂K_v u0),
/// ∂ü0 = M_v⁻¹(Σ ∂c ṙ L − ∂M_v ü0); the bridge starts at rest.
fn initial_sensitivities(
    vehicle: &Vehicle,
    stp: &Stepper,
    st: &State,
    derivs: &[ModelDerivative],
) -> Vec<State> {
    let (nm, nv) = (stp.nm, stp.nv);
    let mut sens: Vec<State> = Vec::with_capacity(derivs.len());
    for d in derivs {
        let mut s = State::zeros(nm, nv);
        if nv > 0 {
            let mut f = d
                .vehicle_gravity
                .clone()
                .unwrap_or_else(|| DVector::zeros(nv));
            let mut fd = DVector::zeros(nv);
            for (i, c) in vehicle.contacts.iter().enumerate() {
                let dk = d.tyre_k.get(i).copied().unwrap_or(0.0);
                let dc = d.tyre_c.get(i).copied().unwrap_or(0.0);
                f.axpy(dk * stp.r[i], &c.selection, 1.0);
                fd.axpy(dc * stp.rd[i], &c.selection, 1.0);
            }
            if let Some(dk) = &d.vehicle_k {
                f -= dk * &st.u;
            }
            if let Some(dm) = &d.vehicle_m {
                fd -= dm * &st.ua;
            }
            s.u = vehicle
                .stiffness
                .clone()
                .cholesky()
                .expect("checked")
                .solve(&f);
            s.ua = vehicle.mass.clone().cholesky().expect("checked").solve(&fd);
        }
        sens.push(s);
    }
    sens
}

/// The forcing (`fq` modal, `fv` vehicle) of the sensitivity to one parameter at the
/// prepared time, from the midpoint state `st`: −∂M ü − ∂C u̇ − ∂K u plus the tyres' terms.
#[allow(clippy::too_many_arguments)]
fn sensitivity_forcing(
    sys: &BridgeSystem,
    vehicle: &Vehicle,
    stp: &Stepper,
    st: &State,
    d: &ModelDerivative,
    fq: &mut [f64],
    fv: &mut DVector<f64>,
    tmp: &mut [f64],
) {
    let (alpha, beta) = (sys.rayleigh_alpha, sys.rayleigh_beta);
    fq.iter_mut().for_each(|x| *x = 0.0);
    if let Some(dm) = &d.modal_m {
        mat_vec_acc(dm, &st.qa, -1.0, fq, tmp);
        mat_vec_acc(dm, &st.qd, -alpha, fq, tmp);
    }
    if let Some(dk) = &d.modal_k {
        mat_vec_acc(dk, &st.q, -1.0, fq, tmp);
        mat_vec_acc(dk, &st.qd, -beta, fq, tmp);
    }
    if stp.nv == 0 {
        return;
    }
    fv.fill(0.0);
    if let Some(g) = &d.vehicle_gravity {
        *fv += g;
    }
    if let Some(m) = &d.vehicle_m {
        fv.gemv(-1.0, m, &st.ua, 1.0);
    }
    if let Some(c) = &d.vehicle_c {
        fv.gemv(-1.0, c, &st.ud, 1.0);
    }
    if let Some(k) = &d.vehicle_k {
        fv.gemv(-1.0, k, &st.u, 1.0);
    }
    for (i, c) in vehicle.contacts.iter().enumerate() {
        let dk = d.tyre_k.get(i).copied().unwrap_or(0.0);
        let dc = d.tyre_c.get(i).copied().unwrap_or(0.0);
        if dk == 0.0 && dc == 0.0 {
            continue;
        }
        let (y, yd) = if stp.shapes[i].is_some() {
            let p = stp.p_row(i);
            (dot(p, &st.q), dot(p, &st.qd))
        } else {
            (0.0, 0.0)
        };
        // vehicle: Σ_all [∂k (r + y) + ∂c (ṙ + ẏ)] L
        fv.axpy(
            dk * (stp.r[i] + y) + dc * (stp.rd[i] + yd),
            &c.selection,
            1.0,
        );
        // bridge: −Σ_on [∂k (r + y − Lᵀu) + ∂c (ṙ + ẏ − Lᵀu̇)] p
        if stp.shapes[i].is_some() {
            let f = dk * (stp.r[i] + y - c.selection.dot(&st.u))
                + dc * (stp.rd[i] + yd - c.selection.dot(&st.ud));
            let p = stp.p_row(i);
            for j in 0..stp.nm {
                fq[j] -= f * p[j];
            }
        }
    }
}

/// Records the midpoint responses and their sensitivities at each prepared time.
struct Recorder<'a> {
    vehicle: &'a Vehicle,
    derivs: &'a [ModelDerivative],
    recov: &'a [Recovery],
    rderiv: Vec<Vec<Option<RecoveryDerivative>>>,
    corr: bool,
}

impl Recorder<'_> {
    fn record(
        &self,
        stp: &Stepper,
        st: &State,
        sens: &[State],
        force: &mut [f64],
        dforce: &mut [f64],
        out: &mut SensitivitySolution,
    ) {
        stp.contact_forces(st, force);
        out.time.push(stp.t);
        out.front_axle_x.push(stp.front_x(stp.t));
        for (k, rc) in self.recov.iter().enumerate() {
            out.responses[k].push(stp.response_value(rc, st, force));
        }
        for (pi_, (d, s)) in self.derivs.iter().zip(sens).enumerate() {
            self.contact_force_derivatives(stp, st, d, s, dforce);
            for (k, rc) in self.recov.iter().enumerate() {
                let mut val = dot(rc.modal.as_slice(), &s.q);
                if self.corr {
                    let rd = &self.rderiv[pi_][k];
                    for &i in &stp.on {
                        let shape = stp.shapes[i].as_ref().unwrap();
                        let p = stp.p_row(i);
                        let kn = shape.dot(&rc.kinv);
                        val -= dforce[i] * (kn - dot(rc.flex.as_slice(), p));
                        if let Some(rd) = rd {
                            val -= force[i] * (-shape.dot(&rd.zeta) + dot(&rd.psi, p));
                        }
                    }
                }
                out.sensitivities[pi_][k].push(val);
            }
        }
    }

    /// ∂F_i = ∂k(r + y − Lᵀu) + ∂c(ṙ + ẏ − Lᵀu̇) + k(pᵀ∂q − Lᵀ∂u) + c(pᵀ∂q̇ − Lᵀ∂u̇) of every
    /// tyre on the bridge.
    fn contact_force_derivatives(
        &self,
        stp: &Stepper,
        st: &State,
        d: &ModelDerivative,
        s: &State,
        dforce: &mut [f64],
    ) {
        let vehicle = self.vehicle;
        for &i in &stp.on {
            let c = &vehicle.contacts[i];
            if vehicle.is_force {
                dforce[i] = 0.0;
                continue;
            }
            let p = stp.p_row(i);
            let dk = d.tyre_k.get(i).copied().unwrap_or(0.0);
            let dc = d.tyre_c.get(i).copied().unwrap_or(0.0);
            let mut v = c.k * (dot(p, &s.q) - c.selection.dot(&s.u))
                + c.c * (dot(p, &s.qd) - c.selection.dot(&s.ud));
            if dk != 0.0 {
                v += dk * (stp.r[i] + dot(p, &st.q) - c.selection.dot(&st.u));
            }
            if dc != 0.0 {
                v += dc * (stp.rd[i] + dot(p, &st.qd) - c.selection.dot(&st.ud));
            }
            dforce[i] = v;
        }
    }
}

/// acc += s · A x (A dense square, small).
fn mat_vec_acc(a: &DMatrix<f64>, x: &[f64], s: f64, acc: &mut [f64], _tmp: &mut [f64]) {
    let n = a.nrows();
    let data = a.as_slice(); // column-major
    for (c, &xc) in x.iter().enumerate() {
        if xc == 0.0 {
            continue;
        }
        let col = &data[c * n..(c + 1) * n];
        let f = s * xc;
        for r in 0..n {
            acc[r] += f * col[r];
        }
    }
}
