//! `bridgebounds simulate`: one deterministic crossing, time histories to CSV.

use anyhow::{bail, Context, Result};
use bridgebounds::dynamics::system::{
    BridgeSystem, ModalOptions, ResponseKind, ResponseLocation, ResponseSpec,
};
use bridgebounds::dynamics::vbi::{solve, Crossing, SolveOptions};
use bridgebounds::model::bridge::Bridge;
use bridgebounds::model::road::{synthesize, Band, RoadProfile, RoughnessPsd, Track};
use bridgebounds::model::vehicle::Vehicle;
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args)]
pub struct SimulateArgs {
    /// Bridge description (TOML).
    #[arg(long)]
    pub bridge: PathBuf,
    /// Vehicle: a preset name (paper-5-axle, dump-truck-2-axle, quarter-car, sprung-mass,
    /// moving-force) or a vehicle TOML file.
    #[arg(long)]
    pub vehicle: String,
    /// Speed in m/s.
    #[arg(long, value_parser = super::args::speed)]
    pub speed: f64,
    /// Lane: a lane name or number from the bridge file, or `y=<metres>` for the vehicle's
    /// centre line measured from the deck's y = 0 edge.
    #[arg(long)]
    pub lane: String,
    /// Road: `smooth`, an ISO 8608 class A–H, or very-good / good / average / poor.
    #[arg(long, default_value = "smooth", conflicts_with = "profile")]
    pub road: String,
    /// A measured road profile (CSV: distance_m, then one elevation column per wheel track in
    /// metres, named `y=<lateral offset from the vehicle centre line in m>`).
    #[arg(long)]
    pub profile: Option<PathBuf>,
    /// Seed of the random road.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Time step (s), or `auto`: 10 steps per period of the highest retained bridge mode and
    /// 20 per period of the vehicle's highest mode, whichever is shorter.
    #[arg(long, default_value = "0.001")]
    pub dt: String,
    /// Keep bridge modes up to this frequency (Hz).
    #[arg(long, default_value_t = 100.0, value_parser = super::args::positive)]
    pub max_mode_hz: f64,
    /// A response `KIND:GIRDER[:FRACTION[:SPAN]]`, KIND = deflection | moment | strain,
    /// FRACTION of the span (default 0.5), SPAN from 1 (default the last). Repeatable;
    /// default: deflection, moment and strain at midspan of every girder of the last span.
    #[arg(long = "response")]
    pub responses: Vec<String>,
    /// Output CSV.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Overwrite an existing output.
    #[arg(long)]
    pub force: bool,
}

pub fn parse_response(s: &str, sys: &BridgeSystem) -> Result<ResponseSpec> {
    let parts: Vec<&str> = s.split(':').collect();
    if parts.len() < 2 || parts.len() > 4 {
        bail!("--response `{s}`: expected KIND:GIRDER[:FRACTION[:SPAN]], e.g. deflection:4:0.5");
    }
    let kind = match parts[0] {
        "deflection" => ResponseKind::Deflection,
        "moment" => ResponseKind::Moment,
        "strain" => ResponseKind::Strain,
        k => bail!("--response `{s}`: unknown kind `{k}`; expected deflection, moment or strain"),
    };
    let girder: usize = parts[1]
        .trim_start_matches(['g', 'G'])
        .parse()
        .with_context(|| format!("--response `{s}`: girder `{}` is not a number", parts[1]))?;
    let x_fraction: f64 = match parts.get(2) {
        Some(p) => p
            .parse()
            .with_context(|| format!("--response `{s}`: fraction `{p}` is not a number"))?,
        None => 0.5,
    };
    let span: usize = match parts.get(3) {
        Some(p) => p
            .parse()
            .with_context(|| format!("--response `{s}`: span `{p}` is not a number"))?,
        None => sys.bridge.spans.len(),
    };
    sys.response(
        kind,
        ResponseLocation {
            span,
            girder,
            x_fraction,
        },
    )
    .with_context(|| format!("--response `{s}`"))
}

/// Reads a measured profile CSV (see `--profile`).
pub fn read_profile_csv(path: &Path) -> Result<RoadProfile> {
    let text = bridgebounds::input::read_text(path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let (_, header) = lines
        .next()
        .with_context(|| format!("{}: empty file", path.display()))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols.len() < 2 {
        bail!(
            "{}: line 1: expected `distance_m,y=<offset>,...`, found `{header}`",
            path.display()
        );
    }
    let mut offsets = Vec::new();
    for c in &cols[1..] {
        let y: f64 = c
            .strip_prefix("y=")
            .and_then(|v| v.parse().ok())
            .with_context(|| {
                format!(
                    "{}: header column `{c}`: expected `y=<lateral offset in m>`",
                    path.display()
                )
            })?;
        offsets.push(y);
    }
    let mut xs = Vec::new();
    let mut tracks: Vec<Vec<f64>> = vec![Vec::new(); offsets.len()];
    for (ln, line) in lines {
        let vals: Vec<&str> = line.split(',').map(str::trim).collect();
        if vals.len() != cols.len() {
            bail!(
                "{}: line {}: expected {} columns, found {}",
                path.display(),
                ln + 1,
                cols.len(),
                vals.len()
            );
        }
        let num = |v: &str| -> Result<f64> {
            let x: f64 = v.parse().with_context(|| {
                format!("{}: line {}: `{v}` is not a number", path.display(), ln + 1)
            })?;
            if !x.is_finite() {
                bail!(
                    "{}: line {}: `{v}` is not a finite number",
                    path.display(),
                    ln + 1
                );
            }
            Ok(x)
        };
        xs.push(num(vals[0])?);
        for (k, v) in vals[1..].iter().enumerate() {
            tracks[k].push(num(v)?);
        }
    }
    if xs.len() < 2 {
        bail!("{}: expected at least two samples", path.display());
    }
    let dx = xs[1] - xs[0];
    for (i, w) in xs.windows(2).enumerate() {
        if !((w[1] - w[0]) > 0.0) || ((w[1] - w[0]) - dx).abs() > 1e-6 * dx.abs().max(1e-9) {
            bail!(
                "{}: line {}: distances must increase at a constant spacing ({dx} m), found {} after {}",
                path.display(),
                i + 3,
                w[1],
                w[0]
            );
        }
    }
    let tracks = offsets
        .iter()
        .zip(tracks)
        .map(|(&y, e)| Track {
            name: format!("y={y:+.3}"),
            lateral_offset: y,
            elevation: e,
        })
        .collect();
    Ok(RoadProfile::new(xs[0], dx, tracks).with_context(|| format!("{}", path.display()))?)
}

pub fn run(a: SimulateArgs) -> Result<ExitCode> {
    let inputs = simulate_inputs(&a.bridge, &a.vehicle, a.profile.as_deref());
    super::precheck(std::slice::from_ref(&a.output), &inputs, a.force)?;
    let bridge = Bridge::from_file(&a.bridge)?;
    let vehicle = Vehicle::load(&a.vehicle)?;
    let lane_center = resolve_lane(&bridge, &a.lane, &a.bridge)?;
    if !(a.max_mode_hz > 0.0) {
        bail!("--max-mode-hz must be positive");
    }
    let sys = BridgeSystem::new(
        bridge,
        ModalOptions {
            max_frequency_hz: a.max_mode_hz,
            ..ModalOptions::default()
        },
    )?;
    let responses: Vec<ResponseSpec> = if a.responses.is_empty() {
        let span = sys.bridge.spans.last().unwrap();
        let mut v = Vec::new();
        for kind in [
            ResponseKind::Deflection,
            ResponseKind::Moment,
            ResponseKind::Strain,
        ] {
            for g in &span.girders {
                v.push(sys.response(
                    kind.clone(),
                    ResponseLocation {
                        span: span.number,
                        girder: g.number,
                        x_fraction: 0.5,
                    },
                )?);
            }
        }
        v
    } else {
        a.responses
            .iter()
            .map(|s| parse_response(s, &sys))
            .collect::<Result<_>>()?
    };
    let dt = parse_dt(&a.dt, &sys, &vehicle)?;
    let crossing = Crossing::over(&sys, &vehicle, a.speed, lane_center, dt);
    let road = build_road(a.profile.as_deref(), &a.road, a.seed, &vehicle, &crossing)?;
    let sol = solve(
        &sys,
        &vehicle,
        &road,
        &crossing,
        &responses,
        &SolveOptions::default(),
    )?;
    // CSV with units and locations in the header.
    let span_x = |r: &ResponseSpec| {
        let s = sys
            .bridge
            .spans
            .iter()
            .find(|s| s.number == r.location.span)
            .unwrap();
        r.location.x_fraction * s.length
    };
    let mut out = String::new();
    let _ = write!(out, "time [s],front_axle_x [m]");
    for r in &responses {
        let _ = write!(
            out,
            ",{} span{} girder{} x={:.3}m [{}]",
            r.kind.name(),
            r.location.span,
            r.location.girder,
            span_x(r),
            r.kind.unit()
        );
    }
    for (i, c) in vehicle.contacts.iter().enumerate() {
        let _ = write!(
            out,
            ",tyre{} axle{} y={:+.3}m force [N]",
            i + 1,
            c.axle + 1,
            c.y
        );
    }
    out.push('\n');
    for k in 0..sol.time.len() {
        let _ = write!(out, "{:.6},{:.6}", sol.time[k], sol.front_axle_x[k]);
        for r in &sol.responses {
            let _ = write!(out, ",{:.9e}", r[k]);
        }
        for f in &sol.contact_forces {
            let _ = write!(out, ",{:.3}", f[k]);
        }
        out.push('\n');
    }
    super::write_output(&a.output, out.as_bytes(), &inputs, a.force)?;
    eprintln!(
        "{} steps of {} s, {} bridge modes (to {:.1} Hz); wrote {}",
        sol.time.len() - 1,
        dt,
        sys.n_modes(),
        sys.modes.frequency_hz(sys.n_modes() - 1),
        a.output.display()
    );
    println!("response                                   min            max        DAF");
    for (i, r) in responses.iter().enumerate() {
        let h = &sol.responses[i];
        let (mn, mx) = h
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        println!(
            "{:<36} {:>12.5e} {:>12.5e} {:>8.3}   [{}]",
            format!(
                "{} span{} girder{} x={:.3}m",
                r.kind.name(),
                r.location.span,
                r.location.girder,
                span_x(r)
            ),
            mn,
            mx,
            sol.amplification(i),
            r.kind.unit()
        );
    }
    for (tyre, t) in &sol.contact_losses {
        eprintln!(
            "warning: tyre {} lost contact at t = {:.3} s (the linear model keeps it attached)",
            tyre + 1,
            t
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The files a simulation reads (bridge, vehicle file unless a preset, profile), which its
/// outputs must never replace.
pub fn simulate_inputs(bridge: &Path, vehicle: &str, profile: Option<&Path>) -> Vec<PathBuf> {
    let mut v = vec![bridge.to_path_buf(), PathBuf::from(vehicle)];
    v.extend(profile.map(Path::to_path_buf));
    v
}

/// The lateral position of the vehicle's centre line for `--lane`.
pub fn resolve_lane(bridge: &Bridge, lane: &str, bridge_path: &Path) -> Result<f64> {
    if let Some(y) = lane.strip_prefix("y=") {
        return super::args::finite(y).map_err(|m| {
            anyhow::anyhow!(
                "--lane `{}`: {m} (metres from the deck's y = 0 edge)",
                super::args::shorten(lane)
            )
        });
    }
    match bridge.lane(lane) {
        Some(l) => Ok(l.center),
        None => bail!(
            "--lane `{lane}`: no such lane in {}; the lanes are: {} (or give y=<metres>)",
            bridge_path.display(),
            if bridge.lanes.is_empty() {
                "none".to_string()
            } else {
                bridge
                    .lanes
                    .iter()
                    .enumerate()
                    .map(|(i, l)| format!("{} `{}`", i + 1, l.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        ),
    }
}

/// The road under the crossing: a measured profile, a smooth road or a random one.
pub fn build_road(
    profile: Option<&Path>,
    road: &str,
    seed: u64,
    vehicle: &Vehicle,
    crossing: &Crossing,
) -> Result<RoadProfile> {
    Ok(match profile {
        Some(p) => {
            let r = read_profile_csv(p)?;
            if r.x0 > crossing.x_start - vehicle.length() || r.x_end() < crossing.x_end {
                bail!(
                    "{}: the profile covers x = {:.2} to {:.2} m but the crossing needs {:.2} to {:.2} m (approach, bridge and the vehicle's length)",
                    p.display(),
                    r.x0,
                    r.x_end(),
                    crossing.x_start - vehicle.length(),
                    crossing.x_end
                );
            }
            r
        }
        None if road == "smooth" => RoadProfile::flat(
            crossing.x_start - vehicle.length() - 1.0,
            crossing.x_end - crossing.x_start + vehicle.length() + 2.0,
            0.05,
        ),
        None => {
            let psd = RoughnessPsd::from_name(road).with_context(|| format!("--road `{road}`"))?;
            let offsets: Vec<f64> = {
                let mut v: Vec<f64> = vehicle.contacts.iter().map(|c| c.y).collect();
                v.sort_by(f64::total_cmp);
                v.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
                v
            };
            let x0 = crossing.x_start - vehicle.length() - 1.0;
            synthesize(
                &psd,
                Band::default(),
                x0,
                crossing.x_end - x0 + 1.0,
                0.02,
                &offsets,
                seed,
            )?
        }
    })
}

/// `--dt`: a number of seconds, or `auto` (derived from the highest modes of interest).
pub fn parse_dt(s: &str, sys: &BridgeSystem, vehicle: &Vehicle) -> Result<f64> {
    if s == "auto" {
        let fb = sys.modes.frequency_hz(sys.n_modes() - 1);
        let fv = vehicle.frequencies_hz().last().copied().unwrap_or(0.0);
        let dt = (1.0 / (10.0 * fb)).min(if fv > 0.0 {
            1.0 / (20.0 * fv)
        } else {
            f64::INFINITY
        });
        eprintln!("time step {dt:.6} s (auto: highest retained bridge mode {fb:.1} Hz, vehicle {fv:.1} Hz)");
        return Ok(dt);
    }
    s.parse::<f64>()
        .with_context(|| format!("--dt `{s}`: expected a time step in seconds or `auto`"))
}
