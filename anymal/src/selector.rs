//! The behaviour selector: the recovery controller of the seed (its Algorithm 1, after Lee,
//! Hwangbo and Hutter 2019). A categorical policy chooses, every control step, one of three
//! frozen behaviours (self-righting, standing up, walking: the shipped policies), which then
//! acts for that step; a height estimator ([`crate::estimator`]) learned in the same loop
//! replaces the base height, which nothing on the robot measures once it has fallen.
//!
//! Observation (100 values): the locomotion observation ([`crate::locomotion`], 97 values,
//! with the estimated height in place of the true one after the warm-up) and the previous
//! choice as a one-hot vector (all zero at the start of an episode):
//!
//! | range | content |
//! |---|---|
//! | 0..97 | the locomotion observation (command, height, proprioception, previous action) |
//! | 97..100 | previous choice: self-righting, stand-up, walk |
//!
//! Action: one value, the index of the behaviour (the rl crate's categorical distribution).
//! The chosen behaviour sees its own observation row (Table 1), computed from the same state
//! without noise, with the previous joint targets expressed as its own previous action
//! (`(target − reference) / scale`, clipped), and its deterministic action (the mean) becomes
//! the joint targets through its own action reference and scale.
//!
//! Reward (per second, times the control period; [`crate::config::SelectorCosts`]): the
//! linear and yaw-rate tracking rewards of the command, minus the height cost `c_h`, the
//! orientation cost `c_o` and the torque cost. Nothing in it names a behaviour.
//!
//! Episodes never terminate early; they end at the time limit. They start from a random fall
//! (`selector.start_fallen`), a perturbed sitting pose (`start_sitting`) or standing, with a
//! random velocity command, and in training the robot is pushed at random while upright
//! ([`crate::config::PushConfig`]). Outside training every episode starts as
//! `selector.eval_start` says (a fall by default) and the estimate is always in the loop.
//! The controller counts as recovered ([`crate::config::RecoveredConfig`]) when the base is
//! upright and high with no base, hip or thigh contact, held `hold_s`.

use crate::config::{Config, SelectorConfig, TaskKind};
use crate::costs;
use crate::estimator::{self, HeightEstimator};
use crate::locomotion::{self, write_proprioception, Locomotion};
use crate::recovery::{sample_fall, sample_sitting, SELF_RIGHTING, STAND_UP};
use crate::robot::{NJ, NOMINAL_JOINTS};
use crate::sim::SimError;
use crate::task::{
    judge, push, sample_command, EndState, Outcome, RobotState, Task, TaskCtx, Term, Terms,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rl::replay::ReplayMemory;
use std::path::{Path, PathBuf};
use std::sync::RwLock;

/// Number of behaviours.
pub const NB: usize = 3;

/// Observation width of the selector.
pub const OBS_DIM: usize = locomotion::OBS_DIM + NB;

/// Widest observation of a behaviour (locomotion's).
const MAX_OBS: usize = locomotion::OBS_DIM;

/// Widest layer of a behaviour network the one-robot forward pass supports (stack scratch).
const MAX_WIDTH: usize = 512;

/// The reward terms of the selector, in the order they are logged.
pub const TERMS: [Term; 5] = [
    Term::LinVel,
    Term::AngVel,
    Term::Height,
    Term::Orientation,
    Term::Torque,
];

/// One of the behaviours the selector chooses among, in the order of its action's categories.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Behavior {
    /// Self-righting (to the sitting configuration).
    SelfRighting = 0,
    /// Standing up (to the nominal stance).
    StandUp = 1,
    /// Walking (following the velocity command).
    Walk = 2,
}

impl Behavior {
    /// Every behaviour, by category index.
    pub const ALL: [Behavior; NB] = [Behavior::SelfRighting, Behavior::StandUp, Behavior::Walk];

    /// Its name in logs and reports.
    pub fn name(self) -> &'static str {
        match self {
            Behavior::SelfRighting => "self-righting",
            Behavior::StandUp => "stand-up",
            Behavior::Walk => "walk",
        }
    }

    /// The task that trained it.
    pub fn task(self) -> TaskKind {
        match self {
            Behavior::SelfRighting => TaskKind::SelfRighting,
            Behavior::StandUp => TaskKind::StandUp,
            Behavior::Walk => TaskKind::Locomotion,
        }
    }

    /// The behaviour of a categorical action value (rounded, clamped; a non-finite one is
    /// self-righting, the safe choice).
    pub fn of_action(a: f32) -> Behavior {
        if !a.is_finite() {
            return Behavior::SelfRighting;
        }
        Behavior::ALL[(a.round().max(0.0) as usize).min(NB - 1)]
    }

    /// Observation width of the behaviour's own policy.
    pub fn obs_dim(self) -> usize {
        match self {
            Behavior::SelfRighting => crate::recovery::SELF_RIGHTING_OBS_DIM,
            Behavior::StandUp => crate::recovery::STAND_UP_OBS_DIM,
            Behavior::Walk => locomotion::OBS_DIM,
        }
    }

    /// The configuration its actions are offsets from.
    pub fn reference(self) -> &'static [f64; NJ] {
        match self {
            Behavior::SelfRighting => SELF_RIGHTING.goal(),
            Behavior::StandUp => STAND_UP.goal(),
            Behavior::Walk => &NOMINAL_JOINTS,
        }
    }
}

/// Where an episode of the selector starts.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Start {
    /// A random fall (the self-righting task's starts).
    #[default]
    Fallen,
    /// A perturbed sitting pose (the standing-up task's starts).
    Sitting,
    /// Standing (the locomotion task's starts).
    Standing,
}

/// Why the selector cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum SelectorError {
    /// A behaviour's shipped policy cannot be resolved.
    #[error("behaviour `{behavior}` (selector.{field} = \"{name}\"): {source}")]
    Shipped {
        /// The behaviour.
        behavior: &'static str,
        /// The configuration field that names it.
        field: &'static str,
        /// The manifest name.
        name: String,
        /// Why.
        source: Box<crate::shipped::ShippedError>,
    },
    /// A behaviour's policy file cannot be read.
    #[error("behaviour `{behavior}`: cannot load {path}: {source}")]
    Policy {
        /// The behaviour.
        behavior: &'static str,
        /// The policy file.
        path: String,
        /// Why.
        source: Box<rl::RlError>,
    },
    /// A behaviour does not fit the selector (task, sizes, drive or physics).
    #[error("behaviour `{behavior}` ({path}): {detail}")]
    Mismatch {
        /// The behaviour.
        behavior: &'static str,
        /// The file at fault.
        path: String,
        /// What does not fit.
        detail: String,
    },
    /// The height estimator cannot be built or read.
    #[error(transparent)]
    Estimator(#[from] Box<estimator::EstimatorError>),
}

/// A frozen behaviour: its policy (actor, distribution, observation normalization) and the
/// action mapping it was trained with.
#[derive(Debug)]
pub struct Frozen {
    /// Which behaviour.
    pub behavior: Behavior,
    /// Its policy file.
    pub file: PathBuf,
    /// Its manifest name.
    pub name: String,
    policy: rl::policy::Policy,
    action_scale: f64,
    action_clip: f64,
}

impl Frozen {
    /// Loads behaviour `behavior` from `file`, trained with `trained` (its configuration),
    /// and checks that it fits a selector configured by `config`: the task, the observation
    /// and action widths, the drive model and the physics (step, decimation, friction).
    pub fn load(
        behavior: Behavior,
        name: &str,
        file: &Path,
        trained: &Config,
        config: &Config,
    ) -> Result<Self, SelectorError> {
        let b = behavior.name();
        let path = file.display().to_string();
        let mismatch = |detail: String| SelectorError::Mismatch {
            behavior: b,
            path: path.clone(),
            detail,
        };
        if trained.task != behavior.task() {
            return Err(mismatch(format!(
                "trained for task `{}`, expected `{}`",
                trained.task.name(),
                behavior.task().name()
            )));
        }
        let policy = rl::policy::Policy::load(file).map_err(|source| SelectorError::Policy {
            behavior: b,
            path: path.clone(),
            source: Box::new(source),
        })?;
        if policy.obs_dim() != behavior.obs_dim() || policy.action_dim() != NJ {
            return Err(mismatch(format!(
                "a policy of {} observations and {} actions, expected {} and {NJ}",
                policy.obs_dim(),
                policy.action_dim(),
                behavior.obs_dim()
            )));
        }
        if policy.distribution().name() != "gaussian" {
            return Err(mismatch(format!(
                "a `{}` action distribution, expected the Gaussian of joint-target offsets",
                policy.distribution().name()
            )));
        }
        if policy
            .actor()
            .config()
            .sizes()
            .iter()
            .any(|&w| w > MAX_WIDTH)
        {
            return Err(mismatch(format!("layers wider than {MAX_WIDTH}")));
        }
        let (t, c) = (&trained.env, &config.env);
        let drive = (trained.actuator.model_name(), config.actuator.model_name());
        if drive.0 != drive.1 {
            return Err(mismatch(format!(
                "trained on the drive `{}`, the selector simulates `{}` (actuator.model)",
                drive.0, drive.1
            )));
        }
        if t.physics_dt != c.physics_dt || t.decimation != c.decimation || t.friction != c.friction
        {
            return Err(mismatch(format!(
                "trained with physics_dt {}, decimation {}, friction {}; the selector has {}, {}, {}",
                t.physics_dt, t.decimation, t.friction, c.physics_dt, c.decimation, c.friction
            )));
        }
        Ok(Self {
            behavior,
            file: file.to_path_buf(),
            name: name.to_string(),
            policy,
            action_scale: trained.env.action_scale,
            action_clip: trained.env.action_clip,
        })
    }

    /// The action scale it was trained with (`target = reference + scale · a`).
    pub fn action_scale(&self) -> f64 {
        self.action_scale
    }

    /// The action clip it was trained with.
    pub fn action_clip(&self) -> f64 {
        self.action_clip
    }

    /// Its policy (actor, distribution, observation normalization).
    pub fn policy(&self) -> &rl::policy::Policy {
        &self.policy
    }

    /// The behaviour's observation row of robot `r` (noise-free), with the previous joint
    /// targets as its previous action (zero at an episode's first step); returns its width.
    fn observe(&self, r: &mut RobotState, ctx: &TaskCtx, first: bool, out: &mut [f32]) -> usize {
        let saved = r.proprio.action;
        let reference = self.behavior.reference();
        for j in 0..NJ {
            r.proprio.action[j] = if first {
                0.0
            } else {
                ((r.proprio.targets[j] - reference[j]) / self.action_scale)
                    .clamp(-self.action_clip, self.action_clip)
            };
        }
        let mut k = 0;
        match self.behavior {
            Behavior::SelfRighting => write_proprioception(ctx, r, false, false, out, &mut k),
            Behavior::StandUp => write_proprioception(ctx, r, false, true, out, &mut k),
            Behavior::Walk => {
                for i in 0..3 {
                    push(out, &mut k, r.command[i]);
                }
                push(out, &mut k, r.observed_height());
                write_proprioception(ctx, r, false, true, out, &mut k);
            }
        }
        r.proprio.action = saved;
        k
    }

    /// The behaviour's clipped deterministic action for robot `r` (allocation-free).
    fn act(&self, r: &mut RobotState, ctx: &TaskCtx, first: bool) -> [f64; NJ] {
        let mut obs = [0.0f32; MAX_OBS];
        let n = self.observe(r, ctx, first, &mut obs);
        let mut x = [0.0f32; MAX_OBS];
        self.policy
            .obs_normalizer()
            .normalize_into(&obs[..n], &mut x[..n]);
        let (mut s1, mut s2) = ([0.0f32; MAX_WIDTH], [0.0f32; MAX_WIDTH]);
        let mut a = [0.0f32; NJ];
        if let Ok(out) = self.policy.actor().forward_one(&x[..n], &mut s1, &mut s2) {
            self.policy.distribution().mode(out, &mut a);
        }
        let mut clipped = [0.0; NJ];
        for j in 0..NJ {
            let v = f64::from(a[j]);
            clipped[j] = if v.is_finite() {
                v.clamp(-self.action_clip, self.action_clip)
            } else {
                0.0
            };
        }
        clipped
    }
}

/// The selector's memory of one robot.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SelectorMemory {
    /// The behaviour chosen at the last control step (`None` at an episode's start).
    pub choice: Option<Behavior>,
    /// The last estimated height (m).
    pub estimate: f64,
    /// The height estimator's replay memory (training only).
    pub replay: Option<ReplayMemory>,
    /// Choices since the last log, per behaviour.
    pub logged_choices: [u64; NB],
    /// Pushes applied since the robot was made.
    pub pushes: u64,
}

/// What the selector's evaluation adds to an episode's metrics.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SelectorEpisode {
    /// Control steps each behaviour was chosen.
    pub choices: [u32; NB],
    /// Sums of the estimator's absolute error (m) with the robot upright (tilt under 0.5 rad,
    /// at least `recovered.min_height` high), sitting (tilt under 0.5 rad, lower) and fallen.
    pub height_error: [f64; 3],
    /// Steps in each of those classes.
    pub height_steps: [u32; 3],
    /// Control steps after the recovery (from the step that completed its hold).
    pub after_steps: u32,
    /// Sums of `|v_x − v̂_x|`, `|v_y − v̂_y|`, `|ω_z − ω̂_z|` over those steps.
    pub after_error: [f64; 3],
}

/// The height estimator with the generator its replay sampling draws from.
#[derive(Debug)]
struct Learner {
    estimator: HeightEstimator,
    rng: ChaCha8Rng,
    /// Inputs and heights of the last sample (kept to reuse their storage).
    inputs: Vec<f32>,
    heights: Vec<f32>,
    /// Regression errors (non-finite losses) so far.
    failures: u64,
}

/// The saved state of the [`Learner`] (checkpoints).
#[derive(serde::Serialize, serde::Deserialize)]
struct SavedLearner {
    params: Vec<f32>,
    adam_m: Vec<f32>,
    adam_v: Vec<f32>,
    adam_t: u64,
    norm: rl::normalizer::RunningMeanStd,
    steps: u64,
    last_loss: f64,
    rng: Vec<u8>,
    failures: u64,
}

/// The behaviour-selector task (see the module documentation).
#[derive(Debug)]
pub struct Selector {
    behaviors: [Frozen; NB],
    learner: RwLock<Learner>,
}

/// The policies directory of `cfg` (its `policies`, or the shipped one).
pub fn policies_dir(cfg: &SelectorConfig) -> PathBuf {
    if cfg.policies.is_empty() {
        crate::shipped::policies_dir()
    } else {
        PathBuf::from(&cfg.policies)
    }
}

impl Selector {
    /// The selector of `config`: its three behaviours loaded from `selector.policies` (the
    /// shipped policies by default) and checked, and a fresh height estimator.
    pub fn new(config: &Config) -> Result<Self, SelectorError> {
        let cfg = &config.selector;
        let dir = policies_dir(cfg);
        let load = |behavior: Behavior, field: &'static str, name: &str| {
            let shipped =
                crate::shipped::load(&dir, name).map_err(|source| SelectorError::Shipped {
                    behavior: behavior.name(),
                    field,
                    name: name.to_string(),
                    source: Box::new(source),
                })?;
            Frozen::load(
                behavior,
                name,
                &shipped.policy_file,
                &shipped.config,
                config,
            )
        };
        let behaviors = [
            load(Behavior::SelfRighting, "self_righting", &cfg.self_righting)?,
            load(Behavior::StandUp, "stand_up", &cfg.stand_up)?,
            load(Behavior::Walk, "walk", &cfg.walk)?,
        ];
        let e = &cfg.estimator;
        let estimator =
            HeightEstimator::new(&e.hidden, e.lr, config.train.seed).map_err(Box::new)?;
        Ok(Self {
            behaviors,
            learner: RwLock::new(Learner {
                estimator,
                rng: ChaCha8Rng::seed_from_u64(config.train.seed ^ 0x4845_4947_4854),
                inputs: Vec::new(),
                heights: Vec::new(),
                failures: 0,
            }),
        })
    }

    /// The selector of a trained policy: [`Selector::new`] with the height estimator read
    /// from `estimator_file` (an error names the file).
    pub fn with_estimator(config: &Config, estimator_file: &Path) -> Result<Self, SelectorError> {
        let selector = Self::new(config)?;
        selector.set_estimator(HeightEstimator::load(estimator_file).map_err(Box::new)?);
        Ok(selector)
    }

    /// The frozen behaviours, by category index.
    pub fn behaviors(&self) -> &[Frozen; NB] {
        &self.behaviors
    }

    /// A copy of the current height estimator.
    pub fn estimator(&self) -> HeightEstimator {
        self.read().estimator.clone()
    }

    /// Replaces the height estimator (a trained one, read from its file).
    pub fn set_estimator(&self, estimator: HeightEstimator) {
        self.write().estimator = estimator;
    }

    fn read(&self) -> std::sync::RwLockReadGuard<'_, Learner> {
        self.learner.read().unwrap_or_else(|e| e.into_inner())
    }

    fn write(&self) -> std::sync::RwLockWriteGuard<'_, Learner> {
        self.learner.write().unwrap_or_else(|e| e.into_inner())
    }

    /// Whether observations use the estimated height at this point of the run: always
    /// outside training, after the warm-up in training.
    pub fn estimate_in_loop(ctx: &TaskCtx) -> bool {
        match ctx.training_iteration {
            None => true,
            Some(i) => i > ctx.config.selector.estimator.warmup_iterations,
        }
    }

    /// Pushes robot `r` (training): with probability `dt / interval_s` while upright and high,
    /// a horizontal base velocity of random direction and a speed in `push.speed`.
    fn maybe_push(ctx: &TaskCtx, r: &mut RobotState) {
        let p = &ctx.config.selector.push;
        if p.interval_s <= 0.0 || ctx.training_iteration.is_none() {
            return;
        }
        let kin = r.sim.kin;
        if costs::tilt(kin.gravity_base) > 0.5 || kin.height < 0.35 {
            return;
        }
        if r.rng.random::<f64>() >= ctx.dt() / p.interval_s {
            return;
        }
        let speed = if p.speed[1] > p.speed[0] {
            r.rng.random_range(p.speed[0]..p.speed[1])
        } else {
            p.speed[0]
        };
        let angle = r
            .rng
            .random_range(-std::f64::consts::PI..std::f64::consts::PI);
        push_robot(ctx, r, [speed * angle.cos(), speed * angle.sin(), 0.0]);
        if let Some(m) = r.selector.as_mut() {
            m.pushes += 1;
        }
    }
}

/// Adds the world-frame velocity `dv` (m/s) to robot `r`'s base, the joint velocities kept
/// (every body takes `dv`: a push of the robot's total mass times `dv` through its centre of
/// mass), and updates its kinematics.
pub fn push_robot(ctx: &TaskCtx, r: &mut RobotState, dv: [f64; 3]) {
    let rot = r.sim.kin.base_rot;
    // The base velocity of the state is in the base frame: v_b += Rᵀ Δv_w.
    for i in 0..3 {
        let mut x = 0.0;
        for k in 0..3 {
            x += rot[k][i] * dv[k];
        }
        r.sim.v[i] += x;
    }
    r.sim.update_kinematics(&ctx.shared);
}

/// The class of a state for the estimator's errors: 0 upright, 1 sitting, 2 fallen.
pub fn height_class(r: &RobotState, min_height: f64) -> usize {
    if costs::tilt(r.sim.kin.gravity_base) > 0.5 {
        2
    } else if r.sim.kin.height >= min_height {
        0
    } else {
        1
    }
}

/// Whether robot `r` is in the recovered state of `cfg` (upright, high, no base, hip or
/// thigh contact).
pub fn is_recovered(r: &RobotState, cfg: &crate::config::RecoveredConfig) -> bool {
    let s = &r.sim.summary;
    costs::tilt(r.sim.kin.gravity_base) <= cfg.max_tilt
        && r.sim.kin.height >= cfg.min_height
        && !s.base_contact
        && !s.thigh_contact
}

impl Task for Selector {
    fn kind(&self) -> TaskKind {
        TaskKind::BehaviorSelector
    }

    fn obs_dim(&self) -> usize {
        OBS_DIM
    }

    fn action_dim(&self) -> usize {
        1
    }

    fn terms(&self) -> &'static [Term] {
        &TERMS
    }

    fn action_reference(&self) -> &'static [f64; NJ] {
        &NOMINAL_JOINTS
    }

    fn reset(&self, ctx: &TaskCtx, r: &mut RobotState) -> Result<(), SimError> {
        let cfg = &ctx.config.selector;
        let start = if ctx.training_iteration.is_some() {
            let u: f64 = r.rng.random();
            if u < cfg.start_fallen {
                Start::Fallen
            } else if u < cfg.start_fallen + cfg.start_sitting {
                Start::Sitting
            } else {
                Start::Standing
            }
        } else {
            cfg.eval_start
        };
        match start {
            Start::Fallen => sample_fall(ctx, r)?,
            Start::Sitting => sample_sitting(ctx, r)?,
            Start::Standing => Locomotion.reset(ctx, r)?,
        }
        r.command = sample_command(&ctx.config, &mut r.rng);
        r.command_timer = (ctx.config.commands.resample_s / ctx.dt()).round().max(1.0) as u64;
        let m = r.selector.get_or_insert_with(Default::default);
        m.choice = None;
        Ok(())
    }

    fn observe(&self, ctx: &TaskCtx, r: &mut RobotState, noisy: bool, out: &mut [f32]) {
        let mut input = [0.0f32; estimator::INPUT_DIM];
        let noise = (noisy && ctx.config.noise.enabled).then_some(&ctx.config.noise);
        estimator::write_input(r, noise, &mut input);
        let est = self.read().estimator.estimate(&input);
        let est = if est.is_finite() { est } else { 0.0 };
        r.height_estimate = Self::estimate_in_loop(ctx).then_some(est);
        let truth = r.sim.kin.height as f32;
        let training = ctx.training_iteration.is_some();
        let choice = {
            let m = r.selector.get_or_insert_with(Default::default);
            m.estimate = est;
            if training {
                // Made at the robot's first training observation (its only allocation).
                let capacity = ctx.config.selector.estimator.replay_per_robot;
                if m.replay.is_none() {
                    m.replay = ReplayMemory::new(capacity, estimator::INPUT_DIM, 1).ok();
                }
                if let Some(replay) = m.replay.as_mut() {
                    replay.push(&input, &[truth]);
                }
            }
            m.choice
        };
        // The locomotion observation, its previous action the walking behaviour's.
        let walk = &self.behaviors[Behavior::Walk as usize];
        let saved = r.proprio.action;
        if choice.is_some() {
            for j in 0..NJ {
                r.proprio.action[j] = ((r.proprio.targets[j] - NOMINAL_JOINTS[j])
                    / walk.action_scale)
                    .clamp(-walk.action_clip, walk.action_clip);
            }
        }
        Locomotion.observe(ctx, r, noisy, &mut out[..locomotion::OBS_DIM]);
        r.proprio.action = saved;
        for (b, x) in out[locomotion::OBS_DIM..OBS_DIM].iter_mut().enumerate() {
            *x = if choice.map(|c| c as usize) == Some(b) {
                1.0
            } else {
                0.0
            };
        }
    }

    fn targets(&self, ctx: &TaskCtx, r: &mut RobotState, action: &[f32]) -> [f64; NJ] {
        let b = Behavior::of_action(action[0]);
        let first = {
            let m = r.selector.get_or_insert_with(Default::default);
            let first = m.choice.is_none();
            m.choice = Some(b);
            m.logged_choices[b as usize] += 1;
            first
        };
        r.episode.selector.choices[b as usize] += 1;
        let f = &self.behaviors[b as usize];
        let a = f.act(r, ctx, first);
        Self::maybe_push(ctx, r);
        r.proprio.shift(r.sim.joint_pos(), r.sim.joint_vel(), &a);
        let reference = b.reference();
        let mut targets = [0.0; NJ];
        for j in 0..NJ {
            targets[j] = reference[j] + f.action_scale * a[j];
        }
        r.proprio.targets = targets;
        targets
    }

    fn terminated(&self, _ctx: &TaskCtx, _r: &RobotState) -> bool {
        false
    }

    fn reward(&self, ctx: &TaskCtx, r: &RobotState, _terminated: bool, terms: &mut Terms) -> f64 {
        let w = &ctx.config.selector.costs;
        let dt = ctx.dt();
        let kin = &r.sim.kin;
        let cmd = r.command;
        let values = [
            (
                Term::LinVel,
                w.lin_vel
                    * costs::tracking(
                        costs::linear_velocity_error(kin.lin_vel_base, [cmd[0], cmd[1]]),
                        w.lin_vel_scale,
                    ),
            ),
            (
                Term::AngVel,
                w.ang_vel
                    * costs::tracking(
                        costs::angular_velocity_error(kin.ang_vel_base, cmd[2]),
                        w.ang_vel_scale,
                    ),
            ),
            (
                Term::Height,
                -w.height * costs::low_height(kin.height, w.low_height),
            ),
            (
                Term::Orientation,
                -w.orientation * costs::orientation(kin.gravity_base),
            ),
            (Term::Torque, -w.torque * r.sim.summary.torque_sq),
        ];
        let mut sum = 0.0;
        for (t, v) in values {
            terms[t] = v * dt;
            sum += terms[t];
        }
        sum
    }

    /// Judges the step ([`judge`]), then the recovered state's hold, the estimator's error by
    /// class, the tracking after recovery, and the command's timer.
    fn evaluate(&self, ctx: &TaskCtx, r: &mut RobotState) -> Outcome {
        let outcome = judge(self, ctx, r);
        let cfg = &ctx.config.selector;
        let dt = ctx.dt();
        let recovered_before = r.episode.success == Some(true);
        let hold = (cfg.recovered.hold_s / dt).round() as u64;
        let now = is_recovered(r, &cfg.recovered);
        let step = r.steps - 1;
        r.hold.update(now, step, hold, dt, &mut r.episode);
        r.episode.last = EndState {
            tilt: costs::tilt(r.sim.kin.gravity_base),
            max_joint_error: costs::max_joint_angle_distance(r.sim.joint_pos(), &NOMINAL_JOINTS),
            feet_down: crate::recovery::feet_down(r) as u8,
            height: r.sim.kin.height,
        };
        let class = height_class(r, cfg.recovered.min_height);
        let est = r.selector.as_ref().map_or(0.0, |m| m.estimate);
        let e = &mut r.episode.selector;
        e.height_error[class] += (est - r.sim.kin.height).abs();
        e.height_steps[class] += 1;
        if recovered_before {
            let kin = &r.sim.kin;
            e.after_steps += 1;
            e.after_error[0] += (kin.lin_vel_base[0] - r.command[0]).abs();
            e.after_error[1] += (kin.lin_vel_base[1] - r.command[1]).abs();
            e.after_error[2] += (kin.ang_vel_base[2] - r.command[2]).abs();
        }
        r.tick_command(&ctx.config, dt);
        outcome
    }

    /// Algorithm 1's regression: `K` pairs drawn uniformly from all robots' replay memories,
    /// then regression steps on the squared error; the input normalization follows the
    /// samples up to the end of the warm-up.
    fn on_iteration(&self, ctx: &TaskCtx, robots: &mut [RobotState], iteration: u64) {
        let cfg = &ctx.config.selector.estimator;
        let lens: Vec<usize> = robots
            .iter()
            .map(|r| {
                r.selector
                    .as_ref()
                    .and_then(|m| m.replay.as_ref())
                    .map_or(0, ReplayMemory::len)
            })
            .collect();
        let total: usize = lens.iter().sum();
        if total == 0 {
            return;
        }
        let mut guard = self.write();
        let l = &mut *guard;
        let k = cfg.samples;
        l.inputs.resize(k * estimator::INPUT_DIM, 0.0);
        l.heights.resize(k, 0.0);
        let mut starts = Vec::with_capacity(lens.len());
        let mut acc = 0;
        for n in &lens {
            starts.push(acc);
            acc += n;
        }
        for s in 0..k {
            let g = l.rng.random_range(0..total);
            let i = starts.partition_point(|&st| st <= g) - 1;
            let slot = g - starts[i];
            let memory = robots[i]
                .selector
                .as_ref()
                .and_then(|m| m.replay.as_ref())
                .expect("a robot with pairs has a memory");
            let (x, h) = memory.get(slot).expect("slot within the memory");
            l.inputs[s * estimator::INPUT_DIM..(s + 1) * estimator::INPUT_DIM].copy_from_slice(x);
            l.heights[s] = h[0];
        }
        let update_norm = iteration <= cfg.warmup_iterations;
        let Learner {
            estimator,
            inputs,
            heights,
            failures,
            ..
        } = l;
        if estimator
            .train(inputs, heights, cfg.minibatch, update_norm)
            .is_err()
        {
            *failures += 1;
        }
    }

    fn log_scalars(&self, robots: &mut [RobotState], out: &mut rl::env::Scalars) {
        let mut counts = [0u64; NB];
        for r in robots.iter_mut() {
            if let Some(m) = r.selector.as_mut() {
                for (c, x) in counts.iter_mut().zip(m.logged_choices) {
                    *c += x;
                }
                m.logged_choices = [0; NB];
            }
        }
        let total = counts.iter().sum::<u64>().max(1) as f64;
        for b in Behavior::ALL {
            out.add(
                format!("selector/choice_{}", b.name()),
                counts[b as usize] as f64 / total,
            );
        }
        let l = self.read();
        out.add("estimator/loss", l.estimator.last_loss);
        out.add("estimator/steps", l.estimator.steps as f64);
        out.add("estimator/failures", l.failures as f64);
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        let l = self.read();
        let e = &l.estimator;
        let (m, v) = e.regressor.adam.moments();
        let saved = SavedLearner {
            params: e.regressor.mlp.params().to_vec(),
            adam_m: m.to_vec(),
            adam_v: v.to_vec(),
            adam_t: e.regressor.adam.steps(),
            norm: e.norm.stats.clone(),
            steps: e.steps,
            last_loss: e.last_loss,
            rng: rl::envs::rng_state(&l.rng).to_vec(),
            failures: l.failures,
        };
        Some(postcard::to_allocvec(&saved).expect("the estimator state serializes"))
    }

    fn load_state(&self, bytes: &[u8]) -> Result<(), String> {
        let s: SavedLearner =
            postcard::from_bytes(bytes).map_err(|e| format!("cannot be decoded ({e})"))?;
        let mut l = self.write();
        let e = &mut l.estimator;
        if s.params.len() != e.regressor.mlp.num_params() || s.norm.dim() != estimator::INPUT_DIM {
            return Err(format!(
                "a height estimator of {} parameters, this one has {}",
                s.params.len(),
                e.regressor.mlp.num_params()
            ));
        }
        e.regressor.mlp.params_mut().copy_from_slice(&s.params);
        if !e.regressor.adam.restore(&s.adam_m, &s.adam_v, s.adam_t) {
            return Err("the estimator's optimizer state has the wrong size".into());
        }
        e.norm.stats = s.norm;
        e.norm.refresh();
        e.steps = s.steps;
        e.last_loss = s.last_loss;
        l.rng = rl::envs::rng_from_state(&s.rng).ok_or("a short random generator state")?;
        l.failures = s.failures;
        Ok(())
    }
}

/// The estimator file of a selector policy file: `NAME.safetensors` → `NAME.estimator.safetensors`.
pub fn estimator_path(policy_file: &Path) -> PathBuf {
    let stem = policy_file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    policy_file.with_file_name(format!("{stem}.estimator.safetensors"))
}
