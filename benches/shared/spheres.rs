//! A scene of spheres scanned with the twin's own LiDAR, shared by the planner bench and the
//! vertex-count example (included with `#[path]`).

use nalgebra::Vector3;
use twin::params::LidarParams;
use twin::perception::Scan;

/// Scans spheres (and the ground 0.05 m below the base) with the twin's own LiDAR.
pub fn scan_spheres(
    origin: &Vector3<f64>,
    spheres: &[(Vector3<f64>, f64)],
    lidar: &LidarParams,
) -> Scan {
    use twin::world::{Lidar, Obstacle, SceneGeometry};
    let obstacles: Vec<Obstacle> = spheres
        .iter()
        .enumerate()
        .map(|(i, (c, r))| Obstacle::sphere(format!("s{i}"), *c, *r))
        .collect();
    Lidar::new(lidar).expect("valid LiDAR parameters").scan(
        &SceneGeometry::new(&obstacles, -0.05),
        origin,
        0.0,
    )
}
