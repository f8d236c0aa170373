//! The embedding T of paper §VI-B (Assumption embedding and its Remark): singletons `{x}` and
//! images `F({x}) = {f(x, w) : w ∈ W}` as vectors of R^L, so that one network ω̃ can be
//! evaluated on both and the Zubov residual formed.
//!
//! - `point` (W a single point): T({x}) = x, L = n.
//! - `box`: F({x}) by its interval hull, T = [centre; radius], L = 2n; {x} has radius 0.
//!   Exact from the coefficients ∂f/∂w where f is affine in w; otherwise the hull of f(x, ·)
//!   over a grid of W refined locally around each extremum (see `hull_by_search`).
//! - `zonotope` (f affine in w): F({x}) = f(x, w_c) + Σ_j [−1, 1]·(∂f/∂w_j)·r_j, so
//!   T = [f(x, w_c); the generators], L = n + n·m; {x} has zero generators. With one
//!   disturbance this is the paper's segment embedding [u; v].
//!
//! The embedding only shapes training; nothing here is part of a proof.

use crate::problem::expr::{Expr, Registers, Tape};
use crate::problem::{Embedding, Problem};

/// An embedding with `auto` resolved.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EmbedKind {
    Point,
    Box,
    Zonotope,
}

impl EmbedKind {
    pub fn name(self) -> &'static str {
        match self {
            EmbedKind::Point => "point",
            EmbedKind::Box => "box",
            EmbedKind::Zonotope => "zonotope",
        }
    }
}

/// Grid points per disturbance axis for the hull of a map not affine in w (at most
/// `HULL_GRID_TOTAL` in all), and the local refinement: `HULL_REFINE_ROUNDS` rounds, each a
/// `HULL_REFINE_SIDE`-point grid over the cells around the best point so far, halving them.
const HULL_GRID_TOTAL: usize = 256;
const HULL_REFINE_SIDE: usize = 5;
const HULL_REFINE_ROUNDS: usize = 12;

/// T for one problem: a tape over [x, w] with outputs f(x, w) (n) then ∂f_i/∂w_j at
/// `n + i·m + j`.
#[derive(Debug)]
pub struct Embedder {
    pub kind: EmbedKind,
    n: usize,
    m: usize,
    w_box: Vec<[f64; 2]>,
    tape: Tape,
    /// Whether f_i depends on w at all (components that do not have radius 0).
    uncertain: Vec<bool>,
    affine: bool,
}

impl Embedder {
    /// Resolve `requested` for `problem` (whose W may already be reduced to its centre).
    pub fn new(problem: &Problem, requested: Embedding) -> Result<Embedder, String> {
        let (n, m) = (problem.n(), problem.m());
        let single = problem.w_is_point();
        let affine = problem.affine_in_w();
        let kind = match requested {
            Embedding::Auto if single => EmbedKind::Point,
            Embedding::Auto if affine => EmbedKind::Zonotope,
            Embedding::Auto => EmbedKind::Box,
            Embedding::Point if !single => {
                return Err("embedding = \"point\" needs W to be a single point (no disturbance, or the nominal \
                            mode); use box, zonotope or auto"
                    .into())
            }
            Embedding::Point => EmbedKind::Point,
            Embedding::Zonotope if !affine => {
                return Err("embedding = \"zonotope\" needs a map affine in the disturbances; use box or auto".into())
            }
            Embedding::Zonotope => EmbedKind::Zonotope,
            Embedding::Box => EmbedKind::Box,
        };
        let mut outputs = problem.map.clone();
        for f in &problem.map {
            outputs.extend((n..n + m).map(|w| f.derivative(w)));
        }
        let uncertain = problem.map.iter().map(|f| (n..n + m).any(|w| f.depends_on(w))).collect();
        let tape = Tape::compile(&outputs, n + m);
        Ok(Embedder { kind, n, m, w_box: problem.w_box.clone(), tape, uncertain, affine })
    }

    /// L, the length of an embedded set.
    pub fn dim(&self) -> usize {
        match self.kind {
            EmbedKind::Point => self.n,
            EmbedKind::Box => 2 * self.n,
            EmbedKind::Zonotope => self.n + self.n * self.m,
        }
    }

    /// For each feature of an embedded set, the state whose coordinate it is in: the
    /// centre's features their own, a box's radius i and a zonotope's generators of row i
    /// state i (extents of the set along that state's axis).
    pub fn feature_states(&self) -> Vec<usize> {
        let extents: Vec<usize> = match self.kind {
            EmbedKind::Point => vec![],
            EmbedKind::Box => (0..self.n).collect(),
            EmbedKind::Zonotope => (0..self.n).flat_map(|i| std::iter::repeat_n(i, self.m)).collect(),
        };
        (0..self.n).chain(extents).collect()
    }

    /// How `box` hulls are computed, for reports.
    pub fn hull_method(&self) -> &'static str {
        match (self.kind, self.affine) {
            (EmbedKind::Box, true) => "exact (f affine in w)",
            (EmbedKind::Box, false) => "grid of W refined locally around each extremum",
            _ => "not a box",
        }
    }

    /// T({x}) = [x; 0 …].
    pub fn singleton(&self, x: &[f64]) -> Vec<f64> {
        let mut t = x.to_vec();
        t.resize(self.dim(), 0.0);
        t
    }

    /// f(x, w), a point of F({x}).
    pub fn point(&self, x: &[f64], w: &[f64]) -> Vec<f64> {
        self.eval(&mut Registers::new(), x, w)[..self.n].to_vec()
    }

    /// T(F({x})).
    pub fn image(&self, x: &[f64]) -> Vec<f64> {
        let mut regs = Registers::new();
        let centre: Vec<f64> = self.w_box.iter().map(|[lo, hi]| 0.5 * (lo + hi)).collect();
        let at_centre = self.eval(&mut regs, x, &centre);
        let (n, m) = (self.n, self.m);
        let mut t = at_centre[..n].to_vec();
        let generator = |i: usize, j: usize| at_centre[n + i * m + j] * 0.5 * (self.w_box[j][1] - self.w_box[j][0]);
        match self.kind {
            EmbedKind::Point => {}
            EmbedKind::Zonotope => t.extend((0..n).flat_map(|i| (0..m).map(move |j| generator(i, j)))),
            EmbedKind::Box if self.affine => {
                t.extend((0..n).map(|i| (0..m).map(|j| generator(i, j).abs()).sum::<f64>()))
            }
            EmbedKind::Box => {
                let radius: Vec<f64> = (0..n)
                    .map(|i| {
                        if !self.uncertain[i] {
                            return 0.0;
                        }
                        let lo = self.hull_by_search(&mut regs, x, i, -1.0);
                        let hi = self.hull_by_search(&mut regs, x, i, 1.0);
                        t[i] = 0.5 * (lo + hi);
                        0.5 * (hi - lo)
                    })
                    .collect();
                t.extend(radius);
            }
        }
        t
    }

    fn eval(&self, regs: &mut Registers<f64>, x: &[f64], w: &[f64]) -> Vec<f64> {
        let inputs: Vec<f64> = x.iter().chain(w).copied().collect();
        let mut out = vec![0.0; self.tape.n_outputs()];
        self.tape.eval(&inputs, regs, &mut out);
        out
    }

    /// max (sense = 1) or min (sense = −1) of f_i(x, ·) over W, from below (max) or above
    /// (min): the best of a grid that includes W's corners, then rounds of finer grids over
    /// the neighbouring cells of the best point, each half the size of the last. Exact when
    /// the extremum sits at a corner (f_i monotone in each w_j); otherwise within
    /// ½·max|∂²f_i/∂w²|·h² of it, h the final spacing (W's width / 2^12 / grid side).
    fn hull_by_search(&self, regs: &mut Registers<f64>, x: &[f64], i: usize, sense: f64) -> f64 {
        let m = self.m;
        let side = ((HULL_GRID_TOTAL as f64).powf(1.0 / m as f64).floor() as usize).max(3);
        let score = |regs: &mut Registers<f64>, w: &[f64]| sense * self.eval(regs, x, w)[i];
        let grid = |lo: &[f64], hi: &[f64], side: usize| -> Vec<Vec<f64>> {
            (0..side.pow(m as u32))
                .map(|k| {
                    (0..m)
                        .map(|j| {
                            let t = (k / side.pow(j as u32)) % side;
                            lo[j] + (hi[j] - lo[j]) * t as f64 / (side - 1) as f64
                        })
                        .collect()
                })
                .collect()
        };
        let lo: Vec<f64> = self.w_box.iter().map(|b| b[0]).collect();
        let hi: Vec<f64> = self.w_box.iter().map(|b| b[1]).collect();
        let mut best = lo.clone();
        let mut best_score = f64::NEG_INFINITY;
        let mut consider = |regs: &mut Registers<f64>, candidates: Vec<Vec<f64>>, best: &mut Vec<f64>| {
            for w in candidates {
                let s = score(regs, &w);
                if s > best_score {
                    best_score = s;
                    *best = w;
                }
            }
        };
        consider(regs, grid(&lo, &hi, side), &mut best);
        let mut half: Vec<f64> = (0..m).map(|j| (hi[j] - lo[j]) / (side - 1) as f64).collect();
        for _ in 0..HULL_REFINE_ROUNDS {
            let a: Vec<f64> = (0..m).map(|j| (best[j] - half[j]).max(lo[j])).collect();
            let b: Vec<f64> = (0..m).map(|j| (best[j] + half[j]).min(hi[j])).collect();
            let centre = best.clone();
            consider(regs, grid(&a, &b, HULL_REFINE_SIDE), &mut best);
            if best == centre {
                half.iter_mut().for_each(|h| *h *= 0.5);
            }
        }
        sense * best_score
    }
}

/// ξ({x}) = 1 − exp(−Ψ({x})) with Ψ({x}) = γ(x)·α(x) (paper eq. (Psi) on a singleton);
/// 1 outside X (γ = ∞) and wherever γ or α is undefined.
#[derive(Debug)]
pub struct Xi {
    tape: Tape,
}

impl Xi {
    /// `alpha` over the states, ν already substituted.
    pub fn new(problem: &Problem, alpha: &Expr) -> Xi {
        Xi { tape: Tape::compile(&[Expr::mul(problem.gamma_expr(), alpha.clone())], problem.n()) }
    }

    pub fn at(&self, x: &[f64]) -> f64 {
        let psi: f64 = self.tape.eval_one(x);
        if psi.is_nan() || psi == f64::INFINITY {
            1.0
        } else {
            -f64::exp_m1(-psi)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn problem(text: &str) -> Problem {
        Problem::from_str(text, "test.toml").unwrap()
    }

    const PARAMETRIC: &str = r#"
        name = "parametric"
        [system]
        state = ["x1", "x2"]
        disturbance = { a = [0.2, 0.6], b = [-0.1, 0.3] }
        map = ["a*x1 + 0.1*x2", "0.5*x2 - b*x1 + 0.2*a*x2"]
        [domain]
        learn = [[-1, 1], [-1, 1]]
        verify = [[-1, 1], [-1, 1]]
    "#;

    const ROD: &str = include_str!("../examples/rigid_rod.toml");

    /// Sampled w plus W's corners.
    fn disturbances(p: &Problem, count: usize) -> Vec<Vec<f64>> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let m = p.m();
        let mut ws: Vec<Vec<f64>> =
            (0..count).map(|_| p.w_box.iter().map(|[lo, hi]| rng.gen_range(*lo..=*hi)).collect()).collect();
        ws.extend((0..1usize << m).map(|c| (0..m).map(|j| p.w_box[j][(c >> j) & 1]).collect()));
        ws
    }

    fn f(p: &Problem, x: &[f64], w: &[f64]) -> Vec<f64> {
        let vars: Vec<f64> = x.iter().chain(w).copied().collect();
        p.map.iter().map(|e| e.eval(&vars)).collect()
    }

    /// Every sampled f(x, w) lies in the box, and the box is attained at its ends (to `tight`).
    fn assert_box_hull(p: &Problem, e: &Embedder, x: &[f64], tight: f64) {
        let n = p.n();
        let t = e.image(x);
        let ws = disturbances(p, 4000);
        for i in 0..n {
            let (c, r) = (t[i], t[n + i]);
            let values: Vec<f64> = ws.iter().map(|w| f(p, x, w)[i]).collect();
            let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
            assert!(lo >= c - r - 1e-12 && hi <= c + r + 1e-12, "component {i}: [{lo}, {hi}] not in {c} ± {r}");
            assert!(lo - (c - r) <= tight && (c + r) - hi <= tight, "component {i}: [{lo}, {hi}] vs {c} ± {r}");
        }
    }

    #[test]
    fn exact_box_contains_the_image_and_is_attained_at_corners() {
        let p = problem(PARAMETRIC);
        let e = Embedder::new(&p, Embedding::Box).unwrap();
        assert_eq!((e.kind, e.dim()), (EmbedKind::Box, 4));
        for x in [[0.3, -0.7], [-1.2, 0.4], [0.0, 0.9]] {
            assert_box_hull(&p, &e, &x, 1e-12);
        }
        assert_eq!(e.singleton(&[0.3, -0.7]), vec![0.3, -0.7, 0.0, 0.0]);
    }

    #[test]
    fn searched_box_of_the_rod_contains_the_image_and_is_tight() {
        let p = problem(ROD);
        let e = Embedder::new(&p, Embedding::Box).unwrap();
        assert_eq!(e.hull_method(), "grid of W refined locally around each extremum");
        for x in [[0.5, -0.3, 0.8], [-0.7, 0.9, -0.9], [0.05, 0.0, 0.0]] {
            // Interior extrema: 4000 random samples land within ~1e-9 of them, the search closer.
            assert_box_hull(&p, &e, &x, 1e-8);
        }
    }

    #[test]
    fn searched_hull_finds_an_interior_maximum() {
        // f(x, w) = x·(w − w²): the maximum over [0, 1] is x/4 at w = 1/2, inside W.
        let p = problem("name='q'\n[system]\nstate=['x']\ndisturbance={w=[0.0,1.0]}\nmap=['x*(w - w^2)']\n[domain]\nlearn=[[-1,1]]\nverify=[[-1,1]]");
        let e = Embedder::new(&p, Embedding::Box).unwrap();
        let t = e.image(&[2.0]);
        assert!((t[0] + t[1] - 0.5).abs() < 1e-12 && (t[0] - t[1]).abs() < 1e-15, "{t:?}");
    }

    #[test]
    fn zonotope_reproduces_every_image_point() {
        let p = problem(PARAMETRIC);
        let e = Embedder::new(&p, Embedding::Auto).unwrap();
        assert_eq!((e.kind, e.dim()), (EmbedKind::Zonotope, 6));
        let x = [0.4, -0.8];
        let t = e.image(&x);
        for w in disturbances(&p, 100) {
            // f(x, w) = centre + Σ_j s_j g_j with s_j = (w_j − c_j)/r_j ∈ [−1, 1].
            let s: Vec<f64> =
                (0..2).map(|j| (w[j] - p.w_centre()[j]) / (0.5 * (p.w_box[j][1] - p.w_box[j][0]))).collect();
            let fx = f(&p, &x, &w);
            for i in 0..2 {
                let z = t[i] + (0..2).map(|j| s[j] * t[2 + 2 * i + j]).sum::<f64>();
                assert!((z - fx[i]).abs() < 1e-14, "{z} vs {}", fx[i]);
            }
        }
    }

    #[test]
    fn extents_are_in_the_coordinates_of_their_states() {
        // Only x2's update depends on the disturbances: every extent in x1's coordinate is 0.
        let p = problem(
            "name='e'\n[system]\nstate=['x1','x2']\ndisturbance={a=[0.2,0.6],b=[-0.1,0.3]}\n\
             map=['0.5*x1 + 0.1*x2', '0.5*x2 - b*x1 + a*x2^2']\n[domain]\nlearn=[[-1,1],[-1,1]]\nverify=[[-1,1],[-1,1]]",
        );
        for (kind, states) in [
            (Embedding::Box, vec![0, 1, 0, 1]),
            (Embedding::Zonotope, vec![0, 1, 0, 0, 1, 1]),
            (Embedding::Point, vec![0, 1]),
        ] {
            let nominal = p.nominal();
            let e = Embedder::new(if kind == Embedding::Point { &nominal } else { &p }, kind).unwrap();
            assert_eq!(e.feature_states(), states, "{kind:?}");
            let image = e.image(&[0.4, -0.7]);
            for (k, &i) in states.iter().enumerate().skip(2) {
                assert_eq!(image[k] == 0.0, i == 0, "{kind:?}: feature {k} = {}", image[k]);
            }
        }
    }

    #[test]
    fn auto_and_bad_requests() {
        let rod = problem(ROD);
        assert_eq!(Embedder::new(&rod, Embedding::Auto).unwrap().kind, EmbedKind::Box);
        assert_eq!(Embedder::new(&rod.nominal(), Embedding::Auto).unwrap().kind, EmbedKind::Point);
        assert!(Embedder::new(&rod, Embedding::Zonotope).unwrap_err().contains("affine"));
        assert!(Embedder::new(&rod, Embedding::Point).unwrap_err().contains("single point"));
        let nominal = Embedder::new(&rod.nominal(), Embedding::Point).unwrap();
        assert_eq!(nominal.dim(), 3);
        assert_eq!(nominal.image(&[0.1, 0.2, 0.3]), f(&rod, &[0.1, 0.2, 0.3], &rod.w_centre()));
    }
}
