//! `bridgebounds road synth|stats`: random road profiles and the roughness of any profile.

use anyhow::{Context, Result};
use bridgebounds::model::road::{iri, iso_class, synthesize, Band, RoughnessPsd};
use clap::{Args, Subcommand};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Subcommand)]
pub enum RoadCommand {
    /// Synthesise a random profile with correlated wheel tracks (CSV as `simulate --profile` reads).
    Synth(SynthArgs),
    /// IRI (ASTM E1926) and ISO 8608 class of each track of a profile CSV.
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
    /// Profile CSV (`distance_m,y=<offset>,...`, elevations in m).
    pub profile: PathBuf,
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
            let mut out = String::from("distance_m");
            for t in &p.tracks {
                let _ = write!(out, ",y={}", t.lateral_offset);
            }
            out.push('\n');
            for i in 0..p.n_samples() {
                let _ = write!(out, "{:.4}", p.x_at(i));
                for t in &p.tracks {
                    let _ = write!(out, ",{:.7}", t.elevation[i]);
                }
                out.push('\n');
            }
            super::write_output(&a.output, out.as_bytes(), &[], a.force)?;
            eprintln!(
                "wrote {} ({} samples × {} tracks)",
                a.output.display(),
                p.n_samples(),
                p.tracks.len()
            );
            Ok(ExitCode::SUCCESS)
        }
        RoadCommand::Stats(a) => {
            let p = super::simulate::read_profile_csv(&a.profile)?;
            let mut rows = Vec::new();
            for t in &p.tracks {
                let i = iri(&t.elevation, p.dx)
                    .with_context(|| format!("{}: track {}", a.profile.display(), t.name))?;
                let (class, gd) = iso_class(&t.elevation, p.dx)
                    .with_context(|| format!("{}: track {}", a.profile.display(), t.name))?;
                rows.push((t.name.clone(), t.lateral_offset, i, class.to_string(), gd));
            }
            if a.json {
                let v: Vec<_> = rows
                    .iter()
                    .map(|(n, y, i, c, g)| serde_json::json!({"track": n, "lateral_offset_m": y, "iri_m_per_km": i, "iso8608_class": c, "gd_n0_m3": g}))
                    .collect();
                println!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                println!("track        offset_m  IRI_m/km  ISO8608  Gd(0.1)_m3");
                for (n, y, i, c, g) in rows {
                    println!("{n:<12} {y:8.3}  {i:8.3}  {c:>7}  {g:.3e}");
                }
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}
