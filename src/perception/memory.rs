//! Short-term memory of LiDAR returns (beyond the thesis, which clusters the current scan only).
//!
//! The LiDAR rides on the end effector, so an obstacle beside the upper arm is often out of
//! its view at the moment the arm passes it: `cluttered` seed 2 drove link 2 into an obstacle
//! the current scans no longer saw (105 contact steps). The memory keeps the returns of recent
//! scans, one per voxel, and hands them to Algorithm 3.6 alongside the current returns, so the
//! dampers still act on what was seen a moment ago.
//!
//! Free-space carving keeps it honest for moving obstacles: a remembered point whose direction
//! from the sensor is covered by a ray of the current scan that reads farther than the point is
//! known free now and is forgotten. Points out of the current view (occluded rays read nearer,
//! beyond range, outside the elevation field) stay until `memory_time` has passed.
//!
//! Written by hand: a sorted voxel map (a `BTreeMap`, so that the iteration order, and with it
//! the k-means seeding, is the same in every run) and one nearest-ray lookup per point.

use std::collections::BTreeMap;

use nalgebra::Vector3;

use super::Scan;
use crate::params::{LidarParams, PerceptionParams};

/// The ray grid of the LiDAR (Table 3.1), to find the ray that covers a direction.
#[derive(Clone, Debug)]
pub(crate) struct RayGrid {
    az_step: f64,
    el_step: f64,
    el_half: f64,
    n_az: usize,
    n_el: usize,
}

impl RayGrid {
    pub(crate) fn new(l: &LidarParams) -> RayGrid {
        RayGrid {
            az_step: l.azimuth_step_deg,
            el_step: l.elevation_step_deg,
            el_half: l.elevation_half_fov_deg,
            n_az: l.n_azimuth(),
            n_el: l.n_elevation(),
        }
    }

    /// Index of the ray nearest to unit direction `u`, if the field of view covers it.
    fn ray_of(&self, u: &Vector3<f64>) -> Option<usize> {
        let el = u.z.clamp(-1.0, 1.0).asin().to_degrees();
        let e = ((el + self.el_half) / self.el_step).round();
        if e < 0.0 || e >= self.n_el as f64 {
            return None;
        }
        let az = u.y.atan2(u.x).to_degrees().rem_euclid(360.0);
        let a = (az / self.az_step).round() as usize;
        if a >= self.n_az {
            // Past the last azimuth: wraps to the first only for a full turn.
            if (self.n_az as f64 * self.az_step - 360.0).abs() < 1e-9 {
                return Some(e as usize * self.n_az);
            }
            return None;
        }
        Some(e as usize * self.n_az + a)
    }

    /// Whether every ray of the 3 × 3 block around unit direction `u` that the field covers
    /// reads more than `beyond`.
    pub(crate) fn block_reads_beyond(
        &self,
        u: &Vector3<f64>,
        distances: &[f64],
        beyond: f64,
    ) -> bool {
        let Some(i) = self.ray_of(u) else {
            return false;
        };
        let (e0, a0) = ((i / self.n_az) as i64, (i % self.n_az) as i64);
        let full = (self.n_az as f64 * self.az_step - 360.0).abs() < 1e-9;
        for de in -1..=1 {
            let e = e0 + de;
            if e < 0 || e >= self.n_el as i64 {
                continue;
            }
            for da in -1..=1 {
                let mut a = a0 + da;
                if full {
                    a = a.rem_euclid(self.n_az as i64);
                } else if a < 0 || a >= self.n_az as i64 {
                    continue;
                }
                let j = e as usize * self.n_az + a as usize;
                if j >= distances.len() || distances[j] <= beyond {
                    return false;
                }
            }
        }
        true
    }
}

/// Returns of recent scans, one per voxel, with the time each was last seen.
#[derive(Clone, Debug)]
pub struct ReturnMemory {
    grid: RayGrid,
    /// How long an unconfirmed return is kept [s].
    pub memory_time: f64,
    /// Edge of a voxel [m].
    pub voxel: f64,
    /// Slack of the carving test [m]: a ray must read this much beyond a point to free it.
    carve_slack: f64,
    voxels: BTreeMap<(i32, i32, i32), (Vector3<f64>, f64)>,
}

impl ReturnMemory {
    /// A memory for scans of `lidar`, with `params.memory_time` and `params.memory_voxel`.
    pub fn new(params: &PerceptionParams, lidar: &LidarParams) -> ReturnMemory {
        ReturnMemory {
            grid: RayGrid::new(lidar),
            memory_time: params.memory_time,
            voxel: params.memory_voxel,
            carve_slack: params.memory_voxel + lidar.d_res,
            voxels: BTreeMap::new(),
        }
    }

    fn key(&self, p: &Vector3<f64>) -> (i32, i32, i32) {
        let f = |v: f64| (v / self.voxel).floor() as i32;
        (f(p.x), f(p.y), f(p.z))
    }

    /// Forgets what `scan` shows free or what is older than `memory_time`, then stores the
    /// scan's returns.
    pub fn update(&mut self, scan: &Scan) {
        let (grid, slack, horizon) = (&self.grid, self.carve_slack, self.memory_time);
        self.voxels.retain(|_, (p, t)| {
            if scan.time - *t > horizon {
                return false;
            }
            let v = *p - scan.origin;
            let n = v.norm();
            if n < 1e-9 || n + slack >= scan.range {
                return true;
            }
            match grid.ray_of(&(v / n)) {
                Some(i) if i < scan.distances.len() => scan.distances[i] <= n + slack,
                _ => true,
            }
        });
        for r in scan.returns() {
            let k = self.key(r);
            self.voxels.insert(k, (*r, scan.time));
        }
    }

    /// Remembered returns that `scan` did not see (its own returns are used as they are).
    pub fn extend_unseen(&self, scan: &Scan, out: &mut Vec<Vector3<f64>>) {
        out.extend(
            self.voxels
                .values()
                .filter(|(_, t)| *t < scan.time)
                .map(|(p, _)| *p),
        );
    }

    /// Number of voxels held.
    pub fn len(&self) -> usize {
        self.voxels.len()
    }

    /// Whether nothing is remembered.
    pub fn is_empty(&self) -> bool {
        self.voxels.is_empty()
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.voxels.clear();
    }
}
