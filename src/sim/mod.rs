//! The closed loop of Fig. 3.14 ([`runner`]): the LiDAR scans, the planner plans, the IK-MPC
//! tracks, the plant moves, and the evaluator compares everything with the truth. Only this
//! module holds both sides; [`record`] writes what a run did ([`mcap_record`]: as an MCAP file
//! for Foxglove), [`validate`] runs seeded batches, [`shard`] and [`merge`] split them over a
//! cluster and join the parts, and [`oracle`], beside the evaluator, says from the true
//! geometry whether a scene is solvable at all.

pub mod config;
pub mod ikbench_physics;
pub mod mcap_record;
pub mod merge;
pub mod oracle;
pub mod plant;
pub mod qp_export;
pub mod record;
pub mod runner;
pub mod self_model;
pub mod shard;
pub mod validate;

pub use config::{PlantKind, Preset, RunConfig};
pub use plant::{ContactSource, LoopPlant};
pub use record::{RunSummary, Stats, StepRow};
pub use runner::{run, Loop, MpcStepView, RunResult, StepView};
