use std::time::Instant;
use twin::params::{LidarParams, MotionLimits, PlannerParams};
use twin::planner::Planner;
use twin::robot::{Chain, JointVector, Workspace};
use twin::world::Scenario;
fn main() {
    let chain = Chain::mycobot280();
    let sc = Scenario::resolve("cluttered").unwrap();
    let world = sc.instantiate(Some(1)).unwrap();
    let mut lidar = twin::world::Lidar::new(&LidarParams::default()).unwrap();
    let q = JointVector::from_row_slice(&[0.3927, 0.0, 0.3927, 0.0, -2.4435, 0.0]);
    let p = chain.fk(&q).ee_position();
    let scan = lidar.scan(&world.geometry, &p, 0.0);
    let mut pl = Planner::new(
        chain,
        Workspace::mycobot280(),
        PlannerParams::default(),
        LidarParams::default(),
        MotionLimits::default(),
    )
    .unwrap();
    let t0 = Instant::now();
    let n = 200;
    for _ in 0..n {
        std::hint::black_box(pl.polytope(&scan, &p).unwrap());
    }
    println!(
        "returns {} polytope {:.3} ms",
        scan.n_returns(),
        t0.elapsed().as_secs_f64() / n as f64 * 1e3
    );
}
