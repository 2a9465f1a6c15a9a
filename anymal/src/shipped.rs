//! The trained policies that ship in the repository (`policies/`): a manifest
//! (`policies/manifest.toml`) lists each policy with the command and commit that trained it and
//! its evaluation figures; each policy is a policy file (`NAME.safetensors`, the `rl` crate's
//! policy format: actor, action distribution, observation normalization) beside the full
//! configuration it was trained with (`NAME.toml`), so it is played and evaluated with its own
//! drive model, observation and action definitions whatever today's defaults are.
//!
//! The directory is `$ANYMAL_POLICIES` if set, else the repository's `policies/` (found from
//! this crate's source directory at build time), else `./policies`.

use crate::config::{Config, ConfigError, TaskKind};
use actuator::ActuatorConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Why a shipped policy cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ShippedError {
    /// The manifest cannot be read or parsed.
    #[error("shipped-policy manifest {path}: {detail}")]
    Manifest {
        /// The manifest file.
        path: String,
        /// What is wrong.
        detail: String,
    },
    /// No policy of that name is listed.
    #[error("no shipped policy `{name}` in {path} (shipped: {available})")]
    Unknown {
        /// The requested name.
        name: String,
        /// The manifest file.
        path: String,
        /// The names it lists.
        available: String,
    },
    /// A file of a listed policy is missing.
    #[error("shipped policy `{name}`: {path} does not exist")]
    Missing {
        /// The policy.
        name: String,
        /// The missing file.
        path: String,
    },
    /// The policy's configuration is of another task than the manifest says.
    #[error("shipped policy `{name}`: {path} configures task `{found}`, but the manifest lists it as `{expected}`")]
    WrongTask {
        /// The policy.
        name: String,
        /// Its configuration file.
        path: String,
        /// The task in the file.
        found: String,
        /// The task in the manifest.
        expected: String,
    },
    /// The policy's configuration drives the joints with another model than the manifest says.
    #[error("shipped policy `{name}`: {path} configures the drive `{found}`, but the manifest lists `{expected}`")]
    WrongDrive {
        /// The policy.
        name: String,
        /// Its configuration file.
        path: String,
        /// The drive model in the file.
        found: String,
        /// The drive model in the manifest.
        expected: String,
    },
    /// The policy's configuration file is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// One entry of the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestEntry {
    /// The policy's name (`locomotion`, `high-speed`, `self-righting`, `stand-up`).
    pub name: String,
    /// Its task.
    pub task: TaskKind,
    /// The drive model it was trained with (`pd`, `anydrive-lstm`, ...; its configuration's
    /// `actuator.model`).
    pub drive: String,
    /// The policy file, relative to the manifest.
    pub file: String,
    /// The full training configuration, relative to the manifest.
    pub config: String,
    /// The exact command that trained it.
    pub command: String,
    /// The commit of this repository it was trained at.
    pub commit: String,
    /// Training iterations.
    pub iterations: u64,
    /// Environment steps of the training.
    pub env_steps: u64,
    /// Wall-clock minutes of the training, and on how many threads.
    pub wall_minutes: f64,
    /// Threads of the training.
    pub threads: usize,
    /// The evaluation command.
    pub eval_command: String,
    /// The evaluation's figures (name to value), as `eval` printed them.
    pub eval: toml::Table,
    /// The critic that trained with the policy (an rl MLP file, relative to the manifest), for
    /// runs that start from the policy ([`start_critic`]); absent for policies whose critic was
    /// not kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critic: Option<String>,
}

/// The manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The policies.
    pub policy: Vec<ManifestEntry>,
}

/// A shipped policy resolved to its files and configuration.
#[derive(Clone, Debug)]
pub struct Shipped {
    /// Its manifest entry.
    pub entry: ManifestEntry,
    /// The policy file.
    pub policy_file: PathBuf,
    /// The configuration it was trained with.
    pub config: Config,
    /// The critic file of the manifest entry, if it has one.
    pub critic_file: Option<PathBuf>,
}

/// A policy that a run cannot start from (`rough.warm_start`, `self_righting.init_policy`).
#[derive(Debug, thiserror::Error)]
#[error("{field}: {detail}")]
pub struct StartPolicyError {
    /// The configuration field that names the policy.
    pub field: &'static str,
    /// What is wrong and what was expected.
    pub detail: String,
}

/// The policy a run of `config` starts from, named by its field `field` whose value is
/// `name`: `None` when `name` is empty; otherwise the shipped policy of that name (in
/// [`policies_dir`]) or the policy file at that path. A shipped one must be a `task` policy
/// trained with this run's drive; every one must read `obs_dim` observations (the prefix of
/// this run's observation a warm start keeps) and write this run's 12 joint actions.
pub fn start_policy(
    config: &Config,
    field: &'static str,
    name: &str,
    task: TaskKind,
    obs_dim: usize,
) -> Result<Option<(PathBuf, rl::policy::Policy)>, StartPolicyError> {
    let name = name.trim();
    if name.is_empty() {
        return Ok(None);
    }
    let err = |detail: String| StartPolicyError { field, detail };
    let file = if !names_shipped(name) {
        Path::new(name).to_path_buf()
    } else {
        let shipped = load(&policies_dir(), name).map_err(|e| err(e.to_string()))?;
        if shipped.config.task != task {
            return Err(err(format!(
                "the shipped policy `{name}` is a {} policy, expected a {} one",
                shipped.config.task.name(),
                task.name()
            )));
        }
        if !drive_admits(&shipped.config.actuator, &config.actuator) {
            let (trained, run) = (&shipped.config.actuator, &config.actuator);
            let torque = |c: &ActuatorConfig| {
                c.limits()
                    .map_or("none".to_string(), |l| format!("{} N m", l.max_torque))
            };
            return Err(err(if trained.model_name() == run.model_name() {
                format!(
                    "the shipped policy `{name}` was trained with other parameters of the {} drive (a run may raise its torque limit, {} when trained, {} in this run, and change nothing else)",
                    run.model_name(),
                    torque(trained),
                    torque(run)
                )
            } else {
                format!(
                    "the shipped policy `{name}` was trained with the {} drive, this run uses {}",
                    trained.model_name(),
                    run.model_name()
                )
            }));
        }
        shipped.policy_file
    };
    let policy = rl::policy::Policy::load(&file).map_err(|e| err(e.to_string()))?;
    let nj = crate::robot::NJ;
    if policy.obs_dim() != obs_dim || policy.action_dim() != nj {
        return Err(err(format!(
            "{}: expected a {} policy of {obs_dim} observations and {nj} actions, found {} and {}",
            file.display(),
            task.name(),
            policy.obs_dim(),
            policy.action_dim()
        )));
    }
    Ok(Some((file, policy)))
}

/// Whether a policy trained with the drive `trained` may start a run driven by `run`: the
/// same model and parameters, except that the run's torque limit may be higher. The limit
/// only clamps the drive's torque, so wherever the policy's torques stayed under its own
/// limit the stronger drive moves the joints exactly as the one it was trained with (the
/// rough-terrain task takes ANYmal C's 80 N m, its flat warm start was trained at 40).
pub fn drive_admits(trained: &ActuatorConfig, run: &ActuatorConfig) -> bool {
    // The run's drive with its torque limit lowered to the trained one must be the trained
    // drive itself.
    let mut narrowed = run.clone();
    if let (Some(l), Some(t)) = (narrowed.limits_mut(), trained.limits()) {
        if l.max_torque >= t.max_torque {
            l.max_torque = t.max_torque;
        }
    }
    narrowed == *trained
}

/// The directory of the shipped policies (see the module documentation).
pub fn policies_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("ANYMAL_POLICIES") {
        return PathBuf::from(d);
    }
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies");
    if repo.is_dir() {
        return repo;
    }
    PathBuf::from("policies")
}

/// Reads the manifest of `dir`.
pub fn read_manifest(dir: &Path) -> Result<Manifest, ShippedError> {
    let path = dir.join("manifest.toml");
    let err = |detail: String| ShippedError::Manifest {
        path: path.display().to_string(),
        detail,
    };
    let text = std::fs::read_to_string(&path).map_err(|e| err(e.to_string()))?;
    toml::from_str(&text).map_err(|e| err(e.to_string().trim().replace('\n', " ")))
}

/// The shipped policy `name` of `dir`, with its files checked and its configuration read.
pub fn load(dir: &Path, name: &str) -> Result<Shipped, ShippedError> {
    let manifest = read_manifest(dir)?;
    let entry = manifest
        .policy
        .iter()
        .find(|e| e.name == name)
        .cloned()
        .ok_or_else(|| ShippedError::Unknown {
            name: name.to_string(),
            path: dir.join("manifest.toml").display().to_string(),
            available: manifest
                .policy
                .iter()
                .map(|e| e.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })?;
    resolve_entry(dir, entry)
}

/// Checks the files of `entry` (relative to `dir`) and reads its configuration.
pub fn resolve_entry(dir: &Path, entry: ManifestEntry) -> Result<Shipped, ShippedError> {
    let policy_file = dir.join(&entry.file);
    let config_file = dir.join(&entry.config);
    let critic_file = entry.critic.as_ref().map(|c| dir.join(c));
    for f in [&policy_file, &config_file].into_iter().chain(&critic_file) {
        if !f.is_file() {
            return Err(ShippedError::Missing {
                name: entry.name.clone(),
                path: f.display().to_string(),
            });
        }
    }
    let config = Config::from_file(&config_file)?;
    if config.task != entry.task {
        return Err(ShippedError::WrongTask {
            name: entry.name.clone(),
            path: config_file.display().to_string(),
            found: config.task.name().to_string(),
            expected: entry.task.name().to_string(),
        });
    }
    if config.actuator.model_name() != entry.drive {
        return Err(ShippedError::WrongDrive {
            name: entry.name.clone(),
            path: config_file.display().to_string(),
            found: config.actuator.model_name().to_string(),
            expected: entry.drive.clone(),
        });
    }
    Ok(Shipped {
        entry,
        policy_file,
        config,
        critic_file,
    })
}

/// Whether a start policy's configured `name` (trimmed, not empty) names a shipped policy
/// rather than a policy file (a `.safetensors` path or an existing file).
fn names_shipped(name: &str) -> bool {
    let path = Path::new(name);
    !(path.extension().is_some_and(|e| e == "safetensors") || path.is_file())
}

/// The critic a run starts from beside its start policy (see [`start_policy`]; `field` and
/// `name` as there): the critic of the shipped policy `name` when its manifest entry has one,
/// `None` for an empty name, a policy file or a shipped policy without a critic. It must read
/// at most `obs_dim` observations (a prefix of this run's, as for the actor) and give one
/// value.
pub fn start_critic(
    field: &'static str,
    name: &str,
    obs_dim: usize,
) -> Result<Option<(PathBuf, rl::mlp::Mlp<f32>)>, StartPolicyError> {
    let name = name.trim();
    if name.is_empty() || !names_shipped(name) {
        return Ok(None);
    }
    let err = |detail: String| StartPolicyError { field, detail };
    let shipped = load(&policies_dir(), name).map_err(|e| err(e.to_string()))?;
    let Some(file) = shipped.critic_file else {
        return Ok(None);
    };
    let critic = rl::mlp::Mlp::<f32>::load(&file)
        .map_err(|e| err(format!("the critic of `{name}`: {e}")))?;
    let sizes = critic.config().sizes();
    if sizes[0] > obs_dim || sizes.last() != Some(&1) {
        return Err(err(format!(
            "{}: expected a critic of at most {obs_dim} observations and one value, found {} and {}",
            file.display(),
            sizes[0],
            sizes.last().copied().unwrap_or(0)
        )));
    }
    Ok(Some((file, critic)))
}
