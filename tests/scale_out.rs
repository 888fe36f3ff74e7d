//! Scale-out: `twin validate --shard …` run as separate processes, as a cluster's array would
//! run them (`--shard I/N`, and `--shard auto` with a Slurm array task's or a Kubernetes
//! Indexed Job's variables set on the child process), and `twin validate merge` of their
//! reports equal to the unsharded run's (timings aside); the merge's refusals; and how `--shard
//! auto` reads the environment.

mod common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use serde_json::Value;
use twin::sim::shard::{resolve_shard, SHARD_COUNT_ENV};

/// The variables `--shard auto` reads: removed from every child, then set as a test asks.
const SHARD_VARS: [&str; 7] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "SLURM_ARRAY_TASK_MIN",
    "SLURM_ARRAY_TASK_MAX",
    "SLURM_ARRAY_TASK_STEP",
    "JOB_COMPLETION_INDEX",
    SHARD_COUNT_ENV,
];

/// The timings: the only members of a merged report that are not the unsharded run's.
const TIMINGS: [&str; 2] = ["wall_time_s", "mpc_step_us"];

const SEEDS: &str = "0..6";

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("scale-out-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Starts `twin validate --scenario mixed_verdicts --seeds SEEDS --jobs 1 --json EXTRA…` with
/// `env` set (and no other shard variable), stdout piped.
fn start(extra: &[&str], env: &[(&str, String)]) -> Child {
    let fixture = common::fixture("mixed_verdicts.toml");
    let mut c = Command::new(env!("CARGO_BIN_EXE_twin"));
    c.args(["validate", "--scenario", fixture.to_str().unwrap()])
        .args(["--seeds", SEEDS, "--jobs", "1", "--json"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for v in SHARD_VARS {
        c.env_remove(v);
    }
    for (k, v) in env {
        c.env(k, v);
    }
    c.spawn().expect("runs")
}

/// Waits for a child: its report's text (exit 0 or 1 asked).
fn finish(c: Child, what: &str) -> String {
    let out = c.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        matches!(out.status.code(), Some(0 | 1)),
        "{what}: {:?}: {err}",
        out.status
    );
    String::from_utf8(out.stdout).unwrap()
}

fn json(text: &str) -> Value {
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{e}: {text}"))
}

/// One shard's process: its flags and the variables set on it.
type ShardRun = (Vec<String>, Vec<(&'static str, String)>);

/// `v` without the timings.
fn untimed(v: &Value) -> Value {
    let mut v = v.clone();
    for k in TIMINGS {
        v.as_object_mut().unwrap().remove(k);
    }
    v
}

/// `twin validate merge --json FILES…`: exit status, stdout, stderr.
fn merge(files: &[PathBuf]) -> (i32, String, String) {
    let mut args = vec!["validate", "merge", "--json"];
    args.extend(files.iter().map(|f| f.to_str().unwrap()));
    common::twin(&args)
}

/// Three shards, four ways (`--shard I/N`; `--shard auto` in a 0-based and in a 1-based Slurm
/// array; in a Kubernetes Indexed Job with the count from the flag or the environment), each
/// shard its own process, all at once; each way's merge is the unsharded run's report but for
/// the timings, and the merged timings are what the unsharded run computes from its runs'.
#[test]
fn shards_run_as_processes_merge_into_the_unsharded_run() {
    let dir = scratch("merge");
    let slurm = |id: u64, min: u64| {
        vec![
            ("SLURM_ARRAY_TASK_ID", id.to_string()),
            ("SLURM_ARRAY_TASK_COUNT", "3".to_string()),
            ("SLURM_ARRAY_TASK_MIN", min.to_string()),
            ("SLURM_ARRAY_TASK_MAX", (min + 2).to_string()),
            ("SLURM_ARRAY_TASK_STEP", "1".to_string()),
        ]
    };
    let ways: Vec<(&str, Vec<ShardRun>)> = vec![
        (
            "explicit",
            (1..=3)
                .map(|i| (vec!["--shard".into(), format!("{i}/3")], vec![]))
                .collect(),
        ),
        (
            "slurm-from-0",
            (0..3)
                .map(|id| (vec!["--shard".into(), "auto".into()], slurm(id, 0)))
                .collect(),
        ),
        (
            "slurm-from-1",
            (1..=3)
                .map(|id| (vec!["--shard".into(), "auto".into()], slurm(id, 1)))
                .collect(),
        ),
        (
            "kubernetes",
            (0..3u64)
                .map(|k| {
                    let env = vec![("JOB_COMPLETION_INDEX", k.to_string())];
                    if k == 0 {
                        let mut e = env;
                        e.push((SHARD_COUNT_ENV, "3".to_string()));
                        (vec!["--shard".into(), "auto".into()], e)
                    } else {
                        let flags = ["--shard", "auto", "--shard-count", "3"];
                        (flags.iter().map(|s| s.to_string()).collect(), env)
                    }
                })
                .collect(),
        ),
    ];
    let t0 = std::time::Instant::now();
    let whole = start(&[], &[]);
    let mut running = Vec::new();
    for (way, shards) in &ways {
        for (k, (flags, env)) in shards.iter().enumerate() {
            let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
            running.push((format!("{way} shard {}", k + 1), start(&flags, env)));
        }
    }
    let whole = json(&finish(whole, "unsharded"));
    let mut reports: HashMap<String, String> = HashMap::new();
    for (what, c) in running {
        reports.insert(what.clone(), finish(c, &what));
    }
    eprintln!(
        "{} processes in {:.1} s",
        1 + reports.len(),
        t0.elapsed().as_secs_f64()
    );
    let failures = whole["failures"].as_array().unwrap();
    assert!(
        !failures.is_empty() && failures.len() < 6,
        "both verdicts among seeds {SEEDS}: {whole}"
    );
    assert!(whole["shard"].is_null());
    for (way, _) in &ways {
        let mut files = Vec::new();
        for k in 1..=3u64 {
            let text = &reports[&format!("{way} shard {k}")];
            let r = json(text);
            assert_eq!(
                r["shard"],
                serde_json::json!({"index": k, "count": 3, "of": [0, 6]}),
                "{way} shard {k}"
            );
            let f = dir.join(format!("{way}-{k}.json"));
            std::fs::write(&f, text).unwrap();
            files.push(f);
        }
        // Any order of the files.
        files.reverse();
        let (code, out, err) = merge(&files);
        let merged = json(&out);
        assert_eq!(
            code,
            if failures.is_empty() { 0 } else { 1 },
            "{way}: {err}"
        );
        assert_eq!(untimed(&merged), untimed(&whole), "{way}");
        assert_eq!(
            merged["failures"], whole["failures"],
            "{way}: per-seed failures"
        );
        // The timings: the runs' own figures in seed order, and the batch figures of them.
        let t = &merged["mpc_step_us"];
        let runs = |key: &str| -> Vec<f64> {
            (1..=3)
                .flat_map(|k| {
                    let r = json(&reports[&format!("{way} shard {k}")]);
                    r["mpc_step_us"][key]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_f64().unwrap())
                        .collect::<Vec<_>>()
                })
                .collect()
        };
        let (medians, p99s) = (runs("run_medians"), runs("run_p99s"));
        assert_eq!(medians.len(), 6, "{way}");
        let f = |v: &Value| v.as_f64().unwrap();
        let as_vec = |v: &Value| -> Vec<f64> { v.as_array().unwrap().iter().map(f).collect() };
        assert_eq!(as_vec(&t["run_medians"]), medians, "{way}");
        assert_eq!(as_vec(&t["run_p99s"]), p99s, "{way}");
        let median_of = |v: &[f64]| {
            let mut s = v.to_vec();
            s.sort_by(f64::total_cmp);
            s[((s.len() - 1) as f64 * 0.5).round() as usize]
        };
        assert_eq!(f(&t["median"]), median_of(&medians), "{way}");
        assert_eq!(f(&t["p99"]), median_of(&p99s), "{way}");
        let max = (1..=3)
            .map(|k| f(&json(&reports[&format!("{way} shard {k}")])["mpc_step_us"]["max"]))
            .fold(0.0, f64::max);
        assert_eq!(f(&t["max"]), max, "{way}");
        let wall: f64 = (1..=3)
            .map(|k| f(&json(&reports[&format!("{way} shard {k}")])["wall_time_s"]))
            .sum();
        assert!(
            (f(&merged["wall_time_s"]) - wall).abs() < 1e-9,
            "{way}: the sum"
        );
    }
    // The table (no --json) says the same totals, by the same status.
    let files: Vec<String> = (1..=3)
        .map(|k| dir.join(format!("explicit-{k}.json")).display().to_string())
        .collect();
    let mut args = vec!["validate", "merge"];
    args.extend(files.iter().map(String::as_str));
    let (code, table, err) = common::twin(&args);
    assert_eq!(code, 1, "{err}");
    assert!(table.contains("merged 3 reports"), "{table}");
    for fl in failures {
        assert!(table.contains(fl["reason"].as_str().unwrap()), "{table}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A merge that would not be the unsharded run's is refused with exit 2 and one line naming the
/// files: a seed twice, a missing shard (a gap, or the end of a shard's range), another
/// scenario, other settings, a file that is no report.
#[test]
fn a_merge_that_is_not_the_whole_run_is_refused() {
    let dir = scratch("refuse");
    let shards: Vec<String> = (1..=3)
        .map(|i| start(&["--shard", &format!("{i}/3")], &[]))
        .collect::<Vec<_>>()
        .into_iter()
        .enumerate()
        .map(|(i, c)| finish(c, &format!("shard {}", i + 1)))
        .collect();
    let file = |name: &str, text: &str| {
        let f = dir.join(name);
        std::fs::write(&f, text).unwrap();
        f
    };
    let s: Vec<PathBuf> = shards
        .iter()
        .enumerate()
        .map(|(i, t)| file(&format!("s{}.json", i + 1), t))
        .collect();
    let edited = |name: &str, edit: &dyn Fn(&mut Value)| {
        let mut v = json(&shards[1]);
        edit(&mut v);
        file(name, &v.to_string())
    };
    let other_settings = edited("horizon.json", &|v| {
        v["settings"]["mpc"]["horizon"] = 7.into()
    });
    let other_scenario = edited("scenario.json", &|v| v["scenario"] = "circle".into());
    let other_file = edited("digest.json", &|v| {
        v["scenario_digest"] = "0123456789abcdef".into()
    });
    let torn = edited("torn.json", &|v| v["runs"] = 1.into());
    let not_json = file("notes.json", "not a report");
    let cases: Vec<(Vec<&PathBuf>, Vec<&str>)> = vec![
        (
            vec![&s[0], &s[1], &s[1], &s[2]],
            vec!["s2.json", "both hold seeds 2..4"],
        ),
        (
            vec![&s[0], &s[2]],
            vec!["no file holds seeds 2..4", "s1.json", "s3.json"],
        ),
        (
            vec![&s[0], &s[1]],
            vec!["shard", "no file holds seeds 4..6", "missing"],
        ),
        (
            vec![&s[0], &other_settings, &s[2]],
            vec!["horizon.json", "mpc.horizon = 5 vs 7"],
        ),
        (
            vec![&s[0], &other_scenario, &s[2]],
            vec!["scenario.json", "different scenarios"],
        ),
        (
            vec![&s[0], &other_file, &s[2]],
            vec!["digest.json", "different scenes"],
        ),
        (
            vec![&s[0], &torn, &s[2]],
            vec!["torn.json", "1 runs for seeds 2..4"],
        ),
        (vec![&s[0], &not_json], vec!["notes.json", "not a report"]),
    ];
    for (files, needles) in cases {
        let files: Vec<PathBuf> = files.into_iter().cloned().collect();
        let (code, out, err) = merge(&files);
        assert_eq!(code, 2, "{files:?}: {err}");
        assert!(out.is_empty(), "{files:?}: {out}");
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
        for n in needles {
            assert!(err.contains(n), "{files:?}: '{n}' in {err}");
        }
    }
    let (code, _, err) = merge(&[dir.join("no-such.json")]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("cannot read") && err.contains("no-such.json"),
        "{err}"
    );
    // The whole set merges.
    let (code, out, err) = merge(&s);
    assert!(code == 0 || code == 1, "{err}");
    assert_eq!(json(&out)["runs"], 6);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--shard auto` outside a cluster, or with a count that disagrees, is one line naming what is
/// missing, exit 2, before any run.
#[test]
fn shard_auto_without_an_engine_is_a_clear_error() {
    for (extra, env, needles) in [
        (
            vec!["--shard", "auto"],
            vec![],
            vec!["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX"],
        ),
        (
            vec!["--shard", "auto"],
            vec![("JOB_COMPLETION_INDEX", "1".to_string())],
            vec!["--shard-count", SHARD_COUNT_ENV],
        ),
        (
            vec!["--shard", "auto", "--shard-count", "4"],
            vec![
                ("SLURM_ARRAY_TASK_ID", "1".to_string()),
                ("SLURM_ARRAY_TASK_COUNT", "3".to_string()),
            ],
            vec!["--shard-count", "SLURM_ARRAY_TASK_COUNT=3"],
        ),
        (
            vec!["--shard", "1/3", "--shard-count", "3"],
            vec![],
            vec!["--shard-count"],
        ),
        (vec!["--shard-count", "3"], vec![], vec!["--shard"]),
    ] {
        let out = start(&extra, &env).wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert!(out.stdout.is_empty());
        assert_eq!(err.trim().lines().count(), 1, "{extra:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "{extra:?}: '{n}' in {err}");
        }
    }
}

fn env_of(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
    let m: HashMap<String, String> = pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    move |k: &str| m.get(k).cloned()
}

#[test]
fn slurm_arrays_from_0_from_1_from_any_index_and_with_a_step() {
    for (min, ids) in [(0u64, 0..4u64), (1, 1..5), (3, 3..7)] {
        for (k, id) in ids.enumerate() {
            let (id, min) = (id.to_string(), min.to_string());
            let e = env_of(&[
                ("SLURM_ARRAY_TASK_ID", &id),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
                ("SLURM_ARRAY_TASK_MIN", &min),
            ]);
            assert_eq!(resolve_shard("auto", None, &e).unwrap(), (k as u64 + 1, 4));
        }
    }
    let e = env_of(&[
        ("SLURM_ARRAY_TASK_ID", "6"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
        ("SLURM_ARRAY_TASK_MIN", "0"),
        ("SLURM_ARRAY_TASK_STEP", "2"),
    ]);
    assert_eq!(resolve_shard("auto", None, &e).unwrap(), (4, 4));
    assert_eq!(resolve_shard("auto", Some(4), &e).unwrap(), (4, 4));
    assert!(resolve_shard("auto", Some(5), &e).is_err());
    let off_grid = env_of(&[
        ("SLURM_ARRAY_TASK_ID", "5"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
        ("SLURM_ARRAY_TASK_STEP", "2"),
    ]);
    assert!(resolve_shard("auto", None, &off_grid).is_err());
    // A 1-based array without SLURM_ARRAY_TASK_MIN: its last task is refused, by name.
    let e = env_of(&[
        ("SLURM_ARRAY_TASK_ID", "4"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
    ]);
    let m = resolve_shard("auto", None, &e).unwrap_err().to_string();
    assert!(m.contains("SLURM_ARRAY_TASK_MIN"), "{m}");
    // An ID without a count.
    let e = env_of(&[("SLURM_ARRAY_TASK_ID", "1")]);
    assert!(resolve_shard("auto", None, &e).is_err());
    // Slurm's variables come first.
    let e = env_of(&[
        ("SLURM_ARRAY_TASK_ID", "1"),
        ("SLURM_ARRAY_TASK_COUNT", "2"),
        ("JOB_COMPLETION_INDEX", "0"),
    ]);
    assert_eq!(resolve_shard("auto", None, &e).unwrap(), (2, 2));
}

#[test]
fn kubernetes_indexed_jobs_take_the_count_from_the_flag_or_the_environment() {
    let e = env_of(&[("JOB_COMPLETION_INDEX", "0")]);
    assert_eq!(resolve_shard("auto", Some(3), &e).unwrap(), (1, 3));
    let m = resolve_shard("auto", None, &e).unwrap_err().to_string();
    assert!(m.contains("--shard-count"), "{m}");
    let e = env_of(&[("JOB_COMPLETION_INDEX", "2"), (SHARD_COUNT_ENV, "3")]);
    assert_eq!(resolve_shard("auto", None, &e).unwrap(), (3, 3));
    assert_eq!(
        resolve_shard("auto", Some(5), &e).unwrap(),
        (3, 5),
        "the flag first"
    );
    let e = env_of(&[("JOB_COMPLETION_INDEX", "3"), (SHARD_COUNT_ENV, "3")]);
    assert!(resolve_shard("auto", None, &e).is_err(), "0-based");
    let e = env_of(&[("JOB_COMPLETION_INDEX", "x")]);
    assert!(resolve_shard("auto", Some(3), &e).is_err());
    assert!(resolve_shard("auto", Some(0), &e).is_err());
}

#[test]
fn explicit_shards_do_not_read_the_environment() {
    let e = env_of(&[("SLURM_ARRAY_TASK_ID", "9")]);
    assert_eq!(resolve_shard("2/3", None, &e).unwrap(), (2, 3));
    assert!(resolve_shard("2/3", Some(3), &e).is_err());
    assert!(resolve_shard("0/3", None, &e).is_err());
}

/// `merge` is `validate`'s subcommand, never a value: `--scenario merge` names a scenario (none
/// such here), and the batch's flags do not go with `merge`.
#[test]
fn merge_is_a_subcommand_and_not_a_value_of_scenario() {
    let (code, _, err) = common::twin(&["validate", "--scenario", "merge", "--seeds", "0..1"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("'merge' is neither a built-in scenario"),
        "{err}"
    );
    for args in [
        vec!["validate", "--scenario", "circle", "merge", "a.json"],
        vec!["validate", "merge", "--seeds", "0..1", "a.json"],
        vec!["validate", "merge"],
    ] {
        let (code, out, err) = common::twin(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty());
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
}
