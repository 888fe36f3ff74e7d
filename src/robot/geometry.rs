//! The arm's own geometry as Parry shapes: each body's URDF collision primitives
//! ([`ArmGeometry`]), and the one place where nalgebra meets Parry's glam types (`Pose` = glamx
//! `DPose3`, `Vector` = `DVec3`). This is the robot's knowledge of its own body: the world uses it
//! for the truth and the physics, the robot's side for self-collision and the sensor's
//! self-filter.

use nalgebra::{Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder, SharedShape};

use super::{Chain, Iso, Shape, N_JOINTS};
use crate::{Error, Result};

/// nalgebra vector → glam.
#[inline]
pub fn vec_to_glam(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// glam vector → nalgebra.
#[inline]
pub fn vec_from_glam(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// nalgebra isometry (rotation matrix) → Parry pose.
pub fn iso_to_pose(iso: &Iso) -> Pose {
    let q = UnitQuaternion::from_rotation_matrix(&iso.rotation);
    Pose::from_parts(
        vec_to_glam(&iso.translation.vector),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

/// Parry pose → nalgebra isometry (rotation matrix).
pub fn pose_to_iso(p: &Pose) -> Iso {
    let r = p.rotation;
    let q = UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z));
    Iso::from_parts(
        Translation3::from(vec_from_glam(p.translation)),
        q.to_rotation_matrix(),
    )
}

/// Rotation taking Parry's cylinder/capsule axis (local y) to URDF's (local z).
pub fn y_to_z() -> Iso {
    Iso::from_parts(
        Translation3::identity(),
        Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
    )
}

/// The Parry shape of a robot collision primitive and its pose correction; meshes are refused
/// (the twin's physics and truth need primitives).
pub fn robot_shape(s: &Shape, where_: &str) -> Result<(SharedShape, Iso, f64)> {
    Ok(match s {
        Shape::Box { half_extents } => (
            SharedShape::new(Cuboid::new(vec_to_glam(half_extents))),
            Iso::identity(),
            half_extents.norm(),
        ),
        Shape::Sphere { radius } => (
            SharedShape::new(Ball::new(*radius)),
            Iso::identity(),
            *radius,
        ),
        Shape::Cylinder {
            radius,
            half_length,
        } => (
            SharedShape::new(Cylinder::new(*half_length, *radius)),
            y_to_z(),
            radius.hypot(*half_length),
        ),
        Shape::Capsule {
            radius,
            half_length,
        } => (
            SharedShape::new(Capsule::new_y(*half_length, *radius)),
            y_to_z(),
            radius + half_length,
        ),
        Shape::Mesh { filename, .. } => {
            return Err(Error::Geometry(format!(
                "{where_}: mesh collision geometry '{filename}' is not supported by the physics twin (use primitives)"
            )))
        }
    })
}

/// One collision primitive of an arm body.
#[derive(Clone)]
pub struct ArmShape {
    /// Body index (0 = base, k = body moved by joint k).
    pub body: usize,
    /// The URDF collision primitive as a Parry shape.
    pub shape: SharedShape,
    /// Pose of the Parry shape in the body frame (pose correction included).
    pub local: Pose,
    /// Bounding radius about `local`'s origin.
    pub radius: f64,
}

/// The arm's collision geometry, body by body.
#[derive(Clone)]
pub struct ArmGeometry {
    /// Every collision primitive of the arm, grouped by body from the base outwards.
    pub shapes: Vec<ArmShape>,
}

impl ArmGeometry {
    /// Collision primitives of every body of `chain` (meshes refused).
    pub fn new(chain: &Chain) -> Result<ArmGeometry> {
        let mut shapes = Vec::new();
        for (b, body) in chain.bodies.iter().enumerate() {
            for (i, c) in body.collisions.iter().enumerate() {
                let (shape, fix, radius) =
                    robot_shape(&c.shape, &format!("link '{}' collision {i}", body.name))?;
                shapes.push(ArmShape {
                    body: b,
                    shape,
                    local: iso_to_pose(&(c.pose * fix)),
                    radius,
                });
            }
        }
        Ok(ArmGeometry { shapes })
    }

    /// World poses of every shape given the world poses of the bodies.
    pub fn world_poses(&self, bodies: &[Iso; N_JOINTS + 1], out: &mut Vec<Pose>) {
        out.clear();
        let b: [Pose; N_JOINTS + 1] = std::array::from_fn(|k| iso_to_pose(&bodies[k]));
        out.extend(self.shapes.iter().map(|s| b[s.body] * s.local));
    }
}
