//! `bridgebounds ingest` and `bridgebounds info`: raw campaign → MCAP, and an
//! `mcap info`-style summary of any MCAP file.

use anyhow::Result;
use bridgebounds::{ingest, store};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `bridgebounds ingest`.
#[derive(Args, Debug)]
pub struct IngestArgs {
    /// Campaign directory holding campaign.toml (or the path of a manifest file).
    pub campaign: PathBuf,
    /// Output MCAP file (written to a temporary file and renamed into place).
    #[arg(short, long, default_value = "campaign.mcap")]
    pub output: PathBuf,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
    /// Print nothing but errors.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Arguments of `bridgebounds info`.
#[derive(Args, Debug)]
pub struct InfoArgs {
    /// MCAP file.
    pub file: PathBuf,
    /// Also check every chunk, data-section, summary and attachment CRC.
    #[arg(long)]
    pub verify: bool,
    /// Show every metadata key instead of the first few per record.
    #[arg(long)]
    pub full: bool,
}

/// Runs `bridgebounds ingest`.
pub fn run_ingest(args: IngestArgs) -> Result<ExitCode> {
    super::precheck(
        std::slice::from_ref(&args.output),
        std::slice::from_ref(&args.campaign),
        args.force,
    )?;
    let t0 = std::time::Instant::now();
    let progress = super::progress::Bars::stderr(args.quiet);
    let report = ingest::ingest(&args.campaign, &args.output, &progress)?;
    drop(progress);
    let secs = t0.elapsed().as_secs_f64();
    if !args.quiet {
        let q = &report.quality;
        println!(
            "wrote {} ({} messages, {} channels, {} attachments, {} metadata records, {:.1} MiB)",
            report.output.display(),
            report.written.messages,
            report.written.channels,
            report.written.attachments,
            report.written.metadata,
            report.written.bytes as f64 / (1024.0 * 1024.0)
        );
        println!(
            "  {} sensors, {} runs, {} samples; {} profile tracks, {} profile samples",
            report.sensors,
            report.runs,
            report.sensor_samples,
            report.tracks,
            report.profile_samples
        );
        println!(
            "  flagged samples: {} after gaps, {} NaN/missing, {} infinite, {} out of range",
            q.gaps, q.nan, q.inf, q.out_of_range
        );
        println!(
            "  {:.2} s, {:.0} samples/s",
            secs,
            report.sensor_samples as f64 / secs.max(1e-9)
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `bridgebounds info`.
pub fn run_info(args: InfoArgs) -> Result<ExitCode> {
    let info = store::FileInfo::read(&args.file)?;
    print!("{}", info.render(args.full));
    if args.verify {
        let r = store::verify_file(&args.file)?;
        println!(
            "crc:          ok ({} chunks{}, data section {}, summary {}, {} attachments)",
            r.chunks,
            if r.chunks_without_crc > 0 {
                format!(", {} without CRC", r.chunks_without_crc)
            } else {
                String::new()
            },
            if r.data_section_crc {
                "checked"
            } else {
                "has no CRC"
            },
            if r.summary_crc {
                "checked"
            } else {
                "has no CRC"
            },
            r.attachments
        );
    }
    // A campaign file: each run's rates (a rate over the whole file spans the gaps between
    // runs). Any other MCAP file has no runs to show.
    if let Ok(reader) = store::CampaignReader::open(&args.file) {
        if !reader.runs().is_empty() {
            print!("{}", store::render_run_rates(&store::run_rates(&reader)?));
        }
    }
    Ok(ExitCode::SUCCESS)
}
