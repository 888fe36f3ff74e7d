//! Joint-space reconfiguration (beyond the thesis): when the local planner has made no
//! progress for a while, look for a configuration with the end effector nearer the goal that a
//! straight joint-space motion reaches with every link clear of what the LiDAR has seen.
//!
//! The local planner moves the end effector along straight pose segments and leaves the rest of
//! the arm to the IK-MPC, which only ever takes the locally shortest joint motion. In
//! `cluttered` that greedy choice ends in folded configurations at joint limits (joint 1 at its
//! stop with links held by their dampers) where no pose segment can be followed; the arm has
//! to unfold into another posture first, which a 5-step horizon cannot plan. Here the other
//! postures come from position-only IK started at a fixed set of seed configurations.
//!
//! The check sees only the perceived cloud (current returns and the return memory) and the
//! arm's own model, never the true obstacles.

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::trajectory::{MIN_JERK_MAX_ACC, MIN_JERK_MAX_VEL};
use crate::robot::{Chain, Fk, JointVector, N_JOINTS};

/// What the planner may consult about the arm's body: the perceived obstacle points, the
/// clearance its link segments must keep from them, and the arm's own self-collision model.
pub struct BodyCheck<'a> {
    /// Perceived returns (the current scan and the memory).
    pub cloud: &'a [Vector3<f64>],
    /// Clearance every link segment (frame origin k to k+1) must keep from the cloud [m].
    pub clearance: f64,
    /// Lowest height of the frame origins above the ground [m].
    pub ground_clearance: f64,
    /// Distance the arm's non-adjacent bodies must keep from each other [m].
    pub self_clearance: f64,
    /// Smallest distance between non-adjacent bodies of the arm at this forward kinematics
    /// (infinite when none is nearer than `self_clearance`).
    pub self_distance: &'a mut dyn FnMut(&Fk) -> f64,
}

/// Squared distance from `p` to the segment [a, a + ab] (|ab|² = l2).
#[inline]
fn seg_dist2(a: &Vector3<f64>, ab: &Vector3<f64>, l2: f64, p: &Vector3<f64>) -> f64 {
    let ap = p - a;
    let t = if l2 > 1e-24 {
        (ap.dot(ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (ap - ab * t).norm_squared()
}

/// Smallest distance of each link segment (frames k → k+1, k = 0..6) to the cloud.
pub fn link_clearances(fk: &Fk, cloud: &[Vector3<f64>]) -> [f64; N_JOINTS] {
    let mut out = [f64::INFINITY; N_JOINTS];
    for (k, o) in out.iter_mut().enumerate() {
        let a = fk.frame_origin(k);
        let ab = fk.frame_origin(k + 1) - a;
        let l2 = ab.norm_squared();
        let mut best = f64::INFINITY;
        for p in cloud {
            best = best.min(seg_dist2(&a, &ab, l2, p));
        }
        *o = best.sqrt();
    }
    out
}

/// Whether every link segment keeps `required[k]` from the cloud (early exit).
fn links_clear(fk: &Fk, cloud: &[Vector3<f64>], required: &[f64; N_JOINTS]) -> bool {
    for (k, r) in required.iter().enumerate() {
        let a = fk.frame_origin(k);
        let ab = fk.frame_origin(k + 1) - a;
        let l2 = ab.norm_squared();
        let r2 = r * r;
        if cloud.iter().any(|p| seg_dist2(&a, &ab, l2, p) < r2) {
            return false;
        }
    }
    true
}

/// Shortest duration of a minimum-jerk joint motion by `dq` within `fraction` of the limits.
pub fn joint_motion_duration(
    dq: &JointVector,
    qd_max: &[f64; N_JOINTS],
    qdd_max: &[f64; N_JOINTS],
    fraction: f64,
) -> f64 {
    (0..N_JOINTS)
        .map(|j| {
            let d = dq[j].abs();
            (MIN_JERK_MAX_VEL * d / (fraction * qd_max[j]))
                .max((MIN_JERK_MAX_ACC * d / (fraction * qdd_max[j])).sqrt())
        })
        .fold(0.0, f64::max)
}

/// Position-only inverse kinematics from `seed` by damped least squares, clamped to the joint
/// limits: the end effector at `p` with whatever orientation the seed's posture leads to.
/// `None` when it does not converge to 0.1 mm.
pub fn position_ik(chain: &Chain, p: &Vector3<f64>, seed: &JointVector) -> Option<JointVector> {
    let (lo, hi) = chain.position_limits();
    let mut q = *seed;
    let mut fk = Fk::default();
    for _ in 0..60 {
        chain.fk_into(&q, &mut fk);
        let e = p - fk.ee_position();
        if e.norm() < 1e-4 {
            return Some(q);
        }
        let j = fk.jacobian().fixed_rows::<3>(0).into_owned();
        let jjt = j * j.transpose() + Matrix3::identity() * 1e-4;
        let y = jjt.cholesky()?.solve(&e);
        let mut step = j.transpose() * y;
        let big = step.amax();
        if big > 0.2 {
            step *= 0.2 / big;
        }
        q += step;
        for i in 0..N_JOINTS {
            q[i] = q[i].clamp(lo[i], hi[i]);
        }
    }
    chain.fk_into(&q, &mut fk);
    ((p - fk.ee_position()).norm() < 1e-4).then_some(q)
}

/// Fixed seed postures: `n` configurations drawn uniformly within 90 % of the joint limits
/// from a fixed-seed RNG (the same in every run).
pub fn seed_postures(chain: &Chain, n: usize) -> Vec<JointVector> {
    let (lo, hi) = chain.position_limits();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_c0b0);
    (0..n)
        .map(|_| JointVector::from_fn(|i, _| 0.9 * rng.random_range(lo[i]..=hi[i])))
        .collect()
}

/// Longest path of the frame origins 2..=6 along the straight joint motion q → q + dq,
/// sampled `n` times [m].
pub fn sweep_length(chain: &Chain, q: &JointVector, dq: &JointVector, n: usize) -> f64 {
    let mut fk = Fk::default();
    let mut prev: Option<[Vector3<f64>; N_JOINTS + 1]> = None;
    let mut len = [0.0f64; N_JOINTS + 1];
    for i in 0..=n {
        chain.fk_into(&(q + dq * (i as f64 / n as f64)), &mut fk);
        let pts: [Vector3<f64>; N_JOINTS + 1] = std::array::from_fn(|k| fk.frame_origin(k));
        if let Some(p) = prev {
            for k in 2..=N_JOINTS {
                len[k] += (pts[k] - p[k]).norm();
            }
        }
        prev = Some(pts);
    }
    len.iter().copied().fold(0.0, f64::max)
}

/// A reconfiguration found: the goal configuration and the duration of the motion there.
#[derive(Clone, Debug)]
pub struct Reconfiguration {
    pub q_goal: JointVector,
    pub duration: f64,
    /// The end-effector position it reaches.
    pub p_goal: Vector3<f64>,
}

/// Searches, for each of `points` in turn (the first that works wins), the seed postures for
/// a configuration with the end effector there such that the straight joint motion from `q`
/// keeps every link clear (`check`), joint steps of at most `max_step` between checks, and
/// returns the fastest. The clearance a link must keep is `check.clearance`, or its clearance
/// at `q` when that is smaller already (the arm starts where the dampers hold it).
#[allow(clippy::too_many_arguments)]
pub fn search(
    chain: &Chain,
    q: &JointVector,
    points: &[Vector3<f64>],
    seeds: &[JointVector],
    check: &mut BodyCheck,
    qd_max: &[f64; N_JOINTS],
    qdd_max: &[f64; N_JOINTS],
    fraction: f64,
    max_step: f64,
    max_speed: f64,
) -> Option<Reconfiguration> {
    let mut fk = Fk::default();
    chain.fk_into(q, &mut fk);
    let now = link_clearances(&fk, check.cloud);
    let required: [f64; N_JOINTS] =
        std::array::from_fn(|k| check.clearance.min(now[k] - 0.002).max(0.0));
    let self_required = check
        .self_clearance
        .min((check.self_distance)(&fk) - 0.002)
        .max(0.0);
    let ground = check.ground_clearance.min(
        (2..=N_JOINTS)
            .map(|k| fk.frame_origin(k).z)
            .fold(f64::INFINITY, f64::min)
            - 0.002,
    );
    let ground_ok = |fk: &Fk| (2..=N_JOINTS).all(|k| fk.frame_origin(k).z >= ground);
    let mut tried: Vec<JointVector> = Vec::new();
    for p in points {
        let mut best: Option<Reconfiguration> = None;
        tried.clear();
        for seed in std::iter::once(q).chain(seeds.iter()) {
            let Some(qg) = position_ik(chain, p, seed) else {
                continue;
            };
            // Seeds that converge to the same posture need one check.
            if tried.iter().any(|t| (t - qg).amax() < 1e-3) {
                continue;
            }
            tried.push(qg);
            let dq = qg - q;
            let n = ((dq.amax() / max_step).ceil() as usize).max(1);
            // No point of the arm faster than `max_speed` at the minimum-jerk peak: the links
            // cross space the LiDAR may not have seen, and the dampers must be able to stop
            // them when a new scan shows an obstacle.
            let duration = joint_motion_duration(&dq, qd_max, qdd_max, fraction)
                .max(MIN_JERK_MAX_VEL * sweep_length(chain, q, &dq, n) / max_speed);
            if best.as_ref().is_some_and(|b| b.duration <= duration) {
                continue;
            }
            // The goal first (most candidates fail there), then the way.
            let ok = (1..=n).rev().all(|i| {
                let qi = q + dq * (i as f64 / n as f64);
                chain.fk_into(&qi, &mut fk);
                ground_ok(&fk)
                    && (check.self_distance)(&fk) >= self_required
                    && links_clear(&fk, check.cloud, &required)
            });
            if ok {
                best = Some(Reconfiguration {
                    q_goal: qg,
                    duration,
                    p_goal: *p,
                });
            }
        }
        if best.is_some() {
            return best;
        }
    }
    None
}
