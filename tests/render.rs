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

/// `is_arm`, which the tests read frames with, tells the arm from the rest of a rendered frame:
/// the pixels of the arm's bodies (each collision primitive's centre, inside the body, and the
/// flange) are arm grey under the lighting they get; the background, the ground, the obstacle
/// and the target are not.
#[test]
fn is_arm_tells_the_arm_from_the_rest_of_a_frame() {
    let mut r = renderer(640, 360);
    let snap = Snapshot {
        target: Vector3::new(0.12, 0.14, 0.36),
        ..known_scene()
    };
    let cam = r.camera_for(&snap, &CameraSpec::default());
    let frame = r.render_with(&snap, &cam).unwrap();
    let chain = Chain::mycobot280();
    let fk = chain.fk(&snap.q);
    let mut arm = vec![ee_probe_point(&chain, &snap.q, 0.006)];
    for (b, body) in chain.bodies.iter().enumerate().skip(1) {
        for c in &body.collisions {
            arm.push((fk.bodies[b] * c.pose).translation.vector);
        }
    }
    for p in &arm {
        let px = at(&frame, &cam, p);
        assert!(is_arm(px), "arm point {p:?} shows {px:?}");
    }
    let bg = frame.pixel(2, 2).unwrap();
    let ground = at(&frame, &cam, &Vector3::new(0.175, 0.075, snap.ground_z));
    let obstacle = at(&frame, &cam, &Vector3::from(OBSTACLE_CENTER));
    let target = at(&frame, &cam, &snap.target);
    for (what, px) in [
        ("background", bg),
        ("ground", ground),
        ("obstacle", obstacle),
        ("target", target),
    ] {
        assert!(!is_arm(px), "the {what} reads as arm grey: {px:?}");
    }
    assert!(is_obstacle(obstacle) && is_lit(target, palette::TARGET));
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
    // 0.3 s is too short to reach the target: the run fails, exit 1.
    assert_eq!(code, 1, "{err}");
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
        // 0.2 s is too short to reach the target: the run fails, exit 1.
        assert_eq!(code, 1, "{err}");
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

/// Frames at 720 rows, where the overlays have their nominal sizes (a LiDAR return 5 px wide,
/// the plan and the path 3 px, polytope edges 1.25 px).
const OVERLAY_SIZE: (u32, u32) = (960, 720);

/// A palette colour as the 8-bit image stores it (overlays are not lit).
fn rgb8(c: [f32; 4]) -> [i32; 3] {
    [c[0], c[1], c[2]].map(|v| (v * 255.0).round() as i32)
}

/// Whether `px` is `want` to within 2 levels per channel.
fn same(px: [u8; 4], want: [i32; 3]) -> bool {
    (0..3).all(|k| (px[k] as i32 - want[k]).abs() <= 2)
}

/// Whether `px` is lit palette colour `c`: its hue, scaled by a shade in [0.3, 1.1].
fn is_lit(px: [u8; 4], c: [f32; 4]) -> bool {
    let v = [px[0], px[1], px[2]].map(|v| v as f32 / 255.0);
    let k = (0..3)
        .max_by(|&a, &b| c[a].total_cmp(&c[b]))
        .expect("three channels");
    let shade = v[k] / c[k];
    (0.3..=1.1).contains(&shade) && (0..3).all(|i| (v[i] - c[i] * shade).abs() < 0.05)
}

/// The pixel that world point `p` projects to through `cam`.
fn at(frame: &Frame, cam: &twin::render::Camera, p: &Vector3<f64>) -> [u8; 4] {
    let (x, y, _) = cam
        .project(p, frame.width, frame.height)
        .expect("in front of the camera");
    frame
        .pixel(x.floor() as u32, y.floor() as u32)
        .unwrap_or_else(|| panic!("{p:?} projects to ({x:.1}, {y:.1}), outside the frame"))
}

/// Writes `frame` as `name` into the folder `TWIN_RENDER_DUMP` names, when it is set (to look).
fn dump(frame: &Frame, name: &str) {
    if let Some(dir) = std::env::var_os("TWIN_RENDER_DUMP") {
        frame
            .write_png(&std::path::Path::new(&dir).join(name))
            .unwrap();
    }
}

/// Points in the open space above and beside the known scene's arm, where only the background
/// or the ground lies behind (checked in each test on the frame without the overlay).
const FREE_A: [f64; 3] = [0.12, 0.14, 0.36];
const FREE_B: [f64; 3] = [-0.14, -0.02, 0.40];

/// The LiDAR returns, the planned segment and the executed path: each drawn alone into the
/// known scene, the pixel a known point of it projects to takes its palette colour exactly (the
/// overlays are not lit), and without it that pixel is something else.
#[test]
fn returns_plan_and_path_are_drawn_where_they_project() {
    let mut r = renderer(OVERLAY_SIZE.0, OVERLAY_SIZE.1);
    let base = known_scene();
    let cam = r.camera_for(&base, &CameraSpec::default());
    let plain = r.render_with(&base, &cam).unwrap();
    let (a, b) = (Vector3::from(FREE_A), Vector3::from(FREE_B));
    let mid = (a + b) / 2.0;
    let cases: [(&str, Snapshot, Vector3<f64>, [f32; 4]); 3] = [
        (
            "returns",
            Snapshot {
                returns: vec![a, b],
                ..base.clone()
            },
            a,
            palette::LIDAR,
        ),
        (
            "plan",
            Snapshot {
                planned: vec![a, b],
                ..base.clone()
            },
            mid,
            palette::PLAN,
        ),
        (
            "path",
            Snapshot {
                path: vec![a, mid, b],
                ..base.clone()
            },
            (a + mid) / 2.0,
            palette::PATH,
        ),
    ];
    for (what, snap, p, colour) in cases {
        assert_eq!(r.camera_for(&snap, &CameraSpec::default()), cam);
        let f = r.render_with(&snap, &cam).unwrap();
        dump(&f, &format!("overlay_{}.png", what.replace(' ', "_")));
        let want = rgb8(colour);
        let (with, without) = (at(&f, &cam, &p), at(&plain, &cam, &p));
        assert!(
            same(with, want),
            "{what}: {with:?} at its point, not its colour {want:?}"
        );
        assert!(!same(without, want), "{what}: {without:?} without it");
        assert!(
            !is_arm(without) && !is_obstacle(without),
            "{what}: {without:?}"
        );
        // Drawn at the point, not everywhere.
        let changed = f
            .rgba
            .chunks(4)
            .zip(plain.rgba.chunks(4))
            .filter(|(x, y)| x != y)
            .count();
        assert!(
            changed > 0 && changed < 5000,
            "{what}: {changed} pixels changed"
        );
    }
}

/// A box of half extents `h` about `c`, as a polytope (8 vertices, 12 triangles).
fn box_polytope(c: Vector3<f64>, h: Vector3<f64>) -> twin::planner::Polytope {
    let vertices: Vec<Vector3<f64>> = (0..8)
        .map(|i| {
            let s = |bit: usize| if i & (1 << bit) != 0 { 1.0 } else { -1.0 };
            c + Vector3::new(s(0) * h.x, s(1) * h.y, s(2) * h.z)
        })
        .collect();
    // Two triangles per face: the faces x = ±, y = ±, z = ± (corner indices by their bits).
    let mut triangles = Vec::new();
    for axis in 0..3 {
        for side in [0, 1] {
            let corners: Vec<u32> = (0..8u32)
                .filter(|i| ((i >> axis) & 1) as usize == side)
                .collect();
            // Corners of a face in bit order: 0, 1, 3, 2 go round it.
            let [p, q, r, s] = [corners[0], corners[1], corners[3], corners[2]];
            triangles.push([p, q, r]);
            triangles.push([p, r, s]);
        }
    }
    twin::planner::Polytope::with_mesh(Vec::new(), Vec::new(), c, 0.0, vertices, triangles)
}

/// The free-space polytope: its faces tint what lies behind them with the polytope's green at
/// its opacity (one face crossed, lit by some shade), and its edges blend the edge colour over
/// the face at a fraction the line covers the pixel; without them the pixels are untouched.
#[test]
fn the_polytope_tints_what_is_behind_it_and_draws_its_edges() {
    let mut r = renderer(OVERLAY_SIZE.0, OVERLAY_SIZE.1);
    let base = known_scene();
    let cam = r.camera_for(&base, &CameraSpec::default());
    let chain = Chain::mycobot280();
    let (c, h) = (Vector3::from(FREE_A), Vector3::new(0.03, 0.03, 0.02));
    let snap = Snapshot {
        polytopes: vec![box_polytope(c, h)],
        ..base.clone()
    };
    let plain = r.render_with(&base, &cam).unwrap();
    let with = r.render_with(&snap, &cam).unwrap();
    dump(&with, "overlay_polytope.png");
    // Faces only: the draw list without the edges' overlay.
    let mut faces = twin::render::scene::build(&snap, &chain, OVERLAY_SIZE.1);
    faces
        .overlay
        .vertices
        .retain(|v| v.color != palette::POLYTOPE_EDGE);
    let faces = r.render(&faces, &cam).unwrap();
    // The middle of the top face (seen from above): one face between the eye and the ground.
    let top = c + Vector3::new(0.0, 0.0, h.z);
    let (under, tinted) = (at(&plain, &cam, &top), at(&faces, &cam, &top));
    assert_eq!(tinted, at(&with, &cam, &top), "no edge there");
    let p = palette::POLYTOPE;
    let a = p[3];
    // tinted = a·shade·P + (1 − a)·under, channel by channel, for one shade.
    let shade = (tinted[1] as f32 / 255.0 - (1.0 - a) * under[1] as f32 / 255.0) / (a * p[1]);
    assert!(
        (0.3..=1.1).contains(&shade),
        "shade {shade}: {tinted:?} over {under:?}"
    );
    for k in 0..3 {
        let want = (a * shade * p[k] + (1.0 - a) * under[k] as f32 / 255.0) * 255.0;
        assert!(
            (tinted[k] as f32 - want).abs() <= 2.5,
            "channel {k}: {tinted:?}, want {want} (over {under:?}, shade {shade})"
        );
    }
    // An edge: the middle of the top face's edge towards −y (its near side from the camera).
    let edge = c + Vector3::new(0.0, -h.y, h.z);
    let (x, y, _) = cam.project(&edge, with.width, with.height).unwrap();
    let e = rgb8(palette::POLYTOPE_EDGE);
    let alpha = palette::POLYTOPE_EDGE[3];
    // The pixels about the edge's middle: each is the face-only pixel moved towards the edge
    // colour by the share f of it the line covers (f ≤ the edge's opacity); the best covered
    // one is moved by at least a sample's share.
    let mut best = 0.0f32;
    for dy in -1..=1 {
        for dx in -1..=1 {
            let (px, py) = (
                (x.floor() as i32 + dx) as u32,
                (y.floor() as i32 + dy) as u32,
            );
            let (w, u) = (with.pixel(px, py).unwrap(), faces.pixel(px, py).unwrap());
            let k = (0..3).max_by_key(|&k| (e[k] - u[k] as i32).abs()).unwrap();
            let f = (w[k] as f32 - u[k] as f32) / (e[k] as f32 - u[k] as f32);
            assert!(f > -0.02 && f <= alpha + 0.02, "({px}, {py}): f {f}");
            for c in 0..3 {
                let want = u[c] as f32 + f * (e[c] - u[c] as i32) as f32;
                assert!(
                    (w[c] as f32 - want).abs() <= 2.5,
                    "({px}, {py}) channel {c}: {w:?} is not {u:?} moved towards {e:?}"
                );
            }
            best = best.max(f);
        }
    }
    assert!(
        best >= 0.25 * alpha - 0.02,
        "the edge covers {best} of its pixels"
    );
}

/// The target and the temporary target: lit spheres of their colours where they are (the known
/// scene's target is hidden behind the arm, the temporary one absent: there the pixels are the
/// background's).
#[test]
fn the_target_and_the_temporary_target_are_drawn_where_they_are() {
    let mut r = renderer(OVERLAY_SIZE.0, OVERLAY_SIZE.1);
    let base = known_scene();
    let cam = r.camera_for(&base, &CameraSpec::default());
    let (a, b) = (Vector3::from(FREE_A), Vector3::from(FREE_B));
    // The target at A (the camera stays: the one of the known scene).
    let moved = Snapshot {
        target: a,
        temp_target: Some(b),
        ..base.clone()
    };
    let f = r.render_with(&moved, &cam).unwrap();
    dump(&f, "overlay_targets.png");
    let plain = r.render_with(&base, &cam).unwrap();
    for (what, p, c) in [
        ("target", a, palette::TARGET),
        ("temporary target", b, palette::TEMP_TARGET),
    ] {
        let (with, without) = (at(&f, &cam, &p), at(&plain, &cam, &p));
        assert!(is_lit(with, c), "{what}: {with:?} is not {c:?} lit");
        assert!(!is_lit(without, c), "{what}: {without:?} without it");
    }
    // A temporary target on the target is not drawn.
    let on_target = Snapshot {
        temp_target: Some(base.target),
        ..base.clone()
    };
    assert!(r.render_with(&on_target, &cam).unwrap() == plain);
}

/// A cylinder obstacle is drawn: the pixel of its centre has the obstacle colour.
#[test]
fn a_cylinder_obstacle_is_drawn_in_the_obstacle_colour() {
    let mut r = renderer(640, 360);
    let c = Vector3::new(0.05, 0.22, 0.08);
    let mut snap = known_scene();
    snap.obstacles.push(PlacedPrimitive {
        pose: Iso::from_parts(
            nalgebra::Translation3::from(c),
            nalgebra::Rotation3::from_euler_angles(0.4, 0.2, 0.0),
        ),
        primitive: Primitive::Cylinder {
            radius: 0.03,
            half_length: 0.06,
        },
    });
    let cam = r.camera_for(&snap, &CameraSpec::default());
    let f = r.render_with(&snap, &cam).unwrap();
    dump(&f, "cylinder.png");
    let px = at(&f, &cam, &c);
    assert!(is_obstacle(px), "cylinder centre shows {px:?}");
    // Its ends too: points 5 cm along the axis either side of the centre.
    let axis = nalgebra::Rotation3::from_euler_angles(0.4, 0.2, 0.0) * Vector3::z();
    for s in [-1.0, 1.0] {
        let px = at(&f, &cam, &(c + axis * (0.05 * s)));
        assert!(is_obstacle(px), "{s}: {px:?}");
    }
    let without = r.render_with(&known_scene(), &cam).unwrap();
    assert!(!is_obstacle(at(&without, &cam, &c)));
}

/// The final frame of a run (`final.png`): `final_snapshot` holds every polytope of the run as
/// the map, the whole path and the arm where it stopped, and draws the arm as a ghost: where
/// one of its surfaces lies in front of the ground, the pixel is the opaque arm's colour blended
/// at `GHOST_ALPHA` over what the frame shows there without the arm.
#[test]
fn the_final_frame_draws_the_arm_as_a_ghost() {
    use twin::render::frames::final_snapshot;
    use twin::render::scene::GHOST_ALPHA;
    let chain = Chain::mycobot280();
    let scenario = twin::world::Scenario::resolve("sphere").unwrap();
    let config = twin::sim::RunConfig {
        plant: twin::sim::PlantKind::Ideal,
        time_limit: Some(0.5),
        ..twin::sim::RunConfig::default()
    };
    let (mut path, mut last) = (Vec::new(), JointVector::zeros());
    let result = twin::sim::run(&scenario, None, &config, &mut |v| {
        path.push(chain.fk(v.q).ee_position());
        last = *v.q;
        true
    })
    .unwrap();
    let snap = final_snapshot(&result, &last, &path);
    assert!(snap.map, "the final frame draws the run's map");
    let plans_with_polytopes = result.plans.iter().filter(|p| p.polytope.is_some());
    assert!(snap.polytopes.len() == plans_with_polytopes.count() && !snap.polytopes.is_empty());
    assert_eq!((snap.q, &snap.path), (last, &path));
    assert_eq!(snap.t, result.summary.sim_time_s);
    // The ghost alone (no map, no path over it), the same state with the arm solid, and with
    // the arm turned away (what is behind it).
    let ghost = Snapshot {
        polytopes: Vec::new(),
        path: Vec::new(),
        ..snap.clone()
    };
    let solid = Snapshot {
        map: false,
        ..ghost.clone()
    };
    let mut away = ghost.clone();
    away.q[0] += std::f64::consts::PI;
    let mut r = renderer(640, 360);
    let cam = r.camera_for(&solid, &CameraSpec::default());
    let [g, s, a] = [&ghost, &solid, &away].map(|x| r.render_with(x, &cam).unwrap());
    dump(&g, "ghost.png");
    let probe = ee_probe_point(&chain, &ghost.q, 0.006);
    let (pg, ps, pa) = (
        at(&g, &cam, &probe),
        at(&s, &cam, &probe),
        at(&a, &cam, &probe),
    );
    assert!(is_arm(ps), "the solid arm at the probe: {ps:?}");
    assert!(!is_arm(pa), "behind the arm: {pa:?}");
    for k in 0..3 {
        let want = GHOST_ALPHA * ps[k] as f32 + (1.0 - GHOST_ALPHA) * pa[k] as f32;
        assert!(
            (pg[k] as f32 - want).abs() <= 3.0,
            "ghost {pg:?} is not {GHOST_ALPHA} of the arm {ps:?} over {pa:?}"
        );
    }
    // Nothing but the arm changes.
    assert!(g != s && a != s);
}
