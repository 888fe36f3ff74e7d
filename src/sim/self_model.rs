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

    /// For each pair of primitives on non-adjacent bodies closer than `within` at the body
    /// poses `bodies`, their closest points in the bodies' own frames, in the fixed order of
    /// the pairs.
    ///
    /// One witness per *primitive* pair, not per body pair: a body carries a cylinder and a
    /// box, and with the closest pair alone the second pair went unwatched. In `table` seed
    /// 1003 with `lidar.noise = 0.005` the flange's other primitive approached link 1 at
    /// 3 cm/s while the watched pair was kept apart; when it became the closest the damper
    /// met an approach that the acceleration limits could no longer stop (214 self-contact
    /// steps).
    pub fn witnesses(
        &mut self,
        bodies: &[Iso; N_JOINTS + 1],
        within: f64,
        out: &mut Vec<SelfWitness>,
    ) {
        out.clear();
        self.arm.world_poses(bodies, &mut self.poses);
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
            let to_local = |body: usize, p: Vector3<f64>| -> Vector3<f64> {
                bodies[body]
                    .inverse_transform_point(&Point3::from(p))
                    .coords
            };
            let w1 = Vector3::new(c.point1.x, c.point1.y, c.point1.z);
            let w2 = Vector3::new(c.point2.x, c.point2.y, c.point2.z);
            out.push(SelfWitness {
                body_a: a.body,
                local_a: to_local(a.body, w1),
                body_b: b.body,
                local_b: to_local(b.body, w2),
            });
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::JointVector;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Every pair of primitives on non-adjacent bodies that comes within range has its own
    /// witness, at the pair's distance: none is shadowed by a nearer pair of the same bodies.
    #[test]
    fn every_near_primitive_pair_has_its_own_witness() {
        let chain = Chain::mycobot280();
        let mut model = SelfModel::new(&chain).expect("primitives");
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let within = 0.06;
        let (mut out, mut poses) = (Vec::new(), Vec::new());
        let mut shadowed = 0;
        for _ in 0..400 {
            let q = JointVector::from_fn(|k, _| {
                let l = &chain.joints[k].limits;
                rng.random_range(l.lower..=l.upper)
            });
            let fk = chain.fk(&q);
            model.witnesses(&fk.bodies, within, &mut out);
            model.arm.world_poses(&fk.bodies, &mut poses);
            // Every pair the distance query puts within range (pairs within 0.1 mm of the
            // range may go either way: the two queries iterate GJK separately).
            let mut near = Vec::new();
            let mut borderline = 0;
            for &(i, j) in &model.pairs {
                let (a, b) = (&model.arm.shapes[i], &model.arm.shapes[j]);
                let d = query::distance(&poses[i], a.shape.as_ref(), &poses[j], b.shape.as_ref())
                    .expect("convex primitives")
                    .distance;
                if (d - within).abs() <= 1e-4 {
                    borderline += 1;
                } else if d < within {
                    near.push((a.body, b.body, d));
                }
            }
            assert!(
                (near.len()..=near.len() + borderline).contains(&out.len()),
                "q = {q:?}: {} witnesses, {} pairs within range (+{borderline})",
                out.len(),
                near.len()
            );
            // Each witness spans its pair's distance (overlapping pairs, which a random
            // posture may have, span the depth instead and are left out).
            for w in &out {
                let pa = fk.bodies[w.body_a] * Point3::from(w.local_a);
                let pb = fk.bodies[w.body_b] * Point3::from(w.local_b);
                let w_d = (pa - pb).norm();
                let body_pair =
                    |&&(ba, bb, _): &&(usize, usize, f64)| (ba, bb) == (w.body_a, w.body_b);
                if near.iter().filter(body_pair).any(|&(_, _, d)| d == 0.0) {
                    continue;
                }
                assert!(
                    near.iter()
                        .filter(body_pair)
                        .any(|&(_, _, d)| (w_d - d).abs() < 1e-4)
                        || w_d > within - 1e-4,
                    "witness of bodies {}-{} spans {w_d}",
                    w.body_a,
                    w.body_b
                );
            }
            // Body pairs watched through more than one primitive pair: the case the witness
            // per body pair missed.
            for (k, w) in out.iter().enumerate() {
                shadowed += out[..k]
                    .iter()
                    .any(|v| (v.body_a, v.body_b) == (w.body_a, w.body_b))
                    as usize;
            }
        }
        assert!(
            shadowed > 0,
            "no configuration had two near primitive pairs on one body pair"
        );
    }
}
