//! What a robot controller needs to run an exported policy: the observation layout of every
//! task (index, quantity, frame, unit, scale, noise), the action mapping, the description
//! written beside an export (`anymal export`), and a reference observation/action pair to check
//! a port against. `docs/export.md` is generated from [`docs_markdown`] (a test keeps it
//! current).
//!
//! The layouts are the one statement of what [`crate::task::Task::observe`] writes:
//! [`Quantity::read`] computes each block from a robot's state independently of the tasks, and
//! a test checks that the two agree for every task.

use crate::config::{Config, NoiseConfig, TaskKind};
use crate::env::{AnymalEnv, EnvError};
use crate::robot::{JOINT_NAMES, NJ, NOMINAL_JOINTS};
use crate::task::{RobotState, Task};
use rl::env::{StepBuffers, VecEnv};
use serde::Serialize;
use std::sync::Arc;

/// A quantity the observations hold (one block of consecutive values).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// The velocity command `(v_x, v_y, ω_z)`.
    Command,
    /// The base height above the terrain (estimate when one is set, else the truth).
    BaseHeight,
    /// The gravity direction (unit vector) in the base frame.
    Gravity,
    /// The base linear velocity in the base frame.
    BaseLinearVelocity,
    /// The base angular velocity in the base frame.
    BaseAngularVelocity,
    /// Joint positions minus the nominal stance.
    JointPosition,
    /// Joint velocities.
    JointVelocity,
    /// Joint position errors `target − q` one and two control steps ago (newest first).
    JointErrorHistory,
    /// Joint velocities one and two control steps ago (newest first).
    JointVelocityHistory,
    /// The previous (clipped) action.
    PreviousAction,
}

impl Quantity {
    /// Number of values.
    pub fn len(self) -> usize {
        match self {
            Quantity::Command
            | Quantity::Gravity
            | Quantity::BaseLinearVelocity
            | Quantity::BaseAngularVelocity => 3,
            Quantity::BaseHeight => 1,
            Quantity::JointPosition | Quantity::JointVelocity | Quantity::PreviousAction => NJ,
            Quantity::JointErrorHistory | Quantity::JointVelocityHistory => 2 * NJ,
        }
    }

    /// Always false (every quantity has values); for symmetry with [`Self::len`].
    pub fn is_empty(self) -> bool {
        false
    }

    /// What the values are, their order and frame.
    pub fn description(self) -> &'static str {
        match self {
            Quantity::Command => "velocity command (v_x, v_y, ω_z), base frame",
            Quantity::BaseHeight => "base height above the terrain",
            Quantity::Gravity => "gravity direction (unit vector) x, y, z, base frame",
            Quantity::BaseLinearVelocity => "base linear velocity x, y, z, base frame",
            Quantity::BaseAngularVelocity => "base angular velocity x, y, z, base frame",
            Quantity::JointPosition => "joint positions − nominal stance, joint order",
            Quantity::JointVelocity => "joint velocities, joint order",
            Quantity::JointErrorHistory => {
                "joint target − position at t−1, then t−2 control steps, joint order"
            }
            Quantity::JointVelocityHistory => {
                "joint velocities at t−1, then t−2 control steps, joint order"
            }
            Quantity::PreviousAction => "previous action (clipped), joint order",
        }
    }

    /// Unit of the values.
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Command => "m/s, m/s, rad/s",
            Quantity::BaseHeight => "m",
            Quantity::Gravity | Quantity::PreviousAction => "1",
            Quantity::BaseLinearVelocity => "m/s",
            Quantity::BaseAngularVelocity | Quantity::JointVelocity => "rad/s",
            Quantity::JointVelocityHistory => "rad/s",
            Quantity::JointPosition | Quantity::JointErrorHistory => "rad",
        }
    }

    /// The `[noise]` field of the configuration whose amplitude (uniform in `±a`, training
    /// only) is added to these values, if any.
    pub fn noise_field(self) -> Option<&'static str> {
        match self {
            Quantity::BaseHeight => Some("height"),
            Quantity::Gravity => Some("gravity"),
            Quantity::BaseLinearVelocity => Some("lin_vel"),
            Quantity::BaseAngularVelocity => Some("ang_vel"),
            Quantity::JointPosition => Some("joint_pos"),
            Quantity::JointVelocity => Some("joint_vel"),
            _ => None,
        }
    }

    /// The noise amplitude of these values under `noise` (0 without noise).
    pub fn noise_amplitude(self, noise: &NoiseConfig) -> f64 {
        match self.noise_field() {
            Some("height") => noise.height,
            Some("gravity") => noise.gravity,
            Some("lin_vel") => noise.lin_vel,
            Some("ang_vel") => noise.ang_vel,
            Some("joint_pos") => noise.joint_pos,
            Some("joint_vel") => noise.joint_vel,
            _ => 0.0,
        }
    }

    /// The noiseless values of this quantity for robot `r` (read from its state, not from the
    /// task's observation code).
    pub fn read(self, r: &RobotState) -> Vec<f64> {
        let kin = &r.sim.kin;
        let p = &r.proprio;
        match self {
            Quantity::Command => r.command.to_vec(),
            Quantity::BaseHeight => vec![r.observed_height()],
            Quantity::Gravity => (0..3).map(|i| kin.gravity_base[i]).collect(),
            Quantity::BaseLinearVelocity => (0..3).map(|i| kin.lin_vel_base[i]).collect(),
            Quantity::BaseAngularVelocity => (0..3).map(|i| kin.ang_vel_base[i]).collect(),
            Quantity::JointPosition => (0..NJ)
                .map(|j| r.sim.q[7 + j] - NOMINAL_JOINTS[j])
                .collect(),
            Quantity::JointVelocity => (0..NJ).map(|j| r.sim.v[6 + j]).collect(),
            Quantity::JointErrorHistory => p.hist_err.iter().flatten().copied().collect(),
            Quantity::JointVelocityHistory => p.hist_vel.iter().flatten().copied().collect(),
            Quantity::PreviousAction => p.action.to_vec(),
        }
    }
}

/// One block of an observation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ObsBlock {
    /// Index of the first value.
    pub start: usize,
    /// Number of values.
    pub size: usize,
    /// What they are.
    pub quantity: Quantity,
    /// Factor the raw quantity is multiplied by before it enters the observation (1: the
    /// policy's own normalization, saved with it, does the scaling).
    pub scale: f64,
}

/// The observation layout of `kind` (`None` for a task this build does not have).
pub fn observation_layout(kind: TaskKind) -> Option<Vec<ObsBlock>> {
    use Quantity::*;
    let proprio_with_lin = [
        Gravity,
        BaseLinearVelocity,
        BaseAngularVelocity,
        JointPosition,
        JointVelocity,
        JointErrorHistory,
        JointVelocityHistory,
        PreviousAction,
    ];
    let quantities: Vec<Quantity> = match kind {
        TaskKind::Locomotion => [Command, BaseHeight]
            .into_iter()
            .chain(proprio_with_lin)
            .collect(),
        TaskKind::StandUp => proprio_with_lin.to_vec(),
        TaskKind::SelfRighting => proprio_with_lin
            .into_iter()
            .filter(|q| *q != BaseLinearVelocity)
            .collect(),
        TaskKind::BehaviorSelector | TaskKind::LocomotionRough => return None,
    };
    let mut start = 0;
    Some(
        quantities
            .into_iter()
            .map(|quantity| {
                let b = ObsBlock {
                    start,
                    size: quantity.len(),
                    quantity,
                    scale: 1.0,
                };
                start += b.size;
                b
            })
            .collect(),
    )
}

/// The observation of robot `r` as the layout of `kind` describes it (noiseless).
pub fn observation_from_layout(kind: TaskKind, r: &RobotState) -> Option<Vec<f64>> {
    Some(
        observation_layout(kind)?
            .iter()
            .flat_map(|b| b.quantity.read(r).into_iter().map(move |x| x * b.scale))
            .collect(),
    )
}

/// The tasks whose policies `anymal export` writes (the ones this build trains).
pub const EXPORTED_TASKS: [TaskKind; 3] = [
    TaskKind::Locomotion,
    TaskKind::SelfRighting,
    TaskKind::StandUp,
];

/// The layout as JSON for an export's description (`observation_layout`): per block its
/// `start`, `size`, `quantity`, `description`, `unit`, `scale` and `noise` (the amplitude
/// during training under `noise`, 0 for none).
pub fn layout_json(kind: TaskKind, noise: &NoiseConfig) -> serde_json::Value {
    let blocks = observation_layout(kind).unwrap_or_default();
    serde_json::Value::Array(
        blocks
            .iter()
            .map(|b| {
                let amplitude = if noise.enabled {
                    b.quantity.noise_amplitude(noise)
                } else {
                    0.0
                };
                serde_json::json!({
                    "start": b.start,
                    "size": b.size,
                    "quantity": b.quantity,
                    "description": b.quantity.description(),
                    "unit": b.quantity.unit(),
                    "scale": b.scale,
                    "noise": amplitude,
                })
            })
            .collect(),
    )
}

/// A raw observation and the deterministic action a policy gives for it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReferencePair {
    /// How the state was reached.
    pub state: String,
    /// The raw observation (before the policy's normalization).
    pub observation: Vec<f32>,
    /// The policy's action for it (before clipping and scaling).
    pub action: Vec<f32>,
}

/// Control steps [`reference_pair`] runs before it takes the pair (so the histories and the
/// previous action are not trivial).
pub const REFERENCE_STEPS: usize = 10;
/// Seed of [`reference_pair`]'s initial state.
pub const REFERENCE_SEED: u64 = 7;
/// The fixed command of [`reference_pair`] (locomotion).
pub const REFERENCE_COMMAND: [f64; 3] = [0.5, 0.0, 0.0];

/// The reference pair of `actor` on `config`'s task: one robot without observation noise,
/// reset with seed [`REFERENCE_SEED`] (locomotion: command [`REFERENCE_COMMAND`]), driven by
/// the actor for [`REFERENCE_STEPS`] control steps; then the observation and the actor's
/// action for it.
pub fn reference_pair(
    config: &Config,
    task: Arc<dyn Task>,
    actor: &mut dyn crate::eval::Actor,
) -> Result<ReferencePair, EnvError> {
    let mut c = config.clone();
    c.env.num_envs = 1;
    let mut env = AnymalEnv::new(c, task, false)?;
    env.set_curriculum(1.0);
    let od = env.obs_dim();
    let (mut obs, mut final_obs) = (vec![0.0; od], vec![0.0; od]);
    let mut action = vec![0.0; env.action_dim()];
    let (mut rew, mut te, mut tr) = ([0.0], [false], [false]);
    env.reset(REFERENCE_SEED, &mut obs);
    let locomotion = config.task == TaskKind::Locomotion;
    if locomotion {
        let r = &mut env.robots_mut()[0];
        r.command = REFERENCE_COMMAND;
        r.command_timer = u64::MAX;
        env.observe(0, &mut obs);
    }
    for _ in 0..REFERENCE_STEPS {
        actor.act(&obs, &mut action);
        env.step(
            &action,
            StepBuffers {
                obs: &mut obs,
                rewards: &mut rew,
                terminated: &mut te,
                truncated: &mut tr,
                final_obs: &mut final_obs,
            },
        );
    }
    actor.act(&obs, &mut action);
    let mut state = format!(
        "task `{}`, one robot reset with seed {REFERENCE_SEED}",
        config.task.name()
    );
    if locomotion {
        state += &format!(
            ", command ({}, {}, {})",
            REFERENCE_COMMAND[0], REFERENCE_COMMAND[1], REFERENCE_COMMAND[2]
        );
    }
    state +=
        &format!(", after {REFERENCE_STEPS} control steps of the policy, observation noise off");
    Ok(ReferencePair {
        state,
        observation: obs,
        action,
    })
}

/// The Markdown table of `kind`'s observation layout under the noise of `noise`.
pub fn layout_markdown(kind: TaskKind, noise: &NoiseConfig) -> String {
    let mut t = String::from(
        "| index | quantity | unit | scale | noise (±, training) |\n|---|---|---|---|---|\n",
    );
    for b in observation_layout(kind).unwrap_or_default() {
        let range = if b.size == 1 {
            b.start.to_string()
        } else {
            format!("{}..{}", b.start, b.start + b.size)
        };
        let noise = match b.quantity.noise_field() {
            Some(f) => format!("{} (`noise.{f}`)", b.quantity.noise_amplitude(noise)),
            None => "none".to_string(),
        };
        t += &format!(
            "| {range} | {} | {} | {} | {noise} |\n",
            b.quantity.description(),
            b.quantity.unit(),
            b.scale
        );
    }
    t
}

/// The generated part of `docs/export.md`: the observation layout of every task (with the
/// default noise of each) and the joint order.
pub fn docs_markdown() -> String {
    let mut s = String::new();
    s += &format!(
        "Joint order (actions, and every joint block of the observations): {}.\n\n",
        JOINT_NAMES
            .iter()
            .map(|j| format!("`{j}`"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for kind in EXPORTED_TASKS {
        let Some(layout) = observation_layout(kind) else {
            continue;
        };
        let size: usize = layout.iter().map(|b| b.size).sum();
        s += &format!("### `{}` ({size} values)\n\n", kind.name());
        s += &layout_markdown(kind, &Config::for_task(kind).noise);
        s += "\n";
    }
    s
}
