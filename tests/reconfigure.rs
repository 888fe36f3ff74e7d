//! Joint-space reconfiguration (`planner::reconfigure`, an option that stays off by default):
//! the joint-space segment against forward kinematics and finite differences, position-only IK
//! round trips, the minimum-jerk joint timing against the limits, the clearance the search
//! promises against a dense re-check, the IK-MPC's joint-space reference mode on the ideal
//! plant, and the parameters' errors.

mod common;

use nalgebra::Vector3;
use rand::Rng;
use twin::control::mpc::double_integrator;
use twin::control::{IkMpc, MpcInput, ObstaclePoints};
use twin::params::{LidarParams, MotionLimits, MpcParams, PlannerParams};
use twin::planner::reconfigure::{
    joint_motion_duration, leg_duration, link_clearances, position_ik, search, seed_postures,
    staging_points, sweep_length, BodyCheck,
};
use twin::planner::trajectory::{MIN_JERK_MAX_ACC, MIN_JERK_MAX_VEL};
use twin::planner::{Planner, Segment};
use twin::robot::{Chain, Fk, JointVector, Workspace};

fn random_q(rng: &mut rand_chacha::ChaCha8Rng, chain: &Chain, share: f64) -> JointVector {
    let (lo, hi) = chain.position_limits();
    JointVector::from_fn(|i, _| share * rng.random_range(lo[i]..hi[i]))
}

#[test]
fn joint_space_segments_follow_forward_kinematics_with_consistent_rates() {
    let chain = Chain::mycobot280();
    let mut rng = common::rng(7);
    for _ in 0..20 {
        let q0 = random_q(&mut rng, &chain, 0.8);
        let q1 = random_q(&mut rng, &chain, 0.8);
        let seg = Segment::joint_space(&chain, 1.5, 2.0, &q0, &q1, 0.01);
        assert_eq!(seg.t_end(), 3.5);
        let (a, va) = seg.sample_joints(1.5).unwrap();
        let (b, vb) = seg.sample_joints(3.5).unwrap();
        assert!((a - q0).amax() < 1e-12 && (b - q1).amax() < 1e-12);
        assert!(va.amax() < 1e-12 && vb.amax() < 1e-12);
        assert!(seg.sample(1.5).xd.amax() < 1e-9 && seg.sample(3.5).xd.amax() < 1e-9);
        // The pose reference is the forward kinematics of the joint reference (to the
        // interpolation error of the table), angles unwrapped.
        for k in 0..=40 {
            let t = 1.5 + 2.0 * k as f64 / 40.0 + 0.003;
            let (q, _) = seg.sample_joints(t).unwrap();
            let x = chain.fk(&q).ee_pose();
            let r = seg.sample(t.min(3.5)).x;
            for i in 0..3 {
                assert!((x[i] - r[i]).abs() < 2e-4, "position {i} at t = {t}");
            }
            for i in 3..6 {
                let d = twin::robot::kinematics::wrap_angle(x[i] - r[i]);
                // φ and ψ are ill-defined near θ = 0.
                if x[4].sin().abs() > 0.2 {
                    assert!(d.abs() < 2e-2, "angle {i} at t = {t}: {d}");
                }
            }
        }
        // ẋ against central differences of x.
        for k in 1..20 {
            let t = 1.5 + 2.0 * k as f64 / 20.0;
            let (q, _) = seg.sample_joints(t).unwrap();
            if chain.fk(&q).ee_pose()[4].sin().abs() < 0.2 {
                continue;
            }
            let h = 1e-3;
            let fd = (seg.sample(t + h).x - seg.sample(t - h).x) / (2.0 * h);
            let xd = seg.sample(t).xd;
            assert!(
                (fd - xd).amax() < 5e-2 * (1.0 + xd.amax()),
                "rate at t = {t}: {fd:?} vs {xd:?}"
            );
        }
    }
}

#[test]
fn position_ik_round_trips_from_nearby_and_far_seeds() {
    let chain = Chain::mycobot280();
    let (lo, hi) = chain.position_limits();
    let mut rng = common::rng(11);
    let mut converged_far = 0;
    for _ in 0..50 {
        let q = random_q(&mut rng, &chain, 0.8);
        let p = chain.fk(&q).ee_position();
        let near = q + JointVector::from_fn(|_, _| rng.random_range(-0.1..0.1));
        let sol = position_ik(&chain, &p, &near).expect("converges from a nearby seed");
        assert!((chain.fk(&sol).ee_position() - p).norm() < 1e-4);
        assert!((0..6).all(|i| sol[i] >= lo[i] && sol[i] <= hi[i]));
        if let Some(s) = position_ik(&chain, &p, &random_q(&mut rng, &chain, 0.9)) {
            assert!((chain.fk(&s).ee_position() - p).norm() < 1e-4);
            converged_far += 1;
        }
    }
    assert!(
        converged_far >= 25,
        "{converged_far} of 50 from random seeds"
    );
    // Out of reach: no answer rather than a wrong one.
    assert!(position_ik(&chain, &Vector3::new(2.0, 0.0, 0.3), &JointVector::zeros()).is_none());
}

#[test]
fn joint_motion_timing_meets_the_limits_with_one_tight() {
    let mut rng = common::rng(3);
    let limits = MotionLimits::default();
    for _ in 0..100 {
        let dq = JointVector::from_fn(|_, _| rng.random_range(-3.0..3.0));
        let f = 0.8;
        let t = joint_motion_duration(&dq, &limits.qd_max, &limits.qdd_max, f);
        let mut tight = false;
        for j in 0..6 {
            let v = MIN_JERK_MAX_VEL * dq[j].abs() / t;
            let a = MIN_JERK_MAX_ACC * dq[j].abs() / (t * t);
            assert!(v <= f * limits.qd_max[j] * (1.0 + 1e-9));
            assert!(a <= f * limits.qdd_max[j] * (1.0 + 1e-9));
            tight |= v >= f * limits.qd_max[j] * (1.0 - 1e-9)
                || a >= f * limits.qdd_max[j] * (1.0 - 1e-9);
        }
        assert!(tight);
    }
}

/// The reconfiguration search towards `goal` around `cloud`, for an arm that never comes near
/// itself, with 5 cm link clearance, 3 cm above the ground, 80 % of the limits, 0.15 m/s.
fn search_free_arm(
    chain: &Chain,
    q: &JointVector,
    goal: &Vector3<f64>,
    cloud: &[Vector3<f64>],
    seeds: &[JointVector],
) -> Option<twin::planner::reconfigure::Reconfiguration> {
    search_points(chain, q, &[*goal], cloud, seeds, 0.05)
}

/// As [`search_free_arm`], towards the first of `points` that works, with `clearance` from the
/// cloud.
fn search_points(
    chain: &Chain,
    q: &JointVector,
    points: &[Vector3<f64>],
    cloud: &[Vector3<f64>],
    seeds: &[JointVector],
    clearance: f64,
) -> Option<twin::planner::reconfigure::Reconfiguration> {
    search_beside_unknown(chain, q, points, (cloud, clearance), (&[], 0.0), seeds)
}

/// [`search_points`] with a boundary of unknown space, `unknown`, and the clearance from it.
fn search_beside_unknown(
    chain: &Chain,
    q: &JointVector,
    points: &[Vector3<f64>],
    (cloud, clearance): (&[Vector3<f64>], f64),
    (unknown, unknown_clearance): (&[Vector3<f64>], f64),
    seeds: &[JointVector],
) -> Option<twin::planner::reconfigure::Reconfiguration> {
    let limits = MotionLimits::default();
    let mut self_distance = |_: &Fk| f64::INFINITY;
    let mut check = BodyCheck {
        cloud,
        clearance,
        unknown,
        unknown_clearance,
        ground_clearance: 0.03,
        self_clearance: 0.02,
        self_distance: &mut self_distance,
    };
    search(
        chain,
        q,
        points,
        seeds,
        &mut check,
        (&limits.qd_max, &limits.qdd_max),
        0.8,
        0.03,
        0.15,
        1500,
        1,
    )
}

/// A random goal in front of the arm and the centre of something in the way.
fn goal_and_blob(rng: &mut rand_chacha::ChaCha8Rng) -> (Vector3<f64>, Vector3<f64>) {
    let goal = Vector3::new(
        rng.random_range(-0.2..0.2),
        rng.random_range(-0.2..0.2),
        rng.random_range(0.1..0.3),
    );
    let c = Vector3::new(
        rng.random_range(-0.2..0.2),
        rng.random_range(-0.2..0.2),
        rng.random_range(0.1..0.35),
    );
    (goal, c)
}

/// Every configuration along a found motion, re-checked 10× more densely than the search
/// checks it, keeps its links within a few millimetres of the promised clearance.
#[test]
fn found_motions_keep_the_links_clear_of_the_cloud() {
    let chain = Chain::mycobot280();
    let limits = MotionLimits::default();
    let seeds = seed_postures(&chain, 32);
    let mut rng = common::rng(5);
    let mut found = 0;
    let mut routed = 0;
    for _ in 0..20 {
        let q = JointVector::new(1.4, 0.0, 0.39, 0.0, -1.57, 0.0);
        // A blob of returns off the straight way.
        let (goal, c) = goal_and_blob(&mut rng);
        let cloud: Vec<Vector3<f64>> = (0..300)
            .map(|_| c + Vector3::from_fn(|_, _| rng.random_range(-0.03..0.03)))
            .collect();
        let Some(r) = search_free_arm(&chain, &q, &goal, &cloud, &seeds) else {
            continue;
        };
        found += 1;
        let last = *r.route.last().expect("a route has a goal posture");
        assert!((chain.fk(&last).ee_position() - goal).norm() < 1e-4);
        let start = link_clearances(&chain.fk(&q), &cloud);
        let mut at = q;
        for w in &r.route {
            let dq = w - at;
            let n = ((dq.amax() / 0.003).ceil() as usize).max(1);
            for i in 0..=n {
                let qi = at + dq * (i as f64 / n as f64);
                let fk = chain.fk(&qi);
                let c = link_clearances(&fk, &cloud);
                let near = (qi - q).amax() < 0.15;
                for k in 0..6 {
                    // Between checks 0.03 rad apart a link point moves up to ~1 cm.
                    let need = if near { 0.05f64.min(start[k]) } else { 0.05 };
                    assert!(c[k] >= need - 0.012, "link {k} at {i}/{n}: {}", c[k]);
                }
                assert!((2..=6).all(|k| fk.frame_origin(k).z >= 0.03 - 0.012));
            }
            // Slow enough: no joint origin faster than 0.15 m/s at the peak.
            let d = leg_duration(
                &chain,
                &at,
                &dq,
                (&limits.qd_max, &limits.qdd_max),
                0.8,
                0.15,
            );
            assert!(d >= joint_motion_duration(&dq, &limits.qd_max, &limits.qdd_max, 0.8));
            // (the leg samples its sweep every 0.03 rad: chords a little shorter than this)
            assert!(d >= 0.97 * MIN_JERK_MAX_VEL * sweep_length(&chain, &at, &dq, n) / 0.15);
            at = *w;
        }
        routed += (r.route.len() > 1) as usize;
    }
    assert!(found >= 5, "{found} of 20 found");
    println!("{found} of 20 found, {routed} through the RRT");
    // A goal surrounded by returns has no clear configuration.
    let goal = Vector3::new(0.1, 0.1, 0.2);
    let cloud: Vec<Vector3<f64>> = twin::robot::workspace::fibonacci_sphere(200)
        .iter()
        .map(|u| goal + u * 0.03)
        .collect();
    let q = JointVector::new(1.4, 0.0, 0.39, 0.0, -1.57, 0.0);
    assert!(search_free_arm(&chain, &q, &goal, &cloud, &seeds).is_none());
}

/// With the world model a route keeps every link from the boundary of unknown space too, by its
/// own clearance (issue 18: no body into space nobody has seen): re-checked 10× more densely
/// than the search checks it, beyond the start's neighbourhood, and a goal inside unknown space
/// has no route at all, though no return is near it.
#[test]
fn found_motions_keep_the_links_out_of_unknown_space() {
    let chain = Chain::mycobot280();
    let seeds = seed_postures(&chain, 32);
    let mut rng = common::rng(9);
    let keep = 0.042;
    let q = JointVector::new(1.4, 0.0, 0.39, 0.0, -1.57, 0.0);
    let start_links = chain.fk(&q);
    let mut found = 0;
    for _ in 0..20 {
        // A shell of unknown space (the boundary's points) off the straight way, kept off
        // the start.
        let (goal, c) = goal_and_blob(&mut rng);
        let unknown: Vec<Vector3<f64>> = twin::robot::workspace::fibonacci_sphere(300)
            .iter()
            .map(|u| c + u * 0.05)
            .collect();
        if link_clearances(&start_links, &unknown)
            .iter()
            .any(|&d| d < keep)
            || (goal - c).norm() < 0.05 + keep
        {
            continue;
        }
        let Some(r) =
            search_beside_unknown(&chain, &q, &[goal], (&[], 0.05), (&unknown, keep), &seeds)
        else {
            continue;
        };
        found += 1;
        // Every leg in 100 steps (a leg is at most a few radians: 0.03 rad apart or less).
        let dense = std::iter::once(q)
            .chain(r.route.iter().copied())
            .collect::<Vec<_>>();
        for leg in dense.windows(2) {
            for i in 0..=100 {
                let qi = leg[0] + (leg[1] - leg[0]) * (i as f64 / 100.0);
                let d = link_clearances(&chain.fk(&qi), &unknown);
                for (k, dk) in d.iter().enumerate() {
                    // Between checks 0.03 rad apart a link point moves up to ~1 cm.
                    assert!(*dk >= keep - 0.012, "link {k} at {i}/100: {dk}");
                }
            }
        }
    }
    assert!(found >= 5, "{found} of 20 found");
    // A goal inside a ball of unknown space: no posture there keeps the clearance, and without
    // the boundary the same search finds one.
    let goal = Vector3::new(0.1, 0.1, 0.2);
    let unknown: Vec<Vector3<f64>> = twin::robot::workspace::fibonacci_sphere(200)
        .iter()
        .map(|u| goal + u * 0.03)
        .collect();
    assert!(
        search_beside_unknown(&chain, &q, &[goal], (&[], 0.05), (&unknown, keep), &seeds).is_none()
    );
    assert!(search_beside_unknown(&chain, &q, &[goal], (&[], 0.05), (&[], keep), &seeds).is_some());
}

/// With a joint-space reference the IK-MPC tracks the joint motion on the ideal plant, pose
/// reference or not, within the limits.
#[test]
fn the_mpc_tracks_a_joint_space_reference() {
    let chain = Chain::mycobot280();
    let params = MpcParams::default();
    let mut mpc = IkMpc::new(chain.clone(), params.clone()).unwrap();
    let q0 = JointVector::new(0.3, -0.2, 0.4, 0.1, -1.2, 0.2);
    let q1 = JointVector::new(1.1, -0.9, 1.0, -0.6, 0.3, -0.5);
    let seg = Segment::joint_space(&chain, 0.0, 2.0, &q0, &q1, 0.01);
    let (mut q, mut qd, mut qdd_prev) = (q0, JointVector::zeros(), JointVector::zeros());
    let obstacles = ObstaclePoints::default();
    let ts = params.ts;
    let mut worst = 0.0f64;
    for k in 0..250 {
        let t = k as f64 * ts;
        let refs: Vec<_> = (1..=params.horizon)
            .map(|i| seg.sample_joints(t + i as f64 * ts).unwrap())
            .collect();
        mpc.set_joint_reference(&refs);
        let x_d: Vec<_> = (1..=params.horizon)
            .map(|i| seg.sample(t + i as f64 * ts).x)
            .collect();
        let xd_d: Vec<_> = (1..=params.horizon)
            .map(|i| seg.sample(t + i as f64 * ts).xd)
            .collect();
        let out = mpc
            .step(&MpcInput {
                q,
                qd,
                qdd_prev,
                x_d: &x_d,
                xd_d: &xd_d,
                obstacles: &obstacles,
                d_i: 0.05,
                d_s: 0.04,
            })
            .unwrap();
        assert!(!out.diag.fallback);
        let limits = MotionLimits::default();
        for j in 0..6 {
            assert!(out.qdd[j].abs() <= limits.qdd_max[j] + 1e-6);
        }
        let (a, b) = double_integrator(&q, &qd, &out.qdd, ts);
        q = a;
        qd = b;
        qdd_prev = out.qdd;
        worst = worst.max((q - seg.sample_joints(t + ts).unwrap().0).amax());
    }
    assert!(worst < 5e-3, "largest joint tracking error {worst} rad");
    assert!((q - q1).amax() < 1e-4, "final error {}", (q - q1).amax());
    // An empty reference restores pose tracking.
    mpc.set_joint_reference(&[]);
}

#[test]
fn reconfiguration_parameters_are_checked_by_name() {
    let chain = Chain::mycobot280();
    let ws = Workspace::mycobot280();
    for (key, params) in [
        (
            "planner.reconfigure_after",
            PlannerParams {
                reconfigure_after: -1.0,
                ..PlannerParams::default()
            },
        ),
        (
            "planner.reconfigure_speed",
            PlannerParams {
                reconfigure_speed: 0.0,
                ..PlannerParams::default()
            },
        ),
        (
            "planner.reconfigure_clearance",
            PlannerParams {
                reconfigure_clearance: f64::NAN,
                ..PlannerParams::default()
            },
        ),
    ] {
        let e = Planner::new(
            chain.clone(),
            ws.clone(),
            params,
            LidarParams::default(),
            MotionLimits::default(),
        )
        .expect_err("refused");
        assert!(e.to_string().contains(key), "{e}");
    }
    let e = IkMpc::new(
        chain,
        MpcParams {
            joint_k: 250.0,
            ..MpcParams::default()
        },
    )
    .err()
    .expect("refused");
    assert!(e.to_string().contains("mpc.joint_k"), "{e}");
}

/// Staging points (where a route ends when the goal is too near a surface): on the ray from
/// the nearest return through the goal, each `clearance + step` from that return; none for a
/// goal the clearance or more from every return, an empty cloud or a return at the goal.
#[test]
fn staging_points_lie_beyond_the_goal_away_from_its_nearest_return() {
    let goal = Vector3::new(0.05, -0.2, -0.01);
    // A patch of ground returns 4 cm below the goal, and one far return.
    let mut cloud: Vec<Vector3<f64>> = (0..25)
        .map(|i| {
            Vector3::new(
                0.01 * (i % 5) as f64 + 0.03,
                -0.22 + 0.01 * (i / 5) as f64,
                -0.05,
            )
        })
        .collect();
    cloud.push(Vector3::new(0.4, 0.4, 0.3));
    let nearest = Vector3::new(0.05, -0.2, -0.05);
    let pts = staging_points(&goal, &cloud, 0.045);
    assert_eq!(pts.len(), 3);
    for (p, step) in pts.iter().zip([0.01, 0.03, 0.05]) {
        assert!(((p - nearest).norm() - (0.045 + step)).abs() < 1e-12);
        // Straight above the goal (the nearest return is straight below it).
        assert!((p.x - goal.x).abs() < 1e-12 && (p.y - goal.y).abs() < 1e-12 && p.z > goal.z);
    }
    assert!(pts
        .windows(2)
        .all(|w| (w[0] - goal).norm() < (w[1] - goal).norm()));
    // A goal the route clearance or more from every return needs none (0.05 m, 0.25 m).
    assert!(staging_points(&Vector3::new(0.05, -0.2, 0.0), &cloud, 0.045).is_empty());
    assert!(staging_points(&Vector3::new(0.05, -0.2, 0.2), &cloud, 0.045).is_empty());
    assert!(staging_points(&goal, &[], 0.045).is_empty());
    assert!(staging_points(&goal, &[goal], 0.045).is_empty());
}

/// A goal 4 cm above seen ground has no posture a route may end in (its end effector would be
/// within the route clearance of the returns); the search then ends its route at a staging
/// point above the goal.
#[test]
fn a_goal_near_the_ground_is_routed_to_a_staging_point_above_it() {
    let chain = Chain::mycobot280();
    let seeds = seed_postures(&chain, 32);
    let goal = Vector3::new(0.0, -0.22, -0.01);
    let cloud: Vec<Vector3<f64>> = (0..400)
        .map(|i| {
            Vector3::new(
                -0.1 + 0.01 * (i % 20) as f64,
                -0.32 + 0.01 * (i / 20) as f64,
                -0.05,
            )
        })
        .collect();
    let q = JointVector::new(1.396, 0.0, 0.39, 0.0, -1.57, 0.0);
    assert!(search_free_arm(&chain, &q, &goal, &cloud, &seeds).is_none());
    let points: Vec<Vector3<f64>> = std::iter::once(goal)
        .chain(staging_points(&goal, &cloud, 0.045))
        .collect();
    let r = search_points(&chain, &q, &points, &cloud, &seeds, 0.045)
        .expect("a route to a staging point");
    let end = chain.fk(r.route.last().unwrap()).ee_position();
    assert!((end - r.p_goal).norm() < 1e-4);
    assert!((r.p_goal.x - goal.x).abs() < 1e-9 && (r.p_goal.y - goal.y).abs() < 1e-9);
    assert!(
        r.p_goal.z > goal.z + 0.03 && r.p_goal.z < goal.z + 0.07,
        "{:?}",
        r.p_goal
    );
}
