use twin::robot::{Chain, JointVector};
use twin::world::{PhysicsParams, Plant, Scenario};
fn main() {
    for n in Scenario::builtin_names() {
        let s = Scenario::builtin(n).unwrap();
        let t0 = std::time::Instant::now();
        let w = s.instantiate(None);
        match w {
            Ok(w) => println!(
                "{n}: ok {} obstacles, p_init {:?} ({:.2} ms)",
                w.obstacles.len(),
                s.p_init.as_slice(),
                t0.elapsed().as_secs_f64() * 1e3
            ),
            Err(e) => println!("{n}: {e}"),
        }
    }
    let chain = Chain::mycobot280();
    let args: Vec<String> = std::env::args().collect();
    let mut p = PhysicsParams::default();
    if args.len() > 1 {
        p.setpoint_phase = args[1].parse().unwrap();
    }
    if args.len() > 2 {
        p.substeps = args[2].parse().unwrap();
    }
    if args.len() > 3 {
        p.solver_iterations = args[3].parse().unwrap();
    }
    if args.len() > 4 {
        p.motor_stiffness = args[4].parse().unwrap();
    }
    if args.len() > 5 {
        p.motor_damping = args[5].parse().unwrap();
    }
    if args.len() > 6 {
        p.joint_dynamics = args[6].parse().unwrap();
    }
    let q0 = JointVector::from_column_slice(&[-0.6, -0.9, -0.5, -0.7, -1.0, -0.6]);
    let mut plant = Plant::new(&chain, &[], -0.05, &p, &q0).unwrap();
    // hold
    let fk = chain.fk(&q0);
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        plant.step();
    }
    let (q, _) = plant.joint_state();
    let lp = plant.link_poses();
    let fk2 = chain.fk(&q);
    for k in 0..7 {
        worst = worst.max((lp[k].translation.vector - fk2.bodies[k].translation.vector).norm());
    }
    println!("hold err per joint {:?}", (q - q0).as_slice());
    println!(
        "hold: q err {:.3e}, link-vs-fk(q) {:.3e}, link-vs-fk(q0) {:.3e}",
        (q - q0).amax(),
        worst,
        (0..7)
            .map(|k| (lp[k].translation.vector - fk.bodies[k].translation.vector).norm())
            .fold(0.0, f64::max)
    );
    // tracking: sines
    plant.teleport(&q0);
    let ts = 0.01;
    let amp = [1.3139; 6];
    let w = [4.7746; 6];
    let r = |t: f64| -> (JointVector, JointVector) {
        let q = JointVector::from_fn(|k, _| {
            q0[k] + amp[k] * (1.0 - (w[k] * t).cos()) * 0.5 * 2.0 / 2.0
        });
        let qd = JointVector::from_fn(|k, _| amp[k] * 0.5 * w[k] * (w[k] * t).sin());
        (q, qd)
    };
    // max vel amp*w/2 ; acc amp*w^2/2
    let mut vmax: f64 = 0.0;
    let mut amax: f64 = 0.0;
    for k in 0..6 {
        vmax = vmax.max(amp[k] * w[k] * 0.5);
        amax = amax.max(amp[k] * w[k] * w[k] * 0.5);
    }
    let mut se = 0.0;
    let mut mx: f64 = 0.0;
    let mut n = 0;
    let t0 = std::time::Instant::now();
    for i in 0..500 {
        let t1 = (i + 1) as f64 * ts;
        let (qr, qdr) = r(t1);
        plant.set_setpoint(&qr, &qdr);
        plant.step();
        let (q, _) = plant.joint_state();
        let e = q - qr;
        for k in 0..6 {
            se += e[k] * e[k];
            mx = mx.max(e[k].abs());
            n += 1;
        }
    }
    let el = t0.elapsed().as_secs_f64() / 500.0;
    println!(
        "track vmax {vmax:.2} amax {amax:.2}: rms {:.3e} max {:.3e}; {:.1} us/step",
        (se / n as f64).sqrt(),
        mx,
        el * 1e6
    );
}
