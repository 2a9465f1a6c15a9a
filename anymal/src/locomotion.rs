//! The locomotion task: follow a velocity command `(v_x, v_y, ω_z)` in the base frame
//! (the seed's locomotion MDP: Table 1's observation, Table 2's costs).
//!
//! Observation layout (97 values):
//!
//! | range | content |
//! |---|---|
//! | 0..3 | command `(v_x, v_y, ω_z)` |
//! | 3 | base height above the terrain (estimated, or the truth) |
//! | 4..7 | gravity direction in the base frame |
//! | 7..10 | base linear velocity, base frame |
//! | 10..13 | base angular velocity, base frame |
//! | 13..25 | joint positions minus the nominal stance |
//! | 25..37 | joint velocities |
//! | 37..61 | joint position errors `target − q` at t−1 and t−2 control steps |
//! | 61..85 | joint velocities at t−1 and t−2 control steps |
//! | 85..97 | previous action (joint target offsets / action scale) |

use crate::config::{Formulas, TaskKind};
use crate::costs;
use crate::robot::{NJ, NLEGS, NOMINAL_JOINTS};
use crate::sim::SimError;
use crate::task::{
    judge, place_on_ground, push, sample_command, Outcome, RobotState, Task, TaskCtx, Term, Terms,
};
use actuator::Actuator;
use rand::RngExt;

/// Observation width of the locomotion task.
pub const OBS_DIM: usize = 97;

/// The reward terms of the locomotion task, in the order they are logged: all of them.
pub const TERMS: [Term; Term::COUNT] = Term::ALL;

/// The locomotion task.
#[derive(Clone, Copy, Debug, Default)]
pub struct Locomotion;

/// Writes the proprioceptive blocks shared by the tasks: gravity, (optionally) linear
/// velocity, angular velocity, joint positions relative to `reference`, joint velocities,
/// histories and the previous action.
pub fn write_proprioception(
    ctx: &TaskCtx,
    r: &mut RobotState,
    noisy: bool,
    with_lin_vel: bool,
    out: &mut [f32],
    k: &mut usize,
) {
    let n = &ctx.config.noise;
    let on = noisy && n.enabled;
    let amp = |a: f64| if on { a } else { 0.0 };
    let kin = r.sim.kin;
    for i in 0..3 {
        let x = kin.gravity_base[i] + r.noise(amp(n.gravity));
        push(out, k, x);
    }
    if with_lin_vel {
        for i in 0..3 {
            let x = kin.lin_vel_base[i] + r.noise(amp(n.lin_vel));
            push(out, k, x);
        }
    }
    for i in 0..3 {
        let x = kin.ang_vel_base[i] + r.noise(amp(n.ang_vel));
        push(out, k, x);
    }
    for j in 0..NJ {
        let x = r.sim.q[7 + j] - NOMINAL_JOINTS[j] + r.noise(amp(n.joint_pos));
        push(out, k, x);
    }
    for j in 0..NJ {
        let x = r.sim.v[6 + j] + r.noise(amp(n.joint_vel));
        push(out, k, x);
    }
    let p = &r.proprio;
    for h in 0..2 {
        for j in 0..NJ {
            push(out, k, p.hist_err[h][j]);
        }
    }
    for h in 0..2 {
        for j in 0..NJ {
            push(out, k, p.hist_vel[h][j]);
        }
    }
    for j in 0..NJ {
        push(out, k, p.action[j]);
    }
}

/// Locomotion's regularizing cost terms (torque to action difference), multiplied by their
/// coefficients, the curriculum factor and the control period, written into `terms`; returns
/// their (negative) sum.
pub fn regularization(ctx: &TaskCtx, r: &RobotState, terms: &mut Terms) -> f64 {
    let w = &ctx.config.rewards;
    let dt = ctx.dt();
    let s = &r.sim.summary;
    let kin = &r.sim.kin;
    let qd = r.sim.joint_vel();
    let p = &r.proprio;
    let scale = -ctx.curriculum * dt;
    let seed = w.formulas == Formulas::Seed;
    let mut clearance = 0.0;
    for leg in 0..NLEGS {
        if !s.foot_contact[leg] {
            let v = kin.foot_vel[leg];
            clearance += if seed {
                let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                costs::seed_foot_clearance(kin.foot_height[leg], speed, w.clearance_height)
            } else {
                costs::foot_clearance(kin.foot_height[leg], v[0].hypot(v[1]), w.clearance_height)
            };
        }
    }
    let (joint_speed, body_impulse, body_slippage, foot_slippage) = if seed {
        (
            // φ̇_lim is the drive's own speed limit (actuator.limits.max_velocity).
            costs::joint_speed_excess(qd, r.sim.actuator.limits().max_velocity),
            s.body_impulse_mean,
            s.contact_slip_sq_mean,
            s.foot_slip,
        )
    } else {
        (
            costs::joint_speed(qd),
            costs::body_impulse([s.body_impulse], dt),
            s.body_slip_sq,
            s.foot_slip_sq,
        )
    };
    let values = [
        (Term::Torque, w.torque * s.torque_sq),
        (Term::Power, w.power * s.power),
        (
            Term::JointAcceleration,
            w.joint_acceleration * costs::joint_acceleration(qd, &p.hist_vel[0], dt),
        ),
        (Term::JointSpeed, w.joint_speed * joint_speed),
        (Term::BodyImpulse, w.body_impulse * body_impulse),
        (Term::BodySlippage, w.body_slippage * body_slippage),
        (Term::FootSlippage, w.foot_slippage * foot_slippage),
        (Term::FootClearance, w.foot_clearance * clearance),
        (
            Term::SelfCollision,
            w.self_collision * costs::self_collision(s.self_collisions),
        ),
        (
            Term::ActionDifference,
            w.action_difference * costs::action_difference(&p.action, &p.prev_action),
        ),
    ];
    let mut sum = 0.0;
    for (t, v) in values {
        terms[t] = scale * v;
        sum += terms[t];
    }
    sum
}

/// Starts a locomotion episode: the nominal stance with the configured joint and velocity
/// noise, a random heading, the feet just above the ground at the base position `place(r)`
/// (called after the joints, heading and velocity are drawn), and a sampled command.
pub fn reset_standing(
    ctx: &TaskCtx,
    r: &mut RobotState,
    place: impl FnOnce(&mut RobotState) -> [f64; 2],
) -> Result<(), SimError> {
    let e = &ctx.config.env;
    let mut joints = NOMINAL_JOINTS;
    for j in joints.iter_mut() {
        *j += r.noise(e.reset_joint_noise);
    }
    let yaw = r
        .rng
        .random_range(-std::f64::consts::PI..std::f64::consts::PI);
    let mut vel = [0.0; 6];
    for x in vel.iter_mut() {
        *x = r.noise(e.reset_velocity_noise);
    }
    let xy = place(r);
    place_on_ground(&ctx.shared, &mut r.sim, xy, yaw, &joints, vel, 0.005)?;
    r.command = sample_command(&ctx.config, &mut r.rng);
    r.command_timer = (ctx.config.commands.resample_s / ctx.dt()).round() as u64;
    // After every other draw: a disabled randomisation changes nothing.
    crate::randomization::apply_at_reset(ctx, r)?;
    r.start_episode();
    Ok(())
}

/// A step's reward before the termination cost, clipped at zero if `only_positive`.
pub fn clip_step_reward(only_positive: bool, step: f64) -> f64 {
    if only_positive {
        step.max(0.0)
    } else {
        step
    }
}

impl Task for Locomotion {
    fn kind(&self) -> TaskKind {
        TaskKind::Locomotion
    }

    fn obs_dim(&self) -> usize {
        OBS_DIM
    }

    fn terms(&self) -> &'static [Term] {
        &TERMS
    }

    fn action_reference(&self) -> &'static [f64; NJ] {
        &NOMINAL_JOINTS
    }

    fn reset(&self, ctx: &TaskCtx, r: &mut RobotState) -> Result<(), SimError> {
        let flat = matches!(ctx.shared.terrain.as_ref(), crate::terrain::Terrain::Flat);
        reset_standing(ctx, r, |r| {
            // Spread the robots over the terrain so they do not all stand on the same spot.
            if flat {
                [0.0, 0.0]
            } else {
                [r.rng.random_range(-5.0..5.0), r.rng.random_range(-5.0..5.0)]
            }
        })
    }

    fn observe(&self, ctx: &TaskCtx, r: &mut RobotState, noisy: bool, out: &mut [f32]) {
        let mut k = 0;
        for i in 0..3 {
            push(out, &mut k, r.command[i]);
        }
        let on = noisy && ctx.config.noise.enabled;
        let h = r.observed_height()
            + if on {
                r.noise(ctx.config.noise.height)
            } else {
                0.0
            };
        push(out, &mut k, h);
        write_proprioception(ctx, r, noisy, true, out, &mut k);
        debug_assert_eq!(k, OBS_DIM);
    }

    fn reward(&self, ctx: &TaskCtx, r: &RobotState, terminated: bool, terms: &mut Terms) -> f64 {
        let w = &ctx.config.rewards;
        let dt = ctx.dt();
        let kin = &r.sim.kin;
        let cmd = r.command;
        let moving = cmd.iter().any(|c| c.abs() > 1e-9);
        let seed = w.formulas == Formulas::Seed;
        let (lin, ang) = if seed {
            (
                costs::seed_kernel(
                    costs::l1_error(kin.lin_vel_base, [cmd[0], cmd[1], 0.0]),
                    w.lin_vel_scale,
                ),
                costs::seed_kernel(
                    costs::l1_error(kin.ang_vel_base, [0.0, 0.0, cmd[2]]),
                    w.ang_vel_scale,
                ),
            )
        } else {
            (
                costs::tracking(
                    costs::linear_velocity_error(kin.lin_vel_base, [cmd[0], cmd[1]]),
                    w.lin_vel_scale,
                ),
                costs::tracking(
                    costs::angular_velocity_error(kin.ang_vel_base, cmd[2]),
                    w.ang_vel_scale,
                ),
            )
        };
        let (height, joint_position) = if seed {
            (
                costs::low_height(kin.height, w.low_height),
                costs::joint_angle_distance(r.sim.joint_pos(), &NOMINAL_JOINTS),
            )
        } else {
            (
                costs::height(kin.height, w.height_target),
                costs::joint_position(r.sim.joint_pos(), &NOMINAL_JOINTS),
            )
        };
        // Air time: rewarded when a foot lands after a swing longer than the target.
        let mut air = 0.0;
        if moving {
            for leg in 0..NLEGS {
                let touch = r.sim.summary.foot_contact[leg];
                if touch && !r.gait.prev_contact[leg] {
                    air += r.gait.air_time[leg] - w.air_time_target;
                }
            }
        }
        let c = ctx.curriculum;
        let ab = &kin.ang_vel_base;
        let posture = [
            (Term::LinVel, w.lin_vel * lin * dt),
            (Term::AngVel, w.ang_vel * ang * dt),
            (Term::Height, -w.height * height * dt),
            (
                Term::JointPosition,
                -c * w.joint_position * joint_position * dt,
            ),
            (
                Term::Orientation,
                -w.orientation * costs::orientation(kin.gravity_base) * dt,
            ),
            (
                Term::VerticalVelocity,
                -w.vertical_velocity * kin.lin_vel_base[2].powi(2) * dt,
            ),
            (
                Term::RollPitchRate,
                -c * w.roll_pitch_rate * (ab[0].powi(2) + ab[1].powi(2)) * dt,
            ),
        ];
        for (t, v) in posture {
            terms[t] = v;
        }
        let reg = regularization(ctx, r, terms);
        terms[Term::AirTime] = w.air_time * air * dt;
        terms[Term::Termination] = if terminated { -w.termination } else { 0.0 };
        let step = posture.iter().map(|(_, v)| v).sum::<f64>() + reg + terms[Term::AirTime];
        clip_step_reward(w.only_positive, step) + terms[Term::Termination]
    }

    /// [`evaluate_walking`] with this task's termination and reward.
    fn evaluate(&self, ctx: &TaskCtx, r: &mut RobotState) -> Outcome {
        evaluate_walking(self, ctx, r)
    }

    fn terminated(&self, ctx: &TaskCtx, r: &RobotState) -> bool {
        let s = &r.sim.summary;
        s.base_contact || s.thigh_contact || r.sim.kin.height < ctx.config.env.min_base_height
    }
}

/// The control step's judgement of a walking task (locomotion, and the rough-terrain task with
/// its own termination): [`judge`] with `task`'s termination and reward, then the gait memory
/// (after the reward, which reads the swing duration), the command (after the metrics, which
/// read it), and a push when the randomisation's push interval has elapsed
/// ([`crate::randomization::maybe_push`]).
pub fn evaluate_walking<T: Task + ?Sized>(task: &T, ctx: &TaskCtx, r: &mut RobotState) -> Outcome {
    let outcome = judge(task, ctx, r);
    let dt = ctx.dt();
    let contact = r.sim.summary.foot_contact;
    r.gait.update(&contact, dt);
    r.tick_command(&ctx.config, dt);
    crate::randomization::maybe_push(ctx, r);
    outcome
}
