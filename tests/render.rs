//! The off-screen renderer, for real: these tests need a graphics adapter (on a machine without
//! a GPU, Mesa's software drivers; `.ci/run` installs them) and FAIL without one.

mod common;
use common::twin;

use nalgebra::Vector3;
use twin::params::MapParams;
use twin::perception::occupancy::{OccupancyMap, RayCache, OCCUPIED};
use twin::perception::Scan;
use twin::render::camera::{parse_camera, CameraSpec, Preset};
use twin::render::mesh::Mesh;
use twin::render::scene::{ee_probe_point, palette, PlacedPrimitive, Snapshot};
use twin::render::{parse_size, Frame, Renderer};
use twin::robot::{Chain, Iso, JointVector};
use twin::world::Primitive;

fn renderer(w: u32, h: u32) -> Renderer {
    Renderer::new(w, h).unwrap_or_else(|e| {
        panic!("the render tests need a graphics adapter (they fail, not skip, without one): {e}")
    })
}

/// The cluttered scenario's start configuration.
fn q_init() -> JointVector {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_8};
    JointVector::from_column_slice(&[1.396, 0.0, FRAC_PI_8, 0.0, -FRAC_PI_2, 0.0])
}

const OBSTACLE_CENTER: [f64; 3] = [0.16, -0.18, 0.06];

/// One sphere obstacle beside the arm, the target behind it, nothing else.
fn known_scene() -> Snapshot {
    let c = Vector3::from(OBSTACLE_CENTER);
    Snapshot {
        q: q_init(),
        ground_z: -0.05,
        obstacles: vec![PlacedPrimitive {
            pose: Iso::translation(c.x, c.y, c.z),
            primitive: Primitive::Sphere { radius: 0.05 },
        }],
        target: Vector3::new(-0.1861, 0.2109, 0.15),
        ..Snapshot::default()
    }
}

fn pixel_at(frame: &Frame, r: &Renderer, snap: &Snapshot, p: &Vector3<f64>) -> [u8; 4] {
    let cam = r.camera_for(snap, &CameraSpec::default());
    let (x, y, _) = cam
        .project(p, frame.width, frame.height)
        .expect("the point is in front of the camera");
    frame
        .pixel(x.floor() as u32, y.floor() as u32)
        .unwrap_or_else(|| panic!("({x:.1}, {y:.1}) is outside the frame"))
}

/// Whether `px` is the obstacle colour under some lighting: the palette's hue (red ≫ blue,
/// green between) scaled by a shade in [0.3, 1.1].
fn is_obstacle(px: [u8; 4]) -> bool {
    let [r, g, b] = [px[0], px[1], px[2]].map(|v| v as f32 / 255.0);
    let o = palette::OBSTACLE;
    let shade = r / o[0];
    (0.3..=1.1).contains(&shade)
        && (g - o[1] * shade).abs() < 0.05
        && (b - o[2] * shade).abs() < 0.05
}

/// Whether `px` is one of the arm's materials (all neutral greys: white, dark grey, black)
/// under some lighting; neither the ground nor the background is neutral.
fn is_arm(px: [u8; 4]) -> bool {
    let (mx, mn) = (
        px[..3].iter().max().copied().unwrap_or(0),
        px[..3].iter().min().copied().unwrap_or(0),
    );
    mx - mn <= 8
}

#[test]
fn palette_background_and_ground_are_not_arm_grey() {
    for c in [palette::BACKGROUND, palette::GROUND] {
        let px = c.map(|v| (v * 255.0) as u8);
        assert!(!is_arm(px), "{c:?} reads as an arm grey");
    }
}

#[test]
fn frame_shows_obstacle_and_arm_where_they_project() {
    let mut r = renderer(640, 360);
    let snap = known_scene();
    let frame = r
        .render_snapshot(&snap, &CameraSpec::default())
        .expect("renders");
    assert_eq!((frame.width, frame.height), (640, 360));
    if let Some(dir) = std::env::var_os("TWIN_RENDER_DUMP") {
        frame
            .write_png(&std::path::Path::new(&dir).join("known_scene.png"))
            .unwrap();
    }
    let obstacle = pixel_at(&frame, &r, &snap, &Vector3::from(OBSTACLE_CENTER));
    assert!(
        is_obstacle(obstacle),
        "obstacle centre shows {obstacle:?}, not the obstacle colour {:?}",
        palette::OBSTACLE
    );
    let chain = Chain::mycobot280();
    let ee = ee_probe_point(&chain, &snap.q, 0.006);
    let arm = pixel_at(&frame, &r, &snap, &ee);
    assert!(is_arm(arm), "end effector shows {arm:?}, not an arm grey");
    // And the background far above the scene is the clear colour.
    let bg = frame.pixel(2, 2).unwrap();
    let want = palette::BACKGROUND.map(|v| (v * 255.0).round() as u8);
    for k in 0..3 {
        assert!(
            (bg[k] as i32 - want[k] as i32).abs() <= 1,
            "{bg:?} vs {want:?}"
        );
    }
}

#[test]
fn odd_width_png_decodes_to_the_requested_size() {
    // 333 × 4 bytes is not a multiple of 256: the read-back rows are padded.
    let mut r = renderer(333, 200);
    let snap = known_scene();
    let frame = r
        .render_snapshot(&snap, &CameraSpec::default())
        .expect("renders");
    let png = frame.encode_png().expect("encodes");
    let img = image::load_from_memory(&png).expect("decodes").to_rgba8();
    assert_eq!(img.dimensions(), (333, 200));
    assert_eq!(img.as_raw(), &frame.rgba);
    // A padding mistake would shear the image: the obstacle would not be where it projects.
    let px = pixel_at(&frame, &r, &snap, &Vector3::from(OBSTACLE_CENTER));
    assert!(is_obstacle(px), "obstacle centre shows {px:?} at 333x200");
}

#[test]
fn same_state_renders_byte_identical() {
    let mut r = renderer(320, 240);
    let snap = known_scene();
    let a = r.render_snapshot(&snap, &CameraSpec::default()).unwrap();
    let b = r.render_snapshot(&snap, &CameraSpec::default()).unwrap();
    assert!(a == b, "two renders of the same state differ");
    let mut r2 = renderer(320, 240);
    let c = r2.render_snapshot(&snap, &CameraSpec::default()).unwrap();
    assert!(a == c, "a second renderer draws the same state differently");
    assert_eq!(
        a.encode_png().unwrap(),
        c.encode_png().unwrap(),
        "PNG bytes differ"
    );
}

#[test]
fn every_preset_and_an_explicit_eye_render() {
    let mut r = renderer(200, 150);
    let snap = known_scene();
    for spec in ["iso", "top", "side", "0.8,-0.8,0.6", "0.8,-0.8,0.6:0,0,0.1"] {
        let cam = parse_camera(spec).unwrap();
        let f = r.render_snapshot(&snap, &cam).unwrap();
        // Something besides the background is drawn.
        let bg = palette::BACKGROUND.map(|v| (v * 255.0).round() as u8);
        let drawn = f.rgba.chunks(4).filter(|p| p[..3] != bg[..3]).count();
        assert!(
            drawn > f.rgba.len() / 4 / 10,
            "{spec}: only {drawn} drawn pixels"
        );
    }
}

#[test]
fn camera_and_size_flags_are_checked() {
    assert_eq!(parse_size("1280x720").unwrap(), (1280, 720));
    assert_eq!(parse_size("333X200").unwrap(), (333, 200));
    for bad in ["0x0", "abc", "10x", "x10", "-5x10", "100000x10"] {
        let e = parse_size(bad).unwrap_err().to_string();
        assert!(e.contains("--size"), "{bad}: {e}");
    }
    assert_eq!(
        parse_camera("top").unwrap(),
        CameraSpec::Preset(Preset::Top)
    );
    for bad in ["front", "1,2", "1,2,x", "1,2,3:1,2,3", "1,2,3:4"] {
        let e = parse_camera(bad).unwrap_err().to_string();
        assert!(e.contains("--camera"), "{bad}: {e}");
    }
    assert!(Renderer::new(0, 10).is_err());
}

#[test]
fn cli_rejects_bad_frame_flags_with_status_2() {
    for args in [
        ["--scenario", "sphere", "--size", "abc"],
        ["--scenario", "sphere", "--size", "0x0"],
        ["--scenario", "sphere", "--camera", "nowhere"],
        ["--scenario", "sphere", "--frame-every", "0"],
    ] {
        let (code, _, err) = twin(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        let flag = args[2];
        assert!(
            err.contains(flag) && err.lines().count() == 1,
            "{args:?}: {err}"
        );
    }
}

#[test]
fn cli_writes_frames_and_final_png() {
    let dir = std::env::temp_dir().join(format!("twin-frames-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let (code, _, err) = twin(&[
        "--scenario",
        "sphere",
        "--time-limit",
        "0.3",
        "--frames",
        d,
        "--frame-every",
        "5",
        "--size",
        "160x90",
        "--camera",
        "side",
        "--json",
    ]);
    assert!(code == 0 || code == 1, "{err}");
    let first = image::open(dir.join("frame_00000.png")).expect("first frame");
    assert_eq!((first.width(), first.height()), (160, 90));
    let last = image::open(dir.join("final.png")).expect("final frame");
    assert_eq!((last.width(), last.height()), (160, 90));
    assert!(dir.join("summary.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn frames_without_an_adapter_fail_before_the_run_naming_the_packages() {
    // No backend that this Linux build has: the same answer as a machine without drivers.
    let dir = std::env::temp_dir().join(format!("twin-noadapter-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_twin"))
        .args(["--scenario", "sphere", "--frames", dir.to_str().unwrap()])
        .env("WGPU_BACKEND", "metal")
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("apt-get install mesa-vulkan-drivers")
            && err.contains("libegl1 libegl-mesa0 libgl1-mesa-dri"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "the run must not start");
    assert!(!dir.exists(), "nothing written before the adapter exists");
}

/// A world model of `known_scene`: free within 0.12 m of a point above the base (the prior),
/// then one scan from there of rays that end on the obstacle sphere (its near side occupied).
fn known_map() -> OccupancyMap {
    let params = MapParams {
        enabled: true,
        ..MapParams::default()
    };
    let mut map = OccupancyMap::new(
        params,
        Vector3::new(-0.3, -0.3, -0.05),
        Vector3::new(0.3, 0.3, 0.45),
    );
    let origin = Vector3::new(0.0, 0.0, 0.15);
    map.mark_prior(0.0, 0.0, |p, _| (p - origin).norm() < 0.12);
    let c = Vector3::from(OBSTACLE_CENTER);
    let radius = 0.05;
    let axis = (c - origin).normalize();
    let (u, v) = (
        axis.cross(&Vector3::z()).normalize(),
        axis.cross(&axis.cross(&Vector3::z())).normalize(),
    );
    let mut scan = Scan {
        time: 0.1,
        origin,
        range: 0.5,
        ..Scan::default()
    };
    for i in -6..=6 {
        for j in -6..=6 {
            let d = (axis + u * (0.03 * i as f64) + v * (0.03 * j as f64)).normalize();
            // The ray's first crossing of the sphere.
            let oc = origin - c;
            let b = oc.dot(&d);
            let disc = b * b - (oc.norm_squared() - radius * radius);
            if disc < 0.0 {
                continue;
            }
            let dist = -b - disc.sqrt();
            scan.directions.push(d);
            scan.distances.push(dist);
            scan.hit.push(true);
            scan.points.push(origin + d * dist);
        }
    }
    map.integrate(&scan, &[], 0.001, 0.0, &mut RayCache::default());
    map
}

/// Whether `px` has the hue of the occupied cells (violet: blue over red over green), which
/// nothing else in a frame has.
fn is_map_occupied(px: &[u8]) -> bool {
    let [r, g, b] = [px[0], px[1], px[2]].map(i32::from);
    b > r + 25 && r > g + 25
}

#[test]
fn map_view_copies_the_occupied_cells_and_the_boundary_near_the_arm() {
    let map = known_map();
    let chain = Chain::mycobot280();
    let snap = known_scene().with_map(&map, 0.1, &chain);
    let m = snap.occupancy.as_ref().expect("a map view");
    assert_eq!(m.voxel, map.voxel());
    let (_, _, occupied) = map.counts(0.1);
    assert!(occupied > 10, "the scan marks cells: {occupied}");
    assert_eq!(
        m.occupied.len(),
        occupied,
        "every occupied cell, near or not"
    );
    assert!(!m.unknown.is_empty(), "the shell of the free ball");
    for c in &m.occupied {
        assert_eq!(map.state_at(&c.center, 0.1), OCCUPIED);
        for k in 0..6 {
            let mut n = c.center;
            n[k / 2] += if k % 2 == 0 { -1.0 } else { 1.0 } * map.voxel();
            let bit = c.neighbours & (1 << k) != 0;
            assert_eq!(bit, map.state_at(&n, 0.1) == OCCUPIED, "face {k} of {c:?}");
        }
    }
    // The boundary is taken within 0.15 m of the box of the body frames only.
    let fk = chain.fk(&snap.q);
    let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
    for b in &fk.bodies {
        lo = lo.inf(&b.translation.vector);
        hi = hi.sup(&b.translation.vector);
    }
    let slack = 0.15 + map.voxel();
    for p in &m.unknown {
        for i in 0..3 {
            assert!(p[i] > lo[i] - slack && p[i] < hi[i] + slack, "{p:?}");
        }
    }
}

#[test]
fn add_cube_is_an_axis_aligned_box_and_skips_faces() {
    let c = Vector3::new(0.1, -0.2, 0.3);
    let (mut a, mut b) = (Mesh::default(), Mesh::default());
    a.add_cube(&c, 0.006, 0, palette::MAP_OCCUPIED);
    b.add_box(
        &Iso::translation(c.x, c.y, c.z),
        &Vector3::repeat(0.006),
        palette::MAP_OCCUPIED,
    );
    assert_eq!(a.indices, b.indices);
    assert_eq!(a.vertices.len(), b.vertices.len());
    for (va, vb) in a.vertices.iter().zip(&b.vertices) {
        assert_eq!(va.normal, vb.normal);
        for k in 0..3 {
            assert!((va.pos[k] - vb.pos[k]).abs() < 1e-6, "{va:?} vs {vb:?}");
        }
    }
    let mut m = Mesh::default();
    m.add_cube(&c, 0.006, 0b101010, palette::MAP_OCCUPIED);
    assert_eq!(m.triangles(), 6, "three faces left");
    assert!(m
        .vertices
        .iter()
        .all(|v| v.normal.iter().sum::<f32>() < 0.0));
    m.add_cube(&c, 0.006, 0b111111, palette::MAP_OCCUPIED);
    assert_eq!(m.triangles(), 6, "nothing added");
}

#[test]
fn map_frame_differs_from_the_plain_one_and_renders_byte_identical() {
    let mut r = renderer(320, 240);
    let chain = Chain::mycobot280();
    let plain = known_scene();
    let with_map = known_scene().with_map(&known_map(), 0.1, &chain);
    let spec = CameraSpec::default();
    // The same camera for both: the map does not move the framing.
    let cam = r.camera_for(&plain, &spec);
    assert_eq!(cam, r.camera_for(&with_map, &spec));
    let a = r.render_with(&plain, &cam).unwrap();
    let b = r.render_with(&with_map, &cam).unwrap();
    let c = r.render_with(&with_map, &cam).unwrap();
    if let Some(dir) = std::env::var_os("TWIN_RENDER_DUMP") {
        b.write_png(&std::path::Path::new(&dir).join("known_map.png"))
            .unwrap();
    }
    assert!(a != b, "the map draws nothing");
    assert!(b == c, "two renders of the same state with its map differ");
    let mut r2 = renderer(320, 240);
    assert!(
        b == r2.render_with(&with_map, &cam).unwrap(),
        "a second renderer draws the map differently"
    );
    let violet = |f: &Frame| f.rgba.chunks(4).filter(|p| is_map_occupied(p)).count();
    assert_eq!(violet(&a), 0, "the occupied colour is the map's alone");
    assert!(violet(&b) > 50, "occupied cells show: {} px", violet(&b));
    // The boundary of unknown space alone changes the frame too.
    let mut unknown_only = with_map.clone();
    if let Some(m) = unknown_only.occupancy.as_mut() {
        m.occupied.clear();
    }
    let d = r.render_with(&unknown_only, &cam).unwrap();
    assert!(d != a, "the boundary of unknown space draws nothing");
}

#[test]
fn cli_frame_map_draws_the_world_model_and_needs_it() {
    let base = std::env::temp_dir().join(format!("twin-framemap-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let frame = |map: bool| {
        let dir = base.join(if map { "map" } else { "plain" });
        let d = dir.to_str().unwrap().to_string();
        let mut args = vec![
            "--scenario",
            "sphere",
            "--time-limit",
            "0.2",
            "--frames",
            &d,
            "--frame-every",
            "10",
            "--size",
            "160x90",
            "--json",
            "--set",
            "map.enabled=true",
        ];
        if map {
            args.push("--frame-map");
        }
        let (code, _, err) = twin(&args);
        assert!(code == 0 || code == 1, "{err}");
        std::fs::read(dir.join("frame_00001.png")).expect("second frame")
    };
    assert_ne!(frame(false), frame(true), "--frame-map changes the frames");
    let _ = std::fs::remove_dir_all(&base);
    // With the world model off (the default) there is nothing to draw: a bad flag, before any
    // run.
    let (code, out, err) = twin(&["--scenario", "sphere", "--frame-map"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--frame-map") && err.contains("map.enabled") && err.lines().count() == 1,
        "{err}"
    );
    assert!(out.is_empty());
}
