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
        include_str!("../../examples/vehicles/paper-5-axle.toml"),
    ),
    (
        "dump-truck-2-axle",
        include_str!("../../examples/vehicles/dump-truck-2-axle.toml"),
    ),
    (
        "quarter-car",
        include_str!("../../examples/vehicles/quarter-car.toml"),
    ),
    (
        "sprung-mass",
        include_str!("../../examples/vehicles/sprung-mass.toml"),
    ),
    (
        "moving-force",
        include_str!("../../examples/vehicles/moving-force.toml"),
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

    pub fn from_spec(spec: VehicleSpec, path: &Path) -> Result<Vehicle, VehicleError> {
        let ferr = |field: String, message: String| VehicleError::Field {
            file: path.to_path_buf(),
            field,
            message,
        };
        let check = |field: String, v: f64, strictly: bool| -> Result<(), VehicleError> {
            if !v.is_finite() || v < 0.0 || (strictly && v == 0.0) {
                Err(VehicleError::Field {
                    file: path.to_path_buf(),
                    field,
                    message: format!(
                        "expected a {} number, found {v}",
                        if strictly { "positive" } else { "non-negative" }
                    ),
                })
            } else {
                Ok(())
            }
        };
        if !spec.forces.is_empty() {
            if !spec.bodies.is_empty() || !spec.axles.is_empty() {
                return Err(ferr(
                    "force".into(),
                    "a vehicle is either moving forces or bodies and axles, not both".into(),
                ));
            }
            let mut contacts = Vec::new();
            for (i, f) in spec.forces.iter().enumerate() {
                check(format!("force[{i}].magnitude"), f.magnitude, true)?;
                check(format!("force[{i}].x"), f.x, false)?;
                if !f.y.is_finite() {
                    return Err(ferr(format!("force[{i}].y"), "expected a number".into()));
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
            return Ok(Vehicle {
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
            });
        }
        if spec.bodies.is_empty() {
            return Err(ferr(
                "body".into(),
                "expected at least one [[body]] (or [[force]] entries for moving forces)".into(),
            ));
        }
        if spec.axles.is_empty() {
            return Err(ferr("axle".into(), "expected at least one [[axle]]".into()));
        }
        // Full DOF list.
        let mut names = Vec::new();
        let mut full_mass = Vec::new();
        struct BodyDofs {
            z: usize,
            pitch: Option<usize>,
            roll: Option<usize>,
            x: f64,
        }
        let mut bodies = Vec::new();
        for (i, b) in spec.bodies.iter().enumerate() {
            check(format!("body[{i}].mass"), b.mass, true)?;
            check(format!("body[{i}].pitch_inertia"), b.pitch_inertia, false)?;
            check(format!("body[{i}].roll_inertia"), b.roll_inertia, false)?;
            if !b.x.is_finite() {
                return Err(ferr(format!("body[{i}].x"), "expected a number".into()));
            }
            if spec.bodies[..i].iter().any(|o| o.name == b.name) {
                return Err(ferr(
                    format!("body[{i}].name"),
                    format!("duplicate body `{}`", b.name),
                ));
            }
            let z = names.len();
            names.push(format!("{}.bounce", b.name));
            full_mass.push(b.mass);
            let pitch = (b.pitch_inertia > 0.0).then(|| {
                names.push(format!("{}.pitch", b.name));
                full_mass.push(b.pitch_inertia);
                names.len() - 1
            });
            let roll = (b.roll_inertia > 0.0).then(|| {
                names.push(format!("{}.roll", b.name));
                full_mass.push(b.roll_inertia);
                names.len() - 1
            });
            bodies.push(BodyDofs {
                z,
                pitch,
                roll,
                x: b.x,
            });
        }
        let body_index = |name: &str, field: String| -> Result<usize, VehicleError> {
            spec.bodies
                .iter()
                .position(|b| b.name == name)
                .ok_or_else(|| VehicleError::Field {
                    file: path.to_path_buf(),
                    field,
                    message: format!(
                        "unknown body `{name}`; the bodies are: {}",
                        spec.bodies
                            .iter()
                            .map(|b| b.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                })
        };
        struct AxleDofs {
            body: usize,
            z: Option<usize>,
            roll: Option<usize>,
        }
        let mut axles = Vec::new();
        for (i, a) in spec.axles.iter().enumerate() {
            let body = body_index(&a.body, format!("axle[{i}].body"))?;
            if !a.x.is_finite() || a.x < 0.0 {
                return Err(ferr(
                    format!("axle[{i}].x"),
                    format!(
                        "expected a distance behind the front axle (>= 0 m), found {}",
                        a.x
                    ),
                ));
            }
            if a.wheels != 1 && a.wheels != 2 {
                return Err(ferr(
                    format!("axle[{i}].wheels"),
                    format!("expected 1 or 2, found {}", a.wheels),
                ));
            }
            if a.wheels == 2 {
                check(format!("axle[{i}].track"), a.track, true)?;
            }
            check(format!("axle[{i}].tyre.k"), a.tyre.k, true)?;
            check(format!("axle[{i}].tyre.c"), a.tyre.c, false)?;
            let (mut z, mut roll) = (None, None);
            if let Some(s) = &a.suspension {
                check(format!("axle[{i}].suspension.k"), s.k, true)?;
                check(format!("axle[{i}].suspension.c"), s.c, false)?;
                check(format!("axle[{i}].mass"), a.mass, true)?;
                if a.wheels == 2 {
                    if !(s.offset >= 0.0 && s.offset < a.track / 2.0) {
                        return Err(ferr(
                            format!("axle[{i}].suspension.offset"),
                            format!(
                                "expected an inset in [0, track/2 = {}) m, found {}",
                                a.track / 2.0,
                                s.offset
                            ),
                        ));
                    }
                    check(format!("axle[{i}].roll_inertia"), a.roll_inertia, true)?;
                }
                z = Some(names.len());
                names.push(format!("{}.bounce", a.name));
                full_mass.push(a.mass);
                if a.wheels == 2 {
                    roll = Some(names.len());
                    names.push(format!("{}.roll", a.name));
                    full_mass.push(a.roll_inertia);
                }
            } else if a.mass > 0.0 {
                return Err(ferr(
                    format!("axle[{i}].mass"),
                    "an axle without [suspension] is part of its body and has no mass of its own; add the mass to the body or give a suspension".into(),
                ));
            }
            axles.push(AxleDofs { body, z, roll });
        }
        let nf = names.len();
        // Body point row: w = z + (x_cg − x)·θ + y·φ.
        let body_point = |b: usize, x: f64, y: f64| -> DVector<f64> {
            let mut r = DVector::zeros(nf);
            let bd = &bodies[b];
            r[bd.z] = 1.0;
            if let Some(p) = bd.pitch {
                r[p] = bd.x - x;
            }
            if let Some(q) = bd.roll {
                r[q] = y;
            }
            r
        };
        // Constraint (articulation): the rear body's bounce is dependent.
        let mut t = DMatrix::<f64>::identity(nf, nf);
        let mut dependent: Option<usize> = None;
        if let Some(art) = &spec.articulation {
            let f = body_index(&art.front, "articulation.front".into())?;
            let r = body_index(&art.rear, "articulation.rear".into())?;
            if f == r {
                return Err(ferr(
                    "articulation.rear".into(),
                    "the rear body must differ from the front body".into(),
                ));
            }
            // w_front(x_a) = w_rear(x_a): z_r = row_f·u − (row_r − e_zr)·u
            let rf = body_point(f, art.x, 0.0);
            let mut rr = body_point(r, art.x, 0.0);
            let zr = bodies[r].z;
            rr[zr] = 0.0;
            let row = rf - rr;
            t.row_mut(zr).copy_from(&row.transpose());
            dependent = Some(zr);
        }
        let keep: Vec<usize> = (0..nf).filter(|&i| Some(i) != dependent).collect();
        let t = DMatrix::from_fn(nf, keep.len(), |i, j| t[(i, keep[j])]);
        let dof_names: Vec<String> = keep.iter().map(|&i| names[i].clone()).collect();
        // Assemble in full coordinates.
        let mut kf = DMatrix::<f64>::zeros(nf, nf);
        let mut cf = DMatrix::<f64>::zeros(nf, nf);
        let add_spring =
            |kf: &mut DMatrix<f64>, cf: &mut DMatrix<f64>, g: &DVector<f64>, k: f64, c: f64| {
                *kf += g * g.transpose() * k;
                *cf += g * g.transpose() * c;
            };
        let mut contacts_full = Vec::new();
        for (i, a) in spec.axles.iter().enumerate() {
            let ad = &axles[i];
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
                        let g = body_point(ad.body, a.x, ys) - axle_pt;
                        add_spring(&mut kf, &mut cf, &g, s.k, s.c);
                        let mut w = DVector::zeros(nf);
                        w[za] = 1.0;
                        if let Some(ra) = ad.roll {
                            w[ra] = yt;
                        }
                        w
                    }
                    _ => body_point(ad.body, a.x, yt),
                };
                add_spring(&mut kf, &mut cf, &wheel, a.tyre.k, a.tyre.c);
                contacts_full.push((i, a.x, yt, a.tyre.k, a.tyre.c, wheel));
            }
        }
        let mut mf = DMatrix::<f64>::zeros(nf, nf);
        let mut gf = DVector::<f64>::zeros(nf);
        for i in 0..nf {
            mf[(i, i)] = full_mass[i];
        }
        for b in &bodies {
            gf[b.z] = -GRAVITY * full_mass[b.z];
        }
        for a in &axles {
            if let Some(z) = a.z {
                gf[z] = -GRAVITY * full_mass[z];
            }
        }
        let tt = t.transpose();
        let mass = &tt * &mf * &t;
        let stiffness = &tt * &kf * &t;
        let damping = &tt * &cf * &t;
        let gravity = &tt * gf;
        let static_displacement = stiffness
            .clone()
            .cholesky()
            .ok_or_else(|| {
                ferr(
                    "axle".into(),
                    "the vehicle has no static equilibrium: a body or axle is not supported by springs in every DOF (e.g. a pitch DOF with all axles at the centre of gravity, or roll with a single wheel)".into(),
                )
            })?
            .solve(&gravity);
        mass.clone()
            .cholesky()
            .ok_or_else(|| ferr("body".into(), "mass matrix is not positive definite".into()))?;
        let contacts = contacts_full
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
        let text = include_str!("../../examples/vehicles/quarter-car.toml")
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
