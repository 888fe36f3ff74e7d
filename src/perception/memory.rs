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
///
/// The nearest ray is found without trigonometry (the loop asks for it for every return of
/// every scan and every remembered point: `asin` and `atan2` were 7 % of a `cluttered` run):
/// rounding the elevation angle to the grid is counting the cell boundaries below it, which for
/// the increasing sine is comparing z with the sines of the boundaries; rounding the azimuth is
/// counting boundaries too, compared as a "diamond angle" (a function of y/x that increases
/// with the angle over the turn, like the angle itself). Both agree with rounding the angles
/// except within a rounding error of a cell boundary (tested against the angles).
#[derive(Clone, Debug)]
pub(crate) struct RayGrid {
    n_az: usize,
    n_el: usize,
    /// Whether the azimuths close the full turn (past the last one wraps to the first).
    full: bool,
    /// sin of the elevation boundaries between rows e and e + 1, e = 0 .. n_el − 1 (+∞ above
    /// the zenith, −∞ below the nadir).
    el_bounds: Vec<f64>,
    /// sin of the boundary below row 0: directions at or below it are outside the field.
    el_floor: f64,
    /// Diamond angles of the azimuth boundaries between columns a and a + 1 (+∞ past the turn).
    az_bounds: Vec<f64>,
}

/// A function of the direction (x, y) that increases with its angle atan2(y, x) over [0, 2π):
/// 0 at +x, 1 at +y, 2 at −x, 3 at −y, in [0, 4).
#[inline]
fn diamond_angle(x: f64, y: f64) -> f64 {
    if y >= 0.0 {
        if x >= 0.0 {
            if x + y == 0.0 {
                // (±0, ±0): atan2 gives π for x = −0 (a vertical direction, all azimuths).
                if x.is_sign_negative() {
                    2.0
                } else {
                    0.0
                }
            } else {
                y / (x + y)
            }
        } else {
            1.0 - x / (-x + y)
        }
    } else if x < 0.0 {
        2.0 - y / (-x - y)
    } else {
        3.0 + x / (x - y)
    }
}

impl RayGrid {
    pub(crate) fn new(l: &LidarParams) -> RayGrid {
        let (az_step, el_step, el_half) = (
            l.azimuth_step_deg,
            l.elevation_step_deg,
            l.elevation_half_fov_deg,
        );
        let (n_az, n_el) = (l.n_azimuth(), l.n_elevation());
        let el_sin = |deg: f64| {
            if deg >= 90.0 {
                f64::INFINITY
            } else if deg <= -90.0 {
                f64::NEG_INFINITY
            } else {
                deg.to_radians().sin()
            }
        };
        let el_bounds = (0..n_el)
            .map(|e| el_sin((e as f64 + 0.5) * el_step - el_half))
            .collect();
        let el_floor = el_sin(-0.5 * el_step - el_half);
        let az_bounds = (0..n_az)
            .map(|a| {
                let deg = (a as f64 + 0.5) * az_step;
                if deg >= 360.0 {
                    f64::INFINITY
                } else {
                    let r = deg.to_radians();
                    diamond_angle(r.cos(), r.sin())
                }
            })
            .collect();
        RayGrid {
            n_az,
            n_el,
            full: (n_az as f64 * az_step - 360.0).abs() < 1e-9,
            el_bounds,
            el_floor,
            az_bounds,
        }
    }

    /// Index of the ray nearest to unit direction `u`, if the field of view covers it.
    pub(crate) fn ray_of(&self, u: &Vector3<f64>) -> Option<usize> {
        let z = u.z.clamp(-1.0, 1.0);
        if z <= self.el_floor {
            return None;
        }
        let e = self.el_bounds.partition_point(|&b| b <= z);
        if e >= self.n_el {
            return None;
        }
        let d = diamond_angle(u.x, u.y);
        let a = self.az_bounds.partition_point(|&b| b <= d);
        if a >= self.n_az {
            // Past the last azimuth: wraps to the first only for a full turn.
            return self.full.then_some(e * self.n_az);
        }
        Some(e * self.n_az + a)
    }

    /// [`RayGrid::ray_of`] by rounding the angles (asin, atan2): the reference it is tested
    /// against.
    #[cfg(test)]
    fn ray_of_by_angles(&self, u: &Vector3<f64>, l: &LidarParams) -> Option<usize> {
        let (az_step, el_step, el_half) = (
            l.azimuth_step_deg,
            l.elevation_step_deg,
            l.elevation_half_fov_deg,
        );
        let el = u.z.clamp(-1.0, 1.0).asin().to_degrees();
        let e = ((el + el_half) / el_step).round();
        if e < 0.0 || e >= self.n_el as f64 {
            return None;
        }
        let az = u.y.atan2(u.x).to_degrees().rem_euclid(360.0);
        let a = (az / az_step).round() as usize;
        if a >= self.n_az {
            if self.full {
                return Some(e as usize * self.n_az);
            }
            return None;
        }
        Some(e as usize * self.n_az + a)
    }

    /// The rays of the 3 × 3 block around ray `i` that exist (`i` itself included), elevation
    /// outer, azimuth inner, each from −1 to +1; the azimuth wraps on a full turn.
    pub(crate) fn block(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        let (e0, a0) = ((i / self.n_az) as i64, (i % self.n_az) as i64);
        (-1i64..=1).flat_map(move |de| {
            (-1i64..=1).filter_map(move |da| {
                let e = e0 + de;
                if e < 0 || e >= self.n_el as i64 {
                    return None;
                }
                let mut a = a0 + da;
                if self.full {
                    a = a.rem_euclid(self.n_az as i64);
                } else if a < 0 || a >= self.n_az as i64 {
                    return None;
                }
                Some(e as usize * self.n_az + a as usize)
            })
        })
    }

    /// Number of rays of the grid.
    pub(crate) fn len(&self) -> usize {
        self.n_az * self.n_el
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
        self.block(i)
            .all(|j| j < distances.len() && distances[j] > beyond)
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The trigonometry-free lookup finds the ray that rounding the angles finds, for random
    /// directions, the ray directions themselves and directions just either side of the cell
    /// boundaries, for the thesis' grid and for partial fields.
    #[test]
    fn ray_lookup_equals_rounding_the_angles() {
        let grids = [
            LidarParams::default(),
            LidarParams {
                azimuth_fov_deg: 180.0,
                azimuth_step_deg: 7.0,
                elevation_step_deg: 4.0,
                elevation_half_fov_deg: 30.0,
                ..LidarParams::default()
            },
            LidarParams {
                azimuth_fov_deg: 358.0,
                elevation_step_deg: 12.0,
                elevation_half_fov_deg: 90.0,
                ..LidarParams::default()
            },
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for l in &grids {
            let g = RayGrid::new(l);
            let by_angles = |u: &Vector3<f64>| g.ray_of_by_angles(u, l);
            let mut dirs: Vec<Vector3<f64>> = l.directions();
            for _ in 0..200_000 {
                let v = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                if v.norm() > 1e-6 {
                    dirs.push(v.normalize());
                }
            }
            // Either side of every boundary, 1e-9 rad away.
            let (n_el, n_az) = (l.n_elevation(), l.n_azimuth());
            let dir =
                |el: f64, az: f64| Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            for e in 0..=n_el {
                let el = ((e as f64 - 0.5) * l.elevation_step_deg - l.elevation_half_fov_deg)
                    .to_radians();
                for a in 0..=n_az {
                    let az = ((a as f64 - 0.5) * l.azimuth_step_deg).to_radians();
                    for eps in [-1e-9, 1e-9] {
                        dirs.push(dir(el + eps, az + 0.01));
                        dirs.push(dir(el + 0.01, az + eps));
                    }
                }
            }
            dirs.extend([Vector3::z(), -Vector3::z(), Vector3::x(), -Vector3::x()]);
            let mut covered = 0;
            for u in &dirs {
                assert_eq!(g.ray_of(u), by_angles(u), "direction {u:?}");
                covered += g.ray_of(u).is_some() as usize;
            }
            assert!(covered > 0);
            // Every ray direction maps to its own ray.
            for (i, u) in l.directions().iter().enumerate() {
                assert_eq!(g.ray_of(u), Some(i));
            }
        }
    }
}
