//! The categorical distribution end to end: PPO with a categorical policy learns the discrete
//! cart-pole (two actions, push left or right: Gymnasium's CartPole-v1), the saved policy
//! file (with its empty distribution parameters) loads, and its deterministic choices (the
//! largest logit) balance the pole.

use rl::env::{Scalars, StepBuffers, VecEnv};
use rl::envs::CartPole;
use rl::mlp::Activation;
use rl::policy::Policy;
use rl::ppo::{DistributionConfig, LrSchedule, PolicyConfig, PpoConfig};
use rl::runner::{Runner, TrainConfig};

/// The cart-pole with a discrete action: choice 0 pushes left, choice 1 right.
struct DiscreteCartPole {
    inner: CartPole,
    force: Vec<f32>,
}

impl DiscreteCartPole {
    fn new(n: usize) -> Self {
        Self {
            inner: CartPole::new(n),
            force: vec![0.0; n],
        }
    }
}

impl VecEnv for DiscreteCartPole {
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.inner.reset(seed, obs)
    }
    fn step(&mut self, actions: &[f32], out: StepBuffers<'_>) {
        for (f, a) in self.force.iter_mut().zip(actions) {
            assert!(
                *a == 0.0 || *a == 1.0,
                "a categorical action is an index: {a}"
            );
            *f = 2.0 * a - 1.0;
        }
        self.inner.step(&self.force, out)
    }
    fn log_scalars(&mut self, out: &mut Scalars) {
        self.inner.log_scalars(out)
    }
}

fn config(seed: u64) -> TrainConfig {
    TrainConfig {
        seed,
        steps_per_env: 128,
        max_iterations: 100_000 / (16 * 128),
        reward_scaling: true,
        checkpoint_every: 0,
        progress: false,
        threads: 1,
        policy: PolicyConfig {
            actor_hidden: vec![64, 64],
            critic_hidden: vec![64, 64],
            activation: Activation::Tanh,
            distribution: DistributionConfig::Categorical { categories: 2 },
            ..PolicyConfig::default()
        },
        ppo: PpoConfig {
            epochs: 10,
            minibatches: 4,
            value_clip: None,
            value_coef: 0.5,
            entropy_coef: 0.0,
            max_grad_norm: Some(0.5),
            schedule: LrSchedule::Adaptive {
                desired_kl: 0.01,
                min_lr: 1e-5,
                max_lr: 3e-3,
            },
            ..PpoConfig::default()
        },
        ..TrainConfig::default()
    }
}

/// Shortest of `episodes` deterministic episodes.
fn min_length(policy: &mut Policy, seed: u64, episodes: usize) -> u32 {
    let n = 10;
    let mut env = DiscreteCartPole::new(n);
    let mut obs = vec![0.0; n * 4];
    let mut fin = vec![0.0; n * 4];
    let mut act = vec![0.0; n];
    let (mut rew, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    env.reset(seed, &mut obs);
    let mut len = vec![0u32; n];
    let (mut done, mut min_len) = (0, u32::MAX);
    while done < episodes {
        policy.act(&obs, &mut act).unwrap();
        env.step(
            &act,
            StepBuffers {
                obs: &mut obs,
                rewards: &mut rew,
                terminated: &mut te,
                truncated: &mut tr,
                final_obs: &mut fin,
            },
        );
        for i in 0..n {
            len[i] += 1;
            if te[i] || tr[i] {
                done += 1;
                min_len = min_len.min(len[i]);
                len[i] = 0;
            }
        }
    }
    min_len
}

#[test]
fn categorical_ppo_balances_the_discrete_cartpole() {
    let dir = std::env::temp_dir().join(format!("rl-categorical-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let cfg = config(1);
    let mut runner = Runner::new(DiscreteCartPole::new(16), cfg.clone()).unwrap();
    assert_eq!(runner.model().dist.name(), "categorical");
    let mut reached = None;
    let mut first_entropy = None;
    while runner.iteration() < cfg.max_iterations {
        let s = runner.iterate();
        first_entropy.get_or_insert(s.update.entropy);
        assert!(s.update.action_std.is_nan(), "no state-independent spread");
        if s.max_length >= 500 {
            let mut policy = runner.policy();
            if min_length(&mut policy, 77, 20) >= 500 {
                reached = Some((s.total_steps, s.update.entropy));
                break;
            }
        }
    }
    let (steps, entropy) = reached.unwrap_or_else(|| {
        panic!(
            "categorical PPO did not balance the cart-pole within {} steps",
            runner.total_steps()
        )
    });
    eprintln!("discrete cart-pole balanced after {steps} steps");
    // The initial policy is near uniform over two choices (entropy ln 2), and learning makes
    // it more decisive.
    let h0 = first_entropy.unwrap();
    assert!((h0 - 2f64.ln()).abs() < 0.05, "initial entropy {h0}");
    assert!(entropy < h0, "entropy {h0} -> {entropy}");
    // The saved policy loads and acts like the trained one.
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("policy.safetensors");
    runner.policy().save(&path).unwrap();
    let mut loaded = Policy::load(&path).unwrap();
    assert_eq!((loaded.obs_dim(), loaded.action_dim()), (4, 1));
    assert!(min_length(&mut loaded, 78, 20) >= 500);
    let _ = std::fs::remove_dir_all(&dir);
}
