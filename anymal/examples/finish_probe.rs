//! How much of the self-righting failures is the finish: evaluates a self-righting policy
//! (default: the shipped one) as `anymal eval` does, with its actions replaced by the exact
//! sitting targets (action 0) once the base has been upright (tilt under 0.35 rad, angular
//! speed under `SPEED` rad/s) for `STEPS` control steps in a row; the replacement holds until
//! the base tilts past 0.5 rad again. Only the observation is read (gravity and angular
//! velocity, its first six entries), so the rule is one a policy could learn:
//! `cargo run --release -p anymal --example finish_probe -- [POLICY] [EPISODES] [STEPS] [SPEED]`
//! (`POLICY` `-` for the shipped policy; `STEPS` 0 for no replacement). docs/results.md,
//! "PPO after the clone", quotes it.

use anymal::eval::Evaluator;
use rl::env::VecEnv;
use rl::policy::Policy;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let file = args.get(1).map_or("-", String::as_str);
    let episodes: usize = args.get(2).map_or(Ok(256), |a| a.parse())?;
    let steps: usize = args.get(3).map_or(Ok(10), |a| a.parse())?;
    let speed: f32 = args.get(4).map_or(Ok(0.5), |a| a.parse())?;
    let shipped = anymal::shipped::load(&anymal::shipped::policies_dir(), "self-righting")?;
    let config = shipped.config.clone();
    let path = if file == "-" {
        shipped.policy_file.clone()
    } else {
        file.into()
    };
    let mut policy = Policy::load(&path)?;
    let task = anymal::tasks::make(config.task, &config)?;
    let batch = 256;
    let mut ev = Evaluator::new(&config, task, batch)?;
    let od = ev.env().obs_dim();
    let mut upright = vec![0usize; batch];
    let mut actor = |obs: &[f32], act: &mut [f32]| {
        policy.act(obs, act).expect("policy sized for the task");
        for (i, count) in upright.iter_mut().enumerate() {
            let o = &obs[i * od..(i + 1) * od];
            let tilt = (-o[2]).clamp(-1.0, 1.0).acos();
            let w = (o[3] * o[3] + o[4] * o[4] + o[5] * o[5]).sqrt();
            if tilt > 0.5 {
                *count = 0;
            } else if tilt < 0.35 && w < speed {
                *count += 1;
            }
            if steps > 0 && *count >= steps {
                act[i * 12..(i + 1) * 12].fill(0.0);
            }
        }
    };
    let report = ev.run(&mut actor, episodes, config.eval.seed, None);
    println!("{}", report.table());
    Ok(())
}
