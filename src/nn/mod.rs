//! The multilayer perceptron ω̃: one definition, readable and writable as the JSON layout
//! shared with PyTorch-based tools (`weight` is out × in), evaluated over any `Scalar` and
//! exportable as an expression for the tape. zubov trains tanh networks; it verifies any of
//! the activations of `Activation`, per layer.

pub mod activation;
pub mod fit;
pub mod train;

pub use activation::Activation;

use crate::num::Scalar;
use crate::problem::expr::Expr;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Layer {
    /// out × in, as PyTorch stores it.
    pub weight: Vec<Vec<f64>>,
    pub bias: Vec<f64>,
    /// The activation after this layer, where it differs from the network's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub activation: Option<Activation>,
}

impl Layer {
    pub fn new(weight: Vec<Vec<f64>>, bias: Vec<f64>) -> Layer {
        Layer { weight, bias, activation: None }
    }
}

/// `V(x) = W_L σ(… σ(W_0 x + b_0) …) + b_L`: the network's `activation` σ after every layer
/// but the last, which is linear; a layer's own `activation` replaces that (on the last
/// layer too).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    pub activation: Activation,
    pub layers: Vec<Layer>,
}

impl Mlp {
    pub fn inputs(&self) -> usize {
        self.layers.first().map(|l| l.weight.first().map_or(0, |r| r.len())).unwrap_or(0)
    }

    /// Read and check a network file (other top-level keys, such as `source`, are ignored).
    pub fn from_file(path: &Path) -> Result<Mlp, String> {
        let text =
            std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read the network: {e}", path.display()))?;
        Mlp::from_json(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    pub fn from_json(text: &str) -> Result<Mlp, String> {
        let net: Mlp = serde_json::from_str(text).map_err(|e| format!("not a network file: {e}"))?;
        net.validate()?;
        Ok(net)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a network serialises")
    }

    /// The activation after layer `i`.
    pub fn activation_of(&self, i: usize) -> Activation {
        let last = i + 1 == self.layers.len();
        self.layers[i].activation.unwrap_or(if last { Activation::Identity } else { self.activation })
    }

    /// Dimensions agree layer to layer, the output is a scalar, every number is finite.
    pub fn validate(&self) -> Result<(), String> {
        if self.layers.is_empty() {
            return Err("the network has no layers".into());
        }
        let mut width = self.inputs();
        if width == 0 {
            return Err("the first layer has no inputs".into());
        }
        for (i, l) in self.layers.iter().enumerate() {
            if l.weight.is_empty() || l.weight.len() != l.bias.len() {
                return Err(format!("layer {i}: {} weight rows but {} biases", l.weight.len(), l.bias.len()));
            }
            if let Some(r) = l.weight.iter().find(|r| r.len() != width) {
                return Err(format!("layer {i}: a weight row has {} entries, expected {width}", r.len()));
            }
            if !l.weight.iter().flatten().chain(&l.bias).all(|v| v.is_finite()) {
                return Err(format!("layer {i}: non-finite weight or bias"));
            }
            width = l.bias.len();
        }
        if width != 1 {
            return Err(format!("the network must have one output, it has {width}"));
        }
        Ok(())
    }

    /// The layer walk both evaluations share: `affine(row, bias, h)` forms a neuron's
    /// pre-activation, `activate(σ, z)` applies layer's activation σ to it.
    fn apply<T: Clone>(
        &self,
        inputs: &[T],
        affine: impl Fn(&[f64], f64, &[T]) -> T,
        activate: impl Fn(Activation, T) -> T,
    ) -> T {
        let mut h: Vec<T> = inputs.to_vec();
        for (i, l) in self.layers.iter().enumerate() {
            let sigma = self.activation_of(i);
            h = l.weight.iter().zip(&l.bias).map(|(row, &b)| activate(sigma, affine(row, b, &h))).collect();
        }
        h.swap_remove(0)
    }

    /// The network applied to `x`, over any scalar type.
    pub fn forward<S: Scalar>(&self, x: &[S]) -> S {
        let affine = |row: &[f64], b: f64, h: &[S]| {
            row.iter().zip(h).fold(S::from_f64(b), |acc, (&w, &hj)| acc + S::from_f64(w) * hj)
        };
        self.apply(x, affine, |sigma, z| sigma.apply(z))
    }

    /// The network as an expression of `inputs` (weights are exact constants).
    pub fn expr(&self, inputs: &[Expr]) -> Expr {
        let affine = |row: &[f64], b: f64, h: &[Expr]| {
            row.iter().zip(h).map(|(&w, hj)| Expr::mul(Expr::num(w), hj.clone())).fold(Expr::num(b), Expr::add)
        };
        self.apply(inputs, affine, |sigma, z| sigma.expr(z))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::num::Interval;
    use crate::problem::expr::Tape;

    fn tiny() -> Mlp {
        Mlp::from_json(
            r#"{"activation": "tanh", "source": "test", "layers": [
                {"weight": [[1.0, -2.0], [0.5, 0.25]], "bias": [0.1, -0.3]},
                {"weight": [[2.0, -1.0]], "bias": [0.05]}]}"#,
        )
        .unwrap()
    }

    #[test]
    fn forward_and_expression_agree() {
        let net = tiny();
        let x = [0.3, -0.7];
        let direct = net.forward(&x);
        let by_hand = 2.0 * (0.3f64 + 1.4 + 0.1).tanh() - (0.15f64 - 0.175 - 0.3).tanh() + 0.05;
        assert!((direct - by_hand).abs() < 1e-15);
        let e = net.expr(&[Expr::Var(0), Expr::Var(1)]);
        let tape = Tape::compile(&[e], 2);
        assert_eq!(tape.eval_one(&x), direct);
        let iv: Interval = tape.eval_one(&[Interval::point(0.3), Interval::point(-0.7)]);
        assert!(iv.contains(direct));
    }

    #[test]
    fn bad_networks_are_rejected() {
        let unknown = Mlp::from_json(r#"{"activation": "swish", "layers": [{"weight": [[1.0]], "bias": [0.0]}]}"#);
        assert!(unknown.as_ref().unwrap_err().contains("swish") && unknown.unwrap_err().contains("leaky_relu"));
        let steep = r#"{"activation": {"leaky_relu": 1.5}, "layers": [{"weight": [[1.0]], "bias": [0.0]}]}"#;
        assert!(Mlp::from_json(steep).unwrap_err().contains("[0, 1]"));
        assert!(Mlp::from_json(r#"{"activation": "relu", "layers": []}"#).unwrap_err().contains("no layers"));
        let bad = r#"{"activation": "tanh", "layers": [{"weight": [[1.0, 2.0]], "bias": [0.0]}, {"weight": [[1.0, 2.0]], "bias": [0.0]}]}"#;
        assert!(Mlp::from_json(bad).unwrap_err().contains("expected 1"));
        assert!(Mlp::from_json("{}").is_err());
    }

    #[test]
    fn json_round_trips_exactly() {
        let net = tiny();
        assert_eq!(Mlp::from_json(&net.to_json()).unwrap(), net);
        let mixed = per_layer();
        assert_eq!(Mlp::from_json(&mixed.to_json()).unwrap(), mixed);
    }

    /// relu hidden layers, a leaky one in the middle (its slope written), a sigmoid output.
    fn per_layer() -> Mlp {
        Mlp::from_json(
            r#"{"activation": "relu", "layers": [
                {"weight": [[1.0, -1.0], [0.5, 2.0]], "bias": [0.1, -0.2]},
                {"weight": [[1.0, 1.0], [-1.0, 0.5]], "bias": [0.0, 0.3], "activation": {"leaky_relu": 0.2}},
                {"weight": [[2.0, -1.0]], "bias": [0.05], "activation": "sigmoid"}]}"#,
        )
        .unwrap()
    }

    #[test]
    fn each_layer_applies_its_own_activation() {
        let net = per_layer();
        assert_eq!(
            (0..3).map(|i| net.activation_of(i)).collect::<Vec<_>>(),
            [Activation::Relu, Activation::LeakyRelu(0.2), Activation::Sigmoid]
        );
        let x = [0.3, -0.7];
        let h1 = [(0.3f64 + 0.7 + 0.1).max(0.0), (0.15f64 - 1.4 - 0.2).max(0.0)];
        let z2 = [h1[0] + h1[1], -h1[0] + 0.5 * h1[1] + 0.3];
        let h2 = z2.map(|z| if z < 0.0 { 0.2 * z } else { z });
        let by_hand = 1.0 / (1.0 + (-(2.0 * h2[0] - h2[1] + 0.05)).exp());
        assert!((net.forward(&x) - by_hand).abs() < 1e-15, "{} against {by_hand}", net.forward(&x));
        let tape = Tape::compile(&[net.expr(&[Expr::Var(0), Expr::Var(1)])], 2);
        assert_eq!(tape.eval_one::<f64>(&x), net.forward(&x));
    }

    #[test]
    fn activations_are_the_functions_they_name() {
        let meant = |a: Activation, z: f64| match a {
            Activation::Tanh => z.tanh(),
            Activation::Relu => z.max(0.0),
            Activation::LeakyRelu(s) => {
                if z < 0.0 {
                    s * z
                } else {
                    z
                }
            }
            Activation::Sigmoid => 1.0 / (1.0 + (-z).exp()),
            Activation::Softplus => (1.0 + z.exp()).ln(),
            Activation::Identity => z,
        };
        for a in Activation::ALL {
            for z in [-30.0, -3.0, -0.5, 0.0, 0.25, 2.0, 30.0] {
                let (got, want) = (a.apply(z), meant(a, z));
                assert!((got - want).abs() <= 1e-14 * (1.0 + want.abs()), "{}({z}) = {got}, not {want}", a.name());
                let tape = Tape::compile(&[a.expr(Expr::Var(0))], 1);
                assert_eq!(tape.eval_one::<f64>(&[z]), got, "{}({z}): apply and expr differ", a.name());
            }
            assert_eq!(Activation::named(a.name()).map(|b| b.name()), Ok(a.name()));
        }
        // Softplus does not overflow where e^z does.
        assert_eq!(Activation::Softplus.apply(800.0), 800.0);
    }
}
