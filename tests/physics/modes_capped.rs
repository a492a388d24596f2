//! The count-capped modes (more modes below the cut-off than `max_count`, and `lowest_modes`),
//! proved by the Sturm count, against the dense solution of every eigenvalue: the bundled
//! campaign's three-span bridge (1,869 DOFs, 126 modes below 100 Hz, every eigenvalue three
//! times up to round-off, because the three simple spans are identical), whose clusters made
//! faer's Krylov–Schur return copies of Ritz vectors; and uncoupled identical bars whose
//! exactly repeated eigenvalues straddle the cap, against their closed form. Also the Sturm
//! count itself against the dense count at every gap of the bridge's spectrum, strongly
//! indefinite shifts included, and the dense solution's pairing of values and vectors.

use bridgebounds::model::banded::SymBand;
use bridgebounds::model::bridge::Bridge;
use bridgebounds::model::modes::{
    dense_generalized, lowest_modes, modes_below_with_solver, Modes, Solver,
};
use nalgebra::DMatrix;
use std::sync::OnceLock;

/// The bundled bridge's K and M, and its dense eigen solution (ascending, M-normalised).
struct Bundled {
    k: SymBand,
    m: SymBand,
    values: Vec<f64>,
    vectors: DMatrix<f64>,
}

/// Built once for the tests of this file (the dense solve of 1,869 DOFs is the slow part).
fn bundled() -> &'static Bundled {
    static BUNDLED: OnceLock<Bundled> = OnceLock::new();
    BUNDLED.get_or_init(|| {
        let path = crate::support::root().join("recordings/cypress-bayou/bridge.toml");
        let bridge = Bridge::from_file(&path).unwrap();
        let map = bridge.fe.dof_map(bridge.fe.is_flat_grillage()).unwrap();
        let (k, m) = bridge.fe.assemble(&map);
        let (values, vectors) = dense_generalized(&k.to_dense(), &m.to_dense()).unwrap();
        Bundled {
            k,
            m,
            values,
            vectors,
        }
    })
}

fn m_dot(m: &SymBand, a: &[f64], b: &[f64]) -> f64 {
    let mut mb = vec![0.0; b.len()];
    m.mul_vec(b, &mut mb);
    a.iter().zip(&mb).map(|(x, y)| x * y).sum()
}

/// Checks `got` against the lowest modes of a reference (eigenvalues `values`, M-normalised
/// shapes `vectors`): eigenvalues to 1e-9 relative, each shape's share in the span of the
/// reference's shapes of its cluster (equal eigenvalues to 1e-6, the MAC for a single mode)
/// at least 1 − 1e-12, and the shapes M-orthonormal to 1e-9.
fn assert_matches(m: &SymBand, got: &Modes, values: &[f64], vectors: &DMatrix<f64>, what: &str) {
    let (mut eig, mut share_gap) = (0.0f64, 0.0f64);
    for i in 0..got.len() {
        let phi = got.shapes.column(i);
        eig = eig.max((got.eigenvalues[i] / values[i] - 1.0).abs());
        let share: f64 = (0..values.len())
            .filter(|&j| (values[j] / values[i] - 1.0).abs() < 1e-6)
            .map(|j| m_dot(m, phi.as_slice(), vectors.column(j).as_slice()).powi(2))
            .sum();
        share_gap = share_gap.max(1.0 - share);
        for j in 0..=i {
            let d = m_dot(m, phi.as_slice(), got.shapes.column(j).as_slice());
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((d - want).abs() < 1e-9, "{what}: φ{i}ᵀMφ{j} = {d:e}");
        }
    }
    eprintln!(
        "{what}: {} modes, eigenvalues within {eig:.1e} of the reference, cluster shares ≥ 1 − {share_gap:.1e}",
        got.len()
    );
    assert!(eig < 1e-9, "{what}: eigenvalues differ by {eig:e}");
    assert!(
        share_gap < 1e-12,
        "{what}: a shape's share is 1 − {share_gap:e}"
    );
}

#[test]
fn capped_modes_of_the_bundled_bridge_match_the_dense_solution() {
    let b = bundled();
    assert_eq!(b.k.size(), 1869);
    let cut = (2.0 * std::f64::consts::PI * 100.0f64).powi(2);
    let below = b.values.iter().filter(|l| **l < cut).count();
    assert_eq!(below, 126, "modes below 100 Hz");
    // The set-up's default (100 Hz, at most 80), predict's 30, and caps that end a cluster of
    // three (78), take one or two of the next (79, 80) or all of it (81).
    // Each through faer's Krylov–Schur, not its fallback (30 is the request of 34 on which
    // faer's self-adjoint Krylov–Schur hung).
    for cap in [80, 30, 78, 79, 81] {
        let (modes, solver) = modes_below_with_solver(&b.k, &b.m, cut, cap).unwrap();
        assert_eq!(solver, Solver::KrylovSchur, "cap {cap}");
        assert_eq!(modes.len(), cap);
        assert_matches(&b.m, &modes, &b.values, &b.vectors, &format!("cap {cap}"));
    }
    // `bridgebounds model modes --count 10`: no cut-off
    let (lowest, solver) = modes_below_with_solver(&b.k, &b.m, f64::INFINITY, 10).unwrap();
    assert_eq!(solver, Solver::KrylovSchur, "lowest 10");
    assert_eq!(lowest.len(), 10);
    assert_matches(&b.m, &lowest, &b.values, &b.vectors, "lowest 10");
    let same = lowest_modes(&b.k, &b.m, 10).unwrap();
    assert_eq!(same.eigenvalues, lowest.eigenvalues);
}

#[test]
fn the_dense_solution_pairs_every_eigenvalue_with_its_vector() {
    // nalgebra's SymmetricEigen alone swapped two of these pairs (see `dense_generalized`).
    let b = bundled();
    let n = b.k.size();
    let (mut kx, mut mx) = (vec![0.0; n], vec![0.0; n]);
    let mut worst = 0.0f64;
    for j in 0..n {
        let x = b.vectors.column(j);
        b.k.mul_vec(x.as_slice(), &mut kx);
        b.m.mul_vec(x.as_slice(), &mut mx);
        let norm = kx.iter().map(|v| v * v).sum::<f64>().sqrt();
        let residual = kx
            .iter()
            .zip(&mx)
            .map(|(a, c)| (a - b.values[j] * c).powi(2))
            .sum::<f64>()
            .sqrt();
        worst = worst.max(residual / norm);
    }
    eprintln!("dense solution of the bundled bridge: relative residuals ≤ {worst:.1e}");
    assert!(worst < 1e-6, "a residual of {worst:e}");
}

#[test]
fn the_sturm_count_equals_the_dense_count_at_every_gap_of_the_spectrum() {
    let b = bundled();
    let n = b.values.len();
    let mut shifts = 0;
    for i in 0..n - 1 {
        let (a, c) = (b.values[i], b.values[i + 1]);
        // a gap, not a cluster of equal eigenvalues up to round-off
        if c <= a * (1.0 + 1e-6) {
            continue;
        }
        // the middle of the gap, and just above the eigenvalue below it
        for s in [0.5 * (a + c), a + 1e-4 * (c - a)] {
            assert_eq!(b.k.count_below(&b.m, s), Some(i + 1), "shift {s:e}");
            shifts += 1;
        }
    }
    // Every gap of the spectrum: up to the top, where K − σM has all but a few of its 1,869
    // pivots negative; in the middle, half of them.
    assert!(shifts > 1000, "{shifts} shifts");
    assert_eq!(b.k.count_below(&b.m, 0.5 * b.values[0]), Some(0));
    assert_eq!(b.k.count_below(&b.m, 2.0 * b.values[n - 1]), Some(n));
}

/// `copies` identical uncoupled bars of `nodes` interior nodes, consistent mass of linear
/// elements: K = tridiag(−1, 2, −1), M = tridiag(1, 4, 1)/6 per bar; each eigenvalue
/// λ_j = 6(1 − cos θ)/(2 + cos θ), θ = jπ/(nodes + 1), `copies` times, with shapes sin(iθ) on
/// any one bar.
fn identical_bars(nodes: usize, copies: usize) -> (SymBand, SymBand) {
    let n = nodes * copies;
    let (mut k, mut m) = (SymBand::zeros(n, 1), SymBand::zeros(n, 1));
    for i in 0..n {
        k.add(i, i, 2.0);
        m.add(i, i, 4.0 / 6.0);
        if (i + 1) % nodes != 0 {
            k.add(i + 1, i, -1.0);
            m.add(i + 1, i, 1.0 / 6.0);
        }
    }
    (k, m)
}

/// λ_j of one bar of `nodes` interior nodes.
fn bar_eigenvalue(j: usize, nodes: usize) -> f64 {
    let th = j as f64 * std::f64::consts::PI / (nodes + 1) as f64;
    6.0 * (1.0 - th.cos()) / (2.0 + th.cos())
}

/// The closed form of `identical_bars`: the lowest `count` eigenvalues and M-normalised shapes.
fn bars_closed_form(nodes: usize, copies: usize, count: usize) -> (Vec<f64>, DMatrix<f64>) {
    let (_, m) = identical_bars(nodes, copies);
    let n = nodes * copies;
    let mut values = Vec::new();
    let mut vectors = DMatrix::zeros(n, count);
    for c in 0..count {
        let (j, bar) = (c / copies + 1, c % copies);
        let th = j as f64 * std::f64::consts::PI / (nodes + 1) as f64;
        values.push(bar_eigenvalue(j, nodes));
        for i in 0..nodes {
            vectors[(bar * nodes + i, c)] = ((i + 1) as f64 * th).sin();
        }
        let norm = m_dot(
            &m,
            vectors.column(c).as_slice(),
            vectors.column(c).as_slice(),
        );
        vectors.column_mut(c).scale_mut(1.0 / norm.sqrt());
    }
    (values, vectors)
}

#[test]
fn an_exactly_repeated_eigenvalue_straddling_the_cap() {
    // Three bars of 400 nodes (1,200 DOFs, the Krylov–Schur path): the cap of 4 or 5 takes one
    // or two of the three equal second eigenvalues, and the Sturm shift must go after all three.
    let (nodes, copies) = (400, 3);
    let (k, m) = identical_bars(nodes, copies);
    let (values, vectors) = bars_closed_form(nodes, copies, 9);
    for cap in [4, 5, 6] {
        let (modes, solver) = modes_below_with_solver(&k, &m, f64::INFINITY, cap).unwrap();
        assert_eq!(solver, Solver::KrylovSchur, "cap {cap}");
        assert_eq!(modes.len(), cap);
        assert_matches(&m, &modes, &values, &vectors, &format!("bars, cap {cap}"));
    }
    // capped by the count, with nine eigenvalues below the cut-off
    let cut = 0.5 * (bar_eigenvalue(3, nodes) + bar_eigenvalue(4, nodes));
    let (modes, solver) = modes_below_with_solver(&k, &m, cut, 5).unwrap();
    assert_eq!(solver, Solver::KrylovSchur, "cut-off and cap 5");
    assert_eq!(modes.len(), 5);
    assert_matches(&m, &modes, &values, &vectors, "bars, cut-off and cap 5");
}
