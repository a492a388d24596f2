//! Alignment of measured histories with a prediction, and the fit of the interval
//! parameters to them (falsification and calibration).
//!
//! Measured channels arrive as plain arrays (seconds since the record's start, SI values, the
//! noise and the model uncertainty of each channel). The model's side is a predicted history
//! `r_k(t)` per channel on the solver's time grid, with `t_e` the prediction time at which the
//! front axle reaches the bridge. The record time τ maps to prediction time by
//!
//! ```text
//! t = t_e + c·(τ − T0)          T0: entry time in the record, c: true / nominal speed
//! y_k(τ) ≈ o_k + d_k·u(τ) + g·r_k(t)      per-channel zero offset o_k and drift d_k
//! ```
//!
//! - [`align`] finds (T0, c) from all channels at once by variable projection: for each
//!   trial (T0, c) the offsets, drifts and one common gain g are solved by linear least
//!   squares; a coarse grid over the record and c ∈ [0.9, 1.1] is followed by Gauss–Newton,
//!   whose covariance (inflated for the residuals' serial correlation) is the alignment's
//!   uncertainty. An alignment whose best gain explains too little of the signal, or that a
//!   distinct second alignment explains almost as well, is reported as not identifiable.
//! - [`fit`] fits the interval parameters λ (plus T0 and c; offsets and drifts eliminated)
//!   with g = 1, by Levenberg–Marquardt on the Eq. 9 sensitivities, re-solving the full model
//!   at every iterate: constrained to the box (λ ∈ [−1, 1], the falsification question: can
//!   any parameter set inside the intervals explain the run?) or free within physical limits
//!   (0.2–5 × the midpoint: what the bridge is). Several runs can be fitted together with the
//!   bridge parameters shared and the vehicle parameters and timing per run.
//!
//! Channels are weighted by 1/u_k², u_k² = σ_k² + (model error · |predicted peak|)², so a
//! deflection and a strain count alike. This module knows analyses, scenarios and arrays; it
//! knows nothing of files, sensors' names or the store.

use crate::interval::{full_sensitivities, Analysis, IamResult, IntervalError, Scenario};
use nalgebra::{DMatrix, DVector};

/// One measured channel of a run: valid samples only.
#[derive(Clone, Debug)]
pub struct Channel {
    /// Seconds since the record's start.
    pub t: Vec<f64>,
    /// SI values.
    pub y: Vec<f64>,
    /// Noise standard deviation (SI).
    pub sigma: f64,
    /// Model uncertainty (SI): the declared model error times the predicted peak.
    pub model_error: f64,
}

impl Channel {
    /// The samples whose time satisfies `keep`, with the same noise and model error.
    pub fn samples_where(&self, keep: impl Fn(f64) -> bool) -> Channel {
        let (t, y) = self
            .t
            .iter()
            .zip(&self.y)
            .filter(|(t, _)| keep(**t))
            .map(|(t, y)| (*t, *y))
            .unzip();
        Channel {
            t,
            y,
            sigma: self.sigma,
            model_error: self.model_error,
        }
    }

    fn weight(&self) -> f64 {
        let u2 = self.sigma * self.sigma + self.model_error * self.model_error;
        if u2 > 0.0 {
            1.0 / u2
        } else {
            0.0
        }
    }
}

/// A prediction on the solver's grid: `[channel][step]`, step dt, entry at `t_e`.
#[derive(Clone, Copy, Debug)]
pub struct Predicted<'a> {
    pub history: &'a [Vec<f64>],
    pub dt: f64,
    pub t_e: f64,
}

impl Predicted<'_> {
    /// Value of channel k at prediction time t (zero outside the solved crossing).
    pub fn value(&self, k: usize, t: f64) -> f64 {
        let h = &self.history[k];
        let u = t / self.dt;
        if !(0.0..=(h.len().saturating_sub(1)) as f64).contains(&u) {
            return 0.0;
        }
        let i = (u.floor() as usize).min(h.len().saturating_sub(2));
        let f = u - i as f64;
        h[i] + f * (h[(i + 1).min(h.len() - 1)] - h[i])
    }

    /// dr_k/dt at prediction time t (central difference over one step).
    pub fn slope(&self, k: usize, t: f64) -> f64 {
        (self.value(k, t + self.dt) - self.value(k, t - self.dt)) / (2.0 * self.dt)
    }

    /// True when prediction time t lies inside the solved crossing (one step of margin).
    pub fn covers(&self, t: f64) -> bool {
        t >= self.dt
            && t <= (self.history.first().map(|h| h.len()).unwrap_or(0) as f64 - 2.0) * self.dt
    }

    /// Prediction time of record time τ.
    pub fn time(&self, tau: f64, t0: f64, c: f64) -> f64 {
        self.t_e + c * (tau - t0)
    }
}

/// Result of [`align`].
#[derive(Clone, Debug, serde::Serialize)]
pub struct Alignment {
    /// Entry time (s since the record's start).
    pub t0: f64,
    /// Speed correction: true / nominal speed.
    pub c: f64,
    /// Common gain of the prediction (1 when the model's amplitude is right).
    pub gain: f64,
    pub sigma_t0: f64,
    pub sigma_c: f64,
    /// Fraction of the measured variance (offsets and drifts removed) that the aligned
    /// prediction explains.
    pub explained: f64,
    /// The best distinct other alignment (T0, explained fraction), if any.
    pub second: Option<(f64, f64)>,
    /// Why the alignment cannot be trusted (empty when it can).
    pub problem: String,
}

/// Per-channel sums that the projection onto the complement of [1, u] needs.
struct Proj {
    n: f64,
    u_mean: f64,
    suu: f64,
    sy: f64,
    suy: f64,
    syy: f64,
}

impl Proj {
    fn new(ch: &Channel) -> Proj {
        let n = ch.t.len() as f64;
        let u_mean = ch.t.iter().sum::<f64>() / n.max(1.0);
        let suu = ch.t.iter().map(|t| (t - u_mean).powi(2)).sum::<f64>();
        let sy = ch.y.iter().sum::<f64>();
        let suy =
            ch.t.iter()
                .zip(&ch.y)
                .map(|(t, y)| (t - u_mean) * y)
                .sum::<f64>();
        let syy = ch.y.iter().map(|y| y * y).sum::<f64>();
        Proj {
            n,
            u_mean,
            suu,
            sy,
            suy,
            syy,
        }
    }

    /// ⟨Pa, Pb⟩ from the raw sums.
    fn inner(&self, sa: f64, sua: f64, sb: f64, sub: f64, sab: f64) -> f64 {
        let mut v = sab - sa * sb / self.n.max(1.0);
        if self.suu > 0.0 {
            v -= sua * sub / self.suu;
        }
        v
    }

    fn yy(&self) -> f64 {
        self.inner(self.sy, self.suy, self.sy, self.suy, self.syy)
    }
}

/// Sums of the projection problem at one (T0, c), decimated by `step`.
fn vp_terms(
    pred: &Predicted,
    chans: &[Channel],
    projs: &[Proj],
    t0: f64,
    c: f64,
    step: usize,
) -> (f64, f64, f64) {
    // returns (Σ w⟨Py,Pp⟩, Σ w⟨Pp,Pp⟩, Σ w⟨Py,Py⟩)
    let (mut yp, mut pp, mut yy) = (0.0, 0.0, 0.0);
    for (k, ch) in chans.iter().enumerate() {
        let w = ch.weight();
        let pj = &projs[k];
        let (mut sp, mut sup, mut spp, mut syp, mut sy, mut suy, mut syy, mut n) =
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let mut i = 0;
        while i < ch.t.len() {
            let tau = ch.t[i];
            let u = tau - pj.u_mean;
            let p = pred.value(k, pred.time(tau, t0, c));
            let y = ch.y[i];
            sp += p;
            sup += u * p;
            spp += p * p;
            syp += y * p;
            sy += y;
            suy += u * y;
            syy += y * y;
            n += 1.0;
            i += step;
        }
        let sub = Proj {
            n,
            u_mean: pj.u_mean,
            suu: pj.suu * n / pj.n.max(1.0),
            sy,
            suy,
            syy,
        };
        yp += w * sub.inner(sy, suy, sp, sup, syp);
        pp += w * sub.inner(sp, sup, sp, sup, spp);
        yy += w * sub.yy();
    }
    (yp, pp, yy)
}

/// Explained fraction of the variance at (T0, c) with the optimal gain (≥ 0).
fn explained_at(
    pred: &Predicted,
    chans: &[Channel],
    projs: &[Proj],
    t0: f64,
    c: f64,
    step: usize,
) -> (f64, f64) {
    let (yp, pp, yy) = vp_terms(pred, chans, projs, t0, c, step);
    if pp <= 0.0 || yy <= 0.0 || yp <= 0.0 {
        return (0.0, 0.0);
    }
    let g = yp / pp;
    ((g * yp / yy).clamp(0.0, 1.0), g)
}

/// What [`align`] needs to know about the crossing.
#[derive(Clone, Debug)]
pub struct AlignSetup {
    /// Record span (s since start): first and last sample of any channel.
    pub record: (f64, f64),
    /// Nominal speed (m/s).
    pub speed: f64,
    /// Seconds from entry until the prediction's response ends (at the nominal speed).
    pub crossing_s: f64,
    /// Seconds from the start of the solved crossing to the entry.
    pub lead_s: f64,
    /// Vehicle length (m): alignments closer than this are not distinct.
    pub vehicle_length: f64,
    /// Range of the speed correction searched.
    pub c_range: (f64, f64),
    /// Minimum explained fraction for an identifiable alignment.
    pub min_explained: f64,
}

/// Joint estimate of the entry time and the speed correction from all channels.
pub fn align(pred: &Predicted, chans: &[Channel], setup: &AlignSetup) -> Alignment {
    let projs: Vec<Proj> = chans.iter().map(Proj::new).collect();
    let total: usize = chans.iter().map(|c| c.t.len()).sum();
    let decim = (total / 4000).max(1);
    let (r0, r1) = setup.record;
    // T0 such that at least part of the response lies in the record.
    let lo = r0 - 0.5 * setup.crossing_s;
    let hi = r1 - 0.2 * setup.crossing_s;
    let step_t = (0.25 / setup.speed).clamp(0.005, 0.25);
    let cs: Vec<f64> = {
        let n = ((setup.c_range.1 - setup.c_range.0) / 0.02)
            .round()
            .max(0.0) as usize;
        (0..=n).map(|i| setup.c_range.0 + 0.02 * i as f64).collect()
    };
    let mut profile: Vec<(f64, f64, f64)> = Vec::new(); // (t0, best c, explained)
    let mut t0 = lo;
    while t0 <= hi {
        let best = cs
            .iter()
            .map(|&c| (c, explained_at(pred, chans, &projs, t0, c, decim).0))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((1.0, 0.0));
        profile.push((t0, best.0, best.1));
        t0 += step_t;
    }
    let Some(&(bt, bc, be)) = profile.iter().max_by(|a, b| a.2.total_cmp(&b.2)) else {
        return not_identifiable("the record is empty");
    };
    let sep = (setup.vehicle_length / setup.speed).max(4.0 * step_t) + 0.5;
    let second = profile
        .iter()
        .filter(|p| (p.0 - bt).abs() > sep)
        .max_by(|a, b| a.2.total_cmp(&b.2))
        .map(|p| (p.0, p.2));
    let mut a = gauss_newton_alignment(pred, chans, &projs, bt, bc, setup);
    a.second = second;
    if a.explained < be {
        a.t0 = bt;
        a.c = bc;
        a.explained = be;
    }
    a.problem = alignment_problem(&a, setup);
    a
}

fn not_identifiable(why: &str) -> Alignment {
    Alignment {
        t0: f64::NAN,
        c: 1.0,
        gain: 0.0,
        sigma_t0: f64::INFINITY,
        sigma_c: f64::INFINITY,
        explained: 0.0,
        second: None,
        problem: why.into(),
    }
}

fn alignment_problem(a: &Alignment, setup: &AlignSetup) -> String {
    if !(a.t0.is_finite() && a.gain > 0.0) {
        return "no alignment of the prediction matches the measurement with a positive gain"
            .into();
    }
    if a.explained < setup.min_explained {
        return format!(
            "the aligned prediction explains only {:.0} % of the measured signal (at least {:.0} % needed): no signal, or not this crossing",
            100.0 * a.explained,
            100.0 * setup.min_explained
        );
    }
    if let Some((t, e)) = a.second {
        let left_best = 1.0 - a.explained;
        let left_second = 1.0 - e;
        if left_second < 1.5 * left_best && left_second - left_best < 0.05 {
            return format!(
                "two alignments explain the record almost equally well (entry at {:.2} s: {:.1} %, at {t:.2} s: {:.1} %)",
                a.t0,
                100.0 * a.explained,
                100.0 * e
            );
        }
    }
    if a.t0 < setup.record.0 {
        return format!(
            "the record starts {:.2} s after the truck reached the bridge: no pre-crossing data",
            setup.record.0 - a.t0
        );
    }
    if a.t0 + setup.crossing_s / a.c > setup.record.1 {
        return format!(
            "the record ends {:.2} s before the crossing does",
            a.t0 + setup.crossing_s / a.c - setup.record.1
        );
    }
    String::new()
}

/// Gauss–Newton on (T0, c, g) with offsets and drifts projected out, from the grid's best.
fn gauss_newton_alignment(
    pred: &Predicted,
    chans: &[Channel],
    projs: &[Proj],
    t0: f64,
    c: f64,
    setup: &AlignSetup,
) -> Alignment {
    let (mut t0, mut c) = (t0, c);
    let mut g = explained_at(pred, chans, projs, t0, c, 1).1.max(1e-12);
    let mut cov = DMatrix::<f64>::identity(3, 3) * f64::INFINITY;
    for _ in 0..20 {
        let (jtj, jtr, ssr, nobs, rho) = alignment_normal_equations(pred, chans, projs, t0, c, g);
        let Some(inv) = jtj.clone().try_inverse() else {
            break;
        };
        let d = &inv * &jtr;
        let dof = (nobs - 3.0 - 2.0 * chans.len() as f64).max(1.0);
        let inflation = ((1.0 + rho) / (1.0 - rho).max(1e-3)).max(1.0);
        cov = inv * (ssr / dof * inflation);
        let (nt, nc, ng) = (
            t0 + d[0],
            (c + d[1]).clamp(setup.c_range.0, setup.c_range.1),
            g + d[2],
        );
        let done = d[0].abs() < 1e-6 && d[1].abs() < 1e-7;
        t0 = nt;
        c = nc;
        g = ng;
        if done {
            break;
        }
    }
    let (explained, gain) = explained_at(pred, chans, projs, t0, c, 1);
    Alignment {
        t0,
        c,
        gain,
        sigma_t0: cov[(0, 0)].max(0.0).sqrt(),
        sigma_c: cov[(1, 1)].max(0.0).sqrt(),
        explained,
        second: None,
        problem: String::new(),
    }
    .with_gain_fallback(g)
}

impl Alignment {
    fn with_gain_fallback(mut self, g: f64) -> Alignment {
        if !self.gain.is_finite() || self.gain == 0.0 {
            self.gain = g;
        }
        self
    }
}

/// Normal equations of the alignment problem in (T0, c, g), each channel's columns projected
/// on the complement of its offset and drift. Returns (JᵀJ, Jᵀr, SSR, samples, lag-1
/// autocorrelation of the residuals).
fn alignment_normal_equations(
    pred: &Predicted,
    chans: &[Channel],
    projs: &[Proj],
    t0: f64,
    c: f64,
    g: f64,
) -> (DMatrix<f64>, DVector<f64>, f64, f64, f64) {
    let mut jtj = DMatrix::<f64>::zeros(3, 3);
    let mut jtr = DVector::<f64>::zeros(3);
    let (mut ssr, mut nobs, mut r01, mut r00) = (0.0, 0.0, 0.0, 0.0);
    for (k, ch) in chans.iter().enumerate() {
        let w = ch.weight();
        let pj = &projs[k];
        let n = ch.t.len();
        // columns: residual r = y − g p, J = ∂(g p)/∂θ
        let mut cols: [Vec<f64>; 4] = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        for i in 0..n {
            let tau = ch.t[i];
            let t = pred.time(tau, t0, c);
            let p = pred.value(k, t);
            let dp = pred.slope(k, t);
            cols[0][i] = ch.y[i] - g * p;
            cols[1][i] = -g * c * dp;
            cols[2][i] = g * (tau - t0) * dp;
            cols[3][i] = p;
        }
        for col in cols.iter_mut() {
            project(col, &ch.t, pj);
        }
        for a in 0..3 {
            jtr[a] += w * dot(&cols[a + 1], &cols[0]);
            for b in 0..3 {
                jtj[(a, b)] += w * dot(&cols[a + 1], &cols[b + 1]);
            }
        }
        ssr += w * dot(&cols[0], &cols[0]);
        nobs += n as f64;
        for i in 1..n {
            r01 += cols[0][i] * cols[0][i - 1];
        }
        r00 += dot(&cols[0], &cols[0]);
    }
    let rho = if r00 > 0.0 {
        (r01 / r00).clamp(-0.99, 0.99)
    } else {
        0.0
    };
    (jtj, jtr, ssr, nobs, rho)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Removes the least-squares offset and drift (in t) from `v`.
fn project(v: &mut [f64], t: &[f64], pj: &Proj) {
    let n = v.len() as f64;
    if n == 0.0 {
        return;
    }
    let mean = v.iter().sum::<f64>() / n;
    let slope = if pj.suu > 0.0 {
        t.iter()
            .zip(v.iter())
            .map(|(t, x)| (t - pj.u_mean) * x)
            .sum::<f64>()
            / pj.suu
    } else {
        0.0
    };
    for (x, t) in v.iter_mut().zip(t) {
        *x -= mean + slope * (t - pj.u_mean);
    }
}

/// One run of a fit: its analysis and scenario, its channels and its starting alignment.
pub struct FitRun<'a> {
    pub analysis: &'a Analysis,
    pub scenario: Scenario,
    /// Prediction time at which the front axle reaches the bridge.
    pub t_e: f64,
    pub channels: Vec<Channel>,
    pub t0: f64,
    pub c: f64,
    /// How far the fit may move T0 (s) and c from these starting values: the alignment's
    /// uncertainty, so that the timing cannot absorb what the parameters must explain.
    pub t0_range: f64,
    pub c_range: f64,
}

/// Options of [`fit`].
#[derive(Clone, Debug)]
pub struct FitOptions {
    /// λ ∈ [−1, 1] (falsification) or 0.2–5 × the midpoint (calibration).
    pub in_box: bool,
    pub max_iterations: usize,
    /// Parameters shared by every run (the bridge's); the others are per run.
    pub shared: Vec<bool>,
    /// Parameters held fixed at `start`.
    pub fixed: Vec<bool>,
    /// Width (s) of the centred moving average that gives the quasi-static residual.
    pub smoothing_s: f64,
}

/// Per-channel misfit of the fitted model.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ChannelResidual {
    /// Largest |measured − fitted| over the channel's samples (SI).
    pub max_abs: f64,
    /// Largest |residual| after a centred moving average over the smoothing width: the
    /// misfit of the quasi-static part (stiffness), free of the dynamics at the vehicle's
    /// and the bridge's frequencies.
    pub max_abs_quasi_static: f64,
    /// Peak of the fitted model's quasi-static part over its raw peak (≤ 1): what the
    /// smoothing leaves of a response, and so of a model error stated against the peak.
    pub quasi_static_scale: f64,
    /// Samples per smoothing window (the noise in the quasi-static residual is σ/√this).
    pub window_samples: f64,
    pub rms: f64,
    /// Fitted zero offset and drift (SI and SI/s), at the record's mean time.
    pub offset: f64,
    pub drift: f64,
}

/// Result of [`fit`], per run.
#[derive(Clone, Debug)]
pub struct RunFit {
    pub lambda: Vec<f64>,
    /// Standard errors of λ (NaN where not identifiable).
    pub se_lambda: Vec<f64>,
    pub t0: f64,
    pub c: f64,
    /// Standard errors of T0 (s) and c (NaN when not determined).
    pub se_t0: f64,
    pub se_c: f64,
    pub residuals: Vec<ChannelResidual>,
    /// The fitted history (offset and drift included) at `times` (the samples of each
    /// channel that the solved crossing covers).
    pub fitted: Vec<Vec<f64>>,
    pub times: Vec<Vec<f64>>,
}

#[derive(Clone, Debug)]
pub struct FitResult {
    pub runs: Vec<RunFit>,
    pub cost: f64,
    pub iterations: usize,
    pub converged: bool,
    pub solves: usize,
    /// Parameters the data cannot pin down (standard error beyond the interval's radius).
    pub not_identifiable: Vec<usize>,
    /// What the data determine of the parameters, from the eigen-decomposition of their
    /// information matrix (the first run's parameters and the shared ones).
    pub identifiability: Identifiability,
}

/// A combination of parameters (λ units: interval half-widths) that the data determine no
/// better than the intervals do.
#[derive(Clone, Debug, serde::Serialize)]
pub struct WeakDirection {
    /// Standard error along the direction in half-widths; infinite when the sensitivities
    /// give no information along it at all (they are linearly dependent).
    pub se: f64,
    /// Unit vector over the parameters (index, weight), largest |weight| first; weights
    /// below 0.1 in magnitude are left out.
    pub weights: Vec<(usize, f64)>,
}

/// The rank of the parameters' information (entry time and speed marginalised): how many
/// independent combinations the data determine better than the intervals (a standard error
/// below one half-width), out of the parameters that were free in the fit.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Identifiability {
    pub rank: usize,
    pub free: usize,
    pub weak: Vec<WeakDirection>,
}

/// Eigen-decomposition of the parameters' information `fisher` (λ units, nuisances already
/// marginalised): the weak directions and every parameter's marginal variance (infinite
/// where a direction without information touches it).
fn weak_directions(fisher: &DMatrix<f64>) -> (Vec<f64>, Vec<(f64, Vec<f64>)>) {
    let n = fisher.nrows();
    if n == 0 {
        return (Vec::new(), Vec::new());
    }
    let eig = nalgebra::SymmetricEigen::new(fisher.clone());
    let top = eig.eigenvalues.iter().fold(0.0f64, |m, &e| m.max(e));
    let mut var = vec![0.0; n];
    let mut weak = Vec::new();
    for j in 0..n {
        let e = eig.eigenvalues[j];
        let v: Vec<f64> = eig.eigenvectors.column(j).iter().copied().collect();
        // Below 1e-10 of the largest, an eigenvalue is round-off of a dependent set.
        let se = if e > 1e-10 * top && e > 0.0 {
            1.0 / e.sqrt()
        } else {
            f64::INFINITY
        };
        for (vi, w) in var.iter_mut().zip(&v) {
            if w.abs() > 1e-6 {
                *vi += w * w * se * se;
            }
        }
        if se > 1.0 {
            weak.push((se, v));
        }
    }
    weak.sort_by(|a, b| b.0.total_cmp(&a.0));
    (var, weak)
}

/// The parameters' information with the other unknowns of the fit (entry times, speeds,
/// other runs' own parameters) marginalised: the Schur complement of `a`'s `keep` block,
/// divided by the residual variance.
fn marginal_information(a: &DMatrix<f64>, keep: &[usize], s2: f64) -> DMatrix<f64> {
    let m = a.nrows();
    let rest: Vec<usize> = (0..m).filter(|i| !keep.contains(i)).collect();
    let block =
        |r: &[usize], c: &[usize]| DMatrix::from_fn(r.len(), c.len(), |i, j| a[(r[i], c[j])]);
    let app = block(keep, keep);
    let mut info = app;
    if !rest.is_empty() {
        let apn = block(keep, &rest);
        let ann = block(&rest, &rest);
        if let Ok(inv) = ann.pseudo_inverse(1e-12) {
            info -= &apn * inv * apn.transpose();
        }
    }
    info / s2.max(1e-300)
}

/// Layout of the global unknowns: shared λ, then per run (own λ, T0, c).
struct Layout {
    np: usize,
    shared: Vec<bool>,
    nruns: usize,
}

impl Layout {
    fn per_run(&self) -> usize {
        self.shared.iter().filter(|s| !**s).count() + 2
    }
    fn n_shared(&self) -> usize {
        self.shared.iter().filter(|s| **s).count()
    }
    fn len(&self) -> usize {
        self.n_shared() + self.nruns * self.per_run()
    }
    /// Global index of parameter i of run r.
    fn param(&self, r: usize, i: usize) -> usize {
        if self.shared[i] {
            self.shared[..i].iter().filter(|s| **s).count()
        } else {
            self.n_shared() + r * self.per_run() + self.shared[..i].iter().filter(|s| !**s).count()
        }
    }
    fn t0(&self, r: usize) -> usize {
        self.n_shared() + r * self.per_run() + self.per_run() - 2
    }
    fn c(&self, r: usize) -> usize {
        self.t0(r) + 1
    }
    fn lambda(&self, x: &[f64], r: usize) -> Vec<f64> {
        (0..self.np).map(|i| x[self.param(r, i)]).collect()
    }
}

/// Residuals and Jacobian of one run at its λ, T0 and c (columns in the global layout).
struct RunSystem {
    jtj: DMatrix<f64>,
    jtr: DVector<f64>,
    cost: f64,
    nobs: f64,
    rho_num: f64,
    rho_den: f64,
}

fn run_system(
    run: &FitRun,
    res: &IamResult,
    lay: &Layout,
    r: usize,
    x: &[f64],
    with_jacobian: bool,
) -> RunSystem {
    let m = lay.len();
    let sens = if with_jacobian {
        full_sensitivities(res)
    } else {
        Vec::new()
    };
    let pred = Predicted {
        history: &res.midpoint,
        dt: run.scenario.dt,
        t_e: run.t_e,
    };
    let (t0, c) = (x[lay.t0(r)], x[lay.c(r)]);
    let mut out = RunSystem {
        jtj: DMatrix::zeros(m, m),
        jtr: DVector::zeros(m),
        cost: 0.0,
        nobs: 0.0,
        rho_num: 0.0,
        rho_den: 0.0,
    };
    let np = lay.np;
    for (k, full) in run.channels.iter().enumerate() {
        let ch = &covered(full, &pred, t0, c);
        let pj = Proj::new(ch);
        let n = ch.t.len();
        let mut resid = vec![0.0; n];
        let mut cols: Vec<(usize, Vec<f64>)> = Vec::new();
        if with_jacobian {
            for i in 0..np {
                cols.push((lay.param(r, i), vec![0.0; n]));
            }
            cols.push((lay.t0(r), vec![0.0; n]));
            cols.push((lay.c(r), vec![0.0; n]));
        }
        for s in 0..n {
            let tau = ch.t[s];
            let t = pred.time(tau, t0, c);
            if !pred.covers(t) {
                // outside the solved crossing the model says nothing: no residual, no slope
                continue;
            }
            resid[s] = ch.y[s] - pred.value(k, t);
            if with_jacobian {
                let u = t / run.scenario.dt;
                for i in 0..np {
                    cols[i].1[s] = interpolated(&sens[i][k], u) * res.radius[i];
                }
                let dp = pred.slope(k, t);
                cols[np].1[s] = -c * dp;
                cols[np + 1].1[s] = (tau - t0) * dp;
            }
        }
        project(&mut resid, &ch.t, &pj);
        for (_, col) in cols.iter_mut() {
            project(col, &ch.t, &pj);
        }
        out.add_channel(ch.weight(), &resid, &cols);
    }
    out
}

/// A sampled history at fractional index `u`, linearly interpolated; zero outside it.
fn interpolated(h: &[f64], u: f64) -> f64 {
    if u >= 0.0 && u <= (h.len() - 1) as f64 {
        let j = (u.floor() as usize).min(h.len().saturating_sub(2));
        let f = u - j as f64;
        h[j] + f * (h[(j + 1).min(h.len() - 1)] - h[j])
    } else {
        0.0
    }
}

impl RunSystem {
    /// Adds one channel's projected residuals and Jacobian columns (global index, values)
    /// with its weight: cost, lag-1 autocorrelation sums, JᵀJ and Jᵀr.
    fn add_channel(&mut self, w: f64, resid: &[f64], cols: &[(usize, Vec<f64>)]) {
        self.cost += w * dot(resid, resid);
        self.nobs += resid.len() as f64;
        for s in 1..resid.len() {
            self.rho_num += resid[s] * resid[s - 1];
        }
        self.rho_den += dot(resid, resid);
        for (a, (ga, ca)) in cols.iter().enumerate() {
            self.jtr[*ga] += w * dot(ca, resid);
            for (gb, cb) in cols.iter().skip(a) {
                let v = w * dot(ca, cb);
                self.jtj[(*ga, *gb)] += v;
                if gb != ga {
                    self.jtj[(*gb, *ga)] += v;
                }
            }
        }
    }
}

/// Bounds of every global unknown.
fn limits(runs: &[FitRun], lay: &Layout, opts: &FitOptions, start: &[f64]) -> Vec<(f64, f64)> {
    let mut lim = vec![(f64::NEG_INFINITY, f64::INFINITY); lay.len()];
    let model = &runs[0].analysis.model;
    for r in 0..runs.len() {
        for i in 0..lay.np {
            let p = &model.params[i];
            let g = lay.param(r, i);
            lim[g] = if opts.fixed[i] || p.radius == 0.0 {
                (start[g], start[g])
            } else if opts.in_box {
                (-1.0, 1.0)
            } else {
                let m = p.midpoint;
                let a = ((0.2 * m - m) / p.radius, (5.0 * m - m) / p.radius);
                (a.0.min(a.1), a.0.max(a.1))
            };
        }
        let (t0, c) = (lay.t0(r), lay.c(r));
        let run = &runs[r];
        lim[t0] = (run.t0 - run.t0_range, run.t0 + run.t0_range);
        lim[c] = (run.c - run.c_range, run.c + run.c_range);
    }
    lim
}

/// The model at each run's λ: a solve with sensitivities (for the Jacobian) or without.
fn solve_runs(
    runs: &[FitRun],
    lay: &Layout,
    x: &[f64],
    with_jacobian: bool,
) -> Result<Vec<IamResult>, IntervalError> {
    use rayon::prelude::*;
    runs.par_iter()
        .enumerate()
        .map(|(r, run)| {
            let an = run.analysis;
            let a = an.model.at_lambda(&lay.lambda(x, r));
            let rad: Vec<f64> = an.model.params.iter().map(|p| p.radius).collect();
            if with_jacobian {
                an.iam_at(&run.scenario, &a, &rad)
            } else {
                let h = an.solve_at(&run.scenario, &a)?;
                Ok(IamResult {
                    time: vec![],
                    front_axle_x: vec![],
                    midpoint: h,
                    sensitivity: vec![],
                    radius: rad,
                    ei_factor: vec![vec![]; an.locations.len()],
                    solves: 1,
                })
            }
        })
        .collect()
}

/// Levenberg–Marquardt fit of λ (and each run's T0, c) to the runs' channels, from `start`
/// (λ per run; T0 and c from each run).
pub fn fit(
    runs: &[FitRun],
    start: &[Vec<f64>],
    opts: &FitOptions,
) -> Result<FitResult, IntervalError> {
    let (x, lim, lay) = initial(runs, start, opts);
    fit_from(runs, x, lim, lay, opts)
}

/// The cost (weighted sum of squared residuals, offsets and drifts projected out) at λ per
/// run, with each run's own T0 and c: one solve per run.
pub fn cost_at(
    runs: &[FitRun],
    start: &[Vec<f64>],
    opts: &FitOptions,
) -> Result<f64, IntervalError> {
    let (x, _, lay) = initial(runs, start, opts);
    let res = solve_runs(runs, &lay, &x, false)?;
    Ok(assemble(runs, &res, &lay, &x, false).2)
}

fn initial(
    runs: &[FitRun],
    start: &[Vec<f64>],
    opts: &FitOptions,
) -> (Vec<f64>, Vec<(f64, f64)>, Layout) {
    let np = runs[0].analysis.model.params.len();
    let lay = Layout {
        np,
        shared: opts.shared.clone(),
        nruns: runs.len(),
    };
    let mut x = vec![0.0; lay.len()];
    for (r, run) in runs.iter().enumerate() {
        for i in 0..np {
            x[lay.param(r, i)] = start[r][i];
        }
        x[lay.t0(r)] = run.t0;
        x[lay.c(r)] = run.c;
    }
    let lim = limits(runs, &lay, opts, &x);
    for (v, l) in x.iter_mut().zip(&lim) {
        *v = v.clamp(l.0, l.1);
    }
    (x, lim, lay)
}

fn fit_from(
    runs: &[FitRun],
    x: Vec<f64>,
    lim: Vec<(f64, f64)>,
    lay: Layout,
    opts: &FitOptions,
) -> Result<FitResult, IntervalError> {
    let res = solve_runs(runs, &lay, &x, true)?;
    let solves = res.iter().map(|r| r.solves).sum::<usize>();
    let sys = assemble(runs, &res, &lay, &x, true);
    let mut lm = Levenberg {
        x,
        res,
        sys,
        mu: 1e-3,
        solves,
    };
    let mut iterations = 0;
    let mut converged = false;
    while iterations < opts.max_iterations {
        iterations += 1;
        match lm.iterate(runs, &lay, &lim) {
            Iteration::Go => {}
            Iteration::Stuck => break,
            Iteration::Converged => {
                converged = true;
                break;
            }
        }
    }
    Ok(finish(
        runs,
        &lm.res,
        &lay,
        &lm.x,
        &lm.sys,
        &lim,
        iterations,
        converged,
        lm.solves,
        opts.smoothing_s,
    ))
}

/// The state of the Levenberg–Marquardt iteration: the point, its solves and normal
/// equations, the damping and the solves spent.
struct Levenberg {
    x: Vec<f64>,
    res: Vec<IamResult>,
    sys: (DMatrix<f64>, DVector<f64>, f64, f64, f64),
    mu: f64,
    solves: usize,
}

/// What one iteration leaves: go on, no step possible, or a (constrained) minimum.
enum Iteration {
    Go,
    Stuck,
    Converged,
}

impl Levenberg {
    /// One damped step: tried with one solve, accepted (and the sensitivities solved) when
    /// it lowers the cost, else the damping raised.
    fn iterate(&mut self, runs: &[FitRun], lay: &Layout, lim: &[(f64, f64)]) -> Iteration {
        let Some(step) = damped_step(&self.sys.0, &self.sys.1, self.mu, &self.x, lim) else {
            return Iteration::Stuck;
        };
        let trial: Vec<f64> = self
            .x
            .iter()
            .zip(&step)
            .zip(lim)
            .map(|((v, d), l)| (v + d).clamp(l.0, l.1))
            .collect();
        // A trial costs one solve; the sensitivities only when it is accepted.
        // A model the solver refuses (e.g. a vehicle mode beyond the time step) is a
        // rejected step, not an error.
        let Ok(tres) = solve_runs(runs, lay, &trial, false) else {
            self.mu *= 8.0;
            return if self.mu > 1e8 {
                Iteration::Stuck
            } else {
                Iteration::Go
            };
        };
        self.solves += tres.len();
        let tcost = assemble(runs, &tres, lay, &trial, false).2;
        if tcost >= self.sys.2 {
            self.mu *= 8.0;
            // no step improves: a (constrained) minimum
            return if self.mu > 1e8 {
                Iteration::Converged
            } else {
                Iteration::Go
            };
        }
        let rel = (self.sys.2 - tcost) / self.sys.2.max(1e-300);
        let Ok(tres) = solve_runs(runs, lay, &trial, true) else {
            self.mu *= 8.0;
            return Iteration::Go;
        };
        self.solves += tres.iter().map(|r| r.solves).sum::<usize>();
        self.sys = assemble(runs, &tres, lay, &trial, true);
        self.x = trial;
        self.res = tres;
        self.mu = (self.mu / 3.0).max(1e-9);
        // A small gain from a heavily damped step is not a minimum: converged only when
        // the undamped (Gauss–Newton) step also promises almost nothing.
        // (0.1 % of the cost: far below what moves a verdict or a fitted ratio.)
        if rel < 1e-3
            && newton_decrement(&self.sys.0, &self.sys.1, &self.x, lim) < 1e-2 * self.sys.2
        {
            return Iteration::Converged;
        }
        if rel < 1e-3 {
            self.mu = (self.mu / 100.0).max(1e-9);
        }
        Iteration::Go
    }
}

/// Sums every run's normal equations: (JᵀWJ, JᵀWr, cost, samples, lag-1 correlation).
fn assemble(
    runs: &[FitRun],
    res: &[IamResult],
    lay: &Layout,
    x: &[f64],
    jac: bool,
) -> (DMatrix<f64>, DVector<f64>, f64, f64, f64) {
    let m = lay.len();
    let mut jtj = DMatrix::zeros(m, m);
    let mut jtr = DVector::zeros(m);
    let (mut cost, mut nobs, mut num, mut den) = (0.0, 0.0, 0.0, 0.0);
    for (r, run) in runs.iter().enumerate() {
        let s = run_system(run, &res[r], lay, r, x, jac);
        jtj += s.jtj;
        jtr += s.jtr;
        cost += s.cost;
        nobs += s.nobs;
        num += s.rho_num;
        den += s.rho_den;
    }
    let rho = if den > 0.0 {
        (num / den).clamp(-0.99, 0.99)
    } else {
        0.0
    };
    (jtj, jtr, cost, nobs, rho)
}

/// The cost reduction the undamped Gauss–Newton step predicts (δᵀJᵀr), bounds respected.
fn newton_decrement(jtj: &DMatrix<f64>, jtr: &DVector<f64>, x: &[f64], lim: &[(f64, f64)]) -> f64 {
    match damped_step(jtj, jtr, 1e-9, x, lim) {
        Some(d) => d
            .iter()
            .zip(jtr.iter())
            .map(|(a, b)| a * b)
            .sum::<f64>()
            .max(0.0),
        None => 0.0,
    }
}

/// The LM step (JᵀJ + μ·diag) δ = Jᵀr with unknowns at an active bound (step pointing out)
/// or fixed removed.
fn damped_step(
    jtj: &DMatrix<f64>,
    jtr: &DVector<f64>,
    mu: f64,
    x: &[f64],
    lim: &[(f64, f64)],
) -> Option<Vec<f64>> {
    let m = x.len();
    let mut free: Vec<usize> = (0..m)
        .filter(|&i| lim[i].0 < lim[i].1 && jtj[(i, i)] > 0.0)
        .collect();
    for _ in 0..3 {
        let n = free.len();
        if n == 0 {
            return None;
        }
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut b = DVector::<f64>::zeros(n);
        for (p, &i) in free.iter().enumerate() {
            b[p] = jtr[i];
            for (q, &j) in free.iter().enumerate() {
                a[(p, q)] = jtj[(i, j)];
            }
            a[(p, p)] += mu * jtj[(i, i)].max(1e-30);
        }
        let d = a.cholesky()?.solve(&b);
        let blocked: Vec<usize> = free
            .iter()
            .enumerate()
            .filter(|(p, &i)| {
                (x[i] <= lim[i].0 && d[*p] < 0.0) || (x[i] >= lim[i].1 && d[*p] > 0.0)
            })
            .map(|(_, &i)| i)
            .collect();
        if blocked.is_empty() {
            let mut step = vec![0.0; m];
            for (p, &i) in free.iter().enumerate() {
                step[i] = d[p];
            }
            return Some(step);
        }
        free.retain(|i| !blocked.contains(i));
    }
    None
}

/// Standard errors, residuals and fitted histories at the solution.
#[allow(clippy::too_many_arguments)]
fn finish(
    runs: &[FitRun],
    res: &[IamResult],
    lay: &Layout,
    x: &[f64],
    sys: &(DMatrix<f64>, DVector<f64>, f64, f64, f64),
    lim: &[(f64, f64)],
    iterations: usize,
    converged: bool,
    solves: usize,
    smoothing_s: f64,
) -> FitResult {
    let (jtj, _, cost, nobs, rho) = sys;
    let m = lay.len();
    let free: Vec<usize> = (0..m)
        .filter(|&i| lim[i].0 < lim[i].1 && jtj[(i, i)] > 0.0)
        .collect();
    let mut a = DMatrix::<f64>::zeros(free.len(), free.len());
    for (p, &i) in free.iter().enumerate() {
        for (q, &j) in free.iter().enumerate() {
            a[(p, q)] = jtj[(i, j)];
        }
    }
    let dof = (nobs - m as f64).max(1.0);
    let inflation = ((1.0 + rho) / (1.0 - rho).max(1e-3)).max(1.0);
    let s2 = cost / dof * inflation;
    let (var, identifiability) = variances(&a, &free, lay, lim, s2);
    let mut not_identifiable = Vec::new();
    for i in 0..lay.np {
        let g = lay.param(0, i);
        let free_i = lim[g].0 < lim[g].1;
        if free_i && !(var[g].is_finite() && var[g].sqrt() <= 1.0) && !not_identifiable.contains(&i)
        {
            not_identifiable.push(i);
        }
    }
    let runs_out = runs
        .iter()
        .enumerate()
        .map(|(r, run)| run_fit(run, &res[r], lay, r, x, &var, smoothing_s))
        .collect();
    FitResult {
        runs: runs_out,
        cost: *cost,
        iterations,
        converged,
        solves,
        not_identifiable,
        identifiability,
    }
}

/// The variance of every unknown (`s2` times the inverse information over the free ones) and
/// the parameters' identifiability: their variances come from the eigen-decomposition of
/// their marginal information, since a pseudo-inverse would give a dependent set a small,
/// finite variance.
fn variances(
    a: &DMatrix<f64>,
    free: &[usize],
    lay: &Layout,
    lim: &[(f64, f64)],
    s2: f64,
) -> (Vec<f64>, Identifiability) {
    let mut var = vec![f64::NAN; lay.len()];
    if let Some(inv) = a.clone().pseudo_inverse(1e-12).ok() {
        for (p, &i) in free.iter().enumerate() {
            var[i] = inv[(p, p)] * s2;
        }
    }
    let params: Vec<usize> = (0..lay.np)
        .filter(|&i| free.contains(&lay.param(0, i)))
        .collect();
    let keep: Vec<usize> = params
        .iter()
        .map(|&i| {
            free.iter()
                .position(|&g| g == lay.param(0, i))
                .expect("free")
        })
        .collect();
    let (pvar, weak) = weak_directions(&marginal_information(a, &keep, s2));
    for (p, &i) in params.iter().enumerate() {
        var[lay.param(0, i)] = pvar[p];
    }
    // Parameters free in the fit that no channel is sensitive to: no information at all.
    let inert: Vec<usize> = (0..lay.np)
        .filter(|&i| {
            let g = lay.param(0, i);
            lim[g].0 < lim[g].1 && !free.contains(&g)
        })
        .collect();
    (var, identifiability_of(&params, &inert, weak))
}

/// The rank of the parameters' information and its weak directions (inert parameters first,
/// each a direction of infinite standard error), weights below 0.1 left out.
fn identifiability_of(
    params: &[usize],
    inert: &[usize],
    weak: Vec<(f64, Vec<f64>)>,
) -> Identifiability {
    Identifiability {
        rank: params.len() - weak.len(),
        free: params.len() + inert.len(),
        weak: inert
            .iter()
            .map(|&i| WeakDirection {
                se: f64::INFINITY,
                weights: vec![(i, 1.0)],
            })
            .chain(weak.into_iter().map(|(se, v)| {
                let mut weights: Vec<(usize, f64)> = params
                    .iter()
                    .zip(&v)
                    .filter(|(_, w)| w.abs() >= 0.1)
                    .map(|(&i, &w)| (i, w))
                    .collect();
                weights.sort_by(|x, y| y.1.abs().total_cmp(&x.1.abs()));
                // A direction is a line: show its largest weight positive.
                if weights.first().is_some_and(|w| w.1 < 0.0) {
                    weights.iter_mut().for_each(|w| w.1 = -w.1);
                }
                WeakDirection { se, weights }
            }))
            .collect(),
    }
}

/// The samples of a channel that the prediction covers at (T0, c).
fn covered(ch: &Channel, pred: &Predicted, t0: f64, c: f64) -> Channel {
    ch.samples_where(|t| pred.covers(pred.time(t, t0, c)))
}

/// Largest |moving average of e over a centred window of `width` s|.
pub fn smoothed_max(t: &[f64], e: &[f64], width: f64) -> f64 {
    if t.is_empty() {
        return 0.0;
    }
    let (mut lo, mut hi, mut sum) = (0usize, 0usize, 0.0f64);
    let mut best = 0.0f64;
    for i in 0..t.len() {
        while hi < t.len() && t[hi] <= t[i] + 0.5 * width {
            sum += e[hi];
            hi += 1;
        }
        while t[lo] < t[i] - 0.5 * width {
            sum -= e[lo];
            lo += 1;
        }
        best = best.max((sum / (hi - lo).max(1) as f64).abs());
    }
    best
}

fn run_fit(
    run: &FitRun,
    res: &IamResult,
    lay: &Layout,
    r: usize,
    x: &[f64],
    var: &[f64],
    smoothing_s: f64,
) -> RunFit {
    let pred = Predicted {
        history: &res.midpoint,
        dt: run.scenario.dt,
        t_e: run.t_e,
    };
    let (t0, c) = (x[lay.t0(r)], x[lay.c(r)]);
    let mut residuals = Vec::new();
    let mut fitted = Vec::new();
    let mut times = Vec::new();
    for (k, full) in run.channels.iter().enumerate() {
        let ch = &covered(full, &pred, t0, c);
        times.push(ch.t.clone());
        let pj = Proj::new(ch);
        let p: Vec<f64> =
            ch.t.iter()
                .map(|&tau| pred.value(k, pred.time(tau, t0, c)))
                .collect();
        let mut e: Vec<f64> = ch.y.iter().zip(&p).map(|(y, p)| y - p).collect();
        let raw = e.clone();
        project(&mut e, &ch.t, &pj);
        // offset + drift = raw − projected residual (a line in t)
        let n = e.len().max(1) as f64;
        let line: Vec<f64> = raw.iter().zip(&e).map(|(a, b)| a - b).collect();
        let offset = line.iter().sum::<f64>() / n;
        let drift = if pj.suu > 0.0 {
            ch.t.iter()
                .zip(&line)
                .map(|(t, l)| (t - pj.u_mean) * l)
                .sum::<f64>()
                / pj.suu
        } else {
            0.0
        };
        residuals.push(ChannelResidual {
            max_abs: e.iter().fold(0.0f64, |a, v| a.max(v.abs())),
            max_abs_quasi_static: smoothed_max(&ch.t, &e, smoothing_s),
            quasi_static_scale: {
                let raw = p.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                if raw > 0.0 {
                    (smoothed_max(&ch.t, &p, smoothing_s) / raw).min(1.0)
                } else {
                    1.0
                }
            },
            window_samples: if ch.t.len() > 1 {
                (smoothing_s / ((ch.t[ch.t.len() - 1] - ch.t[0]) / (ch.t.len() - 1) as f64))
                    .max(1.0)
            } else {
                1.0
            },
            rms: (e.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
            offset,
            drift,
        });
        fitted.push(p.iter().zip(&line).map(|(p, l)| p + l).collect());
    }
    RunFit {
        lambda: lay.lambda(x, r),
        se_lambda: (0..lay.np)
            .map(|i| var[lay.param(r, i)].max(0.0).sqrt())
            .collect(),
        t0,
        c,
        se_t0: var[lay.t0(r)].max(0.0).sqrt(),
        se_c: var[lay.c(r)].max(0.0).sqrt(),
        residuals,
        fitted,
        times,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dependent_parameters_are_one_weak_direction_without_information() {
        // Two parameters with identical sensitivities (information 1e4 along their sum,
        // none along their difference) and a third one determined to 0.05 half-widths.
        let f = DMatrix::from_row_slice(3, 3, &[1e4, 1e4, 0.0, 1e4, 1e4, 0.0, 0.0, 0.0, 400.0]);
        let (var, weak) = weak_directions(&f);
        assert_eq!(weak.len(), 1);
        assert!(weak[0].0.is_infinite());
        let v = &weak[0].1;
        assert!((v[0].abs() - 0.5f64.sqrt()).abs() < 1e-9 && (v[0] + v[1]).abs() < 1e-9);
        assert!(v[2].abs() < 1e-9);
        assert!(var[0].is_infinite() && var[1].is_infinite());
        assert!((var[2] - 1.0 / 400.0).abs() < 1e-12);
    }

    #[test]
    fn weakly_determined_direction_has_its_standard_error() {
        // Information 200 along (1, 1)/√2 and 0.25 along (1, −1)/√2: a standard error of
        // 2 half-widths along the difference.
        let f = DMatrix::from_row_slice(2, 2, &[100.125, 99.875, 99.875, 100.125]);
        let (var, weak) = weak_directions(&f);
        assert_eq!(weak.len(), 1);
        assert!((weak[0].0 - 2.0).abs() < 1e-9, "{}", weak[0].0);
        assert!((weak[0].1[0] + weak[0].1[1]).abs() < 1e-9);
        // marginal variance: (2² + 1/200) / 2 per parameter
        assert!((var[0] - (4.0 + 0.005) / 2.0).abs() < 1e-9, "{}", var[0]);
    }

    #[test]
    fn nuisances_are_marginalised_by_the_schur_complement() {
        // [[a, b], [b, d]] keeping the first: a − b²/d, over s².
        let a = DMatrix::from_row_slice(2, 2, &[5.0, 2.0, 2.0, 4.0]);
        let info = marginal_information(&a, &[0], 2.0);
        assert!((info[(0, 0)] - (5.0 - 1.0) / 2.0).abs() < 1e-12);
    }
}
