//! One polytope (Algorithm 3.2), one full planner call (Algorithm 3.5), one clustering +
//! closest-points pass (Algorithm 3.6), from a 2232-ray scan of 16 spheres and the ground
//! (`twin::bench::fixtures::sphere_scene`, the scene of `twin bench`), and the polytope by
//! Algorithm 3.2 as printed (`twin::planner::printed`, the baseline).
//! Goals (one core): polytope ≤ 1 ms, planner call ≤ 3 ms median.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use std::hint::black_box;
use twin::params::{PerceptionParams, PlannerParams};
use twin::perception::{ObstacleFinder, ObstaclePoints};
use twin::planner::printed::polytope_as_printed;

fn bench(c: &mut Criterion) {
    let s = twin::bench::fixtures::sphere_scene().expect("the scene builds");
    let (chain, q, p, target, scan) = (&s.chain, s.q, s.p, s.target, &s.scan);
    let mut planner = s.planner.clone();
    eprintln!("scan: {} returns of {} rays", scan.n_returns(), scan.len());
    let pp = PlannerParams::default();
    let name = format!("polytope (Alg 3.2, {} vertices)", pp.n_vertices);
    c.bench_function(&name, |b| {
        b.iter(|| black_box(planner.polytope(black_box(scan), &p).unwrap()))
    });
    let ws = planner.workspace().clone();
    let mut g = c.benchmark_group("baseline");
    g.sample_size(10);
    g.bench_function("polytope as printed (hull after every step)", |b| {
        b.iter(|| {
            black_box(
                polytope_as_printed(scan, &p, &ws, pp.n_vertices, pp.d_step, s.range).unwrap(),
            )
        })
    });
    g.finish();
    c.bench_function("planner call (Alg 3.5)", |b| {
        b.iter(|| {
            let plan = planner.plan(black_box(scan), &q, &target, 0.0);
            planner.map.polytopes.clear();
            planner.map.times.clear();
            black_box(plan)
        })
    });
    let mut finder = ObstacleFinder::new(PerceptionParams::default()).unwrap();
    let fk = chain.fk(&q);
    let links: [(Vector3<f64>, Vector3<f64>); 6] =
        std::array::from_fn(|i| (fk.frame_origin(i), fk.frame_origin(i + 1)));
    let mut out = ObstaclePoints::default();
    finder.cluster(scan);
    c.bench_function("closest points of six segments (Alg 3.6 lines 4-13)", |b| {
        b.iter(|| {
            finder.closest_to_segments(black_box(&links), &mut out);
            black_box(&out);
        })
    });
    c.bench_function("clustering + closest points (Alg 3.6)", |b| {
        b.iter(|| {
            finder.cluster(black_box(scan));
            finder.closest_to_segments(&links, &mut out);
            black_box(&out);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
