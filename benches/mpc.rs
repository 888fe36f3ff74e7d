//! One IK-MPC step (QP build + solve) at M = 5 with 4 obstacle points per link (inside the
//! influence distance) and the six self-collision pairs, for both backends; warm (the solver
//! keeps its previous active set, as in the loop) and cold (reset before every step).
//! Goals (issue 8): median ≤ 100 µs active-set, ≤ 1 ms clarabel.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use std::hint::black_box;
use twin::control::ikbench::{arc_reference, thesis_weights};
use twin::control::{IdealPlant, IkMpc, MpcInput, ObstaclePoints, Plant, SolverKind};
use twin::params::MotionLimits;
use twin::robot::{Chain, JointVector};

/// A moving state 1.5 s into the arc and 4 obstacle points per link 4.2–4.8 cm from each link point.
fn scene() -> (
    JointVector,
    JointVector,
    Vec<nalgebra::Vector6<f64>>,
    Vec<nalgebra::Vector6<f64>>,
    ObstaclePoints,
) {
    let chain = Chain::mycobot280();
    let (q0, r) = arc_reference(&chain);
    let mut mpc = IkMpc::new(chain.clone(), thesis_weights(5)).unwrap();
    let mut plant = IdealPlant::at_rest(q0);
    let none = ObstaclePoints::new();
    let k0 = 150;
    for k in 0..k0 {
        let (q, qd) = plant.measure();
        let out = mpc
            .step(&MpcInput {
                q,
                qd,
                qdd_prev: JointVector::zeros(),
                x_d: &r.x[k + 1..k + 6],
                xd_d: &r.xd[k + 1..k + 6],
                obstacles: &none,
                d_i: 0.05,
                d_s: 0.04,
            })
            .unwrap();
        plant.apply(&out, 0.01);
    }
    let (q, qd) = plant.measure();
    let fk = chain.fk(&q);
    let mut obs = ObstaclePoints::new();
    let dirs = [
        Vector3::new(1.0, 0.2, 0.1),
        Vector3::new(-0.3, 1.0, 0.2),
        Vector3::new(0.1, -0.4, 1.0),
        Vector3::new(-1.0, -1.0, -0.5),
    ];
    for link in 1..=6 {
        for (j, d) in dirs.iter().enumerate() {
            obs.push(
                link,
                fk.frame_origin(link) + d.normalize() * (0.042 + 0.002 * j as f64),
            )
            .unwrap();
        }
    }
    (
        q,
        qd,
        r.x[k0 + 1..k0 + 6].to_vec(),
        r.xd[k0 + 1..k0 + 6].to_vec(),
        obs,
    )
}

fn mpc_step(c: &mut Criterion) {
    let (q, qd, x, xd, obs) = scene();
    let inp = MpcInput {
        q,
        qd,
        qdd_prev: JointVector::zeros(),
        x_d: &x,
        xd_d: &xd,
        obstacles: &obs,
        d_i: 0.05,
        d_s: 0.04,
    };
    for solver in [SolverKind::ActiveSet, SolverKind::Clarabel] {
        let mut mpc = IkMpc::with(
            Chain::mycobot280(),
            thesis_weights(5),
            MotionLimits::default(),
            solver,
        )
        .unwrap();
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
