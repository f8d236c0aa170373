//! Closed loops: `u = -K x` with a given gain or the discrete-time LQR gain of the
//! linearisation at the origin (disturbance at the centre of W).

use super::expr::Expr;
use nalgebra::DMatrix;

#[derive(Clone, Debug)]
pub enum ControlGain {
    Given(Vec<Vec<f64>>),
    Lqr { q: DMatrix<f64>, r: DMatrix<f64> },
}

#[derive(Clone, Debug)]
pub struct Control {
    pub inputs: Vec<String>,
    /// K, one row per input; the law is u = -K x.
    pub gain: Vec<Vec<f64>>,
    /// "given" or "lqr".
    pub method: &'static str,
    /// Spectral radius of the nominal closed-loop linearisation A - B K.
    pub spectral_radius: f64,
}

impl Control {
    /// Check or compute K for the map (variables x, w, then the inputs).
    pub fn resolve(
        inputs: Vec<String>,
        gain: ControlGain,
        map: &[Expr],
        n: usize,
        m: usize,
        w_centre: &[f64],
    ) -> Result<Control, String> {
        let p = inputs.len();
        let (a, b) = linearise(map, n, m, p, w_centre);
        let (k, method) = match gain {
            ControlGain::Given(k) => {
                if k.len() != p || k.iter().any(|row| row.len() != n) {
                    return Err(format!("`gain` must be {p} row(s) of {n} numbers (one row per input)"));
                }
                (DMatrix::from_fn(p, n, |i, j| k[i][j]), "given")
            }
            ControlGain::Lqr { q, r } => (dlqr(&a, &b, &q, &r)?, "lqr"),
        };
        let closed = &a - &b * &k;
        let spectral_radius = closed.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
        if !(spectral_radius < 1.0) {
            return Err(format!(
                "the closed loop u = -K x is not stable at the origin (spectral radius {spectral_radius:.4} >= 1)"
            ));
        }
        let gain = (0..p).map(|i| (0..n).map(|j| k[(i, j)]).collect()).collect();
        Ok(Control { inputs, gain, method, spectral_radius })
    }

    /// The substitution input variable → -K x (inputs are variables n+m..n+m+p).
    pub fn law(&self, n: usize, m: usize) -> impl Fn(usize) -> Option<Expr> + '_ {
        move |v| {
            let i = v.checked_sub(n + m).filter(|&i| i < self.inputs.len())?;
            let kx = (0..n)
                .map(|j| Expr::mul(Expr::num(self.gain[i][j]), Expr::Var(j)))
                .reduce(Expr::add)
                .unwrap_or_else(Expr::zero);
            Some(Expr::neg(kx))
        }
    }
}

/// Jacobians A = ∂f/∂x and B = ∂f/∂u at x = 0, u = 0, w = w_centre.
fn linearise(map: &[Expr], n: usize, m: usize, p: usize, w_centre: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut point = vec![0.0; n + m + p];
    point[n..n + m].copy_from_slice(w_centre);
    let jac = |i: usize, var: usize| -> f64 { map[i].derivative(var).eval(&point) };
    let a = DMatrix::from_fn(n, n, jac);
    let b = DMatrix::from_fn(n, p, |i, j| jac(i, n + m + j));
    (a, b)
}

/// The infinite-horizon discrete LQR gain by Riccati iteration.
pub fn dlqr(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> Result<DMatrix<f64>, String> {
    let mut p = q.clone();
    for _ in 0..1_000_000 {
        let btp = b.transpose() * &p;
        let s = r + &btp * b;
        let s_inv = s.try_inverse().ok_or("the LQR weight R + B'PB is singular")?;
        let k = &s_inv * &btp * a;
        let next = q + a.transpose() * &p * a - a.transpose() * &p * b * &k;
        let change = (&next - &p).abs().max();
        p = next;
        if !p.iter().all(|v| v.is_finite()) {
            break;
        }
        if change <= 1e-13 * (1.0 + p.abs().max()) {
            let btp = b.transpose() * &p;
            let s_inv = (r + &btp * b).try_inverse().ok_or("the LQR weight R + B'PB is singular")?;
            return Ok(s_inv * btp * a);
        }
    }
    Err("the Riccati iteration did not converge: is (A, B) stabilisable at the origin?".into())
}

/// A weight: a list (its diagonal) or a square matrix, symmetric positive (semi)definite.
pub fn weight_matrix(v: &toml::Value, size: usize) -> Result<DMatrix<f64>, String> {
    let number = |x: &toml::Value| x.as_float().or_else(|| x.as_integer().map(|i| i as f64));
    let arr = v.as_array().ok_or("expected a list (the diagonal) or a matrix")?;
    if arr.len() != size {
        return Err(format!("expected {size} entries, found {}", arr.len()));
    }
    let m = if arr.iter().all(|x| number(x).is_some()) {
        DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(size, arr.iter().filter_map(number)))
    } else {
        let rows: Option<Vec<Vec<f64>>> =
            arr.iter().map(|row| row.as_array().and_then(|r| r.iter().map(number).collect())).collect();
        let rows = rows.ok_or("entries must all be numbers, or all be rows of numbers")?;
        if rows.iter().any(|r| r.len() != size) {
            return Err(format!("each row must have {size} numbers"));
        }
        DMatrix::from_fn(size, size, |i, j| rows[i][j])
    };
    if (&m - m.transpose()).abs().max() > 1e-12 * (1.0 + m.abs().max()) {
        return Err("the weight matrix must be symmetric".into());
    }
    if m.clone().symmetric_eigenvalues().iter().any(|&e| e < 0.0) {
        return Err("the weight matrix must be positive semidefinite".into());
    }
    Ok(m)
}
