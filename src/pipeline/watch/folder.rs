//! Which files of a folder changed, and since when each is as it is now.
//!
//! File-system notifications (the `notify` crate: inotify on Linux) wake the watch as soon
//! as something is written; polling is the fallback where the folder cannot be watched
//! (no inotify, too many watches) and the only source when asked (`--poll MS`, for file
//! systems without events: network shares, some FUSE and container mounts). Either way a
//! file's state is its size and modification time as [`Folder::look`] sees them, so a file
//! is "settled" by the same rule whatever woke the watch. This module knows files and
//! times only: nothing of manifests, formats or runs.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant, SystemTime};

/// Poll interval when notifications are not available and none was asked for.
pub const DEFAULT_POLL: Duration = Duration::from_millis(500);

/// What is known of a file: its size and modification time and when they were first seen
/// and last seen to change.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Seen {
    pub len: u64,
    pub modified: Option<SystemTime>,
    /// When the file was first seen.
    pub first: Instant,
    /// When its size or modification time last changed (or it was first seen).
    pub changed: Instant,
}

impl Seen {
    /// True when the file has not changed for `settle`.
    pub fn settled(&self, settle: Duration) -> bool {
        self.settled_at(Instant::now(), settle)
    }

    /// True when, at `now`, the file has not changed for `settle` (the clock given, so the
    /// rule can be checked without waiting).
    pub fn settled_at(&self, now: Instant, settle: Duration) -> bool {
        now.saturating_duration_since(self.changed) >= settle
    }
}

/// A watched folder.
pub struct Folder {
    rx: Option<Receiver<()>>,
    /// Kept alive for the notifications.
    _watcher: Option<notify::RecommendedWatcher>,
    poll: Duration,
    files: HashMap<PathBuf, Seen>,
    /// How the folder is watched, for the start-up line.
    pub mode: String,
}

impl Folder {
    /// Watches `dir` (recursively) with notifications, or polls every `poll` when given or
    /// when notifications cannot be set up.
    pub fn new(dir: &Path, poll: Option<Duration>) -> Folder {
        if let Some(p) = poll {
            return Folder::polling(p, format!("polling every {} ms", p.as_millis()));
        }
        match notifications(dir) {
            Ok((watcher, rx)) => Folder {
                rx: Some(rx),
                _watcher: Some(watcher),
                poll: DEFAULT_POLL,
                files: HashMap::new(),
                mode: "file-system notifications".into(),
            },
            Err(e) => Folder::polling(
                DEFAULT_POLL,
                format!(
                    "polling every {} ms (no file-system notifications: {e})",
                    DEFAULT_POLL.as_millis()
                ),
            ),
        }
    }

    fn polling(poll: Duration, mode: String) -> Folder {
        Folder {
            rx: None,
            _watcher: None,
            poll,
            files: HashMap::new(),
            mode,
        }
    }

    /// Waits until something in the folder changes (a notification) or `max` passes; when
    /// polling, for the poll interval (at most `max`).
    pub fn wait(&self, max: Duration) {
        match &self.rx {
            Some(rx) => {
                match rx.recv_timeout(max) {
                    Ok(()) | Err(RecvTimeoutError::Timeout) => {}
                    // The watcher thread ended: behave as polling.
                    Err(RecvTimeoutError::Disconnected) => std::thread::sleep(max),
                }
                // One wake-up for a burst of events.
                while rx.try_recv().is_ok() {}
            }
            None => std::thread::sleep(self.poll.min(max)),
        }
    }

    /// Looks at `path` now: `None` when it is not a regular file (yet).
    pub fn look(&mut self, path: &Path) -> Option<Seen> {
        self.look_at(path, Instant::now())
    }

    /// Looks at `path`, taking `now` as the time of the look (the times of [`Seen`]).
    pub fn look_at(&mut self, path: &Path, now: Instant) -> Option<Seen> {
        let meta = std::fs::metadata(path).ok().filter(|m| m.is_file())?;
        let (len, modified) = (meta.len(), meta.modified().ok());
        let e = self.files.entry(path.to_path_buf()).or_insert(Seen {
            len,
            modified,
            first: now,
            changed: now,
        });
        if e.len != len || e.modified != modified {
            e.len = len;
            e.modified = modified;
            e.changed = now;
        }
        Some(*e)
    }
}

/// A recursive notification watch of `dir` whose events wake [`Folder::wait`].
fn notifications(dir: &Path) -> Result<(notify::RecommendedWatcher, Receiver<()>), notify::Error> {
    use notify::Watcher;
    let (tx, rx) = std::sync::mpsc::channel();
    let mut w = notify::recommended_watcher(move |res: notify::Result<notify::Event>| {
        if res.is_ok() {
            let _ = tx.send(());
        }
    })?;
    w.watch(dir, notify::RecursiveMode::Recursive)?;
    Ok((w, rx))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The settle rule on a clock given to the looks: no waiting, no timing in the test.
    #[test]
    fn a_file_settles_when_it_stops_changing() {
        let dir = std::env::temp_dir().join(format!("bb-folder-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.csv");
        let mut f = Folder::new(&dir, Some(Duration::from_millis(10)));
        let t0 = Instant::now();
        let at = |s: u64| t0 + Duration::from_secs(s);
        let settle = Duration::from_secs(5);
        assert!(f.look_at(&p, at(0)).is_none(), "not there yet");
        std::fs::write(&p, b"1\n").unwrap();
        let s0 = f.look_at(&p, at(1)).unwrap();
        assert_eq!((s0.first, s0.changed, s0.len), (at(1), at(1), 2));
        std::fs::write(&p, b"1\n2\n").unwrap();
        let s1 = f.look_at(&p, at(2)).unwrap();
        assert_eq!(
            (s1.first, s1.changed, s1.len),
            (at(1), at(2), 4),
            "grew: changed now"
        );
        assert!(!s1.settled_at(at(6), settle), "4 s after its change");
        let s2 = f.look_at(&p, at(9)).unwrap();
        assert_eq!(s2.changed, at(2), "an unchanged file keeps its time");
        assert!(s2.settled_at(at(7), settle) && s2.settled_at(at(9), settle));
        assert!(
            !s2.settled_at(at(1), settle),
            "a clock before the change: not settled"
        );
        std::fs::write(&p, b"3\n").unwrap();
        let s3 = f.look_at(&p, at(20)).unwrap();
        assert_eq!((s3.changed, s3.len), (at(20), 2), "shrank: changed now");
        assert!(!s3.settled_at(at(24), settle) && s3.settled_at(at(25), settle));
        std::fs::remove_file(&p).unwrap();
        assert!(f.look_at(&p, at(30)).is_none(), "gone");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
