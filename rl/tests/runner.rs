//! Runner behaviour: checkpoints (bit-identical actions, clear errors on damage), resume equal
//! to an uninterrupted run, stop requests, run-directory contents, truncation bootstrapping,
//! the critic-only warm-up.

use rl::env::{StepBuffers, VecEnv};
use rl::envs::Pendulum;
use rl::mlp::Activation;
use rl::policy::Policy;
use rl::ppo::{LrSchedule, PolicyConfig, PpoConfig};
use rl::runner::{Runner, TrainConfig};
use rl::tensors::TensorFile;
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rl-runner-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn small_config(seed: u64, iterations: u64) -> TrainConfig {
    TrainConfig {
        seed,
        steps_per_env: 16,
        max_iterations: iterations,
        reward_scaling: true,
        checkpoint_every: 2,
        progress: false,
        policy: PolicyConfig {
            actor_hidden: vec![16, 16],
            critic_hidden: vec![16],
            activation: Activation::Elu,
            ..PolicyConfig::default()
        },
        ppo: PpoConfig {
            epochs: 2,
            minibatches: 2,
            ..PpoConfig::default()
        },
        ..TrainConfig::default()
    }
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn checkpoint_round_trip_gives_identical_actions() {
    let dir = tmp("ckpt");
    let mut r = Runner::new(Pendulum::new(8), small_config(3, 2)).unwrap();
    r.iterate();
    r.iterate();
    let ckpt = dir.join("c.safetensors");
    r.save_checkpoint(&ckpt).unwrap();
    let obs: Vec<f32> = (0..3 * 50)
        .map(|i| ((i * 13 % 17) as f32 - 8.0) / 3.0)
        .collect();
    let mut a0 = vec![0.0; 50];
    r.policy().act(&obs, &mut a0).unwrap();
    let mut p = Policy::load(&ckpt).unwrap();
    let mut a1 = vec![0.0; 50];
    p.act(&obs, &mut a1).unwrap();
    assert_eq!(bits(&a0), bits(&a1));
    // The normalization is applied: the actions differ from the raw actor's.
    assert!(r.obs_normalizer().stats.count > 0.0);
    // Export and reload.
    let export = dir.join("policy.safetensors");
    p.save(&export).unwrap();
    let mut q = Policy::load(&export).unwrap();
    let mut a2 = vec![0.0; 50];
    q.act(&obs, &mut a2).unwrap();
    assert_eq!(bits(&a0), bits(&a2));
    let f = TensorFile::read(&export).unwrap();
    assert_eq!(f.meta("format").unwrap(), "rl-policy-1");
    assert!(!f.contains("critic.layers.0.weight"));
    // Wrong sizes are errors.
    assert!(q.act(&obs[..4], &mut a2[..1]).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn damaged_checkpoints_give_clear_errors() {
    let dir = tmp("damaged");
    let r = Runner::new(Pendulum::new(4), small_config(1, 1)).unwrap();
    let ckpt = dir.join("c.safetensors");
    r.save_checkpoint(&ckpt).unwrap();
    let bytes = std::fs::read(&ckpt).unwrap();
    let trunc = dir.join("truncated.safetensors");
    std::fs::write(&trunc, &bytes[..bytes.len() / 2]).unwrap();
    let e = Policy::load(&trunc).unwrap_err().to_string();
    assert!(
        e.contains("truncated.safetensors") && e.contains("not a valid"),
        "{e}"
    );
    let e = Runner::from_checkpoint(Pendulum::new(4), &trunc)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("truncated.safetensors"), "{e}");
    let mut bad = bytes.clone();
    let n = bad.len();
    bad[n - 3] ^= 0x40;
    let corrupt = dir.join("corrupt.safetensors");
    std::fs::write(&corrupt, &bad).unwrap();
    let e = Policy::load(&corrupt).unwrap_err().to_string();
    assert!(
        e.contains("corrupt.safetensors") && e.contains("checksum"),
        "{e}"
    );
    std::fs::write(&corrupt, b"not a file at all").unwrap();
    assert!(Policy::load(&corrupt).is_err());
    // A checkpoint for another number of environments.
    let e = Runner::from_checkpoint(Pendulum::new(5), &ckpt)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("environments"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

fn all_tensors_equal(a: &TensorFile, b: &TensorFile) {
    assert_eq!(a.names(), b.names());
    for n in a.names() {
        assert_eq!(a.tensor(n), b.tensor(n), "tensor {n} differs");
    }
}

#[test]
fn resume_equals_uninterrupted_run() {
    let a = tmp("resume-a");
    let b = tmp("resume-b");
    let mut full = Runner::new(Pendulum::new(8), small_config(7, 4))
        .unwrap()
        .with_run_dir(&a)
        .unwrap();
    let s = full.train().unwrap();
    assert_eq!(s.iterations, 4);
    assert!(!s.interrupted);
    // Resume from the iteration-2 checkpoint in a fresh directory.
    std::fs::create_dir_all(b.join("checkpoints")).unwrap();
    std::fs::copy(
        a.join("checkpoints/iter_000002.safetensors"),
        b.join("checkpoints/latest.safetensors"),
    )
    .unwrap();
    let mut resumed = Runner::resume(Pendulum::new(8), &b).unwrap();
    assert_eq!(resumed.iteration(), 2);
    resumed.train().unwrap();
    assert_eq!(resumed.iteration(), 4);
    let fa = TensorFile::read(&a.join("checkpoints/iter_000004.safetensors")).unwrap();
    let fb = TensorFile::read(&b.join("checkpoints/iter_000004.safetensors")).unwrap();
    all_tensors_equal(&fa, &fb);
    assert_eq!(full.total_steps(), resumed.total_steps());
    assert_eq!(
        bits(full.model().actor.params()),
        bits(resumed.model().actor.params())
    );
    // A different seed gives a different run (the comparison above can fail).
    let mut other = Runner::new(Pendulum::new(8), small_config(8, 2)).unwrap();
    other.iterate();
    assert_ne!(
        bits(other.model().actor.params()),
        bits(full.model().actor.params())
    );
    std::fs::remove_dir_all(&a).ok();
    std::fs::remove_dir_all(&b).ok();
}

#[test]
fn stop_request_finishes_iteration_and_saves() {
    let dir = tmp("stop");
    let mut r = Runner::new(Pendulum::new(4), small_config(2, 10))
        .unwrap()
        .with_run_dir(&dir)
        .unwrap();
    r.stop_handle()
        .store(true, std::sync::atomic::Ordering::SeqCst);
    let s = r.train().unwrap();
    assert!(s.interrupted);
    assert_eq!(s.iterations, 1);
    let ckpt = s.checkpoint.unwrap();
    assert!(ckpt.ends_with("iter_000001.safetensors"));
    assert!(dir.join("checkpoints/latest.safetensors").exists());
    assert!(dir.join("policy.safetensors").exists());
    // No temporary files are left behind.
    for e in std::fs::read_dir(dir.join("checkpoints")).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp"), "{name}");
    }
    let resumed = Runner::resume(Pendulum::new(4), &dir).unwrap();
    assert_eq!(resumed.iteration(), 1);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn run_directory_contents() {
    let dir = tmp("rundir");
    let cfg = small_config(5, 3);
    let mut r = Runner::new(Pendulum::new(4), cfg.clone())
        .unwrap()
        .with_run_dir(&dir)
        .unwrap();
    r.train_with(|ctx| {
        let it = ctx.stats.iteration as f64;
        ctx.scalars.add("eval/custom", it * 10.0);
    })
    .unwrap();
    let text = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let back = TrainConfig::from_toml(&text).unwrap();
    assert_eq!(back.seed, cfg.seed);
    assert_eq!(back.policy, cfg.policy);
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 4, "{csv}");
    let header: Vec<&str> = lines[0].split(',').collect();
    for col in [
        "iteration",
        "train/mean_return",
        "policy/approx_kl",
        "policy/clip_fraction",
        "train/explained_variance",
        "policy/entropy",
        "loss/value",
        "loss/surrogate",
        "train/learning_rate",
        "policy/action_std",
        "env/fraction_upright",
        "eval/custom",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
    let k = header.iter().position(|c| *c == "eval/custom").unwrap();
    let last: Vec<&str> = lines[3].split(',').collect();
    assert_eq!(last[k], "30");
    let tb = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().contains("tfevents"))
        .unwrap();
    let (version, events) = rl::tensorboard::read_events(&tb).unwrap();
    assert_eq!(version, "brain.Event:2");
    assert_eq!(events.len(), 3);
    assert_eq!(events[2].0 as u64, r.total_steps());
    assert!(events[2]
        .1
        .iter()
        .any(|(t, v)| t == "eval/custom" && *v == 30.0));
    std::fs::remove_dir_all(&dir).ok();
}

/// One-dimensional test env: observation 0 while running; an episode is truncated after 3
/// steps with final observation 1.5, or terminated (instance 1) with final observation -2.
struct Stub {
    t: Vec<u32>,
}

impl VecEnv for Stub {
    fn num_envs(&self) -> usize {
        2
    }
    fn obs_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn reset(&mut self, _seed: u64, obs: &mut [f32]) {
        obs.fill(0.0);
        self.t = vec![0, 0];
    }
    fn step(&mut self, _actions: &[f32], out: StepBuffers<'_>) {
        for i in 0..2 {
            self.t[i] += 1;
            out.rewards[i] = 1.0;
            out.obs[i] = 0.0;
            let end = self.t[i] == 3;
            out.terminated[i] = end && i == 1;
            out.truncated[i] = end && i == 0;
            if end {
                out.final_obs[i] = if i == 0 { 1.5 } else { -2.0 };
                self.t[i] = 0;
            }
        }
    }
}

#[test]
fn truncation_bootstraps_with_final_observation_value() {
    let cfg = TrainConfig {
        normalize_obs: false,
        reward_scaling: false,
        steps_per_env: 6,
        progress: false,
        policy: PolicyConfig {
            actor_hidden: vec![4],
            critic_hidden: vec![4],
            ..PolicyConfig::default()
        },
        ppo: PpoConfig {
            gamma: 0.9,
            epochs: 1,
            minibatches: 1,
            schedule: LrSchedule::Fixed,
            ..PpoConfig::default()
        },
        ..TrainConfig::default()
    };
    let mut r = Runner::new(Stub { t: vec![0, 0] }, cfg).unwrap();
    // Value of the final observation under the critic used during collection.
    let critic = r.model().critic.clone();
    let mut ws = critic.workspace(1);
    let v_final = critic.forward(&mut ws, &[1.5]).unwrap()[0];
    r.iterate();
    let ro = r.rollout();
    for t in 0..6 {
        // [step][env]
        let (r0, r1) = (ro.rewards[t * 2], ro.rewards[t * 2 + 1]);
        let ended = t % 3 == 2;
        assert_eq!(ro.dones[t * 2], ended);
        assert_eq!(ro.dones[t * 2 + 1], ended);
        if ended {
            assert!((r0 - (1.0 + 0.9 * v_final)).abs() < 1e-6, "t {t}: {r0}");
        } else {
            assert_eq!(r0, 1.0);
        }
        assert_eq!(r1, 1.0, "terminations are not bootstrapped");
    }
    assert!(v_final.abs() > 1e-4, "the test needs a non-zero value");
}

/// A warm start puts the given actor and normalizer in place (the policy then acts as the
/// given actor does), refuses an actor of another shape, and is refused once training began.
#[test]
fn warm_start_takes_the_given_actor_and_normalizer() {
    let mut donor = Runner::new(Pendulum::new(4), small_config(9, 1)).unwrap();
    donor.iterate();
    let (actor, norm) = (donor.model().actor.clone(), donor.obs_normalizer().clone());
    let mut r = Runner::new(Pendulum::new(4), small_config(3, 1)).unwrap();
    assert_ne!(r.model().actor.params(), actor.params());
    r.warm_start(&actor, &norm).unwrap();
    assert_eq!(r.model().actor.params(), actor.params());
    assert_eq!(r.obs_normalizer(), &norm);
    let obs: Vec<f32> = (0..3 * 5).map(|i| (i as f32 - 7.0) / 4.0).collect();
    let (mut a, mut b) = (vec![0.0; 5], vec![0.0; 5]);
    r.policy().act(&obs, &mut a).unwrap();
    donor.policy().act(&obs, &mut b).unwrap();
    assert_eq!(bits(&a), bits(&b));

    let mut other = small_config(3, 1);
    other.policy.actor_hidden = vec![8];
    let wrong = Runner::new(Pendulum::new(4), other).unwrap();
    let e = r.warm_start(&wrong.model().actor, &norm).unwrap_err();
    assert!(e.to_string().contains("layers"), "{e}");

    r.iterate();
    let e = r.warm_start(&actor, &norm).unwrap_err();
    assert!(e.to_string().contains("first iteration"), "{e}");
}

/// `actor_warmup_iterations`: during the first iterations only the critic learns (the actor,
/// the action distribution and the learning rate are held), then PPO moves the actor as usual.
#[test]
fn the_actor_is_held_while_the_critic_warms_up() {
    let config = |warmup| TrainConfig {
        actor_warmup_iterations: warmup,
        checkpoint_every: 0,
        ..small_config(5, 10)
    };
    let mut r = Runner::new(Pendulum::new(4), config(2)).unwrap();
    let actor0 = r.model().actor.params().to_vec();
    let dist0 = r.model().dist.params().to_vec();
    let critic0 = r.model().critic.params().to_vec();
    let lr0 = r.ppo().lr;
    for _ in 0..2 {
        r.iterate();
        assert_eq!(r.model().actor.params(), &actor0[..], "actor held");
        assert_eq!(r.model().dist.params(), &dist0[..], "distribution held");
        assert_eq!(r.ppo().lr, lr0, "learning rate held");
    }
    assert_ne!(r.model().critic.params(), &critic0[..], "the critic learns");
    r.iterate();
    assert_ne!(
        r.model().actor.params(),
        &actor0[..],
        "the actor moves after the warm-up"
    );

    // Without a warm-up the first update already moves the actor.
    let mut plain = Runner::new(Pendulum::new(4), config(0)).unwrap();
    let a0 = plain.model().actor.params().to_vec();
    plain.iterate();
    assert_ne!(plain.model().actor.params(), &a0[..]);
}

/// After the critic's warm-up the adaptive schedule starts the actor's first update from its
/// `min_lr` (the held rate is kept until then); the fixed schedule keeps its rate.
#[test]
fn the_adaptive_rate_restarts_from_its_floor_when_the_actor_starts() {
    let (lr, min_lr) = (1e-2, 1e-5);
    let config = |schedule| {
        let mut c = TrainConfig {
            actor_warmup_iterations: 2,
            checkpoint_every: 0,
            ..small_config(5, 10)
        };
        c.ppo.lr = lr;
        c.ppo.schedule = schedule;
        c
    };
    let adaptive = LrSchedule::Adaptive {
        desired_kl: 0.01,
        min_lr,
        max_lr: 1e-1,
    };
    let mut r = Runner::new(Pendulum::new(4), config(adaptive)).unwrap();
    r.iterate();
    r.iterate();
    assert_eq!(r.ppo().lr, lr, "held during the warm-up");
    r.iterate();
    // The first actor update adapts at most once per minibatch step, by at most 1.5x.
    let steps = (r.config().ppo.epochs * r.config().ppo.minibatches) as i32;
    let bound = min_lr * 1.5f64.powi(steps);
    assert!(
        r.ppo().lr <= bound * (1.0 + 1e-12),
        "the first actor update starts from min_lr: lr {} > {bound}",
        r.ppo().lr
    );

    let mut fixed = Runner::new(Pendulum::new(4), config(LrSchedule::Fixed)).unwrap();
    for _ in 0..3 {
        fixed.iterate();
    }
    assert_eq!(fixed.ppo().lr, lr, "a fixed rate is kept");
}

/// `freeze_obs_norm`: the rollouts leave the observation normalizer as the warm start set it
/// (without the flag they update it), and the flag is written to the configuration only when
/// set.
#[test]
fn a_frozen_normalizer_keeps_the_warm_start_statistics() {
    let mut donor = Runner::new(Pendulum::new(4), small_config(9, 1)).unwrap();
    donor.iterate();
    let (actor, norm) = (donor.model().actor.clone(), donor.obs_normalizer().clone());
    for freeze in [true, false] {
        let config = TrainConfig {
            freeze_obs_norm: freeze,
            ..small_config(3, 1)
        };
        let mut r = Runner::new(Pendulum::new(4), config.clone()).unwrap();
        r.warm_start(&actor, &norm).unwrap();
        r.iterate();
        r.iterate();
        if freeze {
            assert_eq!(r.obs_normalizer(), &norm, "frozen statistics");
        } else {
            assert_ne!(
                r.obs_normalizer().stats,
                norm.stats,
                "the rollouts update them"
            );
        }
        let text = toml::to_string(&config).unwrap();
        assert_eq!(text.contains("freeze_obs_norm"), freeze, "{text}");
    }
}

/// A randomly initialized ELU network of `inputs` inputs, the `hidden` layers and one output.
fn random_mlp(
    inputs: usize,
    hidden: &[usize],
    rng: &mut rand_chacha::ChaCha8Rng,
) -> rl::mlp::Mlp<f32> {
    use rl::mlp::{Init, Mlp, MlpConfig};
    Mlp::<f32>::new(
        &MlpConfig::new(inputs, hidden, 1, Activation::Elu),
        Init::Orthogonal {
            hidden_gain: 1.4,
            output_gain: 1.0,
        },
        rng,
    )
    .unwrap()
}

/// `warm_start_prefix`: a policy trained on the first inputs of this run's observation acts
/// exactly as before whatever the appended inputs are (their first-layer weights are zero),
/// its distribution parameters and normalizer statistics are kept on the prefix, the appended
/// inputs take this run's first statistics floored at `min_var`; other layer sizes and wider
/// donors are refused.
#[test]
fn warm_start_prefix_keeps_the_policy_on_its_inputs() {
    use rand::SeedableRng;
    use rl::distribution::{ActionDistribution, Gaussian};
    use rl::normalizer::{ObsNormalizer, RunningMeanStd};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let donor_actor = random_mlp;
    let mut norm = ObsNormalizer::new(2, true, 5.0);
    norm.stats = RunningMeanStd {
        count: 1e6,
        mean: vec![0.3, -0.2],
        m2: vec![0.5e6, 2.0e6],
    };
    norm.refresh();
    let dist: Box<dyn ActionDistribution> = Box::new(Gaussian::new(1, 0.37, 0.01).unwrap());
    let mut donor = Policy::new(donor_actor(2, &[16, 16], &mut rng), dist, norm.clone());

    let mut r = Runner::new(Pendulum::new(4), small_config(3, 1)).unwrap();
    let here = r.obs_normalizer().stats.clone();
    r.warm_start_prefix(&donor, 0.25).unwrap();
    assert_eq!(r.model().dist.params(), donor.distribution().params());
    let stats = &r.obs_normalizer().stats;
    assert_eq!(stats.count, 1e6);
    assert_eq!(&stats.mean[..2], &norm.stats.mean[..]);
    assert!((stats.var(0) - 0.5).abs() < 1e-12 && (stats.var(1) - 2.0).abs() < 1e-12);
    assert_eq!(stats.mean[2], here.mean[2]);
    assert!((stats.var(2) - here.var(2).max(0.25)).abs() < 1e-12);
    let mut student = r.policy();
    for k in 0..20 {
        let x = k as f32 * 0.37;
        let obs = [x.sin(), x.cos() - 0.5, 7.0 * (x * 1.3).sin()];
        let (mut a, mut b) = ([0.0f32], [0.0f32]);
        student.act(&obs, &mut a).unwrap();
        donor.act(&obs[..2], &mut b).unwrap();
        assert!((a[0] - b[0]).abs() < 1e-5, "{obs:?}: {} vs {}", a[0], b[0]);
    }

    let gauss =
        || -> Box<dyn ActionDistribution> { Box::new(Gaussian::new(1, 0.37, 0.01).unwrap()) };
    let other = Policy::new(donor_actor(2, &[8], &mut rng), gauss(), norm.clone());
    let mut fresh = Runner::new(Pendulum::new(4), small_config(3, 1)).unwrap();
    let e = fresh.warm_start_prefix(&other, 0.25).unwrap_err();
    assert!(e.to_string().contains("layers"), "{e}");
    let wide = Policy::new(
        donor_actor(4, &[16, 16], &mut rng),
        gauss(),
        ObsNormalizer::new(4, true, 5.0),
    );
    let e = fresh.warm_start_prefix(&wide, 0.25).unwrap_err();
    assert!(e.to_string().contains("input prefix"), "{e}");
}

/// `warm_start_critic`: a critic trained on the first inputs of this run's observation gives
/// the same values whatever the appended inputs are; other hidden layers, wider critics and a
/// run that has started are refused.
#[test]
fn warm_start_critic_keeps_the_values_on_its_inputs() {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let critic = random_mlp;
    // small_config's critic: one hidden layer of 16; Pendulum observes 3 values.
    let donor = critic(2, &[16], &mut rng);
    let mut r = Runner::new(Pendulum::new(4), small_config(3, 1)).unwrap();
    r.warm_start_critic(&donor).unwrap();
    let (mut ws_run, mut ws_donor) = (r.model().critic.workspace(1), donor.workspace(1));
    for k in 0..20 {
        let x = k as f32 * 0.41;
        let obs = [x.sin(), x.cos() - 0.5, 5.0 * (x * 1.7).cos()];
        let v = r.model().critic.forward(&mut ws_run, &obs).unwrap()[0];
        let w = donor.forward(&mut ws_donor, &obs[..2]).unwrap()[0];
        assert!((v - w).abs() < 1e-6, "{obs:?}: {v} vs {w}");
    }
    // It is the critic the run trains: the first update moves it from there.
    let before = r.model().critic.params().to_vec();
    r.iterate();
    assert_ne!(r.model().critic.params(), &before[..]);
    let e = r.warm_start_critic(&donor).unwrap_err();
    assert!(e.to_string().contains("first iteration"), "{e}");

    let mut fresh = Runner::new(Pendulum::new(4), small_config(3, 1)).unwrap();
    let e = fresh
        .warm_start_critic(&critic(2, &[8], &mut rng))
        .unwrap_err();
    assert!(e.to_string().contains("layers"), "{e}");
    let e = fresh
        .warm_start_critic(&critic(4, &[16], &mut rng))
        .unwrap_err();
    assert!(e.to_string().contains("input prefix"), "{e}");
}
