//! What is claimed, and the conditions that prove it. The same builders serve the search and
//! the checker: `zubov check` rebuilds every condition from the claim and the problem and
//! refuses a certificate whose stated conditions differ.

use super::{Atom, ConditionSpec};
use crate::problem::Problem;
use serde::{Deserialize, Serialize};

/// The problem as a certificate carries it: names, boxes and expression texts (constants
/// and closed loops substituted), everything needed to rebuild the conditions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProblemView {
    pub name: String,
    pub states: Vec<String>,
    pub disturbances: Vec<String>,
    pub w_box: Vec<[f64; 2]>,
    pub map: Vec<String>,
    pub safe: Vec<String>,
    pub verify: Vec<[f64; 2]>,
}

impl ProblemView {
    pub fn of(problem: &Problem) -> ProblemView {
        let names: Vec<String> = problem.states.iter().chain(&problem.disturbances).cloned().collect();
        let name = |v: usize| names[v].clone();
        ProblemView {
            name: problem.name.clone(),
            states: problem.states.clone(),
            disturbances: problem.disturbances.clone(),
            w_box: problem.w_box.clone(),
            map: problem.map.iter().map(|e| e.to_text(&name)).collect(),
            safe: problem.safe.iter().map(|e| e.to_text(&name)).collect(),
            verify: problem.verify.clone(),
        }
    }

    /// The problem in words, one line per part: what a certificate is about (`zubov check`
    /// prints it, so that two certificates of different problems never read the same).
    pub fn describe(&self) -> Vec<String> {
        let interval = |[lo, hi]: &[f64; 2]| format!("[{lo}, {hi}]");
        let boxed = |names: &[String], b: &[[f64; 2]]| -> String {
            let parts: Vec<String> = names.iter().zip(b).map(|(v, b)| format!("{v} in {}", interval(b))).collect();
            parts.join(", ")
        };
        let mut lines = vec![format!("problem `{}`: states {}", self.name, self.states.join(", "))];
        lines.push(match self.disturbances.is_empty() {
            true => "W: no disturbance".to_string(),
            false => format!("W: {}", boxed(&self.disturbances, &self.w_box)),
        });
        lines.extend(self.states.iter().zip(&self.map).map(|(x, f)| format!("{x}+ = {f}")));
        lines.push(match self.safe.is_empty() {
            true => "X: all of R^n (no safe set)".to_string(),
            false => format!("X: {}", self.safe.iter().map(|g| format!("{g} < 1")).collect::<Vec<_>>().join(", ")),
        });
        lines.push(format!("X_v: {}", boxed(&self.states, &self.verify)));
        lines
    }

    /// The parts in which `other` states a different problem (the name aside), as phrases;
    /// empty where the two are the same problem.
    pub fn differences(&self, other: &ProblemView) -> Vec<String> {
        let mut parts = Vec::new();
        let mut differ = |same: bool, what: String| {
            if !same {
                parts.push(what);
            }
        };
        differ(self.states == other.states, "the states".into());
        differ(self.disturbances == other.disturbances, "the disturbances".into());
        differ(self.w_box == other.w_box, "W".into());
        differ(self.map.len() == other.map.len(), "the number of map components".into());
        for (i, (a, b)) in self.map.iter().zip(&other.map).enumerate() {
            differ(a == b, format!("map component {}", i + 1));
        }
        differ(self.safe == other.safe, "the safe set".into());
        differ(self.verify == other.verify, "X_v".into());
        parts
    }

    /// The map as expressions over [x, w].
    pub fn map_exprs(&self) -> Result<Vec<crate::problem::expr::Expr>, String> {
        let names = self.variables();
        let resolve = |name: &str| names.iter().position(|v| v == name).map(crate::problem::expr::Expr::Var);
        self.map
            .iter()
            .map(|f| crate::problem::expr::parse(f, &resolve).map_err(|e| format!("map `{f}`: {e}")))
            .collect()
    }

    fn variables(&self) -> Vec<String> {
        self.states.iter().chain(&self.disturbances).cloned().collect()
    }

    /// X_v × W, the states' axes first.
    pub fn domain(&self) -> Vec<[f64; 2]> {
        self.verify.iter().chain(&self.w_box).copied().collect()
    }

    /// `V(x1, …, xn)` (or `nu(…)`).
    pub fn at_x(&self, function: Function) -> String {
        format!("{}({})", function.name(), self.states.join(", "))
    }

    /// `V(f1(x, w), …, fn(x, w))` (or `nu(…)`).
    pub fn at_f(&self, function: Function) -> String {
        let args: Vec<String> = self.map.iter().map(|f| format!("({f})")).collect();
        format!("{}({})", function.name(), args.join(", "))
    }

    pub fn v_at_x(&self) -> String {
        self.at_x(Function::V)
    }

    pub fn v_at_f(&self) -> String {
        self.at_f(Function::V)
    }
}

/// Which function a claim is about.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Function {
    /// The network.
    #[default]
    V,
    /// The initial Lyapunov function.
    #[serde(rename = "nu")]
    Nu,
}

impl Function {
    pub fn name(self) -> &'static str {
        match self {
            Function::V => "V",
            Function::Nu => "nu",
        }
    }
}

/// A claim about the network `V` of a problem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Claim {
    /// The paper's (dW) and (dVP) shape: for x ∈ X_v, w ∈ W with lo ≤ F(x) ≤ hi (F = V or ν):
    /// F(f(x, w)) − F(x) ≤ −ε (< 0 when ε = 0), g_i(x) < 1, and f(x, w) in the open box X_v.
    Decrease {
        #[serde(default)]
        function: Function,
        lo: f64,
        hi: f64,
        epsilon: f64,
    },
    /// For x ∈ X_v, w ∈ W with V(x) ≤ level: `into` < bound (≤ when not strict); `into` may
    /// name the states and the disturbances.
    Inclusion { level: f64, into: String, bound: f64, strict: bool },
    /// The paper's Appendix theorem: E_c1 = {xᵀPx ≤ c1} (P in the subject's `nu`) is a safe
    /// robust ROA within the box B = [−r_b, r_b] ⊂ X ∩ X_v. The condition proves B ⊂ X; the
    /// checker recomputes the theorem's c1 from P, r_b and the map.
    InitialEllipsoid { r_b: Vec<f64>, c1: f64 },
    /// E_c1 = {ν ≤ c1} for the user's ν: an assumption, never a proved fact.
    InitialGiven { c1: f64 },
    /// The paper's (c2w2_inclusion): for x ∈ X_v, w ∈ W with V(x) ≤ ω1: ν(x) ≤ c2 and
    /// V(f(x, w)) ≤ ω2.
    LevelInclusion { omega1: f64, c2: f64, omega2: f64 },
    /// (dW) outside E_c2, in place of the paper's (c2w2_inclusion) and (dW): for x ∈ X_v,
    /// w ∈ W with V(x) ≤ hi and ν(x) ≥ c2: V(f(x, w)) − V(x) ≤ −ε or ν(f(x, w)) < c2 (a step
    /// into E_c2), g_i(x) < 1 and f(x, w) in the open box X_v. With E_c2 a safe robust ROA,
    /// {V ≤ hi} ∪ E_c2 is one (`check_chain`). With a `cap`, only where ν(x) ≤ cap too, and
    /// ν(f(x, w)) ≤ cap is a conclusion: {V ≤ hi, ν ≤ cap} ∪ E_c2 is then the ROA, and the
    /// search need not bound V where ν > cap (most of X_v, where V is far above hi).
    DecreaseOutside {
        c2: f64,
        hi: f64,
        epsilon: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        cap: Option<f64>,
    },
}

impl Claim {
    pub fn describe(&self) -> String {
        match self {
            Claim::Decrease { function, lo, hi, epsilon } => {
                let rhs = if *epsilon == 0.0 { "< 0".to_string() } else { format!("<= -{epsilon}") };
                let f = function.name();
                format!("{lo} <= {f}(x) <= {hi}  =>  {f}(f(x,w)) - {f}(x) {rhs}, g(x) < 1, f(x,w) in X_v")
            }
            Claim::Inclusion { level, into, bound, strict } => {
                format!("V(x) <= {level}  =>  {into} {} {bound}", if *strict { "<" } else { "<=" })
            }
            Claim::InitialEllipsoid { c1, .. } => {
                format!("E_c1 = {{x : nu(x) <= {c1}}} is a safe robust ROA (paper's Appendix theorem)")
            }
            Claim::InitialGiven { c1 } => format!("E_c1 = {{x : nu(x) <= {c1}}} is a safe robust ROA (assumed)"),
            Claim::LevelInclusion { omega1, c2, omega2 } => {
                format!("V(x) <= {omega1}  =>  nu(x) <= {c2}, V(f(x,w)) <= {omega2}")
            }
            Claim::DecreaseOutside { c2, hi, epsilon, cap } => {
                let step = format!("V(f(x,w)) - V(x) <= -{epsilon} or nu(f(x,w)) < {c2}");
                match cap {
                    None => format!("V(x) <= {hi}, nu(x) >= {c2}  =>  {step}, g(x) < 1, f(x,w) in X_v"),
                    Some(cap) => format!(
                        "V(x) <= {hi}, {c2} <= nu(x) <= {cap}  =>  {step}, nu(f(x,w)) <= {cap}, g(x) < 1, f(x,w) in X_v"
                    ),
                }
            }
        }
    }

    /// The conditions whose proof establishes the claim.
    pub fn conditions(&self, view: &ProblemView) -> Vec<ConditionSpec> {
        match self {
            Claim::Decrease { function, lo, hi, epsilon } => vec![decrease(view, *function, *lo, *hi, *epsilon)],
            Claim::Inclusion { level, into, bound, strict } => vec![ConditionSpec {
                name: "inclusion".into(),
                variables: view.variables(),
                domain: view.domain(),
                premise: vec![Atom::at_most(view.v_at_x(), *level, false)],
                conclusion: vec![Atom::at_most(into.clone(), *bound, *strict)],
            }],
            Claim::InitialEllipsoid { r_b, .. } => vec![ConditionSpec {
                name: "box_in_safe_set".into(),
                variables: view.states.clone(),
                domain: r_b.iter().map(|r| [-r, *r]).collect(),
                premise: vec![],
                conclusion: view.safe.iter().map(|g| Atom::at_most(g.clone(), 1.0, true)).collect(),
            }],
            Claim::InitialGiven { .. } => vec![],
            Claim::LevelInclusion { omega1, c2, omega2 } => vec![ConditionSpec {
                name: "level_inclusion".into(),
                variables: view.variables(),
                domain: view.domain(),
                premise: vec![Atom::at_most(view.v_at_x(), *omega1, false)],
                conclusion: vec![
                    Atom::at_most(view.at_x(Function::Nu), *c2, false),
                    Atom::at_most(view.v_at_f(), *omega2, false),
                ],
            }],
            Claim::DecreaseOutside { c2, hi, epsilon, cap } => {
                vec![decrease_outside(view, *c2, *cap, *hi, *epsilon)]
            }
        }
    }
}

/// The premise atom `lo ≤ F(x) ≤ hi` (either end may be open: None, or an infinite `hi`).
fn level_atom(view: &ProblemView, function: Function, lo: Option<f64>, hi: f64) -> Atom {
    Atom { expr: view.at_x(function), lo, hi: hi.is_finite().then_some(hi), strict: false, or: None }
}

/// The decrease band `lo ≤ F ≤ hi` (hi may be +∞ for sampling the whole band).
pub fn decrease(view: &ProblemView, function: Function, lo: f64, hi: f64, epsilon: f64) -> ConditionSpec {
    decrease_where(view, function, vec![level_atom(view, function, Some(lo), hi)], epsilon)
}

/// The decrease of V where `V ≤ hi` outside the open ellipsoid `ν < c2`, or a step into it;
/// with a `cap`, only where ν ≤ cap, and every step stays there (`Claim::DecreaseOutside`;
/// hi may be +∞ for sampling).
pub fn decrease_outside(view: &ProblemView, c2: f64, cap: Option<f64>, hi: f64, epsilon: f64) -> ConditionSpec {
    let nu_band = level_atom(view, Function::Nu, Some(c2), cap.unwrap_or(f64::INFINITY));
    let premise = vec![level_atom(view, Function::V, None, hi), nu_band];
    let mut spec = decrease_where(view, Function::V, premise, epsilon);
    let into_e_c2 = Atom::at_most(view.at_f(Function::Nu), c2, true);
    spec.conclusion[0] = spec.conclusion[0].clone().or(into_e_c2);
    spec.conclusion.extend(cap.map(|cap| Atom::at_most(view.at_f(Function::Nu), cap, false)));
    ConditionSpec { name: "decrease_outside".into(), ..spec }
}

/// F(f(x, w)) − F(x) ≤ −ε (< 0 when ε = 0), g_i(x) < 1 and f(x, w) in the open box X_v, where
/// `premise` holds; the premise's first atom is F(x)'s level.
fn decrease_where(view: &ProblemView, function: Function, premise: Vec<Atom>, epsilon: f64) -> ConditionSpec {
    let bound = if epsilon == 0.0 { 0.0 } else { -epsilon };
    let difference = match function {
        Function::V => format!("{} - {}", view.at_f(function), view.at_x(function)),
        // ν(f) − ν(x) as one function, which a quadratic ν evaluates without cancellation.
        Function::Nu => {
            let args: Vec<String> = view.map.iter().map(|f| format!("({f})")).collect();
            format!("nu_change({}, {})", view.states.join(", "), args.join(", "))
        }
    };
    let mut conclusion = vec![Atom::at_most(difference, bound, epsilon == 0.0)];
    conclusion.extend(view.safe.iter().map(|g| Atom::at_most(g.clone(), 1.0, true)));
    conclusion.extend(view.map.iter().zip(&view.verify).map(|(f, [lo, hi])| Atom::between(f.clone(), *lo, *hi, true)));
    ConditionSpec { name: "decrease".into(), variables: view.variables(), domain: view.domain(), premise, conclusion }
}
