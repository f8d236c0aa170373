//! `Pack<N>`: N f64 lanes evaluated together. Running the one generic tape evaluator over a
//! pack amortises the per-operation dispatch over N trajectories and lets the compiler
//! vectorise the arithmetic; it is how trajectories run in lockstep.
//!
//! `sin` and `cos` use a branch-free polynomial kernel that vectorises (fdlibm's minimax
//! coefficients after a three-part Cody–Waite reduction), accurate to a few ulp for
//! |x| ≤ 1e5; other arguments fall back to the scalar routine. Packs serve simulation and
//! training only — proofs use `Interval`.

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

    /// sin (`shift = 0`) or cos (`shift = 1`): x = k π/2 + r, then the quadrant k + shift
    /// picks ±sin r or ±cos r.
    #[inline(always)]
    fn sin_cos(self, shift: i64, scalar: fn(f64) -> f64) -> Self {
        if !self.0.iter().all(|x| x.abs() <= REDUCTION_LIMIT) {
            return self.map(scalar);
        }
        // Separate passes over the lanes, each simple enough to vectorise.
        let mut y = [0.0; N];
        let mut quadrant = [0i32; N];
        for i in 0..N {
            let x = self.0[i];
            // Round to nearest by the 1.5·2^52 trick: vectorises, unlike f64::round.
            let k = (x * std::f64::consts::FRAC_2_PI + ROUNDER) - ROUNDER;
            y[i] = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
            quadrant[i] = (k as i32).wrapping_add(shift as i32) & 3;
        }
        let mut r = [0.0; N];
        for i in 0..N {
            let (y, z) = (y[i], y[i] * y[i]);
            let s = y + y * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
            let c = 1.0 - 0.5 * z + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
            let base = if quadrant[i] & 1 == 0 { s } else { c };
            r[i] = if quadrant[i] & 2 == 0 { base } else { -base };
        }
        Pack(r)
    }
}

#[allow(clippy::excessive_precision)] // fdlibm's published digits, kept as published
mod coefficients {
    pub const REDUCTION_LIMIT: f64 = 1e5;
    pub const ROUNDER: f64 = 6_755_399_441_055_744.0; // 1.5 · 2^52
                                                      // π/2 split so that k·PIO2_1 and k·PIO2_2 are exact for |k| < 2^20 (fdlibm's constants).
    pub const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
    pub const PIO2_2: f64 = 6.077_100_506_303_965_976_6e-11;
    pub const PIO2_3: f64 = 2.022_266_248_711_166_455_8e-21;
    pub const S1: f64 = -1.666_666_666_666_663_243_48e-1;
    pub const S2: f64 = 8.333_333_333_322_489_461_24e-3;
    pub const S3: f64 = -1.984_126_982_985_794_931_34e-4;
    pub const S4: f64 = 2.755_731_370_707_006_767_89e-6;
    pub const S5: f64 = -2.505_076_025_340_686_341_95e-8;
    pub const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    pub const C1: f64 = 4.166_666_666_666_660_190_37e-2;
    pub const C2: f64 = -1.388_888_888_887_410_957_49e-3;
    pub const C3: f64 = 2.480_158_728_947_672_941_78e-5;
    pub const C4: f64 = -2.755_731_435_139_066_330_35e-7;
    pub const C5: f64 = 2.087_572_321_298_174_827_90e-9;
    pub const C6: f64 = -1.135_964_755_778_819_482_65e-11;
}
use coefficients::*;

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
    #[inline(always)]
    fn constant(value: f64, _exact: bool) -> Self {
        Pack::splat(value)
    }
    type Sum = Self;
    /// −0 in every lane, as `f64`'s.
    #[inline(always)]
    fn sum_start() -> Self {
        Pack::splat(-0.0)
    }
    #[inline(always)]
    fn sum_add(sum: &mut Self, c: f64, x: &Self) {
        *sum = *sum + *x * Pack::splat(c);
    }
    #[inline(always)]
    fn sum_finish<'a>(sum: Self, _: &[(u32, f64)], _: impl Fn(u32) -> &'a Self) -> Self {
        sum
    }
    #[inline]
    fn sin(self) -> Self {
        self.sin_cos(0, f64::sin)
    }
    #[inline]
    fn cos(self) -> Self {
        self.sin_cos(1, f64::cos)
    }
    fn tan(self) -> Self {
        self.map(f64::tan)
    }
    fn exp(self) -> Self {
        self.map(f64::exp)
    }
    fn ln(self) -> Self {
        self.map(<f64 as Scalar>::ln)
    }
    #[inline]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    fn tanh(self) -> Self {
        self.map(f64::tanh)
    }
    #[inline]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline]
    fn min(self, o: Self) -> Self {
        self.zip(o, super::nan_min)
    }
    #[inline]
    fn max(self, o: Self) -> Self {
        self.zip(o, super::nan_max)
    }
    /// Binary exponentiation on whole packs (vectorises; f64::powi would not).
    #[inline]
    fn powi(self, n: i32) -> Self {
        if n <= 0 {
            // Where x^n may be undefined (NaN^0, 0^−k): lane by lane, as f64 says.
            return self.map(|x| <f64 as Scalar>::powi(x, n));
        }
        let (mut result, mut base, mut k) = (Pack::splat(1.0), self, n.unsigned_abs());
        while k > 0 {
            if k & 1 == 1 {
                result = result * base;
            }
            k >>= 1;
            if k > 0 {
                base = base * base;
            }
        }
        result
    }
    fn powf(self, p: f64) -> Self {
        self.map(|a| <f64 as Scalar>::powf(a, p))
    }
    fn sign(self) -> Self {
        self.map(<f64 as Scalar>::sign)
    }
    fn step(self) -> Self {
        self.map(<f64 as Scalar>::step)
    }
    fn jump_slope(self) -> Self {
        self.map(<f64 as Scalar>::jump_slope)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn ulps(a: f64, b: f64) -> f64 {
        ((a - b).abs() / f64::EPSILON / b.abs().max(f64::MIN_POSITIVE)).max(0.0)
    }

    proptest! {
        #[test]
        fn sin_and_cos_match_libm(xs in proptest::array::uniform8(-2.0e4f64..2.0e4)) {
            let s = Pack(xs).sin();
            let c = Pack(xs).cos();
            for (i, &x) in xs.iter().enumerate() {
                // Absolute error near zeros, relative elsewhere.
                let (es, ec) = (libm::sin(x), libm::cos(x));
                prop_assert!((s.0[i] - es).abs() <= 4.0 * f64::EPSILON * es.abs().max(1e-4), "sin {} {}", x, ulps(s.0[i], es));
                prop_assert!((c.0[i] - ec).abs() <= 4.0 * f64::EPSILON * ec.abs().max(1e-4), "cos {} {}", x, ulps(c.0[i], ec));
            }
        }

        #[test]
        fn integer_powers_match_powi(x in -3.0f64..3.0, n in -6i32..9) {
            let p = Pack([x; 4]).powi(n).0[0];
            prop_assert!((p - x.powi(n)).abs() <= 1e-13 * x.powi(n).abs().max(1.0));
        }
    }

    #[test]
    fn huge_and_special_arguments_fall_back() {
        let p = Pack([1e10, f64::NAN, 0.0, -0.0]).sin();
        assert_eq!(p.0[0], 1e10f64.sin());
        assert!(p.0[1].is_nan());
        assert_eq!(p.0[2], 0.0);
    }
}
