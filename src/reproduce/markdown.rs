//! The report of [`super::reproduce`]: `report.md` from the runs' [`Outcome`], the thesis'
//! tables beside ours.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::{
    parse_vector, Experiment, Outcome, RepresentativeRun, SweepRun, ThesisData, ThesisTable,
    QUICK_TIME_LIMIT,
};
use crate::control::ikbench::{IkBenchReport, IkBenchRow};
use crate::robot::Chain;
use crate::sim::{Preset, RunConfig};
use crate::world::Scenario;

/// Segments listed in a per-segment table (the rest are summarised).
const MAX_SEGMENT_ROWS: usize = 40;

/// The median of the finite values (NaN for none).
pub(super) fn median(v: impl IntoIterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    crate::bench::median(&mut v)
}

/// Smallest and largest finite value (NaN for none).
fn range(v: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.into_iter().filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if lo.is_finite() {
        (lo, hi)
    } else {
        (f64::NAN, f64::NAN)
    }
}

/// `v` with `d` decimals; `—` when not finite.
fn f(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        "—".into()
    }
}

/// Four significant digits, or scientific notation for very large and small values.
fn sig(v: f64) -> String {
    if !v.is_finite() {
        "—".into()
    } else if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-3 {
        format!("{v:.2e}")
    } else {
        let d = (3 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.d$}")
    }
}

/// A vector as `[a, b, c]` with `d` decimals.
fn vector(v: &[f64], d: usize, open: char, close: char) -> String {
    let items: Vec<String> = v.iter().map(|x| f(*x, d)).collect();
    format!("{open}{}{close}", items.join(", "))
}

/// A Markdown table.
fn table(out: &mut String, header: &[&str], rows: &[Vec<String>]) {
    let esc = |s: &str| s.replace('|', "\\|").replace('\n', " ");
    let line = |cells: Vec<String>| format!("| {} |\n", cells.join(" | "));
    out.push_str(&line(header.iter().map(|h| esc(h)).collect()));
    out.push_str(&line(header.iter().map(|_| "---".to_string()).collect()));
    for r in rows {
        out.push_str(&line(r.iter().map(|c| esc(c)).collect()));
    }
    out.push('\n');
}

/// The notes of a thesis table as a list.
fn notes(out: &mut String, t: &ThesisTable) {
    for n in &t.notes {
        let _ = writeln!(out, "- {n}");
    }
    if !t.notes.is_empty() {
        out.push('\n');
    }
}

/// A heading of a thesis table, as the thesis numbers it.
fn heading(out: &mut String, t: &ThesisTable) {
    let _ = writeln!(out, "### Table {}: {} ({})\n", t.number, t.title, t.section);
}

/// The statistics of the sweep runs of `scenario` under `preset`.
#[derive(Clone, Debug, Default)]
struct Sweep {
    runs: usize,
    success: usize,
    goals: usize,
    collisions: usize,
    self_collisions: usize,
    seeds: Option<(u64, u64)>,
    segments: f64,
    segments_range: (f64, f64),
    clearance_min: f64,
    clearance_median: f64,
    self_min: f64,
    gen_median_ms: f64,
    gen_max_ms: f64,
    mpc_median_us: f64,
    failures: Vec<(Option<u64>, String)>,
}

fn sweep_stats(runs: &[SweepRun], scenario: &str, preset: &str) -> Sweep {
    let v: Vec<&SweepRun> = runs
        .iter()
        .filter(|r| r.scenario == scenario && r.preset == preset)
        .collect();
    Sweep {
        runs: v.len(),
        success: v.iter().filter(|r| r.success).count(),
        goals: v.iter().filter(|r| r.goals).count(),
        collisions: v.iter().map(|r| r.collisions).sum(),
        self_collisions: v.iter().map(|r| r.self_collisions).sum(),
        seeds: v
            .iter()
            .filter_map(|r| r.seed)
            .min()
            .zip(v.iter().filter_map(|r| r.seed).max()),
        segments: median(v.iter().map(|r| r.segments as f64)),
        segments_range: range(v.iter().map(|r| r.segments as f64)),
        clearance_min: range(v.iter().map(|r| r.min_clearance_m)).0,
        clearance_median: median(v.iter().map(|r| r.min_clearance_m)),
        self_min: range(v.iter().map(|r| r.min_self_clearance_m)).0,
        gen_median_ms: median(v.iter().map(|r| r.planner_median_ms)),
        gen_max_ms: range(v.iter().map(|r| r.planner_max_ms)).1,
        mpc_median_us: median(v.iter().map(|r| r.mpc_median_us)),
        failures: v
            .iter()
            .filter_map(|r| r.failure.clone().map(|f| (r.seed, f)))
            .collect(),
    }
}

impl Sweep {
    fn seeds_text(&self) -> String {
        match self.seeds {
            None => "fixed scene".into(),
            Some((a, b)) if a == b => format!("seed {a}"),
            Some((a, b)) => format!("seeds {a}–{b}"),
        }
    }
    fn rate(&self, k: usize) -> String {
        format!("{k}/{}", self.runs)
    }
}

/// The report.
pub(super) fn markdown(
    data: &ThesisData,
    scenarios: &[Scenario],
    o: &Outcome,
    seeds: u64,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Reproducing the thesis: Chapter 4 and Appendix A\n\n\
         Written by `twin reproduce{}` (twin {}) in {:.1} s, the sweeps on {} threads. \
         The thesis' tables are quoted as printed (`assets/thesis_tables.toml`; the notes \
         marked *Reading* are where docs/design.md, \"How we read the thesis\", corrects or \
         interprets them) and set beside what this run measured.\n",
        if o.quick { " --quick" } else { "" },
        env!("CARGO_PKG_VERSION"),
        o.wall_time_s,
        o.jobs
    );
    if o.quick {
        let _ = writeln!(
            s,
            "> **--quick**: every run stops at {QUICK_TIME_LIMIT} s of simulated time, {seeds} \
             seeds per random scenario, ik-bench at M = 5 only. The tables are complete in \
             form; their numbers are not the experiments'.\n"
        );
    }
    let _ = writeln!(
        s,
        "How to read it:\n\n\
         - **Presets.** `default` is the twin (the Rapier physics plant, a scan every control \
           step, dampers on the link bodies, reconfiguration, the world model); `thesis` is the \
           thesis as printed (`twin config --preset thesis`: a scan every 0.5 s, dampers on the \
           joint origins, Table 4.3's parameters, none of the twin's additions), on the same \
           physics plant.\n\
         - **Representative run.** Each scenario runs once with the default preset and its own \
           seed, every step recorded: its segments fill Tables 4.5 and 4.7, and its figures \
           (`runs/NAME/`) stand for the thesis' figures of the same experiment.\n\
         - **Sweeps.** Each scenario with random obstacles runs for seeds 1–{seeds} under both \
           presets; a scenario without random obstacles is one run per preset (the seed changes \
           nothing). *Success* = every goal reached (the target, then home) with no collision, \
           no self-collision and no joint-limit violation, judged on the true geometry.\n\
         - **Times** are wall times on this machine; the runs whose times are tabled (ik-bench, \
           the representative runs) ran one at a time. The thesis' are MATLAB R2023a on an Intel \
           i7-11800H.\n"
    );
    if let Some(n) = &o.render_note {
        let _ = writeln!(s, "> Renders: {n}\n");
    }
    summary_section(&mut s, data, o);

    let exp = |name: &str| data.experiment.iter().find(|e| e.scenario == name);
    let rep = |name: &str| o.representative.iter().find(|r| r.scenario == name);
    let scen = |name: &str| scenarios.iter().find(|x| x.name == name);

    s.push_str("## §4.2.2 IK-MPC\n\n");
    if let Some(t) = data.table("4.1") {
        table_4_1(&mut s, t);
    }
    if let Some(t) = data.table("4.2") {
        table_4_2(&mut s, t, &o.ik_bench, o.quick);
    }
    for name in ["circle", "sphere"] {
        if let (Some(e), Some(sc), Some(r)) = (exp(name), scen(name), rep(name)) {
            experiment_section(&mut s, data, e, sc, r, &o.sweeps);
        }
    }
    s.push_str("## §4.2.3 Overall framework\n\n");
    if let Some(t) = data.table("4.3") {
        table_4_3(&mut s, t);
    }
    for name in ["table", "cluttered"] {
        if let (Some(e), Some(sc), Some(r)) = (exp(name), scen(name), rep(name)) {
            experiment_section(&mut s, data, e, sc, r, &o.sweeps);
        }
    }
    s.push_str("## Appendix A: additional tests\n\n");
    for name in ["test1", "test2"] {
        if let (Some(e), Some(sc), Some(r)) = (exp(name), scen(name), rep(name)) {
            experiment_section(&mut s, data, e, sc, r, &o.sweeps);
        }
    }
    s.push_str("## Beyond the thesis\n\n");
    for e in &data.experiment {
        if ["circle", "sphere", "table", "cluttered", "test1", "test2"]
            .contains(&e.scenario.as_str())
        {
            continue;
        }
        if let (Some(sc), Some(r)) = (scen(&e.scenario), rep(&e.scenario)) {
            experiment_section(&mut s, data, e, sc, r, &o.sweeps);
        }
    }
    s.push_str("## Wall time\n\n");
    let mut rows: Vec<Vec<String>> = o
        .phases
        .iter()
        .map(|(n, t)| vec![n.clone(), f(*t, 1)])
        .collect();
    rows.push(vec![
        "**total**".into(),
        format!("**{}**", f(o.wall_time_s, 1)),
    ]);
    table(&mut s, &["phase", "wall time [s]"], &rows);
    let _ = writeln!(
        s,
        "Every number above is also in `reproduce.json`; each representative run's \
         `summary.json`, `trajectory.csv` and `distances.csv` are in `runs/NAME/`."
    );
    s
}

/// The one-table overview: each experiment, what the thesis reports, and our success rates.
fn summary_section(s: &mut String, data: &ThesisData, o: &Outcome) {
    s.push_str("## Summary\n\n");
    let mut rows = Vec::new();
    for e in &data.experiment {
        let d = sweep_stats(&o.sweeps, &e.scenario, "default");
        let t = sweep_stats(&o.sweeps, &e.scenario, "thesis");
        let thesis_tables = if e.tables.is_empty() {
            "—".to_string()
        } else {
            e.tables
                .iter()
                .map(|n| format!("Table {n}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        rows.push(vec![
            format!("`{}`: {} ({})", e.scenario, e.title, e.section),
            thesis_tables,
            e.result.clone(),
            format!("{} ({})", d.rate(d.success), d.seeds_text()),
            format!("{} ({})", t.rate(t.success), t.seeds_text()),
        ]);
    }
    table(
        s,
        &[
            "experiment",
            "thesis tables",
            "thesis (its one run)",
            "ours, default: success",
            "ours, --preset thesis: success",
        ],
        &rows,
    );
}

/// Table 4.1: quadprog's options beside our backends'.
fn table_4_1(s: &mut String, t: &ThesisTable) {
    use crate::control::qp::{active_set, clarabel};
    heading(s, t);
    let max_it = crate::params::MpcParams::default().max_iterations;
    let ours: BTreeMap<&str, (String, String)> = [
        (
            "algorithm",
            (
                "dual active set (Goldfarb–Idnani), warm-started from the last step's active set"
                    .to_string(),
                "interior point (Clarabel), then polished".to_string(),
            ),
        ),
        (
            "optimality",
            (
                format!(
                    "exact (a finite method; a step below {:e} counts as zero)",
                    active_set::EPS
                ),
                format!("gap {:e} (absolute and relative)", clarabel::TOL),
            ),
        ),
        ("step", ("— (no step tolerance)".into(), "—".into())),
        (
            "constraint",
            (
                format!("{:e} · ‖aᵢ‖ (scaled rows)", active_set::FEAS_TOL),
                format!("feasibility {:e}", clarabel::TOL),
            ),
        ),
        (
            "max_iterations",
            (max_it.to_string(), clarabel::MAX_ITER.to_string()),
        ),
    ]
    .into_iter()
    .collect();
    let rows: Vec<Vec<String>> = t
        .rows
        .iter()
        .zip(&t.row_keys)
        .map(|(r, k)| {
            let (a, b) = ours.get(k.as_str()).cloned().unwrap_or_default();
            vec![r[0].clone(), r[1].clone(), a, b]
        })
        .collect();
    table(
        s,
        &[
            &t.columns[0],
            "thesis (MATLAB quadprog)",
            "ours: active-set",
            "ours: clarabel",
        ],
        &rows,
    );
    notes(s, t);
}

/// Table 4.2: for each solver and horizon, the thesis' row and ours.
fn table_4_2(s: &mut String, t: &ThesisTable, ik: &IkBenchReport, quick: bool) {
    heading(s, t);
    let _ = writeln!(
        s,
        "Our rows: `twin ik-bench` on the `arc` reference{}. MSE × 1e-9 (m², rad²); *total* is \
         the sum of the MPC step times, *avg* the mean step (QP build and solve); *fb/viol*: QP \
         fallbacks and limit violations.\n",
        if quick { " (--quick: M = 5 only)" } else { "" }
    );
    let mse_keys = ["x", "y", "z", "phi", "theta", "psi"];
    let mut rows = Vec::new();
    for (j, key) in t.column_keys.iter().enumerate().skip(1) {
        let Some((solver, m)) = key.split_once(':') else {
            continue;
        };
        let m: usize = m.parse().unwrap_or(0);
        let mut thesis = vec![t.columns[j].clone(), "**thesis** (MATLAB)".into()];
        for k in mse_keys.iter().chain(&["total_s", "avg_ms"]) {
            thesis.push(t.cell(k, key).unwrap_or("—").to_string());
        }
        thesis.push("—".into());
        rows.push(thesis);
        let ours: Vec<&IkBenchRow> = ik
            .rows
            .iter()
            .filter(|r| r.solver == solver && r.horizon == m)
            .collect();
        if ours.is_empty() {
            rows.push(vec![
                String::new(),
                "ours: not run".into(),
                "—".into(),
                "—".into(),
                "—".into(),
                "—".into(),
                "—".into(),
                "—".into(),
                "—".into(),
                "—".into(),
                "—".into(),
            ]);
        }
        for r in ours {
            let mut row = vec![
                String::new(),
                format!(
                    "ours: {} plant, {} weights, {}",
                    r.plant, r.weights, r.solver
                ),
            ];
            row.extend(r.mse.as_array().iter().map(|v| sig(v * 1e9)));
            row.push(sig(r.total_time_s));
            row.push(sig(r.time_per_iter_us * 1e-3));
            row.push(format!("{}/{}", r.fallbacks, r.limit_violations));
            rows.push(row);
        }
    }
    table(
        s,
        &[
            "solver, horizon",
            "source",
            "MSE x",
            "MSE y",
            "MSE z",
            "MSE φ",
            "MSE θ",
            "MSE ψ",
            "total [s]",
            "avg [ms]",
            "fb/viol",
        ],
        &rows,
    );
    notes(s, t);
}

/// A run setting of `c` at dotted `key`, as text.
fn setting(c: &RunConfig, key: &str) -> String {
    let Ok(v) = toml::Value::try_from(c) else {
        return "?".into();
    };
    let mut cur = &v;
    for part in key.split('.') {
        match cur.get(part) {
            Some(x) => cur = x,
            None => return "?".into(),
        }
    }
    match cur {
        toml::Value::Float(x) if key == "lidar.period" && *x == 0.0 => {
            "0 (every control step)".into()
        }
        toml::Value::Float(x) => format!("{x}"),
        toml::Value::Integer(i) => i.to_string(),
        other => other.to_string(),
    }
}

/// Table 4.3: the thesis' parameters beside our presets'.
fn table_4_3(s: &mut String, t: &ThesisTable) {
    heading(s, t);
    let th = RunConfig::preset(Preset::Thesis);
    let de = RunConfig::preset(Preset::Default);
    let rows: Vec<Vec<String>> = t
        .rows
        .iter()
        .zip(&t.row_keys)
        .map(|(r, k)| {
            vec![
                r[0].clone(),
                r[1].clone(),
                r[2].clone(),
                setting(&th, k),
                setting(&de, k),
                format!("`{k}`"),
            ]
        })
        .collect();
    table(
        s,
        &[
            "Description",
            "thesis",
            "Related Algorithm",
            "ours: --preset thesis",
            "ours: default",
            "setting",
        ],
        &rows,
    );
    notes(s, t);
}

/// An experiment: its initial-configuration table (if the thesis has one), the outcome of our
/// runs, its time table (if any) and the representative run's figures.
fn experiment_section(
    s: &mut String,
    data: &ThesisData,
    e: &Experiment,
    sc: &Scenario,
    r: &RepresentativeRun,
    sweeps: &[SweepRun],
) {
    let _ = writeln!(
        s,
        "### {} (`{}`, {})\n\n{}\n",
        e.title, e.scenario, e.section, sc.description
    );
    let tables: Vec<&ThesisTable> = e.tables.iter().filter_map(|n| data.table(n)).collect();
    let init = tables
        .iter()
        .find(|t| t.row_keys.iter().any(|k| k == "q_init"));
    let times = tables
        .iter()
        .find(|t| t.column_keys.iter().any(|k| k == "gen_time_s"));
    if let Some(t) = init {
        heading(s, t);
        initial_table(s, t, sc);
        notes(s, t);
    }
    outcome_table(s, init.copied(), times.copied(), e, r, sweeps);
    if let Some(t) = times {
        heading(s, t);
        segment_table(s, t, r);
        notes(s, t);
    }
    figures(s, e, r);
}

/// The initial configuration: the thesis' values beside the scenario's, with the difference.
fn initial_table(s: &mut String, t: &ThesisTable, sc: &Scenario) {
    let p = Chain::mycobot280().fk(&sc.q_init).ee_position();
    let ours: [(&str, Vec<f64>, String); 3] = [
        ("q_init", sc.q_init.as_slice().to_vec(), "rad".into()),
        ("p_init", p.as_slice().to_vec(), "FK(q(0))".into()),
        ("target", sc.target.as_slice().to_vec(), String::new()),
    ];
    let mut rows = Vec::new();
    for (key, v, what) in ours {
        let Some(row) = t.row(key) else { continue };
        let printed = row.get(1).cloned().unwrap_or_default();
        let diff = match parse_vector(&printed) {
            Some(tv) if tv.len() == v.len() => {
                let d = tv
                    .iter()
                    .zip(&v)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                if key == "q_init" {
                    format!("{} rad", sig(d))
                } else {
                    format!("{} mm", f(d * 1e3, 2))
                }
            }
            _ => "—".into(),
        };
        let text = if key == "q_init" {
            vector(&v, 4, '[', ']')
        } else {
            vector(&v, 4, '(', ')')
        };
        let label = if what.is_empty() || key == "q_init" {
            text
        } else {
            format!("{text} ({what})")
        };
        rows.push(vec![row[0].clone(), printed, label, diff]);
    }
    table(
        s,
        &["Description", "thesis", "ours", "largest difference"],
        &rows,
    );
}

/// A sweep's segments: median (min–max).
fn segments_cell(x: &Sweep) -> String {
    format!(
        "{} ({}–{})",
        f(x.segments, 0),
        f(x.segments_range.0, 0),
        f(x.segments_range.1, 0)
    )
}

/// A sweep's true clearance [mm]: the smallest; the median over its runs.
fn clearance_cell(x: &Sweep) -> String {
    format!(
        "{}; {}",
        f(x.clearance_min * 1e3, 1),
        f(x.clearance_median * 1e3, 1)
    )
}

/// What the thesis prints of its run's outcome: segments, median and largest generation time
/// [ms], the range of the IK-MPC times [ms] ("—" where it prints nothing).
fn thesis_outcome(init: Option<&ThesisTable>, times: Option<&ThesisTable>) -> [String; 4] {
    let na = || "—".to_string();
    let segments = init
        .and_then(|t| t.segments)
        .or_else(|| times.map(|t| t.rows.len()))
        .map_or_else(na, |n| n.to_string());
    match times {
        Some(t) => {
            let g = t.column("gen_time_s");
            let (_, gmax) = range(g.iter().copied());
            let (lo, hi) = range(t.column("mpc_avg_s"));
            [
                segments,
                f(median(g.iter().copied()) * 1e3, 0),
                f(gmax * 1e3, 0),
                format!("{}–{} (per segment)", f(lo * 1e3, 2), f(hi * 1e3, 2)),
            ]
        }
        None => [segments, na(), na(), na()],
    }
}

/// The outcome of our runs: the representative run and the sweeps under both presets, beside
/// what the thesis reports of its one run.
fn outcome_table(
    s: &mut String,
    init: Option<&ThesisTable>,
    times: Option<&ThesisTable>,
    e: &Experiment,
    r: &RepresentativeRun,
    sweeps: &[SweepRun],
) {
    let d = sweep_stats(sweeps, &e.scenario, "default");
    let t = sweep_stats(sweeps, &e.scenario, "thesis");
    let m = &r.summary;
    let in_thesis = e.section != "—";
    let na = || "—".to_string();
    let [thesis_segments, gen_med, gen_max, mpc_range] = thesis_outcome(init, times);
    // A row whose two sweep cells are `text` of the default and the thesis-preset sweeps.
    let row = |label: &str, thesis: String, ours: String, text: &dyn Fn(&Sweep) -> String| {
        vec![label.to_string(), thesis, ours, text(&d), text(&t)]
    };
    let rows: Vec<Vec<String>> = vec![
        vec![
            "runs".into(),
            if in_thesis { "1".into() } else { na() },
            if r.random {
                format!("1 (seed {})", m.seed)
            } else {
                "1 (fixed scene)".into()
            },
            format!("{} ({})", d.runs, d.seeds_text()),
            format!("{} ({})", t.runs, t.seeds_text()),
        ],
        row(
            "success (goals, no contact, no limit violation)",
            e.result.clone(),
            if m.success {
                "yes".into()
            } else {
                format!("no: {}", m.failure.clone().unwrap_or_default())
            },
            &|x| x.rate(x.success),
        ),
        row(
            "every goal reached (target, then home)",
            na(),
            if m.reached_target && m.returned_home {
                "yes".into()
            } else {
                "no".into()
            },
            &|x| x.rate(x.goals),
        ),
        row(
            "segments (median, min–max)",
            thesis_segments,
            m.segments.to_string(),
            &segments_cell,
        ),
        row(
            "generation time per segment, median [ms]",
            gen_med,
            f(m.planner_ms.median, 2),
            &|x| f(x.gen_median_ms, 2),
        ),
        row(
            "generation time per segment, max [ms]",
            gen_max,
            f(m.planner_ms.max, 1),
            &|x| f(x.gen_max_ms, 1),
        ),
        row(
            "IK-MPC time per iteration, median [ms]",
            mpc_range,
            f(m.mpc_step_us.median * 1e-3, 3),
            &|x| f(x.mpc_median_us * 1e-3, 3),
        ),
        row(
            "min true clearance [mm] (min; median over runs)",
            e.clearance.clone().unwrap_or_else(na),
            f(m.min_clearance_m * 1e3, 1),
            &clearance_cell,
        ),
        row(
            "min true self clearance [mm]",
            e.self_clearance.clone().unwrap_or_else(na),
            f(m.min_self_clearance_m * 1e3, 1),
            &|x| f(x.self_min * 1e3, 1),
        ),
        row(
            "collision / self-collision steps (all runs)",
            na(),
            format!("{} / {}", m.collisions, m.self_collisions),
            &|x| format!("{} / {}", x.collisions, x.self_collisions),
        ),
        vec![
            "simulated time [s]".into(),
            na(),
            f(m.sim_time_s, 2),
            na(),
            na(),
        ],
    ];
    let _ = writeln!(s, "Outcome of our runs:\n");
    table(
        s,
        &[
            "",
            "thesis",
            "ours: representative run (default)",
            "ours: default, sweep",
            "ours: --preset thesis, sweep",
        ],
        &rows,
    );
    failure_lines(s, &d, &t);
}

/// The first failures of each sweep, a line per preset (all of them are in reproduce.json).
fn failure_lines(s: &mut String, d: &Sweep, t: &Sweep) {
    for (name, x) in [("default", d), ("--preset thesis", t)] {
        if x.failures.is_empty() {
            continue;
        }
        let shown: Vec<String> = x
            .failures
            .iter()
            .take(3)
            .map(|(seed, why)| match seed {
                Some(k) => format!("seed {k}: {why}"),
                None => why.clone(),
            })
            .collect();
        let more = x.failures.len().saturating_sub(3);
        let _ = writeln!(
            s,
            "Failures ({name}): {}{}\n",
            shown.join("; "),
            if more > 0 {
                format!("; and {more} more (reproduce.json)")
            } else {
                String::new()
            }
        );
    }
}

/// Tables 4.5 and 4.7: the thesis' segments beside the representative run's.
fn segment_table(s: &mut String, t: &ThesisTable, r: &RepresentativeRun) {
    let th_time = t.column("traj_time_s");
    let th_gen = t.column("gen_time_s");
    let th_mpc = t.column("mpc_avg_s");
    let ours = &r.segments;
    let _ = writeln!(
        s,
        "Ours: the representative run's {} segments (seed {}, default preset). *Traj. Time*: \
         the segment's duration as planned, *followed*: until the next plan replaced it; \
         *Gen. Time*: the planner call (polytope and trajectory); *IK-MPC*: the mean MPC step \
         while it was followed.\n",
        ours.len(),
        r.summary.seed
    );
    let n = th_time.len().max(ours.len());
    let shown = n.min(MAX_SEGMENT_ROWS);
    let mut rows = Vec::new();
    for i in 0..shown {
        let th = |v: &[f64], scale: f64, d: usize| {
            v.get(i)
                .map_or_else(|| "—".to_string(), |x| f(x * scale, d))
        };
        let o = ours.get(i);
        rows.push(vec![
            (i + 1).to_string(),
            th(&th_time, 1.0, 4),
            o.map_or_else(|| "—".into(), |o| f(o.duration_s, 4)),
            o.map_or_else(|| "—".into(), |o| f(o.followed_s, 2)),
            th(&th_gen, 1.0, 4),
            o.map_or_else(|| "—".into(), |o| sig(o.gen_time_s)),
            th(&th_mpc, 1e3, 4),
            o.map_or_else(|| "—".into(), |o| f(o.mpc_avg_us * 1e-3, 4)),
            o.map_or_else(|| "—".into(), |o| o.kind.to_string()),
        ]);
    }
    if n > shown {
        rows.push(vec![
            format!("… {} more", n - shown),
            String::new(),
            String::new(),
            String::new(),
            String::new(),
            String::new(),
            String::new(),
            String::new(),
            String::new(),
        ]);
    }
    let med = |v: &[f64], scale: f64, d: usize| f(median(v.iter().map(|x| x * scale)), d);
    let od: Vec<f64> = ours.iter().map(|o| o.duration_s).collect();
    let of: Vec<f64> = ours.iter().map(|o| o.followed_s).collect();
    let og: Vec<f64> = ours.iter().map(|o| o.gen_time_s).collect();
    let om: Vec<f64> = ours.iter().map(|o| o.mpc_avg_us * 1e-3).collect();
    rows.push(vec![
        "**median**".into(),
        med(&th_time, 1.0, 4),
        med(&od, 1.0, 4),
        med(&of, 1.0, 2),
        med(&th_gen, 1.0, 4),
        sig(median(og.iter().copied())),
        med(&th_mpc, 1e3, 4),
        med(&om, 1.0, 4),
        format!(
            "{} reconf.",
            ours.iter().filter(|o| o.kind == "reconfiguration").count()
        ),
    ]);
    table(
        s,
        &[
            "Iteration",
            "Traj. Time [s]: thesis",
            "ours",
            "ours: followed [s]",
            "Traj. Gen. Time [s]: thesis",
            "ours",
            "IK-MPC avg [ms]: thesis",
            "ours",
            "ours: kind",
        ],
        &rows,
    );
}

/// The representative run's figures, each with the thesis figure it stands for.
fn figures(s: &mut String, e: &Experiment, r: &RepresentativeRun) {
    let items: [(&str, &str); 9] = [
        ("initial", "initial configuration (render)"),
        (
            "final",
            "the performed path and every polytope: the free space seen (render)",
        ),
        ("tracking", "task-space tracking (ZYZ angles unwrapped)"),
        ("joints", "joint positions with their limits"),
        ("joint_velocities", "joint velocities"),
        ("joint_accelerations", "joint accelerations (the MPC input)"),
        (
            "obstacle_distances",
            "true distance of every link to every obstacle",
        ),
        ("self_distances", "self-collision distances"),
        ("mpc_time", "time of every MPC step"),
    ];
    let _ = writeln!(
        s,
        "Figures of the representative run (`runs/{}/`):\n",
        e.scenario
    );
    for (key, what) in items {
        let Some(path) = r.figures.get(key) else {
            continue;
        };
        let fig = match e.figures.get(key) {
            Some(n) => format!(" — thesis Fig. {n}"),
            None => String::new(),
        };
        let _ = writeln!(s, "**{what}**{fig}\n\n![{what}]({path})\n");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_and_numbers() {
        assert_eq!(median([3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median([4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median([f64::NAN]).is_nan());
        assert_eq!(range([2.0, f64::NAN, -1.0]), (-1.0, 2.0));
        assert_eq!(sig(1.55244), "1.552");
        assert_eq!(sig(0.0103), "0.01030");
        assert_eq!(sig(4.19e5), "4.19e5");
        assert_eq!(f(f64::NAN, 2), "—");
        let mut s = String::new();
        table(&mut s, &["a", "b"], &[vec!["1".into(), "x|y".into()]]);
        assert_eq!(s, "| a | b |\n| --- | --- |\n| 1 | x\\|y |\n\n");
    }
}
