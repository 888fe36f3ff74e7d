//! `twin validate merge A.json B.json …`: the reports of a sharded `twin validate` (each
//! `twin validate --json` of a part of the seeds) merged into the report of the whole run.
//!
//! The merge is exact, not an estimate: the counts (`runs`, `reached`, `returned`,
//! `succeeded`, `collisions`, `self_collisions`, `limit_violations`, `qp_failures`) are sums,
//! `min_clearance_m` the minimum, `failures` the concatenation in seed order, `seeds` the union.
//! Of `mpc_step_us`, `max` is the maximum of the maxima, and `median` and `p99` (the median of
//! the runs' medians and of their 99th percentiles) are computed again from the runs' own
//! figures each report carries (`run_medians`, `run_p99s`), concatenated in seed order: the
//! merged report holds what the unsharded run computes from the same runs. Only `wall_time_s`
//! is not the unsharded run's: it is the sum of the shards' wall times (the compute time they
//! took, not how long the cluster took). Reports of `--oracle` keep their oracle: `solvable`
//! and `succeeded_solvable` are sums, each failure keeps its `solvable` flag.
//!
//! Refused, with exit status 2 and the files named: a file that is not such a report; reports
//! of different scenarios (name or [`super::validate::scenario_digest`]) or of different
//! settings (the first differing key is named); reports with and without `--oracle`, or of
//! different oracle settings; a report whose oracle counts do not add up; seeds held by two
//! files; seeds between two files that no file holds; and seeds of a shard's whole range
//! (`shard.of`) that no file holds (a shard that did not run).

use std::path::{Path, PathBuf};

use super::validate::{BatchTimes, MissionTimes, Report};
use crate::{Error, Result};

/// One report to merge and the file it came from.
#[derive(Clone, Debug)]
pub struct Input {
    /// The file, as given on the command line.
    pub path: PathBuf,
    /// Its report.
    pub report: Report,
}

fn shown(p: &Path) -> String {
    crate::error::plain(&p.display().to_string())
}

fn refuse(message: String) -> Error {
    Error::invalid("merge", message)
}

/// Reads the report `path` (the output of `twin validate --json`).
pub fn read_report(path: &Path) -> Result<Input> {
    let text = crate::input::read_text(path, crate::input::SUMMARY_LIMIT, "a validate report")?;
    let report: Report = serde_json::from_str(text.trim()).map_err(|e| {
        refuse(format!(
            "{} is not a report of `twin validate --json` ({e})",
            shown(path)
        ))
    })?;
    let [a, b] = report.seeds;
    if a > b || report.runs as u64 != b - a {
        return Err(refuse(format!(
            "{}: {} runs for seeds {a}..{b}: not a whole report of that range",
            shown(path),
            report.runs
        )));
    }
    check_oracle_counts(path, &report)?;
    Ok(Input {
        path: path.to_path_buf(),
        report,
    })
}

/// A report's oracle fields all there (with `oracle`) or all absent, and adding up: every
/// solvable seed either succeeded or is a failure flagged solvable.
fn check_oracle_counts(path: &Path, r: &Report) -> Result<()> {
    let flagged = r.failures.iter().filter(|f| f.solvable.is_some()).count();
    let bad = |what: String| {
        Err(refuse(format!(
            "{}: {what}: not a whole report of `twin validate`",
            shown(path)
        )))
    };
    match (&r.oracle, r.solvable, r.succeeded_solvable) {
        (None, None, None) if flagged == 0 => Ok(()),
        (None, ..) => bad("oracle labels without the oracle's settings".into()),
        (Some(_), Some(n), Some(k)) if flagged == r.failures.len() => {
            let failed = r
                .failures
                .iter()
                .filter(|f| f.solvable == Some(true))
                .count();
            if n > r.runs || k > r.succeeded || k + failed != n {
                return bad(format!(
                    "solvable {n}, succeeded_solvable {k} and {failed} solvable failures of {} runs do not add up",
                    r.runs
                ));
            }
            Ok(())
        }
        (Some(_), ..) => bad("the oracle's settings without every label".into()),
    }
}

/// The first dotted key where two settings trees differ, with the two values.
fn first_difference(a: &serde_json::Value, b: &serde_json::Value, at: &str) -> Option<String> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let key = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(p), Some(q)) => {
                        if let Some(d) = first_difference(p, q, &key) {
                            return Some(d);
                        }
                    }
                    (p, q) => {
                        let show =
                            |v: Option<&Value>| v.map_or("(absent)".into(), |v| v.to_string());
                        return Some(format!("{key} = {} vs {}", show(p), show(q)));
                    }
                }
            }
            None
        }
        (x, y) if x == y => None,
        (x, y) => Some(format!(
            "{} = {x} vs {y}",
            if at.is_empty() { "settings" } else { at }
        )),
    }
}

/// Merges `inputs` (at least one) into the report of the whole run; see the module docs.
pub fn merge(inputs: &[Input]) -> Result<Report> {
    let first = inputs
        .first()
        .ok_or_else(|| refuse("give at least one report".into()))?;
    check_same_run(first, &inputs[1..])?;
    let order = seed_order(inputs)?;
    totals(first, &order)
}

/// Every input of one scenario, one scene and the same settings as `first`.
fn check_same_run(first: &Input, rest: &[Input]) -> Result<()> {
    for i in rest {
        let (a, b) = (&first.report, &i.report);
        if a.scenario != b.scenario {
            return Err(refuse(format!(
                "{} and {} are of different scenarios ('{}' vs '{}')",
                shown(&first.path),
                shown(&i.path),
                crate::error::plain(&a.scenario),
                crate::error::plain(&b.scenario)
            )));
        }
        if a.scenario_digest != b.scenario_digest {
            return Err(refuse(format!(
                "{} and {} are of different scenes named '{}' (digest {} vs {}: the file changed?)",
                shown(&first.path),
                shown(&i.path),
                crate::error::plain(&a.scenario),
                crate::error::plain(&a.scenario_digest),
                crate::error::plain(&b.scenario_digest)
            )));
        }
        if let Some(d) = first_difference(&a.settings, &b.settings, "") {
            return Err(refuse(format!(
                "{} and {} differ in settings: {}",
                shown(&first.path),
                shown(&i.path),
                crate::error::plain(&d)
            )));
        }
        check_same_oracle(first, i)?;
    }
    Ok(())
}

/// `a` and `b` both without the oracle, or both with the same oracle settings.
fn check_same_oracle(a: &Input, b: &Input) -> Result<()> {
    let (pa, pb) = (&a.path, &b.path);
    match (&a.report.oracle, &b.report.oracle) {
        (None, None) => Ok(()),
        (Some(x), Some(y)) => {
            let value = |p| serde_json::to_value(p).unwrap_or_default();
            match first_difference(&value(x), &value(y), "oracle") {
                None => Ok(()),
                Some(d) => Err(refuse(format!(
                    "{} and {} differ in oracle settings: {}",
                    shown(pa),
                    shown(pb),
                    crate::error::plain(&d)
                ))),
            }
        }
        (x, _) => {
            let (with, without) = if x.is_some() { (pa, pb) } else { (pb, pa) };
            Err(refuse(format!(
                "{} was run with --oracle and {} without: run every shard with the same oracle flags",
                shown(with),
                shown(without)
            )))
        }
    }
}

/// The inputs in seed order, once every seed is held once, with no gap and no shard missing.
fn seed_order(inputs: &[Input]) -> Result<Vec<&Input>> {
    let mut order: Vec<&Input> = inputs.iter().collect();
    order.sort_by_key(|i| (i.report.seeds[0], i.report.seeds[1]));
    for w in order.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let (ea, sb) = (a.report.seeds[1], b.report.seeds[0]);
        if sb < ea {
            return Err(refuse(format!(
                "{} (seeds {}..{}) and {} (seeds {}..{}) both hold seeds {}..{}",
                shown(&a.path),
                a.report.seeds[0],
                ea,
                shown(&b.path),
                sb,
                b.report.seeds[1],
                sb,
                ea.min(b.report.seeds[1])
            )));
        }
        if sb > ea {
            return Err(refuse(format!(
                "no file holds seeds {ea}..{sb} (between {} and {}): a shard is missing",
                shown(&a.path),
                shown(&b.path)
            )));
        }
    }
    let lo = order[0].report.seeds[0];
    let hi = order[order.len() - 1].report.seeds[1];
    for i in &order {
        if let Some(s) = i.report.shard {
            let [a, b] = s.of;
            if a < lo || b > hi {
                let missing = if a < lo {
                    format!("{a}..{lo}")
                } else {
                    format!("{hi}..{b}")
                };
                return Err(refuse(format!(
                    "{} is shard {}/{} of seeds {a}..{b}, but no file holds seeds {missing}: a shard is missing",
                    shown(&i.path),
                    s.index,
                    s.count
                )));
            }
        }
    }
    Ok(order)
}

/// The totals of the inputs in seed `order` (checked by [`seed_order`]).
fn totals(first: &Input, order: &[&Input]) -> Result<Report> {
    let (lo, hi) = (
        order[0].report.seeds[0],
        order[order.len() - 1].report.seeds[1],
    );
    let r0 = &first.report;
    let mut out = Report::empty(
        r0.scenario.clone(),
        r0.scenario_digest.clone(),
        r0.settings.clone(),
        [lo, hi],
    );
    out.oracle = r0.oracle.clone();
    let (mut medians, mut p99s, mut max) = (Vec::new(), Vec::new(), 0.0f64);
    for i in order {
        let r = &i.report;
        out.runs += r.runs;
        out.reached += r.reached;
        out.returned += r.returned;
        out.succeeded += r.succeeded;
        if let (Some(n), Some(k)) = (r.solvable, r.succeeded_solvable) {
            *out.solvable.get_or_insert(0) += n;
            *out.succeeded_solvable.get_or_insert(0) += k;
        }
        out.collisions += r.collisions;
        out.self_collisions += r.self_collisions;
        out.limit_violations += r.limit_violations;
        out.qp_failures += r.qp_failures;
        out.min_clearance_m = out.min_clearance_m.min(r.min_clearance_m);
        out.failures.extend(r.failures.iter().cloned());
        out.wall_time_s += r.wall_time_s;
        if r.mpc_step_us.run_medians.len() != r.mpc_step_us.run_p99s.len() {
            return Err(refuse(format!(
                "{}: mpc_step_us holds {} run medians but {} run 99th percentiles",
                shown(&i.path),
                r.mpc_step_us.run_medians.len(),
                r.mpc_step_us.run_p99s.len()
            )));
        }
        for (m, own) in [
            (&mut out.time_to_target, &r.time_to_target),
            (&mut out.time_to_home, &r.time_to_home),
        ] {
            if own.times_s.len() != own.runs {
                return Err(refuse(format!(
                    "{}: a mission time lists {} runs' times for {} runs",
                    shown(&i.path),
                    own.times_s.len(),
                    own.runs
                )));
            }
            m.times_s.extend_from_slice(&own.times_s);
        }
        medians.extend_from_slice(&r.mpc_step_us.run_medians);
        p99s.extend_from_slice(&r.mpc_step_us.run_p99s);
        max = max.max(r.mpc_step_us.max);
    }
    out.failures.sort_by_key(|f| f.seed);
    out.mpc_step_us = BatchTimes::of(medians, p99s, max);
    out.time_to_target = MissionTimes::of(std::mem::take(&mut out.time_to_target.times_s));
    out.time_to_home = MissionTimes::of(std::mem::take(&mut out.time_to_home.times_s));
    Ok(out)
}
