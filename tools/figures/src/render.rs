//! Drawing a [`Figure`] with plotters, to PNG (bitmap) and SVG.
//!
//! Text is rendered from DejaVu Sans embedded in the binary (plotters' `ab_glyph` feature), so
//! a machine without system fonts draws the same labels.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use thiserror::Error;

use super::model::{Figure, Panel, tick_label};

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Why a figure could not be drawn or written.
#[derive(Debug, Error)]
pub enum FigureError {
    /// plotters refused the embedded DejaVu Sans (a build problem, not an input one).
    #[error("the embedded font could not be loaded")]
    Font,
    /// Drawing or writing one output file failed.
    #[error("drawing {path}: {message}")]
    Draw {
        /// The PNG or SVG file being written.
        path: PathBuf,
        /// plotters' error, as text (its error type is generic over the backend).
        message: String,
    },
}

/// Register the embedded font as plotters' "sans-serif" (once per process).
fn ensure_font() -> Result<(), FigureError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| register_font("sans-serif", FontStyle::Normal, FONT).is_ok());
    if ok { Ok(()) } else { Err(FigureError::Font) }
}

fn color(rgb: (u8, u8, u8)) -> RGBColor {
    RGBColor(rgb.0, rgb.1, rgb.2)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (x0, x1) = panel.x_extent();
    let (y0, y1) = panel.y_extent();
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 17))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let categories = &panel.x_categories;
    // A categorical axis names the integer ticks and leaves the others blank (plotters' tick
    // steps are 1, 2 or 5 × 10^k, so every integer in range is a tick when the step ≤ 1).
    let x_fmt = move |v: &f64| {
        if categories.is_empty() {
            return tick_label(*v, x1 - x0);
        }
        let i = v.round();
        if (v - i).abs() > 1e-6 || i < 0.0 {
            return String::new();
        }
        categories.get(i as usize).cloned().unwrap_or_default()
    };
    let y_fmt = move |v: &f64| tick_label(*v, y1 - y0);
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(215, 215, 215))
        .x_labels(if categories.is_empty() {
            8
        } else {
            2 * categories.len() + 1
        })
        .y_labels(6)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .draw()?;
    // Dashed lines (the human, references) last, so a solid line that coincides with one (the
    // cooperative θ_A = θ_H) cannot hide it.
    let solid_first = panel.series.iter().filter(|s| !s.dashed);
    for s in solid_first.chain(panel.series.iter().filter(|s| s.dashed)) {
        let c = color(s.color);
        let style = c.stroke_width(2);
        let points = s.points.iter().copied();
        let anno = if s.dashed {
            chart.draw_series(DashedLineSeries::new(points, 7, 5, style))?
        } else {
            chart.draw_series(LineSeries::new(points, style))?
        };
        // A series without a label (a second lane marking, the rest of a group) draws no
        // legend entry.
        if s.label.is_empty() {
            continue;
        }
        let dashed = s.dashed;
        anno.label(s.label.as_str()).legend(move |(x, y)| {
            let first = if dashed { 8 } else { 20 };
            EmptyElement::at((x, y))
                + PathElement::new(vec![(0, 0), (first, 0)], c.stroke_width(2))
                + PathElement::new(
                    if dashed {
                        vec![(12, 0), (20, 0)]
                    } else {
                        vec![]
                    },
                    c.stroke_width(2),
                )
        });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()?;
    Ok(())
}

fn draw_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    fig: &Figure,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let body = root.titled(&fig.title, ("sans-serif", 20))?;
    let cells = body.split_evenly((fig.rows(), fig.cols));
    for (cell, panel) in cells.iter().zip(&fig.panels) {
        draw_panel(cell, panel)?;
    }
    root.present()
}

/// PNG with the best deflate level and adaptive filtering: the figures are mostly flat colour,
/// which this compresses about 4x better than the default.
fn encode_png(path: &Path, rgb: &[u8], (w, h): (u32, u32)) -> Result<(), image::ImageError> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let file = std::io::BufWriter::new(std::fs::File::create(path)?);
    PngEncoder::new_with_quality(file, CompressionType::Best, FilterType::Adaptive).write_image(
        rgb,
        w,
        h,
        image::ColorType::Rgb8,
    )
}

/// Draw `fig` to `dir/<stem>.png` and `dir/<stem>.svg` (the stem may contain dots, as sweep
/// names do); returns both paths.
pub fn write_png_and_svg(
    fig: &Figure,
    dir: &Path,
    stem: &str,
) -> Result<[PathBuf; 2], FigureError> {
    ensure_font()?;
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    let size = (fig.width_px, fig.height_px);
    let err = |path: &Path| {
        let path = path.to_path_buf();
        move |e: &dyn std::fmt::Display| FigureError::Draw {
            path,
            message: e.to_string(),
        }
    };
    let mut rgb = vec![0u8; fig.width_px as usize * fig.height_px as usize * 3];
    draw_figure(
        BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area(),
        fig,
    )
    .map_err(|e| err(&png)(&e))?;
    encode_png(&png, &rgb, size).map_err(|e| err(&png)(&e))?;
    draw_figure(SVGBackend::new(&svg, size).into_drawing_area(), fig).map_err(|e| err(&svg)(&e))?;
    Ok([png, svg])
}
