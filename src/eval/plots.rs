//! PNG plots (800 × 600) of the evaluation results: precision–recall curves, the sparsity
//! pattern of the normalised coefficients (query frame × dictionary atom, a dot where
//! `|x̂_j| > τ`, the paper's Fig. 2), the trajectory with accepted loop closures, the confusion
//! matrix as a row-normalised heat map (`colour(i, j) = counts[i][j] / Σ_k counts[i][k]`) and
//! generic line plots. Every plot is drawn into an RGB buffer, encoded as PNG and written
//! atomically. Text uses the embedded DejaVu Sans font. User data never makes a plot panic:
//! non-finite values (and |v| > 1e150) are skipped, empty inputs give empty axes, and
//! degenerate ranges are widened.

use std::path::Path;
use std::sync::OnceLock;

use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle, FontTransform};

use super::metrics::PrPoint;
use super::{io_error, EvalError, Result};

/// Width and height of every plot, in pixels.
pub const PLOT_SIZE: (u32, u32) = (800, 600);

const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("DejaVuSans.ttf");

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];
const CORRECT: RGBColor = RGBColor(0, 150, 0);
const WRONG: RGBColor = RGBColor(220, 0, 0);
const LIGHT: RGBColor = RGBColor(255, 200, 140);

type Root<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// Registers the embedded font with plotters, once per process.
fn ensure_font(path: &Path) -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok {
        Ok(())
    } else {
        Err(EvalError::Plot {
            path: path.to_path_buf(),
            reason: "the embedded font could not be loaded".into(),
        })
    }
}

/// Draws with `draw` on a white canvas, encodes the result as PNG and writes it to `path`.
fn render<F>(path: &Path, draw: F) -> Result<()>
where
    F: FnOnce(&Root<'_>) -> DrawResult,
{
    ensure_font(path)?;
    let plot_error = |e: String| EvalError::Plot {
        path: path.to_path_buf(),
        reason: e,
    };
    let (w, h) = PLOT_SIZE;
    let mut buffer = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, PLOT_SIZE).into_drawing_area();
        let drawn = root
            .fill(&WHITE)
            .map_err(Into::into)
            .and_then(|()| draw(&root))
            .and_then(|()| root.present().map_err(Into::into));
        drawn.map_err(|e| plot_error(e.to_string()))?;
    }
    let mut png = Vec::new();
    PngEncoder::new(&mut png)
        .write_image(&buffer, w, h, ExtendedColorType::Rgb8)
        .map_err(|e| plot_error(e.to_string()))?;
    crate::atomic::write(path, &png).map_err(io_error(path))
}

/// Whether a value can be placed on a chart.
fn usable(v: f64) -> bool {
    v.is_finite() && v.abs() <= 1e150
}

/// A non-degenerate axis range covering the usable values, padded by 5 %.
fn axis_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|&v| usable(v)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return (0.0, 1.0);
    }
    let scale = lo.abs().max(hi.abs());
    let span = hi - lo;
    if span <= scale * 1e-9 {
        let pad = if scale > 0.0 { scale * 0.1 } else { 0.5 };
        return (lo - pad, hi + pad);
    }
    (lo - span * 0.05, hi + span * 0.05)
}

/// The chart corner whose box (a third of the width, a quarter of the height) holds the
/// fewest points, so the legend hides as little data as possible.
fn emptiest_corner(
    points: &[(f64, f64)],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> SeriesLabelPosition {
    let count = |left: bool, upper: bool| {
        points
            .iter()
            .filter(|&&(x, y)| {
                let u = (x - x0) / (x1 - x0);
                let v = (y - y0) / (y1 - y0);
                (if left { u <= 0.35 } else { u >= 0.65 })
                    && (if upper { v >= 0.75 } else { v <= 0.25 })
            })
            .count()
    };
    [
        (SeriesLabelPosition::UpperLeft, count(true, true)),
        (SeriesLabelPosition::UpperRight, count(false, true)),
        (SeriesLabelPosition::LowerRight, count(false, false)),
        (SeriesLabelPosition::LowerLeft, count(true, false)),
    ]
    .into_iter()
    .min_by_key(|&(_, n)| n)
    .map_or(SeriesLabelPosition::UpperLeft, |(corner, _)| corner)
}

fn legend_line(color: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
}

/// Precision–recall curves, one per `(label, points)`, recall on x and precision on y.
pub fn plot_pr_curves(path: &Path, title: &str, curves: &[(&str, &[PrPoint])]) -> Result<()> {
    render(path, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 24))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0f64..1.0, 0.0f64..1.02)?;
        chart
            .configure_mesh()
            .x_desc("recall")
            .y_desc("precision")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()?;
        for (k, (label, points)) in curves.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            let xy: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.recall.is_finite() && p.precision.is_finite())
                .map(|p| (p.recall.clamp(0.0, 1.0), p.precision.clamp(0.0, 1.0)))
                .collect();
            if xy.len() <= 60 {
                chart.draw_series(xy.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
            }
            chart
                .draw_series(LineSeries::new(xy, color.stroke_width(2)))?
                .label(*label)
                .legend(legend_line(color));
        }
        if !curves.is_empty() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 16))
                .draw()?;
        }
        Ok(())
    })
}

/// Sparsity pattern: a dot at (query frame, atom) for each entry of `dots`, ground-truth
/// matches `gt` (may be empty) as light cells underneath.
pub fn plot_sparsity_pattern(
    path: &Path,
    title: &str,
    frames: usize,
    dots: &[(usize, usize)],
    gt: &[(usize, usize)],
) -> Result<()> {
    let width = dots
        .iter()
        .chain(gt)
        .map(|&(f, _)| f.saturating_add(1))
        .fold(frames, usize::max)
        .max(1);
    let height = dots
        .iter()
        .chain(gt)
        .map(|&(_, a)| a.saturating_add(1))
        .fold(frames, usize::max)
        .max(1);
    render(path, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 24))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..width as f64, 0.0..height as f64)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("frame (query)")
            .y_desc("dictionary atom")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()?;
        let (px, py) = chart.plotting_area().dim_in_pixel();
        let cell = (px as f64 / width as f64).min(py as f64 / height as f64);
        let radius = (cell / 3.0).clamp(2.0, 6.0) as i32;
        if !gt.is_empty() {
            chart
                .draw_series(gt.iter().map(|&(f, a)| {
                    let (x, y) = (f as f64, a as f64);
                    Rectangle::new([(x, y), (x + 1.0, y + 1.0)], LIGHT.filled())
                }))?
                .label("ground truth")
                .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], LIGHT.filled()));
        }
        chart
            .draw_series(dots.iter().map(|&(f, a)| {
                Circle::new((f as f64 + 0.5, a as f64 + 0.5), radius, BLACK.filled())
            }))?
            .label("coefficient above threshold")
            .legend(|(x, y)| Circle::new((x + 6, y), 4, BLACK.filled()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 16))
            .draw()?;
        Ok(())
    })
}

/// Trajectory `poses` (x, y) as a line, loop closures `(i, j, correct)` as green/red edges.
pub fn plot_trajectory(
    path: &Path,
    title: &str,
    poses: &[[f64; 2]],
    edges: &[(usize, usize, bool)],
) -> Result<()> {
    let ok = |p: &[f64; 2]| usable(p[0]) && usable(p[1]);
    let (mut x0, mut x1) = axis_range(poses.iter().filter(|p| ok(p)).map(|p| p[0]));
    let (mut y0, mut y1) = axis_range(poses.iter().filter(|p| ok(p)).map(|p| p[1]));
    // Equal scale on both axes for the approximate plotting area (715 × 480 pixels).
    let per_pixel = ((x1 - x0) / 715.0).max((y1 - y0) / 480.0);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    if per_pixel.is_finite() && per_pixel > 0.0 {
        (x0, x1) = (cx - per_pixel * 357.5, cx + per_pixel * 357.5);
        (y0, y1) = (cy - per_pixel * 240.0, cy + per_pixel * 240.0);
    }
    let pose = |i: usize| poses.get(i).filter(|p| ok(p)).map(|p| (p[0], p[1]));
    let segment = |&(i, j, _): &(usize, usize, bool)| Some(vec![pose(i)?, pose(j)?]);
    let correct: Vec<_> = edges.iter().filter(|e| e.2).filter_map(segment).collect();
    let wrong: Vec<_> = edges.iter().filter(|e| !e.2).filter_map(segment).collect();
    render(path, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 24))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("x")
            .y_desc("y")
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()?;
        // The path, broken where a pose is unusable.
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for p in poses {
            match ok(p) {
                true => runs
                    .last_mut()
                    .into_iter()
                    .for_each(|r| r.push((p[0], p[1]))),
                false => runs.push(Vec::new()),
            }
        }
        let blue = PALETTE[0];
        chart
            .draw_series(
                runs.into_iter()
                    .filter(|r| !r.is_empty())
                    .map(|r| PathElement::new(r, blue.stroke_width(2))),
            )?
            .label("trajectory")
            .legend(legend_line(blue));
        let label_correct = format!("correct loop closure ({})", correct.len());
        let label_wrong = format!("wrong loop closure ({})", wrong.len());
        for (segments, color, label) in [
            (correct, CORRECT, label_correct),
            (wrong, WRONG, label_wrong),
        ] {
            chart
                .draw_series(
                    segments
                        .into_iter()
                        .map(|s| PathElement::new(s, color.mix(0.8).stroke_width(1))),
                )?
                .label(label)
                .legend(legend_line(color));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 16))
            .draw()?;
        Ok(())
    })
}

/// Shortens `name` to at most `max` characters, marking the cut with an ellipsis.
fn shorten(name: &str, max: usize) -> String {
    if name.chars().count() <= max {
        name.to_string()
    } else {
        let mut s: String = name.chars().take(max.saturating_sub(1)).collect();
        s.push('…');
        s
    }
}

/// Confusion matrix heat map: rows = true class, columns = decision (plus "none" when
/// `counts` rows have `classes.len() + 1` entries), colours row-normalised, counts in cells.
pub fn plot_confusion(
    path: &Path,
    title: &str,
    classes: &[String],
    counts: &[Vec<usize>],
) -> Result<()> {
    let c = classes.len();
    if counts.len() != c {
        return Err(EvalError::DimensionMismatch {
            what: "confusion rows",
            expected: c,
            found: counts.len(),
        });
    }
    let columns = counts.first().map_or(c, Vec::len);
    if let Some(row) = counts
        .iter()
        .find(|r| r.len() != columns || (columns != c && columns != c + 1))
    {
        return Err(EvalError::DimensionMismatch {
            what: "confusion columns",
            expected: c + 1,
            found: row.len(),
        });
    }
    let mut column_names: Vec<String> = classes.iter().map(|n| shorten(n, 20)).collect();
    if columns > c {
        column_names.push("none".to_string());
    }
    let row_names: Vec<String> = classes.iter().map(|n| shorten(n, 20)).collect();
    render(path, |root| {
        let (w, h) = PLOT_SIZE;
        let (w, h) = (w as i32, h as i32);
        root.draw(&Text::new(
            title.to_string(),
            (w / 2, 12),
            TextStyle::from((FONT, 24).into_font()).pos(Pos::new(HPos::Center, VPos::Top)),
        ))?;
        if c == 0 {
            root.draw(&Text::new(
                "no classes",
                (w / 2, h / 2),
                TextStyle::from((FONT, 18).into_font()).pos(Pos::new(HPos::Center, VPos::Center)),
            ))?;
            return Ok(());
        }
        let (top, right, desc) = (50, 20, 30);
        let base = ((h - top - 60) / c as i32).clamp(6, 40);
        let label_size = (base as f64 * 0.55).clamp(8.0, 14.0);
        let label_style = TextStyle::from((FONT, label_size).into_font());
        let text_width = |s: &str| {
            root.estimate_text_size(s, &label_style)
                .map(|(tw, _)| tw as i32)
                .unwrap_or(s.chars().count() as i32 * label_size as i32 / 2)
        };
        let row_label_w = row_names.iter().map(|s| text_width(s)).max().unwrap_or(0) + 8;
        let col_label_w = column_names
            .iter()
            .map(|s| text_width(s))
            .max()
            .unwrap_or(0)
            + 8;
        let left = desc + row_label_w;
        let grid_w = (w - left - right).max(columns as i32);
        let cell_w = grid_w / columns.max(1) as i32;
        let rotate = col_label_w > cell_w;
        let bottom = desc
            + if rotate {
                col_label_w
            } else {
                label_size as i32 + 10
            };
        let grid_h = (h - top - bottom).max(c as i32);
        let cell_h = grid_h / c as i32;
        let (grid_w, grid_h) = (cell_w * columns as i32, cell_h * c as i32);
        let number_size = (cell_h.min(cell_w) as f64 * 0.55).clamp(1.0, 18.0);
        let dark = RGBColor(8, 48, 107);
        for (i, row) in counts.iter().enumerate() {
            let total: usize = row.iter().sum();
            for (j, &count) in row.iter().enumerate() {
                let share = if total == 0 {
                    0.0
                } else {
                    count as f64 / total as f64
                };
                let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * share).round() as u8;
                let color = RGBColor(mix(255, dark.0), mix(255, dark.1), mix(255, dark.2));
                let (x, y) = (left + j as i32 * cell_w, top + i as i32 * cell_h);
                root.draw(&Rectangle::new(
                    [(x, y), (x + cell_w, y + cell_h)],
                    color.filled(),
                ))?;
                if cell_w.min(cell_h) >= 4 {
                    root.draw(&Rectangle::new(
                        [(x, y), (x + cell_w, y + cell_h)],
                        RGBColor(200, 200, 200).stroke_width(1),
                    ))?;
                }
                if number_size >= 7.0 {
                    let ink = if share > 0.55 { WHITE } else { BLACK };
                    root.draw(&Text::new(
                        count.to_string(),
                        (x + cell_w / 2, y + cell_h / 2),
                        TextStyle::from((FONT, number_size).into_font())
                            .color(&ink)
                            .pos(Pos::new(HPos::Center, VPos::Center)),
                    ))?;
                }
            }
        }
        for (i, name) in row_names.iter().enumerate() {
            root.draw(&Text::new(
                name.clone(),
                (left - 6, top + i as i32 * cell_h + cell_h / 2),
                label_style.pos(Pos::new(HPos::Right, VPos::Center)),
            ))?;
        }
        for (j, name) in column_names.iter().enumerate() {
            let x = left + j as i32 * cell_w + cell_w / 2;
            let style = if rotate {
                label_style
                    .transform(FontTransform::Rotate90)
                    .pos(Pos::new(HPos::Left, VPos::Center))
            } else {
                label_style.pos(Pos::new(HPos::Center, VPos::Top))
            };
            root.draw(&Text::new(name.clone(), (x, top + grid_h + 6), style))?;
        }
        let desc_font = (FONT, 16).into_font();
        root.draw(&Text::new(
            "decision",
            (left + grid_w / 2, h - desc + 4),
            TextStyle::from(desc_font.clone()).pos(Pos::new(HPos::Center, VPos::Top)),
        ))?;
        root.draw(&Text::new(
            "true class",
            (6, top + grid_h / 2),
            TextStyle::from(desc_font)
                .transform(FontTransform::Rotate270)
                .pos(Pos::new(HPos::Center, VPos::Top)),
        ))?;
        Ok(())
    })
}

/// Line plot of several `(label, points)` series against shared axes, with a legend.
pub fn plot_lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<()> {
    let clean: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|(_, pts)| {
            pts.iter()
                .copied()
                .filter(|&(x, y)| usable(x) && usable(y))
                .collect()
        })
        .collect();
    let (x0, x1) = axis_range(clean.iter().flatten().map(|p| p.0));
    let (y0, y1) = axis_range(clean.iter().flatten().map(|p| p.1));
    let all: Vec<(f64, f64)> = clean.iter().flatten().copied().collect();
    let corner = emptiest_corner(&all, (x0, x1), (y0, y1));
    render(path, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, 24))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()?;
        for (k, ((label, _), xy)) in series.iter().zip(clean).enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            if xy.len() <= 200 {
                chart.draw_series(xy.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
            }
            chart
                .draw_series(LineSeries::new(xy, color.stroke_width(2)))?
                .label(*label)
                .legend(legend_line(color));
        }
        if !series.is_empty() {
            chart
                .configure_series_labels()
                .position(corner)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 16))
                .draw()?;
        }
        Ok(())
    })
}
