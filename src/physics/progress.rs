//! Progress of long computations: the one trait every layer reports through (ingest's reading
//! and writing, predict's runs, the MCAP writer, Monte Carlo, the global PSO, the paper's
//! tables), so that the command line draws one kind of bar for all of them.
//!
//! A computation opens a stage with [`Progress::start`] (a label and the number of units it
//! will do, 0 when unknown), reports finished units with [`Progress::advance`] and closes it
//! with [`Progress::finish`]; [`stage`] returns a guard that finishes on drop, so a stage
//! left by `?` is closed too. Stages nest (a Monte Carlo run inside a case of `reproduce`):
//! `advance` counts for the innermost open stage. [`Progress::note`] is a line of text (a
//! step done, a warning) shown above any bar.
//!
//! Code that runs in parallel takes `&(dyn Progress + Sync)` and may call `advance` from any
//! thread; it never opens stages from more than one thread at a time.
//!
//! It must not know how progress is shown (the command line draws it with indicatif, and
//! nothing when stderr is not a terminal) nor anything of files or terminals.

use std::cell::RefCell;

/// Where a long computation says how far it is. Every method has a no-op default, so a sink
/// implements only what it shows.
pub trait Progress {
    /// A stage of `total` units (0: unknown) begins, nested in any stage still open.
    fn start(&self, label: &str, total: u64) {
        let _ = (label, total);
    }
    /// `n` more units of the innermost open stage are done.
    fn advance(&self, n: u64) {
        let _ = n;
    }
    /// The innermost open stage is done.
    fn finish(&self) {}
    /// A line for the reader: a step done, a warning.
    fn note(&self, line: &str) {
        let _ = line;
    }
}

/// Shows nothing: for callers that want no progress (tests, benchmarks, `--quiet`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

impl Progress for Silent {}

/// A sink that shows nothing, for `&SILENT` where a `&(dyn Progress + Sync)` is asked.
pub static SILENT: Silent = Silent;

/// An open stage of a [`Progress`]: [`Progress::finish`]es it when dropped.
pub struct Stage<'a> {
    progress: &'a dyn Progress,
}

impl Stage<'_> {
    /// `n` more units done (as [`Progress::advance`]).
    pub fn advance(&self, n: u64) {
        self.progress.advance(n);
    }
}

impl Drop for Stage<'_> {
    fn drop(&mut self) {
        self.progress.finish();
    }
}

/// Opens a stage of `total` units on `progress`, closed when the guard is dropped.
pub fn stage<'a>(progress: &'a dyn Progress, label: &str, total: u64) -> Stage<'a> {
    progress.start(label, total);
    Stage { progress }
}

/// Notes passed to a closure, counts ignored: for a caller that shows lines only (`watch`
/// turns them into its events). Not `Sync`: for code that reports from one thread.
pub struct Lines<F: FnMut(&str)>(RefCell<F>);

impl<F: FnMut(&str)> Lines<F> {
    pub fn new(f: F) -> Self {
        Lines(RefCell::new(f))
    }
}

impl<F: FnMut(&str)> Progress for Lines<F> {
    fn note(&self, line: &str) {
        // A note from inside a note (the closure reporting again) is dropped, not a panic.
        if let Ok(mut f) = self.0.try_borrow_mut() {
            f(line);
        }
    }
}

/// A sink that records what it is told, for tests: every stage with the units it was
/// advanced by, and the notes. Safe to advance from several threads.
#[derive(Debug, Default)]
pub struct Recorder {
    state: std::sync::Mutex<Recorded>,
}

/// What a [`Recorder`] was told.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Recorded {
    /// Every stage in the order started: (label, total, units advanced, finished).
    pub stages: Vec<RecordedStage>,
    /// The notes in order.
    pub notes: Vec<String>,
    /// Units advanced while no stage was open.
    pub stray: u64,
}

/// One stage a [`Recorder`] saw.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordedStage {
    pub label: String,
    pub total: u64,
    pub done: u64,
    pub finished: bool,
    /// How deeply it was nested (0: no stage open around it).
    pub depth: usize,
}

impl Recorder {
    /// What was recorded so far.
    pub fn recorded(&self) -> Recorded {
        self.lock().clone()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Recorded> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Recorded {
    /// The stages still open, innermost last (indices into `stages`).
    fn open(&self) -> Vec<usize> {
        let mut open = Vec::new();
        for (i, s) in self.stages.iter().enumerate() {
            if !s.finished {
                open.push(i);
            }
        }
        open
    }
}

impl Progress for Recorder {
    fn start(&self, label: &str, total: u64) {
        let mut r = self.lock();
        let depth = r.open().len();
        r.stages.push(RecordedStage {
            label: label.to_string(),
            total,
            done: 0,
            finished: false,
            depth,
        });
    }

    fn advance(&self, n: u64) {
        let mut r = self.lock();
        match r.open().last() {
            Some(&i) => r.stages[i].done += n,
            None => r.stray += n,
        }
    }

    fn finish(&self) {
        let mut r = self.lock();
        if let Some(&i) = r.open().last() {
            r.stages[i].finished = true;
        }
    }

    fn note(&self, line: &str) {
        self.lock().notes.push(line.to_string());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_nest_and_the_innermost_advances() {
        let r = Recorder::default();
        {
            let outer = stage(&r, "cases", 2);
            {
                let inner = stage(&r, "samples", 3);
                inner.advance(2);
                inner.advance(1);
            }
            outer.advance(1);
            r.note("case 1 done");
            outer.advance(1);
        }
        r.advance(5);
        let got = r.recorded();
        assert_eq!(got.stages.len(), 2);
        assert_eq!(
            (
                got.stages[0].label.as_str(),
                got.stages[0].done,
                got.stages[0].depth
            ),
            ("cases", 2, 0)
        );
        assert_eq!(
            (
                got.stages[1].label.as_str(),
                got.stages[1].done,
                got.stages[1].depth
            ),
            ("samples", 3, 1)
        );
        assert!(got.stages.iter().all(|s| s.finished && s.done == s.total));
        assert_eq!(got.notes, vec!["case 1 done".to_string()]);
        assert_eq!(got.stray, 5);
    }

    #[test]
    fn a_stage_left_early_is_finished() {
        let r = Recorder::default();
        let f = || -> Result<(), ()> {
            let _s = stage(&r, "work", 10);
            Err(())
        };
        assert!(f().is_err());
        assert!(r.recorded().stages[0].finished);
    }

    #[test]
    fn lines_pass_notes_and_ignore_counts() {
        let mut seen = Vec::new();
        {
            let l = Lines::new(|s: &str| seen.push(s.to_string()));
            l.start("x", 3);
            l.advance(3);
            l.note("one");
            l.finish();
            l.note("two");
        }
        assert_eq!(seen, vec!["one".to_string(), "two".to_string()]);
    }
}
