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

use crate::dynamics::system::{BridgeSystem, PointShape, ResponseSpec};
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
/// Most time steps of one crossing (a 10 s crossing at dt = 10 µs); more is refused by
/// [`Crossing::validate`] rather than run for hours or exhaust memory.
pub const MAX_STEPS: usize = 1_000_000;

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
        if !self.lane_center.is_finite() {
            return bad(format!(
                "the lane's centre line must be a finite y in m, found {}",
                self.lane_center
            ));
        }
        if !(self.x_start.is_finite() && self.x_end.is_finite()) {
            return bad("the crossing's start and end must be finite positions in m".into());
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
        if steps > MAX_STEPS as f64 {
            return bad(format!(
                "time step {} s over a {:.2} s crossing gives {steps:.0} steps, more than the {MAX_STEPS} this program solves (memory grows with the steps); choose dt >= {:.2e} s",
                self.dt,
                (self.x_end - self.x_start) / self.speed,
                (self.x_end - self.x_start) / self.speed / MAX_STEPS as f64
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

/// State of the coupled system (or of one sensitivity of it): q, q̇, q̈ and u, u̇, ü.
#[derive(Clone, Debug)]
pub struct State {
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qa: Vec<f64>,
    pub u: DVector<f64>,
    pub ud: DVector<f64>,
    pub ua: DVector<f64>,
}

impl State {
    pub fn zeros(nm: usize, nv: usize) -> State {
        State {
            q: vec![0.0; nm],
            qd: vec![0.0; nm],
            qa: vec![0.0; nm],
            u: DVector::zeros(nv),
            ud: DVector::zeros(nv),
            ua: DVector::zeros(nv),
        }
    }
}

/// Recovery data of one response: Φᵀc, Φᵀc/ω² and K⁻¹c.
pub struct Recovery {
    pub modal: DVector<f64>,
    pub flex: DVector<f64>,
    pub kinv: Vec<f64>,
}

/// The Newmark machinery of one crossing: constants, the contacts of the current step, and
/// the factorised contact system, reusable for any number of right-hand sides (the midpoint
/// solution and each of its sensitivities share it, as Eq. 9 of the paper allows).
pub struct Stepper<'a> {
    pub sys: &'a BridgeSystem,
    pub vehicle: &'a Vehicle,
    pub road: &'a RoadProfile,
    pub crossing: &'a Crossing,
    pub nm: usize,
    pub nv: usize,
    pub nc: usize,
    a: [f64; 6],
    dq_inv: Vec<f64>,
    vhat_inv: DMatrix<f64>,
    /// Z_i = V̂⁻¹ L_i
    z: Vec<DVector<f64>>,
    /// G = Lᵀ V̂⁻¹ L
    g: DMatrix<f64>,
    shat: Vec<f64>,
    // Contacts at the current time.
    pub t: f64,
    /// Tyres on the deck.
    pub on: Vec<usize>,
    /// p_i = Φᵀ N_i, row i.
    pub p: Vec<f64>,
    pub shapes: Vec<Option<PointShape>>,
    /// Road elevation and its rate v·r' under each tyre.
    pub r: Vec<f64>,
    pub rd: Vec<f64>,
    // Factorised contact system (I + H W), row-major LU with row pivots.
    lu: Vec<f64>,
    piv: Vec<usize>,
    wmat: Vec<f64>,
    // Work arrays.
    hqc: Vec<f64>,
    bq: Vec<f64>,
    dp: Vec<f64>,
    rhs: Vec<f64>,
    wy: Vec<f64>,
    hum: DVector<f64>,
    huc: DVector<f64>,
    bv: DVector<f64>,
    wv: DVector<f64>,
}

impl<'a> Stepper<'a> {
    pub fn new(
        sys: &'a BridgeSystem,
        vehicle: &'a Vehicle,
        road: &'a RoadProfile,
        crossing: &'a Crossing,
    ) -> Result<Stepper<'a>, SolveError> {
        let nm = sys.n_modes();
        let nv = vehicle.n_dof();
        let nc = vehicle.contacts.len();
        let dt = crossing.dt;
        let Newmark { beta, gamma } = crossing.newmark;
        let a = [
            1.0 / (beta * dt * dt),
            gamma / (beta * dt),
            1.0 / (beta * dt),
            1.0 / (2.0 * beta) - 1.0,
            gamma / beta - 1.0,
            dt / 2.0 * (gamma / beta - 2.0),
        ];
        let omega2 = &sys.modes.eigenvalues;
        let dq_inv = (0..nm)
            .map(|j| 1.0 / (omega2[j] + a[1] * sys.modal_damping[j] + a[0]))
            .collect();
        let vhat = &vehicle.stiffness + &vehicle.damping * a[1] + &vehicle.mass * a[0];
        let vhat_inv = if nv > 0 {
            vhat.cholesky()
                .ok_or_else(|| {
                    SolveError::Input("vehicle effective matrix is not positive definite".into())
                })?
                .inverse()
        } else {
            DMatrix::zeros(0, 0)
        };
        let z: Vec<DVector<f64>> = vehicle
            .contacts
            .iter()
            .map(|c| &vhat_inv * &c.selection)
            .collect();
        let g = DMatrix::from_fn(nc, nc, |i, j| {
            if nv > 0 {
                vehicle.contacts[i].selection.dot(&z[j])
            } else {
                0.0
            }
        });
        let shat = vehicle.contacts.iter().map(|c| c.k + a[1] * c.c).collect();
        Ok(Stepper {
            sys,
            vehicle,
            road,
            crossing,
            nm,
            nv,
            nc,
            a,
            dq_inv,
            vhat_inv,
            z,
            g,
            shat,
            t: 0.0,
            on: Vec::with_capacity(nc),
            p: vec![0.0; nc * nm],
            shapes: vec![None; nc],
            r: vec![0.0; nc],
            rd: vec![0.0; nc],
            lu: vec![0.0; nc * nc],
            piv: vec![0; nc],
            wmat: vec![0.0; nc * nc],
            hqc: vec![0.0; nm],
            bq: vec![0.0; nm],
            dp: vec![0.0; nm],
            rhs: vec![0.0; nc],
            wy: vec![0.0; nc],
            hum: DVector::zeros(nv),
            huc: DVector::zeros(nv),
            bv: DVector::zeros(nv),
            wv: DVector::zeros(nv),
        })
    }

    /// Front-axle position at time t.
    pub fn front_x(&self, t: f64) -> f64 {
        self.crossing.x_start + self.crossing.speed * t
    }

    /// The modal shape p_i of tyre i (valid when it is on the deck).
    pub fn p_row(&self, i: usize) -> &[f64] {
        &self.p[i * self.nm..(i + 1) * self.nm]
    }

    /// Locates the contacts at time t and factorises the contact system of that step.
    pub fn prepare(&mut self, t: f64) -> Result<(), SolveError> {
        self.t = t;
        let (nm, nc) = (self.nm, self.nc);
        let v = self.crossing.speed;
        self.on.clear();
        for i in 0..nc {
            let c = &self.vehicle.contacts[i];
            let x = self.front_x(t) - c.x;
            let y = self.crossing.lane_center + c.y;
            let (ri, si) = self.road.at(x, c.y);
            self.r[i] = ri;
            self.rd[i] = v * si;
            self.shapes[i] = self.sys.point_shape(x, y);
            if let Some(s) = &self.shapes[i] {
                self.sys.modal_shape(s, &mut self.p[i * nm..(i + 1) * nm]);
                self.on.push(i);
            }
        }
        let no = self.on.len();
        if self.vehicle.is_force || no == 0 {
            return Ok(());
        }
        // W = Ŝ − Ŝ G Ŝ over the on-deck tyres; H = Pᵀ D⁻¹ P; A = I + H W.
        let mut hmat = vec![0.0; no * no];
        for (ai, &i) in self.on.iter().enumerate() {
            for j in 0..nm {
                self.dp[j] = self.p[i * nm + j] * self.dq_inv[j];
            }
            for (bi, &k) in self.on.iter().enumerate() {
                hmat[ai * no + bi] = dot(&self.dp, &self.p[k * nm..(k + 1) * nm]);
                self.wmat[ai * no + bi] = if ai == bi { self.shat[i] } else { 0.0 }
                    - self.shat[i] * self.g[(i, k)] * self.shat[k];
            }
        }
        for ai in 0..no {
            for bi in 0..no {
                let mut acc = if ai == bi { 1.0 } else { 0.0 };
                for ci in 0..no {
                    acc += hmat[ai * no + ci] * self.wmat[ci * no + bi];
                }
                self.lu[ai * no + bi] = acc;
            }
        }
        lu_factor(&mut self.lu[..no * no], &mut self.piv[..no], no)
            .ok_or_else(|| SolveError::Input("singular contact system".into()))
    }

    /// The forcing of the midpoint equation at the current step: bridge −Σ_on p_i(k r + c ṙ)
    /// (or −Σ P_i p_i for moving forces), vehicle F_G + Σ L_i (k r + c ṙ).
    pub fn road_forcing(&self, fq: &mut [f64], fv: &mut DVector<f64>) {
        fq.iter_mut().for_each(|x| *x = 0.0);
        let veh = self.vehicle;
        for &i in &self.on {
            let c = &veh.contacts[i];
            let f = if veh.is_force {
                c.static_load
            } else {
                c.k * self.r[i] + c.c * self.rd[i]
            };
            let pi = self.p_row(i);
            for j in 0..self.nm {
                fq[j] -= f * pi[j];
            }
        }
        if self.nv > 0 {
            fv.copy_from(&veh.gravity);
            for (i, c) in veh.contacts.iter().enumerate() {
                fv.axpy(c.k * self.r[i] + c.c * self.rd[i], &c.selection, 1.0);
            }
        }
    }

    /// Advances `st` by one step to the prepared time under the forcing (fq, fv) at that time:
    /// the Newmark histories, the vehicle condensed onto the contacts, the contact forces,
    /// then the new bridge and vehicle states.
    pub fn advance(&mut self, st: &mut State, fq: &[f64], fv: &DVector<f64>) {
        self.bridge_history(st, fq);
        if self.nv > 0 {
            self.vehicle_history(st, fv);
            if !self.on.is_empty() {
                self.solve_contacts();
            }
        }
        self.update_bridge(st);
        if self.nv > 0 {
            self.update_vehicle(st);
        }
    }

    /// The bridge's right-hand side b_q = f_q + h_m + C_q h_c from the Newmark histories.
    #[inline]
    fn bridge_history(&mut self, st: &State, fq: &[f64]) {
        let [a0, a1, a2, a3, a4, a5] = self.a;
        let cq = &self.sys.modal_damping;
        for j in 0..self.nm {
            let hm = a0 * st.q[j] + a2 * st.qd[j] + a3 * st.qa[j];
            self.hqc[j] = a1 * st.q[j] + a4 * st.qd[j] + a5 * st.qa[j];
            self.bq[j] = fq[j] + hm + cq[j] * self.hqc[j];
        }
    }

    /// The vehicle's right-hand side with the coupling damping of the history, its free
    /// response w_v = V̂⁻¹ b_v, and b̃_q = b_q + P Ŝ h with h_i = L_iᵀ w_v.
    #[inline]
    fn vehicle_history(&mut self, st: &State, fv: &DVector<f64>) {
        let [a0, a1, a2, a3, a4, a5] = self.a;
        let nm = self.nm;
        let veh = self.vehicle;
        for k in 0..self.nv {
            self.hum[k] = a0 * st.u[k] + a2 * st.ud[k] + a3 * st.ua[k];
            self.huc[k] = a1 * st.u[k] + a4 * st.ud[k] + a5 * st.ua[k];
        }
        self.bv.copy_from(fv);
        self.bv.gemv(1.0, &veh.mass, &self.hum, 1.0);
        self.bv.gemv(1.0, &veh.damping, &self.huc, 1.0);
        for &i in &self.on {
            let c = &veh.contacts[i];
            let pi = &self.p[i * nm..(i + 1) * nm];
            let phq = dot(pi, &self.hqc);
            let lhu = c.selection.dot(&self.huc);
            // coupling damping of the history: bridge c_i p_i (p_iᵀh_q − L_iᵀh_u),
            // vehicle −c_i L_i p_iᵀ h_q
            let coef = c.c * (phq - lhu);
            for j in 0..nm {
                self.bq[j] += coef * pi[j];
            }
            self.bv.axpy(-c.c * phq, &c.selection, 1.0);
        }
        self.wv.gemv(1.0, &self.vhat_inv, &self.bv, 0.0);
        for &i in &self.on {
            let s = self.shat[i] * veh.contacts[i].selection.dot(&self.wv);
            let pi = &self.p[i * nm..(i + 1) * nm];
            for j in 0..nm {
                self.bq[j] += s * pi[j];
            }
        }
    }

    /// The contact unknowns of the wheels on the bridge: y from the condensed system
    /// (LU-factored at `prepare`), and w_y = W y.
    #[inline]
    fn solve_contacts(&mut self) {
        let (nm, no) = (self.nm, self.on.len());
        for (ai, &i) in self.on.iter().enumerate() {
            let pi = &self.p[i * nm..(i + 1) * nm];
            let mut acc = 0.0;
            for j in 0..nm {
                acc += pi[j] * self.dq_inv[j] * self.bq[j];
            }
            self.rhs[ai] = acc;
        }
        lu_solve(
            &self.lu[..no * no],
            &self.piv[..no],
            &mut self.rhs[..no],
            no,
        );
        for ai in 0..no {
            self.wy[ai] = (0..no)
                .map(|bi| self.wmat[ai * no + bi] * self.rhs[bi])
                .sum();
        }
    }

    /// The new modal displacements q = D_q⁻¹ (b̃_q − P w_y), then velocities and accelerations.
    #[inline]
    fn update_bridge(&mut self, st: &mut State) {
        let [a0, _, a2, a3, _, _] = self.a;
        let (nm, nv) = (self.nm, self.nv);
        let dt = self.crossing.dt;
        let gamma = self.crossing.newmark.gamma;
        for j in 0..nm {
            let mut s = self.bq[j];
            if nv > 0 {
                for (ai, &i) in self.on.iter().enumerate() {
                    s -= self.p[i * nm + j] * self.wy[ai];
                }
            }
            let qn = s * self.dq_inv[j];
            let an = a0 * (qn - st.q[j]) - a2 * st.qd[j] - a3 * st.qa[j];
            st.qd[j] += dt * ((1.0 - gamma) * st.qa[j] + gamma * an);
            st.qa[j] = an;
            st.q[j] = qn;
        }
    }

    /// The new vehicle displacements u = w_v + Σ Z_i Ŝ_i y_i, then velocities and
    /// accelerations.
    #[inline]
    fn update_vehicle(&mut self, st: &mut State) {
        let [a0, _, a2, a3, _, _] = self.a;
        let dt = self.crossing.dt;
        let gamma = self.crossing.newmark.gamma;
        for (ai, &i) in self.on.iter().enumerate() {
            self.wv.axpy(self.shat[i] * self.rhs[ai], &self.z[i], 1.0);
        }
        for k in 0..self.nv {
            let an = a0 * (self.wv[k] - st.u[k]) - a2 * st.ud[k] - a3 * st.ua[k];
            st.ud[k] += dt * ((1.0 - gamma) * st.ua[k] + gamma * an);
            st.ua[k] = an;
            st.u[k] = self.wv[k];
        }
    }

    /// Initial state: the vehicle in static equilibrium on the road under its wheels (off the
    /// bridge), the bridge at rest.
    pub fn initial_state(&mut self) -> Result<State, SolveError> {
        self.prepare(0.0)?;
        let (nm, nv) = (self.nm, self.nv);
        let mut st = State::zeros(nm, nv);
        if nv > 0 {
            let veh = self.vehicle;
            let mut f = veh.gravity.clone();
            let mut fd = DVector::zeros(nv);
            for (i, c) in veh.contacts.iter().enumerate() {
                f.axpy(c.k * self.r[i], &c.selection, 1.0);
                fd.axpy(c.c * self.rd[i], &c.selection, 1.0);
            }
            st.u = veh
                .stiffness
                .clone()
                .cholesky()
                .expect("vehicle stiffness checked at load")
                .solve(&f);
            st.ua = veh
                .mass
                .clone()
                .cholesky()
                .expect("vehicle mass checked at load")
                .solve(&fd);
        }
        Ok(st)
    }

    /// Tyre contact forces of a state (compression positive).
    pub fn contact_forces(&self, st: &State, out: &mut [f64]) {
        for (i, c) in self.vehicle.contacts.iter().enumerate() {
            out[i] = if self.vehicle.is_force {
                c.static_load
            } else {
                let (yb, ybd) = if self.shapes[i].is_some() {
                    let pi = self.p_row(i);
                    (dot(pi, &st.q), dot(pi, &st.qd))
                } else {
                    (0.0, 0.0)
                };
                c.k * (self.r[i] + yb - c.selection.dot(&st.u))
                    + c.c * (self.rd[i] + ybd - c.selection.dot(&st.ud))
            };
        }
    }

    /// Value of a response for a state whose contact forces are `force`.
    pub fn response_value(&self, rc: &Recovery, st: &State, force: &[f64]) -> f64 {
        let mut val = dot(rc.modal.as_slice(), &st.q);
        if self.sys.options.static_correction {
            for &i in &self.on {
                let kn = self.shapes[i].as_ref().unwrap().dot(&rc.kinv);
                val -= force[i] * (kn - dot(rc.flex.as_slice(), self.p_row(i)));
            }
        }
        val
    }

    /// Quasi-static value of a response under the static wheel loads at the current positions.
    pub fn static_value(&self, rc: &Recovery) -> f64 {
        self.on
            .iter()
            .map(|&i| {
                -self.vehicle.contacts[i].static_load
                    * self.shapes[i].as_ref().unwrap().dot(&rc.kinv)
            })
            .sum()
    }
}

/// Recovery data of each response.
pub fn recoveries(sys: &BridgeSystem, responses: &[ResponseSpec]) -> Vec<Recovery> {
    responses
        .iter()
        .map(|r| {
            let (modal, flex, kinv) = sys.correction_data(&r.functional);
            Recovery { modal, flex, kinv }
        })
        .collect()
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
    let mut stp = Stepper::new(sys, vehicle, road, crossing)?;
    let (nm, nv, nc) = (stp.nm, stp.nv, stp.nc);
    let recov = recoveries(sys, responses);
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
    let mut force = vec![0.0; nc];
    let mut fq = vec![0.0; nm];
    let mut fv = DVector::<f64>::zeros(nv);
    let mut st = stp.initial_state()?;
    let mut record = |stp: &Stepper, st: &State, force: &mut [f64], sol: &mut Solution| {
        stp.contact_forces(st, force);
        sol.time.push(stp.t);
        sol.front_axle_x.push(stp.front_x(stp.t));
        for i in 0..nc {
            sol.contact_forces[i].push(force[i]);
            if force[i] < 0.0 && !lost[i] {
                lost[i] = true;
                sol.contact_losses.push((i, stp.t));
            }
        }
        for (k, rc) in recov.iter().enumerate() {
            sol.responses[k].push(stp.response_value(rc, st, force));
            sol.static_responses[k].push(stp.static_value(rc));
        }
        if let Some(m) = sol.modal.as_mut() {
            m.push(st.q.clone());
        }
        sol.vehicle.extend(st.u.iter().copied());
    };
    record(&stp, &st, &mut force, &mut sol);
    for step in 1..=nsteps {
        stp.prepare(step as f64 * crossing.dt)?;
        stp.road_forcing(&mut fq, &mut fv);
        stp.advance(&mut st, &fq, &fv);
        record(&stp, &st, &mut force, &mut sol);
    }
    Ok(sol)
}

/// LU factorisation with partial pivoting of a small row-major matrix, in place.
pub(crate) fn lu_factor(a: &mut [f64], piv: &mut [usize], n: usize) -> Option<()> {
    for col in 0..n {
        let p = (col..n).max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))?;
        piv[col] = p;
        if a[p * n + col] == 0.0 || !a[p * n + col].is_finite() {
            return None;
        }
        if p != col {
            for k in 0..n {
                a.swap(col * n + k, p * n + k);
            }
        }
        let d = a[col * n + col];
        for row in col + 1..n {
            let f = a[row * n + col] / d;
            a[row * n + col] = f;
            if f != 0.0 {
                for k in col + 1..n {
                    a[row * n + k] -= f * a[col * n + k];
                }
            }
        }
    }
    Some(())
}

/// Solves with the factors of [`lu_factor`]; x overwrites b.
pub(crate) fn lu_solve(lu: &[f64], piv: &[usize], b: &mut [f64], n: usize) {
    for col in 0..n {
        b.swap(col, piv[col]);
    }
    for row in 0..n {
        let mut s = b[row];
        for k in 0..row {
            s -= lu[row * n + k] * b[k];
        }
        b[row] = s;
    }
    for row in (0..n).rev() {
        let mut s = b[row];
        for k in row + 1..n {
            s -= lu[row * n + k] * b[k];
        }
        b[row] = s / lu[row * n + row];
    }
}

#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
