//! Loading a URDF into a [`Chain`]: parse with urdf-rs, validate every number, find the serial
//! path of six revolute joints, fold fixed joints into the moving bodies, and keep the primitive
//! geometry and mass of each body.
//!
//! The loader is general, not tuned to our own file: fixed joints anywhere (before joint 1, between
//! joints, after joint 6), origins with several rpy angles, arbitrary joint axes, unknown XML
//! elements (xacro leftovers), `velocity="0"` (read as "unspecified") and mesh geometry (kept as a
//! reference; kinematics do not need it). Side branches whose links hang from the chain by fixed
//! joints are merged into the body they hang from; side branches behind movable joints (a gripper's
//! fingers, say) are not part of the arm and are ignored.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Translation3, Unit, Vector3};

use super::chain::{Body, Chain, Inertial, Iso, Joint, JointLimits, Placed, Shape, N_JOINTS};
use crate::{Error, Result};

/// Reads and loads a URDF file.
pub fn load_file(path: &Path) -> Result<Chain> {
    let text = crate::input::read_text(path, crate::input::URDF_LIMIT, "a URDF file")?;
    load_str(&text, &path.display().to_string())
}

/// Loads a URDF from its text; `origin` names it in error messages.
pub fn load_str(text: &str, origin: &str) -> Result<Chain> {
    check_nesting(text).map_err(|message| Error::UrdfParse {
        origin: origin.to_string(),
        message,
    })?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| Error::UrdfParse {
        origin: origin.to_string(),
        message: one_line(&e.to_string()),
    })?;
    from_robot(&robot, origin)
}

/// Deepest nesting of XML elements a URDF may have. Real URDFs nest fewer than 10 deep
/// (robot > link > visual > geometry > mesh is 5); urdf-rs recurses per level and overflowed
/// the stack (exit 134) at 20 000.
pub const MAX_XML_DEPTH: usize = 64;

/// Refuses XML whose elements nest deeper than [`MAX_XML_DEPTH`], with the depth and the line
/// where the limit was first passed.
///
/// Hand-written because no crate puts a depth limit in front of urdf-rs: it parses the text into
/// a RustyXML tree (built, printed and dropped by recursion per level), prints it back and hands
/// that to serde-xml-rs, and none of the three takes a depth limit; a full XML parser run first
/// would be one more parser to trust. This one only counts tags: it skips comments, CDATA sections,
/// processing instructions and `<!DOCTYPE …>` (with its internal subset), reads quoted attribute
/// values whole (a `>` inside one ends nothing), and does not count self-closing tags. It
/// judges nothing else: malformed XML is urdf-rs's to refuse.
fn check_nesting(text: &str) -> std::result::Result<(), String> {
    let b = text.as_bytes();
    let (mut i, mut depth, mut deepest) = (0, 0usize, 0usize);
    let mut first_over: Option<usize> = None; // byte offset where the limit was first passed
    while let Some(k) = find(b, i, b"<") {
        let rest = &b[k..];
        i = if rest.starts_with(b"<!--") {
            find(b, k + 4, b"-->").map_or(b.len(), |e| e + 3)
        } else if rest.starts_with(b"<![CDATA[") {
            find(b, k + 9, b"]]>").map_or(b.len(), |e| e + 3)
        } else if rest.starts_with(b"<?") {
            find(b, k + 2, b"?>").map_or(b.len(), |e| e + 2)
        } else if rest.starts_with(b"<!") {
            declaration_end(b, k + 2)
        } else {
            let (end, self_closing) = tag_end(b, k + 1);
            if rest.starts_with(b"</") {
                depth = depth.saturating_sub(1);
            } else if !self_closing {
                depth += 1;
                deepest = deepest.max(depth);
                if depth > MAX_XML_DEPTH && first_over.is_none() {
                    first_over = Some(k);
                }
            }
            end
        };
    }
    match first_over {
        None => Ok(()),
        Some(at) => Err(format!(
            "XML elements nest {deepest} deep (line {}), more than the {MAX_XML_DEPTH} levels the loader takes",
            b[..at].iter().filter(|&&c| c == b'\n').count() + 1
        )),
    }
}

/// Offset of the first `pat` in `b` at or after `from`.
fn find(b: &[u8], from: usize, pat: &[u8]) -> Option<usize> {
    b.get(from..)?
        .windows(pat.len())
        .position(|w| w == pat)
        .map(|p| p + from)
}

/// Offset just past the `>` that ends the tag whose name starts at `from`, skipping quoted
/// attribute values, and whether the tag closes itself (`/>`).
fn tag_end(b: &[u8], from: usize) -> (usize, bool) {
    let mut quote: Option<u8> = None;
    for (k, &c) in b.iter().enumerate().skip(from) {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == b'"' || c == b'\'' => quote = Some(c),
            None if c == b'>' => return (k + 1, k > from && b[k - 1] == b'/'),
            None => {}
        }
    }
    (b.len(), false)
}

/// Offset just past the `>` that ends a declaration (`<!DOCTYPE …>`, `<!ELEMENT …>`) whose body
/// starts at `from`: quoted strings and comments are skipped, and a `>` inside the `[…]` internal
/// subset ends only the markup declaration around it.
fn declaration_end(b: &[u8], from: usize) -> usize {
    let (mut k, mut brackets, mut quote) = (from, 0usize, None::<u8>);
    while k < b.len() {
        let c = b[k];
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if b[k..].starts_with(b"<!--") => {
                k = find(b, k + 4, b"-->").map_or(b.len(), |e| e + 3);
                continue;
            }
            None if c == b'"' || c == b'\'' => quote = Some(c),
            None if c == b'[' => brackets += 1,
            None if c == b']' => brackets = brackets.saturating_sub(1),
            None if c == b'>' && brackets == 0 => return k + 1,
            None => {}
        }
        k += 1;
    }
    b.len()
}

/// urdf-rs's message on one plain line: runs of white space as one space, other control
/// characters escaped.
fn one_line(s: &str) -> String {
    crate::error::plain(&s.split_whitespace().collect::<Vec<_>>().join(" "))
}

/// Builds the chain from a parsed URDF.
pub fn from_robot(robot: &urdf_rs::Robot, origin: &str) -> Result<Chain> {
    let fail = |message: String| Error::Chain {
        origin: origin.to_string(),
        message: crate::error::plain(&message),
    };
    let links = index_links(robot).map_err(fail)?;
    let tree = collect_joints(robot, &links).map_err(fail)?;
    let root = root_link(robot, &tree.parent_of).map_err(fail)?;
    let best = arm_path(robot, root, &tree.children).map_err(fail)?;
    let arm = walk_arm(robot, &best, root).map_err(fail)?;
    let bodies = merge_bodies(robot, &links, &tree.children, &arm.body_links).map_err(fail)?;
    Ok(Chain {
        name: robot.name.clone(),
        origin: origin.to_string(),
        joints: arm.joints,
        bodies,
        tool: arm.tool,
        ee_link: arm.ee_link.to_string(),
    })
}

type Links<'a> = HashMap<&'a str, &'a urdf_rs::Link>;

/// The links by name: at least one, no name twice.
fn index_links(robot: &urdf_rs::Robot) -> std::result::Result<Links<'_>, String> {
    let links: Links = robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    if links.len() != robot.links.len() {
        return Err("two links share a name".into());
    }
    if robot.links.is_empty() {
        return Err("the URDF has no links".into());
    }
    Ok(links)
}

/// The kinematic tree: the parent joint of each link and the children joints of each link (in
/// file order).
struct JointTree<'a> {
    parent_of: HashMap<&'a str, usize>,
    children: HashMap<&'a str, Vec<usize>>,
}

/// Collects the joint tree, checking every joint in file order: known links, one parent joint
/// per link, valid numbers.
fn collect_joints<'a>(
    robot: &'a urdf_rs::Robot,
    links: &Links,
) -> std::result::Result<JointTree<'a>, String> {
    let mut parent_of: HashMap<&str, usize> = HashMap::new();
    let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
    for (ji, j) in robot.joints.iter().enumerate() {
        for l in [&j.parent.link, &j.child.link] {
            if !links.contains_key(l.as_str()) {
                return Err(format!(
                    "joint '{}' refers to an unknown link '{}'",
                    j.name, l
                ));
            }
        }
        if parent_of.insert(j.child.link.as_str(), ji).is_some() {
            return Err(format!(
                "link '{}' is the child of more than one joint",
                j.child.link
            ));
        }
        children.entry(j.parent.link.as_str()).or_default().push(ji);
        validate_joint(j).map_err(|m| format!("joint '{}': {m}", j.name))?;
    }
    Ok(JointTree {
        parent_of,
        children,
    })
}

/// The one link that is no joint's child.
fn root_link<'a>(
    robot: &'a urdf_rs::Robot,
    parent_of: &HashMap<&str, usize>,
) -> std::result::Result<&'a str, String> {
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !parent_of.contains_key(n))
        .collect();
    match roots.as_slice() {
        [r] => Ok(*r),
        [] => Err("the joints form a cycle: no root link".into()),
        many => Err(format!(
            "the URDF has {} root links ({}), expected one tree",
            many.len(),
            many.join(", ")
        )),
    }
}

/// The root-to-leaf path (joint indices) with the most revolute joints, which must be at least
/// [`N_JOINTS`].
fn arm_path(
    robot: &urdf_rs::Robot,
    root: &str,
    children: &HashMap<&str, Vec<usize>>,
) -> std::result::Result<Vec<usize>, String> {
    // All root-to-leaf paths, as lists of joint indices. Single parent per link + one root means
    // a tree, but guard the depth against a cycle that is not connected to the root.
    let mut paths: Vec<Vec<usize>> = Vec::new();
    let mut stack: Vec<(&str, Vec<usize>)> = vec![(root, Vec::new())];
    while let Some((link, path)) = stack.pop() {
        if path.len() > robot.joints.len() {
            return Err("the joints form a cycle".into());
        }
        match children.get(link) {
            Some(js) if !js.is_empty() => {
                for &ji in js.iter().rev() {
                    let mut p = path.clone();
                    p.push(ji);
                    stack.push((robot.joints[ji].child.link.as_str(), p));
                }
            }
            _ => paths.push(path),
        }
    }
    let is_rev = |ji: usize| {
        matches!(
            robot.joints[ji].joint_type,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
        )
    };
    let best = paths
        .iter()
        .max_by_key(|p| p.iter().filter(|&&ji| is_rev(ji)).count())
        .ok_or("the link tree has no chain from its root")?;
    let n_rev = best.iter().filter(|&&ji| is_rev(ji)).count();
    if n_rev < N_JOINTS {
        return Err(format!(
            "the longest chain has {n_rev} revolute joints, the twin needs exactly {N_JOINTS}"
        ));
    }
    Ok(best.clone())
}

/// The arm along its path: the six joints, the tool transform, the link of each body (the root,
/// then each joint's child) and the end-effector link.
struct Arm<'a> {
    joints: [Joint; N_JOINTS],
    tool: Iso,
    body_links: Vec<&'a str>,
    ee_link: &'a str,
}

/// Walks the path: fixed joints compose into the next joint's origin; the 6 revolute joints
/// become the chain; after joint 6, fixed joints form the tool transform.
fn walk_arm<'a>(
    robot: &'a urdf_rs::Robot,
    best: &[usize],
    root: &'a str,
) -> std::result::Result<Arm<'a>, String> {
    let mut acc = Iso::identity(); // pose of the current link in the current body frame
    let mut joints: Vec<Joint> = Vec::with_capacity(N_JOINTS);
    let mut body_links: Vec<&str> = vec![root];
    let mut ee_link = root;
    for &ji in best {
        let j = &robot.joints[ji];
        let o = pose_to_iso(&j.origin);
        match j.joint_type {
            urdf_rs::JointType::Fixed => {
                acc *= o;
                ee_link = j.child.link.as_str();
            }
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                if joints.len() == N_JOINTS {
                    return Err(format!(
                        "more than {N_JOINTS} revolute joints in the chain (joint '{}' is the {}th)",
                        j.name,
                        N_JOINTS + 1
                    ));
                }
                joints.push(chain_joint(j, acc * o));
                acc = Iso::identity();
                body_links.push(j.child.link.as_str());
                ee_link = j.child.link.as_str();
            }
            _ => {
                if joints.len() < N_JOINTS {
                    return Err(format!(
                        "joint '{}' is of type {:?}: only revolute, continuous and fixed joints are supported",
                        j.name, j.joint_type
                    ));
                }
                break; // a movable joint after the arm (e.g. a gripper): not part of the arm
            }
        }
    }
    let tool = acc;
    let joints: [Joint; N_JOINTS] = joints
        .try_into()
        .map_err(|_| String::from("internal: wrong number of joints"))?;
    Ok(Arm {
        joints,
        tool,
        body_links,
        ee_link,
    })
}

/// A revolute or continuous URDF joint as a chain joint at `origin` (in its body's frame);
/// continuous joints get infinite limits, a zero velocity or effort limit reads as none.
fn chain_joint(j: &urdf_rs::Joint, origin: Iso) -> Joint {
    let axis = Vector3::from(j.axis.xyz.0);
    let continuous = j.joint_type == urdf_rs::JointType::Continuous;
    Joint {
        name: j.name.clone(),
        origin,
        axis: Unit::new_normalize(axis),
        limits: JointLimits {
            lower: if continuous {
                f64::NEG_INFINITY
            } else {
                j.limit.lower
            },
            upper: if continuous {
                f64::INFINITY
            } else {
                j.limit.upper
            },
            velocity: (j.limit.velocity > 0.0).then_some(j.limit.velocity),
            effort: (j.limit.effort > 0.0).then_some(j.limit.effort),
        },
        damping: j.dynamics.as_ref().map_or(0.0, |d| d.damping),
        friction: j.dynamics.as_ref().map_or(0.0, |d| d.friction),
    }
}

/// The bodies: each chain body link plus everything hanging from it by fixed joints only, with
/// their geometry, colours and mass merged.
fn merge_bodies(
    robot: &urdf_rs::Robot,
    links: &Links,
    children: &HashMap<&str, Vec<usize>>,
    body_links: &[&str],
) -> std::result::Result<[Body; N_JOINTS + 1], String> {
    let materials: HashMap<&str, [f64; 4]> = robot
        .materials
        .iter()
        .filter_map(|m| m.color.as_ref().map(|c| (m.name.as_str(), c.rgba.0)))
        .collect();
    let mut bodies: Vec<Body> = Vec::with_capacity(N_JOINTS + 1);
    for &bl in body_links {
        let mut body = Body {
            name: bl.to_string(),
            ..Body::default()
        };
        let mut stack: Vec<(&str, Iso)> = vec![(bl, Iso::identity())];
        while let Some((ln, pose)) = stack.pop() {
            let link = links[ln];
            if ln != bl {
                body.merged.push(ln.to_string());
            }
            add_link(&mut body, link, &pose, &materials)
                .map_err(|m| format!("link '{ln}': {m}"))?;
            for &ji in children.get(ln).map(|v| v.as_slice()).unwrap_or(&[]) {
                let j = &robot.joints[ji];
                if j.joint_type == urdf_rs::JointType::Fixed {
                    stack.push((j.child.link.as_str(), pose * pose_to_iso(&j.origin)));
                }
            }
        }
        bodies.push(body);
    }
    bodies
        .try_into()
        .map_err(|_| String::from("internal: wrong number of bodies"))
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn validate_joint(j: &urdf_rs::Joint) -> std::result::Result<(), String> {
    if !finite3(&j.origin.xyz.0) || !finite3(&j.origin.rpy.0) {
        return Err("origin has a non-finite number".into());
    }
    let movable = !matches!(j.joint_type, urdf_rs::JointType::Fixed);
    if movable {
        let a = Vector3::from(j.axis.xyz.0);
        if !finite3(&j.axis.xyz.0) || a.norm() < 1e-9 {
            return Err(format!("axis {:?} is not a direction", j.axis.xyz.0));
        }
    }
    if j.joint_type == urdf_rs::JointType::Revolute {
        let l = &j.limit;
        if !l.lower.is_finite() || !l.upper.is_finite() {
            return Err("revolute joint needs finite lower and upper limits".into());
        }
        if l.lower > l.upper {
            return Err(format!(
                "lower limit {} is above upper limit {}",
                l.lower, l.upper
            ));
        }
        if l.velocity.is_nan() || l.velocity < 0.0 || l.effort.is_nan() || l.effort < 0.0 {
            return Err(format!(
                "velocity {} and effort {} limits must be numbers ≥ 0",
                l.velocity, l.effort
            ));
        }
    }
    Ok(())
}

/// URDF `<origin xyz rpy>`: R = Rz(yaw) Ry(pitch) Rx(roll), then the translation.
pub fn pose_to_iso(p: &urdf_rs::Pose) -> Iso {
    let [r, pi, y] = p.rpy.0;
    Iso::from_parts(
        Translation3::from(Vector3::from(p.xyz.0)),
        Rotation3::from_euler_angles(r, pi, y),
    )
}

fn shape_of(g: &urdf_rs::Geometry) -> std::result::Result<Shape, String> {
    let pos = |name: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(format!("{name} {v} must be a positive number"))
        }
    };
    Ok(match g {
        urdf_rs::Geometry::Box { size } => Shape::Box {
            half_extents: Vector3::new(
                pos("box size x", size[0])?,
                pos("box size y", size[1])?,
                pos("box size z", size[2])?,
            ) / 2.0,
        },
        urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
            radius: pos("cylinder radius", *radius)?,
            half_length: pos("cylinder length", *length)? / 2.0,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
            radius: pos("capsule radius", *radius)?,
            half_length: pos("capsule length", *length)? / 2.0,
        },
        urdf_rs::Geometry::Sphere { radius } => Shape::Sphere {
            radius: pos("sphere radius", *radius)?,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => Shape::Mesh {
            filename: filename.clone(),
            scale: scale.map_or(Vector3::repeat(1.0), |s| Vector3::from(s.0)),
        },
    })
}

fn add_link(
    body: &mut Body,
    link: &urdf_rs::Link,
    pose: &Iso,
    materials: &HashMap<&str, [f64; 4]>,
) -> std::result::Result<(), String> {
    for c in &link.collision {
        if !finite3(&c.origin.xyz.0) || !finite3(&c.origin.rpy.0) {
            return Err("collision origin has a non-finite number".into());
        }
        body.collisions.push(Placed {
            pose: pose * pose_to_iso(&c.origin),
            shape: shape_of(&c.geometry).map_err(|m| format!("collision: {m}"))?,
            rgba: None,
        });
    }
    for v in &link.visual {
        if !finite3(&v.origin.xyz.0) || !finite3(&v.origin.rpy.0) {
            return Err("visual origin has a non-finite number".into());
        }
        let rgba = v.material.as_ref().and_then(|m| {
            m.color
                .as_ref()
                .map(|c| c.rgba.0)
                .or_else(|| materials.get(m.name.as_str()).copied())
        });
        body.visuals.push(Placed {
            pose: pose * pose_to_iso(&v.origin),
            shape: shape_of(&v.geometry).map_err(|m| format!("visual: {m}"))?,
            rgba,
        });
    }
    let inl = &link.inertial;
    let m = inl.mass.value;
    if !m.is_finite() || m < 0.0 {
        return Err(format!("mass {m} must be a number ≥ 0"));
    }
    if m > 0.0 {
        let i = &inl.inertia;
        let t = Matrix3::new(
            i.ixx, i.ixy, i.ixz, //
            i.ixy, i.iyy, i.iyz, //
            i.ixz, i.iyz, i.izz,
        );
        if t.iter().any(|x| !x.is_finite()) || i.ixx < 0.0 || i.iyy < 0.0 || i.izz < 0.0 {
            return Err("inertia tensor has a non-finite or negative diagonal entry".into());
        }
        let local = Inertial {
            mass: m,
            com: Vector3::zeros(),
            inertia: t,
        };
        let placed = local.transformed(&(pose * pose_to_iso(&inl.origin)));
        body.inertial = Some(match &body.inertial {
            Some(prev) => prev.combine(&placed),
            None => placed,
        });
    }
    Ok(())
}
