//! Invariants of the batched ANYmal environment with the locomotion task: observation layout,
//! standing, terminations, truncations and auto-reset, determinism, and robustness to a
//! non-finite state.

#![allow(clippy::needless_range_loop)]

use anymal::config::Config;
use anymal::env::AnymalEnv;
use anymal::locomotion::{Locomotion, OBS_DIM, TERMS};
use anymal::robot::NOMINAL_JOINTS;
use rl::env::VecEnv;
use std::sync::Arc;

mod common;
use common::Bufs;

fn env(n: usize, noisy: bool) -> AnymalEnv {
    let mut c = Config::default();
    c.env.num_envs = n;
    AnymalEnv::new(c, Arc::new(Locomotion), noisy).unwrap()
}

#[test]
fn observation_layout_matches_the_documentation() {
    let mut e = env(4, false);
    assert_eq!(e.obs_dim(), OBS_DIM);
    assert_eq!(e.action_dim(), 12);
    let mut b = Bufs::new(4, OBS_DIM);
    e.reset(5, &mut b.obs);
    for i in 0..4 {
        let o = &b.obs[i * OBS_DIM..(i + 1) * OBS_DIM];
        let r = &e.robots()[i];
        for k in 0..3 {
            assert_eq!(o[k], r.command[k] as f32, "command");
        }
        assert!((o[3] as f64 - r.sim.kin.height).abs() < 1e-6, "height");
        // Upright with a random yaw: gravity points straight down in the base frame.
        assert!((o[6] + 1.0).abs() < 1e-6 && o[4].abs() < 1e-6 && o[5].abs() < 1e-6);
        for k in 0..3 {
            assert!((o[7 + k] as f64 - r.sim.kin.lin_vel_base[k]).abs() < 1e-6);
            assert!((o[10 + k] as f64 - r.sim.kin.ang_vel_base[k]).abs() < 1e-6);
        }
        for j in 0..12 {
            assert!((o[13 + j] as f64 - (r.sim.q[7 + j] - NOMINAL_JOINTS[j])).abs() < 1e-6);
            assert!(
                o[13 + j].abs() <= 0.1 + 1e-6,
                "reset joint noise is within 0.1 rad"
            );
            assert!((o[25 + j] as f64 - r.sim.v[6 + j]).abs() < 1e-6);
        }
        // At the start the histories hold the initial state and the previous action is zero.
        assert!(o[37..61].iter().all(|x| *x == 0.0));
        assert!(o[85..97].iter().all(|x| *x == 0.0));
    }
    // After one step the newest history entries are the errors and velocities before it.
    let before: Vec<f64> = e.robots()[0].sim.v[6..].to_vec();
    let targets = e.robots()[0].proprio.targets;
    let q_before: Vec<f64> = e.robots()[0].sim.q[7..].to_vec();
    let actions = vec![0.25f32; 4 * 12];
    b.step(&mut e, &actions);
    let o = &b.obs[..OBS_DIM];
    for j in 0..12 {
        assert!((o[37 + j] as f64 - (targets[j] - q_before[j])).abs() < 1e-6);
        assert!((o[61 + j] as f64 - before[j]).abs() < 1e-5);
        assert_eq!(o[85 + j], 0.25);
    }
}

#[test]
fn a_robot_holding_the_stance_stands_still() {
    let mut e = env(3, false);
    let mut b = Bufs::new(3, OBS_DIM);
    e.reset(1, &mut b.obs);
    let zero = vec![0.0f32; 3 * 12];
    let mut mid = Vec::new();
    for k in 0..600 {
        b.step(&mut e, &zero);
        assert!(
            b.term.iter().all(|t| !t),
            "a standing robot must not terminate"
        );
        if k == 299 {
            mid = e.robots().iter().map(|r| r.sim.kin.base_pos).collect();
        }
    }
    for (r, p) in e.robots().iter().zip(mid) {
        assert!(
            (0.45..0.56).contains(&r.sim.kin.height),
            "height {}",
            r.sim.kin.height
        );
        assert!(r.sim.summary.foot_contact.iter().all(|c| *c));
        let v = r.sim.kin.lin_vel_base;
        assert!(v[0].hypot(v[1]) < 0.02, "standing still, v = {v:?}");
        // No creeping: the base stays put over the last 3 s (the stance's rocking decays).
        let d = (r.sim.kin.base_pos[0] - p[0]).hypot(r.sim.kin.base_pos[1] - p[1]);
        assert!(d < 0.01, "the base moved {d} m");
        assert!(r.sim.summary.foot_slip < 1e-3);
    }
}

#[test]
fn lying_on_the_back_terminates_and_resets() {
    let mut e = env(1, false);
    let mut b = Bufs::new(1, OBS_DIM);
    e.reset(2, &mut b.obs);
    let mut q = e.robots()[0].sim.q.clone();
    q[2] = 0.2;
    q[3] = 1.0; // 180 degrees about x
    q[6] = 0.0;
    e.set_robot_state(0, &q, &[0.0; 18]).unwrap();
    let zero = vec![0.0f32; 12];
    let mut terminated = false;
    for _ in 0..50 {
        b.step(&mut e, &zero);
        if b.term[0] {
            terminated = true;
            break;
        }
    }
    assert!(terminated, "base contact must terminate the episode");
    let r = &e.robots()[0];
    assert_eq!(r.steps, 0, "the robot was reset");
    assert!(r.last_episode.unwrap().fell);
    assert!(
        r.sim.kin.gravity_base[2] < -0.99,
        "the new episode starts upright"
    );
    // The final observation is the fallen robot's: not upright.
    assert!(b.final_obs[6] > -0.5, "final gravity z {}", b.final_obs[6]);
}

#[test]
fn time_limit_truncates_with_the_final_observation() {
    let mut e = env(2, false);
    e.set_episode_steps(5);
    let mut b = Bufs::new(2, OBS_DIM);
    e.reset(3, &mut b.obs);
    let zero = vec![0.0f32; 24];
    for k in 1..=5 {
        b.step(&mut e, &zero);
        assert!(!b.term[0] && !b.term[1]);
        assert_eq!(b.trunc[0], k == 5);
    }
    assert_eq!(e.robots()[0].steps, 0);
    assert_eq!(e.robots()[0].episodes_done, 1);
    assert!(b.final_obs[..OBS_DIM] != b.obs[..OBS_DIM]);
    assert!(b.final_obs[..OBS_DIM].iter().all(|x| x.is_finite()));
}

fn rollout(seed: u64, noisy: bool) -> (Vec<f32>, Vec<f32>) {
    let mut e = env(6, noisy);
    let mut b = Bufs::new(6, OBS_DIM);
    e.reset(seed, &mut b.obs);
    let mut rewards = Vec::new();
    let mut x = 0.1f32;
    for _ in 0..60 {
        let actions: Vec<f32> = (0..72)
            .map(|_| {
                x = (x * 3.7 + 0.31).fract();
                2.0 * x - 1.0
            })
            .collect();
        b.step(&mut e, &actions);
        rewards.extend_from_slice(&b.rewards);
    }
    (b.obs, rewards)
}

#[test]
fn runs_are_deterministic_for_a_seed() {
    let (o1, r1) = rollout(9, true);
    let (o2, r2) = rollout(9, true);
    assert_eq!(o1, o2);
    assert_eq!(r1, r2);
    let (o3, _) = rollout(10, true);
    assert_ne!(o1, o3, "another seed gives another run");
}

#[test]
fn a_non_finite_state_resets_that_robot_only() {
    let mut e = env(3, false);
    let mut b = Bufs::new(3, OBS_DIM);
    e.reset(4, &mut b.obs);
    e.robots_mut()[1].sim.v[7] = f64::NAN;
    let zero = vec![0.0f32; 36];
    b.step(&mut e, &zero);
    assert!(b.term[1] && !b.term[0] && !b.term[2]);
    assert_eq!(e.non_finite_resets(), 1);
    assert!(e.robots()[1].sim.is_finite());
    assert!(b.obs.iter().all(|x| x.is_finite()));
    assert_eq!(b.rewards[1], 0.0);
}

#[test]
fn per_term_sums_add_up_to_the_reward() {
    let mut c = Config::default();
    c.env.num_envs = 4;
    c.rewards.only_positive = false;
    let mut e = AnymalEnv::new(c, Arc::new(Locomotion), true).unwrap();
    let mut b = Bufs::new(4, OBS_DIM);
    e.reset(6, &mut b.obs);
    let _ = e.take_term_sums();
    let mut total = 0.0f64;
    let a = vec![0.3f32; 48];
    for _ in 0..40 {
        b.step(&mut e, &a);
        total += b.rewards.iter().map(|x| *x as f64).sum::<f64>();
    }
    let (sums, n) = e.take_term_sums();
    assert_eq!(sums.len(), TERMS.len());
    assert_eq!(n, 160);
    let s: f64 = sums.iter().sum();
    assert!(
        (s - total).abs() < 1e-3 * (1.0 + total.abs()),
        "{s} vs {total}"
    );
}

#[test]
fn only_positive_rewards_clip_each_step_but_keep_the_termination_cost() {
    let mut e = env(4, true);
    assert!(e.ctx().config.rewards.only_positive, "default");
    let term = e.ctx().config.rewards.termination;
    let mut b = Bufs::new(4, OBS_DIM);
    e.reset(7, &mut b.obs);
    // Large actions: costly steps, and robots that fall.
    let a: Vec<f32> = (0..48)
        .map(|k| if k % 2 == 0 { 3.0 } else { -3.0 })
        .collect();
    let (mut falls, mut clipped) = (0, 0);
    for _ in 0..150 {
        b.step(&mut e, &a);
        for i in 0..4 {
            let r = b.rewards[i] as f64;
            if b.term[i] {
                falls += 1;
                assert!(
                    r >= -term - 1e-6,
                    "a fall costs at most the termination cost: {r}"
                );
            } else {
                assert!(r >= 0.0, "a step's reward is clipped at zero: {r}");
                if r == 0.0 {
                    clipped += 1;
                }
            }
        }
    }
    assert!(falls > 0, "the violent actions make robots fall");
    assert!(clipped > 0, "some steps' costs exceed their rewards");
}

#[test]
fn tracking_reward_is_full_when_the_robot_moves_as_commanded() {
    use anymal::task::{Task, Term};
    let mut e = env(1, false);
    let mut b = Bufs::new(1, OBS_DIM);
    e.reset(8, &mut b.obs);
    let dt = e.ctx().dt();
    let w = e.ctx().config.rewards.clone();
    let r = &mut e.robots_mut()[0];
    r.command = [
        r.sim.kin.lin_vel_base[0],
        r.sim.kin.lin_vel_base[1],
        r.sim.kin.ang_vel_base[2],
    ];
    let r = e.robots()[0].clone();
    let mut terms = anymal::task::Terms::default();
    Locomotion.reward(e.ctx(), &r, false, &mut terms);
    let lin = terms[Term::LinVel];
    assert!((lin - w.lin_vel * dt).abs() < 1e-12, "lin_vel {lin}");
    let ang = terms[Term::AngVel];
    assert!((ang - w.ang_vel * dt).abs() < 1e-12, "ang_vel {ang}");
    // Orientation: upright gives no cost.
    assert!(terms[Term::Orientation].abs() < 1e-9);
}

/// `rewards.formulas = "seed"`: every term of a moving robot equals the seed's Table 2 formula
/// computed here by hand from the robot's state (the contact means come from the step summary,
/// whose definitions are tested with the simulator).
#[test]
fn seed_formulas_give_the_hand_computed_terms() {
    use anymal::config::Formulas;
    use anymal::task::{Task, Term};
    let mut c = Config::default();
    c.env.num_envs = 2;
    c.rewards.formulas = Formulas::Seed;
    // The drive's speed limit is c_js's: low enough that the trotting joints exceed it.
    c.actuator = actuator::ActuatorConfig::AnydriveLstm {
        path: None,
        limits: actuator::Limits {
            max_torque: 40.0,
            max_velocity: 1.0,
        },
    };
    c.rewards.low_height = 0.6;
    let mut e = AnymalEnv::new(c, Arc::new(Locomotion), false).unwrap();
    e.set_curriculum(0.7);
    let mut b = Bufs::new(2, OBS_DIM);
    e.reset(11, &mut b.obs);
    let k = |x: f64| 1.0 / (x.exp() + 2.0 + (-x).exp());
    let d_phi = |a: f64, b: f64| {
        let d = (a - b).abs() % std::f64::consts::TAU;
        d.min(std::f64::consts::TAU - d)
    };
    let mut checked = [0usize; 4];
    for step in 0..60 {
        let s = (step as f32 * 0.4).sin();
        let a: Vec<f32> = (0..24)
            .map(|j| if j % 3 == 1 { 0.8 * s } else { -0.5 * s })
            .collect();
        b.step(&mut e, &a);
        let dt = e.ctx().dt();
        let w = e.ctx().config.rewards.clone();
        let cur = e.ctx().curriculum;
        for r in e.robots() {
            let mut terms = anymal::task::Terms::default();
            Locomotion.reward(e.ctx(), r, false, &mut terms);
            let (kin, sum, cmd) = (&r.sim.kin, &r.sim.summary, r.command);
            let v = kin.lin_vel_base;
            let o = kin.ang_vel_base;
            let lin = (v[0] - cmd[0]).abs() + (v[1] - cmd[1]).abs() + v[2].abs();
            let ang = o[0].abs() + o[1].abs() + (o[2] - cmd[2]).abs();
            let q = &r.sim.q[7..];
            let qd = &r.sim.v[6..];
            let jp: f64 = (0..12).map(|j| d_phi(q[j], NOMINAL_JOINTS[j])).sum();
            let js: f64 = qd.iter().map(|x| (x.abs() - 1.0).max(0.0).powi(2)).sum();
            let mut fc = 0.0;
            for leg in 0..4 {
                if !sum.foot_contact[leg] {
                    let fv = kin.foot_vel[leg];
                    let speed = (fv[0] * fv[0] + fv[1] * fv[1] + fv[2] * fv[2]).sqrt();
                    fc += (kin.foot_height[leg] - 0.07).powi(2) * speed;
                }
            }
            let reg = -cur * dt;
            let want = [
                (Term::LinVel, w.lin_vel * k(lin / w.lin_vel_scale) * dt),
                (Term::AngVel, w.ang_vel * k(ang / w.ang_vel_scale) * dt),
                (
                    Term::Height,
                    -w.height * f64::from(u8::from(kin.height < 0.6)) * dt,
                ),
                (Term::JointPosition, -cur * w.joint_position * jp * dt),
                (Term::JointSpeed, reg * w.joint_speed * js),
                (
                    Term::BodyImpulse,
                    reg * w.body_impulse * sum.body_impulse_mean,
                ),
                (
                    Term::BodySlippage,
                    reg * w.body_slippage * sum.contact_slip_sq_mean,
                ),
                (Term::FootSlippage, reg * w.foot_slippage * sum.foot_slip),
                (Term::FootClearance, reg * w.foot_clearance * fc),
            ];
            for (t, x) in want {
                let got = terms[t];
                assert!(
                    (got - x).abs() <= 1e-12 + 1e-9 * x.abs(),
                    "{t:?}: {got} vs {x} at step {step}"
                );
            }
            checked[0] += usize::from(js > 0.0);
            checked[1] += usize::from(fc > 0.0);
            checked[2] += usize::from(kin.height < 0.6);
            checked[3] += usize::from(sum.foot_slip > 0.0);
        }
    }
    assert!(
        checked.iter().all(|&n| n > 0),
        "every term was exercised: {checked:?}"
    );
}

/// `env.solver_tolerance` and `env.solver_max_sweeps` reach every robot's contact solver; the
/// defaults are the bisection solver's own (1e-9 m/s, 200 sweeps).
#[test]
fn the_configured_solver_settings_reach_every_world() {
    let d = Config::default();
    let b = contact::BisectionSettings::default();
    assert_eq!(
        (d.env.solver_tolerance, d.env.solver_max_sweeps),
        (b.tolerance, b.max_iterations)
    );
    let mut c = d.clone();
    c.env.num_envs = 3;
    c.env.solver_tolerance = 1e-6;
    c.env.solver_max_sweeps = 50;
    let env = AnymalEnv::new(c, Arc::new(Locomotion), false).unwrap();
    for r in env.robots() {
        match &r.sim.world.solver {
            contact::Solver::Bisection(s) => {
                assert_eq!(
                    (s.settings.tolerance, s.settings.max_iterations),
                    (1e-6, 50)
                );
                assert_eq!(s.settings.alpha_min, b.alpha_min);
            }
            other => panic!("expected the bisection solver, got {other:?}"),
        }
    }
    let mut bad = Config::default();
    bad.env.solver_tolerance = 0.0;
    let err = bad.validate("t.toml").unwrap_err().to_string();
    assert!(err.contains("env.solver_tolerance"), "{err}");
}
