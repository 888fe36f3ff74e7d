//! One LiDAR scan as the robot receives it (Algorithm 3.1's output): per ray the quantised
//! distance, whether it returned, and the reading point. Produced by `world::lidar`, consumed by
//! the planner and the obstacle clustering. Plain data: no reference to the true geometry.

use nalgebra::Vector3;

/// A LiDAR scan taken at `origin` (the end-effector position) at time `time`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scan {
    /// Simulated time of the scan [s].
    pub time: f64,
    /// Sensor position in the world frame (p_EE at scan time) [m].
    pub origin: Vector3<f64>,
    /// Maximum range r_Li [m].
    pub range: f64,
    /// Unit ray directions in the world frame (order of `LidarParams::directions`).
    pub directions: Vec<Vector3<f64>>,
    /// Quantised distance per ray [m]; `range` for rays without a return.
    pub distances: Vec<f64>,
    /// Whether each ray hit something within range (an obstacle or the ground).
    pub hit: Vec<bool>,
    /// Reading point per ray: `origin + distance · direction` (at max range for misses).
    pub points: Vec<Vector3<f64>>,
}

impl Scan {
    /// Number of rays.
    pub fn len(&self) -> usize {
        self.distances.len()
    }

    /// Whether the scan has no rays.
    pub fn is_empty(&self) -> bool {
        self.distances.is_empty()
    }

    /// The obstacle cloud S(k_Li): reading points of real returns only.
    pub fn returns(&self) -> impl Iterator<Item = &Vector3<f64>> + '_ {
        self.points
            .iter()
            .zip(&self.hit)
            .filter(|(_, &h)| h)
            .map(|(p, _)| p)
    }

    /// Number of real returns.
    pub fn n_returns(&self) -> usize {
        self.hit.iter().filter(|&&h| h).count()
    }

    /// Distance of the closest real return, `None` when nothing returned.
    pub fn closest_return(&self) -> Option<f64> {
        self.distances
            .iter()
            .zip(&self.hit)
            .filter(|(_, &h)| h)
            .map(|(&d, _)| d)
            .min_by(f64::total_cmp)
    }
}
