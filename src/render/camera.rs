//! Cameras of the renderer: presets close to the thesis' figures (isometric as MATLAB's default
//! 3-D view, top, side), the parser of `--camera`, automatic framing of a scene's bounding box,
//! and the one view-projection matrix that both the shaders and [`Camera::project`] use (tests
//! find a 3-D point in a frame through it).

use nalgebra::{Matrix4, Point3, Vector3, Vector4};

use crate::{Error, Result};

/// Vertical field of view of every camera [rad] (30°, a moderate telephoto that keeps the
/// perspective distortion of the arm small).
pub const FOV_Y: f64 = std::f64::consts::PI / 6.0;
/// Near clipping distance [m].
pub const NEAR: f64 = 0.02;
/// Far clipping distance [m].
pub const FAR: f64 = 30.0;
/// Fraction of the frame the framed box may fill (the rest is margin).
const FILL: f64 = 0.92;

/// A perspective camera looking from `eye` at `target`, with `up` pointing up on screen.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Position of the eye in the world frame [m].
    pub eye: Point3<f64>,
    /// The point the camera looks at, at the centre of the image [m].
    pub target: Point3<f64>,
    /// World direction that points up on screen (need not be orthogonal to the view direction).
    pub up: Vector3<f64>,
    /// Vertical field of view [rad].
    pub fov_y: f64,
}

/// The named views of `--camera`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// MATLAB's default 3-D view (azimuth −37.5°, elevation 30°), as in the thesis' figures.
    Iso,
    /// From above: x to the right, y up.
    Top,
    /// From −y: x to the right, z up.
    Side,
}

impl Preset {
    /// Unit direction from the target to the eye, and the screen's up vector.
    pub fn direction(self) -> (Vector3<f64>, Vector3<f64>) {
        match self {
            Preset::Iso => {
                let (az, el) = ((-37.5f64).to_radians(), 30f64.to_radians());
                // MATLAB: az = 0 looks from −y; positive az turns the eye counter-clockwise.
                let d = Vector3::new(-az.sin() * el.cos(), -az.cos() * el.cos(), el.sin());
                (d, Vector3::z())
            }
            Preset::Top => (Vector3::z(), Vector3::y()),
            Preset::Side => (-Vector3::y(), Vector3::z()),
        }
    }
}

/// What `--camera` asked for: a preset framed automatically, or an explicit eye (and target).
#[derive(Clone, Debug, PartialEq)]
pub enum CameraSpec {
    /// A named view, its distance chosen to frame the scene's bounds.
    Preset(Preset),
    /// An explicit eye position; the target defaults to the centre of the scene's box.
    Explicit {
        /// Eye position in the world frame [m].
        eye: Point3<f64>,
        /// The point looked at [m]; `None`: the centre of the scene's box.
        target: Option<Point3<f64>>,
    },
}

impl Default for CameraSpec {
    fn default() -> Self {
        CameraSpec::Preset(Preset::Iso)
    }
}

/// What a camera should keep in view: a set of spheres [m].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Bounds {
    /// (centre [m], radius [m]) of each sphere to keep in view.
    pub spheres: Vec<(Vector3<f64>, f64)>,
}

impl Bounds {
    /// Adds the sphere (`center`, `radius`).
    pub fn include_sphere(&mut self, center: &Vector3<f64>, radius: f64) {
        if center.iter().all(|c| c.is_finite()) && radius.is_finite() {
            self.spheres.push((*center, radius.max(0.0)));
        }
    }

    /// Lower and upper corners of the axis-aligned box around every sphere (a unit box about
    /// the origin when empty).
    pub fn aabb(&self) -> (Vector3<f64>, Vector3<f64>) {
        if self.spheres.is_empty() {
            return (Vector3::repeat(-0.5), Vector3::repeat(0.5));
        }
        self.spheres.iter().fold(
            (
                Vector3::repeat(f64::INFINITY),
                Vector3::repeat(f64::NEG_INFINITY),
            ),
            |(lo, hi), (c, r)| {
                let r = Vector3::repeat(*r);
                (lo.inf(&(c - r)), hi.sup(&(c + r)))
            },
        )
    }

    /// Centre of [`Bounds::aabb`].
    pub fn center(&self) -> Vector3<f64> {
        let (lo, hi) = self.aabb();
        (lo + hi) * 0.5
    }
}

/// Parses `--camera`: `iso`, `top`, `side`, `EX,EY,EZ` or `EX,EY,EZ:TX,TY,TZ` [m].
pub fn parse_camera(s: &str) -> Result<CameraSpec> {
    let bad = |why: &str| {
        Error::invalid(
            "--camera",
            format!("'{s}' {why} (expected iso, top, side, EX,EY,EZ or EX,EY,EZ:TX,TY,TZ)"),
        )
    };
    if let Ok(p) = <Preset as clap::ValueEnum>::from_str(s.trim(), false) {
        return Ok(CameraSpec::Preset(p));
    }
    let point = |p: &str| -> Result<Point3<f64>> {
        let v: Vec<f64> = p
            .split(',')
            .map(|c| c.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| bad("has a coordinate that is not a number"))?;
        match v.as_slice() {
            [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Point3::new(*x, *y, *z)),
            [_, _, _] => Err(bad("has a non-finite coordinate")),
            _ => Err(bad("needs three coordinates per point")),
        }
    };
    let (eye, target) = match s.split_once(':') {
        Some((e, t)) => (point(e)?, Some(point(t)?)),
        None => (point(s)?, None),
    };
    if target.is_some_and(|t| (t - eye).norm() < 1e-6) {
        return Err(bad("has the eye on the target"));
    }
    Ok(CameraSpec::Explicit { eye, target })
}

impl CameraSpec {
    /// The camera for an image of aspect `aspect` (width / height) showing `bounds`.
    pub fn camera(&self, bounds: &Bounds, aspect: f64) -> Camera {
        match self {
            CameraSpec::Preset(p) => {
                let (dir, up) = p.direction();
                frame_box(bounds, &dir, &up, aspect)
            }
            CameraSpec::Explicit { eye, target } => {
                let mut target = target.unwrap_or_else(|| Point3::from(bounds.center()));
                if (eye - target).norm() < 1e-6 {
                    // An eye on the scene's centre: look down from there rather than at nothing.
                    target.z -= 1.0;
                }
                let dir = (eye - target).normalize();
                // Up is z unless the camera looks straight down or up.
                let up = if dir.cross(&Vector3::z()).norm() < 1e-3 {
                    Vector3::y()
                } else {
                    Vector3::z()
                };
                Camera {
                    eye: *eye,
                    target,
                    up,
                    fov_y: FOV_Y,
                }
            }
        }
    }
}

/// A camera looking along `-dir` that keeps every sphere of `bounds` in the frame (with a
/// margin): aimed at the middle of their extent across the view, and just far enough back.
pub fn frame_box(bounds: &Bounds, dir: &Vector3<f64>, up: &Vector3<f64>, aspect: f64) -> Camera {
    let dir = dir.normalize();
    let forward = -dir;
    let right = forward.cross(up).normalize();
    let screen_up = right.cross(&forward);
    let c0 = bounds.center();
    // Centre the extent across the view (an orthographic estimate; the spheres are small
    // compared with the distance).
    let extent = |axis: &Vector3<f64>| {
        bounds
            .spheres
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (p, r)| {
                let x = (p - c0).dot(axis);
                (lo.min(x - r), hi.max(x + r))
            })
    };
    let (x0, x1) = extent(&right);
    let (y0, y1) = extent(&screen_up);
    let c = if x0 <= x1 && y0 <= y1 {
        c0 + right * ((x0 + x1) * 0.5) + screen_up * ((y0 + y1) * 0.5)
    } else {
        c0
    };
    let tan_v = (FOV_Y * 0.5).tan() * FILL;
    let tan_h = tan_v * aspect;
    let dist = bounds
        .spheres
        .iter()
        .map(|(p, r)| {
            let d = p - c;
            let along = d.dot(&dir) + r;
            ((d.dot(&right).abs() + r) / tan_h).max((d.dot(&screen_up).abs() + r) / tan_v) + along
        })
        .fold(0.1, f64::max);
    Camera {
        eye: Point3::from(c + dir * dist),
        target: Point3::from(c),
        up: *up,
        fov_y: FOV_Y,
    }
}

/// A right-handed perspective projection onto wgpu's clip space (depth 0 at `near`, 1 at `far`).
pub fn perspective(fov_y: f64, aspect: f64, near: f64, far: f64) -> Matrix4<f64> {
    let f = 1.0 / (fov_y * 0.5).tan();
    Matrix4::new(
        f / aspect,
        0.0,
        0.0,
        0.0,
        0.0,
        f,
        0.0,
        0.0,
        0.0,
        0.0,
        far / (near - far),
        near * far / (near - far),
        0.0,
        0.0,
        -1.0,
        0.0,
    )
}

impl Camera {
    /// The world → view transform (camera looks down its −z).
    pub fn view(&self) -> Matrix4<f64> {
        Matrix4::look_at_rh(&self.eye, &self.target, &self.up)
    }

    /// The view-projection matrix for an image of `width` × `height` pixels: what the shaders
    /// get.
    pub fn view_proj(&self, width: u32, height: u32) -> Matrix4<f64> {
        let aspect = width.max(1) as f64 / height.max(1) as f64;
        perspective(self.fov_y, aspect, NEAR, FAR) * self.view()
    }

    /// Pixel coordinates (x to the right, y down, from the top-left corner of the image) of
    /// the world point `p`, and its depth in [0, 1]; `None` when `p` is behind the camera.
    pub fn project(&self, p: &Vector3<f64>, width: u32, height: u32) -> Option<(f64, f64, f64)> {
        let clip = self.view_proj(width, height) * Vector4::new(p.x, p.y, p.z, 1.0);
        if clip.w <= 1e-9 {
            return None;
        }
        let ndc = clip.xyz() / clip.w;
        Some((
            (ndc.x + 1.0) * 0.5 * width as f64,
            (1.0 - ndc.y) * 0.5 * height as f64,
            ndc.z,
        ))
    }
}
