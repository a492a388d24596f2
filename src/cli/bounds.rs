//! `bridgebounds bounds`: interval bounds of bridge responses for one crossing (IAM, with
//! optional subintervals, Monte Carlo and direct global optimisation as references).

use anyhow::{bail, Context, Result};
use bridgebounds::dynamics::system::{BridgeSystem, ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::interval::bounds::contributions;
use bridgebounds::interval::params::{ParamFile, ParametricModel};
use bridgebounds::interval::pso::PsoOptions;
use bridgebounds::interval::reference::{
    expansion, global_peak_bounds, iam_bounds, monte_carlo, subinterval_bounds, McOptions,
};
use bridgebounds::interval::{Analysis, Scenario};
use bridgebounds::model::bridge::{describe_toml_error, Bridge, BridgeSpec};
use bridgebounds::model::vehicle::{VehicleSpec, PRESETS};
use clap::Args;
use std::fmt::Write as _;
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
    /// Measured profile CSV (see `simulate --help`).
    #[arg(long)]
    pub profile: Option<PathBuf>,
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
    if let Some(n) = a.mc {
        super::args::check_mc(n, a.allow_large)?;
    }
    super::args::check_pso(a.pso_particles, a.pso_iterations)?;
    let mut inputs = super::simulate::simulate_inputs(&a.bridge, &a.vehicle, a.profile.as_deref());
    inputs.push(a.params.clone());
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        super::precheck(
            &[dir.join("bounds.csv"), dir.join("summary.json")],
            &inputs,
            a.force,
        )?;
    }
    let bspec: BridgeSpec = read_toml(&a.bridge)?;
    let (vspec, vpath) = vehicle_spec(&a.vehicle)?;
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
    let bridge0 = Bridge::from_spec(bspec.clone(), &a.bridge)?;
    let lane = super::simulate::resolve_lane(&bridge0, &a.lane, &a.bridge)?;
    let model = ParametricModel::new(&a.bridge, &vpath, bspec, vspec, &file)?;
    // Responses.
    let probe = BridgeSystem::new(
        bridge0,
        ModalOptions {
            max_modes: 1,
            ..ModalOptions::default()
        },
    )?;
    let locations: Vec<(ResponseKind, ResponseLocation)> = if a.responses.is_empty() {
        let span = probe.bridge.spans.last().unwrap();
        let g = span
            .girders
            .iter()
            .min_by(|x, y| (x.y - lane).abs().total_cmp(&(y.y - lane).abs()))
            .unwrap();
        let loc = ResponseLocation {
            span: span.number,
            girder: g.number,
            x_fraction: 0.5,
        };
        vec![
            (ResponseKind::Deflection, loc.clone()),
            (ResponseKind::Moment, loc.clone()),
            (ResponseKind::Strain, loc),
        ]
    } else {
        a.responses
            .iter()
            .map(|s| {
                let r = super::simulate::parse_response(s, &probe)?;
                Ok((r.kind, r.location))
            })
            .collect::<Result<_>>()?
    };
    let an = Analysis::new(model, locations, ModalOptions::default())?;
    let dt = super::simulate::parse_dt(&a.dt, &an.base, &an.vehicle)?;
    let crossing0 =
        bridgebounds::dynamics::vbi::Crossing::over(&an.base, &an.vehicle, a.speed, lane, dt);
    let road = super::simulate::build_road(
        a.profile.as_deref(),
        &a.road,
        a.seed,
        &an.vehicle,
        &crossing0,
    )?;
    let sc = Scenario {
        speed: a.speed,
        lane_center: lane,
        dt,
        road,
        x_start: None,
        x_end: None,
    };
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
    let names: Vec<String> = an
        .locations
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
        .collect();
    // Parameters that do not move any response.
    for (i, p) in an.model.params.iter().enumerate() {
        let moves = (0..names.len()).any(|k| {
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
    if let Some(s) = &a.subintervals {
        bridgebounds::campaign::manifest::check_subinterval_boxes(s, an.model.params.len())
            .map_err(|m| anyhow::anyhow!("--subintervals {m}"))?;
    }
    let split = match &a.subintervals {
        Some(s) => Some(
            bridgebounds::interval::reference::parse_subintervals(s, &an.model, &iam)
                .map_err(|m| anyhow::anyhow!("--subintervals {m}"))?,
        ),
        None => None,
    };
    let sub = match &split {
        Some(sp) => Some(subinterval_bounds(&an, &sc, sp, &pso)?),
        None => None,
    };
    let signs: Vec<f64> = bounds.peak.iter().map(|p| p.sign).collect();
    let mc = if let Some(samples) = a.mc {
        Some(monte_carlo(
            &an,
            &sc,
            &McOptions {
                samples,
                seed: a.seed,
                latin_hypercube: a.lhs,
                progress: true,
            },
            &signs,
        )?)
    } else {
        None
    };
    let global: Option<Vec<(f64, f64, usize)>> = if a.global {
        let gp = PsoOptions {
            particles: 12,
            iterations: 12,
            seed: a.seed,
            ..PsoOptions::default()
        };
        Some(
            (0..names.len())
                .map(|k| global_peak_bounds(&an, &sc, k, signs[k], &gp, &[]))
                .collect::<Result<_, _>>()?,
        )
    } else {
        None
    };
    // Report.
    println!(
        "{} parameters; IAM: {} solves in {:.2} s; bridge {} modes; {} steps of {} s",
        an.model.params.len(),
        iam.solves,
        iam_time,
        an.base.n_modes(),
        iam.time.len() - 1,
        dt
    );
    println!("\npeak bounds (SI units: m, N·m, m/m)");
    println!(
        "{:<36} {:>12} {:>12} {:>12} {:>26} {:>26} {:>26}",
        "response",
        "midpoint",
        "IAM lower",
        "IAM upper",
        "IAM+sub [lower, upper]",
        "MCM [lower, upper]",
        "global PSO [lower, upper]"
    );
    for k in 0..names.len() {
        let pb = &bounds.peak[k];
        let cell = |v: Option<(f64, f64)>| {
            v.map(|(l, u)| format!("[{l:.4e}, {u:.4e}]"))
                .unwrap_or_else(|| "-".into())
        };
        println!(
            "{:<36} {:>12.4e} {:>12.4e} {:>12.4e} {:>26} {:>26} {:>26}",
            names[k],
            pb.midpoint,
            pb.lower,
            pb.upper,
            cell(sub.as_ref().map(|s| (s.peak[k].lower, s.peak[k].upper))),
            cell(mc.as_ref().map(|m| m.peak_bounds[k])),
            cell(global.as_ref().map(|g| (g[k].0, g[k].1)))
        );
    }
    // Convergence of the Monte Carlo peak bounds with the number of samples (Fig. 7).
    if let Some(m) = &mc {
        let counts: Vec<usize> = [50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000]
            .into_iter()
            .filter(|&n| n < m.peaks.len())
            .chain(std::iter::once(m.peaks.len()))
            .collect();
        for k in 0..names.len() {
            println!(
                "\nMonte Carlo convergence of the peak of {} (samples, lower, upper):",
                names[k]
            );
            for (n, lo, hi) in m.convergence(k, &counts) {
                println!("  {n:6}  {lo:.5e}  {hi:.5e}");
            }
        }
    }
    // Contribution ranking for each response at its midpoint peak (Fig. 9).
    for k in 0..names.len() {
        let x = expansion(&iam, k);
        let t = bounds.peak[k].midpoint_step;
        println!(
            "\ncontributions to the width of {} at its midpoint peak (|∂r/∂a_i|·Δa_i):",
            names[k]
        );
        for (rank, (i, c)) in contributions(&x, t).into_iter().take(10).enumerate() {
            let p = &an.model.params[i];
            println!("  {:2}. {:<5} {:<40} {:.4e}", rank + 1, p.label, p.name, c);
        }
    }
    if let Some(dir) = &a.out {
        let mut csv = String::from("time [s],front_axle_x [m]");
        for n in &names {
            let _ = write!(csv, ",{n} midpoint,{n} iam_lower,{n} iam_upper");
            if sub.is_some() {
                let _ = write!(csv, ",{n} iam_sub_lower,{n} iam_sub_upper");
            }
            if mc.is_some() {
                let _ = write!(csv, ",{n} mcm_lower,{n} mcm_upper");
            }
        }
        csv.push('\n');
        for t in 0..iam.time.len() {
            let _ = write!(csv, "{:.6},{:.6}", iam.time[t], iam.front_axle_x[t]);
            for k in 0..names.len() {
                let _ = write!(
                    csv,
                    ",{:.9e},{:.9e},{:.9e}",
                    iam.midpoint[k][t], bounds.lower[k][t], bounds.upper[k][t]
                );
                if let Some(s) = &sub {
                    let _ = write!(csv, ",{:.9e},{:.9e}", s.lower[k][t], s.upper[k][t]);
                }
                if let Some(m) = &mc {
                    let _ = write!(csv, ",{:.9e},{:.9e}", m.lower[k][t], m.upper[k][t]);
                }
            }
            csv.push('\n');
        }
        super::write_output(&dir.join("bounds.csv"), csv.as_bytes(), &inputs, a.force)?;
        let summary = serde_json::json!({
            "parameters": an.model.params.iter().map(|p| serde_json::json!({"label": p.label, "name": p.name, "midpoint": p.midpoint, "lower": p.lower(), "upper": p.upper()})).collect::<Vec<_>>(),
            "responses": names.iter().enumerate().map(|(k, n)| serde_json::json!({
                "name": n,
                "iam": bounds.peak[k],
                "iam_subintervals": sub.as_ref().map(|s| &s.peak[k]),
                "mcm": mc.as_ref().map(|m| m.peak_bounds[k]),
                "global": global.as_ref().map(|g| (g[k].0, g[k].1)),
            })).collect::<Vec<_>>(),
            "iam_solves": iam.solves,
            "iam_seconds": iam_time,
        });
        super::write_output(
            &dir.join("summary.json"),
            serde_json::to_string_pretty(&summary)?.as_bytes(),
            &inputs,
            a.force,
        )?;
        eprintln!(
            "wrote {} and {}",
            dir.join("bounds.csv").display(),
            dir.join("summary.json").display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
