// Lit triangles: the ground, the arm, the obstacles, the markers and the translucent polytopes.
// Colours are stored as written (Rgba8Unorm target); lighting is a key light from the viewer's
// upper left plus ambient and a sky term, so every face of a primitive reads differently.

// Globals and the binding `g`: globals.wgsl, prepended.

struct VsIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec4<f32>,
};

@vertex
fn vs_main(v: VsIn) -> VsOut {
    var out: VsOut;
    out.clip = g.view_proj * vec4<f32>(v.pos, 1.0);
    out.normal = v.normal;
    out.color = v.color;
    return out;
}

@fragment
fn fs_main(in: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    var n = normalize(in.normal);
    if (!front) {
        n = -n;
    }
    let key = max(dot(n, g.light_dir.xyz), 0.0);
    let sky = 0.5 + 0.5 * n.z;
    let shade = 0.36 + 0.52 * key + 0.16 * sky;
    return vec4<f32>(min(in.color.rgb * shade, vec3<f32>(1.0)), in.color.a);
}
