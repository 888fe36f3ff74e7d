//! The local path planner (§3.3): Algorithm 3.5 as one [`Planner::plan`] call — the free-space
//! polytope (Alg. 3.2), the temporary target (Alg. 3.3), the orientation (Alg. 3.4) and a
//! minimum-jerk segment, lengthened to fit the joint limits. It sees only the [`Scan`] and the
//! robot's own state.

pub mod cloud_grid;
pub mod map;
pub mod polytope;
pub mod printed;
pub mod reconfigure;
pub mod retrace;
pub mod sphere;
pub mod target;
pub mod trajectory;

use std::time::Instant;

use nalgebra::{Vector3, Vector6};

pub use map::FreeSpaceMap;
pub use polytope::{NoFreeSpace, Polytope, PolytopeBuilder};
pub use reconfigure::BodyCheck;
pub use target::{orientation_toward, temp_target, TempTarget};
pub use trajectory::{JointPath, PoseSample, Segment};

use crate::params::{LidarParams, MotionLimits, OrientToward, PlannerParams};
use crate::perception::Scan;
use crate::robot::{Chain, JointVector, Workspace};
use crate::Result;

/// How far the polytope must keep from each return (its inflation δ) [m]. Every reading may lie
/// up to d_res beyond the surface (distances are rounded up), so δ ≥ d_res. Where a return sits on
/// a silhouette — a neighbouring ray on the scan grid missed, or returned from a depth farther than
/// the surface could slope between the two rays — an edge or corner can hide in the gap, up to
/// one ray gap ρ·2 sin(Δ/2) wide: there δ adds that gap. Inside a surface seen by all four
/// neighbouring rays the surface between them is known to within d_res.
#[allow(clippy::needless_range_loop)] // k is the ray index of the grid: row, column, neighbours
pub fn return_inflation(scan: &Scan, lidar: &LidarParams, out: &mut Vec<f64>) {
    let n = scan.len();
    out.clear();
    out.resize(n, 0.0);
    let (na, ne) = (lidar.n_azimuth(), lidar.n_elevation());
    let grid = na * ne == n;
    let step = lidar
        .azimuth_step_deg
        .max(lidar.elevation_step_deg)
        .to_radians();
    let gap = 2.0 * (step / 2.0).sin();
    let full_turn = lidar.azimuth_fov_deg >= 360.0 - 1e-9;
    for k in 0..n {
        if !scan.is_return(k) {
            continue;
        }
        let d = scan.distances[k];
        let edge = if grid {
            let (e, a) = (k / na, k % na);
            let mut nb = [None; 4];
            if a + 1 < na {
                nb[0] = Some(k + 1);
            } else if full_turn {
                nb[0] = Some(e * na);
            }
            if a > 0 {
                nb[1] = Some(k - 1);
            } else if full_turn {
                nb[1] = Some(e * na + na - 1);
            }
            if e + 1 < ne {
                nb[2] = Some(k + na);
            }
            if e > 0 {
                nb[3] = Some(k - na);
            }
            // Depth change a surface sloped up to ~63° off the ray can make over one gap.
            let slope = 2.0 * d * gap + lidar.d_res;
            nb.iter().any(|j| match j {
                Some(j) => !scan.hit[*j] || (scan.distances[*j] - d).abs() > slope,
                None => true,
            })
        } else {
            true
        };
        out[k] = lidar.d_res + if edge { d * gap } else { 0.0 };
    }
}

/// IK position residual [m] below which a segment counts as followable along its path. Damped
/// least squares converges to ~1e-12 m where the arm is well conditioned and stalls at ~1e-5 m
/// near singular configurations, where the joint rates a straight segment asks for grow
/// without bound: such stretches are not timed (the MPC's limits take over there).
const IK_TOLERANCE: f64 = 1e-6;

/// Sample spacing of tabulated segments [s] (T_s of Table 4.3; `Segment::sample` interpolates
/// between samples, so any control period can read them).
const TABLE_DT: f64 = 0.01;

/// A segment end the planner considered, with its resolved joint path and the duration that
/// path needs within the joint limits.
struct Candidate {
    end: Vector6<f64>,
    path: JointPath,
    need: f64,
}

impl Candidate {
    /// The whole path can be followed in position.
    fn good(&self) -> bool {
        self.path.residual < IK_TOLERANCE
    }

    /// Followable beats unfollowable; among followable, faster; among unfollowable, the
    /// smaller residual.
    fn better_than(&self, other: &Candidate) -> bool {
        match (self.good(), other.good()) {
            (true, false) => true,
            (false, true) => false,
            (true, true) => self.need < other.need,
            (false, false) => self.path.residual < other.path.residual,
        }
    }
}

/// One planner call's result.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The segment (X_D, Ẋ_D): sample it with [`Segment::sample`] / [`Segment::samples`].
    pub segment: Segment,
    /// The temporary target (the target itself when it lies in the polytope).
    pub temp_target: Vector3<f64>,
    /// Whether the target lies inside the polytope.
    pub target_inside: bool,
    /// Whether the target was visible (Alg. 3.3's check).
    pub visible: bool,
    /// The free-space polytope, `None` when none could be grown (then the segment holds).
    pub polytope: Option<Polytope>,
    /// Why no polytope could be grown.
    pub no_free_space: Option<NoFreeSpace>,
    /// Influence distance d_i the MPC must use with this segment (relaxed when the target is
    /// inside) [m].
    pub d_influence: f64,
    /// Security distance d_s the MPC must use with this segment, likewise [m].
    pub d_security: f64,
    /// max_cos used (decays while the end effector is stuck near an obstacle).
    pub max_cos: f64,
    /// Duration from the time law, and the final one after lengthening [s].
    pub time_law_s: f64,
    /// Largest IK residual found while checking the segment against the joint limits.
    pub ik_residual: f64,
    /// Wall time of the polytope [s].
    pub polytope_time_s: f64,
    /// Wall time of the whole call [s].
    pub total_time_s: f64,
    /// A joint-space reconfiguration ([`Planner::reconfigure`]) instead of Alg. 3.5's segment.
    pub reconfiguration: bool,
    /// The next stretch of a joint path already being followed (a route or the way home is
    /// planned half a second at a time): not a new segment.
    pub continuation: bool,
}

/// The planner: parameters, the workspace, reused buffers, and the state Algorithm 3.5 carries
/// between calls (flag₁) plus the free-space map.
#[derive(Clone, Debug)]
pub struct Planner {
    /// The planner's settings.
    pub params: PlannerParams,
    /// The LiDAR the scans come from (its ray spacing inflates the returns).
    pub lidar: LidarParams,
    /// The controller's joint limits the segments are timed within.
    pub limits: MotionLimits,
    chain: Chain,
    workspace: Workspace,
    builder: PolytopeBuilder,
    inflation: Vec<f64>,
    /// flag₁ of Algorithm 3.5 (1 = not stuck).
    pub flag1: u32,
    /// Every polytope grown so far (the free space seen, for drawing).
    pub map: FreeSpaceMap,
    /// Stall clock: the goal it runs for, the closest distance to it so far and when it was
    /// reached (see `PlannerParams::stall_time`).
    stall: Option<(Vector3<f64>, f64, f64)>,
    /// The end-effector poses ([p; ZYZ]) at the start of every plan so far, 5 mm apart or
    /// more: consecutive points are joined by a segment inside a polytope of their time, so the
    /// trail is a path the arm has already driven (see [`Planner::retrace`]).
    pub trail: Vec<Vector6<f64>>,
    /// Pointing directions tried when neither Alg. 3.4's orientation nor the current one is
    /// reachable at the temporary target.
    orientation_candidates: Vec<Vector3<f64>>,
    /// Whether the last plan aimed straight at the goal (visible or inside).
    last_direct: bool,
    /// The goal being retraced to and the trail index of the last point aimed at.
    retrace_cursor: Option<(Vector3<f64>, usize)>,
    /// Seed postures of the reconfiguration search and the time of its last try.
    reconfigure_seeds: Vec<JointVector>,
    last_reconfigure: f64,
    /// The number of route searches so far (each RRT's seed).
    searches: u64,
    /// The configuration at the first plan.
    first_q: Option<JointVector>,
    /// The configurations driven ([`Planner::record_joints`]) and the joint path being
    /// followed: a route or the way home (see [`retrace`]).
    joint_trail: retrace::JointTrail,
    following: Option<retrace::Following>,
    /// The goal [`Planner::home_first`] last tried, how often it started the way home
    /// towards it and when it last tried.
    homeward: Option<(Vector3<f64>, u32, f64)>,
    /// When the mission ends [s] (infinite: never): a way home that cannot be driven by then
    /// is not started first ([`Planner::home_first`]).
    deadline: f64,
}

impl Planner {
    /// A planner for `chain` within the workspace W, with its settings, the LiDAR and the
    /// controller's limits (all validated).
    pub fn new(
        chain: Chain,
        workspace: Workspace,
        params: PlannerParams,
        lidar: LidarParams,
        limits: MotionLimits,
    ) -> Result<Planner> {
        params.validate()?;
        lidar.validate()?;
        let builder = PolytopeBuilder::new(params.n_vertices)?;
        Ok(Planner {
            lidar,
            limits,
            workspace,
            builder,
            inflation: Vec::new(),
            flag1: 1,
            map: FreeSpaceMap::default(),
            stall: None,
            trail: Vec::new(),
            retrace_cursor: None,
            last_direct: false,
            orientation_candidates: crate::robot::workspace::fibonacci_sphere(32),
            reconfigure_seeds: reconfigure::seed_postures(&chain, params.reconfigure_seeds),
            last_reconfigure: f64::NEG_INFINITY,
            searches: 0,
            first_q: None,
            joint_trail: retrace::JointTrail::default(),
            following: None,
            homeward: None,
            deadline: f64::INFINITY,
            chain,
            params,
        })
    }

    /// The workspace W in use.
    pub fn workspace(&self) -> &Workspace {
        &self.workspace
    }

    /// Algorithm 3.2 alone: the polytope around `p` from `scan`.
    pub fn polytope(
        &mut self,
        scan: &Scan,
        p: &Vector3<f64>,
    ) -> std::result::Result<Polytope, NoFreeSpace> {
        let step = self
            .lidar
            .azimuth_step_deg
            .max(self.lidar.elevation_step_deg)
            .to_radians();
        if self.params.inflate_returns {
            return_inflation(scan, &self.lidar, &mut self.inflation);
        }
        let inflate = self
            .params
            .inflate_returns
            .then_some((self.inflation.as_slice(), step));
        self.builder.build(
            scan,
            p,
            &self.workspace,
            self.params.d_step,
            self.lidar.range,
            inflate,
        )
    }

    /// Whether the end effector has made no progress towards `goal` for `stall_time` (the
    /// clock restarts when the goal changes or the distance drops by `stall_progress`).
    fn stalled(&mut self, p_ee: &Vector3<f64>, goal: &Vector3<f64>, t: f64) -> bool {
        let d = (p_ee - goal).norm();
        match &mut self.stall {
            Some((g, best, since)) if (*g - goal).norm() < 1e-9 => {
                if d < *best - self.params.stall_progress {
                    *best = d;
                    *since = t;
                    false
                } else {
                    t - *since >= self.params.stall_time
                }
            }
            _ => {
                self.stall = Some((*goal, d, t));
                false
            }
        }
    }

    /// Retracing (beyond the thesis): when `goal` lies on the trail (the arm has been there,
    /// e.g. p_init on the way home), the earliest trail point from the goal's visit on that
    /// lies inside the current polytope, with the orientation the arm had there. The arm drove
    /// that way before, so the way back exists for its whole body, not only for the end
    /// effector; the local target shifting has no such knowledge and got stuck on 6 of 30
    /// `cluttered` returns.
    fn retrace(
        &mut self,
        poly: &Polytope,
        p_ee: &Vector3<f64>,
        goal: &Vector3<f64>,
    ) -> Option<Vector6<f64>> {
        let at = |w: &Vector6<f64>| Vector3::new(w[0], w[1], w[2]);
        let i0 = self
            .trail
            .iter()
            .position(|w| (at(w) - goal).norm() <= self.params.retrace_within)?;
        // The cursor only moves back along the trail (towards the goal's visit), so the way
        // back never turns into the way out again.
        let cursor = match self.retrace_cursor {
            Some((g, c)) if (g - goal).norm() < 1e-9 => c,
            _ => self.trail.len(),
        };
        if cursor <= i0 {
            return None;
        }
        let j = (i0..cursor)
            .find(|&j| {
                let p = at(&self.trail[j]);
                poly.contains(&p, 0.0) && (p - p_ee).norm() > self.params.stall_progress
            })
            // None of the earlier points is in view: the previous one, the way the arm came
            // (that stretch was inside a polytope of its time).
            .unwrap_or(cursor - 1);
        self.retrace_cursor = Some((*goal, j));
        Some(self.trail[j])
    }

    /// Whether the straight joint motion from `q` to `q_end` (the rest of a reconfiguration
    /// leg) is free by the same checks its route passed, against the returns of `check`.
    pub fn leg_free(&self, q: &JointVector, q_end: &JointVector, check: &mut BodyCheck) -> bool {
        reconfigure::Motions::new(&self.chain, check, q, 0.03).edge_free(q, q_end)
    }

    /// Joint-space reconfiguration (beyond the thesis, see [`reconfigure`]): when the end
    /// effector has made no progress towards `goal` for `reconfigure_after`, the fastest
    /// straight joint motion to a posture with the end effector at the goal, else an
    /// RRT-Connect route, along which every link keeps clear of the perceived returns
    /// (`check`), or one to a staging point beside a goal too near a surface
    /// ([`reconfigure::staging_points`]); towards home, before all of that
    /// ([`Planner::home_first`]) and when the search finds nothing, the way the arm came
    /// ([`retrace`]). Either is followed as one [`retrace::TimedPath`], half a
    /// second per plan, each leg of a route checked again as the arm comes to it and the way
    /// home checked 2 s ahead. `None` when it is not time to look or nothing was found: then
    /// plan with [`Planner::plan`].
    pub fn reconfigure(
        &mut self,
        q: &JointVector,
        goal: &Vector3<f64>,
        t: f64,
        check: &mut BodyCheck,
    ) -> Option<Plan> {
        // The route or way home being followed, chunk by chunk while it is free ahead.
        if let Some(plan) = self.follow(q, goal, t, check) {
            return Some(plan);
        }
        if let Some(plan) = self.home_first(q, goal, t, check) {
            return Some(plan);
        }
        let pp = self.params.clone();
        if !pp.reconfigure_after.is_finite() {
            return None;
        }
        if !self.search_due(goal, t, &pp) {
            return None;
        }
        self.last_reconfigure = t;
        match self.search_route(q, goal, check, &pp) {
            Some((route, through_unknown)) => {
                // The trail's consecutive poses are joined by pose segments inside polytopes; a
                // joint motion breaks that chain, so retracing must not jump across it
                // (`cluttered` seed 80 retraced straight from the target to p_init after a
                // route and drove link 3 into link 1). The way back is found like the way out.
                self.trail.clear();
                self.retrace_cursor = None;
                let points: Vec<JointVector> = std::iter::once(*q).chain(route.route).collect();
                self.start_following(goal, t, retrace::PathKind::Route, &points);
                if let Some(f) = &mut self.following {
                    f.through_unknown = through_unknown;
                }
            }
            // No route: towards home, the way the arm came.
            None => {
                self.start_homeward(q, goal, t, check, true);
            }
        }
        self.follow(q, goal, t, check)
    }

    /// Whether a route search towards `goal` is due at `t`: the end effector has stalled for
    /// `reconfigure_after` and the last search is `reconfigure_retry` ago.
    fn search_due(&self, goal: &Vector3<f64>, t: f64, pp: &PlannerParams) -> bool {
        let due = match &self.stall {
            Some((g, _, since)) => (g - goal).norm() < 1e-9 && t - since >= pp.reconfigure_after,
            None => pp.reconfigure_after <= 0.0,
        };
        due && t - self.last_reconfigure >= pp.reconfigure_retry
    }

    /// A new route: the RRT search of [`reconfigure::search`], retried with doubled
    /// iterations; with it, whether it crosses unknown space (none through seen space was
    /// found).
    fn search_route(
        &mut self,
        q: &JointVector,
        goal: &Vector3<f64>,
        check: &mut BodyCheck,
        pp: &PlannerParams,
    ) -> Option<(reconfigure::Reconfiguration, bool)> {
        let p_ee = self.chain.fk(q).ee_position();
        // The goal as p_EE plus the displacement (rounding as the search always has), then
        // the staging points beside it.
        let points: Vec<Vector3<f64>> = std::iter::once(p_ee + (goal - p_ee))
            .chain(reconfigure::staging_points(
                goal,
                check.cloud,
                check.clearance,
            ))
            .filter(|p| (p - p_ee).norm() > 2.0 * pp.stall_progress)
            .collect();
        // The first configuration the planner saw seeds the IK too: it is a posture the
        // arm held, with the end effector at p_init.
        let seeds: Vec<JointVector> = self
            .first_q
            .iter()
            .chain(self.reconfigure_seeds.iter())
            .copied()
            .collect();
        let mut attempt = |check: &mut BodyCheck, k: u32| {
            self.searches += 1;
            reconfigure::search(
                &self.chain,
                q,
                &points,
                &seeds,
                check,
                (&self.limits.qd_max, &self.limits.qdd_max),
                pp.limit_fraction,
                0.03,
                pp.reconfigure_speed,
                pp.reconfigure_rrt << k,
                self.searches,
            )
        };
        // With the world model, a route through space seen free first: the dampers hold the
        // bodies off the boundary of unknown space, so a route across it is not followed
        // (`cluttered` seed 1 gave up eleven such routes off their paths and ended stuck 0.4 m
        // short). Where none is found, one that crosses unknown space (the search as without
        // the map): driven until the dampers hold it, it carries the sensor to look there.
        // (Only through seen space, `cluttered` 1000..1300 gave 264 of 300 against 278.)
        let through_unknown = !check.unknown.is_empty();
        if through_unknown {
            if let Some(route) = attempt(check, 0) {
                return Some((route, false));
            }
        }
        let unknown = std::mem::take(&mut check.unknown);
        // A failed RRT is tried again with twice the iterations (and another seed), up to
        // `reconfigure_rrt_doublings` times: a stuck arm has nothing better to do.
        let found = (0..=pp.reconfigure_rrt_doublings.min(8)).find_map(|k| attempt(check, k));
        check.unknown = unknown;
        found.map(|route| (route, through_unknown))
    }

    /// Algorithm 3.5: plans the next segment from configuration `q` at time `t` towards
    /// `p_target`, from `scan` alone.
    pub fn plan(&mut self, scan: &Scan, q: &JointVector, p_target: &Vector3<f64>, t: f64) -> Plan {
        let t_start = Instant::now();
        self.first_q.get_or_insert(*q);
        let fk = self.chain.fk(q);
        let p_ee = fk.ee_position();
        let pose = fk.ee_pose();
        let poly = self.polytope(scan, &p_ee);
        let polytope_time_s = t_start.elapsed().as_secs_f64();
        let pp = self.params.clone();
        let poly = match poly {
            Ok(p) => p,
            Err(reason) => {
                return hold_plan(&pp, t, pose, p_ee, reason, polytope_time_s, t_start);
            }
        };
        let inside = poly.contains(p_target, 0.0);
        let stalled = self.stalled(&p_ee, p_target, t);
        let retraced = if inside || !pp.retrace {
            None
        } else {
            self.retrace(&poly, &p_ee, p_target)
        };
        self.extend_trail(&p_ee, &pose);
        let Aim {
            temp,
            visible,
            max_cos,
            d_influence: d_i,
            d_security: d_s,
            tau,
        } = if let Some(w) = &retraced {
            Aim::retraced(w, &p_ee, &pp)
        } else if !inside {
            self.select_temp_target(scan, &poly, &p_ee, p_target, stalled, &pp)
        } else {
            self.flag1 = 1;
            Aim::inside(p_target, &pp)
        };
        self.last_direct = visible && retraced.is_none();
        let toward = match pp.orient_toward {
            OrientToward::TemporaryTarget => temp,
            OrientToward::Target => *p_target,
        };
        // Pointing orientation first (Alg. 3.4); when the arm cannot take it along the segment
        // (IK residual), keep the current orientation instead.
        let here = Vector3::new(pose[3], pose[4], pose[5]);
        let pointing = match &retraced {
            Some(w) => Vector3::new(w[3], w[4], w[5]),
            None => orientation_toward(&p_ee, &toward).unwrap_or(here),
        };
        let Candidate { end, path, need } = self.time_segment(t, q, &pose, &temp, pointing, here);
        let base = tau.max(pp.t_min);
        let duration = base.max(need);
        let segment = Segment::new(t, duration, pose, end);
        self.map.add(poly.clone(), scan.time);
        Plan {
            segment,
            temp_target: temp,
            target_inside: inside,
            visible,
            polytope: Some(poly),
            no_free_space: None,
            d_influence: d_i,
            d_security: d_s,
            max_cos,
            time_law_s: tau,
            ik_residual: path.residual,
            polytope_time_s,
            total_time_s: t_start.elapsed().as_secs_f64(),
            reconfiguration: false,
            continuation: false,
        }
    }

    /// Appends the current pose to the trail when it lies 5 mm or more from the last point.
    fn extend_trail(&mut self, p_ee: &Vector3<f64>, pose: &Vector6<f64>) {
        if self
            .trail
            .last()
            .is_none_or(|w| (Vector3::new(w[0], w[1], w[2]) - p_ee).norm() >= 0.005)
        {
            self.trail.push(*pose);
        }
    }

    /// The target outside the polytope: Algorithm 3.5 lines 9–13 (max_cos decays while the end
    /// effector stays near an obstacle or stalls) and the shifted temporary target of
    /// Algorithm 3.3, with its time law (line 16).
    fn select_temp_target(
        &mut self,
        scan: &Scan,
        poly: &Polytope,
        p_ee: &Vector3<f64>,
        p_target: &Vector3<f64>,
        stalled: bool,
        pp: &PlannerParams,
    ) -> Aim {
        // Lines 9–13: the end effector keeps ending up near an obstacle → shift further.
        let p_obs6 = scan
            .returns()
            .map(|r| (r - p_ee).norm())
            .fold(f64::INFINITY, f64::min);
        let mut max_cos = pp.max_cos;
        // d̄_obs of Alg. 3.5 line 9 (not given in the thesis): the influence distance. Nearer,
        // the end effector is "stuck near an obstacle" and max_cos decays.
        if p_obs6 < pp.d_influence || stalled {
            max_cos = 0.5f64.powf(0.8 * self.flag1 as f64);
            self.flag1 += 1;
        } else {
            self.flag1 = 1;
        }
        let tt = temp_target(
            scan,
            poly,
            p_ee,
            p_target,
            pp.eps_bar,
            pp.tol_sc,
            max_cos,
            // flag₁ allows the direct approach only when not stuck; while stalled, a
            // direct attempt that made no progress is followed by a shifted one and vice
            // versa (a path blocked by a moving obstacle may clear; `dynamic`).
            if stalled {
                !self.last_direct
            } else {
                self.flag1 == 1
            },
            pp.d_security,
        );
        let tau = trajectory::time_law((tt.point - p_ee).norm(), pp.d_tot, pp.t_f_bar);
        Aim {
            temp: tt.point,
            visible: tt.visible,
            max_cos,
            d_influence: pp.d_influence,
            d_security: pp.d_security,
            tau,
        }
    }

    /// The end pose at `temp` and its duration within the joint limits (Alg. 3.5 lines 23–27):
    /// the segment from `pose` (at `q`, time `t`) is resolved in joint space and timed with the
    /// end angles `pointing`, then `here`, then pointing directions over the sphere, until one
    /// can be followed; otherwise the one followed best.
    fn time_segment(
        &self,
        t: f64,
        q: &JointVector,
        pose: &Vector6<f64>,
        temp: &Vector3<f64>,
        pointing: Vector3<f64>,
        here: Vector3<f64>,
    ) -> Candidate {
        let (pose, temp) = (*pose, *temp);
        let limits = &self.limits;
        let limit_fraction = self.params.limit_fraction;
        let timed = |end: Vector6<f64>, path: JointPath| {
            let need = path.min_duration(
                &limits.qd_max,
                &limits.qdd_max,
                limit_fraction,
                IK_TOLERANCE,
            );
            Candidate { end, path, need }
        };
        // Resolves and times the segment to `temp` with end angles `angles`, keeps it when it
        // beats `best`; true when it is followable (the search can stop).
        let consider = |angles: Vector3<f64>, best: &mut Option<Candidate>| {
            let end = Vector6::new(temp.x, temp.y, temp.z, angles.x, angles.y, angles.z);
            let path = JointPath::resolve(&self.chain, &Segment::new(t, 1.0, pose, end), q, 64);
            let c = timed(end, path);
            let done = c.good() && !c.need.is_nan();
            if best.as_ref().is_none_or(|b| c.better_than(b)) {
                *best = Some(c);
            }
            done
        };
        let mut best: Option<Candidate> = None;
        for angles in [pointing, here] {
            if consider(angles, &mut best) {
                break;
            }
        }
        // Neither pointing nor the current orientation can be taken at the temporary target
        // (joint limits): try pointing directions over the sphere
        // and keep the one the arm follows best. The MPC trades about 1 cm of position for
        // 1 rad of orientation with the thesis' weights, so an unreachable orientation left
        // `cluttered` runs 2–4 cm short of targets near the edge of the workspace.
        if best.as_ref().is_some_and(|b| !b.good()) {
            for u in &self.orientation_candidates {
                let Some(a) = orientation_toward(&temp, &(temp + u)) else {
                    continue;
                };
                if consider(Vector3::new(a.x, a.y, here.z), &mut best) {
                    break;
                }
            }
        }
        best.expect("two candidates were tried")
    }
}

/// The temporary target one plan aims at, with the distances, max_cos and time-law duration
/// that go with it.
struct Aim {
    temp: Vector3<f64>,
    visible: bool,
    max_cos: f64,
    d_influence: f64,
    d_security: f64,
    /// Duration from the time law (Alg. 3.5 line 16) or t_inside [s].
    tau: f64,
}

impl Aim {
    /// A trail point found by retracing (no visibility claimed, the usual distances).
    fn retraced(w: &Vector6<f64>, p_ee: &Vector3<f64>, pp: &PlannerParams) -> Aim {
        let p = Vector3::new(w[0], w[1], w[2]);
        let tau = trajectory::time_law((p - p_ee).norm(), pp.d_tot, pp.t_f_bar);
        Aim {
            temp: p,
            visible: false,
            max_cos: pp.max_cos,
            d_influence: pp.d_influence,
            d_security: pp.d_security,
            tau,
        }
    }

    /// The target itself, inside the polytope: distances relaxed by `relax_inside`, duration
    /// t_inside.
    fn inside(p_target: &Vector3<f64>, pp: &PlannerParams) -> Aim {
        Aim {
            temp: *p_target,
            visible: true,
            max_cos: pp.max_cos,
            d_influence: pp.d_influence - pp.relax_inside,
            d_security: pp.d_security - pp.relax_inside,
            tau: pp.t_inside,
        }
    }
}

/// The plan when no polytope could be grown: hold the current pose for t_min.
fn hold_plan(
    pp: &PlannerParams,
    t: f64,
    pose: Vector6<f64>,
    p_ee: Vector3<f64>,
    reason: NoFreeSpace,
    polytope_time_s: f64,
    t_start: Instant,
) -> Plan {
    Plan {
        segment: Segment::hold(t, pp.t_min, pose),
        temp_target: p_ee,
        target_inside: false,
        visible: false,
        polytope: None,
        no_free_space: Some(reason),
        d_influence: pp.d_influence,
        d_security: pp.d_security,
        max_cos: pp.max_cos,
        time_law_s: pp.t_min,
        ik_residual: 0.0,
        polytope_time_s,
        total_time_s: t_start.elapsed().as_secs_f64(),
        reconfiguration: false,
        continuation: false,
    }
}
