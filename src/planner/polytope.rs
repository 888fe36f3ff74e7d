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
//! them; the test is monotone in the push (up to round-off), so each vertex's farthest d_step
//! increment is found by bisection, in rounds (neighbours that moved can free a vertex again),
//! and no vertex may spike past 1.1 times its farthest neighbour per round. The local test does
//! not see everything the true hull covers, so a repair follows: the convex hull of the vertices is computed, every
//! return is checked against it, and for each return inside (or within its inflation δ), the
//! movable vertices of the hull face nearest to it are scaled about p_EE until the face passes δ
//! below it; repeat until none is inside (a safety net falls back to the start sphere). The result
//! is the true hull, so the polytope holds no return exactly as the printed method requires.
//!
//! What a build costs, and what keeps it down without changing its result (the same polytopes,
//! bit for bit, as the plain loops: docs/experiments.md): in the growth, a cone without returns
//! is not tested (the bisection stays: the star test is not exactly monotone, and a galloping
//! search changed `cluttered` seed 21); the repair
//! keeps, per hull face, the vertices on it and how many of them can still move this round, so
//! a return inside finds its face in one pass over the planes instead of a selection of the
//! nearest eight and a scan of every vertex for each; and the drawing mesh (vertex enumeration,
//! two more hulls when W cuts) is made only when something draws it.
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

use std::sync::OnceLock;

use nalgebra::{Matrix3, Vector3};
use parry3d_f64::math::Vector as PVec;

use super::sphere::DirectionMesh;
use crate::perception::Scan;
use crate::robot::Workspace;

/// A convex polytope {x : n_i·x ≤ b_i}, with its vertices and a triangle mesh for drawing made
/// when first asked for: the planner and the controller use the half-spaces only, and the
/// vertex enumeration (two convex hulls when W cuts the grown surface) was a third of a build.
#[derive(Clone, Debug, Default)]
pub struct Polytope {
    /// Outward unit normals. (The mesh is made from the half-spaces, or from the grown
    /// vertices when W does not cut them, on first use: change no field of a built polytope.)
    pub normals: Vec<Vector3<f64>>,
    /// Plane offsets b_i, one per normal: n_i·x ≤ b_i inside [m].
    pub offsets: Vec<f64>,
    /// The point it was grown around (p_EE).
    pub center: Vector3<f64>,
    /// Closest reading distance the growth started from [m].
    pub d_min: f64,
    /// Where the mesh comes from: the hull of these points, or (empty) the half-spaces.
    hull_of: Vec<Vector3<f64>>,
    /// The vertices (after the intersection with W) and triangles over them, once made.
    mesh: OnceLock<Mesh>,
}

/// Vertices and the triangles over them.
type Mesh = (Vec<Vector3<f64>>, Vec<[u32; 3]>);

impl PartialEq for Polytope {
    /// The same half-spaces, centre, d_min and mesh (made if not yet).
    fn eq(&self, other: &Polytope) -> bool {
        self.normals == other.normals
            && self.offsets == other.offsets
            && self.center == other.center
            && self.d_min == other.d_min
            && self.vertices() == other.vertices()
            && self.triangles() == other.triangles()
    }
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
    /// The polytope {x : n_i·x ≤ b_i} around the interior point `center`; its mesh is made by
    /// vertex enumeration when first asked for.
    pub fn from_planes(
        normals: Vec<Vector3<f64>>,
        offsets: Vec<f64>,
        center: Vector3<f64>,
        d_min: f64,
    ) -> Polytope {
        Polytope {
            normals,
            offsets,
            center,
            d_min,
            ..Polytope::default()
        }
    }

    /// A polytope with its mesh given (a drawing, or a method that has its vertices already).
    pub fn with_mesh(
        normals: Vec<Vector3<f64>>,
        offsets: Vec<f64>,
        center: Vector3<f64>,
        d_min: f64,
        vertices: Vec<Vector3<f64>>,
        triangles: Vec<[u32; 3]>,
    ) -> Polytope {
        let p = Polytope::from_planes(normals, offsets, center, d_min);
        let _ = p.mesh.set((vertices, triangles));
        p
    }

    /// The vertices (after the intersection with W).
    pub fn vertices(&self) -> &[Vector3<f64>] {
        &self.mesh().0
    }

    /// Triangles over [`Polytope::vertices`] for drawing.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.mesh().1
    }

    fn mesh(&self) -> &Mesh {
        self.mesh.get_or_init(|| {
            if self.hull_of.is_empty() {
                vertices_of(&self.normals, &self.offsets, &self.center)
            } else {
                convex_hull(&self.hull_of)
            }
        })
    }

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
        let v = self.vertices();
        self.triangles()
            .iter()
            .map(|t| {
                let a = v[t[0] as usize] - self.center;
                let b = v[t[1] as usize] - self.center;
                let c = v[t[2] as usize] - self.center;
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
    /// Per hull plane, the vertices on it when the repair round began (ascending).
    on_plane: Vec<Vec<u32>>,
    /// Vertices the repair round has scaled so far, and a flag per vertex for membership.
    scaled: Vec<u32>,
    scaled_flag: Vec<bool>,
    /// Scratch: (signed distance of a return to a plane, plane) for the repair's face order on
    /// an exact tie.
    order: Vec<(f64, usize)>,
    /// The vertices where the repair round began.
    pts: Vec<Vector3<f64>>,
    /// Per hull plane: how many of its vertices are above r0 and not scaled this round.
    movable: Vec<usize>,
    /// Per hull plane: h = b − n·p.
    face_h: Vec<f64>,
    /// Per vertex, the hull planes it was on when the round began.
    vertex_planes: Vec<Vec<u32>>,
}

/// Most growth rounds (each vertex pushed as far as its neighbours allow).
const GROWTH_ROUNDS: usize = 60;
/// A vertex grows to at most this multiple of its farthest neighbour's radius per round.
const SPIKE: f64 = 1.1;

/// Faces the repair tries for a return inside, nearest first.
const NEAREST_FACES: usize = 8;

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
            on_plane: Vec::new(),
            scaled: Vec::new(),
            scaled_flag: vec![false; n],
            order: Vec::new(),
            pts: Vec::with_capacity(n),
            movable: Vec::new(),
            face_h: Vec::new(),
            vertex_planes: vec![Vec::new(); n],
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
        // range. The test is monotone in the push (up to round-off), so the farthest increment
        // is found by bisection. Rounds repeat until no vertex moves (neighbours that moved can free it).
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

    /// The current vertices.
    fn points(&self, p: &Vector3<f64>) -> Vec<Vector3<f64>> {
        (0..self.radius.len())
            .map(|i| self.vertex(i as u32, p))
            .collect()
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
    /// within δ of the hull, scale in the vertices of the hull face it is nearest to leaving
    /// through (or, where none can move, pull every vertex in by d_step: the printed method's
    /// "remove the last expansion"), recompute the hull and check again.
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
            let bad = std::mem::take(&mut self.returns);
            if bad.is_empty() {
                self.returns = bad;
                return round;
            }
            self.vertices_on_planes(p, r0);
            let mut moved = false;
            for &(r, dl) in &bad {
                // Of the NEAREST_FACES faces the return is nearest to leaving through, the
                // nearest that can move (p inside it, a vertex on it above r0 and not scaled
                // this round; any other face would move nothing): scale its movable vertices
                // about p so that its plane passes δ below the return (scaling a face's vertices
                // scales its plane's offset alike). One pass: the nearest face that can move is
                // among those NEAREST_FACES if fewer are nearer. An exact tie with it (where the
                // order among equals would be the selection's) takes the full selection.
                let mut best: Option<(f64, usize)> = None;
                for (f, (n, b)) in self.planes.iter().enumerate() {
                    if self.movable[f] > 0 && self.face_h[f] > 0.0 {
                        let v = n.dot(&r) - b;
                        if best.is_none_or(|(bv, _)| v.total_cmp(&bv).is_gt()) {
                            best = Some((v, f));
                        }
                    }
                }
                let Some((bv, bf)) = best else {
                    continue;
                };
                let mut nearer = 0;
                let mut tie = false;
                for (f, (n, b)) in self.planes.iter().enumerate() {
                    let v = n.dot(&r) - b;
                    nearer += usize::from(v.total_cmp(&bv).is_gt());
                    tie |= f != bf && v == bv;
                }
                if tie {
                    moved |= self.nearest_faces_by_selection(&r, dl, p, r0);
                } else if nearer < NEAREST_FACES {
                    let ok = self.try_face(bf, &r, dl, p, r0);
                    debug_assert!(ok, "a face that can move moves");
                    moved |= ok;
                }
            }
            self.returns = bad;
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

    /// The repair's step for one return `r` as first written: the NEAREST_FACES faces by a
    /// full selection, tried nearest first; returns whether one moved.
    fn nearest_faces_by_selection(
        &mut self,
        r: &Vector3<f64>,
        dl: f64,
        p: &Vector3<f64>,
        r0: f64,
    ) -> bool {
        self.order.clear();
        self.order.extend(
            self.planes
                .iter()
                .enumerate()
                .map(|(f, (n, b))| (n.dot(r) - b, f)),
        );
        let order = &mut self.order;
        let k = order.len().min(NEAREST_FACES);
        if order.len() > k {
            order.select_nth_unstable_by(k - 1, |x, y| y.0.total_cmp(&x.0));
        }
        order[..k].sort_by(|x, y| y.0.total_cmp(&x.0));
        for j in 0..k {
            let f = self.order[j].1;
            if self.try_face(f, r, dl, p, r0) {
                return true;
            }
        }
        false
    }

    /// Scales the movable vertices of hull face `f` about p so that its plane passes δ = `dl`
    /// below the return `r`; returns whether any moved (none does on a face p is not inside).
    fn try_face(&mut self, f: usize, r: &Vector3<f64>, dl: f64, p: &Vector3<f64>, r0: f64) -> bool {
        let (n, b) = self.planes[f];
        let h = b - n.dot(p);
        if h <= 0.0 {
            return false;
        }
        // 10 % beyond what this face needs: the neighbouring faces usually need it too, and it
        // cuts the rounds (129 → 6 on the bench scene) at no loss of volume.
        let scale = (((n.dot(&(r - p)) - dl) / h) * 0.9).clamp(0.0, 0.9);
        self.scale_face(f, scale, r0)
    }

    /// Fills `on_plane` with the vertices on each hull plane, and starts a round of scaling.
    fn vertices_on_planes(&mut self, p: &Vector3<f64>, r0: f64) {
        for &i in &self.scaled {
            self.scaled_flag[i as usize] = false;
        }
        self.scaled.clear();
        self.pts.clear();
        for i in 0..self.radius.len() as u32 {
            let v = self.vertex(i, p);
            self.pts.push(v);
        }
        let nf = self.planes.len();
        if self.on_plane.len() < nf {
            self.on_plane.resize_with(nf, Vec::new);
        }
        self.movable.clear();
        self.movable.resize(nf, 0);
        self.face_h.clear();
        self.face_h.resize(nf, 0.0);
        self.vertex_planes.resize_with(self.radius.len(), Vec::new);
        self.vertex_planes.iter_mut().for_each(Vec::clear);
        for f in 0..nf {
            let (n, b) = self.planes[f];
            let mut list = std::mem::take(&mut self.on_plane[f]);
            list.clear();
            let mut movable = 0;
            for (i, v) in self.pts.iter().enumerate() {
                if on_plane(&n, b, v) {
                    list.push(i as u32);
                    self.vertex_planes[i].push(f as u32);
                    movable += usize::from(self.radius[i] > r0);
                }
            }
            self.on_plane[f] = list;
            self.movable[f] = movable;
            self.face_h[f] = b - n.dot(p);
        }
    }

    /// Scales about p, by `scale` (not below `r0`), every vertex above the start radius that
    /// lies on hull plane `f` (h = b − n·p > 0) now; returns whether any did.
    ///
    /// Only the vertices on it at the round's start and not scaled since can be: every vertex
    /// lies on or inside every plane of the round's hull (n·v ≤ b up to round-off: the premise,
    /// which a sliver face, whose normal is off by more, would break), so one scaled by s ≤ 0.9
    /// lies (1 − s)·h ≥ 0.1·h inside every plane that p is h inside
    /// (n·v′ − b = s(n·v − b) − (1 − s)h), far beyond the on-plane tolerance, and one clamped to
    /// r0 is not above it.
    fn scale_face(&mut self, f: usize, scale: f64, r0: f64) -> bool {
        let (n, b) = self.planes[f];
        let mut any = false;
        for k in 0..self.on_plane[f].len() {
            let i = self.on_plane[f][k];
            let iu = i as usize;
            if self.scaled_flag[iu] {
                continue;
            }
            // Not scaled this round: where it was when the round began.
            if self.radius[iu] > r0 && on_plane(&n, b, &self.pts[iu]) {
                self.radius[iu] = (self.radius[iu] * scale).max(r0);
                self.blocked[iu] = true;
                self.scaled_flag[iu] = true;
                self.scaled.push(i);
                for &g in &self.vertex_planes[iu] {
                    self.movable[g as usize] -= 1;
                }
                any = true;
            }
        }
        any
    }

    fn vertex(&self, i: u32, p: &Vector3<f64>) -> Vector3<f64> {
        p + self.mesh.directions[i as usize] * self.radius[i as usize]
    }

    fn star_holds_return(&self, i: usize, p: &Vector3<f64>) -> bool {
        self.mesh.vertex_triangles[i].iter().any(|&t| {
            let bucket = &self.buckets[t as usize];
            if bucket.is_empty() {
                // A cone without returns holds none, whatever its face (most cones of a scan).
                return false;
            }
            let tri = self.mesh.triangles[t as usize];
            let (a, b, c) = (
                self.vertex(tri[0], p),
                self.vertex(tri[1], p),
                self.vertex(tri[2], p),
            );
            let n = (b - a).cross(&(c - a)).normalize();
            bucket.iter().any(|(r, dl)| n.dot(&(r - a)) <= *dl)
        })
    }

    /// H-form of the grown surface stacked with the faces of W that can cut it; the vertices of
    /// the intersection are enumerated (through the dual hull) when first asked for.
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
        let mut cut = false;
        let pts = self.points(p);
        let (mut lo, mut hi) = (*p, *p);
        for v in &pts {
            lo = lo.inf(v);
            hi = hi.sup(v);
        }
        for (n, &b) in ws.normals.iter().zip(&ws.offsets) {
            let n = Vector3::from(*n);
            let slack = b - n.dot(p);
            // The face cuts the polytope only if some vertex lies beyond it: none can where
            // the vertices' bounding box lies below it (with a margin for round-off), nor where
            // the face is farther than the farthest vertex.
            let support: f64 = (0..3).map(|k| (n[k] * lo[k]).max(n[k] * hi[k])).sum();
            let beyond = || support > b - 1e-9 && pts.iter().any(|v| n.dot(v) > b);
            if slack < reach && beyond() {
                cut = true;
                // This face can cut the grown surface; keep p inside (1 mm) when W misses it.
                normals.push(n);
                offsets.push(if slack < 1e-3 { n.dot(p) + 1e-3 } else { b });
            }
        }
        let mut poly = Polytope::from_planes(normals, offsets, *p, d_min);
        if !cut {
            // W does not cut it: the vertices are the hull's own.
            poly.hull_of = pts;
        }
        poly
    }
}

/// Vertices and triangles of the convex hull of `points` (empty if degenerate).
fn convex_hull(points: &[Vector3<f64>]) -> Mesh {
    let pts: Vec<PVec> = points.iter().map(|v| PVec::new(v.x, v.y, v.z)).collect();
    match parry3d_f64::transformation::try_convex_hull(&pts) {
        Ok((hv, ht)) => (hv.iter().map(|v| Vector3::new(v.x, v.y, v.z)).collect(), ht),
        Err(_) => (Vec::new(), Vec::new()),
    }
}

/// Whether `v` lies on the plane n·x = b (within round-off).
#[inline]
fn on_plane(n: &Vector3<f64>, b: f64, v: &Vector3<f64>) -> bool {
    (n.dot(v) - b).abs() < 1e-9 * (1.0 + b.abs())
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
