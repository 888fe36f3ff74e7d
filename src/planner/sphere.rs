//! The candidate vertex directions of Algorithm 3.2: `n` unit directions spread evenly over the
//! sphere (a Fibonacci lattice, in place of the printed β_a/β_e formula: docs/design.md, How we
//! read the thesis), their triangulation (the convex hull of the directions) and its edge
//! adjacency, computed once.

use nalgebra::Vector3;
use parry3d_f64::math::Vector as PVec;

use crate::robot::workspace::fibonacci_sphere;
use crate::{Error, Result};

/// One edge of the triangulation with the two triangles that share it: (a, b, c) is the first
/// triangle, outward oriented, and d the far vertex of the second.
#[derive(Clone, Copy, Debug)]
pub struct Edge {
    /// First end of the edge (direction index).
    pub a: u32,
    /// Second end of the edge (direction index).
    pub b: u32,
    /// Third vertex of the first triangle (a, b, c).
    pub c: u32,
    /// Far vertex of the second triangle, across the edge from `c`.
    pub d: u32,
}

/// A triangulated unit sphere of directions.
#[derive(Clone, Debug)]
pub struct DirectionMesh {
    /// The `n` unit directions (a Fibonacci lattice), the polytope's vertex directions.
    pub directions: Vec<Vector3<f64>>,
    /// Outward-oriented triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Every edge of the triangulation, once.
    pub edges: Vec<Edge>,
    /// Triangles incident to each vertex.
    pub vertex_triangles: Vec<Vec<u32>>,
    /// Edges whose convexity depends on each vertex (incident edges and the opposite edges of its
    /// triangles).
    pub vertex_edges: Vec<Vec<u32>>,
    /// Neighbouring vertices of each vertex.
    pub neighbours: Vec<Vec<u32>>,
}

impl DirectionMesh {
    /// Builds the mesh for `n` directions (n ≥ 12).
    pub fn new(n: usize) -> Result<DirectionMesh> {
        if !(12..=20_000).contains(&n) {
            return Err(Error::invalid(
                "planner.n_vertices",
                format!("{n} must be in 12..=20000"),
            ));
        }
        let directions = fibonacci_sphere(n);
        let pts: Vec<PVec> = directions
            .iter()
            .map(|d| PVec::new(d.x, d.y, d.z))
            .collect();
        let (v, t) = parry3d_f64::transformation::try_convex_hull(&pts)
            .map_err(|e| Error::Geometry(format!("direction mesh hull failed: {e:?}")))?;
        if v.len() != n {
            return Err(Error::Geometry(format!(
                "direction mesh lost vertices ({} of {n})",
                v.len()
            )));
        }
        // The hull may reorder vertices: map them back to our directions.
        let map: Vec<u32> = v
            .iter()
            .map(|p| {
                let q = Vector3::new(p.x, p.y, p.z);
                (0..n)
                    .min_by(|&a, &b| {
                        (directions[a] - q)
                            .norm_squared()
                            .total_cmp(&(directions[b] - q).norm_squared())
                    })
                    .unwrap_or(0) as u32
            })
            .collect();
        let mut triangles: Vec<[u32; 3]> = t
            .iter()
            .map(|f| [map[f[0] as usize], map[f[1] as usize], map[f[2] as usize]])
            .collect();
        for tri in &mut triangles {
            let (a, b, c) = (
                directions[tri[0] as usize],
                directions[tri[1] as usize],
                directions[tri[2] as usize],
            );
            if (b - a).cross(&(c - a)).dot(&(a + b + c)) < 0.0 {
                tri.swap(1, 2);
            }
        }
        let mut vertex_triangles = vec![Vec::new(); n];
        for (ti, tri) in triangles.iter().enumerate() {
            for &v in tri {
                vertex_triangles[v as usize].push(ti as u32);
            }
        }
        // Edges: key (min, max) → (triangle, opposite vertex) for both sides.
        let mut half: std::collections::BTreeMap<(u32, u32), (u32, u32, u32)> =
            std::collections::BTreeMap::new();
        let mut edges = Vec::with_capacity(3 * n);
        for tri in &triangles {
            for k in 0..3 {
                let (a, b, c) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
                let key = (a.min(b), a.max(b));
                if let Some((ea, eb, ec)) = half.remove(&key) {
                    edges.push(Edge {
                        a: ea,
                        b: eb,
                        c: ec,
                        d: c,
                    });
                } else {
                    half.insert(key, (a, b, c));
                }
            }
        }
        if !half.is_empty() {
            return Err(Error::Geometry("direction mesh is not closed".into()));
        }
        let mut vertex_edges = vec![Vec::new(); n];
        let mut neighbours = vec![Vec::new(); n];
        for (ei, e) in edges.iter().enumerate() {
            for v in [e.a, e.b, e.c, e.d] {
                vertex_edges[v as usize].push(ei as u32);
            }
            neighbours[e.a as usize].push(e.b);
            neighbours[e.b as usize].push(e.a);
        }
        Ok(DirectionMesh {
            directions,
            triangles,
            edges,
            vertex_triangles,
            vertex_edges,
            neighbours,
        })
    }

    /// The triangle whose cone (from the centre) contains the unit direction `u`: walk from the
    /// nearest vertex's star, falling back to a full search on numerical ties.
    pub fn locate(&self, u: &Vector3<f64>) -> u32 {
        let mut best = 0usize;
        let mut best_dot = f64::NEG_INFINITY;
        for (i, d) in self.directions.iter().enumerate() {
            let dot = d.dot(u);
            if dot > best_dot {
                best_dot = dot;
                best = i;
            }
        }
        let inside = |t: u32| {
            let tri = self.triangles[t as usize];
            let (a, b, c) = (
                &self.directions[tri[0] as usize],
                &self.directions[tri[1] as usize],
                &self.directions[tri[2] as usize],
            );
            a.cross(b).dot(u) >= -1e-12
                && b.cross(c).dot(u) >= -1e-12
                && c.cross(a).dot(u) >= -1e-12
        };
        for &t in &self.vertex_triangles[best] {
            if inside(t) {
                return t;
            }
        }
        (0..self.triangles.len() as u32)
            .find(|&t| inside(t))
            .unwrap_or(0)
    }
}
