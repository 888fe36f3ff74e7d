//! `--export-qp`: the exported QPs of a short run hold what the controller solved: the stored
//! solution satisfies the stored constraints, and clarabel on the same data (H, c, A, b, lb, ub)
//! does not find a better objective.

mod common;
use common::twin;

use std::path::{Path, PathBuf};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use twin::sim::qp_export::{QpExporter, QpRecord};
use twin::sim::{run, PlantKind, RunConfig};
use twin::world::Scenario;

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Column-major CSC of a dense matrix (rows of `n`), keeping only the upper triangle if asked.
fn csc(rows: &[Vec<f64>], n: usize, upper: bool) -> CscMatrix<f64> {
    let m = rows.len();
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for j in 0..n {
        for (i, row) in rows.iter().enumerate() {
            if (!upper || i <= j) && row[j] != 0.0 {
                rowval.push(i);
                nzval.push(row[j]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// Clarabel's minimum of the exported problem: A x ≤ b, x ≤ ub, −x ≤ −lb.
fn clarabel_objective(r: &QpRecord) -> f64 {
    let n = r.n;
    let mut a = r.a.clone();
    let mut b = r.b.clone();
    for j in 0..n {
        let mut e = vec![0.0; n];
        e[j] = 1.0;
        a.push(e.clone());
        b.push(r.ub[j]);
        e[j] = -1.0;
        a.push(e);
        b.push(-r.lb[j]);
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .unwrap();
    let cones = [SupportedConeT::NonnegativeConeT(b.len())];
    let mut s = DefaultSolver::new(
        &csc(&r.h, n, true),
        &r.c,
        &csc(&a, n, false),
        &b,
        &cones,
        settings,
    )
    .unwrap();
    s.solve();
    assert!(
        matches!(
            s.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ),
        "step {}: clarabel {:?}",
        r.step,
        s.solution.status
    );
    s.solution.obj_val
}

fn objective(r: &QpRecord, x: &[f64]) -> f64 {
    let hx: Vec<f64> =
        r.h.iter()
            .map(|row| row.iter().zip(x).map(|(a, b)| a * b).sum())
            .collect();
    x.iter()
        .zip(&hx)
        .zip(&r.c)
        .map(|((x, hx), c)| 0.5 * x * hx + c * x)
        .sum()
}

#[test]
fn exported_qps_are_solved_optimally() {
    let dir = scratch("qp_export_sphere");
    let s = Scenario::builtin("sphere").unwrap();
    let config = RunConfig {
        plant: PlantKind::Ideal,
        time_limit: Some(0.6),
        ..RunConfig::default()
    };
    let mut ex = QpExporter::new(&dir, 3, 20).unwrap();
    let ts = config.mpc.ts;
    run(&s, None, &config, &mut |v| {
        if let Some(m) = v.mpc.as_ref() {
            ex.record(v.k, v.t - ts, m).unwrap();
        }
        true
    })
    .unwrap();
    assert_eq!(ex.written(), 20);
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let r: QpRecord = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(r.schema, twin::sim::qp_export::SCHEMA);
        assert_eq!(r.step % 3, 0);
        assert_eq!((r.h.len(), r.c.len(), r.x.len()), (r.n, r.n, r.n));
        assert_eq!((r.a.len(), r.b.len(), r.row_kind.len()), (r.m, r.m, r.m));
        assert!(r.a.iter().all(|row| row.len() == r.n));
        assert!(r.solve_us > 0.0 && r.step_us >= r.solve_us);
        if r.fallback {
            continue; // x is the braking sequence, not the QP's solution
        }
        // Feasible: A x ≤ b and the bounds, to the controller's acceptance tolerance.
        for (row, b) in r.a.iter().zip(&r.b) {
            let ax: f64 = row.iter().zip(&r.x).map(|(a, x)| a * x).sum();
            assert!(
                ax - b <= 1e-6,
                "{}: row violated by {}",
                path.display(),
                ax - b
            );
        }
        for ((x, lo), hi) in r.x.iter().zip(&r.lb).zip(&r.ub) {
            assert!(*x >= lo - 1e-9 && *x <= hi + 1e-9);
        }
        let f = objective(&r, &r.x);
        assert!(
            (f - r.objective).abs() <= 1e-9 * (1.0 + f.abs()),
            "stored objective"
        );
        // Optimal: clarabel on the same data does no better (relative 1e-6).
        let g = clarabel_objective(&r);
        assert!(
            f <= g + 1e-6 * (1.0 + g.abs()),
            "{}: ours {f}, clarabel {g}",
            path.display()
        );
        checked += 1;
    }
    assert!(checked >= 15, "only {checked} QPs without fallback");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cli_export_qp_writes_files() {
    let out = scratch("qp_export_cli_out");
    let dir = scratch("qp_export_cli");
    let (code, _, err) = twin(&[
        "--scenario",
        "circle",
        "--plant",
        "ideal",
        "--time-limit",
        "0.1",
        "--out",
        out.to_str().unwrap(),
        "--export-qp",
        dir.to_str().unwrap(),
        "--export-qp-max",
        "4",
    ]);
    assert_eq!(code, 1, "0.1 s is too short to reach the target: {err}");
    let n = std::fs::read_dir(&dir).unwrap().count();
    assert_eq!(n, 4);
    assert!(dir.join("qp_00000.json").exists());
    let (code, _, err) = twin(&[
        "--scenario",
        "circle",
        "--export-qp",
        dir.to_str().unwrap(),
        "--export-qp-every",
        "0",
    ]);
    assert_eq!(code, 2, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&out);
}

/// `twin qp-bench DIR` re-solves every exported QP: one entry per file, the cold re-solve at the
/// controller's objective, warm starts that follow the exported row identities, and a clear
/// exit 2 for a folder without QPs or a broken file.
#[test]
fn qp_bench_resolves_the_exported_qps() {
    let out = scratch("qp_bench_out");
    let dir = scratch("qp_bench");
    let (code, _, err) = twin(&[
        "--scenario",
        "dynamic",
        "--time-limit",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--export-qp",
        dir.to_str().unwrap(),
        "--export-qp-max",
        "200",
    ]);
    assert_eq!(code, 1, "2 s is too short for the dynamic scenario: {err}");
    let (code, text, err) = twin(&["qp-bench", dir.to_str().unwrap(), "--json", "--reps", "3"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(text.trim()).expect("JSON alone");
    assert_eq!(v["qps"], 200);
    assert_eq!(v["per_qp"].as_array().unwrap().len(), 200);
    assert_eq!(v["per_qp"][0]["file"], "qp_00000.json");
    for k in ["cold", "warm"] {
        let m = v[k]["median_us"].as_f64().unwrap();
        let p = v[k]["p95_us"].as_f64().unwrap();
        assert!(m > 0.0 && m <= p, "{k}: median {m}, p95 {p}");
    }
    let gaps: Vec<f64> = v["per_qp"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|q| q["objective_gap"].as_f64())
        .collect();
    assert!(gaps.len() >= 150, "only {} QPs compared", gaps.len());
    assert!(gaps.iter().all(|g| *g < 1e-9), "{gaps:?}");
    // Consecutive steps: the warm start carries active rows over, so it needs fewer
    // iterations in all than the cold solves (measured: 4795 against 5969).
    let sum = |key: &str| -> u64 {
        v["per_qp"]
            .as_array()
            .unwrap()
            .iter()
            .map(|q| q[key].as_u64().unwrap())
            .sum()
    };
    assert!(
        sum("warm_iterations") < sum("iterations"),
        "warm {} against cold {}",
        sum("warm_iterations"),
        sum("iterations")
    );
    // Bad input: an empty folder, a broken file.
    let empty = scratch("qp_bench_empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (code, _, err) = twin(&["qp-bench", empty.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no *.json QP files"), "{err}");
    std::fs::write(empty.join("qp_00000.json"), "{\"schema\": \"twin-qp/1\"}").unwrap();
    let (code, _, err) = twin(&["qp-bench", empty.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("qp_00000.json") && err.lines().count() == 1,
        "{err}"
    );
    for d in [&dir, &out, &empty] {
        let _ = std::fs::remove_dir_all(d);
    }
}
