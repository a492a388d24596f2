//! An independent test bench for the verdict: synthetic load-test campaigns whose
//! "measurements" come from a model path that is **not** the predict path.
//!
//! A campaign made by the code that predicts it proves plumbing only (DESIGN.md,
//! "Independent evidence"). [`write_campaign`] takes a seed and a [`CaseSpec`] (a bridge, a
//! truck, a road class and a list of runs: crawl or fast, truth inside the interval box or a
//! damaged girder, entry time recorded or not) and writes a complete campaign directory:
//!
//! - `campaign.toml` (the manifest of `src/campaign/manifest.rs`), `bridge.toml` and
//!   `truck.toml` — the **nominal** models the predict stage will use;
//! - `raw/<run>_deflection.dat` (Campbell TOA5, LVDT volts) and `raw/<run>_strain.csv` (CSV
//!   wide, relative seconds), at 100 Hz, with noise, a zero offset per sensor, a slow linear
//!   drift, 2–5 s of pre-trigger and 2–4 s of post-record;
//! - `profile/lane1.erd`: the ISO 8608 class A or B road profile (both wheel paths), which the
//!   truth solve uses as written;
//! - `truth.json`: per run the true parameter values and their ratio to nominal, whether the
//!   truth lies inside the interval box, the expected verdict, the true entry time, the true
//!   and the recorded speed ([`CampaignTruth`]).
//!
//! **The independent path.** Each run is one crossing solved in physical coordinates (every
//! DOF, full Rayleigh damping, no modal truncation, no static correction) by
//! [`crate::dynamics::physical_banded::solve_physical_banded`] — the equations of
//! [`crate::dynamics::physical::solve_physical`] with the bridge block kept banded, equal to
//! it to round-off (tested) and 25–100× faster, which is what makes crawl runs on a 300-DOF
//! grillage affordable (≈ 2 s instead of ≈ 100 s) — on a *truth* bridge discretised differently from
//! the nominal one ([`models::truth_bridge_spec`]: twice the elements per girder, lumped
//! mass), with the truth parameter values applied to the truth specs. The recorded speed is
//! off by up to ±3 %, a recorded entry time by up to ±10 ms.
//!
//! **What this module must not know.** It must not call the predict path — no
//! `dynamics::vbi::solve`, no `interval::Analysis`/IAM, no `predict` or `check` — and it never
//! reads a campaign's outputs. It uses the model layer (bridge, vehicle, road), the bridge
//! assembly of `dynamics::system`, the `Crossing` description of `dynamics::vbi` (a plain data
//! type) and the physical solver. Judging what `check` says against `truth.json` is the job of
//! `examples/verdict_bench.rs` and `tests/verdict_bench.rs`.
//!
//! Randomness only through seeded ChaCha8 streams: the same seed and case give the same
//! bytes.

pub mod files;
pub mod models;
pub mod truth;

pub use models::{BridgeCase, TruckCase};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::Path;

/// Errors of the bench.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("bench model: {0}")]
    Model(String),
    #[error("bench truth solve: {0}")]
    Solve(String),
    #[error("{file}: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
}

/// Crawl (2–3 m/s, quasi-static) or fast (10–22 m/s).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SpeedClass {
    Crawl,
    Fast,
}

/// Where the truth lies: a random point inside the interval box (within 80 % of each
/// radius), or the same with a damaged girder (E at 0.80 of nominal, below the box).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TruthClass {
    InBox,
    Damaged,
}

/// One run of a case.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct RunCase {
    pub speed: SpeedClass,
    pub truth: TruthClass,
    /// Whether the manifest records the entry time (a light gate).
    pub record_entry: bool,
}

impl RunCase {
    /// "fast/in-box" etc.: the score table's row.
    pub fn kind(&self) -> String {
        format!(
            "{}/{}",
            match self.speed {
                SpeedClass::Crawl => "crawl",
                SpeedClass::Fast => "fast",
            },
            match self.truth {
                TruthClass::InBox => "in-box",
                TruthClass::Damaged => "damaged",
            }
        )
    }
}

/// A campaign to generate.
#[derive(Clone, Debug)]
pub struct CaseSpec {
    pub bridge: BridgeCase,
    pub truck: TruckCase,
    /// ISO 8608 class of the road: 'A' or 'B'.
    pub road_class: char,
    pub runs: Vec<RunCase>,
}

/// Girder E of the damaged truth, as a fraction of nominal (5 % below the box's 0.853).
pub const DAMAGED_E_FACTOR: f64 = 0.80;
/// Truth points inside the box lie within this fraction of each radius.
pub const INSIDE_FRACTION: f64 = 0.8;
/// Declared model error of the bench campaigns (`[check] model_error`): the measured
/// agreement of the physical truth with the predict path's modal solve of the nominal model
/// at the nominal parameters, rounded up (worst peak 3.8 %, the 14 m steel bridge with the
/// 3-axle truck at 16 m/s; `tests/verdict_bench.rs::physical_truth_agrees_with_modal_nominal`
/// and the README's "Independent test bench").
pub const MODEL_ERROR: &str = "4 %";
/// [`MODEL_ERROR`] as a fraction.
pub const MODEL_ERROR_FRACTION: f64 = 0.04;

/// One interval parameter of a run's truth.
#[derive(Clone, Debug, Serialize)]
pub struct ParamTruth {
    pub name: String,
    pub nominal: f64,
    pub lower: f64,
    pub upper: f64,
    pub value: f64,
    pub ratio_to_nominal: f64,
    pub inside: bool,
}

/// The truth of one run (one entry of `truth.json`).
#[derive(Clone, Debug, Serialize)]
pub struct RunTruth {
    pub id: String,
    /// Run start (RFC 3339, the manifest's `start`).
    pub start: String,
    pub kind: String,
    pub case: RunCase,
    pub parameters: Vec<ParamTruth>,
    pub inside_box: bool,
    pub expected_verdict: String,
    /// Front axle at the first support, seconds after the run start.
    pub entry_time_s: f64,
    /// What the manifest records (None: not recorded).
    pub recorded_entry_time_s: Option<f64>,
    pub true_speed_mps: f64,
    pub recorded_speed_mps: f64,
    pub pre_trigger_s: f64,
    pub post_record_s: f64,
    pub duration_s: f64,
    /// Peak (most negative) true midspan deflection over the girders, m.
    pub peak_deflection_m: f64,
    /// Peak true bottom-fibre strain over the girders.
    pub peak_strain: f64,
    /// Wall-clock time of the physical truth solve, s (not part of the hashed bytes).
    #[serde(skip)]
    pub solve_seconds: f64,
    pub truth_dofs: usize,
    pub truth_dt_s: f64,
}

/// `truth.json`.
#[derive(Clone, Debug, Serialize)]
pub struct CampaignTruth {
    pub generator: String,
    pub seed: u64,
    pub bridge: BridgeCase,
    pub truck: TruckCase,
    pub road_class: String,
    pub truth_model: String,
    pub model_error: String,
    pub runs: Vec<RunTruth>,
}

/// A ChaCha8 stream of the seed: `stream` separates the road, each run, each noise source.
pub fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// Uniform in [a, b).
pub fn uniform(r: &mut ChaCha8Rng, a: f64, b: f64) -> f64 {
    a + (b - a) * r.random::<f64>()
}

/// Writes the whole campaign of `case` into `dir` (created if missing; existing bench files
/// are overwritten) and returns its truth, also written as `dir/truth.json`.
pub fn write_campaign(dir: &Path, seed: u64, case: &CaseSpec) -> Result<CampaignTruth, BenchError> {
    if !matches!(case.road_class, 'A' | 'B') {
        return Err(BenchError::Model(format!(
            "road class must be ISO 8608 'A' or 'B', found '{}'",
            case.road_class
        )));
    }
    if case.runs.is_empty() {
        return Err(BenchError::Model("a case needs at least one run".into()));
    }
    let setup = truth::Setup::new(case, seed)?;
    files::create_dirs(dir)?;
    files::write_text(&dir.join("bridge.toml"), case.bridge.nominal_toml())?;
    files::write_text(&dir.join("truck.toml"), case.truck.toml())?;
    files::write_text(&dir.join("profile/lane1.erd"), &setup.erd_text)?;
    let mut runs = Vec::with_capacity(case.runs.len());
    for (i, rc) in case.runs.iter().enumerate() {
        let id = format!("run{}", i + 1);
        let plan = truth::RunPlan::draw(&setup, rc, &id, seed, i as u64)?;
        let mut record = truth::solve_run(&setup, &plan)?;
        record.truth.start = files::run_start_rfc3339(i);
        files::write_run_files(dir, &setup, &plan, &record, seed, i as u64)?;
        runs.push(record.truth);
    }
    files::write_text(
        &dir.join("campaign.toml"),
        &files::manifest_text(&setup, &runs, seed),
    )?;
    let truth = CampaignTruth {
        generator: "bridgebounds::testbench (src/testbench)".into(),
        seed,
        bridge: case.bridge,
        truck: case.truck,
        road_class: case.road_class.to_string(),
        truth_model: format!(
            "dynamics::physical_banded::solve_physical_banded (physical coordinates) on the nominal bridge with x{} elements per girder and lumped mass",
            models::TRUTH_REFINE
        ),
        model_error: MODEL_ERROR.into(),
        runs,
    };
    let json = serde_json::to_string_pretty(&truth)
        .map_err(|e| BenchError::Model(format!("truth.json: {e}")))?;
    files::write_text(&dir.join("truth.json"), &(json + "\n"))?;
    Ok(truth)
}

/// The standard bench: for each (bridge, truck) pairing of the bench, `runs` runs cycling
/// through fast/crawl × in-box/damaged, entry time recorded on every other run.
pub fn standard_cases(runs: usize) -> Vec<CaseSpec> {
    let pairs = [
        (BridgeCase::Span21G6, TruckCase::DumpTruck2Axle, 'A'),
        (BridgeCase::Span14SteelG4, TruckCase::Truck3Axle, 'B'),
    ];
    let cycle = [
        (SpeedClass::Fast, TruthClass::InBox),
        (SpeedClass::Crawl, TruthClass::InBox),
        (SpeedClass::Fast, TruthClass::Damaged),
        (SpeedClass::Crawl, TruthClass::Damaged),
    ];
    pairs
        .iter()
        .enumerate()
        .map(|(p, &(bridge, truck, road_class))| CaseSpec {
            bridge,
            truck,
            road_class,
            runs: (0..runs)
                .map(|i| {
                    let (speed, truth) = cycle[i % cycle.len()];
                    RunCase {
                        speed,
                        truth,
                        record_entry: (i / cycle.len() + i + p) % 2 == 0,
                    }
                })
                .collect(),
        })
        .collect()
}
