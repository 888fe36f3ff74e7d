//! The plant under the loop: the Rapier twin or the thesis' ideal double integrator, both behind
//! [`control::Plant`](crate::control::Plant) (what the controller's side drives) and
//! [`ContactSource`] (what the evaluator reads). Only the sim holds the world and the controller
//! together, so the twin's implementation of the controller's trait lives here.

use crate::control::{IdealPlant, MpcOutput, Plant};
use crate::robot::{Chain, Fk, Iso, JointVector, N_JOINTS};
use crate::world::physics::Contact;
use crate::world::{self, PhysicsParams, World};
use crate::Result;

use super::config::PlantKind;

/// The contacts a plant's engine reports, for the evaluator (never for the controller).
pub trait ContactSource {
    /// The contacts of the arm's bodies at a signed distance ≤ `max_depth` into `out`
    /// (cleared first).
    fn contacts(&self, max_depth: f64, out: &mut Vec<Contact>);
}

/// A plant the loop can run: driven through [`Plant`], judged through [`ContactSource`].
pub trait LoopPlant: Plant + ContactSource + Send {}

impl<T: Plant + ContactSource + Send> LoopPlant for T {}

impl Plant for world::Plant {
    fn measure(&self) -> (JointVector, JointVector) {
        self.joint_state()
    }

    /// The MPC's q(k+1), q̇(k+1) become the servo set-points; one control period is simulated
    /// (`ts` is the plant's own `physics.control_period`, which the run checks equal to T_s).
    fn apply(&mut self, out: &MpcOutput, _ts: f64) {
        self.set_setpoint(&out.q_next, &out.qd_next);
        self.step();
    }

    fn body_poses(&self, _fk: &Fk) -> [Iso; N_JOINTS + 1] {
        self.link_poses()
    }
}

impl ContactSource for world::Plant {
    fn contacts(&self, max_depth: f64, out: &mut Vec<Contact>) {
        world::Plant::contacts(self, max_depth, out);
    }
}

impl ContactSource for IdealPlant {
    /// The double integrator has no bodies to touch.
    fn contacts(&self, _max_depth: f64, out: &mut Vec<Contact>) {
        out.clear();
    }
}

/// The plant of `kind` for `world`'s obstacles (at t = 0), at rest at `q0`.
pub fn build(
    kind: PlantKind,
    chain: &Chain,
    world: &World,
    ground_z: f64,
    physics: &PhysicsParams,
    q0: &JointVector,
) -> Result<Box<dyn LoopPlant>> {
    Ok(match kind {
        PlantKind::Physics => Box::new(world::Plant::new(
            chain,
            &world.obstacles,
            ground_z,
            physics,
            q0,
        )?),
        PlantKind::Ideal => Box::new(IdealPlant::at_rest(*q0)),
    })
}
