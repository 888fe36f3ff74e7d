//! The oracle (`sim::oracle`): a scene that is solvable is labelled so, with a route that keeps
//! the margin by the evaluator's own distances; a target behind a slot narrower than the arm is
//! not; a budget too small finds no route; verdicts repeat; moving obstacles are left out; the
//! margin check agrees with the truth's distances. And the commands: `twin validate --oracle`
//! (the keys, the counts adding up, the labels in the table), `twin validate merge` of oracle
//! shards (equal to the unsharded run; shards with and without the oracle refused), and `twin
//! --scenario … --oracle` (`summary.json`'s `solvable`, "(unsolvable)" in the result line).

mod common;

use std::path::{Path, PathBuf};

use serde_json::Value;
use twin::params::MotionLimits;
use twin::robot::{Chain, JointVector};
use twin::sim::oracle::{Oracle, OracleParams, Unsolvable};
use twin::world::{Scenario, Truth, TruthParams};

fn fixture(name: &str) -> Scenario {
    Scenario::from_file(&common::fixture(name)).unwrap()
}

fn oracle() -> Oracle {
    Oracle::new(OracleParams::default()).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("oracle-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn json(text: &str) -> Value {
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn the_margin_check_agrees_with_the_truths_distances() {
    let chain = Chain::mycobot280();
    let sc = Scenario::builtin("cluttered").unwrap();
    let world = sc.instantiate(Some(1000)).unwrap();
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    let mut rng = common::rng(7);
    let mut kept = [0usize; 3];
    for _ in 0..400 {
        let q = common::random_q(&chain, &mut rng);
        let bodies = chain.fk(&q).bodies;
        let d = truth.distances(&bodies, &world.geometry);
        for (k, m) in [0.0, 0.005, 0.01].into_iter().enumerate() {
            let want = d.clearance >= m && d.self_clearance >= m;
            assert_eq!(
                truth.keeps(&bodies, &world.geometry, m),
                want,
                "q = {q:?}, margin {m}: clearance {}, self {}",
                d.clearance,
                d.self_clearance
            );
            kept[k] += want as usize;
        }
    }
    // Both answers occur at every margin.
    assert!(kept.iter().all(|&k| k > 20 && k < 380), "{kept:?}");
}

/// Every waypoint of `route` and every 5 mrad along each straight motion between two keeps
/// `margin`, by the truth's distances, and the joint limits.
fn assert_route_keeps(sc: &Scenario, route: &[JointVector], margin: f64) {
    let chain = Chain::mycobot280();
    let world = sc.instantiate(None).unwrap();
    let mut truth = Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
    let (lo, hi) = chain.position_limits();
    for w in route.windows(2) {
        let n = ((w[1] - w[0]).amax() / 0.005).ceil().max(1.0) as usize;
        for i in 0..=n {
            let q = w[0] + (w[1] - w[0]) * (i as f64 / n as f64);
            assert!((0..6).all(|j| q[j] >= lo[j] && q[j] <= hi[j]), "{q:?}");
            let d = truth.distances(&chain.fk(&q).bodies, &world.geometry);
            assert!(
                d.clearance >= margin && d.self_clearance >= margin,
                "{q:?}: clearance {}, self {}",
                d.clearance,
                d.self_clearance
            );
        }
    }
}

#[test]
fn an_open_niche_is_solvable_and_the_route_keeps_the_margin() {
    let sc = fixture("oracle_niche.toml");
    let o = oracle();
    let v = o.solvable(&sc, None).unwrap();
    assert!(v.solvable, "{}", v.detail(o.params()));
    assert_eq!(v.reason, None);
    assert!(v.target_postures > 0);
    assert_eq!(v.ignored_movers, 0);
    // Out to a posture at the target and the same way back to q_init.
    let r = &v.route;
    assert_eq!(r.len() % 2, 1, "{}", r.len());
    assert_eq!(r[0], sc.q_init);
    assert_eq!(r[r.len() - 1], sc.q_init);
    let chain = Chain::mycobot280();
    let at = chain.fk(&r[r.len() / 2]).ee_position();
    assert!((at - sc.target).norm() < 1e-4, "{at:?}");
    assert_route_keeps(&sc, r, o.params().margin_m);
    assert!(v
        .detail(o.params())
        .starts_with("solvable with 10 mm margin"));
}

#[test]
fn a_target_behind_a_slot_narrower_than_the_arm_is_unsolvable() {
    let o = oracle();
    let v = o.solvable(&fixture("oracle_slot.toml"), None).unwrap();
    assert!(!v.solvable);
    assert_eq!(v.reason, Some(Unsolvable::NoPosture));
    assert_eq!(v.target_postures, 0);
    assert!(v.route.is_empty());
    assert!(
        v.detail(o.params())
            .starts_with("unsolvable: no posture at the target keeps 10 mm"),
        "{}",
        v.detail(o.params())
    );
}

#[test]
fn a_budget_too_small_finds_no_route() {
    let o = Oracle::new(OracleParams {
        iterations: 10,
        ..OracleParams::default()
    })
    .unwrap();
    let v = o.solvable(&fixture("oracle_niche.toml"), None).unwrap();
    assert_eq!(v.reason, Some(Unsolvable::NoRoute));
    assert!(v.target_postures > 0);
    assert_eq!(v.iterations, 10);
    assert!(v.route.is_empty());
}

#[test]
fn verdicts_repeat_and_depend_on_the_seed() {
    let sc = Scenario::builtin("cluttered").unwrap();
    let (a, b) = (oracle(), oracle());
    let mut routes = Vec::new();
    for seed in 1000..1004 {
        let x = a.solvable(&sc, Some(seed)).unwrap();
        let y = b.solvable(&sc, Some(seed)).unwrap();
        assert_eq!(x, y, "seed {seed}");
        assert!(x.solvable, "seed {seed}: {}", x.detail(a.params()));
        routes.push(x.route);
    }
    // Different scenes, different routes.
    assert!(routes.windows(2).all(|w| w[0] != w[1]));
    // None is the scenario's own seed.
    assert_eq!(
        a.solvable(&sc, None).unwrap(),
        a.solvable(&sc, Some(sc.default_seed)).unwrap()
    );
}

#[test]
fn moving_obstacles_are_left_out() {
    let o = oracle();
    let v = o
        .solvable(&Scenario::builtin("dynamic").unwrap(), None)
        .unwrap();
    assert!(v.solvable);
    assert_eq!(v.ignored_movers, 1);
    assert!(v.detail(o.params()).contains("1 moving obstacle left out"));
}

#[test]
fn bad_settings_are_refused() {
    for p in [
        OracleParams {
            margin_m: -0.01,
            ..OracleParams::default()
        },
        OracleParams {
            margin_m: f64::NAN,
            ..OracleParams::default()
        },
        OracleParams {
            margin_m: 0.2,
            ..OracleParams::default()
        },
        OracleParams {
            iterations: 0,
            ..OracleParams::default()
        },
        OracleParams {
            resolution_rad: 0.5,
            ..OracleParams::default()
        },
    ] {
        assert!(Oracle::new(p.clone()).is_err(), "{p:?}");
    }
    let mixed = common::fixture("mixed_verdicts.toml");
    for (flags, what) in [
        (
            vec!["--oracle", "--oracle-margin", "0.5"],
            "--oracle-margin",
        ),
        (
            vec!["--oracle", "--oracle-iterations", "0"],
            "--oracle-iterations",
        ),
        (vec!["--oracle-margin", "0.01"], "--oracle"),
    ] {
        let mut args = vec!["validate", "--scenario", mixed.to_str().unwrap()];
        args.extend(["--seeds", "0..1"]);
        args.extend(flags);
        let (code, _, err) = common::twin(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(what), "{args:?}: {err}");
    }
}

/// `twin validate --scenario mixed_verdicts --seeds SEEDS --jobs 2 --json EXTRA…`: the report.
fn validate(seeds: &str, extra: &[&str]) -> (i32, String) {
    let mixed = common::fixture("mixed_verdicts.toml");
    let mut args = vec!["validate", "--scenario", mixed.to_str().unwrap()];
    args.extend(["--seeds", seeds, "--jobs", "2", "--json"]);
    args.extend(extra);
    let (code, out, err) = common::twin(&args);
    assert!(matches!(code, 0 | 1), "{args:?}: {err}");
    (code, out)
}

/// The oracle's members of a report.
fn oracle_fields(v: &Value) -> Vec<Value> {
    ["oracle", "solvable", "succeeded_solvable", "failures"]
        .iter()
        .map(|k| v[k].clone())
        .collect()
}

#[test]
fn validate_counts_the_solvable_and_merge_sums_them() {
    let (_, whole) = validate("0..6", &["--oracle"]);
    let w = json(&whole);
    assert_eq!(w["oracle"]["margin_m"], 0.01);
    assert_eq!(w["oracle"]["iterations"], 20000);
    let (runs, solvable) = (&w["runs"], w["solvable"].as_u64().unwrap());
    let succeeded = w["succeeded"].as_u64().unwrap();
    let k = w["succeeded_solvable"].as_u64().unwrap();
    let failures = w["failures"].as_array().unwrap();
    assert!(!failures.is_empty() && (succeeded > 0), "{whole}");
    assert!(
        failures.iter().all(|f| f["solvable"].is_boolean()),
        "{whole}"
    );
    let failed_solvable = failures.iter().filter(|f| f["solvable"] == true).count() as u64;
    assert_eq!(k + failed_solvable, solvable, "{whole}");
    assert!(k <= succeeded && solvable <= runs.as_u64().unwrap());
    // Without --oracle the keys are absent.
    let (_, plain) = validate("0..3", &[]);
    for key in ["\"oracle\"", "\"solvable\"", "\"succeeded_solvable\""] {
        assert!(!plain.contains(key), "{key}: {plain}");
    }

    let dir = scratch("merge");
    let shard = |name: &str, i: &str, extra: &[&str]| {
        let mut flags = vec!["--shard", i];
        flags.extend(extra);
        let path = dir.join(name);
        std::fs::write(&path, validate("0..6", &flags).1).unwrap();
        path
    };
    let s1 = shard("s1.json", "1/2", &["--oracle"]);
    let s2 = shard("s2.json", "2/2", &["--oracle"]);
    let merge = |files: &[&PathBuf]| {
        let mut args = vec!["validate", "merge", "--json"];
        args.extend(files.iter().map(|f| f.to_str().unwrap()));
        common::twin(&args)
    };
    let (code, merged, err) = merge(&[&s2, &s1]);
    assert!(matches!(code, 0 | 1), "{err}");
    assert_eq!(oracle_fields(&json(&merged)), oracle_fields(&w));

    let plain2 = shard("p2.json", "2/2", &[]);
    let (code, _, err) = merge(&[&s1, &plain2]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("s1.json was run with --oracle and") && err.contains("p2.json without"),
        "{err}"
    );
    let m2 = shard("m2.json", "2/2", &["--oracle", "--oracle-margin", "0.005"]);
    let (code, _, err) = merge(&[&s1, &m2]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("differ in oracle settings: oracle.margin_m = 0.01 vs 0.005"),
        "{err}"
    );
    // A report whose counts do not add up is refused.
    let mut bad = json(&std::fs::read_to_string(&s2).unwrap());
    bad["solvable"] = Value::from(bad["solvable"].as_u64().unwrap() + 1);
    let b2 = dir.join("b2.json");
    std::fs::write(&b2, bad.to_string()).unwrap();
    let (code, _, err) = merge(&[&s1, &b2]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("do not add up"), "{err}");
}

#[test]
fn an_unsolvable_scene_says_so_in_the_table_and_the_run() {
    let slot = common::fixture("oracle_slot.toml");
    let slot = slot.to_str().unwrap();
    let (code, out, err) = common::twin(&[
        "validate",
        "--scenario",
        slot,
        "--seeds",
        "0..2",
        "--jobs",
        "2",
        "--oracle",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        out.contains(
            "oracle (10 mm margin, 20000 iterations): solvable    0   succeeded among them    0"
        ),
        "{out}"
    );
    assert_eq!(out.matches("(unsolvable)").count(), 2, "{out}");

    let dir = scratch("run");
    let d = dir.to_str().unwrap();
    let (code, out, err) = common::twin(&["--scenario", slot, "--oracle", "--out", d]);
    assert_eq!(code, 1, "{err}");
    let first = out.lines().next().unwrap();
    assert!(
        first.contains("FAILED") && first.ends_with("(unsolvable)"),
        "{out}"
    );
    assert!(
        out.contains("  oracle: unsolvable: no posture at the target keeps 10 mm"),
        "{out}"
    );
    let summary = json(&std::fs::read_to_string(dir.join("summary.json")).unwrap());
    assert_eq!(summary["solvable"], false);
    let (_, out, _) = common::twin(&["--scenario", slot, "--out", d, "--json"]);
    assert!(json(&out).get("solvable").is_none(), "{out}");
}
