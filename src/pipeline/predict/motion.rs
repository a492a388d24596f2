//! The deck's dynamic deflected shape from the midpoint solution, for the replay.
//!
//! [`midpoint_motions`] rebuilds, for every run that `predict` recorded, the crossing the
//! bounds were computed for (the same models, road, time step and fitted speed, mirrored for
//! a run in −x) and solves it once at the midpoint parameters, keeping the modal
//! coordinates. At frames decimated in time (`fps`) it recovers the vertical displacement
//! of the girder nodes the way the responses are recovered, d = Φq + (K⁻¹ − ΦΩ⁻²Φᵀ) f(t)
//! with f the tyre contact forces, from half a second before the entry, and maps the frame times onto the record's clock with
//! the run's fitted entry. Everything is returned in the bridge's own frame (x along, y
//! across from the deck's left edge), so that a viewer draws it without knowing mirroring.
//!
//! It knows predict's scenario construction and the interval method's API; it knows no
//! viewer and writes nothing.

use super::{
    default_dt, direction_model, modal_options, param_file, run_crossing, run_direction,
    ModelSpecs, PredictError, PredictOptions, RunContext, RunCrossing,
};
use crate::dynamics::system::BridgeSystem;
use crate::dynamics::vbi::{solve, SolveOptions};
use crate::interval::{Analysis, Scenario};
use crate::model::bridge::{Bridge, BridgeSpec};
use crate::model::vehicle::VehicleSpec;
use crate::store::records::{from_metadata, prediction_record_name, PredictionRecord};
use crate::store::{CampaignReader, RunRecord};
use std::path::Path;

/// Most frames per second a motion is sampled at (and the fewest, 1).
pub const MAX_FPS: f64 = 200.0;

/// Most modes of the replay's solve (predict keeps up to 80 below 0.4 × the sample rate).
pub const MAX_MODES: usize = 30;

/// The deck's motion during one run, in the bridge's own frame.
#[derive(Clone, Debug, Default)]
pub struct DeckMotion {
    pub run: String,
    /// Girder nodes (x, y), m; `girder_lines` and `cross_lines` index into them.
    pub nodes: Vec<[f64; 2]>,
    /// One polyline per girder and span, ordered along x.
    pub girder_lines: Vec<Vec<usize>>,
    /// One polyline across the girders at every node station of a span.
    pub cross_lines: Vec<Vec<usize>>,
    /// Frame times on the record's clock (ns).
    pub times_ns: Vec<u64>,
    /// Front-axle position along the bridge at each frame (m, bridge frame; the axle moves
    /// towards decreasing x in a run in −x).
    pub front_x: Vec<f64>,
    /// Tyre contact points (x, y) at each frame.
    pub wheels: Vec<Vec<[f64; 2]>>,
    /// Vertical displacement (m, up positive) of every node at every frame: `[frame][node]`.
    pub uz: Vec<Vec<f32>>,
}

/// The midpoint dynamic deflected shape of every predicted run at `fps` frames per second.
/// A run without a prediction record (predict was not run, or the file is a plain
/// campaign) is left out.
pub fn midpoint_motions(
    reader: &CampaignReader,
    fps: f64,
) -> Result<Vec<DeckMotion>, PredictError> {
    let fps = fps.clamp(1.0, MAX_FPS);
    let shown = reader.path().display().to_string();
    let m = reader.manifest().clone();
    let manifest_file = format!("{shown} (attachment campaign.toml)");
    let opts = PredictOptions::from_manifest(&m, &manifest_file)?;
    let opts = PredictOptions {
        dt: opts.dt_set.unwrap_or_else(|| default_dt(&m)),
        ..opts
    };
    let records = prediction_records(reader);
    if records.is_empty() || m.intervals.is_empty() {
        return Ok(vec![]);
    }
    let specs = CampaignSpecs::read(reader)?;
    let ctx = RunContext {
        shown: &shown,
        manifest_file: &manifest_file,
        sensors: &m.sensors,
        opts: &opts,
        bridge_len: specs.bridge.length(),
        deck_width: specs.bridge.deck_width,
        utc_offset: m.utc_offset(),
    };
    let runs: Vec<&RunRecord> = records.iter().map(|(r, _)| *r).collect();
    let (analyses, directions) = direction_analyses(&ctx, &m, &specs, &runs)?;
    let profile = reader.road_profile()?;
    use rayon::prelude::*;
    records
        .par_iter()
        .zip(directions.par_iter())
        .map(|((run, rec), &decreasing)| {
            let an = analyses[decreasing as usize].as_ref().expect("built above");
            run_motion(&ctx, an, run, rec, decreasing, &profile, fps)
        })
        .collect()
}

/// Every run with a prediction record, with that record.
fn prediction_records(reader: &CampaignReader) -> Vec<(&RunRecord, PredictionRecord)> {
    reader
        .runs()
        .iter()
        .filter_map(|r| {
            let md = reader.metadata(&prediction_record_name(&r.id))?;
            from_metadata::<PredictionRecord>(md).ok().map(|p| (r, p))
        })
        .collect()
}

/// The bridge and vehicle models attached to a campaign file, parsed.
struct CampaignSpecs {
    bridge_file: String,
    vehicle_file: String,
    bridge_spec: BridgeSpec,
    vehicle_spec: VehicleSpec,
    bridge: Bridge,
}

impl CampaignSpecs {
    fn read(reader: &CampaignReader) -> Result<Self, PredictError> {
        let specs = ModelSpecs::parse(reader.bridge_model()?, reader.vehicle_model()?)?;
        let bridge = Bridge::from_spec(specs.bridge.clone(), Path::new(&specs.bridge_file))
            .map_err(|e| PredictError::Model {
                file: specs.bridge_file.clone(),
                message: e.to_string(),
            })?;
        Ok(CampaignSpecs {
            bridge_file: specs.bridge_file,
            vehicle_file: specs.vehicle_file,
            bridge_spec: specs.bridge,
            vehicle_spec: specs.vehicle,
            bridge,
        })
    }
}

/// The midpoint model of each direction of travel the runs take, set up once (assembly,
/// modes), and each run's direction (true: in −x).
fn direction_analyses(
    ctx: &RunContext,
    m: &crate::campaign::Manifest,
    specs: &CampaignSpecs,
    runs: &[&RunRecord],
) -> Result<([Option<Analysis>; 2], Vec<bool>), PredictError> {
    let pfile = param_file(m, &specs.bridge_spec, &specs.vehicle_spec);
    let mut analyses: [Option<Analysis>; 2] = [None, None];
    let mut directions = Vec::new();
    for run in runs {
        let decreasing = run_direction(ctx, run)?;
        directions.push(decreasing);
        let slot = decreasing as usize;
        if analyses[slot].is_some() {
            continue;
        }
        let model = direction_model(
            (&specs.bridge_file, &specs.bridge_spec),
            (&specs.vehicle_file, &specs.vehicle_spec),
            &pfile,
            decreasing,
        )
        .map_err(|e| PredictError::Manifest {
            file: ctx.manifest_file.to_string(),
            field: "interval".into(),
            message: e.to_string(),
        })?;
        // The modes predict keeps, but at most MAX_MODES: the eigenproblem is most of the
        // cost, and the static correction carries the rest quasi-statically.
        let mut modal = modal_options(m);
        modal.max_modes = modal.max_modes.min(MAX_MODES);
        let an = Analysis::new(model, vec![], modal).map_err(|e| PredictError::Interval {
            file: specs.bridge_file.clone(),
            source: e,
        })?;
        analyses[slot] = Some(an);
    }
    Ok((analyses, directions))
}

/// Solves one run's midpoint crossing and samples its deflected shape.
fn run_motion(
    ctx: &RunContext,
    an: &Analysis,
    run: &RunRecord,
    rec: &PredictionRecord,
    decreasing: bool,
    profile: &crate::campaign::RoadProfile,
    fps: f64,
) -> Result<DeckMotion, PredictError> {
    let run_err = |message: String| PredictError::Run {
        file: ctx.shown.to_string(),
        run: run.id.clone(),
        message,
    };
    let speed = rec.speed_used;
    if !(speed.is_finite() && speed > 0.0) {
        return Err(run_err(format!(
            "the prediction record's speed_used must be a positive speed, found {speed}"
        )));
    }
    // The same crossing, road and extent as predict's.
    let RunCrossing {
        dt,
        lane,
        crossing: crossing0,
        road,
        free_x,
        ..
    } = run_crossing(ctx, an, run, decreasing, profile, &mut Vec::new())?;
    let sc = Scenario {
        speed,
        lane_center: lane,
        dt,
        road,
        x_start: None,
        x_end: Some(crossing0.x_end + free_x / 1.1),
    };
    // The midpoint model itself (what `crossing_at` at the midpoint solves, in the same
    // modal basis).
    let crossing = sc.crossing(&an.base, &an.vehicle);
    let sol = solve(
        &an.base,
        &an.vehicle,
        &sc.road,
        &crossing,
        &[],
        &SolveOptions { keep_modal: true },
    )
    .map_err(|e| run_err(e.to_string()))?;
    // Record time of solution time t: entry + (t − t_e), t_e the entry in solution time.
    let t_e = -crossing0.x_start / speed;
    let entry_s = (rec.alignment.entry_ns as f64 - run.start_ns as f64) * 1e-9;
    let frames = FrameClock {
        stride: ((1.0 / fps) / dt).round().max(1.0) as usize,
        t_e,
        offset_ns: run.start_ns as f64 + (entry_s - t_e) * 1e9,
        window_ns: (run.start_ns as f64, run.end_ns as f64),
    };
    let mirror = decreasing.then_some((ctx.bridge_len, ctx.deck_width));
    let mut motion = geometry(&an.base, decreasing, ctx.bridge_len, ctx.deck_width);
    motion.run = run.id.clone();
    sample_frames(&mut motion, an, &sol, lane, mirror, &frames);
    Ok(motion)
}

/// Which solution steps become frames, and when they happen on the record's clock.
struct FrameClock {
    /// Every `stride`-th time step is a frame.
    stride: usize,
    /// The entry in solution time (s).
    t_e: f64,
    /// Record time (ns) of solution time 0.
    offset_ns: f64,
    /// The run's window on the record's clock (ns).
    window_ns: (f64, f64),
}

/// Appends to `motion` the frames of the midpoint solution `sol`: truck position, tyre
/// contacts and the deck's vertical displacement, mirrored back into the real frame
/// (`mirror` = (length, width) for a run in −x).
fn sample_frames(
    motion: &mut DeckMotion,
    an: &Analysis,
    sol: &crate::dynamics::vbi::Solution,
    lane: f64,
    mirror: Option<(f64, f64)>,
    frames: &FrameClock,
) {
    let (sys, vehicle) = (&an.base, &an.vehicle);
    let modal = sol.modal.as_deref().unwrap_or(&[]);
    let eqs: Vec<Option<usize>> = node_ids(sys).iter().map(|&n| sys.map.eq(n, 2)).collect();
    let real = |x: f64, y: f64| -> [f64; 2] {
        match mirror {
            Some((length, width)) => [length - x, width - y],
            None => [x, y],
        }
    };
    for k in (0..sol.time.len().min(modal.len())).step_by(frames.stride) {
        let ns = frames.offset_ns + sol.time[k] * 1e9;
        // From half a second before the entry (the bridge is at rest before it).
        if sol.time[k] < frames.t_e - 0.5 || ns < frames.window_ns.0 || ns > frames.window_ns.1 {
            continue;
        }
        let xf = sol.front_axle_x[k];
        let mut f = vec![0.0; sys.map.n_free];
        let mut wheels = Vec::new();
        for (i, c) in vehicle.contacts.iter().enumerate() {
            let (x, y) = (xf - c.x, lane + c.y);
            wheels.push(real(x, y));
            if let Some(s) = sys.point_shape(x, y) {
                let p = sol.contact_forces[i][k];
                for (e, w) in s.iter() {
                    f[e] -= p * w;
                }
            }
        }
        let d = displacement(sys, &modal[k], f);
        motion.times_ns.push(ns as u64);
        motion.front_x.push(real(xf, lane)[0]);
        motion.wheels.push(wheels);
        motion.uz.push(
            eqs.iter()
                .map(|e| e.map(|e| d[e] as f32).unwrap_or(0.0))
                .collect(),
        );
    }
}

/// d = Φq + K⁻¹f − Φ Ω⁻² Φᵀ f: the modal part plus the static part of the modes left out.
fn displacement(sys: &BridgeSystem, q: &[f64], f: Vec<f64>) -> Vec<f64> {
    let phi = &sys.modes.shapes;
    let nm = phi.ncols().min(q.len());
    let mut coef: Vec<f64> = q[..nm].to_vec();
    for (j, c) in coef.iter_mut().enumerate() {
        let pf: f64 = (0..phi.nrows()).map(|r| phi[(r, j)] * f[r]).sum();
        *c -= pf / sys.modes.eigenvalues[j];
    }
    let mut d = f;
    sys.k_factor.solve_in_place(&mut d);
    for (j, c) in coef.iter().enumerate() {
        if *c != 0.0 {
            for (r, v) in d.iter_mut().enumerate() {
                *v += phi[(r, j)] * c;
            }
        }
    }
    d
}

/// The FE node of every motion node, in the order of [`geometry`].
fn node_ids(sys: &BridgeSystem) -> Vec<usize> {
    sys.bridge
        .spans
        .iter()
        .flat_map(|sp| sp.girders.iter().flat_map(|g| g.nodes.iter().copied()))
        .collect()
}

/// Nodes and polylines of the girder grid, in the real bridge frame.
fn geometry(sys: &BridgeSystem, decreasing: bool, length: f64, width: f64) -> DeckMotion {
    let mut m = DeckMotion::default();
    for sp in &sys.bridge.spans {
        let first = m.nodes.len();
        for g in &sp.girders {
            let start = m.nodes.len();
            for &n in &g.nodes {
                let p = sys.bridge.fe.nodes[n].xyz;
                m.nodes.push(if decreasing {
                    [length - p[0], width - p[1]]
                } else {
                    [p[0], p[1]]
                });
            }
            m.girder_lines.push((start..m.nodes.len()).collect());
        }
        let per = sp.girders.first().map(|g| g.nodes.len()).unwrap_or(0);
        if sp.girders.iter().all(|g| g.nodes.len() == per) {
            for i in 0..per {
                m.cross_lines
                    .push((0..sp.girders.len()).map(|g| first + g * per + i).collect());
            }
        }
    }
    m
}
