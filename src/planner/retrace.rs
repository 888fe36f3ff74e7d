//! The way home in joint space (beyond the thesis; issue "Every solvable scene"): the
//! configurations the arm has driven through are known free for its whole body, where nothing
//! moved since. [`JointTrail`] records them; [`JointTrail::way_back`] turns them into a path
//! from the current configuration back to the first one with every loop cut out; and
//! [`TimedPath`] times that path within the joint limits, without stopping at its corners.
//!
//! Towards home it is the first thing the planner tries, from the moment the target is reached
//! ([`Planner::home_first`]): planned locally, the return took as long as the way out. The
//! planner checks the path against the perceived returns before and while it drives it
//! (something may have moved into it, or a shortcut comes to returns not seen before) and falls
//! back to its local planning when it is blocked, starting the way home again from there.
//!
//! The same follower ([`Following`], [`PathKind`]) drives the reconfiguration's routes: a
//! route is timed as one [`TimedPath`] through its waypoints instead of a rest-to-rest motion
//! per leg, and each leg is checked again as the arm comes to it. Either is planned half a
//! second at a time ([`Plan::continuation`] marks the stretches after the first).

use std::time::Instant;

use nalgebra::Vector3;

use crate::robot::{Chain, Fk, JointVector, N_JOINTS};

use super::reconfigure::{sweep_length, BodyCheck, Motions};
use super::{Plan, Planner, Segment, TABLE_DT};

/// Least joint step between two recorded configurations [rad] (max-norm). At 1 cm the straight
/// motion between neighbours stays within a fraction of a millimetre of the one driven.
pub const TRAIL_SPACING: f64 = 0.01;

/// Two trail configurations this close (max-norm) count as the same place: the way back jumps
/// from the later to the earlier and leaves the loop between them out [rad].
pub const LOOP_TOLERANCE: f64 = 0.01;

/// Largest joint deviation (max-norm) of the simplified way home from the configurations
/// driven, and of the arm's blend at a corner from the corner itself [rad]. A joint-space
/// deviation δ moves no point of the arm by more than δ times the sum of its distances from
/// the joint axes (at most about 0.85 m on the MyCobot280): 4 mm and 2.5 mm.
pub const SIMPLIFY_TOLERANCE: f64 = 0.005;
const CORNER_TOLERANCE: f64 = 0.003;

/// Longest piece of a [`TimedPath`] [rad].
const MAX_PIECE: f64 = 0.02;

/// Most configurations a trail keeps (about 100 rad of joint travel); beyond it the trail
/// stops growing and no way home is offered from it.
const TRAIL_CAPACITY: usize = 10_000;

/// The joint configurations the arm has driven through, [`TRAIL_SPACING`] apart, the first
/// one where the run began.
#[derive(Clone, Debug, Default)]
pub struct JointTrail {
    points: Vec<JointVector>,
    full: bool,
    /// The fastest joint speed measured with the last configuration given [rad/s].
    speed: f64,
}

impl JointTrail {
    /// Records the measured configuration `q` (with its joint velocity `qd`) when it lies
    /// [`TRAIL_SPACING`] or more from the last one recorded.
    pub fn record(&mut self, q: &JointVector, qd: &JointVector) {
        if !q.iter().chain(qd.iter()).all(|v| v.is_finite()) {
            return;
        }
        self.speed = qd.amax();
        if self.full {
            return;
        }
        if self
            .points
            .last()
            .is_some_and(|p| (q - p).amax() < TRAIL_SPACING)
        {
            return;
        }
        if self.points.len() == TRAIL_CAPACITY {
            self.full = true;
            return;
        }
        self.points.push(*q);
    }

    /// The fastest joint speed measured with the last configuration given [rad/s].
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// The first configuration recorded.
    pub fn first(&self) -> Option<&JointVector> {
        self.points.first()
    }

    /// The configurations recorded, in order.
    pub fn points(&self) -> &[JointVector] {
        &self.points
    }

    /// Whether the trail stopped growing at its capacity (it no longer reaches `q`).
    pub fn is_full(&self) -> bool {
        self.full
    }

    /// The way back from `q` (which must lie within [`LOOP_TOLERANCE`] of some recorded
    /// configuration, normally the last) to the first configuration: the trail walked
    /// backwards, jumping from each configuration to the earliest one within
    /// [`LOOP_TOLERANCE`] of it, so that every loop the arm drove is left out. Every step of the
    /// result joins two configurations that are trail neighbours or lie within the tolerance.
    /// `None` when `q` is on no part of the trail.
    pub fn way_back(&self, q: &JointVector) -> Option<Vec<JointVector>> {
        let near = |a: &JointVector, b: &JointVector| (a - b).amax() <= LOOP_TOLERANCE;
        let mut i = self.points.iter().position(|p| near(p, q))?;
        let mut out = vec![*q];
        if (self.points[i] - q).amax() > 0.0 {
            out.push(self.points[i]);
        }
        while i > 0 {
            let here = self.points[i];
            // The earliest configuration near this one (i - 1 is the neighbour otherwise).
            let j = self.points[..i]
                .iter()
                .position(|p| near(p, &here))
                .unwrap_or(i - 1);
            i = j;
            out.push(self.points[i]);
        }
        Some(out)
    }
}

/// The polyline `points` simplified (Douglas–Peucker, iterative): the fewest of its points,
/// first and last kept, such that every dropped point lies within `tolerance` (max-norm) of
/// the straight piece that replaces it.
pub fn simplify(points: &[JointVector], tolerance: f64) -> Vec<JointVector> {
    let n = points.len();
    if n < 3 {
        return points.to_vec();
    }
    let deviation = |p: &JointVector, a: &JointVector, b: &JointVector| {
        let ab = b - a;
        let l2 = ab.norm_squared();
        let s = if l2 > 0.0 {
            ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (a + ab * s)).amax()
    };
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0, n - 1)];
    while let Some((i, j)) = stack.pop() {
        let (k, d) = (i + 1..j)
            .map(|k| (k, deviation(&points[k], &points[i], &points[j])))
            .fold((i, 0.0), |b, c| if c.1 > b.1 { c } else { b });
        if d > tolerance {
            keep[k] = true;
            stack.push((i, k));
            stack.push((k, j));
        }
    }
    points
        .iter()
        .zip(keep)
        .filter_map(|(p, k)| k.then_some(*p))
        .collect()
}

/// Whether the joint motion from `from` through `pts` in turn keeps every link segment
/// `clearance` from `cloud` (within 0.15 rad of `from`, what `from` has less 2 mm): nothing
/// has moved into the way. The arm's self-clearance and the ground are not checked: the arm
/// drove these configurations.
fn clear_of(
    chain: &Chain,
    cloud: &[nalgebra::Vector3<f64>],
    clearance: f64,
    from: &JointVector,
    pts: &[JointVector],
) -> bool {
    let mut no_self = |_: &Fk| f64::INFINITY;
    let mut c = BodyCheck {
        cloud,
        clearance,
        unknown: &[],
        unknown_clearance: 0.0,
        ground_clearance: -1.0,
        self_clearance: 0.0,
        self_distance: &mut no_self,
    };
    let mut m = Motions::new(chain, &mut c, from, 0.03);
    let mut a = *from;
    pts.iter().all(|b| {
        let ok = m.edge_free(&a, b);
        a = *b;
        ok
    })
}

/// The way `path` shortened where a straight joint motion that `motions` allows (the full
/// check of a reconfiguration: it leaves the configurations driven) skips points: from each
/// point kept, the farthest of the points 1, 2, 4, 8, … ahead and the last one that it
/// reaches in a free line. Logarithmically many checks per point kept.
pub fn shortcut(motions: &mut Motions, path: &[JointVector]) -> Vec<JointVector> {
    let n = path.len();
    let mut out = Vec::with_capacity(n);
    let mut i = 0;
    if n > 0 {
        out.push(path[0]);
    }
    while i + 1 < n {
        let mut best = i + 1;
        if motions.edge_free(&path[i], &path[n - 1]) {
            best = n - 1;
        } else {
            let mut step = 2;
            while i + step < n - 1 {
                if motions.edge_free(&path[i], &path[i + step]) {
                    best = i + step;
                }
                step *= 2;
            }
        }
        out.push(path[best]);
        i = best;
    }
    out
}

/// The limits a [`TimedPath`] keeps.
#[derive(Clone, Copy, Debug)]
pub struct PathLimits {
    /// Joint speed limits, already scaled [rad/s].
    pub qd_max: [f64; N_JOINTS],
    /// Joint acceleration limits, already scaled [rad/s²].
    pub qdd_max: [f64; N_JOINTS],
    /// Peak speed of any joint origin [m/s].
    pub origin_speed: f64,
}

/// A joint-space polyline timed within the joint limits: at rest at both ends, passing its
/// corners at a speed the accelerations allow, with constant acceleration along each piece.
///
/// The speed is found as for time-optimal path following on a polyline (forward and backward
/// passes over the corner speeds, e.g. Lynch & Park, *Modern Robotics* §9.4): on piece k with
/// direction u_k (max-norm 1) the path speed v gives q̇ = u_k v, so v ≤ min_j q̇_max,j / |u_kj|
/// and the path acceleration a ≤ min_j q̈_max,j / |u_kj|. A corner turns q̇ by v (u_k − u_{k−1})
/// within the shorter adjacent piece ℓ, which takes v ≤ min_j √(q̈_max,j ℓ / |Δu_j|), and the
/// arm's blend there cuts the corner by about v² Δu_j² / (8 q̈_max,j), which
/// [`CORNER_TOLERANCE`] bounds. Written
/// here, not taken from a crate: the robotics crates of the registry (k, openrr-planner) time
/// joint paths only as splines through few waypoints, and the corner rule must see the
/// recorded trail's short pieces.
#[derive(Clone, Debug)]
pub struct TimedPath {
    points: Vec<JointVector>,
    /// Unit directions of the pieces (max-norm 1) and their lengths [rad].
    dirs: Vec<JointVector>,
    lengths: Vec<f64>,
    /// Path speed at every point [rad/s] (0 at both ends).
    speeds: Vec<f64>,
    /// Time at every point from the start [s].
    times: Vec<f64>,
}

impl TimedPath {
    /// Times `points` (consecutive duplicates are dropped) within `limits`. `None` with fewer
    /// than two distinct points or limits that are not positive.
    pub fn new(chain: &Chain, points: &[JointVector], limits: &PathLimits) -> Option<TimedPath> {
        let ok = |x: f64| x.is_finite() && x > 0.0;
        if !limits.qd_max.iter().chain(&limits.qdd_max).all(|&x| ok(x)) || !ok(limits.origin_speed)
        {
            return None;
        }
        // Long pieces are cut into collinear ones of at most `MAX_PIECE`, so that the speed
        // can peak inside them (the acceleration is constant along each piece).
        let mut pts: Vec<JointVector> = Vec::with_capacity(points.len());
        for p in points {
            let Some(l) = pts.last().copied() else {
                pts.push(*p);
                continue;
            };
            let d = (p - l).amax();
            if d > 1e-9 {
                let m = (d / MAX_PIECE).ceil() as usize;
                pts.extend((1..m).map(|i| l + (p - l) * (i as f64 / m as f64)));
                pts.push(*p);
            }
        }
        if pts.len() < 2 {
            return None;
        }
        let n = pts.len() - 1;
        let lengths: Vec<f64> = (0..n).map(|k| (pts[k + 1] - pts[k]).amax()).collect();
        let dirs: Vec<JointVector> = (0..n).map(|k| (pts[k + 1] - pts[k]) / lengths[k]).collect();
        // Per piece: the speed and acceleration the joints allow, and the origin speed cap.
        let per_joint = |u: &JointVector, lim: &[f64; N_JOINTS]| {
            (0..N_JOINTS)
                .filter(|&j| u[j].abs() > 1e-12)
                .map(|j| lim[j] / u[j].abs())
                .fold(f64::INFINITY, f64::min)
        };
        let v_piece: Vec<f64> = (0..n)
            .map(|k| {
                let sweep = sweep_length(chain, &pts[k], &(pts[k + 1] - pts[k]), 1) / lengths[k];
                let cap = if sweep > 1e-12 {
                    limits.origin_speed / sweep
                } else {
                    f64::INFINITY
                };
                per_joint(&dirs[k], &limits.qd_max).min(cap)
            })
            .collect();
        let a_piece: Vec<f64> = (0..n)
            .map(|k| per_joint(&dirs[k], &limits.qdd_max))
            .collect();
        let mut speeds = vec![0.0; n + 1];
        for k in 1..n {
            let du = dirs[k] - dirs[k - 1];
            let l = lengths[k - 1].min(lengths[k]);
            let corner = (0..N_JOINTS)
                .filter(|&j| du[j].abs() > 1e-12)
                .map(|j| {
                    let a = limits.qdd_max[j];
                    (a * l / du[j].abs())
                        .sqrt()
                        .min((8.0 * a * CORNER_TOLERANCE).sqrt() / du[j].abs())
                })
                .fold(f64::INFINITY, f64::min);
            speeds[k] = v_piece[k - 1].min(v_piece[k]).min(corner);
        }
        for k in 0..n {
            speeds[k + 1] =
                speeds[k + 1].min((speeds[k].powi(2) + 2.0 * a_piece[k] * lengths[k]).sqrt());
        }
        for k in (0..n).rev() {
            speeds[k] =
                speeds[k].min((speeds[k + 1].powi(2) + 2.0 * a_piece[k] * lengths[k]).sqrt());
        }
        let mut times = vec![0.0; n + 1];
        for k in 0..n {
            times[k + 1] = times[k] + 2.0 * lengths[k] / (speeds[k] + speeds[k + 1]).max(1e-12);
        }
        Some(TimedPath {
            points: pts,
            dirs,
            lengths,
            speeds,
            times,
        })
    }

    /// Its duration [s].
    pub fn duration(&self) -> f64 {
        *self
            .times
            .last()
            .expect("a timed path has two points or more")
    }

    /// The points it passes, in order.
    pub fn points(&self) -> &[JointVector] {
        &self.points
    }

    /// The point it ends at.
    pub fn last(&self) -> &JointVector {
        self.points
            .last()
            .expect("a timed path has two points or more")
    }

    /// The time it passes point `k` [s].
    pub fn time_at(&self, k: usize) -> f64 {
        self.times[k.min(self.times.len() - 1)]
    }

    /// The index of the last point passed at time `tau`.
    pub fn piece_at(&self, tau: f64) -> usize {
        let n = self.lengths.len();
        self.times[1..].partition_point(|&t| t <= tau).min(n - 1)
    }

    /// Joint position and velocity at time `tau` from the start (clamped to the ends).
    pub fn sample(&self, tau: f64) -> (JointVector, JointVector) {
        if tau <= 0.0 {
            return (self.points[0], JointVector::zeros());
        }
        if tau >= self.duration() {
            return (*self.last(), JointVector::zeros());
        }
        let k = self.piece_at(tau);
        let dt = self.times[k + 1] - self.times[k];
        let (v0, v1) = (self.speeds[k], self.speeds[k + 1]);
        let a = (v1 - v0) / dt.max(1e-12);
        let s_tau = tau - self.times[k];
        let s = (v0 * s_tau + 0.5 * a * s_tau * s_tau).clamp(0.0, self.lengths[k]);
        let v = v0 + a * s_tau;
        (self.points[k] + self.dirs[k] * s, self.dirs[k] * v)
    }
}

/// Length of the stretch of a followed path each plan drives before the next is checked [s].
const CHUNK: f64 = 0.5;

/// How far ahead of the arm a followed path is checked again at every chunk [s].
const LOOK_AHEAD: f64 = 2.0;

/// Lag behind the timed path beyond which it is timed again from where the arm is [rad].
const LAG: f64 = 0.02;

/// Farther than this from the rest of the path, the arm has left it (the dampers pushed it
/// off): the path is given up and planned anew [rad].
const OFF_PATH: f64 = 0.05;

/// The search's fallback starts the way home only once no joint moves faster than this (at
/// rest; [`Planner::home_first`] does not wait) [rad/s].
const START_SPEED: f64 = 0.2;

/// Least time between two tries of [`Planner::home_first`] towards one goal [s].
const HOME_RETRY: f64 = 0.5;

/// Most starts of [`Planner::home_first`] towards one goal: after each the way home may have
/// been blocked by returns seen on the way (a shortcut leaves the configurations driven).
const HOME_STARTS: u32 = 4;

/// Security distance of the way home beyond the body margin [m]: the configurations were
/// driven, the final approach to the target as close as its floor of 1 cm (the runner's
/// `APPROACH_FLOOR`), so the way back keeps that much, not a route's clearance.
const HOME_D_S: f64 = 0.01;

/// How long the arm holds the last configuration once the path is over [s].
const HOLD: f64 = 0.5;

/// What a followed joint path is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PathKind {
    /// A reconfiguration route found by the search ([`super::reconfigure::search`]): checked
    /// ahead by the route's own checks, at `reconfigure_speed`.
    Route,
    /// The way home along the configurations driven: checked ahead against the perceived
    /// returns only (the arm was there), at `retrace_speed`.
    Home,
}

/// A joint path being followed.
#[derive(Clone, Debug)]
pub struct Following {
    /// The goal it leads to.
    goal: Vector3<f64>,
    kind: PathKind,
    path: TimedPath,
    /// When the path's time starts [s].
    t_start: f64,
    /// The path's own waypoints, and how many of its legs have passed their check (a route's
    /// next leg is checked again as the arm comes to it, as the search checked it).
    vertices: Vec<JointVector>,
    checked: usize,
    /// A route found across unknown space ([`Planner::reconfigure`]): its legs are checked
    /// again as it was found, without the boundary of unknown space.
    pub(super) through_unknown: bool,
}

impl Planner {
    /// Records the measured joint state on the joint trail (every control step).
    pub fn record_joints(&mut self, q: &JointVector, qd: &JointVector) {
        self.joint_trail.record(q, qd);
    }

    /// The time the mission ends [s]: [`Planner::home_first`] starts no way home that would
    /// end later (the local planner may be quicker, and the search's fallback still has it).
    pub fn set_deadline(&mut self, t: f64) {
        self.deadline = t;
    }

    /// The limits a followed path of `kind` is timed within.
    fn path_limits(&self, kind: PathKind) -> PathLimits {
        let f = self.params.limit_fraction;
        PathLimits {
            qd_max: self.limits.qd_max.map(|v| v * f),
            qdd_max: self.limits.qdd_max.map(|v| v * f),
            origin_speed: match kind {
                PathKind::Route => self.params.reconfigure_speed,
                PathKind::Home => self.params.retrace_speed,
            },
        }
    }

    /// Starts following `points` (from the current configuration, the first) towards `goal`
    /// at `t`, timed for `kind`; false when they cannot be timed (one point).
    pub(super) fn start_following(
        &mut self,
        goal: &Vector3<f64>,
        t: f64,
        kind: PathKind,
        points: &[JointVector],
    ) -> bool {
        let limits = self.path_limits(kind);
        self.following = TimedPath::new(&self.chain, points, &limits).map(|path| Following {
            goal: *goal,
            kind,
            path,
            t_start: t,
            // The search checked the first leg just now; the way home is checked ahead
            // instead and keeps no waypoints.
            vertices: match kind {
                PathKind::Route => points.to_vec(),
                PathKind::Home => Vec::new(),
            },
            checked: 1,
            through_unknown: false,
        });
        self.following.is_some()
    }

    /// Starts the way home in joint space when `goal` is where the run began: the
    /// configurations driven, backwards from `q` with their loops cut out ([`JointTrail::
    /// way_back`]), when the perceived returns (`check.cloud`) leave them free; simplified and
    /// shortened where the route checks allow ([`simplify`], [`shortcut`]). Only from rest
    /// when `from_rest`.
    pub(super) fn start_homeward(
        &mut self,
        q: &JointVector,
        goal: &Vector3<f64>,
        t: f64,
        check: &mut BodyCheck,
        from_rest: bool,
    ) -> bool {
        let pp = &self.params;
        let Some(first) = self.joint_trail.first() else {
            return false;
        };
        let home = self.chain.fk(first).ee_position();
        if !pp.retrace_joints
            || (home - goal).norm() > pp.retrace_within
            || (from_rest && self.joint_trail.speed() > START_SPEED)
        {
            return false;
        }
        let Some(back) = self.joint_trail.way_back(q) else {
            return false;
        };
        if !clear_of(
            &self.chain,
            check.cloud,
            self.home_clearance(check),
            q,
            &back,
        ) {
            return false;
        }
        let simple = simplify(&back, SIMPLIFY_TOLERANCE);
        let short = shortcut(&mut Motions::new(&self.chain, check, q, 0.03), &simple);
        self.start_following(goal, t, PathKind::Home, &short)
    }

    /// What the way home is checked with: every link segment [`HOME_D_S`] beyond the body
    /// margin from the returns, less 2 mm, the clearance its chunks' dampers keep.
    fn home_clearance(&self, check: &BodyCheck) -> f64 {
        let body_margin = check.clearance - self.params.reconfigure_clearance;
        body_margin + HOME_D_S.min(self.params.reconfigure_clearance) - 0.002
    }

    /// Towards home, the way the arm came before anything else (issue "Every solvable scene"):
    /// the configurations driven are known free where nothing moved, and they are checked
    /// against the returns as the arm comes to them. Tried every [`HOME_RETRY`] while no path
    /// is followed, started up to [`HOME_STARTS`] times per goal, also while the arm still
    /// moves (the MPC brakes it onto the path, which starts from rest where the arm is), and
    /// only when it ends before the deadline ([`Planner::set_deadline`]). `None`: not home,
    /// not due, blocked or too long; then the local planner goes on, with the way home as the
    /// search's fallback.
    pub(super) fn home_first(
        &mut self,
        q: &JointVector,
        goal: &Vector3<f64>,
        t: f64,
        check: &mut BodyCheck,
    ) -> Option<Plan> {
        let home = self.chain.fk(self.joint_trail.first()?).ee_position();
        if !self.params.retrace_joints || (home - goal).norm() > self.params.retrace_within {
            return None;
        }
        let (starts, last) = match self.homeward {
            Some((g, starts, last)) if (g - goal).norm() <= 1e-9 => (starts, last),
            _ => (0, f64::NEG_INFINITY),
        };
        if starts >= HOME_STARTS || t - last < HOME_RETRY {
            return None;
        }
        let mut started = self.start_homeward(q, goal, t, check, false);
        if started
            && self
                .following
                .as_ref()
                .is_some_and(|f| t + f.path.duration() > self.deadline)
        {
            self.following = None;
            started = false;
        }
        self.homeward = Some((*goal, starts + u32::from(started), t));
        if !started {
            return None;
        }
        self.follow(q, goal, t, check)
    }

    /// The next chunk of the path being followed towards `goal`, while it is free ahead:
    /// timed again from where the arm is when it lags; given up (`None`) when something is in
    /// its way or the arm was pushed off it.
    pub(super) fn follow(
        &mut self,
        q: &JointVector,
        goal: &Vector3<f64>,
        t: f64,
        check: &mut BodyCheck,
    ) -> Option<Plan> {
        let t_start = Instant::now();
        let f = self.following.take()?;
        if (f.goal - goal).norm() > 1e-9 {
            return None;
        }
        let mut f = self.catch_up(f, q, t)?;
        let tau = t - f.t_start;
        // A route that ended at a staging point beside the goal (`reconfigure::staging_points`)
        // hands over to the local planner's final approach; one that ended at the goal holds it.
        if f.kind == PathKind::Route
            && tau >= f.path.duration()
            && (self.chain.fk(f.path.last()).ee_position() - goal).norm()
                > 2.0 * self.params.stall_progress
        {
            return None;
        }
        let free = match f.kind {
            PathKind::Home => {
                let pts = f.path.points();
                let k0 = f.path.piece_at(tau.min(f.path.duration()));
                let k1 = (f.path.piece_at(tau + LOOK_AHEAD) + 1).min(pts.len() - 1);
                let ahead = &pts[(k0 + 1).min(k1)..=k1];
                clear_of(
                    &self.chain,
                    check.cloud,
                    self.home_clearance(check),
                    q,
                    ahead,
                )
            }
            PathKind::Route => self.check_legs(&mut f, q, tau, check),
        };
        if !free {
            return None;
        }
        let plan = self.chunk(&f, t, t_start);
        self.following = Some(f);
        Some(plan)
    }

    /// Checks the legs of route `f` that the next chunk (from path time `tau`) comes to, by the
    /// route's checks from `q`; false when one is blocked.
    fn check_legs(
        &self,
        f: &mut Following,
        q: &JointVector,
        tau: f64,
        check: &mut BodyCheck,
    ) -> bool {
        // A route found across unknown space is checked as it was found: without its boundary.
        let unknown = check.unknown;
        if f.through_unknown {
            check.unknown = &[];
        }
        let mut m = Motions::new(&self.chain, check, q, 0.03);
        let mut free = true;
        while free && f.checked + 1 < f.vertices.len() {
            let v = f.vertices[f.checked];
            let reached_at = f
                .path
                .points()
                .iter()
                .position(|p| (p - v).amax() < 1e-12)
                .map_or(0.0, |k| f.path.time_at(k));
            if reached_at > tau + CHUNK {
                break;
            }
            free = m.edge_free(&v, &f.vertices[f.checked + 1]);
            f.checked += usize::from(free);
        }
        drop(m);
        check.unknown = unknown;
        free
    }

    /// `f`, timed again from rest at `q` when the arm lags behind it by more than [`LAG`]
    /// (from the nearest point ahead); `None` when the arm is off the path.
    fn catch_up(&self, mut f: Following, q: &JointVector, t: f64) -> Option<Following> {
        let tau = t - f.t_start;
        let (q_ref, _) = f.path.sample(tau);
        if (q - q_ref).amax() <= LAG {
            return Some(f);
        }
        let pts = f.path.points();
        let k0 = f.path.piece_at(tau.min(f.path.duration()));
        let (k, d) = (k0..pts.len())
            .map(|k| (k, (pts[k] - q).amax()))
            .fold((k0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b });
        if d > OFF_PATH {
            return None;
        }
        let limits = self.path_limits(f.kind);
        let last = *f.path.last();
        let rest: Vec<JointVector> = std::iter::once(*q)
            .chain(pts[k..].iter().copied())
            .collect();
        f.path = TimedPath::new(&self.chain, &rest, &limits)
            .or_else(|| TimedPath::new(&self.chain, &[*q, last], &limits))
            .or_else(|| TimedPath::new(&self.chain, &[*q, last, last], &limits))?;
        f.t_start = t;
        Some(f)
    }

    /// The plan that drives `f` from `t` for [`CHUNK`] (or holds its end for [`HOLD`]).
    fn chunk(&self, f: &Following, t: f64, t_start: Instant) -> Plan {
        let pp = &self.params;
        let tau = t - f.t_start;
        let end = f.path.duration();
        let (t0, t1) = if tau >= end {
            (end, end + HOLD)
        } else {
            (tau, (tau + CHUNK).min(end))
        };
        let n = (((t1 - t0) / TABLE_DT).ceil() as usize).max(1);
        let dt = (t1 - t0) / n as f64;
        let samples: Vec<(JointVector, JointVector)> =
            (0..=n).map(|i| f.path.sample(t0 + i as f64 * dt)).collect();
        let segment = Segment::joint_table(&self.chain, t, &samples, dt);
        let p_end = self.chain.fk(f.path.last()).ee_position();
        let d_s = match f.kind {
            PathKind::Route => pp.d_security - pp.relax_inside,
            PathKind::Home => HOME_D_S,
        }
        .min(pp.reconfigure_clearance - 0.002);
        Plan {
            segment,
            temp_target: p_end,
            target_inside: false,
            visible: false,
            polytope: None,
            no_free_space: None,
            // The dampers must let the arm keep the clearance the route was checked with.
            d_influence: d_s + (pp.d_influence - pp.d_security),
            d_security: d_s,
            max_cos: pp.max_cos,
            time_law_s: t1 - t0,
            ik_residual: 0.0,
            polytope_time_s: 0.0,
            total_time_s: t_start.elapsed().as_secs_f64(),
            reconfiguration: true,
            continuation: t > f.t_start,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{LidarParams, MotionLimits, PlannerParams};
    use crate::planner::reconfigure::link_clearances;
    use crate::robot::Workspace;

    /// An L-shaped way out (joint 1, then joint 2) with a detour on joint 3 and back, recorded
    /// as the runner records it, ending at rest.
    fn planner_after_an_l() -> (Planner, [JointVector; 3]) {
        let chain = Chain::mycobot280();
        let params = PlannerParams {
            retrace_joints: true,
            ..Default::default()
        };
        let mut planner = Planner::new(
            chain,
            Workspace::mycobot280(),
            params,
            LidarParams::default(),
            MotionLimits::default(),
        )
        .unwrap();
        let q0 = JointVector::from_column_slice(&[
            1.396,
            0.0,
            std::f64::consts::FRAC_PI_8,
            0.0,
            -std::f64::consts::FRAC_PI_2,
            0.0,
        ]);
        let qa = q0 + JointVector::from_column_slice(&[-1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let q1 = qa + JointVector::from_column_slice(&[0.0, 0.5, 0.0, 0.0, 0.0, 0.0]);
        let detour = q1 + JointVector::from_column_slice(&[0.0, 0.0, 0.3, 0.0, 0.0, 0.0]);
        for (a, b) in [(q0, qa), (qa, q1), (q1, detour), (detour, q1)] {
            for i in 0..=100 {
                // Each leg in 1 s.
                planner.record_joints(&(a + (b - a) * (i as f64 / 100.0)), &(b - a));
            }
        }
        planner.record_joints(&q1, &JointVector::zeros());
        (planner, [q0, qa, q1])
    }

    #[test]
    fn the_way_home_retraces_the_way_out_where_a_shortcut_is_blocked() {
        let (mut planner, [q0, qa, q1]) = planner_after_an_l();
        let chain = Chain::mycobot280();
        let goal = chain.fk(&q0).ee_position();
        // A return where the straight joint motion home puts the end effector halfway.
        let cloud = [chain.fk(&((q0 + q1) * 0.5)).ee_position()];
        // The L itself keeps every link more than the check's 4.5 cm from it.
        for i in 0..=200 {
            let q = if i <= 100 {
                q0 + (qa - q0) * (i as f64 / 100.0)
            } else {
                qa + (q1 - qa) * ((i - 100) as f64 / 100.0)
            };
            let c = link_clearances(&chain.fk(&q), &cloud);
            assert!(c.iter().all(|&d| d > 0.047), "{c:?} at {i}");
        }
        let mut no_self = |_: &Fk| f64::INFINITY;
        let mut check = cloud_check(&cloud, &mut no_self);
        assert!(planner.start_homeward(&q1, &goal, 5.0, &mut check, true));
        let plan = planner.follow(&q1, &goal, 5.0, &mut check).unwrap();
        assert!(plan.reconfiguration);
        let (q_start, _) = plan.segment.sample_joints(5.0).unwrap();
        assert!((q_start - q1).amax() < 1e-9);
        let pts = planner.following.as_ref().unwrap().path.points().to_vec();
        assert!((pts[pts.len() - 1] - q0).amax() < 1e-12);
        // By the corner, not the blocked diagonal; the detour is cut out.
        assert!(pts.iter().any(|p| (p - qa).amax() < 0.02));
        assert!(pts.iter().all(|p| (p[2] - q0[2]).abs() < 0.02));
        // The plan drives half a second of it, from rest.
        assert!((plan.segment.duration - CHUNK).abs() < 1e-9);
    }

    #[test]
    fn towards_home_the_way_back_comes_first_not_after_a_stall() {
        let (mut planner, [q0, _, q1]) = planner_after_an_l();
        let chain = Chain::mycobot280();
        let home = chain.fk(&q0).ee_position();
        let mut no_self = |_: &Fk| f64::INFINITY;
        let mut check = cloud_check(&[], &mut no_self);
        // Towards another goal, nothing before the stall clock runs out: local planning.
        let elsewhere = home + Vector3::new(0.1, 0.0, 0.0);
        assert!(planner
            .reconfigure(&q1, &elsewhere, 5.0, &mut check)
            .is_none());
        // Towards home, at once: the first plan drives the way back.
        let plan = planner.reconfigure(&q1, &home, 5.0, &mut check).unwrap();
        assert!(plan.reconfiguration);
        let f = planner.following.as_ref().unwrap();
        assert_eq!(f.kind, PathKind::Home);
        assert!((f.path.last() - q0).amax() < 1e-12);
        // Given up (say, blocked ahead): started again after HOME_RETRY, HOME_STARTS times.
        planner.following = None;
        assert!(planner.reconfigure(&q1, &home, 5.2, &mut check).is_none());
        for k in 1..HOME_STARTS {
            planner.following = None;
            let t = 5.0 + k as f64 * HOME_RETRY;
            assert!(planner.reconfigure(&q1, &home, t, &mut check).is_some());
        }
        planner.following = None;
        assert!(planner.reconfigure(&q1, &home, 60.0, &mut check).is_none());
    }

    #[test]
    fn no_way_home_is_started_first_that_would_end_after_the_deadline() {
        let (mut planner, [q0, _, q1]) = planner_after_an_l();
        let chain = Chain::mycobot280();
        let home = chain.fk(&q0).ee_position();
        let mut no_self = |_: &Fk| f64::INFINITY;
        let mut check = cloud_check(&[], &mut no_self);
        let mut free = planner.clone();
        assert!(free.reconfigure(&q1, &home, 5.0, &mut check).is_some());
        let duration = free.following.as_ref().unwrap().path.duration();
        planner.set_deadline(5.0 + duration - 0.01);
        assert!(planner.reconfigure(&q1, &home, 5.0, &mut check).is_none());
        assert!(planner.following.is_none());
        // With time enough it starts.
        planner.set_deadline(5.5 + duration);
        assert!(planner.reconfigure(&q1, &home, 5.5, &mut check).is_some());
    }

    #[test]
    fn the_way_home_comes_first_also_while_moving_and_is_retried_when_blocked() {
        let (mut planner, [q0, qa, q1]) = planner_after_an_l();
        let chain = Chain::mycobot280();
        let home = chain.fk(&q0).ee_position();
        let mut no_self = |_: &Fk| f64::INFINITY;
        let mut moving = planner.clone();
        moving.record_joints(&q1, &JointVector::repeat(1.0));
        let mut check = cloud_check(&[], &mut no_self);
        assert!(
            moving
                .reconfigure(&q1, &home, 5.0, &mut check)
                .unwrap()
                .reconfiguration
        );
        // Something on the way out's corner: not started; tried again HOME_RETRY later.
        let cloud = [chain.fk(&qa).ee_position()];
        check.cloud = &cloud;
        assert!(planner.reconfigure(&q1, &home, 5.0, &mut check).is_none());
        check.cloud = &[];
        assert!(planner.reconfigure(&q1, &home, 5.2, &mut check).is_none());
        let plan = planner
            .reconfigure(&q1, &home, 5.0 + HOME_RETRY, &mut check)
            .unwrap();
        assert!(plan.reconfiguration);
    }

    #[test]
    fn no_way_home_is_started_through_a_return_on_it_or_while_moving() {
        let (mut planner, [q0, qa, q1]) = planner_after_an_l();
        let chain = Chain::mycobot280();
        let goal = chain.fk(&q0).ee_position();
        // Something moved onto the corner of the way out.
        let cloud = [chain.fk(&qa).ee_position()];
        let mut no_self = |_: &Fk| f64::INFINITY;
        let mut check = cloud_check(&cloud, &mut no_self);
        assert!(!planner.start_homeward(&q1, &goal, 5.0, &mut check, true));
        // Not towards another goal, and not while a joint moves.
        check.cloud = &[];
        let elsewhere = goal + Vector3::new(0.1, 0.0, 0.0);
        assert!(!planner.start_homeward(&q1, &elsewhere, 5.0, &mut check, true));
        let moved = q1 + JointVector::repeat(0.01);
        planner.record_joints(&moved, &JointVector::repeat(1.0));
        assert!(!planner.start_homeward(&moved, &goal, 5.0, &mut check, true));
    }

    /// A check against `cloud` only: 4.5 cm from the link segments, no ground, no self.
    fn cloud_check<'a>(
        cloud: &'a [Vector3<f64>],
        no_self: &'a mut dyn FnMut(&Fk) -> f64,
    ) -> BodyCheck<'a> {
        BodyCheck {
            cloud,
            clearance: 0.045,
            unknown: &[],
            unknown_clearance: 0.0,
            ground_clearance: -1.0,
            self_clearance: 0.0,
            self_distance: no_self,
        }
    }

    fn limits() -> ([f64; 6], [f64; 6]) {
        ([2.0; 6], [10.0; 6])
    }

    #[test]
    fn a_trail_keeps_configurations_a_spacing_apart() {
        let mut t = JointTrail::default();
        for i in 0..=100 {
            t.record(
                &JointVector::repeat(i as f64 * 0.001),
                &JointVector::zeros(),
            );
        }
        // About 0.01 apart (ten or eleven points, as the sums round), none closer.
        let n = t.points().len();
        assert!((10..=11).contains(&n), "{n}");
        assert!(t
            .points()
            .windows(2)
            .all(|w| (w[1] - w[0]).amax() >= TRAIL_SPACING));
        t.record(&JointVector::repeat(f64::NAN), &JointVector::zeros());
        assert_eq!(t.points().len(), n);
    }

    #[test]
    fn the_way_back_leaves_a_loop_out() {
        // Out along joint 0 to 0.5, a detour on joint 1 and back to the same place, on to 0.8.
        let mut t = JointTrail::default();
        let q = |a: f64, b: f64| JointVector::from_column_slice(&[a, b, 0.0, 0.0, 0.0, 0.0]);
        for i in 0..=50 {
            t.record(&q(i as f64 * 0.01, 0.0), &JointVector::zeros());
        }
        for i in 1..=30 {
            t.record(&q(0.5, i as f64 * 0.01), &JointVector::zeros());
        }
        for i in (0..30).rev() {
            t.record(&q(0.5, i as f64 * 0.01), &JointVector::zeros());
        }
        for i in 51..=80 {
            t.record(&q(i as f64 * 0.01, 0.0), &JointVector::zeros());
        }
        let back = t.way_back(&q(0.8, 0.0)).unwrap();
        // No configuration of the detour (joint 1 beyond the tolerance) is on the way back.
        assert!(back.iter().all(|p| p[1].abs() <= LOOP_TOLERANCE + 1e-12));
        assert_eq!(back.first().unwrap(), &q(0.8, 0.0));
        assert_eq!(back.last().unwrap(), &q(0.0, 0.0));
        // Every step is short: neighbours on the trail or within the tolerance.
        assert!(back
            .windows(2)
            .all(|w| (w[1] - w[0]).amax() <= 0.02 + 1e-12));
        // A configuration on no part of the trail has no way back.
        assert!(t.way_back(&q(0.3, 0.3)).is_none());
    }

    #[test]
    fn a_timed_path_keeps_the_limits_and_rests_at_both_ends() {
        let chain = Chain::mycobot280();
        let (qd, qdd) = limits();
        let lim = PathLimits {
            qd_max: qd,
            qdd_max: qdd,
            origin_speed: 10.0,
        };
        // An L-shaped polyline of 1 cm pieces: joint 0 to 0.6, then joint 1 to 0.4.
        let mut pts = Vec::new();
        for i in 0..=60 {
            pts.push(JointVector::from_column_slice(&[
                i as f64 * 0.01,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ]));
        }
        for i in 1..=40 {
            pts.push(JointVector::from_column_slice(&[
                0.6,
                i as f64 * 0.01,
                0.0,
                0.0,
                0.0,
                0.0,
            ]));
        }
        let p = TimedPath::new(&chain, &pts, &lim).unwrap();
        let tf = p.duration();
        assert!(tf > 0.0 && tf.is_finite());
        assert_eq!(p.sample(0.0).1, JointVector::zeros());
        assert_eq!(p.sample(tf).0, *pts.last().unwrap());
        // Sampled finely: velocity within the limit, the finite-difference velocity agrees
        // with the sampled one, the acceleration within the limit away from the corner.
        let dt = 1e-4;
        let mut prev = p.sample(0.0);
        let mut t = dt;
        while t < tf {
            let s = p.sample(t);
            assert!(s.1.amax() <= 2.0 + 1e-9, "speed {} at {t}", s.1.amax());
            let fd = (s.0 - prev.0) / dt;
            let acc = (s.1 - prev.1) / dt;
            let corner = (p.time_at(60) - t).abs() < 2.0 * dt;
            assert!(
                corner || (fd - s.1).amax() < 0.05,
                "velocity {fd} vs {} at {t}",
                s.1
            );
            assert!(
                corner || acc.amax() <= 10.0 + 1e-6,
                "acceleration {} at {t}",
                acc.amax()
            );
            prev = s;
            t += dt;
        }
        // The corner is passed slowly: the jump of q̇ there is what 10 rad/s² gives in 1 cm.
        let (_, v) = p.sample(p.time_at(60));
        assert!(v.amax() <= (10.0f64 * 0.01).sqrt() + 1e-9);
        // Faster than rest-to-rest pieces: the two straight moves at full limits take longer.
        let rest_to_rest = 2.0 * (0.6f64 / 10.0).sqrt() + 2.0 * (0.4f64 / 10.0).sqrt();
        assert!(tf < rest_to_rest + 0.1, "{tf} against {rest_to_rest}");
    }

    #[test]
    fn a_timed_path_refuses_what_it_cannot_time() {
        let chain = Chain::mycobot280();
        let (qd, qdd) = limits();
        let lim = PathLimits {
            qd_max: qd,
            qdd_max: qdd,
            origin_speed: 0.3,
        };
        let q = JointVector::repeat(0.1);
        assert!(TimedPath::new(&chain, &[q, q], &lim).is_none());
        let bad = [f64::NAN; 6];
        let lim_bad = PathLimits { qd_max: bad, ..lim };
        assert!(TimedPath::new(&chain, &[q, q * 2.0], &lim_bad).is_none());
    }
}
