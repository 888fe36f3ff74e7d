//! # The MyCobot280 digital twin
//!
//! A simulated 6-DOF MyCobot280 driven through unknown, cluttered and moving obstacles by the
//! hierarchy of the thesis "Obstacle Avoidance for an Holonomic Robotic Manipulator with
//! Constraint-Based Model Predictive Control":
//!
//! * the **world** (truth): obstacles, the ground, and the physics plant; the LiDAR at the end
//!   effector is the robot's only view of it;
//! * **perception**: the scan's point cloud, clustered (Algorithm 3.6);
//! * the **planner**: obstacle-free convex polytopes, temporary targets and minimum-jerk segments
//!   (Algorithms 3.2–3.5);
//! * the **controller**: the IK-MPC QP (§3.4) whose set-points drive the joint motors;
//! * the **sim** loop owns both sides; only its evaluator reads the truth.
//!
//! Data flows one way: world → scan → planner → controller → plant. Modules on the robot's side
//! import [`robot`] and each other's plain data, never the world.
//!
//! The modules, one per layer: [`robot`] (URDF, chain, kinematics, workspace W), [`world`]
//! (scenarios, the Rapier plant, the LiDAR, the collision truth), [`perception`] (clusters,
//! return memory, moving returns, closest points), [`planner`] (polytopes, temporary targets,
//! segments, reconfiguration), [`control`] (the IK-MPC and its QP solvers), [`sim`] (the loop of
//! Fig. 3.14 as stages, the run settings and presets, records, batches), [`render`] (off-screen
//! frames), [`report`] (figures of a finished run), [`reproduce`] (the thesis' Chapter 4 and
//! Appendix A as one report), [`bench`] (`twin bench`) and [`input`] (the bounded reader of the
//! user's files). The design and its invariants: docs/design.md; the
//! commands and file formats: docs/reference.md.

#![warn(missing_docs)]

pub mod bench;
pub mod control;
pub mod error;
pub mod input;
pub mod params;
pub mod perception;
pub mod planner;
pub mod render;
pub mod report;
pub mod reproduce;
pub mod robot;
pub mod sim;
pub mod world;

pub use error::{Error, Result};
