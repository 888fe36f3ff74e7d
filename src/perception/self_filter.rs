//! The robot self-filter (as MoveIt's `robot_self_filter`): returns that land on the arm's own
//! bodies are the robot, not the world. Every collision shape of the arm, at the measured body
//! poses, is padded, and the returns inside are flagged; the world model carves free space up to
//! them and marks nothing, and the clustering leaves them out. The same shapes give the prior
//! (the space the arm fills at q_init, grown by a margin).

use nalgebra::Vector3;
use parry3d_f64::math::Pose;

use super::Scan;
use crate::robot::geometry::{vec_to_glam, ArmGeometry};
use crate::robot::{Chain, Iso, N_JOINTS};
use crate::Result;

/// The arm's collision shapes and their world poses at the last [`SelfFilter::set_bodies`].
#[derive(Clone)]
pub struct SelfFilter {
    arm: ArmGeometry,
    poses: Vec<Pose>,
}

impl SelfFilter {
    /// From `chain`'s collision geometry (meshes refused).
    pub fn new(chain: &Chain) -> Result<SelfFilter> {
        Ok(SelfFilter {
            arm: ArmGeometry::new(chain)?,
            poses: Vec::new(),
        })
    }

    /// Places the shapes at the body poses `bodies` (`Fk::bodies` of the measured state).
    pub fn set_bodies(&mut self, bodies: &[Iso; N_JOINTS + 1]) {
        self.arm.world_poses(bodies, &mut self.poses);
    }

    /// Whether `p` lies within `pad` of a body of the arm as last placed.
    pub fn near_arm(&self, p: &Vector3<f64>, pad: f64) -> bool {
        let v = vec_to_glam(p);
        self.arm.shapes.iter().zip(&self.poses).any(|(s, pose)| {
            (pose.translation - v).length() <= s.radius + pad
                && s.shape.distance_to_point(pose, v, true) <= pad
        })
    }

    /// The bounding sphere (centre, radius) of every shape as last placed.
    pub fn spheres(&self) -> impl Iterator<Item = (Vector3<f64>, f64)> + '_ {
        self.arm.shapes.iter().zip(&self.poses).map(|(s, pose)| {
            let c = pose.translation;
            (Vector3::new(c.x, c.y, c.z), s.radius)
        })
    }

    /// Flags, per ray of `scan`, the returns within `pad` of the arm (`out[k]`); misses are
    /// never flagged.
    pub fn flag(&self, scan: &Scan, pad: f64, out: &mut Vec<bool>) {
        out.clear();
        out.extend(
            scan.points
                .iter()
                .zip(&scan.hit)
                .map(|(p, &h)| h && self.near_arm(p, pad)),
        );
    }
}
