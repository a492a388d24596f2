//! Bounds of the first-order Taylor expansion over the parameter box.
//!
//! Per time step the expansion is linear in λ (Eq. 12), or for a bending moment the product
//! of its E·I factor with a linear form (Eq. 15): both are multilinear, so their extrema lie
//! at vertices, found exactly by fixing the E·I parameters at each of their 2^k vertices and
//! taking the sign of every other coefficient (for k = 0 this is Eq. 11 without overestimate).
//! PSO over the same objectives is available and must reach the same values.
//!
//! Bounds of the peak over the crossing: the bound away from zero is the extreme of the per-step
//! bounds (vertex-attained); the bound towards zero, min over λ of max over t, is convex for a
//! linear expansion and is solved exactly as a linear programme (microlp), with PSO beside it;
//! with an E·I factor it is solved by PSO seeded with the LP solutions at each E·I vertex.

use crate::interval::pso::{self, PsoOptions};
use microlp::{ComparisonOp, OptimizationDirection, Problem};

/// One response's expansion: midpoint m(t), coefficients c_i(t) = ∂m/∂a_i·Δa_i, and its
/// E·I factor Π(1 + ε_j λ_j) (empty unless a bending moment).
#[derive(Clone, Debug)]
pub struct Expansion<'a> {
    pub midpoint: &'a [f64],
    /// `[parameter][step]`, already multiplied by Δa_i.
    pub coef: Vec<Vec<f64>>,
    pub ei: Vec<(usize, f64)>,
}

impl<'a> Expansion<'a> {
    pub fn n_params(&self) -> usize {
        self.coef.len()
    }

    /// The expansion's value at step t and λ.
    pub fn value(&self, t: usize, lambda: &[f64]) -> f64 {
        let lin = self.midpoint[t]
            + self
                .coef
                .iter()
                .zip(lambda)
                .map(|(c, l)| c[t] * l)
                .sum::<f64>();
        let f: f64 = self.ei.iter().map(|&(i, e)| 1.0 + e * lambda[i]).product();
        f * lin
    }

    /// (lower, upper) at step t. Without an E·I factor the expansion is linear and the
    /// vertex λ_i = ±sign(c_i) is exact (Eq. 11). With it, each E·I parameter enters
    /// quadratically ((1 + ε λ)(… + c λ)), the others linearly: the linear ones take their
    /// signs, and the E·I ones are optimised by exact one-dimensional steps (end points and
    /// the stationary point of the quadratic) from every vertex until no step improves.
    pub fn step_bounds(&self, t: usize) -> (f64, f64) {
        let k = self.ei.len();
        let b: f64 = (0..self.n_params())
            .filter(|i| !self.ei.iter().any(|&(j, _)| j == *i))
            .map(|i| self.coef[i][t].abs())
            .sum();
        if k == 0 {
            return (self.midpoint[t] - b, self.midpoint[t] + b);
        }
        // g(λ_E) = Π(1 + ε_j λ_j) · (m + Σ_j c_j λ_j + σ b), σ = ±1
        let g = |l: &[f64], sigma: f64| -> f64 {
            let mut a = self.midpoint[t] + sigma * b;
            let mut f = 1.0;
            for (j, &(i, e)) in self.ei.iter().enumerate() {
                a += self.coef[i][t] * l[j];
                f *= 1.0 + e * l[j];
            }
            f * a
        };
        let optimise = |sigma: f64, dir: f64| -> f64 {
            let mut best = f64::NEG_INFINITY;
            for mask in 0..(1usize << k) {
                let mut l: Vec<f64> = (0..k)
                    .map(|j| if mask >> j & 1 == 1 { 1.0 } else { -1.0 })
                    .collect();
                let mut val = dir * g(&l, sigma);
                for _ in 0..50 {
                    let mut improved = false;
                    for j in 0..k {
                        let (i, e) = self.ei[j];
                        let c = self.coef[i][t];
                        // P: the linear part without λ_j
                        let p = self.midpoint[t]
                            + sigma * b
                            + (0..k)
                                .filter(|&m| m != j)
                                .map(|m| self.coef[self.ei[m].0][t] * l[m])
                                .sum::<f64>();
                        let mut cands = vec![-1.0, 1.0];
                        if e != 0.0 && c != 0.0 {
                            let s = -(e * p + c) / (2.0 * e * c);
                            if s > -1.0 && s < 1.0 {
                                cands.push(s);
                            }
                        }
                        for cand in cands {
                            let old = l[j];
                            l[j] = cand;
                            let v = dir * g(&l, sigma);
                            if v > val + 1e-15 * val.abs() {
                                val = v;
                                improved = true;
                            } else {
                                l[j] = old;
                            }
                        }
                    }
                    if !improved {
                        break;
                    }
                }
                best = best.max(val);
            }
            dir * best
        };
        (optimise(-1.0, -1.0), optimise(1.0, 1.0))
    }

    /// Exact per-step bounds over the whole history.
    pub fn time_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (0..self.midpoint.len())
            .map(|t| self.step_bounds(t))
            .unzip()
    }

    /// Per-step bounds by PSO (the paper's procedure), at step t.
    pub fn step_bounds_pso(&self, t: usize, opts: &PsoOptions) -> (f64, f64) {
        let n = self.n_params();
        let (_, lo) = pso::minimize(n, &mut |l| self.value(t, l), opts, &[]);
        let (_, nhi) = pso::minimize(n, &mut |l| -self.value(t, l), opts, &[]);
        (lo, -nhi)
    }
}

/// Bounds of the peak of a response over the crossing.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PeakBounds {
    /// +1 when the peak is a maximum, −1 when a minimum (e.g. a downward deflection).
    pub sign: f64,
    pub midpoint: f64,
    pub lower: f64,
    pub upper: f64,
    /// The bound towards zero by PSO, for comparison with the exact one (NaN when the LP
    /// was exact and no cross-check was asked for).
    pub inner_pso: f64,
    /// How the inner bound was found: "lp" (exact) or "pso".
    pub inner_method: String,
    /// Step of the midpoint peak.
    pub midpoint_step: usize,
}

/// The step of a history's largest excursion |v| and its size (the first of equals; (0, 0)
/// for a history that never leaves zero).
pub(crate) fn largest_excursion(h: &[f64]) -> (usize, f64) {
    h.iter().enumerate().fold(
        (0, 0.0f64),
        |a, (t, v)| if v.abs() > a.1 { (t, v.abs()) } else { a },
    )
}

/// The peak bounds of an expansion. The peak is max_t of s·value (s = sign of the midpoint's
/// largest excursion), reported back in the response's own sign.
pub fn peak_bounds(x: &Expansion, opts: &PsoOptions) -> PeakBounds {
    let nt = x.midpoint.len();
    let (t_mid, _) = largest_excursion(&x.midpoint);
    let s = if x.midpoint[t_mid] < 0.0 { -1.0 } else { 1.0 };
    let (lo, hi) = x.time_bounds();
    // In the peak's own direction: per-step interval [a_t, b_t] of s·value.
    let a: Vec<f64> = (0..nt)
        .map(|t| if s > 0.0 { lo[t] } else { -hi[t] })
        .collect();
    let b: Vec<f64> = (0..nt)
        .map(|t| if s > 0.0 { hi[t] } else { -lo[t] })
        .collect();
    let outer = b.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let floor = a.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    // Only steps whose best case can reach the floor can be the peak.
    let cand: Vec<usize> = (0..nt).filter(|&t| b[t] >= floor).collect();
    let n = x.n_params();
    let peak_of = |l: &[f64]| {
        cand.iter()
            .map(|&t| s * x.value(t, l))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let (inner, method, seeds) = if x.ei.is_empty() {
        match inner_lp(x, s, &cand, None) {
            Some((v, l)) => (v, "lp", vec![l]),
            None => (f64::NAN, "pso", vec![]),
        }
    } else {
        // LP at each E·I vertex gives feasible points; PSO refines from them.
        let k = x.ei.len();
        let mut seeds = Vec::new();
        for mask in 0..(1usize << k) {
            let fixed: Vec<(usize, f64)> =
                x.ei.iter()
                    .enumerate()
                    .map(|(j, &(i, _))| (i, if mask >> j & 1 == 1 { 1.0 } else { -1.0 }))
                    .collect();
            if let Some((_, l)) = inner_lp(x, s, &cand, Some(&fixed)) {
                seeds.push(l);
            }
        }
        (f64::NAN, "pso", seeds)
    };
    // PSO: the method itself when the objective has an E·I factor; otherwise only a
    // cross-check of the exact LP, run when asked.
    let pso_val = if inner.is_nan() || opts.cross_check {
        pso::minimize(n, &mut |l| peak_of(l), opts, &seeds).1
    } else {
        f64::NAN
    };
    let inner = if inner.is_nan() { pso_val } else { inner };
    let (lower, upper) = if s > 0.0 {
        (inner, outer)
    } else {
        (-outer, -inner)
    };
    PeakBounds {
        sign: s,
        midpoint: x.midpoint[t_mid],
        lower,
        upper,
        inner_pso: s * pso_val,
        inner_method: method.into(),
        midpoint_step: t_mid,
    }
}

/// The λ at which the expansion's peak bound towards zero is attained (the LP optimum, or
/// PSO's with an E·I factor), for the refinement to solve the full model there.
pub fn inner_peak_lambda(x: &Expansion, s: f64, opts: &PsoOptions) -> Option<Vec<f64>> {
    let (lo, hi) = x.time_bounds();
    let nt = x.midpoint.len();
    let a: Vec<f64> = (0..nt)
        .map(|t| if s > 0.0 { lo[t] } else { -hi[t] })
        .collect();
    let b: Vec<f64> = (0..nt)
        .map(|t| if s > 0.0 { hi[t] } else { -lo[t] })
        .collect();
    let floor = a.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let cand: Vec<usize> = (0..nt).filter(|&t| b[t] >= floor).collect();
    if x.ei.is_empty() {
        return inner_lp(x, s, &cand, None).map(|(_, l)| l);
    }
    let peak_of = |l: &[f64]| {
        cand.iter()
            .map(|&t| s * x.value(t, l))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    Some(pso::minimize(x.n_params(), &mut |l| peak_of(l), opts, &[]).0)
}

/// min over λ of max over t∈cand of s·(m_t + Σ c_it λ_i), the E·I parameters optionally fixed
/// (their factor then scales each row). Returns the optimum and its λ.
fn inner_lp(
    x: &Expansion,
    s: f64,
    cand: &[usize],
    fixed: Option<&[(usize, f64)]>,
) -> Option<(f64, Vec<f64>)> {
    let n = x.n_params();
    let mut p = Problem::new(OptimizationDirection::Minimize);
    let z = p.add_var(1.0, (f64::NEG_INFINITY, f64::INFINITY));
    let lam: Vec<_> = (0..n)
        .map(
            |i| match fixed.and_then(|f| f.iter().find(|(j, _)| *j == i)) {
                Some(&(_, v)) => p.add_var(0.0, (v, v)),
                None => p.add_var(0.0, (-1.0, 1.0)),
            },
        )
        .collect();
    let factor: f64 = match fixed {
        Some(f) => x
            .ei
            .iter()
            .map(|&(i, e)| 1.0 + e * f.iter().find(|(j, _)| *j == i).map(|v| v.1).unwrap_or(0.0))
            .product(),
        None => 1.0,
    };
    for &t in cand {
        // z − s·f·Σ c_it λ_i ≥ s·f·m_t
        let mut row = vec![(z, 1.0)];
        for i in 0..n {
            let c = s * factor * x.coef[i][t];
            if c != 0.0 {
                row.push((lam[i], -c));
            }
        }
        p.add_constraint(row.as_slice(), ComparisonOp::Ge, s * factor * x.midpoint[t]);
    }
    let sol = match p.solve().ok()? {
        microlp::SolveOutcome::Solution(s) => s,
        _ => return None,
    };
    Some((sol.objective(), lam.iter().map(|v| sol[*v]).collect()))
}

/// Contribution of each parameter to the interval width at step t: |∂r/∂a_i|·Δa_i (Fig. 9),
/// ranked, largest first: (parameter index, contribution).
pub fn contributions(x: &Expansion, t: usize) -> Vec<(usize, f64)> {
    let mut v: Vec<(usize, f64)> = x
        .coef
        .iter()
        .enumerate()
        .map(|(i, c)| (i, c[t].abs()))
        .collect();
    v.sort_by(|a, b| b.1.total_cmp(&a.1));
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy() -> (Vec<f64>, Vec<Vec<f64>>) {
        let nt = 60;
        let mid: Vec<f64> = (0..nt)
            .map(|t| -((t as f64 / 10.0).sin().abs()) - 0.1)
            .collect();
        let coef = (0..4)
            .map(|i| {
                (0..nt)
                    .map(|t| 0.05 * ((t + 7 * i) as f64 / 6.0).cos())
                    .collect()
            })
            .collect();
        (mid, coef)
    }

    #[test]
    fn pso_reaches_the_exact_vertex_bounds() {
        let (mid, coef) = toy();
        let x = Expansion {
            midpoint: &mid,
            coef: coef.clone(),
            ei: vec![],
        };
        let opts = PsoOptions::default();
        for t in [3, 17, 40] {
            let (lo, hi) = x.step_bounds(t);
            let (plo, phi) = x.step_bounds_pso(t, &opts);
            assert!(
                (lo - plo).abs() < 1e-9 && (hi - phi).abs() < 1e-9,
                "{lo} {plo} {hi} {phi}"
            );
        }
        // with an E·I factor on parameters 0 and 1 (Eq. 15)
        let y = Expansion {
            midpoint: &mid,
            coef,
            ei: vec![(0, 0.1), (1, 0.05)],
        };
        for t in [3, 17, 40] {
            let (lo, hi) = y.step_bounds(t);
            let (plo, phi) = y.step_bounds_pso(t, &opts);
            assert!(
                (lo - plo).abs() < 1e-7 && (hi - phi).abs() < 1e-7,
                "{lo} {plo} {hi} {phi}"
            );
        }
    }

    #[test]
    fn peak_inner_bound_lp_matches_pso_and_brute_force() {
        let (mid, coef) = toy();
        let x = Expansion {
            midpoint: &mid,
            coef,
            ei: vec![],
        };
        let pb = peak_bounds(
            &x,
            &PsoOptions {
                cross_check: true,
                ..PsoOptions::default()
            },
        );
        // the peak is a minimum (negative); outer = most negative per-step lower bound
        assert_eq!(pb.sign, -1.0);
        let (lo, _) = x.time_bounds();
        assert_eq!(pb.lower, lo.iter().cloned().fold(f64::INFINITY, f64::min));
        // the inner (upper) bound: LP optimum, PSO can only be worse (smaller here) or equal
        assert!(
            pb.inner_pso <= pb.upper + 1e-9,
            "{} vs {}",
            pb.inner_pso,
            pb.upper
        );
        assert!(
            (pb.inner_pso - pb.upper).abs() < 1e-4 * pb.upper.abs(),
            "{} vs {}",
            pb.inner_pso,
            pb.upper
        );
        // no vertex can do better than the LP
        for mask in 0..16 {
            let l: Vec<f64> = (0..4)
                .map(|i| if mask >> i & 1 == 1 { 1.0 } else { -1.0 })
                .collect();
            let peak = (0..mid.len())
                .map(|t| x.value(t, &l))
                .fold(f64::INFINITY, f64::min);
            assert!(peak <= pb.upper + 1e-12);
        }
        assert!(pb.lower <= pb.midpoint && pb.midpoint <= pb.upper);
    }
}
