//! `twin reproduce --out DIR --quick` through the binary: the report has every table of the
//! thesis' Chapter 4 and Appendix A under its heading, numbers in each, and every image it
//! embeds exists.

mod common;
use common::twin;

use twin::reproduce::ThesisData;

#[test]
fn quick_reproduce_writes_every_table_with_numbers_and_its_figures() {
    let dir = std::env::temp_dir().join(format!("twin-reproduce-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let t0 = std::time::Instant::now();
    let (code, out, err) = twin(&["reproduce", "--out", d, "--quick", "--json"]);
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON line");
    eprintln!(
        "reproduce --quick: {:.1} s ({} s inside)",
        t0.elapsed().as_secs_f64(),
        summary["wall_time_s"]
    );
    let report = std::fs::read_to_string(dir.join("report.md")).expect("report.md");

    // Every table of the data file, headed as the thesis numbers it, with a Markdown table in
    // its section that holds at least one measured number.
    let data = ThesisData::load().unwrap();
    assert_eq!(data.table.len(), 9);
    let lines: Vec<&str> = report.lines().collect();
    for t in &data.table {
        let head = format!("Table {}", t.number);
        let at = lines
            .iter()
            .position(|l| l.starts_with('#') && l.contains(&format!("{head}:")))
            .unwrap_or_else(|| panic!("no heading '{head}' in the report"));
        let section: Vec<&str> = lines[at + 1..]
            .iter()
            .take_while(|l| !l.starts_with('#'))
            .copied()
            .collect();
        let rows: Vec<&str> = section
            .iter()
            .filter(|l| l.starts_with('|') && !l.contains("---"))
            .copied()
            .collect();
        assert!(rows.len() > 1, "{head}: no table under the heading");
        // Our values: the columns headed "ours…", or the rows labelled "ours: …".
        let header: Vec<&str> = rows[0].split('|').map(str::trim).collect();
        let ours: Vec<usize> = header
            .iter()
            .enumerate()
            .filter(|(_, h)| h.starts_with("ours"))
            .map(|(i, _)| i)
            .collect();
        let is_number = |c: &str| {
            c.split([' ', '[', '(', ',', '/'])
                .find(|w| !w.is_empty())
                .is_some_and(|w| w.parse::<f64>().is_ok())
        };
        let numeric = rows[1..].iter().any(|r| {
            let cells: Vec<&str> = r.split('|').map(str::trim).collect();
            // A number in a column of ours, or in a row labelled as ours.
            ours.iter()
                .any(|&i| cells.get(i).is_some_and(|c| is_number(c)))
                || (cells.iter().any(|c| c.starts_with("ours:"))
                    && cells.iter().any(|c| is_number(c)))
        });
        assert!(numeric, "{head}: no number of ours in\n{}", rows.join("\n"));
        // The thesis' printed values are there too.
        let printed = &t.rows[0][1];
        assert!(
            section.iter().any(|l| l.contains(printed.as_str())),
            "{head}: the thesis' '{printed}' is missing"
        );
    }

    // Every embedded image exists and is a PNG.
    let mut images = 0;
    for l in &lines {
        let mut rest = *l;
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(j) = after.find(')') else { break };
            let path = &after[..j];
            if rest[..i].contains("![") && path.ends_with(".png") {
                let p = dir.join(path);
                let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                assert!(bytes.starts_with(b"\x89PNG"), "{} is a PNG", p.display());
                images += 1;
            }
            rest = &after[j..];
        }
    }
    assert!(images >= 7 * 7, "{images} images embedded");
    assert!(dir.join("reproduce.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn reproduce_refuses_zero_seeds() {
    let dir = std::env::temp_dir().join(format!("twin-reproduce-bad-{}", std::process::id()));
    let (code, _, err) = twin(&["reproduce", "--out", dir.to_str().unwrap(), "--seeds", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--seeds"), "{err}");
    assert!(!dir.exists(), "nothing written");
}
