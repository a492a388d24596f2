//! bridgebounds-pipeline: the campaign pipeline of bridgebounds.
//!
//! `campaign` (manifest, units, deck positions) → `ingest` (logger formats) → `store` (the MCAP
//! layout and its typed records) → `predict` (bounds for every channel, through the physics
//! crate) → `check` (alignment, falsification, calibration, verdicts) → `report` (HTML, figures).
//! `watch` runs the same stages on site as files arrive; `testbench` makes independent
//! campaigns from a model path that is not predict's.
//!
//! It must not know about Rerun (the viz crate reads what this crate writes). The physics
//! modules are re-exported so that `crate::model` and friends name the same things here as in
//! the physics crate.

pub use bridgebounds_physics::{dynamics, input, interval, model, progress};

pub mod campaign;
pub mod check;
pub mod ingest;
pub mod output;
pub mod predict;
pub mod report;
pub mod store;
/// The independent test bench: synthetic campaigns from a model path that is not predict's.
pub mod testbench;
/// On site: judge each run as soon as its files are complete (`bridgebounds watch`).
pub mod watch;
