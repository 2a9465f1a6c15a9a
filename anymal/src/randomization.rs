//! Domain randomisation (`[randomization]`, [`RandomizationConfig`]): per-episode ground
//! friction and added base mass, and periodic pushes of the base.
//!
//! Tasks call two free functions, so that any task (the locomotion task, or one wrapping it)
//! randomises the same way:
//! * [`apply_at_reset`] at the end of [`crate::task::Task::reset`], after the task's own
//!   draws: draws the episode's friction coefficient and added base mass from the robot's
//!   generator (in that order) and applies them to its simulation;
//! * [`maybe_push`] once per evaluated control step, after the step is judged: counts the
//!   robot's simulated time and pushes it every `push_interval_s`.
//!
//! Both do nothing (no draws, no change) when `randomization.enabled` is off, so a run
//! without randomisation is the same as before it existed. The per-robot state lives in
//! [`crate::task::RobotState::domain`] ([`DomainState`]) and is saved with the environment.
//! Nothing here allocates except the first non-zero added mass of a robot, which gives its
//! world its own copy of the model ([`crate::sim::RobotSim::set_added_base_mass`]).

use crate::config::RandomizationConfig;
use crate::sim::{RobotSim, SimError, SimShared};
use crate::task::{RobotState, TaskCtx};
use rand::RngExt;

/// What domain randomisation keeps per robot: the current episode's drawn values and the
/// push timer (saved in checkpoints, so a resumed run continues bit-identically).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DomainState {
    /// Ground friction coefficient of the current episode (`None`: the terrain's, i.e. not
    /// randomised).
    pub friction: Option<f64>,
    /// Mass added to the base for the current episode (kg; 0 when not randomised).
    pub added_mass: f64,
    /// Control steps since the last push (counted across episodes; cleared by a seeded
    /// environment reset, [`crate::env::AnymalEnv::reset_paired`]).
    pub steps_since_push: u64,
    /// Pushes this robot received.
    pub pushes: u64,
    /// World `(x, y)` base velocity the last push set (m/s).
    pub last_push: Option<[f64; 2]>,
}

/// Uniform in `[lo, hi]` (`lo` without a draw when the range is a point).
fn uniform(r: &mut RobotState, [lo, hi]: [f64; 2]) -> f64 {
    if hi > lo {
        r.rng.random_range(lo..=hi)
    } else {
        lo
    }
}

/// Control steps between pushes: `push_interval_s / dt` rounded, at least 1.
pub fn push_period_steps(config: &RandomizationConfig, dt: f64) -> u64 {
    (config.push_interval_s / dt).round().max(1.0) as u64
}

/// Applies `domain`'s friction and added mass to `sim` (after a reset draws them, or after a
/// checkpoint restores them).
pub fn apply_domain(
    shared: &SimShared,
    sim: &mut RobotSim,
    domain: &DomainState,
) -> Result<(), SimError> {
    sim.set_ground_friction(domain.friction)?;
    sim.set_added_base_mass(shared, domain.added_mass)
}

/// At an episode's reset, when `randomization.enabled`: draws the ground friction
/// coefficient uniform in `friction` and then the added base mass uniform in `added_mass`
/// from `r.rng`, stores them in `r.domain` and applies them to `r.sim`. Call it after the
/// task's own draws (so that they keep their order). Does nothing when disabled.
pub fn apply_at_reset(ctx: &TaskCtx, r: &mut RobotState) -> Result<(), SimError> {
    let c = &ctx.config.randomization;
    if !c.enabled {
        return Ok(());
    }
    let friction = uniform(r, c.friction);
    let added_mass = uniform(r, c.added_mass);
    r.domain.friction = Some(friction);
    r.domain.added_mass = added_mass;
    apply_domain(&ctx.shared, &mut r.sim, &r.domain)
}

/// After a control step was judged, when `randomization.enabled`: counts the step, and when
/// `push_interval_s` of the robot's simulated time have passed since the last push (every
/// [`push_period_steps`] evaluated control steps, across episodes) pushes the robot: its
/// base's world x and y velocities are set to values drawn uniform in `±push_velocity` (x
/// first), its vertical and angular base velocity and the joint velocities kept, and its
/// kinematics updated (the next observation sees the push). Returns whether it pushed.
/// Does nothing when disabled.
pub fn maybe_push(ctx: &TaskCtx, r: &mut RobotState) -> bool {
    let c = &ctx.config.randomization;
    if !c.enabled {
        return false;
    }
    r.domain.steps_since_push += 1;
    if r.domain.steps_since_push < push_period_steps(c, ctx.dt()) {
        return false;
    }
    r.domain.steps_since_push = 0;
    let target = [r.noise(c.push_velocity), r.noise(c.push_velocity)];
    let v = r.sim.kin.lin_vel_world;
    crate::selector::push_robot(ctx, r, [target[0] - v[0], target[1] - v[1], 0.0]);
    r.domain.pushes += 1;
    r.domain.last_push = Some(target);
    true
}
