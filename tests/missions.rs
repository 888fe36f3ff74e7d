//! Missions to the end (issue "Every solvable scene"): a target near a surface is reached
//! without contact, and the summaries and the validate report carry the mission times.

use twin::sim::validate::validate;
use twin::sim::{run, RunConfig};
use twin::world::Scenario;

fn fixture(name: &str) -> Scenario {
    let path = format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"));
    Scenario::resolve(&path).expect("fixture")
}

/// The summary of `sc` run once with its own seed and `config`.
fn summary(sc: &Scenario, config: &RunConfig) -> twin::sim::RunSummary {
    run(sc, None, config, &mut |_| true).unwrap().summary
}

/// No arm body touched an obstacle, the ground or another body, and none came within 5 mm.
fn assert_no_contact(s: &twin::sim::RunSummary) {
    assert_eq!((s.collisions, s.self_collisions), (0, 0));
    assert!(s.min_clearance_m > 0.005, "{}", s.min_clearance_m);
}

/// Regression (hovering near a surface): a target 3 cm above the ground. The final approach
/// held the wrist and end effector 5 cm (d_s + body margin) from the ground's returns, 1.7 cm
/// short of the target, until the stuck clock ended the run; the approach links now keep the
/// target's own distance to the ground less 5 mm, never less than 4 cm, and the other links
/// theirs.
#[test]
fn a_target_3_cm_above_the_ground_is_reached_without_contact() {
    let sc = fixture("near_surface.toml");
    let s = &summary(&sc, &RunConfig::default());
    assert!(s.success, "{:?}", s.failure);
    assert_no_contact(s);
    // The mission times: the target first, then the way home, within the run.
    let (a, b) = (s.time_to_target_s.unwrap(), s.time_to_home_s.unwrap());
    assert!(
        a > 0.0 && b > 0.0 && a + b <= s.sim_time_s + 1e-9,
        "{a} {b} {}",
        s.sim_time_s
    );
}

/// The floor of the approach: 2 cm above the ground the wrist would come within the body
/// margin of it (it touched the ground, −0.3 mm, with no floor); the run may hover short, but
/// never touches.
#[test]
fn a_target_2_cm_above_the_ground_is_never_touched_for() {
    let text = std::fs::read_to_string(format!(
        "{}/tests/fixtures/near_surface.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
    .replace(
        "target = [0.0, -0.22, -0.02]",
        "target = [0.0, -0.22, -0.03]",
    );
    let sc = Scenario::from_toml(&text, "near_surface_2cm").unwrap();
    let s = &summary(&sc, &RunConfig::default());
    assert_eq!((s.collisions, s.self_collisions), (0, 0), "{:?}", s.failure);
    assert!(s.min_clearance_m > 0.005, "{}", s.min_clearance_m);
}

/// The validate report's mission times: mean and p90 over the runs that have them, and the
/// runs' own times, which agree with the summaries.
#[test]
fn validate_reports_the_mission_times() {
    let sc = Scenario::resolve("circle").unwrap();
    let cfg = RunConfig::default();
    let rep = validate(&sc, 0..3, &cfg, 1, &|_, _| {}).unwrap();
    assert_eq!(rep.time_to_target.runs, rep.reached);
    assert_eq!(rep.time_to_home.runs, rep.returned);
    let own: Vec<f64> = (0..3)
        .map(|seed| {
            run(&sc, Some(seed), &cfg, &mut |_| true)
                .unwrap()
                .summary
                .time_to_target_s
                .unwrap()
        })
        .collect();
    assert_eq!(rep.time_to_target.times_s, own);
    let mean = own.iter().sum::<f64>() / 3.0;
    assert!((rep.time_to_target.mean_s - mean).abs() < 1e-12);
    let max = own.iter().copied().fold(f64::MIN, f64::max);
    assert_eq!(rep.time_to_target.p90_s, max);
}

/// Regression (out of time on the way home): `cluttered` seed 1023 drove its reconfiguration
/// routes leg by leg, each a rest-to-rest minimum-jerk motion, reached the target late and ran
/// out of time 0.28 m from home. Followed as one timed path per route (the same peak speed at
/// every joint origin), it reaches the target at 39.1 s and is home 11.9 s later.
#[test]
fn routes_followed_without_stops_bring_a_late_target_home_in_time() {
    let sc = Scenario::resolve("cluttered").unwrap();
    let r = run(&sc, Some(1023), &RunConfig::default(), &mut |_| true).unwrap();
    let s = &r.summary;
    assert!(s.success, "{:?}", s.failure);
    assert_eq!(
        (s.collisions, s.self_collisions, s.limit_violations),
        (0, 0, 0)
    );
    // Routes were followed over several half-second plans, and each counts once.
    assert!(r.plans.iter().any(|p| p.reconfiguration && p.continuation));
    assert_eq!(
        s.segments,
        r.plans.iter().filter(|p| !p.continuation).count()
    );
    let home = s.time_to_target_s.unwrap() + s.time_to_home_s.unwrap();
    assert!(home < 60.0, "{home}");
}

/// Regression (out of time on the way home): `cluttered` seed 174 reached the target at 36.4 s
/// and, planning home locally, ran out of time 0.21 m from home. The way home now comes first:
/// the configurations driven, loops cut out and shortened where the route checks allow, from
/// the moment the target is reached. Home 4.0 s later.
#[test]
fn the_way_the_arm_came_brings_a_late_target_home_in_time() {
    let sc = Scenario::resolve("cluttered").unwrap();
    let r = run(&sc, Some(174), &RunConfig::default(), &mut |_| true).unwrap();
    let s = &r.summary;
    assert!(s.success, "{:?}", s.failure);
    assert_no_contact(s);
    let reached = s.time_to_target_s.unwrap();
    // The first plan after the target is the way home, driven as a joint path.
    let first_home = r
        .plans
        .iter()
        .find(|p| p.segment.t0 >= reached - 1e-9)
        .unwrap();
    assert!(first_home.reconfiguration);
    assert!(s.time_to_home_s.unwrap() < 8.0, "{:?}", s.time_to_home_s);
}

/// Regression (stuck on the way home): `cluttered` seed 191 reached the target and then made
/// no progress towards home for 20 s, the local planner stalled among the obstacles. It drives
/// the way it came instead, and is home 10–15 s after the target, blocked ahead and started
/// again more than once on the way as returns come into view. No contact over the run, and 5 mm
/// of clearance on the way home (the way out's closest pass is the perception's, not this
/// mechanism's: 13.3 mm at 651c315, 1.7 mm since the relaxation's rounding changed).
#[test]
fn a_way_home_blocked_by_returns_seen_on_it_is_started_again() {
    let sc = Scenario::resolve("cluttered").unwrap();
    let r = run(&sc, Some(191), &RunConfig::default(), &mut |_| true).unwrap();
    let s = &r.summary;
    assert!(s.success, "{:?}", s.failure);
    assert_eq!((s.collisions, s.self_collisions), (0, 0));
    let reached = s.time_to_target_s.unwrap();
    let home_clearance = r
        .rows
        .iter()
        .filter(|row| row.t >= reached)
        .map(|row| row.clearance_m)
        .fold(f64::INFINITY, f64::min);
    assert!(home_clearance > 0.005, "{home_clearance}");
    let home_paths = r
        .plans
        .iter()
        .filter(|p| p.segment.t0 >= reached - 1e-9 && p.reconfiguration && !p.continuation)
        .count();
    assert!(home_paths >= 2, "{home_paths}");
}

/// Regression (an unsolvable scene ended as a time-out or stuck like any other failure): the
/// target 2 cm above a box top is walled in for the final approach (no return may lie within
/// 3 cm of it). The run ends early as unreachable, well before the stuck clock (20 s), without
/// contact, and says why.
#[test]
fn a_walled_in_target_ends_early_as_unreachable() {
    let sc = fixture("walled_in.toml");
    let s = &summary(&sc, &RunConfig::default());
    assert!(!s.success && !s.reached_target);
    let why = s.failure.as_deref().unwrap_or("");
    assert!(
        why.starts_with("unreachable: the target lies 0.02"),
        "{why}"
    );
    assert!(s.sim_time_s < 15.0, "{}", s.sim_time_s);
    assert_no_contact(s);
    // The thesis preset (no body margin) has no such verdict.
    let thesis = RunConfig::preset(twin::sim::config::Preset::Thesis);
    let why = summary(&sc, &thesis).failure.unwrap_or_default();
    assert!(!why.starts_with("unreachable"), "{why}");
}

/// Regression (stuck before the target): a target 4 cm above the ground among obstacles, where
/// no posture at the target keeps a route's clearance. The local planner stalled and the route
/// search found nothing (stuck 0.30 m short); a route to a staging point above the target, then
/// the final approach near the surface, reaches it and comes home without contact.
#[test]
fn a_target_near_the_ground_among_obstacles_is_reached_through_a_staging_point() {
    let sc = fixture("stuck_near_ground.toml");
    let s = &summary(&sc, &RunConfig::default());
    assert!(s.success, "{:?}", s.failure);
    assert_no_contact(s);
}
