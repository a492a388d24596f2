//! A campaign's measured data in SI, as plain columnar arrays: one [`SensorSeries`] per
//! sensor, one [`ProfileTrack`] per road-profile track, and the per-sample quality flags.
//!
//! These types are what `ingest` produces and what `store` writes and reads back; they know
//! nothing of files or MCAP.

/// Per-sample quality flags (a bit set, stored as the `flags` field of each message).
pub mod flags {
    /// The interval since the previous sample exceeds 1.5 × the nominal interval.
    pub const GAP_BEFORE: u8 = 1;
    /// The value is missing: `NAN`, `NaN`, or an empty cell. Stored as `null`.
    pub const NAN: u8 = 2;
    /// The value is infinite (`INF`, `-INF`). Stored as `null`.
    pub const INF: u8 = 4;
    /// The calibrated value lies outside the sensor's `valid_range`.
    pub const OUT_OF_RANGE: u8 = 8;
    /// Any flag that makes the value unusable (NaN or infinite).
    pub const INVALID: u8 = NAN | INF;
}

/// Counts of flagged samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QualityCounts {
    pub samples: u64,
    pub gaps: u64,
    pub nan: u64,
    pub inf: u64,
    pub out_of_range: u64,
}

impl QualityCounts {
    /// Counts the flags of a slice of samples.
    pub fn from_flags(f: &[u8]) -> Self {
        let mut q = QualityCounts {
            samples: f.len() as u64,
            ..Default::default()
        };
        for &b in f {
            if b != 0 {
                q.gaps += (b & flags::GAP_BEFORE != 0) as u64;
                q.nan += (b & flags::NAN != 0) as u64;
                q.inf += (b & flags::INF != 0) as u64;
                q.out_of_range += (b & flags::OUT_OF_RANGE != 0) as u64;
            }
        }
        q
    }

    /// Adds another count.
    pub fn add(&mut self, o: &QualityCounts) {
        self.samples += o.samples;
        self.gaps += o.gaps;
        self.nan += o.nan;
        self.inf += o.inf;
        self.out_of_range += o.out_of_range;
    }
}

/// One sensor's samples, in SI, sorted by strictly increasing `log_time`.
///
/// Invalid samples (NaN/INF) are kept with `value = NaN` and their flag set.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SensorSeries {
    pub sensor_id: String,
    /// `deflection` or `strain`.
    pub quantity: String,
    /// SI unit of `value`: `m` or `m/m`.
    pub unit: String,
    /// Nanoseconds since the Unix epoch (the MCAP log_time).
    pub log_time: Vec<u64>,
    pub value: Vec<f64>,
    pub flags: Vec<u8>,
    /// MCAP sequence: the TOA5 RECORD number, or the sample's index in its file.
    pub sequence: Vec<u32>,
}

impl SensorSeries {
    /// An empty series.
    pub fn new(sensor_id: &str, quantity: &str, unit: &str) -> Self {
        SensorSeries {
            sensor_id: sensor_id.to_string(),
            quantity: quantity.to_string(),
            unit: unit.to_string(),
            ..Default::default()
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.log_time.len()
    }

    pub fn is_empty(&self) -> bool {
        self.log_time.is_empty()
    }

    /// Appends a sample.
    #[inline]
    pub fn push(&mut self, t: u64, v: f64, f: u8, seq: u32) {
        self.log_time.push(t);
        self.value.push(v);
        self.flags.push(f);
        self.sequence.push(seq);
    }

    /// Index range of the samples with `t0 <= log_time < t1`.
    pub fn range(&self, t0: u64, t1: u64) -> std::ops::Range<usize> {
        let a = self.log_time.partition_point(|&t| t < t0);
        let b = self.log_time.partition_point(|&t| t < t1);
        a..b
    }

    /// A copy of the samples with `t0 <= log_time < t1` (e.g. one run's window).
    pub fn window(&self, t0: u64, t1: u64) -> SensorSeries {
        let r = self.range(t0, t1);
        SensorSeries {
            sensor_id: self.sensor_id.clone(),
            quantity: self.quantity.clone(),
            unit: self.unit.clone(),
            log_time: self.log_time[r.clone()].to_vec(),
            value: self.value[r.clone()].to_vec(),
            flags: self.flags[r.clone()].to_vec(),
            sequence: self.sequence[r].to_vec(),
        }
    }

    /// Flag counts.
    pub fn quality(&self) -> QualityCounts {
        QualityCounts::from_flags(&self.flags)
    }
}

/// One road-profile track, in SI, sorted by increasing bridge `x`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ProfileTrack {
    pub name: String,
    /// Deck y of the wheel path, m.
    pub y: f64,
    /// Bridge x of each sample, m (negative before the entry support).
    pub x: Vec<f64>,
    /// Elevation, m (NaN where the profiler reported none, with the flag set).
    pub elevation: Vec<f64>,
    pub flags: Vec<u8>,
    /// The file it came from (the attachment name).
    pub source: String,
}

impl ProfileTrack {
    /// Sample interval, m (from the first two samples; NaN when fewer than two).
    pub fn dx(&self) -> f64 {
        if self.x.len() < 2 {
            f64::NAN
        } else {
            (self.x[self.x.len() - 1] - self.x[0]) / (self.x.len() - 1) as f64
        }
    }

    /// Covered length `[x_min, x_max]`, m.
    pub fn extent(&self) -> Option<(f64, f64)> {
        Some((*self.x.first()?, *self.x.last()?))
    }

    /// True when the track covers `[a, b]` (e.g. approach plus bridge length for a run).
    pub fn covers(&self, a: f64, b: f64) -> bool {
        self.extent()
            .is_some_and(|(lo, hi)| lo <= a.min(b) && hi >= a.max(b))
    }
}

/// The road profile of a campaign: all tracks.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RoadProfile {
    pub tracks: Vec<ProfileTrack>,
}

impl RoadProfile {
    /// The track nearest a lateral position (e.g. a wheel path), if any.
    pub fn nearest_track(&self, y: f64) -> Option<&ProfileTrack> {
        self.tracks
            .iter()
            .min_by(|a, b| (a.y - y).abs().total_cmp(&(b.y - y).abs()))
    }

    /// A track by name.
    pub fn track(&self, name: &str) -> Option<&ProfileTrack> {
        self.tracks.iter().find(|t| t.name == name)
    }
}
