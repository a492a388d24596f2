//! The background writer of `watch`'s outputs: the five files that hold every run judged so
//! far, written while the watch goes on judging the next run.
//!
//! After a run's verdict (from the run alone), the watch hands a [`Job`] to the [`Writer`]:
//! the fresh output directory, the runs judged so far as ingested (in memory), the model
//! and their predictions. The writer's thread writes the campaign file, the campaign fit,
//! the bounds file and its check, `check.json`, `check.junit.xml` and `report.html` into
//! the directory and swaps it into place ([`AtomicDir::commit`]): the output directory
//! always holds one consistent set. Each job holds every run judged so far, so only the
//! newest one waiting matters: older ones are dropped unwritten (their directories
//! removed) — under a burst of runs the outputs skip straight to the newest set. The
//! verdict comes first: the writer works on a thread pool of its own, one thread at a lower
//! priority (nice 10 on Linux), so the campaign fit's parallel solves neither queue in the
//! pool the next run's prediction uses nor take the cores from it; the outputs take what
//! the prediction leaves. A job that
//! finishes, written, dropped or failed, gives a [`Done`]; the watch collects them between
//! looks and says so ([`super::Event::Written`]). Ending the watch waits for the job in
//! progress and the newest one waiting ([`Writer::finish`]), so a Ctrl-C leaves the outputs
//! of the last run judged; a second Ctrl-C ends the process, and the registered temporary
//! directories are removed.
//!
//! This module knows the campaign writer, the predictor's fit and write, the check and the
//! report; nothing of the folder being watched, runs' completeness or the manifest's
//! reading. It gives nothing to the caller directly: progress lines travel in [`Done`].

use crate::campaign::Campaign;
use crate::check::{check, CheckOptions, CheckReport, Verdict};
use crate::output::AtomicDir;
use crate::predict::{run_windows, Predictor, RunOutcome};
use crate::store::spill::SpilledSeries;
use crate::store::{CampaignReader, IngestedCampaign, InputFile, RunRecord};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What [`crate::ingest::read_campaign_parsed`] gives, without its borrows of the campaign
/// (the job owns the campaign; the borrows are made again in the writer's thread).
pub(super) struct Ingested {
    manifest_path: PathBuf,
    files: Vec<InputFile>,
    series: Vec<crate::campaign::SensorSeries>,
    spilled: Vec<SpilledSeries>,
    profile: crate::campaign::RoadProfile,
    profile_channel_metadata: Vec<BTreeMap<String, String>>,
    runs: Vec<RunRecord>,
    extra_metadata: Vec<(String, BTreeMap<String, String>)>,
}

impl Ingested {
    pub(super) fn from(d: IngestedCampaign<'_>) -> Ingested {
        Ingested {
            manifest_path: d.manifest_path,
            files: d.files,
            series: d.series,
            spilled: d.spilled,
            profile: d.profile,
            profile_channel_metadata: d.profile_channel_metadata,
            runs: d.runs,
            extra_metadata: d.extra_metadata,
        }
    }

    pub(super) fn borrowing(self, c: &Campaign) -> IngestedCampaign<'_> {
        IngestedCampaign {
            manifest: &c.manifest,
            manifest_text: &c.manifest_text,
            manifest_path: self.manifest_path,
            files: self.files,
            series: self.series,
            spilled: self.spilled,
            profile: self.profile,
            profile_channel_metadata: self.profile_channel_metadata,
            runs: self.runs,
            extra_metadata: self.extra_metadata,
        }
    }
}

/// The outputs wanted after a run's verdict: every run judged so far.
pub(super) struct Job {
    /// The fresh output directory (swapped into place when written).
    pub dir: AtomicDir,
    /// The campaign of the runs judged so far (its manifest lists them) and their ingest.
    pub campaign: Campaign,
    pub ingested: Ingested,
    pub predictor: Arc<Predictor>,
    /// Which set-up of the model `predictor` is (the watch's count of set-ups).
    pub setup: u64,
    /// The predictions of every run judged so far.
    pub outcomes: Vec<RunOutcome>,
    /// The run whose verdict asked for the job, its record and verdict as judged alone.
    pub run: String,
    pub alone: Option<RunRecord>,
    pub verdict: Option<Verdict>,
    pub check: CheckOptions,
    /// The output directory (the path the report names).
    pub out: PathBuf,
}

/// What became of a job.
pub(super) struct Done {
    pub run: String,
    /// The check of the outputs written; `None` when a newer job replaced this one before
    /// it was started; the error when they could not be written.
    pub written: Option<Result<CheckReport, String>>,
    /// The run predicted again, when its description among all the runs differs from the
    /// one it was judged alone by (with the set-up it was predicted with).
    pub again: Option<(u64, RunOutcome)>,
    /// Progress lines (`watch: …`).
    pub lines: Vec<String>,
}

/// The writer's thread and the jobs handed to it.
pub(super) struct Writer {
    to: Option<Sender<Job>>,
    from: Receiver<Done>,
    thread: Option<JoinHandle<()>>,
    /// Jobs handed over whose [`Done`] has not arrived.
    pending: usize,
}

impl Writer {
    pub(super) fn start() -> Writer {
        let (to, jobs) = channel::<Job>();
        let (done, from) = channel::<Done>();
        let thread = std::thread::Builder::new()
            .name("watch-writer".into())
            .spawn(move || serve(jobs, done))
            .ok();
        Writer {
            to: Some(to),
            from,
            thread,
            pending: 0,
        }
    }

    /// Hands a job over; done in this thread when the writer's thread could not be
    /// started or is gone.
    pub(super) fn send(&mut self, job: Job) -> Vec<Done> {
        let job = match (&self.thread, &self.to) {
            (Some(_), Some(to)) => match to.send(job) {
                Ok(()) => {
                    self.pending += 1;
                    return Vec::new();
                }
                Err(e) => e.0,
            },
            _ => job,
        };
        vec![write(job)]
    }

    /// The jobs finished since the last call (without waiting).
    pub(super) fn finished(&mut self) -> Vec<Done> {
        let got: Vec<Done> = self.from.try_iter().collect();
        self.pending = self.pending.saturating_sub(got.len());
        got
    }

    /// Waits until every job handed over is finished (none is writing): gives them.
    pub(super) fn settle(&mut self) -> Vec<Done> {
        let mut got = Vec::new();
        while self.pending > 0 {
            match self.from.recv_timeout(Duration::from_millis(200)) {
                Ok(d) => {
                    self.pending -= 1;
                    got.push(d);
                }
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    self.pending = 0;
                }
            }
        }
        got
    }

    /// Ends the writer: the job in progress and the newest one waiting are written first.
    pub(super) fn finish(&mut self) -> Vec<Done> {
        let got = self.settle();
        self.to = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        got
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        self.to = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Nice value of the writer's thread: below the watch's own, which judges the runs.
#[cfg(target_os = "linux")]
const NICE: libc::c_int = 10;

/// Lowers the priority of the calling thread (Linux: a thread's own nice value).
fn lower_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: gettid and setpriority on the calling thread only; failure leaves it as is.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, NICE);
    }
}

/// The writer's thread: the newest job waiting, one at a time, until the watch ends.
fn serve(jobs: Receiver<Job>, done: Sender<Done>) {
    lower_priority();
    // The campaign fit's parallel parts run here, not in the pool of the next prediction.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .thread_name(|_| "watch-writer-pool".into())
        .start_handler(|_| lower_priority())
        .build()
        .ok();
    while let Ok(mut job) = jobs.recv() {
        // Only the newest job matters: each holds every run judged so far.
        while let Ok(newer) = jobs.try_recv() {
            let dropped = Done {
                run: std::mem::replace(&mut job, newer).run,
                written: None,
                again: None,
                lines: Vec::new(),
            };
            if done.send(dropped).is_err() {
                return;
            }
        }
        let written = match &pool {
            Some(pool) => pool.install(|| write(job)),
            None => write(job),
        };
        if done.send(written).is_err() {
            return;
        }
    }
}

/// Writes a job's outputs and swaps them into place.
fn write(job: Job) -> Done {
    let t0 = Instant::now();
    let run = job.run.clone();
    let mut lines = Vec::new();
    let (written, again) = match outputs(job, &mut lines) {
        Ok((report, again)) => (Ok(report), again),
        Err(e) => (Err(e), None),
    };
    lines.push(format!(
        "watch: run {run}: outputs of the runs judged written in the background in {:.2} s",
        t0.elapsed().as_secs_f64()
    ));
    Done {
        run,
        written: Some(written),
        again,
        lines,
    }
}

/// The outputs of a job, committed; the check and the run predicted again, if it was.
fn outputs(
    job: Job,
    lines: &mut Vec<String>,
) -> Result<(CheckReport, Option<(u64, RunOutcome)>), String> {
    let Job {
        dir,
        campaign,
        ingested,
        predictor,
        setup,
        mut outcomes,
        run,
        alone,
        verdict,
        check: opts,
        out,
    } = job;
    let work = dir.path().to_path_buf();
    let named = |e: &dyn std::fmt::Display| {
        e.to_string()
            .replace(&work.display().to_string(), &out.display().to_string())
    };
    let t0 = Instant::now();
    let mcap = work.join("campaign.mcap");
    let data = ingested.borrowing(&campaign);
    crate::store::write_ingested(&mcap, &data, &crate::progress::Silent).map_err(|e| named(&e))?;
    drop(data);
    let (reader, _) = CampaignReader::open_verified(&mcap).map_err(|e| named(&e))?;
    let again = predict_again(&predictor, &reader, &run, alone.as_ref(), &mut outcomes)
        .map_err(|e| named(&e))?;
    order(&mut outcomes, &reader);
    let t1 = Instant::now();
    let silent = crate::progress::Silent;
    let report = finish(
        &predictor, &reader, &work, &out, &outcomes, &opts, None, &silent, lines,
    )
    .map_err(|e| named(&e))?;
    let now = report.runs.iter().find(|c| c.run == run).map(|c| c.verdict);
    if again.is_some() {
        lines.extend(disagreement(&run, verdict, now));
    }
    drop((reader, predictor));
    dir.commit().map_err(|e| e.to_string())?;
    lines.push(format!(
        "watch: run {run}: outputs of the {} runs judged: campaign file {:.2} s, then {:.2} s",
        report.runs.len(),
        (t1 - t0).as_secs_f64(),
        t1.elapsed().as_secs_f64()
    ));
    Ok((report, again.map(|o| (setup, o))))
}

/// Predicts `run` again when its record among all the runs differs from the one it was
/// judged alone by (as `outputs_of_all` does in the watch's own thread); keeps its outcome.
fn predict_again(
    p: &Predictor,
    reader: &CampaignReader,
    run: &str,
    alone: Option<&RunRecord>,
    outcomes: &mut Vec<RunOutcome>,
) -> Result<Option<RunOutcome>, super::WatchError> {
    let Some(rec) = reader.run(run) else {
        return Err(super::WatchError::Other(format!(
            "run \"{run}\" missing from the campaign file of the runs judged"
        )));
    };
    if alone == Some(rec) {
        return Ok(None);
    }
    let runs = std::slice::from_ref(rec);
    let series = reader.sensor_windows(&run_windows(runs))?;
    let profile = reader.road_profile()?;
    let Some(s) = series.into_iter().next() else {
        return Ok(None);
    };
    let o = p.run(rec, &profile, s, &crate::progress::Silent)?;
    outcomes.retain(|x| x.record.run_id != rec.id);
    outcomes.push(o.clone());
    Ok(Some(o))
}

/// The line saying that the check of the outputs of all the runs judged gives `run` another
/// verdict (`all`) than the run judged alone did (`alone`), or `None` when they agree.
pub(super) fn disagreement(
    run: &str,
    alone: Option<Verdict>,
    all: Option<Verdict>,
) -> Option<String> {
    (alone != all).then(|| {
        format!(
            "watch: run {run}: the check of the outputs gives {} where the run alone gave {} (check.json holds the former)",
            all.map_or("nothing", |v| v.as_str()),
            alone.map_or("nothing", |v| v.as_str())
        )
    })
}

/// Puts `outcomes` in the order of the runs of `reader` (the manifest's), without the runs
/// it does not hold.
pub(super) fn order(outcomes: &mut Vec<RunOutcome>, reader: &CampaignReader) {
    let order: Vec<&str> = reader.runs().iter().map(|r| r.id.as_str()).collect();
    outcomes.retain(|o| order.contains(&o.record.run_id.as_str()));
    outcomes.sort_by_key(|o| {
        order
            .iter()
            .position(|id| *id == o.record.run_id)
            .unwrap_or(usize::MAX)
    });
}

/// The campaign fit (two runs or more), the bounds file of every outcome with it and its
/// check (unless `report` is the check of one already written there and there is no fit),
/// then the reports, into `work`. Gives the check, naming the bounds file as it will be
/// once in place in `out`.
#[allow(clippy::too_many_arguments)]
pub(super) fn finish(
    p: &Predictor,
    reader: &CampaignReader,
    work: &Path,
    out: &Path,
    outcomes: &[RunOutcome],
    opts: &CheckOptions,
    report: Option<CheckReport>,
    progress: &dyn crate::progress::Progress,
    lines: &mut Vec<String>,
) -> Result<CheckReport, super::WatchError> {
    let bounds = work.join("campaign.bounds.mcap");
    let t0 = Instant::now();
    let fit = match outcomes.len() >= 2 {
        true => p.campaign_fit(outcomes, progress)?,
        false => None,
    };
    let t1 = Instant::now();
    let mut report = match (report, &fit) {
        (Some(r), None) => r,
        _ => {
            p.write(reader, &bounds, outcomes, fit.as_ref())?;
            check(&bounds, opts)?
        }
    };
    let t2 = Instant::now();
    report.file = out.join("campaign.bounds.mcap");
    write_reports(&report, &bounds, work)?;
    lines.push(format!(
        "watch: outputs of {} runs: campaign fit {:.2} s, bounds file and check {:.2} s, reports {:.2} s",
        outcomes.len(),
        (t1 - t0).as_secs_f64(),
        (t2 - t1).as_secs_f64(),
        t2.elapsed().as_secs_f64()
    ));
    Ok(report)
}

/// `check.json`, `check.junit.xml` and `report.html` of the check of `bounds`, into `work`.
fn write_reports(
    report: &CheckReport,
    bounds: &Path,
    work: &Path,
) -> Result<(), super::WatchError> {
    let inputs = [bounds.to_path_buf()];
    let json = serde_json::to_string_pretty(&report.to_json())
        .map_err(|e| super::WatchError::Other(e.to_string()))?
        + "\n";
    crate::output::write_file(&work.join("check.json"), json.as_bytes(), &inputs, false)?;
    crate::output::write_file(
        &work.join("check.junit.xml"),
        report.to_junit().as_bytes(),
        &inputs,
        false,
    )?;
    let (bounds_reader, _) = CampaignReader::open_verified(bounds)?;
    let data = crate::report::ReportData::from_reader(&bounds_reader, Some(report), None)?;
    let html = crate::report::render_html(&data);
    crate::output::write_file(&work.join("report.html"), html.as_bytes(), &inputs, false)?;
    Ok(())
}
