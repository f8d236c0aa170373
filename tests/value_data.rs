//! Value data against closed forms, the exit rules, thread-count determinism and the
//! empirical DOA.

use zubov::lyapunov::initial_nu;
use zubov::problem::Problem;
use zubov::problem::SignalKind;
use zubov::sim::{doa_at, uniform_points, value_at, value_data, DoaCriterion, Kernel, Signals, ValueSpread, LANES};

fn problem(text: &str) -> Problem {
    Problem::from_str(text, "test.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn kernel_and_signals(p: &Problem) -> (Kernel, Signals) {
    let nu = initial_nu(p).unwrap();
    let kernel = Kernel::new(p, Some(&p.alpha_expr(&nu)));
    let v = &p.value;
    (kernel, Signals::generate(v.signals, &p.w_box, v.trajectories, v.horizon, v.seed, LANES))
}

const SCALAR_LINEAR: &str = r#"name = "linear"
[system]
state = ["x"]
map = ["0.9*x"]
[domain]
learn = [[-2, 2]]
[initial]
method = "given"
nu = "x^2"
c1 = 1
[value]
alpha = "x^2"
horizon = 50
trajectories = 1
"#;

#[test]
fn scalar_linear_map_matches_the_closed_form() {
    // x_k = a^k x, alpha = x^2, gamma = 1: V = x^2 (1 - a^(2(Ns+1))) / (1 - a^2).
    let p = problem(SCALAR_LINEAR);
    let (kernel, signals) = kernel_and_signals(&p);
    for x in [0.0, 0.05, 0.3, -0.7, 1.9] {
        let a2: f64 = 0.81;
        let v = x * x * (1.0 - a2.powi(51)) / (1.0 - a2);
        let exact = 1.0 - (-v).exp();
        let got = value_at(&kernel, &signals, 50, &[x]);
        assert!((got - exact).abs() <= 2e-9, "x = {x}: {got} vs {exact}");
    }
}

/// W̃ at 2 000 uniform points of the learning box.
fn spread_of(p: &Problem) -> ValueSpread {
    let (kernel, signals) = kernel_and_signals(p);
    let points = uniform_points(&p.learn, 2000, 5);
    ValueSpread::of(&value_data(&kernel, &signals, p.value.horizon, &points, &|| {}))
}

#[test]
fn the_suggested_alpha_centres_the_value_data() {
    // alpha = 2 x^2 on x+ = 0.9 x: the sum is about 10.5 x^2, so W̃ is within 1e-4 of 1
    // for most of [-2, 2].
    let steep = problem(&SCALAR_LINEAR.replace("alpha = \"x^2\"", "alpha = \"2*x^2\""));
    assert_eq!(steep.value.alpha_text, "2*x^2");
    let before = spread_of(&steep);
    assert!(!before.is_well_spread() && before.median > 0.99, "{before:?}");
    // The line the warning suggests, simulated afresh: the median moves to about 0.5. Not
    // exactly: the points beyond |x| = 1.95 had sums of 40 or more, which W̃ cannot tell
    // from leaving X (1 in f64), and now count among those that stay (0.538 here).
    let line = format!("alpha = \"{}*({})\"", before.rounded_factor(), steep.value.alpha_text);
    let centred = problem(&SCALAR_LINEAR.replace("alpha = \"x^2\"", &line));
    let after = spread_of(&centred);
    assert!(after.is_well_spread() && (after.median - 0.5).abs() < 0.05, "{line}: {after:?}");
    assert!(after.staying > before.staying && after.staying == 2000);
}

#[test]
fn the_line_the_warning_suggests_silences_it() {
    // van_der_pol.toml with alpha's scale pinned (`scale_alpha = false`): `zubov simulate` (at
    // --quick sizes) warns that the value data crowd near 1 and names a line; that line in
    // the file ends the warning.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/van_der_pol.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let shipped_line = "alpha = \"0.1*nu\"";
    assert!(text.contains(shipped_line));
    let default = text.replace(shipped_line, "alpha = \"0.1*nu\"\nscale_alpha = false");
    let out = std::env::temp_dir().join(format!("zubov-spread-{}", std::process::id()));
    let simulate = |text: &str| zubov::pipeline::simulate(&problem(text).quick(), &out, true).unwrap();
    let crowded = simulate(&default);
    let warnings = crowded.warnings();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(crowded.value_spread.median > 0.95, "{:?}", crowded.value_spread);
    let start = warnings[0].find("alpha = \"").expect("a line to paste");
    let line = &warnings[0][start..warnings[0].find(" (docs/").unwrap()];
    assert_eq!(line, format!("alpha = \"{}*(0.1*nu)\"", crowded.value_spread.rounded_factor()));
    let centred = simulate(&default.replace("alpha = \"0.1*nu\"", line));
    assert!(centred.alpha_scaling.is_none(), "a pinned scale runs no pilot");
    assert!(centred.warnings().is_empty(), "{:?}", centred.warnings());
    assert!((centred.value_spread.median - 0.5).abs() < 0.05, "{:?}", centred.value_spread);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn alpha_is_centred_before_the_value_data_where_its_values_crowd() {
    // van_der_pol.toml as shipped (alpha = 0.1*nu, whose value data crowd near 1: the test
    // above) and without its alpha line (the default, the same 0.1*nu): α is scaled by the
    // pilot's factor, and the value data come out centred.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/van_der_pol.toml");
    let shipped = std::fs::read_to_string(path).unwrap();
    let out = std::env::temp_dir().join(format!("zubov-centred-{}", std::process::id()));
    let simulate = |text: &str| zubov::pipeline::simulate(&problem(text).quick(), &out, true).unwrap();
    for text in [shipped.clone(), shipped.replace("alpha = \"0.1*nu\"\n", "")] {
        let s = simulate(&text);
        let scaling = s.alpha_scaling.as_ref().expect("a pilot");
        assert!(scaling.pilot_median > 0.95 && scaling.factor > 0.05 && scaling.factor < 0.3, "{scaling:?}");
        assert!(scaling.reason.starts_with(&format!("multiplied by {}", scaling.factor)), "{scaling:?}");
        assert_eq!(s.alpha, format!("{}*(0.1*nu)", scaling.factor));
        assert!(s.warnings().is_empty(), "{:?}", s.warnings());
        assert!((s.value_spread.median - 0.5).abs() < 0.1, "{:?}", s.value_spread);
    }
    // An α whose values are well spread keeps its scale (the factor 1, and why); one the file
    // pins keeps it with no pilot.
    let spread = shipped.replace("alpha = \"0.1*nu\"", "alpha = \"0.015*nu\"");
    let kept = simulate(&spread);
    let scaling = kept.alpha_scaling.as_ref().expect("a pilot");
    assert!(scaling.factor == 1.0 && scaling.reason.contains("well spread"), "{scaling:?}");
    assert_eq!(kept.alpha, "0.015*nu");
    let pinned = simulate(&shipped.replace("alpha = \"0.1*nu\"", "alpha = \"0.1*nu\"\nscale_alpha = false"));
    assert!(pinned.alpha_scaling.is_none() && pinned.alpha == "0.1*nu");
    // `scale_alpha = true` centres even well-spread values.
    let centred = simulate(&spread.replace("alpha = \"0.015*nu\"", "alpha = \"0.015*nu\"\nscale_alpha = true"));
    assert!(centred.alpha_scaling.as_ref().is_some_and(|s| s.factor != 1.0), "{:?}", centred.alpha_scaling);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn an_alpha_negative_or_zero_away_from_the_origin_is_an_error() {
    // The value data never count a step's α below 0, so a negative α would pass silently
    // as 0: each is refused at the first sample point where α ≤ 0.
    let out = std::env::temp_dir().join(format!("zubov-alpha-{}", std::process::id()));
    for (alpha, what) in [("-x^2", "is -"), ("x", "is -"), ("0*x", "is 0.0000e0")] {
        let p = problem(&SCALAR_LINEAR.replace("alpha = \"x^2\"", &format!("alpha = \"{alpha}\"")));
        let err = zubov::pipeline::simulate(&p.quick(), &out, true).expect_err(alpha);
        assert!(err.contains(&format!("[value] alpha = \"{alpha}\" {what}")), "{err}");
        assert!(err.contains("must be positive away from the origin"), "{err}");
        // The file's line that writes α (the constant's line 12 of SCALAR_LINEAR).
        assert!(err.starts_with("test.toml:12: [value] alpha"), "{err}");
    }
    std::fs::remove_dir_all(&out).ok();
}

const PARAMETRIC: &str = r#"name = "parametric"
[system]
state = ["x"]
disturbance = { w = [0.2, 0.6] }
map = ["w*x"]
[safe]
g = ["x^2/4"]
[domain]
learn = [[-1.9, 1.9]]
[initial]
method = "given"
nu = "x^2"
c1 = 1
[value]
alpha = "x^2"
horizon = 60
trajectories = 2
signals = "vertex"
"#;

/// The worst case over w of x+ = w x is w = 0.6 throughout: sup γ and sup α are both taken
/// at the largest |x_k| = 0.6^k |x|.
fn parametric_exact(x: f64, horizon: i32) -> f64 {
    let v: f64 = (0..=horizon)
        .map(|k| {
            let y2 = (0.6f64.powi(k) * x).powi(2);
            (1.0 + 1.0 / (1.0 - y2 / 4.0)) * y2
        })
        .sum();
    1.0 - (-v).exp()
}

#[test]
fn parametric_map_matches_its_worst_case() {
    let p = problem(PARAMETRIC);
    let (kernel, signals) = kernel_and_signals(&p);
    for x in [0.1, -0.5, 1.0, 1.8] {
        let got = value_at(&kernel, &signals, 60, &[x]);
        let exact = parametric_exact(x, 60);
        assert!((got - exact).abs() <= 2e-9, "x = {x}: {got} vs {exact}");
    }
    // Random signals under-approximate the supremum, but come close with many trajectories.
    let random = problem(&PARAMETRIC.replace("trajectories = 2\nsignals = \"vertex\"", "trajectories = 400"));
    let (kernel, signals) = kernel_and_signals(&random);
    for x in [0.5, 1.5] {
        let got = value_at(&kernel, &signals, 60, &[x]);
        let exact = parametric_exact(x, 60);
        assert!(got <= exact + 1e-12 && got > exact - 0.05, "x = {x}: {got} vs {exact}");
    }
}

#[test]
fn leaving_the_safe_set_gives_one() {
    let p = problem(PARAMETRIC);
    let (kernel, signals) = kernel_and_signals(&p);
    assert_eq!(value_at(&kernel, &signals, 60, &[2.5]), 1.0); // starts outside X
    let diverging = problem(&PARAMETRIC.replace("w = [0.2, 0.6]", "w = [1.2, 1.6]"));
    let (kernel, signals) = kernel_and_signals(&diverging);
    assert_eq!(value_at(&kernel, &signals, 60, &[0.5]), 1.0); // leaves |x| < 2 after a few steps
}

fn two_machine_quick() -> Problem {
    let mut p = Problem::two_machine().quick();
    p.train.data_points = 64;
    p
}

#[test]
fn value_data_is_identical_for_any_thread_count() {
    let p = two_machine_quick();
    let (kernel, signals) = kernel_and_signals(&p);
    let points = uniform_points(&p.learn, p.train.data_points, 3);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| value_data(&kernel, &signals, p.value.horizon, &points, &|| {}))
    };
    let one = run(1);
    let three = run(3);
    assert!(one.iter().zip(&three).all(|(a, b)| a.to_bits() == b.to_bits()));
    assert!(one.iter().any(|&w| w < 0.5) && one.contains(&1.0), "a mix of inside and outside points");
}

const HALF: &str = r#"name = "half"
[system]
state = ["x"]
map = ["0.5*x"]
[safe]
g = ["x^2"]
[domain]
learn = [[-2, 2]]
[initial]
method = "given"
nu = "x^2"
c1 = 0.5
[doa]
points = 4000
signals = 4
horizon = 100
"#;

#[test]
fn empirical_doa_of_a_contraction_is_the_safe_set() {
    let p = problem(HALF);
    let doa = zubov::pipeline::empirical_doa_of(&p, "empirical DOA");
    let (inside, inside_x) = (doa.in_x_and_xv, doa.in_x);
    // X ∩ X_v = (-1, 1) of [-2, 2].
    assert!((inside.value - 0.5).abs() < 0.01, "{inside:?}");
    assert_eq!(inside.value, inside_x.value);
    assert!(inside.plus_minus > 0.0 && inside.plus_minus < 0.02);
    // The faces x = ±2 lie outside X, but the DOA stays a quarter of the box away.
    assert_eq!(p.faces_outside_safe_set().len(), 2);
    assert!(doa.faces_reached.is_empty(), "{:?}", doa.faces_reached);
}

#[test]
fn faces_outside_the_safe_set_that_the_doa_reaches_are_reported() {
    // X_v = [-1, 1] is the closure of X = (-1, 1): both faces lie on X's boundary, and the
    // DOA, all of X, comes as near them as the Halton points do.
    let p = problem(&HALF.replace("learn = [[-2, 2]]", "learn = [[-1, 1]]"));
    let doa = zubov::pipeline::empirical_doa_of(&p, "empirical DOA");
    let faces: Vec<String> = doa.faces_reached.iter().map(|f| f.to_string()).collect();
    assert_eq!(faces, ["x = -1 (g1 >= 1 on it)", "x = 1 (g1 >= 1 on it)"]);
    // X = (-1.5, 1.5) instead: the faces are inside X, and none is reported.
    let wider = problem(&HALF.replace("learn = [[-2, 2]]", "learn = [[-1, 1]]").replace("x^2\"]", "x^2/2.25\"]"));
    assert!(wider.faces_outside_safe_set().is_empty());
}

#[test]
fn leaving_the_verification_box_counts_against_x_and_xv_only() {
    // A contracting rotation by 45°: the corner (1.05, 1.05) goes to (0, 1.41), outside
    // X_v = [-1.1, 1.1]^2 but still in X = R^2, and then converges.
    let text = r#"name = "rot"
[system]
state = ["x1", "x2"]
map = ["0.95*(x1 - x2)/sqrt(2)", "0.95*(x1 + x2)/sqrt(2)"]
[domain]
learn = [[-1.1, 1.1], [-1.1, 1.1]]
[initial]
method = "given"
nu = "x1^2 + x2^2"
c1 = 1
"#;
    let p = problem(text);
    let kernel = Kernel::new(&p, None);
    let signals = Signals::generate(SignalKind::Mixed, &p.w_box, 4, 400, 1, LANES);
    let criterion = DoaCriterion { horizon: 400, verify: &p.verify, ball: 1e-3 };
    let corner = doa_at(&kernel, &signals, criterion, &[1.05, 1.05]);
    assert!(corner.in_x && !corner.in_x_and_xv, "{corner:?}");
    let near = doa_at(&kernel, &signals, criterion, &[0.5, 0.5]);
    assert!(near.in_x && near.in_x_and_xv);
}
