//! Benchmarks of the interval analysis method on the paper's example (5-axle truck, right lane,
//! 20 m/s, good road, dt = 1 ms, the paper's 50 m approach, all 27 Table 1 parameters at η = 0.10):
//! - the IAM: 1 midpoint + 27 sensitivity solves and the bounds of the whole time history
//!   (per step, and of the peaks) for deflection, bending moment and strain, on one thread;
//! - 2,000 Monte Carlo solves on all cores;
//! - an estimate of the full Table 2 protocol (12 cases × 10 profiles × (IAM + 2,000 MCM)).
//!
//! `cargo run --release --example bench_iam` — ends with one `name=value` line per figure.

use bridgebounds::dynamics::system::{ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::interval::params::{ParamFile, ParametricModel};
use bridgebounds::interval::pso::PsoOptions;
use bridgebounds::interval::reference::{iam_bounds, monte_carlo, McOptions};
use bridgebounds::interval::{Analysis, Scenario};
use bridgebounds::model::bridge::BridgeSpec;
use bridgebounds::model::road::{synthesize, Band, RoughnessPsd};
use bridgebounds::model::vehicle::VehicleSpec;
use std::path::Path;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/paper");
    let bspec: BridgeSpec = toml::from_str(&std::fs::read_to_string(dir.join("bridge.toml"))?)?;
    let vspec: VehicleSpec = toml::from_str(&std::fs::read_to_string(dir.join("truck.toml"))?)?;
    let file = ParamFile::from_file(&dir.join("parameters.toml"))?;
    let model = ParametricModel::new(
        &dir.join("bridge.toml"),
        &dir.join("truck.toml"),
        bspec,
        vspec,
        &file,
    )?;
    let loc = ResponseLocation {
        span: 1,
        girder: 4,
        x_fraction: 0.5,
    };
    let locations = vec![
        (ResponseKind::Deflection, loc.clone()),
        (ResponseKind::Moment, loc.clone()),
        (ResponseKind::Strain, loc),
    ];
    let an = Analysis::new(model, locations, ModalOptions::default())?;
    let lane = an.base.bridge.lane("right").unwrap().center;
    let psd = RoughnessPsd::from_name("good")?;
    let road = synthesize(&psd, Band::default(), -70.0, 110.0, 0.02, &[-0.9, 0.9], 1)?;
    let sc = Scenario {
        speed: 20.0,
        lane_center: lane,
        dt: 1e-3,
        road,
        x_start: None,
        x_end: None,
    };
    let pso = PsoOptions::default();
    // IAM on one thread.
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let (iam_s, bounds) = pool
        .install(|| -> Result<_, Box<dyn std::error::Error + Send + Sync>> {
            let _ = an.iam(&sc)?; // warm-up
            let mut times = Vec::new();
            let mut last = None;
            for _ in 0..5 {
                let t = Instant::now();
                let r = an.iam(&sc)?;
                let t_sens = t.elapsed().as_secs_f64();
                let b = iam_bounds(&r, &pso);
                times.push(t.elapsed().as_secs_f64());
                eprintln!(
                    "  midpoint + 27 sensitivities {:.3} s, bounds {:.3} s",
                    t_sens,
                    t.elapsed().as_secs_f64() - t_sens
                );
                last = Some(b);
            }
            times.sort_by(f64::total_cmp);
            Ok((times[2], last.unwrap()))
        })
        .map_err(|e| e.to_string())?;
    println!(
        "IAM (28 solves + bounds of 3 responses): {:.3} s; peak deflection bounds [{:.3}, {:.3}] mm",
        iam_s,
        bounds.peak[0].lower * 1e3,
        bounds.peak[0].upper * 1e3
    );
    let signs: Vec<f64> = bounds.peak.iter().map(|p| p.sign).collect();
    let t = Instant::now();
    let mc = monte_carlo(
        &an,
        &sc,
        &McOptions {
            samples: 2000,
            seed: 1,
            latin_hypercube: false,
        },
        &signs,
        &bridgebounds::progress::SILENT,
    )?;
    let mc_s = t.elapsed().as_secs_f64();
    println!(
        "MCM 2000 solves on {} threads: {:.2} s; peak deflection bounds [{:.3}, {:.3}] mm",
        rayon::current_num_threads(),
        mc_s,
        mc.peak_bounds[0].0 * 1e3,
        mc.peak_bounds[0].1 * 1e3
    );
    // Table 2 protocol: 12 cases × 10 profiles × (IAM + 2000 MCM), IAM on all threads in parallel.
    let threads = rayon::current_num_threads() as f64;
    let table2_min = 120.0 * (iam_s / threads + mc_s) / 60.0;
    println!("Table 2 protocol estimate: {table2_min:.1} min");
    println!("iam_s={iam_s:.4}");
    println!("mcm2000_s={mc_s:.3}");
    println!("table2_estimate_min={table2_min:.2}");
    Ok(())
}
