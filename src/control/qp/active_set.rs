//! Dense dual active-set QP solver (Goldfarb & Idnani 1983), warm-started from the previous
//! control step's active set — the method class of the thesis' Table 4.1 (MATLAB quadprog,
//! active-set).
//!
//! Why our own: the `quadprog` crate 0.1.0 (pure Rust, Goldfarb–Idnani, `forbid(unsafe_code)`)
//! is sound, but it is GPL-2.0 licensed while this crate is MIT OR Apache-2.0, it allocates its
//! work space on every call and it has no warm start. This file follows the same algorithm
//! (the structure of Goldfarb–Idnani as in QuadProg++): H = L Lᵀ, J = L⁻ᵀ, and J, R updated by
//! Givens rotations as constraints enter and leave the active set.
//!
//! Problem: min ½ xᵀ H x + cᵀ x s.t. aᵢᵀ x ≤ bᵢ (the rows of [`MpcQp`] and the bounds on x).
//! The dual method starts at the unconstrained minimum and adds the most violated constraint
//! (scaled by its row norm) until none is violated, keeping dual feasibility throughout; rows that
//! were active at the previous step (matched by [`RowTag`], shifted one step) are tried first.
//!
//! Speed: the Cholesky factor, J and the products Jᵀn are computed in tiles of eight sums kept
//! in registers (vectorised, or eight independent chains) instead of one dot product at a time,
//! and every sum still adds its terms in the order of the plain loops, so the solutions are bit
//! for bit those of the unblocked code. On `cluttered` seed 1's exported QPs (every 5th step)
//! that made the median solve 1.9× faster, level with daqp's setup + solve
//! (docs/experiments.md); the QPs of many iterations are bound by the Givens rotations.

use super::{MpcQp, QpSolver, QpStats, QpStatus, RowTag};

/// Sums the tiled loops keep in flight at once (registers, or independent chains).
const TILE: usize = 8;

/// A row is violated when bᵢ − aᵢᵀx < −`FEAS_TOL`·‖aᵢ‖ (scaled rows).
pub const FEAS_TOL: f64 = 1e-12;
/// Relative threshold below which a step direction or a new R diagonal counts as zero.
pub const EPS: f64 = 1e-14;

/// Counters of one solve: active rows, the largest |R| diagonal so far, iterations and their
/// limit.
struct Progress {
    iq: usize,
    r_norm: f64,
    iterations: usize,
    max_it: usize,
}

/// The Goldfarb–Idnani backend with its buffers (no allocation once warmed up).
#[derive(Clone, Debug, Default)]
pub struct ActiveSet {
    n: usize,
    /// Number of general rows (the bounds follow virtually).
    m_gen: usize,
    /// Right-hand sides: the QP's general rows, then ub, then −lb.
    rhs: Vec<f64>,
    norms: Vec<f64>,
    /// J, column-major n×n.
    j: Vec<f64>,
    /// R, column-major n×n (upper triangular in its first `iq` columns).
    r: Vec<f64>,
    /// Scratch.
    l: Vec<f64>,
    d: Vec<f64>,
    z: Vec<f64>,
    rv: Vec<f64>,
    np: Vec<f64>,
    /// When n⁺ is a bound's ±e_i: (i, ±1), so that Jᵀn⁺ and zᵀn⁺ read one entry.
    np_bound: Option<(usize, f64)>,
    /// Multipliers of the active rows, u[iq] holds the one of the row being added.
    u: Vec<f64>,
    /// Active row indices.
    act: Vec<usize>,
    is_active: Vec<bool>,
    /// Warm start: tags active at the previous solve, and their row indices in this one.
    prev_tags: Vec<RowTag>,
    warm: Vec<usize>,
    /// Iteration limit (Table 4.1: MaxIterations 200), doubled for an elastic QP; 0 =
    /// 10·(n + rows).
    pub max_iterations: usize,
    /// Whether the QP being solved is elastic ([`MpcQp::make_elastic`]): its solution at the
    /// least share is a vertex with up to n active rows, reached after the plain QP's own
    /// iterations up to its infeasibility (median 90 iterations, 3 of 454 past 200, on
    /// `heldout/crossing` seed 32), so it gets twice the limit.
    elastic: bool,
}

impl ActiveSet {
    /// A fresh solver.
    pub fn new() -> Self {
        ActiveSet::default()
    }

    /// Solves min ½ xᵀHx + cᵀx s.t. A x ≤ b (rows of `a`, row-major, `m` rows) and lb ≤ x ≤ ub,
    /// without warm start. `h` is n×n row-major. Exposed for tests and other callers.
    #[allow(clippy::too_many_arguments)]
    pub fn solve_dense(
        &mut self,
        h: &[f64],
        c: &[f64],
        a: &[f64],
        b: &[f64],
        lb: &[f64],
        ub: &[f64],
        x: &mut [f64],
    ) -> QpStats {
        self.load(c.len(), a, b, lb, ub);
        self.elastic = false;
        let a = &a[..b.len() * c.len()];
        self.warm.clear();
        self.run(h, c, a, x)
    }

    fn load(&mut self, n: usize, a: &[f64], b: &[f64], lb: &[f64], ub: &[f64]) {
        self.n = n;
        let m = b.len();
        self.m_gen = m;
        self.rhs.clear();
        self.norms.clear();
        self.rhs.extend_from_slice(b);
        // Bounds are virtual rows m…m+n (x ≤ ub) and m+n…m+2n (−x ≤ −lb): slack and normal
        // are read directly, never as dense rows.
        self.rhs.extend_from_slice(ub);
        self.rhs.extend(lb.iter().map(|v| -v));
        for i in 0..m {
            let r = &a[i * n..(i + 1) * n];
            self.norms.push(dot(r, r).sqrt());
        }
        self.norms.resize(m + 2 * n, 1.0);
    }

    #[inline]
    fn slack(&self, a: &[f64], i: usize, x: &[f64]) -> f64 {
        let n = self.n;
        let m = self.m_gen;
        if i < m {
            let r = &a[i * n..(i + 1) * n];
            self.rhs[i] - dot(r, x)
        } else if i < m + n {
            self.rhs[i] - x[i - m]
        } else {
            self.rhs[i] + x[i - m - n]
        }
    }

    /// n⁺ = −a_i into `self.np`.
    fn load_normal(&mut self, a: &[f64], i: usize) {
        let n = self.n;
        let m = self.m_gen;
        if i < m {
            for k in 0..n {
                self.np[k] = -a[i * n + k];
            }
            self.np_bound = None;
        } else {
            self.np.iter_mut().for_each(|v| *v = 0.0);
            let (k, sign) = if i < m + n {
                (i - m, -1.0)
            } else {
                (i - m - n, 1.0)
            };
            self.np[k] = sign;
            self.np_bound = Some((k, sign));
        }
    }

    /// The dual method (Goldfarb & Idnani 1983): from the unconstrained minimum, adds violated
    /// rows one by one (step 1 chooses, steps 2a–2c add it) until none is violated.
    fn run(&mut self, h: &[f64], c: &[f64], a: &[f64], x: &mut [f64]) -> QpStats {
        let n = self.n;
        let mrow = self.rhs.len();
        let fail = |status| QpStats {
            status,
            iterations: 0,
            active: 0,
        };
        if !self.inputs_valid(h, c, a, x) || !self.factor_hessian(h, c) {
            x.iter_mut().for_each(|v| *v = 0.0);
            return fail(QpStatus::NumericalError);
        }
        self.unconstrained_minimum(x);
        self.reset_working_set(mrow);
        let mut st = Progress {
            iq: 0,
            r_norm: 1.0,
            iterations: 0,
            max_it: if self.max_iterations > 0 {
                self.max_iterations * if self.elastic { 2 } else { 1 }
            } else {
                10 * (n + mrow)
            },
        };
        let mut warm_pos = 0usize;

        loop {
            let Some(p) = self.choose_violated_row(a, x, &mut warm_pos) else {
                return QpStats {
                    status: QpStatus::Solved,
                    iterations: st.iterations,
                    active: st.iq,
                };
            };
            if let Err(status) = self.add_violated_row(p, a, x, &mut st) {
                return QpStats {
                    status,
                    iterations: st.iterations,
                    active: st.iq,
                };
            }
        }
    }

    /// Whether the problem's sizes match and every number in it is finite.
    fn inputs_valid(&self, h: &[f64], c: &[f64], a: &[f64], x: &[f64]) -> bool {
        let n = self.n;
        h.len() == n * n && x.len() == n && [h, c, &self.rhs, a].iter().all(|v| all_finite(v))
    }

    /// Initialisation, part 1: H = L Lᵀ (into `self.l`), J = L⁻ᵀ (into `self.j`) and Jᵀc (into
    /// `self.d`, each entry as its row of L⁻¹ is made); false when H is not positive definite.
    fn factor_hessian(&mut self, h: &[f64], c: &[f64]) -> bool {
        let n = self.n;
        self.l.clear();
        self.l.extend_from_slice(h);
        if !cholesky_lower(&mut self.l, n) {
            return false;
        }
        // Y = L⁻¹ row by row: row k of Y is (e_k − Σ_{i<k} L(k,i)·row i of Y) / L(k,k). Row i of
        // Y is column i of J (column-major, at i·n…: J(c, i) = Y(i, c)), so a tile of `TILE`
        // entries of row k sums over contiguous reads in registers the compiler vectorises.
        // Every entry still adds its terms in the order of i, from its first nonzero (Y is
        // zero above its diagonal, and zero terms leave a zero sum zero), as a forward
        // substitution column by column does: J is the same bit for bit.
        self.j.clear();
        self.j.resize(n * n, 0.0);
        self.d.clear();
        self.d.resize(n, 0.0);
        for k in 0..n {
            let (done, rest) = self.j.split_at_mut(k * n);
            let yk = &mut rest[..n];
            let lrow = &self.l[k * n..k * n + k];
            let lkk = self.l[k * n + k];
            let unit = |c: usize| if c == k { 1.0 } else { 0.0 };
            let mut c0 = 0;
            while c0 + TILE <= n && c0 <= k {
                let mut acc = [0.0f64; TILE];
                for (i, &lki) in lrow.iter().enumerate().skip(c0) {
                    let yi = &done[i * n + c0..i * n + c0 + TILE];
                    for (a, y) in acc.iter_mut().zip(yi) {
                        *a += lki * y;
                    }
                }
                if c0 + TILE <= k {
                    // Wholly left of the diagonal: the divisions as one vector operation.
                    let mut out = [0.0f64; TILE];
                    for (o, a) in out.iter_mut().zip(&acc) {
                        *o = (0.0 - a) / lkk;
                    }
                    yk[c0..c0 + TILE].copy_from_slice(&out);
                } else {
                    for (q, a) in acc.iter().enumerate().take((k + 1 - c0).min(TILE)) {
                        yk[c0 + q] = (unit(c0 + q) - a) / lkk;
                    }
                }
                c0 += TILE;
            }
            for c in c0..=k {
                let acc: f64 = (c..k).map(|i| lrow[i] * done[i * n + c]).sum();
                yk[c] = (unit(c) - acc) / lkk;
            }
            // (Jᵀc)_k while row k is at hand: column k of J is zero beyond entry k.
            self.d[k] = dot(&yk[..=k], c);
        }
        true
    }

    /// Initialisation, part 2: the unconstrained minimum x = −H⁻¹ c = −J (Jᵀ c), Jᵀc from
    /// [`Self::factor_hessian`].
    fn unconstrained_minimum(&mut self, x: &mut [f64]) {
        let n = self.n;
        for xi in x.iter_mut() {
            *xi = 0.0;
        }
        // Column k of J = L⁻ᵀ is zero beyond entry k until the first rotation.
        for k in 0..n {
            let dk = self.d[k];
            let col = &self.j[k * n..k * n + k + 1];
            for (xi, jv) in x.iter_mut().zip(col) {
                *xi -= jv * dk;
            }
        }
    }

    /// Initialisation, part 3: an empty active set (R, u and the scratch vectors zeroed).
    fn reset_working_set(&mut self, mrow: usize) {
        let n = self.n;
        self.r.clear();
        self.r.resize(n * n, 0.0);
        self.u.clear();
        self.u.resize(n + 1, 0.0);
        self.z.clear();
        self.z.resize(n, 0.0);
        self.rv.clear();
        self.rv.resize(n, 0.0);
        self.np.clear();
        self.np.resize(n, 0.0);
        self.act.clear();
        self.is_active.clear();
        self.is_active.resize(mrow, false);
    }

    /// Step 1: the row to add — the next violated warm-start row, else the most violated row
    /// (scaled by its norm); `None` when x satisfies every row.
    fn choose_violated_row(&self, a: &[f64], x: &[f64], warm_pos: &mut usize) -> Option<usize> {
        let mrow = self.rhs.len();
        let mut p = usize::MAX;
        while *warm_pos < self.warm.len() {
            let i = self.warm[*warm_pos];
            *warm_pos += 1;
            if !self.is_active[i]
                && self.norms[i] > 0.0
                && self.slack(a, i, x) < -FEAS_TOL * self.norms[i]
            {
                p = i;
                break;
            }
        }
        if p == usize::MAX {
            // General rows scaled by their norms, then the bounds (norm 1) without the
            // dispatch of `slack`; the most violated row wins, the first of equals, in the order of
            // one scan over all rows.
            let (n, m) = (self.n, self.m_gen);
            let mut worst = -FEAS_TOL;
            for i in 0..m {
                if self.is_active[i] || self.norms[i] == 0.0 {
                    continue;
                }
                let r = &a[i * n..(i + 1) * n];
                let s = (self.rhs[i] - dot(r, x)) / self.norms[i];
                if s < worst {
                    worst = s;
                    p = i;
                }
            }
            let (ub, nlb) = self.rhs[m..mrow].split_at(n);
            for (k, xk) in x.iter().enumerate() {
                let su = ub[k] - xk;
                if su < worst && !self.is_active[m + k] {
                    worst = su;
                    p = m + k;
                }
            }
            for (k, xk) in x.iter().enumerate() {
                let sl = nlb[k] + xk;
                if sl < worst && !self.is_active[m + n + k] {
                    worst = sl;
                    p = m + n + k;
                }
            }
        }
        (p != usize::MAX).then_some(p)
    }

    /// Steps 2a–2c for row `p`: partial steps drop the blocking active rows until the full step
    /// makes `p` active. `Err` with the status to stop with (iteration limit, infeasible).
    fn add_violated_row(
        &mut self,
        p: usize,
        a: &[f64],
        x: &mut [f64],
        st: &mut Progress,
    ) -> Result<(), QpStatus> {
        // n⁺ = −a_p (GI's rows are nᵀx ≥ b′).
        self.load_normal(a, p);
        self.u[st.iq] = 0.0;
        let mut sp = self.slack(a, p, x); // < 0
        loop {
            st.iterations += 1;
            if st.iterations > st.max_it {
                return Err(QpStatus::MaxIterations);
            }
            self.step_directions(st.iq);
            let (t1, l) = self.blocking_row(st.iq);
            let t2 = self.full_step_length(sp);
            let t = t1.min(t2);
            if !t.is_finite() {
                return Err(QpStatus::Infeasible);
            }
            if !t2.is_finite() {
                // Dual step only: drop row l.
                self.dual_step(t, st.iq);
                self.delete(l, &mut st.iq);
                continue;
            }
            // Primal and dual step.
            for (xi, zi) in x.iter_mut().zip(&self.z) {
                *xi += t * zi;
            }
            self.dual_step(t, st.iq);
            if t2 <= t1 {
                // Full step: p joins the active set.
                if !self.add(&mut st.iq, &mut st.r_norm) {
                    return Err(QpStatus::Infeasible);
                }
                self.act.push(p);
                self.is_active[p] = true;
                return Ok(());
            }
            // Partial step: row l leaves, p is retried.
            self.delete(l, &mut st.iq);
            sp = self.slack(a, p, x);
        }
    }

    /// Step 2a: d = Jᵀ n⁺, the primal direction z = J₂ d₂ and the dual one r = R⁻¹ d₁.
    fn step_directions(&mut self, iq: usize) {
        let n = self.n;
        if let Some((i, sign)) = self.np_bound {
            // Row i of J (column-major): one strided read per column.
            for k in 0..n {
                self.d[k] = sign * self.j[k * n + i];
            }
        } else {
            // `TILE` columns at a time, each sum in the order of `dot`.
            let mut blocks = self.j[..n * n].chunks_exact(TILE * n);
            let mut k0 = 0;
            for block in &mut blocks {
                let cols: [&[f64]; TILE] = std::array::from_fn(|q| &block[q * n..(q + 1) * n]);
                self.d[k0..k0 + TILE].copy_from_slice(&tile_dots(&cols, &self.np));
                k0 += TILE;
            }
            for (k, col) in blocks.remainder().chunks_exact(n).enumerate() {
                self.d[k0 + k] = dot(col, &self.np);
            }
        }
        self.z.iter_mut().for_each(|v| *v = 0.0);
        for k in iq..n {
            let dk = self.d[k];
            let col = &self.j[k * n..(k + 1) * n];
            for (zi, jv) in self.z.iter_mut().zip(col) {
                *zi += jv * dk;
            }
        }
        for i in (0..iq).rev() {
            let mut s = self.d[i];
            for k in i + 1..iq {
                s -= self.r[k * n + i] * self.rv[k];
            }
            self.rv[i] = s / self.r[i * n + i];
        }
    }

    /// Step 2b, partial step: the largest t1 keeping every active multiplier ≥ 0 and the
    /// position `l` of the row that blocks it (∞ and `usize::MAX` when none does).
    fn blocking_row(&self, iq: usize) -> (f64, usize) {
        let mut t1 = f64::INFINITY;
        let mut l = usize::MAX;
        for k in 0..iq {
            if self.rv[k] > 0.0 {
                let t = self.u[k] / self.rv[k];
                if t < t1 {
                    t1 = t;
                    l = k;
                }
            }
        }
        (t1, l)
    }

    /// Step 2b, full step: t2 = −s_p / zᵀn⁺, which makes row p (slack `sp`) active; ∞ when z
    /// is zero or does not reduce the violation.
    fn full_step_length(&self, sp: f64) -> f64 {
        let zz = dot(&self.z, &self.z);
        let zn = match self.np_bound {
            Some((i, sign)) => sign * self.z[i],
            None => dot(&self.z, &self.np),
        };
        if zz > EPS * EPS && zn > 0.0 {
            -sp / zn
        } else {
            f64::INFINITY
        }
    }

    /// Step 2c, the multipliers' part: u ← u + t (−r, 1).
    fn dual_step(&mut self, t: f64, iq: usize) {
        for k in 0..iq {
            self.u[k] -= t * self.rv[k];
        }
        self.u[iq] += t;
    }

    /// Adds the row whose d = Jᵀn⁺ is in `self.d` (Givens rotations on J, new column of R).
    fn add(&mut self, iq: &mut usize, r_norm: &mut f64) -> bool {
        let n = self.n;
        for jj in (*iq + 1..n).rev() {
            let mut cc = self.d[jj - 1];
            let mut ss = self.d[jj];
            let h = (cc * cc + ss * ss).sqrt();
            if h == 0.0 {
                continue;
            }
            self.d[jj] = 0.0;
            ss /= h;
            cc /= h;
            if cc < 0.0 {
                cc = -cc;
                ss = -ss;
                self.d[jj - 1] = -h;
            } else {
                self.d[jj - 1] = h;
            }
            let xny = ss / (1.0 + cc);
            let (a, bcol) = self.j.split_at_mut(jj * n);
            let c1 = &mut a[(jj - 1) * n..jj * n];
            let c2 = &mut bcol[..n];
            for k in 0..n {
                let t1 = c1[k];
                let t2 = c2[k];
                c1[k] = t1 * cc + t2 * ss;
                c2[k] = xny * (t1 + c1[k]) - t2;
            }
        }
        let col = *iq;
        for i in 0..=col {
            self.r[col * n + i] = self.d[i];
        }
        *iq += 1;
        let diag = self.d[col].abs();
        if diag <= EPS * *r_norm {
            // Linearly dependent on the active rows: cannot happen with z ≠ 0; treat as failure.
            *iq -= 1;
            return false;
        }
        *r_norm = r_norm.max(diag);
        true
    }

    /// Removes active row number `l` (position in the active list).
    fn delete(&mut self, l: usize, iq: &mut usize) {
        let n = self.n;
        let row = self.act[l];
        self.is_active[row] = false;
        self.act.remove(l);
        for i in l..*iq - 1 {
            self.u[i] = self.u[i + 1];
            for jrow in 0..n {
                self.r[i * n + jrow] = self.r[(i + 1) * n + jrow];
            }
        }
        self.u[*iq - 1] = self.u[*iq];
        self.u[*iq] = 0.0;
        for jrow in 0..n {
            self.r[(*iq - 1) * n + jrow] = 0.0;
        }
        *iq -= 1;
        if *iq == 0 {
            return;
        }
        for jj in l..*iq {
            let mut cc = self.r[jj * n + jj];
            let mut ss = self.r[jj * n + jj + 1];
            let h = (cc * cc + ss * ss).sqrt();
            if h == 0.0 {
                continue;
            }
            cc /= h;
            ss /= h;
            self.r[jj * n + jj + 1] = 0.0;
            if cc < 0.0 {
                self.r[jj * n + jj] = -h;
                cc = -cc;
                ss = -ss;
            } else {
                self.r[jj * n + jj] = h;
            }
            let xny = ss / (1.0 + cc);
            for k in jj + 1..*iq {
                let t1 = self.r[k * n + jj];
                let t2 = self.r[k * n + jj + 1];
                self.r[k * n + jj] = t1 * cc + t2 * ss;
                self.r[k * n + jj + 1] = xny * (t1 + self.r[k * n + jj]) - t2;
            }
            let (a, bcol) = self.j.split_at_mut((jj + 1) * n);
            let c1 = &mut a[jj * n..(jj + 1) * n];
            let c2 = &mut bcol[..n];
            for k in 0..n {
                let t1 = c1[k];
                let t2 = c2[k];
                c1[k] = t1 * cc + t2 * ss;
                c2[k] = xny * (c1[k] + t1) - t2;
            }
        }
    }

    /// The solve behind [`QpSolver::solve`] (`warm_tag` = [`RowTag::shifted`]: the rows active
    /// at the previous control step, one step later) and [`QpSolver::resolve`] (the same rows).
    fn solve_from(
        &mut self,
        qp: &MpcQp,
        u: &mut [f64],
        warm_tag: fn(RowTag) -> Option<RowTag>,
    ) -> QpStats {
        self.load(qp.n, &qp.a, &qp.b, &qp.lb, &qp.ub);
        self.elastic = qp.elastic;
        // Warm start: rows active last time, one step later in the horizon. An elastic QP
        // first holds its share at λ = 0, so that it follows the plain QP's path until that
        // proves infeasible.
        self.warm.clear();
        if qp.elastic {
            self.warm.push(qp.rows() + 2 * qp.n - 1);
        }
        for t in &self.prev_tags {
            if let Some(s) = warm_tag(*t) {
                if let Some(i) = qp.tags.iter().position(|x| *x == s) {
                    self.warm.push(i);
                }
            }
        }
        let stats = self.run(&qp.h, &qp.c, &qp.a[..qp.rows() * qp.n], u);
        self.prev_tags.clear();
        if stats.status == QpStatus::Solved {
            let m = qp.rows();
            for &i in &self.act {
                if i < m {
                    self.prev_tags.push(qp.tags[i]);
                }
            }
        }
        stats
    }

    /// Tags of the rows active after the last solve (bounds excluded).
    pub fn active_tags(&self) -> &[RowTag] {
        &self.prev_tags
    }
}

impl QpSolver for ActiveSet {
    fn name(&self) -> &'static str {
        "active-set"
    }

    fn solve(&mut self, qp: &MpcQp, u: &mut [f64]) -> QpStats {
        self.solve_from(qp, u, RowTag::shifted)
    }

    fn resolve(&mut self, qp: &MpcQp, u: &mut [f64]) -> QpStats {
        self.solve_from(qp, u, Some)
    }

    fn reset(&mut self) {
        self.prev_tags.clear();
    }

    fn reserve(&mut self, n: usize, rows: usize) {
        let total = rows + 2 * n;
        self.rhs.reserve(total);
        self.norms.reserve(total);
        self.is_active.reserve(total);
        for v in [&mut self.j, &mut self.r, &mut self.l] {
            v.reserve(n * n);
        }
        for v in [&mut self.d, &mut self.z, &mut self.rv, &mut self.np] {
            v.reserve(n);
        }
        self.u.reserve(n + 1);
        self.act.reserve(n + 1);
        self.prev_tags.reserve(n + 1);
        self.warm.reserve(n + 1);
    }
}

/// In-place Cholesky H = L Lᵀ of a row-major n×n matrix (lower triangle written, upper left
/// as is); false when H is not (numerically) positive definite.
pub fn cholesky_lower(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let (upper, lower) = a.split_at_mut((j + 1) * n);
        let rowj = &mut upper[j * n..];
        let d = rowj[j] - rowj[..j].iter().map(|v| v * v).sum::<f64>();
        if d.is_nan() || d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        rowj[j] = d;
        let rj = &rowj[..j];
        // The rows below, `TILE` at a time: independent sums in flight instead of one
        // chain of dependent additions, each still summed in the order of k (the rounding of
        // one row at a time, so L is the same bit for bit).
        let mut blocks = lower.chunks_exact_mut(TILE * n);
        for block in &mut blocks {
            let rows: [&[f64]; TILE] = std::array::from_fn(|q| &block[q * n..q * n + j]);
            let acc = tile_dots(&rows, rj);
            // The divisions as one vector operation.
            let mut x: [f64; TILE] = std::array::from_fn(|q| block[q * n + j]);
            for (x, a) in x.iter_mut().zip(&acc) {
                *x = (*x - a) / d;
            }
            for (q, x) in x.iter().enumerate() {
                block[q * n + j] = *x;
            }
        }
        for ri in blocks.into_remainder().chunks_exact_mut(n) {
            let s = ri[j] - ri[..j].iter().zip(rj).map(|(x, y)| x * y).sum::<f64>();
            ri[j] = s / d;
        }
    }
    true
}

/// `TILE` dot products rᵀv at once, each summed in the order of its entries from −0 as
/// [`dot`] (and Rust's `sum`) does, so each is bit for bit that dot product; the sums run side
/// by side instead of as one chain of dependent additions.
#[inline]
fn tile_dots(rows: &[&[f64]; TILE], v: &[f64]) -> [f64; TILE] {
    // (Lengths stated once, so that the loop below runs without bounds checks.)
    for r in rows {
        assert_eq!(r.len(), v.len());
    }
    let mut acc = [-0.0f64; TILE];
    for (k, &vk) in v.iter().enumerate() {
        for (a, r) in acc.iter_mut().zip(rows) {
            *a += r[k] * vk;
        }
    }
    acc
}

/// aᵀb over the shorter of the two, summed in order (the rounding of the solver's original
/// iterator sums, so that solutions stay bit-for-bit those of before).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>()
}

/// Whether every entry is finite: v·0 is 0 for finite v and NaN for ±∞ and NaN, so one sum
/// without early exit (which the compiler vectorises) answers it.
#[inline]
fn all_finite(v: &[f64]) -> bool {
    let mut acc = [0.0f64; 4];
    let chunks = v.chunks_exact(4);
    let rest = chunks.remainder();
    for x in chunks {
        for k in 0..4 {
            acc[k] += x[k] * 0.0;
        }
    }
    let tail: f64 = rest.iter().map(|x| x * 0.0).sum();
    (acc[0] + acc[1] + acc[2] + acc[3] + tail) == 0.0
}
