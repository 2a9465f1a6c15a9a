//! `anymal bench`: simulation steps per second (one thread, and all threads through the
//! batched environment) and environment control steps per second with policy inference in the
//! loop, for a standing robot and a trotting-like joint pattern.

use anyhow::Result;
use anymal::config::Config;
use anymal::env::AnymalEnv;
use anymal::robot::NJ;
use rl::env::{StepBuffers, VecEnv};
use std::sync::Arc;
use std::time::Instant;

/// Options of `bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Robots in the batched environment.
    #[arg(long, default_value_t = 256)]
    pub envs: usize,
    /// Seconds of wall time per measurement.
    #[arg(long, default_value_t = 3.0)]
    pub seconds: f64,
    /// Policy for the inference measurement (run directory or checkpoint; default: a freshly
    /// initialized network of the default size).
    #[arg(long, value_name = "RUN_DIR|CHECKPOINT")]
    pub policy: Option<std::path::PathBuf>,
    /// Threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Task whose environment is measured, with its embedded defaults (locomotion,
    /// self-righting, stand-up); ignored with --policy, which brings its own.
    #[arg(long, value_name = "TASK")]
    pub task: Option<String>,
    /// Drive model, with its default parameters: pd, series_elastic or anydrive-lstm
    /// (default: the task's configured drive); ignored with --policy, which brings its own.
    #[arg(long, value_name = "MODEL")]
    pub actuator: Option<String>,
    /// Also write the results as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    pub json: Option<std::path::PathBuf>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Case {
    Standing,
    Walking,
}

/// Actions of the benchmark cases at control step `k` for robot `i`: zero (standing) or a
/// trot-like pattern (diagonal legs in phase, 2 Hz) that keeps the feet making and breaking
/// contact.
fn fill_actions(case: Case, k: u64, dt: f64, actions: &mut [f32]) {
    let n = actions.len() / NJ;
    for i in 0..n {
        for leg in 0..4 {
            let phase = if leg == 0 || leg == 3 {
                0.0
            } else {
                std::f64::consts::PI
            };
            let t = k as f64 * dt + i as f64 * 0.013;
            let s = (2.0 * std::f64::consts::PI * 2.0 * t + phase).sin();
            let a = &mut actions[i * NJ + 3 * leg..i * NJ + 3 * leg + 3];
            match case {
                Case::Standing => a.fill(0.0),
                Case::Walking => {
                    // Joint order per leg: LF, LH, RF, RH; HFE/KFE signs differ front/hind.
                    let front = leg == 0 || leg == 2;
                    let sign = if front { 1.0 } else { -1.0 };
                    a[0] = 0.0;
                    a[1] = (sign * 0.4 * s) as f32;
                    a[2] = (-sign * 0.6 * s.max(0.0)) as f32;
                }
            }
        }
    }
}

struct Measured {
    control_steps_per_s: f64,
    physics_steps_per_s: f64,
}

fn measure(
    env: &mut AnymalEnv,
    case: Case,
    seconds: f64,
    policy: Option<&mut rl::policy::Policy>,
) -> Measured {
    let n = env.num_envs();
    let od = env.obs_dim();
    let dec = env.ctx().config.env.decimation as f64;
    let dt = env.ctx().dt();
    let mut obs = vec![0.0; n * od];
    let mut fo = vec![0.0; n * od];
    let ad = env.action_dim();
    let mut act = vec![0.0f32; n * ad];
    let mut pol_act = vec![0.0f32; n * ad];
    let (mut rew, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    env.reset(3, &mut obs);
    let mut policy = policy;
    let mut step = |env: &mut AnymalEnv, k: u64, obs: &mut Vec<f32>| {
        if ad == NJ {
            fill_actions(case, k, dt, &mut act);
        } else {
            // The behaviour selector: each robot runs one behaviour for half a second, then
            // the next (standing: walking only).
            for (i, a) in act.iter_mut().enumerate() {
                *a = match case {
                    Case::Standing => 2.0,
                    Case::Walking => ((k / 50 + i as u64) % 3) as f32,
                };
            }
        }
        if let Some(p) = policy.as_deref_mut() {
            // Inference runs (its cost is what is measured); the scripted actions drive the
            // robots so that the physics is the same with and without it.
            p.act(obs, &mut pol_act).expect("sizes agree");
        }
        env.step(
            &act,
            StepBuffers {
                obs,
                rewards: &mut rew,
                terminated: &mut te,
                truncated: &mut tr,
                final_obs: &mut fo,
            },
        );
    };
    for k in 0..20 {
        step(env, k, &mut obs);
    }
    let start = Instant::now();
    let mut k = 0u64;
    while start.elapsed().as_secs_f64() < seconds {
        for _ in 0..10 {
            step(env, k, &mut obs);
            k += 1;
        }
    }
    let el = start.elapsed().as_secs_f64();
    let control = (k * n as u64) as f64 / el;
    Measured {
        control_steps_per_s: control,
        physics_steps_per_s: control * dec,
    }
}

/// Runs the benchmark.
pub fn bench(a: BenchArgs) -> Result<()> {
    if let Some(p) = &a.json {
        super::check_output_path("--json", p)?;
    }
    let threads = a.threads.unwrap_or_else(anymal::resources::cores);
    let task = a.task.as_deref().map(super::parse_task).transpose()?;
    let mut config = Config::for_task(task.unwrap_or_default());
    if let Some(m) = &a.actuator {
        config.actuator = super::actuator_named(m)?;
    }
    if !super::run::PLAY_SECONDS.contains(a.seconds) {
        anyhow::bail!(
            "--seconds {}: expected a duration {} s",
            a.seconds,
            super::run::PLAY_SECONDS
        );
    }
    // The flags checked as the fields they stand for, before anything is built.
    let mut flags = super::Flags::default();
    let mut checked = config.clone();
    checked.env.num_envs = a.envs;
    flags.set("--envs", "env.num_envs", a.envs);
    checked.train.threads = threads;
    flags.set("--threads", "train.threads", threads);
    flags.validate(&checked, "bench")?;
    let obs_dim = anymal::tasks::make(checked.task, &checked)?.obs_dim();
    flags.check_machine(
        &checked,
        anymal::resources::run_memory(obs_dim, a.envs.saturating_add(1), 0, 0),
        &["env.num_envs"],
    )?;
    // Measured inside the pool, as training steps its environment (the caller is a worker).
    super::run::with_pool(threads, move || measure_all(&a, config, threads))
}

/// Runs the measurements of [`bench`] (on the calling thread's pool) and prints them.
fn measure_all(a: &BenchArgs, mut config: Config, threads: usize) -> Result<()> {
    let mut policy = match &a.policy {
        Some(p) => {
            let src = super::run::resolve(p)?;
            config = src.config.clone();
            super::run::load_policy(&src)?.0
        }
        None => {
            let task = anymal::tasks::make(config.task, &config)?;
            let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
            let ac = rl::ppo::ActorCritic::new(
                task.obs_dim(),
                task.action_dim(),
                &config.train.policy,
                &mut rng,
            )?;
            let dist =
                rl::distribution::distribution_from_json(&ac.dist.to_json(), ac.dist.params())?;
            rl::policy::Policy::new(
                ac.actor.clone(),
                dist,
                rl::normalizer::ObsNormalizer::new(task.obs_dim(), true, 5.0),
            )
        }
    };
    let task = anymal::tasks::make(config.task, &config)?;
    println!(
        "anymal bench: ANYmal C, task {}, drive {}, physics dt {} s, {} physics steps per control step, {} threads, {} robots",
        config.task.name(), config.actuator.model_name(), config.env.physics_dt, config.env.decimation, threads, a.envs
    );
    println!(
        "{:<9} {:>22} {:>22} {:>24} {:>24}",
        "case",
        "physics/s (1 thread)",
        "physics/s (all)",
        "control/s (all)",
        "control/s +policy (all)"
    );
    let mut results = Vec::new();
    for case in [Case::Standing, Case::Walking] {
        let mut c1 = config.clone();
        c1.env.num_envs = 1;
        let mut single = AnymalEnv::new(c1, task.clone(), false)?;
        // One robot: rayon runs it on the calling thread.
        let one = measure(&mut single, case, a.seconds, None);
        let mut cn = config.clone();
        cn.env.num_envs = a.envs;
        let mut env = AnymalEnv::new(cn, Arc::clone(&task), false)?;
        let all = measure(&mut env, case, a.seconds, None);
        let with_policy = measure(&mut env, case, a.seconds, Some(&mut policy));
        let name = match case {
            Case::Standing => "standing",
            Case::Walking => "walking",
        };
        println!(
            "{:<9} {:>22.0} {:>22.0} {:>24.0} {:>24.0}",
            name,
            one.physics_steps_per_s,
            all.physics_steps_per_s,
            all.control_steps_per_s,
            with_policy.control_steps_per_s
        );
        results.push(serde_json::json!({
            "case": name,
            "physics_steps_per_s_single_thread": one.physics_steps_per_s,
            "physics_steps_per_s_all_threads": all.physics_steps_per_s,
            "control_steps_per_s_all_threads": all.control_steps_per_s,
            "control_steps_per_s_with_policy": with_policy.control_steps_per_s,
            "physics_steps_per_s_with_policy": with_policy.physics_steps_per_s,
        }));
    }
    if let Some(p) = &a.json {
        let v = serde_json::json!({
            "task": config.task.name(),
            "drive": config.actuator.model_name(),
            "threads": threads,
            "robots": a.envs,
            "results": results,
        });
        support::write_atomic(p, serde_json::to_string_pretty(&v)?.as_bytes())?;
    }
    Ok(())
}
