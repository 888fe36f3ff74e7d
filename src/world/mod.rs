//! The world: the truth the robot never sees directly. Scenarios ([`scenario`], seeded random
//! obstacles in [`random`]), obstacles as Parry shapes ([`obstacle`], [`geometry`]), the Rapier
//! plant ([`physics`]), the LiDAR (Algorithm 3.1, [`lidar`]), the collision truth ([`truth`]) and
//! the scene written for other engines ([`export`]: JSON, URDF, MJCF).
//!
//! Only a [`crate::perception::Scan`] and the joint state cross from here to the robot's side.
//! Rapier's and Parry's glam types stay inside this module; its API speaks nalgebra.

pub mod export;
pub mod geometry;
pub mod lidar;
pub mod obstacle;
pub mod physics;
pub mod random;
pub mod scenario;
pub mod truth;

pub use geometry::{ArmGeometry, SceneGeometry};
pub use lidar::{ArmScene, Lidar, Mount, MountedLidar};
pub use obstacle::{Motion, Obstacle, Part, Primitive};
pub use physics::{PhysicsParams, Plant};
pub use scenario::{Scenario, ScenarioFile, Task};
pub use truth::{Truth, TruthParams, TruthStep, TruthSummary};

/// One instantiated scene: the scenario, the seed, every obstacle (fixed and random) and their
/// geometry at the current time.
#[derive(Clone)]
pub struct World {
    /// The scenario instantiated.
    pub scenario: Scenario,
    /// The seed its random obstacles were drawn with.
    pub seed: u64,
    /// Every obstacle: the scenario's fixed ones, then the seeded random ones.
    pub obstacles: Vec<Obstacle>,
    /// The obstacles and the ground as Parry shapes at the current time.
    pub geometry: SceneGeometry,
}

impl World {
    /// The scene of `scenario` with these obstacles, at t = 0.
    pub fn new(scenario: Scenario, seed: u64, obstacles: Vec<Obstacle>) -> World {
        let geometry = SceneGeometry::new(&obstacles, scenario.ground_z);
        World {
            scenario,
            seed,
            obstacles,
            geometry,
        }
    }

    /// Moves the obstacles to time `t` [s].
    pub fn set_time(&mut self, t: f64) {
        self.geometry.update(&self.obstacles, t);
    }

    /// The time the obstacle poses refer to [s].
    pub fn time(&self) -> f64 {
        self.geometry.time
    }
}
