// The uniforms both pipelines read (bind group 0), prepended to lit.wgsl and overlay.wgsl by
// src/render/mod.rs; the layout matches the Rust `Globals` there.

struct Globals {
    view_proj: mat4x4<f32>,
    // Unit direction towards the key light (world), w unused.
    light_dir: vec4<f32>,
    // Image width and height [px], then unused.
    viewport: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;

