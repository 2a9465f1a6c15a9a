//! Data-parallel PPO over MPI (feature `mpi`): `cargo test -p rl --features mpi --test mpi`.
//!
//! Each test here starts `mpirun -n 2` on this same test binary, running the `rank_*` test of
//! the same name (ignored otherwise: it only makes sense as one rank of two), and passes when
//! every rank exits 0. What the ranks check:
//! - one update on two ranks equals one update in one process on the union of their
//!   rollouts (every parameter, Adam's moments, the loss statistics), to 1e-6 relative;
//! - the observation normalizer and the reward scaler merge exactly (to 1e-12) into the
//!   statistics of the union;
//! - PPO on two ranks learns cart-pole like one process (the criterion of
//!   `tests/learning.rs`, on 8 environments per rank against 16 in one process);
//! - a stop asked on one rank stops both after the same iteration, and only rank 0 writes
//!   the run directory;
//! - ranks with different configurations refuse to start, on every rank, naming the rank.
#![cfg(feature = "mpi")]

mod common;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rl::comm::mpi::Mpi;
use rl::comm::{Communicator, SingleProcess};
use rl::envs::CartPole;
use rl::mlp::Activation;
use rl::normalizer::{ObsNormalizer, RewardScaler};
use rl::ppo::{ActorCritic, LrSchedule, PolicyConfig, Ppo, PpoConfig};
use rl::runner::Runner;
use rl::storage::Rollout;
use std::process::Command;

const WORKER: &str = "RL_MPI_RANK_TEST";

/// Runs the test `name` of this binary as two MPI ranks; panics with their output unless
/// both exit 0.
fn mpirun(name: &str) {
    let exe = std::env::current_exe().unwrap();
    let out = Command::new("mpirun")
        .args(["-n", "2", "--oversubscribe"])
        .arg(&exe)
        .args([
            name,
            "--exact",
            "--include-ignored",
            "--nocapture",
            "--test-threads",
            "1",
        ])
        .env(WORKER, "1")
        // OpenMPI refuses to start as root (CI machines) unless told.
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .output()
        .expect("mpirun (OpenMPI's openmpi-bin) must be installed for the tests of feature `mpi`");
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "mpirun -n 2 {name} failed:\n{text}");
    // The two ranks share one stdout, so libtest's pieces of a line ("test result: ", "ok")
    // may interleave; each rank's summary counts are one write, so they are what is counted.
    assert!(
        text.matches("1 passed; 0 failed").count() == 2,
        "both ranks must run {name}:\n{text}"
    );
}

/// The world of a rank test, or `None` when the test was not started by [`mpirun`].
fn world() -> Option<Mpi> {
    if std::env::var(WORKER).is_err() {
        eprintln!("skipped: one rank of an MPI test, started by the test beside it");
        return None;
    }
    let m = Mpi::init().expect("MPI initializes once per process");
    assert_eq!(m.size(), 2, "started as 2 ranks");
    Some(m)
}

fn small_policy() -> PolicyConfig {
    PolicyConfig {
        actor_hidden: vec![32, 32],
        critic_hidden: vec![32, 32],
        activation: Activation::Elu,
        init_std: 0.7,
        min_std: 0.05,
        actor_output_gain: 0.5,
        distribution: rl::ppo::DistributionConfig::Gaussian,
    }
}

/// A rollout of `envs x steps` samples with reproducible random contents (advantages and
/// returns filled in, as after GAE).
fn random_rollout(envs: usize, steps: usize, od: usize, ad: usize, seed: u64) -> Rollout {
    let mut r = Rollout::new(envs, steps, od, ad, ad);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut fill = |v: &mut Vec<f32>, lo: f32, hi: f32| {
        for x in v.iter_mut() {
            *x = rng.random_range(lo..hi);
        }
    };
    fill(&mut r.obs, -2.0, 2.0);
    fill(&mut r.actions, -1.0, 1.0);
    fill(&mut r.net_out, -1.0, 1.0);
    fill(&mut r.logp, -3.0, -1.0);
    fill(&mut r.values, -1.0, 1.0);
    fill(&mut r.advantages, -2.0, 3.0);
    fill(&mut r.returns, -1.5, 1.5);
    r
}

/// Samples `lo..hi` of `r` as a rollout of their own (one environment).
fn slice(r: &Rollout, lo: usize, hi: usize) -> Rollout {
    let (od, ad, dd) = (r.obs_dim, r.action_dim, r.dist_dim);
    let mut s = Rollout::new(1, hi - lo, od, ad, dd);
    s.obs.copy_from_slice(&r.obs[lo * od..hi * od]);
    s.actions.copy_from_slice(&r.actions[lo * ad..hi * ad]);
    s.net_out.copy_from_slice(&r.net_out[lo * dd..hi * dd]);
    s.logp.copy_from_slice(&r.logp[lo..hi]);
    s.values.copy_from_slice(&r.values[lo..hi]);
    s.advantages.copy_from_slice(&r.advantages[lo..hi]);
    s.returns.copy_from_slice(&r.returns[lo..hi]);
    s
}

fn max_rel(a: &[f32], b: &[f32]) -> f64 {
    let scale = b
        .iter()
        .fold(0.0f64, |m, &x| m.max(x.abs() as f64))
        .max(1e-12);
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).abs() / scale)
        .fold(0.0, f64::max)
}

#[test]
fn two_ranks_update_like_one_process() {
    mpirun("rank_update_equivalence");
}

#[test]
#[ignore = "one rank of two_ranks_update_like_one_process"]
fn rank_update_equivalence() {
    let Some(comm) = world() else { return };
    let (od, ad) = (7, 3);
    // Uneven shares: rank 0 holds 150 samples, rank 1 holds 106. The rollout policy is the
    // initial one (its means and log-probabilities), so the KL starts at 0.
    let mut union = random_rollout(1, 256, od, ad, 42);
    let (lo, hi) = if comm.rank() == 0 {
        (0, 150)
    } else {
        (150, 256)
    };
    let config = PpoConfig {
        epochs: 3,
        minibatches: 4,
        entropy_coef: 0.01,
        max_grad_norm: Some(0.5),
        lr: 3e-3,
        schedule: LrSchedule::Adaptive {
            desired_kl: 0.002,
            min_lr: 1e-5,
            max_lr: 1e-2,
        },
        ..PpoConfig::default()
    };
    let build = || {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let ac = ActorCritic::new(od, ad, &small_policy(), &mut rng).unwrap();
        let ppo = Ppo::new(config.clone(), &ac).unwrap();
        (ac, ppo)
    };
    // Two updates in a row, so that Adam's moments and the adaptive learning rate carry over.
    let (mut ac_d, mut ppo_d) = build();
    let (mut ac_s, mut ppo_s) = build();
    let mut ws = ac_s.actor.workspace(256);
    union
        .net_out
        .copy_from_slice(ac_s.actor.forward(&mut ws, &union.obs).unwrap());
    ac_s.dist
        .log_prob(&union.net_out, &union.actions, &mut union.logp);
    let start = ac_s.actor.params().to_vec();
    let mut rng_d = ChaCha8Rng::seed_from_u64(9);
    let mut rng_s = ChaCha8Rng::seed_from_u64(9);
    for round in 0..2 {
        let mut local = slice(&union, lo, hi);
        let mut all = slice(&union, 0, 256);
        let sd = ppo_d.update_distributed(&mut ac_d, &mut local, &mut rng_d, &comm);
        let ss = ppo_s.update_distributed(&mut ac_s, &mut all, &mut rng_s, &SingleProcess);
        for (what, a, b) in [
            ("actor", ac_d.actor.params(), ac_s.actor.params()),
            ("critic", ac_d.critic.params(), ac_s.critic.params()),
            ("log std", ac_d.dist.params(), ac_s.dist.params()),
            (
                "Adam m (actor)",
                ppo_d.adam_actor.moments().0,
                ppo_s.adam_actor.moments().0,
            ),
            (
                "Adam v (critic)",
                ppo_d.adam_critic.moments().1,
                ppo_s.adam_critic.moments().1,
            ),
        ] {
            let e = max_rel(a, b);
            assert!(
                e < 1e-6,
                "rank {} round {round}: {what} differs by {e:e}",
                comm.rank()
            );
        }
        for (what, a, b) in [
            ("KL", sd.approx_kl, ss.approx_kl),
            ("surrogate", sd.surrogate_loss, ss.surrogate_loss),
            ("value loss", sd.value_loss, ss.value_loss),
            ("entropy", sd.entropy, ss.entropy),
            ("clip fraction", sd.clip_fraction, ss.clip_fraction),
            ("grad norm", sd.grad_norm, ss.grad_norm),
            ("learning rate", sd.learning_rate, ss.learning_rate),
            (
                "explained variance",
                sd.explained_variance,
                ss.explained_variance,
            ),
        ] {
            assert!(
                (a - b).abs() <= 1e-6 * b.abs().max(1e-3),
                "rank {} round {round}: {what} {a} against {b}",
                comm.rank()
            );
        }
        // The step itself, not only the parameters, agrees.
        let step = |p: &[f32]| -> Vec<f32> { p.iter().zip(&start).map(|(a, b)| a - b).collect() };
        let e = max_rel(&step(ac_d.actor.params()), &step(ac_s.actor.params()));
        assert!(
            e < 1e-4,
            "rank {} round {round}: the actor's change differs by {e:e}",
            comm.rank()
        );
        // The advantages were normalized with the union's statistics.
        let e = max_rel(&local.advantages, &all.advantages[lo..hi]);
        assert!(e < 1e-6, "advantages differ by {e:e}");
        eprintln!(
            "rank {} round {round}: equal; KL {:.3e}, lr {:.3e}, all-reduce time {:.4} s",
            comm.rank(),
            sd.approx_kl,
            sd.learning_rate,
            comm.seconds()
        );
    }
}

#[test]
fn two_ranks_merge_statistics_exactly() {
    mpirun("rank_statistics_merge");
}

#[test]
#[ignore = "one rank of two_ranks_merge_statistics_exactly"]
fn rank_statistics_merge() {
    let Some(comm) = world() else { return };
    let d = 5;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    // Three steps of (rank 0: 6 rows, rank 1: 4 rows), offset and scaled per component.
    let steps: Vec<Vec<f32>> = (0..3)
        .map(|_| {
            (0..10 * d)
                .map(|i| 100.0 + (i % d) as f32 * rng.random_range(-3.0..3.0))
                .collect()
        })
        .collect();
    let mut dist = ObsNormalizer::new(d, true, 5.0);
    let mut single = ObsNormalizer::new(d, true, 5.0);
    for x in &steps {
        let mine = if comm.rank() == 0 {
            &x[..6 * d]
        } else {
            &x[6 * d..]
        };
        dist.update_across(mine, &comm);
        single.update(x);
    }
    assert_eq!(dist.stats.count, 30.0);
    for i in 0..d {
        let (a, b) = (dist.stats.mean[i], single.stats.mean[i]);
        assert!(
            (a - b).abs() <= 1e-12 * b.abs(),
            "mean {i}: {a} against {b}"
        );
        let (a, b) = (dist.stats.var(i), single.stats.var(i));
        assert!((a - b).abs() <= 1e-12 * b, "variance {i}: {a} against {b}");
    }
    // The reward scaler: 3 environments on rank 0, 2 on rank 1, against 5 in one process.
    let mine = if comm.rank() == 0 { 0..3 } else { 3..5 };
    let mut sd = RewardScaler::new(mine.len(), 0.9);
    let mut ss = RewardScaler::new(5, 0.9);
    for t in 0..4 {
        let mut all: Vec<f32> = (0..5).map(|i| (i * 3 + t) as f32 * 0.5 - 1.0).collect();
        let done: Vec<bool> = (0..5).map(|i| (i + t) % 3 == 0).collect();
        let mut part = all[mine.clone()].to_vec();
        sd.scale_across(&mut part, &done[mine.clone()], &comm);
        ss.scale(&mut all, &done);
        for (a, b) in part.iter().zip(&all[mine.clone()]) {
            assert!(
                (a - b).abs() <= 1e-6 * b.abs().max(1.0),
                "scaled reward {a} against {b}"
            );
        }
    }
    let (a, b) = (sd.stats.var(0), ss.stats.var(0));
    assert!(
        (a - b).abs() <= 1e-12 * b,
        "return variance {a} against {b}"
    );
}

#[test]
fn two_ranks_learn_cartpole() {
    mpirun("rank_cartpole");
}

#[test]
#[ignore = "one rank of two_ranks_learn_cartpole"]
fn rank_cartpole() {
    let Some(comm) = world() else { return };
    let cfg = common::cartpole_config(1);
    let runner = Runner::new(CartPole::new(8), cfg.clone()).unwrap();
    let mut runner = runner.with_communicator(Box::new(comm), None).unwrap();
    let (rank, size) = runner.rank_and_size();
    assert_eq!(size, 2);
    let mut reached = None;
    while runner.iteration() < cfg.max_iterations {
        let s = runner.iterate();
        // Both ranks hold the same networks after every update.
        let mut sum: Vec<f64> = runner.model().actor.params()[..64]
            .iter()
            .map(|&x| x as f64)
            .collect();
        let mine = sum.clone();
        runner.communicator().all_reduce_sum(&mut sum);
        for (a, b) in sum.iter().zip(&mine) {
            assert!(
                (a - 2.0 * b).abs() <= 1e-6 * b.abs().max(1e-6),
                "ranks diverged"
            );
        }
        // Rank 0 evaluates; every rank follows its decision.
        let mut verdict = [0.0];
        if rank == 0 && s.max_length >= 500 {
            let mut policy = runner.policy();
            let (_, min_len) = common::evaluate(CartPole::new(10), &mut policy, 2001, 50);
            verdict[0] = f64::from(u8::from(min_len >= 500));
        }
        runner.communicator().broadcast(&mut verdict);
        if verdict[0] > 0.0 {
            reached = Some(s.total_steps);
            break;
        }
    }
    let steps = reached.unwrap_or_else(|| {
        panic!(
            "rank {rank}: two ranks did not balance cart-pole within {} steps",
            runner.total_steps()
        )
    });
    eprintln!("rank {rank}: cart-pole balanced after {steps} steps over both ranks");
    assert!(steps <= 100_000);
}

#[test]
fn a_stop_on_one_rank_stops_both() {
    mpirun("rank_stop");
}

#[test]
#[ignore = "one rank of a_stop_on_one_rank_stops_both"]
fn rank_stop() {
    let Some(comm) = world() else { return };
    // Rank 0 makes the directory and tells rank 1 its name through a broadcast of its length
    // and bytes (every rank must log to the same place).
    let tmp = (comm.rank() == 0).then(|| tempfile::tempdir().unwrap());
    let mut name: Vec<f64> = tmp
        .as_ref()
        .map(|t| t.path().to_string_lossy().bytes().map(f64::from).collect())
        .unwrap_or_default();
    let mut len = [name.len() as f64];
    comm.broadcast(&mut len);
    name.resize(len[0] as usize, 0.0);
    comm.broadcast(&mut name);
    let dir = std::path::PathBuf::from(
        String::from_utf8(name.iter().map(|&b| b as u8).collect()).unwrap(),
    );
    let mut cfg = common::cartpole_config(1);
    cfg.max_iterations = 50;
    cfg.steps_per_env = 16;
    let runner = Runner::new(CartPole::new(4), cfg).unwrap();
    let runner = runner.with_communicator(Box::new(comm), None).unwrap();
    let rank = runner.rank_and_size().0;
    let mut runner = runner.with_run_dir(&dir.join("run")).unwrap();
    let stop = runner.stop_handle();
    // Rank 1 alone asks to stop after its third iteration.
    let summary = runner
        .train_with(|ctx| {
            if rank == 1 && ctx.stats.iteration == 3 {
                stop.store(true, std::sync::atomic::Ordering::SeqCst);
            }
        })
        .unwrap();
    assert!(summary.interrupted, "rank {rank}: not interrupted");
    assert_eq!(summary.iterations, 3, "rank {rank}");
    let mut flag = [0.0];
    runner.communicator().all_reduce_sum(&mut flag); // both ranks got here
    if rank == 0 {
        let ckpt = summary.checkpoint.expect("rank 0 checkpoints");
        assert!(
            ckpt.ends_with("iter_000003.safetensors"),
            "{}",
            ckpt.display()
        );
        assert!(dir.join("run/policy.safetensors").is_file());
        let rows = std::fs::read_to_string(dir.join("run/metrics.csv")).unwrap();
        assert_eq!(
            rows.lines().count(),
            4,
            "one header and three rows, written once"
        );
    } else {
        assert!(summary.checkpoint.is_none(), "only rank 0 writes");
    }
}

#[test]
fn different_configurations_refuse_to_start() {
    mpirun("rank_config_mismatch");
}

#[test]
#[ignore = "one rank of different_configurations_refuse_to_start"]
fn rank_config_mismatch() {
    let Some(comm) = world() else { return };
    let rank = comm.rank();
    let mut cfg = common::cartpole_config(1);
    if rank == 1 {
        cfg.steps_per_env = 64;
    }
    let runner = Runner::new(CartPole::new(4), cfg).unwrap();
    let err = match runner.with_communicator(Box::new(comm), None) {
        Ok(_) => panic!("rank {rank}: started with a configuration unlike rank 0's"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.contains("rank 1's configuration differs from rank 0's"),
        "rank {rank}: {err}"
    );
}
