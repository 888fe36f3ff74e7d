//! Algorithm 3.2 exactly as the thesis prints it: a reference, not used by the planner.
//!
//! Vertices start on the sphere of radius d_min (the closest reading) around p_EE; then, one
//! vertex after the other, the vertex is pushed out radially by d_step, **the convex hull of all
//! vertices is recomputed**, and the step is kept if the hull holds no sensor return and the
//! vertex stays within r_Li; otherwise the step is undone and the vertex is blocked. When every
//! vertex is blocked, the hull is intersected with the workspace W (line 16).
//!
//! It exists as the baseline of `twin bench`'s `polytope` figure (the thesis measured 106 ms in
//! MATLAB for this loop), so that [`super::PolytopeBuilder::build`] — local star tests, bisection
//! and one repair pass — is compared with the method it replaces on the same scan.
//!
//! Deviations from the printed text, each needed to make it run on our data: the vertex
//! directions are our [`DirectionMesh`] (the printed `i·β_a, i·β_e` spiral is not an even
//! covering), the range test is ‖S̄ᵢ − p‖ < r_Li (the text squares the norm, a typo for metres),
//! "holds no return" counts only rays that hit something (max-range readings of rays that
//! missed lie on the range sphere, which the range test already keeps the hull inside), and the
//! start radius is 0.999·d_min so that the closest return lies strictly outside the start hull.
//! No inflation of returns and no shrink by one ray gap: those are our additions.

use nalgebra::Vector3;
use parry3d_f64::math::Vector as PVec;

use super::polytope::{face_plane, vertices_of, NoFreeSpace, Polytope};
use super::sphere::DirectionMesh;
use crate::perception::Scan;
use crate::robot::Workspace;

/// Outward planes (unit normal, offset) of the convex hull of `pts`, oriented away from `c`;
/// `None` when the hull is degenerate.
fn hull_planes(pts: &[Vector3<f64>], c: &Vector3<f64>) -> Option<Vec<(Vector3<f64>, f64)>> {
    let pv: Vec<PVec> = pts.iter().map(|v| PVec::new(v.x, v.y, v.z)).collect();
    let (hv, ht) = parry3d_f64::transformation::try_convex_hull(&pv).ok()?;
    let at = |i: u32| {
        let v = hv[i as usize];
        Vector3::new(v.x, v.y, v.z)
    };
    let planes = ht
        .iter()
        .filter_map(|t| face_plane(&at(t[0]), &at(t[1]), &at(t[2]), c))
        .collect();
    Some(planes)
}

/// Whether any of `returns` lies inside the hull of `pts` (strictly: on a face counts as out).
fn hull_holds_return(pts: &[Vector3<f64>], c: &Vector3<f64>, returns: &[Vector3<f64>]) -> bool {
    match hull_planes(pts, c) {
        Some(planes) => returns
            .iter()
            .any(|r| planes.iter().all(|(n, b)| n.dot(r) - b < 0.0)),
        None => true,
    }
}

/// Algorithm 3.2 as printed (see the module docs) around `p` with `n_vertices` directions,
/// growth step `d_step` and range `range`, intersected with `ws`.
pub fn polytope_as_printed(
    scan: &Scan,
    p: &Vector3<f64>,
    ws: &Workspace,
    n_vertices: usize,
    d_step: f64,
    range: f64,
) -> crate::Result<std::result::Result<Polytope, NoFreeSpace>> {
    let mesh = DirectionMesh::new(n_vertices)?;
    if scan.is_empty() {
        return Ok(Err(NoFreeSpace::EmptyScan));
    }
    // Line 1: the closest reading (returns and max-range readings alike).
    let d_min = scan
        .points
        .iter()
        .map(|q| (q - p).norm())
        .fold(range, f64::min);
    let r0 = 0.999 * d_min;
    if r0.is_nan() || r0 <= 1e-3 {
        return Ok(Err(NoFreeSpace::TooClose { d_min }));
    }
    let returns: Vec<Vector3<f64>> = scan.returns().copied().collect();
    // Lines 3–5: the start polyhedron.
    let mut verts: Vec<Vector3<f64>> = mesh.directions.iter().map(|d| p + d * r0).collect();
    // Lines 6–15: each vertex grows until its next step would put a return in the hull or
    // leave the range.
    for (i, d) in mesh.directions.iter().enumerate() {
        loop {
            let kept = verts[i];
            let cand = kept + d * d_step;
            if (cand - p).norm() >= range {
                break;
            }
            verts[i] = cand;
            if hull_holds_return(&verts, p, &returns) {
                verts[i] = kept;
                break;
            }
        }
    }
    // Line 16: chull(S ∩ W).
    let planes = hull_planes(&verts, p).unwrap_or_default();
    let mut normals: Vec<Vector3<f64>> = planes.iter().map(|(n, _)| *n).collect();
    let mut offsets: Vec<f64> = planes.iter().map(|(_, b)| *b).collect();
    for (n, &b) in ws.normals.iter().zip(&ws.offsets) {
        let n = Vector3::from(*n);
        // Keep p inside (1 mm) where W, an inner approximation, misses it.
        let slack = b - n.dot(p);
        normals.push(n);
        offsets.push(if slack < 1e-3 { n.dot(p) + 1e-3 } else { b });
    }
    let (vertices, triangles) = vertices_of(&normals, &offsets, p);
    Ok(Ok(Polytope::with_mesh(
        normals, offsets, *p, d_min, vertices, triangles,
    )))
}
