//! One simulated ANYmal: its contact world, state and actuator, advanced one control period at
//! a time (several physics steps), with a summary of what happened for the reward terms.
//!
//! Everything here is preallocated when the robot is built; [`RobotSim::control_step`] does not
//! allocate.

use crate::robot::{BodyClass, Robot, NJ, NLEGS};
use actuator::{Actuator, ActuatorModel, StepInput};
use contact::{CollisionModel, ContactError, ContactKind, Ground, World, WorldSettings};
use dynamics::{Data, ReferenceFrame};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::sync::Arc;

/// Why a control step could not be completed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The contact world refused the step (a non-finite state or input).
    #[error("physics step failed: {0}")]
    Physics(#[from] ContactError),
    /// The actuator model refused its inputs.
    #[error("actuator step failed: {0}")]
    Actuator(#[from] actuator::ActuatorError),
    /// A domain-randomisation value cannot be applied (non-finite, or a base mass that would
    /// not stay positive).
    #[error("{what}: {detail}")]
    Randomization {
        /// Which value (e.g. "added base mass").
        what: &'static str,
        /// What was expected and what was given.
        detail: String,
    },
}

/// What the robots of one environment share (immutable after construction).
#[derive(Debug)]
pub struct SimShared {
    /// The robot.
    pub robot: Arc<Robot>,
    /// Its dynamics model, shared by every robot's world.
    pub model: Arc<dynamics::Model>,
    /// Collision shapes (with the self-collision pairs).
    pub collision: Arc<CollisionModel>,
    /// The ground.
    pub ground: Arc<Ground>,
    /// Height of the ground under a point (for the base height and foot clearance).
    pub terrain: Arc<crate::terrain::Terrain>,
    /// For each collision shape, the leg whose foot sphere it is (`None` for other shapes).
    pub shape_leg: Vec<Option<usize>>,
    /// Physics settings (time step etc.).
    pub settings: WorldSettings,
    /// Physics steps per control step.
    pub decimation: usize,
    /// Parameters of every robot's contact solver (the bisection method).
    pub solver: contact::BisectionSettings,
}

impl SimShared {
    /// Builds the shared parts: self-collision between the legs and between legs and base is
    /// enabled when `self_collision` is set.
    pub fn new(
        robot: Arc<Robot>,
        terrain: crate::terrain::Terrain,
        friction: f64,
        settings: WorldSettings,
        decimation: usize,
        self_collision: bool,
    ) -> Result<Self, ContactError> {
        let model = &robot.model;
        let mut collision = CollisionModel::from_model(model)?;
        if self_collision {
            let class = robot.body_class.clone();
            collision.set_self_collision(model, |a, b| {
                // Shanks and thighs of different legs, and shanks against the base.
                let (ca, cb) = (class[a], class[b]);
                !matches!((ca, cb), (BodyClass::Hip, _) | (_, BodyClass::Hip))
            });
        }
        let shape_leg = collision
            .shapes()
            .iter()
            .map(|s| {
                let leg = robot.foot_joint.iter().position(|&j| j == s.joint)?;
                matches!(s.shape, dynamics::Shape::Sphere { .. }).then_some(leg)
            })
            .collect();
        let ground = Arc::new(terrain.ground(friction)?);
        Ok(Self {
            model: Arc::new(robot.model.clone()),
            robot,
            collision: Arc::new(collision),
            ground,
            terrain: Arc::new(terrain),
            shape_leg,
            settings,
            decimation,
            solver: contact::BisectionSettings::default(),
        })
    }

    /// Control period (s).
    pub fn control_dt(&self) -> f64 {
        self.settings.dt * self.decimation as f64
    }
}

/// What happened during one control period, for the reward terms and evaluation metrics.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ControlSummary {
    /// Whether each foot touched the ground at the last physics step.
    pub foot_contact: [bool; NLEGS],
    /// Summed normal impulse of each foot over the period (N s).
    pub foot_impulse: [f64; NLEGS],
    /// Mean over the physics steps of the summed squared slip speed of the feet in contact
    /// ((m/s)²).
    pub foot_slip_sq: f64,
    /// Mean over the physics steps of the summed slip speed of the feet in contact (m/s).
    pub foot_slip: f64,
    /// Summed impulse magnitude of ground contacts of bodies other than the feet (N s).
    pub body_impulse: f64,
    /// Mean over the physics steps of the summed squared slip speed of those contacts.
    pub body_slip_sq: f64,
    /// The base touched the ground.
    pub base_contact: bool,
    /// A hip or thigh touched the ground.
    pub thigh_contact: bool,
    /// A shank touched the ground with something other than its foot.
    pub shank_contact: bool,
    /// Largest number of self-colliding body pairs in a physics step.
    pub self_collisions: usize,
    /// Mean over the physics steps of `‖τ‖²` (N² m²).
    pub torque_sq: f64,
    /// Mean over the physics steps of `Σ|τ|/12` (N m).
    pub torque_abs: f64,
    /// Mean positive mechanical power `Σ max(0, τ q̇)` (W).
    pub power: f64,
    /// Mean absolute mechanical power `Σ |τ q̇|` (W).
    pub power_abs: f64,
    /// Highest joint speed `|q̇|` at the end of any physics step (rad/s).
    pub max_joint_speed: f64,
    /// Joint torques of the last physics step (N m).
    pub torque: [f64; NJ],
    /// Physics steps whose contact solver did not converge.
    pub unconverged: usize,
    /// Mean over the physics steps of the mean impulse magnitude of the ground contacts other
    /// than the feet, `Σ ‖i_c‖ / (|I_c| − |I_c,f|)` (N s; 0 in a step without such contacts):
    /// the seed's body-impulse cost `c_bi`.
    pub body_impulse_mean: f64,
    /// Mean over the physics steps of the mean squared slip speed of all ground contacts,
    /// `Σ ‖v_c‖² / |I_c|` ((m/s)²): the seed's body-slippage cost `c_bs`.
    pub contact_slip_sq_mean: f64,
    /// Ground contacts of bodies other than the feet at the last physics step.
    pub body_contacts: usize,
}

/// Kinematic quantities of the robot at the end of a control step, in the forms the
/// observations and rewards use.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Kinematics {
    /// Base position (world).
    pub base_pos: [f64; 3],
    /// Base rotation (base to world), row-major.
    pub base_rot: [[f64; 3]; 3],
    /// Gravity direction in the base frame (unit).
    pub gravity_base: [f64; 3],
    /// Base linear velocity in the base frame.
    pub lin_vel_base: [f64; 3],
    /// Base angular velocity in the base frame.
    pub ang_vel_base: [f64; 3],
    /// Base linear velocity in the world frame.
    pub lin_vel_world: [f64; 3],
    /// Base height above the terrain under it.
    pub height: f64,
    /// Foot positions (world).
    pub foot_pos: [[f64; 3]; NLEGS],
    /// Foot velocities (world).
    pub foot_vel: [[f64; 3]; NLEGS],
    /// Height of each foot above the terrain under it.
    pub foot_height: [f64; NLEGS],
    /// Yaw angle of the base (rad).
    pub yaw: f64,
}

/// What a [`RobotSim`] carries from one control step to the next: the state `(q, v)`, the
/// drive's internal state (the LSTM's recurrent state, ...), the contact world's warm start and
/// the last step's summary. The kinematics and workspaces follow from these, so a simulation
/// restored with [`RobotSim::set_state`] continues bit-identically (training checkpoints).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimState {
    q: Vec<f64>,
    v: Vec<f64>,
    actuator: actuator::ActuatorState,
    world: contact::WorldState,
    summary: ControlSummary,
}

/// One simulated robot.
#[derive(Clone, Debug)]
pub struct RobotSim {
    /// The contact world (with its workspaces).
    pub world: World,
    /// Configuration (19).
    pub q: Vec<f64>,
    /// Velocity (18).
    pub v: Vec<f64>,
    /// The joint drives.
    pub actuator: ActuatorModel,
    /// Summary of the last control step.
    pub summary: ControlSummary,
    /// Kinematics after the last control step (or reset).
    pub kin: Kinematics,
    tau: Vec<f64>,
    torque: [f64; NJ],
    data: Data,
}

impl RobotSim {
    /// A robot of `shared`, driven by `actuator`, at the neutral configuration.
    pub fn new(shared: &SimShared, actuator: ActuatorModel) -> Result<Self, ContactError> {
        let mut world = World::with_collision(
            shared.model.clone(),
            shared.collision.clone(),
            shared.ground.clone(),
            shared.settings,
        )?;
        world.set_solver(contact::Solver::Bisection(contact::BisectionSolver::new(
            shared.solver,
        )));
        let m = &shared.robot.model;
        Ok(Self {
            world,
            q: m.neutral_configuration().as_slice().to_vec(),
            v: vec![0.0; m.nv()],
            actuator,
            summary: ControlSummary::default(),
            kin: Kinematics::default(),
            tau: vec![0.0; m.nv()],
            torque: [0.0; NJ],
            data: Data::new(m),
        })
    }

    /// Puts the robot at `(q, v)`, resets the actuator, the warm start and the summaries.
    pub fn reset(&mut self, shared: &SimShared, q: &[f64], v: &[f64]) -> Result<(), SimError> {
        self.q.copy_from_slice(q);
        self.v.copy_from_slice(v);
        dynamics::normalize(&shared.robot.model, &mut self.q);
        self.actuator.reset(&self.q[7..], &self.v[6..])?;
        self.world.reset_warm_start();
        self.summary = ControlSummary::default();
        self.update_kinematics(shared);
        Ok(())
    }

    /// The state carried between control steps (see [`SimState`]).
    pub fn state(&self) -> SimState {
        SimState {
            q: self.q.clone(),
            v: self.v.clone(),
            actuator: self.actuator.state(),
            world: self.world.state(),
            summary: self.summary,
        }
    }

    /// Restores a state from [`Self::state`] of a robot of the same description and drive
    /// model, and recomputes the kinematics; otherwise an error says what does not fit.
    pub fn set_state(&mut self, shared: &SimShared, state: &SimState) -> Result<(), String> {
        if state.q.len() != self.q.len() || state.v.len() != self.v.len() {
            return Err(format!(
                "the saved robot has {} position and {} velocity coordinates, this one {} and {}",
                state.q.len(),
                state.v.len(),
                self.q.len(),
                self.v.len()
            ));
        }
        self.actuator
            .set_state(&state.actuator)
            .map_err(|e| e.to_string())?;
        self.q.copy_from_slice(&state.q);
        self.v.copy_from_slice(&state.v);
        self.world.set_state(&state.world);
        self.summary = state.summary;
        self.update_kinematics(shared);
        Ok(())
    }

    /// Advances one control period: `decimation` physics steps of the actuator and the world
    /// towards the joint position `targets`; fills [`Self::summary`] and [`Self::kin`].
    /// On error the state is the last good one.
    pub fn control_step(
        &mut self,
        shared: &SimShared,
        targets: &[f64; NJ],
    ) -> Result<(), SimError> {
        self.control_step_observed(shared, targets, |_, _, _| {})
    }

    /// [`Self::control_step`], calling `observe(k, report, v)` after physics step `k` with
    /// its report and the new velocities (for diagnostics: the `blowup_probe` example traces
    /// a step with it; the no-op observer of `control_step` compiles away).
    pub fn control_step_observed(
        &mut self,
        shared: &SimShared,
        targets: &[f64; NJ],
        mut observe: impl FnMut(usize, &contact::StepReport, &[f64]),
    ) -> Result<(), SimError> {
        let n = shared.decimation;
        let inv_n = 1.0 / n as f64;
        let mut s = ControlSummary::default();
        let class = &shared.robot.body_class;
        for k in 0..n {
            self.actuator.step(
                &StepInput::new(targets, &self.q[7..], &self.v[6..]),
                &mut self.torque,
            )?;
            self.tau[..6].fill(0.0);
            self.tau[6..].copy_from_slice(&self.torque);
            let report = self.world.step(&mut self.q, &mut self.v, &self.tau)?;
            observe(k, report, &self.v);
            if !report.solve.converged {
                s.unconverged += 1;
            }
            s.foot_contact = [false; NLEGS];
            let mut foot_slip_sq = 0.0;
            let mut foot_slip = 0.0;
            let mut body_slip_sq = 0.0;
            let (mut n_body, mut n_all) = (0usize, 0usize);
            let (mut body_impulse, mut all_slip_sq) = (0.0, 0.0);
            for c in &report.contacts {
                if c.contact.kind != ContactKind::Ground || c.impulse_local.z <= 0.0 {
                    continue;
                }
                let slip = c.slip_speed();
                n_all += 1;
                all_slip_sq += slip * slip;
                if let Some(leg) = shared.shape_leg[c.contact.shape] {
                    s.foot_contact[leg] = true;
                    s.foot_impulse[leg] += c.impulse_local.z;
                    foot_slip_sq += slip * slip;
                    foot_slip += slip;
                } else {
                    let impulse = c.impulse.norm();
                    s.body_impulse += impulse;
                    body_impulse += impulse;
                    n_body += 1;
                    body_slip_sq += slip * slip;
                    match class[c.contact.body] {
                        BodyClass::Base => s.base_contact = true,
                        BodyClass::Hip | BodyClass::Thigh => s.thigh_contact = true,
                        BodyClass::Shank => s.shank_contact = true,
                    }
                }
            }
            s.body_contacts = n_body;
            if n_body > 0 {
                s.body_impulse_mean += body_impulse / n_body as f64 * inv_n;
            }
            if n_all > 0 {
                s.contact_slip_sq_mean += all_slip_sq / n_all as f64 * inv_n;
            }
            s.foot_slip_sq += foot_slip_sq * inv_n;
            s.foot_slip += foot_slip * inv_n;
            s.body_slip_sq += body_slip_sq * inv_n;
            s.self_collisions = s.self_collisions.max(report.self_collisions.len());
            let mut tsq = 0.0;
            let mut tabs = 0.0;
            let mut p = 0.0;
            let mut pabs = 0.0;
            for j in 0..NJ {
                let t = self.torque[j];
                let w = self.v[6 + j];
                tsq += t * t;
                tabs += t.abs();
                p += (t * w).max(0.0);
                pabs += (t * w).abs();
                s.max_joint_speed = s.max_joint_speed.max(w.abs());
            }
            s.torque_sq += tsq * inv_n;
            s.torque_abs += tabs / NJ as f64 * inv_n;
            s.power += p * inv_n;
            s.power_abs += pabs * inv_n;
        }
        s.torque = self.torque;
        self.summary = s;
        self.update_kinematics(shared);
        Ok(())
    }

    /// Adds `kg` to the mass of the floating base of this robot only (negative: removes it);
    /// 0 restores the shared model's base inertia exactly.
    ///
    /// The base keeps its centre of mass; its rotational inertia about it is scaled by
    /// `(m + kg) / m` (the added mass spread like the base's own). The first call with a
    /// non-zero `kg` gives this robot's world its own copy of [`SimShared::model`] (it
    /// allocates, once); later calls write into that copy and do not allocate. Only the
    /// dynamics of the world see the change (its mass matrix, gravity and contact forces); the
    /// kinematics ([`Self::kin`]) do not depend on masses. Errors: a non-finite `kg`, or a
    /// base mass `m + kg` that would not be positive; the model is then unchanged.
    pub fn set_added_base_mass(&mut self, shared: &SimShared, kg: f64) -> Result<(), SimError> {
        let base = shared.robot.base_joint();
        let original = shared.model.inertias()[base];
        let m = original.mass + kg;
        if !(kg.is_finite() && m > 0.0) {
            return Err(SimError::Randomization {
                what: "added base mass",
                detail: format!(
                    "expected a finite mass above -{} kg (the base's), got {kg}",
                    original.mass
                ),
            });
        }
        if kg == 0.0 && !self.world.owns_model() {
            // Still the shared model: nothing to restore.
            return Ok(());
        }
        let inertia = if kg == 0.0 {
            original
        } else {
            dynamics::Inertia::new(m, original.com, original.inertia * (m / original.mass))
        };
        self.world
            .model_mut()
            .set_body_inertia(base, inertia)
            .map_err(|e| SimError::Randomization {
                what: "added base mass",
                detail: e.to_string(),
            })
    }

    /// The mass currently added to this robot's base (kg; 0 with the shared model).
    pub fn added_base_mass(&self, shared: &SimShared) -> f64 {
        let base = shared.robot.base_joint();
        self.world.model().inertias()[base].mass - shared.model.inertias()[base].mass
    }

    /// Sets the friction coefficient of this robot's ground contacts (`Some`), in place of the
    /// terrain's [`SimShared::ground`] one, or restores the terrain's (`None`); see
    /// [`World::set_ground_friction`]. A setting, not part of [`SimState`].
    pub fn set_ground_friction(&mut self, mu: Option<f64>) -> Result<(), SimError> {
        Ok(self.world.set_ground_friction(mu)?)
    }

    /// Recomputes [`Self::kin`] from the current state.
    pub fn update_kinematics(&mut self, shared: &SimShared) {
        let model = &shared.robot.model;
        dynamics::forward_kinematics_velocity(model, &mut self.data, &self.q, &self.v);
        let k = &mut self.kin;
        let quat = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            self.q[6], self.q[3], self.q[4], self.q[5],
        ));
        let r: Matrix3<f64> = *quat.to_rotation_matrix().matrix();
        let vb = Vector3::new(self.v[0], self.v[1], self.v[2]);
        let g = r.transpose() * Vector3::new(0.0, 0.0, -1.0);
        let vw = r * vb;
        k.base_pos = [self.q[0], self.q[1], self.q[2]];
        for i in 0..3 {
            for j in 0..3 {
                k.base_rot[i][j] = r[(i, j)];
            }
        }
        k.gravity_base = [g.x, g.y, g.z];
        k.lin_vel_base = [vb.x, vb.y, vb.z];
        k.ang_vel_base = [self.v[3], self.v[4], self.v[5]];
        k.lin_vel_world = [vw.x, vw.y, vw.z];
        k.height = self.q[2] - shared.terrain.height(self.q[0], self.q[1]);
        k.yaw = r[(1, 0)].atan2(r[(0, 0)]);
        for leg in 0..NLEGS {
            let f = shared.robot.feet[leg];
            let m = dynamics::update_frame_placement(model, &mut self.data, f);
            let vel =
                dynamics::frame_velocity(model, &self.data, f, ReferenceFrame::LocalWorldAligned);
            let p = m.translation;
            k.foot_pos[leg] = [p.x, p.y, p.z];
            k.foot_vel[leg] = [vel.linear.x, vel.linear.y, vel.linear.z];
            k.foot_height[leg] = p.z - shared.terrain.height(p.x, p.y);
        }
    }

    /// Height of the robot's lowest point above the terrain under its base: the lowest point
    /// of any collision shape (exact for the primitives; after a reset or a step, which update
    /// the placements).
    pub fn lowest_point(&self, shared: &SimShared) -> f64 {
        let ground = shared.terrain.height(self.q[0], self.q[1]);
        shared
            .collision
            .shapes()
            .iter()
            .map(|s| {
                let m = s.world_placement(&self.data.oMi[s.joint]);
                // Row z of the rotation: how far each shape axis reaches down.
                let rz = m.rotation.row(2);
                let (ax, ay, az) = (rz[0].abs(), rz[1].abs(), rz[2].abs());
                let reach = match s.shape {
                    dynamics::Shape::Sphere { radius } => radius,
                    dynamics::Shape::Box { half_extents: h } => ax * h.x + ay * h.y + az * h.z,
                    dynamics::Shape::Cylinder {
                        radius,
                        half_length,
                    } => az * half_length + radius * (1.0 - az * az).max(0.0).sqrt(),
                    dynamics::Shape::Capsule {
                        radius,
                        half_length,
                    } => az * half_length + radius,
                    _ => s.bounding_radius,
                };
                m.translation.z - reach - ground
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Joint positions (12).
    pub fn joint_pos(&self) -> &[f64] {
        &self.q[7..]
    }

    /// Joint velocities (12).
    pub fn joint_vel(&self) -> &[f64] {
        &self.v[6..]
    }

    /// Whether the state is finite.
    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(&self.v).all(|x| x.is_finite())
    }
}
