//! Natural frequencies and mass-normalised mode shapes of K φ = ω² M φ.
//!
//! Small models (up to 700 DOFs) are solved densely (Cholesky of M, symmetric
//! eigen-decomposition, eigenvalues as the Rayleigh quotients of their vectors). Larger ones by
//! faer's Krylov–Schur partial eigen solver on the shift-invert operator C = Lᵀ K⁻¹ L, where
//! M = L Lᵀ (banded Cholesky) and K⁻¹ is faer's sparse supernodal Cholesky with a
//! fill-reducing ordering: the largest eigenvalues 1/ω² of C are the lowest modes, and the
//! vectors z = Lᵀ φ are orthonormal. It is faer's general Krylov–Schur (`partial_eigen`, an
//! Arnoldi process with full re-orthogonalisation), not its self-adjoint one, which hangs on
//! clusters of equal eigenvalues (see `ShiftInvert::krylov_schur`); within a cluster its
//! eigenvectors are replaced by a Rayleigh–Ritz eigenbasis of their span. A Ritz pair is kept
//! only when its residual is small and its shape M-orthogonal to those kept before (see
//! `new_modes`). The result is proved complete by a Sturm sequence count: the number of
//! negative pivots of an LDLᵀ of K − σM (banded, `SymBand::count_below`) is the number of
//! eigenvalues below σ (Sylvester's law of inertia), at the cut-off when it bounds the number
//! of modes, and otherwise (`max_count` bounds it, or `lowest_modes`) in the first gap after
//! the last one kept, a few more pairs being computed than kept. A mode the Krylov space
//! missed (an exactly repeated eigenvalue, a start vector without a component along it, a
//! pair rejected) is searched for again on C deflated by the modes found, with another seeded
//! start vector. When those searches still do not prove a complete set, the subspace
//! iteration (`subspace_iteration`, also the tests' reference) computes the modes, proved by
//! the Sturm count the same way (`modes_below_with_solver` says which solver served); a mode
//! missing after that is an error, never a silent gap.
//!
//! The solver only sees matrices: which DOF is which is the caller's business.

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
    #[error("subspace iteration did not converge in {0} iterations")]
    NoConvergence(usize),
    #[error("the Krylov–Schur eigen solver converged on {converged} of {wanted} modes")]
    KrylovNoConvergence { converged: usize, wanted: usize },
    #[error("the Sturm sequence check counts {sturm} eigenvalues below {below_hz:.3} Hz where the eigen solver found {found}: a mode was missed")]
    Missed {
        below_hz: f64,
        found: usize,
        sturm: usize,
    },
    #[error("no shift for the Sturm sequence check near {hz:.3} Hz: K − σM is singular there up to round-off")]
    SturmShift { hz: f64 },
    #[error("sparse factorisation of the stiffness matrix: {0}")]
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
///
/// The eigenvalues are nalgebra's, sorted; the vectors are put in the order of their Rayleigh
/// quotients yᵀCy (C = L⁻¹AL⁻ᵀ, B = LLᵀ), not in that of the values nalgebra's
/// `SymmetricEigen` returns beside them: nalgebra 0.33 can pair an eigenvalue with another
/// one's eigenvector (its issue #1109, open). On the bundled three-span bridge (1,869 DOFs) it
/// swapped the vectors of the 1st and 5th eigenvalues (relative residuals ‖Ax − λBx‖/‖Ax‖ of
/// 0.19 and 0.23, every other pair below 3e-8; the vectors were right, each one's Rayleigh
/// quotient the other's eigenvalue), a silent error for any model on the dense path.
pub fn dense_generalized(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Option<(Vec<f64>, DMatrix<f64>)> {
    let chol = b.clone().cholesky()?;
    let l = chol.l();
    let linv = l.clone().try_inverse()?;
    let mut c = &linv * a * linv.transpose();
    // symmetrise against round-off
    let ct = c.transpose();
    c = (c + ct) * 0.5;
    let (vals, y) = symmetric_eigen(&c);
    let x = linv.transpose() * y;
    Some((vals, x))
}

/// The eigenvalues of the symmetric `c`, ascending, and its orthonormal eigenvectors, each
/// beside its own eigenvalue: in the order of their Rayleigh quotients (see
/// `dense_generalized`).
fn symmetric_eigen(c: &DMatrix<f64>) -> (Vec<f64>, DMatrix<f64>) {
    let eig = nalgebra::SymmetricEigen::new(c.clone());
    let cy = c * &eig.eigenvectors;
    let mut vals: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    vals.sort_by(f64::total_cmp);
    let rayleigh: Vec<f64> = (0..vals.len())
        .map(|j| eig.eigenvectors.column(j).dot(&cy.column(j)))
        .collect();
    let mut order: Vec<usize> = (0..vals.len()).collect();
    order.sort_by(|&i, &j| rayleigh[i].total_cmp(&rayleigh[j]));
    let y = DMatrix::from_fn(c.nrows(), order.len(), |r, col| {
        eig.eigenvectors[(r, order[col])]
    });
    (vals, y)
}

/// Krylov–Schur residual tolerance, absolute, on the operator scaled to a largest eigenvalue
/// of about one.
const KRYLOV_TOLERANCE: f64 = 1e-13;
/// Restarts of one Krylov–Schur search before it gives up.
const KRYLOV_RESTARTS: usize = 300;
/// Searches on the deflated operator after the first, for modes the Sturm count says are
/// missing.
const DEFLATED_SEARCHES: usize = 3;
/// Pairs computed beyond those returned when the count is capped (not by the cut-off), so that
/// a Sturm shift can be placed between the last returned and the next.
const EXTRA_PAIRS: usize = 4;
/// Relative gap between two eigenvalues that a Sturm shift is placed in: close to an
/// eigenvalue, K − σM is nearly singular and the signs of the pivots of an LDLᵀ without
/// pivoting are less reliable.
const CLUSTER_GAP: f64 = 1e-3;
/// Largest backward error ‖Kφ − λMφ‖ / ((‖K‖ + |λ|‖M‖)‖φ‖) of a Ritz pair that is kept. Not
/// ‖Kφ − λMφ‖ / ‖Kφ‖: on an ill-conditioned K (a beam of 300 elements of 83 mm) the round-off
/// of Kφ alone makes that up to 1.7e-5 for converged pairs.
const RESIDUAL_TOLERANCE: f64 = 1e-10;
/// Largest |φᵢᵀ M φⱼ| between two modes kept. A Ritz vector nearer than this to one kept before
/// is (partly) a copy of it (measured on the bundled bridge: copies 3.5e-3 to 1.0, distinct
/// modes below 5e-13).
const ORTHOGONALITY_TOLERANCE: f64 = 1e-9;
/// Share of its norm that a vector returned by the Krylov–Schur must keep, orthogonalised
/// against those before it, to add a direction to the subspace they span.
const SPAN_DROP: f64 = 1e-6;
/// Ritz values θ nearer than this (relative to the largest of a search) are taken as one
/// cluster, whose eigenvectors from faer need not be orthogonal: faer computes them by
/// back-substitution in the Schur form, with errors of about ε‖C‖/gap, 1e-10 at this gap,
/// within `ORTHOGONALITY_TOLERANCE`.
const RITZ_CLUSTER: f64 = 1e-6;
/// Seed of the start vectors (the result is deterministic).
const START_SEED: u64 = 0x9E37_79B9_7F4A_7C15;

/// The lowest `count` modes of (K, M).
pub fn lowest_modes(k: &SymBand, m: &SymBand, count: usize) -> Result<Modes, ModesError> {
    modes_below(k, m, f64::INFINITY, count)
}

/// Every mode with ω² ≤ `max_eigenvalue` (rad²/s²), the lowest `max_count` of them when there
/// are more, and the lowest mode when none is below.
pub fn modes_below(
    k: &SymBand,
    m: &SymBand,
    max_eigenvalue: f64,
    max_count: usize,
) -> Result<Modes, ModesError> {
    modes_below_with_solver(k, m, max_eigenvalue, max_count).map(|(modes, _)| modes)
}

/// Which solver produced a set of modes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Solver {
    /// The dense generalised eigen-decomposition (small models).
    Dense,
    /// faer's Krylov–Schur on the shift-invert operator, proved by the Sturm count.
    KrylovSchur,
    /// The subspace iteration, proved by the Sturm count: the fallback when the Krylov–Schur
    /// searches do not prove a complete set.
    SubspaceIteration,
}

/// `modes_below`, and which solver found the modes.
pub fn modes_below_with_solver(
    k: &SymBand,
    m: &SymBand,
    max_eigenvalue: f64,
    max_count: usize,
) -> Result<(Modes, Solver), ModesError> {
    let n = k.size();
    let max_count = max_count.clamp(1, n.max(1));
    // Krylov–Schur needs a search space of 2 × (pairs) below n; otherwise dense.
    if n <= DENSE_LIMIT || 2 * (max_count + EXTRA_PAIRS) + 2 >= n {
        let modes = dense_modes(k, m, max_eigenvalue, max_count)?;
        return Ok((modes, Solver::Dense));
    }
    let target = target(k, m, max_eigenvalue, max_count)?;
    let mut op = ShiftInvert::new(k, m)?;
    solve(k, m, target, &mut op, DEFLATED_SEARCHES)
}

/// The modes of the dense generalised problem, selected like `modes_below`.
fn dense_modes(
    k: &SymBand,
    m: &SymBand,
    max_eigenvalue: f64,
    max_count: usize,
) -> Result<Modes, ModesError> {
    // Check K first so that a mechanism is reported as such.
    k.cholesky().map_err(ModesError::Stiffness)?;
    let (vals, vecs) = dense_generalized(&k.to_dense(), &m.to_dense()).ok_or(ModesError::Mass)?;
    let keep = vals
        .iter()
        .take(max_count)
        .take_while(|l| **l <= max_eigenvalue)
        .count()
        .clamp(1, vals.len().max(1));
    Ok(Modes {
        eigenvalues: vals[..keep].to_vec(),
        shapes: vecs.columns(0, keep).into_owned(),
    })
}

/// What the modes must be proved against: the Sturm count at the cut-off when it bounds the
/// result, or the next eigenvalue above the last one returned when the count does.
#[derive(Clone, Copy, Debug)]
enum Target {
    /// All `count` eigenvalues below the shift `sigma` (the cut-off, nudged off an eigenvalue).
    BelowCut { sigma: f64, count: usize },
    /// The lowest `count`, separated from the next by a Sturm shift placed after the solve.
    Lowest { count: usize },
}

impl Target {
    fn wanted(&self) -> usize {
        match *self {
            Target::BelowCut { count, .. } => count,
            Target::Lowest { count } => count,
        }
    }

    /// Pairs the first search asks for.
    fn first_request(&self) -> usize {
        match *self {
            Target::BelowCut { count, .. } => count,
            Target::Lowest { count } => count + EXTRA_PAIRS,
        }
    }
}

/// The Sturm count at the cut-off decides how many modes there are to find.
fn target(
    k: &SymBand,
    m: &SymBand,
    max_eigenvalue: f64,
    max_count: usize,
) -> Result<Target, ModesError> {
    if max_eigenvalue == f64::INFINITY {
        return Ok(Target::Lowest { count: max_count });
    }
    if !(max_eigenvalue > 0.0) {
        // no mode below (NaN included): the lowest one is kept
        return Ok(Target::Lowest { count: 1 });
    }
    let (sigma, below) = sturm_count_near(k, m, max_eigenvalue)?;
    if (1..=max_count).contains(&below) {
        Ok(Target::BelowCut {
            sigma,
            count: below,
        })
    } else {
        // none below the cut-off (the lowest mode is kept) or more than may be kept
        Ok(Target::Lowest {
            count: below.clamp(1, max_count),
        })
    }
}

/// The Sturm count at `sigma`, or just above it when K − σM is singular there.
fn sturm_count_near(k: &SymBand, m: &SymBand, sigma: f64) -> Result<(f64, usize), ModesError> {
    let mut s = sigma;
    for _ in 0..8 {
        if let Some(count) = k.count_below(m, s) {
            return Ok((s, count));
        }
        s *= 1.0 + 1e-9;
    }
    Err(ModesError::SturmShift { hz: hz(sigma) })
}

fn hz(eigenvalue: f64) -> f64 {
    eigenvalue.max(0.0).sqrt() / (2.0 * std::f64::consts::PI)
}

/// The verdict of the Sturm check on a set of computed eigenvalues (ascending).
#[derive(Debug, PartialEq)]
enum Completeness {
    /// The lowest `keep` are all the eigenvalues the target asks for.
    Complete { keep: usize },
    /// `missing` eigenvalues below `sigma` are not among those found (`found` are).
    Missing {
        sigma: f64,
        found: usize,
        sturm: usize,
    },
}

/// Compares the eigenvalues found with the Sturm count of the target.
fn check_complete(
    k: &SymBand,
    m: &SymBand,
    eigenvalues: &[f64],
    target: Target,
) -> Result<Completeness, ModesError> {
    let (sigma, sturm) = match target {
        Target::BelowCut { sigma, count } => (sigma, count),
        Target::Lowest { count } => match separating_shift(eigenvalues, count) {
            Some(s) => sturm_count_near(k, m, s)?,
            // No gap after the wanted ones among those found: one more is needed.
            None => {
                let top = eigenvalues.last().copied().unwrap_or(0.0);
                return Ok(Completeness::Missing {
                    sigma: top,
                    found: eigenvalues.len(),
                    sturm: eigenvalues.len() + 1,
                });
            }
        },
    };
    let found = eigenvalues.iter().filter(|l| **l < sigma).count();
    if found == sturm && found >= target.wanted() {
        Ok(Completeness::Complete {
            keep: target.wanted(),
        })
    } else {
        Ok(Completeness::Missing {
            sigma,
            found,
            sturm,
        })
    }
}

/// A shift between the `count`-th eigenvalue and the next one apart from it (clusters stay
/// together), or None when no such gap is among the eigenvalues found.
fn separating_shift(eigenvalues: &[f64], count: usize) -> Option<f64> {
    let first = count.checked_sub(1)?;
    (first..eigenvalues.len().saturating_sub(1)).find_map(|j| {
        let (a, b) = (eigenvalues[j], eigenvalues[j + 1]);
        (b > a * (1.0 + CLUSTER_GAP)).then_some(0.5 * (a + b))
    })
}

/// The target's modes by Krylov–Schur searches on `op` (`search_until_complete`); when they
/// do not prove a complete set (a search that does not converge, a mode still missing after
/// `searches` deflated searches), by the subspace iteration, proved by the Sturm count too.
fn solve(
    k: &SymBand,
    m: &SymBand,
    target: Target,
    op: &mut ShiftInvert,
    searches: usize,
) -> Result<(Modes, Solver), ModesError> {
    match search_until_complete(k, m, target, op, searches) {
        Ok(modes) => Ok((modes, Solver::KrylovSchur)),
        Err(ModesError::Missed { .. } | ModesError::KrylovNoConvergence { .. }) => {
            // Below the cut-off, the `count` lowest are the modes below it (the Sturm count).
            let modes = lowest_by_subspace_iteration(k, m, target.wanted())?;
            Ok((modes, Solver::SubspaceIteration))
        }
        Err(other) => Err(other),
    }
}

/// The lowest `count` modes by the subspace iteration for `count` + `EXTRA_PAIRS` (twice as
/// many extra while a cluster of equal eigenvalues straddles the end), the pairs filtered like
/// the Krylov–Schur's (`new_modes`), proved by the Sturm count in the first gap after the
/// `count`-th: the fallback of `solve`.
fn lowest_by_subspace_iteration(
    k: &SymBand,
    m: &SymBand,
    count: usize,
) -> Result<Modes, ModesError> {
    let n = k.size();
    let none = Modes {
        eigenvalues: vec![],
        shapes: DMatrix::zeros(n, 0),
    };
    let mut extra = EXTRA_PAIRS;
    loop {
        let wanted = (count + extra).min(n / 2);
        let found = new_modes(k, m, &none, &subspace_iteration(k, m, wanted)?);
        let Some(shift) = separating_shift(&found.eigenvalues, count) else {
            if wanted == n / 2 {
                let top = found.eigenvalues.last().copied().unwrap_or(0.0);
                return Err(ModesError::SturmShift { hz: hz(top) });
            }
            extra *= 2;
            continue;
        };
        let (sigma, sturm) = sturm_count_near(k, m, shift)?;
        let below = found.eigenvalues.iter().filter(|l| **l < sigma).count();
        if below != sturm || below < count {
            return Err(ModesError::Missed {
                below_hz: hz(sigma),
                found: below,
                sturm,
            });
        }
        return Ok(found.truncated(count));
    }
}

/// Searches `op` for the target's modes; while the Sturm check says some are missing, deflates
/// those found and searches again, `searches` more times at most.
fn search_until_complete(
    k: &SymBand,
    m: &SymBand,
    target: Target,
    op: &mut ShiftInvert,
    searches: usize,
) -> Result<Modes, ModesError> {
    let mut modes = Modes {
        eigenvalues: vec![],
        shapes: DMatrix::zeros(k.size(), 0),
    };
    let mut request = target.first_request();
    for search in 0..=searches {
        let found = op.search(request, START_SEED.wrapping_add(search as u64))?;
        modes = merged(&modes, &new_modes(k, m, &modes, &found));
        match check_complete(k, m, &modes.eigenvalues, target)? {
            Completeness::Complete { keep } => return Ok(modes.truncated(keep)),
            Completeness::Missing {
                sigma,
                found,
                sturm,
            } if search == searches => {
                return Err(ModesError::Missed {
                    below_hz: hz(sigma),
                    found,
                    sturm,
                })
            }
            Completeness::Missing { found, sturm, .. } => {
                request = sturm.saturating_sub(found).max(1) + EXTRA_PAIRS;
                op.deflate(&modes.shapes);
            }
        }
    }
    unreachable!("the last search returns")
}

/// The pairs of `found` that are modes not yet in `known`: converged (backward error within
/// `RESIDUAL_TOLERANCE`) and M-orthogonal, within
/// `ORTHOGONALITY_TOLERANCE`, to every mode of `known` and to those of `found` kept before them.
///
/// Why: faer 0.24.4's self-adjoint Krylov–Schur (`partial_self_adjoint_eigen_imp`), used
/// before, returned one Ritz vector twice and lost another. After each restart it compacts the
/// locked (converged) Ritz vectors to the front and the retained ones behind them in one pass;
/// a locked vector that follows a retained one in the ordering by |θ| is copied into the column
/// `lo`, which by then holds a retained vector (`mi` > `lo`), and its old column stays among the
/// retained. On the bundled three-span bridge (every eigenvalue three times to 1e-12) 84 pairs
/// asked for held four and five vectors of three-dimensional eigenspaces. The general
/// Krylov–Schur used now has no such copy, but its eigenvectors within a cluster need not be
/// orthogonal and those the Rayleigh–Ritz step makes of them are checked like any other pair:
/// one rejected leaves the Sturm count short, and the deflated search finds the mode.
fn new_modes(k: &SymBand, m: &SymBand, known: &Modes, found: &Modes) -> Modes {
    let n = k.size();
    let mass_times = |phi: &[f64]| {
        let mut mphi = vec![0.0; n];
        m.mul_vec(phi, &mut mphi);
        mphi
    };
    // M φ of every mode kept so far, to test the candidates against
    let mut kept_mass: Vec<Vec<f64>> = (0..known.len())
        .map(|c| mass_times(known.shapes.column(c).as_slice()))
        .collect();
    let (k_norm, m_norm) = (row_sum_norm(k), row_sum_norm(m));
    let mut keep = Vec::new();
    for c in 0..found.len() {
        let phi = found.shapes.column(c);
        let mphi = mass_times(phi.as_slice());
        let lambda = found.eigenvalues[c];
        let scale = (k_norm + lambda.abs() * m_norm) * phi.norm();
        let converged =
            residual_norm(k, phi.as_slice(), &mphi, lambda) <= RESIDUAL_TOLERANCE * scale;
        let orthogonal = kept_mass.iter().all(|mk| {
            let d: f64 = mk.iter().zip(phi.iter()).map(|(a, b)| a * b).sum();
            d.abs() <= ORTHOGONALITY_TOLERANCE
        });
        if converged && orthogonal {
            keep.push(c);
            kept_mass.push(mphi);
        }
    }
    Modes {
        eigenvalues: keep.iter().map(|&c| found.eigenvalues[c]).collect(),
        shapes: found.shapes.select_columns(&keep),
    }
}

/// ‖Kφ − λ Mφ‖, given Mφ.
fn residual_norm(k: &SymBand, phi: &[f64], mphi: &[f64], lambda: f64) -> f64 {
    let mut kphi = vec![0.0; phi.len()];
    k.mul_vec(phi, &mut kphi);
    kphi.iter()
        .zip(mphi)
        .map(|(a, b)| (a - lambda * b).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The largest absolute row sum of a symmetric band matrix (its ∞-norm, at least its 2-norm).
fn row_sum_norm(a: &SymBand) -> f64 {
    let (n, bw) = (a.size(), a.bandwidth());
    (0..n)
        .map(|i| {
            (i.saturating_sub(bw)..(i + bw + 1).min(n))
                .map(|j| a.get(i, j).abs())
                .sum::<f64>()
        })
        .fold(0.0, f64::max)
}

/// The modes of two searches together, ascending. Those of a deflated search are orthogonal
/// to those before it (in M), so the union is a set of modes as it stands.
fn merged(a: &Modes, b: &Modes) -> Modes {
    let mut order: Vec<(f64, usize)> = a
        .eigenvalues
        .iter()
        .chain(&b.eigenvalues)
        .copied()
        .zip(0..)
        .collect();
    order.sort_by(|x, y| x.0.total_cmp(&y.0));
    let n = a.shapes.nrows().max(b.shapes.nrows());
    let shapes = DMatrix::from_fn(n, order.len(), |i, c| {
        let src = order[c].1;
        if src < a.len() {
            a.shapes[(i, src)]
        } else {
            b.shapes[(i, src - a.len())]
        }
    });
    Modes {
        eigenvalues: order.iter().map(|o| o.0).collect(),
        shapes,
    }
}

/// The shift-invert operator of the generalised problem in a symmetric form, C = s·Lᵀ K⁻¹ L
/// with M = L Lᵀ: its eigenvalues are s/ω² (s scales them to order one, because the
/// Krylov–Schur tolerance is absolute) and its vectors z = Lᵀ φ. After `deflate`, C is
/// replaced by P C P with P = I − Z Zᵀ for the modes Z found, so that a new search finds the
/// others.
struct ShiftInvert {
    k: faer::sparse::linalg::solvers::Llt<usize, f64>,
    m: BandCholesky,
    scale: f64,
    /// Orthonormal columns z = Lᵀ φ of the modes deflated (n × found).
    deflated: DMatrix<f64>,
}

impl std::fmt::Debug for ShiftInvert {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "ShiftInvert(n = {}, deflated {})",
            self.m.size(),
            self.deflated.ncols()
        )
    }
}

impl ShiftInvert {
    /// Factorises M (banded) and K (sparse), and scales C by a Rayleigh quotient.
    fn new(k: &SymBand, m: &SymBand) -> Result<ShiftInvert, ModesError> {
        let n = k.size();
        let mf = m.cholesky().map_err(|_| ModesError::Mass)?;
        let kf = sparse_lower(k)?
            .sp_cholesky(faer::Side::Lower)
            .map_err(|e| match k.cholesky() {
                Err(pivot) => ModesError::Stiffness(pivot),
                Ok(_) => ModesError::Sparse(format!("{e:?}")),
            })?;
        let mut op = ShiftInvert {
            k: kf,
            m: mf,
            scale: 1.0,
            deflated: DMatrix::zeros(n, 0),
        };
        let start = start_vector(n, START_SEED);
        let mut image = vec![0.0; n];
        op.apply_col(&start, &mut image);
        let rayleigh: f64 = start.iter().zip(&image).map(|(a, b)| a * b).sum();
        op.scale = 1.0 / rayleigh.max(f64::MIN_POSITIVE);
        Ok(op)
    }

    /// Deflates the modes `shapes` (mass-normalised columns) from the operator.
    fn deflate(&mut self, shapes: &DMatrix<f64>) {
        let n = self.m.size();
        let mut z = DMatrix::zeros(n, shapes.ncols());
        let mut col = vec![0.0; n];
        for c in 0..shapes.ncols() {
            self.m.mul_lt(shapes.column(c).as_slice(), &mut col);
            z.column_mut(c).copy_from_slice(&col);
        }
        self.deflated = z;
    }

    /// x ← P x.
    fn project_out(&self, x: &mut [f64]) {
        for c in 0..self.deflated.ncols() {
            let z = self.deflated.column(c);
            let d: f64 = z.iter().zip(x.iter()).map(|(a, b)| a * b).sum();
            x.iter_mut().zip(z.iter()).for_each(|(v, zi)| *v -= d * zi);
        }
    }

    /// y = P C P x.
    fn apply_col(&self, x: &[f64], y: &mut [f64]) {
        use faer::linalg::solvers::Solve;

        let n = x.len();
        let mut px = x.to_vec();
        self.project_out(&mut px);
        let mut t = faer::Mat::<f64>::zeros(n, 1);
        let mut lx = vec![0.0; n];
        self.m.mul_l(&px, &mut lx);
        for (i, v) in lx.iter().enumerate() {
            t[(i, 0)] = *v;
        }
        self.k.solve_in_place(t.as_mut());
        let tk: Vec<f64> = (0..n).map(|i| t[(i, 0)]).collect();
        self.m.mul_lt(&tk, y);
        y.iter_mut().for_each(|v| *v *= self.scale);
        self.project_out(y);
    }

    /// The `count` largest eigenpairs (θ, z) of the (deflated) operator, as modes: ω² = s/θ
    /// and mass-normalised shapes φ = L⁻ᵀ z, ascending. The eigenvalues come from the Ritz
    /// values θ, not from Rayleigh quotients φᵀKφ: those lose digits to the cancellation in
    /// Kφ when K is ill-conditioned (up to 1e-8 on a 300-element beam), θ does not.
    ///
    /// A pair apart from the others is faer's as it stands. Within a cluster of (nearly) equal
    /// θ faer's eigenvectors need not be orthogonal, and an eigenvalue may come out as a
    /// complex pair ±ε·i: the real and imaginary parts of the cluster's vectors span its
    /// subspace, and a Rayleigh–Ritz step on that span gives an orthonormal eigenbasis.
    fn search(&self, count: usize, seed: u64) -> Result<Modes, ModesError> {
        let (vals, vecs) = self.krylov_schur(count, seed)?;
        let n = self.m.size();
        let part = |c: usize, imaginary: bool| -> Vec<f64> {
            (0..n)
                .map(|i| match imaginary {
                    false => vecs[(i, c)].re,
                    true => vecs[(i, c)].im,
                })
                .collect()
        };
        let mut pairs: Vec<(f64, Vec<f64>)> = Vec::with_capacity(count);
        for group in ritz_clusters(&vals) {
            if group.len() == 1 && vals[group.start].im == 0.0 {
                let mut z = part(group.start, false);
                let norm = z.iter().map(|x| x * x).sum::<f64>().sqrt();
                if norm > 0.0 {
                    z.iter_mut().for_each(|x| *x /= norm);
                    pairs.push((vals[group.start].re, z));
                }
            } else {
                let parts = group.flat_map(|c| [part(c, false), part(c, true)]);
                pairs.extend(self.rayleigh_ritz(&self.orthonormal(parts)));
            }
        }
        Ok(self.as_modes(pairs))
    }

    /// faer's Krylov–Schur for the `count` eigenvalues of largest magnitude: its eigenvalues
    /// (largest first) and unit eigenvectors, complex in general.
    ///
    /// faer's general `partial_eigen`, not its `partial_self_adjoint_eigen`: the latter hangs
    /// on clusters of equal eigenvalues. Its restart compacts the locked and retained Ritz
    /// vectors by copying columns of the small eigenvector matrix Q; a locked one behind a
    /// retained one is copied over it (`new_modes`), so the restarted basis V = V Q has two
    /// equal columns and is no longer orthonormal. Its Lanczos step then re-orthogonalises each
    /// new vector against V in a loop that ends only when every projection is below
    /// max(j, 8)·ε of the vector, which against a non-orthonormal V it need not reach, and
    /// that loop never calls the operator. Measured on the bundled three-span bridge, lowest
    /// 34 asked for: after the first restart max |VᵀV − I| = 1.0 (two equal columns), and the
    /// 104th application's vector was still not orthogonal after 2,000 passes (2 to 5 before),
    /// its projections on five mutually overlapping columns stuck at 1.4e-14 to 4.6e-14 of it
    /// against a bound of 1.2e-14. The general Krylov–Schur reorders its Schur form with
    /// orthogonal swaps (`reorder_schur`) and copies no column, so its V stays orthonormal and
    /// the same loop ends as in a plain Lanczos step.
    fn krylov_schur(
        &self,
        count: usize,
        seed: u64,
    ) -> Result<(Vec<faer::c64>, faer::Mat<faer::c64>), ModesError> {
        use faer::matrix_free::eigen::{partial_eigen, partial_eigen_scratch, PartialEigenParams};
        let n = self.m.size();
        let params = PartialEigenParams {
            max_restarts: KRYLOV_RESTARTS,
            ..PartialEigenParams::default()
        };
        let mut start = start_vector(n, seed);
        self.project_out(&mut start);
        let v0 = faer::Col::<f64>::from_fn(n, |i| start[i]);
        let mut vecs = faer::Mat::<faer::c64>::zeros(n, count);
        let mut vals = vec![faer::c64::new(0.0, 0.0); count];
        let mut mem = faer::dyn_stack::MemBuffer::new(partial_eigen_scratch(
            self,
            count,
            faer::Par::Seq,
            params,
        ));
        let info = partial_eigen(
            vecs.as_mut(),
            &mut vals,
            self,
            v0.as_ref(),
            KRYLOV_TOLERANCE,
            faer::Par::Seq,
            faer::dyn_stack::MemStack::new(&mut mem),
            params,
        );
        if info.n_converged_eigen < count {
            return Err(ModesError::KrylovNoConvergence {
                converged: info.n_converged_eigen,
                wanted: count,
            });
        }
        Ok((vals, vecs))
    }

    /// Orthonormal columns spanning `parts`, each orthogonalised twice against the deflated
    /// modes and the columns before it. A part left with less than `SPAN_DROP` of its norm lies
    /// in their span already (the imaginary part of a real eigenvector, zero; the conjugate of
    /// a pair; an eigenvector of a cluster that repeats another) and is dropped.
    fn orthonormal(&self, parts: impl Iterator<Item = Vec<f64>>) -> DMatrix<f64> {
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut cols: Vec<Vec<f64>> = Vec::new();
        for mut v in parts {
            let before = norm(&v);
            if before == 0.0 {
                continue;
            }
            for _ in 0..2 {
                self.project_out(&mut v);
                for c in &cols {
                    let d: f64 = c.iter().zip(&v).map(|(a, b)| a * b).sum();
                    v.iter_mut().zip(c).for_each(|(x, ci)| *x -= d * ci);
                }
            }
            let after = norm(&v);
            if after > SPAN_DROP * before {
                v.iter_mut().for_each(|x| *x /= after);
                cols.push(v);
            }
        }
        let n = self.m.size();
        DMatrix::from_fn(n, cols.len(), |i, c| cols[c][i])
    }

    /// The Ritz pairs (θ, z) of the operator on the span of the orthonormal columns `w` (its
    /// eigenpairs when that span is invariant), z orthonormal.
    fn rayleigh_ritz(&self, w: &DMatrix<f64>) -> Vec<(f64, Vec<f64>)> {
        let (n, r) = w.shape();
        let mut cw = DMatrix::zeros(n, r);
        let mut col = vec![0.0; n];
        for c in 0..r {
            self.apply_col(w.column(c).as_slice(), &mut col);
            cw.column_mut(c).copy_from_slice(&col);
        }
        let projected = w.transpose() * cw;
        let projected = (&projected + projected.transpose()) * 0.5;
        let (thetas, y) = symmetric_eigen(&projected);
        let z = w * y;
        (0..r)
            .map(|c| (thetas[c], z.column(c).iter().copied().collect()))
            .collect()
    }

    /// Eigenpairs (θ, z) of the operator, z of unit length, as modes: ω² = s/θ and φ = L⁻ᵀ z
    /// (mass-normalised: zᵀz = φᵀMφ), ascending; θ = 0 is a deflated direction, not a mode.
    fn as_modes(&self, mut pairs: Vec<(f64, Vec<f64>)>) -> Modes {
        pairs.retain(|(theta, _)| *theta > 0.0);
        // the largest θ first: ascending ω²
        pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
        let n = self.m.size();
        let mut shapes = DMatrix::zeros(n, pairs.len());
        for (c, (_, z)) in pairs.iter_mut().enumerate() {
            self.m.solve_lt_in_place(z);
            shapes.column_mut(c).copy_from_slice(z);
        }
        Modes {
            eigenvalues: pairs.iter().map(|(theta, _)| self.scale / theta).collect(),
            shapes,
        }
    }
}

/// Runs of consecutive Ritz values (largest first) whose real parts lie within
/// `RITZ_CLUSTER` of the largest of them apart: a cluster of equal eigenvalues, a complex
/// pair with its conjugate.
fn ritz_clusters(vals: &[faer::c64]) -> Vec<std::ops::Range<usize>> {
    let top = vals.iter().map(|v| v.re.abs()).fold(0.0, f64::max);
    let mut runs: Vec<std::ops::Range<usize>> = Vec::new();
    for (i, v) in vals.iter().enumerate() {
        match runs.last_mut() {
            Some(run) if (vals[i - 1].re - v.re).abs() <= RITZ_CLUSTER * top => run.end = i + 1,
            _ => runs.push(i..i + 1),
        }
    }
    runs
}

impl faer::matrix_free::LinOp<f64> for ShiftInvert {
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
        let mut y = vec![0.0; n];
        for c in 0..rhs.ncols() {
            let x: Vec<f64> = (0..n).map(|i| rhs[(i, c)]).collect();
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
        // real and symmetric: C̄ = C
        self.apply(out, rhs, par, stack)
    }
}

/// A seeded pseudo-random start vector (xorshift64), entries in [−0.5, 0.5).
fn start_vector(n: usize, seed: u64) -> Vec<f64> {
    let mut state = seed.max(1);
    (0..n)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

/// K in faer's sparse format (lower triangle), the band's structural zeros dropped.
fn sparse_lower(k: &SymBand) -> Result<faer::sparse::SparseColMat<usize, f64>, ModesError> {
    let n = k.size();
    let mut triplets = Vec::new();
    for i in 0..n {
        for j in i.saturating_sub(k.bandwidth())..=i {
            let v = k.get(i, j);
            if v != 0.0 {
                triplets.push(faer::sparse::Triplet::new(i, j, v));
            }
        }
    }
    faer::sparse::SparseColMat::try_new_from_triplets(n, n, &triplets)
        .map_err(|e| ModesError::Sparse(format!("{e:?}")))
}

/// The subspace iteration of Bathe on the banded factor of K: the lowest `count` modes. The
/// solver of the set-up before faer's Krylov–Schur, slower (p = 2·count trial vectors, a
/// dense p × p eigenproblem per iteration) and without a completeness check of its own; kept
/// as the independent reference the tests compare the Krylov–Schur modes with, and as the
/// fallback of `solve` (`lowest_by_subspace_iteration` adds the check).
pub fn subspace_iteration(k: &SymBand, m: &SymBand, count: usize) -> Result<Modes, ModesError> {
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
        let exact = |j: usize| 2.0 - 2.0 * (j as f64 * std::f64::consts::PI / (n + 1) as f64).cos();
        let modes = modes_below(&k, &m, 0.5 * (exact(6) + exact(7)), 80).unwrap();
        assert_eq!(modes.len(), 6);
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
    /// θ = jπ/(n+1), φ_i ∝ sin(iθ). `copies` identical bars side by side, uncoupled, give
    /// each eigenvalue that many times.
    fn consistent_bars(n: usize, copies: usize) -> (SymBand, SymBand) {
        let mut k = SymBand::zeros(n * copies, 1);
        let mut m = SymBand::zeros(n * copies, 1);
        for c in 0..copies {
            for i in c * n..(c + 1) * n {
                k.add(i, i, 2.0);
                m.add(i, i, 4.0 / 6.0);
                if i + 1 < (c + 1) * n {
                    k.add(i + 1, i, -1.0);
                    m.add(i + 1, i, 1.0 / 6.0);
                }
            }
        }
        (k, m)
    }

    fn bar_eigenvalue(j: usize, n: usize) -> f64 {
        let th = j as f64 * std::f64::consts::PI / (n + 1) as f64;
        6.0 * (1.0 - th.cos()) / (2.0 + th.cos())
    }

    fn m_dot(m: &SymBand, a: &[f64], b: &[f64]) -> f64 {
        let mut mb = vec![0.0; b.len()];
        m.mul_vec(b, &mut mb);
        a.iter().zip(&mb).map(|(x, y)| x * y).sum()
    }

    #[test]
    fn krylov_schur_matches_the_closed_form_of_a_consistent_mass_bar() {
        let n = 3000;
        let (k, m) = consistent_bars(n, 1);
        let cut = 0.5 * (bar_eigenvalue(20, n) + bar_eigenvalue(21, n));
        let modes = modes_below(&k, &m, cut, 80).unwrap();
        assert_eq!(modes.len(), 20);
        for j in 0..20 {
            let exact = bar_eigenvalue(j + 1, n);
            let got = modes.eigenvalues[j];
            assert!(
                ((got - exact) / exact).abs() < 1e-9,
                "mode {j}: {got} vs {exact}"
            );
            // mass-normalised, and the shape of the closed form
            let phi = modes.shapes.column(j);
            let norm = m_dot(&m, phi.as_slice(), phi.as_slice());
            assert!((norm - 1.0).abs() < 1e-9, "mode {j}: φᵀMφ = {norm}");
            let th = (j + 1) as f64 * std::f64::consts::PI / (n + 1) as f64;
            let exact_shape: Vec<f64> = (0..n).map(|i| ((i + 1) as f64 * th).sin()).collect();
            let dot = m_dot(&m, &exact_shape, phi.as_slice());
            let ee = m_dot(&m, &exact_shape, &exact_shape);
            assert!((dot.abs() / ee.sqrt() - 1.0).abs() < 1e-9, "mode {j} shape");
        }
    }

    #[test]
    fn the_cut_off_selects_the_modes_below_it() {
        let n = 2000;
        let (k, m) = consistent_bars(n, 1);
        let cut = 0.5 * (bar_eigenvalue(7, n) + bar_eigenvalue(8, n));
        let below = modes_below(&k, &m, cut, 80).unwrap();
        assert_eq!(below.len(), 7);
        for j in 0..7 {
            let exact = bar_eigenvalue(j + 1, n);
            assert!(((below.eigenvalues[j] - exact) / exact).abs() < 1e-9);
        }
        // at most max_count, the lowest ones
        let capped = modes_below(&k, &m, cut, 5).unwrap();
        assert_eq!(capped.len(), 5);
        assert!((capped.eigenvalues[4] / bar_eigenvalue(5, n) - 1.0).abs() < 1e-9);
        // none below the cut-off: the lowest mode
        let lowest = modes_below(&k, &m, 0.5 * bar_eigenvalue(1, n), 80).unwrap();
        assert_eq!(lowest.len(), 1);
        assert!((lowest.eigenvalues[0] / bar_eigenvalue(1, n) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn krylov_schur_agrees_with_the_subspace_iteration() {
        let (k, m) = consistent_bars(1500, 1);
        let cut = 0.5 * (bar_eigenvalue(12, 1500) + bar_eigenvalue(13, 1500));
        let new = modes_below(&k, &m, cut, 80).unwrap();
        let old = subspace_iteration(&k, &m, 12).unwrap();
        for j in 0..12 {
            let (a, b) = (new.eigenvalues[j], old.eigenvalues[j]);
            assert!(((a - b) / b).abs() < 1e-9, "mode {j}: {a} vs {b}");
            let d = m_dot(
                &m,
                new.shapes.column(j).as_slice(),
                old.shapes.column(j).as_slice(),
            );
            assert!(d * d > 1.0 - 1e-9, "mode {j}: MAC {}", d * d);
        }
    }

    #[test]
    fn sturm_check_detects_a_missed_mode() {
        let n = 800;
        let (k, m) = consistent_bars(n, 1);
        let cut = 0.5 * (bar_eigenvalue(6, n) + bar_eigenvalue(7, n));
        let target = target(&k, &m, cut, 80).unwrap();
        assert!(matches!(target, Target::BelowCut { count: 6, .. }));
        let all: Vec<f64> = (1..=7).map(|j| bar_eigenvalue(j, n)).collect();
        assert_eq!(
            check_complete(&k, &m, &all[..6], target).unwrap(),
            Completeness::Complete { keep: 6 }
        );
        // the third mode missed, the seventh found in its place
        let mut missing = all.clone();
        missing.remove(2);
        match check_complete(&k, &m, &missing, target).unwrap() {
            Completeness::Missing { found, sturm, .. } => assert_eq!((found, sturm), (5, 6)),
            other => panic!("expected a missed mode, got {other:?}"),
        }
        // capped by the count: the shift between the 4th and the 5th proves the lowest 4
        let lowest = Target::Lowest { count: 4 };
        assert_eq!(
            check_complete(&k, &m, &all, lowest).unwrap(),
            Completeness::Complete { keep: 4 }
        );
        let mut gap = all.clone();
        gap.remove(1);
        assert!(matches!(
            check_complete(&k, &m, &gap, lowest).unwrap(),
            Completeness::Missing {
                found: 4,
                sturm: 5,
                ..
            }
        ));
    }

    #[test]
    fn a_mode_hidden_from_the_first_search_is_reported_missing_then_found() {
        // The third mode is deflated out of the operator before the first search, as a Krylov
        // space without a component along it would miss it.
        let n = 800;
        let (k, m) = consistent_bars(n, 1);
        let cut = 0.5 * (bar_eigenvalue(6, n) + bar_eigenvalue(7, n));
        let target = target(&k, &m, cut, 80).unwrap();
        let th = 3.0 * std::f64::consts::PI / (n + 1) as f64;
        let shape: Vec<f64> = (0..n).map(|i| ((i + 1) as f64 * th).sin()).collect();
        let scale = m_dot(&m, &shape, &shape).sqrt();
        let hidden = DMatrix::from_fn(n, 1, |i, _| shape[i] / scale);
        let mut op = ShiftInvert::new(&k, &m).unwrap();
        op.deflate(&hidden);
        match search_until_complete(&k, &m, target, &mut op, 0) {
            Err(ModesError::Missed { found, sturm, .. }) => assert_eq!((found, sturm), (5, 6)),
            other => panic!("expected a missed mode, got {other:?}"),
        }
        let mut op = ShiftInvert::new(&k, &m).unwrap();
        op.deflate(&hidden);
        let modes = search_until_complete(&k, &m, target, &mut op, 1).unwrap();
        assert_eq!(modes.len(), 6);
        for j in 0..6 {
            let exact = bar_eigenvalue(j + 1, n);
            assert!(
                ((modes.eigenvalues[j] - exact) / exact).abs() < 1e-9,
                "mode {j}"
            );
        }
    }

    #[test]
    fn searches_that_prove_no_complete_set_fall_back_to_the_subspace_iteration() {
        // The third mode is deflated out of the operator and no further search is allowed, so
        // the Krylov–Schur cannot find it; the fallback must, for either target.
        let n = 800;
        let (k, m) = consistent_bars(n, 1);
        let th = 3.0 * std::f64::consts::PI / (n + 1) as f64;
        let shape: Vec<f64> = (0..n).map(|i| ((i + 1) as f64 * th).sin()).collect();
        let scale = m_dot(&m, &shape, &shape).sqrt();
        let hidden = DMatrix::from_fn(n, 1, |i, _| shape[i] / scale);
        let cut = 0.5 * (bar_eigenvalue(6, n) + bar_eigenvalue(7, n));
        let below_cut = target(&k, &m, cut, 80).unwrap();
        for (target, count) in [(below_cut, 6), (Target::Lowest { count: 4 }, 4)] {
            let mut op = ShiftInvert::new(&k, &m).unwrap();
            op.deflate(&hidden);
            let (modes, solver) = solve(&k, &m, target, &mut op, 0).unwrap();
            assert_eq!(solver, Solver::SubspaceIteration, "{target:?}");
            assert_eq!(modes.len(), count);
            for j in 0..count {
                let exact = bar_eigenvalue(j + 1, n);
                let got = modes.eigenvalues[j];
                assert!(((got - exact) / exact).abs() < 1e-9, "mode {j}: {got}");
            }
            // with one deflated search allowed, the Krylov–Schur finds the hidden mode itself
            let mut op = ShiftInvert::new(&k, &m).unwrap();
            op.deflate(&hidden);
            let (again, solver) = solve(&k, &m, target, &mut op, 1).unwrap();
            assert_eq!(solver, Solver::KrylovSchur, "{target:?}");
            for j in 0..count {
                let d = m_dot(
                    &m,
                    modes.shapes.column(j).as_slice(),
                    again.shapes.column(j).as_slice(),
                );
                assert!(d * d > 1.0 - 1e-9, "mode {j}: MAC {}", d * d);
            }
        }
    }

    #[test]
    fn the_rayleigh_ritz_step_separates_a_mixed_basis_of_two_clusters() {
        // Two identical bars: the first eigenvalue twice, the second twice. A basis of those
        // four eigenvectors mixed across both clusters, one direction given twice and one
        // with an imaginary-part-like zero vector, must give the four exact eigenpairs.
        let nodes = 500;
        let (k, m) = consistent_bars(nodes, 2);
        let n = 2 * nodes;
        let op = ShiftInvert::new(&k, &m).unwrap();
        let z_of = |j: usize, bar: usize| {
            let th = j as f64 * std::f64::consts::PI / (nodes + 1) as f64;
            let mut phi = vec![0.0; n];
            for i in 0..nodes {
                phi[bar * nodes + i] = ((i + 1) as f64 * th).sin();
            }
            let mut z = vec![0.0; n];
            op.m.mul_lt(&phi, &mut z);
            let norm = z.iter().map(|x| x * x).sum::<f64>().sqrt();
            z.iter().map(|x| x / norm).collect::<Vec<f64>>()
        };
        let e = [z_of(1, 0), z_of(1, 1), z_of(2, 0), z_of(2, 1)];
        let mix = |c: [f64; 4]| -> Vec<f64> {
            (0..n)
                .map(|i| (0..4).map(|j| c[j] * e[j][i]).sum())
                .collect()
        };
        let parts = vec![
            mix([1.0, 0.5, 0.3, 0.0]),
            vec![0.0; n],
            mix([0.2, -1.0, 0.0, 0.7]),
            mix([2.0, 1.0, 0.6, 0.0]),
            mix([0.0, 0.3, 1.0, 1.0]),
            mix([0.5, 0.0, -1.0, 0.4]),
        ];
        let basis = op.orthonormal(parts.into_iter());
        assert_eq!(basis.ncols(), 4, "the copy and the zero vector are dropped");
        let modes = op.as_modes(op.rayleigh_ritz(&basis));
        assert_eq!(modes.len(), 4);
        for j in 0..4 {
            let exact = bar_eigenvalue(j / 2 + 1, nodes);
            let got = modes.eigenvalues[j];
            // 1e-10: the closed form's 1 − cos θ loses 6e-12 to cancellation itself
            assert!(
                ((got - exact) / exact).abs() < 1e-10,
                "mode {j}: {got} vs {exact}"
            );
            // an eigenvector, not a mixture across the clusters
            let phi = modes.shapes.column(j);
            let (mut kphi, mut mphi) = (vec![0.0; n], vec![0.0; n]);
            k.mul_vec(phi.as_slice(), &mut kphi);
            m.mul_vec(phi.as_slice(), &mut mphi);
            let residual: f64 = kphi
                .iter()
                .zip(&mphi)
                .map(|(a, b)| (a - got * b).powi(2))
                .sum::<f64>()
                .sqrt();
            let scale = kphi.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!(residual < 1e-10 * scale, "mode {j}: residual {residual:e}");
            for i in 0..=j {
                let (a, b) = (modes.shapes.column(i), modes.shapes.column(j));
                let d = m_dot(&m, a.as_slice(), b.as_slice());
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((d - want).abs() < 1e-12, "φ{i}ᵀMφ{j} = {d}");
            }
        }
    }

    #[test]
    fn repeated_eigenvalues_are_all_found() {
        // Two identical uncoupled bars: every eigenvalue twice. A Krylov space holds one
        // vector of each two-dimensional eigenspace in exact arithmetic; round-off or the
        // deflated searches bring the other, and the Sturm count proves both are there.
        let n = 700;
        let (k, m) = consistent_bars(n, 2);
        let cut = 0.5 * (bar_eigenvalue(5, n) + bar_eigenvalue(6, n));
        let modes = modes_below(&k, &m, cut, 80).unwrap();
        assert_eq!(modes.len(), 10);
        for j in 0..10 {
            let exact = bar_eigenvalue(j / 2 + 1, n);
            let got = modes.eigenvalues[j];
            assert!(
                ((got - exact) / exact).abs() < 1e-9,
                "mode {j}: {got} vs {exact}"
            );
            for i in 0..=j {
                let (a, b) = (modes.shapes.column(i), modes.shapes.column(j));
                let d = m_dot(&m, a.as_slice(), b.as_slice());
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((d - want).abs() < 1e-9, "φ{i}ᵀMφ{j} = {d}");
            }
        }
    }

    #[test]
    fn copies_and_unconverged_ritz_pairs_are_not_kept() {
        // Modes of a bar, as a search might return them: the second twice (a copy, as faer's
        // self-adjoint Krylov–Schur returned within a cluster), the third perturbed (not
        // converged).
        let n = 800;
        let (k, m) = consistent_bars(n, 1);
        let exact = modes_below(
            &k,
            &m,
            0.5 * (bar_eigenvalue(4, n) + bar_eigenvalue(5, n)),
            80,
        )
        .unwrap();
        assert_eq!(exact.len(), 4);
        let mut shapes = exact.shapes.clone().insert_column(2, 0.0);
        shapes.set_column(2, &exact.shapes.column(1));
        shapes[(n / 3, 3)] += 1e-3;
        let mut eigenvalues = exact.eigenvalues.clone();
        eigenvalues.insert(2, exact.eigenvalues[1]);
        let found = Modes {
            eigenvalues,
            shapes,
        };
        let none = Modes {
            eigenvalues: vec![],
            shapes: DMatrix::zeros(n, 0),
        };
        let kept = new_modes(&k, &m, &none, &found);
        assert_eq!(
            kept.eigenvalues,
            vec![
                exact.eigenvalues[0],
                exact.eigenvalues[1],
                exact.eigenvalues[3]
            ]
        );
        // and none of them again once they are known
        assert!(new_modes(&k, &m, &kept, &found).is_empty());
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
