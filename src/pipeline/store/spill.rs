//! Sensor samples spilled to temporary files while a campaign is ingested, so that memory
//! is bounded by a buffer, not by the recording.
//!
//! A [`SpillWriter`] appends samples `(log_time, value, flags, sequence)` as fixed 21-byte
//! little-endian records to a file (in a scratch directory beside the output, see
//! [`crate::output::ScratchDir`], which removes it). A finished [`SpillFile`] is read back
//! in order by a [`SpillCursor`] over any index range, and searched by time with positioned
//! reads. A [`SpilledSeries`] is one sensor's campaign series: consecutive segments of spill
//! files (one per run, each a time window of what a file held), with gaps flagged as they
//! are read, which [`crate::store::write_ingested`] merges by time like in-memory series.
//!
//! This module knows samples and files; it must not know raw formats or the MCAP layout.

use crate::campaign::{flags, QualityCounts};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Bytes of one spilled sample.
pub const RECORD_BYTES: u64 = 21;

/// Buffer of a spill writer or cursor.
const BUFFER_BYTES: usize = 64 << 10;

/// One sample: time (ns since the epoch), SI value, flags, sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t: u64,
    pub v: f64,
    pub flags: u8,
    pub seq: u32,
}

fn encode(s: &Sample) -> [u8; RECORD_BYTES as usize] {
    let mut b = [0u8; RECORD_BYTES as usize];
    b[0..8].copy_from_slice(&s.t.to_le_bytes());
    b[8..16].copy_from_slice(&s.v.to_bits().to_le_bytes());
    b[16] = s.flags;
    b[17..21].copy_from_slice(&s.seq.to_le_bytes());
    b
}

fn decode(b: &[u8; RECORD_BYTES as usize]) -> Sample {
    let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().expect("8 bytes"));
    Sample {
        t: u64_at(0),
        v: f64::from_bits(u64_at(8)),
        flags: b[16],
        seq: u32::from_le_bytes(b[17..21].try_into().expect("4 bytes")),
    }
}

/// Appends samples to a new spill file.
pub struct SpillWriter {
    out: BufWriter<File>,
    path: PathBuf,
    len: u64,
}

impl SpillWriter {
    /// Creates `path` (which must not exist).
    pub fn create(path: &Path) -> std::io::Result<SpillWriter> {
        let f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)?;
        Ok(SpillWriter {
            out: BufWriter::with_capacity(BUFFER_BYTES, f),
            path: path.to_path_buf(),
            len: 0,
        })
    }

    /// Appends one sample.
    #[inline]
    pub fn push(&mut self, s: Sample) -> std::io::Result<()> {
        self.out.write_all(&encode(&s))?;
        self.len += 1;
        Ok(())
    }

    /// Samples written so far.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// True before the first sample.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Flushes the file and returns it for reading.
    pub fn finish(self) -> std::io::Result<SpillFile> {
        let SpillWriter { out, path, len } = self;
        out.into_inner().map_err(|e| e.into_error())?;
        Ok(SpillFile { path, len })
    }
}

/// A finished spill file: `len` samples in the order they were written.
#[derive(Debug)]
pub struct SpillFile {
    path: PathBuf,
    len: u64,
}

impl SpillFile {
    /// Number of samples.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// True when it holds no sample.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Where it is.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Reads the samples `range` (clamped to the file) in order.
    pub fn cursor(&self, range: std::ops::Range<u64>) -> std::io::Result<SpillCursor> {
        let (a, b) = (range.start.min(self.len), range.end.min(self.len));
        let mut f = File::open(&self.path)?;
        f.seek(SeekFrom::Start(a * RECORD_BYTES))?;
        Ok(SpillCursor {
            r: BufReader::with_capacity(BUFFER_BYTES, f),
            left: b.saturating_sub(a),
        })
    }

    /// The sample at index `i` (< `len`), by one positioned read.
    pub fn get(&self, i: u64) -> std::io::Result<Sample> {
        let mut c = self.cursor(i..i + 1)?;
        c.next_sample()?
            .ok_or_else(|| std::io::Error::other(format!("spill index {i} out of range")))
    }

    /// The first index whose time is not below `t` (all samples are in increasing time),
    /// by binary search with positioned reads.
    pub fn partition_point(&self, t: u64) -> std::io::Result<u64> {
        let (mut lo, mut hi) = (0u64, self.len);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.get(mid)?.t < t {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        Ok(lo)
    }

    /// The times of the samples `range` (for a rate estimate over a bounded head).
    pub fn times(&self, range: std::ops::Range<u64>) -> std::io::Result<Vec<u64>> {
        let mut c = self.cursor(range)?;
        let mut out = Vec::with_capacity(c.left.min(1 << 20) as usize);
        while let Some(s) = c.next_sample()? {
            out.push(s.t);
        }
        Ok(out)
    }
}

impl Drop for SpillFile {
    fn drop(&mut self) {
        // The scratch directory is removed as a whole too; this frees the disk early.
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Reads samples of a spill file in order.
pub struct SpillCursor {
    r: BufReader<File>,
    left: u64,
}

impl SpillCursor {
    /// The next sample, or `None` at the end of the range.
    #[inline]
    pub fn next_sample(&mut self) -> std::io::Result<Option<Sample>> {
        if self.left == 0 {
            return Ok(None);
        }
        let mut b = [0u8; RECORD_BYTES as usize];
        self.r.read_exact(&mut b)?;
        self.left -= 1;
        Ok(Some(decode(&b)))
    }
}

/// A run's share of a sensor's series: samples `range` of `file`, with the gap flag set on
/// every sample after the first whose interval exceeds `gap_limit_ns`.
#[derive(Debug, Clone)]
pub struct Segment {
    pub file: Arc<SpillFile>,
    pub range: std::ops::Range<u64>,
    pub gap_limit_ns: f64,
}

impl Segment {
    /// Number of samples.
    pub fn len(&self) -> u64 {
        self.range.end - self.range.start
    }

    /// True when it holds no sample.
    pub fn is_empty(&self) -> bool {
        self.range.is_empty()
    }

    /// Flag counts, gaps included (one pass over the segment).
    pub fn quality(&self) -> std::io::Result<QualityCounts> {
        let mut q = QualityCounts::default();
        let mut c = SegmentCursor::new(self)?;
        let mut piece = Vec::with_capacity(4096);
        loop {
            let more = c.next_sample()?;
            if let Some(s) = &more {
                piece.push(s.flags);
            }
            if piece.len() == piece.capacity() || (more.is_none() && !piece.is_empty()) {
                q.add(&QualityCounts::from_flags(&piece));
                piece.clear();
            }
            if more.is_none() {
                return Ok(q);
            }
        }
    }
}

/// Reads a segment with its gaps flagged.
pub struct SegmentCursor {
    inner: SpillCursor,
    prev: Option<u64>,
    gap_limit_ns: f64,
}

impl SegmentCursor {
    pub fn new(seg: &Segment) -> std::io::Result<SegmentCursor> {
        Ok(SegmentCursor {
            inner: seg.file.cursor(seg.range.clone())?,
            prev: None,
            gap_limit_ns: seg.gap_limit_ns,
        })
    }

    /// The next sample with its gap flag, or `None` at the end.
    #[inline]
    pub fn next_sample(&mut self) -> std::io::Result<Option<Sample>> {
        let Some(mut s) = self.inner.next_sample()? else {
            return Ok(None);
        };
        if let Some(p) = self.prev {
            if (s.t - p) as f64 > self.gap_limit_ns {
                s.flags |= flags::GAP_BEFORE;
            }
        }
        self.prev = Some(s.t);
        Ok(Some(s))
    }
}

/// One sensor's campaign series as spilled segments, in time order (runs do not overlap).
#[derive(Debug, Clone)]
pub struct SpilledSeries {
    pub sensor_id: String,
    pub segments: Vec<Segment>,
    /// Flag counts over all segments.
    pub quality: QualityCounts,
    /// Times of the first and last sample.
    pub first_ns: Option<u64>,
    pub last_ns: Option<u64>,
}

impl SpilledSeries {
    /// An empty series of `sensor_id`.
    pub fn new(sensor_id: &str) -> SpilledSeries {
        SpilledSeries {
            sensor_id: sensor_id.to_string(),
            segments: Vec::new(),
            quality: QualityCounts::default(),
            first_ns: None,
            last_ns: None,
        }
    }

    /// Number of samples.
    pub fn len(&self) -> u64 {
        self.segments.iter().map(Segment::len).sum()
    }

    /// True when it holds no sample.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends a segment that starts after the last sample, with its quality and extent.
    pub fn push(&mut self, seg: Segment, q: &QualityCounts, first: u64, last: u64) {
        self.quality.add(q);
        self.first_ns.get_or_insert(first);
        self.last_ns = Some(last);
        self.segments.push(seg);
    }

    /// Reads every sample in order.
    pub fn cursor(&self) -> SeriesCursor<'_> {
        SeriesCursor {
            series: self,
            next_segment: 0,
            current: None,
        }
    }
}

/// Reads a [`SpilledSeries`] segment after segment.
pub struct SeriesCursor<'a> {
    series: &'a SpilledSeries,
    next_segment: usize,
    current: Option<SegmentCursor>,
}

impl SeriesCursor<'_> {
    /// The next sample, or `None` at the end.
    #[inline]
    pub fn next_sample(&mut self) -> std::io::Result<Option<Sample>> {
        loop {
            if let Some(c) = &mut self.current {
                if let Some(s) = c.next_sample()? {
                    return Ok(Some(s));
                }
                self.current = None;
            }
            let Some(seg) = self.series.segments.get(self.next_segment) else {
                return Ok(None);
            };
            self.next_segment += 1;
            self.current = Some(SegmentCursor::new(seg)?);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(k: u64) -> Sample {
        Sample {
            t: 1_000 + 10 * k + if k >= 5 { 100 } else { 0 },
            v: -(k as f64) * 0.25,
            flags: if k % 3 == 1 { flags::NAN } else { 0 },
            seq: k as u32 + 7,
        }
    }

    #[test]
    fn samples_read_back_as_written_with_gaps_flagged() {
        let dir = std::env::temp_dir().join(format!("bb-spill-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut w = SpillWriter::create(&dir.join("a")).unwrap();
        for k in 0..10 {
            w.push(sample(k)).unwrap();
        }
        let f = Arc::new(w.finish().unwrap());
        assert_eq!(f.len(), 10);
        assert_eq!(f.get(3).unwrap(), sample(3));
        // Times 1000..1040, then 1150..1190: the window [1030, 1161) is indices 3..7.
        assert_eq!(f.partition_point(1030).unwrap(), 3);
        assert_eq!(f.partition_point(1031).unwrap(), 4);
        assert_eq!(f.partition_point(1160).unwrap(), 6);
        assert_eq!(f.partition_point(1161).unwrap(), 7);
        assert_eq!(f.partition_point(u64::MAX).unwrap(), 10);
        let seg = Segment {
            file: f.clone(),
            range: 3..7,
            gap_limit_ns: 15.0,
        };
        let mut s = SpilledSeries::new("S");
        s.push(seg.clone(), &seg.quality().unwrap(), 1030, 1160);
        let mut c = s.cursor();
        let mut got = Vec::new();
        while let Some(x) = c.next_sample().unwrap() {
            got.push(x);
        }
        let mut want: Vec<Sample> = (3..7).map(sample).collect();
        // 1040 → 1150 is the one interval above 15 ns; the segment's first sample is never
        // flagged (what came before it belongs to another run or is outside the window).
        want[2].flags |= flags::GAP_BEFORE;
        assert_eq!(got, want);
        assert_eq!(s.quality.gaps, 1);
        assert_eq!(s.quality.samples, 4);
        assert_eq!(s.quality.nan, (3..7).filter(|k| k % 3 == 1).count() as u64);
        drop(c);
        drop(s);
        drop(seg);
        let p = f.path().to_path_buf();
        drop(f);
        assert!(!p.exists(), "a dropped spill file is removed");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
