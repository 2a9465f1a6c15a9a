//! The configuration of an `anymal` run: every field has an embedded default (so `anymal train`
//! needs no file), a TOML file overrides any subset of fields, and unknown fields are rejected
//! with their name.

use crate::terrain::TerrainConfig;
use actuator::ActuatorConfig;
use rl::runner::TrainConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Which task (MDP) a run trains.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    /// Follow velocity commands (the default).
    #[default]
    Locomotion,
    /// From a random fall to sitting upright.
    SelfRighting,
    /// From sitting to the nominal stance.
    StandUp,
    /// Choose among the behaviours (the seed's Algorithm 1).
    BehaviorSelector,
    /// Follow velocity commands over rough terrain: a terrain curriculum, a height scan in
    /// the observation, domain randomisation ([`crate::rough`]).
    LocomotionRough,
}

impl TaskKind {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::Locomotion => "locomotion",
            TaskKind::SelfRighting => "self-righting",
            TaskKind::StandUp => "stand-up",
            TaskKind::BehaviorSelector => "behavior-selector",
            TaskKind::LocomotionRough => "locomotion-rough",
        }
    }

    /// Every task, in the order `--help` lists them.
    pub const ALL: [TaskKind; 5] = [
        TaskKind::Locomotion,
        TaskKind::LocomotionRough,
        TaskKind::SelfRighting,
        TaskKind::StandUp,
        TaskKind::BehaviorSelector,
    ];

    /// Parses a task name.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == s)
    }
}

/// The simulated environment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// Number of robots simulated in parallel.
    #[schemars(extend("range" = "[1, 1000000]"))]
    pub num_envs: usize,
    /// Physics time step (s).
    #[schemars(extend("range" = "(0, 0.02]", "unit" = "s"))]
    pub physics_dt: f64,
    /// Physics steps per control step (control period = `physics_dt * decimation`).
    #[schemars(extend("range" = "[1, 100]"))]
    pub decimation: usize,
    /// Episode length (s); reaching it is a truncation.
    #[schemars(extend("range" = "(0, 3600]", "unit" = "s"))]
    pub episode_s: f64,
    /// Joint targets are `nominal + action_scale * action` (rad).
    #[schemars(extend("range" = "(0, 10]", "unit" = "rad"))]
    pub action_scale: f64,
    /// Actions are clipped to `±action_clip` before scaling.
    #[schemars(extend("range" = "(0, 100]"))]
    pub action_clip: f64,
    /// Ground friction coefficient.
    #[schemars(extend("range" = "[0, 10]"))]
    pub friction: f64,
    /// Simulate collisions between the robot's own bodies.
    pub self_collision: bool,
    /// Base height below which an episode terminates (m).
    #[schemars(extend("range" = "[-1, 2]", "unit" = "m"))]
    pub min_base_height: f64,
    /// Amplitude of the uniform joint-angle perturbation at reset (rad).
    #[schemars(extend("range" = "[0, pi]", "unit" = "rad"))]
    pub reset_joint_noise: f64,
    /// Amplitude of the uniform base-velocity perturbation at reset (m/s and rad/s).
    #[schemars(extend("range" = "[0, 100]", "unit" = "m/s, rad/s"))]
    pub reset_velocity_noise: f64,
    /// Spread the episode ends in training: when the trainer starts (its first
    /// `VecEnv::on_iteration`), each robot's current episode gets a time limit drawn uniformly
    /// in `[1, episode steps]`; later episodes have the full length. For tasks without
    /// terminations (the recovery tasks), whose robots would otherwise all reset together.
    pub stagger_episodes: bool,
    /// Convergence tolerance of the contact solver (the bisection method's Gauss-Seidel
    /// sweeps stop when no impulse changes by more than this, in contact velocity).
    #[schemars(extend("range" = "(0, 1]", "unit" = "m/s"))]
    pub solver_tolerance: f64,
    /// Most Gauss-Seidel sweeps of the contact solver per physics step.
    #[schemars(extend("range" = "[1, 100000]"))]
    pub solver_max_sweeps: usize,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            num_envs: 1024,
            physics_dt: 0.0025,
            decimation: 4,
            episode_s: 10.0,
            action_scale: 0.5,
            action_clip: 4.0,
            friction: 0.8,
            self_collision: false,
            min_base_height: 0.35,
            reset_joint_noise: 0.1,
            reset_velocity_noise: 0.2,
            stagger_episodes: false,
            solver_tolerance: 1e-9,
            solver_max_sweeps: 200,
        }
    }
}

/// Ranges of the velocity commands `(v_x, v_y, ω_z)` in the base frame, sampled uniformly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct CommandConfig {
    /// Forward velocity range (m/s).
    #[schemars(extend("range" = "[-10, 10]", "unit" = "m/s", "ordered" = true))]
    pub vx: [f64; 2],
    /// Lateral velocity range (m/s).
    #[schemars(extend("range" = "[-10, 10]", "unit" = "m/s", "ordered" = true))]
    pub vy: [f64; 2],
    /// Yaw-rate range (rad/s).
    #[schemars(extend("range" = "[-10, 10]", "unit" = "rad/s", "ordered" = true))]
    pub yaw_rate: [f64; 2],
    /// Commands are resampled after this long inside an episode (s).
    #[schemars(extend("range" = "(0, 3600]", "unit" = "s"))]
    pub resample_s: f64,
    /// Fraction of commands that are "stand still" (all zero).
    #[schemars(extend("range" = "[0, 1]"))]
    pub zero_fraction: f64,
}

impl Default for CommandConfig {
    fn default() -> Self {
        Self {
            vx: [-1.0, 1.2],
            vy: [-0.5, 0.5],
            yaw_rate: [-1.0, 1.0],
            resample_s: 5.0,
            zero_fraction: 0.1,
        }
    }
}

/// Observation noise (uniform in `±amplitude`), applied in training only.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseConfig {
    /// Add noise to the observations during training.
    pub enabled: bool,
    /// Base linear velocity (m/s).
    #[schemars(extend("range" = "[0, 100]", "unit" = "m/s"))]
    pub lin_vel: f64,
    /// Base angular velocity (rad/s).
    #[schemars(extend("range" = "[0, 100]", "unit" = "rad/s"))]
    pub ang_vel: f64,
    /// Gravity direction (unit vector components).
    #[schemars(extend("range" = "[0, 1]"))]
    pub gravity: f64,
    /// Joint positions (rad).
    #[schemars(extend("range" = "[0, pi]", "unit" = "rad"))]
    pub joint_pos: f64,
    /// Joint velocities (rad/s).
    #[schemars(extend("range" = "[0, 1000]", "unit" = "rad/s"))]
    pub joint_vel: f64,
    /// Base height (m).
    #[schemars(extend("range" = "[0, 10]", "unit" = "m"))]
    pub height: f64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            lin_vel: 0.2,
            ang_vel: 0.25,
            gravity: 0.05,
            joint_pos: 0.05,
            joint_vel: 0.5,
            height: 0.02,
        }
    }
}

/// Coefficients of the reward and cost terms (see [`crate::costs`]); every term is multiplied
/// by the control period, so coefficients are per second.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Linear-velocity tracking reward.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub lin_vel: f64,
    /// Kernel width of the linear-velocity error (m/s).
    #[schemars(extend("range" = "(0, 100]", "unit" = "m/s"))]
    pub lin_vel_scale: f64,
    /// Yaw-rate tracking reward.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub ang_vel: f64,
    /// Kernel width of the yaw-rate error (rad/s).
    #[schemars(extend("range" = "(0, 100]", "unit" = "rad/s"))]
    pub ang_vel_scale: f64,
    /// Height cost.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub height: f64,
    /// Target base height of the height cost (m).
    #[schemars(extend("range" = "[0, 2]", "unit" = "m"))]
    pub height_target: f64,
    /// Joint-position cost (to the task's reference configuration).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub joint_position: f64,
    /// Orientation cost.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub orientation: f64,
    /// Vertical base velocity cost (`v_z²`).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub vertical_velocity: f64,
    /// Roll and pitch rate cost (`ω_x² + ω_y²`).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub roll_pitch_rate: f64,
    /// Torque cost.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub torque: f64,
    /// Mechanical power cost.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub power: f64,
    /// Joint-acceleration cost.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub joint_acceleration: f64,
    /// Joint-speed cost.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub joint_speed: f64,
    /// Body-impulse cost (contacts other than the feet).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub body_impulse: f64,
    /// Body-slippage cost.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub body_slippage: f64,
    /// Foot-slippage cost.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub foot_slippage: f64,
    /// Foot-clearance cost.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub foot_clearance: f64,
    /// Clearance height of the swing feet (m).
    #[schemars(extend("range" = "[0, 1]", "unit" = "m"))]
    pub clearance_height: f64,
    /// Self-collision cost.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub self_collision: f64,
    /// Action-difference cost.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub action_difference: f64,
    /// Reward per second of air time of a foot when it lands (encourages stepping).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub air_time: f64,
    /// Air time above which the air-time reward is positive (s).
    #[schemars(extend("range" = "[0, 10]", "unit" = "s"))]
    pub air_time_target: f64,
    /// One-off cost when an episode terminates (falls).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub termination: f64,
    /// Clip each step's reward (all terms but the termination cost) at zero from below, as
    /// legged_gym's `only_positive_rewards` does: a robot then never gains by ending its
    /// episode early to escape the regularizing costs.
    pub only_positive: bool,
    /// Which formulas the terms use: this project's recipe (`default`) or the seed's Table 2
    /// as written (`seed`); docs/anymal.md lists every difference.
    pub formulas: Formulas,
    /// Height under which the seed's height cost `c_h` is 1 (m; `formulas = "seed"`).
    #[schemars(extend("range" = "(0, 2]", "unit" = "m"))]
    pub low_height: f64,
}

/// The formulas of the locomotion reward terms.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Formulas {
    /// This project's recipe: yaw-rate and horizontal-velocity tracking (l2 errors, kernel
    /// normalized to 1), squared joint-position distance, `‖q̇‖²`, summed body impulse per
    /// second, summed squared slip speeds, clamped clearance error.
    #[default]
    Default,
    /// The seed's Table 2 as written: `c_ω = K(|ω − ω̂|₁ / α_a)` and `c_v = K(|v − v̂|₁ / α_l)`
    /// over all three axes, `c_h = 1` under `low_height`, `c_jp = Σ d_φ(φ, φ̂)`, `c_js =
    /// Σ max(|φ̇| − φ̇_lim, 0)²` with the drive's speed limit, `c_bi` the mean impulse of the non-foot contacts, `c_bs` the
    /// mean squared slip of all contacts, `c_fs = Σ ‖v_f‖` over the feet in contact, `c_fc =
    /// Σ (p_f − h_c)² ‖v_f‖` over the swing feet.
    Seed,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            lin_vel: 1.0,
            lin_vel_scale: 0.25,
            ang_vel: 0.5,
            ang_vel_scale: 0.25,
            height: 2.0,
            height_target: 0.45,
            joint_position: 0.05,
            orientation: 1.0,
            vertical_velocity: 2.0,
            roll_pitch_rate: 0.05,
            torque: 2e-5,
            power: 2e-4,
            joint_acceleration: 2.5e-7,
            joint_speed: 1e-4,
            body_impulse: 0.01,
            body_slippage: 0.5,
            foot_slippage: 0.1,
            foot_clearance: 5.0,
            clearance_height: 0.07,
            self_collision: 1.0,
            action_difference: 0.01,
            air_time: 1.0,
            air_time_target: 0.2,
            termination: 2.0,
            only_positive: true,
            formulas: Formulas::Default,
            low_height: 0.35,
        }
    }
}

/// The curriculum on the regularizing costs (Hwangbo et al. 2019): the factor `k` starts at
/// `initial` and becomes `k^rate` after every iteration, approaching 1. The paper starts near
/// 0.3; on CPU budgets we start at 0.03 (0.996 per iteration: 0.5 after about 550 iterations,
/// 0.9 after about 900), because with 0.3 the costs of stepping outweighed the tracking reward
/// and the policy learned to stand still (docs/results.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct CurriculumConfig {
    /// Factor at iteration 0.
    #[schemars(extend("range" = "(0, 1]"))]
    pub initial: f64,
    /// Exponent applied every iteration (`< 1`).
    #[schemars(extend("range" = "(0, 1]"))]
    pub rate: f64,
}

impl Default for CurriculumConfig {
    fn default() -> Self {
        Self {
            initial: 0.03,
            rate: 0.996,
        }
    }
}

impl CurriculumConfig {
    /// The factor after `iteration` iterations: `initial^(rate^iteration)`.
    pub fn factor(&self, iteration: u64) -> f64 {
        self.initial.powf(self.rate.powf(iteration as f64))
    }
}

/// Evaluation during training and by `anymal eval`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// Evaluate every this many training iterations (0: never during training).
    #[schemars(extend("range" = "[0, inf)"))]
    pub every: u64,
    /// Episodes per evaluation during training.
    #[schemars(extend("range" = "[1, 1000000]"))]
    pub episodes: usize,
    /// Episode length of evaluations (s).
    #[schemars(extend("range" = "(0, 3600]", "unit" = "s"))]
    pub episode_s: f64,
    /// Seed of the evaluation episodes.
    #[schemars(extend("range" = "any"))]
    pub seed: u64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            every: 50,
            episodes: 32,
            episode_s: 10.0,
            seed: 12345,
        }
    }
}

/// When a recovery task's goal counts as reached: the state (upright within `max_tilt`, every
/// joint within `max_joint_error` of the goal configuration, all four feet on the ground, the
/// base at least `min_height` above it) held for `hold_s` seconds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SuccessConfig {
    /// Largest angle between the base's z axis and the vertical (rad).
    #[schemars(extend("range" = "[0, pi]", "unit" = "rad"))]
    pub max_tilt: f64,
    /// Largest angle distance `d_φ` of any joint to its goal angle (rad).
    #[schemars(extend("range" = "[0, pi]", "unit" = "rad"))]
    pub max_joint_error: f64,
    /// Smallest base height above the terrain (m; 0 for none).
    #[schemars(extend("range" = "[0, 2]", "unit" = "m"))]
    pub min_height: f64,
    /// How long the state must hold (s).
    #[schemars(extend("range" = "[0, 60]", "unit" = "s"))]
    pub hold_s: f64,
    /// The goal's deadline: evaluations report the fraction of episodes that succeed within it
    /// (s, from the start of the episode).
    #[schemars(extend("range" = "(0, 3600]", "unit" = "s"))]
    pub deadline_s: f64,
}

impl Default for SuccessConfig {
    fn default() -> Self {
        Self {
            max_tilt: 0.35,
            max_joint_error: 0.5,
            min_height: 0.0,
            hold_s: 0.2,
            deadline_s: 3.0,
        }
    }
}

/// Coefficients of a recovery task's costs (per second; the seed's Table 2 formulas, see
/// [`crate::recovery`]). The regularizing ones (torque to action difference) follow the
/// curriculum.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RecoveryCosts {
    /// Height cost `c_h` (1 while the base is under `low_height`).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub height: f64,
    /// Height under which `c_h` is 1 (m).
    #[schemars(extend("range" = "[0, 2]", "unit" = "m"))]
    pub low_height: f64,
    /// Joint-position cost `c_jp = Σ d_φ(φ, φ̂)` to the goal configuration.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub joint_position: f64,
    /// Orientation cost `c_o = ‖(0, 0, −1) − e_g‖`.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub orientation: f64,
    /// Torque cost `‖τ‖²`.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub torque: f64,
    /// Joint-speed cost `Σ max(|φ̇| − φ̇_lim, 0)²`.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub joint_speed: f64,
    /// The joint speed limit `φ̇_lim` (rad/s).
    #[schemars(extend("range" = "[0, 100]", "unit" = "rad/s"))]
    pub joint_speed_limit: f64,
    /// Body-impulse cost: mean impulse of the contacts other than the feet (N s).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub body_impulse: f64,
    /// Body-slippage cost: mean squared slip speed of all contacts ((m/s)²).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub body_slippage: f64,
    /// Self-collision cost: number of colliding body pairs.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub self_collision: f64,
    /// Action-difference cost `‖a_t − a_{t−1}‖²`.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub action_difference: f64,
}

impl Default for RecoveryCosts {
    fn default() -> Self {
        Self {
            height: 0.0,
            low_height: 0.35,
            joint_position: 0.25,
            orientation: 2.0,
            torque: 2e-5,
            joint_speed: 0.02,
            joint_speed_limit: 12.0,
            body_impulse: 0.5,
            body_slippage: 0.5,
            self_collision: 0.5,
            action_difference: 0.02,
        }
    }
}

/// How the base is oriented when a self-righting fall is dropped.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum FallOrientation {
    /// Uniformly random (training and evaluation).
    #[default]
    Random,
    /// On its back (roll π, with ±0.2 rad of noise on roll and pitch).
    Back,
    /// On a side (roll ±π/2, with ±0.2 rad of noise).
    Side,
}

/// The self-righting task: random falls to the sitting configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SelfRightingConfig {
    /// Base orientation of the drop.
    pub orientation: FallOrientation,
    /// Extra drop height above the lowest point touching the ground (m), uniform in the range.
    #[schemars(extend("range" = "[0, 10]", "unit" = "m", "ordered" = true))]
    pub drop_height: [f64; 2],
    /// Hip flexion (HFE) angles of the drop, uniform in `±hfe_range` (rad).
    #[schemars(extend("range" = "[0, 7]", "unit" = "rad"))]
    pub hfe_range: f64,
    /// Knee (KFE) angles of the drop, uniform in `±kfe_range` (rad).
    #[schemars(extend("range" = "[0, 7]", "unit" = "rad"))]
    pub kfe_range: f64,
    /// Longest settling of a drop (s); it ends earlier once the robot is at rest.
    #[schemars(extend("range" = "(0, 60]", "unit" = "s"))]
    pub settle_s: f64,
    /// Training curriculum over the falls (random orientation only): at training iteration
    /// `i` the base of a drop is tilted by at most
    /// `start_tilt + (π − start_tilt) min(1, i / tilt_iterations)` from upright (uniformly
    /// over orientations within that tilt), so that the policy learns to right small tilts
    /// before it meets the back. Evaluation, `play` and `tilt_iterations = 0` draw from all
    /// orientations.
    pub curriculum: FallCurriculum,
    /// Probability that a training reset restarts from one of the falls this robot settled
    /// before ([`crate::recovery::FallPool`]: its last four) instead of dropping a new one, in
    /// `[0, 1)`; 0: every reset drops a new fall. A reused fall is put back at its settled
    /// state and held for 0.05 s, which costs a few control steps instead of the drop and
    /// settling (up to `settle_s`, sometimes several draws). Evaluation and `play` always drop
    /// new falls.
    #[schemars(extend("range" = "[0, 1)"))]
    pub reuse: f64,
    /// Success state (the sitting configuration).
    pub success: SuccessConfig,
    /// Costs.
    pub costs: RecoveryCosts,
    /// The teacher cloned into the actor before PPO (`anymal::teacher`, docs/anymal.md).
    pub teacher: TeacherConfig,
    /// Policy PPO starts from instead of the teacher's clone: the name of a shipped
    /// self-righting policy (`policies/`), a policy file, or empty (the teacher, or a random
    /// actor when the teacher is disabled). Its actor, action noise and observation
    /// normalization are kept; the critic starts from the one shipped with the policy when its
    /// manifest entry has one, else fresh (`train.actor_warmup_iterations` train it alone
    /// first); a shipped one must have been trained with this run's drive.
    /// Read only when a run starts (a resumed run continues from its checkpoint).
    pub init_policy: String,
}

/// The self-righting teacher: a cross-entropy search of an open-loop roll program, cloned
/// into the actor before PPO starts (`anymal::teacher`, docs/anymal.md). Used by a fresh
/// `anymal train --task self-righting`, not by a resumed run (its checkpoint holds the actor).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct TeacherConfig {
    /// Whether training starts from the cloned teacher (false: from a random network).
    pub enabled: bool,
    /// Programs a generation of the search (each played from 4 falls).
    #[schemars(extend("range" = "[8, 4096]"))]
    pub population: usize,
    /// Whether the search starts from the roll program an earlier search found
    /// (`anymal::teacher::RollProgram::prior`) instead of from scratch.
    pub prior: bool,
    /// Generations of the roll stage (falls on the back, scored by the tilt reached).
    #[schemars(extend("range" = "[0, 1000]"))]
    pub roll_generations: usize,
    /// Generations of the task stage (random falls, scored by the success time).
    #[schemars(extend("range" = "[0, 1000]"))]
    pub task_generations: usize,
    /// Robots recording the teacher's demonstrations.
    #[schemars(extend("range" = "[1, 65536]"))]
    pub demo_robots: usize,
    /// Episodes each demonstration robot records.
    #[schemars(extend("range" = "[1, 1000]"))]
    pub demo_episodes: usize,
    /// Recording rounds after the first in which the actor drives and the teacher labels
    /// the states it visits (DAgger); each refits the actor on everything recorded.
    #[schemars(extend("range" = "[0, 100]"))]
    pub dagger_rounds: usize,
    /// Standard deviation of the Gaussian noise on the executed demonstration actions
    /// (action units; the recorded labels are noise-free).
    #[schemars(extend("range" = "[0, 10]"))]
    pub demo_noise: f64,
    /// Passes of the actor's fit over the demonstrations.
    #[schemars(extend("range" = "[1, 10000]"))]
    pub epochs: usize,
    /// Samples per gradient step of the fit.
    #[schemars(extend("range" = "[1, 1000000]"))]
    pub minibatch: usize,
    /// Adam's learning rate in the fit.
    #[schemars(extend("range" = "(0, 1]"))]
    pub lr: f64,
}

impl Default for TeacherConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            population: 64,
            prior: true,
            roll_generations: 10,
            task_generations: 15,
            demo_robots: 256,
            // 20 episodes and 40 epochs instead of 2 and 30: the clone of the same teacher
            // rights 84.1 % of 1000 falls within 3 s instead of 79.1 % with 12 episodes
            // (docs/results.md; with an earlier teacher 2 / 6 / 12 episodes gave 67.4 / 70.8 /
            // 74.4 %).
            demo_episodes: 20,
            dagger_rounds: 0,
            demo_noise: 0.1,
            epochs: 40,
            minibatch: 1024,
            lr: 1e-3,
        }
    }
}

impl Default for SelfRightingConfig {
    fn default() -> Self {
        Self {
            orientation: FallOrientation::Random,
            drop_height: [0.0, 0.2],
            hfe_range: 1.6,
            kfe_range: 2.7,
            settle_s: 1.0,
            curriculum: FallCurriculum::default(),
            reuse: 0.75,
            success: SuccessConfig::default(),
            costs: RecoveryCosts::default(),
            teacher: TeacherConfig::default(),
            init_policy: String::new(),
        }
    }
}

/// The schedule of the largest base tilt of the training falls (see
/// [`SelfRightingConfig::curriculum`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct FallCurriculum {
    /// Largest tilt at the first iteration (rad, in `[0, π]`).
    #[schemars(extend("range" = "[0, pi]", "unit" = "rad"))]
    pub start_tilt: f64,
    /// Iterations over which the largest tilt grows linearly to π (0: no curriculum).
    #[schemars(extend("range" = "[0, inf)"))]
    pub tilt_iterations: u64,
}

impl Default for FallCurriculum {
    fn default() -> Self {
        Self {
            start_tilt: std::f64::consts::FRAC_PI_2,
            tilt_iterations: 150,
        }
    }
}

impl FallCurriculum {
    /// The largest tilt of the falls drawn at training iteration `iteration` (rad).
    pub fn max_tilt(&self, iteration: u64) -> f64 {
        let pi = std::f64::consts::PI;
        if self.tilt_iterations == 0 {
            return pi;
        }
        let t = (iteration as f64 / self.tilt_iterations as f64).min(1.0);
        self.start_tilt + (pi - self.start_tilt) * t
    }
}

/// The standing-up task: perturbed sitting starts to the nominal stance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct StandUpConfig {
    /// Joint angles of the start: sitting plus uniform noise in `±joint_noise` (rad).
    #[schemars(extend("range" = "[0, pi]", "unit" = "rad"))]
    pub joint_noise: f64,
    /// Roll and pitch rates given to the settled start, uniform in `±tilt` (rad/s).
    #[schemars(extend("range" = "[0, 100]", "unit" = "rad/s"))]
    pub tilt: f64,
    /// Base velocity of the start, uniform in `±velocity` per component (m/s, rad/s).
    #[schemars(extend("range" = "[0, 100]", "unit" = "m/s, rad/s"))]
    pub velocity: f64,
    /// Success state (the nominal stance).
    pub success: SuccessConfig,
    /// Costs.
    pub costs: RecoveryCosts,
}

impl Default for StandUpConfig {
    fn default() -> Self {
        Self {
            joint_noise: 0.15,
            tilt: 0.3,
            velocity: 0.1,
            success: SuccessConfig {
                max_tilt: 0.25,
                max_joint_error: 0.35,
                min_height: 0.42,
                hold_s: 0.2,
                deadline_s: 2.0,
            },
            costs: RecoveryCosts {
                height: 3.0,
                joint_position: 1.0,
                ..RecoveryCosts::default()
            },
        }
    }
}

/// The behaviour selector (the recovery controller, the seed's Algorithm 1): which frozen
/// behaviours it chooses among, where its episodes start, the pushes, its costs, the height
/// estimator learned beside it and when the controller counts as recovered
/// ([`crate::selector`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SelectorConfig {
    /// Directory of the behaviours' policies, a directory with a `manifest.toml` like
    /// `policies/`; empty: the shipped policies.
    pub policies: String,
    /// Manifest name of the self-righting behaviour.
    pub self_righting: String,
    /// Manifest name of the standing-up behaviour.
    pub stand_up: String,
    /// Manifest name of the walking behaviour.
    pub walk: String,
    /// Fraction of the episodes that start from a random fall (the self-righting task's).
    #[schemars(extend("range" = "[0, 1]"))]
    pub start_fallen: f64,
    /// Fraction that start sitting (the standing-up task's starts); the rest start standing
    /// (the locomotion task's).
    #[schemars(extend("range" = "[0, 1]"))]
    pub start_sitting: f64,
    /// Random pushes while upright.
    pub push: PushConfig,
    /// Costs of the selector's reward.
    pub costs: SelectorCosts,
    /// The learned height estimator.
    pub estimator: EstimatorConfig,
    /// When the controller counts as recovered (standing or walking).
    pub recovered: RecoveredConfig,
    /// Where episodes start outside training (evaluation, replays): `fallen`, `sitting` or
    /// `standing`.
    pub eval_start: crate::selector::Start,
}

impl Default for SelectorConfig {
    fn default() -> Self {
        Self {
            policies: String::new(),
            self_righting: "self-righting".into(),
            stand_up: "stand-up".into(),
            walk: "locomotion".into(),
            start_fallen: 0.5,
            start_sitting: 0.2,
            push: PushConfig::default(),
            costs: SelectorCosts::default(),
            estimator: EstimatorConfig::default(),
            recovered: RecoveredConfig::default(),
            eval_start: crate::selector::Start::Fallen,
        }
    }
}

/// Random pushes: while the base is upright (tilt under 0.5 rad) and over 0.35 m high, a push
/// comes with probability `dt / interval_s` each control step and adds a horizontal base
/// velocity of a random direction and a speed uniform in `speed` to the base, the joint
/// velocities kept (the whole robot takes that velocity: an impulse of its 52 kg times it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PushConfig {
    /// Mean time between pushes while upright (s; 0: no pushes).
    #[schemars(extend("range" = "[0, 3600]", "unit" = "s"))]
    pub interval_s: f64,
    /// Range of the velocity a push adds (m/s).
    #[schemars(extend("range" = "[0, 20]", "unit" = "m/s"))]
    pub speed: [f64; 2],
}

impl Default for PushConfig {
    fn default() -> Self {
        Self {
            interval_s: 4.0,
            speed: [0.5, 2.5],
        }
    }
}

/// Domain randomisation of the locomotion task (off by default; legged_gym's ANYmal C
/// ranges). When `enabled`, each episode of a robot draws, at its reset and after every other
/// draw of the reset, a ground friction coefficient uniform in `friction` (it replaces the
/// terrain's for all of that robot's ground contacts) and a mass uniform in `added_mass` added
/// to its base (centre of mass kept, rotational inertia scaled with the mass); and every
/// `push_interval_s` of the robot's simulated time (counted across episodes) a push sets the
/// base's horizontal velocity (world x and y, each independently) to a value uniform in
/// `±push_velocity`, keeping its vertical and angular velocity and the joint velocities.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RandomizationConfig {
    /// Randomise friction, base mass and push the robots (locomotion task).
    pub enabled: bool,
    /// Range of the ground friction coefficient, drawn per episode.
    #[schemars(extend("range" = "(0, 10]", "ordered" = true))]
    pub friction: [f64; 2],
    /// Range of the mass added to the base, drawn per episode (kg; negative removes mass, the
    /// base must keep a positive mass).
    #[schemars(extend("range" = "[-1000, 1000]", "unit" = "kg", "ordered" = true))]
    pub added_mass: [f64; 2],
    /// Time between pushes of a robot (s of its simulated time, counted across episodes).
    #[schemars(extend("range" = "(0, 3600]", "unit" = "s"))]
    pub push_interval_s: f64,
    /// A push sets the base's world x and y velocities each to a value uniform in
    /// `±push_velocity` (m/s; 0: they are set to zero).
    #[schemars(extend("range" = "[0, 20]", "unit" = "m/s"))]
    pub push_velocity: f64,
}

impl Default for RandomizationConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            friction: [0.5, 1.25],
            added_mass: [-5.0, 5.0],
            push_interval_s: 15.0,
            push_velocity: 1.0,
        }
    }
}

/// The selector's costs (per second, the seed's Table 2 formulas; none says which behaviour
/// to choose): linear and yaw-rate tracking rewards, the height cost `c_h`, the orientation
/// cost `c_o` and the torque cost.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SelectorCosts {
    /// Linear-velocity tracking reward `4 K(‖v_xy − v̂_xy‖ / lin_vel_scale)` (at most 1 per
    /// second at this weight).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub lin_vel: f64,
    /// Its error scale (m/s).
    #[schemars(extend("range" = "(0, 100]", "unit" = "m/s"))]
    pub lin_vel_scale: f64,
    /// Yaw-rate tracking reward.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub ang_vel: f64,
    /// Its error scale (rad/s).
    #[schemars(extend("range" = "(0, 100]", "unit" = "rad/s"))]
    pub ang_vel_scale: f64,
    /// Height cost `c_h` (1 while the base is under `low_height`).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub height: f64,
    /// Height under which `c_h` is 1 (m).
    #[schemars(extend("range" = "[0, 2]", "unit" = "m"))]
    pub low_height: f64,
    /// Orientation cost `c_o`.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub orientation: f64,
    /// Torque cost `‖τ‖²`.
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub torque: f64,
}

impl Default for SelectorCosts {
    fn default() -> Self {
        Self {
            lin_vel: 1.0,
            lin_vel_scale: 0.25,
            ang_vel: 0.5,
            ang_vel_scale: 0.25,
            height: 1.0,
            low_height: 0.35,
            orientation: 1.0,
            torque: 1e-5,
        }
    }
}

/// The height estimator and its training (Algorithm 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Hidden widths (ELU; at most 512).
    #[schemars(extend("range" = "[1, 512]"))]
    pub hidden: Vec<usize>,
    /// Adam's learning rate.
    #[schemars(extend("range" = "(0, 1]"))]
    pub lr: f64,
    /// Warm-up `N_w`: the true height is observed up to this iteration, the estimate after it
    /// (and always in evaluation and replays).
    #[schemars(extend("range" = "[0, 1000000]"))]
    pub warmup_iterations: u64,
    /// Pairs `K` sampled from the replay memory each iteration.
    #[schemars(extend("range" = "[1, 10000000]"))]
    pub samples: usize,
    /// Pairs per regression step (`samples / minibatch` steps an iteration).
    #[schemars(extend("range" = "[1, 10000000]"))]
    pub minibatch: usize,
    /// Pairs each robot's replay memory holds (the newest; the memory of the run is this
    /// times `env.num_envs`).
    #[schemars(extend("range" = "[1, 10000000]"))]
    pub replay_per_robot: usize,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            hidden: vec![64, 32],
            lr: 1e-3,
            warmup_iterations: 20,
            samples: 16384,
            minibatch: 1024,
            replay_per_robot: 256,
        }
    }
}

/// The recovered state of the controller: the base upright within `max_tilt`, at least
/// `min_height` above the ground, no base, hip or thigh touching it (the robot stands or
/// walks), held `hold_s`; evaluations report how many episodes recover within `deadline_s`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RecoveredConfig {
    /// Largest tilt of the base (rad).
    #[schemars(extend("range" = "[0, pi]", "unit" = "rad"))]
    pub max_tilt: f64,
    /// Smallest base height above the terrain (m).
    #[schemars(extend("range" = "[0, 2]", "unit" = "m"))]
    pub min_height: f64,
    /// How long the state must hold (s).
    #[schemars(extend("range" = "[0, 60]", "unit" = "s"))]
    pub hold_s: f64,
    /// Deadline of the recovery (s from the start of the episode).
    #[schemars(extend("range" = "(0, 3600]", "unit" = "s"))]
    pub deadline_s: f64,
}

impl Default for RecoveredConfig {
    fn default() -> Self {
        Self {
            max_tilt: 0.25,
            min_height: 0.42,
            hold_s: 0.2,
            deadline_s: 5.0,
        }
    }
}

/// The height scan of the rough-terrain task: a grid of points around the base, in the
/// base's heading frame (x forward, y left, yaw only), at which the ground height is sampled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ScanConfig {
    /// Forward extent of the grid, `[back, front]` (m, heading frame).
    #[schemars(extend("range" = "[-5, 5]", "unit" = "m", "ordered" = true))]
    pub x: [f64; 2],
    /// Lateral extent of the grid, `[right, left]` (m, heading frame).
    #[schemars(extend("range" = "[-5, 5]", "unit" = "m", "ordered" = true))]
    pub y: [f64; 2],
    /// Spacing of the points (m).
    #[schemars(extend("range" = "[0.02, 1]", "unit" = "m"))]
    pub spacing: f64,
    /// Each point's value is `base height − ground height − offset`, clipped to `±clip` (m).
    #[schemars(extend("range" = "[0, 2]", "unit" = "m"))]
    pub offset: f64,
    /// Clip of the values (m).
    #[schemars(extend("range" = "(0, 10]", "unit" = "m"))]
    pub clip: f64,
    /// Observation noise of each point in training (uniform in `±noise`, m).
    #[schemars(extend("range" = "[0, 1]", "unit" = "m"))]
    pub noise: f64,
}

impl Default for ScanConfig {
    fn default() -> Self {
        // legged_gym's ANYmal C grid: 17 x 11 points, 0.1 m apart, 1.6 m by 1.0 m.
        Self {
            x: [-0.8, 0.8],
            y: [-0.5, 0.5],
            spacing: 0.1,
            offset: 0.5,
            clip: 1.0,
            noise: 0.05,
        }
    }
}

/// The terrain curriculum of the rough-terrain task (legged_gym's game-inspired rule): at the
/// end of an episode a robot moves one row (difficulty level) up when it walked farther than
/// half a tile from where it started, and one row down when it walked less than `demote` of
/// the distance its commands asked for; a robot promoted past the hardest row goes to a random
/// row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct LevelCurriculumConfig {
    /// Robots start training on a random row in `0..=initial_max_level`.
    #[schemars(extend("range" = "[0, 1000]"))]
    pub initial_max_level: usize,
    /// Fraction of the commanded distance under which a robot moves down a row.
    #[schemars(extend("range" = "[0, 1]"))]
    pub demote: f64,
    /// Half-width of the square around a tile's centre where robots are placed (m).
    #[schemars(extend("range" = "[0, 10]", "unit" = "m"))]
    pub spawn_spread: f64,
}

impl Default for LevelCurriculumConfig {
    fn default() -> Self {
        Self {
            initial_max_level: 3,
            demote: 0.5,
            spawn_spread: 0.5,
        }
    }
}

/// The rough-terrain task (used when `task = "locomotion-rough"`; the terrain is `[terrain]`
/// with `kind = "field"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema, Default)]
#[serde(default, deny_unknown_fields)]
pub struct RoughConfig {
    /// The height scan appended to the locomotion observation.
    pub scan: ScanConfig,
    /// The terrain curriculum.
    pub levels: LevelCurriculumConfig,
    /// Policy the actor starts from: the name of a shipped locomotion policy (`policies/`), a
    /// policy file, or empty for a random initialization. The flat-ground policy's weights
    /// are kept and the scan's inputs start with zero weight (see `anymal::rough`), and so are
    /// those of the critic shipped with it (a shipped policy whose manifest entry has one);
    /// the policy must have been trained with this run's drive. Read only when a run starts (a
    /// resumed run continues from its checkpoint).
    pub warm_start: String,
}

/// Everything that defines an `anymal` run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// The task.
    pub task: TaskKind,
    /// The simulated environment.
    pub env: EnvConfig,
    /// Velocity commands.
    pub commands: CommandConfig,
    /// Reward and cost coefficients.
    pub rewards: RewardConfig,
    /// The curriculum of the regularizing costs.
    pub curriculum: CurriculumConfig,
    /// Observation noise.
    pub noise: NoiseConfig,
    /// Domain randomisation (friction, added base mass, pushes) of the locomotion task.
    pub randomization: RandomizationConfig,
    /// The terrain.
    pub terrain: TerrainConfig,
    /// The joint drives (default: the ANYdrive v3 network, `model = "anydrive-lstm"`). The
    /// drives with a joint position loop (`pd`, `series_elastic`) take ANYmal C's gains
    /// ([`crate::robot::PD_GAINS`]) for the `gains` fields a file leaves out.
    #[serde(deserialize_with = "actuator_with_robot_gains")]
    #[schemars(with = "ActuatorConfig")]
    pub actuator: ActuatorConfig,
    /// PPO, networks and the training loop (seed, iterations, steps per iteration, ...).
    pub train: TrainConfig,
    /// Evaluation.
    pub eval: EvalConfig,
    /// The self-righting task (used when `task = "self-righting"`).
    pub self_righting: SelfRightingConfig,
    /// The standing-up task (used when `task = "stand-up"`).
    pub stand_up: StandUpConfig,
    /// The behaviour selector (used when `task = "behavior-selector"`).
    pub selector: SelectorConfig,
    /// The rough-terrain task (used when `task = "locomotion-rough"`).
    pub rough: RoughConfig,
}

impl Default for Config {
    fn default() -> Self {
        let mut train = TrainConfig {
            steps_per_env: 24,
            max_iterations: 1500,
            checkpoint_every: 50,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            ..TrainConfig::default()
        };
        // legged_gym's flat-ground ANYmal C networks: small enough that the PPO update does
        // not dominate a CPU training run.
        train.policy.actor_hidden = vec![128, 64, 32];
        train.policy.critic_hidden = vec![128, 64, 32];
        train.policy.init_std = 0.5;
        train.ppo.entropy_coef = 0.005;
        // Two minibatches of 12,288 samples (1024 robots x 24 steps): with four of 6,144 the
        // gradient noise drove the KL-adaptive learning rate to its floor and the robots never
        // learned to walk in 15 M samples (docs/results.md).
        train.ppo.minibatches = 2;
        Self {
            task: TaskKind::Locomotion,
            env: EnvConfig::default(),
            commands: CommandConfig::default(),
            rewards: RewardConfig::default(),
            curriculum: CurriculumConfig::default(),
            noise: NoiseConfig::default(),
            randomization: RandomizationConfig::default(),
            terrain: TerrainConfig::default(),
            // ANYmal C's drives as the data-driven ANYdrive v3 network models them (the seed's
            // and legged_gym's choice); the locomotion policy trained with it meets the
            // acceptance in 26 minutes (docs/results.md). `{ model = "pd" }` for the ideal drive.
            actuator: crate::robot::drive_named("anydrive-lstm").expect("a default model"),
            train,
            eval: EvalConfig::default(),
            self_righting: SelfRightingConfig::default(),
            stand_up: StandUpConfig::default(),
            selector: SelectorConfig::default(),
            rough: RoughConfig::default(),
        }
    }
}

/// Joint torque limit of the rough-terrain task's drive (N m): ANYmal C's effort limit in its
/// URDF (`../shared/models/anymal_c.urdf`, every joint).
pub const ROUGH_MAX_TORQUE: f64 = 80.0;

impl Config {
    /// The embedded defaults of `task`: the locomotion defaults ([`Config::default`]) with
    /// what the recovery tasks change (episode length, self-collision on, action scale,
    /// curriculum, discount, iterations, evaluation).
    pub fn for_task(task: TaskKind) -> Self {
        let mut c = Config {
            task,
            ..Config::default()
        };
        match task {
            TaskKind::Locomotion => {}
            TaskKind::LocomotionRough => {
                // legged_gym's rough-terrain recipe on the CPU: the tiled field with its
                // curriculum, domain randomisation, and the flat task's networks and PPO
                // settings, the actor starting from the shipped flat-ground policy.
                // The field's stairs and blocks stop at 0.14 and 0.15 m (legged_gym's go to
                // 0.23 and 0.25 m): with a sixth of its samples, the curriculum plateaued near
                // row 2 of the full field (0.09 m steps, docs/results.md, rough run 10), so the
                // rows are spent finer, 0.01 m apart, around the 0.10 m of the acceptance.
                c.terrain = TerrainConfig::Field(crate::terrain::FieldConfig {
                    step_height: [0.05, 0.14],
                    obstacle_height: [0.05, 0.15],
                    ..Default::default()
                });
                c.randomization.enabled = true;
                // ANYmal C's joint torque limit (the URDF's effort, 80 N m, which legged_gym
                // applies to this same drive network) instead of the 40 N m the other tasks
                // keep: on 0.10 m stairs the same policy fell in 81 % of the episodes at
                // 80 N m and 95 % at 40 (docs/results.md, rough runs 11-13). The flat warm
                // start, trained at 40, is admitted (`shipped::drive_admits`).
                if let Some(l) = c.actuator.limits_mut() {
                    l.max_torque = ROUGH_MAX_TORQUE;
                }
                c.rough.warm_start = "locomotion".into();
                // The warm-started actor waits while the fresh critic learns its values (a
                // random critic's advantages would undo the flat-ground gait first).
                c.train.actor_warmup_iterations = 20;
                // The flat policy's exploration noise is already tuned: no entropy bonus (with
                // 0.005 its standard deviation rose from 0.45 to 0.56 in 400 iterations while
                // the tracking error doubled; docs/results.md).
                c.train.ppo.entropy_coef = 0.0;
                // legged_gym's episodes of 20 s with commands held 10 s: a robot that walks
                // where it is told has the time to cross half a tile and be promoted.
                c.env.episode_s = 20.0;
                c.env.stagger_episodes = true;
                c.commands.resample_s = 10.0;
                // Robots start on rows 0-4 (0.05-0.09 m steps), as legged_gym starts its on
                // rows 0-5: a robot moves one row per 20 s episode at most, about 15 episodes
                // in this training, and from row 0 the mean row rose no faster on this field's
                // finer rows than on the full field's (docs/results.md, rough run 11).
                c.rough.levels.initial_max_level = 4;
                // 30.7 M steps, 50 minutes on 2 threads (docs/results.md, rough run 13;
                // legged_gym runs 1500 iterations of 4096 robots: 147 M steps).
                c.train.max_iterations = 1250;
            }
            TaskKind::BehaviorSelector => {
                // Episodes long enough to right, stand and walk on (recovery is judged at 5 s),
                // with the whole-robot contacts of the falls (self-collision on, the
                // self-righting task's solver tolerance).
                c.env.episode_s = 8.0;
                c.env.self_collision = true;
                c.env.stagger_episodes = true;
                c.env.solver_tolerance = 1e-6;
                c.env.num_envs = 256;
                c.self_righting.curriculum.tilt_iterations = 0;
                c.train.steps_per_env = 32;
                // About 10 M steps: 11,500 control steps/s on 2 threads (the frozen
                // behaviour's inference included), about 20 minutes with the evaluations.
                c.train.max_iterations = 1200;
                c.train.checkpoint_every = 100;
                c.selector.estimator.warmup_iterations = 300;
                c.train.policy.distribution =
                    rl::actor_critic::DistributionConfig::Categorical { categories: 3 };
                c.train.policy.actor_hidden = vec![64, 64];
                c.train.policy.critic_hidden = vec![128, 64];
                c.train.policy.actor_output_gain = 0.01;
                c.train.ppo.gamma = 0.995;
                c.train.ppo.entropy_coef = 0.01;
                c.eval.episode_s = 6.0;
                c.eval.every = 50;
                c.eval.episodes = 64;
            }
            TaskKind::SelfRighting | TaskKind::StandUp => {
                let self_righting = task == TaskKind::SelfRighting;
                c.env.episode_s = if self_righting { 4.0 } else { 3.0 };
                c.env.self_collision = true;
                c.env.stagger_episodes = true;
                c.env.action_scale = if self_righting { 1.0 } else { 0.5 };
                c.curriculum = CurriculumConfig {
                    initial: 0.3,
                    rate: 0.997,
                };
                c.train.ppo.gamma = 0.995;
                // Keep the action noise from collapsing (stand-up; self-righting below).
                c.train.ppo.entropy_coef = 0.01;
                // Self-righting starts from the cloned teacher (anymal::teacher) over all falls
                // at once (no tilt curriculum), with action noise of std 0.1 and no entropy
                // bonus for any PPO iterations asked for (the teacher's roll fails under noise
                // of std 0.3: docs/results.md).
                c.train.max_iterations = if self_righting { 20 } else { 500 };
                if self_righting {
                    // The critic learns alone for 20 iterations before PPO would move the
                    // cloned actor (docs/results.md: the first PPO update from the clone with an
                    // untrained critic lost half its successes), and the run stops there: PPO
                    // after the clone lost successes with every cost set tried (Table 2's, an
                    // unloaded-feet cost, c_jp 1.0, a success reward; docs/results.md), so the
                    // defaults ship the clone with a trained critic. More iterations
                    // (`--iterations`) fine-tune it with PPO.
                    c.train.actor_warmup_iterations = 20;
                    // The clone was fitted to the demonstrations' normalization; letting the
                    // rollouts move it cost 5.7 points of success within 3 s over 1000 falls
                    // while the actor was held (docs/results.md).
                    c.train.freeze_obs_norm = true;
                    c.train.checkpoint_every = 20;
                    c.train.ppo.lr = 1e-4;
                    c.train.ppo.schedule = rl::ppo::LrSchedule::Adaptive {
                        desired_kl: 0.01,
                        min_lr: 1e-6,
                        max_lr: 1e-4,
                    };
                    // A fallen robot touches the ground with many bodies: the contact solver
                    // stops at 1e-6 m/s instead of 1e-9 (1.5x faster on the teacher's states,
                    // the same residuals; docs/benchmarks.md, "Per task").
                    c.env.solver_tolerance = 1e-6;
                    c.self_righting.curriculum.tilt_iterations = 0;
                    c.train.policy.init_std = 0.1;
                    c.train.ppo.entropy_coef = 0.0;
                }
                c.eval.episode_s = c.env.episode_s;
                c.eval.every = if self_righting { 20 } else { 25 };
                c.eval.episodes = 64;
            }
        }
        c
    }
}

/// Reads `[actuator]`, filling in the robot's joint gains ([`crate::robot::PD_GAINS`]) where a
/// drive with a position loop leaves `gains` (or one of its fields) out: the actuator crate
/// knows no robot and has no default gains.
fn actuator_with_robot_gains<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<ActuatorConfig, D::Error> {
    let mut table = toml::Table::deserialize(d)?;
    let model = table.get("model").and_then(|m| m.as_str()).unwrap_or("");
    if actuator::config::MODELS_WITH_GAINS.contains(&model) {
        let gains = table
            .entry("gains")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(g) = gains {
            let robot = crate::robot::PD_GAINS;
            g.entry("kp").or_insert(toml::Value::Float(robot.kp));
            g.entry("kd").or_insert(toml::Value::Float(robot.kd));
        }
    }
    ActuatorConfig::deserialize(toml::Value::Table(table)).map_err(serde::de::Error::custom)
}

/// The fields that select the variant of a tagged table: `actuator.model`, `terrain.kind`.
pub const TAG_FIELDS: [&str; 2] = ["kind", "model"];

/// Deep-merges `over` into `base`, the one rule by which every configuration layer overrides
/// the one below it (a file over the embedded defaults in [`Config::from_toml_for`], used by
/// `train`, `play` and `export`; `eval --config` over a run's configuration in
/// [`Config::with_overrides`]):
///
/// * a key of `over` that `base` lacks is added; a value that is not a table on either side
///   replaces `base`'s (arrays too, whole);
/// * a table present in both is merged key by key, recursively, so fields `over` leaves out
///   keep `base`'s values;
/// * except a *re-tagged* table: when `over`'s table gives a tag field ([`TAG_FIELDS`]) with
///   another value than `base`'s (or `base` has none), it replaces `base`'s table whole, since
///   the other fields belong to another variant (`actuator = { model = "pd" }` over an
///   `anydrive-lstm` drive keeps nothing of the network's fields). Without a tag, or with the
///   same one, it is merged.
pub fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => {
                let retagged = TAG_FIELDS
                    .iter()
                    .any(|t| o.get(*t).is_some_and(|tag| b.get(*t) != Some(tag)));
                if retagged {
                    *b = o;
                } else {
                    merge_tables(b, o);
                }
            }
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// A configuration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("cannot read config file {path}: {error}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        error: std::io::Error,
    },
    /// The file is not valid TOML for a configuration (unknown field, wrong type, ...).
    #[error("config file {path}: {detail}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (names the field).
        detail: String,
    },
    /// A value is out of range.
    #[error("config {source_name}{}: field `{field}`: {detail}", .line.map(|l| format!(" line {l}")).unwrap_or_default())]
    Invalid {
        /// The file or "defaults".
        source_name: String,
        /// The line of the file that gives the field (`None`: the field keeps its default or
        /// was set elsewhere).
        line: Option<usize>,
        /// The field path.
        field: String,
        /// What was expected.
        detail: String,
    },
}

impl Config {
    /// Parses a TOML text; `name` is used in messages.
    ///
    /// The file overrides the embedded defaults field by field: a table the file gives only in
    /// part (say `[train.ppo]` with `gamma`) keeps the defaults of the fields it leaves out,
    /// including the fields of its parent (`[train.policy]` stays this program's default, not
    /// the `rl` crate's). A tagged table whose tag (`kind`, `model`) differs from the default's
    /// is taken whole, since its fields belong to another variant ([`merge_tables`]).
    pub fn from_toml(text: &str, name: &str) -> Result<Self, ConfigError> {
        Self::from_toml_for(text, name, None)
    }

    /// The same, with the defaults of the file's `task` (or of `task` when given, which then
    /// also overrides the file's): `task = "stand-up"` starts from [`Config::for_task`].
    pub fn from_toml_for(
        text: &str,
        name: &str,
        task: Option<TaskKind>,
    ) -> Result<Self, ConfigError> {
        let parse = |e: &dyn std::fmt::Display| ConfigError::Parse {
            path: name.to_string(),
            detail: e.to_string().trim().replace('\n', " "),
        };
        // Parsed once as a whole file for the errors (they carry the line and the field).
        toml::from_str::<Config>(text).map_err(|e| parse(&e))?;
        let mut user: toml::Table = toml::from_str(text).map_err(|e| parse(&e))?;
        let kind = match task {
            Some(t) => {
                user.insert("task".into(), toml::Value::String(t.name().into()));
                t
            }
            None => user
                .get("task")
                .and_then(|t| t.as_str())
                .and_then(TaskKind::parse)
                .unwrap_or_default(),
        };
        Config::for_task(kind).merged(user, name, text)
    }

    /// This configuration with the fields of the TOML text `text` (a file, named `name` in
    /// messages) merged over it by [`merge_tables`], validated: `anymal eval --config` over the
    /// configuration a run was trained with. Unlike [`Config::from_toml`] the text may give a
    /// tagged table in part without its tag (`[actuator.gains]` alone adjusts a PD drive); a
    /// table with another tag is taken whole (`actuator = { model = "anydrive-lstm" }` over a
    /// PD run).
    pub fn with_overrides(&self, text: &str, name: &str) -> Result<Self, ConfigError> {
        let over: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: name.to_string(),
            detail: e.to_string().trim().replace('\n', " "),
        })?;
        self.merged(over, name, text)
    }

    /// `over` (parsed from `text`) merged over `self` ([`merge_tables`]), deserialized and
    /// validated; a range error names the line of `text` that gives the field.
    fn merged(&self, over: toml::Table, name: &str, text: &str) -> Result<Self, ConfigError> {
        let mut merged: toml::Table =
            toml::from_str(&self.to_toml()).expect("a configuration serializes to valid TOML");
        merge_tables(&mut merged, over);
        let c: Config = toml::Value::Table(merged)
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Parse {
                path: name.to_string(),
                detail: e.to_string().trim().replace('\n', " "),
            })?;
        c.validate(name).map_err(|e| match e {
            ConfigError::Invalid {
                source_name,
                field,
                detail,
                ..
            } => ConfigError::Invalid {
                line: crate::schema::line_of(text, &field),
                source_name,
                field,
                detail,
            },
            other => other,
        })?;
        Ok(c)
    }

    /// Reads and validates a TOML file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        Self::from_file_for(path, None)
    }

    /// Reads and validates a TOML file over the defaults of its task or of `task`
    /// ([`Config::from_toml_for`]).
    pub fn from_file_for(path: &Path, task: Option<TaskKind>) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Read {
            path: path.display().to_string(),
            error,
        })?;
        Self::from_toml_for(&text, &path.display().to_string(), task)
    }

    /// Serializes to TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("Config serializes to TOML")
    }

    /// Checks value ranges; the error names the field.
    ///
    /// Every number is checked against its field's declaration in the schema
    /// ([`crate::schema::check`]: finite, inside the declared range, `[min, max]` pairs
    /// ordered); then the relations between fields that no single range expresses.
    pub fn validate(&self, name: &str) -> Result<(), ConfigError> {
        let bad = |field: &str, detail: String| ConfigError::Invalid {
            source_name: name.to_string(),
            line: None,
            field: field.to_string(),
            detail,
        };
        crate::schema::check(self).map_err(|v| bad(&v.path, v.detail))?;
        let t = &self.train;
        if let rl::ppo::LrSchedule::Adaptive { min_lr, max_lr, .. } = t.ppo.schedule {
            if min_lr > max_lr {
                return Err(bad(
                    "train.ppo.schedule.min_lr",
                    format!("expected min_lr <= max_lr ({max_lr}), got {min_lr}"),
                ));
            }
        }
        if t.policy.min_std > t.policy.init_std {
            return Err(bad(
                "train.policy.min_std",
                format!(
                    "expected min_std <= init_std ({}), got {}",
                    t.policy.init_std, t.policy.min_std
                ),
            ));
        }
        let samples = self.env.num_envs.saturating_mul(t.steps_per_env);
        if t.ppo.minibatches > samples {
            return Err(bad(
                "train.ppo.minibatches",
                format!(
                    "expected at most env.num_envs x train.steps_per_env = {samples} (one sample per minibatch), got {}",
                    t.ppo.minibatches
                ),
            ));
        }
        for (prefix, ok) in [
            ("self_righting", &self.self_righting.success),
            ("stand_up", &self.stand_up.success),
        ] {
            if ok.hold_s > ok.deadline_s {
                return Err(bad(
                    &format!("{prefix}.success.hold_s"),
                    format!(
                        "expected hold_s <= deadline_s ({}), got {}",
                        ok.deadline_s, ok.hold_s
                    ),
                ));
            }
        }
        if self.task == TaskKind::LocomotionRough {
            crate::rough::check(self).map_err(|e| bad(e.field, e.detail))?;
        }
        let base = crate::robot::base_mass();
        let [lo, hi] = self.randomization.added_mass;
        if lo <= -base {
            return Err(bad(
                "randomization.added_mass",
                format!(
                    "expected -{base} < lo <= hi (the base of {base} kg keeps a positive mass), got [{lo}, {hi}]"
                ),
            ));
        }
        self.train
            .ppo
            .validate()
            .map_err(|err| bad("train.ppo", err.to_string()))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_and_validate() {
        let c = Config::default();
        c.validate("defaults").unwrap();
        let back = Config::from_toml(&c.to_toml(), "roundtrip").unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn non_finite_numbers_anywhere_are_named() {
        for task in [
            TaskKind::Locomotion,
            TaskKind::SelfRighting,
            TaskKind::StandUp,
        ] {
            Config::for_task(task).validate("defaults").unwrap();
        }
        for (text, field) in [
            ("[rewards]\nlin_vel = nan\n", "rewards.lin_vel"),
            (
                "[train.ppo]\nentropy_coef = nan\n",
                "train.ppo.entropy_coef",
            ),
            ("[env]\nmin_base_height = nan\n", "env.min_base_height"),
            ("[commands]\nvx = [0.0, inf]\n", "commands.vx[1]"),
            (
                "[self_righting.costs]\norientation = -inf\n",
                "self_righting.costs.orientation",
            ),
        ] {
            let e = Config::from_toml(text, "t.toml").unwrap_err().to_string();
            assert!(
                e.contains("t.toml") && e.contains(field) && e.contains("finite"),
                "{text}: {e}"
            );
        }
    }

    #[test]
    fn partial_files_override_only_their_fields() {
        let c = Config::from_toml(
            "[env]\nnum_envs = 8\n[commands]\nvx = [0.0, 1.6]\n",
            "t.toml",
        )
        .unwrap();
        assert_eq!(c.env.num_envs, 8);
        assert_eq!(c.commands.vx, [0.0, 1.6]);
        assert_eq!(c.env.decimation, EnvConfig::default().decimation);
        assert_eq!(c.rewards, RewardConfig::default());
    }

    #[test]
    fn a_partial_nested_table_keeps_this_programs_defaults_around_it() {
        let c = Config::from_toml("[train.ppo]\ngamma = 0.995\n", "t.toml").unwrap();
        let d = Config::default();
        assert_eq!(c.train.ppo.gamma, 0.995);
        assert_eq!(c.train.ppo.lambda, d.train.ppo.lambda);
        assert_eq!(c.train.ppo.entropy_coef, d.train.ppo.entropy_coef);
        assert_eq!(c.train.policy, d.train.policy, "[train.policy] untouched");
        assert_eq!(c.train.max_iterations, d.train.max_iterations);
        assert_eq!(c.train.threads, d.train.threads);
        let c = Config::from_toml("[train.policy]\ninit_std = 0.8\n", "t.toml").unwrap();
        assert_eq!(c.train.policy.init_std, 0.8);
        assert_eq!(c.train.policy.actor_hidden, d.train.policy.actor_hidden);
        assert_eq!(c.train.ppo, d.train.ppo);
    }

    #[test]
    fn a_retagged_table_is_taken_whole() {
        let c = Config::from_toml(
            "[train.ppo.schedule]\nkind = \"fixed\"\n[terrain]\nkind = \"rough\"\n",
            "t.toml",
        )
        .unwrap();
        assert_eq!(c.train.ppo.schedule, rl::ppo::LrSchedule::Fixed);
        assert_ne!(c.terrain, TerrainConfig::default());
    }

    #[test]
    fn merge_tables_merges_deeply_and_takes_retagged_tables_whole() {
        let table = |s: &str| -> toml::Table { toml::from_str(s).unwrap() };
        let mut base = table(
            "x = 1\nlist = [1, 2]\n[a]\nkeep = true\nb = { c = 1, d = 2 }\n\
             [drive]\nmodel = \"net\"\npath = \"n.safetensors\"\nlimits = { max = 4 }\n\
             [ground]\nkind = \"flat\"\nfriction = 0.8\n",
        );
        merge_tables(
            &mut base,
            table(
                "list = [3]\nnew = \"n\"\n[a.b]\nd = 5\n\
                 [drive]\nmodel = \"pd\"\ngains = { kp = 1 }\n\
                 [ground]\nkind = \"flat\"\nheight = 0.1\n",
            ),
        );
        let want = table(
            "x = 1\nlist = [3]\nnew = \"n\"\n[a]\nkeep = true\nb = { c = 1, d = 5 }\n\
             [drive]\nmodel = \"pd\"\ngains = { kp = 1 }\n\
             [ground]\nkind = \"flat\"\nfriction = 0.8\nheight = 0.1\n",
        );
        assert_eq!(base, want);
        // A tag over a table that has none is a retag too; a scalar replaces a table.
        let mut base = table("[t]\na = 1\n[s]\nb = 2\n");
        merge_tables(&mut base, table("s = 3\n[t]\nkind = \"k\"\n"));
        assert_eq!(base, table("s = 3\n[t]\nkind = \"k\"\n"));
    }

    #[test]
    fn drives_with_a_position_loop_take_the_robots_gains_where_a_file_leaves_them_out() {
        let robot = crate::robot::PD_GAINS;
        let c = Config::from_toml("[actuator]\nmodel = \"pd\"\n", "pd.toml").unwrap();
        assert_eq!(c.actuator.gains(), Some(robot));
        let c = Config::from_toml(
            "[actuator]\nmodel = \"series_elastic\"\ngains = { kd = 3.0 }\n",
            "sea.toml",
        )
        .unwrap();
        let gains = c.actuator.gains().unwrap();
        assert_eq!((gains.kp, gains.kd), (robot.kp, 3.0));
        // What is written to a run's configuration carries the gains, so it reads back alone.
        let text = c.to_toml();
        assert!(text.contains("kp = 80.0"), "{text}");
        assert_eq!(Config::from_toml(&text, "run.toml").unwrap(), c);
        // The network has no gains to fill in.
        assert_eq!(Config::default().actuator.gains(), None);
    }

    #[test]
    fn overrides_over_a_run_take_a_retagged_drive_whole() {
        let pd = Config::from_toml(
            "[actuator]\nmodel = \"pd\"\n[actuator.gains]\nkp = 70.0\nkd = 1.5\n",
            "pd.toml",
        )
        .unwrap();
        // Another model: nothing of the PD drive's fields is kept.
        let c = pd
            .with_overrides("actuator = { model = \"anydrive-lstm\" }\n", "o.toml")
            .unwrap();
        assert_eq!(
            c.actuator,
            crate::robot::drive_named("anydrive-lstm").unwrap()
        );
        assert_eq!(c.env, pd.env);
        // The same model, or a table without its tag: merged into the run's drive.
        let c = pd
            .with_overrides("[actuator.gains]\nkp = 60.0\n", "o.toml")
            .unwrap();
        let ActuatorConfig::Pd { gains, .. } = &c.actuator else {
            panic!("{:?}", c.actuator)
        };
        assert_eq!((gains.kp, gains.kd), (60.0, 1.5));
        let lstm = Config::default();
        let c = lstm
            .with_overrides(
                "[actuator]\nmodel = \"series_elastic\"\n[env]\nnum_envs = 3\n",
                "o.toml",
            )
            .unwrap();
        assert_eq!(c.actuator.model_name(), "series_elastic");
        // The actuator crate has no default gains: ANYmal C's fill in what a file leaves out.
        assert_eq!(c.actuator.gains(), Some(crate::robot::PD_GAINS));
        assert_eq!(c.env.num_envs, 3);
        assert_eq!(c.train, lstm.train);
        // Fields of no variant, or bad values, are named with the file.
        let e = pd
            .with_overrides("[actuator.gains]\nkq = 60.0\n", "o.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("o.toml") && e.contains("kq"), "{e}");
        let e = lstm
            .with_overrides("[actuator.gains]\nkp = 60.0\n", "o.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("o.toml") && e.contains("gains"), "{e}");
        let e = pd
            .with_overrides("[env]\nphysics_dt = -1.0\n", "o.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("env.physics_dt"), "{e}");
    }

    #[test]
    fn unknown_fields_and_bad_values_are_named() {
        let e = Config::from_toml("[env]\nnum_env = 8\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.toml") && e.contains("num_env"), "{e}");
        let e = Config::from_toml("task = \"dance\"\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("dance"), "{e}");
        let e = Config::from_toml("[env]\nphysics_dt = -1.0\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("env.physics_dt"), "{e}");
        let e = Config::from_toml("[commands]\nvx = [1.0, 0.0]\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("commands.vx"), "{e}");
    }

    #[test]
    fn curriculum_rises_towards_one() {
        let c = CurriculumConfig::default();
        assert!((c.factor(0) - c.initial).abs() < 1e-12);
        assert!(c.factor(100) > c.factor(10));
        assert!(c.factor(5000) > 0.99 && c.factor(5000) <= 1.0);
    }

    #[test]
    fn task_names() {
        for t in [
            TaskKind::Locomotion,
            TaskKind::SelfRighting,
            TaskKind::StandUp,
            TaskKind::BehaviorSelector,
        ] {
            assert_eq!(TaskKind::parse(t.name()), Some(t));
        }
        assert_eq!(TaskKind::parse("dance"), None);
    }
}
