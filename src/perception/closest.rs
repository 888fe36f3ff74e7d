//! Closest obstacle points (Algorithm 3.6, lines 4–13): for every link point (or link segment,
//! the body option the thesis calls for when it names joint origins a simplification), the
//! nearest return of each cluster. These points are all the controller learns of the obstacles.
//!
//! Brute force over the cluster members: six links × ≤ 2232 returns is ~13 k distance
//! evaluations (about 10 µs), less than building a k-d tree for a cloud that changes every scan.

use nalgebra::Vector3;

use super::cluster::Clusters;
use crate::robot::N_JOINTS;

/// Most clusters the closest-point search handles (N_obs is 4 in the thesis).
pub const MAX_CLUSTERS: usize = 16;

/// For each of the six links (index 0 = link point/body 1), the nearest return of each cluster.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ObstaclePoints {
    /// `per_link[i]`: the obstacle points of link i+1 in the world frame (from Algorithm 3.6,
    /// one per cluster) [m].
    pub per_link: [Vec<Vector3<f64>>; N_JOINTS],
}

impl ObstaclePoints {
    /// The smallest distance from link `i` (0-based) to its obstacle points, measured from `p`.
    pub fn min_distance(&self, i: usize, p: &Vector3<f64>) -> Option<f64> {
        self.per_link[i]
            .iter()
            .map(|o| (o - p).norm())
            .min_by(f64::total_cmp)
    }
}

/// Closest point of segment [a, b] to `p`.
pub fn closest_on_segment(a: &Vector3<f64>, b: &Vector3<f64>, p: &Vector3<f64>) -> Vector3<f64> {
    let ab = b - a;
    let l2 = ab.norm_squared();
    if l2 < 1e-24 {
        return *a;
    }
    let t = ((p - a).dot(&ab) / l2).clamp(0.0, 1.0);
    a + ab * t
}

/// Alg. 3.6 with link points: the nearest member of each cluster to each point.
pub fn closest_to_points(
    points: &[Vector3<f64>],
    clusters: &Clusters,
    links: &[Vector3<f64>; N_JOINTS],
    out: &mut ObstaclePoints,
) {
    let segs: [(Vector3<f64>, Vector3<f64>); N_JOINTS] =
        std::array::from_fn(|i| (links[i], links[i]));
    closest_to_segments(points, clusters, &segs, out);
}

/// Points per block of [`closest_to_segments`]: the block's coordinates are copied into
/// fixed-size arrays so the distance loop vectorises.
const BLOCK: usize = 64;

/// Alg. 3.6 with link bodies: the nearest member of each cluster to each link segment.
///
/// The loop calls this every control step, on the current returns plus the memory's (about
/// 3000 points): the cloud is taken in blocks of [`BLOCK`] points laid out as x, y, z arrays,
/// the squared distance of each to a segment computed for the whole block in one branch-free,
/// vectorisable loop, then each cluster's best kept. The arithmetic is [`closest_on_segment`]'s,
/// so the points are bit-identical to it. On x86-64 CPUs with AVX the same code runs compiled
/// for four-lane arithmetic (detected at run time; 8.53 → 5.61 µs on the criterion bench scan),
/// with results bit-identical to the baseline build's, so a seed's run does not depend on the
/// CPU.
pub fn closest_to_segments(
    points: &[Vector3<f64>],
    clusters: &Clusters,
    links: &[(Vector3<f64>, Vector3<f64>); N_JOINTS],
    out: &mut ObstaclePoints,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX (checked just above).
        unsafe { closest_to_segments_avx(points, clusters, links, out) };
        return;
    }
    closest_to_segments_impl(points, clusters, links, out);
}

/// [`closest_to_segments_impl`] compiled for AVX (four-lane f64 arithmetic; no FMA, so every
/// operation rounds as in the baseline build and the results are bit-identical).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn closest_to_segments_avx(
    points: &[Vector3<f64>],
    clusters: &Clusters,
    links: &[(Vector3<f64>, Vector3<f64>); N_JOINTS],
    out: &mut ObstaclePoints,
) {
    closest_to_segments_impl(points, clusters, links, out);
}

#[inline(always)]
fn closest_to_segments_impl(
    points: &[Vector3<f64>],
    clusters: &Clusters,
    links: &[(Vector3<f64>, Vector3<f64>); N_JOINTS],
    out: &mut ObstaclePoints,
) {
    let k = clusters.centroids.len().min(MAX_CLUSTERS);
    // (a, b − a, |b − a|²); a degenerate segment is its point a (t = 0).
    let segs: [(Vector3<f64>, Vector3<f64>, f64); N_JOINTS] = std::array::from_fn(|i| {
        let (a, b) = links[i];
        let ab = b - a;
        let l2 = ab.norm_squared();
        (a, ab, l2)
    });
    // Per cluster, per link: the best squared distance and the index attaining it.
    let mut best = [[f64::INFINITY; N_JOINTS]; MAX_CLUSTERS];
    let mut at = [[usize::MAX; N_JOINTS]; MAX_CLUSTERS];
    let (mut x, mut y, mut z) = ([0.0; BLOCK], [0.0; BLOCK], [0.0; BLOCK]);
    let mut d2 = [[0.0; N_JOINTS]; BLOCK];
    let n = points.len().min(clusters.labels.len());
    for base in (0..n).step_by(BLOCK) {
        let m = (n - base).min(BLOCK);
        for (i, p) in points[base..base + m].iter().enumerate() {
            x[i] = p.x;
            y[i] = p.y;
            z[i] = p.z;
        }
        for (j, &(a, ab, l2)) in segs.iter().enumerate() {
            let deg = l2 < 1e-24;
            for i in 0..BLOCK {
                let (wx, wy, wz) = (x[i] - a.x, y[i] - a.y, z[i] - a.z);
                let t = (wx * ab.x + wy * ab.y + wz * ab.z) / l2;
                let t = if deg { 0.0 } else { t.clamp(0.0, 1.0) };
                let (cx, cy, cz) = (
                    x[i] - (a.x + ab.x * t),
                    y[i] - (a.y + ab.y * t),
                    z[i] - (a.z + ab.z * t),
                );
                d2[i][j] = cx * cx + cy * cy + cz * cz;
            }
        }
        // One pass over the block's labels for all six links: each (cluster, link) best is
        // still updated in increasing index order, strictly, as a per-link pass would.
        for (i, &l) in clusters.labels[base..base + m].iter().enumerate() {
            if l >= k {
                continue;
            }
            let (b, w) = (&mut best[l], &mut at[l]);
            for j in 0..N_JOINTS {
                if d2[i][j] < b[j] {
                    b[j] = d2[i][j];
                    w[j] = base + i;
                }
            }
        }
    }
    for (j, list) in out.per_link.iter_mut().enumerate() {
        list.clear();
        list.extend(
            at[..k]
                .iter()
                .filter(|w| w[j] != usize::MAX)
                .map(|w| points[w[j]]),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The AVX build of the search picks the same points as the baseline build, bit for bit
    /// (no FMA: every operation rounds alike), on random clouds, labels and segments, the
    /// degenerate (point) segments included.
    #[test]
    fn the_avx_search_equals_the_baseline_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
            let mut r = |s: f64| rng.random_range(-s..s);
            for trial in 0..200 {
                let n = 1 + (trial * 37) % 700;
                let points: Vec<Vector3<f64>> = (0..n)
                    .map(|_| Vector3::new(r(0.4), r(0.4), r(0.4)))
                    .collect();
                let k = 1 + trial % MAX_CLUSTERS;
                let clusters = Clusters {
                    centroids: vec![Vector3::zeros(); k],
                    // Some labels past k: the search skips them.
                    labels: (0..n).map(|i| (i * 7 + trial) % (k + 2)).collect(),
                    iterations: 0,
                };
                let links: [(Vector3<f64>, Vector3<f64>); N_JOINTS] = std::array::from_fn(|i| {
                    let a = Vector3::new(r(0.3), r(0.3), r(0.3));
                    let b = if (i + trial) % 4 == 0 {
                        a
                    } else {
                        Vector3::new(r(0.3), r(0.3), r(0.3))
                    };
                    (a, b)
                });
                let (mut base, mut avx) = (ObstaclePoints::default(), ObstaclePoints::default());
                closest_to_segments_impl(&points, &clusters, &links, &mut base);
                // SAFETY: AVX was detected above.
                unsafe { closest_to_segments_avx(&points, &clusters, &links, &mut avx) };
                assert_eq!(base, avx, "trial {trial}");
                assert!(base.per_link.iter().all(|l| l.len() <= k));
            }
        }
    }
}
