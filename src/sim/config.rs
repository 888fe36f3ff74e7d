//! The settings of a run ([`RunConfig`]): the plant, the solver and every layer's parameters,
//! the named presets (`--preset`) and `--set KEY=VALUE` on dotted keys.

use serde::{Deserialize, Serialize};

use crate::control::SolverKind;
use crate::params::{
    LidarParams, LinkModel, MapParams, MotionLimits, MpcParams, PerceptionParams, PlannerParams,
    RayFrame,
};
use crate::world::{PhysicsParams, TruthParams};
use crate::{Error, Result};

/// Which plant closes the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// The Rapier multibody with servo motors (the twin).
    #[default]
    Physics,
    /// The thesis' ideal double integrator.
    Ideal,
}

impl PlantKind {
    /// The name as `--plant` and `summary.json` write it.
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
    /// Keep one [`StepRow`](crate::sim::StepRow) per control step (for trajectory.csv and reports); not a run
    /// setting (`twin validate` and the frame recorder turn it off to save memory).
    #[serde(skip, default = "keep_rows_default")]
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
    /// Further LiDARs on the arm (none by default), each a table of the keys of `lidar` (a key
    /// left out takes its Table 3.1 value: `period` 0.5 s, `link` the end effector); the loop
    /// scans each on its own schedule and the robot's side gets one scan per LiDAR, the
    /// primary `lidar` first. Set from the command line as a list
    /// (`--set 'rig=[{ link = 3, xyz = [-0.048, 0.0, 0.021] }]'`) or key by key (`--set
    /// rig.0.link=3`: index 0, 1, … of the list; the next free index adds an entry).
    pub rig: Vec<LidarParams>,
    /// The local planner and the reconfiguration.
    pub planner: PlannerParams,
    /// Clustering, the return memory and the moving-obstacle detection.
    pub perception: PerceptionParams,
    /// The world model: the three-state voxel map.
    pub map: MapParams,
    /// The IK-MPC.
    pub mpc: MpcParams,
    /// The Rapier plant.
    pub physics: PhysicsParams,
    /// The evaluator.
    pub truth: TruthParams,
}

fn keep_rows_default() -> bool {
    true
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
            // Scan every control step (the thesis: every 0.5 s). Rays pass through the arm, as
            // in the thesis: with them stopped at it (`lidar.self_occlusion`) and the world
            // model on, the wrist LiDAR cannot see round the forearm and cluttered 0..20 fell
            // from 18 to 5 successes (docs/experiments.md).
            lidar: LidarParams {
                period: 0.0,
                ..thesis.lidar
            },
            planner: PlannerParams {
                // Retrace the trail towards home: in joint space while that way is free, else
                // the trail of poses.
                retrace: true,
                retrace_joints: true,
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
                // Moving-obstacle detection against the scan 0.6 s before: a return counts as
                // moved in once it lies `motion_slack` (2.5 cm) inside space seen free, so the
                // slowest mover seen as one is 2.5 cm / 0.6 s = 4.2 cm/s (at 0.3 s, 8.3 cm/s:
                // `heldout/crossing`'s 5 cm/s sphere passed for static, and cornered the wrist
                // against a box in 13 of 400 fresh seeds, against 4 at 0.6 s).
                motion_lag: 0.6,
                ..thesis.perception
            },
            // The world model (`map.enabled`) is opt-in: with 64 seed postures it has no run
            // with contact on the held-out list where the return memory has two, and 957 of
            // 1001 succeed against 962 (RECARVE_AFTER's commit); under range noise and
            // dropout 2 runs with contact against 2 (869 succeed against 793); two mission
            // tests end stuck with it, a walled-in target is reached instead of given up on,
            // and `cluttered` runs at two thirds of the real-time factor
            // (docs/experiments.md). The return memory above stays the default.
            mpc: MpcParams {
                // Link bodies, not joint origins.
                link_model: LinkModel::Segments,
                // Dampers and limit rows that braking violates relaxed by the least share of
                // that violation the QP needs (the elastic QP) before falling back.
                relax_dampers: true,
                relax_limits: true,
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
            lidar: LidarParams {
                self_occlusion: false,
                ..LidarParams::default()
            },
            rig: Vec::new(),
            planner: PlannerParams {
                inflate_returns: false,
                stall_time: f64::INFINITY,
                ..PlannerParams::default()
            },
            perception: PerceptionParams::default(),
            map: MapParams::default(),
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
                Err(Error::invalid(
                    key,
                    format!("{v} must be a positive number"),
                ))
            }
        };
        positive("goal_tolerance", self.goal_tolerance)?;
        positive("stuck_time", self.stuck_time)?;
        positive("stuck_progress", self.stuck_progress)?;
        if let Some(t) = self.time_limit {
            positive("time_limit", t)?;
        }
        for (key, f) in [
            (
                "controller_velocity_fraction",
                self.controller_velocity_fraction,
            ),
            (
                "controller_acceleration_fraction",
                self.controller_acceleration_fraction,
            ),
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
        for (i, l) in self.rig.iter().enumerate() {
            l.validate_as(&format!("rig.{i}"))?;
        }
        if !self.lidar.world_aligned()
            && (self.perception.memory_time > 0.0 || self.perception.motion_lag > 0.0)
        {
            let key = if self.lidar.frame == RayFrame::Link {
                "lidar.frame"
            } else {
                "lidar.rpy"
            };
            return Err(Error::invalid(
                key,
                "the primary LiDAR must keep the world-aligned ray grid (frame = world, rpy = 0) \
                 while perception.memory_time or perception.motion_lag is on: they look rays up \
                 by world direction (mount a turning LiDAR in rig)",
            ));
        }
        self.planner.validate()?;
        self.perception.validate()?;
        self.map.validate()?;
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
        let k = k.trim();
        if k.is_empty() {
            return Err(Error::invalid(
                "--set",
                format!("'{kv}' has no KEY before '='"),
            ));
        }
        self.set(k, v.trim())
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
            let last = i + 1 == keys.len();
            let here = || keys[..i].join(".");
            node = match node {
                toml::Value::Table(table) => {
                    if last {
                        table.insert((*key).to_string(), new.clone());
                        break;
                    }
                    table
                        .get_mut(*key)
                        .ok_or_else(|| bad(format!("no setting '{}'", keys[..=i].join("."))))?
                }
                // A list (`rig`, `mpc.w`): entries by index; the next free index appends one
                // (an empty table, whose keys take their defaults, when more keys follow).
                toml::Value::Array(list) => {
                    let n = list.len();
                    let k: usize = key.parse().map_err(|_| {
                        bad(format!("'{}' is a list: index it with 0..={n}", here()))
                    })?;
                    if k > n {
                        return Err(bad(format!(
                            "'{}' has {n} entries: index {k} would leave a gap",
                            here()
                        )));
                    }
                    if k == n {
                        list.push(if last {
                            new.clone()
                        } else {
                            toml::Value::Table(toml::Table::new())
                        });
                    } else if last {
                        list[k] = new.clone();
                    }
                    if last {
                        break;
                    }
                    &mut list[k]
                }
                _ => {
                    return Err(bad(format!("'{}' is not a group of settings", here())));
                }
            };
        }
        let c: RunConfig = root
            .try_into()
            .map_err(|e: toml::de::Error| bad(e.message().trim().to_string()))?;
        *self = c;
        Ok(())
    }
}
