//! Levels: the largest level at which a condition verifies, by bisection (seed §VII intro),
//! starting from a sampled candidate (seed §VI-C.4). Independent of the verifier: the caller
//! supplies the verification as a closure.

/// What verifying at one level gave.
#[derive(Clone, Debug, PartialEq)]
pub enum LevelVerdict {
    Proved,
    /// Refuted by a counterexample whose own level is given: no level at or above it holds.
    Refuted {
        counterexample_level: f64,
    },
    Unknown,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Attempt {
    pub level: f64,
    pub verdict: String,
}

/// The largest level in (lo, candidate] that verifies, to within `rel_tol` of the band
/// width, or `None` if none found. Every attempt is returned for the report. Where the
/// candidate is known to fail already (`candidate_fails`: sampling found a violation at
/// that level), it is recorded without verifying and the bisection starts below it.
pub fn largest_level(
    lo: f64,
    candidate: f64,
    candidate_fails: bool,
    rel_tol: f64,
    mut verify: impl FnMut(f64) -> LevelVerdict,
) -> (Option<f64>, Vec<Attempt>) {
    let mut attempts = Vec::new();
    let mut best = None;
    let mut upper = candidate;
    let mut level = candidate;
    let tolerance = rel_tol * (candidate - lo).abs().max(f64::MIN_POSITIVE);
    if candidate_fails {
        attempts.push(Attempt { level, verdict: "ViolatedBySampling".into() });
        level = 0.5 * (lo + upper);
    }
    loop {
        let verdict = verify(level);
        attempts.push(Attempt { level, verdict: format!("{verdict:?}") });
        match verdict {
            LevelVerdict::Proved => best = Some(level),
            LevelVerdict::Refuted { counterexample_level } => upper = counterexample_level.min(level),
            LevelVerdict::Unknown => upper = level,
        }
        let lower = best.unwrap_or(lo);
        if upper - lower <= tolerance || attempts.len() >= 64 {
            return (best, attempts);
        }
        level = 0.5 * (lower + upper);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Holds exactly for levels <= 0.3; a counterexample reports its own level 0.3 + 1e-9.
    fn up_to_threshold(level: f64) -> LevelVerdict {
        if level <= 0.3 {
            LevelVerdict::Proved
        } else {
            LevelVerdict::Refuted { counterexample_level: 0.3 + 1e-9 }
        }
    }

    fn assert_near_threshold(best: Option<f64>) {
        let best = best.unwrap();
        assert!(best <= 0.3 && best > 0.3 - 1e-4, "{best}");
    }

    #[test]
    fn bisection_finds_the_threshold() {
        let (best, attempts) = largest_level(0.1, 1.0, false, 1e-4, up_to_threshold);
        assert_near_threshold(best);
        assert!(attempts.len() < 30);
        let (none, _) = largest_level(0.1, 1.0, false, 1e-3, |_| LevelVerdict::Unknown);
        assert_eq!(none, None);
    }

    #[test]
    fn a_candidate_known_to_fail_is_not_verified() {
        let mut levels = Vec::new();
        let (best, attempts) = largest_level(0.1, 1.0, true, 1e-4, |l| {
            levels.push(l);
            up_to_threshold(l)
        });
        assert_near_threshold(best);
        assert_eq!(levels[0], 0.55, "the bisection starts halfway below the candidate");
        assert!(levels.iter().all(|&l| l < 1.0));
        assert_eq!((attempts[0].level, attempts[0].verdict.as_str()), (1.0, "ViolatedBySampling"));
        assert_eq!(attempts.len(), levels.len() + 1);
    }
}
