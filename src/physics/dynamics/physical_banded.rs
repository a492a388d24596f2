//! The physical-coordinate reference solve of [`super::physical`], with the same equations,
//! initial state, Newmark scheme and outputs, but with the bridge kept in band storage.
//!
//! [`super::physical::solve_physical`] assembles the coupled matrices densely and factorises
//! them by LU at every step: O(n³) per step, minutes for a 300-DOF grillage at crawl speed.
//! Here the effective matrix is split into the bridge block (banded: K + a₁C + a₀M of the
//! bridge plus (k + a₁c)·N Nᵀ of each tyre on the deck, factorised by banded Cholesky at
//! every step, O(n·b²)), the vehicle block (dense, constant) and the tyre couplings
//! −(k + a₁c)·N Lᵀ, which are eliminated by a Schur complement on the vehicle DOFs with one
//! banded solve per tyre on the deck. Nothing is reduced or truncated: every bridge DOF is
//! kept, damping is the full Rayleigh matrix αM + βK, and the result equals
//! `solve_physical`'s to round-off (`tests/verdict_bench.rs` checks it). It is what the
//! independent test bench (`crate::testbench`) uses to make its "measurements".
//!
//! It shares contact geometry and response functionals with `vbi` through [`BridgeSystem`],
//! and nothing else (no modes, no static correction, no Woodbury on a modal block).

use crate::dynamics::physical::PhysicalSolution;
use crate::dynamics::system::{BridgeSystem, PointShape, ResponseSpec};
use crate::dynamics::vbi::{Crossing, SolveError};
use crate::model::banded::SymBand;
use crate::model::road::RoadProfile;
use crate::model::vehicle::Vehicle;
use nalgebra::{DMatrix, DVector};

/// Newmark constants a₀…a₅ of the crossing.
fn newmark_constants(c: &Crossing) -> [f64; 6] {
    let (beta, gamma, dt) = (c.newmark.beta, c.newmark.gamma, c.dt);
    [
        1.0 / (beta * dt * dt),
        gamma / (beta * dt),
        1.0 / (beta * dt),
        1.0 / (2.0 * beta) - 1.0,
        gamma / beta - 1.0,
        dt / 2.0 * (gamma / beta - 2.0),
    ]
}

/// The constant bridge part K + a₁(αM + βK) + a₀M in band storage of half bandwidth `bw`.
fn bridge_effective(sys: &BridgeSystem, a0: f64, a1: f64, bw: usize) -> SymBand {
    let n = sys.map.n_free;
    let (alpha, beta) = (sys.rayleigh_alpha, sys.rayleigh_beta);
    let kb = sys.stiffness.bandwidth().max(sys.mass.bandwidth());
    let mut out = SymBand::zeros(n, bw.max(kb));
    for i in 0..n {
        for j in i.saturating_sub(kb)..=i {
            let (k, m) = (sys.stiffness.get(i, j), sys.mass.get(i, j));
            let v = k + a1 * (alpha * m + beta * k) + a0 * m;
            if v != 0.0 {
                out.add(i, j, v);
            }
        }
    }
    out
}

fn span_of(s: &PointShape) -> usize {
    let (lo, hi) = s
        .iter()
        .fold((usize::MAX, 0), |(a, b), (e, _)| (a.min(e), b.max(e)));
    hi.saturating_sub(lo)
}

/// One tyre's state at a step: road elevation and rate, and its deck shape (if on the deck).
struct Tyre {
    r: f64,
    rd: f64,
    shape: Option<PointShape>,
}

/// Bridge-side y = C_b x with C_b = αM + βK (banded).
fn bridge_damping_mul(sys: &BridgeSystem, x: &[f64], tmp: &mut [f64], y: &mut [f64]) {
    sys.mass.mul_vec(x, y);
    sys.stiffness.mul_vec(x, tmp);
    for (yi, ti) in y.iter_mut().zip(tmp.iter()) {
        *yi = sys.rayleigh_alpha * *yi + sys.rayleigh_beta * ti;
    }
}

/// Solves one crossing in physical coordinates, bridge banded (see the module docs).
pub fn solve_physical_banded(
    sys: &BridgeSystem,
    vehicle: &Vehicle,
    road: &RoadProfile,
    crossing: &Crossing,
    responses: &[ResponseSpec],
) -> Result<PhysicalSolution, SolveError> {
    let nsteps = crossing.validate(sys, vehicle)?;
    let st = Stepper::new(sys, vehicle, road, crossing);
    st.run(nsteps, responses)
}

struct Stepper<'a> {
    sys: &'a BridgeSystem,
    veh: &'a Vehicle,
    road: &'a RoadProfile,
    cr: &'a Crossing,
    a: [f64; 6],
    nb: usize,
    nv: usize,
    /// Constant vehicle block K + a₁C + a₀M and the vehicle's C (tyres to ground included).
    avv: DMatrix<f64>,
    base: SymBand,
}

impl<'a> Stepper<'a> {
    fn new(
        sys: &'a BridgeSystem,
        veh: &'a Vehicle,
        road: &'a RoadProfile,
        cr: &'a Crossing,
    ) -> Self {
        let a = newmark_constants(cr);
        let nv = veh.n_dof();
        let avv = if nv > 0 {
            &veh.stiffness + &veh.damping * a[1] + &veh.mass * a[0]
        } else {
            DMatrix::zeros(0, 0)
        };
        let base = bridge_effective(sys, a[0], a[1], 0);
        Stepper {
            sys,
            veh,
            road,
            cr,
            a,
            nb: sys.map.n_free,
            nv,
            avv,
            base,
        }
    }

    fn tyres(&mut self, t: f64) -> Vec<Tyre> {
        let mut out = Vec::with_capacity(self.veh.contacts.len());
        for c in &self.veh.contacts {
            let x = self.cr.x_start + self.cr.speed * t - c.x;
            let (r, s) = self.road.at(x, c.y);
            let shape = self.sys.point_shape(x, self.cr.lane_center + c.y);
            if let Some(sh) = &shape {
                let need = span_of(sh);
                if need > self.base.bandwidth() {
                    self.base = bridge_effective(self.sys, self.a[0], self.a[1], need);
                }
            }
            out.push(Tyre {
                r,
                rd: self.cr.speed * s,
                shape,
            });
        }
        out
    }

    /// Initial state: vehicle in static equilibrium on the road, bridge at rest.
    fn initial(&mut self) -> Result<(DVector<f64>, DVector<f64>, DVector<f64>), SolveError> {
        let n = self.nb + self.nv;
        let (mut d, vel, mut acc) = (DVector::zeros(n), DVector::zeros(n), DVector::zeros(n));
        if self.nv > 0 {
            let tyres = self.tyres(0.0);
            let mut fv = self.veh.gravity.clone();
            let mut fd = DVector::zeros(self.nv);
            for (c, ty) in self.veh.contacts.iter().zip(&tyres) {
                fv += &c.selection * (c.k * ty.r);
                fd += &c.selection * (c.c * ty.rd);
            }
            let bad = || SolveError::Input("vehicle matrices are not positive definite".into());
            let u = self
                .veh
                .stiffness
                .clone()
                .cholesky()
                .ok_or_else(bad)?
                .solve(&fv);
            d.rows_mut(self.nb, self.nv).copy_from(&u);
            let a = self.veh.mass.clone().cholesky().ok_or_else(bad)?.solve(&fd);
            acc.rows_mut(self.nb, self.nv).copy_from(&a);
        }
        Ok((d, vel, acc))
    }

    fn record(
        &self,
        t: f64,
        d: &DVector<f64>,
        vel: &DVector<f64>,
        tyres: &[Tyre],
        rs: &[ResponseSpec],
        out: &mut PhysicalSolution,
    ) {
        let nb = self.nb;
        out.time.push(t);
        for (k, r) in rs.iter().enumerate() {
            out.responses[k].push(r.functional.eval(&d.as_slice()[..nb]));
        }
        for (i, (c, ty)) in self.veh.contacts.iter().zip(tyres).enumerate() {
            let f = if self.veh.is_force {
                c.static_load
            } else {
                let (yb, ybd) = ty
                    .shape
                    .as_ref()
                    .map(|s| (s.dot(d.as_slice()), s.dot(vel.as_slice())))
                    .unwrap_or((0.0, 0.0));
                let (zv, zvd) = if self.nv > 0 {
                    (
                        c.selection.dot(&d.rows(nb, self.nv)),
                        c.selection.dot(&vel.rows(nb, self.nv)),
                    )
                } else {
                    (0.0, 0.0)
                };
                c.k * (ty.r + yb - zv) + c.c * (ty.rd + ybd - zvd)
            };
            out.contact_forces[i].push(f);
        }
    }

    fn run(mut self, nsteps: usize, rs: &[ResponseSpec]) -> Result<PhysicalSolution, SolveError> {
        let nc = self.veh.contacts.len();
        let mut out = PhysicalSolution {
            time: vec![],
            responses: vec![vec![]; rs.len()],
            contact_forces: vec![vec![]; nc],
        };
        let (mut d, mut vel, mut acc) = self.initial()?;
        let tyres = self.tyres(0.0);
        self.record(0.0, &d, &vel, &tyres, rs, &mut out);
        let [a0, a1, a2, a3, a4, a5] = self.a;
        let gamma = self.cr.newmark.gamma;
        let dt = self.cr.dt;
        for step in 1..=nsteps {
            let t = step as f64 * dt;
            let tyres = self.tyres(t);
            let hm = &d * a0 + &vel * a2 + &acc * a3;
            let hc = &d * a1 + &vel * a4 + &acc * a5;
            let dn = self.step(&tyres, &hm, &hc)?;
            let an = (&dn - &d) * a0 - &vel * a2 - &acc * a3;
            vel += (&acc * (1.0 - gamma) + &an * gamma) * dt;
            acc = an;
            d = dn;
            self.record(t, &d, &vel, &tyres, rs, &mut out);
        }
        Ok(out)
    }
}

impl Stepper<'_> {
    /// The right-hand side f + M·hm + C(t)·hc, bridge rows then vehicle rows.
    fn rhs(
        &self,
        tyres: &[Tyre],
        hm: &DVector<f64>,
        hc: &DVector<f64>,
    ) -> (Vec<f64>, DVector<f64>) {
        let (nb, nv) = (self.nb, self.nv);
        let (hm_b, hc_b) = (&hm.as_slice()[..nb], &hc.as_slice()[..nb]);
        let mut rb = vec![0.0; nb];
        let mut tmp = vec![0.0; nb];
        let mut cb = vec![0.0; nb];
        self.sys.mass.mul_vec(hm_b, &mut rb);
        bridge_damping_mul(self.sys, hc_b, &mut tmp, &mut cb);
        rb.iter_mut().zip(&cb).for_each(|(r, c)| *r += c);
        let mut rv = DVector::zeros(nv);
        if nv > 0 {
            let (hm_v, hc_v) = (hm.rows(nb, nv), hc.rows(nb, nv));
            rv = &self.veh.gravity + &self.veh.mass * hm_v + &self.veh.damping * hc_v;
        }
        for (c, ty) in self.veh.contacts.iter().zip(tyres) {
            if self.veh.is_force {
                if let Some(s) = &ty.shape {
                    s.iter().for_each(|(e, w)| rb[e] -= w * c.static_load);
                }
                continue;
            }
            let road = c.k * ty.r + c.c * ty.rd;
            rv += &c.selection * road;
            if let Some(s) = &ty.shape {
                let n_hc = s.dot(hc_b);
                let l_hc = c.selection.dot(&hc.rows(nb, nv));
                s.iter()
                    .for_each(|(e, w)| rb[e] += w * (c.c * (n_hc - l_hc) - road));
                rv -= &c.selection * (c.c * n_hc);
            }
        }
        (rb, rv)
    }

    /// Solves the effective system of one step (see the module docs).
    fn step(
        &self,
        tyres: &[Tyre],
        hm: &DVector<f64>,
        hc: &DVector<f64>,
    ) -> Result<DVector<f64>, SolveError> {
        let (nb, nv) = (self.nb, self.nv);
        let (rb, rv) = self.rhs(tyres, hm, hc);
        let coupled = !self.veh.is_force;
        let mut abb = self.base.clone();
        // (tyre index, k + a₁c) of the tyres on the deck
        let mut on: Vec<(usize, f64)> = Vec::new();
        for (i, (c, ty)) in self.veh.contacts.iter().zip(tyres).enumerate() {
            if let (true, Some(s)) = (coupled, &ty.shape) {
                let w = c.k + self.a[1] * c.c;
                for (e1, w1) in s.iter() {
                    for (e2, w2) in s.iter() {
                        if e2 <= e1 {
                            abb.add(e1, e2, w * w1 * w2);
                        }
                    }
                }
                on.push((i, w));
            }
        }
        let fac = abb
            .cholesky()
            .map_err(|e| SolveError::Input(format!("effective bridge matrix: {e}")))?;
        let y = fac.solve(&rb);
        let shape = |i: usize| tyres[i].shape.as_ref().expect("on the deck");
        let z: Vec<Vec<f64>> = on
            .iter()
            .map(|&(i, _)| {
                let mut v = vec![0.0; nb];
                shape(i).iter().for_each(|(e, w)| v[e] += w);
                fac.solve_in_place(&mut v);
                v
            })
            .collect();
        let mut xv = DVector::zeros(nv);
        if nv > 0 {
            let mut s = self.avv.clone();
            let mut r = rv;
            for &(i, wi) in &on {
                let li = &self.veh.contacts[i].selection;
                r += li * (wi * shape(i).dot(&y));
                for (b, &(j, wj)) in on.iter().enumerate() {
                    let g = wi * wj * shape(i).dot(&z[b]);
                    s -= li * self.veh.contacts[j].selection.transpose() * g;
                }
            }
            xv = s
                .lu()
                .solve(&r)
                .ok_or_else(|| SolveError::Input("singular vehicle Schur complement".into()))?;
        }
        let mut x = DVector::zeros(nb + nv);
        x.as_mut_slice()[..nb].copy_from_slice(&y);
        for (b, &(j, wj)) in on.iter().enumerate() {
            let f = wj * self.veh.contacts[j].selection.dot(&xv);
            for (xe, ze) in x.as_mut_slice()[..nb].iter_mut().zip(&z[b]) {
                *xe += ze * f;
            }
        }
        if nv > 0 {
            x.rows_mut(nb, nv).copy_from(&xv);
        }
        Ok(x)
    }
}
