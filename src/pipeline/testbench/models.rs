//! The bench's bridges and trucks: the *nominal* models written to the campaign (what the
//! predict stage will use) and the *truth* models the measurements are solved on.
//!
//! The truth model of a bridge is the nominal one discretised differently — `TRUTH_REFINE`
//! times the elements per girder and lumped instead of consistent mass — so that the
//! measurements carry a genuine (small) model error, as a real bridge does. The truth
//! parameter values are applied to the truth specs through
//! [`crate::interval::params::ParametricModel`], i.e. exactly the quantities the campaign's
//! `[[interval]]` entries name.

use super::BenchError;
use crate::interval::params::{ParamFile, ParamSpec, ParametricModel};
use crate::model::bridge::BridgeSpec;
use crate::model::fe::MassForm;
use crate::model::vehicle::VehicleSpec;
use std::path::Path;

/// Elements per girder of the truth model, as a multiple of the nominal model's.
pub const TRUTH_REFINE: usize = 2;

/// The bridges of the bench.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BridgeCase {
    /// One simple span of 21 m, six prestressed-concrete girders (the held-out kind).
    Span21G6,
    /// One simple span of 14 m, four composite steel girders.
    Span14SteelG4,
}

/// The trucks of the bench.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TruckCase {
    /// The Table 5 2-axle dump truck preset (`dump-truck-2-axle`).
    DumpTruck2Axle,
    /// A 3-axle single-unit truck (steer axle and a tandem), defined here.
    Truck3Axle,
}

/// One interval parameter of the campaign: manifest name, η, and a description.
pub struct IntervalDef {
    pub name: &'static str,
    pub eta: f64,
    pub description: &'static str,
}

impl BridgeCase {
    pub fn name(self) -> &'static str {
        match self {
            BridgeCase::Span21G6 => "span21-g6",
            BridgeCase::Span14SteelG4 => "span14-steel-g4",
        }
    }

    /// The nominal bridge model file (TOML text).
    pub fn nominal_toml(self) -> &'static str {
        match self {
            BridgeCase::Span21G6 => SPAN21_G6,
            BridgeCase::Span14SteelG4 => SPAN14_STEEL_G4,
        }
    }

    /// Lane used by every run: (name, centre y in m, width in m).
    pub fn lane(self) -> (&'static str, f64, f64) {
        match self {
            BridgeCase::Span21G6 => ("lane1", 3.6, 3.6),
            BridgeCase::Span14SteelG4 => ("lane1", 3.4, 3.6),
        }
    }
}

impl TruckCase {
    pub fn name(self) -> &'static str {
        match self {
            TruckCase::DumpTruck2Axle => "dump-truck-2-axle",
            TruckCase::Truck3Axle => "truck-3-axle",
        }
    }

    /// The vehicle model file (TOML text).
    pub fn toml(self) -> &'static str {
        match self {
            TruckCase::DumpTruck2Axle => {
                include_str!("../../../examples/vehicles/dump-truck-2-axle.toml")
            }
            TruckCase::Truck3Axle => TRUCK_3_AXLE,
        }
    }

    /// The interval parameters of Table 5, named for this truck's axles.
    pub fn intervals(self) -> Vec<IntervalDef> {
        let rear = match self {
            TruckCase::DumpTruck2Axle => "vehicle.rear.suspension.k",
            TruckCase::Truck3Axle => "vehicle.rear*.suspension.k",
        };
        vec![
            IntervalDef {
                name: "girder.E",
                eta: 0.147,
                description: "1.96 x COV 0.075 (Tabsh and Nowak 1991)",
            },
            IntervalDef {
                name: "vehicle.front.suspension.k",
                eta: 0.158,
                description: "steer suspension (Harwood et al. 2003)",
            },
            IntervalDef {
                name: rear,
                eta: 0.236,
                description: "rear suspension (Harwood et al. 2003)",
            },
            IntervalDef {
                name: "vehicle.*.tyre.k",
                eta: 0.137,
                description: "all tyres, moved together (Fancher et al. 1986)",
            },
        ]
    }
}

/// The nominal specs of a case, parsed.
pub fn nominal_specs(b: BridgeCase, t: TruckCase) -> Result<(BridgeSpec, VehicleSpec), BenchError> {
    let bspec: BridgeSpec = toml::from_str(b.nominal_toml())
        .map_err(|e| BenchError::Model(format!("bench bridge {}: {e}", b.name())))?;
    let vspec: VehicleSpec = toml::from_str(t.toml())
        .map_err(|e| BenchError::Model(format!("bench truck {}: {e}", t.name())))?;
    Ok((bspec, vspec))
}

/// The truth discretisation of a nominal bridge: finer mesh, lumped mass.
pub fn truth_bridge_spec(nominal: &BridgeSpec) -> BridgeSpec {
    let mut s = nominal.clone();
    s.elements_per_girder = nominal.elements_per_girder * TRUTH_REFINE;
    s.mass = MassForm::Lumped;
    s.name = format!(
        "{} (truth: x{TRUTH_REFINE} mesh, lumped mass)",
        nominal.name
    );
    s
}

fn glob(pattern: &str, name: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == name,
        Some((a, b)) => name.len() >= a.len() + b.len() && name.starts_with(a) && name.ends_with(b),
    }
}

/// The interval parameters resolved on the given specs (wildcards expanded to every
/// quantity they match, as the campaign manifest means them).
pub fn parametric(
    bspec: &BridgeSpec,
    vspec: &VehicleSpec,
    intervals: &[IntervalDef],
) -> Result<ParametricModel, BenchError> {
    let valid = ParametricModel::valid_names(bspec, vspec);
    let mut parameters = Vec::new();
    for iv in intervals {
        let targets: Vec<String> = valid.iter().filter(|n| glob(iv.name, n)).cloned().collect();
        if targets.is_empty() {
            return Err(BenchError::Model(format!(
                "interval parameter \"{}\" matches no quantity of the models",
                iv.name
            )));
        }
        parameters.push(ParamSpec {
            name: iv.name.to_string(),
            targets,
            label: None,
            midpoint: None,
            eta: Some(iv.eta),
            lower: None,
            upper: None,
        });
    }
    let file = ParamFile {
        eta: None,
        parameters,
    };
    ParametricModel::new(
        Path::new("bridge.toml"),
        Path::new("truck.toml"),
        bspec.clone(),
        vspec.clone(),
        &file,
    )
    .map_err(|e| BenchError::Model(format!("interval parameters: {e}")))
}

/// 21 m simple span, 6 girders (nominal model, as written to the campaign).
const SPAN21_G6: &str = r#"# SYNTHETIC bench bridge (src/testbench): one simple span of 21 m, six prestressed
# concrete girders (AASHTO Type III-like, composite with a 0.2 m slab), 2.0 m spacing.
# Nominal model: what `predict` uses. The measurements were solved on a differently
# discretised model (twice the elements per girder, lumped mass).
name = "bench-span21-g6"
description = "SYNTHETIC bench bridge: simple span 21 m, 6 PC girders at 2.0 m"
span_lengths = [21.0]
approach_length = 6.0
girders = 6
girder_spacing = 2.0
elements_per_girder = 16
deck_width = 11.0
mass = "consistent"

lanes = [
  { name = "lane1", center = 3.6 },
  { name = "lane2", center = 7.4 },
]

[girder]
E = 3.0e10
poisson = 0.2
A = 0.45
Iy = 0.12
Iz = 6.0e-3
J = 9.0e-3
mass_per_length = 1080.0
depth = 1.35
neutral_axis_height = 0.95

[deck]
thickness = 0.2
E = 2.8e10
poisson = 0.2
density = 2400.0

[diaphragm]
E = 2.8e10
poisson = 0.2
A = 0.15
Iy = 4.0e-3
Iz = 1.0e-3
J = 6.0e-3
mass_per_length = 360.0

[diaphragms]
stations = "ends-and-midspan"

[damping]
ratio = 0.02
"#;

/// 14 m simple span, 4 composite steel girders (nominal model).
const SPAN14_STEEL_G4: &str = r#"# SYNTHETIC bench bridge (src/testbench): one simple span of 14 m, four composite steel
# girders (W840-like with a 0.2 m slab), 2.6 m spacing.
# Nominal model: what `predict` uses. The measurements were solved on a differently
# discretised model (twice the elements per girder, lumped mass).
name = "bench-span14-steel-g4"
description = "SYNTHETIC bench bridge: simple span 14 m, 4 composite steel girders at 2.6 m"
span_lengths = [14.0]
approach_length = 6.0
girders = 4
girder_spacing = 2.6
elements_per_girder = 16
deck_width = 10.0
mass = "consistent"

lanes = [
  { name = "lane1", center = 3.4 },
  { name = "lane2", center = 6.6 },
]

[girder]
E = 2.0e11
poisson = 0.3
A = 0.032
Iy = 0.012
Iz = 3.0e-4
J = 2.0e-5
mass_per_length = 251.0
depth = 0.85
neutral_axis_height = 0.62

[deck]
thickness = 0.2
E = 2.8e10
poisson = 0.2
density = 2400.0

[diaphragm]
E = 2.0e11
poisson = 0.3
A = 0.006
Iy = 1.0e-4
Iz = 2.0e-5
J = 2.0e-6
mass_per_length = 47.0

[diaphragms]
stations = "ends-and-midspan"

[damping]
ratio = 0.02
"#;

/// A 3-axle single-unit truck (vehicle model file).
const TRUCK_3_AXLE: &str = r#"# SYNTHETIC bench truck (src/testbench): a 3-axle single-unit dump truck, steer axle and
# a tandem (rear1, rear2) under one body, 9 DOFs: body bounce/pitch/roll, each axle
# bounce/roll. Values per side (suspension) and per wheel (tyre; the rear "tyre" is a dual
# pair). Typical of a loaded 3-axle tipper of about 26 t; not from the paper.
name = "truck-3-axle"
description = "3-axle single-unit truck (steer + tandem), about 26 t, 9 DOF (bench)"

[[body]]
name = "body"
mass = 23200.0
pitch_inertia = 150000.0
roll_inertia = 28000.0
x = 3.9

[[axle]]
name = "front"
body = "body"
x = 0.0
mass = 700.0
roll_inertia = 340.0
track = 2.0
suspension = { k = 450000.0, c = 4000.0 }
tyre = { k = 1750000.0, c = 2000.0 }

[[axle]]
name = "rear1"
body = "body"
x = 4.6
mass = 1000.0
roll_inertia = 480.0
track = 1.85
suspension = { k = 1000000.0, c = 8000.0 }
tyre = { k = 3500000.0, c = 3000.0 }

[[axle]]
name = "rear2"
body = "body"
x = 5.95
mass = 1000.0
roll_inertia = 480.0
track = 1.85
suspension = { k = 1000000.0, c = 8000.0 }
tyre = { k = 3500000.0, c = 3000.0 }
"#;
