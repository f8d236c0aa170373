//! Disturbance signals π^(j): k ↦ w. One table is drawn per run from the seed and shared by
//! every initial point (paper §VI-A), so results do not depend on how points are scheduled.

use crate::problem::SignalKind;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Probability per step that a bang-bang component switches (mean dwell: 10 steps).
const BANG_BANG_SWITCH: f64 = 0.1;

/// `count` signals of `horizon` steps over the box `w_box`, laid out step-major so that the
/// lanes of one step are contiguous: `value(k, c, j)` is component `c` of signal `j` at `k`.
/// The table is padded with copies of signal 0 to a multiple of the lanes the simulation
/// runs together (a repeated trajectory changes no maximum), and written once, in place:
/// its memory is `bytes(…)` and no more.
#[derive(Clone, Debug)]
pub struct Signals {
    pub count: usize,
    pub horizon: usize,
    pub m: usize,
    data: Vec<f64>,
}

/// Component `c` of signal `j` at step `k`, drawn signal by signal (j, then k, then c in
/// order), so that a kind's random stream is the same however the table is laid out.
type Generator<'a> = Box<dyn FnMut(usize, usize, usize) -> f64 + 'a>;

impl Signals {
    /// The bytes of the table of `count` signals of `horizon` steps and `m` components,
    /// padded to a multiple of `lanes` (saturating: a size that cannot be held reads as
    /// `usize::MAX`).
    pub fn bytes(count: usize, horizon: usize, m: usize, lanes: usize) -> usize {
        let padded = count.div_ceil(lanes.max(1)).saturating_mul(lanes.max(1));
        horizon.max(1).saturating_mul(m).saturating_mul(padded).saturating_mul(std::mem::size_of::<f64>())
    }

    /// The table of `count` signals from `next`, padded to a multiple of `lanes`.
    fn from_generator(count: usize, horizon: usize, m: usize, lanes: usize, mut next: Generator) -> Self {
        let horizon = horizon.max(1);
        let padded = count.div_ceil(lanes.max(1)) * lanes.max(1);
        let mut data = vec![0.0; horizon * m * padded];
        for j in 0..count {
            for k in 0..horizon {
                for c in 0..m {
                    data[(k * m + c) * padded + j] = next(j, k, c);
                }
            }
        }
        for row in data.chunks_mut(padded.max(1)) {
            let first = row[0];
            row[count..].fill(first);
        }
        Signals { count: padded, horizon, m, data }
    }

    /// Signals of one kind (paper §VI-A uses `Uniform`), padded to a multiple of `lanes`.
    pub fn generate(
        kind: SignalKind,
        w_box: &[[f64; 2]],
        count: usize,
        horizon: usize,
        seed: u64,
        lanes: usize,
    ) -> Self {
        let next = match kind {
            SignalKind::Mixed => mixed(w_box, count, seed),
            _ => generator(kind, w_box, seed),
        };
        Signals::from_generator(count, horizon, w_box.len(), lanes, next)
    }

    /// Component `c` of signal `j` at step `k` (the last step repeats past the horizon).
    #[inline]
    pub fn value(&self, k: usize, c: usize, j: usize) -> f64 {
        let k = k.min(self.horizon - 1);
        self.data[(k * self.m + c) * self.count + j]
    }

    /// The lanes of component `c` at step `k`.
    #[inline]
    pub fn lanes(&self, k: usize, c: usize) -> &[f64] {
        let k = k.min(self.horizon - 1);
        let start = (k * self.m + c) * self.count;
        &self.data[start..start + self.count]
    }
}

/// The generator of one plain kind (not `Mixed`), its random stream from `seed`.
fn generator(kind: SignalKind, w_box: &[[f64; 2]], seed: u64) -> Generator<'_> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    match kind {
        SignalKind::Uniform => Box::new(move |_, _, c| uniform(&mut rng, w_box[c])),
        SignalKind::Vertex => Box::new(move |j, _, c| vertex(w_box, j, c)),
        SignalKind::BangBang => {
            let mut level = vec![false; w_box.len()];
            Box::new(move |_, k, c| {
                let switch = if k == 0 { rng.gen_bool(0.5) } else { rng.gen_bool(BANG_BANG_SWITCH) };
                level[c] ^= switch;
                if level[c] {
                    w_box[c][1]
                } else {
                    w_box[c][0]
                }
            })
        }
        SignalKind::Mixed => unreachable!("a mixed table is made of the plain kinds"),
    }
}

/// The empirical-DOA mix: every vertex held constant (up to a quarter of the signals),
/// then half of the rest i.i.d. uniform and half random bang-bang, each part numbered from
/// 0 with its own random stream.
fn mixed(w_box: &[[f64; 2]], count: usize, seed: u64) -> Generator<'_> {
    let m = w_box.len();
    let vertices = (1usize << m.min(20)).min((count / 4).max(1));
    let uniform = (count - vertices.min(count)) / 2;
    let mut parts = [
        (0, generator(SignalKind::Vertex, w_box, seed)),
        (vertices, generator(SignalKind::Uniform, w_box, seed ^ 0x9e37_79b9)),
        (vertices + uniform, generator(SignalKind::BangBang, w_box, seed ^ 0x7f4a_7c15)),
    ];
    Box::new(move |j, k, c| {
        let (start, next) = parts.iter_mut().rev().find(|(start, _)| j >= *start).expect("part 0 starts at 0");
        next(j - *start, k, c)
    })
}

fn uniform(rng: &mut Xoshiro256PlusPlus, [lo, hi]: [f64; 2]) -> f64 {
    if lo == hi {
        lo
    } else {
        rng.gen_range(lo..=hi)
    }
}

fn vertex(w_box: &[[f64; 2]], j: usize, c: usize) -> f64 {
    let bit = (j >> c.min(63)) & 1;
    w_box[c][bit]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signals_stay_in_the_box_and_vertices_are_extreme() {
        let w = [[0.25, 0.75], [-1.0, 2.0]];
        for kind in [SignalKind::Uniform, SignalKind::Vertex, SignalKind::BangBang] {
            let s = Signals::generate(kind, &w, 9, 50, 3, 1);
            for k in 0..50 {
                for (c, [lo, hi]) in w.iter().enumerate() {
                    for j in 0..9 {
                        let v = s.value(k, c, j);
                        assert!(*lo <= v && v <= *hi);
                        if kind != SignalKind::Uniform {
                            assert!(v == *lo || v == *hi);
                        }
                    }
                }
            }
        }
        let s = Signals::generate(SignalKind::Mixed, &w, 16, 10, 1, 1);
        let corners: Vec<(f64, f64)> = (0..4).map(|j| (s.value(0, 0, j), s.value(0, 1, j))).collect();
        assert_eq!(corners, vec![(0.25, -1.0), (0.75, -1.0), (0.25, 2.0), (0.75, 2.0)]);
    }

    /// Padding to the lanes repeats signal 0 and keeps the others; the table holds exactly
    /// `bytes` bytes, an estimate that saturates instead of wrapping.
    #[test]
    fn padding_repeats_signal_zero_and_the_size_is_known() {
        let w = [[0.25, 0.75]];
        let plain = Signals::generate(SignalKind::Mixed, &w, 13, 20, 5, 1);
        let padded = Signals::generate(SignalKind::Mixed, &w, 13, 20, 5, 8);
        assert_eq!((plain.count, padded.count), (13, 16));
        for k in 0..20 {
            for j in 0..16 {
                assert_eq!(padded.value(k, 0, j), plain.value(k, 0, if j < 13 { j } else { 0 }));
            }
        }
        assert_eq!(padded.data.len() * 8, Signals::bytes(13, 20, 1, 8));
        assert_eq!(Signals::bytes(1_000_000, 1_000_000_000_000, 3, 8), usize::MAX);
    }
}
