//! `twin validate`: many seeded runs of one scenario in parallel, their table and JSON, and the
//! seed range split into shards for a cluster's job array (merged back by [`super::merge`]).
//! With an [`Oracle`] (`--oracle`) each seed is also labelled solvable or not from the true
//! geometry, and the report counts the solvable seeds and the successes among them.

use serde::{Deserialize, Serialize};

use super::config::RunConfig;
use super::oracle::{Oracle, OracleParams};
use super::record::{quantile, RunSummary, Spread};
use super::runner::run;
use crate::world::Scenario;
use crate::{Error, Result};

/// A seed range `A..B` (B exclusive), as `--seeds` takes it.
pub fn parse_seeds(s: &str) -> Result<std::ops::Range<u64>> {
    let bad = || Error::invalid("--seeds", format!("'{s}' is not a range A..B with A < B"));
    let (a, b) = s.split_once("..").ok_or_else(bad)?;
    let a: u64 = a.trim().parse().map_err(|_| bad())?;
    let b: u64 = b.trim().parse().map_err(|_| bad())?;
    if a >= b {
        return Err(bad());
    }
    Ok(a..b)
}

/// Refuses to run more than [`MAX_SEEDS`] seeds in one process (after `--shard`).
pub fn check_seed_count(seeds: &std::ops::Range<u64>) -> Result<()> {
    let n = seeds.end - seeds.start;
    if n > MAX_SEEDS {
        return Err(Error::invalid(
            "--seeds",
            format!(
                "{}..{} is {n} seeds, more than {MAX_SEEDS} in one process (split it with --shard)",
                seeds.start, seeds.end
            ),
        ));
    }
    Ok(())
}

/// Most seeds one `twin validate` runs: at about a second a run, 10 M seeds are months of one
/// machine (and every result is kept until the report); more is a typo or a job for `--shard`.
pub const MAX_SEEDS: u64 = 10_000_000;

/// Most threads `--jobs` may ask for.
pub const MAX_JOBS: usize = 1024;

/// `--shard I/N` (1-based I): the I-th of N contiguous parts of the seed range.
pub fn parse_shard(s: &str) -> Result<(u64, u64)> {
    let bad = || Error::invalid("--shard", format!("'{s}' is not I/N with 1 ≤ I ≤ N"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let i: u64 = i.trim().parse().map_err(|_| bad())?;
    let n: u64 = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || i == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

/// The seeds of shard (i, n) of `range`.
pub fn shard(range: std::ops::Range<u64>, (i, n): (u64, u64)) -> std::ops::Range<u64> {
    // In u128: len · i overflows u64 for ranges near the top of the seeds.
    let len = (range.end - range.start) as u128;
    let lo = range.start + (len * (i - 1) as u128 / n as u128) as u64;
    let hi = range.start + (len * i as u128 / n as u128) as u64;
    lo..hi
}

/// One failed run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// The seed of the run.
    pub seed: u64,
    /// Its `failure` text from `summary.json`, or `error: …` for a run that could not be set up.
    pub reason: String,
    /// With `--oracle`: whether the oracle found the scene solvable (absent without).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solvable: Option<bool>,
}

/// Which shard of which range a report holds (`--shard I/N` of `--seeds A..B`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardInfo {
    /// I, 1-based.
    pub index: u64,
    /// N.
    pub count: u64,
    /// The whole range A..B that was split, [A, B).
    pub of: [u64; 2],
}

/// The MPC step times of a batch: the median of the runs' median step times, the median of
/// their 99th percentiles and the maximum of their maxima [µs], with the runs' own medians and
/// 99th percentiles (in seed order) from which a merge of shards recomputes the first two
/// exactly.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BatchTimes {
    /// Median of the runs' median MPC step times [µs].
    pub median: f64,
    /// Median of the runs' 99th percentiles [µs].
    pub p99: f64,
    /// Maximum of the runs' maxima [µs].
    pub max: f64,
    /// Each run's median step time, in seed order (runs that could not be set up have none) [µs].
    pub run_medians: Vec<f64>,
    /// Each run's 99th percentile, in the order of `run_medians` [µs].
    pub run_p99s: Vec<f64>,
}

impl BatchTimes {
    /// The batch figures of the runs' medians, 99th percentiles and maxima.
    pub fn of(run_medians: Vec<f64>, run_p99s: Vec<f64>, max: f64) -> BatchTimes {
        BatchTimes {
            median: Spread::of(&run_medians).median,
            p99: Spread::of(&run_p99s).median,
            max,
            run_medians,
            run_p99s,
        }
    }
}

/// Mean and 90th percentile of one mission time over the runs that have it, and the runs'
/// own times in seed order, from which a merge of shards recomputes both exactly.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MissionTimes {
    /// Runs that have the time.
    pub runs: usize,
    /// Their mean [s] (0 for none).
    pub mean_s: f64,
    /// Their 90th percentile, nearest rank [s] (0 for none).
    pub p90_s: f64,
    /// Each run's time, in seed order [s].
    pub times_s: Vec<f64>,
}

impl MissionTimes {
    /// The figures of `times_s`.
    pub fn of(times_s: Vec<f64>) -> MissionTimes {
        let n = times_s.len();
        let mut sorted = times_s.clone();
        sorted.sort_by(f64::total_cmp);
        MissionTimes {
            runs: n,
            mean_s: if n == 0 {
                0.0
            } else {
                times_s.iter().sum::<f64>() / n as f64
            },
            p90_s: quantile(&sorted, 0.9),
            times_s,
        }
    }
}

/// A digest of the resolved scenario (its name, task, fixed obstacles and random draw, not the
/// path it was read from): 16 hex digits of FNV-1a 64 over the twin's own description of it.
/// Two reports of the same digest ran the same scene for each seed.
pub fn scenario_digest(s: &Scenario) -> String {
    let mut s = s.clone();
    s.source.clear();
    let text = format!("{s:?}");
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The smallest clearance of a report, read back: `null` (no run gave one: +∞ written by
/// serde_json as null) is +∞.
fn clearance_or_inf<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

/// The JSON of `twin validate`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Report {
    /// The scenario's name.
    pub scenario: String,
    /// [`scenario_digest`] of the scenario.
    pub scenario_digest: String,
    /// Every run setting (the [`RunConfig`] as `summary.json`'s `config` writes it).
    pub settings: serde_json::Value,
    /// The seed range run, [A, B) (the shard's part with `--shard`).
    pub seeds: [u64; 2],
    /// The shard this report holds (null: a whole range).
    pub shard: Option<ShardInfo>,
    /// With `--oracle`: the oracle's settings (absent without, as are `solvable`,
    /// `succeeded_solvable` and each failure's `solvable`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub oracle: Option<OracleParams>,
    /// Runs made.
    pub runs: usize,
    /// Runs that reached the target.
    pub reached: usize,
    /// Runs that then returned home (tasks that ask for it).
    pub returned: usize,
    /// Runs whose summary has `success`.
    pub succeeded: usize,
    /// With `--oracle`: seeds the oracle found solvable.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solvable: Option<usize>,
    /// With `--oracle`: runs that succeeded on a seed the oracle found solvable.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub succeeded_solvable: Option<usize>,
    /// Collision steps summed over the runs.
    pub collisions: usize,
    /// Self-collision steps summed over the runs.
    pub self_collisions: usize,
    /// Limit-violation steps summed over the runs.
    pub limit_violations: usize,
    /// QP fallback (braking) steps summed over the runs.
    pub qp_failures: usize,
    /// The smallest true clearance of any run [m]; negative: penetration depth.
    #[serde(deserialize_with = "clearance_or_inf")]
    pub min_clearance_m: f64,
    /// Median of the runs' median MPC step times, median of their 99th percentiles, maximum of
    /// their maxima, and the runs' own figures [µs].
    pub mpc_step_us: BatchTimes,
    /// Time to the target (`time_to_target_s`) over the runs that reached it.
    #[serde(default)]
    pub time_to_target: MissionTimes,
    /// Time from the target back home (`time_to_home_s`) over the runs that returned.
    #[serde(default)]
    pub time_to_home: MissionTimes,
    /// Every run that did not succeed, in seed order.
    pub failures: Vec<Failure>,
    /// Wall time of the whole batch [s].
    pub wall_time_s: f64,
}

/// Runs every seed of `seeds` on `jobs` threads; `progress(done, total)` after each run.
pub fn validate(
    scenario: &Scenario,
    seeds: std::ops::Range<u64>,
    config: &RunConfig,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Report> {
    validate_with(scenario, seeds, config, jobs, None, progress)
}

/// [`validate`], and with `oracle` each seed labelled solvable or not (a seed whose scene cannot
/// be set up is not solvable). The labels depend on the seed alone, not on `jobs`.
pub fn validate_with(
    scenario: &Scenario,
    seeds: std::ops::Range<u64>,
    config: &RunConfig,
    jobs: usize,
    oracle: Option<&Oracle>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Report> {
    use rayon::prelude::*;
    let t0 = std::time::Instant::now();
    let mut cfg = config.clone();
    cfg.keep_rows = false;
    check_seed_count(&seeds)?;
    let total = (seeds.end - seeds.start) as usize;
    if jobs > MAX_JOBS {
        return Err(Error::invalid(
            "--jobs",
            format!("{jobs} is more than {MAX_JOBS} threads"),
        ));
    }
    let done = std::sync::atomic::AtomicUsize::new(0);
    // No more threads than runs.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.clamp(1, total.max(1)))
        .build()
        .map_err(|e| Error::invalid("--jobs", e.to_string()))?;
    let results: Vec<SeedResult> = pool.install(|| {
        seeds
            .clone()
            .into_par_iter()
            .map(|seed| {
                let r = run(scenario, Some(seed), &cfg, &mut |_| true).map(|r| r.summary);
                let solvable =
                    oracle.map(|o| o.solvable(scenario, Some(seed)).is_ok_and(|v| v.solvable));
                let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                progress(d, total);
                (seed, r, solvable)
            })
            .collect()
    });
    let mut rep = Report::empty(
        scenario.name.clone(),
        scenario_digest(scenario),
        serde_json::to_value(config).map_err(|e| Error::serialize("settings", e))?,
        [seeds.start, seeds.end],
    );
    if let Some(o) = oracle {
        rep.oracle = Some(o.params().clone());
        rep.solvable = Some(0);
        rep.succeeded_solvable = Some(0);
    }
    let mut times = (Vec::new(), Vec::new(), 0.0f64);
    for (seed, r, solvable) in results {
        rep.add_run(seed, r, solvable, &mut times);
    }
    rep.mpc_step_us = BatchTimes::of(times.0, times.1, times.2);
    rep.time_to_target = MissionTimes::of(std::mem::take(&mut rep.time_to_target.times_s));
    rep.time_to_home = MissionTimes::of(std::mem::take(&mut rep.time_to_home.times_s));
    rep.wall_time_s = t0.elapsed().as_secs_f64();
    Ok(rep)
}

/// One seed of a batch: its seed, its run's summary, the oracle's label.
type SeedResult = (u64, Result<RunSummary>, Option<bool>);

impl Report {
    /// A report of no runs yet (zero counts, an infinite clearance) over `seeds`, to add runs
    /// or shards to.
    pub fn empty(
        scenario: String,
        scenario_digest: String,
        settings: serde_json::Value,
        seeds: [u64; 2],
    ) -> Report {
        Report {
            scenario,
            scenario_digest,
            settings,
            seeds,
            shard: None,
            oracle: None,
            runs: 0,
            reached: 0,
            returned: 0,
            succeeded: 0,
            solvable: None,
            succeeded_solvable: None,
            collisions: 0,
            self_collisions: 0,
            limit_violations: 0,
            qp_failures: 0,
            min_clearance_m: f64::INFINITY,
            mpc_step_us: BatchTimes::default(),
            time_to_target: MissionTimes::default(),
            time_to_home: MissionTimes::default(),
            failures: Vec::new(),
            wall_time_s: 0.0,
        }
    }

    /// Adds the run of `seed` (its summary or the error that stopped it, and the oracle's label
    /// when there is an oracle) to the counts; its MPC step times to `times` (the runs' medians,
    /// their 99th percentiles, the largest maximum).
    fn add_run(
        &mut self,
        seed: u64,
        r: Result<RunSummary>,
        solvable: Option<bool>,
        times: &mut (Vec<f64>, Vec<f64>, f64),
    ) {
        self.runs += 1;
        let success = r.as_ref().is_ok_and(|s| s.success);
        if solvable == Some(true) {
            *self.solvable.get_or_insert(0) += 1;
            *self.succeeded_solvable.get_or_insert(0) += success as usize;
        }
        match r {
            Ok(s) => {
                self.reached += s.reached_target as usize;
                self.returned += s.returned_home as usize;
                self.succeeded += s.success as usize;
                self.collisions += s.collisions;
                self.self_collisions += s.self_collisions;
                self.limit_violations += s.limit_violations;
                self.qp_failures += s.qp_failures;
                self.min_clearance_m = self.min_clearance_m.min(s.min_clearance_m);
                times.0.push(s.mpc_step_us.median);
                times.1.push(s.mpc_step_us.p99);
                times.2 = times.2.max(s.mpc_step_us.max);
                if let Some(t) = s.time_to_target_s {
                    self.time_to_target.times_s.push(t);
                }
                if let Some(t) = s.time_to_home_s {
                    self.time_to_home.times_s.push(t);
                }
                if let Some(reason) = s.failure {
                    self.failures.push(Failure {
                        seed,
                        reason,
                        solvable,
                    });
                }
            }
            Err(e) => self.failures.push(Failure {
                seed,
                reason: format!("error: {e}"),
                solvable,
            }),
        }
    }

    /// The human table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{} seeds {}..{}: {} runs\n  reached {:>4}   returned {:>4}   succeeded {:>4}\n  collisions {} (steps)   self-collisions {}   limit violations {}   QP fallbacks {}\n  min clearance {:.4} m   MPC step median {:.0} µs (p99 {:.0}, max {:.0})   wall {:.1} s\n",
            self.scenario,
            self.seeds[0],
            self.seeds[1],
            self.runs,
            self.reached,
            self.returned,
            self.succeeded,
            self.collisions,
            self.self_collisions,
            self.limit_violations,
            self.qp_failures,
            self.min_clearance_m,
            self.mpc_step_us.median,
            self.mpc_step_us.p99,
            self.mpc_step_us.max,
            self.wall_time_s
        );
        let (a, b) = (&self.time_to_target, &self.time_to_home);
        s += &format!(
            "  time to the target: mean {:.1} s, p90 {:.1} s ({} runs)   back home: mean {:.1} s, p90 {:.1} s ({} runs)\n",
            a.mean_s, a.p90_s, a.runs, b.mean_s, b.p90_s, b.runs
        );
        if let (Some(o), Some(n), Some(k)) = (&self.oracle, self.solvable, self.succeeded_solvable)
        {
            s += &format!(
                "  oracle ({:.0} mm margin, {} iterations): solvable {n:>4}   succeeded among them {k:>4}\n",
                o.margin_m * 1e3,
                o.iterations
            );
        }
        for f in &self.failures {
            let mark = if f.solvable == Some(false) {
                " (unsolvable)"
            } else {
                ""
            };
            s += &format!("  seed {:>5}: {}{mark}\n", f.seed, f.reason);
        }
        s
    }
}
