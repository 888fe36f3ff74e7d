//! What `twin report` reads: a finished run's `summary.json`, `trajectory.csv` and (when the run
//! wrote it) `distances.csv`, parsed into named columns. Every problem is an [`Error`] naming
//! the file, and the line or column.

use std::path::{Path, PathBuf};

use crate::params::{MotionLimits, MpcParams, PlannerParams};
use crate::robot::{Chain, N_JOINTS};
use crate::{Error, Result};

/// A CSV file as named columns of numbers (an empty cell is NaN).
#[derive(Clone, Debug, Default)]
pub struct Table {
    /// The file it came from (for messages).
    pub path: PathBuf,
    /// The header's column names, in file order (`t_s`, `q1`, …).
    pub names: Vec<String>,
    /// `cols[j][i]`: column j, data row i.
    pub cols: Vec<Vec<f64>>,
}

impl Table {
    /// Parses `text` (a header line, then rows of numbers) read from `path`.
    pub fn parse(path: &Path, text: &str) -> Result<Table> {
        let bad =
            |msg: String| Error::invalid(path.display().to_string(), crate::error::plain(&msg));
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines
            .next()
            .ok_or_else(|| bad("empty file (no header line)".into()))?;
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut cols = vec![Vec::new(); names.len()];
        for (i, line) in lines {
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != names.len() {
                return Err(bad(format!(
                    "line {}: {} cells, the header names {}",
                    i + 1,
                    cells.len(),
                    names.len()
                )));
            }
            for (j, cell) in cells.iter().enumerate() {
                let c = cell.trim();
                let v = if c.is_empty() {
                    f64::NAN
                } else {
                    c.parse::<f64>().map_err(|_| {
                        bad(format!(
                            "line {}, column '{}': '{c}' is not a number",
                            i + 1,
                            names[j]
                        ))
                    })?
                };
                cols[j].push(v);
            }
        }
        if cols.first().is_none_or(|c| c.is_empty()) {
            return Err(bad("no data rows".into()));
        }
        Ok(Table {
            path: path.to_path_buf(),
            names,
            cols,
        })
    }

    /// Reads and parses the file at `path`.
    pub fn read(path: &Path) -> Result<Table> {
        let text = crate::input::read_text(path, crate::input::CSV_LIMIT, "a run's CSV file")?;
        Table::parse(path, &text)
    }

    /// Number of data rows.
    pub fn len(&self) -> usize {
        self.cols.first().map_or(0, Vec::len)
    }

    /// Whether there are no data rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The column named `name`, if any.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|j| self.cols[j].as_slice())
    }

    /// The column named `name`, or an error naming the file and the column.
    pub fn col(&self, name: &str) -> Result<&[f64]> {
        self.get(name).ok_or_else(|| {
            Error::invalid(
                self.path.display().to_string(),
                format!("missing column '{name}'"),
            )
        })
    }
}

/// Limits and distances drawn as lines (from `summary.json`'s `constraints`, or the defaults of
/// the loop for runs recorded before it was written).
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    /// Lower joint position limits (`constraints.q_min`) [rad].
    pub q_min: [f64; N_JOINTS],
    /// Upper joint position limits (`constraints.q_max`) [rad].
    pub q_max: [f64; N_JOINTS],
    /// Joint velocity limits (`constraints.qd_max`) [rad/s].
    pub qd_max: [f64; N_JOINTS],
    /// Joint acceleration limits (`constraints.qdd_max`) [rad/s²].
    pub qdd_max: [f64; N_JOINTS],
    /// The planner's security distance d̄_s [m].
    pub d_security: f64,
    /// Security distance of the self-collision dampers [m].
    pub self_d_security: f64,
}

impl Default for Limits {
    fn default() -> Self {
        let (q_min, q_max) = Chain::mycobot280().position_limits();
        let m = MotionLimits::default();
        Limits {
            q_min,
            q_max,
            qd_max: m.qd_max,
            qdd_max: m.qdd_max,
            d_security: PlannerParams::default().d_security,
            self_d_security: MpcParams::default().self_d_s,
        }
    }
}

/// Everything a report draws.
#[derive(Clone, Debug)]
pub struct RunData {
    /// One line naming the run, for figure titles.
    pub title: String,
    /// The limit lines, from `summary.json`'s `constraints`.
    pub limits: Limits,
    /// `trajectory.csv`, checked to hold every column a report draws.
    pub trajectory: Table,
    /// `distances.csv`, when the run wrote one.
    pub distances: Option<Table>,
}

/// Columns `trajectory.csv` must have for a report.
pub(crate) fn required_columns() -> Vec<String> {
    let mut v = vec!["t_s".to_string()];
    for p in ["q", "qd", "qdd"] {
        v.extend((1..=N_JOINTS).map(|j| format!("{p}{j}")));
    }
    for p in ["ee", "ref"] {
        v.extend(
            ["x", "y", "z", "phi", "theta", "psi"]
                .iter()
                .map(|a| format!("{p}_{a}")),
        );
    }
    v.extend(
        ["true_clearance_m", "true_self_clearance_m", "mpc_us"]
            .iter()
            .map(|s| s.to_string()),
    );
    v
}

/// Six numbers at `v[key]`, if present and well-formed.
fn six(v: &serde_json::Value, key: &str) -> Option<[f64; N_JOINTS]> {
    let a = v.get(key)?.as_array()?;
    if a.len() != N_JOINTS {
        return None;
    }
    let mut out = [0.0; N_JOINTS];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64()?;
    }
    Some(out)
}

/// The limits recorded in `summary`, falling back field by field to [`Limits::default`].
fn limits_of(summary: &serde_json::Value) -> Limits {
    let mut l = Limits::default();
    let Some(c) = summary.get("constraints") else {
        return l;
    };
    l.q_min = six(c, "q_min").unwrap_or(l.q_min);
    l.q_max = six(c, "q_max").unwrap_or(l.q_max);
    l.qd_max = six(c, "qd_max").unwrap_or(l.qd_max);
    l.qdd_max = six(c, "qdd_max").unwrap_or(l.qdd_max);
    if let Some(d) = c.get("d_security_m").and_then(|x| x.as_f64()) {
        l.d_security = d;
    }
    if let Some(d) = c.get("self_d_security_m").and_then(|x| x.as_f64()) {
        l.self_d_security = d;
    }
    l
}

/// A title line from the summary: scenario, seed, plant, solver, horizon.
fn title_of(summary: &serde_json::Value) -> String {
    let s = |k: &str| {
        summary
            .get(k)
            .map(|v| match v {
                serde_json::Value::String(s) => s.clone(),
                other => other.to_string(),
            })
            .unwrap_or_else(|| "?".into())
    };
    format!(
        "{} (seed {}, {} plant, {}, M = {})",
        s("scenario"),
        s("seed"),
        s("plant"),
        s("solver"),
        s("horizon")
    )
}

impl RunData {
    /// Loads the run in `dir`: `summary.json` and `trajectory.csv` are required,
    /// `distances.csv` is optional.
    pub fn load(dir: &Path) -> Result<RunData> {
        if !dir.is_dir() {
            return Err(Error::invalid(
                "--out",
                format!("{} is not a directory", dir.display()),
            ));
        }
        let sp = dir.join("summary.json");
        let text = crate::input::read_text(&sp, crate::input::SUMMARY_LIMIT, "summary.json")?;
        let summary: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| Error::invalid(sp.display().to_string(), e.to_string()))?;
        if !summary.is_object() {
            return Err(Error::invalid(
                sp.display().to_string(),
                "not a JSON object",
            ));
        }
        let trajectory = Table::read(&dir.join("trajectory.csv"))?;
        for c in required_columns() {
            trajectory.col(&c)?;
        }
        let dp = dir.join("distances.csv");
        let distances = if dp.exists() {
            let t = Table::read(&dp)?;
            t.col("t_s")?;
            Some(t)
        } else {
            None
        };
        Ok(RunData {
            title: title_of(&summary),
            limits: limits_of(&summary),
            trajectory,
            distances,
        })
    }
}
