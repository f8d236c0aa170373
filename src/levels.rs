//! Levels: the largest level at which a condition verifies, by bisection (paper §VII intro),
//! starting from a sampled candidate (paper §VI-C.4). Independent of the verifier: the caller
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
    /// Not verified: the budget for the whole search is spent, so it ends here, and the
    /// level is not recorded as an attempt.
    BudgetSpent,
    /// Not verified: no level this low is worth a proof (its set would enlarge nothing), so
    /// the search ends here, and the level is not recorded as an attempt.
    NotWorthIt,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Attempt {
    pub level: f64,
    pub verdict: String,
}

/// The largest level in (lo, candidate] that verifies, to within `rel_tol` of the band
/// width, or `None` if none found. Every attempt is returned for the report. Where the
/// candidate is known to fail already (`candidate_fails`: sampling found a violation at
/// that level), it is recorded without verifying.
///
/// Below a level that fails, the search first descends: half a tolerance under the lowest
/// failure, then one, two, four, … tolerances under the lowest failure so far as long as every
/// attempt is refuted, since a counterexample says where the failures start and the largest
/// verified level usually lies just below the lowest one found (the rod's four verifications
/// took 5 searches where a bisection from the band's middle took 22: docs/method.md, "The level
/// search"). Once a level is proved or ends unknown, the bracket is bisected.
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
    let tolerance = rel_tol * (candidate - lo).abs().max(f64::MIN_POSITIVE);
    // How far below a refuted top the next attempt lies; None once bisecting.
    let mut descent = Some(0.5 * tolerance);
    let next = |lower: f64, upper: f64, descent: Option<f64>| {
        let middle = 0.5 * (lower + upper);
        descent.map_or(middle, |step| (upper - step).max(middle))
    };
    let mut level = candidate;
    if candidate_fails {
        attempts.push(Attempt { level, verdict: "ViolatedBySampling".into() });
        if candidate <= lo {
            return (None, attempts);
        }
        level = next(lo, upper, descent);
    }
    loop {
        let verdict = verify(level);
        if matches!(verdict, LevelVerdict::BudgetSpent | LevelVerdict::NotWorthIt) {
            return (best, attempts);
        }
        attempts.push(Attempt { level, verdict: format!("{verdict:?}") });
        match verdict {
            LevelVerdict::Proved => (best, descent) = (Some(level), None),
            LevelVerdict::Refuted { counterexample_level } => {
                upper = counterexample_level.min(level);
                descent = descent.map(|step| 2.0 * step);
            }
            LevelVerdict::Unknown => (upper, descent) = (level, None),
            LevelVerdict::BudgetSpent | LevelVerdict::NotWorthIt => unreachable!("the search has ended"),
        }
        let lower = best.unwrap_or(lo);
        if upper - lower <= tolerance || attempts.len() >= 64 {
            return (best, attempts);
        }
        level = next(lower, upper, descent);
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

    /// A search told that no level this low is worth a proof ends there, keeping the best
    /// level proved above it, and the level is not an attempt.
    #[test]
    fn a_search_ends_where_levels_are_not_worth_a_proof() {
        let unknown_above = |l: f64| match l {
            l if l < 0.5 => LevelVerdict::NotWorthIt,
            l if l > 0.9 => LevelVerdict::Unknown,
            _ => LevelVerdict::Proved,
        };
        let (best, attempts) = largest_level(0.1, 1.0, false, 1e-4, unknown_above);
        assert!(best.is_some_and(|b| (0.5..=0.9).contains(&b)), "{best:?}");
        let (none, attempts_low) = largest_level(0.1, 1.0, false, 1e-4, |l| match l < 0.5 {
            true => LevelVerdict::NotWorthIt,
            false => LevelVerdict::Refuted { counterexample_level: 0.4 },
        });
        assert_eq!(none, None);
        assert_eq!(attempts_low.len(), 1, "one refutation, then the skipped level is no attempt: {attempts_low:?}");
        assert!(attempts.iter().all(|a| a.verdict != "NotWorthIt"));
    }

    #[test]
    fn a_candidate_known_to_fail_is_not_verified() {
        let mut levels = Vec::new();
        let (best, attempts) = largest_level(0.1, 1.0, true, 1e-4, |l| {
            levels.push(l);
            up_to_threshold(l)
        });
        assert_near_threshold(best);
        assert_eq!(levels[0], 1.0 - 0.45e-4, "the search starts half a tolerance below the candidate");
        assert!(levels.iter().all(|&l| l < 1.0));
        assert_eq!((attempts[0].level, attempts[0].verdict.as_str()), (1.0, "ViolatedBySampling"));
        assert_eq!(attempts.len(), levels.len() + 1);
        // A failure at or below the band's bottom leaves nothing to search.
        let (none, attempts) = largest_level(0.5, 0.4, true, 1e-4, |_| panic!("no level lies above the band's bottom"));
        assert_eq!((none, attempts.len()), (None, 1));
    }

    /// Where each counterexample reports where the failures start, the search proves a level
    /// just below the first one's within four searches; where it reports only the level it
    /// refuted, the descent doubles its step and the bisection still finds the threshold.
    #[test]
    fn the_descent_below_a_counterexample_saves_searches() {
        let (best, attempts) = largest_level(0.1, 1.0, false, 1e-4, up_to_threshold);
        assert_near_threshold(best);
        assert!(attempts.len() <= 4, "{attempts:?}");
        let uninformative = |l: f64| match l <= 0.3 {
            true => LevelVerdict::Proved,
            false => LevelVerdict::Refuted { counterexample_level: l },
        };
        let (best, attempts) = largest_level(0.1, 1.0, false, 1e-4, uninformative);
        assert_near_threshold(best);
        assert!(attempts.len() < 30, "{}", attempts.len());
    }

    /// Once the budget is spent the search ends with the best level proved so far, and the
    /// level it would have tried next is not among the attempts.
    #[test]
    fn a_spent_budget_ends_the_search() {
        let mut calls = 0;
        let (best, attempts) = largest_level(0.1, 1.0, false, 1e-4, |_| {
            calls += 1;
            match calls {
                1 => LevelVerdict::Unknown,
                2 => LevelVerdict::Proved,
                _ => LevelVerdict::BudgetSpent,
            }
        });
        assert_eq!(calls, 3);
        let verdicts: Vec<&str> = attempts.iter().map(|a| a.verdict.as_str()).collect();
        assert_eq!(verdicts, ["Unknown", "Proved"]);
        assert_eq!(best, Some(attempts[1].level));
        let (none, attempts) = largest_level(0.1, 1.0, false, 1e-4, |_| LevelVerdict::BudgetSpent);
        assert_eq!((none, attempts.len()), (None, 0));
    }
}
