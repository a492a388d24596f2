//! A recording kept open while `watch` judges runs on site: the samples of a run being
//! recorded as they arrive (`live/<run>/<quantity>/<sensor>`, on the `time` timeline), then,
//! when the run is judged, what [`super::export`] shows of it (measured, bounds, best fit,
//! samples outside, verdicts, the sensors on the deck by verdict, the peak overview) and a
//! layout with a tab per run judged so far. The deflected deck in 3D is left to `export`
//! (it needs one more solve per run).
//!
//! A viewer reached over the network ([`Sink::Connect`], [`Sink::Spawn`]) may go away: it is
//! probed before each run is sent, a lost viewer is reported once and the runs are kept;
//! when it answers again the stream is opened anew and every run judged so far is sent.
//! Like the rest of the exporter it reads the store and the check; no physics.

use super::{
    check_of, col, layout, log_road, log_scene, log_sensor_run, log_verdicts, models, probe, rr,
    run_layout, sensor_groups, sensor_marks, unit_label, Clock, ExportError, Sink, MEASURED,
};
use crate::campaign::SensorSeries;
use crate::check::{CheckReport, RunCheck};
use crate::store::CampaignReader;
use rerun::TimeColumn;
use std::path::{Path, PathBuf};

/// Where a spawned viewer listens.
const SPAWNED_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// A live recording.
pub struct Live {
    rec: Option<rerun::RecordingStream>,
    file: Option<crate::output::AtomicFile>,
    /// The viewer's address, for a viewer reached over the network.
    url: Option<String>,
    recording_id: String,
    exaggeration: f64,
    /// The last bounds file and check sent, to send again after a reconnection.
    last: Option<(PathBuf, CheckReport)>,
    road_sent: bool,
    /// When the viewer was last probed (at most once a second).
    probed: Option<std::time::Instant>,
}

/// What happened to the viewer while sending.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    Up,
    /// It stopped answering now (reported once).
    Lost,
    /// It answers again: the stream was reopened and every run sent again.
    Back,
    /// Still away.
    Away,
}

impl Live {
    /// Opens the recording `recording_id` on `sink` (a file goes to a temporary file beside
    /// it, renamed into place by [`finish`](Self::finish)).
    pub fn open(sink: Sink, recording_id: &str, exaggeration: f64) -> Result<Live, ExportError> {
        let mut live = Live {
            rec: None,
            file: None,
            url: None,
            recording_id: recording_id.to_string(),
            exaggeration,
            last: None,
            road_sent: false,
            probed: None,
        };
        let builder = rerun::RecordingStreamBuilder::new("bridgebounds")
            .recording_id(recording_id.to_string());
        let rec = match sink {
            Sink::File(p) => {
                let f = crate::output::AtomicFile::create(&p, &[], true)
                    .map_err(|e| ExportError::Input(e.to_string()))?;
                let rec = builder.save(f.temp_path()).map_err(rr)?;
                live.file = Some(f);
                rec
            }
            Sink::Connect(url) => {
                probe(&url)?;
                live.url = Some(url.clone());
                builder.connect_grpc_opts(url).map_err(rr)?
            }
            Sink::Spawn => {
                live.url = Some(SPAWNED_URL.to_string());
                builder.spawn().map_err(rr)?
            }
        };
        send_legend(&rec)?;
        live.rec = Some(rec);
        Ok(live)
    }

    /// Checks that a network viewer still answers; reopens the stream when it is back.
    pub fn link(&mut self) -> Link {
        let Some(url) = self.url.clone() else {
            return Link::Up;
        };
        let now = std::time::Instant::now();
        if self
            .probed
            .is_some_and(|t| now - t < std::time::Duration::from_secs(1))
        {
            return if self.rec.is_some() {
                Link::Up
            } else {
                Link::Away
            };
        }
        self.probed = Some(now);
        let answers = probe(&url).is_ok();
        match (self.rec.is_some(), answers) {
            (true, true) => Link::Up,
            (true, false) => {
                self.rec = None;
                Link::Lost
            }
            (false, false) => Link::Away,
            (false, true) => match self.reopen(&url) {
                Ok(()) => Link::Back,
                Err(_) => Link::Away,
            },
        }
    }

    fn reopen(&mut self, url: &str) -> Result<(), ExportError> {
        let rec = rerun::RecordingStreamBuilder::new("bridgebounds")
            .recording_id(self.recording_id.clone())
            .connect_grpc_opts(url.to_string())
            .map_err(rr)?;
        send_legend(&rec)?;
        self.rec = Some(rec);
        self.road_sent = false;
        if let Some((bounds, report)) = self.last.take() {
            let runs: Vec<String> = report.runs.iter().map(|r| r.run.clone()).collect();
            for run in &runs {
                self.judged(&bounds, &report, run)?;
            }
        }
        Ok(())
    }

    /// New samples of a run being recorded.
    pub fn measured(&mut self, run: &str, series: &[SensorSeries]) -> Result<(), ExportError> {
        let Some(rec) = &self.rec else { return Ok(()) };
        for s in series.iter().filter(|s| !s.log_time.is_empty()) {
            let (unit, scale) = unit_label(&s.unit, &s.quantity);
            let path = format!("live/{run}/{}/{}", s.quantity, s.sensor_id);
            rec.log_static(
                path.as_str(),
                &rerun::SeriesLines::new()
                    .with_colors([col(MEASURED)])
                    .with_names([format!("{} measured, live [{unit}]", s.sensor_id)]),
            )
            .map_err(rr)?;
            rec.send_columns(
                path.as_str(),
                [TimeColumn::new_timestamp_nanos_since_epoch(
                    "time",
                    s.log_time.iter().map(|&t| t as i64),
                )],
                rerun::Scalars::new(s.value.iter().map(|v| v * scale))
                    .columns_of_unit_batches()
                    .map_err(rr)?,
            )
            .map_err(rr)?;
        }
        Ok(())
    }

    /// A judged run of the bounds file `bounds` (checked in `report`): its series, bounds,
    /// fit and verdicts, the scene, and the layout of every run in the file.
    pub fn judged(
        &mut self,
        bounds: &Path,
        report: &CheckReport,
        run: &str,
    ) -> Result<(), ExportError> {
        self.last = Some((bounds.to_path_buf(), report.clone()));
        let Some(rec) = &self.rec else { return Ok(()) };
        let (reader, _) = CampaignReader::open_verified(bounds)?;
        let check_runs: &[RunCheck] = &report.runs;
        let (bridge, _) = models(&reader)?;
        let marks = sensor_marks(reader.manifest(), &bridge);
        let groups = sensor_groups(reader.manifest());
        let clock = Clock::new(&reader, check_runs);
        send_run(rec, &reader, &clock, check_runs, run)?;
        log_scene(rec, &reader, &bridge, &marks, check_runs)?;
        if !self.road_sent {
            log_road(rec, &reader)?;
            self.road_sent = true;
        }
        let layouts: Vec<_> = reader
            .runs()
            .iter()
            .map(|r| {
                run_layout(
                    &r.id,
                    &groups,
                    check_runs,
                    &bridge,
                    &marks,
                    self.exaggeration,
                )
            })
            .collect();
        let active = reader.runs().iter().position(|r| r.id == run);
        let (bp, props) = layout::build(&layouts, active);
        layout::send(rec, bp, props)?;
        Ok(())
    }

    /// Delivers what is buffered and, for a file, renames it into place.
    pub fn finish(mut self) -> Result<(), ExportError> {
        if let Some(rec) = self.rec.take() {
            rec.flush_with_timeout(std::time::Duration::from_secs(10))
                .map_err(|e| {
                    ExportError::Rerun(format!("could not deliver the recording within 10 s: {e}"))
                })?;
        }
        if let Some(f) = self.file.take() {
            f.commit().map_err(|e| ExportError::Input(e.to_string()))?;
        }
        Ok(())
    }
}

fn send_legend(rec: &rerun::RecordingStream) -> Result<(), ExportError> {
    rec.log_static(
        "legend",
        &rerun::TextDocument::new(layout::legend_markdown())
            .with_media_type(rerun::MediaType::markdown()),
    )
    .map_err(rr)
}

/// One run's series of every sensor and its verdicts.
fn send_run(
    rec: &rerun::RecordingStream,
    reader: &CampaignReader,
    clock: &Clock,
    check_runs: &[RunCheck],
    run: &str,
) -> Result<(), ExportError> {
    let Some(r) = reader.run(run) else {
        return Ok(());
    };
    let windows = crate::predict::run_windows(std::slice::from_ref(r));
    let series = reader.sensor_windows(&windows)?.pop().unwrap_or_default();
    for s in &series {
        let b = reader.bounds_series(&s.sensor_id)?;
        let f = reader.fit_series(&s.sensor_id)?;
        let c = check_of(check_runs, run, &s.sensor_id);
        log_sensor_run(rec, clock, r, s, b.as_ref(), f.as_ref(), c)?;
    }
    let this: Vec<RunCheck> = check_runs
        .iter()
        .filter(|c| c.run == run)
        .cloned()
        .collect();
    log_verdicts(rec, reader, clock, &this)
}
