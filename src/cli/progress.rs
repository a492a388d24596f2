//! The command line's drawing of the library's [`Progress`]: one indicatif bar per open stage
//! (nested stages stacked, the innermost last), each with where it is and an estimate of the
//! time left, on stderr; nothing is drawn when stderr is not a terminal (a pipe, a file, CI)
//! or the command is `--quiet`. Notes are printed above the bars (and without them, as plain
//! lines), unless quiet.
//!
//! It knows nothing of what is computed: the library says which stages there are.

use bridgebounds::progress::Progress;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Above this many units a bar shows a percentage instead of the count (bytes, messages).
const COUNT_LIMIT: u64 = 100_000;

/// Progress drawn on stderr.
pub struct Bars {
    multi: MultiProgress,
    open: Mutex<Vec<ProgressBar>>,
    /// Bars are drawn (stderr is a terminal and not quiet).
    drawn: bool,
    /// Notes are printed (not quiet).
    notes: bool,
    /// Notes are prefixed by the seconds since this instant.
    clock: Option<Instant>,
}

impl Bars {
    /// Bars on stderr if it is a terminal, notes unless `quiet`.
    pub fn stderr(quiet: bool) -> Bars {
        let drawn = !quiet && std::io::stderr().is_terminal();
        let target = if drawn {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        Bars {
            multi: MultiProgress::with_draw_target(target),
            open: Mutex::new(Vec::new()),
            drawn,
            notes: !quiet,
            clock: None,
        }
    }

    /// The same with every note prefixed by `[  t.t s]`, the seconds since now.
    pub fn timed(mut self) -> Bars {
        self.clock = Some(Instant::now());
        self
    }

    fn open(&self) -> MutexGuard<'_, Vec<ProgressBar>> {
        self.open.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The bar of a stage of `total` units (0: unknown, a spinner); short enough that a
/// nested label still fits an 80-column terminal.
fn bar(label: &str, total: u64) -> ProgressBar {
    let (bar, template) = if total == 0 {
        (
            ProgressBar::new_spinner(),
            "{prefix} {spinner} {elapsed} elapsed",
        )
    } else if total > COUNT_LIMIT {
        (
            ProgressBar::new(total),
            "{prefix} [{bar:20}] {percent:>3} %, {elapsed} elapsed, ~{eta} left",
        )
    } else {
        (
            ProgressBar::new(total),
            "{prefix} [{bar:20}] {pos}/{len}, {elapsed} elapsed, ~{eta} left",
        )
    };
    let style = ProgressStyle::with_template(template)
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    bar.with_style(style).with_prefix(label.to_string())
}

impl Progress for Bars {
    fn start(&self, label: &str, total: u64) {
        let b = self.multi.add(bar(label, total));
        if self.drawn {
            // Elapsed time and estimate move between units too (a refinement between two
            // Monte Carlo stages takes seconds).
            b.enable_steady_tick(Duration::from_millis(250));
        }
        self.open().push(b);
    }

    fn advance(&self, n: u64) {
        let b = self.open().last().cloned();
        if let Some(b) = b {
            b.inc(n);
        }
    }

    fn finish(&self) {
        let b = self.open().pop();
        if let Some(b) = b {
            b.finish_and_clear();
            self.multi.remove(&b);
        }
    }

    fn note(&self, line: &str) {
        if !self.notes {
            return;
        }
        let text = match self.clock {
            Some(t0) => format!("[{:6.1} s] {line}", t0.elapsed().as_secs_f64()),
            None => line.to_string(),
        };
        self.multi.suspend(|| eprintln!("{text}"));
    }
}

impl Drop for Bars {
    fn drop(&mut self) {
        for b in self.open().drain(..) {
            b.finish_and_clear();
        }
    }
}
