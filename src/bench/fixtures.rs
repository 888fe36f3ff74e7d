//! The scenes every benchmark measures on, shared by `twin bench` and the criterion suite
//! (`benches/*.rs`), so both time the same kernels on the same data.

use nalgebra::{Vector3, Vector6};
use rand::{Rng, SeedableRng};

use crate::control::ikbench::{arc_reference, thesis_weights};
use crate::control::{IdealPlant, IkMpc, MpcInput, ObstaclePoints, Plant as _, SolverKind};
use crate::params::{LidarParams, MotionLimits, PlannerParams};
use crate::perception::Scan;
use crate::planner::Planner;
use crate::robot::{Chain, Iso, JointVector, Workspace, N_JOINTS};
use crate::world::{Lidar, Obstacle, PhysicsParams, Plant, Scenario, SceneGeometry, World};
use crate::{Error, Result};

/// `fk`: the chain and a generic configuration.
pub struct FkScene {
    /// The MyCobot280 chain.
    pub chain: Chain,
    /// The configuration measured, (0.3, −0.4, 0.5, 0.2, −2.4, 0.1) [rad].
    pub q: JointVector,
}

/// The configuration of the FK bench.
pub fn fk_scene() -> FkScene {
    FkScene {
        chain: Chain::mycobot280(),
        q: JointVector::from_row_slice(&[0.3, -0.4, 0.5, 0.2, -2.4, 0.1]),
    }
}

/// `lidar scan`: 16 random obstacles of the `cluttered` generator (seed 1) and the ground, the
/// sensor at the `cluttered` target, with Table 3.1's LiDAR (2232 rays, 0.5 m).
pub struct LidarScene {
    /// The `cluttered` scene with 16 random obstacles (seed 1).
    pub world: World,
    /// Sensor position: the `cluttered` target [m].
    pub origin: Vector3<f64>,
    /// Table 3.1's LiDAR (72 × 31 rays, 0.5 m range, 1 cm resolution).
    pub params: LidarParams,
}

fn builtin(name: &str) -> Result<Scenario> {
    Scenario::builtin(name)
        .ok_or_else(|| Error::invalid("scenario", format!("the built-in '{name}' is missing")))
}

/// The LiDAR scene.
pub fn lidar_scene() -> Result<LidarScene> {
    lidar_scene_with(16, LidarParams::default())
}

/// The LiDAR scene with `count` random obstacles of the `cluttered` generator (seed 1; at most
/// 64) and the LiDAR `params`: [`lidar_scene`] is 16 obstacles with Table 3.1's LiDAR. With 14
/// the obstacles are those of `cluttered` seed 1 (the generator draws them one after another, so
/// a larger count keeps the smaller count's obstacles and adds more).
pub fn lidar_scene_with(count: usize, params: LidarParams) -> Result<LidarScene> {
    let mut s = builtin("cluttered")?;
    if let Some(r) = s.random.as_mut() {
        r.count = count;
    }
    let world = s.instantiate(Some(1))?;
    Ok(LidarScene {
        world,
        origin: s.target,
        params,
    })
}

/// `lidar scan self-occluded`: the same 16 obstacles with the arm at the `cluttered` q(0) and
/// the wrist LiDAR on it (Table 3.1's, at the end effector), which sees the arm's bodies.
pub struct ArmLidarScene {
    /// The `cluttered` scene with 16 random obstacles (seed 1).
    pub world: World,
    /// The MyCobot280.
    pub chain: Chain,
    /// World poses of the arm's bodies at the `cluttered` q(0).
    pub bodies: [Iso; N_JOINTS + 1],
    /// Table 3.1's LiDAR at the end effector, self-occluded.
    pub params: LidarParams,
}

/// The self-occluded LiDAR scene.
pub fn arm_lidar_scene() -> Result<ArmLidarScene> {
    let s = lidar_scene()?;
    let sc = builtin("cluttered")?;
    let chain = Chain::mycobot280();
    let bodies = chain.fk(&sc.q_init).bodies;
    Ok(ArmLidarScene {
        world: s.world,
        chain,
        bodies,
        params: LidarParams {
            self_occlusion: true,
            ..LidarParams::default()
        },
    })
}

/// Scans spheres (and the ground 0.05 m below the base) with the twin's own LiDAR.
pub fn scan_spheres(
    origin: &Vector3<f64>,
    spheres: &[(Vector3<f64>, f64)],
    lidar: &LidarParams,
) -> Result<Scan> {
    let obstacles: Vec<Obstacle> = spheres
        .iter()
        .enumerate()
        .map(|(i, (c, r))| Obstacle::sphere(format!("s{i}"), *c, *r))
        .collect();
    Ok(Lidar::new(lidar)?.scan(&SceneGeometry::new(&obstacles, -0.05), origin, 0.0))
}

/// `polytope` and `planner call`: 16 random spheres (seed 3) around the end effector at `q`,
/// none touching it or the target, scanned from p_EE.
pub struct SphereScene {
    /// The MyCobot280 chain.
    pub chain: Chain,
    /// The configuration: the thesis' q(0) (π/8, 0, π/8, 0, −2.4435, 0) [rad].
    pub q: JointVector,
    /// p_EE at `q`.
    pub p: Vector3<f64>,
    /// The target p_target of §4.2.2 [m].
    pub target: Vector3<f64>,
    /// The 16 spheres as (centre [m], radius [m]).
    pub spheres: Vec<(Vector3<f64>, f64)>,
    /// The LiDAR scan of the spheres and the ground from `p`.
    pub scan: Scan,
    /// The LiDAR range r_Li [m].
    pub range: f64,
    /// A planner with the default parameters and the controller-free limits of Table 1.1.
    pub planner: Planner,
}

/// 16 spheres of radius 2–6 cm within ±0.35 m of `p` (seeded), clear of `p` by 8 cm and of
/// `target` by 3 cm.
pub fn random_spheres(
    p: &Vector3<f64>,
    target: &Vector3<f64>,
    seed: u64,
) -> Vec<(Vector3<f64>, f64)> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut spheres = Vec::new();
    while spheres.len() < 16 {
        let c = p + Vector3::new(
            rng.random_range(-0.35..0.35),
            rng.random_range(-0.35..0.35),
            rng.random_range(-0.35..0.2),
        );
        let r = rng.random_range(0.02..0.06);
        if (c - p).norm() > r + 0.08 && (c - target).norm() > r + 0.03 {
            spheres.push((c, r));
        }
    }
    spheres
}

/// The planner scene.
pub fn sphere_scene() -> Result<SphereScene> {
    let chain = Chain::mycobot280();
    let lidar = LidarParams::default();
    #[allow(clippy::approx_constant)] // the scenario's q_init as written (π/8 to 4 digits)
    let q = JointVector::from_row_slice(&[0.3927, 0.0, 0.3927, 0.0, -2.4435, 0.0]);
    let p = chain.fk(&q).ee_position();
    let target = Vector3::new(-0.1522, -0.2238, 0.2);
    let spheres = random_spheres(&p, &target, 3);
    let scan = scan_spheres(&p, &spheres, &lidar)?;
    let planner = Planner::new(
        chain.clone(),
        Workspace::mycobot280(),
        PlannerParams::default(),
        lidar.clone(),
        MotionLimits::default(),
    )?;
    Ok(SphereScene {
        chain,
        q,
        p,
        target,
        spheres,
        scan,
        range: lidar.range,
        planner,
    })
}

/// A cloud of `n` returns around the sphere scene's p_EE (`twin bench --scaling`'s polytope):
/// rays in uniformly random directions within the field of view of `lidar` (seeded), each cast
/// against the scene's 16 spheres and the ground 0.05 m below the base and kept when it returns
/// within range, its distance quantised to d_res as the LiDAR reads. Every ray of the scan is a
/// return (a free ray would only bound d_min by the range, which the builder does anyway); the
/// rays are off the LiDAR's grid, so the planner inflates every return as an edge.
pub fn sphere_cloud(s: &SphereScene, lidar: &LidarParams, n: usize, seed: u64) -> Result<Scan> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let zmax = lidar.elevation_half_fov_deg.to_radians().sin();
    let o = s.p;
    let mut scan = Scan {
        origin: o,
        range: lidar.range,
        ..Scan::default()
    };
    for _ in 0..n.saturating_mul(100) {
        if scan.len() == n {
            break;
        }
        let z: f64 = rng.random_range(-zmax..=zmax);
        let az: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let c = (1.0 - z * z).sqrt();
        let d = Vector3::new(c * az.cos(), c * az.sin(), z);
        let mut t = if d.z < 0.0 {
            (-0.05 - o.z) / d.z
        } else {
            f64::INFINITY
        };
        for (centre, r) in &s.spheres {
            let v = centre - o;
            let b = v.dot(&d);
            let perp2 = v.norm_squared() - b * b;
            if perp2 <= r * r {
                let near = b - (r * r - perp2).sqrt();
                if near > 0.0 {
                    t = t.min(near);
                }
            }
        }
        if let Some(dist) = crate::world::lidar::quantise(t, lidar) {
            scan.directions.push(d);
            scan.distances.push(dist);
            scan.hit.push(true);
            scan.points.push(o + d * dist);
        }
    }
    if scan.len() < n {
        return Err(Error::invalid(
            "cloud",
            format!("{} of {n} returns in {} rays", scan.len(), n * 100),
        ));
    }
    Ok(scan)
}

/// `mpc step`: a moving state 1.5 s into the `arc` reference (reached with the thesis' weights
/// on the ideal plant) and 4 obstacle points per link 4.2–4.8 cm from each link point.
pub struct MpcScene {
    /// The MPC horizon M [steps].
    pub horizon: usize,
    /// Joint positions 1.5 s into the `arc` [rad].
    pub q: JointVector,
    /// Joint velocities there [rad/s].
    pub qd: JointVector,
    /// The pose reference x_d [p; ZYZ] over the next M steps [m, rad].
    pub x: Vec<Vector6<f64>>,
    /// The reference velocity ẋ_d over the next M steps [m/s, rad/s].
    pub xd: Vec<Vector6<f64>>,
    /// 4 obstacle points per link, 4.2–4.8 cm from each link's frame origin.
    pub obstacles: ObstaclePoints,
}

/// The MPC scene at horizon `m` (the warm-up runs at `m` too).
pub fn mpc_scene(m: usize) -> Result<MpcScene> {
    let chain = Chain::mycobot280();
    let (q0, r) = arc_reference(&chain);
    let k0 = 150;
    if r.x.len() < k0 + 1 + m {
        return Err(Error::invalid(
            "horizon",
            format!("{m} is longer than the arc reference allows"),
        ));
    }
    let mut mpc = IkMpc::new(chain.clone(), thesis_weights(m))?;
    let mut plant = IdealPlant::at_rest(q0);
    let none = ObstaclePoints::new();
    for k in 0..k0 {
        let (q, qd) = plant.measure();
        let out = mpc.step(&MpcInput {
            q,
            qd,
            qdd_prev: JointVector::zeros(),
            x_d: &r.x[k + 1..k + 1 + m],
            xd_d: &r.xd[k + 1..k + 1 + m],
            obstacles: &none,
            d_i: 0.05,
            d_s: 0.04,
        })?;
        plant.apply(&out, 0.01);
    }
    let (q, qd) = plant.measure();
    let fk = chain.fk(&q);
    let mut obstacles = ObstaclePoints::new();
    let dirs = [
        Vector3::new(1.0, 0.2, 0.1),
        Vector3::new(-0.3, 1.0, 0.2),
        Vector3::new(0.1, -0.4, 1.0),
        Vector3::new(-1.0, -1.0, -0.5),
    ];
    for link in 1..=6 {
        for (j, d) in dirs.iter().enumerate() {
            obstacles.push(
                link,
                fk.frame_origin(link) + d.normalize() * (0.042 + 0.002 * j as f64),
            )?;
        }
    }
    Ok(MpcScene {
        horizon: m,
        q,
        qd,
        x: r.x[k0 + 1..k0 + 1 + m].to_vec(),
        xd: r.xd[k0 + 1..k0 + 1 + m].to_vec(),
        obstacles,
    })
}

impl MpcScene {
    /// The step's input (d_i = 0.05 m, d_s = 0.04 m).
    pub fn input(&self) -> MpcInput<'_> {
        MpcInput {
            q: self.q,
            qd: self.qd,
            qdd_prev: JointVector::zeros(),
            x_d: &self.x,
            xd_d: &self.xd,
            obstacles: &self.obstacles,
            d_i: 0.05,
            d_s: 0.04,
        }
    }

    /// A controller with the thesis' weights at this horizon, Table 1.1's limits and `solver`.
    pub fn controller(&self, solver: SolverKind) -> Result<IkMpc> {
        IkMpc::with(
            Chain::mycobot280(),
            thesis_weights(self.horizon),
            MotionLimits::default(),
            solver,
        )
    }
}

/// `physics step`: the arm among the obstacles of `cluttered` (default seed), tracking a slow
/// sway of every joint around q_init (no contact).
pub struct PhysicsScene {
    /// The built-in `cluttered` scenario.
    pub scenario: Scenario,
    /// Its world at the default seed.
    pub world: World,
    /// The physics settings (default: 10 ms control period).
    pub params: PhysicsParams,
    /// The Rapier plant of the arm among the obstacles.
    pub plant: Plant,
    /// Time into the sway [s].
    pub t: f64,
}

/// The physics scene.
pub fn physics_scene() -> Result<PhysicsScene> {
    let chain = Chain::mycobot280();
    let scenario = builtin("cluttered")?;
    let world = scenario.instantiate(None)?;
    let params = PhysicsParams::default();
    let plant = Plant::new(
        &chain,
        &world.obstacles,
        scenario.ground_z,
        &params,
        &scenario.q_init,
    )?;
    Ok(PhysicsScene {
        scenario,
        world,
        params,
        plant,
        t: 0.0,
    })
}

impl PhysicsScene {
    /// One control period: the next set-point of the sway, then the plant's step.
    pub fn step(&mut self) {
        self.t += self.params.control_period;
        let (t, q0) = (self.t, self.scenario.q_init);
        let q = JointVector::from_fn(|k, _| q0[k] + 0.1 * (t + k as f64).sin());
        let qd = JointVector::from_fn(|k, _| 0.1 * (t + k as f64).cos());
        self.plant.set_setpoint(&q, &qd);
        self.plant.step();
        std::hint::black_box(self.plant.joint_state());
    }
}
