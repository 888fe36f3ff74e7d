//! The LiDAR (Table 3.1, Algorithm 3.1): ray casting agrees with the thesis' marching reference
//! on many random scenes, quantises to d_res, reports misses at the maximum range and sees the
//! ground; a free sensor never sees the arm, one mounted on it sees the arm's other bodies
//! (self-occlusion) from where its link puts it, its rays fixed in the world or turning with
//! the link; noise and dropout repeat with the seed and have the set statistics.

mod common;

use nalgebra::{Rotation3, Translation3, Vector3};
use rand::Rng;
use twin::params::{LidarParams, LinkRef, MotionLimits, PlannerParams, RayFrame};
use twin::perception::Scan;
use twin::planner::Planner;
use twin::robot::{Chain, Iso, JointVector, Workspace};
use twin::world::lidar::{march, march_with_arm, quantise, ArmScene, MountedLidar};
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
    // A free sensor (not mounted on the arm) at the end effector, among the arm's own links:
    // its scene holds only obstacles and the ground, so rays through the links read the ground
    // behind them.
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

/// The first entry of the ray from `o` along the unit `d` into the arm's shapes within `max`,
/// found by Parry's point test in 0.1 mm steps and bisection (not by the ray cast under test).
fn first_entry(arm: &ArmScene, o: &Vector3<f64>, d: &Vector3<f64>, max: f64) -> Option<f64> {
    if arm.contains(o) {
        return Some(0.0);
    }
    let step = 1e-4;
    let mut t = 0.0;
    while t < max {
        let t1 = t + step;
        if arm.contains(&(o + d * t1)) {
            let (mut lo, mut hi) = (t, t1);
            for _ in 0..40 {
                let m = 0.5 * (lo + hi);
                if arm.contains(&(o + d * m)) {
                    hi = m;
                } else {
                    lo = m;
                }
            }
            return Some(hi);
        }
        t = t1;
    }
    None
}

/// The ray index of the unit direction `u` in a world-aligned grid.
fn ray_along(lidar: &Lidar, u: &Vector3<f64>) -> usize {
    lidar
        .directions()
        .iter()
        .position(|d| (d - u).norm() < 1e-12)
        .expect("a ray of the grid")
}

/// A LiDAR on the base, 0.2 m out along x at the height of link 1's column (a cylinder of
/// radius 0.024 m on the z axis, z 0.02–0.12 m): the ray back along −x stops at the column's
/// surface, 0.176 m away, and reads the next multiple of d_res, 0.18 m; the same ray of a
/// LiDAR without self-occlusion, or of a free one, reads nothing.
#[test]
fn a_ray_aimed_at_the_arm_stops_at_its_surface() {
    let chain = Chain::mycobot280();
    let bodies = chain.fk(&JointVector::zeros()).bodies;
    let scene = SceneGeometry::new(&[], GROUND);
    let p = common::column_lidar();
    let mut lidar = MountedLidar::new(&p, &chain, "lidar").unwrap();
    let scan = lidar.scan(&scene, &bodies, 0.0);
    let origin = Vector3::new(0.2, 0.0, 0.07);
    assert!((scan.origin - origin).norm() < 1e-15);
    let back = ray_along(lidar.lidar(), &-Vector3::x());
    assert!(scan.hit[back] && scan.valid[back]);
    assert!(
        (lidar.lidar().raw[back] - 0.176).abs() < 1e-12,
        "exact hit {}",
        lidar.lidar().raw[back]
    );
    assert!(
        (scan.distances[back] - 0.18).abs() < 1e-12,
        "{}",
        scan.distances[back]
    );
    assert!((scan.points[back] - (origin - Vector3::x() * 0.18)).norm() < 1e-12);
    // The point test agrees: the surface is where the ray enters the arm.
    let arm = lidar.arm().expect("self-occlusion");
    let entry = first_entry(arm, &origin, &-Vector3::x(), p.range).unwrap();
    assert!((entry - 0.176).abs() < 1e-9, "{entry}");
    // Without self-occlusion the ray runs past the arm (nothing else within 0.5 m).
    let blind = LidarParams {
        self_occlusion: false,
        ..p.clone()
    };
    let mut blind = MountedLidar::new(&blind, &chain, "lidar").unwrap();
    let b = blind.scan(&scene, &bodies, 0.0);
    assert!(!b.hit[back] && b.valid[back] && b.distances[back] == p.range);
    let free = Lidar::new(&p).unwrap().scan(&scene, &origin, 0.0);
    assert_eq!(
        free.distances, b.distances,
        "no arm: the free sensor's scan"
    );
    // Every ray the arm stops reads the quantised distance to where it enters the arm.
    let mut on_arm = 0;
    for k in 0..scan.len() {
        if scan.distances[k] < b.distances[k] {
            on_arm += 1;
            let d = scan.directions[k];
            let entry = first_entry(arm, &origin, &d, p.range).expect("enters the arm");
            assert_eq!(Some(scan.distances[k]), quantise(entry, &p), "ray {k}");
        }
    }
    assert!(on_arm > 20, "{on_arm} rays on the arm");
}

/// Over 60 random configurations, the end-effector LiDAR's self-occluded cast agrees with
/// Algorithm 3.1's march with the arm's shapes added as solids (as the obstacle-only cast
/// agrees with the printed march): every reading point inside a solid is the march's reading.
/// The flange the LiDAR sits on never stops a ray.
#[test]
fn the_self_occluded_cast_equals_the_march_with_the_arm() {
    let chain = Chain::mycobot280();
    let p = LidarParams {
        self_occlusion: true,
        ..LidarParams::default()
    };
    let mut lidar = MountedLidar::new(&p, &chain, "lidar").unwrap();
    assert_eq!(lidar.mount().body, 6, "the end effector rides on body 6");
    let mut rng = common::rng(32);
    let (mut arm_rays, mut exact, mut slivers, mut arm_slivers, mut grazing, mut through) =
        (0usize, 0usize, 0usize, 0usize, 0usize, 0usize);
    for _ in 0..60 {
        let q = common::random_q(&chain, &mut rng);
        let fk = chain.fk(&q);
        let origin = fk.ee_position();
        let n = rng.random_range(0..=6);
        let obstacles = random_scene(&mut rng, n, &origin);
        let scene = SceneGeometry::new(&obstacles, GROUND);
        let scan = lidar.scan(&scene, &fk.bodies, 0.0);
        assert_eq!(scan.origin, origin, "the primary LiDAR sits at p_EE");
        let arm = lidar.arm().unwrap();
        let reference = march_with_arm(&p, &scan.directions, &scene, Some(arm), &origin, 0.0);
        let without = Lidar::new(&p).unwrap().scan(&scene, &origin, 0.0);
        for k in 0..scan.len() {
            if !scan.hit[k] {
                assert!(
                    !reference.hit[k],
                    "ray {k}: the march hit where the cast missed"
                );
                continue;
            }
            let by_arm = scan.distances[k] < without.distances[k];
            arm_rays += by_arm as usize;
            if by_arm {
                // Where the ray enters the arm by the point test: never before the cast's hit,
                // and at it unless the ray only grazes a shape there (a chord under the test's
                // 0.1 mm steps).
                let t = lidar.lidar().raw[k];
                match first_entry(arm, &origin, &scan.directions[k], p.range) {
                    Some(e) if (e - t).abs() <= 1e-4 + 1e-9 => {}
                    Some(e) => {
                        assert!(e > t, "ray {k}: cast {t}, entry {e}");
                        grazing += 1;
                    }
                    None => grazing += 1,
                }
            }
            let x = scan.points[k];
            if scene.contains(&x) || arm.contains(&x) {
                assert_eq!(reference.distances[k], scan.distances[k], "ray {k}");
                exact += 1;
            } else {
                slivers += 1;
                arm_slivers += by_arm as usize;
            }
        }
        // The flange the sensor sits on stops no ray: with the flange in the scene (no body
        // left out), every ray into it reads one step; without, those rays pass through it.
        if origin.z - GROUND > 0.02 && scene.obstacle_distance(&origin) > 0.02 {
            let mut all = ArmScene::new(&chain, None).unwrap();
            all.update(&fk.bodies);
            let mut with_flange = Scan::default();
            Lidar::new(&p).unwrap().scan_with_into(
                &scene,
                Some(&all),
                &origin,
                0.0,
                &mut with_flange,
            );
            let out = fk.ee().rotation * Vector3::z(); // the flange face's outward normal
            let arm = lidar.arm().unwrap();
            for k in 0..scan.len() {
                let d = scan.directions[k];
                if d.dot(&out) < -0.05 {
                    assert_eq!(with_flange.distances[k], p.d_res, "ray {k} into the flange");
                    // Unless another body is that close along it, the ray passes through.
                    if arm.cast(&origin, &d, 2.0 * p.d_res).is_none() {
                        assert!(scan.distances[k] > p.d_res, "ray {k} through the flange");
                        through += 1;
                    }
                }
            }
        }
    }
    eprintln!("{arm_rays} rays stopped by the arm ({arm_slivers} slivers, {grazing} grazing under 0.1 mm); {exact} returns equal to the march, {slivers} slivers; {through} rays through the flange");
    assert!(through > 10_000, "{through}");
    assert!(arm_rays > 1000, "the arm is in view: {arm_rays}");
    // The arm's 2 cm cylinders, seen from close by, give more slivers than the obstacles.
    assert!((slivers as f64) < 0.05 * exact as f64);
    assert!((grazing as f64) < 0.01 * arm_rays as f64);
}

/// A LiDAR on the forearm (link 3) whose rays turn with the link: its origin is the offset in
/// the link frame, its directions the grid turned by the link's rotation; when joint 3 (or 1)
/// turns, the rays turn with it. A world-aligned one on the same link keeps its directions.
#[test]
fn a_forearm_lidar_rides_on_its_link_and_its_rays_turn_with_it() {
    let chain = Chain::mycobot280();
    let scene = SceneGeometry::new(&[], GROUND);
    let xyz = [-0.048, 0.0, 0.021];
    let p = LidarParams {
        link: LinkRef::Name("link3".into()),
        xyz,
        frame: RayFrame::Link,
        ..LidarParams::default()
    };
    let mut turning = MountedLidar::new(&p, &chain, "rig.0").unwrap();
    let by_index = MountedLidar::new(
        &LidarParams {
            link: LinkRef::Index(3),
            ..p.clone()
        },
        &chain,
        "rig.0",
    )
    .unwrap();
    assert_eq!(turning.mount(), by_index.mount(), "link3 is body 3");
    let mut fixed = MountedLidar::new(
        &LidarParams {
            frame: RayFrame::World,
            ..p.clone()
        },
        &chain,
        "rig.1",
    )
    .unwrap();
    let grid = p.directions();
    let q0 = JointVector::new(0.3, -0.4, 0.5, 0.2, -1.4, 0.1);
    let mut prev: Option<Scan> = None;
    for dq in [0.0, 0.4, -0.7] {
        let mut q = q0;
        q[2] += dq;
        q[0] -= dq / 2.0;
        let fk = chain.fk(&q);
        let b3 = fk.bodies[3];
        let s = turning.scan(&scene, &fk.bodies, dq);
        let want = b3 * nalgebra::Point3::from(Vector3::from(xyz));
        assert!((s.origin - want.coords).norm() < 1e-15, "origin on link 3");
        for (k, d) in s.directions.iter().enumerate() {
            assert!((d - b3.rotation * grid[k]).norm() < 1e-12, "ray {k}");
        }
        if let Some(prev) = &prev {
            let turned = (s.directions[0] - prev.directions[0]).norm();
            assert!(turned > 0.1, "the rays turned with the link: {turned}");
        }
        let f = fixed.scan(&scene, &fk.bodies, dq);
        assert_eq!(f.origin, s.origin);
        assert_eq!(f.directions, grid, "world-fixed rays keep their directions");
        prev = Some(s);
    }
    // A link the arm does not have, or a fixed link whose frame is folded away, is an error
    // naming the key.
    for (link, needle) in [
        (LinkRef::Name("gripper".into()), "no link 'gripper'"),
        (LinkRef::Index(7), "body 7"),
    ] {
        let e = MountedLidar::new(
            &LidarParams {
                link,
                ..LidarParams::default()
            },
            &chain,
            "rig.2",
        )
        .err()
        .expect("refused")
        .to_string();
        assert!(e.contains("rig.2.link") && e.contains(needle), "{e}");
    }
}

/// A wall 0.25 m ahead of a sensor high above the ground, for the noise and dropout tests.
fn wall_scene() -> (SceneGeometry, Vector3<f64>) {
    let wall = Obstacle {
        name: "wall".into(),
        pose: Iso::translation(0.25 + 0.05, 0.0, 0.3),
        parts: vec![Part {
            pose: Iso::identity(),
            primitive: Primitive::Box {
                half_extents: Vector3::new(0.05, 0.4, 0.4),
            },
        }],
        motion: Motion::Static,
    };
    (
        SceneGeometry::new(std::slice::from_ref(&wall), GROUND),
        Vector3::new(0.0, 0.0, 0.3),
    )
}

/// The same seed and LiDAR index give the same noisy scan with the same lost rays; another
/// seed or index does not; without noise and dropout the RNG is never drawn (the scan is the
/// noise-free one whatever the seed).
#[test]
fn noise_and_dropout_repeat_with_the_seed() {
    let (scene, origin) = wall_scene();
    let p = LidarParams {
        noise: 0.005,
        dropout: 0.1,
        ..LidarParams::default()
    };
    let scan = |seed: u64, index: u64, p: &LidarParams| {
        let mut l = Lidar::new(p).unwrap();
        l.seed(seed, index);
        (l.scan(&scene, &origin, 0.0), l.scan(&scene, &origin, 0.01))
    };
    let a = scan(7, 0, &p);
    assert_eq!(a, scan(7, 0, &p), "same seed, same scans");
    assert_ne!(a.0, a.1, "each scan draws anew");
    assert_ne!(a.0, scan(8, 0, &p).0, "another seed");
    assert_ne!(a.0, scan(7, 1, &p).0, "another LiDAR of the rig");
    let clean = LidarParams::default();
    let reference = Lidar::new(&clean).unwrap().scan(&scene, &origin, 0.0);
    assert_eq!(scan(7, 0, &clean).0, reference);
    assert_eq!(scan(8, 3, &clean).0, reference);
    assert!(
        reference.valid.iter().all(|&v| v),
        "every ray valid without dropout"
    );
}

/// 20 scans with `dropout` 0.2: the share of lost rays is 0.2 within 0.01 (5σ over 44 640
/// rays), as large among the rays that would have returned as among those that would not (a
/// lost ray says nothing, not even that something was there); a lost ray is neither a return
/// nor free (`hit` false, `valid` false, distance 0, its point at the origin), and the cloud
/// skips it.
#[test]
fn dropout_loses_the_set_share_of_rays_and_they_say_nothing() {
    let (scene, origin) = wall_scene();
    let p = LidarParams {
        dropout: 0.2,
        ..LidarParams::default()
    };
    let clean = Lidar::new(&LidarParams::default())
        .unwrap()
        .scan(&scene, &origin, 0.0);
    let mut lidar = Lidar::new(&p).unwrap();
    lidar.seed(3, 0);
    let (mut lost, mut rays, mut lost_returns, mut returns) = (0usize, 0usize, 0usize, 0usize);
    for i in 0..20 {
        let s = lidar.scan(&scene, &origin, i as f64 * 0.01);
        for k in 0..s.len() {
            rays += 1;
            returns += clean.hit[k] as usize;
            if s.valid[k] {
                assert_eq!(
                    (s.hit[k], s.distances[k]),
                    (clean.hit[k], clean.distances[k])
                );
            } else {
                lost += 1;
                lost_returns += clean.hit[k] as usize;
                assert!(!s.hit[k] && s.distances[k] == 0.0 && s.points[k] == origin);
                assert!(!s.is_return(k));
            }
        }
        assert_eq!(s.n_returns(), s.returns().count());
        assert_eq!(s.n_lost(), s.valid.iter().filter(|v| !**v).count());
        assert!(s.returns().all(|r| (r - origin).norm() > 0.0));
    }
    let share = lost as f64 / rays as f64;
    let share_returns = lost_returns as f64 / returns as f64;
    eprintln!("{lost} of {rays} rays lost ({share:.4}); {lost_returns} of {returns} returns ({share_returns:.4})");
    assert!((share - 0.2).abs() < 0.01, "{share}");
    assert!((share_returns - 0.2).abs() < 0.02, "{share_returns}");
}

/// Range noise σ = 2 cm (d_res 1 mm, so the quantisation adds little): the readings of the
/// ground and the wall scatter about the exact distance with σ within 10 % and the mean half
/// a step beyond it (readings round up); every reading stays within [d_res, range] and a
/// return stays a return even with σ = 1 m.
#[test]
fn range_noise_has_the_set_spread_and_stays_in_range() {
    let (scene, origin) = wall_scene();
    let p = LidarParams {
        noise: 0.02,
        d_res: 0.001,
        ..LidarParams::default()
    };
    let mut lidar = Lidar::new(&p).unwrap();
    lidar.seed(11, 0);
    let (mut n, mut sum, mut sum2) = (0usize, 0.0, 0.0);
    for i in 0..10 {
        let s = lidar.scan(&scene, &origin, i as f64 * 0.01);
        for k in 0..s.len() {
            let t = lidar.raw[k];
            if !t.is_finite() {
                assert!(!s.hit[k], "noise makes no return out of a miss");
                continue;
            }
            assert!(s.distances[k] >= p.d_res - 1e-12 && s.distances[k] <= p.range + 1e-12);
            // Away from the clamps, the error is the noise plus the rounding up.
            if t > 0.1 && t < p.range - 0.1 {
                let e = s.distances[k] - t;
                n += 1;
                sum += e;
                sum2 += e * e;
            }
        }
    }
    let mean = sum / n as f64;
    let sd = (sum2 / n as f64 - mean * mean).sqrt();
    eprintln!("{n} readings: error mean {mean:.5} m, σ {sd:.5} m");
    assert!(n > 5000);
    assert!((mean - p.d_res / 2.0).abs() < 0.001, "{mean}");
    assert!((sd - 0.02).abs() < 0.002, "{sd}");
    let wild = LidarParams {
        noise: 1.0,
        ..LidarParams::default()
    };
    let mut wild_lidar = Lidar::new(&wild).unwrap();
    let s = wild_lidar.scan(&scene, &origin, 0.0);
    for k in 0..s.len() {
        assert_eq!(s.hit[k], wild_lidar.raw[k].is_finite(), "ray {k}");
        if s.hit[k] {
            assert!(s.distances[k] >= wild.d_res - 1e-12 && s.distances[k] <= wild.range + 1e-12);
        }
    }
}

/// A lost reading is not free space: the polytope skips it (without the guard, its distance 0
/// would leave no room to grow), and it holds no valid return.
#[test]
fn lost_readings_are_not_free_space_for_the_polytope() {
    let (scene, origin) = wall_scene();
    let p = LidarParams {
        dropout: 0.3,
        ..LidarParams::default()
    };
    let mut lidar = Lidar::new(&p).unwrap();
    lidar.seed(5, 0);
    let scan = lidar.scan(&scene, &origin, 0.0);
    assert!(scan.n_lost() > 300);
    let mut pl = Planner::new(
        Chain::mycobot280(),
        Workspace::mycobot280(),
        PlannerParams::default(),
        p.clone(),
        MotionLimits::default(),
    )
    .unwrap();
    let poly = pl.polytope(&scan, &origin).expect("room to grow");
    assert!(poly.contains(&origin, 0.0));
    for r in scan.returns() {
        assert!(poly.margin(r) < 0.0, "return {r:?} inside");
    }
}

/// Settings: every imperfection and mount key is validated with an error naming it, for the
/// primary LiDAR and for the rig's.
#[test]
fn lidar_settings_are_validated_by_key() {
    use twin::sim::RunConfig;
    for (k, v, needle) in [
        ("lidar.noise", "-0.01", "lidar.noise"),
        ("lidar.noise", "nan", "lidar.noise"),
        ("lidar.dropout", "1.0", "lidar.dropout"),
        ("lidar.dropout", "-0.1", "lidar.dropout"),
        ("lidar.latency", "-1", "lidar.latency"),
        ("lidar.latency", "inf", "lidar.latency"),
        ("lidar.link", "9", "lidar.link"),
        ("lidar.xyz", "[0, nan, 0]", "lidar.xyz"),
        ("lidar.frame", "link", "lidar.frame"),
        ("rig.0.noise", "-1", "rig.0.noise"),
    ] {
        let mut c = RunConfig::default();
        let e = c
            .set(k, v)
            .and_then(|_| c.validate())
            .expect_err(k)
            .to_string();
        assert!(e.contains(needle), "{k}={v}: {e}");
    }
    let mut c = RunConfig::default();
    // A turning primary LiDAR is fine once nothing looks its rays up by world direction.
    c.set("perception.memory_time", "0").unwrap();
    c.set("perception.motion_lag", "0").unwrap();
    c.set("lidar.frame", "link").unwrap();
    c.validate().unwrap();
    // The rig: key by key (the next free index adds an entry with Table 3.1's values), or as a
    // list of tables.
    let mut c = RunConfig::default();
    assert!(c.rig.is_empty());
    c.set("rig.0.link", "3").unwrap();
    c.set("rig.0.frame", "link").unwrap();
    c.set("rig.1.link", "link2").unwrap();
    assert_eq!(c.rig.len(), 2);
    assert_eq!(c.rig[0].link, LinkRef::Index(3));
    assert_eq!(c.rig[0].frame, RayFrame::Link);
    assert_eq!(c.rig[1].link, LinkRef::Name("link2".into()));
    assert_eq!(c.rig[1].period, LidarParams::default().period);
    c.validate().unwrap();
    let e = c.clone().set("rig.3.link", "1").unwrap_err().to_string();
    assert!(e.contains("rig.3.link") && e.contains("gap"), "{e}");
    c.set("rig", "[{ link = 4, range = 0.3 }]").unwrap();
    assert_eq!(c.rig.len(), 1);
    assert_eq!(
        (c.rig[0].link.clone(), c.rig[0].range),
        (LinkRef::Index(4), 0.3)
    );
    c.set("rig.0.xyz.2", "0.03").unwrap();
    assert_eq!(c.rig[0].xyz, [0.0, 0.0, 0.03]);
}

/// A whole run with an imperfect rig (the wrist LiDAR with noise, dropout and latency, and a
/// forearm LiDAR turning with link 3) goes through and repeats bit for bit with the seed; a
/// second seed draws other imperfections.
#[test]
fn an_imperfect_rig_runs_and_repeats_with_the_seed() {
    use twin::sim::{run, RunConfig};
    let sc = Scenario::resolve("circle").unwrap();
    let mut c = RunConfig::default();
    for kv in [
        "lidar.noise=0.003",
        "lidar.dropout=0.05",
        "lidar.latency=0.02",
        "rig.0.link=link3",
        "rig.0.xyz=[-0.048, 0.0, 0.021]",
        "rig.0.frame=link",
        "rig.0.period=0.1",
        "rig.0.dropout=0.1",
        "time_limit=2.0",
    ] {
        c.set_pair(kv).unwrap();
    }
    c.validate().unwrap();
    let go = |seed| {
        let mut lost = 0usize;
        let r = run(&sc, Some(seed), &c, &mut |v| {
            lost += v.scan.n_lost();
            true
        })
        .unwrap();
        (r, lost)
    };
    let (a, lost_a) = go(4);
    let (b, lost_b) = go(4);
    assert_eq!(
        a.summary.deterministic_json(),
        b.summary.deterministic_json()
    );
    assert_eq!(a.rows.len(), b.rows.len());
    for (x, y) in a.rows.iter().zip(&b.rows) {
        assert_eq!((x.q, x.ee), (y.q, y.ee));
    }
    assert_eq!(lost_a, lost_b);
    assert!(lost_a > 0, "the wrist LiDAR lost readings");
    let (_, lost_c) = go(5);
    assert_ne!(lost_a, lost_c, "another seed, other lost readings");
    assert_eq!(a.summary.config.rig.len(), 1, "summary.json keeps the rig");
}

/// Where the ray `o + t·d` (t ≥ 0, `d` a unit vector) first enters `p`, in the primitive's own
/// frame, worked out in closed form (not by Parry): a quadratic for the sphere, the slabs of the
/// box, the quadratic of the mantle and the planes of the caps of the cylinder (axis z). The
/// origin is outside.
fn closed_form_entry(p: &Primitive, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<f64> {
    let ahead = |t: f64| (t >= 0.0).then_some(t);
    match p {
        Primitive::Sphere { radius } => {
            let b = o.dot(d);
            let disc = b * b - (o.norm_squared() - radius * radius);
            (disc >= 0.0).then(|| -b - disc.sqrt()).and_then(ahead)
        }
        Primitive::Box { half_extents: h } => {
            let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
            for i in 0..3 {
                if d[i] == 0.0 {
                    if o[i].abs() > h[i] {
                        return None;
                    }
                    continue;
                }
                let (a, b) = ((-h[i] - o[i]) / d[i], (h[i] - o[i]) / d[i]);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
            (t0 <= t1).then_some(t0).and_then(ahead)
        }
        Primitive::Cylinder {
            radius: r,
            half_length: h,
        } => {
            let mut best: Option<f64> = None;
            let mut take = |t: f64| {
                if t >= 0.0 && best.is_none_or(|b| t < b) {
                    best = Some(t);
                }
            };
            let a = d.x * d.x + d.y * d.y;
            if a > 0.0 {
                let b = o.x * d.x + o.y * d.y;
                let disc = b * b - a * (o.x * o.x + o.y * o.y - r * r);
                if disc >= 0.0 {
                    let t = (-b - disc.sqrt()) / a;
                    if (o.z + t * d.z).abs() <= *h {
                        take(t);
                    }
                }
            }
            if d.z != 0.0 {
                for cap in [-h, *h] {
                    let t = (cap - o.z) / d.z;
                    let (x, y) = (o.x + t * d.x, o.y + t * d.y);
                    if x * x + y * y <= r * r {
                        take(t);
                    }
                }
            }
            best
        }
    }
}

/// Every ray of the grid against every primitive shape the scenes use (sphere, box, cylinder),
/// each turned and offset within its obstacle (whose frame is turned too), from three origins
/// around it: the exact first-hit distance (`Lidar::raw`) equals the closed-form entry of the
/// ray into the shape (or into the ground, whichever is nearer) to 1e-9 m, misses are misses,
/// and the readings are those distances quantised.
#[test]
fn every_shape_is_scanned_at_its_closed_form_range() {
    let p = LidarParams::default();
    let mut lidar = Lidar::new(&p).unwrap();
    let shapes = [
        Primitive::Sphere { radius: 0.05 },
        Primitive::Box {
            half_extents: Vector3::new(0.06, 0.03, 0.045),
        },
        Primitive::Cylinder {
            radius: 0.035,
            half_length: 0.07,
        },
        // Flat and wide: most rays that hit it meet a cap.
        Primitive::Cylinder {
            radius: 0.08,
            half_length: 0.01,
        },
    ];
    let centre = Vector3::new(0.12, -0.08, 0.2);
    let obstacle_pose = Iso::from_parts(
        Translation3::from(centre),
        Rotation3::from_euler_angles(0.4, -0.7, 1.1),
    );
    let part_pose = Iso::from_parts(
        Translation3::new(0.01, -0.02, 0.015),
        Rotation3::from_euler_angles(-0.3, 0.5, 0.2),
    );
    let mut worst = 0.0f64;
    let origins = [
        centre + Vector3::new(-0.2, 0.05, 0.1),
        centre + Vector3::new(0.1, 0.25, -0.05),
        centre + Vector3::new(0.02, -0.03, -0.22),
    ];
    for shape in &shapes {
        let o = Obstacle {
            name: "shape".into(),
            pose: obstacle_pose,
            parts: vec![Part {
                pose: part_pose,
                primitive: shape.clone(),
            }],
            motion: Motion::Static,
        };
        let scene = SceneGeometry::new(std::slice::from_ref(&o), GROUND);
        // World → the primitive's frame.
        let to_local = (obstacle_pose * part_pose).inverse();
        // Rays whose entry is on a cylinder's caps, and on its mantle.
        let (mut caps, mut mantle) = (0, 0);
        for origin in &origins {
            let local_origin = (to_local * nalgebra::Point3::from(*origin)).coords;
            assert!(closed_form_entry(shape, &local_origin, &Vector3::z()) != Some(0.0));
            let scan = lidar.scan(&scene, origin, 0.0);
            let mut on_shape = 0;
            for (k, d) in lidar.directions().iter().enumerate() {
                let ground = (d.z < 0.0).then(|| (GROUND - origin.z) / d.z);
                let local_d = to_local.rotation * d;
                let entry = closed_form_entry(shape, &local_origin, &local_d);
                let want = [ground, entry]
                    .into_iter()
                    .flatten()
                    .fold(f64::INFINITY, f64::min);
                let want = if want <= p.range { want } else { f64::INFINITY };
                let got = lidar.raw[k];
                assert!(
                    (want.is_infinite() && got.is_infinite()) || (got - want).abs() < 1e-9,
                    "{shape:?} from {origin:?}, ray {k}: {got} m, closed form {want} m"
                );
                if let Some(e) = entry.filter(|&e| e <= want) {
                    on_shape += 1;
                    worst = worst.max((got - want).abs());
                    if let Primitive::Cylinder { half_length, .. } = shape {
                        if (local_origin.z + e * local_d.z).abs() > half_length - 1e-12 {
                            caps += 1;
                        } else {
                            mantle += 1;
                        }
                    }
                }
                assert_eq!(scan.distances[k], quantise(want, &p).unwrap_or(p.range));
                assert_eq!(scan.hit[k], want.is_finite());
            }
            assert!(
                on_shape >= 12,
                "{shape:?} from {origin:?}: only {on_shape} rays reach it"
            );
        }
        if matches!(shape, Primitive::Cylinder { .. }) {
            assert!(
                caps >= 10 && mantle >= 10,
                "{shape:?}: {caps} rays enter by a cap, {mantle} by the mantle"
            );
        }
    }
    eprintln!("largest difference from the closed form on a shape: {worst:e} m");
}
