//! Joint-space reconfiguration (beyond the thesis): when the local planner has made no
//! progress for a while, look for a configuration with the end effector at the goal and a way
//! there in joint space (a straight motion, else an RRT-Connect route) with every link clear of
//! what the LiDAR has seen.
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

use super::cloud_grid::{seg_dist2, CloudGrid};
use super::trajectory::{MIN_JERK_MAX_ACC, MIN_JERK_MAX_VEL};
use crate::robot::{Chain, Fk, JointVector, N_JOINTS};

/// What the planner may consult about the arm's body: the perceived obstacle points, the
/// clearance its link segments must keep from them, the boundary of unknown space with its own
/// clearance (with the world model), and the arm's own self-collision model.
pub struct BodyCheck<'a> {
    /// Perceived returns (the current scan and the memory, or the world model's occupied cells).
    pub cloud: &'a [Vector3<f64>],
    /// Clearance every link segment (frame origin k to k+1) must keep from the cloud [m].
    pub clearance: f64,
    /// The boundary of unknown space, as points (the world model's unknown cells next to free
    /// ones: [`crate::perception::occupancy::OccupancyMap::barrier`]); empty without the world
    /// model, where unknown space counts as free.
    pub unknown: &'a [Vector3<f64>],
    /// Clearance every link segment must keep from `unknown` [m]: the dampers' security
    /// distance of the boundary, so that a route never asks for a motion they forbid.
    pub unknown_clearance: f64,
    /// Lowest height of the frame origins above the ground [m].
    pub ground_clearance: f64,
    /// Distance the arm's non-adjacent bodies must keep from each other [m].
    pub self_clearance: f64,
    /// Smallest distance between non-adjacent bodies of the arm at this forward kinematics
    /// (infinite when none is nearer than `self_clearance`).
    pub self_distance: &'a mut dyn FnMut(&Fk) -> f64,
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
fn links_clear(fk: &Fk, cloud: &CloudGrid, required: &[f64; N_JOINTS]) -> bool {
    (0..N_JOINTS).all(|k| {
        !cloud.any_within_segment(&fk.frame_origin(k), &fk.frame_origin(k + 1), required[k])
    })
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

/// Distances beyond the route clearance at which [`staging_points`] are placed [m].
const STAGING_STEPS: [f64; 3] = [0.01, 0.03, 0.05];

/// Where a route may end when the goal itself is too near a surface for one (beyond the
/// thesis): points on the ray from the goal's nearest perceived return through the goal, at
/// `clearance` plus each of [`STAGING_STEPS`] from that return, nearest first, when the goal
/// lies within `clearance` of it. A goal 4 cm above the ground is 4 cm from its returns, within
/// the 4.5 cm a route keeps; a route to a point above it, then the final approach near the
/// surface (the runner's `near_surface`), reaches it. Empty when the goal is `clearance` or
/// more from every return (a route may end at the goal, or the goal is not the trouble) or a
/// return is at it.
pub fn staging_points(
    goal: &Vector3<f64>,
    cloud: &[Vector3<f64>],
    clearance: f64,
) -> Vec<Vector3<f64>> {
    let Some(nearest) = cloud.iter().min_by(|a, b| {
        (*a - goal)
            .norm_squared()
            .total_cmp(&(*b - goal).norm_squared())
    }) else {
        return Vec::new();
    };
    let away = goal - nearest;
    let d = away.norm();
    if d < 1e-6 || d >= clearance {
        return Vec::new();
    }
    STAGING_STEPS
        .iter()
        .map(|s| nearest + away * ((clearance + s) / d))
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

/// A reconfiguration found: the joint waypoints to drive through in turn (the last has the
/// end effector at `p_goal`).
#[derive(Clone, Debug)]
pub struct Reconfiguration {
    /// The joint waypoints, driven through in turn; the last puts the end effector at `p_goal`
    /// [rad].
    pub route: Vec<JointVector>,
    /// The end-effector position it reaches.
    pub p_goal: Vector3<f64>,
}

/// Joint motions the arm may make: every link segment `check.clearance` from the cloud, the
/// arm `check.self_clearance` from itself and the frame origins `check.ground_clearance` above
/// the ground. Within `NEAR_START` of the start configuration the requirements are lowered to
/// what the start has (less 2 mm): the arm starts where the dampers hold it. Beyond, the
/// distances from itself and the ground rise by [`ESCAPE_RAMP`] to the full ones, so a route
/// may unfold an arm folded against itself through configurations that gain distance as they
/// go.
pub struct Motions<'a, 'b> {
    chain: &'a Chain,
    check: &'a mut BodyCheck<'b>,
    start: JointVector,
    near: ([f64; N_JOINTS], f64, f64),
    fk: Fk,
    /// The check's cloud sorted into a grid for the link queries.
    grid: CloudGrid,
    /// The boundary of unknown space sorted so, and what each link keeps from it within
    /// `NEAR_START` (what the start has, less 2 mm); `None` without one.
    unknown: Option<(CloudGrid, [f64; N_JOINTS])>,
    /// Largest joint step between two checked configurations [rad].
    pub resolution: f64,
}

/// See [`Motions`] [rad].
const NEAR_START: f64 = 0.15;

/// Beyond [`NEAR_START`], how fast the distance the arm keeps from itself and from the ground
/// rises from what the start has to the full requirement, per radian of the largest joint's
/// distance from the start [m/rad]. With a step to the full requirements at `NEAR_START`, an
/// arm folded at its joint limits with its bodies nearer each other than `self_clearance` (the
/// greedy MPC's dead end) could not leave: the RRT's start tree kept 2 nodes in 10 500
/// iterations (`heldout/random20` seed 11, stuck 0.15 m short). The clearance from the cloud
/// keeps its step: ramped too, routes passed nearer a moving sphere (`heldout/crossing` 0..100:
/// 3 runs with contact against 1). Measured in docs/experiments.md.
const ESCAPE_RAMP: f64 = 0.1;

impl<'a, 'b> Motions<'a, 'b> {
    /// The motion check for `chain` from `start`, consulting `check`, with configurations checked
    /// at most `resolution` apart in every joint [rad].
    pub fn new(
        chain: &'a Chain,
        check: &'a mut BodyCheck<'b>,
        start: &JointVector,
        resolution: f64,
    ) -> Self {
        let mut fk = Fk::default();
        chain.fk_into(start, &mut fk);
        let now = link_clearances(&fk, check.cloud);
        let links = std::array::from_fn(|k| check.clearance.min(now[k] - 0.002).max(0.0));
        let own = check
            .self_clearance
            .min((check.self_distance)(&fk) - 0.002)
            .max(0.0);
        let ground = check.ground_clearance.min(
            (2..=N_JOINTS)
                .map(|k| fk.frame_origin(k).z)
                .fold(f64::INFINITY, f64::min)
                - 0.002,
        );
        let grid = CloudGrid::new(check.cloud, check.clearance.max(0.01));
        let unknown = (!check.unknown.is_empty()).then(|| {
            let now = link_clearances(&fk, check.unknown);
            let keep = check.unknown_clearance;
            (
                CloudGrid::new(check.unknown, keep.max(0.01)),
                std::array::from_fn(|k| keep.min(now[k] - 0.002).max(0.0)),
            )
        });
        Motions {
            chain,
            check,
            start: *start,
            near: (links, own, ground),
            fk,
            grid,
            unknown,
            resolution,
        }
    }

    /// Whether the arm may be at `q`.
    pub fn free(&mut self, q: &JointVector) -> bool {
        let (lo, hi) = self.chain.position_limits();
        if (0..N_JOINTS).any(|i| q[i] < lo[i] || q[i] > hi[i]) {
            return false;
        }
        // What the start has, up to NEAR_START; beyond, the full clearance from the cloud, and
        // the arm's distance from itself and the ground rising by ESCAPE_RAMP to the full ones.
        let dist = (q - self.start).amax();
        let up = ESCAPE_RAMP * (dist - NEAR_START).max(0.0);
        let (near_links, near_own, near_ground) = self.near;
        let links = if dist < NEAR_START {
            near_links
        } else {
            [self.check.clearance; N_JOINTS]
        };
        let own = self.check.self_clearance.min(near_own + up);
        let ground = self.check.ground_clearance.min(near_ground + up);
        self.chain.fk_into(q, &mut self.fk);
        (2..=N_JOINTS).all(|k| self.fk.frame_origin(k).z >= ground)
            && (self.check.self_distance)(&self.fk) >= own
            && links_clear(&self.fk, &self.grid, &links)
            && self.unknown.as_ref().is_none_or(|(grid, near)| {
                // No body into space nobody has seen (issue 18), by the clearance the dampers
                // keep from its boundary; near the start, what the start has.
                let keep = if dist < NEAR_START {
                    *near
                } else {
                    [self.check.unknown_clearance; N_JOINTS]
                };
                links_clear(&self.fk, grid, &keep)
            })
    }

    /// Whether the straight joint motion a → b is free (checked from b back to a).
    pub fn edge_free(&mut self, a: &JointVector, b: &JointVector) -> bool {
        let n = (((b - a).amax() / self.resolution).ceil() as usize).max(1);
        (1..=n)
            .rev()
            .all(|i| self.free(&(a + (b - a) * (i as f64 / n as f64))))
    }
}

/// Duration of the straight joint motion q → q + dq: within `fraction` of the joint limits and
/// with no joint origin faster than `max_speed` at the minimum-jerk peak (the links cross space
/// the LiDAR may not have seen, and the dampers must be able to stop them when a scan shows an
/// obstacle).
pub fn leg_duration(
    chain: &Chain,
    q: &JointVector,
    dq: &JointVector,
    limits: (&[f64; N_JOINTS], &[f64; N_JOINTS]),
    fraction: f64,
    max_speed: f64,
) -> f64 {
    let n = ((dq.amax() / 0.03).ceil() as usize).max(1);
    joint_motion_duration(dq, limits.0, limits.1, fraction)
        .max(MIN_JERK_MAX_VEL * sweep_length(chain, q, dq, n) / max_speed)
}

/// Searches, for each of `points` in turn (the first that works wins), postures with the end
/// effector there (position-only IK from `q` and the seed postures) that [`Motions`] allows,
/// and a way to one of them: the fastest straight joint motion, or else (when `rrt_iterations`
/// is positive) a joint-space RRT-Connect (Kuffner & LaValle 2000) from `q` to any of them,
/// its waypoints shortcut greedily.
#[allow(clippy::too_many_arguments)]
pub fn search(
    chain: &Chain,
    q: &JointVector,
    points: &[Vector3<f64>],
    seeds: &[JointVector],
    check: &mut BodyCheck,
    limits: (&[f64; N_JOINTS], &[f64; N_JOINTS]),
    fraction: f64,
    max_step: f64,
    max_speed: f64,
    rrt_iterations: usize,
    rng_seed: u64,
) -> Option<Reconfiguration> {
    let mut motions = Motions::new(chain, check, q, max_step);
    for p in points {
        let mut goals: Vec<JointVector> = Vec::new();
        for seed in std::iter::once(q).chain(seeds.iter()) {
            let Some(qg) = position_ik(chain, p, seed) else {
                continue;
            };
            // Seeds that converge to the same posture need one check.
            if goals.iter().any(|t| (t - qg).amax() < 1e-3) || !motions.free(&qg) {
                continue;
            }
            goals.push(qg);
        }
        let mut best: Option<(f64, JointVector)> = None;
        for g in &goals {
            let d = leg_duration(chain, q, &(g - q), limits, fraction, max_speed);
            if best.is_some_and(|(b, _)| b <= d) {
                continue;
            }
            if motions.edge_free(q, g) {
                best = Some((d, *g));
            }
        }
        if let Some((_, g)) = best {
            return Some(Reconfiguration {
                route: vec![g],
                p_goal: *p,
            });
        }
        if rrt_iterations > 0 && !goals.is_empty() {
            let mut rng = ChaCha8Rng::seed_from_u64(rng_seed);
            if let Some(path) = rrt_connect(&mut motions, q, &goals, rrt_iterations, &mut rng) {
                return Some(Reconfiguration {
                    route: shortcut(&mut motions, &path),
                    p_goal: *p,
                });
            }
        }
    }
    None
}

/// RRT-Connect from `start` to any of `goals` (every goal a root of the second tree), steps of
/// at most 0.15 rad; the path from `start` (excluded) to the goal reached.
pub fn rrt_connect(
    motions: &mut Motions,
    start: &JointVector,
    goals: &[JointVector],
    iterations: usize,
    rng: &mut ChaCha8Rng,
) -> Option<Vec<JointVector>> {
    const STEP: f64 = 0.15;
    let (lo, hi) = motions.chain.position_limits();
    // Nodes (configuration, parent); a root is its own parent.
    let mut trees: [Vec<(JointVector, usize)>; 2] = [
        vec![(*start, 0)],
        goals.iter().enumerate().map(|(i, g)| (*g, i)).collect(),
    ];
    let nearest = |t: &[(JointVector, usize)], p: &JointVector| -> usize {
        (0..t.len())
            .min_by(|&i, &j| {
                (t[i].0 - p)
                    .norm_squared()
                    .total_cmp(&(t[j].0 - p).norm_squared())
            })
            .unwrap_or(0)
    };
    let steer = |a: &JointVector, b: &JointVector| -> JointVector {
        let d = b - a;
        let n = d.amax();
        if n <= STEP {
            *b
        } else {
            a + d * (STEP / n)
        }
    };
    let branch = |t: &[(JointVector, usize)], mut i: usize| -> Vec<JointVector> {
        let mut out = vec![t[i].0];
        while t[i].1 != i {
            i = t[i].1;
            out.push(t[i].0);
        }
        out
    };
    let mut a = 0usize; // the tree that extends this iteration
    for _ in 0..iterations {
        let r = JointVector::from_fn(|i, _| rng.random_range(lo[i]..=hi[i]));
        let ia = nearest(&trees[a], &r);
        let qa = steer(&trees[a][ia].0, &r);
        let from = trees[a][ia].0;
        if motions.edge_free(&from, &qa) {
            trees[a].push((qa, ia));
            let na = trees[a].len() - 1;
            // Greedy connection of the other tree towards qa.
            let b = 1 - a;
            let mut ib = nearest(&trees[b], &qa);
            loop {
                let from = trees[b][ib].0;
                let qb = steer(&from, &qa);
                if !motions.edge_free(&from, &qb) {
                    break;
                }
                trees[b].push((qb, ib));
                ib = trees[b].len() - 1;
                if (qb - qa).amax() < 1e-12 {
                    let (ws, wg) = if a == 0 { (na, ib) } else { (ib, na) };
                    let mut path = branch(&trees[0], ws);
                    path.reverse();
                    path.pop(); // the node where the trees met is in both branches
                    path.extend(branch(&trees[1], wg));
                    path.remove(0); // start
                    return Some(path);
                }
            }
        }
        a = 1 - a;
    }
    None
}

/// Greedy shortcut: from each kept waypoint, jump to the farthest later one in free line of
/// motion.
fn shortcut(motions: &mut Motions, path: &[JointVector]) -> Vec<JointVector> {
    let mut out = Vec::new();
    let mut at = motions.start;
    let mut i = 0;
    while i < path.len() {
        let j = (i..path.len())
            .rev()
            .find(|&j| motions.edge_free(&at, &path[j]))
            .unwrap_or(i);
        out.push(path[j]);
        at = path[j];
        i = j + 1;
    }
    out
}
