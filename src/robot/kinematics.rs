//! Forward kinematics of every joint frame and the end effector, the geometric Jacobian
//! (Algorithm 2.1, generalised to any joint axis), ZYZ Euler angles (eq. 2.10), T(φ) (eq. 2.11),
//! the analytical Jacobian (eq. 2.6) and the Jacobian of any point rigidly attached to any body.
//!
//! Frame numbering follows the thesis' DH frames: `frames[0]` is the frame in which joint 1
//! rotates (the base frame when joint 1 sits at the base origin, as in DH), `frames[k]`
//! (k = 1..=5) is the frame in which joint k+1 rotates (its origin is the thesis' p_k), and
//! `frames[6]` is the end effector. Joint k rotates about the axis of `frames[k-1]` at its origin,
//! so column k of the Jacobian is `[a_k × (p − o_{k-1}); a_k]`.

use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

use super::chain::{Chain, Iso, LinkIndex, N_JOINTS};

/// A joint vector.
pub type JointVector = SVector<f64, N_JOINTS>;
/// A 3×6 positional Jacobian.
pub type Jacobian3 = SMatrix<f64, 3, N_JOINTS>;

/// Result of forward kinematics at one configuration.
#[derive(Clone, Debug)]
pub struct Fk {
    /// World poses of the frames 0..=6 (see the module docs).
    pub frames: [Iso; N_JOINTS + 1],
    /// World poses of the bodies 0..=6 (body k is the one joint k moves; body 0 the base).
    pub bodies: [Iso; N_JOINTS + 1],
    /// World direction of each joint's axis (unit).
    pub axes: [Vector3<f64>; N_JOINTS],
}

impl Default for Fk {
    fn default() -> Self {
        Fk {
            frames: [Iso::identity(); N_JOINTS + 1],
            bodies: [Iso::identity(); N_JOINTS + 1],
            axes: [Vector3::z(); N_JOINTS],
        }
    }
}

/// Rotation by `angle` about the unit `axis` (Rodrigues' formula).
#[inline]
fn axis_rotation(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let (x, y, z) = (axis.x, axis.y, axis.z);
    let t = 1.0 - c;
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

impl Chain {
    /// Forward kinematics of all frames and bodies at `q`.
    pub fn fk(&self, q: &JointVector) -> Fk {
        let mut fk = Fk::default();
        self.fk_into(q, &mut fk);
        fk
    }

    /// Forward kinematics written into an existing [`Fk`] (no allocation; the hot-loop form).
    pub fn fk_into(&self, q: &JointVector, fk: &mut Fk) {
        let mut body = Iso::identity();
        fk.bodies[0] = body;
        fk.frames[0] = self.joints[0].origin;
        for (k, joint) in self.joints.iter().enumerate() {
            let frame = body * joint.origin;
            fk.frames[k] = frame;
            fk.axes[k] = frame.rotation * joint.axis.into_inner();
            let r = axis_rotation(&joint.axis, q[k]);
            body = Iso::from_parts(
                frame.translation,
                nalgebra::Rotation3::from_matrix_unchecked(frame.rotation.matrix() * r),
            );
            fk.bodies[k + 1] = body;
        }
        fk.frames[N_JOINTS] = body * self.tool;
    }
}

impl Fk {
    /// End-effector pose (frame 6).
    pub fn ee(&self) -> &Iso {
        &self.frames[N_JOINTS]
    }

    /// End-effector position.
    pub fn ee_position(&self) -> Vector3<f64> {
        self.frames[N_JOINTS].translation.vector
    }

    /// Origin of frame `k` (0..=6): the thesis' p_k.
    pub fn frame_origin(&self, k: usize) -> Vector3<f64> {
        self.frames[k].translation.vector
    }

    /// Position of joint `k`'s axis (1-based joint number): the origin it rotates about.
    fn joint_origin(&self, joint: usize) -> Vector3<f64> {
        // Joint k rotates at the origin of its own frame, which is body k's origin too.
        self.bodies[joint].translation.vector
    }

    /// Positional Jacobian of the world point `p` rigidly attached to body `body` (0..=6):
    /// columns of joints 1..=body are `a_j × (p − o_j)`, the others zero.
    pub fn point_jacobian(&self, body: LinkIndex, p: &Vector3<f64>) -> Jacobian3 {
        let mut j = Jacobian3::zeros();
        self.point_jacobian_into(body, p, &mut j);
        j
    }

    /// [`Fk::point_jacobian`] written into `out`.
    pub fn point_jacobian_into(&self, body: LinkIndex, p: &Vector3<f64>, out: &mut Jacobian3) {
        for k in 0..N_JOINTS {
            let col = if k < body {
                self.axes[k].cross(&(p - self.joint_origin(k + 1)))
            } else {
                Vector3::zeros()
            };
            out.set_column(k, &col);
        }
    }

    /// Positional Jacobian of the origin of frame `k` (0..=6); that point is fixed to body `k`.
    pub fn frame_jacobian(&self, k: usize) -> Jacobian3 {
        self.point_jacobian(k, &self.frame_origin(k))
    }

    /// Geometric Jacobian of the end effector (Algorithm 2.1): linear velocity over angular.
    pub fn jacobian(&self) -> Matrix6<f64> {
        let mut j = Matrix6::zeros();
        let p = self.ee_position();
        for k in 0..N_JOINTS {
            let a = self.axes[k];
            let lin = a.cross(&(p - self.joint_origin(k + 1)));
            j.fixed_view_mut::<3, 1>(0, k).copy_from(&lin);
            j.fixed_view_mut::<3, 1>(3, k).copy_from(&a);
        }
        j
    }

    /// End-effector ZYZ Euler angles (eq. 2.10).
    pub fn ee_zyz(&self) -> Vector3<f64> {
        zyz_from_rotation(self.frames[N_JOINTS].rotation.matrix())
    }

    /// End-effector pose x_e = [p; φ_e] with ZYZ angles: the thesis' f₀(q).
    pub fn ee_pose(&self) -> Vector6<f64> {
        let p = self.ee_position();
        let a = self.ee_zyz();
        Vector6::new(p.x, p.y, p.z, a.x, a.y, a.z)
    }

    /// Analytical Jacobian J_A = T_A(φ)⁻¹ J (Algorithm 2.1, line 11); `None` at the ZYZ
    /// representation singularity (sin θ ≈ 0), where T(φ) is not invertible.
    pub fn analytical_jacobian(&self) -> Option<Matrix6<f64>> {
        analytical_from_geometric(&self.jacobian(), &self.ee_zyz())
    }
}

/// Below this |sin θ| = √(r13² + r23²), [`zyz_from_rotation`] takes θ as exactly 0 or π and
/// sets ψ = 0: there φ and ψ of eq. 2.10 are atan2 of rounding noise.
pub const ZYZ_CONVENTION_SIN: f64 = 1e-10;

/// ZYZ Euler angles of a rotation matrix (eq. 2.10): φ = atan2(r23, r13),
/// θ = atan2(√(r13² + r23²), r33) ∈ [0, π], ψ = atan2(r32, −r31).
///
/// At the representation singularity, |sin θ| < [`ZYZ_CONVENTION_SIN`], only φ + ψ (θ = 0) or
/// φ − ψ (θ = π) is defined, and eq. 2.10 would take φ and ψ from rounding noise (the three
/// angles then rebuilt a rotation off by up to 2 in an entry). The convention there:
///
/// * r33 > 0: θ = 0, ψ = 0, φ = atan2(r21, r11), since R = Rz(φ + ψ);
/// * r33 < 0: θ = π, ψ = 0, φ = atan2(−r21, −r11), since
///   R = Rz(φ) Ry(π) Rz(ψ) = Rz(φ − ψ) Ry(π) and Rz(φ − ψ) = R Ry(π) has the first column
///   (−r11, −r21, ·).
///
/// [`rotation_from_zyz`] of the result then differs from `r` by at most |sin θ| in any entry
/// (the r13, r23, r31, r32 that θ = 0 or π ignores). Elsewhere the arithmetic is eq. 2.10's.
pub fn zyz_from_rotation(r: &Matrix3<f64>) -> Vector3<f64> {
    let (r13, r23, r33, r31, r32) = (r[(0, 2)], r[(1, 2)], r[(2, 2)], r[(2, 0)], r[(2, 1)]);
    let sin_theta = (r13 * r13 + r23 * r23).sqrt();
    if sin_theta < ZYZ_CONVENTION_SIN {
        let (r11, r21) = (r[(0, 0)], r[(1, 0)]);
        return if r33 > 0.0 {
            Vector3::new(r21.atan2(r11), 0.0, 0.0)
        } else {
            Vector3::new((-r21).atan2(-r11), std::f64::consts::PI, 0.0)
        };
    }
    Vector3::new(r23.atan2(r13), sin_theta.atan2(r33), r32.atan2(-r31))
}

/// Rotation matrix of ZYZ Euler angles: Rz(φ) Ry(θ) Rz(ψ).
pub fn rotation_from_zyz(a: &Vector3<f64>) -> Matrix3<f64> {
    let rz = |t: f64| axis_rotation(&Vector3::z(), t);
    rz(a.x) * axis_rotation(&Vector3::y(), a.y) * rz(a.z)
}

/// T(φ) of eq. 2.11: ω = T(φ) φ̇ for ZYZ angles φ = (φ, θ, ψ).
pub fn t_zyz(a: &Vector3<f64>) -> Matrix3<f64> {
    let (sp, cp) = a.x.sin_cos();
    let (st, ct) = a.y.sin_cos();
    Matrix3::new(
        0.0,
        -sp,
        cp * st, //
        0.0,
        cp,
        sp * st, //
        1.0,
        0.0,
        ct,
    )
}

/// Below this |sin θ| the ZYZ angles are treated as singular.
pub const ZYZ_SINGULAR_SIN: f64 = 1e-6;

/// J_A = diag(I, T(φ))⁻¹ J (eq. 2.6), `None` when |sin θ| < [`ZYZ_SINGULAR_SIN`].
pub fn analytical_from_geometric(j: &Matrix6<f64>, zyz: &Vector3<f64>) -> Option<Matrix6<f64>> {
    let st = zyz.y.sin();
    if st.abs() < ZYZ_SINGULAR_SIN {
        return None;
    }
    // T⁻¹ in closed form (det T = −sin θ).
    let (sp, cp) = zyz.x.sin_cos();
    let ct = zyz.y.cos();
    let tinv = Matrix3::new(
        -cp * ct / st,
        -sp * ct / st,
        1.0, //
        -sp,
        cp,
        0.0, //
        cp / st,
        sp / st,
        0.0,
    );
    let mut ja = *j;
    let ang = tinv * j.fixed_view::<3, 6>(3, 0);
    ja.fixed_view_mut::<3, 6>(3, 0).copy_from(&ang);
    Some(ja)
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut w = a % two_pi;
    if w > std::f64::consts::PI {
        w -= two_pi;
    } else if w <= -std::f64::consts::PI {
        w += two_pi;
    }
    w
}
