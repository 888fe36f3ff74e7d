//! The contract of the `twin` process, through the real binary: its exit status (0 the task
//! done, 1 the task failed, 2 bad input; the table: `twin::error`), and that a run is a
//! function of its inputs: two processes, one thread or two, the whole seed range or its shards
//! give the same results, timings aside.

mod common;
use common::twin;

use std::path::{Path, PathBuf};

/// A fresh, empty folder under the test target's scratch space.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("contract-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Ten random obstacles round the `circle` task and a 4.5 s limit: some seeds succeed, others
/// time out (tests/fixtures/mixed_verdicts.toml).
fn mixed() -> String {
    common::fixture("mixed_verdicts.toml")
        .to_str()
        .unwrap()
        .to_string()
}

/// The fields of `summary.json` that are wall-clock measurements, and so differ between two runs
/// of the same inputs (docs/reference.md; `RunSummary::deterministic_json` drops the same):
/// the run's wall time and `sim_time_s / wall_time_s`, and the MPC step, planner call and LiDAR
/// scan times.
const SUMMARY_TIMINGS: [&str; 5] = [
    "wall_time_s",
    "real_time_factor",
    "mpc_step_us",
    "planner_ms",
    "lidar_scan_us",
];

/// The timings of `twin validate --json`: the batch's wall time and the spread of the runs' MPC
/// step times.
const VALIDATE_TIMINGS: [&str; 2] = ["wall_time_s", "mpc_step_us"];

/// `json` (pretty or compact) with the top-level members named in `keys` cut out, every other
/// byte as it was: what is left must match byte for byte.
fn strip_top_level(json: &str, keys: &[&str]) -> String {
    let b = json.as_bytes();
    // Top-level members as byte ranges: from the key's opening quote to the end of its value.
    let mut members: Vec<(String, usize, usize)> = Vec::new();
    let (mut depth, mut i) = (0usize, 0usize);
    let mut start: Option<(String, usize)> = None;
    while i < b.len() {
        match b[i] {
            b'"' => {
                let s = i;
                i += 1;
                while b[i] != b'"' {
                    i += if b[i] == b'\\' { 2 } else { 1 };
                }
                if depth == 1 && start.is_none() {
                    let mut j = i + 1;
                    while b[j].is_ascii_whitespace() {
                        j += 1;
                    }
                    if b[j] == b':' {
                        start = Some((json[s + 1..i].to_string(), s));
                    }
                }
            }
            b'{' | b'[' => depth += 1,
            b'}' | b']' | b',' if depth == 1 => {
                if let Some((k, s)) = start.take() {
                    let mut e = i;
                    while b[e - 1].is_ascii_whitespace() {
                        e -= 1;
                    }
                    members.push((k, s, e));
                }
                if b[i] != b',' {
                    depth -= 1;
                }
            }
            b'}' | b']' => depth -= 1,
            _ => {}
        }
        i += 1;
    }
    let mut out = String::new();
    let mut at = 0;
    for (k, s, e) in members {
        if !keys.contains(&k.as_str()) {
            continue;
        }
        out.push_str(&json[at..s]);
        at = e;
        let rest = &json[at..];
        match rest.find(|c: char| !c.is_whitespace()) {
            // The comma after the member goes with it ...
            Some(p) if rest.as_bytes()[p] == b',' => at += p + 1,
            // ... or, for the last member, the comma before it.
            _ => {
                if let Some(p) = out.rfind(|c: char| !c.is_whitespace()) {
                    if out.as_bytes()[p] == b',' {
                        out.remove(p);
                    }
                }
            }
        }
    }
    out.push_str(&json[at..]);
    out
}

#[test]
fn strip_top_level_cuts_named_members_only() {
    let pretty =
        "{\n  \"a\": 1,\n  \"t\": {\n    \"x\": 2\n  },\n  \"n\": {\"t\": 3},\n  \"s\": \"t,}\"\n}";
    assert_eq!(
        strip_top_level(pretty, &["t"]),
        "{\n  \"a\": 1,\n  \n  \"n\": {\"t\": 3},\n  \"s\": \"t,}\"\n}"
    );
    let compact = r#"{"a":1,"wall_time_s":0.5,"m":{"median":1},"z":[1,2]}"#;
    assert_eq!(
        strip_top_level(compact, &["wall_time_s", "m"]),
        r#"{"a":1,"z":[1,2]}"#
    );
    let v: serde_json::Value =
        serde_json::from_str(&strip_top_level(compact, &["z", "a"])).unwrap();
    assert_eq!(
        v,
        serde_json::json!({"wall_time_s": 0.5, "m": {"median": 1}})
    );
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

/// A run that does its task exits 0; one that runs out of time before reaching the target exits
/// 1 and still writes its record, which says why.
#[test]
fn a_done_task_exits_0_and_a_failed_one_1() {
    let dir = scratch("exit01");
    let ok = dir.join("ok");
    let (code, out, err) = twin(&[
        "--scenario",
        "circle",
        "--plant",
        "ideal",
        "--out",
        ok.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    assert_eq!(v["success"], true, "{v}");
    assert!(v["failure"].is_null());

    // 0.05 s is 5 control steps: the end effector cannot have reached the target.
    let late = dir.join("late");
    let (code, out, err) = twin(&[
        "--scenario",
        "circle",
        "--plant",
        "ideal",
        "--time-limit",
        "0.05",
        "--out",
        late.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 1, "{err}");
    let v = json(&out);
    assert_eq!(v["success"], false);
    assert_eq!(v["reached_target"], false);
    let why = v["failure"].as_str().expect("a failure reason");
    assert!(
        why.starts_with("time limit of 0.05 s reached") && why.contains("from the target"),
        "{why}"
    );
    let file = json(&std::fs::read_to_string(late.join("summary.json")).unwrap());
    assert_eq!(file, v, "the record of a failed run is written as printed");
    assert!(late.join("trajectory.csv").exists() && late.join("distances.csv").exists());

    // The same through `--set` and through a scenario file whose own limit is too short.
    let (code, _, err) = twin(&[
        "--scenario",
        "circle",
        "--plant",
        "ideal",
        "--set",
        "time_limit=0.05",
        "--out",
        late.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    let short = dir.join("short.toml");
    std::fs::write(
        &short,
        include_str!("../scenarios/circle.toml").replace("time_limit = 20.0", "time_limit = 0.05"),
    )
    .unwrap();
    let (code, out, err) = twin(&[
        "--scenario",
        short.to_str().unwrap(),
        "--plant",
        "ideal",
        "--out",
        late.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(json(&out)["failure"]
        .as_str()
        .unwrap()
        .starts_with("time limit"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `validate` exits 1 when any seed failed, 0 when every seed succeeded.
#[test]
fn validate_exits_1_with_a_failed_seed_and_0_without() {
    let m = mixed();
    let (code, out, err) = twin(&["validate", "--scenario", &m, "--seeds", "0..4", "--json"]);
    assert_eq!(code, 1, "{err}");
    let v = json(&out);
    let failures = v["failures"].as_array().unwrap();
    assert!(!failures.is_empty(), "{v}");
    assert!(v["succeeded"].as_u64().unwrap() < 4);
    // The table (no --json) tells the same, by the same status.
    let (code, table, err) = twin(&["validate", "--scenario", &m, "--seeds", "0..4"]);
    assert_eq!(code, 1, "{err}");
    for f in failures {
        assert!(
            table.contains(f["reason"].as_str().unwrap()),
            "{f} in {table}"
        );
    }
    // A range of seeds that all succeed.
    let ok = (0..4u64)
        .find(|s| !failures.iter().any(|f| f["seed"] == *s))
        .expect("a seed of 0..4 succeeds");
    let seeds = format!("{ok}..{}", ok + 1);
    let (code, out, err) = twin(&["validate", "--scenario", &m, "--seeds", &seeds, "--json"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json(&out)["succeeded"], 1);
}

/// Bad input exits 2 before any run: nothing on stdout, an error on stderr, no record written.
#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let dir = scratch("exit2");
    let bad_toml = dir.join("bad.toml");
    std::fs::write(
        &bad_toml,
        include_str!("../scenarios/circle.toml").replace("time_limit = 20.0", "time_limit = -1"),
    )
    .unwrap();
    let out_dir = dir.join("out");
    let o = out_dir.to_str().unwrap();
    let m = mixed();
    for args in [
        vec!["--scenario", "no-such-scene", "--out", o],
        vec!["--scenario", bad_toml.to_str().unwrap(), "--out", o],
        vec!["--scenario", "circle", "--time-limit", "nan", "--out", o],
        vec!["--scenario", "circle", "--set", "no.such.key=1", "--out", o],
        vec!["validate", "--scenario", &m, "--seeds", "4..2"],
        vec![
            "validate",
            "--scenario",
            &m,
            "--seeds",
            "0..3",
            "--jobs",
            "0",
        ],
        vec![
            "validate",
            "--scenario",
            &m,
            "--seeds",
            "0..3",
            "--shard",
            "0/3",
        ],
    ] {
        let (code, out, err) = twin(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?}: {out}");
        assert!(err.contains("error"), "{args:?}: {err}");
        assert!(!out_dir.exists(), "{args:?}: wrote {}", out_dir.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `trajectory.csv` without its one timing column (`mpc_us`, the MPC step's wall time).
fn trajectory_without_timings(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let skip = header
        .iter()
        .position(|c| *c == "mpc_us")
        .expect("an mpc_us column");
    text.lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != skip)
                .map(|(_, c)| c)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Two processes running the same scenario (physics plant, LiDAR, planner and MPC, an obstacle
/// to bend round) write the same `summary.json` byte for byte once the timings are cut out, the
/// same `distances.csv`, and the same `trajectory.csv` but for its timing column.
#[test]
fn two_processes_write_the_same_run() {
    let dir = scratch("two-processes");
    let (a, b) = (dir.join("a"), dir.join("b"));
    let run = |d: &Path| {
        let (code, out, err) = twin(&["--scenario", "sphere", "--out", d.to_str().unwrap()]);
        assert_eq!(code, 0, "{err}");
        out
    };
    // What each printed is the same too, but for the two lines with timings ("sim … s in … s
    // wall (…× real time)" and "MPC step median … µs …") and the folder's name.
    let (oa, ob) = (run(&a), run(&b));
    let timing_line = |l: &&str| l.contains(" wall ") || l.contains(" µs");
    let keep = |o: &str| -> Vec<String> {
        o.lines()
            .filter(|l| !timing_line(l))
            .map(|l| {
                l.replace(a.to_str().unwrap(), "DIR")
                    .replace(b.to_str().unwrap(), "DIR")
            })
            .collect()
    };
    assert_eq!(keep(&oa), keep(&ob));
    let (sa, sb) = (
        std::fs::read_to_string(a.join("summary.json")).unwrap(),
        std::fs::read_to_string(b.join("summary.json")).unwrap(),
    );
    let (da, db) = (
        strip_top_level(&sa, &SUMMARY_TIMINGS),
        strip_top_level(&sb, &SUMMARY_TIMINGS),
    );
    assert_eq!(da, db, "summary.json differs beyond its timings");
    // What was cut is the timings and nothing else, and they did differ (or the test is moot).
    let v = json(&sa);
    let kept = json(&da);
    for k in SUMMARY_TIMINGS {
        assert!(v.get(k).is_some() && kept.get(k).is_none(), "{k}");
    }
    assert_eq!(
        v.as_object().unwrap().len(),
        kept.as_object().unwrap().len() + SUMMARY_TIMINGS.len()
    );
    assert_ne!(
        sa, sb,
        "two runs with identical timings: the comparison shows nothing"
    );
    assert!(v["segments"].as_u64().unwrap() >= 1 && v["truth"]["steps"].as_u64().unwrap() > 100);
    assert_eq!(
        trajectory_without_timings(&a),
        trajectory_without_timings(&b),
        "trajectory.csv differs beyond mpc_us"
    );
    assert_eq!(
        std::fs::read(a.join("distances.csv")).unwrap(),
        std::fs::read(b.join("distances.csv")).unwrap(),
        "distances.csv differs"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `validate --json` of `seeds` with `extra` flags: exit status and stdout.
fn validate(seeds: &str, extra: &[&str]) -> (i32, String) {
    let m = mixed();
    let mut args = vec!["validate", "--scenario", &m, "--seeds", seeds, "--json"];
    args.extend_from_slice(extra);
    let (code, out, err) = twin(&args);
    assert!(code == 0 || code == 1, "{args:?}: exit {code}: {err}");
    (code, out.trim().to_string())
}

/// One thread or two: the same report, byte for byte but for the timings.
#[test]
fn validate_on_one_thread_equals_validate_on_two() {
    let (c1, one) = validate("0..6", &["--jobs", "1"]);
    let (c2, two) = validate("0..6", &["--jobs", "2"]);
    assert_eq!((c1, c2), (1, 1), "seeds failed on both");
    assert_eq!(
        strip_top_level(&one, &VALIDATE_TIMINGS),
        strip_top_level(&two, &VALIDATE_TIMINGS)
    );
    let v = json(&one);
    assert_eq!(v["runs"], 6);
    let failed = v["failures"].as_array().unwrap().len();
    assert!(
        failed > 0 && failed < 6,
        "both verdicts among the seeds: {v}"
    );
}

/// `--shard 1/3`, `2/3`, `3/3` of a range are three contiguous parts that cover it once, and
/// together hold the whole range's results: the counts add up, the failures (seed and reason)
/// are the whole's in order, the smallest clearance is the whole's; each shard's report is that
/// of its part run as a range of its own, but for its `shard` record. (The merge of the shards'
/// reports by `twin validate merge`: tests/scale_out.rs.)
#[test]
fn the_shards_of_a_range_add_up_to_the_whole() {
    let (code, whole) = validate("0..9", &["--jobs", "2"]);
    let whole = json(&whole);
    assert_eq!(code, 1, "seeds 0..9 hold failures: {whole}");
    let mut next = 0u64;
    let mut failures = Vec::new();
    let mut counts = [0u64; 8];
    let keys = [
        "runs",
        "reached",
        "returned",
        "succeeded",
        "collisions",
        "self_collisions",
        "limit_violations",
        "qp_failures",
    ];
    let mut min_clearance = f64::INFINITY;
    for i in 1..=3 {
        let (code, text) = validate("0..9", &["--jobs", "2", "--shard", &format!("{i}/3")]);
        let s = json(&text);
        let [a, b] = [
            s["seeds"][0].as_u64().unwrap(),
            s["seeds"][1].as_u64().unwrap(),
        ];
        assert_eq!(a, next, "shard {i} starts where shard {} ended", i - 1);
        assert_eq!(b - a, 3, "shard {i}: {a}..{b}");
        next = b;
        // The same seeds as a range of their own: the same report.
        let (own_code, own) = validate(&format!("{a}..{b}"), &["--jobs", "1"]);
        assert_eq!(code, own_code);
        // Beside the timings, only the shard's own record differs: which shard of what.
        assert_eq!(
            s["shard"],
            serde_json::json!({"index": i, "count": 3, "of": [0, 9]})
        );
        assert!(json(&own)["shard"].is_null());
        let shard_keys = [VALIDATE_TIMINGS[0], VALIDATE_TIMINGS[1], "shard"];
        assert_eq!(
            strip_top_level(&text, &shard_keys),
            strip_top_level(&own, &shard_keys),
            "shard {i} vs --seeds {a}..{b}"
        );
        assert_eq!(
            code,
            if s["failures"].as_array().unwrap().is_empty() {
                0
            } else {
                1
            }
        );
        for (c, k) in counts.iter_mut().zip(keys) {
            *c += s[k].as_u64().unwrap();
        }
        failures.extend(s["failures"].as_array().unwrap().iter().cloned());
        min_clearance = min_clearance.min(s["min_clearance_m"].as_f64().unwrap());
    }
    assert_eq!(next, 9, "the shards cover 0..9");
    for (c, k) in counts.iter().zip(keys) {
        assert_eq!(*c, whole[k].as_u64().unwrap(), "{k}");
    }
    assert_eq!(&failures, whole["failures"].as_array().unwrap());
    assert_eq!(min_clearance, whole["min_clearance_m"].as_f64().unwrap());
}
