//! The paper's Fig. 5: the cost cloud, the interpolant and the local
//! quadratics at given footholds, optionally with the perception window.
//!
//! Symbols: `s` [m] on the x axis, cost [–] on the y axis, footholds `p0`
//! [m], fit half-width `w` [m].
//!
//! Rendering is pure: [`Figure::render`] returns the bytes of an SVG or a PNG
//! and writes nothing. Text uses DejaVu Sans embedded in the binary (from the
//! `dejavu` crate, registered with plotters' `ab_glyph` backend), so no
//! system font is needed. The same figure gives the same bytes.

use super::TerrainError;
use super::local::LocalModelSettings;
use super::map::TerrainMap;
use crate::numbers::Value;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Most cloud points drawn; denser clouds are drawn with an even stride.
const MAX_DRAWN_POINTS: usize = 2500;
/// Samples of the interpolant curve.
const CURVE_SAMPLES: usize = 2000;

pub use crate::plot::ImageFormat;

/// The format from `--out`'s extension, or an error naming it.
pub fn image_format(path: &Path) -> Result<ImageFormat, TerrainError> {
    ImageFormat::from_extension(path).ok_or_else(|| TerrainError::Parse {
        at: "--out".into(),
        message: format!(
            "{} must end in .svg or .png",
            path.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        ),
    })
}

/// A Fig. 5-style plot of a map.
#[derive(Clone, Debug)]
pub struct Figure<'a> {
    /// The map to draw.
    pub map: &'a TerrainMap,
    /// Footholds at which to draw the local quadratics [m].
    pub footholds: &'a [f64],
    /// Local model settings (kind, nominal step, fit fraction).
    pub settings: LocalModelSettings,
    /// Shaded perception window `(lo, hi)` [m], if any.
    pub window: Option<(f64, f64)>,
    /// `s` range drawn [m]; default: the map's range.
    pub range: Option<(f64, f64)>,
    /// Image size [px]. Default 1200 × 600.
    pub size: (u32, u32),
    /// Title line.
    pub title: String,
    /// The ground's height profile, drawn in a panel below the cost (its
    /// footholds marked on it), if any.
    pub heights: Option<&'a super::Heights>,
}

impl<'a> Figure<'a> {
    /// A figure with default size, no window and the whole map.
    pub fn new(map: &'a TerrainMap, footholds: &'a [f64], settings: LocalModelSettings) -> Self {
        Figure {
            map,
            footholds,
            settings,
            window: None,
            range: None,
            size: (1200, 600),
            title: "Terrain cost".into(),
            heights: None,
        }
    }

    /// Render to the bytes of the given format.
    pub fn render(&self, format: ImageFormat) -> Result<Vec<u8>, TerrainError> {
        let (w, h) = self.size;
        if !(100..=8000).contains(&w) || !(100..=8000).contains(&h) {
            return Err(TerrainError::param(
                "size",
                w.max(h) as f64,
                "each side must be 100..=8000 px",
            ));
        }
        crate::plot::render(self, format, self.size)
            .map_err(|message| TerrainError::Plot { message })
    }
}

/// `st`, `nd`, `rd` or `th` after `n` (2nd, 11th, 23rd).
fn ordinal_suffix(n: usize) -> &'static str {
    match (n % 10, n % 100) {
        (_, 11..=13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    }
}

/// Can an axis span `[a, b]`: finite, `a < b`, and wider than 1e-9 of its
/// ends (so that tick positions differ in `f64`).
fn drawable(a: f64, b: f64) -> bool {
    let width = b - a;
    width.is_finite() && width > 1e-9 * a.abs().max(b.abs())
}

impl crate::plot::Draw for Figure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let (x0, x1) = match self.range {
            Some((a, b)) if a.is_finite() && b.is_finite() && b > a => (a, b),
            Some((a, b)) => {
                return Err(format!(
                    "range [{}, {}] is empty or not finite",
                    Value(a),
                    Value(b)
                ));
            }
            None => {
                let (a, b) = self.map.range();
                if b > a { (a, b) } else { (a - 0.5, b + 0.5) }
            }
        };
        // A span that overflows, or is below the resolution of its ends,
        // has no ticks to draw (plotters would search for them for ever).
        if !drawable(x0, x1) {
            return Err(format!(
                "s range [{}, {}] m cannot be drawn: its width must be finite and above 1e-9 of its ends",
                Value(x0),
                Value(x1)
            ));
        }
        let (s, c) = self.map.points_in(x0, x1);
        let stride = s.len().div_ceil(MAX_DRAWN_POINTS).max(1);
        let curve: Vec<(f64, f64)> = (0..=CURVE_SAMPLES)
            .map(|k| {
                let x = x0 + (x1 - x0) * k as f64 / CURVE_SAMPLES as f64;
                (x, self.map.cost(x))
            })
            .collect();
        let mut y_lo = curve.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let mut y_hi = curve.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        for &ci in c {
            y_lo = y_lo.min(ci);
            y_hi = y_hi.max(ci);
        }
        y_lo = y_lo.min(0.0);
        // Head room above the data for the legend.
        let pad = ((y_hi - y_lo) * 0.08).max(0.05);
        let (y0, y1) = (y_lo - pad * 0.25, y_hi + 4.0 * pad);
        if !drawable(y0, y1) {
            return Err(format!(
                "costs in [{}, {}] cannot be drawn: their span must be finite and above 1e-9 of its ends",
                Value(y_lo),
                Value(y_hi)
            ));
        }

        let (upper, lower) = match self.heights {
            Some(_) => {
                let (a, b) = root.split_vertically((root.dim_in_pixel().1 as f64 * 0.6) as u32);
                (a, Some(b))
            }
            None => (root.clone(), None),
        };
        if let (Some(h), Some(area)) = (self.heights, &lower) {
            self.draw_heights(h, area, (x0, x1))?;
        }
        let title_style = ("sans-serif", 22).into_font();
        let mut chart = ChartBuilder::on(&upper)
            .caption(&self.title, title_style)
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("s: ground distance along the slope [m]")
            .y_desc("terrain cost c")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;

        if let Some((lo, hi)) = self.window {
            let (lo, hi) = (lo.max(x0), hi.min(x1));
            if hi > lo {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(lo, y0), (hi, y1)],
                        RGBColor(120, 200, 120).mix(0.15).filled(),
                    )))
                    .map_err(e)?
                    .label("perception window")
                    .legend(|(x, y)| {
                        Rectangle::new(
                            [(x, y - 5), (x + 18, y + 5)],
                            RGBColor(120, 200, 120).mix(0.4).filled(),
                        )
                    });
            }
        }

        let cloud_label = if stride > 1 {
            format!(
                "cost cloud (every {stride}{} of {} points)",
                ordinal_suffix(stride),
                s.len()
            )
        } else {
            format!("cost cloud ({} points)", s.len())
        };
        let grey = RGBColor(110, 110, 110);
        chart
            .draw_series(
                s.iter()
                    .zip(c)
                    .step_by(stride)
                    .map(|(&x, &y)| Circle::new((x, y), 2, grey.filled())),
            )
            .map_err(e)?
            .label(cloud_label)
            .legend(move |(x, y)| Circle::new((x + 9, y), 3, grey.filled()));

        let blue = RGBColor(31, 90, 180);
        chart
            .draw_series(LineSeries::new(curve, blue.stroke_width(2)))
            .map_err(e)?
            .label("interpolant c(s)")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], blue.stroke_width(2))
            });

        let red = RGBColor(205, 40, 40);
        let w = self.settings.half_width();
        let kind = match self.settings.model {
            super::LocalModelKind::PaperEq14 { psi } => format!("eq. 14, psi = {psi}"),
            super::LocalModelKind::ClampedLeastSquares => "clamped least squares".into(),
            super::LocalModelKind::ClampedExpansion => "clamped expansion".into(),
        };
        let mut labelled = false;
        for &p0 in self.footholds {
            let q = self
                .map
                .local_model(p0, &self.settings)
                .map_err(|err| err.to_string())?;
            // Thin over ±2.5 w, thick over the fit window ±w; clipped to the
            // plot's y range.
            for (span, width) in [(2.5 * w, 1), (w, 3)] {
                let pts: Vec<(f64, f64)> = (0..=120)
                    .map(|k| {
                        let x = p0 - span + 2.0 * span * k as f64 / 120.0;
                        (x, q.eval(x))
                    })
                    .filter(|&(x, y)| x >= x0 && x <= x1 && y >= y0 && y <= y1)
                    .collect();
                let series = chart
                    .draw_series(LineSeries::new(pts, red.stroke_width(width)))
                    .map_err(e)?;
                if !labelled && width == 3 {
                    labelled = true;
                    series
                        .label(format!("local quadratic ({kind}), fit window ±{w:.3} m"))
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], red.stroke_width(3))
                        });
                }
            }
            let y = q.value;
            if p0 >= x0 && p0 <= x1 && y >= y0 && y <= y1 {
                chart
                    .draw_series(std::iter::once(TriangleMarker::new(
                        (p0, y),
                        6,
                        red.filled(),
                    )))
                    .map_err(e)?;
            }
        }

        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        Ok(())
    }
}

impl Figure<'_> {
    /// The height profile `h(s)` [cm] over `[x0, x1]`, the footholds on it.
    fn draw_heights<DB: DrawingBackend>(
        &self,
        heights: &super::Heights,
        area: &DrawingArea<DB, Shift>,
        (x0, x1): (f64, f64),
    ) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        let curve: Vec<(f64, f64)> = (0..=CURVE_SAMPLES)
            .map(|k| {
                let x = x0 + (x1 - x0) * k as f64 / CURVE_SAMPLES as f64;
                (x, 100.0 * heights.height(x))
            })
            .collect();
        let lo = curve.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let hi = curve.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let pad = ((hi - lo) * 0.1).max(0.2);
        let (y0, y1) = (lo - pad, hi + 3.0 * pad);
        if !drawable(y0, y1) {
            return Err(format!(
                "heights in [{}, {}] cm cannot be drawn",
                Value(lo),
                Value(hi)
            ));
        }
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc("s: ground distance along the slope [m]")
            .y_desc("height h [cm]")
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(e)?;
        let brown = RGBColor(120, 80, 40);
        chart
            .draw_series(LineSeries::new(curve, brown.stroke_width(2)))
            .map_err(e)?
            .label(format!(
                "ground height h(s) ({} points), normal to the ramp",
                heights.len()
            ))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], brown.stroke_width(2))
            });
        let red = RGBColor(205, 40, 40);
        chart
            .draw_series(
                self.footholds
                    .iter()
                    .filter(|&&p| p >= x0 && p <= x1)
                    .map(|&p| TriangleMarker::new((p, 100.0 * heights.height(p)), 6, red.filled())),
            )
            .map_err(e)?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(e)?;
        Ok(())
    }
}
