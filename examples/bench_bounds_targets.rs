//! Benchmark of issue 9's targets for the refined bounds: on the paper's Tables 2 and 3 (the
//! `reproduce` set-up, every crossing on its own) and on a crawl, a 10 m/s and a 20 m/s
//! crossing of a second bridge (the test bench's held-out 21 m span with the Table 5 dump
//! truck and its four intervals), the refined (attained) peak bounds are compared with
//!
//! - the global PSO's range over the full model (target: within 2 % of the peak), and
//! - the Monte Carlo peaks of full solves (target: every one inside, to 0.5 % of the peak),
//!
//! and the refinement's cost is timed on one core (a one-thread rayon pool: 4 parameters
//! ≤ 1 s per run, 27 parameters ≤ 10 s per crossing). Monte Carlo and PSO use every core.
//!
//!     cargo run --release --no-default-features --example bench_bounds_targets [-- --full]
//!
//! `--full` runs the paper's full protocol (3 speeds, 10 profiles, 2,000 samples) instead of
//! the quick one (20 m/s, 2 profiles, 100 samples); `--paper-only` / `--bridge-only` run one
//! half; `--case SUBSTRING` only the cases whose name contains it (e.g. `"T3 20 m/s eta 0.1 "`);
//! `--profiles N` the first N road profiles of each case (with `--full`: the full protocol's
//! speeds and samples on fewer profiles), `--profile-from M` from profile M on (M..N), `--eta
//! 0.1,0.15` only those uncertainty levels, `--tables 3` only that paper table (2 or 3),
//! `--samples N` N Monte Carlo samples per paper crossing instead of the protocol's.
//! Everything is seeded; the table goes to stdout.

use bridgebounds::dynamics::system::{ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::interval::paper;
use bridgebounds::interval::pso::PsoOptions;
use bridgebounds::interval::reference::{global_peak_bounds, iam_bounds, monte_carlo, McOptions};
use bridgebounds::interval::refine::{refine, RefineOptions};
use bridgebounds::interval::{Analysis, IntervalError, Scenario};
use bridgebounds::model::road::{synthesize, Band, RoughnessPsd};
use bridgebounds::testbench::models::{nominal_specs, parametric};
use bridgebounds::testbench::{BridgeCase, TruckCase};
use std::time::Instant;

type Res<T> = Result<T, Box<dyn std::error::Error>>;

/// One crossing's peak bounds by every method.
struct Row {
    case: String,
    params: usize,
    midpoint: f64,
    iam: (f64, f64),
    inner: (f64, f64),
    outer: (f64, f64),
    global: (f64, f64),
    mc: (f64, f64),
    mc_n: usize,
    refine_s: f64,
    /// One full solve at the midpoint, one core (ms).
    solve_ms: f64,
    solves: usize,
    /// Of `solves`, those of the expansions (the IAM's and the sub-boxes').
    expansion_solves: usize,
    exact: bool,
}

impl Row {
    /// How far the global PSO reaches beyond the refined (attained) bounds, % of the peak:
    /// the range the refinement misses. Both are attained by full solves, so where the
    /// refinement reaches beyond the PSO ([`Row::beyond_global`]) the PSO missed it.
    fn vs_global(&self) -> f64 {
        let s = self.midpoint.abs();
        100.0
            * (self.inner.0 - self.global.0)
                .max(self.global.1 - self.inner.1)
                .max(0.0)
            / s
    }
    /// How far the refined bounds reach beyond the global PSO's, % of the peak.
    fn beyond_global(&self) -> f64 {
        let s = self.midpoint.abs();
        100.0
            * (self.global.0 - self.inner.0)
                .max(self.inner.1 - self.global.1)
                .max(0.0)
            / s
    }
    /// How far the Monte Carlo range reaches beyond the refined bounds, % of the peak.
    fn mc_excess(&self) -> f64 {
        let s = self.midpoint.abs();
        100.0
            * (self.inner.0 - self.mc.0)
                .max(self.mc.1 - self.inner.1)
                .max(0.0)
            / s
    }
}

/// Refines the crossing on one core and compares with Monte Carlo and the global PSO.
fn measure(an: &Analysis, sc: &Scenario, case: String, mc_n: usize, gp: usize) -> Res<Vec<Row>> {
    let pso = PsoOptions {
        seed: 1,
        ..PsoOptions::default()
    };
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let t = Instant::now();
    let (iam, r) = one.install(|| -> Result<_, IntervalError> {
        let iam = an.iam(sc)?;
        let r = refine(an, sc, &iam, &pso, &RefineOptions::default())?;
        Ok((iam, r))
    })?;
    let refine_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    one.install(|| an.solve_at(sc, &an.model.midpoint()))?;
    let solve_ms = 1e3 * t.elapsed().as_secs_f64();
    let b = iam_bounds(&iam, &pso);
    let signs: Vec<f64> = b.peak.iter().map(|p| p.sign).collect();
    let mc = monte_carlo(
        an,
        sc,
        &McOptions {
            samples: mc_n,
            seed: 7,
            latin_hypercube: false,
        },
        &signs,
        &bridgebounds::progress::SILENT,
    )?;
    let gopts = PsoOptions {
        particles: gp,
        iterations: gp,
        seed: 3,
        ..PsoOptions::default()
    };
    let mut rows = Vec::new();
    for k in 0..signs.len() {
        let g = global_peak_bounds(
            an,
            sc,
            k,
            signs[k],
            &gopts,
            &[],
            &bridgebounds::progress::SILENT,
        )?;
        rows.push(Row {
            case: case.clone(),
            params: an.model.params.len(),
            midpoint: b.peak[k].midpoint,
            iam: (b.peak[k].lower, b.peak[k].upper),
            inner: (r.inner_peak[k].lower, r.inner_peak[k].upper),
            outer: (r.outer.peak[k].lower, r.outer.peak[k].upper),
            global: (g.0, g.1),
            mc: mc.peak_bounds[k],
            mc_n,
            refine_s,
            solve_ms,
            solves: r.solves,
            expansion_solves: r.outer.solves,
            exact: r.exact,
        });
    }
    for n in &r.notes {
        eprintln!("  note: {n}");
    }
    Ok(rows)
}

/// The paper's Table 2 (deflection) or 3 (moment) set-up (`interval::paper`, as `reproduce`
/// builds it), every crossing on its own.
fn paper(table: u8, full: bool, rows: &mut Vec<Row>) -> Res<()> {
    let (speeds, profiles, samples) = if full {
        (paper::SPEEDS.to_vec(), 10, 2000)
    } else {
        (vec![20.0], 2, 100)
    };
    let profiles = profile_count().unwrap_or(profiles);
    let samples = arg_value("--samples").unwrap_or(samples).max(1);
    let first = arg_value("--profile-from").unwrap_or(0);
    for eta in paper::ETAS.into_iter().filter(|e| eta_selected(*e)) {
        let an = paper::analysis(table, eta)?;
        for &speed in &speeds {
            for prof in first..profiles {
                let case = format!("T{table} {speed} m/s eta {eta} profile {prof}");
                if !selected(&case) {
                    continue;
                }
                // reproduce's seed 1: profile k has road seed 1000 + k
                let sc = paper::scenario(&an, speed, 1000 + prof as u64)?;
                measure_logged(&an, &sc, case, samples, 24, rows)?;
            }
        }
    }
    Ok(())
}

/// The held-out 21 m span with the Table 5 dump truck and intervals: girder 2 and 3
/// midspan deflection at a crawl, 10 and 20 m/s (modes to 40 Hz, the time step `predict`
/// would take).
fn second_bridge(rows: &mut Vec<Row>) -> Res<()> {
    let (b, t) = (BridgeCase::Span21G6, TruckCase::DumpTruck2Axle);
    let (bspec, vspec) = nominal_specs(b, t)?;
    let model = parametric(&bspec, &vspec, &t.intervals())?;
    let locations = [2, 3]
        .into_iter()
        .map(|g| {
            (
                ResponseKind::Deflection,
                ResponseLocation {
                    span: 1,
                    girder: g,
                    x_fraction: 0.5,
                },
            )
        })
        .collect();
    let modal = ModalOptions {
        max_frequency_hz: 40.0,
        ..ModalOptions::default()
    };
    // `predict`'s time steps: the finest 12 steps per period of the highest retained mode
    // (≤ 2 ms), a crossing's own step from the dynamics it excites.
    let finest = (1.0 / (12.0 * modal.max_frequency_hz)).min(2e-3);
    let an = Analysis::new(model, locations, modal)?;
    let lane = b.lane().1;
    let psd = RoughnessPsd::from_name("A")?;
    let mut offsets: Vec<f64> = an.vehicle.contacts.iter().map(|c| c.y).collect();
    offsets.sort_by(f64::total_cmp);
    offsets.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    for (speed, mc_n) in [(2.94, 200), (10.0, 500), (18.1, 500), (20.0, 500)] {
        let case = format!("span21-g6 dump truck {speed} m/s");
        if !selected(&case) {
            continue;
        }
        let dt = an.crossing_dt(speed, finest);
        let c = bridgebounds::dynamics::vbi::Crossing::over(&an.base, &an.vehicle, speed, lane, dt);
        let x0 = c.x_start - an.vehicle.length() - 1.0;
        let road = synthesize(
            &psd,
            Band::default(),
            x0,
            c.x_end - x0 + 1.0,
            0.02,
            &offsets,
            5,
        )?;
        let sc = Scenario {
            speed,
            lane_center: lane,
            dt,
            road,
            x_start: None,
            x_end: None,
        };
        let case = format!("{case} (dt {:.1} ms)", 1e3 * dt);
        measure_logged(&an, &sc, case, mc_n, 16, rows)?;
    }
    Ok(())
}

/// One row of the results table (deflection in mm, moment in 10⁵ N·m).
fn table_line(r: &Row) -> String {
    let mm = |v: (f64, f64), s: f64| format!("[{:.3}, {:.3}]", v.0 * s, v.1 * s);
    let s = if r.midpoint.abs() > 1.0 { 1e-5 } else { 1e3 };
    format!(
        "| {} | {} | {} | {} | {} | {} | {} ({}) | {:.2} | {:.2} | {:.2} | {:.2} | {} ({}) | {:.1} | {} |",
        r.case,
        r.params,
        mm(r.iam, s),
        mm(r.outer, s),
        mm(r.inner, s),
        mm(r.global, s),
        mm(r.mc, s),
        r.mc_n,
        r.vs_global(),
        r.beyond_global(),
        r.mc_excess(),
        r.refine_s,
        r.solves,
        r.expansion_solves,
        r.solve_ms,
        r.exact
    )
}

/// Measures one case and logs its rows to stderr at once, so that a long `--full` run shows
/// its results as it goes (and keeps them if it is stopped).
fn measure_logged(
    an: &Analysis,
    sc: &Scenario,
    case: String,
    samples: usize,
    pso_side: usize,
    rows: &mut Vec<Row>,
) -> Res<()> {
    eprintln!("{case}");
    for r in measure(an, sc, case, samples, pso_side)? {
        eprintln!("row {}", table_line(&r));
        rows.push(r);
    }
    Ok(())
}

fn print(rows: &[Row]) {
    println!("| case | n | IAM | refined outer | refined (attained) | global PSO | Monte Carlo | PSO beyond refined % | refined beyond PSO % | MC beyond refined % | IAM + refine s (1 core) | solves (of them expansions) | one solve ms | exact |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        println!("{}", table_line(r));
    }
    let worst = |f: &dyn Fn(&Row) -> f64, p: &dyn Fn(&Row) -> bool| {
        rows.iter().filter(|r| p(r)).map(f).fold(0.0f64, f64::max)
    };
    let small = |r: &Row| r.params <= 6;
    let large = |r: &Row| r.params > 6;
    println!();
    println!(
        "worst global PSO beyond refined: {:.2} % (target ≤ 2 %); worst Monte Carlo beyond refined: {:.2} % (target ≤ 0.5 %)",
        worst(&Row::vs_global, &|_| true),
        worst(&Row::mc_excess, &|_| true)
    );
    println!(
        "slowest refinement, one core: {:.2} s with ≤ 6 parameters (target ≤ 1 s), {:.2} s with 27 (target ≤ 10 s)",
        worst(&|r| r.refine_s, &small),
        worst(&|r| r.refine_s, &large)
    );
}

/// `--profiles N`: the number of road profiles per case (the protocol's when not given).
fn profile_count() -> Option<usize> {
    arg_value("--profiles")
}

/// The number after `flag`, if given.
fn arg_value(flag: &str) -> Option<usize> {
    let args: Vec<String> = std::env::args().collect();
    let i = args.iter().position(|a| a == flag)?;
    args.get(i + 1).and_then(|s| s.parse().ok())
}

/// Whether η is selected by `--eta A,B,…` (every η when not given).
fn eta_selected(eta: f64) -> bool {
    let args: Vec<String> = std::env::args().collect();
    match args.iter().position(|a| a == "--eta") {
        Some(i) => args.get(i + 1).is_some_and(|list| {
            list.split(',')
                .filter_map(|v| v.trim().parse::<f64>().ok())
                .any(|v| (v - eta).abs() < 1e-9)
        }),
        None => true,
    }
}

/// Whether a case is selected by `--case SUBSTRING` (every case when none is given).
fn selected(case: &str) -> bool {
    let args: Vec<String> = std::env::args().collect();
    match args.iter().position(|a| a == "--case") {
        Some(i) => args.get(i + 1).is_some_and(|s| case.contains(s.as_str())),
        None => true,
    }
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let full = args.iter().any(|a| a == "--full");
    let mut rows = Vec::new();
    let t = Instant::now();
    if !args.iter().any(|a| a == "--bridge-only") {
        let only = arg_value("--tables");
        for table in [2u8, 3] {
            if only.is_none_or(|t| t == table as usize) {
                paper(table, full, &mut rows)?;
            }
        }
    }
    if !args.iter().any(|a| a == "--paper-only") {
        second_bridge(&mut rows)?;
    }
    print(&rows);
    println!("total {:.1} s", t.elapsed().as_secs_f64());
    Ok(())
}
