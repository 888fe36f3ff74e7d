//! The plant's substeps and PGS iterations against its cost and accuracy: for each
//! `SUBSTEPSxPGS` argument (default: the list below), the median wall time of one control step,
//! the tracking RMS and maximum of every joint on q₀ ± A(1 − cos ωt) at the Table 1.1 limits
//! (the reference of `tests/physics.rs`), and the worst relative error of a commanded 12.75
//! rad/s² measured back (the servo test of the same file).
//!
//!     cargo run --release --example phys_sweep -- 5x30 2x30 2x10
use std::time::Instant;
use twin::robot::{Chain, JointVector, N_JOINTS};
use twin::world::{PhysicsParams, Plant};

const GROUND: f64 = -0.05;

/// Median step time [µs], tracking RMS and max [rad] over three periods from two postures.
fn tracking(chain: &Chain, params: &PhysicsParams) -> (f64, f64, f64) {
    #[allow(clippy::approx_constant)] // a speed just under Table 1.1's 3.1416 rad/s
    let (v, a) = (3.14f64, 15.0f64);
    let w = a / v;
    let amp = v / w;
    let (mut se, mut n, mut mx) = (0.0, 0usize, 0.0f64);
    let mut times = vec![];
    for (q0, sign) in [
        (
            JointVector::from_row_slice(&[-0.6, -0.9, -0.5, -0.7, -1.0, -0.6]),
            1.0,
        ),
        (
            JointVector::from_row_slice(&[1.0, 0.5, 0.9, 0.8, 0.4, 1.2]),
            -1.0,
        ),
    ] {
        let mut plant = Plant::new(chain, &[], GROUND, params, &q0).unwrap();
        let steps = (3.0 * std::f64::consts::TAU / w / params.control_period).ceil() as usize;
        for i in 1..=steps {
            let t = i as f64 * params.control_period;
            let qr = q0 + JointVector::repeat(sign * amp * (1.0 - (w * t).cos()));
            let qdr = JointVector::repeat(sign * amp * w * (w * t).sin());
            plant.set_setpoint(&qr, &qdr);
            let t0 = Instant::now();
            plant.step();
            times.push(t0.elapsed().as_secs_f64() * 1e6);
            let e = plant.joint_state().0 - qr;
            se += e.norm_squared();
            n += N_JOINTS;
            mx = mx.max(e.amax());
        }
    }
    times.sort_by(|a, b| a.total_cmp(b));
    (times[times.len() / 2], (se / n as f64).sqrt(), mx)
}

/// Worst relative error of a constant 12.75 rad/s² planned from the measured state.
fn acceleration_error(chain: &Chain, params: &PhysicsParams) -> f64 {
    let q0 = JointVector::new(0.4, 0.0, 0.4, 0.0, -1.2, 0.0);
    let mut plant = Plant::new(chain, &[], GROUND, params, &q0).unwrap();
    let ts = params.control_period;
    let acc = JointVector::from_element(12.75);
    let (_, mut qd_prev) = plant.joint_state();
    let mut worst: f64 = 0.0;
    for _ in 0..24 {
        let (q, qd) = plant.joint_state();
        plant.set_setpoint(&(q + qd * ts + acc * (0.5 * ts * ts)), &(qd + acc * ts));
        plant.step();
        let (_, qd1) = plant.joint_state();
        worst = worst.max(((qd1 - qd_prev) / ts - acc).amax() / 12.75);
        qd_prev = qd1;
    }
    worst
}

fn main() {
    let chain = Chain::mycobot280();
    let mut cases: Vec<(usize, usize)> = std::env::args()
        .skip(1)
        .filter_map(|a| {
            let (s, p) = a.split_once('x')?;
            Some((s.parse().ok()?, p.parse().ok()?))
        })
        .collect();
    if cases.is_empty() {
        cases = vec![(5, 30), (3, 30), (2, 30), (2, 20), (2, 10), (1, 30)];
    }
    println!("| substeps | PGS | step median [µs] | tracking RMS [rad] | max [rad] | acceleration error |");
    println!("|---|---|---|---|---|---|");
    for (substeps, pgs) in cases {
        let params = PhysicsParams {
            substeps,
            pgs_iterations: pgs,
            ..PhysicsParams::default()
        };
        let (t, rms, mx) = tracking(&chain, &params);
        let acc = acceleration_error(&chain, &params);
        println!(
            "| {substeps} | {pgs} | {t:.1} | {rms:.2e} | {mx:.2e} | {:.2} % |",
            acc * 100.0
        );
    }
}
