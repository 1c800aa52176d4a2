//! Comparison of several runs of one scenario: the paper's Table 1 as markdown and CSV, and an
//! overlay of the error norms.
//!
//! Columns: controller, joints, max error (rad), approach time (s), steady-state max error
//! (mrad), RMS error (mrad, the worst joint's), torque RMS (N·m, `√Σ_i τ_rms,i²`, the RMS of
//! ‖τ‖), chattering (N·m/s, summed over the joints), the joints in a torque limit cycle
//! ([`crate::health`]), the largest limiter activity after the approach (%, with its joint),
//! compute time mean and p99 (µs), and the verdict (`yes`, `unhealthy`, `no`).
//!
//! # Examples
//!
//! ```
//! use arm_analysis::compare::{csv_table, markdown_table};
//! use arm_analysis::metrics::Metrics;
//! let rows = vec![Metrics { law: "pd".into(), joints: 6, ..Default::default() }];
//! assert!(markdown_table(&rows).contains("| pd |"));
//! assert!(csv_table(&rows).starts_with("controller,"));
//! ```

use crate::metrics::{Metrics, TrackingLog};
use crate::plot::{plot_panels, Panel, PlotError, Series};
use std::fmt::Write as _;
use std::path::Path;

/// Column headers, with units.
pub const COLUMNS: [&str; 13] = [
    "controller",
    "joints",
    "max error (rad)",
    "approach time (s)",
    "steady-state max (mrad)",
    "RMS error of worst joint (mrad)",
    "torque RMS (N·m)",
    "chattering (N·m/s)",
    "limit cycle (joints)",
    "limiters active (% worst joint)",
    "compute mean (µs)",
    "compute p99 (µs)",
    "reached",
];

fn cells(m: &Metrics) -> [String; 13] {
    let rms = m.rms_error_rad.iter().copied().fold(0.0, f64::max);
    let torque = m.torque_rms_nm.iter().map(|t| t * t).sum::<f64>().sqrt();
    let chatter: f64 = m.chattering_nm_per_s.iter().sum();
    [
        m.law.clone(),
        m.joints.to_string(),
        format!("{:.4}", m.max_error_rad),
        m.approach_time_s
            .map(|t| format!("{t:.3}"))
            .unwrap_or_else(|| "never".into()),
        format!("{:.3}", m.steady_state_max_error_rad * 1e3),
        format!("{:.3}", rms * 1e3),
        format!("{torque:.2}"),
        format!("{chatter:.1}"),
        limit_cycle_joints(m),
        worst_limiter_activity(m),
        format!("{:.2}", m.compute_us.mean),
        format!("{:.2}", m.compute_us.p99),
        match m.reached {
            Some(true) if m.unhealthy.is_empty() => "yes".into(),
            Some(true) => "unhealthy".into(),
            Some(false) => "no".into(),
            None => "unknown".into(),
        },
    ]
}

/// The joints (1-based) whose torque is in a limit cycle, or `—`.
fn limit_cycle_joints(m: &Metrics) -> String {
    let joints: Vec<String> = m
        .torque_oscillation
        .iter()
        .enumerate()
        .filter(|(_, o)| o.unhealthy())
        .map(|(i, _)| (i + 1).to_string())
        .collect();
    if joints.is_empty() {
        "—".into()
    } else {
        joints.join(" ")
    }
}

/// The largest per-joint limiter activity as `percent (jN)`, `0` if none acted, `—` if not
/// recorded.
fn worst_limiter_activity(m: &Metrics) -> String {
    m.limiter_active_fraction
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(j, f)| {
            if *f > 0.0 {
                format!("{:.1} (j{})", f * 100.0, j + 1)
            } else {
                "0".to_string()
            }
        })
        .unwrap_or_else(|| "—".into())
}

/// The table as GitHub markdown, one row per run.
pub fn markdown_table(rows: &[Metrics]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| {} |", COLUMNS.join(" | "));
    let _ = writeln!(
        s,
        "|{}",
        COLUMNS
            .iter()
            .enumerate()
            .map(|(i, _)| if i == 0 { "---|" } else { "---:|" })
            .collect::<String>()
    );
    for m in rows {
        let _ = writeln!(s, "| {} |", cells(m).join(" | "));
    }
    s
}

fn csv_field(f: &str) -> String {
    if f.contains([',', '"', '\n']) {
        format!("\"{}\"", f.replace('"', "\"\""))
    } else {
        f.to_string()
    }
}

/// The table as CSV (header row first), one row per run; numbers as in the markdown table.
pub fn csv_table(rows: &[Metrics]) -> String {
    let mut s = String::new();
    let header: Vec<String> = COLUMNS.iter().map(|c| csv_field(c)).collect();
    let _ = writeln!(s, "{}", header.join(","));
    for m in rows {
        let row: Vec<String> = cells(m).iter().map(|c| csv_field(c)).collect();
        let _ = writeln!(s, "{}", row.join(","));
    }
    s
}

/// Draws the error norm ‖q_d − q‖ of every run into one figure at `path`: the whole run, and
/// the steady state from `steady_state_from_s` where the small errors are visible.
pub fn plot_error_norms(
    path: &Path,
    title: &str,
    runs: &[(String, &TrackingLog)],
    steady_state_from_s: f64,
) -> Result<(), PlotError> {
    let all: Vec<Series> = runs
        .iter()
        .map(|(label, log)| Series {
            label: label.clone(),
            t: log.t.clone(),
            y: log.error_norm(),
        })
        .collect();
    let steady: Vec<Series> = all
        .iter()
        .map(|s| {
            let (t, y) =
                s.t.iter()
                    .zip(&s.y)
                    .filter(|(t, _)| **t >= steady_state_from_s)
                    .map(|(t, y)| (*t, y * 1e3))
                    .unzip();
            Series {
                label: s.label.clone(),
                t,
                y,
            }
        })
        .collect();
    let panels = [
        Panel {
            title: "tracking error norm, whole run".into(),
            y_label: "‖q_d − q‖ (rad)".into(),
            series: all,
        },
        Panel {
            title: format!("tracking error norm from t = {steady_state_from_s} s"),
            y_label: "‖q_d − q‖ (mrad)".into(),
            series: steady,
        },
    ];
    plot_panels(path, title, "time from trajectory start (s)", &panels)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::health::JointOscillation;
    use crate::metrics::{MeanP99, MAX_JOINTS};

    fn row(law: &str, approach: Option<f64>) -> Metrics {
        Metrics {
            law: law.into(),
            joints: 2,
            max_error_rad: 0.1,
            approach_time_s: approach,
            steady_state_max_error_rad: 0.0012,
            rms_error_rad: vec![0.0005, 0.0007],
            torque_rms_nm: vec![3.0, 4.0],
            chattering_nm_per_s: vec![10.0, 2.5],
            compute_us: MeanP99 {
                mean: 1.5,
                p99: 4.0,
            },
            reached: Some(true),
            ..Default::default()
        }
    }

    #[test]
    fn the_tables_have_one_row_per_run_with_the_derived_columns() {
        let rows = [row("rbf", Some(0.094)), row("pd", None)];
        let md = markdown_table(&rows);
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(
            lines[2],
            "| rbf | 2 | 0.1000 | 0.094 | 1.200 | 0.700 | 5.00 | 12.5 | — | — | 1.50 | 4.00 | yes |"
        );
        assert!(lines[3].contains("| never |"));
        // A limit cycle on joint 2 shows in its column and turns "yes" into "unhealthy".
        let mut sick = row("rbf", Some(0.094));
        sick.torque_oscillation = vec![
            JointOscillation::default(),
            JointOscillation {
                reversals_per_s: 29.0,
                variation_per_limit_per_s: 51.0,
                limit_cycle: true,
                ..JointOscillation::default()
            },
        ];
        sick.unhealthy = vec![crate::health::limit_cycle_reason(
            1,
            &sick.torque_oscillation[1],
        )];
        // The worst joint's limiter activity, in percent.
        sick.limiter_active_fraction = vec![0.002, 0.3];
        let md = markdown_table(&[sick]);
        assert!(
            md.contains("| 12.5 | 2 | 30.0 (j2) | 1.50 | 4.00 | unhealthy |"),
            "{md}"
        );
        let csv = csv_table(&rows);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0].split(',').count(), COLUMNS.len());
        assert!(lines[1].starts_with("rbf,2,0.1000,0.094,"));
    }

    #[test]
    fn the_error_norm_overlay_is_drawn_for_every_run() {
        let mut log = TrackingLog::new(2);
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            let mut q_des = [0.0; MAX_JOINTS];
            q_des[0] = 0.1 * (-5.0 * t).exp();
            q_des[1] = 0.001;
            log.t.push(t);
            log.q.push([0.0; MAX_JOINTS]);
            log.q_des.push(q_des);
        }
        assert!((log.error_norm()[0] - (0.01f64 + 1e-6).sqrt()).abs() < 1e-12);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("errors.png");
        plot_error_norms(
            &path,
            "compare",
            &[("rbf".into(), &log), ("pd".into(), &log)],
            1.0,
        )
        .unwrap();
        assert!(path.exists());
    }
}
