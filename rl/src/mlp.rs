//! A multilayer perceptron on `faer` GEMM: batched forward, backward, initialization and
//! safetensors files. Written here (not taken from a deep-learning crate) because the PPO update
//! is the training loop's hot path; see `docs/rl.md` for the measurements behind that choice.
//!
//! # Layouts
//! - A batch of `b` vectors of width `n` is a slice of `n * b` values, **sample-major**: sample
//!   `j` occupies `[j * n, (j + 1) * n)`. In `faer` terms it is a column-major `n x b` matrix
//!   (one column per sample), so a batch of observations from a vectorized environment is used
//!   as is.
//! - Layer `l` has a weight of shape `[out, in]`, stored row-major (PyTorch's `nn.Linear`
//!   layout, also what is written to safetensors), and a bias of shape `[out]`.
//! - All parameters live in one flat vector, layer by layer, weight then bias; gradients use
//!   the same layout, so an optimizer (see [`crate::adam`]) works on plain slices.
//!
//! # Example: supervised regression
//! ```
//! use rl::mlp::{Activation, Init, Mlp, MlpConfig};
//! use rl::adam::{Adam, AdamConfig};
//! use rand::SeedableRng;
//!
//! let config = MlpConfig::new(2, &[16, 16], 1, Activation::Softsign);
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! let mut net: Mlp<f32> = Mlp::new(&config, Init::default(), &mut rng).unwrap();
//! let mut ws = net.workspace(64);
//! let mut grads = vec![0.0f32; net.num_params()];
//! let mut adam = Adam::new(net.num_params(), AdamConfig { lr: 3e-3, ..AdamConfig::default() });
//! // Inputs: 64 samples of 2 values, sample-major; target y = x0 * x1.
//! let x: Vec<f32> = (0..128).map(|i| ((i * 7919) % 200) as f32 / 100.0 - 1.0).collect();
//! let y: Vec<f32> = x.chunks(2).map(|s| s[0] * s[1]).collect();
//! let mut grad_out = vec![0.0f32; 64];
//! for _ in 0..200 {
//!     let out = net.forward(&mut ws, &x).unwrap();
//!     for j in 0..64 {
//!         grad_out[j] = 2.0 * (out[j] - y[j]) / 64.0; // d(mean squared error)/d(out)
//!     }
//!     net.backward(&mut ws, &grad_out, &mut grads, None).unwrap();
//!     adam.step(net.params_mut(), &grads);
//! }
//! ```

use crate::error::{Result, RlError};
use crate::scalar::Scalar;
use crate::tensors::{TensorData, TensorFile};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Elementwise activation applied after a layer's affine map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// `x`.
    Identity,
    /// `x` for `x > 0`, `exp(x) - 1` otherwise (alpha = 1).
    Elu,
    /// `tanh(x)`.
    Tanh,
    /// `x` for `x > 0`, `0.01 x` otherwise.
    LeakyRelu,
    /// `x / (1 + |x|)`.
    Softsign,
}

impl Activation {
    /// Every activation.
    pub const ALL: [Activation; 5] = [
        Activation::Identity,
        Activation::Elu,
        Activation::Tanh,
        Activation::LeakyRelu,
        Activation::Softsign,
    ];

    /// Reference (accurate, scalar) value in `f64`.
    pub fn eval_f64(self, x: f64) -> f64 {
        match self {
            Activation::Identity => x,
            Activation::Elu => {
                if x > 0.0 {
                    x
                } else {
                    x.exp_m1()
                }
            }
            Activation::Tanh => x.tanh(),
            Activation::LeakyRelu => {
                if x > 0.0 {
                    x
                } else {
                    crate::scalar::LEAKY_SLOPE * x
                }
            }
            Activation::Softsign => x / (1.0 + x.abs()),
        }
    }

    /// Gain recommended for orthogonal initialization before this activation (PyTorch's
    /// `calculate_gain`: 5/3 for tanh, sqrt(2/(1+0.01^2)) for LeakyReLU, 1 otherwise; ELU uses
    /// sqrt(2) as rsl_rl/raisimGymTorch-style networks do).
    pub fn init_gain(self) -> f64 {
        match self {
            Activation::Identity | Activation::Softsign => 1.0,
            Activation::Elu => std::f64::consts::SQRT_2,
            Activation::Tanh => 5.0 / 3.0,
            Activation::LeakyRelu => (2.0 / (1.0 + 0.01f64 * 0.01)).sqrt(),
        }
    }
}

/// Shape and activations of a multilayer perceptron.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MlpConfig {
    /// Input width.
    pub input: usize,
    /// Hidden layer widths, first to last.
    pub hidden: Vec<usize>,
    /// Output width.
    pub output: usize,
    /// Activation after every hidden layer.
    pub activation: Activation,
    /// Activation after the output layer (usually [`Activation::Identity`]).
    pub output_activation: Activation,
}

impl MlpConfig {
    /// A configuration with an identity output activation.
    pub fn new(input: usize, hidden: &[usize], output: usize, activation: Activation) -> Self {
        MlpConfig {
            input,
            hidden: hidden.to_vec(),
            output,
            activation,
            output_activation: Activation::Identity,
        }
    }

    /// Layer widths `[input, hidden..., output]`.
    pub fn sizes(&self) -> Vec<usize> {
        let mut s = Vec::with_capacity(self.hidden.len() + 2);
        s.push(self.input);
        s.extend_from_slice(&self.hidden);
        s.push(self.output);
        s
    }

    fn validate(&self) -> Result<()> {
        if self.input == 0 {
            return Err(RlError::config("input", "must be at least 1"));
        }
        if self.output == 0 {
            return Err(RlError::config("output", "must be at least 1"));
        }
        if let Some(i) = self.hidden.iter().position(|&h| h == 0) {
            return Err(RlError::config(
                format!("hidden[{i}]"),
                "layer widths must be at least 1",
            ));
        }
        Ok(())
    }
}

/// Weight initialization. Biases start at zero except for [`Init::Uniform`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Init {
    /// Orthogonal weights (Saxe et al.) scaled by `hidden_gain` for hidden layers and
    /// `output_gain` for the output layer (e.g. 0.01 for a policy's mean, 1 for a value).
    Orthogonal {
        /// Gain of hidden layers (`sqrt(2)` is common for ELU/ReLU).
        hidden_gain: f64,
        /// Gain of the output layer.
        output_gain: f64,
    },
    /// Gaussian weights with standard deviation `gain / sqrt(fan_in)`.
    ScaledNormal {
        /// Gain of hidden layers.
        hidden_gain: f64,
        /// Gain of the output layer.
        output_gain: f64,
    },
    /// PyTorch's `nn.Linear` default: weights and biases uniform in `±1/sqrt(fan_in)`.
    Uniform,
}

impl Default for Init {
    fn default() -> Self {
        Init::Orthogonal {
            hidden_gain: std::f64::consts::SQRT_2,
            output_gain: 1.0,
        }
    }
}

/// A random `rows x cols` matrix with orthonormal columns (rows >= cols) or rows, returned
/// row-major, from the QR factorization of a Gaussian matrix with the signs of `R`'s diagonal
/// folded in (so the distribution is uniform over orthogonal matrices).
fn orthogonal(rows: usize, cols: usize, rng: &mut (impl Rng + ?Sized)) -> Vec<f64> {
    let (m, n) = if rows >= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    let a = faer::Mat::<f64>::from_fn(m, n, |_, _| StandardNormal.sample(rng));
    let qr = a.qr();
    let q = qr.compute_thin_Q();
    let r = qr.thin_R();
    let mut out = vec![0.0; rows * cols];
    for i in 0..m {
        for j in 0..n {
            let s = if r[(j, j)] < 0.0 { -1.0 } else { 1.0 };
            let v = q[(i, j)] * s;
            if rows >= cols {
                out[i * cols + j] = v;
            } else {
                out[j * cols + i] = v;
            }
        }
    }
    out
}

/// A multilayer perceptron; see the [module documentation](self) for layouts and an example.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp<T: Scalar = f32> {
    config: MlpConfig,
    sizes: Vec<usize>,
    acts: Vec<Activation>,
    /// `(weight offset, bias offset)` of each layer in `params`.
    offsets: Vec<(usize, usize)>,
    params: Vec<T>,
}

impl<T: Scalar> Mlp<T> {
    /// A network with all parameters zero.
    pub fn zeros(config: &MlpConfig) -> Result<Self> {
        config.validate()?;
        let sizes = config.sizes();
        let n_layers = sizes.len() - 1;
        let mut offsets = Vec::with_capacity(n_layers);
        let mut acts = Vec::with_capacity(n_layers);
        let mut n = 0;
        for l in 0..n_layers {
            let w = n;
            n += sizes[l] * sizes[l + 1];
            offsets.push((w, n));
            n += sizes[l + 1];
            acts.push(if l + 1 == n_layers {
                config.output_activation
            } else {
                config.activation
            });
        }
        Ok(Mlp {
            config: config.clone(),
            sizes,
            acts,
            offsets,
            params: vec![T::of(0.0); n],
        })
    }

    /// A network initialized with `init` from `rng` (reproducible for a seeded rng).
    pub fn new(config: &MlpConfig, init: Init, rng: &mut (impl Rng + ?Sized)) -> Result<Self> {
        let mut net = Self::zeros(config)?;
        let n_layers = net.num_layers();
        for l in 0..n_layers {
            let (fan_in, fan_out) = (net.sizes[l], net.sizes[l + 1]);
            let last = l + 1 == n_layers;
            let (w, b) = net.offsets[l];
            match init {
                Init::Orthogonal {
                    hidden_gain,
                    output_gain,
                } => {
                    let g = if last { output_gain } else { hidden_gain };
                    let q = orthogonal(fan_out, fan_in, rng);
                    for (p, v) in net.params[w..b].iter_mut().zip(q) {
                        *p = T::of(g * v);
                    }
                }
                Init::ScaledNormal {
                    hidden_gain,
                    output_gain,
                } => {
                    let g = if last { output_gain } else { hidden_gain } / (fan_in as f64).sqrt();
                    for p in &mut net.params[w..b] {
                        let z: f64 = StandardNormal.sample(rng);
                        *p = T::of(g * z);
                    }
                }
                Init::Uniform => {
                    let bound = 1.0 / (fan_in as f64).sqrt();
                    for p in &mut net.params[w..b + fan_out] {
                        let u: f64 = rng.random::<f64>();
                        *p = T::of(bound * (2.0 * u - 1.0));
                    }
                }
            }
        }
        Ok(net)
    }

    /// The configuration.
    pub fn config(&self) -> &MlpConfig {
        &self.config
    }
    /// Input width.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }
    /// Output width.
    pub fn output_dim(&self) -> usize {
        *self.sizes.last().expect("at least two sizes")
    }
    /// Number of affine layers (hidden layers + 1).
    pub fn num_layers(&self) -> usize {
        self.sizes.len() - 1
    }
    /// Total number of parameters (length of [`Self::params`] and of gradient vectors).
    pub fn num_params(&self) -> usize {
        self.params.len()
    }
    /// All parameters, flat (see the module documentation for the layout).
    pub fn params(&self) -> &[T] {
        &self.params
    }
    /// All parameters, mutable (an optimizer writes here).
    pub fn params_mut(&mut self) -> &mut [T] {
        &mut self.params
    }
    /// Rank 0's parameters copied to every rank of a data-parallel run.
    pub fn broadcast(&mut self, comm: &dyn crate::comm::Communicator) {
        if comm.size() == 1 {
            return;
        }
        let mut buf: Vec<f64> = self.params.iter().map(|x| x.f64()).collect();
        comm.broadcast(&mut buf);
        for (p, x) in self.params.iter_mut().zip(&buf) {
            *p = T::of(*x);
        }
    }
    /// Range of layer `l`'s weight (row-major `[out, in]`) within the flat parameters.
    pub fn weight_range(&self, l: usize) -> std::ops::Range<usize> {
        let (w, b) = self.offsets[l];
        w..b
    }
    /// Range of layer `l`'s bias within the flat parameters.
    pub fn bias_range(&self, l: usize) -> std::ops::Range<usize> {
        let (_, b) = self.offsets[l];
        b..b + self.sizes[l + 1]
    }

    /// A workspace for batches of up to `max_batch` samples (it grows if a larger batch comes).
    pub fn workspace(&self, max_batch: usize) -> MlpWorkspace<T> {
        let mut ws = MlpWorkspace {
            sizes: Vec::new(),
            capacity: 0,
            batch: 0,
            threads: 1,
            input: Vec::new(),
            ys: Vec::new(),
            ds: Vec::new(),
            ones: Vec::new(),
        };
        ws.ensure(&self.sizes, max_batch.max(1));
        ws
    }

    /// Forward pass on a sample-major batch (`input.len()` must be a multiple of
    /// [`Self::input_dim`]). Returns the sample-major outputs (`output_dim * batch` values),
    /// which stay in the workspace for [`Self::backward`].
    pub fn forward<'w>(&self, ws: &'w mut MlpWorkspace<T>, input: &[T]) -> Result<&'w [T]> {
        let n_in = self.input_dim();
        if input.len() % n_in != 0 {
            return Err(RlError::Size {
                what: "input (a multiple of the input width)",
                expected: input.len().div_ceil(n_in) * n_in,
                found: input.len(),
            });
        }
        let b = input.len() / n_in;
        ws.ensure(&self.sizes, b);
        ws.batch = b;
        ws.input[..input.len()].copy_from_slice(input);
        let par = ws.par();
        let threads = ws.threads;
        for l in 0..self.num_layers() {
            let (n_i, n_o) = (self.sizes[l], self.sizes[l + 1]);
            let (w, bo) = self.offsets[l];
            let (before, rest) = ws.ys.split_at_mut(l);
            let x: &[T] = if l == 0 {
                &ws.input[..n_i * b]
            } else {
                &before[l - 1][..n_i * b]
            };
            let y = &mut rest[0][..n_o * b];
            let wt = MatRef::from_column_major_slice(&self.params[w..bo], n_i, n_o);
            matmul(
                MatMut::from_column_major_slice_mut(y, n_o, b),
                Accum::Replace,
                wt.transpose(),
                MatRef::from_column_major_slice(x, n_i, b),
                T::of(1.0),
                par,
            );
            let bias = &self.params[bo..bo + n_o];
            let act = self.acts[l];
            if threads > 1 && y.len() >= PAR_MIN {
                let chunk = n_o * b.div_ceil(threads * 4).max(1);
                y.par_chunks_mut(chunk)
                    .for_each(|c| T::bias_act_forward(act, c, bias));
            } else {
                T::bias_act_forward(act, y, bias);
            }
        }
        let n_out = self.output_dim();
        Ok(&ws.ys[self.num_layers() - 1][..n_out * b])
    }

    /// Forward pass of one sample into caller-owned scratch (no allocation, no workspace):
    /// `a` and `b` must each hold at least the widest layer. Returns the output, which lives
    /// in `a` or `b`. The same arithmetic as [`Self::forward`] up to the summation order, for
    /// the many small networks evaluated one robot at a time inside a parallel step (the
    /// frozen behaviours of the recovery controller), where a shared workspace cannot be used.
    pub fn forward_one<'s>(&self, input: &[T], a: &'s mut [T], b: &'s mut [T]) -> Result<&'s [T]> {
        let widest = self.sizes.iter().copied().max().unwrap_or(0);
        if input.len() != self.input_dim() || a.len() < widest || b.len() < widest {
            return Err(RlError::Size {
                what: "forward_one (input of the input width, scratch of the widest layer)",
                expected: self.input_dim(),
                found: input.len(),
            });
        }
        a[..input.len()].copy_from_slice(input);
        let (mut x, mut y) = (a, b);
        for l in 0..self.num_layers() {
            let (n_i, n_o) = (self.sizes[l], self.sizes[l + 1]);
            let (w, bo) = self.offsets[l];
            // Weights are column-major `n_i x n_o`: output `o`'s weights are contiguous.
            for o in 0..n_o {
                let row = &self.params[w + o * n_i..w + (o + 1) * n_i];
                let mut acc = T::of(0.0);
                for (wi, xi) in row.iter().zip(&x[..n_i]) {
                    acc += *wi * *xi;
                }
                y[o] = acc;
            }
            T::bias_act_forward(self.acts[l], &mut y[..n_o], &self.params[bo..bo + n_o]);
            std::mem::swap(&mut x, &mut y);
        }
        Ok(&x[..self.output_dim()])
    }

    /// Backward pass for the batch of the last [`Self::forward`] on `ws`.
    ///
    /// `grad_output` is dL/d(output), sample-major (`output_dim * batch`); include any
    /// `1/batch` of a mean loss in it. Writes dL/d(params) into `grads` (overwriting; length
    /// [`Self::num_params`]) and, if given, dL/d(input) into `grad_input`
    /// (`input_dim * batch`).
    pub fn backward(
        &self,
        ws: &mut MlpWorkspace<T>,
        grad_output: &[T],
        grads: &mut [T],
        grad_input: Option<&mut [T]>,
    ) -> Result<()> {
        let b = ws.batch;
        let n_layers = self.num_layers();
        if ws.sizes != self.sizes || b == 0 {
            return Err(RlError::config(
                "workspace",
                "backward needs a forward pass of this network on the same workspace first",
            ));
        }
        let n_out = self.output_dim();
        if grad_output.len() != n_out * b {
            return Err(RlError::Size {
                what: "grad_output",
                expected: n_out * b,
                found: grad_output.len(),
            });
        }
        if grads.len() != self.num_params() {
            return Err(RlError::Size {
                what: "grads",
                expected: self.num_params(),
                found: grads.len(),
            });
        }
        if let Some(gi) = &grad_input {
            if gi.len() != self.input_dim() * b {
                return Err(RlError::Size {
                    what: "grad_input",
                    expected: self.input_dim() * b,
                    found: gi.len(),
                });
            }
        }
        let par = ws.par();
        let threads = ws.threads;
        ws.ds[n_layers - 1][..n_out * b].copy_from_slice(grad_output);
        let mut grad_input = grad_input;
        for l in (0..n_layers).rev() {
            let (n_i, n_o) = (self.sizes[l], self.sizes[l + 1]);
            let (w, bo) = self.offsets[l];
            let (ds_lo, ds_hi) = ws.ds.split_at_mut(l);
            let d = &mut ds_hi[0][..n_o * b];
            let y = &ws.ys[l][..n_o * b];
            let act = self.acts[l];
            if threads > 1 && d.len() >= PAR_MIN {
                let chunk = n_o * b.div_ceil(threads * 4).max(1);
                d.par_chunks_mut(chunk)
                    .zip(y.par_chunks(chunk))
                    .for_each(|(dc, yc)| T::act_backward(act, yc, dc));
            } else {
                T::act_backward(act, y, d);
            }
            let x: &[T] = if l == 0 {
                &ws.input[..n_i * b]
            } else {
                &ws.ys[l - 1][..n_i * b]
            };
            let d = &ds_hi[0][..n_o * b];
            let d_mat = MatRef::from_column_major_slice(d, n_o, b);
            let (gw, gb) = grads[w..bo + n_o].split_at_mut(bo - w);
            // dW^T (in x out) = X (in x b) * D^T (b x out): the row-major [out, in] gradient.
            matmul(
                MatMut::from_column_major_slice_mut(gw, n_i, n_o),
                Accum::Replace,
                MatRef::from_column_major_slice(x, n_i, b),
                d_mat.transpose(),
                T::of(1.0),
                par,
            );
            // db = D * 1.
            matmul(
                MatMut::from_column_major_slice_mut(gb, n_o, 1),
                Accum::Replace,
                d_mat,
                MatRef::from_column_major_slice(&ws.ones[..b], b, 1),
                T::of(1.0),
                par,
            );
            let wt = MatRef::from_column_major_slice(&self.params[w..bo], n_i, n_o);
            let dst: Option<&mut [T]> = if l > 0 {
                Some(&mut ds_lo[l - 1][..n_i * b])
            } else {
                grad_input.as_deref_mut()
            };
            if let Some(dst) = dst {
                // dX (in x b) = W^T (in x out) * D (out x b).
                matmul(
                    MatMut::from_column_major_slice_mut(dst, n_i, b),
                    Accum::Replace,
                    wt,
                    d_mat,
                    T::of(1.0),
                    par,
                );
            }
        }
        Ok(())
    }

    /// Adds this network's tensors to `out` as `{prefix}layers.{l}.weight` (`[out, in]`) and
    /// `{prefix}layers.{l}.bias` (`[out]`).
    pub fn insert_tensors(&self, prefix: &str, out: &mut BTreeMap<String, TensorData>) {
        for l in 0..self.num_layers() {
            let (n_i, n_o) = (self.sizes[l], self.sizes[l + 1]);
            out.insert(
                format!("{prefix}layers.{l}.weight"),
                TensorData::from_values(&self.params[self.weight_range(l)], &[n_o, n_i]),
            );
            out.insert(
                format!("{prefix}layers.{l}.bias"),
                TensorData::from_values(&self.params[self.bias_range(l)], &[n_o]),
            );
        }
    }

    /// Reads a network of the given configuration from `file` (tensors named as by
    /// [`Self::insert_tensors`]); shapes are checked against the configuration.
    pub fn from_tensor_file(file: &TensorFile, prefix: &str, config: &MlpConfig) -> Result<Self> {
        let mut net = Self::zeros(config)?;
        for l in 0..net.num_layers() {
            let (n_i, n_o) = (net.sizes[l], net.sizes[l + 1]);
            let w = file.values::<T>(&format!("{prefix}layers.{l}.weight"), &[n_o, n_i])?;
            let r = net.weight_range(l);
            net.params[r].copy_from_slice(&w);
            let bias = file.values::<T>(&format!("{prefix}layers.{l}.bias"), &[n_o])?;
            let r = net.bias_range(l);
            net.params[r].copy_from_slice(&bias);
        }
        Ok(net)
    }

    /// Saves the network to a safetensors file (atomically), with its configuration as JSON in
    /// the metadata field `mlp_config`.
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut tensors = BTreeMap::new();
        self.insert_tensors("", &mut tensors);
        let mut meta = BTreeMap::new();
        meta.insert(
            "mlp_config".to_string(),
            serde_json::to_string(&self.config).expect("config serializes"),
        );
        crate::tensors::write_atomic(path, &tensors, &meta)
    }

    /// Loads a network saved by [`Self::save`] (F32 or F64 tensors, converted to `T`).
    pub fn load(path: &Path) -> Result<Self> {
        let file = TensorFile::read(path)?;
        let config: MlpConfig = file.meta_json("mlp_config")?;
        config.validate().map_err(|e| {
            RlError::metadata(path, "mlp_config", format!("invalid configuration: {e}"))
        })?;
        Self::from_tensor_file(&file, "", &config)
    }

    /// The same network in another scalar type.
    pub fn cast<U: Scalar>(&self) -> Mlp<U> {
        Mlp {
            config: self.config.clone(),
            sizes: self.sizes.clone(),
            acts: self.acts.clone(),
            offsets: self.offsets.clone(),
            params: self.params.iter().map(|p| U::of(p.f64())).collect(),
        }
    }
}

/// Below this many elements, elementwise kernels run on the calling thread.
const PAR_MIN: usize = 1 << 15;

/// Preallocated buffers for [`Mlp::forward`] and [`Mlp::backward`]: the layer outputs of the
/// last forward pass (kept for backward) and the backward deltas. One workspace per thread of
/// use; after it has seen its largest batch, forward and backward allocate nothing.
#[derive(Clone, Debug)]
pub struct MlpWorkspace<T: Scalar = f32> {
    sizes: Vec<usize>,
    capacity: usize,
    batch: usize,
    threads: usize,
    input: Vec<T>,
    ys: Vec<Vec<T>>,
    ds: Vec<Vec<T>>,
    ones: Vec<T>,
}

impl<T: Scalar> MlpWorkspace<T> {
    fn ensure(&mut self, sizes: &[usize], batch: usize) {
        if self.sizes == sizes && self.capacity >= batch {
            return;
        }
        let cap = batch.max(if self.sizes == sizes {
            self.capacity
        } else {
            0
        });
        self.sizes = sizes.to_vec();
        self.capacity = cap;
        self.input = vec![T::of(0.0); sizes[0] * cap];
        self.ys = sizes[1..]
            .iter()
            .map(|&n| vec![T::of(0.0); n * cap])
            .collect();
        self.ds = sizes[1..]
            .iter()
            .map(|&n| vec![T::of(0.0); n * cap])
            .collect();
        self.ones = vec![T::of(1.0); cap];
    }

    /// Sets how many threads the GEMMs and elementwise kernels use (1 = the calling thread
    /// only; more use the global rayon pool). Results are deterministic for a given count.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// The thread count.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Batch size of the last forward pass.
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// Largest batch the buffers hold without reallocating.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    fn par(&self) -> Par {
        if self.threads > 1 {
            Par::rayon(self.threads)
        } else {
            Par::Seq
        }
    }
}
