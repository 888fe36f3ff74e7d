//! Perception: what the robot knows of the world. The only thing that crosses from the world to
//! the robot's side is a [`Scan`] (and the joint state).

pub mod scan;

pub use scan::Scan;
