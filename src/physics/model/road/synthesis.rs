//! Random profile synthesis by the spectral representation: the discrete spectrum of a
//! PSD over a band, and stationary Gaussian tracks from one inverse FFT per pair of tracks,
//! correlated across by the isotropic-surface [`coherence`]. An explicit seed gives
//! bit-identical output.
//!
//! It knows nothing of files; it builds [`RoadProfile`]s from [`RoughnessPsd`]s.

use super::*;

// ---------------------------------------------------------------------------------------
// Synthesis
// ---------------------------------------------------------------------------------------

/// The discrete spectrum [`synthesize`] uses: FFT bins k·dn, k = 1 … M/2 − 1, each
/// carrying amplitude A_k = sqrt(2 ∫_bin G dn), the PSD integrated exactly over the bin
/// [k − ½, k + ½]·dn ∩ band. So Σ A_k²/2 equals ∫ G dn over the represented band to
/// rounding, however coarse the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct SpectralGrid {
    /// FFT length M; the synthesized profile is one stretch of a signal with period M·dx.
    pub fft_len: usize,
    /// Sample spacing (m).
    pub dx: f64,
    /// Frequency spacing 1/(M·dx) (cycle/m).
    pub dn: f64,
    /// The band actually represented: n_max is clipped just below the Nyquist frequency
    /// 1/(2 dx) when the requested band reaches beyond it.
    pub band: Band,
    /// FFT bin index k of each line.
    pub bins: Vec<usize>,
    /// Line frequency k·dn (cycle/m).
    pub frequency: Vec<f64>,
    /// Line amplitude A_k (m).
    pub amplitude: Vec<f64>,
}

impl SpectralGrid {
    /// Σ A_k²/2 (m²), the variance of a synthesized track over a full period.
    pub fn variance(&self) -> f64 {
        self.amplitude.iter().map(|a| 0.5 * a * a).sum()
    }
}

/// The spectral lines used to synthesize `length` metres at spacing `dx`.
///
/// The FFT length M is the smallest power of two with M ≥ the number of samples,
/// dn = 1/(M·dx) ≤ band.n_min/4 (so the steep low-frequency end is resolved) and at least
/// 1024 lines in the band. Cost: O(M log M) per track.
pub fn spectral_grid(
    psd: &RoughnessPsd,
    band: Band,
    length: f64,
    dx: f64,
) -> Result<SpectralGrid, RoadError> {
    psd.validate()?;
    band.validate()?;
    check_positive("length", length)?;
    check_positive("dx", dx)?;
    let n_samples = sample_count(length, dx) as f64;
    let m_resolution = 4.0 / (band.n_min * dx);
    let m_lines = 1024.0 / ((band.n_max - band.n_min) * dx);
    let needed = n_samples.max(m_resolution).max(m_lines).max(16.0).ceil();
    if needed > MAX_FFT_LEN as f64 {
        return Err(RoadError::TooLarge {
            needed,
            length,
            dx,
            n_min: band.n_min,
            limit: MAX_FFT_LEN,
        });
    }
    let m = (needed as usize).next_power_of_two();
    let dn = 1.0 / (m as f64 * dx);
    let n_hi = band.n_max.min((m / 2) as f64 * dn - 0.5 * dn);
    if n_hi <= band.n_min {
        return Err(invalid(
            "band.n_min",
            "below the Nyquist frequency 1/(2 dx)",
            format!(
                "{} cycle/m (Nyquist {} cycle/m for dx {dx} m)",
                band.n_min,
                0.5 / dx
            ),
        ));
    }
    let k_first = ((band.n_min / dn + 0.5).floor() as usize).max(1);
    let k_last = ((n_hi / dn + 0.5).ceil() as usize).min(m / 2 - 1);
    let mut grid = SpectralGrid {
        fft_len: m,
        dx,
        dn,
        band: Band {
            n_min: band.n_min,
            n_max: n_hi,
        },
        bins: Vec::new(),
        frequency: Vec::new(),
        amplitude: Vec::new(),
    };
    for k in k_first..=k_last {
        let lo = ((k as f64 - 0.5) * dn).max(band.n_min);
        let hi = ((k as f64 + 0.5) * dn).min(n_hi);
        if hi > lo {
            let var = psd.integral(lo, hi);
            grid.bins.push(k);
            grid.frequency.push(k as f64 * dn);
            grid.amplitude.push((2.0 * var).sqrt());
        }
    }
    Ok(grid)
}

/// A random road profile: stationary Gaussian tracks at the given lateral offsets (m),
/// with one-sided PSD `psd` over `band`, covering [x0, x0 + length] at spacing dx.
///
/// Spectral representation r_i(x_j) = Re Σ_k C_ik e^{2πi n_k (x_j − x0)}, evaluated with
/// one inverse FFT per track (lines from [`spectral_grid`]). Per line k the coefficients
/// are C_ik = A_k Σ_m L_im(n_k) e^{iθ_mk}, with θ_mk independent U(0, 2π) and L the
/// Cholesky factor of the coherence matrix Γ_ij = γ(n_k, |y_i − y_j|) ([`coherence`]);
/// for two tracks L = [[1, 0], [γ, √(1−γ²)]], i.e. r_R = γ·r_L + √(1−γ²)·(independent).
/// Every track then has PSD G and every pair the cross-PSD γG. A semi-definite Γ (tracks
/// so close that γ ≈ 1) is handled by dropping zero pivots.
///
/// Phases of source m come from `ChaCha8Rng::seed_from_u64(seed)` on stream m, so the same
/// inputs and seed give bit-identical output (the FFT is rustfft's scalar planner, so no
/// CPU-feature dispatch changes the rounding), and adding tracks does not change the
/// first one (beyond rounding: tracks are computed two per complex FFT). Tracks are
/// returned in the order of `lateral_offsets`, named "y+0.900" etc.
///
/// Cost: O(M log M) per pair of tracks plus O(lines · tracks²) for the coherence; 200 m
/// at 0.01 m with two tracks takes about 2 ms in a release build.
pub fn synthesize(
    psd: &RoughnessPsd,
    band: Band,
    x0: f64,
    length: f64,
    dx: f64,
    lateral_offsets: &[f64],
    seed: u64,
) -> Result<RoadProfile, RoadError> {
    check_finite("x0", x0)?;
    check_offsets(lateral_offsets)?;
    let grid = spectral_grid(psd, band, length, dx)?;
    let n_samples = sample_count(length, dx);
    let phasors = source_phasors(lateral_offsets.len(), grid.bins.len(), seed);
    let buffers = coherent_spectra(&grid, lateral_offsets, &phasors);
    let elevations = inverse_transforms(buffers, lateral_offsets.len(), grid.fft_len, n_samples);
    let tracks = elevations
        .into_iter()
        .zip(lateral_offsets)
        .map(|(elevation, &y)| Track {
            name: format!("y{y:+.3}"),
            lateral_offset: y,
            elevation,
        })
        .collect();
    Ok(RoadProfile { x0, dx, tracks })
}

/// At least one lateral offset, all finite and distinct.
fn check_offsets(lateral_offsets: &[f64]) -> Result<(), RoadError> {
    if lateral_offsets.is_empty() {
        return Err(invalid("lateral_offsets", "at least one offset", "none"));
    }
    for (i, &y) in lateral_offsets.iter().enumerate() {
        check_finite(&format!("lateral_offsets[{i}]"), y)?;
        if let Some(j) = lateral_offsets[..i].iter().position(|&o| o == y) {
            return Err(RoadError::DuplicateOffset {
                first: j,
                second: i,
                offset: y,
            });
        }
    }
    Ok(())
}

/// Unit phasors e^{iθ} of each independent source, one ChaCha stream per source, so that
/// adding tracks does not change the phases of the first ones.
fn source_phasors(sources: usize, bins: usize, seed: u64) -> Vec<Vec<Complex64>> {
    (0..sources)
        .map(|m| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(m as u64);
            (0..bins)
                .map(|_| Complex64::from_polar(1.0, TAU * rng.random::<f64>()))
                .collect()
        })
        .collect()
}

/// The tracks' Hermitian spectra, correlated across tracks by the Cholesky factor of the
/// coherence matrix at each frequency. Tracks go two per complex FFT: with Hermitian spectra
/// D_a, D_b (each the one-sided C spread as C/2 at bin k and conj(C)/2 at M − k),
/// IFFT(D_a + i·D_b) has track a in its real part and track b in its imaginary part.
#[allow(clippy::needless_range_loop)] // one index runs over several parallel arrays
fn coherent_spectra(
    grid: &SpectralGrid,
    lateral_offsets: &[f64],
    phasors: &[Vec<Complex64>],
) -> Vec<Vec<Complex64>> {
    let nt = lateral_offsets.len();
    let m = grid.fft_len;
    let mut buffers = vec![vec![Complex64::new(0.0, 0.0); m]; nt.div_ceil(2)];
    let mut gamma = vec![0.0; nt * nt];
    let mut chol = vec![0.0; nt * nt];
    let i_unit = Complex64::new(0.0, 1.0);
    for b in 0..grid.bins.len() {
        let n = grid.frequency[b];
        for i in 0..nt {
            gamma[i * nt + i] = 1.0;
            for j in 0..i {
                let g = coherence(n, lateral_offsets[i] - lateral_offsets[j]);
                gamma[i * nt + j] = g;
                gamma[j * nt + i] = g;
            }
        }
        cholesky_semidefinite(&gamma, nt, &mut chol);
        let half_a = 0.5 * grid.amplitude[b];
        let k = grid.bins[b];
        for i in 0..nt {
            let mut c = Complex64::new(0.0, 0.0);
            for s in 0..=i {
                c += phasors[s][b] * chol[i * nt + s];
            }
            let c = c * half_a;
            let buf = &mut buffers[i / 2];
            if i % 2 == 0 {
                buf[k] += c;
                buf[m - k] += c.conj();
            } else {
                buf[k] += i_unit * c;
                buf[m - k] += i_unit * c.conj();
            }
        }
    }
    buffers
}

/// The elevations of the tracks: the first `n_samples` of each inverse FFT, real part then
/// imaginary part.
fn inverse_transforms(
    buffers: Vec<Vec<Complex64>>,
    tracks: usize,
    fft_len: usize,
    n_samples: usize,
) -> Vec<Vec<f64>> {
    let fft = plan_fft(fft_len, true);
    let mut scratch = vec![Complex64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut elevations: Vec<Vec<f64>> = Vec::with_capacity(tracks);
    for (p, mut buf) in buffers.into_iter().enumerate() {
        fft.process_with_scratch(&mut buf, &mut scratch);
        elevations.push(buf[..n_samples].iter().map(|c| c.re).collect());
        if 2 * p + 1 < tracks {
            elevations.push(buf[..n_samples].iter().map(|c| c.im).collect());
        }
    }
    elevations
}

thread_local! {
    /// Per-thread FFT planner, so repeated syntheses and PSD estimates reuse twiddle
    /// tables. Only power-of-two lengths are planned here, so the cache stays small. The
    /// scalar planner is used so that results do not depend on the CPU's SIMD features.
    static PLANNER: std::cell::RefCell<FftPlannerScalar<f64>> =
        std::cell::RefCell::new(FftPlannerScalar::new());
}

pub(super) fn plan_fft(len: usize, inverse: bool) -> std::sync::Arc<dyn rustfft::Fft<f64>> {
    PLANNER.with(|p| {
        let mut p = p.borrow_mut();
        if inverse {
            p.plan_fft_inverse(len)
        } else {
            p.plan_fft_forward(len)
        }
    })
}

/// Lower Cholesky factor of the symmetric positive semi-definite n×n matrix `a` (row-major)
/// into `l`; pivots below 1e-13 are treated as zero (their column is dropped).
fn cholesky_semidefinite(a: &[f64], n: usize, l: &mut [f64]) {
    l.iter_mut().for_each(|v| *v = 0.0);
    for j in 0..n {
        let d = a[j * n + j] - (0..j).map(|p| l[j * n + p] * l[j * n + p]).sum::<f64>();
        if d <= 1e-13 {
            continue;
        }
        let ljj = d.sqrt();
        l[j * n + j] = ljj;
        for i in j + 1..n {
            let s = a[i * n + j] - (0..j).map(|p| l[i * n + p] * l[j * n + p]).sum::<f64>();
            l[i * n + j] = s / ljj;
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop, clippy::too_many_arguments)]
mod tests {
    use super::*;
    #[allow(unused_imports)]
    use crate::model::road::test_support::*;

    // ---- Spectral grid and synthesis ------------------------------------------------

    #[test]
    fn spectral_grid_carries_the_band_variance() {
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::A };
        let grid = spectral_grid(&psd, Band::default(), 200.0, 0.05).unwrap();
        assert!(grid.fft_len.is_power_of_two());
        assert!(grid.dn <= 0.01 / 4.0);
        assert!(grid.frequency.len() >= 1024);
        let exact = 16e-6 * 0.01 * (100.0 - 0.25);
        assert!(rel(grid.variance(), exact) < 1e-9, "{}", grid.variance());
        assert!(rel(grid.variance(), psd.variance(grid.band)) < 1e-12);
        // A band above Nyquist is clipped: dx = 0.25 m represents n < 2 cycle/m.
        let coarse = spectral_grid(&psd, Band::default(), 200.0, 0.25).unwrap();
        assert!(coarse.band.n_max < 2.0 && coarse.band.n_max > 1.99);
        assert!(rel(coarse.variance(), psd.variance(coarse.band)) < 1e-12);
        // Lines sit at their FFT bins.
        for (k, n) in grid.bins.iter().zip(&grid.frequency) {
            assert_eq!(*n, *k as f64 * grid.dn);
        }
    }

    #[test]
    fn synthesized_variance_matches_psd_integral() {
        // The mean square over a 2 km window fluctuates by ~5 % per track (the n⁻² spectrum
        // puts half the variance below 0.02 cycle/m); 16 seeds × 2 tracks bring that to ~1 %.
        for (class, sigma_mm) in [(IsoClass::A, 3.99), (IsoClass::B, 7.99)] {
            let psd = RoughnessPsd::Iso8608 { class };
            let exact = psd.variance(Band::default()).sqrt();
            assert!((1e3 * exact - sigma_mm).abs() < 0.006);
            let seeds = 1u64..=16;
            let mut ms = 0.0;
            for seed in seeds.clone() {
                let p = synthesize(&psd, Band::default(), 0.0, 2000.0, 0.05, &[-0.9, 0.9], seed)
                    .unwrap();
                for t in &p.tracks {
                    ms += mean_square(&t.elevation);
                }
            }
            let sigma = (ms / (2 * seeds.count()) as f64).sqrt();
            assert!(
                rel(sigma, exact) < 0.02,
                "class {class}: σ = {} mm, expected {} mm",
                1e3 * sigma,
                1e3 * exact
            );
        }
    }

    #[test]
    fn synthesis_full_period_variance_is_exact() {
        // Over exactly one FFT period the mean square of a track is Σ A²/2 (Parseval),
        // whatever the phases: checks the FFT scaling and bin placement. Tracks 1 km apart
        // are independent (γ < 1e-20), so both have exact line amplitudes; they share one
        // complex FFT, so this also checks that they do not leak into each other.
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::C };
        let grid = spectral_grid(&psd, Band::default(), 100.0, 0.05).unwrap();
        let length = (grid.fft_len - 1) as f64 * 0.05;
        let p = synthesize(&psd, Band::default(), 0.0, length, 0.05, &[0.0, 1000.0], 9).unwrap();
        assert_eq!(p.n_samples(), grid.fft_len);
        for t in &p.tracks {
            let ms = mean_square(&t.elevation);
            assert!(
                rel(ms, grid.variance()) < 1e-9,
                "{ms} vs {}",
                grid.variance()
            );
        }
        let dot: f64 = p.tracks[0]
            .elevation
            .iter()
            .zip(&p.tracks[1].elevation)
            .map(|(a, b)| a * b)
            .sum();
        assert!(dot.abs() / (p.n_samples() as f64) < 0.2 * grid.variance());
    }

    #[test]
    fn synthesis_is_deterministic() {
        let psd = RoughnessPsd::from_name("good").unwrap();
        let run = |seed, offsets: &[f64]| {
            synthesize(&psd, Band::default(), 5.0, 150.0, 0.02, offsets, seed).unwrap()
        };
        let a = run(42, &[-0.9, 0.9]);
        let b = run(42, &[-0.9, 0.9]);
        assert_eq!(a, b);
        let c = run(43, &[-0.9, 0.9]);
        assert_ne!(a.tracks[0].elevation, c.tracks[0].elevation);
        assert_ne!(a.tracks[1].elevation, c.tracks[1].elevation);
        // The two tracks differ, and the first track does not depend on the others.
        assert_ne!(a.tracks[0].elevation, a.tracks[1].elevation);
        let d = run(42, &[-0.9, 0.9, 1.2]);
        assert_eq!(a.tracks[0].elevation, d.tracks[0].elevation);
        assert_eq!(a.x0, 5.0);
        assert_eq!(a.n_samples(), 7501);
        assert_eq!(a.tracks[1].name, "y+0.900");
        assert_eq!(a.tracks[0].lateral_offset, -0.9);
        assert!(a.validate().is_ok());
    }

    #[test]
    fn synthesis_errors() {
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::B };
        let band = Band::default();
        let e = synthesize(&psd, band, 0.0, 100.0, 0.05, &[], 1).unwrap_err();
        assert!(e.to_string().contains("lateral_offsets"));
        let e = synthesize(&psd, band, 0.0, 100.0, 0.05, &[0.9, 0.9], 1).unwrap_err();
        assert!(matches!(
            e,
            RoadError::DuplicateOffset {
                first: 0,
                second: 1,
                ..
            }
        ));
        let e = synthesize(&psd, band, 0.0, 100.0, 0.0, &[0.0], 1).unwrap_err();
        assert!(e.to_string().contains("`dx`"));
        let e = synthesize(&psd, band, 0.0, f64::NAN, 0.05, &[0.0], 1).unwrap_err();
        assert!(e.to_string().contains("`length`"));
        let bad = Band {
            n_min: 2.0,
            n_max: 1.0,
        };
        let e = synthesize(&psd, bad, 0.0, 100.0, 0.05, &[0.0], 1).unwrap_err();
        assert!(e.to_string().contains("band.n_max"));
        let tiny = Band {
            n_min: 1e-9,
            n_max: 4.0,
        };
        let e = synthesize(&psd, tiny, 0.0, 100.0, 0.05, &[0.0], 1).unwrap_err();
        assert!(matches!(e, RoadError::TooLarge { .. }));
        let above = Band {
            n_min: 30.0,
            n_max: 40.0,
        };
        let e = synthesize(&psd, above, 0.0, 100.0, 0.05, &[0.0], 1).unwrap_err();
        assert!(e.to_string().contains("Nyquist"));
        let neg = RoughnessPsd::PowerLaw {
            g0: -1.0,
            n0: 0.1,
            w: 2.0,
        };
        let e = synthesize(&neg, band, 0.0, 100.0, 0.05, &[0.0], 1).unwrap_err();
        assert!(e.to_string().contains("psd.g0"));
    }

    #[test]
    fn synthesis_of_a_long_profile_has_every_sample() {
        // (Its speed is a benchmark figure, not a timed test: a shared machine makes timing
        // assertions fail for reasons that are not bugs.)
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::B };
        let p = synthesize(&psd, Band::default(), 0.0, 200.0, 0.01, &[-0.9, 0.9], 2).unwrap();
        assert_eq!(p.n_samples(), 20001);
    }

    /// Real part of the coherency between two signals, estimated by Welch over the bins
    /// with n in [lo, hi); also the PSD-weighted mean of γ over the same bins.
    fn empirical_coherence(
        a: &[f64],
        b: &[f64],
        dx: f64,
        seg: usize,
        lo: f64,
        hi: f64,
        expected: impl Fn(f64) -> f64,
        psd: &RoughnessPsd,
    ) -> (f64, f64) {
        let (sa, _) = welch_spectra(a, seg);
        let (sb, _) = welch_spectra(b, seg);
        let dn = 1.0 / (seg as f64 * dx);
        let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
        let (mut wsum, mut gsum) = (0.0, 0.0);
        for k in 1..seg / 2 {
            let n = k as f64 * dn;
            if n < lo || n >= hi {
                continue;
            }
            for (x, y) in sa.iter().zip(&sb) {
                saa += x[k].norm_sqr();
                sbb += y[k].norm_sqr();
                sab += (x[k] * y[k].conj()).re;
            }
            wsum += psd.density(n);
            gsum += psd.density(n) * expected(n);
        }
        (sab / (saa * sbb).sqrt(), gsum / wsum)
    }

    #[test]
    fn synthesized_tracks_follow_coherence() {
        let psd = RoughnessPsd::Iso8608 { class: IsoClass::C };
        let dx = 0.1;
        let offsets = [-0.9, 0.9, 1.2];
        let p = synthesize(&psd, Band::default(), 0.0, 8000.0, dx, &offsets, 7).unwrap();
        let pairs = [(0usize, 1usize), (1, 2), (0, 2)];
        for (i, j) in pairs {
            let b = (offsets[i] - offsets[j]).abs();
            for n in [0.05, 0.1, 0.2, 0.5, 1.0] {
                let (est, want) = empirical_coherence(
                    &p.tracks[i].elevation,
                    &p.tracks[j].elevation,
                    dx,
                    1024,
                    n / 1.15,
                    n * 1.15,
                    |m| coherence(m, b),
                    &psd,
                );
                assert!(
                    (est - want).abs() < 0.06,
                    "tracks {i},{j} (b = {b} m), n = {n}: estimated {est}, expected {want}"
                );
            }
        }
    }
}
