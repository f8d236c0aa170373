//! The tanh multilayer perceptron ω̃: one definition, readable and writable as the JSON layout
//! shared with PyTorch-based tools (`weight` is out × in), evaluated over any `Scalar` and
//! exportable as an expression for the tape.

pub mod fit;
pub mod train;

use crate::num::Scalar;
use crate::problem::expr::{Expr, Func};
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Layer {
    /// out × in, as PyTorch stores it.
    pub weight: Vec<Vec<f64>>,
    pub bias: Vec<f64>,
}

/// `V(x) = W_L tanh(… tanh(W_0 x + b_0) …) + b_L`: tanh after every layer but the last.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    pub activation: String,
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

    /// Dimensions agree layer to layer, the output is a scalar, every number is finite.
    pub fn validate(&self) -> Result<(), String> {
        if self.activation != "tanh" {
            return Err(format!("activation \"{}\" is not supported (only \"tanh\")", self.activation));
        }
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
    /// pre-activation, `tanh` activates every layer but the last.
    fn apply<T: Clone>(&self, inputs: &[T], affine: impl Fn(&[f64], f64, &[T]) -> T, tanh: impl Fn(T) -> T) -> T {
        let mut h: Vec<T> = inputs.to_vec();
        for (i, l) in self.layers.iter().enumerate() {
            let last = i + 1 == self.layers.len();
            h = l
                .weight
                .iter()
                .zip(&l.bias)
                .map(|(row, &b)| {
                    let z = affine(row, b, &h);
                    if last {
                        z
                    } else {
                        tanh(z)
                    }
                })
                .collect();
        }
        h.swap_remove(0)
    }

    /// The network applied to `x`, over any scalar type.
    pub fn forward<S: Scalar>(&self, x: &[S]) -> S {
        let affine = |row: &[f64], b: f64, h: &[S]| {
            row.iter().zip(h).fold(S::from_f64(b), |acc, (&w, &hj)| acc + S::from_f64(w) * hj)
        };
        self.apply(x, affine, S::tanh)
    }

    /// The network as an expression of `inputs` (weights are exact constants).
    pub fn expr(&self, inputs: &[Expr]) -> Expr {
        let affine = |row: &[f64], b: f64, h: &[Expr]| {
            row.iter().zip(h).map(|(&w, hj)| Expr::mul(Expr::num(w), hj.clone())).fold(Expr::num(b), Expr::add)
        };
        self.apply(inputs, affine, |z| Expr::call(Func::Tanh, z))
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
        assert!(Mlp::from_json(r#"{"activation": "relu", "layers": []}"#).unwrap_err().contains("relu"));
        let bad = r#"{"activation": "tanh", "layers": [{"weight": [[1.0, 2.0]], "bias": [0.0]}, {"weight": [[1.0, 2.0]], "bias": [0.0]}]}"#;
        assert!(Mlp::from_json(bad).unwrap_err().contains("expected 1"));
        assert!(Mlp::from_json("{}").is_err());
    }

    #[test]
    fn json_round_trips_exactly() {
        let net = tiny();
        assert_eq!(Mlp::from_json(&net.to_json()).unwrap(), net);
    }
}
