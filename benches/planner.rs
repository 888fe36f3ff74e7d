//! One polytope (Algorithm 3.2), one full planner call (Algorithm 3.5), one clustering +
//! closest-points pass (Algorithm 3.6), from a 2232-ray scan of 16 spheres and the ground.
//! Goals (one core): polytope ≤ 2 ms, planner call ≤ 5 ms median.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use std::hint::black_box;
use twin::params::{LidarParams, MotionLimits, PerceptionParams, PlannerParams};
use twin::perception::{ObstacleFinder, ObstaclePoints};
use twin::planner::Planner;
use twin::robot::{Chain, JointVector, Workspace};

#[path = "shared/spheres.rs"]
mod spheres;
use spheres::scan_spheres;

fn bench(c: &mut Criterion) {
    let chain = Chain::mycobot280();
    let lidar = LidarParams::default();
    let q = JointVector::from_row_slice(&[0.3927, 0.0, 0.3927, 0.0, -2.4435, 0.0]);
    let p = chain.fk(&q).ee_position();
    let target = Vector3::new(-0.1522, -0.2238, 0.2);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut spheres = Vec::new();
    while spheres.len() < 16 {
        let c = p + Vector3::new(
            rng.random_range(-0.35..0.35),
            rng.random_range(-0.35..0.35),
            rng.random_range(-0.35..0.2),
        );
        let r = rng.random_range(0.02..0.06);
        if (c - p).norm() > r + 0.08 && (c - target).norm() > r + 0.03 {
            spheres.push((c, r));
        }
    }
    let scan = scan_spheres(&p, &spheres, &lidar);
    let mut planner = Planner::new(
        chain.clone(),
        Workspace::mycobot280(),
        PlannerParams::default(),
        lidar.clone(),
        MotionLimits::default(),
    )
    .unwrap();
    eprintln!("scan: {} returns of {} rays", scan.n_returns(), scan.len());
    let name = format!(
        "polytope (Alg 3.2, {} vertices)",
        PlannerParams::default().n_vertices
    );
    c.bench_function(&name, |b| {
        b.iter(|| black_box(planner.polytope(black_box(&scan), &p).unwrap()))
    });
    c.bench_function("planner call (Alg 3.5)", |b| {
        b.iter(|| {
            let plan = planner.plan(black_box(&scan), &q, &target, 0.0);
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
    c.bench_function("clustering + closest points (Alg 3.6)", |b| {
        b.iter(|| {
            finder.cluster(black_box(&scan));
            finder.closest_to_segments(&links, &mut out);
            black_box(&out);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
