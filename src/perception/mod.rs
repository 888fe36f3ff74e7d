//! Perception: what the robot knows of the world. The only thing that crosses from the world to
//! the robot's side is a [`Scan`] (and the joint state); from it, k-means clusters and the closest
//! obstacle point of each cluster to each link (Algorithm 3.6) are all the controller gets.

pub mod closest;
pub mod cluster;
pub mod scan;

pub use closest::{closest_on_segment, closest_to_points, closest_to_segments, ObstaclePoints};
pub use cluster::{Clusters, KMeans};
pub use scan::Scan;

use nalgebra::Vector3;

use crate::params::PerceptionParams;
use crate::robot::N_JOINTS;

/// Algorithm 3.6 as one object with its buffers: cluster a scan's returns, then find each link's
/// closest return in each cluster.
#[derive(Clone, Debug, Default)]
pub struct ObstacleFinder {
    pub params: PerceptionParams,
    kmeans: KMeans,
    cloud: Vec<Vector3<f64>>,
    pub clusters: Clusters,
}

impl ObstacleFinder {
    /// Checks N_obs (1 ..= [`closest::MAX_CLUSTERS`]).
    pub fn new(params: PerceptionParams) -> crate::Result<ObstacleFinder> {
        if params.n_obs == 0 || params.n_obs > closest::MAX_CLUSTERS {
            return Err(crate::Error::invalid(
                "perception.n_obs",
                format!("{} must be in 1..={}", params.n_obs, closest::MAX_CLUSTERS),
            ));
        }
        Ok(ObstacleFinder {
            params,
            ..ObstacleFinder::default()
        })
    }

    /// Clusters the real returns of `scan` (k-means, N_obs clusters).
    pub fn cluster(&mut self, scan: &Scan) {
        self.cloud.clear();
        self.cloud.extend(scan.returns().copied());
        let p = &self.params;
        self.kmeans.run(
            &self.cloud,
            p.n_obs,
            p.kmeans_seed,
            p.kmeans_max_iter,
            &mut self.clusters,
        );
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
