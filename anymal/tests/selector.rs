//! The behaviour selector (the recovery controller, the seed's Algorithm 1): its observation
//! layout, the warm-up switch between the true and the estimated height, the frozen
//! behaviours acting on the robot, the replay memory of the height estimator, the estimator
//! on a known function, a smoke test of the training loop, and behaviours that do not fit.

#![allow(clippy::needless_range_loop)]

use anymal::config::{Config, TaskKind};
use anymal::env::AnymalEnv;
use anymal::estimator::{self, HeightEstimator};
use anymal::robot::{NJ, NOMINAL_JOINTS};
use anymal::selector::{Behavior, Selector, OBS_DIM};
use anymal::task::Task;
use rl::env::VecEnv;
use std::sync::Arc;

fn config(n: usize) -> Config {
    let mut c = Config::for_task(TaskKind::BehaviorSelector);
    c.env.num_envs = n;
    c
}

fn env(c: &Config, noisy: bool) -> (AnymalEnv, Arc<Selector>) {
    let sel = Arc::new(Selector::new(c).unwrap());
    let task: Arc<dyn Task> = sel.clone();
    (AnymalEnv::new(c.clone(), task, noisy).unwrap(), sel)
}

mod common;
use common::Bufs;

fn close(a: f32, b: f64, what: &str) {
    assert!((a as f64 - b).abs() < 1e-5, "{what}: {a} vs {b}");
}

/// The selector's observation: the locomotion row (command, height, gravity, linear and
/// angular velocity, joints, histories, the previous targets as the walking behaviour's
/// action) and the previous choice one-hot (all zero before the first choice).
fn check_layout(e: &AnymalEnv, o: &[f32], i: usize) {
    assert_eq!(o.len(), OBS_DIM);
    let r = &e.robots()[i];
    let m = r.selector.as_ref().expect("the selector's memory");
    for c in 0..3 {
        close(o[c], r.command[c], "command");
    }
    close(o[3], r.observed_height(), "height");
    let kin = &r.sim.kin;
    for c in 0..3 {
        close(o[4 + c], kin.gravity_base[c], "gravity");
        close(o[7 + c], kin.lin_vel_base[c], "linear velocity");
        close(o[10 + c], kin.ang_vel_base[c], "angular velocity");
    }
    let p = &r.proprio;
    for j in 0..NJ {
        close(
            o[13 + j],
            r.sim.q[7 + j] - NOMINAL_JOINTS[j],
            "joint position",
        );
        close(o[25 + j], r.sim.v[6 + j], "joint velocity");
        for h in 0..2 {
            close(o[37 + 12 * h + j], p.hist_err[h][j], "error history");
            close(o[61 + 12 * h + j], p.hist_vel[h][j], "velocity history");
        }
        let prev = if m.choice.is_some() {
            ((p.targets[j] - NOMINAL_JOINTS[j]) / 0.5).clamp(-4.0, 4.0)
        } else {
            0.0
        };
        close(o[85 + j], prev, "previous action (the walking behaviour's)");
    }
    for b in 0..3 {
        let hot = m.choice.map(|c| c as usize) == Some(b);
        assert_eq!(o[97 + b], if hot { 1.0 } else { 0.0 }, "one-hot {b}");
    }
}

#[test]
fn the_observation_is_the_locomotion_row_and_the_previous_choice() {
    let c = config(3);
    let (mut e, _) = env(&c, false);
    assert_eq!((e.obs_dim(), e.action_dim()), (100, 1));
    let mut b = Bufs::new(3, OBS_DIM);
    e.reset(5, &mut b.obs);
    for i in 0..3 {
        check_layout(&e, &b.obs[i * OBS_DIM..(i + 1) * OBS_DIM], i);
        assert!(b.obs[i * OBS_DIM + 97..(i + 1) * OBS_DIM]
            .iter()
            .all(|&x| x == 0.0));
    }
    for k in 0..4 {
        let actions: Vec<f32> = (0..3).map(|i| ((i + k) % 3) as f32).collect();
        b.step(&mut e, &actions);
        for i in 0..3 {
            check_layout(&e, &b.obs[i * OBS_DIM..(i + 1) * OBS_DIM], i);
            let chosen = e.robots()[i].selector.as_ref().unwrap().choice.unwrap();
            assert_eq!(chosen as usize, (i + k) % 3);
        }
    }
}

#[test]
fn the_estimate_replaces_the_true_height_after_the_warm_up_and_always_outside_training() {
    let mut c = config(2);
    c.selector.estimator.warmup_iterations = 3;
    let (mut e, _) = env(&c, false);
    let mut b = Bufs::new(2, OBS_DIM);
    e.on_iteration(1);
    e.reset(3, &mut b.obs);
    for it in [1u64, 2, 3, 4, 9] {
        e.on_iteration(it);
        b.step(&mut e, &[2.0, 0.0]);
        for i in 0..2 {
            let r = &e.robots()[i];
            let truth = r.sim.kin.height;
            let est = r.selector.as_ref().unwrap().estimate;
            assert!(
                (est - truth).abs() > 1e-6,
                "an untrained estimate differs from the truth"
            );
            let seen = b.obs[i * OBS_DIM + 3] as f64;
            if it <= 3 {
                assert!(r.height_estimate.is_none());
                close(seen as f32, truth, "the true height during the warm-up");
            } else {
                close(seen as f32, est, "the estimate after the warm-up");
            }
        }
    }
    // Evaluation (no training iteration): the estimate from the first observation on.
    let (mut ev, _) = env(&c, false);
    ev.reset(3, &mut b.obs);
    for _ in 0..3 {
        for i in 0..2 {
            let r = &ev.robots()[i];
            let est = r.selector.as_ref().unwrap().estimate;
            assert_eq!(r.height_estimate, Some(est));
            close(b.obs[i * OBS_DIM + 3], est, "the estimate in evaluation");
        }
        b.step(&mut ev, &[1.0, 2.0]);
    }
}

#[test]
fn the_chosen_frozen_behaviour_sets_the_joint_targets() {
    let c = config(1);
    let (mut e, sel) = env(&c, false);
    let mut b = Bufs::new(1, OBS_DIM);
    e.reset(8, &mut b.obs);
    b.step(&mut e, &[1.0]);
    let dir = anymal::selector::policies_dir(&c.selector);
    for behavior in Behavior::ALL {
        let frozen = &sel.behaviors()[behavior as usize];
        let shipped = anymal::shipped::load(&dir, &frozen.name).unwrap();
        let trained = &shipped.config;
        let (scale, clip) = (trained.env.action_scale, trained.env.action_clip);
        let reference = behavior.reference();
        // The behaviour's own observation, by its own task, from the same state with the
        // previous targets expressed as its previous action.
        let mut r = e.robots()[0].clone();
        for j in 0..NJ {
            r.proprio.action[j] =
                ((r.proprio.targets[j] - reference[j]) / scale).clamp(-clip, clip);
        }
        let task = anymal::tasks::make(behavior.task(), trained).unwrap();
        let mut o = vec![0.0f32; task.obs_dim()];
        task.observe(e.ctx(), &mut r, false, &mut o);
        let mut policy = rl::policy::Policy::load(&shipped.policy_file).unwrap();
        let mut a = vec![0.0f32; NJ];
        policy.act(&o, &mut a).unwrap();
        let mut r2 = e.robots()[0].clone();
        let targets = sel.targets(e.ctx(), &mut r2, &[behavior as usize as f32]);
        for j in 0..NJ {
            let want = reference[j] + scale * (a[j] as f64).clamp(-clip, clip);
            assert!(
                (targets[j] - want).abs() < 1e-4,
                "{}: joint {j}: {} vs {want}",
                behavior.name(),
                targets[j]
            );
        }
        assert_eq!(r2.selector.as_ref().unwrap().choice, Some(behavior));
    }
}

#[test]
fn the_replay_memory_keeps_the_newest_true_pairs_and_none_from_before_a_reset() {
    let mut c = config(2);
    c.env.episode_s = 0.2;
    c.env.stagger_episodes = false;
    c.selector.estimator.replay_per_robot = 8;
    c.selector.push.interval_s = 0.0;
    let (mut e, _) = env(&c, false);
    let mut b = Bufs::new(2, OBS_DIM);
    e.on_iteration(1);
    e.reset(4, &mut b.obs);
    let mut resets = 0;
    for _ in 0..45 {
        b.step(&mut e, &[0.0, 1.0]);
        for i in 0..2 {
            let r = &mut e.robots_mut()[i];
            let mut input = [0.0f32; estimator::INPUT_DIM];
            estimator::write_input(r, None, &mut input);
            let truth = r.sim.kin.height as f32;
            let m = r.selector.as_ref().unwrap();
            let replay = m.replay.as_ref().unwrap();
            assert!(replay.len() <= 8);
            // The newest pair is the robot's current state and its true height, also right
            // after a reset (the new episode's first state, not the old one's).
            let newest = ((replay.pushed() - 1) % 8) as usize;
            let (x, h) = replay.get(newest).unwrap();
            assert_eq!(h[0], truth);
            assert_eq!(x, &input[..]);
            if b.trunc[i] {
                resets += 1;
            }
        }
    }
    assert!(resets >= 4, "episodes of 0.2 s ended ({resets})");
}

#[test]
fn the_height_estimator_fits_a_known_function_and_survives_its_file() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let d = estimator::INPUT_DIM;
    let f = |x: &[f32]| 0.35 + 0.1 * x[0] - 0.05 * x[7] + 0.04 * x[20] * x[40];
    let test: Vec<f32> = (0..2000 * d).map(|_| rng.random_range(-1.0..1.0)).collect();
    let test_h: Vec<f32> = test.chunks(d).map(f).collect();
    let mut est = HeightEstimator::new(&[64, 32], 1e-3, 2).unwrap();
    let mae = |est: &HeightEstimator| {
        test.chunks(d)
            .zip(&test_h)
            .map(|(x, h)| (est.estimate(x) - *h as f64).abs())
            .sum::<f64>()
            / test_h.len() as f64
    };
    let before = mae(&est);
    for it in 0..300 {
        let mut x: Vec<f32> = (0..1024 * d).map(|_| rng.random_range(-1.0..1.0)).collect();
        let h: Vec<f32> = x.chunks(d).map(f).collect();
        est.train(&mut x, &h, 256, it < 20).unwrap();
    }
    let after = mae(&est);
    assert!(
        after < 0.05 && after < before / 10.0,
        "{before} -> {after} m"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("h.safetensors");
    est.save(&path).unwrap();
    let back = HeightEstimator::load(&path).unwrap();
    for x in test.chunks(d).take(50) {
        assert_eq!(back.estimate(x), est.estimate(x));
    }
    // Not an estimator file: an error naming it.
    let other = dir.path().join("other.safetensors");
    std::fs::write(&other, b"not a tensor file").unwrap();
    let err = HeightEstimator::load(&other).unwrap_err().to_string();
    assert!(err.contains("other.safetensors"), "{err}");
}

#[test]
fn a_short_selector_training_learns_the_estimator_and_logs_the_choices() {
    let mut c = config(4);
    c.train.steps_per_env = 16;
    c.train.max_iterations = 4;
    c.train.threads = 1;
    c.env.episode_s = 0.5;
    c.selector.estimator.warmup_iterations = 2;
    c.selector.estimator.samples = 64;
    c.selector.estimator.minibatch = 32;
    let (e, sel) = env(&c, true);
    let mut runner = rl::runner::Runner::new(e, c.train.clone()).unwrap();
    let mut seen = Vec::new();
    runner
        .train_with(|ctx| {
            let s = &*ctx.scalars;
            let choices: f64 = ["self-righting", "stand-up", "walk"]
                .iter()
                .map(|b| s.get(&format!("selector/choice_{b}")).unwrap())
                .sum();
            seen.push((
                ctx.stats.iteration,
                s.get("estimator/loss").unwrap(),
                s.get("estimator/steps").unwrap(),
                choices,
            ));
        })
        .unwrap();
    assert_eq!(seen.len(), 4);
    for (it, loss, steps, choices) in &seen {
        assert!(
            (choices - 1.0).abs() < 1e-9,
            "iteration {it}: choices sum to {choices}"
        );
        if *it >= 2 {
            // Trained from the first rollout's pairs on: 64 samples in minibatches of 32.
            assert!(
                loss.is_finite() && *steps == 2.0 * (*it as f64 - 1.0),
                "{seen:?}"
            );
        } else {
            assert!(
                loss.is_nan() && *steps == 0.0,
                "no pairs before the first rollout"
            );
        }
    }
    assert!(sel.estimator().steps >= 6);
}

#[test]
fn a_behaviour_that_does_not_fit_is_refused_with_its_name_and_file() {
    let mut c = config(1);
    c.selector.self_righting = "stand-up".into();
    let err = Selector::new(&c).unwrap_err().to_string();
    assert!(
        err.contains("self-righting") && err.contains("stand-up") && err.contains(".safetensors"),
        "{err}"
    );
    let mut c = config(1);
    c.selector.walk = "no-such-policy".into();
    let err = Selector::new(&c).unwrap_err().to_string();
    assert!(
        err.contains("selector.walk") && err.contains("no-such-policy"),
        "{err}"
    );
    let mut c = config(1);
    c.selector.policies = "/nonexistent/policies".into();
    let err = Selector::new(&c).unwrap_err().to_string();
    assert!(err.contains("/nonexistent/policies/manifest.toml"), "{err}");
}

#[test]
fn a_behaviour_network_of_the_wrong_size_is_refused_with_its_file() {
    let shipped = anymal::shipped::policies_dir();
    let dir = tempfile::tempdir().unwrap();
    for f in std::fs::read_dir(&shipped).unwrap() {
        let f = f.unwrap().path();
        std::fs::copy(&f, dir.path().join(f.file_name().unwrap())).unwrap();
    }
    // The walking behaviour's file holds the 90-input self-righting network.
    std::fs::copy(
        shipped.join("self-righting.safetensors"),
        dir.path().join("locomotion.safetensors"),
    )
    .unwrap();
    let mut c = config(1);
    c.selector.policies = dir.path().display().to_string();
    let err = Selector::new(&c).unwrap_err().to_string();
    assert!(
        err.contains("locomotion.safetensors")
            && err.contains("90 observations")
            && err.contains("expected 97"),
        "{err}"
    );
}
