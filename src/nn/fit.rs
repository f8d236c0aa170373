//! Least-squares fitting of a network to target values: the training loss with its data
//! term alone (used to build benchmark networks from known Lyapunov functions).

use super::train::{optimise, parameters, Loss, Objective, Samples, Schedule, Shape, Weights};
use super::{Layer, Mlp};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A tanh network with the given widths (inputs, hidden…, 1), Xavier-uniform weights.
pub fn initial_network(widths: &[usize], seed: u64) -> Mlp {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let layers = widths
        .windows(2)
        .map(|w| {
            let (fan_in, fan_out) = (w[0], w[1]);
            let a = (6.0 / (fan_in + fan_out) as f64).sqrt();
            Layer::new(
                (0..fan_out).map(|_| (0..fan_in).map(|_| rng.gen_range(-a..a)).collect()).collect(),
                vec![0.0; fan_out],
            )
        })
        .collect();
    Mlp { activation: crate::nn::Activation::Tanh, layers }
}

/// Fit `net` to `targets` at `inputs` (mean squared error) under `schedule`; returns the loss.
pub fn fit(net: &mut Mlp, inputs: &[Vec<f64>], targets: &[f64], schedule: &Schedule) -> Loss {
    let shape = Shape::of(net);
    let samples =
        Samples { dim: shape.widths[0], data: inputs.concat(), targets: targets.to_vec(), ..Samples::default() };
    let objective =
        Objective { shape: &shape, samples: &samples, weights: Weights { data: 1.0, physics: 0.0, monotone: 0.0 } };
    let done = optimise(&objective, parameters(net), schedule, &mut |_| {});
    *net = shape.to_mlp(&done.theta);
    done.loss
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fitting_reduces_the_error_on_a_quadratic() {
        let xs: Vec<Vec<f64>> = crate::sim::halton_points(&[[-1.0, 1.0], [-1.0, 1.0]], 400);
        let ts: Vec<f64> = xs.iter().map(|x| x[0] * x[0] + 0.5 * x[1] * x[1]).collect();
        let mut net = initial_network(&[2, 10, 10, 1], 1);
        let schedule = Schedule { adam_epochs: 300, lbfgs_iterations: 2000, ..Schedule::default() };
        let after = fit(&mut net, &xs, &ts, &schedule);
        assert!(after.data < 1e-6, "{after:?}");
        let x = [0.3, -0.6];
        assert!((net.forward(&x) - (0.09 + 0.18)).abs() < 1e-2);
    }
}
