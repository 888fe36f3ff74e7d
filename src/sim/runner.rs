//! The loop of Fig. 3.14. Per control step T_s: scan when due (every τ_Li, or every step),
//! re-plan when the segment is over or a new scan shows its polytope is no longer free, hand the
//! MPC the reference over its horizon and the obstacle points of the latest clusters at the
//! current configuration, apply its set-points to the plant, and let the evaluator record the
//! truth. The controller side sees only [`Scan`]s and the measured joint state.

use std::time::Instant;

use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::record::{RunSummary, Stats, StepRow};
use super::self_model::SelfModel;
use crate::control::mpc::SelfWitness;
use crate::control::{
    IdealPlant, IkMpc, MpcInput, ObstaclePoints as MpcObstacles, Plant as _, SolverKind,
};
use crate::params::{
    LidarParams, LinkModel, MotionLimits, MpcParams, PerceptionParams, PlannerParams,
};
use crate::perception::{ObstacleFinder, ObstaclePoints, Percept, Scan};
use crate::planner::{BodyCheck, Plan, Planner};
use crate::robot::{Chain, Iso, JointVector, Workspace, N_JOINTS};
use crate::world::physics::Contact;
use crate::world::truth::TruthStep;
use crate::world::SceneGeometry;
use crate::world::{self, Lidar, PhysicsParams, Scenario, Task, Truth, TruthParams, World};
use crate::{Error, Result};

/// Which plant closes the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[derive(clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// The Rapier multibody with servo motors (the twin).
    #[default]
    Physics,
    /// The thesis' ideal double integrator.
    Ideal,
}

impl PlantKind {
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Physics => "physics",
            PlantKind::Ideal => "ideal",
        }
    }
}

/// A named set of run settings (`--preset`): the twin's defaults, or the thesis as printed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The twin's best settings, each chosen by measurement (docs/parameters.md).
    #[default]
    Default,
    /// The thesis' printed parameters and choices and none of the twin's additions: the LiDAR
    /// every 0.5 s, dampers on the joint origins, the six joint-origin self-collision pairs,
    /// eq. 3.15 as printed, no return memory, no reconfiguration, no margins or headroom.
    Thesis,
}

impl Preset {
    /// The preset's name as `--preset` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Default => "default",
            Preset::Thesis => "thesis",
        }
    }
}

/// Everything a run depends on besides the scenario and the seed. Serialisable, so that any
/// field can be set from the command line (`--set planner.d_security=0.03`, see
/// [`RunConfig::set`]). [`RunConfig::thesis`] is the thesis as printed; [`RunConfig::default`]
/// departs from it where the twin measured better (each departure and its measurement:
/// docs/parameters.md).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// The plant that closes the loop.
    pub plant: PlantKind,
    /// The QP backend of the IK-MPC.
    pub solver: SolverKind,
    /// The end effector has reached a goal within this distance [m].
    pub goal_tolerance: f64,
    /// The run fails as stuck when the distance to the current goal has not improved by
    /// `stuck_progress` for this long [s]. Time spent on a reconfiguration route (a joint-space
    /// motion that may lead the end effector away from the goal) does not count.
    pub stuck_time: f64,
    /// Progress towards the goal that resets the stuck clock [m].
    pub stuck_progress: f64,
    /// Re-plan a local segment that has run this long without progress towards the goal
    /// (`stuck_progress`) [s]; the planner may then reconfigure (0 = only at its end).
    pub replan_stuck_after: f64,
    /// Overrides the scenario's time limit [s].
    pub time_limit: Option<f64>,
    /// Keep one [`StepRow`] per control step (for trajectory.csv and reports); not a run
    /// setting (`twin validate` and the frame recorder turn it off to save memory).
    #[serde(skip)]
    pub keep_rows: bool,
    /// Added to the planner's d_i and d_s before they reach the MPC [m]. The thesis' distances
    /// are between points; our links are bodies about 2.2–2.4 cm in radius, and every reading
    /// may lie up to d_res behind the surface, so with link segments the dampers must keep the
    /// segment that much farther away for the true clearance to stay positive.
    pub body_margin: f64,
    /// Fraction of Table 1.1's velocity limits the controller and the planner may use; the
    /// truth checks the full limits.
    pub controller_velocity_fraction: f64,
    /// Fraction of Table 1.1's acceleration limits the controller and the planner may use.
    pub controller_acceleration_fraction: f64,
    /// Table 1.1's velocity and acceleration limits.
    pub limits: MotionLimits,
    /// The LiDAR (Table 3.1) and its scan period.
    pub lidar: LidarParams,
    /// The local planner and the reconfiguration.
    pub planner: PlannerParams,
    /// Clustering, the return memory and the moving-obstacle detection.
    pub perception: PerceptionParams,
    /// The IK-MPC.
    pub mpc: MpcParams,
    /// The Rapier plant.
    pub physics: PhysicsParams,
    /// The evaluator.
    pub truth: TruthParams,
}

impl Default for RunConfig {
    /// The twin's defaults: the thesis' values with the departures listed, each measured
    /// (the figures: docs/parameters.md and docs/experiments.md).
    fn default() -> Self {
        let thesis = RunConfig::thesis();
        RunConfig {
            // A slow segment (17 s near a singularity) held off the reconfiguration.
            replan_stuck_after: 5.0,
            // Link bodies of 2.2–2.4 cm radius, readings up to d_res behind the surface.
            body_margin: 0.03,
            // Headroom for the servos' tracking error (the truth checks the full limits).
            controller_velocity_fraction: 0.97,
            controller_acceleration_fraction: 0.85,
            // Scan every control step (the thesis: every 0.5 s).
            lidar: LidarParams {
                period: 0.0,
                ..thesis.lidar
            },
            planner: PlannerParams {
                // Retrace the trail towards home.
                retrace: true,
                // The final approach relaxes d_i/d_s by 2 cm (the body margin sits on top).
                relax_inside: 0.02,
                // Joint-space reconfiguration after 3 s without progress: a straight joint
                // motion, else RRT-Connect (retried twice with 2× and 4× the iterations).
                reconfigure_after: 3.0,
                reconfigure_rrt: 1500,
                reconfigure_rrt_doublings: 2,
                reconfigure_clearance: 0.015,
                // Ray spacing inflation of the returns when growing the polytope.
                inflate_returns: true,
                // Stall detection beyond the thesis' proximity rule.
                stall_time: 1.5,
                ..thesis.planner
            },
            perception: PerceptionParams {
                // Returns remembered for 5 s: the wrist LiDAR loses sight of what the upper arm
                // passes.
                memory_time: 5.0,
                // Online k-means: one Lloyd iteration per scan from the last centroids.
                kmeans_warm_start: true,
                kmeans_warm_iter: 1,
                // Moving-obstacle detection against the scan 0.3 s before.
                motion_lag: 0.3,
                ..thesis.perception
            },
            mpc: MpcParams {
                // Link bodies, not joint origins.
                link_model: LinkModel::Segments,
                // Violated dampers and limit rows relaxed towards braking (four halvings)
                // before falling back.
                relax_dampers: true,
                relax_limits: true,
                relax_bisections: 4,
                // Self-collision between the bodies' surfaces, with a braking bound at the
                // horizon's end.
                self_bodies: true,
                self_d_i: 0.07,
                self_d_s: 0.06,
                self_brake_share: 0.2,
                self_brake_range: 0.06,
                // Escape speeds limited by the acceleration limits, a viability bound at the
                // position limits.
                escape_share: 0.5,
                viability_pieces: 3,
                ..thesis.mpc
            },
            ..thesis
        }
    }
}

impl RunConfig {
    /// The settings of `preset`.
    pub fn preset(preset: Preset) -> RunConfig {
        match preset {
            Preset::Default => RunConfig::default(),
            Preset::Thesis => RunConfig::thesis(),
        }
    }

    /// The thesis' printed parameters and choices, none of the twin's additions (see
    /// [`Preset::Thesis`]); the plant stays the Rapier twin (`--plant ideal` adds the thesis'
    /// double integrator).
    pub fn thesis() -> RunConfig {
        RunConfig {
            plant: PlantKind::Physics,
            solver: SolverKind::ActiveSet,
            goal_tolerance: 0.01,
            stuck_time: 20.0,
            stuck_progress: 0.002,
            replan_stuck_after: 0.0,
            time_limit: None,
            keep_rows: true,
            body_margin: 0.0,
            controller_velocity_fraction: 1.0,
            controller_acceleration_fraction: 1.0,
            limits: MotionLimits::default(),
            lidar: LidarParams::default(),
            planner: PlannerParams {
                inflate_returns: false,
                stall_time: f64::INFINITY,
                ..PlannerParams::default()
            },
            perception: PerceptionParams::default(),
            mpc: MpcParams {
                escape_share: 0.0,
                viability_pieces: 0,
                ..MpcParams::default()
            },
            physics: PhysicsParams::default(),
            truth: TruthParams::default(),
        }
    }

    /// The velocity and acceleration limits the controller and the planner work with (Table
    /// 1.1 scaled by the headroom fractions).
    pub fn controller_limits(&self) -> MotionLimits {
        MotionLimits {
            qd_max: self
                .limits
                .qd_max
                .map(|v| v * self.controller_velocity_fraction),
            qdd_max: self
                .limits
                .qdd_max
                .map(|v| v * self.controller_acceleration_fraction),
        }
    }

    /// Checks every setting, each struct through its own `validate`; an error names the key
    /// as `twin config` prints it.
    pub fn validate(&self) -> Result<()> {
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(key, format!("{v} must be a positive number")))
            }
        };
        positive("goal_tolerance", self.goal_tolerance)?;
        positive("stuck_time", self.stuck_time)?;
        positive("stuck_progress", self.stuck_progress)?;
        if let Some(t) = self.time_limit {
            positive("time_limit", t)?;
        }
        for (key, f) in [
            ("controller_velocity_fraction", self.controller_velocity_fraction),
            ("controller_acceleration_fraction", self.controller_acceleration_fraction),
        ] {
            if !(f.is_finite() && f > 0.0 && f <= 1.0) {
                return Err(Error::invalid(key, format!("{f} must be in (0, 1]")));
            }
        }
        for (key, v) in [
            ("body_margin", self.body_margin),
            ("replan_stuck_after", self.replan_stuck_after),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(key, format!("{v} must be a number ≥ 0")));
            }
        }
        self.limits.validate()?;
        self.lidar.validate()?;
        self.planner.validate()?;
        self.perception.validate()?;
        self.mpc.validate()?;
        self.physics.validate()?;
        self.truth.validate()?;
        if self.mpc.ts != self.physics.control_period {
            return Err(Error::invalid(
                "mpc.ts",
                format!(
                    "{} s differs from physics.control_period = {} s",
                    self.mpc.ts, self.physics.control_period
                ),
            ));
        }
        Ok(())
    }
}

impl RunConfig {
    /// [`RunConfig::set`] from one `KEY=VALUE` string (as `--set` takes it).
    pub fn set_pair(&mut self, kv: &str) -> Result<()> {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| Error::invalid("--set", format!("'{kv}' is not KEY=VALUE")))?;
        self.set(k.trim(), v.trim())
    }

    /// Sets the field at dotted `path` (e.g. `planner.d_security`, `body_margin`,
    /// `mpc.w`) to `value`, a TOML literal (`0.03`, `true`, `[1, 2, 3, 4, 5, 6]`,
    /// `"clarabel"`) or a bare word taken as a string (`target`, `joint-origins`). Unknown paths
    /// and values of the wrong type are errors naming the path.
    pub fn set(&mut self, path: &str, value: &str) -> Result<()> {
        let bad = |why: String| Error::invalid(format!("--set {path}"), why);
        let mut root = toml::Value::try_from(&*self).map_err(|e| bad(e.to_string()))?;
        // A bare word (`target`, `joint-origins`) is taken as a string, so names need no
        // shell-quoted TOML quotes; `true`, `false`, `inf` and `nan` keep their TOML meaning.
        let bare = !value.is_empty()
            && value
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            && value
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic())
            && !matches!(value, "true" | "false" | "inf" | "nan");
        let literal = if bare {
            format!("v = \"{value}\"")
        } else {
            format!("v = {value}")
        };
        let parsed: toml::Table =
            toml::from_str(&literal).map_err(|_| bad(format!("'{value}' is not a TOML value")))?;
        let new = parsed
            .get("v")
            .cloned()
            .ok_or_else(|| bad("no value".into()))?;
        let mut node = &mut root;
        let keys: Vec<&str> = path.split('.').collect();
        for (i, key) in keys.iter().enumerate() {
            let table = node.as_table_mut().ok_or_else(|| {
                bad(format!(
                    "'{}' is not a group of settings",
                    keys[..i].join(".")
                ))
            })?;
            if i + 1 == keys.len() {
                table.insert((*key).to_string(), new.clone());
                break;
            }
            node = table
                .get_mut(*key)
                .ok_or_else(|| bad(format!("no setting '{}'", keys[..=i].join("."))))?;
        }
        let c: RunConfig = root
            .try_into()
            .map_err(|e: toml::de::Error| bad(e.message().trim().to_string()))?;
        *self = c;
        Ok(())
    }
}

/// What a run produced: the summary, the per-step rows and the planner's polytopes.
pub struct RunResult {
    pub summary: RunSummary,
    pub rows: Vec<StepRow>,
    /// Every plan of the run (segments, temporary targets, polytopes), in order.
    pub plans: Vec<Plan>,
    /// The world as instantiated (obstacles at t = 0), for drawing.
    pub world: World,
    /// The collision truth of every step (per body × obstacle, ground and body-pair distances),
    /// for `distances.csv`.
    pub truth_steps: Vec<TruthStep>,
}

/// What the planner's reconfiguration may know of the arm's body: its own self-collision model
/// and the clearances its routes keep (the perceived cloud comes with each check).
struct BodyView {
    model: SelfModel,
    clearance: f64,
    ground_clearance: f64,
    self_clearance: f64,
}

impl BodyView {
    /// Runs `f` with a [`BodyCheck`] over `cloud`.
    fn with_check<R>(&mut self, cloud: &[Vector3<f64>], f: impl FnOnce(&mut BodyCheck) -> R) -> R {
        let within = self.self_clearance;
        let model = &mut self.model;
        let mut self_distance = |fk: &crate::robot::Fk| model.min_distance(&fk.bodies, within);
        let mut check = BodyCheck {
            cloud,
            clearance: self.clearance,
            ground_clearance: self.ground_clearance,
            self_clearance: self.self_clearance,
            self_distance: &mut self_distance,
        };
        f(&mut check)
    }
}

enum AnyPlant {
    Physics(Box<world::Plant>),
    Ideal(IdealPlant),
}

/// Runs `scenario` with `seed` under `config`. `on_step(k, n_max)` is called after every step
/// (progress bars, frame capture); returning `false` stops the run early.
pub fn run(
    scenario: &Scenario,
    seed: Option<u64>,
    config: &RunConfig,
    on_step: &mut dyn FnMut(&StepView) -> bool,
) -> Result<RunResult> {
    config.validate()?;
    let wall = Instant::now();
    let chain = Chain::mycobot280();
    let ws = Workspace::mycobot280();
    let mut world = scenario.instantiate_with(seed, &chain, &ws)?;
    let world0 = world.clone();
    let ts = config.mpc.ts;
    let q0 = scenario.q_init;
    let mut plant = match config.plant {
        PlantKind::Physics => AnyPlant::Physics(Box::new(world::Plant::new(
            &chain,
            &world.obstacles,
            scenario.ground_z,
            &config.physics,
            &q0,
        )?)),
        PlantKind::Ideal => AnyPlant::Ideal(IdealPlant::at_rest(q0)),
    };
    let mut lidar = Lidar::new(&config.lidar)?;
    let ctl_limits = config.controller_limits();
    let mut planner = Planner::new(
        chain.clone(),
        ws,
        config.planner.clone(),
        config.lidar.clone(),
        ctl_limits.clone(),
    )?;
    let mut finder = ObstacleFinder::with_memory(config.perception.clone(), &config.lidar)?;
    let mut mpc = IkMpc::with(chain.clone(), config.mpc.clone(), ctl_limits, config.solver)?;
    let mut truth = Truth::new(&chain, &config.limits, &config.truth)?;
    let mut self_model = if config.mpc.self_bodies && config.mpc.self_collision {
        Some(SelfModel::new(&chain)?)
    } else {
        None
    };
    let mut witnesses: Vec<SelfWitness> = Vec::with_capacity(16);
    let mut body_view = BodyView {
        model: SelfModel::new(&chain)?,
        clearance: config.planner.reconfigure_clearance + config.body_margin,
        ground_clearance: config.body_margin,
        self_clearance: config.mpc.self_body_d_s + 0.005,
    };

    let goals: Vec<Vector3<f64>> = match scenario.task {
        Task::ReachAndReturn => vec![scenario.target, scenario.p_init],
        Task::Reach => vec![scenario.target],
    };
    let time_limit = config.time_limit.unwrap_or(scenario.time_limit);
    let n_max = (time_limit / ts).ceil() as usize;

    let mut stats = Stats::default();
    let mut rows: Vec<StepRow> = Vec::new();
    let mut plans: Vec<Plan> = Vec::new();
    // Double buffers: the scan and its clustered results the controller uses (`front`,
    // `percept`), and the scan being taken (`back_scan`; with `pipeline_perception` while the
    // controller works on the front one).
    let mut front_scan = Scan::default();
    let mut back_scan = Scan::default();
    let mut percept = Percept::default();
    let mut percept_fresh = false;
    let mut last_scan_t = f64::NEG_INFINITY;
    let mut obs = ObstaclePoints::default();
    let mut mpc_obs = MpcObstacles::new();
    let mut contacts = Vec::new();
    let mut spare_contacts = Vec::new();
    // The truth of the state a step ended in is recorded at the start of the next one, beside
    // the scan (it reads the same world at the same time and the plant does not move between).
    let mut pending: Option<PendingTruth> = None;
    let mut x_d = vec![Vector6::zeros(); config.mpc.horizon];
    let mut xd_d = vec![Vector6::zeros(); config.mpc.horizon];
    let mut qdd_prev = JointVector::zeros();
    let mut joint_ref: Vec<(JointVector, JointVector)> = Vec::with_capacity(config.mpc.horizon);
    let mut goal_idx = 0usize;
    let mut reached = vec![false; goals.len()];
    let mut plan: Option<Plan> = None;
    let mut best_dist = f64::INFINITY;
    let mut best_t = 0.0;
    let mut failure: Option<String> = None;
    // FK of the measured state; after each step it is computed once for the new state and
    // carried over (the plant does not move between the end of a step and the next measurement).
    let mut fk = chain.fk(&q0);
    let mut fk_next = fk.clone();

    for k in 0..n_max {
        let t = k as f64 * ts;
        world.set_time(t);
        let (q, qd) = match &plant {
            AnyPlant::Physics(p) => p.joint_state(),
            AnyPlant::Ideal(p) => p.measure(),
        };
        if !(q.iter().chain(qd.iter()).all(|v| v.is_finite())) {
            failure = Some(format!(
                "the plant's joint state became non-finite at t = {t:.2} s"
            ));
            break;
        }
        if k > 0 {
            std::mem::swap(&mut fk, &mut fk_next);
        }
        let p_ee = fk.ee_position();

        // Sensor: scan now, for this step's controller (the first step always), or, pipelined,
        // while the controller and the plant run (its results serve from the next step on).
        let due = config.lidar.period <= 0.0 || t - last_scan_t >= config.lidar.period - 1e-9;
        {
            let pend = pending.take();
            let mut scan_now =
                || due.then(|| sense(&mut lidar, &mut finder, &world, &p_ee, t, &mut back_scan));
            let lidar_us = match &pend {
                Some(pd) if due => {
                    in_parallel(|| pd.record(&mut truth, &world.geometry), scan_now).1
                }
                Some(pd) => {
                    pd.record(&mut truth, &world.geometry);
                    None
                }
                None => scan_now(),
            };
            if let Some(pd) = pend {
                spare_contacts = pd.finish(&truth, &mut stats, &mut rows);
            }
            if let Some(us) = lidar_us {
                stats.lidar_us.push(us);
                publish(&mut finder, &mut front_scan, &mut back_scan, &mut percept);
                last_scan_t = t;
                percept_fresh = true;
            }
        }

        // Goal bookkeeping.
        let goal = goals[goal_idx];
        let dist = (p_ee - goal).norm();
        if dist <= config.goal_tolerance {
            reached[goal_idx] = true;
            if goal_idx + 1 < goals.len() {
                goal_idx += 1;
                plan = None; // plan towards the next goal now
                best_dist = f64::INFINITY;
                best_t = t;
            } else {
                stats.final_error = dist;
                stats.sim_time = t;
                on_step(&StepView {
                    k,
                    n_max,
                    t,
                    q: &q,
                    scan: &front_scan,
                    plan: plans.last(),
                    world: &world,
                    done: true,
                    mpc: None,
                });
                break;
            }
        }
        let goal = goals[goal_idx];
        let dist = (p_ee - goal).norm();
        if plan.as_ref().is_some_and(|p| p.reconfiguration) {
            best_t += ts;
        }
        if dist < best_dist - config.stuck_progress {
            best_dist = dist;
            best_t = t;
        } else if t - best_t > config.stuck_time {
            failure =
                Some(format!(
                "stuck: no progress towards the {} for {:.1} s (at {:.3} m from it, t = {t:.2} s)",
                if goal_idx == 0 { "target" } else { "home position" },
                config.stuck_time,
                dist
            ));
            break;
        }

        // The links as the obstacle points are found for (Alg. 3.6): the link segments, or the
        // joint origins as segments of zero length (which is what `closest_to_points` computes).
        let segs: [(Vector3<f64>, Vector3<f64>); N_JOINTS] = match config.mpc.link_model {
            LinkModel::JointOrigins => {
                std::array::from_fn(|i| (fk.frame_origin(i + 1), fk.frame_origin(i + 1)))
            }
            LinkModel::Segments => {
                std::array::from_fn(|i| (fk.frame_origin(i), fk.frame_origin(i + 1)))
            }
        };

        // The controller's side of the step, from the front scan and its clusters alone:
        // re-plan, obstacle points, MPC, then the plant.
        let mut control = || -> Result<ControlStep> {
            // Planner: when the segment is over, or a new scan finds a return inside its polytope.
            let replan = match &plan {
                None => true,
                Some(p) => {
                    t >= p.segment.t_end() - 1e-9
                        || (percept_fresh
                            && p.polytope.as_ref().is_some_and(|poly| {
                                front_scan.returns().any(|r| poly.contains(r, 0.0))
                            }))
                        // A local segment that has made no progress for a while (a slow one
                        // near a singularity can last 17 s): re-plan, which may reconfigure.
                        || (config.replan_stuck_after > 0.0
                            && !p.reconfiguration
                            && t - p.segment.t0 >= config.replan_stuck_after
                            && t - best_t >= config.replan_stuck_after)
                }
            };
            if replan {
                let p_new = body_view
                    .with_check(&percept.cloud, |check| {
                        planner.reconfigure(&q, &goal, t, check)
                    })
                    .unwrap_or_else(|| planner.plan(&front_scan, &q, &goal, t));
                stats.planner_ms.push(p_new.total_time_s * 1e3);
                plans.push(p_new.clone());
                plan = Some(p_new);
            }
            let cur = plan.as_ref().expect("a plan exists after re-planning");

            // Obstacle points of the latest clusters at the current configuration (Alg. 3.6).
            percept.closest_to_segments(&segs, &mut obs);
            mpc_obs.clear();
            let mut perceived = f64::INFINITY;
            for (i, list) in obs.per_link.iter().enumerate() {
                for p in list.iter().take(crate::control::mpc::MAX_OBSTACLE_POINTS) {
                    mpc_obs.push(i + 1, *p)?;
                    perceived = perceived.min((p - fk.frame_origin(i + 1)).norm());
                }
            }
            // Returns that moved into space seen free (`perception.motion_lag`): each link's
            // nearest one, assumed to approach at `mpc.moving_obstacle_speed`.
            if !percept.moved.is_empty() {
                for (i, p) in percept.moved_closest_to_segments(&segs).iter().enumerate() {
                    if let Some(p) = p {
                        if mpc_obs.has_room(i + 1) {
                            mpc_obs.push_moving(i + 1, *p, config.mpc.moving_obstacle_speed)?;
                        }
                    }
                }
            }

            // Reference over the horizon and the MPC step.
            joint_ref.clear();
            for i in 0..config.mpc.horizon {
                let ti = t + (i + 1) as f64 * ts;
                let s = cur.segment.sample(ti);
                x_d[i] = s.x;
                xd_d[i] = s.xd;
                if let Some(r) = cur.segment.sample_joints(ti) {
                    joint_ref.push(r);
                }
            }
            mpc.set_joint_reference(&joint_ref);
            let input = MpcInput {
                q,
                qd,
                qdd_prev,
                x_d: &x_d,
                xd_d: &xd_d,
                obstacles: &mpc_obs,
                d_i: cur.d_influence + config.body_margin,
                d_s: cur.d_security + config.body_margin,
            };
            if let Some(sm) = &mut self_model {
                sm.witnesses(&fk.bodies, config.mpc.self_witness_range(), &mut witnesses);
                mpc.set_self_witnesses(&witnesses);
            }
            let out = mpc.step(&input)?;
            stats.mpc_us.push(out.diag.step_us);
            qdd_prev = out.qdd;

            // Plant.
            match &mut plant {
                AnyPlant::Physics(p) => {
                    p.set_setpoint(&out.q_next, &out.qd_next);
                    p.step();
                    p.contacts(config.truth.contact_distance, &mut contacts);
                }
                AnyPlant::Ideal(p) => {
                    p.apply(&out, ts);
                    contacts.clear();
                }
            }
            let (q1, qd1) = match &plant {
                AnyPlant::Physics(p) => p.joint_state(),
                AnyPlant::Ideal(p) => p.measure(),
            };
            chain.fk_into(&q1, &mut fk_next);
            let bodies = match &plant {
                AnyPlant::Physics(p) => p.link_poses(),
                AnyPlant::Ideal(_) => fk_next.bodies,
            };
            Ok(ControlStep {
                out,
                q1,
                qd1,
                bodies,
                perceived,
            })
        };
        let step = {
            let step = control()?;
            percept_fresh = false;
            step
        };
        let ControlStep {
            out,
            q1,
            qd1,
            bodies,
            perceived,
        } = step;
        let cur = plan.as_ref().expect("a plan exists after re-planning");
        world.set_time(t + ts);
        let row = config.keep_rows.then(|| {
            let ee = fk_next.ee_pose();
            let r = cur.segment.sample(t + ts).x;
            StepRow {
                t: t + ts,
                q: q1,
                qd: qd1,
                qdd: out.qdd,
                ee,
                reference: r,
                perceived_m: perceived,
                clearance_m: f64::NAN,
                self_clearance_m: f64::NAN,
                mpc_us: out.diag.step_us,
                fallback: out.diag.fallback,
                d_security_m: cur.d_security,
            }
        });
        debug_assert!(pending.is_none(), "the last step's truth is recorded");
        let mut step_contacts = std::mem::take(&mut spare_contacts);
        std::mem::swap(&mut step_contacts, &mut contacts);
        pending = Some(PendingTruth {
            time: t + ts,
            q: q1,
            qd: qd1,
            bodies,
            contacts: step_contacts,
            row,
        });
        stats.sim_time = t + ts;
        if !on_step(&StepView {
            k,
            n_max,
            t: t + ts,
            q: &q1,
            scan: &front_scan,
            plan: Some(cur),
            world: &world,
            done: false,
            mpc: Some(MpcStepView {
                controller: &mpc,
                output: &out,
            }),
        }) {
            failure = Some("stopped by the caller".into());
            break;
        }
        if k + 1 == n_max {
            failure = Some(format!(
                "time limit of {time_limit:.1} s reached at {:.3} m from the {}",
                dist,
                if goal_idx == 0 {
                    "target"
                } else {
                    "home position"
                }
            ));
        }
    }
    if let Some(pd) = pending.take() {
        world.set_time(pd.time);
        pd.record(&mut truth, &world.geometry);
        pd.finish(&truth, &mut stats, &mut rows);
    }
    let (qf, _) = match &plant {
        AnyPlant::Physics(p) => p.joint_state(),
        AnyPlant::Ideal(p) => p.measure(),
    };
    let p_final = chain.fk(&qf).ee_position();
    stats.final_error = (p_final - goals[goal_idx]).norm();
    let counters = mpc.counters();
    let summary = RunSummary::new(
        scenario,
        world.seed,
        config,
        &reached,
        stats,
        plans.len(),
        truth.summary(),
        counters.fallbacks,
        counters.relaxed,
        failure,
        wall.elapsed().as_secs_f64(),
    );
    Ok(RunResult {
        summary,
        rows,
        plans,
        world: world0,
        truth_steps: truth.into_steps(),
    })
}

/// The state a step ended in, waiting for the evaluator (and its trajectory row for the
/// clearances).
struct PendingTruth {
    time: f64,
    q: JointVector,
    qd: JointVector,
    bodies: [Iso; N_JOINTS + 1],
    contacts: Vec<Contact>,
    row: Option<StepRow>,
}

impl PendingTruth {
    fn record(&self, truth: &mut Truth, scene: &SceneGeometry) {
        truth.record(
            self.time,
            &self.q,
            &self.qd,
            &self.bodies,
            scene,
            &self.contacts,
        );
    }

    /// Books the recorded step (first contact, the row's clearances); gives back the contact
    /// buffer for reuse.
    fn finish(self, truth: &Truth, stats: &mut Stats, rows: &mut Vec<StepRow>) -> Vec<Contact> {
        let step = truth.last().expect("recorded just before");
        if stats.first_contact.is_none() && (step.collision || step.self_collision) {
            stats.first_contact = Some(if step.collision {
                format!("body {} with {:?}", step.closest.0, step.closest.1)
            } else {
                format!("bodies {} and {}", step.self_pair.0, step.self_pair.1)
            });
        }
        if let Some(mut row) = self.row {
            row.clearance_m = step.clearance;
            row.self_clearance_m = step.self_clearance;
            rows.push(row);
        }
        self.contacts
    }
}

/// What the controller's side of a step hands back.
struct ControlStep {
    out: crate::control::MpcOutput,
    q1: JointVector,
    qd1: JointVector,
    bodies: [Iso; N_JOINTS + 1],
    perceived: f64,
}

/// Hands the scan just taken (`back`) and its clusters to the controller's side (`front`,
/// `percept`); the old buffers become the workspace of the next scan.
fn publish(finder: &mut ObstacleFinder, front: &mut Scan, back: &mut Scan, percept: &mut Percept) {
    std::mem::swap(front, back);
    finder.publish(percept);
}

/// Scans at `origin` into `scan` and clusters it; the scan's wall time [µs].
fn sense(
    lidar: &mut Lidar,
    finder: &mut ObstacleFinder,
    world: &World,
    origin: &Vector3<f64>,
    t: f64,
    scan: &mut Scan,
) -> f64 {
    let t0 = Instant::now();
    lidar.scan_into(&world.geometry, origin, t, scan);
    let us = t0.elapsed().as_secs_f64() * 1e6;
    finder.cluster(scan);
    us
}

/// Runs `a` on another thread of the rayon pool when one is free (on this one otherwise) while
/// `b` runs here; both results. Neither sees the other's data, so the outcome does not depend
/// on the scheduling.
fn in_parallel<A, B, RA, RB>(a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA + Send,
    RA: Send,
    B: FnOnce() -> RB,
{
    let mut ra = None;
    let rb = rayon::in_place_scope(|s| {
        s.spawn(|_| ra = Some(a()));
        b()
    });
    (ra.expect("the scope waits for its spawn"), rb)
}

/// What a step observer sees.
pub struct StepView<'a> {
    pub k: usize,
    pub n_max: usize,
    pub t: f64,
    pub q: &'a JointVector,
    pub scan: &'a Scan,
    pub plan: Option<&'a Plan>,
    pub world: &'a World,
    /// The run ends with this step.
    pub done: bool,
    /// The MPC step just taken (its QP, the applied solution, the diagnostics); `None` on the
    /// final step, where the goal was reached before the controller ran.
    pub mpc: Option<MpcStepView<'a>>,
}

/// The controller as it stands after one step: [`IkMpc::qp`] is the QP it solved (after any
/// damper relaxation) and [`IkMpc::solution`] the input sequence it applied.
#[derive(Clone, Copy)]
pub struct MpcStepView<'a> {
    pub controller: &'a IkMpc,
    pub output: &'a crate::control::MpcOutput,
}
