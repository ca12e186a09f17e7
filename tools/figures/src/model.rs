//! What a figure shows, independent of how it is drawn.

/// An RGB colour.
pub type Rgb = (u8, u8, u8);

/// The human's lines (intent θ_H, K_H, B_H): red, drawn dashed as in the paper.
pub const HUMAN: Rgb = (214, 39, 40);
/// The automation's lines (θ_A, K_A, B_A): blue.
pub const AUTOMATION: Rgb = (31, 119, 180);
/// The wheel angle θ_S and the differential torque d: near-black.
pub const WHEEL: Rgb = (20, 20, 20);
/// The reference line of a sweep's wheel-angle overlay (the first run's human intent θ_H,
/// dashed): grey, so the runs' colours stand out.
pub const REFERENCE: Rgb = (150, 150, 150);

/// Distinct colours for one-line-per-run overlays (sweeps), cycled when there are more runs.
pub const PALETTE: [Rgb; 8] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (23, 190, 207),
];

/// One line in a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text (with the quantity's symbol, e.g. "θ_H human intent").
    pub label: String,
    /// Line colour.
    pub color: Rgb,
    /// Drawn dashed (the paper's convention for the human).
    pub dashed: bool,
    /// (t in s, value)
    pub points: Vec<(f64, f64)>,
}

/// One chart: a title, axis labels with units, and its lines.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Caption above the chart.
    pub title: String,
    /// x axis label with its unit (`t [s]` unless changed).
    pub x_label: String,
    /// y axis label with its unit, e.g. `K [N·m/rad]`.
    pub y_label: String,
    /// The lines: solid ones drawn first, dashed ones over them (so the dashed human intent
    /// stays visible); a series with an empty label is left out of the legend.
    pub series: Vec<Series>,
    /// Fixed y range; `None` fits the data.
    pub y_range: Option<(f64, f64)>,
    /// A categorical x axis: names for x = 0, 1, … (ticks only there); empty for a numeric one.
    pub x_categories: Vec<String>,
}

impl Panel {
    /// A time panel: x is `t [s]`, y fits the data, no categories.
    pub fn new(title: &str, y_label: &str, series: Vec<Series>) -> Panel {
        Panel {
            title: title.to_string(),
            x_label: "t [s]".to_string(),
            y_label: y_label.to_string(),
            series,
            y_range: None,
            x_categories: Vec::new(),
        }
    }

    /// The x range of all points (0..1 when empty).
    pub fn x_extent(&self) -> (f64, f64) {
        if !self.x_categories.is_empty() {
            // Room beside the first and last category, so their points are not on the frame.
            return (-0.3, self.x_categories.len() as f64 - 0.7);
        }
        extent(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.0)),
        )
        .unwrap_or((0.0, 1.0))
    }

    /// The y range: the fixed one, else the data's with 5 % margin below and room for the
    /// legend above (never empty).
    pub fn y_extent(&self) -> (f64, f64) {
        if let Some(r) = self.y_range {
            return r;
        }
        let (lo, hi) = extent(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.1)),
        )
        .unwrap_or((0.0, 1.0));
        let (lo, hi) = pad(lo, hi);
        let legend = 0.08 * (self.series.len() as f64 + 1.0);
        (lo, hi + legend * (hi - lo))
    }
}

/// A tick label with as many decimals as the axis span needs, never "-0".
pub fn tick_label(value: f64, span: f64) -> String {
    let decimals = if span > 0.0 && span.is_finite() {
        (1.0 - span.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        2
    };
    let text = format!("{value:.decimals$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_string()
    } else {
        text
    }
}

fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

fn pad(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    if span <= 1e-12 * lo.abs().max(hi.abs()).max(1e-12) {
        let d = (lo.abs() * 0.1).max(1e-3);
        return (lo - d, hi + d);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

/// A grid of panels, filled row by row.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Caption above the whole grid.
    pub title: String,
    /// Panels per row (at least 1 when built by [`Figure::grid`]).
    pub cols: usize,
    /// The panels, row by row.
    pub panels: Vec<Panel>,
    /// Image width in pixels (PNG) or SVG user units.
    pub width_px: u32,
    /// Image height in pixels, title strip included.
    pub height_px: u32,
}

impl Figure {
    /// `cols` columns; the size follows from the grid (about 560×260 px per panel).
    pub fn grid(title: &str, cols: usize, panels: Vec<Panel>) -> Figure {
        let cols = cols.max(1);
        let rows = panels.len().div_ceil(cols).max(1);
        let width_px = if cols == 1 { 900 } else { 560 * cols as u32 };
        Figure {
            title: title.to_string(),
            cols,
            width_px,
            height_px: 50 + 260 * rows as u32,
            panels,
        }
    }

    /// Rows of the grid: panels over columns, rounded up (at least 1, so an empty figure still
    /// has a drawable area).
    pub fn rows(&self) -> usize {
        self.panels.len().div_ceil(self.cols).max(1)
    }

    /// Give panels `indices` one common y range (so side-by-side panels compare at a glance).
    pub fn share_y(&mut self, indices: &[usize]) {
        let ranges: Vec<(f64, f64)> = indices
            .iter()
            .filter_map(|&i| self.panels.get(i).map(Panel::y_extent))
            .collect();
        let Some(lo) = ranges.iter().map(|r| r.0).reduce(f64::min) else {
            return;
        };
        let hi = ranges.iter().map(|r| r.1).fold(lo, f64::max);
        for &i in indices {
            if let Some(p) = self.panels.get_mut(i) {
                p.y_range = Some((lo, hi));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(points: Vec<(f64, f64)>) -> Series {
        Series {
            label: "x".into(),
            color: WHEEL,
            dashed: false,
            points,
        }
    }

    #[test]
    fn extents_pad_and_never_collapse() {
        let p = Panel::new("p", "y", vec![line(vec![(0.0, 1.0), (2.0, 3.0)])]);
        assert_eq!(p.x_extent(), (0.0, 2.0));
        let (lo, hi) = p.y_extent();
        // 5 % margins, then legend room for one series: 16 % of the padded span.
        assert!((lo - 0.9).abs() < 1e-12, "{lo}");
        assert!((hi - (3.1 + 0.16 * 2.2)).abs() < 1e-12, "{hi}");
        let flat = Panel::new("p", "y", vec![line(vec![(0.0, 0.0), (1.0, 0.0)])]);
        let (lo, hi) = flat.y_extent();
        assert!(lo < 0.0 && hi > 0.0);
        let empty = Panel::new("p", "y", vec![]);
        assert_eq!(empty.x_extent(), (0.0, 1.0));
    }

    #[test]
    fn tick_labels_fit_the_span() {
        assert_eq!(tick_label(0.26, 1.0), "0.3"); // span 1 → one decimal
        assert_eq!(tick_label(-0.0001, 1.0), "0.0");
        assert_eq!(tick_label(0.05, 0.1), "0.05");
        assert_eq!(tick_label(20.0, 30.0), "20");
        assert_eq!(tick_label(-0.3, 0.8), "-0.30");
    }

    #[test]
    fn share_y_takes_the_union() {
        let a = Panel::new("a", "y", vec![line(vec![(0.0, 0.0), (1.0, 1.0)])]);
        let b = Panel::new("b", "y", vec![line(vec![(0.0, -2.0), (1.0, 0.5)])]);
        let mut f = Figure::grid("f", 2, vec![a, b]);
        f.share_y(&[0, 1]);
        assert_eq!(f.panels[0].y_range, f.panels[1].y_range);
        let (lo, hi) = f.panels[0].y_extent();
        assert!(lo < -2.0 && hi > 1.0);
        assert_eq!(f.rows(), 1);
    }
}
