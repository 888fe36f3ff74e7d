//! The world's geometry as Parry shapes, and the one place where nalgebra meets Parry/Rapier's
//! glam types (`Pose` = glamx `DPose3`, `Vector` = `DVec3`). Everything outside `world/` sees
//! nalgebra only.
//!
//! [`SceneGeometry`] holds every obstacle part with its world pose at the current time and a
//! bounding sphere for cheap culling, plus the ground plane; the LiDAR and the collision truth
//! query it. The arm's own geometry lives in `robot::geometry` (re-exported here).

use nalgebra::Vector3;
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::shape::{Ball, Cuboid, Cylinder, HalfSpace, SharedShape};

use super::obstacle::{Obstacle, Primitive};
use crate::robot::geometry::y_to_z;
pub use crate::robot::geometry::{
    iso_to_pose, pose_to_iso, robot_shape, vec_from_glam, vec_to_glam, ArmGeometry, ArmShape,
};
use crate::robot::Iso;

/// The Parry shape of an obstacle primitive and the correction to apply to its pose (Parry's
/// cylinders run along y, ours along z).
pub fn primitive_shape(p: &Primitive) -> (SharedShape, Iso) {
    match p {
        Primitive::Box { half_extents } => (
            SharedShape::new(Cuboid::new(vec_to_glam(half_extents))),
            Iso::identity(),
        ),
        Primitive::Sphere { radius } => (SharedShape::new(Ball::new(*radius)), Iso::identity()),
        Primitive::Cylinder {
            radius,
            half_length,
        } => (
            SharedShape::new(Cylinder::new(*half_length, *radius)),
            y_to_z(),
        ),
    }
}

/// One convex obstacle part in the scene.
#[derive(Clone)]
pub struct ScenePart {
    /// Index of the obstacle in the scenario's list.
    pub obstacle: usize,
    /// The part as a Parry shape (its own frame; cylinders along Parry's y).
    pub shape: SharedShape,
    /// Pose of the Parry shape in the obstacle frame (pose correction included).
    pub local: Pose,
    /// World pose at the current time.
    pub world: Pose,
    /// Centre of the bounding sphere: the part's origin in the world at the current time [m].
    pub center: Vector,
    /// Radius of the bounding sphere about `center` [m].
    pub radius: f64,
    /// For cuboids: half extents (the marching reference uses the six face inequalities).
    pub half_extents: Option<Vector>,
}

/// The obstacles and the ground as Parry shapes at one instant.
#[derive(Clone)]
pub struct SceneGeometry {
    /// Every convex part of every obstacle, in the scenario's order.
    pub parts: Vec<ScenePart>,
    /// Height of the ground plane z = ground_z [m]; everything below it is solid.
    pub ground_z: f64,
    /// The ground as a Parry half-space (outward normal +z) at `ground_pose`.
    pub ground: SharedShape,
    /// Pose of the ground half-space: a translation to z = `ground_z`.
    pub ground_pose: Pose,
    /// Time the part poses refer to [s].
    pub time: f64,
}

impl SceneGeometry {
    /// Builds the geometry of `obstacles` at t = 0 over the ground at `ground_z`.
    pub fn new(obstacles: &[Obstacle], ground_z: f64) -> SceneGeometry {
        let mut parts = Vec::new();
        for (i, o) in obstacles.iter().enumerate() {
            for p in &o.parts {
                let (shape, fix) = primitive_shape(&p.primitive);
                let local = iso_to_pose(&(p.pose * fix));
                let half_extents = match &p.primitive {
                    Primitive::Box { half_extents } => Some(vec_to_glam(half_extents)),
                    _ => None,
                };
                parts.push(ScenePart {
                    obstacle: i,
                    shape,
                    local,
                    world: local,
                    center: Vector::ZERO,
                    radius: p.primitive.bounding_radius(),
                    half_extents,
                });
            }
        }
        let mut g = SceneGeometry {
            parts,
            ground_z,
            ground: SharedShape::new(HalfSpace::new(Vector::Z)),
            ground_pose: Pose::from_translation(Vector::new(0.0, 0.0, ground_z)),
            time: 0.0,
        };
        g.update(obstacles, 0.0);
        g
    }

    /// Moves every part to its pose at time `t`.
    pub fn update(&mut self, obstacles: &[Obstacle], t: f64) {
        let poses: Vec<Pose> = obstacles
            .iter()
            .map(|o| iso_to_pose(&o.pose_at(t)))
            .collect();
        for p in &mut self.parts {
            p.world = poses[p.obstacle] * p.local;
            p.center = p.world.translation;
        }
        self.time = t;
    }

    /// Whether the world point `x` lies inside an obstacle part or below the ground.
    pub fn contains(&self, x: &Vector3<f64>) -> bool {
        if x.z <= self.ground_z {
            return true;
        }
        let v = vec_to_glam(x);
        self.parts
            .iter()
            .any(|p| p.shape.contains_point(&p.world, v))
    }

    /// Exact distance from the world point `x` to the nearest obstacle part (negative inside),
    /// ignoring the ground; `+inf` without obstacles.
    pub fn obstacle_distance(&self, x: &Vector3<f64>) -> f64 {
        let v = vec_to_glam(x);
        self.parts
            .iter()
            .map(|p| p.signed_distance(v))
            .fold(f64::INFINITY, f64::min)
    }
}

/// How far aside a point is measured where the projection is degenerate [m].
const DEGENERATE_NUDGE: f64 = 1e-9;

impl ScenePart {
    /// Exact signed distance from the world point `v` to the part (negative inside).
    ///
    /// At the centre of a ball every boundary point is nearest, and Parry's projection divides
    /// by the zero distance to the centre and returns NaN, which `f64::min` then dropped, so a
    /// point at the exact centre of a sphere counted as outside. Where the projection is not
    /// finite, the point [`DEGENERATE_NUDGE`] aside is measured instead: the signed distance
    /// moves by at most that much. Should that fail too, Parry's inside test decides (0 inside,
    /// on the boundary, which every caller counts as touching).
    pub fn signed_distance(&self, v: Vector) -> f64 {
        let measure = |v: Vector| {
            let proj = self.shape.project_point(&self.world, v, false);
            let d = (proj.point - v).length();
            if proj.is_inside {
                -d
            } else {
                d
            }
        };
        let d = measure(v);
        if d.is_finite() {
            return d;
        }
        let d = measure(v + Vector::new(DEGENERATE_NUDGE, 0.0, 0.0));
        if d.is_finite() {
            d
        } else if self.shape.contains_point(&self.world, v) {
            0.0
        } else {
            f64::INFINITY
        }
    }
}
