//! The pipeline crate's integration tests, one binary: ingest of the fixture campaign, the
//! store's round trip, streaming and windows, the refinement of the bounds on the independent
//! bench, and a short seeded fuzz run of every parser. Builds without the Rerun SDK
//! (`cargo test --release -p bridgebounds-pipeline`); the tests that run the binary are in
//! tests/cli.
//!
//! The test modules name the crate `bridgebounds`, as the facade's users do.

extern crate bridgebounds_pipeline as bridgebounds;

mod support {
    #![allow(dead_code)]
    include!("../support/common.rs");
    include!("../support/library.rs");
}
#[path = "../support/fuzz/mod.rs"]
mod fuzz;

mod fuzz_parsers;
mod ingest_fixture;
mod ingest_streaming;
mod ingest_streaming_formats;
mod refine_bounds;
mod store_roundtrip;
mod store_streaming;
mod store_windows;
