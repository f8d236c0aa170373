//! Branch-and-bound over the condition's domain, level by level in parallel. The tree of
//! splits is the proof; levels are processed in a fixed order, so the verdict and the tree
//! do not depend on the thread count (only a time limit can make a run end earlier).

use super::enclose::{Bounds, BoxStatus, Closure, Enclosure, Evaluator, Relies};
use super::Condition;
use crate::num::Interval;
use crate::sim::halton_point;
use rayon::prelude::*;
use std::sync::Arc;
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

    /// These limits with the deadline, if any, `reserve` earlier, so that the time left
    /// after it stays for a search that must follow.
    pub fn reserving(&self, reserve: Duration) -> Limits {
        let deadline = self.deadline.map(|d| d.checked_sub(reserve).unwrap_or_else(Instant::now));
        Limits { deadline, ..self.clone() }
    }

    /// The time to the deadline (zero past it), if there is one.
    pub fn remaining(&self) -> Option<Duration> {
        self.deadline.map(|d| d.saturating_duration_since(Instant::now()))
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

    /// `verdict` with what was spent: `proved in 12.3 s (45678 boxes)`.
    pub fn summary(&self, verdict: Verdict) -> String {
        format!("{verdict} in {:.1} s ({} boxes)", self.seconds, self.boxes)
    }
}

/// What a search concluded, ordered from best to worst, so that a claim's verdict is the
/// worst of its conditions' (`Verified::verdict`): one refutation refutes the claim, one
/// condition left open leaves it unknown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Verdict {
    Proved,
    Unknown,
    Refuted,
}

impl Verdict {
    pub fn name(self) -> &'static str {
        match self {
            Verdict::Proved => "proved",
            Verdict::Unknown => "unknown",
            Verdict::Refuted => "refuted",
        }
    }
}

impl std::fmt::Display for Verdict {
    /// The name, padded as the format asks (`{:<8}`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

#[derive(Clone, Debug)]
pub enum Outcome {
    /// Every leaf closed. `tree` is the split tree in preorder, `hints` how each leaf
    /// closed and `shares` which ancestors' bounds close it too (see `encode`);
    /// `reopenable` the preorder indices of the leaves closed only because a premise value
    /// lay above its upper bound, or proved only where a premise upper bound holds (see
    /// `Prior`).
    Proved { tree: String, hints: String, shares: String, reopenable: Vec<usize>, stats: SearchStats },
    /// A point where the premise holds and a conclusion fails.
    Refuted { point: Vec<f64>, stats: SearchStats },
    /// A limit was reached, or a box could not be decided nor split; `open` says where the
    /// boxes still open lay (`None` where the search did not start).
    Unknown { reason: String, stats: SearchStats, open: Option<OpenBoxes> },
}

/// Where the boxes an unknown search left open lie: how many, the middle 90 % of their
/// centres in each variable, and the range of each premise atom's value at those centres
/// (of at most `OPEN_SAMPLE` boxes, evenly spaced through the frontier). What a user needs
/// to see which part of the condition, and which level, the search could not decide.
#[derive(Clone, Debug, PartialEq)]
pub struct OpenBoxes {
    pub count: usize,
    pub centres: Vec<[f64; 2]>,
    pub premise_values: Vec<[f64; 2]>,
}

/// At most this many open boxes are summarised (a frontier may hold millions).
const OPEN_SAMPLE: usize = 10_000;

impl OpenBoxes {
    fn of(cond: &Condition, boxes: &[&[Interval]]) -> Option<OpenBoxes> {
        let step = boxes.len().div_ceil(OPEN_SAMPLE).max(1);
        let centres: Vec<Vec<f64>> =
            boxes.iter().step_by(step).map(|bx| bx.iter().map(|b| b.mid()).collect()).collect();
        if centres.is_empty() {
            return None;
        }
        // The premise's part of the tape alone: the conclusions' values are not reported.
        let values: Vec<Vec<f64>> = centres.iter().map(|c| cond.premise_tape.eval_vec(c)).collect();
        let middle = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
            [at(0.05), at(0.95)]
        };
        let range = |v: Vec<f64>| {
            v.into_iter()
                .filter(|x| !x.is_nan())
                .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], x| [lo.min(x), hi.max(x)])
        };
        Some(OpenBoxes {
            count: boxes.len(),
            centres: (0..cond.dim()).map(|i| middle(centres.iter().map(|c| c[i]).collect())).collect(),
            premise_values: (0..cond.n_premise()).map(|j| range(values.iter().map(|v| v[j]).collect())).collect(),
        })
    }

    /// One line: `42394 boxes open, the middle 90 % of their centres at x1 in [a, b], …; at
    /// those centres V(x1, x2, x3) in [c, d], …`.
    pub fn describe(&self, cond: &Condition) -> String {
        // Four decimals where they show four significant digits or more, an exponent below.
        let short = |x: f64| if x == 0.0 || x.abs() >= 0.1 { format!("{x:.4}") } else { format!("{x:.3e}") };
        let within = |name: &str, [lo, hi]: [f64; 2]| match lo <= hi {
            true => format!("{name} in [{}, {}]", short(lo), short(hi)),
            false => format!("{name} undefined"),
        };
        let centres: Vec<String> = cond.spec.variables.iter().zip(&self.centres).map(|(v, &r)| within(v, r)).collect();
        let premise: Vec<String> =
            cond.atoms().iter().zip(&self.premise_values).map(|(a, &r)| within(&a.expr, r)).collect();
        let mut line = format!("{} boxes open, the middle 90 % of their centres at {}", self.count, centres.join(", "));
        if !premise.is_empty() {
            line += &format!("; at those centres {}", premise.join(", "));
        }
        line
    }
}

impl Outcome {
    pub fn stats(&self) -> &SearchStats {
        match self {
            Outcome::Proved { stats, .. } | Outcome::Refuted { stats, .. } | Outcome::Unknown { stats, .. } => stats,
        }
    }

    pub fn verdict(&self) -> Verdict {
        match self {
            Outcome::Proved { .. } => Verdict::Proved,
            Outcome::Refuted { .. } => Verdict::Refuted,
            Outcome::Unknown { .. } => Verdict::Unknown,
        }
    }

    /// The verdict with what the search spent (`SearchStats::summary`).
    pub fn summary(&self) -> String {
        self.stats().summary(self.verdict())
    }

    /// Why an unknown search stopped and where its open boxes lay (`OpenBoxes::describe`),
    /// each after a "; ": what a log of attempts adds to each summary, so that a reader
    /// knows which limit to raise; empty for the other verdicts.
    pub fn unknown_note(&self, cond: &Condition) -> String {
        match self {
            Outcome::Unknown { reason, open: Some(open), .. } => format!("; {reason}; {}", open.describe(cond)),
            Outcome::Unknown { reason, open: None, .. } => format!("; {reason}"),
            _ => String::new(),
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
/// functions. Every leaf of its tree that was proved without relying on a premise upper
/// bound, or closed by a premise value below its lower bound, stays closed under the new
/// condition; only its `reopenable` leaves are judged again, so a bisection does not
/// re-prove the part of the band it has proved.
pub struct Prior<'a> {
    pub spec: &'a super::ConditionSpec,
    pub tree: &'a str,
    pub hints: &'a str,
    pub shares: &'a str,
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

#[derive(Clone, Copy)]
enum Node {
    Open,
    /// Closed, as `hint` says where known; `reopenable` as in `Outcome::Proved`; `shares`
    /// the ancestors whose bounds close it too (`Evaluator::judge_sharing`).
    Leaf {
        reopenable: bool,
        hint: Option<Closure>,
        shares: u8,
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
        let reason = format!("conditions have at most {} variables", crate::num::DUAL_MAX);
        return Outcome::Unknown { reason, stats: SearchStats::default(), open: None };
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
    let Ok(Nodes { mut nodes, leaves, .. }) = decode_nodes(prior.tree, prior.hints, prior.shares, &domain) else {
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

/// The bytes a search holds per box it judges in `dim` variables, for refusing box limits
/// that cannot fit: its node in the tree, its share of the widest frontier (the box and the
/// bounds of its ancestors) and of the judgements, and its letters in the proof (measured
/// on the rigid rod, four variables: about 0.45 kB a box, all of the process).
pub fn bytes_per_box(dim: usize) -> usize {
    256 + 64 * dim
}

/// Why a search stopped at `max_boxes`: the limit it was given, or the memory, which held
/// fewer boxes than that.
fn box_limit_reason(max_boxes: usize, limit: usize) -> String {
    if max_boxes < limit {
        format!(
            "box limit {max_boxes} reached: the free memory holds no more boxes than that (the limit set is {limit})"
        )
    } else {
        format!("box limit {limit} reached")
    }
}

/// How many ancestors' bounds a leaf is tried with (`Evaluator::judge_sharing`): one
/// hexadecimal digit of bits per leaf in the certificate. On the 2-D decrease benchmark,
/// sharing over up to four ancestors leaves the checker 388 second-order evaluations for
/// its 902 second-order leaves, against 623 with the parent's alone.
pub const SHARE_LEVELS: usize = 4;

/// At most this many bytes of kept bounds at a time, over the levels whose bounds the
/// frontier still holds: beyond it (frontiers of hundreds of thousands of boxes) a level's
/// bounds are not kept, and the leaves below it share less.
const BOUNDS_MEMORY: usize = 256 << 20;

/// The bytes of the bounds kept at the last levels, which the frontier may still hold.
#[derive(Default)]
struct KeptBounds(std::collections::VecDeque<usize>);

impl KeptBounds {
    /// Whether the next level's bounds, of `bytes`, fit within `BOUNDS_MEMORY` beside those
    /// of the levels above it that its boxes still hold; counted if so.
    fn admit(&mut self, bytes: usize) -> bool {
        let keep = self.0.iter().sum::<usize>() + bytes <= BOUNDS_MEMORY;
        self.0.push_back(if keep { bytes } else { 0 });
        if self.0.len() >= SHARE_LEVELS {
            self.0.pop_front();
        }
        keep
    }
}

/// A box to judge, with the bounds kept from its nearest ancestors (nearest first).
struct OpenBox<const N: usize> {
    node: usize,
    bx: Vec<Interval>,
    ancestors: Vec<Arc<Bounds<N>>>,
}

/// A box's judgement: its status, the ancestors that would close it too (bits, see
/// `judge_sharing`), and its own bounds where it is split.
struct Judged<const N: usize> {
    status: BoxStatus,
    shares: u8,
    bounds: Option<Bounds<N>>,
}

fn judge<const N: usize>(ev: &mut Evaluator<N>, open: &OpenBox<N>) -> Judged<N> {
    let (status, shares) = ev.judge_sharing(&open.bx, &open.ancestors);
    let bounds = if matches!(status, BoxStatus::Split(_)) { ev.bounds(&open.bx) } else { None };
    Judged { status, shares, bounds }
}

/// Judge every box of a depth in parallel, `judged` after each; `None` for a box left
/// unjudged because `timed_out` (checked before each box: a depth of many boxes would
/// otherwise run past the time limits by as long as it takes).
fn judge_depth<const N: usize>(
    cond: &Condition,
    mode: Enclosure,
    frontier: &[OpenBox<N>],
    judged: &(dyn Fn() + Sync),
    timed_out: &(dyn Fn() -> bool + Sync),
) -> Vec<Option<Judged<N>>> {
    frontier
        .par_iter()
        .map_init(
            || Evaluator::<N>::new(cond, mode),
            |ev, open| {
                let j = (!timed_out()).then(|| judge(ev, open))?;
                judged();
                Some(j)
            },
        )
        .collect()
}

/// Record a depth's judgements in the tree: each closed box a leaf, each split box's halves
/// the next depth's frontier (returned), with the bounds kept for them where memory allows.
fn grow<const N: usize>(
    nodes: &mut Vec<Node>,
    kept: &mut KeptBounds,
    frontier: Vec<OpenBox<N>>,
    judged: Vec<Judged<N>>,
) -> Vec<OpenBox<N>> {
    let splits = judged.iter().filter(|j| matches!(j.status, BoxStatus::Split(_))).count();
    let level_bytes = judged.iter().find_map(|j| j.bounds.as_ref()).map_or(0, |b| splits * b.size());
    let keep_bounds = kept.admit(level_bytes);
    let mut next = Vec::with_capacity(2 * splits);
    for (open, j) in frontier.into_iter().zip(judged) {
        if let BoxStatus::Split(dim) = j.status {
            let left = nodes.len();
            nodes.push(Node::Open);
            nodes.push(Node::Open);
            nodes[open.node] = Node::Split { dim, left };
            let (l, r) = split_box(&open.bx, dim);
            let ancestors = match j.bounds.filter(|_| keep_bounds) {
                Some(b) => std::iter::once(Arc::new(b)).chain(open.ancestors).take(SHARE_LEVELS).collect(),
                None => Vec::new(),
            };
            next.push(OpenBox { node: left, bx: l, ancestors: ancestors.clone() });
            next.push(OpenBox { node: left + 1, bx: r, ancestors });
        } else {
            let reopenable = matches!(
                j.status,
                BoxStatus::PremiseInfeasible { above: true, .. }
                    | BoxStatus::Proved { relies: Relies::AnUpperBound, .. }
            );
            nodes[open.node] = Node::Leaf { reopenable, hint: j.status.closure(), shares: j.shares };
        }
    }
    next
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
    let (mut nodes, start_boxes) = starting_tree(cond, prior);
    let mut frontier: Vec<OpenBox<N>> =
        start_boxes.into_iter().map(|(node, bx)| OpenBox { node, bx, ancestors: Vec::new() }).collect();
    let mut depth = 0;
    let mut kept = KeptBounds::default();
    // A spinner on a terminal (hidden otherwise): long proofs show they are moving.
    let spinner = crate::progress::spinner(&cond.spec.name, "judged");
    let finish = |stats: SearchStats| {
        spinner.finish_and_clear();
        finish(stats)
    };
    // No more boxes than the memory free at the start holds: a search that would need more
    // ends in unknown instead of bringing the machine down.
    let memory_boxes = crate::system::available_memory().map_or(usize::MAX, |bytes| bytes / bytes_per_box(cond.dim()));
    let max_boxes = limits.max_boxes.min(memory_boxes);
    let timed_out = || start.elapsed() > limits.time || limits.past_deadline();
    let why_timed_out = || match start.elapsed() > limits.time {
        true => format!("time limit {:.0} s reached", limits.time.as_secs_f64()),
        false => "the stage's time budget is spent".to_string(),
    };
    let unknown = |reason: String, frontier: &[OpenBox<N>], stats| {
        let boxes: Vec<&[Interval]> = frontier.iter().map(|o| o.bx.as_slice()).collect();
        Outcome::Unknown { reason, stats: finish(stats), open: OpenBoxes::of(cond, &boxes) }
    };
    while !frontier.is_empty() {
        spinner.set_message(format!("depth {depth}: {} open boxes", frontier.len()));
        if depth > limits.max_depth {
            return unknown(format!("depth limit {} reached", limits.max_depth), &frontier, stats);
        }
        if stats.boxes + frontier.len() > max_boxes {
            return unknown(box_limit_reason(max_boxes, limits.max_boxes), &frontier, stats);
        }
        if timed_out() {
            return unknown(why_timed_out(), &frontier, stats);
        }
        let judged = judge_depth(cond, mode, &frontier, &|| spinner.inc(1), &timed_out);
        stats.boxes += judged.iter().flatten().count();
        stats.depth = depth;
        if let Some(point) = judged.iter().flatten().find_map(|j| match &j.status {
            BoxStatus::Counterexample(p) => Some(p.clone()),
            _ => None,
        }) {
            return Outcome::Refuted { point, stats: finish(stats) };
        }
        if judged.iter().any(Option::is_none) {
            return unknown(why_timed_out(), &frontier, stats);
        }
        let judged: Vec<Judged<N>> = judged.into_iter().flatten().collect();
        if judged.iter().any(|j| j.status == BoxStatus::Stuck) {
            return unknown("a box too small to split could not be decided".into(), &frontier, stats);
        }
        frontier = grow(&mut nodes, &mut kept, frontier, judged);
        depth += 1;
    }
    let (tree, hints, shares, reopenable) = encode(&nodes);
    stats.leaves = hints.len();
    Outcome::Proved { tree, hints, shares, reopenable, stats: finish(stats) }
}

/// The tree in preorder: `.` for a leaf, the split dimension as a base-36 digit otherwise;
/// the hints, one letter per leaf in preorder (`Closure::letter`, `.` where unknown); the
/// shares, one hexadecimal digit per leaf whose bit ℓ says that the bounds over its
/// (ℓ + 1)-th ancestor close it too (empty where none does); and the preorder indices of the
/// reopenable leaves.
fn encode(nodes: &[Node]) -> (String, String, String, Vec<usize>) {
    let mut out = String::with_capacity(nodes.len());
    let mut hints = String::with_capacity(nodes.len() / 2 + 1);
    let mut shares = String::with_capacity(nodes.len() / 2 + 1);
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
                let (hint, bits) = match leaf {
                    Node::Leaf { reopenable: again, hint, shares } => {
                        if again {
                            reopenable.push(hints.len());
                        }
                        (hint.map_or('.', |h| h.letter()), shares)
                    }
                    _ => ('.', 0),
                };
                hints.push(hint);
                shares.push(std::char::from_digit(u32::from(bits), 16).unwrap_or('0'));
                out.push('.');
            }
        }
    }
    if shares.chars().all(|c| c == '0') {
        shares.clear();
    }
    (out, hints, shares, reopenable)
}

/// A leaf of a decoded tree: its box, how it closed if the certificate says, and the
/// split nodes whose bounds the certificate says close it too, nearest first.
pub struct Leaf {
    pub bx: Vec<Interval>,
    pub hint: Option<Closure>,
    pub shared_with: Vec<usize>,
}

/// A decoded tree: its leaves in preorder, and the box of each split node by node index
/// (`None` for leaves), the boxes that `Leaf::shared_with` names.
pub struct Decoded {
    pub leaves: Vec<Leaf>,
    pub boxes: Vec<Option<Vec<Interval>>>,
}

/// The tree encoded in `tree`, `hints` and `shares` over `domain` (empty hints or shares:
/// none); an error if the text is not exactly one complete tree, or the hints or shares
/// are not one known letter or digit per leaf. Shares naming ancestors above the root are
/// ignored: like hints, they only say where to look.
pub fn decode(tree: &str, hints: &str, shares: &str, domain: &[Interval]) -> Result<Decoded, String> {
    let Nodes { nodes, leaves, parent, boxes } = decode_nodes(tree, hints, shares, domain)?;
    let leaves = leaves
        .into_iter()
        .map(|(node, bx)| {
            let Node::Leaf { hint, shares, .. } = nodes[node] else { unreachable!("a leaf node") };
            let ancestors = std::iter::successors(parent[node], |&a| parent[a]).take(SHARE_LEVELS);
            let shared_with = ancestors.enumerate().filter(|(l, _)| shares & (1 << l) != 0).map(|(_, a)| a).collect();
            Leaf { bx, hint, shared_with }
        })
        .collect();
    Ok(Decoded { leaves, boxes })
}

/// The leaves of an encoded tree, as `decode` gives them.
pub fn decode_leaves(tree: &str, hints: &str, shares: &str, domain: &[Interval]) -> Result<Vec<Leaf>, String> {
    decode(tree, hints, shares, domain).map(|d| d.leaves)
}

/// One item per leaf from one `unit` (a character) each of `text`, `none` for all where it
/// is empty.
fn per_leaf<T: Clone>(
    (text, what, unit): (&str, &str, &str),
    leaves: usize,
    none: T,
    item: impl Fn(char) -> Option<T>,
) -> Result<Vec<T>, String> {
    if text.is_empty() {
        return Ok(vec![none; leaves]);
    }
    if text.chars().count() != leaves {
        return Err(format!("{what}: {} {unit}s for {leaves} leaves", text.chars().count()));
    }
    let bad = |k: usize, c: char| format!("{what}: bad {unit} `{c}` at {k}");
    text.chars().enumerate().map(|(k, c)| item(c).ok_or_else(|| bad(k, c))).collect()
}

/// Each leaf's hint from its letter (`.` unknown).
fn parse_hints(hints: &str, leaves: usize) -> Result<Vec<Option<Closure>>, String> {
    per_leaf((hints, "hints", "letter"), leaves, None, |c| {
        if c == '.' {
            Some(None)
        } else {
            Closure::from_letter(c).map(Some)
        }
    })
}

/// Each leaf's share bits from its hexadecimal digit.
fn parse_shares(shares: &str, leaves: usize) -> Result<Vec<u8>, String> {
    per_leaf((shares, "shares", "digit"), leaves, 0, |c| c.to_digit(16).map(|d| d as u8))
}

/// A decoded tree's nodes (leaves closed, not reopenable, with their hints and shares),
/// its leaves in preorder with their node indices and boxes, and by node index each node's
/// parent and each split node's box.
struct Nodes {
    nodes: Vec<Node>,
    leaves: Leaves,
    parent: Vec<Option<usize>>,
    boxes: Vec<Option<Vec<Interval>>>,
}

fn decode_nodes(tree: &str, hints: &str, shares: &str, domain: &[Interval]) -> Result<Nodes, String> {
    let mut nodes = vec![Node::Open];
    let mut leaves = Vec::new();
    let (mut parent, mut boxes) = (vec![None], vec![None]);
    let mut stack = vec![(0usize, domain.to_vec())];
    for (k, c) in tree.chars().enumerate() {
        let Some((node, bx)) = stack.pop() else {
            return Err(format!("split tree: extra entries after the tree ends (at {k})"));
        };
        if c == '.' {
            nodes[node] = Node::Leaf { reopenable: false, hint: None, shares: 0 };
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
        parent.extend([Some(node), Some(node)]);
        boxes.extend([None, None]);
        let (l, r) = split_box(&bx, dim);
        boxes[node] = Some(bx);
        stack.push((left + 1, r));
        stack.push((left, l));
    }
    if !stack.is_empty() {
        return Err("split tree: the tree is incomplete".into());
    }
    let notes = parse_hints(hints, leaves.len())?.into_iter().zip(parse_shares(shares, leaves.len())?);
    for ((node, _), (hint, shares)) in leaves.iter().zip(notes) {
        nodes[*node] = Node::Leaf { reopenable: false, hint, shares };
    }
    Ok(Nodes { nodes, leaves, parent, boxes })
}

/// Dense sampling before the search: the first Halton point where the premise holds and a
/// conclusion fails in f64 and, confirmed, by interval evaluation at the point.
fn sample_counterexample(cond: &Condition, samples: usize) -> Option<Vec<f64>> {
    if samples == 0 || cond.dim() > 16 {
        return None;
    }
    // Points drawn chunk by chunk as they are judged: memory does not grow with `samples`.
    const CHUNK: usize = 256;
    let domain = &cond.spec.domain;
    (0..samples.div_ceil(CHUNK))
        .into_par_iter()
        .map_init(
            || Evaluator::<1>::new(cond, Enclosure::Natural),
            |ev, c| {
                (c * CHUNK..samples.min((c + 1) * CHUNK)).map(|i| halton_point(domain, i + 1)).find(|p| ev.refutes(p))
            },
        )
        .find_map_first(|hit| hit)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The report's attempt lines: the verdict, the seconds to a tenth, the boxes.
    #[test]
    fn a_summary_says_what_a_search_spent() {
        let stats = SearchStats { boxes: 45678, seconds: 12.34, ..SearchStats::default() };
        assert_eq!(stats.summary(Verdict::Proved), "proved in 12.3 s (45678 boxes)");
        let refuted = Outcome::Refuted { point: vec![0.0], stats };
        assert_eq!(refuted.summary(), "refuted in 12.3 s (45678 boxes)");
    }

    /// A claim's verdict is the worst of its conditions': the order says which is worse, and
    /// the printed name keeps the width a table asks for.
    #[test]
    fn verdicts_are_ordered_from_proved_to_refuted() {
        assert!(Verdict::Proved < Verdict::Unknown && Verdict::Unknown < Verdict::Refuted);
        let worst = [Verdict::Unknown, Verdict::Proved, Verdict::Refuted, Verdict::Proved].into_iter().max();
        assert_eq!(worst, Some(Verdict::Refuted));
        assert_eq!(format!("[{:<8}]", Verdict::Proved), "[proved  ]");
    }

    #[test]
    fn kept_bounds_stay_within_the_cap_over_the_levels_held() {
        const MIB: usize = 1 << 20;
        let mut kept = KeptBounds::default();
        assert!(kept.admit(100 * MIB));
        assert!(kept.admit(100 * MIB));
        // 300 MiB with the two levels above: refused, and not counted.
        assert!(!kept.admit(100 * MIB));
        assert!(kept.admit(50 * MIB));
        // The first level lies four above the next one, whose boxes no longer hold its
        // bounds: 100 + 0 + 50 held, and 100 more.
        assert!(kept.admit(100 * MIB));
        assert!(!kept.admit(110 * MIB));
        assert!(!kept.admit(BOUNDS_MEMORY + 1));
    }

    /// A reserve moves the deadline earlier by itself and leaves a search without a deadline
    /// without one.
    #[test]
    fn a_reserve_moves_the_deadline_earlier() {
        let budget = Limits::default().within(Duration::from_secs(100));
        let reserved = budget.reserving(Duration::from_secs(10));
        assert_eq!(budget.deadline.unwrap() - reserved.deadline.unwrap(), Duration::from_secs(10));
        let left = reserved.remaining().unwrap();
        assert!(left <= Duration::from_secs(90) && left > Duration::from_secs(80), "{left:?}");
        assert!(Limits::default().reserving(Duration::from_secs(10)).deadline.is_none());
        assert_eq!(Limits::default().remaining(), None);
        let spent = Limits::default().within(Duration::ZERO).reserving(Duration::from_secs(5));
        assert_eq!(spent.remaining(), Some(Duration::ZERO));
    }
}
