//! `bridgebounds bounds`: interval bounds of bridge responses for one crossing — the IAM
//! (with optional subintervals), the IAM refined with full solves (by default; `--method
//! iam` skips it), and Monte Carlo and direct global optimisation as references, side by side.

use anyhow::{bail, Context, Result};
use bridgebounds::dynamics::system::{BridgeSystem, ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::interval::bounds::contributions;
use bridgebounds::interval::params::{ParamFile, ParametricModel};
use bridgebounds::interval::pso::PsoOptions;
use bridgebounds::interval::reference::{
    expansion, global_peak_bounds, iam_bounds, monte_carlo, subinterval_bounds, BoundsSet,
    McOptions, McResult,
};
use bridgebounds::interval::refine::{
    describe_split, refine_with_progress, RefineOptions, RefinedBounds,
};
use bridgebounds::interval::{Analysis, IamResult, Scenario};
use bridgebounds::model::bridge::{describe_toml_error, Bridge, BridgeSpec};
use bridgebounds::model::vehicle::{VehicleSpec, PRESETS};
use bridgebounds::progress::Progress;
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args)]
pub struct BoundsArgs {
    /// Bridge description (TOML).
    #[arg(long)]
    pub bridge: PathBuf,
    /// Vehicle preset name or TOML file.
    #[arg(long)]
    pub vehicle: String,
    /// Interval parameter file (TOML; see examples/paper/parameters.toml).
    #[arg(long)]
    pub params: PathBuf,
    /// Override the uncertainty level η of every parameter.
    #[arg(long, value_parser = super::args::eta)]
    pub eta: Option<f64>,
    /// Speed in m/s (0 < v ≤ 100).
    #[arg(long, value_parser = super::args::speed)]
    pub speed: f64,
    /// Lane name or number, or y=<metres>.
    #[arg(long)]
    pub lane: String,
    /// smooth, A–H, very-good / good / average / poor.
    #[arg(long, default_value = "good", conflicts_with = "profile")]
    pub road: String,
    /// Measured road profile (see `simulate --help` and the --profile-* options).
    #[arg(long)]
    pub profile: Option<PathBuf>,
    #[command(flatten)]
    pub profile_file: super::profile::ProfileFileArgs,
    #[command(flatten)]
    pub road_use: super::profile::RoadUseArgs,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Time step (s) or `auto` (see `simulate --help`).
    #[arg(long, default_value = "0.001")]
    pub dt: String,
    /// Responses KIND:GIRDER[:FRACTION[:SPAN]]; default deflection, moment and strain at
    /// midspan of the girder nearest the lane on the last span.
    #[arg(long = "response")]
    pub responses: Vec<String>,
    /// Subintervals: `auto:K:L` (the K parameters contributing most, L subintervals each) or
    /// `NAME:L,NAME:L`.
    #[arg(long)]
    pub subintervals: Option<String>,
    /// Monte Carlo samples (none by default).
    #[arg(long, value_parser = super::args::mc_samples)]
    pub mc: Option<usize>,
    /// Accept more than 100,000 Monte Carlo samples.
    #[arg(long)]
    pub allow_large: bool,
    /// Latin hypercube sampling instead of uniform.
    #[arg(long)]
    pub lhs: bool,
    /// Also bound the peaks by PSO directly over the full model.
    #[arg(long)]
    pub global: bool,
    /// PSO swarm size (2–10,000).
    #[arg(long, default_value_t = 30, value_parser = super::args::pso_particles)]
    pub pso_particles: usize,
    /// PSO iterations (1–100,000; particles × iterations at most 10⁶).
    #[arg(long, default_value_t = 150, value_parser = super::args::pso_iterations)]
    pub pso_iterations: usize,
    /// `refined` (default): the expansion refined with full solves where its bounds are
    /// attained (inner and outer bounds, gap); `iam`: the expansion alone (as `[predict] method`).
    #[arg(long, default_value = "refined", value_parser = super::args::bounds_method)]
    pub method: String,
    /// Largest gap between the refinement's outer and attained peak bounds, as a fraction of
    /// the peak (0 < tol ≤ 1; default 0.02).
    #[arg(long, value_parser = super::args::refine_tolerance)]
    pub refine_tolerance: Option<f64>,
    /// Solve budget of the refinement (10–100,000; default 160).
    #[arg(long, value_parser = super::args::max_solves)]
    pub max_solves: Option<usize>,
    /// Write bounds.csv and summary.json here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Overwrite existing bounds.csv and summary.json in --out.
    #[arg(long)]
    pub force: bool,
}

fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = bridgebounds::input::read_text(path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), describe_toml_error(&text, &e)))
}

/// The vehicle spec and the path it is reported under.
pub fn vehicle_spec(name_or_path: &str) -> Result<(VehicleSpec, PathBuf)> {
    if let Some((name, text)) = PRESETS.iter().find(|(n, _)| *n == name_or_path) {
        let spec: VehicleSpec =
            toml::from_str(text).map_err(|e| anyhow::anyhow!("preset {name}: {e}"))?;
        return Ok((spec, PathBuf::from(format!("<preset {name}>"))));
    }
    let p = PathBuf::from(name_or_path);
    Ok((read_toml(&p)?, p))
}

pub fn run(a: BoundsArgs) -> Result<ExitCode> {
    check_options(&a)?;
    let inputs = input_paths(&a);
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        super::precheck(
            &[dir.join("bounds.csv"), dir.join("summary.json")],
            &inputs,
            a.force,
        )?;
    }
    let (an, lane) = analysis(&a)?;
    let sc = scenario(&a, &an, lane)?;
    let pso = PsoOptions {
        particles: a.pso_particles,
        iterations: a.pso_iterations,
        seed: a.seed,
        ..PsoOptions::default()
    };
    let t0 = std::time::Instant::now();
    let iam = an.iam(&sc)?;
    let bounds = iam_bounds(&iam, &pso);
    let iam_time = t0.elapsed().as_secs_f64();
    let names = response_names(&an);
    warn_inert_parameters(&an, &iam, names.len());
    let sub = subintervals(&a, &an, &sc, &iam, &pso)?;
    let signs: Vec<f64> = bounds.peak.iter().map(|p| p.sign).collect();
    let bars = super::progress::Bars::stderr(false);
    let refined = refinement(&a, &an, &sc, &iam, &pso, &bars)?;
    let mc = monte_carlo_peaks(&a, &an, &sc, &signs, &bars)?;
    let global = global_peaks(&a, &an, &sc, &signs, &bars)?;
    let res = Results {
        names,
        iam: &iam,
        bounds,
        sub,
        refined,
        mc,
        global,
    };
    println!(
        "{} parameters; IAM: {} solves in {:.2} s; bridge {} modes; {} steps of {} s",
        an.model.params.len(),
        iam.solves,
        iam_time,
        an.base.n_modes(),
        iam.time.len() - 1,
        sc.dt
    );
    print_peaks(&res);
    print_refinement(&an, &res);
    print_mc_check(&res);
    print_convergence(&res);
    print_contributions(&an, &res);
    if let Some(dir) = &a.out {
        write_outputs(&an, &res, iam_time, dir, &inputs, a.force)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Options that contradict each other or exceed the caps, before any file is read.
fn check_options(a: &BoundsArgs) -> Result<()> {
    if let Some(n) = a.mc {
        super::args::check_mc(n, a.allow_large)?;
    }
    super::args::check_pso(a.pso_particles, a.pso_iterations)?;
    if a.method == "iam" {
        if a.refine_tolerance.is_some() {
            bail!("--refine-tolerance applies to --method refined only (found --method iam)");
        }
        if a.max_solves.is_some() {
            bail!("--max-solves applies to --method refined only (found --method iam)");
        }
    }
    Ok(())
}

/// Every file the command reads (an output must be none of them).
fn input_paths(a: &BoundsArgs) -> Vec<PathBuf> {
    let mut inputs = super::simulate::simulate_inputs(&a.bridge, &a.vehicle, a.profile.as_deref());
    inputs.push(a.params.clone());
    inputs.extend(a.profile_file.spec.clone());
    inputs
}

/// The parameter file, with `--eta` replacing every parameter's own interval.
fn parameter_file(a: &BoundsArgs) -> Result<ParamFile> {
    let mut file = ParamFile::from_file(&a.params)?;
    if let Some(eta) = a.eta {
        if !(0.0..1.0).contains(&eta) {
            bail!("--eta must lie in [0, 1), found {eta}");
        }
        file.eta = Some(eta);
        for p in &mut file.parameters {
            p.eta = None;
            p.lower = None;
            p.upper = None;
        }
    }
    if file.parameters.is_empty() {
        bail!("{}: no [[parameter]] entries", a.params.display());
    }
    Ok(file)
}

/// The parametric model with its responses, and the lane's centre (m).
fn analysis(a: &BoundsArgs) -> Result<(Analysis, f64)> {
    let bspec: BridgeSpec = read_toml(&a.bridge)?;
    let (vspec, vpath) = vehicle_spec(&a.vehicle)?;
    let file = parameter_file(a)?;
    let bridge0 = Bridge::from_spec(bspec.clone(), &a.bridge)?;
    let lane = super::simulate::resolve_lane(&bridge0, &a.lane, &a.bridge)?;
    let model = ParametricModel::new(&a.bridge, &vpath, bspec, vspec, &file)?;
    let locations = response_locations(a, bridge0, lane)?;
    Ok((
        Analysis::new(model, locations, ModalOptions::default())?,
        lane,
    ))
}

/// `--response` as given, or deflection, moment and strain at midspan of the girder nearest
/// the lane on the last span.
fn response_locations(
    a: &BoundsArgs,
    bridge: Bridge,
    lane: f64,
) -> Result<Vec<(ResponseKind, ResponseLocation)>> {
    let probe = BridgeSystem::new(
        bridge,
        ModalOptions {
            max_modes: 1,
            ..ModalOptions::default()
        },
    )?;
    if !a.responses.is_empty() {
        return a
            .responses
            .iter()
            .map(|s| {
                let r = super::simulate::parse_response(s, &probe)?;
                Ok((r.kind, r.location))
            })
            .collect();
    }
    let span = probe
        .bridge
        .spans
        .last()
        .context("the bridge has no span")?;
    let g = span
        .girders
        .iter()
        .min_by(|x, y| (x.y - lane).abs().total_cmp(&(y.y - lane).abs()))
        .context("the last span has no girder")?;
    let loc = ResponseLocation {
        span: span.number,
        girder: g.number,
        x_fraction: 0.5,
    };
    Ok(vec![
        (ResponseKind::Deflection, loc.clone()),
        (ResponseKind::Moment, loc.clone()),
        (ResponseKind::Strain, loc),
    ])
}

/// The crossing: speed, lane, the road (measured or synthetic) and the time step.
fn scenario(a: &BoundsArgs, an: &Analysis, lane: f64) -> Result<Scenario> {
    let dt_flag = super::simulate::parse_dt(&a.dt)?;
    let mut crossing0 = bridgebounds::dynamics::vbi::Crossing::over(
        &an.base,
        &an.vehicle,
        a.speed,
        lane,
        dt_flag.unwrap_or(1e-3),
    );
    let x_start = a.road_use.approach.map(|ap| -ap);
    if let Some(x) = x_start {
        crossing0.x_start = x;
    }
    let measured = a
        .profile
        .as_deref()
        .map(|p| (p, &a.profile_file, &a.road_use));
    let road =
        super::simulate::build_road(measured, &a.road, a.seed, &an.vehicle, &crossing0, &an.base)?;
    let rough = measured.is_some() || a.road != "smooth";
    let dt = super::simulate::settle_dt(
        dt_flag,
        &an.base,
        &an.vehicle,
        a.speed,
        &road,
        rough,
        measured.is_some(),
    );
    Ok(Scenario {
        speed: a.speed,
        lane_center: lane,
        dt,
        road,
        x_start,
        x_end: None,
    })
}

/// One label per response, e.g. `deflection span1 girder3 x=0.500`.
fn response_names(an: &Analysis) -> Vec<String> {
    an.locations
        .iter()
        .map(|(k, l)| {
            format!(
                "{} span{} girder{} x={:.3}",
                k.name(),
                l.span,
                l.girder,
                l.x_fraction
            )
        })
        .collect()
}

/// Warns of parameters that move none of the requested responses.
fn warn_inert_parameters(an: &Analysis, iam: &IamResult, responses: usize) {
    for (i, p) in an.model.params.iter().enumerate() {
        let moves = (0..responses).any(|k| {
            let peak = iam.midpoint[k].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            iam.sensitivity[i][k]
                .iter()
                .any(|s| (s * p.radius).abs() > 1e-9 * peak)
        }) || iam.ei_factor.iter().any(|f| f.iter().any(|(j, _)| *j == i));
        if !moves {
            eprintln!(
                "warning: parameter `{}` does not affect the requested responses",
                p.name
            );
        }
    }
}

/// The IAM over `--subintervals`, if given.
fn subintervals(
    a: &BoundsArgs,
    an: &Analysis,
    sc: &Scenario,
    iam: &IamResult,
    pso: &PsoOptions,
) -> Result<Option<BoundsSet>> {
    let Some(s) = &a.subintervals else {
        return Ok(None);
    };
    bridgebounds::campaign::manifest::check_subinterval_boxes(s, an.model.params.len())
        .map_err(|m| anyhow::anyhow!("--subintervals {m}"))?;
    let split = bridgebounds::interval::reference::parse_subintervals(s, &an.model, iam)
        .map_err(|m| anyhow::anyhow!("--subintervals {m}"))?;
    Ok(Some(subinterval_bounds(an, sc, &split, pso)?))
}

/// The refinement with full solves and its wall time (s), unless `--method iam`; its stages
/// reported to `progress`.
fn refinement(
    a: &BoundsArgs,
    an: &Analysis,
    sc: &Scenario,
    iam: &IamResult,
    pso: &PsoOptions,
    progress: &(dyn Progress + Sync),
) -> Result<Option<(RefinedBounds, f64)>> {
    if a.method != "refined" {
        return Ok(None);
    }
    let opts = RefineOptions {
        tolerance: a
            .refine_tolerance
            .unwrap_or(RefineOptions::default().tolerance),
        max_solves: a.max_solves.unwrap_or(RefineOptions::default().max_solves),
        ..RefineOptions::default()
    };
    let t = std::time::Instant::now();
    let r = refine_with_progress(an, sc, iam, pso, &opts, progress)?;
    Ok(Some((r, t.elapsed().as_secs_f64())))
}

/// Monte Carlo peaks of full solves, if `--mc` is given.
fn monte_carlo_peaks(
    a: &BoundsArgs,
    an: &Analysis,
    sc: &Scenario,
    signs: &[f64],
    progress: &(dyn Progress + Sync),
) -> Result<Option<McResult>> {
    let Some(samples) = a.mc else {
        return Ok(None);
    };
    let opts = McOptions {
        samples,
        seed: a.seed,
        latin_hypercube: a.lhs,
    };
    Ok(Some(monte_carlo(an, sc, &opts, signs, progress)?))
}

/// The peaks bounded by PSO directly over the full model, if `--global` is given.
fn global_peaks(
    a: &BoundsArgs,
    an: &Analysis,
    sc: &Scenario,
    signs: &[f64],
    progress: &(dyn Progress + Sync),
) -> Result<Option<Vec<(f64, f64, usize)>>> {
    if !a.global {
        return Ok(None);
    }
    let gp = PsoOptions {
        particles: 12,
        iterations: 12,
        seed: a.seed,
        ..PsoOptions::default()
    };
    let peaks = (0..an.locations.len())
        .map(|k| global_peak_bounds(an, sc, k, signs[k], &gp, &[], progress))
        .collect::<Result<_, _>>()?;
    Ok(Some(peaks))
}

/// Everything `bounds` computed, for the report and the files.
struct Results<'a> {
    names: Vec<String>,
    iam: &'a IamResult,
    bounds: BoundsSet,
    sub: Option<BoundsSet>,
    /// The refinement and its wall time (s), unless `--method iam`.
    refined: Option<(RefinedBounds, f64)>,
    mc: Option<McResult>,
    global: Option<Vec<(f64, f64, usize)>>,
}

/// `[lower, upper]` or `-`.
fn cell(v: Option<(f64, f64)>) -> String {
    v.map(|(l, u)| format!("[{l:.4e}, {u:.4e}]"))
        .unwrap_or_else(|| "-".into())
}

/// The peak bounds of every method side by side.
fn print_peaks(r: &Results) {
    println!("\npeak bounds (SI units: m, N·m, m/m)");
    println!(
        "{:<36} {:>12} {:>26} {:>26} {:>26} {:>26} {:>7} {:>26} {:>26}",
        "response",
        "midpoint",
        "IAM [lower, upper]",
        "IAM+sub [lower, upper]",
        "refined [lower, upper]",
        "refined outer",
        "gap %",
        "MCM [lower, upper]",
        "global PSO [lower, upper]"
    );
    for k in 0..r.names.len() {
        let pb = &r.bounds.peak[k];
        let rf = r.refined.as_ref().map(|(x, _)| x);
        println!(
            "{:<36} {:>12.4e} {:>26} {:>26} {:>26} {:>26} {:>7} {:>26} {:>26}",
            r.names[k],
            pb.midpoint,
            cell(Some((pb.lower, pb.upper))),
            cell(r.sub.as_ref().map(|s| (s.peak[k].lower, s.peak[k].upper))),
            cell(rf.map(|x| (x.inner_peak[k].lower, x.inner_peak[k].upper))),
            cell(rf.map(|x| (x.outer.peak[k].lower, x.outer.peak[k].upper))),
            rf.map(|x| format!("{:.2}", 100.0 * x.gap[k]))
                .unwrap_or_else(|| "-".into()),
            cell(r.mc.as_ref().map(|m| m.peak_bounds[k])),
            cell(r.global.as_ref().map(|g| (g[k].0, g[k].1)))
        );
    }
}

/// Solves, split, exactness and notes of the refinement.
fn print_refinement(an: &Analysis, r: &Results) {
    let Some((x, secs)) = &r.refined else {
        println!("\nrefinement: skipped (--method iam)");
        return;
    };
    println!(
        "\nrefinement: {} full solves in {:.2} s (the expansions' included); outer bound over {}; exact: {}",
        x.solves,
        secs,
        describe_split(an, &x.split),
        if x.exact {
            "yes (every vertex solved, every peak monotone through its optimum)"
        } else {
            "no (the attained bounds are an inner estimate)"
        }
    );
    for n in &x.notes {
        println!("  note: {n}");
    }
}

/// Per response, how far the Monte Carlo peaks reach beyond the refined bounds (relative to
/// the midpoint peak; 0 when inside), attained and outer.
fn mc_beyond(r: &Results) -> Option<Vec<(f64, f64)>> {
    let (x, _) = r.refined.as_ref()?;
    let m = r.mc.as_ref()?;
    Some(
        (0..r.names.len())
            .map(|k| {
                let (lo, hi) = m.peak_bounds[k];
                let s = r.bounds.peak[k].midpoint.abs().max(1e-300);
                let beyond = |l: f64, u: f64| (l - lo).max(hi - u).max(0.0) / s;
                let ip = &x.inner_peak[k];
                let op = &x.outer.peak[k];
                (beyond(ip.lower, ip.upper), beyond(op.lower, op.upper))
            })
            .collect(),
    )
}

/// Whether every Monte Carlo peak lies inside the refined bounds.
fn print_mc_check(r: &Results) {
    let (Some(b), Some(m)) = (mc_beyond(r), &r.mc) else {
        return;
    };
    let n = m.peaks.len();
    if b.iter().all(|(i, _)| *i == 0.0) {
        println!("\nevery Monte Carlo peak ({n} samples) lies inside the refined (attained) bounds of every response");
        return;
    }
    println!("\nMonte Carlo peaks ({n} samples) outside the refined (attained) bounds:");
    for (k, (i, o)) in b.iter().enumerate() {
        if *i > 0.0 {
            println!(
                "  {}: {:.3} % of the peak beyond the attained bound ({}), {}",
                r.names[k],
                100.0 * i,
                "an inner estimate",
                if *o > 0.0 {
                    format!("{:.3} % beyond the outer bound", 100.0 * o)
                } else {
                    "inside the outer bound".into()
                }
            );
        }
    }
}

/// Convergence of the Monte Carlo peak bounds with the number of samples (Fig. 7).
fn print_convergence(r: &Results) {
    let Some(m) = &r.mc else { return };
    let counts: Vec<usize> = [50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000]
        .into_iter()
        .filter(|&n| n < m.peaks.len())
        .chain(std::iter::once(m.peaks.len()))
        .collect();
    for k in 0..r.names.len() {
        println!(
            "\nMonte Carlo convergence of the peak of {} (samples, lower, upper):",
            r.names[k]
        );
        for (n, lo, hi) in m.convergence(k, &counts) {
            println!("  {n:6}  {lo:.5e}  {hi:.5e}");
        }
    }
}

/// Contribution ranking for each response at its midpoint peak (Fig. 9).
fn print_contributions(an: &Analysis, r: &Results) {
    for k in 0..r.names.len() {
        let x = expansion(r.iam, k);
        let t = r.bounds.peak[k].midpoint_step;
        println!(
            "\ncontributions to the width of {} at its midpoint peak (|∂r/∂a_i|·Δa_i):",
            r.names[k]
        );
        for (rank, (i, c)) in contributions(&x, t).into_iter().take(10).enumerate() {
            let p = &an.model.params[i];
            println!("  {:2}. {:<5} {:<40} {:.4e}", rank + 1, p.label, p.name, c);
        }
    }
}

/// bounds.csv: per step the midpoint and the bounds of every method that ran.
fn bounds_csv(r: &Results) -> Result<Vec<u8>> {
    let mut csv = super::csv_out::CsvOut::new();
    csv.record(bounds_csv_header(r))?;
    let rf = r.refined.as_ref().map(|(x, _)| x);
    let (iam, b) = (r.iam, &r.bounds);
    let e9 = |csv: &mut super::csv_out::CsvOut, vs: &[f64]| -> Result<()> {
        vs.iter()
            .try_for_each(|v| csv.field(format_args!("{v:.9e}")))
    };
    for t in 0..iam.time.len() {
        csv.field(format_args!("{:.6}", iam.time[t]))?;
        csv.field(format_args!("{:.6}", iam.front_axle_x[t]))?;
        for k in 0..r.names.len() {
            e9(
                &mut csv,
                &[iam.midpoint[k][t], b.lower[k][t], b.upper[k][t]],
            )?;
            if let Some(s) = &r.sub {
                e9(&mut csv, &[s.lower[k][t], s.upper[k][t]])?;
            }
            if let Some(x) = rf {
                let (o, i) = (&x.outer, (&x.inner_lower[k], &x.inner_upper[k]));
                e9(&mut csv, &[i.0[t], i.1[t], o.lower[k][t], o.upper[k][t]])?;
            }
            if let Some(m) = &r.mc {
                e9(&mut csv, &[m.lower[k][t], m.upper[k][t]])?;
            }
        }
        csv.end()?;
    }
    csv.into_bytes()
}

/// The columns of bounds.csv: time and front axle, then per response its midpoint and
/// bounds of every method that ran.
fn bounds_csv_header(r: &Results) -> Vec<String> {
    let mut cols = vec!["time [s]".to_string(), "front_axle_x [m]".to_string()];
    for n in &r.names {
        let mut add = |what: &[&str]| cols.extend(what.iter().map(|w| format!("{n} {w}")));
        add(&["midpoint", "iam_lower", "iam_upper"]);
        if r.sub.is_some() {
            add(&["iam_sub_lower", "iam_sub_upper"]);
        }
        if r.refined.is_some() {
            add(&[
                "refined_lower",
                "refined_upper",
                "refined_outer_lower",
                "refined_outer_upper",
            ]);
        }
        if r.mc.is_some() {
            add(&["mcm_lower", "mcm_upper"]);
        }
    }
    cols
}

/// summary.json: parameters, the peak bounds of every method, the refinement's record.
fn summary_json(an: &Analysis, r: &Results, iam_time: f64) -> serde_json::Value {
    let beyond = mc_beyond(r);
    let rf = r.refined.as_ref();
    serde_json::json!({
        "parameters": an.model.params.iter().map(|p| serde_json::json!({"label": p.label, "name": p.name, "midpoint": p.midpoint, "lower": p.lower(), "upper": p.upper()})).collect::<Vec<_>>(),
        "responses": r.names.iter().enumerate().map(|(k, n)| serde_json::json!({
            "name": n,
            "iam": r.bounds.peak[k],
            "iam_subintervals": r.sub.as_ref().map(|s| &s.peak[k]),
            "refined": rf.map(|(x, _)| serde_json::json!({
                "lower": x.inner_peak[k].lower,
                "upper": x.inner_peak[k].upper,
                "lambda_lower": x.inner_peak[k].lambda_lower,
                "lambda_upper": x.inner_peak[k].lambda_upper,
                "outer_lower": x.outer.peak[k].lower,
                "outer_upper": x.outer.peak[k].upper,
                "gap": x.gap[k],
            })),
            "mcm": r.mc.as_ref().map(|m| m.peak_bounds[k]),
            "mcm_beyond_refined": beyond.as_ref().map(|b| b[k].0),
            "mcm_inside_refined": beyond.as_ref().map(|b| b[k].0 == 0.0),
            "global": r.global.as_ref().map(|g| (g[k].0, g[k].1)),
        })).collect::<Vec<_>>(),
        "method": if rf.is_some() { "refined" } else { "iam" },
        "refinement": rf.map(|(x, secs)| serde_json::json!({
            "solves": x.solves,
            "seconds": secs,
            "exact": x.exact,
            "outer_split": describe_split(an, &x.split),
            "notes": x.notes,
        })),
        "iam_solves": r.iam.solves,
        "iam_seconds": iam_time,
    })
}

/// Writes bounds.csv and summary.json into `dir`.
fn write_outputs(
    an: &Analysis,
    r: &Results,
    iam_time: f64,
    dir: &Path,
    inputs: &[PathBuf],
    force: bool,
) -> Result<()> {
    let csv = bounds_csv(r)?;
    super::write_output(&dir.join("bounds.csv"), &csv, inputs, force)?;
    let summary = summary_json(an, r, iam_time);
    super::write_output(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
        inputs,
        force,
    )?;
    eprintln!(
        "wrote {} and {}",
        dir.join("bounds.csv").display(),
        dir.join("summary.json").display()
    );
    Ok(())
}
