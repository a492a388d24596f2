//! Helpers shared by the integration tests of `bridgebounds`.
//!
//! Each test file that needs them declares `mod common;`. Not every test
//! uses every helper, so dead-code warnings are silenced for this module.
#![allow(dead_code)]

pub mod reference;
