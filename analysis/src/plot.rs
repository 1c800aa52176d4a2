//! PNG figures: several line-chart panels stacked in a grid, each with a title, axis labels
//! (with units) and a legend.
//!
//! Text is drawn with plotters' `ttf` backend (font-kit + fontconfig/freetype, the system's
//! `sans-serif` face; Debian's `fonts-dejavu-core` provides one).
//!
//! # Examples
//!
//! ```no_run
//! use arm_analysis::plot::{plot_panels, Panel, Series};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let t: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
//! let panel = Panel {
//!     title: "joint 1".into(),
//!     y_label: "angle (rad)".into(),
//!     series: vec![Series { label: "q".into(), t: t.clone(), y: t.iter().map(|x| x.sin()).collect() }],
//! };
//! plot_panels(std::path::Path::new("/tmp/q.png"), "tracking", "time (s)", &[panel])?;
//! # Ok(()) }
//! ```

use plotters::prelude::*;
use std::path::Path;

/// One line of a panel: `y[k]` at `t[k]` (the shorter of the two lengths is used).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Abscissae (usually time, s).
    pub t: Vec<f64>,
    /// Ordinates, in the unit named by the panel's `y_label`.
    pub y: Vec<f64>,
}

/// One chart of a figure.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Title above the chart.
    pub title: String,
    /// Y-axis label with its unit, e.g. `angle (rad)`.
    pub y_label: String,
    /// The lines drawn in this chart.
    pub series: Vec<Series>,
}

/// Why a figure could not be drawn or written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// Nothing to draw.
    #[error("figure '{0}' has no panels")]
    NoPanels(String),
    /// plotters failed (font lookup, drawing, PNG encoding or writing the file).
    #[error("cannot draw figure '{path}': {reason}")]
    Draw {
        /// The output path.
        path: String,
        /// plotters' reason.
        reason: String,
    },
}

/// Width of one grid column, px.
const COLUMN_WIDTH: u32 = 900;
/// Height of one grid row, px.
const ROW_HEIGHT: u32 = 300;
/// Height of the figure title band, px.
const TITLE_HEIGHT: u32 = 50;

/// Number of grid columns for `n` panels: one column up to 3 panels, two beyond.
pub fn grid_columns(n: usize) -> usize {
    if n <= 3 {
        1
    } else {
        2
    }
}

/// Draws `panels` into a PNG at `path`, in a grid (one column up to 3 panels, two beyond),
/// under the figure `title`; every panel shares the x-axis label `x_label`.
pub fn plot_panels(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
) -> Result<(), PlotError> {
    if panels.is_empty() {
        return Err(PlotError::NoPanels(title.to_string()));
    }
    let err = |reason: String| PlotError::Draw {
        path: path.display().to_string(),
        reason,
    };
    let cols = grid_columns(panels.len());
    let rows = panels.len().div_ceil(cols);
    let size = (
        COLUMN_WIDTH * cols as u32,
        TITLE_HEIGHT + ROW_HEIGHT * rows as u32,
    );
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (head, body) = root.split_vertically(TITLE_HEIGHT);
    head.titled(title, ("sans-serif", 28))
        .map_err(|e| err(e.to_string()))?;
    let cells = body.split_evenly((rows, cols));
    for (panel, cell) in panels.iter().zip(cells.iter()) {
        draw_panel(cell, x_label, panel).map_err(&err)?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// The finite (min, max) of `values`, widened so that the range is never empty.
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 1e-12 {
        0.05 * span
    } else {
        (lo.abs() * 0.05).max(1e-6)
    };
    (lo - pad, hi + pad)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    x_label: &str,
    panel: &Panel,
) -> Result<(), String> {
    let (x0, x1) = range(panel.series.iter().flat_map(|s| s.t.iter().copied()));
    let (y0, y1) = range(panel.series.iter().flat_map(|s| s.y.iter().copied()));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 20))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, s) in panel.series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let points =
            s.t.iter()
                .zip(s.y.iter())
                .filter(|(t, y)| t.is_finite() && y.is_finite())
                .map(|(&t, &y)| (t, y));
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(&s.label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    if panel.series.iter().any(|s| !s.label.is_empty()) {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine_panel(title: &str) -> Panel {
        let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.01).collect();
        Panel {
            title: title.into(),
            y_label: "angle (rad)".into(),
            series: vec![
                Series {
                    label: "desired".into(),
                    t: t.clone(),
                    y: t.iter().map(|x| x.sin()).collect(),
                },
                Series {
                    label: "actual".into(),
                    t: t.clone(),
                    y: t.iter().map(|x| 0.9 * x.sin()).collect(),
                },
            ],
        }
    }

    #[test]
    fn a_figure_of_several_panels_is_written_as_a_png_of_the_grid_size() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("fig.png");
        let panels: Vec<Panel> = (1..=5).map(|j| sine_panel(&format!("joint {j}"))).collect();
        plot_panels(&path, "tracking", "time (s)", &panels).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        // IHDR: width and height, big-endian, at bytes 16..24.
        let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        assert_eq!((w, h), (2 * COLUMN_WIDTH, TITLE_HEIGHT + 3 * ROW_HEIGHT));
    }

    #[test]
    fn flat_empty_and_non_finite_series_still_draw() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("flat.png");
        let panel = Panel {
            title: "flat".into(),
            y_label: "torque (N·m)".into(),
            series: vec![
                Series {
                    label: "zero".into(),
                    t: vec![0.0, 1.0],
                    y: vec![0.0, 0.0],
                },
                Series {
                    label: "nan".into(),
                    t: vec![0.0, f64::NAN],
                    y: vec![f64::NAN, 1.0],
                },
                Series::default(),
            ],
        };
        plot_panels(&path, "flat", "time (s)", &[panel]).unwrap();
        assert!(path.exists());
    }

    #[test]
    fn a_figure_without_panels_is_refused() {
        let err = plot_panels(Path::new("/tmp/none.png"), "empty", "t", &[]).unwrap_err();
        assert_eq!(err, PlotError::NoPanels("empty".into()));
    }

    #[test]
    fn an_unwritable_path_is_an_error_naming_the_path() {
        let err = plot_panels(
            Path::new("/nonexistent-dir/x.png"),
            "t",
            "time (s)",
            &[sine_panel("a")],
        )
        .unwrap_err();
        assert!(err.to_string().contains("/nonexistent-dir/x.png"), "{err}");
    }
}
