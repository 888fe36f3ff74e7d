//! The LiDAR of Table 3.1 (Algorithm 3.1, LiDAR simulation), by ray casting: each ray leaves
//! the sensor and is cast with Parry against the obstacles, the ground and, for a LiDAR mounted
//! on the arm ([`MountedLidar`]) with `lidar.self_occlusion`, the arm's own bodies at the
//! measured configuration ([`ArmScene`]). The body the LiDAR rides on is left out: the sensor
//! sits on its surface looking out (with that body in view, every ray pointing into it would
//! read d_res), and a ray of the grid pointing into it passes through it. A ray that hits the
//! arm is a return like any other: the scan does not say what a return hit, as a real sensor
//! does not; telling the arm's returns apart is perception's job.
//!
//! Algorithm 3.1 marches points along each ray at `d_res` steps and reports the first one inside
//! an obstacle. Casting the ray against the true shapes and rounding the hit distance up to the
//! next multiple of `d_res` (at least one step) gives the reading the march would give, whenever
//! the march does not step over a sliver thinner than `d_res`: there the march misses and the
//! cast does not. Rays without a return within `r_Li` are marked (`hit = false`) and reported at
//! the maximum range. [`march`] is the algorithm as printed (boxes as six face inequalities, the
//! first inside point kept), the reference of the tests and the baseline of `benches/lidar.rs`;
//! [`march_with_arm`] marches against the arm's shapes too (the printed algorithm has only the
//! obstacles), the reference of the self-occluded cast. Neither adds noise or loses readings.
//!
//! Imperfections (`lidar.noise`, `lidar.dropout`; off by default) are drawn from a ChaCha8 RNG
//! seeded with the run's seed ([`Lidar::seed`]), so a run repeats: Gaussian range noise on every
//! return before quantisation, readings clamped to [d_res, r_Li]; and lost readings, flagged
//! invalid in [`Scan::valid`]. The latency is the loop's (`sim::runner`).
//!
//! Cost: per scan, each part's bounding sphere is tested against each ray (a few flops); only
//! rays that pass are cast, with the best hit so far as the maximum time of impact.

use nalgebra::{Point3, Rotation3, Vector3};
use parry3d_f64::math::{Matrix, Pose, Vector};
use parry3d_f64::query::Ray;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::geometry::{vec_from_glam, vec_to_glam, ArmGeometry, SceneGeometry};
use crate::params::{LidarParams, LinkRef, RayFrame};
use crate::perception::Scan;
use crate::robot::{Chain, Iso, N_JOINTS};
use crate::{Error, Result};

/// Relative tolerance of the quantisation (a hit at exactly k·d_res reads k·d_res).
const QUANT_EPS: f64 = 1e-9;

/// The ChaCha8 stream of the first LiDAR's noise and dropout; LiDAR i draws from stream
/// `NOISE_STREAM + i` of the run's seed (the random obstacles use stream 0).
pub const NOISE_STREAM: u64 = 1;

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

/// What one ray reads.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Reading {
    /// A return at this quantised distance.
    Return(f64),
    /// Nothing within range.
    Free,
    /// The reading was lost (`lidar.dropout`).
    Lost,
}

/// A standard normal draw (Box–Muller, the cosine branch).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The first time of impact within `max` of the ray `p + t d` (local frame, `d` a unit vector)
/// with the solid cylinder of radius `r` along the local y axis, |y| ≤ `h` (Parry's
/// `Cylinder`): 0 from inside. Closed form: Parry casts rays at cylinders by GJK on their
/// support map, which took 95 % of a self-occluded scan (the arm is cylinders seen from close by).
fn ray_cylinder(p: Vector, d: Vector, h: f64, r: f64, max: f64) -> Option<f64> {
    // Where the ray is within the slab |y| ≤ h …
    let (mut t0, mut t1) = if d.y != 0.0 {
        let (a, b) = ((-h - p.y) / d.y, (h - p.y) / d.y);
        (a.min(b), a.max(b))
    } else if p.y.abs() <= h {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        return None;
    };
    // … and within the infinite cylinder x² + z² ≤ r² (roots in the stable form).
    let a = d.x * d.x + d.z * d.z;
    let b = p.x * d.x + p.z * d.z;
    let c = p.x * p.x + p.z * p.z - r * r;
    if a > 0.0 {
        let disc = b * b - a * c;
        if disc < 0.0 {
            return None;
        }
        let q = -(b + b.signum() * disc.sqrt());
        let (r1, r2) = if q != 0.0 { (q / a, c / q) } else { (0.0, 0.0) };
        t0 = t0.max(r1.min(r2));
        t1 = t1.min(r1.max(r2));
    } else if c > 0.0 {
        return None;
    }
    if t0 > t1 || t1 < 0.0 {
        return None;
    }
    let t = t0.max(0.0);
    (t <= max).then_some(t)
}

/// The arm's collision shapes at their world poses, as a LiDAR on the arm sees them: every
/// body's URDF primitives except those of the body the LiDAR rides on.
#[derive(Clone)]
pub struct ArmScene {
    geometry: ArmGeometry,
    /// Per shape: half height and radius when it is a cylinder (cast in closed form).
    cylinders: Vec<Option<(f64, f64)>>,
    poses: Vec<Pose>,
    /// Per shape: the rotation from world to shape axes (the transpose of its pose's).
    to_local: Vec<Matrix>,
}

impl ArmScene {
    /// The shapes of every body of `chain` but `carrier` (none left out for `None`), posed at
    /// the chain's zero configuration until [`ArmScene::update`].
    pub fn new(chain: &Chain, carrier: Option<usize>) -> Result<ArmScene> {
        let mut geometry = ArmGeometry::new(chain)?;
        geometry.shapes.retain(|s| Some(s.body) != carrier);
        let cylinders = geometry
            .shapes
            .iter()
            .map(|s| s.shape.as_cylinder().map(|c| (c.half_height, c.radius)))
            .collect();
        let mut arm = ArmScene {
            geometry,
            cylinders,
            poses: Vec::new(),
            to_local: Vec::new(),
        };
        arm.update(&chain.fk(&crate::robot::JointVector::zeros()).bodies);
        Ok(arm)
    }

    /// Moves the shapes to the body poses `bodies` (world poses of bodies 0..=6).
    pub fn update(&mut self, bodies: &[Iso; N_JOINTS + 1]) {
        self.geometry.world_poses(bodies, &mut self.poses);
        self.to_local.clear();
        self.to_local.extend(
            self.poses
                .iter()
                .map(|p| Matrix::from_quat(p.rotation).transpose()),
        );
    }

    /// Number of shapes.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether there are no shapes.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Whether the world point `x` lies inside one of the shapes.
    pub fn contains(&self, x: &Vector3<f64>) -> bool {
        let v = vec_to_glam(x);
        self.geometry
            .shapes
            .iter()
            .zip(&self.poses)
            .any(|(s, p)| s.shape.contains_point(p, v))
    }

    /// The exact first hit of the ray from `origin` along the unit `dir` within `max` [m].
    pub fn cast(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, max: f64) -> Option<f64> {
        let (o, d) = (vec_to_glam(origin), vec_to_glam(dir));
        (0..self.len())
            .filter_map(|j| self.cast_shape(j, o, self.local_origin(j, o), d, max))
            .min_by(f64::total_cmp)
    }

    /// The world point `o` in the axes of shape `j` (about its centre).
    #[inline]
    fn local_origin(&self, j: usize, o: Vector) -> Vector {
        self.to_local[j] * (o - self.poses[j].translation)
    }

    /// The first hit within `max` of the ray from `o` (`o_local` in the shape's axes, see
    /// [`ArmScene::local_origin`]) along the unit `d` with shape `j` (0 from inside it).
    #[inline]
    fn cast_shape(&self, j: usize, o: Vector, o_local: Vector, d: Vector, max: f64) -> Option<f64> {
        match self.cylinders[j] {
            Some((h, r)) => ray_cylinder(o_local, self.to_local[j] * d, h, r, max),
            None => {
                self.geometry.shapes[j]
                    .shape
                    .cast_ray(&self.poses[j], &Ray::new(o, d), max, true)
            }
        }
    }
}

/// A LiDAR with its ray directions, its RNG and scratch buffers. On its own it is a free
/// sensor scanning from any origin ([`Lidar::scan`]); [`MountedLidar`] puts it on the arm.
pub struct Lidar {
    params: LidarParams,
    /// Directions in the grid's frame turned by `rpy` ([`LidarParams::directions`]).
    local: Vec<Vector3<f64>>,
    /// Current world directions (`local` turned by the link for `frame = link`).
    directions: Vec<Vector3<f64>>,
    gdirs: Vec<Vector>,
    /// Whether `directions` change between scans (`frame = link`).
    turning: bool,
    /// Per relevant part: index, centre − origin, |centre − origin|², radius².
    near: Vec<(usize, Vector, f64, f64)>,
    /// The same for the arm's shapes.
    arm_near: Vec<(usize, Vector, f64, f64)>,
    /// Per arm shape: the origin in the shape's axes.
    arm_local: Vec<Vector>,
    rng: ChaCha8Rng,
    /// Exact first-hit distance per ray (∞ for none), from the last scan, noise-free.
    pub raw: Vec<f64>,
}

impl Lidar {
    /// A LiDAR with the given parameters (validated); its directions are the grid turned by
    /// `rpy` (in the world frame: a free sensor has no link to turn with). Noise and dropout
    /// draw from seed 0 until [`Lidar::seed`].
    pub fn new(params: &LidarParams) -> Result<Lidar> {
        params.validate()?;
        let mut local = params.directions();
        if params.rpy != [0.0; 3] {
            let r = Rotation3::from_euler_angles(params.rpy[0], params.rpy[1], params.rpy[2]);
            local.iter_mut().for_each(|d| *d = r * *d);
        }
        let gdirs = local.iter().map(vec_to_glam).collect();
        let n = local.len();
        let mut lidar = Lidar {
            params: params.clone(),
            directions: local.clone(),
            local,
            gdirs,
            turning: false,
            near: Vec::new(),
            arm_near: Vec::new(),
            arm_local: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(0),
            raw: vec![f64::INFINITY; n],
        };
        lidar.seed(0, 0);
        Ok(lidar)
    }

    /// Seeds the noise and dropout of LiDAR number `index` of a run with seed `seed` (stream
    /// [`NOISE_STREAM`] + `index` of a ChaCha8 RNG): the same seed and index give the same
    /// imperfections.
    pub fn seed(&mut self, seed: u64, index: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.rng.set_stream(NOISE_STREAM + index);
    }

    /// The settings the LiDAR was built with (Table 3.1 by default).
    pub fn params(&self) -> &LidarParams {
        &self.params
    }

    /// Unit ray directions in the world frame (order of [`LidarParams::directions`]), as of
    /// the last scan for a LiDAR whose rays turn with its link.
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

    /// Turns the rays to `rotation` · (the grid turned by `rpy`): the link's orientation for a
    /// LiDAR whose rays turn with its link.
    pub fn turn(&mut self, rotation: &Rotation3<f64>) {
        self.turning = true;
        for ((d, g), l) in self
            .directions
            .iter_mut()
            .zip(&mut self.gdirs)
            .zip(&self.local)
        {
            *d = rotation * l;
            *g = vec_to_glam(d);
        }
    }

    /// Casts every ray from `origin` against the obstacles and the ground; exact first-hit
    /// distances (≤ range, ∞ for none) in `raw`.
    pub fn cast(&mut self, scene: &SceneGeometry, origin: &Vector3<f64>) {
        self.cast_with(scene, None, origin);
    }

    /// [`Lidar::cast`] against the arm's shapes too.
    pub fn cast_with(
        &mut self,
        scene: &SceneGeometry,
        arm: Option<&ArmScene>,
        origin: &Vector3<f64>,
    ) {
        let range = self.params.range;
        let o = vec_to_glam(origin);
        let cull =
            |center: Vector, radius: f64, i: usize, out: &mut Vec<(usize, Vector, f64, f64)>| {
                let v = center - o;
                let l2 = v.length_squared();
                if l2.sqrt() - radius < range {
                    out.push((i, v, l2, radius * radius));
                }
            };
        self.near.clear();
        for (i, p) in scene.parts.iter().enumerate() {
            cull(p.center, p.radius, i, &mut self.near);
        }
        self.arm_near.clear();
        if let Some(arm) = arm {
            for (j, (s, p)) in arm.geometry.shapes.iter().zip(&arm.poses).enumerate() {
                let v = p.translation - o;
                let l2 = v.length_squared();
                if l2.sqrt() - s.radius < range {
                    self.arm_near.push((j, v, l2, s.radius * s.radius));
                }
            }
            self.arm_local.clear();
            self.arm_local
                .extend((0..arm.len()).map(|j| arm.local_origin(j, o)));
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
                // The same for the arm's shapes (written out, as a shared helper cost 7 % of an
                // obstacle-only scan).
                if let Some(arm) = arm {
                    for &(j, v, l2, r2) in &self.arm_near {
                        let b = v.dot(*d);
                        let perp2 = l2 - b * b;
                        if perp2 > r2 {
                            continue;
                        }
                        let half = (r2 - perp2).sqrt();
                        if b + half < 0.0 || (b - half).max(0.0) > best {
                            continue;
                        }
                        if let Some(t) = arm.cast_shape(j, o, self.arm_local[j], *d, best) {
                            if t <= best {
                                best = t;
                                hit = true;
                            }
                        }
                    }
                }
            }
            self.raw[k] = if hit { best } else { f64::INFINITY };
        }
    }

    /// One scan from `origin` at time `time` against the obstacles and the ground, written
    /// into `out` (buffers reused).
    pub fn scan_into(
        &mut self,
        scene: &SceneGeometry,
        origin: &Vector3<f64>,
        time: f64,
        out: &mut Scan,
    ) {
        self.scan_with_into(scene, None, origin, time, out);
    }

    /// [`Lidar::scan_into`] against the arm's shapes too.
    pub fn scan_with_into(
        &mut self,
        scene: &SceneGeometry,
        arm: Option<&ArmScene>,
        origin: &Vector3<f64>,
        time: f64,
        out: &mut Scan,
    ) {
        self.cast_with(scene, arm, origin);
        let p = &self.params;
        let (noise, dropout) = (p.noise, p.dropout);
        let (dirs, turning) = (&self.directions, self.turning);
        if noise == 0.0 && dropout == 0.0 {
            // The perfect sensor (the default): nothing drawn.
            let readings = self
                .raw
                .iter()
                .map(|&t| quantise(t, p).map_or(Reading::Free, Reading::Return));
            fill_scan(p, dirs, turning, origin, time, readings, out);
            return;
        }
        let rng = &mut self.rng;
        let readings = self.raw.iter().map(|&t| {
            if dropout > 0.0 && rng.random::<f64>() < dropout {
                return Reading::Lost;
            }
            let t = if noise > 0.0 && t.is_finite() {
                (t + noise * gaussian(rng)).clamp(p.d_res, p.range)
            } else {
                t
            };
            quantise(t, p).map_or(Reading::Free, Reading::Return)
        });
        fill_scan(p, dirs, turning, origin, time, readings, out);
    }

    /// One scan from `origin` at time `time`.
    pub fn scan(&mut self, scene: &SceneGeometry, origin: &Vector3<f64>, time: f64) -> Scan {
        let mut s = Scan::default();
        self.scan_into(scene, origin, time, &mut s);
        s
    }
}

/// Where a LiDAR sits on the arm: the body it rides on, the frame of the named link in that
/// body's frame, and the sensor's offset in the link frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Mount {
    /// The body the LiDAR rides on (0 the base, k the body joint k moves).
    pub body: usize,
    /// Pose of the named link's frame in the body frame (the tool transform for the end
    /// effector, identity for a body's own link).
    pub link: Iso,
    /// Position of the sensor in the link frame [m] (`lidar.xyz`).
    pub offset: Vector3<f64>,
    /// Whether the rays turn with the link.
    pub frame: RayFrame,
}

impl Mount {
    /// Resolves `params.link` against `chain`; an error names `KEY.link` (`lidar.link`).
    pub fn resolve(params: &LidarParams, chain: &Chain, key: &str) -> Result<Mount> {
        let bad = |why: String| Error::invalid(format!("{key}.link"), why);
        let (body, link) = match &params.link {
            LinkRef::Index(i) if *i <= N_JOINTS => (*i, Iso::identity()),
            LinkRef::Index(i) => {
                return Err(bad(format!(
                    "body {i} does not exist: give 0..={N_JOINTS} or a URDF link name"
                )))
            }
            LinkRef::Name(n) if *n == chain.ee_link => (N_JOINTS, chain.tool),
            LinkRef::Name(n) => match chain.bodies.iter().position(|b| b.name == *n) {
                Some(b) => (b, Iso::identity()),
                None => {
                    let mut names: Vec<&str> =
                        chain.bodies.iter().map(|b| b.name.as_str()).collect();
                    names.push(&chain.ee_link);
                    return Err(bad(match chain.bodies.iter().position(|b| b.merged.contains(n)) {
                        Some(b) => format!(
                            "link '{n}' is fixed to '{}' and its frame is not kept: give '{}' with an xyz offset",
                            chain.bodies[b].name, chain.bodies[b].name
                        ),
                        None => format!(
                            "no link '{n}' in the arm (links: {})",
                            names.join(", ")
                        ),
                    }));
                }
            },
        };
        Ok(Mount {
            body,
            link,
            offset: Vector3::from(params.xyz),
            frame: params.frame,
        })
    }

    /// The world pose of the mount's link frame, given the world poses of the bodies.
    pub fn link_pose(&self, bodies: &[Iso; N_JOINTS + 1]) -> Iso {
        bodies[self.body] * self.link
    }

    /// The sensor's world position and the link's world pose.
    pub fn origin(&self, bodies: &[Iso; N_JOINTS + 1]) -> (Vector3<f64>, Iso) {
        let link = self.link_pose(bodies);
        let origin = if self.offset == Vector3::zeros() {
            link.translation.vector
        } else {
            (link * Point3::from(self.offset)).coords
        };
        (origin, link)
    }
}

/// A LiDAR on the arm: where it sits ([`Mount`]) and, with `self_occlusion`, the arm's other
/// bodies it can see ([`ArmScene`]). Each scan is taken from the body poses of the measured
/// configuration.
pub struct MountedLidar {
    lidar: Lidar,
    mount: Mount,
    arm: Option<ArmScene>,
}

impl MountedLidar {
    /// A LiDAR mounted on `chain` as `params` say; errors name `KEY.…` (`lidar`, `rig.0`).
    pub fn new(params: &LidarParams, chain: &Chain, key: &str) -> Result<MountedLidar> {
        params.validate_as(key)?;
        let mount = Mount::resolve(params, chain, key)?;
        let arm = if params.self_occlusion {
            Some(ArmScene::new(chain, Some(mount.body))?)
        } else {
            None
        };
        Ok(MountedLidar {
            lidar: Lidar::new(params)?,
            mount,
            arm,
        })
    }

    /// Seeds the noise and dropout ([`Lidar::seed`]).
    pub fn seed(&mut self, seed: u64, index: u64) {
        self.lidar.seed(seed, index);
    }

    /// The sensor itself.
    pub fn lidar(&self) -> &Lidar {
        &self.lidar
    }

    /// The settings it was built with.
    pub fn params(&self) -> &LidarParams {
        self.lidar.params()
    }

    /// Where it sits.
    pub fn mount(&self) -> &Mount {
        &self.mount
    }

    /// The arm's shapes it sees (with `self_occlusion`), as of the last scan.
    pub fn arm(&self) -> Option<&ArmScene> {
        self.arm.as_ref()
    }

    /// One scan at time `time` with the arm's bodies at the world poses `bodies`, written
    /// into `out`: from the mount's position, the rays turned with the link for `frame = link`.
    pub fn scan_into(
        &mut self,
        scene: &SceneGeometry,
        bodies: &[Iso; N_JOINTS + 1],
        time: f64,
        out: &mut Scan,
    ) {
        let (origin, link) = self.mount.origin(bodies);
        if self.mount.frame == RayFrame::Link {
            self.lidar.turn(&link.rotation);
        }
        if let Some(arm) = &mut self.arm {
            arm.update(bodies);
        }
        self.lidar
            .scan_with_into(scene, self.arm.as_ref(), &origin, time, out);
    }

    /// One scan at time `time` with the arm's bodies at `bodies`.
    pub fn scan(&mut self, scene: &SceneGeometry, bodies: &[Iso; N_JOINTS + 1], time: f64) -> Scan {
        let mut s = Scan::default();
        self.scan_into(scene, bodies, time, &mut s);
        s
    }
}

/// Writes readings into a [`Scan`]; the directions are copied when their number changed or
/// when they turn with a link.
fn fill_scan(
    params: &LidarParams,
    directions: &[Vector3<f64>],
    turning: bool,
    origin: &Vector3<f64>,
    time: f64,
    readings: impl Iterator<Item = Reading>,
    out: &mut Scan,
) {
    out.time = time;
    out.origin = *origin;
    out.range = params.range;
    if turning || out.directions.len() != directions.len() {
        out.directions.clear();
        out.directions.extend_from_slice(directions);
    }
    out.distances.clear();
    out.hit.clear();
    out.points.clear();
    out.on_arm.clear();
    // Valid unless lost: set in one pass, cleared for the (rare) lost readings.
    out.valid.clear();
    out.valid.resize(directions.len(), true);
    for (k, (r, d)) in readings.zip(directions).enumerate() {
        let (dist, hit) = match r {
            Reading::Return(x) => (x, true),
            Reading::Free => (params.range, false),
            Reading::Lost => {
                out.valid[k] = false;
                (0.0, false)
            }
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
    march_with_arm(params, directions, scene, None, origin, time)
}

/// [`march`] with the arm's shapes as solids too (Parry's point test), the reference of the
/// self-occluded cast ([`Lidar::cast_with`]); the printed algorithm knows only the obstacles.
pub fn march_with_arm(
    params: &LidarParams,
    directions: &[Vector3<f64>],
    scene: &SceneGeometry,
    arm: Option<&ArmScene>,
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
    let readings: Vec<Reading> = directions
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
                if arm.is_some_and(|a| a.contains(&vec_from_glam(pc))) {
                    return Some(dc);
                }
            }
            None
        })
        .map(|r| r.map_or(Reading::Free, Reading::Return))
        .collect();
    let mut out = Scan::default();
    fill_scan(
        params,
        directions,
        false,
        origin,
        time,
        readings.into_iter(),
        &mut out,
    );
    out
}
