//! One LiDAR scan as the robot receives it (Algorithm 3.1's output): per ray the quantised
//! distance, whether it returned, whether the reading exists at all, and the reading point.
//! Produced by `world::lidar`, consumed by the planner and the obstacle clustering. Plain data:
//! no reference to the true geometry, and nothing says what a return hit (an obstacle, the
//! ground or the arm itself).

use nalgebra::Vector3;

/// A LiDAR scan taken at `origin` (the sensor's position: the end effector for the primary
/// LiDAR) at time `time`. A ray is one of three things: a return (`hit`: something within
/// range, at `distances[k]`), a free ray (`valid` and not `hit`: nothing within `range`) or a
/// lost reading (not `valid`: no information at all, distance 0 and the point at `origin`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scan {
    /// Simulated time the scan was taken [s] (with `lidar.latency` the robot receives it later).
    pub time: f64,
    /// Sensor position in the world frame when the scan was taken (p_EE for the primary
    /// LiDAR) [m].
    pub origin: Vector3<f64>,
    /// Maximum range r_Li [m].
    pub range: f64,
    /// Unit ray directions in the world frame when the scan was taken (order of
    /// `LidarParams::directions`, turned by the mount's `rpy` and, with `frame = link`, the
    /// link's orientation).
    pub directions: Vec<Vector3<f64>>,
    /// Quantised distance per ray [m]; `range` for rays without a return, 0 for lost readings
    /// (so that a lost ray reads past nothing).
    pub distances: Vec<f64>,
    /// Whether each ray hit something within range (an obstacle, the ground or the arm);
    /// always false for a lost reading.
    pub hit: Vec<bool>,
    /// Whether each ray's reading exists (`lidar.dropout` loses some): false means the ray
    /// says nothing, neither a return nor free space. Every ray of a scan without dropout is
    /// valid; an empty list (a scan built by hand) counts every ray as valid
    /// ([`Scan::is_valid`]).
    pub valid: Vec<bool>,
    /// Reading point per ray: `origin + distance · direction` (at max range for misses, at
    /// `origin` for lost readings).
    pub points: Vec<Vector3<f64>>,
    /// Per ray, set on the robot's side by perception's self-filter (a LiDAR with
    /// `self_occlusion`): the return landed on the arm itself. Such a ray says the space up to
    /// the arm is free and nothing beyond; it is no return ([`Scan::is_return`]). Empty: none.
    pub on_arm: Vec<bool>,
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

    /// Whether ray `k` carries a reading (a return or a free ray), not a lost one.
    pub fn is_valid(&self, k: usize) -> bool {
        self.valid.get(k).copied().unwrap_or(true)
    }

    /// Whether the self-filter put ray `k`'s return on the arm (see [`Scan::on_arm`]).
    pub fn is_on_arm(&self, k: usize) -> bool {
        self.on_arm.get(k).copied().unwrap_or(false)
    }

    /// Whether ray `k` is a real return: `hit`, valid, and not on the arm.
    pub fn is_return(&self, k: usize) -> bool {
        self.hit[k] && self.is_valid(k) && !self.is_on_arm(k)
    }

    /// The obstacle cloud S(k_Li): reading points of real returns only (lost readings skipped).
    pub fn returns(&self) -> impl Iterator<Item = &Vector3<f64>> + '_ {
        self.points
            .iter()
            .enumerate()
            .filter(|(k, _)| self.is_return(*k))
            .map(|(_, p)| p)
    }

    /// Number of real returns.
    pub fn n_returns(&self) -> usize {
        (0..self.hit.len()).filter(|&k| self.is_return(k)).count()
    }

    /// Number of lost readings.
    pub fn n_lost(&self) -> usize {
        self.valid.iter().filter(|&&v| !v).count()
    }

    /// Distance of the closest real return, `None` when nothing returned.
    pub fn closest_return(&self) -> Option<f64> {
        self.distances
            .iter()
            .enumerate()
            .filter(|(k, _)| self.is_return(*k))
            .map(|(_, &d)| d)
            .min_by(f64::total_cmp)
    }
}
