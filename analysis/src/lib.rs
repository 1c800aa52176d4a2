//! # arm-analysis: recordings, metrics, figures and comparison tables of rbf-arm runs
//!
//! - [`plot`]: PNG figures of line-chart panels in a grid (titles, axis labels with units,
//!   legends).
//! - [`metrics`]: the tracking metrics of one run ([`metrics::TrackingLog`] →
//!   [`metrics::Metrics`]), the paper's Table 1 made precise.
//! - [`record`], [`mcap_read`]: the recording format, its writer and its reader, re-exported
//!   from the `arm-recording` crate ([`mcap_read::read_run`] reads a recording back, also one
//!   cut short by a crash or written in the old JSON format).
//! - [`compare`]: several runs side by side: the paper's Table 1 as markdown and CSV, and an
//!   overlay of the error norms.
//! - [`report`]: [`report::report_run`]: a run directory's metrics (`metrics.json`) and figures.
//!
//! # Examples
//!
//! ```no_run
//! use arm_analysis::metrics::{compute, MetricOptions, TrackingLog};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let robot = arm_model::Robot::load("paper6")?;
//! let metrics = compute(&TrackingLog::new(6), &robot, &MetricOptions::default());
//! println!("max error {:.4} rad", metrics.max_error_rad);
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod compare;
pub mod events;
pub mod health;
pub mod mcap_read;
pub mod metrics;
pub mod plot;
pub mod record;
pub mod report;

pub use metrics::{MetricOptions, Metrics, TrackingLog};
pub use plot::{plot_panels, Panel, PlotError, Series};
