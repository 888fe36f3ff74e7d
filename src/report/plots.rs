//! A small layer over plotters: a figure is a grid of [`Panel`]s (line series against time, with
//! horizontal limit lines), drawn into an RGB buffer with the DejaVu Sans font shipped in
//! `assets/fonts/` (no system fonts needed) and written as PNG.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontStyle;

use crate::{Error, Result};

/// The font every text is drawn in (DejaVu Sans, Bitstream Vera licence:
/// `assets/fonts/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
/// The family name the shipped font is registered under.
pub(crate) const FAMILY: &str = "sans-serif";

/// Text sizes [px].
const TITLE_PX: u32 = 30;
const CAPTION_PX: u32 = 22;
const DESC_PX: u32 = 19;
const TICK_PX: u32 = 16;
const LEGEND_PX: u32 = 16;

/// Registers the shipped font once (plotters' `ab_glyph` backend has no system fonts).
pub(crate) fn ensure_font() -> Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok()
            && plotters::style::register_font(FAMILY, FontStyle::Bold, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(
            "report font",
            "the shipped TTF did not load",
        ))
    }
}

/// `angles` [rad] unwrapped: each finite sample moved by the multiple of 2π that brings it
/// within π of the previous finite one (as unwrapped), so that a series wrapping at ±π is drawn
/// without vertical jumps. Non-finite samples stay as they are (gaps in the line) and do not
/// reset the reference.
pub fn unwrap_angles(angles: &[f64]) -> Vec<f64> {
    unwrap_angles_near(angles, None)
}

/// [`unwrap_angles`], its first finite sample first moved by a multiple of 2π to within π of
/// `near` when given (so that two series of the same angle, e.g. the performed and the
/// reference, are drawn on the same branch).
pub fn unwrap_angles_near(angles: &[f64], near: Option<f64>) -> Vec<f64> {
    use std::f64::consts::TAU;
    let mut prev = near.filter(|v| v.is_finite());
    angles
        .iter()
        .map(|&a| {
            if !a.is_finite() {
                return a;
            }
            let u = match prev {
                Some(p) => a - TAU * ((a - p) / TAU).round(),
                None => a,
            };
            prev = Some(u);
            u
        })
        .collect()
}

/// Colours that stay apart on white (Tableau 10).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// How a series is stroked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stroke {
    /// A continuous line.
    Solid,
    /// A dashed line (limits and thresholds).
    Dashed,
    /// Markers only (e.g. the steps that fell back).
    Dots,
}

/// One line of a panel.
#[derive(Clone, Debug)]
pub struct Series {
    /// The legend's label.
    pub label: String,
    /// The (x, y) points; non-finite y values leave gaps.
    pub points: Vec<(f64, f64)>,
    /// The line colour.
    pub color: RGBColor,
    /// How the line is stroked.
    pub stroke: Stroke,
    /// Line width [px].
    pub width: u32,
}

impl Series {
    /// A series of `(t[i], y[i])`; non-finite values leave gaps.
    pub fn new(label: impl Into<String>, t: &[f64], y: &[f64], color: RGBColor) -> Series {
        Series {
            label: label.into(),
            points: t.iter().copied().zip(y.iter().copied()).collect(),
            color,
            stroke: Stroke::Solid,
            width: 2,
        }
    }

    /// A horizontal line at `y` over `[t0, t1]`.
    pub fn hline(label: impl Into<String>, t0: f64, t1: f64, y: f64, color: RGBColor) -> Series {
        Series::new(label, &[t0, t1], &[y, y], color).dashed()
    }

    /// The series dashed.
    pub fn dashed(mut self) -> Self {
        self.stroke = Stroke::Dashed;
        self
    }

    /// The series as markers only.
    pub fn dots(mut self) -> Self {
        self.stroke = Stroke::Dots;
        self
    }

    /// The series `w` pixels wide.
    pub fn width(mut self, w: u32) -> Self {
        self.width = w;
        self
    }

    /// Runs of consecutive finite points (each drawn as one polyline).
    fn runs(&self) -> Vec<Vec<(f64, f64)>> {
        let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for &(x, y) in &self.points {
            if x.is_finite() && y.is_finite() {
                out.last_mut().expect("never empty").push((x, y));
            } else if !out.last().expect("never empty").is_empty() {
                out.push(Vec::new());
            }
        }
        out.retain(|r| !r.is_empty());
        out
    }
}

/// One chart of a figure.
#[derive(Clone, Debug, Default)]
pub struct Panel {
    /// The chart's title.
    pub title: String,
    /// The x axis label.
    pub x_label: String,
    /// The y axis label.
    pub y_label: String,
    /// The lines drawn.
    pub series: Vec<Series>,
    /// Fixed y range; by default the data's range (with a margin).
    pub y_range: Option<(f64, f64)>,
    /// Draw a legend box inside the chart (default: when more than one series is labelled).
    pub legend: Option<bool>,
}

/// A grid cell: a chart, or a legend shared by the charts of the figure.
#[derive(Clone, Debug)]
pub enum Cell {
    /// A chart.
    Chart(Panel),
    /// Keys (label, colour, stroke) listed in a cell of their own, a title over them and
    /// lines of notes under them.
    Legend {
        /// The legend's title.
        title: String,
        /// The keys: label, colour, stroke.
        keys: Vec<(String, RGBColor, Stroke)>,
        /// Lines of notes under the keys.
        notes: Vec<String>,
    },
}

/// A figure: a title over a grid of cells, `cols` wide, each cell `cell` pixels.
#[derive(Clone, Debug)]
pub struct Figure {
    /// The figure's title.
    pub title: String,
    /// The cells, row by row.
    pub cells: Vec<Cell>,
    /// Cells per row.
    pub cols: usize,
    /// Pixel size (width, height) of one cell.
    pub cell: (u32, u32),
}

impl Figure {
    /// Pixel size of the image.
    pub fn size(&self) -> (u32, u32) {
        let cols = self.cols.max(1);
        let rows = self.cells.len().div_ceil(cols).max(1);
        (
            self.cell.0 * cols as u32,
            self.cell.1 * rows as u32 + TITLE_PX + 20,
        )
    }

    /// Draws the figure and writes it to `path` as PNG; returns the pixel size.
    pub fn save(&self, path: &Path) -> Result<(u32, u32)> {
        ensure_font()?;
        let (w, h) = self.size();
        let mut buf = vec![255u8; w as usize * h as usize * 3];
        // Drawing into our own buffer fails only on our side (exit 3), writing as any write.
        let err = |e: String| Error::Internal(format!("drawing figure {}: {e}", path.display()));
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
            let (top, root) = root.split_vertically(TITLE_PX + 20);
            top.draw(&Text::new(
                self.title.clone(),
                ((w / 2) as i32, 10),
                TextStyle::from((FAMILY, TITLE_PX).into_font())
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(|e| err(e.to_string()))?;
            let cols = self.cols.max(1);
            let rows = self.cells.len().div_ceil(cols).max(1);
            let areas = root.split_evenly((rows, cols));
            for (cell, area) in self.cells.iter().zip(areas.iter()) {
                match cell {
                    Cell::Chart(p) => draw_panel(area, p).map_err(&err)?,
                    Cell::Legend { title, keys, notes } => {
                        draw_legend(area, title, keys, notes).map_err(&err)?
                    }
                }
            }
            root.present().map_err(|e| err(e.to_string()))?;
        }
        image::save_buffer_with_format(
            path,
            &buf,
            w,
            h,
            image::ExtendedColorType::Rgb8,
            image::ImageFormat::Png,
        )
        .map_err(|e| match e {
            image::ImageError::IoError(io) => Error::write(path, io),
            other => Error::write(path, std::io::Error::other(other)),
        })?;
        Ok((w, h))
    }
}

/// Range of the finite values of `vals`, widened by 5 % (and to a non-empty interval).
fn padded_range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = (hi - lo).max(1e-9 + 1e-6 * hi.abs().max(lo.abs()));
    let pad = 0.05 * span;
    (lo - pad, hi + pad)
}

/// Tick labels with as many decimals as the span needs.
fn tick_format(span: f64) -> usize {
    if span >= 50.0 {
        0
    } else if span >= 5.0 {
        1
    } else if span >= 0.5 {
        2
    } else if span >= 0.05 {
        3
    } else {
        4
    }
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// At most about `buckets` buckets over `x_range`, each reduced to its lowest and highest
/// point in the order they occur (the drawn envelope is unchanged; fewer points to draw).
fn decimate(run: &[(f64, f64)], x_range: (f64, f64), buckets: usize) -> Vec<(f64, f64)> {
    if run.len() <= 2 * buckets.max(1) {
        return run.to_vec();
    }
    let width = (x_range.1 - x_range.0).max(1e-12);
    let bucket = |x: f64| ((x - x_range.0) / width * buckets as f64).floor() as i64;
    let mut out = Vec::with_capacity(2 * buckets + 2);
    let mut i = 0;
    while i < run.len() {
        let b = bucket(run[i].0);
        let mut j = i;
        let (mut lo, mut hi) = (i, i);
        while j < run.len() && bucket(run[j].0) == b {
            if run[j].1 < run[lo].1 {
                lo = j;
            }
            if run[j].1 > run[hi].1 {
                hi = j;
            }
            j += 1;
        }
        let (a, c) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push(run[a]);
        if c != a {
            out.push(run[c]);
        }
        i = j;
    }
    out
}

/// The chart of one panel (f64 axes).
type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Draws panel `p` into `area`: axes and mesh, every series, and the legend box.
fn draw_panel(area: &Area, p: &Panel) -> std::result::Result<(), String> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let (x_range, y_range) = panel_ranges(p);
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, (FAMILY, CAPTION_PX))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(85)
        .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
        .map_err(|x| e(&x))?;
    draw_mesh(&mut chart, p, x_range, y_range)?;
    let (plot_w, plot_h) = chart.plotting_area().dim_in_pixel();
    // One pixel in data units (thick lines are drawn as parallel 1-pixel lines: plotters'
    // mitred wide lines spike where dense data turns back on itself).
    let px = (y_range.1 - y_range.0) / f64::from(plot_h.max(1));
    for s in &p.series {
        draw_series(&mut chart, s, x_range, y_range, px, plot_w)?;
    }
    let labelled = p.series.iter().filter(|s| !s.label.is_empty()).count();
    if p.legend.unwrap_or(labelled > 1) {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(120, 120, 120))
            .label_font((FAMILY, LEGEND_PX))
            .draw()
            .map_err(|x| e(&x))?;
    }
    Ok(())
}

/// The x range (the data's, from t = 0 on) and the y range (fixed or the data's) of a panel.
fn panel_ranges(p: &Panel) -> ((f64, f64), (f64, f64)) {
    let x_range = padded_range(p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0)));
    let x_range = (x_range.0.max(0.0).min(x_range.1 - 1e-9), x_range.1);
    let y_range = p.y_range.unwrap_or_else(|| {
        padded_range(p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)))
    });
    (x_range, y_range)
}

/// Axis descriptions, tick labels (as many decimals as the span needs, no "-0") and the mesh.
fn draw_mesh(
    chart: &mut Chart,
    p: &Panel,
    x_range: (f64, f64),
    y_range: (f64, f64),
) -> std::result::Result<(), String> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let digits = tick_format(y_range.1 - y_range.0);
    let y_fmt = move |v: &f64| {
        let s = format!("{v:.digits$}");
        // No "-0.000": a tick at zero is zero.
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            s.trim_start_matches('-').to_string()
        } else {
            s
        }
    };
    let x_fmt = |v: &f64| format!("{v:.0}");
    let x_fmt_fine = |v: &f64| format!("{v:.1}");
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .axis_desc_style((FAMILY, DESC_PX))
        .label_style((FAMILY, TICK_PX))
        .x_labels(8)
        .y_labels(8)
        .y_label_formatter(&y_fmt)
        .x_label_formatter(if x_range.1 - x_range.0 >= 8.0 {
            &x_fmt
        } else {
            &x_fmt_fine
        })
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()
        .map_err(|x| e(&x))?;
    Ok(())
}

/// One series, run by run (decimated to the plot's width, clipped to `y_range`), `width`
/// parallel lines `px` apart; its first run carries the legend entry.
fn draw_series<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    s: &Series,
    x_range: (f64, f64),
    y_range: (f64, f64),
    px: f64,
    plot_w: u32,
) -> std::result::Result<(), String> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let clip = |(x, y): (f64, f64)| (x, y.clamp(y_range.0, y_range.1));
    let style = ShapeStyle::from(&s.color).stroke_width(1);
    let mut labelled = false;
    for run in s.runs() {
        let run: Vec<(f64, f64)> = decimate(&run, x_range, 2 * plot_w as usize)
            .into_iter()
            .map(clip)
            .collect();
        let shifted = |k: u32| {
            let dy = (f64::from(k) - f64::from(s.width.max(1) - 1) / 2.0) * px;
            run.iter().map(move |&(x, y)| clip((x, y + dy)))
        };
        let anno = match s.stroke {
            Stroke::Solid => {
                for k in 1..s.width.max(1) {
                    chart
                        .draw_series(LineSeries::new(shifted(k), style))
                        .map_err(|x| e(&x))?;
                }
                chart
                    .draw_series(LineSeries::new(shifted(0), style))
                    .map_err(|x| e(&x))?
            }
            Stroke::Dashed => {
                for k in 1..s.width.max(1) {
                    chart
                        .draw_series(DashedLineSeries::new(shifted(k), 10, 6, style))
                        .map_err(|x| e(&x))?;
                }
                chart
                    .draw_series(DashedLineSeries::new(shifted(0), 10, 6, style))
                    .map_err(|x| e(&x))?
            }
            Stroke::Dots => chart
                .draw_series(
                    run.into_iter()
                        .map(|c| Circle::new(c, 3, style.filled()).into_dyn()),
                )
                .map_err(|x| e(&x))?,
        };
        if !labelled && !s.label.is_empty() {
            labelled = true;
            let (c, st) = (s.color, s.stroke);
            let (line, a, b, dot) = legend_parts(c, st);
            anno.label(s.label.clone()).legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![a.0, a.1], line)
                    + PathElement::new(vec![b.0, b.1], line)
                    + Circle::new((12, 0), 4, dot)
            });
        }
    }
    Ok(())
}

/// A legend key's parts: line style, two dashes (one line when solid) and a dot's style for
/// markers; the parts a stroke does not use are transparent, so every key is one element type.
type Seg = ((i32, i32), (i32, i32));
fn legend_parts(c: RGBColor, st: Stroke) -> (ShapeStyle, Seg, Seg, ShapeStyle) {
    let on = ShapeStyle::from(&c).stroke_width(3);
    let off = ShapeStyle::from(&c.mix(0.0));
    match st {
        Stroke::Solid => (on, ((0, 0), (24, 0)), ((0, 0), (24, 0)), off),
        Stroke::Dashed => (on, ((0, 0), (9, 0)), ((15, 0), (24, 0)), off),
        Stroke::Dots => (off, ((0, 0), (0, 0)), ((0, 0), (0, 0)), on.filled()),
    }
}

fn draw_legend(
    area: &Area,
    title: &str,
    keys: &[(String, RGBColor, Stroke)],
    notes: &[String],
) -> std::result::Result<(), String> {
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let (w, _) = area.dim_in_pixel();
    let x0 = (w as i32 / 6).max(20);
    area.draw(&Text::new(
        title.to_string(),
        (x0, 30),
        (FAMILY, CAPTION_PX).into_font(),
    ))
    .map_err(|x| e(&x))?;
    let per_col = keys.len().div_ceil(2).max(1);
    let col_w = (w as i32 - x0) / 2;
    for (i, (label, c, st)) in keys.iter().enumerate() {
        let x0 = x0 + col_w * (i / per_col) as i32;
        let y = 80 + 30 * (i % per_col) as i32;
        let style = ShapeStyle::from(c).stroke_width(3);
        match st {
            Stroke::Solid => area.draw(&PathElement::new(vec![(x0, y), (x0 + 40, y)], style)),
            Stroke::Dashed => area
                .draw(&PathElement::new(vec![(x0, y), (x0 + 15, y)], style))
                .and_then(|_| {
                    area.draw(&PathElement::new(vec![(x0 + 25, y), (x0 + 40, y)], style))
                }),
            Stroke::Dots => area.draw(&Circle::new((x0 + 20, y), 5, style.filled())),
        }
        .map_err(|x| e(&x))?;
        area.draw(&Text::new(
            label.clone(),
            (x0 + 52, y - 10),
            (FAMILY, LEGEND_PX + 2).into_font(),
        ))
        .map_err(|x| e(&x))?;
    }
    for (i, n) in notes.iter().enumerate() {
        let y = 80 + 30 * per_col as i32 + 10 + 24 * i as i32;
        area.draw(&Text::new(
            n.clone(),
            (x0, y),
            (FAMILY, LEGEND_PX).into_font(),
        ))
        .map_err(|x| e(&x))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    #[test]
    fn unwrap_removes_the_jumps_at_pi_and_keeps_gaps() {
        // A φ that turns steadily through +π: wrapped, it jumps from ≈ +π to ≈ −π.
        let true_angle: Vec<f64> = (0..200).map(|i| 2.5 + 0.02 * i as f64).collect();
        let wrapped: Vec<f64> = true_angle
            .iter()
            .map(|a| (a + PI).rem_euclid(TAU) - PI)
            .collect();
        assert!(wrapped.windows(2).any(|w| (w[1] - w[0]).abs() > PI));
        let u = unwrap_angles(&wrapped);
        for (a, b) in u.iter().zip(&true_angle) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        // Gaps stay gaps; the next finite sample continues the branch.
        let mut g = wrapped.clone();
        g[100] = f64::NAN;
        let ug = unwrap_angles(&g);
        assert!(ug[100].is_nan());
        assert!((ug[101] - true_angle[101]).abs() < 1e-9);
        // Within π of each other everywhere.
        assert!(ug
            .windows(2)
            .filter(|w| w[0].is_finite() && w[1].is_finite())
            .all(|w| (w[1] - w[0]).abs() <= PI));
        // A series that does not wrap is unchanged.
        let calm = [0.1, -0.2, 0.3];
        assert_eq!(unwrap_angles(&calm), calm.to_vec());
    }

    #[test]
    fn unwrap_near_puts_the_second_series_on_the_first_ones_branch() {
        // The reference starts just under −π while the performed angle starts just over +π
        // (unwrapped): drawn on the same branch, 0.02 rad apart, not 2π.
        let r = unwrap_angles_near(&[-PI + 0.01, -PI + 0.02], Some(PI - 0.01));
        assert!((r[0] - (PI + 0.01)).abs() < 1e-12);
        assert!((r[1] - (PI + 0.02)).abs() < 1e-12);
    }
}
