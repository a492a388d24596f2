//! `bridgebounds simulate`: one deterministic crossing, time histories to CSV.

use anyhow::{bail, Context, Result};
use bridgebounds::dynamics::system::{
    BridgeSystem, ModalOptions, ResponseKind, ResponseLocation, ResponseSpec,
};
use bridgebounds::dynamics::vbi::{solve, Crossing, Solution, SolveOptions};
use bridgebounds::interval::auto_time_step;
use bridgebounds::model::bridge::Bridge;
use bridgebounds::model::road::{synthesize, Band, RoadProfile, RoughnessPsd};
use bridgebounds::model::vehicle::Vehicle;
use clap::Args;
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
    /// A measured road profile, read as a campaign's `[[road_profile]]`: CSV with a distance
    /// column and elevation columns (`Distance_m,Profile_mm`; `distance_m,y=<offset>` in m as
    /// `road synth` writes), or ERD; see the --profile-* options for the rest.
    #[arg(long)]
    pub profile: Option<PathBuf>,
    #[command(flatten)]
    pub profile_file: super::profile::ProfileFileArgs,
    #[command(flatten)]
    pub road_use: super::profile::RoadUseArgs,
    /// Seed of the random road.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Time step (s), or `auto`: 12 steps per period of the vehicle's highest mode or of the
    /// roughness passed (v / 0.25 m), whichever is faster, between 12 steps per period of the
    /// highest retained bridge mode and 5 ms, and at most one profile sample per step.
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

pub fn run(a: SimulateArgs) -> Result<ExitCode> {
    let mut inputs = simulate_inputs(&a.bridge, &a.vehicle, a.profile.as_deref());
    inputs.extend(a.profile_file.spec.clone());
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
        midspan_responses(&sys)?
    } else {
        a.responses
            .iter()
            .map(|s| parse_response(s, &sys))
            .collect::<Result<_>>()?
    };
    let (crossing, road) = crossing_and_road(&a, &sys, &vehicle, lane_center)?;
    let sol = solve(
        &sys,
        &vehicle,
        &road,
        &crossing,
        &responses,
        &SolveOptions::default(),
    )?;
    let csv = history_csv(&sys, &vehicle, &responses, &sol)?;
    super::write_output(&a.output, &csv, &inputs, a.force)?;
    eprintln!(
        "{} steps of {} s, {} bridge modes (to {:.1} Hz); wrote {}",
        sol.time.len() - 1,
        crossing.dt,
        sys.n_modes(),
        sys.modes.frequency_hz(sys.n_modes() - 1),
        a.output.display()
    );
    print_peaks(&sys, &responses, &sol);
    for (tyre, t) in &sol.contact_losses {
        eprintln!(
            "warning: tyre {} lost contact at t = {:.3} s (the linear model keeps it attached)",
            tyre + 1,
            t
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The default responses: deflection, moment and strain of every girder at the last span's
/// midspan.
fn midspan_responses(sys: &BridgeSystem) -> Result<Vec<ResponseSpec>> {
    let Some(span) = sys.bridge.spans.last() else {
        bail!("the bridge has no span");
    };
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
    Ok(v)
}

/// The crossing (its extent and time step) and the road under it, from the options.
fn crossing_and_road(
    a: &SimulateArgs,
    sys: &BridgeSystem,
    vehicle: &Vehicle,
    lane_center: f64,
) -> Result<(Crossing, RoadProfile)> {
    let dt_flag = parse_dt(&a.dt)?;
    let mut crossing = Crossing::over(sys, vehicle, a.speed, lane_center, dt_flag.unwrap_or(1e-3));
    if let Some(ap) = a.road_use.approach {
        crossing.x_start = -ap;
    }
    let measured = a
        .profile
        .as_deref()
        .map(|p| (p, &a.profile_file, &a.road_use));
    let road = build_road(measured, &a.road, a.seed, vehicle, &crossing, sys)?;
    let rough = measured.is_some() || a.road != "smooth";
    crossing.dt = settle_dt(
        dt_flag,
        sys,
        vehicle,
        a.speed,
        &road,
        rough,
        measured.is_some(),
    );
    Ok((crossing, road))
}

/// Where along its span a response is (m from the span's start).
fn response_x(sys: &BridgeSystem, r: &ResponseSpec) -> f64 {
    sys.bridge
        .spans
        .iter()
        .find(|s| s.number == r.location.span)
        .map_or(0.0, |s| r.location.x_fraction * s.length)
}

/// The time histories as CSV, with units and locations in the header.
fn history_csv(
    sys: &BridgeSystem,
    vehicle: &Vehicle,
    responses: &[ResponseSpec],
    sol: &Solution,
) -> Result<Vec<u8>> {
    let mut out = super::csv_out::CsvOut::new();
    out.field("time [s]")?;
    out.field("front_axle_x [m]")?;
    for r in responses {
        out.field(format_args!(
            "{} span{} girder{} x={:.3}m [{}]",
            r.kind.name(),
            r.location.span,
            r.location.girder,
            response_x(sys, r),
            r.kind.unit()
        ))?;
    }
    for (i, c) in vehicle.contacts.iter().enumerate() {
        out.field(format_args!(
            "tyre{} axle{} y={:+.3}m force [N]",
            i + 1,
            c.axle + 1,
            c.y
        ))?;
    }
    out.end()?;
    for k in 0..sol.time.len() {
        out.field(format_args!("{:.6}", sol.time[k]))?;
        out.field(format_args!("{:.6}", sol.front_axle_x[k]))?;
        for r in &sol.responses {
            out.field(format_args!("{:.9e}", r[k]))?;
        }
        for f in &sol.contact_forces {
            out.field(format_args!("{:.3}", f[k]))?;
        }
        out.end()?;
    }
    out.into_bytes()
}

/// Each response's extremes and dynamic amplification, one line each, on stdout.
fn print_peaks(sys: &BridgeSystem, responses: &[ResponseSpec], sol: &Solution) {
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
                response_x(sys, r)
            ),
            mn,
            mx,
            sol.amplification(i),
            r.kind.unit()
        );
    }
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

/// A measured profile and how to read and use it.
pub type MeasuredProfile<'a> = (
    &'a Path,
    &'a super::profile::ProfileFileArgs,
    &'a super::profile::RoadUseArgs,
);

/// The road under the crossing: a measured profile (read by the one profile reader, filtered,
/// extended and checked as [`super::profile::crossing_road`] says, with its notes printed), a
/// smooth road or a random one.
pub fn build_road(
    profile: Option<MeasuredProfile>,
    road: &str,
    seed: u64,
    vehicle: &Vehicle,
    crossing: &Crossing,
    sys: &BridgeSystem,
) -> Result<RoadProfile> {
    Ok(match profile {
        Some((p, file, road_use)) => {
            let loaded = super::profile::read_road_profile(p, file)?;
            eprintln!("road: {}", loaded.summary);
            let mut notes = loaded.notes.clone();
            let need = super::profile::RoadNeed {
                from: crossing.x_start - vehicle.length(),
                to: crossing.x_end,
                approach: -crossing.x_start,
                bridge: sys.bridge.length(),
                vehicle: vehicle.length(),
            };
            let r = super::profile::crossing_road(
                loaded,
                &p.display().to_string(),
                road_use,
                &need,
                &mut notes,
            )?;
            for n in &notes {
                eprintln!("note: {n}");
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

/// `--dt`: a number of seconds, or `None` for `auto` (chosen by [`settle_dt`] once the road
/// is known).
pub fn parse_dt(s: &str) -> Result<Option<f64>> {
    if s.trim() == "auto" {
        return Ok(None);
    }
    s.trim()
        .parse::<f64>()
        .map(Some)
        .with_context(|| format!("--dt `{s}`: expected a time step in seconds or `auto`"))
}

/// The crossing's time step: `--dt` as given, or for `auto` the rule of predict's `dt =
/// "auto"` ([`auto_time_step`]: the vehicle's highest mode, the roughness passed at this
/// speed, 12 steps per period of the highest retained bridge mode at the finest, one step per
/// sample of a `rough` road), printed. Warns when the tyres skip detail of a measured profile.
pub fn settle_dt(
    flag: Option<f64>,
    sys: &BridgeSystem,
    vehicle: &Vehicle,
    speed: f64,
    road: &RoadProfile,
    rough: bool,
    measured: bool,
) -> f64 {
    let dt = flag.unwrap_or_else(|| {
        let fb = sys.modes.frequency_hz(sys.n_modes().saturating_sub(1));
        let finest = (1.0 / (12.0 * fb)).min(2e-3);
        let fv = vehicle.frequencies_hz().last().copied().unwrap_or(0.0);
        let step = auto_time_step(fv, speed, finest, rough.then_some(road.dx));
        eprintln!(
            "time step {:.3} ms (auto: {}; highest retained bridge mode {fb:.1} Hz, vehicle {fv:.1} Hz)",
            step.dt * 1000.0,
            step.reason
        );
        step.dt
    });
    if measured {
        super::profile::warn_time_step(road, speed, dt);
    }
    dt
}
