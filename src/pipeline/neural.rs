//! Certified neural ROAs (paper §VI-C.3–4): candidate levels ω1 < ω2 for ω_nn from dense
//! sampling of X_v × W, then the verifier on (c2w2_inclusion) and (dW), with bisection to the
//! largest verified ω2. A certified W_ω2 = {x ∈ X_v : ω_nn(x) ≤ ω2} gets one certificate
//! holding the whole chain E_c1 → E_c2 → W_ω2, so that `zubov check` proves all of it.
//! With `[levels] lemma = "outside"` the decrease outside E_c2 alone certifies W_ω2 ∪ E_c2,
//! W_ω2 within a cap on ν where the sampled set allows one (`Claim::DecreaseOutside`): no ω1,
//! no inclusion.

use super::train::Counterexamples;
use super::Ellipsoids;
use crate::nn::Mlp;
use crate::problem::{Lemma, Problem};
use crate::sim::{halton_points, Fraction};
use crate::verify::certificate::{Certificate, ProvedClaim};
use crate::verify::claims::{decrease, Claim, Function, ProblemView};
use crate::verify::{
    band_top, largest_decrease_from, verify_claim, Atom, Band, Condition, ConditionSpec, Enclosure, Limits, Outside,
    Subject,
};
use rayon::prelude::*;
use serde::Serialize;
use std::time::{Duration, Instant};

/// ε of (dW): ω_nn must drop by at least this per step on the band (ω_nn is about 0…1).
pub const DW_EPSILON: f64 = 1e-7;

/// The bisection on ω2 stops within this fraction of the band [ω1, ω̄2]: a 1 % coarser ω2
/// than the CLI's 1e-3 costs little volume and halves the attempts.
const BAND_TOLERANCE: f64 = 1e-2;

/// How far above ω̲1 the candidate ω1 sits, as a fraction of ω̄1 − ω̲1 (the paper's δ).
const OMEGA1_DELTA: f64 = 0.05;

/// Halton points of X_v on which a band's largest possible set {ω_nn ≤ ω̄2} is measured
/// before its search (`LevelSearch::certify_at`).
const REACH_POINTS: usize = 20_000;

/// The cap on ν of the decrease outside E_c2 (`Claim::DecreaseOutside`), as a multiple of the
/// largest ν among `REACH_POINTS` in the band's largest set: far enough beyond the sampled set
/// that the cap's boundary lies where ω_nn is above the band's levels.
const NU_CAP_MARGIN: f64 = 1.25;

/// How hard the level search works.
#[derive(Clone, Debug)]
pub struct NeuralSettings {
    /// Points of X_v × W sampled for the candidates.
    pub samples: usize,
    /// Points of X_v × W sampled for a refinement round's counterexamples (`[train] refine`).
    pub refine_samples: usize,
    /// Halton points of X_v for the volume fraction.
    pub volume_points: usize,
    /// Rounds of moving ω1 when a verification fails because of it.
    pub rounds: usize,
    /// Limits of each condition's search.
    pub limits: Limits,
    /// Wall-clock budget of the whole verification of one network under one scenario.
    pub budget: Duration,
}

impl NeuralSettings {
    /// The sizes for `quick` or full runs, with the time limits of `problem`'s `[levels]`
    /// (which `Problem::quick` has already capped for `--quick`).
    pub fn new(problem: &Problem, quick: bool) -> NeuralSettings {
        let seconds = Duration::from_secs_f64;
        NeuralSettings {
            samples: if quick { 50_000 } else { 200_000 },
            refine_samples: if quick { 50_000 } else { 600_000 },
            volume_points: super::volume_points(quick),
            rounds: if quick { 2 } else { 4 },
            limits: Limits {
                time: seconds(problem.levels.condition_time),
                max_boxes: problem.levels.max_boxes,
                ..Limits::default()
            },
            budget: seconds(problem.levels.budget),
        }
    }
}

/// The sampled candidates of §VI-C.4.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Candidates {
    /// inf ω_nn over sampled x with ν(x) > c2.
    pub omega1_bar: f64,
    /// sup ω_nn ≤ ω̄1 over sampled (x, w) where ω_nn fails to decrease by ε.
    pub omega1_underline: f64,
    pub omega1: f64,
    /// inf ω_nn ≥ ω1 over sampled (x, w) violating a conclusion of (dW), at the last ω1 tried
    /// (the band search samples it: `verify::decrease_candidate`).
    pub omega2_bar: f64,
    pub samples: usize,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct NeuralTimings {
    pub levels: f64,
    pub verification: f64,
}

/// One network under one scenario.
#[derive(Clone, Debug, Serialize)]
pub struct NeuralRoa {
    pub scenario: String,
    pub method: String,
    pub lemma: Lemma,
    pub certified: bool,
    pub omega1: f64,
    pub omega2: Option<f64>,
    /// Under `Lemma::Outside`, the cap ν ≤ cap that the attempts stated (`Claim::DecreaseOutside`),
    /// if they had one: where certified, the certified set is {ω_nn ≤ ω2, ν ≤ cap} ∪ E_c2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nu_cap: Option<f64>,
    /// λ of V = ω_nn + λ·ν (`[levels] nu_weight`), whose levels ω1 and ω2 are; none: ω_nn's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nu_weight: Option<f64>,
    pub epsilon: f64,
    pub candidates: Candidates,
    /// Every verification attempt: which condition, at which levels, and its verdict.
    pub attempts: Vec<String>,
    pub volume_fraction: Fraction,
    /// The certified set's first volume points, and their simulation (set by `run` when
    /// certified).
    #[serde(skip)]
    pub sample: Vec<Vec<f64>>,
    pub simulation: Option<super::SimulationCheck>,
    pub timings_s: NeuralTimings,
    #[serde(skip)]
    pub certificate: Option<Certificate>,
    /// The certificate as re-checked from its file (set by `run` when certified).
    pub check: Option<super::Rechecked>,
}

impl NeuralRoa {
    /// The set up to `omega2` is certified by `certificate`.
    fn certify(&mut self, omega2: f64, certificate: Certificate) {
        (self.certified, self.omega2, self.certificate) = (true, Some(omega2), Some(certificate));
    }

    /// Whether a state where ω_nn is `omega` and ν is `nu` lies in the certified set: W_ω2
    /// (within the cap on ν, if any), with E_c2 = {ν ≤ c2} under `Lemma::Outside`.
    pub fn contains(&self, omega: f64, nu: f64, c2: f64) -> bool {
        let with_e_c2 = self.lemma == Lemma::Outside;
        let omega2 = self.omega2.filter(|_| self.certified);
        omega2.is_some_and(|omega2| in_level_set((omega, nu), omega2, self.nu_cap, (c2, with_e_c2)))
    }

    /// The certified set in words, the set `contains` tests: "{x ∈ X_v : ω_nn(x) ≤ 0.93}" or,
    /// by the decrease outside E_c2 within a cap, "{x ∈ X_v : V(x) ≤ 1.03, ν(x) ≤ 0.05} ∪
    /// E_c2 (ν ≤ c2), V = ω_nn + 3·ν"; None where nothing is certified.
    pub fn set_text(&self, c2: f64) -> Option<String> {
        let omega2 = self.omega2.filter(|_| self.certified)?;
        let function = if self.nu_weight.is_some() { "V" } else { "ω_nn" };
        let mut set = format!("{{x ∈ X_v : {function}(x) ≤ {omega2:.4e}");
        if let Some(cap) = self.nu_cap.filter(|_| self.lemma == Lemma::Outside) {
            set.push_str(&format!(", ν(x) ≤ {cap:.4e}"));
        }
        set.push('}');
        if self.lemma == Lemma::Outside {
            set.push_str(&format!(" ∪ E_c2 (ν ≤ {c2:.4e})"));
        }
        if let Some(lambda) = self.nu_weight {
            set.push_str(&format!(", V = ω_nn + {lambda}·ν"));
        }
        Some(set)
    }

    /// The levels in words: "ω1 = …, ω2 = …" (or "ω2 = … ∪ E_c2" under `Lemma::Outside`)
    /// where certified; else the candidate ω1, or that there is none.
    pub fn levels_text(&self) -> String {
        let levels = self.levels_of_omega_text();
        match self.nu_weight {
            Some(lambda) => format!("{levels} (of V = ω_nn + {lambda}·ν)"),
            None => levels,
        }
    }

    fn levels_of_omega_text(&self) -> String {
        match (self.omega2, self.lemma) {
            (Some(w2), Lemma::Seed) if self.certified => format!("ω1 = {:.4e}, ω2 = {w2:.4e}", self.omega1),
            (Some(w2), Lemma::Outside) if self.certified => match self.nu_cap {
                Some(cap) => format!("ω2 = {w2:.4e} within ν ≤ {cap:.4e}, ∪ E_c2"),
                None => format!("ω2 = {w2:.4e} ∪ E_c2"),
            },
            _ if self.lemma == Lemma::Outside => "nothing verified outside E_c2".into(),
            _ if self.omega1.is_nan() => "no candidate levels".into(),
            _ => format!("ω1 = {:.4e}", self.omega1),
        }
    }
}

/// Whether a state where (ω_nn, ν) is `at` lies in {ω_nn ≤ `level`, ν ≤ `cap`} (no cap where
/// there is none), or in E_c2 = {ν ≤ c2} where `with_e_c2` says the lemma adds it: the one
/// definition of a level's set, for the certified set and for the sampled reach alike.
fn in_level_set((omega, nu): (f64, f64), level: f64, cap: Option<f64>, (c2, with_e_c2): (f64, bool)) -> bool {
    (omega <= level && cap.is_none_or(|cap| nu <= cap)) || (with_e_c2 && nu <= c2)
}

/// Sample `[ω_nn(x), ν(x), ω_nn(f) − ω_nn(x)]` over X_v × W.
fn sampled_rows(view: &ProblemView, subject: &Subject, samples: usize) -> Result<(Condition, Vec<Vec<f64>>), String> {
    let functions = subject.functions(&view.states)?;
    let band = decrease(view, Function::V, 0.0, f64::INFINITY, DW_EPSILON);
    let conclusion = vec![Atom::at_most(view.at_x(Function::Nu), 0.0, false), band.conclusion[0].clone()];
    let spec = ConditionSpec { name: "candidates".into(), conclusion, ..band };
    let cond = Condition::compile(spec, &functions)?;
    let points = halton_points(&cond.spec.domain, samples);
    let rows = points.par_iter().map(|p| cond.values_at(p)).collect();
    Ok((cond, rows))
}

/// ω̄1, the least sampled ω_nn outside E_c2 (the largest ω_nn where none is found).
fn omega1_bar(rows: &[Vec<f64>], c2: f64) -> Result<f64, String> {
    // Row layout: [V(x) (premise), ν(x), V(f) − V(x)] (atoms 0, 1, 2).
    let max_v = rows.iter().map(|r| r[0]).fold(f64::NEG_INFINITY, f64::max);
    if !max_v.is_finite() {
        return Err("ω_nn is not finite on the sampled points".into());
    }
    let bar1 = rows.iter().filter(|r| !(r[1] <= c2)).map(|r| r[0]).fold(f64::INFINITY, f64::min);
    Ok(if bar1.is_finite() { bar1 } else { max_v })
}

/// ω̄1, ω̲1 and ω1 from samples (§VI-C.4); ω̄2 is the band search's own sampled candidate.
/// Under `Lemma::Outside` only ω̄1 (where its band's bisection starts). With them, why there
/// is no ω1 where there is none: the candidates then carry the values that say so (NaN for
/// those not reached).
fn candidates(cond: &Condition, rows: &[Vec<f64>], c2: f64, lemma: Lemma) -> (Candidates, Option<String>) {
    let nan = f64::NAN;
    let mut found =
        Candidates { omega1_bar: nan, omega1_underline: nan, omega1: nan, omega2_bar: nan, samples: rows.len() };
    found.omega1_bar = match omega1_bar(rows, c2) {
        Ok(bar) => bar,
        Err(why) => return (found, Some(why)),
    };
    if lemma == Lemma::Outside {
        return (found, None);
    }
    let decrease_fails = |r: &[f64]| !cond.atom_holds(2, r[2]);
    let under = rows.iter().filter(|r| r[0] <= found.omega1_bar && decrease_fails(r)).map(|r| r[0]);
    found.omega1_underline = under.fold(0.0, f64::max);
    if !(found.omega1_underline < found.omega1_bar) {
        let why = no_candidate_omega1(found.omega1_underline, found.omega1_bar);
        return (found, Some(why));
    }
    found.omega1 = found.omega1_underline + OMEGA1_DELTA * (found.omega1_bar - found.omega1_underline);
    (found, None)
}

/// The candidates of `omega` under `problem` and `e`, why there is no ω1 where there is none,
/// and the view and the subject they were sampled for.
struct Sampled {
    view: ProblemView,
    subject: Subject,
    candidates: Candidates,
    lacking: Option<String>,
}

fn sample_candidates(problem: &Problem, omega: &Mlp, e: &Ellipsoids, samples: usize) -> Result<Sampled, String> {
    let (view, subject) = conditions_of(problem, omega, e);
    let (cond, rows) = sampled_rows(&view, &subject, samples)?;
    let (candidates, lacking) = candidates(&cond, &rows, e.c2, problem.levels.lemma);
    Ok(Sampled { view, subject, candidates, lacking })
}

/// Why the paper's lemma has no ω1 (ω̲1 ≥ ω̄1), in words a user can act on.
fn no_candidate_omega1(omega1_underline: f64, omega1_bar: f64) -> String {
    let why = if omega1_bar <= 0.0 {
        format!("ω_nn dips to ω̄1 = {omega1_bar:e} outside E_c2, not above 0")
    } else {
        format!(
            "ω_nn fails to decrease at sampled points up to ω̲1 = {omega1_underline:e}, not below ω̄1 = {omega1_bar:e}, \
             the least ω_nn sampled outside E_c2"
        )
    };
    format!(
        "no candidate ω1: {why}, so no sublevel set of ω_nn both lies in E_c2 and starts a band on which ω_nn \
         decreases; `[levels] lemma = \"outside\"` needs no ω1 (docs/method.md, \"The decrease outside E_c2\")"
    )
}

/// What the conditions on `omega` are stated over: the problem, and V = ω_nn (+ λ·ν with
/// `[levels] nu_weight`) with `e`'s ν.
fn conditions_of(problem: &Problem, omega: &Mlp, e: &Ellipsoids) -> (ProblemView, Subject) {
    let subject = Subject { network: Some(omega.clone()), nu: Some(e.nu.clone()), nu_weight: problem.levels.nu_weight };
    (ProblemView::of(problem), subject)
}

/// Counterexamples for the refinement of `omega` (`[train] refine`): the `keep` lowest-level
/// states among `settings.refine_samples` uniform points of X_v × W (drawn afresh for each
/// `round`) where the (dW) band that the level search will verify fails — outside E_c2 under
/// `Lemma::Outside`, from the candidate ω1 under the paper's lemma, and outside E_c2 where
/// there is no candidate ω1 yet (that search could not start) — with the sampled fraction of
/// X_v below the lowest one's level.
pub fn counterexamples(
    problem: &Problem,
    omega: &Mlp,
    e: &Ellipsoids,
    settings: &NeuralSettings,
    keep: usize,
    round: usize,
) -> Result<Counterexamples, String> {
    // Only the paper's lemma needs the candidate ω1 (and so its samples). Outside E_c2 the
    // claim bounds ω_nn only from above: a point below the sampled ω̄1 that fails refutes
    // every level, so the scan starts at −∞ (the level search's own sampled top starts at
    // ω̄1, where its bisection does).
    let (view, subject, omega1) = match problem.levels.lemma {
        Lemma::Seed => {
            let Sampled { view, subject, candidates, lacking } =
                sample_candidates(problem, omega, e, settings.samples)?;
            (view, subject, lacking.is_none().then_some(candidates.omega1))
        }
        Lemma::Outside => {
            let (view, subject) = conditions_of(problem, omega, e);
            (view, subject, None)
        }
    };
    let band = match omega1 {
        Some(omega1) => dw_band(&view, &subject, omega1, None),
        None => dw_band(&view, &subject, f64::NEG_INFINITY, Some(Outside { c2: e.c2, cap: None })),
    };
    let seed = problem.train.seed ^ (0xce6a + round as u64);
    let points = at_corners_too(problem, crate::sim::uniform_points(&view.domain(), settings.refine_samples, seed));
    let found = crate::verify::band_violations(&band, &points, keep)?;
    let states = |mut point: Vec<f64>| {
        point.truncate(problem.n());
        point
    };
    let points: Vec<(f64, Vec<f64>)> = found.into_iter().map(|(level, point)| (level, states(point))).collect();
    let below = points.first().map_or(f64::INFINITY, |c| c.0);
    let reach = Reach::new(problem, omega, e)?.below(below, None);
    Ok(Counterexamples { points, reach })
}

/// Every other point of X_v × W moved to a corner of W, the corners taken in turn: the
/// decrease fails most at W's extremes (the rod's rises of 1e-3 were at w = 0.46 alone, and
/// uniform w missed them where corner samples and the verifier did not).
fn at_corners_too(problem: &Problem, mut points: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
    let n = problem.n();
    for (k, p) in points.iter_mut().enumerate().filter(|(k, _)| k % 2 == 1) {
        for (j, [lo, hi]) in problem.w_box.iter().enumerate() {
            p[n + j] = if ((k / 2) >> j) & 1 == 0 { *lo } else { *hi };
        }
    }
    points
}

/// Halton points for a restart's score (`[train] restarts`, the certified volume fraction):
/// its volume only ranks networks.
pub const SCORE_VOLUME_POINTS: usize = 200_000;

/// Levels and verification for `omega` under `scenario` (the problem as that scenario sees
/// it, and its E_c2); `measure_volume` then measures the certified set.
pub fn neural_roa(
    problem: &Problem,
    method: &str,
    omega: &Mlp,
    e: &Ellipsoids,
    settings: &NeuralSettings,
) -> Result<NeuralRoa, String> {
    let t = Instant::now();
    let Sampled { view, subject, candidates: c, lacking } = sample_candidates(problem, omega, e, settings.samples)?;
    let levels = t.elapsed().as_secs_f64();
    let mut roa = NeuralRoa {
        scenario: e.scenario.clone(),
        method: method.to_string(),
        lemma: problem.levels.lemma,
        certified: false,
        omega1: c.omega1,
        omega2: None,
        nu_cap: None,
        nu_weight: problem.levels.nu_weight,
        epsilon: DW_EPSILON,
        candidates: c.clone(),
        attempts: Vec::new(),
        volume_fraction: Fraction::of(0, 1),
        sample: Vec::new(),
        simulation: None,
        timings_s: NeuralTimings { levels, verification: 0.0 },
        certificate: None,
        check: None,
    };
    if let Some(why) = lacking {
        roa.attempts.push(why);
        return Ok(roa);
    }
    let t = Instant::now();
    let reach = Reach::new(problem, omega, e)?;
    let limits = &settings.limits.within(settings.budget);
    let search = LevelSearch { view: &view, subject: &subject, e, reach: &reach, limits };
    if roa.lemma == Lemma::Outside {
        let (attempt, omega2_bar, nu_cap) = search.certify_outside(c.omega1_bar, &mut roa.attempts)?;
        roa.candidates.omega2_bar = omega2_bar;
        // The cap the attempts used, certified or not: a report says where they searched.
        roa.nu_cap = nu_cap;
        if let Attempt::Certified(omega2, certificate) = attempt {
            roa.certify(omega2, *certificate);
        }
        roa.timings_s.verification = t.elapsed().as_secs_f64();
        return Ok(roa);
    }
    let (mut lo, mut hi) = (c.omega1_underline, c.omega1_bar);
    let mut omega1 = c.omega1;
    for _ in 0..settings.rounds {
        if t.elapsed() >= settings.budget {
            roa.attempts.push("the verification budget is spent".into());
            break;
        }
        let (attempt, omega2_bar) = search.certify_at(omega1, &mut roa.attempts)?;
        roa.candidates.omega2_bar = omega2_bar;
        match attempt {
            Attempt::Certified(omega2, certificate) => {
                roa.omega1 = omega1;
                roa.certify(omega2, *certificate);
                break;
            }
            // The band fails at its bottom: ω1 must rise; the inclusion fails: ω1 must fall.
            Attempt::BandFailed => lo = omega1,
            Attempt::InclusionFailed => hi = omega1,
        }
        omega1 = 0.5 * (lo + hi);
    }
    roa.timings_s.verification = t.elapsed().as_secs_f64();
    Ok(roa)
}

/// The volume fraction of the certified set (`NeuralRoa::contains`: W_ω2, or W_ω2 within
/// its cap ∪ E_c2 under `Lemma::Outside`)
/// by `volume_points` Halton points of X_v, and its first points for the simulation (nothing
/// where nothing is certified).
pub fn measure_volume(
    roa: &mut NeuralRoa,
    problem: &Problem,
    omega: &Mlp,
    e: &Ellipsoids,
    volume_points: usize,
) -> Result<(), String> {
    if !roa.certified {
        (roa.volume_fraction, roa.sample) = (Fraction::of(0, volume_points.max(1)), Vec::new());
        return Ok(());
    }
    let points = halton_points(&problem.verify, volume_points);
    let at = LevelCoordinates::new(problem, omega, e, roa.lemma)?;
    let hits: Vec<bool> = points
        .par_iter()
        .map(|x| {
            let (value, nu) = at.at(x);
            roa.contains(value, nu, e.c2)
        })
        .collect();
    (roa.volume_fraction, roa.sample) = super::fraction_and_sample(&points, hits.into_iter());
    Ok(())
}

/// A state's coordinates in a level's set (`in_level_set`): V as the conditions define it
/// (`conditions_of`: ω_nn, plus λ·ν with `[levels] nu_weight` = λ), and ν where `lemma` adds
/// E_c2 = {ν ≤ c2} to the set (and a cap on ν may bound it), +∞ under the paper's lemma,
/// whose sets do not depend on ν. ν's tape is compiled once, and evaluated at most once a
/// state.
pub struct LevelCoordinates<'a> {
    omega: &'a Mlp,
    nu: crate::problem::expr::Tape,
    nu_weight: Option<f64>,
    with_e_c2: bool,
}

impl<'a> LevelCoordinates<'a> {
    pub fn new(
        problem: &Problem,
        omega: &'a Mlp,
        e: &Ellipsoids,
        lemma: Lemma,
    ) -> Result<LevelCoordinates<'a>, String> {
        let nu = crate::problem::expr::Tape::compile(&[e.nu.expr(&problem.states)?], problem.n());
        Ok(LevelCoordinates { omega, nu, nu_weight: problem.levels.nu_weight, with_e_c2: lemma == Lemma::Outside })
    }

    /// (V, ν) at `x`.
    pub fn at(&self, x: &[f64]) -> (f64, f64) {
        let needs_nu = self.nu_weight.is_some() || self.with_e_c2;
        self.with_nu(x, if needs_nu { self.nu.eval_one::<f64>(x) } else { f64::INFINITY })
    }

    /// (V, ν) at `x`, whose ν(x) the caller has already evaluated.
    pub fn with_nu(&self, x: &[f64], nu: f64) -> (f64, f64) {
        let omega = self.omega.forward(x);
        let value = self.nu_weight.map_or(omega, |lambda| omega + lambda * nu);
        (value, if self.with_e_c2 { nu } else { f64::INFINITY })
    }
}

enum Attempt {
    Certified(f64, Box<Certificate>),
    BandFailed,
    InclusionFailed,
}

/// How much of X_v a level set of ω_nn can cover at most, against E_c2: ω_nn and ν at Halton
/// points of X_v (ν where the lemma adds E_c2 = {ν ≤ c2} to the set, +∞ otherwise).
struct Reach {
    points: Vec<(f64, f64)>,
    c2: f64,
    e_c2: f64,
}

impl Reach {
    fn new(problem: &Problem, omega: &Mlp, e: &Ellipsoids) -> Result<Reach, String> {
        let points = halton_points(&problem.verify, REACH_POINTS);
        let at = LevelCoordinates::new(problem, omega, e, problem.levels.lemma)?;
        let points: Vec<(f64, f64)> = points.par_iter().map(|x| at.at(x)).collect();
        // Under the paper's lemma E_c2's measured fraction; where E_c2 is part of the set, its
        // fraction of these points, so that any level that adds a point counts.
        let e_c2 = match problem.levels.lemma {
            Lemma::Seed => e.volume_fraction_c2.value,
            Lemma::Outside => points.iter().filter(|p| p.1 <= e.c2).count() as f64 / points.len().max(1) as f64,
        };
        Ok(Reach { points, c2: e.c2, e_c2 })
    }

    /// The sampled fraction of X_v in the set that `level` certifies: where ω_nn ≤ `level`
    /// (and ν ≤ `cap`, if any), or in E_c2, where the lemma adds it.
    fn below(&self, level: f64, cap: Option<f64>) -> f64 {
        // ν is +∞ here where the lemma does not add E_c2 (`LevelCoordinates`), so E_c2 adds
        // nothing then.
        let inside = |p: &&(f64, f64)| in_level_set(**p, level, cap, (self.c2, true));
        self.points.iter().filter(inside).count() as f64 / self.points.len().max(1) as f64
    }

    /// The cap on ν for the decrease outside E_c2 up to `level`: `NU_CAP_MARGIN` times the
    /// largest ν at a point where ω_nn ≤ `level`; none where that bounds no point's ν.
    fn nu_cap(&self, level: f64) -> Option<f64> {
        let in_set = self.points.iter().filter(|p| p.0 <= level).map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let cap = NU_CAP_MARGIN * in_set.max(self.c2);
        let bounds_some = self.points.iter().any(|p| p.1 > cap);
        (cap.is_finite() && bounds_some).then_some(cap)
    }
}

/// What one network's verification under one scenario works with: the conditions' problem
/// and functions, the ellipsoids, the sampled reach and the budget's limits.
struct LevelSearch<'a> {
    view: &'a ProblemView,
    subject: &'a Subject,
    e: &'a Ellipsoids,
    reach: &'a Reach,
    limits: &'a Limits,
}

impl LevelSearch<'_> {
    /// (dW) on [ω1, ω2] for the largest ω2 that verifies, then (c2w2_inclusion) at (ω1, c2, ω2);
    /// with the sampled candidate ω̄2 the band search started from.
    fn certify_at(&self, omega1: f64, log: &mut Vec<String>) -> Result<(Attempt, f64), String> {
        let (view, subject, e, limits) = (self.view, self.subject, self.e, self.limits);
        let band = dw_band(view, subject, omega1, None);
        let label = |hi: f64| format!("(dW) on [{omega1:e}, {hi:e}]");
        // The inclusion follows the band within the same budget: the band's searches stop short
        // of its end by a tenth of what is left (at most one condition's time), which the
        // inclusion keeps, so that a band proved late is not lost for want of time after it.
        let reserve = limits.remaining().map_or(Duration::ZERO, |left| (left / 10).min(limits.time));
        let (found, candidate) = largest_band(&band, self.reach, &limits.reserving(reserve), log, &label)?;
        let Some((omega2, band_proof)) = found.filter(|&(omega2, _)| omega2 > omega1) else {
            return Ok((Attempt::BandFailed, candidate));
        };
        let inclusion = Claim::LevelInclusion { omega1, c2: e.c2, omega2 };
        let v = verify_claim(view, subject, &inclusion, Enclosure::default(), limits)?;
        log.push(format!("(c2w2_inclusion) at ω1 = {omega1:e}, c2 = {:e}, ω2 = {omega2:e}: {}", e.c2, v.summary()));
        let Some(inclusion_proof) = v.proved else {
            return Ok((Attempt::InclusionFailed, candidate));
        };
        let certificate = chain_certificate(view, subject, e, [inclusion_proof, band_proof]);
        Ok((Attempt::Certified(omega2, Box::new(certificate)), candidate))
    }

    /// (dW) outside E_c2 (`Claim::DecreaseOutside`) up to the largest ω2 that verifies, the
    /// bisection starting from `floor` (ω̄1: below it, the set is E_c2 by sampling); with the
    /// sampled candidate ω̄2 and the cap on ν.
    fn certify_outside(&self, floor: f64, log: &mut Vec<String>) -> Result<(Attempt, f64, Option<f64>), String> {
        let (view, subject, e) = (self.view, self.subject, self.e);
        // The cap on ν from the largest set that the band's sampled top could give.
        let uncapped = dw_band(view, subject, floor, Some(Outside { c2: e.c2, cap: None }));
        let cap = self.reach.nu_cap(band_top(&uncapped)?.level);
        let band = dw_band(view, subject, floor, Some(Outside { c2: e.c2, cap }));
        let within = cap.map_or(String::new(), |cap| format!(" within ν ≤ {cap:e}"));
        let label = |hi: f64| format!("(dW) outside E_c2{within} up to {hi:e}");
        let (found, candidate) = largest_band(&band, self.reach, self.limits, log, &label)?;
        Ok(match found {
            Some((omega2, proof)) => {
                let certificate = chain_certificate(view, subject, e, [proof]);
                (Attempt::Certified(omega2, Box::new(certificate)), candidate, cap)
            }
            None => (Attempt::BandFailed, candidate, cap),
        })
    }
}

/// The (dW) band of ω_nn from `lo` (or outside {ν ≤ c2}).
fn dw_band<'a>(view: &'a ProblemView, subject: &'a Subject, lo: f64, outside: Option<Outside>) -> Band<'a> {
    Band {
        view,
        subject,
        function: Function::V,
        lo,
        outside,
        epsilon: DW_EPSILON,
        tolerance: BAND_TOLERANCE,
        cap: f64::INFINITY,
    }
}

/// E_c2's certificate with `proofs` added: the whole chain E_c1 → E_c2 → the network's set.
fn chain_certificate<const N: usize>(
    view: &ProblemView,
    subject: &Subject,
    e: &Ellipsoids,
    proofs: [ProvedClaim; N],
) -> Certificate {
    let mut claims = e.certificate_c2.claims.clone();
    claims.extend(proofs);
    Certificate::new(view, subject, claims)
}

/// The band's largest verified top and its proof (None where none verifies), with the sampled
/// candidate it started from; every attempt goes into `log`, named by `label(top)`. The band
/// is not searched where the largest set it could certify covers no more of X_v than E_c2 by
/// sampling: no level in it can enlarge the certified region (12 s of refuted attempts on the
/// two-machine example's nominal network under Scenario 2); and the bisection stops at the
/// first level it reaches of which the same holds (150 s of proofs of sets a tenth of E_c2
/// on the rigid rod's robust network under Scenario 2).
fn largest_band(
    band: &Band,
    reach: &Reach,
    limits: &Limits,
    log: &mut Vec<String>,
    label: &dyn Fn(f64) -> String,
) -> Result<(Option<(f64, ProvedClaim)>, f64), String> {
    let cap = band.outside.and_then(|o| o.cap);
    let worth = |level: f64| reach.below(level, cap) > reach.e_c2;
    let not_searched = |level: f64| {
        format!(
            "{} not searched: its set covers {:.3} of X_v by sampling, no more than E_c2's {:.3}",
            label(level),
            reach.below(level, cap),
            reach.e_c2
        )
    };
    let top = band_top(band)?;
    if !worth(top.level) {
        log.push(not_searched(top.level));
        return Ok((None, top.level));
    }
    let first = log.len();
    let found = largest_decrease_from(band, top, &worth, Enclosure::default(), limits, &mut |hi, cond, o| {
        log.push(format!("{}: {}{}", label(hi), o.summary(), o.unknown_note(cond)));
    })?;
    let candidate = found.candidate;
    if found.candidate_violated {
        log.insert(first, format!("{}: violated at a sampled point, not searched", label(candidate)));
    }
    if let Some(hi) = found.stopped_at {
        log.push(not_searched(hi));
    }
    let proved = found.best.zip(found.proved.and_then(|v| v.proved));
    Ok((proved, candidate))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sampled reach counts the points at or below a level, and under the lemma that adds
    /// E_c2 those in E_c2 above it too; a band is worth searching only where that fraction
    /// exceeds E_c2's.
    #[test]
    fn the_reach_of_a_level_is_the_sampled_fraction_of_its_set() {
        let inf = f64::INFINITY;
        let seed = Reach { points: [0.1, 0.2, 0.2, 0.4].map(|v| (v, inf)).to_vec(), c2: 1.0, e_c2: 0.5 };
        assert_eq!([0.05, 0.1, 0.2, 0.3, 0.4].map(|l| seed.below(l, None)), [0.0, 0.25, 0.75, 0.75, 1.0]);
        assert!(!(seed.below(0.15, None) > seed.e_c2) && seed.below(0.2, None) > seed.e_c2);
        // ν: in E_c2 (ν ≤ 1) at the first and third points.
        let outside = Reach { points: vec![(0.1, 0.5), (0.2, 3.0), (0.3, 1.0), (0.4, 2.0)], c2: 1.0, e_c2: 0.5 };
        assert_eq!([0.0, 0.1, 0.2, 0.3, 0.4].map(|l| outside.below(l, None)), [0.5, 0.5, 0.75, 0.75, 1.0]);
        // Within ν ≤ 2.5 the second point is not in the set at any level.
        assert_eq!([0.2, 0.4].map(|l| outside.below(l, Some(2.5))), [0.5, 0.75]);
    }

    /// The paper's lemma without an ω1 says which way it failed, and what needs none.
    #[test]
    fn no_candidate_omega1_says_why() {
        let dip = no_candidate_omega1(0.0, -0.75);
        assert!(dip.contains("dips to ω̄1 = -7.5e-1 outside E_c2") && dip.contains("lemma = \"outside\""), "{dip}");
        let fails = no_candidate_omega1(0.3, 0.2);
        assert!(fails.contains("fails to decrease at sampled points up to ω̲1 = 3e-1, not below ω̄1 = 2e-1"), "{fails}");
    }

    /// The cap on ν lies `NU_CAP_MARGIN` beyond the largest ν in the level's sampled set, and
    /// there is none where it would bound no sampled point.
    #[test]
    fn the_cap_on_nu_lies_beyond_the_sampled_set() {
        let reach = Reach { points: vec![(0.1, 0.5), (0.2, 3.0), (0.3, 1.5), (0.9, 8.0)], c2: 1.0, e_c2: 0.25 };
        assert_eq!(reach.nu_cap(0.1), Some(NU_CAP_MARGIN * 1.0), "at least c2's multiple");
        assert_eq!(reach.nu_cap(0.3), Some(NU_CAP_MARGIN * 3.0));
        assert_eq!(reach.nu_cap(0.9), None, "every point is in the set: the cap would bound nothing");
    }

    /// The certified set: W_ω2 within the cap, with E_c2 under the lemma outside E_c2 only;
    /// nothing where nothing is certified.
    #[test]
    fn a_certified_set_holds_w_within_its_cap_and_e_c2_under_the_outside_lemma() {
        let mut roa = NeuralRoa {
            scenario: "robust".into(),
            method: "robust_nn".into(),
            lemma: Lemma::Outside,
            certified: true,
            omega1: f64::NAN,
            omega2: Some(0.5),
            nu_cap: Some(2.0),
            nu_weight: None,
            epsilon: DW_EPSILON,
            candidates: Candidates::default(),
            attempts: Vec::new(),
            volume_fraction: Fraction::of(0, 1),
            sample: Vec::new(),
            simulation: None,
            timings_s: NeuralTimings::default(),
            certificate: None,
            check: None,
        };
        let c2 = 1.0;
        // (ω_nn, ν): in W within the cap; in W beyond it; in E_c2 alone; in neither.
        let cases = [(0.4, 1.5), (0.4, 2.5), (0.9, 0.8), (0.9, 1.5)];
        assert_eq!(cases.map(|(w, nu)| roa.contains(w, nu, c2)), [true, false, true, false]);
        roa.nu_cap = None;
        assert_eq!(cases.map(|(w, nu)| roa.contains(w, nu, c2)), [true, true, true, false]);
        roa.lemma = Lemma::Seed;
        assert_eq!(cases.map(|(w, nu)| roa.contains(w, nu, c2)), [true, true, false, false]);
        roa.certified = false;
        assert_eq!(cases.map(|(w, nu)| roa.contains(w, nu, c2)), [false; 4]);
    }

    /// The refinement's samples: every other point has w at a corner of W, the corners in
    /// turn (the pendulum has two disturbances, so four corners), the states untouched.
    #[test]
    fn every_other_counterexample_sample_sits_at_a_corner_of_w() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/pendulum.toml");
        let p = Problem::from_file(std::path::Path::new(path)).unwrap();
        let (n, w) = (p.n(), p.w_box.clone());
        assert_eq!(w.len(), 2);
        let mut domain = p.verify.clone();
        domain.extend(&w);
        let points = crate::sim::uniform_points(&domain, 16, 3);
        let moved = at_corners_too(&p, points.clone());
        for (k, (a, b)) in points.iter().zip(&moved).enumerate() {
            assert_eq!(a[..n], b[..n]);
            if k % 2 == 0 {
                assert_eq!(a, b);
            } else {
                let corner = k / 2 % 4;
                assert_eq!(b[n..], [w[0][corner & 1], w[1][corner >> 1]], "point {k}");
            }
        }
    }
}
