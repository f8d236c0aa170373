//! The initial ellipsoidal ROA of the seed's Appendix theorem: the polytope of linearisations,
//! the LMI's P, and c1 = min(k1, k2) from rigorous interval bounds on the Hessian of f.
//!
//! Floating-point margins (all make c1 smaller): eigenvalues computed by a symmetric
//! eigen-decomposition are moved by 1e-12·(1 + ‖M‖_F) in the unfavourable direction; the
//! vertices of an affine linearisation are interval-evaluated and their radius ρ enters
//! λ_min(Q_i) through ‖ΔQ‖ ≤ 2‖P‖‖A_i‖ρ + ‖P‖ρ² and e2 through ‖P^½‖‖P^-½‖ρ; norms of P^½
//! products get a relative 1e-9; the final c1 is scaled by 1 − 1e-9.

use super::lmi;
use crate::num::Interval;
use crate::problem::expr::{Expr, Func, Tape};
use nalgebra::{DMatrix, DVector};

/// The polytope containing D_x f(0, w) for every w ∈ W.
#[derive(Clone, Debug)]
pub struct Linearisation {
    pub vertices: Vec<DMatrix<f64>>,
    /// Frobenius bound on each vertex's rounding radius.
    pub radius: Vec<f64>,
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

const EIGEN_MARGIN: f64 = 1e-12;
const NORM_MARGIN: f64 = 1e-9;

fn eigen_margin(m: &DMatrix<f64>) -> f64 {
    EIGEN_MARGIN * (1.0 + m.norm())
}

/// λ_min(m), moved down by the eigenvalue margin.
pub fn lambda_min_lower(m: &DMatrix<f64>) -> f64 {
    m.clone().symmetric_eigenvalues().min() - eigen_margin(m)
}

/// λ_max(m), moved up by the eigenvalue margin.
pub fn lambda_max_upper(m: &DMatrix<f64>) -> f64 {
    m.clone().symmetric_eigenvalues().max() + eigen_margin(m)
}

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
        let to_matrix = |vals: &[f64]| DMatrix::from_fn(n, n, |i, j| vals[i * n + j]);
        if affine {
            let corners = 1usize << m;
            let (mut vertices, mut radius) = (Vec::new(), Vec::new());
            for c in 0..corners {
                let w: Vec<Interval> = (0..m).map(|k| Interval::point(self.w_box[k][(c >> k) & 1])).collect();
                let e = at(&w);
                vertices.push(to_matrix(&e.iter().map(|i| i.mid()).collect::<Vec<_>>()));
                radius.push(e.iter().map(|i| (i.hi - i.lo).powi(2)).sum::<f64>().sqrt());
            }
            Ok(Linearisation { vertices, radius, exact: true })
        } else {
            // Interval hulls over a grid of sub-boxes of W: every J(w) lies in the hull of the
            // sub-box holding w, so the corners of all the hulls span a polytope containing
            // every linearisation — much tighter than one hull over W when entries are
            // correlated (the rigid rod's two w-dependent entries).
            let pieces = if m == 0 { 1 } else { ((256f64).powf(1.0 / m as f64).floor() as usize).clamp(1, 16) };
            let depends_on_w: Vec<bool> = entries.iter().map(|e| (n..n + m).any(|w| e.depends_on(w))).collect();
            let (mut vertices, mut radius): (Vec<DMatrix<f64>>, Vec<f64>) = (Vec::new(), Vec::new());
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
                // Entries that depend on w take both hull bounds; the others (widened only
                // by the rounding of inexact constants) their midpoint, the rest going into
                // the vertex radius.
                let varying: Vec<usize> =
                    (0..hull.len()).filter(|&k| depends_on_w[k] && hull[k].lo != hull[k].hi).collect();
                if varying.len() > 10 {
                    return Err(format!(
                        "{} Jacobian entries depend non-affinely on w: too many hull vertices for the LMI",
                        varying.len()
                    ));
                }
                let rounding: f64 = (0..hull.len())
                    .filter(|k| !varying.contains(k))
                    .map(|k| (0.5 * (hull[k].hi - hull[k].lo)).next_up().powi(2))
                    .sum::<f64>()
                    .sqrt();
                for c in 0..(1usize << varying.len()) {
                    let mut vals: Vec<f64> = hull.iter().map(|i| i.mid()).collect();
                    for (b, &k) in varying.iter().enumerate() {
                        vals[k] = if (c >> b) & 1 == 1 { hull[k].hi } else { hull[k].lo };
                    }
                    vertices.push(to_matrix(&vals));
                    radius.push(rounding * (1.0 + NORM_MARGIN));
                }
            }
            Ok(Linearisation { vertices, radius, exact: false })
        }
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
                let mag = DMatrix::from_fn(n, n, |j, k| {
                    let h = out[i * n * n + j * n + k];
                    h.lo.abs().max(h.hi.abs())
                });
                let frobenius = mag.norm();
                if frobenius * (1.0 + NORM_MARGIN) <= *e {
                    // min(Frobenius, spectral) cannot raise the maximum: skip the eigenvalues.
                    continue;
                }
                let sym = (&mag + mag.transpose()) * 0.5;
                let spectral = lambda_max_upper(&sym) * (1.0 + NORM_MARGIN);
                let bound = frobenius.min(spectral) * (1.0 + NORM_MARGIN);
                *e = e.max(if bound.is_nan() { f64::INFINITY } else { bound });
            }
        }
        Ok(eta)
    }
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

/// Every quantity of the theorem, for the report and the certificate.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Theorem {
    pub r_b: Vec<f64>,
    pub eta: Vec<f64>,
    pub lambda_min_p: f64,
    pub lambda_max_p: f64,
    pub min_lambda_q: f64,
    pub epsilon: f64,
    pub d: f64,
    pub e1: f64,
    pub e2: f64,
    pub k1: f64,
    pub k2: f64,
    pub c1: f64,
}

/// c1 of the theorem for P, the box B = [−r_b, r_b] and the vertices (whose Q_i are
/// recomputed here). B ⊂ X ∩ X_v is the caller's to prove.
pub fn theorem(data: &MapData, lin: &Linearisation, p: &DMatrix<f64>, r_b: &[f64]) -> Result<Theorem, String> {
    let n = data.n;
    let p_norm = lambda_max_upper(p);
    let lambda_min_p = lambda_min_lower(p);
    if !(lambda_min_p > 0.0) {
        return Err("P is not positive definite".into());
    }
    let mut min_lambda_q = f64::INFINITY;
    for (a, rho) in lin.vertices.iter().zip(&lin.radius) {
        let q = p - a.transpose() * p * a;
        let perturbation = 2.0 * p_norm * a.norm() * rho + p_norm * rho * rho;
        min_lambda_q = min_lambda_q.min(lambda_min_lower(&q) - perturbation * (1.0 + NORM_MARGIN));
    }
    if !(min_lambda_q > 0.0) {
        return Err(format!("P does not make every vertex decrease (min λ(Q_i) = {min_lambda_q:.3e})"));
    }
    let epsilon = 0.01 * min_lambda_q;
    let d = min_lambda_q - epsilon;
    let eig = p.clone().symmetric_eigen();
    let sqrt_p =
        &eig.eigenvectors * DMatrix::from_diagonal(&eig.eigenvalues.map(f64::sqrt)) * eig.eigenvectors.transpose();
    let inv_sqrt_p = &eig.eigenvectors
        * DMatrix::from_diagonal(&eig.eigenvalues.map(|l| 1.0 / l.sqrt()))
        * eig.eigenvectors.transpose();
    let eta = data.hessian_bound(r_b)?;
    let eta_v = DVector::from_column_slice(&eta);
    let p_eta = (sqrt_p.abs() * &eta_v).norm() * (1.0 + NORM_MARGIN);
    let e1 = p_eta * p_eta / (4.0 * lambda_min_p) * (1.0 + NORM_MARGIN);
    let conditioning = sqrt_p.norm() * inv_sqrt_p.norm();
    let mut transfer = 0.0f64;
    for (a, rho) in lin.vertices.iter().zip(&lin.radius) {
        let m = &sqrt_p * a * &inv_sqrt_p;
        let norm = m.singular_values().max() * (1.0 + NORM_MARGIN) + conditioning * rho;
        transfer = transfer.max(norm);
    }
    let e2 = p_eta * transfer * (1.0 + NORM_MARGIN);
    // k1 = ((−e2 + √(e2² + 4 e1 d)) / (2 e1))², rationalised so that e1 = 0 is no special case.
    let root = 2.0 * d / (e2 + (e2 * e2 + 4.0 * e1 * d).sqrt());
    let k1 = if root.is_nan() { f64::INFINITY } else { root * root };
    let p_inv = p.clone().try_inverse().ok_or("P is singular")?;
    let k2 =
        (0..n).map(|i| r_b[i] * r_b[i] / (p_inv[(i, i)].abs() * (1.0 + NORM_MARGIN))).fold(f64::INFINITY, f64::min);
    let c1 = k1.min(k2) * (1.0 - NORM_MARGIN);
    Ok(Theorem {
        r_b: r_b.to_vec(),
        eta,
        lambda_min_p,
        lambda_max_p: p_norm,
        min_lambda_q,
        epsilon,
        d,
        e1,
        e2,
        k1,
        k2,
        c1,
    })
}

/// The LMI for the problem's linearisation polytope.
pub fn solve_lmi(lin: &Linearisation) -> Result<lmi::LmiSolution, String> {
    lmi::solve(&lin.vertices)
}
