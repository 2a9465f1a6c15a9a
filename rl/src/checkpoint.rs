//! Training checkpoints (`rl-checkpoint-1`): the complete state of a [`Runner`], so that a
//! resumed run continues bit-identically to an uninterrupted one.
//!
//! # One table for both directions
//! Every entry of the file is listed once, in [`entries`]: its name, how it is taken from a
//! runner (`save`) and how it is put back (`load`), side by side. The writer visits every entry
//! with `save`, the reader every entry with `load`, in the table's order (later entries may
//! rely on earlier ones: the normalizer's exact `m2` after the policy's statistics, the
//! observations after the environment's state). Adding a field is adding one entry, so the two
//! directions cannot disagree about its name.
//!
//! # Layout
//! A safetensors file written by [`crate::tensors`] (atomic, CRC-32 of the data) with
//! - the inference policy's tensors and metadata (the export format of [`crate::policy`], so
//!   [`Policy::load`](crate::policy::Policy::load) reads checkpoints too);
//! - the metadata `critic_config` (JSON [`MlpConfig`]) and the tensors `critic.layers.*`;
//! - `obs_norm.m2` (F64 `[obs_dim]`): the normalizer's exact running M2;
//! - `adam.{actor,critic,dist}.{m,v}` (F32): the optimizers' moments;
//! - `rng.state` (U8): the trainer's ChaCha8 generator (seed, stream, word position);
//! - `runner.ep_return`, `runner.ep_len` (F64 `[num_envs]`): the episodes in progress;
//! - `reward_scaler.stats` (F64 `[3]`: count, mean, M2) and `reward_scaler.returns` (F64
//!   `[num_envs]`) when reward scaling is on;
//! - `env.state` (U8): the environment's own bytes, when it supports
//!   [`VecEnv::save_state`];
//! - `runner.obs` (F32 `[num_envs * obs_dim]`): the current normalized observations;
//! - `runner.noise` (F32 `[num_envs * action_dim]`) and `runner.noise_fresh` (U8
//!   `[num_envs]`) when the exploration noise is correlated (`exploration_correlation > 0`):
//!   each environment's current noise and whether it is drawn afresh at the next step;
//! - metadata `format` = [`CHECKPOINT_FORMAT`], `config` (the run's [`TrainConfig`] as TOML)
//!   and `train_state` (JSON: iteration, total steps, environment count, the learning rate's
//!   bits, the Adam step count);
//! - metadata `app.NAME`: the application's own entries ([`Runner::set_metadata`], e.g. the
//!   complete configuration of the program that trains, so that a lone checkpoint file can be
//!   played); read back with [`app_metadata`].
//!
//! # Resuming from a run directory
//! [`newest_intact`] picks the checkpoint to resume from: the newest one (by its iteration)
//! that reads back whole (safetensors header, checksum, format, configuration), skipping
//! corrupt or partial files such as those a full disk leaves.

use crate::actor_critic::ActorCritic;
use crate::adam::Adam;
use crate::env::VecEnv;
use crate::envs::{rng_from_state, rng_state};
use crate::error::{Result, RlError};
use crate::mlp::{Mlp, MlpConfig};
use crate::normalizer::RunningMeanStd;
use crate::policy::{insert_policy, read_policy};
use crate::runner::{Runner, TrainConfig};
use crate::tensors::{TensorData, TensorFile};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The `format` metadata of checkpoints.
pub const CHECKPOINT_FORMAT: &str = "rl-checkpoint-1";

/// Name of the metadata entry holding [`CHECKPOINT_FORMAT`] (read before the runner exists).
const FORMAT: &str = "format";
/// Name of the metadata entry holding the run's configuration (read before the runner exists).
const CONFIG: &str = "config";
/// Prefix of the application's metadata entries ([`Runner::set_metadata`]).
pub const APP_PREFIX: &str = "app.";

/// The tensors and metadata of a file being written.
#[derive(Default)]
struct Contents {
    tensors: BTreeMap<String, TensorData>,
    meta: BTreeMap<String, String>,
}

impl Contents {
    fn tensor(&mut self, name: impl Into<String>, t: TensorData) {
        self.tensors.insert(name.into(), t);
    }
    fn meta(&mut self, name: impl Into<String>, value: String) {
        self.meta.insert(name.into(), value);
    }
    fn json(&mut self, name: impl Into<String>, value: &impl Serialize) {
        self.meta(name, serde_json::to_string(value).expect("serializable"));
    }
}

/// A runner being restored, with what earlier entries leave for later ones.
struct Restore<'a, E: VecEnv> {
    runner: Runner<E>,
    file: &'a TensorFile,
    /// The Adam step counts of the actor, the critic and the distribution from
    /// `train_state` (the moments come in later entries).
    adam_steps: [u64; 3],
    /// Whether `env.state` restored the environment (otherwise it is reset and `runner.obs`
    /// is not read).
    env_restored: bool,
}

impl<E: VecEnv> Restore<'_, E> {
    fn path(&self) -> &Path {
        self.file.path()
    }
    fn num_envs(&self) -> usize {
        self.runner.env.num_envs()
    }
    fn obs_dim(&self) -> usize {
        self.runner.env.obs_dim()
    }
}

/// One entry of the file (a tensor, a metadata field or a named group of them): its name and
/// both directions.
struct Entry<E: VecEnv> {
    /// The name in the file, or the prefix of a group's names (`policy` labels the export
    /// format's entries, named in [`crate::policy`]).
    name: &'static str,
    /// Adds the entry to the file being written (an optional entry may add nothing).
    save: fn(&Runner<E>, &str, &mut Contents),
    /// Restores the entry into the runner.
    load: fn(&mut Restore<'_, E>, &str) -> Result<()>,
}

/// The entries of a checkpoint, in reading order.
fn entries<E: VecEnv>() -> [Entry<E>; 20] {
    [
        Entry {
            name: FORMAT,
            save: |_, name, out| out.meta(name, CHECKPOINT_FORMAT.into()),
            load: |_, _| Ok(()), // checked by `read_config`
        },
        Entry {
            name: CONFIG,
            save: |r, name, out| out.meta(name, r.config.to_toml()),
            load: |_, _| Ok(()), // read by `read_config` to build the runner
        },
        Entry {
            // The application's entries (`app.NAME`), optional.
            name: APP_PREFIX,
            save: |r, name, out| {
                for (k, v) in &r.metadata {
                    out.meta(format!("{name}{k}"), v.clone());
                }
            },
            load: |c, _| {
                c.runner.metadata = app_metadata(c.file);
                Ok(())
            },
        },
        Entry {
            name: "train_state",
            save: |r, name, out| out.json(name, &TrainState::of(r)),
            load: load_train_state,
        },
        Entry {
            // The export format's entries, named in `crate::policy`.
            name: "policy",
            save: |r, _, out| {
                insert_policy(
                    &r.model.actor,
                    &*r.model.dist,
                    &r.obs_norm,
                    &mut out.tensors,
                    &mut out.meta,
                )
            },
            load: load_policy,
        },
        Entry {
            name: "critic_config",
            save: |r, name, out| out.json(name, r.model.critic.config()),
            load: load_critic_config,
        },
        Entry {
            // Tensors `critic.layers.*`, of the shapes `critic_config` gives.
            name: "critic.",
            save: |r, name, out| r.model.critic.insert_tensors(name, &mut out.tensors),
            load: |c, name| {
                let cfg = c.runner.model.critic.config().clone();
                c.runner.model.critic = Mlp::<f32>::from_tensor_file(c.file, name, &cfg)?;
                Ok(())
            },
        },
        Entry {
            // Exact statistics (var * count is not bit-exact): after the policy's.
            name: "obs_norm.m2",
            save: |r, name, out| out.tensor(name, TensorData::from_f64(&r.obs_norm.stats.m2)),
            load: |c, name| {
                let od = c.obs_dim();
                c.runner.obs_norm.stats.m2 = c.file.non_negative_values::<f64>(name, &[od])?;
                c.runner.obs_norm.refresh();
                Ok(())
            },
        },
        Entry {
            name: "adam.actor",
            save: |r, name, out| save_adam(&r.ppo.adam_actor, name, out),
            load: |c, name| {
                let np = c.runner.model.actor.num_params();
                load_adam(
                    &mut c.runner.ppo.adam_actor,
                    np,
                    c.file,
                    name,
                    c.adam_steps[0],
                )
            },
        },
        Entry {
            name: "adam.critic",
            save: |r, name, out| save_adam(&r.ppo.adam_critic, name, out),
            load: |c, name| {
                let np = c.runner.model.critic.num_params();
                load_adam(
                    &mut c.runner.ppo.adam_critic,
                    np,
                    c.file,
                    name,
                    c.adam_steps[1],
                )
            },
        },
        Entry {
            name: "adam.dist",
            save: |r, name, out| save_adam(&r.ppo.adam_dist, name, out),
            load: |c, name| {
                let np = c.runner.model.dist.params().len();
                load_adam(
                    &mut c.runner.ppo.adam_dist,
                    np,
                    c.file,
                    name,
                    c.adam_steps[2],
                )
            },
        },
        Entry {
            name: "rng.state",
            save: |r, name, out| out.tensor(name, TensorData::from_bytes(&rng_state(&r.rng))),
            load: |c, name| {
                c.runner.rng =
                    rng_from_state(c.file.bytes(name)?).ok_or_else(|| RlError::Resume {
                        path: c.path().into(),
                        message: format!("tensor `{name}` is too short"),
                    })?;
                Ok(())
            },
        },
        Entry {
            name: "runner.ep_return",
            save: |r, name, out| out.tensor(name, TensorData::from_f64(&r.ep_return)),
            load: |c, name| {
                let n = c.num_envs();
                c.runner.ep_return = c.file.values::<f64>(name, &[n])?;
                Ok(())
            },
        },
        Entry {
            // Stored as F64.
            name: "runner.ep_len",
            save: |r, name, out| {
                let lens: Vec<f64> = r.ep_len.iter().map(|&l| l as f64).collect();
                out.tensor(name, TensorData::from_f64(&lens));
            },
            load: |c, name| {
                let n = c.num_envs();
                let lens = c.file.values::<f64>(name, &[n])?;
                c.runner.ep_len = lens.into_iter().map(|v| v as u64).collect();
                Ok(())
            },
        },
        Entry {
            // Count, mean and M2 of the discounted returns, when reward scaling is on.
            name: "reward_scaler.stats",
            save: |r, name, out| {
                if let Some(s) = &r.reward_scaler {
                    let stats = [s.stats.count, s.stats.mean[0], s.stats.m2[0]];
                    out.tensor(name, TensorData::from_f64(&stats));
                }
            },
            load: |c, name| {
                if let Some(s) = &mut c.runner.reward_scaler {
                    let st = c.file.values::<f64>(name, &[3])?;
                    for i in [0, 2] {
                        if st[i] < 0.0 {
                            return Err(RlError::BadValue {
                                path: c.path().into(),
                                name: name.into(),
                                index: i,
                                value: st[i],
                                expected: "a non-negative count and M2 (entries 0 and 2)",
                            });
                        }
                    }
                    s.stats = RunningMeanStd {
                        count: st[0],
                        mean: vec![st[1]],
                        m2: vec![st[2]],
                    };
                }
                Ok(())
            },
        },
        Entry {
            // Each environment's discounted return, when reward scaling is on.
            name: "reward_scaler.returns",
            save: |r, name, out| {
                if let Some(s) = &r.reward_scaler {
                    out.tensor(name, TensorData::from_f64(&s.returns));
                }
            },
            load: |c, name| {
                let n = c.num_envs();
                if let Some(s) = &mut c.runner.reward_scaler {
                    s.returns = c.file.values::<f64>(name, &[n])?;
                }
                Ok(())
            },
        },
        Entry {
            // Present when the environment supports `save_state`.
            name: "env.state",
            save: |r, name, out| {
                if let Some(state) = r.env.save_state() {
                    out.tensor(name, TensorData::from_bytes(&state));
                }
            },
            load: |c, name| {
                if !c.file.contains(name) {
                    return Ok(());
                }
                match c.runner.env.load_state(c.file.bytes(name)?) {
                    Ok(()) => c.env_restored = true,
                    // An environment that saves its state must restore it: a state that does
                    // not fit is an error, not a silent reset.
                    Err(e) if c.runner.env.save_state().is_some() => {
                        return Err(RlError::Resume {
                            path: c.path().into(),
                            message: format!("tensor `{name}`: {e}"),
                        })
                    }
                    Err(_) => {}
                }
                Ok(())
            },
        },
        Entry {
            // Read only when the environment was restored; otherwise the environment is
            // reset and the episodes in progress start afresh.
            name: "runner.obs",
            save: |r, name, out| out.tensor(name, TensorData::from_values(&r.obs, &[r.obs.len()])),
            load: |c, name| {
                let (n, od) = (c.num_envs(), c.obs_dim());
                let r = &mut c.runner;
                if c.env_restored {
                    r.obs = c.file.values::<f32>(name, &[n * od])?;
                } else {
                    let mut raw = vec![0.0; n * od];
                    r.env
                        .reset(r.config.seed.wrapping_add(r.iteration), &mut raw);
                    r.obs_norm.normalize_into(&raw, &mut r.obs);
                    r.ep_return.fill(0.0);
                    r.ep_len.fill(0);
                }
                Ok(())
            },
        },
        Entry {
            // Present when the exploration noise is correlated.
            name: "runner.noise",
            save: |r, name, out| {
                if !r.noise.is_empty() {
                    out.tensor(name, TensorData::from_values(&r.noise, &[r.noise.len()]));
                }
            },
            load: |c, name| {
                if !c.runner.noise.is_empty() {
                    let len = c.runner.noise.len();
                    c.runner.noise = c.file.values::<f32>(name, &[len])?;
                }
                Ok(())
            },
        },
        Entry {
            // One byte (0 or 1) per environment, when the exploration noise is correlated.
            name: "runner.noise_fresh",
            save: |r, name, out| {
                if !r.noise_fresh.is_empty() {
                    let fresh: Vec<u8> = r.noise_fresh.iter().map(|&f| u8::from(f)).collect();
                    out.tensor(name, TensorData::from_bytes(&fresh));
                }
            },
            load: |c, name| {
                if !c.runner.noise_fresh.is_empty() {
                    let n = c.num_envs();
                    let bytes = c.file.bytes(name)?;
                    if bytes.len() != n {
                        return Err(RlError::Shape {
                            path: c.path().into(),
                            name: name.into(),
                            expected: vec![n],
                            found: vec![bytes.len()],
                        });
                    }
                    c.runner.noise_fresh = bytes.iter().map(|&b| b != 0).collect();
                }
                Ok(())
            },
        },
    ]
}

/// The application's metadata entries of a checkpoint (`app.NAME`, see
/// [`Runner::set_metadata`]), by `NAME`.
pub fn app_metadata(file: &TensorFile) -> BTreeMap<String, String> {
    file.meta_names()
        .into_iter()
        .filter_map(|k| {
            let name = k.strip_prefix(APP_PREFIX)?;
            Some((name.to_string(), file.meta_opt(k)?.to_string()))
        })
        .collect()
}

/// The counters of the run (metadata `train_state`, JSON).
#[derive(Serialize, Deserialize)]
struct TrainState {
    iteration: u64,
    total_steps: u64,
    num_envs: usize,
    /// The learning rate's bits (exact in JSON as an integer).
    lr_bits: u64,
    /// Steps of the actor's optimizer (and of all three, in checkpoints written before the
    /// critic could learn alone: `train.actor_warmup_iterations`).
    adam_steps: u64,
    /// Steps of the critic's and the distribution's optimizers when they differ from the
    /// actor's (absent otherwise, and in older checkpoints).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    adam_steps_critic_dist: Option<[u64; 2]>,
}

impl TrainState {
    fn of<E: VecEnv>(r: &Runner<E>) -> Self {
        TrainState {
            iteration: r.iteration,
            total_steps: r.total_steps,
            num_envs: r.env.num_envs(),
            lr_bits: r.ppo.lr.to_bits(),
            adam_steps: r.ppo.adam_actor.steps(),
            adam_steps_critic_dist: {
                let a = r.ppo.adam_actor.steps();
                let cd = [r.ppo.adam_critic.steps(), r.ppo.adam_dist.steps()];
                (cd != [a, a]).then_some(cd)
            },
        }
    }
}

fn load_train_state<E: VecEnv>(c: &mut Restore<'_, E>, name: &str) -> Result<()> {
    let state: TrainState = c.file.meta_json(name)?;
    let n = c.num_envs();
    if state.num_envs != n {
        return Err(RlError::Resume {
            path: c.path().into(),
            message: format!(
                "the checkpoint has {} environments, this environment has {n}",
                state.num_envs
            ),
        });
    }
    c.runner.iteration = state.iteration;
    c.runner.total_steps = state.total_steps;
    c.runner.ppo.lr = f64::from_bits(state.lr_bits);
    let [critic, dist] = state
        .adam_steps_critic_dist
        .unwrap_or([state.adam_steps; 2]);
    c.adam_steps = [state.adam_steps, critic, dist];
    Ok(())
}

/// Replaces the runner's actor, distribution and normalizer with the file's, which must have
/// the shapes the run's configuration and the environment give.
fn load_policy<E: VecEnv>(c: &mut Restore<'_, E>, _name: &str) -> Result<()> {
    let (actor, dist, norm) = read_policy(c.file)?;
    let (od, ad) = (c.obs_dim(), c.runner.env.action_dim());
    if actor.input_dim() != od || dist.action_dim() != ad {
        return Err(RlError::Resume {
            path: c.path().into(),
            message: format!(
                "the checkpoint's policy takes {} observations and gives {} actions, the environment has {od} and {ad} (a checkpoint of another task or environment?)",
                actor.input_dim(),
                dist.action_dim()
            ),
        });
    }
    let built = &c.runner.model;
    if actor.config() != built.actor.config() {
        return Err(RlError::metadata(
            c.path(),
            "actor_config",
            format!(
                "{:?} differs from the network of the checkpoint's `config`: {:?}",
                actor.config(),
                built.actor.config()
            ),
        ));
    }
    if dist.name() != built.dist.name()
        || dist.input_dim() != built.dist.input_dim()
        || dist.params().len() != built.dist.params().len()
    {
        return Err(RlError::metadata(
            c.path(),
            "distribution",
            format!(
                "`{}` differs from the distribution of the checkpoint's `config`: `{}`",
                dist.to_json(),
                built.dist.to_json()
            ),
        ));
    }
    c.runner.model.actor = actor;
    c.runner.model.dist = dist;
    c.runner.obs_norm = norm;
    Ok(())
}

/// Checks that the file's critic is the network the run's configuration gives.
fn load_critic_config<E: VecEnv>(c: &mut Restore<'_, E>, name: &str) -> Result<()> {
    let cfg: MlpConfig = c.file.meta_json(name)?;
    let built = c.runner.model.critic.config();
    if &cfg != built {
        return Err(RlError::metadata(
            c.path(),
            name,
            format!("{cfg:?} differs from the network of the checkpoint's `config`: {built:?}"),
        ));
    }
    Ok(())
}

/// The names of an optimizer's first and second moments.
fn moment_names(name: &str) -> [String; 2] {
    [format!("{name}.m"), format!("{name}.v")]
}

fn save_adam(adam: &Adam<f32>, name: &str, out: &mut Contents) {
    let [m_name, v_name] = moment_names(name);
    let (m, v) = adam.moments();
    out.tensor(m_name, TensorData::from_values(m, &[m.len()]));
    out.tensor(v_name, TensorData::from_values(v, &[v.len()]));
}

/// Restores an optimizer of `np` parameters (its step count from `train_state`).
fn load_adam(
    adam: &mut Adam<f32>,
    np: usize,
    file: &TensorFile,
    name: &str,
    steps: u64,
) -> Result<()> {
    let [m_name, v_name] = moment_names(name);
    let m = file.values::<f32>(&m_name, &[np])?;
    let v = file.non_negative_values::<f32>(&v_name, &[np])?;
    adam.restore(&m, &v, steps);
    Ok(())
}

/// The checkpoint of a runner as safetensors bytes.
pub(crate) fn to_bytes<E: VecEnv>(runner: &Runner<E>) -> Result<Vec<u8>> {
    let mut out = Contents::default();
    for e in entries::<E>() {
        (e.save)(runner, e.name, &mut out);
    }
    crate::tensors::to_bytes(&out.tensors, &out.meta)
}

/// Checks the format and parses the run's configuration.
fn read_config(file: &TensorFile) -> Result<TrainConfig> {
    match file.meta(FORMAT)? {
        CHECKPOINT_FORMAT => {}
        other => {
            return Err(RlError::metadata(
                file.path(),
                FORMAT,
                format!("`{other}`, expected `{CHECKPOINT_FORMAT}`"),
            ))
        }
    }
    TrainConfig::from_toml(file.meta(CONFIG)?)
        .map_err(|e| RlError::metadata(file.path(), CONFIG, e.to_string()))
}

/// Restores a runner from the checkpoint at `path` (see [`Runner::from_checkpoint`]).
pub(crate) fn read<E: VecEnv>(env: E, path: &Path) -> Result<Runner<E>> {
    restore(env, &TensorFile::read(path)?)
}

/// A checkpoint of a run directory that reads back whole, with its iteration.
pub struct IntactCheckpoint {
    /// The file read into memory.
    pub file: TensorFile,
    /// Its training configuration.
    pub config: TrainConfig,
    /// Completed iterations it holds.
    pub iteration: u64,
    /// Environment steps it holds.
    pub total_steps: u64,
    /// Newer checkpoints that did not read back, with why.
    pub skipped: Vec<(std::path::PathBuf, String)>,
}

/// Reads a checkpoint whole and parses what a resume needs first.
fn read_intact(path: &Path) -> Result<(TensorFile, TrainConfig, TrainState)> {
    let file = TensorFile::read(path)?;
    let config = read_config(&file)?;
    let state: TrainState = file.meta_json("train_state")?;
    Ok((file, config, state))
}

/// The newest checkpoint of `checkpoints` (a run directory's `checkpoints/`: `latest` and
/// `iter_NNNNNN.safetensors`) that reads back whole; newer files that are corrupt or partial
/// are skipped and listed. An error when none is intact.
pub fn newest_intact(checkpoints: &Path) -> Result<IntactCheckpoint> {
    let mut numbered: Vec<(u64, std::path::PathBuf)> = match std::fs::read_dir(checkpoints) {
        Ok(dir) => dir
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let name = e.file_name().into_string().ok()?;
                let n = name
                    .strip_prefix("iter_")?
                    .strip_suffix(".safetensors")?
                    .parse()
                    .ok()?;
                Some((n, e.path()))
            })
            .collect(),
        Err(e) => return Err(RlError::io(checkpoints, "read directory", e)),
    };
    numbered.sort_unstable_by_key(|b| std::cmp::Reverse(b.0));
    let mut skipped = Vec::new();
    let latest_path = checkpoints.join("latest.safetensors");
    let latest = if latest_path.exists() {
        match read_intact(&latest_path) {
            Ok(l) => Some(l),
            Err(e) => {
                skipped.push((latest_path.clone(), e.to_string()));
                None
            }
        }
    } else {
        None
    };
    let newest_latest = latest.as_ref().map(|l| l.2.iteration);
    let mut chosen = None;
    for (n, path) in numbered {
        if newest_latest.is_some_and(|k| n <= k) {
            break;
        }
        match read_intact(&path) {
            Ok(c) => {
                chosen = Some(c);
                break;
            }
            Err(e) => skipped.push((path, e.to_string())),
        }
    }
    let Some((file, config, state)) = chosen.or(latest) else {
        let why = if skipped.is_empty() {
            "no checkpoint (checkpoints/latest.safetensors or iter_*.safetensors) to resume from"
                .to_string()
        } else {
            let list: Vec<String> = skipped.iter().map(|(_, e)| e.clone()).collect();
            format!("no checkpoint reads back whole: {}", list.join("; "))
        };
        return Err(RlError::Resume {
            path: checkpoints.into(),
            message: why,
        });
    };
    Ok(IntactCheckpoint {
        file,
        config,
        iteration: state.iteration,
        total_steps: state.total_steps,
        skipped,
    })
}

/// Checks that a checkpoint's networks (hidden sizes, activation, distribution) are those of
/// `expected`, the configuration the run is resumed with; errors name the field (under
/// `prefix`, e.g. `train.`), both values and the checkpoint.
pub fn check_network(
    path: &Path,
    found: &TrainConfig,
    expected: &TrainConfig,
    prefix: &str,
) -> Result<()> {
    let (f, e) = (&found.policy, &expected.policy);
    let differs = |field: &str, a: String, b: String| {
        RlError::Resume {
        path: path.into(),
        message: format!(
            "the checkpoint's network does not match the configuration: `{prefix}policy.{field}` is {a} in the checkpoint but {b} in the configuration (resume with the configuration the run was trained with, or start a new run)"
        ),
    }
    };
    if f.actor_hidden != e.actor_hidden {
        return Err(differs(
            "actor_hidden",
            format!("{:?}", f.actor_hidden),
            format!("{:?}", e.actor_hidden),
        ));
    }
    if f.critic_hidden != e.critic_hidden {
        return Err(differs(
            "critic_hidden",
            format!("{:?}", f.critic_hidden),
            format!("{:?}", e.critic_hidden),
        ));
    }
    if f.activation != e.activation {
        return Err(differs(
            "activation",
            format!("{:?}", f.activation),
            format!("{:?}", e.activation),
        ));
    }
    if f.distribution != e.distribution {
        return Err(differs(
            "distribution",
            format!("{:?}", f.distribution),
            format!("{:?}", e.distribution),
        ));
    }
    Ok(())
}

/// Restores a runner from a checkpoint read into memory.
pub(crate) fn restore<E: VecEnv>(env: E, file: &TensorFile) -> Result<Runner<E>> {
    let config = read_config(file)?;
    // Networks of the configured shapes, overwritten by the file's entries below.
    let mut scratch = ChaCha8Rng::seed_from_u64(config.seed);
    let model = ActorCritic::new(
        env.obs_dim(),
        env.action_dim(),
        &config.policy,
        &mut scratch,
    )?;
    let mut c = Restore {
        runner: Runner::assemble(env, config, model)?,
        file,
        adam_steps: [0; 3],
        env_restored: false,
    };
    for e in entries::<E>() {
        (e.load)(&mut c, e.name)?;
    }
    Ok(c.runner)
}

/// The critic of a checkpoint file (its `critic_config` and `critic.*` tensors), without the
/// environment a full [`read`] needs: for shipping a trained policy's critic beside it
/// ([`Runner::warm_start_critic`]).
pub fn critic(path: &Path) -> Result<Mlp<f32>> {
    let file = TensorFile::read(path)?;
    let config: MlpConfig = file.meta_json("critic_config")?;
    Mlp::from_tensor_file(&file, "critic.", &config)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor_critic::PolicyConfig;
    use crate::envs::Pendulum;
    use crate::mlp::Activation;
    use std::path::PathBuf;

    fn runner() -> Runner<Pendulum> {
        let config = TrainConfig {
            steps_per_env: 4,
            reward_scaling: true,
            progress: false,
            policy: PolicyConfig {
                actor_hidden: vec![4],
                critic_hidden: vec![4],
                activation: Activation::Tanh,
                ..PolicyConfig::default()
            },
            ..TrainConfig::default()
        };
        let mut r = Runner::new(Pendulum::new(2), config).unwrap();
        r.iterate();
        r
    }

    fn contents(r: &Runner<Pendulum>) -> Contents {
        let mut out = Contents::default();
        for e in entries::<Pendulum>() {
            (e.save)(r, e.name, &mut out);
        }
        out
    }

    fn file(c: &Contents) -> TensorFile {
        let bytes = crate::tensors::to_bytes(&c.tensors, &c.meta).unwrap();
        TensorFile::from_bytes(&PathBuf::from("ckpt.safetensors"), &bytes).unwrap()
    }

    /// Every name of the table is distinct.
    #[test]
    fn entry_names_are_distinct() {
        let mut names: Vec<&str> = entries::<Pendulum>().iter().map(|e| e.name).collect();
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n);
    }

    /// Everything the writer writes, the reader reads: without any one tensor or metadata
    /// entry the checkpoint does not load, and the error names what is missing. The one
    /// exception is `env.state`, without which the environment is reset.
    #[test]
    fn every_written_entry_is_read() {
        let r = runner();
        let all = contents(&r);
        assert!(restore(Pendulum::new(2), &file(&all)).is_ok());
        assert!(
            all.tensors.len() > 15 && all.meta.len() == 7,
            "{:?}",
            all.meta.keys()
        );
        for name in all.tensors.keys() {
            let mut c = contents(&r);
            c.tensors.remove(name);
            let res = restore(Pendulum::new(2), &file(&c));
            if name == "env.state" {
                let back = res.unwrap();
                assert_eq!(back.ep_len, vec![0, 0], "a reset starts new episodes");
                continue;
            }
            let e = res
                .err()
                .unwrap_or_else(|| panic!("loads without `{name}`"));
            assert!(e.to_string().contains(name.as_str()), "{name}: {e}");
        }
        for name in all.meta.keys() {
            let mut c = contents(&r);
            c.meta.remove(name);
            let e = restore(Pendulum::new(2), &file(&c))
                .err()
                .unwrap_or_else(|| panic!("loads without `{name}`"));
            assert!(e.to_string().contains(name.as_str()), "{name}: {e}");
        }
    }

    /// Saving a restored runner gives the same tensors and metadata again.
    #[test]
    fn restore_then_save_is_the_identity() {
        let r = runner();
        let a = contents(&r);
        let back = restore(Pendulum::new(2), &file(&a)).unwrap();
        let b = contents(&back);
        assert_eq!(a.tensors, b.tensors);
        assert_eq!(a.meta, b.meta);
        assert_eq!(back.iteration, 1);
    }
}
