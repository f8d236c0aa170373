//! Interval enclosures contain the exact value: for random intervals, random points inside
//! them and every operation (and random compositions), the value computed in 256-bit
//! arithmetic (astro-float, pure Rust) lies inside the f64 interval result.

use astro_float::{BigFloat, Consts, RoundingMode};
use proptest::prelude::*;
use std::cell::RefCell;
use zubov::num::{Dual2, Interval, Scalar};
use zubov::problem::expr::{Expr, Func, Tape};

const P: usize = 256;
const RM: RoundingMode = RoundingMode::ToEven;

thread_local! {
    static CC: RefCell<Consts> = RefCell::new(Consts::new().expect("constants cache"));
}

/// The exact value of an f64. astro-float's `from_f64` misreads subnormals, so those are
/// scaled into the normal range and back by a power of two (exact both ways).
fn big(x: f64) -> BigFloat {
    if x != 0.0 && x.abs() < f64::MIN_POSITIVE {
        let scale = 2f64.powi(600);
        BigFloat::from_f64(x * scale, P).div(&BigFloat::from_f64(scale, P), P, RM)
    } else {
        BigFloat::from_f64(x, P)
    }
}

/// Exact-enough evaluation of an expression; `None` where it is undefined.
fn exact(e: &Expr, vars: &[BigFloat]) -> Option<BigFloat> {
    CC.with(|cc| exact_with(e, vars, &mut cc.borrow_mut()))
}

/// base^n for a positive base. A half-integer n as a square root times an integer power:
/// astro-float's `pow` refines its precision until it can round, which never ends where the
/// power is exact (4^0.5 = 2) and takes minutes where it is near a tie.
fn real_power(base: &BigFloat, n: f64, cc: &mut Consts) -> BigFloat {
    if (2.0 * n).fract() != 0.0 {
        return base.pow(&big(n), P, RM, cc);
    }
    let k = n.floor();
    let whole = base.powi(k.abs() as usize, P, RM);
    let whole = if k < 0.0 { big(1.0).div(&whole, P, RM) } else { whole };
    whole.mul(&base.sqrt(P, RM), P, RM)
}

fn is_finite(b: &BigFloat) -> bool {
    !(b.is_nan() || b.is_inf())
}

fn exact_with(e: &Expr, vars: &[BigFloat], cc: &mut Consts) -> Option<BigFloat> {
    let r = match e {
        Expr::Const { value, exact: true } => big(*value),
        Expr::Const { .. } => return None, // inexact literals are tested separately
        Expr::Var(v) => vars[*v].clone(),
        Expr::Neg(a) => exact_with(a, vars, cc)?.neg(),
        Expr::Add(a, b) => exact_with(a, vars, cc)?.add(&exact_with(b, vars, cc)?, P, RM),
        Expr::Sub(a, b) => exact_with(a, vars, cc)?.sub(&exact_with(b, vars, cc)?, P, RM),
        Expr::Mul(a, b) => exact_with(a, vars, cc)?.mul(&exact_with(b, vars, cc)?, P, RM),
        Expr::Div(a, b) => {
            let d = exact_with(b, vars, cc)?;
            if d.is_zero() {
                return None;
            }
            exact_with(a, vars, cc)?.div(&d, P, RM)
        }
        Expr::Pow(a, b) => {
            let base = exact_with(a, vars, cc)?;
            let n = b.exact_value()?;
            if n.fract() != 0.0 {
                // A real power: defined for a positive base, and at 0 for a positive exponent.
                return match base.cmp(&big(0.0)) {
                    Some(1) => Some(real_power(&base, n, cc)).filter(is_finite),
                    Some(0) if n > 0.0 => Some(big(0.0)),
                    _ => None,
                };
            }
            if n < 0.0 && base.is_zero() {
                return None;
            }
            let p = base.powi(n.abs() as usize, P, RM);
            if n < 0.0 {
                big(1.0).div(&p, P, RM)
            } else {
                p
            }
        }
        Expr::Min(a, b) => exact_with(a, vars, cc)?.min(&exact_with(b, vars, cc)?),
        Expr::Max(a, b) => exact_with(a, vars, cc)?.max(&exact_with(b, vars, cc)?),
        Expr::Call(f, a) => {
            let x = exact_with(a, vars, cc)?;
            let positive = x.cmp(&big(0.0)) == Some(1);
            // A huge x (a huge power of a wide interval's end) would keep astro-float's
            // argument reduction busy for minutes at an exponent in the millions: from
            // |x| ≥ 2^12 tanh x is ±1 at 256 bits and exp x lies beyond f64; sin, cos and
            // tan are computed up to |x| < 2^2048, past every f64.
            let exponent = x.exponent().unwrap_or(0);
            match f {
                Func::Tanh if exponent > 12 => big(x.cmp(&big(0.0))? as f64),
                Func::Exp if exponent > 12 => return None,
                Func::Sin | Func::Cos | Func::Tan if exponent > 2048 => return None,
                Func::Sin => x.sin(P, RM, cc),
                Func::Cos => x.cos(P, RM, cc),
                Func::Tan => x.tan(P, RM, cc),
                Func::Exp => x.exp(P, RM, cc),
                Func::Ln if positive => x.ln(P, RM, cc),
                Func::Sqrt if positive || x.is_zero() => x.sqrt(P, RM),
                Func::Tanh => x.tanh(P, RM, cc),
                Func::Abs => x.abs(),
                Func::Sign => big(x.cmp(&big(0.0))? as f64),
                Func::Step => big(0.5 * (1.0 + x.cmp(&big(0.0))? as f64)),
                _ => return None,
            }
        }
    };
    // A value beyond 2^±4096 lies far outside f64 (whose enclosures can only say infinite or
    // zero there) and would keep astro-float's transcendental functions busy for minutes in
    // whatever reads it (a huge power of a wide interval's end): not a value to test with.
    let within = r.exponent().is_none_or(|e| e.abs() <= 4096);
    (is_finite(&r) && within).then_some(r)
}

fn inside(v: &BigFloat, iv: Interval) -> bool {
    let above = iv.lo == f64::NEG_INFINITY || big(iv.lo).cmp(v).is_some_and(|c| c <= 0);
    let below = iv.hi == f64::INFINITY || v.cmp(&big(iv.hi)).is_some_and(|c| c <= 0);
    above && below
}

fn var(i: usize) -> Expr {
    Expr::Var(i)
}

/// Every single operation, on two variables.
fn single_ops() -> Vec<(&'static str, Expr)> {
    let (x, y) = (var(0), var(1));
    let call = |f: Func, e: Expr| Expr::call(f, e);
    vec![
        ("x + y", Expr::add(x.clone(), y.clone())),
        ("x - y", Expr::sub(x.clone(), y.clone())),
        ("x * y", Expr::mul(x.clone(), y.clone())),
        ("x / y", Expr::div(x.clone(), y.clone())),
        ("-x", Expr::neg(x.clone())),
        ("x^2", Expr::pow(x.clone(), Expr::num(2.0))),
        ("x^3", Expr::pow(x.clone(), Expr::num(3.0))),
        ("x^4", Expr::pow(x.clone(), Expr::num(4.0))),
        ("x^-2", Expr::pow(x.clone(), Expr::num(-2.0))),
        ("x^7", Expr::pow(x.clone(), Expr::num(7.0))),
        ("min", Expr::min(x.clone(), y.clone())),
        ("max", Expr::max(x.clone(), y.clone())),
        ("sin", call(Func::Sin, x.clone())),
        ("cos", call(Func::Cos, x.clone())),
        ("tan", call(Func::Tan, x.clone())),
        ("exp", call(Func::Exp, x.clone())),
        ("log", call(Func::Ln, x.clone())),
        ("sqrt", call(Func::Sqrt, x.clone())),
        ("tanh", call(Func::Tanh, x.clone())),
        ("abs", call(Func::Abs, x.clone())),
    ]
}

/// An interval from two f64 and a point inside it from a fraction.
fn interval_and_point(a: f64, b: f64, t: f64) -> (Interval, f64) {
    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
    let p = (lo + (hi - lo) * t).clamp(lo, hi);
    (Interval::new(lo, hi), p)
}

fn check_containment(e: &Expr, boxes: &[(Interval, f64)]) -> Result<(), TestCaseError> {
    let tape = Tape::compile(std::slice::from_ref(e), boxes.len());
    let ivs: Vec<Interval> = boxes.iter().map(|b| b.0).collect();
    let enclosure: Interval = tape.eval_one(&ivs);
    prop_assert!(!enclosure.lo.is_nan() && !enclosure.hi.is_nan());
    let point: Vec<BigFloat> = boxes.iter().map(|b| big(b.1)).collect();
    if let Some(v) = exact(e, &point) {
        prop_assert!(inside(&v, enclosure), "{e}: exact {v} outside {enclosure:?} at {:?}", boxes);
    }
    Ok(())
}

/// Wide ranges of magnitude, and dyadic numbers of few significant bits (up to 27, so that
/// products of two sit on both sides of the 53 bits that decide whether they are exact).
fn wide_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        -4.0f64..4.0,
        -1e3f64..1e3,
        -1e-3f64..1e-3,
        (-60.0f64..60.0).prop_map(f64::exp),
        (-4096i64..4096, -12i32..12).prop_map(|(k, e)| k as f64 * 2f64.powi(e)),
        (-(1i64 << 27)..(1i64 << 27)).prop_map(|k| k as f64 / (1u64 << 24) as f64),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(600))]

    #[test]
    fn every_operation_encloses_the_exact_value(
        a in wide_f64(), b in wide_f64(), c in wide_f64(), d in wide_f64(),
        s in 0.0f64..=1.0, t in 0.0f64..=1.0,
    ) {
        let bx = [interval_and_point(a, b, s), interval_and_point(c, d, t)];
        for (_, e) in single_ops() {
            check_containment(&e, &bx)?;
        }
        // Points: the degenerate interval of the point itself.
        let pts = [(Interval::point(bx[0].1), bx[0].1), (Interval::point(bx[1].1), bx[1].1)];
        for (_, e) in single_ops() {
            check_containment(&e, &pts)?;
        }
    }

    #[test]
    fn random_compositions_enclose_the_exact_value(
        e in expr_strategy(),
        a in -3.0f64..3.0, b in -3.0f64..3.0, c in -3.0f64..3.0, d in -3.0f64..3.0,
        s in 0.0f64..=1.0, t in 0.0f64..=1.0,
    ) {
        let bx = [interval_and_point(a, b, s), interval_and_point(c, d, t)];
        check_containment(&e, &bx)?;
    }

    #[test]
    fn dual_interval_jacobians_enclose_point_derivatives(
        e in expr_strategy(),
        a in -2.0f64..2.0, b in -2.0f64..2.0, s in 0.0f64..=1.0,
    ) {
        use zubov::num::Dual;
        let (iv, p) = interval_and_point(a, b, s);
        let tape = Tape::compile(&[e.derivative(0)], 2);
        let dtape = Tape::compile(&[e], 2);
        let y = Interval::point(0.5);
        let encl = dtape.eval_one(&[Dual::<Interval, 2>::variable(iv, 0, 2), Dual::variable(y, 1, 2)]).d[0];
        let point: f64 = tape.eval_one(&[p, 0.5]);
        if point.is_finite() {
            // f64 is not exact, so compare with a relative slack; soundness of the interval
            // parts themselves is covered by the tests above.
            let slack = 1e-9 * (1.0 + point.abs());
            prop_assert!(encl.lo - slack <= point && point <= encl.hi + slack, "{point} outside {encl:?}");
        }
    }
}

proptest! {
    /// `Dual2<Interval>` over a box: its Hessian encloses the symbolic second derivatives at
    /// points of the box, and its value and gradient are bit for bit `Dual<Interval>`'s.
    #[test]
    fn dual2_interval_hessians_enclose_point_second_derivatives(
        e in expr_strategy(),
        a in -2.0f64..2.0, b in -2.0f64..2.0, c in -2.0f64..2.0, d in -2.0f64..2.0,
        s in 0.0f64..=1.0, t in 0.0f64..=1.0,
    ) {
        use zubov::num::{Dual, Dual2};
        let tape = Tape::compile(std::slice::from_ref(&e), 2);
        if !tape.is_twice_differentiable() {
            return Ok(());
        }
        let ((x, px), (y, py)) = (interval_and_point(a, b, s), interval_and_point(c, d, t));
        let second = tape.eval_one(&[Dual2::<Interval, 2>::variable(x, 0, 2), Dual2::variable(y, 1, 2)]);
        let first = tape.eval_one(&[Dual::<Interval, 2>::variable(x, 0, 2), Dual::variable(y, 1, 2)]);
        prop_assert_eq!(second.v, first.v);
        prop_assert_eq!(second.g, first.d);
        for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            let exact: f64 = Tape::compile(&[e.derivative(i).derivative(j)], 2).eval_one(&[px, py]);
            let encl = second.hessian(i, j);
            if exact.is_finite() {
                // As for the Jacobians: f64 is not exact, so a relative slack.
                let slack = 1e-9 * (1.0 + exact.abs());
                prop_assert!(encl.lo - slack <= exact && exact <= encl.hi + slack, "H{i}{j}: {exact} outside {encl:?}");
            }
        }
    }
}

/// Σ c_k x_k as an expression (the tape makes one `Linear` operation of it).
fn weighted_sum(coefficients: &[f64]) -> Expr {
    let terms = coefficients.iter().enumerate().map(|(k, &c)| Expr::mul(Expr::num(c), var(k)));
    terms.reduce(Expr::add).expect("at least one term")
}

/// Coefficients and interval bounds over many magnitudes, tiny ones included (products that
/// underflow), and exact zeros.
fn coefficient() -> impl Strategy<Value = f64> {
    prop_oneof![wide_f64(), Just(0.0), Just(1.0), Just(-1.0), (-1e-300f64..1e-300), (-1e-160f64..1e-160)]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// The midpoint–radius `Linear` enclosure contains the exact weighted sum at points of the
    /// box (corners included, where the extremes are), and is as tight as the term-by-term
    /// sum up to its a-priori rounding bound (a few n·u·Σ|c_k x_k|).
    #[test]
    fn weighted_sums_enclose_the_exact_value_and_stay_tight(
        terms in prop::collection::vec((coefficient(), coefficient(), coefficient(), 0.0f64..=1.0, any::<bool>()), 3..40),
    ) {
        let coefficients: Vec<f64> = terms.iter().map(|t| t.0).collect();
        let e = weighted_sum(&coefficients);
        let mut bx: Vec<(Interval, f64)> = terms.iter().map(|t| interval_and_point(t.1, t.2, t.3)).collect();
        check_containment(&e, &bx)?;
        // A corner: each variable at the end its coefficient pushes up.
        for (b, t) in bx.iter_mut().zip(&terms) {
            b.1 = if (t.0 >= 0.0) == t.4 { b.0.hi } else { b.0.lo };
        }
        check_containment(&e, &bx)?;
        let ivs: Vec<Interval> = bx.iter().map(|b| b.0).collect();
        let tape = Tape::compile(&[e], ivs.len());
        let fast: Interval = tape.eval_one(&ivs);
        let products: Vec<Interval> = ivs.iter().zip(&coefficients).map(|(x, &c)| x.scale(c)).collect();
        let slow = products[1..].iter().fold(products[0], |a, &b| a + b);
        let magnitude: f64 = ivs.iter().zip(&coefficients).map(|(x, c)| c.abs() * x.lo.abs().max(x.hi.abs())).sum();
        let slack = 8.0 * (ivs.len() as f64 + 2.0) * f64::EPSILON * magnitude + 1e-300;
        prop_assert!(fast.lo >= slow.lo - slack && fast.hi <= slow.hi + slack, "{fast:?} looser than {slow:?}");
        parts_sum_as_intervals_do(&tape, &ivs)?;
    }
}

/// A second-order dual number's weighted sum, all parts in one pass, gives each part bit for
/// bit the interval weighted sum of that part of the operands (operands whose parts are
/// rotations of `ivs`, with exact zeros: a part no operand has, and parts every other
/// operand has).
fn parts_sum_as_intervals_do(tape: &Tape, ivs: &[Interval]) -> Result<(), TestCaseError> {
    let n = ivs.len();
    let part = |shift: usize, every_other: bool| -> Vec<Interval> {
        (0..n).map(|k| if every_other && k % 2 == 1 { Interval::ZERO } else { ivs[(k + shift) % n] }).collect()
    };
    let (value, g0, h00, h01, h11) = (part(0, false), part(1, false), part(2, true), part(3, false), part(4, true));
    let operands: Vec<Dual2<Interval, 2>> = (0..n)
        .map(|k| Dual2 { v: value[k], g: [g0[k], Interval::ZERO], h: [[h00[k], h01[k]], [Interval::ZERO, h11[k]]] })
        .collect();
    let sum: Dual2<Interval, 2> = tape.eval_one(&operands);
    let alone = |inputs: &[Interval]| -> Interval { tape.eval_one(inputs) };
    let same = |a: Interval, b: Interval| a.lo.to_bits() == b.lo.to_bits() && a.hi.to_bits() == b.hi.to_bits();
    for (name, got, want) in [
        ("value", sum.v, alone(&value)),
        ("g0", sum.g[0], alone(&g0)),
        // (Exactly zero: a `Linear` operation and an addition of exact zeros alike.)
        ("g1", sum.g[1], alone(&vec![Interval::ZERO; n])),
        ("h00", sum.h[0][0], alone(&h00)),
        ("h01", sum.h[0][1], alone(&h01)),
        ("h11", sum.h[1][1], alone(&h11)),
    ] {
        prop_assert!(same(got, want), "{name}: {got:?} against {want:?}");
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Every enclosure form of the verifier (natural, mean-value, both, second-order Taylor)
    /// contains the exact value of random expressions at points of random boxes, and so
    /// does each form over a sub-box around the point from the derivatives bounded over
    /// the whole box (as the checker bounds them once for a subtree of leaves).
    #[test]
    fn every_enclosure_form_contains_the_exact_value(
        e in expr_strategy(),
        a in -2.0f64..2.0, b in -2.0f64..2.0, c in -2.0f64..2.0, d in -2.0f64..2.0,
        s in 0.0f64..=1.0, t in 0.0f64..=1.0,
        shrink in proptest::array::uniform4(0.0f64..=1.0),
    ) {
        check_evaluator_forms(&e, [interval_and_point(a, b, s), interval_and_point(c, d, t)], shrink)?;
    }

    /// The same for expressions of the awkward operations (`awkward_expr_strategy`) over
    /// boxes across their jumps, kinks, poles and domain edges (`awkward_interval`).
    #[test]
    fn every_enclosure_form_contains_the_exact_value_of_awkward_expressions(
        e in awkward_expr_strategy(),
        bx in proptest::array::uniform2(awkward_interval()),
        t in proptest::array::uniform2(fraction()),
        shrink in proptest::array::uniform4(0.0f64..=1.0),
    ) {
        check_evaluator_forms(&e, [(bx[0], at(bx[0], t[0])), (bx[1], at(bx[1], t[1]))], shrink)?;
    }
}

/// Every enclosure form of the verifier's `Evaluator` over the box `bx` (each interval with
/// a point of it) contains the exact value of `e` at the point, and so does each form over a
/// sub-box around the point (each side moved towards it by a fraction of `shrink`) from the
/// derivatives bounded over the whole box.
fn check_evaluator_forms(e: &Expr, bx: [(Interval, f64); 2], shrink: [f64; 4]) -> Result<(), TestCaseError> {
    use zubov::verify::{Atom, Condition, ConditionSpec, Enclosure, Evaluator, Functions};
    let names = |v: usize| ["x", "y"][v].to_string();
    let spec = ConditionSpec {
        name: "enclosure".into(),
        variables: vec!["x".into(), "y".into()],
        domain: bx.iter().map(|(iv, _)| [iv.lo, iv.hi]).collect(),
        premise: vec![],
        conclusion: vec![Atom::at_most(e.to_text(&names), 0.0, false)],
    };
    let Ok(cond) = Condition::compile(spec, &Functions::default()) else { return Ok(()) };
    let point: Vec<BigFloat> = bx.iter().map(|b| big(b.1)).collect();
    let Some(v) = exact(e, &point) else { return Ok(()) };
    let ivs: Vec<Interval> = bx.iter().map(|b| b.0).collect();
    let sub: Vec<Interval> = bx
        .iter()
        .zip(shrink.chunks(2))
        .map(|(&(iv, p), f)| Interval::new(iv.lo + f[0] * (p - iv.lo), p + f[1] * (iv.hi - p)))
        .collect();
    for mode in [Enclosure::Natural, Enclosure::MeanValue, Enclosure::Both, Enclosure::SecondOrder] {
        let mut ev = Evaluator::<2>::new(&cond, mode);
        let enclosure = ev.enclose(&ivs)[0];
        prop_assert!(inside(&v, enclosure), "{mode:?}: {e}: exact {v} outside {enclosure:?} at {bx:?}");
        let within = ev.enclose_within(&ivs, &sub)[0];
        prop_assert!(inside(&v, within), "{mode:?}: {e}: exact {v} outside {within:?} on {sub:?} in {bx:?}");
    }
    Ok(())
}

/// Random expressions of the awkward operations (`awkward_ops`) and the usual ones, whose
/// values may be huge, tiny or undefined: every such value must still be enclosed.
fn awkward_expr_strategy() -> impl Strategy<Value = Expr> {
    let leaf = prop_oneof![Just(var(0)), Just(var(1)), (-8i32..8).prop_map(|k| Expr::num(k as f64 * 0.25))];
    let call = |f: Func| move |a: Expr| Expr::call(f, a);
    leaf.prop_recursive(3, 16, 2, move |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Expr::add(a, b)),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Expr::mul(a, b)),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Expr::div(a, b)),
            (inner.clone(), prop_oneof![Just(-3.0), Just(0.5), Just(-0.5), Just(2.5), Just(46342.0), Just(50000.0)])
                .prop_map(|(a, p)| Expr::pow(a, Expr::num(p))),
            inner.clone().prop_map(call(Func::Step)),
            inner.clone().prop_map(call(Func::Sign)),
            inner.clone().prop_map(call(Func::Abs)),
            inner.clone().prop_map(call(Func::Ln)),
            inner.clone().prop_map(call(Func::Sqrt)),
            inner.clone().prop_map(call(Func::Tan)),
            inner.clone().prop_map(call(Func::Tanh)),
            inner.clone().prop_map(call(Func::Sin)),
            (inner.clone(), inner).prop_map(|(a, b)| Expr::min(a, b)),
        ]
    })
}

/// Random expressions over x (var 0) and y (var 1), kept in ranges where f64 does not
/// overflow so that the comparison is meaningful.
fn expr_strategy() -> impl Strategy<Value = Expr> {
    let leaf = prop_oneof![Just(var(0)), Just(var(1)), (-8i32..8).prop_map(|k| Expr::num(k as f64 * 0.25)),];
    leaf.prop_recursive(4, 24, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Expr::add(a, b)),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Expr::sub(a, b)),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Expr::mul(a, b)),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| Expr::div(a, b)),
            (inner.clone(), -2i32..4).prop_map(|(a, n)| Expr::pow(a, Expr::num(n as f64))),
            inner.clone().prop_map(|a| Expr::call(Func::Sin, a)),
            inner.clone().prop_map(|a| Expr::call(Func::Cos, a)),
            inner.clone().prop_map(|a| Expr::call(Func::Tanh, a)),
            inner.clone().prop_map(|a| Expr::call(Func::Exp, Expr::call(Func::Tanh, a))),
            inner.clone().prop_map(|a| Expr::call(Func::Sqrt, Expr::call(Func::Abs, a))),
            inner.clone().prop_map(|a| Expr::call(Func::Ln, Expr::add(Expr::num(1.0), Expr::pow(a, Expr::num(2.0))))),
            (inner.clone(), inner).prop_map(|(a, b)| Expr::max(a, b)),
        ]
    })
}

#[test]
fn inexact_literals_enclose_the_decimal_number() {
    CC.with(|cc| {
        let cc = &mut cc.borrow_mut();
        for text in ["0.1", "0.2", "9.81", "1e-7", "0.8660253882408142", "3.3333"] {
            let (v, exact) = zubov::problem::expr::parse_literal(text).unwrap();
            assert!(!exact, "{text}");
            let iv = Interval::constant(v, exact);
            let real = BigFloat::parse(text, astro_float::Radix::Dec, P, RM, cc);
            assert!(inside(&real, iv), "{text}");
        }
        let pi = cc.pi(P, RM);
        assert!(inside(&pi, Interval::constant(std::f64::consts::PI, false)));
    });
}

#[test]
fn products_that_underflow_are_not_taken_for_exact_zeros() {
    // 4.2e-301 × 1.6e-301 ≈ 6.7e-602 rounds to 0 in f64; the upper bound must stay above it.
    let x = Interval::new(-1.0, 1.6e-301);
    assert!(x.scale(4.2e-301).hi > 0.0);
    assert!((x * Interval::point(4.2e-301)).hi > 0.0);
    assert!((Interval::point(-1e-300) * Interval::new(1e-300, 2e-300)).lo < 0.0);
    // A zero factor still gives an exact zero.
    assert_eq!(Interval::ZERO.scale(3.0), Interval::ZERO);
    assert_eq!(Interval::new(0.0, 1.0) * Interval::new(0.0, 2.0), Interval::new(0.0, 2.0));
}

#[test]
fn exact_operations_give_exact_bounds_and_inexact_ones_are_rounded_outward() {
    // A point exactly on a strict bound (x3 = 1 for x3² < 1) can only be refuted when the
    // evaluation there is exact.
    assert_eq!(Interval::point(1.0).powi(2), Interval::point(1.0));
    assert_eq!(Interval::point(-0.75) * Interval::point(0.5), Interval::point(-0.375));
    assert_eq!(Interval::point(3.0) / Interval::point(4.0), Interval::point(0.75));
    assert_eq!(Interval::point(1.5).scale(-2.0), Interval::point(-3.0));
    // 0.1 · 3 and 1 / 3 are not representable: the bounds straddle the rounded result.
    let p = Interval::point(0.1) * Interval::point(3.0);
    assert!(p.lo < 0.1 * 3.0 && 0.1 * 3.0 < p.hi, "{p:?}");
    let q = Interval::point(1.0) / Interval::point(3.0);
    assert!(q.lo < 1.0 / 3.0 && 1.0 / 3.0 < q.hi, "{q:?}");
    let s = Interval::point(1.0 + f64::EPSILON).powi(2);
    assert!(s.lo < s.hi, "(1 + u)² needs 105 bits: {s:?}");
    // Products whose significands need more than 53 bits together are inexact.
    let wide = Interval::point(1.0 + f64::EPSILON) * Interval::point(1.0 + 2.0 * f64::EPSILON);
    assert!(wide.lo < wide.hi, "{wide:?}");
}

/// The operations at the places where they misbehave, on two variables: jumps (step,
/// sign), kinks (abs, min, max), poles (1/x, tan, negative powers), domain edges (ln,
/// sqrt, real powers at 0) and exponents whose second derivative's coefficient n(n − 1)
/// does not fit in 32 bits (n ≥ 46 342).
fn awkward_ops() -> Vec<(&'static str, Expr)> {
    let (x, y) = (var(0), var(1));
    let call = |f: Func, e: Expr| Expr::call(f, e);
    let pow = |p: f64| Expr::pow(x.clone(), Expr::num(p));
    let mut ops = single_ops();
    ops.extend([
        ("step", call(Func::Step, x.clone())),
        ("sign", call(Func::Sign, x.clone())),
        (
            "step(x) - step(x - y)",
            Expr::sub(call(Func::Step, x.clone()), call(Func::Step, Expr::sub(x.clone(), y.clone()))),
        ),
        ("sign(x)*y", Expr::mul(call(Func::Sign, x.clone()), y.clone())),
        ("x^46342", pow(46342.0)),
        ("x^46343", pow(46343.0)),
        ("x^50000", pow(50000.0)),
        ("x^1000000", pow(1e6)),
        ("x^-7", pow(-7.0)),
        ("x^0.5", pow(0.5)),
        ("x^-0.5", pow(-0.5)),
        ("x^2.5", pow(2.5)),
        ("1/x", Expr::div(Expr::one(), x.clone())),
        ("y*log(x)", Expr::mul(y.clone(), call(Func::Ln, x.clone()))),
    ]);
    // The networks' activations, as the verifier encloses them (kinks at 0 for the ReLUs and
    // inside softplus's abs), of x and of a pre-activation x − y.
    use zubov::nn::Activation;
    let activations = [
        Activation::Relu,
        Activation::LeakyRelu(0.01),
        Activation::LeakyRelu(0.5),
        Activation::Sigmoid,
        Activation::Softplus,
        Activation::Identity,
    ];
    for a in activations {
        ops.push((a.name(), a.expr(x.clone())));
        ops.push((a.name(), a.expr(Expr::sub(x.clone(), y.clone()))));
    }
    ops
}

/// An interval where the operations misbehave: around a special point (0: jumps, kinks,
/// poles and domain edges; ±π/2 and 3π/2: poles of tan; ±1: where huge powers turn), on one
/// side of it or across it, with widths from 1e-300 to 1e3 (0 included: touching it);
/// or anywhere (`wide_f64`).
fn awkward_interval() -> impl Strategy<Value = Interval> {
    use std::f64::consts::FRAC_PI_2;
    let special =
        prop_oneof![Just(0.0), Just(FRAC_PI_2), Just(-FRAC_PI_2), Just(3.0 * FRAC_PI_2), Just(1.0), Just(-1.0)];
    let width = || prop_oneof![Just(0.0), (-300.0f64..3.0).prop_map(|e| 10f64.powf(e))];
    prop_oneof![
        3 => (special, width(), width()).prop_map(|(s, a, b)| Interval::new(s - a, s + b)),
        1 => (wide_f64(), wide_f64()).prop_map(|(a, b)| Interval::new(a.min(b), a.max(b))),
    ]
}

/// A point of `iv` from a fraction (0 and 1 are the ends).
fn at(iv: Interval, t: f64) -> f64 {
    (iv.lo + (iv.hi - iv.lo) * t).clamp(iv.lo, iv.hi)
}

fn fraction() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), Just(1.0), Just(0.5), 0.0f64..=1.0]
}

/// The three forms of `e` over the box `bx`, at the point `y` from any centre `c` of the
/// box, contain the exact value f(y): the natural enclosure; the mean-value form
/// f(c) + J(B)·(y − c) with J(B) from `Dual<Interval>` over the box; and the second-order
/// form f(c) + ∇f(c)·(y − c) + ½ (y − c)ᵀ H(B) (y − c) with H(B) from `Dual2<Interval>`.
fn check_every_form(name: &str, e: &Expr, bx: [Interval; 2], y: [f64; 2], c: [f64; 2]) -> Result<(), TestCaseError> {
    use zubov::num::Dual;
    let Some(v) = exact(e, &[big(y[0]), big(y[1])]) else { return Ok(()) };
    let tape = Tape::compile(std::slice::from_ref(e), 2);
    let natural: Interval = tape.eval_one(&bx);
    prop_assert!(inside(&v, natural), "{name}: natural: exact {v} outside {natural:?} at y = {y:?} in {bx:?}");
    let point = |x: f64| Interval::point(x);
    let over_box: Dual<Interval, 2> = tape.eval_one(&[Dual::variable(bx[0], 0, 2), Dual::variable(bx[1], 1, 2)]);
    let at_c: Dual<Interval, 2> =
        tape.eval_one(&[Dual::variable(point(c[0]), 0, 2), Dual::variable(point(c[1]), 1, 2)]);
    let delta = [point(y[0]) - point(c[0]), point(y[1]) - point(c[1])];
    let mean_value = at_c.v + over_box.d[0] * delta[0] + over_box.d[1] * delta[1];
    prop_assert!(
        inside(&v, mean_value),
        "{name}: mean value: exact {v} outside {mean_value:?} at y = {y:?} from c = {c:?} in {bx:?} (J = {:?})",
        over_box.d
    );
    let h: Dual2<Interval, 2> = tape.eval_one(&[Dual2::variable(bx[0], 0, 2), Dual2::variable(bx[1], 1, 2)]);
    let second_order = at_c.v
        + at_c.d[0] * delta[0]
        + at_c.d[1] * delta[1]
        + h.hessian(0, 0).scale(0.5) * delta[0].powi(2)
        + h.hessian(1, 1).scale(0.5) * delta[1].powi(2)
        + h.hessian(0, 1) * (delta[0] * delta[1]);
    prop_assert!(
        inside(&v, second_order),
        "{name}: second order: exact {v} outside {second_order:?} at y = {y:?} from c = {c:?} in {bx:?} (H = {:?})",
        h.h
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// Every operation of the tape, in every `Scalar` form the verifier builds on, contains
    /// the exact value (astro-float) at random points of random boxes, the boxes placed
    /// across jumps, kinks, poles and domain edges, with huge and tiny widths and huge
    /// exponents among the operations.
    #[test]
    fn every_form_of_every_operation_contains_the_exact_value(
        bx in proptest::array::uniform2(awkward_interval()),
        ty in proptest::array::uniform2(fraction()),
        tc in proptest::array::uniform2(fraction()),
    ) {
        let y = [at(bx[0], ty[0]), at(bx[1], ty[1])];
        let c = [at(bx[0], tc[0]), at(bx[1], tc[1])];
        for (name, e) in awkward_ops() {
            check_every_form(name, &e, bx, y, c)?;
        }
    }
}
