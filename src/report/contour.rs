//! The boundary of a region sampled on a grid, as polylines: marching squares on the grid's
//! inside/outside flags, each crossing placed along its cell edge by the caller (linear
//! interpolation of a field, or bisection of a predicate), the segments joined end to end.

use std::collections::HashMap;

/// A grid point (column i, row j).
pub type Node = [usize; 2];

/// A cell edge by its lower-left node and direction: (i, j, false) joins (i, j) to (i + 1, j),
/// (i, j, true) joins (i, j) to (i, j + 1).
type Edge = (usize, usize, bool);

/// The boundary between the grid points where `inside[j * nx + i]` holds and the others, in
/// grid coordinates (i, j fractional). `locate(a, b)` says where the boundary crosses the edge
/// from node a to its neighbour b (exactly one of them inside), as the fraction of the way
/// from a to b. Each polyline is either closed (its last point is its first) or ends on the
/// grid's border.
pub fn boundaries(nx: usize, ny: usize, inside: &[bool], locate: impl Fn(Node, Node) -> f64) -> Vec<Vec<[f64; 2]>> {
    assert_eq!(inside.len(), nx * ny, "one flag per grid point");
    let segments = segments(nx, ny, inside);
    let mut points: HashMap<Edge, [f64; 2]> = HashMap::new();
    for &edge in segments.iter().flatten() {
        points.entry(edge).or_insert_with(|| {
            let (i, j, vertical) = edge;
            let to = if vertical { [i, j + 1] } else { [i + 1, j] };
            let t = locate([i, j], to).clamp(0.0, 1.0);
            if vertical {
                [i as f64, j as f64 + t]
            } else {
                [i as f64 + t, j as f64]
            }
        });
    }
    join(&segments).into_iter().map(|chain| chain.iter().map(|e| points[e]).collect()).collect()
}

/// Where a field with values `fa` at a and `fb` at b crosses `level`, by linear interpolation:
/// the `locate` of a sampled sublevel set.
pub fn linear_crossing(fa: f64, fb: f64, level: f64) -> f64 {
    if fa == fb {
        0.5
    } else {
        (level - fa) / (fb - fa)
    }
}

/// Where `inside` changes along the unit segment from a (t = 0) to b (t = 1), where it
/// differs at the ends: `steps` bisections, the middle of the last bracket.
pub fn bisect_crossing(inside: impl Fn(f64) -> bool, steps: usize) -> f64 {
    let at_a = inside(0.0);
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..steps {
        let mid = 0.5 * (lo + hi);
        if inside(mid) == at_a {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Each cell's boundary segments, as pairs of crossed edges. A cell with two opposite corners
/// inside and two outside is read as two separate corners (its centre outside).
fn segments(nx: usize, ny: usize, inside: &[bool]) -> Vec<[Edge; 2]> {
    let mut out = Vec::new();
    for j in 0..ny.saturating_sub(1) {
        for i in 0..nx.saturating_sub(1) {
            let at = |di: usize, dj: usize| inside[(j + dj) * nx + i + di];
            let corners = [at(0, 0), at(1, 0), at(1, 1), at(0, 1)];
            let (bottom, right, top, left) = ((i, j, false), (i + 1, j, true), (i, j + 1, false), (i, j, true));
            // Edge k joins corner k to corner k + 1 (counter-clockwise from the lower left).
            let edges = [bottom, right, top, left];
            let crossed: Vec<Edge> = (0..4).filter(|&k| corners[k] != corners[(k + 1) % 4]).map(|k| edges[k]).collect();
            match crossed.len() {
                2 => out.push([crossed[0], crossed[1]]),
                4 if corners[0] => out.extend([[left, bottom], [right, top]]),
                4 => out.extend([[bottom, right], [top, left]]),
                _ => {}
            }
        }
    }
    out
}

/// The segments joined into chains of edges: first the open chains (from an edge only one
/// segment touches, on the border), then the closed ones; in the segments' order, so the
/// result does not depend on hashing.
fn join(segments: &[[Edge; 2]]) -> Vec<Vec<Edge>> {
    let mut touching: HashMap<Edge, Vec<usize>> = HashMap::new();
    for (k, s) in segments.iter().enumerate() {
        s.iter().for_each(|e| touching.entry(*e).or_default().push(k));
    }
    let mut used = vec![false; segments.len()];
    let walk = |start: usize, from: Edge, used: &mut Vec<bool>| {
        let (mut chain, mut segment, mut at) = (vec![from], start, from);
        loop {
            used[segment] = true;
            let [a, b] = segments[segment];
            at = if a == at { b } else { a };
            chain.push(at);
            match touching[&at].iter().find(|&&k| !used[k]) {
                Some(&next) => segment = next,
                None => return chain,
            }
        }
    };
    let mut chains = Vec::new();
    for k in 0..segments.len() {
        for end in segments[k] {
            if !used[k] && touching[&end].len() == 1 {
                chains.push(walk(k, end, &mut used));
            }
        }
    }
    for k in 0..segments.len() {
        if !used[k] {
            chains.push(walk(k, segments[k][0], &mut used));
        }
    }
    chains
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A disc of radius r on an n × n grid over [-1, 1]²: (x, y) of node (i, j).
    fn disc(n: usize, r: f64) -> (Vec<bool>, impl Fn(Node) -> [f64; 2]) {
        let xy = move |[i, j]: Node| [2.0 * i as f64 / (n - 1) as f64 - 1.0, 2.0 * j as f64 / (n - 1) as f64 - 1.0];
        let inside = (0..n * n).map(|k| xy([k % n, k / n]).iter().map(|v| v * v).sum::<f64>() <= r * r).collect();
        (inside, xy)
    }

    #[test]
    fn a_discs_boundary_is_one_closed_curve_on_its_circle() {
        let (n, r) = (41, 0.6);
        let (inside, xy) = disc(n, r);
        let radius = |p: [f64; 2]| p.iter().map(|v| v * v).sum::<f64>().sqrt();
        // Bisection on the true predicate: every crossing is on the circle to 1e-6.
        let locate = |a: Node, b: Node| {
            let (pa, pb) = (xy(a), xy(b));
            let at = |t: f64| [pa[0] + t * (pb[0] - pa[0]), pa[1] + t * (pb[1] - pa[1])];
            bisect_crossing(|t| radius(at(t)) <= r, 30)
        };
        let curves = boundaries(n, n, &inside, locate);
        assert_eq!(curves.len(), 1, "{} curves", curves.len());
        let curve = &curves[0];
        assert_eq!(curve.first(), curve.last(), "the curve is closed");
        let scale = 2.0 / (n - 1) as f64;
        for p in curve {
            let x = [p[0] * scale - 1.0, p[1] * scale - 1.0];
            assert!((radius(x) - r).abs() < 1e-6, "{x:?} is off the circle");
        }
        // Its points go once around: about 2πr / (grid step) crossings, at least.
        assert!(curve.len() as f64 > 2.0 * std::f64::consts::PI * r / scale, "{} points", curve.len());
    }

    #[test]
    fn a_half_plane_gives_one_open_curve_from_border_to_border() {
        let n = 10;
        // Inside: column i ≤ 3; the field x − 3.25 crosses 0 a quarter of the way from 3 to 4.
        let inside: Vec<bool> = (0..n * n).map(|k| k % n <= 3).collect();
        let curves = boundaries(n, n, &inside, |a, b| linear_crossing(a[0] as f64 - 3.25, b[0] as f64 - 3.25, 0.0));
        assert_eq!(curves.len(), 1);
        assert_eq!(curves[0].len(), n, "one point per row");
        assert!(curves[0].iter().all(|p| (p[0] - 3.25).abs() < 1e-12), "{:?}", curves[0]);
        let ends = [curves[0][0][1], curves[0][n - 1][1]];
        assert!(ends.contains(&0.0) && ends.contains(&(n as f64 - 1.0)), "{ends:?}");
    }

    #[test]
    fn a_saddle_cell_separates_its_inside_corners_and_nothing_gives_no_curve() {
        // Corners (0, 0) and (1, 1) inside: two curves, each cutting off one corner.
        let curves = boundaries(2, 2, &[true, false, false, true], |_, _| 0.5);
        assert_eq!(curves.len(), 2);
        let near = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).abs() + (p[1] - q[1]).abs() < 1e-12;
        assert!(curves.iter().any(|c| c.iter().all(|&p| near(p, [0.5, 0.0]) || near(p, [0.0, 0.5]))));
        assert!(boundaries(3, 3, &[false; 9], |_, _| 0.5).is_empty());
        assert!(boundaries(3, 3, &[true; 9], |_, _| 0.5).is_empty());
    }
}
