//! The URDF loader: our own arm, a vendor-style fixture (fixed joints, multi-angle rpy, xacro
//! leftovers, velocity="0", meshes, side branches) and malformed input.

mod common;

use twin::robot::dh::{dh_frames, MYCOBOT280_DH};
use twin::robot::{urdf, Chain, Shape, N_JOINTS};
use twin::Error;

#[test]
fn project_urdf_has_limits_geometry_and_realistic_masses() {
    let chain = Chain::mycobot280();
    let (lo, hi) = chain.position_limits();
    let want = [2.7053, 2.7925, 2.7925, 2.7925, 2.7925, 2.9671];
    for k in 0..N_JOINTS {
        assert!((hi[k] - want[k]).abs() < 1e-12 && (lo[k] + want[k]).abs() < 1e-12);
        let l = &chain.joints[k].limits;
        // Table 1.1 and the URDF write 3.1416 rad/s, not π.
        #[allow(clippy::approx_constant)]
        let printed = 3.1416;
        assert_eq!(l.velocity, Some(printed));
        assert!(l.effort.unwrap() >= 1.0, "joint {} effort", k + 1);
    }
    assert!(
        chain.joints[1].limits.effort.unwrap() > 1.3 * 1.5,
        "joint 2 must hold the arm"
    );
    let mut total = 0.0;
    for (i, b) in chain.bodies.iter().enumerate() {
        assert!(
            !b.collisions.is_empty() && !b.visuals.is_empty(),
            "body {i} has geometry"
        );
        for c in &b.collisions {
            assert!(!matches!(c.shape, Shape::Mesh { .. }), "primitives only");
        }
        let m = b.inertial.as_ref().expect("every body has an inertial");
        let ev = m.inertia.symmetric_eigenvalues();
        assert!(
            ev.iter().all(|&e| e > 0.0),
            "body {i}: inertia positive definite"
        );
        let (a, b2, c) = (ev[0], ev[1], ev[2]);
        assert!(
            a + b2 >= c && a + c >= b2 && b2 + c >= a,
            "body {i}: triangle inequality"
        );
        total += m.mass;
    }
    assert!((0.8..=0.9).contains(&total), "total mass {total} kg");
    assert_eq!(chain.ee_link, "ee_link");
}

/// The vendor-style fixture loads, its FK equals the DH table, and its quirks are read right.
#[test]
fn vendor_style_urdf_loads_and_gives_its_own_fk() {
    let chain = urdf::load_file(&common::fixture("vendor_style.urdf")).expect("loads");
    assert_eq!(chain.ee_link, "tool");
    assert!(
        chain.joints.iter().all(|j| j.limits.velocity.is_none()),
        "velocity=0 is unspecified"
    );
    // Fixed base joint and the side branch (camera on link j3, the body joint 2 moves) merged.
    assert_eq!(chain.bodies[0].merged, vec!["j1".to_string()]);
    assert!(chain.bodies[2].merged.contains(&"camera".to_string()));
    assert!(chain.bodies[6].merged.contains(&"tool".to_string()));
    assert!(matches!(
        chain.bodies[0].collisions[0].shape,
        Shape::Mesh { .. }
    ));
    assert_eq!(chain.bodies[0].visuals[0].rgba, Some([0.5, 0.5, 0.5, 1.0]));
    let inl = chain.bodies[6].inertial.as_ref().unwrap();
    assert!((inl.mass - 0.05).abs() < 1e-15 && (inl.com.z - 0.01).abs() < 1e-15);
    assert!(
        (inl.inertia.trace() - 6e-5).abs() < 1e-15,
        "rotation keeps the trace"
    );
    let mut rng = common::rng(7);
    for _ in 0..1000 {
        let q = common::random_q(&chain, &mut rng);
        let ee = chain.fk(&q).ee().to_homogeneous();
        let dh = dh_frames(&MYCOBOT280_DH, &q)[N_JOINTS];
        assert!(
            (ee - dh).amax() < 1e-9,
            "vendor-style FK differs from DH at {q:?}"
        );
    }
}

fn load(text: &str) -> Result<Chain, Error> {
    urdf::load_str(text, "test.urdf")
}

/// A minimal serial arm with `n` revolute joints, optionally with one joint's XML replaced.
fn arm(n: usize, patch: Option<(usize, &str)>) -> String {
    let mut s = String::from("<robot name=\"t\"><link name=\"l0\"/>");
    for i in 1..=n {
        s += &format!("<link name=\"l{i}\"/>");
        let j = match patch {
            Some((k, text)) if k == i => text.to_string(),
            _ => format!(
                "<joint name=\"j{i}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{i}\"/>\
                 <origin xyz=\"0 0 0.1\" rpy=\"0 0.5 0\"/><axis xyz=\"0 0 1\"/>\
                 <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>",
                i - 1
            ),
        };
        s += &j;
    }
    s + "</robot>"
}

fn message(r: Result<Chain, Error>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_minimal_six_joint_arm_loads() {
    let c = load(&arm(6, None)).expect("loads");
    assert_eq!(c.ee_link, "l6");
}

#[test]
fn bad_urdfs_get_errors_that_name_the_problem() {
    let cases: Vec<(String, &str)> = vec![
        ("<robot name=\"x\"><link name=\"a\"></robot>".into(), "malformed URDF"),
        ("not xml at all".into(), "malformed URDF"),
        (arm(5, None), "5 revolute joints"),
        (arm(7, None), "more than 6 revolute joints"),
        (
            arm(6, Some((3, "<joint name=\"p\" type=\"prismatic\"><parent link=\"l2\"/><child link=\"l3\"/>\
                <axis xyz=\"0 0 1\"/><limit lower=\"0\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>"))),
            "5 revolute joints",
        ),
        (
            arm(6, Some((2, "<joint name=\"j2\" type=\"revolute\"><parent link=\"nowhere\"/><child link=\"l2\"/>\
                <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>"))),
            "unknown link 'nowhere'",
        ),
        (
            arm(6, Some((4, "<joint name=\"j4\" type=\"revolute\"><parent link=\"l3\"/><child link=\"l4\"/>\
                <origin xyz=\"0 nan 0\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>"))),
            "joint 'j4': origin has a non-finite number",
        ),
        (
            arm(6, Some((4, "<joint name=\"j4\" type=\"revolute\"><parent link=\"l3\"/><child link=\"l4\"/>\
                <axis xyz=\"0 0 1\"/><limit lower=\"1\" upper=\"-1\" effort=\"1\" velocity=\"1\"/></joint>"))),
            "lower limit 1 is above upper limit -1",
        ),
        (
            arm(6, Some((5, "<joint name=\"j5\" type=\"revolute\"><parent link=\"l4\"/><child link=\"l5\"/>\
                <axis xyz=\"0 0 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>"))),
            "joint 'j5': axis",
        ),
        (
            arm(6, None).replace("<link name=\"l2\"/>", "<link name=\"l2\"><collision><geometry><box size=\"0.1 -0.2 0.1\"/></geometry></collision></link>"),
            "link 'l2': collision: box size y -0.2 must be a positive number",
        ),
        (arm(6, None).replace("<link name=\"l0\"/>", "<link name=\"l0\"/><link name=\"stray\"/>"), "2 root links"),
    ];
    for (text, want) in cases {
        let m = message(load(&text));
        assert!(m.contains(want), "expected '{want}' in: {m}");
    }
}

#[test]
fn missing_file_is_an_io_error_naming_the_path() {
    let e = urdf::load_file(std::path::Path::new("/no/such/arm.urdf")).unwrap_err();
    assert!(matches!(e, Error::Io { .. }));
    assert!(e.to_string().contains("/no/such/arm.urdf"));
    assert_eq!(e.exit_code(), 2);
}

#[test]
fn joint_values_are_checked() {
    let c = Chain::mycobot280();
    assert!(c.check_configuration(&[0.0; 6]).is_ok());
    let m = c
        .check_configuration(&[0.0, 0.0, 0.0, 0.0, f64::NAN, 0.0])
        .unwrap_err()
        .to_string();
    assert!(
        m.contains("joint 5") && m.contains("not a finite number"),
        "{m}"
    );
    let m = c
        .check_configuration(&[2.8, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap_err()
        .to_string();
    assert!(
        m.contains("joint 1") && m.contains("outside the limits"),
        "{m}"
    );
    assert!(c.check_configuration(&[0.0; 5]).is_err());
}
