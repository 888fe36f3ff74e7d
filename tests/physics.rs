//! The Rapier plant: multibody kinematics equal the chain's FK, the servo motors track smooth
//! trajectories at the limits of Table 1.1 under gravity, torque limits hold, kinematic
//! obstacles follow their motion.

mod common;

use twin::params::MotionLimits;
use twin::robot::{Chain, Iso, JointVector, N_JOINTS};
use twin::world::{PhysicsParams, Plant, Scenario, SceneGeometry, Truth, TruthParams};

const GROUND: f64 = -0.05;

fn pose_error(a: &Iso, b: &Iso) -> (f64, f64) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let dr = (a.rotation.matrix() - b.rotation.matrix()).amax();
    (dp, dr)
}

/// Random configurations whose bodies keep 1 cm from each other and from the ground.
fn free_configurations(chain: &Chain, n: usize, seed: u64) -> Vec<JointVector> {
    let mut rng = common::rng(seed);
    let mut truth = Truth::new(chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    let scene = SceneGeometry::new(&[], GROUND);
    let mut out = Vec::new();
    while out.len() < n {
        let q = common::random_q(chain, &mut rng);
        let d = truth.distances(&chain.fk(&q).bodies, &scene);
        if d.clearance > 0.01 && d.self_clearance > 0.01 {
            out.push(q);
        }
    }
    out
}

#[test]
fn multibody_link_poses_equal_fk_while_holding() {
    let chain = Chain::mycobot280();
    let mut worst_measured: (f64, f64) = (0.0, 0.0);
    let mut worst_commanded: (f64, f64) = (0.0, 0.0);
    for q in free_configurations(&chain, 20, 5) {
        // Under gravity the stiff servos hold q up to a small sag: the bodies sit exactly
        // where FK puts them for the joint angles the simulation reports.
        let mut plant = Plant::new(&chain, &[], GROUND, &PhysicsParams::default(), &q).unwrap();
        for _ in 0..50 {
            plant.step();
        }
        let (qm, qdm) = plant.joint_state();
        assert!(
            (qm - q).amax() < 1e-3,
            "holds within a milliradian: {}",
            (qm - q).amax()
        );
        assert!(
            qdm.amax() < 1e-3,
            "at rest: {:?} (q error {:?})",
            qdm.as_slice(),
            (qm - q).as_slice()
        );
        let fk = chain.fk(&qm);
        let poses = plant.link_poses();
        for (k, pose) in poses.iter().enumerate() {
            let (dp, dr) = pose_error(pose, &fk.bodies[k]);
            worst_measured = (worst_measured.0.max(dp), worst_measured.1.max(dr));
        }
        // Without gravity nothing loads the joints: the bodies are at FK(q) itself.
        let p0 = PhysicsParams {
            gravity: 0.0,
            ..PhysicsParams::default()
        };
        let mut plant = Plant::new(&chain, &[], GROUND, &p0, &q).unwrap();
        for _ in 0..50 {
            plant.step();
        }
        let fk = chain.fk(&q);
        let poses = plant.link_poses();
        for (k, pose) in poses.iter().enumerate() {
            let (dp, dr) = pose_error(pose, &fk.bodies[k]);
            worst_commanded = (worst_commanded.0.max(dp), worst_commanded.1.max(dr));
        }
    }
    eprintln!(
        "multibody vs FK: {:.2e} m / {:.2e} (rotation) at the measured angles under gravity; {:.2e} m / {:.2e} at the commanded angles without gravity",
        worst_measured.0, worst_measured.1, worst_commanded.0, worst_commanded.1
    );
    assert!(worst_measured.0 < 1e-6 && worst_measured.1 < 1e-6);
    assert!(worst_commanded.0 < 1e-6 && worst_commanded.1 < 1e-6);
}

#[test]
fn teleport_puts_the_arm_at_rest_anywhere() {
    let chain = Chain::mycobot280();
    let qs = free_configurations(&chain, 3, 9);
    let mut plant = Plant::new(&chain, &[], GROUND, &PhysicsParams::default(), &qs[0]).unwrap();
    for q in &qs {
        plant.teleport(q);
        let (qm, qd) = plant.joint_state();
        assert!((qm - q).amax() < 1e-12);
        assert_eq!(qd.amax(), 0.0);
        let fk = chain.fk(q);
        for (p, f) in plant.link_poses().iter().zip(&fk.bodies) {
            assert!(pose_error(p, f).0 < 1e-12);
        }
    }
}

#[test]
fn joints_track_smooth_trajectories_at_the_table_1_1_limits() {
    // Every joint: q = q0 ± A(1 − cos ωt) with A ω = 3.14 rad/s and A ω² = 15 rad/s², the
    // velocity and acceleration limits of Table 1.1, under gravity, for three periods. The
    // set-point of each control step is the reference at its end (position and velocity).
    let chain = Chain::mycobot280();
    let limits = MotionLimits::default();
    let params = PhysicsParams::default();
    #[allow(clippy::approx_constant)] // a speed just under Table 1.1's 3.1416 rad/s
    let (v, a) = (3.14, 15.0);
    let w = a / v;
    let amp = v / w;
    let cases = [
        (
            JointVector::from_row_slice(&[-0.6, -0.9, -0.5, -0.7, -1.0, -0.6]),
            1.0,
        ),
        (
            JointVector::from_row_slice(&[1.0, 0.5, 0.9, 0.8, 0.4, 1.2]),
            -1.0,
        ),
    ];
    let mut truth = Truth::new(&chain, &limits, &TruthParams::default()).unwrap();
    let scene = SceneGeometry::new(&[], GROUND);
    let (mut se, mut n, mut max_err) = (0.0, 0usize, 0.0f64);
    let mut se_v = 0.0;
    let (mut vmax, mut amax) = (0.0f64, 0.0f64);
    for (q0, sign) in cases {
        let mut plant = Plant::new(&chain, &[], GROUND, &params, &q0).unwrap();
        let reference = |t: f64| {
            let q = q0.map(|c| c) + JointVector::repeat(sign * amp * (1.0 - (w * t).cos()));
            let qd = JointVector::repeat(sign * amp * w * (w * t).sin());
            (q, qd)
        };
        let steps = (3.0 * std::f64::consts::TAU / w / params.control_period).ceil() as usize;
        for i in 1..=steps {
            let t = i as f64 * params.control_period;
            let (qr, qdr) = reference(t);
            vmax = vmax.max(qdr.amax());
            amax = amax.max((amp * w * w * (w * t).cos()).abs());
            plant.set_setpoint(&qr, &qdr);
            plant.step();
            let (q, qd) = plant.joint_state();
            let e = q - qr;
            se += e.norm_squared();
            se_v += (qd - qdr).norm_squared();
            n += N_JOINTS;
            max_err = max_err.max(e.amax());
            let mut contacts = Vec::new();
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
    }
    let rms = (se / n as f64).sqrt();
    let rms_v = (se_v / n as f64).sqrt();
    eprintln!(
        "tracking at |q̇| ≤ {vmax:.3} rad/s, |q̈| ≤ {amax:.2} rad/s²: RMS {rms:.3e} rad, max {max_err:.3e} rad over {} joint samples; velocity RMS {rms_v:.3e} rad/s",
        n
    );
    assert!(rms_v <= 0.05, "velocity RMS {rms_v}");
    assert!(vmax > 3.13 && amax > 14.9, "the reference uses the limits");
    assert!(rms <= 1e-3, "RMS {rms}");
    assert!(max_err <= 5e-3, "max {max_err}");
    let s = truth.summary();
    assert_eq!(s.collisions, 0, "free motion: no contact");
    assert_eq!(s.self_collisions, 0);
}

#[test]
fn motor_torque_is_limited_by_the_effort() {
    // With 0.05 N·m motors the shoulder cannot hold the arm out horizontally (about 1.3 N·m of
    // gravity load): it sags; with the URDF efforts it holds.
    let chain = Chain::mycobot280();
    let q = JointVector::from_row_slice(&[0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0]);
    let weak = PhysicsParams {
        max_torque: Some([0.05; N_JOINTS]),
        ..PhysicsParams::default()
    };
    let mut plant = Plant::new(&chain, &[], GROUND, &weak, &q).unwrap();
    for _ in 0..30 {
        plant.step();
    }
    let (qw, _) = plant.joint_state();
    assert!(
        (qw - q).amax() > 0.05,
        "weak motors sag: {}",
        (qw - q).amax()
    );
    let mut plant = Plant::new(&chain, &[], GROUND, &PhysicsParams::default(), &q).unwrap();
    for _ in 0..30 {
        plant.step();
    }
    let (qs, _) = plant.joint_state();
    assert!((qs - q).amax() < 1e-3);
}

#[test]
fn kinematic_obstacles_follow_their_motion() {
    let chain = Chain::mycobot280();
    let s = Scenario::builtin("dynamic").unwrap();
    let world = s.instantiate(None).unwrap();
    let mut plant = Plant::new(
        &chain,
        &world.obstacles,
        s.ground_z,
        &PhysicsParams::default(),
        &s.q_init,
    )
    .unwrap();
    let i = world.obstacles.iter().position(|o| o.is_moving()).unwrap();
    for _ in 0..150 {
        plant.step();
    }
    let expect = world.obstacles[i].pose_at(plant.time()).translation.vector;
    let got = plant.obstacle_position(i).unwrap();
    assert!((got - expect).norm() < 1e-9, "{got:?} vs {expect:?}");
    assert!((expect - world.obstacles[i].pose.translation.vector).norm() > 0.05);
}

#[test]
fn bad_physics_parameters_are_refused() {
    let chain = Chain::mycobot280();
    let q = JointVector::zeros();
    for p in [
        PhysicsParams {
            substeps: 0,
            ..PhysicsParams::default()
        },
        PhysicsParams {
            motor_stiffness: f64::NAN,
            ..PhysicsParams::default()
        },
        PhysicsParams {
            max_torque: Some([1.0, 1.0, -1.0, 1.0, 1.0, 1.0]),
            ..PhysicsParams::default()
        },
    ] {
        assert!(Plant::new(&chain, &[], GROUND, &p, &q).is_err());
    }
    let out = JointVector::from_row_slice(&[3.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!(Plant::new(&chain, &[], GROUND, &PhysicsParams::default(), &out).is_err());
}

#[test]
fn setpoint_interpolation_meets_both_ends() {
    use twin::world::physics::hermite;
    let p0 = JointVector::repeat(0.1);
    let v0 = JointVector::repeat(-0.5);
    let p1 = JointVector::repeat(0.3);
    let v1 = JointVector::repeat(2.0);
    let (q, qd) = hermite(&p0, &v0, &p1, &v1, 0.0, 0.01);
    assert!((q - p0).amax() < 1e-15 && (qd - v0).amax() < 1e-12);
    let (q, qd) = hermite(&p0, &v0, &p1, &v1, 1.0, 0.01);
    assert!((q - p1).amax() < 1e-15 && (qd - v1).amax() < 1e-12);
    // A constant velocity is reproduced exactly in between.
    let (q, qd) = hermite(&p0, &v1, &(p0 + v1 * 0.01), &v1, 0.3, 0.01);
    assert!((q - (p0 + v1 * 0.003)).amax() < 1e-15 && (qd - v1).amax() < 1e-12);
}

#[test]
fn physics_parameters_read_from_config_with_defaults() {
    let p: PhysicsParams =
        serde_json::from_str(r#"{"substeps": 5, "solver_iterations": 4}"#).unwrap();
    assert_eq!(p.substeps, 5);
    assert_eq!(p.solver_iterations, 4);
    assert_eq!(p.motor_stiffness, PhysicsParams::default().motor_stiffness);
    assert!(
        serde_json::from_str::<PhysicsParams>(r#"{"substep": 5}"#).is_err(),
        "unknown keys refused"
    );
    let d = PhysicsParams::default();
    assert_eq!(
        (
            d.substeps,
            d.solver_iterations,
            d.pgs_iterations,
            d.control_period
        ),
        (5, 1, 30, 0.01)
    );
    assert_eq!((d.motor_stiffness, d.motor_damping), (1e5, 300.0));
    assert!(d.max_torque.is_none(), "URDF efforts by default");
}

#[test]
fn the_same_inputs_give_the_same_simulation() {
    // Seeded validation runs rely on it: two plants fed the same set-points agree bit for bit,
    // contacts with a moving obstacle included.
    let chain = Chain::mycobot280();
    let s = Scenario::builtin("dynamic").unwrap();
    let world = s.instantiate(None).unwrap();
    let run = || {
        let mut plant = Plant::for_world(&chain, &world, &PhysicsParams::default()).unwrap();
        let mut trace = Vec::new();
        for i in 0..300 {
            let t = (i + 1) as f64 * 0.01;
            let q = s.q_init + JointVector::repeat(0.3 * (1.0 - (2.0 * t).cos()));
            let qd = JointVector::repeat(0.6 * (2.0 * t).sin());
            plant.set_setpoint(&q, &qd);
            plant.step();
            let (q, qd) = plant.joint_state();
            trace.push((q, qd));
        }
        trace
    };
    assert_eq!(run(), run());
}

/// Regression (the servo velocity ratchet): the loop plans every set-point from the measured
/// state, so any bias of the measured velocity re-enters each step. With the set-point read
/// mid-substep and the velocity over the last substep, a commanded 12.75 rad/s² held from rest
/// to 3 rad/s was measured at up to 13.8 rad/s² (10 substeps) and 22 (5 substeps), the error
/// growing with the velocity. With the defaults every joint's measured acceleration stays
/// within 2 % of the command at every step.
#[test]
fn a_constant_acceleration_planned_from_the_measured_state_is_measured_back() {
    let chain = Chain::mycobot280();
    let q0 = JointVector::new(0.4, 0.0, 0.4, 0.0, -1.2, 0.0);
    let worst_error = |params: &PhysicsParams| {
        let mut plant = Plant::new(&chain, &[], GROUND, params, &q0).unwrap();
        let ts = params.control_period;
        let a = JointVector::from_element(12.75);
        let (_, mut qd_prev) = plant.joint_state();
        let mut worst: f64 = 0.0;
        for _ in 0..24 {
            let (q, qd) = plant.joint_state();
            plant.set_setpoint(&(q + qd * ts + a * (0.5 * ts * ts)), &(qd + a * ts));
            plant.step();
            let (_, qd1) = plant.joint_state();
            worst = worst.max(((qd1 - qd_prev) / ts - a).amax() / 12.75);
            qd_prev = qd1;
        }
        let (_, qd) = plant.joint_state();
        assert!(qd.min() > 2.8, "reached about 3 rad/s: {:?}", qd.as_slice());
        worst
    };
    let exact = worst_error(&PhysicsParams::default());
    eprintln!("defaults: worst relative acceleration error {exact:.4}");
    assert!(exact < 0.02, "defaults: {exact}");
}
