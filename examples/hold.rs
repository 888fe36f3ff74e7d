//! Debugging aid: a held configuration under gravity, its error and velocity every 25 steps and
//! the plant step's wall time (`cargo run --release --example hold -- [KEY=VALUE…]`, physics.*
//! keys without the prefix, e.g. `pgs_iterations=8`).
use twin::robot::{Chain, JointVector};
use twin::sim::RunConfig;
use twin::world::Plant;
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut cfg = RunConfig::default();
    for kv in &args {
        cfg.set_pair(&format!("physics.{kv}")).unwrap();
    }
    let chain = Chain::mycobot280();
    let q = JointVector::new(0.4, 0.6, -0.8, 0.3, -1.2, 0.5);
    let mut plant = Plant::new(&chain, &[], -0.05, &cfg.physics, &q).unwrap();
    let t0 = std::time::Instant::now();
    for k in 0..300 {
        plant.step();
        if k % 25 == 0 {
            let (qm, qd) = plant.joint_state();
            println!(
                "{k}: qerr {:.2e} qd {:?}",
                (qm - q).amax(),
                qd.as_slice()
                    .iter()
                    .map(|v| format!("{v:.1e}"))
                    .collect::<Vec<_>>()
            );
        }
    }
    println!(
        "{:.1} us per step",
        t0.elapsed().as_secs_f64() / 300.0 * 1e6
    );
}
