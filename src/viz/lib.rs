//! bridgebounds-viz: the Rerun replay of a checked campaign (`bridgebounds export`, the live
//! stream of `watch`). The only crate of the workspace that builds the Rerun SDK.
//!
//! It reads what the pipeline wrote and the check's report it is given; it computes no verdict
//! and no bound of its own. The pipeline's and the physics' modules are re-exported privately
//! so that `crate::store` and friends name the same things here as there.

pub(crate) use bridgebounds_pipeline::{campaign, check, model, output, predict, store};

pub mod export;
