//! No run loses or duplicates data: the environment's saved state restores bit-identically;
//! `anymal train` stopped halfway and resumed gives the metrics of an uninterrupted run, bit
//! for bit (locomotion and self-righting); SIGTERM finishes the iteration, saves a checkpoint and
//! exits with code 130; after SIGKILL `--resume` logs each iteration exactly once (metrics.csv
//! and TensorBoard); a checkpoint of another network is refused (exit 2); a lone checkpoint
//! file plays and evaluates with the configuration it carries.

use anymal::config::{Config, TaskKind};
use anymal::env::AnymalEnv;
use rl::env::{StepBuffers, VecEnv};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

mod common;
use common::{anymal, ok};

/// A tiny training configuration: 4 robots, 8 steps per iteration, small networks, a
/// checkpoint every 2 iterations, a short evaluation every 2.
const TINY: &str = r#"
[env]
num_envs = 4
episode_s = 1.0

[train]
steps_per_env = 8
checkpoint_every = 2
threads = 1

[train.policy]
actor_hidden = [16]
critic_hidden = [16]

[eval]
every = 2
episodes = 2
episode_s = 0.2

# A small teacher (anymal::teacher): a self-righting run starts from its clone.
[self_righting.teacher]
population = 8
roll_generations = 1
task_generations = 1
demo_robots = 4
demo_episodes = 1
epochs = 2
minibatch = 64

# The behaviour selector: its estimate in the loop from iteration 2, small regressions.
[selector.estimator]
warmup_iterations = 1
samples = 64
minibatch = 32
"#;

fn tmp(name: &str) -> PathBuf {
    let d = common::fresh_dir("resume", name);
    std::fs::write(d.join("tiny.toml"), TINY).unwrap();
    d
}

/// The rows of `metrics.csv` without the wall-clock columns (`perf/*`).
fn rows(run: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            l.split(',')
                .zip(&header)
                .filter(|(_, h)| !h.starts_with("perf/"))
                .map(|(v, _)| v)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

/// The `iteration` column of complete rows (0 rows while the file does not exist).
fn logged_iterations(run: &Path) -> Vec<u64> {
    let Ok(text) = std::fs::read_to_string(run.join("metrics.csv")) else {
        return Vec::new();
    };
    text.split_inclusive('\n')
        .skip(1)
        .filter(|l| l.ends_with('\n'))
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

/// Steps of every TensorBoard scalar event of the run, over all its files, sorted.
fn event_steps(run: &Path) -> Vec<i64> {
    let mut steps: Vec<i64> = rl::tensorboard::event_files(run)
        .unwrap()
        .iter()
        .flat_map(|f| rl::tensorboard::read_events(f).unwrap().1)
        .map(|e| e.0)
        .collect();
    steps.sort_unstable();
    steps
}

fn checkpoint_iteration(path: &Path) -> u64 {
    let file = rl::tensors::TensorFile::read(path).unwrap();
    let state: serde_json::Value = file.meta_json("train_state").unwrap();
    state["iteration"].as_u64().unwrap()
}

/// Trains `iterations` straight in `full`, and half of them then `--resume` to all of them in
/// `half`; returns both run directories.
fn straight_and_resumed(dir: &Path, task: &str, iterations: u64) -> (PathBuf, PathBuf) {
    let n = iterations.to_string();
    let h = (iterations / 2).to_string();
    let common = ["train", "--task", task, "--config", "tiny.toml", "--quiet"];
    let full = [&common[..], &["--iterations", &n, "--run-dir", "full"]].concat();
    ok(&anymal(&full, dir));
    let half = [&common[..], &["--iterations", &h, "--run-dir", "half"]].concat();
    ok(&anymal(&half, dir));
    let text = ok(&anymal(
        &["train", "--resume", "half", "--iterations", &n, "--quiet"],
        dir,
    ));
    assert!(text.contains(&format!("(iteration {h})")), "{text}");
    (dir.join("full"), dir.join("half"))
}

/// Locomotion on the default ANYdrive LSTM: 4 iterations straight equal 2 then `--resume` to
/// 4, row for row and bit for bit (the evaluations included); a resumed run that reset the
/// robots would differ. A lone copy of the checkpoint plays and evaluates; a run whose
/// anymal.toml asks for another network refuses to resume (exit 2).
#[test]
fn locomotion_resumes_bit_identically_and_a_lone_checkpoint_plays() {
    let dir = tmp("loco");
    let (full, half) = straight_and_resumed(&dir, "locomotion", 4);
    let (a, b) = (rows(&full), rows(&half));
    assert_eq!(a.len(), 4);
    assert_eq!(a, b);
    assert_eq!(event_steps(&full), event_steps(&half));

    // A lone checkpoint, copied out of its run directory.
    let lone = dir.join("lone");
    std::fs::create_dir_all(&lone).unwrap();
    std::fs::copy(
        half.join("checkpoints/latest.safetensors"),
        lone.join("ckpt.safetensors"),
    )
    .unwrap();
    let text = ok(&anymal(
        &[
            "play",
            "ckpt.safetensors",
            "--seconds",
            "0.3",
            "--record",
            "r.html",
        ],
        &lone,
    ));
    assert!(text.contains("simulated"), "{text}");
    assert!(lone.join("r.html").is_file());
    let text = ok(&anymal(
        &[
            "eval",
            "ckpt.safetensors",
            "--episodes",
            "2",
            "--seconds",
            "0.3",
        ],
        &lone,
    ));
    assert!(lone.join("eval.json").is_file(), "{text}");
    let out = anymal(
        &[
            "play",
            "ckpt.safetensors",
            "--task",
            "self-righting",
            "--seconds",
            "0.1",
        ],
        &lone,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is a `locomotion` policy"));

    // Another network in the run's configuration: refused, nothing changed.
    let toml = half.join("anymal.toml");
    let text = std::fs::read_to_string(&toml).unwrap();
    assert!(text.contains("actor_hidden = [16]"), "{text}");
    std::fs::write(
        &toml,
        text.replace("actor_hidden = [16]", "actor_hidden = [32, 16]"),
    )
    .unwrap();
    let before = std::fs::read(half.join("metrics.csv")).unwrap();
    let out = anymal(&["train", "--resume", "half", "--iterations", "6"], &dir);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("`train.policy.actor_hidden`") && err.contains("[32, 16]"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert_eq!(std::fs::read(half.join("metrics.csv")).unwrap(), before);
    std::fs::remove_dir_all(&dir).ok();
}

/// A recovery task (self-righting) resumes bit-identically too, and its lone checkpoint plays
/// as a self-righting policy.
#[test]
fn self_righting_resumes_bit_identically() {
    let dir = tmp("righting");
    let (full, half) = straight_and_resumed(&dir, "self-righting", 4);
    let (a, b) = (rows(&full), rows(&half));
    assert_eq!(a.len(), 4);
    assert_eq!(a, b);
    // Both fresh runs started from the same cloned teacher, written beside the run.
    let teacher = std::fs::read_to_string(full.join("teacher.json")).unwrap();
    let program: anymal::teacher::RollProgram = serde_json::from_str(&teacher).unwrap();
    assert!(program.frequency.is_finite() && program.offset.iter().all(|x| x.is_finite()));
    assert_eq!(
        std::fs::read_to_string(half.join("teacher.json")).unwrap(),
        teacher
    );
    let lone = dir.join("lone");
    std::fs::create_dir_all(&lone).unwrap();
    std::fs::copy(
        half.join("checkpoints/iter_000004.safetensors"),
        lone.join("c.safetensors"),
    )
    .unwrap();
    ok(&anymal(
        &[
            "play",
            "c.safetensors",
            "--task",
            "self-righting",
            "--fall",
            "back",
            "--seconds",
            "0.2",
        ],
        &lone,
    ));
    std::fs::remove_dir_all(&dir).ok();
}

/// The behaviour selector: 4 iterations straight equal 2 then `--resume` to 4, row for row
/// (the estimator's loss, the choices and the evaluations included), and the two runs write
/// the same height estimator (weights and normalization): its weights, optimizer and sampling
/// generator and every robot's replay memory are in the checkpoint.
#[test]
fn the_behaviour_selector_resumes_bit_identically() {
    let dir = tmp("selector");
    let (full, half) = straight_and_resumed(&dir, "behavior-selector", 4);
    let (a, b) = (rows(&full), rows(&half));
    assert_eq!(a.len(), 4);
    assert_eq!(a, b);
    // The same estimator (the file's metadata order is the writer's, so compare contents).
    let est = |run: &Path| {
        anymal::estimator::HeightEstimator::load(&run.join("policy.estimator.safetensors")).unwrap()
    };
    let (e1, e2) = (est(&full), est(&half));
    assert_eq!(e1.regressor.mlp.params(), e2.regressor.mlp.params());
    assert_eq!(e1.norm.stats, e2.norm.stats);
    std::fs::remove_dir_all(&dir).ok();
}

/// The saved environment state restores every robot exactly: a fresh environment loaded
/// with it steps bit-identically to the original (locomotion on the LSTM drive, with
/// staggered episodes and resets along the way; and with domain randomisation, whose drawn
/// friction, added mass and push timer are restored); without the load it does not. States of
/// another task or robot count are refused.
#[test]
fn the_environment_state_restores_bit_identically() {
    for (task, randomized) in [
        (TaskKind::Locomotion, false),
        (TaskKind::SelfRighting, false),
        (TaskKind::Locomotion, true),
    ] {
        let mut config = Config::for_task(task);
        config.randomization.enabled = randomized;
        config.randomization.push_interval_s = 0.07;
        config.env.num_envs = 3;
        config.env.episode_s = 0.3;
        let make = |c: &Config| {
            let t = anymal::tasks::make(c.task, c).unwrap();
            AnymalEnv::new(c.clone(), t, true).unwrap()
        };
        let mut a = make(&config);
        let (n, od) = (a.num_envs(), a.obs_dim());
        let mut bufs = Bufs::new(n, od);
        a.reset(5, &mut bufs.obs);
        a.on_iteration(0);
        for t in 0..23 {
            a.step(&actions(n, t), bufs.out());
        }
        let saved = a.save_state().unwrap();
        let expected = run(&mut a, n, od, 23);

        let mut b = make(&config);
        b.reset(99, &mut vec![0.0; n * od]);
        b.load_state(&saved).unwrap();
        assert_eq!(b.save_state().unwrap(), saved, "{task:?}");
        assert_eq!(run(&mut b, n, od, 23), expected, "{task:?}");

        let mut c = make(&config);
        c.reset(5, &mut vec![0.0; n * od]);
        c.on_iteration(0);
        assert_ne!(
            run(&mut c, n, od, 23),
            expected,
            "{task:?}: the state matters"
        );

        let mut other = config.clone();
        other.env.num_envs = 2;
        let e = make(&other).load_state(&saved).unwrap_err().to_string();
        assert!(e.contains("3 robots"), "{e}");
        assert!(make(&config).load_state(&saved[..saved.len() / 2]).is_err());
    }
    let loco = Config::for_task(TaskKind::Locomotion);
    let mut righting = Config::for_task(TaskKind::SelfRighting);
    righting.env.num_envs = loco.env.num_envs;
    let state = AnymalEnv::new(
        loco.clone(),
        anymal::tasks::make(loco.task, &loco).unwrap(),
        true,
    )
    .unwrap()
    .save_state()
    .unwrap();
    let e = AnymalEnv::new(
        righting.clone(),
        anymal::tasks::make(righting.task, &righting).unwrap(),
        true,
    )
    .unwrap()
    .load_state(&state)
    .unwrap_err()
    .to_string();
    assert!(e.contains("task `locomotion`"), "{e}");
}

struct Bufs {
    obs: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    final_obs: Vec<f32>,
}

impl Bufs {
    fn new(n: usize, od: usize) -> Self {
        Self {
            obs: vec![0.0; n * od],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            final_obs: vec![0.0; n * od],
        }
    }
    fn out(&mut self) -> StepBuffers<'_> {
        StepBuffers {
            obs: &mut self.obs,
            rewards: &mut self.rewards,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            final_obs: &mut self.final_obs,
        }
    }
}

fn actions(n: usize, t: usize) -> Vec<f32> {
    (0..n * 12)
        .map(|k| (0.37 * (k + 7 * t) as f32).sin())
        .collect()
}

/// Steps `steps` times; the bits of every observation, reward and flag.
fn run(env: &mut AnymalEnv, n: usize, od: usize, steps: usize) -> Vec<u32> {
    let mut bufs = Bufs::new(n, od);
    let mut out = Vec::new();
    for t in 0..steps {
        env.step(&actions(n, 100 + t), bufs.out());
        out.extend(bufs.obs.iter().map(|x| x.to_bits()));
        out.extend(bufs.rewards.iter().map(|x| x.to_bits()));
        out.extend(bufs.terminated.iter().map(|&x| u32::from(x)));
        out.extend(bufs.truncated.iter().map(|&x| u32::from(x)));
    }
    out
}

/// Starts a long `anymal train` in `dir` and waits until it has logged `rows` iterations.
fn start_training(dir: &Path, rows: usize) -> std::process::Child {
    let child = Command::new(env!("CARGO_BIN_EXE_anymal"))
        .args([
            "train",
            "--config",
            "tiny.toml",
            "--iterations",
            "100000",
            "--eval-every",
            "0",
            "--run-dir",
            "run",
            "--quiet",
        ])
        .current_dir(dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while logged_iterations(&dir.join("run")).len() < rows {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "training logs nothing"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

fn signal(child: &std::process::Child, name: &str) {
    let status = Command::new("kill")
        .args([name, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

/// SIGTERM (what `timeout`, Slurm and Kubernetes send): the run finishes its iteration, saves
/// a checkpoint of it and exits with code 130; `--resume` continues from there.
#[test]
fn sigterm_saves_a_checkpoint_and_exits_130() {
    let dir = tmp("sigterm");
    let child = start_training(&dir, 3);
    signal(&child, "-TERM");
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(130),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("stopped after"), "{stdout}");
    assert!(stdout.contains("--resume"), "{stdout}");
    let run = dir.join("run");
    let logged = logged_iterations(&run);
    let k = logged.len() as u64;
    assert!(k >= 3);
    assert_eq!(logged, (1..=k).collect::<Vec<_>>());
    assert_eq!(
        checkpoint_iteration(&run.join("checkpoints/latest.safetensors")),
        k
    );
    assert!(run
        .join(format!("checkpoints/iter_{k:06}.safetensors"))
        .is_file());
    let more = (k + 1).to_string();
    ok(&anymal(
        &["train", "--resume", "run", "--iterations", &more, "--quiet"],
        &dir,
    ));
    assert_eq!(logged_iterations(&run), (1..=k + 1).collect::<Vec<_>>());
    std::fs::remove_dir_all(&dir).ok();
}

/// SIGKILL at an arbitrary moment, then `--resume`: metrics.csv and the TensorBoard files hold
/// each iteration exactly once (those logged after the last checkpoint are logged again by the
/// resumed run, not twice).
#[test]
fn after_sigkill_resume_logs_each_iteration_once() {
    let dir = tmp("sigkill");
    let mut child = start_training(&dir, 5);
    signal(&child, "-KILL");
    let status = child.wait().unwrap();
    assert_eq!(status.code(), None, "killed");
    let run = dir.join("run");
    let k = logged_iterations(&run).len() as u64;
    // The kill may fall between writing `iter_N` and `latest` (both atomic renames): resume
    // takes the newest of them, so the expected iteration is the newest numbered file's.
    let newest_numbered = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().ok()?;
            name.strip_prefix("iter_")?
                .strip_suffix(".safetensors")?
                .parse::<u64>()
                .ok()
        })
        .max()
        .unwrap_or(0);
    let ckpt =
        checkpoint_iteration(&run.join("checkpoints/latest.safetensors")).max(newest_numbered);
    assert!(ckpt >= 4 && ckpt <= k, "checkpoint {ckpt}, logged {k}");
    let n = k + 3;
    let text = ok(&anymal(
        &[
            "train",
            "--resume",
            "run",
            "--iterations",
            &n.to_string(),
            "--quiet",
        ],
        &dir,
    ));
    assert!(text.contains(&format!("(iteration {ckpt})")), "{text}");
    assert_eq!(logged_iterations(&run), (1..=n).collect::<Vec<_>>());
    let per_iteration = 4 * 8;
    assert_eq!(
        event_steps(&run),
        (1..=n as i64)
            .map(|i| i * per_iteration)
            .collect::<Vec<_>>()
    );
    std::fs::remove_dir_all(&dir).ok();
}
