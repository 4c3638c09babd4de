//! A small line-chart helper on `plotters`: title, axis labels with units,
//! legend, several series; written as PNG and SVG.
//!
//! PNG text is rendered with the DejaVu Sans font vendored in
//! `assets/fonts/` and compiled into the binary (plotters' `ab_glyph`
//! backend), so figures come out the same on a machine without system fonts.
//!
//! ```no_run
//! use conicity::plot::{LineChart, Series};
//! let chart = LineChart::new("Rolling radius difference", "y (mm)", "Δr (mm)")
//!     .with_series(Series::line("S1002/60E1 1:40", vec![(0.0, 0.0), (5.0, 3.7)]));
//! chart.write(std::path::Path::new("docs/figures/geometry/delta_r"))?;
//! # Ok::<(), conicity::error::ToolError>(())
//! ```

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Result, ToolError};

/// The vendored font, registered as plotters' "sans-serif".
static DEJAVU_SANS: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

fn register_font() -> std::result::Result<(), String> {
    static REGISTERED: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font("sans-serif", FontStyle::Normal, DEJAVU_SANS)
                .map_err(|_| "the vendored DejaVuSans.ttf is not a valid font".to_owned())
        })
        .clone()
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeriesStyle {
    /// A solid line.
    Line,
    /// A dashed line.
    Dashed,
    /// Markers only, no line.
    Markers,
    /// Separate straight segments between consecutive pairs of points
    /// (points 0–1, 2–3, …), e.g. contact-point pairs.
    Segments,
}

/// One series of (x, y) points with its legend entry.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// The points; non-finite values are skipped.
    pub points: Vec<(f64, f64)>,
    /// How to draw it.
    pub style: SeriesStyle,
    /// Colour index into the palette (`None`: the series' position).
    pub colour: Option<usize>,
}

impl Series {
    /// A solid line.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            name: name.into(),
            points,
            style: SeriesStyle::Line,
            colour: None,
        }
    }

    /// A dashed line.
    pub fn dashed(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            style: SeriesStyle::Dashed,
            ..Series::line(name, points)
        }
    }

    /// Markers only.
    pub fn markers(name: impl Into<String>, points: Vec<(f64, f64)>) -> Series {
        Series {
            style: SeriesStyle::Markers,
            ..Series::line(name, points)
        }
    }

    /// Separate segments from pairs of points.
    pub fn segments(name: impl Into<String>, pairs: Vec<((f64, f64), (f64, f64))>) -> Series {
        Series {
            style: SeriesStyle::Segments,
            ..Series::line(name, pairs.into_iter().flat_map(|(a, b)| [a, b]).collect())
        }
    }

    /// The same series drawn in palette colour `index`.
    pub fn with_colour(mut self, index: usize) -> Series {
        self.colour = Some(index);
        self
    }
}

/// Where the legend goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LegendPosition {
    /// Top left corner of the plot area.
    UpperLeft,
    /// Top edge, centred.
    UpperMiddle,
    /// Top right corner.
    UpperRight,
    /// Bottom left corner.
    LowerLeft,
    /// Bottom right corner.
    LowerRight,
}

/// A line chart: title, axis labels (put the unit in them: `"y (mm)"`), a
/// legend and any number of series.
#[derive(Clone, Debug, PartialEq)]
pub struct LineChart {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis, with unit.
    pub x_label: String,
    /// Label of the y axis, with unit.
    pub y_label: String,
    /// The series, drawn in order.
    pub series: Vec<Series>,
    /// Fixed x range; `None` fits the data.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; `None` fits the data.
    pub y_range: Option<(f64, f64)>,
    /// Logarithmic x axis (positive values only).
    pub log_x: bool,
    /// Logarithmic y axis (positive values only).
    pub log_y: bool,
    /// Legend placement.
    pub legend: LegendPosition,
    /// Image size in pixels (width, height).
    pub size: (u32, u32),
}

/// Colour-blind-friendly palette (Okabe & Ito, 2008), then grey.
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(128, 128, 128),
];

impl LineChart {
    /// An empty chart with a title and axis labels.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> LineChart {
        LineChart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            x_range: None,
            y_range: None,
            log_x: false,
            log_y: false,
            legend: LegendPosition::UpperLeft,
            size: (1100, 650),
        }
    }

    /// Adds a series.
    pub fn with_series(mut self, series: Series) -> LineChart {
        self.series.push(series);
        self
    }

    /// Fixes the x range.
    pub fn with_x_range(mut self, lo: f64, hi: f64) -> LineChart {
        self.x_range = Some((lo, hi));
        self
    }

    /// Fixes the y range.
    pub fn with_y_range(mut self, lo: f64, hi: f64) -> LineChart {
        self.y_range = Some((lo, hi));
        self
    }

    /// Places the legend.
    pub fn with_legend(mut self, position: LegendPosition) -> LineChart {
        self.legend = position;
        self
    }

    /// Writes `<stem>.png` and `<stem>.svg`; returns both paths.
    pub fn write(&self, stem: &Path) -> Result<[PathBuf; 2]> {
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        register_font().map_err(|message| ToolError::Plot {
            path: png.clone(),
            message,
        })?;
        self.draw(BitMapBackend::new(&png, self.size).into_drawing_area())
            .map_err(|message| ToolError::Plot {
                path: png.clone(),
                message,
            })?;
        self.draw(SVGBackend::new(&svg, self.size).into_drawing_area())
            .map_err(|message| ToolError::Plot {
                path: svg.clone(),
                message,
            })?;
        Ok([png, svg])
    }

    fn data_range(&self, axis: impl Fn(&(f64, f64)) -> f64, log: bool) -> (f64, f64) {
        let (lo, hi) = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .map(axis)
            .filter(|v| v.is_finite() && (!log || *v > 0.0))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        if !lo.is_finite() {
            return if log { (0.1, 10.0) } else { (0.0, 1.0) };
        }
        if log {
            (lo / 1.3, hi * 1.3)
        } else if hi - lo < 1e-12 * lo.abs().max(1.0) {
            (lo - 1.0, hi + 1.0)
        } else {
            let pad = 0.04 * (hi - lo);
            (lo - pad, hi + pad)
        }
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
        let err = |e: &dyn std::fmt::Display| e.to_string();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let (x0, x1) = self
            .x_range
            .unwrap_or_else(|| self.data_range(|p| p.0, self.log_x));
        let (y0, y1) = self
            .y_range
            .unwrap_or_else(|| self.data_range(|p| p.1, self.log_y));
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(&self.title, ("sans-serif", 24))
            .margin(18)
            .x_label_area_size(55)
            .y_label_area_size(85);
        macro_rules! body {
            ($chart:expr) => {{
                let mut chart = $chart.map_err(|e| err(&e))?;
                chart
                    .configure_mesh()
                    .x_desc(self.x_label.as_str())
                    .y_desc(self.y_label.as_str())
                    .label_style(("sans-serif", 16))
                    .axis_desc_style(("sans-serif", 18))
                    .light_line_style(RGBColor(235, 235, 235))
                    .bold_line_style(RGBColor(205, 205, 205))
                    .draw()
                    .map_err(|e| err(&e))?;
                for (i, s) in self.series.iter().enumerate() {
                    let colour = PALETTE[s.colour.unwrap_or(i) % PALETTE.len()];
                    let style = ShapeStyle::from(&colour).stroke_width(2);
                    let points: Vec<(f64, f64)> = s
                        .points
                        .iter()
                        .copied()
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .filter(|(x, y)| (!self.log_x || *x > 0.0) && (!self.log_y || *y > 0.0))
                        .collect();
                    // Lines are clipped to the plotted rectangle (plotters
                    // would pin points outside it to the frame, which draws
                    // a false plateau along the edge). Clipping and dashing
                    // happen in the displayed (possibly logarithmic)
                    // coordinates, where the drawn segments are straight.
                    let (lx, ly) = (self.log_x, self.log_y);
                    let view = |(x, y): (f64, f64)| {
                        (
                            if lx { x.log10() } else { x },
                            if ly { y.log10() } else { y },
                        )
                    };
                    let data = |(x, y): (f64, f64)| {
                        (
                            if lx { 10f64.powf(x) } else { x },
                            if ly { 10f64.powf(y) } else { y },
                        )
                    };
                    let frame = (
                        (view((x0, y0)).0, view((x1, y1)).0),
                        (view((x0, y0)).1, view((x1, y1)).1),
                    );
                    let viewed: Vec<(f64, f64)> = points.iter().copied().map(view).collect();
                    let back = |run: Vec<(f64, f64)>| run.into_iter().map(data).collect::<Vec<_>>();
                    let anno = match s.style {
                        SeriesStyle::Line => chart.draw_series(
                            clip_polyline(&viewed, frame)
                                .into_iter()
                                .map(|run| PathElement::new(back(run), style)),
                        ),
                        SeriesStyle::Dashed => chart.draw_series(
                            clip_polyline(&viewed, frame)
                                .into_iter()
                                .flat_map(|run| dashes(&run, frame, 0.012, 0.008))
                                .map(|dash| PathElement::new(back(dash), style)),
                        ),
                        SeriesStyle::Markers => chart.draw_series(
                            points
                                .into_iter()
                                .filter(|&(x, y)| x >= x0 && x <= x1 && y >= y0 && y <= y1)
                                .map(|p| Circle::new(p, 3, colour.filled())),
                        ),
                        SeriesStyle::Segments => chart.draw_series(
                            viewed
                                .chunks_exact(2)
                                .flat_map(|pair| clip_polyline(pair, frame))
                                .map(|run| PathElement::new(back(run), style.stroke_width(1))),
                        ),
                    }
                    .map_err(|e| err(&e))?;
                    let legend_style = s.style;
                    // A series without a name (e.g. the second edge of a
                    // band) has no legend entry.
                    if s.name.is_empty() {
                        continue;
                    }
                    anno.label(s.name.as_str()).legend(move |(x, y)| {
                        // One element type for every style: two dashes and a
                        // marker, the unused parts transparent.
                        let line = ShapeStyle::from(&colour).stroke_width(2);
                        let none = ShapeStyle::from(&TRANSPARENT);
                        let (head, head_style, marker) = match legend_style {
                            SeriesStyle::Line | SeriesStyle::Segments => {
                                (vec![(0, 0), (22, 0)], line, none)
                            }
                            SeriesStyle::Dashed => (vec![(0, 0), (8, 0)], line, none),
                            SeriesStyle::Markers => (vec![(0, 0), (22, 0)], none, colour.filled()),
                        };
                        let tail = match legend_style {
                            SeriesStyle::Dashed => (vec![(14, 0), (22, 0)], line),
                            _ => (vec![(0, 0), (0, 0)], none),
                        };
                        EmptyElement::at((x, y))
                            + PathElement::new(head, head_style)
                            + PathElement::new(tail.0, tail.1)
                            + Circle::new((11, 0), 4, marker)
                    });
                }
                let position = match self.legend {
                    LegendPosition::UpperLeft => SeriesLabelPosition::UpperLeft,
                    LegendPosition::UpperMiddle => SeriesLabelPosition::UpperMiddle,
                    LegendPosition::UpperRight => SeriesLabelPosition::UpperRight,
                    LegendPosition::LowerLeft => SeriesLabelPosition::LowerLeft,
                    LegendPosition::LowerRight => SeriesLabelPosition::LowerRight,
                };
                chart
                    .configure_series_labels()
                    .position(position)
                    .label_font(("sans-serif", 16))
                    .background_style(WHITE.mix(0.85))
                    .border_style(RGBColor(160, 160, 160))
                    .draw()
                    .map_err(|e| err(&e))?;
            }};
        }
        match (self.log_x, self.log_y) {
            (false, false) => body!(builder.build_cartesian_2d(x0..x1, y0..y1)),
            (true, false) => body!(builder.build_cartesian_2d((x0..x1).log_scale(), y0..y1)),
            (false, true) => body!(builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale())),
            (true, true) => {
                body!(builder.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale()))
            }
        }
        root.present().map_err(|e| err(&e))?;
        Ok(())
    }
}

/// Clips a polyline to the rectangle `((x0, x1), (y0, y1))`: the visible
/// runs, each with the crossing points on the frame added (Liang–Barsky per
/// segment).
fn clip_polyline(
    points: &[(f64, f64)],
    ((x0, x1), (y0, y1)): ((f64, f64), (f64, f64)),
) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for w in points.windows(2) {
        let ((ax, ay), (bx, by)) = (w[0], w[1]);
        let (dx, dy) = (bx - ax, by - ay);
        let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
        let mut visible = true;
        for (p, q) in [(-dx, ax - x0), (dx, x1 - ax), (-dy, ay - y0), (dy, y1 - ay)] {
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
            if current.len() > 1 {
                runs.push(std::mem::take(&mut current));
            }
            current.clear();
            continue;
        }
        let start = (ax + t0 * dx, ay + t0 * dy);
        let end = (ax + t1 * dx, ay + t1 * dy);
        if current.last() != Some(&start) {
            if current.len() > 1 {
                runs.push(std::mem::take(&mut current));
            }
            current = vec![start];
        }
        current.push(end);
        if t1 < 1.0 {
            runs.push(std::mem::take(&mut current));
        }
    }
    if current.len() > 1 {
        runs.push(current);
    }
    runs
}

/// Cuts a polyline into dashes of `on` and gaps of `off`, both fractions of
/// the frame diagonal measured in frame-relative coordinates (so the dash
/// length does not depend on the data's units).
fn dashes(
    run: &[(f64, f64)],
    ((x0, x1), (y0, y1)): ((f64, f64), (f64, f64)),
    on: f64,
    off: f64,
) -> Vec<Vec<(f64, f64)>> {
    let (sx, sy) = (
        (x1 - x0).abs().max(f64::MIN_POSITIVE),
        (y1 - y0).abs().max(f64::MIN_POSITIVE),
    );
    let mut out = Vec::new();
    let mut dash: Vec<(f64, f64)> = vec![run[0]];
    let (mut drawing, mut left) = (true, on);
    for w in run.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (((b.0 - a.0) / sx).powi(2) + ((b.1 - a.1) / sy).powi(2)).sqrt();
        let mut t = 0.0;
        while len > 0.0 && (1.0 - t) * len > left {
            t += left / len;
            let p = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            if drawing {
                dash.push(p);
                out.push(std::mem::take(&mut dash));
            } else {
                dash = vec![p];
            }
            drawing = !drawing;
            left = if drawing { on } else { off };
        }
        left -= (1.0 - t) * len;
        if drawing {
            dash.push(b);
        }
    }
    if drawing && dash.len() > 1 {
        out.push(dash);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_png_and_svg_with_text() {
        let dir = std::env::temp_dir().join(format!("conicity-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let chart = LineChart::new("Test chart", "x (mm)", "y (mm)")
            .with_series(Series::line("line", vec![(0.0, 0.0), (1.0, 1.0)]))
            .with_series(Series::dashed("dashed", vec![(0.0, 1.0), (1.0, 0.0)]))
            .with_series(Series::markers("markers", vec![(0.5, 0.5)]));
        let [png, svg] = chart.write(&dir.join("chart")).unwrap();
        let png_bytes = std::fs::read(&png).unwrap();
        assert_eq!(&png_bytes[..8], b"\x89PNG\r\n\x1a\n");
        let svg_text = std::fs::read_to_string(&svg).unwrap();
        assert!(svg_text.contains("Test chart") && svg_text.contains("x (mm)"));
        assert!(svg_text.contains("dashed"));
        // Logarithmic axes with a fixed range that cuts the data.
        let mut log = LineChart::new("Log chart", "f (Hz)", "PSD (m²/Hz)")
            .with_series(Series::dashed(
                "psd",
                (1..200)
                    .map(|i| (i as f64 * 0.1, 1.0 / (i as f64).powi(2)))
                    .collect(),
            ))
            .with_x_range(0.5, 10.0);
        log.log_x = true;
        log.log_y = true;
        let [png, _] = log.write(&dir.join("log")).unwrap();
        assert!(std::fs::metadata(png).unwrap().len() > 1000);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn lines_are_clipped_at_the_frame() {
        // y = 2x through the frame [0, 1] × [0, 1]: visible from (0, 0) to (0.5, 1).
        let runs = clip_polyline(
            &[(-1.0, -2.0), (1.0, 2.0), (2.0, 4.0)],
            ((0.0, 1.0), (0.0, 1.0)),
        );
        assert_eq!(runs, vec![vec![(0.0, 0.0), (0.5, 1.0)]]);
        // Leaving and re-entering gives two runs.
        let runs = clip_polyline(
            &[(0.1, 0.5), (0.5, 2.0), (0.9, 0.5)],
            ((0.0, 1.0), (0.0, 1.0)),
        );
        assert_eq!(runs.len(), 2);
        // Dashes alternate along a horizontal line of frame length 1.
        let d = dashes(
            &[(0.0, 0.5), (1.0, 0.5)],
            ((0.0, 1.0), (0.0, 1.0)),
            0.25,
            0.25,
        );
        assert_eq!(d.len(), 2);
        assert!((d[1][0].0 - 0.5).abs() < 1e-12 && (d[1][1].0 - 0.75).abs() < 1e-12);
    }

    #[test]
    fn unwritable_path_is_a_plot_error_naming_it() {
        let chart = LineChart::new("t", "x", "y")
            .with_series(Series::line("a", vec![(0.0, 0.0), (1.0, 1.0)]));
        let err = chart
            .write(Path::new("/nonexistent-dir/chart"))
            .unwrap_err();
        assert!(matches!(err, ToolError::Plot { .. }), "{err}");
        assert!(err.to_string().contains("/nonexistent-dir/chart"), "{err}");
    }
}
