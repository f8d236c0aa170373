//! Forward-mode dual numbers over any `Scalar`: `Dual<f64>` gives exact-in-f64 Jacobians,
//! `Dual<Interval>` gives interval Jacobians over a box (for mean-value enclosures).

use super::Scalar;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// The most partial derivatives a dual number carries (state plus disturbance dimension).
pub const DUAL_MAX: usize = 8;

/// `v + Σ d[i] ε_i`. Only the first `n` entries of `d` are in use; the rest are zero.
#[derive(Clone, Copy, Debug)]
pub struct Dual<S> {
    pub v: S,
    pub d: [S; DUAL_MAX],
    pub n: u8,
}

impl<S: Scalar> Dual<S> {
    /// The `i`-th of `n` independent variables, with value `v`.
    pub fn variable(v: S, i: usize, n: usize) -> Self {
        assert!(
            n <= DUAL_MAX && i < n,
            "dual dimension {n} exceeds {DUAL_MAX}"
        );
        let mut d = [S::from_f64(0.0); DUAL_MAX];
        d[i] = S::from_f64(1.0);
        Dual { v, d, n: n as u8 }
    }

    pub fn gradient(&self) -> &[S] {
        &self.d[..self.n as usize]
    }

    /// The value and derivative of `g(v)` given `g(v)` and `g'(v)`.
    fn chain(self, value: S, slope: S) -> Self {
        let mut d = self.d;
        for di in d.iter_mut().take(self.n as usize) {
            *di = *di * slope;
        }
        Dual {
            v: value,
            d,
            n: self.n,
        }
    }

    fn combine(self, o: Self, value: S, da: S, db: S) -> Self {
        let n = self.n.max(o.n);
        let mut d = self.d;
        for (di, oi) in d.iter_mut().zip(o.d.iter()).take(n as usize) {
            *di = *di * da + *oi * db;
        }
        Dual { v: value, d, n }
    }
}

impl<S: Scalar> Add for Dual<S> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        let n = self.n.max(o.n);
        let mut d = self.d;
        for (di, oi) in d.iter_mut().zip(o.d.iter()).take(n as usize) {
            *di = *di + *oi;
        }
        Dual {
            v: self.v + o.v,
            d,
            n,
        }
    }
}

impl<S: Scalar> Sub for Dual<S> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        let n = self.n.max(o.n);
        let mut d = self.d;
        for (di, oi) in d.iter_mut().zip(o.d.iter()).take(n as usize) {
            *di = *di - *oi;
        }
        Dual {
            v: self.v - o.v,
            d,
            n,
        }
    }
}

impl<S: Scalar> Mul for Dual<S> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        self.combine(o, self.v * o.v, o.v, self.v)
    }
}

impl<S: Scalar> Div for Dual<S> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        let inv = S::from_f64(1.0) / o.v;
        self.combine(o, q, inv, -(q * inv))
    }
}

impl<S: Scalar> Neg for Dual<S> {
    type Output = Self;
    fn neg(self) -> Self {
        self.chain(-self.v, S::from_f64(-1.0))
    }
}

impl<S: Scalar> Scalar for Dual<S> {
    fn constant(value: f64, exact: bool) -> Self {
        Dual {
            v: S::constant(value, exact),
            d: [S::from_f64(0.0); DUAL_MAX],
            n: 0,
        }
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
        let slope = if n == 0 {
            S::from_f64(0.0)
        } else {
            S::from_f64(n as f64) * self.v.powi(n - 1)
        };
        self.chain(self.v.powi(n), slope)
    }
    fn powf(self, p: f64) -> Self {
        self.chain(self.v.powf(p), S::from_f64(p) * self.v.powf(p - 1.0))
    }
    fn sign(self) -> Self {
        self.chain(self.v.sign(), S::from_f64(0.0))
    }
    fn step(self) -> Self {
        self.chain(self.v.step(), S::from_f64(0.0))
    }
}
