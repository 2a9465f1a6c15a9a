//! Generic, environment-agnostic PPO (actor-critic, clipped objective, GAE) with its own MLP on
//! `faer` GEMM.
//!
//! Modules, bottom up:
//! - [`scalar`]: the `f32`/`f64` abstraction and the fast activation kernels;
//! - [`mlp`]: the multilayer perceptron (batched forward/backward, init, safetensors), usable
//!   on its own for supervised learning;
//! - [`adam`]: Adam and global gradient-norm clipping;
//! - [`tensors`]: checksummed, atomic safetensors files;
//! - [`distribution`]: pluggable action distributions (the Gaussian);
//! - [`env`]: the vectorized-environment trait; [`envs`]: pendulum and cart-pole;
//! - [`normalizer`]: observation normalization and reward scaling;
//! - [`comm`]: the collective operations of data-parallel training (one process, or MPI
//!   with the feature `mpi`);
//! - [`storage`]: rollouts and GAE; [`actor_critic`]: the actor and critic networks with the
//!   action distribution; [`ppo`]: the PPO update; [`supervised`]: regression of an MLP
//!   (behaviour cloning) and [`replay`], the replay memory a regression beside the RL loop
//!   samples from;
//! - [`policy`]: inference and the export format; [`onnx`]: the policy as an ONNX graph;
//!   [`checkpoint`]: the complete training state (one table of entries for writing and
//!   reading); [`runner`]: the training loop, logs,
//!   Ctrl-C; [`progress`]: the progress bar or lines; [`tensorboard`]: event files.
//!
//! See `docs/rl.md` for layouts and file formats.

// Index loops mirror the formulas (several arrays indexed together) in the numerical code.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod actor_critic;
pub mod adam;
pub mod checkpoint;
pub mod comm;
pub mod distribution;
pub mod env;
pub mod envs;
pub mod error;
pub mod mlp;
pub mod normalizer;
pub mod onnx;
pub mod policy;
pub mod ppo;
pub mod progress;
pub mod replay;
pub mod runner;
pub mod scalar;
pub mod storage;
pub mod supervised;
pub mod tensorboard;
pub mod tensors;

pub use error::{Result, RlError};
