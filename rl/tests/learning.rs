//! Acceptance: PPO learns the reference tasks, for three seeds each.
//!
//! - Pendulum-v1 swing-up: the mean return (Gymnasium's reward scale) reaches -250 within
//!   300k environment steps, and the deterministic policy then scores >= -250 over 100
//!   evaluation episodes from random starts.
//! - Continuous cart-pole: training episodes reach the maximum length (500) within 100k
//!   steps, and the deterministic policy then balances for all 500 steps in every one of 50
//!   evaluation episodes.
//!
//! Training stops as soon as the criterion is met (which keeps the suite fast); the test fails
//! if it is not met within the step budget. Set `RL_LEARNING_VERBOSE=1` to print progress.

mod common;

use common::{cartpole_config, evaluate};
use rl::envs::{CartPole, Pendulum};
use rl::runner::{Runner, TrainConfig};

fn verbose() -> bool {
    std::env::var("RL_LEARNING_VERBOSE").is_ok()
}

/// The cart-pole recipe with the pendulum's rollout (64 environments x 64 steps, 300k steps),
/// 8 minibatches and gamma 0.95.
fn pendulum_config(seed: u64) -> TrainConfig {
    let mut c = cartpole_config(seed);
    c.steps_per_env = 64;
    c.max_iterations = 300_000 / (64 * 64);
    c.ppo.minibatches = 8;
    c.ppo.gamma = 0.95;
    c
}

fn learn_pendulum(seed: u64) {
    let cfg = pendulum_config(seed);
    let mut runner = Runner::new(Pendulum::new(64), cfg.clone()).unwrap();
    let mut recent: Vec<f64> = Vec::new();
    let mut reached = None;
    while runner.iteration() < cfg.max_iterations {
        let s = runner.iterate();
        if s.episodes > 0 {
            recent.push(s.mean_return);
        }
        if verbose() {
            eprintln!(
                "pendulum seed {seed} it {} steps {} return {:.1} kl {:.4} std {:.3} lr {:.2e} ev {:.2}",
                s.iteration,
                s.total_steps,
                s.mean_return,
                s.update.approx_kl,
                s.update.action_std,
                s.update.learning_rate,
                s.update.explained_variance
            );
        }
        let k = recent.len();
        if k >= 2 && (recent[k - 1] + recent[k - 2]) / 2.0 >= -250.0 {
            // The training (stochastic) return is there; confirm with the deterministic policy.
            let mut policy = runner.policy();
            let (ret, _) = evaluate(Pendulum::new(20), &mut policy, 1000 + seed, 100);
            if verbose() {
                eprintln!("pendulum seed {seed}: deterministic evaluation {ret:.1}");
            }
            if ret >= -250.0 {
                reached = Some((s.total_steps, ret));
                break;
            }
        }
    }
    let (steps, ret) = reached.unwrap_or_else(|| {
        panic!(
            "seed {seed}: pendulum mean return {:?} (training) did not reach -250 with a \
             deterministic evaluation >= -250 within {} steps",
            recent.last(),
            runner.total_steps()
        )
    });
    assert!(steps <= 300_000);
    eprintln!("pendulum seed {seed}: -250 reached at {steps} steps; deterministic eval {ret:.1}");
}
fn learn_cartpole(seed: u64) {
    let cfg = cartpole_config(seed);
    let mut runner = Runner::new(CartPole::new(16), cfg.clone()).unwrap();
    let mut reached = None;
    while runner.iteration() < cfg.max_iterations {
        let s = runner.iterate();
        if verbose() {
            eprintln!(
                "cartpole seed {seed} it {} steps {} episodes {} mean len {:.1} max len {} kl {:.4} std {:.3}",
                s.iteration,
                s.total_steps,
                s.episodes,
                s.mean_length,
                s.max_length,
                s.update.approx_kl,
                s.update.action_std
            );
        }
        if s.max_length >= 500 {
            let mut policy = runner.policy();
            let (_, min_len) = evaluate(CartPole::new(10), &mut policy, 2000 + seed, 50);
            if min_len >= 500 {
                reached = Some(s.total_steps);
                break;
            }
        }
    }
    let steps = reached.unwrap_or_else(|| {
        panic!(
            "seed {seed}: cart-pole did not balance for 500 steps within {} steps",
            runner.total_steps()
        )
    });
    eprintln!("cart-pole seed {seed}: maximum length reached at {steps} steps");
    assert!(steps <= 100_000);
}

#[test]
fn pendulum_seed_1() {
    learn_pendulum(1);
}
#[test]
fn pendulum_seed_2() {
    learn_pendulum(2);
}
#[test]
fn pendulum_seed_3() {
    learn_pendulum(3);
}
#[test]
fn cartpole_seed_1() {
    learn_cartpole(1);
}
#[test]
fn cartpole_seed_2() {
    learn_cartpole(2);
}
#[test]
fn cartpole_seed_3() {
    learn_cartpole(3);
}

/// Robustness check over ten more seeds per task (opt-in, about a minute of CPU):
/// `cargo test -p rl --test learning -- --ignored --nocapture`.
#[test]
#[ignore]
fn more_seeds() {
    for seed in 4..14 {
        learn_pendulum(seed);
        learn_cartpole(seed);
    }
}
