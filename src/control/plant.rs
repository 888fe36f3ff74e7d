//! The thesis' plant: the ideal double integrator (eq. 3.5) with unit-gain low-level control —
//! the applied q̈ integrates exactly. The MPC is plant-agnostic ([`Plant`]): it reads measured
//! q, q̇ and hands back q̈ and the set-points; a physics plant implements the same trait.

use super::mpc::{double_integrator, MpcOutput};
use crate::robot::JointVector;

/// A plant the control loop can drive.
pub trait Plant {
    /// Measured joint position and velocity.
    fn measure(&self) -> (JointVector, JointVector);
    /// Applies one control step (q̈(k) and the set-points q(k+1), q̇(k+1)) for `ts` seconds.
    fn apply(&mut self, out: &MpcOutput, ts: f64);
}

/// The ideal double integrator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IdealPlant {
    pub q: JointVector,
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
