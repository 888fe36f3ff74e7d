//! The arm as a model: URDF loading and validation ([`urdf`]), the serial chain with its limits
//! and body geometry ([`chain`]), kinematics (FK, Jacobians, ZYZ; Algorithm 2.1) and the feasible
//! workspace (Algorithm 2.2). Pure math on nalgebra f64 types; nothing here knows the world.

pub mod chain;
pub mod dh;
pub mod geometry;
pub mod kinematics;
pub mod urdf;
pub mod workspace;

pub use chain::{
    Body, Chain, Inertial, Iso, Joint, JointLimits, LinkIndex, Placed, Shape, N_JOINTS,
};
pub use kinematics::{Fk, Jacobian3, JointVector};
pub use workspace::Workspace;

/// The project's MyCobot280 URDF (`assets/mycobot280.urdf`), embedded in the binary.
pub const MYCOBOT280_URDF: &str = include_str!("../../assets/mycobot280.urdf");

impl Chain {
    /// The MyCobot280 of this project, loaded from the embedded `assets/mycobot280.urdf`.
    pub fn mycobot280() -> Chain {
        urdf::load_str(MYCOBOT280_URDF, "assets/mycobot280.urdf")
            .expect("the embedded URDF is part of the project and is tested to load")
    }
}
