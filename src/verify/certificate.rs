//! Certificates (`zubov-certificate/1`, documented in docs/output.md) and the independent
//! checker. The checker trusts nothing it can recompute: it rebuilds every condition from
//! the claims and the problem, replays each split tree from its domain, re-judges every leaf
//! with interval arithmetic, recomputes the initial ellipsoid's c1 from the theorem, and
//! checks that the claims chain (E_c1 → E_c2 → …).

use super::claims::{Claim, Function, ProblemView};
use super::enclose::{Closure, Enclosure, Evaluator, Form, Part};
use super::search::{decode, domain_box, Decoded, Leaf, SearchStats};
use super::{Condition, ConditionSpec, Functions, Nu, Subject};
use crate::lyapunov::ellipsoid::{theorem, MapData};
use crate::num::Interval;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

pub const FORMAT: &str = "zubov-certificate/1";

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Proof {
    /// The split tree in preorder: `.` a leaf, a base-36 digit the dimension split at its
    /// midpoint (left half first).
    pub tree: String,
    /// How each leaf closed, one letter per leaf in preorder: `c`/`C` every conclusion holds
    /// by the first/second-order enclosures, `p`/`P` a premise atom holds nowhere, `.`
    /// unknown. The checker computes only the enclosures a hint names, on the part's atoms
    /// alone, and all of them where that does not close the leaf: a wrong hint costs time,
    /// never soundness. Absent in certificates written before hints.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub hints: String,
    /// Which ancestors' second-order bounds close each leaf too, one hexadecimal digit per
    /// leaf in preorder: bit ℓ for the (ℓ + 1)-th ancestor (the parent is bit 0, up to
    /// four levels). The checker bounds the derivatives once over an ancestor for all the
    /// leaves it closes; like the hints, the shares say only where to look. Absent where no
    /// leaf shares, and in certificates written before shares (each leaf is then checked
    /// alone).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub shares: String,
    /// How the search went (informational; the checker recomputes what it needs).
    pub search: SearchStats,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ProvedCondition {
    pub condition: ConditionSpec,
    pub proof: Proof,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ProvedClaim {
    pub claim: Claim,
    pub conditions: Vec<ProvedCondition>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Certificate {
    pub format: String,
    pub problem: ProblemView,
    /// The functions the claims are about: `network` (weights as exact f64) and/or `nu`.
    #[serde(flatten)]
    pub subject: Subject,
    pub claims: Vec<ProvedClaim>,
}

impl Certificate {
    pub fn new(view: &ProblemView, subject: &Subject, claims: Vec<ProvedClaim>) -> Certificate {
        Certificate { format: FORMAT.into(), problem: view.clone(), subject: subject.clone(), claims }
    }

    pub fn save(&self, path: &Path) -> Result<(), String> {
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        std::fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
    }

    pub fn load(path: &Path) -> Result<Certificate, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: not a certificate: {e}", path.display()))
    }

    pub fn functions(&self) -> Result<Functions, String> {
        self.subject.functions(&self.problem.states)
    }

    /// Every condition of every claim.
    pub fn conditions(&self) -> impl Iterator<Item = &ProvedCondition> {
        self.claims.iter().flat_map(|c| &c.conditions)
    }
}

#[derive(Clone, Debug, Default)]
pub struct CheckReport {
    pub leaves: usize,
    /// Leaves that closed only by all the rules, not by their hint's (or had none).
    pub unhinted: usize,
    pub seconds: f64,
    /// What the certificate proves, in words.
    pub established: Vec<String>,
    /// What it assumes without proof.
    pub assumptions: Vec<String>,
}

/// Which scenario of `problem` the certificate's problem is: "robust" (the full W) or
/// "nominal" (W reduced to its centre), with constants and closed loop resolved as loading
/// resolves them; else an error that names what differs.
pub fn scenario_of(cert: &Certificate, problem: &crate::problem::Problem) -> Result<&'static str, String> {
    let robust = ProblemView::of(problem);
    let nominal = ProblemView::of(&problem.nominal());
    for (scenario, view) in [("robust", &robust), ("nominal", &nominal)] {
        if cert.problem.differences(view).is_empty() {
            return Ok(scenario);
        }
    }
    let (against, scenario) = match cert.problem.w_box.iter().all(|[lo, hi]| lo == hi) && !problem.w_is_point() {
        true => (&nominal, "Scenario 1 (W at its centre)"),
        false => (&robust, "the full W"),
    };
    Err(format!(
        "the certificate is not about this problem: {} differ from the file's under {scenario}",
        cert.problem.differences(against).join(", ")
    ))
}

/// Re-verify a certificate from its contents alone.
pub fn check(cert: &Certificate) -> Result<CheckReport, String> {
    let start = Instant::now();
    if cert.format != FORMAT {
        return Err(format!("unknown format \"{}\" (expected \"{FORMAT}\")", cert.format));
    }
    let functions = cert.functions()?;
    let mut report = CheckReport::default();
    let mut chain = Chain::default();
    for pc in &cert.claims {
        let expected = pc.claim.conditions(&cert.problem);
        if expected.len() != pc.conditions.len() {
            return Err(format!(
                "the claim needs {} condition(s), the certificate has {}",
                expected.len(),
                pc.conditions.len()
            ));
        }
        for (want, got) in expected.into_iter().zip(&pc.conditions) {
            if want != got.condition {
                return Err(format!("condition `{}` is not the one the claim requires", got.condition.name));
            }
            let cond = Condition::compile(want, &functions)?;
            let (leaves, unhinted) = check_condition(&cond, &got.proof)?;
            report.leaves += leaves;
            report.unhinted += unhinted;
        }
        check_chain(cert, &pc.claim, &mut chain, &mut report)?;
    }
    report.seconds = start.elapsed().as_secs_f64();
    Ok(report)
}

/// The links established so far, in claim order: E_c1's level, E_c2's, and a level
/// inclusion (ω1, ω2) resting on E_c2.
#[derive(Default)]
struct Chain {
    c1: Option<f64>,
    c2: Option<f64>,
    inclusion: Option<(f64, f64)>,
}

/// The part of a claim that is not a condition: the theorem behind E_c1, the link from E_c1
/// to a decrease band of ν (E_c2), and from E_c2 through (c2w2_inclusion) and (dW) to W_ω2,
/// or through the decrease outside E_c2 to W_ω2 ∪ E_c2.
fn check_chain(cert: &Certificate, claim: &Claim, chain: &mut Chain, report: &mut CheckReport) -> Result<(), String> {
    let view = &cert.problem;
    match claim {
        Claim::InitialEllipsoid { r_b, c1 } => {
            let Some(Nu::Quadratic { p }) = &cert.subject.nu else {
                return Err("an initial ellipsoid needs a quadratic nu".into());
            };
            let n = view.states.len();
            if r_b.len() != n || r_b.iter().zip(&view.verify).any(|(r, [lo, hi])| !(*r > 0.0 && -r >= *lo && *r <= *hi))
            {
                return Err("the theorem's box B is not inside X_v".into());
            }
            let map = view.map_exprs()?;
            // The theorem's expansion f = D_x f(0, w)x + h and the convergence to the origin
            // rest on f(0, w) = 0 for every w: proved again here, as loading proves it.
            if let Some(why) = crate::problem::equilibrium_failure(&map, n, &view.w_box) {
                return Err(format!("E_c1 rests on the origin being an equilibrium, but {why}"));
            }
            let data = MapData { map: &map, n, w_box: &view.w_box };
            let p = nalgebra::DMatrix::from_fn(n, n, |i, j| p[i][j]);
            let th = theorem(&data, &data.linearisation()?, &p, r_b)?;
            if !(*c1 <= th.c1) {
                return Err(format!("c1 = {c1} exceeds the theorem's c1 = {} recomputed from P and B", th.c1));
            }
            report.established.push(claim.describe());
            chain.c1 = Some(*c1);
        }
        Claim::InitialGiven { c1 } => {
            if !matches!(cert.subject.nu, Some(Nu::Given { .. })) {
                return Err("a given initial ROA needs a given nu".into());
            }
            report.assumptions.push(claim.describe());
            chain.c1 = Some(*c1);
        }
        Claim::Decrease { function: Function::Nu, lo, hi, .. } if chain.c1.is_some_and(|c1| *lo <= c1) => {
            report.established.push(format!(
                "E_c2 = {{x in X_v : nu(x) <= {hi}}} is a safe robust ROA within X ∩ X_v (Lemma enlarge_quad)"
            ));
            chain.c2 = Some(chain.c2.map_or(*hi, |c| c.max(*hi)));
        }
        Claim::LevelInclusion { omega1, c2, omega2 } if chain.c2.is_some_and(|c| *c2 <= c) => {
            report.established.push(claim.describe());
            chain.inclusion = Some((*omega1, *omega2));
        }
        Claim::Decrease { function: Function::V, lo, hi, epsilon }
            if chain.inclusion == Some((*lo, *hi)) && *epsilon > 0.0 && lo < hi =>
        {
            report.established.push(claim.describe());
            report.established.push(format!(
                "W = {{x in X_v : V(x) <= {hi}}} is a safe robust ROA within X ∩ X_v (paper §VI-C.3, from E_c2)"
            ));
        }
        // Outside E_c2, V drops by ε a step and stays in X ∩ X_v; V is bounded on the box X_v,
        // so every such trajectory enters E_c2 in finitely many steps, and E_c2 is invariant.
        // With a cap, every step from {V ≤ hi, ν ≤ cap} outside E_c2 stays within ν ≤ cap, so
        // that set with E_c2 is invariant in the same way.
        Claim::DecreaseOutside { c2, hi, epsilon, cap } if *epsilon > 0.0 && chain.c2.is_some_and(|c| *c2 <= c) => {
            let e_c2 = chain.c2.unwrap_or(*c2);
            let within = cap.map_or(String::new(), |cap| format!(", nu(x) <= {cap}"));
            report.established.push(claim.describe());
            report.established.push(format!(
                "W = {{x in X_v : V(x) <= {hi}{within}}} ∪ {{x in X_v : nu(x) <= {e_c2}}} is a safe robust ROA within \
                 X ∩ X_v (the decrease outside E_c2, from E_c2)"
            ));
        }
        other => report.established.push(other.describe()),
    }
    Ok(())
}

/// Replay the tree and close every leaf; the first leaf that does not close is the error.
fn check_condition(cond: &Condition, proof: &Proof) -> Result<(usize, usize), String> {
    if cond.dim() > crate::num::DUAL_MAX {
        return Err(format!("conditions have at most {} variables", crate::num::DUAL_MAX));
    }
    crate::with_dual_width!(cond.dim(), check_with(cond, proof))
}

/// Per-thread evaluators: of the whole condition, and of each part alone for the hints.
struct Checker<'a, const N: usize> {
    whole: Evaluator<'a, N>,
    premise: Evaluator<'a, N>,
    conclusion: Evaluator<'a, N>,
}

impl<'a, const N: usize> Checker<'a, N> {
    fn new(cond: &'a Condition) -> Self {
        let mode = Enclosure::default();
        Checker {
            whole: Evaluator::new(cond, mode),
            premise: Evaluator::of_part(cond, mode, Part::Premise),
            conclusion: Evaluator::of_part(cond, mode, Part::Conclusion),
        }
    }

    fn part(&mut self, part: Part) -> &mut Evaluator<'a, N> {
        match part {
            Part::Premise => &mut self.premise,
            Part::Conclusion => &mut self.conclusion,
            Part::Whole => &mut self.whole,
        }
    }

    /// Close a group's leaves: by the derivatives bounded once over its ancestor's box
    /// (sound for all, since all lie inside it), then those that this leaves undecided, and
    /// a leaf alone, one by one. The number of leaves that closed only without their hint,
    /// or the index of the first that did not close.
    fn close_group(&mut self, group: &Group, leaves: &[Leaf]) -> Result<usize, usize> {
        let mut closed = vec![false; group.leaves.len()];
        if let Some((outer, closure)) = &group.shared {
            let ev = self.part(closure.by);
            ev.bound_over(outer, closure.form);
            for (done, &i) in closed.iter_mut().zip(&group.leaves) {
                *done = ev.close_within(&leaves[i].bx, closure.form).is_some();
            }
        }
        let mut unhinted = 0;
        for (_, &i) in closed.iter().zip(&group.leaves).filter(|(done, _)| !**done) {
            match self.closes(&leaves[i]) {
                None => return Err(i),
                Some(hinted) => unhinted += usize::from(!hinted),
            }
        }
        Ok(unhinted)
    }

    /// Whether `leaf` closes: `Some(true)` by the enclosures its hint names, on that
    /// part's atoms; else `Some(false)` by every rule on all atoms; `None` if not at all.
    fn closes(&mut self, leaf: &Leaf) -> Option<bool> {
        let hinted = leaf.hint.and_then(|h| self.part(h.by).close_by(&leaf.bx, h.form));
        if hinted.is_some() {
            return Some(true);
        }
        self.whole.judge(&leaf.bx, false).closure().map(|_| false)
    }
}

/// Leaves checked together: those that the second-order bounds over one ancestor's box
/// close, as the certificate's shares say, or one leaf alone (`shared` is `None`).
struct Group {
    shared: Option<(Vec<Interval>, Closure)>,
    leaves: Vec<usize>,
}

/// The groups that check every leaf once. Each ancestor that the shares name for leaves
/// with the same second-order hint is a candidate; the largest take their leaves first
/// (ties by node), a candidate left with fewer than two leaves is dropped, and the leaves
/// no group took are checked alone. Shares are only hints: a leaf that its group's bounds
/// do not close is checked alone after all, so they cost time, never soundness.
///
/// Only second-order bounds are shared: their Hessian costs several times the centre's
/// values and gradient. A first-order form from the parent's Jacobian closed under half of
/// the sibling leaves of the peer proof, which made sharing it cost more than it saved.
fn plan(tree: &Decoded) -> Vec<Group> {
    let mut candidates: BTreeMap<(usize, Closure), Vec<usize>> = BTreeMap::new();
    for (i, leaf) in tree.leaves.iter().enumerate() {
        if let Some(h) = leaf.hint.filter(|h| h.form == Form::SecondOrder) {
            for &node in &leaf.shared_with {
                candidates.entry((node, h)).or_default().push(i);
            }
        }
    }
    let mut candidates: Vec<_> = candidates.into_iter().collect();
    candidates.sort_by_key(|(key, leaves)| (std::cmp::Reverse(leaves.len()), *key));
    let mut taken = vec![false; tree.leaves.len()];
    let mut groups = Vec::new();
    for ((node, closure), leaves) in candidates {
        let free: Vec<usize> = leaves.into_iter().filter(|&i| !taken[i]).collect();
        let Some(outer) = &tree.boxes[node] else { continue };
        if free.len() >= 2 {
            free.iter().for_each(|&i| taken[i] = true);
            groups.push(Group { shared: Some((outer.clone(), closure)), leaves: free });
        }
    }
    let alone = (0..tree.leaves.len()).filter(|&i| !taken[i]);
    groups.extend(alone.map(|i| Group { shared: None, leaves: vec![i] }));
    groups
}

/// The number of leaves, and how many of them closed only without their hint.
fn check_with<const N: usize>(cond: &Condition, proof: &Proof) -> Result<(usize, usize), String> {
    let tree = decode(&proof.tree, &proof.hints, &proof.shares, &domain_box(cond))?;
    let groups = plan(&tree);
    // Per group: how many leaves closed only without their hint, or the first that did
    // not close at all.
    let results: Vec<Result<usize, usize>> = groups
        .par_iter()
        .map_init(|| Checker::<N>::new(cond), |checker, group| checker.close_group(group, &tree.leaves))
        .collect();
    if let Some(i) = results.iter().filter_map(|r| r.err()).min() {
        let bx = describe_box(&tree.leaves[i].bx);
        return Err(format!("condition `{}`: leaf {i} does not close: {bx}", cond.spec.name));
    }
    Ok((tree.leaves.len(), results.into_iter().flatten().sum()))
}

fn describe_box(bx: &[Interval]) -> String {
    let parts: Vec<String> = bx.iter().map(|b| format!("[{:e}, {:e}]", b.lo, b.hi)).collect();
    parts.join(" × ")
}
