//! The PNG of the latency distributions: one empirical CDF per measured path on a
//! logarithmic latency axis (µs), drawn with plotters.

use super::stats::Latency;
use plotters::prelude::*;
use std::path::Path;

/// Why the figure could not be drawn.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot draw '{path}': {reason}")]
pub struct CdfPlotError {
    /// The output file.
    pub path: String,
    /// plotters' reason.
    pub reason: String,
}

/// Draws the CDF of every non-empty distribution in `series` (label, distribution) into
/// `path` (PNG, 1400×900).
pub fn plot_cdf(
    path: &Path,
    title: &str,
    series: &[(String, &Latency)],
) -> Result<(), CdfPlotError> {
    let err = |e: String| CdfPlotError {
        path: path.display().to_string(),
        reason: e,
    };
    let curves: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .filter(|(_, l)| !l.is_empty())
        .map(|(n, l)| (n.as_str(), l.cdf_us()))
        .collect();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for (_, c) in &curves {
        if let (Some(a), Some(b)) = (c.first(), c.last()) {
            lo = lo.min(a.0);
            hi = hi.max(b.0);
        }
    }
    if !lo.is_finite() {
        lo = 0.1;
        hi = 10.0;
    }
    let lo = (lo * 0.8).max(0.01);
    let hi = (hi * 1.25).max(lo * 10.0);

    let root = BitMapBackend::new(path, (1400, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((lo..hi).log_scale(), 0.0..1.0)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .x_desc("latency (µs, log scale)")
        .y_desc("fraction of samples ≤ latency")
        .x_label_formatter(&|v| {
            if *v >= 10.0 {
                format!("{v:.0}")
            } else {
                format!("{v:.1}")
            }
        })
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (i, (name, c)) in curves.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        // Step shape: each bucket's fraction holds until the next bucket.
        let mut pts = Vec::with_capacity(c.len() * 2);
        let mut prev = 0.0;
        for &(x, y) in c {
            pts.push((x, prev));
            pts.push((x, y));
            prev = y;
        }
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(name.to_string())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}
