//! Primitive meshes and overlay geometry, in world coordinates, ready for the GPU: lit triangles
//! (boxes, cylinders, spheres, capsules, convex polytopes, planes) and screen-space lines and
//! dots, which the overlay shader widens to a constant thickness in pixels.

use bytemuck::{Pod, Zeroable};
use nalgebra::{Point3, Vector3};

use crate::robot::Iso;

/// Segments around a cylinder or a sphere's equator.
pub const ROUND_SEGMENTS: usize = 32;
/// Rings from pole to pole of a sphere.
pub const SPHERE_RINGS: usize = 16;

/// An RGBA colour, components in [0, 1] (written to the image as they are, no sRGB curve).
pub type Rgba = [f32; 4];

/// A vertex of a lit triangle.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct LitVertex {
    /// Position in the world frame [m].
    pub pos: [f32; 3],
    /// Unit surface normal in the world frame (for the lighting).
    pub normal: [f32; 3],
    /// Colour before lighting.
    pub color: Rgba,
}

/// A vertex of the overlay (lines and dots). For a line vertex `other` is the segment's other
/// end and `params` = (side ±1, width px, 0, 0); for a dot `other` = `pos` and `params` =
/// (corner x ±1, corner y ±1, diameter px, 1).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct OverlayVertex {
    /// Position of this end of the segment, or of the dot's centre, in the world frame [m].
    pub pos: [f32; 3],
    /// The segment's other end (the dot's centre for a dot) [m].
    pub other: [f32; 3],
    /// Line: (side ±1, width [px], 0, 0); dot: (corner x ±1, corner y ±1, diameter [px], 1).
    pub params: [f32; 4],
    /// Colour (alpha blends).
    pub color: Rgba,
}

fn f32x3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// An indexed triangle list of lit vertices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// The vertices, referenced by `indices`.
    pub vertices: Vec<LitVertex>,
    /// Three vertex indices per triangle, counter-clockwise seen from the front (back faces are
    /// culled).
    pub indices: Vec<u32>,
}

impl Mesh {
    /// Number of triangles.
    pub fn triangles(&self) -> usize {
        self.indices.len() / 3
    }

    /// Whether there is nothing to draw.
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    fn vertex(&mut self, p: &Vector3<f64>, n: &Vector3<f64>, color: Rgba) -> u32 {
        let i = self.vertices.len() as u32;
        self.vertices.push(LitVertex {
            pos: f32x3(p),
            normal: f32x3(n),
            color,
        });
        i
    }

    /// A flat quad `a b c d` (counter-clockwise seen from the side its normal points to).
    pub fn add_quad(&mut self, corners: [Vector3<f64>; 4], color: Rgba) {
        let n = (corners[1] - corners[0])
            .cross(&(corners[2] - corners[0]))
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::z);
        let i: Vec<u32> = corners.iter().map(|c| self.vertex(c, &n, color)).collect();
        self.indices
            .extend_from_slice(&[i[0], i[1], i[2], i[0], i[2], i[3]]);
    }

    /// A box of half extents `h` placed at `pose`.
    pub fn add_box(&mut self, pose: &Iso, h: &Vector3<f64>, color: Rgba) {
        // Each face: its normal axis and two tangent axes (t1 × t2 = n).
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let mut n = Vector3::zeros();
                n[axis] = sign;
                let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
                let mut t1 = Vector3::zeros();
                t1[a1] = h[a1];
                let mut t2 = Vector3::zeros();
                t2[a2] = h[a2] * sign;
                let c = n.component_mul(h);
                let corners = [c - t1 - t2, c + t1 - t2, c + t1 + t2, c - t1 + t2]
                    .map(|p| (pose * Point3::from(p)).coords);
                self.add_quad(corners, color);
            }
        }
    }

    /// An axis-aligned cube of half side `half` centred at `c`, without the faces whose bit is
    /// set in `skip` (bit 2·axis for the face towards −axis, 2·axis + 1 towards +axis):
    /// [`Mesh::add_box`] without the pose and without allocating, for the thousands of a map's
    /// cells.
    pub fn add_cube(&mut self, c: &Vector3<f64>, half: f64, skip: u8, color: Rgba) {
        let c = f32x3(c);
        let h = half as f32;
        for axis in 0..3 {
            for (side, sign) in [-1.0f32, 1.0].into_iter().enumerate() {
                if skip & (1 << (2 * axis + side)) != 0 {
                    continue;
                }
                let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
                let mut normal = [0.0f32; 3];
                normal[axis] = sign;
                let corner = |s1: f32, s2: f32| {
                    let mut p = c;
                    p[axis] += sign * h;
                    p[a1] += s1 * h;
                    p[a2] += s2 * sign * h;
                    LitVertex {
                        pos: p,
                        normal,
                        color,
                    }
                };
                let i = self.vertices.len() as u32;
                self.vertices.extend_from_slice(&[
                    corner(-1.0, -1.0),
                    corner(1.0, -1.0),
                    corner(1.0, 1.0),
                    corner(-1.0, 1.0),
                ]);
                self.indices
                    .extend_from_slice(&[i, i + 1, i + 2, i, i + 2, i + 3]);
            }
        }
    }

    /// A cylinder of `radius` along the local z axis of `pose`, from −`half_length` to
    /// +`half_length`, with both caps.
    pub fn add_cylinder(&mut self, pose: &Iso, radius: f64, half_length: f64, color: Rgba) {
        let n = ROUND_SEGMENTS;
        let ring = |k: usize| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            Vector3::new(a.cos(), a.sin(), 0.0)
        };
        let to_world = |p: Vector3<f64>| (pose * Point3::from(p)).coords;
        let rot = |v: Vector3<f64>| pose.rotation * v;
        // Side.
        let base = self.vertices.len() as u32;
        for k in 0..=n {
            let d = ring(k);
            for z in [-half_length, half_length] {
                let p = to_world(d * radius + Vector3::z() * z);
                self.vertex(&p, &rot(d), color);
            }
        }
        for k in 0..n as u32 {
            let (a, b, c, d) = (
                base + 2 * k,
                base + 2 * k + 1,
                base + 2 * k + 2,
                base + 2 * k + 3,
            );
            self.indices.extend_from_slice(&[a, c, b, b, c, d]);
        }
        // Caps.
        for sign in [-1.0, 1.0] {
            let nz = rot(Vector3::z() * sign);
            let centre = self.vertex(&to_world(Vector3::z() * (half_length * sign)), &nz, color);
            let first = self.vertices.len() as u32;
            for k in 0..n {
                let p = to_world(ring(k) * radius + Vector3::z() * (half_length * sign));
                self.vertex(&p, &nz, color);
            }
            for k in 0..n as u32 {
                let (a, b) = (first + k, first + (k + 1) % n as u32);
                if sign > 0.0 {
                    self.indices.extend_from_slice(&[centre, a, b]);
                } else {
                    self.indices.extend_from_slice(&[centre, b, a]);
                }
            }
        }
    }

    /// A sphere of `radius` about `center`.
    pub fn add_sphere(&mut self, center: &Vector3<f64>, radius: f64, color: Rgba) {
        self.add_sphere_part(
            center,
            &Iso::identity(),
            radius,
            0.0,
            0..=SPHERE_RINGS,
            color,
        );
    }

    /// Rings `rings` (0 = south pole … [`SPHERE_RINGS`] = north pole) of a sphere of `radius`
    /// whose centre is `center` shifted by `z_shift` along the local z axis of `frame`'s
    /// rotation: the building block of spheres and capsule ends.
    fn add_sphere_part(
        &mut self,
        center: &Vector3<f64>,
        frame: &Iso,
        radius: f64,
        z_shift: f64,
        rings: std::ops::RangeInclusive<usize>,
        color: Rgba,
    ) {
        let (n, m) = (ROUND_SEGMENTS, SPHERE_RINGS);
        let base = self.vertices.len() as u32;
        let (r0, r1) = (*rings.start(), *rings.end());
        for i in r0..=r1 {
            let lat = std::f64::consts::PI * (i as f64 / m as f64 - 0.5);
            for k in 0..=n {
                let lon = std::f64::consts::TAU * k as f64 / n as f64;
                let d = Vector3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin());
                let dw = frame.rotation * d;
                let p = center + frame.rotation * (Vector3::z() * z_shift) + dw * radius;
                self.vertex(&p, &dw, color);
            }
        }
        let row = (n + 1) as u32;
        for i in 0..(r1 - r0) as u32 {
            for k in 0..n as u32 {
                let a = base + i * row + k;
                let (b, c, d) = (a + 1, a + row, a + row + 1);
                self.indices.extend_from_slice(&[a, b, d, a, d, c]);
            }
        }
    }

    /// A capsule: a cylinder of `radius` along the local z of `pose` (±`half_length`) with
    /// hemispherical ends.
    pub fn add_capsule(&mut self, pose: &Iso, radius: f64, half_length: f64, color: Rgba) {
        let c = pose.translation.vector;
        let half = SPHERE_RINGS / 2;
        self.add_sphere_part(&c, pose, radius, half_length, half..=SPHERE_RINGS, color);
        self.add_sphere_part(&c, pose, radius, -half_length, 0..=half, color);
        // An open side: the caps of add_cylinder would be hidden inside the hemispheres anyway.
        let before = self.indices.len();
        self.add_cylinder(pose, radius, half_length, color);
        let side = 6 * ROUND_SEGMENTS;
        self.indices.truncate(before + side);
    }

    /// A triangle mesh with one flat normal per triangle (convex polytopes: the normal is
    /// turned outwards, away from the centroid of `vertices`).
    pub fn add_convex(&mut self, vertices: &[Vector3<f64>], triangles: &[[u32; 3]], color: Rgba) {
        if vertices.is_empty() {
            return;
        }
        let centroid = vertices.iter().sum::<Vector3<f64>>() / vertices.len() as f64;
        for t in triangles {
            let [a, b, c] = t.map(|i| vertices.get(i as usize));
            let (Some(a), Some(b), Some(c)) = (a, b, c) else {
                continue; // an index out of range: skip the triangle, never panic
            };
            let mut n = (b - a).cross(&(c - a));
            let Some(nn) = n.try_normalize(1e-15) else {
                continue;
            };
            n = nn;
            let outward = n.dot(&(a - centroid)) >= 0.0;
            let n = if outward { n } else { -n };
            let i0 = self.vertex(a, &n, color);
            let i1 = self.vertex(b, &n, color);
            let i2 = self.vertex(c, &n, color);
            if outward {
                self.indices.extend_from_slice(&[i0, i1, i2]);
            } else {
                self.indices.extend_from_slice(&[i0, i2, i1]);
            }
        }
    }
}

/// Lines and dots drawn at a constant size in pixels.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overlay {
    /// Six vertices (two triangles) per segment or dot, widened by the overlay shader.
    pub vertices: Vec<OverlayVertex>,
}

impl Overlay {
    /// Whether there is nothing to draw.
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// A segment `a`–`b`, `width` pixels wide.
    pub fn add_segment(&mut self, a: &Vector3<f64>, b: &Vector3<f64>, width: f32, color: Rgba) {
        if (b - a).norm_squared() < 1e-18 {
            return;
        }
        let v = |p: &Vector3<f64>, o: &Vector3<f64>, side: f32| OverlayVertex {
            pos: f32x3(p),
            other: f32x3(o),
            params: [side, width, 0.0, 0.0],
            color,
        };
        // The shader offsets each vertex to the left of the direction pos → other, so the far
        // end's vertices (whose direction is reversed) take the opposite side: a0 and b0 lie on
        // one side of the line, a1 and b1 on the other. The two triangles share the diagonal
        // a0–b1 (a0, a1, b0 with a0, b0, b1 overlapped on one side and left the other side
        // bare, a bow tie half the width in the middle).
        let (a0, a1) = (v(a, b, 1.0), v(a, b, -1.0));
        let (b0, b1) = (v(b, a, -1.0), v(b, a, 1.0));
        self.vertices.extend_from_slice(&[a0, a1, b1, a0, b1, b0]);
    }

    /// A polyline through `points`, with round joins (a dot at every inner vertex).
    pub fn add_polyline(&mut self, points: &[Vector3<f64>], width: f32, color: Rgba) {
        for w in points.windows(2) {
            self.add_segment(&w[0], &w[1], width, color);
        }
        if width > 2.0 {
            for p in points.iter().skip(1).take(points.len().saturating_sub(2)) {
                self.add_dot(p, width, color);
            }
        }
    }

    /// A round dot of `diameter` pixels at `p`.
    pub fn add_dot(&mut self, p: &Vector3<f64>, diameter: f32, color: Rgba) {
        let v = |cx: f32, cy: f32| OverlayVertex {
            pos: f32x3(p),
            other: f32x3(p),
            params: [cx, cy, diameter, 1.0],
            color,
        };
        let (a, b, c, d) = (v(-1.0, -1.0), v(1.0, -1.0), v(1.0, 1.0), v(-1.0, 1.0));
        self.vertices.extend_from_slice(&[a, b, c, a, c, d]);
    }
}
