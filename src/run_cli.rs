//! The main job of `twin` (`--scenario …`) and `twin validate`: flags → [`RunConfig`], a progress
//! bar on stderr, the summary on stdout, `summary.json` and `trajectory.csv` in the output folder.

use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use twin::control::SolverKind;
use twin::params::LinkModel;
use twin::render::frames::FrameOptions;
use twin::render::{parse_camera, parse_size, CameraSpec, FrameRecorder};
use twin::sim::mcap_record::McapRecorder;
use twin::sim::merge::{merge, read_report};
use twin::sim::oracle::{Oracle, OracleParams, Verdict};
use twin::sim::qp_export::QpExporter;
use twin::sim::record::{prepare_output_dir, write_result};
use twin::sim::shard::resolve_shard;
use twin::sim::validate::{parse_seeds, shard, validate_with, ShardInfo};
use twin::sim::{run, PlantKind, Preset, RunConfig, RunResult};
use twin::world::Scenario;
use twin::{Error, Result};

/// Flags shared by a single run and `validate`. They apply in this order: `--preset`, then the
/// named flags that are given (an absent one leaves the preset's value), then the `--set`
/// pairs; the result is validated last.
#[derive(Args, Clone, Debug)]
pub struct RunFlags {
    /// Start from these settings: `default` (the twin's) or `thesis` (the thesis as printed;
    /// `twin config --preset thesis` lists them).
    #[arg(long, value_enum, value_name = "NAME")]
    pub preset: Option<Preset>,
    /// Plant: `physics` (Rapier multibody with servo motors) or `ideal` (the thesis' double
    /// integrator) [default: the preset's, physics].
    #[arg(long, value_enum)]
    pub plant: Option<PlantKind>,
    /// QP backend of the IK-MPC: `active-set` or `clarabel` [default: the preset's, active-set].
    #[arg(long, value_enum)]
    pub solver: Option<SolverKind>,
    /// MPC horizon M [default: the preset's, 5].
    #[arg(long, allow_negative_numbers = true)]
    pub horizon: Option<usize>,
    /// LiDAR refresh period τ_Li [s], or `step` (or 0) to scan every control step [default: the
    /// preset's: step, or 0.5 with `--preset thesis`].
    #[arg(long, allow_hyphen_values = true)]
    pub lidar_period: Option<String>,
    /// Obstacle dampers on `joint-origins` (the thesis' link points) or `segments` (link bodies)
    /// [default: the preset's: segments, or joint-origins with `--preset thesis`].
    #[arg(long, value_enum)]
    pub link_model: Option<LinkModel>,
    /// Goal tolerance [m] [default: the preset's, 0.01].
    #[arg(long, allow_hyphen_values = true)]
    pub goal_tolerance: Option<f64>,
    /// Time limit [s] (default: the scenario's).
    #[arg(long, allow_hyphen_values = true)]
    pub time_limit: Option<f64>,
    /// Set any run setting, KEY=VALUE with a dotted key and a TOML value or a bare word
    /// (repeatable), e.g. `--set planner.d_security=0.03 --set planner.orient_toward=target`
    /// (the keys: `twin config`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl RunFlags {
    /// The run settings: the preset, the named flags given, the `--set` pairs, validated.
    pub fn config(&self) -> Result<RunConfig> {
        let mut c = RunConfig::preset(self.preset.unwrap_or_default());
        if let Some(p) = self.plant {
            c.plant = p;
        }
        if let Some(s) = self.solver {
            c.solver = s;
        }
        if let Some(m) = self.horizon {
            if !(1..=50).contains(&m) {
                return Err(Error::invalid(
                    "--horizon",
                    format!("{m} must be in 1..=50"),
                ));
            }
            c.mpc.horizon = m;
        }
        if let Some(s) = &self.lidar_period {
            c.lidar.period = parse_lidar_period(s)?;
        }
        if let Some(m) = self.link_model {
            c.mpc.link_model = m;
        }
        if let Some(g) = self.goal_tolerance {
            c.goal_tolerance = positive_flag("--goal-tolerance", g, "m")?;
        }
        if let Some(t) = self.time_limit {
            c.time_limit = Some(positive_flag("--time-limit", t, "s")?);
        }
        for kv in &self.set {
            c.set_pair(kv)?;
        }
        c.validate()?;
        Ok(c)
    }
}

/// `--oracle` and its settings, for a single run and `validate`.
#[derive(Args, Clone, Debug)]
pub struct OracleFlags {
    /// Also ask the oracle whether the scene is solvable: an RRT-Connect in joint space over the
    /// true static obstacles (moving ones left out), every body --oracle-margin from obstacles,
    /// the ground and itself, from q_init to a posture at the target (and back). It labels the
    /// run; the controller never sees it.
    #[arg(long)]
    pub oracle: bool,
    /// With --oracle: what every body keeps from obstacles, the ground and the non-adjacent
    /// bodies [m], 0–0.1 [default: 0.01].
    #[arg(
        long,
        value_name = "M",
        requires = "oracle",
        allow_hyphen_values = true
    )]
    pub oracle_margin: Option<f64>,
    /// With --oracle: the search's iterations, 1–1000000 [default: 20000].
    #[arg(
        long,
        value_name = "N",
        requires = "oracle",
        allow_negative_numbers = true
    )]
    pub oracle_iterations: Option<usize>,
}

impl OracleFlags {
    /// The oracle asked for (None without --oracle).
    pub fn oracle(&self) -> Result<Option<Oracle>> {
        if !self.oracle {
            return Ok(None);
        }
        let mut p = OracleParams::default();
        if let Some(m) = self.oracle_margin {
            if !(m.is_finite() && (0.0..=0.1).contains(&m)) {
                return Err(Error::invalid(
                    "--oracle-margin",
                    format!("{m} must be in [0, 0.1] m"),
                ));
            }
            p.margin_m = m;
        }
        if let Some(n) = self.oracle_iterations {
            if !(1..=1_000_000).contains(&n) {
                return Err(Error::invalid(
                    "--oracle-iterations",
                    format!("{n} must be in 1..=1000000"),
                ));
            }
            p.iterations = n;
        }
        Oracle::new(p).map(Some)
    }
}

/// The value `v` of `flag`, which must be a positive finite number of `unit`.
fn positive_flag(flag: &str, v: f64, unit: &str) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(Error::invalid(
            flag,
            format!("{v} must be a positive number [{unit}]"),
        ))
    }
}

/// `--lidar-period`: `step` (0: every control step) or a non-negative number of seconds.
fn parse_lidar_period(s: &str) -> Result<f64> {
    match s {
        "step" => Ok(0.0),
        s => match s.parse::<f64>() {
            Ok(p) if p.is_finite() && p >= 0.0 => Ok(p),
            _ => Err(Error::invalid(
                "--lidar-period",
                format!("'{s}' is not a positive number of seconds or 'step'"),
            )),
        },
    }
}

/// `twin --scenario NAME|FILE …`
#[derive(Args, Clone, Debug)]
pub struct RunArgs {
    /// Built-in scenario (see `twin scenarios`) or a scenario TOML file.
    #[arg(long, value_name = "NAME|FILE")]
    pub scenario: Option<String>,
    /// Seed of the random obstacles (default: the scenario's own).
    #[arg(long, allow_negative_numbers = true)]
    pub seed: Option<u64>,
    /// Write rendered PNG frames into DIR (frame_00000.png, …, and final.png of the whole run).
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    /// With --frames: also write DIR/run.gif, the step frames as an animated GIF (at most 640
    /// px wide, one frame every --frame-every control steps, in real time), each captioned with
    /// its time, segment and true clearance (at that step, and the minimum so far).
    #[arg(long, requires = "frames")]
    pub animate: bool,
    /// Control steps between two frames of --frames.
    #[arg(long, value_name = "N", allow_negative_numbers = true, default_value_t = twin::render::frames::DEFAULT_EVERY)]
    pub frame_every: usize,
    /// Frames of --frames also draw the world model: its occupied cells (violet cubes) and the
    /// boundary of unknown space near the arm (translucent teal). Needs the world model
    /// (`--set map.enabled=true`; off by default and with `--preset thesis`).
    #[arg(long)]
    pub frame_map: bool,
    /// Frame size in pixels, WIDTHxHEIGHT.
    #[arg(
        long,
        value_name = "WxH",
        allow_hyphen_values = true,
        default_value = "1280x720"
    )]
    pub size: String,
    /// Camera of the frames: iso, top, side, or an eye EX,EY,EZ[:TX,TY,TZ] looking at a target [m].
    #[arg(
        long,
        value_name = "VIEW",
        default_value = "iso",
        allow_hyphen_values = true,
        value_parser = parse_camera
    )]
    pub camera: CameraSpec,
    /// Output folder for summary.json and trajectory.csv (default: the frames folder, or out/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON only.
    #[arg(long)]
    pub json: bool,
    /// Write the QP of every MPC step as DIR/qp_KKKKK.json (H, c, A, b, bounds, the applied
    /// solution and the solver's time; README "QP export").
    #[arg(long, value_name = "DIR")]
    pub export_qp: Option<PathBuf>,
    /// With --export-qp: only every K-th control step.
    #[arg(
        long,
        value_name = "K",
        allow_negative_numbers = true,
        default_value_t = 1
    )]
    pub export_qp_every: usize,
    /// With --export-qp: at most N files (20–60 kB each at M = 5).
    #[arg(
        long,
        value_name = "N",
        allow_negative_numbers = true,
        default_value_t = 1000
    )]
    pub export_qp_max: usize,
    /// Also record the run as an MCAP file for Foxglove: link frames, arm and obstacle shapes,
    /// LiDAR returns, polytopes, plans, the path, clearances and joints (docs/reference.md).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    #[command(flatten)]
    pub oracle: OracleFlags,
    #[command(flatten)]
    pub flags: RunFlags,
}

/// A progress bar of `total` steps on stderr, labelled `what`.
fn bar(total: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(Some(total), indicatif::ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template(&format!("{what} {{bar:40}} {{pos}}/{{len}} {{msg}}"))
    {
        pb.set_style(style);
    }
    pb
}

/// Runs one scenario; returns the exit status (0 success, 1 task failed).
pub fn run_scenario(args: &RunArgs) -> Result<u8> {
    let name = args.scenario.as_deref().ok_or_else(|| {
        Error::invalid(
            "arguments",
            "give --scenario NAME|FILE or a subcommand (see --help)",
        )
    })?;
    let scenario = Scenario::resolve(name)?;
    let config = args.flags.config()?;
    let oracle = args.oracle.oracle()?;
    let verdict = oracle
        .as_ref()
        .map(|o| o.solvable(&scenario, args.seed))
        .transpose()?;
    let out = args
        .out
        .clone()
        .or_else(|| args.frames.clone())
        .unwrap_or_else(|| PathBuf::from("out"));
    // The frame flags and the adapter are checked before any folder is created; then every
    // output folder is created and proved writable before the run, so that a bad one fails at
    // once.
    let mut recorder = match frame_options(args, &config)? {
        Some(options) => Some(FrameRecorder::start(options)?),
        None => None,
    };
    let mut exporter = match &args.export_qp {
        Some(dir) => Some(QpExporter::new(
            dir,
            args.export_qp_every,
            args.export_qp_max,
        )?),
        None => None,
    };
    let mut mcap = args
        .record
        .as_deref()
        .map(McapRecorder::start)
        .transpose()?;
    prepare_output_dir(&out)?;
    let pb = bar(
        (config.time_limit.unwrap_or(scenario.time_limit) / config.mpc.ts).ceil() as u64,
        &scenario.name,
    );
    let mut export_err: Option<Error> = None;
    let mut result = run(&scenario, args.seed, &config, &mut |v| {
        if v.k % 25 == 0 {
            pb.set_position(v.k as u64);
        }
        if let (Some(ex), Some(m)) = (exporter.as_mut(), v.mpc.as_ref()) {
            // The QP was posed at the measurement of step k (time t − T_s).
            if let Err(e) = ex.record(v.k, v.t - config.mpc.ts, m) {
                export_err = Some(e);
                return false;
            }
        }
        let recorded = mcap.as_mut().is_none_or(|r| r.observe(v));
        recorder.as_mut().is_none_or(|r| r.observe(v)) && recorded
    })?;
    pb.finish_and_clear();
    if let Some(e) = export_err {
        return Err(e);
    }
    result.summary.solvable = verdict.as_ref().map(|v| v.solvable);
    let recording = mcap.map(|r| r.finish(&result)).transpose()?;
    write_result(&out, &result)?;
    let frames = match recorder {
        Some(r) => {
            let dir = r.dir().to_path_buf();
            Some((r.finish(&result)?, dir))
        }
        None => None,
    };
    if let Some((stats, dir)) = &frames {
        eprintln!(
            "frames: {} PNGs in {} ({}; render {:.1} s, encode {:.1} s, on a worker thread)",
            stats.frames,
            dir.display(),
            stats.adapter,
            stats.render_s,
            stats.encode_s
        );
        if let Some(g) = &stats.gif {
            eprintln!("{}", g.line());
        }
    }
    if let (Some(s), Some(file)) = (&recording, &args.record) {
        eprintln!(
            "record: {} messages on {} topics in {} ({:.2} MB)",
            s.total(),
            s.messages.len(),
            file.display(),
            s.bytes as f64 / 1e6
        );
    }
    let said = oracle.as_ref().zip(verdict.as_ref());
    print_run(args, &out, &result, exporter.as_ref(), said)?;
    Ok(if result.summary.success { 0 } else { 1 })
}

/// What `--frames` asks for (None without it). The frame flags are checked whether or not
/// --frames is given; the recorder (its folder and adapter) is started from them before the
/// run, so a bad folder or a machine without an adapter fails at once.
fn frame_options(args: &RunArgs, config: &RunConfig) -> Result<Option<FrameOptions>> {
    let (width, height) = parse_size(&args.size)?;
    if args.frame_every == 0 {
        return Err(Error::invalid("--frame-every", "0 must be at least 1"));
    }
    if args.frame_map && !config.map.enabled {
        return Err(Error::invalid(
            "--frame-map",
            "the world model is off (map.enabled = false, as with --preset thesis): add --set map.enabled=true",
        ));
    }
    Ok(args.frames.as_ref().map(|dir| FrameOptions {
        dir: dir.clone(),
        every: args.frame_every,
        width,
        height,
        camera: args.camera.clone(),
        map: args.frame_map,
        animate: args.animate,
    }))
}

/// The summary on stdout: JSON alone with --json, else the text and what was written.
fn print_run(
    args: &RunArgs,
    out: &Path,
    result: &RunResult,
    exporter: Option<&QpExporter>,
    oracle: Option<(&Oracle, &Verdict)>,
) -> Result<()> {
    if args.json {
        outln!(
            "{}",
            serde_json::to_string(&result.summary).map_err(|e| Error::serialize("summary", e))?
        );
    } else {
        out!("{}", result.summary.text());
        if let Some((o, v)) = oracle {
            outln!("  oracle: {}", v.detail(o.params()));
        }
        outln!(
            "  wrote {}, {} and {}",
            out.join("summary.json").display(),
            out.join("trajectory.csv").display(),
            out.join("distances.csv").display()
        );
        if let (Some(ex), Some(dir)) = (exporter, &args.export_qp) {
            outln!("  wrote {} QPs into {}", ex.written(), dir.display());
        }
    }
    Ok(())
}

/// `twin validate`: a batch (`--scenario … --seeds …`), or `twin validate merge`. Clap's
/// subcommand of `validate` (no flag of the batch may come with it), so `merge` is never read as
/// a value: `--scenario merge` still names a scenario.
#[derive(Args, Clone, Debug)]
#[command(
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true,
    disable_help_subcommand = true
)]
pub struct ValidateCmd {
    /// `merge`, or none for a batch.
    #[command(subcommand)]
    pub command: Option<ValidateSub>,
    /// The batch's flags.
    #[command(flatten)]
    pub batch: ValidateArgs,
}

/// The subcommands of `twin validate`.
#[derive(clap::Subcommand, Clone, Debug)]
pub enum ValidateSub {
    /// Merge the JSON reports of shards (`twin validate --shard … --json`) into the totals of
    /// the whole run; refuses overlapping or missing seeds and different scenarios or settings.
    Merge(MergeArgs),
}

/// `twin validate merge A.json B.json …`
#[derive(Args, Clone, Debug)]
pub struct MergeArgs {
    /// The reports, each what `twin validate --json` printed.
    #[arg(value_name = "REPORT.json", required = true)]
    pub reports: Vec<PathBuf>,
    /// Print the merged report as JSON only (the shape of `twin validate --json`).
    #[arg(long)]
    pub json: bool,
}

/// `twin validate --scenario … --seeds …`.
#[derive(Args, Clone, Debug)]
pub struct ValidateArgs {
    /// Built-in scenario or a scenario TOML file.
    #[arg(long, value_name = "NAME|FILE", required = true)]
    pub scenario: Option<String>,
    /// Seed range A..B (B exclusive).
    #[arg(long, value_name = "A..B", allow_hyphen_values = true, required = true)]
    pub seeds: Option<String>,
    /// Parallel runs (default: the number of cores).
    #[arg(long, allow_negative_numbers = true)]
    pub jobs: Option<usize>,
    /// Run only shard I of N of the seed range (1-based), for a cluster's job array; `auto`
    /// reads I and N from a Slurm array task or a Kubernetes Indexed Job (docs/cluster.md).
    #[arg(long, value_name = "I/N|auto", allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// With --shard auto in a Kubernetes Indexed Job: the number of shards (the Job's
    /// completions; default: $TWIN_SHARD_COUNT). Under Slurm it must match the array's count.
    #[arg(
        long,
        value_name = "N",
        allow_negative_numbers = true,
        requires = "shard"
    )]
    pub shard_count: Option<u64>,
    /// Print JSON only.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub oracle: OracleFlags,
    #[command(flatten)]
    pub flags: RunFlags,
}

/// Runs `twin validate` or `twin validate merge`; returns the exit status (0 every seed
/// succeeded, 1 some failed).
pub fn run_validate_cmd(cmd: &ValidateCmd) -> Result<u8> {
    match &cmd.command {
        Some(ValidateSub::Merge(m)) => run_merge(m),
        None => run_validate(&cmd.batch),
    }
}

/// Runs `twin validate merge`.
fn run_merge(args: &MergeArgs) -> Result<u8> {
    let inputs = args
        .reports
        .iter()
        .map(|p| read_report(p))
        .collect::<Result<Vec<_>>>()?;
    let rep = merge(&inputs)?;
    if args.json {
        outln!(
            "{}",
            serde_json::to_string(&rep).map_err(|e| Error::serialize("report", e))?
        );
    } else {
        outln!("merged {} reports (wall time: their sum)", inputs.len());
        out!("{}", rep.table());
    }
    Ok(if rep.failures.is_empty() { 0 } else { 1 })
}

/// Runs `twin validate`; returns the exit status (0 every seed succeeded, 1 some failed).
pub fn run_validate(args: &ValidateArgs) -> Result<u8> {
    let need = |v: &Option<String>, flag: &str| {
        v.clone()
            .ok_or_else(|| Error::invalid("arguments", format!("give {flag}")))
    };
    let scenario = Scenario::resolve(&need(&args.scenario, "--scenario")?)?;
    let config = args.flags.config()?;
    let mut seeds = parse_seeds(&need(&args.seeds, "--seeds")?)?;
    let mut shard_info = None;
    if let Some(s) = &args.shard {
        let (index, count) = resolve_shard(s, args.shard_count, &|k| std::env::var(k).ok())?;
        shard_info = Some(ShardInfo {
            index,
            count,
            of: [seeds.start, seeds.end],
        });
        seeds = shard(seeds, (index, count));
    }
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        return Err(Error::invalid("--jobs", "0 must be at least 1"));
    }
    let pb = bar(
        seeds.end - seeds.start,
        &format!("validate {}", scenario.name),
    );
    let oracle = args.oracle.oracle()?;
    let mut rep = validate_with(&scenario, seeds, &config, jobs, oracle.as_ref(), &|d, _| {
        pb.set_position(d as u64)
    })?;
    rep.shard = shard_info;
    pb.finish_and_clear();
    if args.json {
        outln!(
            "{}",
            serde_json::to_string(&rep).map_err(|e| Error::serialize("report", e))?
        );
    } else {
        out!("{}", rep.table());
    }
    Ok(if rep.failures.is_empty() { 0 } else { 1 })
}
