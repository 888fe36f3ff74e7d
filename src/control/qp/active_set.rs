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

use super::{MpcQp, QpSolver, QpStats, QpStatus, RowTag};

/// A row is violated when bᵢ − aᵢᵀx < −`FEAS_TOL`·‖aᵢ‖ (scaled rows).
const FEAS_TOL: f64 = 1e-12;
/// Relative threshold below which a step direction or a new R diagonal counts as zero.
const EPS: f64 = 1e-14;

/// The Goldfarb–Idnani backend with its buffers (no allocation once warmed up).
#[derive(Debug, Default)]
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
    /// Multipliers of the active rows, u[iq] holds the one of the row being added.
    u: Vec<f64>,
    /// Active row indices.
    act: Vec<usize>,
    is_active: Vec<bool>,
    /// Warm start: tags active at the previous solve, and their row indices in this one.
    prev_tags: Vec<RowTag>,
    warm: Vec<usize>,
    /// Iteration limit (Table 4.1: MaxIterations 200); 0 = 10·(n + rows).
    pub max_iterations: usize,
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
            self.norms.push(r.iter().map(|v| v * v).sum::<f64>().sqrt());
        }
        self.norms.resize(m + 2 * n, 1.0);
    }

    #[inline]
    fn slack(&self, a: &[f64], i: usize, x: &[f64]) -> f64 {
        let n = self.n;
        let m = self.m_gen;
        if i < m {
            let r = &a[i * n..(i + 1) * n];
            self.rhs[i] - r.iter().zip(x).map(|(a, b)| a * b).sum::<f64>()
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
        } else {
            self.np.iter_mut().for_each(|v| *v = 0.0);
            if i < m + n {
                self.np[i - m] = -1.0;
            } else {
                self.np[i - m - n] = 1.0;
            }
        }
    }

    fn run(&mut self, h: &[f64], c: &[f64], a: &[f64], x: &mut [f64]) -> QpStats {
        let n = self.n;
        let mrow = self.rhs.len();
        let fail = |status| QpStats {
            status,
            iterations: 0,
            active: 0,
        };
        if h.len() != n * n
            || x.len() != n
            || h.iter()
                .chain(c)
                .chain(&self.rhs)
                .chain(a)
                .any(|v| !v.is_finite())
        {
            x.iter_mut().for_each(|v| *v = 0.0);
            return fail(QpStatus::NumericalError);
        }
        // 1. H = L Lᵀ, J = L⁻ᵀ.
        self.l.clear();
        self.l.extend_from_slice(h);
        if !cholesky_lower(&mut self.l, n) {
            x.iter_mut().for_each(|v| *v = 0.0);
            return fail(QpStatus::NumericalError);
        }
        self.j.clear();
        self.j.resize(n * n, 0.0);
        // Y = L⁻¹ (lower) column by column by forward substitution; J = Yᵀ, so column k of J
        // (column-major, at k·n…) is row k of Y: J(c, k) = Y(k, c) is stored at k·n + c.
        self.d.clear();
        self.d.resize(n, 0.0);
        for col in 0..n {
            let y = &mut self.d;
            for k in col..n {
                let lrow = &self.l[k * n + col..k * n + k];
                let acc: f64 = lrow.iter().zip(&y[col..k]).map(|(a, b)| a * b).sum();
                let rhs = if k == col { 1.0 } else { 0.0 };
                y[k] = (rhs - acc) / self.l[k * n + k];
            }
            for (k, yk) in y.iter().enumerate().skip(col) {
                self.j[k * n + col] = *yk;
            }
        }
        // 2. Unconstrained minimum x = −H⁻¹ c = −J Jᵀ c.
        self.d.clear();
        self.d.resize(n, 0.0);
        for k in 0..n {
            let col = &self.j[k * n..(k + 1) * n];
            self.d[k] = col.iter().zip(c).map(|(a, b)| a * b).sum();
        }
        for xi in x.iter_mut() {
            *xi = 0.0;
        }
        for k in 0..n {
            let dk = self.d[k];
            let col = &self.j[k * n..(k + 1) * n];
            for (xi, jv) in x.iter_mut().zip(col) {
                *xi -= jv * dk;
            }
        }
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
        let mut iq = 0usize;
        let mut r_norm = 1.0f64;
        let mut iterations = 0usize;
        let max_it = if self.max_iterations > 0 {
            self.max_iterations
        } else {
            10 * (n + mrow)
        };
        let mut warm_pos = 0usize;

        loop {
            // Step 1: choose a violated row (warm-start rows first, then the most violated).
            let mut p = usize::MAX;
            while warm_pos < self.warm.len() {
                let i = self.warm[warm_pos];
                warm_pos += 1;
                if !self.is_active[i]
                    && self.norms[i] > 0.0
                    && self.slack(a, i, x) < -FEAS_TOL * self.norms[i]
                {
                    p = i;
                    break;
                }
            }
            if p == usize::MAX {
                let mut worst = 0.0;
                for i in 0..mrow {
                    if self.is_active[i] || self.norms[i] == 0.0 {
                        continue;
                    }
                    let s = self.slack(a, i, x) / self.norms[i];
                    if s < -FEAS_TOL && s < worst {
                        worst = s;
                        p = i;
                    }
                }
            }
            if p == usize::MAX {
                return QpStats {
                    status: QpStatus::Solved,
                    iterations,
                    active: iq,
                };
            }
            // n⁺ = −a_p (GI's rows are nᵀx ≥ b′).
            self.load_normal(a, p);
            self.u[iq] = 0.0;
            let mut sp = self.slack(a, p, x); // < 0
            loop {
                iterations += 1;
                if iterations > max_it {
                    return QpStats {
                        status: QpStatus::MaxIterations,
                        iterations,
                        active: iq,
                    };
                }
                // Step 2a: d = Jᵀ n⁺, z = J₂ d₂, r = R⁻¹ d₁.
                for k in 0..n {
                    let col = &self.j[k * n..(k + 1) * n];
                    self.d[k] = col.iter().zip(&self.np).map(|(a, b)| a * b).sum();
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
                // Step 2b: partial step t1 (a row leaves), full step t2.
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
                let zz: f64 = self.z.iter().map(|v| v * v).sum();
                let zn: f64 = self.z.iter().zip(&self.np).map(|(a, b)| a * b).sum();
                let t2 = if zz > EPS * EPS && zn > 0.0 {
                    -sp / zn
                } else {
                    f64::INFINITY
                };
                let t = t1.min(t2);
                if !t.is_finite() {
                    return QpStats {
                        status: QpStatus::Infeasible,
                        iterations,
                        active: iq,
                    };
                }
                if !t2.is_finite() {
                    // Dual step only: drop row l.
                    for k in 0..iq {
                        self.u[k] -= t * self.rv[k];
                    }
                    self.u[iq] += t;
                    self.delete(l, &mut iq);
                    continue;
                }
                // Primal and dual step.
                for (xi, zi) in x.iter_mut().zip(&self.z) {
                    *xi += t * zi;
                }
                for k in 0..iq {
                    self.u[k] -= t * self.rv[k];
                }
                self.u[iq] += t;
                if t2 <= t1 {
                    // Full step: p joins the active set.
                    if !self.add(&mut iq, &mut r_norm) {
                        return QpStats {
                            status: QpStatus::Infeasible,
                            iterations,
                            active: iq,
                        };
                    }
                    self.act.push(p);
                    self.is_active[p] = true;
                    break;
                }
                // Partial step: row l leaves, p is retried.
                self.delete(l, &mut iq);
                sp = self.slack(a, p, x);
            }
        }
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
        self.load(qp.n, &qp.a, &qp.b, &qp.lb, &qp.ub);
        // Warm start: rows active last time, one step later in the horizon.
        self.warm.clear();
        for t in &self.prev_tags {
            if let Some(s) = t.shifted() {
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
        let rowj = &mut a[j * n..(j + 1) * n];
        let d = rowj[j] - rowj[..j].iter().map(|v| v * v).sum::<f64>();
        if d.is_nan() || d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        rowj[j] = d;
        for i in j + 1..n {
            let (upper, lower) = a.split_at_mut(i * n);
            let rj = &upper[j * n..j * n + j];
            let ri = &mut lower[..n];
            let s = ri[j] - ri[..j].iter().zip(rj).map(|(x, y)| x * y).sum::<f64>();
            ri[j] = s / d;
        }
    }
    true
}
