//! Obstacles of the world as plain data (nalgebra): convex primitives placed in an obstacle's
//! frame, one or several per obstacle (several make non-convex objects such as a table), and how
//! the obstacle moves. The thesis (§3.2.1) writes obstacles as cuboids given by six inequalities;
//! here every part is a true Parry shape, built in [`super::geometry`].

use nalgebra::{Translation3, Vector3};

use crate::robot::Iso;

/// A convex primitive centred at the origin of its own frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Primitive {
    /// A rectangular cuboid.
    Box {
        /// Half the edge lengths along x, y, z [m].
        half_extents: Vector3<f64>,
    },
    /// A sphere.
    Sphere {
        /// Radius [m].
        radius: f64,
    },
    /// A cylinder along its local z axis.
    Cylinder {
        /// Radius [m].
        radius: f64,
        /// Half the length along z [m].
        half_length: f64,
    },
}

impl Primitive {
    /// Radius of the smallest sphere about the primitive's origin that contains it.
    pub fn bounding_radius(&self) -> f64 {
        match self {
            Primitive::Box { half_extents } => half_extents.norm(),
            Primitive::Sphere { radius } => *radius,
            Primitive::Cylinder {
                radius,
                half_length,
            } => radius.hypot(*half_length),
        }
    }
}

/// A primitive placed in the obstacle's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// Pose of the primitive in the obstacle frame.
    pub pose: Iso,
    /// The part's convex shape.
    pub primitive: Primitive,
}

/// How an obstacle moves. Obstacles never rotate.
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    /// Does not move.
    Static,
    /// Constant velocity from the initial pose, forever.
    Linear {
        /// Velocity of the obstacle frame [m/s].
        velocity: Vector3<f64>,
    },
    /// Back and forth along the segment from the initial position to `to` [m] at `speed` [m/s]
    /// (a triangle wave: there at t = L/speed, back at 2L/speed, and so on).
    BackAndForth {
        /// The far end of the segment, where the obstacle frame turns back [m].
        to: Vector3<f64>,
        /// Speed along the segment [m/s].
        speed: f64,
    },
}

/// One obstacle: a named rigid set of convex parts with a motion.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// Name: the scenario's, or `randomI` (I from 1) for a seeded one; `distances.csv` uses it.
    pub name: String,
    /// Pose of the obstacle frame at t = 0.
    pub pose: Iso,
    /// Its convex parts, posed in the obstacle frame.
    pub parts: Vec<Part>,
    /// How the obstacle frame moves over time (translation only).
    pub motion: Motion,
}

impl Obstacle {
    /// A static sphere of `radius` centred at `center`.
    pub fn sphere(name: impl Into<String>, center: Vector3<f64>, radius: f64) -> Obstacle {
        Obstacle {
            name: name.into(),
            pose: Iso::translation(center.x, center.y, center.z),
            parts: vec![Part {
                pose: Iso::identity(),
                primitive: Primitive::Sphere { radius },
            }],
            motion: Motion::Static,
        }
    }

    /// A static axis-aligned box of edge lengths `size` centred at `center`.
    pub fn cuboid(name: impl Into<String>, center: Vector3<f64>, size: Vector3<f64>) -> Obstacle {
        Obstacle {
            name: name.into(),
            pose: Iso::translation(center.x, center.y, center.z),
            parts: vec![Part {
                pose: Iso::identity(),
                primitive: Primitive::Box {
                    half_extents: size * 0.5,
                },
            }],
            motion: Motion::Static,
        }
    }

    /// Displacement of the obstacle frame at time `t` [s] relative to its initial position.
    pub fn displacement_at(&self, t: f64) -> Vector3<f64> {
        match &self.motion {
            Motion::Static => Vector3::zeros(),
            Motion::Linear { velocity } => velocity * t,
            Motion::BackAndForth { to, speed } => {
                let d = to - self.pose.translation.vector;
                let len = d.norm();
                if len <= 0.0 || *speed <= 0.0 {
                    return Vector3::zeros();
                }
                let period = 2.0 * len / speed;
                let phase = (t.max(0.0) % period) / period; // 0..1
                let s = if phase < 0.5 {
                    2.0 * phase
                } else {
                    2.0 - 2.0 * phase
                };
                d * s
            }
        }
    }

    /// Pose of the obstacle frame at time `t` [s].
    pub fn pose_at(&self, t: f64) -> Iso {
        Translation3::from(self.displacement_at(t)) * self.pose
    }

    /// Velocity of the obstacle at time `t` [m/s].
    pub fn velocity_at(&self, t: f64) -> Vector3<f64> {
        match &self.motion {
            Motion::Static => Vector3::zeros(),
            Motion::Linear { velocity } => *velocity,
            Motion::BackAndForth { to, speed } => {
                let d = to - self.pose.translation.vector;
                let len = d.norm();
                if len <= 0.0 || *speed <= 0.0 {
                    return Vector3::zeros();
                }
                let period = 2.0 * len / speed;
                let phase = (t.max(0.0) % period) / period;
                let dir = d / len * *speed;
                if phase < 0.5 {
                    dir
                } else {
                    -dir
                }
            }
        }
    }

    /// Whether the obstacle ever moves.
    pub fn is_moving(&self) -> bool {
        !matches!(self.motion, Motion::Static)
    }
}
