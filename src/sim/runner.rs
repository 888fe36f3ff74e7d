//! The loop of Fig. 3.14 as a type, [`Loop`], whose [`Loop::step`] runs one control period T_s
//! in named stages, each owning its state:
//!
//! 1. **sense** ([`Sensing`]): each LiDAR (the primary `lidar` and the `rig`) scans when due
//!    (every `period`, or every step), its scans reach the robot's side `latency` later, and the
//!    primary scan's returns are clustered (Alg. 3.6), on one core, while the evaluator records
//!    the truth of the state the last step ended in on the other;
//! 2. **progress** ([`Mission`]): the goals reached so far, the stuck verdict;
//! 3. **perceive** ([`Perception`]): the obstacle points of the latest clusters for the links at
//!    the current configuration;
//! 4. **plan** ([`Planning`]): re-plan when the segment is over, a new scan puts a return inside
//!    its polytope, or a local segment made no progress (Alg. 3.5, or a reconfiguration);
//! 5. **control** ([`Control`]): the IK-MPC over the segment's horizon (Alg. 3.7);
//! 6. **actuate**: the plant behind [`LoopPlant`] takes the set-points;
//! 7. **judge** ([`Judge`]): the step's truth and trajectory row.
//!
//! Data flows one way: the planner, the perception and the controller see only [`Scan`]s and
//! the measured joint state; the truth is read by the judge alone.

use std::collections::VecDeque;
use std::time::Instant;

use nalgebra::{Vector3, Vector6};

use super::config::RunConfig;
use super::plant::{self, LoopPlant};
use super::record::{RunSummary, Stats, StepRow};
use super::self_model::SelfModel;
use crate::control::mpc::{SelfWitness, MAX_OBSTACLE_POINTS};
use crate::control::{IkMpc, MpcInput, MpcOutput, ObstaclePoints as MpcObstacles};
use crate::params::LinkModel;
use crate::perception::world_model::frontier_points;
use crate::perception::{ObstacleFinder, ObstaclePoints, Percept, Scan, WorldModel};
use crate::planner::{BodyCheck, Plan, Planner};
use crate::robot::{Chain, Fk, Iso, JointVector, Workspace, N_JOINTS};
use crate::world::physics::Contact;
use crate::world::truth::TruthStep;
use crate::world::{MountedLidar, Scenario, SceneGeometry, Task, Truth, World};
use crate::Result;

/// What a run produced: the summary, the per-step rows and the planner's polytopes.
pub struct RunResult {
    /// The summary (`summary.json`).
    pub summary: RunSummary,
    /// One row per control step when `keep_rows` (`trajectory.csv`).
    pub rows: Vec<StepRow>,
    /// Every plan of the run (segments, temporary targets, polytopes), in order.
    pub plans: Vec<Plan>,
    /// The world as instantiated (obstacles at t = 0), for drawing.
    pub world: World,
    /// The collision truth of every step (per body × obstacle, ground and body-pair distances),
    /// for `distances.csv`.
    pub truth_steps: Vec<TruthStep>,
}

/// What a step observer sees.
pub struct StepView<'a> {
    /// The control step.
    pub k: usize,
    /// The most steps the run may take (the time limit over T_s).
    pub n_max: usize,
    /// Simulated time at the end of the step [s].
    pub t: f64,
    /// The measured joint position at `t`.
    pub q: &'a JointVector,
    /// The scan the controller's side used.
    pub scan: &'a Scan,
    /// The plan being followed.
    pub plan: Option<&'a Plan>,
    /// The world at `t` (for drawing; observers never feed back into the loop).
    pub world: &'a World,
    /// The world model's occupancy map (`map.enabled`), for drawing; `None` without it.
    pub map: Option<&'a crate::perception::occupancy::OccupancyMap>,
    /// The time to read `map` at: the latest scan's, at which perception read the barrier (free
    /// cells where things move expire with time) [s].
    pub map_t: f64,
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
    /// The controller.
    pub controller: &'a IkMpc,
    /// Its output of this step.
    pub output: &'a MpcOutput,
}

/// Runs `scenario` with `seed` under `config`. `on_step` is called after every step (progress
/// bars, frame capture); returning `false` stops the run early.
pub fn run(
    scenario: &Scenario,
    seed: Option<u64>,
    config: &RunConfig,
    on_step: &mut dyn FnMut(&StepView) -> bool,
) -> Result<RunResult> {
    Loop::new(scenario, seed, config)?.run(on_step)
}

/// Whether the loop goes on after a step.
enum Flow {
    Continue,
    End,
}

/// The closed loop of one run (Fig. 3.14): the world, the plant and the robot's side, stage by
/// stage.
pub struct Loop<'a> {
    scenario: &'a Scenario,
    config: &'a RunConfig,
    chain: Chain,
    wall: Instant,
    /// The truth: obstacles and ground, moved to each step's time.
    world: World,
    /// The world at t = 0, handed back in the result.
    world0: World,
    plant: Box<dyn LoopPlant>,
    sensing: Sensing,
    perception: Perception,
    planning: Planning,
    control: Control,
    judge: Judge,
    mission: Mission,
    /// Kinematics of the measured state, and of the state the current step ends in (computed
    /// once after actuation and carried over: the plant does not move in between).
    fk: Fk,
    fk_next: Fk,
    n_max: usize,
}

impl<'a> Loop<'a> {
    /// Instantiates the scene (random obstacles drawn with `seed`), the plant and every stage.
    pub fn new(scenario: &'a Scenario, seed: Option<u64>, config: &'a RunConfig) -> Result<Self> {
        config.validate()?;
        let wall = Instant::now();
        let chain = Chain::mycobot280();
        let ws = Workspace::mycobot280();
        let world = scenario.instantiate_with(seed, &chain, &ws)?;
        let q0 = scenario.q_init;
        let plant = plant::build(
            config.plant,
            &chain,
            &world,
            scenario.ground_z,
            &config.physics,
            &q0,
        )?;
        let sensing = Sensing::new(config, &chain, world.seed)?;
        let mut perception = Perception::new(config)?;
        // The self-filter of the LiDARs whose rays stop at the arm: padded by the reading
        // quantum, three σ of the range noise and `map.self_padding`, as the world model's.
        let lidars: Vec<&crate::params::LidarParams> =
            std::iter::once(&config.lidar).chain(&config.rig).collect();
        let pads = lidars
            .iter()
            .map(|l| {
                l.self_occlusion
                    .then_some(l.d_res + 3.0 * l.noise + config.map.self_padding)
            })
            .collect();
        perception
            .finder
            .set_self_filter(crate::perception::SelfFilter::new(&chain)?, pads);
        perception.finder.set_denoisers(&lidars);
        if config.map.enabled {
            let bodies0 = chain.fk(&q0).bodies;
            perception.finder.world_model = Some(WorldModel::new(
                config.map.clone(),
                &lidars,
                &chain,
                &ws,
                &bodies0,
                scenario.prior_margin,
            )?);
        }
        let time_limit = config.time_limit.unwrap_or(scenario.time_limit);
        let mut planning = Planning::new(&chain, ws, config)?;
        planning.planner.set_deadline(time_limit);
        let control = Control::new(&chain, config)?;
        let judge = Judge::new(&chain, config)?;
        let goals = match scenario.task {
            Task::ReachAndReturn => vec![scenario.target, scenario.p_init],
            Task::Reach => vec![scenario.target],
        };
        let n_max = (time_limit / config.mpc.ts).ceil() as usize;
        let fk = chain.fk(&q0);
        Ok(Loop {
            scenario,
            config,
            wall,
            world0: world.clone(),
            world,
            plant,
            sensing,
            perception,
            planning,
            control,
            judge,
            mission: Mission::new(goals, time_limit),
            fk_next: fk.clone(),
            fk,
            chain,
            n_max,
        })
    }

    /// Steps until a goal verdict, the time limit or the observer ends the run; then books the
    /// last step's truth and summarises.
    pub fn run(mut self, on_step: &mut dyn FnMut(&StepView) -> bool) -> Result<RunResult> {
        for k in 0..self.n_max {
            if let Flow::End = self.step(k, on_step)? {
                break;
            }
        }
        Ok(self.finish())
    }

    /// One control period T_s, stage by stage (Fig. 3.14).
    fn step(&mut self, k: usize, on_step: &mut dyn FnMut(&StepView) -> bool) -> Result<Flow> {
        let ts = self.config.mpc.ts;
        let t = k as f64 * ts;
        self.world.set_time(t);
        let (q, qd) = self.plant.measure();
        if !(q.iter().chain(qd.iter()).all(|v| v.is_finite())) {
            self.mission.failure = Some(format!(
                "the plant's joint state became non-finite at t = {t:.2} s"
            ));
            return Ok(Flow::End);
        }
        if k > 0 {
            std::mem::swap(&mut self.fk, &mut self.fk_next);
        }
        let p_ee = self.fk.ee_position();
        self.sense(t);
        if let Some(flow) = self.progress(k, t, &q, &p_ee, on_step) {
            return Ok(flow);
        }
        let goal = self.mission.goal();
        self.perception.perceive(&self.fk, self.config)?;
        if self.perception.fresh
            && self.perception.percept.moved.is_empty()
            && self
                .mission
                .walled_in(t, &self.perception.percept.cloud, self.config)
        {
            return Ok(Flow::End);
        }
        self.planning.plan(
            t,
            (&q, &qd),
            &goal,
            &self.sensing.front,
            &self.perception,
            self.mission.best_t,
            self.config,
            &mut self.judge.stats,
        );
        let cur = self.planning.current();
        let out = self.control.control(
            t,
            q,
            qd,
            &self.fk,
            cur,
            &self.perception,
            self.planning.approach,
            &mut self.judge.stats,
        )?;
        self.perception.fresh = false;
        let ended = self.actuate(&out);
        self.world.set_time(t + ts);
        let q1 = ended.q;
        self.judge.queue(
            ended,
            t + ts,
            &self.fk_next,
            &out,
            self.planning.current(),
            &self.perception,
        );
        self.judge.stats.sim_time = t + ts;
        if !on_step(&StepView {
            k,
            n_max: self.n_max,
            t: t + ts,
            q: &q1,
            scan: &self.sensing.front,
            plan: Some(self.planning.current()),
            world: &self.world,
            map: self.perception.finder.world_model.as_ref().map(|w| &w.map),
            map_t: self.sensing.front.time,
            done: false,
            mpc: Some(MpcStepView {
                controller: &self.control.mpc,
                output: &out,
            }),
        }) {
            self.mission.failure = Some("stopped by the caller".into());
            return Ok(Flow::End);
        }
        if k + 1 == self.n_max {
            self.mission.time_out(&p_ee);
        }
        Ok(Flow::Continue)
    }

    /// Stage 1, sense: takes the scans due from the measured configuration (every LiDAR of
    /// the rig on its own schedule) and clusters the primary scan that reaches the robot's
    /// side, on one core, while the judge records the truth of the state the last step ended in
    /// on the other (both read the same world at the same time, and neither sees the other's
    /// data).
    fn sense(&mut self, t: f64) {
        self.sensing.clear_arrivals();
        let due = self.sensing.due(t);
        let pend = self.judge.pending.take();
        let (sensing, finder, world, fk) = (
            &mut self.sensing,
            &mut self.perception.finder,
            &self.world,
            &self.fk,
        );
        let truth = &mut self.judge.truth;
        let mut scan_now = || due.then(|| sensing.scan(finder, world, fk, t));
        let sensed = match &pend {
            Some(pd) if due => in_parallel(|| pd.record(truth, &world.geometry), scan_now).1,
            Some(pd) => {
                pd.record(truth, &world.geometry);
                None
            }
            None => scan_now(),
        };
        if let Some(pd) = pend {
            self.judge.book(pd);
        }
        if let Some(sensed) = sensed {
            if let Some(us) = sensed.cast_us {
                self.judge.stats.lidar_us.push(us);
            }
            if sensed.primary {
                self.sensing.publish(&mut self.perception);
            }
        }
    }

    /// Stage 2, progress: books a reached goal (the run ends at the last one) and the stuck
    /// verdict; `Some` when the run ends here.
    fn progress(
        &mut self,
        k: usize,
        t: f64,
        q: &JointVector,
        p_ee: &Vector3<f64>,
        on_step: &mut dyn FnMut(&StepView) -> bool,
    ) -> Option<Flow> {
        let on_route = self.planning.on_route();
        match self.mission.update(t, p_ee, on_route, self.config) {
            Progress::Going => None,
            Progress::NextGoal => {
                self.judge.stats.goal_times.push(t);
                self.planning.plan = None; // plan towards the next goal now
                None
            }
            Progress::Stuck => Some(Flow::End),
            Progress::Done(dist) => {
                self.judge.stats.goal_times.push(t);
                self.judge.stats.final_error = dist;
                self.judge.stats.sim_time = t;
                on_step(&StepView {
                    k,
                    n_max: self.n_max,
                    t,
                    q,
                    scan: &self.sensing.front,
                    plan: self.planning.plans.last(),
                    world: &self.world,
                    map: self.perception.finder.world_model.as_ref().map(|w| &w.map),
                    map_t: self.sensing.front.time,
                    done: true,
                    mpc: None,
                });
                Some(Flow::End)
            }
        }
    }

    /// Stage 6, actuate: the plant takes the MPC's set-points for one T_s; the contacts its
    /// engine reports go to the judge, the kinematics of the new state to `fk_next`; the
    /// measured state and the plant's body poses it ended in.
    fn actuate(&mut self, out: &MpcOutput) -> EndState {
        self.plant.apply(out, self.config.mpc.ts);
        self.plant
            .contacts(self.config.truth.contact_distance, &mut self.judge.contacts);
        let (q1, qd1) = self.plant.measure();
        self.chain.fk_into(&q1, &mut self.fk_next);
        EndState {
            q: q1,
            qd: qd1,
            bodies: self.plant.body_poses(&self.fk_next),
        }
    }

    /// Books the last step's truth and builds the result.
    fn finish(mut self) -> RunResult {
        if let Some(pd) = self.judge.pending.take() {
            self.world.set_time(pd.time);
            pd.record(&mut self.judge.truth, &self.world.geometry);
            self.judge.book(pd);
        }
        let (qf, _) = self.plant.measure();
        let p_final = self.chain.fk(&qf).ee_position();
        let mut stats = std::mem::take(&mut self.judge.stats);
        stats.final_error = (p_final - self.mission.goal()).norm();
        let counters = self.control.mpc.counters();
        let summary = RunSummary::new(
            self.scenario,
            self.world.seed,
            self.config,
            &self.mission.reached,
            stats,
            self.planning
                .plans
                .iter()
                .filter(|p| !p.continuation)
                .count(),
            self.judge.truth.summary(),
            counters.fallbacks,
            counters.relaxed,
            self.mission.failure.take(),
            self.wall.elapsed().as_secs_f64(),
        );
        RunResult {
            summary,
            rows: self.judge.rows,
            plans: self.planning.plans,
            world: self.world0,
            truth_steps: self.judge.truth.into_steps(),
        }
    }
}

/// The sensor's stage: the LiDARs (the primary `lidar` first, then the `rig`), each with its
/// schedule and the scans it took that are still on their way to the robot's side
/// (`lidar.latency`); the primary scan the controller's side uses (`front`) and the one being
/// delivered (`back`); the latest scan of every rig LiDAR.
struct Sensing {
    lidars: Vec<Sensor>,
    front: Scan,
    back: Scan,
    /// The latest scan delivered of each rig LiDAR (`lidars[1..]`); empty until its first.
    rig: Vec<Scan>,
    /// Per LiDAR: whether one of its scans was delivered this step.
    arrived: Vec<bool>,
}

/// One LiDAR with its schedule and its scans in flight.
struct Sensor {
    lidar: MountedLidar,
    /// `period` [s]; 0 = every control step.
    period: f64,
    /// `latency` [s].
    latency: f64,
    last_scan_t: f64,
    /// Scans taken and not yet delivered, oldest first, each with the body poses it was taken
    /// at (the self-filter needs the arm as it was then).
    queue: VecDeque<(Scan, [Iso; N_JOINTS + 1])>,
    /// Buffers for the next scans (a delivered slot's old scan comes back here).
    spare: Vec<Scan>,
}

impl Sensor {
    /// Whether a scan is due at `t` (the first step always).
    fn due(&self, t: f64) -> bool {
        self.period <= 0.0 || t - self.last_scan_t >= self.period - 1e-9
    }

    /// Takes a scan at `t` with the arm's bodies at `bodies` and queues it.
    fn take(&mut self, world: &World, bodies: &[Iso; N_JOINTS + 1], t: f64) {
        let mut scan = self.spare.pop().unwrap_or_default();
        self.lidar.scan_into(&world.geometry, bodies, t, &mut scan);
        self.queue.push_back((scan, *bodies));
        self.last_scan_t = t;
    }

    /// Whether the oldest scan in flight reaches the robot's side at `t`.
    fn ready(&self, t: f64) -> bool {
        self.queue
            .front()
            .is_some_and(|(s, _)| t - s.time >= self.latency - 1e-9)
    }

    /// Delivers the oldest scan in flight into `slot`, whose old scan becomes a spare buffer;
    /// the body poses it was taken at.
    fn deliver(&mut self, slot: &mut Scan) -> [Iso; N_JOINTS + 1] {
        let (scan, bodies) = self.queue.pop_front().expect("a scan in flight (`ready`)");
        self.spare.push(std::mem::replace(slot, scan));
        bodies
    }
}

/// What one sensing stage did.
struct Sensed {
    /// Wall time of the step's casts, every LiDAR that scanned together [µs]; `None` when
    /// none scanned.
    cast_us: Option<f64>,
    /// Whether a primary scan reached the robot's side (it is in `back`, clustered).
    primary: bool,
}

impl Sensing {
    /// The primary LiDAR (`lidar`) and the `rig`, mounted on `chain`; their noise and dropout
    /// drawn from the run's `seed` (LiDAR i from stream i of it).
    fn new(config: &RunConfig, chain: &Chain, seed: u64) -> Result<Self> {
        let mut lidars = Vec::with_capacity(1 + config.rig.len());
        for (i, p) in std::iter::once(&config.lidar)
            .chain(&config.rig)
            .enumerate()
        {
            let key = match i {
                0 => "lidar".to_string(),
                i => format!("rig.{}", i - 1),
            };
            let mut lidar = MountedLidar::new(p, chain, &key)?;
            lidar.seed(seed, i as u64);
            lidars.push(Sensor {
                lidar,
                period: p.period,
                latency: p.latency,
                last_scan_t: f64::NEG_INFINITY,
                queue: VecDeque::new(),
                spare: Vec::new(),
            });
        }
        let n = lidars.len();
        Ok(Sensing {
            lidars,
            front: Scan::default(),
            back: Scan::default(),
            rig: vec![Scan::default(); n - 1],
            arrived: vec![false; n],
        })
    }

    /// Whether any LiDAR scans at `t` or has a scan reaching the robot's side then.
    fn due(&self, t: f64) -> bool {
        self.lidars.iter().any(|s| s.due(t) || s.ready(t))
    }

    /// Forgets which scans arrived in the last step.
    fn clear_arrivals(&mut self) {
        self.arrived.iter_mut().for_each(|a| *a = false);
    }

    /// Takes the scans due at `t` from the body poses of `fk`, then delivers those whose
    /// latency has passed: the primary one into the back buffer, clustered with the body poses
    /// it was taken at (for the self-filter), the others into their slots.
    fn scan(&mut self, finder: &mut ObstacleFinder, world: &World, fk: &Fk, t: f64) -> Sensed {
        let t0 = Instant::now();
        let mut took = false;
        for s in &mut self.lidars {
            if s.due(t) {
                s.take(world, &fk.bodies, t);
                took = true;
            }
        }
        let cast_us = took.then(|| t0.elapsed().as_secs_f64() * 1e6);
        // The rig's scans first, into the world model, so that the primary scan's clustering
        // sees what they showed.
        let mut primary = false;
        for (i, s) in self.lidars.iter_mut().enumerate().rev() {
            while s.ready(t) {
                if i == 0 {
                    let bodies = s.deliver(&mut self.back);
                    finder.cluster_at(&mut self.back, &bodies);
                    primary = true;
                } else {
                    let bodies = s.deliver(&mut self.rig[i - 1]);
                    finder.observe(&mut self.rig[i - 1], i, &bodies);
                }
                self.arrived[i] = true;
            }
        }
        Sensed { cast_us, primary }
    }

    /// Hands the primary scan just delivered and its clusters to the controller's side; the
    /// old buffers become the workspace of the next delivery.
    fn publish(&mut self, perception: &mut Perception) {
        std::mem::swap(&mut self.front, &mut self.back);
        perception.finder.publish(&mut perception.percept);
        perception.fresh = true;
    }

    /// Every LiDAR's latest scan on the robot's side, the primary (`front`, what the planner
    /// uses) first, then the rig's in the order of `rig`; a LiDAR none of whose scans has
    /// arrived yet gives an empty scan. Each scan carries its own origin, world directions
    /// and time taken.
    #[cfg(test)]
    fn scans(&self) -> impl Iterator<Item = &Scan> + '_ {
        std::iter::once(&self.front).chain(&self.rig)
    }

    /// The scans that reached the robot's side this step (after [`Sensing::publish`]), in the
    /// order of [`Sensing::scans`].
    #[cfg(test)]
    fn arrived(&self) -> impl Iterator<Item = &Scan> + '_ {
        self.scans()
            .zip(&self.arrived)
            .filter(|(_, &a)| a)
            .map(|(s, _)| s)
    }
}

/// The perception stage: the clusters of the latest scan (with the return memory and the
/// moving-obstacle detection) and, each step, the obstacle points the MPC's dampers act on.
struct Perception {
    finder: ObstacleFinder,
    /// The latest clusters, as published by [`Sensing::publish`].
    percept: Percept,
    /// Whether `percept` came with this step's scan.
    fresh: bool,
    obs: ObstaclePoints,
    /// The MPC's obstacle points of this step.
    points: MpcObstacles,
    /// Distance from the nearest obstacle point to its link as the dampers see it (its
    /// segment, or its joint origin with `mpc.link_model = joint-origins`) [m].
    perceived: f64,
}

impl Perception {
    fn new(config: &RunConfig) -> Result<Self> {
        Ok(Perception {
            finder: ObstacleFinder::with_memory(config.perception.clone(), &config.lidar)?,
            percept: Percept::default(),
            fresh: false,
            obs: ObstaclePoints::default(),
            points: MpcObstacles::new(),
            perceived: f64::INFINITY,
        })
    }

    /// Stage 3, perceive: the obstacle points of the latest clusters for the links at the
    /// configuration of `fk` (Alg. 3.6), and each link's nearest return that moved into space
    /// seen free, assumed to approach at `mpc.moving_obstacle_speed`.
    fn perceive(&mut self, fk: &Fk, config: &RunConfig) -> Result<()> {
        let segs = link_segments(fk, config.mpc.link_model);
        self.percept.closest_to_segments(&segs, &mut self.obs);
        self.points.clear();
        self.perceived = f64::INFINITY;
        for (i, list) in self.obs.per_link.iter().enumerate() {
            let (a, b) = segs[i];
            for p in list.iter().take(MAX_OBSTACLE_POINTS) {
                self.points.push(i + 1, *p)?;
                let c = crate::perception::closest_on_segment(&a, &b, p);
                self.perceived = self.perceived.min((p - c).norm());
            }
        }
        if !self.percept.frontier.is_empty() {
            let (d_i, d_s) = (
                config.body_margin + config.map.unknown_d_i,
                config.body_margin + config.map.unknown_d_s,
            );
            for (i, pts) in frontier_points(&self.percept.frontier, &segs)
                .iter()
                .enumerate()
            {
                for p in pts.iter().flatten() {
                    if self.points.has_room(i + 1) {
                        self.points.push_bounded(i + 1, *p, d_i, d_s)?;
                    }
                }
            }
        }
        if !self.percept.moved.is_empty() {
            for (i, p) in self
                .percept
                .moved_closest_to_segments(&segs)
                .iter()
                .enumerate()
            {
                if let Some(p) = p {
                    if self.points.has_room(i + 1) {
                        self.points
                            .push_moving(i + 1, *p, config.mpc.moving_obstacle_speed)?;
                    }
                }
            }
        }
        Ok(())
    }
}

/// The links as the obstacle points are found for (Alg. 3.6): the link segments (frame i−1
/// origin → frame i origin), or the joint origins as segments of zero length (which is what
/// the closest points of a point are).
fn link_segments(fk: &Fk, model: LinkModel) -> [(Vector3<f64>, Vector3<f64>); N_JOINTS] {
    match model {
        LinkModel::JointOrigins => {
            std::array::from_fn(|i| (fk.frame_origin(i + 1), fk.frame_origin(i + 1)))
        }
        LinkModel::Segments => {
            std::array::from_fn(|i| (fk.frame_origin(i), fk.frame_origin(i + 1)))
        }
    }
}

/// The planning stage: the local planner (Alg. 3.5) with its reconfiguration, the plan being
/// followed and every plan of the run.
struct Planning {
    planner: Planner,
    body_view: BodyView,
    plan: Option<Plan>,
    plans: Vec<Plan>,
    /// The (d_i, d_s) of the end effector's links on a final approach near a surface
    /// ([`near_surface`]).
    approach: Option<(f64, f64)>,
}

impl Planning {
    fn new(chain: &Chain, ws: Workspace, config: &RunConfig) -> Result<Self> {
        Ok(Planning {
            planner: Planner::new(
                chain.clone(),
                ws,
                config.planner.clone(),
                config.lidar.clone(),
                config.controller_limits(),
            )?,
            body_view: BodyView {
                model: SelfModel::new(chain)?,
                clearance: config.planner.reconfigure_clearance + config.body_margin,
                unknown_clearance: config.body_margin + config.map.unknown_d_s,
                ground_clearance: config.body_margin,
                self_clearance: config.mpc.self_body_d_s + 0.005,
                cloud: Vec::new(),
                unknown: Vec::new(),
            },
            plan: None,
            plans: Vec::new(),
            approach: None,
        })
    }

    /// Whether the plan being followed is a reconfiguration route (a joint-space motion).
    fn on_route(&self) -> bool {
        self.plan.as_ref().is_some_and(|p| p.reconfiguration)
    }

    /// The plan being followed (there is one after [`Planning::plan`]).
    fn current(&self) -> &Plan {
        self.plan.as_ref().expect("a plan exists after re-planning")
    }

    /// Stage 4, plan: re-plans when the segment is over, when this step's scan finds a return
    /// inside its polytope, or when a local segment has made no progress for
    /// `replan_stuck_after` (a slow one near a singularity can last 17 s); the planner tries a
    /// reconfiguration first, then Alg. 3.5.
    #[allow(clippy::too_many_arguments)]
    fn plan(
        &mut self,
        t: f64,
        (q, qd): (&JointVector, &JointVector),
        goal: &Vector3<f64>,
        scan: &Scan,
        perception: &Perception,
        best_t: f64,
        config: &RunConfig,
        stats: &mut Stats,
    ) {
        self.planner.record_joints(q, qd);
        let replan = match &self.plan {
            None => true,
            Some(p) => {
                t >= p.segment.t_end() - 1e-9
                    || (perception.fresh
                        && p.polytope
                            .as_ref()
                            .is_some_and(|poly| scan.returns().any(|r| poly.contains(r, 0.0))))
                    || (config.replan_stuck_after > 0.0
                        && !p.reconfiguration
                        && t - p.segment.t0 >= config.replan_stuck_after
                        && t - best_t >= config.replan_stuck_after)
            }
        };
        if !replan {
            return;
        }
        let planner = &mut self.planner;
        let world_model = perception.finder.world_model.as_ref();
        let p_new = self
            .body_view
            .with_check(&perception.percept.cloud, world_model, scan.time, |check| {
                planner.reconfigure(q, goal, t, check)
            })
            .unwrap_or_else(|| planner.plan(scan, q, goal, t));
        self.approach = if p_new.target_inside {
            near_surface(
                (p_new.d_influence, p_new.d_security),
                goal,
                &perception.percept.cloud,
                config.body_margin,
            )
        } else {
            None
        };
        stats.planner_ms.push(p_new.total_time_s * 1e3);
        self.plans.push(p_new.clone());
        self.plan = Some(p_new);
    }
}

/// Room the final approach leaves between the goal and the nearest return [m]: half the goal
/// tolerance of 1 cm.
const GOAL_GAP: f64 = 0.005;

/// Least security distance of the [`APPROACH_LINKS`] on a final approach, beyond the body
/// margin [m]. At 0 the wrist touched the ground under a target 2.5–3 cm above it (the wrist
/// LiDAR's blind cone leaves the ground under the wrist without returns).
const APPROACH_FLOOR: f64 = 0.01;

/// How long the end effector must have made no progress towards a walled-in goal before the
/// run ends as unreachable ([`Mission::walled_in`]) [s]: as long as the planner waits before its
/// first route search (`planner.reconfigure_after`'s default).
const UNREACHABLE_AFTER: f64 = 3.0;

/// Returns of the perceived cloud within [`walled_in_radius`] of the goal that wall it in: one
/// or two may be noise (`lidar.noise`).
const WALL_RETURNS: usize = 3;

/// What the final approach keeps between the end effector and every return: the body margin plus
/// the smaller of [`APPROACH_FLOOR`] ([`near_surface`]) and its own security distance
/// (`d_security - relax_inside`) [m].
fn approach_keep(config: &RunConfig) -> f64 {
    let pp = &config.planner;
    config.body_margin + APPROACH_FLOOR.min(pp.d_security - pp.relax_inside)
}

/// The radius about the goal that must hold no return for the final approach to reach it:
/// [`approach_keep`] less `goal_tolerance`, less three σ of the LiDAR's range noise, so that
/// noisy returns of a surface just outside it do not wall a goal in (with `lidar.noise = 0.005`
/// and no such allowance, `heldout/low_target` seed 9, a success before, ended as unreachable
/// on 3 returns 2.8–3.0 cm from a target 4 cm above the ground) [m]. Zero or less (the thesis
/// preset has no body margin): no goal is ever walled in.
fn walled_in_radius(config: &RunConfig) -> f64 {
    approach_keep(config) - config.goal_tolerance - 3.0 * config.lidar.noise
}

/// The links that carry the end effector to the goal: the wrist (5) and the end effector (6).
const APPROACH_LINKS: [usize; 2] = [5, 6];

/// A goal near a surface (a table top, the ground, a shelf board): on the final approach
/// (`plan.target_inside`) the security distance of the [`APPROACH_LINKS`], with the body margin
/// on top, must not exceed the goal's own distance to the nearest perceived return less
/// [`GOAL_GAP`], or the arm hovers short of the goal, held off the surface beside it. The
/// (d_i, d_s) those links get, the body margin included: lowered so, never below the body
/// margin plus [`APPROACH_FLOOR`], `None` when the plan's own are not above it. The other
/// links keep the plan's: with it for every link, the upper arm grazed an obstacle its sparse
/// returns under-represent (`heldout/low_target` seed 5, 0.9 mm).
fn near_surface(
    (d_i, d_s): (f64, f64),
    goal: &Vector3<f64>,
    cloud: &[Vector3<f64>],
    margin: f64,
) -> Option<(f64, f64)> {
    let c = cloud
        .iter()
        .map(|p| (p - goal).norm())
        .fold(f64::INFINITY, f64::min);
    let cap = (c - GOAL_GAP - margin).max(APPROACH_FLOOR);
    (cap < d_s).then_some((cap + (d_i - d_s) + margin, cap + margin))
}

/// What the planner's reconfiguration may know of the arm's body: its own self-collision model
/// and the clearances its routes keep (the perceived cloud comes with each check), and with the
/// world model the whole map's barrier, in buffers kept for the next check.
struct BodyView {
    model: SelfModel,
    clearance: f64,
    /// What a route keeps from the boundary of unknown space: the body margin plus
    /// `map.unknown_d_s`, the dampers' security distance of that boundary [m].
    unknown_clearance: f64,
    ground_clearance: f64,
    self_clearance: f64,
    cloud: Vec<Vector3<f64>>,
    unknown: Vec<Vector3<f64>>,
}

impl BodyView {
    /// Runs `f` with a [`BodyCheck`] over `cloud`. With the world model the check also sees
    /// its occupied cells and its boundary of unknown space over the whole grid at time `t`
    /// (the scan's), not only within `map.reach` of the arm as the dampers do: a route leaves
    /// that box, and one that crossed unknown space was held off it by the dampers and given
    /// up as off its path, again and again (`cluttered` seed 1, stuck 0.4 m short).
    fn with_check<R>(
        &mut self,
        cloud: &[Vector3<f64>],
        world_model: Option<&crate::perception::world_model::WorldModel>,
        t: f64,
        f: impl FnOnce(&mut BodyCheck) -> R,
    ) -> R {
        self.cloud.clear();
        self.unknown.clear();
        let cloud = match world_model {
            Some(wm) => {
                self.cloud.extend_from_slice(cloud);
                wm.map.barrier_all(t, &mut self.cloud, &mut self.unknown);
                &self.cloud[..]
            }
            None => cloud,
        };
        let within = self.self_clearance;
        let model = &mut self.model;
        let mut self_distance = |fk: &Fk| model.min_distance(&fk.bodies, within);
        let mut check = BodyCheck {
            cloud,
            clearance: self.clearance,
            unknown: &self.unknown,
            unknown_clearance: self.unknown_clearance,
            ground_clearance: self.ground_clearance,
            self_clearance: self.self_clearance,
            self_distance: &mut self_distance,
        };
        f(&mut check)
    }
}

/// The control stage: the IK-MPC, the self-collision witnesses it is given, and its reference
/// buffers.
struct Control {
    mpc: IkMpc,
    /// The body self-collision model (with `mpc.self_bodies`).
    self_model: Option<SelfModel>,
    witnesses: Vec<SelfWitness>,
    x_d: Vec<Vector6<f64>>,
    xd_d: Vec<Vector6<f64>>,
    joint_ref: Vec<(JointVector, JointVector)>,
    qdd_prev: JointVector,
    /// Added to the plan's d_i and d_s (`body_margin`).
    body_margin: f64,
}

impl Control {
    fn new(chain: &Chain, config: &RunConfig) -> Result<Self> {
        let m = config.mpc.horizon;
        Ok(Control {
            mpc: IkMpc::with(
                chain.clone(),
                config.mpc.clone(),
                config.controller_limits(),
                config.solver,
            )?,
            self_model: if config.mpc.self_bodies {
                Some(SelfModel::new(chain)?)
            } else {
                None
            },
            witnesses: Vec::with_capacity(16),
            x_d: vec![Vector6::zeros(); m],
            xd_d: vec![Vector6::zeros(); m],
            joint_ref: Vec::with_capacity(m),
            qdd_prev: JointVector::zeros(),
            body_margin: config.body_margin,
        })
    }

    /// Stage 5, control: the segment sampled over the horizon (a joint reference for a
    /// reconfiguration route), the obstacle points and the body-margined distances of the plan,
    /// the self-collision witnesses, and one MPC step (Alg. 3.7).
    #[allow(clippy::too_many_arguments)]
    fn control(
        &mut self,
        t: f64,
        q: JointVector,
        qd: JointVector,
        fk: &Fk,
        plan: &Plan,
        perception: &Perception,
        approach: Option<(f64, f64)>,
        stats: &mut Stats,
    ) -> Result<MpcOutput> {
        let params = self.mpc.params();
        let (m, ts) = (params.horizon, params.ts);
        let witness_range = params.self_witness_range();
        self.joint_ref.clear();
        for i in 0..m {
            let ti = t + (i + 1) as f64 * ts;
            let s = plan.segment.sample(ti);
            self.x_d[i] = s.x;
            self.xd_d[i] = s.xd;
            if let Some(r) = plan.segment.sample_joints(ti) {
                self.joint_ref.push(r);
            }
        }
        self.mpc.set_joint_reference(&self.joint_ref);
        if let Some(sm) = &mut self.self_model {
            sm.witnesses(&fk.bodies, witness_range, &mut self.witnesses);
            self.mpc.set_self_witnesses(&self.witnesses);
        }
        let margin = self.body_margin;
        let bounded;
        let obstacles = match approach {
            Some((d_i, d_s)) => {
                let mut points = perception.points;
                for link in APPROACH_LINKS {
                    points.bound_link(link, d_i, d_s)?;
                }
                bounded = points;
                &bounded
            }
            None => &perception.points,
        };
        let input = MpcInput {
            q,
            qd,
            qdd_prev: self.qdd_prev,
            x_d: &self.x_d,
            xd_d: &self.xd_d,
            obstacles,
            d_i: plan.d_influence + margin,
            d_s: plan.d_security + margin,
        };
        let out = self.mpc.step(&input)?;
        stats.mpc_us.push(out.diag.step_us);
        self.qdd_prev = out.qdd;
        Ok(out)
    }
}

/// The evaluator's stage: the truth, the run's statistics and rows, and the state the last step
/// ended in, waiting to be recorded beside the next scan.
struct Judge {
    truth: Truth,
    stats: Stats,
    rows: Vec<StepRow>,
    keep_rows: bool,
    pending: Option<PendingTruth>,
    /// The contacts the plant reported after this step's actuation, and a spare buffer.
    contacts: Vec<Contact>,
    spare_contacts: Vec<Contact>,
}

/// The state a step's actuation ended in: measured joints and the plant's body poses.
struct EndState {
    q: JointVector,
    qd: JointVector,
    bodies: [Iso; N_JOINTS + 1],
}

impl Judge {
    fn new(chain: &Chain, config: &RunConfig) -> Result<Self> {
        Ok(Judge {
            truth: Truth::new(chain, &config.limits, &config.truth)?,
            stats: Stats::default(),
            rows: Vec::new(),
            keep_rows: config.keep_rows,
            pending: None,
            contacts: Vec::new(),
            spare_contacts: Vec::new(),
        })
    }

    /// Stage 7, judge: queues the state this step ended in (at `time`) for the truth, which
    /// records it at the start of the next step beside the scan (it reads the same world at the
    /// same time, and the plant does not move in between), with its trajectory row.
    fn queue(
        &mut self,
        ended: EndState,
        time: f64,
        fk_next: &Fk,
        out: &MpcOutput,
        plan: &Plan,
        perception: &Perception,
    ) {
        debug_assert!(self.pending.is_none(), "the last step's truth is recorded");
        let EndState {
            q: q1,
            qd: qd1,
            bodies,
        } = ended;
        let row = self.keep_rows.then(|| StepRow {
            t: time,
            q: q1,
            qd: qd1,
            qdd: out.qdd,
            ee: fk_next.ee_pose(),
            reference: plan.segment.sample(time).x,
            perceived_m: perception.perceived,
            clearance_m: f64::NAN,
            self_clearance_m: f64::NAN,
            mpc_us: out.diag.step_us,
            fallback: out.diag.fallback,
            d_security_m: plan.d_security,
        });
        let mut step_contacts = std::mem::take(&mut self.spare_contacts);
        std::mem::swap(&mut step_contacts, &mut self.contacts);
        self.pending = Some(PendingTruth {
            time,
            q: q1,
            qd: qd1,
            bodies,
            contacts: step_contacts,
            row,
        });
    }

    /// Books a recorded step (first contact, the row's clearances) and takes its contact buffer
    /// back for reuse.
    fn book(&mut self, pd: PendingTruth) {
        self.spare_contacts = pd.finish(&self.truth, &mut self.stats, &mut self.rows);
    }
}

/// What [`Mission::update`] found.
enum Progress {
    /// On the way to the current goal.
    Going,
    /// A goal was reached; the next one is now current.
    NextGoal,
    /// The last goal was reached, at this distance [m].
    Done(f64),
    /// No progress for `stuck_time`: the run fails.
    Stuck,
}

/// The task's goals (the target, then home for `reach_and_return`), which are reached, the
/// progress towards the current one and the run's failure reason.
struct Mission {
    goals: Vec<Vector3<f64>>,
    idx: usize,
    reached: Vec<bool>,
    /// The nearest the end effector has come to the current goal, and when.
    best_dist: f64,
    best_t: f64,
    time_limit: f64,
    failure: Option<String>,
}

impl Mission {
    fn new(goals: Vec<Vector3<f64>>, time_limit: f64) -> Self {
        Mission {
            reached: vec![false; goals.len()],
            goals,
            idx: 0,
            best_dist: f64::INFINITY,
            best_t: 0.0,
            time_limit,
            failure: None,
        }
    }

    fn goal(&self) -> Vector3<f64> {
        self.goals[self.idx]
    }

    fn goal_name(&self) -> &'static str {
        if self.idx == 0 {
            "target"
        } else {
            "home position"
        }
    }

    /// Books whether the end effector at `p_ee` reached the current goal (within
    /// `goal_tolerance`) and the stuck clock (paused while `on_route`).
    fn update(
        &mut self,
        t: f64,
        p_ee: &Vector3<f64>,
        on_route: bool,
        config: &RunConfig,
    ) -> Progress {
        let dist = (p_ee - self.goal()).norm();
        let mut progress = Progress::Going;
        if dist <= config.goal_tolerance {
            self.reached[self.idx] = true;
            if self.idx + 1 < self.goals.len() {
                self.idx += 1;
                self.best_dist = f64::INFINITY;
                self.best_t = t;
                progress = Progress::NextGoal;
            } else {
                return Progress::Done(dist);
            }
        }
        let dist = (p_ee - self.goal()).norm();
        if on_route && matches!(progress, Progress::Going) {
            self.best_t += config.mpc.ts;
        }
        if dist < self.best_dist - config.stuck_progress {
            self.best_dist = dist;
            self.best_t = t;
        } else if t - self.best_t > config.stuck_time {
            self.failure = Some(format!(
                "stuck: no progress towards the {} for {:.1} s (at {:.3} m from it, t = {t:.2} s)",
                self.goal_name(),
                config.stuck_time,
                dist
            ));
            return Progress::Stuck;
        }
        progress
    }

    /// Whether the current goal is out of the controller's reach, by what it perceives (issue
    /// "Every solvable scene", item 5): no progress for [`UNREACHABLE_AFTER`] and
    /// [`WALL_RETURNS`] or more returns of `cloud` within [`walled_in_radius`] of the goal. The
    /// final approach keeps the end effector [`approach_keep`] from every return, so with
    /// returns nearer the goal than that less the goal tolerance no end-effector position
    /// within the tolerance is allowed: the run ends as unreachable, with the reason.
    fn walled_in(&mut self, t: f64, cloud: &[Vector3<f64>], config: &RunConfig) -> bool {
        if t - self.best_t < UNREACHABLE_AFTER {
            return false;
        }
        let radius = walled_in_radius(config);
        if radius <= 0.0 {
            return false;
        }
        let goal = self.goal();
        let (within, nearest) = cloud.iter().fold((0usize, f64::INFINITY), |(n, m), p| {
            let d = (p - goal).norm();
            (n + (d < radius) as usize, m.min(d))
        });
        if within < WALL_RETURNS {
            return false;
        }
        self.failure = Some(format!(
            "unreachable: the {} lies {nearest:.3} m from a perceived surface ({within} returns within {radius:.3} m: the final approach keeps the end effector {:.3} m from every return and must come within {:.3} m of the goal); no progress for {:.1} s (t = {t:.2} s)",
            self.goal_name(),
            approach_keep(config),
            config.goal_tolerance,
            t - self.best_t,
        ));
        true
    }

    /// The time limit was reached with the end effector at `p_ee`. The limit is printed as
    /// given (`{:?}`: 20.0, 4.5, 0.05), not rounded to one decimal (0.05 read "0.1 s").
    fn time_out(&mut self, p_ee: &Vector3<f64>) {
        self.failure = Some(format!(
            "time limit of {:?} s reached at {:.3} m from the {}",
            self.time_limit,
            (p_ee - self.goal()).norm(),
            self.goal_name()
        ));
    }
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

#[cfg(test)]
mod sensing_tests {
    use super::*;
    use crate::params::{LidarParams, LinkRef, RayFrame};
    use nalgebra::Point3;

    /// The `cluttered` scene (seed 1) with the sensing and perception stages of `config`.
    fn setup(config: &RunConfig) -> (Chain, World, JointVector, Sensing, Perception) {
        let chain = Chain::mycobot280();
        let sc = Scenario::builtin("cluttered").unwrap();
        let world = sc.instantiate(Some(1)).unwrap();
        let sensing = Sensing::new(config, &chain, world.seed).unwrap();
        let perception = Perception::new(config).unwrap();
        (chain, world, sc.q_init, sensing, perception)
    }

    /// The sensing stage at `t` as [`Loop::sense`] runs it (without the truth beside it);
    /// whether a primary scan arrived.
    fn sense(s: &mut Sensing, p: &mut Perception, world: &World, fk: &Fk, t: f64) -> bool {
        s.clear_arrivals();
        p.fresh = false;
        if !s.due(t) {
            return false;
        }
        let sensed = s.scan(&mut p.finder, world, fk, t);
        if sensed.primary {
            s.publish(p);
        }
        sensed.primary
    }

    /// The primary LiDAR and a forearm one whose rays turn with link 3: two scans per step, the
    /// primary's from p_EE with the world grid, the forearm's from its offset on link 3 with the
    /// grid turned by the link, and turning with it when joint 3 moves.
    #[test]
    fn a_goal_near_a_surface_lowers_the_approach_links_distances_to_a_floor() {
        let goal = Vector3::new(0.0, -0.22, -0.02);
        // The ground 3 cm below the goal: d_s 2 cm + 3 cm margin would hold the end effector
        // 2 cm short; lowered to 3 cm − 5 mm gap, floored at margin + 1 cm = 4 cm.
        let ground = [
            Vector3::new(0.01, -0.22, -0.05),
            Vector3::new(0.2, 0.0, -0.05),
        ];
        let (d_i, d_s) = near_surface((0.03, 0.02), &goal, &ground, 0.03).unwrap();
        assert!(
            (d_s - 0.04).abs() < 1e-12 && (d_i - 0.05).abs() < 1e-12,
            "{d_i} {d_s}"
        );
        // 6 cm below: 6 − 0.5 − 3 = 2.5 cm, above the plan's 2 cm: nothing to lower.
        let far = [Vector3::new(0.0, -0.22, -0.08)];
        assert_eq!(near_surface((0.03, 0.02), &goal, &far, 0.03), None);
        // 5 cm below: 1.5 cm beyond the margin, below the plan's 2 cm.
        let mid = [Vector3::new(0.0, -0.22, -0.07)];
        let (d_i, d_s) = near_surface((0.03, 0.02), &goal, &mid, 0.03).unwrap();
        assert!(
            (d_s - 0.045).abs() < 1e-12 && (d_i - 0.055).abs() < 1e-12,
            "{d_i} {d_s}"
        );
        assert_eq!(near_surface((0.03, 0.02), &goal, &[], 0.03), None);
    }

    #[test]
    fn a_rig_gives_one_scan_per_lidar_from_its_mount() {
        let mut config = RunConfig::default();
        let xyz = [-0.048, 0.0, 0.021];
        config.rig.push(LidarParams {
            link: LinkRef::Index(3),
            xyz,
            frame: RayFrame::Link,
            period: 0.0,
            ..LidarParams::default()
        });
        let (chain, world, q0, mut s, mut p) = setup(&config);
        let grid = config.lidar.directions();
        let mut last_forearm: Option<Vec<Vector3<f64>>> = None;
        for (k, dq) in [0.0, 0.3, -0.4].into_iter().enumerate() {
            let mut q = q0;
            q[2] += dq;
            let fk = chain.fk(&q);
            let t = k as f64 * config.mpc.ts;
            assert!(sense(&mut s, &mut p, &world, &fk, t));
            assert!(p.fresh);
            let scans: Vec<&Scan> = s.scans().collect();
            assert_eq!(scans.len(), 2);
            assert_eq!(s.arrived().count(), 2, "both arrived at once (no latency)");
            assert!(
                std::ptr::eq(scans[0], &s.front),
                "index 0 is the planner's scan"
            );
            assert!(scans.iter().all(|x| x.time == t && x.len() == grid.len()));
            assert_eq!(scans[0].origin, fk.ee_position());
            assert_eq!(
                scans[0].directions, grid,
                "the wrist LiDAR's rays stay world-fixed"
            );
            let b3 = fk.bodies[3];
            assert!(
                (scans[1].origin - (b3 * Point3::from(Vector3::from(xyz))).coords).norm() < 1e-15
            );
            for (d, g) in scans[1].directions.iter().zip(&grid) {
                assert!((d - b3.rotation * g).norm() < 1e-12);
            }
            // The ray at azimuth 0, elevation 0 of the grid, square to joint 3's axis.
            let level = grid.len() / 2 - config.lidar.n_azimuth() / 2;
            assert!(grid[level].z.abs() < 1e-12);
            if let Some(prev) = &last_forearm {
                let turned = (scans[1].directions[level] - prev[level]).norm();
                assert!(turned > 0.25, "turned with link 3: {turned}");
            }
            last_forearm = Some(scans[1].directions.clone());
        }
    }

    /// With `lidar.latency` 0.05 s the primary scan the robot gets at t was taken at t − 0.05
    /// s, from where the end effector was then; before the first one arrives there is none. A
    /// rig LiDAR scanning every 0.1 s with 0.02 s latency delivers 0.02 s after each of its
    /// scans, and only then.
    #[test]
    fn scans_reach_the_robot_latency_after_they_were_taken() {
        let mut config = RunConfig::default();
        config.lidar.latency = 0.05;
        config.rig.push(LidarParams {
            link: LinkRef::Name("link2".into()),
            period: 0.1,
            latency: 0.02,
            ..LidarParams::default()
        });
        let (chain, world, q0, mut s, mut p) = setup(&config);
        let ts = config.mpc.ts;
        let mut origins = Vec::new();
        for k in 0..40 {
            let mut q = q0;
            q[0] += 0.01 * k as f64;
            let fk = chain.fk(&q);
            origins.push(fk.ee_position());
            let t = k as f64 * ts;
            let arrived = sense(&mut s, &mut p, &world, &fk, t);
            assert_eq!(arrived, p.fresh);
            if k < 5 {
                assert!(
                    !arrived && s.front.is_empty(),
                    "k = {k}: nothing has arrived yet"
                );
            } else {
                assert!(arrived, "k = {k}");
                let taken = k - 5;
                assert!((s.front.time - taken as f64 * ts).abs() < 1e-12, "k = {k}");
                assert_eq!(
                    s.front.origin, origins[taken],
                    "k = {k}: where it was taken"
                );
            }
            let rig_arrived = s.arrived.get(1).copied().unwrap_or(false);
            assert_eq!(rig_arrived, k >= 2 && (k - 2) % 10 == 0, "k = {k}");
            if rig_arrived {
                assert!((s.rig[0].time - (k - 2) as f64 * ts).abs() < 1e-12);
            }
            assert_eq!(s.arrived().count(), arrived as usize + rig_arrived as usize);
        }
    }
}
