//! An OpenSeesPy script of a bridge model (`model export --opensees`): nodes,
//! `elasticBeamColumn` members with their `geomTransf Linear` vecxz, masses, supports,
//! Rayleigh damping and recorders at the girder midspans, written so that OpenSees' eigen
//! analysis gives this crate's frequencies.
//!
//! Mirroring the mass matrix: a consistent model uses `-cMass`, whose matrix equals
//! [`super::fe::local_mass`]'s term for term except torsion, where OpenSees takes
//! m·J/A per length and this crate the member's polar inertia (m·(Iy + Iz)/A); the
//! difference is added as nodal rotational mass, half of each member's share at each end
//! (lumping what is distributed consistently here: a small difference, O(h²)). A lumped model
//! uses OpenSees' lumped matrix (m·L/2 on the translations only) and gets all of this
//! crate's rotational terms (polar·L/2 in torsion, m·L³/96 in bending) as nodal mass, which
//! mirrors it exactly. A flat grillage is solved here in uz, rx, ry alone, so the script fixes
//! ux, uy and rz at every node (the in-plane motion decouples exactly).
//!
//! This module knows the FE model and the grillage's girder lines; it writes text and knows
//! nothing of files or of OpenSees beyond the commands it writes.

use super::bridge::Bridge;
use super::fe::{local_axes, MassForm};
use nalgebra::{Matrix3, Vector3};
use std::fmt::Write as _;

/// Largest number of free DOFs for which the script's eigen analysis uses the dense
/// `-fullGenLapack` solver (robust with any mass matrix); above it, `-genBandArpack`.
pub const DENSE_EIGEN_DOFS: usize = 2000;

/// A written script and what to tell the user about it.
pub struct OpenSeesScript {
    pub text: String,
    pub nodes: usize,
    pub elements: usize,
    pub supports: usize,
    /// Members whose rotational mass is not diagonal in the global axes (skewed members):
    /// their off-diagonal terms cannot be nodal masses and are left out.
    pub skewed_members: usize,
}

/// Errors: a member whose torsion constant exceeds its polar inertia under the consistent
/// form (the nodal mass would be negative).
#[derive(Debug, thiserror::Error)]
#[error("element {id} ({group}): J = {j} m⁴ exceeds the polar inertia Iy + Iz = {ip} m⁴ behind its torsional mass; OpenSees' -cMass would carry more torsional inertia than the model and a negative nodal mass cannot make up for it")]
pub struct OpenSeesError {
    pub id: usize,
    pub group: String,
    pub j: f64,
    pub ip: f64,
}

/// Rotational nodal masses (global rx, ry, rz per node) that complete OpenSees' element mass
/// to this crate's, and the number of skewed members.
fn nodal_rotational_mass(bridge: &Bridge) -> Result<(Vec<[f64; 3]>, usize), OpenSeesError> {
    let fe = &bridge.fe;
    let mut mass = vec![[0.0; 3]; fe.nodes.len()];
    let mut skewed = 0;
    for e in &fe.elements {
        let (xi, xj) = (fe.nodes[e.nodes[0]].xyz, fe.nodes[e.nodes[1]].xyz);
        let (l, r) = local_axes(xi, xj, e.vecxz).expect("validated element");
        let s = &e.section;
        let local = match fe.mass_form {
            MassForm::Consistent => {
                let extra = s.polar_mass_per_length - s.mass_per_length * s.j / s.a;
                if extra < -1e-12 * s.polar_mass_per_length.abs().max(1e-300) {
                    return Err(OpenSeesError {
                        id: e.id,
                        group: e.group.clone(),
                        j: s.j,
                        ip: s.iy + s.iz,
                    });
                }
                Vector3::new(extra.max(0.0) * l / 2.0, 0.0, 0.0)
            }
            MassForm::Lumped => {
                let rot = s.mass_per_length * l * l * l / 96.0;
                Vector3::new(s.polar_mass_per_length * l / 2.0, rot, rot)
            }
        };
        // Global = Rᵀ diag(local) R, with R's rows the local axes.
        let g: Matrix3<f64> = r.transpose() * Matrix3::from_diagonal(&local) * r;
        let diag = g.diagonal().abs().max();
        let off = (0..3)
            .flat_map(|a| (0..3).filter(move |&b| b != a).map(move |b| (a, b)))
            .map(|(a, b)| g[(a, b)].abs())
            .fold(0.0, f64::max);
        if off > 1e-9 * diag {
            skewed += 1;
        }
        for &n in &e.nodes {
            for d in 0..3 {
                mass[n][d] += g[(d, d)];
            }
        }
    }
    Ok((mass, skewed))
}

/// Python literal of a finite float (round-trips exactly).
fn py(v: f64) -> String {
    format!("{v:?}")
}

/// Writes the OpenSeesPy script of `bridge` with Rayleigh coefficients α (1/s) and β (s).
pub fn opensees_script(
    bridge: &Bridge,
    rayleigh_alpha: f64,
    rayleigh_beta: f64,
) -> Result<OpenSeesScript, OpenSeesError> {
    let fe = &bridge.fe;
    let flat = fe.is_flat_grillage();
    let (rot_mass, skewed) = nodal_rotational_mass(bridge)?;
    let used = nodes_in_use(bridge);
    let mut out = String::new();
    write_header(&mut out, bridge, flat);
    write_nodes(&mut out, bridge, &used);
    let n_free = write_fixes(&mut out, bridge, &used, flat);
    write_members(&mut out, bridge);
    write_rotational_mass(&mut out, &rot_mass, &used);
    write_midspan_nodes(&mut out, bridge);
    write_settings(&mut out, bridge, (rayleigh_alpha, rayleigh_beta), n_free);
    out.push_str(SCRIPT_BODY);
    Ok(OpenSeesScript {
        text: out,
        nodes: used.iter().filter(|u| **u).count(),
        elements: fe.elements.len(),
        supports: fe.supports.iter().filter(|s| used[s.node]).count(),
        skewed_members: skewed,
    })
}

/// Which nodes a member touches (the others are left out of the script).
fn nodes_in_use(bridge: &Bridge) -> Vec<bool> {
    let mut used = vec![false; bridge.fe.nodes.len()];
    for e in &bridge.fe.elements {
        used[e.nodes[0]] = true;
        used[e.nodes[1]] = true;
    }
    used
}

fn write_nodes(out: &mut String, bridge: &Bridge, used: &[bool]) {
    out.push_str("# (tag, x, y, z): tag = bridgebounds node id + 1; nodes no member touches are left out\nNODES = [\n");
    for (i, n) in bridge.fe.nodes.iter().enumerate().filter(|(i, _)| used[*i]) {
        let _ = writeln!(
            out,
            "    ({}, {}, {}, {}),",
            i + 1,
            py(n.xyz[0]),
            py(n.xyz[1]),
            py(n.xyz[2])
        );
    }
}

/// The fixed degrees of freedom of every used node; returns the number of free ones.
fn write_fixes(out: &mut String, bridge: &Bridge, used: &[bool], flat: bool) -> usize {
    let fe = &bridge.fe;
    let mut fixed = vec![[false; 6]; fe.nodes.len()];
    for s in fe.supports.iter().filter(|s| used[s.node]) {
        for d in 0..6 {
            fixed[s.node][d] |= s.fixed[d];
        }
    }
    out.push_str("]\n\n# (tag, ux, uy, uz, rx, ry, rz): 1 = fixed");
    if flat {
        out.push_str(" (ux, uy, rz everywhere: the model is a flat grillage solved in uz, rx, ry)");
    }
    out.push_str("\nFIXES = [\n");
    let mut n_free = 0;
    for i in (0..fe.nodes.len()).filter(|&i| used[i]) {
        let mut f = fixed[i];
        if flat {
            f[0] = true;
            f[1] = true;
            f[5] = true;
        }
        n_free += f.iter().filter(|x| !**x).count();
        if f.iter().any(|x| *x) {
            let flags: Vec<&str> = f.iter().map(|x| if *x { "1" } else { "0" }).collect();
            let _ = writeln!(out, "    ({}, {}),", i + 1, flags.join(", "));
        }
    }
    n_free
}

/// The geometric transformations (one per distinct vecxz) and the elastic beam-columns.
fn write_members(out: &mut String, bridge: &Bridge) {
    let mut transforms: Vec<[f64; 3]> = Vec::new();
    let mut elements = String::new();
    for e in &bridge.fe.elements {
        let t = match transforms.iter().position(|v| *v == e.vecxz) {
            Some(k) => k,
            None => {
                transforms.push(e.vecxz);
                transforms.len() - 1
            }
        };
        let s = &e.section;
        let _ = writeln!(
            elements,
            "    ({}, {}, {}, {}, {}, {}, {}, {}, {}, {}, {}),  # {}",
            e.id + 1,
            e.nodes[0] + 1,
            e.nodes[1] + 1,
            py(s.a),
            py(s.e),
            py(s.g),
            py(s.j),
            py(s.iy),
            py(s.iz),
            t + 1,
            py(s.mass_per_length),
            e.group
        );
    }
    out.push_str("]\n\n# (tag, vecxz x, y, z) of geomTransf Linear\nTRANSFORMS = [\n");
    for (k, v) in transforms.iter().enumerate() {
        let _ = writeln!(
            out,
            "    ({}, {}, {}, {}),",
            k + 1,
            py(v[0]),
            py(v[1]),
            py(v[2])
        );
    }
    out.push_str("]\n\n# elasticBeamColumn (tag, node i, node j, A, E, G, J, Iy, Iz, transf, mass per length)\nELEMENTS = [\n");
    out.push_str(&elements);
}

fn write_rotational_mass(out: &mut String, rot_mass: &[[f64; 3]], used: &[bool]) {
    out.push_str("]\n\n# Nodal rotational mass (tag, rx, ry, rz) in kg·m² that completes the element mass\n# to bridgebounds' (see the docstring)\nNODAL_ROTATIONAL_MASS = [\n");
    for (i, m) in rot_mass.iter().enumerate().filter(|(i, _)| used[*i]) {
        if m.iter().any(|v| *v != 0.0) {
            let _ = writeln!(
                out,
                "    ({}, {}, {}, {}),",
                i + 1,
                py(m[0]),
                py(m[1]),
                py(m[2])
            );
        }
    }
}

fn write_midspan_nodes(out: &mut String, bridge: &Bridge) {
    let fe = &bridge.fe;
    out.push_str("]\n\n# Girder midspan nodes per span (the node nearest x = span start + L/2)\nMIDSPAN_NODES = {\n");
    for span in &bridge.spans {
        let xm = span.x_start + 0.5 * span.length;
        let tags: Vec<String> = span
            .girders
            .iter()
            .filter_map(|g| {
                g.nodes
                    .iter()
                    .min_by(|a, b| {
                        (fe.nodes[**a].xyz[0] - xm)
                            .abs()
                            .total_cmp(&(fe.nodes[**b].xyz[0] - xm).abs())
                    })
                    .map(|n| (n + 1).to_string())
            })
            .collect();
        let _ = writeln!(out, "    {}: [{}],", span.number, tags.join(", "));
    }
}

/// Mass form, Rayleigh coefficients and the eigen solver suited to the model's size.
fn write_settings(out: &mut String, bridge: &Bridge, (alpha, beta): (f64, f64), n_free: usize) {
    let _ = write!(
        out,
        "}}\n\nMASS_FLAGS = [{}]\nRAYLEIGH_ALPHA = {}\nRAYLEIGH_BETA = {}\nEIGEN_SOLVER = \"{}\"\n",
        if bridge.fe.mass_form == MassForm::Consistent {
            "\"-cMass\""
        } else {
            ""
        },
        py(alpha),
        py(beta),
        if n_free <= DENSE_EIGEN_DOFS {
            "-fullGenLapack"
        } else {
            "-genBandArpack"
        }
    );
}

fn write_header(out: &mut String, bridge: &Bridge, flat: bool) {
    let form = match bridge.fe.mass_form {
        MassForm::Consistent => "consistent (-cMass); the torsional inertia beyond m*J/A per length is nodal rotational mass",
        MassForm::Lumped => "lumped (OpenSees' m*L/2 on the translations); every rotational term is nodal rotational mass",
    };
    let _ = write!(
        out,
        r#"#!/usr/bin/env python3
"""OpenSeesPy model of the bridge "{name}", written by bridgebounds {version}
(`bridgebounds model export --opensees`).

Units m, N, kg, s; z up. Members are elasticBeamColumn with geomTransf Linear (local y =
vecxz x local x, local z = x x y; Iy about local y). Mass: {form}.{flat}
Damping: Rayleigh, C = alpha*M + beta*K.

    python3 model.py [--modes N]   prints the N lowest natural frequencies (Hz) as JSON.

As a module: build() defines the model, add_recorders(directory) the midspan recorders
(vertical displacement uz of every girder's midspan node, one file per span), frequencies(n)
runs the eigen analysis.
"""
import json
import math
import sys

"#,
        name = bridge.name.replace('"', "'"),
        version = env!("CARGO_PKG_VERSION"),
        flat = if flat {
            "\nThe grillage is flat: in-plane DOFs (ux, uy, rz) are fixed, as bridgebounds leaves them out."
        } else {
            ""
        },
    );
}

const SCRIPT_BODY: &str = r#"

def _import_opensees():
    """openseespy, preloading the wheel's own BLAS where its LAPACK does not find it."""
    try:
        import openseespy.opensees as ops
        return ops
    except (ImportError, OSError, RuntimeError):
        import ctypes
        import importlib.util
        import os
        spec = importlib.util.find_spec("openseespylinux")
        if spec is None or spec.origin is None:
            raise
        lib = os.path.join(os.path.dirname(spec.origin), "lib")
        for name in ("libquadmath.so.0", "libgfortran.so.4", "libblas.so.3"):
            path = os.path.join(lib, name)
            if os.path.exists(path):
                ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
        import openseespy.opensees as ops
        return ops


ops = _import_opensees()


def build():
    """Defines the model in a fresh OpenSees domain."""
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    for tag, x, y, z in NODES:
        ops.node(tag, x, y, z)
    for tag, *fix in FIXES:
        ops.fix(tag, *fix)
    for tag, vx, vy, vz in TRANSFORMS:
        ops.geomTransf("Linear", tag, vx, vy, vz)
    for tag, i, j, a, e, g, jx, iy, iz, transf, m in ELEMENTS:
        ops.element("elasticBeamColumn", tag, i, j, a, e, g, jx, iy, iz, transf,
                    "-mass", m, *MASS_FLAGS)
    for tag, rx, ry, rz in NODAL_ROTATIONAL_MASS:
        ops.mass(tag, 0.0, 0.0, 0.0, rx, ry, rz)
    ops.rayleigh(RAYLEIGH_ALPHA, RAYLEIGH_BETA, 0.0, 0.0)


def add_recorders(directory="."):
    """Vertical displacement (uz) at the girder midspans, one file per span."""
    for span, tags in MIDSPAN_NODES.items():
        ops.recorder("Node", "-file", f"{directory}/midspan_uz_span{span}.out", "-time",
                     "-node", *tags, "-dof", 3, "disp")


def frequencies(n):
    """The n lowest natural frequencies (Hz)."""
    return [math.sqrt(max(lam, 0.0)) / (2.0 * math.pi) for lam in ops.eigen(EIGEN_SOLVER, n)]


if __name__ == "__main__":
    n = 10
    if len(sys.argv) == 3 and sys.argv[1] == "--modes":
        n = int(sys.argv[2])
    elif len(sys.argv) != 1:
        sys.exit("usage: model.py [--modes N]")
    build()
    print(json.dumps({"frequencies_hz": frequencies(n)}))
"#;
