//! Reading campaign MCAP files back into plain SI arrays.
//!
//! The file is never held: the reader keeps the summary, the metadata, the manifest and the
//! run descriptions, and reads one chunk at a time by offset from a random-access source
//! ([`super::source`]: the file on disk, or bytes in memory for
//! [`CampaignReader::from_bytes`]); the summary's chunk indexes select the chunks that hold a
//! channel. Opening runs [`super::structure::check_structure_in`] first (a streaming pass):
//! the data-section and summary CRCs must be present and match and every length must fit in
//! the file, so a damaged or CRC-less file is refused as invalid data before anything is
//! decoded. [`CampaignReader::verify`] adds the chunk CRCs (over the decompressed records)
//! and the attachment CRCs. Memory is bounded by a chunk (plus what the caller keeps), not by
//! the file: attachments are read or copied in pieces, with their CRC checked as they go.

use super::codec::{decode_bounds, decode_profile, decode_sensor};
use super::records::{BoundsSeries, RunRecord};
use super::source::{for_each_piece, read_at, read_vec, FileSource, MemSource, RandomAccess};
use super::structure::{chunk_records, read_summary};
use super::verify::{verify_source, VerifyReport};
use super::{guard, mcap_err, StoreError, LAYOUT_VERSION, MANIFEST_ATTACHMENT};
use crate::campaign::{Manifest, ProfileTrack, RoadProfile, SensorSeries};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// An attachment of a reader's file, to be read in pieces from its source (copied by a
/// writer without holding it): its data range, and the range its CRC covers.
#[derive(Clone)]
pub(crate) struct AttachmentSource {
    pub name: String,
    pub media_type: String,
    pub log_time: u64,
    src: Arc<dyn RandomAccess>,
    shown: String,
    /// The record's fields under its CRC (log_time .. end of data).
    crc_covers: Range<u64>,
    /// The attachment's data.
    data: Range<u64>,
    /// Where the stored CRC is.
    crc_at: u64,
}

impl AttachmentSource {
    /// Length of the data.
    pub fn len(&self) -> u64 {
        self.data.end - self.data.start
    }

    /// Calls `f` with the data in pieces, and fails (after the last piece) if the record's
    /// bytes do not match its stored CRC, or it has none: what was passed on is then not
    /// what was verified (the file changed since it was opened).
    pub fn stream(
        &self,
        mut f: impl FnMut(&[u8]) -> Result<(), StoreError>,
    ) -> Result<(), StoreError> {
        let mut h = crc32fast::Hasher::new();
        let mut at = self.crc_covers.start;
        let data = self.data.clone();
        for_each_piece(&*self.src, &self.shown, self.crc_covers.clone(), |p| {
            h.update(p);
            let (a, b) = (at, at + p.len() as u64);
            let (lo, hi) = (a.max(data.start), b.min(data.end));
            if lo < hi {
                f(&p[(lo - a) as usize..(hi - a) as usize])?;
            }
            at = b;
            Ok(())
        })?;
        let mut crc = [0u8; 4];
        read_at(&*self.src, &self.shown, &mut crc, self.crc_at)?;
        let (saved, calculated) = (u32::from_le_bytes(crc), h.finalize());
        let detail = if saved == 0 {
            format!(
                "attachment {} has no CRC, so its integrity cannot be checked",
                self.name
            )
        } else if saved != calculated {
            format!(
                "attachment {}: Attachment CRC failed (expected {saved:08X}, got {calculated:08X}); the file changed after it was opened",
                self.name
            )
        } else {
            return Ok(());
        };
        Err(StoreError::Corrupt {
            path: self.shown.clone(),
            detail,
        })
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
    /// The file, read by offset; shared with writers that copy its attachments.
    src: Arc<dyn RandomAccess>,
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
        let (_, src) = open_source(path)?;
        Self::from_source(path, Arc::new(src))
    }

    /// Like [`open`](Self::open), after checking every CRC with [`super::verify_bytes`].
    pub fn open_verified(path: &Path) -> Result<(CampaignReader, VerifyReport), StoreError> {
        let r = Self::open(path)?;
        let report = r.verify()?;
        Ok((r, report))
    }

    /// Opens a file already in memory; `path` is used in messages and by [`path`](Self::path).
    pub fn from_bytes(path: &Path, buf: Vec<u8>) -> Result<CampaignReader, StoreError> {
        Self::from_source(path, Arc::new(MemSource(buf)))
    }

    /// Opens a campaign file read from any random-access source (the file, bytes in memory,
    /// or a wrapper that counts what is read); `path` is used in messages.
    pub fn from_source(
        path: &Path,
        src: Arc<dyn RandomAccess>,
    ) -> Result<CampaignReader, StoreError> {
        let shown = path.display().to_string();
        // Lengths and CRCs first: nothing is decoded from an unchecked byte.
        let st =
            super::structure::check_structure_in(&*src, &shown, super::structure::Crcs::Required)?;
        let summary = read_summary(&*src, &shown, &st)?;
        let metadata = read_all_metadata(&*src, &shown, &summary)?;
        check_layout(&metadata, &shown)?;
        let idx = summary
            .attachment_indexes
            .iter()
            .find(|a| a.name == MANIFEST_ATTACHMENT)
            .ok_or_else(|| StoreError::NotCampaign {
                path: shown.clone(),
                detail: format!("no `{MANIFEST_ATTACHMENT}` attachment"),
            })?;
        let data = read_attachment(&*src, &shown, idx)?;
        let manifest_text = String::from_utf8(data).map_err(|_| StoreError::Corrupt {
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
            src,
            summary,
            metadata,
            manifest,
            manifest_text,
            runs: Vec::new(),
            topic_ids,
        };
        r.runs = r.read_runs()?;
        Ok(r)
    }

    /// The run description of every run of the manifest (the first message on its topic).
    fn read_runs(&self) -> Result<Vec<RunRecord>, StoreError> {
        let mut runs = Vec::new();
        for run in &self.manifest.runs {
            let topic = super::run_topic(&run.id);
            let msgs = self.raw_messages(&topic)?;
            let first = msgs.first().ok_or_else(|| StoreError::Missing {
                path: self.shown.clone(),
                what: format!("no run description on {topic}"),
            })?;
            let rec: RunRecord =
                serde_json::from_slice(&first.data).map_err(|e| StoreError::BadMessage {
                    path: self.shown.clone(),
                    topic: topic.clone(),
                    sequence: first.sequence,
                    detail: format!("not a Run: {e}"),
                })?;
            runs.push(rec);
        }
        Ok(runs)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Size of the file in bytes.
    pub fn file_len(&self) -> u64 {
        self.src.len()
    }

    /// Calls `f` with the bytes of the whole file in order, in pieces (for a hash).
    pub fn stream_file(
        &self,
        f: impl FnMut(&[u8]) -> Result<(), StoreError>,
    ) -> Result<(), StoreError> {
        for_each_piece(&*self.src, &self.shown, 0..self.src.len(), f)
    }

    pub(crate) fn summary(&self) -> &mcap::Summary {
        &self.summary
    }

    /// Checks all CRCs of the file (see [`super::verify_bytes`]).
    pub fn verify(&self) -> Result<VerifyReport, StoreError> {
        verify_source(&*self.src, &self.shown)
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
        read_attachment(&*self.src, &self.shown, idx).map(Some)
    }

    /// Every attachment, in file order, as a source to read it from in pieces (to copy or
    /// hash attachments without holding them).
    pub(crate) fn attachment_sources(&self) -> Result<Vec<AttachmentSource>, StoreError> {
        let mut v = Vec::new();
        for idx in &self.summary.attachment_indexes {
            let data = attachment_data_range(&*self.src, &self.shown, idx)?.ok_or_else(|| {
                StoreError::Corrupt {
                    path: self.shown.clone(),
                    detail: format!(
                        "attachment index of {} does not match its record at byte {}",
                        idx.name, idx.offset
                    ),
                }
            })?;
            v.push(AttachmentSource {
                name: idx.name.clone(),
                media_type: idx.media_type.clone(),
                log_time: idx.log_time,
                src: self.src.clone(),
                shown: self.shown.clone(),
                crc_covers: idx.offset + 9..data.end,
                data,
                crc_at: idx.offset + idx.length - 4,
            });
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
        f: impl FnMut(u16, u64, u64, u32, &[u8]) -> Result<(), StoreError>,
    ) -> Result<(), StoreError> {
        self.for_each_message_in(channels, None, f)
    }

    /// Like [`for_each_message`](Self::for_each_message), reading only the chunks whose
    /// time range (from the chunk index) meets one of `windows` (`[t0, t1)`) when given;
    /// messages outside the windows may still be passed (the caller filters by time).
    fn for_each_message_in(
        &self,
        channels: &HashSet<u16>,
        windows: Option<&[(u64, u64)]>,
        mut f: impl FnMut(u16, u64, u64, u32, &[u8]) -> Result<(), StoreError>,
    ) -> Result<(), StoreError> {
        let meets = |c: &mcap::records::ChunkIndex| {
            windows.is_none_or(|ws| {
                ws.iter().any(|&(t0, t1)| {
                    t0 < t1 && c.message_start_time < t1 && c.message_end_time >= t0
                })
            })
        };
        let mut chunks: Vec<&mcap::records::ChunkIndex> = self
            .summary
            .chunk_indexes
            .iter()
            .filter(|c| {
                c.message_index_offsets.is_empty()
                    || c.message_index_offsets.keys().any(|k| channels.contains(k))
            })
            .filter(|c| meets(c))
            .collect();
        chunks.sort_by_key(|c| c.chunk_start_offset);
        guard(&self.shown, || {
            for ci in chunks {
                self.for_each_chunk_message(ci, channels, &mut f)?;
            }
            Ok(())
        })
    }

    /// Streams the messages of one chunk (see [`chunk_records`]).
    fn for_each_chunk_message(
        &self,
        ci: &mcap::records::ChunkIndex,
        channels: &HashSet<u16>,
        f: &mut impl FnMut(u16, u64, u64, u32, &[u8]) -> Result<(), StoreError>,
    ) -> Result<(), StoreError> {
        let sh = self.shown.as_str();
        let start = ci.chunk_start_offset;
        let end = start.saturating_add(ci.chunk_length);
        if end > self.src.len() {
            return Err(StoreError::Corrupt {
                path: self.shown.clone(),
                detail: format!("chunk index points beyond the file (byte {start}..{end})"),
            });
        }
        chunk_records(
            &*self.src,
            sh,
            start..end,
            ci.uncompressed_size,
            |opcode, data| {
                if opcode != mcap::records::op::MESSAGE {
                    return Ok(());
                }
                if let mcap::records::Record::Message { header: h, data } =
                    mcap::parse_record(opcode, data).map_err(mcap_err(sh))?
                {
                    if channels.contains(&h.channel_id) {
                        f(h.channel_id, h.log_time, h.publish_time, h.sequence, &data)?;
                    }
                }
                Ok(())
            },
        )
    }

    /// Calls `f(channel_id, log_time, publish_time, sequence, data)` for every message of
    /// every channel the summary lists, in file order, one chunk at a time (for copying).
    pub(crate) fn for_each_message_of_all(
        &self,
        f: impl FnMut(u16, u64, u64, u32, &[u8]) -> Result<(), StoreError>,
    ) -> Result<(), StoreError> {
        let all: HashSet<u16> = self.summary.channels.keys().copied().collect();
        self.for_each_message(&all, f)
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
    /// over the chunks whose time range meets a window (the others are not read):
    /// `result[w][k]` is sensor `k` (manifest order) in window `w`, equal to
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
        self.for_each_message_in(&set, Some(windows), |ch, t, _, seq, data| {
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

/// The store layout the `ingest` metadata names must be the one this version reads.
fn check_layout(
    metadata: &[(String, BTreeMap<String, String>)],
    shown: &str,
) -> Result<(), StoreError> {
    let layout = metadata
        .iter()
        .find(|(n, _)| n == "ingest")
        .and_then(|(_, m)| m.get("layout").cloned());
    match layout.as_deref() {
        Some(LAYOUT_VERSION) => Ok(()),
        Some(other) => Err(StoreError::NotCampaign {
            path: shown.to_string(),
            detail: format!("store layout {other}, this version reads layout {LAYOUT_VERSION}"),
        }),
        None => Err(StoreError::NotCampaign {
            path: shown.to_string(),
            detail: "no `ingest` metadata record with a `layout` key".into(),
        }),
    }
}

/// The bytes of the record an index points at (the structure check has matched the index
/// to a record of its kind and length), and an index pointing at the start of them.
fn index_record(
    src: &dyn RandomAccess,
    shown: &str,
    offset: u64,
    length: u64,
) -> Result<Vec<u8>, StoreError> {
    read_vec(src, shown, offset..offset.saturating_add(length))
}

/// Every metadata record the summary indexes: `(name, key → value)`, in index order.
pub(crate) fn read_all_metadata(
    src: &dyn RandomAccess,
    shown: &str,
    summary: &mcap::Summary,
) -> Result<Vec<(String, BTreeMap<String, String>)>, StoreError> {
    let mut metadata = Vec::new();
    for idx in &summary.metadata_indexes {
        let m = read_metadata(src, shown, idx)?;
        metadata.push((m.name, m.metadata));
    }
    Ok(metadata)
}

/// Opens `path` for positioned reads; returns its name for messages with it.
pub(crate) fn open_source(path: &Path) -> Result<(String, FileSource), StoreError> {
    let shown = path.display().to_string();
    let src = FileSource::open(path).map_err(|source| StoreError::Io {
        path: shown.clone(),
        action: "read",
        source,
    })?;
    Ok((shown, src))
}

pub(crate) fn read_metadata(
    src: &dyn RandomAccess,
    shown: &str,
    idx: &mcap::records::MetadataIndex,
) -> Result<mcap::records::Metadata, StoreError> {
    let rec = index_record(src, shown, idx.offset, idx.length)?;
    let at_start = mcap::records::MetadataIndex {
        offset: 0,
        ..idx.clone()
    };
    guard(shown, || {
        mcap::read::metadata(&rec, &at_start).map_err(mcap_err(shown))
    })
}

fn read_attachment(
    src: &dyn RandomAccess,
    shown: &str,
    idx: &mcap::records::AttachmentIndex,
) -> Result<Vec<u8>, StoreError> {
    let rec = index_record(src, shown, idx.offset, idx.length)?;
    let at_start = mcap::records::AttachmentIndex {
        offset: 0,
        ..idx.clone()
    };
    guard(shown, || {
        mcap::read::attachment(&rec, &at_start)
            .map(|a| a.data.into_owned())
            .map_err(mcap_err(shown))
    })
}

/// The byte range of an attachment's data in the file, read from its record (MCAP
/// Attachment: opcode, length, log_time, create_time, name, media_type, data length, data,
/// crc), when the record is the one the index describes (same times, name, media type and
/// data size, and the data ending just before the CRC). Only the record's header is read
/// (its size is known from the index's name and media type).
fn attachment_data_range(
    src: &dyn RandomAccess,
    shown: &str,
    idx: &mcap::records::AttachmentIndex,
) -> Result<Option<Range<u64>>, StoreError> {
    let head_len = 9 + 16 + 4 + idx.name.len() as u64 + 4 + idx.media_type.len() as u64 + 8;
    let Some(end_of_record) = idx.offset.checked_add(idx.length) else {
        return Ok(None);
    };
    if idx.length < head_len + 4 || end_of_record > src.len() {
        return Ok(None);
    }
    let buf = read_vec(src, shown, idx.offset..idx.offset + head_len)?;
    let u32_at = |p: usize| Some(u32::from_le_bytes(buf.get(p..p + 4)?.try_into().ok()?));
    let u64_at = |p: usize| Some(u64::from_le_bytes(buf.get(p..p + 8)?.try_into().ok()?));
    let parsed = (|| {
        if *buf.first()? != 0x09 {
            return None;
        }
        let mut p = 9;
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
        let start = idx.offset + p as u64 + 8;
        (n == idx.data_size && start.checked_add(n)? == end_of_record - 4)
            .then_some(start..start + n)
    })();
    Ok(parsed)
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
