//! Scenarios: the scene and the task of one run (initial configuration, target, obstacles,
//! seeded random obstacles), read from TOML files (format in the README) or built in. Every
//! built-in scenario is a file under `scenarios/`, embedded here, so the two never drift apart.
//!
//! Reading a file is two steps: serde parses the text into [`ScenarioFile`] (unknown keys are
//! refused), then [`ScenarioFile::validate`] checks every value and builds a [`Scenario`], naming
//! the offending field in the error. [`Scenario::instantiate`] adds the random obstacles for a
//! seed and gives the [`super::World`].

use std::path::Path;

use nalgebra::{Rotation3, Translation3, Vector3};
use serde::{Deserialize, Serialize};

use super::geometry::{iso_to_pose, primitive_shape, ArmGeometry};
use super::obstacle::{Motion, Obstacle, Part, Primitive};
use super::physics::Owner;
use super::random::{self, RandomSpec};
use super::truth::{Truth, TruthParams};
use crate::params::MotionLimits;
use crate::robot::{Chain, Iso, JointVector, Workspace, N_JOINTS};
use crate::{Error, Result};

/// Height of the ground plane below the robot base frame (§4.1: 5 cm under the base).
pub const DEFAULT_GROUND_Z: f64 = -0.05;

/// Largest coordinate, size or speed a scenario may give (the arm reaches 0.45 m) [m, m/s].
pub const MAX_EXTENT: f64 = 10.0;

/// Default time limit of a run [s].
pub const DEFAULT_TIME_LIMIT: f64 = 60.0;

/// The built-in scenarios: (name, file text). `scenarios/NAME.toml` is the same file.
pub const BUILTIN: &[(&str, &str)] = &[
    ("circle", include_str!("../../scenarios/circle.toml")),
    ("sphere", include_str!("../../scenarios/sphere.toml")),
    ("table", include_str!("../../scenarios/table.toml")),
    ("cluttered", include_str!("../../scenarios/cluttered.toml")),
    ("test1", include_str!("../../scenarios/test1.toml")),
    ("test2", include_str!("../../scenarios/test2.toml")),
    ("dynamic", include_str!("../../scenarios/dynamic.toml")),
];

/// What the arm has to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// Reach the target, then return to p_init (the thesis' task in every scenario).
    #[default]
    ReachAndReturn,
    /// Reach the target and stay.
    Reach,
}

impl Task {
    /// The name as scenario files and `summary.json` write it.
    pub fn as_str(&self) -> &'static str {
        match self {
            Task::ReachAndReturn => "reach_and_return",
            Task::Reach => "reach",
        }
    }
}

/// A scenario file as written (TOML). The format: docs/reference.md.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// The scenario's name (`--scenario NAME`, `summary.json`'s `scenario`).
    pub name: String,
    /// One line saying what the scene tests.
    #[serde(default)]
    pub description: String,
    /// Initial joint configuration q(0) [rad], six values.
    pub q_init: Vec<f64>,
    /// Target position p_target [m].
    pub target: [f64; 3],
    /// What the arm must do (default `reach_and_return`).
    #[serde(default)]
    pub task: Task,
    /// Ground plane height [m] (default −0.05: 5 cm under the base).
    #[serde(default = "default_ground")]
    pub ground_z: f64,
    /// Simulated time allowed for the task [s].
    #[serde(default = "default_time_limit")]
    pub time_limit: f64,
    /// Seed of the random obstacles when none is given on the command line.
    #[serde(default)]
    pub seed: u64,
    /// The fixed obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Random obstacles drawn from a seeded RNG.
    pub random: Option<RandomSpec>,
    /// The space within this of the arm at q_init holds no obstacle: the world model's prior
    /// (free before the first scan). Fixed obstacles closer are refused; random ones keep
    /// `random.arm_clearance`, and the prior is the smaller of the two [m].
    #[serde(default = "default_prior_margin")]
    pub prior_margin: f64,
}

fn default_prior_margin() -> f64 {
    DEFAULT_PRIOR_MARGIN
}

fn default_ground() -> f64 {
    DEFAULT_GROUND_Z
}
fn default_time_limit() -> f64 {
    DEFAULT_TIME_LIMIT
}

/// One obstacle as written: a pose and exactly one of `sphere`, `box`, `cylinder`, `table`,
/// `parts`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// A name for reports and `distances.csv` (default: `obstacle_N`).
    pub name: Option<String>,
    /// Position of the obstacle frame [m].
    pub position: [f64; 3],
    /// Orientation of the obstacle frame, URDF roll-pitch-yaw [rad].
    #[serde(default)]
    pub rpy: [f64; 3],
    /// A sphere.
    pub sphere: Option<SphereSpec>,
    /// A box (`box` in the file).
    #[serde(rename = "box")]
    pub cuboid: Option<BoxSpec>,
    /// A cylinder.
    pub cylinder: Option<CylinderSpec>,
    /// A table (top and four legs).
    pub table: Option<TableSpec>,
    /// A compound obstacle made of convex parts.
    pub parts: Option<Vec<PartSpec>>,
    /// How it moves (default: static).
    #[serde(default)]
    pub motion: MotionSpec,
}

/// A sphere obstacle or part.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    /// Radius [m].
    pub radius: f64,
}

/// A box obstacle or part.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Full edge lengths [m].
    pub size: [f64; 3],
}

/// A cylinder obstacle or part (axis along the local z).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderSpec {
    /// Radius [m].
    pub radius: f64,
    /// Full length along the local z axis [m].
    pub length: f64,
}

/// A table: a top and four legs. The obstacle frame is at the centre of its footprint on the
/// floor; `height` is from the floor to the top surface.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Top: length x, width y, thickness [m].
    pub top: [f64; 3],
    /// Height from the floor to the top surface [m].
    pub height: f64,
    /// Square leg section [m].
    pub leg: f64,
}

/// One part of a compound obstacle, placed in the obstacle frame.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PartSpec {
    /// Position of the part in the obstacle frame [m].
    #[serde(default)]
    pub position: [f64; 3],
    /// Orientation of the part in the obstacle frame, URDF roll-pitch-yaw [rad].
    #[serde(default)]
    pub rpy: [f64; 3],
    /// A sphere part.
    pub sphere: Option<SphereSpec>,
    /// A box part (`box` in the file).
    #[serde(rename = "box")]
    pub cuboid: Option<BoxSpec>,
    /// A cylinder part.
    pub cylinder: Option<CylinderSpec>,
}

/// Motion of an obstacle as written: `"static"`, `{ linear = { velocity = [..] } }` or
/// `{ back_and_forth = { to = [..], speed = .. } }`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum MotionSpec {
    /// Does not move.
    #[default]
    Static,
    /// Constant velocity.
    Linear {
        /// Velocity [m/s].
        velocity: [f64; 3],
    },
    /// A triangle wave between the start position and `to`.
    BackAndForth {
        /// The far end of the motion [m].
        to: [f64; 3],
        /// Speed along the way [m/s].
        speed: f64,
    },
}

/// A validated scenario: the task and the fixed scene; random obstacles still to be drawn.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The scenario's name.
    pub name: String,
    /// One line saying what the scene tests.
    pub description: String,
    /// Where it came from: `built-in` or the file path.
    pub source: String,
    /// Initial joint configuration q(0) [rad].
    pub q_init: JointVector,
    /// End-effector position at q_init (p_init, the home of the return leg).
    pub p_init: Vector3<f64>,
    /// Target position p_target [m].
    pub target: Vector3<f64>,
    /// What the arm must do.
    pub task: Task,
    /// Ground plane height [m].
    pub ground_z: f64,
    /// Simulated time allowed for the task [s].
    pub time_limit: f64,
    /// Seed of the random obstacles when none is given (`--seed`).
    pub default_seed: u64,
    /// The obstacles written in the file.
    pub obstacles: Vec<Obstacle>,
    /// Random obstacles still to be drawn (`[random]`).
    pub random: Option<RandomSpec>,
    /// The space within this of the arm at q_init holds no obstacle (the world model's prior;
    /// `random.arm_clearance` when smaller) [m].
    pub prior_margin: f64,
}

/// The prior margin of a scenario file that gives none [m].
pub const DEFAULT_PRIOR_MARGIN: f64 = 0.05;

/// A scenario error naming the file and the field; control characters quoted from the file
/// are escaped ([`crate::error::plain`]).
pub(crate) fn err(file: &str, field: impl Into<String>, message: impl Into<String>) -> Error {
    Error::Scenario {
        file: crate::error::plain(file),
        field: crate::error::plain(&field.into()),
        message: crate::error::plain(&message.into()),
    }
}

pub(crate) fn finite3(file: &str, field: &str, v: &[f64; 3]) -> Result<Vector3<f64>> {
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(err(
                file,
                format!("{field}[{i}]"),
                format!("{x} is not a finite number"),
            ));
        }
        if x.abs() > MAX_EXTENT {
            return Err(err(
                file,
                format!("{field}[{i}]"),
                format!("{x} exceeds ±{MAX_EXTENT}"),
            ));
        }
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

pub(crate) fn positive(file: &str, field: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 && v <= MAX_EXTENT {
        Ok(v)
    } else {
        Err(err(
            file,
            field,
            format!("{v} must be a positive finite size (at most {MAX_EXTENT})"),
        ))
    }
}

fn pose_of(file: &str, field: &str, position: &[f64; 3], rpy: &[f64; 3]) -> Result<Iso> {
    let p = finite3(file, &format!("{field}.position"), position)?;
    let r = finite3(file, &format!("{field}.rpy"), rpy)?;
    Ok(Iso::from_parts(
        Translation3::from(p),
        Rotation3::from_euler_angles(r.x, r.y, r.z),
    ))
}

/// The single primitive given by `sphere`, `box` or `cylinder` (exactly one must be set).
fn single_primitive(
    file: &str,
    field: &str,
    sphere: &Option<SphereSpec>,
    cuboid: &Option<BoxSpec>,
    cylinder: &Option<CylinderSpec>,
) -> Result<Option<Primitive>> {
    let n = sphere.is_some() as u8 + cuboid.is_some() as u8 + cylinder.is_some() as u8;
    if n > 1 {
        return Err(err(
            file,
            field,
            "give exactly one shape (sphere, box, cylinder, table or parts)",
        ));
    }
    if let Some(s) = sphere {
        return Ok(Some(Primitive::Sphere {
            radius: positive(file, &format!("{field}.sphere.radius"), s.radius)?,
        }));
    }
    if let Some(b) = cuboid {
        let mut h = Vector3::zeros();
        for i in 0..3 {
            h[i] = positive(file, &format!("{field}.box.size[{i}]"), b.size[i])? / 2.0;
        }
        return Ok(Some(Primitive::Box { half_extents: h }));
    }
    if let Some(c) = cylinder {
        return Ok(Some(Primitive::Cylinder {
            radius: positive(file, &format!("{field}.cylinder.radius"), c.radius)?,
            half_length: positive(file, &format!("{field}.cylinder.length"), c.length)? / 2.0,
        }));
    }
    Ok(None)
}

fn table_parts(file: &str, field: &str, t: &TableSpec) -> Result<Vec<Part>> {
    let lx = positive(file, &format!("{field}.table.top[0]"), t.top[0])?;
    let ly = positive(file, &format!("{field}.table.top[1]"), t.top[1])?;
    let th = positive(file, &format!("{field}.table.top[2]"), t.top[2])?;
    let h = positive(file, &format!("{field}.table.height"), t.height)?;
    let w = positive(file, &format!("{field}.table.leg"), t.leg)?;
    if h <= th {
        return Err(err(
            file,
            format!("{field}.table.height"),
            format!("{h} m must exceed the top thickness {th} m"),
        ));
    }
    if w > lx / 2.0 || w > ly / 2.0 {
        return Err(err(
            file,
            format!("{field}.table.leg"),
            format!("{w} m legs do not fit under a {lx} × {ly} m top"),
        ));
    }
    let at = |x: f64, y: f64, z: f64| Iso::translation(x, y, z);
    let mut parts = vec![Part {
        pose: at(0.0, 0.0, h - th / 2.0),
        primitive: Primitive::Box {
            half_extents: Vector3::new(lx / 2.0, ly / 2.0, th / 2.0),
        },
    }];
    let leg_h = h - th;
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            parts.push(Part {
                pose: at(sx * (lx - w) / 2.0, sy * (ly - w) / 2.0, leg_h / 2.0),
                primitive: Primitive::Box {
                    half_extents: Vector3::new(w / 2.0, w / 2.0, leg_h / 2.0),
                },
            });
        }
    }
    Ok(parts)
}

/// Longest obstacle name [characters].
pub const MAX_NAME_LEN: usize = 64;

/// Checks an obstacle name written in a file: 1 to [`MAX_NAME_LEN`] ASCII letters, digits, `_`,
/// `-` or `.`. Names become `distances.csv` column names (`obstacle:NAME@BODY`) and lines of
/// `twin scenarios --check`, so anything that could split a cell, a column name or a line is
/// refused rather than quoted: a quoted name would still have to be unquoted by every script
/// that reads the columns.
fn check_name(file: &str, field: &str, name: &str) -> Result<()> {
    let shown: String = name.escape_debug().take(MAX_NAME_LEN + 8).collect();
    let bad = |m: String| err(file, format!("{field}.name"), format!("\"{shown}\" {m}"));
    if name.is_empty() {
        return Err(bad("must not be empty".into()));
    }
    if name.chars().count() > MAX_NAME_LEN {
        return Err(bad(format!("is longer than {MAX_NAME_LEN} characters")));
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.')))
    {
        return Err(bad(format!(
            "contains {:?}; a name is ASCII letters, digits, '_', '-' and '.'",
            c
        )));
    }
    Ok(())
}

impl ObstacleSpec {
    /// Builds and checks the obstacle; `field` names it in errors (e.g. `obstacles[2]`).
    pub fn build(&self, file: &str, field: &str, index: usize) -> Result<Obstacle> {
        if let Some(n) = &self.name {
            check_name(file, field, n)?;
        }
        let name = self
            .name
            .clone()
            .unwrap_or_else(|| format!("obstacle{}", index + 1));
        let field = format!("{field} ('{name}')");
        let pose = pose_of(file, &field, &self.position, &self.rpy)?;
        let n_shapes = self.sphere.is_some() as u8
            + self.cuboid.is_some() as u8
            + self.cylinder.is_some() as u8
            + self.table.is_some() as u8
            + self.parts.is_some() as u8;
        if n_shapes != 1 {
            return Err(err(
                file,
                &field,
                format!(
                    "give exactly one shape (sphere, box, cylinder, table or parts), found {n_shapes}"
                ),
            ));
        }
        let parts = if let Some(t) = &self.table {
            table_parts(file, &field, t)?
        } else if let Some(ps) = &self.parts {
            if ps.is_empty() {
                return Err(err(file, format!("{field}.parts"), "must not be empty"));
            }
            let mut out = Vec::new();
            for (j, p) in ps.iter().enumerate() {
                let pf = format!("{field}.parts[{j}]");
                let prim = single_primitive(file, &pf, &p.sphere, &p.cuboid, &p.cylinder)?
                    .ok_or_else(|| err(file, &pf, "give one shape: sphere, box or cylinder"))?;
                out.push(Part {
                    pose: pose_of(file, &pf, &p.position, &p.rpy)?,
                    primitive: prim,
                });
            }
            out
        } else {
            let prim = single_primitive(file, &field, &self.sphere, &self.cuboid, &self.cylinder)?
                .expect("one shape is present (counted above)");
            vec![Part {
                pose: Iso::identity(),
                primitive: prim,
            }]
        };
        let motion = match &self.motion {
            MotionSpec::Static => Motion::Static,
            MotionSpec::Linear { velocity } => Motion::Linear {
                velocity: finite3(file, &format!("{field}.motion.linear.velocity"), velocity)?,
            },
            MotionSpec::BackAndForth { to, speed } => {
                let to = finite3(file, &format!("{field}.motion.back_and_forth.to"), to)?;
                let speed = positive(
                    file,
                    &format!("{field}.motion.back_and_forth.speed"),
                    *speed,
                )?;
                if (to - pose.translation.vector).norm() == 0.0 {
                    return Err(err(
                        file,
                        format!("{field}.motion.back_and_forth.to"),
                        "must differ from the obstacle position",
                    ));
                }
                Motion::BackAndForth { to, speed }
            }
        };
        Ok(Obstacle {
            name,
            pose,
            parts,
            motion,
        })
    }
}

/// Smallest exact distance between the arm at `q` and the obstacle at t = 0, with the arm
/// body index attaining it. Parry's `distance` is 0 for touching or overlapping shapes.
pub(crate) fn arm_obstacle_distance(
    arm: &ArmGeometry,
    chain: &Chain,
    q: &JointVector,
    obstacle: &Obstacle,
) -> (f64, usize) {
    let fk = chain.fk(q);
    let mut poses = Vec::new();
    arm.world_poses(&fk.bodies, &mut poses);
    let mut best = (f64::INFINITY, 0);
    for part in &obstacle.parts {
        let (shape, fix) = primitive_shape(&part.primitive);
        let pw = iso_to_pose(&(obstacle.pose * part.pose * fix));
        for (s, pa) in arm.shapes.iter().zip(&poses) {
            let d = parry3d_f64::query::distance(pa, s.shape.as_ref(), &pw, shape.as_ref())
                .map(|d| d.distance)
                .unwrap_or(f64::INFINITY);
            if d < best.0 {
                best = (d, s.body);
            }
        }
    }
    best
}

/// Refuses a scene in which the arm at `q_init` touches the ground, one of `obstacles` (at
/// t = 0) or itself (two non-adjacent bodies): a run of it would be in contact from the first
/// step. The distances are the collision truth's own ([`Truth::distances`]), so what is refused
/// here is exactly what a run would count as a collision at t = 0.
pub(crate) fn check_q_init_clear(
    file: &str,
    chain: &Chain,
    q_init: &JointVector,
    ground_z: f64,
    obstacles: &[Obstacle],
) -> Result<()> {
    let mut truth = Truth::new(chain, &MotionLimits::default(), &TruthParams::default())?;
    let scene = super::geometry::SceneGeometry::new(obstacles, ground_z);
    let d = truth.distances(&chain.fk(q_init).bodies, &scene);
    let link = |b: usize| chain.bodies.get(b).map_or("?", |body| body.name.as_str());
    if d.clearance <= 0.0 {
        let (b, owner) = d.closest;
        let other = match owner {
            Owner::Ground => format!("the ground at z = {ground_z} m"),
            Owner::Obstacle(i) => format!(
                "obstacle '{}'",
                obstacles.get(i).map_or("?", |o| o.name.as_str())
            ),
            Owner::Link(a) => format!("link '{}'", link(a)),
        };
        return Err(err(
            file,
            "q_init",
            format!(
                "puts link '{}' in contact with {other} (clearance {:.1} mm)",
                link(b),
                d.clearance * 1e3
            ),
        ));
    }
    if d.self_clearance <= 0.0 {
        let (a, b) = d.self_pair;
        return Err(err(
            file,
            "q_init",
            format!(
                "puts link '{}' in contact with link '{}' of the arm itself (clearance {:.1} mm)",
                link(a),
                link(b),
                d.self_clearance * 1e3
            ),
        ));
    }
    Ok(())
}

/// Signed distance from a world point to an obstacle at t = 0 (negative inside).
pub(crate) fn point_obstacle_distance(p: &Vector3<f64>, obstacle: &Obstacle) -> f64 {
    let g = super::geometry::SceneGeometry::new(std::slice::from_ref(obstacle), f64::NEG_INFINITY);
    g.obstacle_distance(p)
}

/// Refuses a fixed obstacle named like one of the `count` random ones (`random1` …), which
/// [`random::generate`] names after them.
fn check_random_names(file: &str, obstacles: &[Obstacle], count: usize) -> Result<()> {
    for (i, o) in obstacles.iter().enumerate() {
        let k = o
            .name
            .strip_prefix(random::NAME_PREFIX)
            .filter(|n| !n.starts_with('0') && n.bytes().all(|c| c.is_ascii_digit()))
            .and_then(|n| n.parse::<usize>().ok());
        if let Some(k) = k.filter(|&k| (1..=count).contains(&k)) {
            return Err(err(
                file,
                format!("obstacles[{i}] ('{}')", o.name),
                format!(
                    "has the name of random obstacle {k} of [random] (count = {count}); rename it"
                ),
            ));
        }
    }
    Ok(())
}

impl ScenarioFile {
    /// Parses scenario TOML; `file` names the source in errors.
    pub fn parse(text: &str, file: &str) -> Result<ScenarioFile> {
        toml::from_str(text).map_err(|e| {
            let (line, field) = match e.span() {
                Some(span) => {
                    let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                    let line_text = text.lines().nth(line - 1).unwrap_or("");
                    let key = line_text.split('=').next().unwrap_or("").trim();
                    let key = key.trim_start_matches("[[").trim_start_matches('[');
                    let key = key.trim_end_matches("]]").trim_end_matches(']');
                    (line, key.to_string())
                }
                None => (0, String::new()),
            };
            let msg = e.message().replace('\n', " ");
            if line > 0 {
                err(file, format!("line {line}, `{field}`"), msg)
            } else {
                err(file, "<document>", msg)
            }
        })
    }

    /// Checks every value and builds the scenario for `chain` and its workspace `ws`.
    pub fn validate(&self, file: &str, chain: &Chain, ws: &Workspace) -> Result<Scenario> {
        if self.name.trim().is_empty() {
            return Err(err(file, "name", "must not be empty"));
        }
        let q_init = self.checked_q_init(file, chain)?;
        self.check_ground_and_time(file)?;
        check_q_init_clear(file, chain, &q_init, self.ground_z, &[])?;
        if !(self.prior_margin.is_finite() && self.prior_margin >= 0.0) {
            return Err(err(
                file,
                "prior_margin",
                format!("{} must be a number ≥ 0 [m]", self.prior_margin),
            ));
        }
        let target = self.checked_target(file, ws)?;
        let obstacles = self.checked_obstacles(file, chain, &q_init, &target)?;
        if let Some(r) = &self.random {
            r.validate(file)?;
            check_random_names(file, &obstacles, r.count)?;
        }
        let p_init = chain.fk(&q_init).ee_position();
        Ok(Scenario {
            name: self.name.clone(),
            description: self.description.clone(),
            source: file.to_string(),
            q_init,
            p_init,
            target,
            task: self.task,
            ground_z: self.ground_z,
            time_limit: self.time_limit,
            default_seed: self.seed,
            obstacles,
            random: self.random.clone(),
            prior_margin: match &self.random {
                Some(r) => self.prior_margin.min(r.arm_clearance),
                None => self.prior_margin,
            },
        })
    }

    /// q_init: one finite value per joint, within the joint's limits.
    fn checked_q_init(&self, file: &str, chain: &Chain) -> Result<JointVector> {
        if self.q_init.len() != N_JOINTS {
            return Err(err(
                file,
                "q_init",
                format!(
                    "expected {N_JOINTS} joint values, got {}",
                    self.q_init.len()
                ),
            ));
        }
        for (i, (&v, j)) in self.q_init.iter().zip(&chain.joints).enumerate() {
            if !v.is_finite() {
                return Err(err(
                    file,
                    format!("q_init[{i}]"),
                    format!("{v} is not a finite number"),
                ));
            }
            if !j.limits.contains(v) {
                return Err(err(
                    file,
                    format!("q_init[{i}]"),
                    format!(
                        "{v} rad is outside joint {}'s limits [{}, {}] rad",
                        i + 1,
                        j.limits.lower,
                        j.limits.upper
                    ),
                ));
            }
        }
        Ok(JointVector::from_column_slice(&self.q_init))
    }

    /// A finite ground height and a positive finite time limit.
    fn check_ground_and_time(&self, file: &str) -> Result<()> {
        if !self.ground_z.is_finite() {
            return Err(err(
                file,
                "ground_z",
                format!("{} is not a finite number", self.ground_z),
            ));
        }
        if !(self.time_limit.is_finite() && self.time_limit > 0.0) {
            return Err(err(
                file,
                "time_limit",
                format!("{} s must be a positive finite time", self.time_limit),
            ));
        }
        Ok(())
    }

    /// The target: finite, inside the workspace W and above the ground.
    fn checked_target(&self, file: &str, ws: &Workspace) -> Result<Vector3<f64>> {
        let target = finite3(file, "target", &self.target)?;
        if !ws.contains(&target, 0.0) {
            return Err(err(
                file,
                "target",
                format!(
                    "({:.4}, {:.4}, {:.4}) is outside the workspace W (by {:.4} m)",
                    target.x,
                    target.y,
                    target.z,
                    -ws.margin(&target)
                ),
            ));
        }
        if target.z <= self.ground_z {
            return Err(err(
                file,
                "target",
                format!(
                    "z = {} m is not above the ground (z = {} m)",
                    target.z, self.ground_z
                ),
            ));
        }
        Ok(target)
    }

    /// The fixed obstacles, each clear of the target and of the arm at `q_init`.
    fn checked_obstacles(
        &self,
        file: &str,
        chain: &Chain,
        q_init: &JointVector,
        target: &Vector3<f64>,
    ) -> Result<Vec<Obstacle>> {
        let arm = ArmGeometry::new(chain)?;
        let mut obstacles: Vec<Obstacle> = Vec::new();
        for (i, spec) in self.obstacles.iter().enumerate() {
            let field = format!("obstacles[{i}]");
            let o = spec.build(file, &field, i)?;
            if let Some(j) = obstacles.iter().position(|p| p.name == o.name) {
                return Err(err(
                    file,
                    format!("{field} ('{}')", o.name),
                    format!("has the name of obstacles[{j}]; names must differ (they name the columns of distances.csv)"),
                ));
            }
            if point_obstacle_distance(target, &o) <= 0.0 {
                return Err(err(
                    file,
                    "target",
                    format!("lies inside obstacle '{}' ({field})", o.name),
                ));
            }
            let (d, body) = arm_obstacle_distance(&arm, chain, q_init, &o);
            if d <= 0.0 {
                return Err(err(
                    file,
                    format!("{field} ('{}')", o.name),
                    format!(
                        "overlaps link '{}' of the arm at q_init",
                        chain.bodies[body].name
                    ),
                ));
            }
            if d < self.prior_margin {
                return Err(err(
                    file,
                    format!("{field} ('{}')", o.name),
                    format!(
                        "lies {d:.4} m from link '{}' of the arm at q_init, inside prior_margin = {} m (the space the world model takes as free before the first scan); move it or lower prior_margin",
                        chain.bodies[body].name, self.prior_margin
                    ),
                ));
            }
            obstacles.push(o);
        }
        Ok(obstacles)
    }
}

impl Scenario {
    /// Parses and validates scenario text for the MyCobot280.
    pub fn from_toml(text: &str, file: &str) -> Result<Scenario> {
        ScenarioFile::parse(text, file)?.validate(
            file,
            &Chain::mycobot280(),
            &Workspace::mycobot280(),
        )
    }

    /// Reads and validates a scenario file for the MyCobot280.
    pub fn from_file(path: &Path) -> Result<Scenario> {
        let text = crate::input::read_text(path, crate::input::SCENARIO_LIMIT, "a scenario file")?;
        Scenario::from_toml(&text, &path.display().to_string())
    }

    /// A built-in scenario by name.
    pub fn builtin(name: &str) -> Option<Scenario> {
        BUILTIN.iter().find(|(n, _)| *n == name).map(|(n, text)| {
            let mut s = Scenario::from_toml(text, &format!("scenarios/{n}.toml"))
                .expect("built-in scenarios are tested to validate");
            s.source = "built-in".into();
            s
        })
    }

    /// Names of the built-in scenarios.
    pub fn builtin_names() -> Vec<&'static str> {
        BUILTIN.iter().map(|(n, _)| *n).collect()
    }

    /// A built-in name or a file path, as `--scenario` takes it.
    pub fn resolve(name_or_file: &str) -> Result<Scenario> {
        if let Some(s) = Scenario::builtin(name_or_file) {
            return Ok(s);
        }
        let path = Path::new(name_or_file);
        if path.exists() {
            return Scenario::from_file(path);
        }
        Err(Error::invalid(
            "scenario",
            format!(
                "'{name_or_file}' is neither a built-in scenario ({}) nor a file",
                Scenario::builtin_names().join(", ")
            ),
        ))
    }

    /// Number of random obstacles the scenario draws.
    pub fn random_count(&self) -> usize {
        self.random.as_ref().map_or(0, |r| r.count)
    }

    /// The scene for one run: the file's obstacles plus the random ones drawn with `seed`
    /// (the scenario's own seed when `None`). Same scenario and seed, same obstacles.
    pub fn instantiate(&self, seed: Option<u64>) -> Result<super::World> {
        let chain = Chain::mycobot280();
        let ws = Workspace::mycobot280();
        self.instantiate_with(seed, &chain, &ws)
    }

    /// [`Scenario::instantiate`] for a given chain and workspace.
    pub fn instantiate_with(
        &self,
        seed: Option<u64>,
        chain: &Chain,
        ws: &Workspace,
    ) -> Result<super::World> {
        let seed = seed.unwrap_or(self.default_seed);
        let mut obstacles = self.obstacles.clone();
        if let Some(r) = &self.random {
            let extra = random::generate(r, seed, self, chain, ws)?;
            obstacles.extend(extra);
        }
        check_q_init_clear(&self.source, chain, &self.q_init, self.ground_z, &obstacles)?;
        Ok(super::World::new(self.clone(), seed, obstacles))
    }
}
