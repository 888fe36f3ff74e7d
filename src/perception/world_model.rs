//! The world model as perception runs it: the self-filter, then the occupancy map's update, per
//! scan; and the map's barrier near the arm: its occupied cells join the current returns in the
//! cloud the dampers and the reconfiguration's routes see, its boundary of unknown space goes to
//! the dampers with its own distances. (The planner's polytope still grows from the primary
//! scan alone.)

use nalgebra::Vector3;

use super::occupancy::{OccupancyMap, RayCache};
use super::{Scan, SelfFilter};
use crate::params::{LidarParams, MapParams};
use crate::robot::{Chain, Iso, Workspace, N_JOINTS};
use crate::Result;

/// The map with its self-filter and buffers.
#[derive(Clone)]
pub struct WorldModel {
    /// The three-state voxel map.
    pub map: OccupancyMap,
    /// The robot's own bodies, to drop returns on them.
    pub filter: SelfFilter,
    /// Per ray of the last scan: whether its return landed on the arm.
    pub on_arm: Vec<bool>,
    /// Per LiDAR: what its rays last carved.
    rays: Vec<RayCache>,
    /// Per LiDAR: how far range noise may put a reading beyond the surface (3σ) [m].
    noise_margins: Vec<f64>,
    /// The body poses the arm's volume was last marked at.
    marked: Option<[Iso; N_JOINTS + 1]>,
    /// Per LiDAR: its reading quantum d_res [m].
    d_res: Vec<f64>,
    /// Per LiDAR: whether its rays stop at the arm (`lidar.self_occlusion`).
    self_occluding: Vec<bool>,
}

impl WorldModel {
    /// A map over `ws` for scans of `lidars` (the primary first, then the rig), with the prior: the space within `prior_margin`
    /// of the arm at the body poses `bodies0` (q_init) is free (the scenario guarantees it).
    pub fn new(
        params: MapParams,
        lidars: &[&LidarParams],
        chain: &Chain,
        ws: &Workspace,
        bodies0: &[Iso; N_JOINTS + 1],
        prior_margin: f64,
    ) -> Result<WorldModel> {
        params.validate()?;
        let mut filter = SelfFilter::new(chain)?;
        filter.set_bodies(bodies0);
        let mut map = OccupancyMap::for_workspace(params, ws);
        map.mark_prior(0.0, prior_margin, |p, m| filter.near_arm(p, m));
        Ok(WorldModel {
            map,
            filter,
            on_arm: Vec::new(),
            rays: vec![RayCache::default(); lidars.len()],
            noise_margins: lidars.iter().map(|l| 3.0 * l.noise).collect(),
            marked: None,
            d_res: lidars.iter().map(|l| l.d_res).collect(),
            self_occluding: lidars.iter().map(|l| l.self_occlusion).collect(),
        })
    }

    /// Padding of the self-filter for LiDAR `sensor`: its d_res + its noise margin +
    /// `map.self_padding`.
    pub fn self_padding(&self, sensor: usize) -> f64 {
        self.d_res[sensor] + self.noise_margins[sensor] + self.map.params().self_padding
    }

    /// Flags the returns of `scan` (taken by LiDAR `sensor`, 0 the primary) on the arm at the
    /// body poses `bodies`, then updates the map. A scan that perception's self-filter has
    /// already flagged (a self-occluding LiDAR, with the same padding) keeps those flags.
    pub fn integrate(&mut self, scan: &Scan, sensor: usize, bodies: &[Iso; N_JOINTS + 1]) {
        self.filter.set_bodies(bodies);
        if scan.on_arm.len() == scan.distances.len() {
            self.on_arm.clear();
            self.on_arm.extend_from_slice(&scan.on_arm);
        } else if self.self_occluding.get(sensor).copied().unwrap_or(true) {
            let pad = self.self_padding(sensor);
            self.filter.flag(scan, pad, &mut self.on_arm);
        } else {
            // Rays that pass through the arm return from obstacles only: a filter would drop
            // the obstacle's returns within its padding of a body (3 cm under 5 mm range
            // noise), and their rays would carve the obstacle's cells free, next to the body.
            self.on_arm.clear();
            self.on_arm.resize(scan.distances.len(), false);
        }
        // The arm's own volume, when a body has moved by a quarter cell (a turn moves a shape's
        // point by at most the angle times the shapes' reach from their frames), or always
        // where things move, to keep its time fresh.
        let h = 0.25 * self.map.voxel();
        let reach = self.filter.reach();
        let moved_arm = self.marked.is_none_or(|m| {
            m.iter().zip(bodies).any(|(a, b)| {
                (a.translation.vector - b.translation.vector).norm() > h
                    || (a.rotation.matrix() - b.rotation.matrix()).amax() * reach > h
            })
        });
        if moved_arm || self.map.moving() {
            let filter = &self.filter;
            for (c, r) in filter.spheres() {
                let r = Vector3::repeat(r);
                self.map
                    .mark_arm(scan.time, &(c - r), &(c + r), |p| filter.near_arm(p, 0.0));
            }
            self.marked = Some(*bodies);
        }
        self.map.integrate(
            scan,
            &self.on_arm,
            self.d_res[sensor],
            self.noise_margins[sensor],
            &mut self.rays[sensor],
        );
    }

    /// Appends to `cloud` the returns of `scan` not on the arm, then the map's occupied cells
    /// within `map.reach` of the body frames `bodies` at time `t` (less those this scan's returns
    /// already stand for); to `frontier` the boundary of unknown space there.
    pub fn cloud(
        &self,
        scan: &Scan,
        bodies: &[Iso; N_JOINTS + 1],
        t: f64,
        cloud: &mut Vec<Vector3<f64>>,
        frontier: &mut Vec<Vector3<f64>>,
    ) {
        cloud.extend(
            (0..scan.len())
                .filter(|&k| scan.is_return(k) && !self.on_arm[k])
                .map(|k| scan.points[k]),
        );
        let (lo, hi) = body_box(bodies, self.map.params().reach);
        self.map.barrier(&lo, &hi, t, true, cloud, frontier);
    }
}

impl std::fmt::Debug for WorldModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorldModel")
            .field("dims", &self.map.dims())
            .field("voxel", &self.map.voxel())
            .finish_non_exhaustive()
    }
}

/// The bounding box of the body frames' origins grown by `r`.
fn body_box(bodies: &[Iso; N_JOINTS + 1], r: f64) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for b in bodies {
        lo = lo.inf(&b.translation.vector);
        hi = hi.sup(&b.translation.vector);
    }
    (lo - Vector3::repeat(r), hi + Vector3::repeat(r))
}

/// Per link segment (frame origins i − 1 → i), up to two points of `frontier` for its dampers:
/// the nearest one, and the nearest one seen from the segment in a direction more than 60° away
/// from the first (the link may be hemmed in from two sides).
pub fn frontier_points(
    frontier: &[Vector3<f64>],
    links: &[(Vector3<f64>, Vector3<f64>); N_JOINTS],
) -> [[Option<Vector3<f64>>; 2]; N_JOINTS] {
    std::array::from_fn(|i| {
        let (a, b) = links[i];
        let mut first: Option<(f64, Vector3<f64>, Vector3<f64>)> = None;
        for p in frontier {
            let c = super::closest_on_segment(&a, &b, p);
            let d2 = (p - c).norm_squared();
            if first.is_none_or(|(best, _, _)| d2 < best) {
                first = Some((d2, *p, c));
            }
        }
        let Some((_, p1, c1)) = first else {
            return [None, None];
        };
        let u1 = (p1 - c1).normalize();
        let mut second: Option<(f64, Vector3<f64>)> = None;
        for p in frontier {
            let c = super::closest_on_segment(&a, &b, p);
            let v = p - c;
            let d2 = v.norm_squared();
            if d2 > 1e-18
                && v.dot(&u1) < 0.5 * d2.sqrt()
                && second.is_none_or(|(best, _)| d2 < best)
            {
                second = Some((d2, *p));
            }
        }
        [Some(p1), second.map(|(_, p)| p)]
    })
}
