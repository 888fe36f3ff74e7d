//! Perception: what the robot knows of the world. The only thing that crosses from the world to
//! the robot's side is a [`Scan`] (and the joint state); from it, k-means clusters and the closest
//! obstacle point of each cluster to each link (Algorithm 3.6) are all the controller gets.

pub mod closest;
pub mod cluster;
pub mod denoise;
pub mod memory;
pub mod motion;
pub mod occupancy;
pub mod scan;
pub mod self_filter;
pub mod world_model;

pub use closest::{closest_on_segment, closest_to_points, closest_to_segments, ObstaclePoints};
pub use cluster::{Clusters, KMeans};
pub use memory::ReturnMemory;
pub use motion::MotionDetector;
pub use occupancy::OccupancyMap;
pub use scan::Scan;
pub use self_filter::SelfFilter;
pub use world_model::WorldModel;

use nalgebra::Vector3;

use crate::params::{LidarParams, PerceptionParams};
use crate::robot::{Iso, N_JOINTS};

/// Seed of the k-means++ initialisation: fixed, so that runs repeat.
pub const KMEANS_SEED: u64 = 0x5eed;

/// What perception hands the controller from one scan ([`ObstacleFinder::publish`]).
#[derive(Clone, Debug, Default)]
pub struct Percept {
    /// The returns clustered: the scan's own, then the remembered ones it did not see.
    pub cloud: Vec<Vector3<f64>>,
    /// The k-means clusters of `cloud` (N_obs of them, Algorithm 3.6 line 3).
    pub clusters: Clusters,
    /// Returns that moved into space an earlier scan saw free (empty without motion detection).
    pub moved: Vec<Vector3<f64>>,
    /// The boundary of unknown space near the arm (empty without the world model).
    pub frontier: Vec<Vector3<f64>>,
}

impl Percept {
    /// Closest return of each cluster to each link segment (frame i−1 → frame i origins).
    pub fn closest_to_segments(
        &self,
        links: &[(Vector3<f64>, Vector3<f64>); N_JOINTS],
        out: &mut ObstaclePoints,
    ) {
        closest_to_segments(&self.cloud, &self.clusters, links, out);
    }

    /// The moved-in return nearest to each link segment, if any.
    pub fn moved_closest_to_segments(
        &self,
        links: &[(Vector3<f64>, Vector3<f64>); N_JOINTS],
    ) -> [Option<Vector3<f64>>; N_JOINTS] {
        motion::nearest_to_segments(&self.moved, links)
    }
}

/// Algorithm 3.6 as one object with its buffers: cluster a scan's returns, then find each link's
/// closest return in each cluster.
#[derive(Clone, Debug, Default)]
pub struct ObstacleFinder {
    /// The perception settings (`perception.*`: N_obs, memory, motion detection).
    pub params: PerceptionParams,
    kmeans: KMeans,
    cloud: Vec<Vector3<f64>>,
    frontier: Vec<Vector3<f64>>,
    /// The clusters of the last published cloud.
    pub clusters: Clusters,
    /// Returns of past scans (when `params.memory_time` > 0 and a LiDAR grid was given).
    pub memory: Option<ReturnMemory>,
    last_memory_update: f64,
    /// The last clusters' centroids, the warm start of the next k-means.
    prev_centroids: Vec<Vector3<f64>>,
    /// Moving-obstacle detection (when `params.motion_lag` > 0 and a LiDAR grid was given).
    pub motion: Option<MotionDetector>,
    /// The world model (`map.enabled`): it replaces the return memory.
    pub world_model: Option<WorldModel>,
    /// The self-filter of the LiDARs whose rays stop at the arm (`self_occlusion`), with its
    /// padding per LiDAR (`None` for one that sees through the arm); see
    /// [`ObstacleFinder::set_self_filter`].
    self_filter: Option<(SelfFilter, Vec<Option<f64>>)>,
    /// Without the world model: the returns of each rig LiDAR's latest scan (rig LiDAR i at
    /// `i - 1`), clustered with the primary scan's.
    rig_returns: Vec<Vec<Vector3<f64>>>,
    /// Per LiDAR (0 the primary, then the rig): the range denoiser of a noisy one; see
    /// [`ObstacleFinder::set_denoisers`].
    denoisers: Vec<Option<denoise::RangeDenoiser>>,
}

impl ObstacleFinder {
    /// Checks N_obs (1 ..= [`closest::MAX_CLUSTERS`]).
    pub fn new(params: PerceptionParams) -> crate::Result<ObstacleFinder> {
        params.validate()?;
        Ok(ObstacleFinder {
            params,
            last_memory_update: f64::NEG_INFINITY,
            ..ObstacleFinder::default()
        })
    }

    /// [`ObstacleFinder::new`] with the return memory for scans of `lidar` (active when
    /// `params.memory_time` > 0).
    pub fn with_memory(params: PerceptionParams, lidar: &LidarParams) -> crate::Result<Self> {
        let mut f = ObstacleFinder::new(params)?;
        if f.params.memory_time > 0.0 {
            f.memory = Some(ReturnMemory::new(&f.params, lidar));
        }
        f.motion = MotionDetector::new(&f.params, lidar);
        Ok(f)
    }

    /// The self-filter for scans of the LiDARs with `pads[i] = Some(pad)` (0 the primary, then
    /// the rig): their returns within `pad` of the arm, at the body poses the scan was taken
    /// at, are flagged on the arm ([`Scan::on_arm`]) before anything else reads them, so that
    /// neither the clusters, the memory, the motion detection, the world model nor the
    /// planner's polytope takes the arm for an obstacle. A LiDAR whose rays pass through the
    /// arm needs none (and a padding would drop real returns beside the arm).
    pub fn set_self_filter(&mut self, filter: SelfFilter, pads: Vec<Option<f64>>) {
        self.self_filter = pads.iter().any(Option::is_some).then_some((filter, pads));
    }

    /// Range denoisers for the noisy LiDARs among `lidars` (0 the primary, then the rig):
    /// after the self-filter and before anything else reads a scan, its returns are moved onto
    /// the planes their neighbourhoods fit ([`denoise`]). A noiseless LiDAR's scans stay as read.
    pub fn set_denoisers(&mut self, lidars: &[&LidarParams]) {
        self.denoisers = lidars
            .iter()
            .map(|l| denoise::RangeDenoiser::new(l))
            .collect();
    }

    /// The self-filter, then the denoiser, of LiDAR `sensor` on `scan`.
    fn prepare(&mut self, scan: &mut Scan, sensor: usize, bodies: &[Iso; N_JOINTS + 1]) {
        self.filter_self(scan, sensor, bodies);
        if let Some(Some(d)) = self.denoisers.get_mut(sensor) {
            d.apply(scan);
        }
    }

    /// Flags the returns of `scan` (from LiDAR `sensor`) on the arm at `bodies`, if that
    /// LiDAR has the self-filter.
    fn filter_self(&mut self, scan: &mut Scan, sensor: usize, bodies: &[Iso; N_JOINTS + 1]) {
        if let Some((filter, pads)) = &mut self.self_filter {
            if let Some(Some(pad)) = pads.get(sensor) {
                filter.set_bodies(bodies);
                let mut flags = std::mem::take(&mut scan.on_arm);
                filter.flag(scan, *pad, &mut flags);
                scan.on_arm = flags;
            }
        }
    }

    /// Takes a scan of rig LiDAR `sensor` (1, 2, …) taken with the arm's bodies at `bodies`:
    /// into the world model, if there is one, else its returns join the next clustering of
    /// the primary scan (only the primary scan is clustered and remembered).
    pub fn observe(&mut self, scan: &mut Scan, sensor: usize, bodies: &[Iso; N_JOINTS + 1]) {
        self.prepare(scan, sensor, bodies);
        if let Some(wm) = &mut self.world_model {
            wm.integrate(scan, sensor, bodies);
        } else if sensor >= 1 {
            if self.rig_returns.len() < sensor {
                self.rig_returns.resize(sensor, Vec::new());
            }
            let slot = &mut self.rig_returns[sensor - 1];
            slot.clear();
            slot.extend(scan.returns().copied());
        }
    }

    /// [`ObstacleFinder::cluster_at`] for a finder without a world model or a self-filter
    /// (which alone need the arm's pose).
    pub fn cluster(&mut self, scan: &Scan) {
        self.cluster_scan(scan, &[Iso::identity(); N_JOINTS + 1]);
    }

    /// Clusters the real returns of `scan` (taken with the arm's bodies at `bodies`), and the
    /// remembered returns it did not see, or with the world model the map's barrier near the
    /// arm (k-means, N_obs clusters).
    pub fn cluster_at(&mut self, scan: &mut Scan, bodies: &[Iso; N_JOINTS + 1]) {
        self.prepare(scan, 0, bodies);
        self.cluster_scan(scan, bodies);
    }

    /// [`ObstacleFinder::cluster_at`] after the self-filter.
    fn cluster_scan(&mut self, scan: &Scan, bodies: &[Iso; N_JOINTS + 1]) {
        self.cloud.clear();
        self.frontier.clear();
        if let Some(wm) = &mut self.world_model {
            wm.integrate(scan, 0, bodies);
            if let Some(m) = &mut self.motion {
                m.update_masked(scan, &wm.on_arm);
                wm.map.note_motion(&m.moved);
            }
            wm.cloud(scan, bodies, scan.time, &mut self.cloud, &mut self.frontier);
        } else {
            self.cloud.extend(scan.returns().copied());
            for r in &self.rig_returns {
                self.cloud.extend_from_slice(r);
            }
            if let Some(m) = &mut self.motion {
                m.update(scan);
            }
        }
        if let (Some(m), None) = (&mut self.memory, &self.world_model) {
            if scan.time - self.last_memory_update >= self.params.memory_period - 1e-9 {
                m.update(scan);
                self.last_memory_update = scan.time;
            }
            m.extend_unseen(scan, &mut self.cloud);
        }
        let p = &self.params;
        if p.kmeans_warm_start {
            self.kmeans.run_from(
                &self.cloud,
                &self.prev_centroids,
                p.n_obs,
                KMEANS_SEED,
                match p.kmeans_warm_iter {
                    0 => p.kmeans_max_iter,
                    n => n.min(p.kmeans_max_iter),
                },
                &mut self.clusters,
            );
        } else {
            self.kmeans.run(
                &self.cloud,
                p.n_obs,
                KMEANS_SEED,
                p.kmeans_max_iter,
                &mut self.clusters,
            );
        }
        // Kept apart from `clusters`, which [`ObstacleFinder::publish`] hands away.
        self.prev_centroids.clone_from(&self.clusters.centroids);
    }

    /// Moves the last [`ObstacleFinder::cluster`]'s results (cloud, clusters, moved-in returns)
    /// into `out`, taking `out`'s old buffers as workspace: the loop double-buffers them, so
    /// the controller can use one scan's results while the next scan is clustered.
    pub fn publish(&mut self, out: &mut Percept) {
        std::mem::swap(&mut self.cloud, &mut out.cloud);
        std::mem::swap(&mut self.frontier, &mut out.frontier);
        std::mem::swap(&mut self.clusters, &mut out.clusters);
        match &mut self.motion {
            Some(m) => std::mem::swap(&mut m.moved, &mut out.moved),
            None => out.moved.clear(),
        }
    }

    /// The returns clustered by the last [`ObstacleFinder::cluster`].
    pub fn cloud(&self) -> &[Vector3<f64>] {
        &self.cloud
    }

    /// Closest return of each cluster to each link point (thesis: joint origins p_1 … p_6).
    pub fn closest_to_points(&self, links: &[Vector3<f64>; N_JOINTS], out: &mut ObstaclePoints) {
        closest_to_points(&self.cloud, &self.clusters, links, out);
    }

    /// Closest return of each cluster to each link segment (frame i−1 → frame i origins).
    pub fn closest_to_segments(
        &self,
        links: &[(Vector3<f64>, Vector3<f64>); N_JOINTS],
        out: &mut ObstaclePoints,
    ) {
        closest_to_segments(&self.cloud, &self.clusters, links, out);
    }
}
