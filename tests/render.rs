//! The off-screen renderer, for real: these tests need a graphics adapter (on a machine without
//! a GPU, Mesa's software drivers; `.ci/run` installs them) and FAIL without one.

mod common;
use common::twin;

use nalgebra::Vector3;
use twin::render::camera::{parse_camera, CameraSpec, Preset};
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
