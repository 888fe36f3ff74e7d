//! The IK-MPC of §3.4: prediction and cost against direct evaluation, constraint rows against
//! finite differences and simulation, the viability bound, solver agreement on real instances,
//! Table 4.2 on the ideal plant, limits, fallback and input errors.

mod common;

use nalgebra::{Vector3, Vector6};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use twin::control::constraints::{
    closest_point_on_segment, link_point, viability_g, viability_pieces, VelocityDamper,
    SELF_COLLISION_PAIRS,
};
use twin::control::ikbench::{self, count_violations, thesis_row, track, tuned_weights};
use twin::control::mpc::{braking_input, double_integrator, lambda_u, phi_u, pose_error};
use twin::control::qp::{ActiveSet, Clarabel, MpcQp, QpSolver, QpStatus};
use twin::control::{IkMpc, MpcInput, ObstaclePoints, SolverKind};
use twin::params::{LinkModel, MotionLimits, MpcParams};
use twin::robot::{Chain, JointVector};

fn jv(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> JointVector {
    JointVector::from_fn(|_, _| rng.random_range(lo..hi))
}

/// Simulated q_s, q̇_s (s = 1…M) of U from (q0, v0).
fn simulate(
    q0: &JointVector,
    v0: &JointVector,
    u: &[f64],
    ts: f64,
) -> Vec<(JointVector, JointVector)> {
    let mut out = Vec::new();
    let (mut q, mut v) = (*q0, *v0);
    for j in 0..u.len() / 6 {
        let uj = JointVector::from_column_slice(&u[6 * j..6 * j + 6]);
        let (a, b) = double_integrator(&q, &v, &uj, ts);
        q = a;
        v = b;
        out.push((q, v));
    }
    out
}

#[test]
fn prediction_matrices_match_simulation() {
    let mut rng = common::rng(1);
    let ts = 0.01;
    for m in [1, 5, 10] {
        let q0 = jv(&mut rng, -1.0, 1.0);
        let v0 = jv(&mut rng, -2.0, 2.0);
        let u: Vec<f64> = (0..6 * m).map(|_| rng.random_range(-15.0..15.0)).collect();
        let sim = simulate(&q0, &v0, &u, ts);
        for s in 1..=m {
            for k in 0..6 {
                let mut q = q0[k] + s as f64 * ts * v0[k];
                let mut v = v0[k];
                for j in 0..m {
                    q += lambda_u(s, j, ts) * u[6 * j + k];
                    v += phi_u(s, j, ts) * u[6 * j + k];
                }
                assert!((q - sim[s - 1].0[k]).abs() < 1e-13);
                assert!((v - sim[s - 1].1[k]).abs() < 1e-13);
            }
        }
    }
}

/// A moving state away from the limits, a reference near the current pose, no obstacles.
fn random_scene(
    rng: &mut ChaCha8Rng,
    chain: &Chain,
    m: usize,
) -> (
    JointVector,
    JointVector,
    Vec<Vector6<f64>>,
    Vec<Vector6<f64>>,
) {
    let q = common::random_q(chain, rng) * 0.8;
    let qd = jv(rng, -1.0, 1.0);
    let pose = chain.fk(&q).ee_pose();
    let x: Vec<Vector6<f64>> = (0..m)
        .map(|_| {
            pose + Vector6::from_fn(|r, _| {
                if r < 3 {
                    rng.random_range(-0.01..0.01)
                } else {
                    rng.random_range(-0.05..0.05)
                }
            })
        })
        .collect();
    let xd: Vec<Vector6<f64>> = (0..m)
        .map(|_| Vector6::from_fn(|_, _| rng.random_range(-0.1..0.1)))
        .collect();
    (q, qd, x, xd)
}

/// The thesis' cost (eq. 3.22 residual sign, J1–J4 with the first jerk difference against q̈(k−1))
/// evaluated directly at U, with J_A and x_e at the linearisation point.
fn direct_cost(
    chain: &Chain,
    p: &MpcParams,
    lin: &[JointVector],
    inp: &MpcInput,
    u: &[f64],
) -> f64 {
    let m = p.horizon;
    let sim = simulate(&inp.q, &inp.qd, u, p.ts);
    let mut l = 0.0;
    for s in 1..=m {
        let fk = chain.fk(&lin[s]);
        let ja = fk
            .analytical_jacobian()
            .expect("away from the ZYZ singularity");
        let e = pose_error(&inp.x_d[s - 1], &fk.ee_pose());
        let v = sim[s - 1].1;
        let r = inp.xd_d[s - 1] + Vector6::from_column_slice(&p.k).component_mul(&e) - ja * v;
        for k in 0..6 {
            l += p.w[k] * r[k] * r[k] + p.s[k] * v[k] * v[k];
        }
    }
    for j in 0..m {
        for k in 0..6 {
            let uj = u[6 * j + k];
            let prev = if j == 0 {
                inp.qdd_prev[k]
            } else {
                u[6 * (j - 1) + k]
            };
            l += p.r[k] * uj * uj + p.r_jerk[k] * (uj - prev) * (uj - prev);
        }
    }
    l
}

#[test]
fn condensed_cost_equals_direct_evaluation() {
    let chain = Chain::mycobot280();
    let mut rng = common::rng(2);
    let none = ObstaclePoints::new();
    for trial in 0..30 {
        let m = [1, 5, 10][trial % 3];
        for params in [
            MpcParams {
                horizon: m,
                ..Default::default()
            },
            tuned_weights(m),
        ] {
            let (q, qd, x, xd) = random_scene(&mut rng, &chain, m);
            let qdd_prev = jv(&mut rng, -5.0, 5.0);
            let inp = MpcInput {
                q,
                qd,
                qdd_prev,
                x_d: &x,
                xd_d: &xd,
                obstacles: &none,
                d_i: 0.05,
                d_s: 0.04,
            };
            let mut mpc = IkMpc::new(chain.clone(), params.clone()).unwrap();
            mpc.build(&inp).unwrap();
            let qp = mpc.qp();
            let lin = mpc.linearization().to_vec();
            let u1: Vec<f64> = (0..6 * m).map(|_| rng.random_range(-15.0..15.0)).collect();
            let u2: Vec<f64> = (0..6 * m).map(|_| rng.random_range(-15.0..15.0)).collect();
            let dq = qp.objective(&u1) - qp.objective(&u2);
            let dl = qp.scale
                * (direct_cost(&chain, &params, &lin, &inp, &u1)
                    - direct_cost(&chain, &params, &lin, &inp, &u2));
            assert!(
                (dq - dl).abs() <= 1e-9 * dl.abs().max(1e-300),
                "condensed {dq} vs direct {dl}"
            );
            // The stage form is the same cost.
            let stage = |u: &[f64]| {
                let sim = simulate(&qp.q0, &qp.v0, u, qp.ts);
                let mut f = 0.0;
                for ((_, v), (p, g)) in sim.iter().zip(qp.stage_p.iter().zip(&qp.stage_g)) {
                    f += 0.5 * v.dot(&(p * v)) + g.dot(v);
                }
                for j in 0..m {
                    for k in 0..6 {
                        let prev = if j == 0 {
                            qp.u_prev[k]
                        } else {
                            u[6 * (j - 1) + k]
                        };
                        f += 0.5 * qp.r_u[k] * u[6 * j + k].powi(2)
                            + 0.5 * qp.r_du[k] * (u[6 * j + k] - prev).powi(2);
                    }
                }
                f
            };
            let ds = stage(&u1) - stage(&u2);
            assert!(
                (dq - ds).abs() <= 1e-9 * ds.abs().max(1e-300),
                "condensed {dq} vs stage {ds}"
            );
        }
    }
}

/// Obstacle points 3–5 cm from link points, biased toward where the links are heading.
fn approaching_obstacles(
    rng: &mut ChaCha8Rng,
    chain: &Chain,
    q: &JointVector,
    qd: &JointVector,
) -> ObstaclePoints {
    let fk = chain.fk(q);
    let mut obs = ObstaclePoints::new();
    for link in 2..=6 {
        if rng.random_bool(0.35) {
            continue;
        }
        let vel = fk.frame_jacobian(link) * qd;
        for _ in 0..rng.random_range(1..=4) {
            let rnd = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            let dir = (vel.normalize() * 1.5 + rnd).normalize();
            let d = rng.random_range(0.041..0.05);
            let o = fk.frame_origin(link) + dir * d;
            // Keep points the current motion respects (as in a running loop), often just so.
            let n = (fk.frame_origin(link) - o).normalize();
            let approach = -n.dot(&vel);
            if approach <= 0.9 * 0.5 * (d - 0.04) / (0.05 - 0.04) {
                obs.push(link, o).unwrap();
            }
        }
    }
    obs
}

#[test]
fn stage_rows_equal_condensed_rows() {
    let chain = Chain::mycobot280();
    let mut rng = common::rng(4);
    let mut checked = 0;
    for _ in 0..50 {
        let m = 5;
        let (q, qd, x, xd) = random_scene(&mut rng, &chain, m);
        let obs = approaching_obstacles(&mut rng, &chain, &q, &qd);
        let inp = MpcInput {
            q,
            qd,
            qdd_prev: JointVector::zeros(),
            x_d: &x,
            xd_d: &xd,
            obstacles: &obs,
            d_i: 0.05,
            d_s: 0.04,
        };
        let mut mpc = IkMpc::new(chain.clone(), MpcParams::default()).unwrap();
        mpc.build(&inp).unwrap();
        let qp = mpc.qp();
        let u: Vec<f64> = (0..6 * m).map(|_| rng.random_range(-15.0..15.0)).collect();
        let sim = simulate(&qp.q0, &qp.v0, &u, qp.ts);
        for (i, sr) in qp.stage_rows.iter().enumerate() {
            let (qs, vs) = sim[sr.step - 1];
            let stage = sr.alpha.dot(&qs) + sr.beta.dot(&vs) - sr.rhs;
            let cond: f64 = qp.row(i).iter().zip(&u).map(|(a, b)| a * b).sum::<f64>() - qp.b[i];
            assert!(
                (stage - cond).abs() < 1e-10 * (1.0 + sr.rhs.abs()),
                "row {i}: {stage} vs {cond}"
            );
            checked += 1;
        }
    }
    assert!(checked > 500, "only {checked} rows checked");
}

#[test]
fn velocity_dampers_match_finite_differences() {
    let chain = Chain::mycobot280();
    let mut rng = common::rng(5);
    let h = 1e-6;
    let mut n = 0;
    for _ in 0..200 {
        let q = common::random_q(&chain, &mut rng) * 0.9;
        let qd = jv(&mut rng, -1.0, 1.0);
        let fk = chain.fk(&q);
        let fkp = chain.fk(&(q + qd * h));
        let fkm = chain.fk(&(q - qd * h));
        for link in 2..=6 {
            let o = fk.frame_origin(link) + Vector3::from_fn(|_, _| rng.random_range(-0.03..0.03));
            for segments in [false, true] {
                let (p, jac) = link_point(&fk, link, &o, segments);
                let Some(vd) = VelocityDamper::new(&p, &o, &jac, 0.5, 0.1, 0.04) else {
                    continue;
                };
                let dist = |f: &twin::robot::Fk| {
                    if segments {
                        (closest_point_on_segment(
                            &f.frame_origin(link - 1),
                            &f.frame_origin(link),
                            &o,
                        ) - o)
                            .norm()
                    } else {
                        (f.frame_origin(link) - o).norm()
                    }
                };
                let fd = (dist(&fkp) - dist(&fkm)) / (2.0 * h);
                assert!(
                    (fd + vd.beta.dot(&qd)).abs() < 1e-6,
                    "link {link} segments {segments}: ḋ {fd} vs {}",
                    -vd.beta.dot(&qd)
                );
                assert!((vd.distance - dist(&fk)).abs() < 1e-12);
                n += 1;
            }
        }
        for &(a, b) in &SELF_COLLISION_PAIRS {
            let jac = fk.frame_jacobian(a) - fk.frame_jacobian(b);
            if let Some(vd) = VelocityDamper::new(
                &fk.frame_origin(a),
                &fk.frame_origin(b),
                &jac,
                0.5,
                10.0,
                0.04,
            ) {
                let d = |f: &twin::robot::Fk| (f.frame_origin(a) - f.frame_origin(b)).norm();
                let fd = (d(&fkp) - d(&fkm)) / (2.0 * h);
                assert!((fd + vd.beta.dot(&qd)).abs() < 1e-6);
                n += 1;
            }
        }
    }
    assert!(n > 1500);
}

#[test]
fn viability_polygon_is_conservative_and_invariant_under_braking() {
    let lim = MotionLimits::default();
    let (vmax, a, ts) = (lim.qd_max[0], lim.qdd_max[0], MpcParams::default().ts);
    for pieces in [1, 2, 3, 6] {
        let mut pc = Vec::new();
        viability_pieces(vmax, a, pieces, &mut pc);
        assert_eq!(pc.len(), pieces);
        assert!(viability_g(&pc, 0.0).abs() < 1e-15);
        for i in 0..=1000 {
            let v = vmax * i as f64 / 1000.0;
            // Inside the true viable set: g(v) ≥ v²/2a.
            assert!(viability_g(&pc, v) >= v * v / (2.0 * a) - 1e-12);
            // Invariance: one step of full braking from the boundary q = B − g(v) stays inside.
            let qmax = 1.0;
            let q = qmax - viability_g(&pc, v);
            let u = braking_input(&JointVector::repeat(v), &JointVector::repeat(a), ts)[0];
            let q1 = q + ts * v + 0.5 * ts * ts * u;
            let v1 = v + ts * u;
            assert!(
                q1 + viability_g(&pc, v1) <= qmax + 1e-12,
                "pieces {pieces} v {v}"
            );
        }
    }
}

/// (horizon, q, q̇, q̈(k−1), x_d, ẋ_d, obstacle points) of one agreement instance.
type Instance = (
    usize,
    JointVector,
    JointVector,
    JointVector,
    Vec<Vector6<f64>>,
    Vec<Vector6<f64>>,
    ObstaclePoints,
);

/// A real instance with obstacle points and a joint driven toward its limit.
fn limit_instance(rng: &mut ChaCha8Rng, chain: &Chain) -> Instance {
    let m = [1, 5, 5, 5, 10][rng.random_range(0..5)];
    let (mut q, mut qd, x, xd) = random_scene(rng, chain, m);
    let j = rng.random_range(0..6);
    let (lo, hi) = chain.position_limits();
    // Viable (the joint can still stop: gap ≥ g(speed)), often just so.
    let speed = rng.random_range(0.3..3.0);
    let mut pieces = Vec::new();
    viability_pieces(
        MotionLimits::default().qd_max[0],
        MotionLimits::default().qdd_max[0],
        MpcParams::default().viability_pieces,
        &mut pieces,
    );
    let gap = viability_g(&pieces, speed) + 1e-3 + rng.random_range(0.0..0.05f64).powi(2) * 20.0;
    if rng.random_bool(0.5) {
        q[j] = hi[j] - gap;
        qd[j] = speed;
    } else {
        q[j] = lo[j] + gap;
        qd[j] = -speed;
    }
    if rng.random_bool(0.3) {
        qd[rng.random_range(0..6)] = rng.random_range(-3.1..3.1);
    }
    let obs = approaching_obstacles(rng, chain, &q, &qd);
    (m, q, qd, jv(rng, -5.0, 5.0), x, xd, obs)
}

#[test]
fn solvers_agree_on_1000_real_instances_with_active_obstacle_and_limit_rows() {
    let chain = Chain::mycobot280();
    let mut rng = common::rng(6);
    let (mut qualifying, mut generated, mut solved_both, mut infeasible_both, mut disagree_status) =
        (0, 0, 0, 0, 0);
    let (mut with_state_limit, mut with_accel_bound, mut polished, mut worst_raw) =
        (0, 0, 0, 0.0f64);
    let (mut worst_rel, mut worst_viol_as, mut worst_viol_cl) =
        (0.0f64, f64::NEG_INFINITY, f64::NEG_INFINITY);
    let mut mpcs: Vec<IkMpc> = [1, 5, 10]
        .iter()
        .map(|&m| {
            IkMpc::new(
                chain.clone(),
                MpcParams {
                    horizon: m,
                    ..Default::default()
                },
            )
            .unwrap()
        })
        .collect();
    while qualifying < 1000 && generated < 20000 {
        generated += 1;
        let (m, q, qd, qdd_prev, x, xd, obs) = limit_instance(&mut rng, &chain);
        let inp = MpcInput {
            q,
            qd,
            qdd_prev,
            x_d: &x,
            xd_d: &xd,
            obstacles: &obs,
            d_i: 0.05,
            d_s: 0.04,
        };
        let mpc = &mut mpcs[[1, 5, 10].iter().position(|&v| v == m).unwrap()];
        mpc.reset();
        mpc.build(&inp).unwrap();
        let qp: &MpcQp = mpc.qp();
        let mut ua = vec![0.0; qp.n];
        let mut uc = vec![0.0; qp.n];
        let sa = ActiveSet::new().solve(qp, &mut ua);
        let mut cl = Clarabel::new();
        let sc = cl.solve(qp, &mut uc);
        polished += cl.polished as usize;
        // The interior point alone, for the record (not asserted).
        let mut raw = Clarabel::new();
        raw.polish = false;
        let mut ur = vec![0.0; qp.n];
        if raw.solve(qp, &mut ur).status == QpStatus::Solved {
            let norm = ua.iter().fold(1.0f64, |a, v| a.max(v.abs()));
            worst_raw = worst_raw.max(
                ua.iter()
                    .zip(&ur)
                    .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()))
                    / norm,
            );
        }
        match (sa.status, sc.status) {
            (QpStatus::Solved, QpStatus::Solved) => {}
            (QpStatus::Infeasible, QpStatus::Infeasible) => {
                infeasible_both += 1;
                continue;
            }
            (a, c) => {
                eprintln!("status: active-set {a:?}, clarabel {c:?}");
                disagree_status += 1;
                continue;
            }
        }
        solved_both += 1;
        let norm = ua.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        let diff = ua
            .iter()
            .zip(&uc)
            .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()));
        worst_rel = worst_rel.max(diff / norm);
        worst_viol_as = worst_viol_as.max(qp.max_violation(&ua));
        worst_viol_cl = worst_viol_cl.max(qp.max_violation(&uc));
        // Which rows are active at the solution.
        let active = |i: usize| {
            let ax: f64 = qp.row(i).iter().zip(&ua).map(|(a, b)| a * b).sum();
            qp.b[i] - ax < 1e-9 * (1.0 + qp.b[i].abs())
        };
        let damper = (0..qp.rows()).any(|i| qp.tags[i].is_damper() && active(i));
        let state_limit = (0..qp.rows()).any(|i| qp.tags[i].is_limit() && active(i));
        let accel = ua
            .iter()
            .zip(&qp.ub)
            .any(|(u, b)| (u.abs() - b).abs() < 1e-9);
        if damper && (state_limit || accel) {
            qualifying += 1;
            with_state_limit += state_limit as usize;
            with_accel_bound += accel as usize;
        }
    }
    eprintln!(
        "generated {generated}, both solved {solved_both}, both infeasible {infeasible_both}, status disagreement {disagree_status}, \
         qualifying {qualifying} (state-limit rows active {with_state_limit}, acceleration bounds active {with_accel_bound}); \
         worst relative difference {worst_rel:.2e}, worst violation active-set {worst_viol_as:.2e}, clarabel {worst_viol_cl:.2e}; \
         clarabel solutions polished {polished}, unpolished interior point worst relative difference {worst_raw:.2e}"
    );
    assert!(
        qualifying >= 1000,
        "only {qualifying} instances with active obstacle and limit rows"
    );
    assert!(with_state_limit >= 200 && with_accel_bound >= 200);
    assert!(
        worst_rel <= 1e-6,
        "solutions differ by {worst_rel:.3e} (relative)"
    );
    assert!(worst_viol_as <= 1e-7 && worst_viol_cl <= 1e-7);
    assert!(
        disagree_status * 100 <= solved_both,
        "{disagree_status} status disagreements"
    );
}

#[test]
fn table_4_2_on_the_ideal_plant() {
    let chain = Chain::mycobot280();
    let report = ikbench::run(&chain).unwrap();
    eprintln!("{}", report.table());
    assert_eq!(report.rows.len(), 12);
    let get = |w: &str, s: &str, m: usize| {
        report
            .rows
            .iter()
            .find(|r| r.weights == w && r.solver == s && r.horizon == m)
            .unwrap()
    };
    for solver in ["active-set", "clarabel"] {
        let (m1, m5) = (get("thesis", solver, 1), get("thesis", solver, 5));
        for (a, b) in m5.mse.as_array().iter().zip(m1.mse.as_array()) {
            assert!(a < &b, "{solver}: thesis weights M=5 {a} not below M=1 {b}");
        }
        let printed = thesis_row(5, SolverKind::ActiveSet).unwrap().mse.as_array();
        for (a, b) in get("tuned", solver, 5).mse.as_array().iter().zip(printed) {
            assert!(
                a <= &b,
                "{solver}: tuned M=5 {a} worse than the thesis' M=5 {b}"
            );
        }
    }
    for r in &report.rows {
        assert_eq!(
            r.limit_violations, 0,
            "{} {} M={}",
            r.weights, r.solver, r.horizon
        );
        assert_eq!(r.fallbacks, 0, "{} {} M={}", r.weights, r.solver, r.horizon);
        assert_eq!(r.iterations, 1000);
        assert!(r.mse.as_array().iter().all(|v| v.is_finite()));
    }
    // Both backends track identically (same QP).
    for w in ["thesis", "tuned"] {
        for m in [1, 5, 10] {
            let (a, c) = (
                get(w, "active-set", m).mse.as_array(),
                get(w, "clarabel", m).mse.as_array(),
            );
            for (x, y) in a.iter().zip(c) {
                assert!(
                    (x - y).abs() <= 1e-3 * x.max(y) + 1e-18,
                    "{w} M={m}: {x} vs {y}"
                );
            }
        }
    }
}

/// A pose whose IK needs joint 1 beyond its limit: the MPC drives joint 1 at full speed toward
/// q_max; the viability bound must brake in time, with no fallback and no limit violation.
#[test]
fn viability_bound_brakes_before_the_joint_limit() {
    let chain = Chain::mycobot280();
    let (_, hi) = chain.position_limits();
    let q0 =
        JointVector::from_column_slice(&[1.2, 0.0, std::f64::consts::FRAC_PI_8, 0.0, -2.4435, 0.0]);
    let mut far = q0;
    far[0] = 3.1;
    let target = chain.fk(&far).ee_pose();
    let x = vec![target; 5];
    let xd = vec![Vector6::zeros(); 5];
    let none = ObstaclePoints::new();
    for solver in [SolverKind::ActiveSet, SolverKind::Clarabel] {
        let mut mpc = IkMpc::with(
            chain.clone(),
            tuned_weights(5),
            MotionLimits::default(),
            solver,
        )
        .unwrap();
        let (mut q, mut qd, mut u) = (q0, JointVector::zeros(), JointVector::zeros());
        let (mut qmax1, mut vmax1, mut viol) = (f64::MIN, 0.0f64, 0);
        for _ in 0..300 {
            let out = mpc
                .step(&MpcInput {
                    q,
                    qd,
                    qdd_prev: u,
                    x_d: &x,
                    xd_d: &xd,
                    obstacles: &none,
                    d_i: 0.05,
                    d_s: 0.04,
                })
                .unwrap();
            viol += count_violations(&mpc, &out.q_next, &out.qd_next, Some(&out.qdd));
            for (pq, pv) in mpc.predicted_q().iter().zip(mpc.predicted_qd()) {
                viol += count_violations(&mpc, pq, pv, None);
            }
            (q, qd, u) = (out.q_next, out.qd_next, out.qdd);
            qmax1 = qmax1.max(q[0]);
            vmax1 = vmax1.max(qd[0].abs());
        }
        assert_eq!(mpc.counters().fallbacks, 0, "{}", solver.name());
        assert_eq!(viol, 0);
        assert!(qmax1 <= hi[0] + 1e-12);
        assert!(qmax1 > hi[0] - 0.02, "joint 1 stopped early at {qmax1}");
        assert!(vmax1 > 1.0, "joint 1 never moved fast ({vmax1} rad/s)");
    }
}

#[test]
fn infeasible_qp_falls_back_to_braking() {
    let chain = Chain::mycobot280();
    let q = JointVector::from_column_slice(&[0.3, -0.4, 0.5, 0.2, -2.0, 0.1]);
    let fk = chain.fk(&q);
    // End effector moving toward an obstacle point already inside d_s.
    let jp = fk.frame_jacobian(6);
    let dir = Vector3::new(0.0, 0.0, -1.0);
    let qd = (jp.transpose() * dir).normalize() * 2.0;
    let vel = (jp * qd).normalize();
    let mut obs = ObstaclePoints::new();
    obs.push(6, fk.frame_origin(6) + vel * 0.02).unwrap();
    let pose = fk.ee_pose();
    let x = vec![pose; 5];
    let xd = vec![Vector6::zeros(); 5];
    for solver in [SolverKind::ActiveSet, SolverKind::Clarabel] {
        let mut mpc = IkMpc::with(
            chain.clone(),
            MpcParams::default(),
            MotionLimits::default(),
            solver,
        )
        .unwrap();
        let inp = MpcInput {
            q,
            qd,
            qdd_prev: JointVector::zeros(),
            x_d: &x,
            xd_d: &xd,
            obstacles: &obs,
            d_i: 0.05,
            d_s: 0.04,
        };
        let out = mpc.step(&inp).unwrap();
        assert!(
            out.diag.fallback,
            "{}: {:?}",
            solver.name(),
            out.diag.status
        );
        assert_ne!(out.diag.status, QpStatus::Solved);
        assert_eq!(mpc.counters().fallbacks, 1);
        let brake = braking_input(&qd, &JointVector::repeat(15.0), 0.01);
        assert!((out.qdd - brake).norm() < 1e-12);
        assert!(out
            .q_next
            .iter()
            .chain(out.qd_next.iter())
            .all(|v| v.is_finite()));
        assert_eq!(
            count_violations(&mpc, &out.q_next, &out.qd_next, Some(&out.qdd)),
            0
        );
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let chain = Chain::mycobot280();
    let mut mpc = IkMpc::new(chain.clone(), MpcParams::default()).unwrap();
    let q = JointVector::zeros();
    let x = vec![chain.fk(&q).ee_pose(); 5];
    let xd = vec![Vector6::zeros(); 5];
    let none = ObstaclePoints::new();
    let ok = MpcInput {
        q,
        qd: q,
        qdd_prev: q,
        x_d: &x,
        xd_d: &xd,
        obstacles: &none,
        d_i: 0.05,
        d_s: 0.04,
    };
    assert!(mpc.step(&ok).is_ok());
    let mut nan_q = q;
    nan_q[2] = f64::NAN;
    assert!(mpc.step(&MpcInput { q: nan_q, ..ok }).is_err());
    assert!(mpc
        .step(&MpcInput {
            qd: JointVector::repeat(f64::INFINITY),
            ..ok
        })
        .is_err());
    assert!(mpc
        .step(&MpcInput {
            x_d: &[],
            xd_d: &[],
            ..ok
        })
        .is_err());
    assert!(mpc
        .step(&MpcInput {
            xd_d: &xd[..3],
            ..ok
        })
        .is_err());
    let mut bad_x = x.clone();
    bad_x[1][4] = f64::NAN;
    assert!(mpc.step(&MpcInput { x_d: &bad_x, ..ok }).is_err());
    assert!(mpc
        .step(&MpcInput {
            d_i: 0.04,
            d_s: 0.04,
            ..ok
        })
        .is_err());
    assert!(mpc.step(&MpcInput { d_s: -0.01, ..ok }).is_err());
    // Fewer samples than M: the last one is held.
    assert!(mpc
        .step(&MpcInput {
            x_d: &x[..1],
            xd_d: &xd[..1],
            ..ok
        })
        .is_ok());
    let mut obs = ObstaclePoints::new();
    assert!(obs.push(0, Vector3::zeros()).is_err());
    assert!(obs.push(7, Vector3::zeros()).is_err());
    assert!(obs.push(3, Vector3::new(f64::NAN, 0.0, 0.0)).is_err());
    for _ in 0..twin::control::mpc::MAX_OBSTACLE_POINTS {
        obs.push(3, Vector3::x()).unwrap();
    }
    assert!(obs.push(3, Vector3::x()).is_err());
    for bad in [
        MpcParams {
            horizon: 0,
            ..Default::default()
        },
        MpcParams {
            r: [0.0; 6],
            ..Default::default()
        },
        MpcParams {
            ts: f64::NAN,
            ..Default::default()
        },
        MpcParams {
            self_d_i: 0.01,
            ..Default::default()
        },
    ] {
        assert!(IkMpc::new(chain.clone(), bad).is_err());
    }
    assert!("quadprog".parse::<SolverKind>().is_err());
    assert_eq!(
        "clarabel".parse::<SolverKind>().unwrap(),
        SolverKind::Clarabel
    );
}

#[test]
fn link_segment_model_tracks_like_joint_origins_without_obstacles() {
    let chain = Chain::mycobot280();
    let (q0, reference) = ikbench::arc_reference(&chain);
    let none = ObstaclePoints::new();
    let a = track(
        &chain,
        tuned_weights(5),
        SolverKind::ActiveSet,
        q0,
        &reference,
        &none,
    )
    .unwrap();
    let b = track(
        &chain,
        MpcParams {
            link_model: LinkModel::Segments,
            ..tuned_weights(5)
        },
        SolverKind::ActiveSet,
        q0,
        &reference,
        &none,
    )
    .unwrap();
    assert_eq!(a.mse, b.mse);
    assert_eq!(a.limit_violations + b.limit_violations, 0);
}

/// At the ZYZ singularity (end-effector z axis vertical, sin θ = 0) J_A does not exist: the
/// step tracks position only there, and neither errs nor produces NaN.
#[test]
fn zyz_singularity_tracks_position_only() {
    let chain = Chain::mycobot280();
    let q = JointVector::from_column_slice(&[0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
    let fk = chain.fk(&q);
    assert!(fk.analytical_jacobian().is_none());
    let mut target = fk.ee_pose();
    target[0] += 0.01;
    let x = vec![target; 5];
    let xd = vec![Vector6::zeros(); 5];
    let none = ObstaclePoints::new();
    let mut mpc = IkMpc::new(chain.clone(), tuned_weights(5)).unwrap();
    let (mut q, mut qd, mut u) = (q, JointVector::zeros(), JointVector::zeros());
    for _ in 0..100 {
        let out = mpc
            .step(&MpcInput {
                q,
                qd,
                qdd_prev: u,
                x_d: &x,
                xd_d: &xd,
                obstacles: &none,
                d_i: 0.05,
                d_s: 0.04,
            })
            .unwrap();
        assert!(!out.diag.fallback);
        assert!(out
            .qdd
            .iter()
            .chain(out.q_next.iter())
            .all(|v| v.is_finite()));
        (q, qd, u) = (out.q_next, out.qd_next, out.qdd);
    }
    let p = chain.fk(&q).ee_position();
    assert!(
        (p - Vector3::new(target[0], target[1], target[2])).norm() < 2e-3,
        "{p:?}"
    );
}

/// Step targets anywhere in the joint space (the reference jumps to FK of a random
/// configuration and stays): the arm moves as fast as the limits allow, folds, passes near its
/// joint limits. On the ideal plant no applied or predicted q, q̇, q̈ may leave Table 1.1. The only
/// QP failures allowed are the velocity dampers' own: a pair of link points entering the
/// self-collision influence zone faster than ζ_init can be braked in one step (rare, and the
/// controller must recover: no run may end in fallback).
#[test]
fn random_step_targets_keep_every_limit_and_recover_from_damper_failures() {
    let chain = Chain::mycobot280();
    let mut rng = common::rng(11);
    let none = ObstaclePoints::new();
    let (mut fallbacks, mut violations, mut steps, mut near_limit, mut non_damper, mut stuck) =
        (0, 0, 0, 0, 0, 0);
    let (lo, hi) = chain.position_limits();
    for run in 0..24 {
        let solver = if run % 3 == 2 {
            SolverKind::Clarabel
        } else {
            SolverKind::ActiveSet
        };
        let m = [5, 1, 10][run % 3];
        let mut mpc = IkMpc::with(
            chain.clone(),
            tuned_weights(m),
            MotionLimits::default(),
            solver,
        )
        .unwrap();
        let mut q = common::random_q(&chain, &mut rng) * 0.9;
        let (mut qd, mut u) = (JointVector::zeros(), JointVector::zeros());
        let target = chain.fk(&(common::random_q(&chain, &mut rng))).ee_pose();
        let x = vec![target; m];
        let xd = vec![Vector6::zeros(); m];
        let mut last_fallback = false;
        for _ in 0..300 {
            let out = mpc
                .step(&MpcInput {
                    q,
                    qd,
                    qdd_prev: u,
                    x_d: &x,
                    xd_d: &xd,
                    obstacles: &none,
                    d_i: 0.05,
                    d_s: 0.04,
                })
                .unwrap();
            violations += count_violations(&mpc, &out.q_next, &out.qd_next, Some(&out.qdd));
            for (pq, pv) in mpc.predicted_q().iter().zip(mpc.predicted_qd()) {
                violations += count_violations(&mpc, pq, pv, None);
            }
            if out.diag.fallback && out.diag.self_rows + out.diag.obstacle_rows == 0 {
                non_damper += 1;
            }
            last_fallback = out.diag.fallback;
            (q, qd, u) = (out.q_next, out.qd_next, out.qdd);
            near_limit += (0..6).any(|k| q[k] > hi[k] - 0.05 || q[k] < lo[k] + 0.05) as usize;
            steps += 1;
        }
        fallbacks += mpc.counters().fallbacks;
        stuck += last_fallback as usize;
    }
    eprintln!(
        "{steps} steps, {near_limit} within 0.05 rad of a joint limit, {fallbacks} fallbacks ({non_damper} without a damper row), {violations} violations"
    );
    assert!(near_limit > 0, "no run came near a joint limit");
    assert_eq!(violations, 0);
    assert_eq!(non_damper, 0, "a QP without damper rows failed");
    assert!(
        fallbacks * 100 <= steps,
        "{fallbacks} fallbacks in {steps} steps"
    );
    assert_eq!(stuck, 0, "a run ended in fallback");
}

/// A link point inside d_s at rest: eq. 3.15 as printed asks for an escape speed one step of
/// acceleration cannot give (the QP fails, step after step); the escape-limited damper backs out.
#[test]
fn damper_inside_the_security_distance_backs_out_from_rest() {
    let chain = Chain::mycobot280();
    let q0 = JointVector::from_column_slice(&ikbench::Q_INIT);
    let fk = chain.fk(&q0);
    let o = fk.frame_origin(6) + Vector3::new(0.0, 0.0, -0.03);
    let mut obs = ObstaclePoints::new();
    obs.push(6, o).unwrap();
    let x = vec![fk.ee_pose(); 5];
    let xd = vec![Vector6::zeros(); 5];
    for (share, expect_fallback) in [(0.0, true), (0.5, false)] {
        let params = MpcParams {
            escape_share: share,
            ..MpcParams::default()
        };
        let mut mpc = IkMpc::new(chain.clone(), params).unwrap();
        let (mut q, mut qd, mut u) = (q0, JointVector::zeros(), JointVector::zeros());
        let mut any_fallback = false;
        for _ in 0..100 {
            let inp = MpcInput {
                q,
                qd,
                qdd_prev: u,
                x_d: &x,
                xd_d: &xd,
                obstacles: &obs,
                d_i: 0.05,
                d_s: 0.04,
            };
            let out = mpc.step(&inp).unwrap();
            any_fallback |= out.diag.fallback;
            (q, qd, u) = (out.q_next, out.qd_next, out.qdd);
        }
        let d = (chain.fk(&q).frame_origin(6) - o).norm();
        assert_eq!(any_fallback, expect_fallback, "share {share}");
        if !expect_fallback {
            assert!(d > 0.04 - 1e-3, "still at {d} m after 1 s");
        }
    }
}

#[test]
fn mpc_params_default_to_the_thesis_and_read_from_json() {
    let p = MpcParams::default();
    assert_eq!(p.horizon, 5);
    assert_eq!(p.w, [5000e12, 5000e12, 5000e12, 0.5e12, 0.5e12, 0.5e12]);
    assert_eq!((p.s[0], p.r[0], p.r_jerk[0]), (3e9, 9e8, 1e-4));
    assert_eq!(p.k, [10.0, 10.0, 10.0, 1.0, 1.0, 1.0]);
    assert_eq!((p.zeta_init, p.zeta_end), (0.5, 0.1));
    let back: MpcParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
    assert_eq!(back, p);
    let partial: MpcParams =
        serde_json::from_str(r#"{"horizon": 10, "link_model": "segments"}"#).unwrap();
    assert_eq!(partial.horizon, 10);
    assert_eq!(partial.link_model, LinkModel::Segments);
    assert_eq!(partial.w, p.w);
    assert!(serde_json::from_str::<MpcParams>(r#"{"horizn": 10}"#).is_err());
    assert!(serde_json::from_str::<MpcParams>(r#"{"solver": "clarabel"}"#).is_err());
    let limits = twin::params::MotionLimits::default();
    let mpc = IkMpc::with(Chain::mycobot280(), partial, limits, SolverKind::Clarabel).unwrap();
    assert_eq!(mpc.solver_kind(), SolverKind::Clarabel);
}

/// The escape bound for moving obstacles starts from the current joint velocity: from rest it
/// equals the bound from rest; moving away it asks for more escape (a lower bound on βᵀq̇),
/// moving towards it allows braking first; and `share` = 0 leaves eq. 3.15 as printed.
#[test]
fn escape_bound_from_the_current_velocity() {
    let chain = Chain::mycobot280();
    let q = JointVector::from_row_slice(&[0.3, -0.5, 0.8, 0.2, -1.0, 0.0]);
    let fk = chain.fk(&q);
    let o = fk.frame_origin(6) + Vector3::new(0.0, 0.0, 0.01);
    let (p, jac) = link_point(&fk, 6, &o, true);
    // Deep inside d_s: eq. 3.15 demands more escape than any acceleration gives.
    let vd = VelocityDamper::new(&p, &o, &jac, 0.5, 0.08, 0.07).unwrap();
    let amax = Vector6::repeat(10.0);
    let reach: f64 = vd.beta.iter().map(|b| b.abs() * 10.0).sum();
    let (s, ts, share) = (3, 0.01, 0.5);
    let rest = vd.escape_limited(s, ts, &amax, share);
    let from_rest = vd.escape_limited_from(s, ts, &amax, share, &Vector6::zeros());
    assert_eq!(rest.rhs, from_rest.rhs);
    assert!((rest.rhs + share * s as f64 * ts * reach).abs() < 1e-12);
    // A velocity along −β (escaping) lowers the bound by βᵀq̇; along β (approaching) raises it.
    let away = -vd.beta / vd.beta.norm_squared() * 0.02; // βᵀq̇ = −0.02
    assert!(
        (vd.escape_limited_from(s, ts, &amax, share, &away).rhs - (rest.rhs - 0.02)).abs() < 1e-12
    );
    assert!(
        (vd.escape_limited_from(s, ts, &amax, share, &-away).rhs - (rest.rhs + 0.02)).abs() < 1e-12
    );
    assert_eq!(vd.escape_limited_from(s, ts, &amax, 0.0, &away).rhs, vd.rhs);
}

/// The braking bound: √(2·a·(d − d_s)) with a the share of Σ|β_k|·q̈_max,k; it lowers eq.
/// 3.15's linear bound only where that allows more, leaves the escape demand inside d_s alone,
/// stands alone between d_i and its range, and is what a constant deceleration a needs to stop
/// exactly at d_s (v² = 2·a·(d − d_s)).
#[test]
fn braking_bound_stops_a_pair_before_the_security_distance() {
    let chain = Chain::mycobot280();
    let q = JointVector::from_row_slice(&[0.3, -0.5, 0.8, 0.2, -1.0, 0.0]);
    let fk = chain.fk(&q);
    let amax = Vector6::repeat(10.0);
    let (d_i, d_s, share) = (0.035, 0.015, 0.3);
    for d in [0.005, 0.016, 0.02, 0.03, 0.034] {
        let o = fk.frame_origin(6) + Vector3::new(0.0, 0.0, d);
        let (p, jac) = link_point(&fk, 6, &o, true);
        let vd = VelocityDamper::new(&p, &o, &jac, 0.5, d_i, d_s).unwrap();
        let b = vd.braking_limited(d_s, &amax, share);
        let a = share * vd.reach(&amax);
        if vd.distance <= d_s {
            assert_eq!(b.rhs, vd.rhs, "inside d_s the escape demand stays");
        } else {
            let v = (2.0 * a * (vd.distance - d_s)).sqrt();
            assert!((b.rhs - vd.rhs.min(v)).abs() < 1e-15);
            assert!(b.rhs <= vd.rhs);
            // Braking at a from the allowed speed stops within d − d_s.
            assert!(b.rhs * b.rhs / (2.0 * a) <= vd.distance - d_s + 1e-15);
        }
        assert_eq!(
            vd.braking_limited(d_s, &amax, 0.0).rhs,
            vd.rhs,
            "share 0: off"
        );
    }
    // Far from d_s the linear damper allows more than braking can take back.
    let o = fk.frame_origin(6) + Vector3::new(0.0, 0.0, 0.034);
    let (p, jac) = link_point(&fk, 6, &o, true);
    let vd = VelocityDamper::new(&p, &o, &jac, 0.5, d_i, d_s).unwrap();
    assert!(vd.braking_limited(d_s, &amax, share).rhs < vd.rhs);
    // Beyond d_i: the bound alone, within its range only.
    let o = fk.frame_origin(6) + Vector3::new(0.0, 0.0, 0.05);
    let (p, jac) = link_point(&fk, 6, &o, true);
    assert!(VelocityDamper::new(&p, &o, &jac, 0.5, d_i, d_s).is_none());
    let (d, n) = ((p - o).norm(), (p - o).normalize());
    let b = VelocityDamper::braking(d, &n, &jac, d_s, 0.06, &amax, share).unwrap();
    assert!((b.rhs - (2.0 * share * b.reach(&amax) * (0.05 - d_s)).sqrt()).abs() < 1e-12);
    assert!(VelocityDamper::braking(d, &n, &jac, d_s, 0.045, &amax, share).is_none());
    assert!(VelocityDamper::braking(d, &n, &jac, d_s, 0.06, &amax, 0.0).is_none());
}

/// Regression (`cluttered` seed 68 under the servo scheme of before the ratchet fix): a servo
/// overshoot left joints 2e-5 rad past their upper limits, still moving outwards. From there the
/// position and viability rows cannot be met, every QP failed, and the fallback's braking held
/// the arm past the limit for good (794 fallback steps). `mpc.relax_limits` relaxes those rows to
/// what braking achieves, as the dampers are relaxed, and the joint comes back inside. (With the
/// current servo scheme that run no longer overshoots, so the state is set up here directly: at
/// 0.2 rad/s outwards, 50 of 50 steps fall back without the relaxation, none with it.)
#[test]
fn a_joint_left_just_past_its_limit_does_not_freeze_the_arm() {
    let chain = Chain::mycobot280();
    let (_, q_max) = chain.position_limits();
    let mut q0 = JointVector::new(0.3, 0.2, 0.4, 0.1, -1.2, 0.2);
    q0[2] = q_max[2] + 2e-5;
    // The reference: the pose with that joint 0.05 rad inside its limit.
    let mut inside = q0;
    inside[2] = q_max[2] - 0.05;
    let hold = chain.fk(&inside).ee_pose();
    let none = ObstaclePoints::new();
    let fallbacks = |relax: bool, v: f64| {
        let params = MpcParams {
            relax_dampers: true,
            relax_limits: relax,
            ..MpcParams::default()
        };
        let mut mpc = IkMpc::new(chain.clone(), params).unwrap();
        let (mut q, mut qd) = (q0, JointVector::zeros());
        qd[2] = v;
        let mut qdd_prev = JointVector::zeros();
        let x = vec![hold; 5];
        let xd = vec![Vector6::zeros(); 5];
        for _ in 0..50 {
            let out = mpc
                .step(&MpcInput {
                    q,
                    qd,
                    qdd_prev,
                    x_d: &x,
                    xd_d: &xd,
                    obstacles: &none,
                    d_i: 0.05,
                    d_s: 0.04,
                })
                .unwrap();
            (q, qd, qdd_prev) = (out.q_next, out.qd_next, out.qdd);
        }
        (mpc.counters().fallbacks, q[2] - q_max[2])
    };
    let (frozen, past) = fallbacks(false, 0.2);
    assert!(frozen >= 45, "the deadlock reproduces: {frozen} fallbacks");
    assert!(past > 0.0, "held past the limit: {past}");
    let (relaxed, past) = fallbacks(true, 0.2);
    assert_eq!(relaxed, 0);
    assert!(past <= 0.0, "back inside the limit: {past}");
}

/// Seen danger outranks unseen space: the flange between a point seen moving in (3 cm below)
/// and the boundary of unknown space (1.25 cm above and on four sides, just outside its d_s of
/// 1.2 cm). Braking would hold it still in the mover's way; the boundary's rows are lifted,
/// the flange backs away from the mover. The same points as observed obstacles keep their
/// bounds.
#[test]
fn a_body_between_a_mover_and_unknown_space_yields_into_the_unknown() {
    let chain = Chain::mycobot280();
    let q0 = JointVector::from_column_slice(&ikbench::Q_INIT);
    let fk = chain.fk(&q0);
    let flange = fk.frame_origin(6);
    let mover = flange + Vector3::new(0.0, 0.0, -0.03);
    let around = [
        Vector3::new(0.0, 0.0, 0.0125),
        Vector3::new(0.0125, 0.0, 0.0),
        Vector3::new(-0.0125, 0.0, 0.0),
        Vector3::new(0.0, 0.0125, 0.0),
        Vector3::new(0.0, -0.0125, 0.0),
    ]
    .map(|d| flange + d);
    let x = vec![fk.ee_pose(); 5];
    let xd = vec![Vector6::zeros(); 5];
    let run = |unknown: bool| {
        let mut obs = ObstaclePoints::new();
        obs.push_moving(6, mover, 0.1).unwrap();
        for p in around {
            if unknown {
                obs.push_bounded(6, p, 0.03, 0.012).unwrap();
            } else {
                obs.push(6, p).unwrap();
            }
        }
        // The run's defaults: `twin config`'s [mpc].
        let params = twin::sim::RunConfig::default().mpc;
        let mut mpc = IkMpc::new(chain.clone(), params).unwrap();
        let (mut q, mut qd, mut u) = (q0, JointVector::zeros(), JointVector::zeros());
        let mut nearest = f64::INFINITY;
        for _ in 0..50 {
            let inp = MpcInput {
                q,
                qd,
                qdd_prev: u,
                x_d: &x,
                xd_d: &xd,
                obstacles: &obs,
                d_i: 0.05,
                d_s: 0.04,
            };
            let out = mpc.step(&inp).unwrap();
            (q, qd, u) = (out.q_next, out.qd_next, out.qdd);
            let p = chain.fk(&q).frame_origin(6);
            for a in around {
                nearest = nearest.min((p - a).norm());
            }
        }
        let gained = (chain.fk(&q).frame_origin(6) - mover).norm() - 0.03;
        (mpc.counters().yielded_unknown, gained, nearest)
    };
    let (yielded, gained, _) = run(true);
    assert!(yielded > 0, "the boundary's rows were never lifted");
    assert!(
        gained > 0.01,
        "backed away from the mover by {gained} m only"
    );
    let (yielded, gained_obs, nearest) = run(false);
    assert_eq!(yielded, 0, "an observed obstacle's rows are never lifted");
    assert!(
        gained_obs < gained,
        "observed obstacles held the flange less ({gained_obs} m) than unknown space ({gained} m)"
    );
    assert!(
        nearest > 0.0125 - 1e-4,
        "came {nearest} m near an observed point (began 12.5 mm away)"
    );
}

/// The relaxation is one elastic QP, the same for both backends: three observed points 1.25 cm
/// from the flange (inside d_s), below it and on two sides, ask for more escape at once than
/// the acceleration limits give, so the first step relaxes. The active set and
/// clarabel (on the stage form with the share as one more variable) find the same share and the
/// same inputs. The share is the least feasible one rounded up to sixteenths: the plain rows
/// admit a solution at it and none a sixteenth below.
#[test]
fn both_backends_solve_the_same_elastic_qp() {
    let chain = Chain::mycobot280();
    let q0 = JointVector::from_column_slice(&ikbench::Q_INIT);
    let fk = chain.fk(&q0);
    let mut obs = ObstaclePoints::new();
    for d in [
        Vector3::new(0.0, 0.0, -0.0125),
        Vector3::new(0.0125, 0.0, 0.0),
        Vector3::new(0.0, 0.0125, 0.0),
    ] {
        obs.push(6, fk.frame_origin(6) + d).unwrap();
    }
    let x = vec![fk.ee_pose(); 5];
    let xd = vec![Vector6::zeros(); 5];
    let inp = MpcInput {
        q: q0,
        qd: JointVector::zeros(),
        qdd_prev: JointVector::zeros(),
        x_d: &x,
        xd_d: &xd,
        obstacles: &obs,
        d_i: 0.05,
        d_s: 0.04,
    };
    let params = twin::sim::RunConfig::default().mpc;
    let mut solved = Vec::new();
    for solver in [SolverKind::ActiveSet, SolverKind::Clarabel] {
        let mut mpc = IkMpc::with(
            chain.clone(),
            params.clone(),
            MotionLimits::default(),
            solver,
        )
        .unwrap();
        let out = mpc.step(&inp).unwrap();
        assert!(
            out.diag.relaxed && !out.diag.fallback,
            "{solver:?}: {:?}",
            out.diag
        );
        assert!(mpc.qp().elastic);
        solved.push((
            mpc.relaxation_share(),
            mpc.solution().to_vec(),
            mpc.relaxation().to_vec(),
        ));
    }
    let (share, u, _) = &solved[0];
    assert!(*share > 0.0 && *share < 1.0, "share {share}");
    assert_eq!(
        (share * 16.0).fract(),
        0.0,
        "share {share} is not in sixteenths"
    );
    assert!(
        (share - solved[1].0).abs() < 1e-9,
        "{share} against {}",
        solved[1].0
    );
    let du = u
        .iter()
        .zip(&solved[1].1)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(du < 1e-4, "the inputs differ by {du} rad/s²");
    // The plain rows (a fresh build of the same step) at the share and a sixteenth below.
    let mut fresh = IkMpc::new(chain.clone(), params).unwrap();
    fresh.build(&inp).unwrap();
    let plain_qp = fresh.qp();
    assert!(!plain_qp.elastic);
    let d = &solved[0].2;
    assert_eq!(d.len(), plain_qp.rows());
    let plain = |at: f64| {
        let b: Vec<f64> = plain_qp.b.iter().zip(d).map(|(b, d)| b + at * d).collect();
        let mut x0 = vec![0.0; plain_qp.n];
        let (h, c, a) = (&plain_qp.h, &plain_qp.c, &plain_qp.a);
        ActiveSet::new()
            .solve_dense(h, c, a, &b, &plain_qp.lb, &plain_qp.ub, &mut x0)
            .status
    };
    assert_eq!(plain(*share), QpStatus::Solved);
    assert_eq!(plain(share - 1.0 / 16.0), QpStatus::Infeasible);
}
