//! Bad input on the command line, through the real binary (issue 22): negative numbers are
//! values and the error names the flag, output folders are refused before the run, a run's
//! records are replaced whole or not at all, and every command-line error is one line.

use crate::common::twin;
use std::path::{Path, PathBuf};

/// A fresh scratch folder of this test process.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("twin-bad-input-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch folder");
    d
}

/// The non-empty lines of `text`.
fn lines(text: &str) -> Vec<&str> {
    text.lines().filter(|l| !l.trim().is_empty()).collect()
}

/// Asserts that `args` fail with `code`, nothing on stdout and exactly one stderr line that
/// starts with "error:" and contains every one of `names`; returns that line.
fn one_error(args: &[&str], code: i32, names: &[&str]) -> String {
    one_error_of(args, twin(args), code, names)
}

/// [`one_error`] of the outcome `(c, out, err)` of `args`.
fn one_error_of(
    args: &[&str],
    (c, out, err): (i32, String, String),
    code: i32,
    names: &[&str],
) -> String {
    assert_eq!(c, code, "{args:?}: {err}");
    assert!(out.is_empty(), "{args:?}: nothing on stdout: {out}");
    let l = lines(&err);
    assert_eq!(l.len(), 1, "{args:?}: one stderr line: {err}");
    assert!(l[0].starts_with("error:"), "{args:?}: {err}");
    for n in names {
        assert!(l[0].contains(n), "{args:?}: names {n}: {err}");
    }
    l[0].to_string()
}

/// The files of `dir` whose names end in `.tmp` (leftover temporaries).
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".tmp") || n.starts_with(".twin-write-probe"))
                .collect()
        })
        .unwrap_or_default()
}

/// A short run of `circle` on the ideal plant (0.02 s simulated) into `out`.
fn short_run(out: &str) -> Vec<&str> {
    vec![
        "--scenario",
        "circle",
        "--plant",
        "ideal",
        "--time-limit",
        "0.02",
        "--out",
        out,
    ]
}

#[test]
fn negative_numbers_are_values_and_the_error_names_the_flag() {
    let dir = scratch("negative");
    let ws = dir.join("ws.json");
    let ws = ws.to_str().unwrap();
    let run = |extra: &[&'static str]| {
        let mut a = vec!["--scenario", "circle"];
        a.extend_from_slice(extra);
        a
    };
    let validate = |extra: &[&'static str]| {
        let mut a = vec!["validate", "--scenario", "circle", "--seeds", "0..2"];
        a.extend_from_slice(extra);
        a
    };
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (run(&["--seed", "-1"]), "--seed"),
        (run(&["--horizon", "-3"]), "--horizon"),
        (run(&["--lidar-period", "-1"]), "--lidar-period"),
        (run(&["--lidar-period", "-inf"]), "--lidar-period"),
        (run(&["--goal-tolerance", "-1"]), "--goal-tolerance"),
        (run(&["--time-limit", "-inf"]), "--time-limit"),
        (run(&["--time-limit", "-2.5"]), "--time-limit"),
        (run(&["--frame-every", "-1"]), "--frame-every"),
        (run(&["--size", "-1x720"]), "--size"),
        (run(&["--export-qp-every", "-1"]), "--export-qp-every"),
        (run(&["--export-qp-max", "-1"]), "--export-qp-max"),
        (validate(&["--jobs", "-1"]), "--jobs"),
        (validate(&["--horizon", "-1"]), "--horizon"),
        (validate(&["--time-limit", "-1"]), "--time-limit"),
        (validate(&["--shard", "-1/2"]), "--shard"),
        (
            vec!["validate", "--scenario", "circle", "--seeds", "-1..2"],
            "--seeds",
        ),
        (
            vec!["scenarios", "--check", "circle", "--seed", "-1"],
            "--seed",
        ),
        (
            vec!["workspace", "--directions", "-1", "--out", ws],
            "--directions",
        ),
        (vec!["workspace", "--step", "-1", "--out", ws], "--step"),
        (vec!["ik-bench", "--horizon", "-1"], "--horizon"),
        (vec!["fk", "0", "0", "-inf", "0", "0", "0"], "Q3"),
        (vec!["fk", "-1e9", "0", "0", "0", "0", "0"], "Q1"),
    ];
    for (args, flag) in &cases {
        let line = one_error(args, 2, &[flag]);
        assert!(
            !line.contains("unexpected argument"),
            "{args:?}: a value, not a flag: {line}"
        );
    }
    // -inf reaches the joint check, which names the argument and the problem.
    let line = one_error(&["fk", "0", "0", "-inf", "0", "0", "0"], 2, &["Q3"]);
    assert!(line.contains("not a finite number"), "{line}");
    assert!(!ws_exists(&dir), "no workspace was written");
    // Valid negative values still work, flags before or after them.
    for args in [
        vec!["fk", "--json", "0", "0", "-1", "0", "0", "0"],
        vec!["fk", "0", "0", "-1", "0", "0", "-0.5", "--json"],
    ] {
        let (code, out, err) = twin(&args);
        assert_eq!(code, 0, "{args:?}: {err}");
        let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON");
        assert!(v["position"][0].is_f64(), "{args:?}: {out}");
    }
    // --set KEY=-1 is still a settings value, checked by key.
    one_error(
        &run(&["--set", "planner.d_security=-1"]),
        2,
        &["planner.d_security", "-1"],
    );
    // A huge value is quoted with an exponent, not as the 301 digits of its plain form.
    let line = one_error(
        &run(&["--set", "planner.d_security=1e300"]),
        2,
        &["planner.d_security = 1e300"],
    );
    assert!(line.len() < 120, "{line}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Whether the scratch folder holds a written workspace.
fn ws_exists(dir: &Path) -> bool {
    dir.join("ws.json").exists()
}

#[test]
fn output_folders_are_refused_before_the_run() {
    let dir = scratch("folders");
    let file = dir.join("a-file");
    std::fs::write(&file, "keep").unwrap();
    let good = dir.join("good");
    let long = dir.join("x".repeat(300));
    let below = file.join("sub");
    let (f, g, l, b) = (
        file.to_str().unwrap(),
        good.to_str().unwrap(),
        long.to_str().unwrap(),
        below.to_str().unwrap(),
    );
    // `cluttered` with its own time limit: a run of tens of simulated seconds, which none of
    // these may start.
    let run = |extra: &[&str]| {
        let mut a = vec!["--scenario", "cluttered"];
        a.extend_from_slice(extra);
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let mut cases: Vec<(Vec<String>, &str)> = vec![
        (run(&["--out", f]), "a-file"),
        (run(&["--out", b]), "a-file"),
        (run(&["--out", l]), "xxxx"),
        (run(&["--out", g, "--frames", f]), "a-file"),
        (run(&["--out", g, "--frames", b]), "a-file"),
        (run(&["--out", g, "--export-qp", f]), "a-file"),
        (run(&["--out", g, "--export-qp", l]), "xxxx"),
    ];
    if Path::new("/proc/self").exists() {
        cases.push((
            run(&["--out", g, "--frames", "/proc/twin-x"]),
            "/proc/twin-x",
        ));
        cases.push((run(&["--out", "/proc/twin-x"]), "/proc/twin-x"));
    }
    let ws = file.join("ws.json");
    let ws_dir = dir.join("ws-is-a-folder");
    std::fs::create_dir_all(&ws_dir).unwrap();
    // Below a file (the message names the file) and at a folder (it names the folder).
    let ws_dir_name = ws_dir.to_str().unwrap();
    for (out, names) in [(ws.to_str().unwrap(), "a-file"), (ws_dir_name, ws_dir_name)] {
        let args = ["workspace", "--out", out].map(String::from).to_vec();
        cases.push((args, names));
    }
    for (args, names) in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let outcome = twin(&args);
        // Without a graphics adapter --frames is refused first (exit 2, nothing written).
        let no_adapter = outcome.0 == 2 && outcome.2.contains("mesa-vulkan-drivers");
        if !(args.contains(&"--frames") && no_adapter) {
            let line = one_error_of(&args, outcome, 3, &["cannot write", names]);
            assert!(!line.contains("cannot read"), "{args:?}: {line}");
        }
        assert!(
            !good.join("summary.json").exists(),
            "{args:?}: refused before the run, nothing written"
        );
        assert!(
            !good.join("frame_00000.png").exists(),
            "{args:?}: no frames"
        );
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep");
    assert!(temporaries(&good).is_empty(), "{:?}", temporaries(&good));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_records_are_replaced_whole_or_not_at_all() {
    let dir = scratch("records");
    let d = dir.to_str().unwrap();
    // An old run's files, and trajectory.csv's target a folder: the new run cannot be written
    // whole, so the old files stay as they were.
    std::fs::write(dir.join("summary.json"), "old summary").unwrap();
    std::fs::create_dir_all(dir.join("trajectory.csv")).unwrap();
    one_error(&short_run(d), 3, &["cannot write", "trajectory.csv"]);
    assert_eq!(
        std::fs::read_to_string(dir.join("summary.json")).unwrap(),
        "old summary"
    );
    assert!(!dir.join("distances.csv").exists(), "no new distances.csv");
    assert!(temporaries(&dir).is_empty(), "{:?}", temporaries(&dir));
    // The last file renamed but one: no earlier file is replaced either.
    std::fs::remove_dir(dir.join("trajectory.csv")).unwrap();
    std::fs::write(dir.join("trajectory.csv"), "old trajectory").unwrap();
    std::fs::create_dir_all(dir.join("distances.csv")).unwrap();
    one_error(&short_run(d), 3, &["cannot write", "distances.csv"]);
    for (f, old) in [
        ("summary.json", "old summary"),
        ("trajectory.csv", "old trajectory"),
    ] {
        assert_eq!(std::fs::read_to_string(dir.join(f)).unwrap(), old, "{f}");
    }
    assert!(temporaries(&dir).is_empty(), "{:?}", temporaries(&dir));
    // Writable again: all three are replaced.
    std::fs::remove_dir(dir.join("distances.csv")).unwrap();
    let (code, out, err) = twin(&short_run(d));
    assert_eq!(code, 1, "0.02 s is too short to reach the target: {err}");
    assert!(out.contains("wrote"), "{out}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
            .expect("a new summary.json");
    assert_eq!(summary["scenario"], "circle");
    for f in ["trajectory.csv", "distances.csv"] {
        let text = std::fs::read_to_string(dir.join(f)).unwrap();
        assert!(text.starts_with("t_s,"), "{f}: {text:.40}");
    }
    assert!(temporaries(&dir).is_empty(), "{:?}", temporaries(&dir));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn command_line_errors_are_one_line() {
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (vec!["no-such-command"], vec!["no-such-command"]),
        (vec!["valdate"], vec!["valdate", "tip:", "validate"]),
        (vec!["validate"], vec!["--scenario", "--seeds"]),
        (vec!["validate", "--scenario", "circle"], vec!["--seeds"]),
        (vec!["workspace"], vec!["--out"]),
        (vec!["report"], vec!["--out"]),
        (vec!["fk", "0", "0", "0"], vec!["<Q4>", "<Q6>"]),
        (
            vec!["fk", "0", "0", "0", "0", "0", "x"],
            vec!["<Q6>", "'x'"],
        ),
        (
            vec!["--scenario", "circle", "--plant", "quantum"],
            vec!["--plant", "physics, ideal"],
        ),
        (
            vec!["config", "--preset", "nope"],
            vec!["--preset", "default, thesis"],
        ),
        (
            vec!["--scenario", "circle", "validate", "--seeds", "0..1"],
            vec!["validate", "--scenario"],
        ),
        (
            vec!["--scenario", "circle", "--seed", "1", "--seed", "2"],
            vec!["--seed"],
        ),
        (vec!["--scenario"], vec!["--scenario"]),
        (
            vec!["--scenrio", "circle"],
            vec!["--scenrio", "tip:", "--scenario"],
        ),
        (vec!["--json=1", "--scenario", "circle"], vec!["--json"]),
        (
            vec![
                "validate",
                "--scenario",
                "circle",
                "--seeds",
                "0..1",
                "--jobs",
                "1.5",
            ],
            vec!["--jobs", "1.5"],
        ),
        (
            vec!["--scenario", "circle", "--time-limit", "--json"],
            vec!["--time-limit"],
        ),
    ];
    for (args, names) in &cases {
        let line = one_error(args, 2, names);
        assert!(
            !line.contains("Usage") && !line.contains("--help"),
            "{args:?}: no usage block: {line}"
        );
    }
    // --set: every bad pair names its key.
    for (kv, key) in [
        ("nosuch=1", "nosuch"),
        ("planner.nosuch=1", "planner.nosuch"),
        ("planner.d_security=abc", "planner.d_security"),
        ("planner.d_security=nan", "planner.d_security"),
        ("planner.d_security=inf", "planner.d_security"),
        ("body_margin=-0.01", "body_margin"),
        ("mpc.horizon=-1", "mpc.horizon"),
        ("map.enabled=2", "map.enabled"),
        ("planner.d_security", "planner.d_security"),
    ] {
        one_error(&["--scenario", "circle", "--set", kv], 2, &[key]);
    }
}
