//! The batched ANYmal environment: `num_envs` robots, each with its own contact world, actuator
//! and random generator, stepped in parallel with rayon; implements [`rl::env::VecEnv`].
//!
//! Determinism: every robot draws from its own generator (seeded from the run's seed and the
//! robot's index), so results do not depend on how rayon schedules the robots.
//! Checkpoints: [`VecEnv::save_state`] saves everything that carries over from one step to the
//! next (each robot's simulation, drive and contact warm start, random generator, command and
//! timer, observation histories, gait, episode counters and metrics; the curriculum, the
//! training iteration, the episode length and the counters; self-righting's pool of settled
//! falls; the domain randomisation's drawn values and push timer; the behaviour selector's memories and its height estimator, [`Task::save_state`]), so a resumed training run
//! continues bit-identically to an uninterrupted one.
//! Robustness: a robot whose simulation fails (a non-finite state) is reset and counted
//! (`sim/non_finite_resets`), and its step is reported as terminated; the run goes on.

use crate::config::Config;
use crate::robot::{Robot, NJ};
use crate::sim::{RobotSim, SimShared, SimState};
use crate::task::{EpisodeMetrics, Gait, Hold, Outcome, Proprio, RobotState, Task, TaskCtx, Terms};
use crate::terrain::Terrain;
use contact::WorldSettings;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use rl::env::{Scalars, StepBuffers, VecEnv};
use std::sync::Arc;

/// Why an environment cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The terrain configuration is invalid.
    #[error(transparent)]
    Terrain(#[from] crate::terrain::TerrainError),
    /// The contact world cannot be built.
    #[error("cannot build the contact world: {0}")]
    Contact(#[from] contact::ContactError),
    /// The actuator model cannot be built (e.g. a network file is missing).
    #[error("cannot build the actuator model: {0}")]
    Actuator(#[from] actuator::ActuatorError),
    /// The initial state of a robot could not be simulated.
    #[error("cannot reset robot {index}: {source}")]
    Reset {
        /// The robot.
        index: usize,
        /// Why.
        source: crate::sim::SimError,
    },
}

/// Seed of robot `index` for a run seeded with `seed` (a SplitMix64 step, so neighbouring
/// robots get unrelated streams).
pub fn robot_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed
        ^ (index as u64)
            .wrapping_add(1)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The `format` of a saved environment state.
const STATE_FORMAT: &str = "anymal-env-4";

/// A saved environment (postcard, which keeps every value's bits).
#[derive(serde::Serialize, serde::Deserialize)]
struct EnvState {
    format: String,
    task: String,
    obs_dim: usize,
    curriculum: f64,
    training_iteration: Option<u64>,
    episode_steps: u64,
    steps_since_log: u64,
    non_finite: Vec<u64>,
    robots: Vec<SavedRobot>,
    /// What the task learned beside the policy ([`Task::save_state`]).
    task_state: Option<Vec<u8>>,
}

/// A saved [`RobotState`].
#[derive(serde::Serialize, serde::Deserialize)]
struct SavedRobot {
    sim: SimState,
    rng: Vec<u8>,
    command: [f64; 3],
    command_timer: u64,
    steps: u64,
    proprio: Proprio,
    gait: Gait,
    hold: Hold,
    term_sums: Terms,
    episode: EpisodeMetrics,
    last_episode: Option<EpisodeMetrics>,
    episodes_done: u64,
    height_estimate: Option<f64>,
    truncate_at: Option<u64>,
    falls: crate::recovery::FallPool,
    selector: Option<Box<crate::selector::SelectorMemory>>,
    terrain: crate::rough::TerrainMemory,
    domain: crate::randomization::DomainState,
}

impl SavedRobot {
    fn of(r: &RobotState) -> Self {
        Self {
            sim: r.sim.state(),
            rng: rl::envs::rng_state(&r.rng).to_vec(),
            command: r.command,
            command_timer: r.command_timer,
            steps: r.steps,
            proprio: r.proprio,
            gait: r.gait,
            hold: r.hold,
            term_sums: r.term_sums,
            episode: r.episode,
            last_episode: r.last_episode,
            episodes_done: r.episodes_done,
            height_estimate: r.height_estimate,
            truncate_at: r.truncate_at,
            falls: r.falls,
            selector: r.selector.clone(),
            terrain: r.terrain,
            domain: r.domain,
        }
    }

    fn restore(&self, shared: &SimShared, r: &mut RobotState) -> Result<(), String> {
        let rng = rl::envs::rng_from_state(&self.rng)
            .ok_or_else(|| "a random generator's state is too short".to_string())?;
        r.sim.set_state(shared, &self.sim)?;
        r.rng = rng;
        r.command = self.command;
        r.command_timer = self.command_timer;
        r.steps = self.steps;
        r.proprio = self.proprio;
        r.gait = self.gait;
        r.hold = self.hold;
        r.term_sums = self.term_sums;
        r.episode = self.episode;
        r.last_episode = self.last_episode;
        r.episodes_done = self.episodes_done;
        r.height_estimate = self.height_estimate;
        r.truncate_at = self.truncate_at;
        r.falls = self.falls;
        r.selector = self.selector.clone();
        r.terrain = self.terrain;
        r.domain = self.domain;
        // The friction and mass are settings of the simulation, not part of its state.
        crate::randomization::apply_domain(shared, &mut r.sim, &r.domain)
            .map_err(|e| e.to_string())?;
        Ok(())
    }
}

/// The batched environment.
#[derive(Debug)]
pub struct AnymalEnv {
    ctx: TaskCtx,
    task: Arc<dyn Task>,
    robots: Vec<RobotState>,
    noisy: bool,
    episode_steps: u64,
    steps_since_log: u64,
    non_finite: Vec<u64>,
}

impl AnymalEnv {
    /// An environment of `config.env.num_envs` robots for `task`; `noisy` enables the
    /// configured observation noise (training) or not (evaluation).
    pub fn new(config: Config, task: Arc<dyn Task>, noisy: bool) -> Result<Self, EnvError> {
        Self::with_robot(config, task, noisy, Arc::new(Robot::anymal_c()))
    }

    /// The same with an explicit robot description.
    pub fn with_robot(
        config: Config,
        task: Arc<dyn Task>,
        noisy: bool,
        robot: Arc<Robot>,
    ) -> Result<Self, EnvError> {
        let terrain = Terrain::generate(&config.terrain)?;
        let mut settings = WorldSettings {
            dt: config.env.physics_dt,
            ..WorldSettings::default()
        };
        if !matches!(terrain, Terrain::Flat) {
            // A shape against a height field meets several triangles (up to 16 contacts each,
            // `contact::heightfield_contacts`; a box lying on the field gets one per triangle
            // under it): room for them, since contacts beyond the capacity are dropped.
            settings.max_contacts = settings.max_contacts.max(192);
        }
        let mut shared = SimShared::new(
            robot,
            terrain,
            config.env.friction,
            settings,
            config.env.decimation,
            config.env.self_collision,
        )?;
        shared.solver.tolerance = config.env.solver_tolerance;
        shared.solver.max_iterations = config.env.solver_max_sweeps;
        let actuator = config
            .actuator
            .build(NJ, config.env.physics_dt, config.train.seed)?;
        let n = config.env.num_envs;
        // Each robot's world is built, not cloned: a cloned `Vec` loses its reserved capacity,
        // and the world's contact buffers rely on it.
        let robots = (0..n)
            .map(|i| {
                let mut sim = RobotSim::new(&shared, actuator.clone())?;
                sim.actuator.reseed(config.train.seed, i as u64);
                Ok(RobotState::new(
                    sim,
                    ChaCha8Rng::seed_from_u64(robot_seed(config.train.seed, i)),
                ))
            })
            .collect::<Result<Vec<_>, EnvError>>()?;
        let ctx = TaskCtx {
            shared,
            curriculum: config.curriculum.factor(0),
            training_iteration: None,
            training: noisy,
            config,
        };
        let episode_steps = ctx.episode_steps();
        Ok(Self {
            ctx,
            task,
            robots,
            noisy,
            episode_steps,
            steps_since_log: 0,
            non_finite: vec![0; n],
        })
    }

    /// The task context (shared simulation parts, configuration, curriculum).
    pub fn ctx(&self) -> &TaskCtx {
        &self.ctx
    }

    /// The task.
    pub fn task(&self) -> &Arc<dyn Task> {
        &self.task
    }

    /// The robots.
    pub fn robots(&self) -> &[RobotState] {
        &self.robots
    }

    /// Mutable access to the robots (tests, evaluation).
    pub fn robots_mut(&mut self) -> &mut [RobotState] {
        &mut self.robots
    }

    /// The task context and the robots at once (to call functions taking both, such as
    /// [`crate::randomization::apply_at_reset`] or [`RobotSim::set_added_base_mass`]).
    pub fn ctx_and_robots_mut(&mut self) -> (&TaskCtx, &mut [RobotState]) {
        (&self.ctx, &mut self.robots)
    }

    /// Sets the curriculum factor directly.
    pub fn set_curriculum(&mut self, factor: f64) {
        self.ctx.curriculum = factor;
    }

    /// Sets the episode length in control steps.
    pub fn set_episode_steps(&mut self, steps: u64) {
        self.episode_steps = steps.max(1);
    }

    /// Episode length in control steps.
    pub fn episode_steps(&self) -> u64 {
        self.episode_steps
    }

    /// Total number of robots reset because their state became non-finite.
    pub fn non_finite_resets(&self) -> u64 {
        self.non_finite.iter().sum()
    }

    /// Per-term reward sums (over all robots since the last call) and the number of robot
    /// steps they cover; clears them.
    /// The sums are in the order of the task's [`Task::terms`].
    pub fn take_term_sums(&mut self) -> (Vec<f64>, u64) {
        let terms = self.task.terms();
        let mut sums = vec![0.0; terms.len()];
        for r in &mut self.robots {
            for (s, t) in sums.iter_mut().zip(terms) {
                *s += r.term_sums[*t];
            }
            r.term_sums.clear();
        }
        let n = self.steps_since_log * self.robots.len() as u64;
        self.steps_since_log = 0;
        (sums, n)
    }

    /// Resets robot `i` to a new episode (used by evaluation to set commands afterwards).
    pub fn reset_robot(&mut self, i: usize) -> Result<(), EnvError> {
        self.task
            .reset(&self.ctx, &mut self.robots[i])
            .map_err(|source| EnvError::Reset { index: i, source })
    }

    /// Puts robot `i`'s simulation at `(q, v)` (the episode goes on; histories are kept).
    pub fn set_robot_state(
        &mut self,
        i: usize,
        q: &[f64],
        v: &[f64],
    ) -> Result<(), crate::sim::SimError> {
        self.robots[i].sim.reset(&self.ctx.shared, q, v)
    }

    /// Resets every robot as [`VecEnv::reset`] does, except that robot `i` draws its episode
    /// from the generator of robot `i % period`: the robots come in groups of `period` that
    /// start from the same falls (common random numbers, so that a search compares its
    /// candidates on the same starts). `period` 0 is taken as 1; `period = num_envs` is the
    /// plain reset.
    pub fn reset_paired(&mut self, seed: u64, period: usize, obs: &mut [f32]) {
        let period = period.max(1);
        let od = self.task.obs_dim();
        let (ctx, task, noisy) = (&self.ctx, &*self.task, self.noisy);
        let non_finite = &mut self.non_finite;
        self.robots
            .par_iter_mut()
            .zip(obs.par_chunks_mut(od))
            .zip(non_finite.par_iter_mut())
            .enumerate()
            .for_each(|(i, ((r, o), nf))| {
                r.rng = ChaCha8Rng::seed_from_u64(robot_seed(seed, i % period));
                r.sim.actuator.reseed(seed, (i % period) as u64);
                r.term_sums.clear();
                r.last_episode = None;
                // A seeded reset starts the push timer afresh (the drawn values follow).
                r.domain.steps_since_push = 0;
                if task.reset(ctx, r).is_err() {
                    *nf += 1;
                    let _ = task.reset(ctx, r);
                }
                task.observe(ctx, r, noisy, o);
            });
        self.steps_since_log = 0;
    }

    /// Pushes robot `i`: adds the world-frame velocity `dv` (m/s) to its base
    /// ([`crate::selector::push_robot`]).
    pub fn push_robot(&mut self, i: usize, dv: [f64; 3]) {
        crate::selector::push_robot(&self.ctx, &mut self.robots[i], dv);
    }

    /// Writes robot `i`'s observation (without noise unless the environment is noisy).
    pub fn observe(&mut self, i: usize, out: &mut [f32]) {
        self.task
            .observe(&self.ctx, &mut self.robots[i], self.noisy, out);
    }
}

/// One robot's control step; returns (reward, terminated, truncated).
///
/// The environment's part is only the simulation and the episode boundary: let the task turn
/// the action into joint targets ([`Task::targets`]), step the physics, let the task
/// judge the step ([`Task::evaluate`]), and at the end of an episode keep the final
/// observation and reset. Everything the task keeps (histories, gait, command, metrics) is
/// updated by the task.
#[allow(clippy::too_many_arguments)]
fn step_robot(
    ctx: &TaskCtx,
    task: &dyn Task,
    r: &mut RobotState,
    action: &[f32],
    obs: &mut [f32],
    final_obs: &mut [f32],
    noisy: bool,
    episode_steps: u64,
    non_finite: &mut u64,
) -> (f32, bool, bool) {
    let targets = task.targets(ctx, r, action);
    let ok = r.sim.control_step(&ctx.shared, &targets).is_ok() && r.sim.is_finite();
    r.steps += 1;
    let Outcome { reward, terminated } = if ok {
        task.evaluate(ctx, r)
    } else {
        *non_finite += 1;
        Outcome {
            reward: 0.0,
            terminated: true,
        }
    };
    let truncated = !terminated && r.steps >= r.truncate_at.unwrap_or(episode_steps);
    if terminated || truncated {
        if ok {
            task.observe(ctx, r, noisy, final_obs);
        } else {
            final_obs.fill(0.0);
        }
        let mut m = r.episode;
        m.fell = terminated;
        r.last_episode = Some(m);
        r.episodes_done += 1;
        if task.reset(ctx, r).is_err() {
            // A reset that cannot be simulated is retried once from a fresh sample.
            *non_finite += 1;
            let _ = task.reset(ctx, r);
        }
    }
    task.observe(ctx, r, noisy, obs);
    (reward as f32, terminated, truncated)
}

impl VecEnv for AnymalEnv {
    fn num_envs(&self) -> usize {
        self.robots.len()
    }

    fn obs_dim(&self) -> usize {
        self.task.obs_dim()
    }

    fn action_dim(&self) -> usize {
        self.task.action_dim()
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.reset_paired(seed, self.robots.len(), obs);
    }

    fn step(&mut self, actions: &[f32], out: StepBuffers<'_>) {
        let (od, ad) = (self.task.obs_dim(), self.task.action_dim());
        let (ctx, task, noisy, ep) = (&self.ctx, &*self.task, self.noisy, self.episode_steps);
        self.robots
            .par_iter_mut()
            .zip(actions.par_chunks(ad))
            .zip(out.obs.par_chunks_mut(od))
            .zip(out.final_obs.par_chunks_mut(od))
            .zip(out.rewards.par_iter_mut())
            .zip(out.terminated.par_iter_mut())
            .zip(out.truncated.par_iter_mut())
            .zip(self.non_finite.par_iter_mut())
            .with_min_len(4)
            .for_each(|(((((((r, a), o), fo), rew), te), tr), nf)| {
                let (x, t, u) = step_robot(ctx, task, r, a, o, fo, noisy, ep, nf);
                *rew = x;
                *te = t;
                *tr = u;
            });
        self.steps_since_log += 1;
    }

    fn on_iteration(&mut self, iteration: u64) {
        self.ctx.curriculum = self.ctx.config.curriculum.factor(iteration);
        let first = self.ctx.training_iteration.is_none();
        self.ctx.training_iteration = Some(iteration);
        if first && self.ctx.config.env.stagger_episodes {
            // Without terminations every robot would reset at the same step forever, and each
            // iteration's batch would hold one slice of the episode only.
            let n = self.episode_steps;
            for r in &mut self.robots {
                r.truncate_at = Some(r.rng.random_range(1..=n));
            }
        }
        self.task
            .on_iteration(&self.ctx, &mut self.robots, iteration);
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        let state = EnvState {
            format: STATE_FORMAT.into(),
            task: self.task.kind().name().into(),
            obs_dim: self.task.obs_dim(),
            curriculum: self.ctx.curriculum,
            training_iteration: self.ctx.training_iteration,
            episode_steps: self.episode_steps,
            steps_since_log: self.steps_since_log,
            non_finite: self.non_finite.clone(),
            robots: self.robots.iter().map(SavedRobot::of).collect(),
            task_state: self.task.save_state(),
        };
        Some(postcard::to_allocvec(&state).expect("the environment state serializes"))
    }

    fn load_state(&mut self, bytes: &[u8]) -> rl::Result<()> {
        let bad = |m: String| rl::RlError::Env(format!("saved ANYmal environment: {m}"));
        let state: EnvState =
            postcard::from_bytes(bytes).map_err(|e| bad(format!("cannot be decoded ({e})")))?;
        if state.format != STATE_FORMAT {
            return Err(bad(format!(
                "format `{}`, expected `{STATE_FORMAT}`",
                state.format
            )));
        }
        let task = self.task.kind().name();
        if state.task != task || state.obs_dim != self.task.obs_dim() {
            return Err(bad(format!(
                "task `{}` with {} observations, this environment's is `{task}` with {}",
                state.task,
                state.obs_dim,
                self.task.obs_dim()
            )));
        }
        if state.robots.len() != self.robots.len() || state.non_finite.len() != self.robots.len() {
            return Err(bad(format!(
                "{} robots, this environment has {}",
                state.robots.len(),
                self.robots.len()
            )));
        }
        if let Some(bytes) = &state.task_state {
            self.task
                .load_state(bytes)
                .map_err(|m| bad(format!("the task's state: {m}")))?;
        }
        for (i, (saved, r)) in state.robots.iter().zip(&mut self.robots).enumerate() {
            saved
                .restore(&self.ctx.shared, r)
                .map_err(|m| bad(format!("robot {i}: {m}")))?;
        }
        self.ctx.curriculum = state.curriculum;
        self.ctx.training_iteration = state.training_iteration;
        self.episode_steps = state.episode_steps;
        self.steps_since_log = state.steps_since_log;
        self.non_finite = state.non_finite;
        Ok(())
    }

    fn log_scalars(&mut self, out: &mut Scalars) {
        let (sums, n) = self.take_term_sums();
        let dt = self.ctx.dt();
        let per_second = |s: f64| if n > 0 { s / (n as f64 * dt) } else { 0.0 };
        // The reward per simulated second and robot over the whole rollout (unlike episode
        // returns, not biased by which episodes happened to end in this iteration).
        out.add("train/reward_rate", per_second(sums.iter().sum()));
        for (term, s) in self.task.terms().iter().zip(sums) {
            out.add(format!("term/{}", term.name()), per_second(s));
        }
        out.add("curriculum", self.ctx.curriculum);
        out.add("sim/non_finite_resets", self.non_finite_resets() as f64);
        self.task.log_scalars(&mut self.robots, out);
        let (mut falls, mut eps) = (0u64, 0u64);
        for r in &mut self.robots {
            if let Some(m) = r.last_episode.take() {
                eps += 1;
                falls += u64::from(m.fell);
            }
        }
        // Always present (NaN without finished episodes): the CSV's columns are fixed by its
        // first row.
        let fraction = if eps > 0 {
            falls as f64 / eps as f64
        } else {
            f64::NAN
        };
        out.add("episode/fall_fraction", fraction);
    }
}
