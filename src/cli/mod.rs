//! One file per sub-command group. Each exposes clap argument types and a `run` function
//! returning the process exit code; errors bubble up as `anyhow::Error` (exit code 2).

pub mod bounds;
pub mod campaign;
#[cfg(feature = "viz")]
pub mod export;
pub mod model;
pub mod pipeline;
pub mod reproduce;
pub mod road;
pub mod simulate;

use anyhow::{Context, Result};
use std::path::Path;

/// Writes `bytes` to a temporary file beside `path` and renames it into place, so a crash
/// never leaves a half-written output and an existing file is replaced in one step.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().context("output path has no file name")?;
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| {
        let _ = std::fs::remove_file(&tmp);
        format!("cannot move the output into place at {}", path.display())
    })?;
    Ok(())
}
