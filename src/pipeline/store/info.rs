//! An `mcap info`-style summary of any MCAP file: header, message count, time range,
//! chunks and compression, channels with counts, rates and schemas, attachments and
//! metadata records; and, for a campaign file, each run's rate of every sensor and bounds
//! channel ([`run_rates`]), since a rate over the whole file spans the gaps between runs.

use super::source::{read_vec, RandomAccess, SliceSource};
use super::{guard, mcap_err, StoreError};
use crate::campaign::time::format_ns_utc;
use std::collections::BTreeMap;
use std::fmt;
use std::fmt::Write as _;
use std::path::Path;

/// One channel in a [`FileInfo`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: Option<String>,
    pub schema_encoding: Option<String>,
    pub messages: u64,
    /// Messages per second over the file's time range (None when it is zero).
    pub rate_hz: Option<f64>,
    pub metadata: BTreeMap<String, String>,
}

/// One attachment in a [`FileInfo`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentInfo {
    pub name: String,
    pub media_type: String,
    pub size: u64,
    pub log_time: u64,
}

/// Summary of an MCAP file.
#[derive(Debug, Clone, PartialEq)]
pub struct FileInfo {
    pub path: String,
    pub file_size: u64,
    pub library: String,
    pub profile: String,
    pub messages: u64,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub chunks: u64,
    /// Compression name (`""` = none) → (chunks, compressed bytes, uncompressed bytes).
    pub compression: BTreeMap<String, (u64, u64, u64)>,
    pub channels: Vec<ChannelInfo>,
    pub attachments: Vec<AttachmentInfo>,
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
}

impl FileInfo {
    /// Reads the header and summary of `path` through positioned reads (memory bounded by
    /// the summary, not by the file). Fails on a file without a summary (unfinished or
    /// truncated) or that is not MCAP.
    pub fn read(path: &Path) -> Result<FileInfo, StoreError> {
        let (shown, src) = super::reader::open_source(path)?;
        guard(&shown, || Self::from_source(&src, &shown))
    }

    /// Summarises an MCAP file held in memory (`shown` names it in errors).
    pub fn from_bytes(buf: &[u8], shown: &str) -> Result<FileInfo, StoreError> {
        Self::from_source(&SliceSource(buf), shown)
    }

    /// Summarises an MCAP file read from any random-access source.
    pub fn from_source(src: &dyn RandomAccess, shown: &str) -> Result<FileInfo, StoreError> {
        // Any MCAP file may be summarised, with or without CRCs, but never decoded before
        // its lengths (and the CRCs it has) are checked.
        let st =
            super::structure::check_structure_in(src, shown, super::structure::Crcs::IfPresent)?;
        let summary = super::structure::read_summary(src, shown, &st)?;
        let (library, profile) = read_header(src, shown, &st)?;
        let stats = summary.stats.clone().unwrap_or_default();
        let (start_ns, end_ns, messages) = time_range(&summary);
        let duration_s = match (start_ns, end_ns) {
            (Some(a), Some(b)) if b > a => Some((b - a) as f64 / 1e9),
            _ => None,
        };
        let compression = compression_of(&summary);
        let mut ids: Vec<u16> = summary.channels.keys().copied().collect();
        ids.sort_unstable();
        let channels = ids
            .into_iter()
            .map(|id| {
                let c = &summary.channels[&id];
                let n = stats.channel_message_counts.get(&id).copied().unwrap_or(0);
                ChannelInfo {
                    id,
                    topic: c.topic.clone(),
                    message_encoding: c.message_encoding.clone(),
                    schema_name: c.schema.as_ref().map(|s| s.name.clone()),
                    schema_encoding: c.schema.as_ref().map(|s| s.encoding.clone()),
                    messages: n,
                    rate_hz: duration_s.map(|d| n as f64 / d),
                    metadata: c.metadata.clone(),
                }
            })
            .collect();
        let attachments = summary
            .attachment_indexes
            .iter()
            .map(|a| AttachmentInfo {
                name: a.name.clone(),
                media_type: a.media_type.clone(),
                size: a.data_size,
                log_time: a.log_time,
            })
            .collect();
        let metadata = super::reader::read_all_metadata(src, shown, &summary)?;
        Ok(FileInfo {
            path: shown.to_string(),
            file_size: src.len(),
            library,
            profile,
            messages,
            start_ns,
            end_ns,
            chunks: summary.chunk_indexes.len() as u64,
            compression,
            channels,
            attachments,
            metadata,
        })
    }

    /// Duration between the first and last message, s.
    pub fn duration_s(&self) -> Option<f64> {
        match (self.start_ns, self.end_ns) {
            (Some(a), Some(b)) if b >= a => Some((b - a) as f64 / 1e9),
            _ => None,
        }
    }
}

/// First and last message times and the message count (from the statistics, else the
/// chunk indexes, with a count of 0).
fn time_range(summary: &mcap::Summary) -> (Option<u64>, Option<u64>, u64) {
    if let Some(stats) = &summary.stats {
        let has = stats.message_count > 0;
        return (
            has.then_some(stats.message_start_time),
            has.then_some(stats.message_end_time),
            stats.message_count,
        );
    }
    let chunks = &summary.chunk_indexes;
    let s = chunks.iter().map(|c| c.message_start_time).min();
    let e = chunks.iter().map(|c| c.message_end_time).max();
    (s, e, 0)
}

/// Compression name → (chunks, compressed bytes, uncompressed bytes).
fn compression_of(summary: &mcap::Summary) -> BTreeMap<String, (u64, u64, u64)> {
    let mut compression = BTreeMap::new();
    for c in &summary.chunk_indexes {
        let e = compression
            .entry(c.compression.clone())
            .or_insert((0, 0, 0));
        e.0 += 1;
        e.1 += c.compressed_size;
        e.2 += c.uncompressed_size;
    }
    compression
}

/// Longest Header record read for its library and profile strings.
const MAX_HEADER_BYTES: u64 = 1 << 20;

/// The library and profile of the file's Header record (the first record; empty strings
/// when there is none or it is longer than [`MAX_HEADER_BYTES`]).
fn read_header(
    src: &dyn RandomAccess,
    shown: &str,
    st: &super::structure::Structure,
) -> Result<(String, String), StoreError> {
    let magic = super::structure::MAGIC.len() as u64;
    let mut head = [0u8; 9];
    if st.data_end_at < magic + 9 {
        return Ok(Default::default());
    }
    super::source::read_at(src, shown, &mut head, magic)?;
    let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
    // The structure check bounded every record length by its section.
    if head[0] != 0x01 || len > MAX_HEADER_BYTES || magic + 9 + len > st.data_end_at {
        return Ok(Default::default());
    }
    let mut rec = super::structure::MAGIC.to_vec();
    rec.extend(read_vec(src, shown, magic..magic + 9 + len)?);
    let mut reader = mcap::read::LinearReader::new_with_options(
        &rec,
        mcap::read::Options::IgnoreEndMagic.into(),
    )
    .map_err(mcap_err(shown))?;
    if let Some(r) = reader.next() {
        if let mcap::records::Record::Header(h) = r.map_err(mcap_err(shown))? {
            return Ok((h.library, h.profile));
        }
    }
    Ok(Default::default())
}

fn human_bytes(n: u64) -> String {
    const U: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = n as f64;
    let mut i = 0;
    while v >= 1024.0 && i < U.len() - 1 {
        v /= 1024.0;
        i += 1;
    }
    if i == 0 {
        format!("{n} B")
    } else {
        format!("{v:.2} {}", U[i])
    }
}

impl fmt::Display for FileInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.write(f, false)
    }
}

impl FileInfo {
    /// The report as text; `full` shows every metadata key instead of the first 12 per record.
    pub fn render(&self, full: bool) -> String {
        struct R<'a>(&'a FileInfo, bool);
        impl fmt::Display for R<'_> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                self.0.write(f, self.1)
            }
        }
        R(self, full).to_string()
    }

    fn write(&self, f: &mut fmt::Formatter<'_>, full: bool) -> fmt::Result {
        self.write_file(f)?;
        self.write_compression(f)?;
        self.write_channels(f)?;
        writeln!(f, "attachments:  {}", self.attachments.len())?;
        for a in &self.attachments {
            writeln!(
                f,
                "  {}  [{}]  {}",
                a.name,
                a.media_type,
                human_bytes(a.size)
            )?;
        }
        self.write_metadata(f, full)
    }

    /// File, library, profile, messages, duration, start, end and chunks.
    fn write_file(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "file:         {} ({})",
            self.path,
            human_bytes(self.file_size)
        )?;
        writeln!(f, "library:      {}", self.library)?;
        writeln!(
            f,
            "profile:      {}",
            if self.profile.is_empty() {
                "(none)"
            } else {
                &self.profile
            }
        )?;
        writeln!(f, "messages:     {}", self.messages)?;
        match (self.start_ns, self.end_ns) {
            (Some(a), Some(b)) => {
                writeln!(f, "duration:     {:.3} s", self.duration_s().unwrap_or(0.0))?;
                writeln!(
                    f,
                    "start:        {} ({}.{:09})",
                    format_ns_utc(a),
                    a / 1_000_000_000,
                    a % 1_000_000_000
                )?;
                writeln!(
                    f,
                    "end:          {} ({}.{:09})",
                    format_ns_utc(b),
                    b / 1_000_000_000,
                    b % 1_000_000_000
                )?;
            }
            _ => writeln!(f, "duration:     (no messages)")?,
        }
        writeln!(f, "chunks:       {}", self.chunks)
    }

    /// Chunks and bytes per compression.
    fn write_compression(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.compression.is_empty() {
            return Ok(());
        }
        writeln!(f, "compression:")?;
        for (name, (n, c, u)) in &self.compression {
            let name = if name.is_empty() { "none" } else { name };
            let ratio = if *u > 0 {
                100.0 * *c as f64 / *u as f64
            } else {
                0.0
            };
            writeln!(
                f,
                "  {name}: [{n}/{} chunks] [{}/{} ({ratio:.2}%)]",
                self.chunks,
                human_bytes(*c),
                human_bytes(*u)
            )?;
        }
        Ok(())
    }

    /// One line per channel: id, topic, messages, rate, schema, encoding, unit.
    fn write_channels(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "channels:     {}", self.channels.len())?;
        let w = self
            .channels
            .iter()
            .map(|c| c.topic.len())
            .max()
            .unwrap_or(0);
        let wn = self
            .channels
            .iter()
            .map(|c| c.messages.to_string().len())
            .max()
            .unwrap_or(1);
        for c in &self.channels {
            let rate = c
                .rate_hz
                .map(|r| format!("{r:.2} Hz over the file"))
                .unwrap_or_else(|| "-".into());
            let schema = match (&c.schema_name, &c.schema_encoding) {
                (Some(n), Some(e)) => format!("{n} [{e}]"),
                _ => "(no schema)".into(),
            };
            let unit = c
                .metadata
                .get("unit")
                .map(|u| format!(" unit={u}"))
                .unwrap_or_default();
            writeln!(
                f,
                "  ({:>3}) {:<w$}  {:>wn$} msgs ({rate})  : {schema} [{}]{unit}",
                c.id, c.topic, c.messages, c.message_encoding
            )?;
        }
        Ok(())
    }

    /// The metadata records and their keys (the first 12 per record and values cut at 70
    /// characters unless `full`).
    fn write_metadata(&self, f: &mut fmt::Formatter<'_>, full: bool) -> fmt::Result {
        writeln!(f, "metadata:     {}", self.metadata.len())?;
        for (name, m) in &self.metadata {
            writeln!(f, "  {name}: {} keys", m.len())?;
            for (shown, (k, v)) in m.iter().enumerate() {
                if shown == 12 && !full {
                    writeln!(f, "    … {} more", m.len() - shown)?;
                    break;
                }
                let v = if !full && v.chars().count() > 70 {
                    format!("{}…", v.chars().take(70).collect::<String>())
                } else {
                    v.clone()
                };
                writeln!(f, "    {k} = {v}")?;
            }
        }
        Ok(())
    }
}

/// The rate of one channel in one run: from the median interval of its samples inside the
/// run's window, against the manifest's declared rate.
#[derive(Debug, Clone, PartialEq)]
pub struct RunChannelRate {
    pub topic: String,
    pub samples: usize,
    /// 1 / the median interval (None with fewer than two samples).
    pub rate_hz: Option<f64>,
    pub declared_hz: f64,
}

impl RunChannelRate {
    /// True when the measured rate differs from the declared one by more than 1 %.
    pub fn disagrees(&self) -> bool {
        self.rate_hz
            .is_some_and(|r| self.declared_hz > 0.0 && (r / self.declared_hz - 1.0).abs() > 0.01)
    }
}

/// The channels' rates in one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRates {
    pub run: String,
    pub start_ns: u64,
    pub end_ns: u64,
    pub channels: Vec<RunChannelRate>,
}

/// 1 / the median of the positive intervals of `t` (ns), in Hz.
fn median_rate(t: &[u64]) -> Option<f64> {
    let mut d: Vec<u64> = t
        .windows(2)
        .map(|w| w[1].saturating_sub(w[0]))
        .filter(|&d| d > 0)
        .collect();
    if d.is_empty() {
        return None;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable(mid);
    Some(1e9 / *m as f64)
}

/// Every run's rate of every sensor channel and, when the file holds bounds, every bounds
/// channel (bounds are given at the measured sample times inside the crossing window).
pub fn run_rates(reader: &super::CampaignReader) -> Result<Vec<RunRates>, StoreError> {
    let runs = reader.runs();
    let windows: Vec<(u64, u64)> = runs
        .iter()
        .map(|r| (r.start_ns, r.end_ns.saturating_add(1)))
        .collect();
    let series = reader.sensor_windows(&windows)?;
    let sensors = &reader.manifest().sensors;
    let mut bounds = Vec::with_capacity(sensors.len());
    for s in sensors {
        bounds.push(reader.bounds_series(&s.id)?);
    }
    let mut out = Vec::with_capacity(runs.len());
    for (w, run) in runs.iter().enumerate() {
        let mut channels = Vec::new();
        for (k, s) in sensors.iter().enumerate() {
            let t = &series[w][k].log_time;
            channels.push(RunChannelRate {
                topic: super::sensor_topic(&s.id, s.kind.quantity()),
                samples: t.len(),
                rate_hz: median_rate(t),
                declared_hz: s.sample_rate_hz,
            });
            if let Some(b) = &bounds[k] {
                let t: Vec<u64> = b
                    .log_time
                    .iter()
                    .copied()
                    .filter(|&t| t >= windows[w].0 && t < windows[w].1)
                    .collect();
                channels.push(RunChannelRate {
                    topic: super::bounds_topic(&s.id, s.kind.quantity()),
                    samples: t.len(),
                    rate_hz: median_rate(&t),
                    declared_hz: s.sample_rate_hz,
                });
            }
        }
        out.push(RunRates {
            run: run.id.clone(),
            start_ns: run.start_ns,
            end_ns: run.end_ns,
            channels,
        });
    }
    Ok(out)
}

/// The per-run rates as text: one block per run, one line per channel; a measured rate
/// more than 1 % from the declared one is said.
pub fn render_run_rates(runs: &[RunRates]) -> String {
    let mut o = String::new();
    let w = runs
        .iter()
        .flat_map(|r| r.channels.iter().map(|c| c.topic.len()))
        .max()
        .unwrap_or(0);
    let _ = writeln!(
        o,
        "runs:         {} (rates from the median sample interval inside each run)",
        runs.len()
    );
    for r in runs {
        let _ = writeln!(
            o,
            "  {}: {} to {} ({:.3} s)",
            r.run,
            format_ns_utc(r.start_ns),
            format_ns_utc(r.end_ns),
            r.end_ns.saturating_sub(r.start_ns) as f64 / 1e9
        );
        for c in &r.channels {
            let rate = c
                .rate_hz
                .map(|v| format!("{v:.2} Hz"))
                .unwrap_or_else(|| "-".into());
            let note = if c.disagrees() {
                "  DISAGREES with the declared rate (more than 1 %)".to_string()
            } else {
                String::new()
            };
            let _ = writeln!(
                o,
                "    {:<w$}  {:>8} samples  {rate:>12} (declared {} Hz){note}",
                c.topic, c.samples, c.declared_hz
            );
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_come_from_the_median_interval_across_gaps() {
        // 1024 Hz with one gap of a minute: the median interval is still 1/1024 s.
        let mut t: Vec<u64> = (0..100u64).map(|i| i * 1_000_000_000 / 1024).collect();
        let last = *t.last().unwrap();
        t.extend((1..100u64).map(|i| last + 60_000_000_000 + i * 1_000_000_000 / 1024));
        let r = median_rate(&t).unwrap();
        assert!((r - 1024.0).abs() < 0.01, "{r}");
        assert_eq!(median_rate(&t[..1]), None);
        let c = |declared_hz| RunChannelRate {
            topic: "/sensor/S1/strain".into(),
            samples: t.len(),
            rate_hz: Some(r),
            declared_hz,
        };
        assert!(c(1000.0).disagrees(), "1000 Hz declared on 1024 Hz data");
        assert!(!c(1024.0).disagrees());
        let text = render_run_rates(&[RunRates {
            run: "r1".into(),
            start_ns: 0,
            end_ns: 61_000_000_000,
            channels: vec![c(1000.0)],
        }]);
        assert!(
            text.contains("1024.00 Hz (declared 1000 Hz)  DISAGREES"),
            "{text}"
        );
    }
}
