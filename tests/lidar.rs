//! The LiDAR (Table 3.1, Algorithm 3.1): ray casting agrees with the thesis' marching reference
//! on many random scenes, quantises to d_res, reports misses at the maximum range, sees the
//! ground, and never sees the arm.

mod common;

use nalgebra::{Rotation3, Translation3, Vector3};
use rand::Rng;
use twin::params::LidarParams;
use twin::robot::{Chain, Iso};
use twin::world::lidar::{march, quantise};
use twin::world::{Lidar, Motion, Obstacle, Part, Primitive, Scenario, SceneGeometry};

const GROUND: f64 = -0.05;

/// A random scene of `n` boxes (any orientation) and spheres, 1–8 cm, around `origin`.
fn random_scene(
    rng: &mut rand_chacha::ChaCha8Rng,
    n: usize,
    origin: &Vector3<f64>,
) -> Vec<Obstacle> {
    (0..n)
        .map(|i| {
            let c = origin
                + Vector3::new(
                    rng.random_range(-0.35..0.35),
                    rng.random_range(-0.35..0.35),
                    rng.random_range(-0.3..0.3),
                );
            let primitive = if rng.random_bool(0.7) {
                Primitive::Box {
                    half_extents: Vector3::new(
                        rng.random_range(0.005..0.04),
                        rng.random_range(0.005..0.04),
                        rng.random_range(0.005..0.04),
                    ),
                }
            } else {
                Primitive::Sphere {
                    radius: rng.random_range(0.005..0.04),
                }
            };
            let rot = Rotation3::from_euler_angles(
                rng.random_range(-3.0..3.0),
                rng.random_range(-1.5..1.5),
                rng.random_range(-3.0..3.0),
            );
            Obstacle {
                name: format!("o{i}"),
                pose: Iso::from_parts(Translation3::from(c), rot),
                parts: vec![Part {
                    pose: Iso::identity(),
                    primitive,
                }],
                motion: Motion::Static,
            }
        })
        .collect()
}

#[test]
fn ray_casting_equals_the_algorithm_3_1_march_within_d_res() {
    let params = LidarParams::default();
    let mut lidar = Lidar::new(&params).unwrap();
    assert_eq!(lidar.len(), 2232, "72 × 31 rays (Table 3.1)");
    let mut rng = common::rng(31);
    let (mut rays, mut hits, mut exact, mut slivers, mut within) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    for _ in 0..120 {
        let origin = Vector3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.02..0.35),
        );
        let n = rng.random_range(1..=16);
        let obstacles = random_scene(&mut rng, n, &origin);
        let scene = SceneGeometry::new(&obstacles, GROUND);
        let cast = lidar.scan(&scene, &origin, 0.0);
        let reference = march(&params, lidar.directions(), &scene, &origin, 0.0);
        for k in 0..cast.len() {
            rays += 1;
            let (c, m) = (&cast, &reference);
            if !c.hit[k] {
                // Nothing on the ray within range: the march cannot find anything either.
                assert!(
                    !m.hit[k],
                    "ray {k}: march hit at {} where the cast missed",
                    m.distances[k]
                );
                assert_eq!(c.distances[k], params.range);
                within += 1;
                continue;
            }
            hits += 1;
            // The march only reads points inside the solid, so never earlier than the cast.
            if m.hit[k] {
                assert!(
                    m.distances[k] >= c.distances[k] - 1e-12,
                    "ray {k}: march earlier"
                );
            }
            let inside = scene.contains(&c.points[k]);
            if inside {
                // The cast's reading point is inside the solid: the march stops exactly there.
                assert!(m.hit[k], "ray {k}: march missed a solid point");
                assert!((m.distances[k] - c.distances[k]).abs() < 1e-12);
                exact += 1;
            } else {
                // The ray crosses a sliver thinner than d_res between two march points.
                slivers += 1;
            }
            if m.hit[k] && (m.distances[k] - c.distances[k]).abs() <= params.d_res + 1e-12 {
                within += 1;
            }
        }
    }
    eprintln!(
        "{rays} rays, {hits} returns: {exact} equal to the march, {slivers} slivers the march steps over; {:.4} % within d_res",
        100.0 * within as f64 / rays as f64
    );
    assert!(hits > rays / 10, "the scenes must produce returns");
    assert!(
        (slivers as f64) < 0.02 * hits as f64,
        "slivers are rare: {slivers} of {hits}"
    );
    assert!(within as f64 >= 0.99 * rays as f64);
}

#[test]
fn readings_are_quantised_up_to_d_res_and_misses_reported_at_max_range() {
    let p = LidarParams::default();
    assert_eq!(quantise(0.0, &p), Some(0.01), "at least one step");
    assert_eq!(quantise(0.0131, &p), Some(0.02));
    assert!(
        (quantise(0.03, &p).unwrap() - 0.03).abs() < 1e-15,
        "an exact multiple stays"
    );
    assert_eq!(quantise(0.4999, &p), Some(0.5));
    assert_eq!(quantise(0.5001, &p), None);
    assert_eq!(quantise(f64::INFINITY, &p), None);

    // A wall 0.1234 m ahead along +x of a sensor high above the ground.
    let wall = Obstacle {
        name: "wall".into(),
        pose: Iso::translation(0.1234 + 0.01, 0.0, 0.3),
        parts: vec![Part {
            pose: Iso::identity(),
            primitive: Primitive::Box {
                half_extents: Vector3::new(0.01, 0.2, 0.2),
            },
        }],
        motion: Motion::Static,
    };
    let origin = Vector3::new(0.0, 0.0, 0.3);
    let scene = SceneGeometry::new(std::slice::from_ref(&wall), GROUND);
    let mut lidar = Lidar::new(&p).unwrap();
    let scan = lidar.scan(&scene, &origin, 1.5);
    assert_eq!(scan.time, 1.5);
    assert_eq!(scan.origin, origin);
    let ahead = lidar
        .directions()
        .iter()
        .position(|d| (d - Vector3::x()).norm() < 1e-12)
        .expect("azimuth 0, elevation 0 is a ray");
    assert!(scan.hit[ahead]);
    assert!((scan.distances[ahead] - 0.13).abs() < 1e-12);
    assert!((scan.points[ahead] - (origin + Vector3::x() * 0.13)).norm() < 1e-12);
    for k in 0..scan.len() {
        if !scan.hit[k] {
            assert_eq!(scan.distances[k], p.range);
            assert!((scan.points[k] - (origin + scan.directions[k] * p.range)).norm() < 1e-12);
        }
    }
    let behind = lidar
        .directions()
        .iter()
        .position(|d| (d + Vector3::x()).norm() < 1e-12)
        .unwrap();
    assert!(
        !scan.hit[behind],
        "nothing behind (the ground is 0.35 m below)"
    );
    assert_eq!(scan.n_returns(), scan.hit.iter().filter(|&&h| h).count());
}

#[test]
fn lidar_sees_the_ground_and_not_the_arm() {
    // The sensor sits at the end effector, among the arm's own links; the scene holds only
    // obstacles and the ground, so rays through the links read the ground behind them.
    let chain = Chain::mycobot280();
    let s = Scenario::builtin("circle").unwrap();
    let world = s.instantiate(None).unwrap();
    let origin = chain.fk(&s.q_init).ee_position();
    let p = LidarParams::default();
    let mut lidar = Lidar::new(&p).unwrap();
    let scan = lidar.scan(&world.geometry, &origin, 0.0);
    let mut ground_hits = 0;
    for (k, d) in lidar.directions().iter().enumerate() {
        if d.z < 0.0 {
            let t = (GROUND - origin.z) / d.z;
            match quantise(t, &p) {
                Some(r) => {
                    assert!(scan.hit[k]);
                    assert!(
                        (scan.distances[k] - r).abs() < 1e-12,
                        "ray {k}: {} vs ground {r}",
                        scan.distances[k]
                    );
                    ground_hits += 1;
                }
                None => assert!(!scan.hit[k]),
            }
        } else {
            assert!(
                !scan.hit[k],
                "ray {k} upwards returned with no obstacle in the scene"
            );
        }
    }
    assert!(ground_hits > 0);
}

#[test]
fn the_sensor_inside_an_obstacle_reads_one_step_everywhere() {
    let o = Obstacle {
        name: "blob".into(),
        pose: Iso::translation(0.1, 0.1, 0.2),
        parts: vec![Part {
            pose: Iso::identity(),
            primitive: Primitive::Sphere { radius: 0.05 },
        }],
        motion: Motion::Static,
    };
    let scene = SceneGeometry::new(std::slice::from_ref(&o), GROUND);
    let p = LidarParams::default();
    let mut lidar = Lidar::new(&p).unwrap();
    let origin = Vector3::new(0.1, 0.1, 0.2);
    let scan = lidar.scan(&scene, &origin, 0.0);
    assert!(scan.hit.iter().all(|&h| h));
    assert!(scan.distances.iter().all(|&d| (d - p.d_res).abs() < 1e-15));
    let reference = march(&p, lidar.directions(), &scene, &origin, 0.0);
    assert_eq!(reference.distances, scan.distances);
}

#[test]
fn moving_obstacles_are_scanned_where_they_are_at_the_time() {
    let s = Scenario::builtin("dynamic").unwrap();
    let mut world = s.instantiate(None).unwrap();
    let p = LidarParams::default();
    let mut lidar = Lidar::new(&p).unwrap();
    let i = world.obstacles.iter().position(|o| o.is_moving()).unwrap();
    let ahead = lidar
        .directions()
        .iter()
        .position(|d| (d - Vector3::x()).norm() < 1e-12)
        .unwrap();
    let c0 = world.obstacles[i].pose.translation.vector;
    for t in [0.0, 1.0, 2.5, 4.0] {
        world.set_time(t);
        assert_eq!(world.time(), t);
        let c = world.obstacles[i].pose_at(t).translation.vector;
        // 0.1 m beside the box's centre (a 4 cm cube): the +x ray reads its face at 0.08 m.
        let origin = c - Vector3::new(0.1, 0.0, 0.0);
        let scan = lidar.scan(&world.geometry, &origin, t);
        assert!(scan.hit[ahead]);
        assert!(
            (scan.distances[ahead] - 0.08).abs() < 1e-12,
            "t = {t}: {}",
            scan.distances[ahead]
        );
        // From where the box was at t = 0, the same ray misses once it has moved away.
        let old = c0 - Vector3::new(0.1, 0.0, 0.0);
        let scan_old = lidar.scan(&world.geometry, &old, t);
        assert_eq!(scan_old.hit[ahead], (c - c0).norm() < 0.02, "t = {t}");
    }
}

#[test]
fn other_lidar_parameters_are_honoured() {
    let p = LidarParams {
        azimuth_step_deg: 10.0,
        elevation_step_deg: 15.0,
        elevation_half_fov_deg: 45.0,
        range: 0.3,
        d_res: 0.02,
        ..LidarParams::default()
    };
    let mut lidar = Lidar::new(&p).unwrap();
    assert_eq!(lidar.len(), 36 * 7);
    let scene = SceneGeometry::new(&[], GROUND);
    let origin = Vector3::new(0.0, 0.0, 0.15);
    let scan = lidar.scan(&scene, &origin, 0.0);
    for (k, d) in lidar.directions().iter().enumerate() {
        let expect = if d.z < 0.0 {
            quantise((GROUND - origin.z) / d.z, &p)
        } else {
            None
        };
        assert_eq!(scan.hit[k], expect.is_some());
        if let Some(r) = expect {
            assert!((scan.distances[k] - r).abs() < 1e-12);
            assert!(
                ((r / 0.02).round() * 0.02 - r).abs() < 1e-12,
                "multiple of d_res"
            );
        } else {
            assert_eq!(scan.distances[k], 0.3);
        }
    }
    let bad = LidarParams {
        d_res: -0.01,
        ..LidarParams::default()
    };
    assert!(Lidar::new(&bad).is_err());
}
