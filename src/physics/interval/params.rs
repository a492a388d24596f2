//! Interval parameters: which model quantities are uncertain, their midpoints and radii
//! (Eq. 4–6), and how a parameter vector becomes a bridge and a vehicle.
//!
//! Names address the descriptions the models are built from:
//! - bridge sections: `girder.E`, `girder.Iy`, `girder.Iz`, `girder.J`, `girder.A`,
//!   `girder.mass` (also `exterior_girder.*`, `diaphragm.*`, `end_diaphragm.*`), and the deck
//!   plate `deck.E`, `deck.thickness`, `deck.density`. Properties that `[exterior_girder]` does
//!   not override follow `girder.*`.
//! - vehicle: `vehicle.<body or axle>.<property>` with `mass`, `pitch_inertia`,
//!   `roll_inertia`, `suspension.k|c|offset`, `tyre.k|c`; `*` in the name matches several
//!   bodies or axles (`vehicle.*.tyre.k` is every tyre, `vehicle.trailer-*.mass` the tridem).
//! A parameter may drive several quantities at once (`targets = [...]`), which then move in
//! proportion (Table 1's a2 is the modulus of the deck and of both diaphragms).

use crate::model::bridge::{
    describe_toml_error, Bridge, BridgeError, BridgeSpec, SectionSpec, GRAVITY,
};
use crate::model::vehicle::{Vehicle, VehicleError, VehicleSpec};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error("{file}: {message}")]
    File { file: PathBuf, message: String },
    #[error("parameter `{name}`: {message}")]
    Param { name: String, message: String },
    #[error(transparent)]
    Bridge(#[from] BridgeError),
    #[error(transparent)]
    Vehicle(#[from] VehicleError),
}

/// One entry of a parameter file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamSpec {
    /// A model quantity, or a label when `targets` is given.
    pub name: String,
    /// Several model quantities driven together.
    #[serde(default)]
    pub targets: Vec<String>,
    /// Short label for tables (e.g. "a1").
    #[serde(default)]
    pub label: Option<String>,
    /// Midpoint; defaults to the model's value.
    #[serde(default)]
    pub midpoint: Option<f64>,
    /// Uncertainty level η = Δa / a_c (Eq. 6); defaults to the file's `eta`.
    #[serde(default)]
    pub eta: Option<f64>,
    #[serde(default)]
    pub lower: Option<f64>,
    #[serde(default)]
    pub upper: Option<f64>,
}

/// A parameter file (TOML): `eta = 0.1` for all, and `[[parameter]]` entries.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamFile {
    #[serde(default)]
    pub eta: Option<f64>,
    #[serde(default, rename = "parameter")]
    pub parameters: Vec<ParamSpec>,
}

impl ParamFile {
    pub fn from_file(path: &Path) -> Result<ParamFile, ParamError> {
        let text = std::fs::read_to_string(path).map_err(|e| ParamError::File {
            file: path.to_path_buf(),
            message: format!("cannot read: {e}"),
        })?;
        toml::from_str(&text).map_err(|e| ParamError::File {
            file: path.to_path_buf(),
            message: describe_toml_error(&text, &e),
        })
    }
}

/// An interval parameter a_i = a_c + Δa·λ, λ ∈ [−1, 1].
#[derive(Clone, Debug)]
pub struct IntervalParam {
    pub name: String,
    pub label: String,
    pub targets: Vec<String>,
    /// The model value of each target at the nominal model.
    pub nominal: Vec<f64>,
    pub midpoint: f64,
    pub radius: f64,
}

impl IntervalParam {
    pub fn lower(&self) -> f64 {
        self.midpoint - self.radius
    }
    pub fn upper(&self) -> f64 {
        self.midpoint + self.radius
    }
    pub fn eta(&self) -> f64 {
        self.radius / self.midpoint.abs()
    }
    /// The value at λ.
    pub fn at(&self, lambda: f64) -> f64 {
        self.midpoint + self.radius * lambda
    }
}

/// The nominal models and the parameters that vary them.
#[derive(Clone, Debug)]
pub struct ParametricModel {
    pub bridge_spec: BridgeSpec,
    pub bridge_path: PathBuf,
    pub vehicle_spec: VehicleSpec,
    pub vehicle_path: PathBuf,
    pub params: Vec<IntervalParam>,
}

const SECTION_PROPS: &[&str] = &["E", "Iy", "Iz", "J", "A", "mass"];
const DECK_PROPS: &[&str] = &["E", "thickness", "density"];
const BODY_PROPS: &[&str] = &["mass", "pitch_inertia", "roll_inertia"];
const AXLE_PROPS: &[&str] = &[
    "mass",
    "roll_inertia",
    "suspension.k",
    "suspension.c",
    "suspension.offset",
    "tyre.k",
    "tyre.c",
];

fn section_mut<'a>(spec: &'a mut BridgeSpec, name: &str) -> Option<&'a mut SectionSpec> {
    match name {
        "girder" => spec.girder.as_mut(),
        "exterior_girder" => {
            if spec.exterior_girder.is_none() && spec.girder.is_some() {
                spec.exterior_girder = Some(SectionSpec::default());
            }
            spec.exterior_girder.as_mut()
        }
        "diaphragm" => spec.diaphragm.as_mut(),
        "end_diaphragm" => spec.end_diaphragm.as_mut(),
        _ => None,
    }
}

fn glob(pattern: &str, name: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == name,
        Some((a, b)) => name.len() >= a.len() + b.len() && name.starts_with(a) && name.ends_with(b),
    }
}

/// Reads (`set = None`) or writes a bridge quantity; None when it does not exist.
fn bridge_quantity(spec: &mut BridgeSpec, name: &str, set: Option<f64>) -> Option<f64> {
    let (sec, prop) = name.split_once('.')?;
    if sec == "deck" {
        let d = spec.deck.as_mut()?;
        let slot = match prop {
            "E" => &mut d.e,
            "thickness" => &mut d.thickness,
            "density" => &mut d.density,
            _ => return None,
        };
        if let Some(v) = set {
            *slot = v;
        }
        return Some(*slot);
    }
    if !SECTION_PROPS.contains(&prop) {
        return None;
    }
    // The effective value (exterior inherits from girder).
    let effective = |spec: &BridgeSpec| -> Option<f64> {
        let s = match sec {
            "girder" => spec.girder.clone()?,
            "exterior_girder" => match &spec.exterior_girder {
                Some(e) => spec.girder.clone()?.overlay(e),
                None => spec.girder.clone()?,
            },
            "diaphragm" => spec.diaphragm.clone()?,
            "end_diaphragm" => spec.end_diaphragm.clone()?,
            _ => return None,
        };
        match prop {
            "E" => s.e,
            "Iy" => s.iy,
            "Iz" => s.iz,
            "J" => s.j,
            "A" => s.a,
            "mass" => s
                .mass_per_length
                .or(s.weight_per_length.map(|w| w / GRAVITY)),
            _ => None,
        }
    };
    let current = effective(spec)?;
    if let Some(v) = set {
        let s = section_mut(spec, sec)?;
        match prop {
            "E" => s.e = Some(v),
            "Iy" => s.iy = Some(v),
            "Iz" => s.iz = Some(v),
            "J" => s.j = Some(v),
            "A" => s.a = Some(v),
            "mass" => {
                s.mass_per_length = Some(v);
                s.weight_per_length = None;
            }
            _ => return None,
        }
        return Some(v);
    }
    Some(current)
}

/// A change of the vehicle quantities a name matches.
#[derive(Clone, Copy)]
enum Change {
    Set(f64),
    Scale(f64),
}

impl Change {
    fn apply(self, slot: &mut f64) {
        match self {
            Change::Set(v) => *slot = v,
            Change::Scale(f) => *slot *= f,
        }
    }
}

/// Reads every vehicle quantity matching `name` (`change = None`), or changes each of them;
/// returns the values before the change.
fn vehicle_quantity(spec: &mut VehicleSpec, name: &str, change: Option<Change>) -> Vec<f64> {
    let Some(rest) = name.strip_prefix("vehicle.") else {
        return vec![];
    };
    let Some((who, prop)) = rest.split_once('.') else {
        return vec![];
    };
    let mut out = Vec::new();
    for b in spec.bodies.iter_mut().filter(|b| glob(who, &b.name)) {
        let slot = match prop {
            "mass" => &mut b.mass,
            "pitch_inertia" => &mut b.pitch_inertia,
            "roll_inertia" => &mut b.roll_inertia,
            _ => continue,
        };
        out.push(*slot);
        if let Some(c) = change {
            c.apply(slot);
        }
    }
    for a in spec.axles.iter_mut().filter(|a| glob(who, &a.name)) {
        let slot = match (prop, a.suspension.as_mut()) {
            ("mass", _) => &mut a.mass,
            ("roll_inertia", _) => &mut a.roll_inertia,
            ("tyre.k", _) => &mut a.tyre.k,
            ("tyre.c", _) => &mut a.tyre.c,
            ("suspension.k", Some(s)) => &mut s.k,
            ("suspension.c", Some(s)) => &mut s.c,
            ("suspension.offset", Some(s)) => &mut s.offset,
            _ => continue,
        };
        out.push(*slot);
        if let Some(c) = change {
            c.apply(slot);
        }
    }
    out
}

impl ParametricModel {
    /// All quantity names that parameters may address for these models.
    pub fn valid_names(bridge: &BridgeSpec, vehicle: &VehicleSpec) -> Vec<String> {
        let mut names = Vec::new();
        let mut b = bridge.clone();
        for sec in ["girder", "exterior_girder", "diaphragm", "end_diaphragm"] {
            for p in SECTION_PROPS {
                let n = format!("{sec}.{p}");
                if bridge_quantity(&mut b, &n, None).is_some() {
                    names.push(n);
                }
            }
        }
        if bridge.deck.is_some() {
            names.extend(DECK_PROPS.iter().map(|p| format!("deck.{p}")));
        }
        for body in &vehicle.bodies {
            names.extend(
                BODY_PROPS
                    .iter()
                    .map(|p| format!("vehicle.{}.{p}", body.name)),
            );
        }
        for a in &vehicle.axles {
            for p in AXLE_PROPS {
                if p.starts_with("suspension") && a.suspension.is_none() {
                    continue;
                }
                names.push(format!("vehicle.{}.{p}", a.name));
            }
        }
        names
    }

    /// Reads a quantity of the nominal models (the first match of a pattern).
    fn nominal_value(bridge: &BridgeSpec, vehicle: &VehicleSpec, name: &str) -> Option<f64> {
        let mut b = bridge.clone();
        if let Some(v) = bridge_quantity(&mut b, name, None) {
            return Some(v);
        }
        let mut v = vehicle.clone();
        vehicle_quantity(&mut v, name, None).first().copied()
    }

    /// Resolves a parameter file against the models.
    pub fn new(
        bridge_path: &Path,
        vehicle_path: &Path,
        bridge_spec: BridgeSpec,
        vehicle_spec: VehicleSpec,
        file: &ParamFile,
    ) -> Result<ParametricModel, ParamError> {
        if bridge_spec.explicit.is_some() {
            return Err(ParamError::Param {
                name: "(bridge)".into(),
                message: "interval parameters act on the sections of a generated grillage; explicit FE models are not supported".into(),
            });
        }
        let valid = Self::valid_names(&bridge_spec, &vehicle_spec);
        let mut params = Vec::new();
        for (idx, p) in file.parameters.iter().enumerate() {
            let targets = if p.targets.is_empty() {
                vec![p.name.clone()]
            } else {
                p.targets.clone()
            };
            let nominal = Self::nominal_values(&bridge_spec, &vehicle_spec, &targets, &valid)?;
            let (mid, radius) = interval_of(p, file.eta, nominal[0])?;
            params.push(IntervalParam {
                name: p.name.clone(),
                label: p.label.clone().unwrap_or_else(|| format!("p{}", idx + 1)),
                targets,
                nominal,
                midpoint: mid,
                radius,
            });
        }
        let model = ParametricModel {
            bridge_spec,
            bridge_path: bridge_path.to_path_buf(),
            vehicle_spec,
            vehicle_path: vehicle_path.to_path_buf(),
            params,
        };
        model.check_single_parameter_ends()?;
        Ok(model)
    }

    /// The nominal model's value of every target; an unknown name lists the valid ones.
    fn nominal_values(
        bridge: &BridgeSpec,
        vehicle: &VehicleSpec,
        targets: &[String],
        valid: &[String],
    ) -> Result<Vec<f64>, ParamError> {
        targets
            .iter()
            .map(|t| {
                Self::nominal_value(bridge, vehicle, t).ok_or_else(|| ParamError::Param {
                    name: t.clone(),
                    message: format!(
                        "no such model quantity; the valid names are: {}",
                        valid.join(", ")
                    ),
                })
            })
            .collect()
    }

    /// The box must give valid models at the two ends of each single parameter.
    fn check_single_parameter_ends(&self) -> Result<(), ParamError> {
        for i in 0..self.params.len() {
            for lam in [-1.0, 1.0] {
                let mut v = self.midpoint();
                v[i] = self.params[i].at(lam);
                self.build(&v).map_err(|e| ParamError::Param {
                    name: self.params[i].name.clone(),
                    message: format!("the model is invalid at the interval end {}: {e}", v[i]),
                })?;
            }
        }
        Ok(())
    }

    pub fn midpoint(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.midpoint).collect()
    }

    pub fn at_lambda(&self, lambda: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(lambda)
            .map(|(p, l)| p.at(*l))
            .collect()
    }

    /// The specs at parameter values `a`. Every quantity a parameter drives moves in
    /// proportion to its nominal value, a / a_nominal: a single quantity takes the value a
    /// itself, and a pattern such as `vehicle.*.tyre.k` keeps the ratio of the front and rear
    /// tyres. A quantity whose nominal value is zero takes the value a.
    pub fn specs(&self, a: &[f64]) -> (BridgeSpec, VehicleSpec) {
        let mut b = self.bridge_spec.clone();
        let mut v = self.vehicle_spec.clone();
        for (p, &ai) in self.params.iter().zip(a) {
            let first = p.nominal[0];
            for (t, &nom) in p.targets.iter().zip(&p.nominal) {
                let (value, change) = if first == 0.0 {
                    (ai, Change::Set(ai))
                } else {
                    (nom * ai / first, Change::Scale(ai / first))
                };
                if bridge_quantity(&mut b, t, Some(value)).is_none() {
                    vehicle_quantity(&mut v, t, Some(change));
                }
            }
        }
        (b, v)
    }

    /// Bridge and vehicle at parameter values `a`.
    pub fn build(&self, a: &[f64]) -> Result<(Bridge, Vehicle), ParamError> {
        let (b, v) = self.specs(a);
        let bridge = Bridge::from_spec(b, &self.bridge_path)?;
        let vehicle = Vehicle::from_spec(v, &self.vehicle_path)?;
        Ok((bridge, vehicle))
    }

    /// True when parameter i acts on the bridge (else on the vehicle).
    pub fn is_bridge_param(&self, i: usize) -> bool {
        !self.params[i].targets[0].starts_with("vehicle.")
    }
}

/// Midpoint and radius of one parameter: explicit bounds, or a midpoint (the model's value by
/// default) with an uncertainty level η (the parameter's or the file's, Eq. 6).
fn interval_of(
    p: &ParamSpec,
    file_eta: Option<f64>,
    nominal: f64,
) -> Result<(f64, f64), ParamError> {
    let bad = |m: String| ParamError::Param {
        name: p.name.clone(),
        message: m,
    };
    let eta = p.eta.or(file_eta);
    let (mid, radius) = match (p.lower, p.upper, eta) {
        (Some(lo), Some(hi), None) => {
            if !(lo.is_finite() && hi.is_finite()) || lo > hi {
                return Err(bad(format!(
                    "bounds must satisfy lower <= upper, found [{lo}, {hi}]"
                )));
            }
            if p.midpoint.is_some() {
                return Err(bad(
                    "give either lower/upper or midpoint with eta, not both".into(),
                ));
            }
            ((lo + hi) / 2.0, (hi - lo) / 2.0)
        }
        (None, None, Some(eta)) => {
            if !(0.0..1.0).contains(&eta) {
                return Err(bad(format!(
                    "the uncertainty level eta must lie in [0, 1), found {eta}"
                )));
            }
            let mid = p.midpoint.unwrap_or(nominal);
            if mid == 0.0 && eta > 0.0 {
                return Err(bad("a midpoint of zero cannot carry a relative uncertainty level eta; give lower and upper".into()));
            }
            (mid, eta * mid.abs())
        }
        (Some(_), Some(_), Some(_)) => {
            return Err(bad("give either lower/upper or eta, not both".into()));
        }
        _ => {
            return Err(bad(
                "expected either `eta` (here or file-wide) or both `lower` and `upper`".into(),
            ));
        }
    };
    if !mid.is_finite() {
        return Err(bad(format!("midpoint must be finite, found {mid}")));
    }
    Ok((mid, radius))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wildcard_keeps_the_ratio_of_the_quantities_it_matches() {
        let b: BridgeSpec =
            toml::from_str(include_str!("../../../examples/paper/bridge.toml")).unwrap();
        let v: VehicleSpec = toml::from_str(include_str!(
            "../../../examples/vehicles/dump-truck-2-axle.toml"
        ))
        .unwrap();
        let file: ParamFile = toml::from_str("[[parameter]]\nname = \"vehicle.*.tyre.k\"\neta = 0.137\n[[parameter]]\nname = \"girder.E\"\neta = 0.147\n").unwrap();
        let m =
            ParametricModel::new(Path::new("b.toml"), Path::new("v.toml"), b, v, &file).unwrap();
        assert_eq!(m.params[0].midpoint, 1972900.0);
        let mut a = m.midpoint();
        a[0] *= 1.1;
        a[1] = 3.0e10;
        let (bs, vs) = m.specs(&a);
        assert!((vs.axles[0].tyre.k - 1972900.0 * 1.1).abs() < 1e-6);
        assert!((vs.axles[1].tyre.k - 4735000.0 * 1.1).abs() < 1e-6);
        assert_eq!(bs.girder.unwrap().e, Some(3.0e10));
    }
}
