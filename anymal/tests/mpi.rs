//! `anymal train` under `mpirun -n 2` (feature `mpi`):
//! `cargo test -p anymal --features mpi --test mpi`.
//!
//! - Two ranks train with no other change than the launcher: one run directory, written once
//!   by rank 0, recording the world size; the step count is both ranks' robots (`--envs` is
//!   robots per rank).
//! - Ranks started with different configurations refuse, naming the rank, and every rank
//!   exits non-zero before anything is written.
#![cfg(feature = "mpi")]

use std::path::Path;
use std::process::{Command, Output};

/// A short locomotion run: no evaluation, no replays.
const TINY: &str = "[eval]\nevery = 0\n";

fn mpirun(dir: &Path, ranks: &[&[&str]]) -> Output {
    let exe = env!("CARGO_BIN_EXE_anymal");
    let mut cmd = Command::new("mpirun");
    cmd.arg("--oversubscribe");
    for (i, args) in ranks.iter().enumerate() {
        if i > 0 {
            cmd.arg(":");
        }
        cmd.args(["-n", "1", exe]).args(*args);
    }
    cmd.current_dir(dir)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .output()
        .expect("mpirun (OpenMPI's openmpi-bin) must be installed for the tests of feature `mpi`")
}

fn text(o: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

const TRAIN: [&str; 11] = [
    "train",
    "--config",
    "tiny.toml",
    "--iterations",
    "2",
    "--steps-per-env",
    "8",
    "--run-dir",
    "run",
    "--envs",
    "4",
];

#[test]
fn two_ranks_train_into_one_run_directory() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY).unwrap();
    let out = mpirun(dir.path(), &[&TRAIN, &TRAIN]);
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert_eq!(
        t.matches("on each of 2 MPI ranks").count(),
        1,
        "rank 0 alone reports:\n{t}"
    );
    let run = dir.path().join("run");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("train_summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["world_size"], 2, "{summary}");
    // 2 ranks x 4 robots x 8 steps x 2 iterations.
    assert_eq!(summary["total_steps"], 128, "{summary}");
    let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        3,
        "a header and two rows, once:\n{csv}"
    );
    assert!(run.join("policy.safetensors").is_file());
    assert!(run.join("checkpoints/iter_000002.safetensors").is_file());
}

#[test]
fn ranks_with_different_configurations_all_fail() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY).unwrap();
    let mut other = TRAIN;
    other[10] = "8";
    let out = mpirun(dir.path(), &[&TRAIN, &other]);
    let t = text(&out);
    assert!(!out.status.success(), "{t}");
    assert!(
        t.matches("rank 1's configuration differs from rank 0's")
            .count()
            >= 2,
        "every rank says why:\n{t}"
    );
    assert!(!dir.path().join("run").exists(), "nothing written");
}
