//! The initial ellipsoidal ROA of the paper's Appendix theorem: the polytope of linearisations,
//! the LMI's P, and c1 = min(k1, k2) from rigorous bounds.
//!
//! Every number a proof rests on is an outward-rounded bound, not a floating-point estimate:
//! the polytope's vertices are interval matrices holding the exact ones; λ_min(Q_i) of
//! Q_i = P − A_iᵀPA_i for every A_i in them, λ_min(P), the contraction μ of Q_i ⪰ μP, the
//! bound η_B on the Hessians and the diagonal of P⁻¹ are proved by interval Cholesky
//! factorisations (`verified`); √P is not needed (see `theorem`).

use super::lmi;
use super::verified::{frobenius_upper, weighted_square_upper, SymmetricIntervals};
use crate::num::{Interval, Scalar};
use crate::problem::expr::{Expr, Func, Tape};
use nalgebra::DMatrix;

/// The polytope containing D_x f(0, w) for every w ∈ W.
#[derive(Clone, Debug)]
pub struct Linearisation {
    /// Each vertex's midpoint, for the LMI.
    pub vertices: Vec<DMatrix<f64>>,
    /// Each vertex as an n × n interval matrix (row-major) holding the exact vertex: every
    /// linearisation lies in the convex hull of the matrices these enclose.
    pub enclosures: Vec<Vec<Interval>>,
    /// true: the entries are affine in w and the vertices are the images of W's corners;
    /// false: the vertices of the entries' interval hull over W.
    pub exact: bool,
}

/// The map as the theorem sees it: components over [x, w], and W.
pub struct MapData<'a> {
    pub map: &'a [Expr],
    pub n: usize,
    pub w_box: &'a [[f64; 2]],
}

/// The most disturbances whose 2^m corners make the polytope of an affine linearisation.
const MAX_CORNER_DISTURBANCES: usize = 12;

impl MapData<'_> {
    fn m(&self) -> usize {
        self.w_box.len()
    }

    /// ∂f_i/∂x_j at x = 0, as expressions over [x, w] (x is set to 0 when evaluated).
    fn jacobian_entries(&self) -> Vec<Expr> {
        let n = self.n;
        let zero_x = |v: usize| (v < n).then(Expr::zero);
        (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| self.map[i].derivative(j).substitute(&zero_x))
            .collect()
    }

    pub fn linearisation(&self) -> Result<Linearisation, String> {
        let (n, m) = (self.n, self.m());
        let entries = self.jacobian_entries();
        let affine = entries.iter().all(|e| (n..n + m).all(|w| (n..n + m).all(|v| !e.derivative(w).depends_on(v))));
        let tape = Tape::compile(&entries, n + m);
        let at = |w: &[Interval]| -> Vec<Interval> {
            let mut inputs = vec![Interval::ZERO; n];
            inputs.extend_from_slice(w);
            tape.eval_vec(&inputs)
        };
        let mid = |e: &[Interval]| DMatrix::from_fn(n, n, |i, j| e[i * n + j].mid());
        let mut enclosures = Vec::new();
        if affine {
            if m > MAX_CORNER_DISTURBANCES {
                return Err(format!(
                    "{m} disturbances: the 2^{m} corners of W are too many vertices for the LMI (at most \
                     {MAX_CORNER_DISTURBANCES} disturbances)"
                ));
            }
            // D_x f(0, w) is affine in w: within the hull of its values at W's corners, each
            // of which its interval evaluation there holds.
            for c in 0..1usize << m {
                let w: Vec<Interval> = (0..m).map(|k| Interval::point(self.w_box[k][(c >> k) & 1])).collect();
                enclosures.push(at(&w));
            }
        } else {
            // Interval hulls over a grid of sub-boxes of W: every J(w) lies in the hull of the
            // sub-box holding w, so the corners of all the hulls span a polytope containing
            // every linearisation — much tighter than one hull over W when entries are
            // correlated (the rigid rod's two w-dependent entries).
            let pieces = if m == 0 { 1 } else { ((256f64).powf(1.0 / m as f64).floor() as usize).clamp(1, 16) };
            let depends_on_w: Vec<bool> = entries.iter().map(|e| (n..n + m).any(|w| e.depends_on(w))).collect();
            for index in 0..pieces.pow(m as u32) {
                let mut k = index;
                let w: Vec<Interval> = self
                    .w_box
                    .iter()
                    .map(|[lo, hi]| {
                        let p = k % pieces;
                        k /= pieces;
                        let step = (hi - lo) / pieces as f64;
                        let a = if p == 0 { *lo } else { (lo + step * p as f64).next_down().max(*lo) };
                        let b = if p + 1 == pieces { *hi } else { (lo + step * (p + 1) as f64).next_up().min(*hi) };
                        Interval::new(a, b)
                    })
                    .collect();
                let hull = at(&w);
                // The hull's corners: entries that depend on w at either bound, the others
                // (widened only by the rounding of inexact constants) as their interval.
                let varying: Vec<usize> =
                    (0..hull.len()).filter(|&k| depends_on_w[k] && hull[k].lo != hull[k].hi).collect();
                if varying.len() > 10 {
                    return Err(format!(
                        "{} Jacobian entries depend non-affinely on w: too many hull vertices for the LMI",
                        varying.len()
                    ));
                }
                for c in 0..(1usize << varying.len()) {
                    let mut corner = hull.clone();
                    for (b, &k) in varying.iter().enumerate() {
                        corner[k] = Interval::point(if (c >> b) & 1 == 1 { hull[k].hi } else { hull[k].lo });
                    }
                    enclosures.push(corner);
                }
            }
        }
        let vertices = enclosures.iter().map(|e| mid(e)).collect();
        Ok(Linearisation { vertices, enclosures, exact: affine })
    }

    /// η_B: for each component, an upper bound of ‖Hessian_x f_i‖₂ over B × W, from interval
    /// Hessians on a grid of sub-boxes. `Err` if f is not twice differentiable.
    pub fn hessian_bound(&self, half_widths: &[f64]) -> Result<Vec<f64>, String> {
        let (n, m) = (self.n, self.m());
        let mut entries = Vec::new();
        for f in self.map {
            if !is_smooth(f) {
                return Err("the map uses abs, min or max: it is not twice differentiable, so the theorem's c1 \
                            does not apply (use [initial] method = \"given\")"
                    .into());
            }
            for j in 0..n {
                let dj = f.derivative(j);
                for k in 0..n {
                    entries.push(dj.derivative(k));
                }
            }
        }
        let tape = Tape::compile(&entries, n + m);
        let dims: Vec<Interval> = half_widths
            .iter()
            .map(|r| Interval::new(-r, *r))
            .chain(self.w_box.iter().map(|[lo, hi]| Interval::new(*lo, *hi)))
            .collect();
        // A grid of sub-boxes over the dimensions that have width, at most 4096 in all.
        let wide: Vec<usize> = (0..dims.len()).filter(|&d| dims[d].hi > dims[d].lo).collect();
        let pieces = ((4096f64).powf(1.0 / wide.len().max(1) as f64).floor() as usize).clamp(1, 16);
        let mut eta = vec![0.0f64; n];
        let mut regs = crate::problem::expr::Registers::new();
        let mut out = vec![Interval::ZERO; entries.len()];
        for index in 0..pieces.pow(wide.len() as u32) {
            let mut sub = dims.clone();
            let mut k = index;
            for &d in &wide {
                let p = k % pieces;
                k /= pieces;
                let (lo, hi) = (dims[d].lo, dims[d].hi);
                let w = (hi - lo) / pieces as f64;
                // Neighbouring sub-boxes overlap by a rounding step, so together they cover B × W.
                let a = if p == 0 { lo } else { (lo + w * p as f64).next_down().max(lo) };
                let b = if p + 1 == pieces { hi } else { (lo + w * (p + 1) as f64).next_up().min(hi) };
                sub[d] = Interval::new(a, b);
            }
            tape.eval(&sub, &mut regs, &mut out);
            for (i, e) in eta.iter_mut().enumerate() {
                *e = e.max(curvature_bound(&out[i * n * n..(i + 1) * n * n], n, *e));
            }
        }
        Ok(eta)
    }
}

/// An upper bound, proved, on max |xᵀHx| / ‖x‖² over the Hessians H whose entries lie in
/// `hessian` (row-major n × n intervals): λ_max of the symmetric part of M, the entries'
/// magnitudes (|xᵀHx| ≤ |x|ᵀM|x|), or M's Frobenius norm; the smaller. A bound at most
/// `known` (the largest so far) is returned as soon as the Frobenius norm shows it.
fn curvature_bound(hessian: &[Interval], n: usize, known: f64) -> f64 {
    let magnitude = DMatrix::from_fn(n, n, |j, k| {
        let h = hessian[j * n + k];
        if h.may_be_undefined() {
            f64::INFINITY
        } else {
            h.lo.abs().max(h.hi.abs())
        }
    });
    if magnitude.iter().any(|v| !v.is_finite()) {
        return f64::INFINITY;
    }
    let frobenius = frobenius_upper(&magnitude);
    if frobenius <= known {
        return frobenius;
    }
    let symmetric = SymmetricIntervals::from_fn(n, |j, k| {
        (Interval::point(magnitude[(j, k)]) + Interval::point(magnitude[(k, j)])).scale(0.5)
    });
    symmetric.lambda_max_upper().map_or(frobenius, |spectral| frobenius.min(spectral))
}

fn is_smooth(e: &Expr) -> bool {
    match e {
        Expr::Const { .. } | Expr::Var(_) => true,
        Expr::Min(..) | Expr::Max(..) => false,
        Expr::Call(Func::Abs | Func::Sign | Func::Step, _) => false,
        Expr::Neg(a) | Expr::Call(_, a) => is_smooth(a),
        Expr::Add(a, b) | Expr::Sub(a, b) | Expr::Mul(a, b) | Expr::Div(a, b) | Expr::Pow(a, b) => {
            is_smooth(a) && is_smooth(b)
        }
    }
}

/// Every quantity of the theorem, for the report and the certificate. Each is a proved
/// bound on the side that makes c1 smaller: a lower bound for λ_min(P), q, μ and d, an upper
/// one for η, λ_max(P), s, t, e1, e2 and the diagonal of P⁻¹; k1, k2 and c1 rounded down.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Theorem {
    pub r_b: Vec<f64>,
    pub eta: Vec<f64>,
    pub lambda_min_p: f64,
    pub lambda_max_p: f64,
    /// q = min over the vertices of λ_min(Q_i): xᵀ(AᵀPA − P)x ≤ −q‖x‖² on the polytope.
    pub min_lambda_q: f64,
    /// μ with Q_i ⪰ μP at every vertex: ‖P^½Ax‖² ≤ (1 − μ)ν(x) on the polytope.
    pub mu: f64,
    pub epsilon: f64,
    pub d: f64,
    /// s = √(ηᵀ|P|η): ‖P^½h‖ ≤ s‖x‖²/2 where |h| ≤ η‖x‖²/2.
    pub s: f64,
    /// t = √(1 − μ), the theorem's ‖P^½ D_x f(0, w) P^-½‖ bound.
    pub transfer: f64,
    pub e1: f64,
    pub e2: f64,
    pub k1: f64,
    pub k2: f64,
    pub c1: f64,
}

/// c1 of the paper's Appendix theorem for P, the box B = [−r_b, r_b] and the linearisation
/// polytope, from proved bounds. B ⊂ X ∩ X_v and f(0, w) = 0 are the caller's to prove.
///
/// The theorem's inequalities, with ν = xᵀPx, A = D_x f(0, w) in the polytope and
/// h = f − Ax (|h_i| ≤ η_i‖x‖²/2 on B × W, Taylor with f(0, w) = 0):
/// ν(f) − ν = xᵀ(AᵀPA − P)x + 2xᵀAᵀPh + hᵀPh, where
/// - xᵀ(AᵀPA − P)x ≤ −q‖x‖² (convex in A, so its largest value is at a vertex);
/// - hᵀPh ≤ |h|ᵀ|P||h| ≤ s²‖x‖⁴/4 ≤ s²‖x‖²ν/(4λ_min(P)) = e1‖x‖²ν, with s² = ηᵀ|P|η, which is
///   at most the paper's ‖|P^½|η‖² (|P^½|ᵀ|P^½| ≥ |P| entrywise);
/// - 2xᵀAᵀPh ≤ 2‖P^½Ax‖‖P^½h‖ ≤ t·s·√ν‖x‖² = e2√ν‖x‖², since
///   ‖P^½Ax‖² = ν − xᵀQ(A)x ≤ (1 − μ)ν (concave in A: smallest at a vertex); t equals the
///   seed's max_i ‖P^½A_iP^-½‖.
///
/// So ν(f) − ν ≤ ‖x‖²(−ε − d + e2√ν + e1ν) ≤ −ε‖x‖² wherever ν ≤ k1, the square of the
/// positive root of e1r² + e2r = d; and E_c1 ⊂ B where c1 ≤ k2 = min_i R_i²/(P⁻¹)_ii.
pub fn theorem(data: &MapData, lin: &Linearisation, p: &DMatrix<f64>, r_b: &[f64]) -> Result<Theorem, String> {
    let n = data.n;
    let p_exact = SymmetricIntervals::exact(p)?;
    let lambda_min_p = p_exact.lambda_min_lower().filter(|&l| l > 0.0).ok_or("P is not positive definite")?;
    let lambda_max_p = p_exact.lambda_max_upper().ok_or("P's largest eigenvalue could not be bounded")?;
    let (mut q, mut mu) = (f64::INFINITY, f64::INFINITY);
    for (i, a) in lin.enclosures.iter().enumerate() {
        let q_i = decrease_matrix(p, a, n);
        let q_min = q_i.lambda_min_lower().unwrap_or(f64::NEG_INFINITY);
        if !(q_min > 0.0) {
            return Err(format!(
                "P does not make every vertex decrease: λ_min(Q_{}) is not proved positive (lower bound {q_min:.3e})",
                i + 1
            ));
        }
        q = q.min(q_min);
        mu = mu.min(contraction_lower(&q_i, &p_exact, p).unwrap_or(0.0));
    }
    let epsilon = 0.01 * q;
    let d = (Interval::point(q) - Interval::point(epsilon)).lo;
    let eta = data.hessian_bound(r_b)?;
    let s2 = weighted_square_upper(p, &eta);
    let up = |x: Interval| x.hi;
    let s = up(Interval::point(s2).sqrt());
    let transfer = up((Interval::point(1.0) - Interval::point(mu.clamp(0.0, 1.0))).sqrt());
    let e1 = up(Interval::point(s2) / (Interval::point(4.0) * Interval::point(lambda_min_p)));
    let e2 = up(Interval::point(s) * Interval::point(transfer));
    let k1 = root_squared_lower(e1, e2, d);
    let p_inverse = p_exact.inverse_diagonal_upper().ok_or("P is not positive definite")?;
    let k2 = (0..n)
        .map(|i| (Interval::point(r_b[i]).powi(2) / Interval::point(p_inverse[i])).lo)
        .fold(f64::INFINITY, f64::min);
    let c1 = k1.min(k2);
    Ok(Theorem {
        r_b: r_b.to_vec(),
        eta,
        lambda_min_p,
        lambda_max_p,
        min_lambda_q: q,
        mu,
        epsilon,
        d,
        s,
        transfer,
        e1,
        e2,
        k1,
        k2,
        c1: if c1.is_nan() { 0.0 } else { c1 },
    })
}

/// Q = P − AᵀPA over the interval vertex `a` (row-major n × n), enclosing Q(A) for every A
/// it holds.
fn decrease_matrix(p: &DMatrix<f64>, a: &[Interval], n: usize) -> SymmetricIntervals {
    let pa = |l: usize, k: usize| (0..n).fold(Interval::ZERO, |acc, m| acc + a[m * n + k].scale(p[(l, m)]));
    let pa: Vec<Interval> = (0..n * n).map(|x| pa(x / n, x % n)).collect();
    SymmetricIntervals::from_fn(n, |j, k| {
        let apa = (0..n).fold(Interval::ZERO, |acc, l| acc + a[l * n + j] * pa[l * n + k]);
        Interval::point(p[(j, k)]) - apa
    })
}

/// A lower bound, proved, on the largest μ with Q − μP ⪰ 0 for every Q inside `q`: from the
/// floating-point smallest eigenvalue of L⁻¹QL⁻ᵀ (P = LLᵀ) down to where Q − μP is proved
/// positive definite. `None` where none is found.
fn contraction_lower(q: &SymmetricIntervals, p: &SymmetricIntervals, p_mid: &DMatrix<f64>) -> Option<f64> {
    let l = p_mid.clone().cholesky()?.l();
    let l_inv = l.clone().try_inverse()?;
    let estimate = (&l_inv * q.mid() * l_inv.transpose()).symmetric_eigenvalues().min();
    let scale = estimate.abs().max(1e-300);
    let mut step = 1e-12 * scale;
    for _ in 0..80 {
        let mu = estimate - step;
        if q.minus_scaled(mu, p).is_positive_definite() {
            return Some(mu);
        }
        step *= 2.0;
    }
    None
}

/// The square of the positive root r of e1·r² + e2·r = d, rounded down: the rationalised
/// r = 2d / (e2 + √(e2² + 4·e1·d)), which needs no special case for e1 = 0, evaluated in
/// intervals (its lower end is at most the root); ∞ where e1 = e2 = 0 (no remainder).
fn root_squared_lower(e1: f64, e2: f64, d: f64) -> f64 {
    if e1 == 0.0 && e2 == 0.0 {
        return f64::INFINITY;
    }
    let [e1, e2, d] = [e1, e2, d].map(Interval::point);
    let root = (Interval::point(2.0) * d) / (e2 + (e2.powi(2) + Interval::point(4.0) * e1 * d).sqrt());
    if root.may_be_undefined() || !(root.lo > 0.0) {
        return 0.0;
    }
    Interval::point(root.lo).powi(2).lo
}

/// The LMI for the problem's linearisation polytope.
pub fn solve_lmi(lin: &Linearisation) -> Result<lmi::LmiSolution, String> {
    lmi::solve(&lin.vertices)
}
