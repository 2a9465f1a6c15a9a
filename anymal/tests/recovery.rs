//! The recovery tasks (self-righting, standing up): observation layouts against the seed's
//! Table 1, each cost term against a value computed by hand from the simulator's state,
//! fallen starts really fallen, sitting starts on four feet, success confirmed by a hold, and
//! episodes of every task ending at their time limit.

#![allow(clippy::needless_range_loop)]

use anymal::config::{Config, TaskKind};
use anymal::costs;
use anymal::env::AnymalEnv;
use anymal::recovery::{
    is_fallen, recovery_reward, SELF_RIGHTING_OBS_DIM, SELF_RIGHTING_TERMS, STAND_UP_OBS_DIM,
    STAND_UP_TERMS,
};
use anymal::robot::{NOMINAL_JOINTS, SITTING_JOINTS};
use anymal::task::{EpisodeMetrics, Hold, Term, Terms};
use rl::env::VecEnv;

fn env(kind: TaskKind, n: usize) -> AnymalEnv {
    let mut c = Config::for_task(kind);
    c.env.num_envs = n;
    let task = anymal::tasks::make(kind, &c).unwrap();
    AnymalEnv::new(c, task, false).unwrap()
}

mod common;
use common::Bufs;

/// Checks the Table 1 blocks of an observation starting at `k0`: gravity, (linear velocity),
/// angular velocity, joint positions (minus the nominal stance), joint velocities, the two
/// histories and the previous action.
fn check_layout(e: &AnymalEnv, o: &[f32], i: usize, with_lin_vel: bool) {
    let r = &e.robots()[i];
    let close = |a: f32, b: f64, what: &str| {
        assert!((a as f64 - b).abs() < 1e-5, "{what}: {a} vs {b}");
    };
    let mut k = 0;
    for c in 0..3 {
        close(o[k + c], r.sim.kin.gravity_base[c], "gravity");
    }
    k += 3;
    if with_lin_vel {
        for c in 0..3 {
            close(o[k + c], r.sim.kin.lin_vel_base[c], "linear velocity");
        }
        k += 3;
    }
    for c in 0..3 {
        close(o[k + c], r.sim.kin.ang_vel_base[c], "angular velocity");
    }
    k += 3;
    for j in 0..12 {
        close(
            o[k + j],
            r.sim.q[7 + j] - NOMINAL_JOINTS[j],
            "joint position",
        );
        close(o[k + 12 + j], r.sim.v[6 + j], "joint velocity");
    }
    k += 24;
    let p = &r.proprio;
    for h in 0..2 {
        for j in 0..12 {
            close(o[k + 12 * h + j], p.hist_err[h][j], "joint error history");
            close(
                o[k + 24 + 12 * h + j],
                p.hist_vel[h][j],
                "joint velocity history",
            );
        }
    }
    k += 48;
    for j in 0..12 {
        close(o[k + j], p.action[j], "previous action");
    }
    assert_eq!(k + 12, o.len());
}

#[test]
fn observation_layouts_follow_table_1() {
    for (kind, od, lin) in [
        (TaskKind::SelfRighting, SELF_RIGHTING_OBS_DIM, false),
        (TaskKind::StandUp, STAND_UP_OBS_DIM, true),
    ] {
        let n = 3;
        let mut e = env(kind, n);
        assert_eq!(e.obs_dim(), od, "{kind:?}");
        let mut b = Bufs::new(n, od);
        e.reset(11, &mut b.obs);
        for i in 0..n {
            check_layout(&e, &b.obs[i * od..(i + 1) * od], i, lin);
        }
        let a: Vec<f32> = (0..n * 12).map(|k| 0.1 * (k % 5) as f32 - 0.2).collect();
        for _ in 0..3 {
            b.step(&mut e, &a);
        }
        for i in 0..n {
            check_layout(&e, &b.obs[i * od..(i + 1) * od], i, lin);
            // The previous action is the clipped action just taken.
            let o = &b.obs[i * od..(i + 1) * od];
            assert_eq!(&o[od - 12..], &a[i * 12..(i + 1) * 12]);
        }
    }
}

#[test]
fn each_cost_term_matches_its_formula() {
    for (kind, goal, terms, gated) in [
        (
            TaskKind::SelfRighting,
            SITTING_JOINTS,
            &SELF_RIGHTING_TERMS[..],
            true,
        ),
        (
            TaskKind::StandUp,
            NOMINAL_JOINTS,
            &STAND_UP_TERMS[..],
            false,
        ),
    ] {
        let mut e = env(kind, 2);
        let mut b = Bufs::new(2, e.obs_dim());
        e.reset(5, &mut b.obs);
        let a: Vec<f32> = (0..24).map(|k| ((k * 7) % 11) as f32 * 0.2 - 1.0).collect();
        let minus: Vec<f32> = a.iter().map(|x| -x).collect();
        for _ in 0..2 {
            b.step(&mut e, &a);
            b.step(&mut e, &minus);
        }
        e.set_curriculum(0.4);
        let ctx = e.ctx();
        let w = match kind {
            TaskKind::SelfRighting => ctx.config.self_righting.costs.clone(),
            _ => ctx.config.stand_up.costs.clone(),
        };
        let r = &e.robots()[0];
        let mut t = Terms::default();
        let total = recovery_reward(ctx, r, &w, &goal, gated, &mut t);
        let dt = ctx.dt();
        let (k, s, kin) = (0.4, &r.sim.summary, &r.sim.kin);
        // By hand, from the simulator's state.
        let g = kin.gravity_base;
        let c_o = (g[0] * g[0] + g[1] * g[1] + (g[2] + 1.0) * (g[2] + 1.0)).sqrt();
        let mut c_jp = 0.0;
        for j in 0..12 {
            let d = (r.sim.q[7 + j] - goal[j]).rem_euclid(std::f64::consts::TAU);
            c_jp += d.min(std::f64::consts::TAU - d);
        }
        let gate = if gated { (-g[2]).max(0.0) } else { 1.0 };
        let mut c_js = 0.0;
        for j in 0..12 {
            let x = (r.sim.v[6 + j].abs() - 12.0).max(0.0);
            c_js += x * x;
        }
        let mut c_ad = 0.0;
        for j in 0..12 {
            c_ad += (r.proprio.action[j] - r.proprio.prev_action[j]).powi(2);
        }
        let c_h = if kin.height < 0.35 { 1.0 } else { 0.0 };
        let want = [
            (Term::Height, w.height * c_h),
            (Term::Orientation, w.orientation * c_o),
            (Term::JointPosition, w.joint_position * gate * c_jp),
            (Term::Torque, k * w.torque * s.torque_sq),
            (Term::JointSpeed, k * w.joint_speed * c_js),
            (Term::BodyImpulse, k * w.body_impulse * s.body_impulse_mean),
            (
                Term::BodySlippage,
                k * w.body_slippage * s.contact_slip_sq_mean,
            ),
            (
                Term::SelfCollision,
                k * w.self_collision * s.self_collisions as f64,
            ),
            (Term::ActionDifference, k * w.action_difference * c_ad),
        ];
        let mut sum = 0.0;
        for (term, v) in want {
            let got = t[term];
            assert!(
                (got + v * dt).abs() <= 1e-12 * (1.0 + v.abs()),
                "{kind:?} {}: {got} vs {}",
                term.name(),
                -v * dt
            );
            if terms.contains(&term) {
                sum += got;
            } else {
                assert_eq!(got, 0.0, "{kind:?} does not use {}", term.name());
            }
        }
        assert!((total - sum).abs() < 1e-12, "{total} vs {sum}");
        // The robots were moved hard: the costs are not all trivially zero.
        assert!(t[Term::Torque] < 0.0 && t[Term::ActionDifference] < 0.0);
    }
}

#[test]
fn fallen_starts_are_fallen_and_varied() {
    let n = 24;
    let mut e = env(TaskKind::SelfRighting, n);
    let mut b = Bufs::new(n, e.obs_dim());
    e.reset(3, &mut b.obs);
    let (mut back, mut side, mut resting) = (0, 0, 0);
    for r in e.robots() {
        assert!(is_fallen(r), "tilt {}", costs::tilt(r.sim.kin.gravity_base));
        let t = costs::tilt(r.sim.kin.gravity_base);
        back += usize::from(t > 2.3);
        side += usize::from((1.0..2.2).contains(&t));
        // On the ground, and most at rest (a settling lasts at most 1 s).
        let v = r.sim.kin.lin_vel_base;
        resting += usize::from(v.iter().map(|x| x * x).sum::<f64>().sqrt() < 0.2);
        assert!(r.sim.lowest_point(&e.ctx().shared) < 0.02);
        assert_eq!(r.steps, 0);
    }
    assert!(back >= 2 && side >= 2, "back {back}, side {side}");
    assert!(resting * 5 >= n * 3, "{resting} of {n} at rest");
}

/// A paired reset gives robots `i` and `i + period` the same fall (the search's common random
/// numbers) and different falls within a group; a plain reset of the same seed gives robot
/// `i < period` the same fall as the paired one.
#[test]
fn a_paired_reset_repeats_the_falls_of_the_first_group() {
    let (n, period) = (6, 3);
    let mut e = env(TaskKind::SelfRighting, n);
    let mut b = Bufs::new(n, e.obs_dim());
    e.reset_paired(5, period, &mut b.obs);
    let state = |r: &anymal::task::RobotState| {
        let mut s = r.sim.joint_pos().to_vec();
        s.extend(r.sim.kin.gravity_base);
        s
    };
    let paired: Vec<Vec<f64>> = e.robots().iter().map(state).collect();
    let od = e.obs_dim();
    for i in 0..n - period {
        assert_eq!(
            paired[i],
            paired[i + period],
            "robot {i} and {}",
            i + period
        );
        assert_eq!(
            b.obs[i * od..(i + 1) * od],
            b.obs[(i + period) * od..(i + period + 1) * od]
        );
    }
    assert_ne!(paired[0], paired[1]);
    assert_ne!(paired[1], paired[2]);
    e.reset(5, &mut b.obs);
    for (i, p) in paired.iter().enumerate().take(period) {
        assert_eq!(&state(&e.robots()[i]), p, "robot {i}");
    }
    assert_ne!(state(&e.robots()[period]), paired[period]);
}

#[test]
fn sitting_starts_have_four_feet_down() {
    let n = 12;
    let mut e = env(TaskKind::StandUp, n);
    let mut b = Bufs::new(n, e.obs_dim());
    e.reset(4, &mut b.obs);
    for r in e.robots() {
        assert!(r.sim.summary.foot_contact.iter().all(|c| *c));
        assert!(r.sim.kin.height < 0.3, "sitting, not standing");
        assert!(costs::tilt(r.sim.kin.gravity_base) < 0.3);
        let err = costs::max_joint_angle_distance(r.sim.joint_pos(), &SITTING_JOINTS);
        assert!(err < 0.5, "near the sitting configuration: {err}");
    }
}

#[test]
fn a_hold_confirms_success_and_times_it_from_its_start() {
    let mut m = EpisodeMetrics::default();
    let mut h = Hold::default();
    let dt = 0.01;
    // In the goal state at steps 3 and 4 (broken), then from step 6 on; hold of 3 steps.
    let states = [
        false, false, false, true, true, false, true, true, true, true,
    ];
    let mut when = None;
    for (k, s) in states.iter().enumerate() {
        h.update(*s, k as u64, 3, dt, &mut m);
        if m.success == Some(true) && when.is_none() {
            when = Some(k);
        }
    }
    assert_eq!(when, Some(8), "confirmed after three steps in the state");
    // Step 6 ends at 7 dt.
    assert!((m.success_time.unwrap() - 0.07).abs() < 1e-12);
    let mut m = EpisodeMetrics::default();
    let mut h = Hold::default();
    for k in 0..5 {
        h.update(k % 2 == 0, k, 2, dt, &mut m);
    }
    assert_eq!(m.success, Some(false));
}

#[test]
fn episodes_of_every_task_end_at_their_time_limit() {
    for kind in [
        TaskKind::Locomotion,
        TaskKind::SelfRighting,
        TaskKind::StandUp,
    ] {
        let n = 4;
        let mut c = Config::for_task(kind);
        c.env.num_envs = n;
        c.env.episode_s = 0.25;
        let task = anymal::tasks::make(kind, &c).unwrap();
        let mut e = AnymalEnv::new(c, task, true).unwrap();
        assert_eq!(e.episode_steps(), 25);
        let mut b = Bufs::new(n, e.obs_dim());
        e.reset(8, &mut b.obs);
        let zero = vec![0.0f32; n * 12];
        let mut ended = vec![0usize; n];
        for k in 1..=50 {
            b.step(&mut e, &zero);
            for i in 0..n {
                if b.term[i] || b.trunc[i] {
                    ended[i] += 1;
                    assert_eq!(k % 25, 0, "{kind:?}: robot {i} ended at step {k}");
                    assert!(b.trunc[i], "{kind:?}: a time limit, not a failure");
                }
            }
        }
        assert!(ended.iter().all(|&x| x == 2), "{kind:?}: {ended:?}");
        for r in e.robots() {
            assert_eq!(r.episodes_done, 2);
            let m = r.last_episode.unwrap();
            assert_eq!(m.steps, 25);
            if kind != TaskKind::Locomotion {
                assert!(m.success.is_some(), "{kind:?} reports success");
            }
        }
    }
}

#[test]
fn the_recovery_defaults_turn_on_self_collision() {
    for kind in [TaskKind::SelfRighting, TaskKind::StandUp] {
        let c = Config::for_task(kind);
        assert!(c.env.self_collision && c.task == kind);
        assert!(c.env.episode_s >= c.self_righting.success.deadline_s.min(3.0));
        c.validate("defaults").unwrap();
        let back = Config::from_toml(&c.to_toml(), "roundtrip").unwrap();
        assert_eq!(back, c);
    }
    // A file naming the task starts from that task's defaults.
    let c = Config::from_toml("task = \"stand-up\"\n[env]\nnum_envs = 8\n", "t.toml").unwrap();
    assert_eq!(c.env.num_envs, 8);
    assert_eq!(
        c.env.episode_s,
        Config::for_task(TaskKind::StandUp).env.episode_s
    );
    let e = Config::from_toml("[stand_up.success]\nhold_s = -1.0\n", "t.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("stand_up.success.hold_s"), "{e}");
}

#[test]
fn the_fall_curriculum_grows_the_tilt_and_evaluation_draws_every_orientation() {
    use anymal::config::FallCurriculum;
    use anymal::recovery::tilted_quaternion;
    use rand::SeedableRng;
    use std::f64::consts::{FRAC_PI_2, PI};
    let c = FallCurriculum {
        start_tilt: FRAC_PI_2,
        tilt_iterations: 100,
    };
    assert_eq!(c.max_tilt(0), FRAC_PI_2);
    assert!((c.max_tilt(50) - 0.75 * PI).abs() < 1e-12);
    assert_eq!(c.max_tilt(100), PI);
    assert_eq!(c.max_tilt(1000), PI);
    let off = FallCurriculum {
        tilt_iterations: 0,
        ..c
    };
    assert_eq!(off.max_tilt(0), PI);

    // Drawn orientations stay within the tilt; with pi the body z axis is uniform on the
    // sphere (cos of the tilt uniform in [-1, 1]: mean 0, mean square 1/3).
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let tilt_of = |q: [f64; 4]| {
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[3], q[0], q[1], q[2],
        ));
        (q * nalgebra::Vector3::z()).z.clamp(-1.0, 1.0).acos()
    };
    for max in [0.3, FRAC_PI_2, 2.5] {
        let mut largest: f64 = 0.0;
        for _ in 0..2000 {
            largest = largest.max(tilt_of(tilted_quaternion(&mut rng, max)));
        }
        assert!(
            largest <= max + 1e-9 && largest > max - 0.05,
            "{max}: {largest}"
        );
    }
    let n = 20000;
    let (mut m1, mut m2) = (0.0, 0.0);
    for _ in 0..n {
        let c = tilt_of(tilted_quaternion(&mut rng, PI)).cos();
        m1 += c / n as f64;
        m2 += c * c / n as f64;
    }
    assert!(
        m1.abs() < 0.02 && (m2 - 1.0 / 3.0).abs() < 0.02,
        "{m1} {m2}"
    );

    // The environment draws from the curriculum only once the trainer has set an iteration:
    // an evaluation environment (no iteration) meets backs; a first training iteration with
    // a start of 0.6 rad draws falls that end far less tilted (a drop with folded legs can
    // still topple further while it settles).
    let n = 32;
    let mut cfg = Config::for_task(TaskKind::SelfRighting);
    cfg.env.num_envs = n;
    cfg.self_righting.curriculum = FallCurriculum {
        start_tilt: 0.6,
        tilt_iterations: 100,
    };
    let task = anymal::tasks::make(cfg.task, &cfg).unwrap();
    let mut e = AnymalEnv::new(cfg, task, false).unwrap();
    let mut b = Bufs::new(n, e.obs_dim());
    let tilts = |e: &AnymalEnv| -> (f64, usize) {
        let t: Vec<f64> = e
            .robots()
            .iter()
            .map(|r| costs::tilt(r.sim.kin.gravity_base))
            .collect();
        (
            t.iter().sum::<f64>() / t.len() as f64,
            t.iter().filter(|&&x| x > 2.3).count(),
        )
    };
    e.reset(11, &mut b.obs);
    let (eval_mean, eval_backs) = tilts(&e);
    e.on_iteration(0);
    e.reset(11, &mut b.obs);
    let (curr_mean, curr_backs) = tilts(&e);
    assert!(
        eval_backs >= 4,
        "evaluation starts include backs: {eval_backs}"
    );
    assert!(
        curr_backs * 3 <= eval_backs && curr_mean + 0.4 < eval_mean,
        "curriculum starts: mean tilt {curr_mean:.2} rad, {curr_backs} backs; evaluation: \
         {eval_mean:.2} rad, {eval_backs} backs"
    );
}

#[test]
fn training_staggers_the_first_episode_ends_and_evaluation_does_not() {
    let n = 16;
    let mut c = Config::for_task(TaskKind::StandUp);
    assert!(c.env.stagger_episodes, "on for the recovery tasks");
    assert!(!Config::for_task(TaskKind::Locomotion).env.stagger_episodes);
    c.env.num_envs = n;
    c.env.episode_s = 0.2;
    let task = anymal::tasks::make(c.task, &c).unwrap();
    let mut e = AnymalEnv::new(c, task, true).unwrap();
    let steps = e.episode_steps() as usize;
    assert_eq!(steps, 20);
    let mut b = Bufs::new(n, e.obs_dim());
    e.reset(4, &mut b.obs);
    // The trainer's first iteration: each robot's first episode gets a limit in [1, 20].
    e.on_iteration(0);
    let zero = vec![0.0f32; n * 12];
    let mut first_end = vec![0usize; n];
    for k in 1..=2 * steps {
        b.step(&mut e, &zero);
        for i in 0..n {
            if b.trunc[i] && first_end[i] == 0 {
                first_end[i] = k;
            }
        }
    }
    assert!(
        first_end.iter().all(|&k| (1..=steps).contains(&k)),
        "{first_end:?}"
    );
    let mut distinct = first_end.clone();
    distinct.sort_unstable();
    distinct.dedup();
    assert!(distinct.len() >= 6, "spread: {first_end:?}");
    // Later episodes have the full length; a second call does not stagger again.
    e.on_iteration(1);
    for r in e.robots() {
        assert_eq!(r.truncate_at, None);
    }
    for k in 1..=steps {
        b.step(&mut e, &zero);
        for i in 0..n {
            if b.trunc[i] {
                assert_eq!(
                    (k + 2 * steps - first_end[i]) % steps,
                    0,
                    "robot {i}: full-length episodes after the first"
                );
            }
        }
    }
}

#[test]
fn training_resets_reuse_settled_falls_and_evaluation_drops_new_ones() {
    use anymal::recovery::FALL_POOL;
    let n = 6;
    let resets = 12;
    let run = |training: bool, reuse: f64| {
        let mut cfg = Config::for_task(TaskKind::SelfRighting);
        cfg.env.num_envs = n;
        cfg.self_righting.reuse = reuse;
        let task = anymal::tasks::make(cfg.task, &cfg).unwrap();
        let mut e = AnymalEnv::new(cfg, task, false).unwrap();
        let mut b = Bufs::new(n, e.obs_dim());
        if training {
            e.on_iteration(0);
        }
        e.reset(21, &mut b.obs);
        let mut starts = Vec::new();
        for _ in 0..resets {
            for i in 0..n {
                e.reset_robot(i).unwrap();
                let r = &e.robots()[i];
                assert!(is_fallen(r), "a start is fallen");
                assert_eq!(r.steps, 0);
                starts.push(r.sim.q.clone());
            }
        }
        let added: u64 = e.robots().iter().map(|r| r.falls.added()).sum();
        for r in e.robots() {
            assert!(r.falls.len() <= FALL_POOL);
            assert_eq!(r.falls.is_empty(), !training);
        }
        (added, starts)
    };
    let repeats = |starts: &[Vec<f64>]| {
        starts
            .iter()
            .enumerate()
            .filter(|(k, q)| {
                starts[..*k]
                    .iter()
                    .any(|p| p.iter().zip(q.iter()).all(|(a, b)| (a - b).abs() < 0.01))
            })
            .count()
    };
    let total = (n * (resets + 1)) as u64;
    // Evaluation (no training iteration) keeps no pool and drops a new fall at every reset;
    // so does training with reuse 0.
    let (added, eval_starts) = run(false, 0.75);
    assert_eq!(added, 0);
    assert_eq!(repeats(&eval_starts), 0);
    let (fresh, fresh_starts) = run(true, 0.0);
    assert_eq!(fresh, total);
    assert_eq!(repeats(&fresh_starts), 0);
    // Training with reuse 0.75: about a quarter of the resets drop a new fall; a reused start
    // is one of the robot's earlier settled falls (held 0.05 s: within millimetres).
    let (added, starts) = run(true, 0.75);
    let reused = total - added;
    let expected = 0.75 * (n * resets) as f64;
    assert!(
        (reused as f64 - expected).abs() < 0.25 * expected,
        "{reused} reused of {} resets (expected about {expected})",
        n * resets
    );
    let repeated = repeats(&starts);
    assert!(
        repeated as f64 >= 0.5 * expected,
        "{repeated} starts repeat an earlier one"
    );
}
