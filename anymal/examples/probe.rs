use anymal::config::{Config, TaskKind};
use anymal::env::AnymalEnv;
use rl::env::{StepBuffers, VecEnv};
fn main() {
    for kind in [TaskKind::StandUp, TaskKind::SelfRighting] {
        let mut c = Config::for_task(kind);
        c.env.num_envs = 16;
        let task = anymal::tasks::make(kind, &c).unwrap();
        let t0 = std::time::Instant::now();
        let mut env = AnymalEnv::new(c, task, false).unwrap();
        let od = env.obs_dim();
        let n = 16;
        let mut obs = vec![0.0; n * od];
        env.reset(1, &mut obs);
        println!("{:?} reset {:.3}s", kind, t0.elapsed().as_secs_f64());
        for r in env.robots().iter().take(6) {
            println!("  h {:.3} tilt {:.2} low {:.3} feet {:?} body {} base {} thigh {}", r.sim.kin.height, anymal::costs::tilt(r.sim.kin.gravity_base), r.sim.lowest_point(&env.ctx().shared), r.sim.kin.foot_height.map(|x| (x*1000.0).round()/1000.0), r.sim.summary.body_contacts, r.sim.summary.base_contact, r.sim.summary.thigh_contact);
        }
        let mut fo = vec![0.0; n * od];
        let act = vec![0.0f32; n * 12];
        let (mut rew, mut te, mut tr) = (vec![0.0; n], vec![false; n], vec![false; n]);
        for k in 0..300 {
            env.step(&act, StepBuffers { obs: &mut obs, rewards: &mut rew, terminated: &mut te, truncated: &mut tr, final_obs: &mut fo });
            if k == 0 || k == 99 || k == 299 {
                let r = &env.robots()[0];
                println!("  step {k}: h {:.3} tilt {:.2} feet {:?} contact {:?} body {} succ {:?} rew {:.4}", r.sim.kin.height, anymal::costs::tilt(r.sim.kin.gravity_base), r.sim.kin.foot_height.map(|x| (x*1000.0).round()/1000.0), r.sim.summary.foot_contact, r.sim.summary.body_contacts, r.episode.success, rew[0]);
            }
        }
        let succ = env.robots().iter().filter(|r| r.episode.success == Some(true)).count();
        println!("  zero-action success after 3 s: {succ}/{n}");
    }
}
