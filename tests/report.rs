//! `twin report`: a short run through the library into a folder, then its figures: every PNG
//! decodes, has the size the report says, and is not blank; bad input is one line, exit 2.

mod common;
use common::twin;

use std::path::{Path, PathBuf};
use twin::sim::record::{write_distances, write_summary, write_trajectory};
use twin::sim::{run, PlantKind, RunConfig};
use twin::world::Scenario;

/// A fresh folder under the test target's scratch space.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `scenario` for `seconds` on the ideal plant and writes what `twin --out` writes.
fn short_run(scenario: &str, seconds: f64, dir: &Path) {
    let s = Scenario::builtin(scenario).unwrap();
    let config = RunConfig {
        plant: PlantKind::Ideal,
        time_limit: Some(seconds),
        ..RunConfig::default()
    };
    let r = run(&s, None, &config, &mut |_| true).unwrap();
    write_summary(dir, &r.summary).unwrap();
    write_trajectory(dir, &r.rows).unwrap();
    let names: Vec<String> = r.world.obstacles.iter().map(|o| o.name.clone()).collect();
    write_distances(dir, &names, &r.truth_steps).unwrap();
}

/// Share of pixels that are not (near) white, and the number of distinct colours.
fn ink(img: &image::RgbImage) -> (f64, usize) {
    let mut colours = std::collections::HashSet::new();
    let mut dark = 0usize;
    for p in img.pixels() {
        if p.0.iter().any(|&c| c < 200) {
            dark += 1;
        }
        if colours.len() < 64 {
            colours.insert(p.0);
        }
    }
    (dark as f64 / img.pixels().len() as f64, colours.len())
}

#[test]
fn report_draws_every_figure() {
    let dir = scratch("report_sphere");
    short_run("sphere", 2.0, &dir);
    let written = twin::report::report(&dir).unwrap();
    assert_eq!(written.len(), twin::report::FIGURES.len());
    for w in &written {
        let img = image::open(&w.path)
            .unwrap_or_else(|e| panic!("{} decodes: {e}", w.path.display()))
            .to_rgb8();
        assert_eq!(img.dimensions(), w.size, "{}", w.path.display());
        assert!(w.size.0 >= 1000 && w.size.1 >= 500, "{:?} readable", w.size);
        let (share, colours) = ink(&img);
        assert!(
            share > 0.01,
            "{}: {share} of pixels inked",
            w.path.display()
        );
        assert!(colours >= 4, "{}: {colours} colours", w.path.display());
    }
    // The obstacle figure has a chart per obstacle (and the ground) when distances.csv exists.
    let d = std::fs::read_to_string(dir.join("distances.csv")).unwrap();
    assert!(d.lines().next().unwrap().contains("obstacle:"));
    // The CLI draws the same, JSON on stdout.
    let (code, out, err) = twin(&["report", "--json", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["figures"].as_array().unwrap().len(), written.len());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn report_without_distances_still_draws() {
    let dir = scratch("report_circle");
    short_run("circle", 1.0, &dir);
    std::fs::remove_file(dir.join("distances.csv")).unwrap();
    let written = twin::report::report(&dir).unwrap();
    assert_eq!(written.len(), twin::report::FIGURES.len());
    let _ = std::fs::remove_dir_all(&dir);
}

/// One line on stderr naming the problem, exit 2.
fn bad(dir: &Path, what: &str) {
    let (code, out, err) = twin(&["report", "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "{what}: {out} {err}");
    assert_eq!(err.trim().lines().count(), 1, "{what}: one line: {err}");
    assert!(err.starts_with("error:"), "{what}: {err}");
}

#[test]
fn report_bad_input_exits_2() {
    let missing = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report_no_such_dir");
    let _ = std::fs::remove_dir_all(&missing);
    bad(&missing, "missing folder");

    let dir = scratch("report_bad");
    bad(&dir, "no summary.json");
    std::fs::write(dir.join("summary.json"), "{\"scenario\": \"x\"}").unwrap();
    bad(&dir, "no trajectory.csv");
    std::fs::write(dir.join("trajectory.csv"), "t_s,q1\n0.01,abc\n").unwrap();
    bad(&dir, "a cell is not a number");
    std::fs::write(dir.join("trajectory.csv"), "t_s,q1\n0.01,1,2\n").unwrap();
    bad(&dir, "a row too long");
    std::fs::write(dir.join("trajectory.csv"), "t_s,q1\n0.01,1\n").unwrap();
    bad(&dir, "columns missing");
    std::fs::write(dir.join("summary.json"), "not json").unwrap();
    bad(&dir, "malformed summary.json");
    let _ = std::fs::remove_dir_all(&dir);
}
