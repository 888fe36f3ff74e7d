//! Bad input through the real binary (issue 22): every case exits with status 2 and one line
//! on stderr that names the file, field or flag and the problem; never a panic, a hang or a
//! NaN passed on.
//!
//! The classes covered here:
//!
//! * **endless or huge files**: `/dev/zero` as a scenario, a URDF (`fk`, `workspace`) or a
//!   run's `summary.json` (`report`) is refused at its size limit (`twin::input`); a file that
//!   is not UTF-8; a `[random]` table that would draw candidates for days;
//! * **URDF depth**: 20 000 nested XML elements, refused before urdf-rs recurses into them;
//! * **obstacle names**: a name with a comma and a newline, an empty one, a too long one, two
//!   obstacles of one name, a fixed obstacle named like a random one;
//! * **a target inside an obstacle, wherever**: at the exact centre of a sphere, a box, a
//!   cylinder and a compound obstacle's sphere part;
//! * **q_init in contact**: the arm at q_init under the ground, in self-collision, or
//!   overlapping an obstacle;
//! * and, in [`cli`] (`tests/bad_input/cli.rs`), the command line: negative numbers as flag
//!   values, output folders refused before the run (exit 3, "cannot write"), run records
//!   replaced whole or not at all, and one-line command-line errors.

mod common;

#[path = "bad_input/cli.rs"]
mod cli;

use std::path::PathBuf;

/// A fresh folder for one test's files.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("twin-bad-input-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Runs `twin args` and checks the contract for bad input: exit status 2 and exactly one
/// non-empty stderr line, `error: …`, containing every one of `names`. Returns the line.
fn refused(args: &[&str], names: &[&str]) -> String {
    let (code, _, stderr) = common::twin(args);
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(code, 2, "twin {args:?}: exit {code}, stderr {stderr:?}");
    assert_eq!(lines.len(), 1, "twin {args:?}: not one line: {stderr:?}");
    let line = lines[0];
    assert!(line.starts_with("error: ") && line.len() > 7, "{line:?}");
    for n in names {
        assert!(
            line.contains(n),
            "twin {args:?}: {line:?} does not name {n:?}"
        );
    }
    line.to_string()
}

/// The start of a scenario file: the sphere scenario's q_init and target, no obstacles.
const HEAD: &str = "name = \"bad\"\n\
    q_init = [0.39269908169872414, 0.0, 0.39269908169872414, 0.0, -2.4435, 0.0]\n";

/// A free point in the middle of the sphere scenario's path, clear of the arm at q_init [m].
const FREE: &str = "[-0.1022, -0.1738, 0.29275]";

/// Writes scenario `text` as `dir/name` and returns its path as a string.
fn scenario(dir: &std::path::Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write scenario");
    path.display().to_string()
}

#[test]
fn endless_and_huge_files_are_refused_at_their_limit() {
    let line = refused(
        &["scenarios", "--check", "/dev/zero"],
        &["/dev/zero", "4 MiB"],
    );
    assert!(line.contains("scenario file"), "{line}");
    let line = refused(
        &["fk", "--urdf", "/dev/zero", "0", "0", "0", "0", "0", "0"],
        &["/dev/zero", "16 MiB"],
    );
    assert!(line.contains("URDF"), "{line}");
    let dir = scratch("endless");
    let out = dir.join("w.json").display().to_string();
    refused(
        &["workspace", "--urdf", "/dev/zero", "--out", &out],
        &["/dev/zero", "16 MiB"],
    );
    assert!(!dir.join("w.json").exists(), "nothing written");
    // A run folder whose summary.json never ends.
    let run = dir.join("run");
    std::fs::create_dir_all(&run).unwrap();
    std::os::unix::fs::symlink("/dev/zero", run.join("summary.json")).unwrap();
    let run_s = run.display().to_string();
    refused(&["report", "--out", &run_s], &["summary.json", "16 MiB"]);
    // Not UTF-8.
    let f = scenario(&dir, "latin1.toml", "");
    std::fs::write(&f, b"name = \"caf\xe9\"\n").unwrap();
    let line = refused(&["scenarios", "--check", &f], &["latin1.toml", "UTF-8"]);
    assert!(line.contains("offset 11"), "{line}");
    // A [random] table that would try candidates for days.
    let f = scenario(
        &dir,
        "attempts.toml",
        &format!("{HEAD}target = {FREE}\n[random]\ncount = 64\nmax_attempts = 1000000000000\n"),
    );
    refused(
        &["scenarios", "--check", &f],
        &["attempts.toml", "random.max_attempts", "100000"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_urdf_nested_20000_deep_is_refused_before_it_is_parsed() {
    let dir = scratch("deep");
    let n = 20_000;
    let text = format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"deep\">\n{}{}</robot>\n",
        "<xacro_leftover>".repeat(n),
        "</xacro_leftover>".repeat(n)
    );
    let path = dir.join("deep.urdf");
    std::fs::write(&path, text).unwrap();
    let p = path.display().to_string();
    let line = refused(
        &["fk", "--urdf", &p, "0", "0", "0", "0", "0", "0"],
        &["deep.urdf", "20001 deep", "64"],
    );
    assert!(line.contains("line 3"), "{line}");
    let out = dir.join("w.json").display().to_string();
    refused(
        &["workspace", "--urdf", &p, "--out", &out],
        &["deep.urdf", "20001 deep"],
    );
    // 64 levels (robot and 63 inside it) are parsed: the file is refused for having no links,
    // by urdf-rs's result, not by the depth.
    let ok_depth = format!(
        "<robot name=\"d\">{}{}</robot>",
        "<x a='>'>".repeat(63),
        "</x>".repeat(63)
    );
    std::fs::write(&path, ok_depth).unwrap();
    let line = refused(
        &["fk", "--urdf", &p, "0", "0", "0", "0", "0", "0"],
        &["deep.urdf"],
    );
    assert!(!line.contains("deep ("), "{line}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn obstacle_names_that_would_break_the_csv_or_repeat_are_refused() {
    let dir = scratch("names");
    let one = |name: &str| {
        format!("{HEAD}target = [-0.1522, -0.2238, 0.2]\n[[obstacles]]\nname = {name}\nposition = {FREE}\nsphere = {{ radius = 0.01 }}\n")
    };
    let f = scenario(&dir, "comma.toml", &one("\"a,b\\nc\""));
    let line = refused(
        &["scenarios", "--check", &f],
        &["comma.toml", "obstacles[0].name", "a,b\\nc", "','"],
    );
    assert!(!line.contains('\n'));
    let f = scenario(&dir, "empty.toml", &one("\"\""));
    refused(
        &["scenarios", "--check", &f],
        &["empty.toml", "obstacles[0].name", "empty"],
    );
    let long = format!("\"{}\"", "x".repeat(65));
    let f = scenario(&dir, "long.toml", &one(&long));
    refused(
        &["scenarios", "--check", &f],
        &["long.toml", "obstacles[0].name", "64 characters"],
    );
    let twice = format!(
        "{}[[obstacles]]\nname = \"ball\"\nposition = [0.15, 0.15, 0.2]\nsphere = {{ radius = 0.01 }}\n",
        one("\"ball\"")
    );
    let f = scenario(&dir, "twice.toml", &twice);
    refused(
        &["scenarios", "--check", &f],
        &["twice.toml", "obstacles[1] ('ball')", "obstacles[0]"],
    );
    let random = format!("{}[random]\ncount = 3\n", one("\"random2\""));
    let f = scenario(&dir, "random.toml", &random);
    refused(
        &["scenarios", "--check", &f],
        &[
            "random.toml",
            "obstacles[0] ('random2')",
            "random obstacle 2",
        ],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_target_at_the_exact_centre_of_an_obstacle_is_refused_for_every_shape() {
    let dir = scratch("centre");
    for (file, shape) in [
        ("sphere.toml", "sphere = { radius = 0.025 }"),
        ("box.toml", "box = { size = [0.03, 0.03, 0.03] }"),
        (
            "cylinder.toml",
            "cylinder = { radius = 0.02, length = 0.04 }",
        ),
        (
            "parts.toml",
            "parts = [ { box = { size = [0.01, 0.01, 0.01] }, position = [0.05, 0, 0] }, \
             { sphere = { radius = 0.02 } } ]",
        ),
    ] {
        let text = format!(
            "{HEAD}target = {FREE}\n[[obstacles]]\nname = \"ob\"\nposition = {FREE}\n{shape}\n"
        );
        let f = scenario(&dir, file, &text);
        refused(
            &["scenarios", "--check", &f],
            &[file, "target", "inside obstacle 'ob'"],
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_q_init_in_contact_with_the_ground_itself_or_an_obstacle_is_refused() {
    let dir = scratch("contact");
    let target = "target = [-0.1522, -0.2238, 0.2]\n";
    let with_q = |q: &str| format!("name = \"bad\"\nq_init = [{q}]\n{target}");
    let f = scenario(&dir, "ground.toml", &with_q("0, -2.5, 0, 0, 0, 0"));
    let line = refused(
        &["scenarios", "--check", &f],
        &["ground.toml", "q_init", "link6", "the ground"],
    );
    assert!(line.contains("mm"), "{line}");
    let f = scenario(&dir, "self.toml", &with_q("0, 0, 2.79, 0, 0, 0"));
    refused(
        &["scenarios", "--check", &f],
        &["self.toml", "q_init", "link1", "link3", "itself"],
    );
    // The same scene is refused by `twin --scenario` before anything runs.
    let out = dir.join("out").display().to_string();
    refused(&["--scenario", &f, "--out", &out], &["self.toml", "q_init"]);
    assert!(!dir.join("out").join("summary.json").exists());
    let touching = format!(
        "{HEAD}{target}[[obstacles]]\nname = \"slab\"\nposition = [0.0, 0.0, 0.1]\nbox = {{ size = [0.3, 0.3, 0.05] }}\n"
    );
    let f = scenario(&dir, "touching.toml", &touching);
    refused(
        &["scenarios", "--check", &f],
        &["touching.toml", "'slab'", "overlaps link"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_path_with_a_newline_and_a_set_without_key_stay_one_line() {
    let dir = scratch("newline");
    let odd = dir.join("a\nb.toml");
    // Missing, then present but not TOML: both messages quote the path, escaped.
    refused(
        &["scenarios", "--check", odd.to_str().unwrap()],
        &["a\\nb.toml"],
    );
    std::fs::write(&odd, "q_init = [").unwrap();
    refused(
        &["scenarios", "--check", odd.to_str().unwrap()],
        &["a\\nb.toml"],
    );
    refused(
        &["--scenario", "circle", "--set", "=1"],
        &["--set", "no KEY"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}
