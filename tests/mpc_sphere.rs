//! The sphere experiment of §4.2.2 (Fig. 4.8–4.11): a straight reference from p_init to
//! p_target and back passes through a sphere; the IK-MPC alone must bend the path around it.
//!
//! Experiment harness, separate from the controller: the "perception" here reads the true sphere
//! (allowed for this experiment only) and hands the controller, for every link, the sphere's
//! surface point nearest to that link — the same kind of data the LiDAR pipeline will hand in.

mod common;

use nalgebra::Vector3;
use twin::control::constraints::closest_point_on_segment;
use twin::control::ikbench::{count_violations, thesis_weights, P_TARGET, Q_INIT};
use twin::control::reference::straight;
use twin::control::{IdealPlant, IkMpc, MpcInput, ObstaclePoints, Plant, SolverKind};
use twin::params::{LinkModel, MotionLimits, MpcParams};
use twin::robot::{Chain, Fk, JointVector};

struct Sphere {
    centre: Vector3<f64>,
    radius: f64,
}

impl Sphere {
    /// Surface point nearest to `p`.
    fn nearest(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.centre + (p - self.centre).normalize() * self.radius
    }
    /// True distance from `p` to the sphere (negative inside).
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        (p - self.centre).norm() - self.radius
    }
}

/// Harness perception: per link, the sphere point nearest to the link's point (joint origin) or
/// to its segment (link bodies).
fn perceive(fk: &Fk, sphere: &Sphere, segments: bool, out: &mut ObstaclePoints) {
    out.clear();
    for link in 1..=6 {
        let p = if segments {
            closest_point_on_segment(
                &fk.frame_origin(link - 1),
                &fk.frame_origin(link),
                &sphere.centre,
            )
        } else {
            fk.frame_origin(link)
        };
        out.push(link, sphere.nearest(&p)).unwrap();
    }
}

struct Outcome {
    min_clearance: f64,
    target_error: f64,
    home_error: f64,
    max_deviation: f64,
    fallbacks: usize,
    violations: usize,
}

fn run(params: MpcParams, solver: SolverKind) -> Outcome {
    let chain = Chain::mycobot280();
    let q0 = JointVector::from_column_slice(&Q_INIT);
    let fk0 = chain.fk(&q0);
    let p_init = fk0.ee_position();
    let p_target = Vector3::from_column_slice(&P_TARGET);
    let pose0 = fk0.ee_pose();
    let zyz = Vector3::new(pose0[3], pose0[4], pose0[5]);
    let reference = straight(p_init, p_target, zyz, 5.0, params.ts);
    // A sphere in the middle of the path, slightly off it so that there is a side to pass on.
    let line = (p_target - p_init).normalize();
    let side = line.cross(&Vector3::z()).normalize();
    let sphere = Sphere {
        centre: (p_init + p_target) / 2.0 + side * 0.015,
        radius: 0.02,
    };
    // Table 4.3's d̄_i and d̄_s (the planner's defaults).
    let planner = twin::params::PlannerParams::default();
    let (d_i, d_s) = (planner.d_influence, planner.d_security);
    let segments = params.link_model == LinkModel::Segments;
    let m = params.horizon;
    let mut mpc = IkMpc::with(
        chain.clone(),
        params.clone(),
        MotionLimits::default(),
        solver,
    )
    .unwrap();
    let mut plant = IdealPlant::at_rest(q0);
    let mut obs = ObstaclePoints::new();
    let mut fk = Fk::default();
    let mut qdd_prev = JointVector::zeros();
    let n = reference.len();
    let mut out = Outcome {
        min_clearance: f64::INFINITY,
        target_error: f64::NAN,
        home_error: f64::NAN,
        max_deviation: 0.0,
        fallbacks: 0,
        violations: 0,
    };
    for k in 0..n {
        let (q, qd) = plant.measure();
        chain.fk_into(&q, &mut fk);
        for link in 1..=6 {
            let p = if segments {
                closest_point_on_segment(
                    &fk.frame_origin(link - 1),
                    &fk.frame_origin(link),
                    &sphere.centre,
                )
            } else {
                fk.frame_origin(link)
            };
            out.min_clearance = out.min_clearance.min(sphere.distance(&p));
        }
        let ee = fk.ee_position();
        let along = (ee - p_init).dot(&line);
        out.max_deviation = out.max_deviation.max((ee - p_init - line * along).norm());
        if k == n / 2 {
            out.target_error = (ee - p_target).norm();
        }
        if k + 1 == n {
            out.home_error = (ee - p_init).norm();
            break;
        }
        perceive(&fk, &sphere, segments, &mut obs);
        let hi = (k + 1 + m).min(n);
        let step = mpc
            .step(&MpcInput {
                q,
                qd,
                qdd_prev,
                x_d: &reference.x[k + 1..hi],
                xd_d: &reference.xd[k + 1..hi],
                obstacles: &obs,
                d_i,
                d_s,
            })
            .unwrap();
        out.violations += count_violations(&mpc, &step.q_next, &step.qd_next, Some(&step.qdd));
        for (pq, pv) in mpc.predicted_q().iter().zip(mpc.predicted_qd()) {
            out.violations += count_violations(&mpc, pq, pv, None);
        }
        qdd_prev = step.qdd;
        plant.apply(&step, params.ts);
    }
    out.fallbacks = mpc.counters().fallbacks;
    out
}

#[test]
fn the_mpc_alone_bends_the_path_around_the_sphere() {
    for (params, solver) in [
        (thesis_weights(5), SolverKind::ActiveSet),
        (thesis_weights(5), SolverKind::Clarabel),
        (
            MpcParams {
                link_model: LinkModel::Segments,
                ..thesis_weights(5)
            },
            SolverKind::ActiveSet,
        ),
    ] {
        let o = run(params.clone(), solver);
        eprintln!(
            "{:?} {}: min clearance {:.4} m, max deviation from the line {:.4} m, target error {:.2e} m, home error {:.2e} m, fallbacks {}, violations {}",
            params.link_model, solver.name(), o.min_clearance, o.max_deviation, o.target_error, o.home_error, o.fallbacks, o.violations
        );
        assert!(
            o.min_clearance >= 0.04 - 1e-3,
            "clearance {} below d_s",
            o.min_clearance
        );
        assert!(
            o.max_deviation > 0.02,
            "the path was not bent ({} m)",
            o.max_deviation
        );
        assert!(
            o.target_error < 5e-3,
            "target missed by {} m",
            o.target_error
        );
        assert!(o.home_error < 5e-3, "home missed by {} m", o.home_error);
        assert_eq!(o.violations, 0);
        assert_eq!(o.fallbacks, 0);
    }
}
