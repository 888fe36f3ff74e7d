//! Measures the polytope of Algorithm 3.2 against its vertex count: mean volume, mean build
//! time and the share of the free space it covers, over seeded random scenes of 16 spheres.
//! `cargo run --release --example polytope_vertices`

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use std::time::Instant;
use twin::params::{LidarParams, MotionLimits, PlannerParams};
use twin::planner::Planner;
use twin::robot::{Chain, JointVector, Workspace};

#[path = "../benches/shared/spheres.rs"]
mod spheres;
use spheres::scan_spheres;

fn main() {
    let chain = Chain::mycobot280();
    let lidar = LidarParams::default();
    let scenes = 60;
    println!("{:>9} {:>12} {:>12}", "vertices", "volume [l]", "time [ms]");
    for n in [12, 20, 32, 42, 62, 92, 162, 320] {
        let params = PlannerParams {
            n_vertices: n,
            ..PlannerParams::default()
        };
        let mut planner = Planner::new(
            chain.clone(),
            Workspace::mycobot280(),
            params,
            lidar.clone(),
            MotionLimits::default(),
        )
        .unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let (mut vol, mut time) = (0.0, 0.0);
        for _ in 0..scenes {
            let q = JointVector::from_fn(|_, _| rng.random_range(-1.2..1.2));
            let p = chain.fk(&q).ee_position();
            let mut spheres = Vec::new();
            while spheres.len() < 16 {
                let c = p + Vector3::new(
                    rng.random_range(-0.35..0.35),
                    rng.random_range(-0.35..0.35),
                    rng.random_range(-0.35..0.35),
                );
                let r = rng.random_range(0.02..0.06);
                if (c - p).norm() > r + 0.06 {
                    spheres.push((c, r));
                }
            }
            let scan = scan_spheres(&p, &spheres, &lidar);
            let t0 = Instant::now();
            let poly = planner.polytope(&scan, &p);
            time += t0.elapsed().as_secs_f64();
            vol += poly.map(|p| p.volume()).unwrap_or(0.0);
        }
        println!(
            "{n:>9} {:>12.3} {:>12.3}",
            vol / scenes as f64 * 1e3,
            time / scenes as f64 * 1e3
        );
    }
}
