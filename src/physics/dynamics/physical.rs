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
    let nb = sys.map.n_free;
    if nb > 3000 {
        return Err(SolveError::Input(format!(
            "the physical-coordinate reference solver is dense; {nb} DOFs is too many"
        )));
    }
    let nv = vehicle.n_dof();
    let n = nb + nv;
    let nc = vehicle.contacts.len();
    let dt = crossing.dt;
    let v = crossing.speed;
    let (beta, gamma) = (crossing.newmark.beta, crossing.newmark.gamma);
    let a0 = 1.0 / (beta * dt * dt);
    let a1 = gamma / (beta * dt);
    let a2 = 1.0 / (beta * dt);
    let a3 = 1.0 / (2.0 * beta) - 1.0;
    let a4 = gamma / beta - 1.0;
    let a5 = dt / 2.0 * (gamma / beta - 2.0);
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
    let sel: Vec<DVector<f64>> = vehicle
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
    let pos = |t: f64, i: usize| {
        let c = &vehicle.contacts[i];
        (crossing.x_start + v * t - c.x, crossing.lane_center + c.y)
    };
    // State at time t: matrices and force.
    let build = |t: f64| -> (
        DMatrix<f64>,
        DMatrix<f64>,
        DVector<f64>,
        Vec<Option<DVector<f64>>>,
        Vec<(f64, f64)>,
    ) {
        let mut c = c0.clone();
        let mut k = k0.clone();
        let mut f = DVector::<f64>::zeros(n);
        if nv > 0 {
            f.rows_mut(nb, nv).copy_from(&vehicle.gravity);
        }
        let mut shapes = Vec::with_capacity(nc);
        let mut roads = Vec::with_capacity(nc);
        for i in 0..nc {
            let ct = &vehicle.contacts[i];
            let (x, y) = pos(t, i);
            let (r, s) = road.at(x, ct.y);
            let rd = v * s;
            roads.push((r, rd));
            let shape = sys.point_shape(x, y).map(|s| {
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
                f += &sel[i] * (ct.k * r + ct.c * rd);
                if let Some(nn) = &shape {
                    f -= nn * (ct.k * r + ct.c * rd);
                    let nn_t = nn.transpose();
                    let ln_t = sel[i].transpose();
                    k += (nn * &nn_t) * ct.k - (nn * &ln_t) * ct.k - (&sel[i] * &nn_t) * ct.k;
                    c += (nn * &nn_t) * ct.c - (nn * &ln_t) * ct.c - (&sel[i] * &nn_t) * ct.c;
                }
            }
            shapes.push(shape);
        }
        (c, k, f, shapes, roads)
    };
    let mut d = DVector::<f64>::zeros(n);
    let mut vel = DVector::<f64>::zeros(n);
    let mut acc = DVector::<f64>::zeros(n);
    if nv > 0 {
        // Vehicle in static equilibrium on the road, bridge at rest (the vehicle starts off it).
        let mut fv = vehicle.gravity.clone();
        for i in 0..nc {
            let (x, _) = pos(0.0, i);
            let (r, _) = road.at(x, vehicle.contacts[i].y);
            fv += &vehicle.contacts[i].selection * (vehicle.contacts[i].k * r);
        }
        let u = vehicle
            .stiffness
            .clone()
            .cholesky()
            .expect("checked")
            .solve(&fv);
        d.rows_mut(nb, nv).copy_from(&u);
        let mut fd = DVector::zeros(nv);
        for i in 0..nc {
            let (x, _) = pos(0.0, i);
            let (_, s) = road.at(x, vehicle.contacts[i].y);
            fd += &vehicle.contacts[i].selection * (vehicle.contacts[i].c * v * s);
        }
        let a = vehicle.mass.clone().cholesky().expect("checked").solve(&fd);
        acc.rows_mut(nb, nv).copy_from(&a);
    }
    let mut out = PhysicalSolution {
        time: vec![],
        responses: vec![vec![]; responses.len()],
        contact_forces: vec![vec![]; nc],
    };
    let record = |t: f64,
                  d: &DVector<f64>,
                  vel: &DVector<f64>,
                  shapes: &[Option<DVector<f64>>],
                  roads: &[(f64, f64)],
                  out: &mut PhysicalSolution| {
        out.time.push(t);
        for (k, r) in responses.iter().enumerate() {
            out.responses[k].push(r.functional.eval(&d.as_slice()[..nb]));
        }
        for i in 0..nc {
            let ct = &vehicle.contacts[i];
            let f = if vehicle.is_force {
                ct.static_load
            } else {
                let (yb, ybd) = shapes[i]
                    .as_ref()
                    .map(|s| (s.dot(d), s.dot(vel)))
                    .unwrap_or((0.0, 0.0));
                ct.k * (roads[i].0 + yb - sel[i].dot(d))
                    + ct.c * (roads[i].1 + ybd - sel[i].dot(vel))
            };
            out.contact_forces[i].push(f);
        }
    };
    let (_, _, _, shapes, roads) = build(0.0);
    record(0.0, &d, &vel, &shapes, &roads, &mut out);
    for step in 1..=nsteps {
        let t = step as f64 * dt;
        let (c, k, f, shapes, roads) = build(t);
        let keff = &k + &c * a1 + &m0 * a0;
        let hm = &d * a0 + &vel * a2 + &acc * a3;
        let hc = &d * a1 + &vel * a4 + &acc * a5;
        let rhs = f + &m0 * hm + &c * hc;
        let dn = keff
            .lu()
            .solve(&rhs)
            .ok_or_else(|| SolveError::Input("singular effective matrix".into()))?;
        let an = (&dn - &d) * a0 - &vel * a2 - &acc * a3;
        vel += (&acc * (1.0 - gamma) + &an * gamma) * dt;
        acc = an;
        d = dn;
        record(t, &d, &vel, &shapes, &roads, &mut out);
    }
    Ok(out)
}
