//! `twin qp-bench DIR`: the project's QP solver on QPs a run exported (`--export-qp DIR`, one
//! `qp_KKKKK.json` per step, [`QpRecord`]), cold and warm, so that anyone can hold it against
//! another solver on the same files (docs/reference.md shows daqp from Python).
//!
//! * **cold**: a fresh solver state for every QP (no active set carried over);
//! * **warm**: the files in step order through one solver, each QP warm-started from the rows
//!   active at the previous file's solution, shifted one predicted step, as the controller does
//!   from one control step to the next. With `--export-qp-every 1` that is the controller's own
//!   warm start; with every k-th step it starts from a k-step-old active set.
//!
//! Each time is the median of `reps` solves of the same QP from the same starting state (the
//! solver state is cloned before the timed solve, so every repetition starts alike), in µs of
//! wall time on one thread. Loading, the clone and the check are outside the timer.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use super::median;
use crate::control::qp::{ActiveSet, MpcQp, QpSolver, QpStatus, RowTag};
use crate::sim::qp_export::QpRecord;
use crate::{Error, Result};

/// At most this many files are read from one folder.
pub const MAX_FILES: usize = 100_000;

/// The largest exported QP file read [bytes] (a horizon of 20 with 1000 rows is about 3 MiB).
const QP_FILE_LIMIT: u64 = 64 * 1024 * 1024;

/// Median and 95th percentile of a set of times [µs].
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Spread {
    /// Median [µs].
    pub median_us: f64,
    /// 95th percentile (nearest rank) [µs].
    pub p95_us: f64,
}

/// One QP's times.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct QpTiming {
    /// The file's name.
    pub file: String,
    /// Cold solve [µs].
    pub cold_us: f64,
    /// Warm-started solve [µs].
    pub warm_us: f64,
    /// Iterations of the cold solve (constraint additions and removals).
    pub iterations: usize,
    /// Iterations of the warm solve.
    pub warm_iterations: usize,
    /// |objective of the cold solve − the file's objective|, relative to 1 + |file's|: how
    /// closely the re-solve reproduces what the controller found (only where it was solved).
    pub objective_gap: Option<f64>,
}

/// What `twin qp-bench` prints (`--json`).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct QpBenchReport {
    /// The solver.
    pub solver: String,
    /// QPs solved.
    pub qps: usize,
    /// Repetitions per QP.
    pub reps: usize,
    /// Cold solves.
    pub cold: Spread,
    /// Warm-started solves.
    pub warm: Spread,
    /// QPs the solver did not solve (infeasible, out of iterations; the controller relaxes or
    /// brakes there).
    pub unsolved: usize,
    /// Each QP.
    pub per_qp: Vec<QpTiming>,
}

impl QpBenchReport {
    /// The table `twin qp-bench` prints.
    pub fn table(&self) -> String {
        let gap = self
            .per_qp
            .iter()
            .filter_map(|q| q.objective_gap)
            .fold(0.0f64, f64::max);
        format!(
            "{} QPs, {} solver, median of {} solves each ({} not solved)\n\
             cold  median {:8.2} µs  p95 {:8.2} µs\n\
             warm  median {:8.2} µs  p95 {:8.2} µs\n\
             largest relative objective gap to the exported solution {:.1e}\n",
            self.qps,
            self.solver,
            self.reps,
            self.unsolved,
            self.cold.median_us,
            self.cold.p95_us,
            self.warm.median_us,
            self.warm.p95_us,
            gap
        )
    }
}

/// The exported QP files of `dir` (`*.json` with the `twin-qp/1` schema), sorted by name (the
/// step order).
pub fn qp_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files = Vec::new();
    for e in entries {
        let e = e.map_err(|source| Error::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let p = e.path();
        if p.extension().is_some_and(|x| x == "json") && p.is_file() {
            files.push(p);
            if files.len() > MAX_FILES {
                return Err(Error::invalid(
                    format!("qp-bench {}", dir.display()),
                    format!("more than {MAX_FILES} QP files"),
                ));
            }
        }
    }
    if files.is_empty() {
        return Err(Error::invalid(
            format!("qp-bench {}", dir.display()),
            "no *.json QP files (write them with --export-qp DIR)",
        ));
    }
    files.sort();
    Ok(files)
}

/// Reads one exported QP and checks its shapes and numbers.
pub fn load_qp(path: &Path) -> Result<(QpRecord, MpcQp)> {
    let text = crate::input::read_text(path, QP_FILE_LIMIT, "an exported QP")?;
    let bad = |why: String| Error::invalid(format!("QP file {}", path.display()), why);
    let r: QpRecord = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    if r.schema != crate::sim::qp_export::SCHEMA {
        return Err(bad(format!("schema '{}', not 'twin-qp/1'", r.schema)));
    }
    let n = r.n;
    let m = r.b.len();
    let shapes_ok = n > 0
        && r.h.len() == n
        && r.h.iter().all(|row| row.len() == n)
        && r.c.len() == n
        && r.a.len() == m
        && r.a.iter().all(|row| row.len() == n)
        && r.lb.len() == n
        && r.ub.len() == n
        && (r.row_tag.is_empty() || r.row_tag.len() == m)
        && (!r.elastic || n == 6 * r.horizon + 1);
    if !shapes_ok {
        return Err(bad(
            "H, c, A, b, lb, ub, row_tag do not match n and m".into()
        ));
    }
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    if !(r.h.iter().all(|row| finite(row))
        && finite(&r.c)
        && r.a.iter().all(|row| finite(row))
        && finite(&r.b)
        && finite(&r.lb)
        && finite(&r.ub))
    {
        return Err(bad("a number is not finite".into()));
    }
    let qp = MpcQp {
        horizon: r.horizon,
        ts: r.ts,
        n,
        scale: r.scale,
        h: r.h.concat(),
        c: r.c.clone(),
        a: r.a.concat(),
        b: r.b.clone(),
        tags: if r.row_tag.is_empty() {
            // Older files: no identities, so no warm start can match (cold = warm).
            (0..m).map(|_| RowTag(0)).collect()
        } else {
            r.row_tag.iter().map(|&t| RowTag(t)).collect()
        },
        lb: r.lb.clone(),
        ub: r.ub.clone(),
        elastic: r.elastic,
        relax: if r.elastic {
            r.a.iter().map(|row| -row[n - 1]).collect()
        } else {
            Vec::new()
        },
        ..MpcQp::default()
    };
    Ok((r, qp))
}

/// The median time [µs] and the stats of `reps` solves of `qp`, each from a clone of `start`;
/// returns the solver state after one solve (for the next warm start).
fn timed(
    start: &ActiveSet,
    qp: &MpcQp,
    reps: usize,
    u: &mut [f64],
) -> (f64, crate::control::qp::QpStats, ActiveSet) {
    let mut times = Vec::with_capacity(reps);
    let mut last = None;
    for _ in 0..reps {
        let mut s = start.clone();
        let t0 = Instant::now();
        let st = s.solve(qp, u);
        times.push(t0.elapsed().as_secs_f64() * 1e6);
        last = Some((st, s));
    }
    let (st, s) = last.expect("reps ≥ 1");
    (median(&mut times), st, s)
}

/// Nearest-rank 95th percentile of `v` (sorted in place).
fn p95(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let rank = ((0.95 * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

/// `twin qp-bench DIR`: every exported QP of `dir`, cold and warm, `reps` solves each.
pub fn qp_bench(dir: &Path, reps: usize) -> Result<QpBenchReport> {
    if reps == 0 {
        return Err(Error::invalid("--reps", "0 must be at least 1"));
    }
    let files = qp_files(dir)?;
    let mut per_qp = Vec::with_capacity(files.len());
    let mut warm_state = ActiveSet::new();
    let mut unsolved = 0;
    for path in &files {
        let (rec, qp) = load_qp(path)?;
        let mut u = vec![0.0; qp.n];
        let (cold_us, cold, _) = timed(&ActiveSet::new(), &qp, reps, &mut u);
        let objective_gap =
            (cold.status == QpStatus::Solved && rec.status == "solved" && !rec.fallback)
                .then(|| (qp.objective(&u) - rec.objective).abs() / (1.0 + rec.objective.abs()));
        let (warm_us, warm, next) = timed(&warm_state, &qp, reps, &mut u);
        warm_state = next;
        if cold.status != QpStatus::Solved {
            unsolved += 1;
        }
        per_qp.push(QpTiming {
            file: path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default(),
            cold_us,
            warm_us,
            iterations: cold.iterations,
            warm_iterations: warm.iterations,
            objective_gap,
        });
    }
    let mut cold: Vec<f64> = per_qp.iter().map(|q| q.cold_us).collect();
    let mut warm: Vec<f64> = per_qp.iter().map(|q| q.warm_us).collect();
    Ok(QpBenchReport {
        solver: "active-set".into(),
        qps: per_qp.len(),
        reps,
        cold: Spread {
            median_us: median(&mut cold),
            p95_us: p95(&mut cold),
        },
        warm: Spread {
            median_us: median(&mut warm),
            p95_us: p95(&mut warm),
        },
        unsolved,
        per_qp,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_p95_by_nearest_rank() {
        let mut v = vec![5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(median(&mut v), 3.0);
        let mut v: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(median(&mut v), 10.5);
        assert_eq!(p95(&mut v), 19.0);
        assert_eq!(median(&mut []), 0.0);
    }
}
