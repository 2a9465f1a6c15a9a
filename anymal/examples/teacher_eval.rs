//! Evaluates the self-righting teacher of a run (its `teacher.json`, with the run's
//! `anymal.toml`) as `anymal eval` evaluates a policy, and prints the report:
//! `cargo run --release -p anymal --example teacher_eval -- RUN_DIR [EPISODES] [SIDE]`.
//! `SIDE` overrides the program's mirroring side (0: never mirror), the environment variables
//! `STAND` and `SWITCH` its standing and switching times (s), for comparisons; with `DIAG` set
//! it prints instead the end state of every upright robot of 128 falls that did not succeed;
//! with `TIMES` set, for 256 falls, when each was first upright, how many rolls it took and
//! when it succeeded (where the time of the late ones goes).

use anymal::config::Config;
use anymal::teacher::{evaluate, RollProgram};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(args.get(1).expect("usage: teacher_eval RUN_DIR"));
    let episodes: usize = args.get(2).map_or(Ok(256), |a| a.parse())?;
    let path = dir.join("anymal.toml");
    let config = Config::from_toml(
        &std::fs::read_to_string(&path)?,
        &path.display().to_string(),
    )?;
    let mut program: RollProgram = serde_json::from_str(&std::fs::read_to_string(
        dir.join(anymal::teacher::PROGRAM_FILE),
    )?)?;
    if let Some(s) = args.get(3) {
        program.side = s.parse()?;
    }
    if let Ok(s) = std::env::var("STAND") {
        program.stand_s = s.parse()?;
    }
    if let Ok(s) = std::env::var("SWITCH") {
        program.switch_s = s.parse()?;
    }
    if std::env::var("DIAG").is_ok() {
        return diagnose(&config, &program, 128, false);
    }
    if std::env::var("TIMES").is_ok() {
        return diagnose(&config, &program, 256, true);
    }
    let t = std::time::Instant::now();
    let report = evaluate(&config, &program, episodes, 256, 1)?;
    println!("{}", report.table());
    println!("side {} ({:.0} s)", program.side, t.elapsed().as_secs_f64());
    Ok(())
}

/// Plays the teacher on `n` random falls for one evaluation episode and prints the end state
/// of every upright robot that is not in the success state, or (`times`) the timeline of
/// every fall.
fn diagnose(config: &Config, program: &RollProgram, n: usize, times: bool) -> anyhow::Result<()> {
    use anymal::env::AnymalEnv;
    use anymal::teacher::Phase;
    use anymal::teacher::Teacher;
    use rl::env::{StepBuffers, VecEnv};
    let mut c = config.clone();
    c.env.num_envs = n;
    c.env.episode_s = c.eval.episode_s;
    c.env.stagger_episodes = false;
    let task = anymal::tasks::make(c.task, &c)?;
    let mut env = AnymalEnv::new(c.clone(), task, false)?;
    env.set_curriculum(1.0);
    let (od, ad) = (env.obs_dim(), env.action_dim());
    let dt = env.ctx().dt();
    let mut obs = vec![0.0; n * od];
    let mut fo = vec![0.0; n * od];
    let (mut rew, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    let mut act = vec![0.0f32; n * ad];
    env.reset(1, &mut obs);
    let mut teachers = vec![Teacher::new(c.env.action_scale); n];
    // Per fall: first upright (s), rolls started, sittings started, restands.
    let mut first_up = vec![None::<f64>; n];
    let mut rolls = vec![0usize; n];
    let mut sits = vec![0usize; n];
    let mut mirror0 = vec![false; n];
    let mut g0 = vec![[0.0; 3]; n];
    // Since when (s) the tilt, joint and feet conditions of the success state have held, and
    // their values when the success was first recorded.
    let mut since = vec![[None::<f64>; 3]; n];
    let mut at_success = vec![[None::<f64>; 3]; n];
    let sc = c.self_righting.success.clone();
    for _ in 0..env.episode_steps() - 1 {
        for (i, r) in env.robots().iter().enumerate() {
            let out = &mut act[i * ad..(i + 1) * ad];
            let (g, q) = (&r.sim.kin.gravity_base, r.sim.joint_pos());
            let before = teachers[i].phase();
            teachers[i].act(program, r.steps, dt, g, q, true, out);
            let after = teachers[i].phase();
            if before.is_none() {
                g0[i] = *g;
            }
            match (before, after) {
                (b, Some(Phase::Roll { start, mirror })) if !matches!(b, Some(Phase::Roll { start: s, .. }) if s == start) =>
                {
                    if rolls[i] == 0 {
                        mirror0[i] = mirror;
                    }
                    rolls[i] += 1;
                }
                (b, Some(Phase::Sit { start, .. })) if !matches!(b, Some(Phase::Sit { start: s, .. }) if s == start) =>
                {
                    sits[i] += 1;
                }
                _ => {}
            }
            if first_up[i].is_none() && anymal::costs::tilt(*g) < anymal::teacher::UPRIGHT_TILT {
                first_up[i] = Some(r.steps as f64 * dt);
            }
            let e = anymal::recovery::end_state(r, &anymal::robot::SITTING_JOINTS);
            let holds = [
                e.tilt <= sc.max_tilt,
                e.max_joint_error <= sc.max_joint_error,
                e.feet_down == 4,
            ];
            for k in 0..3 {
                since[i][k] = match (holds[k], since[i][k]) {
                    (false, _) => None,
                    (true, None) => Some(r.steps as f64 * dt),
                    (true, s) => s,
                };
            }
            if r.episode.success_time.is_some() && at_success[i][0].is_none() {
                at_success[i] = since[i];
            }
        }
        env.step(
            &act,
            StepBuffers {
                obs: &mut obs,
                rewards: &mut rew,
                terminated: &mut te,
                truncated: &mut tr,
                final_obs: &mut fo,
            },
        );
    }
    if times {
        println!(
            "fall  tilt0  g0y    mirror0  first_up  rolls  sits  success  since(tilt joints feet)"
        );
        for (i, r) in env.robots().iter().enumerate() {
            let fmt = |t: Option<f64>| t.map_or("-".to_string(), |t| format!("{t:.2}"));
            println!(
                "{i:4} {:6.2} {:+6.2} {:7} {:>9} {:6} {:5} {:>8} {:>6} {:>6} {:>6}",
                anymal::costs::tilt(g0[i]),
                g0[i][1],
                mirror0[i],
                fmt(first_up[i]),
                rolls[i],
                sits[i],
                fmt(r.episode.success_time),
                fmt(at_success[i][0]),
                fmt(at_success[i][1]),
                fmt(at_success[i][2])
            );
        }
        return Ok(());
    }
    let goal = anymal::robot::SITTING_JOINTS;
    for (i, r) in env.robots().iter().enumerate() {
        let t = anymal::costs::tilt(r.sim.kin.gravity_base);
        let q = r.sim.joint_pos();
        let feet = anymal::recovery::feet_down(r);
        let errs: Vec<String> = (0..12).map(|j| format!("{:+.1}", q[j] - goal[j])).collect();
        let ok = r.episode.success_time.is_some();
        if t < 1.2 && !ok {
            println!(
                "{i:3} tilt {t:.2} feet {feet} h {:.2} {:?} {:?}",
                r.sim.kin.height,
                errs.join(" "),
                teachers[i].phase()
            );
        }
    }
    Ok(())
}
