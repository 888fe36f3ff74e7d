// Overlay: lines and round dots of a constant size in pixels (the grid, the LiDAR returns, the
// planned segment, the executed path, the polytope edges). Each line segment is a quad whose
// vertices are pushed sideways in screen space; each dot a square whose corners are pushed out
// and whose fragments outside the inscribed disc are discarded.

// Globals and the binding `g`: globals.wgsl, prepended.

struct VsIn {
    @location(0) pos: vec3<f32>,
    // Line: the segment's other end. Dot: unused.
    @location(1) other: vec3<f32>,
    // Line: (side ±1, width px, 0, 0). Dot: (corner x ±1, corner y ±1, diameter px, 1).
    @location(2) params: vec4<f32>,
    @location(3) color: vec4<f32>,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec4<f32>,
    // Dot: the corner in [-1, 1]²; line: (0, side).
    @location(1) corner: vec2<f32>,
    @location(2) is_dot: f32,
};

// Pulls overlay geometry this far towards the camera in depth (NDC), so lines lying on a surface
// (grid on the ground, polytope edges) win the depth test against it.
const DEPTH_BIAS: f32 = 2.0e-5;

@vertex
fn vs_main(v: VsIn) -> VsOut {
    var out: VsOut;
    let a = g.view_proj * vec4<f32>(v.pos, 1.0);
    let half_px = 0.5 * g.viewport.xy;
    var offset_px: vec2<f32>;
    if (v.params.w > 0.5) {
        offset_px = v.params.xy * (0.5 * v.params.z);
        out.corner = v.params.xy;
        out.is_dot = 1.0;
    } else {
        let b = g.view_proj * vec4<f32>(v.other, 1.0);
        var d = (b.xy / b.w - a.xy / a.w) * half_px;
        if (length(d) < 1.0e-6) {
            d = vec2<f32>(1.0, 0.0);
        }
        d = normalize(d);
        offset_px = vec2<f32>(-d.y, d.x) * (v.params.x * 0.5 * v.params.y);
        out.corner = vec2<f32>(0.0, v.params.x);
        out.is_dot = 0.0;
    }
    out.clip = vec4<f32>(a.xy + offset_px / half_px * a.w, a.z - DEPTH_BIAS * a.w, a.w);
    out.color = v.color;
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    if (in.is_dot > 0.5 && dot(in.corner, in.corner) > 1.0) {
        discard;
    }
    return in.color;
}
