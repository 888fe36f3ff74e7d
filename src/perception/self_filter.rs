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

impl std::fmt::Debug for SelfFilter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SelfFilter")
            .field("shapes", &self.arm.shapes.len())
            .finish_non_exhaustive()
    }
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

    /// How far the shapes reach from their body frames, at most [m] (0.166 m for the
    /// MyCobot280: a turn of a frame by θ moves no point of its shapes more than θ times this).
    pub fn reach(&self) -> f64 {
        self.arm
            .shapes
            .iter()
            .map(|s| s.local.translation.length() + s.radius)
            .fold(0.0, f64::max)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::JointVector;

    #[test]
    fn returns_on_the_arm_are_flagged_and_others_are_not() {
        let chain = Chain::mycobot280();
        let fk = chain.fk(&JointVector::zeros());
        let mut f = SelfFilter::new(&chain).unwrap();
        f.set_bodies(&fk.bodies);
        // Every frame origin from 1 on lies in its body; 10 cm beside the arm is clear.
        for k in 1..=N_JOINTS {
            assert!(f.near_arm(&fk.frame_origin(k), 0.0), "frame {k}");
        }
        let away = fk.frame_origin(3) + Vector3::new(0.25, 0.25, 0.0);
        assert!(!f.near_arm(&away, 0.015));
        let o = fk.frame_origin(3) + Vector3::new(0.3, 0.0, 0.0);
        let d = (fk.frame_origin(3) - o).normalize();
        let scan = Scan {
            time: 0.0,
            origin: o,
            range: 0.5,
            directions: vec![d, -d],
            distances: vec![0.3, 0.5],
            hit: vec![true, false],
            points: vec![fk.frame_origin(3), o - d * 0.5],
            ..Scan::default()
        };
        let mut flags = Vec::new();
        f.flag(&scan, 0.015, &mut flags);
        assert_eq!(flags, vec![true, false]);
        // The shapes reach 10–20 cm from their frames (0.166 m: link 2's).
        assert!((0.1..0.2).contains(&f.reach()), "{}", f.reach());
    }
}
