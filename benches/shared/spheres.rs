//! A scene of spheres scanned with the twin's own LiDAR, shared by the planner bench and the
//! vertex-count example (included with `#[path]`). The scene itself lives in the library
//! (`twin::bench::fixtures`), which `twin bench` measures on too.

use nalgebra::Vector3;
use twin::params::LidarParams;
use twin::perception::Scan;

/// Scans spheres (and the ground 0.05 m below the base) with the twin's own LiDAR.
pub fn scan_spheres(
    origin: &Vector3<f64>,
    spheres: &[(Vector3<f64>, f64)],
    lidar: &LidarParams,
) -> Scan {
    twin::bench::fixtures::scan_spheres(origin, spheres, lidar).expect("valid LiDAR parameters")
}
