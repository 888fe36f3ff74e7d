//! Interior-point backend: Clarabel on the uncondensed (stage) form of the IK-MPC QP.
//!
//! Variables are x = [u₀ … u_{M−1}, q₁, q̇₁, …, q_M, q̇_M] (18M); the double integrator
//! (eq. 3.5) is 12M equality rows (Clarabel's zero cone), the inequality rows of
//! [`MpcQp::stage_rows`] each touch one step's state, and the acceleration limits are rows on u.
//! An elastic QP ([`MpcQp::make_elastic`]) has its share λ as one more variable, last.
//! Sparse LDLᵀ suits this form far better than the dense condensed one. The sparsity pattern
//! depends only on the horizon and the row tags; when they repeat, the solver object is kept and
//! only its numbers are updated (Clarabel's data updates), otherwise it is rebuilt.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::{MpcQp, QpSolver, QpStats, QpStatus, RowKind, RowTag};

/// Clarabel's gap and feasibility tolerance; polishing (see [`polish`]) makes the solution exact.
pub const TOL: f64 = 1e-9;
/// Clarabel's iteration limit.
pub const MAX_ITER: u32 = 100;

/// The clarabel backend and its buffers.
pub struct Clarabel {
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    /// Tags and horizon of the problem `solver` was built for.
    pattern: Vec<RowTag>,
    pattern_m: usize,
    /// Whether that problem was elastic (an elastic one is never updated in place: its
    /// relaxation column's pattern changes from step to step).
    pattern_elastic: bool,
    // triplet and CSC buffers
    ti: Vec<usize>,
    tj: Vec<usize>,
    tv: Vec<f64>,
    p_csc: Csc,
    a_csc: Csc,
    q: Vec<f64>,
    b: Vec<f64>,
    active: Vec<usize>,
    /// Whether to polish the interior-point solution (see [`polish`]); on by default.
    pub polish: bool,
    /// Whether the last solution was polished.
    pub polished: bool,
}

#[derive(Default)]
struct Csc {
    m: usize,
    n: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    nzval: Vec<f64>,
    count: Vec<usize>,
}

impl Csc {
    /// Builds the CSC arrays from triplets (entries of one column keep their insertion order,
    /// columns are filled in order; duplicates are not merged: the builders never emit any).
    fn fill_from_triplets(&mut self, m: usize, n: usize, ti: &[usize], tj: &[usize], tv: &[f64]) {
        self.m = m;
        self.n = n;
        self.count.clear();
        self.count.resize(n + 1, 0);
        for &j in tj {
            self.count[j + 1] += 1;
        }
        for j in 0..n {
            self.count[j + 1] += self.count[j];
        }
        self.colptr.clear();
        self.colptr.extend_from_slice(&self.count);
        let nnz = tv.len();
        self.rowval.clear();
        self.rowval.resize(nnz, 0);
        self.nzval.clear();
        self.nzval.resize(nnz, 0.0);
        for k in 0..nnz {
            let j = tj[k];
            let pos = self.count[j];
            self.count[j] += 1;
            self.rowval[pos] = ti[k];
            self.nzval[pos] = tv[k];
        }
        // Row indices must be sorted within each column.
        for j in 0..n {
            let (s, e) = (self.colptr[j], self.colptr[j + 1]);
            let mut idx: [(usize, f64); 64] = [(0, 0.0); 64];
            if e - s <= 64 {
                for (t, k) in (s..e).enumerate() {
                    idx[t] = (self.rowval[k], self.nzval[k]);
                }
                idx[..e - s].sort_unstable_by_key(|p| p.0);
                for (t, k) in (s..e).enumerate() {
                    self.rowval[k] = idx[t].0;
                    self.nzval[k] = idx[t].1;
                }
            } else {
                let mut v: Vec<(usize, f64)> =
                    (s..e).map(|k| (self.rowval[k], self.nzval[k])).collect();
                v.sort_unstable_by_key(|p| p.0);
                for (t, k) in (s..e).enumerate() {
                    self.rowval[k] = v[t].0;
                    self.nzval[k] = v[t].1;
                }
            }
        }
    }

    fn matrix(&self) -> CscMatrix<f64> {
        CscMatrix::new(
            self.m,
            self.n,
            self.colptr.clone(),
            self.rowval.clone(),
            self.nzval.clone(),
        )
    }
}

impl Default for Clarabel {
    fn default() -> Self {
        Self::new()
    }
}

impl Clarabel {
    /// A fresh backend.
    pub fn new() -> Self {
        Self::with_tolerance(TOL)
    }

    /// A backend with its own gap and feasibility tolerances.
    pub fn with_tolerance(tol: f64) -> Self {
        Self::with_settings(Self::settings(tol))
    }

    /// The settings this backend uses at tolerance `tol` (a starting point for
    /// [`Clarabel::with_settings`]).
    pub fn settings(tol: f64) -> DefaultSettings<f64> {
        DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .tol_gap_abs(tol)
            .tol_gap_rel(tol)
            .tol_feas(tol)
            .tol_ktratio(1e-9)
            .max_iter(MAX_ITER)
            // Polishing replaces what iterative refinement would buy, at a third of its cost.
            .iterative_refinement_enable(false)
            .max_threads(1)
            .build()
            .expect("static clarabel settings are valid")
    }

    /// A backend with explicit Clarabel settings.
    pub fn with_settings(settings: DefaultSettings<f64>) -> Self {
        Clarabel {
            settings,
            solver: None,
            pattern: Vec::new(),
            pattern_m: 0,
            pattern_elastic: false,
            ti: Vec::new(),
            tj: Vec::new(),
            tv: Vec::new(),
            p_csc: Csc::default(),
            a_csc: Csc::default(),
            q: Vec::new(),
            b: Vec::new(),
            active: Vec::new(),
            polish: true,
            polished: false,
        }
    }

    /// Writes P, q, A, b of the stage form into the buffers.
    fn assemble(&mut self, qp: &MpcQp) {
        let nx = 18 * qp.horizon + usize::from(qp.elastic);
        let cols = Columns { nu: 6 * qp.horizon };
        self.assemble_cost(qp, cols);

        // A and b: dynamics (zero cone), stage rows, bounds on u (nonnegative cone).
        self.ti.clear();
        self.tj.clear();
        self.tv.clear();
        self.b.clear();
        let row = self.dynamics_rows(qp, cols);
        let row = self.stage_rows(qp, cols, row);
        let row = self.input_bounds(qp, cols, row);
        self.a_csc
            .fill_from_triplets(row, nx, &self.ti, &self.tj, &self.tv);
    }

    /// One triplet (row i, column j, value v) of the matrix being assembled.
    fn triplet(&mut self, i: usize, j: usize, v: f64) {
        self.ti.push(i);
        self.tj.push(j);
        self.tv.push(v);
    }

    /// P (upper triangle) and q: the input and input-rate weights on u (tridiagonal per joint)
    /// and each step's condensed state cost on q̇ (`stage_p`, `stage_g`).
    fn assemble_cost(&mut self, qp: &MpcQp, cols: Columns) {
        let m = qp.horizon;
        let nx = 18 * m + usize::from(qp.elastic);
        self.ti.clear();
        self.tj.clear();
        self.tv.clear();
        self.q.clear();
        self.q.resize(nx, 0.0);
        for j in 0..m {
            for k in 0..6 {
                let extra = if j + 1 < m { qp.r_du[k] } else { 0.0 };
                if j > 0 {
                    self.triplet(cols.u(j - 1, k), cols.u(j, k), -qp.r_du[k]);
                }
                self.triplet(cols.u(j, k), cols.u(j, k), qp.r_u[k] + qp.r_du[k] + extra);
            }
        }
        for k in 0..6 {
            self.q[cols.u(0, k)] = -qp.r_du[k] * qp.u_prev[k];
        }
        for s in 1..=m {
            let p = &qp.stage_p[s - 1];
            for c in 0..6 {
                for r in 0..=c {
                    self.triplet(cols.v(s, r), cols.v(s, c), p[(r, c)]);
                }
                self.q[cols.v(s, c)] = qp.stage_g[s - 1][c];
            }
        }
        if qp.elastic {
            let n = qp.n;
            self.triplet(cols.share(m), cols.share(m), qp.h[n * n - 1]);
            self.q[cols.share(m)] = qp.c[n - 1];
        }
        self.p_csc
            .fill_from_triplets(nx, nx, &self.ti, &self.tj, &self.tv);
    }

    /// The double integrator (eq. 3.5) as 12M equality rows from row 0; returns the next row.
    fn dynamics_rows(&mut self, qp: &MpcQp, cols: Columns) -> usize {
        let ts = qp.ts;
        let mut row = 0usize;
        for s in 1..=qp.horizon {
            for k in 0..6 {
                // q_s − q_{s−1} − T q̇_{s−1} − ½T² u_{s−1} = 0
                self.triplet(row, cols.q(s, k), 1.0);
                if s > 1 {
                    self.triplet(row, cols.q(s - 1, k), -1.0);
                    self.triplet(row, cols.v(s - 1, k), -ts);
                }
                self.triplet(row, cols.u(s - 1, k), -0.5 * ts * ts);
                self.b.push(if s == 1 {
                    qp.q0[k] + ts * qp.v0[k]
                } else {
                    0.0
                });
                row += 1;
                // q̇_s − q̇_{s−1} − T u_{s−1} = 0
                self.triplet(row, cols.v(s, k), 1.0);
                if s > 1 {
                    self.triplet(row, cols.v(s - 1, k), -1.0);
                }
                self.triplet(row, cols.u(s - 1, k), -ts);
                self.b.push(if s == 1 { qp.v0[k] } else { 0.0 });
                row += 1;
            }
        }
        row
    }

    /// The inequality rows of [`MpcQp::stage_rows`] from `row` on, each on one step's q and/or
    /// q̇ (joint-limit rows on their one joint); returns the next row.
    fn stage_rows(&mut self, qp: &MpcQp, cols: Columns, mut row: usize) -> usize {
        for (i, (sr, tag)) in qp.stage_rows.iter().zip(&qp.tags).enumerate() {
            let kind = tag.kind();
            let uses_q = kind == RowKind::PositionUpper as u8
                || kind == RowKind::PositionLower as u8
                || kind == RowKind::ViabilityUpper as u8
                || kind == RowKind::ViabilityLower as u8;
            let uses_v =
                kind != RowKind::PositionUpper as u8 && kind != RowKind::PositionLower as u8;
            let single = tag.is_limit();
            let joint = ((tag.0 >> 16) & 0xff) as usize;
            for k in 0..6 {
                if single && k != joint {
                    continue;
                }
                if uses_q {
                    self.triplet(row, cols.q(sr.step, k), sr.alpha[k]);
                }
                if uses_v {
                    self.triplet(row, cols.v(sr.step, k), sr.beta[k]);
                }
            }
            if let Some(&d) = qp.relax.get(i).filter(|d| qp.elastic && **d != 0.0) {
                self.triplet(row, cols.share(qp.horizon), -d);
            }
            self.b.push(sr.rhs);
            row += 1;
        }
        row
    }

    /// The bounds x ≤ ub, then −x ≤ −lb, on the condensed variables (U, and an elastic QP's
    /// share last, as the active-set backend orders them) from `row` on; returns the next row.
    fn input_bounds(&mut self, qp: &MpcQp, cols: Columns, mut row: usize) -> usize {
        let col = |j: usize| {
            if j < cols.nu {
                j
            } else {
                cols.share(qp.horizon)
            }
        };
        for j in 0..qp.n {
            self.triplet(row, col(j), 1.0);
            self.b.push(qp.ub[j]);
            row += 1;
        }
        for j in 0..qp.n {
            self.triplet(row, col(j), -1.0);
            self.b.push(-qp.lb[j]);
            row += 1;
        }
        row
    }

    /// Whether every assembled number is finite.
    fn assembled_finite(&self) -> bool {
        self.q
            .iter()
            .chain(&self.b)
            .chain(&self.p_csc.nzval)
            .chain(&self.a_csc.nzval)
            .all(|v| v.is_finite())
    }

    /// Loads the assembled problem: Clarabel's data updates when the horizon and row tags are
    /// those of the kept solver, else a new solver. False when Clarabel refuses the problem.
    fn load_solver(&mut self, qp: &MpcQp, n_eq: usize, n_ineq: usize) -> bool {
        let m = qp.horizon;
        let same = self.solver.is_some()
            && self.pattern_m == m
            && self.pattern == qp.tags
            && !qp.elastic
            && !self.pattern_elastic;
        let mut updated = false;
        if same {
            if let Some(s) = self.solver.as_mut() {
                updated = s.update_P(&self.p_csc.nzval).is_ok()
                    && s.update_q(&self.q).is_ok()
                    && s.update_A(&self.a_csc.nzval).is_ok()
                    && s.update_b(&self.b).is_ok();
            }
        }
        if !updated {
            let cones = [
                SupportedConeT::ZeroConeT(n_eq),
                SupportedConeT::NonnegativeConeT(n_ineq),
            ];
            let p = self.p_csc.matrix();
            let a = self.a_csc.matrix();
            match DefaultSolver::new(&p, &self.q, &a, &self.b, &cones, self.settings.clone()) {
                Ok(s) => self.solver = Some(s),
                Err(_) => {
                    self.solver = None;
                    return false;
                }
            }
            self.pattern.clear();
            self.pattern.extend_from_slice(&qp.tags);
            self.pattern_m = m;
            self.pattern_elastic = qp.elastic;
        }
        true
    }
}

/// Column indices of the stage form's variables x = [u₀ … u_{M−1}, q₁, q̇₁, …, q_M, q̇_M].
#[derive(Clone, Copy)]
struct Columns {
    /// Number of inputs, 6M.
    nu: usize,
}

impl Columns {
    /// Input k of step j (0-based).
    fn u(self, j: usize, k: usize) -> usize {
        6 * j + k
    }

    /// Position k of step s (1-based).
    fn q(self, s: usize, k: usize) -> usize {
        self.nu + 12 * (s - 1) + k
    }

    /// Velocity k of step s (1-based).
    fn v(self, s: usize, k: usize) -> usize {
        self.nu + 12 * (s - 1) + 6 + k
    }

    /// An elastic QP's share λ, after the states of horizon `m`.
    fn share(self, m: usize) -> usize {
        self.nu + 12 * m
    }
}

/// Clarabel's status as the backend's: almost solved counts as solved.
fn qp_status(status: SolverStatus) -> QpStatus {
    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => QpStatus::Solved,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            QpStatus::Infeasible
        }
        SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
        _ => QpStatus::NumericalError,
    }
}

impl QpSolver for Clarabel {
    fn name(&self) -> &'static str {
        "clarabel"
    }

    fn solve(&mut self, qp: &MpcQp, u: &mut [f64]) -> QpStats {
        let fail = |status| QpStats {
            status,
            iterations: 0,
            active: 0,
        };
        if qp.horizon == 0 || u.len() != qp.n {
            return fail(QpStatus::NumericalError);
        }
        self.assemble(qp);
        if !self.assembled_finite() {
            return fail(QpStatus::NumericalError);
        }
        let m = qp.horizon;
        let n_eq = 12 * m;
        let n_ineq = self.b.len() - n_eq;
        if !self.load_solver(qp, n_eq, n_ineq) {
            return fail(QpStatus::NumericalError);
        }
        let Some(solver) = self.solver.as_mut() else {
            return fail(QpStatus::NumericalError);
        };
        solver.solve();
        let sol = &solver.solution;
        let iterations = sol.iterations as usize;
        let status = qp_status(sol.status);
        if status != QpStatus::Solved || sol.x.iter().any(|v| !v.is_finite()) {
            // A failed solver object may be in a bad state: rebuild next time.
            self.solver = None;
            return QpStats {
                status: if status == QpStatus::Solved {
                    QpStatus::NumericalError
                } else {
                    status
                },
                iterations,
                active: 0,
            };
        }
        let nu = 6 * m;
        u[..nu].copy_from_slice(&sol.x[..nu]);
        if qp.elastic {
            u[qp.n - 1] = sol.x[Columns { nu }.share(m)];
        }
        // Rows the interior point leaves active (slack below its multiplier); in the order
        // stage rows, x ≤ ub, −x ≤ −lb — the same order as the active-set backend's rows.
        // Weakly active rows sit near s ≈ z, so polishing tries a few thresholds s < t·z.
        let (s_in, z_in) = (&sol.s[n_eq..], &sol.z[n_eq..]);
        let pick = |t: f64, out: &mut Vec<usize>| {
            out.clear();
            out.extend((0..s_in.len()).filter(|&i| s_in[i] < t * z_in[i]));
        };
        pick(1.0, &mut self.active);
        let active = self.active.len();
        self.polished = false;
        if self.polish {
            for t in [1.0, 1e2, 1e-2, 1e4, 1e-4] {
                pick(t, &mut self.active);
                if polish(qp, &self.active, u) {
                    self.polished = true;
                    break;
                }
            }
        }
        QpStats {
            status,
            iterations,
            active,
        }
    }

    fn reset(&mut self) {
        self.solver = None;
    }
}

/// Solution polishing (as OSQP does, with a short crossover): an interior point stops at a gap
/// of ~1e-11 of the normalised cost, which pins the solution only to ~√(gap/λ_min(H)) in its
/// weakly curved directions (1e-4 here, where R is 1e-5 of W·T_s²). Starting from the rows the
/// interior point left active, the equality-constrained QP min ½UᵀHU + cᵀU s.t. A_act U = b_act
/// is solved exactly (KKT by Cholesky); a row with a negative multiplier leaves, the most
/// violated row joins, up to a few times. The result replaces `u` only if it satisfies every row
/// within 1e-9 with all multipliers ≥ 0, i.e. only if it is provably the optimum. Returns whether
/// it did.
pub fn polish(qp: &MpcQp, start: &[usize], u: &mut [f64]) -> bool {
    use nalgebra::{DMatrix, DVector};
    let n = qp.n;
    let m = qp.rows();
    if qp.h.len() != n * n {
        return false;
    }
    let Some(chol) = DMatrix::from_row_slice(n, n, &qp.h).cholesky() else {
        return false;
    };
    let c = DVector::from_column_slice(&qp.c);
    let hinv_c = chol.solve(&c);
    let row = |i: usize| -> (DVector<f64>, f64) {
        let mut r = DVector::zeros(n);
        if i < m {
            r.copy_from_slice(qp.row(i));
            (r, qp.b[i])
        } else if i < m + n {
            r[i - m] = 1.0;
            (r, qp.ub[i - m])
        } else {
            r[i - m - n] = -1.0;
            (r, -qp.lb[i - m - n])
        }
    };
    let total = m + 2 * n;
    let mut act: Vec<usize> = start.iter().copied().filter(|&i| i < total).collect();
    for _ in 0..8 {
        let k = act.len();
        if k > n {
            return false;
        }
        let (x, lambda) = if k == 0 {
            (-&hinv_c, DVector::zeros(0))
        } else {
            let mut a = DMatrix::zeros(k, n);
            let mut b = DVector::zeros(k);
            for (t, &i) in act.iter().enumerate() {
                let (r, bi) = row(i);
                a.row_mut(t).copy_from(&r.transpose());
                b[t] = bi;
            }
            let hinv_at = chol.solve(&a.transpose());
            let s = &a * &hinv_at;
            let rhs = -(&b + &a * &hinv_c);
            let Some(sc) = s.cholesky() else {
                return false;
            };
            let lambda = sc.solve(&rhs);
            (-(&hinv_c + hinv_at * &lambda), lambda)
        };
        if x.iter().chain(lambda.iter()).any(|v| !v.is_finite()) {
            return false;
        }
        let lmax = lambda.amax();
        let (mut worst_l, mut li) = (-1e-9 * (1.0 + lmax), usize::MAX);
        for (t, l) in lambda.iter().enumerate() {
            if *l < worst_l {
                worst_l = *l;
                li = t;
            }
        }
        if li != usize::MAX {
            act.remove(li);
            continue;
        }
        let (mut worst_v, mut vi) = (1e-9, usize::MAX);
        for i in 0..total {
            let v = if i < m {
                qp.row(i)
                    .iter()
                    .zip(x.iter())
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
                    - qp.b[i]
            } else if i < m + n {
                x[i - m] - qp.ub[i - m]
            } else {
                qp.lb[i - m - n] - x[i - m - n]
            };
            if v > worst_v && !act.contains(&i) {
                worst_v = v;
                vi = i;
            }
        }
        if vi != usize::MAX {
            act.push(vi);
            continue;
        }
        u.copy_from_slice(x.as_slice());
        return true;
    }
    false
}
