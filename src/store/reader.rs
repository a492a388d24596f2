//! Reading campaign MCAP files back into plain SI arrays.
//!
//! The whole file is read into memory (campaign files are tens of MB); the summary's chunk
//! indexes select the chunks that hold a channel. Opening runs
//! [`super::structure::check_structure`] first: the data-section and summary CRCs must be
//! present and match and every length must fit in the file, so a damaged or CRC-less file is
//! refused as invalid data before anything is decoded. [`CampaignReader::verify`] adds the
//! chunk CRCs (over the decompressed records) and the attachment CRCs.

use super::codec::{decode_bounds, decode_profile, decode_sensor};
use super::verify::{verify_bytes, VerifyReport};
use super::writer::RunRecord;
use super::{guard, mcap_err, StoreError, LAYOUT_VERSION, MANIFEST_ATTACHMENT};
use crate::campaign::{Manifest, ProfileTrack, RoadProfile, SensorSeries};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};

/// `(name, media type, log_time, data)` of an attachment.
pub(crate) type RawAttachment = (String, String, u64, Vec<u8>);
/// An attachment as a byte range of the reader's shared buffer.
pub(crate) type SharedAttachment = (
    String,
    String,
    u64,
    std::sync::Arc<Vec<u8>>,
    std::ops::Range<usize>,
);

/// Predicted bounds of one sensor (`/bounds/<id>/<quantity>`), SI.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BoundsSeries {
    pub sensor_id: String,
    pub quantity: String,
    pub unit: String,
    pub log_time: Vec<u64>,
    pub midpoint: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl BoundsSeries {
    /// An empty series.
    pub fn new(sensor_id: &str, quantity: &str, unit: &str) -> Self {
        BoundsSeries {
            sensor_id: sensor_id.into(),
            quantity: quantity.into(),
            unit: unit.into(),
            ..Default::default()
        }
    }

    /// Appends one sample.
    pub fn push(&mut self, t: u64, midpoint: f64, lower: f64, upper: f64) {
        self.log_time.push(t);
        self.midpoint.push(midpoint);
        self.lower.push(lower);
        self.upper.push(upper);
    }
}

/// One message of a channel, undecoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawChannelMessage {
    pub log_time: u64,
    pub publish_time: u64,
    pub sequence: u32,
    pub data: Vec<u8>,
}

/// An open campaign MCAP file.
pub struct CampaignReader {
    path: PathBuf,
    shown: String,
    /// The whole file, shared with writers that copy its attachments (no second copy).
    buf: std::sync::Arc<Vec<u8>>,
    summary: mcap::Summary,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    manifest: Manifest,
    manifest_text: String,
    runs: Vec<RunRecord>,
    topic_ids: HashMap<String, u16>,
}

impl std::fmt::Debug for CampaignReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CampaignReader")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl CampaignReader {
    /// Opens a campaign file written by `ingest` (or by a later stage through
    /// [`super::CampaignWriter`]), reading its summary, metadata, manifest and runs.
    pub fn open(path: &Path) -> Result<CampaignReader, StoreError> {
        let shown = path.display().to_string();
        let buf =
            crate::input::read_file(path, crate::input::MAX_DATA_BYTES).map_err(|source| {
                StoreError::Io {
                    path: shown.clone(),
                    action: "read",
                    source,
                }
            })?;
        Self::from_bytes(path, buf)
    }

    /// Like [`open`](Self::open), after checking every CRC with [`super::verify_bytes`].
    pub fn open_verified(path: &Path) -> Result<(CampaignReader, VerifyReport), StoreError> {
        let r = Self::open(path)?;
        let report = r.verify()?;
        Ok((r, report))
    }

    /// Opens a file already in memory; `path` is used in messages and by [`path`](Self::path).
    pub fn from_bytes(path: &Path, buf: Vec<u8>) -> Result<CampaignReader, StoreError> {
        let shown = path.display().to_string();
        // Lengths and CRCs first: nothing is decoded from an unchecked byte.
        super::structure::check_structure(&buf, &shown, super::structure::Crcs::Required)?;
        let sh = shown.clone();
        let summary = guard(&shown, || mcap::Summary::read(&buf).map_err(mcap_err(&sh)))?
            .ok_or_else(|| StoreError::Corrupt {
                path: shown.clone(),
                detail: "no summary section (the file was not finished)".into(),
            })?;
        let mut metadata = Vec::new();
        for idx in &summary.metadata_indexes {
            let m = guard(&shown, || {
                mcap::read::metadata(&buf, idx).map_err(mcap_err(&sh))
            })?;
            metadata.push((m.name, m.metadata));
        }
        let layout = metadata
            .iter()
            .find(|(n, _)| n == "ingest")
            .and_then(|(_, m)| m.get("layout").cloned());
        match layout.as_deref() {
            Some(LAYOUT_VERSION) => {}
            Some(other) => {
                return Err(StoreError::NotCampaign {
                    path: shown,
                    detail: format!(
                        "store layout {other}, this version reads layout {LAYOUT_VERSION}"
                    ),
                })
            }
            None => {
                return Err(StoreError::NotCampaign {
                    path: shown,
                    detail: "no `ingest` metadata record with a `layout` key".into(),
                })
            }
        }
        let idx = summary
            .attachment_indexes
            .iter()
            .find(|a| a.name == MANIFEST_ATTACHMENT)
            .ok_or_else(|| StoreError::NotCampaign {
                path: shown.clone(),
                detail: format!("no `{MANIFEST_ATTACHMENT}` attachment"),
            })?;
        let att = guard(&shown, || {
            mcap::read::attachment(&buf, idx).map_err(mcap_err(&sh))
        })?;
        let manifest_text =
            String::from_utf8(att.data.into_owned()).map_err(|_| StoreError::Corrupt {
                path: shown.clone(),
                detail: format!("attachment {MANIFEST_ATTACHMENT} is not UTF-8"),
            })?;
        let manifest =
            Manifest::from_toml_str(&manifest_text, &format!("{shown}:{MANIFEST_ATTACHMENT}"))?;
        let topic_ids = summary
            .channels
            .values()
            .map(|c| (c.topic.clone(), c.id))
            .collect();
        let mut r = CampaignReader {
            path: path.to_path_buf(),
            shown,
            buf: std::sync::Arc::new(buf),
            summary,
            metadata,
            manifest,
            manifest_text,
            runs: Vec::new(),
            topic_ids,
        };
        let mut runs = Vec::new();
        for run in &r.manifest.runs {
            let topic = super::run_topic(&run.id);
            let msgs = r.raw_messages(&topic)?;
            let first = msgs.first().ok_or_else(|| StoreError::Missing {
                path: r.shown.clone(),
                what: format!("no run description on {topic}"),
            })?;
            let rec: RunRecord =
                serde_json::from_slice(&first.data).map_err(|e| StoreError::BadMessage {
                    path: r.shown.clone(),
                    topic: topic.clone(),
                    sequence: first.sequence,
                    detail: format!("not a Run: {e}"),
                })?;
            runs.push(rec);
        }
        r.runs = runs;
        Ok(r)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The raw bytes of the file.
    pub fn bytes(&self) -> &[u8] {
        &self.buf
    }

    pub(crate) fn summary(&self) -> &mcap::Summary {
        &self.summary
    }

    /// Checks all CRCs of the file (see [`super::verify_bytes`]).
    pub fn verify(&self) -> Result<VerifyReport, StoreError> {
        verify_bytes(&self.buf, &self.shown)
    }

    /// The campaign manifest stored in the file.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The manifest text, verbatim.
    pub fn manifest_text(&self) -> &str {
        &self.manifest_text
    }

    /// All metadata records, in file order.
    pub fn metadata_records(&self) -> &[(String, BTreeMap<String, String>)] {
        &self.metadata
    }

    /// The metadata record of a name (the last one if repeated).
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .rev()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m)
    }

    /// Names of all attachments.
    pub fn attachment_names(&self) -> Vec<String> {
        self.summary
            .attachment_indexes
            .iter()
            .map(|a| a.name.clone())
            .collect()
    }

    /// The bytes of an attachment (e.g. `campaign.toml`, `bridge.toml`, `raw/run1.dat`).
    pub fn attachment(&self, name: &str) -> Result<Option<Vec<u8>>, StoreError> {
        let Some(idx) = self
            .summary
            .attachment_indexes
            .iter()
            .rev()
            .find(|a| a.name == name)
        else {
            return Ok(None);
        };
        let sh = self.shown.clone();
        let a = guard(&self.shown, || {
            mcap::read::attachment(&self.buf, idx).map_err(mcap_err(&sh))
        })?;
        Ok(Some(a.data.into_owned()))
    }

    /// Every attachment as `(name, media type, log time, the file's buffer, byte range of the
    /// data in it)`: for copying attachments without a copy of their bytes in memory.
    pub(crate) fn attachments_shared(&self) -> Result<Vec<SharedAttachment>, StoreError> {
        let mut v = Vec::new();
        for idx in &self.summary.attachment_indexes {
            let range =
                attachment_data_range(&self.buf, idx).ok_or_else(|| StoreError::Corrupt {
                    path: self.shown.clone(),
                    detail: format!(
                        "attachment index of {} does not match its record at byte {}",
                        idx.name, idx.offset
                    ),
                })?;
            v.push((
                idx.name.clone(),
                idx.media_type.clone(),
                idx.log_time,
                self.buf.clone(),
                range,
            ));
        }
        Ok(v)
    }

    pub(crate) fn attachments_raw(&self) -> Result<Vec<RawAttachment>, StoreError> {
        let sh = self.shown.clone();
        let mut v = Vec::new();
        for idx in &self.summary.attachment_indexes {
            let a = guard(&self.shown, || {
                mcap::read::attachment(&self.buf, idx).map_err(mcap_err(&sh))
            })?;
            v.push((a.name, a.media_type, a.log_time, a.data.into_owned()));
        }
        Ok(v)
    }

    fn model(&self, name: &str, what: &str) -> Result<(String, Vec<u8>), StoreError> {
        let data = self.attachment(name)?.ok_or_else(|| StoreError::Missing {
            path: self.shown.clone(),
            what: format!("no attachment \"{name}\" ({what} named in the manifest)"),
        })?;
        Ok((name.to_string(), data))
    }

    /// The bridge model file: `(attachment name = manifest path, bytes)`.
    pub fn bridge_model(&self) -> Result<(String, Vec<u8>), StoreError> {
        self.model(&self.manifest.bridge.model.clone(), "bridge.model")
    }

    /// The vehicle model file: `(attachment name = manifest path, bytes)`.
    pub fn vehicle_model(&self) -> Result<(String, Vec<u8>), StoreError> {
        self.model(&self.manifest.vehicle.model.clone(), "vehicle.model")
    }

    /// Run descriptions in manifest order.
    pub fn runs(&self) -> &[RunRecord] {
        &self.runs
    }

    /// A run description by id.
    pub fn run(&self, id: &str) -> Option<&RunRecord> {
        self.runs.iter().find(|r| r.id == id)
    }

    /// All topics, sorted.
    pub fn topics(&self) -> Vec<String> {
        let mut t: Vec<String> = self.topic_ids.keys().cloned().collect();
        t.sort();
        t
    }

    /// Channel metadata of a topic.
    pub fn channel_metadata(&self, topic: &str) -> Option<&BTreeMap<String, String>> {
        let id = self.topic_ids.get(topic)?;
        self.summary.channels.get(id).map(|c| &c.metadata)
    }

    /// Calls `f(channel_id, log_time, publish_time, sequence, data)` for every message of the
    /// given channels, in file order.
    fn for_each_message(
        &self,
        channels: &HashSet<u16>,
        mut f: impl FnMut(u16, u64, u64, u32, &[u8]) -> Result<(), StoreError>,
    ) -> Result<(), StoreError> {
        let mut chunks: Vec<&mcap::records::ChunkIndex> = self
            .summary
            .chunk_indexes
            .iter()
            .filter(|c| {
                c.message_index_offsets.is_empty()
                    || c.message_index_offsets.keys().any(|k| channels.contains(k))
            })
            .collect();
        chunks.sort_by_key(|c| c.chunk_start_offset);
        guard(&self.shown, || {
            for ci in chunks {
                self.for_each_chunk_message(ci, channels, &mut f)?;
            }
            Ok(())
        })
    }

    /// Streams the messages of one chunk with the record length held to the chunk's own
    /// decompressed size (the MCAP library's own chunk iterator has no limit: a corrupt
    /// record length inside a chunk would make it allocate without bound) and the chunk's
    /// CRC checked.
    fn for_each_chunk_message(
        &self,
        ci: &mcap::records::ChunkIndex,
        channels: &HashSet<u16>,
        f: &mut impl FnMut(u16, u64, u64, u32, &[u8]) -> Result<(), StoreError>,
    ) -> Result<(), StoreError> {
        use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
        let sh = self.shown.as_str();
        let start = ci.chunk_start_offset as usize;
        let end = start.saturating_add(ci.chunk_length as usize);
        let bytes = self
            .buf
            .get(start..end)
            .ok_or_else(|| StoreError::Corrupt {
                path: self.shown.clone(),
                detail: format!("chunk index points beyond the file (byte {start}..{end})"),
            })?;
        let limit = (ci.uncompressed_size as usize).max(64);
        let opts = LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_emit_chunks(false)
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(limit);
        let mut reader = LinearReader::new_with_options(opts);
        let mut pos = 0usize;
        while let Some(event) = reader.next_event() {
            match event.map_err(mcap_err(sh))? {
                LinearReadEvent::ReadRequest(n) => {
                    let n = n.min(bytes.len() - pos);
                    reader.insert(n).copy_from_slice(&bytes[pos..pos + n]);
                    reader.notify_read(n);
                    pos += n;
                }
                LinearReadEvent::Record { data, opcode }
                    if opcode == mcap::records::op::MESSAGE =>
                {
                    if let mcap::records::Record::Message { header: h, data } =
                        mcap::parse_record(opcode, data).map_err(mcap_err(sh))?
                    {
                        if channels.contains(&h.channel_id) {
                            f(h.channel_id, h.log_time, h.publish_time, h.sequence, &data)?;
                        }
                    }
                }
                LinearReadEvent::Record { .. } => {}
            }
        }
        Ok(())
    }

    fn channel_id(&self, topic: &str) -> Result<u16, StoreError> {
        self.topic_ids
            .get(topic)
            .copied()
            .ok_or_else(|| StoreError::Missing {
                path: self.shown.clone(),
                what: format!("no channel {topic}"),
            })
    }

    /// All messages of a topic, undecoded, in file order.
    pub fn raw_messages(&self, topic: &str) -> Result<Vec<RawChannelMessage>, StoreError> {
        let id = self.channel_id(topic)?;
        let mut v = Vec::new();
        self.for_each_message(
            &HashSet::from([id]),
            |_, log_time, publish_time, sequence, data| {
                v.push(RawChannelMessage {
                    log_time,
                    publish_time,
                    sequence,
                    data: data.to_vec(),
                });
                Ok(())
            },
        )?;
        Ok(v)
    }

    /// The measured samples of one sensor, sorted by time.
    pub fn sensor_series(&self, sensor_id: &str) -> Result<SensorSeries, StoreError> {
        let s = self
            .manifest
            .sensor(sensor_id)
            .ok_or_else(|| StoreError::Missing {
                path: self.shown.clone(),
                what: format!("no sensor \"{sensor_id}\" in the manifest"),
            })?;
        let topic = s.topic();
        let id = self.channel_id(&topic)?;
        let mut out = vec![SensorSeries::new(
            &s.id,
            s.kind.quantity(),
            s.kind.si_unit(),
        )];
        self.read_sensors(&[(id, topic)], &mut out)?;
        Ok(out.pop().expect("one series"))
    }

    /// The measured samples of every sensor, in manifest order, in one pass over the file.
    pub fn all_sensor_series(&self) -> Result<Vec<SensorSeries>, StoreError> {
        let mut chans = Vec::new();
        let mut out = Vec::new();
        for s in &self.manifest.sensors {
            let topic = s.topic();
            chans.push((self.channel_id(&topic)?, topic));
            out.push(SensorSeries::new(
                &s.id,
                s.kind.quantity(),
                s.kind.si_unit(),
            ));
        }
        self.read_sensors(&chans, &mut out)?;
        Ok(out)
    }

    /// The measured samples of every sensor within each time window `[t0, t1)`, in one pass
    /// over the file: `result[w][k]` is sensor `k` (manifest order) in window `w`, equal to
    /// `all_sensor_series()[k].window(t0, t1)` (a stable sort by time commutes with keeping a
    /// time interval) without holding the samples outside every window in memory.
    pub fn sensor_windows(
        &self,
        windows: &[(u64, u64)],
    ) -> Result<Vec<Vec<SensorSeries>>, StoreError> {
        let mut chans = Vec::new();
        for s in &self.manifest.sensors {
            let topic = s.topic();
            chans.push((self.channel_id(&topic)?, topic));
        }
        let slot: HashMap<u16, usize> = chans
            .iter()
            .enumerate()
            .map(|(i, (id, _))| (*id, i))
            .collect();
        let set: HashSet<u16> = chans.iter().map(|(id, _)| *id).collect();
        let mut out: Vec<Vec<SensorSeries>> = windows
            .iter()
            .map(|_| {
                self.manifest
                    .sensors
                    .iter()
                    .map(|s| SensorSeries::new(&s.id, s.kind.quantity(), s.kind.si_unit()))
                    .collect()
            })
            .collect();
        self.for_each_message(&set, |ch, t, _, seq, data| {
            let i = slot[&ch];
            if !windows.iter().any(|&(t0, t1)| t0 <= t && t < t1) {
                return Ok(());
            }
            let (v, f) = decode_sensor(data).map_err(|detail| StoreError::BadMessage {
                path: self.shown.clone(),
                topic: chans[i].1.clone(),
                sequence: seq,
                detail,
            })?;
            for (w, &(t0, t1)) in windows.iter().enumerate() {
                if t0 <= t && t < t1 {
                    out[w][i].push(t, v, f, seq);
                }
            }
            Ok(())
        })?;
        for s in out.iter_mut().flatten() {
            sort_series(s);
        }
        Ok(out)
    }

    fn read_sensors(
        &self,
        chans: &[(u16, String)],
        out: &mut [SensorSeries],
    ) -> Result<(), StoreError> {
        let slot: HashMap<u16, usize> = chans
            .iter()
            .enumerate()
            .map(|(i, (id, _))| (*id, i))
            .collect();
        let set: HashSet<u16> = chans.iter().map(|(id, _)| *id).collect();
        if let Some(stats) = &self.summary.stats {
            for (i, (id, _)) in chans.iter().enumerate() {
                let n = stats.channel_message_counts.get(id).copied().unwrap_or(0) as usize;
                let s = &mut out[i];
                s.log_time.reserve(n);
                s.value.reserve(n);
                s.flags.reserve(n);
                s.sequence.reserve(n);
            }
        }
        self.for_each_message(&set, |ch, t, _, seq, data| {
            let i = slot[&ch];
            let (v, f) = decode_sensor(data).map_err(|detail| StoreError::BadMessage {
                path: self.shown.clone(),
                topic: chans[i].1.clone(),
                sequence: seq,
                detail,
            })?;
            out[i].push(t, v, f, seq);
            Ok(())
        })?;
        for s in out.iter_mut() {
            sort_series(s);
        }
        Ok(())
    }

    /// The road profile: every `/road/profile/<track>` channel, in manifest order, sorted by x.
    pub fn road_profile(&self) -> Result<RoadProfile, StoreError> {
        let mut tracks = Vec::new();
        for p in &self.manifest.road_profiles {
            for t in &p.tracks {
                let topic = super::profile_topic(&t.name);
                let id = self.channel_id(&topic)?;
                let md = &self.summary.channels[&id].metadata;
                let mut tr = ProfileTrack {
                    name: t.name.clone(),
                    y: md.get("y_m").and_then(|v| v.parse().ok()).unwrap_or(t.y.0),
                    source: md.get("source").cloned().unwrap_or_else(|| p.path.clone()),
                    ..Default::default()
                };
                let mut rows: Vec<(u32, f64, f64, u8)> = Vec::new();
                self.for_each_message(&HashSet::from([id]), |_, _, _, seq, data| {
                    let (x, e, f) =
                        decode_profile(data).map_err(|detail| StoreError::BadMessage {
                            path: self.shown.clone(),
                            topic: topic.clone(),
                            sequence: seq,
                            detail,
                        })?;
                    rows.push((seq, x, e, f));
                    Ok(())
                })?;
                rows.sort_by(|a, b| a.1.total_cmp(&b.1));
                for (_, x, e, f) in rows {
                    tr.x.push(x);
                    tr.elevation.push(e);
                    tr.flags.push(f);
                }
                tracks.push(tr);
            }
        }
        Ok(RoadProfile { tracks })
    }

    /// The predicted bounds of a sensor, if the file holds `/bounds/<id>/<quantity>`.
    pub fn bounds_series(&self, sensor_id: &str) -> Result<Option<BoundsSeries>, StoreError> {
        let s = self
            .manifest
            .sensor(sensor_id)
            .ok_or_else(|| StoreError::Missing {
                path: self.shown.clone(),
                what: format!("no sensor \"{sensor_id}\" in the manifest"),
            })?;
        let topic = super::bounds_topic(&s.id, s.kind.quantity());
        let Some(&id) = self.topic_ids.get(&topic) else {
            return Ok(None);
        };
        let unit = self.summary.channels[&id]
            .metadata
            .get("unit")
            .cloned()
            .unwrap_or_else(|| s.kind.si_unit().into());
        let mut b = BoundsSeries::new(&s.id, s.kind.quantity(), &unit);
        self.for_each_message(&HashSet::from([id]), |_, t, _, seq, data| {
            let v = decode_bounds(data).map_err(|detail| StoreError::BadMessage {
                path: self.shown.clone(),
                topic: topic.clone(),
                sequence: seq,
                detail,
            })?;
            b.push(t, v.midpoint, v.lower, v.upper);
            Ok(())
        })?;
        if !b.log_time.windows(2).all(|w| w[0] <= w[1]) {
            let mut idx: Vec<usize> = (0..b.log_time.len()).collect();
            idx.sort_by_key(|&i| b.log_time[i]);
            b = BoundsSeries {
                log_time: idx.iter().map(|&i| b.log_time[i]).collect(),
                midpoint: idx.iter().map(|&i| b.midpoint[i]).collect(),
                lower: idx.iter().map(|&i| b.lower[i]).collect(),
                upper: idx.iter().map(|&i| b.upper[i]).collect(),
                ..b
            };
        }
        Ok(Some(b))
    }
}

impl CampaignReader {
    /// The best-fit history of a sensor, if the file holds `/fit/<id>/<quantity>`
    /// (time-ordered; `value` SI).
    pub fn fit_series(&self, sensor_id: &str) -> Result<Option<(Vec<u64>, Vec<f64>)>, StoreError> {
        let Some(s) = self.manifest.sensor(sensor_id) else {
            return Ok(None);
        };
        let topic = super::fit_topic(&s.id, s.kind.quantity());
        let Some(&id) = self.topic_ids.get(&topic) else {
            return Ok(None);
        };
        let mut pts: Vec<(u64, f64)> = Vec::new();
        self.for_each_message(&HashSet::from([id]), |_, t, _, seq, data| {
            let (v, _) = decode_sensor(data).map_err(|detail| StoreError::BadMessage {
                path: self.shown.clone(),
                topic: topic.clone(),
                sequence: seq,
                detail,
            })?;
            pts.push((t, v));
            Ok(())
        })?;
        pts.sort_by_key(|p| p.0);
        Ok(Some(pts.into_iter().unzip()))
    }
}

/// The byte range of an attachment's data in the file, read from its record (MCAP
/// Attachment: opcode, length, log_time, create_time, name, media_type, data length, data,
/// crc), when the record is the one the index describes (same times, name, media type and
/// data size). The structure check has already bounded every index to its record.
fn attachment_data_range(
    buf: &[u8],
    idx: &mcap::records::AttachmentIndex,
) -> Option<std::ops::Range<usize>> {
    let u32_at = |p: usize| Some(u32::from_le_bytes(buf.get(p..p + 4)?.try_into().ok()?));
    let u64_at = |p: usize| Some(u64::from_le_bytes(buf.get(p..p + 8)?.try_into().ok()?));
    let mut p = usize::try_from(idx.offset).ok()?;
    if *buf.get(p)? != 0x09 {
        return None;
    }
    p += 9;
    if u64_at(p)? != idx.log_time || u64_at(p + 8)? != idx.create_time {
        return None;
    }
    p += 16;
    for text in [&idx.name, &idx.media_type] {
        let n = u32_at(p)? as usize;
        if buf.get(p + 4..(p + 4).checked_add(n)?)? != text.as_bytes() {
            return None;
        }
        p += 4 + n;
    }
    let n = u64_at(p)?;
    if n != idx.data_size {
        return None;
    }
    let start = p + 8;
    let end = start.checked_add(usize::try_from(n).ok()?)?;
    (end <= buf.len()).then_some(start..end)
}

fn sort_series(s: &mut SensorSeries) {
    if s.log_time.windows(2).all(|w| w[0] <= w[1]) {
        return;
    }
    let mut idx: Vec<usize> = (0..s.len()).collect();
    idx.sort_by_key(|&i| s.log_time[i]);
    s.log_time = idx.iter().map(|&i| s.log_time[i]).collect();
    s.value = idx.iter().map(|&i| s.value[i]).collect();
    s.flags = idx.iter().map(|&i| s.flags[i]).collect();
    s.sequence = idx.iter().map(|&i| s.sequence[i]).collect();
}
