//! A uniform grid over the centreline's segments, for the closest-point query without a hint.
//!
//! Each segment is listed in every cell its bounding box touches (segments are short, so one
//! to four cells). A query searches rings of cells around the query's cell, nearest first, and
//! stops once the next ring cannot hold anything closer: every point of a cell in ring r + 1 is
//! at least r cell sizes away from the query's projection onto the grid's rectangle, and that
//! projection is never farther from a point of the rectangle than the query itself.

use super::CentrePoint;

#[derive(Debug, Clone)]
pub(super) struct SegmentGrid {
    x0: f64,
    y0: f64,
    cell_m: f64,
    nx: usize,
    ny: usize,
    /// CSR layout: the segments of cell c are `segments[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    segments: Vec<u32>,
}

impl SegmentGrid {
    pub(super) fn new(points: &[CentrePoint], closed: bool) -> Self {
        let n = points.len();
        let m = if closed { n } else { n - 1 };
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        let mut total_len = 0.0;
        for i in 0..m {
            let (a, b) = (&points[i], &points[(i + 1) % n]);
            total_len += ((b.x_m - a.x_m).powi(2) + (b.y_m - a.y_m).powi(2)).sqrt();
        }
        for p in points {
            xmin = xmin.min(p.x_m);
            xmax = xmax.max(p.x_m);
            ymin = ymin.min(p.y_m);
            ymax = ymax.max(p.y_m);
        }
        let (w, h) = ((xmax - xmin).max(1e-6), (ymax - ymin).max(1e-6));
        // A few segments per cell, and never more cells than ~4 per segment (a long diagonal
        // track would otherwise ask for a huge, mostly empty grid).
        let mean_seg = total_len / m as f64;
        let cell_m = (4.0 * mean_seg)
            .max((w * h / (4.0 * m as f64)).sqrt())
            .max(1e-3);
        let nx = ((w / cell_m).ceil() as usize).max(1);
        let ny = ((h / cell_m).ceil() as usize).max(1);
        let mut grid = Self {
            x0: xmin,
            y0: ymin,
            cell_m,
            nx,
            ny,
            start: Vec::new(),
            segments: Vec::new(),
        };
        // Two passes: count per cell, then fill.
        let mut counts = vec![0u32; nx * ny + 1];
        grid.for_each_cell_of_segments(points, m, |c, _| counts[c + 1] += 1);
        for c in 1..counts.len() {
            counts[c] += counts[c - 1];
        }
        let mut fill = counts.clone();
        let mut segments = vec![0u32; counts[nx * ny] as usize];
        grid.for_each_cell_of_segments(points, m, |c, seg| {
            segments[fill[c] as usize] = seg as u32;
            fill[c] += 1;
        });
        grid.start = counts;
        grid.segments = segments;
        grid
    }

    fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let cx = ((x - self.x0) / self.cell_m).floor();
        let cy = ((y - self.y0) / self.cell_m).floor();
        (
            (cx.max(0.0) as usize).min(self.nx - 1),
            (cy.max(0.0) as usize).min(self.ny - 1),
        )
    }

    fn for_each_cell_of_segments(
        &self,
        points: &[CentrePoint],
        m: usize,
        mut f: impl FnMut(usize, usize),
    ) {
        let n = points.len();
        for seg in 0..m {
            let (a, b) = (&points[seg], &points[(seg + 1) % n]);
            let (c0x, c0y) = self.cell_of(a.x_m.min(b.x_m), a.y_m.min(b.y_m));
            let (c1x, c1y) = self.cell_of(a.x_m.max(b.x_m), a.y_m.max(b.y_m));
            for cy in c0y..=c1y {
                for cx in c0x..=c1x {
                    f(cy * self.nx + cx, seg);
                }
            }
        }
    }

    /// The segment minimising `dist2(segment)` for the query (x, y). Ties: the lowest ring
    /// found first, then the lowest segment index within it.
    pub(super) fn closest(&self, x: f64, y: f64, dist2: impl Fn(usize) -> f64) -> usize {
        let (cx, cy) = self.cell_of(x, y);
        let mut best = (f64::INFINITY, 0usize);
        let max_ring = self.nx.max(self.ny);
        for r in 0..=max_ring {
            let lo_x = cx.saturating_sub(r);
            let hi_x = (cx + r).min(self.nx - 1);
            let lo_y = cy.saturating_sub(r);
            let hi_y = (cy + r).min(self.ny - 1);
            for gy in lo_y..=hi_y {
                let on_edge_y = gy + r == cy || gy == cy + r;
                for gx in lo_x..=hi_x {
                    // Only the ring itself: cells whose Chebyshev distance is exactly r.
                    if !(on_edge_y || gx + r == cx || gx == cx + r) {
                        continue;
                    }
                    let c = gy * self.nx + gx;
                    for &seg in &self.segments[self.start[c] as usize..self.start[c + 1] as usize] {
                        let d2 = dist2(seg as usize);
                        if d2 < best.0 || (d2 == best.0 && (seg as usize) < best.1) {
                            best = (d2, seg as usize);
                        }
                    }
                }
            }
            let bound = r as f64 * self.cell_m;
            if best.0.is_finite() && best.0 <= bound * bound {
                break;
            }
        }
        best.1
    }
}
