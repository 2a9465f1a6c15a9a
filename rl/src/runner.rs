//! The training runner: iterations of collect-then-update, logs (progress bar or lines, see
//! [`crate::progress`]; CSV; TensorBoard), atomic checkpoints, Ctrl-C handling and
//! bit-identical resume.
//!
//! # Run directory
//! - `config.toml`: the [`TrainConfig`] of the run (an application that embeds it in its own
//!   configuration writes that instead, under its own name: [`Runner::with_run_dir_config`]);
//! - `metrics.csv`: one row per iteration (columns fixed by the first row written; scalars
//!   that appear later go to TensorBoard only);
//! - `events.out.tfevents.*`: TensorBoard scalars (one file per session; resume adds one);
//!   when a runner starts logging ([`Runner::with_run_dir`]), rows and events of iterations
//!   after its own (logged by a run that was killed before its next checkpoint) are removed,
//!   so that a resumed run logs each iteration exactly once;
//! - `checkpoints/iter_NNNNNN.safetensors` and `checkpoints/latest.safetensors`: full training
//!   state (see [`crate::checkpoint`]), written atomically;
//! - `policy.safetensors`: the exported inference policy at the end of training.
//!
//! # Hooks for an application
//! [`VecEnv::on_iteration`] is called before every rollout (curriculum) and
//! [`VecEnv::log_scalars`] after it; the closure given to [`Runner::train_with`] is called after
//! every update with a [`HookContext`], where it can evaluate the policy and add scalars.

use crate::actor_critic::{ActorCritic, PolicyConfig};
use crate::checkpoint;
use crate::comm::{Communicator, SingleProcess};
use crate::env::{Scalars, StepBuffers, VecEnv};
use crate::error::{Result, RlError};
use crate::mlp::{Mlp, MlpWorkspace};
use crate::normalizer::{ObsNormalizer, RewardScaler, RunningMeanStd};
use crate::policy::Policy;
use crate::ppo::{Ppo, PpoConfig, UpdateStats};
use crate::progress::{Progress, ProgressMode};
use crate::storage::Rollout;
use crate::tensorboard::EventWriter;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// The configuration file of a run directory written by [`Runner::with_run_dir`].
pub const RUN_CONFIG: &str = "config.toml";

/// Everything that defines a training run (saved as `config.toml`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Seed of the network initialization, the action noise, the shuffles and the env reset.
    #[schemars(extend("range" = "any"))]
    pub seed: u64,
    /// Steps per environment per iteration.
    #[schemars(extend("range" = "[1, 100000]"))]
    pub steps_per_env: usize,
    /// Iterations to train.
    #[schemars(extend("range" = "[0, 100000000]"))]
    pub max_iterations: u64,
    /// Normalize observations with running statistics.
    pub normalize_obs: bool,
    /// Clip of normalized observations.
    #[schemars(extend("range" = "(0, inf)"))]
    pub obs_clip: f32,
    /// Scale rewards by the running std of the discounted return.
    pub reward_scaling: bool,
    /// Write a checkpoint every this many iterations (0: only at the end).
    #[schemars(extend("range" = "[0, inf)"))]
    pub checkpoint_every: u64,
    /// Show progress: a bar when standard output is a terminal, else plain lines.
    pub progress: bool,
    /// Threads for inference and the update (1: the calling thread).
    #[schemars(extend("range" = "[1, 1024]"))]
    pub threads: usize,
    /// Networks and distribution.
    pub policy: PolicyConfig,
    /// PPO hyperparameters (its `threads` is overridden by the field above).
    pub ppo: PpoConfig,
    /// Temporal correlation `ρ` of the exploration noise, in `[0, 1)`: each environment's
    /// standard-normal action noise follows `ε_t = ρ ε_{t−1} + √(1 − ρ²) ξ_t` (reset at episode
    /// ends), so every action keeps its Gaussian marginal while the noise persists for about
    /// `1 / (1 − ρ)` steps. 0 (the default): independent draws. Gaussian policies only.
    #[schemars(extend("range" = "[0, 1)"))]
    pub exploration_correlation: f64,
    /// Iterations at the start of training in which only the critic learns: the actor, the
    /// action distribution and the learning rate are held. For an actor that starts from a
    /// demonstration fit or a trained policy ([`Runner::warm_start`]), whose first updates
    /// would otherwise follow the advantages of an untrained critic. Under the adaptive
    /// schedule the first update that moves the actor starts the learning rate from the
    /// schedule's `min_lr` (the KL rule then raises it within a few minibatch steps): at the
    /// held rate, the first steps of the actor's fresh Adam state moved a trained
    /// self-righting policy by a KL of 0.90 in one update (docs/results.md). 0 (the default):
    /// none.
    /// (Left out of the written configuration when 0, so that configurations and checkpoints
    /// written before the field existed are written again unchanged.)
    #[schemars(extend("range" = "[0, inf)"))]
    #[serde(skip_serializing_if = "is_zero")]
    pub actor_warmup_iterations: u64,
    /// Holds the observation normalizer's statistics for the whole run: the rollouts do not
    /// update them. For an actor warm-started from a demonstration fit
    /// ([`Runner::warm_start`]), which was fitted to inputs normalized by the demonstrations'
    /// statistics; updating them with the rollouts' states changes what the actor sees while
    /// it is held. Without a warm start the normalizer is then the identity. false (the
    /// default): the statistics follow the rollouts. (Left out of the written configuration
    /// when false.)
    #[serde(skip_serializing_if = "is_false")]
    pub freeze_obs_norm: bool,
}

/// `src` widened to the layers `to` (the same hidden and output sizes and activations, at
/// least as many inputs): the weights of `src`'s inputs are kept, the appended inputs get zero
/// weights. Refused otherwise, naming `src` as `what`.
fn prefix_extended(src: &Mlp<f32>, to: &crate::mlp::MlpConfig, what: &str) -> Result<Mlp<f32>> {
    let (old, new) = (src.config(), to);
    let (old_sizes, new_sizes) = (old.sizes(), new.sizes());
    if old_sizes[0] > new_sizes[0]
        || old_sizes[1..] != new_sizes[1..]
        || old.activation != new.activation
        || old.output_activation != new.output_activation
    {
        return Err(RlError::config(
            "warm_start",
            format!(
                "{what} has layers {old_sizes:?} ({:?}), this run's has {new_sizes:?} ({:?}): expected the same layers after an input prefix",
                old.activation, new.activation
            ),
        ));
    }
    let mut net = Mlp::zeros(to)?;
    for l in 0..src.num_layers() {
        let (w_src, w_dst) = (&src.params()[src.weight_range(l)], net.weight_range(l));
        let (d_in_src, d_in_dst) = (old_sizes[l], new_sizes[l]);
        let dst = &mut net.params_mut()[w_dst];
        // Row-major [out, in]: each output row keeps its weights on the prefix.
        for (row_dst, row_src) in dst
            .chunks_exact_mut(d_in_dst)
            .zip(w_src.chunks_exact(d_in_src))
        {
            row_dst[..d_in_src].copy_from_slice(row_src);
        }
        let (b_src, b_dst) = (src.bias_range(l), net.bias_range(l));
        net.params_mut()[b_dst].copy_from_slice(&src.params()[b_src]);
    }
    Ok(net)
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            seed: 1,
            steps_per_env: 24,
            max_iterations: 1000,
            normalize_obs: true,
            obs_clip: 5.0,
            reward_scaling: false,
            checkpoint_every: 50,
            progress: true,
            threads: 1,
            policy: PolicyConfig::default(),
            ppo: PpoConfig::default(),
            exploration_correlation: 0.0,
            actor_warmup_iterations: 0,
            freeze_obs_norm: false,
        }
    }
}

impl TrainConfig {
    /// Parses TOML; errors name the field.
    pub fn from_toml(text: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| RlError::config("config.toml", e.to_string()))
    }
    /// Serializes to TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("TrainConfig serializes to TOML")
    }
}

/// Figures of one iteration.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IterationStats {
    /// Iteration number (1-based: the count of completed iterations).
    pub iteration: u64,
    /// Environment steps so far (all instances).
    pub total_steps: u64,
    /// Episodes finished during this iteration.
    pub episodes: usize,
    /// Mean undiscounted, unscaled return of those episodes (NaN if none finished).
    pub mean_return: f64,
    /// Mean length of those episodes (NaN if none finished).
    pub mean_length: f64,
    /// Maximum length among them (0 if none finished).
    pub max_length: u64,
    /// The update's statistics.
    pub update: UpdateStats,
    /// Environment steps per second over the whole iteration.
    pub steps_per_second: f64,
    /// Seconds spent collecting.
    pub collect_seconds: f64,
    /// Seconds spent updating.
    pub update_seconds: f64,
    /// Scalars from the environment and the hook.
    pub scalars: Scalars,
}

/// What a training hook sees after each update.
pub struct HookContext<'a, E> {
    /// The iteration's figures so far.
    pub stats: &'a IterationStats,
    /// The environment.
    pub env: &'a mut E,
    /// The current networks.
    pub model: &'a ActorCritic,
    /// The current observation normalizer.
    pub obs_norm: &'a ObsNormalizer,
    /// Scalars to log for this iteration (add yours here).
    pub scalars: &'a mut Scalars,
    /// The progress reporter: [`Progress::println`] prints above the bar (or plainly).
    pub progress: &'a Progress,
    /// This process's rank in a data-parallel run (0 in one process): only rank 0 logs, so a
    /// hook that evaluates or writes files does so on rank 0.
    pub rank: usize,
}

impl<E> HookContext<'_, E> {
    /// An inference snapshot of the current policy (for evaluation episodes).
    pub fn policy(&self) -> Policy {
        Policy::from_model(self.model, self.obs_norm)
    }
}

/// What [`Runner::resume`] found in the run directory.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ResumeInfo {
    /// The checkpoint the run continues from.
    pub checkpoint: PathBuf,
    /// Its iteration.
    pub iteration: u64,
    /// Newer checkpoints that did not read back whole (corrupt or partial), with why.
    pub skipped: Vec<(PathBuf, String)>,
    /// Temporary files of interrupted atomic writes that were removed.
    pub removed_temporaries: Vec<PathBuf>,
}

/// How [`Runner::train`] ended.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainSummary {
    /// Iterations completed in total.
    pub iterations: u64,
    /// Environment steps in total.
    pub total_steps: u64,
    /// Stopped by Ctrl-C / [`Runner::stop_handle`] before `max_iterations`.
    pub interrupted: bool,
    /// The last checkpoint written, if any.
    pub checkpoint: Option<PathBuf>,
}

struct RunLog {
    dir: PathBuf,
    csv: std::fs::File,
    columns: Vec<String>,
    tb: EventWriter,
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

static CTRLC: AtomicBool = AtomicBool::new(false);

/// Installs a process-wide handler of Ctrl-C (SIGINT) and of the termination signals (SIGTERM,
/// what `timeout`, Slurm and Kubernetes send, and SIGHUP) that asks every runner to finish its
/// iteration, save a checkpoint and stop ([`TrainSummary::interrupted`]). Calling it again is
/// harmless.
pub fn install_ctrlc_handler() -> Result<()> {
    static INSTALLED: std::sync::OnceLock<std::result::Result<(), String>> =
        std::sync::OnceLock::new();
    INSTALLED
        .get_or_init(|| {
            ctrlc::set_handler(|| CTRLC.store(true, Ordering::SeqCst)).map_err(|e| e.to_string())
        })
        .clone()
        .map_err(|e| RlError::config("ctrlc", e))
}

/// Cuts `metrics.csv` back to the rows of iterations up to `iteration` (a partial last line is
/// dropped; at iteration 0 the file is emptied) and returns its columns (empty when it has no
/// header left).
fn truncate_csv(path: &Path, iteration: u64) -> Result<Vec<String>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(RlError::io(path, "read", e)),
    };
    // Complete lines only.
    let complete = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    let mut lines = complete.lines();
    let kept = match lines.next() {
        Some(header) if iteration > 0 => {
            let k = header
                .split(',')
                .position(|c| c == "iteration")
                .unwrap_or(0);
            let mut kept = format!("{header}\n");
            for line in lines {
                let it = line.split(',').nth(k).and_then(|v| v.parse::<f64>().ok());
                if it.is_some_and(|it| it <= iteration as f64) {
                    kept.push_str(line);
                    kept.push('\n');
                }
            }
            kept
        }
        _ => String::new(),
    };
    if kept != text {
        crate::tensors::write_bytes_atomic(path, kept.as_bytes())?;
    }
    Ok(kept
        .lines()
        .next()
        .map(|h| h.split(',').map(str::to_string).collect())
        .unwrap_or_default())
}

/// PPO training of a policy on a [`VecEnv`].
pub struct Runner<E: VecEnv> {
    // The training state, saved and restored by `crate::checkpoint`.
    pub(crate) env: E,
    pub(crate) config: TrainConfig,
    pub(crate) model: ActorCritic,
    pub(crate) ppo: Ppo,
    pub(crate) obs_norm: ObsNormalizer,
    pub(crate) reward_scaler: Option<RewardScaler>,
    pub(crate) rng: ChaCha8Rng,
    pub(crate) iteration: u64,
    pub(crate) total_steps: u64,
    // Per-env episode trackers.
    pub(crate) ep_return: Vec<f64>,
    pub(crate) ep_len: Vec<u64>,
    // The current normalized observations.
    pub(crate) obs: Vec<f32>,

    rollout: Rollout,
    // (return, length) of the episodes finished during the current iteration.
    finished: Vec<(f64, u64)>,
    // Step buffers.
    raw: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    final_obs: Vec<f32>,
    actions: Vec<f32>,
    logp: Vec<f32>,
    trunc_obs: Vec<f32>,
    trunc_idx: Vec<usize>,
    ws_actor: MlpWorkspace<f32>,
    ws_critic: MlpWorkspace<f32>,
    log: Option<RunLog>,
    stop: Arc<AtomicBool>,
    // Correlated exploration noise per environment and action (empty when off) and whether
    // each environment's noise must be drawn afresh (first step, after an episode end).
    pub(crate) noise: Vec<f32>,
    pub(crate) noise_fresh: Vec<bool>,
    // The application's checkpoint metadata (`app.NAME`).
    pub(crate) metadata: std::collections::BTreeMap<String, String>,
    resumed: Option<ResumeInfo>,
    // Iterations between two plain progress lines (stdout not a terminal).
    log_every: u64,
    // The ranks of a data-parallel run ([`Self::with_communicator`]; one process by default)
    // and the random stream of the update's shuffles, the same on every rank (`None` in one
    // process: the shuffles draw from `rng`, as they always did).
    comm: Box<dyn Communicator>,
    update_rng: Option<ChaCha8Rng>,
    // Every rank's longest episode of the iteration (data-parallel runs).
    gathered: Vec<f64>,
}

impl<E: VecEnv> Runner<E> {
    /// A fresh run (networks initialized and the environment reset from `config.seed`).
    pub fn new(env: E, config: TrainConfig) -> Result<Self> {
        let (n, od, ad) = (env.num_envs(), env.obs_dim(), env.action_dim());
        if n == 0 || od == 0 || ad == 0 {
            return Err(RlError::config(
                "env",
                format!("num_envs, obs_dim and action_dim must be positive (got {n}, {od}, {ad})"),
            ));
        }
        if config.steps_per_env == 0 {
            return Err(RlError::config("steps_per_env", "must be at least 1"));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let model = ActorCritic::new(od, ad, &config.policy, &mut rng)?;
        let mut runner = Self::assemble(env, config, model)?;
        runner.rng = rng;
        runner.env.reset(runner.config.seed, &mut runner.raw);
        runner.observe_raw();
        Ok(runner)
    }

    /// Turns the raw observations of `self.raw` into the policy's inputs `self.obs`: updates
    /// the normalizer's statistics with them (unless `freeze_obs_norm`), then normalizes.
    fn observe_raw(&mut self) {
        if !self.config.freeze_obs_norm {
            self.obs_norm.update_across(&self.raw, self.comm.as_ref());
        }
        self.obs_norm.normalize_into(&self.raw, &mut self.obs);
    }

    /// A warm start's check: the run has not iterated yet.
    fn before_first_iteration(&self) -> Result<()> {
        if self.iteration != 0 {
            return Err(RlError::config(
                "warm_start",
                format!(
                    "only before the first iteration (this run is at iteration {})",
                    self.iteration
                ),
            ));
        }
        Ok(())
    }

    /// Starts PPO from a given actor and observation normalizer (for example cloned from a
    /// teacher by [`crate::supervised::fit_mse`]) instead of the random initialization: copies
    /// the actor's parameters, replaces the normalizer and resets the environment from the
    /// seed so the current observations are normalized by it. Only before the first
    /// iteration, and only for an actor of this run's shape.
    pub fn warm_start(&mut self, actor: &Mlp<f32>, obs_norm: &ObsNormalizer) -> Result<()> {
        self.before_first_iteration()?;
        if actor.config() != self.model.actor.config() {
            return Err(RlError::config(
                "warm_start",
                format!(
                    "the actor has layers {:?}, this run's has {:?}",
                    actor.config().sizes(),
                    self.model.actor.config().sizes()
                ),
            ));
        }
        if obs_norm.dim() != self.obs_norm.dim() {
            return Err(RlError::Size {
                what: "warm-start observation normalizer",
                expected: self.obs_norm.dim(),
                found: obs_norm.dim(),
            });
        }
        self.model
            .actor
            .params_mut()
            .copy_from_slice(actor.params());
        self.obs_norm = obs_norm.clone();
        self.model.actor.broadcast(self.comm.as_ref());
        self.obs_norm.broadcast(self.comm.as_ref());
        let seed = crate::comm::rank_seed(self.config.seed, self.comm.rank());
        self.env.reset(seed, &mut self.raw);
        self.obs_norm.normalize_into(&self.raw, &mut self.obs);
        Ok(())
    }

    /// Starts PPO from a trained policy whose observation is a prefix of this run's (a task
    /// that appends inputs to another's, such as a height scan after the flat-ground state):
    /// the actor keeps the policy's weights, the first layer takes zero weights for the
    /// appended inputs (so the start behaves exactly as the policy did), and the action
    /// distribution keeps its learned parameters (the policy's exploration noise, not the
    /// initial one). The normalizer keeps the policy's statistics for its inputs; the appended
    /// ones take this run's statistics of its first observations, with the variance floored at
    /// `min_var` (an input that starts constant, e.g. a scan over flat tiles, still gets a
    /// meaningful scale). The critic is left as it is ([`Self::warm_start_critic`] starts it
    /// from the policy's). Only before the first iteration, for an actor
    /// of the same hidden and output sizes and the same distribution.
    pub fn warm_start_prefix(&mut self, policy: &Policy, min_var: f64) -> Result<()> {
        let actor = prefix_extended(
            policy.actor(),
            self.model.actor.config(),
            "the policy's actor",
        )?;
        let (d_old, d_new) = (policy.actor().config().input, actor.config().input);
        let dist = policy.distribution();
        if dist.name() != self.model.dist.name()
            || dist.params().len() != self.model.dist.params().len()
        {
            return Err(RlError::config(
                "warm_start",
                format!(
                    "the policy's action distribution is {} with {} parameters, this run's is {} with {}",
                    dist.name(),
                    dist.params().len(),
                    self.model.dist.name(),
                    self.model.dist.params().len()
                ),
            ));
        }
        let pn = policy.obs_normalizer();
        let mut norm = pn.clone();
        let here = &self.obs_norm.stats;
        let count = pn.stats.count;
        let var = |i: usize| {
            if i < d_old {
                pn.stats.var(i)
            } else {
                here.var(i).max(min_var)
            }
        };
        norm.stats = RunningMeanStd {
            count,
            mean: (0..d_new)
                .map(|i| {
                    if i < d_old {
                        pn.stats.mean[i]
                    } else {
                        here.mean[i]
                    }
                })
                .collect(),
            m2: (0..d_new).map(|i| var(i) * count).collect(),
        };
        norm.enabled = self.obs_norm.enabled;
        norm.refresh();
        self.model
            .dist
            .params_mut()
            .copy_from_slice(policy.distribution().params());
        self.warm_start(&actor, &norm)
    }

    /// Starts the critic from a trained one (the critic that trained with the policy given to
    /// [`Self::warm_start_prefix`]), whose observation is a prefix of this run's: its weights are
    /// kept and the first layer takes zero weights for the appended inputs, so it starts with
    /// the values it had learned. A fresh critic does not know the small differences between
    /// the returns of a trained policy and of a slightly worse one, and PPO then moves the
    /// actor along its errors: a run resumed with a fresh critic lost its tracking within 100
    /// iterations, one resumed with its own improved (docs/results.md). Only before the first
    /// iteration, for a critic of the same hidden layers and activation.
    pub fn warm_start_critic(&mut self, critic: &Mlp<f32>) -> Result<()> {
        self.before_first_iteration()?;
        self.model.critic = prefix_extended(critic, self.model.critic.config(), "the critic")?;
        self.model.critic.broadcast(self.comm.as_ref());
        Ok(())
    }

    /// Makes this runner one rank of a data-parallel run over `comm` (see [`crate::comm`]
    /// and [`Ppo::update_distributed`]): checks that every rank runs the same configuration
    /// (`config_text`, the application's whole configuration; `None`: the [`TrainConfig`]),
    /// gives rank `r > 0` its own environment and exploration seed
    /// ([`crate::comm::rank_seed`]; rank 0 keeps the run's) and resets its environment with
    /// it, and copies rank 0's training state (parameters, optimizer, normalizer statistics,
    /// iteration) to every rank. Call it right after [`Self::new`] or [`Self::resume`]-like
    /// construction and before [`Self::with_run_dir`] (which then writes on rank 0 only).
    /// From then on every rank must call [`Self::iterate`] / [`Self::train`] in step. With
    /// one rank nothing changes.
    pub fn with_communicator(
        mut self,
        comm: Box<dyn Communicator>,
        config_text: Option<&str>,
    ) -> Result<Self> {
        self.comm = comm;
        let comm = self.comm.as_ref();
        if comm.size() == 1 {
            return Ok(self);
        }
        let own = self.config.to_toml();
        crate::comm::check_same(comm, config_text.unwrap_or(&own), "configuration")
            .map_err(|e| RlError::config("mpi", e))?;
        let mut it = [self.iteration as f64, self.total_steps as f64];
        comm.broadcast(&mut it);
        (self.iteration, self.total_steps) = (it[0] as u64, it[1] as u64);
        self.model.actor.broadcast(comm);
        self.model.critic.broadcast(comm);
        let mut d: Vec<f64> = self.model.dist.params().iter().map(|&x| x as f64).collect();
        comm.broadcast(&mut d);
        for (p, x) in self.model.dist.params_mut().iter_mut().zip(&d) {
            *p = *x as f32;
        }
        self.ppo.broadcast(comm);
        self.obs_norm.broadcast(comm);
        if let Some(sc) = &mut self.reward_scaler {
            crate::normalizer::broadcast_stats(&mut sc.stats, comm);
        }
        // The shuffles: one stream for all ranks, from the seed and the iteration (so a
        // resumed run draws the same on every rank too).
        self.update_rng = Some(ChaCha8Rng::seed_from_u64(
            self.config.seed ^ 0x5EED_0F5A_u64 ^ self.iteration.wrapping_mul(0x9E37_79B9),
        ));
        let rank = comm.rank();
        if rank > 0 {
            let seed = crate::comm::rank_seed(self.config.seed, rank);
            self.rng = ChaCha8Rng::seed_from_u64(seed);
            self.env.reset(seed, &mut self.raw);
            self.ep_return.fill(0.0);
            self.ep_len.fill(0);
            self.noise_fresh.fill(true);
        }
        self.obs_norm.normalize_into(&self.raw, &mut self.obs);
        Ok(self)
    }

    /// The communicator of the run ([`SingleProcess`] unless [`Self::with_communicator`]).
    pub fn communicator(&self) -> &dyn Communicator {
        self.comm.as_ref()
    }

    /// This process's rank and the number of ranks (0 and 1 in one process).
    pub fn rank_and_size(&self) -> (usize, usize) {
        (self.comm.rank(), self.comm.size())
    }

    /// Stops every rank of the run with exit code `code` (for an error on one rank, which
    /// would otherwise leave the others waiting in a collective operation).
    pub fn abort(&self, code: i32) -> ! {
        self.comm.abort(code)
    }

    /// A runner around `model` with fresh optimizer state, buffers and statistics (the
    /// environment is not reset); [`Self::new`] and [`checkpoint::read`] fill in the rest.
    pub(crate) fn assemble(env: E, mut config: TrainConfig, model: ActorCritic) -> Result<Self> {
        config.ppo.threads = config.threads.max(1);
        let rho = config.exploration_correlation;
        if !(rho.is_finite() && (0.0..1.0).contains(&rho)) {
            return Err(RlError::config(
                "exploration_correlation",
                format!("expected a value in [0, 1), got {rho}"),
            ));
        }
        let correlated = rho > 0.0;
        if correlated && !model.dist.sample_from_noise(&[], &[], &mut []) {
            return Err(RlError::config(
                "exploration_correlation",
                format!(
                    "correlated exploration needs a Gaussian policy, not `{}`",
                    model.dist.name()
                ),
            ));
        }
        let (n, od, ad) = (env.num_envs(), env.obs_dim(), env.action_dim());
        if model.obs_dim() != od || model.dist.action_dim() != ad {
            return Err(RlError::config(
                "env",
                format!(
                    "the model takes {} observations and gives {} actions, the environment has {od} and {ad}",
                    model.obs_dim(),
                    model.dist.action_dim()
                ),
            ));
        }
        let dd = model.dist.input_dim();
        let ppo = Ppo::new(config.ppo.clone(), &model)?;
        let mut ws_actor = model.actor.workspace(n);
        let mut ws_critic = model.critic.workspace(n);
        ws_actor.set_threads(config.threads);
        ws_critic.set_threads(config.threads);
        Ok(Runner {
            obs_norm: ObsNormalizer::new(od, config.normalize_obs, config.obs_clip),
            reward_scaler: config
                .reward_scaling
                .then(|| RewardScaler::new(n, config.ppo.gamma)),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            rollout: Rollout::new(n, config.steps_per_env, od, ad, dd),
            iteration: 0,
            total_steps: 0,
            ep_return: vec![0.0; n],
            ep_len: vec![0; n],
            finished: Vec::with_capacity(4 * n),
            obs: vec![0.0; n * od],
            raw: vec![0.0; n * od],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            final_obs: vec![0.0; n * od],
            actions: vec![0.0; n * ad],
            logp: vec![0.0; n],
            trunc_obs: vec![0.0; n * od],
            trunc_idx: Vec::with_capacity(n),
            ws_actor,
            ws_critic,
            log: None,
            noise: if correlated {
                vec![0.0; n * ad]
            } else {
                Vec::new()
            },
            noise_fresh: vec![true; if correlated { n } else { 0 }],
            log_every: 10,
            comm: Box::new(SingleProcess),
            update_rng: None,
            gathered: Vec::new(),
            metadata: Default::default(),
            resumed: None,
            stop: Arc::new(AtomicBool::new(false)),
            env,
            config,
            model,
            ppo,
        })
    }

    /// Logs to `dir` (created if needed): writes `config.toml` (the [`TrainConfig`]), and
    /// appends to `metrics.csv` and a new TensorBoard file.
    pub fn with_run_dir(self, dir: &Path) -> Result<Self> {
        let text = self.config.to_toml();
        self.with_run_dir_config(dir, RUN_CONFIG, &text)
    }

    /// [`Self::with_run_dir`] for an application whose configuration embeds the
    /// [`TrainConfig`]: writes `text` to `dir/file_name` instead of `config.toml`, so that the
    /// run directory holds one configuration file (the `anymal` program's is `anymal.toml`).
    /// Rows of `metrics.csv` and TensorBoard events of iterations after the runner's own are
    /// removed first (a run killed after its last checkpoint logged them; the resumed run logs
    /// them again), and so is a partial last row.
    /// In a data-parallel run only rank 0 writes ([`Self::with_communicator`] first): the
    /// other ranks return unchanged.
    pub fn with_run_dir_config(mut self, dir: &Path, file_name: &str, text: &str) -> Result<Self> {
        if self.comm.rank() != 0 {
            return Ok(self);
        }
        std::fs::create_dir_all(dir.join("checkpoints"))
            .map_err(|e| RlError::io(dir, "create directory", e))?;
        crate::tensors::write_bytes_atomic(&dir.join(file_name), text.as_bytes())?;
        let csv_path = dir.join("metrics.csv");
        let columns = truncate_csv(&csv_path, self.iteration)?;
        for path in crate::tensorboard::event_files(dir)? {
            crate::tensorboard::truncate_events(&path, self.total_steps as i64)?;
        }
        let csv = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&csv_path)
            .map_err(|e| RlError::io(&csv_path, "open", e))?;
        let tb = EventWriter::create(dir, "rl")?;
        self.log = Some(RunLog {
            dir: dir.to_path_buf(),
            csv,
            columns,
            tb,
        });
        Ok(self)
    }

    /// Resumes from the newest intact checkpoint of `dir/checkpoints` (see
    /// [`checkpoint::newest_intact`]: corrupt or partial newer files are skipped) with the
    /// checkpoint's configuration and logs to `dir` (whose logs are cut back to the
    /// checkpoint's iteration, see [`Self::with_run_dir`]); temporary files left by
    /// interrupted writes are removed. `env` must be constructed like the original (same
    /// instance count). What was found: [`Self::resume_info`].
    pub fn resume(env: E, dir: &Path) -> Result<Self> {
        Self::resume_checked(env, dir, None)
    }

    /// [`Self::resume`], refusing a checkpoint whose networks (hidden sizes, activation,
    /// distribution) differ from those of `expected.0`, the configuration the caller runs
    /// with; `expected.1` prefixes the field names in the message (e.g. `train.`).
    pub fn resume_checked(
        env: E,
        dir: &Path,
        expected: Option<(&TrainConfig, &str)>,
    ) -> Result<Self> {
        Self::resume_in(env, dir, expected, None, Box::new(SingleProcess))
    }

    /// [`Self::resume_checked`] for an application that keeps its own configuration file in
    /// the run directory ([`Self::with_run_dir_config`]): writes `text` to `dir/file_name`.
    pub fn resume_with_config(
        env: E,
        dir: &Path,
        expected: Option<(&TrainConfig, &str)>,
        file_name: &str,
        text: &str,
    ) -> Result<Self> {
        Self::resume_in(
            env,
            dir,
            expected,
            Some((file_name, text)),
            Box::new(SingleProcess),
        )
    }

    /// [`Self::resume_with_config`] for one rank of a data-parallel run: every rank reads the
    /// newest intact checkpoint (the run directory is on a file system all ranks see), then
    /// [`Self::with_communicator`] (rank 0's state wins, ranks above 0 reset their
    /// environments) and rank 0 alone writes to the run directory.
    pub fn resume_distributed(
        env: E,
        dir: &Path,
        expected: Option<(&TrainConfig, &str)>,
        file_name: &str,
        text: &str,
        comm: Box<dyn Communicator>,
    ) -> Result<Self> {
        Self::resume_in(env, dir, expected, Some((file_name, text)), comm)
    }

    fn resume_in(
        env: E,
        dir: &Path,
        expected: Option<(&TrainConfig, &str)>,
        run_config: Option<(&str, &str)>,
        comm: Box<dyn Communicator>,
    ) -> Result<Self> {
        let checkpoints = dir.join("checkpoints");
        let mut removed = Vec::new();
        // Rank 0 alone touches the run directory.
        for d in [dir, checkpoints.as_path()]
            .into_iter()
            .filter(|_| comm.rank() == 0)
        {
            removed.extend(
                support::remove_stale_temporaries(d)
                    .map_err(|e| RlError::io(d, "remove temporary files", e))?,
            );
        }
        let found = checkpoint::newest_intact(&checkpoints)?;
        if let Some((config, prefix)) = expected {
            checkpoint::check_network(found.file.path(), &found.config, config, prefix)?;
        }
        let mut runner = checkpoint::restore(env, &found.file)?;
        runner.resumed = Some(ResumeInfo {
            checkpoint: found.file.path().to_path_buf(),
            iteration: found.iteration,
            skipped: found.skipped,
            removed_temporaries: removed,
        });
        let runner = runner.with_communicator(comm, run_config.map(|(_, text)| text))?;
        match run_config {
            Some((file_name, text)) => runner.with_run_dir_config(dir, file_name, text),
            None => runner.with_run_dir(dir),
        }
    }

    /// What [`Self::resume`] found (`None` for a runner that was not resumed from a run
    /// directory).
    pub fn resume_info(&self) -> Option<&ResumeInfo> {
        self.resumed.as_ref()
    }

    /// Adds an entry `app.NAME` to every checkpoint this runner writes (restored with the
    /// checkpoint; read a file's with [`checkpoint::app_metadata`]): the application's own
    /// information, such as its complete configuration.
    pub fn set_metadata(&mut self, name: &str, value: impl Into<String>) {
        self.metadata.insert(name.to_string(), value.into());
    }

    /// Restores the complete training state from a checkpoint (without a run directory).
    /// Environments that support [`VecEnv::save_state`] continue exactly where they were, so
    /// training continues bit-identically to an uninterrupted run; others are reset.
    pub fn from_checkpoint(env: E, path: &Path) -> Result<Self> {
        checkpoint::read(env, path)
    }

    /// The configuration (with `ppo.threads` set from `threads`).
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }
    /// Changes the iteration limit (e.g. to continue a finished run).
    pub fn set_max_iterations(&mut self, n: u64) {
        self.config.max_iterations = n;
    }
    /// Prints a plain progress line every `n` iterations (0: none) when standard output is
    /// not a terminal (default 10; see [`crate::progress`]).
    pub fn set_log_every(&mut self, n: u64) {
        self.log_every = n;
    }
    /// Completed iterations.
    pub fn iteration(&self) -> u64 {
        self.iteration
    }
    /// Environment steps so far.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }
    /// The environment.
    pub fn env(&self) -> &E {
        &self.env
    }
    /// The environment, mutable.
    pub fn env_mut(&mut self) -> &mut E {
        &mut self.env
    }
    /// The networks and distribution.
    pub fn model(&self) -> &ActorCritic {
        &self.model
    }
    /// The observation normalizer.
    pub fn obs_normalizer(&self) -> &ObsNormalizer {
        &self.obs_norm
    }
    /// The last rollout (after the update: its advantages are normalized if configured).
    pub fn rollout(&self) -> &Rollout {
        &self.rollout
    }
    /// The PPO optimizer state.
    pub fn ppo(&self) -> &Ppo {
        &self.ppo
    }
    /// A flag that, once set, makes [`Self::train`] finish the current iteration, save and
    /// return (Ctrl-C sets it too after [`install_ctrlc_handler`]).
    pub fn stop_handle(&self) -> Arc<AtomicBool> {
        self.stop.clone()
    }
    /// An inference policy with the current actor, distribution and normalizer.
    pub fn policy(&self) -> Policy {
        Policy::from_model(&self.model, &self.obs_norm)
    }

    fn collect(&mut self) {
        let n = self.env.num_envs();
        let (od, ad, dd) = (
            self.rollout.obs_dim,
            self.rollout.action_dim,
            self.rollout.dist_dim,
        );
        let gamma = self.config.ppo.gamma as f32;
        for t in 0..self.config.steps_per_env {
            let s = t * n;
            self.rollout.obs[s * od..(s + n) * od].copy_from_slice(&self.obs);
            let mean = self
                .model
                .actor
                .forward(&mut self.ws_actor, &self.obs)
                .expect("sized");
            self.rollout.net_out[s * dd..(s + n) * dd].copy_from_slice(mean);
            if self.noise.is_empty() {
                self.model
                    .dist
                    .sample(mean, &mut self.rng, &mut self.actions, &mut self.logp);
            } else {
                let rho = self.config.exploration_correlation as f32;
                let keep = (1.0 - rho * rho).sqrt();
                for (eps, fresh) in self.noise.chunks_exact_mut(ad).zip(&mut self.noise_fresh) {
                    for e in eps.iter_mut() {
                        let xi: f64 = StandardNormal.sample(&mut self.rng);
                        *e = if *fresh {
                            xi as f32
                        } else {
                            rho * *e + keep * xi as f32
                        };
                    }
                    *fresh = false;
                }
                self.model
                    .dist
                    .sample_from_noise(mean, &self.noise, &mut self.actions);
                self.model
                    .dist
                    .log_prob(mean, &self.actions, &mut self.logp);
            }
            self.rollout.actions[s * ad..(s + n) * ad].copy_from_slice(&self.actions);
            self.rollout.logp[s..s + n].copy_from_slice(&self.logp);
            let v = self
                .model
                .critic
                .forward(&mut self.ws_critic, &self.obs)
                .expect("sized");
            self.rollout.values[s..s + n].copy_from_slice(v);

            self.env.step(
                &self.actions,
                StepBuffers {
                    obs: &mut self.raw,
                    rewards: &mut self.rewards,
                    terminated: &mut self.terminated,
                    truncated: &mut self.truncated,
                    final_obs: &mut self.final_obs,
                },
            );
            self.total_steps += (n * self.comm.size()) as u64;
            self.trunc_idx.clear();
            for i in 0..n {
                self.ep_return[i] += self.rewards[i] as f64;
                self.ep_len[i] += 1;
                let done = self.terminated[i] || self.truncated[i];
                self.rollout.dones[s + i] = done;
                if done && !self.noise_fresh.is_empty() {
                    self.noise_fresh[i] = true;
                }
                if done {
                    self.finished.push((self.ep_return[i], self.ep_len[i]));
                    self.ep_return[i] = 0.0;
                    self.ep_len[i] = 0;
                    if !self.terminated[i] {
                        self.trunc_idx.push(i);
                    }
                }
            }
            if let Some(sc) = &mut self.reward_scaler {
                sc.scale_across(
                    &mut self.rewards,
                    &self.rollout.dones[s..s + n],
                    self.comm.as_ref(),
                );
            }
            self.observe_raw();
            if !self.trunc_idx.is_empty() {
                let k = self.trunc_idx.len();
                for (j, &i) in self.trunc_idx.iter().enumerate() {
                    self.trunc_obs[j * od..(j + 1) * od]
                        .copy_from_slice(&self.final_obs[i * od..(i + 1) * od]);
                }
                self.obs_norm.normalize(&mut self.trunc_obs[..k * od]);
                let v = self
                    .model
                    .critic
                    .forward(&mut self.ws_critic, &self.trunc_obs[..k * od])
                    .expect("sized");
                for (j, &i) in self.trunc_idx.iter().enumerate() {
                    self.rewards[i] += gamma * v[j];
                }
            }
            self.rollout.rewards[s..s + n].copy_from_slice(&self.rewards);
        }
        let v = self
            .model
            .critic
            .forward(&mut self.ws_critic, &self.obs)
            .expect("sized");
        self.rollout.last_values.copy_from_slice(v);
    }

    /// Runs one iteration (rollout, GAE, update) without logging to files.
    pub fn iterate(&mut self) -> IterationStats {
        let t0 = Instant::now();
        self.env.on_iteration(self.iteration);
        self.finished.clear();
        self.collect();
        let t1 = Instant::now();
        self.rollout
            .compute_gae(self.config.ppo.gamma as f32, self.config.ppo.lambda as f32);
        self.ppo.train_actor = self.iteration >= self.config.actor_warmup_iterations;
        if self.config.actor_warmup_iterations > 0
            && self.iteration == self.config.actor_warmup_iterations
        {
            // The actor's first update after the critic's warm-up: its Adam moments are fresh,
            // so its first steps move every parameter by about the learning rate whatever its
            // gradient; the adaptive rule starts from its floor and climbs to the KL target.
            if let crate::ppo::LrSchedule::Adaptive { min_lr, .. } = self.config.ppo.schedule {
                self.ppo.lr = min_lr;
            }
        }
        let comm_before = self.comm.seconds();
        let update = self.ppo.update_distributed(
            &mut self.model,
            &mut self.rollout,
            self.update_rng.as_mut().unwrap_or(&mut self.rng),
            self.comm.as_ref(),
        );
        let t2 = Instant::now();
        self.iteration += 1;
        // Episodes over all ranks: count, return and length sums, and the longest.
        let mut ep = [
            self.finished.len() as f64,
            self.finished.iter().map(|e| e.0).sum::<f64>(),
            self.finished.iter().map(|e| e.1 as f64).sum::<f64>(),
        ];
        let mut max_length = self.finished.iter().map(|e| e.1).max().unwrap_or(0);
        if self.comm.size() > 1 {
            self.comm.all_reduce_sum(&mut ep);
            self.gathered.resize(self.comm.size(), 0.0);
            self.comm
                .all_gather(&[max_length as f64], &mut self.gathered);
            max_length = self.gathered.iter().fold(0.0f64, |a, &b| a.max(b)) as u64;
        }
        let episodes = ep[0] as usize;
        let (mean_return, mean_length) = if episodes > 0 {
            (ep[1] / ep[0], ep[2] / ep[0])
        } else {
            (f64::NAN, f64::NAN)
        };
        let mut scalars = Scalars::new();
        self.env.log_scalars(&mut scalars);
        if self.comm.size() > 1 {
            scalars.add(
                "perf/update_comm_seconds",
                self.comm.seconds() - comm_before,
            );
        }
        let steps = (self.env.num_envs() * self.config.steps_per_env * self.comm.size()) as f64;
        IterationStats {
            iteration: self.iteration,
            total_steps: self.total_steps,
            episodes,
            mean_return,
            mean_length,
            max_length,
            update,
            steps_per_second: steps / (t2 - t0).as_secs_f64().max(1e-9),
            collect_seconds: (t1 - t0).as_secs_f64(),
            update_seconds: (t2 - t1).as_secs_f64(),
            scalars,
        }
    }

    /// Trains until `max_iterations` or a stop request; see [`Self::train_with`].
    pub fn train(&mut self) -> Result<TrainSummary> {
        self.train_with(|_| {})
    }

    /// Trains until `max_iterations` or a stop request, calling `hook` after every update
    /// (before logging); writes checkpoints every `checkpoint_every` iterations and at the end,
    /// and `policy.safetensors` when a run directory is set.
    pub fn train_with(
        &mut self,
        mut hook: impl FnMut(&mut HookContext<'_, E>),
    ) -> Result<TrainSummary> {
        // Rank 0 alone reports progress in a data-parallel run.
        let progress = Progress::new(
            ProgressMode::detect(
                self.config.progress && self.comm.rank() == 0,
                self.log_every,
            ),
            self.iteration,
            self.config.max_iterations,
        );
        let mut last_ckpt = None;
        let mut interrupted = false;
        while self.iteration < self.config.max_iterations {
            let mut stats = self.iterate();
            if let Some(what) = self.first_non_finite(&stats) {
                progress.finish();
                let latest = self
                    .log
                    .as_ref()
                    .map(|l| l.dir.join("checkpoints").join("latest.safetensors"))
                    .filter(|p| p.is_file());
                let checkpoint = match last_ckpt.as_ref().or(latest.as_ref()) {
                    Some(p) => format!("the last good checkpoint is {}", p.display()),
                    None => "no checkpoint was written".to_string(),
                };
                return Err(RlError::Diverged {
                    iteration: self.iteration,
                    what,
                    checkpoint,
                });
            }
            progress.update(&stats);
            let mut extra = std::mem::take(&mut stats.scalars);
            hook(&mut HookContext {
                stats: &stats,
                env: &mut self.env,
                model: &self.model,
                obs_norm: &self.obs_norm,
                scalars: &mut extra,
                progress: &progress,
                rank: self.comm.rank(),
            });
            stats.scalars = extra;
            self.log_iteration(&stats)?;
            let mut stop = self.stop.load(Ordering::SeqCst) || CTRLC.load(Ordering::SeqCst);
            if self.comm.size() > 1 {
                // A signal on any rank stops every rank after this same iteration.
                let mut any = [f64::from(u8::from(stop))];
                self.comm.all_reduce_sum(&mut any);
                stop = any[0] > 0.0;
            }
            let every = self.config.checkpoint_every;
            let due = every > 0 && self.iteration % every == 0;
            let last = self.iteration >= self.config.max_iterations;
            if self.log.is_some() && (due || last || stop) {
                last_ckpt = Some(self.save_checkpoint_in_run_dir()?);
            }
            if stop && !last {
                interrupted = true;
                break;
            }
        }
        progress.finish();
        if let Some(log) = &self.log {
            self.policy().save(&log.dir.join("policy.safetensors"))?;
        }
        Ok(TrainSummary {
            iterations: self.iteration,
            total_steps: self.total_steps,
            interrupted,
            checkpoint: last_ckpt,
        })
    }

    /// The first non-finite loss, parameter or normalizer statistic after an iteration, if
    /// any (per iteration, not per step: the rollout's hot path is untouched).
    fn first_non_finite(&self, s: &IterationStats) -> Option<String> {
        let u = &s.update;
        for (name, v) in [
            ("loss/surrogate", u.surrogate_loss),
            ("loss/value", u.value_loss),
            ("policy/entropy", u.entropy),
        ] {
            if !v.is_finite() {
                return Some(format!("{name} ({v})"));
            }
        }
        let f32s: [(&str, &[f32]); 3] = [
            ("actor", self.model.actor.params()),
            ("critic", self.model.critic.params()),
            ("dist.params", self.model.dist.params()),
        ];
        for (name, p) in f32s {
            if let Some(i) = p.iter().position(|x| !x.is_finite()) {
                return Some(format!("parameter {name}[{i}] ({})", p[i]));
            }
        }
        let mut f64s: Vec<(&str, &[f64])> = vec![
            ("obs_norm.mean", self.obs_norm.stats.mean.as_slice()),
            ("obs_norm.m2", self.obs_norm.stats.m2.as_slice()),
        ];
        if let Some(sc) = &self.reward_scaler {
            f64s.push(("reward_scaler.m2", sc.stats.m2.as_slice()));
        }
        for (name, p) in f64s {
            if let Some(i) = p.iter().position(|x| !x.is_finite()) {
                return Some(format!("statistic {name}[{i}] ({})", p[i]));
            }
        }
        None
    }

    fn log_iteration(&mut self, s: &IterationStats) -> Result<()> {
        let Some(log) = &mut self.log else {
            return Ok(());
        };
        let u = &s.update;
        let mut row: Vec<(String, f64)> = vec![
            ("iteration".into(), s.iteration as f64),
            ("total_steps".into(), s.total_steps as f64),
            ("episodes".into(), s.episodes as f64),
            ("train/mean_return".into(), s.mean_return),
            ("train/mean_length".into(), s.mean_length),
            ("loss/surrogate".into(), u.surrogate_loss),
            ("loss/value".into(), u.value_loss),
            ("policy/entropy".into(), u.entropy),
            ("policy/approx_kl".into(), u.approx_kl),
            ("policy/clip_fraction".into(), u.clip_fraction),
            ("policy/action_std".into(), u.action_std),
            ("train/grad_norm".into(), u.grad_norm),
            ("train/learning_rate".into(), u.learning_rate),
            ("train/explained_variance".into(), u.explained_variance),
            ("perf/steps_per_second".into(), s.steps_per_second),
            ("perf/collect_seconds".into(), s.collect_seconds),
            ("perf/update_seconds".into(), s.update_seconds),
        ];
        for (k, v) in s.scalars.iter() {
            row.push((k.to_string(), v));
        }
        let csv_path = log.dir.join("metrics.csv");
        // One write per line, so that a killed run leaves at most one partial last line.
        if log.columns.is_empty() {
            log.columns = row.iter().map(|(k, _)| csv_field(k)).collect();
            log.csv
                .write_all(format!("{}\n", log.columns.join(",")).as_bytes())
                .map_err(|e| RlError::io(&csv_path, "write", e))?;
        }
        let line: Vec<String> = log
            .columns
            .iter()
            .map(|c| {
                row.iter()
                    .find(|(k, _)| csv_field(k) == *c)
                    .map(|(_, v)| {
                        if v.is_nan() {
                            String::new()
                        } else {
                            format!("{v}")
                        }
                    })
                    .unwrap_or_default()
            })
            .collect();
        log.csv
            .write_all(format!("{}\n", line.join(",")).as_bytes())
            .map_err(|e| RlError::io(&csv_path, "write", e))?;
        let tb: Vec<(&str, f32)> = row[2..]
            .iter()
            .filter(|(_, v)| !v.is_nan())
            .map(|(k, v)| (k.as_str(), *v as f32))
            .collect();
        log.tb.scalars(s.total_steps as i64, &tb)
    }

    fn save_checkpoint_in_run_dir(&self) -> Result<PathBuf> {
        let dir = self.log.as_ref().expect("run dir").dir.join("checkpoints");
        let path = dir.join(format!("iter_{:06}.safetensors", self.iteration));
        let bytes = checkpoint::to_bytes(self)?;
        crate::tensors::write_bytes_atomic(&path, &bytes)?;
        crate::tensors::write_bytes_atomic(&dir.join("latest.safetensors"), &bytes)?;
        Ok(path)
    }

    /// Writes the complete training state to `path` atomically (see [`crate::checkpoint`]).
    pub fn save_checkpoint(&self, path: &Path) -> Result<()> {
        crate::tensors::write_bytes_atomic(path, &checkpoint::to_bytes(self)?)
    }
}
