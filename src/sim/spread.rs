//! How the value data spread where the trajectories stay in X, and the scale of α that
//! would centre them.
//!
//! W̃ = 1 − exp(−Σ_k γ_k α_k) (paper §VI-A), so multiplying α by s maps each value to
//! 1 − (1 − W̃)^s and keeps their order. Where W̃ < 1 sits mostly near 1, the network cannot
//! tell the DOA from its outside (W̃ = 1) and every level set near the DOA's edge is blurred;
//! where it sits mostly near 0, the values inside the DOA lie below the network's error and
//! W̃ jumps to 1 at the DOA's edge. Either caps the certified sets. α is free for soundness
//! (the verified conditions never name it), so its scale is the user's to choose.

/// The median W̃ at which the value data count as well spread: inside [LOW, 1 − LOW].
pub const WELL_SPREAD_LOW: f64 = 0.1;

/// A value at or above this counts as indistinguishable from W̃ = 1.
pub const SATURATED: f64 = 0.99;

/// The spread of the value data where every trajectory stayed in X (W̃ < 1).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ValueSpread {
    /// Samples with W̃ < 1, and their fraction of all samples.
    pub staying: usize,
    pub staying_fraction: f64,
    /// The median W̃ of those samples (the lower middle one; NaN when there are none).
    pub median: f64,
    /// The fraction of those samples with W̃ ≥ `SATURATED`.
    pub saturated_fraction: f64,
    /// The factor s on α that would move the median to 0.5: ln ½ / ln(1 − median). About
    /// 0.5 where some trajectories that stay in X have sums of 40 or more (`value_at` then
    /// returns 1, as for leaving X): with s < 1 they join the samples below 1.
    pub alpha_factor: f64,
}

impl ValueSpread {
    pub fn of(values: &[f64]) -> ValueSpread {
        let mut staying: Vec<f64> = values.iter().copied().filter(|v| *v < 1.0).collect();
        staying.sort_by(f64::total_cmp);
        let median = median_of_sorted(&staying);
        let saturated = staying.iter().filter(|v| **v >= SATURATED).count();
        ValueSpread {
            staying: staying.len(),
            staying_fraction: staying.len() as f64 / values.len().max(1) as f64,
            median,
            saturated_fraction: saturated as f64 / staying.len().max(1) as f64,
            alpha_factor: 0.5_f64.ln() / (-median).ln_1p(),
        }
    }

    /// `alpha_factor` to three significant digits, for a file.
    pub fn rounded_factor(&self) -> f64 {
        let scale = 10f64.powf(2.0 - self.alpha_factor.log10().floor());
        (self.alpha_factor * scale).round() / scale
    }

    /// Whether the median lies where the network can follow the values: neither near 0
    /// nor near 1. No staying samples says nothing about α.
    pub fn is_well_spread(&self) -> bool {
        self.staying == 0 || (WELL_SPREAD_LOW..=1.0 - WELL_SPREAD_LOW).contains(&self.median)
    }
}

/// The median of sorted values, the lower of the middle two for an even count: one of the
/// values, so that it moves with them under `rescaled`.
fn median_of_sorted(v: &[f64]) -> f64 {
    v.get(v.len().saturating_sub(1) / 2).copied().unwrap_or(f64::NAN)
}

/// W̃ with α multiplied by `factor`, from W̃ with α: 1 − (1 − W̃)^factor.
pub fn rescaled(value: f64, factor: f64) -> f64 {
    -f64::exp_m1(factor * (-value).ln_1p())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_median_ignores_the_samples_that_left_x() {
        let s = ValueSpread::of(&[1.0, 0.2, 1.0, 0.4, 0.3, 1.0]);
        assert_eq!(s.staying, 3);
        assert_eq!(s.staying_fraction, 0.5);
        assert_eq!(s.median, 0.3);
        assert_eq!(s.saturated_fraction, 0.0);
        assert!(s.is_well_spread());
    }

    #[test]
    fn saturated_and_vanishing_values_are_not_well_spread() {
        let high = ValueSpread::of(&[0.995, 0.999, 0.95, 1.0]);
        assert!(!high.is_well_spread());
        assert!((high.saturated_fraction - 2.0 / 3.0).abs() < 1e-15);
        assert!(high.alpha_factor < 0.2, "{}", high.alpha_factor);
        // The median 0.995: ln ½ / ln 0.005 = 0.1308…
        assert_eq!(high.rounded_factor().to_string(), "0.131");
        let low = ValueSpread::of(&[0.01, 0.03, 0.05]);
        assert!(!low.is_well_spread());
        assert!(low.alpha_factor > 10.0, "{}", low.alpha_factor);
        // The median 0.03: ln ½ / ln 0.97 = 22.75…
        assert_eq!(low.rounded_factor().to_string(), "22.8");
    }

    #[test]
    fn no_staying_samples_say_nothing() {
        let s = ValueSpread::of(&[1.0, 1.0]);
        assert_eq!(s.staying, 0);
        assert!(s.median.is_nan());
        assert!(s.is_well_spread());
    }

    proptest! {
        /// The suggested factor moves the median of the rescaled values to one half, and
        /// rescaling keeps their order.
        #[test]
        fn the_factor_centres_the_median(mut values in prop::collection::vec(1e-6..0.999_f64, 1..60)) {
            let s = ValueSpread::of(&values);
            let moved: Vec<f64> = values.iter().map(|&v| rescaled(v, s.alpha_factor)).collect();
            // A value that rounds to 1 leaves the samples below 1 (the "about" of the doc).
            prop_assume!(moved.iter().all(|&v| v < 1.0));
            prop_assert!((ValueSpread::of(&moved).median - 0.5).abs() < 1e-9);
            values.sort_by(f64::total_cmp);
            let sorted: Vec<f64> = values.iter().map(|&v| rescaled(v, s.alpha_factor)).collect();
            prop_assert!(sorted.windows(2).all(|w| w[0] <= w[1]));
        }

        /// Rescaling is the same as scaling the sum of W̃ = 1 − exp(−sum), up to what W̃
        /// kept of it: rounding W̃ costs 1 − W̃ a relative ε/(1 − W̃), which the factor
        /// carries into the exponent.
        #[test]
        fn rescaling_scales_the_sum(sum in 1e-4..20.0_f64, factor in 0.01..50.0_f64) {
            let value = -f64::exp_m1(-sum);
            let direct = -f64::exp_m1(-factor * sum);
            let kept = f64::EPSILON / (1.0 - value);
            prop_assert!((rescaled(value, factor) - direct).abs() <= 4.0 * factor * kept * (1.0 - direct) + 1e-15);
        }
    }
}
