//! The compiled form of one or more expressions: a straight-line list of operations on
//! registers, with common subexpressions shared, run by one evaluator generic over `Scalar`.

use super::ast::{Expr, Func};
use crate::num::{Interval, Scalar};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// One instruction; operands are indices of earlier instructions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Op {
    Const {
        value: f64,
        exact: bool,
    },
    Input(u32),
    Neg(u32),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    PowI(u32, i32),
    PowF(u32, f64),
    /// Multiplication by an exact constant.
    Scale(u32, f64),
    /// Σ c_k · r_k over `terms[start..start + len]`, summed left to right: one operation for
    /// a whole weighted sum (a neuron's pre-activation).
    Linear {
        start: u32,
        len: u32,
    },
    Min(u32, u32),
    Max(u32, u32),
    Call(Func, u32),
}

#[derive(Clone, Debug)]
pub struct Tape {
    pub n_inputs: usize,
    /// The first `n_constant` operations depend on no input; they are evaluated once per
    /// `Registers` and kept.
    pub ops: Vec<Op>,
    pub n_constant: usize,
    pub outputs: Vec<u32>,
    /// The (register, coefficient) pairs of the `Linear` operations.
    pub terms: Vec<(u32, f64)>,
    id: u64,
}

static NEXT_TAPE_ID: AtomicU64 = AtomicU64::new(1);

/// Scratch registers for evaluating tapes over `S`. They remember which tape last filled
/// them, so the input-independent prefix of that tape (constants such as `sin(pi/3)`) is
/// computed once, not at every evaluation.
#[derive(Clone, Debug)]
pub struct Registers<S> {
    values: Vec<S>,
    tape: u64,
}

impl<S> Default for Registers<S> {
    fn default() -> Self {
        Registers { values: Vec::new(), tape: 0 }
    }
}

impl<S> Registers<S> {
    pub fn new() -> Self {
        Self::default()
    }

    /// Every operation's value from the last evaluation, by operation index.
    pub fn values(&self) -> &[S] {
        &self.values
    }
}

/// Hashable identity of an instruction (f64 fields by their bits).
#[derive(PartialEq, Eq, Hash)]
enum Key {
    Const(u64, bool),
    Input(u32),
    Unary(u8, u32),
    Binary(u8, u32, u32),
    PowI(u32, i32),
    PowF(u32, u64),
    Scale(u32, u64),
    Linear(Vec<(u32, u64)>),
    Call(Func, u32),
}

/// Sums with at least this many terms become one `Linear` operation.
const LINEAR_MIN_TERMS: usize = 3;

fn key_of(op: &Op) -> Key {
    match *op {
        Op::Const { value, exact } => Key::Const(value.to_bits(), exact),
        Op::Input(i) => Key::Input(i),
        Op::Neg(a) => Key::Unary(0, a),
        Op::Add(a, b) => Key::Binary(0, a.min(b), a.max(b)),
        Op::Sub(a, b) => Key::Binary(1, a, b),
        Op::Mul(a, b) => Key::Binary(2, a.min(b), a.max(b)),
        Op::Div(a, b) => Key::Binary(3, a, b),
        Op::Min(a, b) => Key::Binary(4, a.min(b), a.max(b)),
        Op::Max(a, b) => Key::Binary(5, a.min(b), a.max(b)),
        Op::PowI(a, n) => Key::PowI(a, n),
        Op::PowF(a, p) => Key::PowF(a, p.to_bits()),
        Op::Scale(a, c) => Key::Scale(a, c.to_bits()),
        Op::Linear { .. } => unreachable!("linear operations are keyed by their terms"),
        Op::Call(f, a) => Key::Call(f, a),
    }
}

struct Builder {
    ops: Vec<Op>,
    /// Per operation, whether its value is defined wherever the inputs are (`Expr::is_total`).
    total: Vec<bool>,
    /// Per operation, its enclosure where it depends on no input (the constants' folding
    /// for `total`).
    constant: Vec<Option<Interval>>,
    terms: Vec<(u32, f64)>,
    seen: HashMap<Key, u32>,
    /// Already-compiled shared subtrees, by address (an `Arc` subtree compiles once).
    nodes: HashMap<*const Expr, u32>,
}

impl Builder {
    fn push(&mut self, op: Op) -> u32 {
        let key = key_of(&op);
        if let Some(&r) = self.seen.get(&key) {
            return r;
        }
        self.append(op);
        self.seen.insert(key, self.ops.len() as u32 - 1);
        self.ops.len() as u32 - 1
    }

    /// Append `op` with what is known of it: its enclosure if it depends on no input, and
    /// whether it is total.
    fn append(&mut self, op: Op) {
        let operands = operands(&op, &self.terms);
        let constant = match op {
            Op::Input(_) => None,
            _ if operands.iter().all(|&r| self.constant[r as usize].is_some()) => {
                let value = |r: u32| self.constant[r as usize].as_ref().expect("a constant operand");
                Some(apply(&op, &self.terms, &[], value))
            }
            _ => None,
        };
        let defined_constant = constant.is_some_and(|v| !v.may_be_undefined());
        self.total.push(defined_constant || self.is_total(&op));
        self.constant.push(constant);
        self.ops.push(op);
    }

    /// Whether `op`'s value is defined wherever the inputs are, as `Expr::is_total` rules
    /// (a constant's enclosure decides the rest, in `append`).
    fn is_total(&self, op: &Op) -> bool {
        let t = |r: u32| self.total[r as usize];
        match *op {
            Op::Const { value, .. } => value.is_finite(),
            Op::Input(_) => true,
            Op::Div(a, b) => t(a) && self.constant[b as usize].is_some_and(|v| !v.contains_zero()),
            Op::PowF(..) | Op::Call(Func::Ln | Func::Sqrt | Func::Tan, _) => false,
            Op::PowI(a, n) => n >= 0 && t(a),
            Op::Neg(a) | Op::Scale(a, _) | Op::Call(_, a) => t(a),
            Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Min(a, b) | Op::Max(a, b) => t(a) && t(b),
            Op::Linear { start, len } => self.terms[start as usize..(start + len) as usize].iter().all(|&(r, _)| t(r)),
        }
    }

    fn node(&mut self, e: &Arc<Expr>) -> u32 {
        let ptr = Arc::as_ptr(e);
        if let Some(&r) = self.nodes.get(&ptr) {
            return r;
        }
        let r = self.expr(e);
        self.nodes.insert(ptr, r);
        r
    }

    fn expr(&mut self, e: &Expr) -> u32 {
        let op = match e {
            Expr::Const { value, exact } => Op::Const { value: *value, exact: *exact },
            Expr::Var(v) => Op::Input(*v as u32),
            Expr::Neg(a) => Op::Neg(self.node(a)),
            Expr::Add(a, b) | Expr::Sub(a, b) => {
                let mut terms = Vec::new();
                self.flatten(e, 1.0, &mut terms);
                let merged = merge_terms(&terms, &|r| self.total[r as usize]);
                if terms.len() >= LINEAR_MIN_TERMS || merged.len() < terms.len() {
                    return self.sum(merged);
                }
                match e {
                    Expr::Add(..) => Op::Add(self.node(a), self.node(b)),
                    _ => Op::Sub(self.node(a), self.node(b)),
                }
            }
            Expr::Mul(a, b) => match (a.exact_value(), b.exact_value()) {
                (Some(c), None) => Op::Scale(self.node(b), c),
                (None, Some(c)) => Op::Scale(self.node(a), c),
                _ => Op::Mul(self.node(a), self.node(b)),
            },
            Expr::Div(a, b) => Op::Div(self.node(a), self.node(b)),
            Expr::Min(a, b) => Op::Min(self.node(a), self.node(b)),
            Expr::Max(a, b) => Op::Max(self.node(a), self.node(b)),
            Expr::Call(f, a) => Op::Call(*f, self.node(a)),
            Expr::Pow(a, b) => return self.pow(a, b),
        };
        self.push(op)
    }

    /// The terms of a sum, as (register, coefficient), left to right.
    fn flatten(&mut self, e: &Expr, sign: f64, terms: &mut Vec<(u32, f64)>) {
        match e {
            Expr::Add(a, b) => {
                self.flatten_child(a, sign, terms);
                self.flatten_child(b, sign, terms);
            }
            Expr::Sub(a, b) => {
                self.flatten_child(a, sign, terms);
                self.flatten_child(b, -sign, terms);
            }
            _ => unreachable!("flatten starts at a sum"),
        }
    }

    fn flatten_child(&mut self, e: &Arc<Expr>, sign: f64, terms: &mut Vec<(u32, f64)>) {
        match &**e {
            Expr::Add(..) | Expr::Sub(..) => self.flatten(e, sign, terms),
            Expr::Neg(a) => self.flatten_child(a, -sign, terms),
            Expr::Mul(a, b) => match (a.exact_value(), b.exact_value()) {
                (Some(c), None) => terms.push((self.node(b), sign * c)),
                (None, Some(c)) => terms.push((self.node(a), sign * c)),
                _ => terms.push((self.node(e), sign)),
            },
            _ => terms.push((self.node(e), sign)),
        }
    }

    /// A weighted sum: 0 without terms, the operand itself for a single unit term.
    fn sum(&mut self, terms: Vec<(u32, f64)>) -> u32 {
        match terms[..] {
            [] => self.push(Op::Const { value: 0.0, exact: true }),
            [(r, 1.0)] => r,
            _ => self.push_linear(terms),
        }
    }

    fn push_linear(&mut self, terms: Vec<(u32, f64)>) -> u32 {
        let key = Key::Linear(terms.iter().map(|&(r, c)| (r, c.to_bits())).collect());
        if let Some(&r) = self.seen.get(&key) {
            return r;
        }
        let op = Op::Linear { start: self.terms.len() as u32, len: terms.len() as u32 };
        self.terms.extend(terms);
        let r = self.ops.len() as u32;
        self.append(op);
        self.seen.insert(key, r);
        r
    }

    /// Integer exponents become `PowI` (exact, sign-aware), other exact constants `PowF`
    /// (base ≥ 0), anything else `exp(b ln a)`.
    fn pow(&mut self, a: &Arc<Expr>, b: &Arc<Expr>) -> u32 {
        let base = self.node(a);
        match b.exact_value() {
            Some(p) if p.fract() == 0.0 && p.abs() <= 1.0e6 => self.push(Op::PowI(base, p as i32)),
            Some(p) => self.push(Op::PowF(base, p)),
            None => {
                let exponent = self.node(b);
                let ln = self.push(Op::Call(Func::Ln, base));
                let prod = self.push(Op::Mul(exponent, ln));
                self.push(Op::Call(Func::Exp, prod))
            }
        }
    }
}

/// The terms of a sum with repeated registers combined where the coefficients add exactly
/// (so `(x + h) - x` becomes `h`, free of the dependency that interval arithmetic would
/// otherwise pay for, and `sin(pi/3) - sin(pi/3)` is exactly 0), cancelled ones dropped,
/// first-appearance order kept. Only registers that are `total` are combined: a value
/// defined everywhere has `v - v = 0`, while `ln(y) - ln(y)` must stay undefined where
/// `ln(y)` is.
fn merge_terms(terms: &[(u32, f64)], total: &dyn Fn(u32) -> bool) -> Vec<(u32, f64)> {
    let mut merged: Vec<(u32, f64)> = Vec::with_capacity(terms.len());
    for &(r, c) in terms {
        let exact_sum = merged.iter_mut().find(|(q, a)| *q == r && total(r) && adds_exactly(*a, c));
        match exact_sum {
            Some((_, a)) => *a += c,
            None => merged.push((r, c)),
        }
    }
    merged.retain(|&(r, c)| c != 0.0 || !total(r));
    merged
}

/// Whether `a + b` is exact in f64 (Knuth's two-sum error is zero).
fn adds_exactly(a: f64, b: f64) -> bool {
    let s = a + b;
    let bb = s - a;
    let error = (a - (s - bb)) + (b - bb);
    s.is_finite() && error == 0.0
}

impl Tape {
    /// Compile `outputs`, expressions over variables `0..n_inputs`.
    pub fn compile(outputs: &[Expr], n_inputs: usize) -> Tape {
        let mut b = Builder {
            ops: Vec::new(),
            total: Vec::new(),
            constant: Vec::new(),
            terms: Vec::new(),
            seen: HashMap::new(),
            nodes: HashMap::new(),
        };
        let outs: Vec<u32> = outputs.iter().map(|e| b.expr(e)).collect();
        let tape = Tape::constants_first(n_inputs, b.ops, b.terms, outs);
        assert!(
            tape.ops.iter().all(|op| !matches!(op, Op::Input(i) if *i as usize >= n_inputs)),
            "expression uses a variable beyond the tape's {n_inputs} inputs"
        );
        tape
    }

    /// Reorder so that input-independent operations come first (a stable partition: an
    /// operation's operands still precede it).
    fn constants_first(n_inputs: usize, ops: Vec<Op>, mut terms: Vec<(u32, f64)>, outputs: Vec<u32>) -> Tape {
        let mut constant = vec![false; ops.len()];
        for (i, op) in ops.iter().enumerate() {
            constant[i] = !matches!(op, Op::Input(_)) && operands(op, &terms).iter().all(|&r| constant[r as usize]);
        }
        let order: Vec<usize> =
            (0..ops.len()).filter(|&i| constant[i]).chain((0..ops.len()).filter(|&i| !constant[i])).collect();
        let mut new_index = vec![0u32; ops.len()];
        for (new, &old) in order.iter().enumerate() {
            new_index[old] = new as u32;
        }
        let m = |r: u32| new_index[r as usize];
        let ops = order
            .iter()
            .map(|&i| match ops[i] {
                Op::Neg(a) => Op::Neg(m(a)),
                Op::Add(a, b) => Op::Add(m(a), m(b)),
                Op::Sub(a, b) => Op::Sub(m(a), m(b)),
                Op::Mul(a, b) => Op::Mul(m(a), m(b)),
                Op::Div(a, b) => Op::Div(m(a), m(b)),
                Op::Min(a, b) => Op::Min(m(a), m(b)),
                Op::Max(a, b) => Op::Max(m(a), m(b)),
                Op::PowI(a, n) => Op::PowI(m(a), n),
                Op::PowF(a, p) => Op::PowF(m(a), p),
                Op::Scale(a, c) => Op::Scale(m(a), c),
                Op::Call(f, a) => Op::Call(f, m(a)),
                op @ (Op::Const { .. } | Op::Input(_) | Op::Linear { .. }) => op,
            })
            .collect();
        for t in terms.iter_mut() {
            t.0 = m(t.0);
        }
        Tape {
            n_inputs,
            ops,
            terms,
            n_constant: constant.iter().filter(|&&c| c).count(),
            outputs: outputs.into_iter().map(m).collect(),
            id: NEXT_TAPE_ID.fetch_add(1, Ordering::Relaxed),
        }
    }

    /// Whether every operation is twice differentiable where defined (no abs, min, max, sign
    /// or step), so that a second-order Taylor form holds on any box of the domain.
    pub fn is_twice_differentiable(&self) -> bool {
        self.ops
            .iter()
            .all(|op| !matches!(op, Op::Min(..) | Op::Max(..) | Op::Call(Func::Abs | Func::Sign | Func::Step, _)))
    }

    /// Per operation, whether a nonlinear operation reads its value (a product, a quotient,
    /// a power, min, max or a function): the values whose enclosures decide how wide the
    /// later derivatives' enclosures are. Sums and scalings only add up their operands'.
    pub fn read_by_nonlinear(&self) -> Vec<bool> {
        let mut read = vec![false; self.ops.len()];
        for op in &self.ops {
            match *op {
                Op::Mul(a, b) | Op::Div(a, b) | Op::Min(a, b) | Op::Max(a, b) => {
                    read[a as usize] = true;
                    read[b as usize] = true;
                }
                Op::PowI(a, _) | Op::PowF(a, _) | Op::Call(_, a) => read[a as usize] = true,
                _ => {}
            }
        }
        read
    }

    pub fn n_outputs(&self) -> usize {
        self.outputs.len()
    }

    /// Evaluate every output into `out`.
    #[inline]
    pub fn eval<S: Scalar>(&self, inputs: &[S], regs: &mut Registers<S>, out: &mut [S]) {
        self.eval_adjusted(inputs, regs, out, |_, v| v);
    }

    /// As `eval`, passing each operation's value (but the constants' and the inputs') through
    /// `adjust`, with the operation's index, before later operations read it: the verifier
    /// tightens the enclosures over a box there (`verify::enclose`).
    #[inline]
    pub fn eval_adjusted<S: Scalar>(
        &self,
        inputs: &[S],
        regs: &mut Registers<S>,
        out: &mut [S],
        mut adjust: impl FnMut(usize, S) -> S,
    ) {
        debug_assert_eq!(inputs.len(), self.n_inputs);
        let first = if regs.tape == self.id {
            self.n_constant
        } else {
            regs.values.clear();
            regs.values.resize(self.ops.len(), S::from_f64(0.0));
            regs.tape = self.id;
            0
        };
        let values = &mut regs.values;
        // A range, not `enumerate().skip()`: the release build's overflow checks on an
        // enumeration's counter kept the interpreter's state out of registers (value data
        // took 1.3× as long).
        for (i, op) in (first..self.ops.len()).zip(&self.ops[first..]) {
            let v = apply(op, &self.terms, inputs, |j| &values[j as usize]);
            values[i] = if matches!(op, Op::Input(_) | Op::Const { .. }) { v } else { adjust(i, v) };
        }
        for (o, &i) in out.iter_mut().zip(&self.outputs) {
            *o = values[i as usize];
        }
    }

    /// Evaluate the first output, allocating scratch (convenience; not for hot loops).
    pub fn eval_one<S: Scalar>(&self, inputs: &[S]) -> S {
        self.eval_vec(inputs)[0]
    }

    /// Evaluate every output into a new vector (convenience; not for hot loops).
    pub fn eval_vec<S: Scalar>(&self, inputs: &[S]) -> Vec<S> {
        let mut regs = Registers::new();
        let mut out = vec![S::from_f64(0.0); self.outputs.len()];
        self.eval(inputs, &mut regs, &mut out);
        out
    }
}

/// The value of `op` from the tape's `inputs` and its operands' values (`value`, by
/// register): the one rule per operation that every evaluation uses.
#[inline(always)]
fn apply<'a, S: Scalar + 'a>(op: &Op, terms: &[(u32, f64)], inputs: &[S], value: impl Fn(u32) -> &'a S) -> S {
    let r = |j: &u32| *value(*j);
    match op {
        Op::Const { value, exact } => S::constant(*value, *exact),
        Op::Input(i) => inputs[*i as usize],
        Op::Neg(a) => -r(a),
        Op::Add(a, b) => r(a) + r(b),
        Op::Sub(a, b) => r(a) - r(b),
        Op::Mul(a, b) => r(a) * r(b),
        Op::Div(a, b) => r(a) / r(b),
        Op::PowI(a, n) => r(a).powi(*n),
        Op::PowF(a, p) => r(a).powf(*p),
        Op::Scale(a, c) => r(a).scale(*c),
        Op::Linear { start, len } => S::linear(&terms[*start as usize..(*start + *len) as usize], value),
        Op::Min(a, b) => r(a).min(r(b)),
        Op::Max(a, b) => r(a).max(r(b)),
        Op::Call(f, a) => call(*f, r(a)),
    }
}

/// The registers `op` reads.
fn operands(op: &Op, terms: &[(u32, f64)]) -> Vec<u32> {
    match *op {
        Op::Const { .. } | Op::Input(_) => vec![],
        Op::Neg(a) | Op::PowI(a, _) | Op::PowF(a, _) | Op::Scale(a, _) | Op::Call(_, a) => vec![a],
        Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) | Op::Div(a, b) | Op::Min(a, b) | Op::Max(a, b) => vec![a, b],
        Op::Linear { start, len } => terms[start as usize..(start + len) as usize].iter().map(|&(r, _)| r).collect(),
    }
}

#[inline]
fn call<S: Scalar>(f: Func, a: S) -> S {
    match f {
        Func::Sin => a.sin(),
        Func::Cos => a.cos(),
        Func::Tan => a.tan(),
        Func::Exp => a.exp(),
        Func::Ln => a.ln(),
        Func::Sqrt => a.sqrt(),
        Func::Tanh => a.tanh(),
        Func::Abs => a.abs(),
        Func::Sign => a.sign(),
        Func::Step => a.step(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::num::{Dual, Interval};
    use crate::problem::expr::parse;

    fn xy(name: &str) -> Option<Expr> {
        match name {
            "x" => Some(Expr::Var(0)),
            "y" => Some(Expr::Var(1)),
            _ => None,
        }
    }

    #[test]
    fn common_subexpressions_are_shared() {
        let e = parse("sin(x*y) + sin(x*y)^2 + y*x", &xy).unwrap();
        let t = Tape::compile(&[e], 2);
        let constants_first = t.ops[..t.n_constant].iter().all(|o| !matches!(o, Op::Input(_)));
        assert!(constants_first);
        let sins = t.ops.iter().filter(|o| matches!(o, Op::Call(Func::Sin, _))).count();
        let muls = t.ops.iter().filter(|o| matches!(o, Op::Mul(..))).count();
        assert_eq!((sins, muls), (1, 1));
    }

    /// In tanh(3x + y)·y + 2x, the sum inside tanh and the factors of the product are read by
    /// nonlinear operations; the sums outside and the output are not.
    #[test]
    fn the_operands_of_nonlinear_operations_are_marked() {
        let t = Tape::compile(&[parse("tanh(3*x + y)*y + 2*x", &xy).unwrap()], 2);
        let read = t.read_by_nonlinear();
        let marked = |f: &dyn Fn(&Op) -> bool| t.ops.iter().zip(&read).filter(|(o, _)| f(o)).all(|(_, &r)| r);
        assert!(marked(&|o| matches!(o, Op::Call(Func::Tanh, _))), "tanh is a factor");
        let inside = match t.ops.iter().find(|o| matches!(o, Op::Call(Func::Tanh, _))) {
            Some(Op::Call(_, a)) => *a as usize,
            _ => unreachable!("the tape has a tanh"),
        };
        assert!(read[inside], "the sum inside tanh");
        let y = t.ops.iter().position(|o| matches!(o, Op::Input(1))).unwrap();
        assert!(read[y], "y is a factor");
        assert!(!read[t.outputs[0] as usize], "nothing reads the output");
        assert_eq!(read.iter().filter(|&&r| r).count(), 3, "{:?} {read:?}", t.ops);
    }

    #[test]
    fn symbolic_derivative_matches_dual_numbers() {
        let texts = ["x^3*y - sin(x)/y", "exp(x*y) + sqrt(x) + tanh(y)^2", "x^y", "abs(x - 2*y) + max(x, y^2)"];
        for text in texts {
            let e = parse(text, &xy).unwrap();
            let grads = [e.derivative(0), e.derivative(1)];
            let (x, y) = (0.7, 1.3);
            let dual = Tape::compile(&[e], 2).eval_one(&[Dual::<f64, 2>::variable(x, 0, 2), Dual::variable(y, 1, 2)]);
            for (i, g) in grads.iter().enumerate() {
                let sym: f64 = g.eval(&[x, y]);
                assert!((sym - dual.d[i]).abs() < 1e-12, "{text}: d/d{i} {sym} vs {}", dual.d[i]);
            }
        }
    }

    #[test]
    fn interval_evaluation_encloses_point_values() {
        let e = parse("x^2 - 2*x*y + sin(3*y)/(1 + x^2)", &xy).unwrap();
        let t = Tape::compile(&[e], 2);
        let bx = [Interval::new(-1.0, 0.5), Interval::new(0.2, 0.9)];
        let enclosure = t.eval_one(&bx);
        for i in 0..=20 {
            for j in 0..=20 {
                let x = -1.0 + 1.5 * i as f64 / 20.0;
                let y = 0.2 + 0.7 * j as f64 / 20.0;
                let v: f64 = t.eval_one(&[x, y]);
                assert!(enclosure.contains(v), "{v} outside {enclosure:?}");
            }
        }
    }

    /// A simplification drops a subexpression only where it is defined everywhere: 0·ln(x),
    /// ln(x)^0 and 0/x stay undefined over a box where x may be ≤ 0, while 0·sin(x) is 0.
    #[test]
    fn simplifications_keep_what_may_be_undefined() {
        let over = |text: &str, lo: f64, hi: f64| -> Interval {
            Tape::compile(&[parse(text, &xy).unwrap()], 2).eval_one(&[Interval::new(lo, hi), Interval::point(1.0)])
        };
        for text in ["0*log(x)", "log(x)*0", "log(x)^0", "0/x", "0*sqrt(x) + y", "0*(1/x)", "(x - x)*log(x)"] {
            assert_eq!(over(text, -1.0, 1.0), Interval::ENTIRE, "{text}");
        }
        assert_eq!(over("0*log(x)", 1.0, 2.0), Interval::ZERO);
        assert_eq!(over("0*sin(x)", -1.0, 1.0), Interval::ZERO);
        assert_eq!(over("0/(1 + y^2)", -1.0, 1.0), Interval::ZERO);
        assert_eq!(over("sin(x)^0", -1.0, 1.0), Interval::point(1.0));
        assert_eq!(over("log(x) - log(x)", -2.0, -1.0), Interval::ENTIRE);
    }

    /// At the origin an expression folds to its exact value: sin(0), tanh(0) and sqrt(0)
    /// are 0, cos(0) and exp(0) are 1, and a defined value minus itself is exactly 0 even
    /// where it is an inexact constant (sin(pi/3) − sin(pi/3)), so that f(0, w) = 0 is
    /// proved exactly.
    #[test]
    fn an_expression_at_the_origin_folds_to_its_exact_value() {
        let zero = |v: usize| (v == 0).then(|| Expr::num(0.0));
        for text in [
            "sin(x + pi/3) - sin(pi/3) + y*x",
            "tanh(x)*y + sqrt(x^2) + exp(x) - cos(x)",
            "x*log(y) + sin(x)/(1 + y^2)",
            "sqrt(2)*x - x*sqrt(2)",
        ] {
            let at_origin = parse(text, &xy).unwrap().substitute(&zero);
            let v: Interval = Tape::compile(&[at_origin], 2).eval_one(&[Interval::ZERO, Interval::new(0.5, 2.0)]);
            assert_eq!(v, Interval::ZERO, "{text}");
        }
    }

    #[test]
    fn affine_dependence_is_visible_in_the_derivative() {
        let e = parse("x - 0.2*(y*x + sin(x))", &xy).unwrap();
        assert!(!e.derivative(1).depends_on(1));
        let e = parse("x*y^2", &xy).unwrap();
        assert!(e.derivative(1).depends_on(1));
    }
}
