use twin::robot::{Chain, JointVector};
use twin::world::{PhysicsParams, Plant};
fn main() {
    let chain = Chain::mycobot280();
    let args: Vec<String> = std::env::args().collect();
    let mut p = PhysicsParams::default();
    p.solver_iterations = args[1].parse().unwrap();
    p.motor_stiffness = args[2].parse().unwrap();
    p.motor_damping = args[3].parse().unwrap();
    p.joint_dynamics = args[4].parse().unwrap();
    p.substeps = args[5].parse().unwrap();
    let q0 = JointVector::from_column_slice(&[-0.6, -0.9, -0.5, -0.7, -1.0, -0.6]);
    let mut plant = Plant::new(&chain, &[], -0.05, &p, &q0).unwrap();
    let mut m: f64 = 0.0;
    for i in 0..200 {
        plant.step();
        if i > 50 {
            m = m.max(plant.joint_state().1.amax());
        }
    }
    let (q, qd) = plant.joint_state();
    println!(
        "{:?}: qerr {:.2e} qd {:.2e} max qd after 0.5s {:.2e}",
        &args[1..],
        (q - q0).amax(),
        qd.amax(),
        m
    );
}
