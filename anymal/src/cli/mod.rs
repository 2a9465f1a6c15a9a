//! Subcommands of the `anymal` program.

mod bench;
mod run;

use anyhow::{bail, Context, Result};
use anymal::config::{Config, TaskKind};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// ANYmal C locomotion, self-righting, standing up and the behaviour selector over them, with
/// deep reinforcement learning, on the CPU.
#[derive(Debug, Parser)]
#[command(name = "anymal", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Train a policy with PPO (defaults are embedded; no file needed).
    #[command(
        after_help = "Ctrl-C (SIGINT), SIGTERM or SIGHUP: finishes the iteration under way, saves a \
checkpoint and exits with code 130; `--resume RUN_DIR` continues the run exactly where it \
stopped (also after a crash or SIGKILL, from the last checkpoint). Exit code 2: an error."
    )]
    Train(TrainArgs),
    /// Run a trained policy (a run, a file, or a shipped policy by --task) and optionally
    /// record a self-contained HTML replay.
    Play(PlayArgs),
    /// Evaluate a trained policy: tracking errors, falls, torque, power, cost of transport;
    /// success rate, times and failure modes for self-righting and stand-up; recovery,
    /// choices and height-estimate errors for the behaviour selector.
    Eval(EvalArgs),
    /// Measure simulation and environment steps per second.
    Bench(bench::BenchArgs),
    /// Plot a run's metrics (PNG files in RUN_DIR/plots).
    Plot(PlotArgs),
    /// Export a policy for a robot controller: its weights and observation normalization
    /// (safetensors) or an ONNX graph from raw observations to actions, with a JSON
    /// description (observation layout, action mapping, a reference pair; docs/export.md).
    Export(ExportArgs),
    /// Print the complete default configuration (valid TOML for `train --config`), each field
    /// with its doc comment, unit and range.
    Config(ConfigArgs),
}

/// Options of `config`.
#[derive(Debug, clap::Args)]
pub struct ConfigArgs {
    /// Task whose embedded defaults to print: locomotion, locomotion-rough, self-righting, stand-up or behavior-selector.
    #[arg(long)]
    pub task: Option<String>,
    /// Print the configuration reference of docs/config.md instead (every task's defaults,
    /// Markdown).
    #[arg(long, conflicts_with = "task")]
    pub markdown: bool,
}

/// Options of `train`.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Task to train, with its embedded defaults: locomotion, locomotion-rough, self-righting, stand-up or behavior-selector.
    #[arg(long)]
    pub task: Option<String>,
    /// TOML file overriding any configuration field (unknown fields are rejected).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Number of robots simulated in parallel.
    #[arg(long, value_name = "N")]
    pub envs: Option<usize>,
    /// Training iterations.
    #[arg(long, value_name = "N")]
    pub iterations: Option<u64>,
    /// Random seed (networks, resets, commands, noise).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Continue the run in RUN_DIR from its newest intact checkpoint (same configuration; its
    /// logs are cut back to the checkpoint's iteration).
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["task", "config", "envs", "seed", "run_dir"])]
    pub resume: Option<PathBuf>,
    /// Where to write the run (default: runs/<task>-<date>-<time>); must not exist yet.
    #[arg(long, value_name = "DIR")]
    pub run_dir: Option<PathBuf>,
    /// Steps per robot per iteration.
    #[arg(long, value_name = "N")]
    pub steps_per_env: Option<usize>,
    /// Evaluate every N iterations (0: never).
    #[arg(long, value_name = "N")]
    pub eval_every: Option<u64>,
    /// Threads for simulation, inference and the update (default: all cores, shared out
    /// among the ranks of an MPI run on one machine).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// No progress bar or progress lines (tables, evaluations and messages still print).
    #[arg(long)]
    pub quiet: bool,
    /// When standard output is not a terminal (a file, `tee`, `nohup`, CI): print one progress
    /// line every N iterations (0: none); a terminal shows a live bar instead.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub log_every: u64,
    /// Write an HTML replay of the current deterministic policy every N iterations
    /// (RUN_DIR/replays/iter_NNNNNN.html and RUN_DIR/replays/latest.html; 0: never).
    #[arg(long, value_name = "N", default_value_t = 200)]
    pub record_every: u64,
    /// Self-righting: start PPO from a random network instead of the cloned roll teacher
    /// (sets self_righting.teacher.enabled = false, train.actor_warmup_iterations = 0,
    /// train.freeze_obs_norm = false and, without --iterations, 100 iterations).
    #[arg(long)]
    pub no_teacher: bool,
}

/// Options of `play`.
#[derive(Debug, clap::Args)]
pub struct PlayArgs {
    /// A run directory or a checkpoint / exported policy file (default: the shipped policy of
    /// --task, from the repository's policies/).
    pub source: Option<PathBuf>,
    /// Task of the shipped policy to play when no source is given (locomotion,
    /// locomotion-rough, self-righting, stand-up, behavior-selector); with a source, checked against the
    /// source's task.
    #[arg(long, value_name = "TASK")]
    pub task: Option<String>,
    /// TOML file overriding the run's configuration for playing (e.g. a terrain field of
    /// stairs only for a rough-terrain policy; unknown fields are rejected).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Self-righting and the behaviour selector: how the robot falls (random, back or side).
    #[arg(long, value_name = "random|back|side")]
    pub fall: Option<String>,
    /// Push the robot at TIME seconds: its velocity changes by (VX, VY) m/s in its heading
    /// frame (x forward, y left), an impulse of its mass (52 kg) times that. The behaviour
    /// selector then starts standing instead of fallen, e.g. `--push 1.5,0,4` pushes a
    /// walking robot over to its left.
    #[arg(long, value_name = "TIME,VX,VY", allow_hyphen_values = true)]
    pub push: Option<String>,
    /// Fixed velocity command `vx,vy,yaw` (default: sampled as in training).
    #[arg(long, value_name = "VX,VY,YAW", allow_hyphen_values = true)]
    pub command: Option<String>,
    /// Write an HTML replay to FILE.html.
    #[arg(long, value_name = "FILE.html")]
    pub record: Option<PathBuf>,
    /// Seconds to simulate.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Seed of the initial state and commands.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
}

/// Options of `eval`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// A run directory or a checkpoint / exported policy file (default: the shipped policy of
    /// --task, from the repository's policies/).
    pub source: Option<PathBuf>,
    /// Task of the shipped policy to evaluate when no source is given (locomotion,
    /// locomotion-rough, self-righting, stand-up, behavior-selector); with a source, checked against the
    /// source's task.
    #[arg(long, value_name = "TASK")]
    pub task: Option<String>,
    /// Number of episodes.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Episode length (s).
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
    /// Fixed velocity command `vx,vy,yaw` for every episode (default: sampled).
    #[arg(long, value_name = "VX,VY,YAW", allow_hyphen_values = true)]
    pub command: Option<String>,
    /// Where to write the JSON report (default: RUN_DIR/eval.json; eval-NAME.json in the
    /// working directory for a shipped policy, by `--task` or by its file).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Seed of the episodes.
    #[arg(long, default_value_t = 2024)]
    pub seed: u64,
    /// TOML file overriding the run's configuration for the evaluation (e.g. commands).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Evaluate under another drive model, with its default parameters (pd, series_elastic,
    /// anydrive-lstm) instead of the one the policy was trained with.
    #[arg(long, value_name = "MODEL")]
    pub actuator: Option<String>,
}

/// Options of `plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// The run directory (with metrics.csv).
    pub run_dir: PathBuf,
    /// Output directory (default: RUN_DIR/plots).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Options of `export`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// A run directory or a checkpoint file.
    pub source: PathBuf,
    /// Output file (default: RUN_DIR/export/policy.safetensors, or policy.onnx); a `.json`
    /// description is written next to it.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// File format: `safetensors` (weights and normalization, rl's policy format) or `onnx`
    /// (opset 13: raw observation to deterministic action, normalization included).
    #[arg(long, value_enum, default_value_t = ExportFormat::Safetensors)]
    pub format: ExportFormat,
}

/// The file formats of `export`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// rl's policy file (`rl-policy-1`).
    Safetensors,
    /// An ONNX model (`rl-policy-onnx-1`).
    Onnx,
}

/// Parses `vx,vy,yaw`.
pub fn parse_command(s: &str) -> Result<[f64; 3]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("--command: expected three numbers `vx,vy,yaw`, got `{s}`");
    }
    let mut c = [0.0; 3];
    for (k, p) in parts.iter().enumerate() {
        c[k] = p
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .with_context(|| format!("--command: `{p}` is not a finite number"))?;
    }
    Ok(c)
}

/// Parses a task name.
pub fn parse_task(s: &str) -> Result<TaskKind> {
    TaskKind::parse(s).with_context(|| {
        let names: Vec<&str> = TaskKind::ALL.iter().map(|t| t.name()).collect();
        format!("unknown task `{s}`; expected one of: {}", names.join(", "))
    })
}

/// Loads the configuration: the embedded defaults of the task (`task`, else the file's, else
/// locomotion), then the file; the command line overrides come after.
pub fn load_config(file: Option<&PathBuf>, task: Option<TaskKind>) -> Result<Config> {
    match file {
        Some(p) => Ok(Config::from_file_for(p, task)?),
        None => Ok(Config::for_task(task.unwrap_or_default())),
    }
}

/// The drive named `model` with its default parameters (`--actuator`).
pub fn actuator_named(model: &str) -> Result<actuator::ActuatorConfig> {
    anymal::robot::drive_named(model).with_context(|| {
        format!(
            "--actuator: unknown drive model `{model}`; expected one of: {}",
            actuator::config::DEFAULT_MODELS.join(", ")
        )
    })
}

/// Checks, before any simulation runs, that an output file given by `flag` (`--record`,
/// `--json`) can be written: its directory exists and is writable, and the path is not a
/// directory. The check creates and removes an empty probe file next to the target.
pub fn check_output_path(flag: &str, path: &std::path::Path) -> Result<()> {
    if path.is_dir() {
        bail!(
            "{flag} {}: is a directory, expected a file name",
            path.display()
        );
    }
    let Some(name) = path.file_name() else {
        bail!("{flag} {}: expected a file name", path.display());
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        bail!(
            "{flag} {}: the directory {} does not exist",
            path.display(),
            dir.display()
        );
    }
    let mut probe = std::ffi::OsString::from(".");
    probe.push(name);
    probe.push(format!(".{}.probe", std::process::id()));
    let probe = dir.join(probe);
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => bail!(
            "{flag} {}: cannot write in the directory {}: {e}",
            path.display(),
            dir.display()
        ),
    }
}

/// Runs a parsed command line; the exit code on success ([`run::EXIT_INTERRUPTED`] for a
/// training run stopped by a signal).
pub fn run(cli: Cli) -> Result<std::process::ExitCode> {
    let code = |interrupted: bool| {
        if interrupted {
            std::process::ExitCode::from(run::EXIT_INTERRUPTED)
        } else {
            std::process::ExitCode::SUCCESS
        }
    };
    Ok(match cli.command {
        Command::Train(a) => code(run::train(a)?),
        other => {
            run_other(other)?;
            std::process::ExitCode::SUCCESS
        }
    })
}

fn run_other(command: Command) -> Result<()> {
    match command {
        Command::Train(_) => unreachable!("handled by `run`"),
        Command::Play(a) => run::play(a),
        Command::Eval(a) => run::eval(a),
        Command::Bench(a) => bench::bench(a),
        Command::Plot(a) => {
            if !a.run_dir.is_dir() {
                bail!("run directory {} does not exist", a.run_dir.display());
            }
            let files = anymal::plot::plot_run(&a.run_dir, a.out.as_deref())?;
            if files.is_empty() {
                bail!(
                    "{}: nothing to plot",
                    a.run_dir.join("metrics.csv").display()
                );
            }
            for f in files {
                println!("{}", f.display());
            }
            Ok(())
        }
        Command::Export(a) => run::export(a),
        Command::Config(a) => {
            if a.markdown {
                print!("{}", anymal::schema::reference_markdown());
            } else {
                let task = a.task.as_deref().map(parse_task).transpose()?;
                let config = Config::for_task(task.unwrap_or_default());
                print!("{}", anymal::schema::reference_toml(&config));
            }
            Ok(())
        }
    }
}

/// The command-line flags that set configuration fields (`--envs` sets `env.num_envs`), so
/// that a range error names the flag the user typed rather than the field alone.
#[derive(Debug, Default)]
pub struct Flags {
    set: Vec<(&'static str, &'static str, String)>,
}

impl Flags {
    /// Records that `flag` gave `value` to the field `field`.
    pub fn set(&mut self, flag: &'static str, field: &'static str, value: impl std::fmt::Display) {
        self.set.push((flag, field, value.to_string()));
    }

    /// The flag and value that set `field`, if one did.
    pub fn flag_of(&self, field: &str) -> Option<String> {
        self.set
            .iter()
            .rev()
            .find(|(_, f, _)| *f == field)
            .map(|(flag, _, v)| format!("{flag} {v}"))
    }

    /// Validates `config` after the flags were applied: a range error of a field a flag set
    /// names the flag (`--envs 0: field `env.num_envs`: ...`), others the configuration.
    pub fn validate(&self, config: &Config, source: &str) -> Result<()> {
        match config.validate(source) {
            Err(anymal::config::ConfigError::Invalid { field, detail, .. })
                if self.flag_of(&field).is_some() =>
            {
                bail!(
                    "{}: field `{field}`: {detail}",
                    self.flag_of(&field).expect("checked")
                )
            }
            other => Ok(other?),
        }
    }

    /// Checks that the machine can run `config`: at most
    /// [`anymal::resources::max_threads`] threads, and the memory `needed` at most what the
    /// machine has available. The error names the flags that set the sizes.
    pub fn check_machine(
        &self,
        config: &Config,
        needed: anymal::resources::MemoryEstimate,
        sizes: &[&str],
    ) -> Result<()> {
        use anymal::resources::{available_memory, check_memory, check_threads};
        if let Err(e) = check_threads(config.train.threads) {
            let who = self
                .flag_of("train.threads")
                .unwrap_or_else(|| "field `train.threads`".into());
            bail!("{who}: {e}");
        }
        if let Err(e) = check_memory(needed, available_memory()) {
            let mut who: Vec<String> = sizes.iter().filter_map(|f| self.flag_of(f)).collect();
            if who.is_empty() {
                who.push(format!("the configuration ({})", sizes.join(", ")));
            }
            bail!("{}: the run {e}; reduce the sizes", who.join(" "));
        }
        Ok(())
    }
}
