//! [`export`]: the viewer's derived topics for a finished run, as an MCAP file of their own
//! (`arm-viewer --export RUN/recording.mcap --out RUN/view.mcap`).
//!
//! The recording holds what the processes published; the 3-D frames, the arm's drawing, the
//! desired sample and the tracking error are computed from it (joint states, the trajectory, the
//! robot of the run's scenario) exactly as the live viewer computes them, at the same log times
//! (`CLOCK_MONOTONIC`, the recording's time base). Open both files together in Foxglove and the
//! shipped layout shows a finished run with the same panels as a live one. The recorder and the
//! recording format stay as they are: nothing derived is recorded twice, and an old recording
//! gets its 3-D view too.
//!
//! The trajectory of each state is the newest one recorded before it (log time), as the
//! controller had it.

use crate::derived::derive;
use crate::scene::ArmScene;
use crate::service::{Outputs, ViewerError};
use arm_interfaces::Trajectory;
use arm_model::Robot;
use arm_recording::{read_run, Stamped};
use std::collections::BTreeMap;
use std::path::Path;

/// What [`export`] wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ExportSummary {
    /// Messages written, per topic.
    pub written: BTreeMap<&'static str, u64>,
    /// Joint states read from the recording.
    pub states: usize,
}

impl std::fmt::Display for ExportSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} joint states read", self.states)?;
        for (topic, n) in &self.written {
            write!(f, "; {topic}: {n}")?;
        }
        Ok(())
    }
}

/// Writes the derived topics of `recording` for `robot` into a new MCAP file `out` (never
/// overwritten), the scene at most `scene_hz` (Hz) in the run's time.
pub fn export(
    recording: &Path,
    robot: Robot,
    out: &Path,
    scene_hz: f64,
) -> Result<ExportSummary, ViewerError> {
    let run = read_run(recording).map_err(|e| ViewerError::Export(e.to_string()))?;
    if out.exists() {
        return Err(ViewerError::Export(format!(
            "'{}' exists: not overwritten",
            out.display()
        )));
    }
    let ctx = foxglove::Context::new();
    let writer = ctx
        .mcap_writer()
        .create_new_buffered_file(out)
        .map_err(|e| ViewerError::Export(format!("cannot create '{}': {e}", out.display())))?;
    let mut outputs = Outputs::create_derived(&ctx)?;
    let scene = ArmScene::new(robot);
    let interval_ns = (1e9 / scene_hz) as u64;
    let mut trajectories = run.trajectories.iter().peekable();
    let mut current: Option<&Stamped<Trajectory>> = None;
    let mut last_scene: Option<u64> = None;
    for s in &run.states {
        let state = &s.msg;
        while let Some(t) = trajectories.next_if(|t| t.log_time_ns <= s.log_time_ns) {
            if t.msg.validate().is_ok() {
                current = Some(t);
            }
        }
        let mut q_desired = None;
        if let Some(t) = current {
            let (desired, error) = derive(&t.msg, state);
            outputs.send(&desired, s.log_time_ns);
            outputs.send(&error, s.log_time_ns);
            q_desired = Some(desired.q);
        }
        if last_scene.is_none_or(|l| s.log_time_ns.saturating_sub(l) >= interval_ns) {
            let n = state.n();
            outputs.send_scene(
                &scene,
                &state.q[..n],
                q_desired.as_ref().map(|q| &q[..n]),
                s.log_time_ns,
            );
            last_scene = Some(s.log_time_ns);
        }
    }
    writer
        .close()
        .map_err(|e| ViewerError::Export(format!("cannot finish '{}': {e}", out.display())))?;
    Ok(ExportSummary {
        written: outputs.forwarded().clone(),
        states: run.states.len(),
    })
}
