//! Figures as bytes: SVG or PNG from anything that can draw itself on a
//! plotters drawing area, with DejaVu Sans embedded in the binary (the
//! `dejavu` crate registered with plotters' `ab_glyph` backend) so no system
//! font is needed. Rendering is pure and deterministic: the same figure gives
//! the same bytes. Also a plain multi-series line chart for the paper's plots.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Output format of a figure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// Scalable vector graphics.
    Svg,
    /// 8-bit RGB PNG.
    Png,
}

impl ImageFormat {
    /// From the file extension (`.svg` or `.png`, any case).
    pub fn from_extension(path: &Path) -> Option<ImageFormat> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref()
        {
            Some("svg") => Some(ImageFormat::Svg),
            Some("png") => Some(ImageFormat::Png),
            _ => None,
        }
    }
}

/// Something that draws itself on a plotters area.
pub trait Draw {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Register DejaVu Sans as plotters' "sans-serif" once per process.
pub fn register_font() -> Result<(), String> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .is_ok()
    });
    ok.then_some(())
        .ok_or_else(|| "the embedded DejaVu Sans font could not be loaded".to_string())
}

/// Render `figure` at `size` [px] in `format`.
pub fn render(
    figure: &impl Draw,
    format: ImageFormat,
    size: (u32, u32),
) -> Result<Vec<u8>, String> {
    register_font()?;
    let (w, h) = size;
    match format {
        ImageFormat::Svg => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
                figure.draw(&root)?;
                root.present().map_err(|e| e.to_string())?;
            }
            Ok(svg.into_bytes())
        }
        ImageFormat::Png => {
            let mut rgb = vec![0u8; w as usize * h as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                figure.draw(&root)?;
                root.present().map_err(|e| e.to_string())?;
            }
            let mut out = Vec::new();
            let mut enc = png::Encoder::new(&mut out, w, h);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut writer = enc.write_header().map_err(|e| e.to_string())?;
            writer.write_image_data(&rgb).map_err(|e| e.to_string())?;
            writer.finish().map_err(|e| e.to_string())?;
            Ok(out)
        }
    }
}

/// One named series of a [`LineChart`].
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Draw markers at the points.
    pub markers: bool,
    /// Join the points with a line.
    pub line: bool,
}

/// A plain line chart: title, axis labels, several series.
#[derive(Clone, Debug, PartialEq)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Use a log10 y axis (for errors and timings).
    pub log_y: bool,
}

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

impl LineChart {
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let pts = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &(x, y) in pts {
            let y = if self.log_y { y.max(1e-300).log10() } else { y };
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
        if !x0.is_finite() {
            return ((0.0, 1.0), (0.0, 1.0));
        }
        let pad = |a: f64, b: f64| {
            if b - a < 1e-12 {
                (a - 0.5, b + 0.5)
            } else {
                (a - 0.05 * (b - a), b + 0.05 * (b - a))
            }
        };
        (pad(x0, x1), pad(y0, y1))
    }
}

/// Where a chart's legend goes: the corner of the plot area whose
/// legend-sized box covers the fewest data (points and the lines between
/// them), and how far the top of the y range must rise so that the box is
/// free of data when every corner holds some.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegendPlacement {
    /// `(right, upper)`: the corner.
    pub corner: (bool, bool),
    /// The new top of the y range (the old one when no room was needed).
    pub y_top: f64,
}

/// The legend's placement for `series` drawn over `x` × `y` (axis units)
/// in a plot area of `plot_px` pixels, the legend being `legend_px` pixels.
pub fn legend_placement(
    series: &[Vec<(f64, f64)>],
    x: (f64, f64),
    y: (f64, f64),
    plot_px: (f64, f64),
    legend_px: (f64, f64),
) -> LegendPlacement {
    let fw = (legend_px.0 / plot_px.0).min(1.0);
    let fh = (legend_px.1 / plot_px.1).min(1.0);
    // Points in the unit square, with each segment sampled finely.
    let mut unit: Vec<(f64, f64)> = Vec::new();
    for pts in series {
        let u: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .map(|&(a, b)| ((a - x.0) / (x.1 - x.0), (b - y.0) / (y.1 - y.0)))
            .collect();
        unit.extend(u.iter().copied());
        for w in u.windows(2) {
            for k in 1..24 {
                let t = k as f64 / 24.0;
                unit.push((
                    w[0].0 + t * (w[1].0 - w[0].0),
                    w[0].1 + t * (w[1].1 - w[0].1),
                ));
            }
        }
    }
    let hits = |(right, upper): (bool, bool), top: f64| {
        let (x0, x1) = if right { (1.0 - fw, 1.0) } else { (0.0, fw) };
        let (y0, y1) = if upper { (top - fh, top) } else { (0.0, fh) };
        unit.iter()
            .filter(|p| p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1)
            .count()
    };
    let corners = [(true, true), (false, true), (true, false), (false, false)];
    let best = corners
        .iter()
        .copied()
        .min_by_key(|&c| hits(c, 1.0))
        .unwrap_or((true, true));
    if hits(best, 1.0) == 0 {
        return LegendPlacement {
            corner: best,
            y_top: y.1,
        };
    }
    // Room above the data: the highest datum in the legend's columns must
    // lie below the box, with a small gap.
    let right = best.0;
    let (x0, x1) = if right { (1.0 - fw, 1.0) } else { (0.0, fw) };
    let high = unit
        .iter()
        .filter(|p| p.0 >= x0 && p.0 <= x1)
        .map(|p| p.1)
        .fold(0.0, f64::max);
    // In the new range [y0, y0 + s (y1 - y0)] the old unit height `high`
    // becomes high / s; we need high / s <= 1 - fh - gap.
    let room = (1.0 - fh - 0.03).max(0.2);
    let scale = (high / room).max(1.0);
    LegendPlacement {
        corner: (right, true),
        y_top: y.0 + scale * (y.1 - y.0),
    }
}

/// Marker shape of the `k`-th series with markers: filled circle, hollow
/// circle, filled triangle, cross, again, with radius shrinking
/// from 8 px so that markers at the same point stay visible inside each other.
fn marker_size(k: usize) -> i32 {
    [8, 6, 5, 4, 3][k.min(4)]
}

impl Draw for LineChart {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let ((x0, x1), (y0, y1)) = self.ranges();
        let log_y = self.log_y;
        let y_fmt = move |v: &f64| {
            if log_y {
                format!("1e{v:.0}")
            } else {
                format!("{v:.3}")
            }
        };
        let map_y = |y: f64| if log_y { y.max(1e-300).log10() } else { y };
        let mapped: Vec<Vec<(f64, f64)>> = self
            .series
            .iter()
            .map(|s| s.points.iter().map(|&(x, y)| (x, map_y(y))).collect())
            .collect();
        // The legend: in the emptiest corner, or above the data.
        let (pw, ph) = root.dim_in_pixel();
        let chars = self
            .series
            .iter()
            .map(|s| s.name.chars().count())
            .max()
            .unwrap_or(0);
        let legend_px = (
            chars as f64 * 7.6 + 50.0,
            self.series.len() as f64 * 19.0 + 16.0,
        );
        let plot_px = (
            (pw as f64 - 2.0 * 14.0 - 70.0).max(1.0),
            (ph as f64 - 2.0 * 14.0 - 44.0 - 34.0).max(1.0),
        );
        let place = legend_placement(&mapped, (x0, x1), (y0, y1), plot_px, legend_px);
        let y1 = place.y_top;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, ("sans-serif", 22))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .y_label_formatter(&y_fmt)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        // Lines drawn earlier are wider, so a curve that a later one covers
        // still shows as a band around it.
        let n_lines = self.series.iter().filter(|s| s.line).count();
        let (mut line_rank, mut marker_rank) = (0usize, 0usize);
        for (i, (s, pts)) in self.series.iter().zip(&mapped).enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            if s.line {
                let width = 2 + 3 * (n_lines - 1 - line_rank).min(2) as u32;
                line_rank += 1;
                chart
                    .draw_series(LineSeries::new(pts.clone(), color.stroke_width(width)))
                    .map_err(e)?;
            }
            let k = marker_rank;
            if s.markers {
                marker_rank += 1;
                let r = marker_size(k);
                let it = pts.iter().copied();
                match k % 4 {
                    0 => chart.draw_series(it.map(|p| Circle::new(p, r, color.filled()))),
                    1 => chart.draw_series(it.map(|p| Circle::new(p, r, color.stroke_width(2)))),
                    2 => chart.draw_series(it.map(|p| TriangleMarker::new(p, r, color.filled()))),
                    _ => chart.draw_series(it.map(|p| Cross::new(p, r, color.stroke_width(2)))),
                }
                .map_err(e)?;
            }
            // The legend entry: an invisible series carrying the label.
            let (line, markers) = (s.line, s.markers);
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(e)?
                .label(s.name.clone())
                .legend(move |(x, y)| {
                    let r = marker_size(k);
                    // Child coordinates are relative to (x, y).
                    let path = if line {
                        vec![(0, 0), (20, 0)]
                    } else {
                        Vec::new()
                    };
                    // One element of each shape, the unused ones invisible.
                    let none: ShapeStyle = TRANSPARENT.into();
                    let shape = if markers { Some(k % 4) } else { None };
                    let pick = |want: usize, style: ShapeStyle| {
                        if shape == Some(want) { style } else { none }
                    };
                    let circle = match shape {
                        Some(0) => color.filled(),
                        Some(1) => color.stroke_width(2),
                        _ => none,
                    };
                    EmptyElement::at((x, y))
                        + PathElement::new(path, color.stroke_width(2))
                        + Circle::new((10, 0), r, circle)
                        + TriangleMarker::new((10, 0), r, pick(2, color.filled()))
                        + Cross::new((10, 0), r, pick(3, color.stroke_width(2)))
                });
        }
        let position = match place.corner {
            (true, true) => SeriesLabelPosition::UpperRight,
            (false, true) => SeriesLabelPosition::UpperLeft,
            (true, false) => SeriesLabelPosition::LowerRight,
            (false, false) => SeriesLabelPosition::LowerLeft,
        };
        chart
            .configure_series_labels()
            .position(position)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inside(p: LegendPlacement, pts: &[(f64, f64)], fw: f64, fh: f64, y: (f64, f64)) -> usize {
        let (x0, x1) = if p.corner.0 {
            (1.0 - fw, 1.0)
        } else {
            (0.0, fw)
        };
        let span = p.y_top - y.0;
        let (y0, y1) = if p.corner.1 {
            (1.0 - fh, 1.0)
        } else {
            (0.0, fh)
        };
        pts.iter()
            .filter(|&&(a, b)| {
                let (u, v) = (a, (b - y.0) / span);
                u >= x0 && u <= x1 && v >= y0 && v <= y1
            })
            .count()
    }

    #[test]
    fn legend_goes_to_an_empty_corner() {
        // Data high on the right (as Fig. 8c's): the legend must not go there.
        let line: Vec<(f64, f64)> = (0..=10)
            .map(|i| (i as f64 / 10.0, i as f64 / 10.0))
            .collect();
        let p = legend_placement(
            std::slice::from_ref(&line),
            (0.0, 1.0),
            (0.0, 1.0),
            (800.0, 400.0),
            (240.0, 60.0),
        );
        assert_eq!(p.corner, (false, true), "upper left is the empty corner");
        assert_eq!(p.y_top, 1.0);
        assert_eq!(inside(p, &line, 0.3, 0.15, (0.0, 1.0)), 0);
    }

    #[test]
    fn legend_gets_room_above_data_that_fill_every_corner() {
        // A zigzag over the whole area: no corner is free, the range grows.
        let pts: Vec<(f64, f64)> = (0..=40)
            .map(|i| (i as f64 / 40.0, if i % 2 == 0 { 0.0 } else { 1.0 }))
            .collect();
        let fh = 60.0 / 400.0;
        let p = legend_placement(
            std::slice::from_ref(&pts),
            (0.0, 1.0),
            (0.0, 1.0),
            (800.0, 400.0),
            (240.0, 60.0),
        );
        assert!(p.corner.1 && p.y_top > 1.0, "{p:?}");
        // every point (and segment) now lies below the legend's box
        assert!(pts.iter().all(|&(_, y)| y / p.y_top < 1.0 - fh), "{p:?}");
    }
}
