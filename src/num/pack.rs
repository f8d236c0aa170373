//! `Pack<N>`: N f64 lanes evaluated together. Running the one generic tape evaluator over a
//! pack amortises the per-operation dispatch over N trajectories and lets the compiler
//! vectorise the arithmetic; it is how trajectories run in lockstep.

use super::Scalar;
use std::ops::{Add, Div, Mul, Neg, Sub};

#[derive(Clone, Copy, Debug)]
pub struct Pack<const N: usize>(pub [f64; N]);

impl<const N: usize> Pack<N> {
    pub fn splat(v: f64) -> Self {
        Pack([v; N])
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut r = self.0;
        for v in r.iter_mut() {
            *v = f(*v);
        }
        Pack(r)
    }

    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut r = self.0;
        for (v, w) in r.iter_mut().zip(o.0.iter()) {
            *v = f(*v, *w);
        }
        Pack(r)
    }
}

macro_rules! lanewise_binary {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for Pack<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}

lanewise_binary!(Add, add, +);
lanewise_binary!(Sub, sub, -);
lanewise_binary!(Mul, mul, *);
lanewise_binary!(Div, div, /);

impl<const N: usize> Neg for Pack<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl<const N: usize> Scalar for Pack<N> {
    fn constant(value: f64, _exact: bool) -> Self {
        Pack::splat(value)
    }
    fn sin(self) -> Self {
        self.map(f64::sin)
    }
    fn cos(self) -> Self {
        self.map(f64::cos)
    }
    fn tan(self) -> Self {
        self.map(f64::tan)
    }
    fn exp(self) -> Self {
        self.map(f64::exp)
    }
    fn ln(self) -> Self {
        self.map(f64::ln)
    }
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    fn tanh(self) -> Self {
        self.map(f64::tanh)
    }
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    fn min(self, o: Self) -> Self {
        self.zip(o, super::nan_min)
    }
    fn max(self, o: Self) -> Self {
        self.zip(o, super::nan_max)
    }
    fn powi(self, n: i32) -> Self {
        self.map(|a| a.powi(n))
    }
    fn powf(self, p: f64) -> Self {
        self.map(|a| a.powf(p))
    }
    fn sign(self) -> Self {
        self.map(<f64 as Scalar>::sign)
    }
    fn step(self) -> Self {
        self.map(<f64 as Scalar>::step)
    }
}
