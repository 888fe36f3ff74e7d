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

/// The LiDAR of Table 3.1 (Algorithm 3.1): rays from the end-effector position, in world-frame
/// azimuth/elevation, distances quantised to `d_res`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LidarParams {
    /// Angular horizontal resolution θ_r [deg].
    pub azimuth_step_deg: f64,
    /// Angular vertical resolution φ_r [deg].
    pub elevation_step_deg: f64,
    /// Horizontal field of view θ_h [deg] (360: a full turn, 0 and 360 are the same ray).
    pub azimuth_fov_deg: f64,
    /// Vertical half field of view φ_v [deg]: elevations from −φ_v to +φ_v.
    pub elevation_half_fov_deg: f64,
    /// Maximum range r_Li [m].
    pub range: f64,
    /// Distance resolution d_res [m].
    pub d_res: f64,
    /// Refresh period τ_Li [s] (the thesis: 0.5 s).
    pub period: f64,
}

impl Default for LidarParams {
    fn default() -> Self {
        LidarParams {
            azimuth_step_deg: 5.0,
            elevation_step_deg: 5.0,
            azimuth_fov_deg: 360.0,
            elevation_half_fov_deg: 75.0,
            range: 0.5,
            d_res: 0.01,
            period: 0.5,
        }
    }
}

impl LidarParams {
    /// Number of azimuth columns (72 for Table 3.1).
    pub fn n_azimuth(&self) -> usize {
        let n = (self.azimuth_fov_deg / self.azimuth_step_deg).round() as usize;
        if self.azimuth_fov_deg >= 360.0 - 1e-9 {
            n
        } else {
            n + 1
        }
    }

    /// Number of elevation rows (31 for Table 3.1).
    pub fn n_elevation(&self) -> usize {
        (2.0 * self.elevation_half_fov_deg / self.elevation_step_deg).round() as usize + 1
    }

    /// Unit ray directions in the world frame, row-major: elevation outer (−φ_v first), azimuth
    /// inner (0 first), as Algorithm 3.1 loops. 2232 rays for Table 3.1.
    pub fn directions(&self) -> Vec<nalgebra::Vector3<f64>> {
        let mut out = Vec::with_capacity(self.n_azimuth() * self.n_elevation());
        for e in 0..self.n_elevation() {
            let el =
                (-self.elevation_half_fov_deg + e as f64 * self.elevation_step_deg).to_radians();
            for a in 0..self.n_azimuth() {
                let az = (a as f64 * self.azimuth_step_deg).to_radians();
                out.push(nalgebra::Vector3::new(
                    el.cos() * az.cos(),
                    el.cos() * az.sin(),
                    el.sin(),
                ));
            }
        }
        out
    }

    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> crate::Result<()> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(crate::Error::invalid(
                    format!("lidar.{name}"),
                    format!("{v} must be a positive number"),
                ))
            }
        };
        pos("azimuth_step_deg", self.azimuth_step_deg)?;
        pos("elevation_step_deg", self.elevation_step_deg)?;
        pos("azimuth_fov_deg", self.azimuth_fov_deg)?;
        pos("range", self.range)?;
        pos("d_res", self.d_res)?;
        pos("period", self.period)?;
        if !(self.elevation_half_fov_deg.is_finite()
            && (0.0..=90.0).contains(&self.elevation_half_fov_deg))
        {
            return Err(crate::Error::invalid(
                "lidar.elevation_half_fov_deg",
                format!("{} must be in [0, 90]", self.elevation_half_fov_deg),
            ));
        }
        if self.azimuth_fov_deg > 360.0 {
            return Err(crate::Error::invalid(
                "lidar.azimuth_fov_deg",
                format!("{} must be ≤ 360", self.azimuth_fov_deg),
            ));
        }
        Ok(())
    }
}
