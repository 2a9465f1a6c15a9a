//! Every policy shipped in `policies/` still does its job in the current simulator, each with
//! the configuration it was trained with (fixed seeds, noise off, the mean action):
//! locomotion policies walk 5 s at 0.8 m/s without a fall (the rough-terrain one over 0.10 m
//! stairs); self-righting rights the robot from
//! a set of fixed falls; stand-up stands from fixed sitting starts; the behaviour selector
//! (with its height estimator) recovers from fixed falls within 5 s and walks on. A change to physics,
//! observations or actions that breaks a shipped policy fails here; when such a change is
//! intended, retrain and replace the policy (and its manifest entry) in the same change.

use anymal::config::TaskKind;
use anymal::eval::Evaluator;
use anymal::shipped::{policies_dir, read_manifest, resolve_entry};
use rl::policy::Policy;

fn figure(table: &toml::Table, key: &str) -> f64 {
    table
        .get(key)
        .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        .unwrap_or_else(|| panic!("manifest evaluation lacks `{key}`"))
}

#[test]
fn every_shipped_policy_still_does_its_job() {
    let dir = policies_dir();
    let manifest = read_manifest(&dir).unwrap();
    assert!(!manifest.policy.is_empty(), "policies are shipped");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    for entry in manifest.policy {
        let name = entry.name.clone();
        let s = resolve_entry(&dir, entry).unwrap();
        let mut policy = Policy::load(&s.policy_file).unwrap();
        let task: std::sync::Arc<dyn anymal::task::Task> =
            if s.config.task == TaskKind::BehaviorSelector {
                // The selector with its estimator, and its behaviours as the manifest ships them.
                let file = anymal::selector::estimator_path(&s.policy_file);
                std::sync::Arc::new(
                    anymal::selector::Selector::with_estimator(&s.config, &file).unwrap(),
                )
            } else {
                anymal::tasks::make(s.config.task, &s.config).unwrap()
            };
        assert_eq!(policy.obs_dim(), task.obs_dim(), "{name}");
        let mut config = s.config.clone();
        match s.config.task {
            TaskKind::Locomotion => {
                config.eval.episode_s = 5.0;
                let r = pool.install(|| {
                    let mut ev = Evaluator::new(&config, task, 4).unwrap();
                    ev.run(&mut policy, 4, 31, Some([0.8, 0.0, 0.0]))
                });
                assert_eq!(r.fall_rate, 0.0, "{name} falls: {}", r.table());
                assert!(r.vx_error < 0.25, "{name} tracks 0.8 m/s: {}", r.table());
                assert!(r.mean_speed > 0.6, "{name} walks: {}", r.table());
            }
            TaskKind::LocomotionRough => {
                // 5 s over a fixed field of 0.10 m stairs (climbing out of the pits and down
                // into the next), 8 robots at 0.8 m/s: no fall.
                use anymal::terrain::{FieldConfig, TerrainConfig, TileKind};
                config.eval.episode_s = 5.0;
                let d = FieldConfig::default().difficulty_for_step(0.10).unwrap();
                config.terrain = TerrainConfig::Field(FieldConfig::single(TileKind::StairsUp, d));
                let r = pool.install(|| {
                    let mut ev = Evaluator::new(&config, task, 8).unwrap();
                    ev.run(&mut policy, 8, 31, Some([0.8, 0.0, 0.0]))
                });
                assert_eq!(r.fall_rate, 0.0, "{name} falls on stairs: {}", r.table());
                assert!(r.mean_speed > 0.4, "{name} walks on stairs: {}", r.table());
            }
            TaskKind::SelfRighting | TaskKind::StandUp | TaskKind::BehaviorSelector => {
                let selector = s.config.task == TaskKind::BehaviorSelector;
                let n = if selector { 32 } else { 64 };
                let r = pool.install(|| {
                    let mut ev = Evaluator::new(&config, task, n).unwrap();
                    ev.run(&mut policy, n, 77, None)
                });
                let rate = r.success_within_deadline.unwrap();
                let shipped = figure(&s.entry.eval, "success_within_deadline");
                // The same policy in the same simulator succeeds about as often as when it was
                // shipped: on 64 fixed starts, at least its rate less three binomial standard
                // deviations (and less two starts). A change that breaks the behaviour falls far
                // below (the self-righting policy rights under 30 % of falls without its roll).
                let sd = (n as f64 * shipped * (1.0 - shipped)).sqrt();
                let need = (shipped * n as f64 - (3.0 * sd).max(2.0)).floor().max(1.0);
                assert!(
                    rate * n as f64 >= need,
                    "{name}: {} of {n} within the deadline, shipped with {:.1} %: {}",
                    rate * n as f64,
                    100.0 * shipped,
                    r.table()
                );
                if selector {
                    // Recovered, the whole controller walks on: it tracks the command.
                    let sel = r.selector.as_ref().unwrap();
                    assert!(
                        sel.after_steps > 0 && sel.after_error[0] < 0.3,
                        "{name} walks after recovery: {}",
                        r.table()
                    );
                }
            }
        }
    }
}

/// The critic shipped beside the locomotion policy (its manifest entry's `critic`): a run that
/// starts from the shipped policy by name takes it (`shipped::start_critic`), one that starts
/// from a policy file or from a shipped policy without a critic does not, a run whose
/// observation is shorter than the critic's is refused, and an entry whose critic file is
/// missing is refused naming it.
#[test]
fn the_locomotion_critic_ships_and_runs_that_start_from_the_policy_take_it() {
    use anymal::shipped::start_critic;
    let dir = policies_dir();
    let (path, critic) = start_critic("rough.warm_start", "locomotion", 284)
        .unwrap()
        .expect("the locomotion policy ships its critic");
    assert!(path.starts_with(&dir), "{}", path.display());
    // The locomotion observation in, one value out, the training's critic layers.
    let shipped = anymal::shipped::load(&dir, "locomotion").unwrap();
    let mut sizes = vec![97];
    sizes.extend(&shipped.config.train.policy.critic_hidden);
    sizes.push(1);
    assert_eq!(critic.config().sizes(), sizes);
    assert!(critic.params().iter().all(|p| p.is_finite()));

    let file = dir.join("locomotion.safetensors");
    let by_file = start_critic("rough.warm_start", file.to_str().unwrap(), 284).unwrap();
    assert!(by_file.is_none(), "a policy file brings no critic");
    assert!(start_critic("rough.warm_start", "", 284).unwrap().is_none());
    let without = start_critic("self_righting.init_policy", "self-righting", 97).unwrap();
    assert!(without.is_none(), "the self-righting clone has no critic");
    let e = start_critic("rough.warm_start", "locomotion", 50).unwrap_err();
    assert!(
        e.to_string().starts_with("rough.warm_start:") && e.to_string().contains("at most 50"),
        "{e}"
    );

    let mut entry = shipped.entry.clone();
    entry.critic = Some("no-such-critic.safetensors".into());
    let e = resolve_entry(&dir, entry).unwrap_err();
    assert!(e.to_string().contains("no-such-critic.safetensors"), "{e}");
}
