//! Branch-and-bound over the condition's domain, level by level in parallel. The tree of
//! splits is the proof; levels are processed in a fixed order, so the verdict and the tree
//! do not depend on the thread count (only a time limit can make a run end earlier).

use super::enclose::{BoxStatus, Closure, Enclosure, Evaluator};
use super::Condition;
use crate::num::Interval;
use crate::sim::halton_points;
use rayon::prelude::*;
use std::time::{Duration, Instant};

#[derive(Clone, Debug)]
pub struct Limits {
    pub max_boxes: usize,
    pub max_depth: usize,
    pub time: Duration,
    /// Points sampled for a counterexample before the search.
    pub samples: usize,
    /// An instant after which a search ends in unknown: a budget shared by many searches.
    pub deadline: Option<Instant>,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_boxes: 4_000_000, max_depth: 80, time: Duration::from_secs(600), samples: 20_000, deadline: None }
    }
}

impl Limits {
    /// These limits, and no search past `budget` from now.
    pub fn within(&self, budget: Duration) -> Limits {
        let deadline = Instant::now() + budget;
        Limits { deadline: Some(self.deadline.map_or(deadline, |d| d.min(deadline))), ..self.clone() }
    }

    fn past_deadline(&self) -> bool {
        self.deadline.is_some_and(|d| Instant::now() >= d)
    }
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct SearchStats {
    /// Boxes judged (internal nodes and leaves).
    pub boxes: usize,
    pub leaves: usize,
    pub depth: usize,
    pub seconds: f64,
}

impl SearchStats {
    pub fn boxes_per_second(&self) -> f64 {
        self.boxes as f64 / self.seconds.max(1e-9)
    }
}

#[derive(Clone, Debug)]
pub enum Outcome {
    /// Every leaf closed. `tree` is the split tree in preorder and `hints` how each leaf
    /// closed (see `encode`); `reopenable` the preorder indices of the leaves closed only
    /// because a premise value lay above its upper bound (see `Prior`).
    Proved { tree: String, hints: String, reopenable: Vec<usize>, stats: SearchStats },
    /// A point where the premise holds and a conclusion fails.
    Refuted { point: Vec<f64>, stats: SearchStats },
    /// A limit was reached, or a box could not be decided nor split.
    Unknown { reason: String, stats: SearchStats },
}

impl Outcome {
    pub fn stats(&self) -> &SearchStats {
        match self {
            Outcome::Proved { stats, .. } | Outcome::Refuted { stats, .. } | Outcome::Unknown { stats, .. } => stats,
        }
    }

    pub fn verdict(&self) -> &'static str {
        match self {
            Outcome::Proved { .. } => "proved",
            Outcome::Refuted { .. } => "refuted",
            Outcome::Unknown { .. } => "unknown",
        }
    }
}

/// The two halves of `bx` at the midpoint of dimension `d` (shared with the checker's
/// replay, so both produce bit-identical boxes).
pub fn split_box(bx: &[Interval], d: usize) -> (Vec<Interval>, Vec<Interval>) {
    let m = bx[d].mid();
    let mut left = bx.to_vec();
    let mut right = bx.to_vec();
    left[d].hi = m;
    right[d].lo = m;
    (left, right)
}

pub fn domain_box(cond: &Condition) -> Vec<Interval> {
    cond.spec.domain.iter().map(|[lo, hi]| Interval::new(*lo, *hi)).collect()
}

/// A proof to build on: a condition that differs from the one searched only in premise
/// upper bounds that the new one raises (the next level of a bisection), with the same
/// functions. Every leaf of its tree that was proved, or closed by a premise value below
/// its lower bound, stays closed under the new condition; only its `reopenable` leaves are
/// judged again, so a bisection does not re-prove the part of the band it has proved.
pub struct Prior<'a> {
    pub spec: &'a super::ConditionSpec,
    pub tree: &'a str,
    pub hints: &'a str,
    pub reopenable: &'a [usize],
}

impl Prior<'_> {
    /// Whether `spec` is `self.spec` with premise upper bounds raised or kept.
    fn extends_to(&self, spec: &super::ConditionSpec) -> bool {
        let old = self.spec;
        let raised = |a: &super::Atom, b: &super::Atom| {
            a.expr == b.expr
                && a.lo == b.lo
                && a.strict == b.strict
                && match (a.hi, b.hi) {
                    (Some(h0), Some(h1)) => h1 >= h0,
                    (_, None) => true,
                    (None, Some(_)) => false,
                }
        };
        old.variables == spec.variables
            && old.domain == spec.domain
            && old.conclusion == spec.conclusion
            && old.premise.len() == spec.premise.len()
            && old.premise.iter().zip(&spec.premise).all(|(a, b)| raised(a, b))
    }
}

/// Boxes of a tree, each with its node index.
type Leaves = Vec<(usize, Vec<Interval>)>;

/// A leaf of a decoded tree: its box, and how it closed if the certificate says.
pub struct Leaf {
    pub bx: Vec<Interval>,
    pub hint: Option<Closure>,
}

#[derive(Clone, Copy)]
enum Node {
    Open,
    /// Closed, as `hint` says where known; `reopenable` as in `Outcome::Proved`.
    Leaf {
        reopenable: bool,
        hint: Option<Closure>,
    },
    /// Split along `dim`; the children are nodes `left` and `left + 1`.
    Split {
        dim: usize,
        left: usize,
    },
}

/// Prove or refute `cond`.
pub fn search(cond: &Condition, mode: Enclosure, limits: &Limits) -> Outcome {
    search_from(cond, mode, limits, None)
}

/// Prove or refute `cond`, building on `prior`'s tree when `cond` extends its condition
/// (from scratch otherwise). Counted in `stats`: only the boxes this search judged.
pub fn search_from(cond: &Condition, mode: Enclosure, limits: &Limits, prior: Option<&Prior>) -> Outcome {
    if cond.dim() > crate::num::DUAL_MAX {
        return unknown(format!("conditions have at most {} variables", crate::num::DUAL_MAX), SearchStats::default());
    }
    let prior = prior.filter(|p| p.extends_to(&cond.spec));
    crate::with_dual_width!(cond.dim(), search_with(cond, mode, limits, prior))
}

/// The tree to start from: the root alone, or `prior`'s tree with its reopenable leaves
/// open (the frontier).
fn starting_tree(cond: &Condition, prior: Option<&Prior>) -> (Vec<Node>, Leaves) {
    let domain = domain_box(cond);
    let Some(prior) = prior else {
        return (vec![Node::Open], vec![(0, domain)]);
    };
    let Ok((mut nodes, leaves)) = decode_nodes(prior.tree, prior.hints, &domain) else {
        return (vec![Node::Open], vec![(0, domain)]);
    };
    let mut frontier = Vec::with_capacity(prior.reopenable.len());
    for &k in prior.reopenable {
        if let Some((node, bx)) = leaves.get(k) {
            nodes[*node] = Node::Open;
            frontier.push((*node, bx.clone()));
        }
    }
    (nodes, frontier)
}

fn search_with<const N: usize>(cond: &Condition, mode: Enclosure, limits: &Limits, prior: Option<&Prior>) -> Outcome {
    let start = Instant::now();
    let mut stats = SearchStats::default();
    let finish = |mut stats: SearchStats| {
        stats.seconds = start.elapsed().as_secs_f64();
        stats
    };
    if let Some(point) = sample_counterexample(cond, limits.samples) {
        return Outcome::Refuted { point, stats: finish(stats) };
    }
    let (mut nodes, mut frontier) = starting_tree(cond, prior);
    let mut depth = 0;
    // A spinner on a terminal (hidden otherwise): long proofs show they are moving.
    let spinner = indicatif::ProgressBar::new_spinner();
    spinner.set_prefix(cond.spec.name.clone());
    let style = indicatif::ProgressStyle::with_template("{prefix:>14} {spinner} {msg} {elapsed_precise}");
    spinner.set_style(style.unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()));
    let finish = |stats: SearchStats| {
        spinner.finish_and_clear();
        finish(stats)
    };
    while !frontier.is_empty() {
        spinner.set_message(format!("depth {depth}: {} open boxes, {} judged", frontier.len(), stats.boxes));
        if depth > limits.max_depth {
            return unknown(format!("depth limit {} reached", limits.max_depth), finish(stats));
        }
        if stats.boxes + frontier.len() > limits.max_boxes {
            return unknown(format!("box limit {} reached", limits.max_boxes), finish(stats));
        }
        if start.elapsed() > limits.time {
            return unknown(format!("time limit {:.0} s reached", limits.time.as_secs_f64()), finish(stats));
        }
        if limits.past_deadline() {
            return unknown("the stage's time budget is spent".into(), finish(stats));
        }
        let statuses: Vec<BoxStatus> = frontier
            .par_iter()
            .map_init(|| Evaluator::<N>::new(cond, mode), |ev, (_, bx)| ev.judge(bx, true))
            .collect();
        stats.boxes += frontier.len();
        stats.depth = depth;
        if let Some(point) = statuses.iter().find_map(|s| match s {
            BoxStatus::Counterexample(p) => Some(p.clone()),
            _ => None,
        }) {
            return Outcome::Refuted { point, stats: finish(stats) };
        }
        if statuses.contains(&BoxStatus::Stuck) {
            return unknown("a box too small to split could not be decided".into(), finish(stats));
        }
        let mut next = Vec::new();
        for ((node, bx), status) in frontier.into_iter().zip(statuses) {
            if let BoxStatus::Split(dim) = status {
                let left = nodes.len();
                nodes.push(Node::Open);
                nodes.push(Node::Open);
                nodes[node] = Node::Split { dim, left };
                let (l, r) = split_box(&bx, dim);
                next.push((left, l));
                next.push((left + 1, r));
            } else {
                let reopenable = matches!(status, BoxStatus::PremiseInfeasible { above: true, .. });
                nodes[node] = Node::Leaf { reopenable, hint: status.closure() };
            }
        }
        frontier = next;
        depth += 1;
    }
    let (tree, hints, reopenable) = encode(&nodes);
    stats.leaves = hints.len();
    Outcome::Proved { tree, hints, reopenable, stats: finish(stats) }
}

fn unknown(reason: String, stats: SearchStats) -> Outcome {
    Outcome::Unknown { reason, stats }
}

/// The tree in preorder: `.` for a leaf, the split dimension as a base-36 digit otherwise;
/// the hints, one letter per leaf in preorder (`Closure::letter`, `.` where unknown); and
/// the preorder indices of the reopenable leaves.
fn encode(nodes: &[Node]) -> (String, String, Vec<usize>) {
    let mut out = String::with_capacity(nodes.len());
    let mut hints = String::with_capacity(nodes.len() / 2 + 1);
    let mut reopenable = Vec::new();
    let mut stack = vec![0usize];
    while let Some(i) = stack.pop() {
        match nodes[i] {
            Node::Split { dim, left } => {
                out.push(std::char::from_digit(dim as u32, 36).unwrap_or('?'));
                stack.push(left + 1);
                stack.push(left);
            }
            leaf => {
                if let Node::Leaf { reopenable: true, .. } = leaf {
                    reopenable.push(hints.len());
                }
                let hint = if let Node::Leaf { hint: Some(h), .. } = leaf { h.letter() } else { '.' };
                hints.push(hint);
                out.push('.');
            }
        }
    }
    (out, hints, reopenable)
}

/// The leaves of an encoded tree over `domain` with their hints (`hints` empty: none), in
/// preorder; an error if the text is not exactly one complete tree, or the hints are not
/// one known letter per leaf.
pub fn decode_leaves(tree: &str, hints: &str, domain: &[Interval]) -> Result<Vec<Leaf>, String> {
    decode_families(tree, hints, domain).map(|(leaves, _)| leaves)
}

/// Leaves of a decoded tree that share a parent box, for the checker: two sibling leaves
/// with their parent's box, or a leaf whose sibling is split further, with its own box.
pub struct Family {
    pub outer: Vec<Interval>,
    /// A range of the preorder leaves.
    pub leaves: std::ops::Range<usize>,
}

/// The leaves of an encoded tree as `decode_leaves` gives them, and their families in
/// preorder: every leaf lies in one family and inside its box.
pub fn decode_families(tree: &str, hints: &str, domain: &[Interval]) -> Result<(Vec<Leaf>, Vec<Family>), String> {
    let (nodes, leaves) = decode_nodes(tree, hints, domain)?;
    let is_leaf = |node: usize| matches!(nodes[node], Node::Leaf { .. });
    let mut families: Vec<Family> = Vec::new();
    let mut stack = vec![(0usize, domain.to_vec())];
    while let Some((node, bx)) = stack.pop() {
        // Preorder: the family's leaves are the next ones.
        let first = families.last().map_or(0, |f| f.leaves.end);
        match nodes[node] {
            Node::Split { left, .. } if is_leaf(left) && is_leaf(left + 1) => {
                families.push(Family { outer: bx, leaves: first..first + 2 });
            }
            Node::Split { dim, left } => {
                let (l, r) = split_box(&bx, dim);
                stack.push((left + 1, r));
                stack.push((left, l));
            }
            _ => families.push(Family { outer: bx, leaves: first..first + 1 }),
        }
    }
    let hint = |node: usize| if let Node::Leaf { hint, .. } = nodes[node] { hint } else { None };
    Ok((leaves.into_iter().map(|(node, bx)| Leaf { hint: hint(node), bx }).collect(), families))
}

/// Each leaf's hint from its letter (`.` unknown), `None` for all where `hints` is empty.
fn parse_hints(hints: &str, leaves: usize) -> Result<Vec<Option<Closure>>, String> {
    if hints.is_empty() {
        return Ok(vec![None; leaves]);
    }
    if hints.chars().count() != leaves {
        return Err(format!("hints: {} letters for {leaves} leaves", hints.chars().count()));
    }
    hints
        .chars()
        .enumerate()
        .map(|(k, c)| match (c, Closure::from_letter(c)) {
            ('.', _) => Ok(None),
            (_, Some(h)) => Ok(Some(h)),
            _ => Err(format!("hints: bad letter `{c}` at {k}")),
        })
        .collect()
}

/// The nodes of an encoded tree (leaves closed, not reopenable, with their hints) and its
/// leaves in preorder, each with its node index and box.
fn decode_nodes(tree: &str, hints: &str, domain: &[Interval]) -> Result<(Vec<Node>, Leaves), String> {
    let mut nodes = vec![Node::Open];
    let mut leaves = Vec::new();
    let mut stack = vec![(0usize, domain.to_vec())];
    for (k, c) in tree.chars().enumerate() {
        let Some((node, bx)) = stack.pop() else {
            return Err(format!("split tree: extra entries after the tree ends (at {k})"));
        };
        if c == '.' {
            nodes[node] = Node::Leaf { reopenable: false, hint: None };
            leaves.push((node, bx));
            continue;
        }
        let dim = c.to_digit(36).map(|d| d as usize).filter(|&d| d < domain.len());
        let Some(dim) = dim else {
            return Err(format!("split tree: bad entry `{c}` at {k}"));
        };
        let left = nodes.len();
        nodes.extend([Node::Open, Node::Open]);
        nodes[node] = Node::Split { dim, left };
        let (l, r) = split_box(&bx, dim);
        stack.push((left + 1, r));
        stack.push((left, l));
    }
    if !stack.is_empty() {
        return Err("split tree: the tree is incomplete".into());
    }
    for ((node, _), hint) in leaves.iter().zip(parse_hints(hints, leaves.len())?) {
        nodes[*node] = Node::Leaf { reopenable: false, hint };
    }
    Ok((nodes, leaves))
}

/// Dense sampling before the search: the first Halton point where the premise holds and a
/// conclusion fails in f64 and, confirmed, by interval evaluation at the point.
fn sample_counterexample(cond: &Condition, samples: usize) -> Option<Vec<f64>> {
    if samples == 0 || cond.dim() > 16 {
        return None;
    }
    let points = halton_points(&cond.spec.domain, samples);
    let hits: Vec<Option<Vec<f64>>> = points
        .par_chunks(256)
        .map_init(
            || Evaluator::<1>::new(cond, Enclosure::Natural),
            |ev, chunk| chunk.iter().find(|p| ev.refutes(p)).cloned(),
        )
        .collect();
    hits.into_iter().flatten().next()
}
