//! The rough-terrain task's step allocates nothing once the environment is built: the height
//! scan, the curriculum's resets on the terrain field and the domain randomisation included
//! (counting global allocator).

use anymal::config::{Config, TaskKind};
use anymal::env::AnymalEnv;
use anymal::rough::RoughLocomotion;
use anymal::terrain::{FieldConfig, TerrainConfig};
use rl::env::VecEnv;
use std::sync::Arc;
use support::alloc::{total_allocations, CountingAlloc};

mod common;
use common::Bufs;

#[global_allocator]
static A: CountingAlloc = CountingAlloc;

const WARM: usize = 200;

#[test]
fn stepping_the_rough_terrain_task_allocates_nothing() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.install(run);
}

fn run() {
    let n = 8;
    let mut c = Config::for_task(TaskKind::LocomotionRough);
    c.env.num_envs = n;
    c.terrain = TerrainConfig::Field(FieldConfig {
        rows: 4,
        cols: 4,
        ..FieldConfig::default()
    });
    // Short episodes so that resets (and the curriculum's moves) happen while counting.
    c.env.episode_s = 0.3;
    let task = Arc::new(RoughLocomotion::new(&c).unwrap());
    let mut env = AnymalEnv::new(c, task, true).unwrap();
    let mut b = Bufs::new(n, env.obs_dim());
    env.reset(1, &mut b.obs);
    let mut x = 0.37f32;
    let mut actions = vec![0.0f32; n * 12];
    let mut resets = 0;
    // The counted steps that allocated, with their counts (capacity reserved up front:
    // recording them allocates nothing).
    let mut allocating_steps: Vec<(usize, usize)> = Vec::with_capacity(300);
    for k in 0..WARM + 300 {
        for a in actions.iter_mut() {
            x = (x * 3.9 + 0.17).fract();
            *a = 3.0 * (2.0 * x - 1.0);
        }
        let before = total_allocations();
        b.step(&mut env, &actions);
        let made = total_allocations() - before;
        if k >= WARM && made > 0 {
            allocating_steps.push((k - WARM, made));
        }
        resets += b.term.iter().chain(&b.trunc).filter(|x| **x).count();
    }
    let allocations: usize = allocating_steps.iter().map(|s| s.1).sum();
    assert!(resets > 20, "resets happened while counting ({resets})");
    assert_eq!(
        allocations, 0,
        "allocations during 300 rough-terrain steps (step, count): {allocating_steps:?}"
    );
}
