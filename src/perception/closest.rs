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

/// Alg. 3.6 with link bodies: the nearest member of each cluster to each link segment.
///
/// One pass over the cloud with the six segments inside (each point is loaded once), the
/// segments' b − a and |b − a|² precomputed (the arithmetic of [`closest_on_segment`], so the
/// results are bit-identical): the loop calls this every control step, on the current returns
/// plus the memory's.
pub fn closest_to_segments(
    points: &[Vector3<f64>],
    clusters: &Clusters,
    links: &[(Vector3<f64>, Vector3<f64>); N_JOINTS],
    out: &mut ObstaclePoints,
) {
    let k = clusters.centroids.len().min(MAX_CLUSTERS);
    let segs: [(Vector3<f64>, Vector3<f64>, f64); N_JOINTS] = std::array::from_fn(|i| {
        let (a, b) = links[i];
        let ab = b - a;
        let l2 = ab.norm_squared();
        (a, ab, l2)
    });
    let mut slots = [[(f64::INFINITY, usize::MAX); MAX_CLUSTERS]; N_JOINTS];
    for (j, (p, &l)) in points.iter().zip(&clusters.labels).enumerate() {
        if l >= k {
            continue;
        }
        for (slot, (a, ab, l2)) in slots.iter_mut().zip(&segs) {
            let c = if *l2 < 1e-24 {
                *a
            } else {
                a + ab * ((p - a).dot(ab) / l2).clamp(0.0, 1.0)
            };
            let d = (p - c).norm_squared();
            if d < slot[l].0 {
                slot[l] = (d, j);
            }
        }
    }
    for (list, slot) in out.per_link.iter_mut().zip(&slots) {
        list.clear();
        list.extend(
            slot[..k]
                .iter()
                .filter(|s| s.1 != usize::MAX)
                .map(|s| points[s.1]),
        );
    }
}
