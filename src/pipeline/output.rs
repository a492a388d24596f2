//! The one output rule of every command: how bridgebounds writes a file or a directory.
//!
//! * **Refused always**: an output that is the same file as one of the command's inputs
//!   (compared by device and inode, so `./x`, `../d/x` and hard links are caught, not by
//!   string), and an output path that exists but is not a regular file (a directory, a
//!   device node such as `/dev/null`, a FIFO, a socket, a symbolic link): renaming over it
//!   would replace the node itself.
//! * **Refused without `force`**: an existing regular file.
//! * **Atomic**: the bytes go to a temporary file `.NAME.tmp-PID-K` in the output's own
//!   directory (so the rename cannot cross file systems), are fsynced, and the file is renamed
//!   into place; the directory is fsynced after. A crash or `kill -9` leaves the old output
//!   or the new one, never a half-written file (at worst a stale hidden temporary file).
//! * **Stale temporaries**: a writer killed with SIGKILL cannot clean up; the next writer of
//!   the same output removes the temporaries whose process no longer exists.
//! * **Clean on signals**: every temporary file or directory is registered while it exists;
//!   [`install_signal_cleanup`] (called first thing by the binary) removes them on SIGINT,
//!   SIGTERM or SIGHUP before the process exits with 128 + the signal number, and an
//!   [`AtomicFile`] dropped before [`AtomicFile::commit`] removes its own.
//! * **Directories** ([`AtomicDir`], used by `run`): the outputs are written into a fresh
//!   hidden directory beside the destination, which is then swapped into place in one step
//!   (`renameat2(RENAME_EXCHANGE)` on Linux) so a killed run leaves the old outputs or the
//!   new ones. Replacing a directory needs `force` and is refused when the old directory
//!   holds files other than the ones the command writes, or contains an input.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// Why an output cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error(
        "refusing to write {output}: it is the input file {input}; choose another output path"
    )]
    SameAsInput { output: String, input: String },
    #[error("refusing to write {path}: it exists and is {what}, not a regular file")]
    NotRegular { path: String, what: &'static str },
    #[error("refusing to write the directory {path}: it exists and is {what}, not a directory")]
    NotDirectory { path: String, what: &'static str },
    #[error("{path} exists; pass --force to overwrite it")]
    Exists { path: String },
    #[error("cannot write {path}: the directory {dir} does not exist")]
    NoDirectory { path: String, dir: String },
    #[error("refusing to replace the directory {path}: {why}")]
    DirNotReplaceable { path: String, why: String },
    #[error("{path}: {action}: {source}")]
    Io {
        path: String,
        action: &'static str,
        #[source]
        source: std::io::Error,
    },
}

fn io_err(path: &Path, action: &'static str) -> impl FnOnce(std::io::Error) -> OutputError {
    let path = path.display().to_string();
    move |source| OutputError::Io {
        path,
        action,
        source,
    }
}

/// What kind of node a path is, for messages (`None`: a regular file).
fn non_regular_kind(ft: &std::fs::FileType) -> Option<&'static str> {
    if ft.is_file() {
        return None;
    }
    if ft.is_dir() {
        return Some("a directory");
    }
    if ft.is_symlink() {
        return Some("a symbolic link");
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_char_device() || ft.is_block_device() {
            return Some("a device");
        }
        if ft.is_fifo() {
            return Some("a FIFO");
        }
        if ft.is_socket() {
            return Some("a socket");
        }
    }
    Some("not a regular file")
}

/// True when `a` and `b` name the same file (device and inode on Unix, canonical paths
/// elsewhere). Paths that do not exist are never the same file.
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return ma.dev() == mb.dev() && ma.ino() == mb.ino();
        }
        false
    }
    #[cfg(not(unix))]
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// True when the outputs `a` and `b` are one destination: the same file ([`same_file`]),
/// or, for paths not created yet, the same name in directories that resolve to one (`./x`,
/// `d/../x`, a symlinked directory).
pub fn same_destination(a: &Path, b: &Path) -> bool {
    let resolved = |p: &Path| {
        let dir = parent_dir(p);
        (
            dir.canonicalize().unwrap_or(dir),
            p.file_name().map(|n| n.to_owned()),
        )
    };
    same_file(a, b) || resolved(a) == resolved(b)
}

/// The directory an output goes into (`.` for a bare file name).
pub fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Applies the output rule (see the module docs) to `dest` without writing anything.
pub fn check_output(dest: &Path, inputs: &[PathBuf], force: bool) -> Result<(), OutputError> {
    let shown = dest.display().to_string();
    for i in inputs {
        if same_file(dest, i) {
            return Err(OutputError::SameAsInput {
                output: shown,
                input: i.display().to_string(),
            });
        }
    }
    match std::fs::symlink_metadata(dest) {
        Ok(m) => {
            if let Some(what) = non_regular_kind(&m.file_type()) {
                return Err(OutputError::NotRegular { path: shown, what });
            }
            if !force {
                return Err(OutputError::Exists { path: shown });
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let dir = parent_dir(dest);
            if !dir.is_dir() {
                return Err(OutputError::NoDirectory {
                    path: shown,
                    dir: dir.display().to_string(),
                });
            }
        }
        Err(e) => return Err(io_err(dest, "inspect output")(e)),
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Registry of temporary outputs, for the signal handler.

static NEXT_ID: AtomicU64 = AtomicU64::new(1);
static TEMPS: Mutex<Vec<(u64, PathBuf, bool)>> = Mutex::new(Vec::new());

fn register(path: &Path, is_dir: bool) -> u64 {
    let id = NEXT_ID.fetch_add(1, Ordering::Relaxed);
    if let Ok(mut t) = TEMPS.lock() {
        t.push((id, path.to_path_buf(), is_dir));
    }
    id
}

fn unregister(id: u64) {
    if let Ok(mut t) = TEMPS.lock() {
        t.retain(|(i, _, _)| *i != id);
    }
}

/// Removes every registered temporary file and directory (the signal handler calls this;
/// `main` calls it on the way out too).
pub fn remove_registered_temps() {
    let items = match TEMPS.lock() {
        Ok(mut t) => std::mem::take(&mut *t),
        Err(_) => return,
    };
    remove_temps(items);
}

fn remove_temps(items: Vec<(u64, PathBuf, bool)>) {
    for (_, p, is_dir) in items {
        if is_dir {
            remove_dir_racing(&p);
        } else {
            let _ = std::fs::remove_file(&p);
        }
    }
}

/// Removes a scratch directory that other threads may still be writing into (the signal
/// handler runs while ingest's workers spill samples): `remove_dir_all` fails when a file
/// is created between its listing and the final `rmdir`, so it is tried again, a bounded
/// number of times, until the directory is gone.
fn remove_dir_racing(p: &Path) {
    for _ in 0..200 {
        match std::fs::remove_dir_all(p) {
            Ok(()) => return,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return,
            Err(_) => std::thread::sleep(std::time::Duration::from_millis(1)),
        }
    }
}

static STOP_ON_SIGNAL: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static STOP_REQUESTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Makes the first SIGINT, SIGTERM or SIGHUP a request to stop ([`stop_requested`] turns
/// true) instead of the end of the process, for a command that runs until stopped (`watch`)
/// and finishes its outputs before it exits. A second signal ends the process as usual
/// (temporary outputs removed).
pub fn stop_on_signal() {
    STOP_ON_SIGNAL.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// True once a stop was requested by a signal (after [`stop_on_signal`]) or by
/// [`request_stop`].
pub fn stop_requested() -> bool {
    STOP_REQUESTED.load(std::sync::atomic::Ordering::SeqCst)
}

/// Requests a stop as a signal would (for tests and embedding programs).
pub fn request_stop() {
    STOP_REQUESTED.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Blocks SIGINT, SIGTERM and SIGHUP in the calling thread (and so in every thread it
/// starts later) and starts one thread that waits for them, removes the registered
/// temporary outputs and exits with 128 + the signal. Call it first in `main`, before any
/// other thread exists. Child processes start with the default signal mask (the standard
/// library resets it). Does nothing off Unix.
pub fn install_signal_cleanup() {
    #[cfg(unix)]
    unsafe {
        // SAFETY: plain libc calls on a local, zero-initialised signal set.
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut set, s);
        }
        if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
            return;
        }
        let spawned = std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || loop {
                let mut sig: libc::c_int = 0;
                // SAFETY: `set` is a valid signal set owned by this closure.
                if libc::sigwait(&set, &mut sig) == 0 {
                    // A command that asked to stop gracefully gets the first signal as a
                    // request (see `stop_on_signal`); a second one ends the process.
                    if STOP_ON_SIGNAL.load(std::sync::atomic::Ordering::SeqCst)
                        && !STOP_REQUESTED.swap(true, std::sync::atomic::Ordering::SeqCst)
                    {
                        continue;
                    }
                    // The registry stays locked until the process is gone: no temporary
                    // can be created (they are registered first) or given up meanwhile, and
                    // a writer whose temporary was just removed blocks in its clean-up
                    // instead of ending the process with an I/O error of its own.
                    let held = TEMPS.lock();
                    if let Ok(mut t) = held {
                        remove_temps(std::mem::take(&mut *t));
                        std::mem::forget(t);
                    }
                    std::process::exit(128 + sig);
                }
            });
        if spawned.is_err() {
            libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
        }
    }
}

// ---------------------------------------------------------------------------------------
// Files.

fn temp_prefix(dest: &Path) -> String {
    let name = dest
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let name: String = name.chars().take(180).collect();
    format!(".{name}.tmp-")
}

fn temp_name(dir: &Path, dest: &Path, k: u32) -> PathBuf {
    dir.join(format!("{}{}-{k}", temp_prefix(dest), std::process::id()))
}

/// True unless the process `pid` is known to be gone.
fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        // SAFETY: signal 0 only checks that the process exists.
        let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Removes the temporary files or directories that a killed earlier writer of `dest`
/// (`kill -9`, a power cut) left beside it: those whose process no longer exists.
pub fn remove_stale_temps(dest: &Path) {
    let prefix = temp_prefix(dest);
    let Ok(entries) = std::fs::read_dir(parent_dir(dest)) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = name.strip_prefix(&prefix) else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        if pid == std::process::id() || process_alive(pid) {
            continue;
        }
        let p = e.path();
        let _ = match e.file_type() {
            Ok(t) if t.is_dir() => std::fs::remove_dir_all(&p),
            _ => std::fs::remove_file(&p),
        };
    }
}

/// An output file being written: a registered temporary file beside `dest`, renamed into
/// place by [`commit`](Self::commit) and removed if dropped before.
pub struct AtomicFile {
    dest: PathBuf,
    tmp: PathBuf,
    inputs: Vec<PathBuf>,
    file: Option<File>,
    id: u64,
}

impl AtomicFile {
    /// Checks the output rule for `dest` and creates its temporary file.
    pub fn create(dest: &Path, inputs: &[PathBuf], force: bool) -> Result<AtomicFile, OutputError> {
        check_output(dest, inputs, force)?;
        remove_stale_temps(dest);
        let dir = parent_dir(dest);
        let mut k = 0u32;
        loop {
            let tmp = temp_name(&dir, dest, k);
            // Registered before it exists: a signal between the two cannot leave it behind.
            let id = register(&tmp, false);
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&tmp)
            {
                Ok(f) => {
                    return Ok(AtomicFile {
                        dest: dest.to_path_buf(),
                        tmp,
                        inputs: inputs.to_vec(),
                        file: Some(f),
                        id,
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && k < 1000 => {
                    unregister(id);
                    k += 1
                }
                Err(e) => {
                    unregister(id);
                    return Err(io_err(dest, "create a temporary file beside the output")(e));
                }
            }
        }
    }

    /// The open temporary file.
    pub fn file(&mut self) -> &mut File {
        self.file.as_mut().expect("file open until commit")
    }

    /// The temporary file's path (for libraries that open the file by name themselves).
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// The destination.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Flushes and fsyncs the temporary file, checks the destination once more (it may have
    /// appeared or changed meanwhile) and renames the file into place.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let mut f = match self.file.take() {
            Some(f) => f,
            None => File::open(&self.tmp).map_err(io_err(&self.dest, "reopen the output"))?,
        };
        f.flush().map_err(io_err(&self.dest, "write"))?;
        // The file may have been written through another handle (by name): sync its inode.
        let synced = File::open(&self.tmp).and_then(|g| g.sync_all());
        synced.map_err(io_err(&self.dest, "sync"))?;
        drop(f);
        check_output(&self.dest, &self.inputs, true)?;
        std::fs::rename(&self.tmp, &self.dest)
            .map_err(io_err(&self.dest, "move the output into place"))?;
        unregister(self.id);
        if let Ok(d) = File::open(parent_dir(&self.dest)) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // Removing an already renamed temporary file fails harmlessly.
        let _ = std::fs::remove_file(&self.tmp);
        unregister(self.id);
    }
}

/// Writes `bytes` to `dest` under the output rule.
pub fn write_file(
    dest: &Path,
    bytes: &[u8],
    inputs: &[PathBuf],
    force: bool,
) -> Result<(), OutputError> {
    let mut f = AtomicFile::create(dest, inputs, force)?;
    f.file().write_all(bytes).map_err(io_err(dest, "write"))?;
    f.commit()
}

/// A registered scratch directory beside an output (`.NAME.tmp-PID-K`), for the temporary
/// files a command needs while it writes that output (ingest's spilled samples). It is
/// removed with its contents when dropped, on SIGINT/SIGTERM/SIGHUP (registered like every
/// temporary output) and, after a `kill -9`, by the next writer of the same output.
pub struct ScratchDir {
    path: PathBuf,
    id: u64,
}

impl ScratchDir {
    /// Creates the scratch directory in the directory of `dest` (which must exist), after
    /// removing the temporaries that killed earlier writers of `dest` left.
    pub fn beside(dest: &Path) -> Result<ScratchDir, OutputError> {
        remove_stale_temps(dest);
        let dir = parent_dir(dest);
        let mut k = 0u32;
        loop {
            let tmp = temp_name(&dir, dest, k);
            // Registered before it exists: a signal between the two cannot leave it behind.
            let id = register(&tmp, true);
            match std::fs::create_dir(&tmp) {
                Ok(()) => return Ok(ScratchDir { path: tmp, id }),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && k < 1000 => {
                    unregister(id);
                    k += 1
                }
                Err(e) => {
                    unregister(id);
                    return Err(io_err(dest, "create a scratch directory beside the output")(e));
                }
            }
        }
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
        unregister(self.id);
    }
}

// ---------------------------------------------------------------------------------------
// Directories.

/// An output directory being written: a fresh registered directory beside `dest`, swapped
/// into place by [`commit`](Self::commit) and removed if dropped before.
pub struct AtomicDir {
    dest: PathBuf,
    tmp: PathBuf,
    id: u64,
    done: bool,
}

impl AtomicDir {
    /// Checks that `dest` may be written and creates the fresh directory. An existing `dest`
    /// needs `force`, must be a real directory, must hold only files named in `owned` (what
    /// the command writes) and must not contain any of `inputs`.
    pub fn create(
        dest: &Path,
        inputs: &[PathBuf],
        owned: &[&str],
        force: bool,
    ) -> Result<AtomicDir, OutputError> {
        let shown = dest.display().to_string();
        if let Ok(m) = std::fs::symlink_metadata(dest) {
            if !m.is_dir() {
                let what = if m.file_type().is_symlink() {
                    "a symbolic link"
                } else {
                    non_regular_kind(&m.file_type()).unwrap_or("a file")
                };
                return Err(OutputError::NotDirectory { path: shown, what });
            }
            check_holds_no_input(dest, inputs)?;
            if !force {
                return Err(OutputError::Exists { path: shown });
            }
            check_only_owned(dest, owned)?;
        } else if !parent_dir(dest).is_dir() {
            std::fs::create_dir_all(parent_dir(dest))
                .map_err(io_err(dest, "create the parent directory"))?;
        }
        remove_stale_temps(dest);
        let dir = parent_dir(dest);
        let mut k = 0u32;
        loop {
            let tmp = temp_name(&dir, dest, k);
            let id = register(&tmp, true);
            match std::fs::create_dir(&tmp) {
                Ok(()) => {
                    return Ok(AtomicDir {
                        dest: dest.to_path_buf(),
                        tmp,
                        id,
                        done: false,
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && k < 1000 => {
                    unregister(id);
                    k += 1
                }
                Err(e) => {
                    unregister(id);
                    return Err(io_err(dest, "create a temporary directory")(e));
                }
            }
        }
    }

    /// Where to write the outputs now.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Puts the new directory in place of `dest` in one step; the old one is removed.
    pub fn commit(mut self) -> Result<(), OutputError> {
        if let Ok(d) = File::open(&self.tmp) {
            let _ = d.sync_all();
        }
        if self.dest.exists() {
            exchange(&self.tmp, &self.dest)
                .map_err(io_err(&self.dest, "swap the new outputs into place"))?;
            // self.tmp now holds the old outputs; Drop removes them.
        } else {
            std::fs::rename(&self.tmp, &self.dest)
                .map_err(io_err(&self.dest, "move the outputs into place"))?;
            self.done = true;
        }
        if let Ok(d) = File::open(parent_dir(&self.dest)) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

impl Drop for AtomicDir {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
        unregister(self.id);
    }
}

fn check_holds_no_input(dest: &Path, inputs: &[PathBuf]) -> Result<(), OutputError> {
    let canon = dest.canonicalize().map_err(io_err(dest, "resolve"))?;
    for i in inputs {
        if let Ok(ci) = i.canonicalize() {
            if ci.starts_with(&canon) {
                return Err(OutputError::DirNotReplaceable {
                    path: dest.display().to_string(),
                    why: format!(
                        "it contains the input {}; choose another output directory",
                        i.display()
                    ),
                });
            }
        }
    }
    Ok(())
}

fn check_only_owned(dest: &Path, owned: &[&str]) -> Result<(), OutputError> {
    let refuse = |why: String| OutputError::DirNotReplaceable {
        path: dest.display().to_string(),
        why,
    };
    let entries = std::fs::read_dir(dest).map_err(io_err(dest, "list"))?;
    for e in entries {
        let e = e.map_err(io_err(dest, "list"))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let ft = e.file_type().map_err(io_err(dest, "list"))?;
        if !ft.is_file() || !owned.contains(&name.as_str()) {
            return Err(refuse(format!(
                "it holds `{name}`, which this command did not write (it writes only {}); remove it or choose another --out",
                owned.join(", ")
            )));
        }
    }
    Ok(())
}

/// Swaps two directory entries atomically (Linux `renameat2(RENAME_EXCHANGE)`); elsewhere,
/// or where the file system does not support it, moves `b` aside and `a` into place.
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::ffi::OsStrExt;
        let ca = std::ffi::CString::new(a.as_os_str().as_bytes())?;
        let cb = std::ffi::CString::new(b.as_os_str().as_bytes())?;
        // SAFETY: two valid NUL-terminated paths relative to the current directory.
        let r = unsafe {
            libc::renameat2(
                libc::AT_FDCWD,
                ca.as_ptr(),
                libc::AT_FDCWD,
                cb.as_ptr(),
                libc::RENAME_EXCHANGE,
            )
        };
        if r == 0 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        if !matches!(e.raw_os_error(), Some(libc::EINVAL) | Some(libc::ENOSYS)) {
            return Err(e);
        }
    }
    let aside = temp_name(&parent_dir(b), &PathBuf::from("old"), 0);
    std::fs::rename(b, &aside)?;
    std::fs::rename(a, b)?;
    std::fs::rename(&aside, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("bb-output-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_directory_output_that_is_a_file_says_so() {
        let d = tmpdir("not-dir");
        let f = d.join("in.mcap");
        std::fs::write(&f, b"x").unwrap();
        let Err(e) = AtomicDir::create(&f, &[], &[], true) else {
            panic!("a file was taken for an output directory");
        };
        assert!(matches!(e, OutputError::NotDirectory { .. }), "{e}");
        assert!(e.to_string().contains("is a file, not a directory"), "{e}");
        assert_eq!(std::fs::read(&f).unwrap(), b"x");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn scratch_dir_is_hidden_beside_the_output_registered_and_removed_on_drop() {
        let d = tmpdir("scratch");
        let dest = d.join("campaign.mcap");
        let s = ScratchDir::beside(&dest).unwrap();
        let p = s.path().to_path_buf();
        assert_eq!(p.parent(), Some(d.as_path()));
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            name.starts_with(&format!(".campaign.mcap.tmp-{}-", std::process::id())),
            "{name}: the stale-temporary sweep of the output must recognise it"
        );
        assert!(TEMPS
            .lock()
            .unwrap()
            .iter()
            .any(|(_, t, dir)| t == &p && *dir));
        std::fs::write(p.join("spill"), b"samples").unwrap();
        let second = ScratchDir::beside(&dest).unwrap();
        assert_ne!(second.path(), p.as_path(), "a second one gets its own name");
        drop(s);
        assert!(!p.exists(), "removed with its contents");
        assert!(!TEMPS.lock().unwrap().iter().any(|(_, t, _)| t == &p));
        drop(second);
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn rule_refuses_inputs_nodes_and_existing_files() {
        let d = tmpdir("rule");
        let input = d.join("in.txt");
        std::fs::write(&input, b"input").unwrap();
        let other_name = d.join("sub/../in.txt");
        std::fs::create_dir_all(d.join("sub")).unwrap();
        let e = write_file(&other_name, b"x", &[input.clone()], true).unwrap_err();
        assert!(matches!(e, OutputError::SameAsInput { .. }), "{e}");
        assert_eq!(std::fs::read(&input).unwrap(), b"input");
        let e = write_file(&d.join("sub"), b"x", &[], true).unwrap_err();
        assert!(matches!(e, OutputError::NotRegular { .. }), "{e}");
        #[cfg(unix)]
        {
            let e = check_output(Path::new("/dev/null"), &[], true).unwrap_err();
            assert!(e.to_string().contains("a device"), "{e}");
        }
        let out = d.join("out.txt");
        write_file(&out, b"1", &[], false).unwrap();
        let e = write_file(&out, b"2", &[], false).unwrap_err();
        assert!(e.to_string().contains("--force"), "{e}");
        write_file(&out, b"2", &[], true).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"2");
        let e = write_file(&d.join("nodir/x"), b"2", &[], true).unwrap_err();
        assert!(matches!(e, OutputError::NoDirectory { .. }), "{e}");
        let left: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert!(
            left.iter().all(|n| !n.to_string_lossy().contains(".tmp-")),
            "{left:?}"
        );
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn dropped_file_leaves_nothing() {
        let d = tmpdir("drop");
        let f = AtomicFile::create(&d.join("x"), &[], false).unwrap();
        let tmp = f.temp_path().to_path_buf();
        assert!(tmp.exists());
        drop(f);
        assert!(!tmp.exists() && !d.join("x").exists());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn directory_is_swapped_and_foreign_files_protect_it() {
        let d = tmpdir("dir");
        let out = d.join("out");
        let a = AtomicDir::create(&out, &[], &["a.txt"], false).unwrap();
        std::fs::write(a.path().join("a.txt"), b"old").unwrap();
        a.commit().unwrap();
        assert!(AtomicDir::create(&out, &[], &["a.txt"], false).is_err());
        let b = AtomicDir::create(&out, &[], &["a.txt"], true).unwrap();
        std::fs::write(b.path().join("a.txt"), b"new").unwrap();
        b.commit().unwrap();
        assert_eq!(std::fs::read(out.join("a.txt")).unwrap(), b"new");
        std::fs::write(out.join("mine.txt"), b"keep").unwrap();
        let e = AtomicDir::create(&out, &[], &["a.txt"], true)
            .err()
            .unwrap();
        assert!(e.to_string().contains("mine.txt"), "{e}");
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
