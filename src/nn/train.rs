//! Physics-informed training of ω̃ (paper §VI-B, eq. (lossV)): the loss
//! `λ_d·L_d + λ_pi·L_pi` on fixed samples, its exact gradient by batched backpropagation, and
//! Adam followed by L-BFGS.
//!
//! Samples are processed in blocks of `BLOCK`, feature-major so that the inner loops run
//! over the samples of a block (they vectorise). Blocks are independent jobs run in
//! parallel; their sums are added in block order, so the loss, the gradient and hence the
//! whole optimisation are bit-identical for any thread count.

use super::{Layer, Mlp};
use crate::num::fast::{with_fma, Kernel};
use rayon::prelude::*;
use std::time::Instant;

/// Samples per block.
const BLOCK: usize = 64;

/// The widths of an MLP (inputs, hidden…, 1) and its flat parameter layout: layer by
/// layer, the weights row-major (out × in), then the biases.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    pub widths: Vec<usize>,
}

impl Shape {
    pub fn of(net: &Mlp) -> Shape {
        let mut widths = vec![net.inputs()];
        widths.extend(net.layers.iter().map(|l| l.bias.len()));
        Shape { widths }
    }

    fn layers(&self) -> usize {
        self.widths.len() - 1
    }

    pub fn n_params(&self) -> usize {
        self.widths.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    /// (weights, biases) of layer `l` within θ.
    fn layer<'a>(&self, theta: &'a [f64], l: usize) -> (&'a [f64], &'a [f64]) {
        let start = self.layer_offset(l);
        let (fin, fout) = (self.widths[l], self.widths[l + 1]);
        let w = &theta[start..start + fin * fout];
        (w, &theta[start + fin * fout..start + fin * fout + fout])
    }

    /// Where layer `l`'s parameters start in θ.
    fn layer_offset(&self, l: usize) -> usize {
        self.widths[..=l].windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    pub fn to_mlp(&self, theta: &[f64]) -> Mlp {
        let layers = (0..self.layers())
            .map(|l| {
                let (w, b) = self.layer(theta, l);
                Layer::new(w.chunks(self.widths[l]).map(|r| r.to_vec()).collect(), b.to_vec())
            })
            .collect();
        Mlp { activation: crate::nn::Activation::Tanh, layers }
    }
}

/// θ of a network, in `Shape`'s layout.
pub fn parameters(net: &Mlp) -> Vec<f64> {
    net.layers.iter().flat_map(|l| l.weight.iter().flatten().chain(&l.bias).copied()).collect()
}

/// One block's activations, feature-major: unit `u` of layer `l` for sample `s` at
/// `acts[l][u·BLOCK + s]` (layer 0 is the input); plus backpropagation scratch.
struct Scratch {
    acts: Vec<Vec<f64>>,
    delta: Vec<f64>,
    delta_prev: Vec<f64>,
}

impl Scratch {
    fn new(shape: &Shape) -> Scratch {
        let widest = *shape.widths.iter().max().expect("widths");
        Scratch {
            acts: shape.widths.iter().map(|w| vec![0.0; w * BLOCK]).collect(),
            delta: vec![0.0; widest * BLOCK],
            delta_prev: vec![0.0; widest * BLOCK],
        }
    }

    /// The network on up to `BLOCK` input rows (row-major); missing rows are zeros.
    /// Returns the outputs (`BLOCK` of them).
    #[inline(always)]
    fn forward(&mut self, shape: &Shape, theta: &[f64], rows: &[f64]) -> &[f64] {
        let fin0 = shape.widths[0];
        let input = &mut self.acts[0];
        input.fill(0.0);
        for (s, row) in rows.chunks(fin0).enumerate() {
            for (i, &v) in row.iter().enumerate() {
                input[index(i, BLOCK, s)] = v;
            }
        }
        for l in 0..shape.layers() {
            let (w, b) = shape.layer(theta, l);
            let fin = shape.widths[l];
            let (before, after) = self.acts.split_at_mut(l + 1);
            let (prev, next) = (&before[l], &mut after[0]);
            let fout = shape.widths[l + 1];
            combine(next, fout, prev, fin, |o| b[o], |o, i| w[index(o, fin, i)]);
            if l + 1 < shape.layers() {
                // Plain loops, not `for_each` closures, throughout the kernels: a closure that
                // is not inlined leaves `with_fma`'s processor features behind, and its
                // `mul_add` becomes a call (overflow checks tipped the inliner: 7× slower).
                for z in next.iter_mut() {
                    *z = crate::num::fast::tanh(*z);
                }
            }
        }
        self.acts.last().expect("output layer")
    }

    /// Add Σ_s seeds[s]·∂y_s/∂θ to `grad`, for the block last passed to `forward`.
    #[inline(always)]
    fn backward(&mut self, shape: &Shape, theta: &[f64], seeds: &[f64], grad: &mut [f64]) {
        self.delta[..BLOCK].copy_from_slice(seeds);
        for l in (0..shape.layers()).rev() {
            let (w, _) = shape.layer(theta, l);
            let (fin, fout) = (shape.widths[l], shape.widths[l + 1]);
            let off = shape.layer_offset(l);
            let a = &self.acts[l];
            outer_products(&mut grad[off..off + fin * fout], &self.delta, fout, a, fin);
            for o in 0..fout {
                grad[off + fin * fout + o] += sum(&self.delta[o * BLOCK..(o + 1) * BLOCK]);
            }
            if l == 0 {
                break;
            }
            // δ_prev[i] = (1 − a_i²) · Σ_o w_oi δ_o.
            let prev = &mut self.delta_prev[..fin * BLOCK];
            combine(prev, fin, &self.delta, fout, |_| 0.0, |i, o| w[index(o, fin, i)]);
            for (p, a) in prev.iter_mut().zip(a.iter()) {
                *p *= 1.0 - a * a;
            }
            std::mem::swap(&mut self.delta, &mut self.delta_prev);
        }
    }
}

/// Samples per chunk: the kernels' innermost loops run over eight samples (one AVX-512 vector).
const LANES: usize = 8;

/// `row · stride + column`, the kernels' index into a row-major table, in arithmetic that
/// is not overflow-checked: the checks of the release build kept these loops from being
/// vectorised (a pass took 1.8× as long), and the index is checked anyway, by the slice
/// it reads (the tables' sizes are bounded where the problem file is loaded).
#[inline(always)]
fn index(row: usize, stride: usize, column: usize) -> usize {
    row.wrapping_mul(stride).wrapping_add(column)
}

/// The `LANES` samples of chunk `c` of a unit's row (`BLOCK` samples) in `rows`.
#[inline(always)]
fn chunk(rows: &[f64], unit: usize, c: usize) -> &[f64; LANES] {
    let start = index(unit, BLOCK, index(c, LANES, 0));
    rows[start..start.wrapping_add(LANES)].try_into().expect("a whole chunk")
}

/// out[r] = init(r) + Σ_k coeff(r, k) · x[k] for `rows` output rows and `terms` input rows
/// of a block (each row `BLOCK` samples), the terms added in order k = 0, 1, …: a layer's
/// pre-activations (coeff = W) and backpropagation through it (coeff = Wᵀ). Four output
/// rows and two chunks of samples at a time (fewer rows at the end), so that eight
/// independent sums stay in registers and each input chunk is loaded once per four rows.
#[inline(always)]
fn combine(
    out: &mut [f64],
    rows: usize,
    x: &[f64],
    terms: usize,
    init: impl Fn(usize) -> f64,
    coeff: impl Fn(usize, usize) -> f64,
) {
    let mut r = 0;
    while r < rows {
        r += match rows - r {
            1 => combine_rows::<1>(out, r, x, terms, &init, &coeff),
            2 | 3 => combine_rows::<2>(out, r, x, terms, &init, &coeff),
            _ => combine_rows::<4>(out, r, x, terms, &init, &coeff),
        };
    }
}

/// `combine` for output rows `r0 .. r0 + R`; returns R.
#[inline(always)]
fn combine_rows<const R: usize>(
    out: &mut [f64],
    r0: usize,
    x: &[f64],
    terms: usize,
    init: &impl Fn(usize) -> f64,
    coeff: &impl Fn(usize, usize) -> f64,
) -> usize {
    for c in (0..BLOCK / LANES).step_by(2) {
        let mut acc = [[[0.0; LANES]; 2]; R];
        for (q, a) in acc.iter_mut().enumerate() {
            *a = [[init(r0.wrapping_add(q)); LANES]; 2];
        }
        for k in 0..terms {
            let xs = [chunk(x, k, c), chunk(x, k, c.wrapping_add(1))];
            for (q, a) in acc.iter_mut().enumerate() {
                let w = coeff(r0.wrapping_add(q), k);
                for (h, xs) in xs.iter().enumerate() {
                    for l in 0..LANES {
                        a[h][l] = w.mul_add(xs[l], a[h][l]);
                    }
                }
            }
        }
        for (q, a) in acc.iter().enumerate() {
            let start = index(r0 + q, BLOCK, c * LANES);
            out[start..start + LANES].copy_from_slice(&a[0]);
            out[start + LANES..start + 2 * LANES].copy_from_slice(&a[1]);
        }
    }
    R
}

/// grad[o·fin + i] += Σ_s d[o][s] · a[i][s] over a block: per weight, eight lane sums over
/// the chunks, then the lanes added in order (fixed, so deterministic). Two rows of `d` by
/// four of `a` at a time (the last row repeated where a count does not divide), so that
/// eight independent sums stay in registers and every chunk loaded serves several products.
#[inline(always)]
fn outer_products(grad: &mut [f64], d: &[f64], fout: usize, a: &[f64], fin: usize) {
    for o in (0..fout).step_by(2) {
        let o1 = (o + 1).min(fout - 1);
        for i in (0..fin).step_by(4) {
            let is = [i, (i + 1).min(fin - 1), (i + 2).min(fin - 1), (i + 3).min(fin - 1)];
            let mut s0 = [[0.0; LANES]; 4];
            let mut s1 = [[0.0; LANES]; 4];
            for c in 0..BLOCK / LANES {
                let (d0, d1) = (chunk(d, o, c), chunk(d, o1, c));
                for q in 0..4 {
                    let x = chunk(a, is[q], c);
                    for l in 0..LANES {
                        s0[q][l] = d0[l].mul_add(x[l], s0[q][l]);
                        s1[q][l] = d1[l].mul_add(x[l], s1[q][l]);
                    }
                }
            }
            for q in 0..(fin - i).min(4) {
                grad[index(o, fin, is[q])] += s0[q].iter().sum::<f64>();
                if o1 > o {
                    grad[index(o1, fin, is[q])] += s1[q].iter().sum::<f64>();
                }
            }
        }
    }
}

/// Σ a·b (the optimisers' inner products; either factor may be the f32 copy of an L-BFGS
/// pair, widened exactly) in eight interleaved partial sums of fused multiply-adds, then
/// those in order: eight times the throughput of one running sum, whose additions wait on
/// each other.
#[inline(always)]
fn dot<A: Copy + Into<f64>, B: Copy + Into<f64>>(a: &[A], b: &[B]) -> f64 {
    let mut acc = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    for (k, (&x, &y)) in ca.remainder().iter().zip(cb.remainder()).enumerate() {
        acc[k] = x.into().mul_add(y.into(), acc[k]);
    }
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] = x[k].into().mul_add(y[k].into(), acc[k]);
        }
    }
    acc.iter().sum()
}

#[inline(always)]
fn sum(a: &[f64]) -> f64 {
    let mut acc = [0.0; 8];
    for c in a.chunks_exact(8) {
        for k in 0..8 {
            acc[k] += c[k];
        }
    }
    acc.iter().sum()
}

/// The Zubov residual of paper §VI-B: ω̃(T{x}) − ω̃(T F{x}) − ξ(x)·(1 − ω̃(T F{x})); zero for
/// the exact W by eq. (ZubovEqn1).
pub fn zubov_residual(at_x: f64, at_image: f64, xi: f64) -> f64 {
    at_x - at_image - xi * (1.0 - at_image)
}

/// The monotonicity residual: how far ω̃ at a point of an image exceeds ω̃ at the image,
/// max(0, ω̃(T{f(x, w)}) − ω̃(T F{x})); zero for the exact W, which is monotone under set
/// inclusion ({f(x, w)} ⊆ F({x})).
pub fn monotonicity_residual(at_point: f64, at_image: f64) -> f64 {
    (at_point - at_image).max(0.0)
}

/// The samples of eq. (lossV), embedded: rows of length `dim`, row-major.
#[derive(Clone, Debug, Default)]
pub struct Samples {
    pub dim: usize,
    /// T({z_d}) and W̃_Ns(z_d).
    pub data: Vec<f64>,
    pub targets: Vec<f64>,
    /// T({z_pi}), T(F({z_pi})) and ξ(z_pi).
    pub singletons: Vec<f64>,
    pub images: Vec<f64>,
    pub xi: Vec<f64>,
    /// T({f(z_pi, w)}) for a point f(z_pi, w) of the images of the first collocation points
    /// (all, some or none: empty where the monotonicity term is off).
    pub points: Vec<f64>,
}

impl Samples {
    /// How many collocation points have an image point.
    pub fn image_points(&self) -> usize {
        self.points.len().checked_div(self.dim).unwrap_or(0)
    }
}

/// An affine change of the inputs, u = (t − centre)/scale per feature, that puts the states
/// on a unit scale for training, and the extents of an embedded set (a box's radii) on
/// their states' scales; `fold` moves it into the first layer afterwards.
#[derive(Clone, Debug)]
pub struct Normalisation {
    pub centre: Vec<f64>,
    pub scale: Vec<f64>,
}

impl Normalisation {
    /// Centre and half-range of each feature over every row of `samples`, except that a
    /// feature in the coordinate of another (`states[k] != k`: an extent of the embedded
    /// set along that state's axis, such as a box's radius) is not shifted and is scaled as
    /// that state is.
    ///
    /// Why: the value functions are defined on compact sets under the Hausdorff distance
    /// (paper §II, §V), in which a radius is a length in its state's units. Scaled to [−1, 1] by its
    /// own range (radii ≤ 7.5e-4 on the rational example) it made the network about 10³
    /// times as sensitive to a box's radius as to its centre, so that the Zubov residual at
    /// the thin images F({x}) could be met through the radius instead of through the change
    /// of ω_nn along the flow, which is what the verifier needs.
    pub fn of(samples: &Samples, states: &[usize]) -> Normalisation {
        let mut n = Normalisation::of_each(samples);
        for (k, &i) in states.iter().enumerate().filter(|&(k, &i)| i != k) {
            n.centre[k] = 0.0;
            n.scale[k] = n.scale[i];
        }
        n
    }

    /// Centre and half-range of each feature over every row of `samples`.
    fn of_each(samples: &Samples) -> Normalisation {
        let dim = samples.dim;
        let mut lo = vec![f64::INFINITY; dim];
        let mut hi = vec![f64::NEG_INFINITY; dim];
        let tables = [&samples.data, &samples.singletons, &samples.images, &samples.points];
        for row in tables.iter().flat_map(|t| t.chunks(dim)) {
            for (i, &v) in row.iter().enumerate() {
                lo[i] = lo[i].min(v);
                hi[i] = hi[i].max(v);
            }
        }
        let centre = lo.iter().zip(&hi).map(|(a, b)| if a.is_finite() { 0.5 * (a + b) } else { 0.0 }).collect();
        let scale = lo.iter().zip(&hi).map(|(a, b)| if b > a { 0.5 * (b - a) } else { 1.0 }).collect();
        Normalisation { centre, scale }
    }

    pub fn apply(&self, samples: &Samples) -> Samples {
        let map = |rows: &[f64]| -> Vec<f64> {
            rows.chunks(samples.dim)
                .flat_map(|r| r.iter().enumerate().map(|(i, v)| (v - self.centre[i]) / self.scale[i]))
                .collect()
        };
        Samples {
            data: map(&samples.data),
            singletons: map(&samples.singletons),
            images: map(&samples.images),
            points: map(&samples.points),
            ..samples.clone()
        }
    }

    /// The network on normalised inputs that equals `net` on raw ones (up to rounding), the
    /// inverse of `fold`: W = W' · scale (per column), b = b' + W'·centre.
    pub fn unfold(&self, net: &Mlp) -> Mlp {
        let mut out = net.clone();
        let first = &mut out.layers[0];
        for (row, b) in first.weight.iter_mut().zip(first.bias.iter_mut()) {
            for (i, w) in row.iter_mut().enumerate() {
                *b += *w * self.centre[i];
                *w *= self.scale[i];
            }
        }
        out
    }

    /// The network on raw inputs that equals `net` on normalised ones (up to rounding):
    /// W' = W / scale (per column), b' = b − W'·centre.
    pub fn fold(&self, net: &Mlp) -> Mlp {
        let mut out = net.clone();
        let first = &mut out.layers[0];
        for (row, b) in first.weight.iter_mut().zip(first.bias.iter_mut()) {
            for (i, w) in row.iter_mut().enumerate() {
                *w /= self.scale[i];
                *b -= *w * self.centre[i];
            }
        }
        out
    }
}

/// λ_d, λ_pi and λ_m (the monotonicity term's; 0 gives the paper's loss).
#[derive(Clone, Copy, Debug)]
pub struct Weights {
    pub data: f64,
    pub physics: f64,
    pub monotone: f64,
}

/// The loss and its terms (each a mean of squares, before weighting).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Loss {
    pub total: f64,
    pub data: f64,
    pub physics: f64,
    pub monotone: f64,
}

/// One block's sums of squared residuals per term, and its gradient contribution.
struct BlockSums {
    data: f64,
    physics: f64,
    monotone: f64,
    grad: Vec<f64>,
}

/// One block of work: data rows, or physics rows (a singleton and its image each).
#[derive(Clone, Copy)]
enum Job {
    Data(usize),
    Physics(usize),
}

/// The loss (lossV) on fixed samples.
pub struct Objective<'a> {
    pub shape: &'a Shape,
    pub samples: &'a Samples,
    pub weights: Weights,
}

impl Objective<'_> {
    /// The loss at θ and its gradient (into `grad`).
    pub fn evaluate(&self, theta: &[f64], grad: &mut [f64]) -> Loss {
        let s = self.samples;
        let (n_d, n_pi) = (s.targets.len(), s.xi.len());
        let jobs: Vec<Job> =
            (0..n_d.div_ceil(BLOCK)).map(Job::Data).chain((0..n_pi.div_ceil(BLOCK)).map(Job::Physics)).collect();
        let parts: Vec<BlockSums> = jobs
            .par_iter()
            .map_init(|| Scratch::three(self.shape), |scratch, &job| self.dispatch(scratch, theta, job))
            .collect();
        grad.fill(0.0);
        let (mut sum_d, mut sum_pi, mut sum_m) = (0.0, 0.0, 0.0);
        for part in parts {
            sum_d += part.data;
            sum_pi += part.physics;
            sum_m += part.monotone;
            grad.iter_mut().zip(&part.grad).for_each(|(a, b)| *a += b);
        }
        let mean = |sum: f64, n: usize| if n > 0 { sum / n as f64 } else { 0.0 };
        let (data, physics, monotone) = (mean(sum_d, n_d), mean(sum_pi, n_pi), mean(sum_m, s.image_points()));
        let w = self.weights;
        Loss { total: w.data * data + w.physics * physics + w.monotone * monotone, data, physics, monotone }
    }

    /// `job`, compiled for fused multiply-add and the widest vectors the processor has.
    fn dispatch(&self, scratch: &mut Scratches, theta: &[f64], job: Job) -> BlockSums {
        with_fma(BlockJob { objective: self, scratch, theta, job })
    }

    /// The block's sums and gradient. A physics block keeps the singletons' activations in
    /// `scratch[0]`, the images' in `scratch[1]` and the image points' in `scratch[2]`.
    #[inline(always)]
    fn job(&self, scratch: &mut Scratches, theta: &[f64], job: Job) -> BlockSums {
        let s = self.samples;
        let dim = s.dim;
        let mut grad = vec![0.0; self.shape.n_params()];
        match job {
            Job::Data(k) => {
                let len = BLOCK.min(s.targets.len() - k * BLOCK);
                let y = scratch[0].forward(self.shape, theta, block_rows(&s.data, dim, k, len));
                let scale = 2.0 * self.weights.data / s.targets.len() as f64;
                let mut seeds = [0.0; BLOCK];
                let mut total = 0.0;
                for (j, &t) in s.targets[k * BLOCK..k * BLOCK + len].iter().enumerate() {
                    let r = y[j] - t;
                    total += r * r;
                    seeds[j] = scale * r;
                }
                scratch[0].backward(self.shape, theta, &seeds, &mut grad);
                BlockSums { data: total, physics: 0.0, monotone: 0.0, grad }
            }
            Job::Physics(k) => {
                let len = BLOCK.min(s.xi.len() - k * BLOCK);
                // The image points cover the first collocation points only (`Samples::points`).
                let n_m = s.image_points();
                let len_m = n_m.saturating_sub(k * BLOCK).min(len);
                let used = if len_m > 0 { 3 } else { 2 };
                let tables = [(&s.singletons, len), (&s.images, len), (&s.points, len_m)];
                // One call site for the passes of all tables: the kernels are inlined once.
                for (sc, (table, rows)) in scratch.iter_mut().zip(tables).take(used) {
                    sc.forward(self.shape, theta, block_rows(table, dim, k, rows));
                }
                let [at_x, at_image, at_point] = scratch.each_ref().map(Scratch::outputs);
                let scale = 2.0 * self.weights.physics / s.xi.len() as f64;
                let m_scale = 2.0 * self.weights.monotone / n_m.max(1) as f64;
                let mut seeds = [[0.0; BLOCK]; 3];
                let (mut physics, mut monotone) = (0.0, 0.0);
                for (j, &xi) in s.xi[k * BLOCK..k * BLOCK + len].iter().enumerate() {
                    let r = zubov_residual(at_x[j], at_image[j], xi);
                    physics += r * r;
                    seeds[0][j] = scale * r;
                    seeds[1][j] = -scale * r * (1.0 - xi);
                    if j < len_m {
                        let h = monotonicity_residual(at_point[j], at_image[j]);
                        monotone += h * h;
                        seeds[2][j] = m_scale * h;
                        seeds[1][j] -= m_scale * h;
                    }
                }
                for (sc, seeds) in scratch.iter_mut().zip(&seeds).take(used) {
                    sc.backward(self.shape, theta, seeds, &mut grad);
                }
                BlockSums { data: 0.0, physics, monotone, grad }
            }
        }
    }
}

/// One scratch per table of a physics block: singletons, images and image points.
type Scratches = [Scratch; 3];

impl Scratch {
    /// The last forward pass's outputs, by value so that the scratch can be reused.
    fn outputs(&self) -> [f64; BLOCK] {
        self.acts.last().expect("output layer")[..BLOCK].try_into().expect("a block of outputs")
    }

    fn three(shape: &Shape) -> Scratches {
        [Scratch::new(shape), Scratch::new(shape), Scratch::new(shape)]
    }
}

/// One call of `Objective::job`, for `with_fma`.
struct BlockJob<'a, 'b> {
    objective: &'a Objective<'b>,
    scratch: &'a mut Scratches,
    theta: &'a [f64],
    job: Job,
}

impl Kernel for BlockJob<'_, '_> {
    type Output = BlockSums;
    #[inline(always)]
    fn run(self) -> Self::Output {
        self.objective.job(self.scratch, self.theta, self.job)
    }
}

/// Rows `k·BLOCK .. k·BLOCK + len` of a row-major table with `dim` columns.
fn block_rows(table: &[f64], dim: usize, k: usize, len: usize) -> &[f64] {
    &table[k * BLOCK * dim..(k * BLOCK + len) * dim]
}

/// How long and how hard to optimise.
#[derive(Clone, Debug)]
pub struct Schedule {
    /// Adam epochs (full batch), learning rate decaying geometrically from `lr` to `lr/100`.
    pub adam_epochs: usize,
    pub lr: f64,
    /// L-BFGS iterations after Adam, with `memory` correction pairs.
    pub lbfgs_iterations: usize,
    pub memory: usize,
    /// Early stop: a phase ends when its best loss improved by less than `plateau_ratio`
    /// (relative) over the last `plateau_window` iterations.
    pub plateau_window: usize,
    pub plateau_ratio: f64,
    /// Wall-clock budget for both phases, seconds.
    pub time_limit: f64,
}

impl Default for Schedule {
    fn default() -> Self {
        Schedule {
            adam_epochs: 100,
            lr: 1e-2,
            lbfgs_iterations: 20_000,
            memory: 50,
            plateau_window: 500,
            plateau_ratio: 1e-3,
            time_limit: 600.0,
        }
    }
}

/// One point of the loss curve.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct CurvePoint {
    pub iteration: usize,
    pub optimiser: &'static str,
    pub loss: Loss,
    pub seconds: f64,
}

/// What an optimisation did.
#[derive(Clone, Debug)]
pub struct Optimised {
    pub theta: Vec<f64>,
    pub loss: Loss,
    pub curve: Vec<CurvePoint>,
    pub adam_epochs: usize,
    pub lbfgs_iterations: usize,
    /// Loss and gradient evaluations (the unit of work: one pass over all samples).
    pub evaluations: usize,
    pub seconds: f64,
    pub stopped_by: &'static str,
}

/// Tracks the best loss of a phase and says when it has stopped improving.
struct Plateau {
    history: Vec<f64>,
    window: usize,
    ratio: f64,
}

impl Plateau {
    fn new(schedule: &Schedule) -> Plateau {
        Plateau { history: Vec::new(), window: schedule.plateau_window, ratio: schedule.plateau_ratio }
    }

    /// Record this iteration's loss; true when the phase should stop.
    fn reached(&mut self, loss: f64) -> bool {
        let best = self.history.last().map_or(loss, |&b| b.min(loss));
        self.history.push(best);
        let k = self.history.len();
        k > self.window && best > (1.0 - self.ratio) * self.history[k - 1 - self.window]
    }
}

/// Adam, then L-BFGS, from θ; `on_step` sees every curve point (for progress).
pub fn optimise(
    objective: &Objective,
    theta: Vec<f64>,
    schedule: &Schedule,
    on_step: &mut dyn FnMut(&CurvePoint),
) -> Optimised {
    let start = Instant::now();
    let mut run = Run { objective, start, curve: Vec::new(), evaluations: 0, on_step };
    let mut theta = theta;
    let mut grad = vec![0.0; theta.len()];
    let adam_epochs = run.adam(&mut theta, &mut grad, schedule);
    let (lbfgs_iterations, stopped_by) =
        if run.out_of_time(schedule) { (0, "time limit") } else { run.lbfgs(&mut theta, &mut grad, schedule) };
    let loss = objective.evaluate(&theta, &mut grad);
    Optimised {
        theta,
        loss,
        curve: run.curve,
        adam_epochs,
        lbfgs_iterations,
        evaluations: run.evaluations + 1,
        seconds: start.elapsed().as_secs_f64(),
        stopped_by,
    }
}

struct Run<'a, 'b> {
    objective: &'a Objective<'a>,
    start: Instant,
    curve: Vec<CurvePoint>,
    evaluations: usize,
    on_step: &'b mut dyn FnMut(&CurvePoint),
}

impl Run<'_, '_> {
    fn evaluate(&mut self, theta: &[f64], grad: &mut [f64]) -> Loss {
        self.evaluations += 1;
        self.objective.evaluate(theta, grad)
    }

    fn record(&mut self, iteration: usize, optimiser: &'static str, loss: Loss) {
        let p = CurvePoint { iteration, optimiser, loss, seconds: self.start.elapsed().as_secs_f64() };
        (self.on_step)(&p);
        self.curve.push(p);
    }

    fn out_of_time(&self, schedule: &Schedule) -> bool {
        self.start.elapsed().as_secs_f64() >= schedule.time_limit
    }

    /// Full-batch Adam; returns the epochs run.
    fn adam(&mut self, theta: &mut [f64], grad: &mut [f64], schedule: &Schedule) -> usize {
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8);
        let (mut m, mut v) = (vec![0.0; theta.len()], vec![0.0; theta.len()]);
        let mut plateau = Plateau::new(schedule);
        let epochs = schedule.adam_epochs;
        for t in 1..=epochs {
            let loss = self.evaluate(theta, grad);
            self.record(t - 1, "adam", loss);
            if plateau.reached(loss.total) || self.out_of_time(schedule) {
                return t - 1;
            }
            let lr = schedule.lr * 0.01f64.powf((t - 1) as f64 / epochs as f64);
            let (c1, c2) = (1.0 - b1.powi(t as i32), 1.0 - b2.powi(t as i32));
            for k in 0..theta.len() {
                m[k] = b1 * m[k] + (1.0 - b1) * grad[k];
                v[k] = b2 * v[k] + (1.0 - b2) * grad[k] * grad[k];
                theta[k] -= lr * (m[k] / c1) / ((v[k] / c2).sqrt() + eps);
            }
        }
        epochs
    }

    /// L-BFGS with a weak-Wolfe bisection line search; returns (iterations, why it stopped).
    fn lbfgs(&mut self, theta: &mut Vec<f64>, grad: &mut Vec<f64>, schedule: &Schedule) -> (usize, &'static str) {
        let base = self.curve.len();
        let mut memory = Memory::new(schedule.memory);
        let mut loss = self.evaluate(theta, grad);
        let mut plateau = Plateau::new(schedule);
        let mut failures = 0;
        for it in 0..schedule.lbfgs_iterations {
            self.record(base + it, "lbfgs", loss);
            if plateau.reached(loss.total) {
                return (it, "plateau");
            }
            if self.out_of_time(schedule) {
                return (it, "time limit");
            }
            let direction = memory.direction(grad);
            match self.line_search(theta, grad, loss.total, &direction) {
                Some((next, next_grad, next_loss, step)) => {
                    failures = 0;
                    let s: Vec<f64> = direction.iter().map(|d| step * d).collect();
                    let y: Vec<f64> = next_grad.iter().zip(grad.iter()).map(|(a, b)| a - b).collect();
                    memory.push(&s, &y);
                    *theta = next;
                    *grad = next_grad;
                    loss = next_loss;
                }
                None if failures == 0 && !memory.is_empty() => {
                    failures += 1;
                    memory.clear(); // retry along the steepest descent
                }
                None => return (it, "line search failed"),
            }
        }
        (schedule.lbfgs_iterations, "iteration limit")
    }

    /// A step t along `d` with sufficient decrease (c1 = 1e-4) and curvature (c2 = 0.9).
    fn line_search(
        &mut self,
        theta: &[f64],
        grad: &[f64],
        f0: f64,
        d: &[f64],
    ) -> Option<(Vec<f64>, Vec<f64>, Loss, f64)> {
        let slope0 = dot(grad, d);
        if !(slope0 < 0.0) {
            return None;
        }
        let (c1, c2) = (1e-4, 0.9);
        let (mut lo, mut hi, mut t) = (0.0, f64::INFINITY, 1.0);
        let mut g = vec![0.0; theta.len()];
        for _ in 0..30 {
            let x: Vec<f64> = theta.iter().zip(d).map(|(a, d)| a + t * d).collect();
            let loss = self.evaluate(&x, &mut g);
            let slope = dot(&g, d);
            if !(loss.total <= f0 + c1 * t * slope0) {
                hi = t;
            } else if slope < c2 * slope0 {
                lo = t;
            } else {
                return Some((x, g, loss, t));
            }
            t = if hi.is_finite() { 0.5 * (lo + hi) } else { 2.0 * lo };
        }
        None
    }
}

/// The L-BFGS correction pairs (s, y, 1/sᵀy) and the two-loop recursion. The pairs are kept
/// in f32: the recursion streams all of them twice per iteration, which at hundreds of pairs
/// costs about half as much as a pass over the samples, and f32 halves that traffic. They
/// only shape the quasi-Newton metric, and 1/sᵀy is taken from the rounded pair, so the
/// recursion is the exact L-BFGS update of the stored pairs (positive definite as ever).
struct Memory {
    pairs: std::collections::VecDeque<(Vec<f32>, Vec<f32>, f64)>,
    capacity: usize,
}

impl Memory {
    fn new(capacity: usize) -> Memory {
        Memory { pairs: Default::default(), capacity: capacity.max(1) }
    }

    fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    fn clear(&mut self) {
        self.pairs.clear();
    }

    /// Keep the pair when it has positive curvature (sᵀy > 0), as the update requires.
    fn push(&mut self, s: &[f64], y: &[f64]) {
        let narrow = |v: &[f64]| -> Vec<f32> { v.iter().map(|&x| x as f32).collect() };
        let (s, y) = (narrow(s), narrow(y));
        let sy = dot(&s, &y);
        if sy > 0.0 {
            if self.pairs.len() == self.capacity {
                self.pairs.pop_front();
            }
            self.pairs.push_back((s, y, 1.0 / sy));
        }
    }

    /// −H·g for the current inverse-Hessian approximation H (the two-loop recursion).
    fn direction(&self, g: &[f64]) -> Vec<f64> {
        with_fma(Direction { memory: self, g })
    }
}

/// One two-loop recursion, for `with_fma`: its inner products and updates stream through
/// all the pairs, the optimiser's main cost beside the passes when the memory is large.
struct Direction<'a> {
    memory: &'a Memory,
    g: &'a [f64],
}

impl Kernel for Direction<'_> {
    type Output = Vec<f64>;
    #[inline(always)]
    fn run(self) -> Vec<f64> {
        let (pairs, g) = (&self.memory.pairs, self.g);
        let mut q = g.to_vec();
        let mut alphas = Vec::with_capacity(pairs.len());
        for (s, y, rho) in pairs.iter().rev() {
            let a = rho * dot(s, &q);
            for (q, &y) in q.iter_mut().zip(y) {
                *q = (-a).mul_add(y.into(), *q);
            }
            alphas.push(a);
        }
        if let Some((s, y, _)) = pairs.back() {
            let gamma = dot(s, y) / dot(y, y);
            for q in q.iter_mut() {
                *q *= gamma;
            }
        } else {
            // No curvature yet: a small steepest-descent step, scaled to the gradient.
            let norm = dot(g, g).sqrt().max(1e-300);
            for q in q.iter_mut() {
                *q *= 1e-3 / norm;
            }
        }
        for ((s, y, rho), a) in pairs.iter().zip(alphas.iter().rev()) {
            let b = rho * dot(y, &q);
            for (q, &s) in q.iter_mut().zip(s) {
                *q = (a - b).mul_add(s.into(), *q);
            }
        }
        for q in q.iter_mut() {
            *q = -*q;
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::fit::initial_network;
    use proptest::prelude::*;

    fn block_rows_of(values: &[f64], rows: usize) -> Vec<f64> {
        (0..rows * BLOCK).map(|k| values[k % values.len()] * (1.0 + (k / values.len()) as f64 * 0.01)).collect()
    }

    proptest! {
        /// `unfold` inverts `fold`: the network continued on normalised inputs computes at
        /// normalised inputs what the folded one computes at the raw inputs (the refinement
        /// starts from it), within rounding.
        #[test]
        fn unfold_inverts_fold(
            seed in 0u64..1000,
            centre in proptest::collection::vec(-5.0f64..5.0, 3),
            scale in proptest::collection::vec(0.01f64..10.0, 3),
            raw in proptest::collection::vec(-3.0f64..3.0, 3),
        ) {
            let net = initial_network(&[3, 6, 6, 1], seed);
            let n = Normalisation { centre: centre.clone(), scale: scale.clone() };
            let folded = n.fold(&net);
            let back = n.unfold(&folded);
            let normalised: Vec<f64> = raw.iter().zip(&centre).zip(&scale).map(|((x, c), s)| (x - c) / s).collect();
            let (a, b, c) = (net.forward(&normalised), back.forward(&normalised), folded.forward(&raw));
            prop_assert!((a - b).abs() <= 1e-9 * (1.0 + a.abs()), "{} vs {}", a, b);
            prop_assert!((a - c).abs() <= 1e-9 * (1.0 + a.abs()), "{} vs {}", a, c);
        }

        /// The register-blocked kernels compute exactly (bit for bit) the plain loops they
        /// replace, for row counts that fill their register blocks and that leave a
        /// remainder: init + Σ_k c·x by fused multiply-adds in order k; and per weight the
        /// eight lane sums over the chunks, then the lanes in order.
        #[test]
        fn blocked_kernels_are_the_plain_sums(
            rows in 1usize..8,
            terms in 1usize..8,
            values in proptest::collection::vec(-3.0f64..3.0, 5..40),
        ) {
            let x = block_rows_of(&values, terms);
            let d = block_rows_of(&values[1..], rows);
            let coeff = |r: usize, k: usize| values[(r * 7 + k * 3) % values.len()];
            let mut out = vec![f64::NAN; rows * BLOCK];
            combine(&mut out, rows, &x, terms, |r| r as f64 * 0.5, coeff);
            for r in 0..rows {
                for s in 0..BLOCK {
                    let plain = (0..terms).fold(r as f64 * 0.5, |acc, k| coeff(r, k).mul_add(x[k * BLOCK + s], acc));
                    prop_assert_eq!(out[r * BLOCK + s].to_bits(), plain.to_bits());
                }
            }
            let mut grad = vec![0.25; rows * terms];
            outer_products(&mut grad, &d, rows, &x, terms);
            for o in 0..rows {
                for i in 0..terms {
                    let mut lanes = [0.0; LANES];
                    for s in 0..BLOCK {
                        lanes[s % LANES] = d[o * BLOCK + s].mul_add(x[i * BLOCK + s], lanes[s % LANES]);
                    }
                    let plain = 0.25 + lanes.iter().sum::<f64>();
                    prop_assert_eq!(grad[o * terms + i].to_bits(), plain.to_bits());
                }
            }
        }
    }

    fn samples(dim: usize, n: usize) -> Samples {
        let row = |k: usize, shift: f64| -> Vec<f64> {
            (0..dim).map(|i| ((k * 7 + i * 3) as f64 * 0.37 + shift).sin()).collect()
        };
        Samples {
            dim,
            data: (0..n).flat_map(|k| row(k, 0.0)).collect(),
            targets: (0..n).map(|k| (k as f64 * 0.11).cos() * 0.5).collect(),
            singletons: (0..n + 3).flat_map(|k| row(k, 1.0)).collect(),
            images: (0..n + 3).flat_map(|k| row(k, 2.0)).collect(),
            xi: (0..n + 3).map(|k| 0.5 + 0.4 * (k as f64).sin()).collect(),
            points: (0..n + 3).flat_map(|k| row(k, 2.5)).collect(),
        }
    }

    /// States keep their centre and half-range; an extent is not shifted and takes its
    /// state's scale, so that 0 (a point) stays 0 and a length keeps its state's units.
    #[test]
    fn extents_are_scaled_as_their_states() {
        let mut s = samples(4, 20);
        for rows in [&mut s.data, &mut s.singletons, &mut s.images, &mut s.points] {
            for row in rows.chunks_mut(4) {
                row[0] = 3.0 * row[0] + 1.0;
                row[2] = 1e-3 * row[2].abs();
                row[3] = 1e-4 * row[3].abs();
            }
        }
        let own = Normalisation::of(&s, &[0, 1, 2, 3]);
        let n = Normalisation::of(&s, &[0, 1, 0, 1]);
        assert_eq!(
            (n.centre[..2].to_vec(), n.scale[..2].to_vec()),
            (own.centre[..2].to_vec(), own.scale[..2].to_vec())
        );
        assert!(own.scale[0] > 2.0 && own.centre[0] > 0.5, "{own:?}");
        assert_eq!((n.centre[2], n.scale[2]), (0.0, own.scale[0]));
        assert_eq!((n.centre[3], n.scale[3]), (0.0, own.scale[1]));
        assert!(own.scale[2] < 1e-3 && own.centre[2] > 0.0);
    }

    /// A network of `widths` initialised from `seed`, its shape, and `n` samples of its
    /// input dimension, for the objective with the default weights.
    struct Fixture {
        net: Mlp,
        shape: Shape,
        samples: Samples,
    }

    impl Fixture {
        fn new(widths: &[usize], seed: u64, n: usize) -> Fixture {
            let net = initial_network(widths, seed);
            Fixture { shape: Shape::of(&net), samples: samples(widths[0], n), net }
        }

        /// With every term on: the points' ω̃ exceeds the images' at some rows, not at others.
        fn objective(&self) -> Objective<'_> {
            let weights = Weights { data: 0.1, physics: 1.0, monotone: 0.5 };
            Objective { shape: &self.shape, samples: &self.samples, weights }
        }
    }

    #[test]
    fn batched_forward_matches_the_generic_network() {
        let net = initial_network(&[3, 7, 5, 1], 2);
        let shape = Shape::of(&net);
        let theta = parameters(&net);
        assert_eq!(shape.to_mlp(&theta), net);
        let s = samples(3, 70);
        let mut scratch = Scratch::new(&shape);
        for k in 0..2 {
            let len = BLOCK.min(70 - k * BLOCK);
            let y = scratch.forward(&shape, &theta, &s.data[k * BLOCK * 3..(k * BLOCK + len) * 3]).to_vec();
            for (j, row) in s.data[k * BLOCK * 3..].chunks(3).take(len).enumerate() {
                assert!((y[j] - net.forward(row)).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let mut f = Fixture::new(&[3, 6, 4, 1], 9, 90); // two data and two physics blocks, partial ones too
        gradient_check(&f);
        // Image points for the first 70 of the 93 collocation points: the second block's
        // ends before its physics rows do.
        f.samples.points.truncate(70 * 3);
        gradient_check(&f);
    }

    fn gradient_check(f: &Fixture) {
        let objective = f.objective();
        let theta = parameters(&f.net);
        let mut grad = vec![0.0; theta.len()];
        objective.evaluate(&theta, &mut grad);
        let mut scratch = vec![0.0; theta.len()];
        for k in 0..theta.len() {
            let h = 1e-6;
            let mut t = theta.clone();
            t[k] += h;
            let plus = objective.evaluate(&t, &mut scratch).total;
            t[k] -= 2.0 * h;
            let minus = objective.evaluate(&t, &mut scratch).total;
            let fd = (plus - minus) / (2.0 * h);
            assert!((fd - grad[k]).abs() < 1e-8 * (1.0 + fd.abs()), "parameter {k}: {fd} vs {}", grad[k]);
        }
    }

    /// The hinge is active at some rows of the fixture and not at others, so that the
    /// gradient test above covers both branches.
    #[test]
    fn the_monotonicity_term_is_the_mean_square_excess_of_the_points() {
        let f = Fixture::new(&[3, 6, 4, 1], 9, 90);
        let loss = f.objective().evaluate(&parameters(&f.net), &mut vec![0.0; f.shape.n_params()]);
        let s = &f.samples;
        let excess: Vec<f64> =
            s.points.chunks(3).zip(s.images.chunks(3)).map(|(p, i)| f.net.forward(p) - f.net.forward(i)).collect();
        assert!(excess.iter().any(|&e| e > 0.0) && excess.iter().any(|&e| e < 0.0));
        let mean = excess.iter().map(|e| e.max(0.0).powi(2)).sum::<f64>() / excess.len() as f64;
        assert!((loss.monotone - mean).abs() < 1e-12 * mean, "{} vs {mean}", loss.monotone);
        assert!(loss.total > 0.1 * loss.data + loss.physics + 0.49 * loss.monotone);
    }

    /// Points that are their images (as under Scenario 1) cost nothing: the loss and gradient
    /// are those of the paper's loss, bit for bit.
    #[test]
    fn points_equal_to_their_images_leave_the_seed_loss() {
        let mut f = Fixture::new(&[3, 6, 4, 1], 9, 90);
        f.samples.points = f.samples.images.clone();
        let theta = parameters(&f.net);
        let (mut with, mut without) = (vec![0.0; theta.len()], vec![0.0; theta.len()]);
        let loss = f.objective().evaluate(&theta, &mut with);
        f.samples.points.clear();
        let seed_loss = f.objective().evaluate(&theta, &mut without);
        assert_eq!((loss.monotone, loss.total.to_bits()), (0.0, seed_loss.total.to_bits()));
        assert!(with.iter().zip(&without).all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn the_fused_vector_build_computes_the_plain_one_bit_for_bit() {
        // `with_fma` runs the AVX-512/AVX2 build where the processor has it; the plain build
        // (here, the test's own) does the same fused roundings in software.
        let f = Fixture::new(&[4, 7, 5, 1], 9, 150);
        let objective = f.objective();
        let theta = parameters(&f.net);
        let mut scratch = Scratch::three(&f.shape);
        for job in [Job::Data(0), Job::Data(2), Job::Physics(0), Job::Physics(2)] {
            let fused = objective.dispatch(&mut scratch, &theta, job);
            let plain = objective.job(&mut scratch, &theta, job);
            let bits = |b: &BlockSums| [b.data, b.physics, b.monotone].map(f64::to_bits);
            assert_eq!(bits(&fused), bits(&plain));
            assert!(fused.grad.iter().zip(&plain.grad).all(|(a, b)| a.to_bits() == b.to_bits()));
        }
        let memory = Memory { pairs: [(vec![0.5f32; 37], vec![0.25f32; 37], 0.3)].into(), capacity: 2 };
        let g: Vec<f64> = (0..37).map(|k| (k as f64 * 0.7).sin()).collect();
        let plain = Direction { memory: &memory, g: &g }.run();
        assert!(memory.direction(&g).iter().zip(&plain).all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn the_loss_is_the_same_for_any_thread_count() {
        let f = Fixture::new(&[3, 8, 8, 1], 4, 500);
        let objective = f.objective();
        let schedule = Schedule { adam_epochs: 20, lbfgs_iterations: 20, ..Schedule::default() };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| optimise(&objective, parameters(&f.net), &schedule, &mut |_| {}))
        };
        let (one, two) = (run(1), run(2));
        assert_eq!(one.theta, two.theta);
        assert!(one.loss.total < one.curve[0].loss.total);
    }

    #[test]
    fn lbfgs_minimises_a_quadratic_exactly() {
        // Data only, a linear network (no hidden layer): least squares, whose minimum is 0.
        let net = initial_network(&[2, 1], 1);
        let shape = Shape::of(&net);
        let data: Vec<f64> = (0..40).flat_map(|k| [(k as f64).sin(), (k as f64 * 0.7).cos()]).collect();
        let targets: Vec<f64> = data.chunks(2).map(|r| 0.3 * r[0] - 1.2 * r[1] + 0.25).collect();
        let s = Samples { dim: 2, data, targets, ..Samples::default() };
        let objective =
            Objective { shape: &shape, samples: &s, weights: Weights { data: 1.0, physics: 1.0, monotone: 1.0 } };
        let schedule = Schedule { adam_epochs: 0, lbfgs_iterations: 200, ..Schedule::default() };
        let o = optimise(&objective, parameters(&net), &schedule, &mut |_| {});
        assert!(o.loss.total < 1e-20, "{:?}", o.loss);
        for (got, want) in o.theta.iter().zip([0.3, -1.2, 0.25]) {
            assert!((got - want).abs() < 1e-9);
        }
    }
}
