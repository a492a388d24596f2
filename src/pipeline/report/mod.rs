//! The check report a test engineer sends to the bridge owner: one self-contained HTML file
//! (no external scripts, styles or fonts) with the campaign's description, the verdicts as a
//! sensors × runs matrix, and per run the reasons, the alignment, the fitted parameters and
//! one SVG plot per sensor; the same plots as PNG files for a written report.
//!
//! It lays out what it is given: the check's [`CheckReport`] (or none, for a file without
//! bounds) and the series read from the store ([`ReportData::from_reader`]). It must not
//! know how bounds are predicted or how verdicts are decided, and never re-runs the check:
//! the samples it marks outside are the ones the check counted ([`SensorCheck::outside_ns`]).
//!
//! [`figure`] turns one channel into a plot model in pixels (decimated: min/max per pixel
//! column, then Douglas–Peucker within 0.3 px, so peaks are kept and smooth curves cost a few
//! dozen points); [`svg`] and [`raster`] draw that model; `html` writes the page.

pub mod figure;
mod font;
mod html;
pub mod raster;
pub mod svg;

use crate::campaign::Manifest;
use crate::check::{CheckReport, SensorCheck};
use crate::store::records::{from_metadata, prediction_record_name, PredictionRecord};
use crate::store::{CampaignReader, StoreError};
use sha2::{Digest, Sha256};

pub use html::render_html;

/// The bounds of one channel in one run, SI, times in s since entry.
#[derive(Clone, Debug, Default)]
pub struct ChannelBounds {
    pub t: Vec<f64>,
    pub lower: Vec<f64>,
    pub midpoint: Vec<f64>,
    pub upper: Vec<f64>,
}

/// One sensor in one run: what is plotted, SI, times in s since entry.
#[derive(Clone, Debug, Default)]
pub struct Channel {
    pub sensor: String,
    pub quantity: String,
    pub unit: String,
    /// Plotted time range.
    pub window_s: (f64, f64),
    pub t: Vec<f64>,
    /// NaN where the sample is invalid.
    pub measured: Vec<f64>,
    pub bounds: Option<ChannelBounds>,
    pub fit_t: Vec<f64>,
    pub fit_value: Vec<f64>,
    /// Times of the samples the check counted outside the envelope.
    pub outside_s: Vec<f64>,
    /// The envelope the check judged against (bounds widened in time and by the
    /// tolerance), when there is a check: `t`, `lower` and `upper` used, `midpoint` empty.
    pub envelope: Option<ChannelBounds>,
    /// Declared missing in this run by the manifest.
    pub declared_missing: bool,
    /// True when time 0 is the run's start, not the entry (no prediction, no recorded entry).
    pub from_start: bool,
}

impl Channel {
    /// True when the run holds no valid sample of the sensor.
    pub fn no_samples(&self) -> bool {
        self.measured.iter().all(|v| !v.is_finite())
    }

    /// What the plot says instead of a line when there is no sample.
    pub fn no_data_note(&self) -> String {
        if self.declared_missing {
            "declared missing in this run: no samples".into()
        } else {
            "no samples of this sensor in this run".into()
        }
    }
}

/// One run: its time frame and its channels in manifest order.
#[derive(Clone, Debug, Default)]
pub struct RunData {
    pub id: String,
    pub entry_ns: u64,
    pub window_ns: (u64, u64),
    /// The prediction method, when the file holds a prediction.
    pub method: Option<String>,
    pub channels: Vec<Channel>,
}

/// An input file and its SHA-256.
#[derive(Clone, Debug)]
pub struct InputHash {
    pub name: String,
    pub bytes: u64,
    pub sha256: String,
}

/// Everything the report shows.
#[derive(Clone, Debug)]
pub struct ReportData {
    /// The file the report was made from, as shown.
    pub source: String,
    pub manifest: Manifest,
    pub check: Option<CheckReport>,
    /// Why there is no check (a file without bounds).
    pub no_check: Option<String>,
    pub runs: Vec<RunData>,
    /// The MCAP file first, then every file attached to it (the campaign's inputs).
    pub inputs: Vec<InputHash>,
}

fn secs(t: u64, entry: u64) -> f64 {
    (t as f64 - entry as f64) * 1e-9
}

impl ReportData {
    /// Reads the series of every run from `reader`; `check` is its check (`None` when the
    /// file holds no bounds, `no_check` says why).
    pub fn from_reader(
        reader: &CampaignReader,
        check: Option<&CheckReport>,
        no_check: Option<String>,
    ) -> Result<ReportData, StoreError> {
        let m = reader.manifest();
        let series = reader.all_sensor_series()?;
        let mut bounds = Vec::new();
        let mut fits = Vec::new();
        for s in &m.sensors {
            bounds.push(reader.bounds_series(&s.id)?);
            fits.push(reader.fit_series(&s.id)?);
        }
        let mut runs = Vec::new();
        for run in reader.runs() {
            let rec: Option<PredictionRecord> = reader
                .metadata(&prediction_record_name(&run.id))
                .and_then(|md| from_metadata(md).ok());
            let (entry, window) = match &rec {
                Some(r) => (r.alignment.entry_ns, r.window_ns),
                None => (
                    run.entry_time_ns.unwrap_or(run.start_ns),
                    (run.start_ns, run.end_ns),
                ),
            };
            let rc = check.and_then(|c| c.runs.iter().find(|r| r.run == run.id));
            let mut channels = Vec::new();
            for (k, s) in m.sensors.iter().enumerate() {
                let sc = rc.and_then(|r| r.sensors.iter().find(|c| c.sensor == s.id));
                let src = ChannelSource {
                    measured: &series[k],
                    bounds: bounds[k].as_ref(),
                    fit: fits[k].as_ref(),
                    check: sc,
                };
                let mut ch = channel(src, entry, window);
                ch.declared_missing = run.missing_sensors.contains(&s.id);
                ch.from_start = rec.is_none() && run.entry_time_ns.is_none();
                channels.push(ch);
            }
            runs.push(RunData {
                id: run.id.clone(),
                entry_ns: entry,
                window_ns: window,
                method: rec.map(|r| r.method),
                channels,
            });
        }
        Ok(ReportData {
            source: reader.path().display().to_string(),
            manifest: m.clone(),
            check: check.cloned(),
            no_check,
            runs,
            inputs: input_hashes(reader)?,
        })
    }
}

/// The MCAP file and every attachment, hashed (each read in pieces, never held).
fn input_hashes(reader: &CampaignReader) -> Result<Vec<InputHash>, StoreError> {
    let name = reader
        .path()
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| reader.path().display().to_string());
    let mut v = vec![hash_pieces(&name, |f| reader.stream_file(f))?];
    for a in reader.attachment_sources()? {
        v.push(hash_pieces(&a.name, |f| a.stream(f))?);
    }
    Ok(v)
}

/// The hash of bytes that `stream` passes on in pieces.
fn hash_pieces(
    name: &str,
    stream: impl FnOnce(&mut dyn FnMut(&[u8]) -> Result<(), StoreError>) -> Result<(), StoreError>,
) -> Result<InputHash, StoreError> {
    let mut h = Sha256::new();
    let mut bytes = 0u64;
    stream(&mut |p: &[u8]| {
        h.update(p);
        bytes += p.len() as u64;
        Ok(())
    })?;
    Ok(InputHash {
        name: name.to_string(),
        bytes,
        sha256: h.finalize().iter().map(|b| format!("{b:02x}")).collect(),
    })
}

struct ChannelSource<'a> {
    measured: &'a crate::campaign::SensorSeries,
    bounds: Option<&'a crate::store::BoundsSeries>,
    fit: Option<&'a (Vec<u64>, Vec<f64>)>,
    check: Option<&'a SensorCheck>,
}

/// The part of a sensor's series inside the run's window.
fn channel(src: ChannelSource, entry: u64, (w0, w1): (u64, u64)) -> Channel {
    let s = src.measured;
    let r = s.log_time.partition_point(|&t| t < w0)..s.log_time.partition_point(|&t| t <= w1);
    let mut ch = Channel {
        sensor: s.sensor_id.clone(),
        quantity: s.quantity.clone(),
        unit: s.unit.clone(),
        window_s: (secs(w0, entry), secs(w1, entry)),
        t: s.log_time[r.clone()]
            .iter()
            .map(|&t| secs(t, entry))
            .collect(),
        measured: r
            .clone()
            .map(|i| {
                if s.flags[i] & crate::campaign::flags::INVALID != 0 {
                    f64::NAN
                } else {
                    s.value[i]
                }
            })
            .collect(),
        ..Default::default()
    };
    if let Some(b) = src.bounds {
        let r = b.log_time.partition_point(|&t| t < w0)..b.log_time.partition_point(|&t| t <= w1);
        if !r.is_empty() {
            ch.bounds = Some(ChannelBounds {
                t: b.log_time[r.clone()]
                    .iter()
                    .map(|&t| secs(t, entry))
                    .collect(),
                lower: b.lower[r.clone()].to_vec(),
                midpoint: b.midpoint[r.clone()].to_vec(),
                upper: b.upper[r].to_vec(),
            });
        }
    }
    if let Some((ft, fv)) = src.fit {
        let r = ft.partition_point(|&t| t < w0)..ft.partition_point(|&t| t <= w1);
        ch.fit_t = ft[r.clone()].iter().map(|&t| secs(t, entry)).collect();
        ch.fit_value = fv[r].to_vec();
    }
    if let Some(c) = src.check {
        ch.outside_s = c.outside_ns.iter().map(|&t| secs(t, entry)).collect();
        ch.envelope = c.envelope.as_ref().map(|e| ChannelBounds {
            t: e.log_time.iter().map(|&t| secs(t, entry)).collect(),
            lower: e.lower.clone(),
            midpoint: vec![],
            upper: e.upper.clone(),
        });
    }
    ch
}

/// File name of a channel's PNG: `<run>_<sensor>.png`.
pub fn png_name(run: &str, sensor: &str) -> String {
    let clean = |s: &str| {
        s.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect::<String>()
    };
    format!("{}_{}.png", clean(run), clean(sensor))
}

/// The check of one sensor in one run, if any.
pub fn sensor_check<'a>(data: &'a ReportData, run: &str, sensor: &str) -> Option<&'a SensorCheck> {
    data.check
        .as_ref()?
        .runs
        .iter()
        .find(|r| r.run == run)?
        .sensors
        .iter()
        .find(|c| c.sensor == sensor)
}

/// The figure of every channel of every run, in report order.
pub fn figures(data: &ReportData) -> Vec<(String, String, figure::Figure)> {
    let mut v = Vec::new();
    for run in &data.runs {
        for ch in &run.channels {
            let c = sensor_check(data, &run.id, &ch.sensor);
            let title = format!("{} · {} · run {}", ch.sensor, ch.quantity, run.id);
            v.push((
                run.id.clone(),
                ch.sensor.clone(),
                figure::Figure::channel(ch, c, &title),
            ));
        }
    }
    v
}

/// Every plot as a PNG file: `(file name, bytes)`.
pub fn png_files(data: &ReportData) -> Vec<(String, Vec<u8>)> {
    use rayon::prelude::*;
    figures(data)
        .par_iter()
        .map(|(run, sensor, f)| (png_name(run, sensor), raster::render_png(f)))
        .collect()
}
