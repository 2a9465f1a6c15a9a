//! The rough-terrain locomotion task (`locomotion-rough`): the locomotion MDP
//! ([`crate::locomotion`]) on a tiled terrain field ([`crate::terrain`], `kind = "field"`)
//! with three additions, after legged_gym's rough-terrain ANYmal C recipe:
//!
//! - **A height scan** in the observation: the ground height at a grid of points around the
//!   base ([`Scan`]), appended to the locomotion state. The flat task is unchanged.
//! - **A terrain curriculum** ([`next_level`]): each robot walks on one column (tile kind) of
//!   the field and moves to harder rows when it walks far enough, easier ones when it does
//!   not.
//! - **Domain randomisation** (`[randomization]`: friction, added base mass, pushes),
//!   applied by the locomotion task's reset and step.
//!
//! Observation layout (`97 + n` values, `n` the scan's points):
//!
//! | range | content |
//! |---|---|
//! | 0..97 | the locomotion observation ([`crate::locomotion`]) |
//! | 97..97+n | height scan: `clip(base z − ground(p) − offset, ±clip)` at each point `p`, x-major |
//!
//! The scan's points are fixed in the base's heading frame (yaw only: the grid stays level
//! when the base rolls or pitches), x from back to front, y from right to left, x-major (all
//! y of the first x first). Privileged information (friction, added mass, the terrain's
//! parameters) is not observed.

use crate::config::{Config, ScanConfig, TaskKind};
use crate::locomotion::{reset_standing, Locomotion};
use crate::robot::NJ;
use crate::sim::SimError;
use crate::task::{push, Outcome, RobotState, Task, TaskCtx, Term, Terms};
use crate::terrain::Terrain;
use rand::RngExt;

/// Width of the locomotion part of the observation.
pub const LOCOMOTION_DIM: usize = crate::locomotion::OBS_DIM;

/// A rough-terrain task that cannot be built from its configuration.
#[derive(Debug, thiserror::Error)]
#[error("{field}: {detail}")]
pub struct RoughError {
    /// The offending field (`rough.scan.x`, `terrain.kind`, ...).
    pub field: &'static str,
    /// What was expected.
    pub detail: String,
}

/// The height scan's grid of points in the heading frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Scan {
    xs: Vec<f64>,
    ys: Vec<f64>,
    offset: f64,
    clip: f64,
    noise: f64,
}

impl Scan {
    /// The grid of `config`: from `x[0]` to `x[1]` and `y[0]` to `y[1]` every `spacing`
    /// (both ends included when the extent is a whole number of spacings).
    pub fn new(config: &ScanConfig) -> Self {
        let axis = |r: [f64; 2]| -> Vec<f64> {
            let n = ((r[1] - r[0]) / config.spacing + 1e-9).floor() as usize + 1;
            (0..n).map(|i| r[0] + i as f64 * config.spacing).collect()
        };
        Self {
            xs: axis(config.x),
            ys: axis(config.y),
            offset: config.offset,
            clip: config.clip,
            noise: config.noise,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.xs.len() * self.ys.len()
    }

    /// Whether the grid has no points (never, for a valid configuration).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point `i` in the heading frame (x-major order).
    pub fn point(&self, i: usize) -> [f64; 2] {
        let ny = self.ys.len();
        [self.xs[i / ny], self.ys[i % ny]]
    }

    /// The world position of point `i` for a base at `base` (x, y) with heading `yaw`.
    pub fn world_point(&self, i: usize, base: [f64; 2], yaw: f64) -> [f64; 2] {
        let [px, py] = self.point(i);
        let (s, c) = yaw.sin_cos();
        [base[0] + c * px - s * py, base[1] + s * px + c * py]
    }

    /// Writes the scan of a base at `base` (world) with heading `yaw` over `terrain` into
    /// `out[..self.len()]`, adding `noise(amplitude)` to each value before the clip, with the
    /// configured amplitude when `noisy` and 0 otherwise.
    pub fn write(
        &self,
        terrain: &Terrain,
        base: [f64; 3],
        yaw: f64,
        mut noise: impl FnMut(f64) -> f64,
        noisy: bool,
        out: &mut [f32],
    ) {
        let amp = if noisy { self.noise } else { 0.0 };
        let mut k = 0;
        for i in 0..self.len() {
            let [x, y] = self.world_point(i, [base[0], base[1]], yaw);
            let h = base[2] - terrain.height(x, y) - self.offset + noise(amp);
            push(out, &mut k, h.clamp(-self.clip, self.clip));
        }
    }
}

/// A robot's place in the terrain curriculum.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TerrainMemory {
    /// Row (difficulty level) of the tile the robot started its episode on.
    pub level: usize,
    /// Column (tile kind) the robot walks on; fixed for a robot in training.
    pub col: usize,
    /// Where the episode started (world x, y).
    pub origin: [f64; 2],
    /// Displacement the episode's commands asked for so far (world x, y, m):
    /// `Σ R(ψ) (v̂_x, v̂_y) dt`, the commanded planar velocity turned by the base's heading `ψ`
    /// at each step. Its length, not the commanded path length, is what the curriculum holds
    /// the walked displacement against: a robot asked to turn, or whose command is resampled
    /// in another direction, is not asked to end far from where it started.
    pub commanded: [f64; 2],
    /// Whether the robot has been placed by the training curriculum (its level and column
    /// are meaningful for the next reset).
    pub placed: bool,
}

/// The curriculum's rule at the end of an episode on row `level` of `rows`: one row up when
/// the robot walked farther than half a tile (`walked > tile / 2`), else one row down when it
/// walked less than `demote` of the commanded distance; a robot promoted past the last row
/// goes to the row `random_row` (drawn by the caller in `0..rows`). Row 0 is the floor.
pub fn next_level(
    level: usize,
    rows: usize,
    walked: f64,
    commanded: f64,
    tile: f64,
    demote: f64,
    random_row: usize,
) -> usize {
    if walked > 0.5 * tile {
        if level + 1 >= rows {
            random_row
        } else {
            level + 1
        }
    } else if walked < demote * commanded {
        level.saturating_sub(1)
    } else {
        level
    }
}

/// Checks what the rough-terrain task needs of its configuration beyond the fields' own
/// ranges: a terrain field (`terrain.kind = "field"`) and a scan grid of at least one point
/// that fits inside it.
pub fn check(config: &Config) -> Result<(), RoughError> {
    let c = &config.rough.scan;
    if Scan::new(c).is_empty() {
        return Err(RoughError {
            field: "rough.scan.spacing",
            detail: "expected a grid of at least one point".into(),
        });
    }
    let crate::terrain::TerrainConfig::Field(field) = &config.terrain else {
        return Err(RoughError {
            field: "terrain.kind",
            detail: format!(
                "the {} task walks on a terrain field: expected kind = \"field\"",
                TaskKind::LocomotionRough.name()
            ),
        });
    };
    let side = field.side();
    for (field, r) in [("rough.scan.x", c.x), ("rough.scan.y", c.y)] {
        if r[1] - r[0] > side {
            return Err(RoughError {
                field,
                detail: format!(
                    "the scan grid spans {} m, larger than the terrain field ({side} m)",
                    r[1] - r[0]
                ),
            });
        }
    }
    Ok(())
}

/// Variance floor of the scan inputs' normalization at a warm start (a 0.1 m standard
/// deviation, the scale of the field's steps and bumps): robots that start over flat tiles see a
/// nearly constant scan, whose measured variance would blow its inputs up.
pub const WARM_START_MIN_VAR: f64 = 0.01;

/// The policy a run of `config` starts from (`rough.warm_start`): `None` when empty; otherwise
/// the shipped locomotion policy of that name (in [`crate::shipped::policies_dir`]) or the
/// policy file at that path, checked to be a flat-ground locomotion policy for this run's
/// observation prefix and actions, and, when shipped, trained with this run's drive
/// ([`crate::shipped::start_policy`]).
pub fn warm_start_policy(
    config: &Config,
) -> Result<Option<(std::path::PathBuf, rl::policy::Policy)>, RoughError> {
    crate::shipped::start_policy(
        config,
        "rough.warm_start",
        &config.rough.warm_start,
        TaskKind::Locomotion,
        LOCOMOTION_DIM,
    )
    .map_err(|e| RoughError {
        field: e.field,
        detail: e.detail,
    })
}

/// Base height over the ground the feet stand on: the base's z less the mean of the terrain
/// heights under the four feet (m).
pub fn height_over_feet_ground(r: &RobotState) -> f64 {
    let k = &r.sim.kin;
    let ground = (0..crate::robot::NLEGS)
        .map(|l| k.foot_pos[l][2] - k.foot_height[l])
        .sum::<f64>()
        / crate::robot::NLEGS as f64;
    k.base_pos[2] - ground
}

/// The rough-terrain locomotion task.
#[derive(Clone, Debug)]
pub struct RoughLocomotion {
    scan: Scan,
}

impl RoughLocomotion {
    /// The task of `config` ([`check`]s it first).
    pub fn new(config: &Config) -> Result<Self, RoughError> {
        check(config)?;
        Ok(Self {
            scan: Scan::new(&config.rough.scan),
        })
    }

    /// The height scan.
    pub fn scan(&self) -> &Scan {
        &self.scan
    }

    /// Picks the row and column of the robot's next episode and returns where it starts.
    fn place(&self, ctx: &TaskCtx, r: &mut RobotState) -> [f64; 2] {
        let Some(layout) = ctx.shared.terrain.field_layout() else {
            return [0.0, 0.0];
        };
        let (rows, cols) = (layout.rows, layout.cols);
        let levels = &ctx.config.rough.levels;
        let m = r.terrain;
        let (level, col) = if !ctx.training {
            // Evaluation and replays: any tile of the field.
            (r.rng.random_range(0..rows), r.rng.random_range(0..cols))
        } else if !m.placed {
            let top = levels.initial_max_level.min(rows - 1);
            (r.rng.random_range(0..=top), r.rng.random_range(0..cols))
        } else {
            let p = r.sim.q.as_slice();
            let walked = (p[0] - m.origin[0]).hypot(p[1] - m.origin[1]);
            let random_row = r.rng.random_range(0..rows);
            let level = next_level(
                m.level,
                rows,
                walked,
                m.commanded[0].hypot(m.commanded[1]),
                layout.tile_size,
                levels.demote,
                random_row,
            );
            (level, m.col)
        };
        let c = layout.tile_center(level, col);
        let s = levels.spawn_spread;
        let xy = if s > 0.0 {
            [
                c[0] + r.rng.random_range(-s..=s),
                c[1] + r.rng.random_range(-s..=s),
            ]
        } else {
            c
        };
        r.terrain = TerrainMemory {
            level,
            col,
            origin: xy,
            commanded: [0.0; 2],
            placed: ctx.training,
        };
        xy
    }
}

impl Task for RoughLocomotion {
    fn kind(&self) -> TaskKind {
        TaskKind::LocomotionRough
    }

    fn obs_dim(&self) -> usize {
        LOCOMOTION_DIM + self.scan.len()
    }

    fn terms(&self) -> &'static [Term] {
        Locomotion.terms()
    }

    fn action_reference(&self) -> &'static [f64; NJ] {
        Locomotion.action_reference()
    }

    fn reset(&self, ctx: &TaskCtx, r: &mut RobotState) -> Result<(), SimError> {
        // The tile is chosen from the episode that ended (the robot's state before the reset).
        let xy = self.place(ctx, r);
        reset_standing(ctx, r, |_| xy)
    }

    fn observe(&self, ctx: &TaskCtx, r: &mut RobotState, noisy: bool, out: &mut [f32]) {
        Locomotion.observe(ctx, r, noisy, &mut out[..LOCOMOTION_DIM]);
        let on = noisy && ctx.config.noise.enabled;
        let kin = r.sim.kin;
        let rng = &mut r.rng;
        let noise = |a: f64| {
            if a > 0.0 {
                rng.random_range(-a..=a)
            } else {
                0.0
            }
        };
        self.scan.write(
            &ctx.shared.terrain,
            kin.base_pos,
            kin.yaw,
            noise,
            on,
            &mut out[LOCOMOTION_DIM..],
        );
    }

    /// A fall is the base touching the ground (legged_gym's ANYmal C rule on rough terrain),
    /// or the base lower than `env.min_base_height` over the ground the feet stand on (the
    /// mean of the terrain heights under the four feet): a robot resting on its knees. Hips,
    /// thighs and shanks that brush a stair edge or an obstacle do not end the episode as they
    /// do on flat ground (they pay the body-impulse cost), and the height is not taken over the
    /// ground under the base, which on stairs is a tread above or below the feet.
    fn terminated(&self, ctx: &TaskCtx, r: &RobotState) -> bool {
        r.sim.summary.base_contact || height_over_feet_ground(r) < ctx.config.env.min_base_height
    }

    fn reward(&self, ctx: &TaskCtx, r: &RobotState, terminated: bool, terms: &mut Terms) -> f64 {
        Locomotion.reward(ctx, r, terminated, terms)
    }

    /// Locomotion's judgement of the step (with this task's termination), and the
    /// displacement the command asked for (read before the command may be resampled).
    fn evaluate(&self, ctx: &TaskCtx, r: &mut RobotState) -> Outcome {
        let (s, c) = r.sim.kin.yaw.sin_cos();
        let (vx, vy, dt) = (r.command[0], r.command[1], ctx.dt());
        r.terrain.commanded[0] += (c * vx - s * vy) * dt;
        r.terrain.commanded[1] += (s * vx + c * vy) * dt;
        crate::locomotion::evaluate_walking(self, ctx, r)
    }

    fn log_scalars(&self, robots: &mut [RobotState], out: &mut rl::env::Scalars) {
        if robots.is_empty() {
            return;
        }
        let mean = robots.iter().map(|r| r.terrain.level as f64).sum::<f64>() / robots.len() as f64;
        out.add("terrain/level", mean);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curriculum_promotes_demotes_and_wraps() {
        // Farther than half a tile: up; at the top: the random row.
        assert_eq!(next_level(3, 10, 4.1, 8.0, 8.0, 0.5, 7), 4);
        assert_eq!(next_level(9, 10, 4.1, 8.0, 8.0, 0.5, 2), 2);
        // Less than half the commanded distance: down, never below 0.
        assert_eq!(next_level(3, 10, 1.0, 8.0, 8.0, 0.5, 7), 2);
        assert_eq!(next_level(0, 10, 1.0, 8.0, 8.0, 0.5, 7), 0);
        // In between: stays.
        assert_eq!(next_level(3, 10, 3.0, 5.0, 8.0, 0.5, 7), 3);
        // Standing still when asked to stand still: stays.
        assert_eq!(next_level(3, 10, 0.0, 0.0, 8.0, 0.5, 7), 3);
    }

    #[test]
    fn the_scan_grid_is_legged_gyms_and_turns_with_the_heading() {
        let scan = Scan::new(&ScanConfig::default());
        assert_eq!(scan.len(), 17 * 11);
        assert_eq!(scan.point(0), [-0.8, -0.5]);
        let last = scan.point(scan.len() - 1);
        assert!((last[0] - 0.8).abs() < 1e-12 && (last[1] - 0.5).abs() < 1e-12);
        // x-major: the second point is the next y.
        assert!((scan.point(1)[1] + 0.4).abs() < 1e-12);
        // A quarter turn maps forward (x) onto world y and left (y) onto world -x.
        let p = scan.world_point(scan.len() - 1, [1.0, 2.0], std::f64::consts::FRAC_PI_2);
        assert!((p[0] - (1.0 - 0.5)).abs() < 1e-12, "{p:?}");
        assert!((p[1] - (2.0 + 0.8)).abs() < 1e-12, "{p:?}");
    }

    #[test]
    fn the_scan_reads_heights_relative_to_the_base_and_clips() {
        let terrain = Terrain::generate(&crate::terrain::TerrainConfig::Slope {
            angle: 0.2,
            size: 20.0,
        })
        .unwrap();
        let scan = Scan::new(&ScanConfig::default());
        let mut out = vec![0.0f32; scan.len()];
        scan.write(&terrain, [0.0, 0.0, 0.6], 0.0, |_| 0.0, false, &mut out);
        for (i, v) in out.iter().enumerate() {
            let [x, _] = scan.point(i);
            let want = 0.6 - x * 0.2f64.tan() - 0.5;
            assert!(
                (*v as f64 - want).abs() < 1e-6,
                "point {i}: {v} against {want}"
            );
        }
        // High above the ground every value is clipped at +clip.
        scan.write(&terrain, [0.0, 0.0, 5.0], 0.3, |_| 0.0, false, &mut out);
        assert!(out.iter().all(|v| *v == 1.0));
        // Noise is drawn with the configured amplitude only when noisy.
        let mut asked = Vec::new();
        scan.write(
            &terrain,
            [0.0, 0.0, 0.6],
            0.0,
            |a| {
                asked.push(a);
                0.0
            },
            true,
            &mut out,
        );
        assert!(asked.iter().all(|a| *a == 0.05) && asked.len() == scan.len());
    }
}
