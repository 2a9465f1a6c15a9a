//! Runs only the self-righting teacher's search (no cloning, no PPO) and writes the program
//! and the configuration as a training run would (`teacher.json`, `anymal.toml`), so that
//! `teacher_eval OUT_DIR` evaluates it:
//! `cargo run --release -p anymal --example teacher_search -- OUT_DIR [CONFIG.toml]`.
//! Without `CONFIG.toml` the embedded self-righting defaults are searched.

use anymal::config::{Config, TaskKind};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let out = std::path::PathBuf::from(args.get(1).expect("usage: teacher_search OUT_DIR"));
    let config = match args.get(2) {
        Some(path) => Config::from_toml(&std::fs::read_to_string(path)?, path)?,
        None => Config::for_task(TaskKind::SelfRighting),
    };
    std::fs::create_dir_all(&out)?;
    std::fs::write(out.join("anymal.toml"), config.to_toml())?;
    let t = std::time::Instant::now();
    let program = anymal::teacher::search(&config, &mut |g| {
        println!(
            "stage {} generation {}: {} of {} good, elite score {:.3} ({:.0} s)",
            g.stage,
            g.index + 1,
            g.good,
            g.plays,
            g.elite_score,
            t.elapsed().as_secs_f64()
        );
    })?;
    std::fs::write(
        out.join(anymal::teacher::PROGRAM_FILE),
        serde_json::to_string_pretty(&program)?,
    )?;
    println!(
        "wrote {} ({:.0} s)",
        out.display(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
