//! The learned height estimator of the recovery controller (the seed's Table 1, last row but
//! one, and its Algorithm 1): an MLP from proprioception to the base height above the ground,
//! which nothing on the robot measures once it has fallen.
//!
//! Input layout (75 values, the same blocks and noise as the behaviours' observations):
//!
//! | range | content |
//! |---|---|
//! | 0..3 | gravity direction in the base frame `e_g` |
//! | 3..15 | joint positions minus the nominal stance |
//! | 15..27 | joint velocities |
//! | 27..51 | joint position errors `target − q` at t−1 and t−2 |
//! | 51..75 | joint velocities at t−1 and t−2 |
//!
//! Training (Algorithm 1): every control step of the selector's rollouts appends the pair
//! (input, true height) to a replay memory ([`rl::replay::ReplayMemory`], one ring per robot);
//! every iteration samples `K` pairs and takes regression steps on the squared error
//! ([`rl::supervised::Regressor`]). The input normalization follows the sampled inputs during
//! the warm-up and is held afterwards, when the estimate is in the loop.
//!
//! File format (`anymal-height-estimator-1`, safetensors): the MLP's tensors under `mlp.`,
//! `norm.mean` and `norm.var` (F64), metadata `format`, `mlp_config` (JSON), `norm` (JSON
//! `{"eps":..,"clip":..,"count":..}`).

use crate::robot::{NJ, NOMINAL_JOINTS};
use crate::task::RobotState;
use rl::mlp::{Activation, Init, Mlp, MlpConfig};
use rl::normalizer::ObsNormalizer;
use rl::supervised::Regressor;
use rl::tensors::{TensorData, TensorFile};
use std::collections::BTreeMap;
use std::path::Path;

/// Width of the estimator's input.
pub const INPUT_DIM: usize = 75;

/// The `format` of an estimator file.
pub const FORMAT: &str = "anymal-height-estimator-1";

/// Widest layer the one-sample forward pass supports (stack scratch).
const MAX_WIDTH: usize = 512;

/// Why an estimator cannot be built, read or written.
#[derive(Debug, thiserror::Error)]
pub enum EstimatorError {
    /// A network or file error from the rl crate (it names the file).
    #[error(transparent)]
    Rl(#[from] rl::RlError),
    /// The file is not an estimator of this layout.
    #[error("height estimator {path}: {detail}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        detail: String,
    },
}

#[derive(serde::Serialize, serde::Deserialize)]
struct NormMeta {
    eps: f64,
    clip: f32,
    count: f64,
}

/// Writes the estimator's input for robot `r` into `out` (75 values), with uniform noise of
/// the observation amplitudes when `noise` is given.
pub fn write_input(
    r: &mut RobotState,
    noise: Option<&crate::config::NoiseConfig>,
    out: &mut [f32],
) {
    let amp = |a: f64| noise.map_or(0.0, |n| if n.enabled { a } else { 0.0 });
    let (g, jp, jv) = noise.map_or((0.0, 0.0, 0.0), |n| {
        (amp(n.gravity), amp(n.joint_pos), amp(n.joint_vel))
    });
    let mut k = 0;
    let kin = r.sim.kin;
    for i in 0..3 {
        let x = kin.gravity_base[i] + r.noise(g);
        out[k] = x as f32;
        k += 1;
    }
    for j in 0..NJ {
        let x = r.sim.q[7 + j] - NOMINAL_JOINTS[j] + r.noise(jp);
        out[k] = x as f32;
        k += 1;
    }
    for j in 0..NJ {
        let x = r.sim.v[6 + j] + r.noise(jv);
        out[k] = x as f32;
        k += 1;
    }
    let p = r.proprio;
    for h in 0..2 {
        for j in 0..NJ {
            out[k] = p.hist_err[h][j] as f32;
            k += 1;
        }
    }
    for h in 0..2 {
        for j in 0..NJ {
            out[k] = p.hist_vel[h][j] as f32;
            k += 1;
        }
    }
    debug_assert_eq!(k, INPUT_DIM);
}

/// The height estimator: network, input normalization and its optimizer.
#[derive(Clone, Debug)]
pub struct HeightEstimator {
    /// The network under regression (with its Adam state).
    pub regressor: Regressor,
    /// Input normalization.
    pub norm: ObsNormalizer,
    /// Regression steps taken.
    pub steps: u64,
    /// Mean squared error of the last batch before its step (m²); NaN before the first.
    pub last_loss: f64,
}

impl HeightEstimator {
    /// A fresh estimator with hidden widths `hidden` (ELU), learning rate `lr`, initialized
    /// from `seed`.
    pub fn new(hidden: &[usize], lr: f64, seed: u64) -> Result<Self, EstimatorError> {
        use rand::SeedableRng;
        let cfg = MlpConfig::new(INPUT_DIM, hidden, 1, Activation::Elu);
        if cfg.sizes().iter().any(|&w| w > MAX_WIDTH) {
            return Err(EstimatorError::Format {
                path: "selector.estimator.hidden".into(),
                detail: format!("layers are at most {MAX_WIDTH} wide, got {hidden:?}"),
            });
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mlp = Mlp::new(&cfg, Init::default(), &mut rng)?;
        Ok(Self {
            regressor: Regressor::new(mlp, lr),
            norm: ObsNormalizer::new(INPUT_DIM, true, 5.0),
            steps: 0,
            last_loss: f64::NAN,
        })
    }

    /// The estimated height (m) for one input (allocation-free).
    pub fn estimate(&self, input: &[f32]) -> f64 {
        let mut x = [0.0f32; INPUT_DIM];
        self.norm.normalize_into(&input[..INPUT_DIM], &mut x);
        let (mut a, mut b) = ([0.0f32; MAX_WIDTH], [0.0f32; MAX_WIDTH]);
        match self.regressor.mlp.forward_one(&x, &mut a, &mut b) {
            Ok(y) => f64::from(y[0]),
            Err(_) => f64::NAN,
        }
    }

    /// One iteration's training on `inputs` (raw, sample-major) and true `heights`, in
    /// minibatches of `minibatch`; `update_norm` first adds the inputs to the normalization.
    /// Returns the mean of the batches' errors before their steps.
    pub fn train(
        &mut self,
        inputs: &mut [f32],
        heights: &[f32],
        minibatch: usize,
        update_norm: bool,
    ) -> Result<f64, EstimatorError> {
        if update_norm {
            let enabled = self.norm.enabled;
            self.norm.enabled = true;
            self.norm.update(inputs);
            self.norm.enabled = enabled;
        }
        self.norm.normalize(inputs);
        let n = heights.len();
        let mb = minibatch.clamp(1, n.max(1));
        let (mut sum, mut batches) = (0.0, 0);
        for start in (0..n).step_by(mb) {
            let end = (start + mb).min(n);
            sum += self.regressor.step(
                &inputs[start * INPUT_DIM..end * INPUT_DIM],
                &heights[start..end],
            )?;
            batches += 1;
            self.steps += 1;
        }
        self.last_loss = if batches > 0 {
            sum / batches as f64
        } else {
            f64::NAN
        };
        Ok(self.last_loss)
    }

    /// The tensors and metadata of the file format (see the module documentation).
    pub fn to_tensors(&self) -> (BTreeMap<String, TensorData>, BTreeMap<String, String>) {
        let mut tensors = BTreeMap::new();
        let mut meta = BTreeMap::new();
        let mlp = &self.regressor.mlp;
        mlp.insert_tensors("mlp.", &mut tensors);
        let var: Vec<f64> = (0..INPUT_DIM).map(|i| self.norm.stats.var(i)).collect();
        tensors.insert(
            "norm.mean".into(),
            TensorData::from_f64(&self.norm.stats.mean),
        );
        tensors.insert("norm.var".into(), TensorData::from_f64(&var));
        meta.insert("format".into(), FORMAT.into());
        meta.insert(
            "mlp_config".into(),
            serde_json::to_string(mlp.config()).expect("serializable"),
        );
        meta.insert(
            "norm".into(),
            serde_json::to_string(&NormMeta {
                eps: self.norm.eps,
                clip: self.norm.clip,
                count: self.norm.stats.count,
            })
            .expect("serializable"),
        );
        (tensors, meta)
    }

    /// Writes the estimator file atomically.
    pub fn save(&self, path: &Path) -> Result<(), EstimatorError> {
        let (tensors, meta) = self.to_tensors();
        rl::tensors::write_atomic(path, &tensors, &meta)?;
        Ok(())
    }

    /// Reads an estimator file (for inference; the optimizer starts fresh at `lr` 1e-3).
    pub fn load(path: &Path) -> Result<Self, EstimatorError> {
        let file = TensorFile::read(path)?;
        Self::from_file(&file)
    }

    /// [`Self::load`] from the bytes of a file (`path` names it in errors).
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self, EstimatorError> {
        let file = TensorFile::from_bytes(path, bytes)?;
        Self::from_file(&file)
    }

    fn from_file(file: &TensorFile) -> Result<Self, EstimatorError> {
        let path = file.path().display().to_string();
        let bad = |detail: String| EstimatorError::Format {
            path: path.clone(),
            detail,
        };
        let format = file.meta("format")?;
        if format != FORMAT {
            return Err(bad(format!("format `{format}`, expected `{FORMAT}`")));
        }
        let cfg: MlpConfig = file.meta_json("mlp_config")?;
        if cfg.input != INPUT_DIM || cfg.output != 1 {
            return Err(bad(format!(
                "mlp_config maps {} inputs to {}, expected {INPUT_DIM} to 1",
                cfg.input, cfg.output
            )));
        }
        if cfg.sizes().iter().any(|&w| w > MAX_WIDTH) {
            return Err(bad(format!("layers wider than {MAX_WIDTH}")));
        }
        let mlp = Mlp::from_tensor_file(file, "mlp.", &cfg)?;
        let meta: NormMeta = file.meta_json("norm")?;
        if !(meta.count.is_finite() && meta.count >= 0.0 && meta.eps.is_finite() && meta.eps >= 0.0)
            || meta.clip.is_nan()
            || meta.clip <= 0.0
        {
            return Err(bad(
                "metadata `norm`: count and eps must be finite and non-negative, clip positive"
                    .into(),
            ));
        }
        let mean = file.values::<f64>("norm.mean", &[INPUT_DIM])?;
        let var = file.non_negative_values::<f64>("norm.var", &[INPUT_DIM])?;
        let mut norm = ObsNormalizer::new(INPUT_DIM, true, meta.clip);
        norm.eps = meta.eps;
        norm.stats = rl::normalizer::RunningMeanStd {
            count: meta.count,
            m2: var.iter().map(|v| v * meta.count).collect(),
            mean,
        };
        norm.refresh();
        Ok(Self {
            regressor: Regressor::new(mlp, 1e-3),
            norm,
            steps: 0,
            last_loss: f64::NAN,
        })
    }
}
