//! The independent verdict bench (`bridgebounds::testbench`) in the test suite: a small set of
//! campaigns from the physical-coordinate truth path, checked for determinism, clean ingest,
//! consistent truth files, an independent static reference, the truth-vs-predict-model
//! agreement (the declared model error) and the banded physical solve against the dense one.
//! Running the pipeline on them and judging the verdicts is `verdicts_match_the_truth`,
//! ignored until issue 8's verdict lands (and minutes long with the verdict's fits).

use bridgebounds::dynamics::system::{BridgeSystem, ModalOptions};
use bridgebounds::dynamics::system::{ResponseKind, ResponseLocation};
use bridgebounds::dynamics::vbi::{solve, Crossing, SolveOptions};
use bridgebounds::model::bridge::Bridge;
use bridgebounds::model::vehicle::Vehicle;
use bridgebounds::testbench::truth::{solve_truth, RunPlan, Setup};
use bridgebounds::testbench::{
    write_campaign, BridgeCase, CampaignTruth, CaseSpec, RunCase, SpeedClass, TruckCase, TruthClass,
};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

const SEED: u64 = 8;

fn small_case() -> CaseSpec {
    let run = |speed, truth, record_entry| RunCase {
        speed,
        truth,
        record_entry,
    };
    CaseSpec {
        bridge: BridgeCase::Span21G6,
        truck: TruckCase::DumpTruck2Axle,
        road_class: 'A',
        runs: vec![
            run(SpeedClass::Fast, TruthClass::InBox, true),
            run(SpeedClass::Crawl, TruthClass::InBox, false),
            run(SpeedClass::Fast, TruthClass::Damaged, false),
            run(SpeedClass::Crawl, TruthClass::Damaged, true),
        ],
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bb-verdict-bench-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The 4-run campaign, generated once per test binary; (dir, truth, generation seconds).
fn campaign() -> &'static (PathBuf, CampaignTruth, f64) {
    static C: OnceLock<(PathBuf, CampaignTruth, f64)> = OnceLock::new();
    C.get_or_init(|| {
        let dir = scratch("small");
        let t0 = std::time::Instant::now();
        let truth = write_campaign(&dir, SEED, &small_case()).expect("bench campaign");
        (dir, truth, t0.elapsed().as_secs_f64())
    })
}

/// `bridgebounds run` on the 4-run campaign, once per test binary: (exit code, check.json,
/// stderr).
fn pipeline() -> &'static (i32, serde_json::Value, String) {
    static P: OnceLock<(i32, serde_json::Value, String)> = OnceLock::new();
    P.get_or_init(|| run_pipeline(&campaign().0))
}

fn run_pipeline(dir: &Path) -> (i32, serde_json::Value, String) {
    let out = dir.with_extension("out");
    let res = Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .arg("run")
        .arg(dir)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("binary runs");
    let stderr = String::from_utf8_lossy(&res.stderr).to_string();
    let json = std::fs::read_to_string(out.join("check.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null);
    (res.status.code().unwrap_or(-1), json, stderr)
}

fn verdicts(json: &serde_json::Value) -> Vec<(String, String)> {
    json.get("runs")
        .and_then(|r| r.as_array())
        .map(|runs| {
            runs.iter()
                .map(|r| {
                    let s = |k: &str| r.get(k).and_then(|v| v.as_str()).unwrap_or("-").to_string();
                    (s("run"), s("verdict"))
                })
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn bench_truth_files_are_consistent() {
    let (dir, truth, secs) = campaign();
    eprintln!("4-run bench campaign generated in {secs:.1} s");
    for f in [
        "campaign.toml",
        "bridge.toml",
        "truck.toml",
        "truth.json",
        "profile/lane1.erd",
    ] {
        assert!(dir.join(f).is_file(), "{f} written");
    }
    assert_eq!(truth.runs.len(), 4);
    for r in &truth.runs {
        eprintln!(
            "{} {}: {:.2} m/s (recorded {:.2}), entry {:.3} s, truth solve {:.2} s, {} DOFs",
            r.id,
            r.kind,
            r.true_speed_mps,
            r.recorded_speed_mps,
            r.entry_time_s,
            r.solve_seconds,
            r.truth_dofs
        );
        for f in ["deflection.dat", "strain.csv"] {
            assert!(dir.join(format!("raw/{}_{f}", r.id)).is_file());
        }
        let (lo, hi) = match r.case.speed {
            SpeedClass::Crawl => (2.0, 3.0),
            SpeedClass::Fast => (10.0, 22.0),
        };
        assert!(
            (lo..=hi).contains(&r.true_speed_mps),
            "{}: speed {}",
            r.id,
            r.true_speed_mps
        );
        assert!((r.recorded_speed_mps / r.true_speed_mps - 1.0).abs() <= 0.0301);
        assert!((2.0..=5.0).contains(&r.pre_trigger_s) && (2.0..=4.0).contains(&r.post_record_s));
        assert_eq!(r.recorded_entry_time_s.is_some(), r.case.record_entry);
        if let Some(e) = r.recorded_entry_time_s {
            assert!(
                (e - r.entry_time_s).abs() <= 0.010,
                "{}: entry {e} vs {}",
                r.id,
                r.entry_time_s
            );
        }
        let e = r
            .parameters
            .iter()
            .find(|p| p.name == "girder.E")
            .expect("girder.E");
        match r.case.truth {
            TruthClass::InBox => {
                assert!(r.inside_box && r.expected_verdict == "pass");
                for p in &r.parameters {
                    let (mid, rad) = (0.5 * (p.lower + p.upper), 0.5 * (p.upper - p.lower));
                    assert!(
                        (p.value - mid).abs() <= 0.8 * rad + 1e-9 * mid,
                        "{}: {}",
                        r.id,
                        p.name
                    );
                }
            }
            TruthClass::Damaged => {
                assert!(!r.inside_box && r.expected_verdict == "fail");
                assert!((e.ratio_to_nominal - 0.80).abs() < 1e-12 && !e.inside);
                assert!(e.value < 0.95 * e.lower, "damage 5 % below the lower bound");
            }
        }
        assert!(
            r.peak_deflection_m < -1e-3 && r.peak_strain > 20e-6,
            "{}: responses",
            r.id
        );
    }
    // The manifest declares what the bench promises.
    let m = std::fs::read_to_string(dir.join("campaign.toml")).unwrap();
    let declared = format!("model_error = \"{}\"", bridgebounds::testbench::MODEL_ERROR);
    assert!(m.contains(&declared) && m.contains("noise = 0.01") && m.contains("noise = 1"));
    assert_eq!(m.matches("entry_time = ").count(), 2);
}

#[test]
fn same_seed_same_bytes() {
    let case = CaseSpec {
        bridge: BridgeCase::Span14SteelG4,
        truck: TruckCase::Truck3Axle,
        road_class: 'B',
        runs: vec![RunCase {
            speed: SpeedClass::Fast,
            truth: TruthClass::InBox,
            record_entry: true,
        }],
    };
    let (a, b) = (scratch("det-a"), scratch("det-b"));
    write_campaign(&a, 77, &case).unwrap();
    write_campaign(&b, 77, &case).unwrap();
    for f in [
        "campaign.toml",
        "truth.json",
        "profile/lane1.erd",
        "raw/run1_deflection.dat",
        "raw/run1_strain.csv",
    ] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between two runs with the same seed");
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn bench_campaign_ingests_cleanly() {
    let (dir, truth, _) = campaign();
    let mcap = dir.with_extension("ingest.mcap");
    let res = Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .arg("ingest")
        .arg(dir)
        .arg("-o")
        .arg(&mcap)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(res.status.success(), "ingest: {err}");
    assert!(
        !err.to_lowercase().contains("warning"),
        "ingest warns: {err}"
    );
    let info = Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .arg("info")
        .arg(&mcap)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&info.stdout).to_string();
    assert!(
        info.status.success(),
        "info: {}",
        String::from_utf8_lossy(&info.stderr)
    );
    for r in &truth.runs {
        assert!(text.contains(&r.id), "info lists {}: {text}", r.id);
    }
    // Every sample of every channel is there: 100 Hz over each run's duration.
    let samples: usize = truth
        .runs
        .iter()
        .map(|r| (r.duration_s * 100.0).round() as usize)
        .sum();
    let want = format!("{}", samples * 12);
    assert!(
        err.contains(&want) || text.contains(&want),
        "{want} samples: {err}\n{text}"
    );
}

/// The pipeline on the 4-run campaign: verdicts recorded, and they are the truth's expected
/// ones, and the entry times lie within the targets (20 ms fast, 100 ms crawl).
#[test]
fn verdicts_match_the_truth() {
    let (_, truth, _) = campaign();
    let (code, json, stderr) = pipeline();
    assert!(*code == 0 || *code == 1, "run: exit {code}: {stderr}");
    let got = verdicts(json);
    for r in &truth.runs {
        let v = got
            .iter()
            .find(|(id, _)| *id == r.id)
            .map(|(_, v)| v.clone());
        eprintln!(
            "{} {:<14} expected {:<5} got {}",
            r.id,
            r.kind,
            r.expected_verdict,
            v.as_deref().unwrap_or("-")
        );
    }
    for r in &truth.runs {
        let v = got
            .iter()
            .find(|(id, _)| *id == r.id)
            .map(|(_, v)| v.clone());
        assert_eq!(
            v.as_deref(),
            Some(r.expected_verdict.as_str()),
            "{} ({})",
            r.id,
            r.kind
        );
    }
}

/// Midspan sagging moment of a simple span of length `l` under point loads (a, P).
fn midspan_moment(l: f64, loads: &[(f64, f64)]) -> f64 {
    loads
        .iter()
        .filter(|(a, _)| (0.0..=l).contains(a))
        .map(|(a, p)| p * a.min(l - a) / 2.0)
        .sum()
}

#[test]
fn crawl_truth_matches_statics() {
    let case = small_case();
    let setup = Setup::new(&case, SEED).unwrap();
    let rc = RunCase {
        speed: SpeedClass::Crawl,
        truth: TruthClass::InBox,
        record_entry: false,
    };
    let plan = RunPlan::draw(&setup, &rc, "crawl", SEED, 0).unwrap();
    let ts = solve_truth(&setup, &plan.values, plan.true_speed, SpeedClass::Crawl).unwrap();
    let sys = &ts.system;
    let l = sys.bridge.length();
    let approach = sys.bridge.approach_length;
    let lane = setup.lane_y;
    // Static truth at each step's vehicle position (tyre static loads), by a static solve of
    // the truth model; and Σ girder moments = the closed-form beam moment (equilibrium).
    let resp = |kind: ResponseKind, g: usize| {
        sys.response(
            kind,
            ResponseLocation {
                span: 1,
                girder: g,
                x_fraction: 0.5,
            },
        )
        .unwrap()
    };
    let girders: Vec<usize> = sys.bridge.spans[0]
        .girders
        .iter()
        .map(|g| g.number)
        .collect();
    let (mut worst_sum, mut peak_dyn, mut peak_static) = (0.0f64, 0.0f64, 0.0f64);
    let n = ts.histories[0].len();
    for step in (0..n).step_by(25) {
        let front = -approach + plan.true_speed * step as f64 * ts.dt;
        let loads: Vec<(f64, f64, f64)> = ts
            .vehicle
            .contacts
            .iter()
            .map(|c| (front - c.x, lane + c.y, c.static_load))
            .filter(|(x, _, _)| *x > 0.0 && *x < l)
            .collect();
        if loads.is_empty() {
            continue;
        }
        let d = sys.static_displacement(&loads).unwrap();
        let mut sum_m = 0.0;
        for (k, &g) in girders.iter().enumerate() {
            let st = resp(ResponseKind::Deflection, g).functional.eval(&d);
            peak_static = peak_static.min(st);
            peak_dyn = peak_dyn.min(ts.histories[k][step]);
            sum_m += resp(ResponseKind::Moment, g).functional.eval(&d);
        }
        let beam: Vec<(f64, f64)> = loads.iter().map(|(x, _, p)| (*x, *p)).collect();
        let closed = midspan_moment(l, &beam);
        // The cut at midspan is exact whenever no tyre is in an element next to it.
        let le = l / sys.bridge.spans[0].girders[0]
            .nodes
            .len()
            .saturating_sub(1)
            .max(1) as f64;
        if beam.iter().all(|(x, _)| (x - l / 2.0).abs() > 1.01 * le) && closed > 1e5 {
            worst_sum = worst_sum.max((sum_m - closed).abs() / closed);
        }
    }
    eprintln!(
        "crawl {:.2} m/s: peak deflection dynamic {:.4} mm, static {:.4} mm ({:+.2} %); Σ girder moments vs closed form: {:.2e}",
        plan.true_speed,
        peak_dyn * 1e3,
        peak_static * 1e3,
        (peak_dyn / peak_static - 1.0) * 100.0,
        worst_sum
    );
    assert!(
        worst_sum < 1e-6,
        "Σ girder moments off the beam moment by {worst_sum}"
    );
    assert!(
        (peak_dyn / peak_static - 1.0).abs() < 0.02,
        "crawl peak vs static"
    );
}

fn peak(h: &[f64], kind: &ResponseKind) -> f64 {
    match kind {
        ResponseKind::Deflection => h.iter().cloned().fold(0.0, f64::min),
        _ => h.iter().cloned().fold(0.0, f64::max),
    }
}

/// Physical solve of the truth model vs the predict path's modal solve of the nominal model,
/// both at the nominal parameters: the agreement is the model error the campaigns declare.
fn agreement(bridge: BridgeCase, truck: TruckCase, speed: f64, class: SpeedClass) -> (f64, f64) {
    let case = CaseSpec {
        bridge,
        truck,
        road_class: 'A',
        runs: small_case().runs,
    };
    let setup = Setup::new(&case, SEED).unwrap();
    let mid = setup.nominal_params.midpoint();
    let ts = solve_truth(&setup, &mid, speed, class).unwrap();
    let (b, v) = setup.nominal_params.build(&mid).unwrap();
    let sys = BridgeSystem::new(b, ModalOptions::default()).unwrap();
    let specs: Vec<_> = setup
        .sensors
        .iter()
        .map(|s| {
            sys.response(
                s.kind.clone(),
                ResponseLocation {
                    span: 1,
                    girder: s.girder,
                    x_fraction: 0.5,
                },
            )
            .unwrap()
        })
        .collect();
    let crossing = Crossing::over(&sys, &v, speed, setup.lane_y, 1e-3);
    let modal = solve(
        &sys,
        &v,
        &setup.road,
        &crossing,
        &specs,
        &SolveOptions::default(),
    )
    .unwrap();
    // Peak error per kind, over channels carrying at least 30 % of the kind's largest peak.
    let mut worst = [0.0f64; 2];
    for (ki, kind) in [ResponseKind::Deflection, ResponseKind::Strain]
        .iter()
        .enumerate()
    {
        let idx: Vec<usize> = (0..setup.sensors.len())
            .filter(|&k| setup.sensors[k].kind == *kind)
            .collect();
        let top = idx
            .iter()
            .map(|&k| peak(&modal.responses[k], kind).abs())
            .fold(0.0, f64::max);
        for &k in &idx {
            let (pm, pp) = (
                peak(&modal.responses[k], kind),
                peak(&ts.histories[k], kind),
            );
            if pm.abs() >= 0.3 * top {
                worst[ki] = worst[ki].max((pp / pm - 1.0).abs());
            }
        }
    }
    eprintln!(
        "{} / {} at {speed} m/s: physical truth ({:.2} s) vs modal nominal: peak deflection {:.2} %, strain {:.2} %",
        bridge.name(),
        truck.name(),
        ts.seconds,
        worst[0] * 100.0,
        worst[1] * 100.0
    );
    (worst[0], worst[1])
}

#[test]
fn physical_truth_agrees_with_modal_nominal() {
    let mut all = 0.0f64;
    for (b, t) in [
        (BridgeCase::Span21G6, TruckCase::DumpTruck2Axle),
        (BridgeCase::Span14SteelG4, TruckCase::Truck3Axle),
    ] {
        for (v, c) in [(16.0, SpeedClass::Fast), (3.0, SpeedClass::Crawl)] {
            let (d, s) = agreement(b, t, v, c);
            all = all.max(d).max(s);
        }
    }
    // The declared model error of the bench campaigns (MODEL_ERROR) must cover it.
    let declared = bridgebounds::testbench::MODEL_ERROR_FRACTION;
    assert!(
        all < declared,
        "physical vs modal peaks differ by {:.2} % (declared {declared})",
        all * 100.0
    );
}

/// The bench's banded physical solve is `solve_physical` (dense LU every step) to round-off.
#[test]
fn banded_physical_solve_equals_dense_physical_solve() {
    use bridgebounds::dynamics::physical::solve_physical;
    use bridgebounds::dynamics::physical_banded::solve_physical_banded;
    let case = CaseSpec {
        bridge: BridgeCase::Span14SteelG4,
        truck: TruckCase::Truck3Axle,
        road_class: 'B',
        runs: small_case().runs,
    };
    let setup = Setup::new(&case, SEED).unwrap();
    let mut values = setup.nominal_params.midpoint();
    values[0] *= 0.9;
    // 8 elements per girder (101 DOFs): the dense solve is O(n³) per step.
    let (mut bspec, vspec) = setup.nominal_params.specs(&values);
    bspec.elements_per_girder = 8;
    let b = Bridge::from_spec(bspec, Path::new("bridge.toml")).unwrap();
    let v = Vehicle::from_spec(vspec, Path::new("truck.toml")).unwrap();
    let sys = BridgeSystem::new(b, ModalOptions::default()).unwrap();
    let specs: Vec<_> = setup
        .sensors
        .iter()
        .map(|s| {
            sys.response(
                s.kind.clone(),
                ResponseLocation {
                    span: 1,
                    girder: s.girder,
                    x_fraction: 0.5,
                },
            )
            .unwrap()
        })
        .collect();
    let crossing = Crossing::over(&sys, &v, 18.0, setup.lane_y, 2e-3);
    let t0 = std::time::Instant::now();
    let dense = solve_physical(&sys, &v, &setup.road, &crossing, &specs).unwrap();
    let t1 = std::time::Instant::now();
    let band = solve_physical_banded(&sys, &v, &setup.road, &crossing, &specs).unwrap();
    eprintln!(
        "{} DOFs, {} steps: dense {:.2} s, banded {:.3} s",
        sys.map.n_free + v.n_dof(),
        dense.time.len(),
        (t1 - t0).as_secs_f64(),
        t1.elapsed().as_secs_f64()
    );
    assert_eq!(dense.time.len(), band.time.len());
    for (k, (a, b)) in dense.responses.iter().zip(&band.responses).enumerate() {
        let pk = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let worst = a
            .iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(worst <= 1e-9 * pk, "response {k}: {worst:e} of peak {pk:e}");
    }
    for (i, (a, b)) in dense
        .contact_forces
        .iter()
        .zip(&band.contact_forces)
        .enumerate()
    {
        let worst = a
            .iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(
            worst <= 1e-9 * v.contacts[i].static_load,
            "tyre {i}: {worst:e} N"
        );
    }
}
