//! bridgebounds-physics: the physics layer of bridgebounds.
//!
//! `model` describes the bridge, the vehicle and the road and builds their finite-element and
//! rigid-body matrices; `dynamics` solves the coupled vehicle–bridge interaction (Newmark) and
//! its sensitivities; `interval` is the paper's interval analysis method (parameters, Eq. 9
//! sensitivities, bounds, subintervals, the refinement with full solves, Monte Carlo, the
//! global PSO and the fit the verdicts use); `progress` is the one trait through which every
//! layer reports how far a long computation is.
//!
//! It must not know about campaigns, logger files, MCAP or Rerun. The only files it reads are
//! the model descriptions it parses (bridge, vehicle and parameter TOML, an explicit FE model),
//! through `input`'s bounded reader.

pub mod dynamics;
pub mod input;
pub mod interval;
pub mod model;
pub mod progress;
