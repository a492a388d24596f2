//! A reference solver in physical coordinates: the same coupled equation of motion and the
//! same Newmark scheme as `vbi`, but with the full bridge mass, damping (Rayleigh) and
//! stiffness matrices, assembled densely with the tyre terms and factorised at every step.
//!
//! It is O(n³) per step and exists to verify the fast modal solver (and to let an engineer
//! check a small model). It shares contact geometry and response functionals with `vbi`
//! through [`BridgeSystem`], and nothing else.

use crate::dynamics::system::{BridgeSystem, ResponseSpec};
use crate::dynamics::vbi::{Crossing, SolveError};
use crate::model::road::RoadProfile;
use crate::model::vehicle::Vehicle;
use nalgebra::{DMatrix, DVector};

/// Histories of the responses (SI units), and the tyre forces.
pub struct PhysicalSolution {
    pub time: Vec<f64>,
    pub responses: Vec<Vec<f64>>,
    pub contact_forces: Vec<Vec<f64>>,
}

/// Solves one crossing in physical coordinates. Refuses models above 3,000 DOFs.
pub fn solve_physical(
    sys: &BridgeSystem,
    vehicle: &Vehicle,
    road: &RoadProfile,
    crossing: &Crossing,
    responses: &[ResponseSpec],
) -> Result<PhysicalSolution, SolveError> {
    let nsteps = crossing.validate(sys, vehicle)?;
    let model = Coupled::assemble(sys, vehicle, road, crossing)?;
    let nm = Newmark::of(crossing);
    let (mut d, mut vel, mut acc) = model.initial_state();
    let mut out = PhysicalSolution {
        time: vec![],
        responses: vec![vec![]; responses.len()],
        contact_forces: vec![vec![]; vehicle.contacts.len()],
    };
    let state = model.at(0.0);
    model.record(0.0, (&d, &vel), &state, responses, &mut out);
    for step in 1..=nsteps {
        let t = step as f64 * crossing.dt;
        let state = model.at(t);
        let keff = &state.k + &state.c * nm.a1 + &model.m0 * nm.a0;
        let hm = &d * nm.a0 + &vel * nm.a2 + &acc * nm.a3;
        let hc = &d * nm.a1 + &vel * nm.a4 + &acc * nm.a5;
        let rhs = &state.f + &model.m0 * hm + &state.c * hc;
        let dn = keff
            .lu()
            .solve(&rhs)
            .ok_or_else(|| SolveError::Input("singular effective matrix".into()))?;
        let an = (&dn - &d) * nm.a0 - &vel * nm.a2 - &acc * nm.a3;
        vel += (&acc * (1.0 - nm.gamma) + &an * nm.gamma) * crossing.dt;
        acc = an;
        d = dn;
        model.record(t, (&d, &vel), &state, responses, &mut out);
    }
    Ok(out)
}

/// The Newmark integration constants of a crossing's time step.
struct Newmark {
    gamma: f64,
    a0: f64,
    a1: f64,
    a2: f64,
    a3: f64,
    a4: f64,
    a5: f64,
}

impl Newmark {
    fn of(crossing: &Crossing) -> Newmark {
        let dt = crossing.dt;
        let (beta, gamma) = (crossing.newmark.beta, crossing.newmark.gamma);
        Newmark {
            gamma,
            a0: 1.0 / (beta * dt * dt),
            a1: gamma / (beta * dt),
            a2: 1.0 / (beta * dt),
            a3: 1.0 / (2.0 * beta) - 1.0,
            a4: gamma / beta - 1.0,
            a5: dt / 2.0 * (gamma / beta - 2.0),
        }
    }
}

/// The coupled system's time-independent matrices (bridge DOFs first, then the vehicle's)
/// and what the time-dependent tyre terms need.
struct Coupled<'a> {
    sys: &'a BridgeSystem,
    vehicle: &'a Vehicle,
    road: &'a RoadProfile,
    crossing: &'a Crossing,
    nb: usize,
    nv: usize,
    m0: DMatrix<f64>,
    c0: DMatrix<f64>,
    k0: DMatrix<f64>,
    /// Each tyre's selection of the vehicle DOF under it, in the coupled numbering.
    sel: Vec<DVector<f64>>,
}

/// The time-dependent part at one instant: damping and stiffness with the tyre terms, the
/// force, each tyre's bridge shape (None off the deck) and the road under it (r, dr/dt).
struct StepState {
    c: DMatrix<f64>,
    k: DMatrix<f64>,
    f: DVector<f64>,
    shapes: Vec<Option<DVector<f64>>>,
    roads: Vec<(f64, f64)>,
}

impl<'a> Coupled<'a> {
    fn assemble(
        sys: &'a BridgeSystem,
        vehicle: &'a Vehicle,
        road: &'a RoadProfile,
        crossing: &'a Crossing,
    ) -> Result<Coupled<'a>, SolveError> {
        let nb = sys.map.n_free;
        if nb > 3000 {
            return Err(SolveError::Input(format!(
                "the physical-coordinate reference solver is dense; {nb} DOFs is too many"
            )));
        }
        let nv = vehicle.n_dof();
        let n = nb + nv;
        let kb = sys.stiffness.to_dense();
        let mb = sys.mass.to_dense();
        let cb = &mb * sys.rayleigh_alpha + &kb * sys.rayleigh_beta;
        let mut m0 = DMatrix::<f64>::zeros(n, n);
        let mut c0 = DMatrix::<f64>::zeros(n, n);
        let mut k0 = DMatrix::<f64>::zeros(n, n);
        m0.view_mut((0, 0), (nb, nb)).copy_from(&mb);
        c0.view_mut((0, 0), (nb, nb)).copy_from(&cb);
        k0.view_mut((0, 0), (nb, nb)).copy_from(&kb);
        if nv > 0 {
            m0.view_mut((nb, nb), (nv, nv)).copy_from(&vehicle.mass);
            c0.view_mut((nb, nb), (nv, nv)).copy_from(&vehicle.damping);
            k0.view_mut((nb, nb), (nv, nv))
                .copy_from(&vehicle.stiffness);
        }
        let sel = vehicle
            .contacts
            .iter()
            .map(|c| {
                let mut g = DVector::zeros(n);
                if nv > 0 {
                    g.rows_mut(nb, nv).copy_from(&c.selection);
                }
                g
            })
            .collect();
        Ok(Coupled {
            sys,
            vehicle,
            road,
            crossing,
            nb,
            nv,
            m0,
            c0,
            k0,
            sel,
        })
    }

    /// Where tyre `i` is on the deck at time t.
    fn position(&self, t: f64, i: usize) -> (f64, f64) {
        let c = &self.vehicle.contacts[i];
        (
            self.crossing.x_start + self.crossing.speed * t - c.x,
            self.crossing.lane_center + c.y,
        )
    }

    /// Matrices and force at time t.
    fn at(&self, t: f64) -> StepState {
        let (vehicle, n, v) = (self.vehicle, self.nb + self.nv, self.crossing.speed);
        let mut c = self.c0.clone();
        let mut k = self.k0.clone();
        let mut f = DVector::<f64>::zeros(n);
        if self.nv > 0 {
            f.rows_mut(self.nb, self.nv).copy_from(&vehicle.gravity);
        }
        let nc = vehicle.contacts.len();
        let mut shapes = Vec::with_capacity(nc);
        let mut roads = Vec::with_capacity(nc);
        for (i, ct) in vehicle.contacts.iter().enumerate() {
            let (x, y) = self.position(t, i);
            let (r, s) = self.road.at(x, ct.y);
            let rd = v * s;
            roads.push((r, rd));
            let shape = self.sys.point_shape(x, y).map(|s| {
                let mut nvec = DVector::zeros(n);
                for (e, w) in s.iter() {
                    nvec[e] += w;
                }
                nvec
            });
            if vehicle.is_force {
                if let Some(nv_) = &shape {
                    f -= nv_ * ct.static_load;
                }
            } else {
                let sel = &self.sel[i];
                f += sel * (ct.k * r + ct.c * rd);
                if let Some(nn) = &shape {
                    f -= nn * (ct.k * r + ct.c * rd);
                    let nn_t = nn.transpose();
                    let ln_t = sel.transpose();
                    k += (nn * &nn_t) * ct.k - (nn * &ln_t) * ct.k - (sel * &nn_t) * ct.k;
                    c += (nn * &nn_t) * ct.c - (nn * &ln_t) * ct.c - (sel * &nn_t) * ct.c;
                }
            }
            shapes.push(shape);
        }
        StepState {
            c,
            k,
            f,
            shapes,
            roads,
        }
    }

    /// Displacement, velocity and acceleration at t = 0: the vehicle in static equilibrium on
    /// the road, the bridge at rest (the vehicle starts off it).
    fn initial_state(&self) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
        let (vehicle, n, nb, nv) = (self.vehicle, self.nb + self.nv, self.nb, self.nv);
        let mut d = DVector::<f64>::zeros(n);
        let vel = DVector::<f64>::zeros(n);
        let mut acc = DVector::<f64>::zeros(n);
        if nv > 0 {
            let mut fv = vehicle.gravity.clone();
            let mut fd = DVector::zeros(nv);
            for (i, ct) in vehicle.contacts.iter().enumerate() {
                let (x, _) = self.position(0.0, i);
                let (r, s) = self.road.at(x, ct.y);
                fv += &ct.selection * (ct.k * r);
                fd += &ct.selection * (ct.c * self.crossing.speed * s);
            }
            let u = vehicle
                .stiffness
                .clone()
                .cholesky()
                .expect("checked")
                .solve(&fv);
            d.rows_mut(nb, nv).copy_from(&u);
            let a = vehicle.mass.clone().cholesky().expect("checked").solve(&fd);
            acc.rows_mut(nb, nv).copy_from(&a);
        }
        (d, vel, acc)
    }

    /// Appends the responses and the tyre forces at time t.
    fn record(
        &self,
        t: f64,
        (d, vel): (&DVector<f64>, &DVector<f64>),
        state: &StepState,
        responses: &[ResponseSpec],
        out: &mut PhysicalSolution,
    ) {
        out.time.push(t);
        for (k, r) in responses.iter().enumerate() {
            out.responses[k].push(r.functional.eval(&d.as_slice()[..self.nb]));
        }
        for (i, ct) in self.vehicle.contacts.iter().enumerate() {
            let f = if self.vehicle.is_force {
                ct.static_load
            } else {
                let (yb, ybd) = state.shapes[i]
                    .as_ref()
                    .map(|s| (s.dot(d), s.dot(vel)))
                    .unwrap_or((0.0, 0.0));
                let sel = &self.sel[i];
                ct.k * (state.roads[i].0 + yb - sel.dot(d))
                    + ct.c * (state.roads[i].1 + ybd - sel.dot(vel))
            };
            out.contact_forces[i].push(f);
        }
    }
}
