//! One file per sub-command group. Each exposes clap argument types and a `run` function
//! returning the process exit code; errors bubble up as `anyhow::Error` (exit code 2).

pub mod args;
pub mod bounds;
pub mod campaign;
pub mod csv_out;
#[cfg(feature = "viz")]
pub mod export;
pub mod guard;
pub mod init;
pub mod model;
pub mod pipeline;
pub mod profile;
pub mod progress;
pub mod reproduce;
pub mod road;
pub mod simulate;
pub mod watch;

use anyhow::Result;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` under the output rule of [`bridgebounds::output`]: a temporary
/// file beside it, fsynced and renamed into place; never over one of `inputs` or a
/// non-regular file; over an existing file only with `force`.
pub fn write_output(path: &Path, bytes: &[u8], inputs: &[PathBuf], force: bool) -> Result<()> {
    bridgebounds::output::write_file(path, bytes, inputs, force)?;
    Ok(())
}

/// Checks every output a command will write before it starts work (so a long computation is
/// not thrown away at the end because an output exists), and that no two of them are one
/// file (one would silently replace the other).
pub fn precheck(outputs: &[PathBuf], inputs: &[PathBuf], force: bool) -> Result<()> {
    for o in outputs {
        bridgebounds::output::check_output(o, inputs, force)?;
    }
    for (i, a) in outputs.iter().enumerate() {
        if let Some(b) = outputs[..i]
            .iter()
            .find(|b| bridgebounds::output::same_destination(a, b))
        {
            anyhow::bail!(
                "outputs {} and {} are the same file: give each output a path of its own",
                b.display(),
                a.display()
            );
        }
    }
    Ok(())
}

/// Writes `text` to standard output. A closed standard output (EPIPE: the reader, e.g.
/// `head`, has all it wanted) is not an error here: the command goes on writing its files,
/// and its exit code stays the verdict's, so that `check … | head` cannot turn a FAIL into
/// a 0 (exit code of a pass).
pub fn print_out(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}
