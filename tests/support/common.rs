// Helpers every integration-test binary shares (included into each binary's `support` module
// by its main.rs): the workspace root, the fixture campaign, temporary directories (unique
// names, removed on drop, so the tests of one binary can run in parallel threads), copies
// and edits of files, snapshots for before/after comparisons.
// (Not the `tempfile` crate: it turns on rustix's `fs` feature, and that alone made the test
// build compile a second copy of a large part of the Rerun SDK's tree.)
// Nothing here runs the binary or calls the library: those parts live in `command.rs` and
// `library.rs`, which only the binaries that can use them include.

use std::path::{Path, PathBuf};

/// The workspace root (the directory holding `recordings/` and `tests/`), whichever member
/// crate the test binary belongs to.
pub fn root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.ancestors()
        .find(|d| d.join("recordings").is_dir() && d.join("tests/support").is_dir())
        .unwrap_or(here)
        .to_path_buf()
}

/// The fixture campaign shipped in tests/fixtures/campaign.
pub fn fixture_dir() -> PathBuf {
    root().join("tests/fixtures/campaign")
}

/// The paper's bridge model, examples/paper/bridge.toml.
pub fn paper_bridge() -> PathBuf {
    root().join("examples/paper/bridge.toml")
}

/// A temporary directory removed on drop; `.0` (or `path()`, or deref) is its path. The name
/// holds the process id and a counter, so it is unique among the parallel tests of a binary.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> TempDir {
        static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let p = std::env::temp_dir().join(format!(
            "bridgebounds-test-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).expect("create temp dir");
        TempDir(p)
    }

    pub fn path(&self) -> &Path {
        &self.0
    }

    pub fn join(&self, p: impl AsRef<Path>) -> PathBuf {
        self.0.join(p)
    }

    /// Names of the entries of the directory (not recursive), sorted.
    pub fn entries(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

/// A fresh temporary directory for one test (removed when the value is dropped).
pub fn tmpdir(tag: &str) -> TempDir {
    TempDir::new(tag)
}

/// Copies the directory tree `from` to `to` (created if missing).
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).unwrap();
        }
    }
}

/// Copies the fixture campaign into `dir/campaign` and returns that path.
pub fn copy_fixture(dir: &TempDir) -> PathBuf {
    let dst = dir.join("campaign");
    copy_dir(&fixture_dir(), &dst);
    dst
}

/// Replaces `from` by `to` in a file, asserting that `from` occurs.
pub fn edit(path: &Path, from: &str, to: &str) {
    let s = std::fs::read_to_string(path).unwrap();
    assert!(
        s.contains(from),
        "{} does not contain {from:?}",
        path.display()
    );
    std::fs::write(path, s.replacen(from, to, 1)).unwrap();
}

/// Every file under `dir`, with its bytes, for before/after comparisons.
pub fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            v.extend(snapshot(&e.path()));
        } else {
            v.push((e.path(), std::fs::read(e.path()).unwrap()));
        }
    }
    v.sort();
    v
}
