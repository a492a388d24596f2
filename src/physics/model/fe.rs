//! The assembled finite-element model of a bridge: nodes, 3D Euler–Bernoulli space-frame
//! elements (12 DOF, 6 per node), sections, supports, and the global stiffness and mass
//! matrices over the free degrees of freedom.
//!
//! Vocabulary and local axes follow OpenSees (`geomTransf Linear` with `vecxz`, and
//! `elasticBeamColumn` with A E G J Iy Iz) so that an engineer can rebuild the exported model
//! there: local x runs from node i to node j, local y = vecxz × x, local z = x × y; Iy is the
//! inertia about local y (vertical bending when local z is up), Iz about local z.
//! This module knows nothing about grillage layout, vehicles or time.

use crate::model::banded::SymBand;
use nalgebra::{Matrix3, SMatrix, Vector3};
use serde::{Deserialize, Serialize};

pub type Mat12 = SMatrix<f64, 12, 12>;

/// Element section properties in SI units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Section {
    /// Young's modulus (Pa).
    #[serde(rename = "E")]
    pub e: f64,
    /// Shear modulus (Pa).
    #[serde(rename = "G")]
    pub g: f64,
    /// Area (m²).
    #[serde(rename = "A")]
    pub a: f64,
    /// Second moment about local y (m⁴): vertical bending for a horizontal member.
    #[serde(rename = "Iy")]
    pub iy: f64,
    /// Second moment about local z (m⁴): lateral bending for a horizontal member.
    #[serde(rename = "Iz")]
    pub iz: f64,
    /// Torsion constant (m⁴).
    #[serde(rename = "J")]
    pub j: f64,
    /// Mass per unit length (kg/m).
    pub mass_per_length: f64,
    /// Polar mass moment per unit length (kg·m²/m), the torsional inertia of the member.
    #[serde(skip)]
    pub polar_mass_per_length: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    pub id: usize,
    pub xyz: [f64; 3],
}

#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    pub id: usize,
    pub nodes: [usize; 2],
    /// Member group, e.g. "girder-3", "deck", "diaphragm-end"; also names the section source.
    pub group: String,
    pub section: Section,
    pub vecxz: [f64; 3],
    /// Which section of the bridge description the member takes its properties from
    /// ("girder", "exterior_girder", "deck", "diaphragm", "end_diaphragm"); the group name
    /// for explicit models. Interval parameters address members through it.
    pub source: String,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Support {
    pub node: usize,
    /// Restrained ux uy uz rx ry rz.
    pub fixed: [bool; 6],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum MassForm {
    #[default]
    Consistent,
    Lumped,
}

/// A complete structural model: the input of assembly and of the JSON export.
#[derive(Clone, Debug, PartialEq)]
pub struct FeModel {
    pub nodes: Vec<Node>,
    pub elements: Vec<Element>,
    pub supports: Vec<Support>,
    pub mass_form: MassForm,
}

/// Local axes of an element as rows of a rotation matrix (global → local).
pub fn local_axes(xi: [f64; 3], xj: [f64; 3], vecxz: [f64; 3]) -> Option<(f64, Matrix3<f64>)> {
    let d = Vector3::new(xj[0] - xi[0], xj[1] - xi[1], xj[2] - xi[2]);
    let len = d.norm();
    if !(len > 0.0) {
        return None;
    }
    let ex = d / len;
    let v = Vector3::new(vecxz[0], vecxz[1], vecxz[2]);
    let ey = v.cross(&ex);
    let ny = ey.norm();
    if ny < 1e-9 * v.norm().max(1e-300) {
        return None; // vecxz parallel to the member
    }
    let ey = ey / ny;
    let ez = ex.cross(&ey);
    Some((
        len,
        Matrix3::from_rows(&[ex.transpose(), ey.transpose(), ez.transpose()]),
    ))
}

/// Local 12×12 stiffness of a space-frame element, DOFs ux uy uz rx ry rz at i then j.
pub fn local_stiffness(s: &Section, l: f64) -> Mat12 {
    let mut k = Mat12::zeros();
    let ea = s.e * s.a / l;
    let gj = s.g * s.j / l;
    let (ez, ey) = (s.e * s.iz, s.e * s.iy);
    let l2 = l * l;
    let l3 = l2 * l;
    let mut set = |i: usize, j: usize, v: f64| {
        k[(i, j)] += v;
        if i != j {
            k[(j, i)] += v;
        }
    };
    set(0, 0, ea);
    set(0, 6, -ea);
    set(6, 6, ea);
    set(3, 3, gj);
    set(3, 9, -gj);
    set(9, 9, gj);
    // bending in the local x–y plane (about z): uy(1) rz(5) uy(7) rz(11)
    set(1, 1, 12.0 * ez / l3);
    set(1, 5, 6.0 * ez / l2);
    set(1, 7, -12.0 * ez / l3);
    set(1, 11, 6.0 * ez / l2);
    set(5, 5, 4.0 * ez / l);
    set(5, 7, -6.0 * ez / l2);
    set(5, 11, 2.0 * ez / l);
    set(7, 7, 12.0 * ez / l3);
    set(7, 11, -6.0 * ez / l2);
    set(11, 11, 4.0 * ez / l);
    // bending in the local x–z plane (about y): uz(2) ry(4) uz(8) ry(10); dw/dx = −ry
    set(2, 2, 12.0 * ey / l3);
    set(2, 4, -6.0 * ey / l2);
    set(2, 8, -12.0 * ey / l3);
    set(2, 10, -6.0 * ey / l2);
    set(4, 4, 4.0 * ey / l);
    set(4, 8, 6.0 * ey / l2);
    set(4, 10, 2.0 * ey / l);
    set(8, 8, 12.0 * ey / l3);
    set(8, 10, 6.0 * ey / l2);
    set(10, 10, 4.0 * ey / l);
    k
}

/// Local 12×12 mass of a space-frame element (consistent or lumped).
pub fn local_mass(s: &Section, l: f64, form: MassForm) -> Mat12 {
    let mut m = Mat12::zeros();
    let ml = s.mass_per_length * l;
    let jl = s.polar_mass_per_length * l;
    match form {
        MassForm::Lumped => {
            // Half the element's mass at each node; rotational inertia of each half about its own
            // centre (mL³/96), which keeps the mass matrix positive definite without adding much.
            let rot = s.mass_per_length * l * l * l / 96.0;
            for b in [0, 6] {
                m[(b, b)] = ml / 2.0;
                m[(b + 1, b + 1)] = ml / 2.0;
                m[(b + 2, b + 2)] = ml / 2.0;
                m[(b + 3, b + 3)] = jl / 2.0;
                m[(b + 4, b + 4)] = rot;
                m[(b + 5, b + 5)] = rot;
            }
        }
        MassForm::Consistent => {
            let mut set = |i: usize, j: usize, v: f64| {
                m[(i, j)] += v;
                if i != j {
                    m[(j, i)] += v;
                }
            };
            set(0, 0, ml / 3.0);
            set(0, 6, ml / 6.0);
            set(6, 6, ml / 3.0);
            set(3, 3, jl / 3.0);
            set(3, 9, jl / 6.0);
            set(9, 9, jl / 3.0);
            let c = ml / 420.0;
            // x–y plane: uy rz
            set(1, 1, 156.0 * c);
            set(1, 5, 22.0 * l * c);
            set(1, 7, 54.0 * c);
            set(1, 11, -13.0 * l * c);
            set(5, 5, 4.0 * l * l * c);
            set(5, 7, 13.0 * l * c);
            set(5, 11, -3.0 * l * l * c);
            set(7, 7, 156.0 * c);
            set(7, 11, -22.0 * l * c);
            set(11, 11, 4.0 * l * l * c);
            // x–z plane: uz ry (rotation sign flipped)
            set(2, 2, 156.0 * c);
            set(2, 4, -22.0 * l * c);
            set(2, 8, 54.0 * c);
            set(2, 10, 13.0 * l * c);
            set(4, 4, 4.0 * l * l * c);
            set(4, 8, -13.0 * l * c);
            set(4, 10, -3.0 * l * l * c);
            set(8, 8, 156.0 * c);
            set(8, 10, 22.0 * l * c);
            set(10, 10, 4.0 * l * l * c);
        }
    }
    m
}

/// 12×12 transformation T (local = T · global).
pub fn transformation(r: &Matrix3<f64>) -> Mat12 {
    let mut t = Mat12::zeros();
    for b in 0..4 {
        t.fixed_view_mut::<3, 3>(3 * b, 3 * b).copy_from(r);
    }
    t
}

/// Numbering of the free degrees of freedom.
#[derive(Clone, Debug)]
pub struct DofMap {
    /// `eq[node][dof]` = equation number, or `None` when restrained or not active.
    pub eq: Vec<[Option<usize>; 6]>,
    pub n_free: usize,
    /// Which of the 6 nodal DOFs take part (all six, or uz rx ry for a flat grillage).
    pub active: [bool; 6],
}

impl DofMap {
    pub fn eq(&self, node: usize, dof: usize) -> Option<usize> {
        self.eq[node][dof]
    }
}

#[derive(Debug, thiserror::Error)]
pub enum FeError {
    #[error("element {id}: {what}")]
    Element { id: usize, what: String },
    #[error("node {id}: {what}")]
    Node { id: usize, what: String },
    #[error("support on node {node}, which does not exist")]
    SupportNode { node: usize },
    #[error("the model has no free degree of freedom")]
    NoFreeDof,
}

impl FeModel {
    /// True when every node lies in z = 0 and every element has vecxz = +z: then vertical
    /// (uz, rx, ry) and in-plane (ux, uy, rz) motion decouple exactly, and a vertical load
    /// only excites the former.
    pub fn is_flat_grillage(&self) -> bool {
        self.nodes.iter().all(|n| n.xyz[2].abs() < 1e-12)
            && self
                .elements
                .iter()
                .all(|e| e.vecxz[0].abs() < 1e-12 && e.vecxz[1].abs() < 1e-12 && e.vecxz[2] > 0.0)
    }

    pub fn validate(&self) -> Result<(), FeError> {
        for (i, n) in self.nodes.iter().enumerate() {
            if n.id != i {
                return Err(FeError::Node {
                    id: n.id,
                    what: format!(
                        "node ids must be 0..n in order, found {} at position {i}",
                        n.id
                    ),
                });
            }
            if n.xyz.iter().any(|v| !v.is_finite()) {
                return Err(FeError::Node {
                    id: n.id,
                    what: "coordinates must be finite numbers".into(),
                });
            }
        }
        for e in &self.elements {
            let bad = |what: String| FeError::Element { id: e.id, what };
            for &n in &e.nodes {
                if n >= self.nodes.len() {
                    return Err(bad(format!("refers to node {n}, which does not exist")));
                }
            }
            if e.nodes[0] == e.nodes[1] {
                return Err(bad("both ends on the same node".into()));
            }
            let s = &e.section;
            for (name, v, strictly) in [
                ("E", s.e, true),
                ("G", s.g, true),
                ("A", s.a, true),
                ("Iy", s.iy, true),
                ("Iz", s.iz, true),
                ("J", s.j, true),
                ("mass_per_length", s.mass_per_length, false),
                ("polar mass per length", s.polar_mass_per_length, false),
            ] {
                if !v.is_finite() || v < 0.0 || (strictly && v == 0.0) {
                    return Err(bad(format!(
                        "section {name} must be a {} number, found {v}",
                        if strictly { "positive" } else { "non-negative" }
                    )));
                }
            }
            let (xi, xj) = (self.nodes[e.nodes[0]].xyz, self.nodes[e.nodes[1]].xyz);
            if local_axes(xi, xj, e.vecxz).is_none() {
                return Err(bad(
                    "zero length, or vecxz parallel to the member axis".into()
                ));
            }
        }
        for s in &self.supports {
            if s.node >= self.nodes.len() {
                return Err(FeError::SupportNode { node: s.node });
            }
        }
        Ok(())
    }

    /// Numbers the free DOFs node by node (so the band follows the node numbering).
    pub fn dof_map(&self, only_vertical: bool) -> Result<DofMap, FeError> {
        let active = if only_vertical {
            [false, false, true, true, true, false]
        } else {
            [true; 6]
        };
        let mut fixed = vec![[false; 6]; self.nodes.len()];
        for s in &self.supports {
            for d in 0..6 {
                fixed[s.node][d] |= s.fixed[d];
            }
        }
        // A node that no element touches has no stiffness: leave it out.
        let mut used = vec![false; self.nodes.len()];
        for e in &self.elements {
            used[e.nodes[0]] = true;
            used[e.nodes[1]] = true;
        }
        let mut eq = vec![[None; 6]; self.nodes.len()];
        let mut n = 0;
        for (i, row) in eq.iter_mut().enumerate() {
            for d in 0..6 {
                if active[d] && used[i] && !fixed[i][d] {
                    row[d] = Some(n);
                    n += 1;
                }
            }
        }
        if n == 0 {
            return Err(FeError::NoFreeDof);
        }
        Ok(DofMap {
            eq,
            n_free: n,
            active,
        })
    }

    /// Half bandwidth of the assembled matrices under `map`.
    pub fn bandwidth(&self, map: &DofMap) -> usize {
        let mut bw = 0;
        for e in &self.elements {
            let eqs: Vec<usize> = e
                .nodes
                .iter()
                .flat_map(|&n| map.eq[n].iter().flatten().copied())
                .collect();
            if let (Some(lo), Some(hi)) = (eqs.iter().min(), eqs.iter().max()) {
                bw = bw.max(hi - lo);
            }
        }
        bw
    }

    /// Global element matrices (12×12) of element `e`.
    pub fn element_matrices(&self, e: &Element) -> (Mat12, Mat12) {
        let (xi, xj) = (self.nodes[e.nodes[0]].xyz, self.nodes[e.nodes[1]].xyz);
        let (l, r) = local_axes(xi, xj, e.vecxz).expect("validated element");
        let t = transformation(&r);
        let k = t.transpose() * local_stiffness(&e.section, l) * t;
        let m = t.transpose() * local_mass(&e.section, l, self.mass_form) * t;
        (k, m)
    }

    /// Equation numbers of the 12 element DOFs.
    pub fn element_eqs(&self, e: &Element, map: &DofMap) -> [Option<usize>; 12] {
        let mut out = [None; 12];
        for (a, &n) in e.nodes.iter().enumerate() {
            for d in 0..6 {
                out[6 * a + d] = map.eq[n][d];
            }
        }
        out
    }

    /// Assembles stiffness and mass over the free DOFs, in band storage. Elements for which
    /// `include` is false are skipped (used to form the matrix of one member group).
    pub fn assemble_filtered(
        &self,
        map: &DofMap,
        include: impl Fn(&Element) -> bool,
    ) -> (SymBand, SymBand) {
        let bw = self.bandwidth(map);
        let mut k = SymBand::zeros(map.n_free, bw);
        let mut m = SymBand::zeros(map.n_free, bw);
        for e in self.elements.iter().filter(|e| include(e)) {
            let (ke, me) = self.element_matrices(e);
            let eqs = self.element_eqs(e, map);
            for a in 0..12 {
                let Some(ia) = eqs[a] else { continue };
                for b in 0..=a {
                    let Some(ib) = eqs[b] else { continue };
                    k.add(ia, ib, ke[(a, b)]);
                    m.add(ia, ib, me[(a, b)]);
                }
            }
        }
        (k, m)
    }

    pub fn assemble(&self, map: &DofMap) -> (SymBand, SymBand) {
        self.assemble_filtered(map, |_| true)
    }
}

// ---------------------------------------------------------------------------------------
// JSON export ("bridgebounds.fe-model" version 1), the layout schemas/fe-model.schema.json
// describes.

#[derive(Serialize, Deserialize)]
pub struct ExportUnits {
    pub length: String,
    pub force: String,
    pub mass: String,
    pub time: String,
}

#[derive(Serialize, Deserialize)]
pub struct ExportNode {
    pub id: usize,
    pub xyz: [f64; 3],
}

#[derive(Serialize, Deserialize)]
pub struct ExportElement {
    pub id: usize,
    pub nodes: [usize; 2],
    pub group: String,
    #[serde(rename = "E")]
    pub e: f64,
    #[serde(rename = "G")]
    pub g: f64,
    #[serde(rename = "A")]
    pub a: f64,
    #[serde(rename = "Iy")]
    pub iy: f64,
    #[serde(rename = "Iz")]
    pub iz: f64,
    #[serde(rename = "J")]
    pub j: f64,
    pub mass_per_length: f64,
    /// Torsional (polar) mass moment per length, kg·m²/m. Not written by the export (which
    /// keeps the exact layout); on input it defaults to m·(Iy + Iz)/A, the rule the
    /// grillage generator uses (for a rectangular deck strip this equals m(b² + t²)/12).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polar_mass_per_length: Option<f64>,
    pub vecxz: [f64; 3],
}

#[derive(Serialize, Deserialize)]
pub struct ExportSupport {
    pub node: usize,
    pub fixed: [bool; 6],
}

#[derive(Serialize, Deserialize)]
pub struct ExportDamping {
    pub rayleigh_alpha: f64,
    pub rayleigh_beta: f64,
}

#[derive(Serialize, Deserialize)]
pub struct FeExport {
    pub format: String,
    pub version: u32,
    pub units: ExportUnits,
    pub vertical_axis: String,
    pub nodes: Vec<ExportNode>,
    pub elements: Vec<ExportElement>,
    pub supports: Vec<ExportSupport>,
    pub mass: MassForm,
    pub damping: ExportDamping,
}

pub const EXPORT_FORMAT: &str = "bridgebounds.fe-model";

impl FeModel {
    pub fn to_export(&self, rayleigh_alpha: f64, rayleigh_beta: f64) -> FeExport {
        FeExport {
            format: EXPORT_FORMAT.into(),
            version: 1,
            units: ExportUnits {
                length: "m".into(),
                force: "N".into(),
                mass: "kg".into(),
                time: "s".into(),
            },
            vertical_axis: "z".into(),
            nodes: self
                .nodes
                .iter()
                .map(|n| ExportNode {
                    id: n.id,
                    xyz: n.xyz,
                })
                .collect(),
            elements: self
                .elements
                .iter()
                .map(|e| ExportElement {
                    id: e.id,
                    nodes: e.nodes,
                    group: e.group.clone(),
                    e: e.section.e,
                    g: e.section.g,
                    a: e.section.a,
                    iy: e.section.iy,
                    iz: e.section.iz,
                    j: e.section.j,
                    mass_per_length: e.section.mass_per_length,
                    polar_mass_per_length: None,
                    vecxz: e.vecxz,
                })
                .collect(),
            supports: self
                .supports
                .iter()
                .map(|s| ExportSupport {
                    node: s.node,
                    fixed: s.fixed,
                })
                .collect(),
            mass: self.mass_form,
            damping: ExportDamping {
                rayleigh_alpha,
                rayleigh_beta,
            },
        }
    }

    /// Rebuilds a model from the export layout (also the "explicit FE model" input).
    pub fn from_export(x: &FeExport) -> FeModel {
        FeModel {
            nodes: x
                .nodes
                .iter()
                .map(|n| Node {
                    id: n.id,
                    xyz: n.xyz,
                })
                .collect(),
            elements: x
                .elements
                .iter()
                .map(|e| Element {
                    id: e.id,
                    nodes: e.nodes,
                    group: e.group.clone(),
                    section: Section {
                        e: e.e,
                        g: e.g,
                        a: e.a,
                        iy: e.iy,
                        iz: e.iz,
                        j: e.j,
                        mass_per_length: e.mass_per_length,
                        polar_mass_per_length: e
                            .polar_mass_per_length
                            .unwrap_or(e.mass_per_length * (e.iy + e.iz) / e.a),
                    },
                    vecxz: e.vecxz,
                    source: e.group.clone(),
                })
                .collect(),
            supports: x
                .supports
                .iter()
                .map(|s| Support {
                    node: s.node,
                    fixed: s.fixed,
                })
                .collect(),
            mass_form: x.mass,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sec() -> Section {
        Section {
            e: 30e9,
            g: 12e9,
            a: 0.4,
            iy: 0.05,
            iz: 0.01,
            j: 0.007,
            mass_per_length: 1000.0,
            polar_mass_per_length: 1000.0 * 0.06 / 0.4,
        }
    }

    #[test]
    fn opensees_local_axes() {
        let (_, r) = local_axes([0.0; 3], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
        assert_eq!(r.row(1), nalgebra::RowVector3::new(0.0, 1.0, 0.0));
        let (_, r) = local_axes([0.0; 3], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
        assert!((r.row(1) - nalgebra::RowVector3::new(-1.0, 0.0, 0.0)).norm() < 1e-15);
        assert!((r.row(2) - nalgebra::RowVector3::new(0.0, 0.0, 1.0)).norm() < 1e-15);
        assert!(local_axes([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]).is_none());
    }

    #[test]
    fn stiffness_has_six_rigid_body_modes() {
        let xi = [0.0, 0.0, 0.0];
        let xj = [3.0, 4.0, 0.0];
        let (l, r) = local_axes(xi, xj, [0.0, 0.0, 1.0]).unwrap();
        let t = transformation(&r);
        let k = t.transpose() * local_stiffness(&sec(), l) * t;
        let eig =
            nalgebra::SymmetricEigen::new(nalgebra::DMatrix::from_fn(12, 12, |i, j| k[(i, j)]));
        let maxe = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
        let zeros = eig
            .eigenvalues
            .iter()
            .filter(|v| v.abs() < 1e-9 * maxe)
            .count();
        assert_eq!(zeros, 6);
        // rigid rotation about z through node i: u = θ × r
        let mut d = nalgebra::SVector::<f64, 12>::zeros();
        d[5] = 1.0;
        d[11] = 1.0;
        d[6] = -xj[1];
        d[7] = xj[0];
        assert!((k * d).norm() < 1e-6 * maxe);
    }

    #[test]
    fn eq13_moment_row_matches_stiffness() {
        // Eq. (13): m1 = EI(−6u1/l² + 4φ1/l + 6u2/l² + 2φ2/l) is exactly the ry(i) row of the
        // x–z bending block with u = uz (up) and φ = ry; it equals the sagging moment EI·w''(0).
        let s = sec();
        let l = 0.7;
        let k = local_stiffness(&s, l);
        let ei = s.e * s.iy;
        let eq13 = [
            -6.0 * ei / (l * l),
            4.0 * ei / l,
            6.0 * ei / (l * l),
            2.0 * ei / l,
        ];
        let row = [k[(4, 2)], k[(4, 4)], k[(4, 8)], k[(4, 10)]];
        for (a, b) in row.iter().zip(eq13) {
            assert!((a - b).abs() < 1e-9 * ei, "{a} vs {b}");
        }
        // Hermite curvature of w(x) with w1 = 0, θ1 = −ry1 = 0, w2 = 1, ry2 = 0:
        // w'' (0) = 6/l² → sagging moment 6EI/l², the same as the row.
        assert!((k[(4, 8)] - 6.0 * ei / (l * l)).abs() < 1e-9 * ei);
    }

    #[test]
    fn consistent_mass_preserves_total_mass() {
        let s = sec();
        let m = local_mass(&s, 2.0, MassForm::Consistent);
        // rigid translation in z: uᵀ M u = total mass
        let mut u = nalgebra::SVector::<f64, 12>::zeros();
        u[2] = 1.0;
        u[8] = 1.0;
        assert!(((u.transpose() * m * u)[0] - 2000.0).abs() < 1e-9);
        let ml = local_mass(&s, 2.0, MassForm::Lumped);
        assert!(((u.transpose() * ml * u)[0] - 2000.0).abs() < 1e-9);
    }
}
