//! A sound interval type: every operation rounds its bounds outward, so the set of real
//! results is always contained in the computed interval. NaN never appears in a bound: an
//! operation whose result is undefined somewhere on its input returns the whole line.

use super::Scalar;
use std::f64::consts::{FRAC_PI_2, PI};
use std::ops::{Add, Div, Mul, Neg, Sub};

/// How far (in ulps) the bounds of a `libm` elementary function are widened. `libm`'s
/// routines are documented to within 1 ulp; the soundness rules (docs/design.md) ask for
/// at least 2 more.
const LIBM_WIDEN_ULPS: u32 = 4;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

#[inline]
fn down(x: f64) -> f64 {
    x.next_down()
}

#[inline]
fn up(x: f64) -> f64 {
    x.next_up()
}

fn down_n(mut x: f64, n: u32) -> f64 {
    for _ in 0..n {
        x = x.next_down();
    }
    x
}

fn up_n(mut x: f64, n: u32) -> f64 {
    for _ in 0..n {
        x = x.next_up();
    }
    x
}

impl Interval {
    pub const ENTIRE: Interval = Interval { lo: f64::NEG_INFINITY, hi: f64::INFINITY };
    pub const ZERO: Interval = Interval { lo: 0.0, hi: 0.0 };

    /// The interval `[lo, hi]`; panics on inverted or NaN bounds (a programming error).
    pub fn new(lo: f64, hi: f64) -> Self {
        assert!(lo <= hi, "inverted interval [{lo}, {hi}]");
        Interval { lo, hi }
    }

    pub fn point(x: f64) -> Self {
        if x.is_nan() {
            Self::ENTIRE
        } else {
            Interval { lo: x, hi: x }
        }
    }

    /// Bounds computed by an operation: NaN anywhere means the result is not bounded.
    fn checked(lo: f64, hi: f64) -> Self {
        if lo.is_nan() || hi.is_nan() {
            Self::ENTIRE
        } else {
            Interval { lo: lo.min(f64::MAX), hi: hi.max(f64::MIN) }
        }
    }

    /// A monotone elementary function's value at a bound, widened by `LIBM_WIDEN_ULPS`.
    /// An increasing `libm` function over the interval (evaluated once for a point).
    fn increasing(self, f: fn(f64) -> f64) -> Self {
        let a = f(self.lo);
        let b = if self.hi == self.lo { a } else { f(self.hi) };
        Interval::libm_bounds(a, b)
    }

    fn libm_bounds(lo_value: f64, hi_value: f64) -> Self {
        Self::checked(down_n(lo_value, LIBM_WIDEN_ULPS), up_n(hi_value, LIBM_WIDEN_ULPS))
    }

    pub fn width(self) -> f64 {
        up(self.hi - self.lo)
    }

    pub fn mid(self) -> f64 {
        if self.lo.is_infinite() || self.hi.is_infinite() {
            if self.lo == self.hi {
                return self.lo;
            }
            return if self.lo.is_finite() {
                self.lo
            } else if self.hi.is_finite() {
                self.hi
            } else {
                0.0
            };
        }
        let m = 0.5 * self.lo + 0.5 * self.hi;
        m.clamp(self.lo, self.hi)
    }

    pub fn contains(self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    pub fn contains_zero(self) -> bool {
        self.contains(0.0)
    }

    pub fn is_subset_of(self, other: Interval) -> bool {
        other.lo <= self.lo && self.hi <= other.hi
    }

    pub fn hull(self, other: Interval) -> Self {
        Interval { lo: self.lo.min(other.lo), hi: self.hi.max(other.hi) }
    }

    /// Intersection, or `None` if empty.
    pub fn intersect(self, other: Interval) -> Option<Self> {
        let lo = self.lo.max(other.lo);
        let hi = self.hi.min(other.hi);
        (lo <= hi).then_some(Interval { lo, hi })
    }

    fn clamp_to(self, lo: f64, hi: f64) -> Self {
        Interval { lo: self.lo.clamp(lo, hi), hi: self.hi.clamp(lo, hi) }
    }

    /// `x^n` for `x >= 0`, each multiplication rounded down (`round_up = false`) or up.
    fn pow_nonneg(x: f64, n: u32, round_up: bool) -> f64 {
        let round = |a: f64, b: f64| {
            let (lo, hi) = product_bounds(a, b);
            if round_up {
                hi
            } else {
                lo.max(0.0)
            }
        };
        let (mut result, mut base, mut k) = (1.0_f64, x, n);
        let mut first = true;
        while k > 0 {
            if k & 1 == 1 {
                result = if first { base } else { round(result, base) };
                first = false;
            }
            k >>= 1;
            if k > 0 {
                base = round(base, base);
            }
        }
        result
    }

    fn recip(self) -> Self {
        Interval::point(1.0) / self
    }
}

/// Whether `[lo, hi]` may contain a point `phase + k * period`, `k` an integer. Errs on the
/// side of "yes": the division is inexact and `phase`, `period` are rounded, so a relative
/// slack far above those errors is applied. Huge arguments therefore always answer yes.
fn may_contain_periodic(lo: f64, hi: f64, phase: f64, period: f64) -> bool {
    let a = (lo - phase) / period;
    let b = (hi - phase) / period;
    let slack = 1e-9 * (1.0 + a.abs().max(b.abs()));
    (a - slack).ceil() <= (b + slack).floor()
}

impl Interval {
    /// Exactly zero: adding it needs no rounding step.
    #[inline(always)]
    fn is_zero(self) -> bool {
        self.lo == 0.0 && self.hi == 0.0
    }
}

/// A sum with an exact zero is the other operand exactly (a derivative part that does not
/// depend on a variable; a map's terms at the origin, whose sum must stay exactly 0 for
/// f(0, w) = 0 to be proved); else rounded outward.
impl Add for Interval {
    type Output = Interval;
    #[inline(always)]
    fn add(self, o: Interval) -> Interval {
        if o.is_zero() {
            return self;
        }
        if self.is_zero() {
            return o;
        }
        Interval::checked(down(self.lo + o.lo), up(self.hi + o.hi))
    }
}

impl Sub for Interval {
    type Output = Interval;
    #[inline(always)]
    fn sub(self, o: Interval) -> Interval {
        if o.is_zero() {
            return self;
        }
        if self.is_zero() {
            return -o;
        }
        Interval::checked(down(self.lo - o.hi), up(self.hi - o.lo))
    }
}

impl Neg for Interval {
    type Output = Interval;
    fn neg(self) -> Interval {
        Interval { lo: -self.hi, hi: -self.lo }
    }
}

/// A product of two bounds. `0 * inf` is NaN, as in f64, which makes the product ENTIRE:
/// an infinite bound may belong to a value that is not defined (`ln`, `sqrt`, `/` give
/// ENTIRE outside their domains), and an exact zero must not make it defined (w·sqrt(1.5 − x)
/// with w = 0 under Scenario 1 would otherwise be 0 where it is undefined). Only a zero
/// factor gives 0 (which callers keep exact): a product of non-zero bounds that underflows
/// to 0 is returned as the smallest subnormal of its sign, so that rounding outward still
/// encloses it.
#[inline]
fn bound_mul(a: f64, b: f64) -> f64 {
    if a == 0.0 || b == 0.0 {
        return if a.is_infinite() || b.is_infinite() { f64::NAN } else { 0.0 };
    }
    let p = a * b;
    if p != 0.0 {
        p
    } else if (a < 0.0) != (b < 0.0) {
        -f64::from_bits(1)
    } else {
        f64::from_bits(1)
    }
}

impl Interval {
    /// Whether this may stand for a value that is not defined: operations outside their
    /// domain (`ln`, `sqrt`, `powf` of negatives, `/` by an interval holding 0, `tan` at a
    /// pole) give ENTIRE. Functions whose range has a finite bound (sin, cos, tanh, sign,
    /// step, exp, abs, even powers) and min/max then give ENTIRE too, as f64 gives NaN, so
    /// that no proof covers such a point (−abs(sqrt(1 − x)) < 1 would hold where x > 1).
    pub(crate) fn may_be_undefined(self) -> bool {
        self.lo == f64::NEG_INFINITY && self.hi == f64::INFINITY
    }

    /// `f(self)` where `self` is defined; ENTIRE where it may not be (`may_be_undefined`):
    /// the rule of the functions whose range is bounded.
    #[inline]
    fn where_defined(self, f: impl FnOnce(Self) -> Self) -> Self {
        if self.may_be_undefined() {
            Interval::ENTIRE
        } else {
            f(self)
        }
    }
}

impl Mul for Interval {
    type Output = Interval;
    fn mul(self, o: Interval) -> Interval {
        // Where neither factor straddles 0, the signs say which two products are the
        // bounds (the hot case: tanh' ≥ 0, points, boxes away from the origin).
        let (a, b) = (self, o);
        let sign = |x: Interval| {
            if x.lo >= 0.0 {
                1
            } else if x.hi <= 0.0 {
                -1
            } else {
                0
            }
        };
        let corners = match (sign(a), sign(b)) {
            (1, 1) => Some(((a.lo, b.lo), (a.hi, b.hi))),
            (1, -1) => Some(((a.hi, b.lo), (a.lo, b.hi))),
            (-1, 1) => Some(((a.lo, b.hi), (a.hi, b.lo))),
            (-1, -1) => Some(((a.hi, b.hi), (a.lo, b.lo))),
            _ => None,
        };
        if let Some(((x, y), (u, v))) = corners {
            return Interval::checked(product_bounds(x, y).0, product_bounds(u, v).1);
        }
        let pairs = [(self.lo, o.lo), (self.lo, o.hi), (self.hi, o.lo), (self.hi, o.hi)];
        let p = pairs.map(|(a, b)| bound_mul(a, b));
        if p.iter().any(|v| v.is_nan()) {
            return Interval::ENTIRE;
        }
        let lo = p.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        // A bound stays unrounded when every product that rounds to it is exact (zeros
        // included): rounding it outward would only lose tightness, and a point's value
        // exactly on a bound could not be decided. A product that rounds to another value
        // lies strictly beyond this one (round to nearest), so it cannot cross it.
        let exact_at = |v: f64| pairs.iter().zip(&p).all(|(&(a, b), &q)| q != v || exact_product(a, b, q));
        let lo = if exact_at(lo) { lo } else { down(lo) };
        let hi = if exact_at(hi) { hi } else { up(hi) };
        Interval::checked(lo, hi)
    }
}

/// Lower and upper bounds of the product of two bounds: the product itself when it is
/// exact, else one ulp either side of it.
#[inline]
fn product_bounds(a: f64, b: f64) -> (f64, f64) {
    let p = bound_mul(a, b);
    if exact_product(a, b, p) {
        (p, p)
    } else {
        (down(p), up(p))
    }
}

/// Significant bits of a normal f64's 53-bit significand (leading one to last one).
#[inline]
fn significant_bits(x: f64) -> u32 {
    let mantissa = (x.to_bits() & ((1u64 << 52) - 1)) | (1u64 << 52);
    53 - mantissa.trailing_zeros()
}

/// Whether `p`, the rounded product of `a` and `b`, is their exact product: a zero factor,
/// or normal factors whose significands fit together in 53 bits with a normal result (so
/// neither overflow nor underflow rounded it).
#[inline]
fn exact_product(a: f64, b: f64, p: f64) -> bool {
    a == 0.0
        || b == 0.0
        || (p.is_normal() && a.is_normal() && b.is_normal() && significant_bits(a) + significant_bits(b) <= 53)
}

impl Div for Interval {
    type Output = Interval;
    fn div(self, o: Interval) -> Interval {
        if o.contains_zero() {
            return Interval::ENTIRE;
        }
        let pairs = [(self.lo, o.lo), (self.lo, o.hi), (self.hi, o.lo), (self.hi, o.hi)];
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (a, b) in pairs {
            let q = a / b;
            if q.is_nan() {
                return Interval::ENTIRE;
            }
            // a / b = q exactly when q·b is an exact product equal to a.
            let qb = q * b;
            let (l, h) = if exact_product(q, b, qb) && qb == a { (q, q) } else { (down(q), up(q)) };
            lo = lo.min(l);
            hi = hi.max(h);
        }
        Interval::checked(lo, hi)
    }
}

/// A weighted sum of intervals in midpoint and radius (`Scalar::linear`): with m_k, r_k
/// those of operand k, the exact range of Σ c_k x_k is Σ c_k m_k ± Σ |c_k| r_k. Both sums
/// are formed in round-to-nearest, then widened by four times a bound on all their rounding
/// errors: a recursive sum of n products errs by at most about n·u·Σ|terms| plus n·η where
/// products underflow (Higham, *Accuracy and Stability of Numerical Algorithms*, §3.1), and
/// each radius by 2u relative. One pass and two outward roundings instead of a rounded
/// product and sum per term.
#[derive(Clone, Copy, Debug)]
pub struct MidRadSum {
    centre: f64,
    /// Σ |c_k m_k|, for the rounding-error bound.
    magnitude: f64,
    radius: f64,
    /// Every operand so far is exactly zero.
    all_zero: bool,
}

impl Scalar for Interval {
    fn constant(value: f64, exact: bool) -> Self {
        if exact {
            Interval::point(value)
        } else {
            // The nearest f64 is within half an ulp of the real constant.
            Interval::checked(down(value), up(value))
        }
    }

    #[inline(always)]
    fn scale(self, c: f64) -> Self {
        let ((a_lo, a_hi), (b_lo, b_hi)) = (product_bounds(self.lo, c), product_bounds(self.hi, c));
        let (lo, hi) = if c >= 0.0 { (a_lo, b_hi) } else { (b_lo, a_hi) };
        Interval::checked(lo, hi)
    }

    type Sum = MidRadSum;
    #[inline(always)]
    fn sum_start() -> MidRadSum {
        MidRadSum { centre: 0.0, magnitude: 0.0, radius: 0.0, all_zero: true }
    }
    #[inline(always)]
    fn sum_add(sum: &mut MidRadSum, c: f64, v: &Interval) {
        // An exact zero adds nothing (it is a derivative that does not depend on a variable:
        // the disturbance's parts of V(x) in a decrease, half of the network evaluations).
        if v.lo == 0.0 && v.hi == 0.0 {
            return;
        }
        sum.all_zero = false;
        let m = 0.5 * v.lo + 0.5 * v.hi;
        let r = (v.hi - m).max(m - v.lo);
        let cm = c * m;
        sum.centre += cm;
        sum.magnitude += cm.abs();
        sum.radius += c.abs() * r;
    }
    /// See `MidRadSum`; operands with an infinite bound take the term-by-term path.
    #[inline]
    fn sum_finish<'a>(sum: MidRadSum, terms: &[(u32, f64)], x: impl Fn(u32) -> &'a Interval) -> Interval {
        let MidRadSum { centre, magnitude, radius, all_zero } = sum;
        if all_zero {
            // Exact zeros stay zero (derivatives that do not depend on a variable).
            return Interval::ZERO;
        }
        let n = terms.len() as f64;
        let error = 2.0 * (n + 2.0) * f64::EPSILON * (magnitude + radius) + 4.0 * (n + 1.0) * f64::from_bits(1);
        if !(error.is_finite() && centre.is_finite()) {
            return super::scaled_sum(terms, x);
        }
        Interval::checked(down(down(centre - radius) - error), up(up(centre + radius) + error))
    }

    fn sin(self) -> Self {
        self.where_defined(|x| {
            if !(x.hi - x.lo < 2.0 * PI) {
                return Interval::new(-1.0, 1.0);
            }
            let (a, b) = (libm::sin(x.lo), libm::sin(x.hi));
            let mut r = Interval::libm_bounds(a.min(b), a.max(b));
            if may_contain_periodic(x.lo, x.hi, FRAC_PI_2, 2.0 * PI) {
                r.hi = 1.0;
            }
            if may_contain_periodic(x.lo, x.hi, -FRAC_PI_2, 2.0 * PI) {
                r.lo = -1.0;
            }
            r.clamp_to(-1.0, 1.0)
        })
    }

    fn cos(self) -> Self {
        self.where_defined(|x| {
            if !(x.hi - x.lo < 2.0 * PI) {
                return Interval::new(-1.0, 1.0);
            }
            let (a, b) = (libm::cos(x.lo), libm::cos(x.hi));
            let mut r = Interval::libm_bounds(a.min(b), a.max(b));
            if may_contain_periodic(x.lo, x.hi, 0.0, 2.0 * PI) {
                r.hi = 1.0;
            }
            if may_contain_periodic(x.lo, x.hi, PI, 2.0 * PI) {
                r.lo = -1.0;
            }
            r.clamp_to(-1.0, 1.0)
        })
    }

    fn tan(self) -> Self {
        if !(self.hi - self.lo < PI) || may_contain_periodic(self.lo, self.hi, FRAC_PI_2, PI) {
            return Interval::ENTIRE;
        }
        Interval::libm_bounds(libm::tan(self.lo), libm::tan(self.hi))
    }

    fn exp(self) -> Self {
        self.where_defined(|x| {
            let r = x.increasing(libm::exp);
            Interval { lo: r.lo.max(0.0), hi: r.hi }
        })
    }

    /// Undefined (ENTIRE) unless the whole interval is positive: ln(0) is no number, and
    /// an interval that reaches 0 holds a point where ln is undefined.
    fn ln(self) -> Self {
        if !(self.lo > 0.0) {
            return Interval::ENTIRE;
        }
        Interval::libm_bounds(libm::log(self.lo), libm::log(self.hi))
    }

    fn sqrt(self) -> Self {
        if self.lo < 0.0 {
            return Interval::ENTIRE;
        }
        let r = Interval::libm_bounds(libm::sqrt(self.lo), libm::sqrt(self.hi));
        // √0 = 0 exactly: no widening at 0.
        Interval { lo: r.lo.max(0.0), hi: if self.hi == 0.0 { 0.0 } else { r.hi } }
    }

    fn tanh(self) -> Self {
        self.where_defined(|x| x.increasing(libm::tanh).clamp_to(-1.0, 1.0))
    }

    fn abs(self) -> Self {
        self.where_defined(|x| {
            if x.lo >= 0.0 {
                x
            } else if x.hi <= 0.0 {
                -x
            } else {
                Interval { lo: 0.0, hi: (-x.lo).max(x.hi) }
            }
        })
    }

    fn min(self, o: Self) -> Self {
        self.where_defined(|a| o.where_defined(|b| Interval { lo: a.lo.min(b.lo), hi: a.hi.min(b.hi) }))
    }

    fn max(self, o: Self) -> Self {
        self.where_defined(|a| o.where_defined(|b| Interval { lo: a.lo.max(b.lo), hi: a.hi.max(b.hi) }))
    }

    /// x^n, n of either sign (a negative power is the reciprocal of the positive one, so it
    /// is undefined where the interval holds 0); x^0 = 1 where x is defined.
    fn powi(self, n: i32) -> Self {
        let power = self.pow_unsigned(n.unsigned_abs());
        if n < 0 {
            power.recip()
        } else {
            power
        }
    }

    fn powf(self, p: f64) -> Self {
        // Undefined below 0, and at 0 for a negative exponent (0^p is +∞ in f64, no number).
        if self.lo < 0.0 || (self.lo == 0.0 && p < 0.0) || !p.is_finite() {
            return Interval::ENTIRE;
        }
        let (a, b) = (libm::pow(self.lo, p), libm::pow(self.hi, p));
        let r = Interval::libm_bounds(a.min(b), a.max(b));
        Interval { lo: r.lo.max(0.0), hi: r.hi }
    }

    fn sign(self) -> Self {
        self.where_defined(|x| Interval { lo: Scalar::sign(x.lo), hi: Scalar::sign(x.hi) })
    }

    fn step(self) -> Self {
        self.where_defined(|x| {
            let lo = if x.lo > 0.0 { 1.0 } else { 0.0 };
            let hi = if x.hi >= 0.0 { 1.0 } else { 0.0 };
            Interval { lo, hi }
        })
    }

    /// 0 on an interval away from 0; the whole line on one that holds 0 (or may be undefined).
    fn jump_slope(self) -> Self {
        if self.contains_zero() || self.may_be_undefined() {
            Interval::ENTIRE
        } else {
            Interval::ZERO
        }
    }
}

impl Interval {
    /// x^k, k ≥ 0, rounded outward: 1 for k = 0 where x is defined.
    fn pow_unsigned(self, k: u32) -> Self {
        if k == 0 {
            return self.where_defined(|_| Interval::point(1.0));
        }
        let pow_signed = |v: f64, round_up: bool| {
            if v >= 0.0 {
                Interval::pow_nonneg(v, k, round_up)
            } else {
                -Interval::pow_nonneg(-v, k, !round_up)
            }
        };
        self.where_defined(|x| {
            if k % 2 == 1 {
                Interval::checked(pow_signed(x.lo, false), pow_signed(x.hi, true))
            } else {
                let m = x.abs();
                Interval::checked(Interval::pow_nonneg(m.lo, k, false), Interval::pow_nonneg(m.hi, k, true))
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_covers_the_extremes_inside_the_interval() {
        let r = Interval::new(1.0, 2.0).sin();
        assert_eq!(r.hi, 1.0);
        assert!(r.lo <= 1.0f64.sin());
        let r = Interval::new(4.0, 5.0).sin();
        assert_eq!(r.lo, -1.0);
        assert_eq!(Interval::new(0.0, 7.0).sin(), Interval::new(-1.0, 1.0));
        assert_eq!(Interval::new(-1e300, 1e300).cos(), Interval::new(-1.0, 1.0));
    }

    #[test]
    fn tan_across_a_pole_is_unbounded() {
        assert_eq!(Interval::new(1.5, 1.6).tan(), Interval::ENTIRE);
        assert!(Interval::new(-1.0, 1.0).tan().hi < 1.6);
    }

    #[test]
    fn even_powers_stay_non_negative() {
        let r = Interval::new(-2.0, 1.0).powi(2);
        assert_eq!(r.lo, 0.0);
        assert!(r.hi >= 4.0 && r.hi < 4.0001);
        let r = Interval::new(-2.0, -1.0).powi(3);
        assert!(r.lo <= -8.0 && r.hi >= -1.0 && r.hi < -0.9999);
    }

    #[test]
    fn division_by_an_interval_with_zero_is_the_whole_line() {
        assert_eq!(Interval::new(1.0, 2.0) / Interval::new(-1.0, 1.0), Interval::ENTIRE);
        assert_eq!(Interval::new(1.0, 2.0) / Interval::new(0.0, 1.0), Interval::ENTIRE);
    }

    #[test]
    fn undefined_results_never_carry_nan() {
        assert_eq!(Interval::new(-1.0, 1.0).sqrt(), Interval::ENTIRE);
        assert_eq!(Interval::new(-1.0, 1.0).ln(), Interval::ENTIRE);
        let inf = Interval::new(f64::NEG_INFINITY, f64::INFINITY);
        assert_eq!(inf * Interval::ZERO, Interval::ENTIRE);
    }

    /// Functions whose range has a finite bound, of a value that may be undefined, stay
    /// undefined (they gave [−1, 1], [0, ∞] or the like where f64 gives NaN); of a wide but
    /// bounded interval, or a half line, they stay bounded.
    #[test]
    fn bounded_functions_of_an_undefined_value_stay_undefined() {
        let undefined = Interval::new(-2.0, -1.0).ln();
        let one = Interval::point(1.0);
        let all = [
            undefined.sin(),
            undefined.cos(),
            undefined.tanh(),
            undefined.sign(),
            undefined.step(),
            undefined.min(one),
            one.max(undefined),
            undefined.exp(),
            undefined.abs(),
            undefined.powi(2),
            -undefined.abs(),
        ];
        assert!(all.iter().all(|&r| r == Interval::ENTIRE), "{all:?}");
        let wide = Interval::new(-1e300, 1e300);
        assert_eq!(wide.tanh(), Interval::new(-1.0, 1.0));
        assert_eq!(wide.sin(), Interval::new(-1.0, 1.0));
        let half_line = Interval::new(f64::NEG_INFINITY, 0.0).tanh();
        assert!(half_line.lo == -1.0 && half_line.hi < 1e-300, "{half_line:?}");
    }

    /// An exact zero times an unbounded interval is the whole line, not 0: the unbounded
    /// factor may be an undefined value (f64 gives NaN there, even times 0). Times a bounded
    /// interval, 0 stays exact, and a factor that only touches 0 keeps its bounds.
    #[test]
    fn zero_times_a_possibly_undefined_value_stays_undefined() {
        let undefined = Interval::new(-2.0, -1.0).sqrt();
        assert_eq!(Interval::ZERO * undefined, Interval::ENTIRE);
        assert_eq!(undefined * Interval::ZERO, Interval::ENTIRE);
        assert_eq!(undefined.scale(0.0), Interval::ENTIRE);
        assert_eq!(Interval::ZERO * Interval::new(1.0, f64::INFINITY), Interval::ENTIRE);
        assert_eq!(Interval::ZERO * Interval::new(-3.0, 2.0), Interval::ZERO);
        assert_eq!(Interval::new(1.0, 2.0).scale(0.0), Interval::ZERO);
        assert_eq!(Interval::new(0.0, 1.0) * Interval::new(1.0, f64::INFINITY), Interval::new(0.0, f64::INFINITY));
    }

    /// ln at 0 and a negative real power at 0 are undefined, not ±∞: an interval that
    /// reaches 0 gives the whole line; x^0 of an undefined x stays undefined; and integer
    /// powers take any exponent without overflow.
    #[test]
    fn undefined_at_a_domain_edge_is_undefined() {
        assert_eq!(Interval::new(0.0, 1.0).ln(), Interval::ENTIRE);
        assert_eq!(Interval::point(0.0).ln(), Interval::ENTIRE);
        assert!(Interval::new(1e-300, 1.0).ln().lo > -700.0);
        assert_eq!(Interval::new(0.0, 1.0).powf(-0.5), Interval::ENTIRE);
        assert_eq!(Interval::new(0.0, 4.0).powf(0.5).lo, 0.0);
        let undefined = Interval::new(-2.0, -1.0).sqrt();
        assert_eq!(undefined.powi(0), Interval::ENTIRE);
        assert_eq!(Interval::new(-2.0, 3.0).powi(0), Interval::point(1.0));
        let tiny = Interval::new(2.0, 3.0).powi(i32::MIN);
        assert!(tiny.lo <= 0.0 && 0.0 < tiny.hi && tiny.hi < 1e-300, "{tiny:?}");
        assert_eq!(Interval::new(-1.0, 1.0).powi(i32::MIN), Interval::ENTIRE);
        assert_eq!(<f64 as Scalar>::ln(0.0).to_bits(), f64::NAN.to_bits());
        assert!(<f64 as Scalar>::powf(0.0, -0.5).is_nan());
    }

    /// A jump's slope: 0 away from it, the whole line across it or where the argument may be
    /// undefined.
    #[test]
    fn a_jump_has_no_slope_bound_across_it() {
        assert_eq!(Interval::new(0.5, 1.0).jump_slope(), Interval::ZERO);
        assert_eq!(Interval::new(-1.0, 0.0).jump_slope(), Interval::ENTIRE);
        assert_eq!(Interval::new(-1.0, -1e-300).jump_slope(), Interval::ZERO);
        assert_eq!(Interval::ENTIRE.jump_slope(), Interval::ENTIRE);
    }

    #[test]
    fn inexact_constants_enclose_the_real_number() {
        let tenth = Interval::constant(0.1, false);
        assert!(tenth.lo < 0.1 && 0.1 < tenth.hi);
        assert_eq!(Interval::constant(0.5, true), Interval::point(0.5));
    }

    #[test]
    fn step_and_sign_hull_their_jumps() {
        assert_eq!(Interval::new(-1.0, 1.0).step(), Interval::new(0.0, 1.0));
        assert_eq!(Interval::new(-1.0, 1.0).sign(), Interval::new(-1.0, 1.0));
        assert_eq!(Interval::new(0.5, 1.0).step(), Interval::point(1.0));
        assert_eq!(Interval::new(-2.0, -1.0).step(), Interval::point(0.0));
    }
}
