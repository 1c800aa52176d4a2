//! [`read_run`]: a recording written by [`crate::writer::RunWriter`] back into wire messages.
//!
//! It tolerates a file without summary or footer (the recorder or the machine died): it reads
//! every message up to the last complete chunk and says so in [`Run::complete`]. Messages of
//! unknown topics are counted, not decoded. Recordings made before the CDR format (JSON
//! messages, `jsonschema` schemas) are read too, and flagged in [`Run::legacy_json`]; a message
//! in any other encoding is refused with the file, the topic and what to do.
//!
//! # Examples
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let run = arm_recording::read_run(std::path::Path::new("run/recording.mcap"))?;
//! println!("{} states, complete: {}", run.states.len(), run.complete);
//! # Ok(()) }
//! ```

use crate::format::{LEGACY_MESSAGE_ENCODING, MESSAGE_ENCODING};
use crate::{DecodeError, Recordable};
use arm_interfaces::{
    services, Diagnostics, JointCommand, JointState, OperatorRequest, ParameterEvent,
    PlannerStatus, Trajectory,
};
use std::path::{Path, PathBuf};

/// One recorded message with its MCAP log time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped<T> {
    /// The MCAP log time (`CLOCK_MONOTONIC`, ns; see [`crate::messages`]).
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
    /// Live-tuning decisions of the controller (`arm set`, `arm switch`).
    pub parameter_events: Vec<Stamped<ParameterEvent>>,
    /// Messages read, all topics.
    pub messages: usize,
    /// Messages on topics this reader does not know.
    pub unknown: usize,
    /// True if the file ended cleanly (summary and footer); false if it was cut short, in
    /// which case everything up to the last complete chunk was read.
    pub complete: bool,
    /// Why reading stopped early, if it did.
    pub stopped_by: Option<String>,
    /// True if the messages are in the JSON encoding of recordings made before the CDR format.
    pub legacy_json: bool,
}

/// Why a recording could not be read at all.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunReadError {
    /// The file could not be opened or read.
    #[error("cannot read recording '{path}': {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The OS's reason.
        #[source]
        source: std::io::Error,
    },
    /// The file is not an MCAP file (bad magic or header).
    #[error("'{path}' is not an MCAP recording: {reason}")]
    NotMcap {
        /// The path.
        path: PathBuf,
        /// The parser's reason.
        reason: String,
    },
    /// A channel's message encoding is neither this format's nor the old JSON one.
    #[error(
        "'{path}': topic '{topic}' holds '{encoding}' messages; this build reads '{MESSAGE_ENCODING}' \
         (and the old '{LEGACY_MESSAGE_ENCODING}'): the recording format changed; read this file \
         with the rbf-arm build that recorded it"
    )]
    UnknownEncoding {
        /// The path.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// Its message encoding.
        encoding: String,
    },
    /// The file is damaged inside (it ends as a finished recording does, so it was not cut
    /// short: its bytes were changed).
    #[error("'{path}' is corrupted: {reason}")]
    Corrupted {
        /// The path.
        path: PathBuf,
        /// Where the parser stopped.
        reason: String,
    },
    /// A message could not be decoded.
    #[error("'{path}': message {index} on '{topic}' cannot be decoded: {source}")]
    Decode {
        /// The path.
        path: PathBuf,
        /// Its topic.
        topic: String,
        /// Its index in the file (0-based, all topics).
        index: usize,
        /// The decoder's reason.
        #[source]
        source: DecodeError,
    },
}

/// Reads the recording at `path` (see the module doc).
pub fn read_run(path: &Path) -> Result<Run, RunReadError> {
    let bytes = std::fs::read(path).map_err(|source| RunReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_bytes(path, &bytes)
}

/// Decodes one message of `T` in `encoding` and appends it to `to`.
fn push<T: Recordable>(
    to: &mut Vec<Stamped<T>>,
    log_time_ns: u64,
    data: &[u8],
    json: bool,
) -> Result<(), DecodeError> {
    let msg = if json {
        T::decode_json(data)?
    } else {
        T::decode(data)?
    };
    to.push(Stamped { log_time_ns, msg });
    Ok(())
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
    // The MCAP parser can panic on damaged lengths (an arithmetic overflow): that is a
    // corrupted file, never a crash of the reader. Its panic message is kept off the terminal.
    let previous_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let parsed = std::panic::catch_unwind(|| read_stream(path, bytes));
    std::panic::set_hook(previous_hook);
    // A finished file carries the CRC of its data section: damage the linear reading skips
    // (inside a message index, say) is caught here.
    if let Some(reason) = data_section_damage(bytes) {
        return Err(RunReadError::Corrupted {
            path: path.to_path_buf(),
            reason,
        });
    }
    let run = parsed.unwrap_or_else(|_| {
        Err(RunReadError::Corrupted {
            path: path.to_path_buf(),
            reason: "the MCAP parser failed on a damaged record length".into(),
        })
    })?;
    // A file that ends with a footer was finished: if reading stopped early, it was damaged,
    // not cut short by a crash.
    if let (Some(why), true) = (&run.stopped_by, has_footer(bytes)) {
        return Err(RunReadError::Corrupted {
            path: path.to_path_buf(),
            reason: format!("reading stopped after {} messages: {why}", run.messages),
        });
    }
    Ok(run)
}

fn read_stream(path: &Path, bytes: &[u8]) -> Result<Run, RunReadError> {
    let not_mcap = |reason: String| RunReadError::NotMcap {
        path: path.to_path_buf(),
        reason,
    };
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
        let json = match m.channel.message_encoding.as_str() {
            MESSAGE_ENCODING => false,
            LEGACY_MESSAGE_ENCODING => true,
            other => {
                return Err(RunReadError::UnknownEncoding {
                    path: path.to_path_buf(),
                    topic: topic.to_string(),
                    encoding: other.to_string(),
                })
            }
        };
        run.legacy_json |= json;
        let (t, data) = (m.log_time, &m.data[..]);
        let r = match topic {
            services::JOINT_STATE => push(&mut run.states, t, data, json),
            services::JOINT_COMMAND => push(&mut run.commands, t, data, json),
            services::TRAJECTORY => push(&mut run.trajectories, t, data, json),
            services::PLANNER_STATUS => push(&mut run.planner_status, t, data, json),
            services::DIAGNOSTICS => push(&mut run.diagnostics, t, data, json),
            services::OPERATOR => push(&mut run.operator, t, data, json),
            services::PARAMETER_EVENT => push(&mut run.parameter_events, t, data, json),
            _ => {
                run.unknown += 1;
                Ok(())
            }
        };
        r.map_err(|source| RunReadError::Decode {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            index,
            source,
        })?;
    }
    run.complete = run.stopped_by.is_none() && has_footer(bytes);
    Ok(run)
}

/// Why a finished file's data section fails its CRC, if it does. `None` for a file without a
/// footer (cut short: read as far as it goes), or one written without the CRC (zero).
fn data_section_damage(bytes: &[u8]) -> Option<String> {
    // Data End record: opcode 0x0f, length 4 (u64 LE), then the CRC-32 (u32 LE) of every byte
    // before it. It ends where the summary starts, or right before the footer without one.
    const DATA_END_LEN: usize = 1 + 8 + 4;
    const FOOTER_LEN: usize = 1 + 8 + 20;
    if !has_footer(bytes) {
        return None;
    }
    let footer = bytes.len() - mcap::MAGIC.len() - FOOTER_LEN;
    let summary_start = u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().ok()?);
    let end = match summary_start {
        0 => footer,
        s => usize::try_from(s).ok().filter(|&s| s <= footer)?,
    };
    let Some(at) = end.checked_sub(DATA_END_LEN) else {
        return Some("no Data End record before the summary".into());
    };
    let record = &bytes[at..end];
    if record[0] != 0x0f || record[1..9] != 4u64.to_le_bytes() {
        return Some(format!("no Data End record at byte {at}"));
    }
    let stored = u32::from_le_bytes(record[9..13].try_into().ok()?);
    let actual = crc32fast::hash(&bytes[..at]);
    (stored != 0 && stored != actual).then(|| {
        format!("its data section fails its CRC (stored {stored:#010x}, computed {actual:#010x})")
    })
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
