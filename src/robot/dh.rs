//! The Denavit–Hartenberg model of Table 1.2 (standard DH, eq. 2.7) as an independent second
//! method: the URDF chain is tested against it, and it documents the thesis' numbers.

use nalgebra::{Matrix4, Matrix6, Vector3};
use std::f64::consts::FRAC_PI_2;

use super::chain::N_JOINTS;
use super::kinematics::JointVector;

/// One row of a standard DH table; the joint angle is θ = q + `theta_offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhRow {
    /// Twist α_i: rotation about x_i from z_{i−1} to z_i [rad].
    pub alpha: f64,
    /// Link length a_i: distance along x_i between the z axes [m].
    pub a: f64,
    /// Offset d_i: distance along z_{i−1} between the x axes [m].
    pub d: f64,
    /// Constant added to the joint variable q_i to give θ_i [rad].
    pub theta_offset: f64,
}

/// Table 1.2: the MyCobot280's DH parameters.
pub const MYCOBOT280_DH: [DhRow; N_JOINTS] = [
    DhRow {
        alpha: FRAC_PI_2,
        a: 0.0,
        d: 0.13156,
        theta_offset: 0.0,
    },
    DhRow {
        alpha: 0.0,
        a: -0.1104,
        d: 0.0,
        theta_offset: -FRAC_PI_2,
    },
    DhRow {
        alpha: 0.0,
        a: -0.096,
        d: 0.0,
        theta_offset: 0.0,
    },
    DhRow {
        alpha: FRAC_PI_2,
        a: 0.0,
        d: 0.06639,
        theta_offset: -FRAC_PI_2,
    },
    DhRow {
        alpha: -FRAC_PI_2,
        a: 0.0,
        d: 0.07318,
        theta_offset: FRAC_PI_2,
    },
    DhRow {
        alpha: 0.0,
        a: 0.0,
        d: 0.0436,
        theta_offset: -FRAC_PI_2,
    },
];

/// A_i^{i−1}(q_i) of eq. 2.7.
pub fn dh_transform(row: &DhRow, q: f64) -> Matrix4<f64> {
    let (st, ct) = (q + row.theta_offset).sin_cos();
    let (sa, ca) = row.alpha.sin_cos();
    Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        row.a * ct, //
        st,
        ct * ca,
        -ct * sa,
        row.a * st, //
        0.0,
        sa,
        ca,
        row.d, //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// A_1^0 … A_k^0 for k = 0..=6 (k = 0 is the identity): Algorithm 2.1 lines 3–4.
pub fn dh_frames(rows: &[DhRow; N_JOINTS], q: &JointVector) -> [Matrix4<f64>; N_JOINTS + 1] {
    let mut out = [Matrix4::identity(); N_JOINTS + 1];
    for k in 0..N_JOINTS {
        out[k + 1] = out[k] * dh_transform(&rows[k], q[k]);
    }
    out
}

/// Geometric Jacobian from the DH frames (Algorithm 2.1 lines 5–8): column i is
/// [z_{i−1} × (p − p_{i−1}); z_{i−1}].
pub fn dh_jacobian(rows: &[DhRow; N_JOINTS], q: &JointVector) -> Matrix6<f64> {
    let f = dh_frames(rows, q);
    let p = f[N_JOINTS].fixed_view::<3, 1>(0, 3).into_owned();
    let mut j = Matrix6::zeros();
    for (i, fi) in f.iter().enumerate().take(N_JOINTS) {
        let z: Vector3<f64> = fi.fixed_view::<3, 1>(0, 2).into_owned();
        let o: Vector3<f64> = fi.fixed_view::<3, 1>(0, 3).into_owned();
        j.fixed_view_mut::<3, 1>(0, i).copy_from(&z.cross(&(p - o)));
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&z);
    }
    j
}
