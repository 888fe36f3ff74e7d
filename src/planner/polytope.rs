//! Convex under-approximation of the free space (Algorithm 3.2).
//!
//! Vertices start on a sphere of radius d_min around p_EE (d_min: the closest reading) in the
//! directions of a [`DirectionMesh`] and are pushed out radially in d_step increments, one vertex
//! after the other in rounds ("the operation repeats for the next vertex … until all γ_i are
//! set", §3.3.2), while the polytope holds no sensor return and the vertex stays within r_Li.
//! Finally the polytope is intersected with the workspace W.
//!
//! How the "hull holds no return" test is made cheap (the thesis recomputed the hull after every
//! step: 106 ms in MATLAB). Growth uses a local test: a vertex may move out as long as the
//! faces around it on the fixed direction mesh (its star) keep every return of their cones below
//! them; the test is monotone in the push, so each vertex's farthest d_step increment is found by
//! bisection, in rounds (neighbours that moved can free a vertex again), and no vertex may spike
//! past 1.1 times its farthest neighbour per round. The local test does not see everything the
//! true hull covers, so a repair follows: the convex hull of the vertices is computed, every
//! return is checked against it, and for each return inside (or within its inflation δ), the
//! movable vertices of the hull face nearest to it are scaled about p_EE until the face passes δ
//! below it; repeat until none is inside (a safety net falls back to the start sphere). The result
//! is the true hull, so the polytope holds no return exactly as the printed method requires.
//!
//! Inflation (the fix for obstacles that fall between rays). Every reading may lie up to d_res
//! behind the surface (distances are rounded up), and at a silhouette — where a neighbouring ray
//! missed or returned from much farther — an edge can hide in the gap to the next ray. The planner
//! gives each return an inflation δ (`planner::return_inflation`: d_res, plus one ray gap ρ·2·sin(Δ/2)
//! at silhouettes), and the polytope must keep every return δ away from each of its face planes
//! (which over-approximates "within δ of the hull"). A face whose cone holds no return of an
//! obstacle can still reach past its silhouette into a corner no ray saw, so the grown polytope is
//! finally scaled about p_EE by 1 − 2 sin(Δ/2) (uniform scaling keeps it convex). The measured
//! effect is in the README and in `PlannerParams::n_vertices`.

use nalgebra::{Matrix3, Vector3};
use parry3d_f64::math::Vector as PVec;

use super::sphere::DirectionMesh;
use crate::perception::Scan;
use crate::robot::Workspace;

/// A convex polytope {x : n_i·x ≤ b_i} with its vertices and a triangle mesh for drawing.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Polytope {
    /// Outward unit normals.
    pub normals: Vec<Vector3<f64>>,
    /// Plane offsets b_i, one per normal: n_i·x ≤ b_i inside [m].
    pub offsets: Vec<f64>,
    /// Vertices of the polytope (after the intersection with W).
    pub vertices: Vec<Vector3<f64>>,
    /// Triangles over `vertices` for drawing.
    pub triangles: Vec<[u32; 3]>,
    /// The point it was grown around (p_EE).
    pub center: Vector3<f64>,
    /// Closest reading distance the growth started from [m].
    pub d_min: f64,
}

/// The plane (unit normal, offset n·x ≤ offset) of hull triangle (a, b, c), its normal pointing
/// away from the interior point `inside`; `None` for a degenerate triangle.
pub(super) fn face_plane(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
    inside: &Vector3<f64>,
) -> Option<(Vector3<f64>, f64)> {
    let n = (b - a).cross(&(c - a));
    let len = n.norm();
    if len < 1e-18 {
        return None;
    }
    let mut n = n / len;
    if n.dot(&(inside - a)) > 0.0 {
        n = -n;
    }
    Some((n, n.dot(a)))
}

impl Polytope {
    /// Smallest slack min_i (b_i − n_i·p): ≥ 0 inside.
    pub fn margin(&self, p: &Vector3<f64>) -> f64 {
        self.normals
            .iter()
            .zip(&self.offsets)
            .map(|(n, b)| b - n.dot(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether `p` lies inside, allowing `tol` outside each face. Stops at the first face that
    /// excludes `p` (the loop asks this of every return of every scan).
    pub fn contains(&self, p: &Vector3<f64>, tol: f64) -> bool {
        self.normals
            .iter()
            .zip(&self.offsets)
            .all(|(n, b)| b - n.dot(p) >= -tol)
    }

    /// Largest t ∈ [0, 1] with p0 + t (p1 − p0) inside (p0 assumed inside).
    pub fn clip_segment(&self, p0: &Vector3<f64>, p1: &Vector3<f64>) -> f64 {
        self.clip_segment_inset(p0, p1, 0.0)
    }

    /// [`Polytope::clip_segment`] against the polytope eroded by `inset` (every face moved in).
    pub fn clip_segment_inset(&self, p0: &Vector3<f64>, p1: &Vector3<f64>, inset: f64) -> f64 {
        let d = p1 - p0;
        let mut t = 1.0f64;
        for (n, b) in self.normals.iter().zip(&self.offsets) {
            let nd = n.dot(&d);
            if nd > 1e-15 {
                t = t.min(((b - inset - n.dot(p0)) / nd).max(0.0));
            }
        }
        t
    }

    /// Volume from the drawing mesh (divergence theorem about the centre) [m³].
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let a = self.vertices[t[0] as usize] - self.center;
                let b = self.vertices[t[1] as usize] - self.center;
                let c = self.vertices[t[2] as usize] - self.center;
                a.dot(&b.cross(&c)).abs() / 6.0
            })
            .sum()
    }
}

/// Why no polytope could be built.
#[derive(Clone, Debug, PartialEq)]
pub enum NoFreeSpace {
    /// The scan has no rays at all: nothing is known around the end effector.
    EmptyScan,
    /// A return (inflated) touches the end effector: there is no room to grow from.
    TooClose {
        /// The closest reading less its inflation, from p_EE [m] (≤ 1 mm here).
        d_min: f64,
    },
}

/// Reused buffers and the direction mesh: repeated builds do not allocate their big arrays.
#[derive(Clone, Debug)]
pub struct PolytopeBuilder {
    mesh: DirectionMesh,
    radius: Vec<f64>,
    blocked: Vec<bool>,
    /// Returns bucketed by the triangle whose cone holds them: (point, inflation δ).
    buckets: Vec<Vec<(Vector3<f64>, f64)>>,
    /// All returns with their inflation, for the final check against the true hull.
    returns: Vec<(Vector3<f64>, f64)>,
    /// Planes of the current hull (outward normal, offset).
    planes: Vec<(Vector3<f64>, f64)>,
}

/// Most growth rounds (each vertex pushed as far as its neighbours allow).
const GROWTH_ROUNDS: usize = 60;
/// A vertex grows to at most this multiple of its farthest neighbour's radius per round.
const SPIKE: f64 = 1.1;

/// Most repair rounds (hull + check) before the safety net.
const REPAIR_ROUNDS: usize = 200;

impl PolytopeBuilder {
    /// A builder over `n_vertices` directions (`planner.n_vertices`, the thesis' n_v; 12 to
    /// 20 000).
    pub fn new(n_vertices: usize) -> crate::Result<PolytopeBuilder> {
        let mesh = DirectionMesh::new(n_vertices)?;
        let n = mesh.directions.len();
        let nt = mesh.triangles.len();
        Ok(PolytopeBuilder {
            mesh,
            radius: vec![0.0; n],
            blocked: vec![false; n],
            buckets: vec![Vec::new(); nt],
            returns: Vec::new(),
            planes: Vec::new(),
        })
    }

    /// The direction mesh in use.
    pub fn mesh(&self) -> &DirectionMesh {
        &self.mesh
    }

    /// Algorithm 3.2 around `p` from the readings of `scan`, intersected with `ws`.
    ///
    /// `inflate` is the angular ray spacing [rad] and d_res [m] used to inflate returns, or
    /// `None`. If `p` lies outside W (W is an inner approximation, so a reachable p can be a few
    /// millimetres out), each face of W that p violates is moved out to pass 1 mm beyond p, so
    /// the result always contains p.
    pub fn build(
        &mut self,
        scan: &Scan,
        p: &Vector3<f64>,
        ws: &Workspace,
        d_step: f64,
        range: f64,
        inflate: Option<(&[f64], f64)>,
    ) -> Result<Polytope, NoFreeSpace> {
        if scan.is_empty() {
            return Err(NoFreeSpace::EmptyScan);
        }
        let delta = |k: usize| match inflate {
            Some((d, _)) => d.get(k).copied().unwrap_or(0.0),
            None => 0.0,
        };
        // d_min: the closest reading (returns and max-range readings alike, as printed), less
        // the inflation of returns.
        let mut d_min = f64::INFINITY;
        for b in &mut self.buckets {
            b.clear();
        }
        self.returns.clear();
        for (k, (pt, &hit)) in scan.points.iter().zip(&scan.hit).enumerate() {
            if !scan.is_valid(k) || scan.is_on_arm(k) {
                // A lost reading says nothing: neither a return nor free space; a return on
                // the arm itself is no obstacle of the end effector's free space.
                continue;
            }
            let v = pt - p;
            let dist = v.norm();
            if !hit {
                d_min = d_min.min(dist);
                continue;
            }
            let dl = delta(k);
            d_min = d_min.min(dist - dl);
            if dist > 1e-12 {
                let t = self.mesh.locate(&(v / dist));
                self.buckets[t as usize].push((*pt, dl));
                self.returns.push((*pt, dl));
            }
        }
        d_min = d_min.min(range);
        // Start strictly inside the ball of radius d_min (the inscribed mesh touches it only at
        // the vertices).
        let r0 = d_min * 0.999;
        if r0.is_nan() || r0 <= 1e-3 {
            return Err(NoFreeSpace::TooClose { d_min });
        }
        self.radius.iter_mut().for_each(|r| *r = r0);
        self.blocked.iter_mut().for_each(|b| *b = false);
        let n = self.radius.len();
        // Rounds over the vertices; in each, a vertex is pushed out in d_step increments as far
        // as its faces (with the neighbours where they are now) hold no return and it stays in
        // range. The test is monotone in the push, so the farthest increment is found by
        // bisection. Rounds repeat until no vertex moves (neighbours that moved can free it).
        for _ in 0..GROWTH_ROUNDS {
            let mut moved = false;
            for i in 0..n {
                if self.blocked[i] {
                    continue;
                }
                let base = self.radius[i];
                // No spikes: a vertex may reach at most SPIKE times its farthest neighbour (the
                // hull of a spike sweeps over other cones and would only be cut back later).
                let nb = self.mesh.neighbours[i]
                    .iter()
                    .map(|&j| self.radius[j as usize])
                    .fold(0.0, f64::max);
                let cap = range.min(SPIKE * nb.max(base));
                let kmax = ((cap - base) / d_step + 1e-9).floor().max(0.0) as i64;
                let at_range = cap >= range;
                let (mut lo, mut hi) = (0i64, kmax);
                while lo < hi {
                    let mid = (lo + hi + 1) / 2;
                    self.radius[i] = base + mid as f64 * d_step;
                    if self.star_holds_return(i, p) {
                        hi = mid - 1;
                    } else {
                        lo = mid;
                    }
                }
                self.radius[i] = base + lo as f64 * d_step;
                if lo == kmax && at_range {
                    self.blocked[i] = true; // at the range
                }
                moved |= lo > 0;
            }
            if !moved {
                break;
            }
        }
        self.repair(p, d_step, r0);
        if let Some((_, spacing)) = inflate {
            // Shrink by one ray gap: an obstacle edge can hide between two rays up to one gap
            // (ρ·Δ at distance ρ) inside a face that no return touched. Uniform scaling about p
            // keeps the surface convex.
            let k = 1.0 - 2.0 * (spacing / 2.0).sin();
            self.radius.iter_mut().for_each(|r| *r *= k);
        }
        Ok(self.assemble(p, ws, d_min))
    }

    /// Vertices and triangles of the convex hull of the current vertices.
    fn hull_mesh(&self, p: &Vector3<f64>) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
        let pts: Vec<PVec> = (0..self.radius.len())
            .map(|i| {
                let v = self.vertex(i as u32, p);
                PVec::new(v.x, v.y, v.z)
            })
            .collect();
        match parry3d_f64::transformation::try_convex_hull(&pts) {
            Ok((hv, ht)) => (hv.iter().map(|v| Vector3::new(v.x, v.y, v.z)).collect(), ht),
            Err(_) => (Vec::new(), Vec::new()),
        }
    }

    /// Planes of the convex hull of the current vertices, outward from `p`.
    fn hull_planes(&mut self, p: &Vector3<f64>) -> bool {
        self.planes.clear();
        let pts: Vec<PVec> = (0..self.radius.len())
            .map(|i| {
                let v = self.vertex(i as u32, p);
                PVec::new(v.x, v.y, v.z)
            })
            .collect();
        let Ok((hv, ht)) = parry3d_f64::transformation::try_convex_hull(&pts) else {
            return false;
        };
        let at = |i: u32| {
            let v = hv[i as usize];
            Vector3::new(v.x, v.y, v.z)
        };
        self.planes.extend(
            ht.iter()
                .filter_map(|t| face_plane(&at(t[0]), &at(t[1]), &at(t[2]), p)),
        );
        true
    }

    /// Makes the true hull of the vertices hold no (inflated) return: while some return lies
    /// within δ of the hull, pull in by d_step the vertices nearest to the ray from p through
    /// it (the printed method's "remove the last expansion"), recompute the hull and check again.
    /// Ends, at worst, with every vertex back at the start radius, where no return can be.
    fn repair(&mut self, p: &Vector3<f64>, d_step: f64, r0: f64) -> usize {
        for round in 0..REPAIR_ROUNDS {
            if !self.hull_planes(p) {
                return round;
            }
            // The hull only shrinks here, so a return found outside stays outside: keep checking
            // only the ones found inside.
            let planes = &self.planes;
            self.returns
                .retain(|(r, dl)| planes.iter().all(|(n, b)| n.dot(r) - b <= *dl));
            let bad = self.returns.clone();
            if bad.is_empty() {
                return round;
            }
            let mut moved = false;
            for (r, dl) in bad {
                // The face the return is nearest to leaving through (best first, among the few
                // nearest): scale its movable vertices about p so that its plane passes δ below
                // the return (scaling a face's vertices scales its plane's offset alike).
                let mut order: Vec<(f64, usize)> = self
                    .planes
                    .iter()
                    .enumerate()
                    .map(|(f, (n, b))| (n.dot(&r) - b, f))
                    .collect();
                let top = order.len().min(8);
                if order.len() > top {
                    order.select_nth_unstable_by(top - 1, |x, y| y.0.total_cmp(&x.0));
                }
                order[..top].sort_by(|x, y| y.0.total_cmp(&x.0));
                for &(_, f) in order[..top].iter() {
                    let (n, b) = self.planes[f];
                    let h = b - n.dot(p);
                    if h <= 0.0 {
                        continue;
                    }
                    // 10 % beyond what this face needs: the neighbouring faces usually need it too,
                    // and it cuts the rounds (129 → 6 on the bench scene) at no loss of volume.
                    let scale = (((n.dot(&(r - p)) - dl) / h) * 0.9).clamp(0.0, 0.9);
                    let mut any = false;
                    for i in 0..self.radius.len() {
                        let v = self.vertex(i as u32, p);
                        if (n.dot(&v) - b).abs() < 1e-9 * (1.0 + b.abs()) && self.radius[i] > r0 {
                            self.radius[i] = (self.radius[i] * scale).max(r0);
                            self.blocked[i] = true;
                            any = true;
                        }
                    }
                    if any {
                        moved = true;
                        break;
                    }
                }
            }
            if !moved {
                // Pull every vertex in: the hull shrinks towards the start sphere.
                for r in &mut self.radius {
                    *r = (*r - d_step).max(r0);
                }
            }
        }
        // Safety net: if returns are still inside after the rounds, fall back to the start
        // sphere, which holds none by construction.
        if self.hull_planes(p) {
            let planes = &self.planes;
            if self
                .returns
                .iter()
                .any(|(r, dl)| planes.iter().all(|(n, b)| n.dot(r) - b <= *dl))
            {
                self.radius.iter_mut().for_each(|r| *r = r0);
            }
        }
        REPAIR_ROUNDS
    }

    fn vertex(&self, i: u32, p: &Vector3<f64>) -> Vector3<f64> {
        p + self.mesh.directions[i as usize] * self.radius[i as usize]
    }

    fn star_holds_return(&self, i: usize, p: &Vector3<f64>) -> bool {
        self.mesh.vertex_triangles[i].iter().any(|&t| {
            let tri = self.mesh.triangles[t as usize];
            let (a, b, c) = (
                self.vertex(tri[0], p),
                self.vertex(tri[1], p),
                self.vertex(tri[2], p),
            );
            let n = (b - a).cross(&(c - a)).normalize();
            self.buckets[t as usize]
                .iter()
                .any(|(r, dl)| n.dot(&(r - a)) <= *dl)
        })
    }

    /// H-form of the grown surface stacked with the faces of W that can cut it, and the vertices
    /// of the intersection (through the dual hull).
    fn assemble(&mut self, p: &Vector3<f64>, ws: &Workspace, d_min: f64) -> Polytope {
        self.hull_planes(p);
        let mut normals = Vec::with_capacity(self.mesh.triangles.len() + 32);
        let mut offsets = Vec::with_capacity(self.mesh.triangles.len() + 32);
        let mut reach = 0.0f64;
        for i in 0..self.radius.len() {
            reach = reach.max(self.radius[i]);
        }
        for (n, b) in &self.planes {
            normals.push(*n);
            offsets.push(*b);
        }
        let own = normals.len();
        let mut cut = false;
        for (n, &b) in ws.normals.iter().zip(&ws.offsets) {
            let n = Vector3::from(*n);
            let slack = b - n.dot(p);
            // The face cuts the polytope only if some vertex lies beyond it.
            let beyond = (0..self.radius.len()).any(|i| n.dot(&self.vertex(i as u32, p)) > b);
            if slack < reach && beyond {
                cut = true;
                // This face can cut the grown surface; keep p inside (1 mm) when W misses it.
                normals.push(n);
                offsets.push(if slack < 1e-3 { n.dot(p) + 1e-3 } else { b });
            }
        }
        let _ = own;
        let (vertices, triangles) = if cut {
            vertices_of(&normals, &offsets, p)
        } else {
            // W does not cut it: the vertices are the hull's own.
            self.hull_mesh(p)
        };
        Polytope {
            normals,
            offsets,
            vertices,
            triangles,
            center: *p,
            d_min,
        }
    }
}

/// Vertex enumeration of {x : n_i·x ≤ b_i} around an interior point `c` by the dual hull: the
/// faces of conv{n_i / (b_i − n_i·c)} are the vertices of the polytope.
pub fn vertices_of(
    normals: &[Vector3<f64>],
    offsets: &[f64],
    c: &Vector3<f64>,
) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
    let dual: Vec<PVec> = normals
        .iter()
        .zip(offsets)
        .map(|(n, b)| {
            let s = (b - n.dot(c)).max(1e-12);
            PVec::new(n.x / s, n.y / s, n.z / s)
        })
        .collect();
    let Ok((dv, dt)) = parry3d_f64::transformation::try_convex_hull(&dual) else {
        return (Vec::new(), Vec::new());
    };
    let mut verts: Vec<Vector3<f64>> = Vec::with_capacity(dt.len());
    for f in &dt {
        let m = Matrix3::from_rows(&[
            Vector3::new(
                dv[f[0] as usize].x,
                dv[f[0] as usize].y,
                dv[f[0] as usize].z,
            )
            .transpose(),
            Vector3::new(
                dv[f[1] as usize].x,
                dv[f[1] as usize].y,
                dv[f[1] as usize].z,
            )
            .transpose(),
            Vector3::new(
                dv[f[2] as usize].x,
                dv[f[2] as usize].y,
                dv[f[2] as usize].z,
            )
            .transpose(),
        ]);
        // Dual face plane: m (x − c) = 1 for its three dual points.
        if let Some(inv) = m.try_inverse() {
            let x = c + inv * Vector3::repeat(1.0);
            if x.iter().all(|v| v.is_finite())
                && !verts.iter().any(|v| (v - x).norm_squared() < 1e-18)
            {
                verts.push(x);
            }
        }
    }
    let pts: Vec<PVec> = verts.iter().map(|v| PVec::new(v.x, v.y, v.z)).collect();
    match parry3d_f64::transformation::try_convex_hull(&pts) {
        Ok((hv, ht)) => (hv.iter().map(|v| Vector3::new(v.x, v.y, v.z)).collect(), ht),
        Err(_) => (verts, Vec::new()),
    }
}
