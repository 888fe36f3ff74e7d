//! The `twin` command as scripts use it: JSON on stdout, one-line errors, exit codes.

mod common;
use common::twin;
use std::f64::consts::PI;

#[test]
fn fk_json_gives_position_and_zyz() {
    let (code, out, _) = twin(&[
        "fk",
        "--json",
        "1.5707963267948966",
        "0",
        "0.39269908169872414",
        "0",
        "-2.443",
        "0",
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON alone on stdout");
    let p: Vec<f64> = v["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let want = [0.0944, -0.0956, 0.3855];
    for k in 0..3 {
        assert!((p[k] - want[k]).abs() < 1e-4);
    }
    assert_eq!(v["zyz"].as_array().unwrap().len(), 3);
}

/// `fk --urdf` computes with the file's arm, not the built-in one: tests/fixtures/long_arm.urdf
/// is a 6R arm of other link lengths whose joint origins are offsets along their parent's z
/// (0.1, 0.05, 0.2, 0.15, 0.05, 0.03 m) and whose axes are z, y, y, z, y, z, so its end effector
/// is worked out by hand: at q = (π/2, π/2, −π/2, 0, π/2, 0) joint 1 turns x to y, joint 2
/// lays the 0.2 m upper arm along +y, joint 3 stands the 0.15 + 0.05 m forearm back up, and
/// joint 5 lays the 0.03 m flange along +y: (0, 0.23, 0.35), ZYZ (π/2, π/2, 0). With joint 4 at
/// π/2 as well, the flange points along −x instead: (−0.03, 0.2, 0.35). The vendor-style file,
/// DH-equivalent to our arm, gives the built-in arm's answer at the same q ≠ 0.
#[test]
fn fk_with_another_urdf() {
    use std::f64::consts::FRAC_PI_2 as H;
    let fk = |urdf: Option<&std::path::Path>, q: [f64; 6]| -> (Vec<f64>, Vec<f64>) {
        let qs: Vec<String> = q.iter().map(|v| format!("{v:?}")).collect();
        let mut args = vec!["fk", "--json"];
        if let Some(u) = urdf {
            args.extend(["--urdf", u.to_str().unwrap()]);
        }
        args.extend(qs.iter().map(String::as_str));
        let (code, out, err) = twin(&args);
        assert_eq!(code, 0, "{args:?}: {err}");
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        let get = |k: &str| {
            v[k].as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect::<Vec<f64>>()
        };
        (get("position"), get("zyz"))
    };
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
    let long = common::fixture("long_arm.urdf");
    let qa = [H, H, -H, 0.0, H, 0.0];
    let (p, zyz) = fk(Some(&long), qa);
    assert!(close(&p, &[0.0, 0.23, 0.35]), "{p:?}");
    assert!(close(&zyz, &[H, H, 0.0]), "{zyz:?}");
    let qb = [H, H, -H, H, H, 0.7];
    let (p, _) = fk(Some(&long), qb);
    assert!(close(&p, &[-0.03, 0.2, 0.35]), "{p:?}");
    // The built-in arm is elsewhere at the same q.
    let (ours, _) = fk(None, qa);
    let d: f64 = ours
        .iter()
        .zip([0.0, 0.23, 0.35])
        .map(|(a, b)| (a - b).powi(2))
        .sum();
    assert!(d.sqrt() > 0.05, "the built-in arm at qa: {ours:?}");
    // A file equal to the built-in arm (other frames, the same kinematics) agrees with it.
    let vendor = common::fixture("vendor_style.urdf");
    let q = [0.4, -0.3, 0.9, 0.2, -1.1, 0.6];
    let (a, za) = fk(Some(&vendor), q);
    let (b, zb) = fk(None, q);
    assert!(close(&a, &b), "{a:?} vs {b:?}");
    assert!(close(&za, &zb), "{za:?} vs {zb:?}");
}

#[test]
fn fk_bad_input_exits_2_with_one_line() {
    let bad = common::fixture("does_not_exist.urdf");
    let cases: Vec<Vec<&str>> = vec![
        vec!["fk", "0", "0", "0", "0", "nan", "0"],
        vec!["fk", "0", "0", "3.0", "0", "0", "0"],
        vec!["fk", "0", "0", "0"],
        vec!["fk", "0", "0", "zero", "0", "0", "0"],
        vec![
            "fk",
            "--urdf",
            bad.to_str().unwrap(),
            "0",
            "0",
            "0",
            "0",
            "0",
            "0",
        ],
        vec!["no-such-command"],
    ];
    for args in cases {
        let (code, out, err) = twin(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?}: nothing on stdout");
        assert!(err.starts_with("error:"), "{args:?}: {err}");
    }
    let (_, _, err) = twin(&["fk", "0", "0", "0", "0", "nan", "0"]);
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.contains("joint 5"), "{err}");
}

#[test]
fn ik_bench_json_follows_the_interface() {
    let (code, out, _) = twin(&["ik-bench", "--json", "--horizon", "5"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON alone on stdout");
    let rows = v["rows"].as_array().unwrap();
    // Ideal plant: 2 weight sets × 2 backends; plus the physics plant at M = 5, the same four.
    assert_eq!(rows.len(), 8);
    assert_eq!(rows.iter().filter(|r| r["plant"] == "physics").count(), 4);
    for r in rows {
        assert!(r["plant"] == "ideal" || r["plant"] == "physics");
        assert!(["thesis", "tuned"].contains(&r["weights"].as_str().unwrap()));
        assert!(["active-set", "clarabel"].contains(&r["solver"].as_str().unwrap()));
        assert_eq!(r["horizon"], 5);
        for axis in ["x", "y", "z", "phi", "theta", "psi"] {
            assert!(r["mse"][axis].as_f64().unwrap() >= 0.0);
            assert!(r["thesis"]["mse"][axis].as_f64().unwrap() > 0.0);
        }
        assert!(r["time_per_iter_us"].as_f64().unwrap() > 0.0);
        assert!(r["total_time_s"].as_f64().unwrap() > 0.0);
        assert_eq!(r["iterations"], 1000);
        assert!(r["thesis"]["time_per_iter_us"].as_f64().unwrap() > 0.0);
    }
    assert!(v["weight_values"]["tuned"]["w"].as_array().is_some());
}

#[test]
fn ik_bench_rejects_an_unknown_solver() {
    let (code, out, err) = twin(&["ik-bench", "--solver", "quadprog"]);
    assert_eq!(code, 2);
    assert!(out.is_empty());
    assert!(
        err.contains("quadprog") && err.lines().count() == 1,
        "{err}"
    );
}

#[test]
fn bench_quick_json_lists_every_figure() {
    // Timings are not asserted (no wall-clock assertions in tests): names, units and shape only.
    let (code, out, err) = twin(&["bench", "--json", "--quick"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON alone on stdout");
    let figs = v["figures"].as_array().expect("figures");
    let names: Vec<&str> = figs.iter().map(|f| f["name"].as_str().unwrap()).collect();
    for want in [
        "fk",
        "lidar scan",
        "polytope",
        "planner call",
        "mpc step M=5 active-set",
        "mpc step M=5 clarabel",
        "mpc step M=10 active-set",
        "physics step",
        "real-time factor cluttered",
        "mpc step p99 cluttered",
    ] {
        assert!(names.contains(&want), "figure {want} in {names:?}");
    }
    for f in figs {
        assert!(f["median"].is_number() && f["unit"].is_string(), "{f}");
        assert!(
            f.get("goal").is_some() && f.get("baseline").is_some(),
            "{f}"
        );
        if let Some(b) = f["baseline"].as_object() {
            assert!(b["name"].is_string() && b["median"].is_number() && b["unit"].is_string());
        }
    }
    let m5 = figs
        .iter()
        .find(|f| f["name"] == "mpc step M=5 active-set")
        .unwrap();
    assert_eq!(m5["baseline"]["name"], "mpc step M=5 clarabel");
    let rtf = figs
        .iter()
        .find(|f| f["name"] == "real-time factor cluttered")
        .unwrap();
    assert_eq!(rtf["unit"], "x");
    assert_eq!(
        rtf["baseline"]["name"],
        "real-time factor cluttered, with the world model"
    );
}

#[test]
fn bench_scaling_quick_json_gives_every_series_with_a_finite_exponent() {
    // Timings are not asserted: names, sizes, shape and that the fit is a number.
    let (code, out, err) = twin(&["bench", "--scaling", "--quick", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON alone on stdout");
    let series = v["scaling"].as_array().expect("scaling");
    let want = [
        ("mpc step vs horizon", "horizon", vec![5, 10, 15, 20]),
        ("lidar scan vs rays", "rays", vec![2232, 8784]),
        ("lidar scan vs obstacles", "obstacles", vec![5, 14, 30, 60]),
        ("map update vs rays", "rays", vec![2232, 8784]),
        ("map update vs obstacles", "obstacles", vec![5, 14, 30, 60]),
        (
            "polytope vs points",
            "points",
            vec![250, 500, 1000, 2000, 4000],
        ),
    ];
    assert_eq!(series.len(), want.len(), "{out}");
    for (s, (name, x_name, xs)) in series.iter().zip(&want) {
        assert_eq!(s["name"], *name);
        assert_eq!(s["x_name"], *x_name);
        let points = s["points"].as_array().expect("points");
        let got: Vec<u64> = points.iter().map(|p| p["x"].as_u64().unwrap()).collect();
        assert_eq!(got, xs.iter().map(|&x| x as u64).collect::<Vec<_>>(), "{s}");
        for p in points {
            let m = p["median_us"].as_f64().expect("median_us");
            assert!(m.is_finite() && m > 0.0, "{p}");
            assert_eq!(p.get("solved").is_some(), *x_name == "horizon", "{p}");
        }
        assert!(s["exponent"].as_f64().is_some_and(f64::is_finite), "{s}");
    }
}

/// A scratch folder of this test process.
fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("twin-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn enum_flags_take_their_names_and_reject_others_in_one_line() {
    let dir = scratch("enums");
    let d = dir.to_str().unwrap();
    let (code, out, err) = twin(&[
        "--scenario",
        "circle",
        "--time-limit",
        "0.02",
        "--out",
        d,
        "--json",
        "--plant",
        "ideal",
        "--solver",
        "clarabel",
        "--link-model",
        "joint-origins",
    ]);
    assert_eq!(code, 1, "0.02 s is too short to reach the target: {err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON alone on stdout");
    assert_eq!(v["config"]["plant"], "ideal");
    assert_eq!(v["config"]["solver"], "clarabel");
    assert_eq!(v["config"]["mpc"]["link_model"], "joint-origins");
    let _ = std::fs::remove_dir_all(&dir);
    for (flag, bad, names) in [
        ("--plant", "quantum", "physics, ideal"),
        ("--solver", "magic", "active-set, clarabel"),
        ("--link-model", "points", "joint-origins, segments"),
    ] {
        let (code, out, err) = twin(&["--scenario", "circle", flag, bad]);
        assert_eq!(code, 2, "{flag}: {err}");
        assert!(out.is_empty(), "{flag}: nothing on stdout");
        assert_eq!(err.lines().count(), 1, "{flag}: one line: {err}");
        assert!(
            err.starts_with("error:") && err.contains(flag) && err.contains(bad),
            "{flag}: {err}"
        );
        assert!(err.contains(names), "{flag}: the possible values: {err}");
    }
}

/// The lines of TOML section `[name]` of `text` (up to the next section).
fn toml_section<'a>(text: &'a str, name: &str) -> Vec<&'a str> {
    let head = format!("[{name}]");
    text.lines()
        .skip_while(|l| l.trim() != head)
        .skip(1)
        .take_while(|l| !l.trim_start().starts_with('['))
        .collect()
}

#[test]
fn config_prints_a_preset() {
    let (code, out, err) = twin(&["config", "--preset", "thesis"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        toml_section(&out, "lidar").contains(&"period = 0.5"),
        "[lidar] period of the thesis: {out}"
    );
    assert!(
        toml_section(&out, "mpc").contains(&"link_model = \"joint-origins\""),
        "[mpc] link_model of the thesis: {out}"
    );
    let thesis: toml::Value = toml::from_str(&out).expect("valid TOML");
    let (code, out, _) = twin(&["config"]);
    assert_eq!(code, 0);
    assert!(
        toml_section(&out, "lidar").contains(&"period = 0.0"),
        "{out}"
    );
    let default: toml::Value = toml::from_str(&out).expect("valid TOML");
    assert_ne!(thesis, default);
    let (_, named, _) = twin(&["config", "--preset", "default"]);
    assert_eq!(named, out, "--preset default is the default");
}

#[test]
fn run_flags_start_from_the_preset() {
    let dir = scratch("preset");
    let d = dir.to_str().unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["--scenario", "circle", "--time-limit", "0.04", "--out", d];
        args.extend_from_slice(&["--json", "--preset", "thesis"]);
        args.extend_from_slice(extra);
        let (code, out, err) = twin(&args);
        assert_eq!(
            code, 1,
            "0.04 s is too short to reach the target: {extra:?}: {err}"
        );
        let file = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
        let v: serde_json::Value = serde_json::from_str(&file).unwrap();
        let printed: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(v, printed, "{extra:?}: the printed summary is the file's");
        v
    };
    // An absent flag leaves the preset's value.
    let v = run(&[]);
    assert_eq!(v["lidar_period_s"], 0.5);
    assert_eq!(v["config"]["lidar"]["period"], 0.5);
    assert_eq!(v["config"]["mpc"]["link_model"], "joint-origins");
    assert_eq!(v["config"]["planner"]["inflate_returns"], false);
    // A named flag overrides the preset, and --set overrides both.
    let v = run(&["--lidar-period", "0.25", "--link-model", "segments"]);
    assert_eq!(v["lidar_period_s"], 0.25);
    assert_eq!(v["config"]["mpc"]["link_model"], "segments");
    let v = run(&["--lidar-period", "0.25", "--set", "lidar.period=0.1"]);
    assert_eq!(v["lidar_period_s"], 0.1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unknown_preset_exits_2_with_one_line() {
    for args in [
        vec!["config", "--preset", "nope"],
        vec!["--scenario", "circle", "--preset", "nope"],
        vec![
            "validate",
            "--scenario",
            "circle",
            "--seeds",
            "0..1",
            "--preset",
            "nope",
        ],
    ] {
        let (code, out, err) = twin(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?}: nothing on stdout");
        assert_eq!(err.lines().count(), 1, "{args:?}: one line: {err}");
        assert!(
            err.starts_with("error:") && err.contains("--preset") && err.contains("nope"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn exit_codes_tell_bad_input_from_other_failures() {
    use twin::Error;
    let io = || std::io::Error::other("test");
    let cases: Vec<(Error, i32)> = vec![
        (
            Error::Io {
                path: "in.toml".into(),
                source: io(),
            },
            2,
        ),
        (
            Error::UrdfParse {
                origin: "a.urdf".into(),
                message: "m".into(),
            },
            2,
        ),
        (
            Error::Chain {
                origin: "a.urdf".into(),
                message: "m".into(),
            },
            2,
        ),
        (
            Error::JointValue {
                joint: 5,
                name: "joint5".into(),
                message: "m".into(),
            },
            2,
        ),
        (Error::invalid("--horizon", "m"), 2),
        (
            Error::Scenario {
                file: "f".into(),
                field: "k".into(),
                message: "m".into(),
            },
            2,
        ),
        (Error::Geometry("m".into()), 2),
        (Error::Render("no graphics adapter".into()), 2),
        (Error::write("out/summary.json", io()), 3),
        (Error::serialize("summary", "m"), 3),
        (Error::RenderFailed("device lost".into()), 3),
        (Error::Internal("m".into()), 3),
    ];
    for (e, code) in cases {
        assert_eq!(e.exit_code(), code, "{e}");
    }
    assert!(Error::Io {
        path: "in.toml".into(),
        source: io()
    }
    .to_string()
    .starts_with("cannot read in.toml"));
    assert!(Error::write("out/x", io())
        .to_string()
        .starts_with("cannot write out/x"));
}

#[test]
fn an_unwritable_output_exits_3_and_a_missing_input_2() {
    // A regular file where a folder should be: nothing can be created below it.
    let dir = scratch("unwritable");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "").unwrap();
    let below = file.join("sub");
    let below = below.to_str().unwrap();
    let ok_out = dir.join("out");
    let ok_out = ok_out.to_str().unwrap();
    let run = [
        "--scenario",
        "circle",
        "--plant",
        "ideal",
        "--time-limit",
        "0.02",
    ];
    for (args, what) in [
        (vec!["--out", below], "--out"),
        (vec!["--out", ok_out, "--export-qp", below], "--export-qp"),
        (
            vec!["workspace", "--step", "1.0", "--out", below],
            "workspace --out",
        ),
    ] {
        let args: Vec<&str> = if args[0] == "workspace" {
            args
        } else {
            run.iter().copied().chain(args).collect()
        };
        let (code, _, err) = twin(&args);
        assert_eq!(code, 3, "{what}: {err}");
        let last = err.lines().last().unwrap_or("");
        assert!(
            last.starts_with("error: cannot write") && last.contains("a-file"),
            "{what}: {err}"
        );
    }
    let missing = dir.join("missing.toml");
    let m = missing.to_str().unwrap();
    let (code, _, err) = twin(&["fk", "--urdf", m, "0", "0", "0", "0", "0", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.starts_with("error: cannot read"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn fk_at_the_zyz_singularity_gives_psi_zero() {
    // q2 + q3 + q4 = π/2, q5 = 0: the tool axis points up (θ = 0); −π/2: down (θ = π).
    for (q4, theta) in [("1.5707963267948966", 0.0), ("-1.5707963267948966", PI)] {
        let (code, out, err) = twin(&["fk", "--json", "0.3", "0", "0", q4, "0", "0.4"]);
        assert_eq!(code, 0, "{err}");
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        let zyz: Vec<f64> = v["zyz"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(zyz[1], theta, "{out}");
        assert_eq!(zyz[2], 0.0, "{out}");
        // The three angles rebuild the end effector's rotation.
        let r = twin::robot::kinematics::rotation_from_zyz(&nalgebra::Vector3::new(
            zyz[0], zyz[1], zyz[2],
        ));
        let chain = twin::robot::Chain::mycobot280();
        let q4: f64 = q4.parse().unwrap();
        let fk = chain.fk(&twin::robot::JointVector::from_row_slice(&[
            0.3, 0.0, 0.0, q4, 0.0, 0.4,
        ]));
        assert!((r - fk.ee().rotation.matrix()).amax() < 1e-12, "{out}");
    }
}

/// Regression: `twin scenarios --json | head -c 10` panicked with "failed printing to stdout:
/// Broken pipe" (exit 101). A reader that goes away ends the program quietly with status 0.
#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    for args in [&["scenarios", "--json"][..], &["config"][..]] {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_twin"))
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // The pipe's reading end goes away before twin writes (`head` that has had enough):
        // every write of twin's then fails with a broken pipe.
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// Regressions: `--seeds 0..18446744073709551615` panicked with a capacity overflow,
/// `0..10000000000` tried to allocate 19 TB, `--jobs 100000` started 100 000 threads. Each is
/// now a one-line error naming the flag, exit 2, at once.
#[test]
fn huge_seed_ranges_and_thread_counts_are_refused_by_name() {
    for (args, flag) in [
        (&["--seeds", "0..18446744073709551615"][..], "--seeds"),
        (&["--seeds", "0..10000000000"][..], "--seeds"),
        (&["--seeds", "0..2", "--jobs", "100000"][..], "--jobs"),
    ] {
        let mut all = vec!["validate", "--scenario", "circle"];
        all.extend_from_slice(args);
        let t0 = std::time::Instant::now();
        let (code, out, err) = twin(&all);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains(flag) && err.lines().count() == 1,
            "{args:?}: {err}"
        );
        assert!(out.is_empty());
        assert!(
            t0.elapsed().as_secs() < 20,
            "{args:?} took {:?}",
            t0.elapsed()
        );
    }
    // A shard of a huge range is a range like any other.
    let s = twin::sim::validate::shard(0..u64::MAX, (3, 100_000_000_000_000));
    assert!((184_467..=184_468).contains(&(s.end - s.start)));
}
