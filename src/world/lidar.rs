//! The LiDAR of Table 3.1 (Algorithm 3.1, LiDAR simulation), by ray casting: each ray leaves the
//! end-effector position and is cast with Parry against the obstacles and the ground only (the
//! arm is not part of [`SceneGeometry`], so the sensor never sees the robot's own links).
//!
//! Algorithm 3.1 marches points along each ray at `d_res` steps and reports the first one inside
//! an obstacle. Casting the ray against the true shapes and rounding the hit distance up to the
//! next multiple of `d_res` (at least one step) gives the reading the march would give, whenever
//! the march does not step over a sliver thinner than `d_res`: there the march misses and the
//! cast does not. Rays without a return within `r_Li` are marked (`hit = false`) and reported at
//! the maximum range. [`march`] is the algorithm as printed (boxes as six face inequalities, the
//! first inside point kept), the reference of the tests and the baseline of `benches/lidar.rs`.
//!
//! Cost: per scan, each part's bounding sphere is tested against each ray (a few flops); only
//! rays that pass are cast, with the best hit so far as the maximum time of impact.

use nalgebra::Vector3;
use parry3d_f64::math::Vector;
use parry3d_f64::query::Ray;

use super::geometry::{vec_to_glam, SceneGeometry};
use crate::params::LidarParams;
use crate::perception::Scan;
use crate::Result;

/// Relative tolerance of the quantisation (a hit at exactly k·d_res reads k·d_res).
const QUANT_EPS: f64 = 1e-9;

/// Number of marching steps of Algorithm 3.1 within the range: d_c = d_res, 2 d_res, …, K d_res ≤ r_Li.
pub fn march_steps(params: &LidarParams) -> usize {
    ((params.range / params.d_res) + QUANT_EPS).floor() as usize
}

/// The reading of a ray whose exact first hit is at `t` [m]: the first multiple of `d_res` at
/// or beyond it (at least `d_res`), or `None` when that lies beyond the range.
pub fn quantise(t: f64, params: &LidarParams) -> Option<f64> {
    if !t.is_finite() {
        return None;
    }
    let k = ((t / params.d_res) - QUANT_EPS).ceil().max(1.0) as usize;
    if k > march_steps(params) {
        None
    } else {
        Some(k as f64 * params.d_res)
    }
}

/// A LiDAR with its fixed ray directions and scratch buffers.
pub struct Lidar {
    params: LidarParams,
    directions: Vec<Vector3<f64>>,
    gdirs: Vec<Vector>,
    /// Per relevant part: index, centre − origin, |centre − origin|², radius².
    near: Vec<(usize, Vector, f64, f64)>,
    /// Exact first-hit distance per ray (∞ for none), from the last scan.
    pub raw: Vec<f64>,
}

impl Lidar {
    /// A LiDAR with the given parameters (validated).
    pub fn new(params: &LidarParams) -> Result<Lidar> {
        params.validate()?;
        let directions = params.directions();
        let gdirs = directions.iter().map(vec_to_glam).collect();
        let n = directions.len();
        Ok(Lidar {
            params: params.clone(),
            directions,
            gdirs,
            near: Vec::new(),
            raw: vec![f64::INFINITY; n],
        })
    }

    /// The settings the LiDAR was built with (Table 3.1 by default).
    pub fn params(&self) -> &LidarParams {
        &self.params
    }

    /// Unit ray directions (order of [`LidarParams::directions`]).
    pub fn directions(&self) -> &[Vector3<f64>] {
        &self.directions
    }

    /// Number of rays.
    pub fn len(&self) -> usize {
        self.directions.len()
    }

    /// Whether the LiDAR has no rays.
    pub fn is_empty(&self) -> bool {
        self.directions.is_empty()
    }

    /// Casts every ray from `origin`; exact first-hit distances (≤ range, ∞ for none) in `raw`.
    pub fn cast(&mut self, scene: &SceneGeometry, origin: &Vector3<f64>) {
        let range = self.params.range;
        let o = vec_to_glam(origin);
        self.near.clear();
        for (i, p) in scene.parts.iter().enumerate() {
            let v = p.center - o;
            let l2 = v.length_squared();
            if l2.sqrt() - p.radius < range {
                self.near.push((i, v, l2, p.radius * p.radius));
            }
        }
        let below = origin.z <= scene.ground_z;
        for (k, d) in self.gdirs.iter().enumerate() {
            // The best hit so far (≤ range) and whether there is one.
            let mut best = range;
            let mut hit = false;
            // The ground z = ground_z (solid below).
            if below {
                best = 0.0;
                hit = true;
            } else if d.z < 0.0 {
                let t = (scene.ground_z - o.z) / d.z;
                if t <= best {
                    best = t;
                    hit = true;
                }
            }
            if !below {
                for &(i, v, l2, r2) in &self.near {
                    let b = v.dot(*d);
                    let perp2 = l2 - b * b;
                    if perp2 > r2 {
                        continue;
                    }
                    let half = (r2 - perp2).sqrt();
                    if b + half < 0.0 {
                        continue; // sphere behind the sensor
                    }
                    let t_lo = (b - half).max(0.0);
                    if t_lo > best {
                        continue;
                    }
                    let p = &scene.parts[i];
                    let ray = Ray::new(o, *d);
                    if let Some(t) = p.shape.cast_ray(&p.world, &ray, best, true) {
                        if t <= best {
                            best = t;
                            hit = true;
                        }
                    }
                }
            }
            self.raw[k] = if hit { best } else { f64::INFINITY };
        }
    }

    /// One scan from `origin` at time `time`, written into `out` (buffers reused).
    pub fn scan_into(
        &mut self,
        scene: &SceneGeometry,
        origin: &Vector3<f64>,
        time: f64,
        out: &mut Scan,
    ) {
        self.cast(scene, origin);
        fill_scan(
            &self.params,
            &self.directions,
            origin,
            time,
            self.raw.iter().map(|&t| quantise(t, &self.params)),
            out,
        );
    }

    /// One scan from `origin` at time `time`.
    pub fn scan(&mut self, scene: &SceneGeometry, origin: &Vector3<f64>, time: f64) -> Scan {
        let mut s = Scan::default();
        self.scan_into(scene, origin, time, &mut s);
        s
    }
}

/// Writes readings (`Some(distance)` for a return) into a [`Scan`].
fn fill_scan(
    params: &LidarParams,
    directions: &[Vector3<f64>],
    origin: &Vector3<f64>,
    time: f64,
    readings: impl Iterator<Item = Option<f64>>,
    out: &mut Scan,
) {
    out.time = time;
    out.origin = *origin;
    out.range = params.range;
    if out.directions.len() != directions.len() {
        out.directions = directions.to_vec();
    }
    out.distances.clear();
    out.hit.clear();
    out.points.clear();
    for (r, d) in readings.zip(directions) {
        let (dist, hit) = match r {
            Some(x) => (x, true),
            None => (params.range, false),
        };
        out.distances.push(dist);
        out.hit.push(hit);
        out.points.push(origin + d * dist);
    }
}

/// Algorithm 3.1 as printed (the reference): for every ray, points p_c = p_EE + d_c·dir at
/// d_c = d_res, 2 d_res, …, ≤ r_Li; the first one inside an obstacle (boxes: all six face
/// inequalities A p ≤ b hold; other parts: Parry's point test) or below the ground is the reading.
/// (The printed pseudo-code keeps overwriting d_Li while marching on; the first inside point is
/// what it means and what a sensor returns.)
pub fn march(
    params: &LidarParams,
    directions: &[Vector3<f64>],
    scene: &SceneGeometry,
    origin: &Vector3<f64>,
    time: f64,
) -> Scan {
    // Six inequalities n·p ≤ b per box; other parts by point query.
    let faces: Vec<Option<[(Vector, f64); 6]>> = scene
        .parts
        .iter()
        .map(|p| {
            p.half_extents.map(|h| {
                let c = p.world.translation;
                let axes = [
                    p.world.rotation * Vector::X,
                    p.world.rotation * Vector::Y,
                    p.world.rotation * Vector::Z,
                ];
                let mut f = [(Vector::ZERO, 0.0); 6];
                for i in 0..3 {
                    f[2 * i] = (axes[i], axes[i].dot(c) + h[i]);
                    f[2 * i + 1] = (-axes[i], -axes[i].dot(c) + h[i]);
                }
                f
            })
        })
        .collect();
    let steps = march_steps(params);
    let o = vec_to_glam(origin);
    let readings: Vec<Option<f64>> = directions
        .iter()
        .map(|d| {
            let d = vec_to_glam(d);
            for k in 1..=steps {
                let dc = k as f64 * params.d_res;
                let pc = o + d * dc;
                if pc.z <= scene.ground_z {
                    return Some(dc);
                }
                for (p, f) in scene.parts.iter().zip(&faces) {
                    let inside = match f {
                        Some(f) => f.iter().all(|(n, b)| n.dot(pc) <= *b),
                        None => p.shape.contains_point(&p.world, pc),
                    };
                    if inside {
                        return Some(dc);
                    }
                }
            }
            None
        })
        .collect();
    let mut out = Scan::default();
    fill_scan(
        params,
        directions,
        origin,
        time,
        readings.into_iter(),
        &mut out,
    );
    out
}
