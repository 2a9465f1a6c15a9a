//! The rough-terrain locomotion task (`locomotion-rough`): its observation (the locomotion
//! state and the height scan), the terrain curriculum's placement, promotion and demotion,
//! episodes ending at their time limit, and its configuration errors.

use anymal::config::{Config, TaskKind};
use anymal::env::AnymalEnv;
use anymal::locomotion::Locomotion;
use anymal::rough::{RoughLocomotion, LOCOMOTION_DIM};
use anymal::task::Task;
use anymal::terrain::{FieldConfig, TerrainConfig};
use rl::env::{StepBuffers, VecEnv};
use std::sync::Arc;

/// The task's defaults on a small field (4 x 4 tiles), `n` robots.
fn config(n: usize) -> Config {
    let mut c = Config::for_task(TaskKind::LocomotionRough);
    c.env.num_envs = n;
    c.train.threads = 1;
    // Robots on rows 0-3 (the defaults start every robot on row 0), episodes of one length.
    c.rough.levels.initial_max_level = 3;
    c.env.stagger_episodes = false;
    c.terrain = TerrainConfig::Field(FieldConfig {
        rows: 4,
        cols: 4,
        ..FieldConfig::default()
    });
    c
}

fn env(c: &Config, training: bool) -> (AnymalEnv, Arc<RoughLocomotion>) {
    let task = Arc::new(RoughLocomotion::new(c).unwrap());
    (
        AnymalEnv::new(c.clone(), task.clone(), training).unwrap(),
        task,
    )
}

#[test]
fn the_observation_is_the_locomotion_state_and_the_height_scan() {
    let c = config(3);
    let (mut e, task) = env(&c, false);
    let dim = task.obs_dim();
    assert_eq!(dim, LOCOMOTION_DIM + 17 * 11);
    assert_eq!(e.obs_dim(), dim);
    let mut obs = vec![0.0; 3 * dim];
    e.reset(4, &mut obs);
    for i in 0..3 {
        let o = &obs[i * dim..(i + 1) * dim];
        // The locomotion part, as the flat task writes it for the same robot (noise off).
        let mut want = vec![0.0; LOCOMOTION_DIM];
        let mut r = e.robots()[i].clone();
        Locomotion.observe(e.ctx(), &mut r, false, &mut want);
        assert_eq!(&o[..LOCOMOTION_DIM], &want[..], "robot {i}");
        // The scan: base height over the ground at each point of the heading-frame grid.
        let r = &e.robots()[i];
        let kin = r.sim.kin;
        let terrain = &e.ctx().shared.terrain;
        for p in 0..task.scan().len() {
            let [x, y] = task
                .scan()
                .world_point(p, [kin.base_pos[0], kin.base_pos[1]], kin.yaw);
            let want = (kin.base_pos[2] - terrain.height(x, y) - 0.5).clamp(-1.0, 1.0);
            let got = o[LOCOMOTION_DIM + p] as f64;
            assert!(
                (got - want).abs() < 1e-5,
                "robot {i} point {p}: {got} vs {want}"
            );
        }
        // Standing on the ground, the point under the base reads about the stance height.
        let centre = o[LOCOMOTION_DIM + 8 * 11 + 5] as f64 + 0.5;
        assert!((0.4..0.75).contains(&centre), "robot {i}: {centre}");
    }
}

#[test]
fn robots_start_on_their_tiles_and_the_curriculum_moves_them() {
    let c = config(16);
    let (mut e, _) = env(&c, true);
    let mut obs = vec![0.0; 16 * e.obs_dim()];
    e.reset(9, &mut obs);
    let layout = e.ctx().shared.terrain.field_layout().unwrap().clone();
    let spread = c.rough.levels.spawn_spread;
    for r in e.robots() {
        let m = r.terrain;
        assert!(m.placed && m.level <= c.rough.levels.initial_max_level.min(3));
        let centre = layout.tile_center(m.level, m.col);
        let p = r.sim.kin.base_pos;
        assert!(
            (p[0] - centre[0]).abs() <= spread + 1e-9 && (p[1] - centre[1]).abs() <= spread + 1e-9,
            "{p:?} on tile ({}, {}) at {centre:?}",
            m.level,
            m.col
        );
        assert_eq!(layout.tile_at(p[0], p[1]), Some((m.level, m.col)));
    }
    // Robot 0 walked 5 m (more than half a tile of 8 m): one row up, same column. Robot 1
    // was asked for 10 m and stayed: one row down (or stays on row 0).
    let (l0, c0) = (e.robots()[0].terrain.level, e.robots()[0].terrain.col);
    let (l1, c1) = (e.robots()[1].terrain.level, e.robots()[1].terrain.col);
    {
        let r = &mut e.robots_mut()[0];
        let mut q = r.sim.q.clone();
        q[0] += 3.0;
        q[1] += 4.0;
        let v = r.sim.v.clone();
        e.set_robot_state(0, &q, &v).unwrap();
    }
    e.robots_mut()[1].terrain.commanded = [6.0, 8.0];
    e.reset_robot(0).unwrap();
    e.reset_robot(1).unwrap();
    let m0 = e.robots()[0].terrain;
    let m1 = e.robots()[1].terrain;
    assert_eq!(m0.col, c0);
    assert_eq!(m1.col, c1);
    if l0 + 1 < layout.rows {
        assert_eq!(m0.level, l0 + 1);
    }
    assert_eq!(m1.level, l1.saturating_sub(1));
}

#[test]
fn the_commanded_distance_is_integrated_and_episodes_end_at_the_time_limit() {
    let mut c = config(2);
    c.env.episode_s = 1.0;
    c.commands.zero_fraction = 0.0;
    let (mut e, _) = env(&c, true);
    let (n, dim) = (2, e.obs_dim());
    let mut obs = vec![0.0; n * dim];
    let mut fo = vec![0.0; n * dim];
    let (mut rw, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    e.reset(3, &mut obs);
    let steps = e.episode_steps();
    let cmd = e.robots()[0].command;
    let mut want = [0.0f64; 2];
    // Hold the nominal stance (zero actions): no fall within a second.
    let actions = vec![0.0f32; n * 12];
    for k in 1..=steps {
        e.step(
            &actions,
            StepBuffers {
                obs: &mut obs,
                rewards: &mut rw,
                terminated: &mut te,
                truncated: &mut tr,
                final_obs: &mut fo,
            },
        );
        assert!(!te.iter().any(|t| *t), "no fall at step {k}");
        if k < steps {
            assert!(
                !tr.iter().any(|t| *t),
                "no truncation before step {steps} ({k})"
            );
            // The command turned by the heading the base had at each step.
            let (s, c) = e.robots()[0].sim.kin.yaw.sin_cos();
            let dt = e.ctx().dt();
            want[0] += (c * cmd[0] - s * cmd[1]) * dt;
            want[1] += (s * cmd[0] + c * cmd[1]) * dt;
            let got = e.robots()[0].terrain.commanded;
            assert!(
                (got[0] - want[0]).abs() < 1e-9 && (got[1] - want[1]).abs() < 1e-9,
                "step {k}: {got:?} vs {want:?}"
            );
        }
    }
    assert!(
        tr.iter().all(|t| *t),
        "every episode ends at its time limit"
    );
    assert_eq!(
        e.robots()[0].terrain.commanded,
        [0.0; 2],
        "a new episode starts"
    );
}

#[test]
fn a_fall_on_rough_terrain_is_the_base_down_not_a_leg_on_an_edge() {
    let c = config(1);
    let (mut e, task) = env(&c, true);
    let mut obs = vec![0.0; e.obs_dim()];
    e.reset(5, &mut obs);
    let ctx = e.ctx();
    let standing = e.robots()[0].clone();
    // Judged through `evaluate`, the path the environment's step takes, with the contact
    // summary of a robot whose thigh brushes a stair edge, of one whose base sits low over
    // a step's tread, and of one whose base touches the ground.
    let judged = |edit: &dyn Fn(&mut anymal::task::RobotState)| {
        let mut rough = standing.clone();
        edit(&mut rough);
        let mut flat = rough.clone();
        (
            task.evaluate(ctx, &mut rough).terminated,
            Locomotion.evaluate(ctx, &mut flat).terminated,
        )
    };
    assert_eq!(judged(&|_| {}), (false, false), "standing");
    assert_eq!(
        judged(&|r| r.sim.summary.thigh_contact = true),
        (false, true),
        "a thigh on a stair edge ends only the flat task's episode"
    );
    assert_eq!(
        judged(&|r| r.sim.kin.height = 0.2),
        (false, true),
        "the base low over a step's tread beneath it, the feet on the step below"
    );
    let over_feet = anymal::rough::height_over_feet_ground(&standing);
    assert!((0.4..0.7).contains(&over_feet), "standing: {over_feet} m");
    assert_eq!(
        judged(&|r| {
            r.sim.kin.base_pos[2] -= over_feet - 0.3;
            r.sim.kin.height -= over_feet - 0.3;
        }),
        (true, true),
        "the base 0.3 m over the ground the feet stand on: on its knees"
    );
    assert_eq!(
        judged(&|r| r.sim.summary.base_contact = true),
        (true, true),
        "the base on the ground is a fall on both"
    );
}

#[test]
fn configuration_errors_name_the_field() {
    let mut c = Config::for_task(TaskKind::LocomotionRough);
    c.validate("defaults").unwrap();
    c.terrain = TerrainConfig::Flat;
    let e = c.validate("test").unwrap_err().to_string();
    assert!(e.contains("terrain.kind") && e.contains("field"), "{e}");
    let mut c = Config::for_task(TaskKind::LocomotionRough);
    c.terrain = TerrainConfig::Field(FieldConfig {
        rows: 1,
        cols: 1,
        border: 0.5,
        ..FieldConfig::default()
    });
    c.rough.scan.x = [-5.0, 5.0];
    let e = c.validate("test").unwrap_err().to_string();
    assert!(e.contains("rough.scan.x") && e.contains("larger"), "{e}");
    assert!(RoughLocomotion::new(&c).is_err());
}

#[test]
fn the_terrain_table_evaluates_every_cell() {
    use anymal::terrain::TileKind;
    let cells = anymal::eval::terrain_cells();
    // Every kind at the five difficulties, and the 0.10 m stairs up and down (the 0.3 rad
    // slope is difficulty 0.75, one of the five).
    assert_eq!(cells.len(), 5 * TileKind::ALL.len() + 2);
    let field = FieldConfig::default();
    let d10 = field.difficulty_for_step(0.10).unwrap();
    let d03 = field.difficulty_for_slope(0.3).unwrap();
    for (kind, d) in [
        (TileKind::StairsUp, d10),
        (TileKind::StairsDown, d10),
        (TileKind::SmoothSlope, d03),
        (TileKind::RoughSlope, 0.0),
    ] {
        assert!(
            cells.iter().any(|c| c.0 == kind && (c.1 - d).abs() < 1e-12),
            "{kind:?} at {d}"
        );
    }
    // A standing robot (zero actions) on every cell: one short episode each, no fall on flat
    // ground, the cells in order with their parameters.
    let mut c = config(2);
    c.eval.episode_s = 0.2;
    let task = Arc::new(RoughLocomotion::new(&c).unwrap());
    let mut actor = |_: &[f32], a: &mut [f32]| a.fill(0.0);
    let mut seen = 0;
    let table =
        anymal::eval::terrain_table(&c, task, &mut actor, 2, 2, 5, &mut |_| seen += 1).unwrap();
    assert_eq!(table.len(), cells.len() + 1);
    assert_eq!(seen, table.len());
    assert_eq!(table[0].kind, "flat");
    assert_eq!(table[0].report.fall_rate, 0.0);
    for (cell, (kind, d)) in table[1..].iter().zip(&cells) {
        assert_eq!(cell.kind, kind.name());
        assert_eq!(cell.difficulty, *d);
        assert_eq!(cell.report.episodes, 2);
    }
    let stairs = table
        .iter()
        .find(|t| t.kind == "stairs_up" && (t.difficulty - d10).abs() < 1e-12)
        .unwrap();
    assert_eq!(stairs.parameter, "step 0.100 m");
    let text = anymal::eval::terrain_table_text(&table);
    assert_eq!(text.lines().count(), table.len() + 1);
}

/// `rough.warm_start`: the embedded default starts from the shipped flat-ground locomotion
/// policy (97 observations, 12 actions); an empty name means a random start; an unknown name,
/// a shipped policy of another task and a policy file of another size are refused, naming
/// the field.
#[test]
fn the_warm_start_is_the_shipped_locomotion_policy_and_bad_ones_are_refused() {
    let c = Config::for_task(TaskKind::LocomotionRough);
    assert_eq!(c.rough.warm_start, "locomotion");
    let (path, policy) = anymal::rough::warm_start_policy(&c).unwrap().unwrap();
    assert!(
        path.ends_with("locomotion.safetensors"),
        "{}",
        path.display()
    );
    assert_eq!(
        (policy.obs_dim(), policy.action_dim()),
        (LOCOMOTION_DIM, 12)
    );
    let mut none = c.clone();
    none.rough.warm_start = String::new();
    assert!(anymal::rough::warm_start_policy(&none).unwrap().is_none());
    for (name, expect) in [
        ("no-such-policy", "no-such-policy"),
        ("stand-up", "stand-up"),
        ("self-righting.safetensors", "self-righting"),
    ] {
        let mut bad = c.clone();
        bad.rough.warm_start = name.into();
        if name.ends_with(".safetensors") {
            bad.rough.warm_start = anymal::shipped::policies_dir()
                .join(name)
                .display()
                .to_string();
        }
        let e = anymal::rough::warm_start_policy(&bad)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("rough.warm_start") && e.contains(expect),
            "{name}: {e}"
        );
    }
}

/// The rough task drives ANYmal C's 80 N m torque limit and still starts from the flat policy
/// trained at 40 N m (`shipped::drive_admits`: only a higher limit is admitted); a lower limit
/// or another drive model is refused, naming `rough.warm_start`.
#[test]
fn the_warm_start_admits_a_higher_torque_limit_only() {
    let c = Config::for_task(TaskKind::LocomotionRough);
    let flat = Config::for_task(TaskKind::Locomotion);
    let (run, trained) = (
        c.actuator.limits().unwrap(),
        flat.actuator.limits().unwrap(),
    );
    assert_eq!(run.max_torque, anymal::config::ROUGH_MAX_TORQUE);
    assert!(run.max_torque > trained.max_torque);
    assert!(anymal::shipped::drive_admits(&flat.actuator, &c.actuator));
    assert!(!anymal::shipped::drive_admits(&c.actuator, &flat.actuator));
    assert!(anymal::rough::warm_start_policy(&c).unwrap().is_some());
    let mut lower = c.clone();
    lower.actuator.limits_mut().unwrap().max_torque = trained.max_torque - 1.0;
    let mut other = c.clone();
    other.actuator =
        actuator::ActuatorConfig::named("pd", actuator::PdGains { kp: 80.0, kd: 2.0 }).unwrap();
    for bad in [lower, other] {
        let e = anymal::rough::warm_start_policy(&bad)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("rough.warm_start") && e.contains("drive"),
            "{e}"
        );
    }
}
