//! Plots of a finished run (`twin report --out DIR`), after the thesis' Figures 4.19–4.22:
//! task-space tracking, joint positions, velocities and accelerations with their limits, the
//! distance of every link to every obstacle with the security distance d_s, the self-collision
//! distances with their security distance, and the time of every MPC step.
//!
//! Reads `DIR/summary.json`, `DIR/trajectory.csv` and, when present, `DIR/distances.csv` (see
//! [`crate::sim::record`]); writes the PNG files of [`FIGURES`] into `DIR`. Only recorded data is
//! drawn: the report never drives the loop.

pub mod data;
pub mod plots;

use std::path::{Path, PathBuf};

use data::{RunData, Table};
use plots::{Cell, Figure, Panel, Series, Stroke, PALETTE};
use plotters::style::RGBColor;

use crate::robot::N_JOINTS;
use crate::sim::record::body_name;
use crate::world::truth::N_BODIES;
use crate::Result;

/// The files a report writes, in order.
pub const FIGURES: [&str; 7] = [
    "tracking.png",
    "joint_positions.png",
    "joint_velocities.png",
    "joint_accelerations.png",
    "obstacle_distances.png",
    "self_distances.png",
    "mpc_time.png",
];

/// One written figure.
#[derive(Clone, Debug, PartialEq)]
pub struct Written {
    /// Where the PNG was written: `DIR` joined with its name in [`FIGURES`].
    pub path: PathBuf,
    /// Width and height [px].
    pub size: (u32, u32),
}

const RED: RGBColor = RGBColor(214, 39, 40);
const BLUE: RGBColor = RGBColor(31, 119, 180);
const BLACK: RGBColor = RGBColor(0, 0, 0);
/// Size of one chart in a grid [px].
const CELL: (u32, u32) = (620, 420);

/// One body's distance series: the body index and its column.
type BodySeries<'a> = (usize, &'a [f64]);

/// Writes every figure of [`FIGURES`] for the run in `dir`; returns what was written.
pub fn report(dir: &Path) -> Result<Vec<Written>> {
    let run = RunData::load(dir)?;
    let figures = [
        tracking(&run)?,
        joints(
            &run,
            "q",
            "position",
            "q",
            "rad",
            &run.limits.q_min,
            &run.limits.q_max,
        )?,
        joints(
            &run,
            "qd",
            "velocity",
            "dq/dt",
            "rad/s",
            &run.limits.qd_max.map(|v| -v),
            &run.limits.qd_max,
        )?,
        joints(
            &run,
            "qdd",
            "acceleration (MPC input)",
            "d²q/dt²",
            "rad/s²",
            &run.limits.qdd_max.map(|v| -v),
            &run.limits.qdd_max,
        )?,
        obstacle_distances(&run)?,
        self_distances(&run)?,
        mpc_time(&run)?,
    ];
    let mut out = Vec::new();
    for (name, fig) in FIGURES.iter().zip(figures) {
        let path = dir.join(name);
        let size = fig.save(&path)?;
        out.push(Written { path, size });
    }
    Ok(out)
}

fn time(run: &RunData) -> Result<&[f64]> {
    run.trajectory.col("t_s")
}

/// Span of the time column (for horizontal lines).
fn span(t: &[f64]) -> (f64, f64) {
    let lo = t
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    let hi = t
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if lo.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    }
}

fn chart(title: impl Into<String>, y_label: impl Into<String>, series: Vec<Series>) -> Cell {
    Cell::Chart(Panel {
        title: title.into(),
        x_label: "t [s]".into(),
        y_label: y_label.into(),
        series,
        ..Panel::default()
    })
}

/// Fig. 4.19: performed pose (solid red) against the planner's reference (dashed blue).
fn tracking(run: &RunData) -> Result<Figure> {
    let tr = &run.trajectory;
    let t = time(run)?;
    let axes = [
        ("x", "x [m]"),
        ("y", "y [m]"),
        ("z", "z [m]"),
        ("phi", "φ [rad]"),
        ("theta", "θ [rad]"),
        ("psi", "ψ [rad]"),
    ];
    let mut cells = Vec::new();
    for (i, (a, unit)) in axes.into_iter().enumerate() {
        let ee = tr.col(&format!("ee_{a}"))?;
        let rf = tr.col(&format!("ref_{a}"))?;
        // The ZYZ angles wrap at ±π: drawn unwrapped (no vertical jumps), the reference on the
        // performed angle's branch.
        let (ee, rf) = if i >= 3 {
            let ee = plots::unwrap_angles(ee);
            let first = ee.iter().copied().find(|v| v.is_finite());
            let rf = plots::unwrap_angles_near(rf, first);
            (ee, rf)
        } else {
            (ee.to_vec(), rf.to_vec())
        };
        let sym = unit.split(' ').next().unwrap_or(a);
        let title = if i >= 3 {
            format!("end effector {sym} (unwrapped)")
        } else {
            format!("end effector {sym}")
        };
        cells.push(chart(
            title,
            unit,
            vec![
                Series::new("performed", t, &ee, RED),
                Series::new("reference", t, &rf, BLUE).dashed(),
            ],
        ));
    }
    Ok(Figure {
        title: format!("Task-space tracking: {}", run.title),
        cells,
        cols: 3,
        cell: CELL,
    })
}

/// Fig. 4.20 (one of its rows): a quantity of every joint with its lower and upper limits.
fn joints(
    run: &RunData,
    col: &str,
    what: &str,
    sym: &str,
    unit: &str,
    lo: &[f64; N_JOINTS],
    hi: &[f64; N_JOINTS],
) -> Result<Figure> {
    let t = time(run)?;
    let (t0, t1) = span(t);
    let mut cells = Vec::new();
    for j in 0..N_JOINTS {
        let y = run.trajectory.col(&format!("{col}{}", j + 1))?;
        let name = sym.replacen('q', &format!("q{}", j + 1), 1);
        cells.push(chart(
            format!("joint {}", j + 1),
            format!("{name} [{unit}]"),
            vec![
                Series::new(name, t, y, BLUE),
                Series::hline("limits", t0, t1, hi[j], RED),
                Series::hline("", t0, t1, lo[j], RED),
            ],
        ));
    }
    Ok(Figure {
        title: format!("Joint {what}: {}", run.title),
        cells,
        cols: 3,
        cell: CELL,
    })
}

/// The planner's d_s per step (from `d_security_m`), or the recorded constant.
fn d_security(run: &RunData, t: &[f64]) -> Series {
    let (t0, t1) = span(t);
    let label = "security distance d_s";
    match run.trajectory.get("d_security_m") {
        Some(d) if d.iter().any(|v| v.is_finite()) => Series::new(label, t, d, BLACK).dashed(),
        _ => Series::hline(label, t0, t1, run.limits.d_security, BLACK),
    }
}

/// Upper end of the distance axes [m]: the truth is exact below 0.1 m, and what matters for
/// the constraints happens well below this.
const DIST_AXIS_MAX: f64 = 0.3;

/// A y range from the data's minimum (at most 0) to [`DIST_AXIS_MAX`].
fn dist_range(series: &[Series]) -> (f64, f64) {
    let lo = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::min);
    (lo - 0.01, DIST_AXIS_MAX)
}

/// Columns of `distances.csv` whose name starts with `prefix` and ends in `@BODY`, per body.
fn per_body<'a>(dist: &'a Table, prefix: &str) -> Vec<(usize, &'a [f64])> {
    (0..N_BODIES)
        .filter_map(|b| {
            dist.get(&format!("{prefix}@{}", body_name(b)))
                .map(|c| (b, c))
        })
        .collect()
}

/// Names of the obstacles in `distances.csv`, in column order.
fn obstacle_names(dist: &Table) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for n in &dist.names {
        if let Some(rest) = n.strip_prefix("obstacle:") {
            if let Some((name, _)) = rest.rsplit_once('@') {
                if names.last().map(String::as_str) != Some(name) {
                    names.push(name.to_string());
                }
            }
        }
    }
    names
}

fn panel(title: String, y_label: &str, series: Vec<Series>, range: (f64, f64)) -> Cell {
    Cell::Chart(Panel {
        title,
        x_label: "t [s]".into(),
        y_label: y_label.into(),
        y_range: Some(range),
        legend: Some(false),
        series,
    })
}

/// Fig. 4.21: true distance of every arm body to every obstacle (and the ground), with d_s;
/// a first chart with the run's closest true and perceived distances.
fn obstacle_distances(run: &RunData) -> Result<Figure> {
    let tr = &run.trajectory;
    let t = time(run)?;
    let ds = d_security(run, t);
    let mut first = vec![Series::new(
        "true clearance (all obstacles, ground)",
        t,
        tr.col("true_clearance_m")?,
        RED,
    )];
    if let Some(p) = tr.get("perceived_min_m") {
        first.push(Series::new("perceived (link segment → cloud)", t, p, BLUE));
    }
    first.push(ds.clone());
    let r = dist_range(&first);
    let mut cells = vec![Cell::Chart(Panel {
        title: "closest distances".into(),
        x_label: "t [s]".into(),
        y_label: "distance [m]".into(),
        y_range: Some(r),
        legend: Some(true),
        series: first,
    })];
    let color = |b: usize| PALETTE[b % PALETTE.len()];
    if let Some(dist) = &run.distances {
        let td = dist.col("t_s")?;
        let mut groups: Vec<(String, Vec<BodySeries>)> = obstacle_names(dist)
            .into_iter()
            .map(|n| {
                let cols = per_body(dist, &format!("obstacle:{n}"));
                (format!("obstacle '{n}'"), cols)
            })
            .collect();
        groups.push(("ground".into(), per_body(dist, "ground")));
        for (title, cols) in groups {
            let mut series: Vec<Series> = cols
                .iter()
                .map(|(b, c)| Series::new(body_name(*b), td, c, color(*b)))
                .collect();
            series.push(ds.clone());
            let r = dist_range(&series);
            cells.push(panel(title, "distance [m]", series, r));
        }
        let mut keys: Vec<(String, RGBColor, Stroke)> = (0..N_BODIES)
            .map(|b| (body_name(b), color(b), Stroke::Solid))
            .collect();
        keys.push(("security distance d_s".into(), BLACK, Stroke::Dashed));
        cells.push(Cell::Legend {
            title: "arm bodies".into(),
            keys,
            notes: vec![
                "True distances (Parry), negative".into(),
                "= penetration; exact below 0.1 m,".into(),
                "lower bounds above; axes end".into(),
                format!("at {DIST_AXIS_MAX} m."),
            ],
        });
    }
    let cols = if cells.len() <= 4 { 2 } else { 4 };
    Ok(Figure {
        title: format!("Link–obstacle distances: {}", run.title),
        cells,
        cols,
        // Wide enough for the title with two columns (520 cut it at both ends).
        cell: (640, 380),
    })
}

/// Fig. 4.22: distances between non-adjacent bodies (the closest pairs), with the
/// self-collision security distance.
fn self_distances(run: &RunData) -> Result<Figure> {
    let tr = &run.trajectory;
    let t = time(run)?;
    let (t0, t1) = span(t);
    let mut series =
        vec![Series::new("closest pair", t, tr.col("true_self_clearance_m")?, BLACK).width(4)];
    if let Some(dist) = &run.distances {
        let td = dist.col("t_s")?;
        let mut pairs: Vec<(f64, String, &[f64])> = dist
            .names
            .iter()
            .zip(&dist.cols)
            .filter_map(|(n, c)| {
                let rest = n.strip_prefix("self:")?;
                let m = c
                    .iter()
                    .copied()
                    .filter(|v| v.is_finite())
                    .fold(f64::INFINITY, f64::min);
                Some((m, rest.replace('@', " ↔ "), c.as_slice()))
            })
            .filter(|(m, _, _)| *m < DIST_AXIS_MAX)
            .collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (i, (_, name, c)) in pairs.into_iter().take(8).enumerate() {
            series.push(Series::new(name, td, c, PALETTE[i % PALETTE.len()]));
        }
    }
    series.push(Series::hline(
        "self-collision security distance",
        t0,
        t1,
        run.limits.self_d_security,
        RED,
    ));
    let r = dist_range(&series);
    let cell = Cell::Chart(Panel {
        title: "distances between non-adjacent bodies (closest pairs)".into(),
        x_label: "t [s]".into(),
        y_label: "distance [m]".into(),
        y_range: Some(r),
        legend: Some(true),
        series,
    });
    Ok(Figure {
        title: format!("Self-collision distances: {}", run.title),
        cells: vec![cell],
        cols: 1,
        cell: (1400, 700),
    })
}

/// The time of every MPC step (QP build + solve), its median, and the steps that fell back.
fn mpc_time(run: &RunData) -> Result<Figure> {
    let tr = &run.trajectory;
    let t = time(run)?;
    let (t0, t1) = span(t);
    let us = tr.col("mpc_us")?;
    let mut sorted: Vec<f64> = us.iter().copied().filter(|v| v.is_finite()).collect();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let mut series = vec![
        Series::new("MPC step", t, us, BLUE).width(1),
        Series::hline(format!("median {median:.0} µs"), t0, t1, median, BLACK),
    ];
    if let Some(fb) = tr.get("fallback") {
        let y: Vec<f64> = us
            .iter()
            .zip(fb)
            .map(|(u, f)| if *f > 0.5 { *u } else { f64::NAN })
            .collect();
        if y.iter().any(|v| v.is_finite()) {
            series.push(Series::new("fallback (braking)", t, &y, RED).dots());
        }
    }
    let p99 = sorted
        .get(((sorted.len() as f64 - 1.0) * 0.995).round().max(0.0) as usize)
        .copied()
        .unwrap_or(1.0);
    let cell = Cell::Chart(Panel {
        title: "time of one MPC step (QP build + solve); axis clipped at the 99.5th percentile"
            .into(),
        x_label: "t [s]".into(),
        y_label: "MPC step time [µs]".into(),
        y_range: Some((0.0, (p99 * 1.1).max(median * 2.0).max(1.0))),
        legend: Some(true),
        series,
    });
    Ok(Figure {
        title: format!("MPC step time: {}", run.title),
        cells: vec![cell],
        cols: 1,
        cell: (1400, 600),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    /// A run whose φ and ψ turn steadily through ±π (the recorded columns wrap) and whose
    /// other columns are zero.
    fn wrapping_run() -> RunData {
        let n = 300;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 0.01).collect();
        let wrap = |a: f64| (a + PI).rem_euclid(TAU) - PI;
        let mut names = Vec::new();
        let mut cols = Vec::new();
        for name in data::required_columns() {
            let col: Vec<f64> = match name.as_str() {
                "t_s" => t.clone(),
                "ee_phi" => t.iter().map(|t| wrap(2.0 + 1.5 * t)).collect(),
                "ref_phi" => t.iter().map(|t| wrap(2.05 + 1.5 * t)).collect(),
                "ee_psi" => t.iter().map(|t| wrap(-2.0 - 1.5 * t)).collect(),
                "ref_psi" => t.iter().map(|t| wrap(-2.0 - 1.5 * t - 0.1)).collect(),
                _ => vec![0.0; n],
            };
            names.push(name);
            cols.push(col);
        }
        RunData {
            title: "wrapping".into(),
            limits: data::Limits::default(),
            trajectory: Table {
                path: PathBuf::from("trajectory.csv"),
                names,
                cols,
            },
            distances: None,
        }
    }

    #[test]
    fn the_tracking_figure_draws_wrapping_angles_without_jumps() {
        let run = wrapping_run();
        for a in ["ee_phi", "ee_psi"] {
            let raw = run.trajectory.col(a).unwrap();
            assert!(
                raw.windows(2).any(|w| (w[1] - w[0]).abs() > PI),
                "{a} wraps in the data"
            );
        }
        let fig = tracking(&run).unwrap();
        for cell in [3, 5] {
            let Cell::Chart(p) = &fig.cells[cell] else {
                panic!("cell {cell} is a chart")
            };
            for s in &p.series {
                let y: Vec<f64> = s.points.iter().map(|p| p.1).collect();
                let jump = y
                    .windows(2)
                    .map(|w| (w[1] - w[0]).abs())
                    .fold(0.0f64, f64::max);
                assert!(jump < 0.1, "{}: '{}' jumps by {jump}", p.title, s.label);
            }
            // Performed and reference on the same branch: 0.05–0.1 rad apart, not 2π.
            let (a, b) = (&p.series[0].points, &p.series[1].points);
            assert!(a.iter().zip(b).all(|(a, b)| (a.1 - b.1).abs() < 0.2));
        }
    }
}
