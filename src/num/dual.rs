//! Forward-mode dual numbers over any `Scalar`: `Dual<f64>` gives exact-in-f64 Jacobians,
//! `Dual<Interval>` gives interval Jacobians over a box (for mean-value enclosures).
//! `N` is the number of partial derivatives carried; hot paths pick it to match the
//! dimension exactly (a `Dual<Interval, 2>` is 48 bytes, not 144).

use super::Scalar;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// The default (and the most the verifier supports) number of partial derivatives.
pub const DUAL_MAX: usize = 8;

/// `v + Σ d[i] ε_i`.
#[derive(Clone, Copy, Debug)]
pub struct Dual<S, const N: usize = DUAL_MAX> {
    pub v: S,
    pub d: [S; N],
}

impl<S: Scalar, const N: usize> Dual<S, N> {
    /// The `i`-th of `n ≤ N` independent variables, with value `v`.
    pub fn variable(v: S, i: usize, n: usize) -> Self {
        assert!(n <= N && i < n, "dual dimension {n} exceeds {N}");
        let mut d = [S::from_f64(0.0); N];
        d[i] = S::from_f64(1.0);
        Dual { v, d }
    }

    pub fn gradient(&self) -> &[S] {
        &self.d
    }

    /// The value and derivative of `g(v)` given `g(v)` and `g'(v)`.
    #[inline]
    fn chain(self, value: S, slope: S) -> Self {
        let mut d = self.d;
        for di in d.iter_mut() {
            *di = *di * slope;
        }
        Dual { v: value, d }
    }

    #[inline]
    fn combine(self, o: Self, value: S, da: S, db: S) -> Self {
        let mut d = self.d;
        for (di, oi) in d.iter_mut().zip(o.d.iter()) {
            *di = *di * da + *oi * db;
        }
        Dual { v: value, d }
    }
}

impl<S: Scalar, const N: usize> Add for Dual<S, N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut d = self.d;
        for (di, oi) in d.iter_mut().zip(o.d.iter()) {
            *di = *di + *oi;
        }
        Dual { v: self.v + o.v, d }
    }
}

impl<S: Scalar, const N: usize> Sub for Dual<S, N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let mut d = self.d;
        for (di, oi) in d.iter_mut().zip(o.d.iter()) {
            *di = *di - *oi;
        }
        Dual { v: self.v - o.v, d }
    }
}

impl<S: Scalar, const N: usize> Mul for Dual<S, N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        self.combine(o, self.v * o.v, o.v, self.v)
    }
}

impl<S: Scalar, const N: usize> Div for Dual<S, N> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        let inv = S::from_f64(1.0) / o.v;
        self.combine(o, q, inv, -(q * inv))
    }
}

impl<S: Scalar, const N: usize> Neg for Dual<S, N> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        let mut d = self.d;
        for di in d.iter_mut() {
            *di = -*di;
        }
        Dual { v: -self.v, d }
    }
}

impl<S: Scalar, const N: usize> Scalar for Dual<S, N> {
    fn constant(value: f64, exact: bool) -> Self {
        Dual { v: S::constant(value, exact), d: [S::from_f64(0.0); N] }
    }
    /// The value and each partial derivative are the same weighted sum of the operands'
    /// parts, all accumulated in one pass (see `Scalar::linear`).
    type Sum = Dual<S::Sum, N>;
    #[inline(always)]
    fn sum_start() -> Self::Sum {
        Dual { v: S::sum_start(), d: [S::sum_start(); N] }
    }
    #[inline(always)]
    fn sum_add(sum: &mut Self::Sum, c: f64, x: &Self) {
        // Parts by reference: copying a whole operand (400 bytes for a second-order dual of
        // dimension 4) to read one of them dominated the network's Hessians.
        S::sum_add(&mut sum.v, c, &x.v);
        for (s, d) in sum.d.iter_mut().zip(&x.d) {
            S::sum_add(s, c, d);
        }
    }
    #[inline]
    fn sum_finish<'a>(sum: Self::Sum, terms: &[(u32, f64)], x: impl Fn(u32) -> &'a Self) -> Self
    where
        Self: 'a,
    {
        let v = S::sum_finish(sum.v, terms, |j| &x(j).v);
        let d = std::array::from_fn(|i| S::sum_finish(sum.d[i], terms, |j| &x(j).d[i]));
        Dual { v, d }
    }
    #[inline(always)]
    fn scale(self, c: f64) -> Self {
        let mut d = self.d;
        for di in d.iter_mut() {
            *di = di.scale(c);
        }
        Dual { v: self.v.scale(c), d }
    }
    fn sin(self) -> Self {
        self.chain(self.v.sin(), self.v.cos())
    }
    fn cos(self) -> Self {
        self.chain(self.v.cos(), -self.v.sin())
    }
    fn tan(self) -> Self {
        let t = self.v.tan();
        self.chain(t, S::from_f64(1.0) + t * t)
    }
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e)
    }
    fn ln(self) -> Self {
        self.chain(self.v.ln(), S::from_f64(1.0) / self.v)
    }
    fn sqrt(self) -> Self {
        let r = self.v.sqrt();
        self.chain(r, S::from_f64(0.5) / r)
    }
    #[inline]
    fn tanh(self) -> Self {
        let t = self.v.tanh();
        self.chain(t, S::from_f64(1.0) - t * t)
    }
    fn abs(self) -> Self {
        self.chain(self.v.abs(), self.v.sign())
    }
    fn min(self, o: Self) -> Self {
        // min(a, b) = a + step(a - b) (b - a): the Clarke gradient at a tie is the hull.
        let s = (self.v - o.v).step();
        self.combine(o, self.v.min(o.v), S::from_f64(1.0) - s, s)
    }
    fn max(self, o: Self) -> Self {
        let s = (o.v - self.v).step();
        self.combine(o, self.v.max(o.v), S::from_f64(1.0) - s, s)
    }
    fn powi(self, n: i32) -> Self {
        self.chain(self.v.powi(n), power_slope(self.v, n, 1))
    }
    fn powf(self, p: f64) -> Self {
        self.chain(self.v.powf(p), S::from_f64(p) * self.v.powf(p - 1.0))
    }
    // A jump's slope is 0 only away from it: over an interval across it, unbounded.
    fn sign(self) -> Self {
        self.chain(self.v.sign(), self.v.jump_slope())
    }
    fn step(self) -> Self {
        self.chain(self.v.step(), self.v.jump_slope())
    }
    fn jump_slope(self) -> Self {
        self.chain(self.v.jump_slope(), self.v.jump_slope())
    }
}

/// The k-th derivative of x^n at `x` (k ≤ 2): n(n − 1)…(n − k + 1)·x^(n−k), by
/// `power_rule` (no integer arithmetic that can wrap); 0 where the coefficient is, and NaN
/// (no bound) where the exponent n − k leaves i32.
pub(super) fn power_slope<S: Scalar>(x: S, n: i32, k: u32) -> S {
    let (coefficient, exponent) = super::power_rule::<S>(n, k);
    match exponent {
        _ if (0..k as i32).contains(&n) => S::from_f64(0.0),
        Some(e) => coefficient * x.powi(e),
        None => S::from_f64(f64::NAN),
    }
}
