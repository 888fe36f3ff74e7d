//! The world model in the closed loop: unknown space is not free.

use twin::robot::Chain;
use twin::sim::{run, RunConfig};
use twin::world::Scenario;

/// Largest end-effector displacement from p_init over a run of `circle` (no obstacles; the
/// target 0.2 m away) with a LiDAR that sees only `range` around the end effector.
fn excursion(range: f64, map: bool) -> (f64, twin::sim::RunSummary) {
    let sc = Scenario::resolve("circle").expect("built-in");
    let mut cfg = RunConfig::default();
    cfg.lidar.range = range;
    cfg.map.enabled = map;
    cfg.time_limit = Some(6.0);
    let r = run(&sc, None, &cfg, &mut |_| true).expect("runs");
    let chain = Chain::mycobot280();
    let far = r
        .rows
        .iter()
        .map(|row| (chain.fk(&row.q).ee_position() - sc.p_init).norm())
        .fold(0.0, f64::max);
    (far, r.summary)
}

/// A LiDAR blind beyond 3 cm: all the arm knows free is the prior (5 cm around its bodies at
/// q_init) and the few centimetres its rays carve. Driven toward a target 0.2 m away, the end
/// effector stops at the boundary of that space, in the physics plant; without the world model
/// (unknown taken as free) it drives to the target.
#[test]
fn a_body_driven_toward_unknown_space_stops_at_its_boundary() {
    let sc = Scenario::resolve("circle").expect("built-in");
    assert!((sc.target - sc.p_init).norm() > 0.15);
    let (far, s) = excursion(0.03, true);
    assert!(
        far < sc.prior_margin + 0.02,
        "went {far:.3} m into unknown space"
    );
    assert!(!s.reached_target);
    assert_eq!(s.collisions, 0);
    let (far_blind, _) = excursion(0.03, false);
    assert!(
        far_blind > 0.15,
        "without the map the arm drove only {far_blind:.3} m"
    );
    eprintln!("excursion with the map {far:.4} m, without {far_blind:.4} m");
}

/// The held-out scene `scenarios/heldout/NAME.toml`.
fn heldout(name: &str) -> Scenario {
    let path = format!(
        "{}/scenarios/heldout/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    Scenario::resolve(&path).expect("held-out scene")
}

/// Every held-out scene loads, with its random obstacles for a few seeds (each states the
/// free space it guarantees around the arm at q_init when that is less than the default).
#[test]
fn the_held_out_scenes_load() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/heldout");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).expect("scenarios/heldout") {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let sc = Scenario::resolve(path.to_str().unwrap())
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            for seed in 0..5 {
                sc.instantiate(Some(seed))
                    .unwrap_or_else(|e| panic!("{} seed {seed}: {e}", path.display()));
            }
            n += 1;
        }
    }
    assert_eq!(n, 5);
}

/// `heldout/unseen_swing`: a post in the wrist LiDAR's blind cone beside the base, 1.15 cm from
/// the arm at q_init, where joint 2 tilts the upper arm down on its way to the target. Taking
/// the unseen space for free, the default return memory drives link 2 onto the post (46
/// contact steps, first at 2.8 s, before any ray has seen it). With the world model the upper
/// arm may enter only space observed free (or the scene's 1 cm prior): it never touches the
/// post or itself, and keeps 5 mm from both. Whether it then also gets to the target is not
/// this mechanism's to promise: over 20 runs perturbed by 1 µm of range noise, 9 reach it and
/// return home (3 before the relaxation took two solves, which this run's own success hid);
/// the others end stuck or out of time, without contact (issue 19, docs/experiments.md).
#[test]
fn the_upper_arm_does_not_swing_into_an_unseen_post() {
    let sc = heldout("unseen_swing");
    let mut cfg = RunConfig::default();
    cfg.map.enabled = true;
    let s = run(&sc, None, &cfg, &mut |_| true).expect("runs").summary;
    assert_eq!((s.collisions, s.self_collisions), (0, 0), "{:?}", s.failure);
    assert!(s.min_clearance_m > 0.005, "{}", s.min_clearance_m);
    assert!(s.min_self_clearance_m > 0.005, "{}", s.min_self_clearance_m);
}

/// `heldout/crossing` seed 942 with the world model (and its 64 seed postures): every joint stood
/// still from 21.8 s while the 5 cm/s sphere closed on the forearm, 99 contact steps from 22.7 s.
/// The QP was infeasible with the boundary of unknown space lifted for the mover, the lift was
/// undone, and the relaxation braked the arm in the mover's way. Kept lifted under the
/// relaxation, the boundary lets the arm out of the way.
#[test]
fn a_mover_squeezing_a_body_against_unknown_space_does_not_find_it_braked() {
    let sc = heldout("crossing");
    let mut cfg = RunConfig::default();
    cfg.map.enabled = true;
    cfg.planner.reconfigure_seeds = 64;
    let s = run(&sc, Some(942), &cfg, &mut |_| true)
        .expect("runs")
        .summary;
    assert_eq!((s.collisions, s.self_collisions), (0, 0), "{:?}", s.failure);
    assert!(s.success, "{:?}", s.failure);
}

/// Regression (routes through unknown space, issue 18): with the world model, `cluttered`'s
/// default run (seed 1) ended stuck 0.398 m from the target. Its route searches found routes
/// through space the map had never seen, the dampers held the links off the boundary of unknown
/// space, and each route was given up as off its path (0.08–0.31 rad behind) within half a
/// second, eleven times. A route through seen space now comes first (every link kept from
/// that boundary by the dampers' own security distance, over the whole map): the target is
/// reached and the arm comes home without contact, in fewer segments than with the return
/// memory (9 against 29).
#[test]
fn routes_keep_out_of_unknown_space_and_are_followed_to_the_target() {
    let sc = Scenario::resolve("cluttered").expect("built-in");
    let mut cfg = RunConfig::default();
    cfg.map.enabled = true;
    cfg.planner.reconfigure_seeds = 64;
    let r = run(&sc, None, &cfg, &mut |_| true).expect("runs");
    let s = &r.summary;
    assert!(s.success, "{:?}", s.failure);
    assert_eq!((s.collisions, s.self_collisions), (0, 0));
    assert!(s.min_clearance_m > 0.005, "{}", s.min_clearance_m);
    // The target is reached on a route (the plan in force then is a reconfiguration), not by
    // local segments after routes given up off their paths.
    let t = s.time_to_target_s.expect("reached");
    let at_target = r
        .plans
        .iter()
        .rev()
        .find(|p| p.segment.t0 <= t + 1e-9)
        .expect("a plan before the target");
    assert!(at_target.reconfiguration, "reached on a local segment");
}
