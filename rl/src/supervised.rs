//! Supervised regression of an [`Mlp`]: minibatch Adam on the mean squared error.
//!
//! Used to clone a teacher's actions into a policy's actor before PPO (behaviour cloning) and
//! usable for any regression from the same networks. Written here (a few lines over the MLP's
//! own backward pass and [`Adam`]) so the fitted network is exactly the one PPO goes on with.
//!
//! The loss over `n` samples of `m` outputs is `L = 1/(n m) Σ (y − t)²`, its gradient with
//! respect to an output `2 (y − t) / (b m)` for a minibatch of `b` samples.

use crate::adam::{Adam, AdamConfig};
use crate::mlp::Mlp;
use crate::{Result, RlError};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// How [`fit_mse`] trains.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitConfig {
    /// Passes over the data.
    pub epochs: usize,
    /// Samples per gradient step.
    pub minibatch: usize,
    /// Adam's learning rate.
    pub lr: f64,
    /// Seed of the minibatch shuffles.
    pub seed: u64,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            epochs: 20,
            minibatch: 512,
            lr: 1e-3,
            seed: 0,
        }
    }
}

/// What a fit did: the mean squared error over all the data before and after.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitReport {
    /// Mean squared error before the first step.
    pub initial_loss: f64,
    /// Mean squared error after the last epoch.
    pub final_loss: f64,
    /// Gradient steps taken.
    pub steps: u64,
}

/// Mean squared error of `mlp` on sample-major `inputs` and `targets`.
pub fn mse(mlp: &Mlp<f32>, inputs: &[f32], targets: &[f32]) -> Result<f64> {
    let n = check(mlp, inputs, targets)?;
    let mut ws = mlp.workspace(n.min(4096));
    let (di, dout) = (mlp.input_dim(), mlp.output_dim());
    let mut sum = 0.0;
    for start in (0..n).step_by(4096) {
        let end = (start + 4096).min(n);
        let y = mlp.forward(&mut ws, &inputs[start * di..end * di])?;
        for (a, b) in y.iter().zip(&targets[start * dout..end * dout]) {
            sum += f64::from(a - b).powi(2);
        }
    }
    Ok(sum / (n * dout) as f64)
}

/// Fits `mlp` to map `inputs` to `targets` (sample-major, `input_dim` and `output_dim` values
/// a sample) by minibatch Adam on the mean squared error, reshuffled every epoch. Refuses data
/// of mismatched sizes, no samples, and a loss that stops being finite.
pub fn fit_mse(
    mlp: &mut Mlp<f32>,
    inputs: &[f32],
    targets: &[f32],
    config: &FitConfig,
) -> Result<FitReport> {
    let n = check(mlp, inputs, targets)?;
    if config.minibatch == 0 || config.epochs == 0 || config.lr.is_nan() || config.lr <= 0.0 {
        return Err(RlError::config(
            "fit",
            format!(
                "epochs and minibatch must be positive and lr > 0, got epochs {}, minibatch {}, lr {}",
                config.epochs, config.minibatch, config.lr
            ),
        ));
    }
    let initial_loss = mse(mlp, inputs, targets)?;
    let (di, dout) = (mlp.input_dim(), mlp.output_dim());
    let b_max = config.minibatch.min(n);
    let mut ws = mlp.workspace(b_max);
    let mut adam = Adam::<f32>::new(
        mlp.num_params(),
        AdamConfig {
            lr: config.lr,
            ..AdamConfig::default()
        },
    );
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut order: Vec<usize> = (0..n).collect();
    let mut xb = vec![0.0f32; b_max * di];
    let mut tb = vec![0.0f32; b_max * dout];
    let mut grad_out = vec![0.0f32; b_max * dout];
    let mut grads = vec![0.0f32; mlp.num_params()];
    let mut steps = 0;
    for _ in 0..config.epochs {
        order.shuffle(&mut rng);
        for chunk in order.chunks(b_max) {
            let b = chunk.len();
            for (k, &i) in chunk.iter().enumerate() {
                xb[k * di..(k + 1) * di].copy_from_slice(&inputs[i * di..(i + 1) * di]);
                tb[k * dout..(k + 1) * dout].copy_from_slice(&targets[i * dout..(i + 1) * dout]);
            }
            let y = mlp.forward(&mut ws, &xb[..b * di])?;
            let scale = 2.0 / (b * dout) as f32;
            for ((g, y), t) in grad_out.iter_mut().zip(y).zip(&tb[..b * dout]) {
                *g = scale * (y - t);
            }
            mlp.backward(&mut ws, &grad_out[..b * dout], &mut grads, None)?;
            adam.step(mlp.params_mut(), &grads);
            steps += 1;
        }
    }
    let final_loss = mse(mlp, inputs, targets)?;
    if !final_loss.is_finite() {
        return Err(RlError::config(
            "fit",
            format!(
                "the loss is not finite after {steps} steps (lr {} too large?)",
                config.lr
            ),
        ));
    }
    Ok(FitReport {
        initial_loss,
        final_loss,
        steps,
    })
}

/// An MLP under regression that keeps its optimizer between calls: each
/// [`Regressor::step`] is one Adam step on the mean squared error of a batch. For a regression
/// that goes on beside another loop (the seed's height estimator: a batch from the replay
/// memory every iteration), where [`fit_mse`]'s fresh optimizer and epochs do not fit.
/// Its buffers grow to the largest batch seen and are reused (no allocation per step after
/// that).
#[derive(Clone, Debug)]
pub struct Regressor {
    /// The network being fitted.
    pub mlp: Mlp<f32>,
    /// Its optimizer (Adam's moments carry over from step to step).
    pub adam: Adam<f32>,
    ws: crate::mlp::MlpWorkspace<f32>,
    grad_out: Vec<f32>,
    grads: Vec<f32>,
}

impl Regressor {
    /// A regressor of `mlp` with Adam at learning rate `lr`.
    pub fn new(mlp: Mlp<f32>, lr: f64) -> Self {
        let adam = Adam::new(
            mlp.num_params(),
            AdamConfig {
                lr,
                ..AdamConfig::default()
            },
        );
        let ws = mlp.workspace(1);
        let grads = vec![0.0; mlp.num_params()];
        Regressor {
            mlp,
            adam,
            ws,
            grad_out: Vec::new(),
            grads,
        }
    }

    /// One Adam step on the mean squared error of the sample-major batch; returns that error
    /// before the step. Refuses mismatched sizes and a non-finite loss (the parameters are
    /// then left as they were).
    pub fn step(&mut self, inputs: &[f32], targets: &[f32]) -> Result<f64> {
        let n = check(&self.mlp, inputs, targets)?;
        let dout = self.mlp.output_dim();
        let y = self.mlp.forward(&mut self.ws, inputs)?;
        if self.grad_out.len() < n * dout {
            self.grad_out.resize(n * dout, 0.0);
        }
        let scale = 2.0 / (n * dout) as f32;
        let mut loss = 0.0;
        for ((g, y), t) in self.grad_out.iter_mut().zip(y).zip(targets) {
            let e = y - t;
            loss += f64::from(e) * f64::from(e);
            *g = scale * e;
        }
        let loss = loss / (n * dout) as f64;
        if !loss.is_finite() {
            return Err(RlError::config(
                "regression",
                format!("the loss of a batch of {n} samples is not finite"),
            ));
        }
        self.mlp.backward(
            &mut self.ws,
            &self.grad_out[..n * dout],
            &mut self.grads,
            None,
        )?;
        self.adam.step(self.mlp.params_mut(), &self.grads);
        Ok(loss)
    }
}

/// Number of samples, after checking the data's sizes against the network.
fn check(mlp: &Mlp<f32>, inputs: &[f32], targets: &[f32]) -> Result<usize> {
    let (di, dout) = (mlp.input_dim(), mlp.output_dim());
    if inputs.is_empty() || inputs.len() % di != 0 {
        return Err(RlError::Size {
            what: "inputs (a positive multiple of the input width)",
            expected: di,
            found: inputs.len(),
        });
    }
    let n = inputs.len() / di;
    if targets.len() != n * dout {
        return Err(RlError::Size {
            what: "targets (output width times the samples of inputs)",
            expected: n * dout,
            found: targets.len(),
        });
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::{Activation, Init, MlpConfig};

    fn data(n: usize) -> (Vec<f32>, Vec<f32>) {
        let mut x = Vec::new();
        let mut t = Vec::new();
        for i in 0..n {
            let a = (i as f32 / n as f32) * 4.0 - 2.0;
            let b = ((i * 7919) % n) as f32 / n as f32 * 2.0 - 1.0;
            x.extend([a, b]);
            t.extend([a.sin() * b, 0.5 * a - b * b]);
        }
        (x, t)
    }

    /// A small network learns a smooth function of two inputs: the error falls by more than
    /// tenfold.
    #[test]
    fn fits_a_known_function() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let cfg = MlpConfig::new(2, &[32, 32], 2, Activation::Elu);
        let mut mlp = Mlp::new(&cfg, Init::default(), &mut rng).unwrap();
        let (x, t) = data(2000);
        let report = fit_mse(
            &mut mlp,
            &x,
            &t,
            &FitConfig {
                epochs: 200,
                minibatch: 100,
                lr: 3e-3,
                seed: 1,
            },
        )
        .unwrap();
        assert!(report.initial_loss > 0.1, "{report:?}");
        assert!(report.final_loss < report.initial_loss / 10.0, "{report:?}");
        assert!(
            (mse(&mlp, &x, &t).unwrap() - report.final_loss).abs() < 1e-12,
            "the report's loss is the data's"
        );
        assert_eq!(report.steps, 200 * 20);
    }

    /// Mismatched sizes and empty data are refused, naming what is wrong.
    /// A regressor fed random batches from a replay memory (the height estimator's loop)
    /// learns the same function: the error on all the data falls by more than tenfold, and
    /// each step's reported loss is the batch's error before the step.
    #[test]
    fn a_regressor_learns_from_replayed_batches() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let cfg = MlpConfig::new(2, &[32, 32], 2, Activation::Elu);
        let mlp = Mlp::new(&cfg, Init::default(), &mut rng).unwrap();
        let (x, t) = data(2000);
        let mut memory = crate::replay::ReplayMemory::new(4096, 2, 2).unwrap();
        memory.push_batch(&x, &t);
        let mut reg = Regressor::new(mlp, 3e-3);
        let before = mse(&reg.mlp, &x, &t).unwrap();
        let (mut xb, mut tb) = (vec![0.0; 2 * 256], vec![0.0; 2 * 256]);
        memory.sample(&mut rng, &mut xb, &mut tb).unwrap();
        let expected = mse(&reg.mlp, &xb, &tb).unwrap();
        let reported = reg.step(&xb, &tb).unwrap();
        assert!(
            (reported - expected).abs() <= 1e-6 * expected,
            "{reported} vs {expected}"
        );
        for _ in 0..1500 {
            memory.sample(&mut rng, &mut xb, &mut tb).unwrap();
            reg.step(&xb, &tb).unwrap();
        }
        let after = mse(&reg.mlp, &x, &t).unwrap();
        assert!(after < before / 10.0, "{before} -> {after}");
        assert_eq!(reg.adam.steps(), 1501);
        assert!(reg.step(&xb[..3], &tb[..2]).is_err());
    }

    #[test]
    fn refuses_bad_data() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let cfg = MlpConfig::new(2, &[4], 1, Activation::Tanh);
        let mut mlp = Mlp::new(&cfg, Init::default(), &mut rng).unwrap();
        let fit = FitConfig::default();
        let e = fit_mse(&mut mlp, &[1.0, 2.0], &[1.0, 2.0], &fit).unwrap_err();
        assert!(e.to_string().contains("targets"), "{e}");
        let e = fit_mse(&mut mlp, &[], &[], &fit).unwrap_err();
        assert!(e.to_string().contains("inputs"), "{e}");
        let e = fit_mse(
            &mut mlp,
            &[1.0, 2.0],
            &[1.0],
            &FitConfig {
                minibatch: 0,
                ..fit
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("minibatch"), "{e}");
    }
}
