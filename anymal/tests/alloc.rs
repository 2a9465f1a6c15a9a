//! The environment's step allocates nothing once it is built (counting global allocator),
//! also with domain randomisation on (friction and added mass drawn at every reset, pushes
//! every few control steps).

use anymal::config::Config;
use anymal::env::AnymalEnv;
use anymal::locomotion::{Locomotion, OBS_DIM};
use rl::env::{StepBuffers, VecEnv};
use std::sync::Arc;
use support::alloc::{total_allocations, CountingAlloc};

#[global_allocator]
static A: CountingAlloc = CountingAlloc;

const WARM: usize = 200;

#[test]
fn stepping_the_environment_allocates_nothing() {
    // Stepped from inside a rayon pool, as the `anymal` program does: calls from outside a
    // pool go through rayon's injector queue, which allocates a block every 63 calls.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    // One test for both configurations: the allocation counter is global, and tests of one
    // binary run in parallel.
    pool.install(|| run(Config::default()));
    let mut c = Config::default();
    c.randomization.enabled = true;
    c.randomization.push_interval_s = 0.1;
    let pushes = pool.install(|| run(c));
    assert!(pushes > 100, "pushes happened while counting ({pushes})");
}

/// Steps an environment of `c` and checks that the counted steps allocate nothing; returns the
/// pushes the robots received.
fn run(mut c: Config) -> u64 {
    let n = 8;
    c.env.num_envs = n;
    // Short episodes so that resets (terminations and truncations) happen while counting.
    c.env.episode_s = 0.3;
    let mut env = AnymalEnv::new(c, Arc::new(Locomotion), true).unwrap();
    let mut obs = vec![0.0; n * OBS_DIM];
    let mut fo = vec![0.0; n * OBS_DIM];
    let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    env.reset(1, &mut obs);
    let mut x = 0.37f32;
    let mut actions = vec![0.0f32; n * 12];
    let mut resets = 0;
    let mut counted_from = 0;
    for k in 0..WARM + 300 {
        for a in actions.iter_mut() {
            x = (x * 3.9 + 0.17).fract();
            *a = 3.0 * (2.0 * x - 1.0);
        }
        if k == WARM {
            counted_from = total_allocations();
        }
        env.step(
            &actions,
            StepBuffers {
                obs: &mut obs,
                rewards: &mut r,
                terminated: &mut te,
                truncated: &mut tr,
                final_obs: &mut fo,
            },
        );
        resets += te.iter().chain(&tr).filter(|x| **x).count();
    }
    let allocations = total_allocations() - counted_from;
    assert!(resets > 20, "resets happened while counting ({resets})");
    assert_eq!(allocations, 0, "allocations during 300 environment steps");
    env.robots().iter().map(|r| r.domain.pushes).sum()
}
