//! `--record FILE.mcap` through the binary, read back with the `mcap` crate: the channels, their
//! topics, schema names and encodings, the message counts against the run's own records, the
//! content of a `/tf` and a `/lidar` message, the run unchanged by recording, and bad paths
//! refused before the run.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::twin;
use serde_json::Value;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("twin-mcap-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every topic with its schema name, in the order the recorder adds them.
const TOPICS: [(&str, &str); 9] = [
    ("/tf", "foxglove.FrameTransforms"),
    ("/scene/arm", "foxglove.SceneUpdate"),
    ("/scene/obstacles", "foxglove.SceneUpdate"),
    ("/lidar", "foxglove.PointCloud"),
    ("/planner/polytope", "foxglove.SceneUpdate"),
    ("/planner/plan", "foxglove.SceneUpdate"),
    ("/path", "foxglove.SceneUpdate"),
    ("/clearances", "twin.Clearances"),
    ("/joints", "twin.Joints"),
];

/// A recording read back: messages per topic (from the summary's statistics), every message's
/// topic, log time and JSON (from the message stream), and the metadata record.
struct Recording {
    counts: BTreeMap<String, u64>,
    messages: Vec<(String, u64, Value)>,
}

impl Recording {
    fn read(path: &Path) -> Recording {
        let bytes = std::fs::read(path).unwrap();
        let summary = mcap::Summary::read(&bytes)
            .unwrap()
            .expect("a summary section");
        let mut topics: Vec<(String, String)> = summary
            .channels
            .values()
            .map(|c| {
                let schema = c.schema.as_ref().expect("every channel has a schema");
                assert_eq!(schema.encoding, "jsonschema", "{}", c.topic);
                assert_eq!(c.message_encoding, "json", "{}", c.topic);
                let text: Value = serde_json::from_slice(&schema.data).unwrap();
                assert_eq!(text["title"], schema.name.as_str(), "{}", c.topic);
                assert_eq!(text["type"], "object");
                (c.topic.clone(), schema.name.clone())
            })
            .collect();
        topics.sort();
        let mut want: Vec<(String, String)> = TOPICS
            .iter()
            .map(|(t, s)| (t.to_string(), s.to_string()))
            .collect();
        want.sort();
        assert_eq!(topics, want);
        let stats = summary.stats.expect("statistics");
        let counts = stats
            .channel_message_counts
            .iter()
            .map(|(id, n)| (summary.channels[id].topic.clone(), *n))
            .collect();
        let messages = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                let v: Value = serde_json::from_slice(&m.data)
                    .unwrap_or_else(|e| panic!("{}: not JSON: {e}", m.channel.topic));
                assert_eq!(m.log_time, m.publish_time);
                (m.channel.topic.clone(), m.log_time, v)
            })
            .collect();
        Recording { counts, messages }
    }

    fn count(&self, topic: &str) -> u64 {
        self.counts.get(topic).copied().unwrap_or(0)
    }

    fn of<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a (String, u64, Value)> + 'a {
        self.messages.iter().filter(move |(t, _, _)| t == topic)
    }
}

fn rows(out: &Path) -> usize {
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    csv.lines().count() - 1
}

fn summary(out: &Path) -> Value {
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The summary without its wall-clock figures.
fn deterministic(mut v: Value) -> Value {
    let o = v.as_object_mut().unwrap();
    for k in [
        "wall_time_s",
        "real_time_factor",
        "mpc_step_us",
        "planner_ms",
        "lidar_scan_us",
    ] {
        assert!(o.remove(k).is_some(), "{k}");
    }
    v
}

fn decode_base64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let mut out = Vec::new();
    for chunk in s.as_bytes().chunks(4) {
        let n = chunk.iter().take_while(|&&c| c != b'=').count();
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= u32::from(if i < n { val(c) } else { 0 }) << (18 - 6 * i);
        }
        out.extend_from_slice(&acc.to_be_bytes()[1..n]);
    }
    out
}

fn finite(v: &Value) -> bool {
    v.as_f64().is_some_and(f64::is_finite)
}

/// `cluttered` for 3 s: a message on `/tf` and `/lidar` per control step (the LiDAR scans every
/// step), one on each series per row of `trajectory.csv`, one polytope and plan per segment,
/// the arm and the (static) obstacles once; the run's records the same as without `--record`.
#[test]
fn a_recording_holds_every_channel_and_leaves_the_run_as_it_was() {
    let dir = scratch("cluttered");
    let file = dir.join("run.mcap");
    let run = [
        "--scenario",
        "cluttered",
        "--seed",
        "1",
        "--time-limit",
        "3",
    ];
    let (out_with, out_without) = (dir.join("with"), dir.join("without"));
    let with: Vec<&str> = run
        .iter()
        .copied()
        .chain(["--out", out_with.to_str().unwrap()])
        .chain(["--record", file.to_str().unwrap()])
        .collect();
    let (code, out, err) = twin(&with);
    assert!(code == 0 || code == 1, "{code}: {out}{err}");
    assert!(err.contains("record: "), "{err}");
    let without: Vec<&str> = run
        .iter()
        .copied()
        .chain(["--out", out_without.to_str().unwrap()])
        .collect();
    let (code2, _, err2) = twin(&without);
    assert_eq!(code2, code, "{err2}");
    let (s_with, s_without) = (summary(&out_with), summary(&out_without));
    assert_eq!(deterministic(s_with.clone()), deterministic(s_without));
    let dist = |d: &str| std::fs::read(dir.join(d).join("distances.csv")).unwrap();
    assert_eq!(dist("with"), dist("without"));
    assert!(
        !dir.join(".run.mcap.tmp").exists(),
        "the temporary is renamed"
    );

    let rec = Recording::read(&file);
    let steps = rows(&out_with);
    assert_eq!(steps, 300, "3 s of 10 ms steps");
    let n = steps as u64;
    assert_eq!(rec.count("/tf"), n);
    assert_eq!(rec.count("/lidar"), n, "one scan per step");
    assert_eq!(rec.count("/clearances"), n);
    assert_eq!(rec.count("/joints"), n);
    assert_eq!(rec.count("/scene/arm"), 1);
    assert_eq!(rec.count("/scene/obstacles"), 1, "static obstacles: once");
    let segments = s_with["segments"].as_u64().unwrap();
    assert!(segments >= 2, "{segments}");
    assert_eq!(rec.count("/planner/polytope"), segments);
    assert_eq!(rec.count("/planner/plan"), segments);
    assert_eq!(
        rec.count("/path"),
        31,
        "every 10 steps from step 0, and the last"
    );

    // /tf: the chain of frames, at each step's end time, in order.
    let tf: Vec<_> = rec.of("/tf").collect();
    let names: Vec<(String, String)> = tf[0].2["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            for k in ["x", "y", "z"] {
                assert!(finite(&t["translation"][k]), "{t}");
            }
            for k in ["x", "y", "z", "w"] {
                assert!(finite(&t["rotation"][k]), "{t}");
            }
            (
                t["parent_frame_id"].as_str().unwrap().to_string(),
                t["child_frame_id"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let chain = [
        "world", "base", "link1", "link2", "link3", "link4", "link5", "link6", "ee",
    ];
    let want: Vec<(String, String)> = chain
        .windows(2)
        .map(|w| (w[0].to_string(), w[1].to_string()))
        .collect();
    assert_eq!(names, want);
    assert_eq!(tf[0].1, 10_000_000, "the first step ends at 10 ms");
    assert_eq!(tf[0].2["transforms"][0]["timestamp"]["nsec"], 10_000_000);
    assert!(tf.windows(2).all(|w| w[1].1 > w[0].1));
    assert_eq!(tf.last().unwrap().1, 3_000_000_000);

    // /lidar: float32 x, y, z, 12 bytes a point, base64, within the LiDAR's range of where
    // the end effector was.
    let (_, _, cloud) = rec.of("/lidar").nth(10).unwrap();
    assert_eq!(cloud["frame_id"], "world");
    assert_eq!(cloud["point_stride"], 12);
    let fields: Vec<(&str, u64, u64)> = cloud["fields"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            (
                f["name"].as_str().unwrap(),
                f["offset"].as_u64().unwrap(),
                f["type"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(fields, [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)]);
    let data = decode_base64(cloud["data"].as_str().unwrap());
    assert!(
        !data.is_empty() && data.len().is_multiple_of(12),
        "{}",
        data.len()
    );
    for p in data.chunks(12) {
        let c: Vec<f32> = p
            .chunks(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        let r = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        assert!(r.is_finite() && r < 1.5, "{c:?}");
    }

    // The scenes: the arm's bodies locked to their frames, every obstacle and the ground.
    let (_, _, arm) = rec.of("/scene/arm").next().unwrap();
    let bodies: Vec<&str> = arm["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            assert_eq!(e["frame_locked"], true);
            assert_eq!(e["frame_id"], e["id"]);
            e["frame_id"].as_str().unwrap()
        })
        .collect();
    assert_eq!(bodies, chain[1..8]);
    let (_, _, obstacles) = rec.of("/scene/obstacles").next().unwrap();
    assert_eq!(
        obstacles["entities"].as_array().unwrap().len(),
        14 + 1,
        "14 random obstacles and the ground"
    );
    let (_, _, poly) = rec.of("/planner/polytope").next().unwrap();
    let tri = &poly["entities"][0]["triangles"][0];
    assert!(tri["indices"].as_array().unwrap().len().is_multiple_of(3));
    assert!(!tri["points"].as_array().unwrap().is_empty());
    let (_, _, path) = rec.of("/path").last().unwrap();
    assert!(
        path["entities"][0]["lines"][0]["points"]
            .as_array()
            .unwrap()
            .len()
            > 10
    );

    // The series: the rows of trajectory.csv.
    let (_, t, c) = rec.of("/clearances").next().unwrap();
    assert_eq!(*t, 10_000_000);
    assert!(finite(&c["true_clearance_m"]), "{c}");
    let (_, _, j) = rec.of("/joints").next().unwrap();
    assert_eq!(j["q"].as_array().unwrap().len(), 6);
    assert_eq!(j["name"].as_array().unwrap().len(), 6);
}

/// A moving obstacle is re-published every step; the LiDAR every 0.1 s gives one cloud per
/// scan.
#[test]
fn moving_obstacles_every_step_and_one_cloud_per_scan() {
    let dir = scratch("dynamic");
    let file = dir.join("sub").join("dynamic.mcap");
    let out = dir.join("out");
    let (code, o, err) = twin(&[
        "--scenario",
        "dynamic",
        "--time-limit",
        "0.5",
        "--lidar-period",
        "0.1",
        "--out",
        out.to_str().unwrap(),
        "--record",
        file.to_str().unwrap(),
    ]);
    assert!(code == 0 || code == 1, "{code}: {o}{err}");
    let rec = Recording::read(&file);
    assert_eq!(rows(&out), 50);
    assert_eq!(rec.count("/tf"), 50);
    assert_eq!(rec.count("/scene/obstacles"), 50);
    assert_eq!(rec.count("/lidar"), 5, "scans at 0, 0.1, … 0.4 s");
    // The sweeper moves between two messages.
    let x: Vec<f64> = rec
        .of("/scene/obstacles")
        .map(|(_, _, m)| {
            let e = &m["entities"][0];
            assert_eq!(e["id"], "sweeper");
            e["cubes"][0]["pose"]["position"]["x"].as_f64().unwrap()
        })
        .collect();
    assert!(x.windows(2).all(|w| w[1] != w[0]), "{x:?}");
}

/// A folder, or a file below a regular file, is refused before the run (exit 3, "cannot
/// write"), and nothing is written.
#[test]
fn an_unwritable_recording_fails_before_the_run() {
    let dir = scratch("bad");
    let file = dir.join("a-file");
    std::fs::write(&file, "").unwrap();
    let folder = dir.join("a-folder");
    std::fs::create_dir_all(&folder).unwrap();
    for (target, what) in [
        (file.join("run.mcap"), "a-file"),
        (folder.clone(), "a-folder"),
    ] {
        let out = dir.join("out");
        let (code, _, err) = twin(&[
            "--scenario",
            "circle",
            "--plant",
            "ideal",
            "--time-limit",
            "0.05",
            "--out",
            out.to_str().unwrap(),
            "--record",
            target.to_str().unwrap(),
        ]);
        assert_eq!(code, 3, "{what}: {err}");
        let last = err.lines().last().unwrap_or("");
        assert!(
            last.starts_with("error: cannot write") && last.contains(what),
            "{what}: {err}"
        );
        assert!(
            !out.join("summary.json").exists(),
            "{what}: the run did not start"
        );
    }
    assert_eq!(std::fs::read_dir(&folder).unwrap().count(), 0);
}

/// With `--frames` the two observers see the same steps: a frame every 5 steps, a `/tf` every
/// step, and the recording in the frames folder beside them (the run's records go there too).
#[test]
fn a_recording_beside_the_frames() {
    let dir = scratch("frames");
    let file = dir.join("run.mcap");
    let (code, _, err) = twin(&[
        "--scenario",
        "sphere",
        "--time-limit",
        "0.3",
        "--frames",
        dir.to_str().unwrap(),
        "--frame-every",
        "5",
        "--size",
        "160x90",
        "--record",
        file.to_str().unwrap(),
        "--json",
    ]);
    // 0.3 s is too short to reach the target: the run fails, exit 1.
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("frames: 7 PNGs"), "{err}");
    assert!(dir.join("frame_00005.png").exists() && dir.join("final.png").exists());
    let rec = Recording::read(&file);
    assert_eq!(rows(&dir), 30);
    assert_eq!(rec.count("/tf"), 30);
    assert_eq!(rec.count("/joints"), 30);
}
