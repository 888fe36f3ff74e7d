//! The thesis' plant: the ideal double integrator (eq. 3.5) with unit-gain low-level control —
//! the applied q̈ integrates exactly. The MPC is plant-agnostic ([`Plant`]): it reads measured
//! q, q̇ and hands back q̈ and the set-points. The Rapier twin (`world::Plant`) implements the
//! same trait (in `sim::plant`, where the world and the controller may meet).

use super::mpc::{double_integrator, MpcOutput};
use crate::robot::{Fk, Iso, JointVector, N_JOINTS};

/// A plant the control loop can drive: the ideal double integrator or the Rapier twin.
pub trait Plant {
    /// Measured joint position and velocity.
    fn measure(&self) -> (JointVector, JointVector);
    /// Applies one control step (q̈(k) and the set-points q(k+1), q̇(k+1)) for `ts` seconds.
    fn apply(&mut self, out: &MpcOutput, ts: f64);
    /// The world poses of the arm's bodies (base, links 1–6) as the plant holds them, given
    /// `fk`, the kinematics of the measured joint state: exactly that for an ideal plant; a
    /// physics plant's joints give a little.
    fn body_poses(&self, fk: &Fk) -> [Iso; N_JOINTS + 1] {
        fk.bodies
    }
}

/// The ideal double integrator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IdealPlant {
    /// Joint positions [rad].
    pub q: JointVector,
    /// Joint velocities [rad/s].
    pub qd: JointVector,
}

impl IdealPlant {
    /// At rest at `q`.
    pub fn at_rest(q: JointVector) -> Self {
        IdealPlant {
            q,
            qd: JointVector::zeros(),
        }
    }
}

impl Plant for IdealPlant {
    fn measure(&self) -> (JointVector, JointVector) {
        (self.q, self.qd)
    }
    fn apply(&mut self, out: &MpcOutput, ts: f64) {
        let (q, qd) = double_integrator(&self.q, &self.qd, &out.qdd, ts);
        self.q = q;
        self.qd = qd;
    }
}
