//! Clones the self-righting teacher of a run (its `teacher.json`, with the run's `anymal.toml`)
//! into a fresh actor with other cloning settings, and evaluates the clone as `anymal eval`
//! does: `cargo run --release -p anymal --example clone_probe -- RUN_DIR [EPISODES]`, with the
//! environment variables `DEMO_EPISODES`, `DEMO_ROBOTS`, `EPOCHS`, `NOISE` overriding
//! `self_righting.teacher.{demo_episodes, demo_robots, epochs, demo_noise}`. For comparing
//! cloning recipes without searching the teacher again.

use anymal::config::Config;
use anymal::teacher::{clone_into, RollProgram};
use rand::SeedableRng;

fn var<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok()?.parse().ok()
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(args.get(1).expect("usage: clone_probe RUN_DIR"));
    let episodes: usize = args.get(2).map_or(Ok(1000), |a| a.parse())?;
    let path = dir.join("anymal.toml");
    let mut config = Config::from_toml(
        &std::fs::read_to_string(&path)?,
        &path.display().to_string(),
    )?;
    let program: RollProgram = serde_json::from_str(&std::fs::read_to_string(
        dir.join(anymal::teacher::PROGRAM_FILE),
    )?)?;
    let t = &mut config.self_righting.teacher;
    t.demo_episodes = var("DEMO_EPISODES").unwrap_or(t.demo_episodes);
    t.demo_robots = var("DEMO_ROBOTS").unwrap_or(t.demo_robots);
    t.epochs = var("EPOCHS").unwrap_or(t.epochs);
    t.demo_noise = var("NOISE").unwrap_or(t.demo_noise);
    println!(
        "clone: {} robots x {} episodes, noise {}, {} epochs",
        t.demo_robots, t.demo_episodes, t.demo_noise, t.epochs
    );
    let task = anymal::tasks::make(config.task, &config)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(config.train.seed);
    let model = rl::ppo::ActorCritic::new(
        task.obs_dim(),
        anymal::robot::NJ,
        &config.train.policy,
        &mut rng,
    )?;
    let mut actor = model.actor.clone();
    let mut norm = rl::normalizer::ObsNormalizer::new(
        task.obs_dim(),
        config.train.normalize_obs,
        config.train.obs_clip,
    );
    let start = std::time::Instant::now();
    let r = clone_into(&config, &program, &mut actor, &mut norm, &mut |_| {})?;
    println!(
        "teacher righted {:.1} % of its noisy episodes; fit {:.4} -> {:.4} on {} samples ({:.0} s)",
        100.0 * r.righted,
        r.fit.initial_loss,
        r.fit.final_loss,
        r.samples,
        start.elapsed().as_secs_f64()
    );
    let mut model = model;
    model.actor = actor;
    let mut policy = rl::policy::Policy::from_model(&model, &norm);
    let mut ev = anymal::eval::Evaluator::new(&config, task, 256)?;
    let report = ev.run(&mut policy, episodes, config.eval.seed, None);
    println!("{}", report.table());
    Ok(())
}
