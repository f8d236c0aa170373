//! The common quadratic Lyapunov LMI of the paper's Appendix: find P ≻ 0 with
//! Q_i = P − A_iᵀ P A_i ≻ 0 at every vertex A_i, maximising the decrease margin
//! t = min(min_i λ_min(Q_i), λ_min(P)) subject to P ⪯ I. With λ_max(P) ≤ 1 the margin
//! bounds the guaranteed contraction ν(Ax) ≤ (1 − t) ν(x) of every vertex linearisation, so
//! this normalisation maximises a decay rate, which is better founded than a trace
//! normalisation (on the rigid rod both gave P of similar conditioning).
//!
//! The objective is concave in P (a minimum of smallest eigenvalues of affine maps), so
//! Kelley's cutting-plane method solves it: each LP (pure-Rust `clarabel`, no SDP cone)
//! maximises t over the cuts vᵀQ_i(P)v ≥ t gathered so far at the eigenvectors of the
//! smallest eigenvalues; the LP optimum bounds the true optimum from above, the best P
//! found bounds it from below, and the loop stops when the gap is small.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};

#[derive(Clone, Debug)]
pub struct LmiSolution {
    /// λ_max(P) ≤ 1.
    pub p: DMatrix<f64>,
    /// min(min_i λ_min(Q_i), λ_min(P)) at `p`, by a symmetric eigen-decomposition.
    pub margin: f64,
    /// Upper bound on the optimum from the last LP.
    pub upper_bound: f64,
    pub iterations: usize,
}

/// Cuts added per round of the cutting-plane loop.
const MAX_CUTS_PER_ROUND: usize = 8;

/// Symmetric-matrix variables: the upper triangle, row by row.
fn n_vars(n: usize) -> usize {
    n * (n + 1) / 2
}

fn matrix_of(p: &[f64], n: usize) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(n, n);
    let mut k = 0;
    for i in 0..n {
        for j in i..n {
            m[(i, j)] = p[k];
            m[(j, i)] = p[k];
            k += 1;
        }
    }
    m
}

/// Coefficients of P ↦ vᵀPv − uᵀPu on the upper-triangle variables.
fn cut_row(v: &DVector<f64>, u: &DVector<f64>) -> Vec<f64> {
    let n = v.len();
    let mut row = Vec::with_capacity(n_vars(n));
    for i in 0..n {
        for j in i..n {
            let k = if i == j { 1.0 } else { 2.0 };
            row.push(k * (v[i] * v[j] - u[i] * u[j]));
        }
    }
    row
}

/// The smallest eigenvalue and its eigenvector.
fn smallest_eigen(m: &DMatrix<f64>) -> (f64, DVector<f64>) {
    let eig = m.clone().symmetric_eigen();
    let (k, &val) = eig.eigenvalues.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).expect("non-empty");
    (val, eig.eigenvectors.column(k).into_owned())
}

/// The smallest eigenvalue of P (`vertex` None) or of Q_i, and its eigenvector: where the
/// next cut goes.
struct Smallest {
    value: f64,
    vector: DVector<f64>,
    vertex: Option<usize>,
}

/// The margin of P: min over vertices of λ_min(Q_i), and λ_min(P), with each part.
fn evaluate(p: &DMatrix<f64>, vertices: &[DMatrix<f64>]) -> (f64, Vec<Smallest>) {
    let (value, vector) = smallest_eigen(p);
    let mut parts = vec![Smallest { value, vector, vertex: None }];
    for (i, a) in vertices.iter().enumerate() {
        let (value, vector) = smallest_eigen(&(p - a.transpose() * p * a));
        parts.push(Smallest { value, vector, vertex: Some(i) });
    }
    let top = p.clone().symmetric_eigen();
    let (k, &lmax) = top.eigenvalues.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).expect("non-empty");
    // Scaling P by 1/λ_max keeps it feasible and scales the margin by the same factor.
    let margin = parts.iter().map(|x| x.value).fold(f64::INFINITY, f64::min) / lmax.max(1.0);
    parts.push(Smallest { value: lmax, vector: top.eigenvectors.column(k).into_owned(), vertex: Some(usize::MAX) });
    (margin, parts)
}

/// Solve the LMI over the vertex matrices. `Err` if no P with a positive margin exists
/// (to the method's tolerance).
pub fn solve(vertices: &[DMatrix<f64>]) -> Result<LmiSolution, String> {
    let n = vertices.first().map(|a| a.nrows()).ok_or("no vertex matrices")?;
    let nv = n_vars(n);
    // Cuts as rows over [p; t]: row·p − t ≥ 0.
    let mut cuts: Vec<Vec<f64>> = Vec::new();
    let identity = DMatrix::<f64>::identity(n, n);
    let add_cut = |cuts: &mut Vec<Vec<f64>>, v: &DVector<f64>, a: Option<&DMatrix<f64>>| {
        let u = a.map(|a| a * v).unwrap_or_else(|| DVector::zeros(n));
        cuts.push(cut_row(v, &u));
    };
    for k in 0..n {
        let e = identity.column(k).into_owned();
        add_cut(&mut cuts, &e, None);
        for a in vertices {
            add_cut(&mut cuts, &e, Some(a));
        }
    }
    // vᵀPv ≤ 1 at the eigenvectors where λ_max(P) exceeded 1 (P ⪯ I).
    let mut upper_cuts: Vec<Vec<f64>> =
        (0..n).map(|k| cut_row(&identity.column(k).into_owned(), &DVector::zeros(n))).collect();
    let mut best: Option<(f64, DMatrix<f64>)> = None;
    let mut upper = f64::INFINITY;
    for iteration in 1..=400 {
        let (p_vec, t) = solve_lp(&cuts, &upper_cuts, nv)?;
        upper = upper.min(t);
        let p = matrix_of(&p_vec, n);
        let (margin, parts) = evaluate(&p, vertices);
        if best.as_ref().is_none_or(|(m, _)| margin > *m) {
            let scale = p.clone().symmetric_eigenvalues().max().max(1.0);
            best = Some((margin, p / scale));
        }
        let best_margin = best.as_ref().map_or(f64::NEG_INFINITY, |b| b.0);
        if upper - best_margin <= 1e-9 + 1e-6 * best_margin.abs() {
            return finish(best, upper, iteration, vertices);
        }
        if upper <= 0.0 {
            break; // the LP proves no positive margin is possible
        }
        // Only the most violated cuts: the LP stays small, and the others are usually implied.
        let mut parts = parts;
        parts.sort_by(|a, b| a.value.total_cmp(&b.value));
        let mut added = 0;
        for part in parts {
            if part.vertex != Some(usize::MAX) && part.value < t - 1e-12 {
                if added == MAX_CUTS_PER_ROUND {
                    continue;
                }
                added += 1;
            }
            match part.vertex {
                Some(usize::MAX) if part.value > 1.0 + 1e-12 => {
                    upper_cuts.push(cut_row(&part.vector, &DVector::zeros(n)))
                }
                Some(usize::MAX) => {}
                vertex if part.value < t - 1e-12 => add_cut(&mut cuts, &part.vector, vertex.map(|i| &vertices[i])),
                _ => {}
            }
        }
    }
    finish(best, upper, 400, vertices)
}

fn finish(
    best: Option<(f64, DMatrix<f64>)>,
    upper: f64,
    iterations: usize,
    vertices: &[DMatrix<f64>],
) -> Result<LmiSolution, String> {
    match best {
        Some((margin, p)) if margin > 0.0 => Ok(LmiSolution { p, margin, upper_bound: upper, iterations }),
        Some((margin, _)) => Err(format!(
            "the LMI is infeasible: no common quadratic Lyapunov function for the vertices of D_x f(0, W) \
             (best margin {margin:.3e}, LP bound {upper:.3e}): {}",
            why_infeasible(vertices)
        )),
        None => Err("the LMI could not be solved".into()),
    }
}

/// What a user can do about an infeasible LMI: a vertex whose spectral radius is at least 1
/// is not exponentially stable by itself (no P can serve it); where every vertex is, no
/// single P serves them all together.
fn why_infeasible(vertices: &[DMatrix<f64>]) -> String {
    let radius = |a: &DMatrix<f64>| a.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
    let (k, largest) =
        vertices.iter().map(radius).enumerate().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or((0, f64::NAN));
    if largest >= 1.0 {
        format!(
            "vertex {} of {} has spectral radius {largest:.4} >= 1, so the origin is not exponentially stable \
             there; check that the origin is the equilibrium (f(0, w) = 0) and, where the system has inputs, \
             that [control] stabilises it",
            k + 1,
            vertices.len()
        )
    } else {
        format!(
            "every vertex is stable by itself (largest spectral radius {largest:.4}), but no single P serves \
             all {} together; a narrower W may admit one",
            vertices.len()
        )
    }
}

/// max t s.t. cut·p ≥ t for every cut, upper·p ≤ 1 for every upper cut, |p_k| ≤ 1, t ≤ 1.
fn solve_lp(cuts: &[Vec<f64>], upper_cuts: &[Vec<f64>], nv: usize) -> Result<(Vec<f64>, f64), String> {
    let nx = nv + 1;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut b = Vec::new();
    // Inequalities A x ≤ b: t − cut·p ≤ 0; upper·p ≤ 1; ±p_k ≤ 1; t ≤ 1.
    for cut in cuts {
        let mut r: Vec<f64> = cut.iter().map(|c| -c).collect();
        r.push(1.0);
        rows.push(r);
        b.push(0.0);
    }
    for cut in upper_cuts {
        let mut r = cut.clone();
        r.push(0.0);
        rows.push(r);
        b.push(1.0);
    }
    for k in 0..nv {
        for sign in [1.0, -1.0] {
            let mut r = vec![0.0; nx];
            r[k] = sign;
            rows.push(r);
            b.push(1.0);
        }
    }
    let mut r = vec![0.0; nx];
    r[nv] = 1.0;
    rows.push(r);
    b.push(1.0);
    let a = dense_to_csc(&rows, nx);
    let p = CscMatrix::<f64>::zeros((nx, nx));
    let mut q = vec![0.0; nx];
    q[nv] = -1.0;
    let cones: [SupportedConeT<f64>; 1] = [NonnegativeConeT(rows.len())];
    let settings = DefaultSettingsBuilder::default().verbose(false).max_iter(200).build().map_err(|e| e.to_string())?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|e| format!("LP set-up: {e:?}"))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let x = &solver.solution.x;
            Ok((x[..nv].to_vec(), x[nv]))
        }
        s => Err(format!("the LMI's LP failed: {s:?}")),
    }
}

fn dense_to_csc(rows: &[Vec<f64>], ncols: usize) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..ncols {
        for (i, r) in rows.iter().enumerate() {
            if r[j] != 0.0 {
                rowval.push(i);
                nzval.push(r[j]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows.len(), ncols, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_vertices(p: &DMatrix<f64>, vertices: &[DMatrix<f64>], margin: f64) {
        assert!(p.clone().symmetric_eigenvalues().max() <= 1.0 + 1e-9);
        assert!(p.clone().symmetric_eigenvalues().min() > 0.0);
        for a in vertices {
            let q = p - a.transpose() * p * a;
            let l = q.symmetric_eigenvalues().min();
            assert!(l >= margin - 1e-12, "{l} < {margin}");
        }
    }

    #[test]
    fn a_robust_pair_of_vertices_gets_a_common_p() {
        // Neither vertex's own Lyapunov P need work for the other.
        let a1 = DMatrix::from_row_slice(2, 2, &[1.0, 0.2, -0.1, 0.95]);
        let a2 = DMatrix::from_row_slice(2, 2, &[1.0, 0.2, -0.1, 0.85]);
        let s = solve(&[a1.clone(), a2.clone()]).unwrap();
        assert!(s.margin > 0.0);
        assert!(s.upper_bound - s.margin < 1e-6);
        check_vertices(&s.p, &[a1, a2], s.margin);
    }

    #[test]
    fn a_scalar_contraction_has_the_closed_form_margin() {
        // n = 1, P ≤ 1: P = 1, Q = 1 - a^2; margin = min(1, 1 - a^2).
        let s = solve(&[DMatrix::from_element(1, 1, 0.6), DMatrix::from_element(1, 1, -0.8)]).unwrap();
        assert!((s.margin - 0.36).abs() < 1e-7, "{}", s.margin);
    }

    #[test]
    fn unstable_vertices_are_infeasible_and_named() {
        let a = DMatrix::from_row_slice(2, 2, &[1.1, 0.0, 0.0, 0.5]);
        let stable = DMatrix::from_row_slice(2, 2, &[0.5, 0.0, 0.0, 0.5]);
        let err = solve(&[stable, a]).unwrap_err();
        assert!(err.contains("infeasible") && err.contains("vertex 2 of 2 has spectral radius 1.1000"), "{err}");
    }

    /// Two nilpotent vertices (spectral radius 0) whose product has spectral radius 9:
    /// switching between them diverges, so no common P exists, though each is stable.
    #[test]
    fn stable_vertices_without_a_common_p_are_told_apart_from_unstable_ones() {
        let a1 = DMatrix::from_row_slice(2, 2, &[0.0, 3.0, 0.0, 0.0]);
        let a2 = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 3.0, 0.0]);
        let err = solve(&[a1, a2]).unwrap_err();
        assert!(err.contains("every vertex is stable by itself (largest spectral radius 0.0000)"), "{err}");
    }
}
