//! Debugging aid: how the servos follow a constant commanded acceleration when every set-point
//! is planned from the measured state, as the loop does (`cargo run --release --example servo_accel`).
use twin::robot::{Chain, JointVector};
use twin::world::{PhysicsParams, Plant};

fn main() {
    let chain = Chain::mycobot280();
    let q0 = JointVector::new(0.4, 0.0, 0.4, 0.0, -1.2, 0.0);
    for phase in [0.5, 1.0] {
        let params = PhysicsParams {
            setpoint_phase: phase,
            ..PhysicsParams::default()
        };
        let mut plant = Plant::new(&chain, &[], -0.05, &params, &q0).unwrap();
        let ts = params.control_period;
        let a = JointVector::from_element(13.5);
        let (_, mut qd_prev) = plant.joint_state();
        let mut worst: f64 = 0.0;
        let mut sum = JointVector::zeros();
        let n = 15;
        for _ in 0..n {
            let (q, qd) = plant.joint_state();
            let q_next = q + qd * ts + a * (0.5 * ts * ts);
            let qd_next = qd + a * ts;
            plant.set_setpoint(&q_next, &qd_next);
            plant.step();
            let (_, qd1) = plant.joint_state();
            let acc = (qd1 - qd_prev) / ts;
            worst = worst.max(acc.amax());
            sum += acc;
            qd_prev = qd1;
        }
        println!(
            "phase {phase}: mean measured acc {:?}, worst {worst:.2} (commanded 13.5)",
            (sum / n as f64)
                .as_slice()
                .iter()
                .map(|v| (v * 100.0).round() / 100.0)
                .collect::<Vec<_>>()
        );
    }
}
