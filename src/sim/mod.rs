//! Simulation: trajectories in lockstep, the value data W̃_Ns of paper §VI-A, and the
//! empirical domain of attraction.
//!
//! All trajectories of one initial point advance together, `LANES` at a time, through the
//! one generic tape evaluator running over `Pack<LANES>`; initial points run in parallel.
//! Every point uses the same signal table, so results are identical for any thread count.

mod sampling;
mod signals;
pub mod spread;

pub use sampling::{halton_point, halton_points, uniform_points};
pub use signals::Signals;
pub use spread::ValueSpread;

use crate::num::{nan_max, Pack};
use crate::problem::expr::{Expr, Registers, Tape};
use crate::problem::Problem;
use rayon::prelude::*;

/// Trajectories evaluated together by one pass of the tape.
pub const LANES: usize = 8;
type Lanes = Pack<LANES>;

/// Once Σ Ψ reaches this, W̃ = 1 − e^(−V) equals 1 in f64 (e^(−40) < 2^(−53)), so the
/// remaining steps cannot change the result.
const SATURATED_SUM: f64 = 40.0;

/// The early-exit tolerance on W̃ (issue: the remaining sum may change W̃ by at most this).
pub const TAIL_TOLERANCE: f64 = 1e-9;

/// One step of every trajectory: outputs γ(x), α(x) and f(x, w), inputs [x, w].
pub struct Kernel {
    tape: Tape,
    n: usize,
    m: usize,
}

impl Kernel {
    /// `alpha` over the states (its `nu` already substituted), or `None` when only safety and
    /// the map are needed (empirical DOA).
    pub fn new(problem: &Problem, alpha: Option<&Expr>) -> Kernel {
        let (n, m) = (problem.n(), problem.m());
        let mut outputs = vec![problem.gamma_expr(), alpha.cloned().unwrap_or_else(Expr::zero)];
        outputs.extend(problem.map.iter().cloned());
        Kernel { tape: Tape::compile(&outputs, n + m), n, m }
    }
}

/// Scratch state for one initial point's trajectories.
struct Lockstep {
    /// State component `c` of trajectory `j` at `xs[c * count + j]`.
    xs: Vec<f64>,
    count: usize,
    regs: Registers<Lanes>,
    inputs: Vec<Lanes>,
    out: Vec<Lanes>,
}

impl Lockstep {
    fn new(kernel: &Kernel, signals: &Signals) -> Self {
        assert_eq!(signals.count % LANES, 0, "signal count must be a multiple of LANES");
        Lockstep {
            xs: vec![0.0; kernel.n * signals.count],
            count: signals.count,
            regs: Registers::new(),
            inputs: vec![Lanes::splat(0.0); kernel.n + kernel.m],
            out: vec![Lanes::splat(0.0); 2 + kernel.n],
        }
    }

    fn start(&mut self, x0: &[f64]) {
        for (c, &v) in x0.iter().enumerate() {
            self.xs[c * self.count..(c + 1) * self.count].fill(v);
        }
    }

    /// Evaluate lanes `j0..j0+LANES` at step `k`: fills `out` (γ, α, f) and moves the
    /// states to f(x, w).
    #[inline]
    fn advance(&mut self, kernel: &Kernel, signals: &Signals, k: usize, j0: usize) {
        let (n, m) = (kernel.n, kernel.m);
        for c in 0..n {
            let s = &self.xs[c * self.count + j0..c * self.count + j0 + LANES];
            self.inputs[c] = Lanes::load(s);
        }
        for c in 0..m {
            self.inputs[n + c] = Lanes::load(&signals.lanes(k, c)[j0..j0 + LANES]);
        }
        kernel.tape.eval(&self.inputs, &mut self.regs, &mut self.out);
        for c in 0..n {
            let s = &mut self.xs[c * self.count + j0..c * self.count + j0 + LANES];
            s.copy_from_slice(&self.out[2 + c].0);
        }
    }
}

impl Lanes {
    #[inline(always)]
    fn load(s: &[f64]) -> Lanes {
        let mut a = [0.0; LANES];
        a.copy_from_slice(s);
        Pack(a)
    }
}

/// W̃_Ns(x0) = 1 − exp(−Σ_{k=0}^{Ns} Ψ_k), Ψ_k = max_j γ(x_j(k)) · max_j α(x_j(k)) over the
/// trajectories of `signals` (paper §VI-A); 1 as soon as a trajectory leaves X.
///
/// Early exit (the bound documented in docs/method.md): at step k, if Ψ_k ≤ Ψ_{k−1} and
/// (Ns − k)·Ψ_k ≤ `TAIL_TOLERANCE`, stop. If Ψ stays non-increasing, the remaining terms sum
/// to at most (Ns − k)·Ψ_k and change W̃ by at most e^(−V_k)·(Ns − k)·Ψ_k ≤ that. Ψ is
/// non-increasing once all trajectories are inside a sublevel set of ν on which ν decreases
/// and α ∝ ν, as near an exponentially stable origin.
pub fn value_at(kernel: &Kernel, signals: &Signals, horizon: usize, x0: &[f64]) -> f64 {
    let mut ls = Lockstep::new(kernel, signals);
    value_with(&mut ls, kernel, signals, horizon, x0)
}

fn value_with(ls: &mut Lockstep, kernel: &Kernel, signals: &Signals, horizon: usize, x0: &[f64]) -> f64 {
    ls.start(x0);
    let mut sum = 0.0;
    let mut previous = f64::INFINITY;
    for k in 0..=horizon {
        let (mut gamma, mut alpha) = (0.0_f64, 0.0_f64);
        for j0 in (0..ls.count).step_by(LANES) {
            ls.advance(kernel, signals, k, j0);
            gamma = ls.out[0].0.iter().fold(gamma, |a, &b| nan_max(a, b));
            alpha = ls.out[1].0.iter().fold(alpha, |a, &b| nan_max(a, b));
        }
        let psi = gamma * alpha;
        if !gamma.is_finite() || psi.is_nan() {
            return 1.0; // a trajectory left X (γ = ∞) or the map is undefined there
        }
        sum += psi;
        if sum >= SATURATED_SUM {
            return 1.0;
        }
        if psi <= previous && (horizon - k) as f64 * psi <= TAIL_TOLERANCE {
            break;
        }
        previous = psi;
    }
    -f64::exp_m1(-sum)
}

/// `work` at every point in parallel, each worker with its own trajectory scratch;
/// `progress` is called once per finished point.
fn per_point<T: Send>(
    kernel: &Kernel,
    signals: &Signals,
    points: &[Vec<f64>],
    progress: &(dyn Fn() + Sync),
    work: impl Fn(&mut Lockstep, &[f64]) -> T + Sync,
) -> Vec<T> {
    points
        .par_iter()
        .map_init(
            || Lockstep::new(kernel, signals),
            |ls, x0| {
                let r = work(ls, x0);
                progress();
                r
            },
        )
        .collect()
}

/// W̃_Ns at many points, in parallel; `progress` is called once per finished point.
pub fn value_data(
    kernel: &Kernel,
    signals: &Signals,
    horizon: usize,
    points: &[Vec<f64>],
    progress: &(dyn Fn() + Sync),
) -> Vec<f64> {
    per_point(kernel, signals, points, progress, |ls, x0| value_with(ls, kernel, signals, horizon, x0))
}

/// What the empirical DOA found at one point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DoaOutcome {
    /// Every trajectory stayed in X ∩ X_v and reached the ball.
    pub in_x_and_xv: bool,
    /// Every trajectory stayed in X and reached the ball (X_v ignored).
    pub in_x: bool,
}

/// What counts as converging safely: reaching the ball |x| ≤ `ball` within `horizon` steps
/// (and, for the stricter fraction, never leaving the box `verify`).
#[derive(Clone, Copy, Debug)]
pub struct DoaCriterion<'a> {
    pub horizon: usize,
    pub verify: &'a [[f64; 2]],
    pub ball: f64,
}

/// Simulate every signal from `x0`.
pub fn doa_at(kernel: &Kernel, signals: &Signals, criterion: DoaCriterion, x0: &[f64]) -> DoaOutcome {
    let mut ls = Lockstep::new(kernel, signals);
    doa_with(&mut ls, kernel, signals, criterion, x0)
}

fn doa_with(ls: &mut Lockstep, kernel: &Kernel, signals: &Signals, criterion: DoaCriterion, x0: &[f64]) -> DoaOutcome {
    let DoaCriterion { horizon, verify, ball } = criterion;
    let n = kernel.n;
    ls.start(x0);
    let mut converged = vec![false; ls.count];
    let mut left_xv = false;
    for k in 0..=horizon {
        let mut all_converged = true;
        for j0 in (0..ls.count).step_by(LANES) {
            if converged[j0..j0 + LANES].iter().all(|&c| c) {
                continue;
            }
            // Position checks are on the state before the step, which is x(k).
            for (lane, done) in converged[j0..j0 + LANES].iter_mut().enumerate() {
                if *done {
                    continue;
                }
                let x = |c: usize| ls.xs[c * ls.count + j0 + lane];
                let r2: f64 = (0..n).map(|c| x(c) * x(c)).sum();
                if r2 <= ball * ball {
                    *done = true;
                    continue;
                }
                all_converged = false;
                if !(0..n).all(|c| verify[c][0] <= x(c) && x(c) <= verify[c][1]) {
                    left_xv = true;
                }
            }
            ls.advance(kernel, signals, k, j0);
            let unsafe_lane =
                ls.out[0].0.iter().zip(&converged[j0..j0 + LANES]).any(|(g, &done)| !done && !g.is_finite());
            if unsafe_lane {
                return DoaOutcome { in_x_and_xv: false, in_x: false };
            }
        }
        if all_converged {
            return DoaOutcome { in_x_and_xv: !left_xv, in_x: true };
        }
    }
    DoaOutcome { in_x_and_xv: false, in_x: false }
}

/// The empirical DOA over `points`, in parallel.
pub fn empirical_doa(
    kernel: &Kernel,
    signals: &Signals,
    criterion: DoaCriterion,
    points: &[Vec<f64>],
    progress: &(dyn Fn() + Sync),
) -> Vec<DoaOutcome> {
    per_point(kernel, signals, points, progress, |ls, x0| doa_with(ls, kernel, signals, criterion, x0))
}

/// A fraction with its 95 % half-width (normal approximation to the binomial).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Fraction {
    pub value: f64,
    pub plus_minus: f64,
    pub samples: usize,
}

impl Fraction {
    pub fn of(hits: usize, samples: usize) -> Fraction {
        let p = hits as f64 / samples.max(1) as f64;
        Fraction { value: p, plus_minus: 1.96 * (p * (1.0 - p) / samples.max(1) as f64).sqrt(), samples }
    }
}

/// `0.1234 ± 0.0005`, padded as the format asks (tables align it).
impl std::fmt::Display for Fraction {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.pad(&format!("{:.4} ± {:.4}", self.value, self.plus_minus))
    }
}
