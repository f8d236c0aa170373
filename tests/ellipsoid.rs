//! The initial ellipsoid and its enlargement: the LMI's inequalities checked independently,
//! the theorem's closed form for a linear map, trajectories from inside the certified sets,
//! and the certificates.

use nalgebra::DMatrix;
use std::path::Path;
use zubov::lyapunov::ellipsoid::{theorem, MapData};
use zubov::lyapunov::lmi;
use zubov::pipeline::ellipsoids;
use zubov::problem::SignalKind;
use zubov::problem::{Initial, Problem};
use zubov::sim::{doa_at, halton_points, DoaCriterion, Kernel, Signals, LANES};
use zubov::verify::certificate::check;
use zubov::verify::claims::Claim;
use zubov::verify::{Limits, Nu};

fn example(name: &str) -> Problem {
    let path = format!("{}/examples/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Problem::from_file(Path::new(&path)).unwrap()
}

#[test]
fn the_lmi_solution_satisfies_every_vertex_inequality() {
    for name in ["two_machine", "rigid_rod", "rational"] {
        let p = example(name);
        let data = MapData { map: &p.map, n: p.n(), w_box: &p.w_box };
        let lin = data.linearisation().unwrap();
        let s = lmi::solve(&lin.vertices).unwrap();
        let eig = s.p.clone().symmetric_eigenvalues();
        assert!(eig.min() > 0.0 && eig.max() <= 1.0 + 1e-9, "{name}: P eigenvalues {eig:?}");
        for a in &lin.vertices {
            let q = &s.p - a.transpose() * &s.p * a;
            let l = q.symmetric_eigenvalues().min();
            assert!(l > 0.0 && l >= s.margin - 1e-12, "{name}: λ_min(Q) = {l}, margin {}", s.margin);
        }
        // Every linearisation D_x f(0, w) for sampled w lies where P decreases.
        for k in 0..=20 {
            let w: Vec<f64> = p.w_box.iter().map(|[lo, hi]| lo + (hi - lo) * k as f64 / 20.0).collect();
            let a = zubov::lyapunov::jacobian_at_origin(&p, &w);
            let q = &s.p - a.transpose() * &s.p * &a;
            assert!(q.symmetric_eigenvalues().min() > 0.0, "{name}: w = {w:?}");
        }
    }
}

#[test]
fn for_a_linear_map_c1_is_the_box_bound() {
    let text = r#"name = "lin"
[system]
state = ["x1", "x2"]
disturbance = { w = [0.1, 0.3] }
map = ["0.9*x1 + w*x2", "-0.2*x1 + 0.7*x2"]
[safe]
g = ["x1^2 + x2^2"]
[domain]
learn = [[-1, 1], [-1, 1]]
"#;
    let p = Problem::from_str(text, "lin.toml").unwrap();
    let data = MapData { map: &p.map, n: 2, w_box: &p.w_box };
    let lin = data.linearisation().unwrap();
    assert!(lin.exact, "entries affine in w: exact vertices");
    assert_eq!(lin.vertices.len(), 2);
    let s = lmi::solve(&lin.vertices).unwrap();
    let th = theorem(&data, &lin, &s.p, &[0.5, 0.5]).unwrap();
    assert_eq!(th.eta, vec![0.0, 0.0]);
    assert!(th.k1.is_infinite());
    let p_inv = s.p.clone().try_inverse().unwrap();
    let k2 = (0..2).map(|i| 0.25 / p_inv[(i, i)]).fold(f64::INFINITY, f64::min);
    assert!((th.c1 - k2).abs() <= 1e-8 * k2, "c1 {} vs k2 {k2}", th.c1);
    assert!(th.c1 <= k2);
}

/// E_c1 ⊂ B by k2 holds for ill-conditioned P, checked in 256-bit arithmetic: for
/// P = [[1, p], [p, 1]], max over E_c1 of |x_i| is √(c1/(1 − p²)), so c1 ≤ R²(1 − p²) must
/// hold exactly. (A floating-point inverse of P with a fixed 1e-9 margin gave a c1 above it
/// for p near 1 − 7.5e-9, where 1 − p² loses eight digits.) The map x⁺ = x/2 makes every P
/// decrease and has no remainder, so c1 = k2.
#[test]
fn e_c1_lies_in_the_box_for_an_ill_conditioned_p() {
    use astro_float::{BigFloat, RoundingMode};
    let text = "name = \"half\"\n[system]\nstate = [\"x1\", \"x2\"]\nmap = [\"0.5*x1\", \"0.5*x2\"]\n\
                [domain]\nlearn = [[-1, 1], [-1, 1]]\n";
    let problem = Problem::from_str(text, "half.toml").unwrap();
    let data = MapData { map: &problem.map, n: 2, w_box: &problem.w_box };
    let lin = data.linearisation().unwrap();
    let big = |x: f64| BigFloat::from_f64(x, 256);
    let rm = RoundingMode::ToEven;
    for k in 0..2000 {
        let p12 = 1.0 - 7.5e-9 * (1.0 + k as f64 * 1e-3);
        let p = DMatrix::from_row_slice(2, 2, &[1.0, p12, p12, 1.0]);
        let th = theorem(&data, &lin, &p, &[0.5, 0.5]).unwrap();
        assert!(th.k1.is_infinite() && th.c1 == th.k2 && th.c1 > 0.0, "{th:?}");
        let allowed = big(0.25).mul(&big(1.0).sub(&big(p12).mul(&big(p12), 256, rm), 256, rm), 256, rm);
        assert!(big(th.c1).cmp(&allowed).is_some_and(|c| c <= 0), "p12 = {p12:?}: c1 = {:e} beyond the box", th.c1);
    }
}

/// `zubov check` of an E_c1 certificate whose P is made ill-conditioned and whose c1 is
/// what a floating-point inverse of that P gave (6.363749986455599e-9 for p12 =
/// 0.9999999872725, above the exact R²(1 − p12²) = 6.36374998644136…e-9, so that a point of
/// E_c1 lies outside the box B) rejects it; with the rigorous c1 it accepts it.
#[test]
fn check_rejects_an_ill_conditioned_p_with_a_c1_beyond_the_box() {
    let text = "name = \"half\"\n[system]\nstate = [\"x1\", \"x2\"]\nmap = [\"0.5*x1\", \"0.5*x2\"]\n\
                [safe]\ng = [\"x1^2 + x2^2\"]\n[domain]\nlearn = [[-1, 1], [-1, 1]]\n";
    let problem = Problem::from_str(text, "half.toml").unwrap();
    let e = ellipsoids(&problem, "robust", &Limits::default(), 2_000).unwrap();
    let mut forged = e.certificate_c1.clone();
    let p12 = 0.9999999872725;
    forged.subject.nu = Some(Nu::Quadratic { p: vec![vec![1.0, p12], vec![p12, 1.0]] });
    let Claim::InitialEllipsoid { r_b, .. } = forged.claims[0].claim.clone() else { panic!("an E_c1 claim") };
    let with_c1 = |c1: f64| {
        let mut cert = forged.clone();
        cert.claims[0].claim = Claim::InitialEllipsoid { r_b: r_b.clone(), c1 };
        cert
    };
    let r = r_b[0];
    let err = check(&with_c1(6.363749986455599e-9 * (r * r / 0.25))).unwrap_err();
    assert!(err.contains("exceeds the theorem's c1"), "{err}");
    let data = MapData { map: &problem.map, n: 2, w_box: &problem.w_box };
    let p = DMatrix::from_row_slice(2, 2, &[1.0, p12, p12, 1.0]);
    let rigorous = theorem(&data, &data.linearisation().unwrap(), &p, &r_b).unwrap().c1;
    assert!(check(&with_c1(rigorous)).is_ok());
}

#[test]
fn trajectories_from_the_certified_ellipsoids_stay_safe_and_converge() {
    let problem = example("two_machine");
    let e = ellipsoids(&problem, "robust", &Limits::default(), 20_000).unwrap();
    assert!(e.c2 > e.c1 && e.c1 > 0.0);
    let Nu::Quadratic { p } = &e.nu else { panic!() };
    let pm = DMatrix::from_fn(2, 2, |i, j| p[i][j]);
    let nu = |x: &[f64]| {
        let v = nalgebra::DVector::from_column_slice(x);
        (v.transpose() * &pm * &v)[(0, 0)]
    };
    let kernel = Kernel::new(&problem, None);
    let signals = Signals::generate(SignalKind::Mixed, &problem.w_box, 16, 3000, 5, LANES);
    for level in [e.c1, e.c2] {
        let inside: Vec<Vec<f64>> =
            halton_points(&problem.verify, 20_000).into_iter().filter(|x| nu(x) <= level).take(150).collect();
        assert!(inside.len() > 50);
        for x in &inside {
            let criterion = DoaCriterion { horizon: 3000, verify: &problem.verify, ball: 1e-4 };
            let o = doa_at(&kernel, &signals, criterion, x);
            assert!(o.in_x_and_xv, "from {x:?} (nu = {}) at level {level}", nu(x));
        }
    }
}

#[test]
fn ellipsoid_certificates_check_and_reject_an_inflated_c1() {
    let problem = example("two_machine");
    for (scenario, p) in [("nominal", problem.nominal()), ("robust", problem.clone())] {
        let e = ellipsoids(&p, scenario, &Limits::default(), 10_000).unwrap();
        let r1 = check(&e.certificate_c1).unwrap();
        assert!(r1.established[0].contains("E_c1"));
        let r2 = check(&e.certificate_c2).unwrap();
        assert!(r2.established.iter().any(|s| s.contains("E_c2")), "{:?}", r2.established);
        let mut bad = e.certificate_c1.clone();
        if let Claim::InitialEllipsoid { c1, .. } = &mut bad.claims[0].claim {
            *c1 *= 1.5;
        }
        assert!(check(&bad).unwrap_err().contains("exceeds the theorem"));
    }
}

/// A certificate whose map is moved off the origin (`+ 0.05` on one component, everywhere in
/// the file) is rejected: E_c1's theorem rests on f(0, w) = 0, which `check` proves again.
#[test]
fn a_certificate_whose_map_leaves_the_origin_is_rejected() {
    let e = ellipsoids(&example("two_machine"), "robust", &Limits::default(), 2_000).unwrap();
    for cert in [&e.certificate_c1, &e.certificate_c2] {
        let text = serde_json::to_string(cert).unwrap();
        let component = &cert.problem.map[1];
        assert!(text.contains(component.as_str()));
        let moved = text.replace(component.as_str(), &format!("{component} + 0.05"));
        let forged: zubov::verify::certificate::Certificate = serde_json::from_str(&moved).unwrap();
        let err = check(&forged).unwrap_err();
        assert!(err.contains("origin being an equilibrium") && err.contains("component 2"), "{err}");
    }
}

#[test]
fn a_given_initial_roa_is_reported_as_an_assumption() {
    let e = ellipsoids(&example("polynomial"), "robust", &Limits::default(), 10_000).unwrap();
    assert_eq!((e.method, e.c1), ("given", 0.449));
    let r = check(&e.certificate_c2).unwrap();
    assert!(r.assumptions.iter().any(|a| a.contains("assumed")));
    assert!(e.c2 > e.c1);
}

/// A given ν that is negative somewhere on X_v is warned about, with where; the example's
/// positive definite one is not.
#[test]
fn a_given_nu_negative_on_x_v_is_warned_about() {
    let text = std::fs::read_to_string(format!("{}/examples/polynomial.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    assert!(text.contains("nu = \"x1^2 + x2^2\""));
    let indefinite = text.replace("nu = \"x1^2 + x2^2\"", "nu = \"x1^2 - 0.5*x2^2\"");
    let mut p = Problem::from_str(&indefinite, "indefinite.toml").unwrap();
    p.initial_budget = 1.0; // E_c2's search (whatever it finds) is not what is tested
    let e = ellipsoids(&p, "robust", &Limits::default(), 2_000).unwrap();
    assert_eq!(e.warnings.len(), 1, "{:?}", e.warnings);
    assert!(e.warnings[0].contains("the given nu is negative at"), "{}", e.warnings[0]);
    assert!(ellipsoids(&example("polynomial"), "robust", &Limits::default(), 2_000).unwrap().warnings.is_empty());
}

/// `[initial] budget` bounds E_c1's box proofs and E_c2's bisection: with nothing to spend,
/// no box is proved, so E_c1 fails with a message that names the key and E_c2 stays E_c1.
#[test]
fn a_spent_initial_budget_proves_nothing() {
    let mut given = example("polynomial");
    given.initial_budget = 1e-9;
    let e = ellipsoids(&given, "robust", &Limits::default(), 1_000).unwrap();
    assert_eq!(e.c2, e.c1, "{:?}", e.c2_attempts);
    let mut quadratic = example("two_machine");
    quadratic.initial_budget = 1e-9;
    let err = ellipsoids(&quadratic, "robust", &Limits::default(), 1_000).unwrap_err();
    assert!(err.contains("`[initial] budget`"), "{err}");
}

/// A map that is not twice differentiable leaves the theorem no c1 at any box scale: the
/// error says why, not that a budget ran out (it used to say "within 120 s" after 4 ms).
#[test]
fn a_map_the_theorem_cannot_bound_says_why() {
    let text = "name = \"kink\"\n[system]\nstate = [\"x\"]\nmap = [\"0.5*abs(x)\"]\n[safe]\ng = [\"x^2\"]\n\
                [domain]\nlearn = [[-1, 1]]\nverify = [[-1, 1]]\n";
    let p = Problem::from_str(text, "kink.toml").unwrap();
    let err = ellipsoids(&p, "robust", &Limits::default(), 1_000).unwrap_err();
    assert!(err.contains("not twice differentiable") && !err.contains("budget"), "{err}");
}

/// A given c1 whose E_c1 holds all of X_v leaves nothing to enlarge: an error that says so
/// (the band search had failed with "no sampled point … has level >= 100").
#[test]
fn a_given_c1_covering_x_v_is_an_error_that_says_so() {
    let mut p = example("polynomial");
    let Initial::Given { c1, .. } = &mut p.initial else { panic!("polynomial gives its E_c1") };
    *c1 = 1e6;
    let err = ellipsoids(&p, "robust", &Limits::default(), 1_000).unwrap_err();
    assert!(err.contains("holds every sampled point of X_v"), "{err}");
}

/// Where the map or the safe set is undefined (x > 1.5 here), no certified ellipsoid may
/// reach: x⁺ = 0.5 x + w·x·sqrt(1.5 − x), undefined even at w = 0 (Scenario 1), and
/// x⁺ = 0.5 x in the safe set g = −|sqrt(1.5 − x)| < 1. (An exact zero times the undefined
/// root used to count as 0, and −|ENTIRE| as at most 0: both E_c1 held 99.9 % of
/// X_v = [−2, 2].)
#[test]
fn no_ellipsoid_reaches_where_the_problem_is_undefined() {
    let file = |map: &str, g: &str| {
        format!(
            "name = \"undefined\"\n[system]\nstate = [\"x\"]\ndisturbance = {{ w = [-0.1, 0.1] }}\n\
             map = [\"{map}\"]\n[safe]\ng = [\"{g}\"]\n[domain]\nlearn = [[-2, 2]]\nverify = [[-2, 2]]\n"
        )
    };
    for text in [file("0.5*x + w*x*sqrt(1.5 - x)", "x^2/9"), file("0.5*x + w*x", "-abs(sqrt(1.5 - x))")] {
        let p = Problem::from_str(&text, "undefined.toml").unwrap();
        for scenario in ["nominal", "robust"] {
            let scenario_problem = if scenario == "nominal" { p.nominal() } else { p.clone() };
            let e = ellipsoids(&scenario_problem, scenario, &Limits::default(), 10_000).unwrap();
            let nu = e.nu.expr(&p.states).unwrap();
            let beyond: f64 = zubov::problem::expr::Tape::compile(&[nu], 1).eval_one(&[1.5 + 1e-6]);
            assert!(beyond > e.c2, "{scenario}: E_c2 = {{nu <= {}}} holds x = 1.5 + 1e-6 (nu {beyond})\n{text}", e.c2);
            check(&e.certificate_c2).unwrap();
        }
    }
}
