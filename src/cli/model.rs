//! `bridgebounds model modes|static|export BRIDGE`: inspect a bridge model.

use anyhow::{bail, Context, Result};
use bridgebounds::dynamics::system::{BridgeSystem, ModalOptions};
use bridgebounds::model::bridge::Bridge;
use bridgebounds::model::opensees::opensees_script;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Subcommand)]
pub enum ModelCommand {
    /// Natural frequencies (Hz) and mode-shape descriptions.
    Modes(ModesArgs),
    /// Static displacements under point loads.
    Static(StaticArgs),
    /// Write the assembled FE model as JSON (the `bridgebounds.fe-model` layout) and/or as an
    /// OpenSeesPy script that reproduces its frequencies.
    Export(ExportArgs),
}

#[derive(Args)]
pub struct ModesArgs {
    /// Bridge description (TOML).
    pub bridge: PathBuf,
    /// Number of modes.
    #[arg(long, default_value_t = 10, value_parser = super::args::count_1)]
    pub count: usize,
    /// Print JSON: {"frequencies_hz": [...], "modes": [...]}.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct StaticArgs {
    /// Bridge description (TOML).
    pub bridge: PathBuf,
    /// A point load `x,y,P` (m from the first support, m from the deck's y = 0 edge, downward
    /// force in N); repeat for several loads.
    #[arg(long = "load", required = true)]
    pub loads: Vec<String>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct ExportArgs {
    /// Bridge description (TOML).
    pub bridge: PathBuf,
    /// JSON output file (the `bridgebounds.fe-model` layout).
    #[arg(long, required_unless_present = "opensees")]
    pub json: Option<PathBuf>,
    /// OpenSeesPy script: nodes, elasticBeamColumn members, masses (with the torsional
    /// inertia elasticBeamColumn cannot hold as nodal rotational mass), supports, Rayleigh
    /// damping, midspan recorders; `python3 FILE --modes N` prints the frequencies.
    #[arg(long)]
    pub opensees: Option<PathBuf>,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

pub fn run(cmd: ModelCommand) -> Result<ExitCode> {
    match cmd {
        ModelCommand::Modes(a) => modes(a),
        ModelCommand::Static(a) => statics(a),
        ModelCommand::Export(a) => export(a),
    }
}

fn modes(a: ModesArgs) -> Result<ExitCode> {
    if a.count == 0 {
        bail!("--count must be at least 1");
    }
    let bridge = Bridge::from_file(&a.bridge)?;
    let opts = ModalOptions {
        max_frequency_hz: f64::INFINITY,
        max_modes: a.count,
        static_correction: true,
    };
    // The system keeps exactly the lowest `count` modes (no cut-off), proved by the Sturm count.
    let sys = BridgeSystem::new(bridge, opts)?;
    let desc = sys.describe_modes(&sys.modes);
    if a.json {
        let out = serde_json::json!({
            "bridge": sys.bridge.name,
            "free_dofs": sys.map.n_free,
            "frequencies_hz": desc.iter().map(|d| d.frequency_hz).collect::<Vec<_>>(),
            "modes": desc,
            "rayleigh_alpha": sys.rayleigh_alpha,
            "rayleigh_beta": sys.rayleigh_beta,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "{}: {} nodes, {} elements, {} free DOFs{}",
            sys.bridge.name,
            sys.bridge.fe.nodes.len(),
            sys.bridge.fe.elements.len(),
            sys.map.n_free,
            if sys.bridge.fe.is_flat_grillage() {
                " (flat grillage: vertical DOFs uz, rx, ry)"
            } else {
                ""
            }
        );
        println!("mode  frequency_hz  shape");
        for (i, d) in desc.iter().enumerate() {
            println!(
                "{:4}  {:12.4}  {}, {} longitudinal half-wave(s), {} transverse nodal line(s){}",
                i + 1,
                d.frequency_hz,
                d.family,
                d.longitudinal_half_waves,
                d.transverse_nodal_lines,
                if sys.bridge.spans.len() > 1 {
                    format!(", span {}", d.span)
                } else {
                    String::new()
                }
            );
        }
        println!(
            "Rayleigh damping: alpha = {:.5} 1/s, beta = {:.5e} s ({}% at the reference frequencies)",
            sys.rayleigh_alpha,
            sys.rayleigh_beta,
            sys.bridge.damping.ratio * 100.0
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn parse_load(s: &str) -> Result<(f64, f64, f64)> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("--load `{s}`: expected x,y,P (three numbers separated by commas)");
    }
    let num = |p: &str, what: &str| -> Result<f64> {
        let v: f64 = p
            .parse()
            .with_context(|| format!("--load `{s}`: {what} `{p}` is not a number"))?;
        if !v.is_finite() {
            bail!("--load `{s}`: {what} must be finite");
        }
        Ok(v)
    };
    Ok((
        num(parts[0], "x")?,
        num(parts[1], "y")?,
        num(parts[2], "P")?,
    ))
}

fn statics(a: StaticArgs) -> Result<ExitCode> {
    let loads: Vec<(f64, f64, f64)> = a
        .loads
        .iter()
        .map(|s| parse_load(s))
        .collect::<Result<_>>()?;
    let bridge = Bridge::from_file(&a.bridge)?;
    let opts = ModalOptions {
        max_modes: 1,
        ..ModalOptions::default()
    };
    let sys = BridgeSystem::new(bridge, opts)?;
    let d = sys.static_displacement(&loads)?;
    // Report the vertical displacement of every girder node.
    let mut rows = Vec::new();
    for span in &sys.bridge.spans {
        for g in &span.girders {
            for &n in &g.nodes {
                let uz = sys.map.eq(n, 2).map(|e| d[e]).unwrap_or(0.0);
                rows.push((span.number, g.number, n, sys.bridge.fe.nodes[n].xyz, uz));
            }
        }
    }
    if a.json {
        let out: Vec<_> = rows
            .iter()
            .map(|(s, g, n, xyz, uz)| serde_json::json!({"span": s, "girder": g, "node": n, "xyz": xyz, "uz_m": uz}))
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(
                &serde_json::json!({"loads": loads, "displacements": out})
            )?
        );
    } else {
        println!("span  girder  node        x_m       y_m       uz_mm");
        for (s, g, n, xyz, uz) in &rows {
            println!(
                "{s:4}  {g:6}  {n:4}  {:9.3} {:9.3} {:11.5}",
                xyz[0],
                xyz[1],
                uz * 1e3
            );
        }
        let (imin, min) = rows
            .iter()
            .enumerate()
            .map(|(i, r)| (i, r.4))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        println!(
            "largest downward displacement: {:.5} mm at girder {} x = {:.3} m",
            min * 1e3,
            rows[imin].1,
            rows[imin].3[0]
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn export(a: ExportArgs) -> Result<ExitCode> {
    let inputs = [a.bridge.clone()];
    let outputs: Vec<PathBuf> = a.json.iter().chain(a.opensees.iter()).cloned().collect();
    if outputs.is_empty() {
        bail!("model export: give --json FILE, --opensees FILE or both");
    }
    if a.json.is_some() && a.json == a.opensees {
        bail!("model export: --json and --opensees name the same file");
    }
    super::precheck(&outputs, &inputs, a.force)?;
    let bridge = Bridge::from_file(&a.bridge)?;
    let sys = BridgeSystem::new(
        bridge,
        ModalOptions {
            max_modes: 12,
            ..ModalOptions::default()
        },
    )?;
    if let Some(path) = &a.json {
        let export = sys
            .bridge
            .fe
            .to_export(sys.rayleigh_alpha, sys.rayleigh_beta);
        let text = serde_json::to_string_pretty(&export)?;
        super::write_output(path, text.as_bytes(), &inputs, a.force)?;
        eprintln!(
            "wrote {} ({} nodes, {} elements, {} supports)",
            path.display(),
            export.nodes.len(),
            export.elements.len(),
            export.supports.len()
        );
    }
    if let Some(path) = &a.opensees {
        let script = opensees_script(&sys.bridge, sys.rayleigh_alpha, sys.rayleigh_beta)
            .with_context(|| {
                format!(
                    "{}: cannot mirror the model in OpenSees",
                    a.bridge.display()
                )
            })?;
        super::write_output(path, script.text.as_bytes(), &inputs, a.force)?;
        eprintln!(
            "wrote {} (OpenSeesPy: {} nodes, {} elasticBeamColumn members, {} supports; `python3 {} --modes 10` prints the frequencies)",
            path.display(),
            script.nodes,
            script.elements,
            script.supports,
            path.display()
        );
        if script.skewed_members > 0 {
            eprintln!(
                "warning: {} skewed member(s): their rotational mass has off-diagonal terms in the global axes, which nodal masses cannot hold; OpenSees' frequencies will differ slightly",
                script.skewed_members
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
