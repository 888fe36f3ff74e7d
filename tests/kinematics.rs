//! Kinematics against the thesis' printed numbers, the DH table, finite differences and a second
//! method.

mod common;

use nalgebra::{Matrix3, Rotation3, Vector3};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_8};
use twin::robot::dh::{dh_frames, dh_jacobian, MYCOBOT280_DH};
use twin::robot::kinematics::{
    analytical_from_geometric, rotation_from_zyz, t_zyz, wrap_angle, zyz_from_rotation,
};
use twin::robot::{Chain, JointVector, N_JOINTS};

/// Rotation vector of a rotation close to the identity, from its skew part (sin θ ≈ θ); exact
/// to O(θ³), unlike acos of the trace, which loses half the digits near the identity.
fn small_rotation_vector(r: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) / 2.0
}

fn q(v: [f64; 6]) -> JointVector {
    JointVector::from_row_slice(&v)
}

/// End-effector positions printed in the thesis for the initial configurations of its scenarios.
#[test]
fn fk_reproduces_thesis_initial_positions() {
    let chain = Chain::mycobot280();
    let cases: [([f64; 6], [f64; 3], &str); 5] = [
        (
            [FRAC_PI_2, 0.0, FRAC_PI_8, 0.0, -2.443, 0.0],
            [0.0944, -0.0956, 0.3855],
            "Table 4.4",
        ),
        (
            [1.396, 0.0, FRAC_PI_8, 0.0, -FRAC_PI_2, 0.0],
            [0.0971, -0.0829, 0.3983],
            "Table 4.6",
        ),
        (
            [1.3962, 0.0, FRAC_PI_8, FRAC_PI_8, 2.2689, 0.0],
            [0.0137, -0.1124, 0.3626],
            "Table A.1",
        ),
        (
            [1.7453, -FRAC_PI_8, FRAC_PI_8, FRAC_PI_8, 2.4435, 0.0],
            [0.0407, -0.0097, 0.3844],
            "Table A.2",
        ),
        (
            [FRAC_PI_8, 0.0, FRAC_PI_8, 0.0, -2.4435, 0.0],
            [-0.0522, -0.1238, 0.3855],
            "§4.2.2 p_init",
        ),
    ];
    for (qv, want, what) in cases {
        let p = chain.fk(&q(qv)).ee_position();
        let err = (p - Vector3::from(want)).amax();
        assert!(
            err <= 1e-4,
            "{what}: FK {p:?} vs printed {want:?} (error {err:.2e} m)"
        );
    }
}

/// The URDF chain reproduces the DH product of Table 1.2: every frame, position and rotation.
#[test]
fn urdf_chain_equals_dh_chain_on_1000_configurations() {
    let chain = Chain::mycobot280();
    let mut rng = common::rng(1);
    for _ in 0..1000 {
        let qv = common::random_q(&chain, &mut rng);
        let fk = chain.fk(&qv);
        let dh = dh_frames(&MYCOBOT280_DH, &qv);
        for k in 0..=N_JOINTS {
            let m = fk.frames[k].to_homogeneous();
            let dp = (m.fixed_view::<3, 1>(0, 3) - dh[k].fixed_view::<3, 1>(0, 3)).amax();
            let dr = (m.fixed_view::<3, 3>(0, 0) - dh[k].fixed_view::<3, 3>(0, 0)).amax();
            assert!(
                dp < 1e-9 && dr < 1e-9,
                "frame {k} at {qv:?}: Δp {dp:.1e} m, ΔR {dr:.1e}"
            );
        }
    }
}

/// The geometric Jacobian equals the DH one (Algorithm 2.1 as printed) and finite differences.
#[test]
fn jacobian_equals_dh_method_and_finite_differences() {
    let chain = Chain::mycobot280();
    let mut rng = common::rng(2);
    let h = 1e-6;
    for _ in 0..200 {
        let qv = common::random_q(&chain, &mut rng);
        let fk = chain.fk(&qv);
        let j = fk.jacobian();
        assert!((j - dh_jacobian(&MYCOBOT280_DH, &qv)).amax() < 1e-12);
        for k in 0..N_JOINTS {
            let mut qp = qv;
            let mut qm = qv;
            qp[k] += h;
            qm[k] -= h;
            let (fp, fm) = (chain.fk(&qp), chain.fk(&qm));
            let dp = (fp.ee_position() - fm.ee_position()) / (2.0 * h);
            // Angular velocity from R(q+h) R(q−h)ᵀ ≈ exp(2h [ω]×).
            let dr = fp.ee().rotation * fm.ee().rotation.inverse();
            let w = small_rotation_vector(dr.matrix()) / (2.0 * h);
            let lin_err = (dp - j.fixed_view::<3, 1>(0, k)).amax();
            let ang_err = (w - j.fixed_view::<3, 1>(3, k)).amax();
            assert!(
                lin_err < 1e-6 && ang_err < 1e-6,
                "column {k}: {lin_err:.1e} {ang_err:.1e}"
            );
        }
    }
}

/// ZYZ angles round-trip through the rotation matrix, θ ∈ [0, π], and T(φ) maps ZYZ rates to ω.
#[test]
fn zyz_round_trip_and_t_matrix() {
    let mut rng = common::rng(3);
    use rand::Rng;
    let h = 1e-6;
    for _ in 0..1000 {
        let axis = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let r: Matrix3<f64> = *Rotation3::new(axis * 2.5).matrix();
        let a = zyz_from_rotation(&r);
        assert!((0.0..=std::f64::consts::PI).contains(&a.y));
        assert!((rotation_from_zyz(&a) - r).amax() < 1e-12);
        if a.y.sin().abs() < 1e-3 {
            continue;
        }
        let rate = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let rp = Rotation3::from_matrix_unchecked(rotation_from_zyz(&(a + rate * h)));
        let rm = Rotation3::from_matrix_unchecked(rotation_from_zyz(&(a - rate * h)));
        let w = small_rotation_vector((rp * rm.inverse()).matrix()) / (2.0 * h);
        assert!((w - t_zyz(&a) * rate).amax() < 1e-7);
    }
}

/// J = T_A(φ) J_A away from the ZYZ singularity, and J_A's rows are the derivatives of the ZYZ
/// pose by finite differences (with wrapped angle differences).
#[test]
fn analytical_jacobian_relations() {
    let chain = Chain::mycobot280();
    let mut rng = common::rng(4);
    let h = 1e-6;
    let mut checked = 0;
    while checked < 200 {
        let qv = common::random_q(&chain, &mut rng);
        let fk = chain.fk(&qv);
        let a = fk.ee_zyz();
        if a.y.sin().abs() < 0.05 {
            assert!(a.y.sin().abs() >= 1e-6 || fk.analytical_jacobian().is_none());
            continue;
        }
        checked += 1;
        let ja = fk.analytical_jacobian().expect("away from the singularity");
        let j = fk.jacobian();
        let mut ta = nalgebra::Matrix6::<f64>::identity();
        ta.fixed_view_mut::<3, 3>(3, 3).copy_from(&t_zyz(&a));
        assert!((ta * ja - j).amax() < 1e-10);
        assert_eq!(analytical_from_geometric(&j, &a), Some(ja));
        for k in 0..N_JOINTS {
            let mut qp = qv;
            let mut qm = qv;
            qp[k] += h;
            qm[k] -= h;
            let (xp, xm) = (chain.fk(&qp).ee_pose(), chain.fk(&qm).ee_pose());
            for r in 0..6 {
                let d = if r < 3 {
                    xp[r] - xm[r]
                } else {
                    wrap_angle(xp[r] - xm[r])
                };
                let fd = d / (2.0 * h);
                let tol = 1e-6 * (1.0 + ja[(r, k)].abs());
                assert!(
                    (fd - ja[(r, k)]).abs() < tol,
                    "J_A[{r},{k}] {} vs FD {fd}",
                    ja[(r, k)]
                );
            }
        }
    }
}

/// Point Jacobians of points rigidly attached to any body equal finite differences, and the
/// end-effector's equals the top of the geometric Jacobian.
#[test]
fn point_jacobians_equal_finite_differences() {
    let chain = Chain::mycobot280();
    let mut rng = common::rng(5);
    use rand::Rng;
    let h = 1e-6;
    for _ in 0..200 {
        let qv = common::random_q(&chain, &mut rng);
        let fk = chain.fk(&qv);
        for body in 0..=N_JOINTS {
            let local = Vector3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
            );
            let world =
                |f: &twin::robot::Fk| (f.bodies[body] * nalgebra::Point3::from(local)).coords;
            let jp = fk.point_jacobian(body, &world(&fk));
            for k in 0..N_JOINTS {
                let mut qp = qv;
                let mut qm = qv;
                qp[k] += h;
                qm[k] -= h;
                let fd = (world(&chain.fk(&qp)) - world(&chain.fk(&qm))) / (2.0 * h);
                assert!((fd - jp.column(k)).amax() < 1e-6, "body {body}, joint {k}");
            }
        }
        let je = fk.point_jacobian(N_JOINTS, &fk.ee_position());
        assert!((je - fk.jacobian().fixed_view::<3, 6>(0, 0)).amax() < 1e-15);
        // Frame origins are fixed to the body of the same index.
        for k in 0..=N_JOINTS {
            let jf = fk.frame_jacobian(k);
            for c in 0..N_JOINTS {
                let mut qp = qv;
                let mut qm = qv;
                qp[c] += h;
                qm[c] -= h;
                let fd =
                    (chain.fk(&qp).frame_origin(k) - chain.fk(&qm).frame_origin(k)) / (2.0 * h);
                assert!((fd - jf.column(c)).amax() < 1e-6, "frame {k}, joint {c}");
            }
        }
    }
}

#[test]
fn wrap_angle_maps_into_half_open_interval() {
    use std::f64::consts::PI;
    for (a, w) in [
        (0.0, 0.0),
        (PI, PI),
        (-PI, PI),
        (3.0 * PI, PI),
        (7.0, 7.0 - 2.0 * PI),
        (-7.0, -7.0 + 2.0 * PI),
    ] {
        assert!(
            (wrap_angle(a) - w).abs() < 1e-12,
            "{a} -> {}",
            wrap_angle(a)
        );
    }
}

/// `fk_into` writes the same result as `fk` into a reused buffer.
#[test]
fn fk_into_matches_fk() {
    let chain = Chain::mycobot280();
    let mut rng = common::rng(6);
    let mut buf = twin::robot::Fk::default();
    for _ in 0..10 {
        let qv = common::random_q(&chain, &mut rng);
        chain.fk_into(&qv, &mut buf);
        let f = chain.fk(&qv);
        assert_eq!(buf.frames, f.frames);
        assert_eq!(buf.bodies, f.bodies);
    }
}
