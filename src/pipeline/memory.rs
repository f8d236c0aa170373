//! What a run's sizes need in memory, stage by stage, against what the machine has: a
//! problem file whose sizes need more is refused before any stage starts, at the line of
//! the key that asks for it, instead of aborting on an allocation or climbing until the
//! machine swaps. The estimates are of the data each stage holds at its peak (every table
//! it allocates in proportion to a size), rounded up; what stays below 64 MiB is left out.

use crate::problem::{Problem, SizeLines};
use crate::sim::{Signals, LANES};
use crate::system::{available_memory, describe_bytes};
use crate::verify::search::bytes_per_box;

/// One stage's need: the bytes, what they hold, and the sizes they grow with.
#[derive(Clone, Debug, PartialEq)]
pub struct Need {
    pub stage: &'static str,
    pub bytes: usize,
    pub holds: String,
    pub keys: Vec<Size>,
}

/// A size a need grows with: its key, its value as the file would write it, and how many
/// times its default it is (an error points at the size furthest above its default).
#[derive(Clone, Debug, PartialEq)]
pub struct Size {
    pub key: &'static str,
    pub value: String,
    pub times_default: f64,
}

impl Size {
    fn of(key: &'static str, value: usize, default: usize) -> Size {
        Size { key, value: value.to_string(), times_default: value as f64 / default.max(1) as f64 }
    }
}

/// Bytes of a point of `n` coordinates held as a `Vec<f64>` among many.
fn point_bytes(n: usize) -> usize {
    (8 * n).saturating_add(32)
}

/// The threads that work at once, each with its own scratch.
fn threads() -> usize {
    rayon::current_num_threads().max(1)
}

/// The memory each stage of a run of `problem` needs at its peak.
pub fn needs(problem: &Problem) -> Vec<Need> {
    let (n, m) = (problem.n(), problem.m());
    let (v, t, d) = (&problem.value, &problem.train, &problem.doa);
    // One trajectory's state per lane, in each thread's scratch.
    let lockstep = |count: usize| threads().saturating_mul(count.div_ceil(LANES) * LANES).saturating_mul(16 * n.max(1));
    let value_data = Signals::bytes(v.trajectories, v.horizon, m, LANES)
        .saturating_add(lockstep(v.trajectories))
        .saturating_add(t.data_points.saturating_mul(2 * point_bytes(n)));
    let doa = Signals::bytes(d.signals, d.horizon, m, LANES)
        .saturating_add(lockstep(d.signals))
        .saturating_add(d.points.saturating_mul(point_bytes(n) + 8));
    let search_boxes = problem.levels.max_boxes.saturating_mul(bytes_per_box(n + m));
    vec![
        Need {
            stage: "the value data",
            bytes: value_data,
            holds: format!(
                "its disturbance signals, {} steps × {} trajectories × {m} disturbances × 8 bytes",
                v.horizon, v.trajectories
            ),
            keys: vec![
                Size::of("[value] trajectories", v.trajectories, 1000),
                Size::of("[value] horizon", v.horizon, 500),
                Size::of("[train] data_points", t.data_points, 5000),
            ],
        },
        training_need(problem),
        Need {
            stage: "the empirical DOA",
            bytes: doa,
            holds: format!(
                "its disturbance signals, {} steps × {} signals × {m} disturbances × 8 bytes, and {} points",
                d.horizon, d.signals, d.points
            ),
            keys: vec![
                Size::of("[doa] signals", d.signals, 32),
                Size::of("[doa] horizon", d.horizon, 2000),
                Size::of("[doa] points", d.points, 20_000),
            ],
        },
        // The default box limit is a cap most searches stay far below; a search stops at
        // what the memory holds (`verify::search`). A limit the file sets is its own.
        Need {
            stage: "a level's verification",
            bytes: if problem.size_lines.sets("[levels] max_boxes") { search_boxes } else { 0 },
            holds: format!(
                "its search tree, up to {} boxes × {} bytes",
                problem.levels.max_boxes,
                bytes_per_box(n + m)
            ),
            keys: vec![Size::of("[levels] max_boxes", problem.levels.max_boxes, 4_000_000)],
        },
    ]
}

/// The training's need: every network of both modes at once (they train together), each
/// with its parameters, gradient, Adam's moments, L-BFGS's correction pairs and each
/// thread's block scratch, and the samples on the largest embedding (n + n·m features).
fn training_need(problem: &Problem) -> Need {
    let (n, m, t) = (problem.n(), problem.m(), &problem.train);
    let features = n.saturating_add(n.saturating_mul(m)).max(2 * n);
    let widths: Vec<usize> = std::iter::once(features).chain(t.hidden.iter().copied()).chain([1]).collect();
    let parameters =
        widths.windows(2).fold(0usize, |p, w| p.saturating_add(w[0].saturating_add(1).saturating_mul(w[1])));
    let per_network = parameters
        .saturating_mul(8)
        .saturating_mul(t.lbfgs_memory.saturating_mul(2).saturating_add(6 + threads()))
        .saturating_add(
            threads().saturating_mul(3 * 64 * 8).saturating_mul(widths.iter().fold(0, |a, &w| a.saturating_add(w))),
        );
    let networks = t.restarts.nominal.saturating_add(t.restarts.robust);
    let points = t.data_points.saturating_add(t.collocation_points.saturating_mul(3)).saturating_add(t.refine.points);
    let samples = points.saturating_mul(features.saturating_add(2)).saturating_mul(16);
    let hidden: Vec<String> = t.hidden.iter().map(|w| w.to_string()).collect();
    let widest = t.hidden.iter().copied().max().unwrap_or(1);
    Need {
        stage: "the training",
        bytes: per_network.saturating_mul(networks).saturating_add(samples),
        holds: format!(
            "{networks} networks of {parameters} parameters, each with {} L-BFGS pairs, and {points} samples",
            t.lbfgs_memory
        ),
        keys: vec![
            Size { value: format!("[{}]", hidden.join(", ")), ..Size::of("[train] hidden", widest, 20) },
            Size::of("[train] lbfgs_memory", t.lbfgs_memory, 50),
            Size {
                value: format!("{{ nominal = {}, robust = {} }}", t.restarts.nominal, t.restarts.robust),
                ..Size::of("[train] restarts", networks, 2)
            },
            Size::of("[train] data_points", t.data_points, 5000),
            Size::of("[train] collocation_points", t.collocation_points, 5000),
        ],
    }
}

/// Refuse a run whose stages need more memory than `available`: an error at the line of
/// the first key of the stage that the file sets, naming the keys, the bytes and what they
/// hold, against the bytes available.
pub fn check_against(problem: &Problem, available: usize) -> Result<(), String> {
    match needs(problem).into_iter().find(|need| need.bytes > available) {
        None => Ok(()),
        Some(need) => Err(refusal(&problem.size_lines, &need, available)),
    }
}

/// `check_against` the memory this machine has now (nothing is checked where it cannot be
/// read).
pub fn check(problem: &Problem) -> Result<(), String> {
    available_memory().map_or(Ok(()), |bytes| check_against(problem, bytes))
}

/// The error for `need`: at the line of the size furthest above its default (the others
/// above theirs named beside it).
fn refusal(lines: &SizeLines, need: &Need, available: usize) -> String {
    let mut sizes: Vec<&Size> = need.keys.iter().collect();
    sizes.sort_by(|a, b| b.times_default.total_cmp(&a.times_default));
    let named: Vec<String> = sizes
        .iter()
        .enumerate()
        .filter(|(k, s)| *k == 0 || s.times_default > 1.0)
        .map(|(_, s)| format!("{} = {}", s.key, s.value))
        .collect();
    let amount = match need.bytes {
        usize::MAX => describe_bytes(need.bytes),
        bytes => format!("about {}", describe_bytes(bytes)),
    };
    format!(
        "{}: {} needs {amount} of memory ({}), more than the {} available: lower {}",
        lines.at(sizes[0].key),
        need.stage,
        need.holds,
        describe_bytes(available),
        named.join(" or ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn problem(extra: &str) -> Problem {
        let text = format!(
            "name = \"m\"\n[system]\nstate = [\"x1\", \"x2\"]\ndisturbance = {{ w = [0.2, 0.4] }}\n\
             map = [\"0.5*x1 + w*x2\", \"0.5*x2\"]\n[domain]\nlearn = [[-1, 1], [-1, 1]]\n{extra}"
        );
        Problem::from_str(&text, "m.toml").unwrap()
    }

    /// The paper's sizes fit in a gigabyte; a horizon, a trajectory count or a network that
    /// cannot is refused at its line, with the key, the bytes and the bytes available.
    #[test]
    fn sizes_that_cannot_fit_are_refused_at_their_line() {
        let gb = 1usize << 30;
        assert_eq!(check_against(&problem(""), gb), Ok(()));
        let err = check_against(&problem("[value]\nhorizon = 1000000000000\n"), 16 * gb).unwrap_err();
        assert!(err.starts_with("m.toml:9: the value data needs about "), "{err}");
        assert!(err.contains("[value] horizon = 1000000000000") && err.contains("17.2 GB available"), "{err}");
        let err = check_against(&problem("[value]\ntrajectories = 1000000\n"), 2 * gb).unwrap_err();
        assert!(err.starts_with("m.toml:9: the value data needs about 4.") && err.contains("trajectories"), "{err}");
        let err = check_against(&problem("[train]\nhidden = [100000000, 100000000]\n"), 16 * gb).unwrap_err();
        assert!(err.starts_with("m.toml:9: the training needs about ") && err.contains("hidden = [100000000"), "{err}");
        let err = check_against(&problem("[levels]\nmax_boxes = 1000000000\n"), 16 * gb).unwrap_err();
        assert!(err.starts_with("m.toml:9: a level's verification needs") && err.contains("max_boxes"), "{err}");
        // A size the file leaves at its default is named without a line.
        let mut big = problem("");
        big.doa.signals = 1 << 40;
        let err = check_against(&big, 16 * gb).unwrap_err();
        assert!(err.starts_with("m.toml: the empirical DOA needs") && err.contains("[doa] signals"), "{err}");
    }
}
