//! The activations a network may use, each defined once over any `Scalar` and as an
//! expression: the verifier encloses a network through its expression, so every activation is
//! built from operations that already have sound interval and derivative enclosures (a kink
//! of ReLU is `max`'s, whose slope is set-valued across it).

use crate::num::Scalar;
use crate::problem::expr::{Expr, Func};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// PyTorch's default negative slope of `LeakyReLU`, for `"leaky_relu"` without one.
pub const DEFAULT_NEGATIVE_SLOPE: f64 = 0.01;

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activation {
    Tanh,
    /// max(z, 0).
    Relu,
    /// max(z, s·z) for the negative slope s ∈ [0, 1].
    LeakyRelu(f64),
    /// 1 / (1 + e^(−z)), evaluated as ½ + ½ tanh(z/2) (the same function, and one monotone
    /// operation for the enclosures instead of four).
    Sigmoid,
    /// ln(1 + e^z), evaluated as max(z, 0) + ln(1 + e^(−|z|)) (the same function, without
    /// the overflow of e^z for large z).
    Softplus,
    Identity,
}

impl Activation {
    /// Every activation, `leaky_relu` with PyTorch's default slope: the one table that names
    /// them (`named` reads a name through it, errors list it).
    pub const ALL: [Activation; 6] = [
        Activation::Tanh,
        Activation::Relu,
        Activation::LeakyRelu(DEFAULT_NEGATIVE_SLOPE),
        Activation::Sigmoid,
        Activation::Softplus,
        Activation::Identity,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Activation::Tanh => "tanh",
            Activation::Relu => "relu",
            Activation::LeakyRelu(_) => "leaky_relu",
            Activation::Sigmoid => "sigmoid",
            Activation::Softplus => "softplus",
            Activation::Identity => "identity",
        }
    }

    /// The activation of a name (`leaky_relu` with PyTorch's default slope).
    pub fn named(name: &str) -> Result<Activation, String> {
        Self::ALL
            .into_iter()
            .find(|a| a.name() == name)
            .ok_or_else(|| format!("activation \"{name}\" is not supported (one of {})", Self::names().join(", ")))
    }

    fn names() -> Vec<&'static str> {
        Self::ALL.map(Activation::name).to_vec()
    }

    /// A leaky ReLU's slope must keep it the max of z and s·z.
    pub fn validate(self) -> Result<(), String> {
        match self {
            Activation::LeakyRelu(s) if !(0.0..=1.0).contains(&s) => {
                Err(format!("leaky_relu's negative slope must lie in [0, 1], not {s}"))
            }
            _ => Ok(()),
        }
    }

    /// The activation at `z`, over any scalar type.
    pub fn apply<S: Scalar>(self, z: S) -> S {
        let c = S::from_f64;
        match self {
            Activation::Tanh => z.tanh(),
            Activation::Relu => z.max(c(0.0)),
            Activation::LeakyRelu(s) => z.max(c(s) * z),
            Activation::Sigmoid => c(0.5) + c(0.5) * (c(0.5) * z).tanh(),
            Activation::Softplus => z.max(c(0.0)) + (c(1.0) + (-z.abs()).exp()).ln(),
            Activation::Identity => z,
        }
    }

    /// The activation of the expression `z`: the same operations as `apply`.
    pub fn expr(self, z: Expr) -> Expr {
        let c = Expr::num;
        match self {
            Activation::Tanh => Expr::call(Func::Tanh, z),
            Activation::Relu => Expr::max(z, c(0.0)),
            Activation::LeakyRelu(s) => Expr::max(z.clone(), Expr::mul(c(s), z)),
            Activation::Sigmoid => Expr::add(c(0.5), Expr::mul(c(0.5), Expr::call(Func::Tanh, Expr::mul(c(0.5), z)))),
            Activation::Softplus => Expr::add(
                Expr::max(z.clone(), c(0.0)),
                Expr::call(Func::Ln, Expr::add(c(1.0), Expr::call(Func::Exp, Expr::neg(Expr::call(Func::Abs, z))))),
            ),
            Activation::Identity => z,
        }
    }
}

/// In JSON: the name, or `{"leaky_relu": s}` for a leaky ReLU with slope s.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum Written {
    Name(String),
    Leaky { leaky_relu: f64 },
}

impl Serialize for Activation {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match *self {
            Activation::LeakyRelu(s) => Written::Leaky { leaky_relu: s },
            other => Written::Name(other.name().to_string()),
        }
        .serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Activation {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Activation, D::Error> {
        let written = Written::deserialize(deserializer).map_err(|_| {
            serde::de::Error::custom(format!(
                "an activation is a name ({}) or {{\"leaky_relu\": slope}}",
                Activation::names().join(", ")
            ))
        })?;
        let activation = match written {
            Written::Name(name) => Activation::named(&name).map_err(serde::de::Error::custom)?,
            Written::Leaky { leaky_relu } => Activation::LeakyRelu(leaky_relu),
        };
        activation.validate().map_err(serde::de::Error::custom)?;
        Ok(activation)
    }
}
