//! What several test files of `rl` share: the reference cart-pole recipe and a deterministic
//! evaluation.
#![allow(dead_code)]

use rl::env::{StepBuffers, VecEnv};
use rl::mlp::Activation;
use rl::policy::Policy;
use rl::ppo::{LrSchedule, PolicyConfig, PpoConfig};
use rl::runner::TrainConfig;

/// Mean return and minimum length of `episodes` deterministic episodes (run in parallel
/// instances of `env`, reset with `seed`).
pub fn evaluate<E: VecEnv>(
    mut env: E,
    policy: &mut Policy,
    seed: u64,
    episodes: usize,
) -> (f64, u32) {
    let n = env.num_envs();
    let (od, ad) = (env.obs_dim(), env.action_dim());
    let mut obs = vec![0.0; n * od];
    let mut fin = vec![0.0; n * od];
    let mut act = vec![0.0; n * ad];
    let mut rew = vec![0.0; n];
    let mut term = vec![false; n];
    let mut trunc = vec![false; n];
    env.reset(seed, &mut obs);
    let mut ret = vec![0.0f64; n];
    let mut len = vec![0u32; n];
    let mut done_returns = Vec::new();
    let mut min_len = u32::MAX;
    let mut counted = vec![0usize; n];
    let per_env = episodes.div_ceil(n);
    while done_returns.len() < episodes {
        policy.act(&obs, &mut act).unwrap();
        env.step(
            &act,
            StepBuffers {
                obs: &mut obs,
                rewards: &mut rew,
                terminated: &mut term,
                truncated: &mut trunc,
                final_obs: &mut fin,
            },
        );
        for i in 0..n {
            ret[i] += rew[i] as f64;
            len[i] += 1;
            if term[i] || trunc[i] {
                if counted[i] < per_env && done_returns.len() < episodes {
                    done_returns.push(ret[i]);
                    min_len = min_len.min(len[i]);
                    counted[i] += 1;
                }
                ret[i] = 0.0;
                len[i] = 0;
            }
        }
    }
    (
        done_returns.iter().sum::<f64>() / done_returns.len() as f64,
        min_len,
    )
}

/// The cart-pole recipe of the learning tests (16 environments x 128 steps, 100k steps).
pub fn cartpole_config(seed: u64) -> TrainConfig {
    TrainConfig {
        seed,
        steps_per_env: 128,
        max_iterations: 100_000 / (16 * 128),
        normalize_obs: true,
        obs_clip: 5.0,
        reward_scaling: true,
        checkpoint_every: 0,
        progress: false,
        threads: 1,
        exploration_correlation: 0.0,
        actor_warmup_iterations: 0,
        freeze_obs_norm: false,
        policy: PolicyConfig {
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            activation: Activation::Tanh,
            init_std: 1.0,
            min_std: 0.05,
            actor_output_gain: 0.01,
            distribution: rl::ppo::DistributionConfig::Gaussian,
        },
        ppo: PpoConfig {
            epochs: 10,
            minibatches: 4,
            clip: 0.2,
            value_clip: None,
            value_coef: 0.5,
            entropy_coef: 0.0,
            gamma: 0.99,
            lambda: 0.95,
            max_grad_norm: Some(0.5),
            lr: 1e-3,
            schedule: LrSchedule::Adaptive {
                desired_kl: 0.01,
                min_lr: 1e-5,
                max_lr: 3e-3,
            },
            normalize_advantages: true,
            ..PpoConfig::default()
        },
    }
}
