//! Collision truth, checked at every control step: exact Parry distances from each arm body's
//! collision primitives to each obstacle and to the ground (negative = penetration depth),
//! distances between non-adjacent bodies, the narrow phase's contacts, and the simulated joint
//! state against the limits (position, velocity, and acceleration by finite difference; more than
//! `limit_tolerance` over is a violation). A record per step and a run summary for `summary.json`.
//!
//! Only the evaluator reads this; nothing on the robot's side may.
//!
//! Cost control: a pair of shapes is computed exactly when its bounding-sphere lower bound is
//! below `exact_within` or below the smallest clearance found so far in the step, so every
//! distance under `exact_within` and the step's minimum are exact; farther pairs keep the lower
//! bound (always ≥ `exact_within`).

use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query::{contact, distance};
use parry3d_f64::shape::Shape;
use serde::{Deserialize, Serialize};

use super::geometry::{ArmGeometry, SceneGeometry};
use super::physics::{Contact, Owner};
use crate::params::MotionLimits;
use crate::robot::{Chain, Iso, JointVector, N_JOINTS};
use crate::Result;

/// Number of arm bodies (base + six links).
pub const N_BODIES: usize = N_JOINTS + 1;

/// Truth settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TruthParams {
    /// A joint limit counts as violated when exceeded by more than this fraction (1 %).
    pub limit_tolerance: f64,
    /// Pairs closer than this (bounding-sphere bound) get an exact distance [m].
    pub exact_within: f64,
    /// A narrow-phase contact counts when its deepest point is at a distance ≤ this [m].
    pub contact_distance: f64,
}

impl Default for TruthParams {
    fn default() -> Self {
        TruthParams {
            limit_tolerance: 0.01,
            exact_within: 0.1,
            contact_distance: 0.0,
        }
    }
}

impl TruthParams {
    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> Result<()> {
        for (what, v) in [
            ("limit_tolerance", self.limit_tolerance),
            ("exact_within", self.exact_within),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(crate::Error::invalid(
                    format!("truth.{what}"),
                    format!("{v} must be a finite number ≥ 0"),
                ));
            }
        }
        if !self.contact_distance.is_finite() {
            return Err(crate::Error::invalid(
                "truth.contact_distance",
                format!("{} must be a finite distance", self.contact_distance),
            ));
        }
        Ok(())
    }
}

/// Which limits a step violated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Violations {
    /// Some joint's position left [q_min, q_max] by more than `limit_tolerance` × |limit|.
    pub position: bool,
    /// Some joint's |q̇| exceeded (1 + `limit_tolerance`) × q̇_max.
    pub velocity: bool,
    /// Some joint's |q̈| (finite difference) exceeded (1 + `limit_tolerance`) × q̈_max.
    pub acceleration: bool,
}

impl Violations {
    /// Whether any of the three limits was violated.
    pub fn any(&self) -> bool {
        self.position || self.velocity || self.acceleration
    }
}

/// The truth of one step.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthStep {
    /// Step index (0 = the first recorded step).
    pub step: usize,
    /// Simulated time at the end of the step [s].
    pub time: f64,
    /// `obstacle[i][b]`: distance from body b to obstacle i [m] (negative = penetration; a lower
    /// bound ≥ `exact_within` when far).
    pub obstacle: Vec<[f64; N_BODIES]>,
    /// Distance of each body to the ground [m] (the base, which stands on it, is `+inf`).
    pub ground: [f64; N_BODIES],
    /// Smallest distance robot–(obstacles ∪ ground) [m]; negative: penetration depth.
    pub clearance: f64,
    /// The body index (0 base … 6 flange) and what it is closest to (obstacle index or ground).
    pub closest: (usize, Owner),
    /// Smallest distance between non-adjacent bodies [m].
    pub self_clearance: f64,
    /// The two body indices (a < b) of the smallest self distance.
    pub self_pair: (usize, usize),
    /// `self_bodies[a][b]` (a < b − 1): distance between bodies a and b [m] (a lower bound
    /// ≥ `exact_within` when far; `+inf` for adjacent or repeated pairs and for a ≥ b).
    pub self_bodies: [[f64; N_BODIES]; N_BODIES],
    /// Narrow-phase contacts of arm bodies with obstacles or the ground.
    pub contacts: usize,
    /// Narrow-phase contacts between two non-adjacent arm bodies.
    pub self_contacts: usize,
    /// An arm body touches or penetrates an obstacle or the ground: clearance ≤ 0 or a
    /// narrow-phase contact.
    pub collision: bool,
    /// Two non-adjacent bodies touch: self clearance ≤ 0 or a narrow-phase contact between them.
    pub self_collision: bool,
    /// Joint acceleration by finite difference of the velocity (zero at the first step) [rad/s²].
    pub qdd: JointVector,
    /// Which limits the joint state violated at this step.
    pub violations: Violations,
}

/// Distances of the arm to the scene and to itself at one instant (see [`TruthStep`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Distances {
    /// `obstacle[i][b]`: distance from body b to obstacle i [m], as in [`TruthStep::obstacle`].
    pub obstacle: Vec<[f64; N_BODIES]>,
    /// Distance of each body to the ground [m] (`+inf` for the base).
    pub ground: [f64; N_BODIES],
    /// Smallest distance robot–(obstacles ∪ ground) [m]; negative: penetration depth.
    pub clearance: f64,
    /// The body index and the thing attaining `clearance`.
    pub closest: (usize, Owner),
    /// Smallest distance between non-adjacent bodies [m].
    pub self_clearance: f64,
    /// The two body indices (a < b) attaining `self_clearance`.
    pub self_pair: (usize, usize),
    /// Per pair of non-adjacent bodies, as in [`TruthStep::self_bodies`].
    pub self_bodies: [[f64; N_BODIES]; N_BODIES],
}

/// Run summary: the `truth` object of `summary.json` (docs/reference.md).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TruthSummary {
    /// Control steps recorded.
    pub steps: usize,
    /// Steps in which a robot body truly touched or penetrated an obstacle or the ground.
    pub collisions: usize,
    /// Steps in which two non-adjacent bodies touched.
    pub self_collisions: usize,
    /// Smallest true distance from the arm to obstacles and ground over the run [m]; negative:
    /// penetration depth.
    pub min_clearance_m: f64,
    /// Smallest true distance between non-adjacent bodies over the run [m].
    pub min_self_clearance_m: f64,
    /// Time of the first collision [s] (`None` when there was none).
    pub first_contact_time_s: Option<f64>,
    /// Index of the step of the first collision (`None` when there was none).
    pub first_contact_step: Option<usize>,
    /// Narrow-phase contacts summed over the steps.
    pub contact_events: usize,
    /// Steps with any limit violated.
    pub limit_violations: usize,
    /// Steps with a position limit violated.
    pub position_violations: usize,
    /// Steps with a velocity limit violated.
    pub velocity_violations: usize,
    /// Steps with an acceleration limit violated.
    pub acceleration_violations: usize,
}

/// The collision truth of one run.
pub struct Truth {
    params: TruthParams,
    arm: ArmGeometry,
    lower: [f64; N_JOINTS],
    upper: [f64; N_JOINTS],
    qd_max: [f64; N_JOINTS],
    qdd_max: [f64; N_JOINTS],
    /// Pairs of arm shape indices on non-adjacent bodies.
    self_pairs: Vec<(usize, usize)>,
    poses: Vec<Pose>,
    prev: Option<(f64, JointVector)>,
    steps: Vec<TruthStep>,
    summary: TruthSummary,
}

/// Exact signed distance between two shapes: Parry's distance when apart, minus the
/// penetration depth when they overlap.
pub fn signed_distance(p1: &Pose, s1: &dyn Shape, p2: &Pose, s2: &dyn Shape) -> f64 {
    let d = distance(p1, s1, p2, s2)
        .map(|d| d.distance)
        .unwrap_or(f64::INFINITY);
    if d > 0.0 {
        return d;
    }
    match contact(p1, s1, p2, s2, 0.0) {
        Ok(Some(c)) => c.dist.min(0.0),
        _ => 0.0,
    }
}

/// Signed distance from a convex shape to the ground plane z = `ground_z` (its lowest point).
fn ground_distance(pose: &Pose, s: &dyn Shape, ground_z: f64) -> f64 {
    match s.as_support_map() {
        Some(m) => m.support_point(pose, -Vector::Z).z - ground_z,
        None => s.compute_aabb(pose).mins.z - ground_z,
    }
}

impl Truth {
    /// The truth for `chain` with the motion limits of Table 1.1.
    pub fn new(chain: &Chain, limits: &MotionLimits, params: &TruthParams) -> Result<Truth> {
        params.validate()?;
        limits.validate()?;
        let arm = ArmGeometry::new(chain)?;
        let (lower, upper) = chain.position_limits();
        let mut self_pairs = Vec::new();
        for (i, a) in arm.shapes.iter().enumerate() {
            for (j, b) in arm.shapes.iter().enumerate().skip(i + 1) {
                if b.body > a.body + 1 {
                    self_pairs.push((i, j));
                }
            }
        }
        Ok(Truth {
            params: params.clone(),
            arm,
            lower,
            upper,
            qd_max: limits.qd_max,
            qdd_max: limits.qdd_max,
            self_pairs,
            poses: Vec::new(),
            prev: None,
            steps: Vec::new(),
            summary: TruthSummary {
                steps: 0,
                collisions: 0,
                self_collisions: 0,
                min_clearance_m: f64::INFINITY,
                min_self_clearance_m: f64::INFINITY,
                first_contact_time_s: None,
                first_contact_step: None,
                contact_events: 0,
                limit_violations: 0,
                position_violations: 0,
                velocity_violations: 0,
                acceleration_violations: 0,
            },
        })
    }

    /// Geometry only: distances of the arm at `bodies` to the scene and to itself.
    pub fn distances(&mut self, bodies: &[Iso; N_BODIES], scene: &SceneGeometry) -> Distances {
        let mut poses = std::mem::take(&mut self.poses);
        self.arm.world_poses(bodies, &mut poses);
        let n_obst = scene
            .parts
            .iter()
            .map(|p| p.obstacle + 1)
            .max()
            .unwrap_or(0);
        let mut obstacle = vec![[f64::INFINITY; N_BODIES]; n_obst];
        let mut ground = [f64::INFINITY; N_BODIES];
        let mut best = f64::INFINITY;
        let mut closest = (0, Owner::Ground);
        for (s, p) in self.arm.shapes.iter().zip(&poses) {
            if s.body == 0 {
                continue; // the base stands on the ground
            }
            let d = ground_distance(p, s.shape.as_ref(), scene.ground_z);
            if d < ground[s.body] {
                ground[s.body] = d;
            }
            if d < best {
                best = d;
                closest = (s.body, Owner::Ground);
            }
        }
        for (s, p) in self.arm.shapes.iter().zip(&poses) {
            for part in &scene.parts {
                let lb = (p.translation - part.center).length() - s.radius - part.radius;
                let slot = &mut obstacle[part.obstacle][s.body];
                if lb >= self.params.exact_within && lb >= best {
                    if lb < *slot {
                        *slot = lb;
                    }
                    continue;
                }
                let d = signed_distance(p, s.shape.as_ref(), &part.world, part.shape.as_ref());
                if d < *slot {
                    *slot = d;
                }
                if d < best {
                    best = d;
                    closest = (s.body, Owner::Obstacle(part.obstacle));
                }
            }
        }
        let mut self_best = f64::INFINITY;
        let mut self_pair = (0, 0);
        let mut self_bodies = [[f64::INFINITY; N_BODIES]; N_BODIES];
        for &(i, j) in &self.self_pairs {
            let (a, b) = (&self.arm.shapes[i], &self.arm.shapes[j]);
            let lb = (poses[i].translation - poses[j].translation).length() - a.radius - b.radius;
            let slot = &mut self_bodies[a.body][b.body];
            if lb >= self_best && lb >= self.params.exact_within {
                if lb < *slot {
                    *slot = lb;
                }
                continue;
            }
            let d = signed_distance(&poses[i], a.shape.as_ref(), &poses[j], b.shape.as_ref());
            if d < *slot {
                *slot = d;
            }
            if d < self_best {
                self_best = d;
                self_pair = (a.body, b.body);
            }
        }
        self.poses = poses;
        Distances {
            obstacle,
            ground,
            clearance: best,
            closest,
            self_clearance: self_best,
            self_pair,
            self_bodies,
        }
    }

    /// Whether the arm at `bodies` keeps `margin` [m] from every obstacle part of `scene`, from
    /// the ground and between every two non-adjacent bodies: for `margin` ≤ `exact_within`,
    /// exactly what [`Truth::distances`] says with `clearance >= margin && self_clearance >=
    /// margin` (the same signed distances of the same pairs), but it computes only the pairs
    /// whose bounding spheres come within `margin` and stops at the first one closer.
    pub fn keeps(&mut self, bodies: &[Iso; N_BODIES], scene: &SceneGeometry, margin: f64) -> bool {
        let mut poses = std::mem::take(&mut self.poses);
        self.arm.world_poses(bodies, &mut poses);
        let ok = self.keeps_at(&poses, scene, margin);
        self.poses = poses;
        ok
    }

    /// [`Truth::keeps`] with the arm's shapes posed at `poses`.
    fn keeps_at(&self, poses: &[Pose], scene: &SceneGeometry, margin: f64) -> bool {
        let shapes = || self.arm.shapes.iter().zip(poses);
        // The base stands on the ground.
        if shapes().any(|(s, p)| {
            s.body != 0 && ground_distance(p, s.shape.as_ref(), scene.ground_z) < margin
        }) {
            return false;
        }
        for (s, p) in shapes() {
            for part in &scene.parts {
                let lb = (p.translation - part.center).length() - s.radius - part.radius;
                if lb < margin
                    && signed_distance(p, s.shape.as_ref(), &part.world, part.shape.as_ref())
                        < margin
                {
                    return false;
                }
            }
        }
        self.self_pairs.iter().all(|&(i, j)| {
            let (a, b) = (&self.arm.shapes[i], &self.arm.shapes[j]);
            let lb = (poses[i].translation - poses[j].translation).length() - a.radius - b.radius;
            lb >= margin
                || signed_distance(&poses[i], a.shape.as_ref(), &poses[j], b.shape.as_ref())
                    >= margin
        })
    }

    /// Records the state after a step at `time`: joint state, body poses (from the physics or,
    /// for an ideal plant, from FK), the scene at that time, and the narrow-phase contacts
    /// (empty without physics).
    pub fn record(
        &mut self,
        time: f64,
        q: &JointVector,
        qd: &JointVector,
        bodies: &[Iso; N_BODIES],
        scene: &SceneGeometry,
        contacts: &[Contact],
    ) -> &TruthStep {
        let Distances {
            obstacle,
            ground,
            clearance,
            closest,
            self_clearance,
            self_pair,
            self_bodies,
        } = self.distances(bodies, scene);
        let mut n_env = 0;
        let mut n_self = 0;
        for c in contacts {
            if c.depth > self.params.contact_distance {
                continue;
            }
            match c.other {
                Owner::Link(_) => n_self += 1,
                Owner::Obstacle(_) | Owner::Ground => n_env += 1,
            }
        }
        let qdd = match self.prev {
            Some((t0, qd0)) if time > t0 => (qd - qd0) / (time - t0),
            _ => JointVector::zeros(),
        };
        self.prev = Some((time, *qd));
        let tol = 1.0 + self.params.limit_tolerance;
        let mut v = Violations::default();
        for k in 0..N_JOINTS {
            let over_hi = q[k] > self.upper[k] + self.params.limit_tolerance * self.upper[k].abs();
            let over_lo = q[k] < self.lower[k] - self.params.limit_tolerance * self.lower[k].abs();
            v.position |= over_hi || over_lo;
            v.velocity |= qd[k].abs() > tol * self.qd_max[k];
            v.acceleration |= qdd[k].abs() > tol * self.qdd_max[k];
        }
        let collision = clearance <= 0.0 || n_env > 0;
        let self_collision = self_clearance <= 0.0 || n_self > 0;
        let step = self.steps.len();
        let s = &mut self.summary;
        s.steps += 1;
        s.collisions += collision as usize;
        s.self_collisions += self_collision as usize;
        s.min_clearance_m = s.min_clearance_m.min(clearance);
        s.min_self_clearance_m = s.min_self_clearance_m.min(self_clearance);
        if collision && s.first_contact_step.is_none() {
            s.first_contact_step = Some(step);
            s.first_contact_time_s = Some(time);
        }
        s.contact_events += n_env + n_self;
        s.limit_violations += v.any() as usize;
        s.position_violations += v.position as usize;
        s.velocity_violations += v.velocity as usize;
        s.acceleration_violations += v.acceleration as usize;
        self.steps.push(TruthStep {
            step,
            time,
            obstacle,
            ground,
            clearance,
            closest,
            self_clearance,
            self_pair,
            self_bodies,
            contacts: n_env,
            self_contacts: n_self,
            collision,
            self_collision,
            qdd,
            violations: v,
        });
        self.steps.last().expect("just pushed")
    }

    /// The last recorded step.
    pub fn last(&self) -> Option<&TruthStep> {
        self.steps.last()
    }

    /// Every recorded step.
    pub fn steps(&self) -> &[TruthStep] {
        &self.steps
    }

    /// Every recorded step, handing them over (for `distances.csv`).
    pub fn into_steps(self) -> Vec<TruthStep> {
        self.steps
    }

    /// The run summary so far.
    pub fn summary(&self) -> &TruthSummary {
        &self.summary
    }
}
