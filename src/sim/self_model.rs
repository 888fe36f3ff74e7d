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
    use crate::control::constraints::VelocityDamper;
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

    /// The primitive pair of `model` whose distance at `bodies` is `d` (the pair a witness
    /// came from), if one is within 1 µm of it.
    fn pair_of(
        model: &mut SelfModel,
        bodies: &[Iso; N_JOINTS + 1],
        d: f64,
    ) -> Option<(usize, usize)> {
        let mut poses = Vec::new();
        model.arm.world_poses(bodies, &mut poses);
        model.pairs.iter().copied().find(|&(i, j)| {
            let (a, b) = (&model.arm.shapes[i], &model.arm.shapes[j]);
            query::distance(&poses[i], a.shape.as_ref(), &poses[j], b.shape.as_ref())
                .is_ok_and(|c| (c.distance - d).abs() < 1e-6)
        })
    }

    /// The distance of primitive pair `(i, j)` at `bodies`.
    fn pair_distance(
        model: &mut SelfModel,
        bodies: &[Iso; N_JOINTS + 1],
        (i, j): (usize, usize),
    ) -> f64 {
        let mut poses = Vec::new();
        model.arm.world_poses(bodies, &mut poses);
        let (a, b) = (&model.arm.shapes[i], &model.arm.shapes[j]);
        query::distance(&poses[i], a.shape.as_ref(), &poses[j], b.shape.as_ref())
            .expect("convex primitives")
            .distance
    }

    /// Predicted distances of near witness pairs at random postures and joint speeds up to
    /// 3 rad/s, s = 1…5 control steps ahead (T_s = 10 ms), against the pair's true distance:
    /// measured along the normal held from the measured posture, the error is a fraction of
    /// that of |p − o| between the fixed witness points, which reads sliding as separation
    /// (the controller holds the normal on the first predicted step only: docs/design.md).
    #[test]
    fn distances_along_the_held_normal_predict_sliding_pairs() {
        let chain = Chain::mycobot280();
        let mut model = SelfModel::new(&chain).expect("primitives");
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let ts = 0.01;
        let mut out = Vec::new();
        // Per step ahead: Σ|error| and the largest optimism (model − truth) of each model.
        let mut fixed = [(0.0, f64::NEG_INFINITY); 6];
        let mut held = [(0.0, f64::NEG_INFINITY); 6];
        let mut samples = 0;
        while samples < 2000 {
            let q = JointVector::from_fn(|k, _| {
                let l = &chain.joints[k].limits;
                rng.random_range(l.lower..=l.upper)
            });
            let qd = JointVector::from_fn(|_, _| rng.random_range(-3.0..=3.0));
            let fk = chain.fk(&q);
            model.witnesses(&fk.bodies, 0.03, &mut out);
            for w in &out {
                let (pa, pb) = w.points(&fk.bodies);
                let Some(pair) = pair_of(&mut model, &fk.bodies, (pa - pb).norm()) else {
                    continue;
                };
                // Overlapping pairs (random postures have some) have no separating normal.
                if pair_distance(&mut model, &fk.bodies, pair) < 1e-4 {
                    continue;
                }
                samples += 1;
                for s in 1..=5 {
                    let fks = chain.fk(&(q + qd * (s as f64 * ts)));
                    let (pas, pbs) = w.points(&fks.bodies);
                    let truth = pair_distance(&mut model, &fks.bodies, pair);
                    let (d_held, _) =
                        VelocityDamper::held_distance(&pas, &pbs, (&pa, &pb)).expect("apart");
                    for (acc, d) in [(&mut fixed[s], (pas - pbs).norm()), (&mut held[s], d_held)] {
                        acc.0 += (d - truth).abs();
                        acc.1 = acc.1.max(d - truth);
                    }
                }
            }
        }
        for s in 1..=5 {
            let (f, h) = (fixed[s].0 / samples as f64, held[s].0 / samples as f64);
            // Seed 11: 0.12 / 0.026 mm at s = 1, 1.9 / 0.63 mm at s = 5; the largest optimism
            // 3.9 / 3.1 mm at s = 1, 33 / 15 mm at s = 5 (rotations the held normal misses).
            assert!(h < 0.5 * f, "s = {s}: mean error held {h:e}, fixed {f:e}");
            assert!(
                held[s].1 < fixed[s].1,
                "s = {s}: optimism held {:?}, fixed {:?}",
                held[s],
                fixed[s]
            );
        }
    }

    /// `table` seed 1106 with range noise (0.005) and dropout (0.1), 20.65 s: the flange
    /// (body 6) passes link 1 at about 0.5 m/s, 7.6 mm apart. One step ahead the fixed witness
    /// points drift apart sideways: |p − o| turns its normal and reads +1.6 cm/s, while the
    /// two surfaces close at 2.9 cm/s. Along the measured normal the rate is −3.2 cm/s. The
    /// controller took the first for an escape and drove the pair into contact.
    #[test]
    fn a_flange_sliding_past_link_1_is_seen_closing_one_step_ahead() {
        let chain = Chain::mycobot280();
        let mut model = SelfModel::new(&chain).expect("primitives");
        let q = JointVector::from_column_slice(&[
            -0.289065, -1.828675, 2.402973, 1.684785, 0.502013, -0.813806,
        ]);
        let qd = JointVector::from_column_slice(&[
            0.164818, -2.446730, -0.488963, 0.020071, 1.259287, -3.047293,
        ]);
        let fk = chain.fk(&q);
        let mut out = Vec::new();
        model.witnesses(&fk.bodies, 0.03, &mut out);
        let (w, pair) = out
            .iter()
            .filter(|w| (w.body_a, w.body_b) == (1, 6))
            .find_map(|w| {
                let (pa, pb) = w.points(&fk.bodies);
                let d = (pa - pb).norm();
                (d < 0.01).then(|| (*w, pair_of(&mut model, &fk.bodies, d).expect("its pair")))
            })
            .expect("the flange within 1 cm of link 1");
        let (pa, pb) = w.points(&fk.bodies);
        let rate = |q: &JointVector| {
            let fk = chain.fk(q);
            let (p, o) = w.points(&fk.bodies);
            let jac = fk.point_jacobian(w.body_a, &p) - fk.point_jacobian(w.body_b, &o);
            let held = VelocityDamper::held_distance(&p, &o, (&pa, &pb))
                .expect("apart")
                .1;
            let turned = (p - o).normalize();
            (held.dot(&(jac * qd)), turned.dot(&(jac * qd)))
        };
        let q1 = q + qd * 0.01;
        let h = 1e-6;
        let fk1 = chain.fk(&q1);
        let fk1h = chain.fk(&(q1 + qd * h));
        let truth = (pair_distance(&mut model, &fk1h.bodies, pair)
            - pair_distance(&mut model, &fk1.bodies, pair))
            / h;
        let (held, turned) = rate(&q1);
        assert!(truth < -0.02, "the surfaces close: {truth}");
        assert!(
            (held - truth).abs() < 0.005,
            "held normal {held}, truth {truth}"
        );
        assert!(
            turned > 0.0,
            "the fixed points' own normal reads separation: {turned}"
        );
    }
}
