//! What a frame shows, and how: a [`Snapshot`] (plain owned data copied out of one loop step or
//! out of a finished run) becomes a [`DrawList`] of lit meshes and overlay lines and dots, in
//! the colours of [`palette`]. The ground with its grid, the arm from the URDF's visual
//! primitives posed by FK, the obstacles' true shapes at the snapshot's time, the LiDAR returns,
//! the free-space polytopes (translucent, with their edges), the planned segment, the executed
//! end-effector path, the target and the temporary target; on request (`--frame-map`) the world
//! model's occupied cells and the boundary of unknown space near the arm ([`MapView`]).

use nalgebra::{Point3, Vector3};

use super::camera::Bounds;
use super::mesh::{Mesh, Overlay, Rgba};
use crate::perception::occupancy::{OccupancyMap, OCCUPIED};
use crate::perception::Scan;
use crate::planner::{Plan, Polytope};
use crate::robot::{Chain, Iso, JointVector, Shape};
use crate::world::{Primitive, World};

/// The colours of a frame (RGBA in [0, 1], stored in the PNG as they are before lighting).
pub mod palette {
    use super::Rgba;
    /// Clear colour behind everything.
    pub const BACKGROUND: Rgba = [0.88, 0.92, 0.97, 1.0];
    /// The ground plane: a light sand tone, distinct from the arm's greys.
    pub const GROUND: Rgba = [0.86, 0.82, 0.72, 1.0];
    /// Minor grid lines, every [`super::GRID_STEP`].
    pub const GRID: Rgba = [0.62, 0.58, 0.50, 1.0];
    /// Major grid lines, every 5 grid steps, drawn 1.5 times as wide.
    pub const GRID_MAJOR: Rgba = [0.48, 0.45, 0.38, 1.0];
    /// Obstacles (true shapes).
    pub const OBSTACLE: Rgba = [0.86, 0.38, 0.16, 1.0];
    /// Arm parts without a URDF material.
    pub const ARM_DEFAULT: Rgba = [0.85, 0.85, 0.85, 1.0];
    /// LiDAR returns (light blue, as in the thesis' Fig. 3.3).
    pub const LIDAR: Rgba = [0.16, 0.56, 0.98, 1.0];
    /// Faces of the current free-space polytope (translucent).
    pub const POLYTOPE: Rgba = [0.25, 0.72, 0.40, 0.16];
    /// Edges of the current free-space polytope.
    pub const POLYTOPE_EDGE: Rgba = [0.10, 0.48, 0.22, 0.55];
    /// Faces of the whole run's polytopes in the final frame (fainter: they overlap).
    pub const MAP: Rgba = [0.25, 0.72, 0.40, 0.08];
    /// Edges of the whole run's polytopes in the final frame.
    pub const MAP_EDGE: Rgba = [0.10, 0.48, 0.22, 0.12];
    /// The planned segment (reference positions over [t_start, t_end]).
    pub const PLAN: Rgba = [0.78, 0.10, 0.62, 1.0];
    /// The executed end-effector path.
    pub const PATH: Rgba = [0.12, 0.12, 0.16, 1.0];
    /// The target p_target (red).
    pub const TARGET: Rgba = [0.85, 0.08, 0.12, 1.0];
    /// The temporary target p_temp (yellow).
    pub const TEMP_TARGET: Rgba = [0.98, 0.76, 0.06, 1.0];
    /// Occupied cells of the world model (`--frame-map`): violet, apart from the obstacles'
    /// orange they sit on.
    pub const MAP_OCCUPIED: Rgba = [0.46, 0.24, 0.72, 1.0];
    /// The boundary of unknown space near the arm (`--frame-map`): translucent teal.
    pub const MAP_UNKNOWN: Rgba = [0.0, 0.60, 0.66, 0.45];
}

/// The ground reaches at least this far from the base in x and y [m].
pub const GROUND_HALF_WIDTH: f64 = 0.5;
/// Spacing of the ground grid [m].
pub const GRID_STEP: f64 = 0.05;
/// Diameter of a LiDAR return's dot [px at 720 rows; overlay sizes scale with the image height].
pub const LIDAR_DOT_PX: f32 = 5.0;
/// Width of the planned segment's line [px at 720 rows].
pub const PLAN_WIDTH_PX: f32 = 3.0;
/// Width of the executed end-effector path's line [px at 720 rows].
pub const PATH_WIDTH_PX: f32 = 3.0;
/// Width of a polytope edge [px at 720 rows].
pub const EDGE_WIDTH_PX: f32 = 1.25;
/// Width of a minor ground grid line (major lines: 1.5 times) [px at 720 rows].
pub const GRID_WIDTH_PX: f32 = 1.0;
/// Radius of the target's marker sphere [m].
pub const TARGET_RADIUS: f64 = 0.011;
/// Radius of the temporary target's marker sphere (not drawn within `TARGET_RADIUS` of the
/// target) [m].
pub const TEMP_TARGET_RADIUS: f64 = 0.008;
/// Opacity of the arm in the final frame of a run.
pub const GHOST_ALPHA: f32 = 0.55;
/// Side of an occupied cell's cube, in cells (a gap between neighbours shows the grid).
pub const MAP_OCCUPIED_SIDE: f64 = 0.8;
/// Side of a cube of the boundary of unknown space, in cells.
pub const MAP_UNKNOWN_SIDE: f64 = 0.6;
/// The boundary of unknown space is drawn within this of the box of the arm's body frames [m].
pub const MAP_REACH: f64 = 0.15;
/// Points per planned segment.
const PLAN_SAMPLES: usize = 48;
/// Room left around the arm's joints and the target when framing [m].
const FRAMING_MARGIN: f64 = 0.05;
/// Obstacles farther than this from the base are left out of the automatic framing [m].
const FRAMING_RADIUS: f64 = 1.0;

/// One obstacle part at its world pose.
#[derive(Clone, Debug, PartialEq)]
pub struct PlacedPrimitive {
    /// Pose of the part in the world frame at the snapshot's time.
    pub pose: Iso,
    /// The part's convex shape, in its own frame.
    pub primitive: Primitive,
}

/// Everything one frame shows, copied out of the loop (owned, so it can travel to a render
/// thread).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// Simulated time [s].
    pub t: f64,
    /// Joint configuration of the arm.
    pub q: JointVector,
    /// Height of the ground plane [m].
    pub ground_z: f64,
    /// Obstacle parts at time `t`.
    pub obstacles: Vec<PlacedPrimitive>,
    /// LiDAR returns (obstacle cloud) of the latest scan.
    pub returns: Vec<Vector3<f64>>,
    /// The current free-space polytope (one), or the whole run's (the final frame).
    pub polytopes: Vec<Polytope>,
    /// Whether `polytopes` is the run's map (drawn fainter).
    pub map: bool,
    /// Reference positions of the planned segment.
    pub planned: Vec<Vector3<f64>>,
    /// End-effector positions executed so far.
    pub path: Vec<Vector3<f64>>,
    /// The target p_target [m].
    pub target: Vector3<f64>,
    /// The current plan's temporary target p_temp [m], when there is a plan.
    pub temp_target: Option<Vector3<f64>>,
    /// The world model's cells to draw (`--frame-map`), when asked for and there is a map.
    pub occupancy: Option<MapView>,
}

/// An occupied cell of a [`MapView`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapCell {
    /// Centre of the cell [m].
    pub center: Vector3<f64>,
    /// Which of its six neighbours are occupied too (bit 2·axis: towards −axis, 2·axis + 1:
    /// towards +axis): the faces between two cubes are left out, as the gap between them shows
    /// little of them and most of a frame's cost is such small faces.
    pub neighbours: u8,
}

/// What a frame shows of the world model's [`OccupancyMap`]: cell centres, copied out.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MapView {
    /// Cell side [m].
    pub voxel: f64,
    /// Every occupied cell of the grid.
    pub occupied: Vec<MapCell>,
    /// The boundary of unknown space near the arm: centres of the unknown cells next to free
    /// ones ([`OccupancyMap::barrier`]) within [`MAP_REACH`] of the box of the body frames [m].
    pub unknown: Vec<Vector3<f64>>,
}

impl MapView {
    /// The cells of `map` read at time `t`, the boundary of unknown space around the arm at `q`.
    pub fn of(map: &OccupancyMap, t: f64, chain: &Chain, q: &JointVector) -> MapView {
        let [nx, ny, nz] = map.dims();
        let occ = |c: usize| map.cell_state(c, t) == OCCUPIED;
        let mut occupied = Vec::new();
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let c = (z * ny + y) * nx + x;
                    if !occ(c) {
                        continue;
                    }
                    let (sy, sz) = (nx, nx * ny);
                    let around = [
                        x > 0 && occ(c - 1),
                        x + 1 < nx && occ(c + 1),
                        y > 0 && occ(c - sy),
                        y + 1 < ny && occ(c + sy),
                        z > 0 && occ(c - sz),
                        z + 1 < nz && occ(c + sz),
                    ];
                    let neighbours = (0..6).filter(|&k| around[k]).map(|k| 1u8 << k).sum();
                    occupied.push(MapCell {
                        center: map.center(c),
                        neighbours,
                    });
                }
            }
        }
        let fk = chain.fk(q);
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for b in &fk.bodies {
            let p = b.translation.vector;
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        let grow = Vector3::repeat(MAP_REACH);
        let (mut scratch, mut unknown) = (Vec::new(), Vec::new());
        map.barrier(
            &(lo - grow),
            &(hi + grow),
            t,
            false,
            &mut scratch,
            &mut unknown,
        );
        MapView {
            voxel: map.voxel(),
            occupied,
            unknown,
        }
    }
}

/// Obstacle parts of `world` at its current time.
pub fn placed_obstacles(world: &World) -> Vec<PlacedPrimitive> {
    let t = world.time();
    world
        .obstacles
        .iter()
        .flat_map(|o| {
            let pose = o.pose_at(t);
            o.parts.iter().map(move |p| PlacedPrimitive {
                pose: pose * p.pose,
                primitive: p.primitive.clone(),
            })
        })
        .collect()
}

/// Reference positions of a plan's segment, sampled over [t_start, t_end].
pub fn sample_segment(plan: &Plan) -> Vec<Vector3<f64>> {
    let s = &plan.segment;
    (0..=PLAN_SAMPLES)
        .map(|i| {
            let t = s.t0 + s.duration * i as f64 / PLAN_SAMPLES as f64;
            s.sample(t).x.fixed_rows::<3>(0).into_owned()
        })
        .collect()
}

impl Snapshot {
    /// The scene of `world` (obstacles at its current time, ground, target) with the arm at `q`.
    pub fn of_world(world: &World, q: &JointVector) -> Snapshot {
        Snapshot {
            t: world.time(),
            q: *q,
            ground_z: world.scenario.ground_z,
            obstacles: placed_obstacles(world),
            target: world.scenario.target,
            ..Snapshot::default()
        }
    }

    /// Adds the returns of `scan`.
    pub fn with_scan(mut self, scan: &Scan) -> Snapshot {
        self.returns = scan.returns().copied().collect();
        self
    }

    /// Adds the current plan: its polytope, its segment and its temporary target.
    pub fn with_plan(mut self, plan: &Plan) -> Snapshot {
        self.polytopes = plan.polytope.iter().cloned().collect();
        self.planned = sample_segment(plan);
        self.temp_target = Some(plan.temp_target);
        self
    }

    /// Adds the world model's cells (see [`MapView::of`]), read at time `t`.
    pub fn with_map(mut self, map: &OccupancyMap, t: f64, chain: &Chain) -> Snapshot {
        self.occupancy = Some(MapView::of(map, t, chain, &self.q));
        self
    }

    /// Adds the executed end-effector path.
    pub fn with_path(mut self, path: &[Vector3<f64>]) -> Snapshot {
        self.path = path.to_vec();
        self
    }

    /// The box the preset cameras frame: the base, the arm at `q`, the target and the
    /// obstacles near the arm, with a margin for the arm's motion between them.
    pub fn bounds(&self, chain: &Chain) -> Bounds {
        let mut b = Bounds::default();
        for (x, y) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            b.include_sphere(&Vector3::new(0.06 * x, 0.06 * y, self.ground_z), 0.0);
        }
        let fk = chain.fk(&self.q);
        for k in 0..fk.frames.len() {
            b.include_sphere(&fk.frame_origin(k), FRAMING_MARGIN);
        }
        b.include_sphere(&self.target, FRAMING_MARGIN);
        for o in &self.obstacles {
            let c = o.pose.translation.vector;
            if c.norm() < FRAMING_RADIUS {
                b.include_sphere(&c, o.primitive.bounding_radius());
            }
        }
        b
    }
}

/// What the GPU draws for one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DrawList {
    /// Lit opaque triangles, drawn first: ground, arm, obstacles, target markers.
    pub opaque: Mesh,
    /// Drawn after the opaque meshes, blended, without depth writes: polytope faces, the ghost
    /// arm of the final frame.
    pub translucent: Mesh,
    /// Screen-space lines and dots, drawn last and depth-tested (hidden by solid bodies only,
    /// never tinted by the polytopes): grid, polytope edges, LiDAR returns, path, planned segment.
    pub overlay: Overlay,
}

/// The ground quad and grid covering `bounds` (grown to whole grid cells, plus a margin).
fn add_ground(draw: &mut DrawList, bounds: &Bounds, ground_z: f64, px: f32) {
    let (lo, hi) = bounds.aabb();
    let (lo, hi) = (
        lo.inf(&Vector3::repeat(-GROUND_HALF_WIDTH)),
        hi.sup(&Vector3::repeat(GROUND_HALF_WIDTH)),
    );
    let cell = |v: f64, up: bool| {
        let c = v / GRID_STEP;
        (if up { c.ceil() + 2.0 } else { c.floor() - 2.0 }) as i64
    };
    let (i0, i1) = (cell(lo.x, false), cell(hi.x, true));
    let (j0, j1) = (cell(lo.y, false), cell(hi.y, true));
    let (x0, x1) = (i0 as f64 * GRID_STEP, i1 as f64 * GRID_STEP);
    let (y0, y1) = (j0 as f64 * GRID_STEP, j1 as f64 * GRID_STEP);
    let z = ground_z;
    draw.opaque.add_quad(
        [
            Vector3::new(x0, y0, z),
            Vector3::new(x1, y0, z),
            Vector3::new(x1, y1, z),
            Vector3::new(x0, y1, z),
        ],
        palette::GROUND,
    );
    let zl = z + 0.0005;
    let style = |k: i64| {
        if k % 5 == 0 {
            (palette::GRID_MAJOR, GRID_WIDTH_PX * 1.5 * px)
        } else {
            (palette::GRID, GRID_WIDTH_PX * px)
        }
    };
    for i in i0..=i1 {
        let x = i as f64 * GRID_STEP;
        let (c, w) = style(i);
        draw.overlay
            .add_segment(&Vector3::new(x, y0, zl), &Vector3::new(x, y1, zl), w, c);
    }
    for j in j0..=j1 {
        let y = j as f64 * GRID_STEP;
        let (c, w) = style(j);
        draw.overlay
            .add_segment(&Vector3::new(x0, y, zl), &Vector3::new(x1, y, zl), w, c);
    }
}

fn rgba_of(c: &Option<[f64; 4]>) -> Rgba {
    c.map_or(palette::ARM_DEFAULT, |c| c.map(|v| v as f32))
}

/// The arm's visual primitives at `q` (mesh references cannot be drawn and are skipped),
/// with their alpha scaled by `alpha`.
fn add_arm(mesh: &mut Mesh, chain: &Chain, q: &JointVector, alpha: f32) {
    let fk = chain.fk(q);
    for (body, pose) in chain.bodies.iter().zip(fk.bodies.iter()) {
        for v in &body.visuals {
            let p = pose * v.pose;
            let mut c = rgba_of(&v.rgba);
            c[3] *= alpha;
            match &v.shape {
                Shape::Box { half_extents } => mesh.add_box(&p, half_extents, c),
                Shape::Cylinder {
                    radius,
                    half_length,
                } => mesh.add_cylinder(&p, *radius, *half_length, c),
                Shape::Capsule {
                    radius,
                    half_length,
                } => mesh.add_capsule(&p, *radius, *half_length, c),
                Shape::Sphere { radius } => mesh.add_sphere(&p.translation.vector, *radius, c),
                Shape::Mesh { .. } => {}
            }
        }
    }
}

/// One obstacle part.
fn add_primitive(mesh: &mut Mesh, o: &PlacedPrimitive, color: Rgba) {
    match &o.primitive {
        Primitive::Box { half_extents } => mesh.add_box(&o.pose, half_extents, color),
        Primitive::Sphere { radius } => mesh.add_sphere(&o.pose.translation.vector, *radius, color),
        Primitive::Cylinder {
            radius,
            half_length,
        } => mesh.add_cylinder(&o.pose, *radius, *half_length, color),
    }
}

/// Edges of a triangulated convex polytope between faces that are not coplanar (the
/// triangulation's diagonals inside a flat face are left out).
pub fn feature_edges(vertices: &[Vector3<f64>], triangles: &[[u32; 3]]) -> Vec<(u32, u32)> {
    use std::collections::BTreeMap;
    let normal = |t: &[u32; 3]| -> Option<Vector3<f64>> {
        let [a, b, c] = t.map(|i| vertices.get(i as usize));
        let (a, b, c) = (a?, b?, c?);
        (b - a).cross(&(c - a)).try_normalize(1e-15)
    };
    let mut faces: BTreeMap<(u32, u32), Vec<Vector3<f64>>> = BTreeMap::new();
    for t in triangles {
        let Some(n) = normal(t) else { continue };
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            faces.entry((a.min(b), a.max(b))).or_default().push(n);
        }
    }
    faces
        .into_iter()
        .filter(|(_, ns)| ns.len() != 2 || ns[0].dot(&ns[1]).abs() < 0.999)
        .map(|(e, _)| e)
        .collect()
}

/// A polytope: translucent faces and its edges.
fn add_polytope(draw: &mut DrawList, p: &Polytope, face: Rgba, edge: Rgba, px: f32) {
    draw.translucent
        .add_convex(p.vertices(), p.triangles(), face);
    for (a, b) in feature_edges(p.vertices(), p.triangles()) {
        let (a, b) = (&p.vertices()[a as usize], &p.vertices()[b as usize]);
        draw.overlay.add_segment(a, b, EDGE_WIDTH_PX * px, edge);
    }
}

/// The draw list of `snap` for an image `height` pixels high (overlay sizes scale with it).
pub fn build(snap: &Snapshot, chain: &Chain, height: u32) -> DrawList {
    let px = (height as f32 / 720.0).max(0.5);
    let mut draw = DrawList::default();
    add_ground(&mut draw, &snap.bounds(chain), snap.ground_z, px);
    if snap.map {
        // The final frame: a ghost of the arm, so the path and the map behind it show.
        add_arm(&mut draw.translucent, chain, &snap.q, GHOST_ALPHA);
    } else {
        add_arm(&mut draw.opaque, chain, &snap.q, 1.0);
    }
    for o in &snap.obstacles {
        add_primitive(&mut draw.opaque, o, palette::OBSTACLE);
    }
    draw.opaque
        .add_sphere(&snap.target, TARGET_RADIUS, palette::TARGET);
    if let Some(t) = &snap.temp_target {
        if (t - snap.target).norm() > TARGET_RADIUS {
            draw.opaque
                .add_sphere(t, TEMP_TARGET_RADIUS, palette::TEMP_TARGET);
        }
    }
    for r in &snap.returns {
        draw.overlay.add_dot(r, LIDAR_DOT_PX * px, palette::LIDAR);
    }
    draw.overlay
        .add_polyline(&snap.path, PATH_WIDTH_PX * px, palette::PATH);
    draw.overlay
        .add_polyline(&snap.planned, PLAN_WIDTH_PX * px, palette::PLAN);
    let (face, edge) = if snap.map {
        (palette::MAP, palette::MAP_EDGE)
    } else {
        (palette::POLYTOPE, palette::POLYTOPE_EDGE)
    };
    for p in &snap.polytopes {
        add_polytope(&mut draw, p, face, edge, px);
    }
    if let Some(m) = &snap.occupancy {
        add_map(&mut draw, m);
    }
    draw
}

/// The world model's cells: occupied ones as opaque cubes, the boundary of unknown space as
/// smaller translucent ones (one merged mesh each with the rest of the frame).
fn add_map(draw: &mut DrawList, m: &MapView) {
    const VERTICES: usize = 24;
    const INDICES: usize = 36;
    draw.opaque.vertices.reserve(VERTICES * m.occupied.len());
    draw.opaque.indices.reserve(INDICES * m.occupied.len());
    for c in &m.occupied {
        let half = 0.5 * MAP_OCCUPIED_SIDE * m.voxel;
        draw.opaque
            .add_cube(&c.center, half, c.neighbours, palette::MAP_OCCUPIED);
    }
    draw.translucent
        .vertices
        .reserve(VERTICES * m.unknown.len());
    draw.translucent.indices.reserve(INDICES * m.unknown.len());
    for c in &m.unknown {
        draw.translucent
            .add_cube(c, 0.5 * MAP_UNKNOWN_SIDE * m.voxel, 0, palette::MAP_UNKNOWN);
    }
}

/// A point inside the arm's last body, just behind the flange face along the tool axis: where
/// a frame must show the arm's colour (tests).
pub fn ee_probe_point(chain: &Chain, q: &JointVector, inset: f64) -> Vector3<f64> {
    let fk = chain.fk(q);
    let ee = fk.ee();
    (ee * Point3::new(0.0, 0.0, -inset)).coords
}
