//! Natural frequencies and mass-normalised mode shapes of K φ = ω² M φ.
//!
//! Small models (a few hundred DOFs) are solved densely (Cholesky of M, symmetric
//! eigen-decomposition); larger ones by faer's Krylov–Schur partial eigen solver on the
//! shift-invert operator (faer's sparse Cholesky of K), and the result is proved complete by
//! a Sturm sequence count (the inertia of K − σM). The solver only sees matrices: which DOF
//! is which is the caller's business.

use crate::model::banded::{BandCholesky, NotPositiveDefinite, SymBand};
use nalgebra::{DMatrix, DVector};

/// Dense path below this many DOFs.
const DENSE_LIMIT: usize = 700;

#[derive(Debug, thiserror::Error)]
pub enum ModesError {
    #[error("stiffness matrix: {0}")]
    Stiffness(NotPositiveDefinite),
    #[error("mass matrix is not positive definite (a degree of freedom without mass)")]
    Mass,
    #[error("the Krylov–Schur eigen solver converged on only {0} modes")]
    NoConvergence(usize),
    #[error("the Sturm sequence check found {sturm} eigenvalues below {below_hz:.3} Hz where the eigen solver found {found}: a mode was missed")]
    Missed {
        below_hz: f64,
        found: usize,
        sturm: usize,
    },
    #[error("sparse factorisation: {0}")]
    Sparse(String),
}

/// Modes sorted by frequency; `shapes` has one mass-normalised column per mode.
#[derive(Clone, Debug)]
pub struct Modes {
    /// ω² (rad²/s²).
    pub eigenvalues: Vec<f64>,
    pub shapes: DMatrix<f64>,
}

impl Modes {
    pub fn len(&self) -> usize {
        self.eigenvalues.len()
    }

    pub fn is_empty(&self) -> bool {
        self.eigenvalues.is_empty()
    }

    pub fn omega(&self, i: usize) -> f64 {
        self.eigenvalues[i].sqrt()
    }

    pub fn frequency_hz(&self, i: usize) -> f64 {
        self.omega(i) / (2.0 * std::f64::consts::PI)
    }

    /// Keeps the first `n` modes.
    pub fn truncated(&self, n: usize) -> Modes {
        let n = n.min(self.len());
        Modes {
            eigenvalues: self.eigenvalues[..n].to_vec(),
            shapes: self.shapes.columns(0, n).into_owned(),
        }
    }
}

/// Solves the small dense generalised problem A x = λ B x (B SPD); ascending, B-normalised.
pub fn dense_generalized(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Option<(Vec<f64>, DMatrix<f64>)> {
    let chol = b.clone().cholesky()?;
    let l = chol.l();
    let linv = l.clone().try_inverse()?;
    let mut c = &linv * a * linv.transpose();
    // symmetrise against round-off
    let ct = c.transpose();
    c = (c + ct) * 0.5;
    let eig = nalgebra::SymmetricEigen::new(c);
    let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let vals: Vec<f64> = order.iter().map(|&i| eig.eigenvalues[i]).collect();
    let y = DMatrix::from_fn(a.nrows(), order.len(), |r, c| {
        eig.eigenvectors[(r, order[c])]
    });
    let x = linv.transpose() * y;
    Some((vals, x))
}

/// The lowest `count` modes of (K, M).
pub fn lowest_modes(k: &SymBand, m: &SymBand, count: usize) -> Result<Modes, ModesError> {
    let n = k.size();
    let count = count.min(n);
    if n <= DENSE_LIMIT {
        // Check K first so that a mechanism is reported as such.
        k.cholesky().map_err(ModesError::Stiffness)?;
        let (vals, vecs) =
            dense_generalized(&k.to_dense(), &m.to_dense()).ok_or(ModesError::Mass)?;
        return Ok(Modes {
            eigenvalues: vals[..count].to_vec(),
            shapes: vecs.columns(0, count).into_owned(),
        });
    }
    krylov_schur(k, m, count)
}

/// The shift-invert operator of the generalised problem in a symmetric form: with
/// M = L Lᵀ, C = Lᵀ K⁻¹ L has the eigenvalues 1/λ (scaled by `scale` to order one, because the
/// Krylov–Schur tolerance is absolute) and the vectors z = Lᵀ φ, so the largest of C are the
/// lowest modes. K⁻¹ is faer's sparse (supernodal, fill-reducing) Cholesky.
struct ShiftInvert<'a> {
    k: faer::sparse::linalg::solvers::Llt<usize, f64>,
    m: &'a BandCholesky,
    scale: f64,
}

impl std::fmt::Debug for ShiftInvert<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ShiftInvert(n = {})", self.m.size())
    }
}

impl ShiftInvert<'_> {
    fn apply_col(&self, x: &[f64], y: &mut [f64]) {
        use faer::linalg::solvers::Solve;
        let n = x.len();
        let mut t = faer::Mat::<f64>::zeros(n, 1);
        self.m.mul_l(x, t.col_mut(0).try_as_col_major_mut().unwrap().as_slice_mut());
        self.k.solve_in_place(t.as_mut());
        self.m.mul_lt(t.col(0).try_as_col_major().unwrap().as_slice(), y);
        y.iter_mut().for_each(|v| *v *= self.scale);
    }
}

impl faer::matrix_free::LinOp<f64> for ShiftInvert<'_> {
    fn apply_scratch(&self, _rhs_ncols: usize, _par: faer::Par) -> faer::dyn_stack::StackReq {
        faer::dyn_stack::StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.m.size()
    }
    fn ncols(&self) -> usize {
        self.m.size()
    }
    fn apply(
        &self,
        mut out: faer::MatMut<'_, f64>,
        rhs: faer::MatRef<'_, f64>,
        _par: faer::Par,
        _stack: &mut faer::dyn_stack::MemStack,
    ) {
        let n = self.m.size();
        let (mut x, mut y) = (vec![0.0; n], vec![0.0; n]);
        for c in 0..rhs.ncols() {
            for (i, v) in x.iter_mut().enumerate() {
                *v = rhs[(i, c)];
            }
            self.apply_col(&x, &mut y);
            for (i, v) in y.iter().enumerate() {
                out[(i, c)] = *v;
            }
        }
    }
    fn conj_apply(
        &self,
        out: faer::MatMut<'_, f64>,
        rhs: faer::MatRef<'_, f64>,
        par: faer::Par,
        stack: &mut faer::dyn_stack::MemStack,
    ) {
        self.apply(out, rhs, par, stack)
    }
}

/// K in faer's sparse format (lower triangle), the band's structural zeros dropped.
fn sparse_lower(k: &SymBand) -> Result<faer::sparse::SparseColMat<usize, f64>, ModesError> {
    let n = k.size();
    let mut t = Vec::new();
    for i in 0..n {
        for j in i.saturating_sub(k.bandwidth())..=i {
            let v = k.get(i, j);
            if v != 0.0 {
                t.push(faer::sparse::Triplet::new(i, j, v));
            }
        }
    }
    faer::sparse::SparseColMat::try_new_from_triplets(n, n, &t)
        .map_err(|e| ModesError::Sparse(format!("{e:?}")))
}

/// The lowest `count` modes by Krylov–Schur on the shift-invert operator (faer), checked by
/// a Sturm sequence count: the number of eigenvalues below a shift between the last mode
/// returned and the next one must equal the number of modes returned below it, which proves
/// that no mode was missed.
fn krylov_schur(k: &SymBand, m: &SymBand, count: usize) -> Result<Modes, ModesError> {
    let n = k.size();
    let mf = m.cholesky().map_err(|_| ModesError::Mass)?;
    let kf = sparse_lower(k)?
        .sp_cholesky(faer::Side::Lower)
        .map_err(|_| match k.cholesky() {
            Err(e) => ModesError::Stiffness(e),
            Ok(_) => ModesError::Sparse("sparse Cholesky of K failed".into()),
        })?;
    // One more pair than asked, for the Sturm shift between the last and the next.
    let want = (count + 1).min(n);
    let start: Vec<f64> = (0..n).map(|i| m.get(i, i).sqrt()).collect();
    let mut op = ShiftInvert { k: kf, m: &mf, scale: 1.0 };
    let mut probe = vec![0.0; n];
    op.apply_col(&start, &mut probe);
    let norm2: f64 = start.iter().map(|v| v * v).sum();
    let rayleigh: f64 = start.iter().zip(&probe).map(|(a, b)| a * b).sum::<f64>() / norm2;
    op.scale = 1.0 / rayleigh.max(f64::MIN_POSITIVE);
    let (vals, z) = partial_eigen(&op, &start, want)?;
    // λ = scale / θ; the largest θ first, so ascending λ.
    let mut order: Vec<usize> = (0..vals.len()).collect();
    order.sort_by(|&a, &b| vals[b].total_cmp(&vals[a]));
    let mut eigenvalues = Vec::with_capacity(want);
    let mut shapes = DMatrix::<f64>::zeros(n, want);
    for (c, &o) in order.iter().enumerate() {
        eigenvalues.push(op.scale / vals[o]);
        let mut phi: Vec<f64> = (0..n).map(|i| z[(i, o)]).collect();
        mf.solve_lt_in_place(&mut phi);
        shapes.column_mut(c).copy_from_slice(&phi);
    }
    sturm_check(k, m, &eigenvalues, count)?;
    let keep = count.min(eigenvalues.len());
    Ok(Modes {
        eigenvalues: eigenvalues[..keep].to_vec(),
        shapes: shapes.columns(0, keep).into_owned(),
    })
}

/// faer's partial self-adjoint eigen solver: the `want` largest eigenpairs of `op`.
fn partial_eigen(
    op: &ShiftInvert,
    start: &[f64],
    want: usize,
) -> Result<(Vec<f64>, faer::Mat<f64>), ModesError> {
    use faer::matrix_free::eigen::{
        partial_self_adjoint_eigen, partial_self_adjoint_eigen_scratch, PartialEigenParams,
    };
    let n = start.len();
    let params = PartialEigenParams::default();
    let mut vecs = faer::Mat::<f64>::zeros(n, want);
    let mut vals = vec![0.0; want];
    let v0 = faer::Col::<f64>::from_fn(n, |i| start[i]);
    let mut mem = faer::dyn_stack::MemBuffer::new(partial_self_adjoint_eigen_scratch(
        op,
        want,
        faer::Par::Seq,
        params,
    ));
    let info = partial_self_adjoint_eigen(
        vecs.as_mut(),
        &mut vals,
        op,
        v0.as_ref(),
        1e-13,
        faer::Par::Seq,
        faer::dyn_stack::MemStack::new(&mut mem),
        params,
    );
    if info.n_converged_eigen < want {
        return Err(ModesError::NoConvergence(info.n_converged_eigen));
    }
    Ok((vals, vecs))
}

/// Sylvester's inertia of K − σM at a shift above the `count`-th eigenvalue: as many
/// eigenvalues below it as were found, or a mode was missed.
fn sturm_check(
    k: &SymBand,
    m: &SymBand,
    eigenvalues: &[f64],
    count: usize,
) -> Result<(), ModesError> {
    let last = eigenvalues[count.min(eigenvalues.len()) - 1];
    let next = eigenvalues.get(count).copied();
    // between the last returned and the next one when they are apart, else just above both
    let mut sigma = match next {
        Some(nx) if nx > last * (1.0 + 1e-6) => 0.5 * (last + nx),
        Some(nx) => nx * (1.0 + 1e-6),
        None => last * (1.0 + 1e-6),
    };
    for _ in 0..8 {
        if let Some(below) = k.count_below(m, sigma) {
            let found = eigenvalues.iter().filter(|l| **l < sigma).count();
            if below != found {
                return Err(ModesError::Missed {
                    below_hz: sigma.sqrt() / (2.0 * std::f64::consts::PI),
                    found,
                    sturm: below,
                });
            }
            return Ok(());
        }
        sigma *= 1.0 + 1e-7;
    }
    Err(ModesError::Sparse("no shift for the Sturm sequence check".into()))
}

/// Rayleigh coefficients (α, β) giving damping ratio ξ at circular frequencies ω1, ω2.
pub fn rayleigh_coefficients(ratio: f64, w1: f64, w2: f64) -> (f64, f64) {
    let alpha = 2.0 * ratio * w1 * w2 / (w1 + w2);
    let beta = 2.0 * ratio / (w1 + w2);
    (alpha, beta)
}

/// Modal participation of a shape in a set of DOFs: Σ φ_i² over `dofs` / Σ φ² (0..1).
pub fn participation(shape: &DVector<f64>, dofs: &[usize]) -> f64 {
    let total: f64 = shape.iter().map(|v| v * v).sum();
    if total == 0.0 {
        return 0.0;
    }
    dofs.iter().map(|&i| shape[i] * shape[i]).sum::<f64>() / total
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain of springs and masses, long enough to take the Krylov–Schur path.
    fn chain(n: usize) -> (SymBand, SymBand) {
        let mut k = SymBand::zeros(n, 1);
        let mut m = SymBand::zeros(n, 1);
        for i in 0..n {
            k.add(i, i, 2.0);
            if i + 1 < n {
                k.add(i + 1, i, -1.0);
            }
            m.add(i, i, 1.0);
        }
        (k, m)
    }

    #[test]
    fn krylov_schur_matches_closed_form_chain() {
        // Fixed–fixed chain: λ_j = 2 − 2 cos(jπ/(n+1)).
        let n = 900;
        let (k, m) = chain(n);
        let modes = lowest_modes(&k, &m, 6).unwrap();
        for j in 0..6 {
            let exact = 2.0 - 2.0 * ((j + 1) as f64 * std::f64::consts::PI / (n + 1) as f64).cos();
            assert!(
                ((modes.eigenvalues[j] - exact) / exact).abs() < 1e-8,
                "mode {j}: {} vs {exact}",
                modes.eigenvalues[j]
            );
        }
        // mass-normalised
        let phi = modes.shapes.column(0);
        assert!((phi.dot(&phi) - 1.0).abs() < 1e-9);
    }

    /// A bar of n interior nodes with the consistent mass of linear elements:
    /// K = tridiag(−1, 2, −1), M = tridiag(1, 4, 1)/6, λ_j = 6(1 − cos θ)/(2 + cos θ),
    /// θ = jπ/(n+1), φ_i ∝ sin(iθ).
    fn consistent_bar(n: usize) -> (SymBand, SymBand) {
        let (k, _) = chain(n);
        let mut m = SymBand::zeros(n, 1);
        for i in 0..n {
            m.add(i, i, 4.0 / 6.0);
            if i + 1 < n {
                m.add(i + 1, i, 1.0 / 6.0);
            }
        }
        (k, m)
    }

    #[test]
    fn krylov_schur_matches_the_closed_form_of_a_consistent_mass_bar() {
        let n = 3000;
        let (k, m) = consistent_bar(n);
        let modes = lowest_modes(&k, &m, 20).unwrap();
        assert_eq!(modes.len(), 20);
        for j in 0..20 {
            let th = (j + 1) as f64 * std::f64::consts::PI / (n + 1) as f64;
            let exact = 6.0 * (1.0 - th.cos()) / (2.0 + th.cos());
            assert!(
                ((modes.eigenvalues[j] - exact) / exact).abs() < 1e-9,
                "mode {j}: {} vs {exact}",
                modes.eigenvalues[j]
            );
            // mass-normalised, and the shape of the closed form
            let phi = modes.shapes.column(j);
            let mut mphi = vec![0.0; n];
            m.mul_vec(phi.as_slice(), &mut mphi);
            let norm: f64 = phi.iter().zip(&mphi).map(|(a, b)| a * b).sum();
            assert!((norm - 1.0).abs() < 1e-9, "mode {j}: φᵀMφ = {norm}");
            let exact_shape: Vec<f64> = (0..n).map(|i| ((i + 1) as f64 * th).sin()).collect();
            let dot: f64 = exact_shape.iter().zip(&mphi).map(|(a, b)| a * b).sum();
            let mut me = vec![0.0; n];
            m.mul_vec(&exact_shape, &mut me);
            let ee: f64 = exact_shape.iter().zip(&me).map(|(a, b)| a * b).sum();
            assert!((dot.abs() / ee.sqrt() - 1.0).abs() < 1e-8, "mode {j} shape");
        }
    }

    #[test]
    fn sturm_check_detects_a_missed_mode() {
        let n = 800;
        let (k, m) = consistent_bar(n);
        let modes = lowest_modes(&k, &m, 6).unwrap();
        let mut missing = modes.eigenvalues.clone();
        missing.remove(2);
        missing.push(modes.eigenvalues[5] * 1.001);
        match sturm_check(&k, &m, &missing, 5) {
            Err(ModesError::Missed { found, sturm, .. }) => assert_eq!((found, sturm), (5, 6)),
            other => panic!("expected a missed mode, got {other:?}"),
        }
        assert!(sturm_check(&k, &m, &modes.eigenvalues, 5).is_ok());
    }

    #[test]
    fn dense_matches_closed_form_chain() {
        let n = 50;
        let (k, m) = chain(n);
        let modes = lowest_modes(&k, &m, 3).unwrap();
        let exact = 2.0 - 2.0 * (std::f64::consts::PI / (n + 1) as f64).cos();
        assert!(((modes.eigenvalues[0] - exact) / exact).abs() < 1e-10);
    }

    #[test]
    fn rayleigh_gives_the_ratio_at_both_frequencies() {
        let (a, b) = rayleigh_coefficients(0.02, 10.0, 30.0);
        for w in [10.0, 30.0] {
            assert!((a / (2.0 * w) + b * w / 2.0 - 0.02).abs() < 1e-15);
        }
    }
}
