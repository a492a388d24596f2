//! The paper's numerical example: midspan deflection and bending moment of girder 4 under the
//! 5-axle truck in the right lane at 10, 20 and 30 m/s on good roads (10 random profiles each),
//! beside the midpoint figures the paper's Tables 2 and 3 imply.
//!
//! `cargo run --release --example paper`

use bridgebounds::dynamics::system::{BridgeSystem, ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::dynamics::vbi::{solve, Crossing, SolveOptions};
use bridgebounds::model::bridge::Bridge;
use bridgebounds::model::road::{synthesize, Band, RoughnessPsd};
use bridgebounds::model::vehicle::Vehicle;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/paper");
    let bridge = Bridge::from_file(&dir.join("bridge.toml"))?;
    let vehicle = Vehicle::load(dir.join("truck.toml").to_str().unwrap())?;
    let lane = bridge.lane("right").unwrap().center;
    let sys = BridgeSystem::new(bridge, ModalOptions::default())?;
    println!(
        "bridge: {} free DOFs, {} modes kept (up to {:.1} Hz); f1 = {:.2} Hz; Rayleigh α = {:.4}, β = {:.3e}",
        sys.map.n_free,
        sys.n_modes(),
        sys.modes.frequency_hz(sys.n_modes() - 1),
        sys.modes.frequency_hz(0),
        sys.rayleigh_alpha,
        sys.rayleigh_beta
    );
    let loc = ResponseLocation {
        span: 1,
        girder: 4,
        x_fraction: 0.5,
    };
    let outs = vec![
        sys.response(ResponseKind::Deflection, loc.clone())?,
        sys.response(ResponseKind::Moment, loc)?,
    ];
    let psd = RoughnessPsd::from_name("good")?;
    // The paper's midpoint values: the centre of its IAM interval at η = 0.01 (Tables 2, 3).
    let paper = [
        (10.0, -1.84e-3, 1.815e5),
        (20.0, -1.89e-3, 1.815e5),
        (30.0, -1.93e-3, 1.85e5),
    ];
    println!(
        "speed_m_s  defl_mm(ours)  defl_mm(paper)  moment_kNm(ours)  moment_kNm(paper)  DAF_defl"
    );
    for (speed, pd, pm) in paper {
        let mut d = 0.0;
        let mut m = 0.0;
        let mut daf = 0.0;
        let n = 10;
        for seed in 0..n {
            let mut crossing = Crossing::over(&sys, &vehicle, speed, lane, 1e-3);
            crossing.x_end = sys.bridge.length() + vehicle.length();
            let road = synthesize(
                &psd,
                Band::default(),
                crossing.x_start - 20.0,
                crossing.x_end - crossing.x_start + 40.0,
                0.05,
                &[-0.9, 0.9],
                seed,
            )?;
            let sol = solve(
                &sys,
                &vehicle,
                &road,
                &crossing,
                &outs,
                &SolveOptions::default(),
            )?;
            d += sol.responses[0]
                .iter()
                .cloned()
                .fold(f64::INFINITY, f64::min);
            m += sol.responses[1]
                .iter()
                .cloned()
                .fold(f64::NEG_INFINITY, f64::max);
            daf += sol.amplification(0);
        }
        let nf = n as f64;
        println!(
            "{speed:9.0}  {:13.3}  {:14.3}  {:16.1}  {:17.1}  {:8.3}",
            d / nf * 1e3,
            pd * 1e3,
            m / nf / 1e3,
            pm / 1e3,
            daf / nf
        );
    }
    Ok(())
}
