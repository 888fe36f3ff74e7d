//! One full LiDAR scan (Table 3.1: 2232 rays, 0.5 m) against 16 obstacles and the ground, by
//! Parry ray casting (goal: median ≤ 0.5 ms on one core), beside the thesis' Algorithm 3.1
//! marching reference on the same scene (the baseline; the README reports the ratio).

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use twin::params::LidarParams;
use twin::perception::Scan;
use twin::world::lidar::march;
use twin::world::{Lidar, Scenario};

fn lidar(c: &mut Criterion) {
    let mut s = Scenario::builtin("cluttered").expect("built-in");
    s.random.as_mut().expect("random obstacles").count = 16;
    let world = s.instantiate(Some(1)).expect("16 obstacles fit");
    assert_eq!(world.obstacles.len(), 16);
    // The sensor where the task ends, among the obstacles and 0.2 m above the ground.
    let origin = s.target;
    let params = LidarParams::default();
    let mut l = Lidar::new(&params).expect("valid parameters");
    let mut scan = Scan::default();
    l.scan_into(&world.geometry, &origin, 0.0, &mut scan);
    eprintln!(
        "scene: 16 obstacles, {} of {} rays return",
        scan.n_returns(),
        scan.len()
    );
    let dirs = l.directions().to_vec();
    let mut g = c.benchmark_group("lidar scan 2232 rays 16 obstacles");
    g.bench_function("ray cast", |b| {
        b.iter(|| {
            l.scan_into(
                black_box(&world.geometry),
                black_box(&origin),
                0.0,
                &mut scan,
            )
        })
    });
    g.sample_size(10);
    g.bench_function("march (Algorithm 3.1)", |b| {
        b.iter(|| {
            march(
                &params,
                &dirs,
                black_box(&world.geometry),
                black_box(&origin),
                0.0,
            )
        })
    });
    g.finish();
}

criterion_group!(benches, lidar);
criterion_main!(benches);
