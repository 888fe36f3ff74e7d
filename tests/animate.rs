//! `--frames DIR --animate`: the captioned `run.gif` of a run's step frames. These tests render
//! (on a machine without a GPU, Mesa's software drivers, as in tests/render.rs) and FAIL
//! without an adapter.

mod common;
use common::twin;

use image::AnimationDecoder as _;
use twin::render::animate::{caption_px, GIF_NAME};

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("twin-animate-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Mean of the RGB channels over the pixels of `img` in `x` × `y`.
fn mean(img: &image::RgbaImage, x: std::ops::Range<u32>, y: std::ops::Range<u32>) -> f64 {
    let mut sum = 0.0;
    let mut n = 0.0;
    for yy in y {
        for xx in x.clone() {
            let p = img.get_pixel(xx, yy);
            sum += (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0;
            n += 1.0;
        }
    }
    sum / n
}

#[test]
fn animate_writes_a_captioned_gif_of_every_step_frame() {
    let dir = scratch("gif");
    let d = dir.to_str().unwrap();
    let (code, _, err) = twin(&[
        "--scenario",
        "sphere",
        "--time-limit",
        "0.6",
        "--frames",
        d,
        "--frame-every",
        "10",
        "--size",
        "320x180",
        "--animate",
        "--json",
    ]);
    // 0.6 s is too short to reach the target: the run fails, exit 1, but writes everything.
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("animation:"), "{err}");
    let pngs = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with("frame_") && n.ends_with(".png")
        })
        .count();
    assert!(pngs >= 5, "{pngs} frames");
    let file = std::fs::File::open(dir.join(GIF_NAME)).expect("run.gif written");
    let frames: Vec<image::Frame> =
        image::codecs::gif::GifDecoder::new(std::io::BufReader::new(file))
            .expect("a GIF")
            .into_frames()
            .collect::<Result<_, _>>()
            .expect("every frame decodes");
    assert_eq!(frames.len(), pngs, "one GIF frame per PNG frame");
    // 10 control steps of 10 ms: a frame every 100 ms, in real time.
    assert_eq!(frames[0].delay().numer_denom_ms(), (100, 1));

    // The first frame is the first PNG with a caption in its top-left corner: a dark box with
    // white text, where the render has its light background; the rest is the render (up to the
    // palette's rounding).
    let gif = frames[0].buffer();
    let png = image::open(dir.join("frame_00000.png"))
        .unwrap()
        .into_rgba8();
    assert_eq!(gif.dimensions(), (320, 180));
    assert_eq!(png.dimensions(), (320, 180));
    let box_h = 2 * caption_px(180);
    let (g, p) = (mean(gif, 0..80, 0..box_h), mean(&png, 0..80, 0..box_h));
    assert!(
        p > 180.0,
        "the render's corner is its light background ({p:.0})"
    );
    assert!(
        g < p - 60.0,
        "the caption box darkens the corner ({g:.0} vs {p:.0})"
    );
    let text_px = (0..box_h)
        .flat_map(|y| (0..160).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let q = gif.get_pixel(x, y);
            q[0] > 200 && q[1] > 200 && q[2] > 200
        })
        .count();
    assert!(
        text_px > 20,
        "white caption text in the box ({text_px} pixels)"
    );
    let (g, p) = (mean(gif, 0..320, 90..180), mean(&png, 0..320, 90..180));
    assert!(
        (g - p).abs() < 4.0,
        "below the caption the GIF is the render ({g:.1} vs {p:.1})"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn animate_needs_frames() {
    let (code, out, err) = twin(&["--scenario", "sphere", "--animate"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--frames"), "{err}");
    assert!(out.is_empty());
}
