//! What a run did: `summary.json`, `trajectory.csv` (one row per control step, every column named
//! in the header) and `distances.csv`; docs/reference.md describes each field and column.
//! Every file is written atomically (a temporary `.NAME.tmp` in the same folder, then a rename),
//! and a run's three together ([`write_run`]); [`prepare_output_dir`] proves an output folder
//! writable before a run.

use std::io::Write;
use std::path::Path;

use nalgebra::Vector6;
use serde::Serialize;

use super::config::RunConfig;
use crate::robot::{Chain, JointVector, N_JOINTS};
use crate::world::truth::N_BODIES;
use crate::world::{Scenario, Task, TruthStep, TruthSummary};
use crate::{Error, Result};

/// Timings collected during a run (each entry one call).
#[derive(Clone, Debug, Default)]
pub struct Stats {
    /// Wall time of each MPC step, QP build and solve (`mpc_step_us` in `summary.json`) [µs].
    pub mpc_us: Vec<f64>,
    /// Wall time of each planner call (`planner_ms` in `summary.json`) [ms].
    pub planner_ms: Vec<f64>,
    /// Wall time of each LiDAR scan, the casts of every LiDAR that scanned in the step together
    /// (`lidar_scan_us` in `summary.json`) [µs].
    pub lidar_us: Vec<f64>,
    /// Simulated time at the end of the run (`sim_time_s`) [s].
    pub sim_time: f64,
    /// Distance from the end effector to the current goal at the end of the run (`final_error_m`)
    /// [m].
    pub final_error: f64,
    /// What touched first (body index 0–6 and the obstacle, ground or other body).
    pub first_contact: Option<String>,
    /// When each goal was reached (the target, then home) [s].
    pub goal_times: Vec<f64>,
}

/// One control step of `trajectory.csv`.
#[derive(Clone, Debug)]
pub struct StepRow {
    /// Time at the end of the step (`t_s`) [s].
    pub t: f64,
    /// Measured joint positions (`q1` … `q6`) [rad].
    pub q: JointVector,
    /// Measured joint velocities (`qd1` … `qd6`) [rad/s].
    pub qd: JointVector,
    /// The MPC's commanded accelerations q̈(k) (`qdd1` … `qdd6`) [rad/s²].
    pub qdd: JointVector,
    /// End-effector pose [p; ZYZ] from FK of the measured joints (`ee_x` … `ee_psi`) [m, rad].
    pub ee: Vector6<f64>,
    /// The planner's segment sampled at `t` as [p; ZYZ] (`ref_x` … `ref_psi`) [m, rad].
    pub reference: Vector6<f64>,
    /// Smallest distance from an obstacle point the controller was given to its link as the
    /// dampers see it (the link segment, or the joint origin) [m] (∞: none; `perceived_min_m`,
    /// empty when infinite).
    pub perceived_m: f64,
    /// True clearance robot → obstacles and ground [m]; negative: penetration (`true_clearance_m`).
    pub clearance_m: f64,
    /// True smallest distance between non-adjacent bodies (`true_self_clearance_m`) [m].
    pub self_clearance_m: f64,
    /// Wall time of this step's MPC call, QP build and solve [µs].
    pub mpc_us: f64,
    /// Whether the braking fallback was applied at this step ( 0/1).
    pub fallback: bool,
    /// The planner's security distance d_s for the current segment [m] (before the loop adds
    /// its body margin for the MPC).
    pub d_security_m: f64,
}

/// Median, 99th percentile and maximum.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Spread {
    /// Median (the 50th percentile, nearest rank).
    pub median: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum (0 for no samples).
    pub max: f64,
}

/// Median and maximum.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct MedMax {
    /// Median (the 50th percentile, nearest rank).
    pub median: f64,
    /// Maximum (0 for no samples).
    pub max: f64,
}

/// `t` rounded to the microsecond [s].
fn micro(t: f64) -> f64 {
    (t * 1e6).round() / 1e6
}

/// The `q` quantile of `sorted` by nearest rank (0 for no samples).
pub(crate) fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

impl Spread {
    /// The median, 99th percentile and maximum of `v` (all 0 when `v` is empty).
    pub fn of(v: &[f64]) -> Spread {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        Spread {
            median: quantile(&s, 0.5),
            p99: quantile(&s, 0.99),
            max: s.last().copied().unwrap_or(0.0),
        }
    }
}

impl MedMax {
    /// The median and maximum of `v` (both 0 when `v` is empty).
    pub fn of(v: &[f64]) -> MedMax {
        let s = Spread::of(v);
        MedMax {
            median: s.median,
            max: s.max,
        }
    }
}

/// `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Seed of the random obstacles.
    pub seed: u64,
    /// The plant that closed the loop: `physics` or `ideal`.
    pub plant: String,
    /// The QP solver: `active-set` or `clarabel`.
    pub solver: String,
    /// The MPC horizon M [steps].
    pub horizon: usize,
    /// The LiDAR period [s]; `None` (JSON null) when it scans every control step.
    pub lidar_period_s: Option<f64>,
    /// The damper points: `Segments` or `JointOrigins`.
    pub link_model: String,
    /// The task: `reach_and_return` or `reach`.
    pub task: String,
    /// Whether the end effector came within `goal_tolerance_m` of the target.
    pub reached_target: bool,
    /// Whether it then came back within `goal_tolerance_m` of p_init; false for `reach`.
    pub returned_home: bool,
    /// When the target was reached [s]; `None` (JSON null) when it was not.
    pub time_to_target_s: Option<f64>,
    /// How long the return took, from the target to home [s]; `None` (JSON null) when the arm
    /// did not return (or the task is `reach`).
    pub time_to_home_s: Option<f64>,
    /// The goal tolerance the goals were judged with [m].
    pub goal_tolerance_m: f64,
    /// Distance from the end effector to the current goal at the end of the run [m].
    pub final_error_m: f64,
    /// Simulated time [s].
    pub sim_time_s: f64,
    /// Wall time of the run [s] (not deterministic).
    pub wall_time_s: f64,
    /// `sim_time_s / wall_time_s` (0 when no wall time passed).
    pub real_time_factor: f64,
    /// Plans made: local segments and joint paths (a route or the way home counts once,
    /// however many half-second stretches it is driven in).
    pub segments: usize,
    /// Steps in which an arm body truly touched or penetrated an obstacle or the ground.
    pub collisions: usize,
    /// Steps in which two non-adjacent bodies touched.
    pub self_collisions: usize,
    /// Smallest true distance from the arm to obstacles and ground [m]; negative: penetration
    /// depth.
    pub min_clearance_m: f64,
    /// Smallest true distance between non-adjacent bodies [m].
    pub min_self_clearance_m: f64,
    /// Time of the first collision [s]; `None` (JSON null) when there was none.
    pub first_contact_time_s: Option<f64>,
    /// What touched first: body index (0 base … 6 flange) and what it touched.
    pub first_contact: Option<String>,
    /// Steps in which a joint's position, velocity or acceleration left its limit by more than 1 %.
    pub limit_violations: usize,
    /// MPC steps whose QP failed or stayed infeasible after relaxation, so that the braking
    /// fallback was applied.
    pub qp_failures: usize,
    /// MPC steps whose elastic QP needed a share of the relaxation towards braking (not
    /// failures).
    pub qp_relaxed: usize,
    /// Wall time of one MPC step, QP build and solve: median, p99, max [µs].
    pub mpc_step_us: Spread,
    /// Wall time of one planner call: median, max [ms].
    pub planner_ms: MedMax,
    /// Wall time of one LiDAR scan: median, max [µs].
    pub lidar_scan_us: MedMax,
    /// Whether the run did its task: every goal reached, no collision, no self-collision, no limit
    /// violation.
    pub success: bool,
    /// Why not, when it did not (the first reason).
    pub failure: Option<String>,
    /// With `--oracle`: whether the oracle ([`super::oracle`]) found the scene solvable; absent
    /// without.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solvable: Option<bool>,
    /// The evaluator's counts and extremes (see [`TruthSummary`]).
    pub truth: TruthSummary,
    /// The limits and distances the run was held to (what `twin report` draws as limit lines).
    pub constraints: ConstraintSummary,
    /// Every setting of the run (`twin config`'s keys, `--set` overrides applied), so that a
    /// summary says exactly how it was produced.
    pub config: RunConfig,
}

/// The limits and security distances of a run, as `summary.json` records them for reports.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ConstraintSummary {
    /// Lower joint position limits of the chain [rad].
    pub q_min: [f64; N_JOINTS],
    /// Upper joint position limits of the chain [rad].
    pub q_max: [f64; N_JOINTS],
    /// Velocity limits the truth checks (Table 1.1) [rad/s].
    pub qd_max: [f64; N_JOINTS],
    /// Acceleration limits the truth checks (Table 1.1) [rad/s²].
    pub qdd_max: [f64; N_JOINTS],
    /// The planner's security distance d̄_s (reduced by `relax_inside` near the target) [m].
    pub d_security_m: f64,
    /// What the loop adds to the planner's distances before they reach the MPC [m].
    pub body_margin_m: f64,
    /// Security distance of the self-collision dampers [m].
    pub self_d_security_m: f64,
}

impl ConstraintSummary {
    /// The constraints of `config` on the MyCobot280 chain.
    pub fn of(config: &RunConfig) -> ConstraintSummary {
        let (q_min, q_max) = Chain::mycobot280().position_limits();
        ConstraintSummary {
            q_min,
            q_max,
            qd_max: config.limits.qd_max,
            qdd_max: config.limits.qdd_max,
            d_security_m: config.planner.d_security,
            body_margin_m: config.body_margin,
            // The distance the self-collision dampers in use keep: between the bodies' surfaces
            // (`mpc.self_bodies`), or between the thesis' joint-origin pairs.
            self_d_security_m: if config.mpc.self_bodies {
                config.mpc.self_body_d_s
            } else {
                config.mpc.self_d_s
            },
        }
    }
}

impl RunSummary {
    #[allow(clippy::too_many_arguments)]
    /// The summary of a finished run: its goals `reached` (target, then home), timings `stats`,
    /// plan
    /// count, `truth`, QP counts and the loop's own `failure` reason (superseded by a collision,
    /// self-collision or limit violation; cleared when every goal was reached), `wall` [s].
    pub fn new(
        scenario: &Scenario,
        seed: u64,
        config: &RunConfig,
        reached: &[bool],
        stats: Stats,
        segments: usize,
        truth: &TruthSummary,
        qp_failures: usize,
        qp_relaxed: usize,
        failure: Option<String>,
        wall: f64,
    ) -> RunSummary {
        let reached_target = reached.first().copied().unwrap_or(false);
        let returned_home = match scenario.task {
            Task::ReachAndReturn => reached.get(1).copied().unwrap_or(false),
            Task::Reach => false,
        };
        let done = reached.iter().all(|&r| r);
        let mut reason = failure;
        if truth.collisions > 0 {
            reason = Some(format!(
                "collision: {} steps in contact, first at t = {:.2} s ({}; min clearance {:.4} m)",
                truth.collisions,
                truth.first_contact_time_s.unwrap_or(f64::NAN),
                stats.first_contact.as_deref().unwrap_or("?"),
                truth.min_clearance_m
            ));
        } else if truth.self_collisions > 0 {
            reason = Some(format!(
                "self-collision in {} steps ({})",
                truth.self_collisions,
                stats.first_contact.as_deref().unwrap_or("?")
            ));
        } else if truth.limit_violations > 0 {
            // The task asks for the limits kept as much as for contact-free motion.
            reason = Some(format!(
                "limit violation in {} steps (position {}, velocity {}, acceleration {})",
                truth.limit_violations,
                truth.position_violations,
                truth.velocity_violations,
                truth.acceleration_violations
            ));
        } else if done {
            reason = None;
        } else if reason.is_none() {
            reason = Some("goal not reached".into());
        }
        RunSummary {
            scenario: scenario.name.clone(),
            seed,
            plant: config.plant.name().into(),
            solver: config.solver.name().into(),
            horizon: config.mpc.horizon,
            lidar_period_s: (config.lidar.period > 0.0).then_some(config.lidar.period),
            link_model: config.mpc.link_model.name().into(),
            task: scenario.task.as_str().into(),
            reached_target,
            returned_home,
            // Rounded to the microsecond: k·T_s, not its last bits.
            time_to_target_s: stats.goal_times.first().map(|t| micro(*t)),
            time_to_home_s: match stats.goal_times.as_slice() {
                [a, b, ..] if returned_home => Some(micro(b - a)),
                _ => None,
            },
            goal_tolerance_m: config.goal_tolerance,
            final_error_m: stats.final_error,
            sim_time_s: stats.sim_time,
            wall_time_s: wall,
            real_time_factor: if wall > 0.0 {
                stats.sim_time / wall
            } else {
                0.0
            },
            segments,
            collisions: truth.collisions,
            self_collisions: truth.self_collisions,
            min_clearance_m: truth.min_clearance_m,
            min_self_clearance_m: truth.min_self_clearance_m,
            first_contact_time_s: truth.first_contact_time_s,
            first_contact: stats.first_contact.clone(),
            limit_violations: truth.limit_violations,
            qp_failures,
            qp_relaxed,
            mpc_step_us: Spread::of(&stats.mpc_us),
            planner_ms: MedMax::of(&stats.planner_ms),
            lidar_scan_us: MedMax::of(&stats.lidar_us),
            success: reason.is_none(),
            failure: reason,
            solvable: None,
            truth: truth.clone(),
            constraints: ConstraintSummary::of(config),
            config: config.clone(),
        }
    }

    /// A short human summary.
    pub fn text(&self) -> String {
        format!(
            "{} (seed {}, {} plant, {}, M = {}): {}\n  target reached {}, returned home {}, final error {:.4} m\n  \
             {} segments, sim {:.2} s in {:.2} s wall ({:.0}× real time)\n  \
             collisions {}, self-collisions {}, min clearance {:.4} m, min self clearance {:.4} m\n  \
             limit violations {}, QP fallbacks {} (relaxed dampers in {} steps)\n  MPC step median {:.0} µs (p99 {:.0}, max {:.0}); planner median {:.2} ms (max {:.2}); scan median {:.0} µs\n",
            self.scenario,
            self.seed,
            self.plant,
            self.solver,
            self.horizon,
            match &self.failure {
                None => "SUCCESS".to_string(),
                Some(r) => format!("FAILED: {r}"),
            } + if self.solvable == Some(false) {
                " (unsolvable)"
            } else {
                ""
            },
            self.reached_target,
            self.returned_home,
            self.final_error_m,
            self.segments,
            self.sim_time_s,
            self.wall_time_s,
            self.real_time_factor,
            self.collisions,
            self.self_collisions,
            self.min_clearance_m,
            self.min_self_clearance_m,
            self.limit_violations,
            self.qp_failures,
            self.qp_relaxed,
            self.mpc_step_us.median,
            self.mpc_step_us.p99,
            self.mpc_step_us.max,
            self.planner_ms.median,
            self.planner_ms.max,
            self.lidar_scan_us.median,
        )
    }

    /// The summary without wall-clock figures (what must repeat exactly for a scenario, seed and
    /// flags on one build).
    pub fn deterministic_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(self).unwrap_or(serde_json::Value::Null);
        if let Some(o) = v.as_object_mut() {
            for k in [
                "wall_time_s",
                "real_time_factor",
                "mpc_step_us",
                "planner_ms",
                "lidar_scan_us",
            ] {
                o.remove(k);
            }
        }
        v
    }
}

fn io_err(path: &Path, source: std::io::Error) -> Error {
    Error::write(path, source)
}

/// Creates the output folder `dir` (and its parents) and proves it writable by creating and
/// deleting a probe file in it, so that a folder that cannot take a run's output is refused
/// before the run. Fails with "cannot write DIR: reason" ([`Error::Write`]).
pub fn prepare_output_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        return Err(io_err(
            dir,
            std::io::Error::other("it is a file, not a folder"),
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let probe = dir.join(format!(".twin-write-probe-{}", std::process::id()));
    let written = std::fs::write(&probe, b"probe");
    let removed = std::fs::remove_file(&probe);
    written.and(removed).map_err(|e| io_err(dir, e))
}

/// Proves that the file `path` can be written later: its folder is created and writable (an
/// error names the folder) and `path` is not a folder. The probe is the temporary name
/// [`write_file_atomic`] will use, so a name too long for the file system fails here too.
/// `path` itself is not touched.
pub fn prepare_output_file(path: &Path) -> Result<()> {
    if path.is_dir() {
        return Err(io_err(
            path,
            std::io::Error::other("it is a folder, not a file"),
        ));
    }
    let (dir, tmp) = temp_of(path)?;
    prepare_output_dir(&dir)?;
    let written = std::fs::write(&tmp, b"probe");
    let removed = std::fs::remove_file(&tmp);
    written.and(removed).map_err(|e| io_err(path, e))
}

/// The folder of `path` ("." for a bare name) and the temporary file `.NAME.tmp` beside it.
pub(crate) fn temp_of(path: &Path) -> Result<(std::path::PathBuf, std::path::PathBuf)> {
    let name = path
        .file_name()
        .ok_or_else(|| io_err(path, std::io::Error::other("it names no file")))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let mut tmp = std::ffi::OsString::from(".");
    tmp.push(name);
    tmp.push(".tmp");
    let tmp = dir.join(tmp);
    Ok((dir, tmp))
}

/// What writes one record file's content.
type Fill<'a> = Box<dyn FnOnce(&mut dyn Write) -> std::io::Result<()> + 'a>;

/// A file written under its temporary name, waiting to be renamed into place.
struct Staged {
    tmp: std::path::PathBuf,
    target: std::path::PathBuf,
}

/// Writes a file's content with `fill` to the temporary name of `target` (`.NAME.tmp` in the
/// same folder); an error names `target` and leaves no temporary behind.
fn stage(
    target: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<Staged> {
    let (_, tmp) = temp_of(target)?;
    let written = std::fs::File::create(&tmp).and_then(|f| {
        let mut w = std::io::BufWriter::new(f);
        fill(&mut w)?;
        w.flush()
    });
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(target, e));
    }
    Ok(Staged {
        tmp,
        target: target.to_path_buf(),
    })
}

/// Renames staged files into place, in order (the last one marks a whole set, e.g.
/// `summary.json`). First every target is checked not to be a folder, so the common failures
/// leave every old file untouched; on any failure the temporaries are removed, and when some
/// files were already replaced, the last target is removed too, so that the folder no longer
/// claims a whole set.
fn commit(staged: Vec<Staged>) -> Result<()> {
    let cleanup = |from: usize| {
        for s in &staged[from..] {
            let _ = std::fs::remove_file(&s.tmp);
        }
    };
    if let Some(s) = staged.iter().find(|s| s.target.is_dir()) {
        let target = s.target.clone();
        cleanup(0);
        return Err(io_err(
            &target,
            std::io::Error::other("it is a folder, not a file"),
        ));
    }
    for (i, s) in staged.iter().enumerate() {
        if let Err(e) = std::fs::rename(&s.tmp, &s.target) {
            cleanup(i);
            if i > 0 {
                if let Some(last) = staged.last() {
                    let _ = std::fs::remove_file(&last.target);
                }
            }
            return Err(io_err(&s.target, e));
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically: to `.NAME.tmp` beside it, then renamed into place, so
/// that `path` holds either its old content or the whole new one.
pub fn write_file_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    commit(vec![stage(path, |w| w.write_all(bytes))?])
}

/// The text of `summary.json`.
fn summary_text(s: &RunSummary) -> Result<String> {
    let text = serde_json::to_string_pretty(s).map_err(|e| Error::serialize("summary", e))?;
    Ok(text + "\n")
}

/// Writes `summary.json` into `dir` (created if needed), atomically (see [`write_run`]).
pub fn write_summary(dir: &Path, s: &RunSummary) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let text = summary_text(s)?;
    commit(vec![stage(&dir.join("summary.json"), |w| {
        w.write_all(text.as_bytes())
    })?])
}

/// Writes `trajectory.csv` into `dir` (created if needed), atomically.
pub fn write_trajectory(dir: &Path, rows: &[StepRow]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    commit(vec![stage(&dir.join("trajectory.csv"), |w| {
        trajectory_csv(w, rows)
    })?])
}

/// The records of a finished run into `dir`, its obstacles naming the columns of
/// `distances.csv` ([`write_run`]: all three files or none).
pub fn write_result(dir: &Path, result: &super::runner::RunResult) -> Result<()> {
    let names: Vec<String> = result
        .world
        .obstacles
        .iter()
        .map(|o| o.name.clone())
        .collect();
    write_run(
        dir,
        &result.summary,
        &result.rows,
        &names,
        &result.truth_steps,
    )
}

/// Writes the records of a run into `dir` (created if needed): `trajectory.csv`,
/// `distances.csv` and `summary.json`, each first to a temporary `.NAME.tmp` in `dir`; only when
/// all three are written are they renamed into place, `summary.json` last, so that its presence
/// marks a whole run. On a failure the temporaries are removed and the old files are left as
/// they were, except when a rename fails after another succeeded (the checks before make that
/// very unlikely): then the old `summary.json` is removed too, so that the folder does not
/// claim a run it does not hold whole.
pub fn write_run(
    dir: &Path,
    summary: &RunSummary,
    rows: &[StepRow],
    names: &[String],
    steps: &[TruthStep],
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let text = summary_text(summary)?;
    let mut staged = Vec::with_capacity(3);
    let files: [(&str, Fill); 3] = [
        ("trajectory.csv", Box::new(|w| trajectory_csv(w, rows))),
        (
            "distances.csv",
            Box::new(|w| distances_csv(w, names, steps)),
        ),
        ("summary.json", Box::new(|w| w.write_all(text.as_bytes()))),
    ];
    for (name, fill) in files {
        match stage(&dir.join(name), fill) {
            Ok(s) => staged.push(s),
            Err(e) => {
                for s in &staged {
                    let _ = std::fs::remove_file(&s.tmp);
                }
                return Err(e);
            }
        }
    }
    commit(staged)
}

/// The content of `trajectory.csv`: the header, then one line per row.
fn trajectory_csv(w: &mut dyn Write, rows: &[StepRow]) -> std::io::Result<()> {
    let mut header = vec!["t_s".to_string()];
    for name in ["q", "qd", "qdd"] {
        for j in 1..=6 {
            header.push(format!("{name}{j}"));
        }
    }
    for p in ["ee", "ref"] {
        for a in ["x", "y", "z", "phi", "theta", "psi"] {
            header.push(format!("{p}_{a}"));
        }
    }
    header.extend(
        [
            "perceived_min_m",
            "true_clearance_m",
            "true_self_clearance_m",
            "mpc_us",
            "fallback",
            "d_security_m",
        ]
        .map(String::from),
    );
    writeln!(w, "{}", header.join(","))?;
    for r in rows {
        let mut line = format!("{:.4}", r.t);
        for v in
            r.q.iter()
                .chain(r.qd.iter())
                .chain(r.qdd.iter())
                .chain(r.ee.iter())
                .chain(r.reference.iter())
        {
            line.push_str(&format!(",{v:.9}"));
        }
        let fin = |v: f64| {
            if v.is_finite() {
                format!("{v:.6}")
            } else {
                String::new()
            }
        };
        line.push_str(&format!(
            ",{},{},{},{:.1},{},{}",
            fin(r.perceived_m),
            fin(r.clearance_m),
            fin(r.self_clearance_m),
            r.mpc_us,
            r.fallback as u8,
            fin(r.d_security_m)
        ));
        writeln!(w, "{line}")?;
    }
    Ok(())
}

/// Name of arm body `b` in `distances.csv` (0 = `base`, 1…6 = `link1` … `link6`).
pub fn body_name(b: usize) -> String {
    if b == 0 {
        "base".into()
    } else {
        format!("link{b}")
    }
}

/// The header of `distances.csv` for obstacles named `names`: `t_s`, then
/// `obstacle:NAME@BODY` for every obstacle and body, `ground@BODY` for the moving bodies, and
/// `self:A@B` for every pair of non-adjacent bodies.
pub fn distances_header(names: &[String]) -> Vec<String> {
    let mut h = vec!["t_s".to_string()];
    for n in names {
        let clean: String = n
            .chars()
            .map(|c| if c == ',' || c == '@' { '_' } else { c })
            .collect();
        for b in 0..N_BODIES {
            h.push(format!("obstacle:{clean}@{}", body_name(b)));
        }
    }
    for b in 1..N_BODIES {
        h.push(format!("ground@{}", body_name(b)));
    }
    for a in 0..N_BODIES {
        for b in a + 2..N_BODIES {
            h.push(format!("self:{}@{}", body_name(a), body_name(b)));
        }
    }
    h
}

/// Writes `distances.csv` into `dir` (created if needed), atomically: per step, the true
/// distance of every arm body to every obstacle (`names`, in the scenario's order) and to the
/// ground, and between every pair of non-adjacent bodies [m]; negative is penetration. Pairs
/// farther apart than the truth's `exact_within` (0.1 m) carry a lower bound, never below
/// `exact_within`.
pub fn write_distances(dir: &Path, names: &[String], steps: &[TruthStep]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    commit(vec![stage(&dir.join("distances.csv"), |w| {
        distances_csv(w, names, steps)
    })?])
}

/// The content of `distances.csv` (see [`write_distances`]).
fn distances_csv(w: &mut dyn Write, names: &[String], steps: &[TruthStep]) -> std::io::Result<()> {
    writeln!(w, "{}", distances_header(names).join(","))?;
    let fin = |v: f64| {
        if v.is_finite() {
            format!(",{v:.5}")
        } else {
            ",".to_string()
        }
    };
    for st in steps {
        let mut line = format!("{:.4}", st.time);
        for i in 0..names.len() {
            for b in 0..N_BODIES {
                let d = st.obstacle.get(i).map_or(f64::INFINITY, |row| row[b]);
                line.push_str(&fin(d));
            }
        }
        for b in 1..N_BODIES {
            line.push_str(&fin(st.ground[b]));
        }
        for a in 0..N_BODIES {
            for b in a + 2..N_BODIES {
                line.push_str(&fin(st.self_bodies[a][b]));
            }
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}
