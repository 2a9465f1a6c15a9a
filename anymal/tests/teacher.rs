//! The self-righting teacher (anymal::teacher): the program is the documented sinusoid, its
//! mirror swaps left and right; the closed loop rolls, stands, sits, rolls again after a
//! fall and switches sides after `switch_s`; a small search and clone run end to end and the
//! clone fits.

use anymal::config::TeacherConfig;
use anymal::config::{Config, TaskKind};
use anymal::robot::{NJ, NOMINAL_JOINTS, SITTING_JOINTS};
use anymal::teacher::{
    clone_into, mirror_joint, search, Phase, RollProgram, Teacher, FALLS_PER_PROGRAM,
    TASK_FALLS_PER_PROGRAM, UPRIGHT_TILT,
};
use rand::SeedableRng;
use rl::mlp::{Activation, Init, Mlp, MlpConfig};
use rl::normalizer::ObsNormalizer;
use std::f64::consts::PI;

fn program() -> RollProgram {
    let mut p = RollProgram {
        offset: [0.0; NJ],
        amplitude: [0.0; NJ],
        phase: [0.0; NJ],
        frequency: 1.5,
        side: 1.0,
        stand_s: 0.3,
        switch_s: 1.5,
        sit_tilt: anymal::teacher::UPRIGHT_TILT,
    };
    for j in 0..NJ {
        p.offset[j] = 0.1 * j as f64 - 0.5;
        p.amplitude[j] = 1.0 + 0.05 * j as f64;
        p.phase[j] = 0.3 * j as f64;
    }
    p
}

/// `a_j(t) = b_j + A_j sin(2π f t + φ_j)` at hand-picked times; the mirrored program plays
/// the other side's joint (HAA negated).
#[test]
fn the_program_is_the_documented_sinusoid_and_its_mirror_swaps_sides() {
    let p = program();
    // Joint 0 at t = 0: b + A sin(0) = b; at a quarter period: b + A.
    assert!((p.action(0, 0.0) - -0.5).abs() < 1e-12);
    assert!((p.action(0, 1.0 / (4.0 * 1.5)) - 0.5).abs() < 1e-12);
    // Joint 5 at t = 0.2 s: -0.5 + 0.5 + 1.25 sin(2π·1.5·0.2 + 1.5).
    let want = 1.25 * (2.0 * PI * 0.3 + 1.5).sin();
    assert!((p.action(5, 0.2) - want).abs() < 1e-12);
    // Joint order LF (0..3), LH (3..6), RF (6..9), RH (9..12): LF and RF swap, LH and RH
    // swap; HAA (j % 3 == 0) flips.
    assert_eq!(anymal::robot::JOINT_NAMES[6], "RF_HAA");
    assert_eq!(mirror_joint(0), (6, -1.0));
    assert_eq!(mirror_joint(4), (10, 1.0));
    assert_eq!(mirror_joint(8), (2, 1.0));
    assert_eq!(mirror_joint(9), (3, -1.0));
    for j in 0..NJ {
        let (k, s) = mirror_joint(j);
        assert_eq!(mirror_joint(k), (j, s), "mirroring twice is the identity");
        // The sitting and nominal configurations are their own mirror images.
        assert!((SITTING_JOINTS[j] - s * SITTING_JOINTS[k]).abs() < 1e-12);
        assert!((NOMINAL_JOINTS[j] - s * NOMINAL_JOINTS[k]).abs() < 1e-12);
    }
    assert!((p.mirrored_action(0, 0.2) + p.action(6, 0.2)).abs() < 1e-12);
    assert!((p.mirrored_action(2, 0.2) - p.action(8, 0.2)).abs() < 1e-12);
    // side = +1 mirrors when gravity's lateral component is negative.
    assert!(p.mirror_for(&[0.0, -0.5, 0.8]) && !p.mirror_for(&[0.0, 0.5, 0.8]));
}

/// The closed loop at 100 Hz: rolls (mirrored by the side) until upright, stands for
/// `stand_s`, then holds the sitting targets; a sitting robot that tips over rolls again;
/// a roll that has not righted the base after `switch_s` restarts on the other side.
#[test]
fn the_teacher_rolls_stands_sits_and_rolls_again() {
    let p = program();
    let dt = 0.01;
    let scale = 1.0;
    let on_back = [0.0, -0.2, 0.98];
    let upright = [0.0, 0.0, -1.0];
    let sit = SITTING_JOINTS;
    let mut t = Teacher::new(scale);
    let mut out = [0.0f32; NJ];
    t.act(&p, 0, dt, &on_back, &sit, true, &mut out);
    let mirrored = Phase::Roll {
        start: 0,
        mirror: true,
    };
    assert_eq!(t.phase(), Some(mirrored));
    assert!((f64::from(out[0]) - p.mirrored_action(0, 0.0)).abs() < 1e-6);
    t.act(&p, 20, dt, &on_back, &sit, true, &mut out);
    assert!((f64::from(out[5]) - p.mirrored_action(5, 0.2)).abs() < 1e-6);
    // Upright at step 40: stand (nominal targets) for 0.3 s, then sit (action 0).
    t.act(&p, 40, dt, &upright, &sit, true, &mut out);
    assert_eq!(
        t.phase(),
        Some(Phase::Sit {
            start: 40,
            stand_s: p.stand_s
        })
    );
    for j in 0..NJ {
        let stand = (NOMINAL_JOINTS[j] - SITTING_JOINTS[j]) / scale;
        assert!((f64::from(out[j]) - stand).abs() < 1e-6);
    }
    t.act(&p, 69, dt, &upright, &sit, true, &mut out);
    assert!(out.iter().any(|&a| a != 0.0), "still standing at 0.29 s");
    t.act(&p, 71, dt, &upright, &sit, true, &mut out);
    assert!(out.iter().all(|&a| a == 0.0), "sitting after 0.3 s");
    // Mildly tilted: still sitting; fallen over again: a new roll, not mirrored this time.
    t.act(&p, 80, dt, &[0.0, 0.7, -0.7], &sit, true, &mut out);
    assert_eq!(
        t.phase(),
        Some(Phase::Sit {
            start: 40,
            stand_s: p.stand_s
        })
    );
    t.act(&p, 90, dt, &[0.0, 0.3, 0.9], &sit, true, &mut out);
    let again = Phase::Roll {
        start: 90,
        mirror: false,
    };
    assert_eq!(t.phase(), Some(again));
    assert!((f64::from(out[0]) - p.action(0, 0.0)).abs() < 1e-6);
    // Not upright 1.5 s later: the roll switches sides.
    t.act(&p, 239, dt, &on_back, &sit, true, &mut out);
    assert_eq!(t.phase(), Some(again));
    t.act(&p, 240, dt, &on_back, &sit, true, &mut out);
    let switched = Phase::Roll {
        start: 240,
        mirror: true,
    };
    assert_eq!(t.phase(), Some(switched));
    // Without sitting (the roll stage of the search) an upright robot keeps rolling.
    let mut roller = Teacher::new(scale);
    roller.act(&p, 0, dt, &upright, &sit, false, &mut out);
    roller.act(&p, 1, dt, &upright, &sit, false, &mut out);
    assert!(matches!(roller.phase(), Some(Phase::Roll { .. })));
    assert!((f64::from(out[1]) - p.action(1, 0.01)).abs() < 1e-6);
    roller.reset();
    assert_eq!(roller.phase(), None);
}

/// A sitting robot whose joint stays more than `STUCK_ANGLE` from sitting for `STUCK_S` stands
/// again for `RESTAND_S` and then sits; a joint that comes within the tolerance resets the clock.
#[test]
fn a_stuck_joint_makes_the_teacher_stand_again() {
    use anymal::teacher::{RESTAND_S, STUCK_ANGLE, STUCK_S};
    let mut p = program();
    p.stand_s = 0.1;
    let dt = 0.01;
    let upright = [0.0, 0.0, -1.0];
    let sit = SITTING_JOINTS;
    let mut stuck = SITTING_JOINTS;
    stuck[4] += STUCK_ANGLE + 0.5;
    let mut t = Teacher::new(1.0);
    let mut out = [0.0f32; NJ];
    // The first step of an episode rolls; upright at the next, the teacher sits.
    t.act(&p, 0, dt, &upright, &stuck, true, &mut out);
    t.act(&p, 1, dt, &upright, &stuck, true, &mut out);
    let first = Phase::Sit {
        start: 1,
        stand_s: 0.1,
    };
    assert_eq!(t.phase(), Some(first));
    // Standing (0.1 s, to step 11) does not count; from step 11 the joint is stuck.
    let stuck_steps = (STUCK_S / dt).round() as u64;
    for step in 2..11 + stuck_steps {
        t.act(&p, step, dt, &upright, &stuck, true, &mut out);
        assert_eq!(t.phase(), Some(first), "step {step}");
    }
    let again = Phase::Sit {
        start: 11 + stuck_steps,
        stand_s: RESTAND_S,
    };
    t.act(&p, 11 + stuck_steps, dt, &upright, &stuck, true, &mut out);
    assert_eq!(t.phase(), Some(again));
    assert!(out.iter().any(|&a| a != 0.0), "standing again");
    let sits_at = 11 + stuck_steps + (RESTAND_S / dt).round() as u64;
    t.act(&p, sits_at, dt, &upright, &sit, true, &mut out);
    assert!(
        out.iter().all(|&a| a == 0.0),
        "sitting after the second stand"
    );
    // A joint back within the tolerance: no new stand however long it sits.
    for step in sits_at..sits_at + 100 {
        t.act(&p, step, dt, &upright, &sit, true, &mut out);
    }
    assert_eq!(t.phase(), Some(again));
    // Stuck, then freed before STUCK_S: the clock starts again.
    let s0 = sits_at + 100;
    for step in s0..s0 + stuck_steps - 1 {
        t.act(&p, step, dt, &upright, &stuck, true, &mut out);
    }
    t.act(&p, s0 + stuck_steps - 1, dt, &upright, &sit, true, &mut out);
    for step in s0 + stuck_steps..s0 + 2 * stuck_steps - 1 {
        t.act(&p, step, dt, &upright, &stuck, true, &mut out);
    }
    assert_eq!(t.phase(), Some(again), "freed in between: no stand yet");
}

/// A rolling robot sits once its tilt is under the program's sitting tilt, not before.
#[test]
fn the_teacher_sits_under_the_programs_sitting_tilt() {
    let (dt, scale) = (0.01, 1.0);
    let sit = SITTING_JOINTS;
    let on_back = [0.0, 0.2, 0.98];
    // Tilted 0.9 rad on its side.
    let tilted = [0.0, 0.9f64.sin(), -0.9f64.cos()];
    let mut out = [0.0f32; NJ];
    for (sit_tilt, sits) in [(UPRIGHT_TILT, false), (1.0, true)] {
        let mut p = program();
        p.sit_tilt = sit_tilt;
        let mut t = Teacher::new(scale);
        t.act(&p, 0, dt, &on_back, &sit, true, &mut out);
        t.act(&p, 1, dt, &tilted, &sit, true, &mut out);
        assert_eq!(
            matches!(t.phase(), Some(Phase::Sit { start: 1, .. })),
            sits,
            "sitting tilt {sit_tilt}: {:?}",
            t.phase()
        );
    }
}

/// The embedded prior parses into a finite program with the documented frequency range; a
/// program written before the sitting tilt was searched sits under [`UPRIGHT_TILT`].
#[test]
fn the_prior_program_parses() {
    let p = RollProgram::prior();
    assert!((0.2..=3.0).contains(&p.frequency));
    assert!(p.stand_s >= 0.0 && p.switch_s >= 0.0);
    assert_eq!(p.sit_tilt, UPRIGHT_TILT);
    assert!(p
        .offset
        .iter()
        .chain(&p.amplitude)
        .chain(&p.phase)
        .all(|x| x.is_finite()));
}

/// Two generations of a small search report every generation with its plays and give a
/// finite program; cloning it into an actor lowers the fit's error and fits the normalizer
/// to the demonstrations.
#[test]
fn a_small_search_and_clone_run_end_to_end() {
    let mut config = Config::for_task(TaskKind::SelfRighting);
    config.env.episode_s = 1.0;
    config.train.threads = 1;
    config.self_righting.teacher = TeacherConfig {
        population: 8,
        roll_generations: 1,
        task_generations: 1,
        demo_robots: 4,
        demo_episodes: 1,
        ..TeacherConfig::default()
    };
    let mut seen = Vec::new();
    let p = search(&config, &mut |g| seen.push(*g)).unwrap();
    assert_eq!(seen.len(), 2);
    assert_eq!((seen[0].stage, seen[1].stage), (1, 2));
    assert_eq!(seen[0].plays, 8 * FALLS_PER_PROGRAM);
    assert_eq!(seen[1].plays, 8 * TASK_FALLS_PER_PROGRAM);
    assert!(seen
        .iter()
        .all(|g| g.good <= g.plays && g.elite_score.is_finite()));
    assert!(p.frequency >= 0.2 && p.frequency <= 3.0);
    assert!(p
        .offset
        .iter()
        .chain(&p.amplitude)
        .chain(&p.phase)
        .all(|x| x.is_finite()));

    let od = anymal::tasks::make(TaskKind::SelfRighting, &config)
        .unwrap()
        .obs_dim();
    let cfg = MlpConfig::new(od, &[32], NJ, Activation::Elu);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut actor = Mlp::new(&cfg, Init::default(), &mut rng).unwrap();
    let mut norm = ObsNormalizer::new(od, true, 5.0);
    let mut rounds = Vec::new();
    let last = clone_into(&config, &p, &mut actor, &mut norm, &mut |r| rounds.push(*r)).unwrap();
    // The teacher's round, then `dagger_rounds` rounds driven by the actor, each adding
    // 4 robots x 1 s at 100 Hz to the data.
    let want = 1 + config.self_righting.teacher.dagger_rounds;
    assert_eq!(rounds.len(), want);
    assert_eq!(last, rounds[want - 1]);
    for (k, r) in rounds.iter().enumerate() {
        assert_eq!((r.round, r.samples), (k, 400 * (k + 1)), "{r:?}");
        assert!((0.0..=1.0).contains(&r.righted));
    }
    let first = rounds[0].fit;
    assert!(first.final_loss < first.initial_loss, "{first:?}");
    // The normalizer holds the statistics of the first round only.
    assert!(
        (norm.stats.count - 400.0).abs() < 1.5,
        "{}",
        norm.stats.count
    );
}
