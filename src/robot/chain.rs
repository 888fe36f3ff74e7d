//! The arm as a serial chain of six revolute joints: joint origins, axes, limits and the
//! primitive geometry and mass of each moving body. Built from a URDF by [`super::urdf`].

use nalgebra::{IsometryMatrix3, Matrix3, Unit, Vector3};

/// Rigid transform with a rotation matrix (cheaper to compose and to read ZYZ angles from than a
/// quaternion).
pub type Iso = IsometryMatrix3<f64>;

/// Number of actuated joints of the arm.
pub const N_JOINTS: usize = 6;

/// Index of a rigid body of the chain: 0 is the fixed base, `i` (1..=6) is the body that joint
/// `i` moves (URDF child link of joint `i`, together with everything fixed to it).
pub type LinkIndex = usize;

/// Limits of one joint as read from the URDF. Acceleration limits are not part of URDF 1.0 and
/// come from the parameters (Table 1.1).
#[derive(Clone, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit [rad] (`-inf` for a continuous joint).
    pub lower: f64,
    /// Upper position limit [rad] (`+inf` for a continuous joint).
    pub upper: f64,
    /// Velocity limit [rad/s]; `None` when the URDF leaves it unspecified (`velocity="0"`).
    pub velocity: Option<f64>,
    /// Effort limit [N·m]; `None` when unspecified (0).
    pub effort: Option<f64>,
}

impl JointLimits {
    /// Whether `q` lies within `[lower, upper]`.
    pub fn contains(&self, q: f64) -> bool {
        q >= self.lower && q <= self.upper
    }
}

/// One revolute joint of the chain.
#[derive(Clone, Debug)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Pose of the joint frame (before rotation by q) in the frame of the previous moving body
    /// (for joint 1: the base link frame). Fixed joints between two revolute joints are folded in.
    pub origin: Iso,
    /// Rotation axis in the joint frame (unit).
    pub axis: Unit<Vector3<f64>>,
    /// Position, velocity and effort limits from the URDF's `<limit>`.
    pub limits: JointLimits,
    /// Viscous damping from `<dynamics>` [N·m·s/rad] (0 when absent).
    pub damping: f64,
    /// Coulomb friction from `<dynamics>` [N·m] (0 when absent).
    pub friction: f64,
}

/// A geometric primitive, centred at the origin of its own frame. Cylinders and capsules are
/// along their local z axis, as in URDF.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A box.
    Box {
        /// Half the side lengths along x, y, z [m].
        half_extents: Vector3<f64>,
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius [m].
        radius: f64,
        /// Half the length along z [m].
        half_length: f64,
    },
    /// A capsule along z: a cylinder with hemispherical caps.
    Capsule {
        /// Radius of the cylinder and the caps [m].
        radius: f64,
        /// Half the length of the cylinder part along z (the caps extend beyond it) [m].
        half_length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius [m].
        radius: f64,
    },
    /// A mesh file reference: kept so that kinematics work on URDFs with meshes, but the physics
    /// and the collision checks of the twin need primitives.
    Mesh {
        /// The URDF's mesh file name, as written.
        filename: String,
        /// Scale factors along x, y, z.
        scale: Vector3<f64>,
    },
}

/// A primitive placed in a body's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Placed {
    /// Pose of the primitive in the body frame.
    pub pose: Iso,
    /// The primitive.
    pub shape: Shape,
    /// RGBA colour from the URDF material, when it has one (visuals only).
    pub rgba: Option<[f64; 4]>,
}

/// Mass properties of a body, in the body frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Inertial {
    /// Mass [kg].
    pub mass: f64,
    /// Centre of mass in the body frame [m].
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in body-frame axes [kg·m²].
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// The same mass properties expressed in a parent frame, given the pose of this body's
    /// frame in the parent frame.
    pub fn transformed(&self, pose: &Iso) -> Inertial {
        let r = pose.rotation.matrix();
        Inertial {
            mass: self.mass,
            com: (pose * nalgebra::Point3::from(self.com)).coords,
            inertia: r * self.inertia * r.transpose(),
        }
    }

    /// Combined mass properties of two bodies expressed in the same frame (parallel-axis theorem).
    pub fn combine(&self, other: &Inertial) -> Inertial {
        let m = self.mass + other.mass;
        if m <= 0.0 {
            return Inertial {
                mass: 0.0,
                com: Vector3::zeros(),
                inertia: Matrix3::zeros(),
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / m;
        let shift = |i: &Inertial| {
            let d = i.com - com;
            i.inertia + i.mass * (Matrix3::identity() * d.dot(&d) - d * d.transpose())
        };
        Inertial {
            mass: m,
            com,
            inertia: shift(self) + shift(other),
        }
    }
}

/// A rigid body of the chain: its name (URDF link), geometry and mass, in its own frame.
#[derive(Clone, Debug, Default)]
pub struct Body {
    /// Name of the URDF link that defines the body frame.
    pub name: String,
    /// Names of further URDF links rigidly fixed to it (merged in).
    pub merged: Vec<String>,
    /// Collision primitives (URDF `<collision>`): what the physics and the truth use.
    pub collisions: Vec<Placed>,
    /// Visual primitives (URDF `<visual>`): what the renderer draws.
    pub visuals: Vec<Placed>,
    /// `None` when the URDF gives no inertial for any of the merged links.
    pub inertial: Option<Inertial>,
}

/// A serial arm with exactly six revolute joints, as loaded from a URDF.
#[derive(Clone, Debug)]
pub struct Chain {
    /// URDF robot name.
    pub name: String,
    /// Where the chain came from (file path or a label), for messages.
    pub origin: String,
    /// The six revolute joints, from the base outwards.
    pub joints: [Joint; N_JOINTS],
    /// Bodies: index 0 the fixed base, `i` the body moved by joint `i`.
    pub bodies: [Body; N_JOINTS + 1],
    /// Pose of the end-effector frame in the frame of body 6 (fixed joints after joint 6).
    pub tool: Iso,
    /// Name of the URDF link whose frame is the end effector.
    pub ee_link: String,
}

impl Chain {
    /// Lower and upper position limits of all joints.
    pub fn position_limits(&self) -> ([f64; N_JOINTS], [f64; N_JOINTS]) {
        (
            std::array::from_fn(|i| self.joints[i].limits.lower),
            std::array::from_fn(|i| self.joints[i].limits.upper),
        )
    }

    /// Checks a joint vector handed in from outside: finite and within the position limits.
    pub fn check_configuration(&self, q: &[f64]) -> crate::Result<()> {
        if q.len() != N_JOINTS {
            return Err(crate::Error::invalid(
                "joint vector",
                format!("expected {N_JOINTS} joint values, got {}", q.len()),
            ));
        }
        for (i, (&v, j)) in q.iter().zip(self.joints.iter()).enumerate() {
            let err = |message: String| crate::Error::JointValue {
                joint: i + 1,
                name: j.name.clone(),
                message,
            };
            if !v.is_finite() {
                return Err(err(format!("value {v} is not a finite number")));
            }
            if !j.limits.contains(v) {
                return Err(err(format!(
                    "value {v} rad is outside the limits [{}, {}] rad",
                    j.limits.lower, j.limits.upper
                )));
            }
        }
        Ok(())
    }
}
