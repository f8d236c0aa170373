//! Disturbance signals π^(j): k ↦ w. One table is drawn per run from the seed and shared by
//! every initial point (seed §VI-A), so results do not depend on how points are scheduled.

use crate::problem::SignalKind;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Probability per step that a bang-bang component switches (mean dwell: 10 steps).
const BANG_BANG_SWITCH: f64 = 0.1;

/// `count` signals of `horizon` steps over the box `w_box`, laid out step-major so that the
/// lanes of one step are contiguous: `value(k, c, j)` is component `c` of signal `j` at `k`.
#[derive(Clone, Debug)]
pub struct Signals {
    pub count: usize,
    pub horizon: usize,
    pub m: usize,
    data: Vec<f64>,
}

impl Signals {
    fn from_fn(count: usize, horizon: usize, m: usize, mut f: impl FnMut(usize, usize, usize) -> f64) -> Self {
        let horizon = horizon.max(1);
        let mut data = vec![0.0; horizon * m * count];
        // Signal-major generation keeps each signal's random stream in one piece.
        for j in 0..count {
            for k in 0..horizon {
                for c in 0..m {
                    data[(k * m + c) * count + j] = f(j, k, c);
                }
            }
        }
        Signals { count, horizon, m, data }
    }

    /// Signals of one kind (seed §VI-A uses `Uniform`).
    pub fn generate(kind: SignalKind, w_box: &[[f64; 2]], count: usize, horizon: usize, seed: u64) -> Self {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let m = w_box.len();
        match kind {
            SignalKind::Mixed => Signals::mixed(w_box, count, horizon, seed),
            SignalKind::Uniform => Signals::from_fn(count, horizon, m, |_, _, c| uniform(&mut rng, w_box[c])),
            SignalKind::Vertex => Signals::from_fn(count, horizon, m, |j, _, c| vertex(w_box, j, c)),
            SignalKind::BangBang => {
                let mut level = vec![false; m];
                Signals::from_fn(count, horizon, m, |_, k, c| {
                    let switch = if k == 0 { rng.gen_bool(0.5) } else { rng.gen_bool(BANG_BANG_SWITCH) };
                    level[c] ^= switch;
                    if level[c] {
                        w_box[c][1]
                    } else {
                        w_box[c][0]
                    }
                })
            }
        }
    }

    /// The empirical-DOA mix: every vertex held constant (up to a quarter of the signals),
    /// then half of the rest i.i.d. uniform and half random bang-bang.
    pub fn mixed(w_box: &[[f64; 2]], count: usize, horizon: usize, seed: u64) -> Self {
        let m = w_box.len();
        let vertices = (1usize << m.min(20)).min((count / 4).max(1));
        let uniform = (count - vertices) / 2;
        let parts = [
            Signals::generate(SignalKind::Vertex, w_box, vertices, horizon, seed),
            Signals::generate(SignalKind::Uniform, w_box, uniform, horizon, seed ^ 0x9e37_79b9),
            Signals::generate(SignalKind::BangBang, w_box, count - vertices - uniform, horizon, seed ^ 0x7f4a_7c15),
        ];
        let mut offsets = Vec::new();
        for (p, part) in parts.iter().enumerate() {
            offsets.extend((0..part.count).map(|j| (p, j)));
        }
        Signals::from_fn(count, horizon, m, |j, k, c| {
            let (p, jj) = offsets[j];
            parts[p].value(k, c, jj)
        })
    }

    /// The same signals plus copies of signal 0 up to a multiple of `lanes`.
    pub fn pad_to_multiple(self, lanes: usize) -> Signals {
        let count = self.count.div_ceil(lanes) * lanes;
        if count == self.count {
            return self;
        }
        Signals::from_fn(count, self.horizon, self.m, |j, k, c| self.value(k, c, if j < self.count { j } else { 0 }))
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
            let s = Signals::generate(kind, &w, 9, 50, 3);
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
        let s = Signals::mixed(&w, 16, 10, 1);
        let corners: Vec<(f64, f64)> = (0..4).map(|j| (s.value(0, 0, j), s.value(0, 1, j))).collect();
        assert_eq!(corners, vec![(0.25, -1.0), (0.75, -1.0), (0.25, 2.0), (0.75, 2.0)]);
    }
}
