//! One 1280×720 frame of the cluttered scenario (arm, 14 obstacles, scan, polytope, segment,
//! path): scene build, render, read-back and PNG encoding, on whatever adapter wgpu picks (the
//! software driver on a machine without a GPU; goal: median ≤ 100 ms); and the same frame with
//! the world model's cells drawn (`--frame-map`).

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::time::Duration;
use twin::render::FrameBench;

fn render(c: &mut Criterion) {
    let mut bench = FrameBench::new(1280, 720).expect("a graphics adapter (see the README)");
    eprintln!("adapter: {}", bench.renderer.describe());
    bench.frame().expect("warm-up frame");
    let mut g = c.benchmark_group("render");
    g.sample_size(20).measurement_time(Duration::from_secs(6));
    g.bench_function("frame 1280x720", |b| {
        b.iter(|| black_box(bench.frame().expect("frame")))
    });
    let mut map = FrameBench::with_map(1280, 720, true).expect("a graphics adapter");
    map.frame().expect("warm-up frame");
    g.bench_function("frame 1280x720 map", |b| {
        b.iter(|| black_box(map.frame().expect("frame")))
    });
    g.finish();
}

criterion_group!(benches, render);
criterion_main!(benches);
