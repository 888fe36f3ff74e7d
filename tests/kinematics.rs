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
        assert_eq!(dh.len(), N_JOINTS + 1);
        for (k, (frame, d)) in fk.frames.iter().zip(dh.iter()).enumerate() {
            let m = frame.to_homogeneous();
            let dp = (m.fixed_view::<3, 1>(0, 3) - d.fixed_view::<3, 1>(0, 3)).amax();
            let dr = (m.fixed_view::<3, 3>(0, 0) - d.fixed_view::<3, 3>(0, 0)).amax();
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

/// Rz(a) Ry(t) Rz(b) from nalgebra's axis-angle rotations (independent of `rotation_from_zyz`).
fn rz_ry_rz(a: f64, t: f64, b: f64) -> Matrix3<f64> {
    let rz = |x: f64| Rotation3::from_axis_angle(&Vector3::z_axis(), x);
    let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), t);
    *(rz(a) * ry * rz(b)).matrix()
}

/// Checks the convention of `zyz_from_rotation` at θ = 0 or π on `r`: θ exact, ψ = 0, and the
/// three angles rebuild `r` to `tol`. Returns φ.
fn check_singular(r: &Matrix3<f64>, theta: f64, tol: f64, what: &str) -> f64 {
    let z = zyz_from_rotation(r);
    assert_eq!(z.y, theta, "{what}: θ");
    assert_eq!(z.z, 0.0, "{what}: ψ");
    assert!(z.x.abs() <= std::f64::consts::PI, "{what}: φ {}", z.x);
    let err = (rotation_from_zyz(&z) - r).amax();
    assert!(err < tol, "{what}: rebuild error {err:e}");
    z.x
}

/// Eq. 2.10 as printed: the arithmetic away from the singularity, which must stay bit-identical.
fn zyz_eq_2_10(r: &Matrix3<f64>) -> Vector3<f64> {
    let (r13, r23, r33, r31, r32) = (r[(0, 2)], r[(1, 2)], r[(2, 2)], r[(2, 0)], r[(2, 1)]);
    Vector3::new(
        r23.atan2(r13),
        (r13 * r13 + r23 * r23).sqrt().atan2(r33),
        r32.atan2(-r31),
    )
}

/// Rz(a) Ry(0) Rz(b) = Rz(a + b) and Rz(a) Ry(π) Rz(b) = Rz(a − b) Ry(π): the convention gives
/// ψ = 0 and φ = a + b or a − b, and the angles rebuild the rotation to 1e-12, also within
/// 1e-13 of the singularity.
#[test]
fn zyz_at_the_singularity_on_synthetic_rotations() {
    use std::f64::consts::PI;
    let n = 48;
    for i in 0..=n {
        for j in 0..=n {
            let a = -PI + 2.0 * PI * i as f64 / n as f64;
            let b = -PI + 2.0 * PI * j as f64 / n as f64;
            for (t, theta, phi) in [
                (0.0, 0.0, a + b),
                (1e-13, 0.0, a + b),
                (PI, PI, a - b),
                (PI - 1e-13, PI, a - b),
            ] {
                let what = format!("Rz({a}) Ry({t}) Rz({b})");
                for r in [rz_ry_rz(a, t, b), rotation_from_zyz(&Vector3::new(a, t, b))] {
                    let got = check_singular(&r, theta, 1e-12, &what);
                    assert!(wrap_angle(got - phi).abs() < 1e-12, "{what}: φ {got}");
                }
            }
        }
    }
}

/// The MyCobot280's tool axis z6 = z5 is vertical when z4 is horizontal (q2 + q3 + q4 = ±π/2)
/// and joint 5 is at 0: θ = 0 (tool up) for +π/2, θ = π (tool down) for −π/2. Eq. 2.10 rebuilt
/// these from noise with errors up to 2; the convention rebuilds them to 1e-12, also with joint
/// 5 at ±1e-13 rad from the singular value.
#[test]
fn zyz_at_the_singularity_of_the_mycobot280() {
    use std::f64::consts::PI;
    let chain = Chain::mycobot280();
    let mut checked = [0; 2];
    for i in 0..=20 {
        for j in 0..=8 {
            let q1 = -2.7 + 5.4 * i as f64 / 20.0;
            let q2 = -1.2 + 2.4 * j as f64 / 8.0;
            let q3 = 0.6 - 0.7 * q2;
            let q6 = -2.9 + 0.29 * ((i + j) % 21) as f64;
            for (k, (sum, theta)) in [(FRAC_PI_2, 0.0), (-FRAC_PI_2, PI)].into_iter().enumerate() {
                for q5 in [0.0, 1e-13, -1e-13] {
                    let qv = [q1, q2, q3, sum - q2 - q3, q5, q6];
                    if chain.check_configuration(&qv).is_err() {
                        continue;
                    }
                    let fk = chain.fk(&q(qv));
                    let r = fk.ee().rotation.matrix();
                    let sin_theta = r[(0, 2)].hypot(r[(1, 2)]);
                    assert!(sin_theta < 1e-12, "{qv:?}: |sin θ| = {sin_theta:e}");
                    check_singular(r, theta, 1e-12, &format!("q = {qv:?}"));
                    assert_eq!(fk.ee_zyz(), zyz_from_rotation(r));
                    checked[k] += 1;
                }
            }
        }
    }
    assert!(checked[0] > 100 && checked[1] > 100, "{checked:?}");
}

/// Away from the singularity the angles are eq. 2.10's, bit for bit, and random rotations
/// round-trip: the angles come back and rebuild the rotation to 1e-12.
#[test]
fn zyz_away_from_the_singularity_is_eq_2_10() {
    use rand::Rng;
    use std::f64::consts::PI;
    let mut rng = common::rng(17);
    for _ in 0..20000 {
        let a = Vector3::new(
            rng.random_range(-PI..PI),
            rng.random_range(1e-3..PI - 1e-3),
            rng.random_range(-PI..PI),
        );
        for r in [rotation_from_zyz(&a), rz_ry_rz(a.x, a.y, a.z)] {
            let z = zyz_from_rotation(&r);
            let want = zyz_eq_2_10(&r);
            assert_eq!(z.map(f64::to_bits), want.map(f64::to_bits), "{a:?}");
            assert!((rotation_from_zyz(&z) - r).amax() < 1e-12, "{a:?}");
            let d = z - a;
            assert!(
                wrap_angle(d.x).abs() < 1e-9 && d.y.abs() < 1e-9 && wrap_angle(d.z).abs() < 1e-9,
                "{a:?} -> {z:?}"
            );
        }
    }
    // And along the MyCobot280's random configurations (the closed loop's inputs).
    let chain = Chain::mycobot280();
    for _ in 0..20000 {
        let qv = common::random_q(&chain, &mut rng);
        let r = *chain.fk(&qv).ee().rotation.matrix();
        let z = zyz_from_rotation(&r);
        assert_eq!(z.map(f64::to_bits), zyz_eq_2_10(&r).map(f64::to_bits));
        assert!((rotation_from_zyz(&z) - r).amax() < 1e-9, "{qv:?}");
    }
}
