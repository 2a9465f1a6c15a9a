//! Looks for simulation blow-ups while a policy drives: plays a shipped policy (or any policy
//! file with its `.toml` beside it) as `anymal eval` does, in batches of `BATCH` robots (env,
//! default 128), and prints every control step at which a joint moved faster than `LIMIT`
//! rad/s (env, default 200), with the round, the robot, the step and the contacts of the
//! robot at that step:
//! `cargo run --release -p anymal --example blowup_probe -- POLICY [EPISODES]`.

use anymal::config::Config;
use anymal::env::AnymalEnv;
use rl::env::{StepBuffers, VecEnv};
use rl::policy::Policy;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let file = std::path::PathBuf::from(args.get(1).expect("usage: blowup_probe POLICY"));
    let episodes: usize = args.get(2).map_or(Ok(1000), |a| a.parse())?;
    let var = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let (batch, limit) = (var("BATCH", 128.0) as usize, var("LIMIT", 200.0));
    let config = Config::from_file(&file.with_extension("toml"))?;
    let mut policy = Policy::load(&file)?;
    let mut c = config.clone();
    c.env.num_envs = batch;
    c.env.episode_s = config.eval.episode_s;
    let task = anymal::tasks::make(c.task, &c)?;
    let mut env = AnymalEnv::new(c.clone(), task, false)?;
    env.set_curriculum(1.0);
    let (n, od) = (env.num_envs(), env.obs_dim());
    let mut obs = vec![0.0; n * od];
    let mut final_obs = vec![0.0; n * od];
    let mut actions = vec![0.0; n * 12];
    let (mut rew, mut term, mut trunc) = (vec![0.0; n], vec![false; n], vec![false; n]);
    let rounds = episodes.div_ceil(n) as u64;
    let mut found = 0;
    for round in 0..rounds {
        env.reset(
            config.eval.seed.wrapping_add(round.wrapping_mul(7919)),
            &mut obs,
        );
        for step in 0..env.episode_steps() {
            policy.act(&obs, &mut actions)?;
            env.step(
                &actions,
                StepBuffers {
                    obs: &mut obs,
                    rewards: &mut rew,
                    terminated: &mut term,
                    truncated: &mut trunc,
                    final_obs: &mut final_obs,
                },
            );
            for (i, r) in env.robots().iter().enumerate() {
                let s = &r.sim.summary;
                if s.max_joint_speed > limit {
                    found += 1;
                    println!(
                        "round {round} robot {i} step {step}: joint speed {:.0} rad/s, tilt \
                         {:.2}, height {:.2}, self-collisions {}, unconverged {}, body \
                         impulse {:.1} N s, torque {:?}",
                        s.max_joint_speed,
                        anymal::costs::tilt(r.sim.kin.gravity_base),
                        r.sim.kin.height,
                        s.self_collisions,
                        s.unconverged,
                        s.body_impulse,
                        s.torque.map(|t| t.round())
                    );
                }
            }
        }
    }
    println!("{found} control steps over {limit} rad/s in {rounds} rounds of {n}");
    Ok(())
}
