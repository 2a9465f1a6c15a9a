//! Temporally correlated exploration (`TrainConfig::exploration_correlation`): the action noise
//! keeps its Gaussian marginal (unit variance in units of the policy's std) while its lag-1
//! autocorrelation is `ρ`; with `ρ = 0` successive draws are independent; a value outside
//! `[0, 1)` is refused.

use rl::env::{StepBuffers, VecEnv};
use rl::runner::{Runner, TrainConfig};
use std::sync::{Arc, Mutex};

/// Constant observations, zero reward, never-ending episodes; records every action.
struct Recorder {
    n: usize,
    actions: Arc<Mutex<Vec<Vec<f32>>>>,
}

impl VecEnv for Recorder {
    fn num_envs(&self) -> usize {
        self.n
    }
    fn obs_dim(&self) -> usize {
        2
    }
    fn action_dim(&self) -> usize {
        3
    }
    fn reset(&mut self, _seed: u64, obs: &mut [f32]) {
        obs.fill(0.5);
    }
    fn step(&mut self, actions: &[f32], out: StepBuffers<'_>) {
        self.actions.lock().unwrap().push(actions.to_vec());
        out.obs.fill(0.5);
        out.rewards.fill(0.0);
        out.terminated.fill(false);
        out.truncated.fill(false);
    }
}

/// Mean variance and lag-1 autocorrelation of each (env, action) series around its mean.
fn statistics(rho: f64) -> (f64, f64) {
    let actions = Arc::new(Mutex::new(Vec::new()));
    let env = Recorder {
        n: 16,
        actions: actions.clone(),
    };
    let mut config = TrainConfig {
        steps_per_env: 400,
        max_iterations: 1,
        progress: false,
        exploration_correlation: rho,
        normalize_obs: false,
        ..TrainConfig::default()
    };
    config.policy.init_std = 0.5;
    let mut runner = Runner::new(env, config).unwrap();
    runner.train().unwrap();
    let a = actions.lock().unwrap();
    assert_eq!(a.len(), 400);
    let (mut var, mut corr) = (0.0, 0.0);
    let series = 16 * 3;
    for k in 0..series {
        let x: Vec<f64> = a.iter().map(|step| step[k] as f64).collect();
        let m = x.iter().sum::<f64>() / x.len() as f64;
        let v = x.iter().map(|y| (y - m).powi(2)).sum::<f64>() / x.len() as f64;
        let c = x.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / (x.len() - 1) as f64;
        var += v / 0.25 / series as f64;
        corr += c / v / series as f64;
    }
    (var, corr)
}

#[test]
fn correlated_noise_keeps_its_marginal_and_has_the_set_correlation() {
    let (var, corr) = statistics(0.9);
    // A series of 400 steps with correlation 0.9 has about 21 independent samples; averaged
    // over 48 series, the variance estimate is within a few percent of 1 (biased a little low
    // by the mean removal) and the correlation within about 0.02 of 0.9.
    assert!((var - 1.0).abs() < 0.12, "variance {var}");
    assert!((corr - 0.9).abs() < 0.04, "lag-1 correlation {corr}");
    let (var, corr) = statistics(0.0);
    assert!((var - 1.0).abs() < 0.05, "variance {var}");
    assert!(corr.abs() < 0.03, "lag-1 correlation {corr}");
}

#[test]
fn a_correlation_outside_the_unit_interval_is_refused() {
    for rho in [1.0, -0.1, f64::NAN] {
        let env = Recorder {
            n: 2,
            actions: Arc::new(Mutex::new(Vec::new())),
        };
        let config = TrainConfig {
            exploration_correlation: rho,
            progress: false,
            ..TrainConfig::default()
        };
        let err = Runner::new(env, config).err().expect("refused").to_string();
        assert!(err.contains("exploration_correlation"), "{err}");
    }
}
