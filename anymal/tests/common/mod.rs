//! Helpers of the end-to-end tests (each test binary uses some): running the `anymal` program,
//! and the buffers of a batched environment step.
#![allow(dead_code)]

use anymal::env::AnymalEnv;
use rl::env::{StepBuffers, VecEnv};

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs `anymal ARGS` in `cwd` and returns its output.
pub fn anymal(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_anymal"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("the anymal binary runs")
}

/// The standard output of a run that must have succeeded (else a panic showing both streams).
pub fn ok(out: &Output) -> String {
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "failed: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        text
    );
    text
}

/// An empty directory `anymal-GROUP-NAME-PID` in the system's temporary directory.
pub fn fresh_dir(group: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("anymal-{group}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The output buffers of [`VecEnv::step`] for `n` robots of `obs_dim` observations.
pub struct Bufs {
    pub obs: Vec<f32>,
    pub final_obs: Vec<f32>,
    pub rewards: Vec<f32>,
    pub term: Vec<bool>,
    pub trunc: Vec<bool>,
}

impl Bufs {
    /// Zeroed buffers.
    pub fn new(n: usize, obs_dim: usize) -> Self {
        Self {
            obs: vec![0.0; n * obs_dim],
            final_obs: vec![0.0; n * obs_dim],
            rewards: vec![0.0; n],
            term: vec![false; n],
            trunc: vec![false; n],
        }
    }

    /// One control step of `env` with `actions`.
    pub fn step(&mut self, env: &mut AnymalEnv, actions: &[f32]) {
        env.step(
            actions,
            StepBuffers {
                obs: &mut self.obs,
                rewards: &mut self.rewards,
                terminated: &mut self.term,
                truncated: &mut self.trunc,
                final_obs: &mut self.final_obs,
            },
        );
    }
}
