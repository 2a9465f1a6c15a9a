//! End to end through the `anymal` program: a short training run whose reward improves, then
//! `play --record`, `eval`, `plot` and `export` on its checkpoint, and the one-line errors
//! (exit code 2, nothing overwritten) for bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::{anymal, ok};

fn tmp(name: &str) -> PathBuf {
    common::fresh_dir("cli", name)
}

fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    lines
        .map(|l| {
            l.split(',')
                .nth(k)
                .unwrap()
                .parse::<f64>()
                .unwrap_or(f64::NAN)
        })
        .collect()
}

fn fails_with(out: &Output, needle: &str) {
    assert_eq!(
        out.status.code(),
        Some(2),
        "exit code; stderr {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(err.contains(needle), "`{needle}` in {err}");
}

#[test]
fn train_play_eval_plot_export() {
    let dir = tmp("e2e");
    // 50 short iterations: the robots learn not to fall, so the training return rises. On the
    // ideal PD drive: on the default ANYdrive network the robots of so short a run all fall
    // together after about 2.5 s and the return does not rise within 50 iterations (the
    // network-driven robot learns late, docs/results.md); the default drive trains in the
    // recovery test below and is played by the shipped-policy test.
    let pd = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/pd.toml");
    let out = anymal(
        &[
            "train",
            "--config",
            pd,
            "--envs",
            "128",
            "--iterations",
            "50",
            "--steps-per-env",
            "24",
            "--eval-every",
            "25",
            "--seed",
            "1",
            "--run-dir",
            "run",
            "--quiet",
        ],
        &dir,
    );
    ok(&out);
    let run = dir.join("run");
    assert!(
        !run.join("config.toml").exists(),
        "one configuration file: anymal.toml"
    );
    for f in [
        "anymal.toml",
        "metrics.csv",
        "policy.safetensors",
        "checkpoints/latest.safetensors",
        "train_summary.json",
    ] {
        assert!(run.join(f).is_file(), "{f} written");
    }
    let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert_eq!(column(&csv, "iteration").len(), 50);
    assert_eq!(column(&csv, "episode/fall_fraction").len(), 50);
    assert!(column(&csv, "term/lin_vel").iter().all(|x| x.is_finite()));
    let eval: Vec<f64> = column(&csv, "eval/mean_reward")
        .into_iter()
        .filter(|x| x.is_finite())
        .collect();
    assert_eq!(
        eval.len(),
        3,
        "evaluations at iterations 1, 25 and 50: {eval:?}"
    );
    // The reward per simulated second over all robots rises as they learn not to fall.
    let rate = column(&csv, "train/reward_rate");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (early, late) = (mean(&rate[1..11]), mean(&rate[40..50]));
    assert!(
        late > early + 0.3,
        "the reward rate improves: {early} -> {late} ({rate:?})"
    );
    // The checkpoint loads in play (with a recording) and eval.
    let text = ok(&anymal(
        &[
            "play",
            "run",
            "--command",
            "0.5,0,0",
            "--seconds",
            "1",
            "--record",
            "replay.html",
        ],
        &dir,
    ));
    assert!(text.contains("simulated"));
    let html = std::fs::read_to_string(dir.join("replay.html")).unwrap();
    assert!(html.contains("<canvas") || html.contains("canvas"));
    let text = ok(&anymal(
        &[
            "eval",
            "run/checkpoints/latest.safetensors",
            "--episodes",
            "4",
            "--seconds",
            "1",
        ],
        &dir,
    ));
    assert!(text.contains("forward velocity error"));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("eval.json")).unwrap()).unwrap();
    assert_eq!(report["episodes"], 4);
    let text = ok(&anymal(&["plot", "run"], &dir));
    assert!(text.contains("reward.png") && run.join("plots/terms.png").is_file());
    ok(&anymal(
        &["export", "run", "--out", "exported/policy.safetensors"],
        &dir,
    ));
    let desc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("exported/policy.json")).unwrap())
            .unwrap();
    assert_eq!(desc["observation_size"], 97);
    // The exported file is usable on its own (its description carries the configuration).
    ok(&anymal(
        &[
            "eval",
            "exported/policy.safetensors",
            "--episodes",
            "2",
            "--seconds",
            "0.5",
            "--json",
            "e.json",
        ],
        &dir,
    ));

    // Bad input: one line, exit code 2, nothing overwritten.
    let before = std::fs::read(run.join("metrics.csv")).unwrap();
    fails_with(
        &anymal(&["train", "--run-dir", "run", "--iterations", "1"], &dir),
        "already exists",
    );
    assert_eq!(std::fs::read(run.join("metrics.csv")).unwrap(), before);
    std::fs::write(dir.join("bad.toml"), "[env]\nnum_env = 3\n").unwrap();
    fails_with(&anymal(&["train", "--config", "bad.toml"], &dir), "num_env");
    fails_with(
        &anymal(&["train", "--config", "missing.toml"], &dir),
        "missing.toml",
    );
    std::fs::write(dir.join("broken.toml"), "[env\n").unwrap();
    fails_with(
        &anymal(&["train", "--config", "broken.toml"], &dir),
        "broken.toml",
    );
    fails_with(
        &anymal(&["train", "--task", "dance"], &dir),
        "unknown task `dance`; expected one of: locomotion, locomotion-rough, self-righting",
    );
    fails_with(&anymal(&["eval", "nowhere"], &dir), "does not exist");
    fails_with(
        &anymal(&["play", "run", "--command", "1,2"], &dir),
        "--command",
    );
    // A checkpoint of another observation size.
    std::fs::create_dir_all(dir.join("other")).unwrap();
    std::fs::copy(run.join("anymal.toml"), dir.join("other/anymal.toml")).unwrap();
    let wrong = rl_policy_with_obs(13);
    wrong.save(&dir.join("other/policy.safetensors")).unwrap();
    fails_with(&anymal(&["eval", "other"], &dir), "observations");
    // A truncated checkpoint.
    let bytes = std::fs::read(run.join("policy.safetensors")).unwrap();
    std::fs::create_dir_all(dir.join("cut")).unwrap();
    std::fs::copy(run.join("anymal.toml"), dir.join("cut/anymal.toml")).unwrap();
    std::fs::write(
        dir.join("cut/policy.safetensors"),
        &bytes[..bytes.len() / 2],
    )
    .unwrap();
    let out = anymal(&["play", "cut"], &dir);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("policy.safetensors"));
    std::fs::remove_dir_all(&dir).ok();
}

fn rl_policy_with_obs(obs: usize) -> rl::policy::Policy {
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let ac =
        rl::ppo::ActorCritic::new(obs, 12, &rl::ppo::PolicyConfig::default(), &mut rng).unwrap();
    let dist =
        rl::distribution::distribution_from_json(&ac.dist.to_json(), ac.dist.params()).unwrap();
    rl::policy::Policy::new(
        ac.actor.clone(),
        dist,
        rl::normalizer::ObsNormalizer::new(obs, true, 5.0),
    )
}

fn anymal_with_policies(args: &[&str], cwd: &Path, policies: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_anymal"))
        .args(args)
        .current_dir(cwd)
        .env("ANYMAL_POLICIES", policies)
        .output()
        .expect("the anymal binary runs")
}

fn manifest_entry(name: &str, task: &str) -> String {
    manifest_entry_with_drive(name, task, "anydrive-lstm")
}

fn manifest_entry_with_drive(name: &str, task: &str, drive: &str) -> String {
    format!(
        "[[policy]]\nname = \"{name}\"\ntask = \"{task}\"\ndrive = \"{drive}\"\nfile = \"{name}.safetensors\"\n\
         config = \"{name}.toml\"\ncommand = \"test\"\ncommit = \"test\"\niterations = 1\n\
         env_steps = 1\nwall_minutes = 0.0\nthreads = 1\neval_command = \"test\"\n\
         [policy.eval]\n"
    )
}

#[test]
fn recovery_tasks_train_play_and_eval_and_shipped_policies_are_checked() {
    let dir = tmp("recovery");
    // A short self-righting run with the task's embedded defaults (fewer robots).
    ok(&anymal(
        &[
            "train",
            "--task",
            "self-righting",
            "--envs",
            "16",
            "--iterations",
            "2",
            "--steps-per-env",
            "8",
            "--eval-every",
            "0",
            "--threads",
            "2",
            "--quiet",
            "--no-teacher",
            "--run-dir",
            "sr",
        ],
        &dir,
    ));
    let config = std::fs::read_to_string(dir.join("sr/anymal.toml")).unwrap();
    assert!(config.contains("task = \"self-righting\""));
    assert!(config.contains("self_collision = true"));
    // Without the clone the actor trains from the first iteration with a running normalizer.
    assert!(!config.contains("actor_warmup_iterations"), "{config}");
    assert!(!config.contains("freeze_obs_norm = true"), "{config}");
    assert!(config.contains("max_iterations = 2"), "{config}");
    let text = ok(&anymal(
        &["eval", "sr", "--episodes", "3", "--seconds", "0.5"],
        &dir,
    ));
    assert!(text.contains("success rate"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sr/eval.json")).unwrap()).unwrap();
    assert_eq!(report["episode_results"].as_array().unwrap().len(), 3);
    ok(&anymal(
        &[
            "play",
            "sr",
            "--fall",
            "back",
            "--seconds",
            "0.3",
            "--record",
            "back.html",
        ],
        &dir,
    ));
    assert!(dir.join("back.html").is_file());
    fails_with(
        &anymal(&["play", "sr", "--task", "stand-up"], &dir),
        "self-righting",
    );

    // Shipped policies: a manifest in a directory of our own.
    let pol = dir.join("policies");
    std::fs::create_dir_all(&pol).unwrap();
    std::fs::write(
        pol.join("manifest.toml"),
        manifest_entry("self-righting", "self-righting") + &manifest_entry("stand-up", "stand-up"),
    )
    .unwrap();
    // Missing files: named.
    fails_with(
        &anymal_with_policies(&["play", "--task", "self-righting"], &dir, &pol),
        "self-righting.safetensors does not exist",
    );
    std::fs::copy(
        dir.join("sr/policy.safetensors"),
        pol.join("self-righting.safetensors"),
    )
    .unwrap();
    std::fs::copy(dir.join("sr/anymal.toml"), pol.join("self-righting.toml")).unwrap();
    let text = ok(&anymal_with_policies(
        &[
            "eval",
            "--task",
            "self-righting",
            "--episodes",
            "2",
            "--seconds",
            "0.3",
        ],
        &dir,
        &pol,
    ));
    assert!(text.contains("self-righting"), "{text}");
    assert!(dir.join("eval-self-righting.json").is_file());
    // The same file by its path: the report goes to the working directory too, not beside it.
    std::fs::remove_file(dir.join("eval-self-righting.json")).unwrap();
    ok(&anymal(
        &[
            "eval",
            "policies/self-righting.safetensors",
            "--episodes",
            "2",
            "--seconds",
            "0.3",
        ],
        &dir,
    ));
    assert!(dir.join("eval-self-righting.json").is_file());
    assert!(!pol.join("eval.json").exists());
    // Trained with another drive than the manifest says: named.
    std::fs::write(
        pol.join("manifest.toml"),
        manifest_entry_with_drive("self-righting", "self-righting", "pd")
            + &manifest_entry("stand-up", "stand-up"),
    )
    .unwrap();
    fails_with(
        &anymal_with_policies(&["play", "--task", "self-righting"], &dir, &pol),
        "self-righting.toml configures the drive `anydrive-lstm`, but the manifest lists `pd`",
    );
    std::fs::write(
        pol.join("manifest.toml"),
        manifest_entry("self-righting", "self-righting") + &manifest_entry("stand-up", "stand-up"),
    )
    .unwrap();
    // Of the wrong task: the stand-up entry points at a self-righting configuration.
    std::fs::copy(dir.join("sr/anymal.toml"), pol.join("stand-up.toml")).unwrap();
    std::fs::copy(
        dir.join("sr/policy.safetensors"),
        pol.join("stand-up.safetensors"),
    )
    .unwrap();
    fails_with(
        &anymal_with_policies(&["play", "--task", "stand-up"], &dir, &pol),
        "stand-up.toml configures task `self-righting`",
    );
    // Of the wrong size: a stand-up configuration with the 90-input self-righting network.
    let su = std::fs::read_to_string(pol.join("stand-up.toml"))
        .unwrap()
        .replace("task = \"self-righting\"", "task = \"stand-up\"");
    std::fs::write(pol.join("stand-up.toml"), su).unwrap();
    fails_with(
        &anymal_with_policies(&["eval", "--task", "stand-up"], &dir, &pol),
        "stand-up.safetensors takes 90 observations",
    );
    fails_with(
        &anymal_with_policies(&["play", "--task", "walking"], &dir, &pol),
        "unknown task",
    );
    fails_with(
        &anymal_with_policies(&["play", "--task", "locomotion"], &dir, &pol),
        "no shipped policy `locomotion`",
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A drive network that cannot be used stops the program before training starts: one line
/// naming the file (and the tensor), exit 2; unknown `--actuator` names are refused the same way.
#[test]
fn bad_drive_networks_and_names_are_refused() {
    let dir = tmp("drive");
    std::fs::write(
        dir.join("missing.toml"),
        "actuator = { model = \"anydrive-lstm\", path = \"nowhere/net.safetensors\" }\n",
    )
    .unwrap();
    fails_with(
        &anymal(
            &["train", "--config", "missing.toml", "--run-dir", "r1"],
            &dir,
        ),
        "nowhere/net.safetensors",
    );
    std::fs::write(
        dir.join("garbage.safetensors"),
        b"\x08\0\0\0\0\0\0\0{}garbage",
    )
    .unwrap();
    std::fs::write(
        dir.join("garbage.toml"),
        "actuator = { model = \"anydrive-lstm\", path = \"garbage.safetensors\" }\n",
    )
    .unwrap();
    fails_with(
        &anymal(
            &["train", "--config", "garbage.toml", "--run-dir", "r2"],
            &dir,
        ),
        "garbage.safetensors",
    );
    // A valid file without the network's tensors: the first missing tensor is named.
    let mut tensors = std::collections::BTreeMap::new();
    tensors.insert(
        "in_scale".to_string(),
        rl::tensors::TensorData::from_values(&[2.0f32, 0.25], &[1, 1, 2]),
    );
    let bytes = rl::tensors::to_bytes(&tensors, &Default::default()).unwrap();
    std::fs::write(dir.join("partial.safetensors"), bytes).unwrap();
    std::fs::write(
        dir.join("partial.toml"),
        "actuator = { model = \"anydrive-lstm\", path = \"partial.safetensors\" }\n",
    )
    .unwrap();
    fails_with(
        &anymal(
            &[
                "eval",
                "--task",
                "locomotion",
                "--config",
                "partial.toml",
                "--episodes",
                "1",
            ],
            &dir,
        ),
        "out_scale",
    );
    fails_with(
        &anymal(&["bench", "--actuator", "lstm", "--seconds", "0.1"], &dir),
        "unknown drive model `lstm`",
    );
    for name in ["r1", "r2"] {
        assert!(
            !dir.join(name).exists(),
            "{name}: no run directory is left behind"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `eval --config` merges its file over the policy's configuration by the configuration's one
/// rule (`anymal::config::merge_tables`): a drive table of another model is taken whole, not
/// mixed with the fields of the drive the policy was trained with; a table without a tag adjusts
/// the trained drive. On the shipped policies (`policies/`), a few short episodes each.
#[test]
fn eval_config_may_select_another_drive_model() {
    let dir = tmp("retag");
    let eval = |policy: &str, config: &str, json: &str| -> serde_json::Value {
        ok(&anymal(
            &[
                "eval",
                "--task",
                policy,
                "--config",
                config,
                "--episodes",
                "2",
                "--seconds",
                "0.3",
                "--json",
                json,
            ],
            &dir,
        ));
        serde_json::from_str(&std::fs::read_to_string(dir.join(json)).unwrap()).unwrap()
    };
    // The PD policy (its drive has `gains` and `limits`) under the ANYdrive network (`path`,
    // `limits`): the gains must not be carried over.
    std::fs::write(
        dir.join("lstm.toml"),
        "actuator = { model = \"anydrive-lstm\" }\n",
    )
    .unwrap();
    let report = eval("locomotion-pd", "lstm.toml", "pd-on-lstm.json");
    assert_eq!(report["drive"], "anydrive-lstm");
    assert_eq!(report["episodes"], 2);
    // The network policy under the series-elastic drive (`drive` only): the network's limits
    // must not be carried over.
    std::fs::write(
        dir.join("sea.toml"),
        "[actuator]\nmodel = \"series_elastic\"\n[actuator.drive]\nspring_stiffness = 250.0\n",
    )
    .unwrap();
    let report = eval("locomotion", "sea.toml", "lstm-on-sea.json");
    assert_eq!(report["drive"], "series_elastic");
    // The same tag, or none: merged into the trained drive.
    std::fs::write(dir.join("gains.toml"), "[actuator.gains]\nkp = 60.0\n").unwrap();
    let report = eval("locomotion-pd", "gains.toml", "pd-gains.json");
    assert_eq!(report["drive"], "pd");
    // A field of no variant of the drive is still named.
    std::fs::write(dir.join("bad.toml"), "[actuator.gains]\nkq = 60.0\n").unwrap();
    fails_with(
        &anymal(
            &["eval", "--task", "locomotion-pd", "--config", "bad.toml"],
            &dir,
        ),
        "kq",
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The behaviour selector end to end: a short training writes the policy and its height
/// estimator; `eval` reports the selector's figures, `play --push` records a replay that
/// shows the behaviour and the heights; a selector without its estimator, and a behaviour of
/// the wrong task, are refused in one line naming the file or the field (exit 2).
#[test]
fn behavior_selector_trains_plays_evaluates_and_refuses_what_is_missing() {
    let dir = tmp("selector");
    ok(&anymal(
        &[
            "train",
            "--task",
            "behavior-selector",
            "--envs",
            "4",
            "--iterations",
            "2",
            "--steps-per-env",
            "8",
            "--eval-every",
            "0",
            "--run-dir",
            "sel",
        ],
        &dir,
    ));
    let run = dir.join("sel");
    assert!(run.join("policy.safetensors").is_file());
    assert!(run.join("policy.estimator.safetensors").is_file());
    let out = anymal(
        &[
            "eval",
            "sel",
            "--episodes",
            "2",
            "--seconds",
            "1",
            "--json",
            "e.json",
        ],
        &dir,
    );
    ok(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("height estimate error, fallen"), "{text}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("e.json")).unwrap()).unwrap();
    assert_eq!(report["selector"]["choices"].as_array().unwrap().len(), 3);
    ok(&anymal(
        &[
            "play",
            "sel",
            "--push",
            "0.3,0,2",
            "--seconds",
            "0.6",
            "--record",
            "p.html",
        ],
        &dir,
    ));
    let page = std::fs::read_to_string(dir.join("p.html")).unwrap();
    assert!(page.contains("behaviour: ") && page.contains("estimated"));
    fails_with(
        &anymal(&["play", "sel", "--push", "0.3,zero"], &dir),
        "expected TIME,VX,VY",
    );
    // The export: the selector, its estimator and the three behaviours, one description.
    ok(&anymal(
        &["export", "sel", "--out", "x/sel.safetensors"],
        &dir,
    ));
    for f in [
        "sel.safetensors",
        "sel.estimator.safetensors",
        "sel.self-righting.safetensors",
        "sel.stand-up.safetensors",
        "sel.walk.safetensors",
    ] {
        assert!(dir.join("x").join(f).is_file(), "{f}");
    }
    let desc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("x/sel.json")).unwrap()).unwrap();
    assert_eq!(desc["format"], "anymal-selector-1");
    assert_eq!(desc["behaviours"].as_array().unwrap().len(), 3);
    assert_eq!(desc["selector"]["observation_size"], 100);
    assert_eq!(desc["height_estimator"]["input_size"], 75);
    let exported = rl::policy::Policy::load(&dir.join("x/sel.walk.safetensors")).unwrap();
    assert_eq!(exported.obs_dim(), 97);
    std::fs::remove_file(run.join("policy.estimator.safetensors")).unwrap();
    fails_with(
        &anymal(&["eval", "sel", "--episodes", "1"], &dir),
        "policy.estimator.safetensors does not exist",
    );
    std::fs::write(
        dir.join("bad.toml"),
        "task = \"behavior-selector\"\n[selector]\nstand_up = \"self-righting\"\n",
    )
    .unwrap();
    fails_with(
        &anymal(&["train", "--config", "bad.toml", "--run-dir", "bad"], &dir),
        "trained for task `self-righting`, expected `stand-up`",
    );
    assert!(!dir.join("bad").exists());
    std::fs::remove_dir_all(&dir).ok();
}
