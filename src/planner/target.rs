//! Temporary target shifting (Algorithm 3.3) and orientation positioning (Algorithm 3.4).

use nalgebra::Vector3;

use super::polytope::Polytope;
use crate::perception::Scan;

/// What Algorithm 3.3 decided.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TempTarget {
    /// The temporary target p_temp (inside the polytope).
    pub point: Vector3<f64>,
    /// The aim point p̂_Li the segment was clipped towards (the target when visible).
    pub aim: Vector3<f64>,
    /// Whether the target was visible (some candidate within TOL_sc of its direction).
    pub visible: bool,
    /// Cosine similarity of the chosen candidate with the target direction (1 when visible).
    pub cosine: f64,
}

/// Fraction of the way to the polytope boundary at which p_temp is placed, so that it lies
/// strictly inside (the printed 1000-sample search lands within 1/1000 of the boundary too).
const INSIDE_FRACTION: f64 = 0.999;

/// Stop short of the free-space boundary by `inset`, but never behind the start.
fn usable_inset(poly: &Polytope, p_ee: &Vector3<f64>, inset: f64) -> f64 {
    inset.clamp(0.0, poly.margin(p_ee).max(0.0))
}

/// The farthest point of the segment p_EE → `aim` inside the polytope eroded by `inset`.
fn clip_toward(
    poly: &Polytope,
    p_ee: &Vector3<f64>,
    aim: &Vector3<f64>,
    inset: f64,
) -> Vector3<f64> {
    let t = poly.clip_segment_inset(p_ee, aim, inset);
    p_ee + (aim - p_ee) * (t * INSIDE_FRACTION)
}

/// Algorithm 3.3. Candidates are readings with distance > min(ε̄, ‖p_target − p_EE‖)
/// (max-range readings included: they are free directions). The printed rule is distance > ε̄;
/// a ray that runs past a target nearer than ε̄ before it hits anything sees that target all the
/// same, so such rays count as free as well (`table`: the floor 0.33 m below the end effector
/// made every downward ray a non-candidate, and the target 0.18 m away never visible).
/// Visibility needs a candidate with cosine > TOL_sc and `allow_visible` (Alg. 3.5's flag₁: not
/// stuck). Otherwise the candidate with the largest cosine below
/// `max_cos` is the aim. The temporary target is the farthest point of the segment p_EE → aim
/// inside the polytope, computed exactly instead of on 1000 samples, and kept `inset` inside its
/// faces (the planner passes d̄_s: the end effector is a body, and aiming it at the very boundary
/// of the free space puts that body inside the security distance). With no candidate at all
/// the aim is the target itself (the segment is clipped to the polytope all the same).
#[allow(clippy::too_many_arguments)] // the inputs of Alg. 3.3, as the thesis lists them
pub fn temp_target(
    scan: &Scan,
    poly: &Polytope,
    p_ee: &Vector3<f64>,
    p_target: &Vector3<f64>,
    eps_bar: f64,
    tol_sc: f64,
    max_cos: f64,
    allow_visible: bool,
    inset: f64,
) -> TempTarget {
    let to_target = p_target - p_ee;
    let dist = to_target.norm();
    let inset = usable_inset(poly, p_ee, inset);
    let clip = |aim: &Vector3<f64>| clip_toward(poly, p_ee, aim, inset);
    if dist < 1e-12 {
        return TempTarget {
            point: *p_ee,
            aim: *p_target,
            visible: true,
            cosine: 1.0,
        };
    }
    let pt = to_target / dist;
    let mut visible = false;
    let mut best: Option<(f64, Vector3<f64>)> = None;
    let free_beyond = eps_bar.min(dist);
    for (p, &d) in scan.points.iter().zip(&scan.distances) {
        if d <= free_beyond {
            continue;
        }
        let v = p - p_ee;
        let n = v.norm();
        if n < 1e-12 {
            continue;
        }
        let c = v.dot(&pt) / n;
        if c > tol_sc {
            visible = true;
        }
        if c < max_cos && best.is_none_or(|(bc, _)| c > bc) {
            best = Some((c, *p));
        }
    }
    if visible && allow_visible {
        return TempTarget {
            point: clip(p_target),
            aim: *p_target,
            visible: true,
            cosine: 1.0,
        };
    }
    match best {
        Some((c, aim)) => TempTarget {
            point: clip(&aim),
            aim,
            visible: false,
            cosine: c,
        },
        None => TempTarget {
            point: clip(p_target),
            aim: *p_target,
            visible,
            cosine: 1.0,
        },
    }
}

/// Algorithm 3.4: ZYZ angles whose z axis points from `from` towards `to`. The printed steps
/// give φ = atan2(p_y, p_x), θ = atan2(√(p_x² + p_y²), p_z) and ψ = atan2(0, 0) = 0 (the roll about
/// the pointing axis is free). `None` when the two points coincide.
pub fn orientation_toward(from: &Vector3<f64>, to: &Vector3<f64>) -> Option<Vector3<f64>> {
    let d = to - from;
    let n = d.norm();
    if n < 1e-12 {
        return None;
    }
    let u = d / n;
    let phi = u.y.atan2(u.x);
    let theta = (u.x * u.x + u.y * u.y).sqrt().atan2(u.z);
    Some(Vector3::new(phi, theta, 0.0))
}
