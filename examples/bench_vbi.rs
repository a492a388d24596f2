//! Benchmark of one full VBI solve: the paper's example (5 girders × 18 elements, 5-axle
//! truck in the right lane, 20 m/s, good road, dt = 1 ms, from the start of the approach until
//! the last axle leaves the bridge), then the same crossing on larger grillages
//! (10 × 72 and 20 × 144) to show how the cost grows. Model set-up (assembly, modes, static
//! correction) is timed separately from the solve. Single-threaded.
//!
//! `cargo run --release --example bench_vbi` — ends with one `name=value` line per figure.

use bridgebounds::dynamics::system::{BridgeSystem, ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::dynamics::vbi::{solve, Crossing, SolveOptions};
use bridgebounds::model::bridge::{Bridge, BridgeSpec};
use bridgebounds::model::road::{synthesize, Band, RoughnessPsd};
use bridgebounds::model::vehicle::Vehicle;
use std::path::Path;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/paper");
    let text = std::fs::read_to_string(dir.join("bridge.toml"))?;
    let vehicle = Vehicle::load(dir.join("truck.toml").to_str().unwrap())?;
    let psd = RoughnessPsd::from_name("good")?;
    let mut figures = Vec::new();
    for (girders, elements) in [(5usize, 18usize), (10, 72), (20, 144)] {
        let mut spec: BridgeSpec = toml::from_str(&text)?;
        spec.girders = girders;
        spec.elements_per_girder = elements;
        // Keep the deck width and spread the girders over the same 8.52 m.
        spec.girder_spacing = 8.52 / (girders - 1) as f64;
        let t0 = Instant::now();
        let bridge = Bridge::from_spec(spec, &dir.join("bridge.toml"))?;
        let lane = bridge.lane("right").unwrap().center;
        let sys = BridgeSystem::new(bridge, ModalOptions::default())?;
        let setup = t0.elapsed().as_secs_f64();
        let girder = (girders * 4 + 4) / 5; // the girder under the right lane (4 of 5)
        let loc = ResponseLocation {
            span: 1,
            girder,
            x_fraction: 0.5,
        };
        let outs = vec![
            sys.response(ResponseKind::Deflection, loc.clone())?,
            sys.response(ResponseKind::Moment, loc)?,
        ];
        let crossing = Crossing::over(&sys, &vehicle, 20.0, lane, 1e-3);
        let road = synthesize(
            &psd,
            Band::default(),
            crossing.x_start - 15.0,
            crossing.x_end - crossing.x_start + 30.0,
            0.02,
            &[-0.9, 0.9],
            1,
        )?;
        // Warm up once, then take the median of several solves.
        let sol = solve(
            &sys,
            &vehicle,
            &road,
            &crossing,
            &outs,
            &SolveOptions::default(),
        )?;
        let reps = if girders == 5 { 21 } else { 5 };
        let mut times = Vec::new();
        for _ in 0..reps {
            let t = Instant::now();
            let s = solve(
                &sys,
                &vehicle,
                &road,
                &crossing,
                &outs,
                &SolveOptions::default(),
            )?;
            times.push(t.elapsed().as_secs_f64());
            std::hint::black_box(s);
        }
        times.sort_by(f64::total_cmp);
        let median = times[times.len() / 2] * 1e3;
        println!(
            "{girders:2} girders x {elements:3} elements: {:5} free DOFs, {:2} modes (to {:.1} Hz), {} steps; set-up {:.3} s, solve {:.2} ms (median of {reps}); peak deflection {:.3} mm",
            sys.map.n_free,
            sys.n_modes(),
            sys.modes.frequency_hz(sys.n_modes() - 1),
            sol.time.len() - 1,
            setup,
            median,
            sol.responses[0].iter().cloned().fold(f64::INFINITY, f64::min) * 1e3
        );
        let tag = format!("{girders}x{elements}");
        if girders == 5 {
            figures.push(("solve_ms".to_string(), median));
            figures.push(("steps".to_string(), (sol.time.len() - 1) as f64));
        }
        figures.push((format!("solve_ms_{tag}"), median));
        figures.push((format!("setup_s_{tag}"), setup));
        figures.push((format!("modes_{tag}"), sys.n_modes() as f64));
    }
    for (k, v) in figures {
        println!("{k}={v:.4}");
    }
    Ok(())
}
