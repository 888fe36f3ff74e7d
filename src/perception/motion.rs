//! Moving-obstacle detection (beyond the thesis, whose obstacles are static): which returns of
//! the current scan lie where an earlier scan saw free space.
//!
//! The LiDAR quantises ranges to d_res = 1 cm, so an obstacle approaching at a few cm/s leaves
//! its perceived distance unchanged for a fraction of a second while the true clearance shrinks
//! (`dynamic`: 7 mm to contact at one reading), and a damper that takes every obstacle as
//! static lets it push into a link. Free space is what a ray crossed before its return: a
//! return of the current scan that lies more than `slack` short of every ray of the reference
//! scan (`lag` seconds earlier) around its direction is space that was free and is now
//! occupied, so something moved in. Static surfaces give such returns rarely (a 3 × 3 block of
//! rays must all have passed; with the nearest ray alone, grazing rays on static tops flagged
//! up to 106 returns per step). The controller then treats the returns flagged this scan as
//! approaching at an assumed speed; no velocity is estimated.

use std::collections::VecDeque;

use nalgebra::Vector3;

use super::closest::closest_on_segment;
use super::memory::RayGrid;
use super::Scan;
use crate::params::{LidarParams, PerceptionParams};
use crate::robot::N_JOINTS;

/// The reference scans and the returns of the last scan that moved in.
#[derive(Clone, Debug)]
pub struct MotionDetector {
    grid: RayGrid,
    lag: f64,
    slack: f64,
    min_returns: usize,
    /// Scans kept as references, oldest first (one every `lag / 2`).
    references: VecDeque<Scan>,
    flags: Vec<bool>,
    /// Returns of the last scan that lie in the reference's free space (empty when fewer than
    /// `min_returns` did).
    pub moved: Vec<Vector3<f64>>,
}

impl MotionDetector {
    /// A detector for scans of `lidar` with `params.motion_lag`, `motion_slack` and
    /// `motion_min_returns`; `None` when `motion_lag` is 0 (off).
    pub fn new(params: &PerceptionParams, lidar: &LidarParams) -> Option<MotionDetector> {
        (params.motion_lag > 0.0).then(|| MotionDetector {
            grid: RayGrid::new(lidar),
            lag: params.motion_lag,
            slack: params.motion_slack,
            min_returns: params.motion_min_returns.max(1),
            references: VecDeque::new(),
            flags: Vec::new(),
            moved: Vec::new(),
        })
    }

    /// Compares `scan` with the reference at least `lag` old (none yet: nothing moved), then
    /// keeps `scan` as a future reference when the newest is `lag / 2` old.
    pub fn update(&mut self, scan: &Scan) {
        self.update_masked(scan, &[]);
    }

    /// [`MotionDetector::update`] leaving out the returns flagged in `skip` (per ray: the
    /// self-filter's returns on the arm, which move with it).
    pub fn update_masked(&mut self, scan: &Scan, skip: &[bool]) {
        self.moved.clear();
        while self.references.len() > 1 && scan.time - self.references[1].time >= self.lag - 1e-9 {
            self.references.pop_front();
        }
        let returns = || {
            scan.points
                .iter()
                .enumerate()
                .filter(|(k, _)| scan.is_return(*k) && !skip.get(*k).copied().unwrap_or(false))
                .map(|(_, p)| p)
        };
        if let Some(r) = self.references.front() {
            if scan.time - r.time >= self.lag - 1e-9 {
                self.flags.clear();
                let (grid, slack) = (&self.grid, self.slack);
                self.flags.extend(returns().map(|p| {
                    let v = *p - r.origin;
                    let n = v.norm();
                    n > 1e-9
                        && n + slack < r.range
                        && grid.block_reads_beyond(&(v / n), &r.distances, n + slack)
                }));
                if self.flags.iter().filter(|f| **f).count() >= self.min_returns {
                    self.moved.extend(
                        returns()
                            .zip(&self.flags)
                            .filter(|(_, f)| **f)
                            .map(|(p, _)| *p),
                    );
                }
            }
        }
        if self
            .references
            .back()
            .is_none_or(|r| scan.time - r.time >= 0.5 * self.lag - 1e-9)
        {
            self.references.push_back(scan.clone());
        }
    }

    /// The moved-in return nearest to each link segment (frame origins i − 1 → i), if any.
    pub fn closest_to_segments(
        &self,
        links: &[(Vector3<f64>, Vector3<f64>); N_JOINTS],
    ) -> [Option<Vector3<f64>>; N_JOINTS] {
        nearest_to_segments(&self.moved, links)
    }
}

/// The point of `points` nearest to each link segment (frame origins i − 1 → i), if any.
pub fn nearest_to_segments(
    points: &[Vector3<f64>],
    links: &[(Vector3<f64>, Vector3<f64>); N_JOINTS],
) -> [Option<Vector3<f64>>; N_JOINTS] {
    std::array::from_fn(|i| {
        let (a, b) = links[i];
        points
            .iter()
            .map(|p| ((p - closest_on_segment(&a, &b, p)).norm_squared(), *p))
            .min_by(|x, y| x.0.total_cmp(&y.0))
            .map(|(_, p)| p)
    })
}
