//! How the batched environment's step scales with threads:
//! `cargo run --release -p anymal --example thread_scaling -- [TASK] [ROBOTS] [STEPS]`
//! (TASK: locomotion or self-righting; defaults locomotion, 128 robots, 300 control steps).
//!
//! Prints control steps per second (zero actions, embedded defaults of the task) of one
//! environment of ROBOTS robots stepped inside a rayon pool of 1 and of 2 threads (as `train`
//! steps it), and, as the ideal the pool is measured against, two environments of ROBOTS/2
//! robots each stepped on its own thread at the same time (nothing shared between them but the
//! machine). docs/benchmarks.md ("Threads and the machine's load") gives the figures.

use anymal::config::Config;
use anymal::env::AnymalEnv;
use anymal::robot::NJ;
use rl::env::{StepBuffers, VecEnv};
use std::time::Instant;

/// Control steps per second of `steps` zero-action steps of `env` (after a reset).
fn run(env: &mut AnymalEnv, steps: usize) -> f64 {
    let n = env.num_envs();
    let od = env.obs_dim();
    let mut obs = vec![0.0; n * od];
    let mut final_obs = vec![0.0; n * od];
    let actions = vec![0.0f32; n * NJ];
    let (mut rewards, mut terminated, mut truncated) =
        (vec![0.0; n], vec![false; n], vec![false; n]);
    env.reset(3, &mut obs);
    let start = Instant::now();
    for _ in 0..steps {
        env.step(
            &actions,
            StepBuffers {
                obs: &mut obs,
                rewards: &mut rewards,
                terminated: &mut terminated,
                truncated: &mut truncated,
                final_obs: &mut final_obs,
            },
        );
    }
    (steps * n) as f64 / start.elapsed().as_secs_f64()
}

fn make(task: &str, robots: usize) -> anyhow::Result<AnymalEnv> {
    let kind = anymal::config::TaskKind::parse(task)
        .ok_or_else(|| anyhow::anyhow!("unknown task `{task}`"))?;
    let mut config = Config::for_task(kind);
    config.env.num_envs = robots;
    let t = anymal::tasks::make(config.task, &config)?;
    Ok(AnymalEnv::new(config, t, false)?)
}

fn pool(threads: usize) -> anyhow::Result<rayon::ThreadPool> {
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let task = args.get(1).map_or("locomotion", String::as_str);
    let robots: usize = args.get(2).map_or(Ok(128), |a| a.parse())?;
    let steps: usize = args.get(3).map_or(Ok(300), |a| a.parse())?;
    println!("task {task}, {robots} robots, {steps} control steps");
    for threads in [1, 2] {
        let mut env = make(task, robots)?;
        let rate = pool(threads)?.install(|| run(&mut env, steps));
        println!("one environment, pool of {threads}: {rate:>8.0} control steps/s");
    }
    let (mut a, mut b) = (make(task, robots / 2)?, make(task, robots - robots / 2)?);
    let (pa, pb) = (pool(1)?, pool(1)?);
    let (ra, rb) = std::thread::scope(|s| {
        let ha = s.spawn(|| pa.install(|| run(&mut a, steps)));
        let hb = s.spawn(|| pb.install(|| run(&mut b, steps)));
        (ha.join(), hb.join())
    });
    let (ra, rb) = (
        ra.map_err(|_| anyhow::anyhow!("thread panicked"))?,
        rb.map_err(|_| anyhow::anyhow!("thread panicked"))?,
    );
    println!(
        "two environments, a thread each: {:>8.0} control steps/s",
        ra + rb
    );
    Ok(())
}
