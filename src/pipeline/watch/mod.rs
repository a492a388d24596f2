//! `watch`: judge each run of a campaign on site, seconds after it is recorded.
//!
//! [`watch`] watches the campaign directory ([`folder`]: file-system notifications, polling
//! as the fallback) and, for every run of the manifest whose files are complete, ingests
//! it alone from what was read of its files ([`sources`]: every raw file read once as it
//! grows, by [`growing`]; a record as read at this look, however fast it grows, attached
//! as the excerpt of the run's window, so a run costs its window, not the record), predicts
//! it with the model set up once ([`Predictor`], the code path of `predict`, so the verdict
//! is the one `run` gives) and checks it: the verdict costs the run, not the runs judged
//! before it. Then the outputs of the runs judged so far (the campaign's MCAP files,
//! `check.json`, `check.junit.xml`, `report.html`: each holds every run, so they are
//! written whole, the predictions kept) are rewritten as one directory swapped into place
//! ([`crate::output::AtomicDir`]), from the second run on by a writer thread ([`writer`])
//! while the next run is judged: at any moment the directory holds a consistent set of the
//! runs judged, the newest one written. Crossings found in a growing record by its `[record.detect]` are found by
//! a detector kept between looks ([`detection`]).
//!
//! **Complete** means: every file of the run exists and ends with a complete line (text
//! formats); a run's own file has not changed for the settle time; the data reach past the
//! crossing (the last axle leaves the bridge at the recorded speed, from the recorded entry
//! time or the approach, plus 1 s for the post-crossing baseline), so a file that stopped
//! half-way through the crossing is never judged. A run cut from a continuous `[[record]]`
//! (one file growing by appends all day) is complete when the record's data, as read at
//! this look, reach the end of its window: every run of a record is looked at with the same
//! snapshot, so the runs of a record are judged in manifest order. A run whose files have not completed within the timeout of their last
//! change is reported with the reason, and still judged if they complete later.
//!
//! The manifest is re-read when it changes: a valid edit (new runs) is taken, an invalid
//! one reported and the last valid manifest kept; an edit of the set-up (sensors, models,
//! intervals, options) rebuilds the model and judges the runs again.
//!
//! This module knows the manifest, the ingest, predict and check stages and the output
//! rule. It prints nothing (everything goes to the caller as an [`Event`]) and knows
//! nothing of Rerun: the caller streams what it is given.

mod detection;
pub mod folder;
pub mod growing;
mod sources;
mod tables;
mod writer;

pub use folder::{Folder, Seen};

use crate::campaign::{Campaign, CampaignError, Manifest, RawFormat, Record, Run, SensorSeries};
use crate::check::{check, CheckOptions, CheckReport, RunCheck, Verdict};
use crate::ingest::runs::{detected_run_tables, Finality};
use crate::ingest::Parsed;
use crate::predict::{run_windows, Predictor, RunOutcome};
use crate::store::{CampaignReader, RunRecord};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

/// What `watch` writes into its output directory.
pub const OUTPUTS: [&str; 5] = [
    "campaign.mcap",
    "campaign.bounds.mcap",
    "check.json",
    "check.junit.xml",
    "report.html",
];

/// The scratch directory, inside the fresh output directory, where a run is judged alone
/// (removed before the directory is swapped into place).
const ALONE: &str = ".run-alone";

/// Time after the last axle leaves the bridge that a run's record must reach (predict's
/// post-crossing baseline window starts 1 s after).
const POST_CROSSING_NS: u64 = 1_000_000_000;

/// Errors that end the watch (setting it up); errors of one run are [`Event::Failed`].
#[derive(Debug, thiserror::Error)]
pub enum WatchError {
    #[error(transparent)]
    Campaign(#[from] CampaignError),
    #[error(transparent)]
    Ingest(#[from] crate::ingest::IngestError),
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
    #[error(transparent)]
    Predict(#[from] crate::predict::PredictError),
    #[error(transparent)]
    Check(#[from] crate::check::CheckError),
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    #[error("{0}")]
    Other(String),
}

/// How the watch decides and what it writes.
#[derive(Clone, Debug)]
pub struct WatchOptions {
    /// A run's own file is complete when it has not changed for this long.
    pub settle: Duration,
    /// Poll every this long instead of using file-system notifications.
    pub poll: Option<Duration>,
    /// A started run whose files have not completed this long after their last change is
    /// reported (once, until they change again).
    pub timeout: Duration,
    pub check: CheckOptions,
    /// Replace an existing output directory (one holding only what `watch` writes).
    pub force: bool,
    /// End when every run of the manifest is judged (else only on a stop request).
    pub until_complete: bool,
    /// Read the samples of runs being recorded as they arrive ([`Event::Measured`]).
    pub live: bool,
}

impl Default for WatchOptions {
    fn default() -> Self {
        WatchOptions {
            settle: Duration::from_secs(2),
            poll: None,
            timeout: Duration::from_secs(120),
            check: CheckOptions::default(),
            force: false,
            until_complete: false,
            live: false,
        }
    }
}

/// What the watch tells its caller.
pub enum Event<'a> {
    /// Watching started: how the folder is watched, the manifest's runs, and how long the
    /// model's set-up took.
    Started {
        mode: &'a str,
        runs: &'a [String],
        setup: Duration,
    },
    /// New samples of a run being recorded (only those not given before).
    Measured {
        run: &'a str,
        series: &'a [SensorSeries],
    },
    /// A run's verdict, `latency` after `since` (what completed it: the last write of its
    /// files, its window's data read, its crossing detected).
    Verdict {
        check: &'a RunCheck,
        latency: Duration,
        since: &'static str,
    },
    /// The output directory now holds the runs judged so far (written after `run`'s
    /// verdict, in the background); `bounds` is the final path of the bounds file (to stream
    /// from), `report` its check.
    Written {
        report: &'a CheckReport,
        bounds: &'a Path,
        run: &'a str,
    },
    /// The outputs wanted after `run`'s verdict could not be written (the output directory
    /// keeps the last set written); those of the next run are tried anew.
    NotWritten { run: &'a str, message: &'a str },
    /// A progress line of the stages.
    Progress(&'a str),
    /// Something the engineer must know (a record that cannot be read on, crossings that
    /// changed after they were taken), said once.
    Warning(&'a str),
    /// A started run whose files have not completed within the timeout, and why.
    Stalled { run: &'a str, why: &'a str },
    /// A run whose complete files cannot be judged (an error in them); tried again when
    /// they change.
    Failed { run: &'a str, message: &'a str },
    /// The manifest changed and was taken; `added` are its new runs.
    ManifestReloaded { added: &'a [String] },
    /// The manifest was edited into an invalid state; the last valid one is kept.
    ManifestInvalid { message: &'a str },
    /// Crossings detected in a growing record (`[record.detect]`) became runs.
    Detected {
        runs: &'a [String],
        message: &'a str,
    },
}

/// How the watch ended.
#[derive(Debug, Default)]
pub struct WatchSummary {
    /// (run, verdict) in the order judged.
    pub judged: Vec<(String, Verdict)>,
    /// The check of the outputs as last written.
    pub report: Option<CheckReport>,
    /// True when it ended on a stop request (Ctrl-C).
    pub stopped: bool,
    /// Runs of the manifest not judged when it ended (started or not), in manifest order.
    pub waiting: Vec<String>,
}

/// Per run: what is known between looks.
#[derive(Default)]
struct RunState {
    /// The files' signature at the last attempt that did not judge the run.
    tried: Option<Signature>,
    /// The signature when the live samples were last read.
    live: Option<Signature>,
    live_at: Option<Instant>,
    /// Per sensor slot: time of the last sample given live.
    sent: Vec<u64>,
    /// Reported as stalled (until its files change).
    stalled: bool,
    /// Why it was not judged at the last look.
    why: String,
    /// When it was detected (a crossing of a `[record.detect]` record).
    detected: Option<Instant>,
}

type Signature = Vec<Option<(u64, Option<SystemTime>)>>;

/// A record whose runs are detected: the crossings taken (its files are read as they grow
/// in [`sources::Sources`]) and the detector, fed what each look added.
#[derive(Default)]
struct RecordWatch {
    /// The files' signature and the rule at the last detection.
    seen: Option<(Signature, Finality)>,
    detection: Option<detection::RecordDetection>,
    /// Crossings taken as runs (the first ones the detector gives), each with the rule it
    /// was taken under, and their tables.
    taken: Vec<(crate::ingest::runs::Detection, Finality)>,
    tables: String,
    /// Whether a detection that no longer gives the crossings taken was said.
    changed_said: bool,
    /// The error the record's files gave at the last look, said once.
    error: Option<String>,
    /// Samples of the record given live, per slot: time of the last one.
    sent: BTreeMap<usize, u64>,
}

impl RecordWatch {
    /// Says once that the record's files cannot be read on (`e`), unless one is empty.
    fn cannot_read_on(
        &mut self,
        rec: &Record,
        e: &dyn std::fmt::Display,
        empty: bool,
        on: &mut dyn FnMut(Event<'_>),
    ) {
        let msg = format!(
            "watch: record {}: {e}; its crossings after that line wait until the file is corrected (read again when it changes)",
            rec.id
        );
        if self.error.as_deref() != Some(msg.as_str()) && !empty {
            on(Event::Warning(&msg));
            self.error = Some(msg);
        }
    }

    /// Says once when the detection no longer gives a crossing already taken, and why it
    /// may have changed.
    fn say_changed(
        &mut self,
        rec: &Record,
        found: &[crate::ingest::runs::Detection],
        offset: crate::campaign::time::UtcOffset,
        timeout: Duration,
        on: &mut dyn FnMut(Event<'_>),
    ) {
        let changed = self.taken.iter().zip(found).position(|(a, b)| a.0 != *b);
        let (Some(k), false) = (changed, self.changed_said) else {
            return;
        };
        self.changed_said = true;
        let at = |ns| crate::campaign::time::format_ns(ns, offset);
        let why = match self.taken[k].1 {
            Finality::Finished => format!(
                "it was taken when the record had not changed for --timeout-s ({} s), as if the day had ended, and the logger went on",
                timeout.as_secs()
            ),
            Finality::Growing => "a file rewritten with other data, lines not in time order, or the detection or the sensors edited in the manifest".into(),
        };
        on(Event::Warning(&format!(
            "watch: record {}: crossing {} was taken as a run from {} to {}, and is now detected from {} to {} ({why}); the run judged stands, and `run` on the finished folder cuts it as now",
            rec.id,
            k + 1,
            at(self.taken[k].0.from_ns),
            at(self.taken[k].0.to_ns),
            at(found[k].from_ns),
            at(found[k].to_ns),
        )));
    }

    /// Takes the crossings after those taken as runs (their tables kept); gives a line
    /// saying which, when there are.
    fn take_new(
        &mut self,
        m: &Manifest,
        rec: &Record,
        found: Vec<crate::ingest::runs::Detection>,
        finality: Finality,
    ) -> Option<String> {
        let new: Vec<_> = found
            .into_iter()
            // The detector's list only grows at its end: the crossings after those taken
            // (by count, not by time: with a merge gap shorter than the pre- and
            // post-trigger times, `run` gives windows that overlap).
            .skip(self.taken.len())
            .collect();
        let last = new.last()?;
        let tables = detected_run_tables(m, rec, &new, self.taken.len() + 1);
        let offset = m.utc_offset();
        let what = format!(
            "record {}: {} crossing(s) detected, the last from {} to {}",
            rec.id,
            new.len(),
            crate::campaign::time::format_ns(new[0].from_ns, offset),
            crate::campaign::time::format_ns(last.to_ns, offset)
        );
        self.taken.extend(new.iter().map(|x| (*x, finality)));
        self.tables.push_str(&tables);
        Some(what)
    }
}

fn signature(files: &[Option<Seen>]) -> Signature {
    files
        .iter()
        .map(|s| s.map(|s| (s.len, s.modified)))
        .collect()
}

/// Why a run is not judged at this look.
enum NotYet {
    /// Waiting for more data.
    Waiting(String),
    /// Its files are complete but cannot be judged.
    Failed(String),
}

struct Watch<'o> {
    dir: PathBuf,
    manifest_path: PathBuf,
    out: PathBuf,
    opts: &'o WatchOptions,
    folder: Folder,
    /// The last valid manifest and its text, as on disk.
    base: Manifest,
    base_text: String,
    /// The manifest the watch judges by: the one on disk plus the runs detected so far in
    /// its records (their `[[run]]` tables appended to its text).
    manifest: Manifest,
    text: String,
    /// Records whose runs are detected (`[record.detect]`), by id.
    records: BTreeMap<String, RecordWatch>,
    /// Every raw file read so far, as it grows: runs are ingested from these snapshots.
    sources: sources::Sources,
    manifest_seen: Option<Seen>,
    /// The text of the last invalid edit reported.
    rejected: Option<String>,
    runs: BTreeMap<String, RunState>,
    /// Runs judged, in the order judged, with their verdicts.
    judged: Vec<(String, Verdict)>,
    /// Their predictions, in manifest order.
    outcomes: Vec<RunOutcome>,
    /// The model set-up and the manifest part and models it was built from (shared with
    /// the writer's thread while it writes).
    predictor: Option<(Vec<u8>, Arc<Predictor>)>,
    /// How many times the model was set up (a prediction made with an older set-up is not
    /// kept).
    setups: u64,
    /// The writer of the outputs of all the runs judged, and what it finished that was not
    /// said yet.
    writer: writer::Writer,
    done: Vec<writer::Done>,
    /// Runs whose outputs were skipped for a newer set (said written with the next one).
    skipped: Vec<String>,
    written: bool,
    report: Option<CheckReport>,
}

/// Watches the campaign directory `campaign` and judges its runs into `out` (see the
/// module docs) until every run is judged (with `until_complete`) or a stop is requested
/// ([`crate::output::stop_requested`]).
pub fn watch(
    campaign: &Path,
    out: &Path,
    opts: &WatchOptions,
    on: &mut dyn FnMut(Event<'_>),
) -> Result<WatchSummary, WatchError> {
    let manifest_path = campaign.join(crate::campaign::MANIFEST_FILE);
    let shown = manifest_path.display().to_string();
    let text = crate::input::read_text(&manifest_path).map_err(|source| CampaignError::Io {
        path: shown.clone(),
        source,
    })?;
    let manifest = Manifest::from_toml_str(&text, &shown)?;
    // The output rule before any work: an existing directory needs force and must hold
    // only what watch writes.
    drop(crate::output::AtomicDir::create(
        out,
        &[campaign.to_path_buf()],
        &OUTPUTS,
        opts.force,
    )?);
    // The model is set up now, before the first crossing, and reused.
    let t0 = Instant::now();
    let predictor = set_up_from_disk(campaign, &shown, &manifest, &text)?;
    let setup = t0.elapsed();
    let mut w = Watch {
        dir: campaign.to_path_buf(),
        manifest_path,
        out: out.to_path_buf(),
        opts,
        folder: Folder::new(campaign, opts.poll),
        base: manifest.clone(),
        base_text: text.clone(),
        manifest,
        text,
        records: BTreeMap::new(),
        sources: sources::Sources::new(campaign.to_path_buf()),
        manifest_seen: None,
        rejected: None,
        runs: BTreeMap::new(),
        judged: Vec::new(),
        outcomes: Vec::new(),
        predictor: Some((predictor.0, Arc::new(predictor.1))),
        setups: 1,
        writer: writer::Writer::start(),
        done: Vec::new(),
        skipped: Vec::new(),
        written: false,
        report: None,
    };
    w.manifest_seen = w.folder.look(&w.manifest_path);
    let ids = w.run_ids();
    on(Event::Started {
        mode: &w.folder.mode,
        runs: &ids,
        setup,
    });
    let tick = (opts.settle / 4).clamp(Duration::from_millis(20), Duration::from_millis(250));
    let mut stopped = false;
    loop {
        w.say_written(on);
        if crate::output::stop_requested() {
            stopped = true;
            break;
        }
        w.reload_manifest(on);
        w.detect_runs(on, false);
        w.step(on);
        if opts.until_complete && w.complete(on) {
            break;
        }
        w.folder.wait(tick);
    }
    // The outputs of the last run judged are written before the watch ends.
    let last = w.writer.finish();
    w.done.extend(last);
    w.say_written(on);
    let waiting = w.not_judged();
    Ok(WatchSummary {
        judged: w.judged,
        report: w.report,
        stopped,
        waiting,
    })
}

impl Watch<'_> {
    fn run_ids(&self) -> Vec<String> {
        self.manifest.runs.iter().map(|r| r.id.clone()).collect()
    }

    /// True for a run found in a record by its `[record.detect]`.
    fn is_detected(&self, run: &Run) -> bool {
        self.base
            .records
            .iter()
            .any(|r| r.detect.is_some() && run.record.as_ref() == Some(&r.id))
            && self.base.run(&run.id).is_none()
    }

    /// The manifest's runs not judged yet, in its order.
    fn not_judged(&self) -> Vec<String> {
        let runs = self.manifest.runs.iter();
        runs.filter(|r| !self.is_judged(&r.id))
            .map(|r| r.id.clone())
            .collect()
    }

    fn is_judged(&self, id: &str) -> bool {
        self.judged.iter().any(|(j, _)| j == id)
    }

    fn all_judged(&self) -> bool {
        self.manifest.runs.iter().all(|r| self.is_judged(&r.id))
    }

    /// Every run judged and, for records that detect their runs, the record's files
    /// settled and no crossing left in them (taken as finished records).
    fn complete(&mut self, on: &mut dyn FnMut(Event<'_>)) -> bool {
        if !self.all_judged() {
            return false;
        }
        let settle = self.opts.settle;
        let settled = self
            .base
            .records
            .iter()
            .filter(|r| r.detect.is_some())
            .flat_map(|r| r.files.iter())
            .all(|f| {
                self.folder
                    .look(&self.dir.join(&f.path))
                    .is_some_and(|s| s.settled(settle))
            });
        settled && !self.detect_runs(on, true) && self.all_judged()
    }

    /// Takes a changed manifest when it is valid; reports an invalid one once.
    fn reload_manifest(&mut self, on: &mut dyn FnMut(Event<'_>)) {
        let seen = self.folder.look(&self.manifest_path);
        if seen == self.manifest_seen {
            return;
        }
        self.manifest_seen = seen;
        let shown = self.manifest_path.display().to_string();
        let text = match crate::input::read_text(&self.manifest_path) {
            Ok(t) => t,
            Err(e) => {
                let msg =
                    format!("{shown}: cannot read: {e}; watching with the last valid manifest");
                if self.rejected.as_deref() != Some(msg.as_str()) {
                    on(Event::ManifestInvalid { message: &msg });
                    self.rejected = Some(msg);
                }
                return;
            }
        };
        if text == self.base_text || self.rejected.as_deref() == Some(text.as_str()) {
            return;
        }
        // An empty manifest is one being written again (truncated, then written by an
        // editor or a copy): looked at again when it changes, not reported.
        if text.trim().is_empty() {
            return;
        }
        match Manifest::from_toml_str(&text, &shown) {
            Ok(m) => {
                let added: Vec<String> = m
                    .runs
                    .iter()
                    .filter(|r| self.manifest.run(&r.id).is_none())
                    .map(|r| r.id.clone())
                    .collect();
                self.base = m;
                self.base_text = text;
                self.rejected = None;
                self.rebuild(on);
                on(Event::ManifestReloaded { added: &added });
            }
            Err(e) => {
                let msg = format!("{e}; watching with the last valid manifest");
                on(Event::ManifestInvalid { message: &msg });
                self.rejected = Some(text);
            }
        }
    }

    /// The manifest judged by: the one on disk with the `[[run]]` tables of the crossings
    /// detected so far appended. Gives the runs it adds; an invalid result (a detected id
    /// that a listed run has too) is reported and the last valid one kept.
    fn rebuild(&mut self, on: &mut dyn FnMut(Event<'_>)) -> Vec<String> {
        let mut text = self.base_text.clone();
        if !text.ends_with('\n') {
            text.push('\n');
        }
        for rec in &self.base.records {
            if let Some(rw) = self.records.get(&rec.id) {
                text.push_str(&rw.tables);
            }
        }
        let shown = self.manifest_path.display().to_string();
        match Manifest::from_toml_str(&text, &shown) {
            Ok(m) => {
                let added = m
                    .runs
                    .iter()
                    .filter(|r| self.manifest.run(&r.id).is_none())
                    .map(|r| r.id.clone())
                    .collect();
                self.sources.retain(&m);
                self.manifest = m;
                self.text = text;
                added
            }
            Err(e) => {
                let msg = format!("{e} (with the runs detected in its records); watching with the last valid manifest");
                on(Event::ManifestInvalid { message: &msg });
                Vec::new()
            }
        }
    }

    /// Reads the records that detect their runs as they grow and takes the crossings that
    /// are final (`finishing`: every crossing in them, the records taken as finished) as
    /// runs. True when runs were added.
    fn detect_runs(&mut self, on: &mut dyn FnMut(Event<'_>), finishing: bool) -> bool {
        let recs: Vec<Record> = self
            .base
            .records
            .iter()
            .filter(|r| r.detect.is_some())
            .cloned()
            .collect();
        let mut found = Vec::new();
        for rec in recs {
            if let Some(text) = self.detect_in(&rec, finishing, on) {
                found.push(text);
            }
        }
        if found.is_empty() {
            return false;
        }
        let added = self.rebuild(on);
        for id in &added {
            self.state(id).detected = Some(Instant::now());
        }
        if !added.is_empty() {
            let message = found.join("; ");
            on(Event::Detected {
                runs: &added,
                message: &message,
            });
        }
        !added.is_empty()
    }

    /// Looks at one record: reads what was appended and takes its new final crossings as
    /// runs; gives a line saying which, when there are.
    fn detect_in(
        &mut self,
        rec: &Record,
        finishing: bool,
        on: &mut dyn FnMut(Event<'_>),
    ) -> Option<String> {
        rec.detect.as_ref()?;
        let (looks, finality) = self.record_looks(rec, finishing)?;
        let sig = signature(&looks);
        let rw = self.records.entry(rec.id.clone()).or_default();
        if rw.seen.as_ref() == Some(&(sig.clone(), finality)) {
            return None;
        }
        rw.seen = Some((sig, finality));
        for (f, look) in rec.files.iter().zip(&looks) {
            if let Err(e) = self.sources.update(&self.base, f, rec.start.unix_ns()) {
                // Part of a file being written: looked at again when it changes. An empty
                // file is one being written again (truncated, then written): waited for,
                // not warned about.
                let empty = look.is_some_and(|s| s.len == 0);
                rw.cannot_read_on(rec, &e, empty, on);
                return None;
            }
        }
        rw.error = None;
        let files: Vec<&[(usize, SensorSeries)]> = rec
            .files
            .iter()
            .map(|f| self.sources.series(&f.path))
            .collect();
        if self.opts.live {
            give_live(&rec.id, &files, &mut rw.sent, on);
        }
        let epochs = rec
            .files
            .iter()
            .map(|f| self.sources.epoch(&f.path))
            .collect();
        let found = detection::RecordDetection::look(
            &mut rw.detection,
            &self.base,
            rec,
            &files,
            epochs,
            finality,
        );
        if let Some(why) = rw.detection.as_mut().and_then(|d| d.note()) {
            on(Event::Warning(&format!("watch: record {}: {why}", rec.id)));
        }
        let (offset, timeout) = (self.base.utc_offset(), self.opts.timeout);
        rw.say_changed(rec, &found, offset, timeout, on);
        rw.take_new(&self.base, rec, found, finality)
    }

    /// The looks at a record's files (`None` while one is missing) and what its
    /// crossings are taken as: finished when it stopped growing for the timeout (the
    /// logger stopped), or settled at the end of a watch asked to end.
    fn record_looks(
        &mut self,
        rec: &Record,
        finishing: bool,
    ) -> Option<(Vec<Option<Seen>>, Finality)> {
        let looks: Vec<Option<Seen>> = rec
            .files
            .iter()
            .map(|f| self.folder.look(&self.dir.join(&f.path)))
            .collect();
        if looks.iter().any(Option::is_none) {
            return None;
        }
        let quiet = looks.iter().flatten().all(|s| s.settled(self.opts.timeout));
        let settled = looks.iter().flatten().all(|s| s.settled(self.opts.settle));
        let finality = if quiet || (finishing && settled) {
            Finality::Finished
        } else {
            Finality::Growing
        };
        Some((looks, finality))
    }

    /// One look at every run not judged yet, in manifest order.
    fn step(&mut self, on: &mut dyn FnMut(Event<'_>)) {
        self.refresh_records();
        let pending: Vec<Run> = self
            .manifest
            .runs
            .iter()
            .filter(|r| !self.is_judged(&r.id))
            .cloned()
            .collect();
        for run in pending {
            if crate::output::stop_requested() {
                return;
            }
            let files: Vec<Option<Seen>> = run
                .files
                .iter()
                .map(|f| self.folder.look(&self.dir.join(&f.path)))
                .collect();
            if files.iter().all(Option::is_none) {
                continue; // not started
            }
            // A detected run's samples went live with its record's (`live/<record>`).
            if self.opts.live && !self.is_detected(&run) {
                self.stream_live(&run, &files, on);
            }
            // A record's runs are judged from what was read of it: tried again when that grew
            // or when the record settled (its last samples are then taken as the end).
            let settled = files
                .iter()
                .all(|s| s.is_some_and(|s| s.settled(self.opts.settle)));
            let mark = settled.then_some(SystemTime::UNIX_EPOCH);
            let sig = match run.record {
                Some(_) => run
                    .files
                    .iter()
                    .map(|f| self.sources.offset(&f.path).map(|o| (o, mark)))
                    .collect(),
                None => signature(&files),
            };
            let tried = self.runs.get(&run.id).and_then(|s| s.tried.as_ref()) == Some(&sig);
            let outcome = match self.ready(&run, &files) {
                Err(why) => Err(NotYet::Waiting(why)),
                Ok(()) if tried => {
                    // Nothing changed since the last attempt: the same answer.
                    let why = self.state(&run.id).why.clone();
                    self.stall_check(&run.id, &files, &why, on);
                    continue;
                }
                Ok(()) => {
                    let r = self.judge(&run, &files, on);
                    if r.is_err() {
                        self.state(&run.id).tried = Some(sig);
                    }
                    r
                }
            };
            match outcome {
                Ok(()) => {}
                Err(NotYet::Waiting(why)) => {
                    self.stall_check(&run.id, &files, &why, on);
                    if self.state(&run.id).why != why {
                        on(Event::Progress(&format!(
                            "watch: run {} waits: {why}",
                            run.id
                        )));
                    }
                    self.state(&run.id).why = why;
                }
                Err(NotYet::Failed(message)) => {
                    on(Event::Failed {
                        run: &run.id,
                        message: &message,
                    });
                    self.state(&run.id).why = message;
                }
            }
        }
    }

    fn state(&mut self, id: &str) -> &mut RunState {
        self.runs.entry(id.to_string()).or_default()
    }

    /// Reports a run whose files have not changed for the timeout while it waits.
    fn stall_check(
        &mut self,
        id: &str,
        files: &[Option<Seen>],
        why: &str,
        on: &mut dyn FnMut(Event<'_>),
    ) {
        let last = files.iter().flatten().map(|s| s.changed).max();
        let quiet = last.map(|t| t.elapsed()).unwrap_or_default();
        let timeout = self.opts.timeout;
        let st = self.state(id);
        if quiet < timeout {
            st.stalled = false;
        } else if !st.stalled {
            st.stalled = true;
            let why = format!(
                "{why}; no change for {:.0} s (still waiting)",
                quiet.as_secs_f64()
            );
            on(Event::Stalled { run: id, why: &why });
        }
    }

    /// Whether the run's files look complete from outside (exist, settled, whole lines).
    fn ready(&self, run: &Run, files: &[Option<Seen>]) -> Result<(), String> {
        for (f, seen) in run.files.iter().zip(files) {
            let Some(seen) = seen else {
                return Err(format!("{}: not there yet", f.path));
            };
            if run.window_ns.is_none() && !seen.settled(self.opts.settle) {
                return Err(format!("{}: still being written", f.path));
            }
            // A record is read through its last whole line, whatever is being appended.
            if run.window_ns.is_none()
                && f.format != RawFormat::Tob1
                && !ends_with_newline(&self.dir.join(&f.path))
            {
                return Err(format!(
                    "{}: ends inside a line (still being written)",
                    f.path
                ));
            }
        }
        Ok(())
    }

    /// The manifest text listing `run` and, unless `alone`, the runs judged so far, with
    /// their ids.
    fn subset(&self, run: &Run, alone: bool) -> (String, Vec<String>) {
        let keep: Vec<bool> = self
            .manifest
            .runs
            .iter()
            .map(|r| r.id == run.id || (!alone && self.is_judged(&r.id)))
            .collect();
        let ids = self
            .manifest
            .runs
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(r, _)| r.id.clone())
            .collect();
        if keep.iter().all(|k| *k) {
            return (self.text.clone(), ids);
        }
        (tables::filter_tables(&self.text, "run", |i| keep[i]), ids)
    }

    /// What completed `run`, and when: for a run of its own, the last write of its files
    /// (their modification time, which a look taken late does not move); for a crossing
    /// detected in a record, its detection (the record had to run on past it); for a run
    /// cut from a record by its window, this look, which read its window's last data.
    fn completed_at(
        &mut self,
        run: &Run,
        files: &[Option<Seen>],
    ) -> (Option<SystemTime>, &'static str) {
        let now = (SystemTime::now(), Instant::now());
        let at = |i: Instant| now.0.checked_sub(now.1.saturating_duration_since(i));
        if run.record.is_none() {
            // The modification time where it agrees with the look that saw the change; the
            // look where it does not (a share's clock of its own, times kept by a copy).
            let written = files.iter().flatten().filter_map(|s| s.modified).max();
            let looked = files.iter().flatten().map(|s| s.changed).max().and_then(at);
            let agrees =
                |w: SystemTime, l: SystemTime| w <= now.0 && w + Duration::from_secs(2) >= l;
            let when = match (written, looked) {
                (Some(w), Some(l)) if agrees(w, l) => Some(w),
                _ => looked,
            };
            return (when, "after the last write of its files");
        }
        match self.state(&run.id).detected {
            Some(i) => (at(i), "after its crossing was detected"),
            None => (Some(now.0), "after its window's data were read"),
        }
    }

    /// Judges `run` and writes the outputs of every run judged so far into a fresh output
    /// directory swapped into place. The verdict first, from the run alone (its ingest, its
    /// prediction, a bounds file of its own and its check, in a scratch directory inside
    /// the fresh one: what it costs does not grow with the runs judged that day); then the
    /// outputs of all, handed to the writer's thread ([`Self::write_in_background`]; here
    /// after a change of the set-up, [`Self::outputs_of_all`]). The first run of the day is
    /// judged and written in one go.
    fn judge(
        &mut self,
        run: &Run,
        files: &[Option<Seen>],
        on: &mut dyn FnMut(Event<'_>),
    ) -> Result<(), NotYet> {
        let since = self.completed_at(run, files);
        // An error in files still growing, or in a record that has not reached the run's
        // window yet, is a reason to wait; in settled files of a run of its own, a failure.
        let settled =
            run.window_ns.is_none() && files.iter().flatten().all(|s| s.settled(self.opts.settle));
        let fail = |e: String| {
            if settled {
                NotYet::Failed(e)
            } else {
                NotYet::Waiting(e)
            }
        };
        let dir = self.fresh_outputs()?;
        let work = dir.path().to_path_buf();
        let out = self.out.clone();
        let named = |e: &dyn std::fmt::Display| shown_as_out(e, &work, &out);
        let alone = self
            .manifest
            .runs
            .iter()
            .any(|r| r.id != run.id && self.is_judged(&r.id));
        let first = if alone {
            work.join(ALONE)
        } else {
            work.clone()
        };
        if alone {
            std::fs::create_dir(&first).map_err(|e| NotYet::Failed(named(&e)))?;
        }
        let t0 = Instant::now();
        let (reader, todo) = self.ingest_and_set_up(run, &first, &fail, alone)?;
        let t1 = Instant::now();
        self.predict_runs(&reader, &todo, on)
            .map_err(|e| fail(named(&e)))?;
        if !alone {
            self.order_outcomes(&reader);
        }
        let t2 = Instant::now();
        let bounds = first.join("campaign.bounds.mcap");
        let report = match alone {
            true => self.check_alone(&reader, &bounds, &run.id),
            false => self.write_and_check(&reader, &bounds, None),
        }
        .map_err(|e| NotYet::Failed(named(&e)))?;
        on(Event::Progress(&format!(
            "watch: run {}: ingest {:.2} s, predict {:.2} s, bounds file and check {:.2} s",
            run.id,
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            t2.elapsed().as_secs_f64()
        )));
        give_verdicts(&todo, &report, since, on);
        let t3 = Instant::now();
        let (reader, report, todo) = match alone {
            false => {
                let report = self
                    .finish_outputs(&reader, &work, Some(report), on)
                    .map_err(|e| NotYet::Failed(named(&e)))?;
                (reader, report, todo)
            }
            true => {
                drop(reader);
                let _ = std::fs::remove_dir_all(&first);
                if self.others_predicted(run) {
                    // The usual case: the outputs of all are written in the background.
                    return self.write_in_background(run, dir, &report, &todo, on);
                }
                self.outputs_of_all(run, &work, &report, &todo, on)
                    .map_err(|e| NotYet::Failed(named(&e)))?
            }
        };
        drop(reader);
        dir.commit().map_err(|e| NotYet::Failed(e.to_string()))?;
        on(Event::Progress(&format!(
            "watch: run {}: outputs of the {} runs judged (ingest, campaign fit, bounds file, check, reports) {:.2} s",
            run.id,
            report.runs.len(),
            t3.elapsed().as_secs_f64()
        )));
        self.record_judged(run, &todo, report, on);
        Ok(())
    }

    /// The bounds file of the run alone (its outcome only, no campaign fit) and its check.
    fn check_alone(
        &self,
        reader: &CampaignReader,
        bounds: &Path,
        id: &str,
    ) -> Result<CheckReport, WatchError> {
        let Some((_, p)) = &self.predictor else {
            return Err(WatchError::Other("the model is not set up".into()));
        };
        let Some(o) = self.outcomes.iter().find(|o| o.record.run_id == id) else {
            return Err(WatchError::Other(format!("run \"{id}\" was not predicted")));
        };
        p.write(reader, bounds, std::slice::from_ref(o), None)?;
        Ok(check(bounds, &self.opts.check)?)
    }

    /// The outputs of every run judged so far and `run` (judged alone: `verdict`, its runs
    /// `alone`) into `work`: their ingest, the predictions kept (a run without one — after
    /// a change of the set-up — is predicted and its verdict given now; a run whose
    /// description differs from the one it was judged alone by is predicted again), the
    /// campaign fit, one bounds file and its check, the reports; in this thread, once the
    /// writer's is idle (the usual case, every prediction kept, is
    /// [`Self::write_in_background`]). Gives the reader, the check and the runs judged by it.
    fn outputs_of_all(
        &mut self,
        run: &Run,
        work: &Path,
        verdict: &CheckReport,
        alone: &[RunRecord],
        on: &mut dyn FnMut(Event<'_>),
    ) -> Result<(CampaignReader, CheckReport, Vec<RunRecord>), WatchError> {
        let as_error = |e: NotYet| match e {
            NotYet::Waiting(m) | NotYet::Failed(m) => WatchError::Other(m),
        };
        // Written here (after a change of the set-up): no older set may be swapped in after.
        let done = self.writer.settle();
        self.done.extend(done);
        let (t0, began) = (Instant::now(), SystemTime::now());
        let (reader, mut todo) = self
            .ingest_and_set_up(run, work, &NotYet::Failed, false)
            .map_err(as_error)?;
        on(Event::Progress(&format!(
            "watch: outputs: ingest of the runs judged {:.2} s",
            t0.elapsed().as_secs_f64()
        )));
        // The run itself was predicted alone: again only if its description differs here.
        todo.retain(|r| r.id != run.id || !alone.iter().any(|a| a == r));
        self.predict_runs(&reader, &todo, on)?;
        self.order_outcomes(&reader);
        let report = self.finish_outputs(&reader, work, None, on)?;
        give_verdicts(
            &todo,
            &report,
            (Some(began), "after the set-up changed"),
            on,
        );
        let verdict_in =
            |r: &CheckReport| r.runs.iter().find(|c| c.run == run.id).map(|c| c.verdict);
        if let Some(line) = writer::disagreement(&run.id, verdict_in(verdict), verdict_in(&report))
        {
            on(Event::Progress(&line));
        }
        let judged_alone: Vec<RunRecord> = alone
            .iter()
            .filter(|a| !todo.iter().any(|r| r.id == a.id))
            .cloned()
            .collect();
        todo.extend(judged_alone);
        Ok((reader, report, todo))
    }

    /// A fresh output directory beside the output (replacing it needs `--force` the first
    /// time only).
    fn fresh_outputs(&self) -> Result<crate::output::AtomicDir, NotYet> {
        crate::output::AtomicDir::create(
            &self.out,
            std::slice::from_ref(&self.dir),
            &OUTPUTS,
            self.opts.force || self.written,
        )
        .map_err(|e| NotYet::Failed(e.to_string()))
    }

    /// Ingests into `work` (the run `alone`, or with the runs judged so far), sets the
    /// model up for the run, and gives the reader and the runs to predict: this one, and
    /// every run judged before whose prediction is not kept (all of them after a change of
    /// the set-up). A run of its own whose data end before the crossing does waits.
    fn ingest_and_set_up(
        &mut self,
        run: &Run,
        work: &Path,
        fail: &dyn Fn(String) -> NotYet,
        alone: bool,
    ) -> Result<(CampaignReader, Vec<RunRecord>), NotYet> {
        let reader = self.ingest(run, work, alone).map_err(|e| match e {
            NotYet::Waiting(m) => NotYet::Waiting(m),
            NotYet::Failed(m) => fail(m),
        })?;
        self.set_up(&reader, &run.id)
            .map_err(|e| NotYet::Failed(shown_as_out(&e, work, &self.out)))?;
        let rec = reader
            .run(&run.id)
            .cloned()
            .ok_or_else(|| NotYet::Failed(format!("run \"{}\" missing after ingest", run.id)))?;
        if run.window_ns.is_none() {
            if let Some(why) = self.crossing_short(&rec) {
                return Err(NotYet::Waiting(why));
            }
        }
        let todo: Vec<RunRecord> = reader
            .runs()
            .iter()
            .filter(|r| r.id == rec.id || !self.outcomes.iter().any(|o| o.record.run_id == r.id))
            .cloned()
            .collect();
        Ok((reader, todo))
    }

    /// Keeps the verdicts of the runs just judged (in the order judged) and says that the
    /// outputs now hold them.
    fn record_judged(
        &mut self,
        run: &Run,
        todo: &[RunRecord],
        report: CheckReport,
        on: &mut dyn FnMut(Event<'_>),
    ) {
        self.record_verdicts(todo, &report);
        self.record_written(&run.id, report, on);
    }

    /// Keeps the verdicts in `report` of the runs just judged, in the order judged.
    fn record_verdicts(&mut self, todo: &[RunRecord], report: &CheckReport) {
        for r in todo {
            if let Some(c) = report.runs.iter().find(|c| c.run == r.id) {
                self.judged.retain(|(j, _)| j != &r.id);
                self.judged.push((r.id.clone(), c.verdict.clone()));
            }
        }
    }

    /// Says that the outputs now hold the runs of `report` (written after `run`'s verdict).
    fn record_written(&mut self, run: &str, report: CheckReport, on: &mut dyn FnMut(Event<'_>)) {
        self.written = true;
        let final_bounds = self.out.join("campaign.bounds.mcap");
        on(Event::Written {
            report: &report,
            bounds: &final_bounds,
            run,
        });
        self.report = Some(report);
    }

    /// Says what the writer of the outputs finished since the last look: the outputs
    /// written, or why they could not be (the next run's outputs are tried anew).
    fn say_written(&mut self, on: &mut dyn FnMut(Event<'_>)) {
        let mut done = std::mem::take(&mut self.done);
        done.extend(self.writer.finished());
        for d in done {
            for line in &d.lines {
                on(Event::Progress(line));
            }
            if let Some((_, o)) = d.again.filter(|(k, _)| *k == self.setups) {
                self.outcomes.retain(|x| x.record.run_id != o.record.run_id);
                self.outcomes.push(o);
            }
            match d.written {
                // A newer set was wanted before this one was started: it holds the run.
                None => self.skipped.push(d.run),
                Some(Ok(report)) => {
                    for run in std::mem::take(&mut self.skipped) {
                        if report.runs.iter().any(|c| c.run == run) {
                            self.record_written(&run, report.clone(), on);
                        }
                    }
                    self.record_written(&d.run, report, on)
                }
                Some(Err(message)) => on(Event::NotWritten {
                    run: &d.run,
                    message: &message,
                }),
            }
        }
    }

    /// Hands the outputs of every run judged so far and `run` (judged alone: `verdict`, its
    /// runs `alone`) to the writer's thread ([`Self::outputs_job`]) and keeps the verdicts.
    fn write_in_background(
        &mut self,
        run: &Run,
        dir: crate::output::AtomicDir,
        verdict: &CheckReport,
        alone: &[RunRecord],
        on: &mut dyn FnMut(Event<'_>),
    ) -> Result<(), NotYet> {
        let t0 = Instant::now();
        let job = self.outputs_job(run, dir, verdict, alone)?;
        on(Event::Progress(&format!(
            "watch: run {}: the runs judged ingested for the outputs in {:.2} s; written in the background",
            run.id,
            t0.elapsed().as_secs_f64()
        )));
        self.record_verdicts(alone, verdict);
        let done = self.writer.send(job);
        self.done.extend(done);
        Ok(())
    }

    /// True when every run judged before `run` has its prediction kept (none was lost to a
    /// change of the set-up).
    fn others_predicted(&self, run: &Run) -> bool {
        self.judged
            .iter()
            .all(|(id, _)| *id == run.id || self.outcomes.iter().any(|o| o.record.run_id == *id))
    }

    /// The outputs of every run judged so far and `run` (judged alone: `verdict`, its runs
    /// `alone`), to be written into `dir` by the writer's thread: their ingest (in memory,
    /// here, from the snapshots read at this look), the model and the predictions kept.
    fn outputs_job(
        &mut self,
        run: &Run,
        dir: crate::output::AtomicDir,
        verdict: &CheckReport,
        alone: &[RunRecord],
    ) -> Result<writer::Job, NotYet> {
        let (campaign, ingested) = self.ingest_in_memory(run, false)?;
        let Some((_, p)) = &self.predictor else {
            return Err(NotYet::Failed("the model is not set up".into()));
        };
        Ok(writer::Job {
            dir,
            campaign,
            ingested,
            predictor: Arc::clone(p),
            setup: self.setups,
            outcomes: self.outcomes.clone(),
            run: run.id.clone(),
            alone: alone.iter().find(|r| r.id == run.id).cloned(),
            verdict: verdict
                .runs
                .iter()
                .find(|c| c.run == run.id)
                .map(|c| c.verdict),
            check: self.opts.check.clone(),
            out: self.out.clone(),
        })
    }

    /// For a run cut from a record: waits while the record's data (as read at this look) do
    /// not reach the end of its window, saying why (and a file's error, when its last
    /// update failed). While the record's files change, a sample at or past the end is
    /// waited for (the window then holds every sample `run` finds in it on the finished
    /// record); once they have settled (a logger that stopped), data that end within one and
    /// a half sample intervals of it are taken as they are.
    fn window_reached(&mut self, run: &Run) -> Result<(), NotYet> {
        if run.window_ns.is_none() {
            return Ok(());
        }
        let settle = self.opts.settle;
        let settled = run.files.iter().all(|f| {
            let seen = self.folder.look(&self.dir.join(&f.path));
            seen.is_some_and(|s| s.settled(settle))
        });
        let last = |slot: usize| {
            run.files
                .iter()
                .flat_map(|f| self.sources.series(&f.path))
                .filter(|(k, _)| *k == slot)
                .filter_map(|(_, s)| s.log_time.last().copied())
                .max()
                .unwrap_or(0)
        };
        let Some(why) = record_short(&self.manifest, run, &last, settled) else {
            return Ok(());
        };
        let errors = run
            .files
            .iter()
            .filter_map(|f| self.sources.error(&f.path).map(str::to_string));
        let why: Vec<String> = std::iter::once(why).chain(errors).collect();
        Err(NotYet::Waiting(why.join("; ")))
    }

    /// Reads what was appended to the runs' own files of `m` (not the records'): each must
    /// not have changed while it was read (else the run waits).
    fn read_own_files(&mut self, m: &Manifest) -> Result<(), NotYet> {
        for r in m.runs.iter().filter(|r| r.record.is_none()) {
            for f in &r.files {
                self.sources
                    .update(m, f, r.time_origin_ns)
                    .map_err(NotYet::Failed)?;
                let now = std::fs::metadata(self.dir.join(&f.path)).map(|x| x.len());
                if now.ok() != self.sources.offset(&f.path) {
                    // A TOB1 file is read through its last whole record.
                    let how = match f.format {
                        RawFormat::Tob1 => "it ends inside a record, or changed while it was read",
                        _ => "it changed while it was read",
                    };
                    return Err(NotYet::Waiting(format!(
                        "{}: still being written ({how})",
                        f.path
                    )));
                }
            }
        }
        Ok(())
    }

    /// The snapshots the runs of `m` are ingested from, by path: a record's as read at this
    /// look (the bytes read so far; the file may be growing), a run's own file as
    /// [`Self::read_own_files`] read it.
    /// On error, gives the file's path too.
    fn snapshots(&self, m: &Manifest) -> Result<BTreeMap<String, Parsed<'_>>, (String, NotYet)> {
        let mut out = BTreeMap::new();
        for r in &m.runs {
            for f in &r.files {
                if out.contains_key(&f.path) {
                    continue;
                }
                let own = r.record.is_none();
                // A record's file: the excerpt of the windows of every run cut from it.
                let windows: Vec<(u64, u64)> = m
                    .runs
                    .iter()
                    .filter(|x| x.files.iter().any(|g| g.path == f.path))
                    .filter_map(|x| x.window_ns)
                    .collect();
                let p = self.sources.parsed(&f.path, own, &windows).map_err(|e| {
                    let e = if own {
                        NotYet::Failed(e)
                    } else {
                        NotYet::Waiting(e)
                    };
                    (f.path.clone(), e)
                })?;
                out.insert(f.path.clone(), p);
            }
        }
        Ok(out)
    }

    /// Reads what was appended to the records that runs are cut from by listed windows,
    /// once per look (those that detect their runs are read by the detection): every run of
    /// a record is judged from the same snapshot at a look, so a run is never judged from
    /// more data than an earlier run of its record that waits. An error is kept (the last
    /// good snapshot stays) and said by the runs that wait for more data.
    fn refresh_records(&mut self) {
        for rec in self.base.records.iter().filter(|r| r.detect.is_none()) {
            for f in &rec.files {
                if self.dir.join(&f.path).is_file() {
                    let _ = self.sources.update(&self.base, f, rec.start.unix_ns());
                }
            }
        }
    }

    /// Reads `run` (and, unless `alone`, the runs judged so far) into `work/campaign.mcap`
    /// and opens it ([`Self::ingest_in_memory`]).
    fn ingest(&mut self, run: &Run, work: &Path, alone: bool) -> Result<CampaignReader, NotYet> {
        let (campaign, ingested) = self.ingest_in_memory(run, alone)?;
        let data = ingested.borrowing(&campaign);
        let mcap = work.join("campaign.mcap");
        crate::store::write_ingested(&mcap, &data, &crate::progress::Silent)
            .map_err(|e| NotYet::Failed(e.to_string()))?;
        drop(data);
        CampaignReader::open_verified(&mcap)
            .map(|(r, _)| r)
            .map_err(|e| NotYet::Failed(e.to_string()))
    }

    /// Ingests `run` (and, unless `alone`, the runs judged so far) in memory, from the
    /// snapshots of their files ([`Self::snapshots`]): the campaign of those runs and what
    /// the campaign file will hold. A run cut from a record whose data do not reach the end
    /// of its window is not ingested.
    fn ingest_in_memory(
        &mut self,
        run: &Run,
        alone: bool,
    ) -> Result<(Campaign, writer::Ingested), NotYet> {
        self.window_reached(run)?;
        let (text, ids) = self.subset(run, alone);
        let campaign = Campaign::from_text(self.dir.clone(), self.manifest_path.clone(), text)
            .map_err(|e| NotYet::Failed(e.to_string()))?;
        let got: Vec<&str> = campaign
            .manifest
            .runs
            .iter()
            .map(|r| r.id.as_str())
            .collect();
        if got != ids.iter().map(String::as_str).collect::<Vec<_>>() {
            return Err(NotYet::Failed(format!(
                "{}: the runs cannot be cut out of the manifest's text (write each run as a [[run]] table)",
                self.manifest_path.display()
            )));
        }
        self.read_own_files(&campaign.manifest)?;
        let parsed = match self.snapshots(&campaign.manifest) {
            Ok(p) => p,
            Err((path, e)) => {
                // Read whole at the next look (an excerpt whose bytes changed in place).
                self.sources.forget(&path);
                return Err(e);
            }
        };
        let data =
            crate::ingest::read_campaign_parsed(&campaign, &parsed, &crate::progress::Silent)
                .map_err(|e| NotYet::Failed(e.to_string()))?;
        let ingested = writer::Ingested::from(data);
        Ok((campaign, ingested))
    }

    /// Builds the model on first use or when the set-up changed (the predictions kept are
    /// then dropped, so every run is judged again), else sets up the run's direction of
    /// travel if it is new.
    fn set_up(&mut self, reader: &CampaignReader, id: &str) -> Result<(), WatchError> {
        let key = setup_key(reader)?;
        if !matches!(&self.predictor, Some((k, _)) if *k == key) {
            let p = Predictor::from_reader(reader)?;
            self.predictor = Some((key, Arc::new(p)));
            self.setups += 1;
            self.outcomes.clear();
            return Ok(());
        }
        let Some(rec) = reader.run(id) else {
            return Ok(());
        };
        // Its direction of travel is set up when the model can say when the truck leaves.
        if let Some((_, p)) = &self.predictor {
            if p.exit_ns(rec).is_some() {
                return Ok(());
            }
        }
        // A new direction (or a run the model refuses, which `prepare` says why): the
        // writer's thread lets go of the model first.
        let done = self.writer.settle();
        self.done.extend(done);
        let Some(p) = self.predictor.as_mut().and_then(|(_, p)| Arc::get_mut(p)) else {
            return Err(WatchError::Other(
                "the model is still held by the writer of the outputs".into(),
            ));
        };
        p.prepare(rec)?;
        Ok(())
    }

    /// A reason to wait when the run's data end before the truck has left the bridge.
    fn crossing_short(&self, rec: &RunRecord) -> Option<String> {
        let (_, p) = self.predictor.as_ref()?;
        let exit = p.exit_ns(rec)?;
        let need = exit.saturating_add(POST_CROSSING_NS);
        let offset = self.manifest.utc_offset();
        let (id, q) = rec.sensors.iter().min_by_key(|(_, q)| q.last_ns)?;
        (q.last_ns < need).then(|| {
            format!(
                "the data of {id} end at {}, before the crossing does (the last axle leaves at about {} at the recorded speed; 1 s more is needed); the run's files: {}",
                crate::campaign::time::format_ns(q.last_ns, offset),
                crate::campaign::time::format_ns(exit, offset),
                rec.files
                    .iter()
                    .map(|f| f.path.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
    }

    /// Predicts `runs` of `reader` and keeps their outcomes.
    fn predict_runs(
        &mut self,
        reader: &CampaignReader,
        runs: &[RunRecord],
        on: &mut dyn FnMut(Event<'_>),
    ) -> Result<(), WatchError> {
        let Some((_, p)) = &self.predictor else {
            return Err(WatchError::Other("the model is not set up".into()));
        };
        let series = reader.sensor_windows(&run_windows(runs))?;
        let profile = reader.road_profile()?;
        for (rec, s) in runs.iter().zip(series) {
            let lines = crate::progress::Lines::new(|line: &str| on(Event::Progress(line)));
            let o = p.run(rec, &profile, s, &lines)?;
            self.outcomes.retain(|x| x.record.run_id != rec.id);
            self.outcomes.push(o);
        }
        Ok(())
    }

    /// Keeps the outcomes of the runs of `reader` (the runs judged so far), in its order
    /// (the manifest's).
    fn order_outcomes(&mut self, reader: &CampaignReader) {
        writer::order(&mut self.outcomes, reader);
    }

    /// Writes the bounds file of every outcome and checks it.
    fn write_and_check(
        &self,
        reader: &CampaignReader,
        bounds: &Path,
        fit: Option<&crate::store::records::CampaignFitRecord>,
    ) -> Result<CheckReport, WatchError> {
        let Some((_, p)) = &self.predictor else {
            return Err(WatchError::Other("the model is not set up".into()));
        };
        p.write(reader, bounds, &self.outcomes, fit)?;
        Ok(check(bounds, &self.opts.check)?)
    }

    /// The campaign fit (with two runs or more, after the verdict), the bounds file of
    /// every outcome with it and its check (unless `report` checked it already and there
    /// is no fit), then the reports, in this thread ([`writer::finish`]).
    fn finish_outputs(
        &self,
        reader: &CampaignReader,
        work: &Path,
        report: Option<CheckReport>,
        on: &mut dyn FnMut(Event<'_>),
    ) -> Result<CheckReport, WatchError> {
        let Some((_, p)) = &self.predictor else {
            return Err(WatchError::Other("the model is not set up".into()));
        };
        let mut lines = Vec::new();
        let report = {
            let progress = crate::progress::Lines::new(|line: &str| on(Event::Progress(line)));
            writer::finish(
                p,
                reader,
                work,
                &self.out,
                &self.outcomes,
                &self.opts.check,
                report,
                &progress,
                &mut lines,
            )
        };
        for l in &lines {
            on(Event::Progress(l));
        }
        report
    }

    /// Gives the samples of a run being recorded that were not given yet: its own files read
    /// as they grow (through their last whole line; a file that does not parse yet is
    /// skipped), a record's as read at this look. A run cut from a record is looked at
    /// at most once a second.
    fn stream_live(&mut self, run: &Run, files: &[Option<Seen>], on: &mut dyn FnMut(Event<'_>)) {
        let sig = signature(files);
        let n = self.manifest.sensors.len();
        let st = self.runs.entry(run.id.clone()).or_default();
        let recent = st
            .live_at
            .is_some_and(|t| t.elapsed() < Duration::from_secs(1));
        if st.live.as_ref() == Some(&sig) || (run.window_ns.is_some() && recent) {
            return;
        }
        st.live = Some(sig);
        st.live_at = Some(Instant::now());
        st.sent.resize(n, 0);
        let mut sent = std::mem::take(&mut st.sent);
        let mut fresh: Vec<SensorSeries> = Vec::new();
        let (a, b) = run.window_ns.unwrap_or((0, u64::MAX - 1));
        for (f, seen) in run.files.iter().zip(files) {
            if seen.is_none() {
                continue;
            }
            let read = run.record.is_some()
                || self
                    .sources
                    .update(&self.manifest, f, run.time_origin_ns)
                    .is_ok();
            if !read {
                continue;
            }
            for (slot, s) in self.sources.series(&f.path) {
                let from = sent.get(*slot).map_or(a, |&t| t.saturating_add(1).max(a));
                let s = s.window(from, b.saturating_add(1));
                let last = s.log_time.last().copied();
                if let (Some(last), Some(t)) = (last, sent.get_mut(*slot)) {
                    *t = last;
                    fresh.push(s);
                }
            }
        }
        self.state(&run.id).sent = sent;
        if !fresh.is_empty() {
            on(Event::Measured {
                run: &run.id,
                series: &fresh,
            });
        }
    }
}

/// A message naming the output directory where it names the temporary one being written.
fn shown_as_out(e: &dyn std::fmt::Display, work: &Path, out: &Path) -> String {
    e.to_string()
        .replace(&work.display().to_string(), &out.display().to_string())
}

/// One verdict per run just judged, with its latency after what completed it.
fn give_verdicts(
    todo: &[RunRecord],
    report: &CheckReport,
    (at, since): (Option<SystemTime>, &'static str),
    on: &mut dyn FnMut(Event<'_>),
) {
    for r in todo {
        if let Some(c) = report.runs.iter().find(|c| c.run == r.id) {
            let latency = at
                .and_then(|t| SystemTime::now().duration_since(t).ok())
                .unwrap_or_default();
            on(Event::Verdict {
                check: c,
                latency,
                since,
            });
        }
    }
}

/// Gives the samples of a record that were not given yet (`live/<record>/…`).
fn give_live(
    id: &str,
    files: &[&[(usize, SensorSeries)]],
    sent: &mut BTreeMap<usize, u64>,
    on: &mut dyn FnMut(Event<'_>),
) {
    let mut fresh = Vec::new();
    for (slot, s) in files.iter().flat_map(|f| f.iter()) {
        let from = sent.get(slot).map_or(0, |&t| t.saturating_add(1));
        let part = s.window(from, u64::MAX);
        if let Some(&last) = part.log_time.last() {
            sent.insert(*slot, last);
            fresh.push(part);
        }
    }
    if !fresh.is_empty() {
        on(Event::Measured {
            run: id,
            series: &fresh,
        });
    }
}

/// True when the file's last byte is a line feed.
fn ends_with_newline(path: &Path) -> bool {
    use std::io::{Read, Seek, SeekFrom};
    let Ok(mut f) = std::fs::File::open(path) else {
        return false;
    };
    let mut b = [0u8; 1];
    f.seek(SeekFrom::End(-1)).is_ok() && f.read_exact(&mut b).is_ok() && b[0] == b'\n'
}

/// A reason to wait when a run cut from a record has data that do not reach the end of its
/// window yet (with one and a half sample intervals of slack when the record has
/// `settled`: the samples that come next would be in the window); `last(slot)` is the time
/// of the record's last sample of the manifest's sensor `slot` (0 when none).
fn record_short(
    m: &Manifest,
    run: &Run,
    last: &dyn Fn(usize) -> u64,
    settled: bool,
) -> Option<String> {
    let (_, end) = run.window_ns?;
    let offset = m.utc_offset();
    m.sensors
        .iter()
        .enumerate()
        .filter(|(_, s)| !run.missing_sensors.contains(&s.id))
        .find_map(|(slot, s)| {
            let last = last(slot);
            let slack = if settled {
                (1.5 * s.nominal_dt_ns()) as u64
            } else {
                0
            };
            (last.saturating_add(slack) < end).then(|| {
                format!(
                    "run \"{}\": the record reaches {} for {}, its window ends at {}",
                    run.id,
                    crate::campaign::time::format_ns(last, offset),
                    s.id,
                    crate::campaign::time::format_ns(end, offset)
                )
            })
        })
}

/// What the model set-up depends on: the manifest without runs and records, and the
/// model files (names as in the manifest, bytes).
fn key_of(text: &str, models: [&(String, Vec<u8>); 2]) -> Vec<u8> {
    let mut key = tables::setup_part(text).into_bytes();
    for (name, bytes) in models {
        key.push(0);
        key.extend_from_slice(name.as_bytes());
        key.push(0);
        key.extend_from_slice(bytes);
    }
    key
}

/// The set-up key of a campaign file (its attachments are the model files verbatim).
fn setup_key(reader: &CampaignReader) -> Result<Vec<u8>, WatchError> {
    let (b, v) = (reader.bridge_model()?, reader.vehicle_model()?);
    Ok(key_of(reader.manifest_text(), [&b, &v]))
}

/// The model set up from the manifest and the model files on disk, before any run is
/// recorded, for every direction of travel of the manifest's runs.
fn set_up_from_disk(
    dir: &Path,
    shown: &str,
    m: &Manifest,
    text: &str,
) -> Result<(Vec<u8>, Predictor), WatchError> {
    let read = |rel: &str| -> Result<(String, Vec<u8>), WatchError> {
        let p = if Path::new(rel).is_absolute() {
            PathBuf::from(rel)
        } else {
            dir.join(rel)
        };
        let bytes =
            crate::input::read_file(&p, crate::input::MAX_DATA_BYTES).map_err(|source| {
                CampaignError::Io {
                    path: p.display().to_string(),
                    source,
                }
            })?;
        Ok((rel.to_string(), bytes))
    };
    let (b, v) = (read(&m.bridge.model)?, read(&m.vehicle.model)?);
    let key = key_of(text, [&b, &v]);
    let mut p = Predictor::new(m, text, shown, b, v)?;
    for r in &m.runs {
        p.prepare_direction(r.direction.as_str() == "decreasing-x")?;
    }
    // The directions the records' detected runs will take.
    for d in m.records.iter().filter_map(|r| r.detect.as_ref()) {
        let planned = d.plan.iter().filter_map(|p| p.direction.as_ref());
        for v in std::iter::once(&d.direction).chain(planned) {
            p.prepare_direction(v.as_str() == Some("decreasing-x"))?;
        }
    }
    Ok((key, p))
}
