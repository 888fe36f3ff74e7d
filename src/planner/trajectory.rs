//! Minimum-jerk (quintic) pose segments (Alg. 3.5 lines 24–27; the thesis used MATLAB's
//! `minjerkpolytraj` with zero boundary velocity and acceleration), the time law of Alg. 3.5
//! line 16, and lengthening so that no segment asks for more joint velocity or acceleration than
//! the limits allow (checked through the Jacobian along the segment).

use nalgebra::{Vector3, Vector6};

use crate::robot::kinematics::{rotation_from_zyz, wrap_angle};
use crate::robot::{Chain, Fk, JointVector, N_JOINTS};

/// Normalised quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its first two derivatives in τ.
#[inline]
pub fn min_jerk(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    (
        10.0 * t3 - 15.0 * t3 * t + 6.0 * t3 * t2,
        30.0 * t2 - 60.0 * t3 + 30.0 * t2 * t2,
        60.0 * t - 180.0 * t2 + 120.0 * t3,
    )
}

/// max over τ of |s'(τ)|, at τ = ½ (15/8).
pub const MIN_JERK_MAX_VEL: f64 = 1.875;
/// max over τ of |s''(τ)|, at τ = ½ ∓ √3/6 (10/√3).
pub const MIN_JERK_MAX_ACC: f64 = 5.773502691896258;

/// A straight minimum-jerk segment in pose space [p; ZYZ] from `start` to `end`, starting at
/// `t0` and lasting `duration`. The end angles are unwrapped to the nearest equivalent of the
/// start's, so that the interpolation takes the short way round.
///
/// A segment may instead carry a table of samples `table_dt` apart (a joint-space motion,
/// [`Segment::joint_space`]): then `start` and `end` are its end poses and [`Segment::sample`]
/// interpolates the table.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Start time (absolute simulated time) [s].
    pub t0: f64,
    /// Duration (at least 1e-9) [s].
    pub duration: f64,
    /// Pose [p; ZYZ] at `t0` [m, rad].
    pub start: Vector6<f64>,
    /// Pose [p; ZYZ] at `t0 + duration`, angles unwrapped towards `start`'s [m, rad].
    pub end: Vector6<f64>,
    /// For a joint-space segment, its samples `table_dt` apart from `t0` (`None`: the straight
    /// quintic from `start` to `end`).
    pub table: Option<std::sync::Arc<[PoseSample]>>,
    /// Spacing of `table`'s samples [s] (0 without a table).
    pub table_dt: f64,
    /// The joint motion of a joint-space segment ([`Segment::joint_space`],
    /// [`Segment::joint_table`]).
    pub joints: Option<JointMotion>,
}

/// The joint motion a joint-space segment tracks.
#[derive(Clone, Debug, PartialEq)]
pub enum JointMotion {
    /// The minimum-jerk motion from q₀ to q₁ over the segment.
    Straight(JointVector, JointVector),
    /// Joint positions and velocities tabulated every `table_dt` from `t0`.
    Table(std::sync::Arc<[(JointVector, JointVector)]>),
}

/// One sample of a segment: pose, velocity and acceleration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseSample {
    /// Pose x_d = [p; ZYZ] [m, rad].
    pub x: Vector6<f64>,
    /// Its time derivative ẋ_d [m/s, rad/s].
    pub xd: Vector6<f64>,
    /// Its second time derivative ẍ_d [m/s², rad/s²].
    pub xdd: Vector6<f64>,
}

impl Segment {
    /// A segment whose end angles are unwrapped towards `start`'s.
    pub fn new(t0: f64, duration: f64, start: Vector6<f64>, end: Vector6<f64>) -> Segment {
        let mut e = end;
        for k in 3..6 {
            e[k] = start[k] + wrap_angle(end[k] - start[k]);
        }
        Segment {
            t0,
            duration: duration.max(1e-9),
            start,
            end: e,
            table: None,
            table_dt: 0.0,
            joints: None,
        }
    }

    /// A minimum-jerk motion in joint space from `q0` to `q1` over `duration`, as the pose
    /// reference it gives: x(t) = f₀(q(t)) (ZYZ angles unwrapped along the way) and
    /// ẋ = J_A q̇, tabulated every `dt`, and the joint motion itself ([`Segment::sample_joints`]),
    /// which the IK-MPC tracks in joint space (near a wrist singularity the pose reference of
    /// a joint motion asks for joint rates without bound).
    pub fn joint_space(
        chain: &Chain,
        t0: f64,
        duration: f64,
        q0: &JointVector,
        q1: &JointVector,
        dt: f64,
    ) -> Segment {
        let duration = duration.max(dt);
        let n = (duration / dt).ceil() as usize;
        let dt = duration / n as f64;
        let dq = q1 - q0;
        let joints: Vec<(JointVector, JointVector)> = (0..=n)
            .map(|k| {
                let (s, ds, _) = min_jerk(k as f64 / n as f64);
                (q0 + dq * s, dq * (ds / duration))
            })
            .collect();
        let table = pose_table(chain, &joints, dt);
        Segment {
            t0,
            duration,
            start: table[0].x,
            end: table[n].x,
            table: Some(table.into()),
            table_dt: dt,
            joints: Some(JointMotion::Straight(*q0, *q1)),
        }
    }

    /// A joint-space segment through the joint positions and velocities `joints`, tabulated
    /// every `dt` from `t0` (at least two samples), as the pose reference it gives (see
    /// [`Segment::joint_space`]) and the table itself, which the IK-MPC tracks.
    pub fn joint_table(
        chain: &Chain,
        t0: f64,
        joints: &[(JointVector, JointVector)],
        dt: f64,
    ) -> Segment {
        assert!(
            joints.len() >= 2 && dt > 0.0,
            "a joint table has two samples or more"
        );
        let n = joints.len() - 1;
        let table = pose_table(chain, joints, dt);
        Segment {
            t0,
            duration: n as f64 * dt,
            start: table[0].x,
            end: table[n].x,
            table: Some(table.into()),
            table_dt: dt,
            joints: Some(JointMotion::Table(joints.into())),
        }
    }

    /// A segment that holds `pose` for `duration`.
    pub fn hold(t0: f64, duration: f64, pose: Vector6<f64>) -> Segment {
        Segment::new(t0, duration, pose, pose)
    }

    /// End time `t0 + duration` [s].
    pub fn t_end(&self) -> f64 {
        self.t0 + self.duration
    }

    /// Pose, velocity and acceleration at absolute time `t` (clamped to the segment).
    pub fn sample(&self, t: f64) -> PoseSample {
        if let Some(tab) = &self.table {
            let n = tab.len() - 1;
            let u = ((t - self.t0) / self.table_dt).clamp(0.0, n as f64);
            let k = (u.floor() as usize).min(n.saturating_sub(1));
            let w = u - k as f64;
            let (a, b) = (&tab[k], &tab[(k + 1).min(n)]);
            let inside = t >= self.t0 && t <= self.t_end();
            return PoseSample {
                x: a.x * (1.0 - w) + b.x * w,
                xd: if inside {
                    a.xd * (1.0 - w) + b.xd * w
                } else {
                    Vector6::zeros()
                },
                xdd: if inside {
                    a.xdd * (1.0 - w) + b.xdd * w
                } else {
                    Vector6::zeros()
                },
            };
        }
        let tau = (t - self.t0) / self.duration;
        let (s, ds, dds) = min_jerk(tau);
        let d = self.end - self.start;
        let inside = (0.0..=1.0).contains(&tau);
        PoseSample {
            x: self.start + d * s,
            xd: if inside {
                d * (ds / self.duration)
            } else {
                Vector6::zeros()
            },
            xdd: if inside {
                d * (dds / (self.duration * self.duration))
            } else {
                Vector6::zeros()
            },
        }
    }

    /// Joint position and velocity of a joint-space segment at absolute time `t` (clamped;
    /// at rest outside the segment).
    pub fn sample_joints(&self, t: f64) -> Option<(JointVector, JointVector)> {
        let tau = (t - self.t0) / self.duration;
        let inside = (0.0..=1.0).contains(&tau);
        match self.joints.as_ref()? {
            JointMotion::Straight(q0, q1) => {
                let (s, ds, _) = min_jerk(tau);
                let qd = if inside {
                    (q1 - q0) * (ds / self.duration)
                } else {
                    JointVector::zeros()
                };
                Some((q0 + (q1 - q0) * s, qd))
            }
            JointMotion::Table(tab) => {
                let n = tab.len() - 1;
                let u = ((t - self.t0) / self.table_dt).clamp(0.0, n as f64);
                let k = (u.floor() as usize).min(n.saturating_sub(1));
                let w = u - k as f64;
                let (a, b) = (&tab[k], &tab[(k + 1).min(n)]);
                let qd = if inside {
                    a.1 * (1.0 - w) + b.1 * w
                } else {
                    JointVector::zeros()
                };
                Some((a.0 * (1.0 - w) + b.0 * w, qd))
            }
        }
    }

    /// Samples at t0, t0 + T_s, …, covering the whole segment (the last sample at its end).
    pub fn samples(&self, ts: f64) -> Vec<PoseSample> {
        let n = (self.duration / ts).ceil() as usize;
        (0..=n)
            .map(|k| self.sample((self.t0 + k as f64 * ts).min(self.t_end())))
            .collect()
    }
}

/// The pose reference of the joint states `joints`, `dt` apart: x = f₀(q) with the ZYZ angles
/// unwrapped along the way, ẋ = J_A q̇ (only the linear part at the ZYZ singularity), ẍ by
/// central differences.
fn pose_table(chain: &Chain, joints: &[(JointVector, JointVector)], dt: f64) -> Vec<PoseSample> {
    let n = joints.len() - 1;
    let mut fk = Fk::default();
    let mut table: Vec<PoseSample> = Vec::with_capacity(n + 1);
    let mut prev: Option<Vector6<f64>> = None;
    for (q, qd) in joints {
        chain.fk_into(q, &mut fk);
        let mut x = fk.ee_pose();
        if let Some(p) = prev {
            for i in 3..6 {
                x[i] = p[i] + wrap_angle(x[i] - p[i]);
            }
        }
        // At the ZYZ singularity only the linear velocity has a representation.
        let xd = match fk.analytical_jacobian() {
            Some(ja) => ja * qd,
            None => {
                let v = fk.jacobian() * qd;
                Vector6::new(v[0], v[1], v[2], 0.0, 0.0, 0.0)
            }
        };
        table.push(PoseSample {
            x,
            xd,
            xdd: Vector6::zeros(),
        });
        prev = Some(x);
    }
    for k in 0..=n {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n));
        table[k].xdd = (table[b].xd - table[a].xd) / ((b - a) as f64 * dt);
    }
    table
}

/// The time law of Alg. 3.5 line 16, squared as printed (docs/design.md, How we read the
/// thesis): τ = ‖Δp‖²/D_tot·t̄_f.
pub fn time_law(distance: f64, d_tot: f64, t_f_bar: f64) -> f64 {
    distance * distance / d_tot * t_f_bar
}

/// Pose error [p_d − p; e_o] with the orientation error e_o = ½ Σ r_i × r_d,i over the columns
/// of R and R_d: smooth everywhere (no acos near the identity, no flip at π), zero at R = R_d.
fn pose_error(p_d: &Vector3<f64>, r_d: &nalgebra::Matrix3<f64>, fk: &Fk) -> Vector6<f64> {
    let e_p = p_d - fk.ee_position();
    let r = fk.ee().rotation.matrix();
    let mut e_o = Vector3::zeros();
    for c in 0..3 {
        e_o += r.column(c).cross(&r_d.column(c));
    }
    e_o *= 0.5;
    Vector6::new(e_p.x, e_p.y, e_p.z, e_o.x, e_o.y, e_o.z)
}

/// Weight of the orientation error against the position error in the IK that checks segments:
/// √(W_ori / W_pos) = √(0.5 / 5000) of the MPC cost (§4.2.2), so that the check trades
/// orientation for position the way the controller will.
pub const IK_ORIENTATION_WEIGHT: f64 = 0.01;
/// Damping λ² of the least-squares IK steps [m²] and the largest joint change of one step [rad].
const IK_DAMPING: f64 = 1e-9;
const IK_MAX_STEP: f64 = 0.1;

/// Joint-space shape of a segment: configurations along its geometric path, found by a few
/// damped Gauss–Newton steps of inverse kinematics per sample (geometric Jacobian, orientation
/// weighted by [`IK_ORIENTATION_WEIGHT`]; no ZYZ singularity), and from them the shortest duration
/// whose minimum-jerk timing keeps |q̇| ≤ f·q̇_max and |q̈| ≤ f·q̈_max. Residuals are position
/// errors [m]: a pose segment the arm cannot follow exactly in orientation still counts as
/// feasible when the position can be followed.
#[derive(Clone, Debug)]
pub struct JointPath {
    /// Configurations at s = 0, 1/n, …, 1.
    pub q: Vec<JointVector>,
    /// Final IK position residual at each sample [m]; infinite where the path runs into a joint
    /// position limit.
    pub residuals: Vec<f64>,
    /// Largest of `residuals`.
    pub residual: f64,
}

impl JointPath {
    /// Resolves the segment's path from the configuration `q0` (at its start) in `n` steps.
    pub fn resolve(chain: &Chain, seg: &Segment, q0: &JointVector, n: usize) -> JointPath {
        let n = n.max(2);
        let mut fk = Fk::default();
        let mut q = *q0;
        let mut out = Vec::with_capacity(n + 1);
        out.push(q);
        let mut residual = 0.0f64;
        let mut residuals = vec![0.0];
        let (lo, hi) = chain.position_limits();
        for k in 1..=n {
            let s = k as f64 / n as f64;
            let x = seg.start + (seg.end - seg.start) * s;
            let p_d = Vector3::new(x[0], x[1], x[2]);
            let r_d = rotation_from_zyz(&Vector3::new(x[3], x[4], x[5]));
            let mut e = Vector6::zeros();
            let mut clamped = false;
            for it in 0..=10 {
                chain.fk_into(&q, &mut fk);
                e = pose_error(&p_d, &r_d, &fk);
                if it == 10 || e.fixed_rows::<3>(0).amax() < 1e-10 {
                    break;
                }
                let mut j = fk.jacobian();
                for r in 3..6 {
                    j.row_mut(r).scale_mut(IK_ORIENTATION_WEIGHT);
                    e[r] *= IK_ORIENTATION_WEIGHT;
                }
                // Damped least squares: robust near singular configurations.
                let jjt = j * j.transpose() + nalgebra::Matrix6::identity() * IK_DAMPING;
                let Some(y) = jjt.cholesky().map(|c| c.solve(&e)) else {
                    break;
                };
                let mut step = j.transpose() * y;
                let big = step.amax();
                if big > IK_MAX_STEP {
                    step *= IK_MAX_STEP / big;
                }
                if !step.iter().all(|v| v.is_finite()) {
                    break;
                }
                q += step;
                for i in 0..N_JOINTS {
                    if q[i] < lo[i] || q[i] > hi[i] {
                        clamped = true;
                        q[i] = q[i].clamp(lo[i], hi[i]);
                    }
                }
            }
            // A path that runs into a joint limit cannot be timed: mark it unfollowable there.
            let e_p = if clamped {
                f64::INFINITY
            } else {
                e.fixed_rows::<3>(0).amax()
            };
            residual = residual.max(e_p);
            residuals.push(e_p);
            out.push(q);
        }
        JointPath {
            q: out,
            residuals,
            residual,
        }
    }

    /// Shortest duration for which the minimum-jerk timing of this path keeps joint velocity
    /// and acceleration within `fraction` of the limits: q̇ = q'(s) ṡ, q̈ = q''(s) ṡ² + q'(s) s̈.
    /// Only the part of the path where the IK converged (residual below `tolerance`) counts:
    /// beyond it the configurations say nothing about the rates the segment needs.
    pub fn min_duration(
        &self,
        qd_max: &[f64; N_JOINTS],
        qdd_max: &[f64; N_JOINTS],
        fraction: f64,
        tolerance: f64,
    ) -> f64 {
        let n = self.q.len() - 1;
        let good = self
            .residuals
            .iter()
            .position(|&r| r > tolerance)
            .unwrap_or(n + 1);
        let h = 1.0 / n as f64;
        let mut t_req = 0.0f64;
        for k in 0..good.min(n + 1) {
            let s = k as f64 * h;
            let (_, ds, dds) = min_jerk(s);
            // Finite differences in s (one-sided at the ends).
            let (km, kp) = (k.saturating_sub(1), (k + 1).min(n));
            let dq = (self.q[kp] - self.q[km]) / ((kp - km) as f64 * h);
            let ddq = if k == 0 || k == n {
                let (a, b, c) = if k == 0 {
                    (0, 1, 2.min(n))
                } else {
                    (n - 2.min(n), n - 1, n)
                };
                (self.q[c] - self.q[b] * 2.0 + self.q[a]) / (h * h)
            } else {
                (self.q[k + 1] - self.q[k] * 2.0 + self.q[k - 1]) / (h * h)
            };
            for j in 0..N_JOINTS {
                let v = (dq[j] * ds).abs();
                t_req = t_req.max(v / (fraction * qd_max[j]));
                let a = (ddq[j] * ds * ds + dq[j] * dds).abs();
                t_req = t_req.max((a / (fraction * qdd_max[j])).sqrt());
            }
        }
        t_req
    }

    /// Peak joint velocity and acceleration of the path timed over `duration` (for checks).
    pub fn peaks(&self, duration: f64) -> ([f64; N_JOINTS], [f64; N_JOINTS]) {
        let n = self.q.len() - 1;
        let h = 1.0 / n as f64;
        let mut v = [0.0f64; N_JOINTS];
        let mut a = [0.0f64; N_JOINTS];
        for k in 1..n {
            let (_, ds, dds) = min_jerk(k as f64 * h);
            let dq = (self.q[k + 1] - self.q[k - 1]) / (2.0 * h);
            let ddq = (self.q[k + 1] - self.q[k] * 2.0 + self.q[k - 1]) / (h * h);
            for j in 0..N_JOINTS {
                v[j] = v[j].max((dq[j] * ds / duration).abs());
                a[j] = a[j].max(((ddq[j] * ds * ds + dq[j] * dds) / (duration * duration)).abs());
            }
        }
        (v, a)
    }
}
