//! `arm plan`: plan a task offline — the segment table, q/q̇/q̈ sampled at 1 kHz to CSV, and
//! the paper's Figs. 9–11 (angular position, velocity and acceleration of every joint).
//!
//! Stages: load and validate the task (a bad file is refused with the node, joint and value,
//! exit 2, nothing written), plan it with `arm_planner::plan`, print the report, then write
//! the requested files.

use crate::CliError;
use arm_analysis::plot::{plot_panels, Panel, Series};
use arm_interfaces::Trajectory;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Sampling rate of the CSV and the plots, Hz.
pub const SAMPLE_HZ: f64 = 1000.0;

/// Arguments of `arm plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// Task file (TOML; see `launch/tasks/`).
    #[arg(long)]
    pub task: PathBuf,
    /// Write q, q̇, q̈ at 1 kHz to this CSV file (header `t,q1..qn,qd1..qdn,qdd1..qddn`; s, rad,
    /// rad/s, rad/s²; t from 0).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Draw angular position, velocity and acceleration per joint into this PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Runs `arm plan`.
pub fn run(args: PlanArgs) -> Result<(), CliError> {
    let task = arm_planner::Task::load(&args.task)?;
    let plan = arm_planner::plan(&task)
        .map_err(|e| CliError::BadInput(format!("{}: {e}", task.origin)))?;
    println!(
        "task '{}' ({}), robot '{}', {} nodes",
        task.name,
        task.origin,
        task.robot.name,
        task.nodes.len()
    );
    println!("{}", plan.report);
    if let Some(path) = &args.csv {
        write_csv(path, &plan.trajectory)?;
        println!(
            "wrote {} ({} rows at {} Hz)",
            path.display(),
            sample_times(&plan.trajectory).len(),
            SAMPLE_HZ
        );
    }
    if let Some(path) = &args.plot {
        plot(path, &task.name, &plan.trajectory)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// Sample times from 0 to the end inclusive, s.
fn sample_times(t: &Trajectory) -> Vec<f64> {
    let total = t.duration_s();
    let n = (total * SAMPLE_HZ).round() as usize;
    (0..=n).map(|k| (k as f64 / SAMPLE_HZ).min(total)).collect()
}

/// Writes the CSV: one row per sample.
pub fn write_csv(path: &Path, t: &Trajectory) -> Result<(), CliError> {
    let io = |e: std::io::Error| CliError::output("write", path, e);
    let file = std::fs::File::create(path).map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    let n = t.n();
    let mut header = String::from("t");
    for prefix in ["q", "qd", "qdd"] {
        for j in 1..=n {
            header.push_str(&format!(",{prefix}{j}"));
        }
    }
    writeln!(w, "{header}").map_err(io)?;
    for time in sample_times(t) {
        let sp = t.sample_at(time);
        let mut row = format!("{time:.3}");
        for values in [&sp.q, &sp.qd, &sp.qdd] {
            for v in &values[..n] {
                row.push_str(&format!(",{v:.9e}"));
            }
        }
        writeln!(w, "{row}").map_err(io)?;
    }
    w.flush().map_err(io)
}

/// Draws three panels (position, velocity, acceleration), one line per joint.
fn plot(path: &Path, name: &str, t: &Trajectory) -> Result<(), CliError> {
    let times = sample_times(t);
    let samples: Vec<_> = times.iter().map(|&x| t.sample_at(x)).collect();
    let panel =
        |title: &str,
         y_label: &str,
         pick: fn(&arm_interfaces::Setpoint) -> &arm_interfaces::JointArray| Panel {
            title: title.into(),
            y_label: y_label.into(),
            series: (0..t.n())
                .map(|j| Series {
                    label: format!("joint {}", j + 1),
                    t: times.clone(),
                    y: samples.iter().map(|s| pick(s)[j]).collect(),
                })
                .collect(),
        };
    let panels = [
        panel("angular position", "angle (rad)", |s| &s.q),
        panel("angular velocity", "velocity (rad/s)", |s| &s.qd),
        panel("angular acceleration", "acceleration (rad/s²)", |s| &s.qdd),
    ];
    plot_panels(
        path,
        &format!("planned trajectory: {name}"),
        "time (s)",
        &panels,
    )
    .map_err(|e| CliError::Io(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_task() -> PathBuf {
        PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tasks/paper-table2.toml"
        ))
    }

    #[test]
    fn csv_has_the_documented_header_and_one_row_per_millisecond() {
        let dir = std::env::temp_dir().join(format!("arm-plan-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("paper.csv");
        run(PlanArgs {
            task: paper_task(),
            csv: Some(csv.clone()),
            plot: None,
        })
        .expect("plans and writes");
        let text = std::fs::read_to_string(&csv).unwrap();
        let mut lines = text.lines();
        let header = lines.next().unwrap();
        assert!(header.starts_with("t,q1,q2,q3,q4,q5,q6,qd1,"), "{header}");
        assert!(header.ends_with(",qdd5,qdd6"), "{header}");
        let rows: Vec<&str> = lines.collect();
        assert_eq!(rows.len(), 11_001, "11 s at 1 kHz, both ends included");
        assert!(rows[0].starts_with("0.000,"));
        assert!(rows[11_000].starts_with("11.000,"));
        let first_q1: f64 = rows[0].split(',').nth(1).unwrap().parse().unwrap();
        assert!((first_q1 - 32.0364f64.to_radians()).abs() < 1e-9);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_bad_task_is_bad_input() {
        let e = run(PlanArgs {
            task: PathBuf::from("/nonexistent.toml"),
            csv: None,
            plot: None,
        })
        .unwrap_err();
        assert_eq!(e.exit_code(), arm_runtime::exit::BAD_INPUT);
        assert!(e.to_string().contains("/nonexistent.toml"));
    }
}
