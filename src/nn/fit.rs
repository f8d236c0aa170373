//! Least-squares fitting of the network to target values by full-batch Adam with
//! hand-written backpropagation (f64, deterministic for any thread count: per-chunk
//! gradients are summed in chunk order).

use super::{Layer, Mlp};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;

/// A tanh network with the given widths (inputs, hidden…, 1), Xavier-uniform weights.
pub fn initial_network(widths: &[usize], seed: u64) -> Mlp {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let layers = widths
        .windows(2)
        .map(|w| {
            let (fan_in, fan_out) = (w[0], w[1]);
            let a = (6.0 / (fan_in + fan_out) as f64).sqrt();
            Layer {
                weight: (0..fan_out).map(|_| (0..fan_in).map(|_| rng.gen_range(-a..a)).collect()).collect(),
                bias: vec![0.0; fan_out],
            }
        })
        .collect();
    Mlp { activation: "tanh".into(), layers }
}

/// The parameters as one flat vector (layer by layer: weights row-major, then biases).
fn flatten(net: &Mlp) -> Vec<f64> {
    net.layers.iter().flat_map(|l| l.weight.iter().flatten().chain(&l.bias).copied()).collect()
}

fn unflatten(net: &mut Mlp, theta: &[f64]) {
    let mut k = 0;
    for l in &mut net.layers {
        for v in l.weight.iter_mut().flatten().chain(l.bias.iter_mut()) {
            *v = theta[k];
            k += 1;
        }
    }
}

/// Mean squared error and its gradient (flat, as `flatten`) over the samples.
pub fn mse_gradient(net: &Mlp, inputs: &[Vec<f64>], targets: &[f64]) -> (f64, Vec<f64>) {
    let n_params = flatten(net).len();
    let parts: Vec<(f64, Vec<f64>)> = inputs
        .par_chunks(256)
        .zip(targets.par_chunks(256))
        .map(|(xs, ts)| {
            let mut grad = vec![0.0; n_params];
            let mut loss = 0.0;
            for (x, &t) in xs.iter().zip(ts) {
                let (y, acts) = forward_keep(net, x);
                let r = y - t;
                loss += r * r;
                backward(net, &acts, 2.0 * r, &mut grad);
            }
            (loss, grad)
        })
        .collect();
    let scale = 1.0 / inputs.len().max(1) as f64;
    let mut grad = vec![0.0; n_params];
    let mut loss = 0.0;
    for (l, g) in parts {
        loss += l;
        for (a, b) in grad.iter_mut().zip(g) {
            *a += b;
        }
    }
    grad.iter_mut().for_each(|g| *g *= scale);
    (loss * scale, grad)
}

/// The output and every layer's activations (input first).
fn forward_keep(net: &Mlp, x: &[f64]) -> (f64, Vec<Vec<f64>>) {
    let mut acts = vec![x.to_vec()];
    for (i, l) in net.layers.iter().enumerate() {
        let last = i + 1 == net.layers.len();
        let h = acts.last().expect("input");
        let z: Vec<f64> = l
            .weight
            .iter()
            .zip(&l.bias)
            .map(|(row, b)| {
                let s = b + row.iter().zip(h).map(|(w, v)| w * v).sum::<f64>();
                if last {
                    s
                } else {
                    s.tanh()
                }
            })
            .collect();
        acts.push(z);
    }
    let y = acts.last().expect("output")[0];
    (y, acts)
}

/// Accumulate d(output)/dθ · `seed` into `grad`.
fn backward(net: &Mlp, acts: &[Vec<f64>], seed: f64, grad: &mut [f64]) {
    let offsets: Vec<usize> = net
        .layers
        .iter()
        .scan(0, |k, l| {
            let start = *k;
            *k += l.weight.len() * l.weight[0].len() + l.bias.len();
            Some(start)
        })
        .collect();
    let mut delta = vec![seed];
    for (i, l) in net.layers.iter().enumerate().rev() {
        let h = &acts[i];
        let fan_in = h.len();
        let off = offsets[i];
        for (o, d) in delta.iter().enumerate() {
            for (j, hj) in h.iter().enumerate() {
                grad[off + o * fan_in + j] += d * hj;
            }
            grad[off + l.weight.len() * fan_in + o] += d;
        }
        if i > 0 {
            delta = (0..fan_in)
                .map(|j| {
                    let back: f64 = delta.iter().zip(&l.weight).map(|(d, row)| d * row[j]).sum();
                    back * (1.0 - h[j] * h[j])
                })
                .collect();
        }
    }
}

/// Fit by full-batch Adam for `epochs` steps with learning rate `lr`; returns the final MSE.
pub fn fit(net: &mut Mlp, inputs: &[Vec<f64>], targets: &[f64], epochs: usize, lr: f64) -> f64 {
    let mut theta = flatten(net);
    let (mut m, mut v) = (vec![0.0; theta.len()], vec![0.0; theta.len()]);
    let (b1, b2, eps) = (0.9, 0.999, 1e-8);
    let mut loss = f64::INFINITY;
    for t in 1..=epochs {
        unflatten(net, &theta);
        let (l, g) = mse_gradient(net, inputs, targets);
        loss = l;
        for k in 0..theta.len() {
            m[k] = b1 * m[k] + (1.0 - b1) * g[k];
            v[k] = b2 * v[k] + (1.0 - b2) * g[k] * g[k];
            let mh = m[k] / (1.0 - b1.powi(t as i32));
            let vh = v[k] / (1.0 - b2.powi(t as i32));
            theta[k] -= lr * mh / (vh.sqrt() + eps);
        }
    }
    unflatten(net, &theta);
    loss.min(mse_gradient(net, inputs, targets).0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backprop_matches_finite_differences() {
        let net = initial_network(&[2, 5, 4, 1], 3);
        let xs = vec![vec![0.3, -0.2], vec![-0.7, 0.5], vec![0.1, 0.9]];
        let ts = vec![0.1, -0.4, 0.25];
        let (_, g) = mse_gradient(&net, &xs, &ts);
        let theta = flatten(&net);
        for k in (0..theta.len()).step_by(3) {
            let h = 1e-6;
            let mut plus = net.clone();
            let mut t = theta.clone();
            t[k] += h;
            unflatten(&mut plus, &t);
            let mut minus = net.clone();
            t[k] -= 2.0 * h;
            unflatten(&mut minus, &t);
            let fd = (mse_gradient(&plus, &xs, &ts).0 - mse_gradient(&minus, &xs, &ts).0) / (2.0 * h);
            assert!((fd - g[k]).abs() < 1e-7 * (1.0 + fd.abs()), "param {k}: {fd} vs {}", g[k]);
        }
    }

    #[test]
    fn fitting_reduces_the_error_on_a_quadratic() {
        let xs: Vec<Vec<f64>> = crate::sim::halton_points(&[[-1.0, 1.0], [-1.0, 1.0]], 400);
        let ts: Vec<f64> = xs.iter().map(|x| x[0] * x[0] + 0.5 * x[1] * x[1]).collect();
        let mut net = initial_network(&[2, 10, 10, 1], 1);
        let before = mse_gradient(&net, &xs, &ts).0;
        let after = fit(&mut net, &xs, &ts, 400, 0.01);
        assert!(after < before / 50.0 && after < 1e-3, "{before} -> {after}");
    }
}
