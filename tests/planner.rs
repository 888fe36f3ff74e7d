//! The local planner (Algorithms 3.2–3.5): property tests over random scenes, degenerate input,
//! and the between-rays measurement.

mod common;

use common::scene::Scene;
use nalgebra::Vector3;
use twin::params::{LidarParams, MotionLimits, PlannerParams};
use twin::perception::Scan;
use twin::planner::{JointPath, NoFreeSpace, Planner};
use twin::robot::{Chain, JointVector, Workspace};

/// π/8 as the thesis prints it in q(0) (Table 4.2's configuration).
#[allow(clippy::approx_constant)]
const PI_8: f64 = 0.3927;

fn planner(params: PlannerParams) -> Planner {
    Planner::new(
        Chain::mycobot280(),
        Workspace::mycobot280(),
        params,
        LidarParams::default(),
        MotionLimits::default(),
    )
    .unwrap()
}

/// A random configuration with every joint within ±1.5 rad (the arm's working range in the
/// thesis' scenarios, away from the joint limits) and the end effector 3 cm above the base.
fn random_pose(chain: &Chain, rng: &mut rand_chacha::ChaCha8Rng) -> JointVector {
    use rand::Rng;
    loop {
        let q = JointVector::from_fn(|_, _| rng.random_range(-1.5..1.5));
        if chain.fk(&q).ee_position().z > 0.03 {
            return q;
        }
    }
}

#[test]
fn polytopes_contain_p_ee_hold_no_return_and_lie_in_w() {
    let chain = Chain::mycobot280();
    let ws = Workspace::mycobot280();
    let lidar = LidarParams::default();
    let mut pl = planner(PlannerParams::default());
    let mut rng = common::rng(21);
    for case in 0..150 {
        let q = random_pose(&chain, &mut rng);
        let p = chain.fk(&q).ee_position();
        let scene = Scene::random(&mut rng, &p, 16, 0.35, 0.06);
        let scan = scene.scan(&p, &lidar);
        let poly = pl.polytope(&scan, &p).expect("room to grow");
        assert!(poly.contains(&p, 0.0), "case {case}: p_EE inside");
        for r in scan.returns() {
            assert!(
                poly.margin(r) < 0.0,
                "case {case}: return {r:?} inside the polytope"
            );
        }
        let p_out = (-ws.margin(&p)).max(0.0);
        for v in poly.vertices() {
            assert!(
                ws.margin(v) > -(p_out + 1e-3) - 1e-9,
                "case {case}: vertex outside W"
            );
            assert!(
                (v - p).norm() <= lidar.range + 1e-9,
                "case {case}: vertex out of range"
            );
        }
        assert!(poly.volume() > 0.0);
    }
}

#[test]
fn segments_stay_inside_the_polytope_with_zero_boundary_rates_and_within_limits() {
    let chain = Chain::mycobot280();
    let lidar = LidarParams::default();
    let limits = MotionLimits::default();
    let mut pl = planner(PlannerParams::default());
    let mut rng = common::rng(22);
    let mut lengthened = 0;
    let mut checked = 0;
    for case in 0..80 {
        let q = random_pose(&chain, &mut rng);
        let p = chain.fk(&q).ee_position();
        let target = chain.fk(&random_pose(&chain, &mut rng)).ee_position();
        let scene = Scene::random(&mut rng, &p, 12, 0.35, 0.06);
        let scan = scene.scan(&p, &lidar);
        let plan = pl.plan(&scan, &q, &target, 1.0);
        let poly = plan.polytope.as_ref().expect("polytope");
        let samples = plan.segment.samples(0.01);
        for s in &samples {
            let x = Vector3::new(s.x[0], s.x[1], s.x[2]);
            assert!(
                poly.contains(&x, 1e-9),
                "case {case}: sample outside the polytope"
            );
        }
        let (first, last) = (samples[0], samples[samples.len() - 1]);
        assert!(
            first.xd.amax() < 1e-9 && first.xdd.amax() < 1e-9,
            "case {case}: start at rest"
        );
        assert!(
            last.xd.amax() < 1e-9 && last.xdd.amax() < 1e-9,
            "case {case}: end at rest"
        );
        // Joint rates along the segment, resolved by IK on a finer path than the planner used.
        let path = JointPath::resolve(&chain, &plan.segment, &q, 200);
        if path.residual < 1e-6 {
            checked += 1;
            let (v, a) = path.peaks(plan.segment.duration);
            for j in 0..6 {
                assert!(
                    v[j] <= limits.qd_max[j],
                    "case {case}: joint {} velocity {}",
                    j + 1,
                    v[j]
                );
                assert!(
                    a[j] <= limits.qdd_max[j],
                    "case {case}: joint {} acceleration {}",
                    j + 1,
                    a[j]
                );
            }
        }
        if plan.segment.duration > plan.time_law_s.max(0.2) + 1e-12 {
            lengthened += 1;
        }
    }
    assert!(lengthened > 0, "the limit check lengthened some segments");
    // Random start configurations and targets make many straight pose segments that the arm
    // cannot follow exactly (the check then covers the part it can); most are followable.
    println!(
        "IK converged (1e-6 m) along {checked} of 80 random segments; {lengthened} lengthened"
    );
    assert!(checked >= 30, "IK converged along {checked} of 80 segments");
}

#[test]
fn degenerate_scans_get_defined_results() {
    let chain = Chain::mycobot280();
    let lidar = LidarParams::default();
    let mut pl = planner(PlannerParams::default());
    let q = JointVector::from_row_slice(&[PI_8, 0.0, PI_8, 0.0, -2.4435, 0.0]);
    let p = chain.fk(&q).ee_position();
    let target = Vector3::new(-0.1522, -0.2238, 0.2);
    // No rays at all.
    let plan = pl.plan(&Scan::default(), &q, &target, 0.0);
    assert_eq!(plan.no_free_space, Some(NoFreeSpace::EmptyScan));
    assert!(plan.segment.sample(0.1).xd.amax() == 0.0, "holds still");
    // All rays at max range: a ball of radius r_Li cut by W.
    let free = Scene { obstacles: vec![] };
    let far = Vector3::new(0.0, 0.0, 10.0); // no ground in range from up there
    let scan = free.scan(&far, &lidar);
    assert_eq!(scan.n_returns(), 0);
    let mut scan_here = scan.clone();
    scan_here.origin = p;
    scan_here.points = scan
        .directions
        .iter()
        .map(|d| p + d * lidar.range)
        .collect();
    let poly = pl.polytope(&scan_here, &p).expect("grows");
    assert!(poly
        .vertices()
        .iter()
        .all(|v| (v - p).norm() <= lidar.range + 1e-9));
    assert!(poly.contains(&p, 0.0));
    // A return at distance zero.
    let mut touching = scan_here.clone();
    touching.hit[0] = true;
    touching.distances[0] = 0.0;
    touching.points[0] = p;
    assert!(matches!(
        pl.polytope(&touching, &p),
        Err(NoFreeSpace::TooClose { .. })
    ));
    // Target outside W: never inside the polytope; the segment ends inside it anyway.
    let outside = Vector3::new(0.6, 0.0, 0.2);
    let plan = pl.plan(&scan_here, &q, &outside, 0.0);
    assert!(!plan.target_inside);
    let end = plan.segment.sample(plan.segment.t_end()).x;
    assert!(plan
        .polytope
        .unwrap()
        .contains(&Vector3::new(end[0], end[1], end[2]), 1e-9));
    // Target inside an obstacle: the polytope excludes it, so it is shifted, never reached.
    let blocker = Scene {
        obstacles: vec![common::scene::Obstacle::Sphere {
            center: target,
            radius: 0.05,
        }],
    };
    let scan = blocker.scan(&p, &lidar);
    let plan = pl.plan(&scan, &q, &target, 0.0);
    assert!(!plan.target_inside);
}

/// The target inside the polytope: τ = t_inside and both distances relaxed by 1 cm.
#[test]
fn target_inside_relaxes_distances() {
    let chain = Chain::mycobot280();
    let lidar = LidarParams::default();
    let mut pl = planner(PlannerParams::default());
    let q = JointVector::from_row_slice(&[PI_8, 0.0, PI_8, 0.0, -2.4435, 0.0]);
    let p = chain.fk(&q).ee_position();
    let scan = Scene { obstacles: vec![] }.scan(&p, &lidar);
    let target = p + Vector3::new(-0.03, -0.03, -0.05);
    let plan = pl.plan(&scan, &q, &target, 0.0);
    assert!(plan.target_inside && plan.visible);
    assert!((plan.d_influence - 0.04).abs() < 1e-12 && (plan.d_security - 0.03).abs() < 1e-12);
    assert!(plan.segment.duration >= 2.0);
    let end = plan.segment.sample(plan.segment.t_end()).x;
    assert!((Vector3::new(end[0], end[1], end[2]) - target).norm() < 1e-12);
}

/// How often a polytope reaches into an obstacle that fell between rays, with and without the
/// inflation of returns and the one-gap shrink (run with --nocapture to see the rates). An
/// obstacle that (almost) no ray hit is invisible to any method built on the scan: those cases
/// are counted apart, and only obstacles that returned at least 3 rays must never be reached.
#[test]
fn polytopes_do_not_reach_into_obstacles_between_rays() {
    let chain = Chain::mycobot280();
    let lidar = LidarParams::default();
    let mut rng = common::rng(23);
    let mut plain = planner(PlannerParams {
        inflate_returns: false,
        ..PlannerParams::default()
    });
    let mut inflated = planner(PlannerParams::default());
    let n = 400;
    let (mut bad_plain, mut bad_seen, mut bad_unseen, mut ground_inflated) = (0, 0, 0, 0);
    let mut vol = (0.0, 0.0);
    for _ in 0..n {
        let q = random_pose(&chain, &mut rng);
        let p = chain.fk(&q).ee_position();
        let scene = Scene::random(&mut rng, &p, 16, 0.35, 0.06);
        let scan = scene.scan(&p, &lidar);
        let a = plain.polytope(&scan, &p).unwrap();
        let b = inflated.polytope(&scan, &p).unwrap();
        vol.0 += a.volume();
        vol.1 += b.volume();
        bad_plain += (scene.distance_to_hull(a.vertices()).0 <= 0.0) as usize;
        let (depth, which) = scene.penetration(b.vertices());
        if depth > 0.0 || scene.distance_to_hull(b.vertices()).0 <= 0.0 {
            let seen = scan
                .returns()
                .filter(|r| scene.distance_to_obstacle(which, r) < lidar.d_res + 1e-3)
                .count();
            if seen >= 3 {
                bad_seen += 1;
            } else {
                bad_unseen += 1;
            }
        }
        ground_inflated += (scene.distance_to_hull(b.vertices()).1 < 0.0) as usize;
    }
    println!(
        "polytopes reaching into a true obstacle: {bad_plain}/{n} without the fixes; with them {bad_seen}/{n} into \
         obstacles seen by ≥ 3 rays and {bad_unseen}/{n} into obstacles seen by < 3; into the ground {ground_inflated}/{n}; \
         mean volume {:.2} vs {:.2} litres",
        vol.0 / n as f64 * 1e3,
        vol.1 / n as f64 * 1e3
    );
    assert_eq!(
        bad_seen, 0,
        "polytopes never reach into an obstacle that returned rays"
    );
    assert_eq!(ground_inflated, 0, "nor into the ground");
}

/// Retracing: towards a goal on the trail (home) that an obstacle hides, the planner aims at the
/// trail point it came by; without retracing it does not. (The orientation it asks for there is
/// the recorded one when the IK can follow the segment to it, else the planner's usual
/// fallbacks; here the IK check picks a fallback, so only the position is asserted.)
#[test]
fn retrace_aims_back_along_the_trail_towards_a_visited_goal() {
    use twin::world::{Lidar, Obstacle, SceneGeometry};
    let chain = Chain::mycobot280();
    let lidar_p = LidarParams::default();
    let mut lidar = Lidar::new(&lidar_p).unwrap();
    let q0 = JointVector::new(0.4, 0.0, 0.4, 0.0, -1.2, 0.0);
    let q1 = JointVector::new(0.9, -0.2, 0.5, 0.0, -1.2, 0.0);
    let q2 = JointVector::new(1.4, -0.4, 0.6, 0.0, -1.2, 0.0);
    let (home, p1, p2) = (
        chain.fk(&q0).ee_position(),
        chain.fk(&q1).ee_position(),
        chain.fk(&q2).ee_position(),
    );
    assert!((p2 - home).norm() > 0.1, "the arm must have moved");
    let empty = SceneGeometry::new(&[], -10.0);
    let far_target = Vector3::new(0.0, 0.25, 0.25);
    // A sphere between the last pose and home hides home.
    let centre = p2 + (home - p2) * 0.5;
    let wall = SceneGeometry::new(
        &[Obstacle::sphere("wall", centre, 0.3 * (home - p2).norm())],
        -10.0,
    );
    for retrace in [true, false] {
        let mut pl = planner(PlannerParams {
            retrace,
            ..PlannerParams::default()
        });
        pl.plan(&lidar.scan(&empty, &home, 0.0), &q0, &far_target, 0.0);
        pl.plan(&lidar.scan(&empty, &p1, 1.0), &q1, &far_target, 1.0);
        let scan = lidar.scan(&wall, &p2, 2.0);
        let plan = pl.plan(&scan, &q2, &home, 2.0);
        assert!(!plan.target_inside, "home must be hidden");
        let back = (plan.temp_target - p1).norm() < 1e-9;
        assert_eq!(
            back, retrace,
            "retrace {retrace}: aimed at {:?}",
            plan.temp_target
        );
    }
}
