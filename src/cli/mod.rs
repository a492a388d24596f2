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
/// not thrown away at the end because an output exists).
pub fn precheck(outputs: &[PathBuf], inputs: &[PathBuf], force: bool) -> Result<()> {
    for o in outputs {
        bridgebounds::output::check_output(o, inputs, force)?;
    }
    Ok(())
}
