//! FK of all frames plus the 6×6 geometric Jacobian (goal: < 1 µs median on one core), on the
//! configuration of `twin bench`'s `fk` figure (`twin::bench::fixtures::fk_scene`).

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use twin::robot::Fk;

fn kinematics(c: &mut Criterion) {
    let s = twin::bench::fixtures::fk_scene();
    let (chain, q) = (&s.chain, s.q);
    let mut fk = Fk::default();
    c.bench_function("fk all frames + jacobian", |b| {
        b.iter(|| {
            chain.fk_into(black_box(&q), &mut fk);
            black_box(fk.jacobian())
        })
    });
    c.bench_function("fk all frames", |b| {
        b.iter(|| chain.fk_into(black_box(&q), &mut fk))
    });
    chain.fk_into(&q, &mut fk);
    c.bench_function("analytical jacobian", |b| {
        b.iter(|| black_box(&fk).analytical_jacobian())
    });
    let p = fk.frame_origin(3);
    c.bench_function("point jacobian", |b| {
        b.iter(|| black_box(&fk).point_jacobian(3, black_box(&p)))
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
