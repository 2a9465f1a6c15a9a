//! Looks for simulation blow-ups while a policy drives: plays a shipped policy (or any policy
//! file with its `.toml` beside it) as `anymal eval` does, in batches of `BATCH` robots (env,
//! default 128), and prints every control step at which a joint moved faster than `LIMIT`
//! rad/s (env, default 200), with the round, the robot, the step and the contacts of the
//! robot at that step:
//! `cargo run --release -p anymal --example blowup_probe -- POLICY [EPISODES]`.
//! With `TRACE=ROUND,ROBOT,STEP` it plays that round up to that control step and prints every
//! physics step of the robot's next control step: contacts (kind, bodies, gap, impulse),
//! joint-limit rows, the solver's iterations and residual, and the fastest joint.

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
    let trace: Option<Vec<u64>> = std::env::var("TRACE").ok().map(|t| {
        t.split(',')
            .map(|x| x.parse().expect("TRACE=ROUND,ROBOT,STEP"))
            .collect()
    });
    let rounds = episodes.div_ceil(n) as u64;
    let mut found = 0;
    for round in 0..rounds {
        env.reset(anymal::eval::round_seed(config.eval.seed, round), &mut obs);
        for step in 0..env.episode_steps() {
            policy.act(&obs, &mut actions)?;
            if let Some(t) = &trace {
                if t[0] == round && t[2] == step {
                    return trace_step(&env, t[1] as usize, &actions[t[1] as usize * 12..][..12]);
                }
            }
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

/// Plays the next control step of robot `i` of `env` with `action` on a copy of it, printing
/// every physics step.
fn trace_step(env: &AnymalEnv, i: usize, action: &[f32]) -> anyhow::Result<()> {
    let ctx = env.ctx();
    let mut r = env.robots()[i].clone();
    let targets = env.task().targets(ctx, &mut r, action);
    let model = &ctx.shared.robot.model;
    let mut sim = r.sim;
    println!("targets {:?}", targets.map(|t| (t * 100.0).round() / 100.0));
    let round = |x: &[f64]| {
        x.iter()
            .map(|t| (t * 100.0).round() / 100.0)
            .collect::<Vec<_>>()
    };
    println!("q {:?}", round(&sim.q[7..]));
    let mut v_before = sim.v.clone();
    sim.control_step_observed(&ctx.shared, &targets, |k, rep, v| {
        let (jmax, wmax) = (6..v.len())
            .map(|d| (d - 6, v[d]))
            .max_by(|x, y| x.1.abs().total_cmp(&y.1.abs()))
            .unwrap();
        println!(
            "physics step {k}: solver {} iterations, residual {:.2e}, converged {}; fastest \
             joint {jmax} {wmax:.1} rad/s (was {:.1}); base speed {:.2} m/s",
            rep.solve.iterations,
            rep.solve.residual,
            rep.solve.converged,
            v_before[6 + jmax],
            v[..3].iter().map(|x| x * x).sum::<f64>().sqrt()
        );
        v_before.copy_from_slice(v);
        for c in &rep.contacts {
            println!(
                "  contact {:?} body {} ({}) shape {} gap {:+.4} normal {:?} impulse {:?}",
                c.contact.kind,
                c.contact.body,
                model.joint(c.contact.body).name,
                c.contact.shape,
                c.contact.gap,
                round(c.contact.normal.as_slice()),
                c.impulse_local
                    .map(|x| (x * 1000.0).round() / 1000.0)
                    .as_slice()
            );
        }
        for l in &rep.limits {
            println!(
                "  limit joint {} upper {} gap {:+.4} impulse {:.3}",
                l.joint, l.upper, l.gap, l.impulse
            );
        }
    })?;
    Ok(())
}
