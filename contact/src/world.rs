//! The time-stepping [`World`]: a model, its ground, a contact solver, a time step and
//! preallocated workspaces.
//!
//! One step (semi-implicit Euler at velocity level, one CRBA and one tree-sparse factorisation)
//! is a sequence of stages, one method each, run by [`World::step`]:
//! 1. `free_velocity`: `M(q)` by `dynamics::crba` (which also gives the body placements `oMi`
//!    and the world-frame joint Jacobian that detection, the constraint rows and the nonlinear
//!    effects reuse), `nle(q, v)` by `dynamics::nonlinear_effects_world`, `M = L' D L` by
//!    `dynamics::cholesky::decompose`, and `v_free = v + dt M^-1 (tau - nle)`;
//! 2. `detect`: collision detection at `q` (shapes against the ground, optional
//!    self-collision);
//! 3. `find_active_limits`: one-sided rows for joint position limits within
//!    [`WorldSettings::limit_margin`];
//! 4. `constraint_rows`: contact Jacobian rows (contact frame `(t1, t2, n)` times the point
//!    Jacobian, `dynamics::add_point_jacobian_rows`), stored only on the degrees of freedom
//!    that move the touched bodies ([`SparseRows`]); `c = J v_free + b(gap)`, the rows whitened
//!    by the factor, and `G = J M^-1 J'` when needed;
//! 5. `warm_start`: the previous step's impulses of the same contact features and limits;
//! 6. `solve`: the impulses;
//! 7. `integrate`: `v+ = v_free + M^-1 J' lambda`, `q+ = dynamics::integrate_split(q, v+ dt)`
//!    (a free-flyer base on `SO(3) x R^3` rather than the SE(3) exponential of
//!    `dynamics::integrate`: see there), then `dynamics::rotate_free_flyer_velocities`;
//! 8. `write_report`: impulses, contact velocities, touching bodies, self-collisions, solver
//!    statistics, and the accuracy metrics when [`WorldSettings::metrics`] is on.
//!
//! Nothing allocates during a step once the world is built (tested with a counting allocator,
//! also for a clone), except inside the Clarabel solver and inside parry for height fields and
//! self-collision of shapes other than spheres and capsules. The model and collision shapes are
//! shared through `Arc`, so cloning a world for each robot of a batch copies only its
//! workspaces; worlds are `Send`.

use crate::collision::{CollisionModel, Contact, ContactKind, Ground};
use crate::metrics::{contact_metrics, evaluate, ContactMetrics, SolutionMetrics};
use crate::problem::CONTACT_DIM;
use crate::rows::{merge_sorted, BodySupports, SparseRows};
use crate::solver::{ContactSolver, SolveStats, Solver};
use crate::{ContactError, ContactFrame, ContactProblem, Stabilization};
use dynamics::{JointId, JointType, Model};
use nalgebra::Vector3;
use std::sync::Arc;

/// Parameters of a [`World`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldSettings {
    /// Time step (s).
    pub dt: f64,
    /// Position-error term.
    pub stabilization: Stabilization,
    /// Capacity in contacts (extra contacts of a step are dropped and counted in the report).
    pub max_contacts: usize,
    /// Whether joint position limits are enforced as one-sided constraints.
    pub joint_limits: bool,
    /// A limit row is added when the joint is closer than this to its limit (rad or m).
    pub limit_margin: f64,
    /// Whether each step computes the accuracy metrics of its solution
    /// ([`StepReport::metrics`], [`ContactReport::metrics`]). Off by default (training does not
    /// need them); when off those fields are NaN, while impulses, contact velocities, touching
    /// bodies, self-collisions and solver statistics are always reported.
    pub metrics: bool,
}

impl Default for WorldSettings {
    fn default() -> Self {
        Self {
            dt: 0.0025,
            stabilization: Stabilization::default(),
            max_contacts: 48,
            joint_limits: true,
            limit_margin: 0.05,
            metrics: false,
        }
    }
}

/// One contact of a step with its impulse and velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactReport {
    /// The detected contact (body, point, normal, gap, friction).
    pub contact: Contact,
    /// Contact frame (`t1`, `t2`, `n`).
    pub frame: ContactFrame,
    /// Impulse in the contact frame (t1, t2, n), N s, acting on `contact.body`.
    pub impulse_local: Vector3<f64>,
    /// Impulse in world coordinates (N s).
    pub impulse: Vector3<f64>,
    /// Velocity of the contact point after the step relative to the obstacle, in the contact
    /// frame (t1, t2, n), m/s, without the position-error term: `(t1, t2)` is the slip.
    pub velocity_local: Vector3<f64>,
    /// The same velocity in world coordinates.
    pub velocity: Vector3<f64>,
    /// Accuracy metrics of this contact (on the biased velocity the solver sees); NaN unless
    /// [`WorldSettings::metrics`] is on.
    pub metrics: ContactMetrics,
}

impl ContactReport {
    /// Tangential slip speed after the step (m/s).
    pub fn slip_speed(&self) -> f64 {
        self.velocity_local.x.hypot(self.velocity_local.y)
    }
}

/// One active joint-limit row of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitReport {
    /// The joint.
    pub joint: JointId,
    /// Its velocity index.
    pub dof: usize,
    /// `true` for the upper limit, `false` for the lower one.
    pub upper: bool,
    /// Distance to the limit at the start of the step (rad or m; negative beyond it).
    pub gap: f64,
    /// Impulse pushing the joint away from the limit (N m s or N s, >= 0).
    pub impulse: f64,
}

/// What a step did. Its vectors are preallocated and reused by every step.
#[derive(Debug, Clone, Default)]
pub struct StepReport {
    /// Step counter (number of steps taken before this one).
    pub step: u64,
    /// Contacts with their impulses and velocities.
    pub contacts: Vec<ContactReport>,
    /// Active joint-limit rows.
    pub limits: Vec<LimitReport>,
    /// Bodies (joint ids) touching the ground: with a ground contact carrying a positive normal
    /// impulse, each listed once.
    pub ground_bodies: Vec<JointId>,
    /// Pairs of bodies in self-collision (positive normal impulse), each listed once.
    pub self_collisions: Vec<(JointId, JointId)>,
    /// Contacts dropped because the capacity was exceeded.
    pub dropped_contacts: usize,
    /// Solver statistics (iterations, residual, convergence).
    pub solve: SolveStats,
    /// Worst-case accuracy metrics of the solution; NaN unless [`WorldSettings::metrics`] is on.
    pub metrics: SolutionMetrics,
}

impl StepReport {
    /// Sum of the world-frame contact impulses of ground contacts (N s).
    pub fn total_ground_impulse(&self) -> Vector3<f64> {
        self.contacts
            .iter()
            .filter(|c| c.contact.kind == ContactKind::Ground)
            .map(|c| c.impulse)
            .sum()
    }
}

#[derive(Debug, Clone, Copy)]
struct LimitDof {
    joint: JointId,
    iq: usize,
    iv: usize,
    lower: f64,
    upper: f64,
}

/// What identifies a constraint row from one step to the next: a contact by its shape, the
/// shape's feature (vertex, face, ...) and the other shape (none for the ground), a limit by
/// its degree of freedom and side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
enum WarmKey {
    Contact {
        shape: usize,
        feature: u32,
        other: usize,
    },
    Limit {
        dof: usize,
        upper: bool,
    },
}

impl WarmKey {
    fn of(c: &Contact) -> Self {
        let other = match c.kind {
            ContactKind::Ground => usize::MAX,
            ContactKind::SelfCollision { other_shape, .. } => other_shape,
        };
        WarmKey::Contact {
            shape: c.shape,
            feature: c.feature,
            other,
        }
    }
}

/// The impulses of the last step by [`WarmKey`], the solver's starting point for the same
/// contacts and limits in the next step. A step reads with [`WarmStart::get`] and writes the
/// next step's table between [`WarmStart::begin`] and [`WarmStart::end`]. The tables hold at
/// most a few tens of rows, for which a linear scan beats hashing.
#[derive(Debug, Clone)]
struct WarmStart {
    prev: Vec<(WarmKey, [f64; 3])>,
    next: Vec<(WarmKey, [f64; 3])>,
}

impl WarmStart {
    fn with_capacity(n: usize) -> Self {
        Self {
            prev: Vec::with_capacity(n),
            next: Vec::with_capacity(n),
        }
    }

    /// Regrows both tables to `n` entries of capacity (after a clone).
    fn reserve(&mut self, n: usize) {
        for t in [&mut self.prev, &mut self.next] {
            if t.capacity() < n {
                t.reserve_exact(n - t.len());
            }
        }
    }

    /// Forgets every impulse.
    fn clear(&mut self) {
        self.prev.clear();
    }

    /// The last step's impulse of `key` (zero if it had none).
    fn get(&self, key: WarmKey) -> [f64; 3] {
        self.prev
            .iter()
            .find(|(k, _)| *k == key)
            .map_or([0.0; 3], |(_, l)| *l)
    }

    /// Starts the table of the next step.
    fn begin(&mut self) {
        self.next.clear();
    }

    /// Records the impulse of `key` for the next step.
    fn record(&mut self, key: WarmKey, impulse: [f64; 3]) {
        self.next.push((key, impulse));
    }

    /// Makes the recorded table the one [`WarmStart::get`] reads.
    fn end(&mut self) {
        std::mem::swap(&mut self.prev, &mut self.next);
    }
}

/// What a [`World`] carries from one step to the next besides the robot's state `(q, v)`: the
/// step counter and the warm start (the last step's impulses by contact feature and limit).
/// Everything else a step computes afresh, so a world restored with [`World::set_state`]
/// continues bit-identically (a training checkpoint saves it; serializable with serde).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WorldState {
    steps: u64,
    warm: Vec<(WarmKey, [f64; 3])>,
}

/// A model, its ground, a solver, a time step and the workspaces of one simulated robot.
///
/// `clone` keeps the capacities of the workspaces (a derived `Clone` would shrink them to
/// their current lengths), so a cloned world steps without allocating and detects as many
/// contacts as the original.
#[derive(Debug)]
pub struct World {
    model: Arc<Model>,
    collision: Arc<CollisionModel>,
    ground: Arc<Ground>,
    /// The contact solver.
    pub solver: Solver,
    settings: WorldSettings,
    data: dynamics::Data,
    problem: ContactProblem,
    limit_dofs: Vec<LimitDof>,
    contacts: Vec<Contact>,
    frames: Vec<ContactFrame>,
    active_limits: Vec<(LimitDof, bool, f64)>,
    bias: Vec<f64>,
    rows: SparseRows,
    supports: BodySupports,
    v_free: Vec<f64>,
    rhs: Vec<f64>,
    q_tmp: Vec<f64>,
    lambda: Vec<f64>,
    u: Vec<f64>,
    warm: WarmStart,
    report: StepReport,
    steps: u64,
    /// `idx_v` of the free-flyer joints.
    free_flyers: Vec<usize>,
    /// Friction coefficient of every ground contact instead of the ground's own
    /// ([`World::set_ground_friction`]).
    ground_friction: Option<f64>,
}

impl Clone for World {
    fn clone(&self) -> Self {
        let mut w = Self {
            model: self.model.clone(),
            solver: self.solver.clone(),
            collision: self.collision.clone(),
            ground: self.ground.clone(),
            settings: self.settings,
            data: self.data.clone(),
            problem: self.problem.clone(),
            limit_dofs: self.limit_dofs.clone(),
            contacts: self.contacts.clone(),
            frames: self.frames.clone(),
            active_limits: self.active_limits.clone(),
            bias: self.bias.clone(),
            rows: self.rows.clone(),
            supports: self.supports.clone(),
            v_free: self.v_free.clone(),
            rhs: self.rhs.clone(),
            q_tmp: self.q_tmp.clone(),
            lambda: self.lambda.clone(),
            u: self.u.clone(),
            warm: self.warm.clone(),
            report: self.report.clone(),
            steps: self.steps,
            free_flyers: self.free_flyers.clone(),
            ground_friction: self.ground_friction,
        };
        w.restore_capacities();
        w
    }
}

#[allow(clippy::needless_range_loop)]
impl World {
    /// A world for `model` with its collision geometry, standing on `ground`, stepped with the
    /// default bisection solver.
    pub fn new(
        model: Arc<Model>,
        ground: Ground,
        settings: WorldSettings,
    ) -> Result<Self, ContactError> {
        let collision = Arc::new(CollisionModel::from_model(&model)?);
        Self::with_collision(model, collision, Arc::new(ground), settings)
    }

    /// A world with an explicit (shared) collision model and ground.
    pub fn with_collision(
        model: Arc<Model>,
        collision: Arc<CollisionModel>,
        ground: Arc<Ground>,
        settings: WorldSettings,
    ) -> Result<Self, ContactError> {
        if !(settings.dt.is_finite() && settings.dt > 0.0) {
            return Err(ContactError::InvalidInput {
                what: "WorldSettings::dt".into(),
                detail: format!("expected a positive finite time step, got {}", settings.dt),
            });
        }
        for s in collision.shapes() {
            if s.joint >= model.njoints() {
                return Err(ContactError::Model(format!(
                    "a collision shape refers to joint {} but the model has {} joints",
                    s.joint,
                    model.njoints()
                )));
            }
        }
        let nv = model.nv();
        let mut limit_dofs = Vec::new();
        for (id, j) in model.joints().iter().enumerate() {
            if matches!(
                j.jtype,
                JointType::Revolute { .. } | JointType::Prismatic { .. }
            ) {
                let lower = model.lower_position_limit()[j.idx_q];
                let upper = model.upper_position_limit()[j.idx_q];
                if lower.is_finite() || upper.is_finite() {
                    limit_dofs.push(LimitDof {
                        joint: id,
                        iq: j.idx_q,
                        iv: j.idx_v,
                        lower,
                        upper,
                    });
                }
            }
        }
        let max_c = settings.max_contacts;
        let max_l = limit_dofs.len();
        let rows = CONTACT_DIM * max_c + max_l;
        let mut solver = Solver::default();
        if let Solver::Bisection(b) = &mut solver {
            b.reserve(max_c, max_l);
        }
        let data = dynamics::Data::new(&model);
        let free_flyers = model
            .joints()
            .iter()
            .filter(|j| matches!(j.jtype, JointType::FreeFlyer))
            .map(|j| j.idx_v)
            .collect();
        Ok(Self {
            solver,
            settings,
            data,
            problem: ContactProblem::with_capacity(max_c, max_l),
            limit_dofs,
            contacts: Vec::with_capacity(max_c),
            frames: Vec::with_capacity(max_c),
            active_limits: Vec::with_capacity(max_l),
            bias: vec![0.0; rows],
            rows: SparseRows::with_capacity(nv, rows, max_c + max_l),
            supports: BodySupports::new(&model),
            v_free: vec![0.0; nv],
            rhs: vec![0.0; nv],
            q_tmp: vec![0.0; model.nq()],
            lambda: vec![0.0; rows],
            u: vec![0.0; rows],
            warm: WarmStart::with_capacity(max_c + max_l),
            report: StepReport {
                contacts: Vec::with_capacity(max_c),
                limits: Vec::with_capacity(max_l),
                ground_bodies: Vec::with_capacity(model.njoints()),
                self_collisions: Vec::with_capacity(max_c),
                ..StepReport::default()
            },
            steps: 0,
            free_flyers,
            ground_friction: None,
            model,
            collision,
            ground: Arc::new(Ground::None),
        }
        .with_ground(ground))
    }

    fn with_ground(mut self, ground: Arc<Ground>) -> Self {
        self.ground = ground;
        self
    }

    /// Grows every workspace whose capacity matters (detection fills `contacts` up to its
    /// capacity; the others are pushed to every step) back to its preallocated size.
    fn restore_capacities(&mut self) {
        fn at_least<T>(v: &mut Vec<T>, n: usize) {
            if v.capacity() < n {
                v.reserve_exact(n - v.len());
            }
        }
        let (c, l) = (self.settings.max_contacts, self.limit_dofs.len());
        at_least(&mut self.contacts, c);
        at_least(&mut self.frames, c);
        at_least(&mut self.active_limits, l);
        self.warm.reserve(c + l);
        at_least(&mut self.report.contacts, c);
        at_least(&mut self.report.limits, l);
        at_least(&mut self.report.ground_bodies, self.model.njoints());
        at_least(&mut self.report.self_collisions, c);
    }

    /// Replaces the solver (e.g. `Solver::Clarabel(ClarabelSolver::staggered())`).
    pub fn set_solver(&mut self, solver: Solver) {
        self.solver = solver;
        if let Solver::Bisection(b) = &mut self.solver {
            b.reserve(self.settings.max_contacts, self.limit_dofs.len());
        }
    }

    /// Replaces the ground.
    pub fn set_ground(&mut self, ground: Arc<Ground>) {
        self.ground = ground;
        self.warm.clear();
    }

    /// Replaces the collision model (e.g. after enabling self-collision on a copy).
    pub fn set_collision(&mut self, collision: Arc<CollisionModel>) -> Result<(), ContactError> {
        if let Some(s) = collision
            .shapes()
            .iter()
            .find(|s| s.joint >= self.model.njoints())
        {
            return Err(ContactError::Model(format!(
                "a collision shape refers to missing joint {}",
                s.joint
            )));
        }
        self.collision = collision;
        self.warm.clear();
        Ok(())
    }

    /// The model.
    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The model, to change its inertias or gravity ([`Model::set_body_inertia`],
    /// [`Model::set_gravity`]) for this world only: if the model is shared with other worlds
    /// (the `Arc` of [`World::new`] is cloned), this world first takes its own copy (which
    /// allocates, once; later calls find the copy unshared and do not allocate). Only values
    /// may change, not the structure: every workspace was sized for the model's tree, so the
    /// joints, frames and collision geometry must stay as they are.
    pub fn model_mut(&mut self) -> &mut Model {
        Arc::make_mut(&mut self.model)
    }

    /// Whether this world's model is its own (unshared) copy, i.e. [`World::model_mut`] will
    /// not allocate.
    pub fn owns_model(&self) -> bool {
        Arc::strong_count(&self.model) == 1 && Arc::weak_count(&self.model) == 0
    }

    /// Overrides the friction coefficient of every ground contact (plane or height field)
    /// with `mu` (`Some`), or restores the ground's own coefficient (`None`, the default).
    /// Self-collision contacts keep [`CollisionModel::self_mu`]. The contacts of the step
    /// report ([`ContactReport::contact`]) carry the coefficient used.
    ///
    /// A setting of the world, like its ground: it is not part of [`WorldState`], so
    /// [`World::set_state`] keeps it and whoever restores a state sets it again. A clone
    /// keeps it. An error (for a negative or non-finite `mu`) leaves the setting unchanged.
    pub fn set_ground_friction(&mut self, mu: Option<f64>) -> Result<(), ContactError> {
        if let Some(m) = mu {
            if !(m.is_finite() && m >= 0.0) {
                return Err(ContactError::InvalidInput {
                    what: "ground friction".into(),
                    detail: format!("expected a finite friction coefficient >= 0, got {m}"),
                });
            }
        }
        self.ground_friction = mu;
        Ok(())
    }

    /// The ground-friction override ([`World::set_ground_friction`]); `None`: the ground's own.
    pub fn ground_friction(&self) -> Option<f64> {
        self.ground_friction
    }

    /// The collision model.
    pub fn collision(&self) -> &Arc<CollisionModel> {
        &self.collision
    }

    /// The ground.
    pub fn ground(&self) -> &Arc<Ground> {
        &self.ground
    }

    /// The settings.
    pub fn settings(&self) -> &WorldSettings {
        &self.settings
    }

    /// The time step (s).
    pub fn dt(&self) -> f64 {
        self.settings.dt
    }

    /// The dynamics workspace as the last step left it for its start state: placements `oMi`,
    /// world-frame joint Jacobian `J` and mass matrix `M` (CRBA), nonlinear effects `nle`
    /// (`dynamics::nonlinear_effects_world`) and the factor of `M`.
    pub fn data(&self) -> &dynamics::Data {
        &self.data
    }

    /// The nonlinear effects `C(q, v) v + g(q)` of the last step's start state.
    pub fn nonlinear_effects(&self) -> &[f64] {
        self.data.nle.as_slice()
    }

    /// The contact problem of the last step. Its Delassus matrix is only formed when
    /// [`WorldSettings::metrics`] is on or the solver is not the bisection solver (which works
    /// on the factored rows); otherwise `G` is NaN while `c` and `mu` are always filled.
    pub fn problem(&self) -> &ContactProblem {
        &self.problem
    }

    /// The impulses of the last step (`problem().dim()` entries).
    pub fn impulses(&self) -> &[f64] {
        &self.lambda[..self.problem.dim()]
    }

    /// The report of the last step.
    pub fn report(&self) -> &StepReport {
        &self.report
    }

    /// Forgets the warm start (e.g. after resetting the state).
    pub fn reset_warm_start(&mut self) {
        self.warm.clear();
    }

    /// The state this world carries between steps (see [`WorldState`]).
    pub fn state(&self) -> WorldState {
        WorldState {
            steps: self.steps,
            warm: self.warm.prev.clone(),
        }
    }

    /// Restores a state from [`World::state`] (of a world of the same model): the next step
    /// starts from its warm start and counter.
    pub fn set_state(&mut self, state: &WorldState) {
        self.steps = state.steps;
        self.warm.prev.clear();
        self.warm.prev.extend_from_slice(&state.warm);
        self.restore_capacities();
    }

    /// Total mechanical energy (kinetic + potential in gravity) of a state (J).
    pub fn energy(&mut self, q: &[f64], v: &[f64]) -> f64 {
        dynamics::kinetic_energy(&self.model, &mut self.data, q, v)
            + dynamics::potential_energy(&self.model, &mut self.data, q)
    }

    fn check_inputs(&self, q: &[f64], v: &[f64], tau: &[f64]) -> Result<(), ContactError> {
        let (nq, nv) = (self.model.nq(), self.model.nv());
        for (what, x, n) in [("q", q, nq), ("v", v, nv), ("tau", tau, nv)] {
            if x.len() != n {
                return Err(ContactError::Dimension {
                    what,
                    expected: n,
                    got: x.len(),
                });
            }
            if let Some(i) = x.iter().position(|e| !e.is_finite()) {
                return Err(ContactError::InvalidInput {
                    what: format!("{what}[{i}]"),
                    detail: format!("expected a finite value, got {}", x[i]),
                });
            }
        }
        Ok(())
    }

    /// Advances the state `(q, v)` in place by one time step under joint torques `tau` (`nv`,
    /// free-flyer entries are external base wrenches) and returns the step's report. On error
    /// (wrong lengths, non-finite inputs, or a state that would become non-finite) `q` and `v`
    /// are left unchanged.
    ///
    /// The stages, one method each (module doc): dynamics and free velocity, detection,
    /// joint limits, constraint rows, warm start, solve, integration, report.
    pub fn step(
        &mut self,
        q: &mut [f64],
        v: &mut [f64],
        tau: &[f64],
    ) -> Result<&StepReport, ContactError> {
        self.check_inputs(q, v, tau)?;
        self.free_velocity(q, v, tau)?;
        let dropped = self.detect();
        self.find_active_limits(q, v);
        self.constraint_rows()?;
        self.warm_start();
        let solve = self.solve()?;
        self.integrate(q, v)?;
        self.write_report(dropped, solve);
        self.steps += 1;
        Ok(&self.report)
    }

    /// Stages 1-2: `M(q)` and the placements (CRBA), `nle(q, v)` (world-frame RNEA on CRBA's
    /// placements), `M = L' D L`, and `v_free = v + dt M^-1 (tau - nle)`.
    fn free_velocity(&mut self, q: &[f64], v: &[f64], tau: &[f64]) -> Result<(), ContactError> {
        let model = &*self.model;
        let (dt, nv) = (self.settings.dt, model.nv());
        dynamics::crba(model, &mut self.data, q);
        dynamics::nonlinear_effects_world(model, &mut self.data, v);
        dynamics::cholesky::decompose(model, &mut self.data)?;
        for ((r, t), n) in self.rhs.iter_mut().zip(tau).zip(self.data.nle.iter()) {
            *r = t - n;
        }
        // The base's linear velocity is carried into the next body frame by an exact rotation
        // at the end of the step (`dynamics::rotate_free_flyer_velocities`), so the explicit
        // first-order version of that frame change, -omega x v_lin, is taken out of the
        // dynamics here: rhs += M[:, lin] (omega x v_lin).
        for &iv in &self.free_flyers {
            let w = Vector3::new(v[iv + 3], v[iv + 4], v[iv + 5]).cross(&Vector3::new(
                v[iv],
                v[iv + 1],
                v[iv + 2],
            ));
            let m = self.data.M.as_slice();
            for k in 0..3 {
                let col = &m[(iv + k) * nv..(iv + k + 1) * nv];
                for (r, mc) in self.rhs.iter_mut().zip(col) {
                    *r += mc * w[k];
                }
            }
        }
        self.data.mass_factor().solve(&mut self.rhs[..]);
        for ((vf, vi), a) in self.v_free.iter_mut().zip(v).zip(&self.rhs) {
            *vf = vi + dt * a;
        }
        Ok(())
    }

    /// Stage 3: collision detection at the placements of stage 1; returns the number of
    /// contacts dropped beyond the capacity.
    fn detect(&mut self) -> usize {
        self.contacts.clear();
        let dropped = self
            .collision
            .detect(&self.ground, &self.data.oMi, &mut self.contacts);
        if let Some(mu) = self.ground_friction {
            for c in &mut self.contacts {
                if c.kind == ContactKind::Ground {
                    c.mu = mu;
                }
            }
        }
        dropped
    }

    /// Stage 4: the joint limits within reach this step (margin plus the distance the joint
    /// covers at its current speed).
    fn find_active_limits(&mut self, q: &[f64], v: &[f64]) {
        self.active_limits.clear();
        if !self.settings.joint_limits {
            return;
        }
        let dt = self.settings.dt;
        for l in &self.limit_dofs {
            let x = q[l.iq];
            let reach = self.settings.limit_margin + v[l.iv].abs() * dt;
            if x - l.lower < reach {
                self.active_limits.push((*l, false, x - l.lower));
            }
            if l.upper - x < reach {
                self.active_limits.push((*l, true, l.upper - x));
            }
        }
    }

    /// Stage 5: the constraint rows (contact frame times the point Jacobian, only on the
    /// degrees of freedom that move the touched bodies; one row per active limit), the bias
    /// `c = J v_free + b(gap)`, the rows whitened by the factor, and the dense Delassus matrix
    /// when something needs it (the metrics, or a solver other than the factored bisection;
    /// otherwise `G` is NaN, see [`World::problem`]).
    fn constraint_rows(&mut self) -> Result<(), ContactError> {
        let dt = self.settings.dt;
        let (nc, nl) = (self.contacts.len(), self.active_limits.len());
        self.problem.set_size(nc, nl)?;
        self.frames.clear();
        self.rows.clear();
        for (k, c) in self.contacts.iter().enumerate() {
            // Contacts on a plane share their normal: reuse the previous frame then.
            let frame = match self.frames.last() {
                Some(f) if k > 0 && self.contacts[k - 1].normal == c.normal => *f,
                _ => ContactFrame::from_normal(c.normal),
            };
            self.frames.push(frame);
            let sup = self.supports.of(c.body);
            let r = match c.kind {
                ContactKind::Ground => self.rows.push_group(3, sup.iter().copied())?,
                ContactKind::SelfCollision { other, .. } => self
                    .rows
                    .push_group(3, merge_sorted(sup, self.supports.of(other)))?,
            };
            let axes = [frame.t1, frame.t2, frame.n];
            let rows = self.rows.last_group_mut();
            dynamics::add_point_jacobian_rows(&self.data, sup, &c.point, &axes, rows);
            if let ContactKind::SelfCollision { other, .. } = c.kind {
                let (sup, axes) = (self.supports.of(other), axes.map(|a| -a));
                dynamics::add_point_jacobian_rows(&self.data, sup, &c.point, &axes, rows);
            }
            self.bias[r] = 0.0;
            self.bias[r + 1] = 0.0;
            self.bias[r + 2] = self.settings.stabilization.bias(c.gap, dt);
        }
        for &(dof, upper, gap) in self.active_limits.iter() {
            let chain = self.data.mass_factor().ancestors(dof.iv);
            let r = self.rows.push_group(
                1,
                chain.iter().rev().copied().chain(std::iter::once(dof.iv)),
            )?;
            self.rows.last_group_mut()[dof.iv][0] = if upper { -1.0 } else { 1.0 };
            self.bias[r] = self.settings.stabilization.bias(gap, dt);
        }
        {
            let (_, c) = self.problem.g_c_mut();
            self.rows.dot_rows(&self.v_free, c);
            for (cr, b) in c.iter_mut().zip(&self.bias) {
                *cr += b;
            }
        }
        self.rows.transform(self.data.mass_factor());
        let dim = self.problem.dim();
        if self.needs_delassus() {
            self.rows.delassus(self.problem.g_mut(), dim);
        } else {
            self.problem.g_mut().fill(f64::NAN);
        }
        for (i, m) in self.problem.mu_mut().iter_mut().zip(&self.contacts) {
            *i = m.mu;
        }
        Ok(())
    }

    /// Whether the step forms the dense Delassus matrix (see [`World::constraint_rows`]).
    fn needs_delassus(&self) -> bool {
        self.settings.metrics || !matches!(self.solver, Solver::Bisection(_))
    }

    /// Stage 6a: each row's initial impulse is the previous step's impulse of the same contact
    /// feature or limit ([`WarmStart`]), zero for a new one.
    fn warm_start(&mut self) {
        let nc = self.contacts.len();
        for (k, c) in self.contacts.iter().enumerate() {
            let prev = self.warm.get(WarmKey::of(c));
            self.lambda[CONTACT_DIM * k..CONTACT_DIM * k + 3].copy_from_slice(&prev);
        }
        for (l, &(dof, upper, _)) in self.active_limits.iter().enumerate() {
            let prev = self.warm.get(WarmKey::Limit { dof: dof.iv, upper });
            self.lambda[CONTACT_DIM * nc + l] = prev[0];
        }
    }

    /// Stage 6b: the impulses, by the factored bisection (on the whitened rows) or by the
    /// solver on the dense problem.
    fn solve(&mut self) -> Result<SolveStats, ContactError> {
        let dim = self.problem.dim();
        let nl = self.active_limits.len();
        let dense = self.needs_delassus();
        let stats = match (&mut self.solver, dense) {
            (Solver::Bisection(b), false) => b.solve_factored(
                &self.rows,
                self.problem.c(),
                self.problem.mu(),
                nl,
                &mut self.lambda[..dim],
            )?,
            (solver, _) => solver.solve(&self.problem, &mut self.lambda[..dim])?,
        };
        all_finite("lambda", self.steps, &self.lambda[..dim])?;
        Ok(stats)
    }

    /// Stage 7: `v+ = v_free + M^-1 J' lambda` (and the contact velocities `u = J v+ + b`),
    /// `q+ = integrate_split(q, v+ dt)`, then `v+` carried into the new base frame. `q` and `v`
    /// are written only when both are finite.
    fn integrate(&mut self, q: &mut [f64], v: &mut [f64]) -> Result<(), ContactError> {
        let model = &*self.model;
        let (dt, dim) = (self.settings.dt, self.problem.dim());
        // w = Yh^T lambda gives both the contact velocities u = Yh w + c (reported) and the
        // velocity change L^-1 D^-1/2 w.
        self.rows
            .transpose_apply(&self.lambda[..dim], &mut self.rhs);
        self.rows.dot_rows(&self.rhs, &mut self.u[..dim]);
        for (u, c) in self.u[..dim].iter_mut().zip(self.problem.c()) {
            *u += c;
        }
        SparseRows::finish_response(self.data.mass_factor(), &mut self.rhs);
        for (vf, dv) in self.v_free.iter_mut().zip(&self.rhs) {
            *vf += dv;
        }
        all_finite("v", self.steps, &self.v_free)?;
        dynamics::integrate_split(model, q, &self.v_free, dt, &mut self.q_tmp);
        all_finite("q", self.steps, &self.q_tmp)?;
        q.copy_from_slice(&self.q_tmp);
        dynamics::rotate_free_flyer_velocities(model, &mut self.v_free, dt);
        v.copy_from_slice(&self.v_free);
        Ok(())
    }

    /// Stage 8: the report (impulses and velocities per contact and limit, touching bodies,
    /// self-collisions, solver statistics, metrics when on), and the warm start of the next
    /// step.
    fn write_report(&mut self, dropped: usize, solve: SolveStats) {
        let dim = self.problem.dim();
        let nc = self.contacts.len();
        let metrics = if self.settings.metrics {
            evaluate(&self.problem, &self.lambda[..dim], &mut self.u[..dim])
        } else {
            SolutionMetrics::nan()
        };
        let rep = &mut self.report;
        rep.step = self.steps;
        rep.contacts.clear();
        rep.limits.clear();
        rep.ground_bodies.clear();
        rep.self_collisions.clear();
        rep.dropped_contacts = dropped;
        rep.solve = solve;
        rep.metrics = metrics;
        self.warm.begin();
        for (k, (c, f)) in self.contacts.iter().zip(&self.frames).enumerate() {
            let r = CONTACT_DIM * k;
            let il = Vector3::new(self.lambda[r], self.lambda[r + 1], self.lambda[r + 2]);
            let vl = Vector3::new(self.u[r], self.u[r + 1], self.u[r + 2] - self.bias[r + 2]);
            let cm = if self.settings.metrics {
                contact_metrics(&self.problem, &self.lambda[..dim], &self.u[..dim], k)
            } else {
                ContactMetrics::nan()
            };
            rep.contacts.push(ContactReport {
                contact: *c,
                frame: *f,
                impulse_local: il,
                impulse: f.to_world(&il),
                velocity_local: vl,
                velocity: f.to_world(&vl),
                metrics: cm,
            });
            if il.z > 0.0 {
                match c.kind {
                    ContactKind::Ground => {
                        if !rep.ground_bodies.contains(&c.body) {
                            rep.ground_bodies.push(c.body);
                        }
                    }
                    ContactKind::SelfCollision { other, .. } => {
                        let pair = (c.body.min(other), c.body.max(other));
                        if !rep.self_collisions.contains(&pair)
                            && rep.self_collisions.len() < rep.self_collisions.capacity()
                        {
                            rep.self_collisions.push(pair);
                        }
                    }
                }
            }
            self.warm.record(WarmKey::of(c), [il.x, il.y, il.z]);
        }
        for (l, &(dof, upper, gap)) in self.active_limits.iter().enumerate() {
            let imp = self.lambda[CONTACT_DIM * nc + l];
            rep.limits.push(LimitReport {
                joint: dof.joint,
                dof: dof.iv,
                upper,
                gap,
                impulse: imp,
            });
            self.warm
                .record(WarmKey::Limit { dof: dof.iv, upper }, [imp, 0.0, 0.0]);
        }
        self.warm.end();
    }
}

/// Fails with [`ContactError::NonFinite`] at the first non-finite entry of `x` (the step's
/// impulses, next velocity or next configuration).
fn all_finite(what: &'static str, step: u64, x: &[f64]) -> Result<(), ContactError> {
    match x.iter().position(|e| !e.is_finite()) {
        Some(index) => Err(ContactError::NonFinite {
            what,
            step,
            index,
            value: x[index],
        }),
        None => Ok(()),
    }
}
