//! One physics step (one control period T_s = 10 ms: ten substeps) of the arm among the 14
//! obstacles of `cluttered`, tracking a moving set-point (`twin::bench::fixtures::physics_scene`,
//! the scene of `twin bench`); and the collision truth's distances of one step.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use twin::params::MotionLimits;
use twin::robot::Chain;
use twin::world::{Truth, TruthParams};

fn physics(c: &mut Criterion) {
    let mut s = twin::bench::fixtures::physics_scene().expect("plant builds");
    c.bench_function("physics step", |b| b.iter(|| s.step()));
    let chain = Chain::mycobot280();
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default())
        .expect("truth builds");
    let (q, qd) = s.plant.joint_state();
    let poses = s.plant.link_poses();
    let mut contacts = Vec::new();
    s.plant.contacts(0.0, &mut contacts);
    truth.record(0.0, &q, &qd, &poses, &s.world.geometry, &contacts);
    c.bench_function("truth distances cluttered", |b| {
        b.iter(|| black_box(truth.distances(black_box(&poses), &s.world.geometry)))
    });
}

criterion_group!(benches, physics);
criterion_main!(benches);
