//! Domain randomisation (`[randomization]`): the friction coefficient and added base mass
//! drawn at each reset are within their ranges and reach the physics (contact coefficients,
//! the mass the dynamics see, the weight the feet carry); pushes set the base's horizontal
//! velocity at the documented times only; the configuration's errors name the fields; with
//! randomisation off nothing changes (the golden tests, `golden.rs`, pin the disabled runs to
//! their recorded metrics; here the starts and a rollout are compared).

use anymal::config::Config;
use anymal::env::AnymalEnv;
use anymal::locomotion::{Locomotion, OBS_DIM};
use anymal::randomization::push_period_steps;
use contact::ContactKind;
use rl::env::VecEnv;
use std::sync::Arc;

mod common;
use common::Bufs;

fn config(n: usize, enabled: bool) -> Config {
    let mut c = Config::default();
    c.env.num_envs = n;
    c.randomization.enabled = enabled;
    c
}

fn env(c: Config) -> AnymalEnv {
    AnymalEnv::new(c, Arc::new(Locomotion), false).unwrap()
}

#[test]
fn friction_and_mass_are_drawn_in_range_and_reach_the_physics() {
    let n = 6;
    let mut e = env(config(n, true));
    let mut b = Bufs::new(n, OBS_DIM);
    e.reset(3, &mut b.obs);
    let shared = &e.ctx().shared;
    let base = shared.robot.base_joint();
    let m0 = shared.model.inertias()[base];
    let total0 = shared.model.total_mass();
    let rc = e.ctx().config.randomization.clone();
    let mut frictions = Vec::new();
    for r in e.robots() {
        let mu = r.domain.friction.expect("drawn");
        assert!((rc.friction[0]..=rc.friction[1]).contains(&mu), "{mu}");
        assert_eq!(r.sim.world.ground_friction(), Some(mu));
        let kg = r.domain.added_mass;
        assert!((rc.added_mass[0]..=rc.added_mass[1]).contains(&kg), "{kg}");
        let model = r.sim.world.model();
        assert_eq!(model.inertias()[base].mass, m0.mass + kg);
        assert_eq!(model.inertias()[base].com, m0.com);
        assert!((model.total_mass() - (total0 + kg)).abs() < 1e-9);
        assert!((r.sim.added_base_mass(shared) - kg).abs() < 1e-12);
        frictions.push(mu);
    }
    assert!(
        frictions.windows(2).any(|w| w[0] != w[1]),
        "robots draw their own"
    );
    let zero = vec![0.0f32; n * 12];
    b.step(&mut e, &zero);
    for r in e.robots() {
        let mu = r.domain.friction.unwrap();
        let ground: Vec<_> = r
            .sim
            .world
            .report()
            .contacts
            .iter()
            .filter(|c| c.contact.kind == ContactKind::Ground)
            .collect();
        assert!(!ground.is_empty());
        assert!(ground.iter().all(|c| c.contact.mu == mu));
    }
    // A new episode draws new values.
    let before: Vec<_> = e.robots().iter().map(|r| r.domain).collect();
    e.reset_robot(0).unwrap();
    assert_ne!(e.robots()[0].domain.friction, before[0].friction);
    assert_ne!(e.robots()[0].domain.added_mass, before[0].added_mass);
}

#[test]
fn added_mass_is_what_the_dynamics_carry_and_zero_restores_the_model_exactly() {
    let n = 2;
    let mut c = config(n, false);
    c.env.episode_s = 100.0;
    let mut e = env(c);
    let mut b = Bufs::new(n, OBS_DIM);
    e.reset(1, &mut b.obs);
    let kg = [12.0, 0.0];
    {
        let (ctx, robots) = e.ctx_and_robots_mut();
        for (r, &k) in robots.iter_mut().zip(&kg) {
            r.sim.set_added_base_mass(&ctx.shared, k).unwrap();
        }
    }
    let shared = &e.ctx().shared;
    let total0 = shared.model.total_mass();
    // The mass matrix's translational block of the base is (m + kg) I (the base's linear
    // velocity is in its own frame: M[0..3, 0..3] = m_total I at any configuration).
    for (r, &k) in e.robots().iter().zip(&kg) {
        let model = r.sim.world.model();
        let mut data = dynamics::Data::new(model);
        dynamics::crba(model, &mut data, &r.sim.q);
        for i in 0..3 {
            assert!((data.M[(i, i)] - (total0 + k)).abs() < 1e-9);
        }
    }
    // The weight the feet carry over 1 s of standing still is (m + kg) g.
    let zero = vec![0.0f32; n * 12];
    for _ in 0..100 {
        b.step(&mut e, &zero);
    }
    let mut impulse = [0.0; 2];
    for _ in 0..100 {
        b.step(&mut e, &zero);
        assert!(b.term.iter().all(|t| !t));
        for (imp, r) in impulse.iter_mut().zip(e.robots()) {
            *imp += r.sim.summary.foot_impulse.iter().sum::<f64>();
        }
    }
    let g = e.ctx().shared.model.gravity().norm();
    for (imp, &k) in impulse.iter().zip(&kg) {
        let expect = (total0 + k) * g * 1.0;
        assert!(
            (imp - expect).abs() < 0.03 * expect,
            "added {k} kg: {imp} N s over 1 s, expected {expect}"
        );
    }
    // 0 restores the shared model's inertia and total mass to the bit.
    let (ctx, robots) = e.ctx_and_robots_mut();
    let (shared, r) = (&ctx.shared, &mut robots[0]);
    assert!(r.sim.world.owns_model());
    r.sim.set_added_base_mass(shared, 0.0).unwrap();
    let base = shared.robot.base_joint();
    assert_eq!(
        r.sim.world.model().inertias()[base],
        shared.model.inertias()[base]
    );
    assert_eq!(r.sim.world.model().total_mass(), shared.model.total_mass());
    assert_eq!(r.sim.added_base_mass(shared), 0.0);
    // A base mass that would not stay positive is refused.
    let m = shared.model.inertias()[base].mass;
    assert!(r.sim.set_added_base_mass(shared, -m).is_err());
    assert!(r.sim.set_added_base_mass(shared, f64::NAN).is_err());
    assert_eq!(r.sim.added_base_mass(shared), 0.0);
}

#[test]
fn pushes_set_the_horizontal_base_velocity_every_interval_and_only_then() {
    let n = 3;
    let mut c = config(n, true);
    c.randomization.push_interval_s = 0.1;
    c.randomization.push_velocity = 0.7;
    // Episodes that end between pushes: the timer counts across them.
    c.env.episode_s = 0.25;
    let mut quiet = c.clone();
    quiet.randomization.push_interval_s = 3600.0;
    let period = push_period_steps(&c.randomization, 0.01);
    assert_eq!(period, 10);
    let mut e = env(c);
    let mut q = env(quiet);
    let mut b = Bufs::new(n, OBS_DIM);
    let mut bq = Bufs::new(n, OBS_DIM);
    e.reset(7, &mut b.obs);
    q.reset(7, &mut bq.obs);
    let zero = vec![0.0f32; n * 12];
    for k in 1..=45u64 {
        let before: Vec<_> = e.robots().iter().map(|r| r.domain.pushes).collect();
        b.step(&mut e, &zero);
        bq.step(&mut q, &zero);
        let pushed = k % period == 0;
        for (i, r) in e.robots().iter().enumerate() {
            let reset = b.term[i] || b.trunc[i];
            assert_eq!(r.domain.pushes, before[i] + u64::from(pushed), "step {k}");
            if pushed && !reset {
                let p = r.domain.last_push.unwrap();
                assert!(p.iter().all(|x| x.abs() <= 0.7), "{p:?}");
                let v = r.sim.kin.lin_vel_world;
                assert!((v[0] - p[0]).abs() < 1e-12 && (v[1] - p[1]).abs() < 1e-12);
            }
        }
        if k < period {
            assert_eq!(b.obs, bq.obs, "no push before the interval (step {k})");
        } else if k == period {
            assert_ne!(b.obs, bq.obs, "the push shows in the observation");
        }
    }
    assert!(e.robots().iter().all(|r| r.domain.pushes == 4));
    assert!(e.robots().iter().all(|r| r.episodes_done >= 1));
    assert!(q.robots().iter().all(|r| r.domain.pushes == 0));
}

#[test]
fn disabled_randomisation_changes_nothing_and_enabled_keeps_the_starts() {
    let n = 4;
    let rollout = |c: Config| {
        let mut e = env(c);
        let mut b = Bufs::new(n, OBS_DIM);
        e.reset(11, &mut b.obs);
        let mut out = b.obs.clone();
        let a: Vec<f32> = (0..n * 12).map(|k| (0.3 * k as f32).sin()).collect();
        for _ in 0..30 {
            b.step(&mut e, &a);
            out.extend_from_slice(&b.obs);
            out.extend_from_slice(&b.rewards);
        }
        let untouched = e
            .robots()
            .iter()
            .all(|r| r.sim.world.ground_friction().is_none() && !r.sim.world.owns_model());
        (out, untouched)
    };
    let (plain, untouched) = rollout(config(n, false));
    assert!(untouched);
    // The table given but off, with other ranges: the same bits.
    let mut off = Config::from_toml(
        "[randomization]\nenabled = false\nfriction = [0.1, 0.2]\nadded_mass = [3.0, 4.0]\npush_interval_s = 0.05\n",
        "t.toml",
    )
    .unwrap();
    off.env.num_envs = n;
    assert_eq!(rollout(off).0, plain);
    // On: the draws come after the reset's, so the first observations are the same.
    let (on, _) = rollout(config(n, true));
    assert_eq!(on[..n * OBS_DIM], plain[..n * OBS_DIM]);
    assert_ne!(on, plain);
}

#[test]
fn configuration_errors_name_the_randomisation_fields() {
    for (text, field, what) in [
        (
            "friction = [0.0, 1.0]",
            "randomization.friction[0]",
            "(0, 10]",
        ),
        (
            "friction = [1.0, 0.5]",
            "randomization.friction",
            "min <= max",
        ),
        (
            "friction = [0.5, nan]",
            "randomization.friction[1]",
            "finite",
        ),
        (
            "added_mass = [6.0, 5.0]",
            "randomization.added_mass",
            "min <= max",
        ),
        (
            "added_mass = [-500.0, 5.0]",
            "randomization.added_mass",
            "positive mass",
        ),
        (
            "push_interval_s = 0.0",
            "randomization.push_interval_s",
            "(0",
        ),
        ("push_velocity = -1.0", "randomization.push_velocity", "[0"),
        (
            "push_velocity = inf",
            "randomization.push_velocity",
            "finite",
        ),
    ] {
        let e = Config::from_toml(&format!("[randomization]\n{text}\n"), "t.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(field) && e.contains(what) && e.contains("t.toml"),
            "{text}: {e}"
        );
    }
    let c = Config::from_toml(
        "[randomization]\nenabled = true\nadded_mass = [-10.0, 0.0]\n",
        "t.toml",
    )
    .unwrap();
    assert!(c.randomization.enabled);
    assert_eq!(c.randomization.friction, [0.5, 1.25]);
}
