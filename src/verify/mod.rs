//! The sound verifier (docs/design.md, §4): conditions `premise(x) ⇒ conclusion(x, w)` over boxes of
//! X_v × W, proved by branch-and-bound with interval enclosures, or refuted with a point.
//!
//! A condition is stated as text in the expression language (plus `V(…)`, the network), so
//! the search, the certificate and the independent checker all compile the very same text.

pub mod certificate;
pub mod claims;
mod enclose;
pub mod search;
pub mod smt2;

pub use enclose::{BoxStatus, Closure, Enclosure, Evaluator, Form, Part};
pub use search::{search, Limits, Outcome, SearchStats, Verdict};

use crate::nn::Mlp;
use crate::problem::expr::{parse_with, Expr, Tape};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// `lo ≤ expr ≤ hi` (strict: `lo < expr < hi`); a missing bound is no constraint. A
/// conclusion atom may have an alternative (`or`): it then holds where either does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Atom {
    pub expr: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lo: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hi: Option<f64>,
    #[serde(default)]
    pub strict: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub or: Option<Box<Atom>>,
}

impl Atom {
    pub fn at_most(expr: impl Into<String>, hi: f64, strict: bool) -> Atom {
        Atom { expr: expr.into(), lo: None, hi: Some(hi), strict, or: None }
    }

    pub fn between(expr: impl Into<String>, lo: f64, hi: f64, strict: bool) -> Atom {
        Atom { expr: expr.into(), lo: Some(lo), hi: Some(hi), strict, or: None }
    }

    /// This atom or `alternative`.
    pub fn or(self, alternative: Atom) -> Atom {
        Atom { or: Some(Box::new(alternative)), ..self }
    }

    /// The bounds as text, e.g. `0.1 <= V(x1, x2) <= 0.4` or `g < 1`, and the alternative's.
    pub fn describe(&self) -> String {
        match &self.or {
            Some(alternative) => format!("{} or {}", self.describe_own(), alternative.describe()),
            None => self.describe_own(),
        }
    }

    /// The atom's own bounds as text, without its alternative.
    pub fn describe_own(&self) -> String {
        let op = if self.strict { "<" } else { "<=" };
        match (self.lo, self.hi) {
            (Some(lo), Some(hi)) => format!("{lo} {op} {} {op} {hi}", self.expr),
            (Some(lo), None) => format!("{lo} {op} {}", self.expr),
            (None, Some(hi)) => format!("{} {op} {hi}", self.expr),
            (None, None) => format!("{} (unconstrained)", self.expr),
        }
    }
}

/// For all points of `domain` (one interval per variable): all premise atoms ⇒ all
/// conclusion atoms. Premise atoms are never strict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConditionSpec {
    pub name: String,
    pub variables: Vec<String>,
    pub domain: Vec<[f64; 2]>,
    pub premise: Vec<Atom>,
    pub conclusion: Vec<Atom>,
}

/// The initial Lyapunov function ν, as a certificate stores it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Nu {
    /// ν(x) = xᵀPx, P as exact f64 rows.
    Quadratic { p: Vec<Vec<f64>> },
    /// ν given by the user as an expression over the states.
    Given { expr: String },
}

impl Nu {
    /// ν(x) = xᵀPx with P's entries exactly.
    pub fn quadratic(p: &nalgebra::DMatrix<f64>) -> Nu {
        Nu::Quadratic { p: (0..p.nrows()).map(|i| (0..p.ncols()).map(|j| p[(i, j)]).collect()).collect() }
    }

    /// ν as an expression over `states` (variables `0..n`).
    pub fn expr(&self, states: &[String]) -> Result<Expr, String> {
        let n = states.len();
        match self {
            Nu::Quadratic { p } => {
                if p.len() != n || p.iter().any(|r| r.len() != n) {
                    return Err(format!("nu: P must be {n} × {n}"));
                }
                Ok(crate::lyapunov::quadratic_form(&nalgebra::DMatrix::from_fn(n, n, |i, j| p[i][j])))
            }
            Nu::Given { expr } => {
                let resolve = |name: &str| states.iter().position(|s| s == name).map(Expr::Var);
                crate::problem::expr::parse(expr, &resolve).map_err(|e| format!("nu `{expr}`: {e}"))
            }
        }
    }

    /// ν(y) − ν(x) over variables x = `0..n`, y = `n..2n`, given ν over `0..n`. For a
    /// quadratic ν with an exactly symmetric P it is (y − x)ᵀ P (y + x), the same number
    /// without the cancellation of two large nearly equal terms: with y = f(x, w) the first
    /// factor is the step f(x, w) − x, which the tape forms with x cancelled exactly, so an
    /// interval enclosure of a decrease no longer pays twice for the width of ν.
    fn change(&self, at_x: &Expr, n: usize) -> Expr {
        let (x, y) = (|i: usize| Expr::Var(i), |i: usize| Expr::Var(n + i));
        match self {
            Nu::Quadratic { p } if (0..n).all(|i| (0..n).all(|j| p[i][j].to_bits() == p[j][i].to_bits())) => (0..n)
                .map(|i| {
                    let row = (0..n).map(|j| Expr::mul(Expr::num(p[i][j]), Expr::add(y(j), x(j))));
                    Expr::mul(Expr::sub(y(i), x(i)), row.reduce(Expr::add).unwrap_or_else(Expr::zero))
                })
                .reduce(Expr::add)
                .unwrap_or_else(Expr::zero),
            _ => Expr::sub(at_x.substitute(&|v| Some(y(v))), at_x.clone()),
        }
    }
}

/// What a claim is about: the network `V` and/or the Lyapunov function `nu`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Subject {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub network: Option<Mlp>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nu: Option<Nu>,
    /// λ of V = network + λ·ν (`[levels] nu_weight`): where given, `V` is that sum, whose
    /// sublevel sets the claims are about; the network alone where not.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nu_weight: Option<f64>,
}

impl Subject {
    pub fn network(net: &Mlp) -> Subject {
        Subject { network: Some(net.clone()), nu: None, nu_weight: None }
    }

    pub fn nu(nu: Nu) -> Subject {
        Subject { network: None, nu: Some(nu), nu_weight: None }
    }

    /// The callable functions, for conditions over `states`.
    pub fn functions(&self, states: &[String]) -> Result<Functions, String> {
        let mut f = Functions::default();
        if let Some(net) = &self.network {
            net.validate().map_err(|e| format!("network: {e}"))?;
            let inputs: Vec<Expr> = (0..net.inputs()).map(Expr::Var).collect();
            f.network = Some((net.inputs(), net.expr(&inputs)));
        }
        if let Some(nu) = &self.nu {
            let n = states.len();
            let at_x = nu.expr(states)?;
            f.nu_change = Some((2 * n, nu.change(&at_x, n)));
            f.nu = Some((n, at_x));
        }
        if let Some(lambda) = self.nu_weight {
            let (Some((k, net)), Some((_, nu))) = (&f.network, &f.nu) else {
                return Err("nu_weight: V = network + λ·nu needs both a network and a nu".into());
            };
            if !(lambda.is_finite() && lambda > 0.0) {
                return Err(format!("nu_weight: λ = {lambda} must be a positive number"));
            }
            if *k != states.len() {
                return Err(format!("nu_weight: the network takes {k} inputs but nu {} states", states.len()));
            }
            // λ is carried as its f64, exactly.
            let weighted = Expr::Mul(Arc::new(Expr::num(lambda)), Arc::new(nu.clone()));
            f.network = Some((*k, Expr::Add(Arc::new(net.clone()), Arc::new(weighted))));
        }
        Ok(f)
    }
}

/// The functions a condition may call besides the built-in ones: `V(…)` (the network) and
/// `nu(…)`, each an expression over its inputs `0..k`, built once.
#[derive(Clone, Debug, Default)]
pub struct Functions {
    network: Option<(usize, Expr)>,
    nu: Option<(usize, Expr)>,
    /// `nu_change(x…, y…)` = ν(y) − ν(x).
    nu_change: Option<(usize, Expr)>,
}

impl Functions {
    pub fn with_network(net: &Mlp) -> Functions {
        Subject::network(net).functions(&[]).expect("a validated network")
    }

    fn call(&self, name: &str, args: Vec<Expr>) -> Option<Result<Expr, String>> {
        let (slot, what) = match name {
            "V" => (&self.network, "no network is given"),
            "nu" => (&self.nu, "no nu is given"),
            "nu_change" => (&self.nu_change, "no nu is given"),
            _ => return None,
        };
        let Some((arity, body)) = slot else {
            return Some(Err(format!("`{name}` is used but {what}")));
        };
        if args.len() != *arity {
            return Some(Err(format!("`{name}` takes {arity} arguments, {} given", args.len())));
        }
        Some(Ok(body.substitute(&|v| args.get(v).cloned())))
    }
}

/// A condition compiled to one tape: outputs are the premise atoms, then the conclusions,
/// then the conclusions' alternatives.
#[derive(Clone, Debug)]
pub struct Condition {
    pub spec: ConditionSpec,
    tape: Tape,
    /// The premise atoms alone, and the conclusions with their alternatives alone: the
    /// checker evaluates only the part that a leaf's hint says closes it.
    premise_tape: Tape,
    conclusion_tape: Tape,
    /// Each atom's bounds, in tape-output order.
    atoms: Vec<Atom>,
    n_premise: usize,
    /// Per conclusion, its alternative's index among the conclusion part's atoms (those
    /// after the premise's).
    alternatives: Vec<Option<usize>>,
}

impl Condition {
    pub fn compile(spec: ConditionSpec, functions: &Functions) -> Result<Condition, String> {
        if spec.domain.len() != spec.variables.len() {
            return Err(format!(
                "condition `{}`: {} variables but {} domain intervals",
                spec.name,
                spec.variables.len(),
                spec.domain.len()
            ));
        }
        if let Some([lo, hi]) = spec.domain.iter().find(|[lo, hi]| !(lo <= hi) || !lo.is_finite() || !hi.is_finite()) {
            return Err(format!("condition `{}`: bad domain interval [{lo}, {hi}]", spec.name));
        }
        if let Some(a) = spec.premise.iter().find(|a| a.strict || a.or.is_some()) {
            return Err(format!(
                "condition `{}`: premise `{}` may not be strict or have an alternative",
                spec.name, a.expr
            ));
        }
        if let Some(a) = spec.conclusion.iter().filter_map(|a| a.or.as_deref()).find(|alt| alt.or.is_some()) {
            return Err(format!("condition `{}`: alternative `{}` may not have one of its own", spec.name, a.expr));
        }
        let resolve = |name: &str| spec.variables.iter().position(|v| v == name).map(Expr::Var);
        let hook = |name: &str, args: Vec<Expr>| functions.call(name, args);
        let extra: Vec<&Atom> = spec.conclusion.iter().filter_map(|a| a.or.as_deref()).collect();
        // The alternatives follow the conclusions, in the conclusions' order.
        let mut next = spec.conclusion.len();
        let alternatives = spec
            .conclusion
            .iter()
            .map(|a| {
                a.or.as_ref().map(|_| {
                    next += 1;
                    next - 1
                })
            })
            .collect();
        let atoms: Vec<Atom> = spec.premise.iter().chain(&spec.conclusion).chain(extra).cloned().collect();
        let exprs = atoms
            .iter()
            .map(|a| {
                parse_with(&a.expr, &resolve, &hook)
                    .map_err(|e| format!("condition `{}`: `{}`: {e}", spec.name, a.expr))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let (n, np) = (spec.variables.len(), spec.premise.len());
        Ok(Condition {
            tape: Tape::compile(&exprs, n),
            premise_tape: Tape::compile(&exprs[..np], n),
            conclusion_tape: Tape::compile(&exprs[np..], n),
            n_premise: np,
            atoms,
            alternatives,
            spec,
        })
    }

    pub fn dim(&self) -> usize {
        self.spec.variables.len()
    }

    pub fn tape(&self) -> &Tape {
        &self.tape
    }
}

impl Condition {
    /// Every atom's f64 value at a point (premise atoms first).
    pub fn values_at(&self, point: &[f64]) -> Vec<f64> {
        self.tape.eval_vec(point)
    }

    pub fn atoms(&self) -> &[Atom] {
        &self.atoms
    }

    pub fn n_premise(&self) -> usize {
        self.n_premise
    }

    /// Whether the f64 value `v` of atom `j` satisfies it.
    pub fn atom_holds(&self, j: usize, v: f64) -> bool {
        enclose::holds_f64(&self.atoms[j], v)
    }

    /// Per conclusion, its alternative's index among the conclusion part's atoms.
    pub fn alternatives(&self) -> &[Option<usize>] {
        &self.alternatives
    }

    /// Whether every conclusion holds, on its own atom or its alternative's, by `holds`
    /// (of an index among the conclusion part's atoms).
    pub fn concludes(&self, holds: impl Fn(usize) -> bool) -> bool {
        self.alternatives.iter().enumerate().all(|(i, alt)| holds(i) || alt.is_some_and(&holds))
    }

    /// Whether some conclusion fails, on its own atom and on its alternative's, by `fails`.
    pub fn some_conclusion_fails(&self, fails: impl Fn(usize) -> bool) -> bool {
        self.alternatives.iter().enumerate().any(|(i, alt)| fails(i) && alt.is_none_or(&fails))
    }
}

/// The sampled top of a decrease band: its level, and whether a sampled point at that level
/// violates the band's conclusion (so that no band reaching it can be proved).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampledTop {
    pub level: f64,
    pub violated: bool,
}

/// Sampled candidate for the top of a decrease band (paper §VI-C.4, the c̄2 / ω̄2 estimate):
/// the smallest level F(x) ≥ `band.lo` among Halton points of X_v × W where the band's
/// premise holds and a conclusion fails, lowered by a local search around that point
/// (`lowest_violation_near`); or the largest level seen if none fails.
pub fn decrease_candidate(band: &Band, samples: usize) -> Result<SampledTop, String> {
    let cond = band_condition(band)?;
    let points = crate::sim::halton_points(&cond.spec.domain, samples);
    let scan = scan_band(band, &cond, &points, 1);
    match (scan.violations.first(), scan.largest) {
        (Some(&(level, k)), _) => {
            Ok(SampledTop { level: lowest_violation_near(&cond, level, &points[k]), violated: true })
        }
        (None, largest) if largest.is_finite() => Ok(SampledTop { level: largest, violated: false }),
        _ => Err(format!("no sampled point of X_v where the band's premise holds has level >= {}", band.lo)),
    }
}

/// Rounds of the local search for a lower violation (`lowest_violation_near`), and points
/// drawn per round.
const LOWER_ROUNDS: usize = 48;
const LOWER_POINTS: usize = 64;

/// The lowest level of a violation of the band (`cond`: the band reaching every level) that a
/// local random search from `point`, a violation at `level`, finds: points drawn within a
/// fraction of each axis of the domain around the lowest violation so far, the fraction halved
/// after each round that finds none lower. A violation refutes every top above its level, so
/// the level search may drop its upper end there: on the rod's nominal network, four searches
/// of 18 s each refuted levels 2e-4 to 2e-3 above the threshold, each lowering the top by
/// what the search's first violating box happened to give. Steers the level search only:
/// nothing is proved from it. Deterministic.
fn lowest_violation_near(cond: &Condition, level: f64, point: &[f64]) -> f64 {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
    let mut ev = Evaluator::<1>::new(cond, Enclosure::Natural);
    let domain = &cond.spec.domain;
    let (mut lowest, mut at, mut fraction) = (level, point.to_vec(), 0.25);
    for _ in 0..LOWER_ROUNDS {
        let mut lowered = false;
        for _ in 0..LOWER_POINTS {
            let p: Vec<f64> = (at.iter().zip(domain))
                .map(|(&c, &[a, b])| (c + fraction * (b - a) * rng.gen_range(-1.0..1.0)).clamp(a, b))
                .collect();
            if !ev.refutes(&p) {
                continue;
            }
            let v = cond.values_at(&p)[0];
            if v < lowest {
                (lowest, at, lowered) = (v, p, true);
            }
        }
        if !lowered {
            fraction *= 0.5;
        }
    }
    lowest
}

/// The `keep` lowest-level points of `points` (of X_v × W: the states, then w) where the band's
/// premise holds at a level ≥ `band.lo` and a conclusion fails, each as (its level, the point),
/// lowest first: counterexamples to the band at any top above their level.
pub fn band_violations(band: &Band, points: &[Vec<f64>], keep: usize) -> Result<Vec<(f64, Vec<f64>)>, String> {
    let cond = band_condition(band)?;
    let scan = scan_band(band, &cond, points, keep);
    Ok(scan.violations.into_iter().map(|(level, k)| (level, points[k].clone())).collect())
}

/// The condition of the band reaching every level (its premise's first atom is the level).
fn band_condition(band: &Band) -> Result<Condition, String> {
    let spec = band.claim(f64::INFINITY).conditions(band.view).remove(0);
    Condition::compile(spec, &band.subject.functions(&band.view.states)?)
}

/// What a scan of sampled points found: the `keep` lowest violations (level, index), lowest
/// first, and the largest level where the premise holds.
struct BandScan {
    violations: Vec<(f64, usize)>,
    largest: f64,
}

fn scan_band(band: &Band, cond: &Condition, points: &[Vec<f64>], keep: usize) -> BandScan {
    use rayon::prelude::*;
    let lo = band.lo;
    let np = cond.n_premise();
    let lowest = |mut v: Vec<(f64, usize)>| {
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        v.truncate(keep);
        v
    };
    let (violations, largest) = points
        .par_chunks(512)
        .enumerate()
        .map_init(
            || (crate::problem::expr::Registers::<f64>::new(), vec![0.0; cond.atoms.len()]),
            |(regs, out), (c, chunk)| {
                let (mut violations, mut largest) = (Vec::new(), f64::NEG_INFINITY);
                for (i, p) in chunk.iter().enumerate() {
                    cond.tape.eval(p, regs, out);
                    // The premise's first atom is the level (`claims::decrease_where`).
                    let v = out[0];
                    if !(v >= lo) || !(0..np).all(|j| cond.atom_holds(j, out[j])) {
                        continue;
                    }
                    largest = largest.max(v);
                    if cond.some_conclusion_fails(|i| !cond.atom_holds(np + i, out[np + i])) {
                        violations.push((v, c * 512 + i));
                    }
                }
                (lowest(violations), largest)
            },
        )
        .reduce(
            || (Vec::new(), f64::NEG_INFINITY),
            |(mut a, la), (b, lb)| {
                a.extend(b);
                (lowest(a), la.max(lb))
            },
        );
    BandScan { violations, largest }
}

/// A claim's verdict: the outcome of each condition's search, and the certificate when all
/// are proved.
pub struct Verified {
    pub outcomes: Vec<(Condition, Outcome)>,
    /// The claim with its proofs, when every condition was proved.
    pub proved: Option<certificate::ProvedClaim>,
    /// A certificate of that one claim.
    pub certificate: Option<certificate::Certificate>,
}

impl Verified {
    /// The worst of the conditions' verdicts: refuted if any condition is, else unknown if
    /// any is, else proved.
    pub fn verdict(&self) -> Verdict {
        self.outcomes.iter().map(|(_, o)| o.verdict()).max().unwrap_or(Verdict::Proved)
    }

    /// The verdict with what the searches spent together (`SearchStats::summary`), and where
    /// the open boxes lay when the last search ended unknown.
    pub fn summary(&self) -> String {
        let mut spent = SearchStats::default();
        for (_, o) in &self.outcomes {
            (spent.seconds, spent.boxes) = (spent.seconds + o.stats().seconds, spent.boxes + o.stats().boxes);
        }
        let open = self.outcomes.last().map_or(String::new(), |(cond, o)| o.unknown_note(cond));
        spent.summary(self.verdict()) + &open
    }
}

/// Search every condition of `claim`; stops at the first that is not proved.
pub fn verify_claim(
    view: &claims::ProblemView,
    subject: &Subject,
    claim: &claims::Claim,
    mode: Enclosure,
    limits: &Limits,
) -> Result<Verified, String> {
    verify_claim_from(view, subject, claim, mode, limits, None)
}

/// `verify_claim`, each condition's search building on `prior` where its condition extends
/// the prior's (see `Prior`; a decrease claim has one condition).
fn verify_claim_from(
    view: &claims::ProblemView,
    subject: &Subject,
    claim: &claims::Claim,
    mode: Enclosure,
    limits: &Limits,
    prior: Option<&search::Prior>,
) -> Result<Verified, String> {
    let functions = subject.functions(&view.states)?;
    let mut outcomes = Vec::new();
    let mut proved = Vec::new();
    for spec in claim.conditions(view) {
        let cond = Condition::compile(spec.clone(), &functions)?;
        let outcome = search::search_from(&cond, mode, limits, prior);
        let done = !matches!(outcome, Outcome::Proved { .. });
        if let Outcome::Proved { tree, hints, shares, stats, .. } = &outcome {
            let proof = certificate::Proof {
                tree: tree.clone(),
                hints: hints.clone(),
                shares: shares.clone(),
                search: stats.clone(),
            };
            proved.push(certificate::ProvedCondition { condition: spec, proof });
        }
        outcomes.push((cond, outcome));
        if done {
            return Ok(Verified { outcomes, proved: None, certificate: None });
        }
    }
    let proved = certificate::ProvedClaim { claim: claim.clone(), conditions: proved };
    let certificate = certificate::Certificate::new(view, subject, vec![proved.clone()]);
    Ok(Verified { outcomes, proved: Some(proved), certificate: Some(certificate) })
}

/// The result of `largest_decrease`.
pub struct LargestBand {
    pub candidate: f64,
    /// A sampled point violates the band at `candidate`, which was therefore not searched:
    /// the bisection started below it.
    pub candidate_violated: bool,
    pub best: Option<f64>,
    pub attempts: Vec<crate::levels::Attempt>,
    /// The verification at `best`, with its certificate.
    pub proved: Option<Verified>,
    /// The level the bisection reached that was not worth a proof, where it stopped.
    pub stopped_at: Option<f64>,
}

/// Where the decrease outside E_c2 is stated (`Claim::DecreaseOutside`): ν(x) ≥ c2, and
/// ν(x) ≤ cap where there is one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outside {
    pub c2: f64,
    pub cap: Option<f64>,
}

/// A decrease band whose top is to be found: `lo ≤ F(x) ≤ ?` for F = `function` of `subject`;
/// or, with `outside`, V(x) ≤ ? where ν(x) ≥ c2 (`Claim::DecreaseOutside`).
pub struct Band<'a> {
    pub view: &'a claims::ProblemView,
    pub subject: &'a Subject,
    pub function: claims::Function,
    /// The band's bottom; with `outside`, only where the bisection starts (no premise bound).
    pub lo: f64,
    /// c2 and the cap of `Claim::DecreaseOutside` (`function` is then V).
    pub outside: Option<Outside>,
    pub epsilon: f64,
    /// The bisection stops when the bracket is within this fraction of the band's width.
    pub tolerance: f64,
    /// The top is searched at or below this level (∞: wherever sampling puts it).
    pub cap: f64,
}

impl Band<'_> {
    /// The claim that the band holds up to `hi`.
    pub fn claim(&self, hi: f64) -> claims::Claim {
        let (function, lo, epsilon) = (self.function, self.lo, self.epsilon);
        match self.outside {
            None => claims::Claim::Decrease { function, lo, hi, epsilon },
            Some(Outside { c2, cap }) => claims::Claim::DecreaseOutside { c2, hi, epsilon, cap },
        }
    }
}

/// `--decrease LO:max`: the sampled candidate for the top of the band, then bisection to the
/// largest level that verifies. `each` sees every attempt (level and outcome).
pub fn largest_decrease(
    band: &Band,
    mode: Enclosure,
    limits: &Limits,
    each: &mut dyn FnMut(f64, &Condition, &Outcome),
) -> Result<LargestBand, String> {
    largest_decrease_from(band, band_top(band)?, &|_| true, mode, limits, each)
}

/// The band's sampled top (`decrease_candidate`), at most its `cap`; a capped top is not a
/// sampled violation.
pub fn band_top(band: &Band) -> Result<SampledTop, String> {
    let top = decrease_candidate(band, 200_000)?;
    let cap = band.cap;
    Ok(if top.level <= cap { top } else { SampledTop { level: cap, violated: false } })
}

/// `largest_decrease` from the band's top already sampled (`band_top`), trying only levels
/// `worth` a proof (the search stops where the bisection reaches one that is not).
pub fn largest_decrease_from(
    band: &Band,
    top: SampledTop,
    worth: &dyn Fn(f64) -> bool,
    mode: Enclosure,
    limits: &Limits,
    each: &mut dyn FnMut(f64, &Condition, &Outcome),
) -> Result<LargestBand, String> {
    let Band { view, subject, lo, tolerance, .. } = *band;
    use crate::levels::{largest_level, LevelVerdict};
    // A search at a level a sampled point already violates could only refute it, at the cost
    // of a full search (4 s of a 16 s band search on the rational example).
    let SampledTop { level: candidate, violated: candidate_violated } = top;
    let band_cond = band_condition(band)?;
    let mut proved: Option<Verified> = None;
    let (mut error, mut stopped_at) = (None, None);
    let (best, attempts) = largest_level(lo, candidate, candidate_violated, tolerance, |hi| {
        if !worth(hi) {
            stopped_at = Some(hi);
            return LevelVerdict::NotWorthIt;
        }
        // Past a shared budget's end a search would judge nothing; none starts.
        if limits.remaining().is_some_and(|left| left.is_zero()) {
            return LevelVerdict::BudgetSpent;
        }
        let claim = band.claim(hi);
        // Each level above the best proved one builds on that proof's tree.
        let prior = proved.as_ref().and_then(|v| match v.outcomes.last() {
            Some((cond, Outcome::Proved { tree, hints, shares, reopenable, .. })) => {
                Some(search::Prior { spec: &cond.spec, tree, hints, shares, reopenable })
            }
            _ => None,
        });
        let v = match verify_claim_from(view, subject, &claim, mode, limits, prior.as_ref()) {
            Ok(v) => v,
            Err(e) => {
                error = Some(e);
                return LevelVerdict::Unknown;
            }
        };
        let (cond, outcome) = v.outcomes.last().expect("a decrease claim has one condition");
        each(hi, cond, outcome);
        let verdict = match outcome {
            Outcome::Proved { .. } => LevelVerdict::Proved,
            Outcome::Refuted { point, .. } => {
                let level = cond.values_at(point)[0];
                LevelVerdict::Refuted { counterexample_level: lowest_violation_near(&band_cond, level, point) }
            }
            Outcome::Unknown { .. } => LevelVerdict::Unknown,
        };
        if verdict == LevelVerdict::Proved {
            proved = Some(v);
        }
        verdict
    });
    match error {
        Some(e) => Err(e),
        None => Ok(LargestBand { candidate, candidate_violated, best, attempts, proved, stopped_at }),
    }
}
