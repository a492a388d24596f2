//! The truth of a bench campaign: the road, the random draws of each run, and the crossing
//! solved by the physical-coordinate solver on the truth model.

use super::models::{self, IntervalDef};
use super::{
    rng, uniform, BenchError, CaseSpec, ParamTruth, RunCase, RunTruth, SpeedClass, TruthClass,
    DAMAGED_E_FACTOR, INSIDE_FRACTION,
};
use crate::dynamics::physical_banded::solve_physical_banded;
use crate::dynamics::system::{BridgeSystem, ModalOptions, ResponseKind, ResponseLocation};
use crate::dynamics::vbi::{Crossing, Newmark};
use crate::interval::params::ParametricModel;
use crate::model::bridge::{Bridge, BridgeSpec};
use crate::model::road::{synthesize, Band, RoadProfile, RoughnessPsd, Track};
use crate::model::vehicle::Vehicle;
use std::fmt::Write as _;
use std::path::Path;

/// Wheel paths of the profile: ±this of the lane centre (m).
pub const HALF_TRACK: f64 = 0.95;
/// Profile sample interval (m).
pub const PROFILE_DX: f64 = 0.05;
/// Truth time step at fast and at crawl speeds (s); both also kept below a tenth of the
/// shortest period the solver must resolve.
pub const DT_FAST: f64 = 0.002;
pub const DT_CRAWL: f64 = 0.004;
/// Free vibration solved after the last axle leaves (s); later samples decay with
/// `FADE_TAU`.
pub const FREE_FAST: f64 = 1.0;
pub const FREE_CRAWL: f64 = 0.3;
pub const FADE_TAU: f64 = 0.15;

/// One instrumented point: deflection or bottom-fibre strain at midspan of a girder.
#[derive(Clone, Debug)]
pub struct SensorDef {
    pub id: String,
    pub kind: ResponseKind,
    pub girder: usize,
    pub y: f64,
    pub x: f64,
}

/// What every run of a case shares.
pub struct Setup {
    pub case: CaseSpec,
    pub nominal_bridge: Bridge,
    pub intervals: Vec<IntervalDef>,
    /// Parameters resolved on the nominal models (box, midpoints).
    pub nominal_params: ParametricModel,
    /// Parameters resolved on the truth bridge and the truck.
    pub truth_params: ParametricModel,
    pub vehicle: Vehicle,
    pub road: RoadProfile,
    pub road_x0: f64,
    pub erd_text: String,
    pub sensors: Vec<SensorDef>,
    pub lane_y: f64,
    /// Mixed into the seed so that different cases draw different runs from one seed.
    pub salt: u64,
}

/// FNV-1a of the case's bridge and truck names.
pub fn case_salt(case: &CaseSpec) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in case.bridge.name().bytes().chain(case.truck.name().bytes()) {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

impl Setup {
    pub fn new(case: &CaseSpec, seed: u64) -> Result<Setup, BenchError> {
        let (bspec, vspec) = models::nominal_specs(case.bridge, case.truck)?;
        let nominal_bridge = Bridge::from_spec(bspec.clone(), Path::new("bridge.toml"))
            .map_err(|e| BenchError::Model(e.to_string()))?;
        let vehicle = Vehicle::from_spec(vspec.clone(), Path::new("truck.toml"))
            .map_err(|e| BenchError::Model(e.to_string()))?;
        let intervals = case.truck.intervals();
        let nominal_params = models::parametric(&bspec, &vspec, &intervals)?;
        let truth_spec: BridgeSpec = models::truth_bridge_spec(&bspec);
        let truth_params = models::parametric(&truth_spec, &vspec, &intervals)?;
        let (_, lane_y, _) = case.bridge.lane();
        let length = nominal_bridge.length();
        let road_x0 = -(nominal_bridge.approach_length + vehicle.length() + 10.0);
        let road_len = -road_x0 + length + 60.0;
        let (road, erd_text) = road_profile(case, seed, road_x0, road_len)?;
        let sensors = sensors_of(&nominal_bridge);
        Ok(Setup {
            case: case.clone(),
            nominal_bridge,
            intervals,
            nominal_params,
            truth_params,
            vehicle,
            road,
            road_x0,
            erd_text,
            sensors,
            lane_y,
            salt: case_salt(case),
        })
    }
}

/// Deflection then strain at midspan of every girder of span 1.
fn sensors_of(bridge: &Bridge) -> Vec<SensorDef> {
    let span = &bridge.spans[0];
    let mut v = Vec::new();
    for (kind, tag) in [(ResponseKind::Deflection, "D"), (ResponseKind::Strain, "S")] {
        for g in &span.girders {
            v.push(SensorDef {
                id: format!("G{}-{tag}", g.number),
                kind: kind.clone(),
                girder: g.number,
                y: g.y,
                x: span.x_start + 0.5 * span.length,
            });
        }
    }
    v
}

/// The ISO 8608 profile of both wheel paths, de-meaned, at ERD precision (0.1 µm), and its
/// ERD text (mm). The returned profile is the one written, read back at that precision.
fn road_profile(
    case: &CaseSpec,
    seed: u64,
    x0: f64,
    len: f64,
) -> Result<(RoadProfile, String), BenchError> {
    let psd = RoughnessPsd::from_name(&case.road_class.to_string())
        .map_err(|e| BenchError::Model(e.to_string()))?;
    let road_seed = (seed ^ case_salt(case)).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x524f_4144;
    let raw = synthesize(
        &psd,
        Band::default(),
        x0,
        len,
        PROFILE_DX,
        &[HALF_TRACK, -HALF_TRACK],
        road_seed,
    )
    .map_err(|e| BenchError::Model(format!("road synthesis: {e}")))?;
    let n = raw.n_samples();
    let all: Vec<f64> = raw
        .tracks
        .iter()
        .flat_map(|t| t.elevation.iter().copied())
        .collect();
    let mean = all.iter().sum::<f64>() / all.len().max(1) as f64;
    let mm: Vec<Vec<f64>> = raw
        .tracks
        .iter()
        .map(|t| {
            t.elevation
                .iter()
                .map(|e| ((e - mean) * 1e7).round() / 1e4)
                .collect()
        })
        .collect();
    let mut erd = String::new();
    erd.push_str("ERDFILEV2.00\n");
    let _ = writeln!(
        erd,
        "{:>6},{:>8},{:>7},{:>7},{:>7},{:>13.4},{:>7},",
        2, n, -1, 1, 5, PROFILE_DX, -1
    );
    let _ = writeln!(
        erd,
        "TITLE   bench {} lane 1 wheel paths, ISO 8608 class {}, SYNTHETIC (src/testbench)",
        case.bridge.name(),
        case.road_class
    );
    erd.push_str("SHORTNAMLeft    Right   \nUNITSNAMmm      mm      \nXUNITS  m\nEND\n");
    for i in 0..n {
        let _ = writeln!(erd, "{:>10.4}{:>10.4}", mm[0][i], mm[1][i]);
    }
    let track = |name: &str, off: f64, e: &[f64]| Track {
        name: name.into(),
        lateral_offset: off,
        elevation: e.iter().map(|v| v * 1e-3).collect(),
    };
    let road = RoadProfile::new(
        x0,
        PROFILE_DX,
        vec![
            track("left", HALF_TRACK, &mm[0]),
            track("right", -HALF_TRACK, &mm[1]),
        ],
    )
    .map_err(|e| BenchError::Model(format!("road profile: {e}")))?;
    Ok((road, erd))
}

/// The random draws of one run.
pub struct RunPlan {
    pub id: String,
    pub case: RunCase,
    pub true_speed: f64,
    pub recorded_speed: f64,
    pub pre_trigger: f64,
    pub post_record: f64,
    pub entry_error: f64,
    pub values: Vec<f64>,
}

impl RunPlan {
    pub fn draw(
        setup: &Setup,
        rc: &RunCase,
        id: &str,
        seed: u64,
        index: u64,
    ) -> Result<RunPlan, BenchError> {
        let mut r = rng(seed ^ setup.salt, 1000 + index);
        let true_speed = match rc.speed {
            SpeedClass::Crawl => uniform(&mut r, 2.0, 3.0),
            SpeedClass::Fast => uniform(&mut r, 10.0, 22.0),
        };
        let speed_error = uniform(&mut r, -0.03, 0.03);
        let recorded_speed = (true_speed * (1.0 + speed_error) * 100.0).round() / 100.0;
        let pre_trigger = (uniform(&mut r, 2.0, 5.0) * 100.0).round() / 100.0;
        let post_record = (uniform(&mut r, 2.0, 4.0) * 100.0).round() / 100.0;
        let entry_error = uniform(&mut r, -0.009, 0.009);
        let mut values = Vec::new();
        for p in &setup.nominal_params.params {
            let lambda = uniform(&mut r, -INSIDE_FRACTION, INSIDE_FRACTION);
            values.push(if rc.truth == TruthClass::Damaged && p.name == "girder.E" {
                p.nominal[0] * DAMAGED_E_FACTOR
            } else {
                p.midpoint + lambda * p.radius
            });
        }
        Ok(RunPlan {
            id: id.to_string(),
            case: *rc,
            true_speed,
            recorded_speed,
            pre_trigger,
            post_record,
            entry_error,
            values,
        })
    }

    /// Front axle at the first support, s after the run start.
    pub fn entry_time(&self, setup: &Setup) -> f64 {
        self.pre_trigger + setup.nominal_bridge.approach_length / self.true_speed
    }

    /// Run duration: pre-trigger, approach, bridge and vehicle, post-record.
    pub fn duration(&self, setup: &Setup) -> f64 {
        let last_axle_off =
            (setup.nominal_bridge.length() + setup.vehicle.length()) / self.true_speed;
        ((self.entry_time(setup) + last_axle_off + self.post_record) * 100.0).ceil() / 100.0
    }
}

/// A solved run: its truth entry and the response histories on the truth time grid
/// (simulation time 0 = front axle at the start of the approach, `pre_trigger` after the
/// run start), one per [`Setup::sensors`] entry.
pub struct RunRecord {
    pub truth: RunTruth,
    pub dt: f64,
    pub histories: Vec<Vec<f64>>,
}

/// A crossing solved on the truth model: the truth bridge system and vehicle, the time step,
/// and one response history per [`Setup::sensors`] entry (time 0 = front axle at the start
/// of the approach).
pub struct TruthSolve {
    pub system: BridgeSystem,
    pub vehicle: Vehicle,
    pub dt: f64,
    pub histories: Vec<Vec<f64>>,
    pub seconds: f64,
}

/// Solves one crossing at parameter values `values` (in the order of the case's intervals)
/// and true speed `speed` on the truth model with the physical-coordinate solver.
pub fn solve_truth(
    setup: &Setup,
    values: &[f64],
    speed: f64,
    class: SpeedClass,
) -> Result<TruthSolve, BenchError> {
    let (bridge, vehicle) = setup
        .truth_params
        .build(values)
        .map_err(|e| BenchError::Model(format!("truth model: {e}")))?;
    let sys = BridgeSystem::new(bridge, ModalOptions::default())
        .map_err(|e| BenchError::Model(format!("truth bridge: {e}")))?;
    let responses = setup
        .sensors
        .iter()
        .map(|s| {
            let loc = ResponseLocation {
                span: 1,
                girder: s.girder,
                x_fraction: 0.5,
            };
            sys.response(s.kind.clone(), loc)
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| BenchError::Model(format!("truth responses: {e}")))?;
    let fmax = vehicle
        .frequencies_hz()
        .last()
        .copied()
        .unwrap_or(0.0)
        .max(sys.modes.frequency_hz(0));
    let (dt0, free) = match class {
        SpeedClass::Fast => (DT_FAST, FREE_FAST),
        SpeedClass::Crawl => (DT_CRAWL, FREE_CRAWL),
    };
    let dt = (dt0.min(0.95 / (10.0 * fmax)) * 1e4).floor() / 1e4;
    let crossing = Crossing {
        speed,
        lane_center: setup.lane_y,
        x_start: -sys.bridge.approach_length,
        x_end: sys.bridge.length() + vehicle.length() + speed * free,
        dt,
        newmark: Newmark::default(),
    };
    let t0 = std::time::Instant::now();
    let sol = solve_physical_banded(&sys, &vehicle, &setup.road, &crossing, &responses)
        .map_err(|e| BenchError::Solve(e.to_string()))?;
    Ok(TruthSolve {
        system: sys,
        vehicle,
        dt,
        histories: sol.responses,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Solves the run's crossing on the truth model (see [`solve_truth`]).
pub fn solve_run(setup: &Setup, plan: &RunPlan) -> Result<RunRecord, BenchError> {
    let ts = solve_truth(setup, &plan.values, plan.true_speed, plan.case.speed)
        .map_err(|e| BenchError::Solve(format!("run {}: {e}", plan.id)))?;
    let dofs = ts.system.map.n_free + ts.vehicle.n_dof();
    let truth = run_truth(setup, plan, &ts.histories, ts.seconds, dofs, ts.dt);
    Ok(RunRecord {
        truth,
        dt: ts.dt,
        histories: ts.histories,
    })
}

fn run_truth(
    setup: &Setup,
    plan: &RunPlan,
    histories: &[Vec<f64>],
    solve_seconds: f64,
    dofs: usize,
    dt: f64,
) -> RunTruth {
    let parameters: Vec<ParamTruth> = setup
        .nominal_params
        .params
        .iter()
        .zip(&plan.values)
        .map(|(p, &value)| ParamTruth {
            name: p.name.clone(),
            nominal: p.nominal[0],
            lower: p.lower(),
            upper: p.upper(),
            value,
            ratio_to_nominal: value / p.nominal[0],
            inside: value >= p.lower() && value <= p.upper(),
        })
        .collect();
    let inside_box = parameters.iter().all(|p| p.inside);
    let entry = plan.entry_time(setup);
    let (mut pd, mut ps) = (0.0f64, 0.0f64);
    for (s, h) in setup.sensors.iter().zip(histories) {
        for &y in h {
            match s.kind {
                ResponseKind::Deflection => pd = pd.min(y),
                _ => ps = ps.max(y),
            }
        }
    }
    RunTruth {
        id: plan.id.clone(),
        start: String::new(),
        kind: plan.case.kind(),
        case: plan.case,
        parameters,
        inside_box,
        expected_verdict: if inside_box { "pass" } else { "fail" }.into(),
        entry_time_s: entry,
        recorded_entry_time_s: plan
            .case
            .record_entry
            .then(|| ((entry + plan.entry_error) * 1000.0).round() / 1000.0),
        true_speed_mps: plan.true_speed,
        recorded_speed_mps: plan.recorded_speed,
        pre_trigger_s: plan.pre_trigger,
        post_record_s: plan.post_record,
        duration_s: plan.duration(setup),
        peak_deflection_m: pd,
        peak_strain: ps,
        solve_seconds,
        truth_dofs: dofs,
        truth_dt_s: dt,
    }
}

/// The truth value of history `h` at simulation time `t_sim` (linear between steps; 0 before
/// the start; after the solved free vibration, the last value decaying with `FADE_TAU`).
pub fn value_at(h: &[f64], dt: f64, t_sim: f64) -> f64 {
    if t_sim <= 0.0 || h.is_empty() {
        return 0.0;
    }
    let u = t_sim / dt;
    let last = (h.len() - 1) as f64;
    if u >= last {
        return h[h.len() - 1] * (-(t_sim - last * dt) / FADE_TAU).exp();
    }
    let i = u.floor() as usize;
    h[i] + (u - i as f64) * (h[i + 1] - h[i])
}
