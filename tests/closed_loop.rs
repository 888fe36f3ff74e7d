//! The closed loop end to end (Fig. 3.14): scenarios run in the physics plant and are judged by
//! the collision truth; runs repeat exactly; the CLI writes what docs/reference.md promises.

mod common;
use common::twin;

use twin::sim::validate::{parse_seeds, parse_shard, shard};
use twin::sim::{run, PlantKind, RunConfig};
use twin::world::Scenario;

fn run_ok(name: &str, seed: Option<u64>, plant: PlantKind) -> twin::sim::RunResult {
    let sc = Scenario::resolve(name).expect("built-in");
    let cfg = RunConfig {
        plant,
        ..RunConfig::default()
    };
    run(&sc, seed, &cfg, &mut |_| true).expect("runs")
}

/// Scenarios that the default configuration completes in the physics plant: target reached,
/// home reached, the truth saw no contact with obstacles, ground or itself, and no joint left
/// its limits. `table` and `cluttered` at their own seeds (more `cluttered` seeds are checked
/// as a batch below), and `dynamic`, whose box the motion detection sees move in.
#[test]
fn scenarios_reach_and_return_without_true_collisions() {
    for (name, seed) in [
        ("circle", None),
        ("test2", None),
        ("test1", None),
        ("sphere", None),
        ("table", None),
        ("cluttered", None),
        ("dynamic", None),
    ] {
        let r = run_ok(name, seed, PlantKind::Physics);
        let s = &r.summary;
        assert!(
            s.reached_target && s.returned_home,
            "{name}: {:?}",
            s.failure
        );
        assert_eq!(s.collisions, 0, "{name}: {:?}", s.failure);
        assert_eq!(s.self_collisions, 0, "{name}");
        assert_eq!(
            s.limit_violations, 0,
            "{name}: joint limits left by more than 1 %"
        );
        assert!(
            s.min_clearance_m > 0.0,
            "{name}: min clearance {}",
            s.min_clearance_m
        );
        assert!(s.success, "{name}: {:?}", s.failure);
        assert!(s.segments >= 1 && !r.rows.is_empty());
    }
}

/// A wrist LiDAR whose rays stop at the arm (`lidar.self_occlusion`), with the default return
/// memory: perception's self-filter keeps the arm's own returns out of the clusters, so
/// `cluttered` and `test2` complete without contact. Before the filter ran without the world
/// model, the arm took its own body for an obstacle and stood still: stuck 0.457 m and 0.284 m
/// from the targets after 20 s.
#[test]
fn a_self_occluded_wrist_lidar_does_not_hold_the_arm_off_itself() {
    for name in ["cluttered", "test2"] {
        let sc = Scenario::resolve(name).expect("built-in");
        let mut cfg = RunConfig::default();
        cfg.set_pair("lidar.self_occlusion=true").unwrap();
        let r = run(&sc, None, &cfg, &mut |_| true).expect("runs");
        let s = &r.summary;
        assert!(s.success, "{name}: {:?}", s.failure);
        assert_eq!((s.collisions, s.self_collisions), (0, 0), "{name}");
        assert!(s.min_clearance_m > 0.005, "{name}: {}", s.min_clearance_m);
    }
}

/// Range noise drove `table` seeds 1003 and 1004 into folded postures where the flange's second
/// primitive, not the pair of primitives the self-collision damper watched, closed on link 1:
/// 214 and 101 self-contact steps and 31 and 25 steps past a joint limit, with the dampers watching one
/// primitive pair per body pair. With a witness per primitive pair: none.
#[test]
fn noisy_table_runs_keep_every_primitive_pair_apart() {
    for seed in [1003, 1004] {
        noisy_table_run_keeps_apart(seed, &["lidar.noise=0.005"], 0.005);
    }
}

/// `table` run `seed` with the settings `sets`: no contact of any kind, no limit violation,
/// and at least `self_clearance` [m] between the arm's own bodies.
fn noisy_table_run_keeps_apart(seed: u64, sets: &[&str], self_clearance: f64) {
    let sc = Scenario::resolve("table").expect("built-in");
    let mut cfg = RunConfig::default();
    for set in sets {
        cfg.set_pair(set).unwrap();
    }
    let s = run(&sc, Some(seed), &cfg, &mut |_| true)
        .expect("runs")
        .summary;
    assert_eq!(
        (s.collisions, s.self_collisions, s.limit_violations),
        (0, 0, 0),
        "seed {seed}: {:?}",
        s.failure
    );
    assert!(
        s.min_self_clearance_m > self_clearance,
        "seed {seed}: {}",
        s.min_self_clearance_m
    );
}

/// `table` seed 1106 with range noise and dropout: the folded arm swept the flange past link 1
/// at about 0.5 m/s, 7.6 mm apart, and touched it (4 self-contact steps, −0.17 mm, and a step
/// past a joint limit). The witness points of the pair, fixed to their bodies, slid apart
/// sideways, and one step ahead their distance read as separation. Measured along the pair's
/// normal held from the measured posture at the first predicted step, the approach shows:
/// no contact, and 13.6 mm kept.
#[test]
fn a_flange_sliding_past_link_1_does_not_touch_it() {
    noisy_table_run_keeps_apart(1106, &["lidar.noise=0.005", "lidar.dropout=0.1"], 0.01);
}

/// Same scenario, seed and flags give the same summary (timings aside) and trajectory.
#[test]
fn runs_repeat_exactly() {
    for plant in [PlantKind::Ideal, PlantKind::Physics] {
        let a = run_ok("test2", None, plant);
        let b = run_ok("test2", None, plant);
        assert_eq!(
            a.summary.deterministic_json(),
            b.summary.deterministic_json()
        );
        assert_eq!(a.rows.len(), b.rows.len());
        for (x, y) in a.rows.iter().zip(&b.rows) {
            assert_eq!(x.q, y.q);
            assert_eq!(x.ee, y.ee);
        }
    }
}

/// The evaluator records each step's truth at the start of the next one, beside the scan: every
/// trajectory row still carries the clearances of its own step, the last one included.
#[test]
fn every_row_carries_the_truth_of_its_step() {
    let r = run_ok("sphere", None, PlantKind::Physics);
    assert_eq!(r.rows.len(), r.truth_steps.len());
    for (row, step) in r.rows.iter().zip(&r.truth_steps) {
        assert!(row.clearance_m.is_finite() && row.self_clearance_m.is_finite());
        assert_eq!(row.clearance_m, step.clearance, "t = {}", row.t);
        assert_eq!(row.self_clearance_m, step.self_clearance, "t = {}", row.t);
    }
}

#[test]
fn seed_ranges_and_shards() {
    assert_eq!(parse_seeds("0..100").unwrap(), 0..100);
    assert!(
        parse_seeds("5..5").is_err() && parse_seeds("a..b").is_err() && parse_seeds("7").is_err()
    );
    assert_eq!(parse_shard("2/4").unwrap(), (2, 4));
    assert!(
        parse_shard("0/4").is_err() && parse_shard("5/4").is_err() && parse_shard("x").is_err()
    );
    // The shards of a range cover it exactly once.
    let mut all = Vec::new();
    for i in 1..=7 {
        all.extend(shard(0..100, (i, 7)));
    }
    assert_eq!(all, (0..100).collect::<Vec<u64>>());
}

#[test]
fn cli_run_writes_summary_and_trajectory() {
    let dir = std::env::temp_dir().join(format!("twin-cli-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (code, out, err) = twin(&[
        "--scenario",
        "circle",
        "--plant",
        "ideal",
        "--out",
        d,
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON alone on stdout");
    for k in [
        "scenario",
        "seed",
        "plant",
        "solver",
        "horizon",
        "reached_target",
        "returned_home",
        "goal_tolerance_m",
        "final_error_m",
        "sim_time_s",
        "wall_time_s",
        "segments",
        "collisions",
        "self_collisions",
        "min_clearance_m",
        "min_self_clearance_m",
        "limit_violations",
        "qp_failures",
        "mpc_step_us",
        "planner_ms",
        "lidar_scan_us",
    ] {
        assert!(v.get(k).is_some(), "summary field {k}");
    }
    assert_eq!(v["plant"], "ideal");
    for k in ["median", "p99", "max"] {
        assert!(v["mpc_step_us"][k].is_number());
    }
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(file["scenario"], v["scenario"]);
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "t_s",
        "q1",
        "qd6",
        "qdd3",
        "ee_x",
        "ref_psi",
        "perceived_min_m",
        "true_clearance_m",
        "mpc_us",
    ] {
        assert!(header.split(',').any(|c| c == col), "column {col}");
    }
    assert!(csv.lines().count() > 100);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_bad_input_exits_2() {
    for args in [
        vec!["--scenario", "no-such-scene"],
        vec!["--scenario", "circle", "--plant", "quantum"],
        vec!["--scenario", "circle", "--solver", "magic"],
        vec!["--scenario", "circle", "--horizon", "0"],
        vec!["--scenario", "circle", "--lidar-period", "-1"],
        vec!["validate", "--scenario", "circle", "--seeds", "3..1"],
        vec![
            "validate",
            "--scenario",
            "circle",
            "--seeds",
            "0..4",
            "--shard",
            "5/4",
        ],
        vec![],
    ] {
        let (code, out, err) = twin(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?}");
        assert!(err.contains("error"), "{args:?}: {err}");
    }
}

/// `twin validate --json` reports what the seeds' single runs did: the counts are the runs'
/// verdicts counted, the failures are the failed seeds in order with their own reasons, the
/// smallest clearance is the smallest of the runs', the seeds are the range asked for, and the
/// timings are finite and ordered. The scenario (tests/fixtures/mixed_verdicts.toml) gives
/// both verdicts among seeds 0..6, so that a count that ignored either would show.
#[test]
fn cli_validate_reports_json() {
    let scenario = common::fixture("mixed_verdicts.toml");
    let sc = scenario.to_str().unwrap();
    let (code, out, err) = twin(&[
        "validate",
        "--scenario",
        sc,
        "--seeds",
        "0..6",
        "--plant",
        "ideal",
        "--jobs",
        "2",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON");
    for k in [
        "runs",
        "reached",
        "returned",
        "collisions",
        "self_collisions",
        "limit_violations",
        "qp_failures",
        "min_clearance_m",
        "mpc_step_us",
        "failures",
    ] {
        assert!(v.get(k).is_some(), "field {k}");
    }
    assert_eq!(v["scenario"], "mixed_verdicts");
    assert_eq!(v["seeds"], serde_json::json!([0, 6]));
    assert_eq!(v["runs"], 6);
    // Each seed on its own, through the same binary and flags.
    let dir = std::env::temp_dir().join(format!("twin-validate-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let runs: Vec<serde_json::Value> = (0..6)
        .map(|seed| {
            let s = seed.to_string();
            let (code, out, err) = twin(&[
                "--scenario",
                sc,
                "--seed",
                &s,
                "--plant",
                "ideal",
                "--out",
                d,
                "--json",
            ]);
            let r: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON");
            assert_eq!(code, if r["success"] == true { 0 } else { 1 }, "{err}");
            assert_eq!(r["seed"], seed);
            r
        })
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    let count = |k: &str| runs.iter().filter(|r| r[k] == true).count();
    let sum = |k: &str| runs.iter().map(|r| r[k].as_u64().unwrap()).sum::<u64>();
    let succeeded = count("success");
    assert!(
        succeeded > 0 && succeeded < 6,
        "both verdicts among the seeds ({succeeded} of 6 succeeded): re-pick the fixture's time limit"
    );
    assert_eq!(v["succeeded"], succeeded);
    assert_eq!(v["reached"], count("reached_target"));
    assert_eq!(v["returned"], count("returned_home"));
    for k in [
        "collisions",
        "self_collisions",
        "limit_violations",
        "qp_failures",
    ] {
        assert_eq!(v[k], sum(k), "{k}");
    }
    let failed: Vec<serde_json::Value> = runs
        .iter()
        .filter(|r| r["success"] == false)
        .map(|r| serde_json::json!({"seed": r["seed"], "reason": r["failure"]}))
        .collect();
    assert_eq!(&failed, v["failures"].as_array().unwrap());
    assert_eq!(code, 1, "a seed failed: {err}");
    let min = runs
        .iter()
        .map(|r| r["min_clearance_m"].as_f64().unwrap())
        .fold(f64::INFINITY, f64::min);
    assert_eq!(v["min_clearance_m"].as_f64().unwrap(), min);
    assert!(min > 0.0 && min < 0.5, "{min}");
    let t = &v["mpc_step_us"];
    let (med, p99, max) = (
        t["median"].as_f64().unwrap(),
        t["p99"].as_f64().unwrap(),
        t["max"].as_f64().unwrap(),
    );
    assert!(
        med > 0.0 && med <= p99 && p99 <= max && max.is_finite(),
        "{t}"
    );
    let wall = v["wall_time_s"].as_f64().unwrap();
    assert!(wall > 0.0 && wall.is_finite(), "{wall}");
}

/// `cluttered` over seeds 0..9 (the loop is chaotic: which seeds get stuck changes with any
/// change of the controller, so the claim is a rate, as `twin validate` measures it): no run
/// may touch an obstacle, the ground or itself or leave a joint limit, and most must succeed
/// (0..100 with the defaults: 96 of 100, every failure stuck or out of time; README).
#[test]
fn cluttered_seeds_never_collide_and_mostly_succeed() {
    let sc = Scenario::resolve("cluttered").unwrap();
    let r = twin::sim::validate::validate(&sc, 0..9, &RunConfig::default(), 2, &|_, _| {}).unwrap();
    assert_eq!(r.runs, 9);
    assert_eq!(r.collisions, 0, "{:?}", r.failures);
    assert_eq!(r.self_collisions, 0, "{:?}", r.failures);
    assert_eq!(r.limit_violations, 0, "{:?}", r.failures);
    assert!(r.min_clearance_m > 0.0, "{}", r.min_clearance_m);
    assert!(
        r.succeeded >= 7,
        "{} of 9 succeeded: {:?}",
        r.succeeded,
        r.failures
    );
    // Failures are failures to make progress (stuck, or out of time while creeping along a
    // slow segment: seed 6 ends 1.6 cm from home), never contacts or limits.
    for f in &r.failures {
        assert!(
            f.reason.starts_with("stuck") || f.reason.starts_with("time limit"),
            "seed {}: {}",
            f.seed,
            f.reason
        );
    }
}

/// `--set KEY=VALUE` reaches any field of the run configuration and names what was wrong.
#[test]
fn run_config_set_reaches_nested_fields_and_names_errors() {
    let mut c = RunConfig::default();
    c.set("planner.d_security", "0.03").unwrap();
    assert_eq!(c.planner.d_security, 0.03);
    c.set("mpc.w", "[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]").unwrap();
    assert_eq!(c.mpc.w[5], 6.0);
    c.set("perception.memory_time", "0").unwrap();
    assert_eq!(c.perception.memory_time, 0.0);
    // Bare words are strings: names need no TOML quotes (quoted ones still work).
    c.set("planner.orient_toward", "target").unwrap();
    assert_eq!(c.planner.orient_toward, twin::params::OrientToward::Target);
    c.set("mpc.link_model", "joint-origins").unwrap();
    assert_eq!(c.mpc.link_model, twin::params::LinkModel::JointOrigins);
    c.set("mpc.link_model", "\"segments\"").unwrap();
    assert_eq!(c.mpc.link_model, twin::params::LinkModel::Segments);
    c.set("planner.reconfigure_after", "inf").unwrap();
    assert!(c.planner.reconfigure_after.is_infinite());
    for (k, v, needle) in [
        ("planner.nope", "1", "nope"),
        ("nope", "1", "nope"),
        ("planner.d_security", "[1, 2", "not a TOML value"),
        ("planner.d_security", "abc", "expected f64"),
        ("planner.orient_toward", "sideways", "sideways"),
        ("planner.d_security", "true", "expected f64"),
        ("body_margin.x", "1", "body_margin"),
    ] {
        let e = c.clone().set(k, v).unwrap_err().to_string();
        assert!(e.contains(needle) && e.contains(k), "{k}={v}: {e}");
    }
}

/// `planner.reconfigure_after = 0` (off by default): `cluttered` seed 23, which the local
/// planner alone leaves stuck 0.14 m from the target with joints 1, 4 and 5 at their limits,
/// reaches the target through a joint-space reconfiguration and returns, without contact.
#[test]
fn a_reconfiguration_frees_a_run_stuck_at_the_joint_limits() {
    let sc = Scenario::resolve("cluttered").unwrap();
    let mut cfg = RunConfig::default();
    cfg.set_pair("planner.reconfigure_after=0").unwrap();
    let r = run(&sc, Some(23), &cfg, &mut |_| true).unwrap();
    assert!(r.plans.iter().any(|p| p.reconfiguration));
    let s = &r.summary;
    assert!(s.reached_target && s.returned_home, "{:?}", s.failure);
    assert_eq!(
        (s.collisions, s.self_collisions, s.limit_violations),
        (0, 0, 0)
    );
}

/// Regression (`dynamic`, box at 6 cm/s and faster): the dampers took every obstacle as
/// static, the LiDAR's 1 cm quantisation hid the approach, and the box pushed into the flange
/// (9–181 contact steps for 0.06–0.2 m/s). With the motion detection and escapes that grow
/// from the current velocity, boxes from 3 to 20 cm/s pass without contact; without the
/// detection and without the world model (which keeps the cells the box filled until rays show
/// them free, and then takes the box's trail as where it may be) the faster ones still hit.
#[test]
fn a_moving_box_is_outrun_at_several_speeds() {
    let base = Scenario::resolve("dynamic").unwrap();
    let text = include_str!("../scenarios/dynamic.toml");
    for speed in ["0.03", "0.12", "0.2"] {
        let sc = Scenario::from_toml(
            &text.replace("speed = 0.06", &format!("speed = {speed}")),
            "dynamic",
        )
        .unwrap();
        assert_ne!(sc.obstacles, base.obstacles);
        let r = run(&sc, None, &RunConfig::default(), &mut |_| true).unwrap();
        let s = &r.summary;
        assert!(s.success, "box at {speed} m/s: {:?}", s.failure);
        assert_eq!(
            (s.collisions, s.self_collisions, s.limit_violations),
            (0, 0, 0)
        );
    }
    // Without the detection and the map the box at 12 cm/s reaches the flange.
    let sc = Scenario::from_toml(&text.replace("speed = 0.06", "speed = 0.12"), "dynamic").unwrap();
    let mut cfg = RunConfig::default();
    cfg.set_pair("perception.motion_lag=0").unwrap();
    cfg.set_pair("map.enabled=false").unwrap();
    let r = run(&sc, None, &cfg, &mut |_| true).unwrap();
    assert!(
        r.summary.collisions > 0,
        "the box at 12 cm/s missed the arm anyway"
    );
}

/// `--preset thesis` (the thesis' printed parameters, none of the twin's additions) runs every
/// built-in to a verdict: no error, a summary with the thesis' 0.5 s LiDAR period and
/// joint-origin dampers, every step judged by the truth. It need not succeed: the results are
/// the thesis' method in the physics twin (docs/experiments.md gives them).
#[test]
fn the_thesis_preset_runs_every_builtin() {
    let cfg = RunConfig::preset(twin::sim::Preset::Thesis);
    assert_eq!(cfg.lidar.period, 0.5);
    assert_eq!(cfg.mpc.link_model, twin::params::LinkModel::JointOrigins);
    assert!(!cfg.mpc.self_bodies && cfg.body_margin == 0.0);
    for name in Scenario::builtin_names() {
        let sc = Scenario::resolve(name).expect("built-in");
        let r = run(&sc, None, &cfg, &mut |_| true).expect("the thesis preset runs");
        let s = &r.summary;
        eprintln!(
            "thesis preset, {name}: success {} ({:?}), {} segments, {} collision steps, min clearance {:.4} m, {} fallbacks",
            s.success, s.failure, s.segments, s.collisions, s.min_clearance_m, s.qp_failures
        );
        assert_eq!(s.lidar_period_s, Some(0.5), "{name}");
        assert_eq!(s.truth.steps, r.rows.len(), "{name}: every step judged");
        assert!(s.sim_time_s > 0.0, "{name}");
    }
}
