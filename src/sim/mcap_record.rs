//! `--record FILE.mcap`: the run as an MCAP file that Foxglove (or any MCAP reader) replays, in
//! Foxglove's well-known schemas with JSON messages ([`foxglove`]). Like the frames
//! ([`crate::render::FrameRecorder`]), the recorder is an observer of the loop's steps
//! ([`StepView`]): it reads what the frames show (the measured joints, the scan the controller
//! used, the plan, the obstacles' true shapes) and, after the run, the evaluator's series from
//! the run's rows; it never feeds back into the loop.
//!
//! | topic | schema | when |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransforms` | every control step: world → base → link1 … link6 → ee |
//! | `/scene/arm` | `foxglove.SceneUpdate` | once: each body's collision primitives, locked to its frame |
//! | `/scene/obstacles` | `foxglove.SceneUpdate` | at the start, and every step while an obstacle moves: every obstacle and the ground |
//! | `/lidar` | `foxglove.PointCloud` | every scan the controller's side receives: its returns |
//! | `/planner/polytope` | `foxglove.SceneUpdate` | every plan: the free-space polytope's faces and edges |
//! | `/planner/plan` | `foxglove.SceneUpdate` | every plan: the planned segment, the temporary target, the target |
//! | `/path` | `foxglove.SceneUpdate` | every [`PATH_EVERY`] steps and at the end: the end effector's path so far |
//! | `/clearances` | `twin.Clearances` | every step (written after the run) |
//! | `/joints` | `twin.Joints` | every step (written after the run) |
//!
//! Every message is whole (a scene message holds every entity of its topic), so a player that
//! seeks shows the right scene from the latest message alone. Log and publish times are the
//! simulated time of the step. The file is written to `.NAME.tmp` beside `FILE` and renamed into
//! place when the run is over; a failed run leaves no file.

pub mod foxglove;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::thread::JoinHandle;

use mcap::records::MessageHeader;
use nalgebra::{Point3, Vector3};
use serde::Serialize;
use serde_json::Value;

use self::foxglove::{
    cube, cylinder, finite, line, nanos, point_cloud, sphere, triangles, Clearances, Entity,
    FrameTransform, FrameTransforms, Joints, LineType, SceneUpdate, Time, WORLD_FRAME,
};
use super::record::{body_name, prepare_output_file, temp_of};
use super::runner::{RunResult, StepView};
use crate::planner::Plan;
use crate::render::mesh::Rgba;
use crate::render::scene::{
    feature_edges, palette, sample_segment, TARGET_RADIUS, TEMP_TARGET_RADIUS,
};
use crate::robot::{Chain, Iso, Shape, N_JOINTS};
use crate::world::{Motion, Primitive, World};
use crate::{Error, Result};

/// Control steps between two `/path` messages (10: every 0.1 s of simulated time).
pub const PATH_EVERY: usize = 10;
/// `/path` keeps an end-effector position when it is at least this far from the last one kept
/// [m] (the path's last point is always the current position).
pub const PATH_RESOLUTION: f64 = 0.001;
/// The arm's collision primitives: a translucent blue-grey.
pub const ARM_COLOR: Rgba = [0.60, 0.66, 0.74, 0.8];
/// The ground slab's colour.
pub const GROUND_COLOR: Rgba = [0.86, 0.82, 0.72, 0.5];
/// Half the side of the ground slab on `/scene/obstacles` [m].
pub const GROUND_HALF_WIDTH: f64 = 0.5;
/// Messages that may wait for the writer thread before the loop blocks.
pub const QUEUE_MESSAGES: usize = 256;

/// The channels of a recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Topic {
    /// `/tf`.
    Tf,
    /// `/scene/arm`.
    Arm,
    /// `/scene/obstacles`.
    Obstacles,
    /// `/lidar`.
    Lidar,
    /// `/planner/polytope`.
    Polytope,
    /// `/planner/plan`.
    Plan,
    /// `/path`.
    Path,
    /// `/clearances`.
    Clearances,
    /// `/joints`.
    Joints,
}

impl Topic {
    /// Every topic, in the order their channels are added.
    pub const ALL: [Topic; 9] = [
        Topic::Tf,
        Topic::Arm,
        Topic::Obstacles,
        Topic::Lidar,
        Topic::Polytope,
        Topic::Plan,
        Topic::Path,
        Topic::Clearances,
        Topic::Joints,
    ];

    /// The topic name.
    pub fn name(self) -> &'static str {
        match self {
            Topic::Tf => "/tf",
            Topic::Arm => "/scene/arm",
            Topic::Obstacles => "/scene/obstacles",
            Topic::Lidar => "/lidar",
            Topic::Polytope => "/planner/polytope",
            Topic::Plan => "/planner/plan",
            Topic::Path => "/path",
            Topic::Clearances => "/clearances",
            Topic::Joints => "/joints",
        }
    }

    /// The schema's name and its JSON Schema.
    pub fn schema(self) -> (&'static str, Value) {
        match self {
            Topic::Tf => (
                "foxglove.FrameTransforms",
                foxglove::frame_transforms_schema(),
            ),
            Topic::Lidar => ("foxglove.PointCloud", foxglove::point_cloud_schema()),
            Topic::Clearances => ("twin.Clearances", foxglove::clearances_schema()),
            Topic::Joints => ("twin.Joints", foxglove::joints_schema()),
            _ => ("foxglove.SceneUpdate", foxglove::scene_update_schema()),
        }
    }
}

/// What a recording holds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct McapStats {
    /// Messages per topic, in [`Topic::ALL`]'s order.
    pub messages: Vec<(&'static str, u64)>,
    /// Size of the file [bytes].
    pub bytes: u64,
}

impl McapStats {
    /// Messages on every topic together.
    pub fn total(&self) -> u64 {
        self.messages.iter().map(|(_, n)| n).sum()
    }
}

/// What identifies a plan (a new one starts at its own time, towards its own temporary target).
#[derive(Clone, Copy, Debug, PartialEq)]
struct PlanKey {
    t0: f64,
    duration: f64,
    temp_target: Vector3<f64>,
}

impl PlanKey {
    fn of(p: &Plan) -> PlanKey {
        PlanKey {
            t0: p.segment.t0,
            duration: p.segment.duration,
            temp_target: p.temp_target,
        }
    }
}

/// What the writer thread writes.
enum Job {
    /// A message.
    Message {
        header: MessageHeader,
        data: Vec<u8>,
    },
    /// A metadata record.
    Metadata(mcap::records::Metadata),
}

/// Records a run as MCAP: feed it every step with [`McapRecorder::observe`], then
/// [`McapRecorder::finish`] with the run's result.
pub struct McapRecorder {
    path: PathBuf,
    tmp: PathBuf,
    /// The writer thread's queue, and the thread (it compresses and writes, and returns the
    /// first error).
    tx: Option<SyncSender<Job>>,
    worker: Option<JoinHandle<Result<()>>>,
    channels: [u16; Topic::ALL.len()],
    counts: [u64; Topic::ALL.len()],
    chain: Chain,
    /// Frame names: `world`, then the bodies (`base`, `link1` … `link6`), then `ee`.
    frames: Vec<String>,
    started: bool,
    moving: bool,
    last_scan: Option<f64>,
    last_plan: Option<PlanKey>,
    /// The path kept so far, and the latest end-effector position and step time.
    path_points: Vec<Vector3<f64>>,
    last_ee: Option<(Vector3<f64>, f64)>,
    path_published: bool,
    error: Option<Error>,
}

impl McapRecorder {
    /// Proves `path` writable (its folder is created; "cannot write PATH" otherwise), opens its
    /// temporary file, adds every schema and channel and starts the writer thread: all before
    /// the run.
    pub fn start(path: &Path) -> Result<McapRecorder> {
        prepare_output_file(path)?;
        let (_, tmp) = temp_of(path)?;
        let file = File::create(&tmp).map_err(|e| Error::write(path, e))?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(1)
            .compression_threads(0);
        let mut writer = options
            .create(BufWriter::new(file))
            .map_err(|e| mcap_error(path, e))?;
        let mut channels = [0u16; Topic::ALL.len()];
        for (i, topic) in Topic::ALL.iter().enumerate() {
            let (name, schema) = topic.schema();
            let text = serde_json::to_vec(&schema).map_err(|e| Error::serialize(name, e))?;
            let id = writer
                .add_schema(name, "jsonschema", &text)
                .and_then(|s| writer.add_channel(s, topic.name(), "json", &BTreeMap::new()))
                .map_err(|e| mcap_error(path, e));
            match id {
                Ok(id) => channels[i] = id,
                Err(e) => {
                    drop(writer);
                    let _ = std::fs::remove_file(&tmp);
                    return Err(e);
                }
            }
        }
        let (tx, rx) = sync_channel::<Job>(QUEUE_MESSAGES);
        let target = path.to_path_buf();
        let spawned =
            std::thread::Builder::new()
                .name("twin-mcap".into())
                .spawn(move || -> Result<()> {
                    for job in rx {
                        match job {
                            Job::Message { header, data } => {
                                writer.write_to_known_channel(&header, &data)
                            }
                            Job::Metadata(m) => writer.write_metadata(&m),
                        }
                        .map_err(|e| mcap_error(&target, e))?;
                    }
                    writer.finish().map_err(|e| mcap_error(&target, e))?;
                    writer
                        .into_inner()
                        .flush()
                        .map_err(|e| Error::write(&target, e))
                });
        let worker = match spawned {
            Ok(w) => w,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(Error::Internal(format!(
                    "cannot start the MCAP writer thread: {e}"
                )));
            }
        };
        let frames = std::iter::once(WORLD_FRAME.to_string())
            .chain((0..=N_JOINTS).map(body_name))
            .chain(std::iter::once("ee".to_string()))
            .collect();
        Ok(McapRecorder {
            path: path.to_path_buf(),
            tmp,
            tx: Some(tx),
            worker: Some(worker),
            channels,
            counts: [0; Topic::ALL.len()],
            chain: Chain::mycobot280(),
            frames,
            started: false,
            moving: false,
            last_scan: None,
            last_plan: None,
            path_points: Vec::new(),
            last_ee: None,
            path_published: false,
            error: None,
        })
    }

    /// The file the recording goes to.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records one loop step. Returns `false` after a write error (reported by
    /// [`McapRecorder::finish`]): the run can stop.
    pub fn observe(&mut self, v: &StepView) -> bool {
        if self.error.is_some() {
            return false;
        }
        match self.record_step(v) {
            Ok(()) => true,
            Err(e) => {
                self.error = Some(e);
                false
            }
        }
    }

    fn record_step(&mut self, v: &StepView) -> Result<()> {
        let t = v.t;
        if !self.started {
            self.started = true;
            self.moving = v.world.obstacles.iter().any(|o| o.is_moving());
            let arm = SceneUpdate::of(arm_entities(&self.chain, t));
            self.write(Topic::Arm, t, &arm)?;
            self.write_obstacles(v.world, t)?;
        } else if self.moving {
            self.write_obstacles(v.world, t)?;
        }
        let fk = self.chain.fk(v.q);
        let f = &self.frames;
        let mut transforms = Vec::with_capacity(N_JOINTS + 2);
        transforms.push(FrameTransform::new(t, &f[0], &f[1], &fk.bodies[0]));
        for b in 1..=N_JOINTS {
            let rel = fk.bodies[b - 1].inverse() * fk.bodies[b];
            transforms.push(FrameTransform::new(t, &f[b], &f[b + 1], &rel));
        }
        let ee = fk.bodies[N_JOINTS].inverse() * fk.frames[N_JOINTS];
        transforms.push(FrameTransform::new(
            t,
            &f[N_JOINTS + 1],
            &f[N_JOINTS + 2],
            &ee,
        ));
        let data = serialize(Topic::Tf, &FrameTransforms { transforms })?;
        self.send(Topic::Tf, t, data)?;
        let scan = v.scan;
        if !scan.is_empty() && self.last_scan != Some(scan.time) {
            self.last_scan = Some(scan.time);
            let cloud = point_cloud(scan.time, WORLD_FRAME, scan.returns());
            self.write(Topic::Lidar, t, &cloud)?;
        }
        if let Some(plan) = v.plan {
            let key = PlanKey::of(plan);
            if self.last_plan != Some(key) {
                self.last_plan = Some(key);
                let poly = SceneUpdate::of(vec![polytope_entity(plan, t)]);
                self.write(Topic::Polytope, t, &poly)?;
                let seg = plan_entity(plan, &v.world.scenario.target, t);
                self.write(Topic::Plan, t, &SceneUpdate::of(vec![seg]))?;
            }
        }
        let p = fk.ee_position();
        if self
            .path_points
            .last()
            .is_none_or(|l| (p - l).norm() >= PATH_RESOLUTION)
        {
            self.path_points.push(p);
        }
        self.last_ee = Some((p, t));
        self.path_published = false;
        if v.k.is_multiple_of(PATH_EVERY) || v.done {
            self.write_path()?;
        }
        Ok(())
    }

    /// Every obstacle at the world's time and the ground.
    fn write_obstacles(&mut self, world: &World, t: f64) -> Result<()> {
        let update = SceneUpdate::of(obstacle_entities(world, t));
        self.write(Topic::Obstacles, t, &update)
    }

    /// The end effector's path so far, ending at its latest position.
    fn write_path(&mut self) -> Result<()> {
        let Some((p, t)) = self.last_ee else {
            return Ok(());
        };
        let mut e = Entity::new(t, WORLD_FRAME, "path");
        let mut l = line(
            LineType::Strip,
            &self.path_points,
            Vec::new(),
            f64::from(crate::render::scene::PATH_WIDTH_PX),
            palette::PATH,
        );
        if self.path_points.last() != Some(&p) {
            l.points.push(foxglove::Xyz::grid(&p));
        }
        e.lines.push(l);
        self.path_published = true;
        self.write(Topic::Path, t, &SceneUpdate::of(vec![e]))
    }

    /// Serialises `msg` and queues it on `topic` at time `t`.
    fn write(&mut self, topic: Topic, t: f64, msg: &impl Serialize) -> Result<()> {
        let data = serialize(topic, msg)?;
        self.send(topic, t, data)
    }

    fn send(&mut self, topic: Topic, t: f64, data: Vec<u8>) -> Result<()> {
        let i = topic as usize;
        let header = MessageHeader {
            channel_id: self.channels[i],
            sequence: self.counts[i] as u32,
            log_time: nanos(t),
            publish_time: nanos(t),
        };
        self.queue(Job::Message { header, data })?;
        self.counts[i] += 1;
        Ok(())
    }

    fn queue(&mut self, job: Job) -> Result<()> {
        let sent = self.tx.as_ref().is_some_and(|tx| tx.send(job).is_ok());
        if !sent {
            // The writer thread stopped: joining it says why.
            return Err(self
                .join()
                .err()
                .unwrap_or_else(|| Error::Internal("the MCAP writer thread stopped".into())));
        }
        Ok(())
    }

    /// Closes the queue and waits for the writer thread: the file is complete when it returns
    /// `Ok`.
    fn join(&mut self) -> Result<()> {
        self.tx = None;
        match self.worker.take() {
            Some(h) => h
                .join()
                .map_err(|_| Error::Internal("the MCAP writer thread panicked".into()))?,
            None => Ok(()),
        }
    }

    /// Writes the series of the finished run (`/clearances` and `/joints`, one message per row
    /// of `trajectory.csv`), the last `/path` and a metadata record `twin.run` (the scenario,
    /// the seed and the summary's verdict), closes the file and renames it into place; returns
    /// what it holds, or the first error of the run's recording.
    pub fn finish(mut self, result: &RunResult) -> Result<McapStats> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        if !self.path_published {
            self.write_path()?;
        }
        let names: Vec<String> = self.chain.joints.iter().map(|j| j.name.clone()).collect();
        for r in &result.rows {
            let c = Clearances {
                timestamp: Time::of(r.t),
                true_clearance_m: finite(r.clearance_m),
                true_self_clearance_m: finite(r.self_clearance_m),
                perceived_min_m: finite(r.perceived_m),
                d_security_m: finite(r.d_security_m),
            };
            self.write(Topic::Clearances, r.t, &c)?;
            let j = Joints {
                timestamp: Time::of(r.t),
                name: &names,
                q: r.q.into(),
                qd: r.qd.into(),
                qdd: r.qdd.into(),
            };
            self.write(Topic::Joints, r.t, &j)?;
        }
        let s = &result.summary;
        let metadata = [
            ("scenario", s.scenario.clone()),
            ("seed", s.seed.to_string()),
            ("success", s.success.to_string()),
            ("failure", s.failure.clone().unwrap_or_default()),
            ("sim_time_s", format!("{}", s.sim_time_s)),
            ("segments", s.segments.to_string()),
            ("min_clearance_m", format!("{}", s.min_clearance_m)),
            ("twin_version", env!("CARGO_PKG_VERSION").to_string()),
        ];
        self.queue(Job::Metadata(mcap::records::Metadata {
            name: "twin.run".into(),
            metadata: metadata
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
        }))?;
        self.join()?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| Error::write(&self.path, e))?;
        let bytes = std::fs::metadata(&self.path)
            .map(|m| m.len())
            .unwrap_or_default();
        Ok(McapStats {
            messages: Topic::ALL
                .iter()
                .map(|t| (t.name(), self.counts[*t as usize]))
                .collect(),
            bytes,
        })
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        // A run that failed before `finish` (or a failed `finish`): leave no temporary behind.
        let _ = self.join();
        let _ = std::fs::remove_file(&self.tmp);
    }
}

fn serialize(topic: Topic, msg: &impl Serialize) -> Result<Vec<u8>> {
    serde_json::to_vec(msg).map_err(|e| Error::serialize(topic.name(), e))
}

fn mcap_error(path: &Path, e: mcap::McapError) -> Error {
    match e {
        mcap::McapError::Io(io) => Error::write(path, io),
        e => Error::write(path, std::io::Error::other(e.to_string())),
    }
}

/// One entity per arm body, in its own frame (locked to it): the URDF collision primitives the
/// physics and the truth use (a capsule as a cylinder and two spheres).
fn arm_entities(chain: &Chain, t: f64) -> Vec<Entity> {
    let mut out = Vec::new();
    for (b, body) in chain.bodies.iter().enumerate() {
        let frame = body_name(b);
        let mut e = Entity::new(t, &frame, &frame);
        e.frame_locked = true;
        e.meta("urdf_link", body.name.clone());
        for c in &body.collisions {
            let p = &c.pose;
            match &c.shape {
                Shape::Box { half_extents } => {
                    e.cubes.push(cube(p, &(2.0 * half_extents), ARM_COLOR))
                }
                Shape::Sphere { radius } => {
                    e.spheres
                        .push(sphere(&p.translation.vector, *radius, ARM_COLOR))
                }
                Shape::Cylinder {
                    radius,
                    half_length,
                } => e
                    .cylinders
                    .push(cylinder(p, *radius, *half_length, ARM_COLOR)),
                Shape::Capsule {
                    radius,
                    half_length,
                } => {
                    e.cylinders
                        .push(cylinder(p, *radius, *half_length, ARM_COLOR));
                    for s in [-1.0, 1.0] {
                        let end = p * Point3::new(0.0, 0.0, s * half_length);
                        e.spheres.push(sphere(&end.coords, *radius, ARM_COLOR));
                    }
                }
                // Meshes are refused by the physics and the truth, so a run never has one.
                Shape::Mesh { .. } => {}
            }
        }
        out.push(e);
    }
    out
}

/// One entity per obstacle (its parts at the world's time, in the world frame; ids unique:
/// the name, then `#i` for a repeated one) and the ground slab.
fn obstacle_entities(world: &World, stamp: f64) -> Vec<Entity> {
    let t = world.time();
    let mut out = Vec::with_capacity(world.obstacles.len() + 1);
    let mut seen = std::collections::BTreeSet::new();
    for (i, o) in world.obstacles.iter().enumerate() {
        let id = if seen.insert(o.name.clone()) {
            o.name.clone()
        } else {
            format!("{}#{i}", o.name)
        };
        let mut e = Entity::new(stamp, WORLD_FRAME, &id);
        let motion = match o.motion {
            Motion::Static => "static",
            Motion::Linear { .. } => "linear",
            Motion::BackAndForth { .. } => "back_and_forth",
        };
        e.meta("name", o.name.clone());
        e.meta("motion", motion);
        let pose = o.pose_at(t);
        for part in &o.parts {
            let p: Iso = pose * part.pose;
            let c = palette::OBSTACLE;
            match &part.primitive {
                Primitive::Box { half_extents } => e.cubes.push(cube(&p, &(2.0 * half_extents), c)),
                Primitive::Sphere { radius } => {
                    e.spheres.push(sphere(&p.translation.vector, *radius, c))
                }
                Primitive::Cylinder {
                    radius,
                    half_length,
                } => e.cylinders.push(cylinder(&p, *radius, *half_length, c)),
            }
        }
        out.push(e);
    }
    let z = world.scenario.ground_z;
    let mut g = Entity::new(stamp, WORLD_FRAME, "ground");
    let slab = 0.002;
    g.cubes.push(cube(
        &Iso::translation(0.0, 0.0, z - slab / 2.0),
        &Vector3::new(2.0 * GROUND_HALF_WIDTH, 2.0 * GROUND_HALF_WIDTH, slab),
        GROUND_COLOR,
    ));
    out.push(g);
    out
}

/// The plan's free-space polytope: translucent faces and its feature edges (no primitive
/// when none could be grown; the metadata says why).
fn polytope_entity(plan: &Plan, t: f64) -> Entity {
    let mut e = Entity::new(t, WORLD_FRAME, "polytope");
    match &plan.polytope {
        Some(p) => {
            let tri: Vec<u32> = p.triangles().iter().flatten().copied().collect();
            e.triangles
                .push(triangles(p.vertices(), tri, palette::POLYTOPE));
            let edges: Vec<u32> = feature_edges(p.vertices(), p.triangles())
                .into_iter()
                .flat_map(|(a, b)| [a, b])
                .collect();
            e.lines.push(line(
                LineType::List,
                p.vertices(),
                edges,
                f64::from(crate::render::scene::EDGE_WIDTH_PX),
                palette::POLYTOPE_EDGE,
            ));
            e.meta("vertices", p.vertices().len().to_string());
            e.meta("volume_m3", format!("{:.6e}", p.volume()));
            e.meta("d_min_m", format!("{:.4}", p.d_min));
        }
        None => {
            let why = plan
                .no_free_space
                .as_ref()
                .map_or_else(|| "none".to_string(), |w| format!("{w:?}"));
            e.meta("no_free_space", why);
        }
    }
    e
}

/// The planned segment (its reference positions), the temporary target and the target.
fn plan_entity(plan: &Plan, target: &Vector3<f64>, t: f64) -> Entity {
    let mut e = Entity::new(t, WORLD_FRAME, "plan");
    e.lines.push(line(
        LineType::Strip,
        &sample_segment(plan),
        Vec::new(),
        f64::from(crate::render::scene::PLAN_WIDTH_PX),
        palette::PLAN,
    ));
    e.spheres
        .push(sphere(target, TARGET_RADIUS, palette::TARGET));
    if (plan.temp_target - target).norm() > TARGET_RADIUS {
        e.spheres.push(sphere(
            &plan.temp_target,
            TEMP_TARGET_RADIUS,
            palette::TEMP_TARGET,
        ));
    }
    let s = &plan.segment;
    for (k, v) in [
        ("t0_s", format!("{:.3}", s.t0)),
        ("duration_s", format!("{:.3}", s.duration)),
        ("reconfiguration", plan.reconfiguration.to_string()),
        ("target_inside", plan.target_inside.to_string()),
        ("visible", plan.visible.to_string()),
        ("d_security_m", format!("{:.4}", plan.d_security)),
        ("d_influence_m", format!("{:.4}", plan.d_influence)),
    ] {
        e.meta(k, v);
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scene builders' messages fit their schemas, and so do the series'.
    #[test]
    fn scene_messages_fit_the_scene_update_schema() {
        let chain = Chain::mycobot280();
        let sc = crate::world::Scenario::builtin("table").unwrap();
        let world = sc.instantiate(Some(1)).unwrap();
        let schema = foxglove::scene_update_schema();
        for entities in [arm_entities(&chain, 0.5), obstacle_entities(&world, 0.5)] {
            let msg = serde_json::to_value(SceneUpdate::of(entities)).unwrap();
            foxglove::tests::conforms(&msg, &schema, "msg").unwrap();
            foxglove::tests::complete(&msg, &schema, "msg").unwrap();
        }
        let arm = arm_entities(&chain, 0.0);
        assert_eq!(arm.len(), N_JOINTS + 1);
        assert!(arm
            .iter()
            .map(|e| e.cubes.len() + e.spheres.len() + e.cylinders.len())
            .all(|n| n > 0));
        let obstacles = obstacle_entities(&world, 0.0);
        assert_eq!(obstacles.len(), world.obstacles.len() + 1);
        assert_eq!(obstacles[0].cubes.len(), 5, "the table: top and four legs");
    }
}
