//! Parameters of the thesis (Tables 1.1, 3.1, 4.1, 4.3, §4.2.2) with their defaults. Code takes
//! its numbers from here, never from literals. Fields are added as the layers that use them land.

use serde::{Deserialize, Serialize};

use crate::robot::N_JOINTS;

/// Motion limits of Table 1.1. Position and velocity limits are in the URDF too; the
/// acceleration limits come only from here (URDF 1.0 has none).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionLimits {
    /// |q̇| ≤ qd_max [rad/s].
    pub qd_max: [f64; N_JOINTS],
    /// |q̈| ≤ qdd_max [rad/s²].
    pub qdd_max: [f64; N_JOINTS],
}

impl Default for MotionLimits {
    // Table 1.1 prints 3.1416 rad/s, not π.
    #[allow(clippy::approx_constant)]
    fn default() -> Self {
        MotionLimits {
            qd_max: [3.1416; N_JOINTS],
            qdd_max: [15.0; N_JOINTS],
        }
    }
}

impl MotionLimits {
    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> crate::Result<()> {
        for (what, v) in [("qd_max", &self.qd_max), ("qdd_max", &self.qdd_max)] {
            for x in v {
                if !(x.is_finite() && *x > 0.0) {
                    return Err(crate::Error::invalid(
                        format!("limits.{what}"),
                        format!("{x} must be a positive number"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The link a LiDAR rides on ([`LidarParams::link`]): a body index or a URDF link name.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum LinkRef {
    /// Body index 0..=6 (0 the base, k the body joint k moves): the LiDAR sits in the frame of
    /// that body's URDF link (`base_link`, `link1`, …, `link6` for the MyCobot280).
    Index(usize),
    /// A URDF link name: a body's link (its frame), or the end-effector link (`ee_link`: the
    /// flange face, DH frame 6, on body 6).
    Name(String),
}

impl Default for LinkRef {
    /// The end effector (`ee_link`), where the thesis' LiDAR sits.
    fn default() -> Self {
        LinkRef::Name("ee_link".into())
    }
}

impl std::fmt::Display for LinkRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkRef::Index(i) => write!(f, "{i}"),
            LinkRef::Name(n) => write!(f, "{n}"),
        }
    }
}

/// The frame a LiDAR's ray directions are fixed in ([`LidarParams::frame`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RayFrame {
    /// Directions fixed in the world frame (azimuth about world z, elevation from the world xy
    /// plane), rotated by `rpy` when it is not zero: the thesis' wrist LiDAR, whose rays keep
    /// their world directions however the wrist turns.
    #[default]
    World,
    /// Directions fixed in the link's frame (rotated by `rpy` there): the rays turn with the link.
    Link,
}

/// The LiDAR of Table 3.1 (Algorithm 3.1): rays from the end-effector position, in world-frame
/// azimuth/elevation, distances quantised to `d_res`; and where it is mounted, and the
/// imperfections of a real sensor (all off by default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarParams {
    /// Angular horizontal resolution θ_r [deg].
    pub azimuth_step_deg: f64,
    /// Angular vertical resolution φ_r [deg].
    pub elevation_step_deg: f64,
    /// Horizontal field of view θ_h [deg] (360: a full turn, 0 and 360 are the same ray).
    pub azimuth_fov_deg: f64,
    /// Vertical half field of view φ_v [deg]: elevations from −φ_v to +φ_v.
    pub elevation_half_fov_deg: f64,
    /// Maximum range r_Li [m].
    pub range: f64,
    /// Distance resolution d_res [m].
    pub d_res: f64,
    /// Scan period τ_Li [s]: the loop scans when this much time has passed since the last
    /// scan; 0 = every control step (the twin's default). The thesis: 0.5 s.
    pub period: f64,
    /// The link the LiDAR rides on: a body index 0–6 or a URDF link name (`ee_link`, the end
    /// effector, by default). The sensor sits in that link's frame, offset by `xyz`; the
    /// planner reads the primary scan as taken from the end effector, so moving the primary
    /// LiDAR elsewhere changes what its polytope means.
    pub link: LinkRef,
    /// Position of the sensor in the link's frame [m].
    pub xyz: [f64; 3],
    /// Orientation of the ray grid, URDF roll-pitch-yaw [rad]: in the world frame (`frame =
    /// world`) or in the link's frame (`frame = link`); azimuth 0 is the grid's x axis,
    /// elevation is measured from its xy plane.
    pub rpy: [f64; 3],
    /// Whether the ray directions are fixed in the `world` frame (the thesis' wrist LiDAR) or
    /// turn with the `link`.
    pub frame: RayFrame,
    /// Whether rays stop at the arm's own bodies (the true collision shapes at the measured
    /// configuration), except the body the LiDAR rides on, whose surface it sits on looking
    /// out. A ray that hits the arm is a return like any other (perception tells them apart).
    /// Off by default and in the thesis preset, whose Algorithm 3.1 marches against the
    /// obstacles only (on, the wrist LiDAR cannot see round the forearm: docs/experiments.md).
    pub self_occlusion: bool,
    /// σ of Gaussian range noise added to every return before quantisation [m] (0 = none);
    /// noisy readings are clamped to [d_res, range]. Perception denoises a noisy LiDAR's
    /// returns (`perception::denoise`).
    pub noise: f64,
    /// Probability that a ray's reading is lost (0 = none, below 1): the ray is then flagged
    /// invalid (`Scan::valid`), neither a return nor a free ray. Every ray, return or not, is
    /// lost with this probability, so that a lost ray does not betray that something was there.
    pub dropout: f64,
    /// Delay from taking a scan to the robot's side receiving it [s] (0 = none): a scan taken
    /// at t is delivered at the first control step at or after t + latency, with the time and
    /// origin it was taken at.
    pub latency: f64,
}

impl Default for LidarParams {
    fn default() -> Self {
        LidarParams {
            azimuth_step_deg: 5.0,
            elevation_step_deg: 5.0,
            azimuth_fov_deg: 360.0,
            elevation_half_fov_deg: 75.0,
            range: 0.5,
            d_res: 0.01,
            period: 0.5,
            link: LinkRef::default(),
            xyz: [0.0; 3],
            rpy: [0.0; 3],
            frame: RayFrame::World,
            self_occlusion: false,
            noise: 0.0,
            dropout: 0.0,
            latency: 0.0,
        }
    }
}

impl LidarParams {
    /// Number of azimuth columns (72 for Table 3.1).
    pub fn n_azimuth(&self) -> usize {
        let n = (self.azimuth_fov_deg / self.azimuth_step_deg).round() as usize;
        if self.azimuth_fov_deg >= 360.0 - 1e-9 {
            n
        } else {
            n + 1
        }
    }

    /// Number of elevation rows (31 for Table 3.1).
    pub fn n_elevation(&self) -> usize {
        (2.0 * self.elevation_half_fov_deg / self.elevation_step_deg).round() as usize + 1
    }

    /// Unit ray directions in the grid's own frame (the world frame unless `rpy` or `frame`
    /// turn it), row-major: elevation outer (−φ_v first), azimuth inner (0 first), as
    /// Algorithm 3.1 loops. 2232 rays for Table 3.1.
    pub fn directions(&self) -> Vec<nalgebra::Vector3<f64>> {
        let mut out = Vec::with_capacity(self.n_azimuth() * self.n_elevation());
        for e in 0..self.n_elevation() {
            let el =
                (-self.elevation_half_fov_deg + e as f64 * self.elevation_step_deg).to_radians();
            for a in 0..self.n_azimuth() {
                let az = (a as f64 * self.azimuth_step_deg).to_radians();
                out.push(nalgebra::Vector3::new(
                    el.cos() * az.cos(),
                    el.cos() * az.sin(),
                    el.sin(),
                ));
            }
        }
        out
    }

    /// Whether the ray directions are the world-frame grid of [`LidarParams::directions`] at
    /// every scan (`frame = world` and `rpy` zero), as the return memory and the motion
    /// detector assume when they look rays up by direction.
    pub fn world_aligned(&self) -> bool {
        self.frame == RayFrame::World && self.rpy == [0.0; 3]
    }

    /// Checks every field; names the first bad one as `lidar.KEY`.
    pub fn validate(&self) -> crate::Result<()> {
        self.validate_as("lidar")
    }

    /// [`LidarParams::validate`] naming the keys `PREFIX.KEY` (`rig.0.noise`).
    pub fn validate_as(&self, prefix: &str) -> crate::Result<()> {
        let key = |name: &str| format!("{prefix}.{name}");
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(crate::Error::invalid(
                    key(name),
                    format!("{v} must be a positive number"),
                ))
            }
        };
        pos("azimuth_step_deg", self.azimuth_step_deg)?;
        pos("elevation_step_deg", self.elevation_step_deg)?;
        pos("azimuth_fov_deg", self.azimuth_fov_deg)?;
        pos("range", self.range)?;
        pos("d_res", self.d_res)?;
        if !(self.period.is_finite() && self.period >= 0.0) {
            return Err(crate::Error::invalid(
                key("period"),
                format!(
                    "{} must be a number of seconds ≥ 0 (0 = every control step)",
                    self.period
                ),
            ));
        }
        if !(self.elevation_half_fov_deg.is_finite()
            && (0.0..=90.0).contains(&self.elevation_half_fov_deg))
        {
            return Err(crate::Error::invalid(
                key("elevation_half_fov_deg"),
                format!("{} must be in [0, 90]", self.elevation_half_fov_deg),
            ));
        }
        if self.azimuth_fov_deg > 360.0 {
            return Err(crate::Error::invalid(
                key("azimuth_fov_deg"),
                format!("{} must be ≤ 360", self.azimuth_fov_deg),
            ));
        }
        match &self.link {
            LinkRef::Index(i) if *i > crate::robot::N_JOINTS => {
                return Err(crate::Error::invalid(
                    key("link"),
                    format!(
                        "body {i} does not exist: give 0..={} or a URDF link name",
                        crate::robot::N_JOINTS
                    ),
                ));
            }
            LinkRef::Name(n) if n.is_empty() => {
                return Err(crate::Error::invalid(key("link"), "the link name is empty"));
            }
            _ => {}
        }
        for (name, v) in [("xyz", &self.xyz), ("rpy", &self.rpy)] {
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(crate::Error::invalid(
                    key(name),
                    format!("{x} is not a finite number"),
                ));
            }
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return Err(crate::Error::invalid(
                key("noise"),
                format!("{} must be a number of metres ≥ 0 (0 = none)", self.noise),
            ));
        }
        if !(self.dropout.is_finite() && (0.0..1.0).contains(&self.dropout)) {
            return Err(crate::Error::invalid(
                key("dropout"),
                format!("{} must be a probability in [0, 1)", self.dropout),
            ));
        }
        if !(self.latency.is_finite() && self.latency >= 0.0) {
            return Err(crate::Error::invalid(
                key("latency"),
                format!(
                    "{} must be a number of seconds ≥ 0 (0 = none)",
                    self.latency
                ),
            ));
        }
        Ok(())
    }
}

/// Which point the end effector's z axis is turned towards at the end of a segment
/// (Algorithm 3.4). The thesis passes p_target in Alg. 3.5 line 23, but its figures show the
/// orientation following the temporary target (docs/design.md, "How we read the thesis").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OrientToward {
    /// The temporary target (the figures' reading, the default).
    TemporaryTarget,
    /// The target (the text of Alg. 3.5 line 23).
    Target,
}

/// The local planner (Algorithms 3.2–3.5; Table 4.3 wins over per-algorithm values).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerParams {
    /// Candidate threshold ε̄ on reading distance [m] (temp_target).
    pub eps_bar: f64,
    /// max_cos of the target shifting (Table 4.3: 0.7).
    pub max_cos: f64,
    /// Visibility cosine TOL_sc (Table 4.3: 0.99).
    pub tol_sc: f64,
    /// Time law: a segment of length D_tot takes t̄_f (τ = ‖Δp‖² / D_tot · t̄_f, squared as
    /// printed; docs/design.md, "How we read the thesis") [m].
    pub d_tot: f64,
    /// t̄_f of the time law [s].
    pub t_f_bar: f64,
    /// Segment duration when the target is inside the polytope [s].
    pub t_inside: f64,
    /// Shortest segment the planner emits [s] (the squared time law gives 8 ms for 2 cm).
    pub t_min: f64,
    /// Fraction of the joint velocity and acceleration limits a segment may ask for; segments
    /// are lengthened until they fit (the MPC needs headroom to correct errors).
    pub limit_fraction: f64,
    /// Joint-space reconfiguration (`planner::reconfigure`): after this long without progress
    /// towards the goal, look for a straight joint motion (else an RRT-Connect route) to a
    /// posture with the end effector at the goal that keeps every link clear of the perceived
    /// returns [s]; 0 = at every plan, infinite = never (the thesis).
    pub reconfigure_after: f64,
    /// Seed postures of the reconfiguration's position-only IK.
    pub reconfigure_seeds: usize,
    /// Least time between two reconfiguration searches [s].
    pub reconfigure_retry: f64,
    /// Clearance of every link segment from the perceived returns along a reconfiguration, on
    /// top of the loop's body margin [m].
    pub reconfigure_clearance: f64,
    /// Iterations of the joint-space RRT-Connect when no straight motion is free (0 = straight
    /// motions only).
    pub reconfigure_rrt: usize,
    /// How many times a failed RRT-Connect is retried at once with twice the iterations
    /// (at most 8).
    pub reconfigure_rrt_doublings: u32,
    /// Peak speed of any joint origin along a reconfiguration [m/s].
    pub reconfigure_speed: f64,
    /// Vertex growth step d_step [m] (Algorithm 3.2).
    pub d_step: f64,
    /// Number of polytope vertices n_v (directions spread evenly over the sphere), chosen by
    /// measurement (`cargo run --release --example polytope_vertices`, 60 scenes of 16 spheres,
    /// and the between-rays test of `tests/planner.rs`, 400 scenes of spheres and boxes with plates
    /// down to 6 mm): mean volume 10.6 / 11.1 / 13.0 l and time 1.3 / 1.6 / 2.2 ms for 32 / 42 / 62
    /// vertices; polytopes reached into an obstacle that returned ≥ 3 rays in 0 / 0 / 1 of 400
    /// scenes. 42 is the default: the largest count that stayed clear, within the 2 ms budget.
    pub n_vertices: usize,
    /// Influence distance d̄_i [m].
    pub d_influence: f64,
    /// Security distance d̄_s [m].
    pub d_security: f64,
    /// Both distances are reduced by this much once the target is inside the polytope [m].
    pub relax_inside: f64,
    /// Stall detection (beyond the thesis, which keys flag₁ to proximity alone): when the end
    /// effector has come no closer than `stall_progress` to the goal for `stall_time`, the next
    /// plans count as stuck too (flag₁ grows, max_cos decays, the target is shifted further).
    /// A link body blocked by an obstacle the end effector keeps its distance from (the
    /// dampers hold it) is the case this catches [s]; infinite: off (the thesis).
    pub stall_time: f64,
    /// Progress towards the goal that resets the stall clock [m].
    pub stall_progress: f64,
    /// Retrace the trail towards a goal the arm has visited before (home), see
    /// `Planner::retrace`; off = the thesis' target shifting on the way home as well.
    pub retrace: bool,
    /// A goal within this distance of a trail point counts as visited [m].
    pub retrace_within: f64,
    /// The way home in joint space (`planner::retrace`): towards the position the run began at,
    /// first (from the moment the target is reached, and again when returns seen on the way
    /// block it) and when the reconfiguration's search finds no route, drive the configurations
    /// the arm drove through, backwards with their loops cut out, shortcut where the route
    /// checks allow, while the perceived returns leave that path free; off = the local planning
    /// and the search only.
    pub retrace_joints: bool,
    /// Peak speed of any joint origin along the way home in joint space [m/s].
    pub retrace_speed: f64,
    /// Where the end effector points at the end of a segment.
    pub orient_toward: OrientToward,
    /// Inflate every return by the LiDAR's ray spacing at its distance plus d_res when testing
    /// the polytope, so that it cannot reach between two rays into an obstacle that was only
    /// partly seen (see the planner docs for the measured effect).
    pub inflate_returns: bool,
}

impl Default for PlannerParams {
    fn default() -> Self {
        PlannerParams {
            eps_bar: 0.4,
            max_cos: 0.7,
            tol_sc: 0.99,
            d_tot: 0.05,
            t_f_bar: 1.0,
            t_inside: 2.0,
            t_min: 0.2,
            limit_fraction: 0.8,
            reconfigure_after: f64::INFINITY,
            reconfigure_seeds: 32,
            reconfigure_retry: 1.0,
            reconfigure_speed: 0.15,
            reconfigure_clearance: 0.03,
            reconfigure_rrt: 0,
            reconfigure_rrt_doublings: 0,
            d_step: 0.005,
            n_vertices: 42,
            d_influence: 0.05,
            d_security: 0.04,
            relax_inside: 0.01,
            stall_time: 1.5,
            stall_progress: 0.005,
            retrace: false,
            retrace_within: 0.02,
            retrace_joints: false,
            retrace_speed: 0.3,
            orient_toward: OrientToward::TemporaryTarget,
            inflate_returns: true,
        }
    }
}

impl PlannerParams {
    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> crate::Result<()> {
        let pos = |what: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(crate::Error::invalid(
                    format!("planner.{what}"),
                    format!("{v} must be a positive number"),
                ))
            }
        };
        pos("d_step", self.d_step)?;
        pos("d_tot", self.d_tot)?;
        pos("t_f_bar", self.t_f_bar)?;
        pos("t_inside", self.t_inside)?;
        pos("t_min", self.t_min)?;
        if self.stall_time.is_nan() || self.stall_time <= 0.0 {
            return Err(crate::Error::invalid(
                "planner.stall_time",
                format!(
                    "{} must be a positive number of seconds (inf: off)",
                    self.stall_time
                ),
            ));
        }
        pos("stall_progress", self.stall_progress)?;
        pos("limit_fraction", self.limit_fraction)?;
        for (what, v) in [
            ("reconfigure_after", self.reconfigure_after),
            ("reconfigure_retry", self.reconfigure_retry),
            ("reconfigure_clearance", self.reconfigure_clearance),
        ] {
            if v.is_nan() || v < 0.0 {
                return Err(crate::Error::invalid(
                    format!("planner.{what}"),
                    format!("{v} must be zero or more (inf allowed)"),
                ));
            }
        }
        pos("reconfigure_speed", self.reconfigure_speed)?;
        pos("retrace_speed", self.retrace_speed)?;
        for (what, v) in [("max_cos", self.max_cos), ("tol_sc", self.tol_sc)] {
            if !(-1.0..=1.0).contains(&v) {
                return Err(crate::Error::invalid(
                    format!("planner.{what}"),
                    format!("{v} must be in [-1, 1]"),
                ));
            }
        }
        for (what, v) in [
            ("eps_bar", self.eps_bar),
            ("retrace_within", self.retrace_within),
            ("d_security", self.d_security),
            ("relax_inside", self.relax_inside),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(crate::Error::invalid(
                    format!("planner.{what}"),
                    format!("{v} must be a finite number ≥ 0"),
                ));
            }
        }
        if !(self.d_influence.is_finite() && self.d_influence > self.d_security) {
            return Err(crate::Error::invalid(
                "planner.d_influence",
                format!(
                    "{} must be a finite number above planner.d_security = {}",
                    self.d_influence, self.d_security
                ),
            ));
        }
        if self.relax_inside > self.d_security {
            return Err(crate::Error::invalid(
                "planner.relax_inside",
                format!(
                    "{} must not exceed planner.d_security = {}",
                    self.relax_inside, self.d_security
                ),
            ));
        }
        if self.n_vertices < 4 {
            return Err(crate::Error::invalid(
                "planner.n_vertices",
                format!("{} must be at least 4", self.n_vertices),
            ));
        }
        Ok(())
    }
}

/// Obstacle clustering (Algorithm 3.6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionParams {
    /// Number of k-means clusters N_obs.
    pub n_obs: usize,
    /// Maximum Lloyd iterations.
    pub kmeans_max_iter: usize,
    /// Start each k-means from the previous scan's centroids instead of a fresh k-means++
    /// seeding (same fixed point, a few passes instead of many; off = seeded every scan).
    pub kmeans_warm_start: bool,
    /// Lloyd iterations per scan when warm-started (0 = until converged, at most
    /// `kmeans_max_iter`). Scans come every control step and barely differ, so one iteration
    /// per scan is k-means run online: the centroids converge across scans, and the partition
    /// only decides which returns are each link's obstacle points (the nearest return overall
    /// is always one of them).
    pub kmeans_warm_iter: usize,
    /// Keep returns of past scans this long for the closest-point search (0 = the thesis:
    /// the current scan only); see `perception::memory` [s].
    pub memory_time: f64,
    /// Voxel edge of the return memory [m].
    pub memory_voxel: f64,
    /// The memory takes in a scan (and carves what it shows free) at most this often [s].
    pub memory_period: f64,
    /// Moving-obstacle detection (`perception::motion`): compare each scan with the one this
    /// long before [s] (0 = off, the thesis' static world).
    pub motion_lag: f64,
    /// A return counts as moved in when every reference ray around it read this much beyond
    /// it [m] (more than d_res, which the readings are quantised to).
    pub motion_slack: f64,
    /// Fewer moved-in returns than this in a scan count as none.
    pub motion_min_returns: usize,
}

impl Default for PerceptionParams {
    fn default() -> Self {
        PerceptionParams {
            n_obs: 4,
            kmeans_max_iter: 50,
            kmeans_warm_start: false,
            kmeans_warm_iter: 0,
            memory_time: 0.0,
            memory_voxel: 0.015,
            memory_period: 0.1,
            motion_lag: 0.0,
            motion_slack: 0.025,
            motion_min_returns: 3,
        }
    }
}

impl PerceptionParams {
    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> crate::Result<()> {
        if self.n_obs == 0 || self.n_obs > crate::perception::closest::MAX_CLUSTERS {
            return Err(crate::Error::invalid(
                "perception.n_obs",
                format!(
                    "{} must be in 1..={}",
                    self.n_obs,
                    crate::perception::closest::MAX_CLUSTERS
                ),
            ));
        }
        let bad = |what: &str, v: f64| {
            crate::Error::invalid(
                format!("perception.{what}"),
                format!("{v} must be a number ≥ 0 (> 0 for the voxel)"),
            )
        };
        if !(self.memory_time.is_finite() && self.memory_time >= 0.0) {
            return Err(bad("memory_time", self.memory_time));
        }
        if !(self.memory_voxel.is_finite() && self.memory_voxel > 0.0) {
            return Err(bad("memory_voxel", self.memory_voxel));
        }
        if !(self.memory_period.is_finite() && self.memory_period >= 0.0) {
            return Err(bad("memory_period", self.memory_period));
        }
        if !(self.motion_lag.is_finite() && self.motion_lag >= 0.0) {
            return Err(bad("motion_lag", self.motion_lag));
        }
        if !(self.motion_slack.is_finite() && self.motion_slack >= 0.0) {
            return Err(bad("motion_slack", self.motion_slack));
        }
        Ok(())
    }
}

/// The world model (`perception::occupancy`): a three-state voxel map built from every ray;
/// the bodies keep from its occupied cells and from the boundary of its unknown space.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapParams {
    /// Use the world model instead of the return memory (off: unknown space counts as free;
    /// opt-in until it measures as well on held-out scenes, docs/experiments.md).
    pub enabled: bool,
    /// Cell side [m].
    pub voxel: f64,
    /// Log-odds added by a return (OctoMap: logit(0.7) = 0.85).
    pub hit: f32,
    /// Log-odds taken by a ray passing through (OctoMap: −logit(0.4) = 0.41).
    pub miss: f32,
    /// Lowest log-odds (OctoMap: logit(0.12) = −2.0).
    pub clamp_min: f32,
    /// Highest log-odds (OctoMap: logit(0.97) = 3.5).
    pub clamp_max: f32,
    /// The grid covers the workspace's bounding box grown by this, for the bodies [m].
    pub reach_margin: f64,
    /// Where things move, a free observation is trusted this long: d_s / v for an obstacle at
    /// the assumed top speed v (0.04 m / 0.1 m/s) [s].
    pub free_trust: f64,
    /// Free observations expire within this of a return seen moving in [m].
    pub motion_radius: f64,
    /// The dampers see the map's barrier within this of the links' bounding box [m].
    pub reach: f64,
    /// Influence distance of the boundary of unknown space, beyond `body_margin`: the dampers
    /// start to act this far from it [m].
    pub unknown_d_i: f64,
    /// Security distance of the boundary of unknown space, beyond `body_margin`: a body keeps
    /// this far from the centres of the unknown cells next to free space (the boundary itself
    /// lies within half a cell diagonal of them) [m].
    pub unknown_d_s: f64,
    /// The self-filter of a LiDAR whose rays stop at the arm drops returns within d_res + the
    /// noise margin + this of the arm's collision shapes (calibration and latency; MoveIt pads
    /// by a few mm to cm), with or without the world model; other LiDARs get no filter [m].
    pub self_padding: f64,
}

impl Default for MapParams {
    fn default() -> Self {
        MapParams {
            enabled: false,
            voxel: 0.015,
            hit: 0.85,
            miss: 0.41,
            clamp_min: -2.0,
            clamp_max: 3.5,
            reach_margin: 0.08,
            free_trust: 0.4,
            motion_radius: 0.15,
            reach: 0.1,
            unknown_d_i: 0.03,
            unknown_d_s: 0.012,
            self_padding: 0.005,
        }
    }
}

impl MapParams {
    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |what: &str, v: f64, why: &str| {
            Err(crate::Error::invalid(
                format!("map.{what}"),
                format!("{v} {why}"),
            ))
        };
        if !(self.voxel.is_finite() && (0.002..=0.1).contains(&self.voxel)) {
            return bad("voxel", self.voxel, "must be in [0.002, 0.1] m");
        }
        for (what, v) in [
            ("hit", self.hit),
            ("miss", self.miss),
            ("clamp_max", self.clamp_max),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(what, v as f64, "must be a positive number");
            }
        }
        if !(self.clamp_min.is_finite() && self.clamp_min < 0.0) {
            return bad(
                "clamp_min",
                self.clamp_min as f64,
                "must be a negative number",
            );
        }
        for (what, v) in [
            ("reach_margin", self.reach_margin),
            ("free_trust", self.free_trust),
            ("reach", self.reach),
            ("motion_radius", self.motion_radius),
            ("self_padding", self.self_padding),
            ("unknown_d_s", self.unknown_d_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(what, v, "must be a number ≥ 0");
            }
        }
        if !(self.unknown_d_i.is_finite() && self.unknown_d_i > self.unknown_d_s) {
            return bad(
                "unknown_d_i",
                self.unknown_d_i,
                &format!(
                    "must be a finite number above map.unknown_d_s = {}",
                    self.unknown_d_s
                ),
            );
        }
        Ok(())
    }
}

/// Which points of each link the obstacle velocity dampers act on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum LinkModel {
    /// The thesis' link points: the origin of frame i (i = 1…6) with its Jacobian.
    #[default]
    JointOrigins,
    /// The link bodies: the point of link i's segment (frame i−1 origin → frame i origin, fixed
    /// to body i) closest to each obstacle point, with that point's Jacobian.
    Segments,
}

impl LinkModel {
    /// The name as `--link-model`, `--set` and `summary.json` write it.
    pub fn name(self) -> &'static str {
        match self {
            LinkModel::JointOrigins => "joint-origins",
            LinkModel::Segments => "segments",
        }
    }
}

/// The IK-MPC of §3.4 with the weights of §4.2.2 and the constraint parameters of Table 4.3.
/// Weights are the diagonals of W, S, R, R_Δq̈ and K (eq. 3.22–3.29).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcParams {
    /// Prediction horizon M (Table 4.3: 5).
    pub horizon: usize,
    /// Sample time T_s \[s\].
    pub ts: f64,
    /// W: weight of the task-space velocity residual (x, y, z, φ, θ, ψ): diag(5000,…,0.5)·1e12.
    pub w: [f64; N_JOINTS],
    /// S: joint-velocity weight, 3e9.
    pub s: [f64; N_JOINTS],
    /// R: joint-acceleration weight, 9e8.
    pub r: [f64; N_JOINTS],
    /// R_Δq̈: jerk weight, 1e-4.
    pub r_jerk: [f64; N_JOINTS],
    /// K: error gain (K_p = 10, K_o = 1; eq. 4.1 needs K < 2/T_s).
    pub k: [f64; N_JOINTS],
    /// ζ at the first predicted step (eq. 4.2), for the obstacle and the self-collision
    /// dampers alike (the thesis uses one schedule for both) \[m/s\].
    pub zeta_init: f64,
    /// ζ at the last predicted step.
    pub zeta_end: f64,
    /// Influence distance of the self-collision dampers \[m\].
    pub self_d_i: f64,
    /// Security distance of the self-collision dampers \[m\] (the thesis draws 0.04).
    pub self_d_s: f64,
    /// Link points or link segments for the obstacle dampers.
    pub link_model: LinkModel,
    /// Self-collision dampers between the closest points of every pair of non-adjacent link
    /// bodies (their URDF collision primitives) instead of the thesis' six pairs of joint-frame
    /// origins; `self_body_d_i` / `self_body_d_s` are then surface-to-surface distances.
    pub self_bodies: bool,
    /// Speed at which the returns the perception saw move in (`perception.motion_lag`) are
    /// assumed to approach [m/s].
    pub moving_obstacle_speed: f64,
    /// Influence distance of the body self-collision dampers [m].
    pub self_body_d_i: f64,
    /// Security distance of the body self-collision dampers [m].
    pub self_body_d_s: f64,
    /// Braking bound on the body self-collision dampers, on the last predicted step: a pair of
    /// bodies may then approach at no more than √(2·a·(d − d_s)), a = this share of the
    /// deceleration the joints can give along the pair's normal, so that it can still stop
    /// before d_s (0 = off: eq. 3.15's linear damper alone, which from d_i allows approach
    /// speeds the joints cannot brake).
    pub self_brake_share: f64,
    /// Pairs of bodies closer than this [m] carry the braking bound (beyond `self_body_d_i`,
    /// where the linear damper is off, the bound alone).
    pub self_brake_range: f64,
    /// Inside d_s, a damper asks at most this share of the escape speed the acceleration
    /// limits can give by each predicted step (`VelocityDamper::escape_limited`); 0 = eq. 3.15
    /// as printed, which can leave the QP infeasible at rest.
    pub escape_share: f64,
    /// Weight of the joint-space velocity residual when the reference is a joint motion
    /// ([`crate::control::IkMpc::set_joint_reference`]; the planner's reconfigurations).
    pub joint_w: f64,
    /// Error gain of the joint-space reference (< 2/T_s).
    pub joint_k: f64,
    /// Solve the QP in its elastic form where the braking sequence violates an obstacle or self
    /// damper: each such row raised by the least share of its violation that makes the QP
    /// feasible (an exact penalty), rounded up to sixteenths in a second solve, instead of
    /// falling back to braking.
    pub relax_dampers: bool,
    /// With it, also relax the position-limit and viability rows the braking sequence violates.
    /// A state the plant left just outside them (a servo overshoot of 2e-5 rad past q_max)
    /// makes them unsatisfiable: without this, every QP from there fails and the fallback's
    /// braking holds the arm where it is, for good (`cluttered` seed 68: 794 fallback steps).
    pub relax_limits: bool,
    /// Number of linear pieces of the viability (braking) bound; 0 disables it.
    pub viability_pieces: usize,
    /// Margin kept from the position limits by the viability bound \[rad\].
    pub viability_margin: f64,
    /// Iteration limit of the active-set solver (Table 4.1: 200).
    pub max_iterations: usize,
}

impl Default for MpcParams {
    fn default() -> Self {
        MpcParams {
            horizon: 5,
            ts: 0.01,
            w: [5000e12, 5000e12, 5000e12, 0.5e12, 0.5e12, 0.5e12],
            s: [3e9; N_JOINTS],
            r: [9e8; N_JOINTS],
            r_jerk: [1e-4; N_JOINTS],
            k: [10.0, 10.0, 10.0, 1.0, 1.0, 1.0],
            zeta_init: 0.5,
            zeta_end: 0.1,
            self_d_i: 0.05,
            self_d_s: 0.04,
            link_model: LinkModel::JointOrigins,
            self_bodies: false,
            moving_obstacle_speed: 0.1,
            self_body_d_i: 0.035,
            self_body_d_s: 0.015,
            self_brake_share: 0.0,
            self_brake_range: 0.035,
            escape_share: 0.5,
            joint_w: 1e14,
            joint_k: 10.0,
            relax_dampers: false,
            relax_limits: false,
            viability_pieces: 3,
            viability_margin: 1e-3,
            max_iterations: 200,
        }
    }
}

impl MpcParams {
    /// How far apart two bodies may be for the body self-collision dampers to want their
    /// closest points: the influence distance, or the braking bound's range when that is on.
    pub fn self_witness_range(&self) -> f64 {
        if self.self_brake_share > 0.0 {
            self.self_body_d_i.max(self.self_brake_range)
        } else {
            self.self_body_d_i
        }
    }

    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |what: &str, msg: String| Err(crate::Error::invalid(format!("mpc.{what}"), msg));
        if !(1..=50).contains(&self.horizon) {
            return bad("horizon", format!("{} must be in 1..=50", self.horizon));
        }
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return bad("ts", format!("{} must be a positive number", self.ts));
        }
        for (name, v, strict) in [
            ("w", &self.w, false),
            ("s", &self.s, false),
            ("r", &self.r, true),
            ("r_jerk", &self.r_jerk, false),
            ("k", &self.k, false),
        ] {
            for &x in v {
                if !x.is_finite() || x < 0.0 || (strict && x <= 0.0) {
                    return bad(
                        name,
                        format!(
                            "{x} must be a finite number {}",
                            if strict { "> 0" } else { "≥ 0" }
                        ),
                    );
                }
            }
        }
        for (name, v) in [
            ("zeta_init", self.zeta_init),
            ("zeta_end", self.zeta_end),
            ("self_d_s", self.self_d_s),
            ("escape_share", self.escape_share),
            ("joint_w", self.joint_w),
            ("joint_k", self.joint_k),
            ("moving_obstacle_speed", self.moving_obstacle_speed),
            ("self_brake_share", self.self_brake_share),
            ("self_brake_range", self.self_brake_range),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, format!("{v} must be a finite number ≥ 0"));
            }
        }
        if self.joint_k * self.ts >= 2.0 {
            return bad(
                "joint_k",
                format!("{} must be below 2/ts = {}", self.joint_k, 2.0 / self.ts),
            );
        }
        if !(self.self_d_i.is_finite() && self.self_d_i > self.self_d_s) {
            return bad(
                "self_d_i",
                format!("{} must exceed self_d_s", self.self_d_i),
            );
        }
        if !(self.viability_margin.is_finite() && self.viability_margin >= 0.0) {
            return bad(
                "viability_margin",
                format!("{} must be ≥ 0", self.viability_margin),
            );
        }
        if self.viability_pieces > 16 {
            return bad(
                "viability_pieces",
                format!("{} must be ≤ 16", self.viability_pieces),
            );
        }
        Ok(())
    }
}
