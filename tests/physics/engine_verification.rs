//! Verification of the VBI engine against closed-form and independent solutions:
//! simply supported beam frequencies and static deflection, Frýba's moving force, the
//! sprung-mass benchmark (independent RK4 modal integration in `common::reference`),
//! support reactions of a parked vehicle, the slow-crossing limit, and the fast modal
//! solver against the full physical-coordinate solve on a small grillage.

use crate::reference;
use bridgebounds::dynamics::physical::solve_physical;
use bridgebounds::dynamics::system::{BridgeSystem, ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::dynamics::vbi::{solve, Crossing, SolveOptions};
use bridgebounds::model::bridge::{Bridge, BridgeSpec};
use bridgebounds::model::road::{synthesize, Band, RoadProfile, RoughnessPsd};
use bridgebounds::model::vehicle::Vehicle;
use std::path::Path;

const L: f64 = 25.0;
const E: f64 = 2.87e9;
const I: f64 = 2.9;
const MU: f64 = 2303.0;

/// A single simply supported girder (the Biggs / Yang & Yau beam), undamped.
fn beam(elements: usize, damping_ratio: f64) -> Bridge {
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
[damping]
ratio = {damping_ratio}
"#
    );
    let spec: BridgeSpec = toml::from_str(&text).unwrap();
    Bridge::from_spec(spec, Path::new("ss-beam.toml")).unwrap()
}

fn small_grillage() -> Bridge {
    let text = r#"
name = "small-grillage"
span_lengths = [10.0]
approach_length = 8.0
girders = 3
girder_spacing = 2.0
elements_per_girder = 8
deck_width = 6.0
[girder]
E = 3.0e10
poisson = 0.2
A = 0.4
Iy = 0.06
Iz = 0.01
J = 0.008
weight_per_length = 12000.0
depth = 1.0
neutral_axis_height = 0.45
[deck]
thickness = 0.2
E = 2.5e10
density = 2400.0
[diaphragm]
E = 2.5e10
A = 0.1
Iy = 0.005
Iz = 0.001
J = 0.004
weight_per_length = 2400.0
[diaphragms]
stations = "ends-and-midspan"
"#;
    let spec: BridgeSpec = toml::from_str(text).unwrap();
    Bridge::from_spec(spec, Path::new("small.toml")).unwrap()
}

fn all_modes() -> ModalOptions {
    ModalOptions {
        max_frequency_hz: f64::INFINITY,
        max_modes: usize::MAX,
        static_correction: true,
    }
}

fn midspan(
    kind: ResponseKind,
    sys: &BridgeSystem,
    girder: usize,
) -> bridgebounds::dynamics::system::ResponseSpec {
    sys.response(
        kind,
        ResponseLocation {
            span: 1,
            girder,
            x_fraction: 0.5,
        },
    )
    .unwrap()
}

fn peak_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

#[test]
fn simply_supported_beam_frequencies_within_half_a_percent() {
    let sys = BridgeSystem::new(
        beam(20, 0.0),
        ModalOptions {
            max_modes: 12,
            max_frequency_hz: f64::INFINITY,
            static_correction: true,
        },
    )
    .unwrap();
    let desc = sys.describe_modes(&sys.modes);
    let bending: Vec<f64> = desc
        .iter()
        .filter(|d| d.family == "vertical bending")
        .map(|d| d.frequency_hz)
        .collect();
    for n in 1..=3 {
        let exact = reference::ss_beam_frequency(n, L, E * I, MU);
        let got = bending[n - 1];
        assert!(
            ((got - exact) / exact).abs() < 0.005,
            "mode {n}: {got} Hz vs {exact} Hz"
        );
    }
    // and the half-wave count of the n-th bending mode is n
    let waves: Vec<usize> = desc
        .iter()
        .filter(|d| d.family == "vertical bending")
        .map(|d| d.longitudinal_half_waves)
        .take(3)
        .collect();
    assert_eq!(waves, vec![1, 2, 3]);
}

#[test]
fn midspan_point_load_gives_pl3_over_48ei() {
    let sys = BridgeSystem::new(beam(10, 0.0), ModalOptions::default()).unwrap();
    let p = 1.0e5;
    let d = sys.static_displacement(&[(L / 2.0, 2.0, p)]).unwrap();
    let resp = midspan(ResponseKind::Deflection, &sys, 1);
    let got = resp.functional.eval(&d);
    let exact = -p * L.powi(3) / (48.0 * E * I);
    assert!(((got - exact) / exact).abs() < 0.005, "{got} vs {exact}");
    // the moment functional gives PL/4 and the strain PL/4·c/EI
    let m = midspan(ResponseKind::Moment, &sys, 1).functional.eval(&d);
    assert!((m - p * L / 4.0).abs() < 1e-6 * p * L, "moment {m}");
    let s = midspan(ResponseKind::Strain, &sys, 1).functional.eval(&d);
    assert!((s - p * L / 4.0 * 1.0 / (E * I)).abs() < 1e-9, "strain {s}");
    // a load off the girder line on a single beam adds only torsion, not deflection at the axis
}

#[test]
fn moving_force_matches_fryba_series() {
    let sys = BridgeSystem::new(beam(20, 0.0), ModalOptions::default()).unwrap();
    let mut text = include_str!("../../examples/vehicles/moving-force.toml").to_string();
    let p = 5750.0 * 9.81;
    text = text.replace("magnitude = 1.0e5", &format!("magnitude = {p}"));
    let vehicle = Vehicle::from_toml(&text, Path::new("force.toml")).unwrap();
    let out = vec![midspan(ResponseKind::Deflection, &sys, 1)];
    for speed in [27.78, 119.5] {
        let crossing = Crossing::over(&sys, &vehicle, speed, 2.0, 5e-4);
        let road = RoadProfile::flat(-5.0, 40.0, 0.05);
        let sol = solve(
            &sys,
            &vehicle,
            &road,
            &crossing,
            &out,
            &SolveOptions::default(),
        )
        .unwrap();
        let (peak_ref, _) =
            reference::fryba_peak_midspan(L, E * I, MU, p, speed, 0.0, 25, L / speed, 1e-4);
        let peak = peak_abs(&sol.responses[0]);
        assert!(
            ((peak - peak_ref) / peak_ref).abs() < 0.01,
            "v = {speed}: {peak} vs {peak_ref}"
        );
        // the whole history, not only the peak
        let mut worst = 0.0f64;
        for (k, &t) in sol.time.iter().enumerate() {
            let r = -reference::fryba_moving_force(L, E * I, MU, p, speed, 0.0, L / 2.0, t, 25);
            worst = worst.max((sol.responses[0][k] - r).abs());
        }
        assert!(
            worst < 0.01 * peak_ref,
            "v = {speed}: history differs by {worst} m (peak {peak_ref})"
        );
    }
}

#[test]
fn sprung_mass_matches_independent_rk4_reference() {
    let params = reference::SprungMassParams::yang_yau_benchmark();
    let reference = reference::sprung_mass_on_beam(&params);
    let sys = BridgeSystem::new(
        beam(20, 0.0),
        ModalOptions {
            max_modes: 10,
            max_frequency_hz: f64::INFINITY,
            static_correction: true,
        },
    )
    .unwrap();
    let vehicle = Vehicle::load("sprung-mass").unwrap();
    let out = vec![midspan(ResponseKind::Deflection, &sys, 1)];
    let mut crossing = Crossing::over(&sys, &vehicle, params.speed, 2.0, 2.5e-4);
    crossing.x_end = L;
    let road = RoadProfile::flat(-5.0, 40.0, 0.05);
    let sol = solve(
        &sys,
        &vehicle,
        &road,
        &crossing,
        &out,
        &SolveOptions::default(),
    )
    .unwrap();
    let ref_peak = peak_abs(&reference.midspan_deflection);
    let peak = peak_abs(&sol.responses[0]);
    assert!(
        ((peak - ref_peak) / ref_peak).abs() < 0.005,
        "peak {peak} vs {ref_peak}"
    );
    assert!((ref_peak - 2.408e-3).abs() < 0.005e-3);
    // vehicle acceleration while on the beam, from the contact force: a = F/M − g
    let m = 5750.0;
    let acc: Vec<f64> = sol.contact_forces[0].iter().map(|f| f / m - 9.81).collect();
    let ref_acc = reference
        .vehicle_acceleration
        .iter()
        .zip(&reference.time)
        .filter(|(_, &t)| t <= reference.t_leave)
        .fold(0.0f64, |a, (v, _)| a.max(v.abs()));
    let our_acc = peak_abs(&acc);
    assert!(
        ((our_acc - ref_acc) / ref_acc).abs() < 0.03,
        "acceleration {our_acc} vs {ref_acc}"
    );
}

#[test]
fn parked_vehicle_reactions_sum_to_its_weight() {
    let bridge = small_grillage();
    let sys = BridgeSystem::new(bridge, ModalOptions::default()).unwrap();
    let vehicle = Vehicle::load("dump-truck-2-axle").unwrap();
    let lane = 3.0;
    let x_front = 7.5;
    let loads: Vec<(f64, f64, f64)> = vehicle
        .contacts
        .iter()
        .map(|c| (x_front - c.x, lane + c.y, c.static_load))
        .collect();
    let d = sys.static_displacement(&loads).unwrap();
    // Reaction at every restrained uz: minus the sum of element end forces there.
    let fe = &sys.bridge.fe;
    let mut full = vec![[0.0f64; 6]; fe.nodes.len()];
    for e in &fe.elements {
        let (ke, _) = fe.element_matrices(e);
        let eqs = fe.element_eqs(e, &sys.map);
        let de: Vec<f64> = eqs.iter().map(|q| q.map(|i| d[i]).unwrap_or(0.0)).collect();
        for a in 0..12 {
            let f: f64 = (0..12).map(|b| ke[(a, b)] * de[b]).sum();
            full[e.nodes[a / 6]][a % 6] += f;
        }
    }
    let reaction: f64 = fe
        .supports
        .iter()
        .filter(|s| s.fixed[2])
        .map(|s| full[s.node][2])
        .sum::<f64>();
    let weight = vehicle.total_weight();
    assert!(
        ((reaction - weight) / weight).abs() < 1e-9,
        "reactions {reaction} vs weight {weight}"
    );
}

#[test]
fn slow_crossing_reproduces_the_static_influence_line() {
    let sys = BridgeSystem::new(small_grillage(), ModalOptions::default()).unwrap();
    let vehicle = Vehicle::load("dump-truck-2-axle").unwrap();
    let out = vec![
        midspan(ResponseKind::Deflection, &sys, 2),
        midspan(ResponseKind::Moment, &sys, 2),
    ];
    let crossing = Crossing::over(&sys, &vehicle, 0.5, 3.0, 2e-3);
    let road = RoadProfile::flat(-20.0, 50.0, 0.05);
    let sol = solve(
        &sys,
        &vehicle,
        &road,
        &crossing,
        &out,
        &SolveOptions::default(),
    )
    .unwrap();
    for k in 0..2 {
        let peak = peak_abs(&sol.static_responses[k]);
        let worst = sol.responses[k]
            .iter()
            .zip(&sol.static_responses[k])
            .fold(0.0f64, |a, (d, s)| a.max((d - s).abs()));
        assert!(
            worst < 0.01 * peak,
            "response {k}: dynamic differs from static by {worst} (peak {peak})"
        );
    }
    // and the static response at one position equals an independent static solve
    let i = sol.front_axle_x.iter().position(|&x| x >= 9.0).unwrap();
    let xf = sol.front_axle_x[i];
    let loads: Vec<(f64, f64, f64)> = vehicle
        .contacts
        .iter()
        .filter(|c| xf - c.x >= 0.0 && xf - c.x <= 10.0)
        .map(|c| (xf - c.x, 3.0 + c.y, c.static_load))
        .collect();
    let d = sys.static_displacement(&loads).unwrap();
    let direct = out[0].functional.eval(&d);
    assert!(
        (direct - sol.static_responses[0][i]).abs() < 1e-9 * direct.abs(),
        "{direct} vs {}",
        sol.static_responses[0][i]
    );
}

#[test]
fn modal_solver_matches_full_physical_solve() {
    let vehicle = Vehicle::load("dump-truck-2-axle").unwrap();
    let psd = RoughnessPsd::from_name("good").unwrap();
    let road = synthesize(
        &psd,
        Band::default(),
        -30.0,
        80.0,
        0.02,
        &[-0.915, 0.915],
        3,
    )
    .unwrap();
    let full = BridgeSystem::new(small_grillage(), all_modes()).unwrap();
    let outs = |s: &BridgeSystem| {
        vec![
            midspan(ResponseKind::Deflection, s, 2),
            midspan(ResponseKind::Moment, s, 2),
            midspan(ResponseKind::Strain, s, 1),
        ]
    };
    let crossing = Crossing::over(&full, &vehicle, 15.0, 3.0, 1e-3);
    let phys = solve_physical(&full, &vehicle, &road, &crossing, &outs(&full)).unwrap();
    // 1. With every mode the modal solution is the physical one (to round-off).
    let modal = solve(
        &full,
        &vehicle,
        &road,
        &crossing,
        &outs(&full),
        &SolveOptions::default(),
    )
    .unwrap();
    for k in 0..3 {
        let peak = peak_abs(&phys.responses[k]);
        let worst = modal.responses[k]
            .iter()
            .zip(&phys.responses[k])
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        assert!(
            worst < 1e-6 * peak,
            "all modes, response {k}: {worst} vs peak {peak}"
        );
    }
    for i in 0..vehicle.contacts.len() {
        let worst = modal.contact_forces[i]
            .iter()
            .zip(&phys.contact_forces[i])
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        assert!(
            worst < 1e-6 * vehicle.contacts[i].static_load,
            "tyre {i}: {worst} N"
        );
    }
    // 2. The default truncation (modes to 100 Hz) with the static correction stays within
    //    1 % of the physical peaks; without the correction the moment error is larger.
    let trunc = BridgeSystem::new(small_grillage(), ModalOptions::default()).unwrap();
    assert!(
        trunc.n_modes() < full.n_modes() / 3,
        "{} of {} modes",
        trunc.n_modes(),
        full.n_modes()
    );
    let fast = solve(
        &trunc,
        &vehicle,
        &road,
        &crossing,
        &outs(&trunc),
        &SolveOptions::default(),
    )
    .unwrap();
    let mut no_corr_opts = ModalOptions::default();
    no_corr_opts.static_correction = false;
    let nocorr_sys = BridgeSystem::new(small_grillage(), no_corr_opts).unwrap();
    let nocorr = solve(
        &nocorr_sys,
        &vehicle,
        &road,
        &crossing,
        &outs(&nocorr_sys),
        &SolveOptions::default(),
    )
    .unwrap();
    for k in 0..3 {
        let pp = peak_abs(&phys.responses[k]);
        let pf = peak_abs(&fast.responses[k]);
        assert!(
            ((pf - pp) / pp).abs() < 0.01,
            "response {k}: truncated {pf} vs physical {pp}"
        );
        let hist = fast.responses[k]
            .iter()
            .zip(&phys.responses[k])
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        assert!(
            hist < 0.02 * pp,
            "response {k}: history error {hist} vs peak {pp}"
        );
    }
    let err = |s: &bridgebounds::dynamics::vbi::Solution| {
        s.responses[1]
            .iter()
            .zip(&phys.responses[1])
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()))
    };
    assert!(
        err(&fast) < err(&nocorr),
        "static correction must reduce the moment error: {} vs {}",
        err(&fast),
        err(&nocorr)
    );
}

#[test]
fn halving_the_time_step_changes_the_peak_by_less_than_half_a_percent() {
    let sys = BridgeSystem::new(small_grillage(), ModalOptions::default()).unwrap();
    let vehicle = Vehicle::load("dump-truck-2-axle").unwrap();
    let psd = RoughnessPsd::from_name("good").unwrap();
    let road = synthesize(
        &psd,
        Band::default(),
        -30.0,
        80.0,
        0.02,
        &[-0.915, 0.915],
        5,
    )
    .unwrap();
    let out = vec![midspan(ResponseKind::Deflection, &sys, 2)];
    let peak = |dt: f64| {
        let c = Crossing::over(&sys, &vehicle, 20.0, 3.0, dt);
        peak_abs(
            &solve(&sys, &vehicle, &road, &c, &out, &SolveOptions::default())
                .unwrap()
                .responses[0],
        )
    };
    let (a, b) = (peak(1e-3), peak(5e-4));
    assert!(((a - b) / b).abs() < 0.005, "{a} vs {b}");
}
