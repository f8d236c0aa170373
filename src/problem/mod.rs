//! What the user states: the problem file and the typed `Problem` built from it.
//!
//! Variable numbering, used by every tape built from a problem: the states are variables
//! `0..n`, the disturbances `n..n+m`. `alpha` is over the states and `nu` (variable `n`).

pub mod control;
pub mod expr;
mod load;
mod spec;

pub use control::Control;
pub use load::ProblemError;

use expr::Expr;

/// f(0, w) over W: the map at the origin, folded exactly (`Expr::substitute` with x = 0,
/// where sin 0 = 0 and a defined value minus itself is 0), enclosed by interval arithmetic
/// over the box `w_box`; `map` is over [x, w] with `n` states. The origin is proved an
/// equilibrium for every w ∈ W where every component is exactly [0, 0]: the Appendix
/// theorem's expansion f(x, w) = D_x f(0, w)x + h(x, w) and every ROA's convergence rest
/// on it, so no tolerance is allowed.
pub fn map_at_origin(map: &[Expr], n: usize, w_box: &[[f64; 2]]) -> Vec<crate::num::Interval> {
    use crate::num::Interval;
    let at_origin: Vec<Expr> = map.iter().map(|f| f.substitute(&|v| (v < n).then(Expr::zero))).collect();
    let mut inputs = vec![Interval::ZERO; n];
    inputs.extend(w_box.iter().map(|&[lo, hi]| Interval::new(lo, hi)));
    expr::Tape::compile(&at_origin, n + w_box.len()).eval_vec(&inputs)
}

/// Why the origin is not proved an equilibrium (`map_at_origin`): the first component that
/// is not exactly 0, as a sentence; `None` where every one is.
pub fn equilibrium_failure(map: &[Expr], n: usize, w_box: &[[f64; 2]]) -> Option<String> {
    let residual = map_at_origin(map, n, w_box);
    let (i, v) = residual.iter().enumerate().find(|(_, v)| !(v.lo == 0.0 && v.hi == 0.0))?;
    let what = if w_box.is_empty() { String::new() } else { " for every disturbance in W".to_string() };
    let why = if v.lo.abs() < 1e-12 && v.hi.abs() < 1e-12 {
        ": interval arithmetic cannot show it to be exactly 0 (a decimal written for a value such as          sin(a)? write the expression itself, e.g. sin(x1 + a) - sin(a))"
    } else {
        ", not 0"
    };
    Some(format!(
        "the origin is not an equilibrium{what}: component {} of the map at x = 0 lies in [{:.3e}, {:.3e}]{why}",
        i + 1,
        v.lo,
        v.hi
    ))
}

/// The half-widths of the largest box symmetric about the origin inside `b` (a box that
/// holds the origin): each axis's distance to its nearer face.
pub fn symmetric_half_widths(b: &[[f64; 2]]) -> Vec<f64> {
    b.iter().map(|[lo, hi]| (-lo).min(*hi)).collect()
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GammaMode {
    /// γ = γ0 + 1/ReLU(1 − max_i g_i) (Remark 2 with g = max g_i).
    Max,
    /// γ = Σ_i (γ0 + 1/ReLU(1 − g_i)) (Remark 3).
    Sum,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Embedding {
    Point,
    Box,
    Zonotope,
    Auto,
}

/// How disturbance signals are drawn (paper §VI-A).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignalKind {
    /// i.i.d. uniform on W at every step (the paper's choice).
    Uniform,
    /// Constant at a vertex of W (cycling through the vertices).
    Vertex,
    /// Each component at lo or hi, switching at random times.
    BangBang,
    /// Every vertex held constant (up to a quarter of the signals), then half uniform and
    /// half bang-bang: the empirical DOA's mix, a closer approximation of the sup over W.
    Mixed,
}

impl SignalKind {
    pub const ALL: [SignalKind; 4] = [SignalKind::Uniform, SignalKind::Vertex, SignalKind::BangBang, SignalKind::Mixed];

    /// The word a problem file names it by (`[value] signals`).
    pub fn name(self) -> &'static str {
        match self {
            SignalKind::Uniform => "uniform",
            SignalKind::Vertex => "vertex",
            SignalKind::BangBang => "bangbang",
            SignalKind::Mixed => "mixed",
        }
    }
}

#[derive(Clone, Debug)]
pub enum Initial {
    /// ν = xᵀPx from the LMI; `box_` optionally fixes the theorem's box B.
    Quadratic { box_: Option<Vec<[f64; 2]>> },
    /// ν and c1 stated by the user: an assumption, never a proved fact.
    Given { nu: Expr, c1: f64 },
}

#[derive(Clone, Debug)]
pub struct ValueSettings {
    pub alpha: Expr,
    /// α as the file writes it, for messages.
    pub alpha_text: String,
    /// Where the file writes α (`file:line`), or the file alone for the default α: errors
    /// found later (α ≤ 0 at a sample point) point there.
    pub alpha_at: String,
    /// Whether α is multiplied, before any value data are used, by the factor that moves
    /// the median W̃ of a pilot sample to about 0.5 (`pipeline::centre_alpha`).
    pub scale_alpha: AlphaScale,
    pub horizon: usize,
    pub trajectories: usize,
    pub embedding: Embedding,
    pub signals: SignalKind,
    pub seed: u64,
}

/// `[value] scale_alpha`: when the pilot's factor multiplies α.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum AlphaScale {
    /// The default: where the pilot's median W̃ lies outside the well-spread range
    /// [0.1, 0.9] (`sim::spread::ValueSpread::is_well_spread`), where the values crowd.
    Auto,
    /// Always (`scale_alpha = true`).
    Centre,
    /// Never (`scale_alpha = false`): α as the file gives it.
    Keep,
}

#[derive(Clone, Debug)]
pub struct TrainSettings {
    pub hidden: Vec<usize>,
    pub data_points: usize,
    pub collocation_points: usize,
    pub data_weight: f64,
    pub physics_weight: f64,
    /// λ_m of the monotonicity term (robust training; 0, the default, is the paper's loss).
    pub monotone_weight: f64,
    pub seed: u64,
    /// Networks trained from the initialisations `seed`, `seed + 1`, …; the one whose
    /// sampled candidate levels promise the largest set is kept (`pipeline::train`).
    pub restarts: Restarts,
    /// Adam epochs, its initial learning rate, then L-BFGS iterations; wall-clock budget (s).
    pub adam_epochs: usize,
    pub learning_rate: f64,
    pub lbfgs_iterations: usize,
    /// L-BFGS correction pairs kept.
    pub lbfgs_memory: usize,
    pub time_limit: f64,
    pub refine: Refine,
}

/// Counterexample-guided refinement of the trained networks (`[train] refine`): `rounds`
/// times, the `points` lowest-level points where the level search's sampled conditions fail
/// join the value data and the collocation points, and L-BFGS continues for `iterations`.
/// `rounds = 0` (the default) is the paper's training.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Refine {
    pub rounds: usize,
    pub iterations: usize,
    pub points: usize,
}

impl Default for Refine {
    fn default() -> Self {
        Refine { rounds: 0, iterations: 2000, points: 500 }
    }
}

/// Restarts of the nominal and of the robust network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Restarts {
    pub nominal: usize,
    pub robust: usize,
}

impl Restarts {
    /// `k` for each network.
    pub fn both(k: usize) -> Restarts {
        Restarts { nominal: k, robust: k }
    }
}

impl Default for TrainSettings {
    fn default() -> Self {
        TrainSettings {
            hidden: vec![20, 20],
            data_points: 5000,
            collocation_points: 5000,
            data_weight: 0.1,
            physics_weight: 1.0,
            monotone_weight: 0.0,
            seed: 1,
            restarts: Restarts::both(1),
            adam_epochs: 100,
            learning_rate: 1e-2,
            lbfgs_iterations: 20_000,
            lbfgs_memory: 50,
            time_limit: 600.0,
            refine: Refine::default(),
        }
    }
}

/// The empirical domain of attraction (simulation, not proof).
#[derive(Clone, Debug)]
pub struct DoaSettings {
    pub points: usize,
    pub horizon: usize,
    /// Radius of the ball around 0 that counts as converged.
    pub ball: f64,
    pub signals: usize,
}

/// How a network's levels are verified (`[levels]`): the time limits, in seconds, and the
/// lemma whose conditions are searched.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelSettings {
    /// One condition's search; past it the search ends unknown.
    pub condition_time: f64,
    /// The whole verification of one network under one scenario (every band and inclusion
    /// tried); past it no further attempt starts.
    pub budget: f64,
    /// The boxes one condition's search may judge (its memory grows with them: about
    /// 0.45 kB a box on the rigid rod).
    pub max_boxes: usize,
    pub lemma: Lemma,
    /// λ of V = ω_nn + λ·ν, whose sublevel sets are certified in place of ω_nn's (None: ω_nn
    /// alone, the paper's). The initial ν adds its own decrease to the network's where ν
    /// decreases, which widens the margins that the verifier must resolve.
    pub nu_weight: Option<f64>,
}

/// Which conditions certify a network's sublevel set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Lemma {
    /// The paper's §VI-C.3: (c2w2_inclusion) and (dW) on ω1 ≤ ω_nn ≤ ω2; W_ω2 is certified.
    Seed,
    /// (dW) on ω_nn ≤ ω2 outside E_c2 alone (`Claim::DecreaseOutside`); W_ω2 ∪ E_c2 is
    /// certified.
    Outside,
}

impl Default for LevelSettings {
    fn default() -> LevelSettings {
        LevelSettings { condition_time: 60.0, budget: 150.0, max_boxes: 4_000_000, lemma: Lemma::Seed, nu_weight: None }
    }
}

#[derive(Clone, Debug)]
pub struct Problem {
    pub name: String,
    pub description: String,
    pub states: Vec<String>,
    pub disturbances: Vec<String>,
    /// W as one `[lo, hi]` per disturbance.
    pub w_box: Vec<[f64; 2]>,
    /// f, over [x, w], closed loop already substituted.
    pub map: Vec<Expr>,
    /// g_i, over x; X = {x : g_i(x) < 1 ∀i}. Empty for X = Rⁿ.
    pub safe: Vec<Expr>,
    pub gamma: GammaMode,
    pub gamma0: f64,
    pub learn: Vec<[f64; 2]>,
    pub verify: Vec<[f64; 2]>,
    pub initial: Initial,
    /// `[initial] budget`: seconds for E_c1's box proofs and, apart, for E_c2's bisection
    /// (each scenario's); a spent budget ends a search in unknown, never in a proof.
    pub initial_budget: f64,
    pub value: ValueSettings,
    pub train: TrainSettings,
    pub doa: DoaSettings,
    pub levels: LevelSettings,
    pub control: Option<Control>,
    /// The resolved constants, for reports and certificates.
    pub constants: Vec<(String, Expr)>,
    /// Set only when loaded for conditions alone and f(0, W) ≠ 0.
    pub equilibrium_warning: Option<String>,
    /// Where the file sets the sizes that memory depends on (`pipeline::memory`).
    pub size_lines: SizeLines,
}

/// Where a problem file sets each size that the memory of a run depends on, by key
/// (`[value] trajectories`): an error about a size points at its line.
#[derive(Clone, Debug, Default)]
pub struct SizeLines {
    file: String,
    lines: Vec<(&'static str, usize)>,
}

impl SizeLines {
    pub fn new(file: &str) -> SizeLines {
        SizeLines { file: file.to_string(), lines: Vec::new() }
    }

    pub fn set(&mut self, key: &'static str, line: usize) {
        self.lines.push((key, line));
    }

    /// `file:line` where the file sets `key`, or the file alone where it leaves the default.
    pub fn at(&self, key: &str) -> String {
        match self.lines.iter().find(|(k, _)| *k == key) {
            Some((_, line)) => format!("{}:{line}", self.file),
            None => self.file.clone(),
        }
    }

    /// Whether the file sets `key`.
    pub fn sets(&self, key: &str) -> bool {
        self.lines.iter().any(|(k, _)| *k == key)
    }
}

/// A face `x[axis] = at` of X_v on which g_`g` ≥ 1 (`Problem::faces_outside_safe_set`).
#[derive(Clone, Debug, PartialEq)]
pub struct Face {
    pub axis: usize,
    pub at: f64,
    /// The index of the safe-set function that is at least 1 on the face.
    pub g: usize,
    pub state: String,
}

impl std::fmt::Display for Face {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} = {} (g{} >= 1 on it)", self.state, self.at, self.g + 1)
    }
}

/// The two-machine example, embedded so that `zubov` runs with no file.
pub const TWO_MACHINE: &str = include_str!("../../examples/two_machine.toml");

/// The paper's four examples (§VII-B..E), embedded for `zubov paper`: (file name, text).
pub const SEED_EXAMPLES: [(&str, &str); 4] = [
    ("examples/two_machine.toml", TWO_MACHINE),
    ("examples/polynomial.toml", include_str!("../../examples/polynomial.toml")),
    ("examples/rigid_rod.toml", include_str!("../../examples/rigid_rod.toml")),
    ("examples/rational.toml", include_str!("../../examples/rational.toml")),
];

impl Problem {
    pub fn n(&self) -> usize {
        self.states.len()
    }

    pub fn m(&self) -> usize {
        self.disturbances.len()
    }

    pub fn two_machine() -> Problem {
        Problem::from_str(TWO_MACHINE, "examples/two_machine.toml").expect("the embedded example is valid")
    }

    pub fn w_centre(&self) -> Vec<f64> {
        self.w_box.iter().map(|[lo, hi]| 0.5 * (lo + hi)).collect()
    }

    /// Whether W is a single point (no disturbance, or Scenario 1's W reduced to its centre):
    /// then every image F({x}) is a point.
    pub fn w_is_point(&self) -> bool {
        self.w_box.iter().all(|[lo, hi]| lo == hi)
    }

    /// Scenario 1 / nominal training: W reduced to its centre.
    pub fn nominal(&self) -> Problem {
        let mut p = self.clone();
        p.w_box = self.w_centre().iter().map(|&c| [c, c]).collect();
        p
    }

    /// γ(x) per Remarks 2–3: γ0 + 1/ReLU(1 − g(x)), with 1/0 = ∞. With no safe set, γ = 1.
    pub fn gamma_expr(&self) -> Expr {
        let term = |g: Expr| {
            let relu = Expr::max(Expr::sub(Expr::one(), g), Expr::zero());
            Expr::add(Expr::num(self.gamma0), Expr::div(Expr::one(), relu))
        };
        match (self.safe.is_empty(), self.gamma) {
            (true, _) => Expr::one(),
            (false, GammaMode::Max) => term(self.safe.iter().cloned().reduce(Expr::max).unwrap_or_else(Expr::zero)),
            (false, GammaMode::Sum) => self.safe.iter().cloned().map(term).reduce(Expr::add).unwrap_or_else(Expr::one),
        }
    }

    /// α(x) with the initial Lyapunov function `nu` (an expression over x) substituted.
    pub fn alpha_expr(&self, nu: &Expr) -> Expr {
        let n = self.n();
        self.value.alpha.substitute(&|v| (v == n).then(|| nu.clone()))
    }

    /// Whether f is affine in every disturbance (read off the symbolic derivative).
    pub fn affine_in_w(&self) -> bool {
        let (n, m) = (self.n(), self.m());
        self.map.iter().all(|f| {
            (n..n + m).all(|w| {
                let d = f.derivative(w);
                (n..n + m).all(|v| !d.depends_on(v))
            })
        })
    }

    /// The axes on which X_v reaches beyond X_learn, as "x1 in [-4, 4] beyond [-3, 3]": the
    /// network is trained on X_learn only, and there it extrapolates.
    pub fn verify_beyond_learn(&self) -> Vec<String> {
        let beyond = |k: usize| self.verify[k][0] < self.learn[k][0] || self.verify[k][1] > self.learn[k][1];
        (0..self.n())
            .filter(|&k| beyond(k))
            .map(|k| {
                let ([a, b], [c, d]) = (self.verify[k], self.learn[k]);
                format!("{} in [{a}, {b}] beyond [{c}, {d}]", self.states[k])
            })
            .collect()
    }

    /// The faces of X_v on which some g_i is at least 1 everywhere, so that the whole face
    /// lies outside X (up to 1e-9, for a face on X's boundary whose bound rounds below 1). A
    /// certified set never contains a point of such a face, so one that the DOA approaches
    /// caps every set that grows towards it (docs/problem-file.md, "The verification box").
    pub fn faces_outside_safe_set(&self) -> Vec<Face> {
        use crate::num::Interval;
        let whole: Vec<Interval> = self.verify.iter().map(|&[lo, hi]| Interval::new(lo, hi)).collect();
        let mut faces = Vec::new();
        for (axis, &[lo, hi]) in self.verify.iter().enumerate() {
            for at in [lo, hi] {
                let mut face = whole.clone();
                face[axis] = Interval::point(at);
                let outside = self.safe.iter().position(|g| g.eval::<Interval>(&face).lo >= 1.0 - 1e-9);
                faces.extend(outside.map(|g| Face { axis, at, g, state: self.states[axis].clone() }));
            }
        }
        faces
    }

    /// Sizes reduced for `--quick` runs (tests, smoke checks): a tenth of the points and
    /// trajectories, with floors that keep the results meaningful; at most 1 500 L-BFGS
    /// iterations, two restarts, and two refinement rounds of at most 300 iterations.
    pub fn quick(mut self) -> Problem {
        self.value.trajectories = (self.value.trajectories / 10).max(10);
        self.train.data_points = (self.train.data_points / 10).max(200);
        self.train.collocation_points = (self.train.collocation_points / 10).max(200);
        self.train.adam_epochs = self.train.adam_epochs.min(300);
        self.train.lbfgs_iterations = self.train.lbfgs_iterations.min(1500);
        let r = &mut self.train.restarts;
        (r.nominal, r.robust) = (r.nominal.min(2), r.robust.min(2));
        let refine = &mut self.train.refine;
        (refine.rounds, refine.iterations) = (refine.rounds.min(2), refine.iterations.min(300));
        self.doa.points = (self.doa.points / 10).max(1000);
        self.doa.signals = (self.doa.signals / 4).max(8);
        self.levels.condition_time = self.levels.condition_time.min(10.0);
        self.levels.budget = self.levels.budget.min(30.0);
        self
    }
}
