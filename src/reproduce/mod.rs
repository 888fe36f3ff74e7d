//! `twin reproduce --out DIR`: every experiment of the thesis' Chapter 4 and Appendix A in one
//! command, written as one Markdown report, `DIR/report.md`, with its figures beside it.
//!
//! The thesis' tables come from `assets/thesis_tables.toml` (as printed, with notes where our
//! reading of the thesis, docs/design.md "How we read the thesis", corrects or interprets
//! them); each is set beside what we measure:
//!
//! * **Table 4.1** (the QP solver's options) beside our two backends';
//! * **Table 4.2** from `twin ik-bench` (the `arc` reference, ideal and physics plants, both
//!   weight sets);
//! * **Table 4.3** (the framework's parameters) beside `--preset thesis` and the defaults;
//! * **Tables 4.4, 4.6, A.1, A.2** (each scenario's initial configuration) beside the built-in
//!   scenario's, with the outcome of its runs: segments, generation and MPC times, true
//!   distances, success over seeds, for both presets;
//! * **Tables 4.5, 4.7** (time per segment) beside the segments of the scenario's
//!   representative run.
//!
//! Three phases: ik-bench, then one representative run per scenario (the default preset, the
//! scenario's own seed, every row kept: `DIR/runs/NAME/` gets its `summary.json`, CSVs, the
//! figures of [`crate::report`] and, when a graphics adapter is there, renders of its initial
//! and final states), both one at a time so that their times are not shared with other runs;
//! then the seed sweeps, in parallel on rayon's threads. `--quick` cuts every run at
//! [`QUICK_TIME_LIMIT`], sweeps [`QUICK_SEEDS`] seeds and runs ik-bench at M = 5 only: every
//! table and figure, in seconds, with numbers that are not the experiment's.

mod markdown;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::control::ikbench::IkBenchReport;
use crate::control::SolverKind;
use crate::render::{CameraSpec, Renderer, Snapshot};
use crate::robot::{Chain, JointVector};
use crate::sim::record::{prepare_output_dir, write_file_atomic, write_result};
use crate::sim::{run, Preset, RunConfig, RunResult, RunSummary};
use crate::world::Scenario;
use crate::{Error, Result};

/// The thesis' tables and experiments (`assets/thesis_tables.toml`).
pub static THESIS_TABLES: &str = include_str!("../../assets/thesis_tables.toml");

/// Runs of `--quick` stop at this simulated time [s].
pub const QUICK_TIME_LIMIT: f64 = 3.0;
/// Seeds swept per scenario with random obstacles (`--seeds`).
pub const DEFAULT_SEEDS: u64 = 30;
/// Seeds swept with `--quick`.
pub const QUICK_SEEDS: u64 = 2;
/// Size of the renders [px].
const RENDER_SIZE: (u32, u32) = (960, 540);
/// Size of the renders with `--quick` [px].
const QUICK_RENDER_SIZE: (u32, u32) = (480, 270);

/// One table of the thesis, as printed.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct ThesisTable {
    /// Its number, as printed: `4.2`, `A.1`.
    pub number: String,
    /// Its caption.
    pub title: String,
    /// The section it is in.
    pub section: String,
    /// The built-in scenario that runs its experiment.
    #[serde(default)]
    pub scenario: Option<String>,
    /// The header, as printed.
    pub columns: Vec<String>,
    /// What each column holds, for the program (empty: none named).
    #[serde(default)]
    pub column_keys: Vec<String>,
    /// The cells, as printed, row by row.
    pub rows: Vec<Vec<String>>,
    /// What each row holds, for the program (empty: none named).
    #[serde(default)]
    pub row_keys: Vec<String>,
    /// Segments of the thesis' run (from its time table or its figures).
    #[serde(default)]
    pub segments: Option<usize>,
    /// What a cell means, and where our reading of the thesis corrects or interprets it.
    #[serde(default)]
    pub notes: Vec<String>,
}

impl ThesisTable {
    /// The cells of the row named `key` (its label first).
    pub fn row(&self, key: &str) -> Option<&[String]> {
        let i = self.row_keys.iter().position(|k| k == key)?;
        self.rows.get(i).map(Vec::as_slice)
    }

    /// The cell in row `row` and column `col` (both by key).
    pub fn cell(&self, row: &str, col: &str) -> Option<&str> {
        let j = self.column_keys.iter().position(|k| k == col)?;
        self.row(row)?.get(j).map(String::as_str)
    }

    /// The numbers of the column named `col`, row by row (NaN where a cell is not a number).
    pub fn column(&self, col: &str) -> Vec<f64> {
        let Some(j) = self.column_keys.iter().position(|k| k == col) else {
            return Vec::new();
        };
        self.rows
            .iter()
            .map(|r| r.get(j).and_then(|c| parse_value(c)).unwrap_or(f64::NAN))
            .collect()
    }
}

/// One experiment of the thesis and the scenario that runs it.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct Experiment {
    /// The built-in scenario.
    pub scenario: String,
    /// A heading.
    pub title: String,
    /// The thesis' section.
    pub section: String,
    /// The thesis' tables it fills, by number.
    pub tables: Vec<String>,
    /// What the thesis reports of its run.
    pub result: String,
    /// What it says of the distance to the obstacles, where it does.
    #[serde(default)]
    pub clearance: Option<String>,
    /// What it says of the self-collision distances, where it does.
    #[serde(default)]
    pub self_clearance: Option<String>,
    /// The thesis' figures ours correspond to, by our figure's key (`initial`, `final`,
    /// `tracking`, `joints`, `obstacle_distances`, `self_distances`).
    #[serde(default)]
    pub figures: BTreeMap<String, String>,
}

/// `assets/thesis_tables.toml`.
#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct ThesisData {
    /// The tables, in the thesis' order.
    pub table: Vec<ThesisTable>,
    /// The experiments, in the thesis' order.
    pub experiment: Vec<Experiment>,
}

impl ThesisData {
    /// Parses the shipped file.
    pub fn load() -> Result<ThesisData> {
        toml::from_str(THESIS_TABLES)
            .map_err(|e| Error::Internal(format!("assets/thesis_tables.toml: {e}")))
    }

    /// The table numbered `number`.
    pub fn table(&self, number: &str) -> Option<&ThesisTable> {
        self.table.iter().find(|t| t.number == number)
    }
}

/// A number as the thesis prints it: `0.4`, `1 s` (a unit after a space), `1.5326e-3`, `π/8`,
/// `-π/2`, `2π`; `None` for anything else.
pub fn parse_value(s: &str) -> Option<f64> {
    let s = s.trim().replace('−', "-");
    let s = s.split_whitespace().next()?;
    let (neg, body) = match s.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, s),
    };
    let v = match body.split_once('π') {
        Some((coef, rest)) => {
            let c = if coef.is_empty() {
                1.0
            } else {
                coef.parse::<f64>().ok()?
            };
            let d = match rest.strip_prefix('/') {
                Some(d) => d.parse::<f64>().ok()?,
                None if rest.is_empty() => 1.0,
                None => return None,
            };
            c * std::f64::consts::PI / d
        }
        None => body.parse::<f64>().ok()?,
    };
    v.is_finite().then_some(if neg { -v } else { v })
}

/// A vector as the thesis prints it: `[π/2, 0, π/8]` or `(0.0944, -0.0956, 0.3855)`.
pub fn parse_vector(s: &str) -> Option<Vec<f64>> {
    let inner = s
        .trim()
        .trim_start_matches(['[', '('])
        .trim_end_matches([']', ')']);
    inner.split(',').map(parse_value).collect()
}

/// What `twin reproduce` is asked for.
#[derive(Clone, Debug)]
pub struct Options {
    /// The report's folder (created; `report.md`, `reproduce.json`, `runs/`).
    pub out: PathBuf,
    /// Every run cut at [`QUICK_TIME_LIMIT`], [`QUICK_SEEDS`] seeds, ik-bench at M = 5.
    pub quick: bool,
    /// Seeds per scenario with random obstacles (default [`DEFAULT_SEEDS`], or
    /// [`QUICK_SEEDS`] with `quick`).
    pub seeds: Option<u64>,
    /// Threads of the sweeps (default: the number of cores).
    pub jobs: Option<usize>,
    /// Render the initial and final states of the representative runs (needs an adapter; the
    /// report says when there was none).
    pub render: bool,
}

/// One segment (plan) of a representative run, as Tables 4.5 and 4.7 list them.
#[derive(Clone, Debug, Serialize)]
pub struct SegmentRow {
    /// 1-based.
    pub index: usize,
    /// `local` (Alg. 3.5) or `reconfiguration` (a joint-space leg).
    pub kind: &'static str,
    /// Its duration as planned (the time law, lengthened to the limits) [s].
    pub duration_s: f64,
    /// How long it was followed before the next plan (or the end) [s].
    pub followed_s: f64,
    /// Wall time of the planner call that made it: polytope and trajectory [s].
    pub gen_time_s: f64,
    /// Of which the polytope [s].
    pub polytope_s: f64,
    /// Mean wall time of the MPC steps while it was followed [µs].
    pub mpc_avg_us: f64,
    /// MPC steps while it was followed.
    pub steps: usize,
}

/// A scenario's representative run: the default preset, the scenario's own seed.
#[derive(Clone, Debug, Serialize)]
pub struct RepresentativeRun {
    /// The scenario.
    pub scenario: String,
    /// Whether the scene has random obstacles (then the seed matters).
    pub random: bool,
    /// Its summary (`runs/NAME/summary.json`).
    pub summary: RunSummary,
    /// Its segments.
    pub segments: Vec<SegmentRow>,
    /// Its figures, relative to the report's folder, by key (`tracking`, …, `initial`,
    /// `final`).
    pub figures: BTreeMap<String, String>,
}

/// One run of a sweep.
#[derive(Clone, Debug, Serialize)]
pub struct SweepRun {
    /// The scenario.
    pub scenario: String,
    /// `default` or `thesis`.
    pub preset: &'static str,
    /// The seed of the random obstacles; `None` for a scene without any (a seed changes
    /// nothing there).
    pub seed: Option<u64>,
    /// Every goal reached, no collision, no self-collision, no limit violation.
    pub success: bool,
    /// Every goal reached (the target, then home).
    pub goals: bool,
    /// Plans made.
    pub segments: usize,
    /// Collision steps.
    pub collisions: usize,
    /// Self-collision steps.
    pub self_collisions: usize,
    /// Smallest true clearance [m].
    pub min_clearance_m: f64,
    /// Smallest true self clearance [m].
    pub min_self_clearance_m: f64,
    /// Simulated time [s].
    pub sim_time_s: f64,
    /// Median and largest planner call [ms].
    pub planner_median_ms: f64,
    /// Largest planner call [ms].
    pub planner_max_ms: f64,
    /// Median MPC step [µs].
    pub mpc_median_us: f64,
    /// Why it failed (or the error that kept it from running).
    pub failure: Option<String>,
}

/// What `twin reproduce` did (also `DIR/reproduce.json`).
#[derive(Clone, Debug, Serialize)]
pub struct Outcome {
    /// `DIR/report.md`.
    pub report: PathBuf,
    /// Wall time of the whole command [s].
    pub wall_time_s: f64,
    /// Wall time of each phase [s].
    pub phases: Vec<(String, f64)>,
    /// Threads of the sweeps.
    pub jobs: usize,
    /// Whether this was `--quick`.
    pub quick: bool,
    /// The thesis' tables the report sets ours beside.
    pub tables: Vec<String>,
    /// The images the report embeds (relative paths).
    pub figures: Vec<String>,
    /// Table 4.2.
    pub ik_bench: IkBenchReport,
    /// The representative runs.
    pub representative: Vec<RepresentativeRun>,
    /// Every sweep run.
    pub sweeps: Vec<SweepRun>,
    /// Why the renders are missing, when they are.
    pub render_note: Option<String>,
}

/// The name of a preset in the report.
fn preset_name(p: Preset) -> &'static str {
    match p {
        Preset::Default => "default",
        Preset::Thesis => "thesis",
    }
}

/// The run settings of preset `p` for `scenario` (cut at [`QUICK_TIME_LIMIT`] when `quick`).
fn config_for(p: Preset, scenario: &Scenario, quick: bool, keep_rows: bool) -> RunConfig {
    let mut c = RunConfig::preset(p);
    c.keep_rows = keep_rows;
    if quick {
        c.time_limit = Some(scenario.time_limit.min(QUICK_TIME_LIMIT));
    }
    c
}

/// Runs every experiment and writes the report; `progress` gets a line per step.
pub fn reproduce(opts: &Options, progress: &(dyn Fn(&str) + Sync)) -> Result<Outcome> {
    let t_all = Instant::now();
    let data = ThesisData::load()?;
    let seeds = opts.seeds.unwrap_or(if opts.quick {
        QUICK_SEEDS
    } else {
        DEFAULT_SEEDS
    });
    if seeds == 0 {
        return Err(Error::invalid("--seeds", "0 must be at least 1"));
    }
    let jobs = opts
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        return Err(Error::invalid("--jobs", "0 must be at least 1"));
    }
    let scenarios: Vec<Scenario> = data
        .experiment
        .iter()
        .map(|e| Scenario::resolve(&e.scenario))
        .collect::<Result<_>>()?;
    prepare_output_dir(&opts.out)?;
    let mut phases = Vec::new();

    // 1. Table 4.2.
    let t = Instant::now();
    progress("ik-bench (Table 4.2)");
    let ik_bench = ik_bench(opts.quick)?;
    phases.push((
        "ik-bench (Table 4.2)".to_string(),
        t.elapsed().as_secs_f64(),
    ));

    // 2. The representative runs, one at a time.
    let t = Instant::now();
    let (mut renderer, mut render_note) = if opts.render {
        let (w, h) = if opts.quick {
            QUICK_RENDER_SIZE
        } else {
            RENDER_SIZE
        };
        match Renderer::new(w, h) {
            Ok(r) => (Some(r), None),
            Err(e) => (None, Some(format!("no renders: {e}"))),
        }
    } else {
        (None, Some("no renders (--no-render)".to_string()))
    };
    let mut representative = Vec::new();
    for s in &scenarios {
        progress(&format!("representative run: {}", s.name));
        let rel = format!("runs/{}", s.name);
        let (r, note) = representative_run(
            s,
            &config_for(Preset::Default, s, opts.quick, true),
            &opts.out,
            &rel,
            renderer.as_mut(),
        )?;
        if note.is_some() {
            // A render failed mid-way: the rest go without.
            renderer = None;
            render_note = note;
        }
        representative.push(r);
    }
    phases.push((
        "representative runs (one at a time), figures and renders".to_string(),
        t.elapsed().as_secs_f64(),
    ));

    // 3. The sweeps, in parallel.
    let t = Instant::now();
    let sweeps = sweep(&scenarios, seeds, opts.quick, jobs, progress)?;
    phases.push((
        format!("seed sweeps ({} runs on {jobs} threads)", sweeps.len()),
        t.elapsed().as_secs_f64(),
    ));

    let mut outcome = Outcome {
        report: opts.out.join("report.md"),
        wall_time_s: 0.0,
        phases,
        jobs,
        quick: opts.quick,
        tables: data.table.iter().map(|t| t.number.clone()).collect(),
        figures: Vec::new(),
        ik_bench,
        representative,
        sweeps,
        render_note,
    };
    outcome.figures = outcome
        .representative
        .iter()
        .flat_map(|r| r.figures.values().cloned())
        .collect();
    outcome.wall_time_s = t_all.elapsed().as_secs_f64();
    let text = markdown::markdown(&data, &scenarios, &outcome, seeds);
    write_file_atomic(&outcome.report, text.as_bytes())?;
    let json = serde_json::to_string_pretty(&outcome)
        .map_err(|e| Error::serialize("reproduce.json", e))?;
    write_file_atomic(&opts.out.join("reproduce.json"), json.as_bytes())?;
    Ok(outcome)
}

/// ik-bench: the ideal plant for both solvers and M ∈ {1, 5, 10}, and the physics plant at
/// M = 5; with `quick`, M = 5 on the ideal plant only.
fn ik_bench(quick: bool) -> Result<IkBenchReport> {
    let chain = Chain::mycobot280();
    let solvers = [SolverKind::ActiveSet, SolverKind::Clarabel];
    let horizons: &[usize] = if quick { &[5] } else { &[1, 5, 10] };
    let mut report = crate::control::ikbench::run_rows(&chain, &solvers, horizons)?;
    if !quick {
        for s in solvers {
            report
                .rows
                .extend(crate::sim::ikbench_physics::physics_rows(&chain, 5, s)?);
        }
    }
    Ok(report)
}

/// The figures [`crate::report`] writes, by key.
const REPORT_FIGURES: [(&str, &str); 7] = [
    ("tracking", "tracking.png"),
    ("joints", "joint_positions.png"),
    ("joint_velocities", "joint_velocities.png"),
    ("joint_accelerations", "joint_accelerations.png"),
    ("obstacle_distances", "obstacle_distances.png"),
    ("self_distances", "self_distances.png"),
    ("mpc_time", "mpc_time.png"),
];

/// Runs `scenario` once under `config`, writes its outputs, figures and renders into
/// `out/rel`; returns the run and, when a render failed, why.
fn representative_run(
    scenario: &Scenario,
    config: &RunConfig,
    out: &Path,
    rel: &str,
    renderer: Option<&mut Renderer>,
) -> Result<(RepresentativeRun, Option<String>)> {
    let dir = out.join(rel);
    prepare_output_dir(&dir)?;
    let result = run(scenario, None, config, &mut |_| true)?;
    write_result(&dir, &result)?;
    let written = crate::report::report(&dir)?;
    let mut figures = BTreeMap::new();
    for (key, file) in REPORT_FIGURES {
        if written.iter().any(|w| w.path.ends_with(file)) {
            figures.insert(key.to_string(), format!("{rel}/{file}"));
        }
    }
    let mut note = None;
    if let Some(r) = renderer {
        match render_states(r, scenario, &result, &dir) {
            Ok(()) => {
                figures.insert("initial".into(), format!("{rel}/initial.png"));
                figures.insert("final".into(), format!("{rel}/final.png"));
            }
            Err(e) => note = Some(format!("renders stopped at {}: {e}", scenario.name)),
        }
    }
    let segments = segment_rows(&result);
    Ok((
        RepresentativeRun {
            scenario: scenario.name.clone(),
            random: scenario.random_count() > 0,
            summary: result.summary,
            segments,
            figures,
        },
        note,
    ))
}

/// `initial.png` (the arm at q(0) among the obstacles at t = 0, the target) and `final.png`
/// (where it stopped, the whole path and every polytope: the free space seen).
fn render_states(
    r: &mut Renderer,
    scenario: &Scenario,
    result: &RunResult,
    dir: &Path,
) -> Result<()> {
    let spec = CameraSpec::default();
    let initial = Snapshot::of_world(&result.world, &scenario.q_init);
    r.render_snapshot(&initial, &spec)?
        .write_png(&dir.join("initial.png"))?;
    let path: Vec<_> = result
        .rows
        .iter()
        .map(|row| row.ee.fixed_rows::<3>(0).into_owned())
        .collect();
    let q: JointVector = result.rows.last().map_or(scenario.q_init, |row| row.q);
    let last = crate::render::frames::final_snapshot(result, &q, &path);
    r.render_snapshot(&last, &spec)?
        .write_png(&dir.join("final.png"))
}

/// The segments of a run: each plan from its start to the next plan's (or the run's end),
/// with the MPC steps taken meanwhile.
pub fn segment_rows(result: &RunResult) -> Vec<SegmentRow> {
    let end = result.summary.sim_time_s;
    let rows = &result.rows;
    let plans = &result.plans;
    plans
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let t0 = p.segment.t0;
            let t1 = plans.get(i + 1).map_or(end, |n| n.segment.t0).max(t0);
            // Row times are the ends of their steps: a plan made at t0 drives the step that
            // ends at t0 + T_s.
            let a = rows.partition_point(|r| r.t <= t0 + 1e-9);
            let b = rows.partition_point(|r| r.t <= t1 + 1e-9);
            let us: Vec<f64> = rows[a..b.max(a)]
                .iter()
                .map(|r| r.mpc_us)
                .filter(|v| v.is_finite())
                .collect();
            SegmentRow {
                index: i + 1,
                kind: if p.reconfiguration {
                    "reconfiguration"
                } else {
                    "local"
                },
                duration_s: p.segment.duration,
                followed_s: t1 - t0,
                gen_time_s: p.total_time_s,
                polytope_s: p.polytope_time_s,
                mpc_avg_us: if us.is_empty() {
                    f64::NAN
                } else {
                    us.iter().sum::<f64>() / us.len() as f64
                },
                steps: us.len(),
            }
        })
        .collect()
}

/// The sweep runs: both presets, seeds 1..=`seeds` for scenarios with random obstacles, one
/// run (the scenario's own seed) for the others; on `jobs` threads.
fn sweep(
    scenarios: &[Scenario],
    seeds: u64,
    quick: bool,
    jobs: usize,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Vec<SweepRun>> {
    use rayon::prelude::*;
    let mut work: Vec<(&Scenario, Preset, Option<u64>)> = Vec::new();
    for s in scenarios {
        for p in [Preset::Default, Preset::Thesis] {
            if s.random_count() > 0 {
                work.extend((1..=seeds).map(|k| (s, p, Some(k))));
            } else {
                work.push((s, p, None));
            }
        }
    }
    let total = work.len();
    progress(&format!("seed sweeps: {total} runs on {jobs} threads"));
    let done = std::sync::atomic::AtomicUsize::new(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.clamp(1, total.max(1)))
        .build()
        .map_err(|e| Error::invalid("--jobs", e.to_string()))?;
    let runs = pool.install(|| {
        work.par_iter()
            .map(|&(s, p, seed)| {
                let cfg = config_for(p, s, quick, false);
                let r = sweep_run(s, p, seed, &cfg);
                let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                if d.is_multiple_of(20) || d == total {
                    progress(&format!("  {d}/{total} runs"));
                }
                r
            })
            .collect()
    });
    Ok(runs)
}

/// One sweep run; an error becomes a failed run that says why.
fn sweep_run(s: &Scenario, p: Preset, seed: Option<u64>, cfg: &RunConfig) -> SweepRun {
    match run(s, seed, cfg, &mut |_| true) {
        Ok(r) => {
            let m = &r.summary;
            SweepRun {
                scenario: s.name.clone(),
                preset: preset_name(p),
                seed: seed.map(|_| m.seed),
                success: m.success,
                goals: m.reached_target && (m.returned_home || m.task == "reach"),
                segments: m.segments,
                collisions: m.collisions,
                self_collisions: m.self_collisions,
                min_clearance_m: m.min_clearance_m,
                min_self_clearance_m: m.min_self_clearance_m,
                sim_time_s: m.sim_time_s,
                planner_median_ms: m.planner_ms.median,
                planner_max_ms: m.planner_ms.max,
                mpc_median_us: m.mpc_step_us.median,
                failure: m.failure.clone(),
            }
        }
        Err(e) => SweepRun {
            scenario: s.name.clone(),
            preset: preset_name(p),
            seed,
            success: false,
            goals: false,
            segments: 0,
            collisions: 0,
            self_collisions: 0,
            min_clearance_m: f64::NAN,
            min_self_clearance_m: f64::NAN,
            sim_time_s: 0.0,
            planner_median_ms: f64::NAN,
            planner_max_ms: f64::NAN,
            mpc_median_us: f64::NAN,
            failure: Some(format!("error: {e}")),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn the_thesis_tables_load_and_agree_with_ik_bench() {
        let d = ThesisData::load().unwrap();
        let numbers: Vec<&str> = d.table.iter().map(|t| t.number.as_str()).collect();
        assert_eq!(
            numbers,
            ["4.1", "4.2", "4.3", "4.4", "4.5", "4.6", "4.7", "A.1", "A.2"]
        );
        for t in &d.table {
            for r in &t.rows {
                assert_eq!(r.len(), t.columns.len(), "Table {}", t.number);
            }
            if !t.row_keys.is_empty() {
                assert_eq!(t.row_keys.len(), t.rows.len(), "Table {}", t.number);
            }
            if !t.column_keys.is_empty() {
                assert_eq!(t.column_keys.len(), t.columns.len(), "Table {}", t.number);
            }
        }
        // Table 4.2 here and in ik-bench (which prints it beside its own rows) agree.
        let t = d.table("4.2").unwrap();
        for (key, solver) in [
            ("active-set", SolverKind::ActiveSet),
            ("clarabel", SolverKind::Clarabel),
        ] {
            for m in [1, 5, 10] {
                let col = format!("{key}:{m}");
                let th = crate::control::ikbench::thesis_row(m, solver).unwrap();
                for (k, v) in ["x", "y", "z", "phi", "theta", "psi"]
                    .iter()
                    .zip(th.mse.as_array())
                {
                    let printed = parse_value(t.cell(k, &col).unwrap()).unwrap();
                    assert!((printed * 1e-9 - v).abs() < 1e-15, "{col} {k}");
                }
                let avg = parse_value(t.cell("avg_ms", &col).unwrap()).unwrap();
                assert!((avg * 1e3 - th.time_per_iter_us).abs() < 0.06, "{col}");
            }
        }
        // Every experiment's scenario is built in, every table it names exists.
        for e in &d.experiment {
            assert!(Scenario::builtin(&e.scenario).is_some(), "{}", e.scenario);
            for n in &e.tables {
                assert!(d.table(n).is_some(), "{n}");
            }
        }
    }

    #[test]
    fn printed_values_parse() {
        assert_eq!(parse_value("0.4"), Some(0.4));
        assert_eq!(parse_value("1 s"), Some(1.0));
        assert_eq!(parse_value("1.5326e-3"), Some(1.5326e-3));
        assert_eq!(parse_value("π/8"), Some(PI / 8.0));
        assert_eq!(parse_value("-π/2"), Some(-PI / 2.0));
        assert_eq!(parse_value("−π/2"), Some(-PI / 2.0));
        assert_eq!(parse_value("2π"), Some(2.0 * PI));
        assert_eq!(parse_value("Active Set"), None);
        assert_eq!(
            parse_vector("[π/2, 0, π/8, 0, -2.443, 0]"),
            Some(vec![PI / 2.0, 0.0, PI / 8.0, 0.0, -2.443, 0.0])
        );
        assert_eq!(
            parse_vector("(0.0944, -0.0956, 0.3855)"),
            Some(vec![0.0944, -0.0956, 0.3855])
        );
    }

    #[test]
    fn the_scenarios_match_the_printed_initial_configurations() {
        // The thesis' q(0) and targets are the built-in scenarios', and FK reproduces the
        // printed initial positions to 0.15 mm.
        let d = ThesisData::load().unwrap();
        let chain = Chain::mycobot280();
        for t in d.table.iter().filter(|t| t.row("q_init").is_some()) {
            let sc = Scenario::builtin(t.scenario.as_deref().unwrap()).unwrap();
            let q = parse_vector(&t.row("q_init").unwrap()[1]).unwrap();
            for (a, b) in q.iter().zip(sc.q_init.iter()) {
                assert!((a - b).abs() < 1e-9, "Table {}: q {a} vs {b}", t.number);
            }
            let p = parse_vector(&t.row("p_init").unwrap()[1]).unwrap();
            let fk = chain.fk(&sc.q_init).ee_position();
            for (a, b) in p.iter().zip(fk.iter()) {
                assert!(
                    (a - b).abs() < 1.5e-4,
                    "Table {}: p_init {a} vs {b}",
                    t.number
                );
            }
            let g = parse_vector(&t.row("target").unwrap()[1]).unwrap();
            for (a, b) in g.iter().zip(sc.target.iter()) {
                assert!((a - b).abs() < 1e-9, "Table {}: target", t.number);
            }
        }
    }
}
