//! `--export-qp DIR`: the QP of every MPC step of a run as one JSON file per step
//! (`DIR/qp_00000.json`, …), in the controller's condensed form (the thesis' eq. 3.29 + 3.38):
//!
//! ```text
//! min_x ½ xᵀ H x + cᵀ x   s.t.   A x ≤ b,   lb ≤ x ≤ ub
//! ```
//!
//! x = U = [u₀; …; u_{M−1}] ∈ ℝ^{6M}, the joint accelerations q̈ over the horizon [rad/s²]. The
//! cost is the controller's normalised one (every term multiplied by `scale`, which does not move
//! the minimiser). There are no equality rows in this form (the double integrator is condensed
//! into H, c, A, b). docs/reference.md (QP export) describes every field. Only the controller's
//! public view is read
//! ([`crate::control::IkMpc::qp`], [`crate::control::IkMpc::solution`]); the loop is not changed.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::runner::MpcStepView;
use crate::control::qp::{MpcQp, RowKind};
use crate::{Error, Result};

/// Name of the schema written in every file.
pub const SCHEMA: &str = "twin-qp/1";

/// One exported QP (the JSON file's content).
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct QpRecord {
    /// The schema, `"twin-qp/1"`.
    pub schema: String,
    /// The problem's form, spelled out.
    pub form: String,
    /// Control step k (0-based).
    pub step: usize,
    /// Time of the measurement the QP was posed at [s].
    pub t_s: f64,
    /// Horizon M [steps].
    pub horizon: usize,
    /// Sample time T_s [s].
    pub ts: f64,
    /// Number of variables n: 6M, or 6M + 1 when `elastic`.
    pub n: usize,
    /// Whether the last variable is the elastic share λ ∈ [0, 1] of a relaxation: each row
    /// braking violates carries −dᵢ in λ's column (dᵢ: the violation), and the cost
    /// w·(λ + ½λ²) (H's last diagonal and c's last entry) makes λ the least share the rows need.
    /// Files written before it existed read as false.
    #[serde(default)]
    pub elastic: bool,
    /// Number of inequality rows m of A.
    pub m: usize,
    /// The factor every cost term was multiplied by (the normalisation to a largest Hessian
    /// diagonal of 1; it does not move the minimiser).
    pub scale: f64,
    /// H: the scaled cost's Hessian (n rows of n, symmetric positive definite).
    #[serde(rename = "H")]
    pub h: Vec<Vec<f64>>,
    /// c: the scaled cost's linear term (n numbers).
    pub c: Vec<f64>,
    /// A: the inequality rows (m rows of n): position, velocity and viability limits, obstacle and
    /// self-collision dampers, linearised at this step; every row is "≤".
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    /// b: the right-hand sides of A (m numbers).
    pub b: Vec<f64>,
    /// lb: lower bounds on x, the controller's acceleration limits (n numbers) [rad/s²].
    pub lb: Vec<f64>,
    /// ub: upper bounds on x, the controller's acceleration limits (n numbers) [rad/s²].
    pub ub: Vec<f64>,
    /// What each row of A stands for (`position-upper`, …, `obstacle`, `self-collision`).
    pub row_kind: Vec<String>,
    /// Per row of A, the predicted step s (1…M) it constrains.
    pub row_step: Vec<usize>,
    /// Per row of A, the controller's row identity (`RowTag`: kind, two indices, step), which
    /// the active-set warm start follows from one step to the next (`twin qp-bench`). Files
    /// written before it existed read as empty.
    #[serde(default)]
    pub row_tag: Vec<u32>,
    /// The input sequence the controller applied: the QP's solution (clipped to the bounds), or
    /// the braking sequence when `fallback`.
    pub x: Vec<f64>,
    /// ½ xᵀHx + cᵀx at `x`.
    pub objective: f64,
    /// Largest violation max(Ax − b, x − ub, lb − x) at `x` (≤ 0: feasible).
    pub max_violation: f64,
    /// The QP solver: `active-set` or `clarabel`.
    pub solver: String,
    /// The solver's status: `solved`, `infeasible`, `max-iterations` or `numerical-error`.
    pub status: String,
    /// The solver's iterations.
    pub iterations: usize,
    /// Whether the braking fallback was applied.
    pub fallback: bool,
    /// Whether the solution needed relaxation: an elastic QP whose share λ came out above 0.
    pub relaxed: bool,
    /// Wall time of the QP build [µs].
    pub build_us: f64,
    /// Wall time of the QP solve [µs].
    pub solve_us: f64,
    /// Wall time of the whole MPC step [µs].
    pub step_us: f64,
}

/// The export's spelling of a row kind.
fn kind_name(k: u8) -> &'static str {
    const KINDS: [(RowKind, &str); 8] = [
        (RowKind::PositionUpper, "position-upper"),
        (RowKind::PositionLower, "position-lower"),
        (RowKind::VelocityUpper, "velocity-upper"),
        (RowKind::VelocityLower, "velocity-lower"),
        (RowKind::ViabilityUpper, "viability-upper"),
        (RowKind::ViabilityLower, "viability-lower"),
        (RowKind::Obstacle, "obstacle"),
        (RowKind::SelfCollision, "self-collision"),
    ];
    KINDS
        .iter()
        .find(|(r, _)| *r as u8 == k)
        .map_or("unknown", |(_, n)| n)
}

/// Rows of a row-major `rows × n` matrix.
fn rows_of(v: &[f64], n: usize) -> Vec<Vec<f64>> {
    if n == 0 {
        return Vec::new();
    }
    v.chunks(n).map(<[f64]>::to_vec).collect()
}

impl QpRecord {
    /// The record of the step `view` shows, taken at control step `step`, time `t_s`.
    pub fn of(step: usize, t_s: f64, view: &MpcStepView) -> QpRecord {
        let qp: &MpcQp = view.controller.qp();
        let mut x = view.controller.solution().to_vec();
        if qp.elastic {
            x.push(view.controller.relaxation_share());
        }
        let d = &view.output.diag;
        QpRecord {
            schema: SCHEMA.into(),
            form: "min 0.5 x'Hx + c'x s.t. A x <= b, lb <= x <= ub".into(),
            step,
            t_s,
            horizon: qp.horizon,
            ts: qp.ts,
            n: qp.n,
            elastic: qp.elastic,
            m: qp.rows(),
            scale: qp.scale,
            h: rows_of(&qp.h, qp.n),
            c: qp.c.clone(),
            a: rows_of(&qp.a, qp.n),
            b: qp.b.clone(),
            lb: qp.lb.clone(),
            ub: qp.ub.clone(),
            row_kind: qp.tags.iter().map(|t| kind_name(t.kind()).into()).collect(),
            row_step: qp.tags.iter().map(|t| t.step()).collect(),
            row_tag: qp.tags.iter().map(|t| t.0).collect(),
            objective: qp.objective(&x),
            max_violation: qp.max_violation(&x),
            x,
            solver: view.controller.solver_kind().name().into(),
            status: serde_json::to_value(d.status)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default(),
            iterations: d.iterations,
            fallback: d.fallback,
            relaxed: d.relaxed,
            build_us: d.build_us,
            solve_us: d.solve_us,
            step_us: d.step_us,
        }
    }
}

/// Writes the QPs of a run into a folder: every `every`-th MPC step, at most `max` files.
pub struct QpExporter {
    dir: PathBuf,
    every: usize,
    max: usize,
    written: usize,
}

fn io_err(path: &Path, source: std::io::Error) -> Error {
    Error::write(path, source)
}

impl QpExporter {
    /// An exporter into `dir` (created and proved writable, so that a bad folder fails before
    /// the run); `every` ≥ 1.
    pub fn new(dir: &Path, every: usize, max: usize) -> Result<QpExporter> {
        if every == 0 {
            return Err(Error::invalid("--export-qp-every", "0 must be at least 1"));
        }
        super::record::prepare_output_dir(dir)?;
        Ok(QpExporter {
            dir: dir.to_path_buf(),
            every,
            max,
            written: 0,
        })
    }

    /// Files written so far.
    pub fn written(&self) -> usize {
        self.written
    }

    /// Writes `DIR/qp_KKKKK.json` for control step `k` when it is due.
    pub fn record(&mut self, k: usize, t_s: f64, view: &MpcStepView) -> Result<()> {
        if !k.is_multiple_of(self.every) || self.written >= self.max {
            return Ok(());
        }
        let rec = QpRecord::of(k, t_s, view);
        let path = self.dir.join(format!("qp_{k:05}.json"));
        let text = serde_json::to_string(&rec).map_err(|e| Error::serialize("QP export", e))?;
        std::fs::write(&path, text).map_err(|e| io_err(&path, e))?;
        self.written += 1;
        Ok(())
    }
}
