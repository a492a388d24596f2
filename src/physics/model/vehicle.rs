//! Vehicle models: 3D rigid-body spring–damper trucks described in TOML, and moving constant
//! forces.
//!
//! A rigid vehicle has bodies (bounce, pitch, roll), axles hung from a body by suspensions
//! (axle bounce and roll), tyres that touch the road, and optionally an articulation (fifth
//! wheel) that ties a trailer's bounce to its tractor. The module produces the vehicle's mass,
//! damping and stiffness matrices over its independent DOFs (tyres to rigid ground included),
//! the gravity force, the tyre contact points with their selection vectors, and the static
//! equilibrium. It knows nothing about bridges, roads or time stepping.
//!
//! Conventions: the vehicle travels in +x; longitudinal positions `x` are measured backwards
//! from the front axle (m); lateral positions `y` are from the vehicle centre line, positive to
//! the driver's left (the +y of the bridge); z is up, displacements are measured from the
//! unstretched springs, pitch is positive nose-up and roll positive lifting the +y side.

use crate::model::bridge::{describe_toml_error, GRAVITY};
use nalgebra::{DMatrix, DVector};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum VehicleError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: PathBuf,
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: PathBuf, message: String },
    #[error("{file}: field `{field}`: {message}")]
    Field {
        file: PathBuf,
        field: String,
        message: String,
    },
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    pub name: String,
    /// kg
    pub mass: f64,
    /// kg·m²; 0 or absent: no pitch DOF.
    #[serde(default)]
    pub pitch_inertia: f64,
    /// kg·m²; 0 or absent: no roll DOF.
    #[serde(default)]
    pub roll_inertia: f64,
    /// Centre of gravity behind the front axle (m).
    pub x: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringSpec {
    /// N/m
    pub k: f64,
    /// N·s/m
    #[serde(default)]
    pub c: f64,
    /// Suspensions only: lateral inset of the spring line from the tyre line (m).
    #[serde(default)]
    pub offset: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxleSpec {
    pub name: String,
    /// The body the axle hangs from.
    pub body: String,
    /// Behind the front axle (m).
    pub x: f64,
    /// Unsprung mass (kg); needed when the axle has a suspension.
    #[serde(default)]
    pub mass: f64,
    #[serde(default)]
    pub roll_inertia: f64,
    /// Distance between the left and right tyre lines (m); 0 with `wheels = 1`.
    #[serde(default)]
    pub track: f64,
    /// 2: a wheel each side at ±track/2; 1: one wheel on the centre line.
    #[serde(default = "two")]
    pub wheels: u8,
    /// Per side. Absent: the wheel is attached directly to the body (a sprung mass on its tyre).
    pub suspension: Option<SpringSpec>,
    /// Per wheel.
    pub tyre: SpringSpec,
}

fn two() -> u8 {
    2
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArticulationSpec {
    pub front: String,
    pub rear: String,
    /// Behind the front axle (m).
    pub x: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSpec {
    /// Behind the front of the load group (m).
    #[serde(default)]
    pub x: f64,
    #[serde(default)]
    pub y: f64,
    /// Downward force (N).
    pub magnitude: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    pub name: String,
    #[serde(default)]
    pub description: Option<String>,
    #[serde(default, rename = "body")]
    pub bodies: Vec<BodySpec>,
    #[serde(default, rename = "axle")]
    pub axles: Vec<AxleSpec>,
    pub articulation: Option<ArticulationSpec>,
    /// Moving constant forces instead of a rigid-body vehicle.
    #[serde(default, rename = "force")]
    pub forces: Vec<ForceSpec>,
}

/// A tyre's contact with the road.
#[derive(Clone, Debug)]
pub struct Contact {
    pub axle: usize,
    /// Behind the front axle (m).
    pub x: f64,
    /// From the vehicle centre line, + left (m).
    pub y: f64,
    pub k: f64,
    pub c: f64,
    /// Vertical displacement of the wheel point = Lᵀ u (independent DOFs).
    pub selection: DVector<f64>,
    /// Static wheel load (N, downward) on a flat rigid road.
    pub static_load: f64,
}

/// An assembled vehicle.
#[derive(Clone, Debug)]
pub struct Vehicle {
    pub name: String,
    pub spec: VehicleSpec,
    pub dof_names: Vec<String>,
    pub mass: DMatrix<f64>,
    /// Suspension and tyre damping (tyres to rigid ground).
    pub damping: DMatrix<f64>,
    /// Suspension and tyre stiffness (tyres to rigid ground).
    pub stiffness: DMatrix<f64>,
    pub gravity: DVector<f64>,
    pub contacts: Vec<Contact>,
    /// Static equilibrium on a flat rigid road.
    pub static_displacement: DVector<f64>,
    /// True for moving constant forces (no DOFs; contact loads fixed).
    pub is_force: bool,
}

/// Names of the presets shipped in `examples/vehicles/`.
pub const PRESETS: &[(&str, &str)] = &[
    (
        "paper-5-axle",
        include_str!("../../../examples/vehicles/paper-5-axle.toml"),
    ),
    (
        "dump-truck-2-axle",
        include_str!("../../../examples/vehicles/dump-truck-2-axle.toml"),
    ),
    (
        "quarter-car",
        include_str!("../../../examples/vehicles/quarter-car.toml"),
    ),
    (
        "sprung-mass",
        include_str!("../../../examples/vehicles/sprung-mass.toml"),
    ),
    (
        "moving-force",
        include_str!("../../../examples/vehicles/moving-force.toml"),
    ),
];

impl Vehicle {
    /// A preset name (see [`PRESETS`]) or a path to a vehicle TOML file.
    pub fn load(name_or_path: &str) -> Result<Vehicle, VehicleError> {
        if let Some((name, text)) = PRESETS.iter().find(|(n, _)| *n == name_or_path) {
            return Vehicle::from_toml(text, Path::new(&format!("<preset {name}>")));
        }
        let path = Path::new(name_or_path);
        let text = crate::input::read_text(path).map_err(|source| VehicleError::Io {
            file: path.to_path_buf(),
            source,
        })?;
        Vehicle::from_toml(&text, path)
    }

    pub fn from_toml(text: &str, path: &Path) -> Result<Vehicle, VehicleError> {
        let spec: VehicleSpec = toml::from_str(text).map_err(|e| VehicleError::Parse {
            file: path.to_path_buf(),
            message: describe_toml_error(text, &e),
        })?;
        Vehicle::from_spec(spec, path)
    }

    pub fn total_weight(&self) -> f64 {
        self.contacts.iter().map(|c| c.static_load).sum()
    }

    pub fn n_dof(&self) -> usize {
        self.dof_names.len()
    }

    /// Distance from the front axle to the rearmost contact (m).
    pub fn length(&self) -> f64 {
        self.contacts.iter().map(|c| c.x).fold(0.0, f64::max)
    }

    /// Half of the widest wheel spacing (m).
    pub fn half_width(&self) -> f64 {
        self.contacts.iter().map(|c| c.y.abs()).fold(0.0, f64::max)
    }

    /// Natural frequencies (Hz) of the vehicle on rigid ground, ascending.
    pub fn frequencies_hz(&self) -> Vec<f64> {
        if self.n_dof() == 0 {
            return vec![];
        }
        match crate::model::modes::dense_generalized(&self.stiffness, &self.mass) {
            Some((vals, _)) => vals
                .iter()
                .map(|l| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
                .collect(),
            None => vec![],
        }
    }

    /// Builds the vehicle of `spec` (`path` names the file in errors): its DOFs, the mass,
    /// stiffness and damping matrices in the independent coordinates, the tyre contacts and
    /// the static equilibrium on a flat rigid road.
    pub fn from_spec(spec: VehicleSpec, path: &Path) -> Result<Vehicle, VehicleError> {
        let v = SpecCheck { path };
        if !spec.forces.is_empty() {
            return moving_forces(spec, &v);
        }
        if spec.bodies.is_empty() {
            return Err(v.field(
                "body".into(),
                "expected at least one [[body]] (or [[force]] entries for moving forces)".into(),
            ));
        }
        if spec.axles.is_empty() {
            return Err(v.field("axle".into(), "expected at least one [[axle]]".into()));
        }
        let mut dofs = Dofs::default();
        dofs.add_bodies(&spec, &v)?;
        dofs.add_axles(&spec, &v)?;
        let (t, dof_names) = dofs.independent(&spec, &v)?;
        let full = dofs.assemble(&spec);
        reduce(spec, &v, &t, dof_names, (dofs, full))
    }
}

/// Field checks of one vehicle file, naming the file in errors.
struct SpecCheck<'a> {
    path: &'a Path,
}

impl SpecCheck<'_> {
    fn field(&self, field: String, message: String) -> VehicleError {
        VehicleError::Field {
            file: self.path.to_path_buf(),
            field,
            message,
        }
    }

    /// A finite non-negative number (positive when `strictly`).
    fn number(&self, field: String, v: f64, strictly: bool) -> Result<(), VehicleError> {
        if !v.is_finite() || v < 0.0 || (strictly && v == 0.0) {
            Err(self.field(
                field,
                format!(
                    "expected a {} number, found {v}",
                    if strictly { "positive" } else { "non-negative" }
                ),
            ))
        } else {
            Ok(())
        }
    }

    /// The index of the body named `name`.
    fn body(&self, spec: &VehicleSpec, name: &str, field: String) -> Result<usize, VehicleError> {
        spec.bodies
            .iter()
            .position(|b| b.name == name)
            .ok_or_else(|| {
                self.field(
                    field,
                    format!(
                        "unknown body `{name}`; the bodies are: {}",
                        spec.bodies
                            .iter()
                            .map(|b| b.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })
    }
}

/// A vehicle of moving constant forces: no DOFs, fixed contact loads.
fn moving_forces(spec: VehicleSpec, v: &SpecCheck) -> Result<Vehicle, VehicleError> {
    if !spec.bodies.is_empty() || !spec.axles.is_empty() {
        return Err(v.field(
            "force".into(),
            "a vehicle is either moving forces or bodies and axles, not both".into(),
        ));
    }
    let mut contacts = Vec::new();
    for (i, f) in spec.forces.iter().enumerate() {
        v.number(format!("force[{i}].magnitude"), f.magnitude, true)?;
        v.number(format!("force[{i}].x"), f.x, false)?;
        if !f.y.is_finite() {
            return Err(v.field(format!("force[{i}].y"), "expected a number".into()));
        }
        contacts.push(Contact {
            axle: i,
            x: f.x,
            y: f.y,
            k: 0.0,
            c: 0.0,
            selection: DVector::zeros(0),
            static_load: f.magnitude,
        });
    }
    Ok(Vehicle {
        name: spec.name.clone(),
        spec,
        dof_names: vec![],
        mass: DMatrix::zeros(0, 0),
        damping: DMatrix::zeros(0, 0),
        stiffness: DMatrix::zeros(0, 0),
        gravity: DVector::zeros(0),
        contacts,
        static_displacement: DVector::zeros(0),
        is_force: true,
    })
}

/// The DOFs of one rigid body: bounce, and pitch and roll where it has the inertia.
struct BodyDofs {
    z: usize,
    pitch: Option<usize>,
    roll: Option<usize>,
    x: f64,
}

/// The DOFs of one axle: none for an axle fixed to its body, bounce (and roll with two
/// wheels) for a suspended one.
struct AxleDofs {
    body: usize,
    z: Option<usize>,
    roll: Option<usize>,
}

/// The full (dependent) coordinates of a vehicle: names, diagonal masses, and where each
/// body's and axle's DOFs are.
#[derive(Default)]
struct Dofs {
    names: Vec<String>,
    mass: Vec<f64>,
    bodies: Vec<BodyDofs>,
    axles: Vec<AxleDofs>,
}

/// Stiffness, damping and the tyre contacts (axle, x, y, k, c, contact row) in the full
/// coordinates.
struct FullSprings {
    k: DMatrix<f64>,
    c: DMatrix<f64>,
    contacts: Vec<(usize, f64, f64, f64, f64, DVector<f64>)>,
}

impl Dofs {
    fn push(&mut self, name: String, mass: f64) -> usize {
        self.names.push(name);
        self.mass.push(mass);
        self.names.len() - 1
    }

    fn add_bodies(&mut self, spec: &VehicleSpec, v: &SpecCheck) -> Result<(), VehicleError> {
        for (i, b) in spec.bodies.iter().enumerate() {
            v.number(format!("body[{i}].mass"), b.mass, true)?;
            v.number(format!("body[{i}].pitch_inertia"), b.pitch_inertia, false)?;
            v.number(format!("body[{i}].roll_inertia"), b.roll_inertia, false)?;
            if !b.x.is_finite() {
                return Err(v.field(format!("body[{i}].x"), "expected a number".into()));
            }
            if spec.bodies[..i].iter().any(|o| o.name == b.name) {
                return Err(v.field(
                    format!("body[{i}].name"),
                    format!("duplicate body `{}`", b.name),
                ));
            }
            let z = self.push(format!("{}.bounce", b.name), b.mass);
            let pitch = (b.pitch_inertia > 0.0)
                .then(|| self.push(format!("{}.pitch", b.name), b.pitch_inertia));
            let roll = (b.roll_inertia > 0.0)
                .then(|| self.push(format!("{}.roll", b.name), b.roll_inertia));
            self.bodies.push(BodyDofs {
                z,
                pitch,
                roll,
                x: b.x,
            });
        }
        Ok(())
    }

    fn add_axles(&mut self, spec: &VehicleSpec, v: &SpecCheck) -> Result<(), VehicleError> {
        for (i, a) in spec.axles.iter().enumerate() {
            let body = v.body(spec, &a.body, format!("axle[{i}].body"))?;
            if !a.x.is_finite() || a.x < 0.0 {
                return Err(v.field(
                    format!("axle[{i}].x"),
                    format!(
                        "expected a distance behind the front axle (>= 0 m), found {}",
                        a.x
                    ),
                ));
            }
            if a.wheels != 1 && a.wheels != 2 {
                return Err(v.field(
                    format!("axle[{i}].wheels"),
                    format!("expected 1 or 2, found {}", a.wheels),
                ));
            }
            if a.wheels == 2 {
                v.number(format!("axle[{i}].track"), a.track, true)?;
            }
            v.number(format!("axle[{i}].tyre.k"), a.tyre.k, true)?;
            v.number(format!("axle[{i}].tyre.c"), a.tyre.c, false)?;
            let (mut z, mut roll) = (None, None);
            if let Some(s) = &a.suspension {
                v.number(format!("axle[{i}].suspension.k"), s.k, true)?;
                v.number(format!("axle[{i}].suspension.c"), s.c, false)?;
                v.number(format!("axle[{i}].mass"), a.mass, true)?;
                if a.wheels == 2 {
                    if !(s.offset >= 0.0 && s.offset < a.track / 2.0) {
                        return Err(v.field(
                            format!("axle[{i}].suspension.offset"),
                            format!(
                                "expected an inset in [0, track/2 = {}) m, found {}",
                                a.track / 2.0,
                                s.offset
                            ),
                        ));
                    }
                    v.number(format!("axle[{i}].roll_inertia"), a.roll_inertia, true)?;
                }
                z = Some(self.push(format!("{}.bounce", a.name), a.mass));
                if a.wheels == 2 {
                    roll = Some(self.push(format!("{}.roll", a.name), a.roll_inertia));
                }
            } else if a.mass > 0.0 {
                return Err(v.field(
                    format!("axle[{i}].mass"),
                    "an axle without [suspension] is part of its body and has no mass of its own; add the mass to the body or give a suspension".into(),
                ));
            }
            self.axles.push(AxleDofs { body, z, roll });
        }
        Ok(())
    }

    /// The row of a point (x, y) of body `b`: w = z + (x_cg − x)·θ + y·φ.
    fn body_point(&self, b: usize, x: f64, y: f64) -> DVector<f64> {
        let mut r = DVector::zeros(self.names.len());
        let bd = &self.bodies[b];
        r[bd.z] = 1.0;
        if let Some(p) = bd.pitch {
            r[p] = bd.x - x;
        }
        if let Some(q) = bd.roll {
            r[q] = y;
        }
        r
    }

    /// The map T from the independent coordinates to the full ones (an articulation makes
    /// the rear body's bounce dependent) and the independent DOFs' names.
    fn independent(
        &self,
        spec: &VehicleSpec,
        v: &SpecCheck,
    ) -> Result<(DMatrix<f64>, Vec<String>), VehicleError> {
        let nf = self.names.len();
        let mut t = DMatrix::<f64>::identity(nf, nf);
        let mut dependent: Option<usize> = None;
        if let Some(art) = &spec.articulation {
            let f = v.body(spec, &art.front, "articulation.front".into())?;
            let r = v.body(spec, &art.rear, "articulation.rear".into())?;
            if f == r {
                return Err(v.field(
                    "articulation.rear".into(),
                    "the rear body must differ from the front body".into(),
                ));
            }
            // w_front(x_a) = w_rear(x_a): z_r = row_f·u − (row_r − e_zr)·u
            let rf = self.body_point(f, art.x, 0.0);
            let mut rr = self.body_point(r, art.x, 0.0);
            let zr = self.bodies[r].z;
            rr[zr] = 0.0;
            let row = rf - rr;
            t.row_mut(zr).copy_from(&row.transpose());
            dependent = Some(zr);
        }
        let keep: Vec<usize> = (0..nf).filter(|&i| Some(i) != dependent).collect();
        let t = DMatrix::from_fn(nf, keep.len(), |i, j| t[(i, keep[j])]);
        let names = keep.iter().map(|&i| self.names[i].clone()).collect();
        Ok((t, names))
    }

    /// Suspension and tyre springs and dampers in the full coordinates, and the contacts.
    fn assemble(&self, spec: &VehicleSpec) -> FullSprings {
        let nf = self.names.len();
        let mut out = FullSprings {
            k: DMatrix::zeros(nf, nf),
            c: DMatrix::zeros(nf, nf),
            contacts: Vec::new(),
        };
        let add_spring = |out: &mut FullSprings, g: &DVector<f64>, k: f64, c: f64| {
            out.k += g * g.transpose() * k;
            out.c += g * g.transpose() * c;
        };
        for (i, a) in spec.axles.iter().enumerate() {
            let ad = &self.axles[i];
            let sides: Vec<f64> = if a.wheels == 2 {
                vec![a.track / 2.0, -a.track / 2.0]
            } else {
                vec![0.0]
            };
            for &yt in &sides {
                let wheel = match (&a.suspension, ad.z) {
                    (Some(s), Some(za)) => {
                        let ys = if yt == 0.0 {
                            0.0
                        } else {
                            yt.signum() * (yt.abs() - s.offset)
                        };
                        let mut axle_pt = DVector::zeros(nf);
                        axle_pt[za] = 1.0;
                        if let Some(ra) = ad.roll {
                            axle_pt[ra] = ys;
                        }
                        let g = self.body_point(ad.body, a.x, ys) - axle_pt;
                        add_spring(&mut out, &g, s.k, s.c);
                        let mut w = DVector::zeros(nf);
                        w[za] = 1.0;
                        if let Some(ra) = ad.roll {
                            w[ra] = yt;
                        }
                        w
                    }
                    _ => self.body_point(ad.body, a.x, yt),
                };
                add_spring(&mut out, &wheel, a.tyre.k, a.tyre.c);
                out.contacts.push((i, a.x, yt, a.tyre.k, a.tyre.c, wheel));
            }
        }
        out
    }

    /// Diagonal mass matrix and gravity loads in the full coordinates.
    fn mass_and_gravity(&self) -> (DMatrix<f64>, DVector<f64>) {
        let nf = self.names.len();
        let mut mf = DMatrix::<f64>::zeros(nf, nf);
        let mut gf = DVector::<f64>::zeros(nf);
        for i in 0..nf {
            mf[(i, i)] = self.mass[i];
        }
        for b in &self.bodies {
            gf[b.z] = -GRAVITY * self.mass[b.z];
        }
        for a in &self.axles {
            if let Some(z) = a.z {
                gf[z] = -GRAVITY * self.mass[z];
            }
        }
        (mf, gf)
    }
}

/// The vehicle in the independent coordinates (Tᵀ M T, …), with its static equilibrium and
/// the tyres' static loads.
fn reduce(
    spec: VehicleSpec,
    v: &SpecCheck,
    t: &DMatrix<f64>,
    dof_names: Vec<String>,
    (dofs, full): (Dofs, FullSprings),
) -> Result<Vehicle, VehicleError> {
    let (mf, gf) = dofs.mass_and_gravity();
    let tt = t.transpose();
    let mass = &tt * &mf * t;
    let stiffness = &tt * &full.k * t;
    let damping = &tt * &full.c * t;
    let gravity = &tt * gf;
    let static_displacement = stiffness
        .clone()
        .cholesky()
        .ok_or_else(|| {
            v.field(
                "axle".into(),
                "the vehicle has no static equilibrium: a body or axle is not supported by springs in every DOF (e.g. a pitch DOF with all axles at the centre of gravity, or roll with a single wheel)".into(),
            )
        })?
        .solve(&gravity);
    mass.clone()
        .cholesky()
        .ok_or_else(|| v.field("body".into(), "mass matrix is not positive definite".into()))?;
    let contacts = full
        .contacts
        .into_iter()
        .map(|(axle, x, y, k, c, w)| {
            let selection = &tt * w;
            let static_load = -k * selection.dot(&static_displacement);
            Contact {
                axle,
                x,
                y,
                k,
                c,
                selection,
                static_load,
            }
        })
        .collect();
    Ok(Vehicle {
        name: spec.name.clone(),
        spec,
        dof_names,
        mass,
        damping,
        stiffness,
        gravity,
        contacts,
        static_displacement,
        is_force: false,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_load_and_carry_their_weight() {
        for (name, _) in PRESETS {
            let v = Vehicle::load(name).unwrap();
            let w: f64 = if v.is_force {
                v.spec.forces.iter().map(|f| f.magnitude).sum()
            } else {
                GRAVITY
                    * (v.spec.bodies.iter().map(|b| b.mass).sum::<f64>()
                        + v.spec.axles.iter().map(|a| a.mass).sum::<f64>())
            };
            assert!(
                (v.total_weight() - w).abs() < 1e-6 * w,
                "{name}: {} vs {w}",
                v.total_weight()
            );
        }
    }

    #[test]
    fn paper_truck_has_15_dofs_and_its_total_weight() {
        let v = Vehicle::load("paper-5-axle").unwrap();
        assert_eq!(v.n_dof(), 15);
        let w = (7000.0 + 38770.0 + 700.0 + 1000.0 + 3.0 * 800.0) * GRAVITY;
        assert!(
            (v.total_weight() - w).abs() < 1e-6 * w,
            "{} vs {w}",
            v.total_weight()
        );
        assert!((v.length() - 12.10).abs() < 1e-9);
        assert_eq!(v.contacts.len(), 10);
    }

    #[test]
    fn dump_truck_has_7_dofs() {
        let v = Vehicle::load("dump-truck-2-axle").unwrap();
        assert_eq!(v.n_dof(), 7);
        let w = (24808.0 + 2.0 * 725.4) * GRAVITY;
        assert!((v.total_weight() - w).abs() < 1e-6 * w);
    }

    #[test]
    fn quarter_car_frequencies_match_two_dof_closed_form() {
        let v = Vehicle::load("quarter-car").unwrap();
        let s = &v.spec;
        let (ms, mu) = (s.bodies[0].mass, s.axles[0].mass);
        let (ks, kt) = (s.axles[0].suspension.as_ref().unwrap().k, s.axles[0].tyre.k);
        // det([ks − ω²ms, −ks; −ks, ks + kt − ω²mu]) = 0
        let a = ms * mu;
        let b = -(ks * mu + (ks + kt) * ms);
        let c = ks * kt;
        let disc = (b * b - 4.0 * a * c).sqrt();
        let w1 = ((-b - disc) / (2.0 * a)).sqrt() / (2.0 * std::f64::consts::PI);
        let w2 = ((-b + disc) / (2.0 * a)).sqrt() / (2.0 * std::f64::consts::PI);
        let f = v.frequencies_hz();
        assert!((f[0] - w1).abs() < 1e-9 * w1 && (f[1] - w2).abs() < 1e-9 * w2);
    }

    #[test]
    fn bad_values_name_the_field() {
        let text = include_str!("../../../examples/vehicles/quarter-car.toml")
            .replace("k = 1.6e5", "k = -1.0");
        let err = Vehicle::from_toml(&text, Path::new("q.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("axle[0].suspension.k") && err.contains("positive"),
            "{err}"
        );
        let err = Vehicle::from_toml("name = \"x\"\nbogus = 1\n", Path::new("q.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("line 2") && err.contains("bogus"), "{err}");
    }
}
