//! Physical models: the bridge (grillage generator, 3D frame elements, assembly, modes,
//! statics), the vehicle (rigid bodies, suspensions, tyres, presets) and the road profile.
//!
//! Nothing here knows about files other than the TOML descriptions it parses, nor about
//! time stepping: `dynamics` owns that.

pub mod banded;
pub mod bridge;
pub mod fe;
pub mod modes;
pub mod opensees;
pub mod road;
pub mod vehicle;
