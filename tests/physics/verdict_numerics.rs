//! The numerics behind the verdict, on a campaign-sized box (the bundled bridge, the Table 5
//! dump truck and its four intervals):
//!
//! - the refinement's inner bound is reached by the full model and lies inside the outer
//!   one; every Monte Carlo peak lies within the refined (attained) bounds to 0.5 %;
//! - the joint alignment recovers an entry time and a speed error from offset, drifting,
//!   noisy records at highway and at crawl speed;
//! - the free fit recovers a girder modulus outside the box, the in-box fit cannot explain it.
//!
//! The "measurements" here come from the same modal solver (they test the numerics, not the
//! verdict's independence; `tests/verdict_bench.rs` does that with another model path).

use bridgebounds::dynamics::system::{ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::interval::fit::{self, AlignSetup, Channel, FitOptions, FitRun, Predicted};
use bridgebounds::interval::params::{ParamFile, ParamSpec, ParametricModel};
use bridgebounds::interval::pso::PsoOptions;
use bridgebounds::interval::reference::{monte_carlo, signed_peak, McOptions};
use bridgebounds::interval::refine::{refine, RefineOptions};
use bridgebounds::interval::{Analysis, Scenario};
use bridgebounds::model::bridge::BridgeSpec;
use bridgebounds::model::road::{synthesize, Band, RoughnessPsd};
use bridgebounds::model::vehicle::VehicleSpec;
use rand::{Rng, SeedableRng};

fn spec(name: &str, targets: &[&str], eta: f64) -> ParamSpec {
    ParamSpec {
        name: name.into(),
        targets: targets.iter().map(|s| s.to_string()).collect(),
        label: None,
        midpoint: None,
        eta: Some(eta),
        lower: None,
        upper: None,
    }
}

/// The bundled campaign's bridge and truck with the Table 5 intervals; sensors at midspan of
/// girders 2, 4 and 6 of span 3 (deflection) and girder 4 (strain).
fn campaign_analysis(speed: f64) -> (Analysis, Scenario) {
    let dir = crate::support::root().join("recordings/cypress-bayou");
    let bspec: BridgeSpec =
        toml::from_str(&std::fs::read_to_string(dir.join("bridge.toml")).unwrap()).unwrap();
    let vspec: VehicleSpec =
        toml::from_str(&std::fs::read_to_string(dir.join("truck.toml")).unwrap()).unwrap();
    let file = ParamFile {
        eta: None,
        parameters: vec![
            spec("girder.E", &[], 0.147),
            spec("vehicle.front.suspension.k", &[], 0.158),
            spec("vehicle.rear.suspension.k", &[], 0.236),
            spec(
                "tyres",
                &["vehicle.front.tyre.k", "vehicle.rear.tyre.k"],
                0.137,
            ),
        ],
    };
    let model = ParametricModel::new(
        &dir.join("bridge.toml"),
        &dir.join("truck.toml"),
        bspec,
        vspec,
        &file,
    )
    .unwrap();
    let at = |girder| ResponseLocation {
        span: 3,
        girder,
        x_fraction: 0.5,
    };
    let locations = vec![
        (ResponseKind::Deflection, at(2)),
        (ResponseKind::Deflection, at(4)),
        (ResponseKind::Deflection, at(6)),
        (ResponseKind::Strain, at(4)),
    ];
    let an = Analysis::new(model, locations, ModalOptions::default()).unwrap();
    let psd = RoughnessPsd::from_name("good").unwrap();
    let road = synthesize(&psd, Band::default(), -45.0, 70.0, 0.02, &[-0.9, 0.9], 11).unwrap();
    let lane = 3.35;
    let sc = Scenario {
        speed,
        lane_center: lane,
        dt: 1e-3,
        road,
        x_start: Some(-8.0),
        x_end: None,
    };
    (an, sc)
}

#[test]
fn refined_bounds_are_attained_and_contain_monte_carlo() {
    let (an, sc) = campaign_analysis(17.9);
    let iam = an.iam(&sc).unwrap();
    let pso = PsoOptions::default();
    let r = refine(&an, &sc, &iam, &pso, &RefineOptions::default()).unwrap();
    let recorder = bridgebounds::progress::Recorder::default();
    let mc = monte_carlo(
        &an,
        &sc,
        &McOptions {
            samples: 120,
            seed: 3,
            latin_hypercube: true,
        },
        &r.outer.peak.iter().map(|p| p.sign).collect::<Vec<_>>(),
        &recorder,
    )
    .unwrap();
    // One stage of one unit per sample, advanced from the pool's threads, closed at the end.
    let seen = recorder.recorded();
    assert_eq!(seen.stages.len(), 1, "{seen:?}");
    let s = &seen.stages[0];
    assert_eq!(
        (s.label.as_str(), s.total, s.done),
        ("Monte Carlo", 120, 120)
    );
    assert!(s.finished && seen.stray == 0, "{seen:?}");
    for k in 0..4 {
        let ip = &r.inner_peak[k];
        let op = &r.outer.peak[k];
        let scale = op.midpoint.abs();
        // inner within outer
        assert!(
            ip.lower >= op.lower - 1e-9 * scale && ip.upper <= op.upper + 1e-9 * scale,
            "response {k}: inner {ip:?} outer {op:?}"
        );
        // the inner bound is attained: re-solve at its λ
        let h = an
            .solve_at(&sc, &an.model.at_lambda(&ip.lambda_lower))
            .unwrap();
        assert!((signed_peak(&h[k], op.sign) - ip.lower).abs() <= 1e-9 * scale);
        // Monte Carlo peaks inside the refined (attained) bounds to 0.5 % of the peak
        let (lo, hi) = mc.peak_bounds[k];
        assert!(
            lo >= ip.lower - 0.005 * scale,
            "response {k}: MC lower {lo} below refined {}",
            ip.lower
        );
        assert!(
            hi <= ip.upper + 0.005 * scale,
            "response {k}: MC upper {hi} above refined {}",
            ip.upper
        );
    }
    assert!(r.solves >= 16, "every vertex is solved");
}

/// A "measured" record: the model at λ, solved at `speed_true`, sampled at 100 Hz from
/// `pre` seconds before entry, with offsets, drift and noise.
fn record(
    an: &Analysis,
    sc: &Scenario,
    lambda: &[f64],
    speed_true: f64,
    pre: f64,
    seed: u64,
) -> (Vec<Channel>, f64) {
    let mut s = sc.clone();
    s.speed = speed_true;
    let h = an.solve_at(&s, &an.model.at_lambda(lambda)).unwrap();
    let t_e = -s.x_start.unwrap() / speed_true;
    let dur = h[0].len() as f64 * s.dt;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let t0 = pre; // entry in record time
    let n = ((pre - t_e + dur + 3.0) / 0.01) as usize;
    let pred = Predicted {
        history: &h,
        dt: s.dt,
        t_e,
    };
    let chans = (0..h.len())
        .map(|k| {
            let peak = h[k].iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let sigma = 0.004 * peak;
            let off = rng.random_range(-1.0..1.0) * 20.0 * peak;
            let drift = rng.random_range(-1.0..1.0) * 0.01 * peak;
            let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
            let y = t
                .iter()
                .map(|&tau| {
                    let noise: f64 = (0..4).map(|_| rng.random_range(-1.0..1.0)).sum::<f64>()
                        * sigma
                        * (3.0f64 / 4.0).sqrt();
                    off + drift * tau + pred.value(k, pred.time(tau, t0, 1.0)) + noise
                })
                .collect();
            Channel {
                t,
                y,
                sigma,
                model_error: 0.02 * peak,
            }
        })
        .collect();
    (chans, t0)
}

fn setup(chans: &[Channel], an: &Analysis, sc: &Scenario) -> AlignSetup {
    let len = an.base.bridge.length() + an.vehicle.length();
    let rec = (chans[0].t[0], *chans[0].t.last().unwrap());
    AlignSetup {
        record: rec,
        speed: sc.speed,
        crossing_s: len / sc.speed,
        lead_s: -sc.x_start.unwrap() / sc.speed,
        vehicle_length: an.vehicle.length(),
        c_range: (0.9, 1.1),
        min_explained: 0.5,
    }
}

#[test]
fn joint_alignment_recovers_entry_and_speed_at_highway_and_crawl_speed() {
    for (speed, tol_t) in [(20.0, 0.02), (2.5, 0.1)] {
        let (an, sc) = campaign_analysis(speed);
        // truth: 2.5 % faster than recorded, inside the box
        let truth = [0.3, -0.5, 0.4, -0.2];
        let (chans, t0) = record(&an, &sc, &truth, speed * 1.025, 4.0, 7);
        let mid = an.solve_at(&sc, &an.model.midpoint()).unwrap();
        let t_e = -sc.x_start.unwrap() / sc.speed;
        let a = fit::align(
            &Predicted {
                history: &mid,
                dt: sc.dt,
                t_e,
            },
            &chans,
            &setup(&chans, &an, &sc),
        );
        assert!(a.problem.is_empty(), "{speed} m/s: {}", a.problem);
        assert!(
            (a.t0 - t0).abs() < tol_t,
            "{speed} m/s: entry {} vs {t0}",
            a.t0
        );
        assert!(
            (a.c - 1.025).abs() < 0.01,
            "{speed} m/s: speed factor {}",
            a.c
        );
        assert!(
            a.sigma_t0 > 0.0 && a.sigma_t0 < tol_t,
            "{speed} m/s: σ {}",
            a.sigma_t0
        );
    }
}

#[test]
fn alignment_refuses_a_record_without_signal() {
    let (an, sc) = campaign_analysis(15.0);
    let (mut chans, _) = record(&an, &sc, &[0.0; 4], 15.0, 3.0, 1);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for c in &mut chans {
        for y in &mut c.y {
            *y = rng.random_range(-1.0..1.0) * 1e-4;
        }
    }
    let mid = an.solve_at(&sc, &an.model.midpoint()).unwrap();
    let t_e = -sc.x_start.unwrap() / sc.speed;
    let a = fit::align(
        &Predicted {
            history: &mid,
            dt: sc.dt,
            t_e,
        },
        &chans,
        &setup(&chans, &an, &sc),
    );
    assert!(
        !a.problem.is_empty(),
        "noise alone must not align: explained {}",
        a.explained
    );
}

#[test]
fn free_fit_finds_a_soft_girder_that_the_box_cannot_explain() {
    let (an, sc) = campaign_analysis(12.0);
    // girder E at 0.80 of the midpoint: λ = (0.8 − 1)/0.147
    let le = (0.80 - 1.0) / 0.147;
    let (chans, t0) = record(&an, &sc, &[le, 0.2, -0.3, 0.1], 12.0, 3.0, 9);
    let t_e = -sc.x_start.unwrap() / sc.speed;
    let mid = an.solve_at(&sc, &an.model.midpoint()).unwrap();
    let a = fit::align(
        &Predicted {
            history: &mid,
            dt: sc.dt,
            t_e,
        },
        &chans,
        &setup(&chans, &an, &sc),
    );
    assert!(a.problem.is_empty(), "{}", a.problem);
    assert!(
        a.gain > 1.15,
        "a 20 % softer girder shows as a gain above 1: {}",
        a.gain
    );
    let run = FitRun {
        analysis: &an,
        scenario: sc.clone(),
        t_e,
        channels: chans.clone(),
        t0: a.t0,
        c: a.c,
        t0_range: 0.1,
        c_range: 0.02,
    };
    let np = 4;
    let boxed = fit::fit(
        std::slice::from_ref(&run),
        &[vec![0.0; np]],
        &FitOptions {
            in_box: true,
            max_iterations: 12,
            shared: vec![false; np],
            fixed: vec![false; np],
            smoothing_s: 0.3,
        },
    )
    .unwrap();
    assert!(
        (boxed.runs[0].lambda[0] + 1.0).abs() < 1e-9,
        "the in-box fit ends on the E bound: {:?}",
        boxed.runs[0].lambda
    );
    // the in-box fit misses the deflections by more than 3 % of the peak
    let peak0 = chans[1].model_error / 0.02;
    assert!(
        boxed.runs[0].residuals[1].max_abs > 0.03 * peak0,
        "{:?}",
        boxed.runs[0].residuals[1]
    );
    let free = fit::fit(
        std::slice::from_ref(&run),
        &[boxed.runs[0].lambda.clone()],
        &FitOptions {
            in_box: false,
            max_iterations: 15,
            shared: vec![false; np],
            fixed: vec![false; np],
            smoothing_s: 0.3,
        },
    )
    .unwrap();
    let e_ratio = 1.0 + 0.147 * free.runs[0].lambda[0];
    // The target on fast runs: girder E within ±5 % of the truth (measured 0.82 from
    // the in-box start: the fit stops short far outside the box, see the README).
    assert!((e_ratio - 0.80).abs() < 0.05, "fitted E ratio {e_ratio}");
    assert!(
        e_ratio < 0.853,
        "the free fit leaves the box on the soft side: {e_ratio}"
    );
    // (Entry-time accuracy is asserted by the alignment test and the bench; this free fit
    // from the in-box start is not converged far outside the box, so its T0 is not tested.)
    let _ = t0;
    assert!(
        free.runs[0].residuals[1].max_abs < boxed.runs[0].residuals[1].max_abs,
        "the free fit explains the run better than the box: {:?}",
        free.runs[0].residuals[1]
    );
    assert!(free.runs[0].se_lambda[0].is_finite() && free.runs[0].se_lambda[0] * 0.147 < 0.01);
    // The girder modulus is determined: no weak combination leans on it; the ones that are
    // weak have a standard error beyond the interval's half-width.
    let id = &free.identifiability;
    assert!(id.rank >= 1 && id.rank + id.weak.len() == id.free, "{id:?}");
    for w in &id.weak {
        assert!(w.se > 1.0, "{w:?}");
        assert!(
            w.weights.iter().all(|&(i, x)| i != 0 || x.abs() < 0.3),
            "{w:?}"
        );
    }
}
