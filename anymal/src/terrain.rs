//! Terrains for the ANYmal tasks: flat ground (the default) or a height field of random rough
//! ground, a slope or steps, generated from a seed, or a tiled field of slopes, stairs and
//! obstacles graded by difficulty for a rough-terrain curriculum (`kind = "field"`,
//! [`FieldConfig`], its layout [`FieldLayout`]).

use contact::{ContactError, Ground, HeightFieldGround, Plane};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Which terrain to generate (the `[terrain]` table of the configuration).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TerrainConfig {
    /// A horizontal plane at height 0.
    #[default]
    Flat,
    /// Random rough ground: uniform noise of the given amplitude on a grid, smoothed once.
    Rough {
        /// Peak-to-peak height of the noise (m).
        #[schemars(extend("range" = "(0, 10]", "unit" = "m"))]
        #[serde(default = "default_amplitude")]
        amplitude: f64,
        /// Grid spacing (m).
        #[schemars(extend("range" = "(0, 100]", "unit" = "m"))]
        #[serde(default = "default_resolution")]
        resolution: f64,
        /// Side length of the square field (m).
        #[schemars(extend("range" = "(0, 1000]", "unit" = "m"))]
        #[serde(default = "default_size")]
        size: f64,
        /// Seed of the noise.
        #[schemars(extend("range" = "any"))]
        #[serde(default)]
        seed: u64,
    },
    /// A plane inclined about the y axis (rising along +x), as a height field.
    Slope {
        /// Inclination (rad).
        #[schemars(extend("range" = "[-1.5, 1.5]", "unit" = "rad"))]
        angle: f64,
        /// Side length of the square field (m).
        #[schemars(extend("range" = "(0, 1000]", "unit" = "m"))]
        #[serde(default = "default_size")]
        size: f64,
    },
    /// Steps along x of the given height and depth.
    Steps {
        /// Step height (m).
        #[schemars(extend("range" = "[-1, 1]", "unit" = "m"))]
        height: f64,
        /// Step depth (m).
        #[schemars(extend("range" = "(0, 100]", "unit" = "m"))]
        #[serde(default = "default_step_depth")]
        depth: f64,
        /// Side length of the square field (m).
        #[schemars(extend("range" = "(0, 1000]", "unit" = "m"))]
        #[serde(default = "default_size")]
        size: f64,
    },
    /// A square field of tiles for a rough-terrain curriculum (legged_gym's): one row per
    /// difficulty level, the columns shared among smooth slopes, rough slopes, stairs up,
    /// stairs down and discrete obstacles, each tile with a flat spawn platform at its centre.
    Field(FieldConfig),
}

fn default_amplitude() -> f64 {
    0.05
}
fn default_resolution() -> f64 {
    0.1
}
fn default_size() -> f64 {
    40.0
}
fn default_step_depth() -> f64 {
    0.4
}

/// The kind of a tile of a [`FieldConfig`] field (the order of [`FieldConfig::proportions`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TileKind {
    /// A pyramid of constant inclination from the tile edge to the central platform.
    SmoothSlope,
    /// The smooth slope's pyramid with uniform noise added.
    RoughSlope,
    /// A pyramid pit: steps going down toward the centre, climbed up walking out.
    StairsUp,
    /// An inverse pyramid: steps going up toward the centre, descended walking out.
    StairsDown,
    /// Flat ground with random rectangular blocks raised or sunk.
    Obstacles,
}

impl TileKind {
    /// Every kind, in the order of [`FieldConfig::proportions`].
    pub const ALL: [TileKind; 5] = [
        TileKind::SmoothSlope,
        TileKind::RoughSlope,
        TileKind::StairsUp,
        TileKind::StairsDown,
        TileKind::Obstacles,
    ];

    /// `"smooth_slope"`, `"rough_slope"`, `"stairs_up"`, `"stairs_down"` or `"obstacles"`.
    pub fn name(self) -> &'static str {
        match self {
            TileKind::SmoothSlope => "smooth_slope",
            TileKind::RoughSlope => "rough_slope",
            TileKind::StairsUp => "stairs_up",
            TileKind::StairsDown => "stairs_down",
            TileKind::Obstacles => "obstacles",
        }
    }

    /// The position of the kind in [`TileKind::ALL`] (and in [`FieldConfig::proportions`]).
    pub fn index(self) -> usize {
        self as usize
    }
}

/// A tiled terrain field for a rough-terrain curriculum (`[terrain] kind = "field"`), after
/// legged_gym's, with its ANYmal C values as defaults.
///
/// Tiles of `tile_size` form `rows` x `cols`: row `r` lies along +x, column `c` along +y
/// (tile `(r, c)` covers `x` in `[x0 + r s, x0 + (r + 1) s)`, `y` in `[y0 + c s, y0 + (c + 1) s)`
/// with `[x0, y0] = [-rows s / 2, -cols s / 2]`, so that the tiles are centred at the origin).
/// The height field is a square of side `max(rows, cols) tile_size + 2 border` centred at the
/// origin; outside the tiles it is flat at height 0. Each row is one difficulty level `d`, each
/// column one [`TileKind`]; robots of row `r`, column `c` spawn at
/// [`FieldLayout::tile_center`]. At difficulty `d` a tile has the slope `d max_slope`, the step
/// height and the obstacle height lerped by `d` within `step_height` and `obstacle_height`;
/// `step_width`, `rough_amplitude` and `platform` do not depend on `d`.
///
/// Shapes (distance `e` from the tile edge toward the centre, measured along the larger of the
/// two axis offsets from the centre, so that the level lines are concentric squares; the
/// platform is the central square of side `platform`, where `e >= (tile_size - platform) / 2`):
/// * smooth slope: height `±tan(slope) min(e, (tile_size - platform) / 2)`: 0 at the edge,
///   linear toward the platform, flat on it. It rises toward the centre (`+`) on tiles with
///   `row + col` even and falls (`-`) on the others.
/// * rough slope: the same pyramid plus uniform noise of `rough_amplitude` peak-to-peak (seeded;
///   smoothed once by a 3x3 box filter within the tile, which keeps it within
///   `±rough_amplitude / 2`), over the whole tile including the platform.
/// * stairs up: a pyramid pit of concentric square steps of `step_width` going DOWN toward the
///   centre from the tile edge at 0 (step `k` covers `e` in `[k step_width, (k + 1)
///   step_width)`, height `-k step_height`), so a robot spawned on the central platform climbs
///   UP when it walks out. The platform is the last step (`K = floor((tile_size - platform) /
///   (2 step_width))`, height `-K step_height`, a little wider than `platform`).
/// * stairs down: the inverse pyramid (steps going UP toward the centre, height `+k
///   step_height`), so walking out descends.
/// * obstacles: a flat tile with random axis-aligned rectangular blocks (sides uniform in
///   0.4-2.0 m, each raised or sunk by the obstacle height, sign at random, seeded; 20 blocks
///   per 64 m² of tile, later ones over earlier ones), the central platform kept flat at 0.
///
/// To ask for an exact physical value (stairs of 0.10 m, a slope of 0.3 rad) use
/// [`FieldConfig::single`] with the difficulty of [`FieldConfig::difficulty_for_step`] /
/// [`FieldConfig::difficulty_for_slope`] (exact to rounding), or, for a value exact to the bit,
/// set the range itself (`step_height = [0.1, 0.1]`; `max_slope = 0.3` with difficulty 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct FieldConfig {
    /// Rows of tiles, one per difficulty level, along +x.
    #[schemars(extend("range" = "[1, 1000]"))]
    pub rows: usize,
    /// Tiles per row (columns, along +y), shared among the tile kinds by `proportions`.
    #[schemars(extend("range" = "[1, 1000]"))]
    pub cols: usize,
    /// Side length of a square tile (m); more than `platform + 2 step_width`.
    #[schemars(extend("range" = "(0, 1000]", "unit" = "m"))]
    pub tile_size: f64,
    /// Grid spacing (m); at most `step_width / 2` (so that every step holds samples).
    #[schemars(extend("range" = "(0, 100]", "unit" = "m"))]
    pub resolution: f64,
    /// Width of the flat margin around the tiles (m). Beyond it there is no ground: a robot
    /// that walks off the field falls. legged_gym's 25 m keeps a robot that starts on an edge
    /// tile (4 m from the tiles' edge) on the ground for 24 m at 1.2 m/s for 20 s, whichever
    /// way it is sent.
    #[schemars(extend("range" = "[0, 1000]", "unit" = "m"))]
    pub border: f64,
    /// Seed of the noise and the obstacles.
    #[schemars(extend("range" = "any"))]
    pub seed: u64,
    /// Fractions of the columns given to each tile kind, in the order [smooth slope, rough
    /// slope, stairs up, stairs down, discrete obstacles] (normalized by their sum, which must
    /// be positive). Column `c` gets the first kind whose cumulative fraction reaches
    /// `(c + 0.5) / cols` (to within 1e-9, so a column on a boundary goes to the earlier kind).
    #[schemars(extend("range" = "[0, inf)"))]
    pub proportions: [f64; 5],
    /// Difficulties of the first and the last row: row `i` has `lo + (hi - lo) i / (rows - 1)`
    /// (`lo` when there is one row).
    #[schemars(extend("range" = "[0, 1]", "ordered" = true))]
    pub difficulty: [f64; 2],
    /// Inclination of the slopes at difficulty 1 (rad); at difficulty `d` it is `d max_slope`.
    #[schemars(extend("range" = "[0, 1.5)", "unit" = "rad"))]
    pub max_slope: f64,
    /// Stair step height at difficulty 0 and 1 (m), lerped by the difficulty.
    #[schemars(extend("range" = "[0, 10]", "unit" = "m", "ordered" = true))]
    pub step_height: [f64; 2],
    /// Stair step width (tread depth, m).
    #[schemars(extend("range" = "(0, 100]", "unit" = "m"))]
    pub step_width: f64,
    /// Obstacle block height at difficulty 0 and 1 (m), lerped by the difficulty.
    #[schemars(extend("range" = "[0, 10]", "unit" = "m", "ordered" = true))]
    pub obstacle_height: [f64; 2],
    /// Peak-to-peak height of the noise on the rough slopes (m, at every difficulty).
    #[schemars(extend("range" = "[0, 10]", "unit" = "m"))]
    pub rough_amplitude: f64,
    /// Side of the flat square at each tile's centre where robots spawn (m).
    #[schemars(extend("range" = "[0, 1000]", "unit" = "m"))]
    pub platform: f64,
}

impl Default for FieldConfig {
    /// legged_gym's rough-terrain field with its ANYmal C values: 10 x 10 tiles of 8 m at
    /// 0.1 m with a 25 m border (a 130 m square).
    fn default() -> Self {
        FieldConfig {
            rows: 10,
            cols: 10,
            tile_size: 8.0,
            resolution: 0.1,
            border: 25.0,
            seed: 0,
            proportions: [0.1, 0.1, 0.35, 0.25, 0.2],
            difficulty: [0.0, 1.0],
            max_slope: 0.4,
            step_height: [0.05, 0.23],
            step_width: 0.31,
            obstacle_height: [0.05, 0.25],
            rough_amplitude: 0.1,
            platform: 2.0,
        }
    }
}

/// Obstacle blocks per m² of tile (legged_gym's 20 per 8 m tile).
const OBSTACLES_PER_M2: f64 = 20.0 / 64.0;
/// Sides of the obstacle blocks (m).
const OBSTACLE_SIDES: (f64, f64) = (0.4, 2.0);
/// Largest number of samples per side of a height field.
const MAX_SAMPLES_PER_SIDE: usize = 4001;

fn lerp(range: [f64; 2], t: f64) -> f64 {
    range[0] + (range[1] - range[0]) * t
}

/// The difficulty at which `range` (lerped) gives `value`.
fn inverse_lerp(field: &'static str, range: [f64; 2], value: f64) -> Result<f64, TerrainError> {
    let [lo, hi] = range;
    let out = || TerrainError {
        field,
        detail: format!("expected a value within {field} [{lo}, {hi}], got {value}"),
    };
    if !(value.is_finite() && lo <= value && value <= hi) {
        return Err(out());
    }
    Ok(if hi > lo {
        ((value - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.0
    })
}

impl FieldConfig {
    /// A field for evaluation: 4 x 4 tiles (the other fields at their defaults), every one of
    /// kind `kind` at difficulty `difficulty` (in [0, 1]; checked when generated).
    pub fn single(kind: TileKind, difficulty: f64) -> FieldConfig {
        let mut proportions = [0.0; 5];
        proportions[kind.index()] = 1.0;
        FieldConfig {
            rows: 4,
            cols: 4,
            proportions,
            difficulty: [difficulty, difficulty],
            ..FieldConfig::default()
        }
    }

    /// The difficulty at which the stairs have steps of `height` (m): the inverse of the lerp
    /// within `step_height` (0 when the range is one value). An error naming `step_height` when
    /// `height` lies outside the range.
    pub fn difficulty_for_step(&self, height: f64) -> Result<f64, TerrainError> {
        inverse_lerp("step_height", self.step_height, height)
    }

    /// The difficulty at which the slopes have the inclination `angle` (rad): `angle /
    /// max_slope` (0 when `max_slope` is 0). An error naming `max_slope` when `angle` is
    /// outside `[0, max_slope]`.
    pub fn difficulty_for_slope(&self, angle: f64) -> Result<f64, TerrainError> {
        inverse_lerp("max_slope", [0.0, self.max_slope], angle)
    }

    /// The difficulty at which the obstacles have the height `height` (m): the inverse of the
    /// lerp within `obstacle_height`. An error naming `obstacle_height` outside the range.
    pub fn difficulty_for_obstacle(&self, height: f64) -> Result<f64, TerrainError> {
        inverse_lerp("obstacle_height", self.obstacle_height, height)
    }

    /// Side length of the generated square height field (m): `max(rows, cols) tile_size + 2
    /// border`.
    pub fn side(&self) -> f64 {
        self.rows.max(self.cols) as f64 * self.tile_size + 2.0 * self.border
    }

    /// Checks the configuration and lays the field out (no heights). Every error names the
    /// offending field.
    pub fn layout(&self) -> Result<FieldLayout, TerrainError> {
        let err = |field: &'static str, detail: String| TerrainError { field, detail };
        let finite_at_least_0 = |field: &'static str, x: f64| {
            if x.is_finite() && x >= 0.0 {
                Ok(())
            } else {
                Err(err(
                    field,
                    format!("expected a finite number >= 0, got {x}"),
                ))
            }
        };
        let range_pair = |field: &'static str, r: [f64; 2]| {
            finite_at_least_0(field, r[0])?;
            finite_at_least_0(field, r[1])?;
            if r[0] > r[1] {
                return Err(err(
                    field,
                    format!(
                        "expected [min, max] with min <= max, got [{}, {}]",
                        r[0], r[1]
                    ),
                ));
            }
            Ok(())
        };
        if self.rows < 1 {
            return Err(err(
                "rows",
                format!("expected at least 1 row, got {}", self.rows),
            ));
        }
        if self.cols < 1 {
            return Err(err(
                "cols",
                format!("expected at least 1 column, got {}", self.cols),
            ));
        }
        if !(self.step_width.is_finite() && self.step_width > 0.0) {
            return Err(err(
                "step_width",
                format!("expected a positive number, got {}", self.step_width),
            ));
        }
        finite_at_least_0("platform", self.platform)?;
        let least = self.platform + 2.0 * self.step_width;
        if !(self.tile_size.is_finite() && self.tile_size > least) {
            return Err(err(
                "tile_size",
                format!(
                    "expected more than platform + 2 step_width = {least} m, got {}",
                    self.tile_size
                ),
            ));
        }
        if !(self.resolution.is_finite()
            && self.resolution > 0.0
            && self.resolution <= self.step_width / 2.0)
        {
            return Err(err(
                "resolution",
                format!(
                    "expected a grid spacing in (0, step_width / 2 = {}] m, got {}",
                    self.step_width / 2.0,
                    self.resolution
                ),
            ));
        }
        finite_at_least_0("border", self.border)?;
        let [lo, hi] = self.difficulty;
        if !((0.0..=1.0).contains(&lo) && (0.0..=1.0).contains(&hi) && lo <= hi) {
            return Err(err(
                "difficulty",
                format!("expected [lo, hi] with 0 <= lo <= hi <= 1, got [{lo}, {hi}]"),
            ));
        }
        if self
            .proportions
            .iter()
            .any(|p| !(p.is_finite() && *p >= 0.0))
        {
            return Err(err(
                "proportions",
                format!("expected finite fractions >= 0, got {:?}", self.proportions),
            ));
        }
        let total: f64 = self.proportions.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return Err(err(
                "proportions",
                format!(
                    "expected fractions with a positive sum, got {:?}",
                    self.proportions
                ),
            ));
        }
        if !(self.max_slope.is_finite() && (0.0..1.5).contains(&self.max_slope)) {
            return Err(err(
                "max_slope",
                format!(
                    "expected an inclination in [0, 1.5) rad, got {}",
                    self.max_slope
                ),
            ));
        }
        range_pair("step_height", self.step_height)?;
        range_pair("obstacle_height", self.obstacle_height)?;
        finite_at_least_0("rough_amplitude", self.rough_amplitude)?;
        let side = self.side();
        let per_side = side / self.resolution + 1.0;
        if !(per_side.is_finite() && per_side.round() <= MAX_SAMPLES_PER_SIDE as f64) {
            return Err(err(
                "resolution",
                format!(
                    "expected at most {MAX_SAMPLES_PER_SIDE} samples per side, got {per_side:.0} \
                     (a {side} m square at {} m)",
                    self.resolution
                ),
            ));
        }
        // Column kinds: the first whose cumulative fraction reaches the column's middle.
        let mut cumulative = [0.0; 5];
        let mut acc = 0.0;
        for (c, p) in cumulative.iter_mut().zip(self.proportions) {
            acc += p / total;
            *c = acc;
        }
        let last = TileKind::ALL[self.proportions.iter().rposition(|p| *p > 0.0).unwrap_or(0)];
        let kinds = (0..self.cols)
            .map(|c| {
                let mid = (c as f64 + 0.5) / self.cols as f64;
                cumulative
                    .iter()
                    .position(|&s| s >= mid - 1e-9)
                    .map_or(last, |k| TileKind::ALL[k])
            })
            .collect();
        let difficulties = (0..self.rows)
            .map(|i| {
                if self.rows == 1 {
                    lo
                } else {
                    lo + (hi - lo) * i as f64 / (self.rows - 1) as f64
                }
            })
            .collect();
        Ok(FieldLayout {
            rows: self.rows,
            cols: self.cols,
            tile_size: self.tile_size,
            origin: [
                -(self.rows as f64) * self.tile_size / 2.0,
                -(self.cols as f64) * self.tile_size / 2.0,
            ],
            side,
            kinds,
            difficulties,
            max_slope: self.max_slope,
            step_height: self.step_height,
            step_width: self.step_width,
            obstacle_height: self.obstacle_height,
            rough_amplitude: self.rough_amplitude,
            platform: self.platform,
        })
    }
}

/// The layout of a generated field ([`TerrainConfig::Field`]): where the tiles are, their
/// kinds (per column), their difficulties (per row) and their physical parameters. Rows run
/// along +x, columns along +y (see [`FieldConfig`]). The methods taking a row or a column panic
/// when it is out of range.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldLayout {
    /// Rows of tiles (difficulty levels), along +x.
    pub rows: usize,
    /// Columns of tiles, along +y.
    pub cols: usize,
    /// Side length of a tile (m).
    pub tile_size: f64,
    /// World xy of the corner of tile (0, 0), the smallest x and y of the tiles (m).
    pub origin: [f64; 2],
    /// Side length of the whole square height field (m).
    pub side: f64,
    /// The kind of the tiles of each column.
    pub kinds: Vec<TileKind>,
    /// The difficulty (in [0, 1]) of the tiles of each row.
    pub difficulties: Vec<f64>,
    /// Inclination of the slopes at difficulty 1 (rad).
    pub max_slope: f64,
    /// Step height at difficulty 0 and 1 (m).
    pub step_height: [f64; 2],
    /// Step width (m).
    pub step_width: f64,
    /// Obstacle height at difficulty 0 and 1 (m).
    pub obstacle_height: [f64; 2],
    /// Peak-to-peak noise on rough slopes (m).
    pub rough_amplitude: f64,
    /// Side of the central flat platform of each tile (m).
    pub platform: f64,
}

/// The physical parameters of one tile at its difficulty (those of every kind; only the ones
/// of its own kind shape it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TileParams {
    /// The tile's kind.
    pub kind: TileKind,
    /// The tile's difficulty in [0, 1].
    pub difficulty: f64,
    /// Inclination of a slope tile (rad): positive when the height rises toward the centre,
    /// negative when it falls.
    pub slope: f64,
    /// Stair step height (m).
    pub step_height: f64,
    /// Stair step width (m).
    pub step_width: f64,
    /// Obstacle block height (m).
    pub obstacle_height: f64,
    /// Peak-to-peak noise of a rough slope (m).
    pub rough_amplitude: f64,
    /// Side of the central platform (m).
    pub platform: f64,
}

impl FieldLayout {
    /// World xy of the centre of tile `(row, col)` (the middle of its spawn platform).
    pub fn tile_center(&self, row: usize, col: usize) -> [f64; 2] {
        assert!(row < self.rows && col < self.cols, "tile ({row}, {col})");
        [
            self.origin[0] + (row as f64 + 0.5) * self.tile_size,
            self.origin[1] + (col as f64 + 0.5) * self.tile_size,
        ]
    }

    /// The tile `(row, col)` under world `(x, y)`, `None` on the border or outside.
    pub fn tile_at(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let index = |v: f64, o: f64, count: usize| {
            let f = ((v - o) / self.tile_size).floor();
            (f >= 0.0 && f < count as f64).then_some(f as usize)
        };
        Some((
            index(x, self.origin[0], self.rows)?,
            index(y, self.origin[1], self.cols)?,
        ))
    }

    /// The kind of the tiles of column `col`.
    pub fn kind(&self, col: usize) -> TileKind {
        self.kinds[col]
    }

    /// The difficulty of the tiles of row `row`.
    pub fn difficulty(&self, row: usize) -> f64 {
        self.difficulties[row]
    }

    /// Inclination of the slopes of row `row` (rad, unsigned): `difficulty max_slope`.
    pub fn slope(&self, row: usize) -> f64 {
        self.difficulty(row) * self.max_slope
    }

    /// Whether a slope tile `(row, col)` rises toward its centre (`row + col` even) rather than
    /// falls.
    pub fn slope_rises(&self, row: usize, col: usize) -> bool {
        (row + col) % 2 == 0
    }

    /// Stair step height of row `row` (m).
    pub fn step_height(&self, row: usize) -> f64 {
        lerp(self.step_height, self.difficulty(row))
    }

    /// Obstacle height of row `row` (m).
    pub fn obstacle_height(&self, row: usize) -> f64 {
        lerp(self.obstacle_height, self.difficulty(row))
    }

    /// Number of steps from the edge of a stairs tile to its platform (the platform is the
    /// last one): `floor((tile_size - platform) / (2 step_width))`.
    pub fn steps(&self) -> usize {
        ((self.tile_size - self.platform) / 2.0 / self.step_width).floor() as usize
    }

    /// Every parameter of tile `(row, col)`.
    pub fn tile(&self, row: usize, col: usize) -> TileParams {
        let sign = if self.slope_rises(row, col) {
            1.0
        } else {
            -1.0
        };
        TileParams {
            kind: self.kind(col),
            difficulty: self.difficulty(row),
            slope: sign * self.slope(row),
            step_height: self.step_height(row),
            step_width: self.step_width,
            obstacle_height: self.obstacle_height(row),
            rough_amplitude: self.rough_amplitude,
            platform: self.platform,
        }
    }
}

/// A seed per tile, from the field's seed and the tile's place.
fn tile_seed(seed: u64, row: usize, col: usize) -> u64 {
    let place = ((row as u64) << 32) ^ col as u64;
    seed ^ place.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Generates the heights of the field: `n` samples per side, spacing `h`.
fn field_heights(config: &FieldConfig, layout: &FieldLayout, n: usize) -> Vec<f64> {
    let side = layout.side;
    let h = side / (n - 1) as f64;
    let coord = |i: usize| -side / 2.0 + i as f64 * h;
    // The sample ranges of each row (along x) and column (along y), by the tile rule.
    let ranges = |origin: f64, count: usize| {
        let mut out = vec![0..0; count];
        for i in 0..n {
            let f = ((coord(i) - origin) / layout.tile_size).floor();
            if f >= 0.0 && f < count as f64 {
                let r = &mut out[f as usize];
                if r.start == r.end {
                    *r = i..i + 1;
                } else {
                    r.end = i + 1;
                }
            }
        }
        out
    };
    let xs = ranges(layout.origin[0], layout.rows);
    let ys = ranges(layout.origin[1], layout.cols);
    let mut heights = vec![0.0; n * n];
    let half = layout.tile_size / 2.0;
    let ramp = half - layout.platform / 2.0;
    let steps = layout.steps() as f64;
    for (row, xr) in xs.iter().enumerate() {
        for (col, yr) in ys.iter().enumerate() {
            let p = layout.tile(row, col);
            let [cx, cy] = layout.tile_center(row, col);
            // Distance from the tile edge toward the centre (concentric squares).
            let edge = |ix: usize, iy: usize| {
                let d = (coord(ix) - cx).abs().max((coord(iy) - cy).abs());
                (half - d).max(0.0)
            };
            let mut rng = ChaCha8Rng::seed_from_u64(tile_seed(config.seed, row, col));
            match p.kind {
                TileKind::SmoothSlope | TileKind::RoughSlope => {
                    let t = p.slope.tan();
                    for iy in yr.clone() {
                        for ix in xr.clone() {
                            heights[iy * n + ix] = t * edge(ix, iy).min(ramp);
                        }
                    }
                    if p.kind == TileKind::RoughSlope && p.rough_amplitude > 0.0 {
                        add_noise(&mut heights, n, xr, yr, p.rough_amplitude, &mut rng);
                    }
                }
                TileKind::StairsUp | TileKind::StairsDown => {
                    let sign = if p.kind == TileKind::StairsUp {
                        -1.0
                    } else {
                        1.0
                    };
                    for iy in yr.clone() {
                        for ix in xr.clone() {
                            let k = (edge(ix, iy) / p.step_width).floor().min(steps);
                            heights[iy * n + ix] = sign * k * p.step_height;
                        }
                    }
                }
                TileKind::Obstacles => {
                    let (x0, y0) = (cx - half, cy - half);
                    let blocks = (OBSTACLES_PER_M2 * layout.tile_size * layout.tile_size)
                        .round()
                        .max(1.0) as usize;
                    // The sample indices within [a, b] (world) clipped to the tile's range.
                    let within = |a: f64, b: f64, r: &std::ops::Range<usize>| {
                        let lo = ((a + side / 2.0) / h).ceil().max(r.start as f64) as usize;
                        let hi = (((b + side / 2.0) / h).floor() + 1.0).clamp(0.0, r.end as f64)
                            as usize;
                        lo..hi.max(lo)
                    };
                    for _ in 0..blocks {
                        let (lo, hi) = OBSTACLE_SIDES;
                        let wx = rng.random_range(lo..=hi).min(layout.tile_size);
                        let wy = rng.random_range(lo..=hi).min(layout.tile_size);
                        let bx = x0 + rng.random_range(0.0..=layout.tile_size - wx);
                        let by = y0 + rng.random_range(0.0..=layout.tile_size - wy);
                        let z = if rng.random_bool(0.5) {
                            p.obstacle_height
                        } else {
                            -p.obstacle_height
                        };
                        for iy in within(by, by + wy, yr) {
                            for ix in within(bx, bx + wx, xr) {
                                heights[iy * n + ix] = z;
                            }
                        }
                    }
                    for iy in yr.clone() {
                        for ix in xr.clone() {
                            if edge(ix, iy) >= ramp {
                                heights[iy * n + ix] = 0.0;
                            }
                        }
                    }
                }
            }
        }
    }
    heights
}

/// Adds uniform noise of `amplitude` peak-to-peak, smoothed once by a 3x3 box filter within the
/// tile's samples, to the heights of one tile.
fn add_noise(
    heights: &mut [f64],
    n: usize,
    xr: &std::ops::Range<usize>,
    yr: &std::ops::Range<usize>,
    amplitude: f64,
    rng: &mut ChaCha8Rng,
) {
    let (w, d) = (xr.len(), yr.len());
    let raw: Vec<f64> = (0..w * d)
        .map(|_| rng.random_range(-0.5..0.5) * amplitude)
        .collect();
    for j in 0..d {
        for i in 0..w {
            let (mut s, mut c) = (0.0, 0.0);
            for jj in j.saturating_sub(1)..(j + 2).min(d) {
                for ii in i.saturating_sub(1)..(i + 2).min(w) {
                    s += raw[jj * w + ii];
                    c += 1.0;
                }
            }
            heights[(yr.start + j) * n + xr.start + i] += s / c;
        }
    }
}

/// A generated terrain: either a plane or a grid of heights.
#[derive(Clone, Debug, PartialEq)]
pub enum Terrain {
    /// Horizontal plane at height 0.
    Flat,
    /// Heights on a regular grid centred at the origin: `heights[iy * n + ix]` at
    /// `x = -size/2 + ix h`, `y = -size/2 + iy h`, `h = size / (n - 1)`.
    Grid {
        /// Samples per side.
        n: usize,
        /// Side length (m).
        size: f64,
        /// Heights (m), row-major.
        heights: Vec<f64>,
        /// The tiles of a field ([`TerrainConfig::Field`]); `None` for the other terrains.
        layout: Option<FieldLayout>,
    },
}

/// An invalid terrain configuration.
#[derive(Debug, thiserror::Error)]
#[error("terrain.{field}: {detail}")]
pub struct TerrainError {
    /// The offending field.
    pub field: &'static str,
    /// What was expected.
    pub detail: String,
}

impl Terrain {
    /// Generates the terrain described by `config`.
    pub fn generate(config: &TerrainConfig) -> Result<Self, TerrainError> {
        let positive = |field: &'static str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(TerrainError {
                    field,
                    detail: format!("expected a positive number, got {x}"),
                })
            }
        };
        let grid = |size: f64, resolution: f64| -> Result<usize, TerrainError> {
            positive("size", size)?;
            positive("resolution", resolution)?;
            let n = (size / resolution).round() as usize + 1;
            if !(3..=4001).contains(&n) {
                return Err(TerrainError {
                    field: "resolution",
                    detail: format!(
                        "size / resolution gives {n} samples per side; expected 3..=4001"
                    ),
                });
            }
            Ok(n)
        };
        Ok(match *config {
            TerrainConfig::Flat => Terrain::Flat,
            TerrainConfig::Rough {
                amplitude,
                resolution,
                size,
                seed,
            } => {
                positive("amplitude", amplitude)?;
                let n = grid(size, resolution)?;
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let raw: Vec<f64> = (0..n * n)
                    .map(|_| rng.random_range(-0.5..0.5) * amplitude)
                    .collect();
                // One 3x3 box filter keeps the ground walkable (no single-sample spikes).
                let mut heights = vec![0.0; n * n];
                for iy in 0..n {
                    for ix in 0..n {
                        let (mut s, mut c) = (0.0, 0.0);
                        for dy in -1i64..=1 {
                            for dx in -1i64..=1 {
                                let (x, y) = (ix as i64 + dx, iy as i64 + dy);
                                if x >= 0 && y >= 0 && (x as usize) < n && (y as usize) < n {
                                    s += raw[y as usize * n + x as usize];
                                    c += 1.0;
                                }
                            }
                        }
                        heights[iy * n + ix] = s / c;
                    }
                }
                Terrain::Grid {
                    n,
                    size,
                    heights,
                    layout: None,
                }
            }
            TerrainConfig::Slope { angle, size } => {
                if !(angle.is_finite() && angle.abs() < 0.7) {
                    return Err(TerrainError {
                        field: "angle",
                        detail: format!("expected an inclination within ±0.7 rad, got {angle}"),
                    });
                }
                let n = grid(size, size / 2.0)?;
                let h = size / (n - 1) as f64;
                let heights = (0..n * n)
                    .map(|k| (-size / 2.0 + (k % n) as f64 * h) * angle.tan())
                    .collect();
                Terrain::Grid {
                    n,
                    size,
                    heights,
                    layout: None,
                }
            }
            TerrainConfig::Steps {
                height,
                depth,
                size,
            } => {
                positive("height", height)?;
                positive("depth", depth)?;
                // Sample finely enough that each riser is one cell wide.
                let n = grid(size, (depth / 8.0).min(0.05))?;
                let h = size / (n - 1) as f64;
                let heights = (0..n * n)
                    .map(|k| {
                        let x = -size / 2.0 + (k % n) as f64 * h;
                        // Flat around the origin, then steps up in +x and down in -x.
                        let s = ((x.abs() - 1.0).max(0.0) / depth).ceil();
                        s * height * x.signum()
                    })
                    .collect();
                Terrain::Grid {
                    n,
                    size,
                    heights,
                    layout: None,
                }
            }
            TerrainConfig::Field(ref field) => {
                let layout = field.layout()?;
                let n = (layout.side / field.resolution).round() as usize + 1;
                if n < 3 {
                    return Err(TerrainError {
                        field: "resolution",
                        detail: format!("expected at least 3 samples per side, got {n}"),
                    });
                }
                let heights = field_heights(field, &layout, n);
                Terrain::Grid {
                    n,
                    size: layout.side,
                    heights,
                    layout: Some(layout),
                }
            }
        })
    }

    /// The layout of a field terrain ([`TerrainConfig::Field`]), `None` for the others.
    pub fn field_layout(&self) -> Option<&FieldLayout> {
        match self {
            Terrain::Grid { layout, .. } => layout.as_ref(),
            Terrain::Flat => None,
        }
    }

    /// Ground height under `(x, y)` (bilinear between samples; outside the grid, the nearest
    /// edge sample).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        match self {
            Terrain::Flat => 0.0,
            Terrain::Grid {
                n, size, heights, ..
            } => {
                let n = *n;
                let h = size / (n - 1) as f64;
                let fx = ((x + size / 2.0) / h).clamp(0.0, (n - 1) as f64);
                let fy = ((y + size / 2.0) / h).clamp(0.0, (n - 1) as f64);
                let (ix, iy) = ((fx as usize).min(n - 2), (fy as usize).min(n - 2));
                let (tx, ty) = (fx - ix as f64, fy - iy as f64);
                let at = |i: usize, j: usize| heights[j * n + i];
                (1.0 - ty) * ((1.0 - tx) * at(ix, iy) + tx * at(ix + 1, iy))
                    + ty * ((1.0 - tx) * at(ix, iy + 1) + tx * at(ix + 1, iy + 1))
            }
        }
    }

    /// The contact crate's ground for this terrain with friction `mu`.
    pub fn ground(&self, mu: f64) -> Result<Ground, ContactError> {
        Ok(match self {
            Terrain::Flat => Ground::Plane(Plane::horizontal(0.0, mu)),
            Terrain::Grid {
                n, size, heights, ..
            } => Ground::HeightField(Box::new(HeightFieldGround::new(
                heights,
                *n,
                *n,
                [0.0, 0.0],
                [*size, *size],
                mu,
            )?)),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_is_zero_and_slope_rises_with_tan() {
        assert_eq!(
            Terrain::generate(&TerrainConfig::Flat)
                .unwrap()
                .height(3.0, -2.0),
            0.0
        );
        let t = Terrain::generate(&TerrainConfig::Slope {
            angle: 0.2,
            size: 20.0,
        })
        .unwrap();
        assert!((t.height(1.5, 0.3) - 1.5 * 0.2f64.tan()).abs() < 1e-12);
        assert!((t.height(-4.0, 7.0) + 4.0 * 0.2f64.tan()).abs() < 1e-12);
    }

    #[test]
    fn rough_is_bounded_reproducible_and_steps_step() {
        let c = TerrainConfig::Rough {
            amplitude: 0.1,
            resolution: 0.1,
            size: 10.0,
            seed: 3,
        };
        let a = Terrain::generate(&c).unwrap();
        assert_eq!(a, Terrain::generate(&c).unwrap());
        for k in 0..100 {
            let h = a.height(k as f64 * 0.09 - 4.5, 0.3 * k as f64 % 5.0);
            assert!(h.abs() <= 0.05 + 1e-12);
        }
        let s = Terrain::generate(&TerrainConfig::Steps {
            height: 0.1,
            depth: 0.4,
            size: 10.0,
        })
        .unwrap();
        assert_eq!(s.height(0.5, 0.0), 0.0);
        assert!((s.height(1.2, 0.0) - 0.1).abs() < 1e-9);
        assert!((s.height(1.5, 0.0) - 0.2).abs() < 1e-9);
    }

    #[test]
    fn bad_configs_name_the_field() {
        let e = Terrain::generate(&TerrainConfig::Rough {
            amplitude: -1.0,
            resolution: 0.1,
            size: 10.0,
            seed: 0,
        })
        .unwrap_err();
        assert_eq!(e.field, "amplitude");
        assert!(e.to_string().contains("terrain.amplitude"));
        let e = Terrain::generate(&TerrainConfig::Slope {
            angle: 1.2,
            size: 10.0,
        })
        .unwrap_err();
        assert_eq!(e.field, "angle");
    }

    fn field(config: FieldConfig) -> (Terrain, FieldLayout) {
        let t = Terrain::generate(&TerrainConfig::Field(config)).unwrap();
        let l = t.field_layout().expect("a field has a layout").clone();
        (t, l)
    }

    /// The grid's samples: (n, spacing, heights).
    fn samples(t: &Terrain) -> (usize, f64, &[f64]) {
        match t {
            Terrain::Grid {
                n, size, heights, ..
            } => (*n, size / (*n - 1) as f64, heights),
            Terrain::Flat => panic!("a field is a grid"),
        }
    }

    #[test]
    fn field_tiles_kinds_and_difficulties_follow_the_config() {
        use TileKind::*;
        let (t, l) = field(FieldConfig::default());
        let (n, h, _) = samples(&t);
        assert_eq!((n, l.side, h), (1301, 130.0, 0.1));
        assert_eq!(l.origin, [-40.0, -40.0]);
        assert!(t.ground(0.8).is_ok());
        assert!(Terrain::Flat.field_layout().is_none());
        for r in 0..10 {
            for c in 0..10 {
                let [x, y] = l.tile_center(r, c);
                assert_eq!(l.tile_at(x, y), Some((r, c)));
            }
        }
        // Rows along +x, columns along +y; nothing on the border.
        assert_eq!(l.tile_center(0, 0), [-36.0, -36.0]);
        assert_eq!(l.tile_at(-39.9, 39.9), Some((0, 9)));
        assert_eq!(l.tile_at(39.9, -39.9), Some((9, 0)));
        assert_eq!(l.tile_at(-40.1, 0.0), None);
        assert_eq!(l.tile_at(0.0, 40.0), None);
        assert_eq!(t.height(-43.0, 10.0), 0.0);
        // legged_gym's shares of 10 columns: 1, 1, 4, 2, 2.
        assert_eq!(
            l.kinds,
            vec![
                SmoothSlope,
                RoughSlope,
                StairsUp,
                StairsUp,
                StairsUp,
                StairsUp,
                StairsDown,
                StairsDown,
                Obstacles,
                Obstacles
            ]
        );
        // Any number of columns: each kind gets its share to within one column, in order.
        for cols in [1, 3, 7, 20, 33, 47] {
            let c = FieldConfig {
                cols,
                // 47 tiles and two 25 m borders at 0.1 m exceed MAX_SAMPLES_PER_SIDE.
                border: 4.0,
                ..FieldConfig::default()
            };
            let l = c.layout().unwrap();
            assert!(l.kinds.windows(2).all(|w| w[0].index() <= w[1].index()));
            for k in TileKind::ALL {
                let count = l.kinds.iter().filter(|&&x| x == k).count() as f64;
                assert!((count - c.proportions[k.index()] * cols as f64).abs() <= 1.0);
            }
        }
        let l2 = FieldConfig {
            cols: 4,
            proportions: [2.0, 0.0, 0.0, 0.0, 2.0],
            ..FieldConfig::default()
        }
        .layout()
        .unwrap();
        assert_eq!(
            l2.kinds,
            vec![SmoothSlope, SmoothSlope, Obstacles, Obstacles]
        );
        // Difficulty per row and the physical values it gives.
        for i in 0..10 {
            assert!((l.difficulty(i) - i as f64 / 9.0).abs() < 1e-15);
        }
        assert_eq!(l.step_height(0), 0.05);
        assert!((l.step_height(9) - 0.23).abs() < 1e-15);
        assert!((l.obstacle_height(9) - 0.25).abs() < 1e-15);
        assert!((l.slope(9) - 0.4).abs() < 1e-15);
        assert_eq!(l.slope(0), 0.0);
        assert_eq!(l.tile(9, 1).slope, -l.tile(9, 0).slope);
        let one = FieldConfig {
            rows: 1,
            difficulty: [0.3, 0.8],
            ..FieldConfig::default()
        };
        assert_eq!(one.layout().unwrap().difficulties, vec![0.3]);
        let three = FieldConfig {
            rows: 3,
            difficulty: [0.2, 0.6],
            ..FieldConfig::default()
        };
        let d = three.layout().unwrap().difficulties;
        assert!((d[1] - 0.4).abs() < 1e-15 && d[0] == 0.2 && d[2] == 0.6);
        let names: Vec<&str> = TileKind::ALL.iter().map(|k| k.name()).collect();
        assert_eq!(
            names,
            [
                "smooth_slope",
                "rough_slope",
                "stairs_up",
                "stairs_down",
                "obstacles"
            ]
        );
    }

    #[test]
    fn smooth_slopes_are_exact_pyramids_with_a_flat_platform() {
        let c = FieldConfig::single(TileKind::SmoothSlope, 0.0);
        let d = c.difficulty_for_slope(0.3).unwrap();
        assert!((d - 0.75).abs() < 1e-15);
        let (t, l) = field(FieldConfig {
            difficulty: [d, d],
            ..c
        });
        assert!(l.kinds.iter().all(|&k| k == TileKind::SmoothSlope));
        let tan = 0.3f64.tan();
        for r in 0..4 {
            for col in 0..4 {
                let s = if l.slope_rises(r, col) { 1.0 } else { -1.0 };
                assert!((l.tile(r, col).slope - s * 0.3).abs() < 1e-15);
                let [cx, cy] = l.tile_center(r, col);
                // Height = tan(slope) x distance from the edge, on every side.
                for dist in [0.25, 1.0, 1.55, 2.8] {
                    for (ux, uy) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
                        let (x, y) = (
                            cx + ux * (4.0 - dist) + 0.2 * uy,
                            cy + uy * (4.0 - dist) - 0.3 * ux,
                        );
                        let want = s * tan * dist;
                        assert!((t.height(x, y) - want).abs() < 1e-9, "{r} {col} {dist}");
                    }
                }
                // The platform (2 m square) is flat at the top of the 3 m ramp.
                for (dx, dy) in [(0.0, 0.0), (0.9, -0.4), (-0.95, 0.95)] {
                    assert!((t.height(cx + dx, cy + dy) - s * tan * 3.0).abs() < 1e-9);
                }
            }
        }
        assert_eq!(l.tile_at(-19.5, 3.0), None);
        assert_eq!(t.height(-19.5, 3.0), 0.0);
    }

    #[test]
    fn stairs_go_down_or_up_toward_the_centre_by_the_step_height() {
        for (kind, sign) in [(TileKind::StairsUp, -1.0), (TileKind::StairsDown, 1.0)] {
            let c = FieldConfig::single(kind, 0.0);
            let d = c.difficulty_for_step(0.10).unwrap();
            let (t, l) = field(FieldConfig {
                difficulty: [d, d],
                ..c
            });
            assert!((l.step_height(2) - 0.10).abs() < 1e-15);
            let steps = l.steps();
            assert_eq!(steps, 9);
            for r in 0..4 {
                for col in 0..4 {
                    let [cx, cy] = l.tile_center(r, col);
                    // The middle of step k, k step widths in from the edge, on every side.
                    for k in 0..steps {
                        let e = (k as f64 + 0.5) * 0.31;
                        for (ux, uy) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
                            let (x, y) = (
                                cx + ux * (4.0 - e) + 0.3 * uy,
                                cy + uy * (4.0 - e) + 0.1 * ux,
                            );
                            let want = sign * k as f64 * 0.10;
                            assert!((t.height(x, y) - want).abs() < 1e-9, "{kind:?} {k}");
                        }
                    }
                    // The platform is the last step.
                    for (dx, dy) in [(0.0, 0.0), (1.0, -0.5), (-0.6, 0.9)] {
                        let want = sign * steps as f64 * 0.10;
                        assert!((t.height(cx + dx, cy + dy) - want).abs() < 1e-9);
                    }
                }
            }
            // Walking out from the centre: up the stairs up, down the stairs down.
            let [cx, cy] = l.tile_center(1, 2);
            let walk: Vec<f64> = (0..40).map(|i| t.height(cx + 0.1 * i as f64, cy)).collect();
            assert!(walk.windows(2).all(|w| sign * (w[1] - w[0]) <= 1e-12));
            assert!((walk[39] - walk[0] + sign * 0.9).abs() < 1e-9);
        }
    }

    #[test]
    fn rough_slopes_stay_within_the_noise_of_the_pyramid() {
        let c = FieldConfig {
            border: 4.0,
            ..FieldConfig::single(TileKind::RoughSlope, 0.5)
        };
        let (t, l) = field(c.clone());
        let (n, h, heights) = samples(&t);
        let tan = 0.2f64.tan();
        let pyramid = |r: usize, col: usize, x: f64, y: f64| {
            let [cx, cy] = l.tile_center(r, col);
            let e = (4.0 - (x - cx).abs().max((y - cy).abs())).max(0.0);
            let s = if l.slope_rises(r, col) { 1.0 } else { -1.0 };
            s * tan * e.min(3.0)
        };
        let mut largest = 0.0f64;
        for iy in 0..n {
            for ix in 0..n {
                let (x, y) = (-20.0 + ix as f64 * h, -20.0 + iy as f64 * h);
                let want = match l.tile_at(x, y) {
                    Some((r, col)) => pyramid(r, col, x, y),
                    None => 0.0,
                };
                let dev = heights[iy * n + ix] - want;
                assert!(dev.abs() <= 0.05 + 1e-12, "{x} {y}: {dev}");
                largest = largest.max(dev.abs());
            }
        }
        assert!(largest > 0.02, "noise present: {largest}");
        // Between samples too (away from the pyramid's creases).
        for k in 0..200 {
            let (r, col) = (k % 4, (k / 4) % 4);
            let [cx, cy] = l.tile_center(r, col);
            let (x, y) = (cx + 1.3 + 0.013 * (k % 100) as f64, cy - 0.4);
            let dev = t.height(x, y) - pyramid(r, col, x, y);
            assert!(dev.abs() <= 0.05 + 1e-12);
        }
        // Reproducible from the seed.
        assert_eq!(
            t,
            Terrain::generate(&TerrainConfig::Field(c.clone())).unwrap()
        );
        let other = field(FieldConfig { seed: 5, ..c }).0;
        assert_ne!(samples(&other).2, heights);
    }

    #[test]
    fn obstacles_are_seeded_blocks_around_a_flat_platform() {
        let c = FieldConfig {
            border: 4.0,
            ..FieldConfig::single(TileKind::Obstacles, 1.0)
        };
        let (t, l) = field(c.clone());
        let (n, h, heights) = samples(&t);
        let (mut up, mut down) = (0, 0);
        for iy in 0..n {
            for ix in 0..n {
                let (x, y) = (-20.0 + ix as f64 * h, -20.0 + iy as f64 * h);
                let z = heights[iy * n + ix];
                assert!(z == 0.0 || (z.abs() - 0.25).abs() < 1e-15, "{z}");
                up += usize::from(z > 0.0);
                down += usize::from(z < 0.0);
                match l.tile_at(x, y) {
                    None => assert_eq!(z, 0.0),
                    Some((r, col)) => {
                        let [cx, cy] = l.tile_center(r, col);
                        if (x - cx).abs().max((y - cy).abs()) <= 1.0 - 1e-9 {
                            assert_eq!(z, 0.0, "platform");
                        }
                    }
                }
            }
        }
        // 16 tiles of 20 blocks of 0.4-2 m: a good part of the ground, raised and sunk.
        assert!(up > n * n / 20 && down > n * n / 20, "{up} {down}");
        for r in 0..4 {
            for col in 0..4 {
                let [cx, cy] = l.tile_center(r, col);
                assert_eq!(t.height(cx + 0.3, cy - 0.2), 0.0);
            }
        }
        assert_eq!(
            t,
            Terrain::generate(&TerrainConfig::Field(c.clone())).unwrap()
        );
        let other = field(FieldConfig { seed: 1, ..c }).0;
        assert_ne!(samples(&other).2, heights);
    }

    #[test]
    fn field_reads_from_toml_with_its_defaults() {
        let c: TerrainConfig = toml::from_str("kind = \"field\"\nrows = 2\n").unwrap();
        let want = FieldConfig {
            rows: 2,
            ..FieldConfig::default()
        };
        assert_eq!(c, TerrainConfig::Field(want));
        assert!(toml::from_str::<TerrainConfig>("kind = \"field\"\nrowz = 2\n").is_err());
        let all = TerrainConfig::Field(FieldConfig::default());
        let text = toml::to_string(&all).unwrap();
        assert_eq!(toml::from_str::<TerrainConfig>(&text).unwrap(), all);
    }

    #[test]
    fn bad_field_configs_name_the_field() {
        let bad = |edit: &dyn Fn(&mut FieldConfig), field: &str| {
            let mut c = FieldConfig::default();
            edit(&mut c);
            let e = Terrain::generate(&TerrainConfig::Field(c)).unwrap_err();
            assert_eq!(e.field, field, "{e}");
            let prefix = format!("terrain.{field}: expected");
            assert!(e.to_string().starts_with(&prefix), "{e}");
        };
        bad(&|c| c.rows = 0, "rows");
        bad(&|c| c.cols = 0, "cols");
        bad(&|c| c.resolution = 0.0, "resolution");
        bad(&|c| c.resolution = f64::NAN, "resolution");
        bad(&|c| c.resolution = 0.2, "resolution"); // coarser than half a step
        bad(
            &|c| {
                c.rows = 1000;
                c.cols = 1000;
            },
            "resolution",
        ); // 80,081 samples per side
        bad(&|c| c.difficulty = [0.8, 0.2], "difficulty");
        bad(&|c| c.difficulty = [0.0, 1.5], "difficulty");
        bad(&|c| c.difficulty = [-0.1, 0.5], "difficulty");
        bad(&|c| c.difficulty = [f64::NAN, 0.5], "difficulty");
        bad(&|c| c.proportions = [0.0; 5], "proportions");
        bad(
            &|c| c.proportions = [0.5, -0.1, 0.2, 0.2, 0.2],
            "proportions",
        );
        bad(&|c| c.proportions[2] = f64::INFINITY, "proportions");
        bad(&|c| c.tile_size = 2.5, "tile_size"); // platform 2 + 2 x 0.31
        bad(&|c| c.platform = -1.0, "platform");
        bad(&|c| c.step_width = 0.0, "step_width");
        bad(&|c| c.border = f64::INFINITY, "border");
        bad(&|c| c.step_height = [0.2, 0.1], "step_height");
        bad(&|c| c.step_height = [-0.1, 0.1], "step_height");
        bad(&|c| c.obstacle_height = [0.0, f64::NAN], "obstacle_height");
        bad(&|c| c.rough_amplitude = -0.1, "rough_amplitude");
        bad(&|c| c.max_slope = 2.0, "max_slope");
        let c = FieldConfig::default();
        assert_eq!(c.difficulty_for_step(0.3).unwrap_err().field, "step_height");
        assert_eq!(c.difficulty_for_slope(-0.1).unwrap_err().field, "max_slope");
        assert_eq!(
            c.difficulty_for_obstacle(0.01).unwrap_err().field,
            "obstacle_height"
        );
        assert_eq!(c.difficulty_for_step(0.23).unwrap(), 1.0);
    }

    #[cfg(not(debug_assertions))]
    #[test]
    fn the_default_field_generates_well_under_a_second() {
        let t0 = std::time::Instant::now();
        let t = Terrain::generate(&TerrainConfig::Field(FieldConfig::default())).unwrap();
        let took = t0.elapsed();
        assert_eq!(samples(&t).2.len(), 881 * 881);
        eprintln!("default field: {took:?}");
        assert!(took.as_secs_f64() < 0.5, "{took:?}");
    }
}
