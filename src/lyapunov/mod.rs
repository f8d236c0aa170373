//! Quadratic Lyapunov functions ν(x) = xᵀPx for the initial ROA.

pub mod ellipsoid;
pub mod lmi;
pub mod verified;

use crate::num::{Dual, Scalar, DUAL_MAX};
use crate::problem::expr::{Expr, Tape};
use crate::problem::{Initial, Problem};
use nalgebra::DMatrix;

/// D_x f(0, w): the Jacobian of the map at the origin for disturbance `w`, by forward-mode
/// differentiation through the map's tape.
pub fn jacobian_at_origin(problem: &Problem, w: &[f64]) -> DMatrix<f64> {
    let (n, m) = (problem.n(), problem.m());
    let tape = Tape::compile(&problem.map, n + m);
    let mut inputs: Vec<Dual<f64, DUAL_MAX>> = (0..n).map(|i| Dual::variable(0.0, i, n)).collect();
    inputs.extend(w.iter().map(|&v| Dual::from_f64(v)));
    let f = tape.eval_vec(&inputs);
    DMatrix::from_fn(n, n, |i, j| f[i].d[j])
}

/// xᵀPx as an expression over the states.
pub fn quadratic_form(p: &DMatrix<f64>) -> Expr {
    let n = p.nrows();
    let mut terms = Vec::new();
    for i in 0..n {
        for j in i..n {
            let coef = if i == j { p[(i, i)] } else { p[(i, j)] + p[(j, i)] };
            if coef != 0.0 {
                terms.push(Expr::mul(Expr::num(coef), Expr::mul(Expr::Var(i), Expr::Var(j))));
            }
        }
    }
    terms.into_iter().reduce(Expr::add).unwrap_or_else(Expr::zero)
}

/// The initial Lyapunov function ν named by `alpha`: the file's ν for `method = "given"`,
/// xᵀPx with the LMI's P (trace 1) over the linearisation polytope for `"quadratic"`.
pub fn initial_nu(problem: &Problem) -> Result<Expr, String> {
    match &problem.initial {
        Initial::Given { nu, .. } => Ok(nu.clone()),
        Initial::Quadratic { .. } => {
            let data = ellipsoid::MapData { map: &problem.map, n: problem.n(), w_box: &problem.w_box };
            Ok(quadratic_form(&lmi::solve(&data.linearisation()?.vertices)?.p))
        }
    }
}
