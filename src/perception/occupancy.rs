//! The world model: a three-state occupancy map (unknown, observed free, occupied) over the
//! arm's reach, built from every ray of every scan. Unknown is not free: the controller keeps the
//! bodies from the occupied cells *and* from the boundary of unknown space ([`OccupancyMap::barrier`]).
//!
//! **The grid.** A dense voxel grid (1.5 cm by default) over the workspace's bounding box grown by
//! the bodies' reach; points outside it are unknown. Per cell: a log-odds occupancy (OctoMap's
//! update, Hornung et al. 2013: a return adds `hit`, a ray passing through subtracts `miss`,
//! clamped to [`clamp_min`, `clamp_max`], so that a cell can change state again after a few
//! contradicting scans), a state byte, the time it was last observed, and for occupied cells the
//! last return that landed in it (the point the dampers act on). Written by hand: the octree crates
//! for Rust hold occupancy without the three states and the per-scan update order below, and at
//! 64–120 k cells a flat array (a few hundred kB, in L2) is both simpler and faster than a tree:
//! one scan updates up to 2232 × 34 cells by 3-D DDA (Amanatides & Woo, 1987).
//!
//! **One scan's update** ([`OccupancyMap::integrate`]). First every return marks its cell
//! occupied; then every valid ray carves the cells it crosses up to `d − d_res − noise_margin`
//! (the true surface lies up to d_res before the quantised reading; `noise_margin` covers the range
//! noise), counting only cells the ray *leaves* before that point, so the carve never claims the
//! cell where the surface may be. A cell is updated at most once per scan and a return wins over a
//! pass in the same scan (OctoMap's rule). Rays without a return carve to the full range. Returns on
//! the arm itself (flagged by the self-filter) carve up to the arm and mark nothing.
//!
//! **What does not move is kept**: an occupied cell is cleared only by rays that pass through it,
//! `clamp_max / miss` scans of them (9 with OctoMap's numbers) after a return saturated it, so a
//! grazing ray does not erase a surface. **Where things move** (once perception has seen a return
//! move into space seen free, [`OccupancyMap::note_motion`]), a free observation is trusted for
//! `free_trust` seconds only: an obstacle at the assumed top speed v covers the security distance
//! d_s in d_s / v (0.04 m / 0.1 m/s = 0.4 s), so space not seen for longer is unknown again.
//! What a moving obstacle occupied stays occupied until rays show it free, and the moved-in
//! returns reach the MPC as points that may approach at v.
//!
//! **The prior** ([`OccupancyMap::mark_prior`]): before the first scan the only space known free
//! is the one the arm fills at q_init, grown by the margin the scenario guarantees.

use nalgebra::Vector3;

use super::Scan;
use crate::params::MapParams;
use crate::robot::Workspace;

/// A cell never observed (or, where things move, not observed for `free_trust`).
pub const UNKNOWN: u8 = 0;
/// A cell rays have passed through more than returned from.
pub const FREE: u8 = 1;
/// A cell returns have landed in more than rays passed through.
pub const OCCUPIED: u8 = 2;

/// How far the sensor must have moved since a ray was carved for it to be carved again, in
/// cells: half a cell (7.5 mm). Rays from within it cross nearly the same cells. Traversing
/// them is the map's cost (6–7 ns a cell crossed, most of them already free at the floor):
/// at a quarter cell, `twin bench`'s `map update mean` read 0.253 / 0.260 ms against 0.162 /
/// 0.165 ms, and the held-out list with the map gave 958 of 1001 against 957 (docs/experiments.md).
const RECARVE_AFTER: f64 = 0.5;

/// What one sensor's rays last carved: a ray is carved again only when the sensor has moved by
/// [`RECARVE_AFTER`] cells since, when its reading changed, or (where things move) when its free
/// space is half as old as `free_trust`. Carving the same segment again from about the same
/// place adds no information (scans 10 ms apart from one pose are one observation, not many)
/// and is most of the update's cost.
#[derive(Clone, Debug, Default)]
pub struct RayCache {
    origin: Option<Vector3<f64>>,
    time: f64,
    distances: Vec<f64>,
    hits: Vec<bool>,
}

/// The three-state voxel map of the arm's surroundings (module doc).
#[derive(Clone, Debug)]
pub struct OccupancyMap {
    params: MapParams,
    /// Lower corner of cell (0, 0, 0) [m].
    lo: Vector3<f64>,
    h: f64,
    inv_h: f64,
    n: [usize; 3],
    log_odds: Vec<f32>,
    state: Vec<u8>,
    /// Time each cell was last observed [s] (−∞ when never).
    seen: Vec<f32>,
    /// Scan counter of each cell's last update (one update per cell per scan).
    stamp: Vec<u32>,
    /// The last return that landed in each cell.
    point: Vec<[f32; 3]>,
    scan_id: u32,
    /// Cells near where a return was seen moving in: there, free observations expire.
    dynamic: Vec<bool>,
    /// Whether any cell is `dynamic`.
    moving: bool,
    /// Cell updates of the last [`OccupancyMap::integrate`].
    pub last_updates: usize,
}

/// Index steps of the six face neighbours are computed from the dimensions.
#[inline]
fn neighbours(n: [usize; 3]) -> [isize; 6] {
    let (sx, sy) = (1isize, n[0] as isize);
    let sz = (n[0] * n[1]) as isize;
    [-sx, sx, -sy, sy, -sz, sz]
}

impl OccupancyMap {
    /// A map of cells of side `params.voxel` over the box `lo`..`hi` (all unknown).
    pub fn new(params: MapParams, lo: Vector3<f64>, hi: Vector3<f64>) -> OccupancyMap {
        let h = params.voxel;
        let n = [0, 1, 2].map(|i| (((hi[i] - lo[i]) / h).ceil() as usize).max(1));
        let len = n[0] * n[1] * n[2];
        OccupancyMap {
            params,
            lo,
            h,
            inv_h: 1.0 / h,
            n,
            log_odds: vec![0.0; len],
            state: vec![UNKNOWN; len],
            seen: vec![f32::NEG_INFINITY; len],
            stamp: vec![0; len],
            point: vec![[0.0; 3]; len],
            scan_id: 0,
            dynamic: vec![false; len],
            moving: false,
            last_updates: 0,
        }
    }

    /// A map over the arm's reach: the bounding box of the workspace W (end-effector positions)
    /// grown by `params.reach_margin` for the bodies around them.
    pub fn for_workspace(params: MapParams, ws: &Workspace) -> OccupancyMap {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for v in &ws.vertices {
            for i in 0..3 {
                lo[i] = lo[i].min(v[i]);
                hi[i] = hi[i].max(v[i]);
            }
        }
        let m = Vector3::repeat(params.reach_margin);
        OccupancyMap::new(params, lo - m, hi + m)
    }

    /// The settings the map was built with.
    pub fn params(&self) -> &MapParams {
        &self.params
    }

    /// Cell side [m].
    pub fn voxel(&self) -> f64 {
        self.h
    }

    /// Cells along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.n
    }

    /// The cells of the box `lo`..`hi`, clipped to the grid: index ranges along x, y, z (empty
    /// where the box misses the grid).
    fn cell_range(&self, lo: &Vector3<f64>, hi: &Vector3<f64>) -> [std::ops::Range<usize>; 3] {
        let a = self.coords(lo);
        let b = self.coords(hi);
        [0, 1, 2].map(|i| {
            let n = self.n[i] as i64;
            (a[i].clamp(0, n) as usize)..((b[i] + 1).clamp(0, n) as usize)
        })
    }

    /// Integer cell coordinates of `p` (may lie outside the grid).
    #[inline]
    fn coords(&self, p: &Vector3<f64>) -> [i64; 3] {
        [0, 1, 2].map(|i| ((p[i] - self.lo[i]) * self.inv_h).floor() as i64)
    }

    #[inline]
    fn index_of(&self, c: [i64; 3]) -> Option<usize> {
        if (0..3).all(|i| c[i] >= 0 && (c[i] as usize) < self.n[i]) {
            Some((c[2] as usize * self.n[1] + c[1] as usize) * self.n[0] + c[0] as usize)
        } else {
            None
        }
    }

    /// Index of the cell holding `p`, `None` outside the grid.
    pub fn index(&self, p: &Vector3<f64>) -> Option<usize> {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return None;
        }
        self.index_of(self.coords(p))
    }

    /// Centre of cell `c` [m].
    pub fn center(&self, c: usize) -> Vector3<f64> {
        let (nx, ny) = (self.n[0], self.n[1]);
        let (x, y, z) = (c % nx, (c / nx) % ny, c / (nx * ny));
        self.lo + Vector3::new(x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5) * self.h
    }

    /// Whether motion has been seen somewhere (some free observations expire).
    pub fn moving(&self) -> bool {
        self.moving
    }

    /// Perception saw returns at `points` move into space seen free: from now on, within
    /// `map.motion_radius` of them, free observations are trusted for `free_trust` only (module
    /// doc).
    pub fn note_motion(&mut self, points: &[Vector3<f64>]) {
        let r = self.params.motion_radius;
        let k = (r * self.inv_h).ceil() as i64;
        for p in points {
            let c0 = self.coords(p);
            for dz in -k..=k {
                for dy in -k..=k {
                    for dx in -k..=k {
                        let c = [c0[0] + dx, c0[1] + dy, c0[2] + dz];
                        if let Some(i) = self.index_of(c) {
                            if (self.center(i) - p).norm() <= r {
                                self.dynamic[i] = true;
                                self.moving = true;
                            }
                        }
                    }
                }
            }
        }
    }

    /// Marks free, observed at `t`, every cell whose centre `inside` says the arm's bodies fill
    /// now, within the bounding box `lo`..`hi` of the bodies: no obstacle can be where the arm
    /// is (the arm's own volume; with the prior the only free space not seen by a ray).
    pub fn mark_arm(
        &mut self,
        t: f64,
        lo: &Vector3<f64>,
        hi: &Vector3<f64>,
        inside: impl Fn(&Vector3<f64>) -> bool,
    ) {
        let [xs, ys, zs] = self.cell_range(lo, hi);
        for z in zs {
            for y in ys.clone() {
                for x in xs.clone() {
                    let c = (z * self.n[1] + y) * self.n[0] + x;
                    let settled = self.log_odds[c] <= self.params.clamp_min && !self.dynamic[c];
                    if !settled && self.state[c] != OCCUPIED && inside(&self.center(c)) {
                        self.state[c] = FREE;
                        self.log_odds[c] = self.log_odds[c].min(0.0);
                        self.seen[c] = t as f32;
                    }
                }
            }
        }
    }

    /// The state of cell `c` at time `t`: a free cell where things move, not observed for
    /// `free_trust`, counts as unknown.
    #[inline]
    pub fn cell_state(&self, c: usize, t: f64) -> u8 {
        let s = self.state[c];
        if s == FREE && self.dynamic[c] && (t - self.seen[c] as f64) > self.params.free_trust {
            UNKNOWN
        } else {
            s
        }
    }

    /// The state of the space at `p` at time `t` (unknown outside the grid).
    pub fn state_at(&self, p: &Vector3<f64>, t: f64) -> u8 {
        self.index(p).map_or(UNKNOWN, |c| self.cell_state(c, t))
    }

    /// Number of cells in each state at time `t`: (unknown, free, occupied).
    pub fn counts(&self, t: f64) -> (usize, usize, usize) {
        let mut k = [0usize; 3];
        for c in 0..self.state.len() {
            k[self.cell_state(c, t) as usize] += 1;
        }
        (k[0], k[1], k[2])
    }

    /// The prior: every cell whose centre lies within `margin` of the arm at q_init is free
    /// (observed at `t`). `inside(p, margin)` says whether `p` is that close to the arm.
    pub fn mark_prior(&mut self, t: f64, margin: f64, inside: impl Fn(&Vector3<f64>, f64) -> bool) {
        for c in 0..self.state.len() {
            if self.state[c] == UNKNOWN && inside(&self.center(c), margin) {
                self.state[c] = FREE;
                self.log_odds[c] = self.params.clamp_min;
                self.seen[c] = t as f32;
            }
        }
    }

    fn update(&mut self, c: usize, delta: f32, t: f32) {
        let p = &self.params;
        let l = (self.log_odds[c] + delta).clamp(p.clamp_min, p.clamp_max);
        self.log_odds[c] = l;
        self.state[c] = if l > 0.0 { OCCUPIED } else { FREE };
        self.seen[c] = t;
        self.stamp[c] = self.scan_id;
        self.last_updates += 1;
    }

    /// One scan's update (module doc). `on_arm[k]` flags the returns the self-filter found on
    /// the arm (empty: none); `d_res` is the reading quantum and `noise_margin` how far a reading
    /// may lie beyond the surface through range noise [m]; `cache` is the sensor's
    /// [`RayCache`].
    pub fn integrate(
        &mut self,
        scan: &Scan,
        on_arm: &[bool],
        d_res: f64,
        noise_margin: f64,
        cache: &mut RayCache,
    ) {
        self.scan_id = self.scan_id.wrapping_add(1).max(1);
        self.last_updates = 0;
        let t = scan.time as f32;
        let (hit, miss) = (self.params.hit, -self.params.miss);
        let self_hit = |k: usize| on_arm.get(k).copied().unwrap_or(false);
        for k in 0..scan.len() {
            if !scan.is_return(k) || self_hit(k) {
                continue;
            }
            let p = scan.points[k];
            if let Some(c) = self.index(&p) {
                if self.stamp[c] == self.scan_id {
                    continue;
                }
                self.update(c, hit, t);
                self.point[c] = [p.x as f32, p.y as f32, p.z as f32];
            }
        }
        let n = scan.len();
        let all = cache
            .origin
            .is_none_or(|o| (o - scan.origin).norm() > RECARVE_AFTER * self.h)
            || cache.distances.len() != n
            || (self.moving && scan.time - cache.time > 0.5 * self.params.free_trust);
        if all {
            cache.origin = Some(scan.origin);
            cache.time = scan.time;
            cache.distances.clear();
            cache.distances.resize(n, f64::NAN);
            cache.hits.clear();
            cache.hits.resize(n, false);
        }
        for k in 0..n {
            if !scan.is_valid(k) {
                continue; // a lost reading says nothing
            }
            if cache.distances[k] == scan.distances[k] && cache.hits[k] == scan.hit[k] {
                continue; // carved from (about) here already
            }
            cache.distances[k] = scan.distances[k];
            cache.hits[k] = scan.hit[k];
            let end = if scan.hit[k] {
                scan.distances[k] - d_res - noise_margin
            } else {
                scan.range
            };
            if end > 0.0 {
                self.carve(&scan.origin, &scan.directions[k], end, miss, t);
            }
        }
    }

    /// Marks free every cell the ray `o + s·d` (|d| = 1) leaves before `s = end` (3-D DDA,
    /// Amanatides & Woo: integer steps, no division in the loop; the linear index moves by a
    /// stride and the grid's edge is a count of steps per axis, so no bounds test either).
    fn carve(&mut self, o: &Vector3<f64>, d: &Vector3<f64>, end: f64, miss: f32, t: f32) {
        let clear2 = (0.25 * self.h) * (0.25 * self.h);
        let c = self.coords(o);
        let Some(mut idx) = self.index_of(c) else {
            return; // a sensor outside the grid sees nothing the arm can reach
        };
        let strides = [1isize, self.n[0] as isize, (self.n[0] * self.n[1]) as isize];
        let mut step = [0isize; 3];
        let mut left = [0i64; 3];
        let mut t_max = [f64::INFINITY; 3];
        let mut t_delta = [f64::INFINITY; 3];
        for i in 0..3 {
            if d[i] > 0.0 {
                step[i] = strides[i];
                left[i] = self.n[i] as i64 - 1 - c[i];
                t_max[i] = (self.lo[i] + (c[i] + 1) as f64 * self.h - o[i]) / d[i];
                t_delta[i] = self.h / d[i];
            } else if d[i] < 0.0 {
                step[i] = -strides[i];
                left[i] = c[i];
                t_max[i] = (self.lo[i] + c[i] as f64 * self.h - o[i]) / d[i];
                t_delta[i] = -self.h / d[i];
            }
        }
        let floor = self.params.clamp_min;
        // Scalars, not arrays indexed by the axis: the loop stays in registers.
        let [mut tx, mut ty, mut tz] = t_max;
        let [dx, dy, dz] = t_delta;
        let [sx, sy, sz] = step;
        let [mut lx, mut ly, mut lz] = left;
        loop {
            // The ray leaves the cell at the smallest of tx, ty, tz.
            let exit = tx.min(ty).min(tz);
            if exit > end {
                return;
            }
            // A cell free at the floor stays so (where nothing moves, its time is not needed);
            // an occupied cell is cleared only by rays that pass through where its return was:
            // a ray grazing the cell beside the surface says nothing about it.
            if (self.log_odds[idx] > floor || self.dynamic[idx])
                && self.stamp[idx] != self.scan_id
                && (self.state[idx] != OCCUPIED || self.passes_point(idx, o, d, clear2))
            {
                self.update(idx, miss, t);
            }
            let (lk, sk) = if exit == tx {
                tx += dx;
                (&mut lx, sx)
            } else if exit == ty {
                ty += dy;
                (&mut ly, sy)
            } else {
                tz += dz;
                (&mut lz, sz)
            };
            if *lk == 0 {
                return; // leaves the grid
            }
            *lk -= 1;
            idx = (idx as isize + sk) as usize;
        }
    }

    /// Whether the ray `o + s·d` passes within √`r2` of the return stored in cell `c`.
    #[inline]
    fn passes_point(&self, c: usize, o: &Vector3<f64>, d: &Vector3<f64>, r2: f64) -> bool {
        let p = self.point[c];
        let v = Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64) - o;
        let s = v.dot(d);
        (v - d * s).norm_squared() <= r2
    }

    /// The barrier in the box `lo`..`hi` at time `t`: the last return of every occupied cell
    /// (appended to `occupied`, except cells the last scan updated when `skip_fresh`) and the
    /// centre of every unknown cell next to a free one, the boundary of unknown space (appended
    /// to `frontier`). The space beyond the grid counts as unknown, so free cells on the grid's
    /// border also put their outer neighbour's centre in.
    pub fn barrier(
        &self,
        lo: &Vector3<f64>,
        hi: &Vector3<f64>,
        t: f64,
        skip_fresh: bool,
        occupied: &mut Vec<Vector3<f64>>,
        frontier: &mut Vec<Vector3<f64>>,
    ) {
        let [xs, ys, zs] = self.cell_range(lo, hi);
        let nb = neighbours(self.n);
        let n = self.n;
        for z in zs {
            for y in ys.clone() {
                let row = (z * n[1] + y) * n[0];
                for x in xs.clone() {
                    let c = row + x;
                    match self.cell_state(c, t) {
                        OCCUPIED => {
                            if !(skip_fresh && self.stamp[c] == self.scan_id) {
                                let p = self.point[c];
                                occupied.push(Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                            }
                        }
                        UNKNOWN => {
                            let border = [
                                x == 0,
                                x + 1 == n[0],
                                y == 0,
                                y + 1 == n[1],
                                z == 0,
                                z + 1 == n[2],
                            ];
                            // A hole of one cell between free ones (all six neighbours free) is
                            // not a boundary: an obstacle of the assumed smallest size (two
                            // cells, 3 cm) cannot hide in it without a ray hitting it.
                            let free = (0..6)
                                .filter(|&j| {
                                    !border[j]
                                        && self.cell_state((c as isize + nb[j]) as usize, t) == FREE
                                })
                                .count();
                            if free > 0 && free < 6 {
                                frontier.push(self.center(c));
                            }
                        }
                        _ => {
                            // A free cell on the grid's border: the outside is unknown.
                            let cc = [x, y, z];
                            for i in 0..3 {
                                for (edge, dir) in [(0usize, -1.0), (n[i] - 1, 1.0)] {
                                    if cc[i] == edge {
                                        let mut p = self.center(c);
                                        p[i] += dir * self.h;
                                        frontier.push(p);
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    /// [`OccupancyMap::barrier`] over the whole grid.
    pub fn barrier_all(
        &self,
        t: f64,
        occupied: &mut Vec<Vector3<f64>>,
        frontier: &mut Vec<Vector3<f64>>,
    ) {
        let hi =
            self.lo + Vector3::new(self.n[0] as f64, self.n[1] as f64, self.n[2] as f64) * self.h;
        self.barrier(&self.lo.clone(), &hi, t, false, occupied, frontier);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> MapParams {
        MapParams {
            enabled: true,
            ..MapParams::default()
        }
    }

    /// A map of 1.5 cm cells over [−0.3, 0.3]³ m.
    fn map() -> OccupancyMap {
        OccupancyMap::new(params(), Vector3::repeat(-0.3), Vector3::repeat(0.3))
    }

    /// A scan from `origin` of rays `dirs`, each with its reading (`None`: no return).
    fn scan(origin: Vector3<f64>, rays: &[(Vector3<f64>, Option<f64>)], time: f64) -> Scan {
        let range = 0.5;
        let mut s = Scan {
            time,
            origin,
            range,
            ..Scan::default()
        };
        for (d, r) in rays {
            let d = d.normalize();
            let dist = r.unwrap_or(range);
            s.directions.push(d);
            s.distances.push(dist);
            s.hit.push(r.is_some());
            s.points.push(origin + d * dist);
        }
        s
    }

    fn integrate(m: &mut OccupancyMap, s: &Scan, cache: &mut RayCache) {
        m.integrate(s, &[], 0.01, 0.0, cache);
    }

    #[test]
    fn a_ray_carves_its_free_segment_marks_its_return_and_leaves_the_rest_unknown() {
        let mut m = map();
        let o = Vector3::new(0.0031, 0.0042, 0.0017);
        let s = scan(o, &[(Vector3::x(), Some(0.2))], 0.0);
        integrate(&mut m, &s, &mut RayCache::default());
        // Free up to the reading less d_res (0.19 m), counting only the cells left before it.
        for k in 0..12 {
            let p = o + Vector3::x() * (0.0075 + k as f64 * 0.015);
            if p.x < 0.19 - 0.015 {
                assert_eq!(m.state_at(&p, 0.0), FREE, "x = {:.4}", p.x);
            }
        }
        assert_eq!(m.state_at(&(o + Vector3::x() * 0.2), 0.0), OCCUPIED);
        assert_eq!(
            m.state_at(&(o + Vector3::x() * 0.25), 0.0),
            UNKNOWN,
            "behind the return"
        );
        assert_eq!(
            m.state_at(&(o + Vector3::y() * 0.05), 0.0),
            UNKNOWN,
            "beside the ray"
        );
        // A ray without a return carves to the range (here: to the grid's edge).
        let s = scan(o, &[(-Vector3::x(), None)], 0.01);
        integrate(&mut m, &s, &mut RayCache::default());
        assert_eq!(m.state_at(&(o - Vector3::x() * 0.28), 0.01), FREE);
        assert_eq!(
            m.state_at(&Vector3::new(0.35, 0.0, 0.0), 0.01),
            UNKNOWN,
            "outside"
        );
    }

    #[test]
    fn a_surface_is_cleared_only_by_rays_through_its_return_not_by_grazing_ones() {
        let mut m = map();
        let o = Vector3::new(0.0031, 0.0042, 0.0017);
        let hit = scan(o, &[(Vector3::x(), Some(0.2))], 0.0);
        for _ in 0..6 {
            integrate(&mut m, &hit, &mut RayCache::default());
        }
        let p = o + Vector3::x() * 0.2;
        let c = m.index(&p).unwrap();
        assert_eq!(m.cell_state(c, 0.0), OCCUPIED);
        // Rays that cross the cell 5 mm beside the return (inside the cell, as a grazing ray
        // on a surface does) do not clear it, however many scans.
        let graze = o + Vector3::new(0.0, 0.005, 0.0);
        for i in 0..30 {
            let s = scan(graze, &[(Vector3::x(), None)], 0.01 * i as f64);
            integrate(&mut m, &s, &mut RayCache::default());
        }
        assert_eq!(
            m.cell_state(c, 0.3),
            OCCUPIED,
            "grazing rays cleared a surface"
        );
        // Rays through the return itself do, after clamp_max / miss scans (≈ 9).
        let mut n = 0;
        while m.cell_state(c, 0.3) == OCCUPIED {
            let s = scan(o, &[(Vector3::x(), None)], 0.3 + 0.01 * n as f64);
            integrate(&mut m, &s, &mut RayCache::default());
            n += 1;
            assert!(n < 20, "never cleared");
        }
        assert!((8..=10).contains(&n), "cleared after {n} scans");
    }

    #[test]
    fn a_scan_repeated_from_the_same_place_is_one_observation() {
        let mut m = map();
        let o = Vector3::new(0.0031, 0.0042, 0.0017);
        let s = scan(o, &[(Vector3::x(), None)], 0.0);
        let mut cache = RayCache::default();
        integrate(&mut m, &s, &mut cache);
        let first = m.last_updates;
        assert!(first > 10);
        integrate(&mut m, &s, &mut cache);
        assert_eq!(
            m.last_updates, 0,
            "the same ray from the same place carved again"
        );
        // A quarter cell away (4 mm), it is the same observation still; half a cell away
        // (8 mm), it is carved again.
        let s = scan(
            o + Vector3::new(0.0, 0.004, 0.0),
            &[(Vector3::x(), None)],
            0.01,
        );
        integrate(&mut m, &s, &mut cache);
        assert_eq!(m.last_updates, 0, "carved again 4 mm away");
        let s = scan(
            o + Vector3::new(0.0, 0.008, 0.0),
            &[(Vector3::x(), None)],
            0.02,
        );
        integrate(&mut m, &s, &mut cache);
        assert!(m.last_updates > 0);
    }

    #[test]
    fn where_things_move_free_space_expires_after_free_trust_and_nowhere_else() {
        let mut m = map();
        let o = Vector3::new(0.0031, 0.0042, 0.0017);
        let s = scan(o, &[(Vector3::x(), None), (-Vector3::x(), None)], 0.0);
        integrate(&mut m, &s, &mut RayCache::default());
        let near = o + Vector3::x() * 0.1;
        let far = o - Vector3::x() * 0.25;
        m.note_motion(&[o + Vector3::x() * 0.12]);
        let trust = m.params().free_trust;
        assert_eq!(m.state_at(&near, trust * 0.9), FREE);
        assert_eq!(
            m.state_at(&near, trust * 1.1),
            UNKNOWN,
            "stale free space near motion"
        );
        assert_eq!(
            m.state_at(&far, 100.0),
            FREE,
            "static space far from motion expired"
        );
        // Seen again, it is free again.
        let s = scan(o, &[(Vector3::x(), None)], 10.0);
        integrate(&mut m, &s, &mut RayCache::default());
        assert_eq!(m.state_at(&near, 10.0 + trust * 0.9), FREE);
    }

    #[test]
    fn the_barrier_is_the_occupied_cells_and_the_boundary_of_unknown_space() {
        let mut m = map();
        let o = Vector3::new(0.0031, 0.0042, 0.0017);
        let s = scan(o, &[(Vector3::x(), Some(0.2))], 0.0);
        integrate(&mut m, &s, &mut RayCache::default());
        let (mut occ, mut front) = (Vec::new(), Vec::new());
        m.barrier_all(0.0, &mut occ, &mut front);
        assert_eq!(occ.len(), 1);
        assert!((occ[0] - (o + Vector3::x() * 0.2)).norm() < 1e-6);
        // A one-cell-wide tube of free cells: every free cell has unknown neighbours around it.
        assert!(front.len() > 4 * 10, "{} boundary cells", front.len());
        for p in &front {
            assert_eq!(m.state_at(p, 0.0), UNKNOWN);
            assert!((p.y - o.y).abs() < 0.03 && (p.z - o.z).abs() < 0.03);
        }
        // A hole of one cell among free cells is not a boundary.
        let mut m = map();
        m.mark_prior(0.0, 0.0, |p, _| (p - o).norm() < 0.05);
        let c = m.index(&o).unwrap();
        m.state[c] = UNKNOWN;
        let (mut occ, mut front) = (Vec::new(), Vec::new());
        m.barrier_all(0.0, &mut occ, &mut front);
        assert!(
            front.iter().all(|p| (p - o).norm() > 0.03),
            "the hole counted"
        );
    }

    #[test]
    fn the_prior_frees_only_the_space_it_is_told_of() {
        let mut m = map();
        m.mark_prior(0.0, 0.02, |p, margin| p.norm() < 0.05 + margin);
        assert_eq!(m.state_at(&Vector3::new(0.06, 0.0, 0.0), 0.0), FREE);
        assert_eq!(m.state_at(&Vector3::new(0.09, 0.0, 0.0), 0.0), UNKNOWN);
        let (u, f, o) = m.counts(0.0);
        assert!(f > 0 && o == 0 && u > f);
    }
}
