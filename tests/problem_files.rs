//! Problem files: the examples load, and every class of mistake is an error naming the file,
//! the line and what is wrong.

use zubov::problem::{Embedding, Initial, Problem};

const BASE: &str = r#"name = "t"
[system]
state = ["x1", "x2"]
disturbance = { w = [0.25, 0.75] }
constants = { dt = 0.2 }
map = ["x1 + dt*x2",
       "x2 - dt*(w*x2 + sin(x1))"]
[safe]
g = ["x1^2 + x2^2"]
[domain]
learn = [[-0.7, 0.7], [-0.7, 0.7]]
"#;

/// Load `BASE` with `from` replaced by `to`, expecting an error at `line` containing `what`.
fn expect_error(from: &str, to: &str, line: usize, what: &str) {
    assert!(BASE.contains(from), "test setup: {from:?} not in BASE");
    let text = BASE.replacen(from, to, 1);
    let err = Problem::from_str(&text, "bad.toml").expect_err("the file should be rejected");
    assert_eq!(err.file, "bad.toml");
    assert!(err.message.contains(what), "message {:?} lacks {what:?}", err.message);
    assert_eq!(err.line, line, "{err}");
    let shown = err.to_string();
    assert!(shown.starts_with(&format!("bad.toml:{line}: ")), "{shown}");
}

#[test]
fn the_base_file_is_valid() {
    let p = Problem::from_str(BASE, "ok.toml").unwrap();
    assert_eq!((p.n(), p.m()), (2, 1));
    assert_eq!(p.verify, p.learn);
}

#[test]
fn unknown_keys_are_errors() {
    expect_error("[domain]\n", "[domain]\nlern = 1\n", 11, "unknown field `lern`");
    expect_error("name = \"t\"\n", "name = \"t\"\ncolour = \"red\"\n", 2, "unknown field `colour`");
}

#[test]
fn undeclared_names_are_errors() {
    expect_error("x2 - dt*(w*x2", "x2 - dt*(v*x2", 7, "undeclared name `v`");
}

#[test]
fn wrong_arity_is_an_error() {
    expect_error("sin(x1)", "sin(x1, x2)", 7, "`sin` takes 1 argument, 2 given");
}

#[test]
fn expression_syntax_errors_are_errors() {
    expect_error("x1 + dt*x2", "x1 + * x2", 6, "expected a value");
}

#[test]
fn a_map_of_the_wrong_length_is_an_error() {
    expect_error("map = [\"x1 + dt*x2\",\n", "map = [\n", 6, "`map` has 1 entries but there are 2 states");
}

#[test]
fn empty_and_inverted_boxes_are_errors() {
    expect_error("learn = [[-0.7, 0.7]", "learn = [[0.7, -0.7]", 11, "inverted");
    expect_error("learn = [[-0.7, 0.7]", "learn = [[0.0, 0.0]", 11, "empty");
    expect_error("{ w = [0.25, 0.75] }", "{ w = [0.75, 0.25] }", 4, "inverted");
    // Finite bounds whose width is not: every sample would be placed at infinity.
    expect_error("learn = [[-0.7, 0.7]", "learn = [[-1e308, 1e308]", 11, "too wide");
    expect_error(
        "learn = [[-0.7, 0.7], [-0.7, 0.7]]",
        "learn = [[-0.7, 0.7]]",
        11,
        "1 intervals but there are 2 states",
    );
    expect_error("learn = [[-0.7, 0.7]", "learn = [[0.1, 0.7]", 11, "must contain the origin");
}

#[test]
fn a_safe_set_that_excludes_the_origin_is_an_error() {
    expect_error("g = [\"x1^2 + x2^2\"]", "g = [\"x1^2 + x2^2 + 1\"]", 9, "excludes the origin");
}

#[test]
fn an_origin_that_is_not_an_equilibrium_for_every_w_is_an_error() {
    // f(0, w) = dt*(w - 0.5): zero at the centre only.
    expect_error("sin(x1))", "sin(x1) - w + 0.5)", 6, "not an equilibrium for every disturbance");
    expect_error("x1 + dt*x2", "x1 + dt*x2 + 0.001", 6, "not an equilibrium");
    // No tolerance: 1e-13 moves the origin as surely as 0.001 does.
    expect_error("x1 + dt*x2", "x1 + dt*x2 + 1e-13", 6, "cannot show it to be exactly 0");
    // sin(pi/3) written as a decimal is not sin(pi/3): f(0) ≈ 1e-17, not 0.
    expect_error("sin(x1))", "sin(x1 + pi/3) - 0.8660254037844386)", 6, "cannot show it to be exactly 0");
    // Written as the expression itself, it folds to exactly 0, as does a term that is 0/b.
    let exact = BASE.replacen("sin(x1))", "sin(x1 + pi/3) - sin(pi/3) + sin(x1)/(1 + w^2))", 1);
    assert!(Problem::from_str(&exact, "ok.toml").is_ok());
}

#[test]
fn other_mistakes_are_errors() {
    expect_error("constants = { dt = 0.2 }", "constants = { x1 = 0.2 }", 5, "`x1` is declared twice");
    expect_error("constants = { dt = 0.2 }", "constants = { pi = 0.2 }", 5, "reserved");
    expect_error("g = [\"x1^2 + x2^2\"]", "g = [\"x1^2 + w\"]", 9, "the safe set may not depend on a disturbance");
    expect_error("[domain]\n", "[value]\nalpha = \"w*nu\"\n[domain]\n", 11, "alpha may not depend on a disturbance");
    // α must vanish at the origin (else W̃ = 1 everywhere); an interval bound decides.
    expect_error("[domain]\n", "[value]\nalpha = \"nu + 0.1\"\n[domain]\n", 11, "alpha(0) = 0.100000 is not 0");
    expect_error("[domain]\n", "[value]\nalpha = \"cos(x1)\"\n[domain]\n", 11, "alpha(0) = 1.000000 is not 0");
    expect_error(
        "[domain]\n",
        "[value]\nembedding = \"sphere\"\n[domain]\n",
        11,
        "`embedding` is point, box, zonotope or auto",
    );
    expect_error("[domain]\n", "[value]\nhorizon = 0\n[domain]\n", 11, "`horizon` must be a positive integer");
    expect_error(
        "[domain]\n",
        "[train]\nlbfgs_memory = 0\n[domain]\n",
        11,
        "`lbfgs_memory` must be a positive integer",
    );
    expect_error("[domain]\n", "[train]\nrestarts = 0\n[domain]\n", 11, "`restarts` must be a positive integer");
    expect_error(
        "[domain]\n",
        "[train]\nrestarts = { robust = 0 }\n[domain]\n",
        11,
        "`restarts.robust` must be a positive integer",
    );
    expect_error("[domain]\n", "[train]\nrestarts = { all = 2 }\n[domain]\n", 11, "{ nominal = k, robust = k }");
    expect_error(
        "[domain]\n",
        "[train]\nloss_weights = { data = 0.1, physics = 1, monotone = -1 }\n[domain]\n",
        11,
        "loss weights must be non-negative",
    );
    expect_error(
        "[domain]\n",
        "[train]\nloss_weights = { data = 0.1, physics = 1, mono = 1 }\n[domain]\n",
        11,
        "unknown field `mono`",
    );
    expect_error("[domain]\n", "[train]\nrestarts = \"two\"\n[domain]\n", 11, "a positive integer, or a table");
    expect_error("name = \"t\"", "name = \"t", 1, "");
    expect_error("[domain]\n", "[initial]\nmethod = \"given\"\n[domain]\n", 10, "needs both `nu` and `c1`");
    expect_error("[domain]\n", "[doa]\nball = 0.7\n[domain]\n", 11, "reaches the faces of X_v");
    // A given ν that does not vanish at the origin (α = c·ν would make every datum 1).
    let offset = "[initial]\nmethod = \"given\"\nnu = \"x1^2 + x2^2 + 1\"\nc1 = 1.5\n[domain]\n";
    expect_error("[domain]\n", offset, 12, "nu(0) = 1.000000 is not 0");
    expect_error("[domain]\n", "[control]\ngain = [[1, 2]]\n[domain]\n", 10, "declares no `input`");
}

/// BASE with `[section]` holding `lines`, put before `[domain]`.
fn with_section(section: &str, lines: &str) -> Result<Problem, zubov::problem::ProblemError> {
    Problem::from_str(&BASE.replacen("[domain]\n", &format!("[{section}]\n{lines}\n[domain]\n"), 1), "s.toml")
}

#[test]
fn restarts_are_one_count_or_one_per_mode() {
    use zubov::problem::Restarts;
    let with = |line: &str| with_section("train", line);
    assert_eq!(Problem::from_str(BASE, "r.toml").unwrap().train.restarts, Restarts { nominal: 1, robust: 1 });
    assert_eq!(with("restarts = 3").unwrap().train.restarts, Restarts { nominal: 3, robust: 3 });
    assert_eq!(with("restarts = { robust = 2 }").unwrap().train.restarts, Restarts { nominal: 1, robust: 2 });
    let both = with("restarts = { nominal = 4, robust = 2 }").unwrap();
    assert_eq!(both.train.restarts, Restarts { nominal: 4, robust: 2 });
    assert_eq!(both.quick().train.restarts, Restarts { nominal: 2, robust: 2 });
}

#[test]
fn refinement_settings_default_parse_are_checked_and_capped_by_quick() {
    use zubov::problem::Refine;
    let with = |line: &str| with_section("train", line);
    let default = Refine { rounds: 0, iterations: 2000, points: 500 };
    assert_eq!(Problem::from_str(BASE, "r.toml").unwrap().train.refine, default);
    assert_eq!(with("refine = { rounds = 3 }").unwrap().train.refine, Refine { rounds: 3, ..default });
    let all = with("refine = { rounds = 5, iterations = 4000, points = 80 }").unwrap();
    assert_eq!(all.train.refine, Refine { rounds: 5, iterations: 4000, points: 80 });
    assert_eq!(all.quick().train.refine, Refine { rounds: 2, iterations: 300, points: 80 });
    let bad = |line: &str, what: &str| {
        let err = with(line).expect_err(line);
        assert!(err.message.contains(what), "{line}: {err}");
        assert_eq!(err.line, 11, "{err}");
    };
    bad("refine = { rounds = -1 }", "`refine.rounds` must be a non-negative integer");
    bad("refine = { points = 0 }", "`refine.points` must be a positive integer");
    bad("refine = { iterations = 0 }", "`refine.iterations` must be a positive integer");
    bad("refine = { round = 2 }", "unknown field `round`");
}

#[test]
fn level_settings_default_parse_and_are_capped_by_quick() {
    use zubov::problem::{Lemma, LevelSettings};
    let with = |lines: &str| with_section("levels", lines);
    let levels = |condition_time, budget, lemma| LevelSettings {
        condition_time,
        budget,
        max_boxes: 4_000_000,
        lemma,
        nu_weight: None,
    };
    let default = Problem::from_str(BASE, "l.toml").unwrap();
    assert_eq!(default.levels, levels(60.0, 150.0, Lemma::Seed));
    let longer = with("condition_time = 200\nbudget = 900.5\nlemma = \"outside\"").unwrap();
    assert_eq!(longer.levels, levels(200.0, 900.5, Lemma::Outside));
    assert_eq!(longer.quick().levels, levels(10.0, 30.0, Lemma::Outside));
    assert_eq!(with("budget = 5\nlemma = \"seed\"").unwrap().quick().levels, levels(10.0, 5.0, Lemma::Seed));
    expect_error(
        "[domain]\n",
        "[levels]\nlemma = \"union\"\n[domain]\n",
        11,
        "`lemma` is seed or outside, not \"union\"",
    );
    expect_error("[domain]\n", "[levels]\nbudget = 0\n[domain]\n", 11, "`budget` must be a positive number");
    expect_error("[domain]\n", "[levels]\ncondition_time = -1\n[domain]\n", 11, "`condition_time` must be a positive");
    expect_error("[domain]\n", "[levels]\ntime = 1\n[domain]\n", 11, "unknown field `time`");
    assert_eq!(with("nu_weight = 2.5").unwrap().levels.nu_weight, Some(2.5));
    expect_error("[domain]\n", "[levels]\nnu_weight = 0\n[domain]\n", 11, "`nu_weight` must be a positive number");
    assert_eq!(with("max_boxes = 12000000").unwrap().levels.max_boxes, 12_000_000);
    expect_error("[domain]\n", "[levels]\nmax_boxes = 0\n[domain]\n", 11, "`max_boxes` must be a positive integer");
    expect_error("[domain]\n", "[levels]\nmax_boxes = 2.5\n[domain]\n", 11, "floating point `2.5`, expected i64");
}

#[test]
fn the_initial_budget_defaults_to_120_s_and_parses() {
    assert_eq!(Problem::from_str(BASE, "b.toml").unwrap().initial_budget, 120.0);
    let given = with_section("initial", "method = \"quadratic\"\nbudget = 30.5").unwrap();
    assert_eq!(given.initial_budget, 30.5);
    // The method is the LMI's where the table gives only the budget.
    let alone = with_section("initial", "budget = 300").unwrap();
    assert!(matches!(alone.initial, Initial::Quadratic { box_: None }));
    assert_eq!(alone.initial_budget, 300.0);
    let zero = "[initial]\nmethod = \"quadratic\"\nbudget = 0\n[domain]\n";
    expect_error("[domain]\n", zero, 12, "`budget` must be a positive number");
}

#[test]
fn constants_keep_exactness_and_may_be_expressions() {
    let text = BASE.replace("constants = { dt = 0.2 }", "constants = { half = 0.5, dt = \"half/2.5\" }");
    let p = Problem::from_str(&text, "c.toml").unwrap();
    let dt: f64 = p.constants[1].1.eval(&[]);
    assert!((dt - 0.2).abs() < 1e-16);
    assert_eq!(p.constants[0].1.exact_value(), Some(0.5));
}

fn example(name: &str) -> Problem {
    let path = format!("{}/examples/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Problem::from_file(std::path::Path::new(&path)).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn the_seed_examples_load_with_the_seed_sizes() {
    let tm = example("two_machine");
    assert_eq!((tm.value.horizon, tm.value.trajectories, tm.train.data_points), (500, 1000, 5000));
    assert_eq!(tm.value.embedding, Embedding::Box);
    assert!(tm.affine_in_w());

    let poly = example("polynomial");
    assert!(matches!(poly.initial, Initial::Given { c1, .. } if c1 == 0.449));
    assert_eq!(poly.value.embedding, Embedding::Zonotope);
    assert!(poly.affine_in_w());

    let rod = example("rigid_rod");
    assert_eq!(
        (rod.n(), rod.value.trajectories, rod.train.data_points, rod.train.hidden.clone()),
        (3, 3000, 7000, vec![30, 30])
    );
    assert!(!rod.affine_in_w(), "w enters the rod through sin(x1) w / (I + m w^2)");
    let control = rod.control.as_ref().unwrap();
    assert_eq!(control.method, "lqr");
    assert!(control.spectral_radius < 1.0);
    assert_eq!(rod.safe.len(), 4);
    // The variant certified by the decrease outside E_c2: the same closed loop and sizes.
    let variant = example("rigid_rod_outside");
    assert_eq!(variant.levels.lemma, zubov::problem::Lemma::Outside);
    assert_eq!((&variant.map, &variant.safe, variant.train.data_points), (&rod.map, &rod.safe, 7000));
    assert!((variant.train.physics_weight, variant.train.monotone_weight) == (10.0, 10.0));
    // Its X_v is the safe box shrunk by 1 %: every face of the safe box (g1, g2 or g3 = 1) is
    // outside X, so a sublevel set that reaches one cannot be certified.
    assert_eq!(variant.learn, rod.learn);
    for (v, l) in variant.verify.iter().zip(&variant.learn) {
        assert!((v[0] - 0.99 * l[0]).abs() < 1e-12 && (v[1] - 0.99 * l[1]).abs() < 1e-12, "{v:?} in {l:?}");
    }

    let rational = example("rational");
    assert_eq!((rational.value.horizon, rational.train.collocation_points), (1000, 30000));
    assert!(rational.safe.is_empty());
    assert_eq!(rational.learn, vec![[-3.0, 3.0], [-3.0, 3.0]]);
}

#[test]
fn every_example_file_loads_under_its_own_name() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let expected = [
        "cubic",
        "duffing",
        "pendulum",
        "polynomial",
        "rational",
        "rigid_rod",
        "rigid_rod_outside",
        "rigid_rod_refined",
        "two_machine",
        "van_der_pol",
    ];
    assert_eq!(names, expected);
    for name in &names {
        let p = example(name);
        assert_eq!(&p.name, name, "the file's name key");
        assert!(p.verify_beyond_learn().is_empty(), "{name}: {:?}", p.verify_beyond_learn());
    }
    // The files outside the paper: a closed loop with two disturbances, and open ones.
    let pendulum = example("pendulum");
    assert_eq!((pendulum.m(), pendulum.control.as_ref().unwrap().method), (2, "lqr"));
    assert!(example("van_der_pol").control.is_none());
}

#[test]
fn alpha_is_scaled_where_its_values_crowd_unless_the_file_says() {
    use zubov::problem::AlphaScale;
    let scale = |text: &str| Problem::from_str(text, "s.toml").unwrap().value.scale_alpha;
    assert_eq!(scale(BASE), AlphaScale::Auto, "no alpha: the default 0.1*nu");
    assert_eq!(Problem::from_str(BASE, "s.toml").unwrap().value.alpha_text, "0.1*nu");
    let given = BASE.replace("[domain]\n", "[value]\nalpha = \"0.1*nu\"\n[domain]\n");
    assert_eq!(scale(&given), AlphaScale::Auto, "a given alpha too");
    let with = |setting: &str| given.replace("alpha = \"0.1*nu\"\n", &format!("alpha = \"0.1*nu\"\n{setting}\n"));
    assert_eq!(scale(&with("scale_alpha = true")), AlphaScale::Centre);
    assert_eq!(scale(&with("scale_alpha = false")), AlphaScale::Keep);
    expect_error("[domain]\n", "[value]\nscale_alpha = \"yes\"\n[domain]\n", 11, "invalid type");
}

#[test]
fn a_verification_box_beyond_the_learning_box_is_named_per_axis() {
    let wider = BASE.replace(
        "learn = [[-0.7, 0.7], [-0.7, 0.7]]",
        "learn = [[-0.7, 0.7], [-0.7, 0.7]]\nverify = [[-0.7, 0.7], [-0.5, 0.9]]",
    );
    let p = Problem::from_str(&wider, "w.toml").unwrap();
    assert_eq!(p.verify_beyond_learn(), ["x2 in [-0.5, 0.9] beyond [-0.7, 0.7]"]);
    let inside = BASE.replace(
        "learn = [[-0.7, 0.7], [-0.7, 0.7]]",
        "learn = [[-0.7, 0.7], [-0.7, 0.7]]\nverify = [[-0.7, 0.6], [-0.5, 0.7]]",
    );
    assert!(Problem::from_str(&inside, "i.toml").unwrap().verify_beyond_learn().is_empty());
}

#[test]
fn the_embedded_example_is_the_two_machine_file() {
    let p = Problem::two_machine();
    assert_eq!(p.name, "two_machine");
    assert_eq!(p.w_box, vec![[0.25, 0.75]]);
    assert_eq!(p.nominal().w_box, vec![[0.5, 0.5]]);
}

#[test]
fn a_given_gain_closes_the_loop_and_an_unstable_one_is_rejected() {
    let open = r#"name = "u"
[system]
state = ["x"]
input = ["u"]
map = ["1.2*x + u"]
[control]
gain = [[0.5]]
[safe]
g = ["u^2/4"]
[domain]
learn = [[-1, 1]]
"#;
    let p = Problem::from_str(open, "u.toml").unwrap();
    // x+ = 1.2x - 0.5x = 0.7x; the safe set names u = -0.5 x.
    let fx: f64 = p.map[0].eval(&[1.0]);
    assert!((fx - 0.7).abs() < 1e-15);
    let g: f64 = p.safe[0].eval(&[2.0]);
    assert!((g - 0.25).abs() < 1e-15);
    let err = Problem::from_str(&open.replace("[[0.5]]", "[[0.1]]"), "u.toml").unwrap_err();
    assert!(err.message.contains("not stable"), "{err}");
    assert_eq!(err.line, 6);
    let lqr = Problem::from_str(&open.replace("gain = [[0.5]]", "lqr = { q = [1], r = [1] }"), "u.toml").unwrap();
    let k = lqr.control.unwrap().gain[0][0];
    // Scalar DARE: p = 1 + 1.44 p - 1.44 p^2/(1 + p), i.e. p^2 - 1.44 p - 1 = 0; K = 1.2 p / (1 + p).
    let pp = (1.44 + (1.44f64.powi(2) + 4.0).sqrt()) / 2.0;
    assert!((k - 1.2 * pp / (1.0 + pp)).abs() < 1e-9, "K = {k}");
}

#[test]
fn faces_of_the_verification_box_outside_the_safe_set_are_found() {
    let faces = |p: &Problem| p.faces_outside_safe_set().iter().map(|f| f.to_string()).collect::<Vec<_>>();
    // X = {x1^2 + x2^2 < 1} inside X_v = [-0.7, 0.7]^2: no face is outside X.
    assert!(faces(&Problem::from_str(BASE, "f.toml").unwrap()).is_empty());
    // The box [-1, 1] x [-0.5, 0.5] under X = {x2^2/4 < 1, x1^2 < 1}: the faces x1 = ±1 are
    // on X's boundary, the faces x2 = ±0.5 inside X.
    let boxed = BASE
        .replace(r#"g = ["x1^2 + x2^2"]"#, r#"g = ["x2^2/4", "x1^2"]"#)
        .replace("learn = [[-0.7, 0.7], [-0.7, 0.7]]", "learn = [[-1, 1], [-0.5, 0.5]]");
    assert_eq!(
        faces(&Problem::from_str(&boxed, "f.toml").unwrap()),
        ["x1 = -1 (g2 >= 1 on it)", "x1 = 1 (g2 >= 1 on it)"]
    );
    // A face only partly outside X is not reported: x1 = 1 under X = {x1^2 + x2^2 < 1.1}.
    let partly = boxed.replace(r#"g = ["x2^2/4", "x1^2"]"#, r#"g = ["(x1^2 + x2^2)/1.1"]"#);
    assert!(faces(&Problem::from_str(&partly, "f.toml").unwrap()).is_empty());
    // The rod on its safe box: all six faces (g1, g2, g3 = 1); on the variant's shrunk box
    // only x1 = ±0.99·π/4, where the torque bound u^2/5^2 < 1 fails everywhere.
    let rod = example("rigid_rod");
    let mut on_safe_box = rod.clone();
    on_safe_box.verify = rod.learn.clone();
    assert_eq!(faces(&on_safe_box).len(), 6);
    let shrunk = faces(&example("rigid_rod_outside"));
    assert_eq!(shrunk.len(), 2);
    assert!(shrunk.iter().all(|f| f.starts_with("x1 = ") && f.ends_with("(g4 >= 1 on it)")), "{shrunk:?}");
}
