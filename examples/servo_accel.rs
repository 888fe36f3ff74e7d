//! Debugging aid: how the servos follow a constant commanded acceleration when every set-point
//! is planned from the measured state, as the loop does.
//! `cargo run --release --example servo_accel -- [SUBSTEPS] [STEPS] [KEY=VALUE…]` (physics.* keys
//! without the prefix, e.g. `gravity=0 substeps=10`).
use twin::robot::{Chain, JointVector};
use twin::sim::RunConfig;
use twin::world::Plant;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let substeps: usize = args.first().and_then(|s| s.parse().ok()).unwrap_or(10);
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(15);
    let mut cfg = RunConfig::default();
    cfg.physics.substeps = substeps;
    for kv in args.iter().skip(2) {
        cfg.set_pair(&format!("physics.{kv}"))
            .expect("a physics KEY=VALUE");
    }
    let params = cfg.physics.clone();
    let chain = Chain::mycobot280();
    let q0 = JointVector::new(0.4, 0.0, 0.4, 0.0, -1.2, 0.0);
    let mut plant = Plant::new(&chain, &[], -0.05, &params, &q0).unwrap();
    let ts = params.control_period;
    let a = JointVector::from_element(12.75);
    let (_, mut qd_prev) = plant.joint_state();
    for k in 0..n {
        let (q, qd) = plant.joint_state();
        let q_next = q + qd * ts + a * (0.5 * ts * ts);
        let qd_next = qd + a * ts;
        plant.set_setpoint(&q_next, &qd_next);
        plant.step();
        let (_, qd1) = plant.joint_state();
        let acc = (qd1 - qd_prev) / ts;
        qd_prev = qd1;
        println!(
            "step {k:2}: qd {:.3}  measured acc {:?} (commanded 12.75)",
            qd1[1],
            acc.as_slice()
                .iter()
                .map(|v| (v * 100.0).round() / 100.0)
                .collect::<Vec<_>>()
        );
    }
}
