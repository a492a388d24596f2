//! bridgebounds: interval bounds of vehicle-induced bridge responses for load-test campaigns.
//!
//! A facade over the workspace's layers, so that the integration tests, the examples and the
//! binary name one crate: `model`, `dynamics`, `interval` come from `bridgebounds-physics`
//! (no files, no MCAP, no Rerun); `campaign`, `ingest`, `store`, `predict`, `check`,
//! `report`, `watch`, `testbench` from `bridgebounds-pipeline`; `export` from
//! `bridgebounds-viz` (the only crate that builds the Rerun SDK, behind the `viz` feature).
//! The binary in `main.rs` is a thin clap shell over these modules.

pub use bridgebounds_physics::{dynamics, input, interval, model, progress};
pub use bridgebounds_pipeline::{
    campaign, check, ingest, output, predict, report, store, testbench, watch,
};
#[cfg(feature = "viz")]
pub use bridgebounds_viz::export;
