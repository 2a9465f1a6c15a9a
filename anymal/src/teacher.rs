//! A teacher for self-righting: an open-loop roll program found by a cross-entropy search,
//! and the behaviour cloning of that program into the policy's actor before PPO.
//!
//! Why (docs/results.md, "Self-righting"): PPO from a random network, with independent or
//! correlated Gaussian exploration, never learned to roll ANYmal C off its back in this
//! simulator within the 30-minute budget (30 % of random falls righted, all of them near
//! sitting or on the side), while a search over open-loop programs finds rolls that right
//! more than 90 % of back falls. The program is a per-joint sinusoid in the task's action units
//! (offsets from the sitting configuration):
//!
//! `a_j(t) = b_j + A_j sin(2π f t + φ_j)`,
//!
//! played inside a small closed loop, the [`Teacher`]: the roll starts at the start of the
//! episode, mirrored (left and right legs swapped) when the robot lies on the side the program
//! does not prefer ([`RollProgram::side`]), and starts again on the other side when it has not
//! righted the base within [`RollProgram::switch_s`]; once the base is upright enough (tilt
//! under [`RollProgram::sit_tilt`]) the teacher stands for [`RollProgram::stand_s`] (a front leg caught under
//! the base comes free) and then holds the sitting targets (action 0); a sitting robot that
//! keeps a joint more than [`STUCK_ANGLE`] from sitting for [`STUCK_S`] stands again for
//! [`RESTAND_S`]; a sitting robot that tips over (tilt over [`REROLL_TILT`]) rolls again.
//!
//! The search is the cross-entropy method over `(b, A, φ, f, side, stand_s, switch_s,
//! sit_tilt)`: a diagonal Gaussian, `population` programs a generation, each played from the
//! same [`FALLS_PER_PROGRAM`] settled falls ([`TASK_FALLS_PER_PROGRAM`] in the second stage;
//! [`AnymalEnv::reset_paired`]), the
//! best [`ELITE`] refit the mean and standard
//! deviation. It starts from scratch or, by default, around [`RollProgram::prior`] (an earlier
//! search's result) with [`PRIOR_SPREAD`] of the spread. The first stage scores the roll (the
//! smallest tilt reached plus half the final tilt) from falls on the back; the second starts
//! from its mean and scores the task (success time within the deadline, else the final tilt)
//! from random falls. Cloning records the teacher from random falls with Gaussian noise on the
//! executed actions (so the data covers the states next to the teacher's path) and fits the
//! actor's mean to the noise-free teacher actions ([`rl::supervised::fit_mse`]).

use crate::config::{Config, FallOrientation, TaskKind};
use crate::costs::tilt;
use crate::env::{AnymalEnv, EnvError};
use crate::robot::{NJ, NOMINAL_JOINTS, SITTING_JOINTS};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rl::env::{StepBuffers, VecEnv};
use rl::mlp::Mlp;
use rl::normalizer::ObsNormalizer;
use rl::supervised::{fit_mse, FitConfig, FitReport};
use std::f64::consts::PI;

/// Why the teacher could not be searched or cloned.
#[derive(Debug, thiserror::Error)]
pub enum TeacherError {
    /// The environment could not be built or reset.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The task could not be built.
    #[error(transparent)]
    Task(#[from] crate::tasks::TaskError),
    /// The actor's fit failed.
    #[error("cloning the teacher into the actor: {0}")]
    Fit(#[from] rl::RlError),
}

/// The tilt (rad) under which the base counts as upright: a roll of the search's first stage
/// that reaches it has succeeded, and programs written before [`RollProgram::sit_tilt`] was
/// searched sit under it.
pub const UPRIGHT_TILT: f64 = 0.5;
/// File of a run directory that holds the searched program (JSON).
pub const PROGRAM_FILE: &str = "teacher.json";
/// The tilt (rad) over which a sitting robot has fallen over again and the teacher rolls anew.
pub const REROLL_TILT: f64 = 1.3;
/// Seconds a sitting robot may keep a joint more than [`STUCK_ANGLE`] from the sitting angle
/// before the teacher stands again (a leg pinned under the base does not move while the base
/// rests on it).
pub const STUCK_S: f64 = 0.3;
/// The joint error (rad, angle distance) over which a sitting robot's joint counts as stuck:
/// the success state's tolerance ([`crate::config::SuccessConfig`], 0.5 rad).
pub const STUCK_ANGLE: f64 = 0.5;
/// Seconds of standing before a new attempt to sit, after a stuck joint ([`STUCK_S`]).
pub const RESTAND_S: f64 = 0.2;
/// The largest sitting tilt ([`RollProgram::sit_tilt`]) the search tries: under
/// [`REROLL_TILT`], so that a robot that sits does not count as fallen over at once.
pub const SIT_TILT_MAX: f64 = 1.25;
/// Mean and standard deviation of the sitting tilt (rad) at the start of the task stage
/// (the roll stage never sits): around the best of a hand sweep with one program searched
/// for 0.5 rad (0.5 / 0.8 / 1.1 rad: 79.5 / 79.6 / 82.4 % of 1000 falls within 3 s).
pub const SIT_TILT_START: (f64, f64) = (1.1, 0.15);
/// Settled falls each program of a roll-stage generation is played from.
pub const FALLS_PER_PROGRAM: usize = 4;
/// Settled falls each program of a task-stage generation is played from: more than in the roll
/// stage, because a play's success within the deadline is a noisier score than a roll's tilt
/// (docs/results.md, "Self-righting").
pub const TASK_FALLS_PER_PROGRAM: usize = 8;
/// Programs of a generation that refit the search distribution.
pub const ELITE: usize = 8;
/// The search's initial spread around [`RollProgram::prior`], relative to the spread of a
/// search from scratch.
pub const PRIOR_SPREAD: f64 = 0.3;

/// An open-loop roll program: per joint an offset, an amplitude and a phase, one frequency,
/// and the side it prefers to roll to.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RollProgram {
    /// Offsets `b_j` (action units).
    pub offset: [f64; NJ],
    /// Amplitudes `A_j` (action units).
    pub amplitude: [f64; NJ],
    /// Phases `φ_j` (rad).
    pub phase: [f64; NJ],
    /// Frequency `f` (Hz).
    pub frequency: f64,
    /// The program is played mirrored (left and right legs swapped, HAA negated) when
    /// `side * g_y < 0` at the start of a roll, `g_y` the lateral component of gravity in the
    /// base frame: the sign of `side` is the side the program rolls best from; 0 never mirrors.
    #[serde(default)]
    pub side: f64,
    /// Seconds the teacher holds the standing targets once upright before it sits: standing
    /// lifts the base off a leg caught under it.
    #[serde(default)]
    pub stand_s: f64,
    /// Seconds after which a roll that has not brought the base upright starts again on the
    /// other side (mirrored the other way); 0 never switches.
    #[serde(default)]
    pub switch_s: f64,
    /// The tilt (rad) under which a rolling robot counts as upright and the teacher starts to
    /// sit (stands first for `stand_s`); [`UPRIGHT_TILT`] in programs written before it was
    /// searched. A robot that lies tilted up to about 1 rad on its side usually comes upright
    /// by standing and sitting, faster than by a roll (docs/results.md, "Self-righting").
    #[serde(default = "default_sit_tilt")]
    pub sit_tilt: f64,
}

fn default_sit_tilt() -> f64 {
    UPRIGHT_TILT
}

/// The joint whose action the mirrored program plays for joint `j` (the same joint of the
/// leg on the other side: LF and RF, LH and RH swap) and its sign (HAA flips: the left and
/// right HAA axes and limits are mirror images; HFE and KFE keep their sign, as the sitting and
/// nominal configurations show).
pub fn mirror_joint(j: usize) -> (usize, f64) {
    let k = (j + NJ / 2) % NJ;
    (k, if j % 3 == 0 { -1.0 } else { 1.0 })
}

impl RollProgram {
    const DIM: usize = 3 * NJ + 5;
    /// Index of [`RollProgram::sit_tilt`] among the searched numbers.
    const SIT_TILT: usize = 3 * NJ + 4;

    /// The roll program an earlier search of this project found (the embedded defaults at
    /// commit 298e598, seed 1: 40 generations on back falls, 40 on random falls), with the
    /// side, standing and switching times chosen by hand evaluation (`side` 1, `stand_s`
    /// 0.3 s, `switch_s` 1.5 s: 46 % of 256 random falls righted within 3 s, against 24 % for
    /// the same roll never mirrored, standing or switching): the start of the search when
    /// [`crate::config::TeacherConfig::prior`] is on.
    pub fn prior() -> Self {
        serde_json::from_str(include_str!("roll_prior.json")).expect("roll_prior.json parses")
    }

    fn params(&self) -> Vec<f64> {
        let mut p = vec![0.0; Self::DIM];
        for j in 0..NJ {
            (p[3 * j], p[3 * j + 1], p[3 * j + 2]) =
                (self.offset[j], self.amplitude[j], self.phase[j]);
        }
        p[3 * NJ..].copy_from_slice(&[
            self.frequency,
            self.side,
            self.stand_s,
            self.switch_s,
            self.sit_tilt,
        ]);
        p
    }

    fn from_params(p: &[f64]) -> Self {
        let mut r = RollProgram {
            offset: [0.0; NJ],
            amplitude: [0.0; NJ],
            phase: [0.0; NJ],
            frequency: p[3 * NJ],
            side: p[3 * NJ + 1],
            stand_s: p[3 * NJ + 2],
            switch_s: p[3 * NJ + 3],
            sit_tilt: p[Self::SIT_TILT],
        };
        for j in 0..NJ {
            r.offset[j] = p[3 * j];
            r.amplitude[j] = p[3 * j + 1];
            r.phase[j] = p[3 * j + 2];
        }
        r
    }

    /// The program's action for joint `j` at time `t` (s) since the start of the roll.
    pub fn action(&self, j: usize, t: f64) -> f64 {
        self.offset[j] + self.amplitude[j] * (2.0 * PI * self.frequency * t + self.phase[j]).sin()
    }

    /// The mirrored program's action for joint `j` at time `t` ([`mirror_joint`]).
    pub fn mirrored_action(&self, j: usize, t: f64) -> f64 {
        let (k, sign) = mirror_joint(j);
        sign * self.action(k, t)
    }

    /// Whether a roll that starts with gravity `g` in the base frame plays the mirrored
    /// program ([`RollProgram::side`]).
    pub fn mirror_for(&self, g: &[f64; 3]) -> bool {
        self.side * g[1] < 0.0
    }
}

/// What the teacher of one robot is doing: rolling (since control step `start` of the
/// episode, mirrored or not) or sitting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// Playing the program from episode step `start`.
    Roll {
        /// Episode control step at which this roll started.
        start: u64,
        /// Whether the mirrored program plays.
        mirror: bool,
    },
    /// Sitting down since episode step `start`: first standing (`stand_s` seconds: the
    /// program's [`RollProgram::stand_s`] the first time, [`RESTAND_S`] after a stuck joint),
    /// then holding the sitting targets (action 0).
    Sit {
        /// Episode control step at which the robot was first upright in this phase (or at
        /// which the teacher stood again).
        start: u64,
        /// Seconds of standing before sitting.
        stand_s: f64,
    },
}

/// The teacher's closed loop around the program, for one robot. It rolls from the start of
/// the episode (mirrored or not, [`RollProgram::mirror_for`]); once the base is upright enough
/// (tilt under [`RollProgram::sit_tilt`]) it stands, then sits, holding the sitting targets (action 0); when a sitting
/// robot has fallen over again (tilt over [`REROLL_TILT`]) it starts a new roll. Not the
/// sitting angle a whole turn away where a roll left HFE or KFE a turn off: that target (2π)
/// lies beyond the action clip (±4), and the search found fewer successes with it (stage 2
/// of the default search: 31-35 of 256 plays at generations 7-10 against 48-70 at
/// generations 3-5 with plain sitting).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Teacher {
    phase: Option<Phase>,
    /// Episode step since which a sitting robot has had a joint stuck ([`STUCK_S`]).
    stuck_since: Option<u64>,
    /// The actions whose targets are the nominal stance.
    stand: [f64; NJ],
}

impl Teacher {
    /// A teacher for a task whose targets are `sitting + action_scale * action`.
    pub fn new(action_scale: f64) -> Self {
        let mut stand = [0.0; NJ];
        for (j, s) in stand.iter_mut().enumerate() {
            *s = (NOMINAL_JOINTS[j] - SITTING_JOINTS[j]) / action_scale;
        }
        Self {
            phase: None,
            stuck_since: None,
            stand,
        }
    }

    /// The current phase (`None` before the first action of the episode).
    pub fn phase(&self) -> Option<Phase> {
        self.phase
    }

    /// Forgets the episode (call when the robot is reset).
    pub fn reset(&mut self) {
        self.phase = None;
        self.stuck_since = None;
    }

    /// The actions at control step `step` of the episode (each `dt` s long) for a robot whose
    /// base sees gravity `g` and whose joints are at `q`; with `sit` false the teacher never
    /// sits (the roll stage of the search). A sitting robot with a joint more than
    /// [`STUCK_ANGLE`] from sitting for [`STUCK_S`] stands again for [`RESTAND_S`].
    #[allow(clippy::too_many_arguments)]
    pub fn act(
        &mut self,
        program: &RollProgram,
        step: u64,
        dt: f64,
        g: &[f64; 3],
        q: &[f64],
        sit: bool,
        out: &mut [f32],
    ) {
        let up = tilt(*g);
        let sitting_since =
            |start: u64, stand_s: f64| (step.saturating_sub(start) as f64) * dt >= stand_s;
        if let Some(Phase::Sit { start, stand_s }) = self.phase {
            let stuck = q
                .iter()
                .zip(SITTING_JOINTS)
                .any(|(&a, b)| crate::costs::angle_distance(a, b) > STUCK_ANGLE);
            if !(stuck && sitting_since(start, stand_s)) {
                self.stuck_since = None;
            } else if let Some(t) = self.stuck_since {
                if (step - t) as f64 * dt >= STUCK_S {
                    self.phase = Some(Phase::Sit {
                        start: step,
                        stand_s: RESTAND_S,
                    });
                    self.stuck_since = None;
                }
            } else {
                self.stuck_since = Some(step);
            }
        }
        let roll = Phase::Roll {
            start: step,
            mirror: program.mirror_for(g),
        };
        let phase = match self.phase {
            None => roll,
            Some(Phase::Roll { .. }) if sit && up < program.sit_tilt => Phase::Sit {
                start: step,
                stand_s: program.stand_s,
            },
            Some(Phase::Sit { .. }) if up > REROLL_TILT => roll,
            Some(Phase::Roll { start, mirror })
                if program.switch_s > 0.0
                    && step.saturating_sub(start) as f64 * dt >= program.switch_s =>
            {
                Phase::Roll {
                    start: step,
                    mirror: !mirror,
                }
            }
            Some(p) => p,
        };
        self.phase = Some(phase);
        for (j, a) in out.iter_mut().enumerate() {
            *a = match phase {
                Phase::Sit { start, stand_s } => {
                    if !sitting_since(start, stand_s) {
                        self.stand[j] as f32
                    } else {
                        0.0
                    }
                }
                Phase::Roll { start, mirror } => {
                    let t = step.saturating_sub(start) as f64 * dt;
                    if mirror {
                        program.mirrored_action(j, t) as f32
                    } else {
                        program.action(j, t) as f32
                    }
                }
            };
        }
    }
}

/// One generation of the search, for progress lines.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Generation {
    /// 1 for the roll stage, 2 for the task stage.
    pub stage: u8,
    /// Generation within the stage (from 0).
    pub index: usize,
    /// Plays (program × fall) that rolled upright (stage 1) or succeeded (stage 2).
    pub good: usize,
    /// Plays of the generation.
    pub plays: usize,
    /// Mean score of the elite (higher is better).
    pub elite_score: f64,
}

/// The step buffers of a batch of robots.
struct Batch {
    obs: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    final_obs: Vec<f32>,
}

impl Batch {
    fn new(env: &AnymalEnv) -> Self {
        let (n, od) = (env.num_envs(), env.obs_dim());
        Batch {
            obs: vec![0.0; n * od],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            final_obs: vec![0.0; n * od],
        }
    }

    fn step(&mut self, env: &mut AnymalEnv, actions: &[f32]) {
        env.step(
            actions,
            StepBuffers {
                obs: &mut self.obs,
                rewards: &mut self.rewards,
                terminated: &mut self.terminated,
                truncated: &mut self.truncated,
                final_obs: &mut self.final_obs,
            },
        );
    }
}

/// Plays the teachers of `programs` (each from `n / programs.len()` falls of `seed`; sitting
/// once upright when `sit`) for one episode; returns per play the smallest tilt reached, the
/// final tilt, and the success time if any.
fn play(
    env: &mut AnymalEnv,
    programs: &[RollProgram],
    seed: u64,
    sit: bool,
) -> Vec<(f64, f64, Option<f64>)> {
    let n = env.num_envs();
    let ad = env.action_dim();
    let mut b = Batch::new(env);
    let falls = n / programs.len();
    // Every program plays the same falls (common random numbers): the elite is chosen on
    // the programs, not on the luck of their falls.
    env.reset_paired(seed, falls, &mut b.obs);
    let c = &env.ctx().config.env;
    let dt = c.physics_dt * c.decimation as f64;
    let steps = ((c.episode_s / dt) as usize).saturating_sub(1);
    let mut actions = vec![0.0f32; n * ad];
    let mut min_tilt = vec![f64::INFINITY; n];
    let mut teachers = vec![Teacher::new(c.action_scale); n];
    for step in 0..steps as u64 {
        for (i, r) in env.robots().iter().enumerate() {
            let g = &r.sim.kin.gravity_base;
            min_tilt[i] = min_tilt[i].min(tilt(*g));
            let out = &mut actions[i * ad..(i + 1) * ad];
            let q = r.sim.joint_pos();
            teachers[i].act(&programs[i / falls], step, dt, g, q, sit, out);
        }
        b.step(env, &actions);
    }
    env.robots()
        .iter()
        .zip(min_tilt)
        .map(|(r, m)| {
            let end = tilt(r.sim.kin.gravity_base);
            (m.min(end), end, r.episode.success_time)
        })
        .collect()
}

/// The cross-entropy search of the roll program (both stages, [module docs](self)) for the
/// self-righting task of `config`; `progress` sees every generation.
pub fn search(
    config: &Config,
    progress: &mut dyn FnMut(&Generation),
) -> Result<RollProgram, TeacherError> {
    let settings = &config.self_righting.teacher;
    let seed = config.train.seed;
    let pop = settings.population.max(ELITE);
    let mut config = config.clone();
    config.task = TaskKind::SelfRighting;
    config.env.stagger_episodes = false;
    let deadline = config.self_righting.success.deadline_s;
    let mut mean = vec![0.0; RollProgram::DIM];
    let mut sd = vec![0.0; RollProgram::DIM];
    for j in 0..NJ {
        (sd[3 * j], sd[3 * j + 1], sd[3 * j + 2]) = (1.0, 1.5, PI);
    }
    (mean[3 * NJ], sd[3 * NJ]) = (1.2, 0.5);
    // Side, standing time and switching time: either side, 0.3 s, 1.5 s.
    (mean[3 * NJ + 1], sd[3 * NJ + 1]) = (0.0, 1.0);
    (mean[3 * NJ + 2], sd[3 * NJ + 2]) = (0.3, 0.15);
    (mean[3 * NJ + 3], sd[3 * NJ + 3]) = (1.5, 0.3);
    (mean[RollProgram::SIT_TILT], sd[RollProgram::SIT_TILT]) = (UPRIGHT_TILT, 0.0);
    if settings.prior {
        // Around the prior, the sinusoid narrower; the side, standing and switching times
        // keep their spread.
        mean = RollProgram::prior().params();
        for s in &mut sd[..=3 * NJ] {
            *s *= PRIOR_SPREAD;
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for stage in [1u8, 2] {
        let (orientation, generations) = if stage == 1 {
            (FallOrientation::Back, settings.roll_generations)
        } else {
            for s in sd.iter_mut() {
                *s *= 0.3;
            }
            // The roll stage never sits: the sitting tilt starts here.
            (mean[RollProgram::SIT_TILT], sd[RollProgram::SIT_TILT]) = SIT_TILT_START;
            (FallOrientation::Random, settings.task_generations)
        };
        let per_program = if stage == 1 {
            FALLS_PER_PROGRAM
        } else {
            TASK_FALLS_PER_PROGRAM
        };
        config.env.num_envs = pop * per_program;
        config.self_righting.orientation = orientation;
        let task = crate::tasks::make(TaskKind::SelfRighting, &config)?;
        let mut env = AnymalEnv::new(config.clone(), task, false)?;
        for index in 0..generations {
            let params: Vec<Vec<f64>> = (0..pop)
                .map(|_| {
                    (0..RollProgram::DIM)
                        .map(|d| {
                            let z: f64 = StandardNormal.sample(&mut rng);
                            let x = mean[d] + sd[d] * z;
                            match d.checked_sub(3 * NJ) {
                                None | Some(1) => x,
                                Some(0) => x.clamp(0.2, 3.0),
                                Some(2) => x.clamp(0.0, 1.0),
                                Some(4) => x.clamp(0.3, SIT_TILT_MAX),
                                _ => x.clamp(0.8, 4.0),
                            }
                        })
                        .collect()
                })
                .collect();
            let programs: Vec<RollProgram> =
                params.iter().map(|p| RollProgram::from_params(p)).collect();
            let falls = seed * 1_000_003 + u64::from(stage) * 1000 + index as u64;
            let plays = play(&mut env, &programs, falls, stage == 2);
            let score_of = |&(min_tilt, end, success): &(f64, f64, Option<f64>)| match stage {
                1 => -(min_tilt + 0.5 * end),
                _ => match success {
                    Some(t) if t <= deadline => deadline - t,
                    _ => -end,
                },
            };
            let good = plays
                .iter()
                .filter(|p| match stage {
                    1 => p.0 < UPRIGHT_TILT,
                    _ => p.2.is_some_and(|t| t <= deadline),
                })
                .count();
            let score: Vec<f64> = plays
                .chunks(per_program)
                .map(|c| c.iter().map(score_of).sum::<f64>() / c.len() as f64)
                .collect();
            let mut order: Vec<usize> = (0..pop).collect();
            order.sort_by(|a, b| score[*b].total_cmp(&score[*a]));
            let elite = &order[..ELITE];
            for d in 0..RollProgram::DIM {
                let m = elite.iter().map(|&i| params[i][d]).sum::<f64>() / ELITE as f64;
                let v = elite
                    .iter()
                    .map(|&i| (params[i][d] - m).powi(2))
                    .sum::<f64>()
                    / ELITE as f64;
                mean[d] = m;
                sd[d] = v.sqrt().max(0.05);
            }
            progress(&Generation {
                stage,
                index,
                good,
                plays: plays.len(),
                elite_score: elite.iter().map(|&i| score[i]).sum::<f64>() / ELITE as f64,
            });
        }
    }
    Ok(RollProgram::from_params(&mean))
}

/// One recording round of [`clone_into`] and the fit that followed it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CloneRound {
    /// 0: the teacher drives the robots; from 1 on the actor does (DAgger).
    pub round: usize,
    /// Share of the round's episodes that reached the success state within the deadline.
    pub righted: f64,
    /// Samples recorded so far (all rounds).
    pub samples: usize,
    /// The fit on everything recorded so far.
    pub fit: FitReport,
}

/// Records the teacher `program` from random falls and fits `actor` to its actions, then
/// `dagger_rounds` times records again with the actor driving and the teacher labelling the
/// states the actor visits (DAgger, Ross, Gordon, Bagnell 2011) and refits on everything.
/// Gaussian noise of std `demo_noise` is added to the executed actions; the labels are the
/// noise-free teacher actions. `norm` is fit to the first round's observations and then kept.
/// `progress` receives each round; returns the last.
///
/// Why DAgger: the clone of the teacher's own path fits it to a small error (mean squared
/// error 0.007) but, once it drives, drifts off that path and rights fewer falls than the
/// teacher (docs/results.md, "Self-righting"); labelling the clone's own states teaches it
/// the way back.
pub fn clone_into(
    config: &Config,
    program: &RollProgram,
    actor: &mut Mlp<f32>,
    norm: &mut ObsNormalizer,
    progress: &mut dyn FnMut(&CloneRound),
) -> Result<CloneRound, TeacherError> {
    let settings = &config.self_righting.teacher;
    let seed = config.train.seed;
    let mut config = config.clone();
    config.task = TaskKind::SelfRighting;
    config.env.num_envs = settings.demo_robots.max(1);
    config.env.stagger_episodes = false;
    config.self_righting.orientation = FallOrientation::Random;
    let task = crate::tasks::make(TaskKind::SelfRighting, &config)?;
    let mut env = AnymalEnv::new(config.clone(), task, true)?;
    let n = env.num_envs();
    let (od, ad) = (env.obs_dim(), env.action_dim());
    let dt = config.env.physics_dt * config.env.decimation as f64;
    let deadline = config.self_righting.success.deadline_s;
    let steps = (config.env.episode_s / dt).round() as usize * settings.demo_episodes.max(1);
    let rounds = settings.dagger_rounds + 1;
    let mut b = Batch::new(&env);
    let mut inputs = Vec::with_capacity(rounds * steps * n * od);
    let mut targets = Vec::with_capacity(rounds * steps * n * ad);
    let mut actions = vec![0.0f32; n * ad];
    let mut label = vec![0.0f32; ad];
    let mut student = vec![0.0f32; n * od];
    let mut ws = actor.workspace(n);
    let mut teachers = vec![Teacher::new(config.env.action_scale); n];
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(78));
    let mut last = None;
    for round in 0..rounds {
        env.reset(seed.wrapping_add(77 + 1000 * round as u64), &mut b.obs);
        teachers.iter_mut().for_each(Teacher::reset);
        let start = inputs.len();
        let (mut episodes, mut righted) = (0usize, 0usize);
        for _ in 0..steps {
            if round > 0 {
                norm.normalize_into(&b.obs, &mut student);
                actions.copy_from_slice(actor.forward(&mut ws, &student)?);
            }
            for (i, r) in env.robots().iter().enumerate() {
                let g = &r.sim.kin.gravity_base;
                teachers[i].act(program, r.steps, dt, g, r.sim.joint_pos(), true, &mut label);
                inputs.extend_from_slice(&b.obs[i * od..(i + 1) * od]);
                targets.extend_from_slice(&label);
                for (a, l) in actions[i * ad..(i + 1) * ad].iter_mut().zip(&label) {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    let base = if round == 0 { *l } else { *a };
                    *a = base + (settings.demo_noise * z) as f32;
                }
            }
            b.step(&mut env, &actions);
            for (i, r) in env.robots().iter().enumerate() {
                if b.terminated[i] || b.truncated[i] {
                    // The finished episode's metrics (the robot has been reset already).
                    let success = r.last_episode.and_then(|m| m.success_time);
                    episodes += 1;
                    righted += usize::from(success.is_some_and(|t| t <= deadline));
                    teachers[i].reset();
                }
            }
        }
        if round == 0 {
            norm.update(&inputs);
        }
        norm.normalize(&mut inputs[start..]);
        let fit = FitConfig {
            epochs: settings.epochs,
            minibatch: settings.minibatch,
            lr: settings.lr,
            seed: seed.wrapping_add(round as u64),
        };
        let r = CloneRound {
            round,
            righted: righted as f64 / episodes.max(1) as f64,
            samples: inputs.len() / od,
            fit: fit_mse(actor, &inputs, &targets, &fit)?,
        };
        progress(&r);
        last = Some(r);
    }
    Ok(last.expect("at least one round"))
}

/// Evaluates the teacher of `program` as `anymal eval` evaluates a policy: `episodes` falls of
/// the configured orientation (evaluation episode length, no noise, `batch` robots at a time,
/// the same seeds per round as [`crate::eval::Evaluator`]), aggregated into the evaluation
/// report with its success figures and failure modes.
pub fn evaluate(
    config: &Config,
    program: &RollProgram,
    episodes: usize,
    batch: usize,
    seed: u64,
) -> Result<crate::eval::EvalReport, TeacherError> {
    let mut config = config.clone();
    config.task = TaskKind::SelfRighting;
    config.env.num_envs = batch.clamp(1, episodes.max(1));
    config.env.episode_s = config.eval.episode_s;
    config.env.stagger_episodes = false;
    let task = crate::tasks::make(TaskKind::SelfRighting, &config)?;
    let mut env = AnymalEnv::new(config.clone(), task, false)?;
    env.set_curriculum(1.0);
    let (n, ad) = (env.num_envs(), env.action_dim());
    let dt = env.ctx().dt();
    let mut b = Batch::new(&env);
    let mut actions = vec![0.0f32; n * ad];
    let mut done = Vec::with_capacity(episodes);
    let mut round = 0u64;
    while done.len() < episodes {
        let want = (episodes - done.len()).min(n);
        env.reset(seed.wrapping_add(round.wrapping_mul(7919)), &mut b.obs);
        let mut teachers = vec![Teacher::new(config.env.action_scale); n];
        let mut finished = vec![None; n];
        for _ in 0..=env.episode_steps() {
            if finished.iter().take(want).all(Option::is_some) {
                break;
            }
            for (i, r) in env.robots().iter().enumerate() {
                let out = &mut actions[i * ad..(i + 1) * ad];
                let (g, q) = (&r.sim.kin.gravity_base, r.sim.joint_pos());
                teachers[i].act(program, r.steps, dt, g, q, true, out);
            }
            b.step(&mut env, &actions);
            for i in 0..want {
                if finished[i].is_none() && (b.terminated[i] || b.truncated[i]) {
                    finished[i] = env.robots()[i].last_episode;
                }
            }
        }
        done.extend(finished.into_iter().take(want).flatten());
        round += 1;
    }
    let report = crate::eval::EvalReport::from_episodes(
        TaskKind::SelfRighting.name(),
        config.actuator.model_name(),
        &done,
        dt,
        config.env.episode_s,
        env.ctx().shared.robot.model.total_mass(),
        None,
    );
    Ok(report.with_success(&done, &config.self_righting.success, dt))
}
