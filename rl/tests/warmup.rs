//! `actor_warmup_iterations`: during the first iterations only the critic learns (the actor,
//! the action distribution and the learning rate are held), then PPO moves the actor as usual.

use rl::distribution::ActionDistribution;
use rl::envs::Pendulum;
use rl::mlp::Activation;
use rl::ppo::{PolicyConfig, PpoConfig};
use rl::runner::{Runner, TrainConfig};

fn config(warmup: u64) -> TrainConfig {
    TrainConfig {
        seed: 5,
        steps_per_env: 16,
        max_iterations: 10,
        checkpoint_every: 0,
        progress: false,
        actor_warmup_iterations: warmup,
        policy: PolicyConfig {
            actor_hidden: vec![8],
            critic_hidden: vec![8],
            activation: Activation::Tanh,
            ..PolicyConfig::default()
        },
        ppo: PpoConfig {
            epochs: 2,
            minibatches: 2,
            ..PpoConfig::default()
        },
        ..TrainConfig::default()
    }
}

#[test]
fn the_actor_is_held_while_the_critic_warms_up() {
    let mut r = Runner::new(Pendulum::new(4), config(2)).unwrap();
    let actor0 = r.model().actor.params().to_vec();
    let dist0 = r.model().dist.params().to_vec();
    let critic0 = r.model().critic.params().to_vec();
    let lr0 = r.ppo().lr;
    for _ in 0..2 {
        r.iterate();
        assert_eq!(r.model().actor.params(), &actor0[..], "actor held");
        assert_eq!(r.model().dist.params(), &dist0[..], "distribution held");
        assert_eq!(r.ppo().lr, lr0, "learning rate held");
    }
    assert_ne!(r.model().critic.params(), &critic0[..], "the critic learns");
    r.iterate();
    assert_ne!(
        r.model().actor.params(),
        &actor0[..],
        "the actor moves after the warm-up"
    );

    // Without a warm-up the first update already moves the actor.
    let mut plain = Runner::new(Pendulum::new(4), config(0)).unwrap();
    let a0 = plain.model().actor.params().to_vec();
    plain.iterate();
    assert_ne!(plain.model().actor.params(), &a0[..]);
}
