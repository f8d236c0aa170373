//! The verifier: known truths are proved, known falsehoods refuted with real
//! counterexamples, nothing is proved that sampling refutes, certificates are re-checked and
//! tampering is caught, verdicts do not depend on the thread count, and the head-to-head
//! case of SafeROA's published network (`tests/peer/`).

use std::path::Path;
use zubov::nn::{Layer, Mlp};
use zubov::num::Interval;
use zubov::problem::Problem;
use zubov::sim::{halton_points, uniform_points};
use zubov::verify::certificate::{check, Certificate};
use zubov::verify::claims::{Claim, Function, ProblemView};
use zubov::verify::{
    search, verify_claim, Atom, Condition, ConditionSpec, Enclosure, Functions, Limits, Nu, Outcome, Subject, Verdict,
};

fn quick_limits() -> Limits {
    Limits { max_boxes: 300_000, time: std::time::Duration::from_secs(60), ..Limits::default() }
}

fn condition(premise: Vec<Atom>, conclusion: Vec<Atom>, variables: &[&str], domain: Vec<[f64; 2]>) -> Condition {
    let spec = ConditionSpec {
        name: "test".into(),
        variables: variables.iter().map(|s| s.to_string()).collect(),
        domain,
        premise,
        conclusion,
    };
    Condition::compile(spec, &Functions::default()).unwrap()
}

/// The atom values at a point by interval evaluation (sound).
fn enclosures_at(cond: &Condition, point: &[f64]) -> Vec<Interval> {
    let iv: Vec<Interval> = point.iter().map(|&x| Interval::point(x)).collect();
    cond.tape().eval_vec(&iv)
}

#[test]
fn a_true_property_is_proved_and_a_false_one_refuted_with_a_real_point() {
    // On the disc x1² + x2² ≤ 1/2, max(x1 + x2) = 1.
    let disc = || vec![Atom::at_most("x1^2 + x2^2", 0.5, false)];
    let dom = vec![[-1.0, 1.0], [-1.0, 1.0]];
    let truth = condition(disc(), vec![Atom::at_most("x1 + x2", 1.01, true)], &["x1", "x2"], dom.clone());
    assert!(matches!(search(&truth, Enclosure::Both, &quick_limits()), Outcome::Proved { .. }));
    let falsehood = condition(disc(), vec![Atom::at_most("x1 + x2", 0.99, true)], &["x1", "x2"], dom);
    let Outcome::Refuted { point, .. } = search(&falsehood, Enclosure::Both, &quick_limits()) else {
        panic!("should be refuted")
    };
    let e = enclosures_at(&falsehood, &point);
    assert!(e[0].hi <= 0.5, "premise holds at the counterexample: {e:?}");
    assert!(e[1].lo >= 0.99, "conclusion fails at the counterexample: {e:?}");
}

#[test]
fn a_strict_bound_that_fails_only_on_the_domain_boundary_is_refuted() {
    // x1² < 1 on the box [−1, 1]² fails only on the faces x1 = ±1, which box centres never
    // reach; within x1² + x2² ≤ 1.1 those faces hold points with |x2| ≤ 0.316.
    let cond = condition(
        vec![Atom::at_most("x1^2 + x2^2", 1.1, false)],
        vec![Atom::at_most("x1^2", 1.0, true)],
        &["x1", "x2"],
        vec![[-1.0, 1.0], [-1.0, 1.0]],
    );
    let Outcome::Refuted { point, .. } = search(&cond, Enclosure::default(), &quick_limits()) else {
        panic!("should be refuted on a face: {:?}", search(&cond, Enclosure::default(), &quick_limits()))
    };
    let e = enclosures_at(&cond, &point);
    assert!(e[0].hi <= 1.1 && e[1].lo >= 1.0, "{point:?}: {e:?}");
}

#[test]
fn a_search_that_builds_on_a_lower_levels_proof_agrees_with_one_from_scratch() {
    use zubov::verify::search::{decode_leaves, domain_box, search_from, Prior};
    use zubov::verify::Evaluator;
    // On 0.01 ≤ x1² + x2² ≤ hi: x1 + x2 < 1.2 holds for hi < 0.72 and fails above.
    let band = |hi: f64| {
        condition(
            vec![Atom::between("x1^2 + x2^2", 0.01, hi, false)],
            vec![Atom::at_most("x1 + x2", 1.2, true)],
            &["x1", "x2"],
            vec![[-1.0, 1.0], [-1.0, 1.0]],
        )
    };
    let low = band(0.3);
    let Outcome::Proved { tree, hints, shares, reopenable, .. } = search(&low, Enclosure::default(), &quick_limits())
    else {
        panic!("the low band holds")
    };
    assert!(!reopenable.is_empty());
    let prior = Prior { spec: &low.spec, tree: &tree, hints: &hints, shares: &shares, reopenable: &reopenable };
    for (hi, holds) in [(0.5, true), (0.7, true), (0.75, false), (0.9, false)] {
        let cond = band(hi);
        let warm = search_from(&cond, Enclosure::default(), &quick_limits(), Some(&prior));
        let cold = search(&cond, Enclosure::default(), &quick_limits());
        assert_eq!(warm.verdict(), cold.verdict(), "level {hi}");
        assert_eq!(warm.verdict(), if holds { Verdict::Proved } else { Verdict::Refuted }, "level {hi}");
        if let Outcome::Proved { tree: warm_tree, hints: warm_hints, shares: warm_shares, .. } = &warm {
            // Every leaf of the extended tree closes under the new condition, by the
            // enclosures its hint names on its part's atoms alone (reused leaves keep their
            // hints), and the reused part was not judged again.
            let mut ev = Evaluator::<2>::new(&cond, Enclosure::default());
            for leaf in decode_leaves(warm_tree, warm_hints, warm_shares, &domain_box(&cond)).unwrap() {
                assert!(ev.judge(&leaf.bx, false).closure().is_some());
                let hint = leaf.hint.expect("a search gives every leaf a hint");
                let mut part = Evaluator::<2>::of_part(&cond, Enclosure::default(), hint.by);
                assert!(part.close_by(&leaf.bx, hint.form).is_some(), "{hint:?} on {:?}", leaf.bx);
            }
            assert!(warm.stats().boxes < cold.stats().boxes, "{:?} vs {:?}", warm.stats(), cold.stats());
        }
    }
    // A prior whose condition the new one does not extend (a lower premise bound moved) is
    // not used: the search starts from the root.
    let moved = condition(
        vec![Atom::between("x1^2 + x2^2", 0.0, 0.5, false)],
        vec![Atom::at_most("x1 + x2", 1.2, true)],
        &["x1", "x2"],
        vec![[-1.0, 1.0], [-1.0, 1.0]],
    );
    let warm = search_from(&moved, Enclosure::default(), &quick_limits(), Some(&prior));
    let cold = search(&moved, Enclosure::default(), &quick_limits());
    assert_eq!(warm.stats().boxes, cold.stats().boxes);
}

#[test]
fn shares_name_ancestors_whose_bounds_close_the_leaf() {
    use zubov::verify::search::{decode, domain_box};
    use zubov::verify::{Evaluator, Form};
    // A decrease of a curved function: most leaves need the second-order form, and the
    // bounds over a few ancestors close many of them.
    let cond = condition(
        vec![Atom::between("x1^2 + x2^2", 0.01, 0.6, false)],
        vec![Atom::at_most("(0.9*x1 + 0.1*x2^2)^2 + (0.8*x2 - 0.1*x1*x2)^2 - x1^2 - x2^2", 0.0, true)],
        &["x1", "x2"],
        vec![[-1.0, 1.0], [-1.0, 1.0]],
    );
    let Outcome::Proved { tree, hints, shares, .. } = search(&cond, Enclosure::default(), &quick_limits()) else {
        panic!("the decrease holds")
    };
    let decoded = decode(&tree, &hints, &shares, &domain_box(&cond)).unwrap();
    let mut shared = 0;
    for leaf in &decoded.leaves {
        let hint = leaf.hint.expect("a search gives every leaf a hint");
        assert!(leaf.shared_with.is_empty() || hint.form == Form::SecondOrder, "only second-order leaves share");
        let mut part = Evaluator::<2>::of_part(&cond, Enclosure::default(), hint.by);
        let mut outer_before: Option<&Vec<Interval>> = None;
        for &node in &leaf.shared_with {
            let outer = decoded.boxes[node].as_ref().expect("a split node has a box");
            // Nearest first: each ancestor's box contains the previous one's and the leaf.
            assert!(leaf.bx.iter().zip(outer).all(|(b, o)| b.is_subset_of(*o)));
            if let Some(inner) = outer_before {
                assert!(inner.iter().zip(outer).all(|(b, o)| b.is_subset_of(*o)) && inner != outer);
            }
            outer_before = Some(outer);
            part.bound_over(outer, hint.form);
            assert!(part.close_within(&leaf.bx, hint.form).is_some(), "{node} does not close {:?}", leaf.bx);
            shared += 1;
        }
    }
    assert!(shared > decoded.leaves.len() / 2, "{shared} shares for {} leaves", decoded.leaves.len());
    assert!(decoded.leaves.iter().any(|l| l.shared_with.len() >= 2), "some leaves share several ancestors");
}

#[test]
fn a_robust_decrease_over_a_disturbance_is_proved() {
    // x+ = w x with w in [0.2, 0.6]: nu(f) - nu = (w^2 - 1) x^2 <= -0.64 x^2 <= -0.0064 on x^2 >= 0.01.
    let cond = condition(
        vec![Atom::between("x^2", 0.01, 1.0, false)],
        vec![Atom::at_most("(w*x)^2 - x^2", -0.006, false)],
        &["x", "w"],
        vec![[-1.0, 1.0], [0.2, 0.6]],
    );
    assert!(matches!(search(&cond, Enclosure::Both, &quick_limits()), Outcome::Proved { .. }));
    let too_much = condition(
        vec![Atom::between("x^2", 0.01, 1.0, false)],
        vec![Atom::at_most("(w*x)^2 - x^2", -0.007, false)],
        &["x", "w"],
        vec![[-1.0, 1.0], [0.2, 0.6]],
    );
    let Outcome::Refuted { point, .. } = search(&too_much, Enclosure::Both, &quick_limits()) else { panic!() };
    let e = enclosures_at(&too_much, &point);
    assert!(e[1].lo > -0.007);
}

#[test]
fn a_conclusion_holds_where_its_alternative_does() {
    // On [−1, 1]: x ≤ 0.2 or x ≥ 0.1 holds everywhere; x ≤ 0.2 alone fails above 0.2, and
    // x ≤ 0.2 or x ≥ 0.5 fails on (0.2, 0.5).
    let either =
        |alternative: f64| vec![Atom::at_most("x", 0.2, false).or(Atom::between("x", alternative, 2.0, false))];
    let dom = vec![[-1.0, 1.0]];
    let truth = condition(vec![], either(0.1), &["x"], dom.clone());
    assert!(matches!(search(&truth, Enclosure::default(), &quick_limits()), Outcome::Proved { .. }));
    let alone = condition(vec![], vec![Atom::at_most("x", 0.2, false)], &["x"], dom.clone());
    assert!(matches!(search(&alone, Enclosure::default(), &quick_limits()), Outcome::Refuted { .. }));
    let gap = condition(vec![], either(0.5), &["x"], dom);
    let Outcome::Refuted { point, .. } = search(&gap, Enclosure::default(), &quick_limits()) else {
        panic!("should be refuted in the gap")
    };
    assert!(point[0] > 0.2 && point[0] < 0.5, "{point:?}");
    assert!(violated_at(&gap, &enclosures_at(&gap, &point)));
}

#[test]
fn an_alternative_may_not_stand_in_a_premise_or_have_its_own() {
    let spec = |premise: Vec<Atom>, conclusion: Vec<Atom>| ConditionSpec {
        name: "test".into(),
        variables: vec!["x".into()],
        domain: vec![[-1.0, 1.0]],
        premise,
        conclusion,
    };
    let a = || Atom::at_most("x", 0.2, false);
    let in_premise = spec(vec![a().or(a())], vec![a()]);
    assert!(Condition::compile(in_premise, &Functions::default()).unwrap_err().contains("alternative"));
    let nested = spec(vec![], vec![a().or(a().or(a()))]);
    assert!(Condition::compile(nested, &Functions::default()).unwrap_err().contains("one of its own"));
}

fn random_network(seed: u64, inputs: usize, width: usize) -> Mlp {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut layer = |fan_in: usize, fan_out: usize| {
        let weight = (0..fan_out).map(|_| (0..fan_in).map(|_| rng.gen_range(-1.5..1.5)).collect()).collect();
        Layer::new(weight, (0..fan_out).map(|_| rng.gen_range(-0.5..0.5)).collect())
    };
    Mlp {
        activation: zubov::nn::Activation::Tanh,
        layers: vec![layer(inputs, width), layer(width, width), layer(width, 1)],
    }
}

fn example(name: &str) -> Problem {
    let path = format!("{}/examples/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Problem::from_file(Path::new(&path)).unwrap()
}

/// Levels at fractions `a` and `b` of `f`'s range over the domain's Halton points.
fn levels(domain: &[[f64; 2]], f: impl Fn(&[f64]) -> f64, a: f64, b: f64) -> (f64, f64) {
    let values: Vec<f64> = halton_points(domain, 2000).iter().map(|p| f(p)).collect();
    let (min, max) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
    (min + a * (max - min), min + b * (max - min))
}

/// The example's initial Lyapunov function: the file's ν where it gives one (the
/// polynomial example, whose linearisation is the identity: no LMI solution), else
/// ν = xᵀPx with P from the LMI.
fn example_nu(problem: &Problem) -> Nu {
    use zubov::lyapunov::{ellipsoid::MapData, lmi};
    if let zubov::problem::Initial::Given { nu, .. } = &problem.initial {
        return Nu::Given { expr: nu.to_text(&|v| problem.states[v].clone()) };
    }
    let data = MapData { map: &problem.map, n: problem.n(), w_box: &problem.w_box };
    Nu::quadratic(&lmi::solve(&data.linearisation().unwrap().vertices).unwrap().p)
}

#[test]
fn nothing_is_proved_that_dense_sampling_refutes() {
    let (mut proved, mut refuted) = (0, 0);
    for (k, name) in ["two_machine", "polynomial", "rational"].iter().enumerate() {
        let problem = example(name);
        let view = ProblemView::of(&problem);
        let nu = example_nu(&problem);
        let nu_tape = zubov::problem::expr::Tape::compile(&[nu.expr(&view.states).unwrap()], view.states.len());
        for trial in 0..4u64 {
            let net = random_network(100 * k as u64 + trial, 2, 6);
            let subject = Subject { network: Some(net.clone()), nu: Some(nu.clone()), nu_weight: None };
            let nu_at = |p: &[f64]| nu_tape.eval_one::<f64>(p);
            // Levels around each function's range on the domain, so outcomes vary.
            let (lo, hi) = levels(&view.verify, |p| net.forward(p), 0.3, 0.4 + 0.15 * trial as f64);
            let (nu_lo, nu_hi) = levels(&view.verify, nu_at, 0.002, 0.01 + 0.03 * trial as f64);
            let claims = [
                Claim::Decrease { function: Function::V, lo, hi, epsilon: 0.0 },
                Claim::Inclusion { level: lo, into: view.v_at_f(), bound: hi, strict: true },
                Claim::Decrease { function: Function::Nu, lo: nu_lo, hi: nu_hi, epsilon: 0.0 },
                Claim::DecreaseOutside { c2: nu_hi, hi, epsilon: 0.0, cap: None },
                Claim::DecreaseOutside { c2: nu_lo, hi, epsilon: 0.0, cap: Some(nu_hi) },
            ];
            let (p, r) = judged_against_sampling(&view, &subject, &claims, trial, name);
            (proved, refuted) = (proved + p, refuted + r);
        }
    }
    assert!(proved >= 6 && refuted >= 6, "a mix of verdicts: {proved} proved, {refuted} refuted");
}

/// The same for networks of the other activations, whose kinks (ReLU) and compositions
/// (sigmoid, softplus) the verifier encloses through max, abs, exp and ln.
#[test]
fn nothing_is_proved_for_any_activation_that_dense_sampling_refutes() {
    use zubov::nn::Activation;
    let activations = [Activation::Relu, Activation::LeakyRelu(0.1), Activation::Sigmoid, Activation::Softplus];
    let (mut proved, mut refuted) = (0, 0);
    for (k, name) in ["two_machine", "polynomial"].iter().enumerate() {
        let view = ProblemView::of(&example(name));
        for (trial, &activation) in activations.iter().enumerate() {
            let net = Mlp { activation, ..random_network(500 + 10 * k as u64 + trial as u64, 2, 6) };
            let subject = Subject { network: Some(net.clone()), nu: None, nu_weight: None };
            let (lo, hi) = levels(&view.verify, |p| net.forward(p), 0.3, 0.4 + 0.1 * trial as f64);
            let claims = [
                Claim::Decrease { function: Function::V, lo, hi, epsilon: 0.0 },
                Claim::Inclusion { level: lo, into: view.v_at_f(), bound: hi, strict: true },
            ];
            let (p, r) = judged_against_sampling(&view, &subject, &claims, trial as u64, activation.name());
            (proved, refuted) = (proved + p, refuted + r);
        }
    }
    assert!(proved >= 2 && refuted >= 2, "a mix of verdicts: {proved} proved, {refuted} refuted");
}

/// Each claim verified under two enclosures: every proof survives dense sampling and every
/// counterexample is real. How many conditions were proved and refuted.
fn judged_against_sampling(
    view: &ProblemView,
    subject: &Subject,
    claims: &[Claim],
    trial: u64,
    what: &str,
) -> (usize, usize) {
    let (mut proved, mut refuted) = (0, 0);
    for claim in claims {
        for mode in [Enclosure::Both, Enclosure::SecondOrder] {
            let v = verify_claim(view, subject, claim, mode, &quick_limits()).unwrap();
            let (cond, outcome) = v.outcomes.last().unwrap();
            match outcome {
                Outcome::Proved { .. } => {
                    proved += 1;
                    assert_not_refuted_by_sampling(cond, trial, &format!("{what}: {claim:?} {mode:?}"));
                }
                Outcome::Refuted { point, .. } => {
                    refuted += 1;
                    assert!(violated_at(cond, &enclosures_at(cond, point)), "{what}: {claim:?} at {point:?}");
                }
                Outcome::Unknown { .. } => {}
            }
        }
    }
    (proved, refuted)
}

/// No point of 120 000 (Halton and uniform) satisfies the premise and violates a conclusion.
fn assert_not_refuted_by_sampling(cond: &Condition, seed: u64, what: &str) {
    let mut pts = halton_points(&cond.spec.domain, 60_000);
    pts.extend(uniform_points(&cond.spec.domain, 60_000, seed));
    for p in &pts {
        assert!(!violated_at(cond, &enclosures_at(cond, p)), "{what}: proved but refuted at {p:?}");
    }
}

/// Whether the atoms' enclosures `e` at a point show the premise holding and some
/// conclusion failing, on its own atom and on its alternative's.
fn violated_at(cond: &Condition, e: &[Interval]) -> bool {
    let (atoms, np) = (cond.atoms(), cond.n_premise());
    (0..np).all(|j| within(&atoms[j], e[j])) && cond.some_conclusion_fails(|i| outside(&atoms[np + i], e[np + i]))
}

fn within(a: &Atom, e: Interval) -> bool {
    a.lo.is_none_or(|lo| lo <= e.lo) && a.hi.is_none_or(|hi| e.hi <= hi)
}

/// The atom certainly fails on the whole enclosure.
fn outside(a: &Atom, e: Interval) -> bool {
    let (below, above) = if a.strict {
        (a.lo.is_some_and(|lo| e.hi <= lo), a.hi.is_some_and(|hi| e.lo >= hi))
    } else {
        (a.lo.is_some_and(|lo| e.hi < lo), a.hi.is_some_and(|hi| e.lo > hi))
    };
    below || above
}

/// V = x1, one linear layer: the network of the soundness review's counterexamples.
fn identity_network() -> Mlp {
    Mlp { activation: zubov::nn::Activation::Tanh, layers: vec![Layer::new(vec![vec![1.0, 0.0]], vec![0.0])] }
}

/// A problem on [−1, 1]² with this map and no disturbance.
fn unit_box_problem(map: [&str; 2]) -> ProblemView {
    let text = format!(
        "name = \"adversarial\"\n[system]\nstate = [\"x1\", \"x2\"]\nmap = [\"{}\", \"{}\"]\n\
         [domain]\nlearn = [[-1, 1], [-1, 1]]\n",
        map[0], map[1]
    );
    ProblemView::of(&Problem::from_str(&text, "adversarial.toml").unwrap())
}

/// A point where the condition's premise holds and a conclusion fails: by f64 (NaN, an
/// undefined value, fails every bound), unless interval arithmetic at the point shows that
/// conclusion to hold there (so f64 rounding near a bound raises no false alarm).
fn fails_at(cond: &Condition, point: &[f64]) -> bool {
    let (atoms, np) = (cond.atoms(), cond.n_premise());
    let values = cond.values_at(point);
    let enclosures = enclosures_at(cond, point);
    let premise = (0..np).all(|j| cond.atom_holds(j, values[j]));
    premise
        && cond.some_conclusion_fails(|i| {
            !cond.atom_holds(np + i, values[np + i]) && !within(&atoms[np + i], enclosures[np + i])
        })
}

/// The soundness review's shapes: jumps that a slope of 0 collapsed, a power whose
/// curvature wrapped in 32 bits, values undefined at a point (ln 0, 0^(−1/2)) and the
/// simplifications that dropped them (0·ln x). No false claim among them is proved (each
/// fails at its witness point), every claim that is proved fails at none of 200 000 points
/// (Halton, uniform, and a fine grid around the jumps), and true claims of the same shapes
/// are still proved.
#[test]
fn adversarial_claims_are_proved_only_where_true() {
    let linear = unit_box_problem(["0.5*x1", "0.5*x2"]);
    let jump_in_map = unit_box_problem(["0.5*x1 + 0.6*step(x1 - 0.3) - 0.6*step(x1 - 0.300000001)", "0.5*x2"]);
    let inclusion = |into: &str, bound: f64| Claim::Inclusion { level: 100.0, into: into.into(), bound, strict: true };
    // (problem, claim, a point where it fails if false)
    let cases: Vec<(&ProblemView, Claim, Option<[f64; 2]>)> = vec![
        (&linear, inclusion("step(x1 - 0.3) - step(x1 - 0.300000001)", 0.5), Some([0.3000000005, 0.0])),
        (&linear, inclusion("sign(x1 - 0.3)*sign(0.300000001 - x1)", 0.5), Some([0.3000000005, 0.0])),
        (&linear, inclusion("x1^50000", 0.99), Some([1.0, 0.0])),
        (&linear, inclusion("x1^46342 + x2^46343", 0.99), Some([1.0, 0.0])),
        (&linear, inclusion("log(x1 + 1)", 100.0), Some([-1.0, 0.0])),
        (&linear, inclusion("0*log(x1)", 1.0), Some([-0.5, 0.0])),
        (&linear, inclusion("-abs(x1)^(-0.5)", 1.0), Some([0.0, 0.0])),
        (&linear, inclusion("log(x1)^0", 2.0), Some([-0.5, 0.0])),
        (
            &jump_in_map,
            Claim::Decrease { function: Function::V, lo: 0.2, hi: 0.9, epsilon: 0.0 },
            Some([0.3000000005, 0.0]),
        ),
        // True ones of the same shapes.
        (&linear, inclusion("step(x1 - 2) + sign(x2 + 3)", 1.5), None),
        (&linear, inclusion("x1^50000 + x2^46342", 2.5), None),
        (&linear, inclusion("0*sin(x1) + log(x1 + 3)", 1.5), None),
        (&jump_in_map, Claim::Decrease { function: Function::V, lo: 0.4, hi: 0.9, epsilon: 0.0 }, None),
    ];
    let subject = Subject::network(&identity_network());
    for (view, claim, witness) in cases {
        let v = verify_claim(view, &subject, &claim, Enclosure::SecondOrder, &quick_limits()).unwrap();
        let (cond, outcome) = v.outcomes.last().unwrap();
        let what = format!("{claim:?}: {}", outcome.verdict());
        match witness {
            Some(p) => {
                assert!(fails_at(cond, &p), "{what}: the witness {p:?} does not refute it");
                assert!(!matches!(outcome, Outcome::Proved { .. }), "{what}: a false claim proved");
            }
            None => assert!(matches!(outcome, Outcome::Proved { .. }), "{what}: a true claim not proved"),
        }
        if let Outcome::Proved { .. } = outcome {
            let mut points = halton_points(&cond.spec.domain, 100_000);
            points.extend(uniform_points(&cond.spec.domain, 99_000, 7));
            points.extend((0..1000).map(|k| vec![0.3 + 1e-12 * k as f64, 0.0]));
            assert!(!points.iter().any(|p| fails_at(cond, p)), "{what}: proved but refuted by sampling");
        }
    }
}

fn peer() -> (ProblemView, Mlp) {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/peer");
    let problem = Problem::from_file_for_conditions(&Path::new(dir).join("problem.toml")).unwrap();
    assert!(problem.equilibrium_warning.is_some(), "the peer's float32 map moves the origin by ~3e-9");
    let net = Mlp::from_file(&Path::new(dir).join("network.json")).unwrap();
    (ProblemView::of(&problem), net)
}

const PEER_C1: f64 = 0.126953125;

fn peer_inclusion() -> Claim {
    Claim::Inclusion {
        level: PEER_C1,
        into: "21.9377*x1^2 + 21.6816*x1*x2 + 33.6321*x2^2".into(),
        bound: 0.8591392713297208,
        strict: true,
    }
}

#[test]
fn peer_head_to_head_verdicts() {
    let (view, net) = peer();
    let limits = Limits::default();
    let inclusion =
        verify_claim(&view, &Subject::network(&net), &peer_inclusion(), Enclosure::default(), &limits).unwrap();
    assert_eq!(inclusion.verdict(), Verdict::Proved);
    check(inclusion.certificate.as_ref().unwrap()).unwrap();

    let published = Claim::Decrease { function: Function::V, lo: PEER_C1, hi: 0.478515625, epsilon: 0.0 };
    let v = verify_claim(&view, &Subject::network(&net), &published, Enclosure::default(), &limits).unwrap();
    let (cond, Outcome::Refuted { point, .. }) = v.outcomes.last().unwrap() else {
        panic!("published c2 must be refuted")
    };
    let e = enclosures_at(cond, point);
    assert!(e[0].lo >= PEER_C1 && e[0].hi <= 0.478515625, "V(x) in the band: {:?}", e[0]);
    assert!(e[1].lo > 0.0, "V(f(x)) - V(x) > 0 at the counterexample: {:?}", e[1]);

    let smaller = Claim::Decrease { function: Function::V, lo: PEER_C1, hi: 0.4765625, epsilon: 0.0 };
    let v = verify_claim(&view, &Subject::network(&net), &smaller, Enclosure::default(), &limits).unwrap();
    assert_eq!(v.verdict(), Verdict::Proved);
    let cert = v.certificate.unwrap();
    let report = check(&cert).unwrap();
    assert!(report.leaves > 100);
}

/// The peer's decrease band from its c1, strict (ε = 0).
fn peer_band<'a>(view: &'a ProblemView, subject: &'a Subject) -> zubov::verify::Band<'a> {
    zubov::verify::Band {
        view,
        subject,
        function: Function::V,
        lo: PEER_C1,
        outside: None,
        epsilon: 0.0,
        tolerance: 1e-3,
        cap: f64::INFINITY,
    }
}

#[test]
fn peer_largest_band_lies_between_the_two_published_levels() {
    let (view, net) = peer();
    let subject = Subject::network(&net);
    let band = peer_band(&view, &subject);
    let band =
        zubov::verify::largest_decrease(&band, Enclosure::default(), &Limits::default(), &mut |_, _, _| {}).unwrap();
    let best = band.best.unwrap();
    assert!((0.4765625..0.478515625).contains(&best), "{best}");
    check(band.proved.unwrap().certificate.as_ref().unwrap()).unwrap();
}

/// The sampled counterexamples the refinement trains on (`verify::band_violations`): at most
/// `keep`, lowest level first, none below a level the verifier proved (the peer's band holds
/// up to 0.4765625), each a real violation of the band; the level search's sampled candidate
/// on the same points searches below the lowest one for lower violations and finds some, none
/// below the proved level.
#[test]
fn band_violations_are_real_sorted_and_above_every_proved_level() {
    let (view, net) = peer();
    let subject = Subject::network(&net);
    let band = peer_band(&view, &subject);
    let points = halton_points(&view.domain(), 200_000);
    let found = zubov::verify::band_violations(&band, &points, 40).unwrap();
    assert!(!found.is_empty() && found.len() <= 40, "{}", found.len());
    assert!(found.windows(2).all(|p| p[0].0 <= p[1].0), "sorted by level");
    let top = zubov::verify::decrease_candidate(&band, 200_000).unwrap();
    assert!(top.violated);
    assert!((0.4765625..found[0].0).contains(&top.level), "{} from {}", top.level, found[0].0);
    let map = view.map_exprs().unwrap();
    for (level, x) in &found {
        assert!(*level >= 0.4765625, "below the proved band: {level} at {x:?}");
        assert!((net.forward(x) - level).abs() < 1e-12, "the level is V(x) at {x:?}");
        let image: Vec<f64> = map.iter().map(|f| f.eval::<f64>(x)).collect();
        assert!(net.forward(&image) - level > 0.0, "V(f(x)) - V(x) <= 0 at {x:?}");
    }
}

fn inclusion_certificate() -> Certificate {
    let (view, net) = peer();
    verify_claim(&view, &Subject::network(&net), &peer_inclusion(), Enclosure::default(), &Limits::default())
        .unwrap()
        .certificate
        .unwrap()
}

#[test]
fn tampered_certificates_are_rejected() {
    let cert = inclusion_certificate();
    check(&cert).unwrap();

    // A weight: the output layer scaled up makes the sublevel set larger than proved.
    let mut c = cert.clone();
    let net = c.subject.network.as_mut().unwrap();
    let last = net.layers.last_mut().unwrap();
    last.bias[0] -= 0.5;
    assert!(check(&c).is_err(), "a changed bias must not re-verify");

    // The level in the claim, alone: the stored condition no longer matches.
    let mut c = cert.clone();
    if let Claim::Inclusion { level, .. } = &mut c.claims[0].claim {
        *level = 0.3;
    }
    assert!(check(&c).unwrap_err().contains("not the one the claim requires"));

    // Claim and condition changed together to a false statement: some leaf fails.
    let mut c = cert.clone();
    if let Claim::Inclusion { level, .. } = &mut c.claims[0].claim {
        *level = 0.3;
    }
    c.claims[0].conditions[0].condition.premise[0].hi = Some(0.3);
    assert!(check(&c).unwrap_err().contains("does not close"));

    // A leaf: merge the first split into one leaf, or cut the tree short.
    let mut c = cert.clone();
    let tree = &mut c.claims[0].conditions[0].proof.tree;
    let first_split = tree.find(|ch: char| ch != '.').unwrap();
    tree.replace_range(first_split..first_split + 1, ".");
    assert!(check(&c).is_err());
    let mut c = cert.clone();
    c.claims[0].conditions[0].proof.tree.pop();
    assert!(check(&c).unwrap_err().contains("incomplete"));
    let mut c = cert.clone();
    c.claims[0].conditions[0].proof.tree.push('.');
    assert!(check(&c).unwrap_err().contains("extra"));

    // Hints: a fresh certificate's close every leaf; wrong ones only cost the fallback to
    // every rule (the leaves still close), and a malformed hint string is refused.
    assert_eq!(check(&cert).unwrap().unhinted, 0);
    let mut c = cert.clone();
    let hints = &mut c.claims[0].conditions[0].proof.hints;
    assert!(hints.contains('p') || hints.contains('P'), "the inclusion has premise-infeasible leaves: {hints}");
    *hints = hints.chars().map(|h| if h.is_ascii_uppercase() { 'c' } else { 'P' }).collect();
    let report = check(&c).unwrap();
    assert!(report.unhinted > 0 && report.leaves == check(&cert).unwrap().leaves);
    let mut c = cert.clone();
    c.claims[0].conditions[0].proof.hints.pop();
    assert!(check(&c).unwrap_err().contains("letters for"));
    let mut c = cert.clone();
    c.claims[0].conditions[0].proof.hints.replace_range(0..1, "x");
    assert!(check(&c).unwrap_err().contains("bad letter"));
    let mut c = cert.clone();
    c.claims[0].conditions[0].proof.hints.clear();
    assert_eq!(check(&c).unwrap().unhinted, check(&cert).unwrap().leaves, "no hints: all leaves by every rule");

    // Shares: wrong ones (every leaf claiming every ancestor) or none only cost time; a
    // malformed share string is refused.
    let leaves = check(&cert).unwrap().leaves;
    let mut c = cert.clone();
    c.claims[0].conditions[0].proof.shares = "f".repeat(leaves);
    assert_eq!(check(&c).unwrap().leaves, leaves);
    c.claims[0].conditions[0].proof.shares.clear();
    assert_eq!(check(&c).unwrap().unhinted, 0);
    c.claims[0].conditions[0].proof.shares = "0".repeat(leaves - 1);
    assert!(check(&c).unwrap_err().contains("digits for"));
    c.claims[0].conditions[0].proof.shares = format!("g{}", "0".repeat(leaves - 1));
    assert!(check(&c).unwrap_err().contains("bad digit"));

    // The format.
    let mut c = cert;
    c.format = "zubov-certificate/0".into();
    assert!(check(&c).is_err());
}

#[test]
fn verdicts_and_proofs_do_not_depend_on_the_thread_count() {
    let (view, net) = peer();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            verify_claim(&view, &Subject::network(&net), &peer_inclusion(), Enclosure::default(), &Limits::default())
                .unwrap()
        })
    };
    let (one, two) = (run(1), run(2));
    let proof = |v: &zubov::verify::Verified| v.certificate.as_ref().unwrap().claims[0].conditions[0].proof.clone();
    assert_eq!(proof(&one).tree, proof(&two).tree);
    assert_eq!(proof(&one).hints, proof(&two).hints);
    assert_eq!(proof(&one).shares, proof(&two).shares);
}

#[test]
fn smt2_export_states_the_negated_condition() {
    let cert = inclusion_certificate();
    let queries = zubov::verify::smt2::export(&cert).unwrap();
    assert_eq!(queries.len(), 1);
    let text = &queries[0].1;
    assert!(text.contains("(declare-fun x1 () Real)") && text.contains("(check-sat)"));
    assert!(text.contains("(assert (not (and (< (+ ") || text.contains("(assert (not (and (<"));
    assert!(text.contains("tanh"));
    let opens = text.matches('(').count();
    assert_eq!(opens, text.matches(')').count(), "balanced parentheses");
}

/// Where a conclusion fails at a box's centre only its premise can close it, so the
/// search splits where the premise's atoms vary, not where the failing conclusion does: a
/// premise that holds nowhere (sin² + cos² ≤ 0.99, which only small boxes show) and a
/// conclusion that fails everywhere (w ≤ −1) are proved without one split along w.
#[test]
fn boxes_that_only_the_premise_can_close_split_along_the_premise() {
    let cond = condition(
        vec![Atom::at_most("sin(x)^2 + cos(x)^2", 0.99, false)],
        vec![Atom::at_most("w", -1.0, false)],
        &["x", "w"],
        vec![[-1.0, 1.0], [0.0, 10.0]],
    );
    let Outcome::Proved { tree, hints, .. } = search(&cond, Enclosure::default(), &quick_limits()) else {
        panic!("should be proved: {:?}", search(&cond, Enclosure::default(), &quick_limits()))
    };
    assert!(tree.len() > 1, "the root alone was closed: {tree}");
    assert!(hints.chars().all(|h| h == 'p' || h == 'P'), "{hints}");
    assert!(!tree.contains('1'), "split along w: {tree}");
}

/// An unknown verdict says where the search left its boxes open: here around x = 0.3, where
/// the strict conclusion (x − 0.3)² > 0 fails at one point that no box centre reaches, so
/// the boxes there are never decided.
#[test]
fn an_unknown_verdict_says_where_the_open_boxes_lie() {
    let premise = vec![Atom::at_most("y", 0.5, false)];
    let conclusion = vec![Atom { lo: Some(0.0), hi: None, ..Atom::at_most("(x - 0.3)^2", 0.0, true) }];
    let cond = condition(premise, conclusion, &["x", "y"], vec![[-1.0, 1.0], [-1.0, 1.0]]);
    let limits = Limits { max_boxes: 3_000, ..quick_limits() };
    let outcome = search(&cond, Enclosure::default(), &limits);
    let Outcome::Unknown { open: Some(open), .. } = &outcome else {
        panic!("the search is unknown, with its open boxes");
    };
    assert!(open.count > 0);
    let [lo, hi] = open.centres[0];
    assert!(0.25 < lo && lo <= hi && hi < 0.35, "the open boxes' x: [{lo}, {hi}]");
    let [y_lo, y_hi] = open.premise_values[0];
    assert!(-1.0 <= y_lo && y_lo <= y_hi && y_hi <= 1.0, "y at their centres: [{y_lo}, {y_hi}]");
    assert!(open.describe(&cond).contains(&format!("{} boxes open", open.count)));
    // The note a log of attempts (the pipeline's level search) adds to the summary: the
    // limit that stopped the search, then the open boxes.
    let note = format!("; box limit 3000 reached; {}", open.describe(&cond));
    assert_eq!(outcome.unknown_note(&cond), note);
}

/// A leaf proved only where a premise upper bound holds (hint `w`/`W`) is judged again when a
/// bisection raises that bound: x + 0.01·y < 0.6 holds wherever x ≤ 0.5, which closes the
/// whole domain at once, but not wherever x ≤ 0.65. Without counterexample sampling, only
/// the reopened leaf can refute the higher level.
#[test]
fn a_leaf_that_relies_on_a_premise_upper_bound_is_judged_again_when_it_rises() {
    use zubov::verify::search::{search_from, Prior};
    let band = |hi: f64| {
        condition(
            vec![Atom::at_most("x", hi, false)],
            vec![Atom::at_most("x + 0.01*y", 0.6, true)],
            &["x", "y"],
            vec![[0.0, 1.0], [0.0, 1.0]],
        )
    };
    let limits = Limits { samples: 0, ..quick_limits() };
    let low = band(0.5);
    let Outcome::Proved { tree, hints, shares, reopenable, .. } = search(&low, Enclosure::default(), &limits) else {
        panic!("x + 0.01 y < 0.6 where x <= 0.5")
    };
    assert_eq!((tree.as_str(), reopenable.as_slice()), (".", &[0][..]), "the root closes at once, {hints}");
    assert!(hints == "w" || hints == "W", "{hints}");
    let prior = Prior { spec: &low.spec, tree: &tree, hints: &hints, shares: &shares, reopenable: &reopenable };
    let warm = search_from(&band(0.65), Enclosure::default(), &limits, Some(&prior));
    assert_eq!(warm.verdict(), Verdict::Refuted);
}

/// With `nu_weight` λ, `V` is the network plus λ·ν in every condition, and the certificate
/// carries λ: on the two-machine example a network of tiny random weights does not decrease
/// on its own range, but V = network + 2ν does on a band of ν inside E_c2 (ν's decrease
/// outweighs the network's change). `zubov check` accepts that certificate, and rejects it
/// with λ changed to one under which the claim is false.
#[test]
fn a_weighted_value_is_the_network_plus_lambda_nu_and_its_certificate_says_so() {
    let problem = example("two_machine");
    let view = ProblemView::of(&problem);
    let mut net = random_network(7, 2, 6);
    let last = net.layers.last_mut().unwrap();
    last.weight.iter_mut().flatten().for_each(|w| *w *= 1e-4);
    last.bias[0] = 0.0;
    let nu = example_nu(&problem);
    // ν in [0.02, 0.05] lies inside the example's E_c2 (c2 = 5.4e-2 under W), where ν decreases.
    let claim = Claim::Decrease { function: Function::V, lo: 0.04, hi: 0.1, epsilon: 0.0 };
    let alone = Subject { network: Some(net.clone()), nu: Some(nu.clone()), nu_weight: None };
    let weighted = Subject { nu_weight: Some(2.0), ..alone.clone() };
    let limits = quick_limits();
    // The network alone (within ±1e-3) does not decrease on its own range.
    let own = Claim::Decrease { function: Function::V, lo: -0.01, hi: 0.01, epsilon: 0.0 };
    let v = verify_claim(&view, &alone, &own, Enclosure::default(), &limits).unwrap();
    assert_eq!(v.verdict(), Verdict::Refuted, "the network alone does not decrease");
    let v = verify_claim(&view, &weighted, &claim, Enclosure::default(), &limits).unwrap();
    assert_eq!(v.verdict(), Verdict::Proved, "V = network + 2 nu decreases");
    // The tape's V at a point is the network's value plus 2ν.
    let (cond, _) = v.outcomes.last().unwrap();
    let x = [0.3, -0.2];
    let j = cond.atoms().iter().position(|a| a.expr == view.v_at_x()).expect("V(x) is the premise");
    let at = |p: &[f64]| cond.values_at(&[p[0], p[1], 0.0][..view.domain().len()])[j];
    let nu_tape = zubov::problem::expr::Tape::compile(&[nu.expr(&view.states).unwrap()], 2);
    let expected = net.forward(&x) + 2.0 * nu_tape.eval_one::<f64>(&x);
    assert!((at(&x) - expected).abs() < 1e-12, "{} against {expected}", at(&x));
    let cert = v.certificate.unwrap();
    assert!(serde_json::to_string(&cert).unwrap().contains("\"nu_weight\":2.0"));
    assert!(check(&cert).is_ok());
    // With λ = 0.8 the band reaches ν beyond E_c2, where ν's decrease fails: the claim is
    // false, and the certificate with its λ changed to 0.8 must not check.
    let low = Subject { nu_weight: Some(0.8), ..weighted.clone() };
    assert_eq!(verify_claim(&view, &low, &claim, Enclosure::default(), &limits).unwrap().verdict(), Verdict::Refuted);
    assert!(check(&Certificate { subject: low, ..cert.clone() }).is_err(), "accepted with λ = 0.8");
    let no_nu = Subject { nu: None, ..weighted };
    assert!(no_nu.functions(&view.states).unwrap_err().contains("needs both a network and a nu"));
}
