//! The feasible workspace W (Algorithm 2.2): the shipped hull is what the sampler produces, every
//! sampled end-effector position lies in it, and it is a sane body.

mod common;

use nalgebra::Vector3;
use twin::robot::workspace::{DEFAULT_WORKSPACE_DIRECTIONS, DEFAULT_WORKSPACE_STEP};
use twin::robot::{Chain, Workspace};

/// Regenerates `assets/workspace.json` from the URDF and compares (about 7 s in release).
#[test]
fn shipped_workspace_equals_a_fresh_sample() {
    let chain = Chain::mycobot280();
    let fresh = Workspace::sample(&chain, DEFAULT_WORKSPACE_STEP)
        .and_then(|w| w.simplified(DEFAULT_WORKSPACE_DIRECTIONS))
        .expect("samples");
    let shipped = Workspace::mycobot280();
    assert_eq!(fresh.samples, shipped.samples);
    assert_eq!(
        fresh.vertices.len(),
        shipped.vertices.len(),
        "regenerate with `twin workspace --out assets/workspace.json`"
    );
    for (a, b) in fresh.vertices.iter().zip(&shipped.vertices) {
        assert!((Vector3::from(*a) - Vector3::from(*b)).amax() < 1e-12);
    }
    assert!(
        shipped.max_inset_m < 0.006,
        "simplification inset {} m",
        shipped.max_inset_m
    );
}

#[test]
fn random_reachable_positions_are_in_w_up_to_the_documented_inset() {
    let chain = Chain::mycobot280();
    let ws = Workspace::mycobot280();
    let mut rng = common::rng(11);
    let mut inside = 0;
    let n = 20_000;
    for _ in 0..n {
        let p = chain.fk(&common::random_q(&chain, &mut rng)).ee_position();
        // W is the hull of grid samples, simplified: reachable points between grid nodes may lie
        // a few millimetres outside, never more than the grid's chord error plus the inset.
        assert!(
            ws.margin(&p) > -0.012,
            "{p:?} is {} m outside W",
            -ws.margin(&p)
        );
        inside += ws.contains(&p, 0.0) as usize;
    }
    assert!(inside as f64 > 0.97 * n as f64, "{inside} of {n} inside");
    for v in &ws.vertices {
        assert!(
            ws.margin(&Vector3::from(*v)) > -1e-9,
            "hull vertices satisfy every face"
        );
    }
    // The base origin and the initial positions of the thesis are inside, far points are not.
    assert!(ws.contains(&Vector3::new(0.0944, -0.0956, 0.3855), 0.0));
    assert!(!ws.contains(&Vector3::new(0.5, 0.0, 0.2), 0.0));
    assert!(!ws.contains(&Vector3::new(0.0, 0.0, 0.6), 0.0));
}

#[test]
fn sampler_rejects_bad_steps() {
    let chain = Chain::mycobot280();
    for s in [0.0, -0.1, f64::NAN, 4.0] {
        assert!(Workspace::sample(&chain, s).is_err(), "step {s}");
    }
}
