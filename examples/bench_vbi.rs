//! Benchmark of one full VBI solve: the paper's example (5 girders × 18 elements, 5-axle
//! truck in the right lane, 20 m/s, good road, dt = 1 ms, from the start of the approach until
//! the last axle leaves the bridge), then the same crossing on larger grillages
//! (10 × 72 and 20 × 144) to show how the cost grows. Model set-up (assembly, factorisation,
//! modes) is timed separately from the solve, in wall-clock and in this thread's CPU time
//! (the set-up is single-threaded, so on a shared machine the CPU time is the work and the
//! difference the wait). On the two grillages the modes are computed once more alone, and by
//! the subspace iteration that served before faer (80 modes, as the set-up computed them),
//! back to back on the same matrices and load, with the largest relative difference of the
//! kept eigenvalues. Single-threaded.
//!
//! `cargo run --release --example bench_vbi` — ends with one `name=value` line per figure.

use bridgebounds::dynamics::system::{BridgeSystem, ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::dynamics::vbi::{solve, Crossing, SolveOptions};
use bridgebounds::model::bridge::{Bridge, BridgeSpec};
use bridgebounds::model::modes::{modes_below, subspace_iteration};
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
        let (t0, c0) = (Instant::now(), thread_cpu_s());
        let bridge = Bridge::from_spec(spec, &dir.join("bridge.toml"))?;
        let lane = bridge.lane("right").unwrap().center;
        let sys = BridgeSystem::new(bridge, ModalOptions::default())?;
        let setup = t0.elapsed().as_secs_f64();
        let setup_cpu = thread_cpu_s() - c0;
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
        println!("  set-up CPU time {setup_cpu:.3} s");
        if girders > 5 {
            figures.extend(compare_modes(&sys, &tag)?);
        }
        figures.push((format!("setup_cpu_s_{tag}"), setup_cpu));
        if girders == 5 {
            figures.push(("solve_ms".to_string(), median));
            figures.push(("steps".to_string(), (sol.time.len() - 1) as f64));
        }
        figures.push((format!("solve_ms_{tag}"), median));
        figures.push((format!("setup_s_{tag}"), setup));
        figures.push((format!("modes_{tag}"), sys.n_modes() as f64));
    }
    for (k, v) in figures {
        if v != 0.0 && v.abs() < 1e-3 {
            println!("{k}={v:.2e}");
        } else {
            println!("{k}={v:.4}");
        }
    }
    Ok(())
}

/// The set-up's modes (faer's Krylov–Schur with the Sturm check) timed alone, then the
/// subspace iteration's 80 modes on the same matrices, and how far their kept eigenvalues are
/// apart.
fn compare_modes(
    sys: &BridgeSystem,
    tag: &str,
) -> Result<Vec<(String, f64)>, Box<dyn std::error::Error>> {
    let options = &sys.options;
    let cut = (2.0 * std::f64::consts::PI * options.max_frequency_hz).powi(2);
    let count = options.max_modes.min(sys.map.n_free);
    let (t, c) = (Instant::now(), thread_cpu_s());
    let modes = modes_below(&sys.stiffness, &sys.mass, cut, count)?;
    let (faer_s, faer_cpu) = (t.elapsed().as_secs_f64(), thread_cpu_s() - c);
    let (t, c) = (Instant::now(), thread_cpu_s());
    let before = subspace_iteration(&sys.stiffness, &sys.mass, count)?;
    let (before_s, before_cpu) = (t.elapsed().as_secs_f64(), thread_cpu_s() - c);
    let difference = (0..modes.len())
        .map(|i| (modes.eigenvalues[i] / before.eigenvalues[i] - 1.0).abs())
        .fold(0.0, f64::max);
    println!(
        "  modes: Krylov–Schur + Sturm check {faer_s:.3} s (CPU {faer_cpu:.3} s), subspace iteration of {count} {before_s:.3} s (CPU {before_cpu:.3} s); kept eigenvalues within {difference:.1e}"
    );
    Ok(vec![
        (format!("modes_s_{tag}"), faer_s),
        (format!("modes_cpu_s_{tag}"), faer_cpu),
        (format!("modes_subspace_s_{tag}"), before_s),
        (format!("modes_subspace_cpu_s_{tag}"), before_cpu),
        (format!("modes_rel_diff_{tag}"), difference),
    ])
}

/// CPU time of this thread (s).
#[cfg(unix)]
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec it is given.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

#[cfg(not(unix))]
fn thread_cpu_s() -> f64 {
    f64::NAN
}
