//! Points in a box: uniform random (training and value data) and Halton low-discrepancy
//! (empirical DOA, volume estimates).

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// `count` points drawn uniformly from the box, reproducible from `seed`.
pub fn uniform_points(bx: &[[f64; 2]], count: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..count).map(|_| bx.iter().map(|[lo, hi]| lo + (hi - lo) * rng.gen::<f64>()).collect()).collect()
}

const PRIMES: [u64; 16] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53];

/// The radical inverse of `i` in base `b`: the Halton coordinate.
fn radical_inverse(mut i: u64, b: u64) -> f64 {
    let (mut result, mut scale) = (0.0, 1.0 / b as f64);
    while i > 0 {
        result += (i % b) as f64 * scale;
        i /= b;
        scale /= b as f64;
    }
    result
}

/// The first `count` Halton points (skipping index 0, the corner) scaled to the box.
pub fn halton_points(bx: &[[f64; 2]], count: usize) -> Vec<Vec<f64>> {
    (1..=count).map(|i| halton_point(bx, i)).collect()
}

/// The Halton point of index `i` scaled to the box (`halton_points` from index 1).
pub fn halton_point(bx: &[[f64; 2]], i: usize) -> Vec<f64> {
    assert!(bx.len() <= PRIMES.len(), "Halton points up to {} dimensions", PRIMES.len());
    bx.iter().zip(PRIMES).map(|([lo, hi], p)| lo + (hi - lo) * radical_inverse(i as u64, p)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halton_points_fill_the_box_evenly() {
        let pts = halton_points(&[[-1.0, 1.0], [0.0, 2.0]], 4096);
        let in_quadrant = pts.iter().filter(|p| p[0] < 0.0 && p[1] < 1.0).count();
        assert!((in_quadrant as f64 / 4096.0 - 0.25).abs() < 0.01);
        assert!(pts.iter().all(|p| (-1.0..=1.0).contains(&p[0]) && (0.0..=2.0).contains(&p[1])));
    }

    #[test]
    fn uniform_points_are_reproducible() {
        let b = [[0.0, 1.0]];
        assert_eq!(uniform_points(&b, 10, 7), uniform_points(&b, 10, 7));
        assert_ne!(uniform_points(&b, 10, 7), uniform_points(&b, 10, 8));
    }
}
