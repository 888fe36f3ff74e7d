use twin::control::ikbench::*;
use twin::control::*;
use twin::robot::*;
fn main() {
    let chain = Chain::mycobot280();
    let (q0, r) = arc_reference(&chain);
    for m in [5usize, 10] {
        for w in [thesis_weights(m), tuned_weights(m)] {
            let mut mpc =
                IkMpc::with(chain.clone(), w, Default::default(), SolverKind::ActiveSet).unwrap();
            let mut plant = IdealPlant::at_rest(q0);
            let none = ObstaclePoints::new();
            let (mut b, mut s, mut t, mut rows) = (0.0, 0.0, 0.0, 0);
            for k in 0..1000 {
                let (q, qd) = plant.measure();
                let hi = (k + 1 + m).min(r.len());
                let out = mpc
                    .step(&MpcInput {
                        q,
                        qd,
                        qdd_prev: JointVector::zeros(),
                        x_d: &r.x[k + 1..hi],
                        xd_d: &r.xd[k + 1..hi],
                        obstacles: &none,
                        d_i: 0.05,
                        d_s: 0.04,
                    })
                    .unwrap();
                b += out.diag.build_us;
                s += out.diag.solve_us;
                t += out.diag.step_us;
                rows += out.diag.rows;
                plant.apply(&out, 0.01);
            }
            println!(
                "M={m} build {:.1} solve {:.1} step {:.1} rows {:.1}",
                b / 1000.0,
                s / 1000.0,
                t / 1000.0,
                rows as f64 / 1000.0
            );
        }
    }
}
