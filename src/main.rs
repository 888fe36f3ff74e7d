//! `twin`: the command line of the MyCobot280 digital twin (docs/reference.md). It parses, calls
//! the library, prints a short summary (or JSON with `--json`) and maps errors to exit codes:
//! 0 success, 1 task failed, 2 bad input, 3 a failure that is not the input's fault (writing
//! output, a render failing mid-run, an internal error; the table: `twin::error`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use twin::robot::{urdf, Chain, JointVector, Workspace};
use twin::world::Scenario;

#[derive(Parser)]
#[command(
    name = "twin",
    version,
    about = "MyCobot280 digital twin: LiDAR, convex free-space planner, IK-MPC"
)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: run_cli::RunArgs,
}

/// `println!` for the program's output: a reader that went away (a closed pipe: `twin … | head`)
/// ends the program quietly with status 0, as Unix tools do, instead of the panic `println!`
/// gives; any other write error is exit 3 with one line on stderr.
macro_rules! outln {
    ($($t:tt)*) => { $crate::emit(format_args!($($t)*), true) };
}

/// `print!` with [`outln!`]'s handling of a closed pipe.
macro_rules! out {
    ($($t:tt)*) => { $crate::emit(format_args!($($t)*), false) };
}

/// Writes `args` (and a newline) to stdout, see [`outln!`].
fn emit(args: std::fmt::Arguments, newline: bool) {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    let r = o
        .write_fmt(args)
        .and_then(|_| if newline { o.write_all(b"\n") } else { Ok(()) })
        .and_then(|_| o.flush());
    if let Err(e) = r {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: writing to stdout: {e}");
        std::process::exit(3);
    }
}

mod run_cli;

#[derive(Subcommand)]
enum Command {
    /// Many seeded runs of one scenario in parallel (no rendering): a table, or JSON; `validate
    /// merge` joins the JSON reports of shards.
    Validate(Box<run_cli::ValidateCmd>),
    /// End-effector position and ZYZ angles for a joint configuration [rad].
    Fk {
        /// URDF file to use instead of the built-in MyCobot280 (its last frame after its six
        /// revolute joints is the end effector).
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// Print JSON only: {"position":[x,y,z],"zyz":[phi,theta,psi]}.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        q: Joints,
    },
    /// List the built-in scenarios (one line each; --json for the full description).
    Scenarios {
        /// Instead of listing, load and validate this scenario (built-in name or TOML file),
        /// draw its random obstacles and describe the scene; a bad file exits with status 2.
        #[arg(long, value_name = "NAME|FILE")]
        check: Option<String>,
        /// Seed of the random obstacles for --check (default: the scenario's own).
        #[arg(long, allow_negative_numbers = true)]
        seed: Option<u64>,
        /// Print JSON only: {"scenarios": [{"name", "description", "q_init", "p_init", "target", …}]};
        /// with --check, every resolved obstacle's shapes, sizes, poses and motion, and the ground.
        #[arg(long)]
        json: bool,
        /// With --check: write the resolved scene to FILE, as URDF (FILE.urdf: the obstacles and
        /// the ground) or MJCF (FILE.xml: with the arm, for MuJoCo); poses at t = 0.
        #[arg(long, value_name = "FILE", requires = "check")]
        export_scene: Option<PathBuf>,
    },
    /// Print every run setting with its default as TOML (the keys `--set KEY=VALUE` takes).
    Config {
        /// Print this preset's settings instead of the defaults: `default` or `thesis`.
        #[arg(long, value_enum, value_name = "NAME")]
        preset: Option<twin::sim::Preset>,
    },
    /// Compute the feasible workspace W (Algorithm 2.2) and write it as JSON.
    Workspace {
        /// URDF file to use instead of the built-in MyCobot280.
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// Joint grid step [rad].
        #[arg(long, allow_hyphen_values = true, default_value_t = twin::robot::workspace::DEFAULT_WORKSPACE_STEP)]
        step: f64,
        /// Simplify the hull to the support vertices of this many directions (0 = keep all).
        #[arg(long, allow_negative_numbers = true, default_value_t = twin::robot::workspace::DEFAULT_WORKSPACE_DIRECTIONS)]
        directions: usize,
        /// Output file (the project's copy lives in assets/workspace.json).
        #[arg(long)]
        out: PathBuf,
    },
    /// Table 4.2 of the thesis reproduced on the ideal plant (the `arc` reference, docs/design.md):
    /// per-axis MSE and time per MPC step, beside the thesis' numbers.
    IkBench {
        /// Print JSON only: {"rows": [...]} (docs/reference.md).
        #[arg(long)]
        json: bool,
        /// Only this backend (active-set or clarabel).
        #[arg(long, value_enum)]
        solver: Option<twin::control::SolverKind>,
        /// Only this horizon (1, 5 or 10 have thesis numbers; any M ≥ 1 runs).
        #[arg(long, allow_negative_numbers = true)]
        horizon: Option<usize>,
    },
    /// The performance figures: median, unit, goal and a baseline per kernel (docs/reference.md).
    Bench {
        /// Print JSON only: {"figures": [{"name", "median", "unit", "goal", "baseline"}]}.
        #[arg(long)]
        json: bool,
        /// A few repetitions and a 1 s run only: every figure, rough numbers (for tests).
        #[arg(long)]
        quick: bool,
        /// How the cost grows instead: MPC step, LiDAR scan, map update and polytope against
        /// their input's size, each with the fitted b of cost ≈ a·n^b. JSON: {"scaling": [{"name",
        /// "x_name", "points": [{"x", "median_us"}], "exponent"}]}.
        #[arg(long)]
        scaling: bool,
    },
    /// Re-solve the QPs a run exported (`--export-qp DIR`) with the project's solver, cold and
    /// warm: median and p95 per solve, and each QP's times (docs/reference.md).
    QpBench {
        /// The folder of `qp_KKKKK.json` files.
        #[arg(value_name = "DIR")]
        dir: PathBuf,
        /// Solves per QP and start (the median is kept).
        #[arg(long, default_value_t = 21)]
        reps: usize,
        /// Print JSON only: {"qps", "cold": {"median_us", "p95_us"}, "warm": {…}, "per_qp": […]}.
        #[arg(long)]
        json: bool,
    },
    /// Every experiment of the thesis' Chapter 4 and Appendix A, written as DIR/report.md: each
    /// thesis table (4.1–4.7, A.1, A.2) beside our measured values, with the figures.
    Reproduce {
        /// The report's folder (report.md, reproduce.json, runs/NAME/ with figures).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Every run cut at 3 s, 2 seeds, ik-bench at M = 5: the whole report in seconds, with
        /// numbers that are not the experiments' (for tests).
        #[arg(long)]
        quick: bool,
        /// Seeds swept per scenario with random obstacles [default: 30, or 2 with --quick].
        #[arg(long, value_name = "N", allow_negative_numbers = true)]
        seeds: Option<u64>,
        /// Parallel runs of the sweeps (default: the number of cores).
        #[arg(long, allow_negative_numbers = true)]
        jobs: Option<usize>,
        /// Skip the renders of each run's initial and final state (they need a graphics
        /// adapter; without one the report says so and goes on).
        #[arg(long)]
        no_render: bool,
        /// Print JSON only: {"report", "wall_time_s", "tables", "figures", "runs"}.
        #[arg(long)]
        json: bool,
    },
    /// PNG figures of a finished run in DIR (its summary.json, trajectory.csv and
    /// distances.csv): tracking, joints with limits, distances, self-collision, MPC timings.
    Report {
        /// The run's output folder (what `twin --scenario … --out DIR` wrote); figures go there.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Print JSON only: {"figures": [{"path", "width", "height"}]}.
        #[arg(long)]
        json: bool,
    },
}

/// The six joint values of `twin fk` [rad], each its own positional argument that takes a
/// leading hyphen (`-1`, `-inf`), so that a value is never read as a flag and a bad one is
/// named Q1 … Q6.
#[derive(clap::Args)]
struct Joints {
    /// Joint 1 [rad].
    #[arg(value_name = "Q1", allow_hyphen_values = true)]
    q1: f64,
    /// Joint 2 [rad].
    #[arg(value_name = "Q2", allow_hyphen_values = true)]
    q2: f64,
    /// Joint 3 [rad].
    #[arg(value_name = "Q3", allow_hyphen_values = true)]
    q3: f64,
    /// Joint 4 [rad].
    #[arg(value_name = "Q4", allow_hyphen_values = true)]
    q4: f64,
    /// Joint 5 [rad].
    #[arg(value_name = "Q5", allow_hyphen_values = true)]
    q5: f64,
    /// Joint 6 [rad].
    #[arg(value_name = "Q6", allow_hyphen_values = true)]
    q6: f64,
}

impl Joints {
    /// Q1 … Q6 in order.
    fn values(&self) -> [f64; 6] {
        [self.q1, self.q2, self.q3, self.q4, self.q5, self.q6]
    }
}

/// The chain of `--urdf FILE`, or the built-in MyCobot280.
fn load_chain(path: &Option<PathBuf>) -> twin::Result<Chain> {
    match path {
        Some(p) => urdf::load_file(p),
        None => Ok(Chain::mycobot280()),
    }
}

/// The JSON description of a scenario (`twin scenarios --json`).
fn scenario_json(s: &Scenario) -> serde_json::Value {
    serde_json::json!({
        "name": s.name,
        "description": s.description,
        "file": format!("scenarios/{}.toml", s.name),
        "q_init": s.q_init.as_slice(),
        "p_init": s.p_init.as_slice(),
        "target": s.target.as_slice(),
        "task": s.task.as_str(),
        "ground_z": s.ground_z,
        "time_limit_s": s.time_limit,
        "seed": s.default_seed,
        "obstacles": s.obstacles.iter().map(|o| o.name.clone()).collect::<Vec<_>>(),
        "moving_obstacles": s.obstacles.iter().filter(|o| o.is_moving()).count(),
        "random_obstacles": s.random_count(),
    })
}

/// Runs the command; returns the exit status of a task (0 success, 1 failed).
fn run(cli: Cli) -> twin::Result<u8> {
    let Some(command) = cli.command else {
        return run_cli::run_scenario(&cli.run);
    };
    match command {
        Command::Validate(args) => return run_cli::run_validate_cmd(&args),
        Command::Config { preset } => config(preset)?,
        Command::Bench {
            json,
            quick,
            scaling,
        } => bench(json, quick, scaling)?,
        Command::Report { out, json } => report(&out, json)?,
        Command::QpBench { dir, reps, json } => {
            let r = twin::bench::qp_files::qp_bench(&dir, reps)?;
            print_report(json, "qp-bench", &r, || r.table())?
        }
        Command::Reproduce {
            out,
            quick,
            seeds,
            jobs,
            no_render,
            json,
        } => reproduce(
            twin::reproduce::Options {
                out,
                quick,
                seeds,
                jobs,
                render: !no_render,
            },
            json,
        )?,
        Command::Fk { urdf, json, q } => fk(&urdf, json, &q.values())?,
        Command::Scenarios {
            check: Some(name),
            seed,
            json,
            export_scene,
        } => check_scenario(&name, seed, json, export_scene.as_deref())?,
        Command::Scenarios { json, .. } => list_scenarios(json),
        Command::Workspace {
            urdf,
            step,
            directions,
            out,
        } => workspace(&urdf, step, directions, &out)?,
        Command::IkBench {
            json,
            solver,
            horizon,
        } => ik_bench(json, solver, horizon)?,
    }
    Ok(0)
}

/// `twin config [--preset NAME]`.
fn config(preset: Option<twin::sim::Preset>) -> twin::Result<()> {
    let c = twin::sim::RunConfig::preset(preset.unwrap_or_default());
    let text = toml::to_string_pretty(&c).map_err(|e| twin::Error::serialize("config", e))?;
    out!("{text}");
    Ok(())
}

/// `twin bench` (`--scaling`: the scaling series instead of the figures).
fn bench(json: bool, quick: bool, scaling: bool) -> twin::Result<()> {
    let options = twin::bench::BenchOptions { quick };
    if scaling {
        let report = twin::bench::scaling::run_scaling(&options)?;
        return print_report(json, "bench --scaling", &report, || report.table());
    }
    let report = twin::bench::run_all(&options)?;
    print_report(json, "bench", &report, || report.table())
}

/// `--json`: `value` as one line of JSON; otherwise the `table` text.
fn print_report<T: serde::Serialize>(
    json: bool,
    what: &str,
    value: &T,
    table: impl FnOnce() -> String,
) -> twin::Result<()> {
    if json {
        let text = serde_json::to_string(value).map_err(|e| twin::Error::serialize(what, e))?;
        outln!("{text}");
    } else {
        out!("{}", table());
    }
    Ok(())
}

/// `twin report --out DIR`. An existing DIR is proved writable before the figures are drawn.
fn report(out: &Path, json: bool) -> twin::Result<()> {
    if out.is_dir() {
        twin::sim::record::prepare_output_dir(out)?;
    }
    let written = twin::report::report(out)?;
    if json {
        let figs: Vec<_> = written
            .iter()
            .map(|w| {
                serde_json::json!({
                    "path": w.path.display().to_string(),
                    "width": w.size.0,
                    "height": w.size.1,
                })
            })
            .collect();
        outln!("{}", serde_json::json!({ "figures": figs }));
    } else {
        for w in &written {
            outln!("wrote {} ({}×{})", w.path.display(), w.size.0, w.size.1);
        }
    }
    Ok(())
}

/// `twin reproduce --out DIR` (the work: `twin::reproduce`).
fn reproduce(options: twin::reproduce::Options, json: bool) -> twin::Result<()> {
    let o = twin::reproduce::reproduce(&options, &|line| eprintln!("reproduce: {line}"))?;
    if json {
        let v = serde_json::json!({
            "report": o.report.display().to_string(),
            "wall_time_s": o.wall_time_s,
            "tables": o.tables,
            "figures": o.figures.len(),
            "runs": o.sweeps.len() + o.representative.len(),
        });
        outln!("{v}");
    } else {
        outln!(
            "wrote {} ({} thesis tables beside ours, {} figures, {} runs) in {:.1} s",
            o.report.display(),
            o.tables.len(),
            o.figures.len(),
            o.sweeps.len() + o.representative.len(),
            o.wall_time_s
        );
    }
    Ok(())
}

/// `twin fk Q1 … Q6`. A bad joint value is named by its argument, e.g. `Q3 (joint 3, NAME)`.
fn fk(urdf: &Option<PathBuf>, json: bool, q: &[f64]) -> twin::Result<()> {
    let chain = load_chain(urdf)?;
    chain.check_configuration(q).map_err(|e| match e {
        twin::Error::JointValue {
            joint,
            name,
            message,
        } => twin::Error::invalid(format!("Q{joint} (joint {joint}, {name})"), message),
        e => e,
    })?;
    let fk = chain.fk(&JointVector::from_column_slice(q));
    let p = fk.ee_position();
    let a = fk.ee_zyz();
    if json {
        let v = serde_json::json!({"position": [p.x, p.y, p.z], "zyz": [a.x, a.y, a.z]});
        outln!("{v}");
    } else {
        outln!("end effector ({}, frame '{}')", chain.name, chain.ee_link);
        outln!(
            "  position [m]   x {:+.6}  y {:+.6}  z {:+.6}",
            p.x,
            p.y,
            p.z
        );
        outln!(
            "  ZYZ [rad]    phi {:+.6} theta {:+.6} psi {:+.6}",
            a.x,
            a.y,
            a.z
        );
    }
    Ok(())
}

/// `twin scenarios --check NAME|FILE [--export-scene FILE]`.
fn check_scenario(
    name: &str,
    seed: Option<u64>,
    json: bool,
    export: Option<&Path>,
) -> twin::Result<()> {
    use twin::world::export;
    let scenario = Scenario::resolve(name)?;
    let world = scenario.instantiate(seed)?;
    let wrote = match export {
        Some(path) => {
            let format = export::export_scene(&world, &Chain::mycobot280(), path)?;
            let shown = twin::error::plain(&path.display().to_string());
            Some(format!("wrote {shown} ({})", format.name()))
        }
        None => None,
    };
    if json {
        let mut v = scenario_json(&scenario);
        v["file"] = serde_json::json!(scenario.source);
        v["seed"] = serde_json::json!(world.seed);
        v["obstacles"] = serde_json::json!(world
            .obstacles
            .iter()
            .map(export::obstacle_json)
            .collect::<Vec<_>>());
        v["ground"] = export::ground_json(&world);
        outln!("{v}");
        if let Some(w) = &wrote {
            eprintln!("{w}");
        }
    } else {
        outln!(
            "{}: valid ({}), seed {}, {} obstacles",
            scenario.name,
            scenario.source,
            world.seed,
            world.obstacles.len()
        );
        for o in &world.obstacles {
            let p = o.pose.translation.vector;
            outln!(
                "  {:<10} at ({:+.4}, {:+.4}, {:+.4}) m, {} part(s){}",
                o.name,
                p.x,
                p.y,
                p.z,
                o.parts.len(),
                if o.is_moving() { ", moving" } else { "" }
            );
        }
        if let Some(w) = &wrote {
            outln!("{w}");
        }
    }
    Ok(())
}

/// `twin scenarios`.
fn list_scenarios(json: bool) {
    let list: Vec<Scenario> = Scenario::builtin_names()
        .into_iter()
        .filter_map(Scenario::builtin)
        .collect();
    if json {
        let items: Vec<_> = list.iter().map(scenario_json).collect();
        outln!("{}", serde_json::json!({ "scenarios": items }));
    } else {
        for s in &list {
            outln!(
                "{:<10} {} ({} fixed + {} random obstacles)",
                s.name,
                s.description,
                s.obstacles.len(),
                s.random_count()
            );
        }
    }
}

/// `twin workspace --out FILE`. The flags and FILE's folder are checked before the sampling;
/// FILE is written atomically (a temporary file renamed into place).
fn workspace(urdf: &Option<PathBuf>, step: f64, directions: usize, out: &Path) -> twin::Result<()> {
    if (1..4).contains(&directions) {
        return Err(twin::Error::invalid(
            "--directions",
            format!("{directions} must be 0 (keep every vertex) or at least 4"),
        ));
    }
    let chain = load_chain(urdf)?;
    twin::sim::record::prepare_output_file(out)?;
    let t0 = std::time::Instant::now();
    let full = Workspace::sample(&chain, step).map_err(|e| match e {
        twin::Error::Invalid { what, message } if what == "workspace step" => {
            twin::Error::invalid("--step", message)
        }
        e => e,
    })?;
    let dt = t0.elapsed().as_secs_f64();
    eprintln!(
        "full hull: {} vertices, {} half-spaces",
        full.vertices.len(),
        full.normals.len()
    );
    let ws = if directions > 0 {
        full.simplified(directions)?
    } else {
        full
    };
    let text = serde_json::to_string(&ws).map_err(|e| twin::Error::serialize("workspace", e))?;
    twin::sim::record::write_file_atomic(out, text.as_bytes())?;
    eprintln!(
        "workspace: step {step} rad, {} configurations sampled in {dt:.2} s; {} vertices, {} half-spaces, inset {:.2} mm -> {}",
        ws.samples,
        ws.vertices.len(),
        ws.normals.len(),
        ws.max_inset_m * 1e3,
        out.display()
    );
    Ok(())
}

/// `twin ik-bench` (`--horizon 0` is refused by name).
fn ik_bench(
    json: bool,
    solver: Option<twin::control::SolverKind>,
    horizon: Option<usize>,
) -> twin::Result<()> {
    let solvers = match solver {
        Some(s) => vec![s],
        None => vec![
            twin::control::SolverKind::ActiveSet,
            twin::control::SolverKind::Clarabel,
        ],
    };
    let horizons = match horizon {
        Some(0) => return Err(twin::Error::invalid("horizon", "must be ≥ 1")),
        Some(m) => vec![m],
        None => vec![1, 5, 10],
    };
    let chain = Chain::mycobot280();
    let mut report = twin::control::ikbench::run_rows(&chain, &solvers, &horizons)?;
    // The physics plant at M = 5 (the twin under the same experiment).
    if horizons.contains(&5) {
        for &s in &solvers {
            report
                .rows
                .extend(twin::sim::ikbench_physics::physics_rows(&chain, 5, s)?);
        }
    }
    print_report(json, "ik-bench", &report, || report.table())
}

/// A command-line error of clap as one line, like every other error of `twin`: its first
/// paragraph (the message and, for a bad enum value, the possible values) and its tips (a
/// similar flag or subcommand), without the usage and the hint that follow.
fn one_line(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let mut parts: Vec<String> = Vec::new();
    for (i, para) in text.split("\n\n").enumerate() {
        let joined = para
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect::<Vec<_>>()
            .join(" ");
        if !joined.is_empty() && (i == 0 || joined.starts_with("tip:")) {
            parts.push(joined);
        }
    }
    parts.join("; ")
}

/// Parses the command line, runs it and maps the outcome to the exit status.
fn main() -> ExitCode {
    // Mesa's Vulkan device-select layer prints "XDG_RUNTIME_DIR is invalid" twice per instance on
    // a headless machine, and selects nothing the renderer needs: silence it. Set here, before
    // any thread starts, where changing the environment is safe.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none()
        && std::env::var_os("NODEVICE_SELECT").is_none()
    {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // --help and --version print to stdout and exit 0.
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            eprintln!("{}", one_line(&e));
            return ExitCode::from(2);
        }
    };
    match run(cli) {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            // Escaped whole: whatever part quotes the input (a path, a name), one line; an
            // f64 beyond 1e21 in scientific notation, not 300 digits.
            eprintln!(
                "error: {}",
                twin::error::plain(&twin::error::short_numbers(&e.to_string()))
            );
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
