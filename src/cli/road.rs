//! `bridgebounds road synth|stats`: random road profiles and the roughness of any profile.

use anyhow::{Context, Result};
use bridgebounds::model::road::{
    iri_with_init, iso_class, synthesize, Band, RoadError, RoughnessPsd, IRI_BASE_LENGTH,
    IRI_INIT_LENGTH,
};
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Subcommand)]
pub enum RoadCommand {
    /// Synthesise a random profile with correlated wheel tracks (CSV as `simulate --profile` reads).
    Synth(SynthArgs),
    /// IRI (ASTM E1926) and ISO 8608 class of each track of a profile file (CSV or ERD).
    Stats(StatsArgs),
}

#[derive(Args)]
pub struct SynthArgs {
    /// ISO 8608 class A–H, or very-good / good / average / poor.
    #[arg(long)]
    pub class: String,
    /// Start of the profile (m along the road; the first span starts at 0).
    #[arg(long, default_value_t = -100.0, allow_hyphen_values = true, value_parser = super::args::finite)]
    pub x0: f64,
    /// Length (m).
    #[arg(long, default_value_t = 200.0, value_parser = super::args::positive)]
    pub length: f64,
    /// Sample spacing (m).
    #[arg(long, default_value_t = 0.025, value_parser = super::args::positive)]
    pub dx: f64,
    /// Lateral offsets of the tracks from the vehicle centre line (m), comma separated.
    #[arg(long, default_value = "-0.9,0.9")]
    pub tracks: String,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(short, long)]
    pub output: PathBuf,
    #[arg(long)]
    pub force: bool,
}

#[derive(Args)]
pub struct StatsArgs {
    /// Profile file: CSV (a distance column and elevation columns) or ERD, read as a
    /// campaign's `[[road_profile]]` (see the --profile-* options).
    pub profile: PathBuf,
    #[command(flatten)]
    pub file: super::profile::ProfileFileArgs,
    /// Print JSON: one object per track.
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: RoadCommand) -> Result<ExitCode> {
    match cmd {
        RoadCommand::Synth(a) => {
            super::precheck(std::slice::from_ref(&a.output), &[], a.force)?;
            let psd = RoughnessPsd::from_name(&a.class)
                .with_context(|| format!("--class `{}`", a.class))?;
            let offsets: Vec<f64> = a
                .tracks
                .split(',')
                .map(|t| {
                    t.trim()
                        .parse::<f64>()
                        .with_context(|| format!("--tracks: `{t}` is not a number"))
                })
                .collect::<Result<_>>()?;
            let p = synthesize(
                &psd,
                Band::default(),
                a.x0,
                a.length,
                a.dx,
                &offsets,
                a.seed,
            )?;
            let mut out = super::csv_out::CsvOut::new();
            out.field("distance_m")?;
            for t in &p.tracks {
                out.field(format_args!("y={}", t.lateral_offset))?;
            }
            out.end()?;
            for i in 0..p.n_samples() {
                out.field(format_args!("{:.4}", p.x_at(i)))?;
                for t in &p.tracks {
                    out.field(format_args!("{:.7}", t.elevation[i]))?;
                }
                out.end()?;
            }
            let out = out.into_bytes()?;
            super::write_output(&a.output, &out, &[], a.force)?;
            eprintln!(
                "wrote {} ({} samples × {} tracks)",
                a.output.display(),
                p.n_samples(),
                p.tracks.len()
            );
            Ok(ExitCode::SUCCESS)
        }
        RoadCommand::Stats(a) => stats(a),
    }
}

/// One track's roughness: the IRI with its initialisation, the ISO class when the length
/// allows it (else the length it needs).
struct TrackStats {
    name: String,
    offset: f64,
    iri: bridgebounds::model::road::Iri,
    iso: Result<(String, f64), f64>,
}

fn stats(a: StatsArgs) -> Result<ExitCode> {
    let p = super::profile::read_road_profile(&a.profile, &a.file)?;
    let road = &p.road;
    let shown = a.profile.display();
    let mut rows = Vec::new();
    for t in &road.tracks {
        let iri = iri_with_init(&t.elevation, road.dx)
            .with_context(|| format!("{shown}: track `{}`", t.name))?;
        let iso = match iso_class(&t.elevation, road.dx) {
            Ok((c, g)) => Ok((c.to_string(), g)),
            Err(RoadError::TooShort { required_m, .. }) => Err(required_m),
            Err(e) => return Err(e).with_context(|| format!("{shown}: track `{}`", t.name)),
        };
        rows.push(TrackStats {
            name: t.name.clone(),
            offset: t.lateral_offset,
            iri,
            iso,
        });
    }
    let mut notes = p.notes.clone();
    if rows.iter().any(|r| !r.iri.standard_init) {
        notes.push(format!(
            "IRI initialised with the slope over the whole profile ({} m), shorter than the {IRI_INIT_LENGTH} m of ASTM E1926 (which needs {} m of profile)",
            bridgebounds::model::road::round_length(rows[0].iri.init_length_m),
            IRI_INIT_LENGTH + IRI_BASE_LENGTH
        ));
    }
    if let Some(need) = rows.iter().find_map(|r| r.iso.as_ref().err()) {
        notes.push(format!(
            "no ISO 8608 class: at {} mm spacing the estimate needs at least {need} m of profile ({} m here)",
            bridgebounds::model::road::round_length(road.dx * 1000.0),
            bridgebounds::model::road::round_length(road.length())
        ));
    }
    if a.json {
        print_stats_json(&rows, road, &notes)?;
    } else {
        println!("{}", p.summary);
        println!("track        offset_m  IRI_m/km  ISO8608  Gd(0.1)_m3");
        for r in &rows {
            let (c, g) = match &r.iso {
                Ok((c, g)) => (c.clone(), format!("{g:.3e}")),
                Err(_) => ("-".to_string(), "-".to_string()),
            };
            println!(
                "{:<12} {:8.3}  {:8.3}  {c:>7}  {g}",
                r.name, r.offset, r.iri.m_per_km
            );
        }
        for n in &notes {
            println!("note: {n}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn print_stats_json(
    rows: &[TrackStats],
    road: &bridgebounds::model::road::RoadProfile,
    notes: &[String],
) -> Result<()> {
    let v: Vec<_> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "track": r.name,
                "lateral_offset_m": r.offset,
                "length_m": road.length(),
                "dx_m": road.dx,
                "iri_m_per_km": r.iri.m_per_km,
                "iri_init_length_m": r.iri.init_length_m,
                "iri_standard_init": r.iri.standard_init,
                "iso8608_class": r.iso.as_ref().ok().map(|x| x.0.clone()),
                "gd_n0_m3": r.iso.as_ref().ok().map(|x| x.1),
                "iso8608_min_length_m": r.iso.as_ref().err(),
                "notes": notes,
            })
        })
        .collect();
    println!("{}", serde_json::to_string_pretty(&v)?);
    Ok(())
}
