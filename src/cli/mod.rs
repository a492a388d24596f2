//! One file per sub-command group. Each exposes clap argument types and a `run` function
//! returning the process exit code; errors bubble up as `anyhow::Error` (exit code 2).

pub mod model;
