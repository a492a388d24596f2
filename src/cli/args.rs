//! Value parsers for numeric command-line arguments.
//!
//! Every number a user types goes through one of these, so NaN, infinities, negative values
//! where none make sense and absurd counts are refused by clap itself with exit code 2 and a
//! message naming the argument, what was expected and what was found — before any work starts.
//! The caps on counts keep a typo (`--mc 1e8`, `--pso-iterations 100000000`) from running for
//! days or allocating without bound; `--allow-large` (where offered) lifts them.

/// Largest Monte Carlo sample count accepted without `--allow-large`.
pub const MAX_MC_SAMPLES: usize = 100_000;
/// Largest PSO swarm accepted.
pub const MAX_PSO_PARTICLES: usize = 10_000;
/// Largest PSO iteration count accepted.
pub const MAX_PSO_ITERATIONS: usize = 100_000;
/// Largest product particles × iterations (each is one full VBI solve with `--global`).
pub const MAX_PSO_EVALUATIONS: usize = 1_000_000;

fn number(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected a number, found `{}`", shorten(s)))?;
    if !v.is_finite() {
        return Err(format!("expected a finite number, found `{}`", shorten(s)));
    }
    Ok(v)
}

/// At most 40 characters of a user's text, for messages.
pub fn shorten(s: &str) -> String {
    if s.chars().count() <= 40 {
        s.to_string()
    } else {
        format!(
            "{}… ({} characters)",
            s.chars().take(40).collect::<String>(),
            s.len()
        )
    }
}

/// Any finite number.
pub fn finite(s: &str) -> Result<f64, String> {
    number(s)
}

/// A finite number > 0.
pub fn positive(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v <= 0.0 {
        return Err(format!("expected a number greater than 0, found {v}"));
    }
    Ok(v)
}

/// A finite number ≥ 0.
pub fn non_negative(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v < 0.0 {
        return Err(format!("expected a number of at least 0, found {v}"));
    }
    Ok(v)
}

/// A fraction in [0, 1].
pub fn fraction(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if !(0.0..=1.0).contains(&v) {
        return Err(format!("expected a fraction between 0 and 1, found {v}"));
    }
    Ok(v)
}

/// An uncertainty level η in [0, 1).
pub fn eta(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if !(0.0..1.0).contains(&v) {
        return Err(format!(
            "expected an uncertainty level η with 0 ≤ η < 1, found {v}"
        ));
    }
    Ok(v)
}

/// A vehicle speed in m/s: > 0 and at most 100 m/s (360 km/h).
pub fn speed(s: &str) -> Result<f64, String> {
    let v = positive(s)?;
    if v > 100.0 {
        return Err(format!(
            "expected a speed in m/s between 0 and 100 (360 km/h), found {v}"
        ));
    }
    Ok(v)
}

fn count_of(s: &str, what: &str, min: usize, max: usize) -> Result<usize, String> {
    let t = s.trim();
    let v: u128 = t.parse().map_err(|_| {
        format!(
            "expected {what} (a whole number from {min} to {max}), found `{}`",
            shorten(s)
        )
    })?;
    if v < min as u128 || v > max as u128 {
        return Err(format!("expected {what} from {min} to {max}, found {v}"));
    }
    Ok(v as usize)
}

fn count(s: &str, min: usize, max: usize) -> Result<usize, String> {
    count_of(s, "a count", min, max)
}

/// A count ≥ 1 (at most 10⁹, so sizes derived from it cannot overflow).
pub fn count_1(s: &str) -> Result<usize, String> {
    count(s, 1, 1_000_000_000)
}

/// Monte Carlo samples: 1 ..= 10⁹ (the [`MAX_MC_SAMPLES`] cap is applied with `--allow-large`
/// in mind by [`check_mc`]).
pub fn mc_samples(s: &str) -> Result<usize, String> {
    count_of(s, "a sample count", 1, 1_000_000_000)
}

/// PSO particles: 2 ..= [`MAX_PSO_PARTICLES`].
pub fn pso_particles(s: &str) -> Result<usize, String> {
    count_of(s, "a particle count", 2, MAX_PSO_PARTICLES)
}

/// PSO iterations: 1 ..= [`MAX_PSO_ITERATIONS`].
pub fn pso_iterations(s: &str) -> Result<usize, String> {
    count_of(s, "an iteration count", 1, MAX_PSO_ITERATIONS)
}

/// Largest solve budget of the refinement (each solve is a full VBI solve).
pub const MAX_REFINE_SOLVES: usize = 100_000;

/// A refinement tolerance: the largest acceptable gap between the outer and the attained
/// peak bound, as a fraction of the peak, 0 < tol ≤ 1 (`[predict] refine_tolerance`).
pub fn refine_tolerance(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if !(v > 0.0 && v <= 1.0) {
        return Err(format!(
            "expected a tolerance as a fraction of the peak, greater than 0 and at most 1 (0.02 is 2 %), found {v}"
        ));
    }
    Ok(v)
}

/// A solve budget of the refinement: 10 ..= [`MAX_REFINE_SOLVES`] (`[predict] max_solves`).
pub fn max_solves(s: &str) -> Result<usize, String> {
    count_of(s, "a solve budget", 10, MAX_REFINE_SOLVES)
}

/// The bounds method: `refined` (the expansion refined with full solves) or `iam` (the
/// expansion alone), as `[predict] method`.
pub fn bounds_method(s: &str) -> Result<String, String> {
    match s.trim() {
        "refined" | "iam" => Ok(s.trim().to_string()),
        _ => Err(format!(
            "expected `refined` or `iam`, found `{}`",
            shorten(s)
        )),
    }
}

/// Refuses more than [`MAX_MC_SAMPLES`] Monte Carlo samples unless `allow_large`.
pub fn check_mc(n: usize, allow_large: bool) -> anyhow::Result<()> {
    if n > MAX_MC_SAMPLES && !allow_large {
        anyhow::bail!(
            "--mc {n}: more than {MAX_MC_SAMPLES} samples (each is a full VBI solve, about 4 ms per core); pass --allow-large to run it anyway"
        );
    }
    Ok(())
}

/// Refuses a PSO budget (particles × iterations) above [`MAX_PSO_EVALUATIONS`].
pub fn check_pso(particles: usize, iterations: usize) -> anyhow::Result<()> {
    if particles.saturating_mul(iterations) > MAX_PSO_EVALUATIONS {
        anyhow::bail!(
            "--pso-particles {particles} × --pso-iterations {iterations}: more than {MAX_PSO_EVALUATIONS} evaluations; lower one of them"
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_non_finite_and_out_of_range() {
        for bad in ["nan", "NaN", "inf", "-inf", "1e400", "", "abc"] {
            assert!(finite(bad).is_err(), "{bad}");
            assert!(positive(bad).is_err(), "{bad}");
        }
        assert!(positive("0").is_err());
        assert!(positive("-1").is_err());
        assert_eq!(positive("2.5"), Ok(2.5));
        assert!(non_negative("-1e-9").is_err());
        assert!(fraction("1.01").is_err());
        assert!(eta("1").is_err());
        assert!(speed("1e9").is_err());
        assert_eq!(speed("20"), Ok(20.0));
        assert!(pso_particles("0").is_err());
        assert!(pso_iterations("100000000").is_err());
        assert!(count_1("99999999999999999999999999999").is_err());
        assert!(mc_samples("1e8").is_err());
        assert!(check_mc(100_000_000, false).is_err());
        assert!(check_mc(100_000_000, true).is_ok());
        assert!(check_pso(10_000, 100_000).is_err());
        assert!(check_pso(30, 150).is_ok());
        assert!(shorten(&"x".repeat(10_000)).len() < 80);
        for bad in ["0", "-0.1", "1.5", "nan", "2%"] {
            assert!(refine_tolerance(bad).is_err(), "{bad}");
        }
        assert_eq!(refine_tolerance("0.02"), Ok(0.02));
        assert!(max_solves("9").is_err());
        assert!(max_solves("100001").is_err());
        assert_eq!(max_solves("160"), Ok(160));
        assert!(bounds_method("exact").is_err());
        assert_eq!(bounds_method("iam").as_deref(), Ok("iam"));
    }
}
