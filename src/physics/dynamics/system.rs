//! The bridge as the time stepper sees it: free DOFs, constant matrices, the banded factor of
//! K, the retained modes with their damping, shape functions at a point of the deck, and
//! linear response functionals (deflection, bending moment, strain) with their
//! static-correction data.
//!
//! Why modal with a static correction: the bridge matrices never change during a crossing,
//! so in mass-normalised modal coordinates the bridge block of the Newmark matrix is
//! diagonal, and each step only has to deal with the few tyres on the deck (a Schur
//! complement of size ≤ number of tyres, see `vbi`). Truncating the modes loses the
//! quasi-static response of the high modes, which matters for bending moments; the
//! mode-acceleration correction d = Φq + (K⁻¹ − ΦΩ⁻²Φᵀ) f(t) restores it exactly for the
//! static part, at the price of one banded solve per response, done once.

use crate::model::banded::{BandCholesky, SymBand};
use crate::model::bridge::{Bridge, Span};
use crate::model::fe::DofMap;
use crate::model::modes::{modes_below, rayleigh_coefficients, Modes, ModesError};
use nalgebra::DVector;

/// How many modes the dynamic solution keeps.
#[derive(Clone, Debug)]
pub struct ModalOptions {
    /// Keep modes up to this frequency (Hz).
    pub max_frequency_hz: f64,
    /// … and at most this many.
    pub max_modes: usize,
    /// Add the mode-acceleration static correction to the responses.
    pub static_correction: bool,
}

impl Default for ModalOptions {
    fn default() -> Self {
        ModalOptions {
            max_frequency_hz: 100.0,
            max_modes: 80,
            static_correction: true,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SystemError {
    #[error("bridge model: {0}")]
    Fe(#[from] crate::model::fe::FeError),
    #[error("bridge modes: {0}")]
    Modes(#[from] ModesError),
    #[error("bridge stiffness: {0}")]
    Stiffness(crate::model::banded::NotPositiveDefinite),
    #[error("{0}")]
    Response(String),
}

/// A linear combination of free DOFs: Σ w·d[eq].
#[derive(Clone, Debug, Default)]
pub struct Functional {
    pub terms: Vec<(usize, f64)>,
}

impl Functional {
    pub fn eval(&self, d: &[f64]) -> f64 {
        self.terms.iter().map(|&(i, w)| w * d[i]).sum()
    }

    /// Φᵀ c: the functional in modal coordinates.
    pub fn modal(&self, modes: &Modes) -> DVector<f64> {
        let mut out = DVector::zeros(modes.len());
        for &(i, w) in &self.terms {
            for j in 0..modes.len() {
                out[j] += w * modes.shapes[(i, j)];
            }
        }
        out
    }

    fn to_dense(&self, n: usize) -> Vec<f64> {
        let mut v = vec![0.0; n];
        for &(i, w) in &self.terms {
            v[i] += w;
        }
        v
    }

    fn add_scaled(&mut self, other: &Functional, s: f64) {
        for &(i, w) in &other.terms {
            self.terms.push((i, w * s));
        }
    }
}

/// What a response measures.
#[derive(Clone, Debug, PartialEq)]
pub enum ResponseKind {
    /// Vertical displacement (m, up positive) at a point of the deck.
    Deflection,
    /// Sagging bending moment of a girder (N·m).
    Moment,
    /// Bottom-fibre bending strain of a girder (m/m, tension positive).
    Strain,
}

impl ResponseKind {
    pub fn unit(&self) -> &'static str {
        match self {
            ResponseKind::Deflection => "m",
            ResponseKind::Moment => "N·m",
            ResponseKind::Strain => "m/m",
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            ResponseKind::Deflection => "deflection",
            ResponseKind::Moment => "moment",
            ResponseKind::Strain => "strain",
        }
    }
}

/// Where a response is taken: girder `girder` (numbered from the deck's y = 0 edge, from 1) of
/// span `span` (from 1), at `x_fraction` of the span.
#[derive(Clone, Debug, PartialEq)]
pub struct ResponseLocation {
    pub span: usize,
    pub girder: usize,
    pub x_fraction: f64,
}

/// A response ready for recovery.
#[derive(Clone, Debug)]
pub struct ResponseSpec {
    pub name: String,
    pub kind: ResponseKind,
    pub location: ResponseLocation,
    pub functional: Functional,
}

/// A point load's shape vector over free DOFs (≤ 16 terms).
#[derive(Clone, Copy, Debug)]
pub struct PointShape {
    pub eqs: [usize; 16],
    pub w: [f64; 16],
    pub len: usize,
}

impl PointShape {
    fn empty() -> Self {
        PointShape {
            eqs: [0; 16],
            w: [0.0; 16],
            len: 0,
        }
    }

    fn push(&mut self, eq: Option<usize>, w: f64) {
        if let Some(e) = eq {
            if w != 0.0 {
                self.eqs[self.len] = e;
                self.w[self.len] = w;
                self.len += 1;
            }
        }
    }

    pub fn iter(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        (0..self.len).map(|i| (self.eqs[i], self.w[i]))
    }

    pub fn dot(&self, d: &[f64]) -> f64 {
        self.iter().map(|(i, w)| w * d[i]).sum()
    }
}

/// The bridge, precomputed for time stepping.
pub struct BridgeSystem {
    pub bridge: Bridge,
    pub map: DofMap,
    pub stiffness: SymBand,
    pub mass: SymBand,
    pub k_factor: BandCholesky,
    /// Retained modes.
    pub modes: Modes,
    /// Modal damping coefficients c_j = α + β ω_j² (so the modal equation is q̈ + c q̇ + ω² q).
    pub modal_damping: Vec<f64>,
    pub rayleigh_alpha: f64,
    pub rayleigh_beta: f64,
    pub options: ModalOptions,
}

/// Half waves along the span's girder line with the largest vertical motion.
fn longitudinal_half_waves(span: &Span, uz: &dyn Fn(usize) -> f64, tol: f64) -> usize {
    let gline = span
        .girders
        .iter()
        .max_by(|a, b| {
            let sa: f64 = a.nodes.iter().map(|&n| uz(n).powi(2)).sum();
            let sb: f64 = b.nodes.iter().map(|&n| uz(n).powi(2)).sum();
            sa.total_cmp(&sb)
        })
        .expect("a span has at least one girder line");
    let along: Vec<f64> = gline.nodes.iter().map(|&n| uz(n)).collect();
    sign_changes(&along, tol) + 1
}

/// Nodal lines across the span's cross-section with the largest vertical motion (0 for a
/// single girder line).
fn transverse_nodal_lines(span: &Span, uz: &dyn Fn(usize) -> f64, tol: f64) -> usize {
    if span.girders.len() < 2 {
        return 0;
    }
    let (mut bi, mut bv) = (0, -1.0);
    for i in 0..span.girders[0].nodes.len() {
        let s: f64 = span.girders.iter().map(|g| uz(g.nodes[i]).powi(2)).sum();
        if s > bv {
            bv = s;
            bi = i;
        }
    }
    let across: Vec<f64> = span.girders.iter().map(|g| uz(g.nodes[bi])).collect();
    sign_changes(&across, tol)
}

/// Counts sign changes of a sequence, ignoring entries below `tol`.
fn sign_changes(v: &[f64], tol: f64) -> usize {
    let mut last = 0.0f64;
    let mut n = 0;
    for &x in v {
        if x.abs() <= tol {
            continue;
        }
        if last != 0.0 && x.signum() != last.signum() {
            n += 1;
        }
        last = x;
    }
    n
}

/// A mode described the way a bridge engineer reads it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ModeDescription {
    pub frequency_hz: f64,
    /// "vertical bending", "torsion", "transverse bending", "local".
    pub family: String,
    /// Longitudinal half-waves on the span where the mode is largest.
    pub longitudinal_half_waves: usize,
    /// Sign changes across the girders.
    pub transverse_nodal_lines: usize,
    pub span: usize,
}

impl BridgeSystem {
    pub fn new(bridge: Bridge, options: ModalOptions) -> Result<BridgeSystem, SystemError> {
        bridge.fe.validate()?;
        let flat = bridge.fe.is_flat_grillage();
        let map = bridge.fe.dof_map(flat)?;
        let (stiffness, mass) = bridge.fe.assemble(&map);
        let k_factor = stiffness.cholesky().map_err(SystemError::Stiffness)?;
        let count = options.max_modes.min(map.n_free).max(1);
        let cut_off = (2.0 * std::f64::consts::PI * options.max_frequency_hz).powi(2);
        let modes = modes_below(&stiffness, &mass, cut_off, count)?;
        let mut sys = BridgeSystem {
            bridge,
            map,
            stiffness,
            mass,
            k_factor,
            modes,
            modal_damping: vec![],
            rayleigh_alpha: 0.0,
            rayleigh_beta: 0.0,
            options,
        };
        let (f1, f2) = match sys.bridge.damping.frequencies_hz {
            Some(f) => (f[0], f[1]),
            None => sys.reference_bending_frequencies(),
        };
        let (a, b) = rayleigh_coefficients(
            sys.bridge.damping.ratio,
            2.0 * std::f64::consts::PI * f1,
            2.0 * std::f64::consts::PI * f2,
        );
        sys.rayleigh_alpha = a;
        sys.rayleigh_beta = b;
        sys.modal_damping = sys.modes.eigenvalues.iter().map(|l| a + b * l).collect();
        Ok(sys)
    }

    /// The same structure with other section values (a perturbed or sampled bridge), reduced
    /// on the retained modes of `base`: K_r = Φ₀ᵀKΦ₀ and M_r = Φ₀ᵀMΦ₀ are diagonalised again in
    /// that subspace (Φ = Φ₀Ψ), Rayleigh α and β are kept, and the static correction uses the
    /// new K. This is the reduced model whose parameter derivatives the sensitivity analysis
    /// computes, so Monte Carlo, finite differences and the Taylor expansion all describe the
    /// same discrete system.
    pub fn in_basis_of(bridge: Bridge, base: &BridgeSystem) -> Result<BridgeSystem, SystemError> {
        bridge.fe.validate()?;
        let map = base.map.clone();
        if bridge.fe.nodes.len() != base.bridge.fe.nodes.len()
            || bridge.fe.elements.len() != base.bridge.fe.elements.len()
        {
            return Err(SystemError::Response(
                "the bridge's structure differs from the base model".into(),
            ));
        }
        let (stiffness, mass) = bridge.fe.assemble(&map);
        let k_factor = stiffness.cholesky().map_err(SystemError::Stiffness)?;
        let phi0 = &base.modes.shapes;
        let kr = stiffness.project(phi0);
        let mr = mass.project(phi0);
        let (vals, psi) = crate::model::modes::dense_generalized(&kr, &mr)
            .ok_or(SystemError::Modes(ModesError::Mass))?;
        let modes = Modes {
            eigenvalues: vals.clone(),
            shapes: phi0 * psi,
        };
        let (a, b) = (base.rayleigh_alpha, base.rayleigh_beta);
        Ok(BridgeSystem {
            bridge,
            map,
            stiffness,
            mass,
            k_factor,
            modes,
            modal_damping: vals.iter().map(|l| a + b * l).collect(),
            rayleigh_alpha: a,
            rayleigh_beta: b,
            options: base.options.clone(),
        })
    }

    pub fn n_modes(&self) -> usize {
        self.modes.len()
    }

    /// Frequencies of the first and second vertical bending modes (Hz), for Rayleigh damping;
    /// the first two modes when the shapes do not show them.
    fn reference_bending_frequencies(&self) -> (f64, f64) {
        let desc = self.describe_modes(&self.modes);
        let first = desc
            .iter()
            .find(|d| d.family == "vertical bending" && d.longitudinal_half_waves == 1)
            .map(|d| d.frequency_hz);
        let second = desc
            .iter()
            .find(|d| d.family == "vertical bending" && d.longitudinal_half_waves == 2)
            .map(|d| d.frequency_hz);
        let f0 = self.modes.frequency_hz(0);
        let fb = if self.modes.len() > 1 {
            self.modes.frequency_hz(1)
        } else {
            4.0 * f0
        };
        match (first, second) {
            (Some(a), Some(b)) if b > a => (a, b),
            _ => (f0, if fb > f0 { fb } else { 4.0 * f0 }),
        }
    }

    /// Classifies each mode by its vertical shape: in the span that moves most, the half
    /// waves along its most moving girder line and the nodal lines across its most moving
    /// cross-section.
    pub fn describe_modes(&self, modes: &Modes) -> Vec<ModeDescription> {
        (0..modes.len())
            .map(|m| {
                let uz = |node: usize| -> f64 {
                    self.map
                        .eq(node, 2)
                        .map(|e| modes.shapes[(e, m)])
                        .unwrap_or(0.0)
                };
                let span = self.most_moving_span(&uz);
                let vertical: f64 = span
                    .girders
                    .iter()
                    .flat_map(|g| g.nodes.iter())
                    .map(|&n| uz(n).powi(2))
                    .sum();
                let max_abs = span
                    .girders
                    .iter()
                    .flat_map(|g| g.nodes.iter())
                    .map(|&n| uz(n).abs())
                    .fold(0.0, f64::max);
                let tol = 1e-3 * max_abs;
                let long = longitudinal_half_waves(span, &uz, tol);
                let trans = transverse_nodal_lines(span, &uz, tol);
                // A mode whose vertical girder motion is a negligible part of its shape is
                // pure rotation (torsion of a single girder line).
                let total: f64 = modes.shapes.column(m).iter().map(|v| v * v).sum();
                let family = if vertical <= 1e-10 * total {
                    "rotation only"
                } else {
                    match trans {
                        0 => "vertical bending",
                        1 => "torsion",
                        _ => "transverse bending",
                    }
                };
                ModeDescription {
                    frequency_hz: modes.frequency_hz(m),
                    family: family.into(),
                    longitudinal_half_waves: long,
                    transverse_nodal_lines: trans,
                    span: span.number,
                }
            })
            .collect()
    }

    /// The span with the largest vertical motion Σ uz² (the first of equals).
    fn most_moving_span(&self, uz: &dyn Fn(usize) -> f64) -> &Span {
        let mut best = (0usize, -1.0f64);
        for (si, span) in self.bridge.spans.iter().enumerate() {
            let a: f64 = span
                .girders
                .iter()
                .flat_map(|g| g.nodes.iter())
                .map(|&n| uz(n).powi(2))
                .sum();
            if a > best.1 {
                best = (si, a);
            }
        }
        &self.bridge.spans[best.0]
    }

    /// Vertical-displacement shape at deck point (x, y); None when (x, y) is not on a span.
    ///
    /// Along each girder line the Hermite cubic of the element under the point (in uz and ry,
    /// with dw/dx = −ry); across, linear interpolation between the two girder lines that
    /// bracket y; beyond the outer girders, a rigid cantilever: w = w_g + (y − y_g)·rx_g,
    /// with rx interpolated linearly along the girder.
    pub fn point_shape(&self, x: f64, y: f64) -> Option<PointShape> {
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        let span = self.bridge.span_at(x)?;
        let g = &span.girders;
        let mut shape = PointShape::empty();
        let nodes = &self.bridge.fe.nodes;
        let along = |line: &crate::model::bridge::GirderLine,
                     scale: f64,
                     rot_arm: f64,
                     shape: &mut PointShape| {
            let xs = |k: usize| nodes[line.nodes[k]].xyz[0];
            let n = line.nodes.len();
            let mut k = 0;
            while k + 2 < n && x > xs(k + 1) {
                k += 1;
            }
            let (x0, x1) = (xs(k), xs(k + 1));
            let l = x1 - x0;
            let xi = ((x - x0) / l).clamp(0.0, 1.0);
            let (a, b) = (line.nodes[k], line.nodes[k + 1]);
            let n1 = 1.0 - 3.0 * xi * xi + 2.0 * xi * xi * xi;
            let n2 = l * (xi - 2.0 * xi * xi + xi * xi * xi);
            let n3 = 3.0 * xi * xi - 2.0 * xi * xi * xi;
            let n4 = l * (-xi * xi + xi * xi * xi);
            shape.push(self.map.eq(a, 2), scale * n1);
            shape.push(self.map.eq(a, 4), -scale * n2);
            shape.push(self.map.eq(b, 2), scale * n3);
            shape.push(self.map.eq(b, 4), -scale * n4);
            if rot_arm != 0.0 {
                shape.push(self.map.eq(a, 3), scale * rot_arm * (1.0 - xi));
                shape.push(self.map.eq(b, 3), scale * rot_arm * xi);
            }
        };
        if g.len() == 1 || y <= g[0].y {
            along(&g[0], 1.0, y - g[0].y, &mut shape);
        } else if y >= g[g.len() - 1].y {
            let last = &g[g.len() - 1];
            along(last, 1.0, y - last.y, &mut shape);
        } else {
            let j = g.windows(2).position(|w| y >= w[0].y && y <= w[1].y)?;
            let eta = (y - g[j].y) / (g[j + 1].y - g[j].y);
            along(&g[j], 1.0 - eta, 0.0, &mut shape);
            along(&g[j + 1], eta, 0.0, &mut shape);
        }
        Some(shape)
    }

    /// Φᵀ N for a point shape, written into `out` (length n_modes).
    pub fn modal_shape(&self, shape: &PointShape, out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        let nm = self.modes.len();
        let phi = self.modes.shapes.as_slice(); // column-major: (i, j) at j*n + i
        let n = self.map.n_free;
        for (i, w) in shape.iter() {
            for j in 0..nm {
                out[j] += w * phi[j * n + i];
            }
        }
    }

    /// Builds a response functional.
    pub fn response(
        &self,
        kind: ResponseKind,
        loc: ResponseLocation,
    ) -> Result<ResponseSpec, SystemError> {
        let span = self
            .bridge
            .spans
            .iter()
            .find(|s| s.number == loc.span)
            .ok_or_else(|| {
                SystemError::Response(format!(
                    "span {} does not exist (the bridge has {} span(s))",
                    loc.span,
                    self.bridge.spans.len()
                ))
            })?;
        let line = span
            .girders
            .iter()
            .find(|g| g.number == loc.girder)
            .ok_or_else(|| {
                SystemError::Response(format!(
                    "girder {} does not exist (span {} has girders 1 to {})",
                    loc.girder,
                    span.number,
                    span.girders.len()
                ))
            })?;
        if !(0.0..=1.0).contains(&loc.x_fraction) {
            return Err(SystemError::Response(format!(
                "position along the span must be a fraction in [0, 1], found {}",
                loc.x_fraction
            )));
        }
        let x = span.x_start + loc.x_fraction * span.length;
        let name = format!(
            "{}{}_g{}_{:.3}",
            kind.name(),
            if self.bridge.spans.len() > 1 {
                format!("_s{}", span.number)
            } else {
                String::new()
            },
            loc.girder,
            loc.x_fraction
        );
        let functional = match kind {
            ResponseKind::Deflection => {
                let s = self.point_shape(x, line.y).expect("point on the span");
                Functional {
                    terms: s.iter().collect(),
                }
            }
            ResponseKind::Moment | ResponseKind::Strain => {
                let (m, ei) = self.moment_functional(line, x)?;
                if kind == ResponseKind::Strain {
                    let mut f = Functional::default();
                    f.add_scaled(&m, line.neutral_axis_height / ei);
                    f
                } else {
                    m
                }
            }
        };
        Ok(ResponseSpec {
            name,
            kind,
            location: loc,
            functional,
        })
    }

    /// Sagging moment at x on a girder line as a functional (Eq. 13 at element ends, linear
    /// between them), and the E·Iy of the element there.
    fn moment_functional(
        &self,
        line: &crate::model::bridge::GirderLine,
        x: f64,
    ) -> Result<(Functional, f64), SystemError> {
        let fe = &self.bridge.fe;
        let nodes = &fe.nodes;
        // Girder elements of this line, in order.
        let elem_between = |a: usize, b: usize| {
            fe.elements.iter().find(|e| {
                (e.nodes[0] == a && e.nodes[1] == b) || (e.nodes[0] == b && e.nodes[1] == a)
            })
        };
        let n = line.nodes.len();
        let xs: Vec<f64> = line.nodes.iter().map(|&k| nodes[k].xyz[0]).collect();
        // End moments: sagging at end i = (k d)[ry_i]; at end j = −(k d)[ry_j].
        let end_moment = |k: usize, at_j: bool| -> Result<(Functional, f64), SystemError> {
            let (a, b) = (line.nodes[k], line.nodes[k + 1]);
            let e = elem_between(a, b).ok_or_else(|| {
                SystemError::Response(format!("no element between nodes {a} and {b}"))
            })?;
            let (ke, _) = fe.element_matrices(e);
            let eqs = fe.element_eqs(e, &self.map);
            // Orientation: the row of the end at node a (left) or b (right).
            let left_is_i = e.nodes[0] == a;
            let (row, sign) = match (at_j, left_is_i) {
                (false, true) => (4, 1.0),
                (true, true) => (10, -1.0),
                (false, false) => (10, -1.0),
                (true, false) => (4, 1.0),
            };
            let mut f = Functional::default();
            for c in 0..12 {
                if let Some(eq) = eqs[c] {
                    let v = sign * ke[(row, c)];
                    if v != 0.0 {
                        f.terms.push((eq, v));
                    }
                }
            }
            Ok((f, e.section.e * e.section.iy))
        };
        let mut k = 0;
        while k + 2 < n && x > xs[k + 1] {
            k += 1;
        }
        let l = xs[k + 1] - xs[k];
        let xi = ((x - xs[k]) / l).clamp(0.0, 1.0);
        let tol = 1e-6;
        let mut f = Functional::default();
        let ei;
        if xi < tol && k > 0 {
            // at an interior node: the mean of the two adjacent element ends
            let (fl, e1) = end_moment(k - 1, true)?;
            let (fr, e2) = end_moment(k, false)?;
            f.add_scaled(&fl, 0.5);
            f.add_scaled(&fr, 0.5);
            ei = 0.5 * (e1 + e2);
        } else if xi > 1.0 - tol && k + 2 < n {
            let (fl, e1) = end_moment(k, true)?;
            let (fr, e2) = end_moment(k + 1, false)?;
            f.add_scaled(&fl, 0.5);
            f.add_scaled(&fr, 0.5);
            ei = 0.5 * (e1 + e2);
        } else {
            let (fi, e1) = end_moment(k, false)?;
            let (fj, _) = end_moment(k, true)?;
            f.add_scaled(&fi, 1.0 - xi);
            f.add_scaled(&fj, xi);
            ei = e1;
        }
        Ok((f, ei))
    }

    /// Static-correction data of a response: (Φᵀc, Φᵀc/ω², K⁻¹c).
    pub fn correction_data(&self, f: &Functional) -> (DVector<f64>, DVector<f64>, Vec<f64>) {
        let modal = f.modal(&self.modes);
        let flex = DVector::from_iterator(
            modal.len(),
            modal
                .iter()
                .zip(&self.modes.eigenvalues)
                .map(|(c, l)| c / l),
        );
        let mut z = f.to_dense(self.map.n_free);
        self.k_factor.solve_in_place(&mut z);
        (modal, flex, z)
    }

    /// Static displacement under point loads (x, y, downward force N), all free DOFs.
    pub fn static_displacement(&self, loads: &[(f64, f64, f64)]) -> Result<Vec<f64>, SystemError> {
        let mut f = vec![0.0; self.map.n_free];
        for &(x, y, p) in loads {
            let s = self.point_shape(x, y).ok_or_else(|| {
                SystemError::Response(format!("load at x = {x} m, y = {y} m is not on a span"))
            })?;
            for (i, w) in s.iter() {
                f[i] -= p * w;
            }
        }
        self.k_factor.solve_in_place(&mut f);
        Ok(f)
    }
}
