//! Numbers: the `Scalar` trait that the one generic tape evaluator runs over, and its
//! implementations — `f64`, the outward-rounded `Interval`, the forward-mode `Dual<S>`, the
//! second-order `Dual2<S>` and the lane pack `Pack<N>` used to run many trajectories in
//! lockstep.

mod dual;
mod dual2;
pub mod fast;
mod interval;
mod pack;

pub use dual::{Dual, DUAL_MAX};
pub use dual2::Dual2;
pub use interval::Interval;
pub use pack::Pack;

use std::fmt::Debug;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// The operations a tape may contain. Every function of a problem is evaluated through this
/// trait only, so one definition serves simulation (`f64`, `Pack`), proof (`Interval`) and
/// Jacobians (`Dual<_>`).
pub trait Scalar:
    Copy
    + Debug
    + Send
    + Sync
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A constant of the problem. `exact` is false when `value` is only the nearest f64 to
    /// the real number written (e.g. `0.1`, `pi`); sound types then enclose both neighbours.
    fn constant(value: f64, exact: bool) -> Self;
    /// Multiplication by an exactly represented constant (cheaper than a general product
    /// for intervals and dual numbers; the networks' weights take this path).
    #[inline]
    fn scale(self, c: f64) -> Self {
        self * Self::constant(c, true)
    }
    /// A running weighted sum for `linear`: what one pass over the terms accumulates (for
    /// intervals a midpoint and a radius; for dual numbers one such sum per part).
    type Sum: Copy;
    /// The sum of no terms.
    fn sum_start() -> Self::Sum;
    /// `sum += c · x`.
    fn sum_add(sum: &mut Self::Sum, c: f64, x: &Self);
    /// The value of `sum`, the sum of `terms` (which `x` reads): types whose running sum
    /// can fail (an interval with an infinite bound) evaluate the terms again instead.
    fn sum_finish<'a>(sum: Self::Sum, terms: &[(u32, f64)], x: impl Fn(u32) -> &'a Self) -> Self
    where
        Self: 'a;
    /// Σ c_k · x(r_k) over the (register, coefficient) `terms` of a `Linear` operation,
    /// summed left to right in one pass. A dual number accumulates all of its parts in that
    /// pass: their sums are independent, so the processor overlaps them, where one pass per
    /// part waits on each addition of its single sum.
    #[inline]
    fn linear<'a>(terms: &[(u32, f64)], x: impl Fn(u32) -> &'a Self) -> Self
    where
        Self: 'a,
    {
        let mut sum = Self::sum_start();
        for &(j, c) in terms {
            Self::sum_add(&mut sum, c, x(j));
        }
        Self::sum_finish(sum, terms, x)
    }
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn tan(self) -> Self;
    fn exp(self) -> Self;
    fn ln(self) -> Self;
    fn sqrt(self) -> Self;
    fn tanh(self) -> Self;
    fn abs(self) -> Self;
    fn min(self, other: Self) -> Self;
    fn max(self, other: Self) -> Self;
    /// Integer power; even powers are non-negative.
    fn powi(self, n: i32) -> Self;
    /// Real power with an exactly representable exponent; defined for `self >= 0`.
    fn powf(self, p: f64) -> Self;
    /// Sign, the (Clarke) derivative of `abs`: -1, 0 or 1 (intervals: their hull).
    fn sign(self) -> Self;
    /// Heaviside step: 0 below 0, 1 above, 1/2 at 0 (intervals containing 0: [0, 1]).
    fn step(self) -> Self;
    /// The slope of a unit jump at 0, the derivative of `step` (and of `sign`, up to a
    /// factor): 0 away from 0; where the argument may be 0, no bound at all (intervals: the
    /// whole line; f64: NaN at 0). A jump has no derivative bound, so a mean-value or Taylor
    /// form over a box across it must not collapse it to its value at the centre.
    fn jump_slope(self) -> Self;

    fn from_f64(value: f64) -> Self {
        Self::constant(value, true)
    }
}

impl Scalar for f64 {
    fn constant(value: f64, _exact: bool) -> Self {
        value
    }
    type Sum = f64;
    /// −0 so that the first addition returns its term bit for bit (as `scaled_sum` does).
    #[inline(always)]
    fn sum_start() -> f64 {
        -0.0
    }
    #[inline(always)]
    fn sum_add(sum: &mut f64, c: f64, x: &f64) {
        *sum += c * x;
    }
    #[inline(always)]
    fn sum_finish<'a>(sum: f64, _: &[(u32, f64)], _: impl Fn(u32) -> &'a f64) -> f64 {
        sum
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn tan(self) -> Self {
        f64::tan(self)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    /// NaN at 0 as below it: ln is undefined there (f64 gives −∞), as `Interval::ln` says.
    fn ln(self) -> Self {
        if self > 0.0 {
            f64::ln(self)
        } else {
            f64::NAN
        }
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
    fn min(self, other: Self) -> Self {
        nan_min(self, other)
    }
    fn max(self, other: Self) -> Self {
        nan_max(self, other)
    }
    /// NaN where undefined: x^0 of an undefined x (f64 gives 1), and 0 to a negative power
    /// (f64 gives ±∞), as `Interval::powi` says.
    fn powi(self, n: i32) -> Self {
        if self.is_nan() || (n < 0 && self == 0.0) {
            f64::NAN
        } else {
            f64::powi(self, n)
        }
    }
    /// NaN where undefined: below 0, and at 0 for a negative exponent (f64 gives +∞).
    fn powf(self, p: f64) -> Self {
        if self == 0.0 && p < 0.0 {
            f64::NAN
        } else {
            f64::powf(self, p)
        }
    }
    fn sign(self) -> Self {
        sign_f64(self)
    }
    fn step(self) -> Self {
        step_f64(self)
    }
    fn jump_slope(self) -> Self {
        jump_slope_f64(self)
    }
}

/// The coefficient of x^(n−k) in the k-th derivative of x^n, n(n − 1)…(n − k + 1), as a
/// constant of `S`, and the exponent n − k; `None` for the exponent where it leaves i32. The
/// arithmetic is in i64, where it cannot wrap for k ≤ 2 (in i32, n(n − 1) wraps from
/// n = 46 342 and turns a Hessian's sign); the coefficient is marked inexact beyond 2^53.
pub fn power_rule<S: Scalar>(n: i32, k: u32) -> (S, Option<i32>) {
    let n = i64::from(n);
    let coefficient: i64 = (0..i64::from(k)).map(|j| n - j).product();
    let exact = coefficient.unsigned_abs() <= 1 << 53;
    (S::constant(coefficient as f64, exact), i32::try_from(n - i64::from(k)).ok())
}

/// Σ c_k · x(r_k), left to right, one scaled addition per term (±1 without a product): the
/// term-by-term sum, where an interval's running sum cannot be trusted (an infinite bound).
#[inline]
pub fn scaled_sum<'a, S: Scalar + 'a>(terms: &[(u32, f64)], x: impl Fn(u32) -> &'a S) -> S {
    let term = |(j, c): (u32, f64)| {
        let v = *x(j);
        if c == 1.0 {
            v
        } else if c == -1.0 {
            -v
        } else {
            v.scale(c)
        }
    };
    terms[1..].iter().fold(term(terms[0]), |acc, &t| acc + term(t))
}

/// `min` that propagates NaN (f64::min would hide it, and a hidden NaN could make an
/// unsafe state look safe).
#[inline]
pub fn nan_min(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else if a < b {
        a
    } else {
        b
    }
}

/// `max` that propagates NaN.
#[inline]
pub fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else if a > b {
        a
    } else {
        b
    }
}

#[inline]
fn sign_f64(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else if x == 0.0 {
        0.0
    } else {
        f64::NAN
    }
}

#[inline]
fn jump_slope_f64(x: f64) -> f64 {
    if x == 0.0 || x.is_nan() {
        f64::NAN
    } else {
        0.0
    }
}

#[inline]
fn step_f64(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        0.0
    } else if x == 0.0 {
        0.5
    } else {
        f64::NAN
    }
}
