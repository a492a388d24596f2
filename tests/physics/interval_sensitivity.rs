//! The IAM's sensitivities (Eq. 9, stepped with the midpoint's Newmark factorisation) against
//! central finite differences of full re-solves, for all 27 parameters of the paper's Table 1,
//! and the Taylor bounds against the exact solutions of the linearised problem.

use bridgebounds::dynamics::system::{ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::dynamics::vbi::{solve, SolveOptions};
use bridgebounds::interval::params::{ParamFile, ParametricModel};
use bridgebounds::interval::{Analysis, Scenario};
use bridgebounds::model::bridge::BridgeSpec;
use bridgebounds::model::road::{synthesize, Band, RoughnessPsd};
use bridgebounds::model::vehicle::VehicleSpec;

fn paper_analysis(eta: f64) -> (Analysis, Scenario) {
    let dir = crate::support::root().join("examples/paper");
    let bspec: BridgeSpec =
        toml::from_str(&std::fs::read_to_string(dir.join("bridge.toml")).unwrap()).unwrap();
    let vspec: VehicleSpec =
        toml::from_str(&std::fs::read_to_string(dir.join("truck.toml")).unwrap()).unwrap();
    let mut file = ParamFile::from_file(&dir.join("parameters.toml")).unwrap();
    file.eta = Some(eta);
    let model = ParametricModel::new(
        &dir.join("bridge.toml"),
        &dir.join("truck.toml"),
        bspec,
        vspec,
        &file,
    )
    .unwrap();
    assert_eq!(model.params.len(), 27);
    let loc = ResponseLocation {
        span: 1,
        girder: 4,
        x_fraction: 0.5,
    };
    let locations = vec![
        (ResponseKind::Deflection, loc.clone()),
        (ResponseKind::Moment, loc.clone()),
        (ResponseKind::Strain, loc),
    ];
    let analysis = Analysis::new(model, locations, ModalOptions::default()).unwrap();
    let psd = RoughnessPsd::from_name("good").unwrap();
    let road = synthesize(&psd, Band::default(), -40.0, 80.0, 0.02, &[-0.9, 0.9], 7).unwrap();
    let lane = analysis.base.bridge.lane("right").unwrap().center;
    // A shorter approach than the paper's 50 m keeps the test quick.
    let scenario = Scenario {
        speed: 20.0,
        lane_center: lane,
        dt: 1e-3,
        road,
        x_start: Some(-10.0),
        x_end: None,
    };
    (analysis, scenario)
}

#[test]
fn sensitivities_match_finite_differences_of_full_solves() {
    let (an, sc) = paper_analysis(0.1);
    let iam = an.iam(&sc).unwrap();
    assert_eq!(iam.solves, 28);
    let mid = an.model.midpoint();
    for i in 0..an.model.params.len() {
        // Richardson-extrapolated central differences, D = (4·D(h/2) − D(h))/3 with
        // h = 2e-3 relative: truncation O(h⁴), and the solves' round-off (≈1e-10 relative)
        // stays well below 1e-4 of every significant sensitivity.
        let h = 2e-3 * mid[i].abs();
        let solve_at = |a: &[f64]| {
            let (sys, veh) = an.system_at(a).unwrap();
            let crossing = sc.crossing(&sys, &veh);
            // the midpoint's response functionals (E·I held), as the sensitivities define them
            solve(
                &sys,
                &veh,
                &sc.road,
                &crossing,
                &an.responses,
                &SolveOptions::default(),
            )
            .unwrap()
            .responses
        };
        let central = |step: f64| {
            let mut ap = mid.clone();
            ap[i] += step;
            let mut am = mid.clone();
            am[i] -= step;
            let (rp, rm) = (solve_at(&ap), solve_at(&am));
            rp.iter()
                .zip(&rm)
                .map(|(p, m)| {
                    p.iter()
                        .zip(m)
                        .map(|(a, b)| (a - b) / (2.0 * step))
                        .collect::<Vec<f64>>()
                })
                .collect::<Vec<_>>()
        };
        let (d1, d2) = (central(h), central(h / 2.0));
        for k in 0..3 {
            let peak = iam.midpoint[k].iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let sens = &iam.sensitivity[i][k];
            let scale = sens.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            // significant: a 1 % change of the parameter moves the response by at least 1e-6
            // of its peak (a6, a8, a12 are below that on this bridge)
            if scale * 0.01 * mid[i].abs() < 1e-6 * peak {
                continue;
            }
            let mut worst = 0.0f64;
            for t in 0..sens.len() {
                let fd = (4.0 * d2[k][t] - d1[k][t]) / 3.0;
                worst = worst.max((fd - sens[t]).abs());
            }
            assert!(
                worst <= 1e-4 * scale,
                "parameter {} ({}), response {k}: max |FD − Eq. 9| = {worst:.3e}, max |Eq. 9| = {scale:.3e}",
                an.model.params[i].label,
                an.model.params[i].name
            );
        }
    }
}

#[test]
fn taylor_bounds_contain_vertex_solves_at_small_eta() {
    use bridgebounds::interval::bounds::Expansion;
    let (an, sc) = paper_analysis(0.01);
    let iam = an.iam(&sc).unwrap();
    let k = 0; // deflection
    let coef: Vec<Vec<f64>> = (0..27)
        .map(|i| {
            iam.sensitivity[i][k]
                .iter()
                .map(|s| s * iam.radius[i])
                .collect()
        })
        .collect();
    let x = Expansion {
        midpoint: &iam.midpoint[k],
        coef,
        ei: vec![],
    };
    let (lo, hi) = x.time_bounds();
    // The worst-case vertex for the peak step, solved with the full model, lands on the bound
    // to within the second-order Taylor error (small at η = 0.01).
    let t = x
        .midpoint
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .unwrap()
        .0;
    let lambda: Vec<f64> = x.coef.iter().map(|c| -c[t].signum()).collect();
    let a = an.model.at_lambda(&lambda);
    let full = an.solve_at(&sc, &a).unwrap();
    let width = hi[t] - lo[t];
    assert!(
        (full[k][t] - lo[t]).abs() < 0.02 * width,
        "vertex solve {} vs Taylor lower bound {} (width {width})",
        full[k][t],
        lo[t]
    );
}

#[test]
fn iam_at_a_sub_box_centre_matches_direct_solves() {
    let (an, sc) = paper_analysis(0.15);
    let mut c = an.model.midpoint();
    let mut r: Vec<f64> = an.model.params.iter().map(|p| p.radius).collect();
    for i in [0usize, 9] {
        c[i] -= r[i] / 2.0;
        r[i] /= 2.0;
    }
    let iam = an.iam_at(&sc, &c, &r).unwrap();
    let direct = an.solve_at(&sc, &c).unwrap();
    let k = 0;
    let peak = iam.midpoint[k].iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let worst = iam.midpoint[k]
        .iter()
        .zip(&direct[k])
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    assert!(
        worst < 1e-9 * peak,
        "midpoint of the sub-box differs from a direct solve by {worst}"
    );
    // first-order prediction at the sub-box corner (E, I low) against a direct solve there
    let t = iam.midpoint[k]
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .unwrap()
        .0;
    let mut a = c.clone();
    let mut pred = iam.midpoint[k][t];
    for i in [0usize, 9] {
        a[i] -= r[i];
        pred -= iam.sensitivity[i][k][t] * r[i];
    }
    let full = an.solve_at(&sc, &a).unwrap()[k][t];
    assert!(
        (pred - full).abs() < 0.04 * full.abs(),
        "prediction {pred} vs solve {full} (midpoint {})",
        iam.midpoint[k][t]
    );
}
