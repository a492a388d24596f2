//! The MCAP store: the one module that knows how a campaign is laid out in an MCAP file.
//!
//! Every pipeline stage hands its results to the next through an MCAP file written and read
//! here. Callers see plain arrays in SI ([`SensorSeries`], [`RoadProfile`], [`BoundsSeries`],
//! [`RunRecord`]) and never MCAP records. This module must not know about raw file formats
//! (that is `ingest`) or physics (`model`, `dynamics`): the bridge and vehicle model files
//! are opaque attachments to it.
//!
//! # Layout (store layout 1)
//!
//! | what | where |
//! |---|---|
//! | sensor samples | topic `/sensor/<id>/<quantity>` (`deflection` or `strain`), schema `bridgebounds.SensorSample` (`schemas/sensor_sample.json`): `{"value": SI or null, "flags": bits}`, **one message per sample**, `log_time` = sample time, `sequence` = TOA5 RECORD or row index |
//! | road profile | topic `/road/profile/<track>`, schema `bridgebounds.RoadProfileSample`: `{"x", "elevation", "flags"}` in m, one message per sample in increasing x, all at `log_time` = campaign start |
//! | runs | topic `/run/<id>`, schema `bridgebounds.Run` (`schemas/run.json`), one message at the run's start |
//! | bounds (predict) | topic `/bounds/<id>/<quantity>`, schema `bridgebounds.BoundsSample`: `{"midpoint", "lower", "upper"}` in SI, same `log_time`s as the measured channel |
//! | manifest | attachment `campaign.toml` (`application/toml`), verbatim |
//! | model and raw files | attachments named by their manifest path (`bridge.toml`, `raw/run1.dat`, …) |
//! | campaign facts | metadata records `campaign`, `ingest`, `quality`, `intervals`, `road_profile` |
//!
//! Channel metadata carries the unit (`unit`, SI) and the sensor's description (girder, span,
//! position, calibration, raw unit, sample rate, valid range, noise). Messages are JSON with
//! `jsonschema` schemas whose text is the files in `schemas/`; chunks are zstd-compressed;
//! the summary, chunk indexes and message indexes are always written. `log_time` is
//! nanoseconds since the Unix epoch (UTC) of the real test time.
//!
//! **Why one message per sample.** It is the layout the Foxglove Plot panel and `mcap cat`
//! understand without a custom decoder (`/sensor/G1-D/deflection.value`), and message
//! indexes then give random access by time to the sample. Its costs were measured with
//! `cargo run --release --example bench_ingest` (14 sensors × 200 Hz, 5.04 M samples, on
//! the 2-core reference machine shared with other builds): the whole ingest runs at about
//! 1.7 M samples/s (3.0 s), above the 1 M/s target, and reads back at about 3 M samples/s.
//! The price is size: the message index costs 16 B per sample, uncompressed, so 5 M samples
//! take 37 MiB of zstd chunks plus 77 MiB of indexes (plus the raw files as attachments).
//! Batching samples into arrays would shrink and speed this up but would lose direct
//! plotting, so it was not needed. The MCAP writer's zstd stream is single-threaded (its
//! multi-threaded mode took a lock per record and was slower), so merging and JSON encoding
//! run on a second thread that feeds it batches.
//!
//! # API for later stages
//!
//! - [`CampaignReader::open`] → [`CampaignReader::manifest`], [`CampaignReader::sensor_series`],
//!   [`CampaignReader::all_sensor_series`], [`CampaignReader::road_profile`],
//!   [`CampaignReader::runs`], [`CampaignReader::attachment`], [`CampaignReader::metadata`],
//!   [`CampaignReader::bounds_series`].
//! - [`CampaignWriter::create`] → [`CampaignWriter::copy_from`] (all channels, messages,
//!   attachments, metadata) → [`CampaignWriter::add_bounds_channel`] /
//!   [`CampaignWriter::write_bounds_series`] (or [`CampaignWriter::add_custom_channel`] +
//!   [`CampaignWriter::write_json`] for other message types) → [`CampaignWriter::set_metadata`] →
//!   [`CampaignWriter::finish`] (temp file renamed into place).
//! - [`verify_file`]: validates chunk, data-section, summary and attachment CRCs, so a
//!   corrupted file can be reported as invalid data.
//! - [`CampaignReader::from_source`] over a [`RandomAccess`] source: readers and the CRC
//!   check read the file by offset (one chunk, or a fixed-size piece, at a time), so memory
//!   is bounded by a chunk and by what the caller keeps, not by the file.
//! - [`FileInfo::read`]: an `mcap info`-style summary of any MCAP file, read through
//!   positioned reads (the summary and the records it names, never the whole file).
//! - [`spill`]: samples spilled to temporary files while `ingest` writes, merged by
//!   [`write_ingested`] like series in memory.

mod codec;
mod info;
mod reader;
pub mod records;
pub mod schemas;
pub mod source;
pub mod spill;
pub mod structure;
mod verify;
mod writer;

pub use codec::{BoundsSample, ProfileSampleMsg, SensorSampleMsg};
pub use info::{
    render_run_rates, run_rates, AttachmentInfo, ChannelInfo, FileInfo, RunChannelRate, RunRates,
};
pub use reader::{CampaignReader, RawChannelMessage};
pub use records::{BoundsSeries, RunFileRecord, RunRecord, RunSensorQuality};
pub use source::{FileSource, MemSource, RandomAccess};
pub use verify::{verify_bytes, verify_file, VerifyReport};
pub use writer::{
    write_ingested, CampaignWriter, ChannelId, IngestedCampaign, InputFile, WriteSummary,
};

pub use crate::campaign::{ProfileTrack, RoadProfile, SensorSeries};

/// Version of the layout described above, stored as `ingest.layout` metadata.
pub const LAYOUT_VERSION: &str = "1";

/// Name of the manifest attachment.
pub const MANIFEST_ATTACHMENT: &str = "campaign.toml";

/// Topic of a sensor's measured samples.
pub fn sensor_topic(sensor_id: &str, quantity: &str) -> String {
    format!("/sensor/{sensor_id}/{quantity}")
}

/// Topic of a sensor's predicted bounds.
pub fn bounds_topic(sensor_id: &str, quantity: &str) -> String {
    format!("/bounds/{sensor_id}/{quantity}")
}

/// Topic of a sensor's best-fit history (the in-box fit of the predict stage), with the
/// sensor-sample schema: `value` is the fitted model response plus the fitted baseline.
pub fn fit_topic(sensor_id: &str, quantity: &str) -> String {
    format!("/fit/{sensor_id}/{quantity}")
}

/// Topic of a road-profile track.
pub fn profile_topic(track: &str) -> String {
    format!("/road/profile/{track}")
}

/// Topic of a run description.
pub fn run_topic(run_id: &str) -> String {
    format!("/run/{run_id}")
}

/// Errors of the store: files that cannot be written, read, or are not valid MCAP or not
/// a bridgebounds campaign.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("{path}: {action}: {source}")]
    Io {
        path: String,
        action: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// The MCAP library reported an error (bad structure, truncated file…).
    #[error("{path}: invalid or truncated MCAP: {source}")]
    Mcap {
        path: String,
        #[source]
        source: mcap::McapError,
    },
    /// A CRC or a structural check failed: the data cannot be trusted.
    #[error("{path}: corrupted MCAP: {detail}")]
    Corrupt { path: String, detail: String },
    /// A valid MCAP file that is not a bridgebounds campaign (or of an unknown layout).
    #[error("{path}: not a bridgebounds campaign file: {detail}")]
    NotCampaign { path: String, detail: String },
    /// A message does not decode as its schema says.
    #[error("{path}: topic {topic}, message {sequence}: {detail}")]
    BadMessage {
        path: String,
        topic: String,
        sequence: u32,
        detail: String,
    },
    /// A sensor, track or channel that the file does not hold.
    #[error("{path}: {what}")]
    Missing { path: String, what: String },
    /// The output would overwrite an input.
    #[error(
        "refusing to write {output}: it is an input file ({input}); choose another output path"
    )]
    OverwriteInput { output: String, input: String },
    /// The output rule refused the destination (see `crate::output`).
    #[error(transparent)]
    Output(crate::output::OutputError),
    /// The manifest stored in the file does not parse.
    #[error(transparent)]
    Manifest(#[from] crate::campaign::CampaignError),
    /// The caller used the writer wrongly (unknown channel, message on a closed writer…).
    #[error("{0}")]
    Usage(String),
}

impl StoreError {
    /// A damaged file `path` (shown as in messages), with what is wrong with it.
    pub(crate) fn corrupt(path: &str, detail: String) -> StoreError {
        StoreError::Corrupt {
            path: path.to_string(),
            detail,
        }
    }

    /// True when the file itself is damaged or not MCAP (the `check` stage reports this as
    /// invalid data, exit code 2), as opposed to an I/O or usage problem.
    pub fn is_invalid_data(&self) -> bool {
        matches!(
            self,
            StoreError::Mcap { .. } | StoreError::Corrupt { .. } | StoreError::BadMessage { .. }
        )
    }
}

pub(crate) fn mcap_err(path: &str) -> impl Fn(mcap::McapError) -> StoreError + '_ {
    move |source| match source {
        mcap::McapError::BadChunkCrc { .. }
        | mcap::McapError::BadDataCrc { .. }
        | mcap::McapError::BadSummaryCrc { .. }
        | mcap::McapError::BadAttachmentCrc { .. } => StoreError::Corrupt {
            path: path.to_string(),
            detail: source.to_string(),
        },
        source => StoreError::Mcap {
            path: path.to_string(),
            source,
        },
    }
}

/// Runs `f`, turning a panic inside the MCAP library (seen on some malformed files,
/// foxglove/mcap#1814) into a [`StoreError::Corrupt`].
pub(crate) fn guard<T>(
    path: &str,
    f: impl FnOnce() -> Result<T, StoreError>,
) -> Result<T, StoreError> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "panic while decoding".into());
            Err(StoreError::Corrupt {
                path: path.to_string(),
                detail: format!("malformed record ({msg})"),
            })
        }
    }
}
