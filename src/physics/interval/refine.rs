//! Refinement of the expansion's bounds with full solves of the model.
//!
//! The first-order expansion (the paper's IAM) is an *outer* estimate: fast, but loose where
//! the response is far from linear in the parameters — above all over long crossings, where a
//! change of a stiffness shifts the phase of the vehicle's and the bridge's oscillations and
//! the first-order sensitivity of a shifted oscillation grows with time. This module solves
//! the full model at the parameter vectors where the bounds are attained and returns, beside
//! the outer estimate:
//!
//! - the **inner** bound: the union of those full solutions, per step and for the peaks — a
//!   range the model really reaches;
//! - the **gap** between the two, relative to each response's peak;
//! - an **adaptive** split of the box (Eq. 16's union of sub-box expansions) where the gap
//!   exceeds the tolerance, splitting the parameter that contributes most, within a budget.
//!
//! Which vectors are solved: for a small box (≤ `vertex_limit` parameters) every vertex, and
//! for ≤ `grid_limit` parameters the 3ⁿ grid of vertices, edge and face centres (the interior
//! search for responses that are not monotone), followed by a compass search from the best
//! grid point of every peak that is not attained at a vertex; for a larger box the distinct
//! sign patterns that each step's linearisation selects (the most significant steps first),
//! the LP and vertex optima of the expansion's peak bounds, and then a vertex-flip ascent
//! from the best of them for every peak (single flips, all improving flips together and
//! the best vertices of a secant model through the sweep's solves), restarted from seeded
//! random kicks of the best vertex among its most influential parameters while its budget
//! lasts (a budget of its own, `search_solves`): the sign patterns
//! miss extremes where the response is not linear in the parameters (on the paper's Table 3
//! at η ≥ 0.10 by 3–5 % of the peak), and one ascent stops at a local optimum of the vertices
//! (up to 7.6 % short at η = 0.15). When every vertex was solved
//! and each peak is monotone along every parameter through its optimum, the inner peak bound
//! is exact for a monotone response, and [`RefinedBounds::exact`] says so; the adaptive split
//! of the outer estimate is then skipped (it could only tighten an estimate no longer needed).
//!
//! [`refine_with_progress`] reports where it is, one unit per full solve, in three stages
//! one after the other: "refinement: enumeration" (the vertices, grid or sign patterns and
//! the expansion's optima: a known count), "refinement: interior search" (small box) or
//! "refinement: flip search" (large box), whose totals are the search's budget (an estimate:
//! a search ends when no move improves), and "refinement: split" (the sub-box expansions,
//! out of the solve budget left; skipped when the attained bounds are exact).
//!
//! This module knows boxes and solves; it does not know campaigns, files, sensors or how
//! progress is shown.

use crate::interval::bounds::contributions;
use crate::interval::pso::PsoOptions;
use crate::interval::reference::{
    expansion, iam_bounds, signed_peak, subinterval_bounds, BoundsSet,
};
use crate::interval::{Analysis, IamResult, IntervalError, Scenario};
use crate::progress::{self, Progress};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::collections::BTreeSet;

/// Options of the refinement.
#[derive(Clone, Debug)]
pub struct RefineOptions {
    /// Largest acceptable gap between outer and inner peak bounds, relative to the peak.
    pub tolerance: f64,
    /// Budget of full solves (vertex/grid/pattern solves and the sub-box expansions).
    pub max_solves: usize,
    /// Enumerate every vertex up to this many parameters.
    pub vertex_limit: usize,
    /// Solve the 3ⁿ grid up to this many parameters.
    pub grid_limit: usize,
    /// Distinct sign patterns solved for a box too large to enumerate.
    pub max_patterns: usize,
    /// Least relative reduction of the largest gap that a split must give for the next one
    /// to be tried. Where the expansion fails for a reason that splitting does not cure (the
    /// phase growth of a long crossing), more sub-boxes only spend the budget.
    pub min_gain: f64,
    /// Full solves the vertex-flip search (ascents and kicked restarts) may spend on a box
    /// too large to enumerate (beyond `max_solves`, which bounds the enumeration and the
    /// outer split).
    pub search_solves: usize,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            tolerance: 0.02,
            max_solves: 160,
            vertex_limit: 6,
            grid_limit: 0,
            max_patterns: 48,
            min_gain: 0.2,
            search_solves: 480,
        }
    }
}

/// The inner (attained) bound of one response's peak and where it is attained.
#[derive(Clone, Debug, serde::Serialize)]
pub struct InnerPeak {
    pub lower: f64,
    pub upper: f64,
    /// λ at which `lower` and `upper` are attained.
    pub lambda_lower: Vec<f64>,
    pub lambda_upper: Vec<f64>,
}

impl InnerPeak {
    /// Where the bound in direction `dir` (−1 lower, +1 upper) is attained.
    fn lambda(&self, dir: f64) -> &[f64] {
        if dir < 0.0 {
            &self.lambda_lower
        } else {
            &self.lambda_upper
        }
    }
}

/// Outer (expansion) and inner (full-solve) bounds, and how far apart they are.
#[derive(Clone, Debug)]
pub struct RefinedBounds {
    /// The expansion's bounds, over the adaptive split of the box.
    pub outer: BoundsSet,
    /// `[response][step]`: the union of the full solutions.
    pub inner_lower: Vec<Vec<f64>>,
    pub inner_upper: Vec<Vec<f64>>,
    pub inner_peak: Vec<InnerPeak>,
    /// Per response: max(outer.upper − inner.upper, inner.lower − outer.lower) / |peak|.
    pub gap: Vec<f64>,
    /// Subintervals of the outer estimate: (parameter, L).
    pub split: Vec<(usize, usize)>,
    /// Full solves of the equation of motion, the expansions' included.
    pub solves: usize,
    /// Every vertex solved and every peak monotone through its optimum.
    pub exact: bool,
    /// What the caller should tell the user (budget reached, expansion failing, …).
    pub notes: Vec<String>,
}

impl RefinedBounds {
    /// The refined bounds as a [`BoundsSet`]: the inner (attained) histories and peaks.
    pub fn attained(&self) -> BoundsSet {
        let mut peak = self.outer.peak.clone();
        for (p, ip) in peak.iter_mut().zip(&self.inner_peak) {
            p.lower = ip.lower;
            p.upper = ip.upper;
            p.inner_method = "full solves (refined)".into();
        }
        BoundsSet {
            lower: self.inner_lower.clone(),
            upper: self.inner_upper.clone(),
            peak,
            solves: self.solves,
        }
    }
}

/// A full solve at λ: the history of every response (`[response][step]`). The refinement
/// solves the model through this, so that its searches can be tested on closed-form
/// responses.
type Solve<'a> = dyn Fn(&[f64]) -> Result<Vec<Vec<f64>>, IntervalError> + Sync + 'a;

/// The running union of full solutions.
struct Union<'a> {
    solve: &'a Solve<'a>,
    lower: Vec<Vec<f64>>,
    upper: Vec<Vec<f64>>,
    peak: Vec<InnerPeak>,
    signs: Vec<f64>,
    /// Signed peaks of every response at each solved λ.
    solved: std::collections::BTreeMap<Vec<i64>, Vec<f64>>,
    solves: usize,
}

impl<'a> Union<'a> {
    /// The union of the midpoint solution `midpoint` (`[response][step]`) of a box of `n`
    /// parameters, the peaks taken in the directions `signs`.
    fn new(solve: &'a Solve<'a>, midpoint: &[Vec<f64>], n: usize, signs: Vec<f64>) -> Self {
        let peaks: Vec<f64> = midpoint
            .iter()
            .zip(&signs)
            .map(|(h, &s)| signed_peak(h, s))
            .collect();
        Union {
            solve,
            lower: midpoint.to_vec(),
            upper: midpoint.to_vec(),
            peak: peaks
                .iter()
                .map(|&p| InnerPeak {
                    lower: p,
                    upper: p,
                    lambda_lower: vec![0.0; n],
                    lambda_upper: vec![0.0; n],
                })
                .collect(),
            solved: std::collections::BTreeMap::from([(key(&vec![0.0; n]), peaks)]),
            signs,
            solves: 0,
        }
    }

    /// How many distinct vectors of `lists` are not solved yet.
    fn unsolved(&self, lists: &[Vec<Vec<f64>>]) -> usize {
        lists
            .iter()
            .flatten()
            .map(|l| key(l))
            .filter(|k| !self.solved.contains_key(k))
            .collect::<BTreeSet<_>>()
            .len()
    }

    /// Solves the not yet solved vectors among `cands` (in parallel) and folds them in.
    fn add(&mut self, cands: Vec<Vec<f64>>) -> Result<(), IntervalError> {
        let fresh: Vec<Vec<f64>> = cands
            .into_iter()
            .filter(|l| !self.solved.contains_key(&key(l)))
            .collect();
        self.solve_all(fresh)?;
        Ok(())
    }

    /// Solves every distinct vector of `ls` (in parallel, whether solved before or not),
    /// folds them in and returns them with their solutions.
    fn solve_all(
        &mut self,
        mut ls: Vec<Vec<f64>>,
    ) -> Result<Vec<(Vec<f64>, Vec<Vec<f64>>)>, IntervalError> {
        ls.sort_by_key(|l| key(l));
        ls.dedup_by(|a, b| key(a) == key(b));
        let solve = self.solve;
        let sols: Vec<Result<Vec<Vec<f64>>, IntervalError>> =
            ls.par_iter().map(|l| solve(l)).collect();
        let mut out = Vec::with_capacity(ls.len());
        for (l, s) in ls.into_iter().zip(sols) {
            let s = s?;
            self.solves += 1;
            self.fold(&l, &s);
            out.push((l, s));
        }
        Ok(out)
    }

    fn fold(&mut self, l: &[f64], s: &[Vec<f64>]) {
        let peaks: Vec<f64> = s
            .iter()
            .zip(&self.signs)
            .map(|(h, &sg)| signed_peak(h, sg))
            .collect();
        self.solved.insert(key(l), peaks);
        for k in 0..s.len() {
            let m = self.lower[k].len().min(s[k].len());
            for t in 0..m {
                self.lower[k][t] = self.lower[k][t].min(s[k][t]);
                self.upper[k][t] = self.upper[k][t].max(s[k][t]);
            }
            let p = signed_peak(&s[k], self.signs[k]);
            let ip = &mut self.peak[k];
            if p < ip.lower {
                ip.lower = p;
                ip.lambda_lower = l.to_vec();
            }
            if p > ip.upper {
                ip.upper = p;
                ip.lambda_upper = l.to_vec();
            }
        }
    }

    /// Peak value of response `k` at λ (a fresh solve), counted.
    fn peak_at(&mut self, k: usize, l: &[f64]) -> Result<f64, IntervalError> {
        if let Some(p) = self.solved.get(&key(l)) {
            return Ok(p[k]);
        }
        let s = (self.solve)(l)?;
        self.solves += 1;
        self.fold(l, &s);
        Ok(signed_peak(&s[k], self.signs[k]))
    }

    /// Response `k`'s history at each of `ls`, from `kept` (the histories this search has
    /// kept) or solved (again, when only the peak was kept), and kept.
    fn histories(
        &mut self,
        k: usize,
        ls: &[Vec<f64>],
        kept: &mut std::collections::BTreeMap<Vec<i64>, Vec<f64>>,
    ) -> Result<Vec<Vec<f64>>, IntervalError> {
        let missing: Vec<Vec<f64>> = ls
            .iter()
            .filter(|l| !kept.contains_key(&key(l)))
            .cloned()
            .collect();
        for (l, mut s) in self.solve_all(missing)? {
            kept.insert(key(&l), s.swap_remove(k));
        }
        Ok(ls.iter().map(|l| kept[&key(l)].clone()).collect())
    }
}

/// λ rounded to 1e-9, as a set key.
fn key(l: &[f64]) -> Vec<i64> {
    l.iter().map(|v| (v * 1e9).round() as i64).collect()
}

/// Refines the expansion `iam` of the whole box (computed by `an.iam(sc)`): the attained
/// (inner) bounds from full solves where the bounds are attained, then the outer bound split
/// where the gap between the two exceeds the tolerance. Shows no progress
/// ([`refine_with_progress`] does).
pub fn refine(
    an: &Analysis,
    sc: &Scenario,
    iam: &IamResult,
    pso: &PsoOptions,
    opts: &RefineOptions,
) -> Result<RefinedBounds, IntervalError> {
    refine_with_progress(an, sc, iam, pso, opts, &progress::SILENT)
}

/// [`refine`], reporting its stages to `progress` (one unit per full solve; see the module's
/// documentation). The results do not depend on the progress.
pub fn refine_with_progress(
    an: &Analysis,
    sc: &Scenario,
    iam: &IamResult,
    pso: &PsoOptions,
    opts: &RefineOptions,
    progress: &(dyn Progress + Sync),
) -> Result<RefinedBounds, IntervalError> {
    let n = iam.radius.len();
    let mut notes = Vec::new();
    let whole_box = iam_bounds(iam, pso);
    let signs: Vec<f64> = whole_box.peak.iter().map(|p| p.sign).collect();
    let active = active_parameters(an, iam, &mut notes);
    // Every solve of the union goes through here (in parallel too): one unit each.
    let solve = |l: &[f64]| {
        let r = an.solve_at(sc, &an.model.at_lambda(l));
        progress.advance(1);
        r
    };
    let mut u = Union::new(&solve, &iam.midpoint, n, signs);
    let ctx = RefineContext {
        an,
        sc,
        iam,
        pso,
        opts,
        active: &active,
        progress,
    };
    let attained = attain(&ctx, &mut u, &whole_box, &mut notes)?;
    let (mut outer, split, expansion_solves) =
        split_outer(&ctx, whole_box, &u, &attained, &mut notes)?;
    expansion_failures(an, &mut outer, &u, &mut notes);
    let gap = gaps(&outer, &u);
    outer.solves = expansion_solves;
    Ok(RefinedBounds {
        outer,
        inner_lower: u.lower,
        inner_upper: u.upper,
        inner_peak: u.peak,
        gap,
        split,
        solves: u.solves + expansion_solves,
        exact: attained.exact,
        notes,
    })
}

/// The parameters that move some response; the others are noted and held at their midpoints.
fn active_parameters(an: &Analysis, iam: &IamResult, notes: &mut Vec<String>) -> Vec<usize> {
    let inert = inert_parameters(iam);
    for &i in &inert {
        notes.push(format!(
            "parameter `{}` does not move any response: held at its midpoint",
            an.model.params[i].name
        ));
    }
    (0..iam.radius.len())
        .filter(|i| !inert.contains(i))
        .collect()
}

/// What the search for attained bounds found.
struct Attained {
    /// Every vertex solved and every peak monotone through its optimum.
    exact: bool,
    /// Solves of the vertex-flip search, which has a budget of its own (0 for a small box).
    search_solves: usize,
}

/// Folds into `u` the full solves where the bounds are attained: for a small box every
/// vertex (and the 3-level grid) and an interior search, for a large one the linearisation's
/// sign patterns and a vertex-flip search; in both the optima of the expansion's peaks.
fn attain(
    ctx: &RefineContext,
    u: &mut Union,
    whole_box: &BoundsSet,
    notes: &mut Vec<String>,
) -> Result<Attained, IntervalError> {
    let (iam, active, opts) = (ctx.iam, ctx.active, ctx.opts);
    let n = iam.radius.len();
    let small = active.len() <= opts.vertex_limit;
    let mut lists = if small && active.len() <= opts.grid_limit {
        vec![vertices(n, active), grid3(n, active)]
    } else if small {
        vec![vertices(n, active)]
    } else {
        vec![sign_patterns(iam, active, opts.max_patterns)]
    };
    // The expansion's optima do not depend on the solves: listed first, solved last.
    lists.push(peak_optima(iam, whole_box, ctx.pso));
    let enumeration = u.unsolved(&lists) as u64;
    let stage = progress::stage(ctx.progress, "refinement: enumeration", enumeration);
    for l in lists {
        u.add(l)?;
    }
    drop(stage);
    if small {
        let estimate = interior_estimate(u.peak.len(), active.len(), opts);
        let _stage = progress::stage(ctx.progress, "refinement: interior search", estimate);
        let monotone = interior_search(u, active, opts)?;
        return Ok(Attained {
            exact: monotone,
            search_solves: 0,
        });
    }
    let before_search = u.solves;
    let budget = u.solves + opts.search_solves;
    let _stage = progress::stage(
        ctx.progress,
        "refinement: flip search",
        opts.search_solves as u64,
    );
    if !flip_search(u, active, budget)? {
        notes.push(format!(
            "the vertex-flip search of the peaks' optima spent its {} solves before every flip stopped improving: the attained bounds may lie inside the model's range",
            opts.search_solves
        ));
    }
    Ok(Attained {
        exact: false,
        search_solves: u.solves - before_search,
    })
}

/// Most solves of [`interior_search`] on a box of `active` parameters with `peaks` peaks:
/// per peak and direction a monotonicity line through its optimum (one fresh solve per
/// parameter, the vertices are known) and compass searches of 16 solves each, started while
/// a quarter of `max_solves` lasts. An upper bound: most lines are shared or cut short.
fn interior_estimate(peaks: usize, active: usize, opts: &RefineOptions) -> u64 {
    let searches = 2 * peaks;
    let compass = (searches * 16).min(opts.max_solves / 4 + 16);
    (searches * active + compass) as u64
}

/// What the refinement's steps work with.
struct RefineContext<'a> {
    an: &'a Analysis,
    sc: &'a Scenario,
    iam: &'a IamResult,
    pso: &'a PsoOptions,
    opts: &'a RefineOptions,
    active: &'a [usize],
    progress: &'a (dyn Progress + Sync),
}

/// The outer bound: the expansion over the whole box, split (Eq. 16's union over
/// subintervals) in the parameter contributing most to the largest gap while that gap
/// exceeds the tolerance, splitting helps and the solve budget allows. Returns the bound,
/// the split and the expansions' solves.
fn split_outer(
    ctx: &RefineContext,
    whole_box: BoundsSet,
    u: &Union,
    attained: &Attained,
    notes: &mut Vec<String>,
) -> Result<(BoundsSet, Vec<(usize, usize)>, usize), IntervalError> {
    let (an, opts) = (ctx.an, ctx.opts);
    let n = ctx.iam.radius.len();
    let mut outer = whole_box;
    let mut split: Vec<(usize, usize)> = Vec::new();
    let mut expansion_solves = outer.solves;
    if attained.exact {
        if gaps(&outer, u).iter().any(|g| *g > opts.tolerance) {
            // Every vertex solved and every peak monotone through its optimum: the attained
            // bound is the range of a monotone response, and splitting the expansion could
            // only tighten an estimate that is no longer needed.
            notes.push(
                "the attained bounds are exact for a monotone response: the outer bound is the expansion over the whole box, not split further".into(),
            );
        }
        return Ok((outer, split, expansion_solves));
    }
    // The split may spend what the enumeration left of `max_solves`.
    let left = opts
        .max_solves
        .saturating_sub(u.solves - attained.search_solves + expansion_solves);
    let _stage = progress::stage(ctx.progress, "refinement: split", left as u64);
    loop {
        let gap = gaps(&outer, u);
        let worst = (0..gap.len()).max_by(|&a, &b| gap[a].total_cmp(&gap[b]));
        let Some(k) = worst.filter(|&k| gap[k] > opts.tolerance) else {
            break;
        };
        let Some(i) = next_split(ctx.iam, k, ctx.active, &split) else {
            break;
        };
        let trial = doubled(&split, i);
        let cost = trial.iter().map(|s| s.1).product::<usize>() * (n + 1);
        // The vertex-flip search has a budget of its own; the enumeration and the split
        // share `max_solves`.
        if u.solves - attained.search_solves + expansion_solves + cost > opts.max_solves {
            notes.push(format!(
                "solve budget {} reached with a gap of {:.1} % (tolerance {:.1} %); the outer bound stays the expansion over {}",
                opts.max_solves,
                100.0 * gap[k],
                100.0 * opts.tolerance,
                describe_split(an, &split)
            ));
            break;
        }
        let sub = subinterval_bounds(an, ctx.sc, &trial, ctx.pso)?;
        expansion_solves += sub.solves;
        ctx.progress.advance(sub.solves as u64);
        let before = gap[k];
        let after = gaps(&sub, u).into_iter().fold(0.0f64, f64::max);
        if after <= before {
            outer = sub;
            split = trial.clone();
        }
        if after > (1.0 - opts.min_gain) * before {
            // Over a long crossing the sub-boxes' expansions can be looser than the whole
            // box's (the phase growth is not a matter of the box's size): the better one
            // is kept, and splitting ends.
            notes.push(format!(
                "splitting to {} changed the largest gap from {:.1} % to {:.1} % (tolerance {:.1} %): sub-boxes do not cure the expansion here; the outer bound stays the expansion over {}",
                describe_split(an, &trial),
                100.0 * before,
                100.0 * after,
                100.0 * opts.tolerance,
                describe_split(an, &split)
            ));
            break;
        }
    }
    Ok((outer, split, expansion_solves))
}

/// `split` with parameter `i`'s subintervals doubled (2 when it was not split).
fn doubled(split: &[(usize, usize)], i: usize) -> Vec<(usize, usize)> {
    let mut trial = split.to_vec();
    match trial.iter_mut().find(|s| s.0 == i) {
        Some(s) => s.1 *= 2,
        None => trial.push((i, 2)),
    }
    trial
}

/// Parameters whose sensitivity is zero for every response at every step.
fn inert_parameters(iam: &IamResult) -> Vec<usize> {
    (0..iam.radius.len())
        .filter(|&i| {
            iam.radius[i] == 0.0
                || iam.sensitivity[i]
                    .iter()
                    .all(|h| h.iter().all(|v| *v == 0.0))
        })
        .collect()
}

/// Every vertex of the active parameters (inert ones at 0).
fn vertices(n: usize, active: &[usize]) -> Vec<Vec<f64>> {
    (0..1usize << active.len())
        .map(|mask| {
            let mut l = vec![0.0; n];
            for (b, &i) in active.iter().enumerate() {
                l[i] = if mask >> b & 1 == 1 { 1.0 } else { -1.0 };
            }
            l
        })
        .collect()
}

/// The 3ⁿ grid {−1, 0, 1}ⁿ of the active parameters.
fn grid3(n: usize, active: &[usize]) -> Vec<Vec<f64>> {
    let total = 3usize.pow(active.len() as u32);
    (0..total)
        .map(|mut idx| {
            let mut l = vec![0.0; n];
            for &i in active {
                l[i] = (idx % 3) as f64 - 1.0;
                idx /= 3;
            }
            l
        })
        .collect()
}

/// The distinct vertices that each step's linearisation selects for its lower and upper
/// bound, the steps of largest |midpoint| of every response first (round robin).
fn sign_patterns(iam: &IamResult, active: &[usize], max: usize) -> Vec<Vec<f64>> {
    let n = iam.radius.len();
    let nr = iam.midpoint.len();
    let order: Vec<Vec<usize>> = (0..nr)
        .map(|k| {
            let mut idx: Vec<usize> = (0..iam.midpoint[k].len()).collect();
            idx.sort_by(|&a, &b| {
                iam.midpoint[k][b]
                    .abs()
                    .total_cmp(&iam.midpoint[k][a].abs())
            });
            idx
        })
        .collect();
    let mut seen = BTreeSet::new();
    let mut out = Vec::new();
    let longest = order.iter().map(|o| o.len()).max().unwrap_or(0);
    'outer: for rank in 0..longest {
        for (k, o) in order.iter().enumerate() {
            let Some(&t) = o.get(rank) else { continue };
            let mut l = vec![0.0; n];
            for &i in active {
                let c = iam.sensitivity[i][k][t];
                l[i] = if c >= 0.0 { 1.0 } else { -1.0 };
            }
            for cand in [l.clone(), l.iter().map(|v| -v).collect::<Vec<f64>>()] {
                if seen.insert(key(&cand)) {
                    out.push(cand);
                    if out.len() >= max {
                        break 'outer;
                    }
                }
            }
        }
    }
    out
}

/// The λ of the expansion's peak bounds: the vertex of the bound away from zero (at the
/// step that attains it) and the LP/PSO optimum of the bound towards zero.
fn peak_optima(iam: &IamResult, outer: &BoundsSet, pso: &PsoOptions) -> Vec<Vec<f64>> {
    let mut out = Vec::new();
    for k in 0..iam.midpoint.len() {
        let x = expansion(iam, k);
        let s = outer.peak[k].sign;
        let (lo, hi) = (&outer.lower[k], &outer.upper[k]);
        let far = (0..lo.len())
            .max_by(|&a, &b| {
                let va = if s > 0.0 { hi[a] } else { -lo[a] };
                let vb = if s > 0.0 { hi[b] } else { -lo[b] };
                va.total_cmp(&vb)
            })
            .unwrap_or(0);
        out.push(
            x.coef
                .iter()
                .map(|c| if s * c[far] >= 0.0 { 1.0 } else { -1.0 })
                .collect(),
        );
        if let Some(l) = crate::interval::bounds::inner_peak_lambda(&x, s, pso) {
            out.push(l);
        }
    }
    out
}

/// Vertex-flip ascent for the peaks of a box too large to enumerate. From the best vertex
/// found so far for each peak and direction, every active parameter is flipped to its other
/// bound (the flips of a sweep solved together); the sweep moves to the best of the single
/// flips, of all improving flips together and of the few vertices that the secant model of
/// the sweep predicts best ([`secant_moves`]), and repeats until none improves. The
/// linearisation's sign patterns miss optima where the response is not linear in the
/// parameters (an E·I product, a phase shift over a long crossing); a response monotone in
/// each parameter has its extremes at vertices, which this search reaches one coordinate at a
/// time, and the secant moves reach peaks that move to another time step only when several
/// parameters change together. Returns false when `budget` (total solves) ran out first.
fn flip_search(u: &mut Union, active: &[usize], budget: usize) -> Result<bool, IntervalError> {
    let mut converged = true;
    for k in 0..u.peak.len() {
        for dir in [-1.0, 1.0] {
            let start = best_vertex(u, k, dir, active);
            converged &= flip_ascent(u, k, dir, active, budget, start)?;
        }
    }
    // An ascent ends at a local optimum of the vertices (no move improves), and on a
    // response that is far from linear another basin can lie higher (Table 3's moment at
    // η = 0.15: 5 % higher). While the budget lasts, each peak's best vertex is kicked by
    // flipping a few parameters at random (seeded) among those whose single flips move the
    // peak most there, and the ascent resumed from there: an iterated local search, which
    // keeps whatever it finds. A kick of the parameters that barely move the peak would only
    // be undone by the next ascent (on Table 3, 6 of the 27 move it by less than 0.3 %).
    let searches = 2 * u.peak.len();
    let mut rng = ChaCha8Rng::seed_from_u64(KICK_SEED);
    let mut round = 0;
    while u.solves + searches * (active.len() + 2) <= budget && round < MAX_KICKS {
        for k in 0..u.peak.len() {
            for dir in [-1.0, 1.0] {
                let mut start = best_vertex(u, k, dir, active);
                let pool: Vec<usize> = ranked(u, k, &start, active)
                    .into_iter()
                    .take(KICK_POOL)
                    .collect();
                for _ in 0..KICK_FLIPS.min(active.len()) {
                    let i = pool[rng.random_range(0..pool.len())];
                    start[i] = -start[i];
                }
                flip_ascent(u, k, dir, active, budget, start)?;
            }
        }
        round += 1;
    }
    Ok(converged)
}

/// Seed of the kicks of the iterated vertex search (results are reproducible).
const KICK_SEED: u64 = 0x6b69_636b;
/// Parameters flipped by one kick (drawn with replacement: a parameter drawn twice stays).
const KICK_FLIPS: usize = 5;
/// The kicks draw among this many parameters, those whose single flips at the kicked
/// vertex move the peak most ([`ranked`]).
const KICK_POOL: usize = 12;
/// Most kick rounds (each one ascent per peak and direction).
const MAX_KICKS: usize = 8;
/// Vertices of the secant model solved per sweep.
const SECANT_MOVES: usize = 3;

/// The vertex nearest the best point found so far for peak k in direction `dir` (a zero
/// goes to +1; inactive parameters stay at the midpoint).
fn best_vertex(u: &Union, k: usize, dir: f64, active: &[usize]) -> Vec<f64> {
    u.peak[k]
        .lambda(dir)
        .iter()
        .enumerate()
        .map(|(i, v)| {
            if !active.contains(&i) {
                0.0
            } else if *v < 0.0 {
                -1.0
            } else {
                1.0
            }
        })
        .collect()
}

/// One peak's and direction's ascent of [`flip_search`], from the vertex `start`.
fn flip_ascent(
    u: &mut Union,
    k: usize,
    dir: f64,
    active: &[usize],
    budget: usize,
    start: Vec<f64>,
) -> Result<bool, IntervalError> {
    // Histories of response k at this sweep's vertex and its flips (the secant model).
    let mut kept = std::collections::BTreeMap::new();
    let mut at = start;
    let mut value = dir * u.peak_at(k, &at)?;
    loop {
        if u.solves + active.len() + 2 + SECANT_MOVES > budget {
            return Ok(false);
        }
        let flips: Vec<Vec<f64>> = active.iter().map(|&i| flipped(&at, &[i])).collect();
        let mut cands = sweep_moves(u, k, dir, value, active, &at, &flips, &mut kept)?;
        cands.extend(flips);
        let gain = |u: &Union, l: &[f64]| dir * u.solved[&key(l)][k] - value;
        let Some(next) = cands
            .into_iter()
            .filter(|l| gain(u, l) > 1e-12 * value.abs())
            .max_by(|a, b| gain(u, a).total_cmp(&gain(u, b)))
        else {
            return Ok(true);
        };
        value = dir * u.solved[&key(&next)][k];
        let (ka, kn) = (key(&at), key(&next));
        kept.retain(|l, _| *l == ka || *l == kn);
        at = next;
    }
}

/// Solves a sweep at `at` (its `flips`) and the moves beyond single flips: all improving
/// flips together and the secant model's best vertices; returns those moves (solved). Where
/// the whole sweep was solved before (a kicked ascent back in a known basin), only the
/// combination of the improving flips is added: its secant moves were tried then.
#[allow(clippy::too_many_arguments)]
fn sweep_moves(
    u: &mut Union,
    k: usize,
    dir: f64,
    value: f64,
    active: &[usize],
    at: &[f64],
    flips: &[Vec<f64>],
    kept: &mut std::collections::BTreeMap<Vec<i64>, Vec<f64>>,
) -> Result<Vec<Vec<f64>>, IntervalError> {
    let known = flips.iter().all(|l| u.solved.contains_key(&key(l)));
    let mut moves = Vec::new();
    if !known {
        let mut ls = vec![at.to_vec()];
        ls.extend(flips.iter().cloned());
        let h = u.histories(k, &ls, kept)?;
        for set in secant_moves(&h[0], &h[1..], u.signs[k], dir, SECANT_MOVES) {
            let idx: Vec<usize> = set.iter().map(|&j| active[j]).collect();
            moves.push(flipped(at, &idx));
        }
    }
    let improving: Vec<usize> = (0..flips.len())
        .filter(|&j| dir * u.solved[&key(&flips[j])][k] - value > 1e-12 * value.abs())
        .map(|j| active[j])
        .collect();
    if improving.len() > 1 {
        moves.push(flipped(at, &improving));
    }
    let fresh: Vec<Vec<f64>> = moves
        .iter()
        .filter(|l| !kept.contains_key(&key(l)))
        .cloned()
        .collect();
    u.histories(k, &fresh, kept)?;
    Ok(moves)
}

/// The active parameters by how much their single flip at `at` moves peak k (largest first;
/// flips not solved last).
fn ranked(u: &Union, k: usize, at: &[f64], active: &[usize]) -> Vec<usize> {
    let here = u.solved.get(&key(at)).map(|p| p[k]);
    let effect = |i: usize| -> f64 {
        match (here, u.solved.get(&key(&flipped(at, &[i])))) {
            (Some(h), Some(p)) => (p[k] - h).abs(),
            _ => -1.0,
        }
    };
    let mut out = active.to_vec();
    out.sort_by(|&a, &b| effect(b).total_cmp(&effect(a)));
    out
}

/// `l` with the parameters `idx` flipped to their other bound.
fn flipped(l: &[f64], idx: &[usize]) -> Vec<f64> {
    let mut out = l.to_vec();
    for &i in idx {
        out[i] = -out[i];
    }
    out
}

/// The sets of flips (indices into `flipped`) that the secant model of a sweep predicts to
/// improve the peak most, best first, at most `max`. The model is linear through the sweep's
/// vertex (history `base`) and each single flip (`flipped[i]`): flipping a set S gives
/// base + Σ_{i∈S} (flipped[i] − base) at every step. Its best set for the peak is found
/// without solves: from no flip and from the pattern that each step most likely to carry
/// the peak selects, a best-improvement flip search on the model. A single flip sees only
/// the peak's own step; the model also sees a peak moving to another step when several
/// parameters change together (a phase shift over a long crossing).
fn secant_moves(
    base: &[f64],
    flipped: &[Vec<f64>],
    sign: f64,
    dir: f64,
    max: usize,
) -> Vec<Vec<usize>> {
    let m = SecantModel::new(base, flipped, sign, dir * sign);
    let none = m.value(&vec![false; flipped.len()]);
    let mut found: Vec<(f64, Vec<bool>)> = Vec::new();
    for start in m.starts(SECANT_STARTS) {
        let (v, set) = m.local_search(start);
        if v > none + 1e-12 * none.abs() && !found.iter().any(|f| f.1 == set) {
            found.push((v, set));
        }
    }
    found.sort_by(|a, b| b.0.total_cmp(&a.0));
    found
        .into_iter()
        .take(max)
        .map(|(_, set)| (0..set.len()).filter(|&i| set[i]).collect())
        .collect()
}

/// Starts of the secant model's search per sweep.
const SECANT_STARTS: usize = 8;

/// The secant model of [`secant_moves`], in the peak's own sign (g = sign · history), on
/// the steps that can carry the peak under some set of flips.
struct SecantModel {
    /// g at the sweep's vertex, per kept step.
    g: Vec<f64>,
    /// `[flip][kept step]`: change of g by the flip.
    d: Vec<Vec<f64>>,
    /// +1: maximise max_t g; −1: minimise it.
    e: f64,
}

impl SecantModel {
    fn new(base: &[f64], flipped: &[Vec<f64>], sign: f64, e: f64) -> Self {
        let len = flipped.iter().map(|h| h.len()).fold(base.len(), usize::min);
        let reach = |t: usize| flipped.iter().map(|h| (h[t] - base[t]).abs()).sum::<f64>();
        // a step whose highest reach is below another step's lowest never carries the peak
        let floor = (0..len)
            .map(|t| sign * base[t] - reach(t))
            .fold(f64::NEG_INFINITY, f64::max);
        let steps: Vec<usize> = (0..len)
            .filter(|&t| sign * base[t] + reach(t) >= floor)
            .collect();
        SecantModel {
            g: steps.iter().map(|&t| sign * base[t]).collect(),
            d: flipped
                .iter()
                .map(|h| steps.iter().map(|&t| sign * (h[t] - base[t])).collect())
                .collect(),
            e,
        }
    }

    /// e · max_t of the model with the flips `set`.
    fn value(&self, set: &[bool]) -> f64 {
        self.e
            * self
                .history(set)
                .into_iter()
                .fold(f64::NEG_INFINITY, f64::max)
    }

    fn history(&self, set: &[bool]) -> Vec<f64> {
        let mut h = self.g.clone();
        for (d, _) in self.d.iter().zip(set).filter(|p| *p.1) {
            h.iter_mut().zip(d).for_each(|(v, dv)| *v += dv);
        }
        h
    }

    /// No flip, and the distinct patterns of the steps whose best (e = +1) or least (e = −1)
    /// value is highest: the flips that move each step in the direction wanted.
    fn starts(&self, max: usize) -> Vec<Vec<bool>> {
        let pattern =
            |t: usize| -> Vec<bool> { self.d.iter().map(|d| self.e * d[t] > 0.0).collect() };
        let reach = |t: usize| -> f64 {
            self.g[t] + self.e * self.d.iter().map(|d| (self.e * d[t]).max(0.0)).sum::<f64>()
        };
        let mut order: Vec<usize> = (0..self.g.len()).collect();
        order.sort_by(|&a, &b| reach(b).total_cmp(&reach(a)));
        let mut out = vec![vec![false; self.d.len()]];
        for t in order {
            if out.len() > max {
                break;
            }
            let p = pattern(t);
            if !out.contains(&p) {
                out.push(p);
            }
        }
        out
    }

    /// Best-improvement flip search on the model from `set`: (value, set) at its optimum.
    fn local_search(&self, mut set: Vec<bool>) -> (f64, Vec<bool>) {
        let mut h = self.history(&set);
        let peak = |h: &[f64]| self.e * h.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut value = peak(&h);
        for _ in 0..2 * self.d.len() {
            let trial = |i: usize| -> f64 {
                let s = if set[i] { -1.0 } else { 1.0 };
                let m = h
                    .iter()
                    .zip(&self.d[i])
                    .map(|(v, dv)| v + s * dv)
                    .fold(f64::NEG_INFINITY, f64::max);
                self.e * m
            };
            let best = (0..self.d.len())
                .map(|i| (i, trial(i)))
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let Some((i, v)) = best.filter(|b| b.1 > value + 1e-12 * value.abs()) else {
                break;
            };
            let s = if set[i] { -1.0 } else { 1.0 };
            h.iter_mut()
                .zip(&self.d[i])
                .for_each(|(x, dv)| *x += s * dv);
            set[i] = !set[i];
            value = v;
        }
        (value, set)
    }
}

/// Checks monotonicity of every peak along each active parameter through its optimum on
/// the grid, and runs a compass search from optima that are not at a vertex. Returns true
/// when every peak optimum is a vertex and monotone along every coordinate line.
fn interior_search(
    u: &mut Union,
    active: &[usize],
    opts: &RefineOptions,
) -> Result<bool, IntervalError> {
    let mut monotone = true;
    let budget = u.solves + opts.max_solves / 4;
    for k in 0..u.peak.len() {
        for dir in [-1.0, 1.0] {
            let start = u.peak[k].lambda(dir).to_vec();
            let at_vertex = active.iter().all(|&i| start[i].abs() == 1.0);
            let line_ok = at_vertex && monotone_lines(u, k, &start, active)?;
            if line_ok {
                continue;
            }
            monotone = false;
            if u.solves < budget {
                compass(u, k, dir, start, active, 16)?;
            }
        }
    }
    Ok(monotone)
}

/// Along each coordinate through the vertex `l`, the peak at λ_i = −1, 0, 1 is monotone.
fn monotone_lines(
    u: &mut Union,
    k: usize,
    l: &[f64],
    active: &[usize],
) -> Result<bool, IntervalError> {
    let s = u.signs[k];
    for &i in active {
        let mut vals = [0.0; 3];
        for (j, v) in [-1.0, 0.0, 1.0].iter().enumerate() {
            let mut p = l.to_vec();
            p[i] = *v;
            vals[j] = u.peak_at(k, &p)?;
        }
        let _ = s;
        let up = vals[0] <= vals[1] && vals[1] <= vals[2];
        let down = vals[0] >= vals[1] && vals[1] >= vals[2];
        if !(up || down) {
            return Ok(false);
        }
    }
    Ok(true)
}

/// Compass search for the extreme of peak k in direction `dir` (−1 lower, +1 upper) inside
/// the box, from `start`, steps 0.5 → 0.0625, within `budget` solves.
fn compass(
    u: &mut Union,
    k: usize,
    dir: f64,
    start: Vec<f64>,
    active: &[usize],
    budget: usize,
) -> Result<(), IntervalError> {
    let mut best = start;
    let mut best_val = dir * u.peak_at(k, &best)?;
    let mut step = 0.5;
    let mut used = 1;
    while step >= 0.0625 && used < budget {
        let mut improved = false;
        for &i in active {
            for sgn in [-1.0, 1.0] {
                let mut p = best.clone();
                p[i] = (p[i] + sgn * step).clamp(-1.0, 1.0);
                if p[i] == best[i] || used >= budget {
                    continue;
                }
                let v = dir * u.peak_at(k, &p)?;
                used += 1;
                if v > best_val {
                    best_val = v;
                    best = p;
                    improved = true;
                }
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    Ok(())
}

/// Relative gap of every response's peak between the outer and the inner bound.
fn gaps(outer: &BoundsSet, u: &Union) -> Vec<f64> {
    outer
        .peak
        .iter()
        .zip(&u.peak)
        .map(|(o, i)| {
            let scale = o.midpoint.abs().max(1e-300);
            ((o.upper - i.upper).max(i.lower - o.lower)).max(0.0) / scale
        })
        .collect()
}

/// The parameter to split next for response k: the largest contribution at its peak step,
/// divided by how often it has been split already.
fn next_split(
    iam: &IamResult,
    k: usize,
    active: &[usize],
    split: &[(usize, usize)],
) -> Option<usize> {
    let x = expansion(iam, k);
    let t = x
        .midpoint
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .map(|(t, _)| t)?;
    contributions(&x, t)
        .into_iter()
        .filter(|(i, c)| active.contains(i) && *c > 0.0)
        .map(|(i, c)| {
            let l = split.iter().find(|s| s.0 == i).map(|s| s.1).unwrap_or(1);
            (i, c / l as f64)
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// Where a full solution lies outside the expansion's outer bound, the expansion fails:
/// say so and widen the outer bound to contain it.
fn expansion_failures(an: &Analysis, outer: &mut BoundsSet, u: &Union, notes: &mut Vec<String>) {
    for k in 0..outer.peak.len() {
        let (o, i) = (&mut outer.peak[k], &u.peak[k]);
        let scale = o.midpoint.abs().max(1e-300);
        let beyond = (o.lower - i.lower).max(i.upper - o.upper);
        if beyond > 1e-6 * scale {
            notes.push(format!(
                "response {}: a full solve reaches {:.2} % of the peak beyond the expansion's outer bound (the first-order expansion fails here; the outer bound is widened to contain it)",
                k + 1,
                100.0 * beyond / scale
            ));
        }
        o.lower = o.lower.min(i.lower);
        o.upper = o.upper.max(i.upper);
        for t in 0..outer.lower[k].len().min(u.lower[k].len()) {
            outer.lower[k][t] = outer.lower[k][t].min(u.lower[k][t]);
            outer.upper[k][t] = outer.upper[k][t].max(u.upper[k][t]);
        }
    }
    let _ = an;
}

/// `name:L, …` of a split, or "the whole box".
pub fn describe_split(an: &Analysis, split: &[(usize, usize)]) -> String {
    if split.is_empty() {
        return "the whole box".into();
    }
    split
        .iter()
        .map(|(i, l)| format!("{}:{l}", an.model.params[*i].name))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deceptive response over the vertices of 12 parameters, with two steps: step 0 is
    /// 10 + Σλ (largest, 22, at the all-upper vertex) and step 1 is 16 − Σ_{i<8} λ_i (its
    /// largest, 24, where the first 8 parameters are at their lower bound). From the
    /// all-upper vertex every single flip lowers the peak (step 0 drops by 2, step 1 rises to
    /// only 10), and so does every set of fewer than 8 flips of the first 8: a single-flip
    /// ascent stops at 22, 2 below the global optimum of the peak, 24.
    fn deceptive(l: &[f64]) -> Result<Vec<Vec<f64>>, IntervalError> {
        let y0 = 10.0 + l.iter().sum::<f64>();
        let y1 = 16.0 - l[..8].iter().sum::<f64>();
        Ok(vec![vec![y0, y1]])
    }

    fn union<'a>(solve: &'a Solve<'a>) -> Union<'a> {
        let mid = solve(&[0.0; 12]).unwrap();
        Union::new(solve, &mid, 12, vec![1.0])
    }

    #[test]
    fn a_single_flip_ascent_stops_at_the_deceptive_local_optimum() {
        let top = vec![1.0; 12];
        let peak = |l: &[f64]| signed_peak(&deceptive(l).unwrap()[0], 1.0);
        assert_eq!(peak(&top), 22.0);
        for i in 0..12 {
            assert!(peak(&flipped(&top, &[i])) < 22.0, "flip {i} improves");
        }
        let g: Vec<usize> = (0..8).collect();
        assert_eq!(peak(&flipped(&top, &g)), 24.0);
    }

    #[test]
    fn the_secant_move_reaches_the_optimum_that_single_flips_miss() {
        let active: Vec<usize> = (0..12).collect();
        let mut u = union(&deceptive);
        let converged = flip_ascent(&mut u, 0, 1.0, &active, 200, vec![1.0; 12]).unwrap();
        assert!(converged);
        assert_eq!(u.peak[0].upper, 24.0);
        let at = u.peak[0].lambda_upper.clone();
        assert!(at[..8].iter().all(|v| *v == -1.0), "{at:?}");
        // one sweep of 12 flips at the start, the secant vertex, and the sweep confirming it
        assert!(
            u.solves <= 2 * (12 + 1 + SECANT_MOVES) + 1,
            "{} solves",
            u.solves
        );
    }

    #[test]
    fn the_secant_model_is_exact_on_a_linear_response_and_finds_its_best_set() {
        // base and single-flip histories of the deceptive response at the all-upper vertex
        let top = vec![1.0; 12];
        let h = |l: &[f64]| deceptive(l).unwrap().swap_remove(0);
        let flips: Vec<Vec<f64>> = (0..12).map(|i| h(&flipped(&top, &[i]))).collect();
        let sets = secant_moves(&h(&top), &flips, 1.0, 1.0, 3);
        assert_eq!(sets[0], (0..8).collect::<Vec<usize>>());
        // the lowest peak: minimise max(y0, y1) — the model balances the two steps
        let low = secant_moves(&h(&top), &flips, 1.0, -1.0, 3);
        let m = SecantModel::new(&h(&top), &flips, 1.0, -1.0);
        let mut best = vec![false; 12];
        low[0].iter().for_each(|&i| best[i] = true);
        let exact = -signed_peak(&h(&flipped(&top, &low[0])), 1.0);
        assert!((m.value(&best) - exact).abs() < 1e-12);
        // the true minimum over all 4096 vertices
        let min = (0..1usize << 12)
            .map(|mask| {
                let l: Vec<f64> = (0..12)
                    .map(|b| if mask >> b & 1 == 1 { 1.0 } else { -1.0 })
                    .collect();
                signed_peak(&h(&l), 1.0)
            })
            .fold(f64::INFINITY, f64::min);
        assert_eq!(-exact, min);
    }
}
