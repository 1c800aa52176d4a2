//! Process start-up: `tracing` to stderr (`RUST_LOG` filters, default `info`), and the
//! real-time settings the supervisor asked for through the environment.
//!
//! Every line starts with the wall-clock time in UTC (RFC 3339, microseconds:
//! `2026-12-17T16:40:05.123456Z`), so the logs of several processes, of the supervisor and of
//! other machines line up; the recording keeps `CLOCK_MONOTONIC` (and plant time) for every
//! message. `arm launch` prefixes each child's line with the child's name.
//!
//! Lines go to stderr through a non-blocking, allocation-free queue
//! ([`crate::log_queue`], lossy) drained by a thread of their own: stderr is a pipe to the
//! supervisor, and a cycle thread that logs a state transition must never wait on a full pipe
//! (a supervisor that stops reading, a terminal that is paused) nor allocate. When the queue is
//! full a line is dropped and counted, not waited for. The [`LogGuard`] that [`init`] returns
//! writes what is queued when it is dropped: hold it in `main` so that the last lines (a stop
//! sequence's) reach the log.

/// Keeps the log's writer thread; dropping it flushes every queued line.
#[must_use = "the last log lines are written when the guard is dropped: hold it in main"]
pub struct LogGuard {
    _worker: Option<crate::log_queue::QueueWriter>,
}

/// Bytes the queue holds before it drops new lines (some 10 000 lines).
pub const QUEUE_BYTES: usize = 1 << 20;

/// Initialises the global subscriber once (later calls only re-apply the environment's
/// real-time requests and return an empty guard). iceoryx2's own records (target
/// `iceoryx2_bb_loggers`) are kept at warnings unless `RUST_LOG` says otherwise.
pub fn init() -> LogGuard {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| EnvFilter::new("info,iceoryx2_bb_loggers=warn"));
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let (writer, worker) = crate::log_queue::spawn(QUEUE_BYTES, "log-writer", std::io::stderr())
        .expect("the log's writer thread could not be started");
    let installed = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(writer)
        .with_ansi(ansi)
        .with_target(false)
        .with_timer(tracing_subscriber::fmt::time::SystemTime)
        .try_init()
        .is_ok();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Warn);
    crate::realtime::apply_from_env();
    LogGuard {
        _worker: installed.then_some(worker),
    }
}
