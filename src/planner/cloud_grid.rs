//! A uniform grid over a point cloud for "is any point within r of this segment?", the query
//! the reconfiguration's route checks ask for every link at every configuration they test.
//!
//! Written by hand: k-d tree crates (kiddo, kd-tree) answer nearest-point and radius queries
//! around a *point*; a capsule query would have to be stitched from many of them. A dense grid
//! sorted by cell (the cloud is rebuilt at every search, a few thousand returns in a
//! 1 m workspace) answers it exactly by visiting the cells the capsule's box overlaps.

use nalgebra::Vector3;

/// The cloud's points sorted into cubic cells of side `h` over its bounding box.
#[derive(Clone, Debug, Default)]
pub struct CloudGrid {
    origin: Vector3<f64>,
    h: f64,
    dims: [usize; 3],
    /// `starts[c]..starts[c + 1]` are the points of cell `c` in `points`.
    starts: Vec<u32>,
    points: Vec<Vector3<f64>>,
}

/// Most cells a grid may have; coarser cells beyond that.
const MAX_CELLS: usize = 1 << 21;

/// Squared distance of `p` to the segment a → a + ab (`l2` = |ab|²).
#[inline]
pub fn seg_dist2(a: &Vector3<f64>, ab: &Vector3<f64>, l2: f64, p: &Vector3<f64>) -> f64 {
    let ap = p - a;
    let t = if l2 > 1e-24 {
        (ap.dot(ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (ap - ab * t).norm_squared()
}

impl CloudGrid {
    /// Sorts `cloud` into cells of side about `h` [m] (coarser when the cloud spans more than
    /// `MAX_CELLS` of them). Non-finite points are left out.
    pub fn new(cloud: &[Vector3<f64>], h: f64) -> Self {
        let pts: Vec<Vector3<f64>> = cloud
            .iter()
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .copied()
            .collect();
        if pts.is_empty() || !(h.is_finite() && h > 0.0) {
            return CloudGrid {
                h: 1.0,
                starts: vec![0],
                ..CloudGrid::default()
            };
        }
        let lo = pts.iter().fold(pts[0], |m, p| m.inf(p));
        let hi = pts.iter().fold(pts[0], |m, p| m.sup(p));
        let mut h = h;
        let dims = loop {
            let d: [usize; 3] = std::array::from_fn(|i| ((hi[i] - lo[i]) / h) as usize + 1);
            if d.iter().product::<usize>() <= MAX_CELLS {
                break d;
            }
            h *= 2.0;
        };
        let mut grid = CloudGrid {
            origin: lo,
            h,
            dims,
            starts: Vec::new(),
            points: Vec::new(),
        };
        let n_cells: usize = dims.iter().product();
        let cells: Vec<usize> = pts.iter().map(|p| grid.cell_of(p)).collect();
        let mut starts = vec![0u32; n_cells + 1];
        for &c in &cells {
            starts[c + 1] += 1;
        }
        for c in 0..n_cells {
            starts[c + 1] += starts[c];
        }
        let mut fill = starts.clone();
        let mut sorted = vec![Vector3::zeros(); pts.len()];
        for (p, &c) in pts.iter().zip(&cells) {
            sorted[fill[c] as usize] = *p;
            fill[c] += 1;
        }
        grid.starts = starts;
        grid.points = sorted;
        grid
    }

    /// Number of points held.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no point is held.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    fn index(&self, x: f64, i: usize) -> usize {
        (((x - self.origin[i]) / self.h).max(0.0) as usize).min(self.dims[i] - 1)
    }

    fn cell_of(&self, p: &Vector3<f64>) -> usize {
        let [i, j, k] = std::array::from_fn(|d| self.index(p[d], d));
        (k * self.dims[1] + j) * self.dims[0] + i
    }

    /// Whether some point lies closer than `r` to the segment a → b (exactly as a scan of
    /// every point would say).
    pub fn any_within_segment(&self, a: &Vector3<f64>, b: &Vector3<f64>, r: f64) -> bool {
        if self.points.is_empty() || r.is_nan() || r <= 0.0 {
            return false;
        }
        let ab = b - a;
        let l2 = ab.norm_squared();
        let r2 = r * r;
        let lo = a.inf(b).add_scalar(-r);
        let hi = a.sup(b).add_scalar(r);
        let hi_grid = self.origin + Vector3::from_fn(|i, _| self.dims[i] as f64 * self.h);
        if (0..3).any(|i| hi[i] < self.origin[i] || lo[i] > hi_grid[i]) {
            return false;
        }
        let [i0, j0, k0] = std::array::from_fn(|d| self.index(lo[d], d));
        let [i1, j1, k1] = std::array::from_fn(|d| self.index(hi[d], d));
        // A cell whose centre is farther than r + half its diagonal holds no point within r.
        let reach = r + 0.5 * 3f64.sqrt() * self.h;
        let reach2 = reach * reach;
        for k in k0..=k1 {
            for j in j0..=j1 {
                let row = (k * self.dims[1] + j) * self.dims[0];
                for i in i0..=i1 {
                    let c = row + i;
                    let (s, e) = (self.starts[c] as usize, self.starts[c + 1] as usize);
                    if s == e {
                        continue;
                    }
                    if e - s > 4 {
                        let centre = self.origin
                            + Vector3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * self.h;
                        if seg_dist2(a, &ab, l2, &centre) > reach2 {
                            continue;
                        }
                    }
                    if self.points[s..e]
                        .iter()
                        .any(|p| seg_dist2(a, &ab, l2, p) < r2)
                    {
                        return true;
                    }
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn brute(cloud: &[Vector3<f64>], a: &Vector3<f64>, b: &Vector3<f64>, r: f64) -> bool {
        let ab = b - a;
        cloud
            .iter()
            .any(|p| seg_dist2(a, &ab, ab.norm_squared(), p) < r * r)
    }

    /// The grid answers exactly as a scan of every point, for random clouds, segments (some
    /// outside the cloud's box, some degenerate) and radii, and cells of several sizes.
    #[test]
    fn grid_query_matches_a_scan_of_every_point() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let v = |rng: &mut ChaCha8Rng, s: f64| {
            Vector3::new(
                rng.random_range(-s..s),
                rng.random_range(-s..s),
                rng.random_range(-s..s),
            )
        };
        let mut agree = [0usize; 2];
        for trial in 0..200 {
            let n = 1 + trial * 10;
            let cloud: Vec<Vector3<f64>> = (0..n).map(|_| v(&mut rng, 0.4)).collect();
            let h = [0.01, 0.045, 0.2][trial % 3];
            let grid = CloudGrid::new(&cloud, h);
            assert_eq!(grid.len(), n);
            for q in 0..20 {
                let a = v(&mut rng, 0.6);
                let b = if q % 7 == 0 { a } else { a + v(&mut rng, 0.15) };
                let r = rng.random_range(0.0..0.08);
                let want = brute(&cloud, &a, &b, r);
                assert_eq!(
                    grid.any_within_segment(&a, &b, r),
                    want,
                    "trial {trial} query {q}"
                );
                agree[want as usize] += 1;
            }
        }
        // Both answers occur often enough for the comparison to mean something.
        assert!(agree[0] > 500 && agree[1] > 500, "{agree:?}");
    }

    #[test]
    fn empty_and_non_finite_clouds_hold_nothing() {
        let a = Vector3::zeros();
        let b = Vector3::new(0.1, 0.0, 0.0);
        assert!(!CloudGrid::new(&[], 0.05).any_within_segment(&a, &b, 1.0));
        let g = CloudGrid::new(
            &[
                Vector3::new(f64::NAN, 0.0, 0.0),
                Vector3::new(0.05, 0.0, 0.0),
            ],
            0.05,
        );
        assert_eq!(g.len(), 1);
        assert!(g.any_within_segment(&a, &b, 0.001));
    }
}
