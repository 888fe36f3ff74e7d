//! The controller: the IK-MPC of §3.4 (Algorithm 3.7) posed as a QP, its two solver backends, the
//! ideal double-integrator plant, the references of §4.2.2 and the `ik-bench` experiment.
//!
//! * [`mpc`]: prediction, cost and the step API ([`IkMpc`], [`MpcInput`], [`MpcOutput`]);
//! * [`constraints`]: motion limits, viability bound, velocity dampers, self-collision pairs;
//! * [`qp`]: the QP in condensed and stage form, [`qp::ActiveSet`] and [`qp::Clarabel`];
//! * [`plant`]: the ideal double integrator (eq. 3.5);
//! * [`reference`](mod@reference): the `arc` reference (docs/design.md) and straight segments,
//!   minimum-jerk timed;
//! * [`ikbench`]: Table 4.2 reproduced.
//!
//! The controller imports only [`crate::robot`] and plain data; it never sees obstacle geometry,
//! only the obstacle points perception hands in.

pub mod constraints;
pub mod ikbench;
pub mod mpc;
pub mod plant;
pub mod qp;
pub mod reference;

pub use mpc::{IkMpc, MpcCounters, MpcDiagnostics, MpcInput, MpcOutput, ObstaclePoints};
pub use plant::{IdealPlant, Plant};
pub use qp::{QpStatus, SolverKind};
