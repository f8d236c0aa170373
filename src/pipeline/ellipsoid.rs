//! Stage 2–3: the initial ellipsoid E_c1 (the paper's Appendix theorem, or the user's ν and
//! c1) and its enlargement E_c2 by verifying (dVP) with bisection on c2 (§VI-C.2, §VI-C.4).

use crate::lyapunov::ellipsoid::{theorem, Linearisation, MapData, Theorem};
use crate::lyapunov::lmi;
use crate::problem::{symmetric_half_widths, Initial, Problem};
use crate::sim::{halton_points, Fraction};
use crate::verify::certificate::{Certificate, ProvedClaim};
use crate::verify::claims::{Claim, Function, ProblemView};
use crate::verify::{largest_decrease, verify_claim, Band, Enclosure, Limits, Nu, Outcome, Subject};
use serde::Serialize;
use std::time::{Duration, Instant};

/// ε of (dVP), relative to c1: ν must drop by at least ε·c1 per step on the band.
const DVP_EPSILON: f64 = 1e-6;

/// Boxes one E_c2 attempt may judge. Near the largest true c2 the condition is nearly
/// tight and the tree grows without bound; levels that verify take far fewer boxes (the
/// rigid rod's: under 200 000), so a capped attempt ends in unknown and the bisection moves
/// down instead of spending the budget on one level.
const E_C2_ATTEMPT_BOXES: usize = 500_000;

#[derive(Clone, Debug, Serialize)]
pub struct Ellipsoids {
    pub scenario: String,
    /// ν = xᵀPx (quadratic method) or the user's ν.
    pub nu: Nu,
    pub method: &'static str,
    /// The LMI (quadratic method): vertices used, whether exact, margin, iterations.
    pub lmi: Option<LmiReport>,
    pub theorem: Option<Theorem>,
    pub c1: f64,
    /// Largest verified c2 (c1 if no band verified).
    pub c2: f64,
    /// The sampled top of the band above c1 (`verify::band_top`): the lowest level ν at which
    /// a sampled point of X_v × W violates the decrease or the safety of (dVP) where
    /// `c2_candidate_violated`, else the largest ν sampled; c2 can reach it at most.
    pub c2_candidate: f64,
    pub c2_candidate_violated: bool,
    pub c2_attempts: Vec<crate::levels::Attempt>,
    pub volume_fraction_c1: Fraction,
    pub volume_fraction_c2: Fraction,
    /// E_c2's first volume points, and their simulation (set by `run`).
    #[serde(skip)]
    pub sample_c2: Vec<Vec<f64>>,
    pub simulation: Option<super::SimulationCheck>,
    pub timings_s: EllipsoidTimings,
    #[serde(skip)]
    pub certificate_c1: Certificate,
    #[serde(skip)]
    pub certificate_c2: Certificate,
    /// What the run should tell the user about the initial ROA (a given ν negative
    /// somewhere on X_v), printed by `ellipsoid_stage`.
    #[serde(skip)]
    pub warnings: Vec<String>,
    /// E_c1's and E_c2's certificates as re-checked from their files (set by
    /// `ellipsoid_stage`).
    #[serde(skip)]
    pub check_c1: Option<super::Rechecked>,
    #[serde(skip)]
    pub check_c2: Option<super::Rechecked>,
}

#[derive(Clone, Debug, Serialize)]
pub struct LmiReport {
    pub vertices: usize,
    /// "exact" (f affine in w: images of W's corners) or "interval hull".
    pub polytope: &'static str,
    pub margin: f64,
    pub lp_upper_bound: f64,
    pub iterations: usize,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct EllipsoidTimings {
    pub e_c1: f64,
    pub e_c2: f64,
}

/// E_c1 and E_c2 for `problem` (already reduced to W's centre for Scenario 1).
pub fn ellipsoids(
    problem: &Problem,
    scenario: &str,
    limits: &Limits,
    volume_points: usize,
) -> Result<Ellipsoids, String> {
    let view = ProblemView::of(problem);
    let start = Instant::now();
    let initial = initial_ellipsoid(problem, &view, limits)?;
    let t_c1 = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let subject = Subject::nu(initial.nu.clone());
    let c1 = initial.c1;
    let points = halton_points(&problem.verify, volume_points);
    let nu_value = crate::problem::expr::Tape::compile(&[initial.nu.expr(&problem.states)?], problem.n());
    let nu_values: Vec<f64> = points.iter().map(|p| nu_value.eval_one::<f64>(p)).collect();
    let band = Band {
        view: &view,
        subject: &subject,
        function: Function::Nu,
        lo: c1,
        outside: None,
        epsilon: DVP_EPSILON * c1,
        tolerance: 1e-3,
        cap: f64::INFINITY,
    };
    // The E_c2 bisection's searches share `[initial] budget`, as E_c1's box proofs do.
    let budget = Duration::from_secs_f64(problem.initial_budget);
    let attempt_limits = Limits { max_boxes: limits.max_boxes.min(E_C2_ATTEMPT_BOXES), ..limits.within(budget) };
    let found = largest_decrease(&band, Enclosure::default(), &attempt_limits, &mut |hi, _, o| {
        if std::env::var("ZUBOV_DEBUG").is_ok() {
            eprintln!("  c2 attempt {hi:e}: {} {:?}", o.verdict(), o.stats());
        }
    })
    .map_err(|e| {
        // The band search fails where no sampled point lies above c1: say what that means.
        let most = nu_values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        match most > c1 {
            true => e,
            false => format!(
                "E_c1 = {{nu <= {c1}}} holds every sampled point of X_v (nu <= {most:.4e} there): nothing is left \
                 to enlarge or to learn; give a c1 below the largest nu on X_v"
            ),
        }
    })?;
    let (c2, band_proof) = match (found.best, found.proved.and_then(|v| v.proved)) {
        (Some(c2), Some(proof)) if c2 > c1 => (c2, Some(proof)),
        _ => (c1, None),
    };
    let t_c2 = start.elapsed().as_secs_f64();

    let warnings = negative_nu_warning(initial.method, &points, &nu_values).into_iter().collect();
    let in_c1 = nu_values.iter().filter(|&&v| v <= c1).count();
    let (volume_fraction_c2, sample_c2) = super::fraction_and_sample(&points, nu_values.iter().map(|&v| v <= c2));
    let certificate_c1 = Certificate::new(&view, &subject, vec![initial.proof.clone()]);
    let mut chain = vec![initial.proof];
    chain.extend(band_proof);
    Ok(Ellipsoids {
        scenario: scenario.to_string(),
        nu: initial.nu,
        method: initial.method,
        lmi: initial.lmi,
        theorem: initial.theorem,
        c1,
        c2,
        c2_candidate: found.candidate,
        c2_candidate_violated: found.candidate_violated,
        c2_attempts: found.attempts,
        volume_fraction_c1: Fraction::of(in_c1, points.len()),
        volume_fraction_c2,
        sample_c2,
        simulation: None,
        timings_s: EllipsoidTimings { e_c1: t_c1, e_c2: t_c2 },
        certificate_c1,
        certificate_c2: Certificate::new(&view, &subject, chain),
        warnings,
        check_c1: None,
        check_c2: None,
    })
}

/// Where a given ν is negative at sampled points of X_v, a warning naming the lowest: such
/// a ν is no Lyapunov function's shape, and E_c1 = {ν ≤ c1} then holds points far from the
/// origin, which the user asserts to lie in the ROA (the certificate's assumption). Often a
/// typo in `[initial] nu`. The LMI's ν = xᵀPx is positive definite by construction.
fn negative_nu_warning(method: &str, points: &[Vec<f64>], nu_values: &[f64]) -> Option<String> {
    if method != "given" {
        return None;
    }
    let negative = nu_values.iter().filter(|&&v| v < 0.0).count();
    let (lowest, v) = points.iter().zip(nu_values).min_by(|a, b| a.1.total_cmp(b.1))?;
    (negative > 0).then(|| {
        format!(
            "the given nu is negative at {negative} of {} sampled points of X_v, lowest {v:.4e} at x = {lowest:?}: \
             E_c1 = {{nu <= c1}} then holds points far from the origin, which the certificate assumes to lie in \
             the ROA; is `[initial] nu` what you meant?",
            points.len()
        )
    })
}

struct InitialRoa {
    nu: Nu,
    method: &'static str,
    c1: f64,
    lmi: Option<LmiReport>,
    theorem: Option<Theorem>,
    proof: ProvedClaim,
}

fn initial_ellipsoid(problem: &Problem, view: &ProblemView, limits: &Limits) -> Result<InitialRoa, String> {
    let n = problem.n();
    let given_box = match &problem.initial {
        Initial::Given { nu, c1 } => {
            let names: Vec<String> = problem.states.clone();
            let text = nu.to_text(&|v| names[v].clone());
            let proof = ProvedClaim { claim: Claim::InitialGiven { c1: *c1 }, conditions: vec![] };
            return Ok(InitialRoa {
                nu: Nu::Given { expr: text },
                method: "given",
                c1: *c1,
                lmi: None,
                theorem: None,
                proof,
            });
        }
        Initial::Quadratic { box_ } => box_.clone(),
    };
    let data = MapData { map: &problem.map, n, w_box: &problem.w_box };
    let lin = data.linearisation()?;
    let solution = lmi::solve(&lin.vertices)?;
    let p = solution.p.clone();
    let nu = Nu::quadratic(&p);
    let subject = Subject::nu(nu.clone());
    let lmi = Some(lmi_report(&lin, &solution));
    // The largest box symmetric about 0 inside X_v (or the file's), then scaled down: k2
    // grows with the box and k1 shrinks, so several scales are tried, best c1 first.
    let full = symmetric_half_widths(given_box.as_deref().unwrap_or(&problem.verify));
    let box_at = |s: f64| -> Vec<f64> { full.iter().map(|r| r * s).collect() };
    let at_scale = |s: f64| -> Option<(f64, Vec<f64>, Theorem)> {
        let r = box_at(s);
        theorem(&data, &lin, &p, &r).ok().filter(|t| t.c1 > 0.0).map(|t| (t.c1, r, t))
    };
    let best_scale = if given_box.is_some() { 1.0 } else { best_box_scale(&|s| at_scale(s).map_or(0.0, |c| c.0)) };
    // The best scale first; if its box cannot be proved inside X, shrink it.
    let limits = &limits.within(Duration::from_secs_f64(problem.initial_budget));
    let mut some_c1 = false;
    for k in 0..12 {
        let Some((c1, r_b, th)) = at_scale(best_scale * 0.7f64.powi(k)) else { continue };
        some_c1 = true;
        let claim = Claim::InitialEllipsoid { r_b, c1 };
        let v = verify_claim(view, &subject, &claim, Enclosure::default(), limits)?;
        if let (Some(proof), Some((_, Outcome::Proved { .. }))) = (v.proved, v.outcomes.last()) {
            return Ok(InitialRoa { nu, method: "quadratic", c1, lmi, theorem: Some(th), proof });
        }
    }
    if !some_c1 {
        return Err(no_positive_c1(theorem(&data, &lin, &p, &box_at(best_scale))));
    }
    Err(format!(
        "no box around the origin could be proved inside the safe set with a positive c1 (within {} s, `[initial] budget`)",
        problem.initial_budget
    ))
}

/// Why the quadratic method found no E_c1: the theorem gave no positive c1 at any box scale
/// tried (`at_best` is its outcome at the best one; where it failed, its own reason is the
/// error).
fn no_positive_c1(at_best: Result<Theorem, String>) -> String {
    let t = match at_best {
        Err(e) => return e,
        Ok(t) => t,
    };
    let why = match t.eta.iter().any(|e| !e.is_finite()) {
        true => "the bound η on the map's second derivatives is infinite near the origin (a singularity, or an \
                 interval enclosure that does not close)"
            .to_string(),
        false => format!(
            "c1 = {:.3e}: the linearisation's remainder (η up to {:.3e}) outweighs its decrease margin",
            t.c1,
            t.eta.iter().fold(0.0f64, |a, &b| a.max(b))
        ),
    };
    format!(
        "the quadratic initial ellipsoid has no positive c1 at any box scale (the paper's Appendix): {why}; give \
         `[initial] method = \"given\"` with nu and c1 instead"
    )
}

/// The box scale s ∈ (0, 1) maximising c1(s): k2 grows with the box and k1 shrinks (η_B
/// grows), so c1 is unimodal in log s in practice; a golden-section search over
/// log2 s ∈ [−12, 0] after a coarse scan (so that a flat start does not mislead it).
fn best_box_scale(c1_at: &dyn Fn(f64) -> f64) -> f64 {
    let f = |t: f64| c1_at(0.999 * t.exp2());
    let coarse: Vec<f64> = (0..=10).map(|k| -(k as f64)).collect();
    let (i, _) =
        coarse
            .iter()
            .map(|&t| f(t))
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |b, (i, v)| if v > b.1 { (i, v) } else { b });
    let (mut a, mut b) = (coarse[i] - 1.0, (coarse[i] + 1.0).min(0.0));
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..8 {
        let (x1, x2) = (b - g * (b - a), a + g * (b - a));
        if f(x1) >= f(x2) {
            b = x2;
        } else {
            a = x1;
        }
    }
    let t = if f(a) >= f(coarse[i]) { a } else { coarse[i] };
    0.999 * t.exp2()
}

fn lmi_report(lin: &Linearisation, s: &lmi::LmiSolution) -> LmiReport {
    LmiReport {
        vertices: lin.vertices.len(),
        polytope: if lin.exact { "exact" } else { "interval hull" },
        margin: s.margin,
        lp_upper_bound: s.upper_bound,
        iterations: s.iterations,
    }
}
