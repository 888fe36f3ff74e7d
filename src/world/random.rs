//! Seeded random obstacles (the thesis' "aleatory obstacles generated within the workspace",
//! §4.2.3). Drawn by rejection from a ChaCha8 RNG seeded with the run's seed, so the same
//! scenario and seed always give the same obstacles.
//!
//! Each candidate is a box (random edges, uniformly random orientation) or a sphere whose centre
//! lies inside the workspace W, floating at least `min_height` above the ground, and it is kept
//! only if it stays `arm_clearance` away from the arm at q_init, `target_clearance` away from the
//! target, `gap` away from every obstacle already placed and, when `line_of_sight_clearance` > 0,
//! that far from the segment p_init → target. The free ball around the target is what keeps the
//! target reachable by construction: the end effector and its wrist always have room there
//! (a collision-free path is not guaranteed; that is the planner's job).

use nalgebra::{Quaternion, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::geometry::{iso_to_pose, primitive_shape, vec_to_glam, ArmGeometry};
use super::obstacle::{Motion, Obstacle, Part, Primitive};
use super::scenario::{err, point_obstacle_distance, positive, Scenario};
use crate::robot::{Chain, Iso, Workspace};
use crate::Result;

/// Shapes the generator may draw.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RandomShape {
    /// A box with random edge lengths and orientation.
    Box,
    /// A sphere with a random diameter.
    Sphere,
}

/// The `[random]` table of a scenario file.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RandomSpec {
    /// Number of obstacles.
    pub count: usize,
    /// Range of box edge lengths and sphere diameters [m].
    #[serde(default = "default_size")]
    pub size: [f64; 2],
    /// The shapes drawn from, uniformly (default: boxes and spheres).
    #[serde(default = "default_shapes")]
    pub shapes: Vec<RandomShape>,
    /// Minimum distance to the arm's bodies at q_init [m] (default 0.05 = d̄_i of Table 4.3).
    #[serde(default = "default_arm_clearance")]
    pub arm_clearance: f64,
    /// Radius of the free ball around the target [m].
    #[serde(default = "default_target_clearance")]
    pub target_clearance: f64,
    /// Keep the straight segment p_init → target this far clear (0 = no such constraint) [m].
    #[serde(default)]
    pub line_of_sight_clearance: f64,
    /// Lowest point of every obstacle at least this far above the ground [m].
    #[serde(default)]
    pub min_height: f64,
    /// Minimum distance between obstacles [m].
    #[serde(default = "default_gap")]
    pub gap: f64,
    /// Candidates tried per obstacle before giving up.
    #[serde(default = "default_attempts")]
    pub max_attempts: usize,
}

fn default_size() -> [f64; 2] {
    [0.03, 0.07]
}
fn default_shapes() -> Vec<RandomShape> {
    vec![RandomShape::Box]
}
fn default_arm_clearance() -> f64 {
    0.05
}
fn default_target_clearance() -> f64 {
    0.08
}
fn default_gap() -> f64 {
    0.01
}
fn default_attempts() -> usize {
    2000
}

/// Random obstacle k (1-based) is named `random{k}`; fixed obstacles may not take these names.
pub const NAME_PREFIX: &str = "random";

/// Upper bound on `count` (a scene is for a 30 cm arm).
pub const MAX_RANDOM_OBSTACLES: usize = 64;

/// Upper bound on `max_attempts` (50 times the default): a candidate costs 1 to 5 µs (measured:
/// 100 000 refused by the arm or the gap in 0.1 to 0.4 s), so even 64 obstacles that each need
/// nearly every attempt take well under a minute instead of drawing for days.
pub const MAX_ATTEMPTS: usize = 100_000;

impl RandomSpec {
    /// Checks every field.
    pub fn validate(&self, file: &str) -> Result<()> {
        if self.count > MAX_RANDOM_OBSTACLES {
            return Err(err(
                file,
                "random.count",
                format!(
                    "{} exceeds the maximum of {MAX_RANDOM_OBSTACLES}",
                    self.count
                ),
            ));
        }
        positive(file, "random.size[0]", self.size[0])?;
        positive(file, "random.size[1]", self.size[1])?;
        if self.size[0] > self.size[1] {
            return Err(err(
                file,
                "random.size",
                format!("minimum {} exceeds maximum {}", self.size[0], self.size[1]),
            ));
        }
        if self.shapes.is_empty() {
            return Err(err(file, "random.shapes", "must name at least one shape"));
        }
        for (name, v) in [
            ("random.arm_clearance", self.arm_clearance),
            ("random.target_clearance", self.target_clearance),
            (
                "random.line_of_sight_clearance",
                self.line_of_sight_clearance,
            ),
            ("random.min_height", self.min_height),
            ("random.gap", self.gap),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(err(file, name, format!("{v} must be a finite number ≥ 0")));
            }
        }
        if self.max_attempts == 0 {
            return Err(err(file, "random.max_attempts", "must be at least 1"));
        }
        if self.max_attempts > MAX_ATTEMPTS {
            return Err(err(
                file,
                "random.max_attempts",
                format!(
                    "{} exceeds the maximum of {MAX_ATTEMPTS}",
                    self.max_attempts
                ),
            ));
        }
        Ok(())
    }
}

/// Uniformly random rotation (Shoemake's method).
fn random_rotation(rng: &mut ChaCha8Rng) -> nalgebra::Rotation3<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let q = Quaternion::new(
        b * (tau * u3).cos(),
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
    );
    UnitQuaternion::from_quaternion(q).to_rotation_matrix()
}

/// Draws the random obstacles of `spec` for `seed`, clear of the scenario's arm, target and
/// fixed obstacles.
pub fn generate(
    spec: &RandomSpec,
    seed: u64,
    scenario: &Scenario,
    chain: &Chain,
    ws: &Workspace,
) -> Result<Vec<Obstacle>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut keep_clear = KeepClear::new(scenario, chain)?;
    let bounds = bounding_box(ws);
    let mut out = Vec::with_capacity(spec.count);
    for i in 0..spec.count {
        let mut found = None;
        for _ in 0..spec.max_attempts {
            let Some(candidate) = draw_candidate(&mut rng, spec, i, &bounds, ws, scenario) else {
                continue;
            };
            if let Some(part) = keep_clear.admits(&candidate, spec) {
                keep_clear.placed.push(part);
                found = Some(candidate);
                break;
            }
        }
        match found {
            Some(o) => out.push(o),
            None => {
                return Err(err(
                    &scenario.source,
                    "random",
                    format!(
                        "seed {seed}: could not place random obstacle {} of {} in {} attempts (relax random.size or the clearances)",
                        i + 1,
                        spec.count,
                        spec.max_attempts
                    ),
                ))
            }
        }
    }
    Ok(out)
}

/// Bounding box of W to sample centres from.
fn bounding_box(ws: &Workspace) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for v in &ws.vertices {
        let v = Vector3::new(v[0], v[1], v[2]);
        lo = lo.inf(&v);
        hi = hi.sup(&v);
    }
    (lo, hi)
}

/// Candidate `i` (0-based) from one attempt's draws: a shape of `spec` with its orientation, at
/// a centre in the bounding box `bounds`; `None` when the centre lies outside W or the shape
/// floats less than `min_height` above the ground.
fn draw_candidate(
    rng: &mut ChaCha8Rng,
    spec: &RandomSpec,
    i: usize,
    bounds: &(Vector3<f64>, Vector3<f64>),
    ws: &Workspace,
    scenario: &Scenario,
) -> Option<Obstacle> {
    let (lo, hi) = bounds;
    let kind = spec.shapes[rng.random_range(0..spec.shapes.len())];
    let mut size = || rng.random_range(spec.size[0]..=spec.size[1]);
    let (primitive, rot) = match kind {
        RandomShape::Box => {
            let h = Vector3::new(size(), size(), size()) / 2.0;
            (Primitive::Box { half_extents: h }, random_rotation(rng))
        }
        RandomShape::Sphere => (
            Primitive::Sphere {
                radius: size() / 2.0,
            },
            nalgebra::Rotation3::identity(),
        ),
    };
    let c = Vector3::new(
        rng.random_range(lo.x..=hi.x),
        rng.random_range(lo.y..=hi.y),
        rng.random_range(lo.z..=hi.z),
    );
    if !ws.contains(&c, 0.0) {
        return None;
    }
    // Lowest point of the shape.
    let depth = match &primitive {
        Primitive::Box { half_extents } => (0..3)
            .map(|k| rot[(2, k)].abs() * half_extents[k])
            .sum::<f64>(),
        Primitive::Sphere { radius } => *radius,
        Primitive::Cylinder { .. } => primitive.bounding_radius(),
    };
    if c.z - depth < scenario.ground_z + spec.min_height {
        return None;
    }
    let pose = Iso::from_parts(Translation3::from(c), rot);
    Some(Obstacle {
        name: format!("{NAME_PREFIX}{}", i + 1),
        pose,
        parts: vec![Part {
            pose: Iso::identity(),
            primitive,
        }],
        motion: Motion::Static,
    })
}

type PlacedPart = (parry3d_f64::shape::SharedShape, parry3d_f64::math::Pose);

/// What a candidate must keep clear of: the target, the arm at q_init, the line of sight
/// p_init → target and the parts placed so far (fixed obstacles at t = 0, then the new ones).
struct KeepClear {
    target: Vector3<f64>,
    arm: ArmGeometry,
    arm_poses: Vec<parry3d_f64::math::Pose>,
    sight: parry3d_f64::shape::Segment,
    placed: Vec<PlacedPart>,
}

impl KeepClear {
    fn new(scenario: &Scenario, chain: &Chain) -> Result<KeepClear> {
        let arm = ArmGeometry::new(chain)?;
        let fk = chain.fk(&scenario.q_init);
        let mut arm_poses = Vec::new();
        arm.world_poses(&fk.bodies, &mut arm_poses);
        let sight = parry3d_f64::shape::Segment::new(
            vec_to_glam(&scenario.p_init),
            vec_to_glam(&scenario.target),
        );
        // Placed parts (fixed obstacles at t = 0, then the new ones), as Parry shapes.
        let mut placed: Vec<PlacedPart> = Vec::new();
        for o in &scenario.obstacles {
            for p in &o.parts {
                let (s, fix) = primitive_shape(&p.primitive);
                placed.push((s, iso_to_pose(&(o.pose * p.pose * fix))));
            }
        }
        Ok(KeepClear {
            target: scenario.target,
            arm,
            arm_poses,
            sight,
            placed,
        })
    }

    /// The candidate's part as placed when it keeps the clearances of `spec` from everything,
    /// `None` otherwise.
    fn admits(&self, candidate: &Obstacle, spec: &RandomSpec) -> Option<PlacedPart> {
        use parry3d_f64::query::distance;

        if point_obstacle_distance(&self.target, candidate) < spec.target_clearance {
            return None;
        }
        let (shape, fix) = primitive_shape(&candidate.parts[0].primitive);
        let pw = iso_to_pose(&(candidate.pose * fix));
        let dist = |pa: &parry3d_f64::math::Pose, sa: &dyn parry3d_f64::shape::Shape| {
            distance(pa, sa, &pw, shape.as_ref())
                .map(|d| d.distance)
                .unwrap_or(0.0)
        };
        if self.arm.shapes.iter().zip(&self.arm_poses).any(|(s, p)| {
            // Parry's distance is 0 for overlapping shapes: with arm_clearance = 0 an
            // overlap would otherwise pass.
            let d = dist(p, s.shape.as_ref());
            d < spec.arm_clearance || d <= 0.0
        }) {
            return None;
        }
        if spec.line_of_sight_clearance > 0.0
            && dist(&parry3d_f64::math::Pose::IDENTITY, &self.sight) < spec.line_of_sight_clearance
        {
            return None;
        }
        if self
            .placed
            .iter()
            .any(|(s, p)| dist(p, s.as_ref()) < spec.gap)
        {
            return None;
        }
        Some((shape, pw))
    }
}
