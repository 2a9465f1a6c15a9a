//! The task abstraction: what a behaviour observes, how it is rewarded, when its episodes end
//! and where they start. The batched environment ([`crate::env::AnymalEnv`]) is generic over
//! it; the locomotion task is [`crate::locomotion::Locomotion`], the recovery tasks reuse the
//! same pieces.

use crate::config::{Config, TaskKind};
use crate::robot::{NJ, NLEGS};
use crate::sim::{RobotSim, SimError, SimShared};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// What every task sees besides the robot: the shared simulation parts, the configuration and
/// the current curriculum factor.
#[derive(Debug)]
pub struct TaskCtx {
    /// Robot, collision model, ground, terrain and physics settings.
    pub shared: SimShared,
    /// The run's configuration.
    pub config: Config,
    /// Curriculum factor of the regularizing costs (in `(0, 1]`).
    pub curriculum: f64,
    /// The training iteration when the environment is trained (set by the trainer through
    /// `VecEnv::on_iteration`); `None` in evaluation and replays, which draw their starts from
    /// the full distribution.
    pub training_iteration: Option<u64>,
    /// Whether this is a training environment (observation noise on); `false` in evaluation
    /// and replays.
    pub training: bool,
}

impl TaskCtx {
    /// Control period (s).
    pub fn dt(&self) -> f64 {
        self.shared.control_dt()
    }

    /// Control steps per episode.
    pub fn episode_steps(&self) -> u64 {
        (self.config.env.episode_s / self.dt()).round().max(1.0) as u64
    }
}

/// A reward or cost term, by name. Each task lists the terms it uses ([`Task::terms`]); the
/// values of a step are a [`Terms`], indexed by term.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Term {
    /// Linear-velocity tracking reward.
    LinVel,
    /// Yaw-rate tracking reward.
    AngVel,
    /// Height cost.
    Height,
    /// Joint-position cost (to the task's reference configuration).
    JointPosition,
    /// Orientation cost.
    Orientation,
    /// Vertical base velocity cost.
    VerticalVelocity,
    /// Roll and pitch rate cost.
    RollPitchRate,
    /// Torque cost.
    Torque,
    /// Mechanical power cost.
    Power,
    /// Joint-acceleration cost.
    JointAcceleration,
    /// Joint-speed cost.
    JointSpeed,
    /// Body-impulse cost.
    BodyImpulse,
    /// Body-slippage cost.
    BodySlippage,
    /// Foot-slippage cost.
    FootSlippage,
    /// Foot-clearance cost.
    FootClearance,
    /// Self-collision cost.
    SelfCollision,
    /// Action-difference cost.
    ActionDifference,
    /// Air-time reward.
    AirTime,
    /// One-off termination cost.
    Termination,
}

impl Term {
    /// Number of terms.
    pub const COUNT: usize = 19;

    /// Every term, in index order.
    pub const ALL: [Term; Term::COUNT] = [
        Term::LinVel,
        Term::AngVel,
        Term::Height,
        Term::JointPosition,
        Term::Orientation,
        Term::VerticalVelocity,
        Term::RollPitchRate,
        Term::Torque,
        Term::Power,
        Term::JointAcceleration,
        Term::JointSpeed,
        Term::BodyImpulse,
        Term::BodySlippage,
        Term::FootSlippage,
        Term::FootClearance,
        Term::SelfCollision,
        Term::ActionDifference,
        Term::AirTime,
        Term::Termination,
    ];

    /// The name used in logs (`term/<name>`).
    pub fn name(self) -> &'static str {
        match self {
            Term::LinVel => "lin_vel",
            Term::AngVel => "ang_vel",
            Term::Height => "height",
            Term::JointPosition => "joint_position",
            Term::Orientation => "orientation",
            Term::VerticalVelocity => "vertical_velocity",
            Term::RollPitchRate => "roll_pitch_rate",
            Term::Torque => "torque",
            Term::Power => "power",
            Term::JointAcceleration => "joint_acceleration",
            Term::JointSpeed => "joint_speed",
            Term::BodyImpulse => "body_impulse",
            Term::BodySlippage => "body_slippage",
            Term::FootSlippage => "foot_slippage",
            Term::FootClearance => "foot_clearance",
            Term::SelfCollision => "self_collision",
            Term::ActionDifference => "action_difference",
            Term::AirTime => "air_time",
            Term::Termination => "termination",
        }
    }
}

/// The values of the reward terms of one step (or their sums), indexed by [`Term`]; terms a
/// task does not use stay zero.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Terms([f64; Term::COUNT]);

impl std::ops::Index<Term> for Terms {
    type Output = f64;
    fn index(&self, t: Term) -> &f64 {
        &self.0[t as usize]
    }
}

impl std::ops::IndexMut<Term> for Terms {
    fn index_mut(&mut self, t: Term) -> &mut f64 {
        &mut self.0[t as usize]
    }
}

impl Terms {
    /// Adds `other` term by term.
    pub fn add(&mut self, other: &Terms) {
        for (a, b) in self.0.iter_mut().zip(other.0) {
            *a += b;
        }
    }

    /// Sets every term to zero.
    pub fn clear(&mut self) {
        self.0 = [0.0; Term::COUNT];
    }
}

/// Per-episode accumulators of the evaluation metrics.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeMetrics {
    /// Control steps taken.
    pub steps: u64,
    /// Whether the episode ended by termination (a fall).
    pub fell: bool,
    /// Sum of `|v_x − v̂_x|` (m/s).
    pub vx_error: f64,
    /// Sum of `|v_y − v̂_y|` (m/s).
    pub vy_error: f64,
    /// Sum of `|ω_z − ω̂_z|` (rad/s).
    pub yaw_error: f64,
    /// Sum of the mean absolute joint torque (N m).
    pub torque: f64,
    /// Sum of the positive mechanical power (W).
    pub power: f64,
    /// Sum of the horizontal base speed (m/s).
    pub speed: f64,
    /// Sum of the mean slip speed of the feet in contact (m/s).
    pub foot_slip: f64,
    /// Sum of the undiscounted reward.
    pub reward: f64,
    /// Highest joint speed of the episode (rad/s).
    pub max_joint_speed: f64,
    /// Task-specific success (e.g. righted), if the task defines one.
    pub success: Option<bool>,
    /// Time of success (s): when the success state was reached in the hold that confirmed it.
    pub success_time: Option<f64>,
    /// State at the last step (recovery tasks: what a failure looked like).
    pub last: EndState,
    /// The behaviour selector's own figures (zero for the other tasks).
    pub selector: crate::selector::SelectorEpisode,
}

/// The state of a robot at the end of an episode, for telling failure modes apart.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EndState {
    /// Tilt of the base (rad).
    pub tilt: f64,
    /// Largest angle distance of a joint to the task's goal configuration (rad).
    pub max_joint_error: f64,
    /// Feet touching the ground.
    pub feet_down: u8,
    /// Base height above the terrain (m).
    pub height: f64,
}

impl EpisodeMetrics {
    /// Adds one control step of `sim` under `command` with its `reward`.
    pub fn record(&mut self, sim: &RobotSim, command: [f64; 3], reward: f64) {
        let kin = sim.kin;
        let s = sim.summary;
        self.steps += 1;
        self.vx_error += (kin.lin_vel_base[0] - command[0]).abs();
        self.vy_error += (kin.lin_vel_base[1] - command[1]).abs();
        self.yaw_error += (kin.ang_vel_base[2] - command[2]).abs();
        self.torque += s.torque_abs;
        self.power += s.power;
        self.speed += kin.lin_vel_world[0].hypot(kin.lin_vel_world[1]);
        self.foot_slip += s.foot_slip;
        self.max_joint_speed = self.max_joint_speed.max(s.max_joint_speed);
        self.reward += reward;
    }
}

/// The proprioceptive memory every task's observation carries (the seed's Table 1): the last
/// two actions, the joint targets, and the histories of joint position errors and velocities.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Proprio {
    /// Clipped action of the last step.
    pub action: [f64; NJ],
    /// Clipped action of the step before.
    pub prev_action: [f64; NJ],
    /// Joint targets applied during the last step (rad).
    pub targets: [f64; NJ],
    /// Joint position errors `target − q` at the previous two control steps (newest first).
    pub hist_err: [[f64; NJ]; 2],
    /// Joint velocities at the previous two control steps (newest first).
    pub hist_vel: [[f64; NJ]; 2],
}

impl Proprio {
    /// The memory at the start of an episode: histories hold the initial joint state (zero
    /// errors), the targets the initial joint positions, no previous action.
    pub fn start(q: &[f64], qd: &[f64]) -> Self {
        let q: [f64; NJ] = q.try_into().expect("12 joints");
        let qd: [f64; NJ] = qd.try_into().expect("12 joints");
        Self {
            action: [0.0; NJ],
            prev_action: [0.0; NJ],
            targets: q,
            hist_err: [[0.0; NJ]; 2],
            hist_vel: [qd; 2],
        }
    }

    /// Before a control step with action `a` from joint state `(q, qd)`: the current joint
    /// error and velocity become "t−1" for the next observation, `a` the last action.
    pub fn shift(&mut self, q: &[f64], qd: &[f64], a: &[f64; NJ]) {
        self.hist_err[1] = self.hist_err[0];
        self.hist_vel[1] = self.hist_vel[0];
        for j in 0..NJ {
            self.hist_err[0][j] = self.targets[j] - q[j];
            self.hist_vel[0][j] = qd[j];
        }
        self.prev_action = self.action;
        self.action = *a;
    }
}

/// Foot air time and contact memory (locomotion's stepping reward).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gait {
    /// Time since each foot last touched the ground (s).
    pub air_time: [f64; NLEGS],
    /// Foot contact state at the previous step.
    pub prev_contact: [bool; NLEGS],
}

impl Default for Gait {
    fn default() -> Self {
        Self {
            air_time: [0.0; NLEGS],
            prev_contact: [true; NLEGS],
        }
    }
}

impl Gait {
    /// After a control step of `dt` with the feet's contact states `contact`.
    pub fn update(&mut self, contact: &[bool; NLEGS], dt: f64) {
        for leg in 0..NLEGS {
            if contact[leg] {
                self.air_time[leg] = 0.0;
            } else {
                self.air_time[leg] += dt;
            }
            self.prev_contact[leg] = contact[leg];
        }
    }
}

/// Confirms a success state by holding it: success is declared once the state has held for
/// `hold_steps` consecutive control steps, and timed from when that hold began.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Hold {
    /// Consecutive control steps in the success state so far.
    pub steps: u64,
}

impl Hold {
    /// Updates the hold with this step's state (`now`, at control step `step` of the episode)
    /// and the episode's metrics: sets `success` (and its time) when the hold completes.
    pub fn update(
        &mut self,
        now: bool,
        step: u64,
        hold_steps: u64,
        dt: f64,
        m: &mut EpisodeMetrics,
    ) {
        self.steps = if now { self.steps + 1 } else { 0 };
        if m.success != Some(true) {
            if self.steps >= hold_steps.max(1) {
                m.success = Some(true);
                // The hold began at control step `step + 1 − steps`, which ends at
                // `(step + 2 − steps) · dt`.
                m.success_time = Some((step + 2 - self.steps) as f64 * dt);
            } else {
                m.success = Some(false);
            }
        }
    }
}

/// Everything about one robot of the batch: its simulation, random generator, and the state
/// its task keeps (command, proprioceptive memory, gait, success hold, episode metrics). The
/// environment only steps the simulation; the task reads and updates the rest.
#[derive(Clone, Debug)]
pub struct RobotState {
    /// The simulation.
    pub sim: RobotSim,
    /// This robot's random generator (resets, commands, observation noise).
    pub rng: ChaCha8Rng,
    /// Velocity command `(v_x, v_y, ω_z)` in the base frame.
    pub command: [f64; 3],
    /// Control steps until the command is resampled.
    pub command_timer: u64,
    /// Control steps in the current episode.
    pub steps: u64,
    /// Actions, targets and the joint histories.
    pub proprio: Proprio,
    /// Foot air time (locomotion).
    pub gait: Gait,
    /// Success hold (recovery tasks).
    pub hold: Hold,
    /// Per-term sums since the last [`crate::env::AnymalEnv::take_term_sums`].
    pub term_sums: Terms,
    /// Metrics of the current episode.
    pub episode: EpisodeMetrics,
    /// Metrics of the last finished episode (set when an episode ends).
    pub last_episode: Option<EpisodeMetrics>,
    /// Episodes finished by this robot.
    pub episodes_done: u64,
    /// An estimate of the base height used in place of the true height by observations
    /// (the learned height estimator of the recovery controller); `None`: the true height.
    pub height_estimate: Option<f64>,
    /// A shorter time limit (control steps) for the current episode only; cleared when the
    /// next episode starts. Set once at the start of training when `env.stagger_episodes` is
    /// on, so that the episode ends of the robots spread over the episode length.
    pub truncate_at: Option<u64>,
    /// The last falls this robot settled (self-righting training reuses them, see
    /// [`crate::recovery::FallPool`]).
    pub falls: crate::recovery::FallPool,
    /// The behaviour selector's memory of this robot (its last choice, the replay memory of
    /// its height estimator, its episode's counts); `None` for the other tasks.
    pub selector: Option<Box<crate::selector::SelectorMemory>>,
    /// Where the robot walks on a terrain field and how far it got (the rough-terrain task's
    /// curriculum).
    pub terrain: crate::rough::TerrainMemory,
    /// Domain randomisation of this robot: the episode's friction and added base mass, the
    /// push timer ([`crate::randomization`]; untouched when `randomization.enabled` is off).
    pub domain: crate::randomization::DomainState,
}

impl RobotState {
    /// A robot with zeroed histories (call [`Task::reset`] before use).
    pub fn new(sim: RobotSim, rng: ChaCha8Rng) -> Self {
        Self {
            sim,
            rng,
            command: [0.0; 3],
            command_timer: 0,
            steps: 0,
            proprio: Proprio::default(),
            gait: Gait::default(),
            hold: Hold::default(),
            term_sums: Terms::default(),
            episode: EpisodeMetrics::default(),
            last_episode: None,
            episodes_done: 0,
            height_estimate: None,
            truncate_at: None,
            falls: crate::recovery::FallPool::default(),
            selector: None,
            terrain: crate::rough::TerrainMemory::default(),
            domain: crate::randomization::DomainState::default(),
        }
    }

    /// Clears the per-episode state after the simulation was put at its initial state: the
    /// histories hold the initial joint state, the targets the initial joint positions.
    pub fn start_episode(&mut self) {
        self.steps = 0;
        self.truncate_at = None;
        self.proprio = Proprio::start(self.sim.joint_pos(), self.sim.joint_vel());
        self.gait = Gait::default();
        self.hold = Hold::default();
        self.episode = EpisodeMetrics::default();
    }

    /// Uniform noise in `±amplitude`.
    pub fn noise(&mut self, amplitude: f64) -> f64 {
        if amplitude > 0.0 {
            self.rng.random_range(-amplitude..=amplitude)
        } else {
            0.0
        }
    }

    /// The base height the observations use: the estimate if one is set, else the truth.
    pub fn observed_height(&self) -> f64 {
        self.height_estimate.unwrap_or(self.sim.kin.height)
    }

    /// Counts down the command timer of a control step of `dt` and resamples the command when
    /// it runs out.
    pub fn tick_command(&mut self, config: &Config, dt: f64) {
        self.command_timer = self.command_timer.saturating_sub(1);
        if self.command_timer == 0 {
            self.command = sample_command(config, &mut self.rng);
            self.command_timer = (config.commands.resample_s / dt).round().max(1.0) as u64;
        }
    }
}

/// What a control step gave, as the task judged it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outcome {
    /// The step's reward.
    pub reward: f64,
    /// Whether the new state is terminal (a failure).
    pub terminated: bool,
}

/// One MDP over the ANYmal simulation. The environment calls, per control step,
/// [`Task::act`] (before the physics), then [`Task::evaluate`] (after it), then
/// [`Task::reset`] if the episode ended, then [`Task::observe`].
pub trait Task: Send + Sync + std::fmt::Debug {
    /// Which task this is.
    fn kind(&self) -> TaskKind;
    /// Observation width.
    fn obs_dim(&self) -> usize;
    /// The reward terms this task uses, in the order they are logged.
    fn terms(&self) -> &'static [Term];
    /// Starts a new episode: puts the simulation at a sampled initial state (through
    /// [`RobotSim::reset`]), samples the command, and calls [`RobotState::start_episode`].
    fn reset(&self, ctx: &TaskCtx, r: &mut RobotState) -> Result<(), SimError>;
    /// Writes the observation (with noise when `noisy`).
    fn observe(&self, ctx: &TaskCtx, r: &mut RobotState, noisy: bool, out: &mut [f32]);
    /// The configuration the action is an offset from (`target = reference + scale · a`).
    fn action_reference(&self) -> &'static [f64; NJ];
    /// Before the physics of a control step with the clipped action `a`: shifts the
    /// proprioceptive memory and writes the joint targets.
    fn act(&self, ctx: &TaskCtx, r: &mut RobotState, a: &[f64; NJ], targets: &mut [f64; NJ]) {
        r.proprio.shift(r.sim.joint_pos(), r.sim.joint_vel(), a);
        let s = ctx.config.env.action_scale;
        let reference = self.action_reference();
        for j in 0..NJ {
            targets[j] = reference[j] + s * a[j];
        }
        r.proprio.targets = *targets;
    }
    /// Width of the policy's action: 12 joint-target offsets, unless the task turns its
    /// action into targets otherwise ([`Task::targets`]).
    fn action_dim(&self) -> usize {
        NJ
    }
    /// Before the physics of a control step: the joint targets for the policy's raw `action`
    /// ([`Task::action_dim`] values). The default clips each component to `env.action_clip`
    /// (a non-finite one becomes 0) and calls [`Task::act`]; the behaviour selector runs the
    /// chosen frozen behaviour instead.
    fn targets(&self, ctx: &TaskCtx, r: &mut RobotState, action: &[f32]) -> [f64; NJ] {
        let clip = ctx.config.env.action_clip;
        let mut a = [0.0; NJ];
        for j in 0..NJ {
            let x = action[j] as f64;
            a[j] = if x.is_finite() {
                x.clamp(-clip, clip)
            } else {
                0.0
            };
        }
        let mut targets = [0.0; NJ];
        self.act(ctx, r, &a, &mut targets);
        targets
    }
    /// At the start of training iteration `iteration` (after the curriculum update), with all
    /// robots: a task that learns something beside the policy (the selector's height
    /// estimator) does it here. The default does nothing.
    fn on_iteration(&self, _ctx: &TaskCtx, _robots: &mut [RobotState], _iteration: u64) {}
    /// Adds the task's own per-iteration scalars to the logs. The default adds none.
    fn log_scalars(&self, _robots: &mut [RobotState], _out: &mut rl::env::Scalars) {}
    /// What the task has learned beside the policy, for checkpoints (`None`: nothing).
    fn save_state(&self) -> Option<Vec<u8>> {
        None
    }
    /// Restores [`Task::save_state`]'s bytes.
    fn load_state(&self, _bytes: &[u8]) -> Result<(), String> {
        Ok(())
    }
    /// Whether the state is terminal (a failure).
    fn terminated(&self, ctx: &TaskCtx, r: &RobotState) -> bool;
    /// Reward of the step just taken, given whether it `terminated`; writes each term
    /// (already weighted and multiplied by the control period) into `terms` and returns
    /// the reward.
    fn reward(&self, ctx: &TaskCtx, r: &RobotState, terminated: bool, terms: &mut Terms) -> f64;
    /// After the physics of a control step: judges it and updates the task's state of the
    /// robot. The default is [`judge`]; tasks that keep more state call it and add their own
    /// bookkeeping.
    fn evaluate(&self, ctx: &TaskCtx, r: &mut RobotState) -> Outcome {
        judge(self, ctx, r)
    }
}

/// The judgement every task makes of a control step: termination (once), the reward and its
/// terms (added to the robot's term sums), and the step's episode metrics.
pub fn judge<T: Task + ?Sized>(task: &T, ctx: &TaskCtx, r: &mut RobotState) -> Outcome {
    let terminated = task.terminated(ctx, r);
    let mut terms = Terms::default();
    let reward = task.reward(ctx, r, terminated, &mut terms);
    r.term_sums.add(&terms);
    let command = r.command;
    r.episode.record(&r.sim, command, reward);
    Outcome { reward, terminated }
}

/// Writes `x` as f32 into `out[*k]` and advances `k`.
#[inline]
pub fn push(out: &mut [f32], k: &mut usize, x: f64) {
    out[*k] = x as f32;
    *k += 1;
}

/// Samples a velocity command from the configured ranges (a fraction are all zero).
pub fn sample_command(config: &Config, rng: &mut ChaCha8Rng) -> [f64; 3] {
    let c = &config.commands;
    if rng.random::<f64>() < c.zero_fraction {
        return [0.0; 3];
    }
    let mut u = |r: [f64; 2]| {
        if r[1] > r[0] {
            rng.random_range(r[0]..=r[1])
        } else {
            r[0]
        }
    };
    [u(c.vx), u(c.vy), u(c.yaw_rate)]
}

/// Puts a robot with the given joint angles on the ground: base at `(x, y)` with yaw `yaw`,
/// height chosen so that the lowest foot (sphere) is `clearance` above the terrain.
pub fn place_on_ground(
    shared: &SimShared,
    sim: &mut RobotSim,
    xy: [f64; 2],
    yaw: f64,
    joints: &[f64; NJ],
    base_velocity: [f64; 6],
    clearance: f64,
) -> Result<(), SimError> {
    let robot = &shared.robot;
    let mut q = robot.configuration([xy[0], xy[1], 0.0], joints);
    q[3] = 0.0;
    q[4] = 0.0;
    q[5] = (0.5 * yaw).sin();
    q[6] = (0.5 * yaw).cos();
    let mut v = [0.0; 18];
    v[..6].copy_from_slice(&base_velocity);
    sim.reset(shared, &q, &v)?;
    // Lowest foot relative to the terrain, with the base at height 0.
    let lowest = (0..NLEGS)
        .map(|l| sim.kin.foot_height[l])
        .fold(f64::INFINITY, f64::min);
    q[2] = -lowest + robot.foot_radius - 0.0225 + clearance;
    sim.reset(shared, &q, &v)
}
