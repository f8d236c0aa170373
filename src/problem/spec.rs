//! The problem file as written (TOML, docs/problem-file.md), with source spans kept for
//! error messages.
//! Unknown keys are rejected by serde; everything semantic is checked in `load`.

use serde::de::{Deserializer, MapAccess, Visitor};
use serde::Deserialize;
use std::fmt;
use toml::Spanned;

/// A number, or a string holding a constant expression (`"pi/4"`).
pub type Bound = Spanned<toml::Value>;
/// `[[lo, hi], …]`, one pair per state.
pub type BoxSpec = Spanned<Vec<Spanned<Vec<Bound>>>>;
pub type Text = Spanned<String>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileSpec {
    pub name: Spanned<String>,
    #[serde(default)]
    pub description: String,
    pub system: Spanned<SystemSpec>,
    pub control: Option<Spanned<ControlSpec>>,
    pub safe: Option<Spanned<SafeSpec>>,
    pub domain: Spanned<DomainSpec>,
    pub initial: Option<Spanned<InitialSpec>>,
    pub value: Option<Spanned<ValueSpec>>,
    pub train: Option<Spanned<TrainSpec>>,
    pub doa: Option<Spanned<DoaSpec>>,
    pub levels: Option<Spanned<LevelsSpec>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemSpec {
    pub state: Spanned<Vec<Text>>,
    pub disturbance: Option<OrderedMap<Spanned<Vec<Bound>>>>,
    pub constants: Option<OrderedMap<Bound>>,
    pub input: Option<Vec<Text>>,
    pub map: Spanned<Vec<Text>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSpec {
    pub gain: Option<Spanned<Vec<Vec<f64>>>>,
    pub lqr: Option<Spanned<LqrSpec>>,
}

/// Weights of the LQR cost; each a vector (the diagonal) or a full matrix.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrSpec {
    pub q: Spanned<toml::Value>,
    pub r: Spanned<toml::Value>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafeSpec {
    pub g: Vec<Text>,
    pub gamma: Option<Text>,
    pub gamma0: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    pub learn: BoxSpec,
    pub verify: Option<BoxSpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// "quadratic" where omitted.
    pub method: Option<Text>,
    pub nu: Option<Text>,
    pub c1: Option<Spanned<f64>>,
    #[serde(rename = "box")]
    pub box_: Option<BoxSpec>,
    pub budget: Option<Spanned<f64>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ValueSpec {
    pub alpha: Option<Text>,
    pub scale_alpha: Option<Spanned<bool>>,
    pub horizon: Option<Spanned<i64>>,
    pub trajectories: Option<Spanned<i64>>,
    pub embedding: Option<Text>,
    pub signals: Option<Text>,
    pub seed: Option<Spanned<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainSpec {
    pub hidden: Option<Spanned<Vec<i64>>>,
    pub data_points: Option<Spanned<i64>>,
    pub collocation_points: Option<Spanned<i64>>,
    pub loss_weights: Option<Spanned<LossWeightsSpec>>,
    pub seed: Option<Spanned<i64>>,
    pub restarts: Option<Spanned<RestartsSpec>>,
    pub adam_epochs: Option<Spanned<i64>>,
    pub learning_rate: Option<Spanned<f64>>,
    pub lbfgs_iterations: Option<Spanned<i64>>,
    pub lbfgs_memory: Option<Spanned<i64>>,
    pub time_limit: Option<Spanned<f64>>,
    pub refine: Option<Spanned<RefineSpec>>,
}

/// `refine = { rounds = k, iterations = n, points = m }`, each optional.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefineSpec {
    pub rounds: Option<i64>,
    pub iterations: Option<i64>,
    pub points: Option<i64>,
}

/// `restarts = k` for both networks, or `restarts = { nominal = k, robust = k }`.
#[derive(Deserialize)]
#[serde(untagged, expecting = "a positive integer, or a table { nominal = k, robust = k }")]
pub enum RestartsSpec {
    Both(i64),
    PerMode(PerModeRestartsSpec),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerModeRestartsSpec {
    pub nominal: Option<i64>,
    pub robust: Option<i64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossWeightsSpec {
    pub data: f64,
    pub physics: f64,
    #[serde(default)]
    pub monotone: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LevelsSpec {
    pub condition_time: Option<Spanned<f64>>,
    pub budget: Option<Spanned<f64>>,
    pub max_boxes: Option<Spanned<i64>>,
    pub lemma: Option<Spanned<String>>,
    pub nu_weight: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoaSpec {
    pub points: Option<Spanned<i64>>,
    pub horizon: Option<Spanned<i64>>,
    pub ball: Option<Spanned<f64>>,
    pub signals: Option<Spanned<i64>>,
}

/// A TOML table whose key order matters (the order of disturbances and constants).
pub struct OrderedMap<V>(pub Vec<(Spanned<String>, V)>);

impl<'de, V: Deserialize<'de>> Deserialize<'de> for OrderedMap<V> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V2<V>(std::marker::PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for V2<V> {
            type Value = OrderedMap<V>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a table")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Self::Value, A::Error> {
                let mut entries = Vec::new();
                while let Some(k) = m.next_key::<Spanned<String>>()? {
                    entries.push((k, m.next_value()?));
                }
                Ok(OrderedMap(entries))
            }
        }
        d.deserialize_map(V2(std::marker::PhantomData))
    }
}
