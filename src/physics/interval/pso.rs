//! Particle swarm optimisation over the box λ ∈ [−1, 1]ⁿ (global best, linearly decreasing
//! inertia weight), as the paper uses it: acceleration coefficients c1 = c2 = 2, inertia
//! weight 0.9 → 0.4 (Liu et al. 2013), velocities clamped to 0.2 of the box width per step.
//! Seeded: the same objective and seed give the same result.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Clone, Debug)]
pub struct PsoOptions {
    pub particles: usize,
    pub iterations: usize,
    pub c1: f64,
    pub c2: f64,
    pub w_start: f64,
    pub w_end: f64,
    pub seed: u64,
    /// Also run PSO where an exact solution exists, to compare with it.
    pub cross_check: bool,
}

impl Default for PsoOptions {
    fn default() -> Self {
        PsoOptions {
            particles: 30,
            iterations: 150,
            c1: 2.0,
            c2: 2.0,
            w_start: 0.9,
            w_end: 0.4,
            seed: 1,
            cross_check: false,
        }
    }
}

/// The evaluations of `f` that [`minimize`] makes: one per particle, then one per particle
/// and iteration (seeds take particles' places, they add none).
pub fn solves(opts: &PsoOptions) -> usize {
    let np = opts.particles.max(1);
    np * (1 + opts.iterations.max(1))
}

/// Minimises `f` over [−1, 1]ⁿ; returns (best λ, best value). `seeds` are extra starting
/// particles (e.g. a known vertex), placed first.
pub fn minimize(
    n: usize,
    f: &mut dyn FnMut(&[f64]) -> f64,
    opts: &PsoOptions,
    seeds: &[Vec<f64>],
) -> (Vec<f64>, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let np = opts.particles.max(1);
    let vmax = 0.4; // 0.2 × the box width of 2
    let mut x: Vec<Vec<f64>> = (0..np)
        .map(|k| match seeds.get(k) {
            Some(s) => s.iter().map(|v| v.clamp(-1.0, 1.0)).collect(),
            None => (0..n).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect(),
        })
        .collect();
    let mut v: Vec<Vec<f64>> = (0..np)
        .map(|_| {
            (0..n)
                .map(|_| (rng.random::<f64>() * 2.0 - 1.0) * vmax)
                .collect()
        })
        .collect();
    let mut pbest = x.clone();
    let mut pval: Vec<f64> = x.iter().map(|p| f(p)).collect();
    let (mut gi, mut gval) = (0, f64::INFINITY);
    for (k, &pv) in pval.iter().enumerate() {
        if pv < gval {
            gval = pv;
            gi = k;
        }
    }
    let mut gbest = pbest[gi].clone();
    let iters = opts.iterations.max(1);
    for it in 0..iters {
        let w = opts.w_start + (opts.w_end - opts.w_start) * it as f64 / (iters - 1).max(1) as f64;
        for k in 0..np {
            for d in 0..n {
                let r1: f64 = rng.random();
                let r2: f64 = rng.random();
                let vel = w * v[k][d]
                    + opts.c1 * r1 * (pbest[k][d] - x[k][d])
                    + opts.c2 * r2 * (gbest[d] - x[k][d]);
                v[k][d] = vel.clamp(-vmax, vmax);
                x[k][d] = (x[k][d] + v[k][d]).clamp(-1.0, 1.0);
            }
            let val = f(&x[k]);
            if val < pval[k] {
                pval[k] = val;
                pbest[k] = x[k].clone();
                if val < gval {
                    gval = val;
                    gbest = x[k].clone();
                }
            }
        }
    }
    (gbest, gval)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reaches_the_vertex_of_a_linear_objective() {
        let c = [0.3, -1.2, 0.05, 2.0, -0.7];
        let mut f = |l: &[f64]| c.iter().zip(l).map(|(a, b)| a * b).sum::<f64>();
        let (x, val) = minimize(5, &mut f, &PsoOptions::default(), &[]);
        let exact: f64 = -c.iter().map(|a: &f64| a.abs()).sum::<f64>();
        assert!((val - exact).abs() < 1e-9 * exact.abs(), "{val} vs {exact}");
        for (xi, ci) in x.iter().zip(c) {
            assert_eq!(*xi, -ci.signum());
        }
    }

    #[test]
    fn solves_counts_every_evaluation() {
        for (particles, iterations, seeds) in [(30, 150, 0), (12, 12, 3), (1, 0, 0), (0, 5, 1)] {
            let opts = PsoOptions {
                particles,
                iterations,
                ..PsoOptions::default()
            };
            let seed: Vec<Vec<f64>> = (0..seeds).map(|_| vec![0.5, -0.5]).collect();
            let mut n = 0;
            let mut f = |l: &[f64]| {
                n += 1;
                l[0] * l[1]
            };
            minimize(2, &mut f, &opts, &seed);
            assert_eq!(
                n,
                solves(&opts),
                "{particles} x {iterations}, {seeds} seeds"
            );
        }
    }

    #[test]
    fn is_deterministic_for_a_seed() {
        let mut f = |l: &[f64]| (l[0] - 0.3).powi(2) + (l[1] + 0.2).powi(2);
        let a = minimize(2, &mut f, &PsoOptions::default(), &[]);
        let b = minimize(2, &mut f, &PsoOptions::default(), &[]);
        assert_eq!(a.0, b.0);
        assert!((a.0[0] - 0.3).abs() < 1e-4 && (a.0[1] + 0.2).abs() < 1e-4);
    }
}
