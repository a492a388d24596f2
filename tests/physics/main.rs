//! The physics crate's integration tests, one binary: the engine against closed forms and an
//! independent reference solution, the Eq. 9 sensitivities, the reference's own self-check and
//! the numerics of the verdicts' fit. Builds without the pipeline or the Rerun SDK
//! (`cargo test --release -p bridgebounds-physics`).
//!
//! The test modules name the crate `bridgebounds`, as the facade's users do.

extern crate bridgebounds_physics as bridgebounds;

mod support {
    #![allow(dead_code)]
    include!("../support/common.rs");
}
#[allow(dead_code)]
#[path = "../support/reference.rs"]
mod reference;

mod engine_verification;
mod interval_sensitivity;
mod model_modes;
mod modes_capped;
mod reference_selfcheck;
mod verdict_numerics;
