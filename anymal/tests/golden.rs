//! The locomotion task gives the same results as before the tasks were restructured (per-task
//! state, named reward terms): a short seeded training run writes the same `metrics.csv` as the
//! program at commit ca1a96b wrote (`tests/data/golden_locomotion_metrics.csv`), column by
//! column except the timing columns (`perf/*`).

use std::path::Path;
use std::process::Command;

fn rows(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

#[test]
fn a_seeded_locomotion_run_writes_the_same_metrics_as_before() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let dir = std::env::temp_dir().join(format!("anymal-golden-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_anymal"))
        .args(["train", "--config"])
        .arg(data.join("golden_locomotion.toml"))
        .args([
            "--iterations",
            "3",
            "--steps-per-env",
            "8",
            "--seed",
            "5",
            "--threads",
            "1",
            "--quiet",
            "--run-dir",
        ])
        .arg(&dir)
        .output()
        .expect("the anymal binary runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let want = std::fs::read_to_string(data.join("golden_locomotion_metrics.csv")).unwrap();
    let (h1, r1) = rows(&want);
    let (h2, r2) = rows(&got);
    assert_eq!(h1, h2, "the same columns");
    assert_eq!(r1.len(), r2.len(), "the same iterations");
    let mut compared = 0;
    for (a, b) in r1.iter().zip(&r2) {
        for ((name, x), y) in h1.iter().zip(a).zip(b) {
            if name.starts_with("perf/") {
                continue;
            }
            assert_eq!(x, y, "column {name}");
            compared += 1;
        }
    }
    assert!(compared > 100, "compared {compared} values");
    let _ = std::fs::remove_dir_all(&dir);
}
