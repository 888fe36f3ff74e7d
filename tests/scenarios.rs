//! Scenarios: the built-ins and their files, the TOML format's checks (errors that name the
//! field, never a panic), seeded random obstacles (repeatable, valid, quick) and `twin scenarios`.

mod common;
use common::twin;

use std::time::Instant;

use twin::robot::{Chain, Workspace};
use twin::world::geometry::{iso_to_pose, primitive_shape, ArmGeometry};
use twin::world::scenario::BUILTIN;
use twin::world::{Scenario, World};
use twin::Error;

const BASE: &str = r#"
name = "t"
q_init = [0.39269908169872414, 0.0, 0.39269908169872414, 0.0, -2.4435, 0.0]
target = [-0.1522, -0.2238, 0.2000]
"#;

fn parse(extra: &str) -> twin::Result<Scenario> {
    Scenario::from_toml(&format!("{BASE}{extra}"), "test.toml")
}

/// The error's field and message, for a text that must be refused.
fn refused(text: &str) -> (String, String) {
    match Scenario::from_toml(text, "test.toml") {
        Ok(_) => panic!("accepted a bad scenario:\n{text}"),
        Err(Error::Scenario {
            file,
            field,
            message,
        }) => {
            assert_eq!(file, "test.toml");
            (field, message)
        }
        Err(e) => panic!("wrong error kind: {e}"),
    }
}

#[test]
fn every_builtin_validates_and_matches_its_file() {
    let names = Scenario::builtin_names();
    for required in [
        "circle",
        "sphere",
        "table",
        "cluttered",
        "test1",
        "test2",
        "dynamic",
    ] {
        assert!(names.contains(&required), "missing built-in {required}");
    }
    for (name, text) in BUILTIN {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(format!("{name}.toml"));
        let file = std::fs::read_to_string(&path).expect("scenario file exists");
        assert_eq!(&file, text, "{name}: embedded text differs from the file");
        let s = Scenario::from_file(&path).expect("file validates");
        assert_eq!(s.name, *name);
        let w = s.instantiate(None).expect("instantiates");
        assert_eq!(w.obstacles.len(), s.obstacles.len() + s.random_count());
    }
}

#[test]
fn builtins_carry_the_thesis_initial_positions_and_targets() {
    // (name, p_init of the thesis, target) — p_init is FK(q_init), printed to 1e-4 in the thesis.
    let cases = [
        (
            "circle",
            [-0.0522, -0.1238, 0.3855],
            [-0.1522, -0.2238, 0.2000],
        ),
        (
            "table",
            [0.0944, -0.0956, 0.3855],
            [-0.0056, -0.2156, 0.1500],
        ),
        (
            "cluttered",
            [0.0971, -0.0829, 0.3983],
            [-0.1861, 0.2109, 0.1500],
        ),
        (
            "test1",
            [0.0137, -0.1124, 0.3626],
            [-0.0500, -0.2500, 0.1500],
        ),
        (
            "test2",
            [0.0407, -0.0097, 0.3844],
            [0.0000, -0.2000, 0.2800],
        ),
    ];
    for (name, p_init, target) in cases {
        let s = Scenario::builtin(name).unwrap();
        for k in 0..3 {
            assert!(
                (s.p_init[k] - p_init[k]).abs() < 1.5e-4,
                "{name} p_init[{k}] {} vs {}",
                s.p_init[k],
                p_init[k]
            );
            assert_eq!(s.target[k], target[k]);
        }
        assert_eq!(s.task, twin::world::Task::ReachAndReturn);
    }
    let table = Scenario::builtin("table").unwrap();
    assert_eq!(table.obstacles[0].parts.len(), 5, "table = top + 4 legs");
    assert_eq!(table.random_count(), 2);
    assert_eq!(Scenario::builtin("cluttered").unwrap().random_count(), 14);
    let dynamic = Scenario::builtin("dynamic").unwrap();
    assert!(dynamic.obstacles.iter().any(|o| o.is_moving()));
}

#[test]
fn table_stands_over_the_target() {
    let s = Scenario::builtin("table").unwrap();
    let w = s.instantiate(None).unwrap();
    let table = &w.obstacles[0];
    let top = &table.parts[0];
    let top_pose = table.pose * top.pose;
    let twin::world::Primitive::Box { half_extents } = top.primitive else {
        panic!("table top is a box");
    };
    let c = top_pose.translation.vector;
    assert!(
        c.z - half_extents.z > s.target.z,
        "underside above the target"
    );
    assert!((s.target.x - c.x).abs() < half_extents.x && (s.target.y - c.y).abs() < half_extents.y);
    // Legs reach the floor.
    for leg in &table.parts[1..] {
        let z = (table.pose * leg.pose).translation.vector.z;
        let twin::world::Primitive::Box { half_extents } = leg.primitive else {
            panic!("legs are boxes");
        };
        assert!((z - half_extents.z - s.ground_z).abs() < 1e-12);
    }
}

fn same_obstacles(a: &World, b: &World) -> bool {
    a.obstacles == b.obstacles
}

#[test]
fn same_seed_same_obstacles_other_seed_other_obstacles() {
    for name in ["table", "cluttered", "test2"] {
        let s = Scenario::builtin(name).unwrap();
        let a = s.instantiate(Some(42)).unwrap();
        let b = s.instantiate(Some(42)).unwrap();
        assert!(same_obstacles(&a, &b), "{name}: seed 42 twice differs");
        let c = s.instantiate(Some(43)).unwrap();
        assert!(!same_obstacles(&a, &c), "{name}: seeds 42 and 43 agree");
        let d = s.instantiate(None).unwrap();
        assert_eq!(d.seed, s.default_seed);
    }
}

#[test]
fn a_thousand_cluttered_seeds_generate_valid_scenes_quickly() {
    let chain = Chain::mycobot280();
    let ws = Workspace::mycobot280();
    let arm = ArmGeometry::new(&chain).unwrap();
    let s = Scenario::builtin("cluttered").unwrap();
    let spec = s.random.clone().unwrap();
    let fk = chain.fk(&s.q_init);
    let mut arm_poses = Vec::new();
    arm.world_poses(&fk.bodies, &mut arm_poses);
    let t0 = Instant::now();
    let worlds: Vec<World> = (0..1000u64)
        .map(|seed| s.instantiate_with(Some(seed), &chain, &ws).unwrap())
        .collect();
    let elapsed = t0.elapsed().as_secs_f64();
    eprintln!("1000 cluttered scenes generated in {elapsed:.3} s");
    for w in &worlds {
        assert_eq!(w.obstacles.len(), 14);
        let mut shapes = Vec::new();
        for o in &w.obstacles {
            let c = o.pose.translation.vector;
            assert!(
                ws.contains(&c, 0.0),
                "seed {}: {} outside W",
                w.seed,
                o.name
            );
            let (shape, fix) = primitive_shape(&o.parts[0].primitive);
            let pose = iso_to_pose(&(o.pose * fix));
            // Clear of the target by the free ball, of the arm by the clearance, above ground.
            let g = twin::world::SceneGeometry::new(std::slice::from_ref(o), s.ground_z);
            assert!(g.obstacle_distance(&s.target) >= spec.target_clearance - 1e-12);
            for (a, p) in arm.shapes.iter().zip(&arm_poses) {
                let d = parry3d_f64::query::distance(p, a.shape.as_ref(), &pose, shape.as_ref())
                    .unwrap()
                    .distance;
                assert!(
                    d >= spec.arm_clearance - 1e-12,
                    "seed {}: {} near the arm",
                    w.seed,
                    o.name
                );
            }
            let low = shape.compute_aabb(&pose).mins.z;
            assert!(low >= s.ground_z + spec.min_height - 1e-9);
            shapes.push((shape, pose));
        }
        for i in 0..shapes.len() {
            for j in i + 1..shapes.len() {
                let d = parry3d_f64::query::distance(
                    &shapes[i].1,
                    shapes[i].0.as_ref(),
                    &shapes[j].1,
                    shapes[j].0.as_ref(),
                )
                .unwrap()
                .distance;
                assert!(
                    d >= spec.gap - 1e-12,
                    "seed {}: obstacles {i} and {j} overlap",
                    w.seed
                );
            }
        }
    }
}

#[test]
fn test2_keeps_the_line_of_sight_free() {
    let s = Scenario::builtin("test2").unwrap();
    let r = s.random.clone().unwrap();
    assert!(r.line_of_sight_clearance > 0.0);
    for seed in 0..50 {
        let w = s.instantiate(Some(seed)).unwrap();
        for i in 0..=100 {
            let p = s.p_init + (s.target - s.p_init) * (i as f64 / 100.0);
            assert!(w.geometry.obstacle_distance(&p) >= r.line_of_sight_clearance - 1e-9);
        }
    }
}

#[test]
fn unknown_keys_are_refused_by_name() {
    let (field, msg) = refused(&format!("{BASE}colour = \"red\"\n"));
    assert!(
        field.contains("colour") && msg.contains("unknown field `colour`"),
        "{field}: {msg}"
    );
    let (field, msg) = refused(&format!(
        "{BASE}[[obstacles]]\nposition = [0.2, 0.2, 0.1]\nsphere = {{ radius = 0.02, mass = 1 }}\n"
    ));
    assert!(msg.contains("unknown field `mass`"), "{field}: {msg}");
    let (_, msg) = refused(&format!("{BASE}[random]\ncount = 3\nseeds = 4\n"));
    assert!(msg.contains("unknown field `seeds`"), "{msg}");
}

#[test]
fn nan_and_negative_sizes_are_refused_by_field() {
    let (field, msg) =
        refused(&format!("{BASE}[[obstacles]]\nname = \"ball\"\nposition = [0.2, 0.2, 0.1]\nsphere = {{ radius = nan }}\n"));
    assert_eq!(field, "obstacles[0] ('ball').sphere.radius");
    assert!(msg.contains("NaN") && msg.contains("positive"), "{msg}");
    let (field, _) = refused(&format!(
        "{BASE}[[obstacles]]\nposition = [0.2, 0.2, 0.1]\nbox = {{ size = [0.02, -0.03, 0.02] }}\n"
    ));
    assert_eq!(field, "obstacles[0] ('obstacle1').box.size[1]");
    let (field, _) = refused(&format!(
        "{BASE}[[obstacles]]\nposition = [0.2, nan, 0.1]\nbox = {{ size = [0.02, 0.03, 0.02] }}\n"
    ));
    assert_eq!(field, "obstacles[0] ('obstacle1').position[1]");
    let (field, _) = refused(&format!(
        "{BASE}[random]\ncount = 3\nsize = [0.05, -0.01]\n"
    ));
    assert_eq!(field, "random.size[1]");
    let (field, _) = refused(&format!(
        "{BASE}[[obstacles]]\nposition = [0.2, 0.2, 0.1]\nmotion = {{ back_and_forth = {{ to = [0.2, 0.0, 0.1], speed = -1.0 }} }}\nsphere = {{ radius = 0.02 }}\n"
    ));
    assert_eq!(
        field,
        "obstacles[0] ('obstacle1').motion.back_and_forth.speed"
    );
}

#[test]
fn impossible_targets_are_refused() {
    let far = BASE.replace("[-0.1522, -0.2238, 0.2000]", "[0.5, 0.0, 0.2]");
    let (field, msg) = refused(&far);
    assert_eq!(field, "target");
    assert!(msg.contains("outside the workspace"), "{msg}");
    let (field, msg) = refused(&format!(
        "{BASE}[[obstacles]]\nname = \"crate\"\nposition = [-0.1522, -0.2238, 0.2]\nbox = {{ size = [0.04, 0.04, 0.04] }}\n"
    ));
    assert_eq!(field, "target");
    assert!(msg.contains("inside obstacle 'crate'"), "{msg}");
    let under = BASE.replace("[-0.1522, -0.2238, 0.2000]", "[-0.1522, -0.2238, -0.08]");
    let (field, _) = refused(&under);
    assert_eq!(field, "target");
}

#[test]
fn an_obstacle_on_the_initial_arm_is_refused() {
    // p_init of this q_init is (-0.0522, -0.1238, 0.3855): a ball there overlaps link 6.
    let (field, msg) = refused(&format!(
        "{BASE}[[obstacles]]\nname = \"onarm\"\nposition = [-0.0522, -0.1238, 0.3855]\nsphere = {{ radius = 0.02 }}\n"
    ));
    assert_eq!(field, "obstacles[0] ('onarm')");
    assert!(msg.contains("overlaps link"), "{msg}");
}

#[test]
fn bad_initial_configurations_and_shape_counts_are_refused() {
    let short = BASE.replace("-2.4435, 0.0]", "-2.4435]");
    assert_eq!(refused(&short).0, "q_init");
    let out = BASE.replace("-2.4435, 0.0]", "-2.4435, 3.5]");
    let (field, msg) = refused(&out);
    assert_eq!(field, "q_init[5]");
    assert!(msg.contains("outside joint 6's limits"), "{msg}");
    let (field, msg) = refused(&format!(
        "{BASE}[[obstacles]]\nposition = [0.2, 0.2, 0.1]\nsphere = {{ radius = 0.02 }}\nbox = {{ size = [0.02, 0.02, 0.02] }}\n"
    ));
    assert_eq!(field, "obstacles[0] ('obstacle1')");
    assert!(msg.contains("exactly one shape"), "{msg}");
    let (_, msg) = refused(&format!(
        "{BASE}[[obstacles]]\nposition = [0.2, 0.2, 0.1]\n"
    ));
    assert!(msg.contains("found 0"), "{msg}");
    let (field, _) = refused(&BASE.replace("name = \"t\"", "name = \" \""));
    assert_eq!(field, "name");
    let (field, _) = refused(&format!("{BASE}time_limit = 0\n"));
    assert_eq!(field, "time_limit");
    // Wrong type: the line and the key are named.
    let (field, msg) = refused(&BASE.replace("name = \"t\"", "name = 3"));
    assert!(
        field.contains("line 2") && field.contains("name"),
        "{field}: {msg}"
    );
}

#[test]
fn compound_parts_moving_obstacles_and_cylinders_are_read() {
    let s = parse(
        "[[obstacles]]\nname = \"shelf\"\nposition = [0.2, 0.15, 0.0]\nrpy = [0.0, 0.0, 0.5]\n\
         parts = [ { box = { size = [0.1, 0.02, 0.01] }, position = [0.0, 0.0, 0.1] }, { cylinder = { radius = 0.01, length = 0.1 }, position = [0.0, 0.0, 0.05] } ]\n\
         motion = { linear = { velocity = [0.0, 0.01, 0.0] } }\n",
    )
    .unwrap();
    let o = &s.obstacles[0];
    assert_eq!(o.parts.len(), 2);
    assert!(o.is_moving());
    let p = o.pose_at(2.0).translation.vector;
    assert!((p - nalgebra::Vector3::new(0.2, 0.17, 0.0)).norm() < 1e-12);
}

#[test]
fn back_and_forth_is_a_triangle_wave() {
    let s = Scenario::builtin("dynamic").unwrap();
    let o = s.obstacles.iter().find(|o| o.is_moving()).unwrap();
    let twin::world::Motion::BackAndForth { to, speed } = o.motion else {
        panic!("dynamic sweeps back and forth");
    };
    let start = o.pose.translation.vector;
    let len = (to - start).norm();
    let t_there = len / speed;
    assert!((o.pose_at(t_there).translation.vector - to).norm() < 1e-9);
    assert!((o.pose_at(2.0 * t_there).translation.vector - start).norm() < 1e-9);
    let mid = o.pose_at(0.5 * t_there).translation.vector;
    assert!((mid - (start + to) / 2.0).norm() < 1e-9);
    assert!((o.velocity_at(0.1).norm() - speed).abs() < 1e-12);
    assert!(o.velocity_at(0.1).dot(&o.velocity_at(t_there + 0.1)) < 0.0);
}

#[test]
fn twin_scenarios_lists_every_builtin() {
    let (code, out, _) = twin(&["scenarios"]);
    assert_eq!(code, 0);
    for name in Scenario::builtin_names() {
        assert!(
            out.lines().any(|l| l.starts_with(name)),
            "{name} not listed"
        );
    }
    let (code, out, _) = twin(&["scenarios", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON only on stdout");
    let list = v["scenarios"].as_array().unwrap();
    assert_eq!(list.len(), BUILTIN.len());
    let table = list.iter().find(|s| s["name"] == "table").unwrap();
    assert_eq!(table["random_obstacles"], 2);
    assert_eq!(table["target"][2], 0.15);
}

#[test]
fn twin_scenarios_check_exits_2_on_bad_files() {
    let dir = std::env::temp_dir().join(format!("twin-scen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        ("unknown.toml", format!("{BASE}colour = 1\n"), "colour"),
        (
            "nan.toml",
            format!("{BASE}[[obstacles]]\nposition = [0.2, 0.2, 0.1]\nsphere = {{ radius = nan }}\n"),
            "sphere.radius",
        ),
        (
            "onarm.toml",
            format!("{BASE}[[obstacles]]\nposition = [-0.0522, -0.1238, 0.3855]\nsphere = {{ radius = 0.02 }}\n"),
            "overlaps link",
        ),
        (
            "far.toml",
            BASE.replace("[-0.1522, -0.2238, 0.2000]", "[0.5, 0.0, 0.2]"),
            "outside the workspace",
        ),
    ];
    for (name, text, needle) in cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let (code, out, err) = twin(&["scenarios", "--check", path.to_str().unwrap()]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(out.is_empty());
        assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
        assert!(err.contains(needle), "{name}: {err}");
    }
    let (code, _, err) = twin(&["scenarios", "--check", "no-such-scenario"]);
    assert_eq!(code, 2);
    assert!(err.contains("no-such-scenario"));
    let (code, out, _) = twin(&["scenarios", "--check", "cluttered", "--seed", "7", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["seed"], 7);
    assert_eq!(v["obstacles"].as_array().unwrap().len(), 14);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn dynamic_sweeper_crosses_the_path_but_spares_the_start_and_the_target() {
    let chain = Chain::mycobot280();
    let arm = ArmGeometry::new(&chain).unwrap();
    let s = Scenario::builtin("dynamic").unwrap();
    let o = s.obstacles.iter().find(|o| o.is_moving()).unwrap();
    let twin::world::Motion::BackAndForth { to, speed } = o.motion else {
        panic!("back and forth");
    };
    let period = 2.0 * (to - o.pose.translation.vector).norm() / speed;
    let fk = chain.fk(&s.q_init);
    let mut poses = Vec::new();
    arm.world_poses(&fk.bodies, &mut poses);
    let mid = (s.p_init + s.target) / 2.0;
    let mut closest_to_mid = f64::INFINITY;
    for i in 0..=200 {
        let t = period * i as f64 / 200.0;
        let mut moved = o.clone();
        moved.pose = o.pose_at(t);
        moved.motion = twin::world::Motion::Static;
        let g = twin::world::SceneGeometry::new(std::slice::from_ref(&moved), s.ground_z);
        assert!(
            g.obstacle_distance(&s.target) > 0.05,
            "t = {t}: near the target"
        );
        closest_to_mid = closest_to_mid.min(g.obstacle_distance(&mid));
        let (shape, fix) = primitive_shape(&moved.parts[0].primitive);
        let pose = iso_to_pose(&(moved.pose * fix));
        for (a, p) in arm.shapes.iter().zip(&poses) {
            let d = parry3d_f64::query::distance(p, a.shape.as_ref(), &pose, shape.as_ref())
                .unwrap()
                .distance;
            assert!(d > 0.02, "t = {t}: the sweep reaches the arm at rest ({d})");
        }
    }
    assert!(
        closest_to_mid <= 0.0,
        "the sweep crosses the middle of the path"
    );
}

#[test]
fn an_overcrowded_random_scene_is_an_error_not_a_hang() {
    let s = parse("[random]\ncount = 64\nsize = [0.1, 0.12]\nmax_attempts = 50\n").unwrap();
    match s.instantiate(Some(1)) {
        Err(Error::Scenario { field, message, .. }) => {
            assert_eq!(field, "random");
            assert!(message.contains("could not place"), "{message}");
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(w) => panic!("placed {} large obstacles", w.obstacles.len()),
    }
}

#[test]
fn test1_block_obstructs_the_straight_path_but_not_the_line_of_sight() {
    // Appendix A.1.1: "target visible but an obstacle obstructs the planned path". The straight
    // segment p_init → target misses the block (the target is visible from p_init) but passes
    // within the security distance d̄_s = 0.04 m of it, so the arm cannot follow it.
    let s = Scenario::builtin("test1").unwrap();
    let w = s.instantiate(None).unwrap();
    let closest = (0..=1000)
        .map(|i| {
            let p = s.p_init + (s.target - s.p_init) * (i as f64 / 1000.0);
            w.geometry.obstacle_distance(&p)
        })
        .fold(f64::INFINITY, f64::min);
    eprintln!("test1: straight path passes {closest:.4} m from the block");
    assert!(closest > 0.0 && closest < 0.04, "{closest}");
}

/// Smallest obstacle distance along the straight segment p_init → target (negative: through).
fn straight_path_clearance(name: &str) -> f64 {
    let s = Scenario::builtin(name).unwrap();
    let w = s.instantiate(None).unwrap();
    (0..=1000)
        .map(|i| {
            let p = s.p_init + (s.target - s.p_init) * (i as f64 / 1000.0);
            w.geometry.obstacle_distance(&p)
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn sphere_and_table_block_the_straight_path() {
    // §4.2.2: a sphere in the middle of the path; §4.2.3: no direct visibility of the target
    // under the table from p_init.
    let sphere = straight_path_clearance("sphere");
    assert!(sphere < -0.02, "the path goes through the sphere: {sphere}");
    let table = straight_path_clearance("table");
    assert!(table < 0.0, "the table top hides the target: {table}");
    let circle = straight_path_clearance("circle");
    assert!(circle.is_infinite(), "no obstacles");
}

#[test]
fn absurd_coordinates_and_sizes_are_refused() {
    let (field, msg) = refused(&format!(
        "{BASE}[[obstacles]]\nposition = [1e300, 0.2, 0.1]\nsphere = {{ radius = 0.02 }}\n"
    ));
    assert_eq!(field, "obstacles[0] ('obstacle1').position[0]");
    assert!(msg.contains("exceeds"), "{msg}");
    let (field, _) = refused(&format!(
        "{BASE}[[obstacles]]\nposition = [0.2, 0.2, 0.1]\nsphere = {{ radius = 1e9 }}\n"
    ));
    assert_eq!(field, "obstacles[0] ('obstacle1').sphere.radius");
    assert!(parse("time_limit = 300.0\n").is_ok(), "long runs are fine");
}
