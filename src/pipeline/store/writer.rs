//! Writing campaign MCAP files: the generic [`CampaignWriter`] used by every stage and
//! [`write_ingested`], which lays out a freshly ingested campaign.
//!
//! Output goes to a temporary file in the destination's directory and is renamed into place
//! by [`CampaignWriter::finish`]; a writer dropped before `finish` removes its temporary
//! file. Attachments and metadata are queued and written after the last message, so they
//! never split chunks; queued attachments copied from a reader are read from its file in
//! pieces when they are written (with their CRC checked against the record's), never held,
//! and [`CampaignWriter::attach_now`] writes borrowed bytes at once when no message follows
//! (ingest's raw files: the same records in the same order, without a copy). Messages are
//! copied from a reader one chunk at a time.

use super::codec::{encode_bounds, encode_profile, encode_sensor, BoundsSample};
use super::reader::{AttachmentSource, CampaignReader};
use super::records::{BoundsSeries, RunRecord};
use super::schemas::MessageSchema;
use super::spill::{Sample, SeriesCursor, SpilledSeries};
use super::{mcap_err, profile_topic, run_topic, StoreError, LAYOUT_VERSION, MANIFEST_ATTACHMENT};
use crate::campaign::time::format_ns;
use crate::campaign::{Manifest, ProfileTrack, RoadProfile, Sensor, SensorSeries};
use crate::progress::{self, Progress};
use serde::Serialize;
use std::borrow::Cow;
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// A channel of the file being written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ChannelId(pub u16);

/// What [`CampaignWriter::finish`] wrote.
#[derive(Debug, Clone)]
pub struct WriteSummary {
    pub path: PathBuf,
    pub messages: u64,
    pub channels: usize,
    pub attachments: usize,
    pub metadata: usize,
    pub bytes: u64,
}

struct PendingAttachment {
    name: String,
    media_type: String,
    log_time: u64,
    data: AttachmentBytes,
}

/// The bytes of a queued attachment: owned, or an attachment of an input file, read from it
/// in pieces when written (copied from a [`CampaignReader`] without holding it).
enum AttachmentBytes {
    Owned(Vec<u8>),
    Source(AttachmentSource),
}

/// Writes one MCAP file of the store layout.
///
/// ```no_run
/// # use bridgebounds_pipeline::store::*;
/// # fn f() -> Result<(), StoreError> {
/// let input = CampaignReader::open("campaign.mcap".as_ref())?;
/// let mut w = CampaignWriter::create("campaign.bounds.mcap".as_ref(), &[input.path().to_path_buf()])?;
/// w.copy_from(&input)?;
/// let ch = w.add_bounds_channel("G1-D", "deflection", "m", Default::default())?;
/// w.write_bounds(ch, 1_777_821_300_000_000_000, 0, &BoundsSample { midpoint: -1e-3, lower: -1.2e-3, upper: -0.8e-3 })?;
/// w.set_metadata("predict", [("method".to_string(), "taylor".to_string())].into());
/// w.finish()?;
/// # Ok(()) }
/// ```
pub struct CampaignWriter {
    dest: PathBuf,
    atomic: Option<crate::output::AtomicFile>,
    shown: String,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    schema_ids: HashMap<MessageSchema, u16>,
    topics: HashMap<String, ChannelId>,
    attachments: Vec<PendingAttachment>,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    buf: Vec<u8>,
    messages: u64,
}

impl CampaignWriter {
    /// Starts writing `dest` (through a temporary file next to it). Fails if `dest` is one of
    /// `inputs` (or the same file under another name).
    pub fn create(dest: &Path, inputs: &[PathBuf]) -> Result<CampaignWriter, StoreError> {
        let shown = dest.display().to_string();
        // The output rule (crate::output): never an input, never a non-regular file; the
        // --force decision belongs to the caller, so an existing regular file is replaced.
        let mut atomic =
            crate::output::AtomicFile::create(dest, inputs, true).map_err(|e| match e {
                crate::output::OutputError::SameAsInput { output, input } => {
                    StoreError::OverwriteInput { output, input }
                }
                other => StoreError::Output(other),
            })?;
        let file = atomic.file().try_clone().map_err(|source| StoreError::Io {
            path: shown.clone(),
            action: "create temporary output",
            source,
        })?;
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .library(format!(
                "bridgebounds {} (mcap-rs 0.26)",
                env!("CARGO_PKG_VERSION")
            ))
            .chunk_size(Some(mcap::WriteOptions::DEFAULT_CHUNK_SIZE))
            .compression_level(1)
            .compression_threads(0);
        let writer = opts
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(mcap_err(&shown));
        let writer = writer?;
        Ok(CampaignWriter {
            dest: dest.to_path_buf(),
            atomic: Some(atomic),
            shown,
            writer: Some(writer),
            schema_ids: HashMap::new(),
            topics: HashMap::new(),
            attachments: Vec::new(),
            metadata: Vec::new(),
            buf: Vec::with_capacity(128),
            messages: 0,
        })
    }

    fn w(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, StoreError> {
        self.writer
            .as_mut()
            .ok_or_else(|| StoreError::Usage("writer already finished".into()))
    }

    fn schema_id(&mut self, schema: MessageSchema) -> Result<u16, StoreError> {
        if let Some(&id) = self.schema_ids.get(&schema) {
            return Ok(id);
        }
        let shown = self.shown.clone();
        let id = self
            .w()?
            .add_schema(
                schema.name(),
                MessageSchema::ENCODING,
                schema.text().as_bytes(),
            )
            .map_err(mcap_err(&shown))?;
        self.schema_ids.insert(schema, id);
        Ok(id)
    }

    /// Adds a JSON channel with one of the store's schemas. Channel metadata values are strings.
    pub fn add_channel(
        &mut self,
        topic: &str,
        schema: MessageSchema,
        metadata: BTreeMap<String, String>,
    ) -> Result<ChannelId, StoreError> {
        if self.topics.contains_key(topic) {
            return Err(StoreError::Usage(format!(
                "{}: channel {topic} already exists",
                self.shown
            )));
        }
        let sid = self.schema_id(schema)?;
        let shown = self.shown.clone();
        let id = self
            .w()?
            .add_channel(sid, topic, MessageSchema::MESSAGE_ENCODING, &metadata)
            .map_err(mcap_err(&shown))?;
        self.topics.insert(topic.to_string(), ChannelId(id));
        Ok(ChannelId(id))
    }

    /// Adds a JSON channel with a schema of the caller's own (`schema_text` is a JSON Schema;
    /// identical schemas are stored once). For message types the store does not define.
    pub fn add_custom_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_text: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<ChannelId, StoreError> {
        if self.topics.contains_key(topic) {
            return Err(StoreError::Usage(format!(
                "{}: channel {topic} already exists",
                self.shown
            )));
        }
        let shown = self.shown.clone();
        let w = self.w()?;
        let sid = w
            .add_schema(schema_name, MessageSchema::ENCODING, schema_text.as_bytes())
            .map_err(mcap_err(&shown))?;
        let id = w
            .add_channel(sid, topic, MessageSchema::MESSAGE_ENCODING, &metadata)
            .map_err(mcap_err(&shown))?;
        self.topics.insert(topic.to_string(), ChannelId(id));
        Ok(ChannelId(id))
    }

    /// The channel of a topic already added or copied.
    pub fn channel(&self, topic: &str) -> Option<ChannelId> {
        self.topics.get(topic).copied()
    }

    /// Adds `/sensor/<id>/<quantity>` with the sensor's description as channel metadata.
    pub fn add_sensor_channel(&mut self, sensor: &Sensor) -> Result<ChannelId, StoreError> {
        self.add_channel(
            &sensor.topic(),
            MessageSchema::SensorSample,
            sensor_channel_metadata(sensor),
        )
    }

    /// Adds `/bounds/<id>/<quantity>` (unit: the SI unit of the values, `m` or `m/m`).
    /// `extra` is merged into the channel metadata (e.g. method, peak bounds).
    pub fn add_bounds_channel(
        &mut self,
        sensor_id: &str,
        quantity: &str,
        unit: &str,
        extra: BTreeMap<String, String>,
    ) -> Result<ChannelId, StoreError> {
        let mut md = extra;
        md.insert("sensor_id".into(), sensor_id.into());
        md.insert("quantity".into(), quantity.into());
        md.insert("unit".into(), unit.into());
        md.insert(
            "measured_topic".into(),
            super::sensor_topic(sensor_id, quantity),
        );
        self.add_channel(
            &super::bounds_topic(sensor_id, quantity),
            MessageSchema::BoundsSample,
            md,
        )
    }

    /// Writes a message whose payload is already encoded.
    #[inline]
    pub fn write_raw(
        &mut self,
        ch: ChannelId,
        log_time: u64,
        sequence: u32,
        data: &[u8],
    ) -> Result<(), StoreError> {
        let header = mcap::records::MessageHeader {
            channel_id: ch.0,
            sequence,
            log_time,
            publish_time: log_time,
        };
        let shown = &self.shown;
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| StoreError::Usage("writer already finished".into()))?;
        w.write_to_known_channel(&header, data)
            .map_err(mcap_err(shown))?;
        self.messages += 1;
        Ok(())
    }

    /// Serializes `value` as JSON and writes it.
    pub fn write_json<T: Serialize>(
        &mut self,
        ch: ChannelId,
        log_time: u64,
        sequence: u32,
        value: &T,
    ) -> Result<(), StoreError> {
        let data = serde_json::to_vec(value)
            .map_err(|e| StoreError::Usage(format!("cannot encode message: {e}")))?;
        self.write_raw(ch, log_time, sequence, &data)
    }

    /// Writes one sensor sample (SI; NaN/∞ are written as null).
    #[inline]
    pub fn write_sensor_sample(
        &mut self,
        ch: ChannelId,
        log_time: u64,
        sequence: u32,
        value: f64,
        flags: u8,
    ) -> Result<(), StoreError> {
        let mut buf = std::mem::take(&mut self.buf);
        encode_sensor(&mut buf, value, flags);
        let r = self.write_raw(ch, log_time, sequence, &buf);
        self.buf = buf;
        r
    }

    /// Writes one bounds sample.
    pub fn write_bounds(
        &mut self,
        ch: ChannelId,
        log_time: u64,
        sequence: u32,
        b: &BoundsSample,
    ) -> Result<(), StoreError> {
        let mut buf = std::mem::take(&mut self.buf);
        encode_bounds(&mut buf, b);
        let r = self.write_raw(ch, log_time, sequence, &buf);
        self.buf = buf;
        r
    }

    /// Writes a whole bounds series (sequence = sample index).
    pub fn write_bounds_series(
        &mut self,
        ch: ChannelId,
        s: &BoundsSeries,
    ) -> Result<(), StoreError> {
        for i in 0..s.log_time.len() {
            let b = BoundsSample {
                midpoint: s.midpoint[i],
                lower: s.lower[i],
                upper: s.upper[i],
            };
            self.write_bounds(ch, s.log_time[i], i as u32, &b)?;
        }
        Ok(())
    }

    /// Queues a metadata record (written at `finish`); replaces a queued record of the same name.
    pub fn set_metadata(&mut self, name: &str, map: BTreeMap<String, String>) {
        if let Some(slot) = self.metadata.iter_mut().find(|(n, _)| n == name) {
            slot.1 = map;
        } else {
            self.metadata.push((name.to_string(), map));
        }
    }

    /// Queues an attachment (written at `finish`); replaces a queued attachment of the same name.
    pub fn attach(&mut self, name: &str, media_type: &str, log_time: u64, data: Vec<u8>) {
        self.queue_attachment(name, media_type, log_time, AttachmentBytes::Owned(data));
    }

    /// Writes an attachment now, from borrowed bytes (no copy kept). Only when nothing is
    /// queued and no message follows: the file then holds the same records in the same
    /// order as if it had been queued with [`attach`](Self::attach).
    pub fn attach_now(
        &mut self,
        name: &str,
        media_type: &str,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), StoreError> {
        if !self.attachments.is_empty() {
            return Err(StoreError::Usage(format!(
                "{}: attach_now after queued attachments would change their order",
                self.shown
            )));
        }
        let shown = self.shown.clone();
        self.w()?
            .attach(&mcap::Attachment {
                log_time,
                create_time: log_time,
                name: name.to_string(),
                media_type: media_type.to_string(),
                data: Cow::Borrowed(data),
            })
            .map_err(mcap_err(&shown))
    }

    /// Like [`attach_now`](Self::attach_now), with the bytes streamed from the file `path` in
    /// pieces; `expected` is the `(size, CRC-32)` the caller read from it before, which the
    /// file must still have (checked before the attachment is finished: a mismatch leaves an
    /// unfinished writer, whose temporary file is removed).
    pub fn attach_now_from_file(
        &mut self,
        name: &str,
        media_type: &str,
        log_time: u64,
        path: &Path,
        expected: (u64, u32),
    ) -> Result<(), StoreError> {
        self.attach_from_file(name, media_type, log_time, path, expected, false)
    }

    /// Like [`attach_now_from_file`](Self::attach_now_from_file) for a file that may have
    /// grown since it was read (a record being written): the attachment is its first
    /// `expected.0` bytes, which must still have the CRC `expected.1`.
    pub fn attach_prefix_from_file(
        &mut self,
        name: &str,
        media_type: &str,
        log_time: u64,
        path: &Path,
        expected: (u64, u32),
    ) -> Result<(), StoreError> {
        self.attach_from_file(name, media_type, log_time, path, expected, true)
    }

    fn attach_from_file(
        &mut self,
        name: &str,
        media_type: &str,
        log_time: u64,
        path: &Path,
        expected: (u64, u32),
        prefix: bool,
    ) -> Result<(), StoreError> {
        if !self.attachments.is_empty() {
            return Err(StoreError::Usage(format!(
                "{}: attach_now after queued attachments would change their order",
                self.shown
            )));
        }
        let file_shown = path.display().to_string();
        let changed = |what: String| StoreError::Io {
            path: file_shown.clone(),
            action: "attach",
            source: std::io::Error::other(format!(
                "the file changed while it was being ingested ({what})"
            )),
        };
        let src = super::source::FileSource::open(path).map_err(|source| StoreError::Io {
            path: file_shown.clone(),
            action: "read",
            source,
        })?;
        use super::source::RandomAccess as _;
        if src.len() < expected.0 || (!prefix && src.len() != expected.0) {
            return Err(changed(format!(
                "{} bytes, {} when parsed",
                src.len(),
                expected.0
            )));
        }
        let shown = self.shown.clone();
        let header = mcap::records::AttachmentHeader {
            log_time,
            create_time: log_time,
            name: name.to_string(),
            media_type: media_type.to_string(),
        };
        let w = self.w()?;
        w.start_attachment(expected.0, header)
            .map_err(mcap_err(&shown))?;
        let mut h = crc32fast::Hasher::new();
        super::source::for_each_piece(&src, &file_shown, 0..expected.0, |p| {
            h.update(p);
            w.put_attachment_bytes(p).map_err(mcap_err(&shown))
        })?;
        let crc = h.finalize();
        if crc != expected.1 {
            return Err(changed(format!(
                "CRC {crc:08X}, {:08X} when parsed",
                expected.1
            )));
        }
        w.finish_attachment().map_err(mcap_err(&shown))
    }

    fn queue_attachment(
        &mut self,
        name: &str,
        media_type: &str,
        log_time: u64,
        data: AttachmentBytes,
    ) {
        let a = PendingAttachment {
            name: name.into(),
            media_type: media_type.into(),
            log_time,
            data,
        };
        if let Some(slot) = self.attachments.iter_mut().find(|p| p.name == name) {
            *slot = a;
        } else {
            self.attachments.push(a);
        }
    }

    /// Copies every channel, message, attachment and metadata record of `input`.
    pub fn copy_from(&mut self, input: &CampaignReader) -> Result<u64, StoreError> {
        self.copy_from_filtered(input, |_| true)
    }

    /// Like [`copy_from`](Self::copy_from), but only channels whose topic `keep` accepts
    /// (e.g. to drop old `/bounds/…` channels when predicting again).
    pub fn copy_from_filtered(
        &mut self,
        input: &CampaignReader,
        keep: impl Fn(&str) -> bool,
    ) -> Result<u64, StoreError> {
        let shown = self.shown.clone();
        let mut map: HashMap<u16, Option<u16>> = HashMap::new();
        let mut ids: Vec<_> = input.summary().channels.keys().copied().collect();
        ids.sort_unstable();
        let register =
            |this: &mut Self, ch: &mcap::Channel<'_>| -> Result<Option<u16>, StoreError> {
                if !keep(&ch.topic) {
                    return Ok(None);
                }
                let sid = match &ch.schema {
                    Some(s) => this
                        .w()?
                        .add_schema(&s.name, &s.encoding, &s.data)
                        .map_err(mcap_err(&shown))?,
                    None => 0,
                };
                let id = this
                    .w()?
                    .add_channel(sid, &ch.topic, &ch.message_encoding, &ch.metadata)
                    .map_err(mcap_err(&shown))?;
                this.topics.insert(ch.topic.clone(), ChannelId(id));
                Ok(Some(id))
            };
        for id in ids {
            let ch = input.summary().channels[&id].clone();
            let new = register(self, &ch)?;
            map.insert(id, new);
        }
        let mut copied = 0u64;
        // One chunk at a time, in file order. (Every channel of a campaign file is listed in
        // its summary; a message on a channel the summary does not list is not copied.)
        input.for_each_message_of_all(|ch, log_time, publish_time, sequence, data| {
            let Some(Some(cid)) = map.get(&ch).copied() else {
                return Ok(());
            };
            let header = mcap::records::MessageHeader {
                channel_id: cid,
                sequence,
                log_time,
                publish_time,
            };
            self.w()?
                .write_to_known_channel(&header, data)
                .map_err(mcap_err(&shown))?;
            self.messages += 1;
            copied += 1;
            Ok(())
        })?;
        for a in input.attachment_sources()? {
            let (name, media_type, log_time) = (a.name.clone(), a.media_type.clone(), a.log_time);
            self.queue_attachment(&name, &media_type, log_time, AttachmentBytes::Source(a));
        }
        for (name, map) in input.metadata_records() {
            self.set_metadata(name, map.clone());
        }
        Ok(copied)
    }

    /// Writes the queued attachments and metadata, the summary and indexes, and renames the
    /// temporary file into place.
    pub fn finish(mut self) -> Result<WriteSummary, StoreError> {
        let shown = self.shown.clone();
        let attachments = std::mem::take(&mut self.attachments);
        let metadata = std::mem::take(&mut self.metadata);
        let mut w = self
            .writer
            .take()
            .ok_or_else(|| StoreError::Usage("writer already finished".into()))?;
        for a in &attachments {
            write_attachment(&mut w, a, &shown)?;
        }
        for (name, map) in &metadata {
            w.write_metadata(&mcap::records::Metadata {
                name: name.clone(),
                metadata: map.clone(),
            })
            .map_err(mcap_err(&shown))?;
        }
        let summary = w.finish().map_err(mcap_err(&shown))?;
        let channels = summary.channels.len();
        let buffered = w.into_inner();
        let file = buffered.into_inner().map_err(|e| StoreError::Io {
            path: shown.clone(),
            action: "write",
            source: e.into_error(),
        })?;
        let bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        drop(file);
        let atomic = self
            .atomic
            .take()
            .ok_or_else(|| StoreError::Usage("writer already finished".into()))?;
        atomic.commit().map_err(StoreError::Output)?;
        Ok(WriteSummary {
            path: self.dest.clone(),
            messages: self.messages,
            channels,
            attachments: attachments.len(),
            metadata: metadata.len(),
            bytes,
        })
    }
}

/// Writes a queued attachment; one copied from a reader is streamed from its file.
fn write_attachment(
    w: &mut mcap::Writer<BufWriter<File>>,
    a: &PendingAttachment,
    shown: &str,
) -> Result<(), StoreError> {
    let header = mcap::records::AttachmentHeader {
        log_time: a.log_time,
        create_time: a.log_time,
        name: a.name.clone(),
        media_type: a.media_type.clone(),
    };
    match &a.data {
        AttachmentBytes::Owned(v) => {
            w.start_attachment(v.len() as u64, header)
                .map_err(mcap_err(shown))?;
            w.put_attachment_bytes(v).map_err(mcap_err(shown))?;
        }
        AttachmentBytes::Source(s) => {
            w.start_attachment(s.len(), header)
                .map_err(mcap_err(shown))?;
            s.stream(|piece| w.put_attachment_bytes(piece).map_err(mcap_err(shown)))?;
        }
    }
    w.finish_attachment().map_err(mcap_err(shown))
}

impl Drop for CampaignWriter {
    fn drop(&mut self) {
        if let Some(w) = self.writer.take() {
            // Not finished: abandon the temporary file. Dropping the mcap writer would try to
            // finish it, so take its file out first; dropping `atomic` removes the file.
            let buffered = w.into_inner();
            drop(buffered);
        }
        self.atomic = None;
    }
}

fn fmt_f64(v: f64) -> String {
    format!("{v}")
}

/// Channel metadata describing a sensor (all values are strings).
pub fn sensor_channel_metadata(s: &Sensor) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    let u = s.data_unit();
    m.insert("sensor_id".into(), s.id.clone());
    m.insert("kind".into(), s.kind.quantity().into());
    m.insert("quantity".into(), s.kind.quantity().into());
    m.insert("unit".into(), s.kind.si_unit().into());
    m.insert("raw_unit".into(), u.symbol().into());
    m.insert("raw_to_si".into(), fmt_f64(u.to_si()));
    m.insert("scale".into(), fmt_f64(s.scale));
    m.insert("offset".into(), fmt_f64(s.offset));
    m.insert(
        "calibration".into(),
        format!("value[{}] = {} * raw + {}", u.symbol(), s.scale, s.offset),
    );
    m.insert("girder".into(), s.girder.to_string());
    m.insert("span".into(), s.span.to_string());
    m.insert("x_m".into(), fmt_f64(s.x.0));
    m.insert("y_m".into(), fmt_f64(s.y.0));
    m.insert("sample_rate_hz".into(), fmt_f64(s.sample_rate_hz));
    if let Some([lo, hi]) = s.valid_range {
        m.insert("valid_min".into(), fmt_f64(lo));
        m.insert("valid_max".into(), fmt_f64(hi));
        m.insert("valid_min_si".into(), fmt_f64(lo * u.to_si()));
        m.insert("valid_max_si".into(), fmt_f64(hi * u.to_si()));
    }
    if let Some(n) = s.noise {
        m.insert("noise".into(), fmt_f64(n));
        m.insert("noise_si".into(), fmt_f64(n * u.to_si()));
    }
    if s.kind == crate::campaign::SensorKind::Strain {
        m.insert(
            "fibre".into(),
            s.fibre
                .unwrap_or(crate::campaign::Fibre::Bottom)
                .as_str()
                .into(),
        );
    }
    if let Some(d) = &s.description {
        m.insert("description".into(), d.clone());
    }
    m
}

/// A file to attach verbatim.
#[derive(Debug, Clone)]
pub struct InputFile {
    /// Attachment name: the path as written in the manifest.
    pub name: String,
    pub media_type: String,
    /// The bytes (empty when `on_disk` is set).
    pub data: Vec<u8>,
    /// Where it was read from (protected from being overwritten).
    pub source: PathBuf,
    /// `(size, CRC-32)` of the bytes that were read and parsed, when they were released
    /// after parsing: the attachment is then streamed from `source` in pieces and must have
    /// that size and CRC (a file that changed during the ingest is an error, not a silently
    /// different attachment).
    pub on_disk: Option<(u64, u32)>,
    /// With `on_disk`: the bytes parsed are the file's first `size` bytes and the file may
    /// have grown since (a record still being written, `watch`); the attachment is that
    /// prefix, which must still have the CRC.
    pub prefix: bool,
}

/// Everything `ingest` produced, ready to be laid out in an MCAP file.
#[derive(Debug, Clone)]
pub struct IngestedCampaign<'a> {
    pub manifest: &'a Manifest,
    pub manifest_text: &'a str,
    pub manifest_path: PathBuf,
    /// Model, raw-data and profile files, attached verbatim.
    pub files: Vec<InputFile>,
    /// One per manifest sensor, in manifest order.
    pub series: Vec<SensorSeries>,
    /// One per manifest sensor, spilled to temporary files ([`crate::ingest::ingest`]);
    /// when not empty, it is written instead of `series` (then empty).
    pub spilled: Vec<SpilledSeries>,
    pub profile: RoadProfile,
    /// Channel metadata per profile track (merged with the store's own keys).
    pub profile_channel_metadata: Vec<BTreeMap<String, String>>,
    pub runs: Vec<RunRecord>,
    /// Extra metadata records (e.g. `road_profile` details from the ERD header).
    pub extra_metadata: Vec<(String, BTreeMap<String, String>)>,
}

/// What the metadata needs of one sensor's campaign series, in memory or spilled.
#[derive(Debug, Clone)]
pub struct SeriesSummary {
    pub sensor_id: String,
    pub samples: u64,
    pub quality: crate::campaign::QualityCounts,
    pub first_ns: Option<u64>,
    pub last_ns: Option<u64>,
}

impl IngestedCampaign<'_> {
    /// One summary per sensor channel, in manifest order.
    pub fn sensor_summaries(&self) -> Vec<SeriesSummary> {
        if !self.spilled.is_empty() {
            return self
                .spilled
                .iter()
                .map(|s| SeriesSummary {
                    sensor_id: s.sensor_id.clone(),
                    samples: s.len(),
                    quality: s.quality.clone(),
                    first_ns: s.first_ns,
                    last_ns: s.last_ns,
                })
                .collect();
        }
        self.series
            .iter()
            .map(|s| SeriesSummary {
                sensor_id: s.sensor_id.clone(),
                samples: s.len() as u64,
                quality: s.quality(),
                first_ns: s.log_time.first().copied(),
                last_ns: s.log_time.last().copied(),
            })
            .collect()
    }

    /// A reader of each sensor channel's samples, in manifest order.
    fn sensor_cursors(&self) -> Result<Vec<(String, SensorCursor<'_>)>, std::io::Error> {
        if !self.spilled.is_empty() {
            return self
                .spilled
                .iter()
                .map(|s| {
                    let mut c = s.cursor();
                    let first = c.next_sample()?;
                    Ok((
                        s.sensor_id.clone(),
                        SensorCursor::Spilled(c, first, s.len()),
                    ))
                })
                .collect();
        }
        Ok(self
            .series
            .iter()
            .map(|s| (s.sensor_id.clone(), SensorCursor::Memory(s, 0)))
            .collect())
    }
}

/// One sensor's samples in time order: a series in memory (and the next index) or a
/// spilled series (its cursor, the next sample and the length).
enum SensorCursor<'a> {
    Memory(&'a SensorSeries, usize),
    Spilled(SeriesCursor<'a>, Option<Sample>, u64),
}

impl SensorCursor<'_> {
    fn len(&self) -> u64 {
        match self {
            SensorCursor::Memory(s, _) => s.len() as u64,
            SensorCursor::Spilled(_, _, n) => *n,
        }
    }

    #[inline]
    fn peek(&self) -> Option<Sample> {
        match self {
            SensorCursor::Memory(s, i) => (*i < s.len()).then(|| Sample {
                t: s.log_time[*i],
                v: s.value[*i],
                flags: s.flags[*i],
                seq: s.sequence[*i],
            }),
            SensorCursor::Spilled(_, next, _) => *next,
        }
    }

    #[inline]
    fn advance(&mut self) -> std::io::Result<()> {
        match self {
            SensorCursor::Memory(_, i) => *i += 1,
            SensorCursor::Spilled(c, next, _) => *next = c.next_sample()?,
        }
        Ok(())
    }
}

enum Src<'a> {
    Sensor(ChannelId, SensorCursor<'a>),
    Profile(ChannelId, &'a ProfileTrack, u64),
    Run(ChannelId, &'a RunRecord),
}

impl Src<'_> {
    fn len(&self) -> u64 {
        match self {
            Src::Sensor(_, s) => s.len(),
            Src::Profile(_, t, _) => t.x.len() as u64,
            Src::Run(..) => 1,
        }
    }
    /// The time of the next message (`None`: none left), `emitted` messages being out.
    fn next_time(&self, emitted: bool) -> Option<u64> {
        match self {
            Src::Sensor(_, s) => s.peek().map(|x| x.t),
            Src::Profile(_, t, lt) => (!emitted && !t.x.is_empty()).then_some(*lt),
            Src::Run(_, r) => (!emitted).then_some(r.start_ns),
        }
    }
}

/// Encoded messages: `(channel, log_time, sequence, start, end)` into `data`.
struct Batch {
    data: Vec<u8>,
    msgs: Vec<(u16, u64, u32, u32, u32)>,
}

impl Batch {
    /// Adds a message; true when the batch is full.
    fn push(&mut self, ch: ChannelId, t: u64, seq: u32, data: &[u8]) -> bool {
        let a = self.data.len() as u32;
        self.data.extend_from_slice(data);
        self.msgs.push((ch.0, t, seq, a, self.data.len() as u32));
        self.msgs.len() >= BATCH_MESSAGES
    }
}

const BATCH_MESSAGES: usize = 8192;

fn new_batch(recycle: &std::sync::mpsc::Receiver<Batch>) -> Batch {
    match recycle.try_recv() {
        Ok(mut b) => {
            b.data.clear();
            b.msgs.clear();
            b
        }
        Err(_) => Batch {
            data: Vec::with_capacity(BATCH_MESSAGES * 40),
            msgs: Vec::with_capacity(BATCH_MESSAGES),
        },
    }
}

/// Emits source `k`'s messages into `batch` while it stays the earliest source (ties:
/// the lower index), up to a full batch; true when the batch is full.
fn emit_source(
    src: &mut Src<'_>,
    k: usize,
    limit: Option<(u64, usize)>,
    batch: &mut Batch,
    buf: &mut Vec<u8>,
) -> std::io::Result<bool> {
    let mut full = false;
    match src {
        Src::Sensor(ch, s) => {
            let mut first = true;
            while let Some(x) = s.peek() {
                if full || (!first && limit.is_some_and(|l| (x.t, k) > l)) {
                    break;
                }
                encode_sensor(buf, x.v, x.flags);
                full = batch.push(*ch, x.t, x.seq, buf);
                s.advance()?;
                first = false;
            }
        }
        Src::Profile(ch, tr, lt) => {
            for j in 0..tr.x.len() {
                encode_profile(buf, tr.x[j], tr.elevation[j], tr.flags[j]);
                batch.push(*ch, *lt, j as u32, buf);
            }
            full = batch.msgs.len() >= BATCH_MESSAGES;
        }
        Src::Run(ch, r) => {
            let data = serde_json::to_vec(*r).expect("a RunRecord always serializes");
            full = batch.push(*ch, r.start_ns, 0, &data);
        }
    }
    Ok(full)
}

/// Merges the sources by log_time (ties: source order) and encodes their messages into
/// batches; stops early when the writer stopped (the channel closed).
fn produce_batches(
    mut sources: Vec<Src<'_>>,
    tx: std::sync::mpsc::SyncSender<Batch>,
    recycle: std::sync::mpsc::Receiver<Batch>,
) -> std::io::Result<()> {
    let mut batch = new_batch(&recycle);
    let mut buf = Vec::with_capacity(128);
    let mut heap = BinaryHeap::with_capacity(sources.len());
    let mut emitted = vec![false; sources.len()];
    for (k, s) in sources.iter().enumerate() {
        if let Some(t) = s.next_time(false) {
            heap.push(Reverse((t, k)));
        }
    }
    while let Some(Reverse((_, k))) = heap.pop() {
        let limit = heap.peek().map(|Reverse(x)| *x);
        let full = emit_source(&mut sources[k], k, limit, &mut batch, &mut buf)?;
        emitted[k] = true;
        if let Some(t) = sources[k].next_time(true) {
            heap.push(Reverse((t, k)));
        }
        if full {
            let b = std::mem::replace(&mut batch, new_batch(&recycle));
            if tx.send(b).is_err() {
                return Ok(()); // the writer stopped on an error
            }
        }
    }
    if !batch.msgs.is_empty() {
        let _ = tx.send(batch);
    }
    Ok(())
}

/// Writes the merged batches as they come; returns the messages written, advancing `stage`
/// by them now and then.
fn write_batches(
    w: &mut CampaignWriter,
    rx: std::sync::mpsc::Receiver<Batch>,
    recycle: std::sync::mpsc::Sender<Batch>,
    stage: &progress::Stage<'_>,
) -> Result<u64, StoreError> {
    let (mut done, mut reported) = (0u64, 0u64);
    for batch in rx.iter() {
        for &(ch, t, seq, a, b) in &batch.msgs {
            w.write_raw(ChannelId(ch), t, seq, &batch.data[a as usize..b as usize])?;
        }
        done += batch.msgs.len() as u64;
        if done >= reported + (1 << 16) {
            stage.advance(done - reported);
            reported = done;
        }
        // The producer may have finished; a failed send just drops the buffer.
        let _ = recycle.send(batch);
    }
    stage.advance(done - reported);
    Ok(done)
}

/// The channels of an ingested campaign, in order (sensors in manifest order, then profile
/// tracks, then runs), each with the source of its messages.
fn add_ingested_channels<'a>(
    w: &mut CampaignWriter,
    c: &'a IngestedCampaign<'_>,
) -> Result<Vec<Src<'a>>, StoreError> {
    let m = c.manifest;
    let campaign_start = m.campaign.start.unix_ns();
    let mut sources = Vec::new();
    let cursors = c.sensor_cursors().map_err(|source| StoreError::Io {
        path: w.shown.clone(),
        action: "read spilled samples",
        source,
    })?;
    for (id, cursor) in cursors {
        let sensor = m
            .sensor(&id)
            .ok_or_else(|| StoreError::Usage(format!("series for unknown sensor {id}")))?;
        let ch = w.add_sensor_channel(sensor)?;
        sources.push(Src::Sensor(ch, cursor));
    }
    for (i, t) in c.profile.tracks.iter().enumerate() {
        let mut md = c
            .profile_channel_metadata
            .get(i)
            .cloned()
            .unwrap_or_default();
        md.insert("track".into(), t.name.clone());
        md.insert("unit".into(), "m".into());
        md.insert("y_m".into(), fmt_f64(t.y));
        md.insert("dx_m".into(), fmt_f64(t.dx()));
        md.insert("samples".into(), t.x.len().to_string());
        md.insert("source".into(), t.source.clone());
        if let Some((a, b)) = t.extent() {
            md.insert("x_min_m".into(), fmt_f64(a));
            md.insert("x_max_m".into(), fmt_f64(b));
        }
        let topic = profile_topic(&t.name);
        let ch = w.add_channel(&topic, MessageSchema::RoadProfileSample, md)?;
        sources.push(Src::Profile(ch, t, campaign_start));
    }
    for r in &c.runs {
        let mut md = BTreeMap::new();
        md.insert("run_id".into(), r.id.clone());
        let ch = w.add_channel(&run_topic(&r.id), MessageSchema::Run, md)?;
        sources.push(Src::Run(ch, r));
    }
    Ok(sources)
}

/// Writes every message in log_time order (ties: channel order) so the file plays back in
/// time. A second thread merges and encodes into batches while this one feeds the MCAP
/// writer (whose chunk compression is single-threaded), so the two overlap.
fn write_merged(
    w: &mut CampaignWriter,
    sources: Vec<Src<'_>>,
    progress: &dyn Progress,
) -> Result<(), StoreError> {
    let total: u64 = sources.iter().map(Src::len).sum();
    let stage = progress::stage(progress, "writing MCAP", total);
    let (tx, rx) = std::sync::mpsc::sync_channel::<Batch>(4);
    let (recycle_tx, recycle_rx) = std::sync::mpsc::channel::<Batch>();
    let shown = w.shown.clone();
    std::thread::scope(|scope| -> Result<(), StoreError> {
        let producer = scope.spawn(move || produce_batches(sources, tx, recycle_rx));
        // `rx` is dropped when writing ends, so a producer blocked on a full channel stops.
        let written = write_batches(w, rx, recycle_tx, &stage);
        let produced = producer
            .join()
            .map_err(|_| StoreError::Usage("the merge of the samples panicked".into()))?;
        written?;
        produced.map_err(|source| StoreError::Io {
            path: shown,
            action: "read spilled samples",
            source,
        })
    })?;
    Ok(())
}

/// Writes an ingested campaign to `dest` in the store layout and returns what was written.
/// Reports one stage, "writing MCAP", of one unit per message to `progress`.
pub fn write_ingested(
    dest: &Path,
    c: &IngestedCampaign<'_>,
    progress: &dyn Progress,
) -> Result<WriteSummary, StoreError> {
    let mut inputs: Vec<PathBuf> = c.files.iter().map(|f| f.source.clone()).collect();
    inputs.push(c.manifest_path.clone());
    let mut w = CampaignWriter::create(dest, &inputs)?;
    let sources = add_ingested_channels(&mut w, c)?;
    write_merged(&mut w, sources, progress)?;
    attach_ingested_files(&mut w, c)?;
    let summaries = c.sensor_summaries();
    w.set_metadata("campaign", campaign_metadata(c));
    w.set_metadata("ingest", ingest_metadata(c, &summaries));
    w.set_metadata("quality", quality_metadata(&summaries));
    if let Some(md) = intervals_metadata(c.manifest) {
        w.set_metadata("intervals", md);
    }
    for (name, map) in &c.extra_metadata {
        w.set_metadata(name, map.clone());
    }
    w.finish()
}

/// Attachments: the manifest, then every referenced file, written now from the ingested
/// bytes or streamed from disk (queuing them would copy every raw file).
fn attach_ingested_files(
    w: &mut CampaignWriter,
    c: &IngestedCampaign<'_>,
) -> Result<(), StoreError> {
    let campaign_start = c.manifest.campaign.start.unix_ns();
    w.attach_now(
        MANIFEST_ATTACHMENT,
        "application/toml",
        campaign_start,
        c.manifest_text.as_bytes(),
    )?;
    for f in &c.files {
        match f.on_disk {
            None => w.attach_now(&f.name, &f.media_type, campaign_start, &f.data)?,
            Some(parsed) if f.prefix => w.attach_prefix_from_file(
                &f.name,
                &f.media_type,
                campaign_start,
                &f.source,
                parsed,
            )?,
            Some(parsed) => {
                w.attach_now_from_file(&f.name, &f.media_type, campaign_start, &f.source, parsed)?
            }
        }
    }
    Ok(())
}

fn joined<'a>(names: impl Iterator<Item = &'a str>) -> String {
    names.collect::<Vec<_>>().join(",")
}

/// The `campaign` metadata record: what the manifest says of the campaign.
fn campaign_metadata(c: &IngestedCampaign<'_>) -> BTreeMap<String, String> {
    let m = c.manifest;
    let mut md = BTreeMap::new();
    let ci = &m.campaign;
    md.insert("name".into(), ci.name.clone());
    md.insert("start".into(), ci.start.to_rfc3339());
    md.insert("start_ns".into(), ci.start.unix_ns().to_string());
    md.insert("utc_offset".into(), m.utc_offset().to_iso());
    md.insert("synthetic".into(), ci.synthetic.to_string());
    if let Some(o) = &ci.operator {
        md.insert("operator".into(), o.clone());
    }
    if let Some(d) = &ci.description {
        md.insert("description".into(), d.clone());
    }
    md.insert("bridge.name".into(), m.bridge.name.clone());
    if let Some(l) = &m.bridge.location {
        md.insert("bridge.location".into(), l.clone());
    }
    md.insert("bridge.model".into(), m.bridge.model.clone());
    if let Some(n) = &m.vehicle.name {
        md.insert("vehicle.name".into(), n.clone());
    }
    md.insert("vehicle.model".into(), m.vehicle.model.clone());
    if !m.vehicle.axle_weights.is_empty() {
        let w: Vec<String> = m
            .vehicle
            .axle_weights
            .iter()
            .map(|f| fmt_f64(f.0))
            .collect();
        md.insert("vehicle.axle_weights_n".into(), w.join(","));
    }
    for l in &m.lanes {
        md.insert(format!("lane.{}.y_m", l.name), fmt_f64(l.y.0));
    }
    md.insert("manifest".into(), MANIFEST_ATTACHMENT.into());
    md.insert(
        "sensors".into(),
        joined(m.sensors.iter().map(|s| s.id.as_str())),
    );
    md.insert("runs".into(), joined(m.runs.iter().map(|r| r.id.as_str())));
    let tracks = c.profile.tracks.iter().map(|t| t.name.as_str());
    md.insert("tracks".into(), joined(tracks));
    md
}

/// The `ingest` metadata record: the tool, the layout and the sample counts.
fn ingest_metadata(c: &IngestedCampaign<'_>, series: &[SeriesSummary]) -> BTreeMap<String, String> {
    let offset = c.manifest.campaign.start.offset();
    let mut md = BTreeMap::new();
    md.insert("tool".into(), "bridgebounds".into());
    md.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    md.insert("layout".into(), LAYOUT_VERSION.into());
    md.insert("message_layout".into(), "one message per sample".into());
    md.insert(
        "time_base".into(),
        "log_time = ns since the Unix epoch (UTC) of the test clock".into(),
    );
    md.insert(
        "units".into(),
        "SI: deflection m, strain m/m, profile m".into(),
    );
    let samples: u64 = series.iter().map(|s| s.samples).sum();
    md.insert("sensor_samples".into(), samples.to_string());
    let profile: u64 = c.profile.tracks.iter().map(|t| t.x.len() as u64).sum();
    md.insert("profile_samples".into(), profile.to_string());
    if let (Some(a), Some(b)) = (
        series.iter().filter_map(|s| s.first_ns).min(),
        series.iter().filter_map(|s| s.last_ns).max(),
    ) {
        md.insert("first_sample".into(), format_ns(a, offset));
        md.insert("last_sample".into(), format_ns(b, offset));
    }
    md
}

/// The `quality` metadata record: flag counts per sensor and in total.
fn quality_metadata(series: &[SeriesSummary]) -> BTreeMap<String, String> {
    let mut md = BTreeMap::new();
    let mut total = crate::campaign::QualityCounts::default();
    for s in series {
        let q = &s.quality;
        total.add(q);
        let id = &s.sensor_id;
        md.insert(format!("{id}.samples"), q.samples.to_string());
        md.insert(format!("{id}.gaps"), q.gaps.to_string());
        md.insert(format!("{id}.nan"), q.nan.to_string());
        md.insert(format!("{id}.inf"), q.inf.to_string());
        md.insert(format!("{id}.out_of_range"), q.out_of_range.to_string());
    }
    md.insert("total.samples".into(), total.samples.to_string());
    md.insert("total.gaps".into(), total.gaps.to_string());
    md.insert("total.nan".into(), total.nan.to_string());
    md.insert("total.inf".into(), total.inf.to_string());
    md.insert("total.out_of_range".into(), total.out_of_range.to_string());
    md.insert(
        "flags".into(),
        "1 = gap before, 2 = NaN/missing, 4 = infinite, 8 = out of valid_range".into(),
    );
    md
}

/// The `intervals` metadata record of the manifest's interval parameters, if any.
fn intervals_metadata(m: &Manifest) -> Option<BTreeMap<String, String>> {
    if m.intervals.is_empty() {
        return None;
    }
    let mut md = BTreeMap::new();
    for p in &m.intervals {
        let mut v = match (p.eta, p.lower, p.upper) {
            (Some(eta), _, _) => format!("eta={eta}"),
            (_, Some(lo), Some(hi)) => format!("lower={lo};upper={hi}"),
            _ => String::new(),
        };
        if let Some(mid) = p.midpoint {
            v.push_str(&format!(";midpoint={mid}"));
        }
        md.insert(p.name.clone(), v);
    }
    Some(md)
}
