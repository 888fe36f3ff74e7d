//! One full LiDAR scan (Table 3.1: 2232 rays, 0.5 m) against 16 obstacles and the ground, by
//! Parry ray casting (goal: median ≤ 0.5 ms on one core), beside the thesis' Algorithm 3.1
//! marching reference on the same scene (the baseline; the README reports the ratio). The scene
//! is `twin::bench::fixtures::lidar_scene`, which `twin bench` measures too; and the wrist LiDAR
//! on the arm at the `cluttered` q(0), with and without self-occlusion
//! (`twin::bench::fixtures::arm_lidar_scene`).

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use twin::perception::Scan;
use twin::world::lidar::march;
use twin::world::{Lidar, MountedLidar};

fn lidar(c: &mut Criterion) {
    let s = twin::bench::fixtures::lidar_scene().expect("16 obstacles fit");
    assert_eq!(s.world.obstacles.len(), 16);
    let (world, origin, params) = (&s.world, s.origin, &s.params);
    let mut l = Lidar::new(params).expect("valid parameters");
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
                params,
                &dirs,
                black_box(&world.geometry),
                black_box(&origin),
                0.0,
            )
        })
    });
    g.finish();

    let s = twin::bench::fixtures::arm_lidar_scene().expect("16 obstacles fit");
    let mut with = MountedLidar::new(&s.params, &s.chain, "lidar").expect("mounts");
    let blind = twin::params::LidarParams {
        self_occlusion: false,
        ..s.params.clone()
    };
    let mut without = MountedLidar::new(&blind, &s.chain, "lidar").expect("mounts");
    let mut g = c.benchmark_group("lidar scan on the arm at cluttered q(0)");
    g.bench_function("self-occluded", |b| {
        b.iter(|| with.scan_into(black_box(&s.world.geometry), &s.bodies, 0.0, &mut scan))
    });
    g.bench_function("without the arm", |b| {
        b.iter(|| without.scan_into(black_box(&s.world.geometry), &s.bodies, 0.0, &mut scan))
    });
    g.finish();
}

criterion_group!(benches, lidar);
criterion_main!(benches);
