//! Frames of a running loop (`twin --scenario … --frames DIR`): the step callback copies what a
//! frame shows into a [`Snapshot`] every N control steps and hands it to a worker thread that
//! renders, reads back, PNG-encodes and writes `DIR/frame_00000.png`, …; after the run,
//! `final.png` shows the whole run (every polytope as the free-space map, the whole path). With
//! `--frame-map` the copy also takes the world model's cells ([`super::scene::MapView`]); with
//! `--animate`, the step frames become `run.gif` after the run ([`super::animate`]).
//! The loop only pays for the copy, unless the worker falls behind by more than
//! [`QUEUE_FRAMES`] frames.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::thread::JoinHandle;
use std::time::Instant;

use nalgebra::Vector3;

use super::animate::{self, FrameInfo, GifStats};
use super::camera::{Camera, CameraSpec};
use super::scene::Snapshot;
use super::Renderer;
use crate::robot::{Chain, JointVector};
use crate::sim::runner::StepView;
use crate::sim::{run, RunConfig, RunResult};
use crate::world::Scenario;
use crate::{Error, Result};

/// Default control steps between two frames.
pub const DEFAULT_EVERY: usize = 10;
/// Snapshots that may wait for the worker before the loop blocks.
pub const QUEUE_FRAMES: usize = 16;

/// What `--frames` asked for.
#[derive(Clone, Debug)]
pub struct FrameOptions {
    /// Folder the PNGs are written into (`--frames DIR`; created if needed).
    pub dir: PathBuf,
    /// Control steps between frames (≥ 1).
    pub every: usize,
    /// Image width [px].
    pub width: u32,
    /// Image height [px].
    pub height: u32,
    /// The view every frame is rendered through (`--camera`).
    pub camera: CameraSpec,
    /// Whether step frames draw the world model's cells (`--frame-map`; needs `map.enabled`).
    pub map: bool,
    /// Whether the step frames are also written as `DIR/run.gif`, captioned (`--animate`,
    /// [`super::animate`]).
    pub animate: bool,
}

/// What the worker did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameStats {
    /// Files written, `final.png` included.
    pub frames: usize,
    /// Time spent rendering and reading back, all frames together [s].
    pub render_s: f64,
    /// Time spent PNG-encoding and writing, all frames together [s].
    pub encode_s: f64,
    /// The adapter used (see [`super::Gpu::describe`]).
    pub adapter: String,
    /// The animation, with `--animate`.
    pub gif: Option<GifStats>,
}

struct Job {
    snapshot: Snapshot,
    file: PathBuf,
}

/// The snapshot of one loop step with the path executed so far; with `map`, the world model's
/// cells too (when the loop has a world model).
pub fn step_snapshot(v: &StepView, path: &[Vector3<f64>], map: bool, chain: &Chain) -> Snapshot {
    let mut s = Snapshot::of_world(v.world, v.q)
        .with_scan(v.scan)
        .with_path(path);
    if let Some(plan) = v.plan {
        s = s.with_plan(plan);
    }
    if let (true, Some(m)) = (map, v.map) {
        s = s.with_map(m, v.map_t, chain);
    }
    s.t = v.t;
    s
}

/// The frame of a whole run: the arm where it stopped, the obstacles at the end time, every
/// polytope of the run (the free-space map) and the whole executed path.
pub fn final_snapshot(result: &RunResult, q: &JointVector, path: &[Vector3<f64>]) -> Snapshot {
    let mut world = result.world.clone();
    world.set_time(result.summary.sim_time_s);
    let mut s = Snapshot::of_world(&world, q).with_path(path);
    s.polytopes = result
        .plans
        .iter()
        .filter_map(|p| p.polytope.clone())
        .collect();
    s.map = true;
    s
}

/// Runs built-in scenario `name` for `steps` control steps and returns the last step's
/// snapshot (a realistic fixed scene for benches and tests; the run is stopped there).
pub fn snapshot_of_run(name: &str, steps: usize) -> Result<Snapshot> {
    snapshot_of_run_with(name, steps, false)
}

/// [`snapshot_of_run`], with `map`: the world model on (`map.enabled`) and its cells in the
/// snapshot (`--frame-map`).
pub fn snapshot_of_run_with(name: &str, steps: usize, map: bool) -> Result<Snapshot> {
    let scenario = Scenario::resolve(name)?;
    let mut config = RunConfig {
        keep_rows: false,
        ..RunConfig::default()
    };
    config.map.enabled |= map;
    let chain = Chain::mycobot280();
    let mut path = Vec::new();
    let mut snap = None;
    run(&scenario, None, &config, &mut |v| {
        path.push(chain.fk(v.q).ee_position());
        if v.k + 1 >= steps || v.done {
            snap = Some(step_snapshot(v, &path, map, &chain));
            return false;
        }
        true
    })?;
    snap.ok_or_else(|| Error::Internal(format!("scenario {name} ended before its first step")))
}

fn write_frame(
    renderer: &mut Renderer,
    job: &Job,
    camera: &Camera,
    stats: &mut FrameStats,
) -> Result<()> {
    let t0 = Instant::now();
    let frame = renderer.render_with(&job.snapshot, camera)?;
    let t1 = Instant::now();
    frame.write_png(&job.file)?;
    stats.render_s += (t1 - t0).as_secs_f64();
    stats.encode_s += t1.elapsed().as_secs_f64();
    stats.frames += 1;
    Ok(())
}

/// Captures frames of a run: feed it every step with [`FrameRecorder::observe`], then
/// [`FrameRecorder::finish`] with the run's result.
pub struct FrameRecorder {
    options: FrameOptions,
    tx: Option<SyncSender<Job>>,
    worker: Option<JoinHandle<Result<FrameStats>>>,
    chain: Chain,
    path: Vec<Vector3<f64>>,
    last_q: JointVector,
    next_index: usize,
    /// What each queued step frame shows (for the animation's captions).
    infos: Vec<FrameInfo>,
    /// Plans seen so far, and the last one's key (its start time and temporary target).
    segments: usize,
    plan_key: Option<[u64; 4]>,
}

impl FrameRecorder {
    /// Creates the renderer, then the frames folder, proved writable (failing here, before any
    /// run, when there is no adapter, with nothing written, or when the folder cannot be
    /// written), and starts the worker thread.
    pub fn start(options: FrameOptions) -> Result<FrameRecorder> {
        if options.every == 0 {
            return Err(Error::invalid("--frame-every", "0 must be at least 1"));
        }
        let mut renderer = Renderer::new(options.width, options.height)?;
        crate::sim::record::prepare_output_dir(&options.dir)?;
        let (tx, rx) = sync_channel::<Job>(QUEUE_FRAMES);
        let spec = options.camera.clone();
        let worker = std::thread::Builder::new()
            .name("twin-frames".into())
            .spawn(move || {
                let mut stats = FrameStats {
                    adapter: renderer.describe(),
                    ..FrameStats::default()
                };
                // One camera for the whole run, framed on its first frame (the video does not
                // jump when the arm moves).
                let mut camera: Option<Camera> = None;
                for job in rx {
                    let cam = camera
                        .get_or_insert_with(|| renderer.camera_for(&job.snapshot, &spec))
                        .clone();
                    write_frame(&mut renderer, &job, &cam, &mut stats)?;
                }
                Ok(stats)
            })
            .map_err(|e| Error::Internal(format!("cannot start the frame thread: {e}")))?;
        Ok(FrameRecorder {
            options,
            tx: Some(tx),
            worker: Some(worker),
            chain: Chain::mycobot280(),
            path: Vec::new(),
            last_q: JointVector::zeros(),
            next_index: 0,
            infos: Vec::new(),
            segments: 0,
            plan_key: None,
        })
    }

    /// The folder frames go to.
    pub fn dir(&self) -> &Path {
        &self.options.dir
    }

    /// Records one loop step; every `every` steps (and at the last one) queues a frame.
    /// Returns `false` when the worker has stopped (an error it reports in `finish`): the run
    /// can stop too.
    pub fn observe(&mut self, v: &StepView) -> bool {
        self.path.push(self.chain.fk(v.q).ee_position());
        self.last_q = *v.q;
        if let Some(p) = v.plan {
            // One plan per step at most, each with its own start time: a new key is a new plan.
            let tt = p.temp_target;
            let key = [p.segment.t0, tt.x, tt.y, tt.z].map(f64::to_bits);
            if self.plan_key != Some(key) {
                self.plan_key = Some(key);
                self.segments += 1;
            }
        }
        if !v.k.is_multiple_of(self.options.every) && !v.done {
            return true;
        }
        let file = animate::frame_path(&self.options.dir, self.next_index);
        self.infos.push(FrameInfo {
            index: self.next_index,
            t: v.t,
            segment: self.segments,
        });
        self.next_index += 1;
        let job = Job {
            snapshot: step_snapshot(v, &self.path, self.options.map, &self.chain),
            file,
        };
        self.tx.as_ref().is_some_and(|tx| tx.send(job).is_ok())
    }

    /// Queues `final.png` of the finished run, waits for the worker and returns what it did
    /// (or its first error); with `animate`, then writes `run.gif` of the step frames,
    /// captioned from the run's truth.
    pub fn finish(mut self, result: &RunResult) -> Result<FrameStats> {
        if let Some(tx) = self.tx.take() {
            let job = Job {
                snapshot: final_snapshot(result, &self.last_q, &self.path),
                file: self.options.dir.join("final.png"),
            };
            // A failed send means the worker has stopped; joining it returns why.
            let _ = tx.send(job);
        }
        let mut stats = self.join()?;
        if self.options.animate {
            let captions = animate::captions(&self.infos, &result.truth_steps);
            let delay = animate::delay_cs(self.options.every, result.summary.config.mpc.ts);
            stats.gif = Some(animate::write_gif(
                &self.options.dir,
                &self.infos,
                &captions,
                animate::gif_size(self.options.width, self.options.height),
                delay,
                animate::GIF_SPEED,
            )?);
        }
        Ok(stats)
    }

    fn join(&mut self) -> Result<FrameStats> {
        self.tx = None;
        match self.worker.take() {
            Some(h) => h
                .join()
                .map_err(|_| Error::RenderFailed("the frame thread panicked".into()))?,
            None => Ok(FrameStats::default()),
        }
    }
}

impl Drop for FrameRecorder {
    fn drop(&mut self) {
        // A run that failed before `finish`: let the worker drain and stop.
        let _ = self.join();
    }
}
