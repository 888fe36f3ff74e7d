//! The performance figures of `twin bench` (docs/reference.md): for each kernel the median time of
//! one call on one thread, its unit, the goal, and a baseline measured in the same run.
//!
//! The scenes are the [`fixtures`] the criterion suite (`benches/*.rs`) uses too, so `cargo
//! bench` and `twin bench` time the same kernels on the same data. Timing is by
//! [`std::time::Instant`]: fast kernels are timed in batches long enough for the clock (the
//! median of the per-call batch means), slow ones call by call.

use std::hint::black_box;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::control::SolverKind;
use crate::perception::Scan;
use crate::planner::printed::polytope_as_printed;
use crate::sim::{run, RunConfig, RunSummary};
use crate::world::lidar::march;
use crate::world::MountedLidar;
use crate::world::Scenario;
use crate::{Error, Result};

pub mod fixtures;
pub mod qp_files;
pub mod scaling;

/// A baseline: the same job done another way (the thesis' method, another solver).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Baseline {
    /// What the baseline is, e.g. `mpc step M=5 clarabel` or `lidar scan march (Algorithm 3.1)`.
    pub name: String,
    /// Its median time of one call, in `unit`.
    pub median: f64,
    /// The unit of `median`: `us`, `ms` or `x` (a real-time factor).
    pub unit: String,
}

/// One figure of `twin bench --json`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Figure {
    /// The kernel measured, e.g. `fk`, `lidar scan`, `mpc step M=5 active-set`.
    pub name: String,
    /// Median time of one call on one thread (or, for `x`, the real-time factor), in `unit`.
    pub median: f64,
    /// The unit of `median` and `goal`: `us`, `ms` or `x` (a real-time factor).
    pub unit: String,
    /// The goal in `unit` (a time: at most; a real-time factor: at least); `None` when there is
    /// none.
    pub goal: Option<f64>,
    /// The same job done another way, measured in the same run; `None` (JSON null) when there is
    /// none.
    pub baseline: Option<Baseline>,
}

/// What `twin bench --json` prints.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BenchReport {
    /// Every figure, in the order of docs/reference.md (`twin bench`).
    pub figures: Vec<Figure>,
}

/// How long to measure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BenchOptions {
    /// Few repetitions and a 1 s `cluttered` run: every figure appears, medians are rough (for
    /// tests of the output, never for numbers to report).
    pub quick: bool,
}

/// Budget of one figure: at least `min_samples` timings, more while within `time`.
#[derive(Clone, Copy, Debug)]
struct Budget {
    min_samples: usize,
    max_samples: usize,
    time: Duration,
}

impl BenchOptions {
    fn budget(&self, fast: bool) -> Budget {
        match (self.quick, fast) {
            (true, _) => Budget {
                min_samples: 3,
                max_samples: 5,
                time: Duration::from_millis(20),
            },
            (false, true) => Budget {
                min_samples: 50,
                max_samples: 2000,
                time: Duration::from_millis(1500),
            },
            (false, false) => Budget {
                min_samples: 5,
                max_samples: 30,
                time: Duration::from_secs(4),
            },
        }
    }
}

/// The median of `v` (sorted in place); 0 for an empty slice.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Median seconds of one call of `f`. Calls are grouped into batches of at least 20 µs (one call
/// per batch for slower kernels); after one warm-up call, batches are timed until the budget's
/// time is spent (and at least its minimum count).
fn time_it(b: Budget, mut f: impl FnMut()) -> f64 {
    let t0 = Instant::now();
    f(); // warm-up (caches, first allocation)
    let once = t0.elapsed().as_secs_f64();
    let batch = if once >= 20e-6 {
        1
    } else {
        (20e-6 / once.max(1e-9)).ceil().min(10_000.0) as usize
    };
    let start = Instant::now();
    let mut samples = Vec::with_capacity(b.max_samples);
    while samples.len() < b.min_samples
        || (samples.len() < b.max_samples && start.elapsed() < b.time)
    {
        let t = Instant::now();
        for _ in 0..batch {
            f();
        }
        samples.push(t.elapsed().as_secs_f64() / batch as f64);
    }
    median(&mut samples)
}

fn figure(name: &str, median: f64, unit: &str, goal: Option<f64>) -> Figure {
    Figure {
        name: name.into(),
        median,
        unit: unit.into(),
        goal,
        baseline: None,
    }
}

fn with_baseline(mut f: Figure, name: &str, median: f64) -> Figure {
    f.baseline = Some(Baseline {
        name: name.into(),
        median,
        unit: f.unit.clone(),
    });
    f
}

const US: f64 = 1e6;
const MS: f64 = 1e3;

/// `fk`: FK of all frames plus the 6×6 Jacobian.
fn fk_figure(o: &BenchOptions) -> Figure {
    let s = fixtures::fk_scene();
    let mut fk = crate::robot::Fk::default();
    let t = time_it(o.budget(true), || {
        s.chain.fk_into(black_box(&s.q), &mut fk);
        black_box(fk.jacobian());
    });
    figure("fk", t * US, "us", Some(1.0))
}

/// Median seconds of one scan of the LiDAR scene `s` (Parry ray casts) and the number of rays.
fn scan_time(o: &BenchOptions, s: &fixtures::LidarScene) -> Result<(f64, usize)> {
    let mut lidar = crate::world::Lidar::new(&s.params)?;
    let mut scan = Scan::default();
    let t = time_it(o.budget(true), || {
        lidar.scan_into(black_box(&s.world.geometry), &s.origin, 0.0, &mut scan)
    });
    Ok((t, lidar.len()))
}

/// `lidar scan`: Parry ray casts, beside Algorithm 3.1's march on the same scene.
fn lidar_figure(o: &BenchOptions) -> Result<Figure> {
    let s = fixtures::lidar_scene()?;
    let (t, _) = scan_time(o, &s)?;
    let dirs = s.params.directions();
    let tb = time_it(o.budget(false), || {
        black_box(march(&s.params, &dirs, &s.world.geometry, &s.origin, 0.0));
    });
    Ok(with_baseline(
        figure("lidar scan", t * US, "us", Some(300.0)),
        "lidar scan march (Algorithm 3.1)",
        tb * US,
    ))
}

/// `lidar scan self-occluded`: the wrist LiDAR on the arm at the `cluttered` q(0), its rays
/// stopped by the arm's bodies, beside the same scan without the arm (`self_occlusion` off).
fn lidar_arm_figure(o: &BenchOptions) -> Result<Figure> {
    let s = fixtures::arm_lidar_scene()?;
    let mut with = MountedLidar::new(&s.params, &s.chain, "lidar")?;
    let blind = crate::params::LidarParams {
        self_occlusion: false,
        ..s.params.clone()
    };
    let mut without = MountedLidar::new(&blind, &s.chain, "lidar")?;
    let mut scan = Scan::default();
    let t = time_it(o.budget(true), || {
        with.scan_into(black_box(&s.world.geometry), &s.bodies, 0.0, &mut scan)
    });
    let tb = time_it(o.budget(true), || {
        without.scan_into(black_box(&s.world.geometry), &s.bodies, 0.0, &mut scan)
    });
    Ok(with_baseline(
        figure("lidar scan self-occluded", t * US, "us", Some(300.0)),
        "lidar scan without the arm",
        tb * US,
    ))
}

/// Scans of [`MapBench`]'s loop: the sensor goes round a closed loop in this many scans.
const MAP_LOOP_SCANS: usize = 64;

/// How far the sensor moves between two scans of [`MapBench`]'s loop [m]: 1.5 mm, the
/// reconfiguration's 0.15 m/s over a 10 ms control period. A ray is carved again once the
/// sensor has moved half a cell (7.5 mm), so every sixth scan carves every ray again, as in a
/// run: those scans set the mean, the others the median.
const MAP_LOOP_STEP: f64 = 0.0015;

/// The world model of `map update` on a LiDAR scene: scans from a sensor going round a
/// horizontal circle (`MAP_LOOP_SCANS` scans `MAP_LOOP_STEP` apart), the arm at q = 0, the map
/// enabled over W.
struct MapBench {
    scans: Vec<Scan>,
    bodies: [crate::robot::Iso; crate::robot::N_JOINTS + 1],
    fresh: crate::perception::WorldModel,
    cloud: Vec<nalgebra::Vector3<f64>>,
    frontier: Vec<nalgebra::Vector3<f64>>,
}

impl MapBench {
    fn new(s: &fixtures::LidarScene) -> Result<MapBench> {
        let chain = crate::robot::Chain::mycobot280();
        let ws = crate::robot::Workspace::mycobot280();
        let params = crate::params::MapParams {
            enabled: true,
            ..Default::default()
        };
        let bodies = chain.fk(&crate::robot::JointVector::zeros()).bodies;
        let mut lidar = crate::world::Lidar::new(&s.params)?;
        let radius = MAP_LOOP_SCANS as f64 * MAP_LOOP_STEP / std::f64::consts::TAU;
        let scans: Vec<Scan> = (0..MAP_LOOP_SCANS)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / MAP_LOOP_SCANS as f64;
                let o = s.origin + nalgebra::Vector3::new(a.cos() - 1.0, a.sin(), 0.0) * radius;
                lidar.scan(&s.world.geometry, &o, 0.01 * i as f64)
            })
            .collect();
        let fresh =
            crate::perception::WorldModel::new(params, &[&s.params], &chain, &ws, &bodies, 0.05)?;
        Ok(MapBench {
            scans,
            bodies,
            fresh,
            cloud: Vec::new(),
            frontier: Vec::new(),
        })
    }

    /// Scan `k` (cyclically) into `wm`: self-filter, the arm's volume, the map's update, then
    /// the cloud and frontier near the arm.
    fn update(&mut self, wm: &mut crate::perception::WorldModel, k: usize) {
        let scan = &self.scans[k % self.scans.len()];
        wm.integrate(black_box(scan), 0, &self.bodies);
        self.cloud.clear();
        self.frontier.clear();
        wm.cloud(
            scan,
            &self.bodies,
            scan.time,
            &mut self.cloud,
            &mut self.frontier,
        );
        black_box((self.cloud.len(), self.frontier.len()));
    }

    /// A copy of the fresh map that has taken two rounds of the loop, and the next scan's
    /// number.
    fn warmed(&mut self) -> (crate::perception::WorldModel, usize) {
        let mut wm = self.fresh.clone();
        for k in 0..2 * MAP_LOOP_SCANS {
            self.update(&mut wm, k);
        }
        (wm, 2 * MAP_LOOP_SCANS)
    }

    /// Median seconds of one update into a map that has taken two rounds of the loop.
    fn warm_time(&mut self, o: &BenchOptions) -> f64 {
        let (mut wm, mut k) = self.warmed();
        time_it(o.budget(true), || {
            self.update(&mut wm, k);
            k += 1;
        })
    }

    /// Mean seconds of one update over a round of the loop (the median of rounds), into a map
    /// that has taken two rounds: the cost a run pays per scan on average.
    fn mean_time(&mut self, o: &BenchOptions) -> f64 {
        let (mut wm, mut k) = self.warmed();
        let round = time_it(o.budget(true), || {
            for _ in 0..MAP_LOOP_SCANS {
                self.update(&mut wm, k);
                k += 1;
            }
        });
        round / MAP_LOOP_SCANS as f64
    }

    /// Median seconds of the first scan into an empty map.
    fn empty_time(&mut self, o: &BenchOptions) -> f64 {
        let mut empty = self.fresh.clone();
        time_it(o.budget(false), || {
            empty.clone_from(&self.fresh);
            self.update(&mut empty, 0);
        })
    }
}

/// `map update`: one scan of the LiDAR scene into the world model (self-filter, the arm's own
/// volume, the map's update, the barrier near the arm), the sensor going round its loop at
/// 1.5 mm per scan over a map that has taken two rounds; beside it the same scan into an empty
/// map. `map update mean`: the mean over a round, the scans that carve every ray again
/// included (the median is a scan that carves few).
fn map_figures(o: &BenchOptions) -> Result<[Figure; 2]> {
    let mut m = MapBench::new(&fixtures::lidar_scene()?)?;
    let t = m.warm_time(o);
    let t_mean = m.mean_time(o);
    let t_empty = m.empty_time(o);
    Ok([
        with_baseline(
            figure("map update", t * MS, "ms", Some(0.2)),
            "map update, first scan into an empty map",
            t_empty * MS,
        ),
        figure("map update mean", t_mean * MS, "ms", None),
    ])
}

/// `polytope` and `planner call` on the sphere scene; the polytope's baseline is Algorithm 3.2
/// as printed (the hull recomputed after every vertex step).
fn planner_figures(o: &BenchOptions) -> Result<Vec<Figure>> {
    let mut s = fixtures::sphere_scene()?;
    let t_poly = time_it(o.budget(true), || {
        black_box(s.planner.polytope(&s.scan, &s.p).ok());
    });
    let pp = crate::params::PlannerParams::default();
    let ws = s.planner.workspace().clone();
    let mut printed_err = None;
    let t_printed = time_it(o.budget(false), || {
        if let Err(e) = polytope_as_printed(&s.scan, &s.p, &ws, pp.n_vertices, pp.d_step, s.range) {
            printed_err = Some(e);
        }
    });
    if let Some(e) = printed_err {
        return Err(e);
    }
    let t_plan = time_it(o.budget(true), || {
        black_box(s.planner.plan(&s.scan, &s.q, &s.target, 0.0));
        s.planner.map.polytopes.clear();
        s.planner.map.times.clear();
    });
    Ok(vec![
        with_baseline(
            figure("polytope", t_poly * MS, "ms", Some(0.2)),
            "polytope as printed (hull after every vertex step)",
            t_printed * MS,
        ),
        figure("planner call", t_plan * MS, "ms", Some(1.0)),
    ])
}

/// Median of one warm MPC step (build + solve) with `solver` at horizon `m`.
fn mpc_time(o: &BenchOptions, m: usize, solver: SolverKind) -> Result<f64> {
    Ok(mpc_time_solved(o, m, solver)?.0)
}

/// [`mpc_time`] and whether every step timed solved its QP (none fell back to braking).
fn mpc_time_solved(o: &BenchOptions, m: usize, solver: SolverKind) -> Result<(f64, bool)> {
    let s = fixtures::mpc_scene(m)?;
    let mut mpc = s.controller(solver)?;
    let inp = s.input();
    let mut err = None;
    let mut solved = true;
    let t = time_it(o.budget(true), || match mpc.step(black_box(&inp)) {
        Ok(out) => solved &= !out.diag.fallback,
        Err(e) => err = Some(e),
    });
    match err {
        Some(e) => Err(e),
        None => Ok((t, solved)),
    }
}

/// `mpc step M=5 active-set` (baseline clarabel), `mpc step M=5 clarabel`, `mpc step M=10
/// active-set`.
fn mpc_figures(o: &BenchOptions) -> Result<Vec<Figure>> {
    let as5 = mpc_time(o, 5, SolverKind::ActiveSet)? * US;
    let cl5 = mpc_time(o, 5, SolverKind::Clarabel)? * US;
    let as10 = mpc_time(o, 10, SolverKind::ActiveSet)? * US;
    Ok(vec![
        with_baseline(
            figure("mpc step M=5 active-set", as5, "us", Some(25.0)),
            "mpc step M=5 clarabel",
            cl5,
        ),
        figure("mpc step M=5 clarabel", cl5, "us", Some(1000.0)),
        figure("mpc step M=10 active-set", as10, "us", None),
    ])
}

/// `physics step`: one control period of the Rapier plant among the obstacles of `cluttered`.
fn physics_figure(o: &BenchOptions) -> Result<Figure> {
    let mut s = fixtures::physics_scene()?;
    let t = time_it(o.budget(true), || s.step());
    Ok(figure("physics step", t * US, "us", Some(50.0)))
}

/// `real-time factor cluttered`: the whole loop on `cluttered` (physics plant, defaults, no
/// rendering), simulated time over wall time, beside the same run with the world model instead
/// of the return memory (`map.enabled = true`); and `mpc step p99 cluttered`, the 99th
/// percentile of the MPC step's time over the default run (relaxed steps included: the closed
/// loop's tail).
fn loop_figures(o: &BenchOptions) -> Result<[Figure; 2]> {
    let scenario = Scenario::builtin("cluttered")
        .ok_or_else(|| Error::invalid("scenario", "the built-in 'cluttered' is missing"))?;
    let config = RunConfig {
        keep_rows: false,
        time_limit: o.quick.then_some(1.0),
        ..RunConfig::default()
    };
    let rtf_of = |config: &RunConfig| -> Result<(f64, RunSummary)> {
        let t0 = Instant::now();
        let r = run(&scenario, None, config, &mut |_| true)?;
        let wall = t0.elapsed().as_secs_f64();
        let rtf = if wall > 0.0 {
            r.summary.sim_time_s / wall
        } else {
            0.0
        };
        Ok((rtf, r.summary))
    };
    let (rtf, summary) = rtf_of(&config)?;
    let mut with_map = config.clone();
    with_map.map.enabled = true;
    let (rtf_map, _) = rtf_of(&with_map)?;
    Ok([
        with_baseline(
            figure("real-time factor cluttered", rtf, "x", Some(50.0)),
            "real-time factor cluttered, with the world model",
            rtf_map,
        ),
        figure(
            "mpc step p99 cluttered",
            summary.mpc_step_us.p99,
            "us",
            Some(100.0),
        ),
    ])
}

/// `frame 1280x720`: one off-screen frame of a `cluttered`-like scene rendered, read back and
/// PNG-encoded (`render::bench_frame`), when a graphics adapter exists; without one the figure
/// is left out (a note on stderr says so), since runs without `--frames` never need one.
fn frame_figure(o: &BenchOptions) -> Option<Figure> {
    match crate::render::bench_frame(if o.quick { 2 } else { 15 }) {
        Ok(ms) => Some(figure("frame 1280x720", ms, "ms", Some(40.0))),
        Err(e) => {
            eprintln!("bench: frame 1280x720 left out: {e}");
            None
        }
    }
}

/// Every figure, in the order of docs/reference.md.
pub fn run_all(o: &BenchOptions) -> Result<BenchReport> {
    let mut figures = vec![fk_figure(o), lidar_figure(o)?, lidar_arm_figure(o)?];
    figures.extend(map_figures(o)?);
    figures.extend(planner_figures(o)?);
    figures.extend(mpc_figures(o)?);
    figures.push(physics_figure(o)?);
    figures.extend(loop_figures(o)?);
    figures.extend(frame_figure(o));
    Ok(BenchReport { figures })
}

/// Numbers with three significant digits.
fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

impl BenchReport {
    /// A Markdown table: figure, median, goal, baseline and how many times faster.
    pub fn table(&self) -> String {
        let mut s = String::from(
            "| figure | median | goal | baseline | baseline median | speed-up |\n|---|---|---|---|---|---|\n",
        );
        for f in &self.figures {
            let goal = match f.goal {
                Some(g) if f.unit == "x" => format!("≥ {} {}", num(g), f.unit),
                Some(g) => format!("≤ {} {}", num(g), f.unit),
                None => "–".into(),
            };
            let (bn, bm, ratio) = match &f.baseline {
                Some(b) => (
                    b.name.clone(),
                    format!("{} {}", num(b.median), b.unit),
                    if f.median > 0.0 {
                        format!("{}×", num(b.median / f.median))
                    } else {
                        "–".into()
                    },
                ),
                None => ("–".into(), "–".into(), "–".into()),
            };
            s.push_str(&format!(
                "| {} | {} {} | {goal} | {bn} | {bm} | {ratio} |\n",
                f.name,
                num(f.median),
                f.unit
            ));
        }
        s
    }
}
