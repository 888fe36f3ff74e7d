//! k-means clustering of the obstacle cloud (Algorithm 3.6, line 3): k-means++ seeding from a
//! fixed seed, so the same cloud always gives the same clusters, then Lloyd iterations until no
//! point changes cluster.
//!
//! Written by hand: the cloud holds at most a few thousand 3-D points and k = 4, so a plain
//! O(n·k) pass (tens of microseconds) beats the set-up cost of a general clustering crate, and
//! the buffers are kept between calls.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The clusters of one cloud: centroid of each and the cluster of each point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Clusters {
    /// Centroid of each cluster [m].
    pub centroids: Vec<Vector3<f64>>,
    /// `labels[j]`: the cluster (index into `centroids`) of the cloud's point j.
    pub labels: Vec<usize>,
    /// Lloyd iterations used.
    pub iterations: usize,
}

/// k-means with reusable buffers.
#[derive(Clone, Debug, Default)]
pub struct KMeans {
    sums: Vec<Vector3<f64>>,
    counts: Vec<usize>,
    d2: Vec<f64>,
}

impl KMeans {
    /// Clusters `points` into `k` groups (fewer when there are fewer distinct points).
    pub fn run(
        &mut self,
        points: &[Vector3<f64>],
        k: usize,
        seed: u64,
        max_iter: usize,
        out: &mut Clusters,
    ) {
        out.centroids.clear();
        out.labels.clear();
        out.iterations = 0;
        if points.is_empty() || k == 0 {
            return;
        }
        let k = k.min(points.len());
        // k-means++: first centre uniformly, then each next with probability ∝ D².
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        out.centroids
            .push(points[rng.random_range(0..points.len())]);
        self.d2.clear();
        self.d2
            .extend(points.iter().map(|p| (p - out.centroids[0]).norm_squared()));
        while out.centroids.len() < k {
            let total: f64 = self.d2.iter().sum();
            if total <= 0.0 {
                break; // all remaining points coincide with a centre
            }
            let mut r = rng.random_range(0.0..total);
            let mut pick = points.len() - 1;
            for (i, &d) in self.d2.iter().enumerate() {
                if r < d {
                    pick = i;
                    break;
                }
                r -= d;
            }
            let c = points[pick];
            out.centroids.push(c);
            for (d, p) in self.d2.iter_mut().zip(points) {
                *d = d.min((p - c).norm_squared());
            }
        }
        self.lloyd(points, max_iter, out);
    }

    /// Lloyd iterations from the centroids `init` (the previous scan's clusters: consecutive
    /// scans 10 ms apart barely differ, so this converges in a few passes where k-means++
    /// seeding needs many). Falls back to [`KMeans::run`] when `init` does not hold
    /// min(k, n) centroids.
    pub fn run_from(
        &mut self,
        points: &[Vector3<f64>],
        init: &[Vector3<f64>],
        k: usize,
        seed: u64,
        max_iter: usize,
        out: &mut Clusters,
    ) {
        if points.is_empty() || k == 0 || init.len() != k.min(points.len()) {
            self.run(points, k, seed, max_iter, out);
            return;
        }
        out.centroids.clear();
        out.centroids.extend_from_slice(init);
        out.labels.clear();
        out.iterations = 0;
        self.lloyd(points, max_iter, out);
    }

    /// Lloyd iterations from `out.centroids` until no label changes (at most `max_iter`).
    fn lloyd(&mut self, points: &[Vector3<f64>], max_iter: usize, out: &mut Clusters) {
        let k = out.centroids.len();
        out.labels.resize(points.len(), usize::MAX);
        for it in 0..max_iter.max(1) {
            out.iterations = it + 1;
            let changed = assign(points, &out.centroids, &mut out.labels);
            if !changed {
                break;
            }
            self.sums.clear();
            self.sums.resize(k, Vector3::zeros());
            self.counts.clear();
            self.counts.resize(k, 0);
            for (p, &l) in points.iter().zip(&out.labels) {
                self.sums[l] += p;
                self.counts[l] += 1;
            }
            for c in 0..k {
                if self.counts[c] > 0 {
                    out.centroids[c] = self.sums[c] / self.counts[c] as f64;
                }
            }
        }
    }
}

/// Points per block of [`assign`].
const BLOCK: usize = 64;

/// Labels each point with its nearest centroid (the first on ties); true when a label changed.
/// Blocks of [`BLOCK`] points are laid out as x, y, z arrays so the distance loop over each
/// centroid vectorises: this runs on ~3000 points every control step.
fn assign(points: &[Vector3<f64>], centroids: &[Vector3<f64>], labels: &mut [usize]) -> bool {
    let mut changed = false;
    let (mut x, mut y, mut z) = ([0.0; BLOCK], [0.0; BLOCK], [0.0; BLOCK]);
    let mut best = [f64::INFINITY; BLOCK];
    let mut arg = [0usize; BLOCK];
    for (pts, lab) in points.chunks(BLOCK).zip(labels.chunks_mut(BLOCK)) {
        for (i, p) in pts.iter().enumerate() {
            x[i] = p.x;
            y[i] = p.y;
            z[i] = p.z;
        }
        best.fill(f64::INFINITY);
        for (c, cen) in centroids.iter().enumerate() {
            for i in 0..BLOCK {
                let (dx, dy, dz) = (x[i] - cen.x, y[i] - cen.y, z[i] - cen.z);
                let d = dx * dx + dy * dy + dz * dz;
                if d < best[i] {
                    best[i] = d;
                    arg[i] = c;
                }
            }
        }
        for (l, &a) in lab.iter_mut().zip(&arg) {
            if *l != a {
                *l = a;
                changed = true;
            }
        }
    }
    changed
}
