//! One physics step (one control period T_s = 10 ms: ten substeps) of the arm among the 14
//! obstacles of `cluttered`, tracking a moving set-point; and the collision truth's distances of one step.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use twin::params::MotionLimits;
use twin::robot::{Chain, JointVector};
use twin::world::{PhysicsParams, Plant, Scenario, Truth, TruthParams};

fn physics(c: &mut Criterion) {
    let chain = Chain::mycobot280();
    let s = Scenario::builtin("cluttered").expect("built-in");
    let world = s.instantiate(None).expect("scene");
    let params = PhysicsParams::default();
    let mut plant =
        Plant::new(&chain, &world.obstacles, s.ground_z, &params, &s.q_init).expect("plant builds");
    let mut t = 0.0f64;
    c.bench_function("physics step", |b| {
        b.iter(|| {
            t += params.control_period;
            // A slow sway of every joint around q_init (no contact).
            let q = JointVector::from_fn(|k, _| s.q_init[k] + 0.1 * (t + k as f64).sin());
            let qd = JointVector::from_fn(|k, _| 0.1 * (t + k as f64).cos());
            plant.set_setpoint(&q, &qd);
            plant.step();
            black_box(plant.joint_state())
        })
    });
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default())
        .expect("truth builds");
    let (q, qd) = plant.joint_state();
    let poses = plant.link_poses();
    let mut contacts = Vec::new();
    plant.contacts(0.0, &mut contacts);
    truth.record(0.0, &q, &qd, &poses, &world.geometry, &contacts);
    c.bench_function("truth distances cluttered", |b| {
        b.iter(|| black_box(truth.distances(black_box(&poses), &world.geometry)))
    });
}

criterion_group!(benches, physics);
criterion_main!(benches);
