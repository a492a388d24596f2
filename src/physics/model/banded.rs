//! Symmetric banded matrices, their Cholesky factorisation, and the inertia of a shifted pencil.
//!
//! Grillage stiffness and mass matrices, numbered line by line across the girders, have a half
//! bandwidth of (girders + 1) × DOFs-per-node, so a banded LLᵀ costs O(n·b²) once and each
//! solve O(n·b). The bridge factorises K once per model for the static correction, and M for
//! the symmetric shift-invert operator of the modes (its triangular factor L is applied, never
//! inverted in a loop). `count_below` is the Sturm sequence count of the modes: the negative
//! pivots of an LDLᵀ of K − σM without pivoting, which by Sylvester's law of inertia is the
//! number of eigenvalues below σ (faer's sparse LDLᵀ does not expose its inertia). A
//! hand-written band solver keeps its cost predictable; it knows nothing about beams or
//! bridges.

use std::fmt;

/// A symmetric matrix stored as its lower band: entry (i, j) with i − b ≤ j ≤ i.
#[derive(Clone, Debug)]
pub struct SymBand {
    n: usize,
    bw: usize,
    /// Row-major, row i holds columns i−bw ..= i at offsets 0 ..= bw.
    data: Vec<f64>,
}

/// The matrix is not positive definite (a mechanism, a missing support or a zero mass).
#[derive(Debug, Clone, PartialEq)]
pub struct NotPositiveDefinite {
    pub row: usize,
    pub pivot: f64,
}

impl fmt::Display for NotPositiveDefinite {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "matrix is not positive definite at equation {} (pivot {:.3e}): the model has a mechanism or an unsupported degree of freedom",
            self.row, self.pivot
        )
    }
}

impl std::error::Error for NotPositiveDefinite {}

impl SymBand {
    pub fn zeros(n: usize, bw: usize) -> Self {
        let bw = bw.min(n.saturating_sub(1));
        SymBand {
            n,
            bw,
            data: vec![0.0; n * (bw + 1)],
        }
    }

    pub fn size(&self) -> usize {
        self.n
    }

    pub fn bandwidth(&self) -> usize {
        self.bw
    }

    #[inline]
    fn idx(&self, i: usize, j: usize) -> usize {
        debug_assert!(j <= i && i - j <= self.bw);
        i * (self.bw + 1) + (j + self.bw - i)
    }

    /// Adds `v` to entry (i, j) (and implicitly (j, i)).
    #[inline]
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        assert!(
            i - j <= self.bw,
            "entry ({i},{j}) outside half bandwidth {}",
            self.bw
        );
        let k = self.idx(i, j);
        self.data[k] += v;
    }

    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        if i - j > self.bw {
            0.0
        } else {
            self.data[self.idx(i, j)]
        }
    }

    /// y = A x.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        let w = self.bw + 1;
        y.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..self.n {
            let j0 = i.saturating_sub(self.bw);
            // row i's entries (i, j0..i), then the diagonal
            let row = &self.data[i * w + (j0 + self.bw - i)..(i + 1) * w];
            let (off, diag) = row.split_at(i - j0);
            let xi = x[i];
            let mut acc = 0.0;
            for ((a, xj), yj) in off.iter().zip(&x[j0..i]).zip(&mut y[j0..i]) {
                acc += a * xj;
                *yj += a * xi;
            }
            acc += diag[0] * xi;
            y[i] += acc;
        }
    }

    /// (a − b) / h for two matrices of the same size and band (central differences).
    pub fn difference_quotient(a: &SymBand, b: &SymBand, h: f64) -> SymBand {
        assert!(a.n == b.n && a.bw == b.bw, "band structures differ");
        SymBand {
            n: a.n,
            bw: a.bw,
            data: a
                .data
                .iter()
                .zip(&b.data)
                .map(|(x, y)| (x - y) / h)
                .collect(),
        }
    }

    /// Aᵀ-projection Φᵀ A Φ of the matrix onto the columns of `phi` (n × m, column-major).
    pub fn project(&self, phi: &nalgebra::DMatrix<f64>) -> nalgebra::DMatrix<f64> {
        let m = phi.ncols();
        let mut aphi = nalgebra::DMatrix::<f64>::zeros(self.n, m);
        let mut col = vec![0.0; self.n];
        for c in 0..m {
            self.mul_vec(phi.column(c).as_slice(), &mut col);
            aphi.column_mut(c).copy_from_slice(&col);
        }
        let mut out = phi.transpose() * aphi;
        let t = out.transpose();
        out = (out + t) * 0.5;
        out
    }

    /// Cholesky factorisation A = L Lᵀ, L banded with the same bandwidth.
    pub fn cholesky(&self) -> Result<BandCholesky, NotPositiveDefinite> {
        let n = self.n;
        let bw = self.bw;
        let w = bw + 1;
        let mut l = self.data.clone();
        // Scale used to detect pivots that are zero up to round-off.
        let max_diag = (0..n).map(|i| self.get(i, i).abs()).fold(0.0, f64::max);
        let tiny = max_diag * 1e-13;
        for i in 0..n {
            let j0 = i.saturating_sub(bw);
            for j in j0..=i {
                // s = A_ij − Σ_k L_ik L_jk, k from max(i−bw, j−bw) to j−1
                let k0 = j0.max(j.saturating_sub(bw));
                let mut s = l[i * w + (j + bw - i)];
                let ri = i * w + bw - i;
                let rj = j * w + bw - j;
                for k in k0..j {
                    s -= l[ri + k] * l[rj + k];
                }
                if j == i {
                    if !(s > tiny) || !s.is_finite() {
                        return Err(NotPositiveDefinite { row: i, pivot: s });
                    }
                    l[i * w + bw] = s.sqrt();
                } else {
                    l[i * w + (j + bw - i)] = s / l[j * w + bw];
                }
            }
        }
        Ok(BandCholesky { n, bw, l })
    }

    /// The number of eigenvalues of (self, m) below σ: the negative pivots of the LDLᵀ
    /// factorisation of self − σ·m (Sylvester's law of inertia — the Sturm sequence check of
    /// an eigen solution). None when a pivot vanishes (σ at an eigenvalue up to round-off).
    pub fn count_below(&self, m: &SymBand, sigma: f64) -> Option<usize> {
        let (n, bw) = (self.n, self.bw.max(m.bw));
        let w = bw + 1;
        // a[i*w + (j + bw - i)] = (K − σM)_ij for j ∈ [i − bw, i]; overwritten by L (unit) and D.
        let mut a = vec![0.0; n * w];
        for i in 0..n {
            for j in i.saturating_sub(bw)..=i {
                a[i * w + j + bw - i] = self.get(i, j) - sigma * m.get(i, j);
            }
        }
        let scale = (0..n).map(|i| a[i * w + bw].abs()).fold(0.0, f64::max);
        let mut negative = 0;
        let mut row = vec![0.0; w];
        for i in 0..n {
            let j0 = i.saturating_sub(bw);
            // row[j − j0] = L_ij·d_j, computed from the left
            for j in j0..i {
                let k0 = j0.max(j.saturating_sub(bw));
                let mut s = a[i * w + j + bw - i];
                for k in k0..j {
                    s -= row[k - j0] * a[j * w + k + bw - j];
                }
                row[j - j0] = s;
            }
            let mut d = a[i * w + bw];
            for j in j0..i {
                let dj = a[j * w + bw];
                let l = row[j - j0] / dj;
                d -= l * row[j - j0];
                a[i * w + j + bw - i] = l;
            }
            if !(d.abs() > 1e-14 * scale) || !d.is_finite() {
                return None;
            }
            a[i * w + bw] = d;
            negative += usize::from(d < 0.0);
        }
        Some(negative)
    }

    /// Dense copy, for tests and small problems.
    pub fn to_dense(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(self.n, self.n, |i, j| self.get(i, j))
    }
}

/// The factor L of a banded SPD matrix.
#[derive(Clone, Debug)]
pub struct BandCholesky {
    n: usize,
    bw: usize,
    l: Vec<f64>,
}

impl BandCholesky {
    pub fn size(&self) -> usize {
        self.n
    }

    /// Solves A x = b in place.
    pub fn solve_in_place(&self, b: &mut [f64]) {
        let n = self.n;
        let bw = self.bw;
        let w = bw + 1;
        // forward: L y = b
        for i in 0..n {
            let j0 = i.saturating_sub(bw);
            let ri = i * w + bw - i;
            let mut s = b[i];
            for j in j0..i {
                s -= self.l[ri + j] * b[j];
            }
            b[i] = s / self.l[i * w + bw];
        }
        // backward: Lᵀ x = y
        for i in (0..n).rev() {
            b[i] /= self.l[i * w + bw];
            let xi = b[i];
            let j0 = i.saturating_sub(bw);
            let ri = i * w + bw - i;
            for j in j0..i {
                b[j] -= self.l[ri + j] * xi;
            }
        }
    }

    /// y = L x.
    pub fn mul_l(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate().take(self.n) {
            let (j0, row) = self.row(i);
            *yi = row.iter().zip(&x[j0..=i]).map(|(l, xj)| l * xj).sum();
        }
    }

    /// y = Lᵀ x.
    pub fn mul_lt(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for (i, xi) in x.iter().enumerate().take(self.n) {
            let (j0, row) = self.row(i);
            for (yj, l) in y[j0..=i].iter_mut().zip(row) {
                *yj += l * xi;
            }
        }
    }

    /// Row i of L within the band: its first column and the entries (i, j0..=i).
    #[inline]
    fn row(&self, i: usize) -> (usize, &[f64]) {
        let w = self.bw + 1;
        let j0 = i.saturating_sub(self.bw);
        (j0, &self.l[i * w + (j0 + self.bw - i)..(i + 1) * w])
    }

    /// Solves Lᵀ x = b in place.
    pub fn solve_lt_in_place(&self, b: &mut [f64]) {
        let (bw, w) = (self.bw, self.bw + 1);
        for i in (0..self.n).rev() {
            b[i] /= self.l[i * w + bw];
            let xi = b[i];
            let ri = i * w + bw - i;
            for j in i.saturating_sub(bw)..i {
                b[j] -= self.l[ri + j] * xi;
            }
        }
    }

    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let mut x = b.to_vec();
        self.solve_in_place(&mut x);
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_spd(n: usize, bw: usize) -> SymBand {
        let mut a = SymBand::zeros(n, bw);
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        for i in 0..n {
            for j in i.saturating_sub(bw)..i {
                a.add(i, j, rnd());
            }
            a.add(i, i, 2.0 * bw as f64 + 1.0);
        }
        a
    }

    #[test]
    fn cholesky_solves_like_dense() {
        let a = random_spd(40, 5);
        let b: Vec<f64> = (0..40).map(|i| (i as f64).sin()).collect();
        let x = a.cholesky().unwrap().solve(&b);
        let mut ax = vec![0.0; 40];
        a.mul_vec(&x, &mut ax);
        for i in 0..40 {
            assert!((ax[i] - b[i]).abs() < 1e-12, "row {i}");
        }
        let dense = a
            .to_dense()
            .lu()
            .solve(&nalgebra::DVector::from_vec(b))
            .unwrap();
        for i in 0..40 {
            assert!((dense[i] - x[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn triangular_parts_compose_to_the_matrix() {
        let a = random_spd(30, 4);
        let f = a.cholesky().unwrap();
        let x: Vec<f64> = (0..30).map(|i| (0.3 * i as f64).cos()).collect();
        let (mut y, mut z) = (vec![0.0; 30], vec![0.0; 30]);
        f.mul_lt(&x, &mut y);
        f.mul_l(&y, &mut z);
        let mut ax = vec![0.0; 30];
        a.mul_vec(&x, &mut ax);
        for i in 0..30 {
            assert!(
                (z[i] - ax[i]).abs() < 1e-12 * ax[i].abs().max(1.0),
                "row {i}"
            );
        }
        f.solve_lt_in_place(&mut y);
        for i in 0..30 {
            assert!((y[i] - x[i]).abs() < 1e-12, "row {i}");
        }
    }

    #[test]
    fn counts_eigenvalues_below_a_shift_like_the_dense_decomposition() {
        let k = random_spd(40, 5);
        let mut m = SymBand::zeros(40, 2);
        for i in 0..40 {
            m.add(i, i, 1.0 + 0.1 * (i % 3) as f64);
            if i > 0 {
                m.add(i, i - 1, 0.05);
            }
        }
        let (vals, _) =
            crate::model::modes::dense_generalized(&k.to_dense(), &m.to_dense()).unwrap();
        for s in [0.5, 3.0, 7.5, 12.3, 30.0] {
            let want = vals.iter().filter(|v| **v < s).count();
            assert_eq!(k.count_below(&m, s), Some(want), "shift {s}");
        }
    }

    #[test]
    fn detects_indefinite() {
        let mut a = SymBand::zeros(3, 1);
        a.add(0, 0, 1.0);
        a.add(1, 1, -1.0);
        a.add(2, 2, 1.0);
        assert_eq!(a.cholesky().unwrap_err().row, 1);
    }
}
