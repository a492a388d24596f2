//! References and refinements of the IAM: Monte Carlo over the box, the subinterval
//! technique (Eq. 16), and direct global optimisation of the full model.
//!
//! Monte Carlo samples λ uniformly (or by Latin hypercube) with one ChaCha8 stream per
//! sample, so the result does not depend on the number of threads; samples run in parallel
//! (rayon) and are folded into running minima and maxima, never held all at once.

use crate::interval::bounds::{peak_bounds, Expansion, PeakBounds};
use crate::interval::params::ParametricModel;
use crate::interval::pso::{self, PsoOptions};
use crate::interval::{Analysis, IamResult, IntervalError, Scenario};
use crate::progress::{self, Progress};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Per-step and peak bounds of every response.
#[derive(Clone, Debug)]
pub struct BoundsSet {
    /// `[response][step]`
    pub lower: Vec<Vec<f64>>,
    pub upper: Vec<Vec<f64>>,
    pub peak: Vec<PeakBounds>,
    /// Number of solves of the equation of motion.
    pub solves: usize,
}

/// The expansion of response k of an IAM result (coefficients ∂r/∂a_i·Δa_i).
pub fn expansion(r: &IamResult, k: usize) -> Expansion<'_> {
    Expansion {
        midpoint: &r.midpoint[k],
        coef: (0..r.radius.len())
            .map(|i| {
                r.sensitivity[i][k]
                    .iter()
                    .map(|s| s * r.radius[i])
                    .collect()
            })
            .collect(),
        ei: r.ei_factor[k].clone(),
    }
}

/// Per-step and peak bounds of an IAM result.
pub fn iam_bounds(r: &IamResult, pso: &PsoOptions) -> BoundsSet {
    let n = r.midpoint.len();
    let mut out = BoundsSet {
        lower: vec![],
        upper: vec![],
        peak: vec![],
        solves: r.solves,
    };
    for k in 0..n {
        let x = expansion(r, k);
        let (lo, hi) = x.time_bounds();
        out.lower.push(lo);
        out.upper.push(hi);
        out.peak.push(peak_bounds(&x, pso));
    }
    out
}

/// The subinterval technique (Eq. 16): parameters `split` = (index, L_i) are cut into L_i
/// equal subintervals, the IAM runs on each of the Π L_i sub-boxes (in parallel), and the
/// bounds are merged by interval union.
pub fn subinterval_bounds(
    an: &Analysis,
    sc: &Scenario,
    split: &[(usize, usize)],
    pso: &PsoOptions,
) -> Result<BoundsSet, IntervalError> {
    for &(i, l) in split {
        if l == 0 {
            return Err(IntervalError::Input(format!(
                "subinterval count for `{}` must be at least 1",
                an.model.params[i].name
            )));
        }
    }
    let total: usize = split.iter().map(|s| s.1).product();
    let mid = an.model.midpoint();
    let rad: Vec<f64> = an.model.params.iter().map(|p| p.radius).collect();
    let boxes: Vec<(Vec<f64>, Vec<f64>)> = (0..total)
        .map(|mut idx| {
            let mut c = mid.clone();
            let mut r = rad.clone();
            for &(i, l) in split {
                let s = idx % l;
                idx /= l;
                let lower = mid[i] - rad[i];
                // Eq. (16): [a_lo + 2(s−1)Δ/L, a_lo + 2sΔ/L], s from 1
                c[i] = lower + (2 * s + 1) as f64 * rad[i] / l as f64;
                r[i] = rad[i] / l as f64;
            }
            (c, r)
        })
        .collect();
    let parts: Vec<Result<BoundsSet, IntervalError>> = boxes
        .par_iter()
        .map(|(c, r)| {
            let res = an.iam_at(sc, c, r)?;
            Ok(iam_bounds(&res, pso))
        })
        .collect();
    let mut merged: Option<BoundsSet> = None;
    for p in parts {
        let p = p?;
        merged = Some(match merged {
            None => p,
            Some(mut m) => {
                for k in 0..m.lower.len() {
                    for t in 0..m.lower[k].len().min(p.lower[k].len()) {
                        m.lower[k][t] = m.lower[k][t].min(p.lower[k][t]);
                        m.upper[k][t] = m.upper[k][t].max(p.upper[k][t]);
                    }
                    m.peak[k].lower = m.peak[k].lower.min(p.peak[k].lower);
                    m.peak[k].upper = m.peak[k].upper.max(p.peak[k].upper);
                    m.peak[k].inner_pso = if m.peak[k].sign > 0.0 {
                        m.peak[k].inner_pso.min(p.peak[k].inner_pso)
                    } else {
                        m.peak[k].inner_pso.max(p.peak[k].inner_pso)
                    };
                }
                m.solves += p.solves;
                m
            }
        });
    }
    let mut m = merged.expect("at least one sub-box");
    // the midpoint peak is the whole box's
    let whole = an.model.midpoint();
    let _ = whole;
    for pk in &mut m.peak {
        pk.inner_method = format!("{} (union of {total} sub-boxes)", pk.inner_method);
    }
    Ok(m)
}

#[derive(Clone, Debug)]
pub struct McOptions {
    pub samples: usize,
    pub seed: u64,
    pub latin_hypercube: bool,
}

/// Monte Carlo bounds, with the running peak bounds after every sample (convergence, Fig. 7).
#[derive(Clone, Debug)]
pub struct McResult {
    pub lower: Vec<Vec<f64>>,
    pub upper: Vec<Vec<f64>>,
    /// Peak of each sample, `[sample][response]`, in sample order.
    pub peaks: Vec<Vec<f64>>,
    /// Peak bounds (lower, upper) of each response.
    pub peak_bounds: Vec<(f64, f64)>,
}

impl McResult {
    /// (n, lower, upper) of the peak of response k after n samples, at the given counts.
    pub fn convergence(&self, k: usize, counts: &[usize]) -> Vec<(usize, f64, f64)> {
        counts
            .iter()
            .filter(|&&n| n <= self.peaks.len() && n > 0)
            .map(|&n| {
                let (lo, hi) = self.peaks[..n]
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
                        (a.0.min(p[k]), a.1.max(p[k]))
                    });
                (n, lo, hi)
            })
            .collect()
    }
}

/// The λ of sample `i` of `n`.
fn sample_lambda(opts: &McOptions, n_params: usize, i: usize, perms: &[Vec<usize>]) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    rng.set_stream(i as u64 + 1);
    (0..n_params)
        .map(|d| {
            let u: f64 = rng.random();
            if opts.latin_hypercube {
                let stratum = perms[d][i] as f64;
                2.0 * (stratum + u) / opts.samples as f64 - 1.0
            } else {
                2.0 * u - 1.0
            }
        })
        .collect()
}

/// Peak of a history in the direction `sign` (+1 maximum, −1 minimum).
pub fn signed_peak(h: &[f64], sign: f64) -> f64 {
    sign * h.iter().map(|v| sign * v).fold(f64::NEG_INFINITY, f64::max)
}

/// Samples solved side by side before their histories are folded into the envelope.
const MC_CHUNK: usize = 256;

/// The error for a sample count whose bookkeeping does not fit in memory.
fn out_of_memory(samples: usize, what: &str) -> IntervalError {
    IntervalError::Input(format!(
        "{samples} Monte Carlo samples: not enough memory to keep {what}; use fewer samples"
    ))
}

/// One seeded random permutation of the sample indices per parameter (the Latin hypercube's
/// strata), or none for plain sampling.
fn latin_permutations(opts: &McOptions, np: usize) -> Result<Vec<Vec<usize>>, IntervalError> {
    if !opts.latin_hypercube {
        return Ok(vec![]);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x5EED_1A7E);
    (0..np)
        .map(|_| {
            let mut p: Vec<usize> = Vec::new();
            p.try_reserve_exact(opts.samples)
                .map_err(|_| out_of_memory(opts.samples, "the Latin hypercube's strata"))?;
            p.extend(0..opts.samples);
            for i in (1..p.len()).rev() {
                let j = rng.random_range(0..=i);
                p.swap(i, j);
            }
            Ok(p)
        })
        .collect()
}

/// Widens the envelope (`lower`, `upper`) by one sample's histories `r` (the first sample
/// sets it).
fn fold_envelope(lower: &mut Vec<Vec<f64>>, upper: &mut Vec<Vec<f64>>, r: &[Vec<f64>]) {
    if lower.is_empty() {
        *lower = r.to_vec();
        *upper = r.to_vec();
    }
    for k in 0..r.len() {
        for t in 0..r[k].len().min(lower[k].len()) {
            lower[k][t] = lower[k][t].min(r[k][t]);
            upper[k][t] = upper[k][t].max(r[k][t]);
        }
    }
}

/// Monte Carlo over the box. `signs` gives the direction of each response's peak. Reports
/// one stage, "Monte Carlo", of one unit per sample to `progress`.
pub fn monte_carlo(
    an: &Analysis,
    sc: &Scenario,
    opts: &McOptions,
    signs: &[f64],
    progress: &(dyn Progress + Sync),
) -> Result<McResult, IntervalError> {
    if opts.samples == 0 {
        return Err(IntervalError::Input(
            "the Monte Carlo sample count must be at least 1".into(),
        ));
    }
    let np = an.model.params.len();
    let perms = latin_permutations(opts, np)?;
    let mut peaks: Vec<Vec<f64>> = Vec::new();
    peaks
        .try_reserve_exact(opts.samples)
        .map_err(|_| out_of_memory(opts.samples, "each sample's peak"))?;
    let stage = progress::stage(progress, "Monte Carlo", opts.samples as u64);
    let mut lower: Vec<Vec<f64>> = vec![];
    let mut upper: Vec<Vec<f64>> = vec![];
    // In chunks: the time histories of one chunk are held at a time, not those of every
    // sample (2,000 samples of 3 responses over 3,715 steps would take 178 MB). The envelope
    // is a min/max, so the order of the folding does not change it.
    let mut start = 0;
    while start < opts.samples {
        let end = (start + MC_CHUNK).min(opts.samples);
        let results: Vec<Result<Vec<Vec<f64>>, IntervalError>> = (start..end)
            .into_par_iter()
            .map(|i| {
                let lambda = sample_lambda(opts, np, i, &perms);
                let r = an.solve_at(sc, &an.model.at_lambda(&lambda));
                progress.advance(1);
                r
            })
            .collect();
        for r in results {
            let r = r?;
            fold_envelope(&mut lower, &mut upper, &r);
            peaks.push(
                r.iter()
                    .zip(signs)
                    .map(|(h, &s)| signed_peak(h, s))
                    .collect::<Vec<f64>>(),
            );
        }
        start = end;
    }
    drop(stage);
    let nr = lower.len();
    let peak_bounds = (0..nr)
        .map(|k| {
            peaks
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |a, p: &Vec<f64>| {
                    (a.0.min(p[k]), a.1.max(p[k]))
                })
        })
        .collect();
    Ok(McResult {
        lower,
        upper,
        peaks,
        peak_bounds,
    })
}

/// Bounds of the peak of response `k` of the full model by PSO directly over the VBI solver
/// within the box (beyond the paper: a third reference, not limited by the Taylor expansion
/// nor by sampling). Returns (lower, upper, solves). Reports one stage, "global PSO", of one
/// unit per solve to `progress`.
pub fn global_peak_bounds(
    an: &Analysis,
    sc: &Scenario,
    k: usize,
    sign: f64,
    opts: &PsoOptions,
    seeds: &[Vec<f64>],
    progress: &(dyn Progress + Sync),
) -> Result<(f64, f64, usize), IntervalError> {
    let np = an.model.params.len();
    let solves = AtomicUsize::new(0);
    let per_swarm = pso::solves(opts);
    let _stage = progress::stage(progress, "global PSO", 2 * per_swarm as u64);
    // One swarm per direction; the two are independent (each its own seeded stream), so
    // they run side by side with the same result as one after the other.
    let run = |dir: f64| -> Result<f64, IntervalError> {
        let mut failure: Option<IntervalError> = None;
        let mut f = |l: &[f64]| -> f64 {
            solves.fetch_add(1, Ordering::Relaxed);
            progress.advance(1);
            match an.solve_at(sc, &an.model.at_lambda(l)) {
                Ok(r) => dir * signed_peak(&r[k], sign),
                Err(e) => {
                    failure.get_or_insert(e);
                    f64::INFINITY
                }
            }
        };
        let best = pso::minimize(np, &mut f, opts, seeds).1;
        match failure {
            Some(e) => Err(e),
            None => Ok(dir * best),
        }
    };
    let (lo, hi) = rayon::join(|| run(1.0), || run(-1.0));
    Ok((lo?, hi?, solves.load(Ordering::Relaxed)))
}

/// Parses a subinterval request against the model and the midpoint result: `L` (every
/// parameter in L subintervals), `auto:K:L` (the K parameters contributing most to the
/// peaks of all responses, each response weighted by its own peak), or `NAME:L,NAME:L`
/// (names or labels). Errors are messages for the caller to place.
pub fn parse_subintervals(
    s: &str,
    model: &ParametricModel,
    iam: &IamResult,
) -> Result<Vec<(usize, usize)>, String> {
    let s = s.trim();
    if let Ok(l) = s.parse::<usize>() {
        if l == 0 {
            return Err("the number of subintervals must be at least 1".into());
        }
        return Ok((0..model.params.len()).map(|i| (i, l)).collect());
    }
    if let Some(rest) = s.strip_prefix("auto:") {
        let (k, l) = rest
            .split_once(':')
            .ok_or_else(|| format!("`{s}`: expected auto:K:L"))?;
        let k = whole_count(k, s, "K")?;
        let l = whole_count(l, s, "L")?;
        if l == 0 {
            return Err(format!(
                "`{s}`: the number of subintervals must be at least 1"
            ));
        }
        let score = peak_contribution_scores(model, iam);
        let mut idx: Vec<usize> = (0..model.params.len()).collect();
        idx.sort_by(|a, b| score[*b].total_cmp(&score[*a]));
        return Ok(idx.into_iter().take(k).map(|i| (i, l)).collect());
    }
    s.split(',')
        .map(|part| named_subintervals(part, model))
        .collect()
}

/// Each parameter's contribution to every response's peak, each response normalised by its
/// own peak: the ranking of `auto:K:L`.
fn peak_contribution_scores(model: &ParametricModel, iam: &IamResult) -> Vec<f64> {
    let mut score = vec![0.0; model.params.len()];
    for kk in 0..iam.midpoint.len() {
        let x = expansion(iam, kk);
        let (t, peak) = crate::interval::bounds::largest_excursion(&x.midpoint);
        if peak <= 0.0 {
            continue;
        }
        for (i, c) in crate::interval::bounds::contributions(&x, t) {
            score[i] += c / peak;
        }
    }
    score
}

/// A count of a subinterval request (`what` of `request`): a whole number, said so when it is
/// negative, fractional or past what a count can hold.
fn whole_count(text: &str, request: &str, what: &str) -> Result<usize, String> {
    text.trim().parse::<usize>().map_err(|e| match e.kind() {
        std::num::IntErrorKind::PosOverflow => {
            format!("`{request}`: {what} `{text}` is too large")
        }
        _ => format!("`{request}`: {what} `{text}` is not a whole number (1, 2, 3, …)"),
    })
}

/// One `NAME:L` of a subinterval request: the parameter (by name or label) and L ≥ 1.
fn named_subintervals(part: &str, model: &ParametricModel) -> Result<(usize, usize), String> {
    let (name, l) = part
        .trim()
        .rsplit_once(':')
        .ok_or_else(|| format!("`{part}`: expected NAME:L"))?;
    let l = whole_count(l, part, "L")?;
    if l == 0 {
        return Err(format!(
            "`{part}`: the number of subintervals must be at least 1"
        ));
    }
    let i = model
        .params
        .iter()
        .position(|p| p.name == name || p.label == name)
        .ok_or_else(|| {
            format!(
                "`{name}` is not one of the interval parameters ({})",
                model
                    .params
                    .iter()
                    .map(|p| p.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
    Ok((i, l))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subinterval_counts_say_what_is_wrong_with_them() {
        assert_eq!(whole_count(" 3", "auto:3:2", "K"), Ok(3));
        let e = whole_count("-1", "auto:-1:2", "K").unwrap_err();
        assert!(e.contains("K `-1` is not a whole number"), "{e}");
        let e = whole_count("2.5", "girder.E:2.5", "L").unwrap_err();
        assert!(e.contains("not a whole number"), "{e}");
        let e = whole_count("99999999999999999999", "auto:99999999999999999999:2", "K");
        assert!(e.unwrap_err().contains("is too large"));
    }
}
