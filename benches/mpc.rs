//! One IK-MPC step (QP build + solve) at M = 5 with 4 obstacle points per link (inside the
//! influence distance) and the six self-collision pairs, for both backends; warm (the solver
//! keeps its previous active set, as in the loop) and cold (reset before every step). The scene
//! is `twin::bench::fixtures::mpc_scene`, which `twin bench` measures too.
//! Goals: median ≤ 50 µs active-set (`twin bench`; issue 8 had 100 µs), ≤ 1 ms clarabel.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use twin::control::SolverKind;

fn mpc_step(c: &mut Criterion) {
    let s = twin::bench::fixtures::mpc_scene(5).expect("the scene builds");
    let inp = s.input();
    for solver in [SolverKind::ActiveSet, SolverKind::Clarabel] {
        let mut mpc = s.controller(solver).unwrap();
        let out = mpc.step(&inp).unwrap();
        eprintln!(
            "{}: rows {} (obstacle {}, self {}), active {}, iterations {}, fallback {}",
            solver.name(),
            out.diag.rows,
            out.diag.obstacle_rows,
            out.diag.self_rows,
            out.diag.active,
            out.diag.iterations,
            out.diag.fallback
        );
        c.bench_function(&format!("mpc step M=5 {} warm", solver.name()), |b| {
            b.iter(|| black_box(mpc.step(black_box(&inp)).unwrap()))
        });
        c.bench_function(&format!("mpc step M=5 {} cold", solver.name()), |b| {
            b.iter(|| {
                mpc.reset_warm_start();
                black_box(mpc.step(black_box(&inp)).unwrap())
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = mpc_step
}
criterion_main!(benches);
