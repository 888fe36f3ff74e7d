//! `twin bench --scaling` (docs/reference.md): how the cost of the loop's kernels grows with
//! the size of their input. Each series times one kernel at a few sizes n, with the budgets and
//! scenes of `twin bench`, and fits cost ≈ a·n^b by least squares on the logarithms of the
//! medians ([`fit_exponent`]).

use std::hint::black_box;

use serde::Serialize;

use super::{fixtures, mpc_time_solved, scan_time, time_it, BenchOptions, MapBench, US};
use crate::control::SolverKind;
use crate::params::LidarParams;
use crate::{Error, Result};

/// One size of a series.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Point {
    /// The size: horizon, rays, obstacles or points.
    pub x: usize,
    /// Median time of one call at this size [µs].
    pub median_us: f64,
    /// `mpc step vs horizon` only: whether every step timed solved its QP; a step that fell
    /// back to braking (the QP infeasible, or the solver out of iterations) is timed all the
    /// same but left out of the fit. Absent from the JSON for the other series.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solved: Option<bool>,
}

/// One kernel timed at several sizes.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Series {
    /// What is timed against what, e.g. `mpc step vs horizon`.
    pub name: String,
    /// What `x` counts: `horizon`, `rays`, `obstacles` or `points`.
    pub x_name: String,
    /// The sizes in increasing order, each with its median.
    pub points: Vec<Point>,
    /// The fitted b of median ≈ a·x^b ([`fit_exponent`]) over the points not marked unsolved.
    pub exponent: f64,
}

/// What `twin bench --scaling --json` prints.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ScalingReport {
    /// Every series, in the order of docs/reference.md.
    pub scaling: Vec<Series>,
}

/// The least-squares slope b of ln y = ln a + b·ln x over `points` (x, y): the exponent of
/// y ≈ a·x^b. Points whose x or y is not positive and finite are left out; 0 when fewer than two
/// distinct x remain (no slope to fit).
pub fn fit_exponent(points: &[(f64, f64)]) -> f64 {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite() && *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if logs.len() < 2 {
        return 0.0;
    }
    let n = logs.len() as f64;
    let mx = logs.iter().map(|p| p.0).sum::<f64>() / n;
    let my = logs.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = logs.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let sxy: f64 = logs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 1e-12 {
        0.0
    } else {
        sxy / sxx
    }
}

/// A series from (size, median seconds) pairs.
fn series(name: &str, x_name: &str, timed: &[(usize, f64)]) -> Series {
    let points = timed
        .iter()
        .map(|&(x, t)| Point {
            x,
            median_us: t * US,
            solved: None,
        })
        .collect();
    series_of(name, x_name, points)
}

/// A series of `points`, fitted over those not marked unsolved.
fn series_of(name: &str, x_name: &str, points: Vec<Point>) -> Series {
    let xy: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.solved != Some(false))
        .map(|p| (p.x as f64, p.median_us))
        .collect();
    Series {
        name: name.into(),
        x_name: x_name.into(),
        points,
        exponent: fit_exponent(&xy),
    }
}

/// Horizons of `mpc step vs horizon` (at 20 the scene's QP is infeasible: the step falls back).
pub const HORIZONS: [usize; 4] = [5, 10, 15, 20];
/// Angular steps of the LiDAR grids of the `… vs rays` series [deg]: Table 3.1's 5° (2232
/// rays) and 2.5° (144 × 61 = 8784 rays).
pub const RAY_STEPS_DEG: [f64; 2] = [5.0, 2.5];
/// Random obstacle counts of the `… vs obstacles` series (14: `cluttered`'s own).
pub const OBSTACLES: [usize; 4] = [5, 14, 30, 60];
/// Returns per cloud of `polytope vs points`.
pub const POINTS: [usize; 5] = [250, 500, 1000, 2000, 4000];
/// Seed of the polytope's clouds.
const CLOUD_SEED: u64 = 7;

/// `mpc step vs horizon`: the `mpc step M=5 active-set` figure's scene and solver at each
/// horizon, each point marked with whether its steps solved.
fn mpc_series(o: &BenchOptions) -> Result<Series> {
    let mut points = Vec::new();
    for m in HORIZONS {
        let (t, solved) = mpc_time_solved(o, m, SolverKind::ActiveSet)?;
        points.push(Point {
            x: m,
            median_us: t * US,
            solved: Some(solved),
        });
    }
    Ok(series_of("mpc step vs horizon", "horizon", points))
}

/// `lidar scan vs …` and `map update vs …` on the LiDAR scenes `scenes` (their x given), as
/// the `lidar scan` and `map update` figures time them.
fn lidar_map_series(
    o: &BenchOptions,
    x_name: &str,
    scenes: &[(usize, fixtures::LidarScene)],
) -> Result<[Series; 2]> {
    let (mut scan, mut map) = (Vec::new(), Vec::new());
    for (x, s) in scenes {
        scan.push((*x, scan_time(o, s)?.0));
        map.push((*x, MapBench::new(s)?.warm_time(o)));
    }
    Ok([
        series(&format!("lidar scan vs {x_name}"), x_name, &scan),
        series(&format!("map update vs {x_name}"), x_name, &map),
    ])
}

/// The LiDAR scene (16 obstacles) at each grid of [`RAY_STEPS_DEG`], with its ray count.
fn ray_scenes() -> Result<Vec<(usize, fixtures::LidarScene)>> {
    RAY_STEPS_DEG
        .iter()
        .map(|&step| {
            let params = LidarParams {
                azimuth_step_deg: step,
                elevation_step_deg: step,
                ..LidarParams::default()
            };
            let rays = params.n_azimuth() * params.n_elevation();
            Ok((rays, fixtures::lidar_scene_with(16, params)?))
        })
        .collect()
}

/// The LiDAR scene (Table 3.1's LiDAR) with each count of [`OBSTACLES`].
fn obstacle_scenes() -> Result<Vec<(usize, fixtures::LidarScene)>> {
    OBSTACLES
        .iter()
        .map(|&n| Ok((n, fixtures::lidar_scene_with(n, LidarParams::default())?)))
        .collect()
}

/// `polytope vs points`: `Planner::polytope` (the `polytope` figure's call, default planner) on
/// clouds of [`POINTS`] returns around the sphere scene's end effector
/// ([`fixtures::sphere_cloud`]).
fn polytope_series(o: &BenchOptions) -> Result<Series> {
    let mut s = fixtures::sphere_scene()?;
    let lidar = LidarParams::default();
    let mut timed = Vec::new();
    for n in POINTS {
        let cloud = fixtures::sphere_cloud(&s, &lidar, n, CLOUD_SEED)?;
        if let Err(e) = s.planner.polytope(&cloud, &s.p) {
            return Err(Error::invalid(
                "polytope",
                format!("no polytope from a cloud of {n} returns: {e:?}"),
            ));
        }
        let t = time_it(o.budget(true), || {
            black_box(s.planner.polytope(black_box(&cloud), &s.p).ok());
        });
        timed.push((n, t));
    }
    Ok(series("polytope vs points", "points", &timed))
}

/// Every series, in the order of docs/reference.md.
pub fn run_scaling(o: &BenchOptions) -> Result<ScalingReport> {
    let mut scaling = vec![mpc_series(o)?];
    let [scan_rays, map_rays] = lidar_map_series(o, "rays", &ray_scenes()?)?;
    let [scan_obst, map_obst] = lidar_map_series(o, "obstacles", &obstacle_scenes()?)?;
    scaling.extend([scan_rays, scan_obst, map_rays, map_obst]);
    scaling.push(polytope_series(o)?);
    Ok(ScalingReport { scaling })
}

impl ScalingReport {
    /// Markdown: per series a heading line with the exponent, then a table of size and median.
    pub fn table(&self) -> String {
        let mut s = String::new();
        for (i, series) in self.scaling.iter().enumerate() {
            if i > 0 {
                s.push('\n');
            }
            s.push_str(&format!(
                "{}: median ≈ a·{}^b, b = {:.2}\n\n| {} | median |\n|---|---|\n",
                series.name, series.x_name, series.exponent, series.x_name
            ));
            for p in &series.points {
                let note = match p.solved {
                    Some(false) => " (fell back to braking: not fitted)",
                    _ => "",
                };
                s.push_str(&format!(
                    "| {} | {} us{note} |\n",
                    p.x,
                    super::num(p.median_us)
                ));
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_recovers_the_exponent_of_exact_power_data() {
        let pts: Vec<(f64, f64)> = [5.0, 10.0, 20.0, 40.0]
            .iter()
            .map(|&x: &f64| (x, 3.0 * x.powf(1.5)))
            .collect();
        assert!((fit_exponent(&pts) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn the_fit_of_constant_data_is_zero() {
        let pts = [(250.0, 7.0), (500.0, 7.0), (1000.0, 7.0)];
        assert!(fit_exponent(&pts).abs() < 1e-12);
    }

    #[test]
    fn the_fit_without_a_spread_of_sizes_is_zero() {
        assert_eq!(fit_exponent(&[]), 0.0);
        assert_eq!(fit_exponent(&[(5.0, 1.0)]), 0.0);
        assert_eq!(fit_exponent(&[(5.0, 1.0), (5.0, 2.0), (0.0, 3.0)]), 0.0);
    }
}
