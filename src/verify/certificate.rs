//! Certificates (`zubov-certificate/1`, documented in the README) and the independent
//! checker. The checker trusts nothing it can recompute: it rebuilds every condition from
//! the claim and the problem, replays the split tree from the domain, and re-judges every
//! leaf with interval arithmetic.

use super::claims::{Claim, ProblemView};
use super::enclose::{BoxStatus, Enclosure, Evaluator};
use super::search::{decode_leaves, domain_box, SearchStats};
use super::{Condition, ConditionSpec, Functions, Subject};
use crate::num::Interval;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

pub const FORMAT: &str = "zubov-certificate/1";

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Proof {
    /// The split tree in preorder: `.` a leaf, a base-36 digit the dimension split at its
    /// midpoint (left half first).
    pub tree: String,
    /// How the search went (informational; the checker recomputes what it needs).
    pub search: SearchStats,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ProvedCondition {
    pub condition: ConditionSpec,
    pub proof: Proof,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Certificate {
    pub format: String,
    pub claim: Claim,
    pub problem: ProblemView,
    /// The functions the claim is about: `network` (weights as exact f64) and/or `nu`.
    #[serde(flatten)]
    pub subject: Subject,
    pub conditions: Vec<ProvedCondition>,
}

impl Certificate {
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
}

#[derive(Clone, Debug)]
pub struct CheckReport {
    pub leaves: usize,
    pub seconds: f64,
}

/// Re-verify a certificate from its contents alone.
pub fn check(cert: &Certificate) -> Result<CheckReport, String> {
    let start = Instant::now();
    if cert.format != FORMAT {
        return Err(format!("unknown format \"{}\" (expected \"{FORMAT}\")", cert.format));
    }
    let expected = cert.claim.conditions(&cert.problem);
    if expected.len() != cert.conditions.len() {
        return Err(format!(
            "the claim needs {} condition(s), the certificate has {}",
            expected.len(),
            cert.conditions.len()
        ));
    }
    let functions = cert.functions()?;
    let mut leaves = 0;
    for (want, got) in expected.into_iter().zip(&cert.conditions) {
        if want != got.condition {
            return Err(format!("condition `{}` is not the one the claim requires", got.condition.name));
        }
        let cond = Condition::compile(want, &functions)?;
        leaves += check_condition(&cond, &got.proof.tree)?;
    }
    Ok(CheckReport { leaves, seconds: start.elapsed().as_secs_f64() })
}

/// Replay the tree and close every leaf; the first leaf that does not close is the error.
fn check_condition(cond: &Condition, tree: &str) -> Result<usize, String> {
    if cond.dim() > crate::num::DUAL_MAX {
        return Err(format!("conditions have at most {} variables", crate::num::DUAL_MAX));
    }
    crate::with_dual_width!(cond.dim(), check_with(cond, tree))
}

fn check_with<const N: usize>(cond: &Condition, tree: &str) -> Result<usize, String> {
    let boxes = decode_leaves(tree, &domain_box(cond))?;
    let failures: Vec<Option<usize>> = boxes
        .par_chunks(64)
        .enumerate()
        .map_init(
            || Evaluator::<N>::new(cond, Enclosure::Both),
            |ev, (c, chunk)| {
                chunk
                    .iter()
                    .position(|bx| !matches!(ev.judge(bx, false), BoxStatus::Proved | BoxStatus::PremiseInfeasible))
                    .map(|i| c * 64 + i)
            },
        )
        .collect();
    if let Some(i) = failures.into_iter().flatten().next() {
        return Err(format!("condition `{}`: leaf {i} does not close: {}", cond.spec.name, describe_box(&boxes[i])));
    }
    Ok(boxes.len())
}

fn describe_box(bx: &[Interval]) -> String {
    let parts: Vec<String> = bx.iter().map(|b| format!("[{:e}, {:e}]", b.lo, b.hi)).collect();
    parts.join(" × ")
}
