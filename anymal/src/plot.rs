//! `anymal plot RUN_DIR`: PNG plots of a run's `metrics.csv` against iterations: the mean
//! return, the per-term rewards and costs, the surrogate and value losses, the learning rate,
//! the KL divergence and the evaluation metrics (the seed's Fig. 12 and Graphs 1-3).

use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Why plotting failed.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The metrics file cannot be read.
    #[error("cannot read {path}: {error}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        error: std::io::Error,
    },
    /// The metrics file is malformed.
    #[error("{path}: line {line}: {detail}")]
    Format {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// What was expected.
        detail: String,
    },
    /// Drawing failed.
    #[error("cannot draw {path}: {detail}")]
    Draw {
        /// The image.
        path: String,
        /// The backend's message.
        detail: String,
    },
}

/// The columns of a metrics CSV.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Metrics {
    /// Column names.
    pub columns: Vec<String>,
    /// Rows of values (NaN for empty cells).
    pub rows: Vec<Vec<f64>>,
}

impl Metrics {
    /// Reads a CSV written by the `rl` runner (header, then numbers; empty cells are NaN).
    pub fn read(path: &Path) -> Result<Self, PlotError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| PlotError::Read {
            path: p.clone(),
            error,
        })?;
        let mut lines = text.lines();
        let header = lines.next().ok_or_else(|| PlotError::Format {
            path: p.clone(),
            line: 1,
            detail: "empty file, expected a header row".into(),
        })?;
        let columns: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut rows = Vec::new();
        for (i, l) in lines.enumerate() {
            if l.trim().is_empty() {
                continue;
            }
            let cells: Vec<&str> = l.split(',').collect();
            if cells.len() != columns.len() {
                return Err(PlotError::Format {
                    path: p.clone(),
                    line: i + 2,
                    detail: format!("expected {} cells, found {}", columns.len(), cells.len()),
                });
            }
            let row = cells
                .iter()
                .enumerate()
                .map(|(c, s)| {
                    let s = s.trim();
                    if s.is_empty() {
                        Ok(f64::NAN)
                    } else {
                        s.parse::<f64>().map_err(|_| PlotError::Format {
                            path: p.clone(),
                            line: i + 2,
                            detail: format!(
                                "column `{}`: expected a number, found `{s}`",
                                columns[c]
                            ),
                        })
                    }
                })
                .collect::<Result<Vec<f64>, _>>()?;
            rows.push(row);
        }
        Ok(Self { columns, rows })
    }

    /// The values of column `name`, if present.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }

    /// Names of the columns starting with `prefix`.
    pub fn with_prefix(&self, prefix: &str) -> Vec<String> {
        self.columns
            .iter()
            .filter(|c| c.starts_with(prefix))
            .cloned()
            .collect()
    }
}

/// Draws `series` (name, values) against `x` into a PNG at `path`.
pub fn line_chart(
    path: &Path,
    title: &str,
    x: &[f64],
    series: &[(String, Vec<f64>)],
) -> Result<(), PlotError> {
    let err = |e: String| PlotError::Draw {
        path: path.display().to_string(),
        detail: e,
    };
    let pts: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|(_, ys)| {
            x.iter()
                .zip(ys)
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .map(|(a, b)| (*a, *b))
                .collect()
        })
        .collect();
    let all: Vec<&(f64, f64)> = pts.iter().flatten().collect();
    let (x0, x1) = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let (y0, y1) = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    let (x0, x1) = if x0.is_finite() && x1 > x0 {
        (x0, x1)
    } else {
        (0.0, 1.0)
    };
    let (y0, y1) = if y0.is_finite() && y1 > y0 {
        let pad = 0.05 * (y1 - y0);
        (y0 - pad, y1 + pad)
    } else if y0.is_finite() {
        (y0 - 1.0, y0 + 1.0)
    } else {
        (0.0, 1.0)
    };
    let root = BitMapBackend::new(path, (900, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("iteration")
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (k, ((name, _), p)) in series.iter().zip(&pts).enumerate() {
        let colour = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(p.iter().copied(), colour.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
    }
    if series.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// Writes the plots of `run_dir/metrics.csv` into `out_dir` (default: `run_dir/plots`) and
/// returns the files written.
pub fn plot_run(run_dir: &Path, out_dir: Option<&Path>) -> Result<Vec<PathBuf>, PlotError> {
    let metrics = Metrics::read(&run_dir.join("metrics.csv"))?;
    let out = out_dir.map_or_else(|| run_dir.join("plots"), Path::to_path_buf);
    std::fs::create_dir_all(&out).map_err(|error| PlotError::Read {
        path: out.display().to_string(),
        error,
    })?;
    let x = metrics
        .column("iteration")
        .ok_or_else(|| PlotError::Format {
            path: run_dir.join("metrics.csv").display().to_string(),
            line: 1,
            detail: "no `iteration` column".into(),
        })?;
    let pick = |names: &[String]| -> Vec<(String, Vec<f64>)> {
        names
            .iter()
            .filter_map(|n| Some((n.clone(), metrics.column(n)?)))
            .collect()
    };
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let charts: Vec<(&str, &str, Vec<String>)> = vec![
        (
            "reward.png",
            "mean episode return",
            s(&["train/mean_return"]),
        ),
        (
            "terms.png",
            "reward and cost terms (per second)",
            metrics.with_prefix("term/"),
        ),
        (
            "surrogate_loss.png",
            "surrogate loss",
            s(&["loss/surrogate"]),
        ),
        ("value_loss.png", "value loss", s(&["loss/value"])),
        (
            "learning_rate.png",
            "learning rate",
            s(&["train/learning_rate"]),
        ),
        (
            "kl.png",
            "approximate KL divergence",
            s(&["policy/approx_kl"]),
        ),
        (
            "action_std.png",
            "action standard deviation",
            s(&["policy/action_std"]),
        ),
        (
            "eval_tracking.png",
            "evaluation: tracking errors",
            s(&["eval/vx_error", "eval/vy_error", "eval/yaw_rate_error"]),
        ),
        (
            "eval_falls.png",
            "evaluation: fall rate",
            s(&["eval/fall_rate"]),
        ),
        (
            "eval_success.png",
            "evaluation: success rate (recovery tasks)",
            s(&["eval/success_rate"]),
        ),
        ("curriculum.png", "curriculum factor", s(&["curriculum"])),
    ];
    let mut written = Vec::new();
    for (file, title, names) in charts {
        let series = pick(&names);
        if series.is_empty() || series.iter().all(|(_, v)| v.iter().all(|y| !y.is_finite())) {
            continue;
        }
        let path = out.join(file);
        line_chart(&path, title, &x, &series)?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_csv_with_empty_cells_and_names_bad_lines() {
        let dir = std::env::temp_dir().join(format!("anymal-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("metrics.csv");
        std::fs::write(
            &p,
            "iteration,train/mean_return,eval/fall_rate\n1,-3.5,\n2,-1.0,0.5\n",
        )
        .unwrap();
        let m = Metrics::read(&p).unwrap();
        assert_eq!(m.column("train/mean_return").unwrap(), vec![-3.5, -1.0]);
        assert!(m.column("eval/fall_rate").unwrap()[0].is_nan());
        let files = plot_run(&dir, None).unwrap();
        assert_eq!(files.len(), 2);
        for f in &files {
            let bytes = std::fs::read(f).unwrap();
            assert_eq!(&bytes[1..4], b"PNG");
        }
        std::fs::write(&p, "iteration,a\n1,2\n3,x\n").unwrap();
        let e = Metrics::read(&p).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("column `a`"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
