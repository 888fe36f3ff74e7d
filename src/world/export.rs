//! The resolved scene of a scenario and seed, taken elsewhere: every obstacle's shape, size, pose
//! and motion as JSON (`twin scenarios --check … --json`), and the scene written as a URDF or as
//! an MJCF model with the arm (`--export-scene FILE.urdf|FILE.xml`), so that another engine
//! (MuJoCo, Drake, Gazebo, FCL) can rebuild it without the random generator.
//!
//! Conventions, the same in the three outputs:
//! * poses are in the world (robot base) frame, at t = 0: a `position` [m], a unit quaternion
//!   `quaternion_wxyz` (w first, w ≥ 0, as MJCF writes it) and URDF roll-pitch-yaw `rpy` [rad]
//!   (R = Rz(yaw)·Ry(pitch)·Rx(roll)) of the same rotation;
//! * a box is given by its half extents, a sphere by its radius, a cylinder by its radius and
//!   half length along its local z axis (URDF and MJCF write a box's full size and a cylinder's
//!   full length where their formats ask for it);
//! * the ground is the plane z = `ground_z`; formats without a plane (URDF) get a thin box whose
//!   top face is that plane, [`ground_box`].
//!
//! Numbers are written with Rust's shortest round-trip formatting, so a reader gets back the
//! very `f64` the twin holds.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use serde_json::{json, Value};

use super::obstacle::{Motion, Obstacle, Primitive};
use super::World;
use crate::robot::{Chain, Iso, Shape};
use crate::{Error, Result};

/// Thickness of the box that stands for the ground in a URDF [m].
pub const GROUND_THICKNESS: f64 = 0.01;

/// Smallest half side of the ground box and the MJCF ground plane [m] (the arm reaches 0.45 m).
pub const GROUND_MIN_HALF_SIDE: f64 = 1.0;

/// The formats `--export-scene` writes, chosen by the file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SceneFormat {
    /// `.urdf`: the obstacles and the ground, each a link fixed to `world`.
    Urdf,
    /// `.xml` (or `.mjcf`): an MJCF model with the arm, the obstacles and the ground plane.
    Mjcf,
}

impl SceneFormat {
    /// `URDF` or `MJCF`.
    pub fn name(&self) -> &'static str {
        match self {
            SceneFormat::Urdf => "URDF",
            SceneFormat::Mjcf => "MJCF",
        }
    }

    /// The format of `path` by its extension (case-insensitive); another is bad input.
    pub fn of(path: &Path) -> Result<SceneFormat> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("urdf") => Ok(SceneFormat::Urdf),
            Some("xml") | Some("mjcf") => Ok(SceneFormat::Mjcf),
            _ => Err(Error::invalid(
                "--export-scene",
                format!(
                    "'{}' must end in .urdf (URDF) or .xml (MJCF, with the arm)",
                    crate::error::plain(&path.display().to_string())
                ),
            )),
        }
    }
}

/// A pose as the three outputs write it: position, quaternion (w, x, y, z) with w ≥ 0, and
/// URDF roll-pitch-yaw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseParts {
    /// Position [m].
    pub position: [f64; 3],
    /// Unit quaternion, w first, w ≥ 0.
    pub quaternion_wxyz: [f64; 4],
    /// Roll, pitch, yaw [rad]: R = Rz(yaw)·Ry(pitch)·Rx(roll).
    pub rpy: [f64; 3],
}

impl PoseParts {
    /// The parts of `iso`.
    pub fn of(iso: &Iso) -> PoseParts {
        let t = iso.translation.vector;
        let q = UnitQuaternion::from_rotation_matrix(&iso.rotation);
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        let (r, p, y) = iso.rotation.euler_angles();
        // `+ 0.0` turns −0 into 0.
        PoseParts {
            position: [t.x + 0.0, t.y + 0.0, t.z + 0.0],
            quaternion_wxyz: [s * q.w + 0.0, s * q.i + 0.0, s * q.j + 0.0, s * q.k + 0.0],
            rpy: [r + 0.0, p + 0.0, y + 0.0],
        }
    }

    /// As JSON members `position`, `quaternion_wxyz`, `rpy`.
    pub fn json(&self) -> Value {
        json!({
            "position": self.position,
            "quaternion_wxyz": self.quaternion_wxyz,
            "rpy": self.rpy,
        })
    }
}

/// A primitive's JSON: `shape` and its sizes (`half_extents`, `radius`, `half_length`).
pub fn primitive_json(p: &Primitive) -> Value {
    match p {
        Primitive::Box { half_extents } => json!({
            "shape": "box",
            "half_extents": half_extents.as_slice(),
        }),
        Primitive::Sphere { radius } => json!({ "shape": "sphere", "radius": radius }),
        Primitive::Cylinder {
            radius,
            half_length,
        } => json!({
            "shape": "cylinder",
            "radius": radius,
            "half_length": half_length,
            "axis": "z",
        }),
    }
}

/// A motion's JSON: `kind` and its parameters as the scenario gives them.
pub fn motion_json(m: &Motion) -> Value {
    match m {
        Motion::Static => json!({ "kind": "static" }),
        Motion::Linear { velocity } => json!({
            "kind": "linear",
            "velocity": velocity.as_slice(),
        }),
        Motion::BackAndForth { to, speed } => json!({
            "kind": "back_and_forth",
            "to": to.as_slice(),
            "speed": speed,
        }),
    }
}

/// One obstacle's JSON: `name`, `position`, `parts` (the count), `moving` (the keys `--check
/// --json` always had), its frame's `quaternion_wxyz` and `rpy`, its `motion`, and `shapes`:
/// each part's primitive and sizes with its world pose at t = 0 (`position`,
/// `quaternion_wxyz`, `rpy`) and its pose in the obstacle frame (`local`).
pub fn obstacle_json(o: &Obstacle) -> Value {
    let frame = PoseParts::of(&o.pose);
    let shapes: Vec<Value> = o
        .parts
        .iter()
        .map(|part| {
            let mut v = primitive_json(&part.primitive);
            let world = PoseParts::of(&(o.pose * part.pose));
            merge(&mut v, world.json());
            v["local"] = PoseParts::of(&part.pose).json();
            v
        })
        .collect();
    json!({
        "name": o.name,
        "position": frame.position,
        "quaternion_wxyz": frame.quaternion_wxyz,
        "rpy": frame.rpy,
        "parts": o.parts.len(),
        "moving": o.is_moving(),
        "motion": motion_json(&o.motion),
        "shapes": shapes,
    })
}

/// Adds the members of the object `from` to the object `into`.
fn merge(into: &mut Value, from: Value) {
    if let (Some(a), Value::Object(b)) = (into.as_object_mut(), from) {
        a.extend(b);
    }
}

/// The box that stands for the ground in a URDF: half extents and centre [m]. Its top face is
/// the plane z = `ground_z`; it reaches at least [`GROUND_MIN_HALF_SIDE`] from the base and
/// 0.5 m past every obstacle part, in x and y.
pub fn ground_box(world: &World) -> (Vector3<f64>, Vector3<f64>) {
    let h = ground_half_side(world);
    let z = world.scenario.ground_z;
    (
        Vector3::new(h, h, GROUND_THICKNESS / 2.0),
        Vector3::new(0.0, 0.0, z - GROUND_THICKNESS / 2.0),
    )
}

/// Half side of the ground box and plane: [`GROUND_MIN_HALF_SIDE`], or more to reach 0.5 m past
/// every part, rounded up to 0.1 m.
fn ground_half_side(world: &World) -> f64 {
    let mut h = GROUND_MIN_HALF_SIDE;
    for o in &world.obstacles {
        for p in &o.parts {
            let c = (o.pose * p.pose).translation.vector;
            let r = p.primitive.bounding_radius() + 0.5;
            h = h.max(c.x.abs() + r).max(c.y.abs() + r);
        }
    }
    (h * 10.0).ceil() / 10.0
}

/// The ground's JSON: the plane (`z`, `normal`) and the box a URDF gets for it.
pub fn ground_json(world: &World) -> Value {
    let (half, center) = ground_box(world);
    json!({
        "shape": "plane",
        "z": world.scenario.ground_z,
        "normal": [0.0, 0.0, 1.0],
        "box": {
            "half_extents": half.as_slice(),
            "position": center.as_slice(),
        },
    })
}

/// Gives out names unique within one namespace: a wanted name, or it with `_` appended until
/// it is free.
#[derive(Default)]
struct Names(std::collections::HashSet<String>);

impl Names {
    /// Reserves `name` as it is (the obstacles' names, which are unique already).
    fn reserve(&mut self, name: &str) {
        self.0.insert(name.to_string());
    }

    /// `want`, or `want_`, `want__`, … : the first not taken; it is taken then.
    fn take(&mut self, want: &str) -> String {
        let mut n = want.to_string();
        while self.0.contains(&n) {
            n.push('_');
        }
        self.0.insert(n.clone());
        n
    }
}

/// Three numbers separated by spaces.
fn v3(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// An XML comment's text: `--` (which may not appear in a comment) becomes `- -`.
fn comment(s: &str) -> String {
    let mut t = s.replace("--", "- -");
    while t.contains("--") {
        t = t.replace("--", "- -");
    }
    if t.ends_with('-') {
        t.push(' ');
    }
    t
}

/// Text for an XML attribute value (names are ASCII letters, digits and `_-.`; this is a guard).
fn attr(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The motion in words, for the comments of the exports.
fn motion_words(m: &Motion) -> String {
    match m {
        Motion::Static => "static".into(),
        Motion::Linear { velocity } => {
            format!("linear velocity=\"{}\" m/s", v3(velocity.as_slice()))
        }
        Motion::BackAndForth { to, speed } => {
            format!(
                "back_and_forth to=\"{}\" m speed=\"{speed}\" m/s",
                v3(to.as_slice())
            )
        }
    }
}

/// The header comment of both exports.
fn header(world: &World, what: &str) -> String {
    comment(&format!(
        "{what} of scenario '{}' ({}), seed {}, written by twin {} (twin scenarios, with check and export-scene). Obstacle poses are at t = 0; a moving obstacle says how it moves in a comment before it. Ground: the plane z = {} m.",
        world.scenario.name,
        world.scenario.source,
        world.seed,
        env!("CARGO_PKG_VERSION"),
        world.scenario.ground_z
    ))
}

/// A URDF `<geometry>` of an obstacle primitive.
fn urdf_geometry(p: &Primitive) -> String {
    match p {
        Primitive::Box { half_extents } => {
            format!("<box size=\"{}\"/>", v3((half_extents * 2.0).as_slice()))
        }
        Primitive::Sphere { radius } => format!("<sphere radius=\"{radius}\"/>"),
        Primitive::Cylinder {
            radius,
            half_length,
        } => format!(
            "<cylinder radius=\"{radius}\" length=\"{}\"/>",
            half_length * 2.0
        ),
    }
}

/// A URDF `<origin>`.
fn urdf_origin(iso: &Iso) -> String {
    let p = PoseParts::of(iso);
    format!(
        "<origin xyz=\"{}\" rpy=\"{}\"/>",
        v3(&p.position),
        v3(&p.rpy)
    )
}

/// A link's `<collision>` and `<visual>` of one primitive at `pose` (in the link frame).
fn urdf_shape(out: &mut String, name: &str, pose: &Iso, geometry: &str, material: &str) {
    let o = urdf_origin(pose);
    let _ = writeln!(
        out,
        "    <collision name=\"{name}\">\n      {o}\n      <geometry>{geometry}</geometry>\n    </collision>"
    );
    let _ = writeln!(
        out,
        "    <visual name=\"{name}\">\n      {o}\n      <geometry>{geometry}</geometry>\n      <material name=\"{material}\"/>\n    </visual>"
    );
}

/// The scene as URDF: a `world` link; the ground a box link (top face at z = ground_z) and each
/// obstacle a link named as the obstacle, both fixed to `world` at their pose at t = 0, with a
/// collision and a visual per part (named `OBSTACLE_partJ`, J from 0, in the order of the JSON's
/// `shapes`). The links `world` and `ground` and the joints `NAME_joint` take a `_` more when an
/// obstacle has their name.
pub fn urdf(world: &World) -> String {
    let mut links = Names::default();
    let mut joints = Names::default();
    for o in &world.obstacles {
        links.reserve(&o.name);
    }
    let world_link = links.take("world");
    let ground_link = links.take("ground");
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(s, "<!-- {} -->", header(world, "Scene"));
    let _ = writeln!(
        s,
        "<robot name=\"{}\">",
        attr(&format!("scene_{}", world.scenario.name))
    );
    let _ = writeln!(
        s,
        "  <material name=\"obstacle\"><color rgba=\"0.85 0.45 0.2 1\"/></material>"
    );
    let _ = writeln!(
        s,
        "  <material name=\"ground\"><color rgba=\"0.6 0.6 0.6 1\"/></material>"
    );
    let _ = writeln!(s, "  <link name=\"{}\"/>", attr(&world_link));
    // The ground: its link frame on the plane, the box below it.
    let (half, _) = ground_box(world);
    let _ = writeln!(s, "  <link name=\"{}\">", attr(&ground_link));
    urdf_shape(
        &mut s,
        &attr(&ground_link),
        &Iso::translation(0.0, 0.0, -GROUND_THICKNESS / 2.0),
        &format!("<box size=\"{}\"/>", v3((half * 2.0).as_slice())),
        "ground",
    );
    let _ = writeln!(s, "  </link>");
    let gj = joints.take(&format!("{ground_link}_joint"));
    let _ = writeln!(
        s,
        "  <joint name=\"{}\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    {}\n  </joint>",
        attr(&gj),
        attr(&world_link),
        attr(&ground_link),
        urdf_origin(&Iso::translation(0.0, 0.0, world.scenario.ground_z))
    );
    for o in &world.obstacles {
        let name = attr(&o.name);
        if o.is_moving() {
            let _ = writeln!(
                s,
                "  <!-- {} -->",
                comment(&format!(
                    "'{}' moves ({}); fixed here at its pose at t = 0",
                    o.name,
                    motion_words(&o.motion)
                ))
            );
        }
        let _ = writeln!(s, "  <link name=\"{name}\">");
        for (j, part) in o.parts.iter().enumerate() {
            urdf_shape(
                &mut s,
                &format!("{name}_part{j}"),
                &part.pose,
                &urdf_geometry(&part.primitive),
                "obstacle",
            );
        }
        let _ = writeln!(s, "  </link>");
        let j = joints.take(&format!("{}_joint", o.name));
        let _ = writeln!(
            s,
            "  <joint name=\"{}\" type=\"fixed\">\n    <parent link=\"{}\"/>\n    <child link=\"{name}\"/>\n    {}\n  </joint>",
            attr(&j),
            attr(&world_link),
            urdf_origin(&o.pose)
        );
    }
    let _ = writeln!(s, "</robot>");
    s
}

/// MJCF `pos="…" quat="…"` of a pose.
fn mj_pose(iso: &Iso) -> String {
    let p = PoseParts::of(iso);
    format!(
        "pos=\"{}\" quat=\"{}\"",
        v3(&p.position),
        v3(&p.quaternion_wxyz)
    )
}

/// MJCF `type="…" size="…"` of an obstacle primitive.
fn mj_primitive(p: &Primitive) -> String {
    match p {
        Primitive::Box { half_extents } => {
            format!("type=\"box\" size=\"{}\"", v3(half_extents.as_slice()))
        }
        Primitive::Sphere { radius } => format!("type=\"sphere\" size=\"{radius}\""),
        Primitive::Cylinder {
            radius,
            half_length,
        } => format!("type=\"cylinder\" size=\"{radius} {half_length}\""),
    }
}

/// MJCF `type="…" size="…"` of an arm collision shape; None for a mesh (the twin has none).
fn mj_robot_shape(s: &Shape) -> Option<String> {
    Some(match s {
        Shape::Box { half_extents } => {
            format!("type=\"box\" size=\"{}\"", v3(half_extents.as_slice()))
        }
        Shape::Sphere { radius } => format!("type=\"sphere\" size=\"{radius}\""),
        Shape::Cylinder {
            radius,
            half_length,
        } => format!("type=\"cylinder\" size=\"{radius} {half_length}\""),
        Shape::Capsule {
            radius,
            half_length,
        } => format!("type=\"capsule\" size=\"{radius} {half_length}\""),
        Shape::Mesh { .. } => return None,
    })
}

/// The scene as MJCF (MuJoCo's XML), with the arm:
/// * the arm from `chain`: a body per URDF body (`base_link` welded to the world, then one
///   nested body per joint, at the joint's origin), each joint a `hinge` about its axis with
///   its position limits as `range`, its damping and its friction (`frictionloss`); each body
///   its inertial and its URDF collision primitives as geoms (`LINK_collisionK`); a site at the
///   end-effector frame (named as the URDF's end-effector link); a keyframe `q_init` with the
///   scenario's initial configuration;
/// * the ground: a plane at z = ground_z;
/// * the target: a site (no contact);
/// * each obstacle: a body named as the obstacle at its pose at t = 0 with no joint (static),
///   its parts as geoms (`OBSTACLE_partJ`); a moving one is a `mocap="true"` body (MuJoCo's
///   marker for a body the user moves) with its motion in a comment before it.
pub fn mjcf(world: &World, chain: &Chain) -> String {
    let mut bodies = Names::default();
    let mut geoms = Names::default();
    let mut sites = Names::default();
    for o in &world.obstacles {
        bodies.reserve(&o.name);
        for j in 0..o.parts.len() {
            geoms.reserve(&format!("{}_part{j}", o.name));
        }
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<!-- {} -->",
        header(world, "MJCF scene (arm and obstacles)")
    );
    let _ = writeln!(
        s,
        "<mujoco model=\"{}\">",
        attr(&format!("{}_{}", chain.name, world.scenario.name))
    );
    let _ = writeln!(s, "  <compiler angle=\"radian\" autolimits=\"true\"/>");
    let _ = writeln!(s, "  <option gravity=\"0 0 -9.81\"/>");
    let _ = writeln!(
        s,
        "  <visual><global offwidth=\"1280\" offheight=\"720\"/></visual>"
    );
    let _ = writeln!(s, "  <worldbody>");
    let _ = writeln!(
        s,
        "    <light name=\"top\" pos=\"0 0 2\" dir=\"0 0 -1\" directional=\"true\"/>"
    );
    let h = ground_half_side(world);
    let ground = geoms.take("ground");
    let _ = writeln!(
        s,
        "    <geom name=\"{}\" type=\"plane\" pos=\"0 0 {}\" size=\"{h} {h} 0.01\" rgba=\"0.6 0.6 0.6 1\"/>",
        attr(&ground),
        world.scenario.ground_z
    );
    let target = sites.take("target");
    let _ = writeln!(
        s,
        "    <site name=\"{}\" pos=\"{}\" size=\"0.008\" rgba=\"0.1 0.8 0.2 0.6\"/>",
        attr(&target),
        v3(world.scenario.target.as_slice())
    );
    arm_bodies(&mut s, chain, &mut bodies, &mut geoms, &mut sites);
    for o in &world.obstacles {
        let name = attr(&o.name);
        let mocap = if o.is_moving() {
            let _ = writeln!(
                s,
                "    <!-- {} -->",
                comment(&format!(
                    "'{}' moves ({}); a mocap body at its pose at t = 0: set data.mocap_pos to move it",
                    o.name,
                    motion_words(&o.motion)
                ))
            );
            " mocap=\"true\""
        } else {
            ""
        };
        let _ = writeln!(s, "    <body name=\"{name}\" {}{mocap}>", mj_pose(&o.pose));
        for (j, part) in o.parts.iter().enumerate() {
            let _ = writeln!(
                s,
                "      <geom name=\"{name}_part{j}\" {} {} rgba=\"0.85 0.45 0.2 1\"/>",
                mj_primitive(&part.primitive),
                mj_pose(&part.pose)
            );
        }
        let _ = writeln!(s, "    </body>");
    }
    let _ = writeln!(s, "  </worldbody>");
    let _ = writeln!(
        s,
        "  <keyframe>\n    <key name=\"q_init\" qpos=\"{}\"/>\n  </keyframe>",
        v3(world.scenario.q_init.as_slice())
    );
    let _ = writeln!(s, "</mujoco>");
    s
}

/// The arm's nested bodies into `s` (inside `<worldbody>`).
fn arm_bodies(
    s: &mut String,
    chain: &Chain,
    bodies: &mut Names,
    geoms: &mut Names,
    sites: &mut Names,
) {
    let n = chain.bodies.len();
    for (b, body) in chain.bodies.iter().enumerate() {
        let indent = "  ".repeat(b + 2);
        let name = attr(&bodies.take(&body.name));
        if b == 0 {
            let _ = writeln!(s, "{indent}<body name=\"{name}\">");
        } else {
            let j = &chain.joints[b - 1];
            let _ = writeln!(s, "{indent}<body name=\"{name}\" {}>", mj_pose(&j.origin));
            let range = if j.limits.lower.is_finite() && j.limits.upper.is_finite() {
                format!(" range=\"{} {}\"", j.limits.lower, j.limits.upper)
            } else {
                String::new()
            };
            let fmt_opt = |v: Option<f64>| v.map_or("none".to_string(), |x| format!("{x}"));
            let _ = writeln!(
                s,
                "{indent}  <!-- {} -->",
                comment(&format!(
                    "URDF limits of {}: velocity {} rad/s, effort {} N m",
                    j.name,
                    fmt_opt(j.limits.velocity),
                    fmt_opt(j.limits.effort)
                ))
            );
            let _ = writeln!(
                s,
                "{indent}  <joint name=\"{}\" type=\"hinge\" axis=\"{}\"{range} damping=\"{}\" frictionloss=\"{}\"/>",
                attr(&j.name),
                v3(j.axis.as_slice()),
                j.damping,
                j.friction
            );
        }
        if let Some(i) = &body.inertial {
            let m = &i.inertia;
            let _ = writeln!(
                s,
                "{indent}  <inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{} {} {} {} {} {}\"/>",
                v3(i.com.as_slice()),
                i.mass,
                m[(0, 0)],
                m[(1, 1)],
                m[(2, 2)],
                m[(0, 1)],
                m[(0, 2)],
                m[(1, 2)]
            );
        }
        for (k, c) in body.collisions.iter().enumerate() {
            match mj_robot_shape(&c.shape) {
                Some(t) => {
                    let g = attr(&geoms.take(&format!("{}_collision{k}", body.name)));
                    let _ = writeln!(
                        s,
                        "{indent}  <geom name=\"{g}\" {t} {} rgba=\"0.92 0.92 0.92 1\"/>",
                        mj_pose(&c.pose)
                    );
                }
                None => {
                    let _ = writeln!(
                        s,
                        "{indent}  <!-- collision {k} of {} is a mesh: not exported -->",
                        comment(&body.name)
                    );
                }
            }
        }
        if b + 1 == n {
            let site = attr(&sites.take(&chain.ee_link));
            let _ = writeln!(
                s,
                "{indent}  <site name=\"{site}\" {} size=\"0.005\"/>",
                mj_pose(&chain.tool)
            );
        }
    }
    for b in (0..n).rev() {
        let _ = writeln!(s, "{}</body>", "  ".repeat(b + 2));
    }
}

/// Writes the scene of `world` to `path` in the format its extension names ([`SceneFormat`]):
/// the extension and the file's folder are checked first (bad extension: exit 2; a folder that
/// cannot take it: "cannot write PATH", exit 3), then the text is written to a temporary file
/// beside it and renamed into place.
pub fn export_scene(world: &World, chain: &Chain, path: &Path) -> Result<SceneFormat> {
    let format = SceneFormat::of(path)?;
    crate::sim::record::prepare_output_file(path)?;
    let text = match format {
        SceneFormat::Urdf => urdf(world),
        SceneFormat::Mjcf => mjcf(world, chain),
    };
    crate::sim::record::write_file_atomic(path, text.as_bytes())?;
    Ok(format)
}
