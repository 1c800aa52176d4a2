//! The drive-side event log: what the emulated drives saw, one JSON object per line, each
//! stamped with `CLOCK_MONOTONIC` (machine-wide, so a test can compare it with the moment it
//! killed the MainDevice).
//!
//! ```text
//! {"event":"listening","interface":"vt1","drives":6,"cycle_s":0.001,"drive_watchdog_cycles":50,"mono_ns":…}
//! {"event":"al_state","drive":0,"from":"SAFE-OP","to":"OP","error":false,"mono_ns":…}
//! {"event":"cia402","drive":0,"state":"OperationEnabled","mono_ns":…}
//! {"event":"torque_off","drive":0,"mono_ns":…,"last_outputs_mono_ns":…,"since_outputs_s":0.0501,…}
//! {"event":"stopped","frames":12345,"watchdog_expiries":[1,1,1,1,1,1],"mono_ns":…}
//! ```

use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// One entry of the log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// The raw socket is open: frames are answered from now on.
    Listening {
        /// The network interface served.
        interface: String,
        /// Emulated drives (SubDevices) on the line.
        drives: usize,
        /// The cabinet's bus cycle, s.
        cycle_s: f64,
        /// The cabinet's `drive_watchdog_cycles`.
        drive_watchdog_cycles: u32,
        /// When, `CLOCK_MONOTONIC` ns.
        mono_ns: u64,
    },
    /// A drive's ESC changed its AL state (`error`: with the error flag, e.g. the SyncManager
    /// watchdog taking it from OP to SAFE-OP).
    AlState {
        /// Drive (SubDevice) index in line order, from 0.
        drive: usize,
        /// The previous state (`INIT`, `PRE-OP`, `SAFE-OP`, `OP`, `BOOT`).
        from: String,
        /// The new state.
        to: String,
        /// The AL error flag.
        error: bool,
        /// When, `CLOCK_MONOTONIC` ns.
        mono_ns: u64,
    },
    /// A drive's CiA 402 state changed.
    Cia402 {
        /// Drive index.
        drive: usize,
        /// The new state (`OperationEnabled`, `FaultReactionActive`, …).
        state: String,
        /// When, `CLOCK_MONOTONIC` ns.
        mono_ns: u64,
    },
    /// A drive that could apply torque no longer does: power stage off, torque actual 0, brake
    /// engaged.
    TorqueOff {
        /// Drive index.
        drive: usize,
        /// When, `CLOCK_MONOTONIC` ns.
        mono_ns: u64,
        /// The last frame that brought this drive outputs, `CLOCK_MONOTONIC` ns.
        last_outputs_mono_ns: u64,
        /// Time from that frame to this event, s.
        since_outputs_s: f64,
        /// The same in bus cycles.
        since_outputs_cycles: f64,
        /// The CiA 402 state now.
        state: String,
        /// Torque actual (0x6077), ‰ of the rated torque.
        torque_actual_permille: i16,
        /// True: the holding brake is engaged.
        brake_engaged: bool,
        /// Error code (0x603F): 0x8130 after a connection loss, 0 after a commanded disable.
        error_code: u16,
    },
    /// The emulator stopped (SIGINT/SIGTERM).
    Stopped {
        /// Frames answered in all.
        frames: u64,
        /// Per drive: times the SyncManager watchdog took its ESC out of OP.
        watchdog_expiries: Vec<u32>,
        /// Per drive: the AL status code at the end (0x001B: SyncManager watchdog).
        al_status_codes: Vec<u16>,
        /// When, `CLOCK_MONOTONIC` ns.
        mono_ns: u64,
    },
}

/// Why the event log could not be written.
#[derive(Debug, thiserror::Error)]
#[error("event log {path}: {source}")]
pub struct EventLogError {
    /// The file.
    pub path: PathBuf,
    /// The OS error.
    pub source: std::io::Error,
}

/// The log file, flushed after every batch of events.
pub struct EventLog {
    path: PathBuf,
    out: BufWriter<File>,
}

impl EventLog {
    /// Creates (or truncates) the log at `path`.
    pub fn create(path: &Path) -> Result<Self, EventLogError> {
        let file = File::create(path).map_err(|source| EventLogError {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(EventLog {
            path: path.to_path_buf(),
            out: BufWriter::new(file),
        })
    }

    /// Appends `events` and flushes them to the file.
    pub fn write<'a>(
        &mut self,
        events: impl IntoIterator<Item = &'a Event>,
    ) -> Result<(), EventLogError> {
        let err = |source| EventLogError {
            path: self.path.clone(),
            source,
        };
        for e in events {
            serde_json::to_writer(&mut self.out, e).map_err(|e| err(e.into()))?;
            self.out.write_all(b"\n").map_err(err)?;
        }
        self.out.flush().map_err(err)
    }
}

/// Reads a log back (lines that do not parse are skipped: a log read while it is written may
/// end in half a line).
pub fn read(path: &Path) -> std::io::Result<Vec<Event>> {
    Ok(std::fs::read_to_string(path)?
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_are_written_one_per_line_and_read_back() {
        let dir = std::env::temp_dir().join(format!("ecat-emu-events-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("events.jsonl");
        let mut log = EventLog::create(&path).unwrap();
        let a = Event::Cia402 {
            drive: 2,
            state: "Fault".into(),
            mono_ns: 7,
        };
        let b = Event::Stopped {
            frames: 3,
            watchdog_expiries: vec![1, 0],
            al_status_codes: vec![0x1b, 0],
            mono_ns: 9,
        };
        log.write([&a, &b]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 2);
        assert!(
            text.starts_with("{\"event\":\"cia402\",\"drive\":2"),
            "{text}"
        );
        assert_eq!(read(&path).unwrap(), vec![a, b]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
