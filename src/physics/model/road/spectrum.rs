//! Roughness spectra: the ISO 8608 classes and the displacement PSDs G(n) (ISO 8608, the
//! single-slope power law, Dodds & Robson) with their band integrals.
//!
//! It knows nothing of profiles or files: spectra over the spatial frequency n (cycle/m).

use super::*;

// ---------------------------------------------------------------------------------------
// ISO classes and PSDs
// ---------------------------------------------------------------------------------------

/// ISO 8608 road class, A (very good) to H (very poor).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum IsoClass {
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    H,
}

impl IsoClass {
    /// All classes, best first.
    pub const ALL: [IsoClass; 8] = [
        IsoClass::A,
        IsoClass::B,
        IsoClass::C,
        IsoClass::D,
        IsoClass::E,
        IsoClass::F,
        IsoClass::G,
        IsoClass::H,
    ];

    /// 0 for A … 7 for H.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Geometric-mean Gd(n0) of the class (m³): 16e-6 · 4^k, i.e. A 16e-6 … H 262144e-6.
    pub fn gd_mean(self) -> f64 {
        16e-6 * 4f64.powi(self.index() as i32)
    }

    /// Nominal class limits [lower, upper) of Gd(n0) (m³): 2^(2k+3)·1e-6 to 2^(2k+5)·1e-6.
    /// [`IsoClass::from_gd`] treats A as open below and H as open above.
    pub fn gd_limits(self) -> (f64, f64) {
        let m = self.gd_mean();
        (m / 2.0, m * 2.0)
    }

    /// The class whose [lower, upper) limits contain `gd` (m³); below 32e-6 is A, from
    /// 131072e-6 up is H.
    pub fn from_gd(gd: f64) -> IsoClass {
        IsoClass::ALL
            .iter()
            .copied()
            .find(|c| gd < c.gd_limits().1)
            .unwrap_or(IsoClass::H)
    }
}

impl fmt::Display for IsoClass {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = ["A", "B", "C", "D", "E", "F", "G", "H"][self.index()];
        f.write_str(s)
    }
}

impl FromStr for IsoClass {
    type Err = RoadError;
    /// "A".."H", case-insensitive, surrounding whitespace ignored.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        IsoClass::ALL
            .iter()
            .copied()
            .find(|c| c.to_string().eq_ignore_ascii_case(t))
            .ok_or_else(|| RoadError::UnknownIsoClass {
                name: s.to_string(),
            })
    }
}

/// Road roughness as a one-sided displacement PSD G(n) (m³/cycle, n in cycle/m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum RoughnessPsd {
    /// ISO 8608: Gd(n) = Gd(n0) (n/n0)^-w, n0 = 0.1 cycle/m, w = 2, with the class's
    /// geometric-mean Gd(n0) (A 16e-6, B 64e-6, … H 262144e-6 m³).
    Iso8608 { class: IsoClass },
    /// Single-slope power law, the form of Huang / Deng & Cai: g0 (m³/cycle) at n0
    /// (cycle/m; n0 = 1/(2π) in that literature), exponent w.
    PowerLaw { g0: f64, n0: f64, w: f64 },
    /// Dodds & Robson two-slope form: g0 at n0, exponent w1 for n ≤ n0 and w2 above.
    DoddsRobson { g0: f64, n0: f64, w1: f64, w2: f64 },
}

impl RoughnessPsd {
    /// "A".."H" (ISO 8608 classes, case-insensitive) or "very-good" / "good" / "average" /
    /// "poor" (Huang / Deng & Cai power law with n0 = 1/(2π), w = 2 and g0 = 5e-6, 20e-6,
    /// 80e-6, 256e-6 m³/cycle). Case, '-', '_' and spaces are ignored in the word names,
    /// so "very_good", "verygood" and "Very Good" are accepted too.
    pub fn from_name(name: &str) -> Result<Self, RoadError> {
        if let Ok(class) = name.parse::<IsoClass>() {
            return Ok(RoughnessPsd::Iso8608 { class });
        }
        let key: String = name
            .chars()
            .filter(|c| !matches!(c, '-' | '_' | ' ' | '\t'))
            .collect::<String>()
            .to_ascii_lowercase();
        let g0 = match key.as_str() {
            "verygood" => 5e-6,
            "good" => 20e-6,
            "average" => 80e-6,
            "poor" => 256e-6,
            _ => {
                return Err(RoadError::UnknownRoughness {
                    name: name.to_string(),
                })
            }
        };
        Ok(RoughnessPsd::PowerLaw {
            g0,
            n0: POWER_LAW_N0,
            w: 2.0,
        })
    }

    /// Checks that the coefficients are usable: g0 and n0 positive and finite, exponents
    /// finite.
    pub fn validate(&self) -> Result<(), RoadError> {
        match *self {
            RoughnessPsd::Iso8608 { .. } => Ok(()),
            RoughnessPsd::PowerLaw { g0, n0, w } => {
                check_positive("psd.g0", g0)?;
                check_positive("psd.n0", n0)?;
                check_finite("psd.w", w)
            }
            RoughnessPsd::DoddsRobson { g0, n0, w1, w2 } => {
                check_positive("psd.g0", g0)?;
                check_positive("psd.n0", n0)?;
                check_finite("psd.w1", w1)?;
                check_finite("psd.w2", w2)
            }
        }
    }

    /// One-sided displacement PSD G(n) in m³/cycle, so that ∫ G dn = variance.
    /// Zero for n ≤ 0 (the power laws have no finite DC value; profiles carry no mean).
    pub fn density(&self, n: f64) -> f64 {
        if n.is_nan() {
            return f64::NAN;
        }
        if n <= 0.0 {
            return 0.0;
        }
        match *self {
            RoughnessPsd::Iso8608 { class } => class.gd_mean() * (n / ISO_N0).powf(-ISO_WAVINESS),
            RoughnessPsd::PowerLaw { g0, n0, w } => g0 * (n / n0).powf(-w),
            RoughnessPsd::DoddsRobson { g0, n0, w1, w2 } => {
                let w = if n <= n0 { w1 } else { w2 };
                g0 * (n / n0).powf(-w)
            }
        }
    }

    /// ∫ G dn over [a, b] (m²), in closed form. Zero when b ≤ a; the part of [a, b] at
    /// n ≤ 0 contributes nothing.
    pub fn integral(&self, a: f64, b: f64) -> f64 {
        let a = a.max(0.0);
        if b.is_nan() || b <= a {
            return 0.0;
        }
        match *self {
            RoughnessPsd::Iso8608 { class } => {
                power_law_integral(class.gd_mean(), ISO_N0, ISO_WAVINESS, a, b)
            }
            RoughnessPsd::PowerLaw { g0, n0, w } => power_law_integral(g0, n0, w, a, b),
            RoughnessPsd::DoddsRobson { g0, n0, w1, w2 } => {
                let low = if a < n0 {
                    power_law_integral(g0, n0, w1, a, b.min(n0))
                } else {
                    0.0
                };
                let high = if b > n0 {
                    power_law_integral(g0, n0, w2, a.max(n0), b)
                } else {
                    0.0
                };
                low + high
            }
        }
    }

    /// Variance σ² (m²) of a profile band-limited to `band`: ∫ G dn over the band.
    pub fn variance(&self, band: Band) -> f64 {
        self.integral(band.n_min, band.n_max)
    }
}

/// ∫_a^b g0 (n/n0)^-w dn for 0 ≤ a < b, stable near w = 1 and for a = 0 when w < 1.
fn power_law_integral(g0: f64, n0: f64, w: f64, a: f64, b: f64) -> f64 {
    // Substitute u = n/n0: g0·n0·∫ u^-w du = g0·n0·[u^p/p], p = 1 − w.
    let p = 1.0 - w;
    let (ua, ub) = (a / n0, b / n0);
    if ua == 0.0 {
        return if p > 0.0 {
            g0 * n0 * ub.powf(p) / p
        } else {
            f64::INFINITY
        };
    }
    let (la, lb) = (ua.ln(), ub.ln());
    let dl = lb - la;
    let core = if p == 0.0 {
        dl
    } else {
        // u_a^p · (e^{p·Δl} − 1)/p without cancellation for small p.
        (p * dl).exp_m1() / p
    };
    g0 * n0 * (p * la).exp() * core
}

/// Spatial-frequency band used for synthesis (cycle/m); the default is [0.01, 4].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Band {
    pub n_min: f64,
    pub n_max: f64,
}

impl Default for Band {
    fn default() -> Self {
        Band {
            n_min: 0.01,
            n_max: 4.0,
        }
    }
}

impl Band {
    /// 0 < n_min < n_max, both finite.
    pub fn validate(&self) -> Result<(), RoadError> {
        check_positive("band.n_min", self.n_min)?;
        check_positive("band.n_max", self.n_max)?;
        if self.n_max <= self.n_min {
            return Err(invalid(
                "band.n_max",
                "greater than band.n_min",
                format!("{} (n_min {})", self.n_max, self.n_min),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop, clippy::too_many_arguments)]
mod tests {
    use super::*;
    #[allow(unused_imports)]
    use crate::model::road::test_support::*;

    // ---- PSD -----------------------------------------------------------------------

    #[test]
    fn psd_reference_values() {
        let b = RoughnessPsd::Iso8608 { class: IsoClass::B };
        assert!(rel(b.density(0.1), 64e-6) < 1e-14);
        // w = 2: doubling n quarters G.
        assert!(rel(b.density(0.2), 16e-6) < 1e-14);
        let means = [
            16.0, 64.0, 256.0, 1024.0, 4096.0, 16384.0, 65536.0, 262144.0,
        ];
        for (c, m) in IsoClass::ALL.iter().zip(means) {
            assert!(rel(c.gd_mean(), m * 1e-6) < 1e-14, "{c}");
        }
        let good = RoughnessPsd::from_name("good").unwrap();
        assert!(rel(good.density(1.0 / (2.0 * PI)), 20e-6) < 1e-14);
        // "good" is ISO Gd(0.1) = 20e-6·(0.1·2π)^-2 = 50.66e-6, inside class B.
        assert!(rel(good.density(0.1), 50.66e-6) < 1e-3);
        let dr = RoughnessPsd::DoddsRobson {
            g0: 1e-5,
            n0: 0.2,
            w1: 3.0,
            w2: 1.5,
        };
        assert!(rel(dr.density(0.1), 1e-5 * 8.0) < 1e-14);
        assert!(rel(dr.density(0.8), 1e-5 / 8.0) < 1e-14);
        assert_eq!(dr.density(0.0), 0.0);
        assert_eq!(dr.density(-1.0), 0.0);
    }

    #[test]
    fn psd_from_name() {
        for (s, c) in [("b", IsoClass::B), ("C", IsoClass::C), (" h ", IsoClass::H)] {
            assert_eq!(
                RoughnessPsd::from_name(s).unwrap(),
                RoughnessPsd::Iso8608 { class: c }
            );
        }
        for (s, g0) in [
            ("very-good", 5e-6),
            ("very_good", 5e-6),
            ("verygood", 5e-6),
            ("Very Good", 5e-6),
            ("good", 20e-6),
            ("AVERAGE", 80e-6),
            ("poor", 256e-6),
        ] {
            assert_eq!(
                RoughnessPsd::from_name(s).unwrap(),
                RoughnessPsd::PowerLaw {
                    g0,
                    n0: POWER_LAW_N0,
                    w: 2.0
                },
                "{s}"
            );
        }
        let err = RoughnessPsd::from_name("excellent")
            .unwrap_err()
            .to_string();
        assert!(err.contains("excellent") && err.contains("very-good") && err.contains("A, B"));
    }

    #[test]
    fn iso_class_parse_display_and_limits() {
        for c in IsoClass::ALL {
            assert_eq!(c.to_string().parse::<IsoClass>().unwrap(), c);
            assert_eq!(c.to_string().to_lowercase().parse::<IsoClass>().unwrap(), c);
            let (lo, hi) = c.gd_limits();
            assert_eq!(IsoClass::from_gd(c.gd_mean()), c);
            assert_eq!(IsoClass::from_gd(lo), c, "lower limit is inclusive");
            if c != IsoClass::H {
                assert_eq!(IsoClass::from_gd(hi).index(), c.index() + 1);
            }
        }
        assert_eq!(IsoClass::B.gd_limits(), (32e-6, 128e-6));
        assert_eq!(IsoClass::from_gd(31.99e-6), IsoClass::A);
        assert_eq!(IsoClass::from_gd(1e-9), IsoClass::A);
        assert_eq!(IsoClass::from_gd(131072e-6), IsoClass::H);
        assert_eq!(IsoClass::from_gd(1.0), IsoClass::H);
        assert!("I"
            .parse::<IsoClass>()
            .unwrap_err()
            .to_string()
            .contains("`I`"));
    }

    #[test]
    fn psd_variance_closed_form() {
        // σ² = Gd·n0²·(1/n1 − 1/n2) for w = 2: A 3.99 mm, B 7.99, C 15.98, D 31.96.
        for (c, sigma_mm) in [
            (IsoClass::A, 3.995),
            (IsoClass::B, 7.990),
            (IsoClass::C, 15.980),
            (IsoClass::D, 31.960),
        ] {
            let psd = RoughnessPsd::Iso8608 { class: c };
            let exact = c.gd_mean() * 0.01 * (1.0 / 0.01 - 1.0 / 4.0);
            assert!(rel(psd.variance(Band::default()), exact) < 1e-12);
            assert!(rel(1e3 * exact.sqrt(), sigma_mm) < 2e-4, "{c}");
        }
        // Closed forms against a fine midpoint rule in log n, including w = 1 and the
        // two-slope split.
        let cases = [
            RoughnessPsd::PowerLaw {
                g0: 2e-5,
                n0: 0.3,
                w: 1.0,
            },
            RoughnessPsd::PowerLaw {
                g0: 2e-5,
                n0: 0.3,
                w: 2.7,
            },
            RoughnessPsd::DoddsRobson {
                g0: 1e-5,
                n0: POWER_LAW_N0,
                w1: 2.0,
                w2: 1.4,
            },
        ];
        for psd in cases {
            let (a, b) = (0.02, 3.0);
            let m = 200_000;
            let (la, lb) = (f64::ln(a), f64::ln(b));
            let h = (lb - la) / m as f64;
            let num: f64 = (0..m)
                .map(|i| {
                    let n = (la + (i as f64 + 0.5) * h).exp();
                    psd.density(n) * n * h
                })
                .sum();
            assert!(rel(psd.integral(a, b), num) < 1e-6, "{psd:?}");
        }
        // Nearly w = 1 must not cancel catastrophically.
        let near = RoughnessPsd::PowerLaw {
            g0: 1.0,
            n0: 1.0,
            w: 1.0 + 1e-12,
        };
        assert!(rel(near.integral(0.1, 10.0), 100f64.ln()) < 1e-9);
    }
}
