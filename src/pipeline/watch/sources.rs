//! The raw files `watch` reads, each read once as it grows and kept as a snapshot.
//!
//! Every raw file of the manifest (a run's own file or a record's) has one
//! [`Growing`] reader here, by its manifest path: the detection, the live samples and the
//! ingest of a run all take the samples from it, so a file is parsed once however many
//! runs use it and however often it is looked at (only its appended bytes are read), and a
//! run is ingested from the bytes read so far ([`Sources::parsed`]), not from the file as
//! it is when the campaign file is written. A reader whose last update failed keeps its
//! last good snapshot; the error is kept to say why a run waits. A manifest edit that
//! changes how a file is read (its spec, the sensors, the origin of its times) starts its
//! reader anew.
//!
//! This module knows the manifest's file specs and the ingest's table reader; nothing of
//! runs' completeness, the model or the outputs.

use super::growing::{Growing, Update};
use crate::campaign::{Manifest, RawFile, SensorSeries};
use crate::ingest::table::FileContext;
use crate::ingest::{Attach, Parsed};
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

/// The raw files read so far.
pub(super) struct Sources {
    dir: PathBuf,
    /// By path: the reader and how it reads (the file's spec, the sensors, the origin).
    files: BTreeMap<String, (String, Growing)>,
    /// The error of a file's last update, when it failed.
    errors: BTreeMap<String, String>,
    /// By path: changed each time the file is read whole (its samples so far may not be
    /// those read before), so that what was derived from them is derived again.
    epochs: BTreeMap<String, u64>,
    reads: u64,
}

impl Sources {
    pub(super) fn new(dir: PathBuf) -> Sources {
        Sources {
            dir,
            files: BTreeMap::new(),
            errors: BTreeMap::new(),
            epochs: BTreeMap::new(),
            reads: 0,
        }
    }

    /// Reads what was appended to `spec`'s file (times counted from `origin`, the run's or
    /// record's start). On error the last good snapshot is kept.
    pub(super) fn update(
        &mut self,
        m: &Manifest,
        spec: &RawFile,
        origin: u64,
    ) -> Result<Update, String> {
        let ctx = FileContext {
            manifest: m,
            shown: &spec.path,
            spec,
            run_start_ns: origin,
            utc_offset: spec
                .utc_offset
                .map(|o| o.0)
                .unwrap_or_else(|| m.utc_offset()),
            part: false,
        };
        // A manifest edit that changes how the file is read (its columns, a sensor's
        // calibration, the record's start): read whole again.
        let how = format!("{spec:?}\n{:?}\n{origin}", m.sensors);
        let path = self.dir.join(&spec.path);
        let slot = self
            .files
            .entry(spec.path.clone())
            .or_insert_with(|| (how.clone(), Growing::new(path.clone())));
        if slot.0 != how {
            *slot = (how, Growing::new(path));
        }
        match slot.1.update(&ctx) {
            Ok(u) => {
                self.errors.remove(&spec.path);
                if u == Update::Reread {
                    self.reads += 1;
                    self.epochs.insert(spec.path.clone(), self.reads);
                }
                Ok(u)
            }
            Err(e) => {
                let e = e.to_string();
                self.errors.insert(spec.path.clone(), e.clone());
                Err(e)
            }
        }
    }

    /// The samples read so far of `path` (none before its first good read).
    pub(super) fn series(&self, path: &str) -> &[(usize, SensorSeries)] {
        self.files
            .get(path)
            .map_or(&[], |(_, g)| g.series.as_slice())
    }

    /// Which whole read of `path` its samples so far continue (0: never read): the same
    /// value at two looks means the second look's samples extend the first's.
    pub(super) fn epoch(&self, path: &str) -> u64 {
        self.epochs.get(path).copied().unwrap_or(0)
    }

    /// The error of the last update of `path`, when it failed.
    pub(super) fn error(&self, path: &str) -> Option<&str> {
        self.errors.get(path).map(String::as_str)
    }

    /// Bytes of `path` read so far.
    pub(super) fn offset(&self, path: &str) -> Option<u64> {
        self.files.get(path).map(|(_, g)| g.offset())
    }

    /// The snapshot of `path` for the ingest, or why there is none (never read, or its
    /// last update failed and `strict`). With `windows` (a record's runs), it attaches the
    /// excerpt of the file that holds them ([`Growing::excerpt`]); else the bytes read.
    pub(super) fn parsed(
        &self,
        path: &str,
        strict: bool,
        windows: &[(u64, u64)],
    ) -> Result<Parsed<'_>, String> {
        if let Some(e) = self.errors.get(path).filter(|_| strict) {
            return Err(e.clone());
        }
        let g = self.files.get(path).map(|(_, g)| g);
        let Some(snap) = g.and_then(Growing::snapshot) else {
            return Err(self
                .errors
                .get(path)
                .cloned()
                .unwrap_or_else(|| format!("{path}: not read yet")));
        };
        let mut facts = snap.facts.clone();
        let excerpt = match (g, windows.is_empty()) {
            (Some(g), false) => g.excerpt(windows).map_err(|e| e.to_string())?,
            _ => None,
        };
        let attach = match excerpt {
            Some(bytes) => {
                facts.insert(
                    "watch.excerpt".into(),
                    format!(
                        "{} bytes: the header and the lines of the runs' windows, of the first {} bytes (CRC-32 {:08X}) read while the record grew",
                        bytes.len(),
                        snap.len,
                        snap.crc
                    ),
                );
                Attach::Excerpt(bytes)
            }
            None => Attach::Prefix {
                len: snap.len,
                crc: snap.crc,
            },
        };
        Ok(Parsed {
            series: snap.series,
            facts,
            attach,
        })
    }

    /// Forgets what was read of `path`: it is read whole at its next update.
    pub(super) fn forget(&mut self, path: &str) {
        self.files.remove(path);
    }

    /// Forgets the files the manifest no longer names.
    pub(super) fn retain(&mut self, m: &Manifest) {
        let named: BTreeSet<&str> = m
            .runs
            .iter()
            .flat_map(|r| r.files.iter())
            .chain(m.records.iter().flat_map(|r| r.files.iter()))
            .map(|f| f.path.as_str())
            .collect();
        self.files.retain(|p, _| named.contains(p.as_str()));
        self.errors.retain(|p, _| named.contains(p.as_str()));
    }
}
