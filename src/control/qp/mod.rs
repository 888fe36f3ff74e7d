//! The IK-MPC quadratic program (eq. 3.39–3.40) and the small trait its solvers implement.
//!
//! [`MpcQp`] carries the same problem in two forms, built together by the controller so that they
//! cannot drift apart:
//!
//! * **condensed** (the thesis' form, eq. 3.29 + 3.38): the decision variable is
//!   U = [u₀; …; u_{M−1}] ∈ ℝ^{6M}; min ½ Uᵀ H U + cᵀ U s.t. A U ≤ b, lb ≤ U ≤ ub. Dense; the
//!   active-set backend solves this one.
//! * **stage** (uncondensed): the predicted states q_s, q̇_s (s = 1…M) are variables too and the
//!   double integrator (eq. 3.5) becomes equality rows; the cost is a sum of per-step terms and
//!   every inequality row touches one step's state. Sparse; the clarabel backend solves this one.
//!
//! Both are the *normalised* cost: the thesis' weights span 19 orders of magnitude, so the whole
//! cost is multiplied by [`MpcQp::scale`] (which does not move the minimiser).

pub mod active_set;
pub mod clarabel;

use nalgebra::{Matrix6, Vector6};

pub use active_set::ActiveSet;
pub use clarabel::Clarabel;

/// One inequality row in stage form: αᵀ q_s + βᵀ q̇_s ≤ rhs at predicted step `step` (1…M).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageRow {
    /// Predicted step s, 1…M.
    pub step: usize,
    /// Coefficients on q_s.
    pub alpha: Vector6<f64>,
    /// Coefficients on q̇_s.
    pub beta: Vector6<f64>,
    /// Right-hand side.
    pub rhs: f64,
}

/// What a row stands for; part of its [`RowTag`], used to warm-start the active set from one
/// step to the next and for diagnostics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum RowKind {
    /// q_s ≤ q_max (eq. 3.31).
    PositionUpper = 1,
    /// q_s ≥ q_min.
    PositionLower = 2,
    /// q̇_s ≤ q̇_max.
    VelocityUpper = 3,
    /// q̇_s ≥ q̇_min.
    VelocityLower = 4,
    /// Viability bound toward q_max (one piece of the braking curve).
    ViabilityUpper = 5,
    /// Viability bound toward q_min.
    ViabilityLower = 6,
    /// Velocity damper link point ↔ obstacle point (eq. 3.34).
    Obstacle = 7,
    /// Velocity damper between two link points (eq. 3.37).
    SelfCollision = 8,
}

/// Identity of a row: kind, two small indices (joint/piece, link/obstacle, pair) and the step.
/// Stable from one control step to the next, so that `shifted()` names the same physical
/// constraint one step earlier in the new horizon.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RowTag(pub u32);

impl RowTag {
    /// Builds a tag (`a`, `b` < 256, `step` < 256).
    pub fn new(kind: RowKind, a: usize, b: usize, step: usize) -> Self {
        RowTag(
            (kind as u32) << 24
                | ((a as u32) & 0xff) << 16
                | ((b as u32) & 0xff) << 8
                | (step as u32 & 0xff),
        )
    }
    /// The kind of row.
    pub fn kind(self) -> u8 {
        (self.0 >> 24) as u8
    }
    /// The two small indices (for an obstacle damper: the link and the point's index).
    pub fn indices(self) -> (usize, usize) {
        (
            ((self.0 >> 16) & 0xff) as usize,
            ((self.0 >> 8) & 0xff) as usize,
        )
    }
    /// Predicted step s.
    pub fn step(self) -> usize {
        (self.0 & 0xff) as usize
    }
    /// The same constraint one control step later (step s − 1); `None` for s = 1.
    pub fn shifted(self) -> Option<RowTag> {
        let s = self.step();
        (s > 1).then(|| RowTag(self.0 - 1))
    }
    /// Whether the row is a motion-limit row (position, velocity or viability).
    pub fn is_limit(self) -> bool {
        (1..=6).contains(&self.kind())
    }
    /// Whether the row is an obstacle or self-collision velocity damper.
    pub fn is_damper(self) -> bool {
        self.kind() == RowKind::Obstacle as u8 || self.kind() == RowKind::SelfCollision as u8
    }
}

/// The IK-MPC QP in both forms (see the module docs). Buffers are reused from step to step.
#[derive(Clone, Debug, Default)]
pub struct MpcQp {
    /// Horizon M.
    pub horizon: usize,
    /// Sample time T_s \[s\].
    pub ts: f64,
    /// Number of decision variables 6M.
    pub n: usize,
    /// The factor every cost term was multiplied by.
    pub scale: f64,
    /// Condensed Hessian H, n×n row-major (symmetric).
    pub h: Vec<f64>,
    /// Condensed linear term c.
    pub c: Vec<f64>,
    /// Condensed inequality rows A (rows × n, row-major).
    pub a: Vec<f64>,
    /// Right-hand sides b.
    pub b: Vec<f64>,
    /// Identity of every row.
    pub tags: Vec<RowTag>,
    /// Lower bounds on U (the acceleration limits, eq. 3.31 last rows).
    pub lb: Vec<f64>,
    /// Upper bounds on U.
    pub ub: Vec<f64>,
    /// Current joint position q(k) (state the prediction starts from).
    pub q0: Vector6<f64>,
    /// Current joint velocity q̇(k).
    pub v0: Vector6<f64>,
    /// Stage cost on q̇_s: ½ q̇_sᵀ P_s q̇_s + g_sᵀ q̇_s, s = 1…M (index s − 1).
    pub stage_p: Vec<Matrix6<f64>>,
    /// Stage linear terms g_s.
    pub stage_g: Vec<Vector6<f64>>,
    /// ½ u_jᵀ diag(r_u) u_j for every input.
    pub r_u: Vector6<f64>,
    /// ½ (u_j − u_{j−1})ᵀ diag(r_du) (u_j − u_{j−1}), j = 0…M−1, u_{−1} = `u_prev`.
    pub r_du: Vector6<f64>,
    /// Previously applied input q̈(k−1).
    pub u_prev: Vector6<f64>,
    /// The inequality rows in stage form, in the same order as `a`/`b`.
    pub stage_rows: Vec<StageRow>,
    /// Whether the last of the n variables is the elastic share λ ∈ [0, 1] of a relaxation
    /// (see [`MpcQp::make_elastic`]); U is then the first 6M.
    pub elastic: bool,
    /// With `elastic`, per row the amount dᵢ ≥ 0 that λ = 1 raises its bound by: the row reads
    /// Aᵢ U − dᵢ λ ≤ bᵢ (in stage form αᵀq_s + βᵀq̇_s − dᵢ λ ≤ rhs).
    pub relax: Vec<f64>,
}

impl MpcQp {
    /// Reserves every buffer for horizon `m` and up to `rows` inequality rows.
    pub fn reserve(&mut self, m: usize, rows: usize) {
        // One more than 6M: the elastic share (`make_elastic`).
        let n = 6 * m + 1;
        self.h.reserve(n * n);
        self.c.reserve(n);
        self.a.reserve(rows * n);
        self.b.reserve(rows);
        self.tags.reserve(rows);
        self.stage_rows.reserve(rows);
        self.relax.reserve(rows);
        self.lb.reserve(n);
        self.ub.reserve(n);
        self.stage_p.reserve(m);
        self.stage_g.reserve(m);
    }

    /// The relaxation in one QP, an exact penalty (beyond the thesis, which has no relaxation):
    /// appends the elastic share λ ∈ [0, 1] as the last variable, row i becoming
    /// Aᵢ U − `relax[i]` λ ≤ bᵢ, with the cost `weight`·(λ + ½λ²) added. λ = 1 raises every row
    /// by its `relax[i]`; the caller chooses them so that a known U is then feasible (the
    /// braking sequence), so the elastic QP always has a solution. With `weight` above the
    /// multiplier sum Σ μᵢ dᵢ of the rows at the least feasible share, the minimiser takes that
    /// least share: λ = 0 and the original solution when the original QP is feasible. The
    /// curvature (equal to the weight) keeps the unconstrained λ at −1, so the dual method's
    /// first step stays of the size of the others. A QP that is already elastic gets its
    /// relaxation column rewritten and λ's lower bound reset to 0 (its right-hand sides are
    /// the caller's: after `fix_share`, restore them first).
    pub fn make_elastic(&mut self, relax: &[f64], weight: f64) {
        let rows = self.rows();
        if !self.elastic {
            let (n0, n1) = (self.n, self.n + 1);
            widen_rows(&mut self.h, n0, n0);
            self.h.extend(std::iter::repeat_n(0.0, n0));
            self.h.push(weight);
            self.c.push(weight);
            widen_rows(&mut self.a, rows, n0);
            self.lb.push(0.0);
            self.ub.push(1.0);
            self.n = n1;
            self.elastic = true;
        } else {
            // After `fix_share`: λ free again.
            let n = self.n;
            self.lb[n - 1] = 0.0;
        }
        let n = self.n;
        self.relax.clear();
        self.relax
            .extend((0..rows).map(|i| relax.get(i).copied().unwrap_or(0.0)));
        for (i, d) in self.relax.iter().enumerate() {
            self.a[i * n + n - 1] = -d;
        }
    }

    /// Holds an elastic QP's share at `share`: every row raised by `share` of its relaxation,
    /// the relaxation column emptied and λ bounded below by `share` (its cost then holds it
    /// there; an empty interval would be degenerate for an interior point). The rows are no
    /// longer elastic: restoring the right-hand sides and then `make_elastic` undoes it.
    pub fn fix_share(&mut self, share: f64) {
        if !self.elastic {
            return;
        }
        let n = self.n;
        for (i, d) in self.relax.iter_mut().enumerate() {
            let lift = share * *d;
            self.b[i] += lift;
            if let Some(r) = self.stage_rows.get_mut(i) {
                r.rhs += lift;
            }
            self.a[i * n + n - 1] = 0.0;
            *d = 0.0;
        }
        self.lb[n - 1] = share;
    }

    /// The elastic share λ of `x` (0 when the QP is not elastic).
    pub fn share(&self, x: &[f64]) -> f64 {
        if self.elastic {
            x.get(self.n - 1).copied().unwrap_or(0.0)
        } else {
            0.0
        }
    }

    /// Number of inequality rows (besides the bounds on U).
    pub fn rows(&self) -> usize {
        self.b.len()
    }

    /// Row `i` of A.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n..(i + 1) * self.n]
    }

    /// Condensed objective ½ Uᵀ H U + cᵀ U.
    pub fn objective(&self, u: &[f64]) -> f64 {
        let n = self.n;
        let mut f = 0.0;
        for i in 0..n {
            let hu: f64 = (0..n).map(|j| self.h[i * n + j] * u[j]).sum();
            f += u[i] * (0.5 * hu + self.c[i]);
        }
        f
    }

    /// Largest violation of any row or bound at `u` (≤ 0 when feasible): max(Aᵢu − bᵢ, u − ub, lb − u).
    pub fn max_violation(&self, u: &[f64]) -> f64 {
        let mut worst = f64::NEG_INFINITY;
        for i in 0..self.rows() {
            let ax: f64 = self.row(i).iter().zip(u).map(|(a, x)| a * x).sum();
            worst = worst.max(ax - self.b[i]);
        }
        for ((x, lo), hi) in u.iter().zip(&self.lb).zip(&self.ub) {
            worst = worst.max(x - hi).max(lo - x);
        }
        worst
    }
}

/// Widens a row-major `rows × n` matrix to `rows × (n + 1)` in place, the new column zero.
fn widen_rows(v: &mut Vec<f64>, rows: usize, n: usize) {
    v.resize(rows * (n + 1), 0.0);
    for r in (0..rows).rev() {
        v.copy_within(r * n..(r + 1) * n, r * (n + 1));
        v[r * (n + 1) + n] = 0.0;
    }
}

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpStatus {
    /// Optimal solution found.
    Solved,
    /// The constraints admit no solution.
    Infeasible,
    /// The iteration limit was reached.
    MaxIterations,
    /// The solver failed numerically (or H was not positive definite).
    NumericalError,
}

/// Statistics of one solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpStats {
    /// How the solve ended.
    pub status: QpStatus,
    /// Solver iterations (active-set: constraint additions + removals; clarabel: IPM iterations).
    pub iterations: usize,
    /// Number of rows (or bounds) active at the solution.
    pub active: usize,
}

/// A QP backend. `solve` writes the minimiser U into `u` (length `qp.n`) and never panics; on any
/// status but [`QpStatus::Solved`] the content of `u` is unspecified (but finite) and the caller
/// falls back. Implementations keep their buffers between calls.
pub trait QpSolver {
    /// Backend name as the CLI spells it.
    fn name(&self) -> &'static str;
    /// Solves `qp`; see the trait docs.
    fn solve(&mut self, qp: &MpcQp, u: &mut [f64]) -> QpStats;
    /// Solves `qp` again after a small change within the same control step (the rows and
    /// their tags unchanged): a warm-started backend starts from the rows active at the last
    /// solution, not shifted one step.
    fn resolve(&mut self, qp: &MpcQp, u: &mut [f64]) -> QpStats {
        self.solve(qp, u)
    }
    /// Forgets any warm-start information (e.g. after a fallback).
    fn reset(&mut self) {}
    /// Reserves buffers for up to `rows` rows over `n` variables, so that solves allocate nothing.
    fn reserve(&mut self, _n: usize, _rows: usize) {}
}

/// Which backend to use.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum SolverKind {
    /// Dense Goldfarb–Idnani dual active-set method, warm-started ([`ActiveSet`]).
    #[default]
    ActiveSet,
    /// Clarabel interior point on the sparse stage form ([`Clarabel`]).
    Clarabel,
}

impl SolverKind {
    /// The CLI spelling.
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::ActiveSet => "active-set",
            SolverKind::Clarabel => "clarabel",
        }
    }

    /// A fresh backend of this kind.
    pub fn build(self) -> Box<dyn QpSolver> {
        match self {
            SolverKind::ActiveSet => Box::new(ActiveSet::new()),
            SolverKind::Clarabel => Box::new(Clarabel::new()),
        }
    }
}

impl std::str::FromStr for SolverKind {
    type Err = crate::Error;
    fn from_str(s: &str) -> crate::Result<Self> {
        match s {
            "active-set" => Ok(SolverKind::ActiveSet),
            "clarabel" => Ok(SolverKind::Clarabel),
            _ => Err(crate::Error::invalid(
                "solver",
                format!("'{s}' is not one of active-set, clarabel"),
            )),
        }
    }
}
