//! Coupled vehicle–bridge interaction: Newmark-β stepping of the modal bridge coupled to the
//! rigid-body vehicle through moving tyre contacts, and recovery of responses.

pub mod physical;
pub mod physical_banded;
pub mod sensitivity;
pub mod system;
pub mod vbi;
