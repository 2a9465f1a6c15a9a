//! Recording an episode of a policy for the replay viewer ([`crate::viewer`]): the robot's
//! collision primitives as the visual model, body poses, foot contacts, the command and the
//! base velocity at a fixed frame rate.

use crate::config::Config;
use crate::env::{AnymalEnv, EnvError};
use crate::eval::Actor;
use crate::robot::BodyClass;
use crate::task::Task;
use crate::terrain::Terrain;
use crate::viewer::{self, BodyVisual, Frame, Pose, Recording, ShapeVisual};
use dynamics::{Data, SE3};
use rl::env::{StepBuffers, VecEnv};
use std::sync::Arc;

fn pose(m: &SE3) -> Pose {
    Pose {
        p: [m.translation.x, m.translation.y, m.translation.z],
        q: m.quaternion_xyzw(),
    }
}

fn colour(class: BodyClass, is_foot: bool) -> [f32; 3] {
    if is_foot {
        return [0.1, 0.1, 0.1];
    }
    match class {
        BodyClass::Base => [0.93, 0.48, 0.1],
        BodyClass::Hip => [0.55, 0.55, 0.58],
        BodyClass::Thigh => [0.93, 0.48, 0.1],
        BodyClass::Shank => [0.2, 0.2, 0.22],
    }
}

/// What [`record`] produced besides the recording.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlaySummary {
    /// Simulated time (s).
    pub seconds: f64,
    /// Whether the episode ended in a fall.
    pub fell: bool,
    /// Mean forward and lateral base velocity (base frame) and yaw rate.
    pub mean_velocity: [f64; 3],
    /// Distance travelled in the plane (m).
    pub distance: f64,
}

/// What to record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordOptions {
    /// Simulated time (s); the recording stops earlier at a fall.
    pub seconds: f64,
    /// A fixed command, or `None` for commands sampled as in training.
    pub command: Option<[f64; 3]>,
    /// Seed of the initial state and commands.
    pub seed: u64,
    /// Frames per second of the recording.
    pub fps: f64,
    /// A push: at `time` (s) the base's velocity changes by `velocity` (m/s, in the heading
    /// frame: x forward, y left, z up; the joint velocities are kept, so the whole robot
    /// takes that velocity change: an impulse of its total mass, 52 kg, times it,
    /// [`crate::selector::push_robot`]).
    pub push: Option<Push>,
}

/// A push of a recording (see [`RecordOptions::push`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Push {
    /// When (s).
    pub time: f64,
    /// The base velocity it adds (m/s, heading frame: the base's yaw only).
    pub velocity: [f64; 3],
}

/// Runs one robot with `actor` as `options` say and returns the recording. `label` gives the
/// text shown per frame (e.g. the selected behaviour).
pub fn record(
    config: &Config,
    task: Arc<dyn Task>,
    actor: &mut dyn Actor,
    options: RecordOptions,
    label: &mut dyn FnMut(&AnymalEnv) -> String,
) -> Result<(Recording, PlaySummary), EnvError> {
    let RecordOptions {
        seconds,
        command,
        seed,
        fps,
        push,
    } = options;
    let mut c = config.clone();
    c.env.num_envs = 1;
    c.env.episode_s = seconds;
    let mut env = AnymalEnv::new(c, task.clone(), false)?;
    env.set_curriculum(1.0);
    let od = env.obs_dim();
    let mut obs = vec![0.0; od];
    let mut final_obs = vec![0.0; od];
    let mut actions = vec![0.0; env.action_dim()];
    let (mut rew, mut te, mut tr) = (vec![0.0], vec![false], vec![false]);
    env.reset(seed, &mut obs);
    if let Some(cmd) = command {
        let r = &mut env.robots_mut()[0];
        r.command = cmd;
        r.command_timer = u64::MAX;
        env.observe(0, &mut obs);
    }
    let shared = &env.ctx().shared;
    let robot = shared.robot.clone();
    let model = &robot.model;
    // Visual model: the collision primitives grouped by body.
    let mut bodies: Vec<BodyVisual> = Vec::new();
    let mut body_joint: Vec<usize> = Vec::new();
    for s in shared.collision.shapes() {
        let k = match body_joint.iter().position(|&j| j == s.joint) {
            Some(k) => k,
            None => {
                body_joint.push(s.joint);
                bodies.push(BodyVisual {
                    name: model.joint(s.joint).name.clone(),
                    shapes: Vec::new(),
                });
                body_joint.len() - 1
            }
        };
        let shape = match s.shape {
            dynamics::Shape::Box { half_extents } => viewer::Shape::Box {
                half_extents: [half_extents.x, half_extents.y, half_extents.z],
            },
            dynamics::Shape::Sphere { radius } => viewer::Shape::Sphere { radius },
            dynamics::Shape::Cylinder {
                radius,
                half_length,
            } => viewer::Shape::Cylinder {
                radius,
                half_length,
            },
            dynamics::Shape::Capsule {
                radius,
                half_length,
            } => viewer::Shape::Capsule {
                radius,
                half_length,
            },
            dynamics::Shape::Mesh { .. } => continue,
        };
        let is_foot = matches!(s.shape, dynamics::Shape::Sphere { .. });
        bodies[k].shapes.push(ShapeVisual {
            shape,
            placement: pose(&s.placement),
            color: colour(robot.body_class[s.joint], is_foot),
        });
    }
    // The base first: the viewer's camera follows body 0.
    if let Some(k) = body_joint.iter().position(|&j| j == 1) {
        bodies.swap(0, k);
        body_joint.swap(0, k);
    }
    let ground = match shared.terrain.as_ref() {
        Terrain::Flat => viewer::Ground::Plane { height: 0.0 },
        Terrain::Grid {
            n, size, heights, ..
        } => {
            // Crop to 12 m around the robot's start so the page stays small.
            let h = size / (*n - 1) as f64;
            let half = ((6.0 / h).ceil() as usize).min((*n - 1) / 2);
            let p = env.robots()[0].sim.kin.base_pos;
            let index =
                |x: f64| ((x + size / 2.0) / h).round().clamp(0.0, (*n - 1) as f64) as usize;
            let c = |x: f64| index(x).clamp(half, *n - 1 - half);
            let (cx, cy) = (c(p[0]), c(p[1]));
            let (xlo, ylo) = (cx - half, cy - half);
            let m = 2 * half + 1;
            let mut hs = Vec::with_capacity(m * m);
            for iy in ylo..ylo + m {
                for ix in xlo..xlo + m {
                    hs.push(heights[iy * n + ix]);
                }
            }
            viewer::Ground::HeightField {
                nx: m,
                ny: m,
                x0: -size / 2.0 + xlo as f64 * h,
                y0: -size / 2.0 + ylo as f64 * h,
                dx: h,
                dy: h,
                heights: hs,
            }
        }
    };
    let mut data = Data::new(model);
    let dt = env.ctx().dt();
    let every = ((1.0 / fps) / dt).round().max(1.0) as u64;
    let mut frames = Vec::new();
    let steps = (seconds / dt).round() as u64;
    let mut summary = PlaySummary::default();
    let start = env.robots()[0].sim.kin.base_pos;
    let mut vel_sum = [0.0; 3];
    let mut n_steps = 0u64;
    for k in 0..=steps {
        if k % every == 0 || k == steps {
            let r = &env.robots()[0];
            dynamics::forward_kinematics(model, &mut data, &r.sim.q);
            let body_poses = body_joint.iter().map(|&j| pose(&data.oMi[j])).collect();
            let contacts = r
                .sim
                .world
                .report()
                .contacts
                .iter()
                .filter(|c| c.impulse_local.z > 0.0)
                .map(|c| [c.contact.point.x, c.contact.point.y, c.contact.point.z])
                .collect();
            frames.push(Frame {
                t: k as f64 * dt,
                body_poses,
                contacts,
                command: r.command,
                base_velocity: [
                    r.sim.kin.lin_vel_base[0],
                    r.sim.kin.lin_vel_base[1],
                    r.sim.kin.ang_vel_base[2],
                ],
                label: label(&env),
            });
        }
        if k == steps {
            break;
        }
        if let Some(p) = push.filter(|p| k == (p.time / dt).round() as u64) {
            let yaw = env.robots()[0].sim.kin.yaw;
            let (c, s) = (yaw.cos(), yaw.sin());
            let v = p.velocity;
            env.push_robot(0, [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]);
            env.observe(0, &mut obs);
        }
        actor.act(&obs, &mut actions);
        env.step(
            &actions,
            StepBuffers {
                obs: &mut obs,
                rewards: &mut rew,
                terminated: &mut te,
                truncated: &mut tr,
                final_obs: &mut final_obs,
            },
        );
        if let Some(cmd) = command {
            let r = &mut env.robots_mut()[0];
            r.command = cmd;
            r.command_timer = u64::MAX;
        }
        if te[0] || tr[0] {
            summary.fell = te[0];
            break;
        }
        let kin = env.robots()[0].sim.kin;
        vel_sum[0] += kin.lin_vel_base[0];
        vel_sum[1] += kin.lin_vel_base[1];
        vel_sum[2] += kin.ang_vel_base[2];
        n_steps += 1;
        summary.distance = (kin.base_pos[0] - start[0]).hypot(kin.base_pos[1] - start[1]);
    }
    summary.seconds = n_steps as f64 * dt;
    if n_steps > 0 {
        summary.mean_velocity = vel_sum.map(|x| x / n_steps as f64);
    }
    let title = match command {
        Some(c) => format!(
            "ANYmal C, {}, command ({:.2}, {:.2}, {:.2})",
            task.kind().name(),
            c[0],
            c[1],
            c[2]
        ),
        None => format!("ANYmal C, {}", task.kind().name()),
    };
    Ok((
        Recording {
            title,
            dt: every as f64 * dt,
            bodies,
            ground,
            frames,
        },
        summary,
    ))
}
