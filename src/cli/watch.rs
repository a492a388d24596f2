//! `bridgebounds watch CAMPAIGN_DIR [--out DIR] [--connect URL | --spawn | --rrd FILE]`:
//! judge each run on site as soon as its files are complete (see `bridgebounds::watch`).
//!
//! Standard output gets one verdict line per run, the moment it is known; standard error
//! the rest (how the folder is watched, runs still waiting after the timeout, invalid
//! manifest edits, the viewer's link, the outputs written). Ctrl-C ends the watch after the
//! step in progress, with the outputs as last written (consistent: one directory swapped
//! into place per run); a second Ctrl-C ends it at once. The exit code is that of `run` for
//! the runs judged: 0 all pass (or none judged), 1 a run failed, 2 a run cannot be judged.
//! This file maps arguments and events to the library and the terminal; no logic of its own.

use anyhow::{bail, Result};
use bridgebounds::check::{CheckOptions, Verdict};
use bridgebounds::watch::{watch, Event, WatchOptions, WatchSummary};
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// Arguments of `bridgebounds watch`.
#[derive(Args, Debug)]
pub struct WatchArgs {
    /// Campaign directory holding campaign.toml (its raw files may not exist yet).
    pub campaign: PathBuf,
    /// Output directory (default: ./<campaign name>-out), rewritten after each run.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an existing output directory (one holding only what `watch` writes).
    #[arg(long)]
    pub force: bool,
    /// Stream to a running Rerun viewer (default rerun+http://127.0.0.1:9876/proxy).
    #[cfg(feature = "viz")]
    #[arg(long, num_args = 0..=1, default_missing_value = "rerun+http://127.0.0.1:9876/proxy", conflicts_with_all = ["spawn", "rrd"])]
    pub connect: Option<String>,
    /// Start a Rerun viewer and stream to it.
    #[cfg(feature = "viz")]
    #[arg(long, conflicts_with = "rrd")]
    pub spawn: bool,
    /// Stream into a Rerun recording file (renamed into place when the watch ends).
    #[cfg(feature = "viz")]
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    /// A run's own file is complete when it has not changed for this many milliseconds.
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(10..=600_000))]
    pub settle_ms: u64,
    /// Poll the folder every this many milliseconds instead of using file-system
    /// notifications (for network shares and other file systems without events).
    #[arg(long, value_parser = clap::value_parser!(u64).range(10..=60_000))]
    pub poll_ms: Option<u64>,
    /// Say so when a started run has not completed this many seconds after its files last
    /// changed.
    #[arg(long, default_value_t = 120, value_parser = clap::value_parser!(u64).range(1..=86_400))]
    pub timeout_s: u64,
    /// End when every run of the manifest is judged (else run until Ctrl-C).
    #[arg(long)]
    pub until_complete: bool,
    /// Print the stages' progress lines too.
    #[arg(short, long)]
    pub verbose: bool,
    /// As for `check`.
    #[arg(long, value_parser = super::args::non_negative)]
    pub noise_sigmas: Option<f64>,
    #[arg(long, default_value_t = 0.99, value_parser = super::args::fraction)]
    pub min_inside: f64,
}

/// Runs `bridgebounds watch`.
pub fn run(a: WatchArgs) -> Result<ExitCode> {
    if !a
        .campaign
        .join(bridgebounds::campaign::MANIFEST_FILE)
        .is_file()
    {
        bail!(
            "{}: expected a campaign directory holding campaign.toml",
            a.campaign.display()
        );
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| super::pipeline::default_out(&a.campaign));
    let mut viewer = Viewer::open(&a, &out)?;
    let opts = WatchOptions {
        settle: Duration::from_millis(a.settle_ms),
        poll: a.poll_ms.map(Duration::from_millis),
        timeout: Duration::from_secs(a.timeout_s),
        check: CheckOptions {
            noise_sigmas: a.noise_sigmas,
            min_inside: a.min_inside,
        },
        force: a.force,
        until_complete: a.until_complete,
        live: viewer.wanted(),
    };
    bridgebounds::output::stop_on_signal();
    let t0 = std::time::Instant::now();
    let verbose = a.verbose;
    let summary = watch(&a.campaign, &out, &opts, &mut |e: Event<'_>| {
        show(&e, &out, verbose, &mut viewer)
    })?;
    viewer.finish();
    let waiting = match summary.waiting.len() {
        0 => String::new(),
        _ => format!("; not judged: {}", summary.waiting.join(", ")),
    };
    eprintln!(
        "watch: {} after {:.0} s: {} run(s) judged{waiting}; outputs in {}",
        if summary.stopped { "stopped" } else { "done" },
        t0.elapsed().as_secs_f64(),
        summary.judged.len(),
        out.display()
    );
    Ok(exit_of(&summary))
}

fn exit_of(s: &WatchSummary) -> ExitCode {
    if s.judged.iter().any(|(_, v)| *v == Verdict::Fail) {
        ExitCode::from(1)
    } else if s.judged.iter().any(|(_, v)| *v != Verdict::Pass) {
        ExitCode::from(2)
    } else {
        ExitCode::SUCCESS
    }
}

/// Prints an event (verdicts on stdout, the rest on stderr) and streams it to the viewer.
fn show(e: &Event<'_>, out: &Path, verbose: bool, viewer: &mut Viewer) {
    match e {
        Event::Started { mode, runs, setup } => eprintln!(
            "watch: {} runs in the manifest{}; model set up in {:.1} s; watching with {mode}; outputs in {}; Ctrl-C ends",
            runs.len(),
            match runs.is_empty() {
                true => String::new(),
                false => format!(" ({})", runs.join(", ")),
            },
            setup.as_secs_f64(),
            out.display()
        ),
        Event::Measured { run, series } => viewer.measured(run, series),
        Event::Verdict {
            check,
            latency,
            since,
        } => {
            let why = if check.reasons.is_empty() {
                String::new()
            } else {
                format!(": {}", check.reasons.join("; "))
            };
            // A closed stdout does not stop the watch (nor its outputs).
            let _ = super::print_out(&format!(
                "run {}: {}{why} ({:.1} s {since})\n",
                check.run,
                check.verdict.as_str().to_uppercase(),
                latency.as_secs_f64()
            ));
        }
        Event::Written {
            report,
            bounds,
            run,
        } => {
            eprintln!(
                "watch: {} holds {} run(s), overall {}",
                out.display(),
                report.runs.len(),
                report.verdict.as_str().to_uppercase()
            );
            viewer.judged(bounds, report, run);
        }
        Event::NotWritten { run, message } => eprintln!(
            "watch: the outputs after run {run} could not be written: {message} (the output directory keeps the last set written)"
        ),
        Event::Progress(line) if verbose => eprintln!("  {line}"),
        Event::Progress(_) => {}
        Event::Warning(line) => eprintln!("{line}"),
        Event::Stalled { run, why } => eprintln!("watch: run {run} not judged yet: {why}"),
        Event::Failed { run, message } => eprintln!(
            "watch: run {run} cannot be judged: {message} (tried again when its files change)"
        ),
        Event::ManifestReloaded { added } if added.is_empty() => {
            eprintln!("watch: manifest re-read (no new runs)")
        }
        Event::ManifestReloaded { added } => {
            eprintln!("watch: manifest re-read: new runs {}", added.join(", "))
        }
        Event::ManifestInvalid { message } => eprintln!("watch: manifest: {message}"),
        Event::Detected { runs, message } => {
            eprintln!("watch: {message}: new runs {}", runs.join(", "))
        }
    }
}

/// The viewer stream, when one was asked for (the `viz` feature).
struct Viewer {
    #[cfg(feature = "viz")]
    live: Option<bridgebounds::export::Live>,
    #[cfg(feature = "viz")]
    what: String,
    /// The stream goes to a file.
    #[cfg(feature = "viz")]
    file: bool,
}

#[cfg(feature = "viz")]
impl Viewer {
    fn open(a: &WatchArgs, out: &Path) -> Result<Viewer> {
        use bridgebounds::export::{Live, Sink};
        let (sink, what) = match (&a.rrd, &a.connect, a.spawn) {
            (Some(p), _, _) => {
                if let (Ok(o), Some(parent)) = (out.canonicalize(), p.parent()) {
                    let parent = if parent.as_os_str().is_empty() {
                        Path::new(".")
                    } else {
                        parent
                    };
                    if parent.canonicalize().is_ok_and(|d| d.starts_with(&o)) {
                        bail!(
                            "--rrd {}: inside the output directory {}, which is replaced after each run; write it elsewhere",
                            p.display(),
                            out.display()
                        );
                    }
                }
                super::precheck(
                    std::slice::from_ref(p),
                    std::slice::from_ref(&a.campaign),
                    a.force,
                )?;
                (Sink::File(p.clone()), p.display().to_string())
            }
            (None, Some(url), _) => (Sink::Connect(url.clone()), url.clone()),
            (None, None, true) => (Sink::Spawn, "the spawned viewer".to_string()),
            _ => {
                return Ok(Viewer {
                    live: None,
                    what: String::new(),
                    file: false,
                })
            }
        };
        let file = matches!(sink, Sink::File(_));
        let id = format!("watch {}", a.campaign.display());
        let live = Live::open(sink, &id, 500.0)?;
        eprintln!("watch: streaming to {what}");
        Ok(Viewer {
            live: Some(live),
            what,
            file,
        })
    }

    fn wanted(&self) -> bool {
        self.live.is_some()
    }

    /// Checks the link first; a lost viewer is said once, its return too.
    fn linked(&mut self) -> Option<&mut bridgebounds::export::Live> {
        use bridgebounds::export::Link;
        let live = self.live.as_mut()?;
        match live.link() {
            Link::Up => Some(live),
            Link::Lost => {
                eprintln!(
                    "watch: the stream to {} was lost (the viewer stopped answering); judging and writing the outputs go on, and the stream reconnects when the viewer answers again",
                    self.what
                );
                None
            }
            Link::Back => {
                eprintln!(
                    "watch: the viewer at {} answers again: stream reconnected, the runs judged so far sent again",
                    self.what
                );
                Some(live)
            }
            Link::Away => None,
        }
    }

    fn measured(&mut self, run: &str, series: &[bridgebounds::campaign::SensorSeries]) {
        if let Some(live) = self.linked() {
            if let Err(e) = live.measured(run, series) {
                eprintln!("watch: viewer: {e}");
            }
        }
    }

    fn judged(&mut self, bounds: &Path, report: &bridgebounds::check::CheckReport, run: &str) {
        if let Some(live) = self.linked() {
            if let Err(e) = live.judged(bounds, report, run) {
                eprintln!("watch: viewer: {e}");
            }
        }
    }

    fn finish(&mut self) {
        if let Some(live) = self.live.take() {
            if let Err(e) = live.finish() {
                eprintln!("watch: viewer: {e}");
            } else if self.file {
                eprintln!("watch: wrote {}", self.what);
            }
        }
    }
}

#[cfg(not(feature = "viz"))]
impl Viewer {
    fn open(_: &WatchArgs, _: &Path) -> Result<Viewer> {
        Ok(Viewer {})
    }
    fn wanted(&self) -> bool {
        false
    }
    fn measured(&mut self, _: &str, _: &[bridgebounds::campaign::SensorSeries]) {}
    fn judged(&mut self, _: &Path, _: &bridgebounds::check::CheckReport, _: &str) {}
    fn finish(&mut self) {}
}
