//! `bridgebounds predict`, `bridgebounds check` and `bridgebounds run`: the campaign
//! pipeline after ingest (see `bridgebounds::predict` and `bridgebounds::check`).
//!
//! `run CAMPAIGN_DIR [--out DIR]` chains ingest → predict → check and writes
//! `DIR/campaign.mcap`, `DIR/campaign.bounds.mcap`, `DIR/check.json`, `DIR/check.junit.xml`,
//! `DIR/report.html` (see `bridgebounds::report`) and, with the `viz` feature,
//! `DIR/campaign.rrd` for the Rerun viewer.
//! The default DIR is `./<campaign directory name>-out` in the current directory (never
//! inside the campaign directory, so the shipped recordings stay untouched). Progress lines
//! go to stderr; the check table to stdout; the exit code is the check's.

use anyhow::{bail, Result};
use bridgebounds::check::{check, CheckError, CheckOptions, CheckReport};
use bridgebounds::predict::{predict_as, PredictError};
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `bridgebounds predict`.
#[derive(Args, Debug)]
pub struct PredictArgs {
    /// Campaign MCAP file written by `ingest`.
    pub input: PathBuf,
    /// Output MCAP file: every input channel plus /bounds/<id>/<quantity>.
    #[arg(short, long, default_value = "campaign.bounds.mcap")]
    pub output: PathBuf,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
    /// Print nothing but errors.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Arguments of `bridgebounds check`.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// MCAP file written by `predict`.
    pub input: PathBuf,
    /// Print the report as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also write a JUnit XML report (one test case per sensor and run).
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    /// Also write the report as one self-contained HTML file (a plot per sensor and run).
    #[arg(long, value_name = "FILE")]
    pub html: Option<PathBuf>,
    /// Also write every plot of the report as a PNG file into DIR (created if missing):
    /// DIR/<run>_<sensor>.png.
    #[arg(long, value_name = "DIR")]
    pub png: Option<PathBuf>,
    /// Overwrite existing --junit, --html or --png files.
    #[arg(long)]
    pub force: bool,
    /// Noise part of the tolerance, in noise standard deviations (default: the
    /// Šidák-corrected 95 % quantile over the run's samples).
    #[arg(long, value_parser = super::args::non_negative)]
    pub noise_sigmas: Option<f64>,
    /// Minimum fraction of samples inside the envelope for a pass.
    #[arg(long, default_value_t = 0.99, value_parser = super::args::fraction)]
    pub min_inside: f64,
}

/// Arguments of `bridgebounds run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Campaign directory holding campaign.toml.
    pub campaign: PathBuf,
    /// Output directory (default: ./<campaign name>-out). Written as a fresh directory and
    /// swapped into place at the end.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing output directory (one holding only what `run` writes).
    #[arg(long)]
    pub force: bool,
    /// As for `check`.
    #[arg(long, value_parser = super::args::non_negative)]
    pub noise_sigmas: Option<f64>,
    #[arg(long, default_value_t = 0.99, value_parser = super::args::fraction)]
    pub min_inside: f64,
}

/// `e`'s message without a leading `path: `, for a message that names the path itself (so
/// it is said once).
fn after_path(path: &Path, e: &dyn std::fmt::Display) -> String {
    let text = e.to_string();
    let prefix = format!("{}: ", path.display());
    match text.strip_prefix(&prefix) {
        Some(rest) => rest.to_string(),
        None => text,
    }
}

fn predict_err(input: &Path, e: PredictError) -> anyhow::Error {
    if e.is_invalid_data() {
        anyhow::anyhow!(
            "{}: invalid data, the file cannot be trusted: {}",
            input.display(),
            after_path(input, &e)
        )
    } else {
        anyhow::Error::new(e)
    }
}

fn check_err(input: &Path, e: CheckError) -> anyhow::Error {
    if e.is_invalid_data() {
        anyhow::anyhow!(
            "{}: invalid data, no verdict (the file's CRCs or structure do not validate): {}",
            input.display(),
            after_path(input, &e)
        )
    } else {
        anyhow::Error::new(e)
    }
}

/// Runs predict; `shown` is the output path to name in messages.
/// Predicts `input` into `output`; `input_shown` and `shown` are the names the files go by
/// (`run` works in a temporary directory and names the final one).
fn do_predict(
    input: &Path,
    output: &Path,
    (input_shown, shown): (&Path, &Path),
    quiet: bool,
) -> Result<()> {
    let t0 = std::time::Instant::now();
    let progress = super::progress::Bars::stderr(quiet).timed();
    let r = predict_as(input, input_shown, output, &progress).map_err(|e| predict_err(input, e))?;
    drop(progress);
    if !quiet {
        for run in &r.runs {
            for n in &run.record.notes {
                eprintln!("predict: run {}: note: {n}", run.record.run_id);
            }
        }
        eprintln!(
            "predict: wrote {} ({}, {} runs, {:.1} s)",
            shown.display(),
            r.method,
            r.runs.len(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

fn write_reports(
    report: &CheckReport,
    json: Option<&Path>,
    junit: Option<&Path>,
    inputs: &[PathBuf],
    force: bool,
) -> Result<()> {
    if let Some(p) = json {
        let text = serde_json::to_string_pretty(&report.to_json())? + "\n";
        super::write_output(p, text.as_bytes(), inputs, force)?;
    }
    if let Some(p) = junit {
        super::write_output(p, report.to_junit().as_bytes(), inputs, force)?;
    }
    Ok(())
}

/// 0 every run passes, 1 a run failed, 2 no run failed but some could not be judged.
fn exit_of(report: &CheckReport) -> ExitCode {
    if report.passed() {
        ExitCode::SUCCESS
    } else if report.failed() {
        ExitCode::from(1)
    } else {
        ExitCode::from(2)
    }
}

/// Runs `bridgebounds predict`.
pub fn run_predict(a: PredictArgs) -> Result<ExitCode> {
    super::precheck(
        std::slice::from_ref(&a.output),
        std::slice::from_ref(&a.input),
        a.force,
    )?;
    do_predict(&a.input, &a.output, (&a.input, &a.output), a.quiet)?;
    Ok(ExitCode::SUCCESS)
}

/// Runs `bridgebounds check`.
pub fn run_check(a: CheckArgs) -> Result<ExitCode> {
    let opts = CheckOptions {
        noise_sigmas: a.noise_sigmas,
        min_inside: a.min_inside,
    };
    let inputs = [a.input.clone()];
    let outputs: Vec<PathBuf> = [&a.junit, &a.html].into_iter().flatten().cloned().collect();
    super::precheck(&outputs, &inputs, a.force)?;
    if let Some(d) = &a.png {
        if d.exists() && !d.is_dir() {
            bail!("--png {}: exists and is not a directory", d.display());
        }
    }
    let visual = Visual {
        html: a.html.as_deref(),
        html_shown: a.html.as_deref(),
        png: a.png.as_deref(),
        inputs: &inputs,
        force: a.force,
    };
    let report = match check(&a.input, &opts) {
        Ok(r) => r,
        Err(e @ CheckError::NotPredicted { .. }) if visual.wanted() => {
            // A file without bounds: the report shows the measured channels and says why
            // there is no verdict; the command still fails as `check` does.
            visual.write(&a.input, None, Some(e.to_string()))?;
            return Err(check_err(&a.input, e));
        }
        Err(e) => return Err(check_err(&a.input, e)),
    };
    if a.json {
        super::print_out(&(serde_json::to_string_pretty(&report.to_json())? + "\n"))?;
    } else {
        super::print_out(&report.table())?;
    }
    write_reports(&report, None, a.junit.as_deref(), &inputs, a.force)?;
    visual.write(&a.input, Some(&report), None)?;
    Ok(exit_of(&report))
}

/// The HTML report and PNG plots a command writes, if any.
struct Visual<'a> {
    html: Option<&'a Path>,
    /// How `html` is named in messages.
    html_shown: Option<&'a Path>,
    png: Option<&'a Path>,
    inputs: &'a [PathBuf],
    force: bool,
}

impl Visual<'_> {
    fn wanted(&self) -> bool {
        self.html.is_some() || self.png.is_some()
    }

    /// Reads the series of `input` and writes the HTML report and the PNG plots asked for;
    /// `report` is the check of `input`, `None` with `no_check` saying why there is none.
    fn write(
        &self,
        input: &Path,
        report: Option<&CheckReport>,
        no_check: Option<String>,
    ) -> Result<()> {
        if !self.wanted() {
            return Ok(());
        }
        let t0 = std::time::Instant::now();
        let reader = bridgebounds::store::CampaignReader::open(input)?;
        let mut data = bridgebounds::report::ReportData::from_reader(&reader, report, no_check)?;
        if let Some(r) = report {
            // The file as the check names it (`run`'s final directory, not its temporary one).
            data.source = r.file.display().to_string();
        }
        if let Some(p) = self.html {
            let html = bridgebounds::report::render_html(&data);
            super::write_output(p, html.as_bytes(), self.inputs, self.force)?;
            eprintln!(
                "report: wrote {} ({:.1} MiB, {:.2} s)",
                self.html_shown.unwrap_or(p).display(),
                html.len() as f64 / (1024.0 * 1024.0),
                t0.elapsed().as_secs_f64()
            );
        }
        if let Some(d) = self.png {
            let files = bridgebounds::report::png_files(&data);
            let paths: Vec<PathBuf> = files.iter().map(|(n, _)| d.join(n)).collect();
            std::fs::create_dir_all(d)
                .map_err(|e| anyhow::anyhow!("--png {}: cannot create it: {e}", d.display()))?;
            super::precheck(&paths, self.inputs, self.force)?;
            for (p, (_, bytes)) in paths.iter().zip(&files) {
                super::write_output(p, bytes, self.inputs, self.force)?;
            }
            eprintln!(
                "report: wrote {} PNG plots into {}",
                files.len(),
                d.display()
            );
        }
        Ok(())
    }
}

/// What `run` writes into its output directory (an existing directory holding anything else
/// is never replaced).
const RUN_OUTPUTS: [&str; 6] = [
    "campaign.mcap",
    "campaign.bounds.mcap",
    "check.json",
    "check.junit.xml",
    "report.html",
    "campaign.rrd",
];

/// The default output directory of `run` and `watch`: `./<campaign directory name>-out`.
pub fn default_out(campaign: &Path) -> PathBuf {
    let name = campaign
        .canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "bridgebounds".into());
    PathBuf::from(format!("{name}-out"))
}

/// Runs `bridgebounds run`: every output goes into a fresh directory beside the destination,
/// swapped into place at the end (see `bridgebounds::output::AtomicDir`). Messages name the
/// final paths, not the temporary directory.
pub fn run_run(a: RunArgs) -> Result<ExitCode> {
    if !a.campaign.is_dir() {
        bail!(
            "{}: expected a campaign directory holding campaign.toml",
            a.campaign.display()
        );
    }
    let out = a.out.clone().unwrap_or_else(|| default_out(&a.campaign));
    let dir = bridgebounds::output::AtomicDir::create(
        &out,
        std::slice::from_ref(&a.campaign),
        &RUN_OUTPUTS,
        a.force,
    )?;
    let tmp = dir.path().display().to_string();
    let shown = out.display().to_string();
    let code = run_stages(&a, dir.path(), &out)
        .map_err(|e| anyhow::anyhow!("{}", super::guard::render_chain(&e).replace(&tmp, &shown)))?;
    dir.commit()?;
    Ok(code)
}

fn run_stages(a: &RunArgs, work: &Path, out: &Path) -> Result<ExitCode> {
    let t0 = std::time::Instant::now();
    let mcap = work.join("campaign.mcap");
    let bounds = work.join("campaign.bounds.mcap");
    let shown = |name: &str| out.join(name).display().to_string();
    eprintln!(
        "[1/3] ingest {} → {}",
        a.campaign.display(),
        shown("campaign.mcap")
    );
    let progress = super::progress::Bars::stderr(false);
    let ing = bridgebounds::ingest::ingest(&a.campaign, &mcap, &progress)?;
    drop(progress);
    eprintln!(
        "      {} sensors, {} runs, {} samples, {} profile tracks ({:.1} s)",
        ing.sensors,
        ing.runs,
        ing.sensor_samples,
        ing.tracks,
        t0.elapsed().as_secs_f64()
    );
    eprintln!("[2/3] predict → {}", shown("campaign.bounds.mcap"));
    let bounds_shown = out.join("campaign.bounds.mcap");
    do_predict(
        &mcap,
        &bounds,
        (&out.join("campaign.mcap"), &bounds_shown),
        false,
    )?;
    let json = work.join("check.json");
    let junit = work.join("check.junit.xml");
    eprintln!(
        "[3/3] check → {}, {}, {}",
        shown("check.json"),
        shown("check.junit.xml"),
        shown("report.html")
    );
    let opts = CheckOptions {
        noise_sigmas: a.noise_sigmas,
        min_inside: a.min_inside,
    };
    let mut report = check(&bounds, &opts).map_err(|e| check_err(&bounds, e))?;
    // The report names the file as it will be once the directory is in place.
    report.file = bounds_shown.clone();
    super::print_out(&report.table())?;
    write_reports(&report, Some(&json), Some(&junit), &[bounds.clone()], false)?;
    let html = work.join("report.html");
    Visual {
        html: Some(&html),
        html_shown: Some(&out.join("report.html")),
        png: None,
        inputs: &[bounds.clone()],
        force: false,
    }
    .write(&bounds, Some(&report), None)?;
    #[cfg(feature = "viz")]
    {
        let rrd = work.join("campaign.rrd");
        eprintln!("[4/4] export → {}", shown("campaign.rrd"));
        let s = bridgebounds::export::export(
            &bounds,
            Some(&report),
            bridgebounds::export::Sink::File(rrd.clone()),
            500.0,
        )?;
        eprintln!(
            "      {} sensors, {} samples outside their bounds; open it with: rerun {}   (pip install rerun-sdk==0.36.3)",
            s.sensors,
            s.violations,
            shown("campaign.rrd")
        );
    }
    eprintln!(
        "done in {:.1} s: {}",
        t0.elapsed().as_secs_f64(),
        report.verdict.as_str().to_uppercase()
    );
    Ok(exit_of(&report))
}
