//! References for the IK-MPC experiments of §4.2.2: the `arc` (docs/design.md, How we read the
//! thesis: the printed circle cannot be tracked within the joint limits) and a straight segment out
//! and back (the sphere test, Fig. 4.8), both timed by minimum-jerk profiles, sampled at T_s.

use nalgebra::{Vector3, Vector6};

/// Minimum-jerk time law s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on τ ∈ [0, 1] and its derivative ds/dτ.
pub fn min_jerk(tau: f64) -> (f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let s = t * t * t * (10.0 - 15.0 * t + 6.0 * t * t);
    let ds = 30.0 * t * t * (1.0 - t) * (1.0 - t);
    (s, ds)
}

/// Sampled reference: pose x_d(k) = [p; ZYZ] and velocity ẋ_d(k), k = 0…N.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Reference {
    /// Pose x_d(k) = [p; ZYZ] at each sample [m, rad].
    pub x: Vec<Vector6<f64>>,
    /// Velocity ẋ_d(k) at each sample [m/s, rad/s].
    pub xd: Vec<Vector6<f64>>,
}

impl Reference {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.x.len()
    }
    /// Whether empty.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// A path p(σ), σ ∈ [0, 1], with dp/dσ.
fn out_and_back(
    path: impl Fn(f64) -> (Vector3<f64>, Vector3<f64>),
    zyz: Vector3<f64>,
    leg_s: f64,
    ts: f64,
) -> Reference {
    let steps_leg = (leg_s / ts).round() as usize;
    let mut r = Reference::default();
    for k in 0..=2 * steps_leg {
        let (sigma, dsigma) = if k <= steps_leg {
            let (s, ds) = min_jerk(k as f64 / steps_leg as f64);
            (s, ds / leg_s)
        } else {
            let (s, ds) = min_jerk((k - steps_leg) as f64 / steps_leg as f64);
            (1.0 - s, -ds / leg_s)
        };
        let (p, dp) = path(sigma);
        let v = dp * dsigma;
        r.x.push(Vector6::new(p.x, p.y, p.z, zyz.x, zyz.y, zyz.z));
        r.xd.push(Vector6::new(v.x, v.y, v.z, 0.0, 0.0, 0.0));
    }
    r
}

/// The `arc` reference (docs/design.md, How we read the thesis): the circular arc from `p_init` to
/// `p_target` in the vertical plane through the chord, bulging below the chord by half the
/// half-chord, out in `leg_s` seconds and back along the same arc in `leg_s`, each leg
/// minimum-jerk, orientation constant.
pub fn arc(
    p_init: Vector3<f64>,
    p_target: Vector3<f64>,
    zyz: Vector3<f64>,
    leg_s: f64,
    ts: f64,
) -> Reference {
    let chord = p_target - p_init;
    let h = chord.norm() / 2.0;
    let c_hat = chord / (2.0 * h);
    // In-plane direction perpendicular to the chord, pointing down.
    let plane_n = c_hat.cross(&Vector3::z());
    let mut w = if plane_n.norm() > 1e-9 {
        plane_n.normalize().cross(&c_hat)
    } else {
        Vector3::x()
    };
    if w.z > 0.0 {
        w = -w;
    }
    let sag = h / 2.0;
    let radius = (h * h + sag * sag) / (2.0 * sag);
    let mid = (p_init + p_target) / 2.0;
    let centre = mid - w * (radius - sag);
    let alpha = (h / radius).asin();
    let path = move |sigma: f64| {
        let th = -alpha + 2.0 * alpha * sigma;
        let p = centre + (w * th.cos() + c_hat * th.sin()) * radius;
        let dp = (-w * th.sin() + c_hat * th.cos()) * radius * 2.0 * alpha;
        (p, dp)
    };
    out_and_back(path, zyz, leg_s, ts)
}

/// A straight segment from `p_init` to `p_target` and back, each leg minimum-jerk in `leg_s`.
pub fn straight(
    p_init: Vector3<f64>,
    p_target: Vector3<f64>,
    zyz: Vector3<f64>,
    leg_s: f64,
    ts: f64,
) -> Reference {
    let d = p_target - p_init;
    out_and_back(move |s| (p_init + d * s, d), zyz, leg_s, ts)
}
