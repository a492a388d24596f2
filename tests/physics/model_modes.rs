//! The bridge's modes by faer's Krylov–Schur with the Sturm check (`modes::modes_below`, the
//! set-up of `BridgeSystem::new`) against two independent references: the closed form of a
//! simply supported beam, and the subspace iteration that served before
//! (`modes::subspace_iteration`, 80 modes as the set-up computed them) on grillages of 2,150
//! and 8,620 DOFs. Eigenvalues agree to 1e-9 on the grillages (measured: 1e-11 and 5e-10)
//! and to 5e-9 on the beam (measured: 3.3e-9 on its lowest mode, 1.0e-9 on the second, where
//! the subspace iteration's are the higher ones, and both are Ritz values, upper bounds: its
//! projected stiffness X̄ᵀY takes the banded solves of the beam's ill-conditioned K as exact),
//! mode shapes by their MAC within clusters of equal frequencies to 1e-9, and a crossing's
//! responses through either set of modes to 1e-9 of the peak.

use crate::reference;
use bridgebounds::dynamics::system::{
    BridgeSystem, ModalOptions, ResponseKind, ResponseLocation, ResponseSpec,
};
use bridgebounds::dynamics::vbi::{solve, Crossing, SolveOptions};
use bridgebounds::model::banded::SymBand;
use bridgebounds::model::bridge::{Bridge, BridgeSpec};
use bridgebounds::model::modes::{subspace_iteration, Modes};
use bridgebounds::model::road::{synthesize, Band, RoughnessPsd};
use bridgebounds::model::vehicle::Vehicle;
use std::path::{Path, PathBuf};

fn paper_dir() -> PathBuf {
    crate::support::root().join("examples/paper")
}

/// The paper's bridge with `girders` × `elements` over the same deck (as `bench_vbi`).
fn paper_grillage(girders: usize, elements: usize) -> Bridge {
    let path = paper_dir().join("bridge.toml");
    let mut spec: BridgeSpec = toml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    spec.girders = girders;
    spec.elements_per_girder = elements;
    spec.girder_spacing = 8.52 / (girders - 1) as f64;
    Bridge::from_spec(spec, &path).unwrap()
}

const L: f64 = 25.0;
const E: f64 = 2.87e9;
const I: f64 = 2.9;
const MU: f64 = 2303.0;

/// A single simply supported girder, fine enough (300 elements, > 700 DOFs) for the
/// Krylov–Schur path.
fn ss_beam(elements: usize) -> Bridge {
    let text = format!(
        r#"
name = "ss-beam"
span_lengths = [{L}]
approach_length = 0.0
girders = 1
elements_per_girder = {elements}
deck_width = 4.0
[girder]
E = {E}
poisson = 0.2
A = 1.0
Iy = {I}
Iz = 10.0
J = 50.0
mass_per_length = {MU}
depth = 2.0
"#
    );
    let spec: BridgeSpec = toml::from_str(&text).unwrap();
    Bridge::from_spec(spec, Path::new("ss-beam.toml")).unwrap()
}

/// φaᵀ M φb.
fn m_dot(m: &SymBand, a: &[f64], b: &[f64]) -> f64 {
    let mut mb = vec![0.0; b.len()];
    m.mul_vec(b, &mut mb);
    a.iter().zip(&mb).map(|(x, y)| x * y).sum()
}

/// How far two sets of modes are apart.
struct Agreement {
    /// Largest relative difference from the reference's eigenvalues.
    eigenvalue: f64,
    /// Smallest share of a mode shape in the span of the reference's shapes of its cluster
    /// (equal frequencies to 1e-6): the MAC for a single mode, its sum over a degenerate one.
    mac: f64,
}

fn compare(m: &SymBand, got: &Modes, reference: &Modes) -> Agreement {
    let mut worst = Agreement {
        eigenvalue: 0.0,
        mac: 1.0,
    };
    for i in 0..got.len() {
        let (a, b) = (got.eigenvalues[i], reference.eigenvalues[i]);
        worst.eigenvalue = worst.eigenvalue.max(((a - b) / b).abs());
        let cluster: Vec<usize> = (0..reference.len())
            .filter(|&j| (reference.eigenvalues[j] / b - 1.0).abs() < 1e-6)
            .collect();
        let phi = got.shapes.column(i);
        let norm = m_dot(m, phi.as_slice(), phi.as_slice());
        let share: f64 = cluster
            .iter()
            .map(|&j| {
                let r = reference.shapes.column(j);
                let d = m_dot(m, phi.as_slice(), r.as_slice());
                d * d / (norm * m_dot(m, r.as_slice(), r.as_slice()))
            })
            .sum();
        worst.mac = worst.mac.min(share);
    }
    worst
}

/// The set-up's modes against 80 modes of the subspace iteration, truncated at the cut-off;
/// eigenvalues to `tolerance`.
fn check_against_subspace_iteration(sys: &BridgeSystem, tolerance: f64) -> Modes {
    let reference = subspace_iteration(&sys.stiffness, &sys.mass, 80).unwrap();
    let cut = sys.options.max_frequency_hz;
    let below = (0..reference.len())
        .filter(|&i| reference.frequency_hz(i) <= cut)
        .count();
    assert_eq!(sys.modes.len(), below, "modes below {cut} Hz");
    let a = compare(&sys.mass, &sys.modes, &reference);
    eprintln!(
        "{} DOFs, {} modes: eigenvalues within {:.2e} of the subspace iteration's, MAC ≥ 1 − {:.2e}",
        sys.map.n_free,
        sys.modes.len(),
        a.eigenvalue,
        1.0 - a.mac
    );
    assert!(
        a.eigenvalue < tolerance,
        "eigenvalues differ by {:e}",
        a.eigenvalue
    );
    assert!(a.mac > 1.0 - 1e-9, "MAC {}", a.mac);
    reference.truncated(below)
}

#[test]
fn ss_beam_modes_match_the_closed_form_and_the_subspace_iteration() {
    let sys = BridgeSystem::new(ss_beam(300), ModalOptions::default()).unwrap();
    assert!(
        sys.map.n_free > 700,
        "{} DOFs take the dense path",
        sys.map.n_free
    );
    check_against_subspace_iteration(&sys, 5e-9);
    let bending: Vec<f64> = sys
        .describe_modes(&sys.modes)
        .iter()
        .filter(|d| d.family == "vertical bending")
        .map(|d| d.frequency_hz)
        .collect();
    // f_n = n²π/(2L²)·√(EI/m) below 100 Hz: n = 1..4
    assert_eq!(bending.len(), 4, "bending modes {bending:?}");
    for (n, got) in (1..=4).zip(&bending) {
        let exact = reference::ss_beam_frequency(n, L, E * I, MU);
        assert!(
            ((got - exact) / exact).abs() < 1e-6,
            "mode {n}: {got} Hz vs {exact} Hz"
        );
    }
}

/// One crossing's deflection and moment at midspan of the girder under the right lane.
fn crossing_responses(sys: &BridgeSystem, girders: usize) -> Vec<Vec<f64>> {
    let dir = paper_dir();
    let vehicle = Vehicle::load(dir.join("truck.toml").to_str().unwrap()).unwrap();
    let lane = sys.bridge.lane("right").unwrap().center;
    let loc = ResponseLocation {
        span: 1,
        girder: (girders * 4 + 4) / 5,
        x_fraction: 0.5,
    };
    let outs: Vec<ResponseSpec> = [ResponseKind::Deflection, ResponseKind::Moment]
        .into_iter()
        .map(|kind| sys.response(kind, loc.clone()).unwrap())
        .collect();
    let crossing = Crossing::over(sys, &vehicle, 20.0, lane, 1e-3);
    let psd = RoughnessPsd::from_name("good").unwrap();
    let road = synthesize(
        &psd,
        Band::default(),
        crossing.x_start - 15.0,
        crossing.x_end - crossing.x_start + 30.0,
        0.02,
        &[-0.9, 0.9],
        1,
    )
    .unwrap();
    solve(
        sys,
        &vehicle,
        &road,
        &crossing,
        &outs,
        &SolveOptions::default(),
    )
    .unwrap()
    .responses
}

#[test]
fn grillage_modes_and_responses_match_the_subspace_iteration() {
    let (girders, elements) = (10, 72);
    let sys =
        BridgeSystem::new(paper_grillage(girders, elements), ModalOptions::default()).unwrap();
    let reference = check_against_subspace_iteration(&sys, 1e-9);
    // The same crossing through the reference's modes (damping from the same Rayleigh α, β).
    let mut old =
        BridgeSystem::new(paper_grillage(girders, elements), ModalOptions::default()).unwrap();
    old.modal_damping = reference
        .eigenvalues
        .iter()
        .map(|l| old.rayleigh_alpha + old.rayleigh_beta * l)
        .collect();
    old.modes = reference;
    let (new, old) = (
        crossing_responses(&sys, girders),
        crossing_responses(&old, girders),
    );
    for (a, b) in new.iter().zip(&old) {
        let peak = b.iter().fold(0.0f64, |p, v| p.max(v.abs()));
        let diff = a
            .iter()
            .zip(b)
            .fold(0.0f64, |d, (x, y)| d.max((x - y).abs()));
        assert!(peak > 0.0 && diff < 1e-9 * peak, "{diff:e} of {peak:e}");
    }
}

#[test]
fn largest_grillage_modes_match_the_subspace_iteration() {
    let sys = BridgeSystem::new(paper_grillage(20, 144), ModalOptions::default()).unwrap();
    assert_eq!(sys.map.n_free, 8620);
    check_against_subspace_iteration(&sys, 1e-9);
}
