//! Second-order dual numbers: a value, its gradient and its Hessian, propagated together.
//! `Dual2<Interval>` over a box encloses the Hessian there, for the verifier's second-order
//! Taylor form. A `Dual<Dual<S>>` would compute the same derivatives, but it carries the
//! gradient twice and every mixed partial twice: (N + 1)² parts where 1 + N + N(N + 1)/2
//! are distinct, and 81 products of parts for one product at N = 4 where this type takes 45.
//!
//! The value and gradient follow `Dual`'s formulas operation for operation, so they are bit
//! for bit what a first-order `Dual` evaluation computes (the verifier relies on it).

use super::dual::power_slope;
use super::{Dual, Scalar};
use std::ops::{Add, Div, Mul, Neg, Sub};

/// `v + Σ g[i] ε_i + Σ_{i ≤ j} h[i][j] ε_i ε_j`-like: `h[i][j]` for `i ≤ j` is ∂²/∂x_i∂x_j;
/// the entries below the diagonal are not maintained (zero unless stated otherwise).
#[derive(Clone, Copy, Debug)]
pub struct Dual2<S, const N: usize> {
    pub v: S,
    pub g: [S; N],
    pub h: [[S; N]; N],
}

impl<S: Scalar, const N: usize> Dual2<S, N> {
    /// The `i`-th of `n ≤ N` independent variables, with value `v`.
    pub fn variable(v: S, i: usize, n: usize) -> Self {
        assert!(n <= N && i < n, "dual dimension {n} exceeds {N}");
        let mut x = Self::constant(v);
        x.g[i] = S::from_f64(1.0);
        x
    }

    fn constant(v: S) -> Self {
        let zero = S::from_f64(0.0);
        Dual2 { v, g: [zero; N], h: [[zero; N]; N] }
    }

    /// The value and gradient as a first-order dual number.
    pub fn first_order(&self) -> Dual<S, N> {
        Dual { v: self.v, d: self.g }
    }

    /// ∂²/∂x_i∂x_j, either order.
    pub fn hessian(&self, i: usize, j: usize) -> S {
        self.h[i.min(j)][i.max(j)]
    }

    /// `g(u)` from g(v), g'(v) and g''(v): ∇ = g'·∇u (as `Dual::chain`), H = g'·H_u + g''·∇u∇uᵀ.
    #[inline]
    fn chain(self, value: S, slope: S, curvature: S) -> Self {
        let mut out = Self::constant(value);
        for i in 0..N {
            out.g[i] = self.g[i] * slope;
            // ∇u_i² is a square: its enclosure stays non-negative.
            out.h[i][i] = self.h[i][i] * slope + self.g[i].powi(2) * curvature;
            for j in i + 1..N {
                out.h[i][j] = self.h[i][j] * slope + (self.g[i] * self.g[j]) * curvature;
            }
        }
        out
    }

    /// Every part through `f`, the Hessian's upper triangle only.
    #[inline(always)]
    fn map(self, f: impl Fn(S) -> S) -> Self {
        let mut out = Self::constant(f(self.v));
        for i in 0..N {
            out.g[i] = f(self.g[i]);
            for j in i..N {
                out.h[i][j] = f(self.h[i][j]);
            }
        }
        out
    }

    /// Every part of `self` and `o` through `f`, the Hessian's upper triangle only.
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(S, S) -> S) -> Self {
        let mut out = Self::constant(f(self.v, o.v));
        for i in 0..N {
            out.g[i] = f(self.g[i], o.g[i]);
            for j in i..N {
                out.h[i][j] = f(self.h[i][j], o.h[i][j]);
            }
        }
        out
    }

    /// Where a function has no second derivative (abs, min, max, sign, step): the value and
    /// gradient as `Dual` computes them, and a Hessian of NaN (for intervals: the whole
    /// line), which no enclosure can use to prove anything. (The verifier takes the second-order form only on tapes without such
    /// operations; this keeps a misuse from proving what it should not.)
    fn without_hessian(first: Dual<S, N>) -> Self {
        let nan = S::from_f64(f64::NAN);
        Dual2 { v: first.v, g: first.d, h: [[nan; N]; N] }
    }
}

impl<S: Scalar, const N: usize> Add for Dual2<S, N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.zip(o, |a, b| a + b)
    }
}

impl<S: Scalar, const N: usize> Sub for Dual2<S, N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.zip(o, |a, b| a - b)
    }
}

impl<S: Scalar, const N: usize> Neg for Dual2<S, N> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl<S: Scalar, const N: usize> Mul for Dual2<S, N> {
    type Output = Self;
    /// (ab)_ij = a_ij b + b_ij a + a_i b_j + a_j b_i; the gradient as `Dual::mul`.
    #[inline]
    fn mul(self, o: Self) -> Self {
        let mut out = Self::constant(self.v * o.v);
        for i in 0..N {
            out.g[i] = self.g[i] * o.v + o.g[i] * self.v;
            for j in i..N {
                let cross =
                    if i == j { (self.g[i] * o.g[i]).scale(2.0) } else { self.g[i] * o.g[j] + self.g[j] * o.g[i] };
                out.h[i][j] = self.h[i][j] * o.v + o.h[i][j] * self.v + cross;
            }
        }
        out
    }
}

impl<S: Scalar, const N: usize> Div for Dual2<S, N> {
    type Output = Self;
    /// q = a/b with the gradient as `Dual::div`, and the Hessian from differentiating
    /// q·b = a twice: q_ij = (a_ij − q_i b_j − q_j b_i − q b_ij) / b.
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        let inv = S::from_f64(1.0) / o.v;
        let minus_q_inv = -(q * inv);
        let mut out = Self::constant(q);
        for i in 0..N {
            out.g[i] = self.g[i] * inv + o.g[i] * minus_q_inv;
        }
        for i in 0..N {
            for j in i..N {
                let cross = if i == j { (out.g[i] * o.g[i]).scale(2.0) } else { out.g[i] * o.g[j] + out.g[j] * o.g[i] };
                out.h[i][j] = (self.h[i][j] - cross - q * o.h[i][j]) * inv;
            }
        }
        out
    }
}

impl<S: Scalar, const N: usize> Scalar for Dual2<S, N> {
    fn constant(value: f64, exact: bool) -> Self {
        Self::constant(S::constant(value, exact))
    }
    /// Every part is the same weighted sum of the operands' parts, all accumulated in one
    /// pass (see `Scalar::linear`); the Hessian's upper triangle only.
    type Sum = Dual2<S::Sum, N>;
    #[inline(always)]
    fn sum_start() -> Self::Sum {
        let zero = S::sum_start();
        Dual2 { v: zero, g: [zero; N], h: [[zero; N]; N] }
    }
    #[inline(always)]
    fn sum_add(sum: &mut Self::Sum, c: f64, x: &Self) {
        S::sum_add(&mut sum.v, c, &x.v);
        for i in 0..N {
            S::sum_add(&mut sum.g[i], c, &x.g[i]);
            for k in i..N {
                S::sum_add(&mut sum.h[i][k], c, &x.h[i][k]);
            }
        }
    }
    #[inline]
    fn sum_finish<'a>(sum: Self::Sum, terms: &[(u32, f64)], x: impl Fn(u32) -> &'a Self) -> Self
    where
        Self: 'a,
    {
        let mut out = Self::constant(S::sum_finish(sum.v, terms, |j| &x(j).v));
        for i in 0..N {
            out.g[i] = S::sum_finish(sum.g[i], terms, |j| &x(j).g[i]);
            for k in i..N {
                out.h[i][k] = S::sum_finish(sum.h[i][k], terms, |j| &x(j).h[i][k]);
            }
        }
        out
    }
    #[inline(always)]
    fn scale(self, c: f64) -> Self {
        self.map(|a| a.scale(c))
    }
    fn sin(self) -> Self {
        let (s, c) = (self.v.sin(), self.v.cos());
        self.chain(s, c, -s)
    }
    fn cos(self) -> Self {
        let (s, c) = (self.v.sin(), self.v.cos());
        self.chain(c, -s, -c)
    }
    fn tan(self) -> Self {
        let t = self.v.tan();
        let slope = S::from_f64(1.0) + t * t;
        self.chain(t, slope, (t * slope).scale(2.0))
    }
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e, e)
    }
    fn ln(self) -> Self {
        let inv = S::from_f64(1.0) / self.v;
        self.chain(self.v.ln(), inv, -inv.powi(2))
    }
    fn sqrt(self) -> Self {
        let r = self.v.sqrt();
        let slope = S::from_f64(0.5) / r;
        // (½ v^(−½))' = −¼ v^(−3/2) = −slope / (2v).
        self.chain(r, slope, -(slope / self.v).scale(0.5))
    }
    #[inline]
    fn tanh(self) -> Self {
        let t = self.v.tanh();
        let slope = S::from_f64(1.0) - t * t;
        self.chain(t, slope, (t * slope).scale(-2.0))
    }
    fn powi(self, n: i32) -> Self {
        let (slope, curvature) = (power_slope(self.v, n, 1), power_slope(self.v, n, 2));
        self.chain(self.v.powi(n), slope, curvature)
    }
    fn powf(self, p: f64) -> Self {
        let slope = S::from_f64(p) * self.v.powf(p - 1.0);
        // p − 1 and p − 2 are taken to be exact, as `Dual::powf` takes p − 1.
        let curvature = S::from_f64(p) * S::from_f64(p - 1.0) * self.v.powf(p - 2.0);
        self.chain(self.v.powf(p), slope, curvature)
    }
    fn abs(self) -> Self {
        Self::without_hessian(self.first_order().abs())
    }
    fn min(self, o: Self) -> Self {
        Self::without_hessian(self.first_order().min(o.first_order()))
    }
    fn max(self, o: Self) -> Self {
        Self::without_hessian(self.first_order().max(o.first_order()))
    }
    fn sign(self) -> Self {
        Self::without_hessian(self.first_order().sign())
    }
    fn step(self) -> Self {
        Self::without_hessian(self.first_order().step())
    }
    fn jump_slope(self) -> Self {
        Self::without_hessian(self.first_order().jump_slope())
    }
}
