//! `twin ik-bench`: the experiment of §4.2.2 / Table 4.2 on the ideal double-integrator plant,
//! on the `arc` reference (docs/design.md, How we read the thesis), for M ∈ {1, 5, 10}, both
//! solvers and two weight sets (the thesis' as printed and a tuned set), printed beside the
//! thesis' numbers.

use nalgebra::{Vector3, Vector6};
use serde::Serialize;

use super::mpc::{pose_error, IkMpc, MpcInput, ObstaclePoints};
use super::plant::{IdealPlant, Plant};
use super::qp::SolverKind;
use super::reference::{arc, Reference};
use crate::params::{MotionLimits, MpcParams, PlannerParams};
use crate::robot::{Chain, JointVector};
use crate::Result;

/// q(0) of §4.2.2.
pub const Q_INIT: [f64; 6] = [
    std::f64::consts::FRAC_PI_8,
    0.0,
    std::f64::consts::FRAC_PI_8,
    0.0,
    -2.4435,
    0.0,
];
/// p_target of §4.2.2 \[m\].
pub const P_TARGET: [f64; 3] = [-0.1522, -0.2238, 0.2000];
/// Duration of each leg of the arc \[s\] (1000 steps of T_s in all).
pub const LEG_S: f64 = 5.0;

/// Per-axis mean squared error of the end-effector pose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Mse {
    /// Position error along x, mean of the squares [m²].
    pub x: f64,
    /// Position error along y, mean of the squares [m²].
    pub y: f64,
    /// Position error along z, mean of the squares [m²].
    pub z: f64,
    /// ZYZ angle φ error (wrapped), mean of the squares [rad²].
    pub phi: f64,
    /// ZYZ angle θ error (wrapped), mean of the squares [rad²].
    pub theta: f64,
    /// ZYZ angle ψ error (wrapped), mean of the squares [rad²].
    pub psi: f64,
}

impl Mse {
    /// From a per-axis sum of squares over `n` samples.
    pub fn from_sums(s: &Vector6<f64>, n: usize) -> Self {
        let d = n.max(1) as f64;
        Mse {
            x: s[0] / d,
            y: s[1] / d,
            z: s[2] / d,
            phi: s[3] / d,
            theta: s[4] / d,
            psi: s[5] / d,
        }
    }
    /// The six values in order x, y, z, φ, θ, ψ.
    pub fn as_array(&self) -> [f64; 6] {
        [self.x, self.y, self.z, self.phi, self.theta, self.psi]
    }
}

/// The thesis' Table 4.2 for one horizon and solver.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ThesisRow {
    /// The thesis' per-axis MSE (its Table 4.2 entries × 1e-9) [m², rad²].
    pub mse: Mse,
    /// The thesis' time of one MPC iteration (MATLAB on an i7-11800H) [µs].
    pub time_per_iter_us: f64,
}

/// Table 4.2 (MSE identical for both solvers; times of MATLAB on an i7-11800H).
pub fn thesis_row(horizon: usize, solver: SolverKind) -> Option<ThesisRow> {
    let e = 1e-9;
    let mse = |v: [f64; 6]| Mse {
        x: v[0] * e,
        y: v[1] * e,
        z: v[2] * e,
        phi: v[3] * e,
        theta: v[4] * e,
        psi: v[5] * e,
    };
    let (m, t_as, t_ip) = match horizon {
        1 => (
            mse([2.8373, 8.8543, 6.4671, 6.8249, 9.5563, 6.7244]),
            387.0,
            1789.7,
        ),
        5 => (
            mse([1.5524, 1.4406, 3.5911, 4.5419, 7.3995, 3.2923]),
            451.8,
            3840.1,
        ),
        10 => (
            mse([1.5668, 1.4383, 3.6316, 4.6066, 7.6011, 3.1278]),
            895.1,
            8129.6,
        ),
        _ => return None,
    };
    Some(ThesisRow {
        mse: m,
        time_per_iter_us: match solver {
            SolverKind::ActiveSet => t_as,
            SolverKind::Clarabel => t_ip,
        },
    })
}

/// The thesis' weights (§4.2.2 as printed) at horizon `m`.
pub fn thesis_weights(m: usize) -> MpcParams {
    MpcParams {
        horizon: m,
        ..MpcParams::default()
    }
}

/// Our tuned weights at horizon `m`: the orientation weight raised to the position weight and
/// the orientation gain K_o to K_p (10), everything else as printed. With the printed
/// W_o = 0.5e12, W_o·T_s² is small against R, so the orientation error is hardly corrected.
pub fn tuned_weights(m: usize) -> MpcParams {
    MpcParams {
        horizon: m,
        w: [5000e12; 6],
        k: [10.0; 6],
        ..MpcParams::default()
    }
}

/// One row of the ik-bench output (`twin ik-bench --json`, docs/reference.md).
#[derive(Clone, Debug, Serialize)]
pub struct IkBenchRow {
    /// The plant that closed the loop: `ideal` (double integrator) or `physics`.
    pub plant: &'static str,
    /// The weight set: `thesis` (§4.2.2 as printed) or `tuned` (see [`tuned_weights`]).
    pub weights: &'static str,
    /// The QP solver: `active-set` or `clarabel`.
    pub solver: &'static str,
    /// The MPC horizon M [steps].
    pub horizon: usize,
    /// Per-axis MSE of the end-effector pose against the reference, angles wrapped [m², rad²].
    pub mse: Mse,
    /// Mean wall time of one MPC step, QP build and solve [µs].
    pub time_per_iter_us: f64,
    /// Sum of the MPC step times [s].
    pub total_time_s: f64,
    /// MPC steps taken (1000 for the `arc`).
    pub iterations: usize,
    /// QP fallbacks (braking) during the run.
    pub fallbacks: usize,
    /// Samples where an applied or predicted q, q̇, q̈ left its limit (by > 1e-9).
    pub limit_violations: usize,
    /// Mean solver iterations per step.
    pub mean_solver_iterations: f64,
    /// The thesis' Table 4.2 entry for this horizon and solver; `None` (JSON null)
    /// outside M ∈ {1, 5, 10}.
    pub thesis: Option<ThesisRow>,
}

/// Weight values named in the output.
#[derive(Clone, Debug, Serialize)]
pub struct WeightValues {
    /// W: weight of the task-space velocity residual, per axis x, y, z, φ, θ, ψ (eq. 3.22).
    pub w: [f64; 6],
    /// S: joint-velocity weight, per joint.
    pub s: [f64; 6],
    /// R: joint-acceleration weight, per joint.
    pub r: [f64; 6],
    /// R_Δq̈: jerk weight on consecutive differences of q̈, per joint (eq. 3.27).
    pub r_jerk: [f64; 6],
    /// K: task-space error gain, per axis x, y, z, φ, θ, ψ (K_p, K_o).
    pub k: [f64; 6],
}

impl From<&MpcParams> for WeightValues {
    fn from(p: &MpcParams) -> Self {
        WeightValues {
            w: p.w,
            s: p.s,
            r: p.r,
            r_jerk: p.r_jerk,
            k: p.k,
        }
    }
}

/// The whole ik-bench report.
#[derive(Clone, Debug, Serialize)]
pub struct IkBenchReport {
    /// One row per plant, weight set, solver and horizon.
    pub rows: Vec<IkBenchRow>,
    /// The diagonals of each weight set by its name (`thesis`, `tuned`), at M = 5.
    pub weight_values: std::collections::BTreeMap<&'static str, WeightValues>,
    /// A one-line description of the reference tracked (the `arc`).
    pub reference: &'static str,
}

/// Result of one closed-loop tracking run.
#[derive(Clone, Debug)]
pub struct TrackingRun {
    /// Per-axis MSE over the N + 1 samples, angles wrapped [m², rad²].
    pub mse: Mse,
    /// Wall time of each MPC step, QP build and solve [µs].
    pub step_us: Vec<f64>,
    /// MPC steps that fell back to braking.
    pub fallbacks: usize,
    /// Samples where an applied or predicted q, q̇ or q̈ left its limit by more than 1e-9.
    pub limit_violations: usize,
    /// Sum of the QP solver's iterations over the run.
    pub solver_iterations: usize,
    /// Applied joint positions q(0…N).
    pub q: Vec<JointVector>,
    /// End-effector poses (0…N).
    pub poses: Vec<Vector6<f64>>,
}

/// Counts the entries of (q, q̇, q̈) outside the limits by more than 1e-9.
pub fn count_violations(
    mpc: &IkMpc,
    q: &JointVector,
    qd: &JointVector,
    qdd: Option<&JointVector>,
) -> usize {
    let (lo, hi) = mpc.position_limits();
    let (vmax, amax) = mpc.rate_limits();
    let tol = 1e-9;
    let mut n = 0;
    for k in 0..6 {
        if q[k] < lo[k] - tol || q[k] > hi[k] + tol || qd[k].abs() > vmax[k] + tol {
            n += 1;
        }
        if let Some(a) = qdd {
            if a[k].abs() > amax[k] + tol {
                n += 1;
            }
        }
    }
    n
}

/// Runs the MPC on the ideal plant along `reference` from rest at `q0` with the given obstacle
/// points (fixed over the run) and returns the tracking statistics.
pub fn track(
    chain: &Chain,
    params: MpcParams,
    solver: SolverKind,
    q0: JointVector,
    reference: &Reference,
    obstacles: &ObstaclePoints,
) -> Result<TrackingRun> {
    let mut plant = IdealPlant::at_rest(q0);
    track_on(
        chain,
        params,
        MotionLimits::default(),
        solver,
        reference,
        obstacles,
        &mut plant,
    )
}

/// [`track`] on any plant (starting from wherever the plant is), with the controller's limits.
pub fn track_on(
    chain: &Chain,
    params: MpcParams,
    limits: MotionLimits,
    solver: SolverKind,
    reference: &Reference,
    obstacles: &ObstaclePoints,
    plant: &mut dyn Plant,
) -> Result<TrackingRun> {
    let mut mpc = IkMpc::with(chain.clone(), params.clone(), limits, solver)?;
    let distances = PlannerParams::default();
    let m = params.horizon;
    let n = reference.len();
    let mut sums = Vector6::zeros();
    let mut step_us = Vec::with_capacity(n);
    let mut qdd_prev = JointVector::zeros();
    let mut violations = 0;
    let mut iters = 0;
    let mut qs = Vec::with_capacity(n);
    let mut poses = Vec::with_capacity(n);
    let mut fk = crate::robot::Fk::default();
    for k in 0..n {
        let (q, qd) = plant.measure();
        chain.fk_into(&q, &mut fk);
        let pose = fk.ee_pose();
        let e = pose_error(&reference.x[k], &pose);
        sums += e.component_mul(&e);
        violations += count_violations(&mpc, &q, &qd, None);
        qs.push(q);
        poses.push(pose);
        if k + 1 == n {
            break;
        }
        let hi = (k + 1 + m).min(n);
        let inp = MpcInput {
            q,
            qd,
            qdd_prev,
            x_d: &reference.x[k + 1..hi],
            xd_d: &reference.xd[k + 1..hi],
            obstacles,
            // Table 4.3's d̄_i and d̄_s, the planner's defaults.
            d_i: distances.d_influence,
            d_s: distances.d_security,
        };
        let out = mpc.step(&inp)?;
        violations += count_violations(&mpc, &out.q_next, &out.qd_next, Some(&out.qdd));
        for (pq, pv) in mpc.predicted_q().iter().zip(mpc.predicted_qd()) {
            violations += count_violations(&mpc, pq, pv, None);
        }
        for j in 0..m {
            let u = JointVector::from_column_slice(&mpc.solution()[6 * j..6 * j + 6]);
            violations += count_violations(&mpc, &q, &JointVector::zeros(), Some(&u));
        }
        step_us.push(out.diag.step_us);
        iters += out.diag.iterations;
        qdd_prev = out.qdd;
        plant.apply(&out, params.ts);
    }
    Ok(TrackingRun {
        mse: Mse::from_sums(&sums, n),
        step_us,
        fallbacks: mpc.counters().fallbacks,
        limit_violations: violations,
        solver_iterations: iters,
        q: qs,
        poses,
    })
}

/// The ik-bench row of one tracking run.
pub fn row(
    plant: &'static str,
    weights: &'static str,
    solver: SolverKind,
    horizon: usize,
    run: &TrackingRun,
) -> IkBenchRow {
    let total: f64 = run.step_us.iter().sum::<f64>() * 1e-6;
    let steps = run.step_us.len();
    IkBenchRow {
        plant,
        weights,
        solver: solver.name(),
        horizon,
        mse: run.mse,
        time_per_iter_us: total * 1e6 / steps.max(1) as f64,
        total_time_s: total,
        iterations: steps,
        fallbacks: run.fallbacks,
        limit_violations: run.limit_violations,
        mean_solver_iterations: run.solver_iterations as f64 / steps.max(1) as f64,
        thesis: thesis_row(horizon, solver),
    }
}

/// The `arc` reference of §4.2.2 from q(0) (FK(q(0)) to p_target and back, 2 × 5 s).
pub fn arc_reference(chain: &Chain) -> (JointVector, Reference) {
    let q0 = JointVector::from_column_slice(&Q_INIT);
    let fk = chain.fk(&q0);
    let pose = fk.ee_pose();
    let r = arc(
        fk.ee_position(),
        Vector3::from_column_slice(&P_TARGET),
        Vector3::new(pose[3], pose[4], pose[5]),
        LEG_S,
        MpcParams::default().ts,
    );
    (q0, r)
}

/// Runs every row: ideal plant × {thesis, tuned} × {active-set, clarabel} × M ∈ {1, 5, 10}.
pub fn run(chain: &Chain) -> Result<IkBenchReport> {
    run_rows(
        chain,
        &[SolverKind::ActiveSet, SolverKind::Clarabel],
        &[1, 5, 10],
    )
}

/// The rows for the given backends and horizons (both weight sets).
pub fn run_rows(
    chain: &Chain,
    solvers: &[SolverKind],
    horizons: &[usize],
) -> Result<IkBenchReport> {
    let (q0, reference) = arc_reference(chain);
    let none = ObstaclePoints::new();
    let mut rows = Vec::new();
    for (wname, wf) in [
        ("thesis", thesis_weights as fn(usize) -> MpcParams),
        ("tuned", tuned_weights),
    ] {
        for &solver in solvers {
            for &m in horizons {
                let run = track(chain, wf(m), solver, q0, &reference, &none)?;
                let total: f64 = run.step_us.iter().sum::<f64>() * 1e-6;
                let steps = run.step_us.len();
                rows.push(IkBenchRow {
                    plant: "ideal",
                    weights: wname,
                    solver: solver.name(),
                    horizon: m,
                    mse: run.mse,
                    time_per_iter_us: total * 1e6 / steps.max(1) as f64,
                    total_time_s: total,
                    iterations: steps,
                    fallbacks: run.fallbacks,
                    limit_violations: run.limit_violations,
                    mean_solver_iterations: run.solver_iterations as f64 / steps.max(1) as f64,
                    thesis: thesis_row(m, solver),
                });
            }
        }
    }
    let mut wv = std::collections::BTreeMap::new();
    wv.insert("thesis", WeightValues::from(&thesis_weights(5)));
    wv.insert("tuned", WeightValues::from(&tuned_weights(5)));
    Ok(IkBenchReport {
        rows,
        weight_values: wv,
        reference:
            "arc (docs/design.md): FK(q0) → p_target → FK(q0), 2 × 5 s minimum-jerk, 1001 samples",
    })
}

impl IkBenchReport {
    /// The human-readable table: our MSE (×1e-9) and time beside the thesis'.
    pub fn table(&self) -> String {
        let mut s = String::new();
        s.push_str("ik-bench: Table 4.2, `arc` reference (MSE ×1e-9; thesis in brackets)\n");
        s.push_str(&format!(
            "{:<7} {:<7} {:<10} {:>2} | {:>18} {:>18} {:>18} {:>18} {:>18} {:>18} | {:>16} | fb viol\n",
            "plant", "weights", "solver", "M", "x", "y", "z", "phi", "theta", "psi", "µs/iter"
        ));
        for r in &self.rows {
            let ours = r.mse.as_array();
            let th = r.thesis.map(|t| t.mse.as_array());
            s.push_str(&format!(
                "{:<7} {:<7} {:<10} {:>2} |",
                r.plant, r.weights, r.solver, r.horizon
            ));
            for (i, v) in ours.iter().enumerate() {
                let t = th.map(|t| format!("{:.4}", t[i] * 1e9)).unwrap_or_default();
                s.push_str(&format!(" {:>9} [{:>6}]", fmt_sig(v * 1e9), t));
            }
            let tt = r
                .thesis
                .map(|t| format!("{:.0}", t.time_per_iter_us))
                .unwrap_or_default();
            s.push_str(&format!(
                " | {:>7.1} [{:>6}] | {} {}\n",
                r.time_per_iter_us, tt, r.fallbacks, r.limit_violations
            ));
        }
        s
    }
}

fn fmt_sig(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.2e}")
    } else {
        format!("{v:.4}")
    }
}
