//! PNG plots (800 × 600) of the evaluation results: precision–recall curves, the sparsity
//! pattern of the normalised coefficients (query frame × dictionary atom, a dot where
//! `|x̂_j| > τ`, the paper's Fig. 2, with the accepted detections ringed), the trajectory with accepted loop closures, the confusion
//! matrix as a row-normalised heat map (`colour(i, j) = counts[i][j] / Σ_k counts[i][k]`) and
//! generic line plots. Every plot is drawn into an RGB buffer, encoded as PNG and written
//! atomically. Text uses the embedded DejaVu Sans font; a title too long for the width is set
//! smaller rather than cut. User data never makes a plot panic:
//! non-finite values (and |v| > 1e150) are skipped, empty inputs give empty axes, and
//! degenerate ranges are widened. Scatter plots draw measurements with many values per x.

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
const ACCEPTED: RGBColor = RGBColor(31, 119, 180);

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

/// The largest caption size, at most 24 px, at which `title` fits the plot's width with a
/// margin (a long title shrinks instead of being cut; never below 12 px).
fn caption_size(root: &Root<'_>, title: &str) -> f64 {
    let room = PLOT_SIZE.0 as f64 - 40.0;
    let mut size = 24.0;
    while size > 12.0 {
        let style = TextStyle::from((FONT, size).into_font());
        let width = (root
            .estimate_text_size(title, &style)
            .map(|(w, _)| w as f64))
        .unwrap_or(title.chars().count() as f64 * size * 0.6);
        if width <= room {
            break;
        }
        size -= 1.0;
    }
    size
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
    plot_pr_operating(path, title, curves, &[])
}

/// [`plot_pr_curves`] with each curve's operating point (recall, precision) — what the run's
/// own threshold gave — marked by a cross of the curve's colour (`operating[k]` belongs to
/// `curves[k]`; fewer points than curves leave the rest unmarked).
pub fn plot_pr_operating(
    path: &Path,
    title: &str,
    curves: &[(&str, &[PrPoint])],
    operating: &[(f64, f64)],
) -> Result<()> {
    render(path, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, caption_size(root, title)))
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
            if let Some(&(r, p)) = operating
                .get(k)
                .filter(|(r, p)| r.is_finite() && p.is_finite())
            {
                let at = (r.clamp(0.0, 1.0), p.clamp(0.0, 1.0));
                chart.draw_series(std::iter::once(Cross::new(at, 9, color.stroke_width(3))))?;
            }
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

/// Frames (x) and atoms (y) a sparsity pattern spans: at least `frames` each, and every cell.
fn extent(frames: usize, cells: impl Iterator<Item = (usize, usize)>) -> (usize, usize) {
    let (w, h) = cells.fold((frames, frames), |(w, h), (f, a)| {
        (w.max(f.saturating_add(1)), h.max(a.saturating_add(1)))
    });
    (w.max(1), h.max(1))
}

/// Sparsity pattern: a dot at (query frame, atom) for each entry of `dots`, ground-truth
/// matches `gt` (may be empty) as light cells underneath, and a ring around each accepted
/// detection `(query, hypothesis, correct)` of `accepted`: green when correct, red when wrong,
/// blue without ground truth (`None`).
pub fn plot_sparsity_pattern(
    path: &Path,
    title: &str,
    frames: usize,
    dots: &[(usize, usize)],
    gt: &[(usize, usize)],
    accepted: &[(usize, usize, Option<bool>)],
) -> Result<()> {
    let rings = accepted.iter().map(|&(f, a, _)| (f, a));
    let (width, height) = extent(frames, dots.iter().chain(gt).copied().chain(rings));
    render(path, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, caption_size(root, title)))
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
        let ring = radius + 4;
        for (correct, color, label) in [
            (Some(true), CORRECT, "accepted detection, correct"),
            (Some(false), WRONG, "accepted detection, wrong"),
            (None, ACCEPTED, "accepted detection"),
        ] {
            let mut these = accepted.iter().filter(|d| d.2 == correct).peekable();
            if these.peek().is_none() {
                continue;
            }
            let style = color.stroke_width(2);
            chart
                .draw_series(
                    these.map(|&(f, a, _)| {
                        Circle::new((f as f64 + 0.5, a as f64 + 0.5), ring, style)
                    }),
                )?
                .label(label)
                .legend(move |(x, y)| Circle::new((x + 6, y), 6, style));
        }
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
            .caption(title, (FONT, caption_size(root, title)))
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
    let columns = confusion_columns(classes.len(), counts)?;
    let mut column_names: Vec<String> = classes.iter().map(|n| shorten(n, 20)).collect();
    if columns > classes.len() {
        column_names.push("none".to_string());
    }
    let row_names: Vec<String> = classes.iter().map(|n| shorten(n, 20)).collect();
    render(path, |root| {
        let (w, h) = (PLOT_SIZE.0 as i32, PLOT_SIZE.1 as i32);
        let centered = |size| TextStyle::from((FONT, size).into_font());
        let title_style = centered(24).pos(Pos::new(HPos::Center, VPos::Top));
        root.draw(&Text::new(title.to_string(), (w / 2, 12), title_style))?;
        if classes.is_empty() {
            let style = centered(18).pos(Pos::new(HPos::Center, VPos::Center));
            root.draw(&Text::new("no classes", (w / 2, h / 2), style))?;
            return Ok(());
        }
        let grid = Grid::fit(root, &row_names, &column_names);
        grid.draw_cells(root, counts)?;
        grid.draw_labels(root, &row_names, &column_names)
    })
}

/// The number of columns of a confusion matrix of `c` classes (`c`, or `c + 1` with "none").
fn confusion_columns(c: usize, counts: &[Vec<usize>]) -> Result<usize> {
    if counts.len() != c {
        return Err(EvalError::DimensionMismatch {
            what: "confusion rows",
            expected: c,
            found: counts.len(),
        });
    }
    let columns = counts.first().map_or(c, Vec::len);
    let bad = |r: &&Vec<usize>| r.len() != columns || (columns != c && columns != c + 1);
    match counts.iter().find(bad) {
        Some(row) => Err(EvalError::DimensionMismatch {
            what: "confusion columns",
            expected: c + 1,
            found: row.len(),
        }),
        None => Ok(columns),
    }
}

/// Where a confusion matrix's cells and labels go on the canvas.
struct Grid {
    left: i32,
    top: i32,
    cell_w: i32,
    cell_h: i32,
    label_size: f64,
    rotate: bool,
}

/// Space left of the row labels and below the column labels for the axis descriptions.
const DESC: i32 = 30;

impl Grid {
    /// Sizes the cells so that the labels fit (column labels turn when wider than a cell).
    fn fit(root: &Root<'_>, rows: &[String], columns: &[String]) -> Grid {
        let (w, h) = (PLOT_SIZE.0 as i32, PLOT_SIZE.1 as i32);
        let (top, right) = (50, 20);
        let base = ((h - top - 60) / rows.len() as i32).clamp(6, 40);
        let label_size = (base as f64 * 0.55).clamp(8.0, 14.0);
        let style = TextStyle::from((FONT, label_size).into_font());
        let widest = |names: &[String]| {
            let width = |s: &String| {
                (root.estimate_text_size(s, &style).map(|(tw, _)| tw as i32))
                    .unwrap_or(s.chars().count() as i32 * label_size as i32 / 2)
            };
            names.iter().map(width).max().unwrap_or(0) + 8
        };
        let left = DESC + widest(rows);
        let cell_w = (w - left - right).max(columns.len() as i32) / columns.len().max(1) as i32;
        let col_label_w = widest(columns);
        let rotate = col_label_w > cell_w;
        let bottom = DESC
            + if rotate {
                col_label_w
            } else {
                label_size as i32 + 10
            };
        let cell_h = (h - top - bottom).max(rows.len() as i32) / rows.len() as i32;
        Grid {
            left,
            top,
            cell_w,
            cell_h,
            label_size,
            rotate,
        }
    }

    /// The row-normalised cells with their counts.
    fn draw_cells(&self, root: &Root<'_>, counts: &[Vec<usize>]) -> DrawResult {
        let number_size = (self.cell_h.min(self.cell_w) as f64 * 0.55).clamp(1.0, 18.0);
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
                let (x, y) = (
                    self.left + j as i32 * self.cell_w,
                    self.top + i as i32 * self.cell_h,
                );
                let cell = [(x, y), (x + self.cell_w, y + self.cell_h)];
                root.draw(&Rectangle::new(cell, color.filled()))?;
                if self.cell_w.min(self.cell_h) >= 4 {
                    let grey = RGBColor(200, 200, 200).stroke_width(1);
                    root.draw(&Rectangle::new(cell, grey))?;
                }
                if number_size >= 7.0 {
                    let ink = if share > 0.55 { WHITE } else { BLACK };
                    let style = TextStyle::from((FONT, number_size).into_font())
                        .color(&ink)
                        .pos(Pos::new(HPos::Center, VPos::Center));
                    let centre = (x + self.cell_w / 2, y + self.cell_h / 2);
                    root.draw(&Text::new(count.to_string(), centre, style))?;
                }
            }
        }
        Ok(())
    }

    /// The class names beside and below the grid, and the two axis descriptions.
    fn draw_labels(&self, root: &Root<'_>, rows: &[String], columns: &[String]) -> DrawResult {
        let style = TextStyle::from((FONT, self.label_size).into_font());
        let (grid_w, grid_h) = (
            self.cell_w * columns.len() as i32,
            self.cell_h * rows.len() as i32,
        );
        for (i, name) in rows.iter().enumerate() {
            let at = (
                self.left - 6,
                self.top + i as i32 * self.cell_h + self.cell_h / 2,
            );
            let right = style.pos(Pos::new(HPos::Right, VPos::Center));
            root.draw(&Text::new(name.clone(), at, right))?;
        }
        let below = match self.rotate {
            true => {
                (style.transform(FontTransform::Rotate90)).pos(Pos::new(HPos::Left, VPos::Center))
            }
            false => style.pos(Pos::new(HPos::Center, VPos::Top)),
        };
        for (j, name) in columns.iter().enumerate() {
            let x = self.left + j as i32 * self.cell_w + self.cell_w / 2;
            root.draw(&Text::new(
                name.clone(),
                (x, self.top + grid_h + 6),
                below.clone(),
            ))?;
        }
        let desc = TextStyle::from((FONT, 16).into_font());
        let h = PLOT_SIZE.1 as i32;
        let at = (self.left + grid_w / 2, h - DESC + 4);
        let under = desc.pos(Pos::new(HPos::Center, VPos::Top));
        root.draw(&Text::new("decision", at, under))?;
        let turned = desc.transform(FontTransform::Rotate270);
        let at = (6, self.top + grid_h / 2);
        root.draw(&Text::new(
            "true class",
            at,
            turned.pos(Pos::new(HPos::Center, VPos::Top)),
        ))?;
        Ok(())
    }
}

/// Line plot of several `(label, points)` series against shared axes, with a legend; each
/// series is joined in order of x (points given in another order do not zigzag).
pub fn plot_lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<()> {
    plot_series(path, [title, x_label, y_label], series, true)
}

/// Scatter plot of several `(label, points)` series against shared axes, with a legend: for
/// measurements with many y per x (time per frame against the dictionary size), which a line
/// would join into a comb.
pub fn plot_scatter(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<()> {
    plot_series(path, [title, x_label, y_label], series, false)
}

/// [`plot_lines`] (`joined`) or [`plot_scatter`]; `labels` are the title and the axes'.
fn plot_series(
    path: &Path,
    [title, x_label, y_label]: [&str; 3],
    series: &[(&str, Vec<(f64, f64)>)],
    joined: bool,
) -> Result<()> {
    let clean: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|(_, pts)| {
            let mut xy: Vec<(f64, f64)> = (pts.iter().copied())
                .filter(|&(x, y)| usable(x) && usable(y))
                .collect();
            xy.sort_by(|a, b| a.0.total_cmp(&b.0));
            xy
        })
        .collect();
    let (x0, x1) = axis_range(clean.iter().flatten().map(|p| p.0));
    let (y0, y1) = axis_range(clean.iter().flatten().map(|p| p.1));
    let all: Vec<(f64, f64)> = clean.iter().flatten().copied().collect();
    let corner = emptiest_corner(&all, (x0, x1), (y0, y1));
    render(path, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FONT, caption_size(root, title)))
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
            if !joined {
                let dots = xy.iter().map(|&p| Circle::new(p, 2, color.filled()));
                chart
                    .draw_series(dots)?
                    .label(*label)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
                continue;
            }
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
