//! Rigorous linear algebra for the Appendix theorem: symmetric matrices of intervals, proofs
//! of positive definiteness by interval Cholesky factorisation, and from them bounds on
//! eigenvalues and on the diagonal of an inverse that hold for every matrix the intervals
//! enclose. Floating-point eigenvalues only guess where to look; every bound returned is
//! proved by outward-rounded arithmetic.
//!
//! The interval Cholesky method (Alefeld and Mayer, "The Cholesky method for interval
//! data", Linear Algebra Appl. 194, 1993): where every pivot's enclosure is positive, every
//! symmetric matrix inside the interval matrix is positive definite, and the computed
//! factor's intervals hold each one's Cholesky factor.

use crate::num::{Interval, Scalar};
use nalgebra::DMatrix;

/// An n × n symmetric matrix of intervals, enclosing a set of real symmetric matrices.
#[derive(Clone, Debug, PartialEq)]
pub struct SymmetricIntervals {
    n: usize,
    /// Row-major; entry (i, j) equals entry (j, i).
    entries: Vec<Interval>,
}

impl SymmetricIntervals {
    /// The matrix whose entry (i, j) encloses both `entry(i, j)` and `entry(j, i)`' true
    /// values: their intersection (each encloses the same number of a symmetric matrix), or
    /// their hull where rounding left them apart.
    pub fn from_fn(n: usize, entry: impl Fn(usize, usize) -> Interval) -> SymmetricIntervals {
        let mut entries = vec![Interval::ZERO; n * n];
        for i in 0..n {
            for j in 0..=i {
                let (a, b) = (entry(i, j), entry(j, i));
                let e = a.intersect(b).unwrap_or_else(|| a.hull(b));
                entries[i * n + j] = e;
                entries[j * n + i] = e;
            }
        }
        SymmetricIntervals { n, entries }
    }

    /// A matrix of exact f64 entries, which must be symmetric bit for bit.
    pub fn exact(m: &DMatrix<f64>) -> Result<SymmetricIntervals, String> {
        let n = m.nrows();
        if m.ncols() != n || (0..n).any(|i| (0..i).any(|j| m[(i, j)].to_bits() != m[(j, i)].to_bits())) {
            return Err("P is not symmetric".into());
        }
        if m.iter().any(|v| !v.is_finite()) {
            return Err("P has an entry that is not a finite number".into());
        }
        Ok(SymmetricIntervals::from_fn(n, |i, j| Interval::point(m[(i, j)])))
    }

    pub fn dim(&self) -> usize {
        self.n
    }

    pub fn get(&self, i: usize, j: usize) -> Interval {
        self.entries[i * self.n + j]
    }

    /// The midpoints, for floating-point estimates.
    pub fn mid(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.n, self.n, |i, j| self.get(i, j).mid())
    }

    /// self − t·other, entry by entry, rounded outward.
    pub fn minus_scaled(&self, t: f64, other: &SymmetricIntervals) -> SymmetricIntervals {
        SymmetricIntervals::from_fn(self.n, |i, j| self.get(i, j) - other.get(i, j) * Interval::point(t))
    }

    /// self − t·I.
    pub fn minus_identity(&self, t: f64) -> SymmetricIntervals {
        SymmetricIntervals::from_fn(
            self.n,
            |i, j| {
                if i == j {
                    self.get(i, i) - Interval::point(t)
                } else {
                    self.get(i, j)
                }
            },
        )
    }

    /// The lower Cholesky factor's intervals, if every pivot is proved positive: then every
    /// symmetric matrix inside is positive definite.
    pub fn cholesky(&self) -> Option<Vec<Interval>> {
        let n = self.n;
        let mut l = vec![Interval::ZERO; n * n];
        for j in 0..n {
            let pivot = (0..j).fold(self.get(j, j), |acc, k| acc - l[j * n + k].powi(2));
            if !(pivot.lo > 0.0) || pivot.may_be_undefined() {
                return None;
            }
            let root = pivot.sqrt();
            l[j * n + j] = root;
            for i in j + 1..n {
                let sum = (0..j).fold(self.get(i, j), |acc, k| acc - l[i * n + k] * l[j * n + k]);
                l[i * n + j] = sum / root;
            }
        }
        Some(l)
    }

    pub fn is_positive_definite(&self) -> bool {
        self.cholesky().is_some()
    }

    /// A lower bound on the smallest eigenvalue of every matrix inside (proved: self − λI is
    /// positive definite), near the floating-point estimate; `None` if none is found, which
    /// a matrix that is not positive semi-definite always gives below 0.
    pub fn lambda_min_lower(&self) -> Option<f64> {
        let estimate = self.mid().symmetric_eigenvalues().min();
        self.largest_proved(estimate, |t| self.minus_identity(t).is_positive_definite())
    }

    /// An upper bound on the largest eigenvalue of every matrix inside (proved: λI − self is
    /// positive definite).
    pub fn lambda_max_upper(&self) -> Option<f64> {
        let estimate = self.mid().symmetric_eigenvalues().max();
        let negated = SymmetricIntervals::from_fn(self.n, |i, j| -self.get(i, j));
        negated.largest_proved(-estimate, |t| negated.minus_identity(t).is_positive_definite()).map(|t| -t)
    }

    /// The largest t tried, from `estimate` down by a growing step, for which `proves(t)`:
    /// the step starts at a few roundings of the entries and doubles, 80 times at most (the
    /// members' eigenvalues lie within the intervals' radius of the estimate, which the
    /// doubling reaches within a factor of 2).
    fn largest_proved(&self, estimate: f64, proves: impl Fn(f64) -> bool) -> Option<f64> {
        if !estimate.is_finite() {
            return None;
        }
        let scale = self.entries.iter().map(|e| e.lo.abs().max(e.hi.abs())).fold(0.0, f64::max);
        let mut step = 1e-14 * (self.n as f64) * scale + f64::MIN_POSITIVE;
        for _ in 0..80 {
            let t = estimate - step;
            if proves(t) {
                return Some(t);
            }
            step *= 2.0;
        }
        None
    }

    /// Upper bounds on the diagonal of the inverse of every matrix inside, from the interval
    /// Cholesky factor L: (A⁻¹)_ii = ‖L⁻¹ e_i‖², with L⁻¹ e_i by interval forward
    /// substitution. `None` where positive definiteness is not proved.
    pub fn inverse_diagonal_upper(&self) -> Option<Vec<f64>> {
        let n = self.n;
        let l = self.cholesky()?;
        let diagonal = (0..n).map(|i| {
            let mut y = vec![Interval::ZERO; n];
            y[i] = Interval::point(1.0) / l[i * n + i];
            for j in i + 1..n {
                let sum = (i..j).fold(Interval::ZERO, |acc, k| acc + l[j * n + k] * y[k]);
                y[j] = -sum / l[j * n + j];
            }
            y.iter().fold(Interval::ZERO, |acc, v| acc + v.powi(2)).hi
        });
        Some(diagonal.collect())
    }
}

/// ηᵀ|M|η over the matrix `m` of exact entries, rounded up.
pub fn weighted_square_upper(m: &DMatrix<f64>, eta: &[f64]) -> f64 {
    let n = m.nrows();
    let term =
        |i: usize, j: usize| Interval::point(m[(i, j)].abs()) * Interval::point(eta[i]) * Interval::point(eta[j]);
    (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).fold(Interval::ZERO, |acc, (i, j)| acc + term(i, j)).hi
}

/// ‖M‖_F over a matrix of non-negative entries, rounded up.
pub fn frobenius_upper(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(Interval::ZERO, |acc, &v| acc + Interval::point(v).powi(2)).sqrt().hi
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact(rows: &[&[f64]]) -> SymmetricIntervals {
        let n = rows.len();
        SymmetricIntervals::exact(&DMatrix::from_fn(n, n, |i, j| rows[i][j])).unwrap()
    }

    /// The bounds hold and are tight on a matrix with known eigenvalues 1 and 3.
    #[test]
    fn eigenvalue_bounds_hold_and_are_tight() {
        let m = exact(&[&[2.0, 1.0], &[1.0, 2.0]]);
        let (lo, hi) = (m.lambda_min_lower().unwrap(), m.lambda_max_upper().unwrap());
        assert!(lo <= 1.0 && lo > 1.0 - 1e-10, "{lo}");
        assert!((3.0..3.0 + 1e-10).contains(&hi), "{hi}");
        let indefinite = exact(&[&[1.0, 2.0], &[2.0, 1.0]]);
        assert!(!indefinite.is_positive_definite());
        assert!(indefinite.lambda_min_lower().unwrap() <= -1.0);
    }

    /// An ill-conditioned P (p12 = 1 − 7.5e-9): its smallest eigenvalue 7.5e-9 and the
    /// diagonal of its inverse, about 6.7e7, are bounded on the right side, where floating
    /// point may err on either.
    #[test]
    fn an_ill_conditioned_matrix_gets_bounds_on_the_right_side() {
        let p12 = 1.0 - 7.5e-9;
        let m = exact(&[&[1.0, p12], &[p12, 1.0]]);
        let lo = m.lambda_min_lower().unwrap();
        let true_min = 1.0 - p12; // exact in f64
        assert!(0.0 < lo && lo <= true_min, "{lo} vs {true_min}");
        let inverse = m.inverse_diagonal_upper().unwrap();
        // (P⁻¹)_11 = 1/(1 − p12²), computed here in 256 bits would be 6.666666691…e7.
        let true_inverse = 1.0 / ((1.0 - p12) * (1.0 + p12));
        assert!(inverse[0] >= true_inverse * (1.0 - 1e-12), "{} vs {true_inverse}", inverse[0]);
        assert!(inverse[0] <= true_inverse * (1.0 + 1e-6));
    }

    /// A matrix of intervals is proved positive definite only if all of its members are.
    #[test]
    fn an_interval_matrix_is_positive_definite_only_if_every_member_is() {
        let wide =
            SymmetricIntervals::from_fn(2, |i, j| if i == j { Interval::point(1.0) } else { Interval::new(0.5, 1.0) });
        assert!(!wide.is_positive_definite(), "[[1, 1], [1, 1]] is a member");
        let narrow =
            SymmetricIntervals::from_fn(2, |i, j| if i == j { Interval::point(1.0) } else { Interval::new(0.5, 0.9) });
        assert!(narrow.is_positive_definite());
        // Its members' smallest eigenvalue is 0.1 (off-diagonal 0.9); the bound, loosened by
        // the intervals' dependency, lies below.
        let lo = narrow.lambda_min_lower().unwrap();
        assert!(lo <= 0.1, "{lo}");
    }
}
