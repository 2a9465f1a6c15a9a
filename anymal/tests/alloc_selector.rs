//! The behaviour selector's step allocates nothing once every robot has its memory
//! (counting global allocator; a test binary of its own, so that no other test allocates
//! while it counts).

use anymal::config::Config;
use anymal::env::AnymalEnv;
use rl::env::{StepBuffers, VecEnv};
use support::alloc::{total_allocations, CountingAlloc};

#[global_allocator]
static A: CountingAlloc = CountingAlloc;

const WARM: usize = 200;

/// The behaviour selector's control step (the chosen frozen behaviour's inference, the height
/// estimate, the replay memory's push, the random pushes) and its resets from falls, sitting
/// and standing allocate nothing either once every robot has its memory.
#[test]
fn stepping_the_behaviour_selector_allocates_nothing() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(run_selector);
}

fn run_selector() {
    use anymal::config::TaskKind;
    let n = 4;
    let mut c = Config::for_task(TaskKind::BehaviorSelector);
    c.env.num_envs = n;
    c.env.episode_s = 0.3;
    c.env.stagger_episodes = false;
    // Frequent pushes, so that some happen while counting.
    c.selector.push.interval_s = 0.05;
    c.selector.estimator.warmup_iterations = 0;
    let task = anymal::tasks::make(TaskKind::BehaviorSelector, &c).unwrap();
    let od = task.obs_dim();
    let mut env = AnymalEnv::new(c, task, true).unwrap();
    // In training (estimate in the loop, pairs into the replay memories).
    env.on_iteration(1);
    let mut obs = vec![0.0; n * od];
    let mut fo = vec![0.0; n * od];
    let (mut r, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    env.reset(1, &mut obs);
    let mut actions = vec![0.0f32; n];
    let mut resets = 0;
    let mut counted_from = 0;
    for k in 0..WARM + 150 {
        for (i, a) in actions.iter_mut().enumerate() {
            *a = ((k / 7 + i) % 3) as f32;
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
        if k >= WARM {
            resets += te.iter().chain(&tr).filter(|x| **x).count();
        }
    }
    let allocations = total_allocations() - counted_from;
    let pushes: u64 = env
        .robots()
        .iter()
        .map(|r| r.selector.as_ref().unwrap().pushes)
        .sum();
    assert!(resets >= 8, "resets happened while counting ({resets})");
    assert!(pushes > 0, "pushes happened");
    assert_eq!(allocations, 0, "allocations during 150 selector steps");
}
