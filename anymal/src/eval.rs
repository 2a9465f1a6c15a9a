//! Evaluation of a policy: episodes without observation noise, with the deterministic (mean)
//! action, commands drawn from the training ranges (or a fixed command), and the metrics of
//! the locomotion issue: velocity tracking errors, fall rate, torque, power, cost of transport
//! and foot slip (plus success and recovery time for tasks that define success).

use crate::config::{Config, SuccessConfig, TaskKind};
use crate::env::{AnymalEnv, EnvError};
use crate::task::{EndState, EpisodeMetrics, Task};
use rl::env::{StepBuffers, VecEnv};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Aggregated metrics of an evaluation.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// Task name.
    pub task: String,
    /// The drive model the episodes ran with (`pd`, `series_elastic`, `net`, `anydrive-lstm`).
    #[serde(default)]
    pub drive: String,
    /// Episodes evaluated.
    pub episodes: usize,
    /// Episode length (s).
    pub episode_s: f64,
    /// A fixed command, if one was used instead of sampling.
    pub command: Option<[f64; 3]>,
    /// Mean absolute forward-velocity error (m/s).
    pub vx_error: f64,
    /// Mean absolute lateral-velocity error (m/s).
    pub vy_error: f64,
    /// Mean absolute yaw-rate error (rad/s).
    pub yaw_rate_error: f64,
    /// Fraction of episodes that ended in a fall (termination).
    pub fall_rate: f64,
    /// Mean absolute joint torque (N m).
    pub mean_torque: f64,
    /// Mean positive mechanical power (W).
    pub mean_power: f64,
    /// Mean horizontal base speed (m/s).
    pub mean_speed: f64,
    /// Mechanical cost of transport `P / (m g v)`.
    pub cost_of_transport: f64,
    /// Mean slip speed of the feet in contact (m/s).
    pub foot_slip: f64,
    /// Highest joint speed reached in any episode (rad/s; the drives' limit is 12).
    #[serde(default)]
    pub max_joint_speed: f64,
    /// Mean undiscounted episode reward.
    pub mean_reward: f64,
    /// Mean episode duration (s).
    pub mean_duration_s: f64,
    /// Success rate, for tasks that define success.
    pub success_rate: Option<f64>,
    /// Median time to success (s) of the successful episodes.
    pub success_time_median: Option<f64>,
    /// 95th percentile of the time to success (s).
    pub success_time_p95: Option<f64>,
    /// The task's deadline (s), for tasks that define success.
    pub deadline_s: Option<f64>,
    /// Fraction of episodes that succeeded within the deadline.
    pub success_within_deadline: Option<f64>,
    /// Why the episodes that did not succeed within the deadline failed: `(mode, count)`.
    pub failure_modes: Vec<(String, usize)>,
    /// Every episode (tasks that define success): success, its time, and the final state.
    pub episode_results: Vec<EpisodeResult>,
    /// The behaviour selector's own figures.
    #[serde(default)]
    pub selector: Option<SelectorReport>,
}

/// What an evaluation of the behaviour selector adds: how often each behaviour was chosen,
/// the height estimator's errors, and the tracking once recovered.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SelectorReport {
    /// Fraction of the control steps each behaviour was chosen: `(behaviour, fraction)`.
    pub choices: Vec<(String, f64)>,
    /// The estimator's mean absolute error (m) by state: `(state, error, steps)` for upright,
    /// sitting and fallen (docs/anymal.md).
    pub height_error: Vec<(String, f64, u64)>,
    /// Control steps after recovery, over all episodes.
    pub after_steps: u64,
    /// Mean absolute forward, lateral and yaw-rate errors after recovery (m/s, m/s, rad/s).
    pub after_error: [f64; 3],
}

impl SelectorReport {
    /// Aggregates the selector's figures of finished episodes.
    pub fn from_episodes(episodes: &[EpisodeMetrics]) -> Self {
        use crate::selector::Behavior;
        let mut choices = [0u64; crate::selector::NB];
        let (mut err, mut n) = ([0.0; 3], [0u64; 3]);
        let (mut after, mut after_steps) = ([0.0; 3], 0u64);
        for m in episodes {
            let e = &m.selector;
            for b in 0..crate::selector::NB {
                choices[b] += u64::from(e.choices[b]);
            }
            for c in 0..3 {
                err[c] += e.height_error[c];
                n[c] += u64::from(e.height_steps[c]);
                after[c] += e.after_error[c];
            }
            after_steps += u64::from(e.after_steps);
        }
        let total = choices.iter().sum::<u64>().max(1) as f64;
        let mean = |s: f64, k: u64| if k > 0 { s / k as f64 } else { f64::NAN };
        Self {
            choices: Behavior::ALL
                .iter()
                .map(|b| (b.name().to_string(), choices[*b as usize] as f64 / total))
                .collect(),
            height_error: ["upright", "sitting", "fallen"]
                .iter()
                .enumerate()
                .map(|(c, name)| (name.to_string(), mean(err[c], n[c]), n[c]))
                .collect(),
            after_steps,
            after_error: [
                mean(after[0], after_steps),
                mean(after[1], after_steps),
                mean(after[2], after_steps),
            ],
        }
    }
}

/// Classifies a selector episode that did not recover within the deadline from its final state.
pub fn selector_failure_mode(
    m: &EpisodeMetrics,
    s: &crate::config::RecoveredConfig,
) -> &'static str {
    let e = &m.last;
    if m.success == Some(true) {
        "recovered after the deadline"
    } else if e.tilt > 1.2 {
        "still on its back or side (tilt > 1.2 rad)"
    } else if e.tilt > s.max_tilt {
        "base tilted beyond the recovered state"
    } else if e.height < s.min_height {
        "base low (sitting or lying upright)"
    } else {
        "recovered state reached but not held (or a body on the ground)"
    }
}

/// One evaluated episode of a task with a success state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Whether the goal was reached (and held).
    pub success: bool,
    /// When it was reached (s).
    pub time: Option<f64>,
    /// Episode length (s).
    pub duration: f64,
    /// The state at the last step.
    pub end: EndState,
}

/// Classifies an episode that did not succeed within the deadline from its final state and the
/// task's success thresholds.
pub fn failure_mode(m: &EpisodeMetrics, s: &SuccessConfig) -> &'static str {
    let e = &m.last;
    if m.success == Some(true) {
        "succeeded after the deadline"
    } else if e.tilt > 1.2 {
        "still on its back or side (tilt > 1.2 rad)"
    } else if e.tilt > s.max_tilt {
        "base tilted beyond the goal"
    } else if e.height < s.min_height {
        "base below the goal height"
    } else if e.feet_down < 4 {
        "not all four feet on the ground"
    } else if e.max_joint_error > s.max_joint_error {
        "joints away from the goal configuration"
    } else {
        "goal state reached but not held"
    }
}

impl EvalReport {
    /// Aggregates finished episodes of `task` run with the drive model `drive`.
    pub fn from_episodes(
        task: &str,
        drive: &str,
        episodes: &[EpisodeMetrics],
        dt: f64,
        episode_s: f64,
        mass: f64,
        command: Option<[f64; 3]>,
    ) -> Self {
        let n = episodes.len().max(1) as f64;
        let steps: f64 = episodes
            .iter()
            .map(|m| m.steps as f64)
            .sum::<f64>()
            .max(1.0);
        let sum = |f: fn(&EpisodeMetrics) -> f64| episodes.iter().map(f).sum::<f64>();
        let power = sum(|m| m.power);
        let speed = sum(|m| m.speed);
        let successes: Vec<&EpisodeMetrics> =
            episodes.iter().filter(|m| m.success.is_some()).collect();
        let (success_rate, median, p95) = if successes.is_empty() {
            (None, None, None)
        } else {
            let ok = successes.iter().filter(|m| m.success == Some(true)).count();
            let mut times: Vec<f64> = successes.iter().filter_map(|m| m.success_time).collect();
            times.sort_by(f64::total_cmp);
            let pct = |p: f64| {
                (!times.is_empty()).then(|| times[((times.len() - 1) as f64 * p).round() as usize])
            };
            (
                Some(ok as f64 / successes.len() as f64),
                pct(0.5),
                pct(0.95),
            )
        };
        Self {
            task: task.to_string(),
            drive: drive.to_string(),
            episodes: episodes.len(),
            episode_s,
            command,
            vx_error: sum(|m| m.vx_error) / steps,
            vy_error: sum(|m| m.vy_error) / steps,
            yaw_rate_error: sum(|m| m.yaw_error) / steps,
            fall_rate: episodes.iter().filter(|m| m.fell).count() as f64 / n,
            mean_torque: sum(|m| m.torque) / steps,
            mean_power: power / steps,
            mean_speed: speed / steps,
            cost_of_transport: if speed > 0.0 {
                power / (mass * 9.81 * speed)
            } else {
                f64::NAN
            },
            foot_slip: sum(|m| m.foot_slip) / steps,
            max_joint_speed: episodes
                .iter()
                .map(|m| m.max_joint_speed)
                .fold(0.0, f64::max),
            mean_reward: sum(|m| m.reward) / n,
            mean_duration_s: steps * dt / n,
            success_rate,
            success_time_median: median,
            success_time_p95: p95,
            deadline_s: None,
            success_within_deadline: None,
            failure_modes: Vec::new(),
            episode_results: Vec::new(),
            selector: None,
        }
    }

    /// Adds the success figures of a recovery task: the rate within `s.deadline_s`, the
    /// failure modes and the per-episode results.
    pub fn with_success(self, episodes: &[EpisodeMetrics], s: &SuccessConfig, dt: f64) -> Self {
        self.with_deadline(episodes, s.deadline_s, dt, &|m| failure_mode(m, s))
    }

    /// Adds the behaviour selector's figures: recovery within `s.deadline_s`, its failure
    /// modes, the per-episode results and the [`SelectorReport`].
    pub fn with_selector(
        self,
        episodes: &[EpisodeMetrics],
        s: &crate::config::RecoveredConfig,
        dt: f64,
    ) -> Self {
        let mut r =
            self.with_deadline(episodes, s.deadline_s, dt, &|m| selector_failure_mode(m, s));
        r.selector = Some(SelectorReport::from_episodes(episodes));
        r
    }

    fn with_deadline(
        mut self,
        episodes: &[EpisodeMetrics],
        deadline_s: f64,
        dt: f64,
        mode_of: &dyn Fn(&EpisodeMetrics) -> &'static str,
    ) -> Self {
        let n = episodes.len().max(1) as f64;
        let in_time = |m: &EpisodeMetrics| {
            m.success == Some(true) && m.success_time.is_some_and(|t| t <= deadline_s + 1e-9)
        };
        self.deadline_s = Some(deadline_s);
        self.success_within_deadline =
            Some(episodes.iter().filter(|m| in_time(m)).count() as f64 / n);
        let mut modes: Vec<(String, usize)> = Vec::new();
        for m in episodes.iter().filter(|m| !in_time(m)) {
            let mode = mode_of(m);
            match modes.iter_mut().find(|(k, _)| k == mode) {
                Some((_, c)) => *c += 1,
                None => modes.push((mode.to_string(), 1)),
            }
        }
        modes.sort_by_key(|m| std::cmp::Reverse(m.1));
        self.failure_modes = modes;
        self.episode_results = episodes
            .iter()
            .map(|m| EpisodeResult {
                success: m.success == Some(true),
                time: m.success_time,
                duration: m.steps as f64 * dt,
                end: m.last,
            })
            .collect();
        self
    }

    /// The metrics as a plain-text table.
    pub fn table(&self) -> String {
        let mut rows: Vec<(String, String)> = vec![
            ("task".into(), self.task.clone()),
            ("drive".into(), self.drive.clone()),
            (
                "episodes".into(),
                format!("{} x {:.1} s", self.episodes, self.episode_s),
            ),
        ];
        if let Some(c) = self.command {
            rows.push((
                "command (vx, vy, yaw)".into(),
                format!("{:.2}, {:.2}, {:.2}", c[0], c[1], c[2]),
            ));
        }
        rows.extend([
            (
                "forward velocity error".into(),
                format!("{:.3} m/s", self.vx_error),
            ),
            (
                "lateral velocity error".into(),
                format!("{:.3} m/s", self.vy_error),
            ),
            (
                "yaw-rate error".into(),
                format!("{:.3} rad/s", self.yaw_rate_error),
            ),
            (
                "fall rate".into(),
                format!("{:.1} %", 100.0 * self.fall_rate),
            ),
            ("mean torque".into(), format!("{:.2} N m", self.mean_torque)),
            (
                "mean mechanical power".into(),
                format!("{:.1} W", self.mean_power),
            ),
            ("mean speed".into(), format!("{:.3} m/s", self.mean_speed)),
            (
                "cost of transport".into(),
                format!("{:.3}", self.cost_of_transport),
            ),
            (
                "foot slip speed".into(),
                format!("{:.4} m/s", self.foot_slip),
            ),
            (
                "highest joint speed".into(),
                format!("{:.2} rad/s", self.max_joint_speed),
            ),
            (
                "mean episode reward".into(),
                format!("{:.3}", self.mean_reward),
            ),
            (
                "mean episode duration".into(),
                format!("{:.2} s", self.mean_duration_s),
            ),
        ]);
        if let Some(s) = self.success_rate {
            rows.push(("success rate".into(), format!("{:.1} %", 100.0 * s)));
        }
        if let Some(t) = self.success_time_median {
            rows.push(("time to success (median)".into(), format!("{t:.2} s")));
        }
        if let Some(t) = self.success_time_p95 {
            rows.push(("time to success (95th pct)".into(), format!("{t:.2} s")));
        }
        if let (Some(d), Some(r)) = (self.deadline_s, self.success_within_deadline) {
            rows.push((
                format!("success within {d:.1} s"),
                format!("{:.1} %", 100.0 * r),
            ));
        }
        for (mode, count) in &self.failure_modes {
            rows.push((format!("failure: {mode}"), count.to_string()));
        }
        if let Some(sel) = &self.selector {
            for (b, f) in &sel.choices {
                rows.push((
                    format!("chosen: {b}"),
                    format!("{:.1} % of steps", 100.0 * f),
                ));
            }
            for (state, e, n) in &sel.height_error {
                rows.push((
                    format!("height estimate error, {state}"),
                    format!("{:.1} cm ({n} steps)", 100.0 * e),
                ));
            }
            let a = sel.after_error;
            rows.push((
                "after recovery: vx, vy, yaw error".into(),
                format!(
                    "{:.3} m/s, {:.3} m/s, {:.3} rad/s ({} steps)",
                    a[0], a[1], a[2], sel.after_steps
                ),
            ));
        }
        let w = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
        rows.iter()
            .map(|(k, v)| format!("{k:<w$}  {v}\n"))
            .collect()
    }
}

/// The success thresholds of `task`, if it defines success.
pub fn success_config(config: &Config, task: TaskKind) -> Option<&SuccessConfig> {
    match task {
        TaskKind::SelfRighting => Some(&config.self_righting.success),
        TaskKind::StandUp => Some(&config.stand_up.success),
        TaskKind::Locomotion | TaskKind::BehaviorSelector | TaskKind::LocomotionRough => None,
    }
}

/// The reset seed of round `round` of an evaluation with `seed` ([`Evaluator::run`]: each
/// round resets the whole batch).
pub fn round_seed(seed: u64, round: u64) -> u64 {
    seed.wrapping_add(round.wrapping_mul(7919))
}

/// Something that maps a batch of raw observations to actions (a deterministic policy).
pub trait Actor {
    /// Writes `actions` (batch × action width) for `obs` (batch × obs_dim).
    fn act(&mut self, obs: &[f32], actions: &mut [f32]);
}

impl Actor for rl::policy::Policy {
    fn act(&mut self, obs: &[f32], actions: &mut [f32]) {
        // Sizes are consistent by construction (checked when the policy is loaded).
        rl::policy::Policy::act(self, obs, actions).expect("policy and environment sizes agree");
    }
}

impl<F: FnMut(&[f32], &mut [f32])> Actor for F {
    fn act(&mut self, obs: &[f32], actions: &mut [f32]) {
        self(obs, actions)
    }
}

/// A reusable evaluation environment (no noise, full curriculum, evaluation episode length).
#[derive(Debug)]
pub struct Evaluator {
    env: AnymalEnv,
    config: Config,
}

impl Evaluator {
    /// An evaluator running `batch` robots at a time.
    pub fn new(config: &Config, task: Arc<dyn Task>, batch: usize) -> Result<Self, EnvError> {
        let mut c = config.clone();
        c.env.num_envs = batch.max(1);
        c.env.episode_s = config.eval.episode_s;
        let mut env = AnymalEnv::new(c.clone(), task, false)?;
        env.set_curriculum(1.0);
        Ok(Self { env, config: c })
    }

    /// The environment.
    pub fn env(&self) -> &AnymalEnv {
        &self.env
    }

    /// Runs `episodes` episodes (each robot of the batch runs one episode per round, and
    /// every episode counts, so falls are not over-represented) and aggregates the metrics.
    /// With `command`, every episode follows that fixed command.
    pub fn run(
        &mut self,
        actor: &mut dyn Actor,
        episodes: usize,
        seed: u64,
        command: Option<[f64; 3]>,
    ) -> EvalReport {
        let n = self.env.num_envs();
        let od = self.env.obs_dim();
        let mut obs = vec![0.0; n * od];
        let mut final_obs = vec![0.0; n * od];
        let mut actions = vec![0.0; n * self.env.action_dim()];
        let mut rewards = vec![0.0; n];
        let mut term = vec![false; n];
        let mut trunc = vec![false; n];
        let mut done: Vec<EpisodeMetrics> = Vec::with_capacity(episodes);
        let mut round = 0u64;
        while done.len() < episodes {
            let want = (episodes - done.len()).min(n);
            self.env.reset(round_seed(seed, round), &mut obs);
            if let Some(c) = command {
                for i in 0..n {
                    let r = &mut self.env.robots_mut()[i];
                    r.command = c;
                    r.command_timer = u64::MAX;
                }
                for i in 0..n {
                    self.env.observe(i, &mut obs[i * od..(i + 1) * od]);
                }
            }
            let mut finished = vec![None; n];
            let mut remaining = want;
            let max_steps = self.env.episode_steps() + 1;
            for _ in 0..max_steps {
                if remaining == 0 {
                    break;
                }
                actor.act(&obs, &mut actions);
                self.env.step(
                    &actions,
                    StepBuffers {
                        obs: &mut obs,
                        rewards: &mut rewards,
                        terminated: &mut term,
                        truncated: &mut trunc,
                        final_obs: &mut final_obs,
                    },
                );
                for i in 0..want {
                    if finished[i].is_none() && (term[i] || trunc[i]) {
                        finished[i] = self.env.robots()[i].last_episode;
                        remaining -= 1;
                    }
                }
                if command.is_some() {
                    for r in self.env.robots_mut() {
                        r.command = command.unwrap_or_default();
                        r.command_timer = u64::MAX;
                    }
                }
            }
            done.extend(finished.into_iter().take(want).flatten());
            round += 1;
        }
        let dt = self.env.ctx().dt();
        let mass = self.env.ctx().shared.robot.model.total_mass();
        let kind = self.env.task().kind();
        let report = EvalReport::from_episodes(
            kind.name(),
            self.config.actuator.model_name(),
            &done,
            dt,
            self.config.env.episode_s,
            mass,
            command,
        );
        if kind == TaskKind::BehaviorSelector {
            return report.with_selector(&done, &self.config.selector.recovered, dt);
        }
        match success_config(&self.config, kind) {
            Some(s) => report.with_success(&done, s, dt),
            None => report,
        }
    }
}

/// One cell of the rough-terrain evaluation: a field of one tile kind at one difficulty.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TerrainCell {
    /// Tile kind (`flat`, `smooth_slope`, `rough_slope`, `stairs_up`, `stairs_down`,
    /// `obstacles`).
    pub kind: String,
    /// Difficulty in `[0, 1]` (0 for flat ground).
    pub difficulty: f64,
    /// What the difficulty means for this kind (`step 0.10 m`, `slope 0.30 rad`, ...).
    pub parameter: String,
    /// The evaluation of the cell.
    pub report: EvalReport,
}

/// The cells of `anymal eval` for the rough-terrain task: flat ground, every tile kind at the
/// difficulties 0, 0.25, 0.5, 0.75 and 1, and the acceptance cells (0.10 m stairs up and
/// down, a 0.3 rad slope, 0.10 m rough ground, which the rough slope at difficulty 0 is).
pub fn terrain_cells() -> Vec<(crate::terrain::TileKind, f64)> {
    use crate::terrain::{FieldConfig, TileKind};
    let mut cells = Vec::new();
    let field = FieldConfig::default();
    let d10 = field
        .difficulty_for_step(0.10)
        .expect("0.10 m is within the default step heights");
    let d03 = field
        .difficulty_for_slope(0.3)
        .expect("0.3 rad is within the default slopes");
    for kind in TileKind::ALL {
        let mut ds = vec![0.0, 0.25, 0.5, 0.75, 1.0];
        match kind {
            TileKind::StairsUp | TileKind::StairsDown => ds.push(d10),
            TileKind::SmoothSlope => ds.push(d03),
            _ => {}
        }
        ds.sort_by(f64::total_cmp);
        ds.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        cells.extend(ds.into_iter().map(|d| (kind, d)));
    }
    cells
}

/// Evaluates `actor` on flat ground and on each cell of [`terrain_cells`]: `episodes`
/// episodes per cell, `batch` robots at a time, `progress` called after each cell.
pub fn terrain_table(
    config: &Config,
    task: Arc<dyn Task>,
    actor: &mut dyn Actor,
    episodes: usize,
    batch: usize,
    seed: u64,
    progress: &mut dyn FnMut(&TerrainCell),
) -> Result<Vec<TerrainCell>, EnvError> {
    use crate::terrain::{FieldConfig, TerrainConfig};
    let mut out = Vec::new();
    let mut run = |terrain: TerrainConfig,
                   kind: String,
                   difficulty: f64,
                   parameter: String|
     -> Result<(), EnvError> {
        let mut c = config.clone();
        c.terrain = terrain;
        let mut ev = Evaluator::new(&c, task.clone(), batch)?;
        let report = ev.run(actor, episodes, seed, None);
        let cell = TerrainCell {
            kind,
            difficulty,
            parameter,
            report,
        };
        progress(&cell);
        out.push(cell);
        Ok(())
    };
    run(TerrainConfig::Flat, "flat".into(), 0.0, "-".into())?;
    for (kind, d) in terrain_cells() {
        let field = FieldConfig::single(kind, d);
        let parameter = cell_parameter(&field, kind, d);
        run(
            TerrainConfig::Field(field),
            kind.name().into(),
            d,
            parameter,
        )?;
    }
    Ok(out)
}

/// What difficulty `d` means on a tile of `kind` of `field`: the slope, step or obstacle
/// height.
fn cell_parameter(
    field: &crate::terrain::FieldConfig,
    kind: crate::terrain::TileKind,
    d: f64,
) -> String {
    use crate::terrain::TileKind;
    let lerp = |r: [f64; 2]| r[0] + d * (r[1] - r[0]);
    match kind {
        TileKind::SmoothSlope => format!("slope {:.2} rad", d * field.max_slope),
        TileKind::RoughSlope => format!(
            "slope {:.2}, ±{:.2} m",
            d * field.max_slope,
            0.5 * field.rough_amplitude
        ),
        TileKind::StairsUp | TileKind::StairsDown => {
            format!("step {:.3} m", lerp(field.step_height))
        }
        TileKind::Obstacles => format!("blocks ±{:.3} m", lerp(field.obstacle_height)),
    }
}

/// The terrain table as text: one line per cell with falls and tracking errors.
pub fn terrain_table_text(cells: &[TerrainCell]) -> String {
    let mut s = format!(
        "{:<13} {:>10} {:<16} {:>7} {:>9} {:>9} {:>9}\n",
        "terrain", "difficulty", "parameter", "falls", "vx err", "vy err", "yaw err"
    );
    for c in cells {
        let r = &c.report;
        s.push_str(&format!(
            "{:<13} {:>10.3} {:<16} {:>6.1}% {:>9.3} {:>9.3} {:>9.3}\n",
            c.kind,
            c.difficulty,
            c.parameter,
            100.0 * r.fall_rate,
            r.vx_error,
            r.vy_error,
            r.yaw_rate_error
        ));
    }
    s
}
