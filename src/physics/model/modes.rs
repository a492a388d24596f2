//! Natural frequencies and mass-normalised mode shapes of K φ = ω² M φ.
//!
//! Small models (a few hundred DOFs) are solved densely (Cholesky of M, symmetric
//! eigen-decomposition); larger ones by subspace iteration on the banded factorisation of K,
//! which costs O(n·b²) once and O(n·b·p) per iteration for p trial vectors. The solver only
//! sees matrices: which DOF is which is the caller's business.

use crate::model::banded::{NotPositiveDefinite, SymBand};
use nalgebra::{DMatrix, DVector};

/// Dense path below this many DOFs.
const DENSE_LIMIT: usize = 700;

#[derive(Debug, thiserror::Error)]
pub enum ModesError {
    #[error("stiffness matrix: {0}")]
    Stiffness(NotPositiveDefinite),
    #[error("mass matrix is not positive definite (a degree of freedom without mass)")]
    Mass,
    #[error("subspace iteration did not converge in {0} iterations")]
    NoConvergence(usize),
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
    subspace_iteration(k, m, count)
}

fn subspace_iteration(k: &SymBand, m: &SymBand, count: usize) -> Result<Modes, ModesError> {
    let n = k.size();
    let p = (2 * count).max(count + 8).min(n);
    let kf = k.cholesky().map_err(ModesError::Stiffness)?;
    // Starting vectors (Bathe): a vector of the mass diagonal, unit vectors at the DOFs with
    // the largest m_ii / k_ii, and a deterministic pseudo-random fill for the rest.
    let mut ratio: Vec<(f64, usize)> = (0..n).map(|i| (m.get(i, i) / k.get(i, i), i)).collect();
    ratio.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut x = DMatrix::<f64>::zeros(n, p);
    for i in 0..n {
        x[(i, 0)] = m.get(i, i);
    }
    let mut seed = 0x9E3779B97F4A7C15u64;
    for c in 1..p {
        if c < p / 2 {
            x[(ratio[c - 1].1, c)] = 1.0;
        } else {
            for i in 0..n {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                x[(i, c)] = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            }
        }
    }
    let mut prev = vec![0.0; count];
    let mut y = DMatrix::<f64>::zeros(n, p);
    let mut col = vec![0.0; n];
    const MAX_ITER: usize = 200;
    for iter in 0..MAX_ITER {
        // Y = M X, X̄ = K⁻¹ Y
        for c in 0..p {
            m.mul_vec(x.column(c).as_slice(), &mut col);
            y.column_mut(c).copy_from_slice(&col);
        }
        let mut xb = y.clone();
        for c in 0..p {
            let mut v = xb.column(c).into_owned();
            kf.solve_in_place(v.as_mut_slice());
            xb.column_mut(c).copy_from(&v);
        }
        let kp = xb.transpose() * &y;
        let mut mxb = DMatrix::<f64>::zeros(n, p);
        for c in 0..p {
            m.mul_vec(xb.column(c).as_slice(), &mut col);
            mxb.column_mut(c).copy_from_slice(&col);
        }
        let mp = xb.transpose() * &mxb;
        let (vals, q) = dense_generalized(&kp, &mp).ok_or(ModesError::Mass)?;
        x = &xb * q;
        let converged = (0..count).all(|i| ((vals[i] - prev[i]) / vals[i]).abs() < 1e-12);
        prev.copy_from_slice(&vals[..count]);
        if converged && iter > 1 {
            return Ok(Modes {
                eigenvalues: vals[..count].to_vec(),
                shapes: x.columns(0, count).into_owned(),
            });
        }
    }
    Err(ModesError::NoConvergence(MAX_ITER))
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

    /// A chain of springs and masses, long enough to take the subspace path.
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
    fn subspace_matches_closed_form_chain() {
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
