//! Inequality rows of the IK-MPC (§3.4.3, §3.4.5): motion limits (eq. 3.31), the viability
//! (braking) bound that keeps the short horizon feasible near joint limits (docs/design.md, How
//! we read the thesis: no braking condition), the obstacle velocity dampers (eq. 3.15–3.18, 3.34)
//! and the self-collision dampers (eq. 3.37).
//! Pure functions; the controller ([`super::mpc`]) writes their rows into the QP.

use nalgebra::{Vector3, Vector6};

use crate::robot::{Fk, Jacobian3};

/// The thesis' self-collision pairs of frame origins (§3.4.3; docs/design.md, How we read the
/// thesis: self-collision): (4,1), (3,1), (6,1), (5,1), (6,2), (5,2).
pub const SELF_COLLISION_PAIRS: [(usize, usize); 6] =
    [(4, 1), (3, 1), (6, 1), (5, 1), (6, 2), (5, 2)];

/// ζ at predicted step `s` (1…M) of a horizon of `m` (eq. 4.2 as docs/design.md reads it, How
/// we read the thesis: linear from ζ_init at s = 1 to ζ_end at s = M; ζ_init alone for M = 1).
pub fn zeta_schedule(zeta_init: f64, zeta_end: f64, s: usize, m: usize) -> f64 {
    if m <= 1 {
        zeta_init
    } else {
        zeta_init - (zeta_init - zeta_end) * (s - 1) as f64 / (m - 1) as f64
    }
}

/// Right-hand side of the velocity damper (eq. 3.15): −ḋ ≤ ζ (d − d_s)/(d_i − d_s).
pub fn velocity_damper_rhs(zeta: f64, d: f64, d_i: f64, d_s: f64) -> f64 {
    zeta * (d - d_s) / (d_i - d_s)
}

/// A velocity damper between a moving point and an obstacle point, linearised at one
/// configuration (eq. 3.16–3.18): the row β with βᵀq̇ ≤ rhs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityDamper {
    /// Distance d between the two points \[m\].
    pub distance: f64,
    /// Unit vector n from the obstacle point to the robot point (eq. 3.16).
    pub normal: Vector3<f64>,
    /// β = −J_pᵀ n: the row on q̇ (eq. 3.18, −nᵀ J_p q̇ ≤ …).
    pub beta: Vector6<f64>,
    /// ζ (d − d_s)/(d_i − d_s).
    pub rhs: f64,
}

impl VelocityDamper {
    /// The damper of robot point `p` (Jacobian `jac`, relative to the other point's motion when
    /// both move) against point `o`; `None` outside the influence distance (d ≥ d_i) or when the
    /// points coincide (no direction).
    pub fn new(
        p: &Vector3<f64>,
        o: &Vector3<f64>,
        jac: &Jacobian3,
        zeta: f64,
        d_i: f64,
        d_s: f64,
    ) -> Option<Self> {
        let (d, normal) = Self::separation(p, o)?;
        Self::along(d, &normal, jac, zeta, d_i, d_s)
    }

    /// The damper of a pair whose distance is measured along a given unit `normal` (eq. 3.15
    /// and 3.18 with n held): `distance` = nᵀ(p − o) and `jac` the Jacobian of p − o. `None` at
    /// or beyond `d_i`. See [`Self::held_distance`] for why a pair of surfaces holds its normal.
    pub fn along(
        distance: f64,
        normal: &Vector3<f64>,
        jac: &Jacobian3,
        zeta: f64,
        d_i: f64,
        d_s: f64,
    ) -> Option<Self> {
        let mut vd = Self::unbounded_along(distance, normal, jac, d_i)?;
        vd.rhs = velocity_damper_rhs(zeta, vd.distance, d_i, d_s);
        Some(vd)
    }

    /// The distance of witness points `p` and `o` along the unit normal of the pair at the
    /// measured configuration (`measured`), and that normal: what the first predicted step's
    /// row of a pair of surfaces uses. Witness points are fixed to their bodies, but the
    /// closest points of two surfaces slide along them. Where the bodies slide past each other
    /// the fixed points drift apart sideways, and |p − o| with its turning normal reads as
    /// separation what is a surface passing by: in `table` seed 1106 with range noise, the
    /// flange passed link 1 at 0.5 m/s, 7.6 mm apart; one step ahead |p − o| gave a rate of
    /// +1.6 cm/s, the held normal −3.2 cm/s, the true distance −2.9 cm/s, and the arm drove
    /// the two into contact while every row seemed met. Along the normal held, a translation
    /// of one body changes the distance exactly as it changes the distance of the two
    /// surfaces' supporting planes. `None` where the measured points coincide (no normal).
    pub fn held_distance(
        p: &Vector3<f64>,
        o: &Vector3<f64>,
        measured: (&Vector3<f64>, &Vector3<f64>),
    ) -> Option<(f64, Vector3<f64>)> {
        let (_, normal) = Self::separation(measured.0, measured.1)?;
        Some((normal.dot(&(p - o)), normal))
    }

    /// The distance |p − o| and the unit normal (p − o)/|p − o| (the normal
    /// [`Self::held_distance`] holds); `None` where the points coincide.
    pub fn separation(p: &Vector3<f64>, o: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let diff = p - o;
        let d = diff.norm();
        (d.is_finite() && d >= 1e-9).then(|| (d, diff / d))
    }

    /// The row at `distance` along the unit `normal` (eq. 3.16–3.18) with no bound yet
    /// (rhs = ∞); `None` at or beyond `within`.
    fn unbounded_along(
        distance: f64,
        normal: &Vector3<f64>,
        jac: &Jacobian3,
        within: f64,
    ) -> Option<Self> {
        if !distance.is_finite() || distance >= within {
            return None;
        }
        Some(VelocityDamper {
            distance,
            normal: *normal,
            beta: -(jac.transpose() * normal),
            rhs: f64::INFINITY,
        })
    }

    /// Inside d_s eq. 3.15 demands an escape speed ζ(d_s − d)/(d_i − d_s) at once, which the
    /// acceleration limits may not allow: from rest, βᵀq̇_s ≥ −s·T_s·Σ|β_k|·q̈_max,k is the most
    /// that s steps can give. The right-hand side is raised to at least −`share` of that, so the
    /// damper stays satisfiable from rest and the arm backs out over the horizon instead of the
    /// QP failing step after step (`share` ≤ 0 leaves eq. 3.15 as printed).
    pub fn escape_limited(mut self, s: usize, ts: f64, qdd_max: &Vector6<f64>, share: f64) -> Self {
        if share > 0.0 {
            self.rhs = self.rhs.max(-share * s as f64 * ts * self.reach(qdd_max));
        }
        self
    }

    /// The braking bound of a pair that may approach no faster than it can stop before d_s:
    /// −ḋ ≤ √(2·a·(d − d_s)) with a = `share`·Σ|β_k|·q̈_max,k, the deceleration the joints give
    /// along the normal (a share of it: the other rows compete for the same joints). Lowers the
    /// right-hand side to that bound where eq. 3.15's linear one allows more (far from d_s the
    /// linear damper permits speeds from which no braking stops in time); inside d_s it leaves
    /// the escape demand as it is.
    pub fn braking_limited(mut self, d_s: f64, qdd_max: &Vector6<f64>, share: f64) -> Self {
        if share > 0.0 && self.distance > d_s {
            let a = share * self.reach(qdd_max);
            self.rhs = self.rhs.min((2.0 * a * (self.distance - d_s)).sqrt());
        }
        self
    }

    /// The braking bound alone ([`Self::braking_limited`]) for a pair beyond the influence
    /// distance of the linear damper, within `range`, at `distance` along the unit `normal`
    /// ([`Self::along`]); `None` outside the range.
    pub fn braking(
        distance: f64,
        normal: &Vector3<f64>,
        jac: &Jacobian3,
        d_s: f64,
        range: f64,
        qdd_max: &Vector6<f64>,
        share: f64,
    ) -> Option<Self> {
        if share <= 0.0 {
            return None;
        }
        let vd = Self::unbounded_along(distance, normal, jac, range)?;
        Some(vd.braking_limited(d_s, qdd_max, share))
    }

    /// Σ|β_k|·q̈_max,k: how fast the row's βᵀq̇ can change [m/s²].
    pub fn reach(&self, qdd_max: &Vector6<f64>) -> f64 {
        self.beta
            .iter()
            .zip(qdd_max.iter())
            .map(|(b, a)| b.abs() * a)
            .sum()
    }

    /// [`Self::escape_limited`] from the current joint velocity `qd` instead of from rest: the
    /// right-hand side is raised to at least βᵀq̇ − `share`·s·T_s·Σ|β_k|·q̈_max,k, what `share`
    /// of the acceleration limits reaches from there in s steps. For an obstacle that
    /// approaches, the escape must grow step after step until it outruns it; from rest the
    /// demand would restart at every control step and stay at one step's worth.
    pub fn escape_limited_from(
        mut self,
        s: usize,
        ts: f64,
        qdd_max: &Vector6<f64>,
        share: f64,
        qd: &Vector6<f64>,
    ) -> Self {
        if share > 0.0 {
            self.rhs = self
                .rhs
                .max(self.beta.dot(qd) - share * s as f64 * ts * self.reach(qdd_max));
        }
        self
    }
}

/// The point of segment [a, b] closest to p.
pub fn closest_point_on_segment(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    p: &Vector3<f64>,
) -> Vector3<f64> {
    let ab = b - a;
    let len2 = ab.norm_squared();
    if len2 < 1e-18 {
        return *a;
    }
    let t = ((p - a).dot(&ab) / len2).clamp(0.0, 1.0);
    a + ab * t
}

/// The robot point of link `link` (1…6) that a damper against obstacle point `o` acts on, with its
/// positional Jacobian: the frame origin (thesis), or the closest point of the link segment
/// frame(link−1) → frame(link), fixed to body `link`.
pub fn link_point(
    fk: &Fk,
    link: usize,
    o: &Vector3<f64>,
    segments: bool,
) -> (Vector3<f64>, Jacobian3) {
    if segments {
        let p = closest_point_on_segment(&fk.frame_origin(link - 1), &fk.frame_origin(link), o);
        (p, fk.point_jacobian(link, &p))
    } else {
        (fk.frame_origin(link), fk.frame_jacobian(link))
    }
}

/// One affine piece ℓ(v) = slope·v + offset of the braking curve g (see [`viability_pieces`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViabilityPiece {
    /// Slope v_j/a of the piece [s].
    pub slope: f64,
    /// Offset of the piece [rad].
    pub offset: f64,
}

/// The viability bound toward q_max (docs/design.md, How we read the thesis: no braking
/// condition): a joint at (q, q̇) can still stop before q_max with |q̈| ≤ a when
/// q + q̇²/(2a) ≤ q_max. That set is convex; it is replaced by the polygon q + g(q̇) ≤ q_max with g
/// convex, piecewise linear, g(0) = 0, and slope v_j/a on [v_{j−1}, v_j] (v_j = j·q̇_max/P). Since
/// g′(v) ≥ v/a, full braking never increases q + g(q̇) (continuous or sampled), so the polygon is
/// invariant and lies inside the true viable set: the QP that holds it at every predicted step
/// stays feasible (for the ideal plant). Returns the P pieces, g = max_j ℓ_j. Mirror for q_min:
/// −q + g(−q̇) ≤ −q_min.
pub fn viability_pieces(qd_max: f64, qdd_max: f64, pieces: usize, out: &mut Vec<ViabilityPiece>) {
    out.clear();
    let mut g_prev = 0.0;
    for j in 1..=pieces {
        let v0 = (j - 1) as f64 * qd_max / pieces as f64;
        let v1 = j as f64 * qd_max / pieces as f64;
        let slope = v1 / qdd_max;
        out.push(ViabilityPiece {
            slope,
            offset: g_prev - slope * v0,
        });
        g_prev += slope * (v1 - v0);
    }
}

/// g(v) = max_j ℓ_j(v) of [`viability_pieces`].
pub fn viability_g(pieces: &[ViabilityPiece], v: f64) -> f64 {
    pieces
        .iter()
        .map(|p| p.slope * v + p.offset)
        .fold(f64::NEG_INFINITY, f64::max)
}
