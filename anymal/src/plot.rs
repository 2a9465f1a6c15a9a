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

/// The font of every plot text: DejaVu Sans Mono (Debian's `fonts-dejavu-core`, which `.ci/run`
/// installs). plotters' TrueType renderer cuts off whatever lies left of a glyph's origin, and
/// in the proportional sans-serif fonts (DejaVu Sans, Liberation Sans) the hook of `j` does;
/// every glyph of DejaVu Sans Mono starts right of its origin. Without it, the system's
/// sans-serif font is used.
pub const FONT: &str = "DejaVu Sans Mono";

/// The pixel rectangle of a chart's plotting area (inside the axes): `x.0..x.1`, `y.0..y.1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlotArea {
    /// Left and right pixel column (end exclusive).
    pub x: (i32, i32),
    /// Top and bottom pixel row (end exclusive).
    pub y: (i32, i32),
}

/// One chart: a title, the y axis' label (with its unit) and named series.
#[derive(Clone, Debug, PartialEq)]
pub struct ChartSpec {
    /// The title above the chart.
    pub title: String,
    /// The label of the y axis.
    pub y_label: String,
    /// (name, values per x).
    pub series: Vec<(String, Vec<f64>)>,
}

/// The value at quantile `q` of sorted `v` (nearest rank).
fn quantile(v: &[f64], q: f64) -> f64 {
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The y range shown for `values` (non-finite ones ignored): all of them with a 5 % margin,
/// unless a few outliers lie far outside the bulk (the 1st to 99th percentile): then the range
/// stops a quarter of the bulk's spread beyond it and the lines leave the chart at its edge, so
/// that one early spike (KL, losses) does not flatten the rest of a long run.
pub fn y_range(values: &[f64]) -> (f64, f64) {
    let mut v: Vec<f64> = values.iter().copied().filter(|y| y.is_finite()).collect();
    if v.is_empty() {
        return (0.0, 1.0);
    }
    v.sort_by(f64::total_cmp);
    let (min, max) = (v[0], v[v.len() - 1]);
    let (lo, hi) = (quantile(&v, 0.01), quantile(&v, 0.99));
    let spread = hi - lo;
    let (y0, y1) = if spread > 0.0 {
        (min.max(lo - 0.25 * spread), max.min(hi + 0.25 * spread))
    } else {
        (min, max)
    };
    if y1 > y0 {
        let pad = 0.05 * (y1 - y0);
        (y0 - pad, y1 + pad)
    } else {
        let pad = if y0 == 0.0 { 1.0 } else { 0.1 * y0.abs() };
        (y0 - pad, y0 + pad)
    }
}

/// The parts of the polyline `points` inside the box `[x0, x1] × [y0, y1]`: each segment is
/// clipped to the box (Liang-Barsky), and the polyline breaks where it leaves the box.
pub fn clip_polyline(points: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let inside = |p: (f64, f64)| p.0 >= x.0 && p.0 <= x.1 && p.1 >= y.0 && p.1 <= y.1;
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    if points.len() == 1 && inside(points[0]) {
        return vec![points.to_vec()];
    }
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut visible = true;
        for (p, q) in [
            (-dx, a.0 - x.0),
            (dx, x.1 - a.0),
            (-dy, a.1 - y.0),
            (dy, y.1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    visible = false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        if !visible || t0 > t1 {
            if !current.is_empty() {
                out.push(std::mem::take(&mut current));
            }
            continue;
        }
        let start = (a.0 + t0 * dx, a.1 + t0 * dy);
        let end = (a.0 + t1 * dx, a.1 + t1 * dy);
        if current.is_empty() || t0 > 0.0 {
            if !current.is_empty() {
                out.push(std::mem::take(&mut current));
            }
            current.push(start);
        }
        current.push(end);
        if t1 < 1.0 {
            out.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// Draws one chart on `area`; returns its plotting area in pixels.
fn draw_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    spec: &ChartSpec,
    x: &[f64],
    caption_size: u32,
) -> Result<PlotArea, String> {
    let e = |e: plotters::drawing::DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let pts: Vec<Vec<(f64, f64)>> = spec
        .series
        .iter()
        .map(|(_, ys)| {
            x.iter()
                .zip(ys)
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .map(|(a, b)| (*a, *b))
                .collect()
        })
        .collect();
    let xs: Vec<f64> = pts.iter().flatten().map(|p| p.0).collect();
    let ys: Vec<f64> = pts.iter().flatten().map(|p| p.1).collect();
    let (x0, x1) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    let (x0, x1) = if x0.is_finite() && x1 > x0 {
        (x0, x1)
    } else if x0.is_finite() {
        (x0 - 1.0, x0 + 1.0)
    } else {
        (0.0, 1.0)
    };
    let (y0, y1) = y_range(&ys);
    let mut chart = ChartBuilder::on(area)
        .caption(&spec.title, (FONT, caption_size))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(78)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("iteration")
        .y_desc(&spec.y_label)
        .label_style((FONT, 12))
        .axis_desc_style((FONT, 14))
        .y_label_formatter(&|v| format_tick(*v))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(e)?;
    for (k, ((name, _), p)) in spec.series.iter().zip(&pts).enumerate() {
        let colour = Palette99::pick(k).to_rgba();
        let style = colour.stroke_width(2);
        let parts = clip_polyline(p, (x0, x1), (y0, y1));
        let mut first = true;
        for part in parts {
            let s = chart.draw_series(LineSeries::new(part, style)).map_err(e)?;
            if first && spec.series.len() > 1 {
                s.label(name.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
                first = false;
            }
        }
    }
    if spec.series.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
    }
    let (px, py) = chart.plotting_area().get_pixel_range();
    Ok(PlotArea {
        x: (px.start, px.end),
        y: (py.start, py.end),
    })
}

/// A tick label: plain for ordinary magnitudes, scientific for very small or large ones (the
/// learning rate).
fn format_tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-2..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".into()
        } else {
            s.to_string()
        }
    }
}

/// Draws `spec` against `x` into a PNG at `path`; returns the plotting area in pixels.
pub fn line_chart(path: &Path, spec: &ChartSpec, x: &[f64]) -> Result<PlotArea, PlotError> {
    let err = |e: String| PlotError::Draw {
        path: path.display().to_string(),
        detail: e,
    };
    let root = BitMapBackend::new(path, (900, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let area = draw_chart(&root, spec, x, 22).map_err(err)?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(area)
}

/// Draws one small chart per spec, in a grid of `cols` columns under a common `title`, into a
/// PNG at `path` (each curve with its own y axis, so that none hides another); returns the
/// plotting areas in pixels.
pub fn small_multiples(
    path: &Path,
    title: &str,
    specs: &[ChartSpec],
    x: &[f64],
    cols: usize,
) -> Result<Vec<PlotArea>, PlotError> {
    let err = |e: String| PlotError::Draw {
        path: path.display().to_string(),
        detail: e,
    };
    let cols = cols.clamp(1, specs.len().max(1));
    let rows = specs.len().div_ceil(cols).max(1);
    let size = (420 * cols as u32, 36 + 280 * rows as u32);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let root = root
        .titled(title, (FONT, 24))
        .map_err(|e| err(e.to_string()))?;
    let mut areas = Vec::new();
    for (spec, cell) in specs.iter().zip(root.split_evenly((rows, cols))) {
        areas.push(draw_chart(&cell, spec, x, 16).map_err(err)?);
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(areas)
}

/// Writes the plots of `run_dir/metrics.csv` into `out_dir` (default: `run_dir/plots`) and
/// returns the files written: one chart per quantity (with its unit on the y axis), and the
/// reward and cost terms as a grid of small charts (`terms.png`), one per term.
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
    let has_data = |v: &[f64]| v.iter().any(|y| y.is_finite());
    let spec = |title: &str, y_label: &str, names: &[&str]| ChartSpec {
        title: title.into(),
        y_label: y_label.into(),
        series: names
            .iter()
            .filter_map(|n| Some((n.to_string(), metrics.column(n)?)))
            .filter(|(_, v)| has_data(v))
            .collect(),
    };
    let charts: Vec<(&str, ChartSpec)> = vec![
        (
            "reward.png",
            spec(
                "mean episode return",
                "return (sum of rewards)",
                &["train/mean_return"],
            ),
        ),
        (
            "surrogate_loss.png",
            spec("surrogate loss", "loss (1)", &["loss/surrogate"]),
        ),
        (
            "value_loss.png",
            spec("value loss", "loss (return²)", &["loss/value"]),
        ),
        (
            "learning_rate.png",
            spec(
                "learning rate",
                "learning rate (1)",
                &["train/learning_rate"],
            ),
        ),
        (
            "kl.png",
            spec(
                "approximate KL divergence",
                "KL (nats)",
                &["policy/approx_kl"],
            ),
        ),
        (
            "action_std.png",
            spec(
                "action standard deviation",
                "std (action units)",
                &["policy/action_std"],
            ),
        ),
        (
            "eval_tracking.png",
            spec(
                "evaluation: tracking errors",
                "error (m/s; yaw rad/s)",
                &["eval/vx_error", "eval/vy_error", "eval/yaw_rate_error"],
            ),
        ),
        (
            "eval_falls.png",
            spec(
                "evaluation: fall rate",
                "fraction of episodes",
                &["eval/fall_rate"],
            ),
        ),
        (
            "eval_success.png",
            spec(
                "evaluation: success rate (recovery tasks)",
                "fraction of episodes",
                &["eval/success_rate"],
            ),
        ),
        (
            "curriculum.png",
            spec("curriculum factor", "factor (1)", &["curriculum"]),
        ),
        (
            "reward_rate.png",
            spec(
                "reward per simulated second (all robots)",
                "reward per second",
                &["train/reward_rate"],
            ),
        ),
        (
            "selector_choices.png",
            spec(
                "behaviour selector: choices in the rollouts",
                "fraction of control steps",
                &[
                    "selector/choice_self-righting",
                    "selector/choice_stand-up",
                    "selector/choice_walk",
                ],
            ),
        ),
        (
            "terrain_level.png",
            spec(
                "terrain curriculum: mean row of the robots (rough-terrain task)",
                "row (difficulty level)",
                &["terrain/level"],
            ),
        ),
        (
            "estimator_loss.png",
            spec(
                "height estimator: squared error of the sampled pairs",
                "mean squared error (m²)",
                &["estimator/loss"],
            ),
        ),
    ];
    let mut written = Vec::new();
    for (file, chart) in charts {
        if chart.series.is_empty() {
            continue;
        }
        let path = out.join(file);
        line_chart(&path, &chart, &x)?;
        written.push(path);
    }
    let terms: Vec<ChartSpec> = metrics
        .with_prefix("term/")
        .iter()
        .filter_map(|n| {
            let v = metrics.column(n)?;
            has_data(&v).then(|| ChartSpec {
                title: n.trim_start_matches("term/").to_string(),
                y_label: "reward / s".into(),
                series: vec![(n.clone(), v)],
            })
        })
        .collect();
    if !terms.is_empty() {
        let path = out.join("terms.png");
        small_multiples(
            &path,
            "reward and cost terms (per simulated second and robot)",
            &terms,
            &x,
            4,
        )?;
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

    /// RGB pixels of a PNG file, with its width.
    fn pixels(path: &Path) -> (Vec<[u8; 3]>, usize) {
        let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        let bytes = &buf[..info.buffer_size()];
        let step = info.color_type.samples();
        let px = bytes.chunks(step).map(|c| [c[0], c[1], c[2]]).collect();
        (px, info.width as usize)
    }

    fn series_colour(k: usize) -> [u8; 3] {
        let c = Palette99::pick(k).to_rgba();
        [c.0, c.1, c.2]
    }

    /// Pixels of the series colour (within a small tolerance for blending).
    fn coloured(px: &[[u8; 3]], width: usize, c: [u8; 3]) -> Vec<(i32, i32)> {
        px.iter()
            .enumerate()
            .filter(|(_, p)| (0..3).all(|i| (p[i] as i32 - c[i] as i32).abs() <= 12))
            .map(|(k, _)| ((k % width) as i32, (k / width) as i32))
            .collect()
    }

    #[test]
    fn lines_stay_inside_the_plotting_area_with_outliers() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("kl.png");
        // A long run with a huge early spike and a dip: the bulk stays readable and the
        // spikes leave the chart at its edges instead of drawing over the title.
        let x: Vec<f64> = (1..=1500).map(f64::from).collect();
        let mut y: Vec<f64> = x.iter().map(|i| 0.01 + 0.005 * (i / 50.0).sin()).collect();
        y[2] = 40.0;
        y[800] = -3.0;
        y[801] = f64::NAN;
        let spec = ChartSpec {
            title: "approximate KL divergence".into(),
            y_label: "KL (nats)".into(),
            series: vec![("policy/approx_kl".into(), y)],
        };
        let area = line_chart(&path, &spec, &x).unwrap();
        let (px, width) = pixels(&path);
        let line = coloured(&px, width, series_colour(0));
        assert!(
            line.len() > 1000,
            "the curve is drawn ({} pixels)",
            line.len()
        );
        // Every pixel of the line's colour is inside the plotting area (1 pixel of stroke).
        for &(x, y) in &line {
            assert!(
                x >= area.x.0 - 1 && x <= area.x.1 && y >= area.y.0 - 1 && y <= area.y.1,
                "line pixel ({x}, {y}) outside the plotting area {area:?}"
            );
        }
        // Outside the area, everything that is not text or axes is background: no pixel of
        // the title's rows has the line's colour.
        assert!(line.iter().all(|&(_, y)| y >= area.y.0 - 1));
        // The bulk spans most of the height (the spikes did not flatten it).
        let bulk: Vec<i32> = line
            .iter()
            .filter(|&&(x, _)| x > area.x.0 + (area.x.1 - area.x.0) / 5)
            .map(|p| p.1)
            .collect();
        let (lo, hi) = (bulk.iter().min().unwrap(), bulk.iter().max().unwrap());
        assert!(
            (hi - lo) as f64 > 0.5 * (area.y.1 - area.y.0) as f64,
            "the bulk spans {lo}..{hi} of {area:?}"
        );
    }

    #[test]
    fn ranges_and_clipping() {
        // Without outliers: the whole range with a margin.
        let (a, b) = y_range(&[1.0, 2.0, 3.0, f64::NAN]);
        assert!(
            (a - 0.9).abs() < 1e-12 && (b - 3.1).abs() < 1e-12,
            "{a} {b}"
        );
        // A constant series gets a visible range.
        let (a, b) = y_range(&[2.0; 5]);
        assert!(a < 2.0 && b > 2.0);
        // One outlier among 200 values is cut.
        let mut v: Vec<f64> = (0..200).map(|i| i as f64 / 200.0).collect();
        v[5] = 1e6;
        let (_, b) = y_range(&v);
        assert!(b < 2.0, "{b}");
        let bx = ((0.0, 10.0), (0.0, 1.0));
        // Inside: unchanged.
        let p = vec![(0.0, 0.5), (5.0, 0.7), (10.0, 0.2)];
        assert_eq!(clip_polyline(&p, bx.0, bx.1), vec![p.clone()]);
        // Out through the top and back: two pieces ending and starting at the edge.
        let p = vec![(0.0, 0.5), (2.0, 1.5), (4.0, 0.5)];
        let parts = clip_polyline(&p, bx.0, bx.1);
        assert_eq!(parts.len(), 2, "{parts:?}");
        assert_eq!(parts[0], vec![(0.0, 0.5), (1.0, 1.0)]);
        assert_eq!(parts[1], vec![(3.0, 1.0), (4.0, 0.5)]);
        // Entirely outside: nothing.
        assert!(clip_polyline(&[(0.0, 5.0), (9.0, 6.0)], bx.0, bx.1).is_empty());
    }

    #[test]
    fn every_term_gets_its_own_chart_with_a_y_label() {
        let dir = tempfile::tempdir().unwrap();
        let names: Vec<String> = (0..19).map(|k| format!("term/t{k}")).collect();
        let mut csv = format!("iteration,{}\n", names.join(","));
        for i in 1..=30 {
            let row: Vec<String> = (0..19)
                .map(|k| format!("{}", (i * (k + 1)) as f64 * 0.1))
                .collect();
            csv += &format!("{i},{}\n", row.join(","));
        }
        std::fs::write(dir.path().join("metrics.csv"), csv).unwrap();
        let files = plot_run(dir.path(), None).unwrap();
        assert_eq!(files, vec![dir.path().join("plots/terms.png")]);
        // 19 charts in 5 rows of 4, each with its own plotting area, none overlapping.
        let (px, width) = pixels(&files[0]);
        assert_eq!(width, 4 * 420);
        assert_eq!(px.len() / width, 36 + 5 * 280);
        let specs: Vec<ChartSpec> = names
            .iter()
            .map(|n| ChartSpec {
                title: n.clone(),
                y_label: "reward / s".into(),
                series: vec![(n.clone(), (1..=30).map(f64::from).collect())],
            })
            .collect();
        let x: Vec<f64> = (1..=30).map(f64::from).collect();
        let areas = small_multiples(&dir.path().join("m.png"), "terms", &specs, &x, 4).unwrap();
        assert_eq!(areas.len(), 19);
        for (i, a) in areas.iter().enumerate() {
            for b in &areas[i + 1..] {
                let apart = a.x.1 <= b.x.0 || b.x.1 <= a.x.0 || a.y.1 <= b.y.0 || b.y.1 <= a.y.0;
                assert!(apart, "{a:?} and {b:?} overlap");
            }
        }
    }

    /// The plots' font draws `j` whole: its ink starts right of the pen position (plotters
    /// cuts off what lies left of it, as the hook of DejaVu Sans' `j`).
    #[test]
    fn the_font_draws_j_whole() {
        let ink_start = |font: &str| -> Option<usize> {
            let (w, h) = (80usize, 80usize);
            let mut buf = vec![255u8; w * h * 3];
            {
                let root =
                    BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
                root.draw_text("j", &(font, 48).into_font().color(&BLACK), (20, 10))
                    .unwrap();
                root.present().unwrap();
            }
            (0..w).find(|&x| (0..h).any(|y| buf[(y * w + x) * 3] < 128))
        };
        let start = ink_start(FONT).expect("`j` is drawn");
        assert!(
            start > 20,
            "the ink of `j` starts at column {start}, at the pen (cut off)"
        );
    }
}
