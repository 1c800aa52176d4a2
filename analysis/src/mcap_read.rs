//! Reads a recording written by [`crate::record::RunWriter`] back into wire messages.
//!
//! [`read_run`] tolerates a file without summary or footer (the recorder or the machine died):
//! it reads every message up to the last complete chunk and says so in
//! [`Run::complete`]. Messages of unknown topics are counted, not decoded.
//!
//! # Examples
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let run = arm_analysis::mcap_read::read_run(std::path::Path::new("run/recording.mcap"))?;
//! println!("{} states, complete: {}", run.states.len(), run.complete);
//! # Ok(()) }
//! ```

use crate::record::Recordable;
use arm_interfaces::{
    services, Diagnostics, JointCommand, JointState, OperatorRequest, PlannerStatus, Trajectory,
};
use std::path::{Path, PathBuf};

/// One recorded message with its MCAP log time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped<T> {
    /// The MCAP log time (`CLOCK_MONOTONIC`, ns; see [`crate::record`]).
    pub log_time_ns: u64,
    /// The message.
    pub msg: T,
}

/// Everything a recording holds, in file order per topic.
#[derive(Debug, Clone, Default)]
pub struct Run {
    /// Joint states.
    pub states: Vec<Stamped<JointState>>,
    /// Joint commands.
    pub commands: Vec<Stamped<JointCommand>>,
    /// Trajectories.
    pub trajectories: Vec<Stamped<Trajectory>>,
    /// Planner status reports.
    pub planner_status: Vec<Stamped<PlannerStatus>>,
    /// Diagnostics of every process.
    pub diagnostics: Vec<Stamped<Diagnostics>>,
    /// Operator requests.
    pub operator: Vec<Stamped<OperatorRequest>>,
    /// Messages read, all topics.
    pub messages: usize,
    /// Messages on topics this reader does not know.
    pub unknown: usize,
    /// True if the file ended cleanly (summary and footer); false if it was cut short, in
    /// which case everything up to the last complete chunk was read.
    pub complete: bool,
    /// Why reading stopped early, if it did.
    pub stopped_by: Option<String>,
}

/// Why a recording could not be read at all.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunReadError {
    /// The file could not be opened or read.
    #[error("cannot read recording '{path}': {reason}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS's reason.
        reason: String,
    },
    /// The file is not an MCAP file (bad magic or header).
    #[error("'{path}' is not an MCAP recording: {reason}")]
    NotMcap {
        /// The path.
        path: PathBuf,
        /// The parser's reason.
        reason: String,
    },
    /// A message could not be decoded.
    #[error("'{path}': message {index} on '{topic}' cannot be decoded: {reason}")]
    Decode {
        /// The path.
        path: PathBuf,
        /// Its topic.
        topic: String,
        /// Its index in the file (0-based, all topics).
        index: usize,
        /// The decoder's reason.
        reason: String,
    },
}

fn decode<T: Recordable>(data: &[u8]) -> Result<T, String> {
    T::decode(data).map_err(|e| e.to_string())
}

/// Reads the recording at `path` (see the module doc).
pub fn read_run(path: &Path) -> Result<Run, RunReadError> {
    let bytes = std::fs::read(path).map_err(|e| RunReadError::Io {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    read_bytes(path, &bytes)
}

/// Reads a recording held in memory; `path` only names it in errors.
pub fn read_bytes(path: &Path, bytes: &[u8]) -> Result<Run, RunReadError> {
    let not_mcap = |reason: String| RunReadError::NotMcap {
        path: path.to_path_buf(),
        reason,
    };
    if bytes.len() < mcap::MAGIC.len() || &bytes[..mcap::MAGIC.len()] != mcap::MAGIC {
        return Err(not_mcap("missing MCAP magic".into()));
    }
    let stream =
        mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|e| not_mcap(e.to_string()))?;
    let mut run = Run::default();
    for (index, item) in stream.enumerate() {
        let m = match item {
            Ok(m) => m,
            Err(e) => {
                run.stopped_by = Some(e.to_string());
                break;
            }
        };
        run.messages += 1;
        let topic = m.channel.topic.as_str();
        let t = m.log_time;
        let err = |reason: String| RunReadError::Decode {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            index,
            reason,
        };
        let data: &[u8] = &m.data;
        match topic {
            services::JOINT_STATE => run.states.push(Stamped {
                log_time_ns: t,
                msg: decode(data).map_err(err)?,
            }),
            services::JOINT_COMMAND => run.commands.push(Stamped {
                log_time_ns: t,
                msg: decode(data).map_err(err)?,
            }),
            services::TRAJECTORY => run.trajectories.push(Stamped {
                log_time_ns: t,
                msg: decode(data).map_err(err)?,
            }),
            services::PLANNER_STATUS => run.planner_status.push(Stamped {
                log_time_ns: t,
                msg: decode(data).map_err(err)?,
            }),
            services::DIAGNOSTICS => run.diagnostics.push(Stamped {
                log_time_ns: t,
                msg: decode(data).map_err(err)?,
            }),
            services::OPERATOR => run.operator.push(Stamped {
                log_time_ns: t,
                msg: decode(data).map_err(err)?,
            }),
            _ => run.unknown += 1,
        }
    }
    run.complete = run.stopped_by.is_none() && has_footer(bytes);
    Ok(run)
}

/// True if the file ends with a footer record followed by the closing magic.
fn has_footer(bytes: &[u8]) -> bool {
    // Footer record: opcode 0x02, length 20 (u64 LE), then 20 bytes; then the 8-byte magic.
    const FOOTER_LEN: usize = 1 + 8 + 20;
    let m = mcap::MAGIC.len();
    if bytes.len() < FOOTER_LEN + m || &bytes[bytes.len() - m..] != mcap::MAGIC {
        return false;
    }
    let footer = &bytes[bytes.len() - m - FOOTER_LEN..];
    footer[0] == 0x02 && footer[1..9] == 20u64.to_le_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::RunWriter;
    use arm_interfaces::{ControlLaw, ProcessRole};

    fn state(seq: u64) -> JointState {
        let mut s = JointState::zeroed(2);
        s.seq = seq;
        s.stamp_ns = seq * 1_000_000;
        s.publish_mono_ns = 1_000_000_000 + seq * 10_000;
        s.q[0] = seq as f64 * 1e-3;
        s
    }

    fn command(seq: u64) -> JointCommand {
        let mut c = JointCommand::zeroed(2, ControlLaw::Pd);
        c.seq = seq;
        c.state_seq = seq;
        c.publish_mono_ns = 1_000_000_000 + seq * 10_000 + 3_000;
        c.tau[1] = seq as f64;
        c
    }

    /// Writes `chunks` chunks of `per_chunk` state/command pairs, plus one of every other type.
    fn write_run(path: &Path, chunks: u64, per_chunk: u64) -> RunWriter {
        let mut w = RunWriter::create(path).unwrap();
        let mut traj = Trajectory::empty(2);
        traj.n_segments = 1;
        traj.durations[0] = 1.0;
        w.write(&traj, 42).unwrap();
        w.write(&PlannerStatus::new(2), 43).unwrap();
        w.write(&Diagnostics::new(ProcessRole::Plant, "plant"), 44)
            .unwrap();
        w.write(
            &OperatorRequest::new(1, arm_interfaces::OperatorCommand::Enable),
            45,
        )
        .unwrap();
        for c in 0..chunks {
            for k in 0..per_chunk {
                let seq = c * per_chunk + k;
                w.write(&state(seq), 0).unwrap();
                w.write(&command(seq), 0).unwrap();
            }
            w.flush_chunk().unwrap();
        }
        w
    }

    #[test]
    fn a_finished_recording_gives_back_every_message_of_every_topic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let w = write_run(&path, 3, 100);
        assert_eq!(w.counts()[services::JOINT_STATE], 300);
        w.finish().unwrap();
        let sut = read_run(&path).unwrap();
        assert!(sut.complete, "{:?}", sut.stopped_by);
        assert_eq!(sut.messages, 604);
        assert_eq!(sut.states.len(), 300);
        assert_eq!(sut.commands.len(), 300);
        assert_eq!(
            (
                sut.trajectories.len(),
                sut.planner_status.len(),
                sut.diagnostics.len(),
                sut.operator.len()
            ),
            (1, 1, 1, 1)
        );
        for (k, s) in sut.states.iter().enumerate() {
            assert_eq!(s.msg, state(k as u64));
            assert_eq!(s.log_time_ns, s.msg.publish_mono_ns);
        }
        for (k, c) in sut.commands.iter().enumerate() {
            assert_eq!(c.msg, command(k as u64));
        }
        // No publish stamp on a trajectory: the receive time is its log time.
        assert_eq!(sut.trajectories[0].log_time_ns, 42);
        assert_eq!(sut.unknown, 0);
        // The summary an indexed reader (Foxglove, `mcap info`) uses: a schema and a channel
        // per topic, and message counts that match.
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes)
            .unwrap()
            .expect("a summary section");
        assert_eq!(summary.channels.len(), services::ALL.len());
        assert_eq!(summary.schemas.len(), services::ALL.len());
        assert!(summary.schemas.values().all(|s| s.encoding == "jsonschema"));
        assert!(summary
            .channels
            .values()
            .all(|c| c.message_encoding == "json" && services::ALL.contains(&c.topic.as_str())));
        assert_eq!(summary.stats.unwrap().message_count, 604);
    }

    #[test]
    fn a_recording_cut_inside_a_chunk_reads_up_to_its_last_complete_chunk() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let w = write_run(&path, 4, 50);
        // Simulate a crash: the file as flushed so far, without summary or footer...
        let flushed = std::fs::read(&path).unwrap();
        drop(w);
        let sut = read_bytes(&path, &flushed).unwrap();
        assert!(!sut.complete);
        assert_eq!(sut.states.len(), 200);
        // ...and cut in the middle of the last chunk.
        let mut sizes = Vec::new();
        for cut in [flushed.len() - 1, flushed.len() - 500, flushed.len() / 2] {
            let sut = read_bytes(&path, &flushed[..cut]).unwrap();
            assert!(!sut.complete);
            assert!(sut.stopped_by.is_some());
            // Every message read is one that was written, in order, none invented.
            for (k, s) in sut.states.iter().enumerate() {
                assert_eq!(s.msg, state(k as u64));
            }
            for (k, c) in sut.commands.iter().enumerate() {
                assert_eq!(c.msg, command(k as u64));
            }
            sizes.push(sut.states.len());
        }
        // At least the chunks before the damaged one are read whole.
        assert!(sizes[0] >= 150, "{sizes:?}");
        assert!(sizes[1] >= 150, "{sizes:?}");
        assert!(sizes[2] >= 50 && sizes[2] < 200, "{sizes:?}");
    }

    #[test]
    fn a_file_that_is_not_mcap_is_refused_with_its_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.mcap");
        std::fs::write(&path, b"hello world, not mcap").unwrap();
        let err = read_run(&path).unwrap_err();
        assert!(matches!(err, RunReadError::NotMcap { .. }));
        assert!(err.to_string().contains("x.mcap"));
        let err = read_run(&dir.path().join("missing.mcap")).unwrap_err();
        assert!(matches!(err, RunReadError::Io { .. }));
    }
}
