use anymal::config::{Config, TaskKind};
use anymal::env::AnymalEnv;
use rl::env::{StepBuffers, VecEnv};
fn main() {
    let kind = TaskKind::parse(&std::env::args().nth(1).unwrap_or("self-righting".into())).unwrap();
    let n = 32;
    let mut c = Config::for_task(kind);
    c.env.num_envs = n;
    if std::env::args().nth(2).is_some() { c.env.self_collision = false; }
    let task = anymal::tasks::make(kind, &c).unwrap();
    rayon::ThreadPoolBuilder::new().num_threads(1).build_global().unwrap();
    let mut env = AnymalEnv::new(c, task, false).unwrap();
    let od = env.obs_dim();
    let mut obs = vec![0.0; n * od];
    let t0 = std::time::Instant::now();
    env.reset(1, &mut obs);
    println!("reset {:.3}s", t0.elapsed().as_secs_f64());
    let mut fo = vec![0.0; n * od];
    let mut act = vec![0.0f32; n * 12];
    let (mut rew, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
    let t0 = std::time::Instant::now();
    let mut x = 0.1f32;
    let (mut ncont, mut nself, mut nsamp) = (0usize, 0usize, 0usize);
    for _ in 0..300 {
        for a in act.iter_mut() { x = (x * 3.7 + 0.31).fract(); *a = 2.0 * x - 1.0; }
        env.step(&act, StepBuffers { obs: &mut obs, rewards: &mut rew, terminated: &mut te, truncated: &mut tr, final_obs: &mut fo });
        for r in env.robots() { let rep = r.sim.world.report(); ncont += rep.contacts.len(); nself += rep.contacts.iter().filter(|c| c.contact.kind != contact::ContactKind::Ground).count(); nsamp += 1; }
    }
    let el = t0.elapsed().as_secs_f64();
    let nc: usize = env.robots().iter().map(|r| r.sim.summary.body_contacts).sum();
    println!("contacts per step {:.1}, self {:.1}", ncont as f64 / nsamp as f64, nself as f64 / nsamp as f64);
    println!("{} control steps/s on one thread; body contacts per robot at end {:.1}", 300.0 * n as f64 / el, nc as f64 / n as f64);
}
