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

/// Rewrites column `col` of `dir/trajectory.csv` as `f(t)`.
fn rewrite_column(dir: &Path, col: &str, f: impl Fn(f64) -> f64) {
    let path = dir.join("trajectory.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let names: Vec<&str> = header.split(',').collect();
    let (it, ic) = (
        names.iter().position(|c| *c == "t_s").unwrap(),
        names.iter().position(|c| *c == col).unwrap(),
    );
    let mut out = format!("{header}\n");
    for l in lines {
        let mut cells: Vec<String> = l.split(',').map(str::to_string).collect();
        let t: f64 = cells[it].parse().unwrap();
        cells[ic] = format!("{:.9}", f(t));
        out += &cells.join(",");
        out.push('\n');
    }
    std::fs::write(&path, out).unwrap();
}

/// The rows (from the top of `img`) holding a pixel of colour `c` in column `x` within rows
/// `rows`.
fn rows_of(img: &image::RgbImage, x: u32, rows: std::ops::Range<u32>, c: [u8; 3]) -> Vec<u32> {
    rows.filter(|&y| img.get_pixel(x, y).0 == c).collect()
}

/// What a figure draws is the data: joint 1's position made a step (30 % of the way from its
/// lower to its upper limit over the first half of the run, 55 % over the second), its chart in
/// `joint_positions.png` (top left cell) has the series' blue at the rows the limits' red lines
/// put those values at, left and right of the step; and a run with other data draws another
/// figure.
#[test]
fn a_figure_draws_the_data_where_the_axes_put_it() {
    const BLUE: [u8; 3] = [31, 119, 180];
    const RED: [u8; 3] = [214, 39, 40];
    let dir = scratch("report_content");
    short_run("sphere", 2.0, &dir);
    let before = {
        twin::report::report(&dir).unwrap();
        std::fs::read(dir.join("joint_positions.png")).unwrap()
    };
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let (lo, hi) = (
        summary["constraints"]["q_min"][0].as_f64().unwrap(),
        summary["constraints"]["q_max"][0].as_f64().unwrap(),
    );
    let (a, b) = (lo + 0.30 * (hi - lo), lo + 0.55 * (hi - lo));
    rewrite_column(&dir, "q1", |t| if t < 1.0 { a } else { b });
    let written = twin::report::report(&dir).unwrap();
    let path = dir.join("joint_positions.png");
    assert!(written.iter().any(|w| w.path == path));
    let after = std::fs::read(&path).unwrap();
    assert_ne!(before, after, "other data, the same figure");
    let img = image::open(&path).unwrap().to_rgb8();
    // The grid: a 50 px title band, then cells of 620 × 420 px, three to a row.
    let (cx, cy, cw, ch) = (0u32, 50u32, 620u32, 420u32);
    let cell_rows = cy..cy + ch;
    // The blue series spans the run's time: its leftmost and rightmost columns in the cell.
    let blue_cols: Vec<u32> = (cx..cx + cw)
        .filter(|&x| !rows_of(&img, x, cell_rows.clone(), BLUE).is_empty())
        .collect();
    let (x0, x1) = (blue_cols[0], *blue_cols.last().unwrap());
    assert!(x1 - x0 > cw / 2, "the series spans the chart: {x0}..{x1}");
    // The limit lines (dashed red) in a column a little right of the start.
    let limits = (x0..x0 + 40)
        .map(|x| rows_of(&img, x, cell_rows.clone(), RED))
        .find(|r| r.len() >= 2 && r.last().unwrap() - r[0] > ch / 3)
        .expect("both limit lines cross one of the first 40 columns");
    let (y_hi, y_lo) = (limits[0] as f64, *limits.last().unwrap() as f64);
    let row = |v: f64| y_hi + (hi - v) / (hi - lo) * (y_lo - y_hi);
    for (frac, v) in [(0.25, a), (0.75, b)] {
        let x = x0 + ((x1 - x0) as f64 * frac) as u32;
        let ys = rows_of(&img, x, cell_rows.clone(), BLUE);
        assert!(!ys.is_empty(), "no blue in column {x}");
        let mean = ys.iter().sum::<u32>() as f64 / ys.len() as f64;
        assert!(
            (mean - row(v)).abs() <= 2.0 && ys.len() <= 4,
            "column {x}: blue at rows {ys:?}, the value {v:.3} rad is at row {:.1} (limits at rows {y_hi}, {y_lo})",
            row(v)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
