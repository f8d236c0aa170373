//! Expression trees. Constructors simplify the trivial cases (`x*1`, `x+0`, folding of
//! small exact integers) so that symbolic derivatives stay small and affine-ness in a
//! variable can be read off the derivative.

// `Expr::add` and friends are simplifying constructors (`x + 0 → x`), not operator
// overloads; they are passed around as `fn(Expr, Expr) -> Expr`.
#![allow(clippy::should_implement_trait)]

use std::collections::HashMap;
use std::fmt;
use std::sync::Arc;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Func {
    Sin,
    Cos,
    Tan,
    Exp,
    Ln,
    Sqrt,
    Tanh,
    Abs,
    Sign,
    Step,
}

impl Func {
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Exp => "exp",
            Func::Ln => "log",
            Func::Sqrt => "sqrt",
            Func::Tanh => "tanh",
            Func::Abs => "abs",
            Func::Sign => "sign",
            Func::Step => "step",
        }
    }
}

/// An expression over numbered variables. Subtrees are shared (`Arc`), so substitution and
/// differentiation do not copy whole trees.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    /// A real constant: its nearest f64 and whether that f64 is the constant exactly.
    Const {
        value: f64,
        exact: bool,
    },
    Var(usize),
    Neg(Arc<Expr>),
    Add(Arc<Expr>, Arc<Expr>),
    Sub(Arc<Expr>, Arc<Expr>),
    Mul(Arc<Expr>, Arc<Expr>),
    Div(Arc<Expr>, Arc<Expr>),
    Pow(Arc<Expr>, Arc<Expr>),
    Min(Arc<Expr>, Arc<Expr>),
    Max(Arc<Expr>, Arc<Expr>),
    Call(Func, Arc<Expr>),
}

/// Exact integers up to this size are folded as constants.
const FOLD_LIMIT: f64 = 9.0e15;

impl Expr {
    pub fn num(value: f64) -> Expr {
        Expr::Const { value, exact: true }
    }

    pub fn zero() -> Expr {
        Expr::num(0.0)
    }

    pub fn one() -> Expr {
        Expr::num(1.0)
    }

    /// The value of an exact constant.
    pub fn exact_value(&self) -> Option<f64> {
        match self {
            Expr::Const { value, exact: true } => Some(*value),
            _ => None,
        }
    }

    fn is_value(&self, v: f64) -> bool {
        self.exact_value() == Some(v)
    }

    fn exact_int(&self) -> Option<f64> {
        self.exact_value().filter(|v| v.fract() == 0.0 && v.abs() <= FOLD_LIMIT)
    }

    fn fold(a: &Expr, b: &Expr, op: impl Fn(f64, f64) -> f64) -> Option<Expr> {
        let r = op(a.exact_int()?, b.exact_int()?);
        (r.abs() <= FOLD_LIMIT).then(|| Expr::num(r))
    }

    pub fn neg(a: Expr) -> Expr {
        match a {
            Expr::Const { value, exact } => Expr::Const { value: -value, exact },
            Expr::Neg(inner) => (*inner).clone(),
            other => Expr::Neg(Arc::new(other)),
        }
    }

    pub fn add(a: Expr, b: Expr) -> Expr {
        if a.is_value(0.0) {
            return b;
        }
        if b.is_value(0.0) {
            return a;
        }
        if let Some(c) = Expr::fold(&a, &b, |x, y| x + y) {
            return c;
        }
        if let Expr::Neg(nb) = &b {
            return Expr::Sub(Arc::new(a), nb.clone());
        }
        Expr::Add(Arc::new(a), Arc::new(b))
    }

    pub fn sub(a: Expr, b: Expr) -> Expr {
        if b.is_value(0.0) {
            return a;
        }
        if a.is_value(0.0) {
            return Expr::neg(b);
        }
        if let Some(c) = Expr::fold(&a, &b, |x, y| x - y) {
            return c;
        }
        if let Expr::Neg(nb) = &b {
            return Expr::Add(Arc::new(a), nb.clone());
        }
        Expr::Sub(Arc::new(a), Arc::new(b))
    }

    pub fn mul(a: Expr, b: Expr) -> Expr {
        // 0·e is 0 only where e is defined: an undefined factor keeps the product undefined.
        if (a.is_value(0.0) && b.is_total()) || (b.is_value(0.0) && a.is_total()) {
            return Expr::zero();
        }
        if a.is_value(1.0) {
            return b;
        }
        if b.is_value(1.0) {
            return a;
        }
        if a.is_value(-1.0) {
            return Expr::neg(b);
        }
        if b.is_value(-1.0) {
            return Expr::neg(a);
        }
        if let Some(c) = Expr::fold(&a, &b, |x, y| x * y) {
            return c;
        }
        Expr::Mul(Arc::new(a), Arc::new(b))
    }

    pub fn div(a: Expr, b: Expr) -> Expr {
        // 0/b is 0 only where b ≠ 0: known for a non-zero constant alone.
        if a.is_value(0.0) && b.is_nonzero_constant() {
            return Expr::zero();
        }
        if b.is_value(1.0) {
            return a;
        }
        Expr::Div(Arc::new(a), Arc::new(b))
    }

    pub fn pow(a: Expr, b: Expr) -> Expr {
        if b.is_value(0.0) && a.is_total() {
            return Expr::one();
        }
        if b.is_value(1.0) {
            return a;
        }
        if let (Some(x), Some(n)) = (a.exact_int(), b.exact_int()) {
            if (0.0..=64.0).contains(&n) {
                let r = x.powi(n as i32);
                if r.abs() <= FOLD_LIMIT {
                    return Expr::num(r);
                }
            }
        }
        Expr::Pow(Arc::new(a), Arc::new(b))
    }

    pub fn min(a: Expr, b: Expr) -> Expr {
        Expr::Min(Arc::new(a), Arc::new(b))
    }

    pub fn max(a: Expr, b: Expr) -> Expr {
        Expr::Max(Arc::new(a), Arc::new(b))
    }

    pub fn call(f: Func, a: Expr) -> Expr {
        match a.exact_value().and_then(|v| Expr::exact_call(f, v)) {
            Some(r) => Expr::num(r),
            None => Expr::Call(f, Arc::new(a)),
        }
    }

    /// f(v) where it is exactly an f64 (sin 0 = 0, cos 0 = 1, ln 1 = 0, a step's value, …),
    /// so that an expression at the origin folds to its exact value (the equilibrium
    /// f(0, w) = 0 is proved exactly, not up to the rounding of sin(0)).
    fn exact_call(f: Func, v: f64) -> Option<f64> {
        use crate::num::Scalar;
        match (f, v) {
            (Func::Sign, _) => Some(v.sign()),
            (Func::Step, _) => Some(v.step()),
            (Func::Abs, _) => Some(v.abs()),
            (Func::Sin | Func::Tan | Func::Tanh | Func::Sqrt, 0.0) => Some(0.0),
            (Func::Cos | Func::Exp, 0.0) => Some(1.0),
            (Func::Sqrt | Func::Ln, 1.0) => Some(if f == Func::Sqrt { 1.0 } else { 0.0 }),
            _ => None,
        }
    }

    /// Whether the expression is defined for every real value of its variables. A
    /// simplification may drop a subexpression (0·e → 0, e^0 → 1) only where it is total,
    /// since an undefined e makes the whole undefined. Total: variables, finite constants,
    /// and what the total operations (+, −, ·, min, max, non-negative integer powers, and
    /// the functions but ln, sqrt and tan) make of total operands; a division by a constant
    /// that interval arithmetic shows non-zero; and any variable-free expression that it
    /// shows defined (`pi/3`, `sqrt(2)`). Shared subtrees are visited once.
    pub fn is_total(&self) -> bool {
        fn total(e: &Expr, seen: &mut HashMap<*const Expr, bool>) -> bool {
            let mut child = |a: &Arc<Expr>| match seen.get(&Arc::as_ptr(a)) {
                Some(&t) => t,
                None => {
                    let t = total(a, seen);
                    seen.insert(Arc::as_ptr(a), t);
                    t
                }
            };
            match e {
                Expr::Const { value, .. } => value.is_finite(),
                Expr::Var(_) => true,
                Expr::Div(a, b) => child(a) && b.is_nonzero_constant(),
                Expr::Call(Func::Ln | Func::Sqrt | Func::Tan, _) => e.is_defined_constant(),
                Expr::Pow(a, b) if b.exact_value().is_some_and(|p| p.fract() == 0.0 && p >= 0.0) => child(a),
                Expr::Pow(..) => e.is_defined_constant(),
                Expr::Neg(a) | Expr::Call(_, a) => child(a),
                Expr::Add(a, b) | Expr::Sub(a, b) | Expr::Mul(a, b) | Expr::Min(a, b) | Expr::Max(a, b) => {
                    child(a) && child(b)
                }
            }
        }
        total(self, &mut HashMap::new())
    }

    /// A variable-free expression whose interval enclosure shows it defined.
    pub fn is_defined_constant(&self) -> bool {
        !self.any_var(&|_| true) && !self.eval::<crate::num::Interval>(&[]).may_be_undefined()
    }

    /// A variable-free expression whose interval enclosure excludes 0.
    pub fn is_nonzero_constant(&self) -> bool {
        !self.any_var(&|_| true) && !self.eval::<crate::num::Interval>(&[]).contains_zero()
    }

    /// Whether variable `var` occurs in the expression.
    pub fn depends_on(&self, var: usize) -> bool {
        self.any_var(&|v| v == var)
    }

    /// Whether any variable satisfying `pred` occurs.
    pub fn any_var(&self, pred: &dyn Fn(usize) -> bool) -> bool {
        match self {
            Expr::Const { .. } => false,
            Expr::Var(v) => pred(*v),
            Expr::Neg(a) | Expr::Call(_, a) => a.any_var(pred),
            Expr::Add(a, b)
            | Expr::Sub(a, b)
            | Expr::Mul(a, b)
            | Expr::Div(a, b)
            | Expr::Pow(a, b)
            | Expr::Min(a, b)
            | Expr::Max(a, b) => a.any_var(pred) || b.any_var(pred),
        }
    }

    /// Replace every variable `v` by `f(v)` (a variable it maps to itself stays).
    pub fn substitute(&self, f: &dyn Fn(usize) -> Option<Expr>) -> Expr {
        self.substitute_shared(f, &mut HashMap::new())
    }

    /// `substitute` visiting each shared subtree once (networks are DAGs: every neuron feeds
    /// the whole next layer).
    fn substitute_shared(&self, f: &dyn Fn(usize) -> Option<Expr>, memo: &mut HashMap<*const Expr, Expr>) -> Expr {
        fn child(e: &Arc<Expr>, f: &dyn Fn(usize) -> Option<Expr>, memo: &mut HashMap<*const Expr, Expr>) -> Expr {
            if let Some(r) = memo.get(&Arc::as_ptr(e)) {
                return r.clone();
            }
            let r = e.substitute_shared(f, memo);
            memo.insert(Arc::as_ptr(e), r.clone());
            r
        }
        let mut bin = |a: &Arc<Expr>, b: &Arc<Expr>, k: fn(Expr, Expr) -> Expr| {
            let x = child(a, f, memo);
            k(x, child(b, f, memo))
        };
        match self {
            Expr::Const { .. } => self.clone(),
            Expr::Var(v) => f(*v).unwrap_or_else(|| self.clone()),
            Expr::Neg(a) => Expr::neg(child(a, f, memo)),
            Expr::Call(func, a) => Expr::call(*func, child(a, f, memo)),
            Expr::Add(a, b) => bin(a, b, Expr::add),
            Expr::Sub(a, b) => bin(a, b, Expr::sub),
            Expr::Mul(a, b) => bin(a, b, Expr::mul),
            Expr::Div(a, b) => bin(a, b, Expr::div),
            Expr::Pow(a, b) => bin(a, b, Expr::pow),
            Expr::Min(a, b) => bin(a, b, Expr::min),
            Expr::Max(a, b) => bin(a, b, Expr::max),
        }
    }

    /// The symbolic partial derivative with respect to variable `var`. Non-smooth functions
    /// get their Clarke derivatives (`abs' = sign`, `min`/`max` through `step`), which keep
    /// interval mean-value enclosures sound.
    pub fn derivative(&self, var: usize) -> Expr {
        if !self.depends_on(var) {
            return Expr::zero();
        }
        let d = |e: &Arc<Expr>| e.derivative(var);
        let c = |e: &Arc<Expr>| (**e).clone();
        match self {
            Expr::Const { .. } => Expr::zero(),
            Expr::Var(_) => Expr::one(),
            Expr::Neg(a) => Expr::neg(d(a)),
            Expr::Add(a, b) => Expr::add(d(a), d(b)),
            Expr::Sub(a, b) => Expr::sub(d(a), d(b)),
            Expr::Mul(a, b) => Expr::add(Expr::mul(d(a), c(b)), Expr::mul(c(a), d(b))),
            Expr::Div(a, b) => {
                // (a/b)' = a'/b - a b' / b^2
                let first = Expr::div(d(a), c(b));
                let second = Expr::div(Expr::mul(c(a), d(b)), Expr::pow(c(b), Expr::num(2.0)));
                Expr::sub(first, second)
            }
            Expr::Pow(a, b) if !b.depends_on(var) => {
                // (a^b)' = b a^(b-1) a'
                let exponent = Expr::sub(c(b), Expr::one());
                Expr::mul(Expr::mul(c(b), Expr::pow(c(a), exponent)), d(a))
            }
            Expr::Pow(a, b) => {
                // a^b = exp(b ln a): (a^b)' = a^b (b' ln a + b a' / a)
                let ln_a = Expr::call(Func::Ln, c(a));
                let inner = Expr::add(Expr::mul(d(b), ln_a), Expr::div(Expr::mul(c(b), d(a)), c(a)));
                Expr::mul(self.clone(), inner)
            }
            Expr::Min(a, b) => {
                let s = Expr::call(Func::Step, Expr::sub(c(a), c(b)));
                Expr::add(d(a), Expr::mul(s, Expr::sub(d(b), d(a))))
            }
            Expr::Max(a, b) => {
                let s = Expr::call(Func::Step, Expr::sub(c(b), c(a)));
                Expr::add(d(a), Expr::mul(s, Expr::sub(d(b), d(a))))
            }
            Expr::Call(f, a) => Expr::mul(Expr::call_slope(*f, c(a)), d(a)),
        }
    }

    /// g'(a) for an elementary function g.
    fn call_slope(f: Func, a: Expr) -> Expr {
        let g = || Expr::call(f, a.clone());
        match f {
            Func::Sin => Expr::call(Func::Cos, a),
            Func::Cos => Expr::neg(Expr::call(Func::Sin, a)),
            Func::Tan => Expr::add(Expr::one(), Expr::pow(g(), Expr::num(2.0))),
            Func::Exp => g(),
            Func::Ln => Expr::div(Expr::one(), a),
            Func::Sqrt => Expr::div(Expr::num(0.5), g()),
            Func::Tanh => Expr::sub(Expr::one(), Expr::pow(g(), Expr::num(2.0))),
            Func::Abs => Expr::call(Func::Sign, a),
            Func::Sign | Func::Step => Expr::zero(),
        }
    }

    /// Evaluate over any scalar by walking the tree (tests and one-off uses; the tape is the
    /// fast path).
    pub fn eval<S: crate::num::Scalar>(&self, vars: &[S]) -> S {
        Tape::compile(std::slice::from_ref(self), vars.len()).eval_one(vars)
    }
}

use super::tape::Tape;

/// Binding strength of the printed forms, loosest first.
#[derive(Clone, Copy, PartialEq, PartialOrd)]
enum Prec {
    Sum,
    Product,
    Unary,
    Power,
    Atom,
}

impl Expr {
    /// Text in the expression language that parses back to the same expression (variables
    /// named by `name`; exact constants written with all their digits).
    pub fn to_text(&self, name: &dyn Fn(usize) -> String) -> String {
        self.text_at(name).0
    }

    fn text_at(&self, name: &dyn Fn(usize) -> String) -> (String, Prec) {
        let wrap = |e: &Expr, min: Prec| {
            let (t, p) = e.text_at(name);
            if p < min {
                format!("({t})")
            } else {
                t
            }
        };
        match self {
            Expr::Const { value, exact } => {
                let t = if *exact { super::literal::exact_literal(*value) } else { format!("{value:?}") };
                if t.starts_with('-') {
                    (format!("({t})"), Prec::Atom)
                } else {
                    (t, Prec::Atom)
                }
            }
            Expr::Var(v) => (name(*v), Prec::Atom),
            Expr::Neg(a) => (format!("-{}", wrap(a, Prec::Unary)), Prec::Unary),
            Expr::Add(a, b) => (format!("{} + {}", wrap(a, Prec::Sum), wrap(b, Prec::Product)), Prec::Sum),
            Expr::Sub(a, b) => (format!("{} - {}", wrap(a, Prec::Sum), wrap(b, Prec::Product)), Prec::Sum),
            Expr::Mul(a, b) => (format!("{}*{}", wrap(a, Prec::Product), wrap(b, Prec::Unary)), Prec::Product),
            Expr::Div(a, b) => (format!("{}/{}", wrap(a, Prec::Product), wrap(b, Prec::Unary)), Prec::Product),
            Expr::Pow(a, b) => (format!("{}^{}", wrap(a, Prec::Atom), wrap(b, Prec::Atom)), Prec::Power),
            Expr::Min(a, b) => (format!("min({}, {})", a.to_text(name), b.to_text(name)), Prec::Atom),
            Expr::Max(a, b) => (format!("max({}, {})", a.to_text(name), b.to_text(name)), Prec::Atom),
            Expr::Call(f, a) => (format!("{}({})", f.name(), a.to_text(name)), Prec::Atom),
        }
    }
}

impl fmt::Display for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Expr::Const { value, .. } => write!(f, "{value:?}"),
            Expr::Var(v) => write!(f, "v{v}"),
            Expr::Neg(a) => write!(f, "(-{a})"),
            Expr::Add(a, b) => write!(f, "({a} + {b})"),
            Expr::Sub(a, b) => write!(f, "({a} - {b})"),
            Expr::Mul(a, b) => write!(f, "({a} * {b})"),
            Expr::Div(a, b) => write!(f, "({a} / {b})"),
            Expr::Pow(a, b) => write!(f, "({a} ^ {b})"),
            Expr::Min(a, b) => write!(f, "min({a}, {b})"),
            Expr::Max(a, b) => write!(f, "max({a}, {b})"),
            Expr::Call(func, a) => write!(f, "{}({a})", func.name()),
        }
    }
}
