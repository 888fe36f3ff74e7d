//! The scene taken elsewhere (`twin scenarios --check … --json`, `--export-scene FILE.urdf` and
//! `FILE.xml`), by a round trip: the JSON is checked against the library's own obstacles, then
//! the URDF (read back with urdf-rs) and the MJCF (read back with a small XML reader) are
//! compared with the JSON, every shape, size and pose to 1e-9; the MJCF's arm is compared with
//! the built-in chain (joint limits, collision shapes, the forward kinematics at q = 0).

mod common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use common::twin;
use nalgebra::{Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde_json::Value;
use twin::robot::{Chain, Iso, JointVector, Shape};
use twin::world::{Motion, Primitive, Scenario};

const TOL: f64 = 1e-9;

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("scene-export-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The scenes of the round trip: (scenario as `--check` takes it, seed).
fn scenes() -> Vec<(String, u64)> {
    vec![
        ("cluttered".into(), 5),
        (
            common::fixture("scene_shapes.toml")
                .to_str()
                .unwrap()
                .to_string(),
            3,
        ),
        (
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("scenarios/heldout/shelf.toml")
                .to_str()
                .unwrap()
                .to_string(),
            0,
        ),
        ("dynamic".into(), 0),
    ]
}

/// `scenarios --check NAME --seed N --json [extra…]`: the JSON.
fn check_json(name: &str, seed: u64, extra: &[&str]) -> Value {
    let seed = seed.to_string();
    let mut args = vec!["scenarios", "--check", name, "--seed", &seed, "--json"];
    args.extend_from_slice(extra);
    let (code, out, err) = twin(&args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn v3(v: &Value) -> Vector3<f64> {
    Vector3::new(f(&v[0]), f(&v[1]), f(&v[2]))
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() <= TOL, "{what}: {a} vs {b}");
}

fn close_v(a: &Vector3<f64>, b: &Vector3<f64>, what: &str) {
    assert!((a - b).amax() <= TOL, "{what}: {a:?} vs {b:?}");
}

fn close_iso(a: &Iso, b: &Iso, what: &str) {
    close_v(
        &a.translation.vector,
        &b.translation.vector,
        &format!("{what} position"),
    );
    let d = (a.rotation.matrix() - b.rotation.matrix()).amax();
    assert!(d <= TOL, "{what} rotation differs by {d}");
}

/// A JSON pose (`position`, `quaternion_wxyz`), checked against its own `rpy`.
fn json_pose(v: &Value) -> Iso {
    let q = &v["quaternion_wxyz"];
    let uq =
        UnitQuaternion::from_quaternion(Quaternion::new(f(&q[0]), f(&q[1]), f(&q[2]), f(&q[3])));
    assert!(f(&q[0]) >= 0.0, "w ≥ 0: {v}");
    let iso = Iso::from_parts(
        Translation3::from(v3(&v["position"])),
        uq.to_rotation_matrix(),
    );
    let r = v3(&v["rpy"]);
    let from_rpy = Iso::from_parts(
        Translation3::from(v3(&v["position"])),
        Rotation3::from_euler_angles(r.x, r.y, r.z),
    );
    close_iso(&iso, &from_rpy, "quaternion vs rpy");
    iso
}

/// The JSON of `--check` is the library's scene: every obstacle, part, size, pose and motion.
#[test]
fn check_json_lists_every_shape_size_pose_and_motion() {
    for (name, seed) in scenes() {
        let v = check_json(&name, seed, &[]);
        let world = Scenario::resolve(&name)
            .unwrap()
            .instantiate(Some(seed))
            .unwrap();
        let obs = v["obstacles"].as_array().unwrap();
        assert_eq!(obs.len(), world.obstacles.len(), "{name}");
        for (j, o) in obs.iter().zip(&world.obstacles) {
            let what = format!("{name}/{}", o.name);
            assert_eq!(j["name"], o.name.as_str());
            assert_eq!(j["parts"], o.parts.len(), "{what}: the old key");
            assert_eq!(j["moving"], o.is_moving(), "{what}");
            close_iso(&json_pose(j), &o.pose, &what);
            match &o.motion {
                Motion::Static => assert_eq!(j["motion"]["kind"], "static"),
                Motion::Linear { velocity } => {
                    assert_eq!(j["motion"]["kind"], "linear");
                    close_v(&v3(&j["motion"]["velocity"]), velocity, &what);
                }
                Motion::BackAndForth { to, speed } => {
                    assert_eq!(j["motion"]["kind"], "back_and_forth");
                    close_v(&v3(&j["motion"]["to"]), to, &what);
                    close(f(&j["motion"]["speed"]), *speed, &what);
                }
            }
            let shapes = j["shapes"].as_array().unwrap();
            assert_eq!(shapes.len(), o.parts.len(), "{what}");
            for (k, (s, p)) in shapes.iter().zip(&o.parts).enumerate() {
                let what = format!("{what} part {k}");
                close_iso(&json_pose(s), &(o.pose * p.pose), &format!("{what} world"));
                close_iso(&json_pose(&s["local"]), &p.pose, &format!("{what} local"));
                match &p.primitive {
                    Primitive::Box { half_extents } => {
                        assert_eq!(s["shape"], "box");
                        close_v(&v3(&s["half_extents"]), half_extents, &what);
                    }
                    Primitive::Sphere { radius } => {
                        assert_eq!(s["shape"], "sphere");
                        close(f(&s["radius"]), *radius, &what);
                    }
                    Primitive::Cylinder {
                        radius,
                        half_length,
                    } => {
                        assert_eq!(s["shape"], "cylinder");
                        close(f(&s["radius"]), *radius, &what);
                        close(f(&s["half_length"]), *half_length, &what);
                    }
                }
            }
        }
        assert_eq!(f(&v["ground"]["z"]), world.scenario.ground_z);
        assert_eq!(v["ground"]["shape"], "plane");
    }
}

/// The shapes the fixture is for are all there: cylinders, spheres, boxes, compound obstacles,
/// rotated parts and both motions.
#[test]
fn the_fixture_holds_every_shape_and_motion() {
    let v = check_json(
        common::fixture("scene_shapes.toml").to_str().unwrap(),
        3,
        &[],
    );
    let obs = v["obstacles"].as_array().unwrap();
    let shapes: Vec<&str> = obs
        .iter()
        .flat_map(|o| o["shapes"].as_array().unwrap())
        .map(|s| s["shape"].as_str().unwrap())
        .collect();
    for s in ["box", "sphere", "cylinder"] {
        assert!(shapes.contains(&s), "{s}");
    }
    let kinds: Vec<&str> = obs
        .iter()
        .map(|o| o["motion"]["kind"].as_str().unwrap())
        .collect();
    for k in ["static", "linear", "back_and_forth"] {
        assert!(kinds.contains(&k), "{k}");
    }
    let lamp = obs.iter().find(|o| o["name"] == "lamp").unwrap();
    let kinds: Vec<&str> = lamp["shapes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["shape"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["box", "cylinder", "sphere"], "a mixed compound");
}

/// A URDF `<origin>` as an isometry.
fn urdf_iso(p: &urdf_rs::Pose) -> Iso {
    twin::robot::urdf::pose_to_iso(p)
}

/// The URDF export read back with urdf-rs: a link per obstacle fixed to `world` at its pose,
/// a collision and a visual per part, with the JSON's shapes, sizes and poses; the ground box.
#[test]
fn the_urdf_export_round_trips() {
    let dir = scratch("urdf");
    for (i, (name, seed)) in scenes().into_iter().enumerate() {
        let file = dir.join(format!("scene{i}.urdf"));
        let v = check_json(&name, seed, &["--export-scene", file.to_str().unwrap()]);
        let robot = urdf_rs::read_file(&file).unwrap_or_else(|e| panic!("{name}: {e}"));
        let links: HashMap<&str, &urdf_rs::Link> =
            robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
        let joint_of: HashMap<&str, &urdf_rs::Joint> = robot
            .joints
            .iter()
            .map(|j| (j.child.link.as_str(), j))
            .collect();
        let obs = v["obstacles"].as_array().unwrap();
        assert_eq!(
            robot.links.len(),
            obs.len() + 2,
            "{name}: world, ground, obstacles"
        );
        for o in obs {
            let oname = o["name"].as_str().unwrap();
            let what = format!("{name}/{oname}");
            let link = links[oname];
            let joint = joint_of[oname];
            assert_eq!(joint.joint_type, urdf_rs::JointType::Fixed);
            assert_eq!(joint.parent.link, "world");
            let frame = urdf_iso(&joint.origin);
            close_iso(&frame, &json_pose(o), &what);
            let shapes = o["shapes"].as_array().unwrap();
            assert_eq!(link.collision.len(), shapes.len(), "{what}");
            assert_eq!(link.visual.len(), shapes.len(), "{what}");
            for (k, s) in shapes.iter().enumerate() {
                let c = &link.collision[k];
                let vis = &link.visual[k];
                let what = format!("{what} part {k}");
                close_iso(&(frame * urdf_iso(&c.origin)), &json_pose(s), &what);
                close_iso(&urdf_iso(&c.origin), &json_pose(&s["local"]), &what);
                close_iso(&urdf_iso(&vis.origin), &urdf_iso(&c.origin), &what);
                assert_eq!(
                    format!("{:?}", vis.geometry),
                    format!("{:?}", c.geometry),
                    "{what}: visual = collision"
                );
                match (&c.geometry, s["shape"].as_str().unwrap()) {
                    (urdf_rs::Geometry::Box { size }, "box") => close_v(
                        &(Vector3::from(size.0) / 2.0),
                        &v3(&s["half_extents"]),
                        &what,
                    ),
                    (urdf_rs::Geometry::Sphere { radius }, "sphere") => {
                        close(*radius, f(&s["radius"]), &what)
                    }
                    (urdf_rs::Geometry::Cylinder { radius, length }, "cylinder") => {
                        close(*radius, f(&s["radius"]), &what);
                        close(length / 2.0, f(&s["half_length"]), &what);
                    }
                    (g, s) => panic!("{what}: {g:?} for a {s}"),
                }
            }
        }
        // The ground: a box whose top face is z = ground_z.
        let g = &v["ground"];
        let ground = links["ground"];
        let frame = urdf_iso(&joint_of["ground"].origin);
        let c = &ground.collision[0];
        let urdf_rs::Geometry::Box { size } = &c.geometry else {
            panic!("{name}: the ground is a box");
        };
        let half = Vector3::from(size.0) / 2.0;
        close_v(&half, &v3(&g["box"]["half_extents"]), &name);
        let center = (frame * urdf_iso(&c.origin)).translation.vector;
        close_v(&center, &v3(&g["box"]["position"]), &name);
        close(center.z + half.z, f(&g["z"]), &format!("{name}: top face"));
    }
}

/// An XML element: its name, attributes and children, in document order.
#[derive(Debug)]
struct El {
    name: String,
    attrs: HashMap<String, String>,
    children: Vec<El>,
}

impl El {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs.get(k).map(String::as_str)
    }

    fn kids<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a El> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }

    fn nums(&self, k: &str) -> Vec<f64> {
        self.attr(k)
            .unwrap_or_else(|| panic!("<{}> has no {k}", self.name))
            .split_whitespace()
            .map(|x| x.parse().unwrap())
            .collect()
    }

    /// MJCF `pos` and `quat` (w x y z; identity where absent).
    fn pose(&self) -> Iso {
        let p = self.attr("pos").map_or(vec![0.0; 3], |_| self.nums("pos"));
        let q = self
            .attr("quat")
            .map_or(vec![1.0, 0.0, 0.0, 0.0], |_| self.nums("quat"));
        Iso::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
                .to_rotation_matrix(),
        )
    }
}

/// Parses XML text into its root element (comments, declarations and text skipped).
fn parse_xml(text: &str) -> El {
    use quick_xml::events::{BytesStart, Event};
    let el = |e: &BytesStart| El {
        name: String::from_utf8(e.name().as_ref().to_vec()).unwrap(),
        attrs: e
            .attributes()
            .map(|a| {
                let a = a.unwrap();
                (
                    String::from_utf8(a.key.as_ref().to_vec()).unwrap(),
                    a.unescape_value().unwrap().into_owned(),
                )
            })
            .collect(),
        children: Vec::new(),
    };
    let mut reader = quick_xml::Reader::from_str(text);
    let mut stack: Vec<El> = vec![El {
        name: "#document".into(),
        attrs: HashMap::new(),
        children: Vec::new(),
    }];
    loop {
        match reader.read_event().unwrap() {
            Event::Start(e) => stack.push(el(&e)),
            Event::Empty(e) => {
                let child = el(&e);
                stack.last_mut().unwrap().children.push(child);
            }
            Event::End(_) => {
                let done = stack.pop().unwrap();
                stack.last_mut().unwrap().children.push(done);
            }
            Event::Eof => break,
            _ => {}
        }
    }
    let mut doc = stack.pop().unwrap();
    assert!(stack.is_empty(), "unbalanced XML");
    assert_eq!(doc.children.len(), 1, "one root element");
    doc.children.pop().unwrap()
}

/// The MJCF export read back: each obstacle a body at its pose (`mocap` when it moves) with a
/// geom per part, the JSON's shapes, sizes and poses; the ground plane; the target site; the
/// q_init keyframe; and the arm as the built-in chain.
#[test]
fn the_mjcf_export_round_trips() {
    let dir = scratch("mjcf");
    for (i, (name, seed)) in scenes().into_iter().enumerate() {
        let file = dir.join(format!("scene{i}.xml"));
        let v = check_json(&name, seed, &["--export-scene", file.to_str().unwrap()]);
        let root = parse_xml(&std::fs::read_to_string(&file).unwrap());
        assert_eq!(root.name, "mujoco");
        let wb = root.kids("worldbody").next().unwrap();
        let bodies: HashMap<&str, &El> = wb
            .kids("body")
            .map(|b| (b.attr("name").unwrap(), b))
            .collect();
        let obs = v["obstacles"].as_array().unwrap();
        assert_eq!(
            bodies.len(),
            obs.len() + 1,
            "{name}: the arm's base and the obstacles"
        );
        for o in obs {
            let oname = o["name"].as_str().unwrap();
            let what = format!("{name}/{oname}");
            let b = bodies[oname];
            assert_eq!(b.kids("joint").count(), 0, "{what}: static");
            assert_eq!(
                b.attr("mocap") == Some("true"),
                o["moving"].as_bool().unwrap(),
                "{what}: mocap marks a moving obstacle"
            );
            let frame = b.pose();
            close_iso(&frame, &json_pose(o), &what);
            let geoms: Vec<&El> = b.kids("geom").collect();
            let shapes = o["shapes"].as_array().unwrap();
            assert_eq!(geoms.len(), shapes.len(), "{what}");
            for (k, (g, s)) in geoms.iter().zip(shapes).enumerate() {
                let what = format!("{what} part {k}");
                close_iso(&(frame * g.pose()), &json_pose(s), &what);
                close_iso(&g.pose(), &json_pose(&s["local"]), &what);
                let size = g.nums("size");
                match (g.attr("type").unwrap(), s["shape"].as_str().unwrap()) {
                    ("box", "box") => close_v(
                        &Vector3::new(size[0], size[1], size[2]),
                        &v3(&s["half_extents"]),
                        &what,
                    ),
                    ("sphere", "sphere") => close(size[0], f(&s["radius"]), &what),
                    ("cylinder", "cylinder") => {
                        close(size[0], f(&s["radius"]), &what);
                        close(size[1], f(&s["half_length"]), &what);
                    }
                    (t, s) => panic!("{what}: {t} for a {s}"),
                }
            }
        }
        let plane = wb
            .kids("geom")
            .find(|g| g.attr("type") == Some("plane"))
            .expect("a ground plane");
        close(plane.nums("pos")[2], f(&v["ground"]["z"]), &name);
        let target = wb.kids("site").find(|s| s.attr("name") == Some("target"));
        let t = target.expect("a target site").nums("pos");
        close_v(&Vector3::new(t[0], t[1], t[2]), &v3(&v["target"]), &name);
        let key = root
            .kids("keyframe")
            .next()
            .unwrap()
            .kids("key")
            .next()
            .unwrap();
        let q = key.nums("qpos");
        let q_init: Vec<f64> = v["q_init"].as_array().unwrap().iter().map(f).collect();
        assert_eq!(q, q_init, "{name}: the q_init keyframe");
        check_arm(bodies["base_link"], &name);
    }
}

/// The arm of the MJCF: the built-in chain's bodies nested from `base_link`, six hinge joints
/// with the URDF's axes and limits, each body's collision primitives, and the forward
/// kinematics at q = 0 (bodies and the end-effector site) to 1e-9.
fn check_arm(base: &El, what: &str) {
    let chain = Chain::mycobot280();
    let fk = chain.fk(&JointVector::zeros());
    let mut body = base;
    let mut pose = base.pose();
    for (b, cb) in chain.bodies.iter().enumerate() {
        let what = format!("{what}: arm body {b} ({})", cb.name);
        assert_eq!(body.attr("name"), Some(cb.name.as_str()), "{what}");
        if b > 0 {
            pose *= body.pose();
            let joints: Vec<&El> = body.kids("joint").collect();
            assert_eq!(joints.len(), 1, "{what}");
            let j = &chain.joints[b - 1];
            assert_eq!(joints[0].attr("name"), Some(j.name.as_str()));
            assert_eq!(joints[0].attr("type"), Some("hinge"));
            let axis = joints[0].nums("axis");
            close_v(&Vector3::new(axis[0], axis[1], axis[2]), &j.axis, &what);
            assert_eq!(joints[0].nums("range"), [j.limits.lower, j.limits.upper]);
        } else {
            assert_eq!(body.kids("joint").count(), 0, "the base is welded");
        }
        close_iso(&pose, &fk.bodies[b], &what);
        let geoms: Vec<&El> = body.kids("geom").collect();
        assert_eq!(geoms.len(), cb.collisions.len(), "{what}");
        for (g, c) in geoms.iter().zip(&cb.collisions) {
            close_iso(&g.pose(), &c.pose, &what);
            let size = g.nums("size");
            match (&c.shape, g.attr("type").unwrap()) {
                (Shape::Box { half_extents }, "box") => close_v(
                    &Vector3::new(size[0], size[1], size[2]),
                    half_extents,
                    &what,
                ),
                (Shape::Sphere { radius }, "sphere") => close(size[0], *radius, &what),
                (
                    Shape::Cylinder {
                        radius,
                        half_length,
                    },
                    "cylinder",
                )
                | (
                    Shape::Capsule {
                        radius,
                        half_length,
                    },
                    "capsule",
                ) => {
                    close(size[0], *radius, &what);
                    close(size[1], *half_length, &what);
                }
                (s, t) => panic!("{what}: {t} for {s:?}"),
            }
        }
        if let Some(i) = &cb.inertial {
            let inl = body.kids("inertial").next().expect("an inertial");
            close(inl.nums("mass")[0], i.mass, &what);
        }
        match body.kids("body").next() {
            Some(next) => body = next,
            None => {
                assert_eq!(b, chain.bodies.len() - 1, "{what}: the chain ends early");
                let site = body.kids("site").next().expect("the end-effector site");
                assert_eq!(site.attr("name"), Some(chain.ee_link.as_str()));
                close_iso(&(pose * site.pose()), &(fk.bodies[b] * chain.tool), &what);
            }
        }
    }
}

/// `--export-scene` refuses a file it cannot write (exit 3, "cannot write", nothing left
/// behind), an extension it does not know (exit 2) and a use without `--check` (exit 2).
#[test]
fn export_scene_refuses_what_it_cannot_write() {
    let dir = scratch("refuse");
    let blocker = dir.join("file");
    std::fs::write(&blocker, "a file, not a folder").unwrap();
    let under_file = blocker.join("scene.urdf");
    let (code, out, err) = twin(&[
        "scenarios",
        "--check",
        "circle",
        "--export-scene",
        under_file.to_str().unwrap(),
    ]);
    assert_eq!(code, 3, "{err}");
    assert!(out.is_empty(), "{out}");
    assert!(err.contains("cannot write"), "{err}");
    let folder = dir.join("a_folder.urdf");
    std::fs::create_dir(&folder).unwrap();
    let (code, _, err) = twin(&[
        "scenarios",
        "--check",
        "circle",
        "--export-scene",
        folder.to_str().unwrap(),
    ]);
    assert_eq!(code, 3, "{err}");
    assert!(err.contains("cannot write"), "{err}");
    let obj = dir.join("scene.obj");
    let (code, _, err) = twin(&[
        "scenarios",
        "--check",
        "circle",
        "--export-scene",
        obj.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains(".urdf") && err.contains(".xml"), "{err}");
    assert!(!obj.exists());
    let (code, _, err) = twin(&["scenarios", "--export-scene", obj.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--check"), "{err}");
    // Nothing but what the test made: no temporaries.
    let mut left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["a_folder.urdf", "file"]);
    // A good export replaces an old file whole.
    let good = dir.join("scene.urdf");
    std::fs::write(&good, "old").unwrap();
    let (code, out, err) = twin(&[
        "scenarios",
        "--check",
        "circle",
        "--export-scene",
        good.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("wrote") && out.contains("URDF"), "{out}");
    assert!(urdf_rs::read_file(&good).is_ok());
}
