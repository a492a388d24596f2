//! The refinement's bounds against full solves: on a short crossing of the test bench's 21 m
//! span with the Table 5 dump truck and its four intervals, the refined (attained) peak
//! bounds contain a seeded Monte Carlo sample of full solves, they are attained (a full solve
//! at the recorded λ gives the bound back), and they lie inside the outer bound; the
//! refinement reports its stages to a progress and its results do not depend on it.

use bridgebounds::dynamics::system::{ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::dynamics::vbi::Crossing;
use bridgebounds::interval::pso::PsoOptions;
use bridgebounds::interval::reference::{monte_carlo, signed_peak, McOptions};
use bridgebounds::interval::refine::{refine, refine_with_progress, RefineOptions};
use bridgebounds::interval::{Analysis, Scenario};
use bridgebounds::model::road::{synthesize, Band, RoughnessPsd};
use bridgebounds::progress::Recorder;
use bridgebounds::testbench::models::{nominal_specs, parametric};
use bridgebounds::testbench::{BridgeCase, TruckCase};

fn setup(speed: f64) -> (Analysis, Scenario) {
    let (b, t) = (BridgeCase::Span21G6, TruckCase::DumpTruck2Axle);
    let (bspec, vspec) = nominal_specs(b, t).unwrap();
    let model = parametric(&bspec, &vspec, &t.intervals()).unwrap();
    let loc = |g| ResponseLocation {
        span: 1,
        girder: g,
        x_fraction: 0.5,
    };
    let locations = vec![
        (ResponseKind::Deflection, loc(2)),
        (ResponseKind::Strain, loc(3)),
    ];
    let modal = ModalOptions {
        max_frequency_hz: 40.0,
        ..ModalOptions::default()
    };
    let an = Analysis::new(model, locations, modal).unwrap();
    let lane = b.lane().1;
    let c = Crossing::over(&an.base, &an.vehicle, speed, lane, 2e-3);
    let x0 = c.x_start - an.vehicle.length() - 1.0;
    let mut offsets: Vec<f64> = an.vehicle.contacts.iter().map(|c| c.y).collect();
    offsets.sort_by(f64::total_cmp);
    offsets.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let psd = RoughnessPsd::from_name("A").unwrap();
    let road = synthesize(
        &psd,
        Band::default(),
        x0,
        c.x_end - x0 + 1.0,
        0.02,
        &offsets,
        3,
    )
    .unwrap();
    let sc = Scenario {
        speed,
        lane_center: lane,
        dt: 2e-3,
        road,
        x_start: None,
        x_end: None,
    };
    (an, sc)
}

#[test]
fn refined_bounds_contain_monte_carlo_of_full_solves() {
    let (an, sc) = setup(15.0);
    let pso = PsoOptions::default();
    let iam = an.iam(&sc).unwrap();
    let r = refine(&an, &sc, &iam, &pso, &RefineOptions::default()).unwrap();
    let signs: Vec<f64> = r.outer.peak.iter().map(|p| p.sign).collect();
    let mc = monte_carlo(
        &an,
        &sc,
        &McOptions {
            samples: 60,
            seed: 11,
            latin_hypercube: true,
        },
        &signs,
        &bridgebounds::progress::SILENT,
    )
    .unwrap();
    for k in 0..signs.len() {
        let ip = &r.inner_peak[k];
        let op = &r.outer.peak[k];
        let scale = op.midpoint.abs();
        assert!(ip.lower < op.midpoint && op.midpoint < ip.upper, "{ip:?}");
        // the sample's spread is a real part of the box's range (catches a collapsed bound)
        let (lo, hi) = mc.peak_bounds[k];
        assert!(
            hi - lo > 0.3 * (ip.upper - ip.lower),
            "MC [{lo}, {hi}] vs {ip:?}"
        );
        // every sampled peak inside the attained bounds, to 0.5 % of the peak
        assert!(
            lo >= ip.lower - 5e-3 * scale && hi <= ip.upper + 5e-3 * scale,
            "response {k}: MC [{lo:.6e}, {hi:.6e}] outside refined [{:.6e}, {:.6e}]",
            ip.lower,
            ip.upper
        );
        // attained ⊂ outer
        assert!(
            op.lower <= ip.lower && ip.upper <= op.upper,
            "{op:?} {ip:?}"
        );
        // attained: a full solve at the recorded λ gives the bound back
        for (l, want) in [(&ip.lambda_lower, ip.lower), (&ip.lambda_upper, ip.upper)] {
            assert!(l.iter().all(|v| v.abs() <= 1.0), "{l:?}");
            let s = an.solve_at(&sc, &an.model.at_lambda(l)).unwrap();
            let got = signed_peak(&s[k], signs[k]);
            assert!(
                (got - want).abs() <= 1e-9 * scale,
                "{got} vs {want} at {l:?}"
            );
        }
        // the per-step inner histories bracket the midpoint history
        for t in 0..iam.midpoint[k].len() {
            let m = iam.midpoint[k][t];
            assert!(r.inner_lower[k][t] <= m && m <= r.inner_upper[k][t]);
        }
    }
    // four parameters: every vertex solved, so within the 160-solve budget
    assert!(r.solves <= 160, "{} solves", r.solves);
}

/// The large-box path (sign patterns and the vertex-flip search), forced on the four
/// parameters with two sign patterns only, reaches the extremes that the enumeration of every
/// vertex finds: where the enumeration proves the response monotone, the extremes lie at
/// vertices, and a flip search that stopped short of them would show here.
#[test]
fn vertex_flip_search_reaches_the_enumerated_extremes() {
    let (an, sc) = setup(15.0);
    let pso = PsoOptions::default();
    let iam = an.iam(&sc).unwrap();
    let exact = refine(&an, &sc, &iam, &pso, &RefineOptions::default()).unwrap();
    assert!(
        exact.exact,
        "the reference must be the exact vertex enumeration"
    );
    let searched = refine(
        &an,
        &sc,
        &iam,
        &pso,
        &RefineOptions {
            vertex_limit: 0,
            max_patterns: 2,
            ..RefineOptions::default()
        },
    )
    .unwrap();
    assert!(!searched.exact);
    for k in 0..exact.inner_peak.len() {
        let (e, s) = (&exact.inner_peak[k], &searched.inner_peak[k]);
        let scale = exact.outer.peak[k].midpoint.abs();
        for (got, want) in [(s.lower, e.lower), (s.upper, e.upper)] {
            assert!(
                (got - want).abs() <= 1e-9 * scale,
                "response {k}: searched {got:.6e}, enumerated {want:.6e}"
            );
        }
    }
    // fewer solves than the 16 vertices plus the monotonicity lines would need is not the
    // point; the search must stay within its own budget beside the enumeration's
    let opts = RefineOptions::default();
    assert!(searched.solves <= opts.max_solves + opts.search_solves);
}

/// Every stage the refinement reports to a [`Recorder`], and its results against the
/// refinement without a progress: the same bounds, λ, solves and notes to the bit.
fn refine_recorded(
    an: &Analysis,
    sc: &Scenario,
    opts: &RefineOptions,
) -> (bridgebounds::progress::Recorded, usize) {
    let pso = PsoOptions::default();
    let iam = an.iam(sc).unwrap();
    let silent = refine(an, sc, &iam, &pso, opts).unwrap();
    let recorder = Recorder::default();
    let shown = refine_with_progress(an, sc, &iam, &pso, opts, &recorder).unwrap();
    assert_eq!(shown.solves, silent.solves);
    assert_eq!(shown.exact, silent.exact);
    assert_eq!(shown.split, silent.split);
    assert_eq!(shown.notes, silent.notes);
    assert_eq!(shown.gap, silent.gap);
    assert_eq!(shown.inner_lower, silent.inner_lower);
    assert_eq!(shown.inner_upper, silent.inner_upper);
    assert_eq!(shown.outer.lower, silent.outer.lower);
    assert_eq!(shown.outer.upper, silent.outer.upper);
    for (a, b) in shown.inner_peak.iter().zip(&silent.inner_peak) {
        assert_eq!((a.lower, a.upper), (b.lower, b.upper));
        assert_eq!(
            (&a.lambda_lower, &a.lambda_upper),
            (&b.lambda_lower, &b.lambda_upper)
        );
    }
    for (a, b) in shown.outer.peak.iter().zip(&silent.outer.peak) {
        assert_eq!((a.lower, a.upper), (b.lower, b.upper));
    }
    let got = recorder.recorded();
    // one unit per full solve: every solve but the whole box's expansion (made before)
    let done: u64 = got.stages.iter().map(|s| s.done).sum();
    assert_eq!(done as usize, shown.solves - iam.solves, "{got:?}");
    assert_eq!(got.stray, 0, "{got:?}");
    for s in &got.stages {
        // one after the other, each closed, never past its total
        assert!(s.finished && s.depth == 0, "{s:?}");
        assert!(s.total > 0 && s.done <= s.total, "{s:?}");
    }
    // the enumeration's count is known in advance
    assert_eq!(got.stages[0].label, "refinement: enumeration");
    assert_eq!(got.stages[0].done, got.stages[0].total, "{got:?}");
    (got, shown.solves)
}

#[test]
fn the_refinement_reports_its_stages_and_its_results_do_not_depend_on_it() {
    let (an, sc) = setup(15.0);
    // four parameters: every vertex, then the interior search; exact, so no split
    let (small, _) = refine_recorded(&an, &sc, &RefineOptions::default());
    let labels: Vec<&str> = small.stages.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(
        labels,
        ["refinement: enumeration", "refinement: interior search"]
    );
    assert!(small.stages[0].done >= 16, "{small:?}");
    // the large-box path with a tolerance no split meets: sign patterns, the vertex-flip
    // search within its budget, then the split until the solve budget is spent
    let opts = RefineOptions {
        vertex_limit: 0,
        max_patterns: 2,
        tolerance: 0.0,
        search_solves: 60,
        ..RefineOptions::default()
    };
    let (large, _) = refine_recorded(&an, &sc, &opts);
    let labels: Vec<&str> = large.stages.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "refinement: enumeration",
            "refinement: flip search",
            "refinement: split"
        ]
    );
    assert_eq!(large.stages[1].total, 60);
    assert!(large.stages.iter().all(|s| s.done > 0), "{large:?}");
}
