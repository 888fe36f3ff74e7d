//! The physics-plant rows of `twin ik-bench`: the experiment of §4.2.2 (the `arc` reference, no
//! obstacles) with the Rapier twin under the MPC instead of the ideal double integrator. It lives
//! here because only the sim may hold the world and the controller together.

use crate::control::ikbench::{
    arc_reference, row, thesis_weights, track_on, tuned_weights, IkBenchRow,
};
use crate::control::{MpcOutput, ObstaclePoints, Plant, SolverKind};
use crate::robot::{Chain, JointVector};
use crate::world::{self, PhysicsParams};
use crate::Result;

/// The Rapier plant seen through the controller's plant trait: the MPC's q(k+1), q̇(k+1) become
/// the servo set-points, then one control period is simulated.
pub struct PhysicsPlant(pub world::Plant);

impl Plant for PhysicsPlant {
    fn measure(&self) -> (JointVector, JointVector) {
        self.0.joint_state()
    }
    fn apply(&mut self, out: &MpcOutput, _ts: f64) {
        self.0.set_setpoint(&out.q_next, &out.qd_next);
        self.0.step();
    }
}

/// Rows for the physics plant at horizon `m` with the active-set backend and both weight sets.
/// The controller keeps the same headroom on the limits as in the closed loop.
pub fn physics_rows(chain: &Chain, m: usize, solver: SolverKind) -> Result<Vec<IkBenchRow>> {
    let (q0, reference) = arc_reference(chain);
    let limits = super::RunConfig::default().controller_limits();
    let mut rows = Vec::new();
    for (name, weights) in [("thesis", thesis_weights(m)), ("tuned", tuned_weights(m))] {
        let plant = world::Plant::new(chain, &[], -0.05, &PhysicsParams::default(), &q0)?;
        let mut plant = PhysicsPlant(plant);
        let run = track_on(
            chain,
            weights,
            limits.clone(),
            solver,
            &reference,
            &ObstaclePoints::new(),
            &mut plant,
        )?;
        rows.push(row("physics", name, solver, m, &run));
    }
    Ok(rows)
}
