//! Renders one frame of the cluttered scenario (40 steps in) and prints where the time goes:
//! `cargo run --release --example render_frame -- [OUT.png] [iso|top|side|EYE[:TARGET]]`;
//! `MAP=1` runs with the world model and draws its cells (`--frame-map`).

use std::time::Instant;
use twin::render::{parse_camera, scene, FrameBench};

fn main() -> twin::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let out = args.get(1).cloned().unwrap_or_else(|| "frame.png".into());
    let mut b = FrameBench::with_map(1280, 720, std::env::var_os("MAP").is_some())?;
    if let Some(c) = args.get(2) {
        b.camera = parse_camera(c)?;
    }
    println!("adapter: {}", b.renderer.describe());
    let chain = twin::robot::Chain::mycobot280();
    let draw = scene::build(&b.snapshot, &chain, 720);
    println!(
        "{} opaque + {} translucent triangles, {} overlay vertices",
        draw.opaque.triangles(),
        draw.translucent.triangles(),
        draw.overlay.vertices.len()
    );
    if let Some(m) = &b.snapshot.occupancy {
        println!(
            "map: {} occupied cells, {} cells of the boundary of unknown space",
            m.occupied.len(),
            m.unknown.len()
        );
    }
    b.frame()?;
    if std::env::var("EMPTY").is_ok() {
        empty(&mut b)?;
    }
    for _ in 0..5 {
        let t0 = Instant::now();
        let draw = scene::build(&b.snapshot, &chain, 720);
        let t1 = Instant::now();
        let cam = b.renderer.camera_for(&b.snapshot, &b.camera);
        let f = b.renderer.render(&draw, &cam)?;
        let t2 = Instant::now();
        let png = f.encode_png()?;
        let t3 = Instant::now();
        println!(
            "build {:.1} ms, render+readback {:.1} ms, png {:.1} ms ({} kB)",
            (t1 - t0).as_secs_f64() * 1e3,
            (t2 - t1).as_secs_f64() * 1e3,
            (t3 - t2).as_secs_f64() * 1e3,
            png.len() / 1024
        );
    }
    b.renderer
        .render_snapshot(&b.snapshot, &b.camera)?
        .write_png(std::path::Path::new(&out))?;
    println!("wrote {out}");
    Ok(())
}

/// Not part of the example's job: timings of an empty draw list (clear + resolve + read-back).
#[allow(dead_code)]
fn empty(b: &mut FrameBench) -> twin::Result<()> {
    let cam = b.renderer.camera_for(&b.snapshot, &b.camera);
    for _ in 0..3 {
        let t0 = Instant::now();
        b.renderer.render(&scene::DrawList::default(), &cam)?;
        println!("empty: {:.1} ms", t0.elapsed().as_secs_f64() * 1e3);
    }
    Ok(())
}
