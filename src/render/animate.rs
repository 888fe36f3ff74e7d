//! `--frames DIR --animate`: `DIR/run.gif`, an animated GIF of the step frames
//! (`frame_00000.png`, …; not `final.png`, which is a different view of the whole run).
//!
//! The GIF is built after the run, when the truth of every step is known: each frame is read
//! back from its PNG, downscaled to at most [`GIF_MAX_WIDTH`] pixels wide, captioned with its
//! time, its segment number and the true clearance ([`Caption`]), quantised to a 256-colour
//! palette of its own (NeuQuant, through the `image` crate's GIF encoder, speed
//! [`GIF_SPEED`]) and appended with a delay of the frame interval ([`delay_cs`]). The PNG
//! frames themselves stay uncaptioned (they are the renders, for tests and for other tools).
//!
//! Why after the run: the loop records the truth of a step at the start of the next one, and
//! the frame observer never sees it (only the evaluator reads the truth); `RunResult` has it
//! all. Reading, downscaling and captioning run on rayon's pool, a batch at a time (memory
//! stays bounded on long runs); the encoder, which quantises, takes the frames in order.

use std::path::{Path, PathBuf};
use std::time::Instant;

use image::{Delay, RgbaImage};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::world::truth::TruthStep;
use crate::{Error, Result};

/// File name of the animation in the frames folder.
pub const GIF_NAME: &str = "run.gif";
/// Widest GIF frame [px]: wider renders are downscaled (the aspect kept). Measured on
/// `cluttered` (seed 1, 355 frames of 1280 × 720 at the default `--frame-every 10`): 12.9 MB at
/// 480 × 270, 18.0 MB at 640 × 360 (the ground's grid lines cost most of the bytes), 9.6 MB at
/// 400 × 225, where the caption gets too small to read.
pub const GIF_MAX_WIDTH: u32 = 480;
/// NeuQuant's sampling speed (1 best … 30 fastest; the `gif` crate suggests 10).
pub const GIF_SPEED: i32 = 10;
/// The shortest frame delay [1/100 s]: viewers play 0 and 1 as 10 (a tenth of a second).
pub const MIN_DELAY_CS: u16 = 2;
/// Frames read, downscaled and captioned in parallel before they are encoded in order.
const BATCH: usize = 32;

/// What a step frame shows, recorded by the frame recorder as it queues it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameInfo {
    /// Its number: the file is `frame_{index:05}.png`.
    pub index: usize,
    /// Simulated time of the step it shows [s].
    pub t: f64,
    /// The segment (plan) being followed, counted from 1 (0 before the first plan).
    pub segment: usize,
}

/// The caption of one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Caption {
    /// Simulated time [s].
    pub t: f64,
    /// Segment number, from 1.
    pub segment: usize,
    /// True clearance (arm to obstacles and ground) at the frame's step [m]; NaN when no step
    /// was judged yet.
    pub clearance: f64,
    /// The smallest true clearance of every step up to and including the frame's [m].
    pub min_clearance: f64,
}

impl Caption {
    /// One line: `t 3.20 s · segment 4 · clearance 23.1 mm (min so far 12.3 mm)`.
    pub fn text(&self) -> String {
        let mm = |v: f64| {
            if v.is_finite() {
                format!("{:.1} mm", v * 1e3)
            } else {
                "–".into()
            }
        };
        format!(
            "t {:.2} s · segment {} · clearance {} (min so far {})",
            self.t,
            self.segment,
            mm(self.clearance),
            mm(self.min_clearance)
        )
    }
}

/// The caption of every frame: its step's true clearance and the minimum over the steps up to
/// it, from the run's truth (`truth` in time order; a step belongs to a frame when its time is
/// not after the frame's).
pub fn captions(frames: &[FrameInfo], truth: &[TruthStep]) -> Vec<Caption> {
    let mut out = Vec::with_capacity(frames.len());
    let mut i = 0;
    let mut min = f64::INFINITY;
    let mut at = f64::NAN;
    for f in frames {
        while i < truth.len() && truth[i].time <= f.t + 1e-9 {
            at = truth[i].clearance;
            min = min.min(at);
            i += 1;
        }
        out.push(Caption {
            t: f.t,
            segment: f.segment,
            clearance: at,
            min_clearance: if min.is_finite() { min } else { f64::NAN },
        });
    }
    out
}

/// The GIF's frame size for renders of `width` × `height`: at most [`GIF_MAX_WIDTH`] wide,
/// the aspect kept (each side at least 1).
pub fn gif_size(width: u32, height: u32) -> (u32, u32) {
    if width <= GIF_MAX_WIDTH {
        return (width.max(1), height.max(1));
    }
    let h =
        (u64::from(height) * u64::from(GIF_MAX_WIDTH) + u64::from(width) / 2) / u64::from(width);
    (GIF_MAX_WIDTH, (h as u32).max(1))
}

/// The frame delay [1/100 s] of frames `every` control steps of `ts` seconds apart: real time,
/// rounded, and never under [`MIN_DELAY_CS`] (then the GIF plays slower than real time).
pub fn delay_cs(every: usize, ts: f64) -> u16 {
    let cs = (every as f64 * ts * 100.0).round();
    if cs.is_finite() {
        (cs.clamp(f64::from(MIN_DELAY_CS), f64::from(u16::MAX))) as u16
    } else {
        MIN_DELAY_CS
    }
}

/// The caption's text height in a GIF frame `height` pixels high [px].
pub fn caption_px(height: u32) -> u32 {
    (height / 20).clamp(10, 28)
}

/// The caption's box: (width, height) [px] for text `text` in a frame of `width` × `height`;
/// the box sits in the top-left corner.
fn caption_box(text_w: u32, px: u32, width: u32, height: u32) -> (u32, u32) {
    let pad = px / 2;
    ((text_w + 2 * pad).min(width), (px + 2 * pad).min(height))
}

/// The caption box's colour and its text's: a dark translucent band, white text (legible on the
/// light background and the coloured scene alike).
pub const CAPTION_BOX: RGBColor = RGBColor(24, 28, 36);
/// Opacity of [`CAPTION_BOX`].
pub const CAPTION_BOX_ALPHA: f64 = 0.78;
/// Colour of the caption's text.
pub const CAPTION_TEXT: RGBColor = RGBColor(255, 255, 255);

/// Draws `text` as a caption, `px` pixels high, into the top-left corner of `rgb` (`width` ×
/// `height`, 3 bytes a pixel); returns the caption box's size [px].
///
/// The text is drawn with plotters and the DejaVu Sans font the report figures ship
/// (`crate::report::plots`): the project has both already, and a real font stays legible at
/// the small sizes a downscaled frame needs, where a bitmap font would have to be drawn and
/// kept for every size.
pub fn draw_caption(
    rgb: &mut [u8],
    width: u32,
    height: u32,
    text: &str,
    px: u32,
) -> Result<(u32, u32)> {
    crate::report::plots::ensure_font()?;
    let err = |e: String| Error::Internal(format!("drawing a frame caption: {e}"));
    let px = px.max(1);
    let style = TextStyle::from((crate::report::plots::FAMILY, px).into_font())
        .color(&CAPTION_TEXT)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let root = BitMapBackend::with_buffer(rgb, (width, height)).into_drawing_area();
    let (tw, _) = root
        .estimate_text_size(text, &style)
        .map_err(|e| err(e.to_string()))?;
    let (bw, bh) = caption_box(tw, px, width, height);
    root.draw(&Rectangle::new(
        [(0, 0), (bw as i32, bh as i32)],
        CAPTION_BOX.mix(CAPTION_BOX_ALPHA).filled(),
    ))
    .map_err(|e| err(e.to_string()))?;
    root.draw(&Text::new(
        text.to_string(),
        ((px / 2) as i32, (bh / 2) as i32),
        style,
    ))
    .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok((bw, bh))
}

/// What [`write_gif`] wrote.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GifStats {
    /// The file (`DIR/run.gif`).
    pub path: PathBuf,
    /// Frames in it.
    pub frames: usize,
    /// Frame size [px].
    pub width: u32,
    /// Frame size [px].
    pub height: u32,
    /// File size [bytes].
    pub bytes: u64,
    /// Delay of each frame [ms].
    pub delay_ms: u32,
    /// Wall time of reading, captioning, quantising and writing [s].
    pub encode_s: f64,
}

impl GifStats {
    /// One line for the run's stderr summary.
    pub fn line(&self) -> String {
        format!(
            "animation: {} ({} frames, {}×{}, {:.1} MB, {} ms a frame; built in {:.1} s)",
            self.path.display(),
            self.frames,
            self.width,
            self.height,
            self.bytes as f64 / 1e6,
            self.delay_ms,
            self.encode_s
        )
    }
}

/// The path of step frame `index` in `dir`.
pub fn frame_path(dir: &Path, index: usize) -> PathBuf {
    dir.join(format!("frame_{index:05}.png"))
}

/// Reads frame `info` back from `dir`, downscales it to `size` and draws its caption.
fn captioned(
    dir: &Path,
    info: &FrameInfo,
    caption: &Caption,
    size: (u32, u32),
) -> Result<RgbaImage> {
    let path = frame_path(dir, info.index);
    let bytes = std::fs::read(&path).map_err(|e| Error::write(&path, e))?;
    let img = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
        .map_err(|e| Error::RenderFailed(format!("reading {} back: {e}", path.display())))?
        .into_rgb8();
    // The caption is drawn at the render's resolution, then downscaled with the frame: glyphs
    // placed on whole pixels at 12 px are unevenly spaced, at 30 px and scaled down they are not.
    let (w, h) = (img.width(), img.height());
    let mut img = img;
    let px = (f64::from(caption_px(size.1)) * f64::from(h) / f64::from(size.1.max(1))).round();
    draw_caption(img.as_mut(), w, h, &caption.text(), px as u32)?;
    let rgb = if (w, h) == size {
        img
    } else {
        image::imageops::resize(&img, size.0, size.1, image::imageops::FilterType::Triangle)
    };
    Ok(image::DynamicImage::ImageRgb8(rgb).into_rgba8())
}

/// Writes `dir/run.gif` from the frames `frames` (their PNGs in `dir`), downscaled to `size`
/// ([`gif_size`]), captioned with `captions` (one each), `delay` hundredths of a second apart,
/// quantised at NeuQuant `speed` ([`GIF_SPEED`]), looping; returns what it wrote. The file
/// appears whole or not at all.
pub fn write_gif(
    dir: &Path,
    frames: &[FrameInfo],
    captions: &[Caption],
    size: (u32, u32),
    delay: u16,
    speed: i32,
) -> Result<GifStats> {
    use image::codecs::gif::{GifEncoder, Repeat};
    use rayon::prelude::*;
    let t0 = Instant::now();
    let path = dir.join(GIF_NAME);
    let enc_err = |e: image::ImageError| {
        Error::RenderFailed(format!("GIF encoding of {}: {e}", path.display()))
    };
    let mut bytes = Vec::new();
    {
        let mut enc = GifEncoder::new_with_speed(&mut bytes, speed.clamp(1, 30));
        enc.set_repeat(Repeat::Infinite).map_err(enc_err)?;
        let delay_ms = Delay::from_numer_denom_ms(u32::from(delay) * 10, 1);
        for (chunk, caps) in frames.chunks(BATCH).zip(captions.chunks(BATCH)) {
            let imgs: Vec<Result<RgbaImage>> = chunk
                .par_iter()
                .zip(caps)
                .map(|(f, c)| captioned(dir, f, c, size))
                .collect();
            for img in imgs {
                enc.encode_frame(image::Frame::from_parts(img?, 0, 0, delay_ms))
                    .map_err(enc_err)?;
            }
        }
    }
    crate::sim::record::write_file_atomic(&path, &bytes)?;
    Ok(GifStats {
        path,
        frames: frames.len().min(captions.len()),
        width: size.0,
        height: size.1,
        bytes: bytes.len() as u64,
        delay_ms: u32::from(delay) * 10,
        encode_s: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(time: f64, clearance: f64) -> TruthStep {
        TruthStep {
            step: 0,
            time,
            obstacle: Vec::new(),
            ground: [f64::INFINITY; crate::world::truth::N_BODIES],
            clearance,
            closest: (0, crate::world::physics::Owner::Ground),
            self_clearance: 1.0,
            self_pair: (0, 2),
            self_bodies: [[f64::INFINITY; crate::world::truth::N_BODIES];
                crate::world::truth::N_BODIES],
            contacts: 0,
            self_contacts: 0,
            collision: false,
            self_collision: false,
            qdd: Default::default(),
            violations: Default::default(),
        }
    }

    #[test]
    fn captions_take_the_step_and_the_minimum_so_far() {
        let truth = [step(0.01, 0.05), step(0.02, 0.02), step(0.03, 0.04)];
        let f = |index, t| FrameInfo {
            index,
            t,
            segment: 1,
        };
        let c = captions(&[f(0, 0.005), f(1, 0.02), f(2, 0.03)], &truth);
        assert!(c[0].clearance.is_nan() && c[0].min_clearance.is_nan());
        assert_eq!((c[1].clearance, c[1].min_clearance), (0.02, 0.02));
        assert_eq!((c[2].clearance, c[2].min_clearance), (0.04, 0.02));
        assert_eq!(
            c[2].text(),
            "t 0.03 s · segment 1 · clearance 40.0 mm (min so far 20.0 mm)"
        );
    }

    #[test]
    fn sizes_and_delays() {
        assert_eq!(gif_size(1280, 720), (480, 270));
        assert_eq!(gif_size(320, 180), (320, 180));
        assert_eq!(gif_size(1000, 3), (480, 1));
        assert_eq!(delay_cs(10, 0.01), 10);
        assert_eq!(delay_cs(1, 0.01), MIN_DELAY_CS);
        assert_eq!(delay_cs(3, 0.01), 3);
    }
}
