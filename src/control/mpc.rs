//! The IK-MPC of §3.4 (Algorithm 3.7): double-integrator prediction (eq. 3.5–3.21), the cost
//! J1–J4 (eq. 3.22–3.29, with the residual sign of eq. 3.22), motion limits over the horizon
//! (eq. 3.31) plus a viability bound, obstacle and self-collision velocity dampers (eq. 3.34,
//! 3.37), linearised about the previous solution shifted by one step, and solved as a QP.
//!
//! The controller sees the robot model, the measured joint state, the reference samples and the
//! obstacle *points* handed in by perception — never the true obstacle geometry. It is
//! plant-agnostic: it consumes measured q, q̇ and returns q̈(k) and the set-points q(k+1), q̇(k+1).

use std::time::Instant;

use nalgebra::{Matrix6, Vector3, Vector6};

use super::constraints::{
    link_point, viability_pieces, zeta_schedule, VelocityDamper, ViabilityPiece,
    SELF_COLLISION_PAIRS,
};
use super::qp::{MpcQp, QpSolver, QpStatus, RowKind, RowTag, SolverKind, StageRow};
use crate::params::{LinkModel, MotionLimits, MpcParams};
use crate::robot::{kinematics::wrap_angle, Chain, Fk, JointVector, N_JOINTS};
use crate::{Error, Result};

/// At most this many obstacle points per link point (the thesis hands N_obs = 4).
pub const MAX_OBSTACLE_POINTS: usize = 8;

/// Obstacle points per link (1…6): "for every link point the nearest return in each cluster".
/// Fixed capacity, `Copy`, no allocation.
#[derive(Clone, Copy, Debug)]
pub struct ObstaclePoints {
    points: [[Vector3<f64>; MAX_OBSTACLE_POINTS]; N_JOINTS],
    /// Speed at which each point may approach [m/s] (0: static; see `push_moving`).
    speeds: [[f64; MAX_OBSTACLE_POINTS]; N_JOINTS],
    /// Each point's own (d_i, d_s), for points of the boundary of unknown space (see
    /// `push_bounded`); `None`: the input's.
    bounds: [[Option<(f64, f64)>; MAX_OBSTACLE_POINTS]; N_JOINTS],
    counts: [usize; N_JOINTS],
}

impl Default for ObstaclePoints {
    fn default() -> Self {
        ObstaclePoints {
            points: [[Vector3::zeros(); MAX_OBSTACLE_POINTS]; N_JOINTS],
            speeds: [[0.0; MAX_OBSTACLE_POINTS]; N_JOINTS],
            bounds: [[None; MAX_OBSTACLE_POINTS]; N_JOINTS],
            counts: [0; N_JOINTS],
        }
    }
}

impl ObstaclePoints {
    /// No obstacle points.
    pub fn new() -> Self {
        Self::default()
    }
    /// Removes all points.
    pub fn clear(&mut self) {
        self.counts = [0; N_JOINTS];
    }
    /// Adds an obstacle point for link `link` (1…6).
    pub fn push(&mut self, link: usize, p: Vector3<f64>) -> Result<()> {
        self.push_moving(link, p, 0.0)
    }
    /// Adds an obstacle point for link `link` (1…6) that may approach at up to `speed` [m/s]
    /// (its dampers assume so).
    pub fn push_moving(&mut self, link: usize, p: Vector3<f64>, speed: f64) -> Result<()> {
        self.push_with(link, p, speed, None)
    }
    /// Adds a static point for link `link` (1…6) with its own influence and security distances
    /// (the boundary of unknown space: the body must not enter it, but need not keep an
    /// obstacle's distance from it).
    pub fn push_bounded(&mut self, link: usize, p: Vector3<f64>, d_i: f64, d_s: f64) -> Result<()> {
        if !(d_s.is_finite() && d_s >= 0.0 && d_i.is_finite() && d_i > d_s) {
            return Err(Error::invalid(
                "obstacle point distances",
                format!("need 0 ≤ d_s < d_i, got d_s = {d_s}, d_i = {d_i}"),
            ));
        }
        self.push_with(link, p, 0.0, Some((d_i, d_s)))
    }
    fn push_with(
        &mut self,
        link: usize,
        p: Vector3<f64>,
        speed: f64,
        bounds: Option<(f64, f64)>,
    ) -> Result<()> {
        if !(speed.is_finite() && speed >= 0.0) {
            return Err(Error::invalid(
                "obstacle speed",
                format!("{speed} must be a finite speed ≥ 0"),
            ));
        }
        if !(1..=N_JOINTS).contains(&link) {
            return Err(Error::invalid(
                "obstacle link",
                format!("{link} is not in 1..=6"),
            ));
        }
        if !p.iter().all(|v| v.is_finite()) {
            return Err(Error::invalid(
                "obstacle point",
                format!("{p:?} is not finite"),
            ));
        }
        let c = &mut self.counts[link - 1];
        if *c >= MAX_OBSTACLE_POINTS {
            return Err(Error::invalid(
                "obstacle points",
                format!("more than {MAX_OBSTACLE_POINTS} points for link {link}"),
            ));
        }
        self.points[link - 1][*c] = p;
        self.speeds[link - 1][*c] = speed;
        self.bounds[link - 1][*c] = bounds;
        *c += 1;
        Ok(())
    }
    /// The points of link `link` (1…6).
    pub fn get(&self, link: usize) -> &[Vector3<f64>] {
        &self.points[link - 1][..self.counts[link - 1]]
    }
    /// The approach speeds of the points of link `link` (1…6), in the order of [`Self::get`].
    pub fn speeds(&self, link: usize) -> &[f64] {
        &self.speeds[link - 1][..self.counts[link - 1]]
    }
    /// The own (d_i, d_s) of the points of link `link` (1…6), in the order of [`Self::get`].
    pub fn bounds(&self, link: usize) -> &[Option<(f64, f64)>] {
        &self.bounds[link - 1][..self.counts[link - 1]]
    }
    /// Gives every point of link `link` (1…6) that has no own distances these (d_i, d_s)
    /// (see [`Self::push_bounded`]).
    pub fn bound_link(&mut self, link: usize, d_i: f64, d_s: f64) -> Result<()> {
        let valid = (1..=N_JOINTS).contains(&link)
            && d_s.is_finite()
            && d_s >= 0.0
            && d_i.is_finite()
            && d_i > d_s;
        if !valid {
            return Err(Error::invalid(
                "obstacle point distances",
                format!("link {link}: need 0 ≤ d_s < d_i, got d_s = {d_s}, d_i = {d_i}"),
            ));
        }
        for b in &mut self.bounds[link - 1][..self.counts[link - 1]] {
            b.get_or_insert((d_i, d_s));
        }
        Ok(())
    }
    /// Whether link `link` (1…6) has room for another point.
    pub fn has_room(&self, link: usize) -> bool {
        (1..=N_JOINTS).contains(&link) && self.counts[link - 1] < MAX_OBSTACLE_POINTS
    }
    /// Total number of points.
    pub fn len(&self) -> usize {
        self.counts.iter().sum()
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What one MPC step consumes.
#[derive(Clone, Copy, Debug)]
pub struct MpcInput<'a> {
    /// Measured joint position q(k).
    pub q: JointVector,
    /// Measured joint velocity q̇(k).
    pub qd: JointVector,
    /// The previously applied input q̈(k−1) (for the first jerk difference, eq. 3.27).
    pub qdd_prev: JointVector,
    /// Reference poses x_d(k+1), x_d(k+2), … ([p; ZYZ]); at least one, the last is held when
    /// fewer than M are given.
    pub x_d: &'a [Vector6<f64>],
    /// Reference velocities ẋ_d(k+1), … (same length as `x_d`).
    pub xd_d: &'a [Vector6<f64>],
    /// Obstacle points per link.
    pub obstacles: &'a ObstaclePoints,
    /// Influence distance d_i \[m\].
    pub d_i: f64,
    /// Security distance d_s \[m\] (< d_i).
    pub d_s: f64,
}

/// Closest points of two primitives on non-adjacent bodies, each in its own body frame (0 = base …
/// 6), for the body self-collision dampers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelfWitness {
    /// The first body (0 = base … 6).
    pub body_a: usize,
    /// Its closest point in its own body frame [m].
    pub local_a: Vector3<f64>,
    /// The second body.
    pub body_b: usize,
    /// Its closest point in its own body frame [m].
    pub local_b: Vector3<f64>,
}

impl SelfWitness {
    /// Its two points in the world at the body poses `bodies` (a, then b).
    pub fn points(
        &self,
        bodies: &[crate::robot::Iso; N_JOINTS + 1],
    ) -> (Vector3<f64>, Vector3<f64>) {
        (
            (bodies[self.body_a] * nalgebra::Point3::from(self.local_a)).coords,
            (bodies[self.body_b] * nalgebra::Point3::from(self.local_b)).coords,
        )
    }
}

/// [`SELF_COLLISION_PAIRS`] as body-fixed points: the origin of frame k is fixed to body k, so
/// its coordinates in body k's frame are the same at every configuration.
fn origin_pairs(chain: &Chain) -> [SelfWitness; SELF_COLLISION_PAIRS.len()] {
    let fk = chain.fk(&JointVector::zeros());
    let local = |k: usize| {
        fk.bodies[k]
            .inverse_transform_point(&nalgebra::Point3::from(fk.frame_origin(k)))
            .coords
    };
    SELF_COLLISION_PAIRS.map(|(a, b)| SelfWitness {
        body_a: a,
        local_a: local(a),
        body_b: b,
        local_b: local(b),
    })
}

/// Diagnostics of one step.
#[derive(Clone, Copy, Debug)]
pub struct MpcDiagnostics {
    /// QP build time \[µs\].
    pub build_us: f64,
    /// Solve time \[µs\].
    pub solve_us: f64,
    /// Build + solve + bookkeeping \[µs\].
    pub step_us: f64,
    /// Solver iterations.
    pub iterations: usize,
    /// Solver status.
    pub status: QpStatus,
    /// Whether the braking fallback was applied instead of the QP solution.
    pub fallback: bool,
    /// Whether damper rows had to be relaxed to what braking achieves before the QP solved.
    pub relaxed: bool,
    /// Whether the rows of the boundary of unknown space were lifted, with a point seen moving
    /// in, before the QP solved (see `IkMpc::lift_unknown_rows`).
    pub yielded_unknown: bool,
    /// Active rows at the solution.
    pub active: usize,
    /// Inequality rows written (after removing rows the acceleration bounds make redundant).
    pub rows: usize,
    /// Obstacle damper rows written.
    pub obstacle_rows: usize,
    /// Self-collision damper rows written.
    pub self_rows: usize,
    /// Rows dropped because no input can change them while they are violated (e.g. a damper on
    /// link point 1, which does not move).
    pub unreachable_rows: usize,
    /// Smallest distance link point ↔ obstacle point at the current configuration \[m\]
    /// (∞ without points).
    pub min_obstacle_distance: f64,
}

/// What one MPC step returns.
#[derive(Clone, Copy, Debug)]
pub struct MpcOutput {
    /// The input q̈(k) = u(0|k).
    pub qdd: JointVector,
    /// Set-point q(k+1) = A₀ z(k) + B₀ u(k) (eq. 3.7).
    pub q_next: JointVector,
    /// Set-point q̇(k+1) = A₁ z(k) + B₁ u(k).
    pub qd_next: JointVector,
    /// What the step did: timings, solver status, rows, fallback.
    pub diag: MpcDiagnostics,
}

/// Counters over the controller's lifetime.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MpcCounters {
    /// MPC steps taken.
    pub steps: usize,
    /// Steps whose QP failed and fell back to braking (counted in `summary.json`'s
    /// `qp_failures`).
    pub fallbacks: usize,
    /// Steps whose damper rows were relaxed (see [`MpcDiagnostics::relaxed`]).
    pub relaxed: usize,
    /// Steps that lifted the boundary of unknown space (see [`MpcDiagnostics::yielded_unknown`]).
    pub yielded_unknown: usize,
}

/// One step of the ideal double integrator (eq. 3.5): q⁺ = q + T q̇ + ½T² u, q̇⁺ = q̇ + T u.
pub fn double_integrator(
    q: &JointVector,
    qd: &JointVector,
    u: &JointVector,
    ts: f64,
) -> (JointVector, JointVector) {
    (q + qd * ts + u * (0.5 * ts * ts), qd + u * ts)
}

/// Coefficient of u_j in q_s (eq. 3.20, Λ_U): T²(s − j − ½) for j < s, else 0.
pub fn lambda_u(s: usize, j: usize, ts: f64) -> f64 {
    if j < s {
        ts * ts * (s as f64 - j as f64 - 0.5)
    } else {
        0.0
    }
}

/// Coefficient of u_j in q̇_s (eq. 3.21, Φ_U): T for j < s, else 0.
pub fn phi_u(s: usize, j: usize, ts: f64) -> f64 {
    if j < s {
        ts
    } else {
        0.0
    }
}

/// Task-space error e = x_d − x_e with wrapped angle differences (eq. 3.23; docs/design.md, "How we read the thesis").
pub fn pose_error(x_d: &Vector6<f64>, x_e: &Vector6<f64>) -> Vector6<f64> {
    let mut e = x_d - x_e;
    for k in 3..6 {
        e[k] = wrap_angle(e[k]);
    }
    e
}

/// Braking input within the acceleration limits: u = clamp(−q̇/T, −a, a).
pub fn braking_input(qd: &JointVector, qdd_max: &JointVector, ts: f64) -> JointVector {
    JointVector::from_fn(|k, _| (-qd[k] / ts).clamp(-qdd_max[k], qdd_max[k]))
}

/// The IK-MPC controller with its caches.
pub struct IkMpc {
    chain: Chain,
    /// Body-fixed witness points of nearby non-adjacent body pairs, set before each step when
    /// `params.self_bodies` is on (see [`IkMpc::set_self_witnesses`]).
    self_witnesses: Vec<SelfWitness>,
    /// Joint-space reference (q_d, q̇_d) over the horizon for the next step, empty for the pose
    /// reference (see [`IkMpc::set_joint_reference`]).
    joint_ref: Vec<(JointVector, JointVector)>,
    /// Per row, how far the braking sequence exceeds its bound (0 where it does not, or where
    /// the row may not be relaxed): the elastic QP's relaxation column.
    relax_buf: Vec<f64>,
    /// The elastic share λ of the last step (0: no relaxation; 1 with a fallback).
    share: f64,
    /// The elastic QP's own solution and right-hand sides while the share is rounded up
    /// ([`IkMpc::round_share_up`]).
    u_elastic: Vec<f64>,
    b_elastic: Vec<f64>,
    /// The thesis' self-collision pairs of joint-frame origins as body-fixed points.
    origin_pairs: [SelfWitness; SELF_COLLISION_PAIRS.len()],
    params: MpcParams,
    qmin: JointVector,
    qmax: JointVector,
    vmax: JointVector,
    amax: JointVector,
    solver: Box<dyn QpSolver>,
    solver_kind: SolverKind,
    qp: MpcQp,
    fk: Vec<Fk>,
    q_hat: Vec<JointVector>,
    v_hat: Vec<JointVector>,
    u_prev_sol: Vec<f64>,
    u_lin: Vec<f64>,
    u_sol: Vec<f64>,
    have_prev: bool,
    pred_q: Vec<JointVector>,
    pred_v: Vec<JointVector>,
    pieces: Vec<Vec<ViabilityPiece>>,
    row_buf: Vec<f64>,
    counters: MpcCounters,
    sp_suffix: Vec<Matrix6<f64>>,
    g_suffix: Vec<Vector6<f64>>,
}

impl IkMpc {
    /// A controller for `chain` with `params`, the active-set backend and the motion limits of
    /// Table 1.1.
    pub fn new(chain: Chain, params: MpcParams) -> Result<Self> {
        Self::with(
            chain,
            params,
            MotionLimits::default(),
            SolverKind::ActiveSet,
        )
    }

    /// A controller with explicit limits and backend.
    pub fn with(
        chain: Chain,
        params: MpcParams,
        limits: MotionLimits,
        solver: SolverKind,
    ) -> Result<Self> {
        params.validate()?;
        for k in 0..N_JOINTS {
            if !(limits.qd_max[k].is_finite() && limits.qd_max[k] > 0.0) {
                return Err(Error::invalid(
                    "limits.qd_max",
                    format!("{} must be > 0", limits.qd_max[k]),
                ));
            }
            if !(limits.qdd_max[k].is_finite() && limits.qdd_max[k] > 0.0) {
                return Err(Error::invalid(
                    "limits.qdd_max",
                    format!("{} must be > 0", limits.qdd_max[k]),
                ));
            }
        }
        let (lo, hi) = chain.position_limits();
        let m = params.horizon;
        let n = 6 * m;
        let vmax = JointVector::from_column_slice(&limits.qd_max);
        let amax = JointVector::from_column_slice(&limits.qdd_max);
        let mut pieces = Vec::new();
        for k in 0..N_JOINTS {
            let mut p = Vec::new();
            viability_pieces(vmax[k], amax[k], params.viability_pieces, &mut p);
            pieces.push(p);
        }
        let mut boxed = solver.build();
        if let SolverKind::ActiveSet = solver {
            let mut a = super::qp::ActiveSet::new();
            a.max_iterations = params.max_iterations;
            boxed = Box::new(a);
        }
        // Every row the build can write: limits and viability, dampers, self-collision pairs.
        let max_rows = m
            * (N_JOINTS * (4 + 2 * params.viability_pieces)
                + N_JOINTS * MAX_OBSTACLE_POINTS
                + SELF_COLLISION_PAIRS.len());
        // One variable more for an elastic QP's share.
        boxed.reserve(n + 1, max_rows);
        let mut qp = MpcQp {
            horizon: m,
            ts: params.ts,
            n,
            ..Default::default()
        };
        qp.reserve(m, max_rows);
        let origin_pairs = origin_pairs(&chain);
        Ok(IkMpc {
            chain,
            self_witnesses: Vec::with_capacity(64),
            joint_ref: Vec::with_capacity(16),
            relax_buf: Vec::with_capacity(max_rows),
            share: 0.0,
            u_elastic: Vec::with_capacity(n + 1),
            b_elastic: Vec::with_capacity(max_rows),
            origin_pairs,
            qmin: JointVector::from_column_slice(&lo),
            qmax: JointVector::from_column_slice(&hi),
            vmax,
            amax,
            solver: boxed,
            solver_kind: solver,
            qp,
            fk: vec![Fk::default(); m + 1],
            q_hat: vec![JointVector::zeros(); m + 1],
            v_hat: vec![JointVector::zeros(); m + 1],
            u_prev_sol: vec![0.0; n],
            u_lin: vec![0.0; n],
            u_sol: Vec::with_capacity(n + 1),
            have_prev: false,
            pred_q: vec![JointVector::zeros(); m],
            pred_v: vec![JointVector::zeros(); m],
            pieces,
            row_buf: vec![0.0; n],
            counters: MpcCounters::default(),
            sp_suffix: vec![Matrix6::zeros(); m + 2],
            g_suffix: vec![Vector6::zeros(); m + 2],
            params,
        })
    }

    /// The closest points of nearby non-adjacent bodies at the measured configuration, for the
    /// self-collision dampers of the next [`IkMpc::step`] when `params.self_bodies` is on.
    pub fn set_self_witnesses(&mut self, w: &[SelfWitness]) {
        self.self_witnesses.clear();
        self.self_witnesses.extend_from_slice(w);
    }

    /// A joint-space reference (q_d, q̇_d)(k+1), … for the next [`IkMpc::step`] instead of the
    /// pose reference of its input (beyond the thesis: the planner's reconfigurations are joint
    /// motions, whose pose reference passes near wrist singularities where tracking the pose
    /// asks for joint rates without bound). The stage residual becomes
    /// q̇ − (q̇_d + K_q (q_d − q̂)) with weight `joint_w`; the last entry is held when fewer than
    /// M are given; an empty slice restores the pose reference.
    pub fn set_joint_reference(&mut self, r: &[(JointVector, JointVector)]) {
        self.joint_ref.clear();
        self.joint_ref.extend_from_slice(r);
    }

    /// The parameters.
    pub fn params(&self) -> &MpcParams {
        &self.params
    }
    /// The backend in use.
    pub fn solver_kind(&self) -> SolverKind {
        self.solver_kind
    }
    /// Steps and fallbacks so far.
    pub fn counters(&self) -> MpcCounters {
        self.counters
    }
    /// The QP of the last step (after [`IkMpc::build`] or [`IkMpc::step`]).
    pub fn qp(&self) -> &MpcQp {
        &self.qp
    }
    /// Predicted q(k+1…k+M) of the last step's solution (or of the fallback).
    pub fn predicted_q(&self) -> &[JointVector] {
        &self.pred_q
    }
    /// Predicted q̇(k+1…k+M).
    pub fn predicted_qd(&self) -> &[JointVector] {
        &self.pred_v
    }
    /// The linearisation point of the last build: q̂(k…k+M) from the previous solution shifted.
    pub fn linearization(&self) -> &[JointVector] {
        &self.q_hat
    }
    /// The last solution U (6M).
    pub fn solution(&self) -> &[f64] {
        &self.u_prev_sol
    }
    /// Per row of the last step's QP, how far the braking sequence exceeded its bound where
    /// the row may be relaxed (0 elsewhere): the elastic QP's relaxation column (all zeros
    /// when braking met every row; empty when `relax_dampers` is off).
    pub fn relaxation(&self) -> &[f64] {
        &self.relax_buf
    }
    /// The elastic share λ of the last step's relaxation ([`MpcQp::make_elastic`]): 0 when the
    /// QP held unrelaxed, 1 when the step fell back to braking from an elastic QP.
    pub fn relaxation_share(&self) -> f64 {
        self.share
    }
    /// Position limits (lower, upper).
    pub fn position_limits(&self) -> (JointVector, JointVector) {
        (self.qmin, self.qmax)
    }
    /// Velocity and acceleration limits.
    pub fn rate_limits(&self) -> (JointVector, JointVector) {
        (self.vmax, self.amax)
    }
    /// Forgets only the solver's warm start (the linearisation still uses the previous solution).
    pub fn reset_warm_start(&mut self) {
        self.solver.reset();
    }
    /// Forgets the previous solution and the solver's warm start.
    pub fn reset(&mut self) {
        self.have_prev = false;
        self.solver.reset();
    }

    fn check_input(&self, inp: &MpcInput) -> Result<()> {
        let finite = |v: &JointVector| v.iter().all(|x| x.is_finite());
        if !finite(&inp.q) {
            return Err(Error::invalid(
                "mpc input q",
                format!("{:?} is not finite", inp.q.as_slice()),
            ));
        }
        if !finite(&inp.qd) {
            return Err(Error::invalid(
                "mpc input qd",
                format!("{:?} is not finite", inp.qd.as_slice()),
            ));
        }
        if !finite(&inp.qdd_prev) {
            return Err(Error::invalid(
                "mpc input qdd_prev",
                "not finite".to_string(),
            ));
        }
        if inp.x_d.is_empty() || inp.x_d.len() != inp.xd_d.len() {
            return Err(Error::invalid(
                "mpc reference",
                format!(
                    "{} poses and {} velocities (need ≥ 1 of each, equal counts)",
                    inp.x_d.len(),
                    inp.xd_d.len()
                ),
            ));
        }
        if inp
            .x_d
            .iter()
            .chain(inp.xd_d)
            .any(|v| !v.iter().all(|x| x.is_finite()))
        {
            return Err(Error::invalid(
                "mpc reference",
                "a sample is not finite".to_string(),
            ));
        }
        if !(inp.d_s.is_finite() && inp.d_s >= 0.0 && inp.d_i.is_finite() && inp.d_i > inp.d_s) {
            return Err(Error::invalid(
                "mpc distances",
                format!(
                    "need 0 ≤ d_s < d_i, got d_s = {}, d_i = {}",
                    inp.d_s, inp.d_i
                ),
            ));
        }
        Ok(())
    }

    /// Builds the QP of one step into [`IkMpc::qp`] (Algorithm 3.7 lines 1–4), stage by stage:
    /// the linearisation point, the stage cost, the condensed objective, the input bounds, the
    /// limit and viability rows, then per predicted step the obstacle dampers and the
    /// self-collision dampers with their braking bound. Public for tests and benchmarks;
    /// [`IkMpc::step`] calls it.
    pub fn build(&mut self, inp: &MpcInput) -> Result<MpcDiagnostics> {
        self.check_input(inp)?;
        self.linearize(inp);
        self.stage_cost(inp);
        self.condense(inp);
        self.input_bounds();
        let mut diag = self.clear_rows();
        let mut rb = std::mem::take(&mut self.row_buf);
        self.limit_rows(inp, &mut rb, &mut diag);
        self.min_obstacle_distance(inp, &mut diag);
        for s in 1..=self.params.horizon {
            self.obstacle_dampers(inp, s, &mut rb, &mut diag);
            self.self_collision_dampers(inp, s, &mut rb, &mut diag);
        }
        self.row_buf = rb;
        diag.rows = self.qp.b.len();
        Ok(diag)
    }

    /// The linearisation point q̂(k…k+M): the previous solution shifted by one step (last input
    /// repeated), integrated from the measured state, with its kinematics.
    fn linearize(&mut self, inp: &MpcInput) {
        let m = self.params.horizon;
        let ts = self.params.ts;
        for j in 0..m {
            for k in 0..6 {
                let v = if self.have_prev {
                    self.u_prev_sol[6 * (j + 1).min(m - 1) + k]
                } else {
                    inp.qdd_prev[k]
                };
                self.u_lin[6 * j + k] = v.clamp(-self.amax[k], self.amax[k]);
            }
        }
        self.q_hat[0] = inp.q;
        self.v_hat[0] = inp.qd;
        for s in 1..=m {
            let u = JointVector::from_column_slice(&self.u_lin[6 * (s - 1)..6 * s]);
            let (qn, vn) = double_integrator(&self.q_hat[s - 1], &self.v_hat[s - 1], &u, ts);
            self.q_hat[s] = qn;
            self.v_hat[s] = vn;
        }
        for s in 0..=m {
            self.chain.fk_into(&self.q_hat[s], &mut self.fk[s]);
        }
    }

    /// The stage cost (eq. 3.22–3.26) at every predicted step, from the pose reference or the
    /// joint reference.
    fn stage_cost(&mut self, inp: &MpcInput) {
        let m = self.params.horizon;
        let n = 6 * m;
        let ts = self.params.ts;
        let p = &self.params;
        // Stage cost (eq. 3.22–3.26): ½ q̇ᵀ P q̇ + gᵀ q̇ with P = 2(J_Aᵀ W J_A + S), g = −2 J_Aᵀ W r₀,
        // r₀ = ẋ_d + K e (the U-independent part of the residual of eq. 3.22).
        let qp = &mut self.qp;
        qp.horizon = m;
        qp.ts = ts;
        qp.n = n;
        qp.q0 = inp.q;
        qp.v0 = inp.qd;
        qp.u_prev = inp.qdd_prev;
        qp.elastic = false;
        qp.relax.clear();
        qp.stage_p.clear();
        qp.stage_g.clear();
        let w = Vector6::from_column_slice(&p.w);
        let kk = Vector6::from_column_slice(&p.k);
        let sv = Vector6::from_column_slice(&p.s);
        for s in 1..=m {
            if !self.joint_ref.is_empty() {
                let (q_d, qd_d) = &self.joint_ref[(s - 1).min(self.joint_ref.len() - 1)];
                let r0 = qd_d + (q_d - self.q_hat[s]) * p.joint_k;
                let mut pm = Matrix6::identity() * p.joint_w;
                for k in 0..6 {
                    pm[(k, k)] += sv[k];
                }
                pm *= 2.0;
                qp.stage_p.push(pm);
                qp.stage_g.push(-2.0 * p.joint_w * r0);
                continue;
            }
            let idx = (s - 1).min(inp.x_d.len() - 1);
            let fk = &self.fk[s];
            let xe = fk.ee_pose();
            let e = pose_error(&inp.x_d[idx], &xe);
            let r0 = inp.xd_d[idx] + kk.component_mul(&e);
            let (ja, wv) = match fk.analytical_jacobian() {
                Some(ja) => (ja, w),
                None => {
                    // ZYZ singularity: track position only at this step.
                    let mut wv = w;
                    wv.fixed_rows_mut::<3>(3).fill(0.0);
                    (fk.jacobian(), wv)
                }
            };
            let wja = Matrix6::from_fn(|r, c| wv[r] * ja[(r, c)]);
            let mut pm = ja.transpose() * wja;
            for k in 0..6 {
                pm[(k, k)] += sv[k];
            }
            pm *= 2.0;
            let g = -2.0 * (wja.transpose() * r0);
            qp.stage_p.push(pm);
            qp.stage_g.push(g);
        }
        qp.r_u = Vector6::from_column_slice(&p.r) * 2.0;
        qp.r_du = Vector6::from_column_slice(&p.r_jerk) * 2.0;
    }

    /// The condensed objective H, c (eq. 3.29), normalised to a largest diagonal of 1.
    fn condense(&mut self, inp: &MpcInput) {
        let m = self.params.horizon;
        let n = 6 * m;
        let ts = self.params.ts;
        let qp = &mut self.qp;
        // Condensed H and c (eq. 3.29) from suffix sums: q̇_s = q̇₀ + T Σ_{j<s} u_j.
        self.sp_suffix[m + 1] = Matrix6::zeros();
        self.g_suffix[m + 1] = Vector6::zeros();
        for s in (1..=m).rev() {
            self.sp_suffix[s] = self.sp_suffix[s + 1] + qp.stage_p[s - 1];
            self.g_suffix[s] =
                self.g_suffix[s + 1] + qp.stage_p[s - 1] * inp.qd + qp.stage_g[s - 1];
        }
        qp.h.clear();
        qp.h.resize(n * n, 0.0);
        qp.c.clear();
        qp.c.resize(n, 0.0);
        let t2 = ts * ts;
        for bi in 0..m {
            for bj in 0..m {
                let blk = &self.sp_suffix[bi.max(bj) + 1];
                for r in 0..6 {
                    for c in 0..6 {
                        qp.h[(6 * bi + r) * n + 6 * bj + c] = t2 * blk[(r, c)];
                    }
                }
            }
            for k in 0..6 {
                let d = 6 * bi + k;
                let extra = if bi + 1 < m { qp.r_du[k] } else { 0.0 };
                qp.h[d * n + d] += qp.r_u[k] + qp.r_du[k] + extra;
                if bi + 1 < m {
                    qp.h[d * n + d + 6] -= qp.r_du[k];
                    qp.h[(d + 6) * n + d] -= qp.r_du[k];
                }
                qp.c[d] = ts * self.g_suffix[bi + 1][k];
            }
        }
        for k in 0..6 {
            qp.c[k] -= qp.r_du[k] * qp.u_prev[k];
        }
        // Normalise: largest diagonal of H = 1.
        let hmax = (0..n).map(|i| qp.h[i * n + i]).fold(0.0f64, f64::max);
        let scale = if hmax.is_finite() && hmax > 0.0 {
            1.0 / hmax
        } else {
            1.0
        };
        qp.scale = scale;
        qp.h.iter_mut().for_each(|v| *v *= scale);
        qp.c.iter_mut().for_each(|v| *v *= scale);
        qp.stage_p.iter_mut().for_each(|v| *v *= scale);
        qp.stage_g.iter_mut().for_each(|v| *v *= scale);
        qp.r_u *= scale;
        qp.r_du *= scale;
    }

    /// The bounds on U (the acceleration rows of eq. 3.31).
    fn input_bounds(&mut self) {
        let qp = &mut self.qp;
        qp.lb.clear();
        qp.ub.clear();
        for _ in 0..self.params.horizon {
            for k in 0..6 {
                qp.lb.push(-self.amax[k]);
                qp.ub.push(self.amax[k]);
            }
        }
    }

    /// Empties the inequality rows; the diagnostics the row stages fill in.
    fn clear_rows(&mut self) -> MpcDiagnostics {
        let qp = &mut self.qp;
        qp.a.clear();
        qp.b.clear();
        qp.tags.clear();
        qp.stage_rows.clear();
        MpcDiagnostics {
            build_us: 0.0,
            solve_us: 0.0,
            step_us: 0.0,
            iterations: 0,
            status: QpStatus::Solved,
            fallback: false,
            relaxed: false,
            yielded_unknown: false,
            active: 0,
            rows: 0,
            obstacle_rows: 0,
            self_rows: 0,
            unreachable_rows: 0,
            min_obstacle_distance: f64::INFINITY,
        }
    }

    /// The position, velocity and viability rows (eq. 3.31 and the braking bound of the
    /// position limits), each written only where the acceleration bounds can reach it.
    fn limit_rows(&mut self, inp: &MpcInput, rb: &mut [f64], diag: &mut MpcDiagnostics) {
        let m = self.params.horizon;
        let ts = self.params.ts;
        let t2 = ts * ts;
        let qp = &mut self.qp;
        let e = |k: usize| Vector6::from_fn(|r, _| if r == k { 1.0 } else { 0.0 });
        let z6 = Vector6::zeros();
        let margin = self.params.viability_margin;
        for s in 1..=m {
            let sf = s as f64;
            for k in 0..6 {
                // Ranges the acceleration bounds allow at step s: q_s ∈ qc ± rq, q̇_s ∈ vc ± rv.
                // A limit row whose worst case stays inside is redundant and skipped here
                // (the same test push_row applies, without building the row).
                let a = self.amax[k];
                let (qc, rq) = (inp.q[k] + sf * ts * inp.qd[k], 0.5 * a * t2 * sf * sf);
                let (vc, rv) = (inp.qd[k], a * ts * sf);
                let ek = e(k);
                let mut push = |kind,
                                a,
                                b,
                                alpha: Vector6<f64>,
                                beta: Vector6<f64>,
                                rhs: f64,
                                d: &mut MpcDiagnostics| {
                    push_row(
                        qp,
                        rb,
                        &self.amax,
                        StageRow {
                            step: s,
                            alpha,
                            beta,
                            rhs,
                        },
                        RowTag::new(kind, a, b, s),
                        d,
                    );
                };
                if qc + rq > self.qmax[k] - 1e-9 {
                    push(RowKind::PositionUpper, k, 0, ek, z6, self.qmax[k], diag);
                }
                if -qc + rq > -self.qmin[k] - 1e-9 {
                    push(RowKind::PositionLower, k, 0, -ek, z6, -self.qmin[k], diag);
                }
                if vc + rv > self.vmax[k] - 1e-9 {
                    push(RowKind::VelocityUpper, k, 0, z6, ek, self.vmax[k], diag);
                }
                if -vc + rv > self.vmax[k] - 1e-9 {
                    push(RowKind::VelocityLower, k, 0, z6, -ek, self.vmax[k], diag);
                }
                for (pi, pc) in self.pieces[k].iter().enumerate() {
                    // q + c v ≤ q_max − margin − offset;  −q − c v ≤ −q_min − margin − offset
                    let reach = rq + pc.slope * rv;
                    let up = self.qmax[k] - margin - pc.offset;
                    if qc + pc.slope * vc + reach > up - 1e-9 {
                        push(RowKind::ViabilityUpper, k, pi, ek, ek * pc.slope, up, diag);
                    }
                    let lo = -self.qmin[k] - margin - pc.offset;
                    if -qc - pc.slope * vc + reach > lo - 1e-9 {
                        push(
                            RowKind::ViabilityLower,
                            k,
                            pi,
                            -ek,
                            -ek * pc.slope,
                            lo,
                            diag,
                        );
                    }
                }
            }
        }
    }

    /// The nearest obstacle point to its link at the measured configuration (diagnostics).
    fn min_obstacle_distance(&self, inp: &MpcInput, diag: &mut MpcDiagnostics) {
        let p = &self.params;
        let segments = p.link_model == LinkModel::Segments;
        for link in 1..=N_JOINTS {
            let bounds = inp.obstacles.bounds(link);
            for (o, b) in inp.obstacles.get(link).iter().zip(bounds) {
                if b.is_some() {
                    continue; // the boundary of unknown space is not an obstacle
                }
                let (pt, _) = link_point(&self.fk[0], link, o, segments);
                diag.min_obstacle_distance = diag.min_obstacle_distance.min((pt - o).norm());
            }
        }
    }

    /// The obstacle velocity dampers (eq. 3.34) of predicted step `s`, escape-limited, for
    /// every link and its obstacle points; points seen moving in grow towards the link at their
    /// assumed speed.
    fn obstacle_dampers(
        &mut self,
        inp: &MpcInput,
        s: usize,
        rb: &mut [f64],
        diag: &mut MpcDiagnostics,
    ) {
        let (m, ts, p) = (self.params.horizon, self.params.ts, &self.params);
        let qp = &mut self.qp;
        let segments = p.link_model == LinkModel::Segments;
        let fk = &self.fk[s];
        let zeta = zeta_schedule(p.zeta_init, p.zeta_end, s, m);
        for link in 1..=N_JOINTS {
            // Points seen moving in (speed-and-separation style): by predicted step s such a
            // point may have come `grow` closer, and it may keep approaching at its
            // assumed speed, which the link must outrun (0 for static points).
            let speeds = inp.obstacles.speeds(link);
            let bounds = inp.obstacles.bounds(link);
            for (j, o) in inp.obstacles.get(link).iter().enumerate() {
                let speed = speeds[j];
                let grow = speed * s as f64 * ts;
                let (d_i, d_s) = bounds[j].unwrap_or((inp.d_i, inp.d_s));
                let (pt, jac) = link_point(fk, link, o, segments);
                if let Some(mut vd) =
                    VelocityDamper::new(&pt, o, &jac, zeta, d_i + grow, d_s + grow)
                {
                    vd.rhs -= speed;
                    // Escapes from moving points build up from the current velocity; for
                    // static ones the bound from rest stays (from the velocity for every
                    // point, cluttered 0..100 gave 92 with 18 contact steps against 96, 0).
                    let vd = if speeds[j] > 0.0 {
                        vd.escape_limited_from(s, ts, &self.amax, p.escape_share, &inp.qd)
                    } else {
                        vd.escape_limited(s, ts, &self.amax, p.escape_share)
                    };
                    let tag = RowTag::new(RowKind::Obstacle, link, j, s);
                    diag.obstacle_rows += push_damper(qp, rb, &self.amax, s, &vd, tag, diag);
                }
            }
        }
    }

    /// The self-collision dampers of predicted step `s` (the body pairs' closest points, or the
    /// thesis' joint-origin pairs), with the braking bound at the horizon's end.
    fn self_collision_dampers(
        &mut self,
        inp: &MpcInput,
        s: usize,
        rb: &mut [f64],
        diag: &mut MpcDiagnostics,
    ) {
        let (m, ts, p) = (self.params.horizon, self.params.ts, &self.params);
        let qp = &mut self.qp;
        let fk = &self.fk[s];
        // Both models are pairs of points fixed to two bodies: the closest points of
        // nearby non-adjacent bodies (`self_bodies`), or the thesis' six pairs of joint
        // origins, with their own distances.
        let (pairs, d_i, d_s) = if p.self_bodies {
            (&self.self_witnesses[..], p.self_body_d_i, p.self_body_d_s)
        } else {
            (&self.origin_pairs[..], p.self_d_i, p.self_d_s)
        };
        let zs = zeta_schedule(p.zeta_init, p.zeta_end, s, m);
        for (pi, w) in pairs.iter().enumerate() {
            let (pa, pb) = w.points(&fk.bodies);
            // The first predicted step of a pair of surfaces: the distance along the pair's
            // measured normal (`VelocityDamper::held_distance`); the row that bounds the
            // applied input reads the approach as it is. Later steps, and the thesis' origin
            // pairs (points), use |pa − pb| and its own normal (held there too, the self rows
            // bound earlier, and a mover's sphere found the folded arm with less room:
            // docs/experiments.md).
            let dn = if s == 1 && p.self_bodies {
                let (pa0, pb0) = w.points(&self.fk[0].bodies);
                VelocityDamper::held_distance(&pa, &pb, (&pa0, &pb0))
            } else {
                VelocityDamper::separation(&pa, &pb)
            };
            let Some((d, normal)) = dn else {
                continue;
            };
            // The braking bound as a terminal constraint: the last predicted step must
            // leave each pair able to stop before d_s (on every step, the bound made
            // the QP chatter, and the `dynamic` box at 0.2 m/s hit the flange).
            let brake = if p.self_bodies && s == m {
                p.self_brake_share
            } else {
                0.0
            };
            // Pairs witnessed only for the bound need no row before the last step.
            let reach_d = if brake > 0.0 {
                p.self_witness_range()
            } else {
                d_i
            };
            if d >= reach_d {
                continue;
            }
            let jac = fk.point_jacobian(w.body_a, &pa) - fk.point_jacobian(w.body_b, &pb);
            let vd = VelocityDamper::along(d, &normal, &jac, zs, d_i, d_s)
                .map(|vd| vd.braking_limited(d_s, &self.amax, brake))
                .or_else(|| {
                    VelocityDamper::braking(
                        d,
                        &normal,
                        &jac,
                        d_s,
                        p.self_brake_range,
                        &self.amax,
                        brake,
                    )
                    // Only where it can bind within s steps.
                    .filter(|vd| {
                        vd.rhs < vd.beta.dot(&inp.qd) + s as f64 * ts * vd.reach(&self.amax)
                    })
                });
            if let Some(vd) = vd {
                let vd = vd.escape_limited(s, ts, &self.amax, p.escape_share);
                let tag = RowTag::new(RowKind::SelfCollision, pi, 0, s);
                diag.self_rows += push_damper(qp, rb, &self.amax, s, &vd, tag, diag);
            }
        }
    }

    fn accepts(&self, stats: &super::qp::QpStats) -> bool {
        stats.status == QpStatus::Solved
            && self.u_sol.iter().all(|v| v.is_finite())
            && self.qp.max_violation(&self.u_sol) <= ACCEPT_TOL
    }

    /// How far the braking sequence exceeds each damper row (and, with `relax_limits`, each
    /// position and viability row), into `relax_buf`: the relaxation column of the elastic QP,
    /// with which λ = 1 makes braking feasible. Returns whether any row is exceeded (otherwise
    /// braking is feasible and so is the QP as it stands).
    fn braking_excess(&mut self, inp: &MpcInput) -> bool {
        let m = self.params.horizon;
        let ts = self.params.ts;
        let mut v = inp.qd;
        for j in 0..m {
            let u = braking_input(&v, &self.amax, ts);
            self.row_buf[6 * j..6 * j + 6].copy_from_slice(u.as_slice());
            v += u * ts;
        }
        let n = 6 * m;
        self.relax_buf.clear();
        let mut any = false;
        for i in 0..self.qp.rows() {
            let kind = self.qp.tags[i].kind();
            let damper = kind == RowKind::Obstacle as u8 || kind == RowKind::SelfCollision as u8;
            let limit = [
                RowKind::PositionUpper,
                RowKind::PositionLower,
                RowKind::ViabilityUpper,
                RowKind::ViabilityLower,
            ]
            .iter()
            .any(|&r| kind == r as u8);
            let mut d = 0.0;
            if damper || (limit && self.params.relax_limits) {
                let row = &self.qp.row(i)[..n];
                let ax: f64 = row.iter().zip(&self.row_buf).map(|(a, x)| a * x).sum();
                let need = ax + 1e-9 * (1.0 + ax.abs());
                if need > self.qp.b[i] {
                    d = need - self.qp.b[i];
                    any = true;
                }
            }
            self.relax_buf.push(d);
        }
        any
    }

    /// When some link has a point seen moving in, raises every row of the boundary of unknown
    /// space (points pushed with their own bounds) by [`UNKNOWN_LIFT`] (so that they cannot
    /// bind); returns whether any row was raised.
    fn lift_unknown_rows(&mut self, inp: &MpcInput) -> bool {
        let obs = &inp.obstacles;
        let moving = (1..=N_JOINTS).any(|l| obs.speeds(l).iter().any(|&v| v > 0.0));
        if !moving {
            return false;
        }
        let mut lifted = false;
        for i in 0..self.qp.rows() {
            let tag = self.qp.tags[i];
            if tag.kind() != RowKind::Obstacle as u8 {
                continue;
            }
            let (link, j) = tag.indices();
            if obs.bounds(link).get(j).is_some_and(|b| b.is_some()) {
                self.qp.b[i] += UNKNOWN_LIFT;
                if let Some(r) = self.qp.stage_rows.get_mut(i) {
                    r.rhs += UNKNOWN_LIFT;
                }
                lifted = true;
            }
        }
        lifted
    }

    /// Solves the QP as it stands, elastic when `relaxing`; returns the stats and whether the
    /// solution is accepted with no relaxation (λ at most [`SHARE_TOL`]).
    fn solve_elastic(&mut self, relaxing: bool) -> (super::qp::QpStats, bool) {
        if relaxing {
            self.qp.make_elastic(&self.relax_buf, RELAX_WEIGHT);
        }
        self.u_sol.clear();
        self.u_sol.resize(self.qp.n, 0.0);
        let stats = self.solver.solve(&self.qp, &mut self.u_sol);
        let held = self.accepts(&stats) && self.qp.share(&self.u_sol) <= SHARE_TOL;
        (stats, held)
    }

    /// Rounds the least share λ* of an accepted elastic solution up to the nearest multiple of
    /// 1/[`SHARE_STEPS`] at or above it (λ* itself when it is one, as the bisection had it) and
    /// solves again with λ held there. At exactly λ* the rows leave a
    /// single feasible point, a compromise the tracking cost has no say in (a boxed-in flange
    /// was driven at an obstacle beside it); one step of relaxation more lets the cost choose.
    /// The sixteenths are those of the four bisections of the relaxation the elastic QP
    /// replaced, which measured better than λ* on the held-out list (docs/experiments.md). When
    /// the second solve fails, the elastic solution stays.
    fn round_share_up(&mut self, stats: super::qp::QpStats) -> super::qp::QpStats {
        // An accepted solution may sit 1e-7 outside λ's bounds.
        let least = self.qp.share(&self.u_sol).clamp(0.0, 1.0);
        let share = ((least * SHARE_STEPS - 1e-9).ceil() / SHARE_STEPS).clamp(least, 1.0);
        self.u_elastic.clear();
        self.u_elastic.extend_from_slice(&self.u_sol);
        self.b_elastic.clear();
        self.b_elastic.extend_from_slice(&self.qp.b);
        self.qp.fix_share(share);
        let again = self.solver.resolve(&self.qp, &mut self.u_sol);
        if self.accepts(&again) {
            return again;
        }
        // Back to the elastic QP and its solution.
        for (i, b) in self.b_elastic.iter().enumerate() {
            let lift = *b - self.qp.b[i];
            self.qp.b[i] = *b;
            if let Some(r) = self.qp.stage_rows.get_mut(i) {
                r.rhs += lift;
            }
        }
        self.qp.make_elastic(&self.relax_buf, RELAX_WEIGHT);
        self.u_sol.copy_from_slice(&self.u_elastic);
        self.solver.reset();
        stats
    }

    /// One MPC step (Algorithm 3.7 lines 4–6): build the QP, solve it, return q̈(k) and the
    /// set-points. A failed or infeasible QP falls back to braking within the acceleration
    /// limits (counted in [`IkMpc::counters`]); bad input is an error.
    pub fn step(&mut self, inp: &MpcInput) -> Result<MpcOutput> {
        let t0 = Instant::now();
        let mut diag = self.build(inp)?;
        let t1 = Instant::now();
        // Where braking itself exceeds some damper, the QP may be infeasible (a scan revealed an
        // obstacle nearer than expected, or the distance quantisation jumped): it is solved in
        // its elastic form, each such row raised by the share λ of what braking needs, λ as
        // small as feasibility allows (the thesis' "constraint violated for an instant"). One
        // solve: λ = 0 and the plain solution whenever the plain QP is feasible. (It replaced a
        // failed solve, a relaxed one and four bisections of λ: docs/experiments.md.)
        let relaxing = self.params.relax_dampers && self.braking_excess(inp);
        let (mut stats, mut held) = self.solve_elastic(relaxing);
        // (Where braking meets every row, the plain QP is feasible: a failed solve there is
        // numerical, and neither the lift below nor a relaxation would help.)
        if relaxing && !held && self.lift_unknown_rows(inp) {
            // Seen danger outranks unseen space: squeezed between a point seen moving in and
            // the boundary of unknown space, braking (the relaxation) would hold the link
            // still in the mover's way (`heldout/crossing` seed 0 with the map: frozen from
            // 22.5 s, hit at 23.3 s). Lift the boundary's rows alone and solve again; every
            // row of an observed obstacle, moving or not, keeps its bound. If that still
            // needs relaxing, the boundary stays lifted under it: restored, it held the arm
            // still while the mover came on (fresh `heldout/crossing` 900..1000: the forearm
            // hit in 3 of 4 runs with contact).
            self.braking_excess(inp);
            self.solver.reset();
            (stats, held) = self.solve_elastic(true);
            if held {
                diag.yielded_unknown = true;
                self.counters.yielded_unknown += 1;
            }
        }
        if relaxing && !held && self.accepts(&stats) {
            stats = self.round_share_up(stats);
        }
        let ok = self.accepts(&stats);
        if ok && !held {
            diag.relaxed = true;
            self.counters.relaxed += 1;
        }
        let t2 = Instant::now();
        diag.iterations = stats.iterations;
        diag.status = stats.status;
        diag.active = stats.active;
        let ts = self.params.ts;
        let m = self.params.horizon;
        if ok {
            // Clip to the bounds (removes round-off only; the check above bounds the excess).
            for (j, v) in self.u_sol.iter_mut().enumerate() {
                *v = v.clamp(self.qp.lb[j], self.qp.ub[j]);
            }
            self.share = self.qp.share(&self.u_sol);
            self.u_prev_sol.copy_from_slice(&self.u_sol[..6 * m]);
        } else {
            diag.fallback = true;
            self.share = if self.qp.elastic { 1.0 } else { 0.0 };
            if diag.status == QpStatus::Solved {
                diag.status = QpStatus::NumericalError;
            }
            self.counters.fallbacks += 1;
            self.solver.reset();
            // Braking sequence over the horizon.
            let mut v = inp.qd;
            for j in 0..m {
                let u = braking_input(&v, &self.amax, ts);
                self.u_prev_sol[6 * j..6 * j + 6].copy_from_slice(u.as_slice());
                v += u * ts;
            }
        }
        self.have_prev = true;
        self.counters.steps += 1;
        // Predicted states of the applied sequence.
        let (mut q, mut v) = (inp.q, inp.qd);
        for s in 0..m {
            let u = JointVector::from_column_slice(&self.u_prev_sol[6 * s..6 * s + 6]);
            let (qn, vn) = double_integrator(&q, &v, &u, ts);
            self.pred_q[s] = qn;
            self.pred_v[s] = vn;
            q = qn;
            v = vn;
        }
        let u0 = JointVector::from_column_slice(&self.u_prev_sol[..6]);
        let (q_next, qd_next) = double_integrator(&inp.q, &inp.qd, &u0, ts);
        diag.build_us = (t1 - t0).as_secs_f64() * 1e6;
        diag.solve_us = (t2 - t1).as_secs_f64() * 1e6;
        diag.step_us = t0.elapsed().as_secs_f64() * 1e6;
        Ok(MpcOutput {
            qdd: u0,
            q_next,
            qd_next,
            diag,
        })
    }
}

/// How far [`IkMpc::lift_unknown_rows`] raises a row of the boundary of unknown space: 10 m/s
/// of approach speed, beyond any the joint limits allow. Lifting by the mover's speed instead
/// (a body enters unseen space no faster than the mover comes) measured worse on
/// `heldout/crossing` 100..150 with the map: 947 contact steps in 10 runs against 287 in 9.
const UNKNOWN_LIFT: f64 = 10.0;

/// The exact penalty of the elastic share λ ([`MpcQp::make_elastic`]), in the normalised cost
/// (largest diagonal of H = 1).
const RELAX_WEIGHT: f64 = 1e6;

/// An elastic share up to this counts as no relaxation (round-off of λ = 0).
const SHARE_TOL: f64 = 1e-9;

/// The least elastic share is rounded up to a multiple of 1/`SHARE_STEPS`
/// ([`IkMpc::round_share_up`]).
const SHARE_STEPS: f64 = 16.0;

/// A solution is accepted when no row or bound is violated by more than this (row units).
pub const ACCEPT_TOL: f64 = 1e-7;

/// Appends the row of a velocity damper at predicted step `s` (eq. 3.34: it bounds q̇_s only)
/// and returns how many rows were written (0 when redundant or unreachable).
fn push_damper(
    qp: &mut MpcQp,
    rb: &mut [f64],
    amax: &JointVector,
    s: usize,
    vd: &VelocityDamper,
    tag: RowTag,
    diag: &mut MpcDiagnostics,
) -> usize {
    let before = qp.b.len();
    let row = StageRow {
        step: s,
        alpha: Vector6::zeros(),
        beta: vd.beta,
        rhs: vd.rhs,
    };
    push_row(qp, rb, amax, row, tag, diag);
    qp.b.len() - before
}

/// Condenses a stage row (eq. 3.30/3.34 with eq. 3.20–3.21) and appends it unless the
/// acceleration bounds make it redundant, or no input can change it.
fn push_row(
    qp: &mut MpcQp,
    rb: &mut [f64],
    amax: &JointVector,
    row: StageRow,
    tag: RowTag,
    diag: &mut MpcDiagnostics,
) {
    let n = qp.n;
    let ts = qp.ts;
    let s = row.step;
    let mut rhs =
        row.rhs - row.alpha.dot(&(qp.q0 + qp.v0 * (s as f64 * ts))) - row.beta.dot(&qp.v0);
    // Only u_j with j < s reach step s; only joints with a nonzero coefficient matter. The
    // coefficients go into `rb` as the redundancy test computes them (written once).
    rb[..n].fill(0.0);
    let mut reach = 0.0;
    let mut norm2 = 0.0;
    for k in 0..6 {
        let (al, be) = (row.alpha[k], row.beta[k]);
        if al == 0.0 && be == 0.0 {
            continue;
        }
        for j in 0..s {
            let a = al * lambda_u(s, j, ts) + be * phi_u(s, j, ts);
            rb[6 * j + k] = a;
            reach += a.abs() * amax[k];
            norm2 += a * a;
        }
    }
    if !rhs.is_finite() {
        rhs = f64::INFINITY;
    }
    // Redundant: even the worst input within the bounds satisfies it.
    if reach <= rhs - 1e-12 * (1.0 + rhs.abs()) {
        return;
    }
    if norm2 < 1e-24 {
        if rhs < 0.0 {
            diag.unreachable_rows += 1;
        }
        return;
    }
    qp.a.extend_from_slice(&rb[..n]);
    qp.b.push(rhs);
    qp.tags.push(tag);
    qp.stage_rows.push(row);
}
