//! Parameters of the thesis (Tables 1.1, 3.1, 4.1, 4.3, §4.2.2) with their defaults. Code takes
//! its numbers from here, never from literals. Fields are added as the layers that use them land.

use serde::{Deserialize, Serialize};

use crate::robot::N_JOINTS;

/// Motion limits of Table 1.1. Position and velocity limits are in the URDF too; the
/// acceleration limits come only from here (URDF 1.0 has none).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionLimits {
    /// |q̇| ≤ qd_max [rad/s].
    pub qd_max: [f64; N_JOINTS],
    /// |q̈| ≤ qdd_max [rad/s²].
    pub qdd_max: [f64; N_JOINTS],
}

impl Default for MotionLimits {
    fn default() -> Self {
        MotionLimits {
            qd_max: [3.1416; N_JOINTS],
            qdd_max: [15.0; N_JOINTS],
        }
    }
}
