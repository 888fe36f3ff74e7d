//! Collision truth catches what it must: the arm driven into an obstacle on purpose (no
//! controller) touches it, reads a clearance ≤ 0 and the step it happened; distances equal a
//! brute-force computation; penetration is negative; self-collisions and limit violations count.

mod common;

use nalgebra::Vector3;
use twin::params::MotionLimits;
use twin::robot::{Chain, Iso, JointVector, Shape, N_JOINTS};
use twin::world::geometry::ArmGeometry;
use twin::world::physics::Owner;
use twin::world::truth::signed_distance;
use twin::world::{
    Motion, Obstacle, Part, PhysicsParams, Plant, Primitive, Scenario, SceneGeometry, Truth,
    TruthParams,
};

const GROUND: f64 = -0.05;

fn cube(name: &str, at: Vector3<f64>, half: f64) -> Obstacle {
    Obstacle {
        name: name.into(),
        pose: Iso::translation(at.x, at.y, at.z),
        parts: vec![Part {
            pose: Iso::identity(),
            primitive: Primitive::Box {
                half_extents: Vector3::repeat(half),
            },
        }],
        motion: Motion::Static,
    }
}

/// Minimum-jerk blend 0 → 1 over [0, 1] and its derivative.
fn min_jerk(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (
        10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5),
        30.0 * s.powi(2) - 60.0 * s.powi(3) + 30.0 * s.powi(4),
    )
}

#[test]
fn driving_the_arm_into_an_obstacle_is_caught_at_the_right_step() {
    let chain = Chain::mycobot280();
    let q0 = Scenario::builtin("circle").unwrap().q_init;
    // A 4 cm cube where the end effector would be after turning joint 1 by +0.8 rad.
    let mut q_hit = q0;
    q_hit[0] += 0.8;
    let obstacles = vec![cube("block", chain.fk(&q_hit).ee_position(), 0.02)];
    let scene = SceneGeometry::new(&obstacles, GROUND);
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    let start = truth.distances(&chain.fk(&q0).bodies, &scene).clearance;
    assert!(start > 0.01, "clear at the start: {start}");

    // Joint 1 swings +1 rad in 1 s (minimum jerk), no controller, straight through the cube.
    let params = PhysicsParams::default();
    let ts = params.control_period;
    let reference = |t: f64| {
        let (s, ds) = min_jerk(t);
        let mut q = q0;
        q[0] += s;
        let mut qd = JointVector::zeros();
        qd[0] = ds;
        (q, qd)
    };
    // Where kinematics alone says the arm would first touch the cube.
    let steps = 150;
    let ideal = (0..steps)
        .find(|&i| {
            let (q, _) = reference((i + 1) as f64 * ts);
            truth.distances(&chain.fk(&q).bodies, &scene).clearance <= 0.0
        })
        .expect("the swing passes through the cube");

    let mut plant = Plant::new(&chain, &obstacles, GROUND, &params, &q0).unwrap();
    let mut contacts = Vec::new();
    let mut narrow_phase_contacts = 0;
    for i in 0..steps {
        let (q, qd) = reference((i + 1) as f64 * ts);
        plant.set_setpoint(&q, &qd);
        plant.step();
        let (qm, qdm) = plant.joint_state();
        plant.contacts(0.0, &mut contacts);
        narrow_phase_contacts += contacts
            .iter()
            .filter(|c| c.other == Owner::Obstacle(0))
            .count();
        truth.record(
            plant.time(),
            &qm,
            &qdm,
            &plant.link_poses(),
            &scene,
            &contacts,
        );
    }
    let s = truth.summary().clone();
    eprintln!(
        "contact: first at step {:?} (t = {:?} s; kinematics alone: step {ideal}), min clearance {:.4} m, {} steps in contact, {narrow_phase_contacts} narrow-phase contacts",
        s.first_contact_step, s.first_contact_time_s, s.min_clearance_m, s.collisions
    );
    assert!(
        narrow_phase_contacts > 0,
        "the narrow phase reports the contact"
    );
    assert!(s.min_clearance_m <= 0.0);
    let first = s.first_contact_step.expect("a contact");
    assert!(
        first + 2 >= ideal && first <= ideal + 2,
        "first contact at step {first}, kinematics say {ideal}"
    );
    assert!((s.first_contact_time_s.unwrap() - (first + 1) as f64 * ts).abs() < 1e-9);
    let step = &truth.steps()[first];
    assert!(step.collision && step.clearance <= 0.0);
    assert_eq!(step.closest.1, Owner::Obstacle(0));
    assert!(step.obstacle[0].iter().any(|&d| d <= 0.0));
    // The contact is physical: the cube stops the arm short of the commanded swing.
    let (q_end, _) = plant.joint_state();
    let (q_cmd, _) = reference(steps as f64 * ts);
    assert!(
        q_cmd[0] - q_end[0] > 0.1,
        "blocked: {} vs {}",
        q_end[0],
        q_cmd[0]
    );
    // Before the first contact, nothing was flagged.
    assert!(truth.steps()[..first].iter().all(|s| !s.collision));
}

#[test]
fn clearances_equal_a_brute_force_computation() {
    let chain = Chain::mycobot280();
    let arm = ArmGeometry::new(&chain).unwrap();
    let s = Scenario::builtin("cluttered").unwrap();
    let params = TruthParams::default();
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &params).unwrap();
    let mut rng = common::rng(77);
    let mut poses = Vec::new();
    for seed in 0..40 {
        let world = s.instantiate(Some(seed)).unwrap();
        let q = common::random_q(&chain, &mut rng);
        let fk = chain.fk(&q);
        arm.world_poses(&fk.bodies, &mut poses);
        let d = truth.distances(&fk.bodies, &world.geometry);
        let mut best = f64::INFINITY;
        let mut per = vec![[f64::INFINITY; N_JOINTS + 1]; world.obstacles.len()];
        for (a, pa) in arm.shapes.iter().zip(&poses) {
            for part in &world.geometry.parts {
                let x = signed_distance(pa, a.shape.as_ref(), &part.world, part.shape.as_ref());
                per[part.obstacle][a.body] = per[part.obstacle][a.body].min(x);
                best = best.min(x);
            }
            if a.body > 0 {
                let low = a.shape.compute_aabb(pa).mins.z - GROUND;
                best = best.min(low);
            }
        }
        let mut self_best = f64::INFINITY;
        for (i, a) in arm.shapes.iter().enumerate() {
            for (j, b) in arm.shapes.iter().enumerate() {
                if b.body > a.body + 1 {
                    self_best = self_best.min(signed_distance(
                        &poses[i],
                        a.shape.as_ref(),
                        &poses[j],
                        b.shape.as_ref(),
                    ));
                }
            }
        }
        assert!(
            (d.clearance - best).abs() < 1e-9,
            "seed {seed}: {} vs {best}",
            d.clearance
        );
        assert!((d.self_clearance - self_best).abs() < 1e-9);
        for (o, row) in per.iter().enumerate() {
            for (b, &rb) in row.iter().enumerate().take(N_JOINTS + 1) {
                if rb < params.exact_within {
                    assert!((d.obstacle[o][b] - rb).abs() < 1e-9);
                } else {
                    assert!(d.obstacle[o][b] <= rb + 1e-12, "a lower bound");
                    assert!(d.obstacle[o][b] >= params.exact_within.min(rb) - 1e-12);
                }
            }
        }
    }
}

#[test]
fn penetration_reads_negative() {
    // A 1 cm ball centred on the flange face (the end effector) sinks 1 cm into link 6.
    let chain = Chain::mycobot280();
    let q = Scenario::builtin("circle").unwrap().q_init;
    let fk = chain.fk(&q);
    let ball = Obstacle {
        name: "ball".into(),
        pose: Iso::from_parts(fk.ee().translation, nalgebra::Rotation3::identity()),
        parts: vec![Part {
            pose: Iso::identity(),
            primitive: Primitive::Sphere { radius: 0.01 },
        }],
        motion: Motion::Static,
    };
    let scene = SceneGeometry::new(std::slice::from_ref(&ball), GROUND);
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    let d = truth.distances(&fk.bodies, &scene);
    assert!((d.clearance + 0.01).abs() < 1e-6, "{}", d.clearance);
    assert_eq!(d.closest, (6, Owner::Obstacle(0)));
    let rec = truth.record(0.01, &q, &JointVector::zeros(), &fk.bodies, &scene, &[]);
    assert!(rec.collision);
    assert_eq!(truth.summary().collisions, 1);
}

#[test]
fn self_collisions_are_counted_and_the_thesis_starts_are_free() {
    let chain = Chain::mycobot280();
    let scene = SceneGeometry::new(&[], GROUND);
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    for name in ["circle", "table", "cluttered", "test1", "test2"] {
        let q = Scenario::builtin(name).unwrap().q_init;
        let d = truth.distances(&chain.fk(&q).bodies, &scene);
        assert!(d.self_clearance > 0.02, "{name}: {}", d.self_clearance);
    }
    let mut rng = common::rng(3);
    let folded = (0..100_000)
        .map(|_| common::random_q(&chain, &mut rng))
        .find(|q| truth.distances(&chain.fk(q).bodies, &scene).self_clearance < -0.005)
        .expect("some configuration folds the arm onto itself");
    let rec = truth.record(
        0.01,
        &folded,
        &JointVector::zeros(),
        &chain.fk(&folded).bodies,
        &scene,
        &[],
    );
    assert!(rec.self_collision);
    assert!(rec.self_pair.1 > rec.self_pair.0 + 1, "non-adjacent pair");
    assert_eq!(truth.summary().self_collisions, 1);
    assert!(truth.summary().min_self_clearance_m < -0.005);
}

#[test]
fn limit_violations_beyond_one_percent_are_counted() {
    let chain = Chain::mycobot280();
    let limits = MotionLimits::default();
    let scene = SceneGeometry::new(&[], GROUND);
    let mut truth = Truth::new(&chain, &limits, &TruthParams::default()).unwrap();
    let bodies = chain.fk(&JointVector::zeros()).bodies;
    let upper = chain.joints[1].limits.upper;
    let ts = 0.01;
    let at = |k: usize, v: f64| {
        let mut x = JointVector::zeros();
        x[k] = v;
        x
    };
    // (q, q̇) per step and what must be flagged.
    let z = JointVector::zeros();
    let cases = [
        (at(1, upper * 1.005), z, false, false, false), // 0.5 % over: tolerated
        (at(1, upper * 1.02), z, true, false, false),   // 2 % over
        (z, at(3, limits.qd_max[3] * 1.02), false, true, true), // and 3.2 rad/s in 0.01 s
        (z, at(3, limits.qd_max[3] * 1.05), false, true, false), // 9.4 rad/s²
        (z, at(3, limits.qd_max[3] * 1.05 - 0.1), false, true, false), // −10 rad/s²
        (z, z, false, false, true),                     // 310 rad/s²
    ];
    for (i, (q, qd, p, v, a)) in cases.iter().enumerate() {
        let rec = truth.record((i + 1) as f64 * ts, q, qd, &bodies, &scene, &[]);
        assert_eq!(
            (
                rec.violations.position,
                rec.violations.velocity,
                rec.violations.acceleration
            ),
            (*p, *v, *a),
            "case {i}"
        );
    }
    let s = truth.summary();
    assert_eq!(s.position_violations, 1);
    assert_eq!(s.velocity_violations, 3);
    assert_eq!(s.acceleration_violations, 2);
    assert_eq!(s.limit_violations, 5);
    assert_eq!(s.steps, cases.len());
}

#[test]
fn driving_the_arm_into_the_ground_is_caught() {
    // Shoulder (joint 2) swung +2 rad in 1 s from the circle's start: the arm comes down and
    // meets the ground (0.05 m below the base; at +2 rad FK is 2.8 cm into it), which stops it.
    let chain = Chain::mycobot280();
    let s = Scenario::builtin("circle").unwrap();
    let world = s.instantiate(None).unwrap();
    let params = PhysicsParams::default();
    let mut plant = Plant::for_world(&chain, &world, &params).unwrap();
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    let mut contacts = Vec::new();
    let mut ground_contacts = 0;
    let swing = |t: f64| {
        let (s, ds) = min_jerk(t);
        let mut q = world.scenario.q_init;
        q[1] += 2.0 * s;
        let mut qd = JointVector::zeros();
        qd[1] = 2.0 * ds;
        (q, qd)
    };
    for i in 0..150 {
        let (q, qd) = swing((i + 1) as f64 * params.control_period);
        plant.set_setpoint(&q, &qd);
        plant.step();
        let (qm, qdm) = plant.joint_state();
        plant.contacts(0.0, &mut contacts);
        ground_contacts += contacts.iter().filter(|c| c.other == Owner::Ground).count();
        truth.record(
            plant.time(),
            &qm,
            &qdm,
            &plant.link_poses(),
            &world.geometry,
            &contacts,
        );
    }
    let sum = truth.summary();
    assert!(ground_contacts > 0);
    assert!(sum.collisions > 0 && sum.min_clearance_m <= 0.0);
    let first = &truth.steps()[sum.first_contact_step.unwrap()];
    assert_eq!(first.closest.1, Owner::Ground);
    assert!(first.ground.iter().any(|&d| d <= 0.0));
    let (q_end, _) = plant.joint_state();
    assert!(
        swing(1.5).0[1] - q_end[1] > 0.05,
        "the ground holds the arm up: {}",
        q_end[1]
    );
}

#[test]
fn a_moving_obstacle_that_hits_a_holding_arm_is_caught() {
    // The arm holds q_init while a 4 cm cube slides at 5 cm/s into its end effector.
    let chain = Chain::mycobot280();
    let q0 = Scenario::builtin("circle").unwrap().q_init;
    let p = chain.fk(&q0).ee_position();
    let mut slider = cube("slider", p + Vector3::new(0.15, 0.0, 0.0), 0.02);
    slider.motion = Motion::Linear {
        velocity: Vector3::new(-0.05, 0.0, 0.0),
    };
    let obstacles = vec![slider];
    let params = PhysicsParams::default();
    let mut plant = Plant::new(&chain, &obstacles, GROUND, &params, &q0).unwrap();
    let mut scene = SceneGeometry::new(&obstacles, GROUND);
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    let mut contacts = Vec::new();
    for _ in 0..300 {
        plant.step();
        scene.update(&obstacles, plant.time());
        let (q, qd) = plant.joint_state();
        plant.contacts(0.0, &mut contacts);
        truth.record(
            plant.time(),
            &q,
            &qd,
            &plant.link_poses(),
            &scene,
            &contacts,
        );
    }
    let s = truth.summary();
    let t = s.first_contact_time_s.expect("the cube reaches the arm");
    // The cube's face starts 0.13 m from the end effector's centre line: contact after
    // roughly (0.13 − flange radius) / 0.05 m/s.
    assert!(t > 1.5 && t < 2.8, "first contact at {t} s");
    assert!(s.min_clearance_m <= 0.0);
    let (q_end, _) = plant.joint_state();
    assert!(
        (q_end - q0).amax() > 0.01,
        "pushed: the contact is physical"
    );
}

#[test]
fn the_summary_carries_the_summary_json_fields() {
    let chain = Chain::mycobot280();
    let scene = SceneGeometry::new(&[], GROUND);
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    let q = Scenario::builtin("circle").unwrap().q_init;
    truth.record(
        0.01,
        &q,
        &JointVector::zeros(),
        &chain.fk(&q).bodies,
        &scene,
        &[],
    );
    let v = serde_json::to_value(truth.summary()).unwrap();
    for key in [
        "collisions",
        "self_collisions",
        "min_clearance_m",
        "min_self_clearance_m",
        "limit_violations",
        "first_contact_time_s",
        "contact_events",
    ] {
        assert!(v.get(key).is_some(), "summary lacks {key}");
    }
    assert_eq!(v["collisions"], 0);
    assert!(v["first_contact_time_s"].is_null());
    assert!(v["min_clearance_m"].as_f64().unwrap() > 0.0);
}

#[test]
fn folding_the_arm_onto_itself_makes_physical_self_contact() {
    // A folded configuration (non-adjacent bodies 1 cm into each other, clear of the ground)
    // reached by one joint from a free one: commanding that motion, the links meet and stop.
    let chain = Chain::mycobot280();
    let scene = SceneGeometry::new(&[], GROUND);
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    let mut rng = common::rng(11);
    let mut dist = |q: &JointVector| truth.distances(&chain.fk(q).bodies, &scene);
    let (q0, fold) = (0..200_000)
        .find_map(|_| {
            let fold = common::random_q(&chain, &mut rng);
            let d = dist(&fold);
            if d.self_clearance > -0.01 || d.clearance < 0.02 {
                return None;
            }
            for k in 0..N_JOINTS {
                for delta in [-1.2, -0.8, 0.8, 1.2] {
                    let mut q0 = fold;
                    q0[k] += delta;
                    if !chain.joints[k].limits.contains(q0[k]) {
                        continue;
                    }
                    let path_clear = (0..=20).all(|i| {
                        let q = q0 + (fold - q0) * (i as f64 / 20.0);
                        dist(&q).clearance > 0.01
                    });
                    let start = dist(&q0);
                    if path_clear && start.self_clearance > 0.01 {
                        return Some((q0, fold));
                    }
                }
            }
            None
        })
        .expect("a one-joint fold exists");
    let params = PhysicsParams::default();
    let mut plant = Plant::new(&chain, &[], GROUND, &params, &q0).unwrap();
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    let mut contacts = Vec::new();
    let mut self_contacts = 0;
    for i in 0..200 {
        let (s, ds) = min_jerk((i + 1) as f64 * params.control_period / 1.5);
        let q = q0 + (fold - q0) * s;
        let qd = (fold - q0) * (ds / 1.5);
        plant.set_setpoint(&q, &qd);
        plant.step();
        let (qm, qdm) = plant.joint_state();
        plant.contacts(0.0, &mut contacts);
        self_contacts += contacts
            .iter()
            .filter(|c| matches!(c.other, Owner::Link(_)))
            .count();
        truth.record(
            plant.time(),
            &qm,
            &qdm,
            &plant.link_poses(),
            &scene,
            &contacts,
        );
    }
    let s = truth.summary();
    eprintln!(
        "fold {:?}: {self_contacts} self contacts, {} self-collision steps, min self clearance {:.4} m",
        fold.as_slice(),
        s.self_collisions,
        s.min_self_clearance_m
    );
    assert!(
        self_contacts > 0,
        "the narrow phase reports link-link contacts"
    );
    assert!(s.self_collisions > 0);
    assert!(s.min_self_clearance_m <= 0.0);
    assert!(s.min_self_clearance_m > -0.005, "the links stop each other");
    let (q_end, _) = plant.joint_state();
    assert!((q_end - fold).amax() > 0.02, "held short of the fold");
}

/// Signed distance from the world point `x` to a URDF collision primitive at world pose `pose`
/// (negative inside), in closed form from the primitive's numbers alone (not Parry's).
fn closed_form_distance(shape: &Shape, pose: &Iso, x: &Vector3<f64>) -> f64 {
    let l = (pose.inverse() * nalgebra::Point3::from(*x)).coords;
    // Outside: the length of the positive parts; inside: the largest (least negative) part.
    let combine = |parts: &[f64]| {
        let out = parts.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
        if out > 0.0 {
            out
        } else {
            parts.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        }
    };
    match shape {
        Shape::Sphere { radius } => l.norm() - radius,
        Shape::Box { half_extents: h } => {
            combine(&[l.x.abs() - h.x, l.y.abs() - h.y, l.z.abs() - h.z])
        }
        Shape::Cylinder {
            radius,
            half_length,
        } => combine(&[l.x.hypot(l.y) - radius, l.z.abs() - half_length]),
        Shape::Capsule {
            radius,
            half_length,
        } => (l - Vector3::z() * l.z.clamp(-half_length, *half_length)).norm() - radius,
        Shape::Mesh { .. } => panic!("the arm's collision geometry is primitives"),
    }
}

/// Height of the lowest point of a URDF collision primitive at world pose `pose` above the
/// ground, in closed form.
fn closed_form_ground(shape: &Shape, pose: &Iso) -> f64 {
    let r = pose.rotation.matrix();
    let z = pose.translation.vector.z;
    // The primitive's axes' z components.
    let az = [r[(2, 0)], r[(2, 1)], r[(2, 2)]];
    let round = |radius: f64, half: f64, cap: bool| {
        let across = (1.0 - az[2] * az[2]).max(0.0).sqrt();
        z - half * az[2].abs() - if cap { radius } else { radius * across }
    };
    (match shape {
        Shape::Sphere { radius } => z - radius,
        Shape::Box { half_extents: h } => z - (0..3).map(|i| h[i] * az[i].abs()).sum::<f64>(),
        Shape::Cylinder {
            radius,
            half_length,
        } => round(*radius, *half_length, false),
        Shape::Capsule {
            radius,
            half_length,
        } => round(*radius, *half_length, true),
        Shape::Mesh { .. } => panic!("the arm's collision geometry is primitives"),
    }) - GROUND
}

/// Points on the surface of a URDF primitive with their outward normals, in its own frame: for
/// a cylinder two points of its mantle and one of each cap; for a box one point on each face.
fn surface_points(shape: &Shape) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    match shape {
        Shape::Cylinder {
            radius: r,
            half_length: h,
        } => {
            let mut v: Vec<_> = [0.3f64, 2.5]
                .iter()
                .map(|&a| {
                    let n = Vector3::new(a.cos(), a.sin(), 0.0);
                    (n * *r + Vector3::z() * (0.3 * h), n)
                })
                .collect();
            for s in [-1.0, 1.0] {
                v.push((Vector3::new(0.2 * r, -0.1 * r, s * h), Vector3::z() * s));
            }
            v
        }
        Shape::Box { half_extents: h } => (0..6)
            .map(|k| {
                let mut n = Vector3::zeros();
                n[k / 2] = if k % 2 == 0 { -1.0 } else { 1.0 };
                let mut p = n.component_mul(h);
                p[(k / 2 + 1) % 3] += 0.3 * h[(k / 2 + 1) % 3];
                (p, n)
            })
            .collect(),
        other => panic!("no surface points for {other:?}"),
    }
}

/// The truth measured against closed-form distances (not against Parry): a 1 cm sphere placed
/// 1.5 cm out from each collision primitive of each arm body (base included), off the mantle
/// and off both caps of every cylinder and off every face of the base's box, for three
/// configurations. Every body's distance to it under `exact_within` equals the smallest closed-
/// form distance from the centre to that body's primitives, minus the radius, to 1e-9 m (farther
/// ones are lower bounds); every body's ground distance is its lowest point's height; the
/// clearance is the smallest of them all and is found at the right body.
#[test]
fn clearances_equal_closed_form_distances_for_every_body() {
    let chain = Chain::mycobot280();
    let params = TruthParams::default();
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &params).unwrap();
    let configurations = [
        Scenario::builtin("circle").unwrap().q_init,
        Scenario::builtin("cluttered").unwrap().q_init,
        JointVector::from_column_slice(&[-0.8, 0.6, -1.1, 0.9, 0.7, -1.3]),
    ];
    let (gap, radius) = (0.015, 0.01);
    let (mut placements, mut exact, mut worst) = (0, 0, 0.0f64);
    for q in &configurations {
        let fk = chain.fk(q);
        // Every primitive at its world pose, with its body.
        let prims: Vec<(usize, &Shape, Iso)> = chain
            .bodies
            .iter()
            .enumerate()
            .flat_map(|(b, body)| {
                let pose = fk.bodies[b];
                body.collisions
                    .iter()
                    .map(move |c| (b, &c.shape, pose * c.pose))
            })
            .collect();
        let mut ground = [f64::INFINITY; N_JOINTS + 1];
        for (b, shape, pose) in &prims {
            if *b > 0 {
                ground[*b] = ground[*b].min(closed_form_ground(shape, pose));
            }
        }
        for (body, shape, pose) in &prims {
            for (p, n) in surface_points(shape) {
                let centre = (pose * nalgebra::Point3::from(p + n * (gap + radius))).coords;
                let ball = Obstacle::sphere("ball", centre, radius);
                let scene = SceneGeometry::new(std::slice::from_ref(&ball), GROUND);
                let d = truth.distances(&fk.bodies, &scene);
                let mut want = [f64::INFINITY; N_JOINTS + 1];
                for (b, s, ps) in &prims {
                    want[*b] = want[*b].min(closed_form_distance(s, ps, &centre) - radius);
                }
                assert!(
                    (want[*body] - gap).abs() < 1e-12 || want[*body] < gap,
                    "placed {gap} m from body {body}"
                );
                placements += 1;
                for b in 0..=N_JOINTS {
                    let got = d.obstacle[0][b];
                    if want[b] < params.exact_within {
                        exact += 1;
                        worst = worst.max((got - want[b]).abs());
                        assert!(
                            (got - want[b]).abs() < 1e-9,
                            "q {q:?}, ball off body {body}: body {b} at {got} m, closed form {} m",
                            want[b]
                        );
                    } else {
                        assert!(got <= want[b] + 1e-12 && got >= params.exact_within - 1e-12);
                    }
                    assert!(
                        b == 0 && d.ground[0].is_infinite()
                            || (d.ground[b] - ground[b]).abs() < 1e-9,
                        "body {b}: ground {} vs {}",
                        d.ground[b],
                        ground[b]
                    );
                }
                let best = want
                    .iter()
                    .chain(ground.iter())
                    .copied()
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    (d.clearance - best).abs() < 1e-9,
                    "{} vs {best}",
                    d.clearance
                );
                let at = match d.closest.1 {
                    Owner::Obstacle(0) => want[d.closest.0],
                    Owner::Ground => ground[d.closest.0],
                    other => panic!("closest to {other:?}"),
                };
                assert!((at - best).abs() < 1e-9, "closest {:?}", d.closest);
            }
        }
    }
    eprintln!(
        "{placements} placements, {exact} exact body distances, largest difference from the closed form {worst:e} m"
    );
    assert!(placements >= 3 * 4 * 13);
}

/// A cylinder obstacle touched: a post of radius 3 cm laid along the flange's cylinder (link 6,
/// radius 2 cm), 1.5 mm apart, then 4 mm into it. Side by side along their whole overlap, their
/// distance is the distance of the axes less both radii (closed form): the truth reads +1.5 mm,
/// then −4 mm and a collision; and the physics' narrow phase reports the contact of link 6 with
/// the post, which pushes the arm aside.
#[test]
fn a_cylinder_obstacle_touching_the_flange_is_measured_and_reported() {
    let chain = Chain::mycobot280();
    let q = Scenario::builtin("circle").unwrap().q_init;
    let fk = chain.fk(&q);
    let flange = &chain.bodies[6].collisions;
    assert_eq!(flange.len(), 1, "link 6 is one cylinder");
    let Shape::Cylinder {
        radius,
        half_length,
    } = flange[0].shape
    else {
        panic!("link 6 is a cylinder")
    };
    let pose = fk.bodies[6] * flange[0].pose;
    let (axis, side) = (pose.rotation * Vector3::z(), pose.rotation * Vector3::x());
    let post = |apart: f64| {
        let (r, h) = (0.03, 0.04);
        // From 2 mm above the bottom of link 6's cylinder out past the flange face.
        let along = -half_length + 0.002 + h;
        let c = pose.translation.vector + axis * along + side * (radius + r + apart);
        Obstacle {
            name: "post".into(),
            pose: Iso::from_parts(nalgebra::Translation3::from(c), pose.rotation),
            parts: vec![Part {
                pose: Iso::identity(),
                primitive: Primitive::Cylinder {
                    radius: r,
                    half_length: h,
                },
            }],
            motion: Motion::Static,
        }
    };
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    for apart in [0.0015, -0.004] {
        let obstacles = vec![post(apart)];
        let scene = SceneGeometry::new(&obstacles, GROUND);
        let d = truth.distances(&fk.bodies, &scene);
        assert!(
            (d.obstacle[0][6] - apart).abs() < 1e-9,
            "link 6 to the post: {} m, closed form {apart} m",
            d.obstacle[0][6]
        );
        let rec = truth.record(0.01, &q, &JointVector::zeros(), &fk.bodies, &scene, &[]);
        assert_eq!(rec.collision, apart < 0.0, "apart {apart}");
        if apart > 0.0 {
            continue;
        }
        // Five control steps holding q, with the post and without.
        let params = PhysicsParams::default();
        let hold = |obstacles: &[Obstacle]| {
            let mut plant = Plant::new(&chain, obstacles, GROUND, &params, &q).unwrap();
            let mut contacts = Vec::new();
            let mut seen = 0;
            for _ in 0..5 {
                plant.step();
                plant.contacts(0.0, &mut contacts);
                seen += contacts
                    .iter()
                    .filter(|c| c.body == 6 && c.other == Owner::Obstacle(0) && c.depth <= 0.0)
                    .count();
            }
            (seen, (plant.joint_state().0 - q).amax())
        };
        let (seen, pushed) = hold(&obstacles);
        let (none, held) = hold(&[]);
        assert!(
            seen > 0 && none == 0,
            "contacts of link 6 with the post: {seen}"
        );
        assert!(
            pushed > 10.0 * held && pushed > 1e-3,
            "the post pushes the arm aside: {pushed} rad (held alone: {held} rad)"
        );
    }
}
