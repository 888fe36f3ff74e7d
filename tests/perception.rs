//! Obstacle clustering and closest points (Algorithm 3.6).

mod common;

use nalgebra::Vector3;
use rand::Rng;
use twin::params::{LidarParams, PerceptionParams};
use twin::perception::{closest_on_segment, Clusters, KMeans, ObstacleFinder, ObstaclePoints};

fn blobs(
    rng: &mut rand_chacha::ChaCha8Rng,
    centres: &[Vector3<f64>],
    n: usize,
) -> Vec<Vector3<f64>> {
    let mut pts = Vec::new();
    for c in centres {
        for _ in 0..n {
            pts.push(
                c + Vector3::new(
                    rng.random_range(-0.01..0.01),
                    rng.random_range(-0.01..0.01),
                    rng.random_range(-0.01..0.01),
                ),
            );
        }
    }
    pts
}

/// Four well-separated blob centres [m].
fn blob_centres() -> [Vector3<f64>; 4] {
    [
        Vector3::new(0.2, 0.0, 0.1),
        Vector3::new(-0.2, 0.1, 0.2),
        Vector3::new(0.0, -0.25, 0.0),
        Vector3::new(0.0, 0.2, 0.35),
    ]
}

#[test]
fn kmeans_recovers_separated_blobs_and_repeats() {
    let mut rng = common::rng(31);
    let centres = blob_centres();
    let pts = blobs(&mut rng, &centres, 100);
    let mut km = KMeans::default();
    let mut a = Clusters::default();
    km.run(&pts, 4, 7, 50, &mut a);
    assert_eq!(a.centroids.len(), 4);
    // Every blob ends up in one cluster of its own.
    for (b, centre) in centres.iter().enumerate() {
        let l = a.labels[b * 100];
        assert!(
            a.labels[b * 100..(b + 1) * 100].iter().all(|&x| x == l),
            "blob {b} split"
        );
        assert!((a.centroids[l] - centre).norm() < 0.01);
    }
    let mut b = Clusters::default();
    KMeans::default().run(&pts, 4, 7, 50, &mut b);
    assert_eq!(a, b, "same seed, same clusters");
}

#[test]
fn kmeans_handles_small_and_degenerate_clouds() {
    let mut km = KMeans::default();
    let mut c = Clusters::default();
    km.run(&[], 4, 1, 50, &mut c);
    assert!(c.centroids.is_empty() && c.labels.is_empty());
    let two = [Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.2, 0.0, 0.0)];
    km.run(&two, 4, 1, 50, &mut c);
    assert_eq!(c.centroids.len(), 2);
    let same = [Vector3::new(0.1, 0.0, 0.0); 5];
    km.run(&same, 4, 1, 50, &mut c);
    assert_eq!(c.centroids.len(), 1, "coincident points give one cluster");
    assert!(c.labels.iter().all(|&l| l == 0));
}

/// The closest points equal a brute-force search over each cluster, for points and segments.
#[test]
fn closest_points_equal_brute_force() {
    let lidar = LidarParams::default();
    let mut rng = common::rng(32);
    let mut finder = ObstacleFinder::new(PerceptionParams::default()).unwrap();
    for _ in 0..30 {
        let p = Vector3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            rng.random_range(0.1..0.35),
        );
        let scene = common::scene::Scene::random(&mut rng, &p, 12, 0.3, 0.05);
        let scan = scene.scan(&p, &lidar);
        finder.cluster(&scan);
        let cloud = finder.cloud().to_vec();
        let links: [(Vector3<f64>, Vector3<f64>); 6] = std::array::from_fn(|i| {
            let a = p * (i as f64 / 6.0);
            (a, p * ((i + 1) as f64 / 6.0))
        });
        let mut out = ObstaclePoints::default();
        finder.closest_to_segments(&links, &mut out);
        for (i, (a, b)) in links.iter().enumerate() {
            let k = finder.clusters.centroids.len();
            assert_eq!(out.per_link[i].len(), k);
            for c in 0..k {
                let want = cloud
                    .iter()
                    .zip(&finder.clusters.labels)
                    .filter(|(_, &l)| l == c)
                    .map(|(q, _)| (q - closest_on_segment(a, b, q)).norm())
                    .fold(f64::INFINITY, f64::min);
                let got =
                    (out.per_link[i][c] - closest_on_segment(a, b, &out.per_link[i][c])).norm();
                assert!(
                    (got - want).abs() < 1e-15,
                    "link {i}, cluster {c}: {got} vs {want}"
                );
            }
        }
        let pts: [Vector3<f64>; 6] = std::array::from_fn(|i| links[i].1);
        finder.closest_to_points(&pts, &mut out);
        for (i, p) in pts.iter().enumerate() {
            let d = out.min_distance(i, p).unwrap();
            let want = cloud
                .iter()
                .map(|q| (q - p).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                (d - want).abs() < 1e-15,
                "the nearest cluster's nearest point is the nearest return"
            );
        }
    }
}

#[test]
fn closest_point_on_segment_is_optimal() {
    let mut rng = common::rng(33);
    for _ in 0..1000 {
        let r = |rng: &mut rand_chacha::ChaCha8Rng| {
            Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
        };
        let (a, b, p) = (r(&mut rng), r(&mut rng), r(&mut rng));
        let c = closest_on_segment(&a, &b, &p);
        let d = (p - c).norm();
        for k in 0..=20 {
            let q = a + (b - a) * (k as f64 / 20.0);
            assert!(d <= (p - q).norm() + 1e-12);
        }
    }
    assert!(ObstacleFinder::new(PerceptionParams {
        n_obs: 0,
        ..PerceptionParams::default()
    })
    .is_err());
}

/// The world model keeps what went out of range, forgets what later rays show free, and keeps
/// the space it never saw unknown (the occupied points and the boundary reach the cloud).
#[test]
fn the_world_model_keeps_out_of_view_surfaces_and_clears_what_rays_show_free() {
    use twin::perception::occupancy::{FREE, OCCUPIED, UNKNOWN};
    use twin::perception::WorldModel;
    use twin::robot::{Chain, JointVector, Workspace};
    use twin::world::{Lidar, Obstacle, SceneGeometry};
    let lidar_p = LidarParams::default();
    let mut lidar = Lidar::new(&lidar_p).unwrap();
    let chain = Chain::mycobot280();
    let bodies = chain.fk(&JointVector::zeros()).bodies;
    let params = twin::params::MapParams {
        enabled: true,
        ..Default::default()
    };
    let mut wm = WorldModel::new(
        params,
        &[&lidar_p],
        &chain,
        &Workspace::mycobot280(),
        &bodies,
        0.02,
    )
    .unwrap();
    let centre = Vector3::new(0.2, 0.0, 0.2);
    let with = SceneGeometry::new(&[Obstacle::sphere("s", centre, 0.05)], -10.0);
    let without = SceneGeometry::new(&[], -10.0);
    let a = Vector3::new(0.0, -0.2, 0.2);
    let far = Vector3::new(-0.3, 0.0, 0.2); // 0.5 m from the sphere's centre: out of range

    let s1 = lidar.scan(&with, &a, 0.0);
    assert!(s1.n_returns() > 5);
    wm.integrate(&s1, 0, &bodies);
    let r = *s1.returns().next().unwrap();
    assert_eq!(wm.map.state_at(&r, 0.0), OCCUPIED);
    assert_eq!(wm.map.state_at(&centre, 0.0), UNKNOWN, "behind the surface");
    assert_eq!(wm.map.state_at(&((a + r) * 0.5), 0.0), FREE);
    assert_eq!(
        wm.map.state_at(&Vector3::new(0.2, 0.25, 0.2), 0.0),
        UNKNOWN,
        "behind the sphere, seen by no ray"
    );

    // Out of range: nothing returns; the surface stays in the map, and in its barrier.
    let s2 = lidar.scan(&with, &far, 0.1);
    wm.integrate(&s2, 0, &bodies);
    assert_eq!(wm.map.state_at(&r, 0.1), OCCUPIED);
    let (mut cloud, mut frontier) = (Vec::new(), Vec::new());
    wm.map.barrier_all(0.1, &mut cloud, &mut frontier);
    assert!(cloud.iter().any(|p| (p - r).norm() < 1e-6));

    // The sphere has gone: rays through where it was clear it. Scans alternate between A and a
    // point 8 mm off (a scan repeated from within half a cell is one observation, and only rays
    // through a return clear it).
    let mut k = 0;
    while wm.map.state_at(&r, 0.2) == OCCUPIED {
        let o = a + Vector3::new(0.0, 0.0, 0.008 * (k % 2) as f64);
        let s = lidar.scan(&without, &o, 0.2 + 0.01 * k as f64);
        wm.integrate(&s, 0, &bodies);
        k += 1;
        assert!(k < 40, "never cleared");
    }
    assert!(k >= 4, "cleared after {k} scans");
}

/// The return memory keeps what went out of range, forgets what a later ray shows free, and
/// forgets everything after `memory_time`.
#[test]
fn return_memory_keeps_out_of_view_returns_and_carves_free_space() {
    use twin::world::{Lidar, Obstacle, SceneGeometry};
    let lidar_p = LidarParams::default();
    let mut lidar = Lidar::new(&lidar_p).unwrap();
    let params = PerceptionParams {
        memory_time: 5.0,
        memory_period: 0.0,
        ..PerceptionParams::default()
    };
    let mut finder = ObstacleFinder::with_memory(params, &lidar_p).unwrap();
    let centre = Vector3::new(0.2, 0.0, 0.2);
    let with = SceneGeometry::new(&[Obstacle::sphere("s", centre, 0.05)], -10.0);
    let without = SceneGeometry::new(&[], -10.0);
    let a = Vector3::new(0.0, 0.0, 0.2);
    let far = Vector3::new(-0.5, 0.0, 0.2); // 0.65 m from the sphere: beyond the 0.5 m range

    let s1 = lidar.scan(&with, &a, 0.0);
    assert!(s1.n_returns() > 20);
    finder.cluster(&s1);
    assert_eq!(finder.cloud().len(), s1.n_returns());

    // Out of range: nothing returns, the remembered surface points stay.
    let s2 = lidar.scan(&with, &far, 0.1);
    assert_eq!(s2.n_returns(), 0);
    finder.cluster(&s2);
    assert!(!finder.cloud().is_empty());
    for p in finder.cloud() {
        assert!(
            ((p - centre).norm() - 0.05).abs() < 0.02,
            "{p:?} is not on the sphere"
        );
    }

    // The sphere has gone: rays from A now pass where it was, so the memory forgets it.
    let s3 = lidar.scan(&without, &a, 0.2);
    finder.cluster(&s3);
    assert!(
        finder.cloud().is_empty(),
        "{} points left",
        finder.cloud().len()
    );

    // Expiry: remembered out of view, then older than memory_time.
    finder.cluster(&lidar.scan(&with, &a, 1.0));
    finder.cluster(&lidar.scan(&with, &far, 1.1));
    assert!(!finder.cloud().is_empty());
    finder.cluster(&lidar.scan(&with, &far, 7.0));
    assert!(finder.cloud().is_empty());

    // Bad settings are refused by name.
    for (k, v) in [
        ("memory_time", -1.0),
        ("memory_voxel", 0.0),
        ("memory_period", f64::NAN),
    ] {
        let mut p = PerceptionParams::default();
        match k {
            "memory_time" => p.memory_time = v,
            "memory_voxel" => p.memory_voxel = v,
            _ => p.memory_period = v,
        }
        let e = ObstacleFinder::new(p).unwrap_err().to_string();
        assert!(e.contains(k), "{e}");
    }
}

/// The blocked nearest-centroid pass labels every point with its nearest centroid, across block
/// boundaries (64 points) and for clouds shorter than one block.
#[test]
fn kmeans_labels_are_nearest_centroids_across_blocks() {
    let mut rng = common::rng(33);
    for n in [1usize, 5, 63, 64, 65, 128, 200] {
        let pts: Vec<Vector3<f64>> = (0..n)
            .map(|_| {
                Vector3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(0.0..0.4),
                )
            })
            .collect();
        let mut c = Clusters::default();
        KMeans::default().run(&pts, 4, 9, 50, &mut c);
        assert_eq!(c.labels.len(), n);
        for (p, &l) in pts.iter().zip(&c.labels) {
            let d = (p - c.centroids[l]).norm_squared();
            for (j, q) in c.centroids.iter().enumerate() {
                assert!(
                    d <= (p - q).norm_squared(),
                    "n = {n}: label {l} but centroid {j} is nearer"
                );
            }
        }
    }
}

/// One warm Lloyd iteration per scan (`kmeans_warm_iter = 1`) is k-means run online: on a fixed
/// cloud, repeated calls reach the fixed point a full run from the same start reaches.
#[test]
fn one_warm_iteration_per_scan_converges_to_the_full_run() {
    let mut rng = common::rng(34);
    let centres = blob_centres();
    let pts = blobs(&mut rng, &centres, 80);
    // A poor start: all four centroids near one blob.
    let init: Vec<Vector3<f64>> = (0..4)
        .map(|i| centres[0] + Vector3::new(0.01 * i as f64, 0.0, 0.0))
        .collect();
    let mut km = KMeans::default();
    let mut full = Clusters::default();
    km.run_from(&pts, &init, 4, 1, 200, &mut full);
    assert!(full.iterations > 1);
    let mut online = Clusters::default();
    let mut start = init.clone();
    for _ in 0..200 {
        km.run_from(&pts, &start, 4, 1, 1, &mut online);
        assert_eq!(online.iterations, 1);
        start.clone_from(&online.centroids);
    }
    assert_eq!(online.labels, full.labels);
    for (a, b) in online.centroids.iter().zip(&full.centroids) {
        assert!((a - b).norm() < 1e-12);
    }
}

/// The motion detector flags returns where the scan `motion_lag` before saw free space: a box
/// that moved 3 cm towards and across the sensor is flagged, the same boxes at rest are not,
/// seen from a sensor that moved 2 cm between the scans (over a floor at grazing rays).
#[test]
fn motion_detector_flags_what_moved_in_and_not_what_stayed() {
    use twin::world::{Lidar, Obstacle, SceneGeometry};
    let lidar_p = LidarParams::default();
    let params = PerceptionParams {
        motion_lag: 0.3,
        ..PerceptionParams::default()
    };
    let boxes = |dx: f64| {
        SceneGeometry::new(
            &[
                Obstacle::cuboid(
                    "moving",
                    Vector3::new(0.15 - dx, dx, 0.2),
                    Vector3::new(0.04, 0.04, 0.04),
                ),
                Obstacle::sphere("still", Vector3::new(-0.1, 0.15, 0.15), 0.03),
            ],
            0.0,
        )
    };
    let origin = |t: f64| Vector3::new(0.0, 0.02 * t / 0.3, 0.2);
    let run = |moving: bool| {
        let mut finder = ObstacleFinder::with_memory(params.clone(), &lidar_p).unwrap();
        let mut lidar = Lidar::new(&lidar_p).unwrap();
        let mut last = Vec::new();
        for k in 0..=30 {
            let t = k as f64 * 0.01;
            let dx = if moving { 0.1 * t } else { 0.0 };
            finder.cluster(&lidar.scan(&boxes(dx), &origin(t), t));
            last = finder.motion.as_ref().unwrap().moved.clone();
        }
        last
    };
    let moved = run(true);
    assert!(moved.len() >= 5, "{} returns flagged", moved.len());
    // Every flagged return lies on the moving box's faces (its centre is at (0.12, 0.03, 0.2)).
    for p in &moved {
        let c = Vector3::new(0.12, 0.03, 0.2);
        assert!(
            (p - c).amax() < 0.02 + 0.011,
            "{p:?} is not on the moving box"
        );
    }
    assert!(run(false).is_empty(), "static returns flagged");
    // Off by default, and bad settings are refused by name.
    let finder = ObstacleFinder::with_memory(PerceptionParams::default(), &lidar_p).unwrap();
    assert!(finder.motion.is_none());
    for k in ["motion_lag", "motion_slack"] {
        let mut p = PerceptionParams::default();
        if k == "motion_lag" {
            p.motion_lag = -1.0;
        } else {
            p.motion_slack = f64::NAN;
        }
        let e = ObstacleFinder::new(p).unwrap_err().to_string();
        assert!(e.contains(k), "{e}");
    }
}

/// The default detection sees a mover as slow as `heldout/crossing`'s 5 cm/s sphere: a return
/// is flagged once it lies `motion_slack` (2.5 cm) inside space that the scan `motion_lag`
/// before saw free, so the slowest mover flagged is slack / lag (4.2 cm/s at 0.6 s). At the
/// former 0.3 s (8.3 cm/s) the sphere passed for static and cornered the wrist against a box.
/// The same sphere at rest is never flagged, with the sensor moving 1 cm/s beside it.
#[test]
fn default_motion_detection_sees_a_five_cm_per_second_mover() {
    use twin::sim::RunConfig;
    use twin::world::{Lidar, Obstacle, SceneGeometry};
    let cfg = RunConfig::default();
    let params = cfg.perception.clone();
    assert!(
        params.motion_slack / params.motion_lag < 0.05,
        "slowest mover flagged: {} m/s",
        params.motion_slack / params.motion_lag
    );
    let sphere = |t: f64, speed: f64| {
        SceneGeometry::new(
            &[Obstacle::sphere(
                "crosser",
                Vector3::new(0.25 - speed * t, 0.0, 0.2),
                0.025,
            )],
            0.0,
        )
    };
    let origin = |t: f64| Vector3::new(0.0, 0.01 * t, 0.2);
    let flagged = |speed: f64, lag: f64| {
        let p = PerceptionParams {
            motion_lag: lag,
            ..params.clone()
        };
        let mut finder = ObstacleFinder::with_memory(p, &cfg.lidar).unwrap();
        let mut lidar = Lidar::new(&cfg.lidar).unwrap();
        let mut steps = 0;
        for k in 0..=150 {
            let t = k as f64 * 0.01;
            finder.cluster(&lidar.scan(&sphere(t, speed), &origin(t), t));
            if !finder.motion.as_ref().unwrap().moved.is_empty() {
                steps += 1;
            }
        }
        steps
    };
    let seen = flagged(0.05, params.motion_lag);
    assert!(
        seen >= 50,
        "the 5 cm/s sphere flagged in {seen} of 151 scans"
    );
    assert_eq!(
        flagged(0.05, 0.3),
        0,
        "at a 0.3 s lag the sphere passes for static"
    );
    assert_eq!(
        flagged(0.0, params.motion_lag),
        0,
        "the sphere at rest flagged"
    );
}

/// A LiDAR whose rays stop at the arm (`self_occlusion`), without the world model: perception's
/// self-filter flags its returns on the arm, and neither the clusters nor the return memory
/// take them. A LiDAR on the base, 0.2 m out at the height of link 1's column, sees the column
/// (its ray back along −x stops there) and a sphere beside it: the sphere's returns reach the
/// cloud, the column's do not, also in the scans after (the memory).
#[test]
fn returns_on_the_arm_are_filtered_without_the_world_model() {
    use twin::perception::SelfFilter;
    use twin::robot::{Chain, JointVector};
    use twin::world::lidar::MountedLidar;
    use twin::world::{Obstacle, SceneGeometry};
    let chain = Chain::mycobot280();
    let bodies = chain.fk(&JointVector::zeros()).bodies;
    let scene = SceneGeometry::new(
        &[Obstacle::sphere(
            "beside",
            Vector3::new(0.2, 0.2, 0.07),
            0.03,
        )],
        -0.05,
    );
    let p = common::column_lidar();
    let mut lidar = MountedLidar::new(&p, &chain, "lidar").unwrap();
    let params = PerceptionParams {
        memory_time: 5.0,
        ..PerceptionParams::default()
    };
    let pad = p.d_res + 0.005;
    let mut finder = ObstacleFinder::with_memory(params, &p).unwrap();
    finder.set_self_filter(SelfFilter::new(&chain).unwrap(), vec![Some(pad)]);
    let mut arm = SelfFilter::new(&chain).unwrap();
    arm.set_bodies(&bodies);
    for k in 0..3 {
        let mut scan = lidar.scan(&scene, &bodies, 0.1 * k as f64);
        let raw_on_arm = (0..scan.len())
            .filter(|&i| scan.hit[i] && arm.near_arm(&scan.points[i], pad))
            .count();
        finder.cluster_at(&mut scan, &bodies);
        assert!(raw_on_arm > 20, "{raw_on_arm} rays stopped at the arm");
        assert_eq!(
            scan.on_arm.iter().filter(|f| **f).count(),
            raw_on_arm,
            "scan {k}: every return on the arm is flagged"
        );
        assert!((0..scan.len()).all(|i| !(scan.is_on_arm(i) && scan.is_return(i))));
        let cloud = finder.cloud();
        assert!(
            cloud.iter().all(|q| !arm.near_arm(q, pad)),
            "scan {k}: an arm point in the cloud"
        );
        let sphere = cloud
            .iter()
            .filter(|q| ((*q - Vector3::new(0.2, 0.2, 0.07)).norm() - 0.03).abs() < 0.011)
            .count();
        // A 3 cm sphere 0.2 m away spans about 17°: three by three rays of the 5° grid.
        assert!(sphere >= 5, "scan {k}: {sphere} returns of the sphere");
    }
    // Without the filter (a LiDAR set to see through the arm), the same scan's arm returns
    // would be taken for obstacles: the filter is what keeps them out.
    let mut plain = ObstacleFinder::with_memory(PerceptionParams::default(), &p).unwrap();
    plain.cluster(&lidar.scan(&scene, &bodies, 1.0));
    assert!(plain.cloud().iter().any(|q| arm.near_arm(q, pad)));
}

/// Without the world model a rig LiDAR's returns join the primary scan's in the clusters: a
/// sphere that only the second LiDAR sees (beyond the primary's 0.5 m range) reaches the cloud,
/// and leaves it when the rig's next scan no longer shows it.
#[test]
fn a_rig_lidars_returns_reach_the_clusters_without_the_world_model() {
    use twin::robot::Iso;
    use twin::world::{Lidar, Obstacle, SceneGeometry};
    let p = LidarParams::default();
    let far = Vector3::new(0.9, 0.0, 0.2);
    let with = SceneGeometry::new(&[Obstacle::sphere("far", far, 0.03)], -0.05);
    let without = SceneGeometry::new(&[], -0.05);
    let mut finder = ObstacleFinder::with_memory(PerceptionParams::default(), &p).unwrap();
    let mut primary = Lidar::new(&p).unwrap();
    let mut rig = Lidar::new(&p).unwrap();
    let bodies = [Iso::identity(); 7];
    let near_far = |c: &[Vector3<f64>]| c.iter().filter(|q| (*q - far).norm() < 0.045).count();
    let mut r = rig.scan(&with, &Vector3::new(0.7, 0.0, 0.2), 0.0);
    finder.observe(&mut r, 1, &bodies);
    let mut s = primary.scan(&with, &Vector3::new(0.0, 0.0, 0.2), 0.0);
    assert_eq!(near_far(&s.returns().copied().collect::<Vec<_>>()), 0);
    finder.cluster_at(&mut s, &bodies);
    let seen = near_far(finder.cloud());
    assert!(seen >= 5, "the rig's view of the sphere: {seen} returns");
    let mut r = rig.scan(&without, &Vector3::new(0.7, 0.0, 0.2), 0.01);
    finder.observe(&mut r, 1, &bodies);
    let mut s = primary.scan(&without, &Vector3::new(0.0, 0.0, 0.2), 0.01);
    finder.cluster_at(&mut s, &bodies);
    assert_eq!(near_far(finder.cloud()), 0);
}

/// A LiDAR whose rays pass through the arm (`self_occlusion` off) returns from obstacles only:
/// the world model keeps the returns next to a body, even within the self-filter's padding
/// (3 cm under 5 mm range noise), and marks their cells occupied. Before, they were dropped as
/// the arm's own and their rays carved the obstacle free beside the body (`heldout/crossing`
/// with the map under noise: 14 runs with contact in 100). A self-occluding LiDAR's returns
/// there are still flagged.
#[test]
fn returns_beside_the_arm_stay_obstacles_for_a_lidar_that_sees_through_it() {
    use twin::perception::occupancy::OCCUPIED;
    use twin::perception::WorldModel;
    use twin::robot::{Chain, JointVector, Workspace};
    use twin::world::{Lidar, Obstacle, SceneGeometry};
    let chain = Chain::mycobot280();
    let fk = chain.fk(&JointVector::zeros());
    let bodies = fk.bodies;
    let ee = fk.ee_position();
    let centre = ee + Vector3::new(0.0, 0.0, 0.065);
    let scene = SceneGeometry::new(&[Obstacle::sphere("s", centre, 0.03)], -10.0);
    let origin = ee + Vector3::new(0.12, 0.0, 0.04);
    let scan = Lidar::new(&LidarParams::default())
        .unwrap()
        .scan(&scene, &origin, 0.0);
    for occluding in [false, true] {
        let noisy = LidarParams {
            noise: 0.005,
            self_occlusion: occluding,
            ..LidarParams::default()
        };
        let params = twin::params::MapParams {
            enabled: true,
            ..Default::default()
        };
        let mut wm = WorldModel::new(
            params,
            &[&noisy],
            &chain,
            &Workspace::mycobot280(),
            &bodies,
            0.0,
        )
        .unwrap();
        let pad = wm.self_padding(0);
        assert!((pad - 0.03).abs() < 1e-12, "d_res + 3σ + self_padding");
        wm.integrate(&scan, 0, &bodies);
        let beside: Vec<usize> = (0..scan.len())
            .filter(|&k| scan.is_return(k) && wm.filter.near_arm(&scan.points[k], pad))
            .collect();
        assert!(
            beside.len() >= 3,
            "the scene puts returns within the padding"
        );
        if occluding {
            assert!(beside.iter().all(|&k| wm.on_arm[k]), "flagged as the arm's");
        } else {
            assert!(wm.on_arm.iter().all(|&f| !f), "no return is the arm's");
            for &k in &beside {
                assert_eq!(wm.map.state_at(&scan.points[k], 0.0), OCCUPIED);
            }
        }
    }
}
