//! Benchmark of the refinement and the fit on a campaign-sized box (the bundled bridge, the
//! Table 5 dump truck and its four intervals, 14 sensors): a full solve, a solve with the
//! four sensitivities, the refinement, one core each (`RAYON_NUM_THREADS=1` for one core).
//!
//!     cargo run --release --example bench_refine

use bridgebounds::dynamics::system::{ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::interval::params::{ParamFile, ParamSpec, ParametricModel};
use bridgebounds::interval::pso::PsoOptions;
use bridgebounds::interval::refine::{refine, RefineOptions};
use bridgebounds::interval::{Analysis, Scenario};
use bridgebounds::model::bridge::BridgeSpec;
use bridgebounds::model::road::{synthesize, Band, RoughnessPsd};
use bridgebounds::model::vehicle::VehicleSpec;
use std::path::PathBuf;
use std::time::Instant;

fn spec(name: &str, targets: &[&str], eta: f64) -> ParamSpec {
    ParamSpec {
        name: name.into(),
        targets: targets.iter().map(|s| s.to_string()).collect(),
        label: None,
        midpoint: None,
        eta: Some(eta),
        lower: None,
        upper: None,
    }
}

fn main() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("recordings/cypress-bayou");
    let bspec: BridgeSpec =
        toml::from_str(&std::fs::read_to_string(dir.join("bridge.toml")).unwrap()).unwrap();
    let vspec: VehicleSpec =
        toml::from_str(&std::fs::read_to_string(dir.join("truck.toml")).unwrap()).unwrap();
    let file = ParamFile {
        eta: None,
        parameters: vec![
            spec("girder.E", &[], 0.147),
            spec("vehicle.front.suspension.k", &[], 0.158),
            spec("vehicle.rear.suspension.k", &[], 0.236),
            spec(
                "tyres",
                &["vehicle.front.tyre.k", "vehicle.rear.tyre.k"],
                0.137,
            ),
        ],
    };
    let model = ParametricModel::new(
        &dir.join("bridge.toml"),
        &dir.join("truck.toml"),
        bspec,
        vspec,
        &file,
    )
    .unwrap();
    let sensors = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(7usize);
    let mut locations = Vec::new();
    for kind in [ResponseKind::Deflection, ResponseKind::Strain] {
        for g in 1..=sensors.min(7) {
            locations.push((
                kind.clone(),
                ResponseLocation {
                    span: 3,
                    girder: g,
                    x_fraction: 0.5,
                },
            ));
        }
    }
    let t = Instant::now();
    // as `predict` sets it up for a 100 Hz campaign: modes to 40 Hz, dt 2 ms
    let modal = ModalOptions {
        max_frequency_hz: 40.0,
        ..ModalOptions::default()
    };
    let an = Analysis::new(model, locations, modal).unwrap();
    println!(
        "setup_s {:.3} ({} modes)",
        t.elapsed().as_secs_f64(),
        an.base.n_modes()
    );
    let psd = RoughnessPsd::from_name("good").unwrap();
    let road = synthesize(&psd, Band::default(), -45.0, 90.0, 0.02, &[-0.9, 0.9], 11).unwrap();
    let sc = Scenario {
        speed: 17.88,
        lane_center: 3.35,
        dt: 2e-3,
        road,
        x_start: None,
        x_end: None,
    };
    let mid = an.model.midpoint();
    let t = Instant::now();
    let _ = an.solve_at(&sc, &mid).unwrap();
    println!(
        "solve_at_midpoint_ms {:.1}",
        1e3 * t.elapsed().as_secs_f64()
    );
    let mut other = mid.clone();
    other[0] *= 1.1;
    let t = Instant::now();
    let _ = an.system_at(&other).unwrap();
    println!(
        "system_at_new_bridge_ms {:.1}",
        1e3 * t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let _ = an.solve_at(&sc, &other).unwrap();
    println!(
        "solve_at_cached_bridge_ms {:.1}",
        1e3 * t.elapsed().as_secs_f64()
    );
    other[1] *= 1.1;
    let t = Instant::now();
    let _ = an.solve_at(&sc, &other).unwrap();
    println!(
        "solve_at_vehicle_change_ms {:.1}",
        1e3 * t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let iam = an.iam(&sc).unwrap();
    println!("iam_s {:.3}", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let r = refine(
        &an,
        &sc,
        &iam,
        &PsoOptions::default(),
        &RefineOptions::default(),
    )
    .unwrap();
    println!(
        "refine_s {:.3} ({} solves, largest gap {:.1} %)",
        t.elapsed().as_secs_f64(),
        r.solves,
        100.0 * r.gap.iter().cloned().fold(0.0, f64::max)
    );
}
