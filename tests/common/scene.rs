//! A test-local world: random spheres and oriented boxes plus the ground, scanned by casting
//! Parry rays (the twin's own LiDAR lives in `world`; the planner tests stay independent of it).
#![allow(dead_code)]

use nalgebra::Vector3;
use parry3d_f64::math::{Pose, Rot3, Vector as PVec};
use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::{Ball, ConvexPolyhedron, Cuboid, HalfSpace, Shape};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use twin::params::LidarParams;
use twin::perception::Scan;

pub const GROUND_Z: f64 = -0.05;

pub enum Obstacle {
    Sphere {
        center: Vector3<f64>,
        radius: f64,
    },
    Box {
        center: Vector3<f64>,
        half: Vector3<f64>,
        axisangle: Vector3<f64>,
    },
}

fn pv(v: &Vector3<f64>) -> PVec {
    PVec::new(v.x, v.y, v.z)
}

impl Obstacle {
    fn shape(&self) -> (Pose, Box<dyn Shape>) {
        match self {
            Obstacle::Sphere { center, radius } => (
                Pose::from_translation(pv(center)),
                Box::new(Ball::new(*radius)),
            ),
            Obstacle::Box {
                center,
                half,
                axisangle,
            } => (
                Pose::from_parts(pv(center), Rot3::from_scaled_axis(pv(axisangle))),
                Box::new(Cuboid::new(pv(half))),
            ),
        }
    }
}

pub struct Scene {
    pub obstacles: Vec<Obstacle>,
}

impl Scene {
    /// `n` random obstacles within `spread` of `around`, none within `clear` of it.
    pub fn random(
        rng: &mut ChaCha8Rng,
        around: &Vector3<f64>,
        n: usize,
        spread: f64,
        clear: f64,
    ) -> Scene {
        let mut obstacles = Vec::new();
        while obstacles.len() < n {
            let c = around
                + Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ) * spread;
            let o = if rng.random_bool(0.5) {
                Obstacle::Sphere {
                    center: c,
                    radius: rng.random_range(0.01..0.06),
                }
            } else {
                Obstacle::Box {
                    center: c,
                    // Thin plates and rods among them: the between-rays case.
                    half: Vector3::new(
                        rng.random_range(0.003..0.06),
                        rng.random_range(0.003..0.06),
                        rng.random_range(0.003..0.06),
                    ),
                    axisangle: Vector3::new(
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-3.0..3.0),
                    ) * 0.5,
                }
            };
            let s = Scene { obstacles: vec![o] };
            if s.distance_to_point(around) > clear {
                obstacles.extend(s.obstacles);
            }
        }
        Scene { obstacles }
    }

    /// True distance from a point to obstacle `i`.
    pub fn distance_to_obstacle(&self, i: usize, p: &Vector3<f64>) -> f64 {
        let ball = Ball::new(1e-9);
        let (pose, s) = self.obstacles[i].shape();
        parry3d_f64::query::distance(&Pose::from_translation(pv(p)), &ball, &pose, s.as_ref())
            .map(|d| d.distance)
            .unwrap_or(0.0)
    }

    /// True distance from a point to the nearest obstacle (ground excluded).
    pub fn distance_to_point(&self, p: &Vector3<f64>) -> f64 {
        let ball = Ball::new(1e-9);
        self.obstacles
            .iter()
            .map(|o| {
                let (pose, s) = o.shape();
                parry3d_f64::query::distance(
                    &Pose::from_translation(pv(p)),
                    &ball,
                    &pose,
                    s.as_ref(),
                )
                .map(|d| d.distance)
                .unwrap_or(0.0)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// True distance from a convex polytope (given by its vertices) to the nearest obstacle and
    /// to the ground half-space z ≥ GROUND_Z.
    pub fn distance_to_hull(&self, vertices: &[Vector3<f64>]) -> (f64, f64) {
        let pts: Vec<PVec> = vertices.iter().map(pv).collect();
        let Some(hull) = ConvexPolyhedron::from_convex_hull(&pts) else {
            return (f64::INFINITY, f64::INFINITY);
        };
        let id = Pose::IDENTITY;
        let d_obs = self
            .obstacles
            .iter()
            .map(|o| {
                let (pose, s) = o.shape();
                parry3d_f64::query::distance(&id, &hull, &pose, s.as_ref())
                    .map(|d| d.distance)
                    .unwrap_or(0.0)
            })
            .fold(f64::INFINITY, f64::min);
        let zmin = vertices.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
        (d_obs, zmin - GROUND_Z)
    }

    /// Exact ray casts with distances rounded up to d_res (what Algorithm 3.1's marching reads).
    pub fn scan(&self, origin: &Vector3<f64>, lidar: &LidarParams) -> Scan {
        let dirs = lidar.directions();
        let shapes: Vec<(Pose, Box<dyn Shape>)> =
            self.obstacles.iter().map(|o| o.shape()).collect();
        let ground = HalfSpace::new(PVec::Z);
        let ground_pose = Pose::from_translation(PVec::new(0.0, 0.0, GROUND_Z));
        let mut scan = Scan {
            time: 0.0,
            origin: *origin,
            range: lidar.range,
            directions: dirs.clone(),
            ..Scan::default()
        };
        for d in &dirs {
            let ray = Ray::new(pv(origin), pv(d));
            let mut t = ground
                .cast_ray(&ground_pose, &ray, lidar.range, true)
                .unwrap_or(f64::INFINITY);
            for (pose, s) in &shapes {
                if let Some(ti) = s.cast_ray(pose, &ray, lidar.range, true) {
                    t = t.min(ti);
                }
            }
            let q = (t / lidar.d_res - 1e-9).ceil().max(1.0) * lidar.d_res;
            let hit = t.is_finite() && q <= lidar.range + 1e-12;
            let dist = if hit { q } else { lidar.range };
            scan.distances.push(dist);
            scan.hit.push(hit);
            scan.points.push(origin + d * dist);
        }
        scan
    }
}

impl Scene {
    /// Penetration depth of the convex hull of `vertices` into the nearest obstacle (> 0 when
    /// they overlap), and that obstacle's index.
    pub fn penetration(&self, vertices: &[Vector3<f64>]) -> (f64, usize) {
        let pts: Vec<PVec> = vertices.iter().map(pv).collect();
        let Some(hull) = ConvexPolyhedron::from_convex_hull(&pts) else {
            return (0.0, 0);
        };
        let id = Pose::IDENTITY;
        let mut worst = (0.0, 0);
        for (i, o) in self.obstacles.iter().enumerate() {
            let (pose, s) = o.shape();
            if let Ok(Some(c)) = parry3d_f64::query::contact(&id, &hull, &pose, s.as_ref(), 0.0) {
                if -c.dist > worst.0 {
                    worst = (-c.dist, i);
                }
            }
        }
        worst
    }
}
