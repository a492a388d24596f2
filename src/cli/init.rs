//! `bridgebounds init DIR`: sniff the raw files of a campaign directory and write a
//! commented campaign.toml skeleton (see [`bridgebounds::ingest::sniff`]).

use anyhow::{bail, Result};
use bridgebounds::ingest::sniff;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `bridgebounds init`.
#[derive(Args, Debug)]
pub struct InitArgs {
    /// Directory holding the raw files (searched two levels deep).
    pub dir: PathBuf,
    /// Output manifest (default DIR/campaign.toml).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Detect runs in long records: a channel (its sensor id or column) or `sum` (the summed response).
    #[arg(long)]
    pub detect: Option<String>,
    /// Detection threshold: the channel's departure from its moving mean in its own values,
    /// or, with `--detect sum`, in units of each channel's noise (default 10).
    #[arg(long, value_parser = super::args::positive)]
    pub threshold: Option<f64>,
    /// Seconds kept before the first sample above the threshold.
    #[arg(long, default_value = "5", value_parser = super::args::non_negative)]
    pub pre: f64,
    /// Seconds kept after the last sample above the threshold.
    #[arg(long, default_value = "5", value_parser = super::args::non_negative)]
    pub post: f64,
    /// Overwrite an existing manifest.
    #[arg(long)]
    pub force: bool,
}

/// Runs `bridgebounds init`.
pub fn run(args: InitArgs) -> Result<ExitCode> {
    if !args.dir.is_dir() {
        bail!("{}: expected a directory of raw files", args.dir.display());
    }
    let out = args
        .output
        .clone()
        .unwrap_or_else(|| args.dir.join("campaign.toml"));
    let req = match (&args.detect, args.threshold) {
        (None, None) => None,
        (None, Some(_)) => bail!("--threshold needs --detect CHANNEL or --detect sum"),
        (Some(c), t) if c == "sum" => Some(sniff::DetectRequest { channel: None, threshold: t.unwrap_or(10.0), pre_s: args.pre, post_s: args.post }),
        (Some(c), Some(t)) => Some(sniff::DetectRequest { channel: Some(c.clone()), threshold: t, pre_s: args.pre, post_s: args.post }),
        (Some(c), None) => bail!("--detect {c} needs --threshold (the departure from the baseline in the channel's values)"),
    };
    let inputs = sniff::candidate_files(&args.dir)?;
    super::precheck(std::slice::from_ref(&out), &inputs, args.force)?;
    let files = sniff::sniff_dir(&args.dir, req.as_ref())?;
    if files.is_empty() {
        bail!(
            "{}: no raw data files found (delimited text, TOA5, TOB1, LVM or catman)",
            args.dir.display()
        );
    }
    if let Some(r) = &req {
        if let Some(c) = &r.channel {
            if !files.iter().any(|f| {
                f.channels.iter().any(|(n, _)| {
                    n.trim_matches('"') == c || sniff::sensor_id(n.trim_matches('"'), "") == *c
                })
            }) {
                bail!(
                    "--detect {c}: no file has a column of that name; columns found: {}",
                    files
                        .iter()
                        .flat_map(|f| f
                            .channels
                            .iter()
                            .map(|(n, _)| n.trim_matches('"').to_string()))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
        }
    }
    let name = args
        .dir
        .canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "campaign".into());
    let profiles = sniff::road_profiles(&args.dir, &inputs)?;
    let text = sniff::skeleton(&name, &files, req.as_ref()) + &sniff::road_profile_block(&profiles);
    super::write_output(&out, text.as_bytes(), &inputs, args.force)?;
    for f in &files {
        println!("{}", f.rel);
        for (k, d) in f.detections.iter().enumerate() {
            let origin = if f.relative { 0 } else { f.first_ns };
            println!(
                "  run {}: {:.3}–{:.3} s (peak {:.4})",
                k + 1,
                (d.from_ns as f64 - origin as f64) / 1e9,
                (d.to_ns as f64 - origin as f64) / 1e9,
                d.peak
            );
        }
    }
    let runs: usize = files.iter().map(|f| f.detections.len()).sum();
    println!(
        "wrote {} ({} file(s){}); replace every TODO, then: bridgebounds ingest {}",
        out.display(),
        files.len(),
        if req.is_some() {
            format!(", {runs} run(s) detected")
        } else {
            String::new()
        },
        args.dir.display()
    );
    Ok(ExitCode::SUCCESS)
}
