//! `bridgebounds export BOUNDS.mcap --rrd OUT.rrd | --connect [URL] | --spawn`.

use anyhow::{bail, Result};
use bridgebounds::check::{check, CheckOptions};
use bridgebounds::export::{export, Sink};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args)]
pub struct ExportArgs {
    /// A bounds MCAP written by `predict` (a plain campaign MCAP exports the measured channels).
    pub input: PathBuf,
    /// Write a Rerun recording (.rrd).
    #[arg(long, conflicts_with_all = ["connect", "spawn"])]
    pub rrd: Option<PathBuf>,
    /// Stream to a running viewer (default rerun+http://127.0.0.1:9876/proxy).
    #[arg(long, num_args = 0..=1, default_missing_value = "rerun+http://127.0.0.1:9876/proxy")]
    pub connect: Option<String>,
    /// Start a viewer (the `rerun` binary from `pip install rerun-sdk==0.36.3`) and stream to it.
    #[arg(long)]
    pub spawn: bool,
    /// Overwrite an existing .rrd.
    #[arg(long)]
    pub force: bool,
    /// Exaggeration of the 3D deflected shape.
    #[arg(long, default_value_t = 500.0, value_parser = super::args::positive)]
    pub exaggeration: f64,
}

pub fn run(a: ExportArgs) -> Result<ExitCode> {
    let sink = match (&a.rrd, &a.connect, a.spawn) {
        (Some(p), _, _) => {
            super::precheck(
                std::slice::from_ref(p),
                std::slice::from_ref(&a.input),
                a.force,
            )?;
            Sink::File(p.clone())
        }
        (None, Some(url), _) => Sink::Connect(url.clone()),
        (None, None, true) => Sink::Spawn,
        _ => bail!("give --rrd OUT.rrd, --connect [URL] or --spawn"),
    };
    let t = std::time::Instant::now();
    // Verdicts need bounds: a campaign MCAP without them is exported with its measured
    // channels only. Invalid data is always an error. The check runs once, here; the
    // exporter takes its report.
    let report = match check(&a.input, &CheckOptions::default()) {
        Ok(r) => Some(r),
        Err(e) if e.is_invalid_data() => return Err(e.into()),
        Err(_) => None,
    };
    let s = export(&a.input, report.as_ref(), sink, a.exaggeration)?;
    eprintln!(
        "exported {} sensors ({} with bounds, {} samples, {} outside), {} 3D frames in {:.2} s",
        s.sensors,
        s.with_bounds,
        s.samples,
        s.violations,
        s.frames,
        t.elapsed().as_secs_f64()
    );
    if let Some(p) = &a.rrd {
        eprintln!(
            "open it with: rerun {}   (pip install rerun-sdk==0.36.3 brings the viewer)",
            p.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}
