//! From the parsed file to a validated `Problem`. Every mistake a user can make in a file is
//! reported as `file:line: plain sentence` — never a panic, never ignored.

use super::control::{self, Control, ControlGain};
use super::expr::{parse, parse_literal, Expr};
use super::spec::*;
use super::{
    AlphaScale, DoaSettings, Embedding, GammaMode, Initial, Lemma, LevelSettings, Problem, Refine, Restarts,
    SignalKind, SizeLines, TrainSettings, ValueSettings,
};
use crate::num::Interval;
use std::collections::HashMap;
use std::fmt;
use std::ops::Range;
use toml::Spanned;

#[derive(Debug, Clone, PartialEq)]
pub struct ProblemError {
    pub file: String,
    /// The line the error is at, from 1; 0 where it concerns the whole file (it cannot be read).
    pub line: usize,
    pub message: String,
}

impl fmt::Display for ProblemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            0 => write!(f, "{}: {}", self.file, self.message),
            line => write!(f, "{}:{line}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for ProblemError {}

pub type Result<T> = std::result::Result<T, ProblemError>;

/// Names reserved by the expression language.
const RESERVED: &[&str] =
    &["pi", "e", "nu", "sin", "cos", "tan", "exp", "log", "ln", "sqrt", "tanh", "abs", "min", "max", "norm2"];

pub(crate) struct Ctx<'a> {
    pub file: &'a str,
    pub src: &'a str,
}

impl Ctx<'_> {
    pub fn line(&self, offset: usize) -> usize {
        let end = offset.min(self.src.len());
        1 + self.src.as_bytes()[..end].iter().filter(|&&b| b == b'\n').count()
    }

    pub fn error(&self, span: Range<usize>, message: impl Into<String>) -> ProblemError {
        ProblemError { file: self.file.to_string(), line: self.line(span.start), message: message.into() }
    }

    pub fn fail<T>(&self, span: Range<usize>, message: impl Into<String>) -> Result<T> {
        Err(self.error(span, message))
    }
}

/// Which names an expression may use, and what they stand for.
struct Scope<'a> {
    names: &'a HashMap<String, Expr>,
    allowed: &'a dyn Fn(&Expr) -> Option<&'static str>,
}

impl Problem {
    /// Load a problem from a file on disk.
    pub fn from_file(path: &std::path::Path) -> Result<Problem> {
        Problem::read(path, true)
    }

    /// Load a problem for checking conditions only (`zubov verify`): an origin that is not
    /// an equilibrium is then noted in `equilibrium_warning` instead of being an error,
    /// since no condition shape there relies on it.
    pub fn from_file_for_conditions(path: &std::path::Path) -> Result<Problem> {
        Problem::read(path, false)
    }

    fn read(path: &std::path::Path, require_equilibrium: bool) -> Result<Problem> {
        let label = path.display().to_string();
        let src = std::fs::read_to_string(path).map_err(|e| ProblemError {
            file: label.clone(),
            line: 0,
            message: format!("cannot read the problem file: {e}"),
        })?;
        Problem::parse(&src, &label, require_equilibrium)
    }

    /// Load a problem from TOML text; `file` names it in error messages.
    pub fn from_str(src: &str, file: &str) -> Result<Problem> {
        Problem::parse(src, file, true)
    }

    fn parse(src: &str, file: &str, require_equilibrium: bool) -> Result<Problem> {
        let ctx = Ctx { file, src };
        let spec: FileSpec = toml::from_str(src).map_err(|e| {
            let line = e.span().map(|s| ctx.line(s.start)).unwrap_or(0);
            ProblemError { file: file.to_string(), line, message: e.message().trim().to_string() }
        })?;
        build(&ctx, spec, require_equilibrium)
    }
}

/// The names `[system]` declares, in their variables' order: states, disturbances (with
/// their box W), inputs; constants name their values instead.
struct Declared {
    names: HashMap<String, Expr>,
    states: Vec<String>,
    disturbances: Vec<String>,
    w_box: Vec<[f64; 2]>,
    constants: Vec<(String, Expr)>,
    inputs: Vec<Text>,
}

fn declarations(ctx: &Ctx, system: &SystemSpec) -> Result<Declared> {
    let mut names: HashMap<String, Expr> = HashMap::new();
    let declare = |name: &Text, value: Expr, names: &mut HashMap<String, Expr>| -> Result<()> {
        let n = name.get_ref();
        if !is_identifier(n) {
            return ctx.fail(name.span(), format!("`{n}` is not a valid name (letters, digits, `_`)"));
        }
        if RESERVED.contains(&n.as_str()) {
            return ctx.fail(name.span(), format!("`{n}` is reserved by the expression language"));
        }
        if names.insert(n.clone(), value).is_some() {
            return ctx.fail(name.span(), format!("`{n}` is declared twice"));
        }
        Ok(())
    };

    let states: Vec<String> = system.state.get_ref().iter().map(|s| s.get_ref().clone()).collect();
    if states.is_empty() {
        return ctx.fail(system.state.span(), "`state` must name at least one state variable");
    }
    let n = states.len();
    for (i, s) in system.state.get_ref().iter().enumerate() {
        declare(s, Expr::Var(i), &mut names)?;
    }

    let mut disturbances = Vec::new();
    let mut w_box = Vec::new();
    for (name, bounds) in system.disturbance.iter().flat_map(|d| d.0.iter()) {
        let [lo, hi] = pair(ctx, bounds, &names, false)?;
        declare(name, Expr::Var(n + disturbances.len()), &mut names)?;
        disturbances.push(name.get_ref().clone());
        w_box.push([lo, hi]);
    }
    let m = disturbances.len();

    let mut constants = Vec::new();
    for (name, value) in system.constants.iter().flat_map(|c| c.0.iter()) {
        let e = constant_value(ctx, value, &names)?;
        declare(name, e.clone(), &mut names)?;
        constants.push((name.get_ref().clone(), e));
    }

    let inputs: Vec<Text> = system.input.clone().unwrap_or_default();
    for (k, u) in inputs.iter().enumerate() {
        declare(u, Expr::Var(n + m + k), &mut names)?;
    }
    Ok(Declared { names, states, disturbances, w_box, constants, inputs })
}

fn build(ctx: &Ctx, spec: FileSpec, require_equilibrium: bool) -> Result<Problem> {
    let system = spec.system.get_ref();
    let Declared { names, states, disturbances, w_box, constants, inputs } = declarations(ctx, system)?;
    let (n, m) = (states.len(), disturbances.len());
    let n_vars = n + m + inputs.len();

    // The map: states, disturbances, constants, inputs.
    let any = |_: &Expr| None;
    let map_scope = Scope { names: &names, allowed: &any };
    let map_texts = system.map.get_ref();
    if map_texts.len() != n {
        return ctx.fail(
            system.map.span(),
            format!("`map` has {} entries but there are {n} states; give one expression per state", map_texts.len()),
        );
    }
    let mut map = map_texts.iter().map(|t| expression(ctx, t, &map_scope)).collect::<Result<Vec<_>>>()?;

    // The safe set: no disturbances.
    let no_w_in = |what: &'static str| {
        move |e: &Expr| -> Option<&'static str> { e.any_var(&|v| v >= n && v < n + m).then_some(what) }
    };
    let no_w = no_w_in("the safe set may not depend on a disturbance");
    let safe_scope = Scope { names: &names, allowed: &no_w };
    let (mut safe, gamma, gamma0) = match &spec.safe {
        None => (Vec::new(), GammaMode::Max, 1.0),
        Some(s) => safe_set(ctx, s.get_ref(), &safe_scope)?,
    };

    // Closed loop: u = -K x substituted everywhere.
    let control = closed_loop(ctx, &spec, &inputs, &map, n, m, &w_box)?;
    if let Some(c) = &control {
        let law = c.law(n, m);
        map = map.iter().map(|e| e.substitute(&law)).collect();
        safe = safe.iter().map(|e| e.substitute(&law)).collect();
    }

    let equilibrium_warning = match check_equilibrium(ctx, &spec, &map, n, &w_box) {
        Ok(()) => None,
        Err(e) if !require_equilibrium => Some(e.to_string()),
        Err(e) => return Err(e),
    };
    check_origin_safe(ctx, &spec, &safe, n)?;

    let domain = spec.domain.get_ref();
    let learn = domain_box(ctx, &domain.learn, &names, n, "learn")?;
    let verify = match &domain.verify {
        Some(b) => domain_box(ctx, b, &names, n, "verify")?,
        None => learn.clone(),
    };

    // `nu` gets a slot past every declared variable; alpha ends up over [x, nu].
    let nu_slot = n_vars;
    let mut alpha_names = names.clone();
    alpha_names.insert("nu".into(), Expr::Var(nu_slot));
    let initial = initial(ctx, &spec, &names, n, m, &no_w_in("nu may not depend on a disturbance"))?;
    let initial_budget =
        positive_real(ctx, &spec.initial.as_ref().and_then(|i| i.get_ref().budget.clone()), 120.0, "budget")?;
    let mut value = value_settings(ctx, &spec, &alpha_names, &no_w_in("alpha may not depend on a disturbance"))?;
    if let Some(c) = &control {
        value.alpha = value.alpha.substitute(&c.law(n, m));
    }
    value.alpha = value.alpha.substitute(&|v| (v == nu_slot).then_some(Expr::Var(n)));
    let train = train_settings(ctx, &spec)?;
    let doa = doa_settings(ctx, &spec, &value, &verify)?;
    let levels = level_settings(ctx, &spec)?;
    let size_lines = size_lines(ctx, &spec);

    Ok(Problem {
        name: spec.name.get_ref().clone(),
        description: spec.description.clone(),
        states,
        disturbances,
        w_box,
        map,
        safe,
        gamma,
        gamma0,
        learn,
        verify,
        initial,
        initial_budget,
        value,
        train,
        doa,
        levels,
        control,
        constants,
        equilibrium_warning,
        size_lines,
    })
}

/// Where the file sets each size that the memory a run needs depends on (`SizeLines`).
fn size_lines(ctx: &Ctx, spec: &FileSpec) -> SizeLines {
    let mut lines = SizeLines::new(ctx.file);
    let mut set = |key: &'static str, span: Option<Range<usize>>| {
        if let Some(span) = span {
            lines.set(key, ctx.line(span.start));
        }
    };
    let value = spec.value.as_ref().map(|v| v.get_ref());
    set("[value] horizon", value.and_then(|v| v.horizon.as_ref()).map(Spanned::span));
    set("[value] trajectories", value.and_then(|v| v.trajectories.as_ref()).map(Spanned::span));
    let train = spec.train.as_ref().map(|t| t.get_ref());
    set("[train] hidden", train.and_then(|t| t.hidden.as_ref()).map(Spanned::span));
    set("[train] data_points", train.and_then(|t| t.data_points.as_ref()).map(Spanned::span));
    set("[train] collocation_points", train.and_then(|t| t.collocation_points.as_ref()).map(Spanned::span));
    set("[train] lbfgs_memory", train.and_then(|t| t.lbfgs_memory.as_ref()).map(Spanned::span));
    set("[train] restarts", train.and_then(|t| t.restarts.as_ref()).map(Spanned::span));
    set("[train] refine", train.and_then(|t| t.refine.as_ref()).map(Spanned::span));
    let doa = spec.doa.as_ref().map(|d| d.get_ref());
    set("[doa] points", doa.and_then(|d| d.points.as_ref()).map(Spanned::span));
    set("[doa] horizon", doa.and_then(|d| d.horizon.as_ref()).map(Spanned::span));
    set("[doa] signals", doa.and_then(|d| d.signals.as_ref()).map(Spanned::span));
    let levels = spec.levels.as_ref().map(|l| l.get_ref());
    set("[levels] max_boxes", levels.and_then(|l| l.max_boxes.as_ref()).map(Spanned::span));
    lines
}

fn is_identifier(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
}

/// Parse one expression string of the file, with errors at its line.
fn expression(ctx: &Ctx, text: &Text, scope: &Scope) -> Result<Expr> {
    let resolve = |name: &str| scope.names.get(name).cloned();
    let e = parse(text.get_ref(), &resolve).map_err(|pe| {
        // +1 skips the opening quote; the line of the string is what matters.
        let at = text.span().start + 1 + pe.pos;
        let names = {
            let mut v: Vec<&String> = scope.names.keys().collect();
            v.sort();
            v.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
        };
        let hint =
            if pe.message.starts_with("undeclared") { format!("; declared names: {names}") } else { String::new() };
        ctx.error(at..at, format!("in `{}`: {}{hint}", text.get_ref(), pe))
    })?;
    if let Some(why) = (scope.allowed)(&e) {
        return ctx.fail(text.span(), format!("in `{}`: {why}", text.get_ref()));
    }
    Ok(e)
}

/// A constant: a literal number (exactness read from its source text) or an expression of
/// earlier constants.
fn constant_value(ctx: &Ctx, value: &Bound, names: &HashMap<String, Expr>) -> Result<Expr> {
    match value.get_ref() {
        toml::Value::Integer(i) => Ok(Expr::Const { value: *i as f64, exact: i.unsigned_abs() < (1u64 << 53) }),
        toml::Value::Float(f) => {
            let raw = &ctx.src[value.span()];
            let (v, exact) = parse_literal(raw).unwrap_or((*f, false));
            if !v.is_finite() {
                return ctx.fail(value.span(), "a constant must be a finite number");
            }
            Ok(Expr::Const { value: v, exact })
        }
        toml::Value::String(s) => {
            let only_consts =
                |e: &Expr| e.any_var(&|_| true).then_some("a constant may only use numbers and earlier constants");
            let scope = Scope { names, allowed: &only_consts };
            expression(ctx, &Spanned::new(value.span(), s.clone()), &scope)
        }
        _ => ctx.fail(value.span(), "a constant must be a number or a string expression"),
    }
}

/// A bound of a box: a number or a constant expression, as the nearest f64.
fn bound_value(ctx: &Ctx, b: &Bound, names: &HashMap<String, Expr>) -> Result<f64> {
    let e = constant_value(ctx, b, names)?;
    let v: f64 = e.eval::<f64>(&[]);
    if !v.is_finite() {
        return ctx.fail(b.span(), "a bound must be a finite number");
    }
    Ok(v)
}

/// `[lo, hi]`; `strict` demands lo < hi (a domain), else lo <= hi (a disturbance).
fn pair(ctx: &Ctx, b: &Spanned<Vec<Bound>>, names: &HashMap<String, Expr>, strict: bool) -> Result<[f64; 2]> {
    let v = b.get_ref();
    if v.len() != 2 {
        return ctx.fail(b.span(), format!("an interval is written [lo, hi]; this one has {} entries", v.len()));
    }
    let (lo, hi) = (bound_value(ctx, &v[0], names)?, bound_value(ctx, &v[1], names)?);
    let shown = format!("[{}, {}]", bound_text(lo), bound_text(hi));
    if lo > hi {
        return ctx.fail(b.span(), format!("the interval {shown} is inverted (lo > hi)"));
    }
    if strict && lo == hi {
        return ctx.fail(b.span(), format!("the interval {shown} is empty (lo = hi)"));
    }
    // Samples, grids and sub-boxes are placed at lo + t·(hi − lo), which must be a number.
    if !(hi - lo).is_finite() {
        return ctx.fail(b.span(), format!("the interval {shown} is too wide: hi − lo exceeds the largest f64"));
    }
    Ok([lo, hi])
}

/// A bound as a message shows it: plain digits, or an exponent where they would run long.
fn bound_text(x: f64) -> String {
    if x != 0.0 && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

fn domain_box(ctx: &Ctx, b: &BoxSpec, names: &HashMap<String, Expr>, n: usize, what: &str) -> Result<Vec<[f64; 2]>> {
    let rows = b.get_ref();
    if rows.len() != n {
        return ctx.fail(b.span(), format!("the `{what}` box has {} intervals but there are {n} states", rows.len()));
    }
    let bx = rows.iter().map(|r| pair(ctx, r, names, true)).collect::<Result<Vec<_>>>()?;
    if bx.iter().any(|[lo, hi]| *lo > 0.0 || *hi < 0.0) {
        return ctx.fail(b.span(), format!("the `{what}` box must contain the origin (the equilibrium)"));
    }
    Ok(bx)
}

fn safe_set(ctx: &Ctx, s: &SafeSpec, scope: &Scope) -> Result<(Vec<Expr>, GammaMode, f64)> {
    let g = s.g.iter().map(|t| expression(ctx, t, scope)).collect::<Result<Vec<_>>>()?;
    let gamma = match s.gamma.as_ref().map(|t| (t.get_ref().as_str(), t.span())) {
        None | Some(("max", _)) => GammaMode::Max,
        Some(("sum", _)) => GammaMode::Sum,
        Some((other, span)) => return ctx.fail(span, format!("`gamma` is \"max\" or \"sum\", not \"{other}\"")),
    };
    let gamma0 = match &s.gamma0 {
        None => 1.0,
        Some(v) if *v.get_ref() > 0.0 && v.get_ref().is_finite() => *v.get_ref(),
        Some(v) => return ctx.fail(v.span(), "`gamma0` must be a positive number"),
    };
    Ok((g, gamma, gamma0))
}

fn closed_loop(
    ctx: &Ctx,
    spec: &FileSpec,
    inputs: &[Text],
    map: &[Expr],
    n: usize,
    m: usize,
    w_box: &[[f64; 2]],
) -> Result<Option<Control>> {
    let system_span = spec.system.span();
    match (&spec.control, inputs.is_empty()) {
        (None, true) => Ok(None),
        (None, false) => ctx.fail(system_span, "the system declares inputs but there is no [control] section"),
        (Some(c), true) => ctx.fail(c.span(), "[control] is given but the system declares no `input`"),
        (Some(c), false) => {
            let names: Vec<String> = inputs.iter().map(|t| t.get_ref().clone()).collect();
            let cs = c.get_ref();
            let gain = match (&cs.gain, &cs.lqr) {
                (Some(k), None) => ControlGain::Given(k.get_ref().clone()),
                (None, Some(l)) => {
                    let q = control::weight_matrix(l.get_ref().q.get_ref(), n)
                        .map_err(|msg| ctx.error(l.get_ref().q.span(), format!("`q`: {msg}")))?;
                    let r = control::weight_matrix(l.get_ref().r.get_ref(), names.len())
                        .map_err(|msg| ctx.error(l.get_ref().r.span(), format!("`r`: {msg}")))?;
                    ControlGain::Lqr { q, r }
                }
                _ => return ctx.fail(c.span(), "[control] needs exactly one of `gain` or `lqr`"),
            };
            let w_centre: Vec<f64> = w_box.iter().map(|[lo, hi]| 0.5 * (lo + hi)).collect();
            Control::resolve(names, gain, map, n, m, &w_centre).map(Some).map_err(|msg| ctx.error(c.span(), msg))
        }
    }
}

fn check_equilibrium(ctx: &Ctx, spec: &FileSpec, map: &[Expr], n: usize, w_box: &[[f64; 2]]) -> Result<()> {
    match super::equilibrium_failure(map, n, w_box) {
        None => Ok(()),
        Some(why) => ctx.fail(spec.system.get_ref().map.span(), why),
    }
}

fn check_origin_safe(ctx: &Ctx, spec: &FileSpec, safe: &[Expr], n: usize) -> Result<()> {
    let zero = vec![Interval::ZERO; n];
    for (i, g) in safe.iter().enumerate() {
        let v: Interval = g.eval(&zero);
        if !(v.hi < 1.0) {
            let s = spec.safe.as_ref().map(|s| s.get_ref().g[i].span()).unwrap_or(0..0);
            return ctx.fail(s, format!("the safe set excludes the origin: g{}(0) = {:.6} is not < 1", i + 1, v.mid()));
        }
    }
    Ok(())
}

fn initial(
    ctx: &Ctx,
    spec: &FileSpec,
    names: &HashMap<String, Expr>,
    n: usize,
    m: usize,
    no_w: &dyn Fn(&Expr) -> Option<&'static str>,
) -> Result<Initial> {
    let Some(init) = &spec.initial else {
        return Ok(Initial::Quadratic { box_: None });
    };
    let s = init.get_ref();
    match s.method.as_ref().map_or("quadratic", |m| m.get_ref().as_str()) {
        "quadratic" => {
            if let Some(nu) = &s.nu {
                return ctx.fail(nu.span(), "`nu` is only used with method = \"given\"");
            }
            if let Some(c1) = &s.c1 {
                return ctx.fail(c1.span(), "`c1` is only used with method = \"given\"");
            }
            let box_ = s.box_.as_ref().map(|b| domain_box(ctx, b, names, n, "initial.box")).transpose()?;
            Ok(Initial::Quadratic { box_ })
        }
        "given" => {
            let (Some(nu), Some(c1)) = (&s.nu, &s.c1) else {
                return ctx.fail(init.span(), "method = \"given\" needs both `nu` and `c1`");
            };
            let no_inputs = |e: &Expr| -> Option<&'static str> {
                no_w(e).or_else(|| e.any_var(&|v| v >= n + m).then_some("`nu` may only use the states"))
            };
            let nu_expr = expression(ctx, nu, &Scope { names, allowed: &no_inputs })?;
            // E_c1 = {ν ≤ c1} is a neighbourhood of the equilibrium, and α (often c·ν) must
            // vanish there: a ν(0) > 0 would make every value datum 1, silently.
            let at_origin: Interval = nu_expr.eval(&vec![Interval::ZERO; n + m]);
            if !at_origin.contains_zero() {
                return ctx.fail(
                    nu.span(),
                    format!("nu(0) = {:.6} is not 0: the given nu must vanish at the origin", at_origin.mid()),
                );
            }
            if !(*c1.get_ref() > 0.0 && c1.get_ref().is_finite()) {
                return ctx.fail(c1.span(), "`c1` must be a positive number");
            }
            Ok(Initial::Given { nu: nu_expr, c1: *c1.get_ref() })
        }
        other => ctx.fail(
            s.method.as_ref().map_or(init.span(), |m| m.span()),
            format!("`method` is \"quadratic\" or \"given\", not \"{other}\""),
        ),
    }
}

/// A positive integer setting, or its default.
fn positive(ctx: &Ctx, v: &Option<Spanned<i64>>, default: usize, what: &str) -> Result<usize> {
    match v {
        None => Ok(default),
        Some(s) if *s.get_ref() >= 1 => Ok(*s.get_ref() as usize),
        Some(s) => ctx.fail(s.span(), format!("`{what}` must be a positive integer")),
    }
}

/// `restarts`: one count for both networks or one per mode, each a positive integer
/// (`default`'s where a mode is not named).
fn restarts(ctx: &Ctx, spec: &Option<Spanned<RestartsSpec>>, default: Restarts) -> Result<Restarts> {
    let Some(spec) = spec else {
        return Ok(default);
    };
    let count = |k: Option<i64>, default: usize, what: &str| match k {
        None => Ok(default),
        Some(k) if k >= 1 => Ok(k as usize),
        Some(_) => ctx.fail(spec.span(), format!("`{what}` must be a positive integer")),
    };
    match spec.get_ref() {
        RestartsSpec::Both(k) => Ok(Restarts::both(count(Some(*k), 1, "restarts")?)),
        RestartsSpec::PerMode(m) => Ok(Restarts {
            nominal: count(m.nominal, default.nominal, "restarts.nominal")?,
            robust: count(m.robust, default.robust, "restarts.robust")?,
        }),
    }
}

/// `refine`: rounds (0 or more), and iterations and points per round (positive); `default`'s
/// where one is not named.
fn refine(ctx: &Ctx, spec: &Option<Spanned<RefineSpec>>, default: Refine) -> Result<Refine> {
    let Some(spec) = spec else {
        return Ok(default);
    };
    let at_least = |v: Option<i64>, default: usize, least: i64, what: &str| match v {
        None => Ok(default),
        Some(v) if v >= least => Ok(v as usize),
        Some(_) if least == 0 => ctx.fail(spec.span(), format!("`refine.{what}` must be a non-negative integer")),
        Some(_) => ctx.fail(spec.span(), format!("`refine.{what}` must be a positive integer")),
    };
    let r = spec.get_ref();
    Ok(Refine {
        rounds: at_least(r.rounds, default.rounds, 0, "rounds")?,
        iterations: at_least(r.iterations, default.iterations, 1, "iterations")?,
        points: at_least(r.points, default.points, 1, "points")?,
    })
}

/// A non-negative integer setting, or its default.
fn non_negative(ctx: &Ctx, v: &Option<Spanned<i64>>, default: usize, what: &str) -> Result<usize> {
    match v {
        None => Ok(default),
        Some(s) if *s.get_ref() >= 0 => Ok(*s.get_ref() as usize),
        Some(s) => ctx.fail(s.span(), format!("`{what}` must be a non-negative integer")),
    }
}

/// A positive finite real setting, or its default.
fn positive_real(ctx: &Ctx, v: &Option<Spanned<f64>>, default: f64, what: &str) -> Result<f64> {
    v.as_ref().map_or(Ok(default), |s| given_positive_real(ctx, s, what))
}

/// A positive finite real setting that the file gives (one without a default, too).
fn given_positive_real(ctx: &Ctx, s: &Spanned<f64>, what: &str) -> Result<f64> {
    match *s.get_ref() {
        v if v.is_finite() && v > 0.0 => Ok(v),
        _ => ctx.fail(s.span(), format!("`{what}` must be a positive number")),
    }
}

fn value_settings(
    ctx: &Ctx,
    spec: &FileSpec,
    alpha_names: &HashMap<String, Expr>,
    allowed: &dyn Fn(&Expr) -> Option<&'static str>,
) -> Result<ValueSettings> {
    let default_seed = spec.train.as_ref().and_then(|t| t.get_ref().seed.as_ref()).map(|s| *s.get_ref()).unwrap_or(1);
    let empty = ValueSpec::default();
    let v = spec.value.as_ref().map(|v| v.get_ref()).unwrap_or(&empty);
    let scope = Scope { names: alpha_names, allowed };
    let default_alpha = Spanned::new(0..0, "0.1*nu".to_string());
    let alpha_spec = v.alpha.as_ref().unwrap_or(&default_alpha);
    let alpha = expression(ctx, alpha_spec, &scope)?;
    // At the origin (x = 0, nu = 0) α must vanish: else Σ α grows every step and W̃ = 1 everywhere.
    // (Every variable's slot, nu's included, is below the number of names.)
    let at_origin: Interval = alpha.eval(&vec![Interval::ZERO; alpha_names.len()]);
    if !at_origin.contains_zero() {
        return ctx.fail(
            alpha_spec.span(),
            format!(
                "alpha(0) = {:.6} is not 0: alpha must vanish at the origin (paper §V), e.g. 0.1*nu",
                at_origin.mid()
            ),
        );
    }
    let embedding = match v.embedding.as_ref().map(|t| (t.get_ref().as_str(), t.span())) {
        None | Some(("auto", _)) => Embedding::Auto,
        Some(("point", _)) => Embedding::Point,
        Some(("box", _)) => Embedding::Box,
        Some(("zonotope", _)) => Embedding::Zonotope,
        Some((other, span)) => {
            return ctx.fail(span, format!("`embedding` is point, box, zonotope or auto, not \"{other}\""))
        }
    };
    let signals = match v.signals.as_ref().map(|t| (t.get_ref().as_str(), t.span())) {
        None => SignalKind::Mixed,
        Some((word, span)) => match SignalKind::ALL.into_iter().find(|k| k.name() == word) {
            Some(kind) => kind,
            None => return ctx.fail(span, format!("`signals` is uniform, vertex, bangbang or mixed, not \"{word}\"")),
        },
    };
    Ok(ValueSettings {
        alpha,
        alpha_text: alpha_spec.get_ref().clone(),
        alpha_at: match v.alpha {
            Some(_) => format!("{}:{}", ctx.file, ctx.line(alpha_spec.span().start)),
            None => ctx.file.to_string(),
        },
        // α's scale is chosen where its values crowd, unless the file says (docs/problem-file.md, The scale of alpha).
        scale_alpha: match v.scale_alpha.as_ref().map(|s| *s.get_ref()) {
            None => AlphaScale::Auto,
            Some(true) => AlphaScale::Centre,
            Some(false) => AlphaScale::Keep,
        },
        horizon: positive(ctx, &v.horizon, 500, "horizon")?,
        trajectories: positive(ctx, &v.trajectories, 1000, "trajectories")?,
        embedding,
        signals,
        seed: v.seed.as_ref().map(|s| *s.get_ref()).unwrap_or(default_seed) as u64,
    })
}

fn train_settings(ctx: &Ctx, spec: &FileSpec) -> Result<TrainSettings> {
    let Some(t) = &spec.train else {
        return Ok(TrainSettings::default());
    };
    let t = t.get_ref();
    let d = TrainSettings::default();
    let hidden = match &t.hidden {
        None => d.hidden,
        Some(h) if !h.get_ref().is_empty() && h.get_ref().iter().all(|&w| w >= 1) => {
            h.get_ref().iter().map(|&w| w as usize).collect()
        }
        Some(h) => return ctx.fail(h.span(), "`hidden` is a non-empty list of positive layer widths"),
    };
    let (data_weight, physics_weight, monotone_weight) = match &t.loss_weights {
        None => (d.data_weight, d.physics_weight, d.monotone_weight),
        Some(w) => match w.get_ref() {
            LossWeightsSpec { data, physics, monotone } if [data, physics, monotone].iter().all(|v| **v >= 0.0) => {
                (*data, *physics, *monotone)
            }
            _ => return ctx.fail(w.span(), "loss weights must be non-negative"),
        },
    };
    Ok(TrainSettings {
        hidden,
        data_points: positive(ctx, &t.data_points, d.data_points, "data_points")?,
        collocation_points: positive(ctx, &t.collocation_points, d.collocation_points, "collocation_points")?,
        data_weight,
        physics_weight,
        monotone_weight,
        seed: t.seed.as_ref().map(|s| *s.get_ref() as u64).unwrap_or(d.seed),
        restarts: restarts(ctx, &t.restarts, d.restarts)?,
        adam_epochs: non_negative(ctx, &t.adam_epochs, d.adam_epochs, "adam_epochs")?,
        learning_rate: positive_real(ctx, &t.learning_rate, d.learning_rate, "learning_rate")?,
        lbfgs_iterations: non_negative(ctx, &t.lbfgs_iterations, d.lbfgs_iterations, "lbfgs_iterations")?,
        lbfgs_memory: positive(ctx, &t.lbfgs_memory, d.lbfgs_memory, "lbfgs_memory")?,
        time_limit: positive_real(ctx, &t.time_limit, d.time_limit, "time_limit")?,
        refine: refine(ctx, &t.refine, d.refine)?,
    })
}

fn level_settings(ctx: &Ctx, spec: &FileSpec) -> Result<LevelSettings> {
    let default = LevelSettings::default();
    let Some(l) = &spec.levels else {
        return Ok(default);
    };
    let l = l.get_ref();
    let lemma = match l.lemma.as_ref().map(|t| (t.get_ref().as_str(), t.span())) {
        None => default.lemma,
        Some(("seed", _)) => Lemma::Seed,
        Some(("outside", _)) => Lemma::Outside,
        Some((other, span)) => return ctx.fail(span, format!("`lemma` is seed or outside, not \"{other}\"")),
    };
    Ok(LevelSettings {
        condition_time: positive_real(ctx, &l.condition_time, default.condition_time, "condition_time")?,
        budget: positive_real(ctx, &l.budget, default.budget, "budget")?,
        max_boxes: positive(ctx, &l.max_boxes, default.max_boxes, "max_boxes")?,
        lemma,
        nu_weight: l.nu_weight.as_ref().map(|w| given_positive_real(ctx, w, "nu_weight")).transpose()?,
    })
}

fn doa_settings(ctx: &Ctx, spec: &FileSpec, value: &ValueSettings, verify: &[[f64; 2]]) -> Result<DoaSettings> {
    let scale = verify.iter().map(|[lo, hi]| lo.abs().max(hi.abs())).fold(0.0, f64::max);
    let default =
        DoaSettings { points: 20_000, horizon: value.horizon.saturating_mul(4), ball: 1e-3 * scale, signals: 32 };
    let Some(d) = &spec.doa else {
        return Ok(default);
    };
    let d = d.get_ref();
    let ball = match &d.ball {
        None => default.ball,
        Some(b) if *b.get_ref() > 0.0 => *b.get_ref(),
        Some(b) => return ctx.fail(b.span(), "`ball` must be a positive radius"),
    };
    // A trajectory counts as converged inside the ball, so a ball that reaches X_v's faces
    // would count points that never converge (with ball = 100 every point of X_v).
    let nearest_face = super::symmetric_half_widths(verify).into_iter().fold(f64::INFINITY, f64::min);
    if let Some(b) = d.ball.as_ref().filter(|_| ball >= nearest_face) {
        return ctx.fail(
            b.span(),
            format!("`ball` = {ball} reaches the faces of X_v (the nearest is {nearest_face} from the origin): it must lie inside X_v, near the equilibrium"),
        );
    }
    Ok(DoaSettings {
        points: positive(ctx, &d.points, default.points, "points")?,
        horizon: positive(ctx, &d.horizon, default.horizon, "horizon")?,
        ball,
        signals: positive(ctx, &d.signals, default.signals, "signals")?,
    })
}
