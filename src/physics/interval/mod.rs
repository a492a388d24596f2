//! The interval analysis method (IAM) of the paper, and its references.
//!
//! Given interval parameters of the bridge and the vehicle, the IAM solves the midpoint
//! crossing (Eq. 8) and the sensitivity of every response to every parameter (Eq. 9, matrix
//! derivatives by central differences, Eq. 10), and bounds the first-order Taylor expansion
//! (Eq. 7) over the box: per time step (Eq. 11/12), for the bending moment with its E·I factor
//! (Eq. 14/15), and for the peak over the crossing. Subintervals (Eq. 16) tighten it, Monte
//! Carlo and direct global optimisation of the full model give references.
//!
//! All solves of perturbed or sampled models use the midpoint's retained mode shapes as their
//! reduced basis (`BridgeSystem::in_basis_of`), so every method bounds the same discrete model.
//! This module knows parameters, boxes and optimisation; the physics lives in `dynamics`.

pub mod bounds;
pub mod fit;
pub mod paper;
pub mod params;
pub mod pso;
pub mod reference;
pub mod refine;

use crate::dynamics::sensitivity::{solve_with_sensitivities, ModelDerivative};
use crate::dynamics::system::{
    BridgeSystem, ModalOptions, ResponseKind, ResponseLocation, ResponseSpec,
};
use crate::dynamics::vbi::{solve, Crossing, SolveOptions};
use crate::model::banded::SymBand;
use crate::model::road::RoadProfile;
use crate::model::vehicle::Vehicle;
use nalgebra::{DMatrix, DVector};
use params::{ParamError, ParametricModel};

#[derive(Debug, thiserror::Error)]
pub enum IntervalError {
    #[error(transparent)]
    Param(#[from] ParamError),
    #[error("{0}")]
    System(#[from] crate::dynamics::system::SystemError),
    #[error("{0}")]
    Solve(#[from] crate::dynamics::vbi::SolveError),
    #[error("{0}")]
    Input(String),
}

/// What to compute a crossing for: the road, the lane, the speed and the time step.
#[derive(Clone, Debug)]
pub struct Scenario {
    pub speed: f64,
    pub lane_center: f64,
    pub dt: f64,
    pub road: RoadProfile,
    /// Overrides of the default crossing extent.
    pub x_start: Option<f64>,
    pub x_end: Option<f64>,
}

impl Scenario {
    pub fn crossing(&self, sys: &BridgeSystem, vehicle: &Vehicle) -> Crossing {
        let mut c = Crossing::over(sys, vehicle, self.speed, self.lane_center, self.dt);
        if let Some(x) = self.x_start {
            c.x_start = x;
        }
        if let Some(x) = self.x_end {
            c.x_end = x;
        }
        c
    }
}

/// The midpoint model ready for analysis.
pub struct Analysis {
    pub model: ParametricModel,
    pub base: BridgeSystem,
    pub vehicle: Vehicle,
    pub locations: Vec<(ResponseKind, ResponseLocation)>,
    pub responses: Vec<ResponseSpec>,
    /// Bridge systems already built, by the values of the bridge parameters (a vertex or
    /// a fit iterate that changes only the vehicle reuses its bridge's factorisation).
    systems: std::sync::Mutex<std::collections::HashMap<Vec<u64>, std::sync::Arc<BridgeSystem>>>,
}

/// Midpoint responses, sensitivities and what the bounds need about each response.
#[derive(Clone, Debug)]
pub struct IamResult {
    pub time: Vec<f64>,
    pub front_axle_x: Vec<f64>,
    /// `[response][step]`
    pub midpoint: Vec<Vec<f64>>,
    /// `[parameter][response][step]`: ∂response/∂a_i with the response functional held at
    /// the midpoint.
    pub sensitivity: Vec<Vec<Vec<f64>>>,
    /// Radii Δa_i.
    pub radius: Vec<f64>,
    /// For each response, the parameters in its E·I factor (bending moment, Eq. 14) and the
    /// relative change of E·I per unit λ of each: EI(λ)/EI_c = Π (1 + ε_i λ_i).
    pub ei_factor: Vec<Vec<(usize, f64)>>,
    /// Number of solves of the equation of motion (1 midpoint + one per parameter).
    pub solves: usize,
}

impl Analysis {
    pub fn new(
        model: ParametricModel,
        locations: Vec<(ResponseKind, ResponseLocation)>,
        modal: ModalOptions,
    ) -> Result<Analysis, IntervalError> {
        let (bridge, vehicle) = model.build(&model.midpoint())?;
        let base = BridgeSystem::new(bridge, modal)?;
        let responses = locations
            .iter()
            .map(|(k, l)| base.response(k.clone(), l.clone()))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Analysis {
            model,
            base,
            vehicle,
            locations,
            responses,
            systems: Default::default(),
        })
    }

    /// The model (bridge system in the midpoint basis, vehicle) at parameter values `a`.
    pub fn system_at(
        &self,
        a: &[f64],
    ) -> Result<(std::sync::Arc<BridgeSystem>, Vehicle), IntervalError> {
        let key: Vec<u64> = (0..a.len())
            .filter(|&i| self.model.is_bridge_param(i))
            .map(|i| a[i].to_bits())
            .collect();
        let cached = self.systems.lock().ok().and_then(|m| m.get(&key).cloned());
        let (bridge, vehicle) = self.model.build(a)?;
        if let Some(sys) = cached {
            return Ok((sys, vehicle));
        }
        let sys = std::sync::Arc::new(BridgeSystem::in_basis_of(bridge, &self.base)?);
        if let Ok(mut m) = self.systems.lock() {
            // bounded: a campaign's boxes and fits visit a few hundred bridge values at most
            if m.len() > 512 {
                m.clear();
            }
            m.insert(key, sys.clone());
        }
        Ok((sys, vehicle))
    }

    /// Matrix derivatives at the midpoint by central differences (Eq. 10) with step
    /// δ_i = 1e-3·|a_c| (exact for terms linear or quadratic in a_i).
    pub fn derivatives(
        &self,
        center: &[f64],
        center_sys: &BridgeSystem,
    ) -> Result<Vec<ModelDerivative>, IntervalError> {
        let mut out = Vec::new();
        for i in 0..self.model.params.len() {
            let h = 1e-3 * center[i].abs().max(1e-12);
            let mut ap = center.to_vec();
            let mut am = center.to_vec();
            ap[i] += h;
            am[i] -= h;
            let (bp, vp) = self.model.build(&ap)?;
            let (bm, vm) = self.model.build(&am)?;
            let mut d = ModelDerivative::default();
            if self.model.is_bridge_param(i) {
                let (kp, mp) = bp.fe.assemble(&center_sys.map);
                let (km, mm) = bm.fe.assemble(&center_sys.map);
                let dk = SymBand::difference_quotient(&kp, &km, 2.0 * h);
                let dm = SymBand::difference_quotient(&mp, &mm, 2.0 * h);
                let phi = &center_sys.modes.shapes;
                let dkr = dk.project(phi);
                let dmr = dm.project(phi);
                if dkr.iter().any(|v| *v != 0.0) {
                    d.modal_k = Some(dkr);
                    d.bridge_k = Some(dk);
                }
                if dmr.iter().any(|v| *v != 0.0) {
                    d.modal_m = Some(dmr);
                }
            } else {
                let nz = |m: DMatrix<f64>| {
                    if m.iter().any(|v| *v != 0.0) {
                        Some(m)
                    } else {
                        None
                    }
                };
                d.vehicle_m = nz((&vp.mass - &vm.mass) / (2.0 * h));
                d.vehicle_c = nz((&vp.damping - &vm.damping) / (2.0 * h));
                d.vehicle_k = nz((&vp.stiffness - &vm.stiffness) / (2.0 * h));
                let g: DVector<f64> = (&vp.gravity - &vm.gravity) / (2.0 * h);
                if g.iter().any(|v| *v != 0.0) {
                    d.vehicle_gravity = Some(g);
                }
                d.tyre_k = vp
                    .contacts
                    .iter()
                    .zip(&vm.contacts)
                    .map(|(p, m)| (p.k - m.k) / (2.0 * h))
                    .collect();
                d.tyre_c = vp
                    .contacts
                    .iter()
                    .zip(&vm.contacts)
                    .map(|(p, m)| (p.c - m.c) / (2.0 * h))
                    .collect();
            }
            out.push(d);
        }
        Ok(out)
    }

    /// The IAM for the box centred at `center` with radii `radius` (the whole box, or one
    /// subinterval of it).
    pub fn iam_at(
        &self,
        scenario: &Scenario,
        center: &[f64],
        radius: &[f64],
    ) -> Result<IamResult, IntervalError> {
        let (sys, vehicle) = if center == self.model.midpoint().as_slice() {
            (None, None)
        } else {
            let (s, v) = self.system_at(center)?;
            (Some(s), Some(v))
        };
        let sys_ref: &BridgeSystem = sys.as_deref().unwrap_or(&self.base);
        let veh_ref = vehicle.as_ref().unwrap_or(&self.vehicle);
        let derivs = self.derivatives(center, sys_ref)?;
        let crossing = scenario.crossing(sys_ref, veh_ref);
        // Response functionals at this centre (a moment's E·I is the centre's).
        let responses: Vec<ResponseSpec> = self
            .locations
            .iter()
            .map(|(k, l)| sys_ref.response(k.clone(), l.clone()))
            .collect::<Result<_, _>>()?;
        let sol = solve_with_sensitivities(
            sys_ref,
            veh_ref,
            &scenario.road,
            &crossing,
            &responses,
            &derivs,
        )?;
        let ei_factor = self.ei_factors(center, radius)?;
        Ok(IamResult {
            time: sol.time,
            front_axle_x: sol.front_axle_x,
            midpoint: sol.responses,
            sensitivity: sol.sensitivities,
            radius: radius.to_vec(),
            ei_factor,
            solves: 1 + derivs.len(),
        })
    }

    /// The IAM over the whole box.
    pub fn iam(&self, scenario: &Scenario) -> Result<IamResult, IntervalError> {
        let c = self.model.midpoint();
        let r: Vec<f64> = self.model.params.iter().map(|p| p.radius).collect();
        self.iam_at(scenario, &c, &r)
    }

    /// For moment responses: how E·I of the element at the response changes with each
    /// parameter, per unit λ (ε_i = Δa_i · ∂ln(EI)/∂a_i), found by building the bridge at the
    /// interval ends.
    fn ei_factors(
        &self,
        center: &[f64],
        radius: &[f64],
    ) -> Result<Vec<Vec<(usize, f64)>>, IntervalError> {
        let mut out = vec![Vec::new(); self.locations.len()];
        let moment_idx: Vec<usize> = (0..self.locations.len())
            .filter(|&k| self.locations[k].0 == ResponseKind::Moment)
            .collect();
        if moment_idx.is_empty() {
            return Ok(out);
        }
        let ei_at = |a: &[f64]| -> Result<Vec<f64>, IntervalError> {
            let (b, _) = self.model.build(a)?;
            Ok(moment_idx
                .iter()
                .map(|&k| {
                    let loc = &self.locations[k].1;
                    let span = b.spans.iter().find(|s| s.number == loc.span).unwrap();
                    let line = span
                        .girders
                        .iter()
                        .find(|g| g.number == loc.girder)
                        .unwrap();
                    let x = span.x_start + loc.x_fraction * span.length;
                    // the girder element at x
                    let k = line
                        .nodes
                        .windows(2)
                        .position(|w| b.fe.nodes[w[1]].xyz[0] >= x - 1e-9)
                        .unwrap_or(0);
                    let (na, nb) = (line.nodes[k], line.nodes[k + 1]);
                    let e =
                        b.fe.elements
                            .iter()
                            .find(|e| {
                                (e.nodes[0] == na && e.nodes[1] == nb)
                                    || (e.nodes[0] == nb && e.nodes[1] == na)
                            })
                            .unwrap();
                    e.section.e * e.section.iy
                })
                .collect())
        };
        let ei0 = ei_at(center)?;
        for i in 0..self.model.params.len() {
            if !self.model.is_bridge_param(i) || radius[i] == 0.0 {
                continue;
            }
            let mut ap = center.to_vec();
            ap[i] += radius[i];
            let eip = ei_at(&ap)?;
            for (j, &k) in moment_idx.iter().enumerate() {
                let eps = eip[j] / ei0[j] - 1.0;
                if eps.abs() > 1e-12 {
                    out[k].push((i, eps));
                }
            }
        }
        Ok(out)
    }

    /// One full solve at parameter values `a`, with the response functionals of that model:
    /// the whole solution, whose `static_responses` (static wheel loads at the positions of
    /// the crossing) are what the alignment matches, free of the dynamics that a damaged or
    /// mis-modelled bridge changes.
    pub fn crossing_at(
        &self,
        scenario: &Scenario,
        a: &[f64],
    ) -> Result<crate::dynamics::vbi::Solution, IntervalError> {
        let (sys, vehicle) = self.system_at(a)?;
        let responses: Vec<ResponseSpec> = self
            .locations
            .iter()
            .map(|(k, l)| sys.response(k.clone(), l.clone()))
            .collect::<Result<_, _>>()?;
        let crossing = scenario.crossing(&sys, &vehicle);
        Ok(solve(
            &sys,
            &vehicle,
            &scenario.road,
            &crossing,
            &responses,
            &SolveOptions::default(),
        )?)
    }

    /// The time step of a crossing's solves at `speed` when none is set: 12 steps per period
    /// of the fastest dynamics the crossing excites — the vehicle's highest mode and the road
    /// roughness its tyres pass at this speed (wavelengths down to 0.25 m, about a tyre's
    /// contact length) — but never finer than `finest` (12 steps per period of the highest
    /// retained bridge mode, ≤ 2 ms) nor coarser than 5 ms. Bridge modes above what the
    /// crossing excites respond quasi-statically, which the average-acceleration scheme and the
    /// static correction carry at any step; at crawl speed this halves the solves' cost (the
    /// bench's 2.6 m/s crossing: peaks within 0.06 % of the 2 ms solve).
    pub fn crossing_dt(&self, speed: f64, finest: f64) -> f64 {
        let vehicle = self.vehicle.frequencies_hz().last().copied().unwrap_or(0.0);
        auto_time_step(vehicle, speed, finest, None).dt
    }

    /// The responses of one full solve at parameter values `a`.
    pub fn solve_at(&self, scenario: &Scenario, a: &[f64]) -> Result<Vec<Vec<f64>>, IntervalError> {
        Ok(self.crossing_at(scenario, a)?.responses)
    }
}

/// A time step chosen for a crossing (`dt = "auto"`), with why, for the output.
#[derive(Clone, Debug, PartialEq)]
pub struct AutoStep {
    /// The step (s).
    pub dt: f64,
    /// What decided it, e.g. "12 steps per period of 71.5 Hz (the roughness the tyres pass
    /// at 17.88 m/s, v / 0.25 m)".
    pub reason: String,
}

/// Shortest step [`auto_time_step`] takes to follow a profile's samples (s): finer profiles
/// are tyre-filtered first; a raw texture profile is not followed sample by sample.
pub const MIN_PROFILE_STEP_S: f64 = 1e-4;

/// The time step of a crossing at `speed` (m/s): 12 steps per period of the fastest
/// dynamics the crossing excites — the vehicle's highest mode `vehicle_hz` and the road
/// roughness its tyres pass (wavelengths down to 0.25 m, about a tyre's contact length) —
/// but never finer than `finest` (12 steps per period of the highest retained bridge mode)
/// nor coarser than 5 ms; and, on a profile sampled every `road_dx` m, at most one sample
/// per step (not below [`MIN_PROFILE_STEP_S`]), so the tyres pass every sample.
pub fn auto_time_step(vehicle_hz: f64, speed: f64, finest: f64, road_dx: Option<f64>) -> AutoStep {
    let road_hz = speed / 0.25;
    let f = vehicle_hz.max(road_hz);
    let mut step = if f > 0.0 && f.is_finite() {
        let dt = 1.0 / (12.0 * f);
        let what = if vehicle_hz >= road_hz {
            "the vehicle's highest mode".to_string()
        } else {
            format!("the roughness the tyres pass at {speed:.2} m/s, v / 0.25 m")
        };
        if dt < finest {
            AutoStep {
                dt: finest,
                reason: format!(
                    "the finest step, 12 per period of the highest retained bridge mode; {what}, {f:.1} Hz, gets fewer"
                ),
            }
        } else if dt > 5e-3f64.max(finest) {
            AutoStep {
                dt: 5e-3f64.max(finest),
                reason: "the coarsest step, 5 ms".into(),
            }
        } else {
            AutoStep {
                dt,
                reason: format!("12 steps per period of {f:.1} Hz ({what})"),
            }
        }
    } else {
        AutoStep {
            dt: finest,
            reason: "12 steps per period of the highest retained bridge mode".into(),
        }
    };
    if let Some(dx) = road_dx.filter(|d| d.is_finite() && *d > 0.0) {
        let per_sample = (dx / speed).max(MIN_PROFILE_STEP_S);
        if per_sample < step.dt && speed > 0.0 {
            step = AutoStep {
                dt: per_sample,
                reason: format!(
                    "one step per profile sample ({:.1} mm at {speed:.2} m/s)",
                    dx * 1000.0
                ),
            };
        }
    }
    step
}

/// A warning when a vehicle at `speed` moves farther per step `dt` than the road's sample
/// spacing `road_dx`: the tyres then skip profile detail. `None` when they do not.
pub fn time_step_skips_profile(road_dx: f64, speed: f64, dt: f64) -> Option<String> {
    let step = speed * dt;
    (step > road_dx * (1.0 + 1e-9)).then(|| {
        format!(
            "the vehicle moves {:.1} mm per time step but the profile is sampled every {:.1} mm (after filtering): the tyres skip profile detail",
            step * 1000.0,
            road_dx * 1000.0
        )
    })
}

/// The full derivative of each response w.r.t. each parameter (for a moment, including the
/// E·I factor of the functional): `[parameter][response][step]`.
pub fn full_sensitivities(r: &IamResult) -> Vec<Vec<Vec<f64>>> {
    let mut s = r.sensitivity.clone();
    for (k, factors) in r.ei_factor.iter().enumerate() {
        for &(i, eps) in factors {
            let per_unit = eps / r.radius[i];
            for (t, v) in s[i][k].iter_mut().enumerate() {
                *v += per_unit * r.midpoint[k][t];
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_time_step_takes_the_fastest_of_vehicle_roughness_and_profile() {
        // Roughness at 20 m/s: 80 Hz > a 3 Hz vehicle: 1 / (12 · 80) s.
        let s = auto_time_step(3.0, 20.0, 2e-4, None);
        assert!((s.dt - 1.0 / 960.0).abs() < 1e-15, "{s:?}");
        assert!(s.reason.contains("roughness"), "{s:?}");
        // A 100 Hz vehicle mode decides: 1 / 1200 s.
        let s = auto_time_step(100.0, 2.0, 2e-4, None);
        assert!((s.dt - 1.0 / 1200.0).abs() < 1e-15, "{s:?}");
        assert!(s.reason.contains("vehicle"), "{s:?}");
        // Never finer than the finest step, never coarser than 5 ms.
        assert_eq!(auto_time_step(3.0, 20.0, 2e-3, None).dt, 2e-3);
        assert_eq!(auto_time_step(1.0, 0.5, 1e-4, None).dt, 5e-3);
        // One step per sample of a 25 mm profile at 20 m/s: 1.25 ms < 2 ms.
        let s = auto_time_step(3.0, 20.0, 2e-3, Some(0.025));
        assert!((s.dt - 0.025 / 20.0).abs() < 1e-15, "{s:?}");
        assert!(s.reason.contains("profile sample"), "{s:?}");
        // A coarse profile changes nothing; a raw texture one stops at 0.1 ms.
        assert_eq!(auto_time_step(3.0, 20.0, 2e-3, Some(0.1)).dt, 2e-3);
        assert_eq!(
            auto_time_step(3.0, 20.0, 2e-3, Some(1e-4)).dt,
            MIN_PROFILE_STEP_S
        );
    }

    #[test]
    fn a_step_longer_than_the_profile_spacing_is_said() {
        assert!(time_step_skips_profile(0.025, 20.0, 1e-3).is_none());
        let w = time_step_skips_profile(0.001, 20.0, 1e-3).unwrap();
        assert!(
            w.contains("20.0 mm per time step") && w.contains("1.0 mm"),
            "{w}"
        );
    }
}
