//! The physics-plant rows of `twin ik-bench`: the experiment of §4.2.2 (the `arc` reference, no
//! obstacles) with the Rapier twin under the MPC instead of the ideal double integrator. It lives
//! here because only the sim may hold the world and the controller together.

use crate::control::ikbench::{
    arc_reference, row, thesis_weights, track_on, tuned_weights, IkBenchRow,
};
use crate::control::{ObstaclePoints, SolverKind};
use crate::robot::Chain;
use crate::world::{self, PhysicsParams};
use crate::Result;

/// Rows for the physics plant at horizon `m` with the active-set backend and both weight sets.
/// The controller keeps the same headroom on the limits as in the closed loop.
pub fn physics_rows(chain: &Chain, m: usize, solver: SolverKind) -> Result<Vec<IkBenchRow>> {
    let (q0, reference) = arc_reference(chain);
    let limits = super::RunConfig::default().controller_limits();
    let mut rows = Vec::new();
    for (name, weights) in [("thesis", thesis_weights(m)), ("tuned", tuned_weights(m))] {
        // The plant drives through `control::Plant` (implemented in `sim::plant`).
        let mut plant = world::Plant::new(chain, &[], -0.05, &PhysicsParams::default(), &q0)?;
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
