//! The coupled vehicle–bridge equation of motion (the paper's Eq. 1) stepped by Newmark-β.
//!
//! Unknowns: the bridge's modal coordinates q (diagonal mass, damping and stiffness) and the
//! vehicle's independent DOFs u (dense, small). Tyre i, on the deck at time t, couples them
//! through its spring k_i and damper c_i between the wheel point Lᵢᵀu and the deck point
//! pᵢᵀq + rᵢ (pᵢ = ΦᵀNᵢ, rᵢ the road elevation under the wheel; its slope enters through
//! c_i·v·r'ᵢ). With K̂_b = diag(ω² + a1·c + a0), V̂ = K_v + a1·C_v + a0·M_v (tyres to
//! ground included, constant) and Ŝ = diag(kᵢ + a1·cᵢ) over the tyres on the deck, each step
//! solves
//!
//! ```text
//!   [ K̂_b + P Ŝ Pᵀ   −P Ŝ Lᵀ ] [q]   [b_q]
//!   [ −L Ŝ Pᵀ         V̂      ] [u] = [b_v]
//! ```
//!
//! by eliminating u with the constant V̂⁻¹ and applying the Woodbury identity to the diagonal
//! K̂_b: the only factorisation per step is of an (n_tyres_on_deck)² matrix. Cost per step is
//! O(n_modes·n_tyres² + n_vehicle²); nothing of the size of the bridge is touched.
//!
//! The convective term c_i·v·∂Nᵢ/∂x·d_b of the tyre damper (the deck slope under a moving
//! wheel) is neglected, as in Deng & Cai (2010): it is of order c·v·θ ≈ 3e3·20·1e-4 = 6 N
//! against wheel loads of tens of kN.

use crate::dynamics::system::{BridgeSystem, ResponseSpec};
use crate::model::road::RoadProfile;
use crate::model::vehicle::Vehicle;
use nalgebra::{DMatrix, DVector};

/// Newmark parameters.
#[derive(Clone, Copy, Debug)]
pub struct Newmark {
    pub beta: f64,
    pub gamma: f64,
}

impl Default for Newmark {
    /// Average acceleration: unconditionally stable, no numerical damping.
    fn default() -> Self {
        Newmark {
            beta: 0.25,
            gamma: 0.5,
        }
    }
}

/// One crossing.
#[derive(Clone, Debug)]
pub struct Crossing {
    /// Vehicle speed (m/s, > 0), in +x.
    pub speed: f64,
    /// Lateral position of the vehicle centre line on the deck (m from y = 0).
    pub lane_center: f64,
    /// Front-axle position at t = 0 (m); by default the start of the approach.
    pub x_start: f64,
    /// Stop when the front axle reaches this position (m); by default when the last axle
    /// leaves the last span.
    pub x_end: f64,
    pub dt: f64,
    pub newmark: Newmark,
}

#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error("{0}")]
    Input(String),
}

/// Time histories of one crossing.
#[derive(Clone, Debug)]
pub struct Solution {
    pub time: Vec<f64>,
    /// Front-axle position (m).
    pub front_axle_x: Vec<f64>,
    /// One history per requested response, in its SI unit.
    pub responses: Vec<Vec<f64>>,
    /// The quasi-static response under the static wheel loads at the same positions.
    pub static_responses: Vec<Vec<f64>>,
    /// Tyre contact forces (N, compression positive), `[tyre][step]`.
    pub contact_forces: Vec<Vec<f64>>,
    /// (tyre, time) of the first loss of contact of each tyre that lost it.
    pub contact_losses: Vec<(usize, f64)>,
    /// Bridge modal coordinates at every step (`[step][mode]`), when requested.
    pub modal: Option<Vec<Vec<f64>>>,
    /// Vehicle DOFs at every step, flattened: step k holds `[k*n_dof .. (k+1)*n_dof]`.
    pub vehicle: Vec<f64>,
}

impl Solution {
    /// Dynamic amplification of response `i`: max |dynamic| / max |static|.
    pub fn amplification(&self, i: usize) -> f64 {
        let d = self.responses[i].iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let s = self.static_responses[i]
            .iter()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        if s > 0.0 {
            d / s
        } else {
            f64::NAN
        }
    }
}

/// Pre-computed per-response recovery data.
struct Recovery {
    modal: DVector<f64>,
    flex: DVector<f64>,
    kinv: Vec<f64>,
}

impl Crossing {
    /// The default crossing of a bridge: from the start of the approach until the last axle
    /// leaves the last span.
    pub fn over(
        sys: &BridgeSystem,
        vehicle: &Vehicle,
        speed: f64,
        lane_center: f64,
        dt: f64,
    ) -> Crossing {
        Crossing {
            speed,
            lane_center,
            x_start: -sys.bridge.approach_length,
            x_end: sys.bridge.length() + vehicle.length(),
            dt,
            newmark: Newmark::default(),
        }
    }

    /// Checks the crossing against the models and returns the number of steps.
    pub fn validate(&self, sys: &BridgeSystem, vehicle: &Vehicle) -> Result<usize, SolveError> {
        let bad = |m: String| Err(SolveError::Input(m));
        if !(self.speed.is_finite() && self.speed > 0.0) {
            return bad(format!(
                "speed must be a positive number (m/s), found {}",
                self.speed
            ));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad(format!("time step must be positive, found {} s", self.dt));
        }
        let half = vehicle.half_width();
        if 2.0 * half >= sys.bridge.deck_width {
            return bad(format!(
                "the vehicle ({:.2} m between its outer wheels) is wider than the deck ({:.2} m)",
                2.0 * half,
                sys.bridge.deck_width
            ));
        }
        if self.lane_center - half < 0.0 || self.lane_center + half > sys.bridge.deck_width {
            return bad(format!(
                "with its centre line at y = {:.3} m the vehicle's wheels (±{:.3} m) run off the deck (0 to {:.3} m)",
                self.lane_center, half, sys.bridge.deck_width
            ));
        }
        // Accuracy: at least 10 steps in the shortest period that must be resolved (the
        // vehicle's highest mode and the bridge's fundamental), 20 steps along an element.
        let fv = vehicle.frequencies_hz().last().copied().unwrap_or(0.0);
        let fb = sys.modes.frequency_hz(0);
        let fmax = fv.max(fb);
        if self.dt > 1.0 / (10.0 * fmax) {
            return bad(format!(
                "time step {} s is too large for accuracy: the highest frequency to resolve is {:.2} Hz ({}), which needs dt <= {:.5} s (10 steps per period)",
                self.dt,
                fmax,
                if fv >= fb { "vehicle" } else { "bridge fundamental" },
                1.0 / (10.0 * fmax)
            ));
        }
        let steps = ((self.x_end - self.x_start) / self.speed / self.dt).ceil();
        if !(steps >= 1.0) {
            return bad("the crossing has no length: x_end must be beyond x_start".into());
        }
        if steps > 5.0e7 {
            return bad(format!(
                "{steps} time steps: choose a larger dt or a shorter run"
            ));
        }
        Ok(steps as usize)
    }
}

/// Options of a solve beyond the crossing itself.
#[derive(Clone, Debug, Default)]
pub struct SolveOptions {
    /// Keep the modal coordinates of every step.
    pub keep_modal: bool,
}

/// Runs one crossing.
pub fn solve(
    sys: &BridgeSystem,
    vehicle: &Vehicle,
    road: &RoadProfile,
    crossing: &Crossing,
    responses: &[ResponseSpec],
    opts: &SolveOptions,
) -> Result<Solution, SolveError> {
    let nsteps = crossing.validate(sys, vehicle)?;
    let nm = sys.n_modes();
    let nv = vehicle.n_dof();
    let nc = vehicle.contacts.len();
    let dt = crossing.dt;
    let v = crossing.speed;
    let Newmark { beta, gamma } = crossing.newmark;
    let a0 = 1.0 / (beta * dt * dt);
    let a1 = gamma / (beta * dt);
    let a2 = 1.0 / (beta * dt);
    let a3 = 1.0 / (2.0 * beta) - 1.0;
    let a4 = gamma / beta - 1.0;
    let a5 = dt / 2.0 * (gamma / beta - 2.0);

    let omega2 = &sys.modes.eigenvalues;
    let cq = &sys.modal_damping;
    let dq_inv: Vec<f64> = (0..nm)
        .map(|j| 1.0 / (omega2[j] + a1 * cq[j] + a0))
        .collect();

    // Vehicle constants.
    let vhat = &vehicle.stiffness + &vehicle.damping * a1 + &vehicle.mass * a0;
    let vhat_inv = if nv > 0 {
        vhat.clone()
            .cholesky()
            .ok_or_else(|| {
                SolveError::Input("vehicle effective matrix is not positive definite".into())
            })?
            .inverse()
    } else {
        DMatrix::zeros(0, 0)
    };
    let sel: Vec<&DVector<f64>> = vehicle.contacts.iter().map(|c| &c.selection).collect();
    // Z_i = V̂⁻¹ L_i and G_ij = L_iᵀ V̂⁻¹ L_j.
    let z: Vec<DVector<f64>> = sel.iter().map(|l| &vhat_inv * *l).collect();
    let g = DMatrix::from_fn(nc, nc, |i, j| if nv > 0 { sel[i].dot(&z[j]) } else { 0.0 });

    let recov: Vec<Recovery> = responses
        .iter()
        .map(|r| {
            let (modal, flex, kinv) = sys.correction_data(&r.functional);
            Recovery { modal, flex, kinv }
        })
        .collect();
    let corr = sys.options.static_correction;

    // Initial state: vehicle in static equilibrium on the road under its wheels, bridge at rest.
    let contact_pos = |t: f64, i: usize| -> (f64, f64) {
        let c = &vehicle.contacts[i];
        (crossing.x_start + v * t - c.x, crossing.lane_center + c.y)
    };
    let road_at = |x: f64, i: usize| -> (f64, f64) {
        let (r, s) = road.at(x, vehicle.contacts[i].y);
        (r, v * s)
    };
    let mut q = vec![0.0; nm];
    let mut qd = vec![0.0; nm];
    let mut qa = vec![0.0; nm];
    let mut u = DVector::<f64>::zeros(nv);
    let mut ud = DVector::<f64>::zeros(nv);
    let mut ua = DVector::<f64>::zeros(nv);
    if nv > 0 {
        let mut f = vehicle.gravity.clone();
        let mut fd = DVector::zeros(nv);
        for i in 0..nc {
            let (x, _) = contact_pos(0.0, i);
            let (r, rd) = road_at(x, i);
            f += sel[i] * (vehicle.contacts[i].k * r);
            fd += sel[i] * (vehicle.contacts[i].c * rd);
        }
        u = vehicle
            .stiffness
            .clone()
            .cholesky()
            .expect("vehicle stiffness checked at load")
            .solve(&f);
        ua = vehicle
            .mass
            .clone()
            .cholesky()
            .expect("mass checked")
            .solve(&fd);
    }

    let n_out = nsteps + 1;
    let mut sol = Solution {
        time: Vec::with_capacity(n_out),
        front_axle_x: Vec::with_capacity(n_out),
        responses: vec![Vec::with_capacity(n_out); responses.len()],
        static_responses: vec![Vec::with_capacity(n_out); responses.len()],
        contact_forces: vec![Vec::with_capacity(n_out); nc],
        contact_losses: vec![],
        modal: opts.keep_modal.then(|| Vec::with_capacity(n_out)),
        vehicle: Vec::with_capacity(n_out * nv),
    };
    let mut lost = vec![false; nc];

    // Work arrays.
    let mut p = vec![0.0; nc * nm]; // p_i = Φᵀ N_i, row i
    let mut shapes = vec![None; nc];
    let mut on: Vec<usize> = Vec::with_capacity(nc);
    let mut r = vec![0.0; nc];
    let mut rd = vec![0.0; nc];
    let mut bq = vec![0.0; nm];
    let mut hqc = vec![0.0; nm];
    let mut force = vec![0.0; nc];

    // Evaluates contacts at time t: which tyres are on the deck, their modal shapes, road.
    let locate = |t: f64,
                  on: &mut Vec<usize>,
                  p: &mut [f64],
                  shapes: &mut [Option<crate::dynamics::system::PointShape>],
                  r: &mut [f64],
                  rd: &mut [f64]| {
        on.clear();
        for i in 0..nc {
            let (x, y) = contact_pos(t, i);
            let (ri, rdi) = road_at(x, i);
            r[i] = ri;
            rd[i] = rdi;
            shapes[i] = sys.point_shape(x, y);
            if let Some(s) = &shapes[i] {
                sys.modal_shape(s, &mut p[i * nm..(i + 1) * nm]);
                on.push(i);
            }
        }
    };

    // Records the outputs of the current state.
    let record = |t: f64,
                  q: &[f64],
                  qd: &[f64],
                  u: &DVector<f64>,
                  ud: &DVector<f64>,
                  on: &[usize],
                  p: &[f64],
                  shapes: &[Option<crate::dynamics::system::PointShape>],
                  r: &[f64],
                  rd: &[f64],
                  force: &mut [f64],
                  sol: &mut Solution,
                  lost: &mut [bool]| {
        sol.time.push(t);
        sol.front_axle_x.push(crossing.x_start + v * t);
        for i in 0..nc {
            let c = &vehicle.contacts[i];
            if vehicle.is_force {
                force[i] = c.static_load;
            } else {
                let (yb, ybd) = if shapes[i].is_some() {
                    let pi = &p[i * nm..(i + 1) * nm];
                    (dot(pi, q), dot(pi, qd))
                } else {
                    (0.0, 0.0)
                };
                force[i] = c.k * (r[i] + yb - sel[i].dot(u)) + c.c * (rd[i] + ybd - sel[i].dot(ud));
            }
            sol.contact_forces[i].push(force[i]);
            if force[i] < 0.0 && !lost[i] {
                lost[i] = true;
                sol.contact_losses.push((i, t));
            }
        }
        for (k, rc) in recov.iter().enumerate() {
            let mut val = dot(rc.modal.as_slice(), q);
            let mut stat = 0.0;
            for &i in on {
                let s = shapes[i].as_ref().unwrap();
                let kn = s.dot(&rc.kinv);
                // bridge load vector: −F_i N_i
                if corr {
                    let pi = &p[i * nm..(i + 1) * nm];
                    val += -force[i] * (kn - dot(rc.flex.as_slice(), pi));
                }
                stat += -vehicle.contacts[i].static_load * kn;
            }
            sol.responses[k].push(val);
            sol.static_responses[k].push(stat);
        }
        if let Some(m) = sol.modal.as_mut() {
            m.push(q.to_vec());
        }
        sol.vehicle.extend(u.iter().copied());
    };

    locate(0.0, &mut on, &mut p, &mut shapes, &mut r, &mut rd);
    record(
        0.0, &q, &qd, &u, &ud, &on, &p, &shapes, &r, &rd, &mut force, &mut sol, &mut lost,
    );

    let mut shat = vec![0.0; nc];
    for (i, c) in vehicle.contacts.iter().enumerate() {
        shat[i] = c.k + a1 * c.c;
    }
    let mut hum = DVector::<f64>::zeros(nv);
    let mut huc = DVector::<f64>::zeros(nv);
    let mut bv = DVector::<f64>::zeros(nv);
    let mut wv = DVector::<f64>::zeros(nv);
    let mut dp = vec![0.0; nm];
    let mut rhs = vec![0.0; nc];
    let mut wy = vec![0.0; nc];
    let mut hmat = vec![0.0; nc * nc];
    let mut wmat = vec![0.0; nc * nc];
    let mut amat = vec![0.0; nc * nc];
    for step in 1..=nsteps {
        let t = step as f64 * dt;
        locate(t, &mut on, &mut p, &mut shapes, &mut r, &mut rd);
        // History terms.
        for j in 0..nm {
            let hm = a0 * q[j] + a2 * qd[j] + a3 * qa[j];
            hqc[j] = a1 * q[j] + a4 * qd[j] + a5 * qa[j];
            bq[j] = hm + cq[j] * hqc[j];
        }
        if vehicle.is_force {
            for &i in &on {
                let pi = &p[i * nm..(i + 1) * nm];
                let fi = vehicle.contacts[i].static_load;
                for j in 0..nm {
                    bq[j] -= fi * pi[j];
                }
            }
            for j in 0..nm {
                let qn = bq[j] * dq_inv[j];
                let an = a0 * (qn - q[j]) - a2 * qd[j] - a3 * qa[j];
                qd[j] += dt * ((1.0 - gamma) * qa[j] + gamma * an);
                qa[j] = an;
                q[j] = qn;
            }
        } else {
            // History vectors of the vehicle and the right-hand side b_v (no allocation).
            for k in 0..nv {
                hum[k] = a0 * u[k] + a2 * ud[k] + a3 * ua[k];
                huc[k] = a1 * u[k] + a4 * ud[k] + a5 * ua[k];
            }
            bv.copy_from(&vehicle.gravity);
            bv.gemv(1.0, &vehicle.mass, &hum, 1.0);
            bv.gemv(1.0, &vehicle.damping, &huc, 1.0);
            for i in 0..nc {
                let c = &vehicle.contacts[i];
                bv.axpy(c.k * r[i] + c.c * rd[i], sel[i], 1.0);
            }
            for &i in &on {
                let c = &vehicle.contacts[i];
                let pi = &p[i * nm..(i + 1) * nm];
                let phq = dot(pi, &hqc);
                let lhu = sel[i].dot(&huc);
                // bridge: −p_i(k r + c ṙ) + c_i p_i (p_iᵀ hq_c − L_iᵀ hu_c)
                let coef = -(c.k * r[i] + c.c * rd[i]) + c.c * (phq - lhu);
                for j in 0..nm {
                    bq[j] += coef * pi[j];
                }
                // vehicle: −c_i L_i p_iᵀ hq_c
                bv.axpy(-c.c * phq, sel[i], 1.0);
            }
            wv.gemv(1.0, &vhat_inv, &bv, 0.0);
            let no = on.len();
            // b̃_q = b_q + P Ŝ h, h_i = L_iᵀ w_v
            for &i in &on {
                let s = shat[i] * sel[i].dot(&wv);
                let pi = &p[i * nm..(i + 1) * nm];
                for j in 0..nm {
                    bq[j] += s * pi[j];
                }
            }
            if no > 0 {
                // W = Ŝ − Ŝ G Ŝ over the on-deck tyres; H = Pᵀ D⁻¹ P; solve (I + H W) y = Pᵀ D⁻¹ b̃_q.
                for (a, &i) in on.iter().enumerate() {
                    let pi = &p[i * nm..(i + 1) * nm];
                    for j in 0..nm {
                        dp[j] = pi[j] * dq_inv[j];
                    }
                    rhs[a] = dot(&dp[..nm], &bq);
                    for (b, &k) in on.iter().enumerate() {
                        hmat[a * no + b] = dot(&dp[..nm], &p[k * nm..(k + 1) * nm]);
                        wmat[a * no + b] =
                            if a == b { shat[i] } else { 0.0 } - shat[i] * g[(i, k)] * shat[k];
                    }
                }
                for a in 0..no {
                    for b in 0..no {
                        let mut acc = if a == b { 1.0 } else { 0.0 };
                        for c in 0..no {
                            acc += hmat[a * no + c] * wmat[c * no + b];
                        }
                        amat[a * no + b] = acc;
                    }
                }
                solve_dense_in_place(&mut amat[..no * no], &mut rhs[..no], no)
                    .ok_or_else(|| SolveError::Input("singular contact system".into()))?;
                for a in 0..no {
                    wy[a] = (0..no).map(|b| wmat[a * no + b] * rhs[b]).sum();
                }
            }
            for j in 0..nm {
                let mut s = bq[j];
                for (a, &i) in on.iter().enumerate() {
                    s -= p[i * nm + j] * wy[a];
                }
                let qn = s * dq_inv[j];
                let an = a0 * (qn - q[j]) - a2 * qd[j] - a3 * qa[j];
                qd[j] += dt * ((1.0 - gamma) * qa[j] + gamma * an);
                qa[j] = an;
                q[j] = qn;
            }
            // u = w_v + Σ Z_i Ŝ_i y_i
            for (a, &i) in on.iter().enumerate() {
                wv.axpy(shat[i] * rhs[a], &z[i], 1.0);
            }
            for k in 0..nv {
                let an = a0 * (wv[k] - u[k]) - a2 * ud[k] - a3 * ua[k];
                ud[k] += dt * ((1.0 - gamma) * ua[k] + gamma * an);
                ua[k] = an;
                u[k] = wv[k];
            }
        }
        record(
            t, &q, &qd, &u, &ud, &on, &p, &shapes, &r, &rd, &mut force, &mut sol, &mut lost,
        );
    }
    Ok(sol)
}

/// Gaussian elimination with partial pivoting of a small row-major system; x overwrites b.
fn solve_dense_in_place(a: &mut [f64], b: &mut [f64], n: usize) -> Option<()> {
    for col in 0..n {
        let piv =
            (col..n).max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))?;
        if a[piv * n + col] == 0.0 || !a[piv * n + col].is_finite() {
            return None;
        }
        if piv != col {
            for k in 0..n {
                a.swap(col * n + k, piv * n + k);
            }
            b.swap(col, piv);
        }
        let d = a[col * n + col];
        for row in col + 1..n {
            let f = a[row * n + col] / d;
            if f != 0.0 {
                for k in col..n {
                    a[row * n + k] -= f * a[col * n + k];
                }
                b[row] -= f * b[col];
            }
        }
    }
    for row in (0..n).rev() {
        let mut s = b[row];
        for k in row + 1..n {
            s -= a[row * n + k] * b[k];
        }
        b[row] = s / a[row * n + row];
    }
    Some(())
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
