//! What the contact solver's tolerance and sweep cap cost and change on the self-righting
//! task: `cargo run --release -p anymal --example solver_tolerance -- [ROBOTS] [STEPS]`.
//!
//! Robots start from the task's random falls (evaluation seeds) and are driven by the
//! self-righting teacher ([`anymal::teacher::RollProgram::prior`]) with the reference solver
//! (the solver's own defaults, tolerance 1e-9 m/s, 200 sweeps; the task's embedded
//! defaults use 1e-6 m/s). Before every control step the state is
//! copied into one robot per tested setting, which takes the same control step (the same
//! joint targets); the table gives, per setting, the thread CPU time of those control steps
//! against the reference's own, the mean number of sweeps of the last physics step, how often
//! the sweep cap was hit, and the difference of the velocities after the step from the
//! reference's (the one-step error; the trajectories themselves are the reference's, so no
//! chaotic divergence enters).

use anymal::config::{Config, TaskKind};
use anymal::env::AnymalEnv;
use anymal::robot::NJ;
use anymal::teacher::{RollProgram, Teacher};
use contact::{BisectionSettings, BisectionSolver, Solver};
use rl::env::VecEnv;
use support::cpu_time::thread_cpu_seconds;

struct Row {
    settings: BisectionSettings,
    seconds: f64,
    sweeps: f64,
    capped: usize,
    max_dv: f64,
    sum_dv: f64,
    /// Per control step, the worst of the Signorini, Coulomb and maximal-dissipation
    /// residuals of the last physics step (m/s), from a copy with the metrics on.
    worst: Vec<f64>,
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let robots: usize = args.get(1).map_or(Ok(32), |a| a.parse())?;
    let steps: usize = args.get(2).map_or(Ok(400), |a| a.parse())?;
    let mut config = Config::for_task(TaskKind::SelfRighting);
    config.env.num_envs = robots;
    config.env.stagger_episodes = false;
    // The reference: the bisection solver's own defaults, whatever the task's are.
    let reference = BisectionSettings::default();
    config.env.solver_tolerance = reference.tolerance;
    config.env.solver_max_sweeps = reference.max_iterations;
    let task = anymal::tasks::make(TaskKind::SelfRighting, &config)?;
    let mut env = AnymalEnv::new(config.clone(), task, false)?;
    env.set_curriculum(1.0);
    let mut obs = vec![0.0; robots * env.obs_dim()];
    env.reset(1, &mut obs);
    let shared = &env.ctx().shared;
    let dt = env.ctx().dt();
    let mut rows: Vec<Row> = [
        (1e-9, 200, 0.9, 0.99),
        (1e-6, 200, 0.9, 0.99),
        (1e-6, 50, 0.9, 0.99),
        (1e-9, 200, 0.5, 0.95),
        (1e-6, 200, 0.5, 0.95),
        (1e-6, 50, 0.5, 0.95),
        (1e-6, 200, 0.3, 0.9),
        (1e-6, 50, 0.3, 0.9),
    ]
    .iter()
    .map(|&(tolerance, max_iterations, alpha_min, alpha_decay)| Row {
        settings: BisectionSettings {
            tolerance,
            max_iterations,
            alpha_min,
            alpha_decay,
            ..reference
        },
        seconds: 0.0,
        sweeps: 0.0,
        capped: 0,
        max_dv: 0.0,
        sum_dv: 0.0,
        worst: Vec::new(),
    })
    .collect();
    let program = RollProgram::prior();
    let scale = config.env.action_scale;
    let clip = config.env.action_clip;
    let sitting = anymal::robot::SITTING_JOINTS;
    let mut ref_seconds = 0.0;
    let mut samples = 0usize;
    let mut action = [0.0f32; NJ];
    let mut targets = [0.0f64; NJ];
    for i in 0..robots {
        let mut sim = env.robots()[i].sim.clone();
        let mut tests: Vec<_> = rows
            .iter()
            .map(|r| {
                let mut s = sim.clone();
                s.world
                    .set_solver(Solver::Bisection(BisectionSolver::new(r.settings)));
                s
            })
            .collect();
        let mut checked: Vec<_> = rows
            .iter()
            .map(|r| -> anyhow::Result<_> {
                let mut s = sim.clone();
                s.world = contact::World::with_collision(
                    shared.model.clone(),
                    shared.collision.clone(),
                    shared.ground.clone(),
                    contact::WorldSettings {
                        metrics: true,
                        ..shared.settings
                    },
                )?;
                s.world
                    .set_solver(Solver::Bisection(BisectionSolver::new(r.settings)));
                Ok(s)
            })
            .collect::<anyhow::Result<_>>()?;
        let mut teacher = Teacher::new(scale);
        for step in 0..steps as u64 {
            let q = sim.joint_pos().to_vec();
            teacher.act(
                &program,
                step,
                dt,
                &sim.kin.gravity_base,
                &q,
                true,
                &mut action,
            );
            for j in 0..NJ {
                targets[j] = sitting[j] + scale * f64::from(action[j]).clamp(-clip, clip);
            }
            let state = sim.state();
            for (row, test) in rows.iter_mut().zip(&mut tests) {
                test.set_state(shared, &state).map_err(anyhow::Error::msg)?;
                let t = thread_cpu_seconds();
                test.control_step(shared, &targets)?;
                row.seconds += thread_cpu_seconds() - t;
                let stats = test.world.report().solve;
                row.sweeps += stats.iterations as f64;
                row.capped += usize::from(stats.iterations >= row.settings.max_iterations);
            }
            for (row, test) in rows.iter_mut().zip(&mut checked) {
                test.set_state(shared, &state).map_err(anyhow::Error::msg)?;
                test.control_step(shared, &targets)?;
                let m = test.world.report().metrics;
                let worst = m.signorini.max(m.coulomb).max(m.max_dissipation);
                row.worst.push(if worst.is_nan() { 0.0 } else { worst });
            }
            let t = thread_cpu_seconds();
            sim.control_step(shared, &targets)?;
            ref_seconds += thread_cpu_seconds() - t;
            for (row, test) in rows.iter_mut().zip(&tests) {
                let dv = sim
                    .v
                    .iter()
                    .zip(&test.v)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                row.max_dv = row.max_dv.max(dv);
                row.sum_dv += dv;
            }
            samples += 1;
        }
    }
    println!(
        "{robots} robots x {steps} control steps of the self-righting teacher; reference {:.1} us per control step",
        ref_seconds / samples as f64 * 1e6
    );
    println!("| tolerance (m/s) | max sweeps | alpha floor, decay | us/control step | speed vs reference | mean sweeps (last physics step) | capped | mean max abs dv (m/s, rad/s) | largest | residual median / 95th pct / max (m/s) | residual > 1e-3 m/s |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for r in &mut rows {
        let us = r.seconds / samples as f64 * 1e6;
        r.worst.sort_by(f64::total_cmp);
        let at = |q: f64| r.worst[((r.worst.len() - 1) as f64 * q) as usize];
        let over = r.worst.iter().filter(|&&w| w > 1e-3).count();
        print!(
            "| {:.0e} | {} | {}, {} | {:.1} | {:.2} | {:.1} | {:.2} % | {:.2e} | {:.2e} |",
            r.settings.tolerance,
            r.settings.max_iterations,
            r.settings.alpha_min,
            r.settings.alpha_decay,
            us,
            ref_seconds / r.seconds,
            r.sweeps / samples as f64,
            100.0 * r.capped as f64 / samples as f64,
            r.sum_dv / samples as f64,
            r.max_dv
        );
        println!(
            " {:.1e} / {:.1e} / {:.1e} | {:.1} % |",
            at(0.5),
            at(0.95),
            at(1.0),
            100.0 * over as f64 / r.worst.len() as f64
        );
    }
    Ok(())
}
