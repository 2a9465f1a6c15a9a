//! The configuration reference: `anymal config` prints valid TOML that reads back to the
//! defaults, with every field documented, and docs/config.md is the current output of
//! `anymal config --markdown`.

use anymal::config::{Config, TaskKind};
use anymal::schema;

#[test]
fn the_printed_defaults_read_back_to_the_defaults_of_each_task() {
    for task in [
        TaskKind::Locomotion,
        TaskKind::SelfRighting,
        TaskKind::StandUp,
    ] {
        let c = Config::for_task(task);
        let text = schema::reference_toml(&c);
        let back = Config::from_toml(&text, "printed.toml").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back, c, "{}", task.name());
    }
}

#[test]
fn every_field_is_preceded_by_its_doc_comment_and_range() {
    let text = schema::reference_toml(&Config::default());
    let lines: Vec<&str> = text.lines().collect();
    let mut assignments = 0;
    for (i, l) in lines.iter().enumerate() {
        if l.is_empty() || l.starts_with('#') || l.starts_with('[') {
            continue;
        }
        assignments += 1;
        assert!(
            i > 0 && lines[i - 1].starts_with('#'),
            "no comment before `{l}`"
        );
    }
    assert!(assignments > 100, "{assignments} fields");
    for needle in [
        "# Clip of normalized observations.\n# range: > 0\nobs_clip = 5.0",
        "# Physics time step (s).\n# unit: s; range: in (0, 0.02]\nphysics_dt = 0.0025",
        "# unit: m/s; range: in [-10, 10]; [min, max] with min <= max\nvx = [-1.0, 1.2]",
        "# default: the number of cores of the machine\nthreads = ",
        "#   \"self-righting\": From a random fall to sitting upright.",
    ] {
        assert!(text.contains(needle), "`{needle}` in\n{text}");
    }
}

#[test]
fn every_terrain_is_documented_with_its_fields() {
    let text = schema::reference_toml(&Config::default());
    for needle in [
        "kind = \"flat\" (below)",
        "kind = \"rough\": Random rough ground",
        "amplitude: Peak-to-peak height of the noise (m). (unit: m; range: in (0, 10]; default 0.05)",
        "kind = \"slope\"",
        "angle: Inclination (rad). (unit: rad; range: in [-1.5, 1.5]; required)",
        "kind = \"steps\"",
        "depth: Step depth (m). (unit: m; range: in (0, 100]; default 0.4)",
        "kind = \"field\": A square field of tiles for a rough-terrain curriculum",
        "rows: Rows of tiles, one per difficulty level, along +x. (range: in [1, 1000]; default 10)",
        "proportions: Fractions of the columns given to each tile kind",
        "difficulty: Difficulties of the first and the last row",
    ] {
        assert!(text.contains(needle), "`{needle}` in\n{text}");
    }
    // The drive models too.
    assert!(text.contains("model = \"anydrive-lstm\" (below)"), "{text}");
    assert!(text.contains("model = \"series_elastic\""), "{text}");
}

#[test]
fn docs_config_md_is_current() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/config.md");
    let have = std::fs::read_to_string(path).unwrap_or_default();
    let want = schema::reference_markdown();
    assert!(
        have == want,
        "docs/config.md is not the current output of `anymal config --markdown`; regenerate it \
         with `cargo run -p anymal -- config --markdown > docs/config.md`"
    );
}

#[test]
fn the_markdown_has_every_task_and_is_machine_independent() {
    let md = schema::reference_markdown();
    assert!(md.contains("## Locomotion"));
    assert!(md.contains("## self-righting") && md.contains("## stand-up"));
    assert!(md.contains("\ntask = \"self-righting\"\n") && md.contains("\nenv.episode_s = 4.0\n"));
    assert!(md.contains("threads = 1\n"));
}
