//! The arm's model of its own body for self-collision avoidance (beyond the thesis, whose
//! self-collision dampers act between six pairs of joint-frame origins).
//!
//! Joint origins miss most of the arm: `cluttered` runs with the return memory touched link 2
//! to the base and link 6 to links 1 and 2 while every origin pair kept its 6 cm (605
//! self-collision steps over seeds 0..30). Here every pair of non-adjacent bodies gets the
//! closest points of their URDF collision primitives (Parry), each fixed to its body; the MPC
//! keeps those witness points apart with a velocity damper on their relative Jacobian.
//!
//! This is the robot's knowledge of itself (its URDF), computed at the measured configuration;
//! it reads nothing of the world.

use nalgebra::{Point3, Vector3};
use parry3d_f64::math::Pose;
use parry3d_f64::query;

use crate::control::mpc::SelfWitness;
use crate::robot::geometry::ArmGeometry;
use crate::robot::{Chain, Iso, N_JOINTS};
use crate::Result;

/// The arm's collision primitives and the pairs of shapes on non-adjacent bodies.
#[derive(Clone)]
pub struct SelfModel {
    arm: ArmGeometry,
    pairs: Vec<(usize, usize)>,
    poses: Vec<Pose>,
}

impl SelfModel {
    /// From `chain`'s collision geometry.
    pub fn new(chain: &Chain) -> Result<SelfModel> {
        let arm = ArmGeometry::new(chain)?;
        let mut pairs = Vec::new();
        for (i, a) in arm.shapes.iter().enumerate() {
            for (j, b) in arm.shapes.iter().enumerate().skip(i + 1) {
                let (lo, hi) = (a.body.min(b.body), a.body.max(b.body));
                if hi > lo + 1 {
                    pairs.push((i, j));
                }
            }
        }
        Ok(SelfModel {
            arm,
            pairs,
            poses: Vec::new(),
        })
    }

    /// For each pair of non-adjacent bodies closer than `within` at the body poses `bodies`,
    /// the closest points of their primitives in the bodies' own frames (one witness pair per
    /// body pair: the closest of its shape pairs).
    pub fn witnesses(
        &mut self,
        bodies: &[Iso; N_JOINTS + 1],
        within: f64,
        out: &mut Vec<SelfWitness>,
    ) {
        out.clear();
        self.arm.world_poses(bodies, &mut self.poses);
        // Best (distance, witness) per body pair, indexed lo * 7 + hi.
        let mut best: [Option<(f64, SelfWitness)>; (N_JOINTS + 1) * (N_JOINTS + 1)] =
            [None; (N_JOINTS + 1) * (N_JOINTS + 1)];
        for &(i, j) in &self.pairs {
            let (a, b) = (&self.arm.shapes[i], &self.arm.shapes[j]);
            let (pa, pb) = (&self.poses[i], &self.poses[j]);
            let lb = (pa.translation - pb.translation).length() - a.radius - b.radius;
            if lb > within {
                continue;
            }
            let Ok(Some(c)) = query::contact(pa, a.shape.as_ref(), pb, b.shape.as_ref(), within)
            else {
                continue;
            };
            let slot = &mut best[a.body * (N_JOINTS + 1) + b.body];
            if slot.is_some_and(|(d, _)| d <= c.dist) {
                continue;
            }
            let to_local = |body: usize, p: Vector3<f64>| -> Vector3<f64> {
                bodies[body]
                    .inverse_transform_point(&Point3::from(p))
                    .coords
            };
            let w1 = Vector3::new(c.point1.x, c.point1.y, c.point1.z);
            let w2 = Vector3::new(c.point2.x, c.point2.y, c.point2.z);
            *slot = Some((
                c.dist,
                SelfWitness {
                    body_a: a.body,
                    local_a: to_local(a.body, w1),
                    body_b: b.body,
                    local_b: to_local(b.body, w2),
                },
            ));
        }
        out.extend(best.iter().flatten().map(|(_, w)| *w));
    }

    /// Smallest distance between the primitives of non-adjacent bodies at the body poses
    /// `bodies`, or infinity when no pair is nearer than `within`.
    pub fn min_distance(&mut self, bodies: &[Iso; N_JOINTS + 1], within: f64) -> f64 {
        self.arm.world_poses(bodies, &mut self.poses);
        let mut best = f64::INFINITY;
        for &(i, j) in &self.pairs {
            let (a, b) = (&self.arm.shapes[i], &self.arm.shapes[j]);
            let (pa, pb) = (&self.poses[i], &self.poses[j]);
            let lb = (pa.translation - pb.translation).length() - a.radius - b.radius;
            if lb > within.min(best) {
                continue;
            }
            if let Ok(Some(c)) = query::contact(pa, a.shape.as_ref(), pb, b.shape.as_ref(), within)
            {
                best = best.min(c.dist);
            }
        }
        best
    }
}
