//! The paper's numerical example as a ready set-up: its bridge, 5-axle truck and 27 interval
//! parameters (`examples/paper/*.toml`, compiled in), the response of its Tables 2 and 3
//! (girder 4 at midspan), the right lane and its good-road profiles.
//!
//! `reproduce`, the benchmarks and the tests build the same crossings from here, so a table
//! and the benchmark that measures it cannot drift apart. It knows the interval method's types
//! and nothing of files, commands or output formats.

use super::params::{ParamFile, ParametricModel};
use super::{Analysis, IntervalError, Scenario};
use crate::dynamics::system::{ModalOptions, ResponseKind, ResponseLocation};
use crate::model::bridge::BridgeSpec;
use crate::model::road::{synthesize, Band, RoadProfile, RoughnessPsd};
use crate::model::vehicle::VehicleSpec;
use std::path::Path;

const BRIDGE: &str = include_str!("../../../examples/paper/bridge.toml");
const TRUCK: &str = include_str!("../../../examples/paper/truck.toml");
const PARAMETERS: &str = include_str!("../../../examples/paper/parameters.toml");

/// Names the files in messages (they are compiled in, not read).
const BRIDGE_FILE: &str = "examples/paper/bridge.toml";
const TRUCK_FILE: &str = "examples/paper/truck.toml";

/// The time step of the paper's crossings (s).
pub const DT: f64 = 1e-3;

/// Speeds of the full protocol of Tables 2 and 3 (m/s); the quick protocol uses 20 only.
pub const SPEEDS: [f64; 3] = [10.0, 20.0, 30.0];

/// Uncertainty levels η of Tables 2 and 3.
pub const ETAS: [f64; 4] = [0.01, 0.05, 0.10, 0.15];

fn parse<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T, IntervalError> {
    toml::from_str(text).map_err(|e| IntervalError::Input(format!("{file}: {e}")))
}

/// The response of Table 2 (deflection) or 3 (bending moment): girder 4 at midspan.
pub fn table_response(table: u8) -> (ResponseKind, ResponseLocation) {
    let kind = if table == 3 {
        ResponseKind::Moment
    } else {
        ResponseKind::Deflection
    };
    let loc = ResponseLocation {
        span: 1,
        girder: 4,
        x_fraction: 0.5,
    };
    (kind, loc)
}

/// The paper's model with every parameter at uncertainty level `eta`, set up for the response
/// of `table` (2: deflection, 3 and 4: as Table 2 or 3).
pub fn analysis(table: u8, eta: f64) -> Result<Analysis, IntervalError> {
    let bspec: BridgeSpec = parse(BRIDGE, BRIDGE_FILE)?;
    let vspec: VehicleSpec = parse(TRUCK, TRUCK_FILE)?;
    let mut file: ParamFile = parse(PARAMETERS, "examples/paper/parameters.toml")?;
    file.eta = Some(eta);
    let model = ParametricModel::new(
        Path::new(BRIDGE_FILE),
        Path::new(TRUCK_FILE),
        bspec,
        vspec,
        &file,
    )?;
    Analysis::new(model, vec![table_response(table)], ModalOptions::default())
}

/// The good-road profile of seed `seed` over the paper's approach and bridge (x from −70 m,
/// 110 m long, 2 cm spacing, tracks at ±0.9 m).
pub fn good_road(seed: u64) -> Result<RoadProfile, IntervalError> {
    let psd = RoughnessPsd::from_name("good").map_err(|e| IntervalError::Input(e.to_string()))?;
    synthesize(
        &psd,
        Band::default(),
        -70.0,
        110.0,
        0.02,
        &[-0.9, 0.9],
        seed,
    )
    .map_err(|e| IntervalError::Input(e.to_string()))
}

/// One crossing of the paper's set-up: the truck in the right lane at `speed` over the
/// good road of seed `seed`.
pub fn scenario(an: &Analysis, speed: f64, seed: u64) -> Result<Scenario, IntervalError> {
    let lane = an
        .base
        .bridge
        .lane("right")
        .ok_or_else(|| IntervalError::Input(format!("{BRIDGE_FILE} has no lane `right`")))?
        .center;
    Ok(Scenario {
        speed,
        lane_center: lane,
        dt: DT,
        road: good_road(seed)?,
        x_start: None,
        x_end: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_compiled_in_example_sets_up_the_27_parameters() {
        let an = analysis(2, 0.10).unwrap();
        assert_eq!(an.model.params.len(), 27);
        let sc = scenario(&an, 20.0, 1000).unwrap();
        assert_eq!(sc.dt, DT);
        assert!(sc.lane_center > 0.0);
    }
}
